//! An arm commanded by joint trajectories, in the manner of openrr's `arci`
//! (`JointTrajectoryClient`) and ROS `FollowJointTrajectory`: sending returns a handle to wait on.
//! The simulated arm and the xArm driver implement it; nothing above it knows which it drives.

use crate::error::RobotError;
use crate::trajectory::JointTrajectory;

/// A trajectory the arm has started to follow: wait on it with [`Arm::wait_until_reached`].
#[derive(Clone, Debug, PartialEq)]
#[must_use = "a motion is finished only when waited on"]
pub struct Motion {
    /// Its goal (rad), the trajectory's last point.
    pub goal: Vec<f64>,
    /// Its duration (s).
    pub duration: f64,
}

impl Motion {
    /// The handle of `trajectory`.
    pub fn of(trajectory: &JointTrajectory) -> Self {
        Self {
            goal: trajectory.goal().map(<[f64]>::to_vec).unwrap_or_default(),
            duration: trajectory.duration(),
        }
    }
}

/// An arm commanded by joint trajectories.
pub trait Arm {
    /// Names of the arm joints, in the order of every position vector.
    fn joint_names(&self) -> Vec<String>;

    /// Current joint positions (rad).
    fn current_joint_positions(&mut self) -> Result<Vec<f64>, RobotError>;

    /// Starts following a trajectory (replacing any in progress) and returns at once. The
    /// trajectory is not checked against limits here: wrap the arm in [`crate::Limited`].
    fn send_joint_trajectory(&mut self, trajectory: JointTrajectory) -> Result<Motion, RobotError>;

    /// Waits until `motion` has ended and every joint is within `tolerance` (rad) of its goal, or
    /// `timeout` seconds have passed since the call.
    fn wait_until_reached(
        &mut self,
        motion: Motion,
        tolerance: f64,
        timeout: f64,
    ) -> Result<(), RobotError>;

    /// Stops motion now: the arm holds where it is.
    fn stop(&mut self) -> Result<(), RobotError>;

    /// Clears a latched fault (a collision stop, [`RobotError::Collision`]) so the arm moves
    /// again: on the xArm, `clean_error`, enable and state 0. Arms that latch no faults (the
    /// simulated one stops and is ready at once) do nothing.
    fn clear_fault(&mut self) -> Result<(), RobotError> {
        Ok(())
    }
}
