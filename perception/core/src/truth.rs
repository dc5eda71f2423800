//! Ground truth of a frame, as a simulator (or an annotated recording) knows it: every instance's
//! box, visibility and support relations. The evaluator scores a scene graph against it.

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::{InstanceId, Pose};

/// One instance's truth in one frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrueInstance {
    /// Instance id (as in the id images).
    pub id: InstanceId,
    /// Label.
    pub label: String,
    /// Synonyms.
    pub synonyms: Vec<String>,
    /// Axis-aligned box centre (m).
    pub centre: Vec3,
    /// Axis-aligned box size (m).
    pub size: Vec3,
    /// Pixels of it the camera sees.
    pub visible_pixels: usize,
    /// Instances it rests on: in contact with their top face (simulator truth).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub on: Vec<InstanceId>,
    /// The container whose interior holds its centre (simulator truth).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inside: Option<InstanceId>,
}

/// The truth of one frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrueFrame {
    /// Frame index.
    pub frame: u64,
    /// Camera pose.
    pub world_from_camera: Pose,
    /// Instances (visible or not).
    pub instances: Vec<TrueInstance>,
}
