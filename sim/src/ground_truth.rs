//! Ground truth about the world, queryable at any time by instance id.

use glam::Vec3;
use serde::{Deserialize, Serialize};
use stovsg_core::Pose;

use crate::instance::InstanceId;

/// The state of one instance at one time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectState {
    /// Stable id.
    pub id: InstanceId,
    /// Instance name.
    pub name: String,
    /// Open-vocabulary label.
    pub label: String,
    /// Body pose (world frame).
    pub pose: Pose,
    /// World-frame axis-aligned bounding box, lower corner (m).
    pub aabb_min: Vec3,
    /// World-frame axis-aligned bounding box, upper corner (m).
    pub aabb_max: Vec3,
    /// Linear velocity of the body's centre of mass (m/s).
    pub linvel: Vec3,
    /// Angular velocity (rad/s).
    pub angvel: Vec3,
    /// Instances this one touches (active contacts), sorted.
    pub contacts: Vec<InstanceId>,
    /// Whether the physics engine put the body to sleep.
    pub sleeping: bool,
}
