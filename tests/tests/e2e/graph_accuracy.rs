//! ST-OVSG accuracy on a rendered dynamic sequence of the standard scene (an object moved, an
//! occluder passing, a look-alike appearing, an object removed), with the sensor noise model and
//! the detector's noise model on. The paper reports 0.66 / 0.64 / 0.61 node / spatial / temporal
//! accuracy on dynamic scenes (human-judged); the issue asks for 0.9 / 0.85 / 0.85 here.

use stovsg_perception::eval::{EvalConfig, evaluate};
use stovsg_perception::graph::SceneGraph;
use stovsg_robot::SimScene;
use stovsg_sim::{Renderer, RgbdSensor, Scene, SensorNoise};
use stovsg_tests::{gt_pipeline, repo_root};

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
    let mut ignore = robot.clone();
    ignore.push(1);
    let mut pipeline = gt_pipeline(&sim.world, ignore.clone(), scene.seed);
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
