//! The link to the arm, faulted: the xArm driver against the emulator through [`FaultProxy`].
//! Each fault ends in a recovery or a typed error, never a hang or a panic, and when the driver
//! gives up the arm has been commanded to stop:
//!
//! | fault | outcome | when (request timeout 300 ms) |
//! |---|---|---|
//! | 15 ms delay + up to 25 ms jitter per chunk | moves complete | slower round trips |
//! | answers written one byte at a time | moves complete | slower round trips |
//! | both connections cut mid-move | `Controller` error "connection lost"; stopped over a new connection | at once |
//! | both connections black-holed mid-move (half-open) | `Controller` error "no answer"; stopped over a new connection | one request timeout |
//! | report stream stalled mid-move | `Controller` error "no report frame for 4 s"; stopped | 4 s |
//!
//! Every driver call runs under a guard that fails the test if it has not returned in 30 s.

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use stovsg_robot::skills::joint_limits;
use stovsg_robot::trajectory::joint_move;
use stovsg_robot::xarm::driver::{DriverConfig, XArmDriver};
use stovsg_robot::{Arm, Gripper, RobotError, RobotModel};
use stovsg_robot_sim::sim_backend::max_error;
use stovsg_robot_sim::xarm::Controller;
use stovsg_robot_sim::xarm::emulator::{Emulator, EmulatorConfig};

use crate::fault_proxy::FaultProxy;

fn assets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets")
}

/// The tabletop's emulator at real time, a proxy in front of it, and the arm's model.
fn setup() -> (Emulator, FaultProxy, RobotModel) {
    let c = Controller::from_scene(&assets().join("scenes/tabletop.toml")).unwrap();
    let em = Emulator::start(
        c,
        &EmulatorConfig {
            port: 0,
            report_port: 0,
            time_scale: 1.0,
            ..EmulatorConfig::default()
        },
    )
    .unwrap();
    let proxy = FaultProxy::start(em.command_addr, em.report_addr, 7);
    (em, proxy, RobotModel::xarm6(&assets()).unwrap())
}

fn driver_config(p: &FaultProxy) -> DriverConfig {
    DriverConfig {
        port: p.command_addr.port(),
        report_port: p.report_addr.port(),
        timeout: Duration::from_millis(300),
        ..DriverConfig::new("127.0.0.1")
    }
}

/// Runs `f` on a thread; panics if it has not returned within 30 s (a hang).
fn guarded<T: Send + 'static>(what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(Duration::from_secs(30))
        .unwrap_or_else(|_| panic!("{what}: no return within 30 s"))
}

/// Home turned by 10°, 10°, 20° and 30° on four joints, up and away: free of the table and the
/// objects (link6 at 0.66 m). These used to be the absolute joint values, a pose that drove the
/// gripper into the standard scene's soda can; whether the arm then pushed through or was held
/// short of the goal (C31) came down to the contact's details.
fn free_target() -> Vec<f64> {
    let home = stovsg_robot::SkillConfig::default().home;
    [10.0f64, -10.0, -20.0, 0.0, 30.0, 0.0]
        .iter()
        .zip(&home)
        .map(|(d, h)| h + d.to_radians())
        .collect()
}

/// A move that ends within 0.5° of its goal.
fn move_and_check(mut d: XArmDriver, model: &RobotModel, goal: Vec<f64>) -> XArmDriver {
    let limits = joint_limits(model, 1.0, 10.0);
    let q0 = d.current_joint_positions().unwrap();
    let traj = joint_move(&d.joint_names(), &limits, &q0, &goal, 0.01);
    let m = d.send_joint_trajectory(traj).unwrap();
    d.wait_until_reached(m, 0.5f64.to_radians(), 20.0).unwrap();
    let q = d.current_joint_positions().unwrap();
    let off = max_error(&q, &goal);
    assert!(off < 0.5f64.to_radians(), "ended {off} rad from the goal");
    d
}

#[test]
fn delay_and_jitter_slow_the_link_but_moves_complete() {
    let (_em, proxy, model) = setup();
    proxy.set(|f| {
        f.delay = Duration::from_millis(15);
        f.jitter = Duration::from_millis(25);
    });
    let cfg = driver_config(&proxy);
    guarded("delay and jitter", move || {
        let mut d = XArmDriver::connect(cfg, &model).unwrap();
        let t = Instant::now();
        for _ in 0..10 {
            d.current_joint_positions().unwrap();
        }
        println!(
            "round trip with 15 ms + up to 25 ms each way: {:.1} ms",
            t.elapsed().as_secs_f64() * 100.0
        );
        move_and_check(d, &model, free_target());
    });
}

#[test]
fn answers_split_into_single_bytes_are_reassembled() {
    let (_em, proxy, model) = setup();
    proxy.set(|f| f.split = true);
    let cfg = driver_config(&proxy);
    guarded("split answers", move || {
        let d = XArmDriver::connect(cfg, &model).unwrap();
        let mut d = move_and_check(d, &model, free_target());
        let g = d.gripper_state().unwrap();
        assert!(g.width >= 0.0 && g.width <= d.gripper_max_width() + 1e-6);
    });
}

/// What a fault in the middle of a long, slow move (j1 through 2.4 rad at 0.3 rad/s, about 8 s)
/// gives: the wait's result, how long after the fault it came, and the emulator's view of the
/// arm 0.5 s after that: (state, queued moves, joint travel during that 0.5 s, distance from the
/// goal).
fn fault_mid_move(
    fault: impl FnOnce(&FaultProxy),
) -> (Result<(), RobotError>, Duration, (u8, usize, f64, f64)) {
    let (em, proxy, model) = setup();
    let cfg = driver_config(&proxy);
    let (tx, rx) = mpsc::channel();
    let worker = std::thread::spawn(move || {
        let mut d = XArmDriver::connect(cfg, &model).unwrap();
        let limits = joint_limits(&model, 0.3, 1.0);
        let q0 = d.current_joint_positions().unwrap();
        let mut goal = q0.clone();
        goal[0] += 2.4;
        let traj = joint_move(&d.joint_names(), &limits, &q0, &goal, 0.01);
        let m = d.send_joint_trajectory(traj).unwrap();
        tx.send(goal).unwrap();
        let r = d.wait_until_reached(m, 0.01, 30.0);
        (r, Instant::now())
    });
    let goal = rx.recv_timeout(Duration::from_secs(10)).unwrap();
    std::thread::sleep(Duration::from_millis(800));
    let at = Instant::now();
    fault(&proxy);
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(worker.join());
    });
    let (r, done) = rx
        .recv_timeout(Duration::from_secs(30))
        .expect("the driver hung")
        .expect("the driver panicked");
    let after = done - at;
    let joints = |c: &mut Controller| c.backend.current_joint_positions().unwrap();
    let q1 = em.with_controller(joints);
    std::thread::sleep(Duration::from_millis(500));
    let (state, q2) = em.with_controller(|c| (c.state(), joints(c)));
    let queued = em.with_controller(|c| {
        let (_, d) = c.handle(&stovsg_robot::xarm::command::Command::GetCmdnum);
        u16::from_be_bytes([d[0], d[1]]) as usize
    });
    let view = (state, queued, max_error(&q1, &q2), max_error(&q2, &goal));
    println!(
        "result {r:?} {:.2} s after the fault; arm {view:?}",
        after.as_secs_f64()
    );
    (r, after, view)
}

/// The arm stopped short of its goal and stays there.
fn assert_stopped((state, queued, travel, from_goal): (u8, usize, f64, f64)) {
    assert_ne!(state, 1, "still moving (state 1)");
    assert_eq!(queued, 0, "moves still queued");
    assert!(travel < 0.01, "moved {travel} rad in the 0.5 s after");
    assert!(
        from_goal > 0.5,
        "reached the goal: not stopped ({from_goal} rad short)"
    );
}

#[test]
fn a_link_cut_mid_move_is_a_typed_error_and_the_arm_is_stopped() {
    let (r, _, view) = fault_mid_move(FaultProxy::cut_existing);
    match r {
        Err(RobotError::Controller(msg)) => assert!(msg.contains("connection lost"), "{msg}"),
        other => panic!("expected a lost connection, got {other:?}"),
    }
    assert_stopped(view);
}

#[test]
fn a_half_open_link_times_out_and_the_arm_is_stopped() {
    let (r, _, view) = fault_mid_move(FaultProxy::black_hole_existing);
    match r {
        Err(RobotError::Controller(msg)) => assert!(msg.contains("no answer"), "{msg}"),
        other => panic!("expected a timeout, got {other:?}"),
    }
    assert_stopped(view);
}

#[test]
fn a_stalled_report_stream_is_a_typed_error_and_the_arm_is_stopped() {
    let (r, _, view) = fault_mid_move(|p| p.set(|f| f.stall_reports = true));
    match r {
        Err(RobotError::Controller(msg)) => assert!(msg.contains("no report frame"), "{msg}"),
        other => panic!("expected a stalled report stream, got {other:?}"),
    }
    assert_stopped(view);
}
