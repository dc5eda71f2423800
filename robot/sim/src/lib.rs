//! # stovsg-robot-sim
//!
//! The robot on the simulator's side of the line `stovsg-robot` draws: the xArm 6 built from its
//! URDF as a Rapier multibody with force-limited finger motors ([`SimArm`]), the robot backend
//! over it ([`SimBackend`]) with the controller's blocked-motion check ([`blocked`]), a scene's arm ready to step ([`SimScene`]), an emulator of the xArm
//! controller's native TCP protocol in front of it ([`xarm`]), and the pick-and-place benchmark
//! ([`pick_bench`]). A real deployment needs none of this; `stovsg-robot` builds without it.

pub mod blocked;
pub mod judge;
pub mod pick_bench;
pub mod scene_robot;
pub mod sim_arm;
pub mod sim_backend;
pub mod xarm;

pub use scene_robot::SimScene;
pub use sim_arm::{ArmGains, SimArm};
pub use sim_backend::SimBackend;
