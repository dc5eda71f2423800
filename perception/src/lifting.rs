//! 3D lifting: the pixels under a mask back-projected with x_c = d(u)·K⁻¹[u v 1]ᵀ, moved to the
//! world frame, with invalid depth skipped, outliers rejected, a robust centroid and size, and a
//! bounded, downsampled point set.

use glam::Vec3;
use serde::{Deserialize, Serialize};
use std::f32::consts::{FRAC_PI_2, PI};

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
/// taken to be as deep as it is wide (round and square cross-sections — balls, fruit, cans
/// standing, cubes — are), its far side is put that deep behind the near silhouette, and the
/// centre moves back accordingly. An object that really is shallower than it is wide (a box seen
/// broadside) is completed too deep: the limit of this prior. An elongated view (a can lying) is
/// completed across its own shorter side instead ([`complete_short_side`]).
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
/// A seen footprint this many times longer than wide shows which way the object lies (see
/// [`view_footprint`]); a near-square one (a small ball's few noisy points, a cube's top) says
/// little about its orientation.
const TURNED_ASPECT: f32 = 1.6;

/// The angle between two footprint yaws modulo a quarter turn (rad, 0..=π/4).
#[cfg(test)]
fn quarter_turn_gap(a: f32, b: f32) -> f32 {
    let q = std::f32::consts::FRAC_PI_2;
    let d = (a - b).rem_euclid(q);
    d.min(q - d)
}

/// A view's seen height must be at least this share of its footprint's shorter side for that side
/// to be taken for a round section (a can or a marker lying: as high as thick); a flatter object
/// (a phone, a sponge lying flat) shows its whole top, and nothing of it is hidden.
const ROUND_HEIGHT: f32 = 0.6;

/// The shorter side of an elongated footprint `f` completed in the footprint's own axes by a
/// round-section prior (a can or a marker lying is as thick as it is high): of a round section of
/// diameter `D`, a camera at elevation `e` sees `D·(1 + sin e)/2` along the line of sight and all
/// of it across, so the share `c·(1 − sin e)/2` is hidden, `c` being the cosine between the shorter side and the
/// line of sight (a can lying broadside hides the most, end-on nothing). The centre moves away
/// from the camera along that side by half what was hidden. Not for a flat object
/// ([`ROUND_HEIGHT`]).
fn complete_short_side(camera: Vec3, centre: Vec3, f: Footprint, height: f32) -> (Footprint, Vec3) {
    let [a, b] = f.extents;
    let (short, long) = (a.min(b), a.max(b));
    let (sin, cos) = f.yaw.sin_cos();
    let u = if a <= b {
        Vec3::new(cos, sin, 0.0)
    } else {
        Vec3::new(-sin, cos, 0.0)
    };
    let sight = Vec3::new(centre.x - camera.x, centre.y - camera.y, 0.0);
    let d = sight.normalize_or_zero();
    if height < ROUND_HEIGHT * short || d == Vec3::ZERO {
        return (f, Vec3::ZERO);
    }
    let elevation = (camera.z - centre.z)
        .atan2(sight.length())
        .clamp(0.0, FRAC_PI_2);
    let along = u.dot(d);
    let hidden = along.abs() * (1.0 - elevation.sin()) / 2.0;
    let full = (short / (1.0 - hidden)).min(long);
    let shift = u * along.signum() * (full - short) / 2.0;
    let extents = if a <= b { [full, b] } else { [a, full] };
    (
        Footprint {
            yaw: f.yaw,
            extents,
        },
        shift,
    )
}

/// The footprint of a view's points seen from `camera`, and the shift of its centre (`centre`
/// being that of the seen points' box): the oriented-rectangle search on the points, completed
/// when `complete`.
///
/// - A low elongated seen shape ([`TURNED_ASPECT`], seen lower than its longer side: a can or a
///   marker lying, a phone) shows which way the object lies: its shorter side is completed in its
///   own axes ([`complete_short_side`]), never along the line of sight, which would make a can
///   lying broadside as deep as it is long.
/// - Otherwise (a ball, a cube, a can standing) the symmetry completion of the hidden side along
///   the line of sight ([`complete_hidden_side`]): it holds for what is seen square to the line
///   of sight; an elongated seen part turned away from it ([`TURNED_AREA_RATIO`]) keeps its own
///   orientation, which completing along the line of sight would square.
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
    if !complete {
        return (searched, Vec3::ZERO);
    }
    let elongated = searched.filter(|f| {
        let [a, b] = f.extents;
        a.max(b) >= TURNED_ASPECT * a.min(b)
    });
    if let Some(f) = elongated {
        let mut z: Vec<f32> = points.iter().map(|p| p.z).collect();
        let (z_lo, z_hi) = quantile_pair(&mut z, trim, 1.0 - trim);
        let height = z_hi - z_lo;
        if height < f.extents[0].max(f.extents[1]) {
            let (f, shift) = complete_short_side(camera, centre, f, height);
            return (Some(f), shift);
        }
    }
    let completed = complete_hidden_side(points, camera, centre, trim).filter(|c| {
        elongated.is_none_or(|f| c.seen_area <= TURNED_AREA_RATIO * f.extents[0] * f.extents[1])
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

/// The `q_lo`- and `q_hi`-quantiles of `v` (nearest rank, as [`quantile`]), possibly reordering
/// it. Ranks within [`TAIL`] of both ends (the trimmed extents) are read off one pass that keeps
/// the smallest and largest few values ([`tail_ranks`]); otherwise the higher rank is selected
/// first and the lower one inside the part below it, which holds the same element at the same
/// rank.
fn quantile_pair(v: &mut [f32], q_lo: f32, q_hi: f32) -> (f32, f32) {
    let last = v.len() - 1;
    let rank = |q: f32| ((last as f32 * q).round() as usize).min(last);
    let (i, j) = (rank(q_lo), rank(q_hi));
    let (a, b) = (i.min(j), i.max(j));
    if a < TAIL && last - b < TAIL {
        let (xa, xb) = tail_ranks(v, a, b);
        return if i <= j { (xa, xb) } else { (xb, xa) };
    }
    let (below, xb, _) = v.select_nth_unstable_by(b, f32::total_cmp);
    let xb = *xb;
    let xa = if a == b {
        xb
    } else {
        *below.select_nth_unstable_by(a, f32::total_cmp).1
    };
    if i <= j { (xa, xb) } else { (xb, xa) }
}

/// Ranks this near an end of a slice are found by [`tail_ranks`] (see [`quantile_pair`]).
const TAIL: usize = 8;

/// The key ordering `f32`s as [`f32::total_cmp`] does (its own transform of the bits).
fn total_key(x: f32) -> i32 {
    let bits = x.to_bits() as i32;
    bits ^ (((bits >> 31) as u32) >> 1) as i32
}

/// Values side by side in [`tail_ranks`].
const TAIL_LANES: usize = 8;

/// The values of rank `a` and `b` of `v` in [`f32::total_cmp`] order (`a` < [`TAIL`], and `b`
/// within [`TAIL`] of the last rank): the same values as `select_nth_unstable_by`, without
/// branching on the values. The low one is the `a + 1`-th smallest key ([`kth_smallest_key`]),
/// the high one the `len - b`-th smallest of the keys' complements (`!k` orders keys the other way
/// round).
fn tail_ranks(v: &[f32], a: usize, b: usize) -> (f32, f32) {
    let value = |k: i32| f32::from_bits((k ^ (((k >> 31) as u32) >> 1) as i32) as u32);
    (
        value(kth_smallest_key::<false>(v, a + 1)),
        value(!kth_smallest_key::<true>(v, v.len() - b)),
    )
}

/// The `k`-th smallest (1 ≤ `k` ≤ [`TAIL`], `k` ≤ `v.len()`) of the values' keys
/// ([`total_key`]), or of their complements when `NOT`.
fn kth_smallest_key<const NOT: bool>(v: &[f32], k: usize) -> i32 {
    // One body per `k`, so that its rows stay in registers.
    macro_rules! by_k {
        ($($k:literal)*) => {
            match k {
                $($k => kth_smallest_dispatch::<$k, NOT>(v),)*
                _ => unreachable!("k = {k} is outside 1..=TAIL"),
            }
        };
    }
    by_k!(1 2 3 4 5 6 7 8)
}

/// [`kth_smallest_in_lanes`] with eight-wide integer minima and maxima where the CPU has them.
fn kth_smallest_dispatch<const K: usize, const NOT: bool>(v: &[f32]) -> i32 {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { kth_smallest_avx2::<K, NOT>(v) };
    }
    kth_smallest_in_lanes::<K, NOT>(v)
}

/// See [`kth_smallest_dispatch`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn kth_smallest_avx2<const K: usize, const NOT: bool>(v: &[f32]) -> i32 {
    kth_smallest_in_lanes::<K, NOT>(v)
}

/// Eight lanes each keep their own `K` smallest keys, sorted (row `s` holds every lane's
/// `s`-th), by a chain of minima and maxima that every new key runs down: the same steps in every
/// lane, so they vectorise. The overall `K` smallest are among the lanes' ones; lanes `h` apart
/// (h = 4, 2, 1) are then merged by the first step of Batcher's bitonic merge (the smaller of a
/// list's `s`-th and the other's `(K-1-s)`-th are the `K` smallest of both) and sorted again
/// (odd–even transposition, `K` rounds), which leaves every lane with the overall ones.
#[inline(always)]
fn kth_smallest_in_lanes<const K: usize, const NOT: bool>(v: &[f32]) -> i32 {
    let key = |x: f32| if NOT { !total_key(x) } else { total_key(x) };
    let mut rows = [[i32::MAX; TAIL_LANES]; K];
    let mut run_down = |mut x: [i32; TAIL_LANES]| {
        for row in rows.iter_mut() {
            for l in 0..TAIL_LANES {
                (row[l], x[l]) = (row[l].min(x[l]), row[l].max(x[l]));
            }
        }
    };
    let chunks = v.chunks_exact(TAIL_LANES);
    let rest = chunks.remainder();
    for c in chunks {
        run_down(std::array::from_fn(|l| key(c[l])));
    }
    if !rest.is_empty() {
        // Padded with the largest key, which the rows already hold.
        run_down(std::array::from_fn(|l| {
            rest.get(l).map_or(i32::MAX, |x| key(*x))
        }));
    }
    for h in [4, 2, 1] {
        let partner: [[i32; TAIL_LANES]; K] =
            std::array::from_fn(|s| std::array::from_fn(|l| rows[K - 1 - s][(l + h) % TAIL_LANES]));
        for (row, p) in rows.iter_mut().zip(&partner) {
            for l in 0..TAIL_LANES {
                row[l] = row[l].min(p[l]);
            }
        }
        for round in 0..K {
            for s in (round % 2..K.saturating_sub(1)).step_by(2) {
                let (below, above) = rows.split_at_mut(s + 1);
                for (x, y) in below[s].iter_mut().zip(above[0].iter_mut()) {
                    (*x, *y) = ((*x).min(*y), (*x).max(*y));
                }
            }
        }
    }
    rows[K - 1][0]
}

/// Pixels of a mask lifted with the depth median, at most (a large mask is sampled evenly; its
/// robust statistics do not need every pixel).
const FILTERED_SAMPLES: usize = 256;

/// A mask's pixels as runs along image rows, in mask order, and its box.
struct RowRuns {
    /// (row v, first column u, length) of each run.
    runs: Vec<(u32, u32, u32)>,
    /// As [`Mask::bbox`].
    bbox: [u32; 4],
}

/// The row runs of a mask's pixels, found 16 pixels at a time where they run on (a comparison
/// that vectorises); `None` when the mask is empty or not [`Mask::is_valid`].
fn row_runs(mask: &Mask) -> Option<RowRuns> {
    let (px, w) = (&mask.pixels, mask.width.max(1) as u64);
    let n = mask.width as u64 * mask.height as u64;
    let mut runs = Vec::new();
    let (mut u0, mut u1) = (u32::MAX, 0);
    let (mut i, mut prev_end) = (0, 0u64);
    while i < px.len() {
        let k0 = px[i];
        let mut j = i + 1;
        while let Some(block) = px.get(j..j + 16) {
            let base = k0.wrapping_add((j - i) as u32);
            let on = block
                .iter()
                .zip(0u32..)
                .fold(true, |on, (k, o)| on & (*k == base.wrapping_add(o)));
            if !on {
                break;
            }
            j += 16;
        }
        while j < px.len() && px[j] == k0.wrapping_add((j - i) as u32) {
            j += 1;
        }
        // Pixels k0 .. end, which must follow the last run and stay in the image (a run that
        // wrapped past u32::MAX ends beyond it).
        let end = k0 as u64 + (j - i) as u64;
        if (i > 0 && (k0 as u64) < prev_end) || end > n || end > 1 << 32 {
            return None;
        }
        prev_end = end;
        let mut k = k0 as u64;
        while k < end {
            let v = k / w;
            let e = end.min((v + 1) * w);
            let (u, len) = ((k - v * w) as u32, (e - k) as u32);
            u0 = u0.min(u);
            u1 = u1.max(u + len - 1);
            runs.push((v as u32, u, len));
            k = e;
        }
        i = j;
    }
    let (first, last) = (runs.first()?.0, runs.last()?.0);
    Some(RowRuns {
        runs,
        bbox: [u0, first, u1, last],
    })
}

/// World points of (an even sample of at most [`FILTERED_SAMPLES`] of) the mask's pixels with
/// valid depth, each at the median depth of the mask's valid pixels within `radius` of it
/// (radius 0: the raw depth), and the number of mask pixels with valid depth.
fn mask_points(frame: &RgbdFrame, mask: &RowRuns, radius: u32) -> (Vec<Vec3>, usize) {
    let k = &frame.intrinsics;
    let [u0, v0, u1, v1] = mask.bbox;
    // The mask's depths on a grid over its box (0 where not in the mask or invalid), run by run
    // (a loop without branches that vectorises), and each run's count of valid pixels. The grid
    // has a border of zeros as wide as the filter's radius, so that no window leaves it; a radius
    // past the box's longer side covers as much of the box as that side does.
    let (bw, bh) = ((u1 - u0 + 1) as usize, (v1 - v0 + 1) as usize);
    let r = (radius as usize).min(bw.max(bh));
    let gw = bw + 2 * r;
    let mut grid = vec![0.0f32; gw * (bh + 2 * r)];
    // The grid cell of image pixel (u, v).
    let cell = |u: u32, v: u32| (v - v0) as usize * gw + (u - u0) as usize + r * (gw + 1);
    let mut counts = Vec::with_capacity(mask.runs.len());
    let width = k.width as usize;
    for &(v, u, len) in &mask.runs {
        let dst = &mut grid[cell(u, v)..][..len as usize];
        // A frame shorter than its image holds no valid depth past its end.
        let src = frame
            .depth
            .get(v as usize * width + u as usize..)
            .unwrap_or(&[]);
        let src = &src[..src.len().min(len as usize)];
        let mut c = 0u32;
        for (d, &z) in dst.iter_mut().zip(src) {
            let ok = z > 0.0 && z.is_finite();
            *d = if ok { z } else { 0.0 };
            c += ok as u32;
        }
        counts.push(c);
    }
    let valid_count = counts.iter().map(|c| *c as usize).sum::<usize>();
    // Every `stride`-th valid pixel in mask order; runs that hold none are skipped whole.
    let stride = valid_count.div_ceil(FILTERED_SAMPLES).max(1);
    let mut samples: Vec<(u32, u32)> = Vec::with_capacity(valid_count.div_ceil(stride));
    let (mut seen, mut next) = (0usize, 0usize);
    for (&(v, u, len), &c) in mask.runs.iter().zip(&counts) {
        if seen + c as usize <= next {
            seen += c as usize;
            continue;
        }
        let row = cell(u, v);
        for (x, z) in (u..u + len).zip(&grid[row..row + len as usize]) {
            if *z > 0.0 {
                if seen == next {
                    samples.push((x, v));
                    next += stride;
                }
                seen += 1;
            }
        }
    }
    let depths = if r == 0 {
        samples.iter().map(|&(u, v)| grid[cell(u, v)]).collect()
    } else {
        // Every sample's median over its valid neighbours, all at once.
        let centres: Vec<(usize, usize)> = samples
            .iter()
            .map(|&(u, v)| ((u - u0) as usize + r, (v - v0) as usize + r))
            .collect();
        crate::median::grid_medians(&grid, gw, &centres, r)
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
    let runs = (mask.width == k.width && mask.height == k.height)
        .then(|| row_runs(mask))
        .flatten();
    let pixels = mask.pixels.len();
    let Some(runs) = runs else {
        if pixels == 0 && mask.width == k.width && mask.height == k.height {
            return Err(LiftError::EmptyMask);
        }
        return Err(LiftError::SizeMismatch {
            mask_w: mask.width,
            mask_h: mask.height,
            frame_w: k.width,
            frame_h: k.height,
        });
    };
    let (pts, valid) = mask_points(frame, &runs, cfg.depth_median);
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

    /// The points of a surface (`at(θ, φ)` with its outward normal) that a camera at `camera`
    /// sees: those facing it (occlusion by the body itself aside, which a convex body has none of).
    fn seen_surface(camera: Vec3, at: &dyn Fn(f32, f32) -> (Vec3, Vec3), table: f32) -> Vec<Vec3> {
        let mut pts = Vec::new();
        for i in 0..=120 {
            for j in 0..=120 {
                let (th, ph) = (
                    i as f32 / 120.0 * std::f32::consts::TAU,
                    j as f32 / 120.0 * PI,
                );
                let (p, n) = at(th, ph);
                if n.dot(camera - p) > 0.0 && p.z >= table {
                    pts.push(p);
                }
            }
        }
        pts
    }

    /// The box centre of points (the midpoint of their extents).
    fn box_centre(pts: &[Vec3]) -> Vec3 {
        let lo = pts.iter().copied().fold(Vec3::splat(f32::MAX), Vec3::min);
        let hi = pts.iter().copied().fold(Vec3::splat(f32::MIN), Vec3::max);
        (lo + hi) / 2.0
    }

    #[test]
    fn the_hidden_half_of_a_round_object_is_completed_by_symmetry() {
        // The part of a ball of radius 0.04 at (0.5, 0.1) that a camera up and along +x sees.
        let (c, r) = (Vec3::new(0.5, 0.1, 0.04), 0.04f32);
        let camera = Vec3::new(2.0, 0.1, 1.0);
        let ball = |th: f32, ph: f32| {
            let n = Vec3::new(ph.sin() * th.cos(), ph.sin() * th.sin(), ph.cos());
            (c + r * n, n)
        };
        let pts = seen_surface(camera, &ball, 0.0);
        let visible_centre = box_centre(&pts);
        let done = complete_hidden_side(&pts, camera, visible_centre, 0.0).unwrap();
        let completed = visible_centre + done.shift;
        assert!(
            (completed.truncate() - c.truncate()).length() < 2e-3,
            "{completed:?}"
        );
        // Along the line of sight (world x here): longer than across, which is the diameter.
        let [along, across] = done.footprint.extents;
        assert!(
            (across - 2.0 * r).abs() < 1e-3 && along > 2.0 * r,
            "{:?}",
            done.footprint
        );
        assert!(done.footprint.yaw.abs() < 1e-6);
        // A view that already shows the full depth is left alone.
        let full: Vec<Vec3> = pts.iter().flat_map(|p| [*p, 2.0 * c - *p]).collect();
        assert!(complete_hidden_side(&full, camera, c, 0.0).is_none());
        // Through the view's footprint: the ball is completed.
        let (f, shift) = view_footprint(&pts, camera, visible_centre, 0.0, true);
        assert!(
            ((visible_centre + shift).truncate() - c.truncate()).length() < 2e-3,
            "{shift:?}"
        );
        assert!((f.unwrap().extents[1] - 2.0 * r).abs() < 1e-3, "{f:?}");
    }

    #[test]
    fn a_can_lying_broadside_is_completed_as_deep_as_it_is_thick() {
        // A can (radius 0.033, 0.122 long) lying across the line of sight of a camera up along
        // +x: seen 0.122 wide and about 0.054 deep; it is 0.066 deep, not as deep as it is wide.
        let (c, r, half) = (Vec3::new(0.5, 0.0, 0.033), 0.033f32, 0.061f32);
        let camera = Vec3::new(1.6, 0.0, 1.0);
        let can = |th: f32, ph: f32| {
            // The side (θ around the axis along y, φ along it); its ends face ±y.
            let n = Vec3::new(th.cos(), 0.0, th.sin());
            let y = (ph / PI * 2.0 - 1.0) * half;
            (c + r * n + Vec3::new(0.0, y, 0.0), n)
        };
        let pts = seen_surface(camera, &can, 0.0);
        let visible_centre = box_centre(&pts);
        let (f, shift) = view_footprint(&pts, camera, visible_centre, 0.0, true);
        let f = f.unwrap();
        let (long, short) = (
            f.extents[0].max(f.extents[1]),
            f.extents[0].min(f.extents[1]),
        );
        assert!(
            (long - 0.122).abs() < 0.01 && (short - 0.066).abs() < 0.006,
            "{f:?}"
        );
        assert!(
            ((visible_centre + shift).truncate() - c.truncate()).length() < 0.01,
            "{shift:?}"
        );
    }

    #[test]
    fn a_can_lying_obliquely_is_completed_across_its_own_axis() {
        // The can of the test above turned 25° from broadside, 35° and end-on: completed across
        // its own shorter side (never squared along the line of sight), to about its diameter.
        for deg in [25f32, 35.0, 90.0] {
            let (c, r, half) = (Vec3::new(0.5, 0.0, 0.033), 0.033f32, 0.061f32);
            let camera = Vec3::new(1.6, 0.0, 1.0);
            let (s, k) = deg.to_radians().sin_cos();
            // The axis turned from world y towards world x by `deg`.
            let axis = Vec3::new(s, k, 0.0);
            let across = Vec3::new(k, -s, 0.0);
            let can = |th: f32, ph: f32| {
                let n = across * th.cos() + Vec3::Z * th.sin();
                let along = (ph / PI * 2.0 - 1.0) * half;
                (c + r * n + axis * along, n)
            };
            let pts = seen_surface(camera, &can, 0.0);
            let (f, shift) = view_footprint(&pts, camera, box_centre(&pts), 0.0, true);
            let f = f.unwrap();
            let (long, short) = (
                f.extents[0].max(f.extents[1]),
                f.extents[0].min(f.extents[1]),
            );
            assert!(
                (long - 0.122).abs() < 0.01 && (short - 0.066).abs() < 0.01,
                "{deg}°: {f:?}"
            );
            assert!(
                ((box_centre(&pts) + shift).truncate() - c.truncate()).length() < 0.01,
                "{deg}°: {shift:?}"
            );
        }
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
    fn tail_ranks_are_the_selected_ranks() {
        // Trimmed extents of up to 600 values (the ranks near both ends that the fast path takes),
        // ties, signed zeros and NaNs included: the values `select_nth_unstable_by` gives.
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
        let (mut fast, mut slow) = (0, 0);
        for _ in 0..2000 {
            let n = rng.random_range(1..600);
            let v: Vec<f32> = (0..n)
                .map(|_| match rng.random_range(0..50) {
                    0 => f32::NAN,
                    1 => -0.0,
                    2 => 0.0,
                    3 => -f32::NAN,
                    // The smallest key there is (a negative NaN, every payload bit set).
                    4 => f32::from_bits(u32::MAX),
                    5 => f32::INFINITY,
                    _ => rng.random_range(-20..20) as f32 * 0.25,
                })
                .collect();
            let trim = rng.random_range(0.0..0.05f32);
            let last = n - 1;
            let rank = |q: f32| ((last as f32 * q).round() as usize).min(last);
            if rank(trim) < TAIL && last - rank(1.0 - trim) < TAIL {
                fast += 1;
            } else {
                slow += 1;
            }
            let want = (
                quantile(&mut v.clone(), trim),
                quantile(&mut v.clone(), 1.0 - trim),
            );
            let got = quantile_pair(&mut v.clone(), trim, 1.0 - trim);
            assert_eq!(
                (got.0.to_bits(), got.1.to_bits()),
                (want.0.to_bits(), want.1.to_bits()),
                "{v:?} {trim}"
            );
        }
        // Both paths were taken.
        assert!(fast > 200 && slow > 200, "{fast} {slow}");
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

    /// A mask of random size (each side below `side`) whose pixels are set with probability `p`.
    fn random_mask(rng: &mut rand_chacha::ChaCha8Rng, side: u32, p: f64) -> Mask {
        use rand::RngExt;
        let (w, h) = (rng.random_range(1..side), rng.random_range(1..side));
        let bits: Vec<bool> = (0..w * h).map(|_| rng.random_bool(p)).collect();
        Mask::from_bits(w, h, &bits)
    }

    #[test]
    fn row_runs_are_the_masks_pixels_and_box() {
        // Random masks (sparse, blobs, whole rows that run on into the next), and broken ones:
        // unsorted, repeated, past the image, wrapping past u32::MAX.
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        for trial in 0..500 {
            let mut m = random_mask(&mut rng, 50, [0.03, 0.5, 0.97][trial % 3]);
            let (w, h) = (m.width, m.height);
            match trial % 10 {
                7 if m.pixels.len() > 1 => m.pixels.swap(0, 1),
                8 if !m.pixels.is_empty() => m.pixels.push(*m.pixels.last().unwrap()),
                9 => m.pixels.push(w * h),
                _ => {}
            }
            match row_runs(&m) {
                None => assert!(!m.is_valid() || m.pixels.is_empty(), "trial {trial}"),
                Some(r) => {
                    assert!(m.is_valid(), "trial {trial}");
                    assert_eq!(Some(r.bbox), m.bbox());
                    let mut pixels = Vec::new();
                    for &(v, u, len) in &r.runs {
                        assert!(len > 0 && u + len <= w, "trial {trial}");
                        pixels.extend((u..u + len).map(|x| v * w + x));
                    }
                    assert_eq!(pixels, m.pixels, "trial {trial}");
                }
            }
        }
        let wrapped = Mask {
            width: u32::MAX,
            height: 2,
            pixels: vec![u32::MAX, 0],
        };
        assert!(!wrapped.is_valid() && row_runs(&wrapped).is_none());
    }

    /// [`mask_points`] written plainly: every valid pixel in mask order, every `stride`-th of
    /// them, each at the median of the valid mask pixels within `radius`.
    fn mask_points_reference(frame: &RgbdFrame, mask: &Mask, radius: u32) -> (Vec<Vec3>, usize) {
        let w = frame.intrinsics.width as i64;
        let depth = |k: u32| frame.depth.get(k as usize).copied().unwrap_or(0.0);
        let valid = |k: u32| depth(k) > 0.0 && depth(k).is_finite();
        let valid_px: Vec<u32> = mask.pixels.iter().copied().filter(|k| valid(*k)).collect();
        let stride = valid_px.len().div_ceil(FILTERED_SAMPLES).max(1);
        let r = radius as i64;
        let points = valid_px
            .iter()
            .step_by(stride)
            .map(|&k| {
                let (u, v) = ((k as i64 % w), (k as i64 / w));
                let mut window: Vec<f32> = mask
                    .pixels
                    .iter()
                    .copied()
                    .filter(|q| valid(*q))
                    .filter(|q| {
                        ((*q as i64 % w) - u).abs() <= r && ((*q as i64 / w) - v).abs() <= r
                    })
                    .map(depth)
                    .collect();
                let z = crate::median::select_median(&mut window);
                let p = frame.intrinsics.deproject(u as f32, v as f32, z);
                frame.world_from_camera.transform_point(p)
            })
            .collect();
        (points, valid_px.len())
    }

    #[test]
    fn mask_points_are_the_plain_medians_of_the_valid_pixels() {
        // Random masks over depth with holes (0, NaN, ±∞, negative), radii 0 to 4 (3 and 4 are
        // over the network, and past the box of a small mask), some frames short of depth.
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
        for trial in 0..400 {
            let mask = random_mask(&mut rng, 40, [0.05, 0.4, 0.9][trial % 3]);
            let (w, h) = (mask.width, mask.height);
            let mut depth: Vec<f32> = (0..w * h)
                .map(|_| match rng.random_range(0..12) {
                    0 => 0.0,
                    1 => f32::NAN,
                    2 => f32::INFINITY,
                    3 => -0.5,
                    4 => 0.7,
                    _ => rng.random_range(0.3..1.5f32),
                })
                .collect();
            if trial % 7 == 0 {
                depth.truncate(rng.random_range(0..depth.len() + 1));
            }
            let f = frame(depth, w, h);
            let Some(runs) = row_runs(&mask) else {
                continue;
            };
            let radius = (trial % 5) as u32;
            let (got, got_valid) = mask_points(&f, &runs, radius);
            let (want, want_valid) = mask_points_reference(&f, &mask, radius);
            assert_eq!(got_valid, want_valid, "trial {trial}");
            let bits = |v: &[Vec3]| -> Vec<[u32; 3]> {
                v.iter().map(|p| p.to_array().map(f32::to_bits)).collect()
            };
            assert_eq!(bits(&got), bits(&want), "trial {trial}");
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
