//! Why a tracked object is not detected in a frame, from the depth image alone: free-space
//! evidence at the place it was last seen.
//!
//! The track's last observed surface points are projected into the new frame and compared with the
//! measured depth at those pixels:
//! - the measured surface is **nearer** than the points for most of them: something stands in front
//!   of where the object was (`Occluded`; it may still be there);
//! - it is **farther** for most of them: the camera sees through the place (`Vacated`; the object
//!   has left it);
//! - it **agrees** with the points: the object is there and the detector missed it (`Undetected`);
//! - most points fall outside the image or behind the camera: `OutOfView`.
//!
//! This is the test a planner needs to tell "hidden behind the board" (act on the last known pose)
//! from "taken away" (there is nothing left to pick), which the tracker's grace period cannot: an
//! occluded object stays where it was however long it is hidden.

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::RgbdFrame;
use crate::tracking::TrackId;

/// What the depth image says about a track the detector did not report.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Visibility {
    /// Something nearer the camera covers where it was.
    Occluded,
    /// The camera sees past where it was: the place is empty.
    Vacated,
    /// The depth agrees with its surface: it is there, the detector missed it.
    Undetected,
    /// Its place is outside the image.
    OutOfView,
}

impl Visibility {
    /// Whether this is evidence that the object is no longer where it was seen.
    pub fn is_gone(self) -> bool {
        matches!(self, Visibility::Vacated | Visibility::OutOfView)
    }
}

/// A confirmed track missing from a frame, and why (see the module documentation).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Unseen {
    /// The track.
    pub track: TrackId,
    /// What the depth says.
    pub visibility: Visibility,
}

/// Thresholds of [`classify`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct VisibilityConfig {
    /// Depth difference (m) beyond which a measured surface is nearer or farther than a point.
    pub margin: f32,
    /// Share of the points (with valid depth) that must agree for `Occluded` or `Vacated`.
    pub majority: f32,
    /// Share of the points that must project into the image for anything but `OutOfView`.
    pub min_in_view: f32,
}

impl Default for VisibilityConfig {
    fn default() -> Self {
        Self {
            margin: 0.02,
            majority: 0.6,
            min_in_view: 0.5,
        }
    }
}

/// Classifies the last seen surface `points` (world frame) of a track against `frame`'s depth.
pub fn classify(points: &[Vec3], frame: &RgbdFrame, cfg: &VisibilityConfig) -> Visibility {
    let cam = frame.world_from_camera.inverse();
    let k = &frame.intrinsics;
    let (mut in_view, mut nearer, mut farther, mut agree) = (0usize, 0usize, 0usize, 0usize);
    for p in points {
        let pc = cam.transform_point(*p);
        let Some((u, v)) = k.project(pc) else {
            continue;
        };
        if !(u >= 0.0 && v >= 0.0 && u < k.width as f32 && v < k.height as f32) {
            continue;
        }
        in_view += 1;
        let z = frame.depth[frame.pixel_index(u as u32, v as u32)];
        if !(z > 0.0 && z.is_finite()) {
            continue;
        }
        if z < pc.z - cfg.margin {
            nearer += 1;
        } else if z > pc.z + cfg.margin {
            farther += 1;
        } else {
            agree += 1;
        }
    }
    if points.is_empty() || (in_view as f32) < cfg.min_in_view * points.len() as f32 {
        return Visibility::OutOfView;
    }
    let valid = (nearer + farther + agree).max(1) as f32;
    if farther as f32 >= cfg.majority * valid {
        Visibility::Vacated
    } else if nearer as f32 >= cfg.majority * valid {
        Visibility::Occluded
    } else if agree >= nearer.max(farther) {
        Visibility::Undetected
    } else {
        // Mixed evidence (partly covered, partly seen through): it may still be there.
        Visibility::Occluded
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Intrinsics, Pose};

    /// A 40 × 30 camera at the origin looking down +z, seeing a wall at `wall` m.
    fn frame(wall: f32) -> RgbdFrame {
        RgbdFrame {
            index: 0,
            capture_time: 0.0,
            latency: 0.0,
            intrinsics: Intrinsics {
                width: 40,
                height: 30,
                fx: 40.0,
                fy: 40.0,
                cx: 20.0,
                cy: 15.0,
            },
            world_from_camera: Pose::IDENTITY,
            color: vec![0; 40 * 30 * 3],
            depth: vec![wall; 40 * 30],
            ids: None,
        }
    }

    fn patch(z: f32) -> Vec<Vec3> {
        (0..5)
            .flat_map(|i| (0..5).map(move |j| Vec3::new(0.02 * i as f32, 0.02 * j as f32, z)))
            .collect()
    }

    #[test]
    fn depth_tells_occluded_vacated_missed_and_out_of_view_apart() {
        let c = VisibilityConfig::default();
        // The object was at 1 m; now a board stands at 0.6 m in front of it.
        assert_eq!(classify(&patch(1.0), &frame(0.6), &c), Visibility::Occluded);
        // The camera sees the wall at 1.5 m through where it was.
        assert_eq!(classify(&patch(1.0), &frame(1.5), &c), Visibility::Vacated);
        // The surface is still there (within the margin).
        assert_eq!(
            classify(&patch(1.0), &frame(1.01), &c),
            Visibility::Undetected
        );
        // Far to the side of the image, or behind the camera.
        let side: Vec<Vec3> = patch(1.0).iter().map(|p| *p + Vec3::X * 5.0).collect();
        assert_eq!(classify(&side, &frame(1.5), &c), Visibility::OutOfView);
        assert_eq!(
            classify(&patch(-1.0), &frame(1.5), &c),
            Visibility::OutOfView
        );
        assert_eq!(classify(&[], &frame(1.5), &c), Visibility::OutOfView);
        // No depth at all (holes) is not evidence that the place is empty.
        assert_eq!(
            classify(&patch(1.0), &frame(0.0), &c),
            Visibility::Undetected
        );
        assert!(Visibility::Vacated.is_gone() && Visibility::OutOfView.is_gone());
        assert!(!Visibility::Occluded.is_gone() && !Visibility::Undetected.is_gone());
    }
}
