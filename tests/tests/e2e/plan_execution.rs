//! The whole loop without latency: render → ST-OVSG → grounded plan → validation → skills on the
//! simulated xArm. "Pick up the green block and put it on the tray" must end with the block on the tray.

use stovsg_episode::execute;
use stovsg_planner::{GroundedPlanner, Mode, Workspace, validate};
use stovsg_robot::{SkillConfig, SkillExecutor};
use stovsg_robot_sim::{SimBackend, SimScene};
use stovsg_sim::{Renderer, RgbdSensor, Scene, SensorNoise};
use stovsg_tests::{gt_pipeline, temp_scene};

const SCENE: &str = r#"
[scene]
name = "pick_to_tray"
seed = 3
libraries = ["@LIB@"]
[table]
size = [1.2, 1.2, 0.04]
centre = [0.45, 0.0]
[camera]
position = [1.55, 0.35, 1.0]
look_at = [0.36, 0.0, 0.2]
[robot]
urdf = "@ROBOT@"
joints = [0.0, -0.6, -1.0, 0.0, 1.6, 0.0]
[[object]]
name = "block"
kind = "block_green"
position = [0.42, -0.18]
rpy = [0.0, 0.0, 0.4]
[[object]]
name = "tray"
kind = "tray"
position = [0.45, 0.18]
[[object]]
name = "mug"
kind = "mug_blue"
position = [0.6, -0.05]
"#;

#[test]
fn pick_up_the_green_block_and_put_it_on_the_tray() {
    let robot = stovsg_tests::repo_root().join("assets/robots/xarm6/xarm6.urdf");
    let (_dir, path) = temp_scene(&SCENE.replace("@ROBOT@", &robot.display().to_string()));
    let scene = Scene::load(&path).unwrap();
    let mut sim = SimScene::new(&scene).unwrap();
    let mut pipeline = gt_pipeline(&sim.world, scene.seed);
    let sensor = RgbdSensor::new(scene.camera, SensorNoise::default(), scene.seed);
    let mut renderer = Renderer::new(scene.camera.intrinsics).unwrap();
    for n in 0..12 {
        sim.step_until(scene.camera.frame_time(n));
        let frame = sensor.capture(&mut renderer, &sim.world, n).unwrap();
        pipeline.process(&frame).unwrap();
    }
    let graph = pipeline.scene_graph();
    let t = sim.world.time();
    let plan = GroundedPlanner::new(Mode::LatencyAware)
        .plan(
            &graph,
            "Pick up the green block and put it on the tray",
            t,
            t,
        )
        .unwrap()
        .plan()
        .cloned()
        .expect("a plan, not an abstention");
    let tracks: Vec<_> = graph
        .frames
        .iter()
        .flat_map(|f| f.nodes.iter().map(|n| n.track))
        .collect();
    validate(&plan, &tracks, &Workspace::default()).unwrap();
    let SimScene { world, arm, model } = sim;
    let model = model.unwrap();
    let config = SkillConfig::default();
    let mut exec = SkillExecutor::new(SimBackend::new(world, arm.unwrap()), &model, config);
    execute(&plan, &mut exec).unwrap();
    exec.home().unwrap();
    let mut b = exec.backend;
    b.run_for(0.5);
    let block = b.world.state(b.world.find("block").unwrap().id).unwrap();
    let tray = b.world.state(b.world.find("tray").unwrap().id).unwrap();
    let c = (block.aabb_min + block.aabb_max) / 2.0;
    assert!(
        c.x > tray.aabb_min.x
            && c.x < tray.aabb_max.x
            && c.y > tray.aabb_min.y
            && c.y < tray.aabb_max.y,
        "block at {c}, tray {:?}..{:?}",
        tray.aabb_min,
        tray.aabb_max
    );
    assert!(
        (block.aabb_min.z - tray.aabb_max.z).abs() < 0.01,
        "block bottom {} vs tray top {}",
        block.aabb_min.z,
        tray.aabb_max.z
    );
    assert!(block.contacts.contains(&tray.id));
}
