//! The detection–description detector against a local scripted OpenAI-compatible server, on a
//! rendered frame: good replies become detections with depth-cut masks, a relation to an ambiguous
//! partner ("next to the bowl", two bowls) is resolved by the spatial cost, malformed replies are
//! rejected with errors naming the JSON path, and the model is asked again after one.

use stovsg_perception::RgbdFrame;
use stovsg_perception::config::GraphConfig;
use stovsg_perception::detector::{DetectError, Detector};
use stovsg_perception::features::{ColourHistogram, LexicalEncoder};
use stovsg_perception::lifting::Mask;
use stovsg_perception::pipeline::Pipeline;
use stovsg_perception::spatial::Relation;
use stovsg_planner::LvlmConfig;
use stovsg_planner::lvlm_detector::{BoxUnits, DescConfig, LvlmDetector, parse_reply};
use stovsg_sim::{Renderer, RgbdSensor, Scene, SensorNoise, SimWorld};
use stovsg_tests::chat_server::{Scripted, ok, server};
use stovsg_tests::temp_scene;

const SCENE: &str = r#"
[scene]
name = "desc"
seed = 3
libraries = ["@LIB@"]
[table]
size = [1.2, 1.2, 0.04]
centre = [0.45, 0.0]
[camera]
position = [1.3, 0.0, 0.45]
look_at = [0.45, 0.0, 0.05]
[[object]]
name = "mug"
kind = "mug_red"
position = [0.45, 0.02]
[[object]]
name = "near_bowl"
kind = "bowl_white"
position = [0.45, 0.16]
[[object]]
name = "far_bowl"
kind = "bowl_green"
position = [0.45, -0.28]
"#;

struct Shot {
    frame: RgbdFrame,
    /// (name, instance id, true box) per object.
    objects: Vec<(&'static str, u32, [u32; 4])>,
    world: SimWorld,
}

fn shot() -> Shot {
    let (_dir, path) = temp_scene(SCENE);
    let scene = Scene::load(&path).unwrap();
    let mut world = SimWorld::from_scene(&scene).unwrap();
    world.step_until(0.3);
    let sensor = RgbdSensor::new(scene.camera, SensorNoise::default(), scene.seed);
    let mut renderer = Renderer::new(scene.camera.intrinsics).unwrap();
    let frame = sensor.capture(&mut renderer, &world, 0).unwrap();
    let k = frame.intrinsics;
    let ids = frame.ids.clone().unwrap();
    // The far bowl first: a detector that took the first "bowl" would pick it.
    let objects = ["mug", "far_bowl", "near_bowl"]
        .into_iter()
        .map(|n| {
            let id = world.find(n).unwrap().id.0;
            let m = Mask::from_ids(&ids, k.width, k.height, id);
            (n, id, m.bbox().expect("visible"))
        })
        .collect();
    Shot {
        frame,
        objects,
        world,
    }
}

fn reply(s: &Shot) -> String {
    // Edges of the inclusive pixel boxes, as a model gives them.
    let b = |i: usize| {
        let [u0, v0, u1, v1] = s.objects[i].2;
        [u0, v0, u1 + 1, v1 + 1]
    };
    let (m, n) = (b(0), b(2));
    let zone = [
        m[0].min(n[0]),
        m[1].min(n[1]),
        m[2].max(n[2]),
        m[3].max(n[3]),
    ];
    serde_json::json!({
        "objects": [
            {"id": 1, "label": "red mug", "box": b(0), "score": 0.95},
            {"id": 2, "label": "bowl", "box": b(1), "score": 0.9},
            {"id": 3, "label": "bowl", "box": b(2), "score": 0.85},
        ],
        "relations": [{"subject": 1, "relation": "next_to", "object": 3, "box": zone}],
    })
    .to_string()
}

fn config(url: String) -> DescConfig {
    DescConfig::new(LvlmConfig {
        base_url: url,
        model: "scripted-vl".into(),
        max_retries: 0,
        max_reasks: 1,
        ..LvlmConfig::default()
    })
}

fn iou(a: &Mask, b: &Mask) -> f64 {
    let inter = a.pixels.iter().filter(|p| b.contains(**p)).count();
    inter as f64 / (a.area() + b.area() - inter) as f64
}

#[test]
fn good_replies_become_detections_and_relations_resolve_by_the_spatial_cost() {
    let s = shot();
    let k = s.frame.intrinsics;
    let ids = s.frame.ids.clone().unwrap();
    // The first reply is malformed: the detector says why and asks again.
    let (url, seen) = server(vec![
        ok(r#"{"objects": [{"id": 1, "label": "mug", "box": [1, 2, 3]}]}"#),
        ok(&format!("```json\n{}\n```", reply(&s))),
    ]);
    let mut det = LvlmDetector::new(config(url)).unwrap();
    assert_eq!(det.name(), "lvlm-desc:scripted-vl");
    let dets = det.detect(&s.frame).unwrap();
    let bodies = seen.lock().unwrap().clone();
    assert_eq!(bodies.len(), 2);
    assert!(
        bodies[0].contains("data:image/png;base64,"),
        "the frame is sent"
    );
    assert!(bodies[1].contains("objects[0].box: expected 4 numbers, got 3"));
    assert_eq!(dets.len(), 3);
    assert_eq!(dets[0].label, "red mug");
    for (d, (name, id, _)) in dets.iter().zip(&s.objects) {
        let truth = Mask::from_ids(&ids, k.width, k.height, *id);
        let q = iou(&d.mask, &truth);
        assert!(
            q > 0.75,
            "{name}: mask IoU {q:.2} with the rendered instance"
        );
    }
    assert_eq!(dets[0].relations.len(), 1);
    assert_eq!(dets[0].relations[0].partner, "bowl");

    // Through the pipeline: the proposal "red mug next to a bowl" picks the near bowl, whose
    // pair with the mug explains the interaction box, not the far one.
    let (url, _) = server(vec![ok(&reply(&s))]);
    let mut p = Pipeline::new(
        Box::new(LvlmDetector::new(config(url)).unwrap()),
        Box::new(ColourHistogram::default()),
        Box::new(LexicalEncoder::default()),
        GraphConfig::default(),
    );
    let g = p.process(&s.frame).unwrap();
    assert_eq!(g.nodes.len(), 3, "skipped: {:?}", g.skipped);
    let near = s
        .world
        .pose(s.world.find("near_bowl").unwrap().id)
        .unwrap()
        .translation;
    let node_at = |label: &str, y: f32| {
        g.nodes
            .iter()
            .filter(|n| n.label == label)
            .min_by(|a, b| {
                (a.centroid.y - y)
                    .abs()
                    .total_cmp(&(b.centroid.y - y).abs())
            })
            .unwrap()
    };
    let (mug, near_bowl) = (node_at("red mug", 0.02), node_at("bowl", near.y));
    assert!((near_bowl.centroid.truncate() - near.truncate()).length() < 0.04);
    let proposed: Vec<_> = g.spatial.iter().filter(|e| e.proposed).collect();
    assert_eq!(proposed.len(), 1, "{proposed:?}");
    assert_eq!(
        (
            proposed[0].subject,
            proposed[0].relation,
            proposed[0].object
        ),
        (mug.track, Relation::NextTo, near_bowl.track)
    );
}

#[test]
fn malformed_replies_are_rejected_with_the_path_at_fault() {
    let cfg = config("http://127.0.0.1:9/v1".into());
    let bad = [
        ("not json at all", "reply: not JSON"),
        (r#"{"things": []}"#, "objects: expected an array"),
        (
            r#"{"objects": [{"label": "mug", "box": [0, 0, 5, 5]}]}"#,
            "objects[0].id: expected an integer",
        ),
        (
            r#"{"objects": [{"id": 1, "label": "", "box": [0, 0, 5, 5]}]}"#,
            "objects[0].label",
        ),
        (
            r#"{"objects": [{"id": 1, "label": "mug", "box": [5, 0, 1, 5]}]}"#,
            "objects[0].box: u_max must exceed",
        ),
        (
            r#"{"objects": [{"id": 1, "label": "mug", "box": [0, 0, 5, "x"]}]}"#,
            "objects[0].box[3]",
        ),
        (
            r#"{"objects": [{"id": 1, "label": "mug", "box": [900, 900, 950, 950]}]}"#,
            "outside the 640x480 image",
        ),
        (
            r#"{"objects": [{"id": 1, "label": "mug", "box": [0, 0, 5, 5], "score": 3}]}"#,
            "objects[0].score",
        ),
        (
            r#"{"objects": [{"id": 1, "label": "a", "box": [0, 0, 5, 5]}, {"id": 1, "label": "b", "box": [0, 0, 5, 5]}]}"#,
            "objects[1].id: id 1 used twice",
        ),
        (
            r#"{"objects": [{"id": 1, "label": "a", "box": [0, 0, 5, 5]}], "relations": [{"subject": 1, "relation": "on", "object": 7, "box": [0, 0, 5, 5]}]}"#,
            "relations[0].object: no object has id 7",
        ),
        (
            r#"{"objects": [{"id": 1, "label": "a", "box": [0, 0, 5, 5]}, {"id": 2, "label": "b", "box": [0, 0, 5, 5]}], "relations": [{"subject": 1, "relation": "under", "object": 2, "box": [0, 0, 5, 5]}]}"#,
            "relations[0].relation: unknown relation `under`",
        ),
    ];
    for (text, want) in bad {
        let e = parse_reply(text, 640, 480, &cfg).unwrap_err().to_string();
        assert!(e.contains(want), "{text}: got `{e}`, expected `{want}`");
    }
    // A box a little past the border is clipped; thousandths are scaled to pixels.
    let r = parse_reply(
        r#"{"objects": [{"id": 4, "label": "mug", "box": [600, 400, 700, 500]}]}"#,
        640,
        480,
        &cfg,
    )
    .unwrap();
    assert_eq!(r.objects[0].bbox, [600, 400, 639, 479]);
    let mut per_k = config("http://127.0.0.1:9/v1".into());
    per_k.units = BoxUnits::PerThousand;
    let r = parse_reply(
        r#"{"objects": [{"id": 4, "label": "mug", "box": [500, 500, 750, 1000]}]}"#,
        640,
        480,
        &per_k,
    )
    .unwrap();
    assert_eq!(r.objects[0].bbox, [320, 240, 479, 479]);
}

#[test]
fn a_model_that_never_answers_validly_is_a_typed_error() {
    let s = shot();
    let (url, _) = server(vec![ok("no"), ok(r#"{"objects": 5}"#)]);
    let mut det = LvlmDetector::new(config(url)).unwrap();
    match det.detect(&s.frame) {
        Err(DetectError::Backend {
            detector,
            frame,
            message,
        }) => {
            assert_eq!((detector.as_str(), frame), ("lvlm-desc:scripted-vl", 0));
            assert!(
                message.contains("no valid reply after 2 asks")
                    && message.contains("objects: expected an array"),
                "{message}"
            );
        }
        other => panic!("expected a backend error, got {other:?}"),
    }
}

/// A whole episode with the detection–description detector: every processed frame goes to the
/// server; a frame it fails on (a 500, two malformed replies) is recorded and the episode goes on.
#[test]
fn an_episode_runs_on_the_lvlm_detector_and_records_the_frames_it_failed_on() {
    use std::sync::Arc;
    use stovsg_episode::Outcome;
    use stovsg_episode::{DetectorChoice, EpisodeSpec, PlannerChoice, run_episode};

    let good = r#"{"objects": [{"id": 1, "label": "red block", "box": [300, 220, 340, 260], "score": 0.9}], "relations": []}"#;
    let mut replies: Vec<Scripted> = (0..400).map(|_| ok(good)).collect();
    replies[5] = Scripted {
        status: 500,
        content: "overloaded".into(),
        delay_ms: 0,
    };
    replies[9] = ok("not json");
    replies[10] = ok(r#"{"objects": [{"id": 1}]}"#);
    let (url, seen) = server(replies);
    let path = stovsg_tests::repo_root().join("assets/scenarios/occlusion_after_command.toml");
    let out = run_episode(&EpisodeSpec {
        scenario: Arc::new(stovsg_scenario::Scenario::load(&path).unwrap()),
        planner: PlannerChoice::Grounded,
        latency: None,
        seed: None,
        index: 0,
        record: None,
        encoders: stovsg_perception::learned::Encoders::lexical(),
        detector: DetectorChoice::Lvlm(config(url).chat),
        rerun: None,
        bag: None,
        full_frames: false,
    });
    let m = &out.record.metrics;
    assert_ne!(m.outcome, Outcome::Error, "{:?}", m.outcome_detail);
    assert_eq!(out.record.config.detector, "lvlm-desc:scripted-vl");
    assert_eq!(m.detector_failures.frames, 2, "{:?}", m.detector_failures);
    let failed: Vec<u64> = m.detector_failures.first.iter().map(|f| f.0).collect();
    assert_eq!(failed, [5, 9]);
    assert!(m.detector_failures.first[0].1.contains("500"));
    // Every other frame was sent and has its graph.
    let requests = seen.lock().unwrap().len();
    assert_eq!(
        requests,
        m.graph.frames + 3,
        "one reply each, two for the re-asked frame"
    );
    assert!(m.graph.frames >= 30, "{}", m.graph.frames);
}
