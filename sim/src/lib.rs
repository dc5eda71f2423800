//! # stovsg-sim
//!
//! The simulated tabletop: a [Rapier](https://rapier.rs) world with a static table and objects from
//! an object library, kinematic bodies driven along scripted poses, ground truth by stable
//! instance id, and a simulated Intel RealSense D435i: a headless [wgpu] renderer that draws colour,
//! linear depth and instance ids in one pass, plus a seeded RealSense-like sensor model.
//!
//! A frame flows: [`Scene::load`] → [`SimWorld::from_scene`] → [`SimWorld::step`] … →
//! [`RgbdSensor::capture`] (render + noise) → [`stovsg_core::RgbdFrame`].
//!
//! Each step solves bodies in contact on the scene's `solver_iterations` substeps, and the arm's
//! multibody on `free_chain_iterations` while none of its links is within
//! [`world::CHAIN_NEAR`] of anything and nothing else is awake ([`scene::PhysicsSpec`],
//! [`SimWorld::chain_substeps`]).
//!
//! Crates chosen: `rapier3d` for physics (deterministic, fixed step, multibodies for the arm),
//! `wgpu` pinned at 30.0.2 for rendering (runs on GPUs, Vulkan lavapipe and GL/EGL llvmpipe),
//! `stl_io` and `tobj` for meshes, `png` for images, `rand_chacha` for seeded noise.

pub mod camera;
pub mod chain_clearance;
pub mod error;
pub mod ground_truth;
pub mod instance;
pub mod library;
pub mod mesh;
pub mod motion;
pub mod noise;
pub mod recording;
pub mod render;
pub mod scene;
pub mod sensor;
pub mod shape;
pub mod world;

pub use camera::SimCamera;
pub use error::{SimError, SimResult};
pub use ground_truth::ObjectState;
pub use instance::{BodyRole, Instance, InstanceId, RecordedInstance};
pub use library::{ObjectKind, ObjectLibrary, ObjectSpec};
pub use mesh::TriMesh;
pub use motion::PoseTrack;
pub use noise::SensorNoise;
pub use recording::RecordingWriter;
pub use render::{CompositeStats, RenderOutput, Renderer};
pub use scene::{BodyKind, PlacedObject, Push, RobotSpec, Scene};
pub use sensor::RgbdSensor;
pub use shape::{Shape, ShapeSpec};
pub use world::{InstanceSpec, SimWorld, groups};

/// The Rapier version this crate is built on, for crates that add bodies and joints.
pub use rapier3d;
