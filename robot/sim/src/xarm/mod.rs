//! The xArm controller emulated in front of the simulated arm, speaking the protocol of
//! [`stovsg_robot::xarm`]: [`controller`] (the state machine, motion queue, status byte, reports
//! and gripper registers, stepped by the caller) and [`emulator`] (its TCP sockets), which our
//! driver and UFACTORY's own Python SDK can drive; [`pick`]: the pick-and-place benchmark trials
//! through it; [`check_moves`]: the joint poses the scripted checks move through in the
//! tabletop scene.

pub mod check_moves;
pub mod controller;
pub mod emulator;
pub mod pick;

pub use controller::Controller;
pub use emulator::{Emulator, EmulatorConfig};
