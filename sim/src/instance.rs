//! Instances: the bodies of a world, each with a stable id, a label and its geometry.

use rapier3d::prelude::{ColliderHandle, RigidBodyHandle};
use serde::{Deserialize, Serialize};

use crate::motion::PoseTrack;
use crate::scene::BodyKind;
use crate::shape::Shape;

/// A stable per-body id, the same in ground truth and in the rendered id image; 0 is the
/// background and never an instance. The table is 1 and scene objects follow in file order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(transparent)]
pub struct InstanceId(pub u32);

impl std::fmt::Display for InstanceId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "#{}", self.0)
    }
}

/// One body in the world: its identity, geometry and Rapier handles.
#[derive(Clone, Debug)]
pub struct Instance {
    /// Stable id.
    pub id: InstanceId,
    /// Unique instance name (from the scene).
    pub name: String,
    /// Open-vocabulary label.
    pub label: String,
    /// Synonyms of the label.
    pub synonyms: Vec<String>,
    /// Geometry in the body frame.
    pub shape: Shape,
    /// Linear RGB colour.
    pub colour: [f32; 3],
    /// How the body moves.
    pub body_kind: BodyKind,
    /// Scripted motion still to run (a dynamic body's script is dropped once it is released).
    pub motion: Option<PoseTrack>,
    /// The open interior, for containers (body frame).
    pub interior: Option<crate::shape::Interior>,
    pub(crate) body: RigidBodyHandle,
    pub(crate) collider: ColliderHandle,
}

/// What `instances.json` records of each instance, for readers of a render folder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct InstanceInfo {
    /// Stable id (the value in the id image).
    pub id: u32,
    /// Instance name.
    pub name: String,
    /// Open-vocabulary label.
    pub label: String,
    /// Synonyms.
    pub synonyms: Vec<String>,
    /// Body kind.
    pub body: BodyKind,
}

impl From<&Instance> for InstanceInfo {
    fn from(i: &Instance) -> Self {
        Self {
            id: i.id.0,
            name: i.name.clone(),
            label: i.label.clone(),
            synonyms: i.synonyms.clone(),
            body: i.body_kind,
        }
    }
}
