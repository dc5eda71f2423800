//! Instances: the bodies of a world, each with a stable id, a label and its geometry.

use rapier3d::prelude::{ColliderHandle, RigidBodyHandle};

use crate::motion::PoseTrack;
use crate::scene::BodyKind;
use crate::shape::Shape;

pub use stovsg_core::recording::RecordedInstance;
pub use stovsg_core::{BodyRole, InstanceId};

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
    /// What it is to the scene graph (object, scenery, robot link).
    pub role: BodyRole,
    /// Scripted motion still to run (a dynamic body's script is dropped once it is released).
    pub motion: Option<PoseTrack>,
    /// The open interior, for containers (body frame).
    pub interior: Option<crate::shape::Interior>,
    pub(crate) body: RigidBodyHandle,
    pub(crate) collider: ColliderHandle,
}

impl From<&Instance> for RecordedInstance {
    fn from(i: &Instance) -> Self {
        Self {
            id: i.id,
            name: i.name.clone(),
            label: i.label.clone(),
            synonyms: i.synonyms.clone(),
            role: i.role,
        }
    }
}
