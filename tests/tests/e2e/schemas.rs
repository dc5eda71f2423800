//! The machine-readable outputs against their schemas in `assets/schemas/`: an episode record
//! (with compute latency, clocks and a recording) and the task subgraph built from its recording.

use std::sync::Arc;

use stovsg_episode::{EpisodeSpec, PlannerChoice, run_episode};
use stovsg_latency::{ClockSpec, ComputeSpec, ComputeTime};
use stovsg_perception::learned::Encoders;
use stovsg_perception::subgraph::{SubgraphConfig, task_subgraph};
use stovsg_scenario::Scenario;
use stovsg_tests::schema::violations;

fn schema(name: &str) -> serde_json::Value {
    let p = stovsg_tests::repo_root().join("assets/schemas").join(name);
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

#[test]
fn episode_records_and_subgraphs_match_their_schemas() {
    let dir = tempfile::tempdir().unwrap();
    let path = stovsg_tests::repo_root().join("assets/scenarios/occlusion_after_command.toml");
    let mut s = Scenario::load(&path).unwrap();
    s.file.compute = ComputeSpec {
        detector: ComputeTime::Uniform { min: 0.0, max: 0.2 },
        planner: ComputeTime::Fixed { seconds: 0.3 },
        ..Default::default()
    };
    s.file.clocks = ClockSpec {
        offset: 0.05,
        ..Default::default()
    };
    let enc = Encoders::lexical();
    let out = run_episode(&EpisodeSpec {
        scenario: Arc::new(s),
        planner: PlannerChoice::Subgraph,
        latency: None,
        seed: None,
        index: 0,
        record: Some(dir.path().to_path_buf()),
        encoders: enc.clone(),
        detector: Default::default(),
        rerun: None,
        bag: None,
        full_frames: false,
    });
    let record = serde_json::to_value(&out.record).unwrap();
    assert!(record["config"]["axis"].is_string() && record["metrics"]["plan"].is_object());
    let v = violations(&schema("episode.schema.json"), &record);
    assert!(v.is_empty(), "episode record: {v:#?}");

    let built = stovsg_formats::recording_graph::build(dir.path(), &enc, None).unwrap();
    let sub = task_subgraph(
        &built.graph,
        &out.record.config.instruction,
        out.record.config.anchors.issue,
        enc.text.as_ref(),
        None,
        &SubgraphConfig::default(),
    )
    .unwrap();
    let doc = serde_json::to_value(&sub).unwrap();
    let v = violations(&schema("subgraph.schema.json"), &doc);
    assert!(v.is_empty(), "subgraph: {v:#?}");
    // The checker is not blind: a field the schema does not document is caught.
    let mut bad = record.clone();
    bad["metrics"]["timings"]["surprise"] = 1.into();
    assert_eq!(
        violations(&schema("episode.schema.json"), &bad),
        ["$.metrics.timings: `surprise` is not in the schema"]
    );
}
