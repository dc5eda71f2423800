//! 3D lifting: the pixels under a mask back-projected with x_c = d(u)·K⁻¹[u v 1]ᵀ, moved to the
//! world frame, with invalid depth skipped, outliers rejected, a robust centroid and size, and a
//! bounded, downsampled point set.

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::RgbdFrame;

/// A binary mask over an image: the sorted indices (row-major, `v * width + u`) of its pixels.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mask {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Indices of the set pixels, sorted, unique.
    pub pixels: Vec<u32>,
}

impl Mask {
    /// An empty mask.
    pub fn empty(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            pixels: Vec::new(),
        }
    }

    /// The pixels of an id image equal to `id`.
    pub fn from_ids(ids: &[u32], width: u32, height: u32, id: u32) -> Self {
        Self {
            width,
            height,
            pixels: ids
                .iter()
                .enumerate()
                .filter(|(_, v)| **v == id)
                .map(|(k, _)| k as u32)
                .collect(),
        }
    }

    /// Every id of an id image with its mask, in one pass (ids in increasing order).
    pub fn all_from_ids(ids: &[u32], width: u32, height: u32) -> Vec<(u32, Mask)> {
        // Neighbouring pixels mostly share an id: look the id up only when it changes.
        let mut slots: std::collections::HashMap<u32, usize> = std::collections::HashMap::new();
        let mut by_id: Vec<(u32, Vec<u32>)> = Vec::new();
        let mut current: Option<(u32, usize)> = None;
        for (k, v) in ids.iter().enumerate() {
            let slot = match current {
                Some((id, slot)) if id == *v => slot,
                _ => {
                    let slot = *slots.entry(*v).or_insert_with(|| {
                        by_id.push((*v, Vec::new()));
                        by_id.len() - 1
                    });
                    current = Some((*v, slot));
                    slot
                }
            };
            by_id[slot].1.push(k as u32);
        }
        by_id.sort_by_key(|(id, _)| *id);
        by_id
            .into_iter()
            .map(|(id, pixels)| {
                (
                    id,
                    Mask {
                        width,
                        height,
                        pixels,
                    },
                )
            })
            .collect()
    }

    /// A mask from row-major flags.
    pub fn from_bits(width: u32, height: u32, bits: &[bool]) -> Self {
        Self {
            width,
            height,
            pixels: bits
                .iter()
                .enumerate()
                .filter(|(_, b)| **b)
                .map(|(k, _)| k as u32)
                .collect(),
        }
    }

    /// Whether pixel index `k` is set.
    pub fn contains(&self, k: u32) -> bool {
        self.pixels.binary_search(&k).is_ok()
    }

    /// Number of set pixels.
    pub fn area(&self) -> usize {
        self.pixels.len()
    }

    /// Whether the mask lies within its image and is sorted without repeats.
    pub fn is_valid(&self) -> bool {
        let n = self.width as u64 * self.height as u64;
        self.pixels.windows(2).all(|w| w[0] < w[1])
            && self.pixels.last().is_none_or(|k| (*k as u64) < n)
    }

    /// Bounding box (u_min, v_min, u_max, v_max), inclusive, or `None` when empty.
    pub fn bbox(&self) -> Option<[u32; 4]> {
        let w = self.width.max(1);
        let first = *self.pixels.first()?;
        let last = *self.pixels.last()?;
        let (mut u0, mut u1) = (u32::MAX, 0);
        for k in &self.pixels {
            let u = k % w;
            u0 = u0.min(u);
            u1 = u1.max(u);
        }
        Some([u0, first / w, u1, last / w])
    }
}

/// Settings of the lifting.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LiftConfig {
    /// Points kept in the downsampled set, at most.
    pub max_points: usize,
    /// Outliers: farther than `k` robust standard deviations (1.4826·MAD) from the per-axis median.
    pub outlier_k: f32,
    /// Smallest spread (m) assumed by the outlier test, so flat objects keep their points.
    pub outlier_floor: f32,
    /// Fraction trimmed at each end of every axis for the size (robust extents).
    pub size_trim: f32,
    /// Fewest valid points for a result.
    pub min_points: usize,
}

impl Default for LiftConfig {
    fn default() -> Self {
        Self {
            max_points: 512,
            outlier_k: 3.0,
            outlier_floor: 0.005,
            size_trim: 0.02,
            min_points: 10,
        }
    }
}

/// Why a mask could not be lifted.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum LiftError {
    /// The mask does not match the frame size.
    #[error("mask is {mask_w}×{mask_h}, frame is {frame_w}×{frame_h}")]
    SizeMismatch {
        /// Mask width.
        mask_w: u32,
        /// Mask height.
        mask_h: u32,
        /// Frame width.
        frame_w: u32,
        /// Frame height.
        frame_h: u32,
    },
    /// The mask selects no pixel.
    #[error("the mask is empty")]
    EmptyMask,
    /// Too few pixels with valid (finite, positive) depth.
    #[error("only {valid} of {pixels} mask pixels have valid depth (need {needed})")]
    TooFewPoints {
        /// Pixels in the mask.
        pixels: usize,
        /// Pixels with valid depth.
        valid: usize,
        /// The minimum.
        needed: usize,
    },
}

/// An object lifted to 3D (world frame).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Lifted {
    /// Mean of the inlier points (m).
    pub centroid: Vec3,
    /// Midpoint of the robust extents (m): for an object seen from one side, nearer its true centre
    /// than the mean, which leans towards the camera.
    pub box_centre: Vec3,
    /// Robust extents along the world axes (m).
    pub size: Vec3,
    /// Downsampled inlier points (m), at most `max_points`.
    pub points: Vec<Vec3>,
    /// Mask pixels with valid depth.
    pub valid: usize,
    /// Mask pixels skipped for invalid depth (0, NaN, infinite).
    pub invalid_depth: usize,
    /// Points rejected as outliers.
    pub outliers: usize,
}

fn median(v: &mut [f32]) -> f32 {
    let n = v.len();
    let (_, m, _) = v.select_nth_unstable_by(n / 2, f32::total_cmp);
    *m
}

/// The q-quantile (nearest rank) of `v`, reordering it (linear time).
fn quantile(v: &mut [f32], q: f32) -> f32 {
    let i = (((v.len() - 1) as f32 * q).round() as usize).min(v.len() - 1);
    let (_, x, _) = v.select_nth_unstable_by(i, f32::total_cmp);
    *x
}

/// Lifts the pixels of `mask` in `frame` to the world frame.
pub fn lift(frame: &RgbdFrame, mask: &Mask, cfg: &LiftConfig) -> Result<Lifted, LiftError> {
    let k = &frame.intrinsics;
    if mask.width != k.width || mask.height != k.height || !mask.is_valid() {
        return Err(LiftError::SizeMismatch {
            mask_w: mask.width,
            mask_h: mask.height,
            frame_w: k.width,
            frame_h: k.height,
        });
    }
    let mut pts = Vec::new();
    let mut pixels = 0;
    for &idx in &mask.pixels {
        pixels += 1;
        let (u, v) = (idx % k.width, idx / k.width);
        if let Some(p) = frame.point_world(u, v) {
            pts.push(p);
        }
    }
    if pixels == 0 {
        return Err(LiftError::EmptyMask);
    }
    if pts.len() < cfg.min_points {
        return Err(LiftError::TooFewPoints {
            pixels,
            valid: pts.len(),
            needed: cfg.min_points,
        });
    }
    let valid = pts.len();
    // Per-axis median and MAD.
    let mut med = [0.0f32; 3];
    let mut spread = [0.0f32; 3];
    for a in 0..3 {
        let mut col: Vec<f32> = pts.iter().map(|p| p[a]).collect();
        med[a] = median(&mut col);
        let mut dev: Vec<f32> = col.iter().map(|x| (x - med[a]).abs()).collect();
        spread[a] = (1.4826 * median(&mut dev)).max(cfg.outlier_floor);
    }
    let inliers: Vec<Vec3> = pts
        .into_iter()
        .filter(|p| (0..3).all(|a| (p[a] - med[a]).abs() <= cfg.outlier_k * spread[a]))
        .collect();
    let outliers = valid - inliers.len();
    let centroid = inliers.iter().copied().sum::<Vec3>() / inliers.len() as f32;
    let mut size = Vec3::ZERO;
    let mut box_centre = Vec3::ZERO;
    for a in 0..3 {
        let mut col: Vec<f32> = inliers.iter().map(|p| p[a]).collect();
        let (hi, lo) = (
            quantile(&mut col, 1.0 - cfg.size_trim),
            quantile(&mut col, cfg.size_trim),
        );
        size[a] = hi - lo;
        box_centre[a] = (hi + lo) / 2.0;
    }
    let stride = inliers.len().div_ceil(cfg.max_points.max(1));
    let points = inliers.iter().step_by(stride.max(1)).copied().collect();
    Ok(Lifted {
        centroid,
        box_centre,
        size,
        points,
        valid,
        invalid_depth: pixels - valid,
        outliers,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Intrinsics, Pose};

    fn frame(depth: Vec<f32>, w: u32, h: u32) -> RgbdFrame {
        RgbdFrame {
            index: 0,
            capture_time: 0.0,
            latency: 0.0,
            intrinsics: Intrinsics {
                width: w,
                height: h,
                fx: 10.0,
                fy: 10.0,
                cx: (w / 2) as f32,
                cy: (h / 2) as f32,
            },
            world_from_camera: Pose::IDENTITY,
            color: vec![0; (w * h * 3) as usize],
            depth,
            ids: None,
        }
    }

    /// The square [a, b) × [a, b) of a 20×20 image.
    fn square(a: usize, b: usize) -> Mask {
        let mut bits = vec![false; 400];
        for v in a..b {
            for u in a..b {
                bits[v * 20 + u] = true;
            }
        }
        Mask::from_bits(20, 20, &bits)
    }

    #[test]
    fn a_flat_patch_lifts_to_its_hand_computed_centroid_and_size() {
        // 20×20 image at 2 m: pixel (u, v) lands at x = (u − 10)/10·2, y = (v − 10)/10·2.
        let f = frame(vec![2.0; 400], 20, 20);
        let m = square(5, 15);
        let l = lift(
            &f,
            &m,
            &LiftConfig {
                size_trim: 0.0,
                ..Default::default()
            },
        )
        .unwrap();
        // u in 5..=14 → x from −1.0 to 0.8, mean −0.1; same for y; z = 2.
        assert!(
            (l.centroid - Vec3::new(-0.1, -0.1, 2.0)).length() < 1e-5,
            "{:?}",
            l.centroid
        );
        assert!(
            (l.size - Vec3::new(1.8, 1.8, 0.0)).length() < 1e-5,
            "{:?}",
            l.size
        );
        assert_eq!((l.valid, l.invalid_depth, l.outliers), (100, 0, 0));
        assert_eq!(m.bbox(), Some([5, 5, 14, 14]));
    }

    #[test]
    fn invalid_depth_is_skipped_and_outliers_rejected() {
        let mut d = vec![2.0; 400];
        d[5 * 20 + 5] = 0.0;
        d[5 * 20 + 6] = f32::NAN;
        d[6 * 20 + 6] = 9.0; // a far outlier (a background pixel under the mask edge)
        let f = frame(d, 20, 20);
        let m = square(5, 15);
        let l = lift(&f, &m, &LiftConfig::default()).unwrap();
        assert_eq!((l.valid, l.invalid_depth, l.outliers), (98, 2, 1));
        assert!((l.centroid.z - 2.0).abs() < 1e-6);
    }

    #[test]
    fn bad_masks_are_reported() {
        let f = frame(vec![0.0; 400], 20, 20);
        assert_eq!(
            lift(&f, &Mask::empty(20, 20), &LiftConfig::default()),
            Err(LiftError::EmptyMask)
        );
        assert!(matches!(
            lift(&f, &Mask::empty(10, 20), &LiftConfig::default()),
            Err(LiftError::SizeMismatch { .. })
        ));
        let m = Mask::from_ids(&[1; 400], 20, 20, 1);
        assert!(matches!(
            lift(&f, &m, &LiftConfig::default()),
            Err(LiftError::TooFewPoints { valid: 0, .. })
        ));
        let bad = Mask {
            width: 20,
            height: 20,
            pixels: vec![3, 2, 999],
        };
        assert!(matches!(
            lift(&f, &bad, &LiftConfig::default()),
            Err(LiftError::SizeMismatch { .. })
        ));
        let all = Mask::all_from_ids(&[0, 1, 1, 0], 2, 2);
        assert_eq!(
            all[1],
            (
                1,
                Mask {
                    width: 2,
                    height: 2,
                    pixels: vec![1, 2]
                }
            )
        );
        assert_eq!(all[1].1.bbox(), Some([0, 0, 1, 1]));
    }

    #[test]
    fn the_point_set_is_bounded() {
        let f = frame(vec![1.0; 400], 20, 20);
        let m = Mask::from_ids(&[3; 400], 20, 20, 3);
        let l = lift(
            &f,
            &m,
            &LiftConfig {
                max_points: 64,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(
            l.points.len() <= 64 && l.points.len() >= 50,
            "{}",
            l.points.len()
        );
    }
}
