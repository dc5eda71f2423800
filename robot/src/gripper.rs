//! A parallel gripper, in the manner of openrr's `arci` (`Gripper`): a move returns a handle to
//! wait on, and the state says whether the fingers stopped on something.

use crate::error::RobotError;

/// The state of the gripper.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GripperState {
    /// Opening between the finger pads (m).
    pub width: f64,
    /// Commanded width (m).
    pub target: f64,
    /// Whether the fingers stopped short of the target on something (an object is held).
    pub holding: bool,
}

/// A finger move the gripper has started: wait on it with [`Gripper::gripper_wait`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[must_use = "a finger move is finished only when waited on"]
pub struct FingerMotion {
    /// The commanded opening (m).
    pub width: f64,
}

/// A gripper.
pub trait Gripper {
    /// Widest opening of the gripper (m); 0 when there is none.
    fn gripper_max_width(&self) -> f64;

    /// Starts moving the fingers to an opening of `width` metres with at most `max_effort` newtons.
    fn gripper_move(&mut self, width: f64, max_effort: f64) -> Result<FingerMotion, RobotError>;

    /// Waits until the fingers have reached the target of `motion` or stalled on an object.
    fn gripper_wait(
        &mut self,
        motion: FingerMotion,
        timeout: f64,
    ) -> Result<GripperState, RobotError>;

    /// The gripper now.
    fn gripper_state(&mut self) -> Result<GripperState, RobotError>;

    /// Opens fully and waits.
    fn gripper_open(&mut self, max_effort: f64, timeout: f64) -> Result<GripperState, RobotError> {
        let m = self.gripper_move(self.gripper_max_width(), max_effort)?;
        self.gripper_wait(m, timeout)
    }

    /// Closes (on whatever is between the fingers) and waits.
    fn gripper_close(&mut self, max_effort: f64, timeout: f64) -> Result<GripperState, RobotError> {
        let m = self.gripper_move(0.0, max_effort)?;
        self.gripper_wait(m, timeout)
    }
}
