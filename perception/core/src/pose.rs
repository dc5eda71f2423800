//! Rigid transforms between frames.

use glam::{Mat3, Mat4, Quat, Vec3};
use serde::{Deserialize, Serialize};

/// A rigid transform `parent_from_child`: rotation then translation, in metres.
///
/// A camera pose `world_from_camera` maps points in the camera optical frame to the world frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Translation of the child frame's origin in the parent frame (m).
    pub translation: Vec3,
    /// Rotation of the child frame in the parent frame (unit quaternion, x y z w).
    pub rotation: Quat,
}

impl Default for Pose {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Pose {
    /// The identity transform.
    pub const IDENTITY: Pose = Pose {
        translation: Vec3::ZERO,
        rotation: Quat::IDENTITY,
    };

    /// A pose from a translation and a rotation.
    pub fn new(translation: Vec3, rotation: Quat) -> Self {
        Self {
            translation,
            rotation,
        }
    }

    /// A pose from a translation and roll-pitch-yaw (extrinsic X, then Y, then Z; radians), as in URDF.
    pub fn from_xyz_rpy(xyz: [f32; 3], rpy: [f32; 3]) -> Self {
        let rotation = Quat::from_rotation_z(rpy[2])
            * Quat::from_rotation_y(rpy[1])
            * Quat::from_rotation_x(rpy[0]);
        Self::new(Vec3::from(xyz), rotation)
    }

    /// The camera pose `world_from_camera_optical` of a camera at `eye` looking at `target`,
    /// with `up` (world frame) pointing towards the top of the image.
    ///
    /// Returns `None` when `eye == target` or the view direction is parallel to `up`.
    pub fn look_at(eye: Vec3, target: Vec3, up: Vec3) -> Option<Self> {
        let z = (target - eye).try_normalize()?; // optical axis, forward
        let x = z.cross(up).try_normalize()?; // image right
        let y = z.cross(x); // image down
        let rotation = Quat::from_mat3(&Mat3::from_cols(x, y, z)).normalize();
        Some(Self::new(eye, rotation))
    }

    /// Applies the transform to a point.
    pub fn transform_point(&self, p: Vec3) -> Vec3 {
        self.rotation * p + self.translation
    }

    /// Applies only the rotation to a vector.
    pub fn transform_vector(&self, v: Vec3) -> Vec3 {
        self.rotation * v
    }

    /// The inverse transform (`child_from_parent`).
    pub fn inverse(&self) -> Self {
        let r = self.rotation.inverse();
        Self::new(-(r * self.translation), r)
    }

    /// Composition `self * rhs` (apply `rhs` first).
    pub fn compose(&self, rhs: &Pose) -> Self {
        Self::new(
            self.rotation * rhs.translation + self.translation,
            (self.rotation * rhs.rotation).normalize(),
        )
    }

    /// The homogeneous 4×4 matrix of the transform.
    pub fn to_mat4(&self) -> Mat4 {
        Mat4::from_rotation_translation(self.rotation, self.translation)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn look_at_points_the_optical_axis_at_the_target() {
        let eye = Vec3::new(0.0, 0.0, 1.0);
        let target = Vec3::new(1.0, 0.0, 0.0);
        let pose = Pose::look_at(eye, target, Vec3::Z).unwrap();
        let forward = pose.transform_vector(Vec3::Z);
        assert!((forward - (target - eye).normalize()).length() < 1e-6);
        // Image x (right) points to the world's -y when looking along +x.
        let right = pose.transform_vector(Vec3::X);
        assert!((right - Vec3::new(0.0, -1.0, 0.0)).length() < 1e-6);
        // Image y (down) has a negative world z component.
        assert!(pose.transform_vector(Vec3::Y).z < 0.0);
    }

    #[test]
    fn inverse_and_compose_are_consistent() {
        let a = Pose::from_xyz_rpy([0.3, -0.2, 0.9], [0.1, -0.4, 1.2]);
        let p = Vec3::new(0.5, 0.25, -0.125);
        let back = a.inverse().transform_point(a.transform_point(p));
        assert!((back - p).length() < 1e-6);
        let id = a.compose(&a.inverse());
        assert!(id.translation.length() < 1e-6);
        assert!(id.rotation.angle_between(Quat::IDENTITY) < 1e-3);
    }

    #[test]
    fn rpy_matches_urdf_convention() {
        // Yaw of 90 degrees turns world x into world y.
        let p = Pose::from_xyz_rpy([0.0; 3], [0.0, 0.0, std::f32::consts::FRAC_PI_2]);
        assert!((p.transform_vector(Vec3::X) - Vec3::Y).length() < 1e-6);
        // Roll then pitch: R = Rz * Ry * Rx.
        let q = Pose::from_xyz_rpy([0.0; 3], [0.3, 0.2, 0.0]).rotation;
        let expected = Quat::from_rotation_y(0.2) * Quat::from_rotation_x(0.3);
        assert!(q.angle_between(expected) < 1e-6);
    }
}
