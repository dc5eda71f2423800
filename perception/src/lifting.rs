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
        Self::from_ids_where(ids, width, height, |_| true)
    }

    /// [`Mask::all_from_ids`] for the ids `wanted` accepts only: the others' pixels (the
    /// background, the table, most of a frame) are never collected.
    pub fn from_ids_where(
        ids: &[u32],
        width: u32,
        height: u32,
        wanted: impl Fn(u32) -> bool,
    ) -> Vec<(u32, Mask)> {
        // Neighbouring pixels mostly share an id: look the id up only when it changes.
        let mut slots: std::collections::HashMap<u32, Option<usize>> =
            std::collections::HashMap::new();
        let mut by_id: Vec<(u32, Vec<u32>)> = Vec::new();
        // Run by run: a run's pixels are appended at once.
        for (v, run) in stovsg_core::id_runs(ids) {
            let slot = *slots.entry(v).or_insert_with(|| {
                wanted(v).then(|| {
                    by_id.push((v, Vec::new()));
                    by_id.len() - 1
                })
            });
            if let Some(slot) = slot {
                by_id[slot].1.extend(run.start as u32..run.end as u32);
            }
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
        // Sorted row-major: track the row's start instead of dividing every index.
        let mut row_start = first - first % w;
        for &k in &self.pixels {
            if k >= row_start + w {
                row_start = k - k % w;
            }
            let u = k - row_start;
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
    /// Radius (pixels) of the median filter on depth inside the mask before lifting,
    /// as a depth camera's spatial filter does (librealsense ships one); 0 = off. Only the mask's own valid
    /// pixels enter a window, so the filter never mixes in the background.
    #[serde(default = "default_median")]
    pub depth_median: u32,
    /// Complete the side hidden from the camera by symmetry (see [`complete_hidden_side`]).
    #[serde(default = "yes")]
    pub complete_hidden_side: bool,
}

fn yes() -> bool {
    true
}

fn default_median() -> u32 {
    2
}

impl Default for LiftConfig {
    fn default() -> Self {
        Self {
            max_points: 512,
            outlier_k: 3.0,
            outlier_floor: 0.005,
            size_trim: 0.02,
            min_points: 10,
            depth_median: default_median(),
            complete_hidden_side: true,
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

/// An object's footprint on the table as an oriented rectangle: the yaw of its first axis about
/// world z and its extents along its own axes. Skills grasp across it, not across the
/// axis-aligned box (a cube turned by 45° is 7 cm wide on the world axes but 5 cm on its own).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Footprint {
    /// Yaw of the footprint's x axis (rad, in [0, π/2)).
    pub yaw: f32,
    /// Extents along the footprint's x and y axes (m).
    pub extents: [f32; 2],
}

/// The correction of [`complete_hidden_side`].
struct Completion {
    /// Horizontal shift of the centre, away from the camera (m).
    shift: Vec3,
    /// The completed footprint, aligned with the viewing direction.
    footprint: Footprint,
    /// Area (m²) of the seen points' rectangle aligned with the viewing direction.
    seen_area: f32,
}

/// Symmetry completion of a one-sided view (as in Bohg et al., "Mind the gap", ICRA 2011, which
/// mirrors the visible part of an object to fill its hidden back): horizontally, a camera sees an
/// object's near side and only part of its far side. The width across the line of sight is seen
/// whole; when the seen depth along the line of sight is shorter than that width, the object is
/// taken to be as deep as it is wide (round and square cross-sections — balls, fruit, cans, cubes
/// — are), its far side is put that deep behind the near silhouette, and the centre moves back
/// accordingly. An object that really is shallower than it is wide (a box seen broadside) is
/// completed too deep: the limit of this prior.
fn complete_hidden_side(
    points: &[Vec3],
    camera: Vec3,
    centre: Vec3,
    trim: f32,
) -> Option<Completion> {
    let d = Vec3::new(centre.x - camera.x, centre.y - camera.y, 0.0).normalize_or_zero();
    if d == Vec3::ZERO || points.len() < 3 {
        return None;
    }
    let p = Vec3::new(-d.y, d.x, 0.0);
    let mut along: Vec<f32> = points.iter().map(|q| d.dot(*q)).collect();
    let mut across: Vec<f32> = points.iter().map(|q| p.dot(*q)).collect();
    let (s_lo, s_hi) = quantile_pair(&mut along, trim, 1.0 - trim);
    let (t_lo, t_hi) = quantile_pair(&mut across, trim, 1.0 - trim);
    let (depth, width) = (s_hi - s_lo, t_hi - t_lo);
    if depth >= width {
        return None;
    }
    let shift = d * ((s_lo + width) - s_hi) / 2.0;
    // The footprint's first axis runs along the line of sight. Its extent is the completed depth
    // plus the length that was guessed (the hidden part), so it is never the narrower axis: a
    // gripper closes across the measured width, where the centre is known, and the guess only
    // shifts the grasp along the fingers.
    use std::f32::consts::{FRAC_PI_2, PI};
    let yaw = d.y.atan2(d.x);
    let guessed = 2.0 * width - depth;
    // The footprint's first axis (yaw mod 90°) is the line of sight when its yaw mod 180° is
    // below 90°, else the second axis is.
    let extents = if yaw.rem_euclid(PI) < FRAC_PI_2 {
        [guessed, width]
    } else {
        [width, guessed]
    };
    Some(Completion {
        shift,
        footprint: Footprint {
            yaw: yaw.rem_euclid(FRAC_PI_2),
            extents,
        },
        seen_area: depth * width,
    })
}

/// The seen points are taken for a rectangle turned away from the line of sight (and not
/// completed by symmetry) when their rectangle aligned with the line of sight is this many times
/// the area of their smallest one: a round shape's rectangles are about alike at every yaw, a
/// turned one's are not (a 12 × 7 cm top turned 49° from it: 2.2 times). Set well clear of the
/// noise of ordinary views, whose completion toggling from frame to frame would move their
/// centres.
const TURNED_AREA_RATIO: f32 = 1.5;
/// ... and when their smallest rectangle is this many times longer than wide: a near-square one
/// (a small ball's few noisy points, a cube's top) says little about its orientation.
const TURNED_ASPECT: f32 = 1.6;

/// The angle between two footprint yaws modulo a quarter turn (rad, 0..=π/4).
#[cfg(test)]
fn quarter_turn_gap(a: f32, b: f32) -> f32 {
    let q = std::f32::consts::FRAC_PI_2;
    let d = (a - b).rem_euclid(q);
    d.min(q - d)
}

/// The footprint of a view's points seen from `camera`, and the shift of its centre (`centre`
/// being that of the seen points' box): the oriented-rectangle search on the points, or, when
/// `complete` and the seen part lies square to the line of sight, the symmetry completion of
/// its hidden side ([`complete_hidden_side`]). The symmetry prior holds for what is seen square
/// to the line of sight (a ball's near half, a cube face-on); when the seen part is a rectangle
/// turned away from it (a can lying obliquely, a turned box: their tops are seen whole), its own
/// orientation is the evidence, and completing it along the line of sight would square it.
fn view_footprint(
    points: &[Vec3],
    camera: Vec3,
    centre: Vec3,
    trim: f32,
    complete: bool,
) -> (Option<Footprint>, Vec3) {
    // The search on at most 96 of the points (17 yaws).
    let few: Vec<Vec3> = points
        .iter()
        .step_by(points.len().div_ceil(96).max(1))
        .copied()
        .collect();
    let searched = footprint(&few, trim);
    let completed = complete
        .then(|| complete_hidden_side(points, camera, centre, trim))
        .flatten()
        .filter(|c| {
            searched.is_none_or(|f| {
                let [a, b] = f.extents;
                let elongated = a.max(b) >= TURNED_ASPECT * a.min(b);
                !elongated || c.seen_area <= TURNED_AREA_RATIO * a * b
            })
        });
    match completed {
        Some(c) => (Some(c.footprint), c.shift),
        None => (searched, Vec3::ZERO),
    }
}

/// The footprint search: yaws every 10° over a quarter turn, then every 2.5° around the best.
const COARSE_STEP_DEG: f32 = 10.0;
/// See [`COARSE_STEP_DEG`].
const FINE_STEP_DEG: f32 = 2.5;

/// The smallest-area oriented rectangle (trimmed by `trim` at each end of both axes) around the
/// points' horizontal positions.
pub fn footprint(points: &[Vec3], trim: f32) -> Option<Footprint> {
    if points.len() < 3 {
        return None;
    }
    let mut a = Vec::with_capacity(points.len());
    let mut b = Vec::with_capacity(points.len());
    let mut at = |yaw: f32| {
        let (s, c) = yaw.sin_cos();
        a.clear();
        b.clear();
        for p in points {
            a.push(c * p.x + s * p.y);
            b.push(-s * p.x + c * p.y);
        }
        let (a_lo, a_hi) = quantile_pair(&mut a, trim, 1.0 - trim);
        let (b_lo, b_hi) = quantile_pair(&mut b, trim, 1.0 - trim);
        let (ex, ey) = (a_hi - a_lo, b_hi - b_lo);
        // Yaws are kept in [0, π/2): wrapping by an odd number of quarter turns swaps the axes.
        let quarter = (yaw / std::f32::consts::FRAC_PI_2).floor() as i32;
        Footprint {
            yaw: yaw.rem_euclid(std::f32::consts::FRAC_PI_2),
            extents: if quarter.rem_euclid(2) == 1 {
                [ey, ex]
            } else {
                [ex, ey]
            },
        }
    };
    let area = |f: &Footprint| f.extents[0] * f.extents[1];
    let best_of = |fs: Vec<Footprint>| {
        fs.into_iter()
            .min_by(|x, y| area(x).total_cmp(&area(y)))
            .expect("at least one yaw")
    };
    let coarse = best_of(
        (0..(90.0 / COARSE_STEP_DEG) as usize)
            .map(|k| at((k as f32 * COARSE_STEP_DEG).to_radians()))
            .collect(),
    );
    let steps = (COARSE_STEP_DEG / FINE_STEP_DEG) as i32;
    let mut fine: Vec<Footprint> = (-steps..=steps)
        .filter(|k| *k != 0)
        .map(|k| at(coarse.yaw + (k as f32 * FINE_STEP_DEG).to_radians()))
        .collect();
    fine.push(coarse);
    Some(best_of(fine))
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
    /// The oriented footprint (none with fewer than three points).
    pub footprint: Option<Footprint>,
    /// Downsampled inlier points (m), at most `max_points`.
    pub points: Vec<Vec3>,
    /// Mask pixels with valid depth.
    pub valid: usize,
    /// Mask pixels skipped for invalid depth (0, NaN, infinite).
    pub invalid_depth: usize,
    /// Points rejected as outliers (of those lifted: a large mask is sampled).
    pub outliers: usize,
}

fn median(v: &mut [f32]) -> f32 {
    crate::median::select_median(v)
}

/// The q-quantile (nearest rank) of `v`, reordering it (linear time).
#[cfg(test)]
fn quantile(v: &mut [f32], q: f32) -> f32 {
    let i = (((v.len() - 1) as f32 * q).round() as usize).min(v.len() - 1);
    let (_, x, _) = v.select_nth_unstable_by(i, f32::total_cmp);
    *x
}

/// The `q_lo`- and `q_hi`-quantiles of `v` (nearest rank, as [`quantile`]), reordering it: the
/// higher rank is selected first and the lower one inside the part below it, which holds the same
/// element at the same rank.
fn quantile_pair(v: &mut [f32], q_lo: f32, q_hi: f32) -> (f32, f32) {
    let last = v.len() - 1;
    let rank = |q: f32| ((last as f32 * q).round() as usize).min(last);
    let (i, j) = (rank(q_lo), rank(q_hi));
    let (a, b) = (i.min(j), i.max(j));
    let (below, xb, _) = v.select_nth_unstable_by(b, f32::total_cmp);
    let xb = *xb;
    let xa = if a == b {
        xb
    } else {
        *below.select_nth_unstable_by(a, f32::total_cmp).1
    };
    if i <= j { (xa, xb) } else { (xb, xa) }
}

/// Pixels of a mask lifted with the depth median, at most (a large mask is sampled evenly; its
/// robust statistics do not need every pixel).
const FILTERED_SAMPLES: usize = 256;

/// World points of (an even sample of at most [`FILTERED_SAMPLES`] of) the mask's pixels with
/// valid depth, each at the median depth of the mask's valid pixels within `radius` of it
/// (radius 0: the raw depth), and the number of mask pixels with valid depth.
fn mask_points(frame: &RgbdFrame, mask: &Mask, radius: u32) -> (Vec<Vec3>, usize) {
    let k = &frame.intrinsics;
    let valid = |z: f32| z > 0.0 && z.is_finite();
    let Some([u0, v0, u1, v1]) = mask.bbox() else {
        return (Vec::new(), 0);
    };
    // The mask's depths on a grid over its box (0 where not in the mask or invalid), and its
    // valid pixels in mask order. The pixels are sorted row-major, so the row is tracked, not
    // divided out of every index.
    let (bw, bh) = ((u1 - u0 + 1) as usize, (v1 - v0 + 1) as usize);
    let mut grid = vec![0.0f32; bw * bh];
    let mut valid_px: Vec<(u32, u32)> = Vec::with_capacity(mask.pixels.len());
    let width = k.width.max(1);
    let (mut v, mut row_start) = (v0, v0 * width);
    for &idx in &mask.pixels {
        if idx >= row_start + width {
            v = idx / width;
            row_start = v * width;
        }
        let u = idx - row_start;
        let z = frame.depth.get(idx as usize).copied().unwrap_or(0.0);
        if valid(z) {
            grid[(v - v0) as usize * bw + (u - u0) as usize] = z;
            valid_px.push((u, v));
        }
    }
    let r = radius as i64;
    let valid_count = valid_px.len();
    let stride = valid_count.div_ceil(FILTERED_SAMPLES).max(1);
    let samples: Vec<(u32, u32)> = valid_px.iter().step_by(stride).copied().collect();
    let depths = if r == 0 {
        let at = |&(u, v): &(u32, u32)| grid[(v - v0) as usize * bw + (u - u0) as usize];
        samples.iter().map(at).collect()
    } else {
        // Every sample's window (its valid neighbours), then all their medians at once.
        let side = (2 * r + 1) as usize;
        let mut windows = Vec::with_capacity(samples.len() * side * side);
        let mut ends = Vec::with_capacity(samples.len());
        for &(u, v) in &samples {
            let (gx, gy) = ((u - u0) as i64, (v - v0) as i64);
            let xs = (gx - r).max(0) as usize..=(gx + r).min(bw as i64 - 1) as usize;
            for y in (gy - r).max(0)..=(gy + r).min(bh as i64 - 1) {
                let row = &grid[y as usize * bw..(y as usize + 1) * bw];
                windows.extend(row[xs.clone()].iter().copied().filter(|z| *z > 0.0));
            }
            ends.push(windows.len());
        }
        crate::median::window_medians(&windows, &ends)
    };
    let lift = |(&(u, v), z): (&(u32, u32), f32)| {
        let p = k.deproject(u as f32, v as f32, z);
        frame.world_from_camera.transform_point(p)
    };
    let out = samples.iter().zip(depths).map(lift).collect();
    (out, valid_count)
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
    let pixels = mask.pixels.len();
    if pixels == 0 {
        return Err(LiftError::EmptyMask);
    }
    let (pts, valid) = mask_points(frame, mask, cfg.depth_median);
    if pts.len() < cfg.min_points {
        return Err(LiftError::TooFewPoints {
            pixels,
            valid,
            needed: cfg.min_points,
        });
    }
    let sampled = pts.len();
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
    let outliers = sampled - inliers.len();
    let centroid = inliers.iter().copied().sum::<Vec3>() / inliers.len() as f32;
    let mut size = Vec3::ZERO;
    let mut box_centre = Vec3::ZERO;
    for a in 0..3 {
        let mut col: Vec<f32> = inliers.iter().map(|p| p[a]).collect();
        let (lo, hi) = quantile_pair(&mut col, cfg.size_trim, 1.0 - cfg.size_trim);
        size[a] = hi - lo;
        box_centre[a] = (hi + lo) / 2.0;
    }
    let stride = inliers.len().div_ceil(cfg.max_points.max(1));
    let points: Vec<Vec3> = inliers.iter().step_by(stride.max(1)).copied().collect();
    let (footprint, shift) = view_footprint(
        &points,
        frame.world_from_camera.translation,
        box_centre,
        cfg.size_trim,
        cfg.complete_hidden_side,
    );
    box_centre += shift;
    size.x += shift.x.abs() * 2.0;
    size.y += shift.y.abs() * 2.0;
    Ok(Lifted {
        centroid,
        box_centre,
        size,
        footprint,
        points,
        valid,
        invalid_depth: pixels - valid,
        outliers,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hidden_half_of_a_round_object_is_completed_by_symmetry() {
        // The near half (towards a camera on +x) of a disc of radius 0.04 centred at (0.5, 0.1).
        let (c, r) = (Vec3::new(0.5, 0.1, 0.03), 0.04f32);
        let mut pts = Vec::new();
        for i in 0..=40 {
            for j in 0..=80 {
                let (x, y) = (i as f32 / 40.0 * r, (j as f32 / 40.0 - 1.0) * r);
                if x * x + y * y <= r * r {
                    pts.push(c + Vec3::new(x, y, 0.0));
                }
            }
        }
        let visible_centre = c + Vec3::new(r / 2.0, 0.0, 0.0);
        let done =
            complete_hidden_side(&pts, Vec3::new(2.0, 0.1, 1.0), visible_centre, 0.0).unwrap();
        assert!(
            (visible_centre + done.shift - c).length() < 1e-3,
            "{:?}",
            done.shift
        );
        // Along the line of sight (world x here): the completed depth plus the guessed half.
        let [along, across] = done.footprint.extents;
        assert!(
            (across - 2.0 * r).abs() < 1e-3 && (along - 3.0 * r).abs() < 1e-3,
            "{:?}",
            done.footprint
        );
        assert!(done.footprint.yaw.abs() < 1e-6);
        // A view that already shows the full depth is left alone.
        let full: Vec<Vec3> = pts.iter().flat_map(|p| [*p, 2.0 * c - *p]).collect();
        assert!(complete_hidden_side(&full, Vec3::new(2.0, 0.1, 1.0), c, 0.0).is_none());
        // Through the view's footprint: the half disc is completed.
        let (f, shift) = view_footprint(&pts, Vec3::new(2.0, 0.1, 1.0), visible_centre, 0.0, true);
        assert!((visible_centre + shift - c).length() < 1e-3, "{shift:?}");
        assert!((f.unwrap().extents[1] - 2.0 * r).abs() < 1e-3, "{f:?}");
    }

    #[test]
    fn a_rectangle_turned_from_the_line_of_sight_keeps_its_own_footprint() {
        // The whole top of a can lying on its side (0.122 × 0.066 m) turned 49° from the line of
        // sight of a camera on +x: seen shallower along the line of sight than across it, which
        // would make the symmetry completion square it along the line of sight.
        let yaw = 49f32.to_radians();
        let (s, c) = yaw.sin_cos();
        let mut pts = Vec::new();
        for i in 0..=61 {
            for j in 0..=33 {
                let (x, y) = (i as f32 * 0.002 - 0.061, j as f32 * 0.002 - 0.033);
                pts.push(Vec3::new(c * x - s * y + 0.4, s * x + c * y, 0.03));
            }
        }
        let camera = Vec3::new(2.0, 0.0, 1.0);
        let centre = Vec3::new(0.4, 0.0, 0.03);
        assert!(complete_hidden_side(&pts, camera, centre, 0.0).is_some());
        let (f, shift) = view_footprint(&pts, camera, centre, 0.0, true);
        let f = f.unwrap();
        assert_eq!(shift, Vec3::ZERO);
        assert!(quarter_turn_gap(f.yaw, yaw) < 0.03, "{f:?}");
        let (long, short) = (
            f.extents[0].max(f.extents[1]),
            f.extents[0].min(f.extents[1]),
        );
        assert!(
            (long - 0.122).abs() < 0.004 && (short - 0.066).abs() < 0.004,
            "{f:?}"
        );
    }

    #[test]
    fn the_footprint_of_a_turned_rectangle_is_found() {
        // A 0.10 × 0.04 m rectangle of points turned by 30°.
        let yaw = 30f32.to_radians();
        let (s, c) = yaw.sin_cos();
        let mut pts = Vec::new();
        for i in 0..=50 {
            for j in 0..=20 {
                let (x, y) = (i as f32 * 0.002 - 0.05, j as f32 * 0.002 - 0.02);
                pts.push(Vec3::new(c * x - s * y + 0.4, s * x + c * y, 0.02));
            }
        }
        let f = footprint(&pts, 0.0).unwrap();
        assert!((f.yaw - yaw).abs() < 0.03, "{f:?}");
        assert!(
            (f.extents[0] - 0.10).abs() < 0.003 && (f.extents[1] - 0.04).abs() < 0.003,
            "{f:?}"
        );
    }
    use crate::{Intrinsics, Pose};

    #[test]
    fn a_quantile_pair_is_two_quantiles() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        for _ in 0..500 {
            let n = rng.random_range(1..300);
            // Few distinct values, so ties are common.
            let v: Vec<f32> = (0..n)
                .map(|_| rng.random_range(0..40) as f32 * 0.5)
                .collect();
            let (lo, hi) = (rng.random_range(0.0..0.6f32), rng.random_range(0.4..1.0f32));
            let want = (quantile(&mut v.clone(), lo), quantile(&mut v.clone(), hi));
            assert_eq!(
                quantile_pair(&mut v.clone(), lo, hi),
                want,
                "{v:?} {lo} {hi}"
            );
        }
    }

    #[test]
    fn the_bounding_box_is_the_extremes_of_the_pixels() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        for _ in 0..200 {
            let (w, h) = (rng.random_range(1..40u32), rng.random_range(1..40u32));
            let bits: Vec<bool> = (0..w * h).map(|_| rng.random_bool(0.05)).collect();
            let m = Mask::from_bits(w, h, &bits);
            let us = m.pixels.iter().map(|k| k % w);
            let vs = m.pixels.iter().map(|k| k / w);
            let want = (!m.pixels.is_empty()).then(|| {
                [
                    us.clone().min().unwrap(),
                    vs.clone().min().unwrap(),
                    us.max().unwrap(),
                    vs.max().unwrap(),
                ]
            });
            assert_eq!(m.bbox(), want);
        }
    }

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
        // The outlier test on its own (no depth median).
        let raw = LiftConfig {
            depth_median: 0,
            ..Default::default()
        };
        let l = lift(&f, &m, &raw).unwrap();
        assert_eq!((l.valid, l.invalid_depth, l.outliers), (98, 2, 1));
        assert!((l.centroid.z - 2.0).abs() < 1e-6);
        // The default median filter already replaces the spike by its neighbours' depth.
        let l = lift(&f, &m, &LiftConfig::default()).unwrap();
        assert_eq!((l.valid, l.invalid_depth, l.outliers), (98, 2, 0));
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
        // Only the wanted ids, each mask as the full split gives it.
        let ids = [0, 3, 3, 7, 0, 7, 3, 0, 9];
        let every = Mask::all_from_ids(&ids, 3, 3);
        let some = Mask::from_ids_where(&ids, 3, 3, |id| id == 3 || id == 9);
        let expected: Vec<_> = every
            .into_iter()
            .filter(|(id, _)| *id == 3 || *id == 9)
            .collect();
        assert_eq!(some, expected);
    }

    #[test]
    fn masks_from_long_runs_are_the_pixels_of_each_id() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
        for _ in 0..100 {
            // Runs of every length around the 16-pixel step, from a few ids.
            let mut ids = Vec::new();
            while ids.len() < 700 {
                let id = rng.random_range(0..5u32);
                let run = rng.random_range(1..50usize);
                ids.extend(std::iter::repeat_n(id, run));
            }
            let (w, h) = (35u32, (ids.len() as u32).div_ceil(35));
            ids.resize((w * h) as usize, 0);
            let got = Mask::from_ids_where(&ids, w, h, |id| id != 2);
            let mut want: Vec<(u32, Mask)> = Vec::new();
            for id in [0, 1, 3, 4] {
                let pixels: Vec<u32> = (0..ids.len() as u32)
                    .filter(|k| ids[*k as usize] == id)
                    .collect();
                if !pixels.is_empty() {
                    want.push((
                        id,
                        Mask {
                            width: w,
                            height: h,
                            pixels,
                        },
                    ));
                }
            }
            assert_eq!(got, want);
        }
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
