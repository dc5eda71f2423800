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

/// Steps `arm` in `w` for `seconds`; true when it slept at the end of them.
fn run_for(arm: &mut SimArm, w: &mut SimWorld, seconds: f64) -> bool {
    let end = w.time() + seconds;
    while w.time() < end - 1e-9 {
        arm.step(w);
    }
    arm.asleep(w)
}

#[test]
fn the_arm_sleeps_while_it_holds_still_and_wakes_to_move_grip_or_be_touched() {
    use stovsg_sim::{BodyKind, BodyRole, InstanceSpec, Shape};
    let model = RobotModel::xarm6(&assets()).unwrap();
    let mut w = world();
    let home = SkillConfig::default().home;
    let mut arm = SimArm::spawn(&mut w, &model, Pose::IDENTITY, &home).unwrap();
    assert!(!arm.asleep(&w), "a new arm starts awake");
    assert!(
        run_for(&mut arm, &mut w, 1.0),
        "holding home, it sleeps within a second"
    );
    let slept_at = arm.joint_positions(&w);
    // Asleep, it holds exactly where it stopped: no servo work, no drift.
    assert!(run_for(&mut arm, &mut w, 0.5));
    assert_eq!(arm.joint_positions(&w), slept_at);

    // A trajectory wakes it on its first step, and it still ends on its goal.
    let limits = joint_limits(&model, std::f64::consts::PI, 20.0);
    let goal = vec![0.4, 0.0, -1.0, 0.2, 1.2, -0.5];
    let traj = joint_move(&model.joint_names(), &limits, &home, &goal, 0.01);
    let d = traj.duration();
    arm.follow(&w, traj);
    assert!(
        !run_for(&mut arm, &mut w, 1.0 / 240.0),
        "a trajectory wakes it"
    );
    assert!(
        !run_for(&mut arm, &mut w, d),
        "it stays awake while the move runs"
    );
    assert!(
        run_for(&mut arm, &mut w, 1.5),
        "and sleeps once it holds the goal"
    );
    for (q, g) in arm.joint_positions(&w).iter().zip(&goal) {
        assert!((q - g).abs() < 1e-3, "joint at {q}, goal {g}");
    }

    // A gripper command wakes it, and the fingers close.
    arm.command_gripper(0.0, 20.0);
    assert!(
        !run_for(&mut arm, &mut w, 1.0 / 240.0),
        "a gripper command wakes it"
    );
    run_for(&mut arm, &mut w, 2.0);
    assert!(
        arm.gripper_width(&w) < 1e-3,
        "closed: {}",
        arm.gripper_width(&w)
    );
    assert!(run_for(&mut arm, &mut w, 1.0));

    // A box dropped on the sleeping wrist wakes it; the servo holds the pose under the knock and
    // the arm goes back to sleep once all is still.
    let wrist = arm.link_pose(&w, "link6").unwrap().translation;
    let spec = InstanceSpec {
        name: "dropped".into(),
        label: "box".into(),
        synonyms: vec![],
        shape: Shape::Cuboid {
            half: glam::Vec3::splat(0.02),
        },
        colour: [0.5; 3],
        mass: 0.1,
        friction: 0.5,
        body_kind: BodyKind::Dynamic,
        role: BodyRole::Object,
        interior: None,
    };
    let at = Pose::new(
        wrist + glam::Vec3::new(0.0, 0.0, 0.12),
        glam::Quat::IDENTITY,
    );
    w.add_body(spec, at, None).unwrap();
    let mut woke = false;
    for _ in 0..240 {
        arm.step(&mut w);
        woke |= !arm.asleep(&w);
    }
    assert!(woke, "the falling box woke the arm");
    assert!(run_for(&mut arm, &mut w, 3.0), "asleep again once still");
    for (q, g) in arm.joint_positions(&w).iter().zip(&goal) {
        assert!(
            (q - g).abs() < 2e-3,
            "joint at {q} after the knock, goal {g}"
        );
    }
}

#[test]
fn a_gripper_closed_on_a_block_lets_go_as_soon_as_it_is_told_to_open() {
    // Closed on the 5 cm block, the fingers stop at its faces while their setpoint runs on to
    // the closed position. Told to open, they move out from where they are (a real gripper's
    // servo starts from its measured position), not from the setpoint, which would keep
    // squeezing the block until the ramp (8 cm/s per finger) came back past them: 0.3 s here.
    let (mut exec, c, size) = crate::checked_skills::executor();
    exec.approach(c, size).unwrap();
    exec.descend(c, size).unwrap();
    exec.grasp().unwrap();
    let SimBackend { world, arm, .. } = &mut *exec.backend;
    let held = arm.gripper_width(world);
    assert!(
        (held - size[1]).abs() < 0.003,
        "closed on the block at {held} m"
    );
    assert!(arm.grasped(world).is_some(), "both fingers touch it");
    arm.command_gripper(arm.gripper_max_width(), 20.0);
    for _ in 0..12 {
        arm.step(world);
    }
    // 0.05 s: the setpoint has moved 4 mm per finger.
    let w = arm.gripper_width(world);
    assert!(
        w > held + 0.005,
        "0.05 s after the command the fingers open {w} m, from {held} m"
    );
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

/// The most substeps beyond Rapier's base count that any dynamic body among `links` asks for.
fn most_asked(w: &SimWorld, links: &[stovsg_sim::InstanceId]) -> usize {
    links
        .iter()
        .filter_map(|id| w.physics().bodies.get(w.body_handle(*id)?))
        .filter(|b| b.is_dynamic())
        .map(|b| b.additional_solver_iterations())
        .max()
        .unwrap_or(0)
}

/// One step of a free move: the joints, the tool point, and how far each lags its command.
struct FreeStep {
    q: Vec<f64>,
    tcp: glam::Vec3,
    /// Largest joint's distance from the trajectory's command (rad).
    lag: f64,
    /// The tool point's distance from where FK puts it at the command (m).
    tcp_lag: f32,
}

/// Every step of a free move (home to a goal and back at the xArm's full joint speed, nothing
/// near the arm once the objects sleep), on a world whose chains near nothing take `free`
/// substeps; and the most substeps an arm link asked for beyond Rapier's base count.
fn free_move(free: usize) -> (Vec<FreeStep>, usize) {
    let model = RobotModel::xarm6(&assets()).unwrap();
    let kin = Kinematics::new(&model);
    let mut scene = Scene::load(&assets().join("scenes/tabletop.toml")).unwrap();
    scene.robot = None;
    scene.physics.free_chain_iterations = Some(free);
    let mut w = SimWorld::from_scene(&scene).unwrap();
    let home = SkillConfig::default().home;
    let mut arm = SimArm::spawn(&mut w, &model, Pose::IDENTITY, &home).unwrap();
    // The objects settle and sleep first: while any of them is awake, Rapier solves every awake
    // body together on the most substeps any asks for.
    run_for(&mut arm, &mut w, 1.5);
    let limits = joint_limits(&model, std::f64::consts::PI, 20.0);
    let goal = vec![0.5, 0.1, -1.2, 0.3, 1.1, -0.7];
    let links: Vec<_> = arm.links().iter().map(|(_, id)| *id).collect();
    let mut path = Vec::new();
    let mut asked = 0;
    for (from, to) in [(&home, &goal), (&goal, &home)] {
        let traj = joint_move(&model.joint_names(), &limits, from, to, 0.01);
        let steps = ((traj.duration() + 0.5) * 240.0).round() as usize;
        arm.follow(&w, traj);
        for _ in 0..steps {
            arm.step(&mut w);
            let command = match arm.trajectory() {
                Some((t, start)) => t.sample(w.time() - start).0,
                None => to.clone(),
            };
            let q = arm.joint_positions(&w);
            // The tool point: 17.2 cm out along the gripper body's z (the URDF's `tcp_joint`).
            let g = arm.link_pose(&w, "gripper_base").unwrap();
            let tcp = g.translation + g.rotation * glam::Vec3::new(0.0, 0.0, 0.172);
            let want = stovsg_robot::model::to_pose(&kin.fk(&command).unwrap()).translation;
            path.push(FreeStep {
                lag: max_abs(&q, &command),
                q,
                tcp,
                tcp_lag: (tcp - want).length(),
            });
            asked = asked.max(most_asked(&w, &links));
        }
    }
    (path, asked)
}

#[test]
fn a_free_arm_on_one_substep_stays_close_to_its_path_on_four_and_stops_where_it_does() {
    // Substeps are for contacts. Through free space the arm only follows its joint motors, which
    // Rapier solves implicitly: on one substep (the default) instead of four, with the
    // trajectory sampled earlier by the difference in the implicit update's lead
    // (`substep_lead` in sim_arm.rs), the servo follows its command a little differently while
    // it moves (measured: up to 1.1 mrad and 0.6 mm apart at the xArm's full joint speed, where
    // the servo lags up to 8.2 mrad and 4.4 mm; without the earlier sample 5.6 mrad and 2.7 mm
    // on one substep, 1.8 mrad and 0.9 mm on two), and it comes to rest on the same pose.
    let default = stovsg_sim::scene::PhysicsSpec::default().free_chain_substeps();
    assert_eq!(default, 1);
    let (full, asked_full) = free_move(4);
    let (free, asked_free) = free_move(default);
    assert_eq!(full.len(), free.len());
    assert_eq!(
        asked_full, 0,
        "with every body on 4 substeps nothing asks for more"
    );
    assert_eq!(
        asked_free, 0,
        "no link comes near anything on the way: one substep"
    );
    let peak = |f: &dyn Fn(&FreeStep, &FreeStep) -> f64| {
        full.iter()
            .zip(&free)
            .map(|(a, b)| f(a, b))
            .fold(0.0, f64::max)
    };
    let joint = peak(&|a, b| max_abs(&a.q, &b.q));
    let tcp = peak(&|a, b| (a.tcp - b.tcp).length() as f64);
    let lag = peak(&|a, _| a.lag);
    let tcp_lag = peak(&|a, _| a.tcp_lag as f64);
    // At rest: the last step of each of the two moves.
    let rest = [full.len() / 2 - 1, full.len() - 1];
    let rest_joint = rest
        .iter()
        .map(|&k| max_abs(&full[k].q, &free[k].q))
        .fold(0.0, f64::max);
    let rest_tcp = rest
        .iter()
        .map(|&k| (full[k].tcp - free[k].tcp).length())
        .fold(0.0, f32::max);
    eprintln!(
        "one substep against four: joints up to {joint:.5} rad apart (the servo lags up to \
         {lag:.4} rad), the tool point up to {tcp:.5} m (lagging up to {tcp_lag:.4} m); at rest \
         {rest_joint:.1e} rad and {rest_tcp:.1e} m apart"
    );
    // While moving: under a fifth of how far the servo is from its command (one substep without
    // the earlier sample, or two, is over it).
    assert!(joint < lag / 5.0, "joints {joint} rad apart, lag {lag} rad");
    assert!(
        tcp < tcp_lag / 5.0,
        "tool point {tcp} m apart, lag {tcp_lag} m"
    );
    // At rest after each move: the same pose, to 10 µm and 10 µrad.
    for k in rest {
        let (a, b) = (&full[k], &free[k]);
        assert!(
            max_abs(&a.q, &b.q) < 1e-5,
            "at rest {} rad apart",
            max_abs(&a.q, &b.q)
        );
        assert!(
            (a.tcp - b.tcp).length() < 1e-5,
            "at rest {} m apart",
            (a.tcp - b.tcp).length()
        );
    }
}

fn max_abs(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn an_arm_link_that_touches_the_table_gets_every_substep_back() {
    // Rapier gives a component of contacts and joints the most substeps any of its bodies asks
    // for, and leaves fixed bodies out of components: so a link touching the table asks itself.
    let model = RobotModel::xarm6(&assets()).unwrap();
    let mut scene = Scene::load(&assets().join("scenes/tabletop.toml")).unwrap();
    scene.robot = None;
    scene.objects.clear();
    assert_eq!(scene.physics.free_chain_substeps(), 1, "the default");
    let mut w = SimWorld::from_scene(&scene).unwrap();
    let home = SkillConfig::default().home;
    let mut arm = SimArm::spawn(&mut w, &model, Pose::IDENTITY, &home).unwrap();
    let limits = joint_limits(&model, 1.0, 10.0);
    // Link6 3 cm below the table top: the gripper meets the table on the way.
    let into_table = [0.0, 0.866003, -0.851783, -0.000514, -0.01422, 0.000417];
    arm.follow(
        &w,
        joint_move(&model.joint_names(), &limits, &home, &into_table, 0.01),
    );
    let links: Vec<_> = arm.links().iter().map(|(_, id)| *id).collect();
    let table = w.table();
    let mut first_touch = None;
    let mut free_steps = 0;
    let mut near_steps = 0;
    // How near the arm's moving links are to the table (m), before each step.
    let nearest = |w: &SimWorld| {
        let p = w.physics();
        let t = &p.colliders[w.collider_handle(table).unwrap()];
        links
            .iter()
            .filter(|id| {
                w.body_handle(**id)
                    .is_some_and(|h| p.bodies[h].is_dynamic())
            })
            .filter_map(|id| p.colliders.get(w.collider_handle(*id)?))
            .map(|c| {
                stovsg_sim::rapier3d::parry::query::distance(
                    c.position(),
                    c.shape(),
                    t.position(),
                    t.shape(),
                )
                .unwrap()
                .distance
            })
            .fold(f32::INFINITY, f32::min)
    };
    for k in 0..240 * 6 {
        let d = nearest(&w);
        arm.step(&mut w);
        let touching = links.iter().any(|id| w.contacts(*id).contains(&table));
        if touching && first_touch.is_none() {
            first_touch = Some(k);
        }
        if first_touch.is_some_and(|f| k > f) {
            // From the step after the first touch on, the chain asks for the other 3.
            assert_eq!(
                most_asked(&w, &links),
                3,
                "step {k}: touching the table on fewer substeps"
            );
        } else if first_touch.is_none() {
            if most_asked(&w, &links) == 0 {
                free_steps += 1;
            } else {
                // Before the touch, only a link within `CHAIN_NEAR` of the table asks.
                assert!(
                    d <= stovsg_sim::world::CHAIN_NEAR,
                    "step {k}: asked for more {d} m from the table"
                );
                near_steps += 1;
            }
        }
    }
    let first_touch = first_touch.expect("the gripper never met the table");
    // Before that, the chain was on one substep until a link came near the table, and it took
    // every substep for a few steps before the touch.
    assert_eq!(free_steps + near_steps, first_touch);
    assert!(
        near_steps >= 1 && free_steps > first_touch / 2,
        "{near_steps} of the {first_touch} steps before the touch near the table"
    );
}
