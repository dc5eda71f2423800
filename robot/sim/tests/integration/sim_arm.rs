//! The arm in physics: it sits where FK says, tracks trajectories, and picks and places.

use std::path::{Path, PathBuf};

use stovsg_core::Pose;
use stovsg_robot::skills::joint_limits;
use stovsg_robot::trajectory::joint_move;
use stovsg_robot::{Arm, Gripper, Kinematics, Limited, RobotModel, SkillConfig};
use stovsg_robot_sim::{SimArm, SimBackend, pick_bench};
use stovsg_sim::{Scene, SimWorld};

fn assets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets")
}

fn world() -> SimWorld {
    let mut scene = Scene::load(&assets().join("scenes/tabletop.toml")).unwrap();
    scene.robot = None;
    SimWorld::from_scene(&scene).unwrap()
}

#[test]
fn the_simulated_arm_follows_trajectories_to_where_fk_says() {
    let model = RobotModel::xarm6(&assets()).unwrap();
    let kin = Kinematics::new(&model);
    let mut w = world();
    let home = SkillConfig::default().home;
    let arm = SimArm::spawn(&mut w, &model, Pose::IDENTITY, &home).unwrap();
    // Spawned at the FK poses.
    for (name, iso) in kin.fk_links(&home).unwrap() {
        if let Some(p) = arm.link_pose(&w, &name) {
            let want = stovsg_robot::model::to_pose(&iso);
            if !name.contains("finger") {
                assert!(
                    (p.translation - want.translation).length() < 1e-5,
                    "{name} at {:?}, FK {:?}",
                    p.translation,
                    want.translation
                );
            }
        }
    }
    let limits = joint_limits(&model, std::f64::consts::PI, 20.0);
    let mut b = Limited::new(SimBackend::new(w, arm), limits.clone());
    let goal = vec![0.5, 0.1, -1.2, 0.3, 1.1, -0.7];
    let traj = joint_move(&model.joint_names(), &limits, &home, &goal, 0.01);
    let d = traj.duration();
    let motion = b.send_joint_trajectory(traj).unwrap();
    b.wait_until_reached(motion, 1e-3, d + 1.0).unwrap();
    let q = b.current_joint_positions().unwrap();
    for (a, g) in q.iter().zip(&goal) {
        assert!((a - g).abs() < 1e-3, "joint at {a}, goal {g}");
    }
    assert!(
        b.tracking_error() < 0.02,
        "tracking error {}",
        b.tracking_error()
    );
    let tcp = b.arm.link_pose(&b.world, "link6").unwrap().translation;
    let want = stovsg_robot::model::to_pose(
        &kin.fk_links(&q)
            .unwrap()
            .into_iter()
            .find(|(n, _)| n == "link6")
            .unwrap()
            .1,
    )
    .translation;
    assert!((tcp - want).length() < 1e-4);
    // A trajectory that breaks a limit is refused before anything moves.
    let mut bad = joint_move(&model.joint_names(), &limits, &q, &goal, 0.01);
    bad.points[0].positions[1] = 3.0;
    assert!(b.send_joint_trajectory(bad).is_err());
    // The gripper opens and closes on nothing.
    let fingers = b.gripper_move(0.0, 20.0).unwrap();
    let s = b.gripper_wait(fingers, 2.0).unwrap();
    assert!(s.width < 1e-3 && !s.holding, "{s:?}");
    assert!(b.gripper_move(0.2, 20.0).is_err());
}

#[test]
fn bench_pick_succeeds_at_least_95_percent_with_little_slip() {
    let r = pick_bench::run(&assets(), 100, 7, |_| {}).unwrap();
    let fails: Vec<_> = r
        .results
        .iter()
        .filter(|t| !t.success)
        .map(|t| (t.trial, t.object.clone(), t.failure.clone()))
        .collect();
    assert!(
        r.successes >= 95,
        "{} of 100 succeeded: {fails:?}",
        r.successes
    );
    for t in r.results.iter().filter(|t| t.success) {
        assert!(t.slip < 0.01, "trial {} slipped {} m", t.trial, t.slip);
        assert!(t.placement_error <= 0.02 && t.disturbance <= 0.01);
    }
    // Every graspable kind was tried.
    for kind in pick_bench::GRASPABLE {
        assert!(
            r.results.iter().any(|t| t.object == kind),
            "{kind} never drawn"
        );
    }
}
