//! # stovsg-core
//!
//! The types every stovsg crate shares, with no heavy dependencies (glam, serde, png): the RGB-D
//! frame, poses, camera intrinsics, the recording layout and its reader, ground truth, typed
//! instance ids and body roles, and the order statistics (median, percentiles) every benchmark and
//! summary uses. The simulator writes them, perception reads them, the robot and the planner
//! speak in their poses; none of them needs another's engine to do so.
//!
//! Conventions (ROS REP-103): SI units everywhere (metres, seconds, radians); the world frame is
//! x forward, y left, z up; the camera *optical* frame is z forward, x right, y down. Maths is done
//! with [`glam`] (the same version Rapier uses, so poses cross crate boundaries unchanged).

pub mod camera;
pub mod frame;
pub mod id_runs;
pub mod instance;
pub mod pose;
pub mod recording;
pub mod stats;
pub mod truth;

pub use camera::{CameraError, Intrinsics, Resolution};
pub use frame::RgbdFrame;
pub use id_runs::id_runs;
pub use instance::{BodyRole, InstanceId};
pub use pose::Pose;
pub use stats::{Percentiles, median, quantile_sorted};
pub use truth::{TrueFrame, TrueInstance};
