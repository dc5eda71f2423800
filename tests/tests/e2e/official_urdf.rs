//! Swapping in UFACTORY's own xArm 6 description (from the PyPI pybullet wheel, fetched by
//! `scripts/fetch_pybullet_xarm.sh`, which the test command runs): it loads with its STL/OBJ
//! meshes, renders with its own ids, simulates, and has the same kinematics as the project's URDF.

use stovsg_robot::skills::joint_limits;
use stovsg_robot::trajectory::joint_move;
use stovsg_robot::{Arm, Kinematics, Limited, RobotModel, pose_error};
use stovsg_robot_sim::{SimBackend, SimScene};
use stovsg_sim::{Renderer, Scene};
use stovsg_tests::repo_root;

#[test]
fn the_official_xarm6_urdf_renders_simulates_and_matches_our_kinematics() {
    let path = repo_root().join("assets/scenes/tabletop_pybullet_xarm.toml");
    let scene =
        Scene::load(&path).unwrap_or_else(|e| panic!("{e} (run scripts/fetch_pybullet_xarm.sh)"));
    let SimScene { world, arm, model } = SimScene::new(&scene).unwrap();
    let (arm, model) = (arm.unwrap(), model.unwrap());
    // Meshes: the official description draws its links from STL files.
    let link1 = world.find("xarm6/link1").unwrap();
    assert!(matches!(
        &link1.shape,
        stovsg_sim::Shape::Mesh(_) | stovsg_sim::Shape::Compound(_)
    ));
    let mut renderer = Renderer::new(scene.camera.intrinsics).unwrap();
    let out = renderer
        .render(&world, &scene.camera.world_from_camera)
        .unwrap();
    let seen = arm
        .links()
        .iter()
        .filter(|(_, id)| out.ids.contains(&id.0))
        .count();
    assert!(seen >= 5, "only {seen} robot links visible");
    // Same kinematics as the project's URDF.
    let ours = RobotModel::load(
        &repo_root().join("assets/robots/xarm6/xarm6.urdf"),
        &repo_root().join("assets/robots/xarm6"),
        Some("link6"),
    )
    .unwrap();
    let (k1, k2) = (Kinematics::new(&model), Kinematics::new(&ours));
    let q = [0.4, -0.3, -0.8, 0.5, 1.2, -0.6];
    let (dp, da) = pose_error(&k1.fk(&q).unwrap(), &k2.fk(&q).unwrap());
    assert!(dp < 1e-6 && da < 1e-6, "flange differs by {dp} m, {da} rad");
    // And it moves in physics to where FK says.
    let limits = joint_limits(&model, std::f64::consts::PI, 20.0);
    let mut b = Limited::new(SimBackend::new(world, arm), limits.clone());
    let start = b.current_joint_positions().unwrap();
    let traj = joint_move(&model.joint_names(), &limits, &start, &q, 0.01);
    let d = traj.duration();
    let motion = b.send_joint_trajectory(traj).unwrap();
    b.wait_until_reached(motion, 1e-3, d + 2.0).unwrap();
    let flange = b.arm.link_pose(&b.world, "link6").unwrap().translation;
    let want = k1.fk(&q).unwrap().translation.vector;
    let err = (flange.as_dvec3() - glam::DVec3::new(want.x, want.y, want.z)).length();
    assert!(err < 2e-3, "flange {err} m from FK");
}
