//! The robot-backend trait, modelled on openrr's `arci` (`JointTrajectoryClient`, `Gripper`) and
//! ROS `FollowJointTrajectory`: the simulated arm and the real xArm driver both implement it, and
//! nothing above it knows which one it drives.

use crate::trajectory::{JointTrajectory, TrajectoryError};

/// Errors a backend reports.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    /// The trajectory was refused before anything moved.
    #[error("trajectory refused: {0}")]
    Trajectory(#[from] TrajectoryError),
    /// The joint names of a trajectory do not match the arm's.
    #[error("trajectory joints {got:?} do not match the arm's {expected:?}")]
    JointNames {
        /// The arm's joints.
        expected: Vec<String>,
        /// The trajectory's.
        got: Vec<String>,
    },
    /// A wait ran out of time.
    #[error("{what} did not finish within {timeout:.2} s (error {error:.4})")]
    Timeout {
        /// What was waited for.
        what: String,
        /// The timeout (s).
        timeout: f64,
        /// The remaining error (rad or m).
        error: f64,
    },
    /// A gripper command out of range.
    #[error("gripper width {width:.4} m outside [0, {max:.4}]")]
    GripperRange {
        /// Requested width.
        width: f64,
        /// Widest opening.
        max: f64,
    },
    /// The robot has no gripper.
    #[error("this robot has no gripper")]
    NoGripper,
    /// The controller reported an error or the connection failed.
    #[error("controller: {0}")]
    Controller(String),
}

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

/// An arm with a gripper, commanded by joint trajectories.
pub trait RobotBackend {
    /// Names of the arm joints, in the order of every position vector.
    fn joint_names(&self) -> Vec<String>;

    /// Current joint positions (rad).
    fn current_joint_positions(&mut self) -> Result<Vec<f64>, RobotError>;

    /// Starts following a trajectory (replacing any in progress) and returns at once.
    fn send_joint_trajectory(&mut self, trajectory: JointTrajectory) -> Result<(), RobotError>;

    /// Waits until the trajectory in progress has ended and every joint is within `tolerance`
    /// (rad) of its goal, or `timeout` seconds have passed since the call.
    fn wait_until_reached(&mut self, tolerance: f64, timeout: f64) -> Result<(), RobotError>;

    /// Stops motion now: the arm holds where it is.
    fn stop(&mut self) -> Result<(), RobotError>;

    /// Starts moving the fingers to an opening of `width` metres with at most `max_effort` newtons.
    fn gripper_move(&mut self, width: f64, max_effort: f64) -> Result<(), RobotError>;

    /// Waits until the fingers have reached the target or stalled on an object.
    fn gripper_wait(&mut self, timeout: f64) -> Result<GripperState, RobotError>;

    /// The gripper now.
    fn gripper_state(&mut self) -> Result<GripperState, RobotError>;

    /// Widest opening of the gripper (m).
    fn gripper_max_width(&self) -> f64;

    /// Opens fully and waits.
    fn gripper_open(&mut self, max_effort: f64, timeout: f64) -> Result<GripperState, RobotError> {
        self.gripper_move(self.gripper_max_width(), max_effort)?;
        self.gripper_wait(timeout)
    }

    /// Closes (on whatever is between the fingers) and waits.
    fn gripper_close(&mut self, max_effort: f64, timeout: f64) -> Result<GripperState, RobotError> {
        self.gripper_move(0.0, max_effort)?;
        self.gripper_wait(timeout)
    }
}
