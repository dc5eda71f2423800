//! Why a tracked object is not detected in a frame, from the depth image alone: free-space
//! evidence at the place it was last seen.
//!
//! The track's last observed surface points are projected into the new frame and compared with the
//! measured depth at those pixels:
//! - the measured surface is **nearer** than the points for most of them: something stands in front
//!   of where the object was (`Occluded`; it may still be there);
//! - it is **farther** for most of them, or for more of those not covered by something nearer
//!   than agree: the camera sees through the place (`Vacated`; the object has left it);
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

/// Least share of a place's points not covered by something nearer for what they show to decide
/// it (see [`classify`]): a place a quarter seen and seen through there is vacated.
pub const MIN_SEEN: f32 = 0.25;

/// Smallest depth difference (m) a point can show between its surface and what it stood on for
/// it to count as evidence of either: below, sensor noise decides (see [`classify`]).
pub const MIN_EVIDENCE: f32 = 0.004;

/// Classifies the last seen surface `points` (world frame, z up) of a track that stood on a
/// surface at height `base` against `frame`'s depth.
///
/// With the object gone, the camera sees what it stood on behind each point, farther by the
/// point's height above `base` over the ray's vertical component; a point on a low object (a
/// tray, a bowl's floor) shows less than [`VisibilityConfig::margin`] of it. Each point is judged
/// with half of what it can show as its margin (at most `margin`), and points that can show less
/// than [`MIN_EVIDENCE`] are no evidence at all: a flat object taken away is seen as vacated,
/// and one still there as undetected, not the other way round.
pub fn classify(
    points: &[Vec3],
    base: f32,
    frame: &RgbdFrame,
    cfg: &VisibilityConfig,
) -> Visibility {
    let cam = frame.world_from_camera.inverse();
    let eye = frame.world_from_camera.translation;
    let k = &frame.intrinsics;
    let (mut in_view, mut nearer, mut farther, mut agree) = (0usize, 0usize, 0usize, 0usize);
    for p in points {
        // How much farther the surface below would be, seen past the point.
        let ray_z = (*p - eye).normalize_or_zero().z.abs().max(1e-3);
        let shows = (p.z - base).max(0.0) / ray_z;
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
        let margin = cfg.margin.min(0.5 * shows);
        if z < pc.z - cfg.margin {
            nearer += 1;
        } else if 0.5 * shows < MIN_EVIDENCE {
            // What it stood on looks the same as its surface: no evidence either way.
        } else if z > pc.z + margin {
            farther += 1;
        } else {
            agree += 1;
        }
    }
    if points.is_empty() || (in_view as f32) < cfg.min_in_view * points.len() as f32 {
        return Visibility::OutOfView;
    }
    let valid = (nearer + farther + agree).max(1) as f32;
    // Where the depth reaches the place at all (not covered by something nearer).
    let seen = (farther + agree) as f32;
    if farther as f32 >= cfg.majority * valid {
        Visibility::Vacated
    } else if seen >= MIN_SEEN * valid && farther > agree {
        // Seen through more than seen (wherever not covered, as by something standing in front
        // of a large object's place): were it there, what is not covered would show it. Depth
        // noise leaves some points of a vacated low place within their margin, so a plain
        // majority of the seen points decides here.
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

    /// In these frames the optical axis is world z: a base this far below every point leaves
    /// each its full margin.
    const FAR_BELOW: f32 = -10.0;

    #[test]
    fn depth_tells_occluded_vacated_missed_and_out_of_view_apart() {
        let c = VisibilityConfig::default();
        // The object was at 1 m; now a board stands at 0.6 m in front of it.
        assert_eq!(
            classify(&patch(1.0), FAR_BELOW, &frame(0.6), &c),
            Visibility::Occluded
        );
        // The camera sees the wall at 1.5 m through where it was.
        assert_eq!(
            classify(&patch(1.0), FAR_BELOW, &frame(1.5), &c),
            Visibility::Vacated
        );
        // The surface is still there (within the margin).
        assert_eq!(
            classify(&patch(1.0), FAR_BELOW, &frame(1.01), &c),
            Visibility::Undetected
        );
        // Far to the side of the image, or behind the camera.
        let side: Vec<Vec3> = patch(1.0).iter().map(|p| *p + Vec3::X * 5.0).collect();
        assert_eq!(
            classify(&side, FAR_BELOW, &frame(1.5), &c),
            Visibility::OutOfView
        );
        assert_eq!(
            classify(&patch(-1.0), FAR_BELOW, &frame(1.5), &c),
            Visibility::OutOfView
        );
        assert_eq!(
            classify(&[], FAR_BELOW, &frame(1.5), &c),
            Visibility::OutOfView
        );
        // No depth at all (holes) is not evidence that the place is empty.
        assert_eq!(
            classify(&patch(1.0), FAR_BELOW, &frame(0.0), &c),
            Visibility::Undetected
        );
        assert!(Visibility::Vacated.is_gone() && Visibility::OutOfView.is_gone());
        // Half the place covered by something in front, the rest seen through: vacated; the rest
        // showing the object's surface: undetected.
        let mut half = frame(1.5);
        let mut surface = frame(1.0);
        for f in [&mut half, &mut surface] {
            for v in 0..30 {
                for u in 20..40 {
                    f.depth[v * 40 + u] = 0.6;
                }
            }
        }
        let wide: Vec<Vec3> = (0..10)
            .flat_map(|i| {
                (0..5).map(move |j| Vec3::new(0.02 * i as f32 - 0.1, 0.02 * j as f32, 1.0))
            })
            .collect();
        assert_eq!(classify(&wide, FAR_BELOW, &half, &c), Visibility::Vacated);
        assert_eq!(
            classify(&wide, FAR_BELOW, &surface, &c),
            Visibility::Undetected
        );
        // Seven tenths covered, the rest seen through: vacated; eight tenths covered: occluded
        // (a fifth seen is too little to decide).
        for (covered_from, expect) in [(18, Visibility::Vacated), (17, Visibility::Occluded)] {
            let mut f = frame(1.5);
            for v in 0..30 {
                for u in covered_from..40 {
                    f.depth[v * 40 + u] = 0.6;
                }
            }
            assert_eq!(
                classify(&wide, FAR_BELOW, &f, &c),
                expect,
                "from {covered_from}"
            );
        }
        // Nothing below the points to see: no evidence, so the missed object is kept.
        assert_eq!(
            classify(&patch(1.0), 1.0, &frame(1.5), &c),
            Visibility::Undetected
        );
    }

    /// A flat object (a tray, 1.4 cm tall) seen from 1 m straight above: taken away, the table
    /// 1.4 cm below its top is within the 2 cm margin, yet it is seen as vacated; still there, as
    /// undetected; covered, as occluded.
    #[test]
    fn a_flat_object_taken_away_is_seen_vacated() {
        let c = VisibilityConfig::default();
        // The camera 1 m above the table (z = 0), looking down.
        let down = |depth: f32| {
            let mut f = frame(depth);
            f.world_from_camera = Pose::new(
                Vec3::new(0.0, 0.0, 1.0),
                glam::Quat::from_rotation_x(std::f32::consts::PI),
            );
            f
        };
        let top: Vec<Vec3> = patch(0.0)
            .iter()
            .map(|p| Vec3::new(p.x, -p.y, 0.014))
            .collect();
        assert_eq!(classify(&top, 0.0, &down(1.0), &c), Visibility::Vacated);
        // With depth noise leaving 11 of its 25 points within their margin: still vacated.
        let mut noisy = down(1.0);
        let cam = noisy.world_from_camera.inverse();
        for p in top.iter().take(11) {
            let (u, v) = noisy.intrinsics.project(cam.transform_point(*p)).unwrap();
            let i = noisy.pixel_index(u as u32, v as u32);
            noisy.depth[i] = 0.99;
        }
        assert_eq!(classify(&top, 0.0, &noisy, &c), Visibility::Vacated);
        assert_eq!(
            classify(&top, 0.0, &down(0.987), &c),
            Visibility::Undetected
        );
        assert_eq!(classify(&top, 0.0, &down(0.6), &c), Visibility::Occluded);
        // A bowl's floor, 3 mm above the table, tells nothing: its rim (5 cm up) decides.
        let mut bowl: Vec<Vec3> = top.iter().map(|p| Vec3::new(p.x, p.y, 0.003)).collect();
        bowl.extend(top.iter().map(|p| Vec3::new(p.x, p.y, 0.05)));
        let mut gone = down(1.0);
        let mut there = down(1.0);
        let cam = there.world_from_camera.inverse();
        for p in bowl.iter().filter(|p| p.z > 0.01) {
            let pc = cam.transform_point(*p);
            let (u, v) = there.intrinsics.project(pc).unwrap();
            let i = there.pixel_index(u as u32, v as u32);
            there.depth[i] = pc.z;
        }
        // (the floor's pixels keep the table's depth either way)
        assert_eq!(classify(&bowl, 0.0, &there, &c), Visibility::Undetected);
        gone.depth.iter_mut().for_each(|d| *d = 1.0);
        assert_eq!(classify(&bowl, 0.0, &gone, &c), Visibility::Vacated);
        assert!(!Visibility::Occluded.is_gone() && !Visibility::Undetected.is_gone());
    }
}
