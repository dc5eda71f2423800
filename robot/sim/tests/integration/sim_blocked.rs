//! Blocked motion in the simulated backend of episodes, as the xArm controller reports it: a move
//! the arm cannot complete ends its wait with `RobotError::Collision` and the arm stops there; the
//! skill executor stops with it. Moves without contact are unchanged.

use std::path::{Path, PathBuf};

use stovsg_robot::error::RobotError;
use stovsg_robot::skills::joint_limits;
use stovsg_robot::trajectory::joint_move;
use stovsg_robot::{Arm, SkillConfig, SkillError, SkillExecutor};
use stovsg_robot_sim::sim_backend::max_error;
use stovsg_robot_sim::{SimBackend, SimScene};
use stovsg_sim::Scene;
use stovsg_sim::scene::{BodyKind, NewObject};

fn assets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets")
}

/// The standard tabletop with its arm and no objects, or with a fixed mug (8.2 cm across, 9.5 cm tall) at (0.4, 0).
fn backend(block: bool) -> (SimBackend, stovsg_robot::RobotModel) {
    backend_with(block.then_some(("mug_red", BodyKind::Fixed)))
}

/// The standard tabletop with its arm and at most one object, named `object`, of library kind
/// and body kind `object` resting at (0.4, 0).
fn backend_with(object: Option<(&str, BodyKind)>) -> (SimBackend, stovsg_robot::RobotModel) {
    let file = assets().join("scenes/tabletop.toml");
    let mut scene = Scene::load(&file).unwrap();
    scene.objects.clear();
    if let Some((kind, body)) = object {
        let o = NewObject {
            name: "object",
            kind,
            position: &[0.4, 0.0],
            rpy: [0.0; 3],
            body,
        };
        scene
            .objects
            .push(scene.place_object(&file, "test", &o).unwrap());
    }
    let sim = SimScene::new(&scene).unwrap();
    (
        SimBackend::new(sim.world, sim.arm.unwrap()),
        sim.model.unwrap(),
    )
}

/// Link6 3 cm below the table top: the gripper meets the table on the way.
const INTO_TABLE: [f64; 6] = [0.0, 0.866003, -0.851783, -0.000514, -0.01422, 0.000417];

#[test]
fn a_joint_move_into_the_table_ends_in_a_collision_and_the_arm_stops() {
    let (mut b, model) = backend(false);
    let limits = joint_limits(&model, 1.0, 10.0);
    let q0 = b.current_joint_positions().unwrap();
    let names = b.joint_names();
    let motion = b
        .send_joint_trajectory(joint_move(&names, &limits, &q0, &INTO_TABLE, 0.01))
        .unwrap();
    let err = b.wait_until_reached(motion, 0.002, 20.0).unwrap_err();
    assert!(matches!(err, RobotError::Collision(_)), "{err}");
    assert!(err.to_string().starts_with("collision: "), "{err}");
    assert!(b.world.time() < 10.0, "caught at {} s", b.world.time());
    assert!(b.arm.trajectory().is_none(), "the arm holds where it is");
    // Stopped: it stays where it was stopped.
    let q = b.current_joint_positions().unwrap();
    b.run_for(0.5);
    let drift = max_error(&q, &b.current_joint_positions().unwrap());
    assert!(drift < 0.02, "drifted {drift} rad after the stop");
    // With the check off, the same move waits out its timeout short of the goal instead.
    let (mut b, _) = backend(false);
    b.collision_sensitivity = 0;
    let q0 = b.current_joint_positions().unwrap();
    let motion = b
        .send_joint_trajectory(joint_move(&names, &limits, &q0, &INTO_TABLE, 0.01))
        .unwrap();
    let err = b.wait_until_reached(motion, 0.002, 6.0).unwrap_err();
    assert!(matches!(err, RobotError::Timeout { .. }), "{err}");
}

#[test]
fn the_executor_stops_with_the_collision_a_descent_onto_a_fixed_mug_meets() {
    // What the executor is told: a 3 cm object at (0.4, 0), where a fixed mug stands, wider than the fingers open (7 cm).
    let (centroid, size) = ([0.4, 0.0, 0.015], [0.03, 0.03, 0.03]);
    let run = |block: bool| {
        let (b, model) = backend(block);
        let mut exec = SkillExecutor::new(b, &model, SkillConfig::default());
        exec.approach(centroid, size)
            .and_then(|()| exec.descend(centroid, size))
    };
    run(false).expect("without the mug, approach and descent are free");
    let err = run(true).unwrap_err();
    assert!(matches!(err, SkillError::Collision { .. }), "{err}");
    assert!(
        err.to_string().starts_with("collision during approach"),
        "{err}"
    );
}

#[test]
fn a_place_that_touches_down_early_is_a_guarded_stop_not_a_failure() {
    // A 5 cm block picked at (0.4, 0) and placed where the executor believes the table is 2 cm
    // lower than it is: the descent meets the table, the arm is stopped by its collision check,
    // and the block is released where it touched down, upright on the table near the spot. The
    // press until the check stops the arm (0.5 s after the descent ends, the arm still short of
    // its goal) deflects the arm and shoves the block sideways: 2–3 cm, measured (printed).
    let (b, model) = backend_with(Some(("block_green", BodyKind::Dynamic)));
    let block = b.world.find("object").unwrap().id;
    let mut exec = SkillExecutor::new(b, &model, SkillConfig::default());
    let (centroid, size) = ([0.4, 0.0, 0.025], [0.05, 0.05, 0.05]);
    exec.approach(centroid, size).unwrap();
    exec.descend(centroid, size).unwrap();
    exec.grasp().unwrap();
    exec.lift().unwrap();
    let low = [0.4, 0.15, -0.02];
    exec.transport(low).unwrap();
    exec.place(low).expect("placed on contact");
    exec.release().unwrap();
    exec.retreat().unwrap();
    let st = exec.backend.world.state(block).unwrap();
    let c = (st.aabb_min + st.aabb_max) / 2.0;
    let shove = (c.x - 0.4).hypot(c.y - 0.15);
    println!("guarded place: the block rests {shove:.3} m from the spot");
    assert!(
        shove < 0.05 && (c.z - 0.025).abs() < 0.005,
        "the block rests at {c:?}"
    );
}

#[test]
fn the_servo_integral_settles_a_loaded_arm_within_the_skill_tolerance() {
    // A steady 0.5 N·m on the flange (what a held object's grip reactions put on the wrist: in
    // an episode, a tennis ball held off-centre twisted the wrist 6 mrad): without integral
    // action the joints sag short of their target by more than the skills' 2 mrad, so a wait for
    // that tolerance times out; with it they settle within it.
    let target = [0.3, 0.1, -0.9, 0.0, 0.8, 0.0];
    let run = |integral: f64| {
        let (mut b, model) = backend(false);
        b.arm.gains.integral = integral;
        let flange = b.arm.links().iter().find(|(n, _)| n == "link6").unwrap().1;
        let h = b.world.body_handle(flange).unwrap();
        b.world.physics_mut().bodies[h]
            .add_torque(stovsg_sim::rapier3d::math::Vector::new(0.3, 0.3, 0.3), true);
        let limits = joint_limits(&model, 1.0, 10.0);
        let q0 = b.current_joint_positions().unwrap();
        let names = b.joint_names();
        let m = b
            .send_joint_trajectory(joint_move(&names, &limits, &q0, &target, 0.01))
            .unwrap();
        let r = b.wait_until_reached(m, 0.002, 5.0);
        let off = max_error(&b.current_joint_positions().unwrap(), &target);
        (r, off)
    };
    let (r, off) = run(0.0);
    println!("without integral action: {r:?}, {off:.4} rad off");
    assert!(matches!(r, Err(RobotError::Timeout { .. })), "{r:?}");
    let (r, off) = run(stovsg_robot_sim::ArmGains::default().integral);
    println!("with: {off:.4} rad off");
    r.unwrap();
    assert!(off <= 0.002, "{off}");
}
