//! The UFACTORY xArm controller's native TCP protocol (`../shared/reference/xarm-protocol.md`),
//! both sides of it:
//! - [`wire`]: command-port framing; [`command`]: registers and parameter encodings;
//!   [`report`]: the report streams; [`gripper`]: the gripper's Modbus registers;
//! - [`driver`]: [`XArmDriver`], the real-hardware driver, an [`crate::Arm`] with a [`crate::Gripper`].
//!
//! The other side, a controller emulator fronting the simulated arm (which this driver and
//! UFACTORY's own Python SDK can drive), is in `stovsg-robot-sim` (`robot/sim`), so this crate
//! builds without the simulator.
//!
//! SI units inside (rad, m, s); radians and millimetres only at the wire.

pub mod command;
pub mod driver;
pub mod gripper;
pub mod report;
pub mod wire;

pub use driver::{DriverConfig, XArmDriver, XArmError};
pub use report::{Report, ReportKind};
