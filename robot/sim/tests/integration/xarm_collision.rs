//! Blocked motion as the controller reports it: a joint move into the table stops the arm with
//! C31 (error 31, state 4, the error bit in every answer) and motion is refused until the error is
//! cleared, the motors enabled and the state set to 0; a free move reaches its goal as before.

use stovsg_robot::xarm::command::Command;
use stovsg_robot::xarm::wire::STATUS_ERROR;
use stovsg_robot_sim::xarm::controller::{
    COLLISION_TRACKING, Controller, ERROR_COLLISION, SETTLE_TOLERANCE,
};

fn booted() -> Controller {
    crate::ready_tabletop_controller()
}

fn move_to(c: &mut Controller, q: [f32; 6]) -> u8 {
    let mut joints = [0.0; 7];
    joints[..6].copy_from_slice(&q);
    c.handle(&Command::MoveJoint {
        joints,
        speed: 1.0,
        accel: 10.0,
        mvtime: 0.0,
        check: None,
    })
    .0
}

/// Ticks until the arm is idle (state 2) or stopped (state 4), at most 20 s simulated.
fn run(c: &mut Controller) {
    let t0 = c.sim_time();
    c.tick();
    while c.state() == 1 && c.sim_time() - t0 < 20.0 {
        c.tick();
    }
}

fn joints(c: &mut Controller) -> Vec<f64> {
    let (_, d) = c.handle(&Command::GetJointPos(None));
    d.chunks_exact(4)
        .take(6)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64)
        .collect()
}

/// Reachable without contact: link6 30 cm above the table, pointing down.
const FREE: [f32; 6] = [0.0, -0.046854, -0.672063, 0.0, 0.718917, 0.0];
/// Link6 3 cm below the table top: the gripper meets the table on the way.
const INTO_TABLE: [f32; 6] = [0.0, 0.866003, -0.851783, -0.000514, -0.01422, 0.000417];

#[test]
fn a_move_into_the_table_stops_with_c31_until_cleared() {
    let mut c = booted();
    // From home, a move with the wrist turning (the soak's driver target, which touches nothing:
    // `check_moves`) ends on its goal.
    let moves = crate::tabletop_moves();
    move_to(&mut c, moves.soak.driver.map(|d| (d as f32).to_radians()));
    run(&mut c);
    assert_eq!(
        (c.state(), c.codes().0),
        (2, 0),
        "peak {}",
        c.tracking_peak()
    );
    println!(
        "wrist move from home: tracking peak {:.4} rad",
        c.tracking_peak()
    );
    assert_eq!(move_to(&mut c, FREE) & STATUS_ERROR, 0);
    run(&mut c);
    assert_eq!((c.state(), c.codes().0), (2, 0), "the free move");
    let peak = c.tracking_peak();
    println!("then to FREE: tracking peak {peak:.4} rad");
    assert!(
        peak < COLLISION_TRACKING[3],
        "free moves stay inside the limit"
    );
    let q = joints(&mut c);
    for (a, b) in q.iter().zip(FREE) {
        assert!(
            (a - b as f64).abs() < 0.5f64.to_radians(),
            "free move reached {q:?}"
        );
    }

    move_to(&mut c, INTO_TABLE);
    run(&mut c);
    assert_eq!(c.state(), 4, "a blocked arm stops in state 4");
    assert_eq!(c.codes().0, ERROR_COLLISION);
    let (status, _) = c.handle(&Command::GetState);
    assert_ne!(
        status & STATUS_ERROR,
        0,
        "every answer carries the error bit"
    );
    // Refused while the error stands: the move is answered with the error bit, not queued, and
    // the arm stays stopped.
    let status = move_to(&mut c, FREE);
    assert_ne!(status & STATUS_ERROR, 0);
    for _ in 0..200 {
        c.tick();
    }
    assert_eq!(c.handle(&Command::GetCmdnum).1, vec![0, 0]);
    assert_eq!((c.state(), c.codes().0), (4, ERROR_COLLISION));
    // Cleared, enabled, state 0: free moves work again and reach their target within 0.5°.
    c.handle(&Command::CleanError);
    c.handle(&Command::MotionEnable {
        servo: 8,
        enable: true,
    });
    c.handle(&Command::SetState(0));
    assert_eq!(c.codes().0, 0);
    move_to(&mut c, FREE);
    run(&mut c);
    assert_eq!((c.state(), c.codes().0), (2, 0));
    let q = joints(&mut c);
    for (a, b) in q.iter().zip(FREE) {
        assert!(
            (a - b as f64).abs() < 0.5f64.to_radians(),
            "after clearing: {q:?}"
        );
    }
}

#[test]
fn with_the_check_off_a_blocked_move_ends_short_of_its_goal() {
    let mut c = booted();
    c.handle(&Command::Other {
        register: stovsg_robot::xarm::command::reg::SET_COLLIS_SENS,
        params: vec![0],
    });
    assert_eq!(c.collision_sensitivity(), 0);
    move_to(&mut c, INTO_TABLE);
    run(&mut c);
    assert_eq!((c.state(), c.codes().0), (2, 0));
    let q = joints(&mut c);
    let short = q
        .iter()
        .zip(INTO_TABLE)
        .map(|(a, b)| (a - b as f64).abs())
        .fold(0.0, f64::max);
    assert!(
        short > 10.0 * SETTLE_TOLERANCE,
        "the table held the arm {short} rad short"
    );
}
