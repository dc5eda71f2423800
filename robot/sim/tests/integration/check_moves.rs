//! The scripted xArm checks' moves (`assets/scenes/tabletop_moves.toml`) are free in the tabletop
//! scene: driven in order on the emulator's controller, at the speeds the scripts ask for, no arm
//! link touches anything that is not the robot, no object moves, the controller raises no error
//! and the joints track their trajectories inside the tightest in-motion collision limit. A move
//! into the soda can, which the SDK check and the soak once made, is caught.

use stovsg_robot::xarm::command::Command;
use stovsg_robot_sim::xarm::Controller;
use stovsg_robot_sim::xarm::check_moves::{JointDegrees, radians};
use stovsg_robot_sim::xarm::controller::COLLISION_TRACKING;

/// Joint speed and acceleration (rad/s, rad/s²) of the SDK's `speed=60, mvacc=600` (degrees).
const SDK_SPEED: (f64, f64) = (1.0471975511965976, 10.471975511965976);
/// The SDK check's `speed=30, mvacc=300` to above the can.
const SDK_SLOW: (f64, f64) = (0.5235987755982988, 5.235987755982989);
/// The soak driver's limits (`stovsg_bench::soak`: 1 rad/s, 10 rad/s²).
const DRIVER_SPEED: (f64, f64) = (1.0, 10.0);

/// The non-robot objects' positions, by name.
fn object_positions(c: &Controller) -> Vec<(String, glam::Vec3)> {
    let w = &c.backend.world;
    w.instances()
        .iter()
        .filter(|i| !c.backend.arm.is_robot(i.id))
        .filter_map(|i| Some((i.name.clone(), w.pose(i.id)?.translation)))
        .collect()
}

/// Moves to `goal` and waits for the controller to settle (state 2), checking every physics step
/// that no arm link touches a non-robot body and that no error is raised. `Err` names the step's
/// time, the link and what it touched, or the error.
fn drive(
    c: &mut Controller,
    what: &str,
    goal: &JointDegrees,
    (speed, accel): (f64, f64),
) -> Result<(), String> {
    let mut joints = [0f32; 7];
    for (j, q) in joints.iter_mut().zip(radians(goal)) {
        *j = q as f32;
    }
    let (status, _) = c.handle(&Command::MoveJoint {
        joints,
        speed: speed as f32,
        accel: accel as f32,
        mvtime: 0.0,
        check: None,
    });
    if status != 0 {
        return Err(format!("{what}: the move was refused (status {status})"));
    }
    let dt = c.backend.world.timestep();
    let links: Vec<_> = c.backend.arm.links().to_vec();
    for _ in 0..(20.0 / dt) as usize {
        c.tick();
        for (link, id) in &links {
            let w = &c.backend.world;
            if let Some(o) = w
                .contacts(*id)
                .into_iter()
                .find(|o| !c.backend.arm.is_robot(*o))
            {
                let name = w.instance(o).map_or("?".to_string(), |i| i.name.clone());
                return Err(format!(
                    "{what}: at t = {:.3} s {link} touches {name}",
                    c.sim_time()
                ));
            }
        }
        if c.codes() != (0, 0) {
            return Err(format!("{what}: error/warning {:?}", c.codes()));
        }
        if c.state() == 2 {
            return Ok(());
        }
    }
    Err(format!("{what}: not settled in 20 s"))
}

/// A booted tabletop controller, ready, and its objects' positions once they have settled on the
/// table (2 s: a few are placed a millimetre or two from rest).
fn ready() -> (Controller, Vec<(String, glam::Vec3)>) {
    let mut c = crate::ready_tabletop_controller();
    for _ in 0..(2.0 / c.backend.world.timestep()) as usize {
        c.tick();
    }
    let objects = object_positions(&c);
    (c, objects)
}

/// Asserts the moves' largest tracking error stays inside the in-motion limit of the most
/// sensitive setting, so no sensitivity calls a free move blocked; prints it.
fn tracked_freely(c: &Controller, what: &str) {
    let peak = c.tracking_peak();
    println!("{what}: largest tracking error {peak:.4} rad");
    assert!(
        peak < COLLISION_TRACKING[5],
        "{what}: tracking error {peak} rad"
    );
}

/// Asserts no object moved by more than 1 mm since `before`.
fn nothing_moved(c: &Controller, before: &[(String, glam::Vec3)]) {
    for ((name, p0), (_, p1)) in before.iter().zip(object_positions(c)) {
        assert!((p1 - *p0).length() < 1e-3, "{name} moved from {p0} to {p1}");
    }
}

#[test]
fn the_sdk_checks_free_moves_touch_nothing() {
    let m = crate::tabletop_moves();
    let (mut c, before) = ready();
    drive(&mut c, "above the can", &m.sdk_check.above_can, SDK_SLOW).unwrap();
    for (k, q) in m.sdk_check.free.iter().enumerate() {
        drive(&mut c, &format!("free[{k}] {q:?}"), q, SDK_SPEED).unwrap();
    }
    nothing_moved(&c, &before);
    tracked_freely(&c, "the SDK check's moves");
}

#[test]
fn the_soaks_cycles_touch_nothing() {
    let m = crate::tabletop_moves();
    let (mut c, before) = ready();
    let home: JointDegrees = {
        let q = c.backend.arm.hold_target();
        std::array::from_fn(|k| q[k].to_degrees())
    };
    // A few cycles of each client, as the soak alternates them.
    for round in 0..2 {
        for (who, target, speed) in [
            ("driver", m.soak.driver, DRIVER_SPEED),
            ("sdk", m.soak.sdk, SDK_SPEED),
        ] {
            drive(
                &mut c,
                &format!("round {round}: {who} there"),
                &target,
                speed,
            )
            .unwrap();
            drive(&mut c, &format!("round {round}: {who} back"), &home, speed).unwrap();
        }
    }
    nothing_moved(&c, &before);
    tracked_freely(&c, "the soak's cycles");
}

#[test]
fn a_move_into_the_soda_can_is_caught() {
    // The SDK check's and the soak's old target: the tool 3 cm above the table at the can.
    let (mut c, _) = ready();
    let e = drive(
        &mut c,
        "old target",
        &[10.0, -10.0, -20.0, 0.0, 30.0, 0.0],
        DRIVER_SPEED,
    )
    .unwrap_err();
    assert!(
        e.contains("touches soda_can") || e.contains("touches mug_red"),
        "{e}"
    );
}
