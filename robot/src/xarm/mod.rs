//! The UFACTORY xArm controller's native TCP protocol (`../shared/reference/xarm-protocol.md`),
//! both sides of it:
//! - [`wire`]: command-port framing; [`command`]: registers and parameter encodings;
//!   [`report`]: the report streams; [`gripper`]: the gripper's Modbus registers;
//! - [`driver`]: [`XArmDriver`], the real-hardware driver behind [`crate::RobotBackend`];
//! - [`controller`] and [`emulator`]: a controller emulator fronting the simulated arm, which
//!   our driver and UFACTORY's own Python SDK can drive; [`pick`]: the pick-and-place benchmark
//!   trials through it.
//!
//! SI units inside (rad, m, s); radians and millimetres only at the wire.

pub mod command;
pub mod controller;
pub mod driver;
pub mod emulator;
pub mod gripper;
pub mod pick;
pub mod report;
pub mod wire;

pub use controller::Controller;
pub use driver::{DriverConfig, XArmDriver, XArmError};
pub use emulator::{Emulator, EmulatorConfig};
pub use report::{Report, ReportKind};
