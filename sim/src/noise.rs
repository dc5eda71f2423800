//! A RealSense-like sensor model applied on top of the ideal render.
//!
//! In order: depth discontinuities (and pixels next to the background) become invalid, Gaussian
//! depth noise with RMS `σ(z) = k·z²` is added (k = 0.01 m⁻¹ gives 2 % of distance at 2 m, the
//! D435i datasheet figure, and 1 % at 1 m), depths outside the camera's range become invalid,
//! depth is quantised to the z16 unit (1 mm), and mild Gaussian noise is added to each colour
//! channel. Every draw comes from a ChaCha8 generator seeded with the episode seed and keyed by the
//! frame index, so a frame's noise does not depend on which frames were rendered before it.
//!
//! A frame needs over a million Gaussian draws; depth draws come from a 65 536-entry inverse-CDF
//! table indexed by 16 random bits (four draws per 64-bit word), which is several times faster
//! than a ziggurat per draw. The table holds Φ⁻¹((i + ½) / 65 536), so the draws are a 16-bit
//! quantile discretisation of N(0, 1): unit variance to 1e-4, tails to ±4.3σ. Colour noise, whole
//! 8-bit levels, comes from a 256-entry table of rounded quantiles (8 draws per word).

use std::sync::OnceLock;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Φ⁻¹(p), the standard normal quantile for p in (0, 1): Acklam's rational approximation
/// (relative error below 1.2e-9, far finer than the f32 table it fills).
pub fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.38357751867269e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

fn normal_table() -> &'static [f32] {
    static TABLE: OnceLock<Vec<f32>> = OnceLock::new();
    TABLE.get_or_init(|| {
        (0..65536)
            .map(|i| normal_quantile((i as f64 + 0.5) / 65536.0) as f32)
            .collect()
    })
}

/// Standard normal draws, four per 64-bit word of `rng`.
struct Normals<'a> {
    rng: &'a mut ChaCha8Rng,
    table: &'static [f32],
    word: u64,
    left: u32,
}

impl<'a> Normals<'a> {
    fn new(rng: &'a mut ChaCha8Rng) -> Self {
        Self {
            rng,
            table: normal_table(),
            word: 0,
            left: 0,
        }
    }

    #[inline]
    fn next(&mut self) -> f32 {
        if self.left == 0 {
            self.word = self.rng.next_u64();
            self.left = 4;
        }
        let i = (self.word & 0xffff) as usize;
        self.word >>= 16;
        self.left -= 1;
        self.table[i]
    }
}

use crate::render::RenderOutput;

/// Parameters of the sensor model.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensorNoise {
    /// Whether noise is applied at all (`false` gives the ideal render, still quantised to 1 mm).
    pub enabled: bool,
    /// k in σ(z) = k·z² (m⁻¹).
    pub depth_rms_per_m2: f32,
    /// Depth unit of the z16 stream (m); librealsense's default depth scale is 0.001.
    pub depth_unit: f32,
    /// A neighbour whose ideal depth differs by more than this fraction of the pixel's depth marks
    /// a discontinuity; both sides lose their depth (stereo matching fails there).
    pub edge_relative_jump: f32,
    /// Standard deviation of colour noise, in 8-bit levels.
    pub color_sigma: f32,
}

impl Default for SensorNoise {
    fn default() -> Self {
        Self {
            enabled: true,
            depth_rms_per_m2: 0.01,
            depth_unit: 0.001,
            edge_relative_jump: 0.04,
            color_sigma: 2.0,
        }
    }
}

impl SensorNoise {
    /// The model with noise switched off (quantisation and range still apply).
    pub fn off() -> Self {
        Self {
            enabled: false,
            ..Self::default()
        }
    }

    /// The depth RMS the model specifies at distance `z` (m).
    pub fn depth_rms(&self, z: f32) -> f32 {
        self.depth_rms_per_m2 * z * z
    }

    /// Applies the model in place to a rendered frame. `range` is the camera's valid depth range.
    pub fn apply(&self, out: &mut RenderOutput, range: (f32, f32), seed: u64, frame_index: u64) {
        let (w, h) = (out.width as usize, out.height as usize);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(frame_index);
        if self.enabled {
            let mut normal = Normals::new(&mut rng);
            let ideal = out.depth.clone();
            let jump = |a: f32, b: f32| (a - b).abs() > self.edge_relative_jump * a.max(b);
            // Row by row over slices (the neighbours' bounds checked once per row, not per pixel).
            for (y, row_out) in out.depth.chunks_exact_mut(w).enumerate().take(h) {
                let row = &ideal[y * w..(y + 1) * w];
                let up = (y > 0).then(|| &ideal[(y - 1) * w..y * w]);
                let down = (y + 1 < h).then(|| &ideal[(y + 1) * w..(y + 2) * w]);
                for x in 0..w {
                    let z = row[x];
                    if z <= 0.0 {
                        continue;
                    }
                    let edge = (x > 0 && jump(z, row[x - 1]))
                        || (x + 1 < w && jump(z, row[x + 1]))
                        || up.is_some_and(|r| jump(z, r[x]))
                        || down.is_some_and(|r| jump(z, r[x]));
                    row_out[x] = if edge {
                        0.0
                    } else {
                        z + normal.next() * self.depth_rms(z)
                    };
                }
            }
            // Colour noise rounds to whole levels, so it is drawn whole: 8 draws per 64-bit word
            // from a 256-entry table of round(σ·Φ⁻¹((i + ½) / 256)) (tails to ±2.7σ).
            let levels: Vec<i16> = (0..256)
                .map(|i| {
                    (self.color_sigma as f64 * normal_quantile((i as f64 + 0.5) / 256.0)).round()
                        as i16
                })
                .collect();
            let rng = normal.rng;
            for chunk in out.color.chunks_mut(8) {
                let mut word = rng.next_u64();
                for c in chunk {
                    let n = levels[(word & 0xff) as usize];
                    word >>= 8;
                    *c = (*c as i16 + n).clamp(0, 255) as u8;
                }
            }
        }
        for z in out.depth.iter_mut() {
            *z = if *z < range.0 || *z > range.1 || !z.is_finite() {
                0.0
            } else {
                // z > 0 here, so adding ½ and truncating is `round` (half away from zero) without
                // a libm call per pixel.
                ((*z / self.depth_unit + 0.5) as u32) as f32 * self.depth_unit
            };
        }
    }
}

/// Converts metres to z16 (units of `unit`, 0 = invalid, saturating at 65535).
pub fn to_z16(depth: &[f32], unit: f32) -> Vec<u16> {
    depth
        .iter()
        .map(|z| {
            if *z > 0.0 && z.is_finite() {
                (z / unit).round().min(65535.0) as u16
            } else {
                0
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(z: f32, w: u32, h: u32) -> RenderOutput {
        RenderOutput {
            width: w,
            height: h,
            color: vec![128; (w * h * 3) as usize],
            depth: vec![z; (w * h) as usize],
            ids: vec![1; (w * h) as usize],
        }
    }

    #[test]
    fn off_only_quantises_and_clips_range() {
        let mut o = flat(1.23456, 4, 4);
        o.depth[3] = 12.0;
        o.depth[5] = 0.05;
        SensorNoise::off().apply(&mut o, (0.1, 10.0), 1, 0);
        assert_eq!(o.depth[0], (1235.0f32) * 0.001);
        assert_eq!(o.depth[3], 0.0);
        assert_eq!(o.depth[5], 0.0);
        assert!(o.color.iter().all(|c| *c == 128));
        assert_eq!(to_z16(&o.depth, 0.001)[0], 1235);
        assert_eq!(to_z16(&o.depth, 0.001)[3], 0);
    }

    #[test]
    fn discontinuities_lose_depth() {
        let mut o = flat(1.0, 6, 1);
        for z in &mut o.depth[3..] {
            *z = 2.0;
        }
        SensorNoise::default().apply(&mut o, (0.1, 10.0), 1, 0);
        assert_eq!(o.depth[2], 0.0);
        assert_eq!(o.depth[3], 0.0);
        assert!(o.depth[0] > 0.9 && o.depth[5] > 1.8);
    }

    #[test]
    fn the_quantile_table_is_a_standard_normal() {
        // Reference quantiles (scipy.stats.norm.ppf).
        for (p, z) in [
            (0.5, 0.0),
            (0.975, 1.959963984540054),
            (0.841344746068543, 1.0),
            (0.001, -3.090232306167813),
            (1e-5, -4.264890793922825),
        ] {
            assert!((normal_quantile(p) - z).abs() < 1e-8, "Φ⁻¹({p})");
        }
        let t = normal_table();
        let n = t.len() as f64;
        let mean = t.iter().map(|x| *x as f64).sum::<f64>() / n;
        let var = t.iter().map(|x| (*x as f64).powi(2)).sum::<f64>() / n;
        assert!(
            mean.abs() < 1e-6 && (var - 1.0).abs() < 2e-4,
            "{mean} {var}"
        );
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut g = Normals::new(&mut rng);
        let draws: Vec<f64> = (0..400_000).map(|_| g.next() as f64).collect();
        let share = draws.iter().filter(|x| x.abs() < 1.0).count() as f64 / draws.len() as f64;
        assert!((share - 0.682689).abs() < 0.003, "{share}");
    }

    #[test]
    fn same_seed_same_noise_other_frame_other_noise() {
        let run = |seed, frame| {
            let mut o = flat(1.5, 16, 16);
            SensorNoise::default().apply(&mut o, (0.1, 10.0), seed, frame);
            o
        };
        assert_eq!(run(3, 7), run(3, 7));
        assert_ne!(run(3, 7), run(3, 8));
        assert_ne!(run(3, 7), run(4, 7));
    }
}
