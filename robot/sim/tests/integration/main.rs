//! The simulated robot's integration tests, in one test binary.

mod sim_arm;
mod xarm_collision;
mod xarm_controller;
mod xarm_emulator;
