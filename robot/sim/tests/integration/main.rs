//! The simulated robot's integration tests, in one test binary.

mod check_moves;
mod checked_skills;
mod fault_proxy;
mod sim_arm;
mod sim_blocked;
mod xarm_collision;
mod xarm_controller;
mod xarm_emulator;
mod xarm_faults;

/// The standard tabletop's controller, booted, motors enabled and in state 0: ready to move.
fn ready_tabletop_controller() -> stovsg_robot_sim::xarm::controller::Controller {
    use stovsg_robot::xarm::command::Command;
    let scene =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/tabletop.toml");
    let mut c = stovsg_robot_sim::xarm::controller::Controller::from_scene(&scene).unwrap();
    c.handle(&Command::MotionEnable {
        servo: 8,
        enable: true,
    });
    c.handle(&Command::SetState(0));
    c
}

/// The scripted checks' poses in the tabletop scene (`assets/scenes/tabletop_moves.toml`).
fn tabletop_moves() -> stovsg_robot_sim::xarm::check_moves::CheckMoves {
    use stovsg_robot_sim::xarm::check_moves::CheckMoves;
    let assets = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets");
    CheckMoves::load(&assets.join(CheckMoves::ASSET)).unwrap()
}
