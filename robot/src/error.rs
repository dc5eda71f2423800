//! Typed errors of the robot crate.

use std::path::PathBuf;

/// Loading a robot description failed.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file could not be read.
    #[error("{}: {source}", file.display())]
    Io {
        /// The URDF file.
        file: PathBuf,
        /// The reason.
        source: std::io::Error,
    },
    /// Not valid URDF.
    #[error("{}: malformed URDF: {message}", file.display())]
    Malformed {
        /// The URDF file.
        file: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// Valid URDF that does not describe a usable arm.
    #[error("{}: {message}", file.display())]
    Invalid {
        /// The URDF file.
        file: PathBuf,
        /// What is wrong (names the link or joint).
        message: String,
    },
    /// A mesh a link refers to could not be found or loaded.
    #[error("{}: link `{link}`: mesh `{filename}` ({}): {message}", file.display(), resolved.display())]
    Mesh {
        /// The URDF file.
        file: PathBuf,
        /// The link.
        link: String,
        /// The filename as written.
        filename: String,
        /// Where it was looked for.
        resolved: PathBuf,
        /// The reason.
        message: String,
    },
}

/// Kinematics failed.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum KinematicsError {
    /// Wrong number of joint values.
    #[error("expected {expected} joint values, got {got}")]
    JointCount {
        /// The arm's DoF.
        expected: usize,
        /// Values given.
        got: usize,
    },
    /// A joint value outside its limits.
    #[error("joint `{joint}` = {value:.6} rad is outside its limits [{lower:.6}, {upper:.6}]")]
    OutOfLimits {
        /// Joint name.
        joint: String,
        /// The value.
        value: f64,
        /// Lower limit.
        lower: f64,
        /// Upper limit.
        upper: f64,
    },
    /// A target that is not a finite pose with a unit quaternion.
    #[error("invalid target pose: {0}")]
    BadTarget(String),
    /// The target is farther from the shoulder than the arm can reach.
    #[error(
        "target at {distance:.3} m from the shoulder is out of reach (the arm reaches {reach:.3} m)"
    )]
    Unreachable {
        /// Distance of the target from the shoulder joint.
        distance: f64,
        /// Longest reach.
        reach: f64,
    },
    /// No solution to tolerance from any seed.
    #[error(
        "IK found no solution within {position_tol} m and {angle_tol} rad after {attempts} attempts (best: {best_position:.2e} m, {best_angle:.2e} rad)"
    )]
    NoSolution {
        /// Seeds tried.
        attempts: usize,
        /// Position tolerance (m).
        position_tol: f64,
        /// Orientation tolerance (rad).
        angle_tol: f64,
        /// Best position error reached (m).
        best_position: f64,
        /// Best orientation error reached (rad).
        best_angle: f64,
    },
}

/// Errors an arm or a gripper reports.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    /// The trajectory was refused before anything moved.
    #[error("trajectory refused: {0}")]
    Trajectory(#[from] crate::trajectory::TrajectoryError),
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
    /// The arm was blocked and stopped by its collision detection (the xArm's C31); it moves
    /// again once the error is cleared.
    #[error("collision: {0}")]
    Collision(String),
}
