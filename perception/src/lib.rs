//! # stovsg-perception
//!
//! The sensor-agnostic half of stovsg: RGB-D frame and camera types, detectors, 3D lifting,
//! features (hand-written and learned, on ONNX Runtime), and the spatio-temporal open-vocabulary
//! scene graph (ST-OVSG) with its queries and task subgraph.
//!
//! This crate knows nothing of Rapier or wgpu: a frame from the simulator and a frame from a real
//! Intel RealSense D435i look the same here.
//!
//! Conventions (ROS REP-103): SI units everywhere (metres, seconds, radians); the world frame is
//! x forward, y left, z up; the camera *optical* frame is z forward, x right, y down. Maths is done
//! with [`glam`] (the same version Rapier uses, so poses cross crate boundaries unchanged).

pub mod assignment;
pub mod config;
pub mod detector;
pub mod eval;
pub mod features;
pub mod frame_graph;
pub mod graph;
#[cfg(feature = "learned")]
pub mod learned;
pub mod lifting;
pub mod median;
pub mod pipeline;
pub mod segment;
pub mod spatial;
pub mod subgraph;
pub mod tracking;
pub mod visibility;

// The shared types, from the core crate (re-exported so perception reads as one API).
pub use stovsg_core::{
    BodyRole, CameraError, InstanceId, Intrinsics, Pose, Resolution, RgbdFrame, camera, frame,
    pose, recording,
};
