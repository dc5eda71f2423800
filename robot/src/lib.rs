//! # stovsg-robot
//!
//! The robot side of stovsg: the xArm 6 description (URDF loaded with `urdf-rs`), kinematics on
//! `k` (openrr's kinematics crate: FK of every link, Jacobian IK with seeded restarts), joint
//! limits, and (further modules) the simulated arm, the robot-backend trait and the skill executor.

pub mod backend;
pub mod error;
pub mod kinematics;
pub mod limits;
pub mod model;
pub mod pick_bench;
pub mod scene_robot;
pub mod sim_arm;
pub mod sim_backend;
pub mod skills;
pub mod trajectory;
pub mod xarm;

pub use backend::{GripperState, RobotBackend, RobotError};
pub use error::{KinematicsError, ModelError};
pub use kinematics::{IkConfig, Isometry, Kinematics, pose_error};
pub use limits::JointLimit;
pub use model::{GripperInfo, JointInfo, RobotModel};
pub use scene_robot::SimScene;
pub use sim_arm::{ArmGains, SimArm};
pub use sim_backend::SimBackend;
pub use skills::{SkillConfig, SkillError, SkillExecutor};
pub use trajectory::{JointTrajectory, TrajectoryError, TrajectoryPoint};
