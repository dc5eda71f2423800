//! ST-OVSG accuracy on a rendered dynamic sequence of the standard scene (an object moved, an
//! occluder passing, a look-alike appearing, an object removed), with the sensor noise model and
//! the detector's noise model on. The paper reports 0.66 / 0.64 / 0.61 node / spatial / temporal
//! accuracy on dynamic scenes (human-judged); the issue asks for 0.9 / 0.85 / 0.85 here.

use std::collections::HashMap;

use stovsg_perception::detector::{GroundTruthDetector, GtNoise, InstanceLabel};
use stovsg_perception::eval::{EvalConfig, TrueFrame, TrueInstance, evaluate};
use stovsg_perception::features::{ColourHistogram, LexicalEncoder};
use stovsg_perception::graph::SceneGraph;
use stovsg_perception::pipeline::Pipeline;
use stovsg_perception::tracking::TrackerConfig;
use stovsg_robot::SimScene;
use stovsg_sim::{Renderer, RgbdSensor, Scene, SensorNoise};
use stovsg_tests::repo_root;

#[test]
fn graph_accuracy_on_the_dynamic_tabletop_meets_the_bar() {
    let scene = Scene::load(&repo_root().join("assets/scenes/tabletop_dynamic.toml")).unwrap();
    let mut sim = SimScene::new(&scene).unwrap();
    let robot: Vec<u32> = sim
        .arm
        .as_ref()
        .unwrap()
        .links()
        .iter()
        .map(|l| l.1.0)
        .collect();
    let labels: HashMap<u32, InstanceLabel> = sim
        .world
        .instances()
        .iter()
        .map(|i| {
            (
                i.id.0,
                InstanceLabel {
                    label: i.label.clone(),
                    synonyms: i.synonyms.clone(),
                },
            )
        })
        .collect();
    let mut ignore = robot.clone();
    ignore.push(1);
    let mut detector = GroundTruthDetector::new(labels, GtNoise::default(), scene.seed);
    detector.ignore = ignore.clone();
    let mut pipeline = Pipeline::new(
        Box::new(detector),
        Box::new(ColourHistogram::default()),
        Box::new(LexicalEncoder::default()),
        TrackerConfig::default(),
    );
    let sensor = RgbdSensor::new(scene.camera, SensorNoise::default(), scene.seed);
    let mut renderer = Renderer::new(scene.camera.intrinsics).unwrap();
    let mut truth = Vec::new();
    for n in 0..180 {
        sim.step_until(scene.camera.frame_time(n));
        let frame = sensor.capture(&mut renderer, &sim.world, n).unwrap();
        let ids = frame.ids.as_ref().unwrap();
        let mut visible: HashMap<u32, usize> = HashMap::new();
        for i in ids {
            *visible.entry(*i).or_default() += 1;
        }
        truth.push(TrueFrame {
            frame: n,
            world_from_camera: frame.world_from_camera,
            instances: sim
                .world
                .instances()
                .iter()
                .filter(|i| !ignore.contains(&i.id.0))
                .map(|i| {
                    let s = sim.world.state(i.id).unwrap();
                    TrueInstance {
                        id: i.id.0,
                        label: i.label.clone(),
                        synonyms: i.synonyms.clone(),
                        centre: (s.aabb_min + s.aabb_max) / 2.0,
                        size: s.aabb_max - s.aabb_min,
                        visible_pixels: visible.get(&i.id.0).copied().unwrap_or(0),
                    }
                })
                .collect(),
        });
        pipeline.process(&frame).unwrap();
    }
    let graph = SceneGraph::new(pipeline.graphs().to_vec());
    let r = evaluate(&graph, &truth, &EvalConfig::default());
    eprintln!("{}", serde_json::to_string_pretty(&r).unwrap());
    assert!(r.node_accuracy >= 0.9, "node accuracy {}", r.node_accuracy);
    assert!(
        r.spatial_accuracy >= 0.85,
        "spatial accuracy {}",
        r.spatial_accuracy
    );
    assert!(
        r.temporal_accuracy >= 0.85,
        "temporal accuracy {}",
        r.temporal_accuracy
    );
}
