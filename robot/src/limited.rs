//! Any arm, with its trajectories checked against joint limits once, before they are sent: the
//! one place joint limits are enforced (the skill executor wraps every arm it drives in it). The
//! gripper passes through: its stroke is the gripper's own to check.

use crate::arm::{Arm, Motion};
use crate::error::RobotError;
use crate::gripper::{FingerMotion, Gripper, GripperState};
use crate::limits::JointLimit;
use crate::trajectory::JointTrajectory;

/// An arm (and its gripper) behind a limits check.
pub struct Limited<R> {
    inner: R,
    limits: Vec<JointLimit>,
}

impl<R> Limited<R> {
    /// Wraps `inner`; every trajectory must name its joints and keep within `limits`.
    pub fn new(inner: R, limits: Vec<JointLimit>) -> Self {
        Self { inner, limits }
    }

    /// The limits checked.
    pub fn limits(&self) -> &[JointLimit] {
        &self.limits
    }

    /// The wrapped arm.
    pub fn into_inner(self) -> R {
        self.inner
    }
}

impl<R> std::ops::Deref for Limited<R> {
    type Target = R;
    fn deref(&self) -> &R {
        &self.inner
    }
}

impl<R> std::ops::DerefMut for Limited<R> {
    fn deref_mut(&mut self) -> &mut R {
        &mut self.inner
    }
}

impl<R: Arm> Arm for Limited<R> {
    fn joint_names(&self) -> Vec<String> {
        self.inner.joint_names()
    }

    fn current_joint_positions(&mut self) -> Result<Vec<f64>, RobotError> {
        self.inner.current_joint_positions()
    }

    fn send_joint_trajectory(&mut self, trajectory: JointTrajectory) -> Result<Motion, RobotError> {
        let expected = self.inner.joint_names();
        if trajectory.joint_names != expected {
            return Err(RobotError::JointNames {
                expected,
                got: trajectory.joint_names.clone(),
            });
        }
        trajectory.validate(&self.limits)?;
        self.inner.send_joint_trajectory(trajectory)
    }

    fn wait_until_reached(
        &mut self,
        motion: Motion,
        tolerance: f64,
        timeout: f64,
    ) -> Result<(), RobotError> {
        self.inner.wait_until_reached(motion, tolerance, timeout)
    }

    fn stop(&mut self) -> Result<(), RobotError> {
        self.inner.stop()
    }

    fn clear_fault(&mut self) -> Result<(), RobotError> {
        self.inner.clear_fault()
    }
}

impl<R: Gripper> Gripper for Limited<R> {
    fn gripper_max_width(&self) -> f64 {
        self.inner.gripper_max_width()
    }

    fn gripper_move(&mut self, width: f64, max_effort: f64) -> Result<FingerMotion, RobotError> {
        self.inner.gripper_move(width, max_effort)
    }

    fn gripper_wait(
        &mut self,
        motion: FingerMotion,
        timeout: f64,
    ) -> Result<GripperState, RobotError> {
        self.inner.gripper_wait(motion, timeout)
    }

    fn gripper_state(&mut self) -> Result<GripperState, RobotError> {
        self.inner.gripper_state()
    }
}
