//! # stovsg-robot
//!
//! The robot side of stovsg that runs next to a real arm: the xArm 6 description (URDF loaded with
//! `urdf-rs`), kinematics on `k` (openrr's kinematics crate: FK of every link, Jacobian IK with
//! seeded restarts), joint limits and trajectories, the arm and gripper traits, a limits wrapper, the skill executor,
//! collision checking of its motions against a scene model (`clearance`, on `parry3d`, the
//! geometry library under Rapier, without Rapier itself), and the xArm's native TCP protocol and
//! driver.
//!
//! It depends on no physics engine, renderer or learned model (`cargo tree -p stovsg-robot` shows
//! it; the test command checks it): the simulated arm, the controller emulator and the pick
//! benchmark are in `stovsg-robot-sim` (`robot/sim`).

pub mod arm;
pub mod clearance;
pub mod error;
pub mod gripper;
pub mod kinematics;
pub mod limited;
pub mod limits;
pub mod model;
pub mod skills;
pub mod trajectory;
pub mod xarm;

pub use arm::{Arm, Motion};
pub use error::{KinematicsError, ModelError, RobotError};
pub use gripper::{FingerMotion, Gripper, GripperState};
/// The linear algebra `k` is built on (poses, quaternions), for callers that build targets.
pub use k::nalgebra;
pub use kinematics::{IkConfig, Isometry, Kinematics, pose_error};
pub use limited::Limited;
pub use limits::JointLimit;
pub use model::{GripperInfo, JointInfo, RobotModel};
pub use skills::{SkillConfig, SkillError, SkillExecutor};
pub use trajectory::{JointTrajectory, TrajectoryError, TrajectoryPoint};
