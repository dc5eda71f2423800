//! Typed instance ids and body roles, shared by the simulator, its ground truth, recordings and
//! the scene graph, so an id never travels as a bare integer.

use serde::{Deserialize, Serialize};

/// A stable per-body id, the same in ground truth and in the rendered id image; 0 is the
/// background and never an instance. In a simulated scene the table is 1 and scene objects follow
/// in file order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(transparent)]
pub struct InstanceId(pub u32);

impl std::fmt::Display for InstanceId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "#{}", self.0)
    }
}

/// What a body is to the scene graph: only objects are detected, tracked and scored.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BodyRole {
    /// Something on the table the operator may refer to.
    #[default]
    Object,
    /// The table and other fixed surroundings.
    Scenery,
    /// A link of the robot (arm, gripper, base).
    RobotLink,
}

impl BodyRole {
    /// Whether bodies of this role are scene-graph objects.
    pub fn is_object(self) -> bool {
        self == BodyRole::Object
    }
}
