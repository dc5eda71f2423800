//! ST-OVSG accuracy on a rendered dynamic sequence of the standard scene (an object moved, an
//! occluder passing, a look-alike appearing, an object removed), with the sensor noise model and
//! the detector's noise model on. The paper reports 0.66 / 0.64 / 0.61 node / spatial / temporal
//! accuracy on dynamic scenes (human-judged); the issue asks for 0.9 / 0.85 / 0.85 here.

use stovsg_perception::eval::evaluate;
use stovsg_robot_sim::SimScene;
use stovsg_sim::{Renderer, RgbdSensor, Scene, SensorNoise};
use stovsg_tests::{gt_pipeline, repo_root};

/// Measured: see BENCHMARKS.md (`cargo test --release -p stovsg-tests graph_accuracy --
/// --nocapture` prints the report).
const NODE_MIN: f64 = 0.99;
const RECALL_MIN: f64 = 0.99;
const SPATIAL_MIN: f64 = 0.96;
const TEMPORAL_MIN: f64 = 0.94;

#[test]
fn graph_accuracy_on_the_dynamic_tabletop_meets_the_bar() {
    let scene = Scene::load(&repo_root().join("assets/scenes/tabletop_dynamic.toml")).unwrap();
    let mut sim = SimScene::new(&scene).unwrap();
    let ignore = stovsg_episode::not_objects(&sim.world);
    let mut pipeline = gt_pipeline(&sim.world, scene.seed);
    let sensor = RgbdSensor::new(scene.camera, SensorNoise::default(), scene.seed);
    let mut renderer = Renderer::new(scene.camera.intrinsics).unwrap();
    let mut truth = Vec::new();
    for n in 0..180 {
        sim.step_until(scene.camera.frame_time(n));
        let frame = sensor.capture(&mut renderer, &sim.world, n).unwrap();
        let mut t = stovsg_sim::recording::true_frame(&sim.world, &frame);
        t.instances.retain(|i| !ignore.contains(&i.id));
        truth.push(t);
        pipeline.process(&frame).unwrap();
    }
    let r = evaluate(&pipeline.scene_graph(), &truth, &pipeline.config().eval);
    eprintln!("{}", serde_json::to_string_pretty(&r).unwrap());
    // There must be something to score: the scene's objects as tracks, edges of both kinds.
    assert!(r.node_accuracy.total >= 5, "{:?}", r.node_accuracy);
    assert!(r.spatial_accuracy.total >= 500, "{:?}", r.spatial_accuracy);
    assert!(
        r.temporal_accuracy.total >= 500,
        "{:?}",
        r.temporal_accuracy
    );
    let value = |a: &stovsg_perception::eval::Accuracy| a.value.unwrap_or(0.0);
    // Thresholds just under the values measured on this sequence (printed above), so a
    // regression fails the test.
    for (name, a, min) in [
        ("node", &r.node_accuracy, NODE_MIN),
        ("object recall", &r.object_recall, RECALL_MIN),
        ("spatial", &r.spatial_accuracy, SPATIAL_MIN),
        ("temporal", &r.temporal_accuracy, TEMPORAL_MIN),
    ] {
        assert!(value(a) >= min, "{name} accuracy {:?} below {min}", a);
    }
}
