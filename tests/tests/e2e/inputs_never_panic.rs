//! The readers of input never panic, on arbitrary text and on mutations of valid documents: what a
//! server sends back (chat-completion bodies, the LVLM planner's plan replies, the
//! detection–description model's replies), the task-subgraph JSON the subgraph planner reads, and
//! the scenario and scene TOML people write. Bad input is an error naming the file, line, column
//! and field where the format has them.

use std::path::PathBuf;
use std::sync::LazyLock;

use proptest::prelude::*;
use stovsg_perception::tracking::TrackId;
use stovsg_planner::chat::reply_content;
use stovsg_planner::lvlm_detector::parse_reply;
use stovsg_planner::{DescConfig, LvlmConfig, LvlmPlanner, SubgraphScene};
use stovsg_scenario::{Scenario, ScenarioError};
use stovsg_sim::Scene;
use stovsg_tests::mutate::{mutated, with_value};

const KNOWN: [TrackId; 2] = [TrackId(2), TrackId(5)];

const PLAN: &str = r#"{"actions": [
  {"action": "pick", "target": 2, "centroid": [0.5, -0.2, 0.036], "size": [0.07, 0.07, 0.07]},
  {"action": "place", "destination": {"kind": "object", "track": 5, "centroid": [0.5, 0.12, 0.05], "size": [0.07, 0.07, 0.07], "relation": "in"}}],
  "grounding": [{"phrase": "the orange", "track": 2, "why": "only orange next to the hand"}]}"#;

const DETECTIONS: &str = r#"{"objects": [
  {"id": 1, "label": "mug", "box": [10, 20, 60, 90], "score": 0.9, "description": "a red mug", "colour": "red"},
  {"id": 2, "label": "bowl", "box": [100, 120, 180, 200], "score": 0.8}]}"#;

/// Values a person might type in the wrong place.
const VALUES: &str =
    r#"(-1|0|1e308|nan|inf|-inf|"x"|""|\[\]|\[1, 2\]|\{\}|true|99999999999999999999)"#;

/// A built-in file and its text.
fn asset(rel: &str) -> (PathBuf, String) {
    let p = stovsg_tests::repo_root().join("assets").join(rel);
    let t = std::fs::read_to_string(&p).unwrap();
    (p, t)
}

static SCENARIO: LazyLock<(PathBuf, String)> =
    LazyLock::new(|| asset("scenarios/occlusion_after_command.toml"));
static SCENE: LazyLock<(PathBuf, String)> = LazyLock::new(|| asset("scenes/tabletop.toml"));

/// A real task subgraph: the standard scene's graph over a few rendered frames, for a command.
static SUBGRAPH: LazyLock<String> = LazyLock::new(|| {
    use stovsg_formats::render_scene::{RenderJob, run};
    use stovsg_perception::learned::Encoders;
    use stovsg_perception::subgraph::{SubgraphConfig, task_subgraph};
    let dir = tempfile::tempdir().unwrap();
    let job = RenderJob {
        scene: stovsg_tests::tabletop(),
        out: dir.path().to_path_buf(),
        frames: 4,
        size: None,
        noise: true,
        seed: None,
        bag: None,
    };
    run(&job, |_, _| {}).unwrap();
    let enc = Encoders::lexical();
    let built = stovsg_formats::recording_graph::build(dir.path(), &enc, None).unwrap();
    let cmd = "pick up the red mug and put it in the bowl";
    let s = task_subgraph(
        &built.graph,
        cmd,
        0.2,
        enc.text.as_ref(),
        None,
        &SubgraphConfig::default(),
    )
    .unwrap();
    serde_json::to_string(&s).unwrap()
});

fn body(content: &str) -> String {
    serde_json::json!({"choices": [{"message": {"role": "assistant", "content": content}}]})
        .to_string()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn chat_bodies(text in ".{0,400}", m in mutated(body(PLAN))) {
        for t in [text, m] {
            if let Err(e) = reply_content(&t) {
                prop_assert!(!e.to_string().is_empty());
            }
        }
    }

    #[test]
    fn plan_replies(text in ".{0,400}", m in mutated(PLAN.into())) {
        let p = LvlmPlanner::new(LvlmConfig::default()).unwrap();
        for t in [text, m] {
            if let Err(e) = p.check_reply(&t, "pick up the orange and put it in the bowl", &KNOWN) {
                prop_assert!(!e.is_empty());
            }
        }
    }

    #[test]
    fn subgraph_documents(text in ".{0,400}", m in mutated(SUBGRAPH.clone())) {
        for t in [text, m] {
            if let Err(e) = SubgraphScene::from_json(&t) {
                prop_assert!(!e.to_string().is_empty());
            }
        }
    }

    #[test]
    fn scenario_files(m in mutated(SCENARIO.1.clone()), at in any::<prop::sample::Index>(), v in VALUES) {
        let (path, text) = &*SCENARIO;
        for t in [m, with_value(text, at, &v)] {
            match Scenario::from_toml(path, &t) {
                // Every error names the file; a TOML syntax error also its line and column.
                Err(ScenarioError::Field { file, line, field, message, .. }) => {
                    prop_assert_eq!(&file, path);
                    prop_assert!(field != "toml" || line > 0, "{field} at line {line}");
                    prop_assert!(!message.is_empty());
                }
                Err(e) => prop_assert!(false, "not an error at a field: {}", e),
                Ok(_) => {}
            }
        }
    }

    #[test]
    fn scene_files(m in mutated(SCENE.1.clone()), at in any::<prop::sample::Index>(), v in VALUES) {
        let (path, text) = &*SCENE;
        for t in [m, with_value(text, at, &v)] {
            if let Err(e) = Scene::from_toml(path, &t) {
                let msg = e.to_string();
                prop_assert!(msg.starts_with(&path.display().to_string()), "{}", msg);
            }
        }
    }

    #[test]
    fn detector_replies(text in ".{0,400}", m in mutated(DETECTIONS.into()), w in 0u32..2000, h in 0u32..2000) {
        let cfg = DescConfig::new(LvlmConfig::default());
        for t in [text, m] {
            if let Err(e) = parse_reply(&t, w, h, &cfg) {
                prop_assert!(!e.to_string().is_empty());
            }
        }
    }
}

#[test]
fn the_valid_replies_are_valid() {
    assert_eq!(reply_content(&body(PLAN)).unwrap(), PLAN);
    let p = LvlmPlanner::new(LvlmConfig::default()).unwrap();
    p.check_reply(PLAN, "pick up the orange and put it in the bowl", &KNOWN)
        .unwrap();
    let cfg = DescConfig::new(LvlmConfig::default());
    assert_eq!(
        parse_reply(DETECTIONS, 640, 480, &cfg)
            .unwrap()
            .objects
            .len(),
        2
    );
    SubgraphScene::from_json(&SUBGRAPH).unwrap();
    Scenario::from_toml(&SCENARIO.0, &SCENARIO.1).unwrap();
    Scene::from_toml(&SCENE.0, &SCENE.1).unwrap();
}
