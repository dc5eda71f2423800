//! A RealSense-like sensor model applied on top of the ideal render.
//!
//! In order: depth discontinuities (and pixels next to the background) become invalid, Gaussian
//! depth noise with RMS `σ(z) = k·z²` is added (k = 0.01 m⁻¹ gives 2 % of distance at 2 m, the
//! D435i datasheet figure, and 1 % at 1 m), depths outside the camera's range become invalid,
//! depth is quantised to the z16 unit (1 mm), and mild Gaussian noise is added to each colour
//! channel.
//!
//! **Where the draws come from.** A frame needs over a million Gaussian draws. They are drawn once
//! per episode into a [`NoiseBank`] (one standard normal per pixel, one whole colour level per
//! channel, from a ChaCha8 generator seeded with the episode seed) and each frame reads the bank
//! from its own offset, drawn from the generator's stream numbered by the frame index, so a
//! frame's noise does not depend on which frames were rendered before it. Within a frame the
//! draws are independent; from frame to frame a pixel gets another draw (unless two offsets
//! coincide, one chance in `width·height`), so the noise averages out over frames as white noise
//! does. What it does not have is a new pattern each frame: a frame's pattern is another frame's
//! shifted along the pixel order, which nothing downstream (per-pixel filters, per-mask
//! statistics) can tell apart from fresh noise, and which cuts the model's per-frame cost to the
//! arithmetic.
//!
//! Depth draws come from a 65 536-entry inverse-CDF table indexed by 16 random bits: the table
//! holds Φ⁻¹((i + ½) / 65 536), so the draws are a 16-bit quantile discretisation of N(0, 1): unit
//! variance to 1e-4, tails to ±4.3σ. Colour noise, whole 8-bit levels, comes from a 256-entry
//! table of rounded quantiles.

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

/// The noise of an episode, drawn once: `2·n` standard normals for the depth of an image of `n`
/// pixels and `2·3n` whole colour levels (each half equal to the other, so that every frame's
/// window, from any offset below `n`, is one contiguous slice).
#[derive(Clone, Debug, PartialEq)]
pub struct NoiseBank {
    seed: u64,
    pixels: usize,
    color_sigma: f32,
    depth: Vec<f32>,
    color: Vec<i8>,
}

impl NoiseBank {
    /// Draws the bank of episode `seed` for images of `pixels` pixels and colour noise of
    /// `color_sigma` 8-bit levels.
    pub fn new(seed: u64, pixels: usize, color_sigma: f32) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let table = normal_table();
        let mut depth = Vec::with_capacity(2 * pixels);
        while depth.len() < pixels {
            let mut word = rng.next_u64();
            for _ in 0..4 {
                depth.push(table[(word & 0xffff) as usize]);
                word >>= 16;
            }
        }
        depth.truncate(pixels);
        depth.extend_from_within(..);
        // Colour noise rounds to whole levels, so it is drawn whole: 8 draws per 64-bit word from
        // a 256-entry table of round(σ·Φ⁻¹((i + ½) / 256)) (tails to ±2.7σ).
        let levels: Vec<i8> = (0..256)
            .map(|i| {
                (color_sigma as f64 * normal_quantile((i as f64 + 0.5) / 256.0))
                    .round()
                    .clamp(-127.0, 127.0) as i8
            })
            .collect();
        let channels = 3 * pixels;
        let mut color = Vec::with_capacity(2 * channels);
        while color.len() < channels {
            let mut word = rng.next_u64();
            for _ in 0..8 {
                color.push(levels[(word & 0xff) as usize]);
                word >>= 8;
            }
        }
        color.truncate(channels);
        color.extend_from_within(..);
        Self {
            seed,
            pixels,
            color_sigma,
            depth,
            color,
        }
    }

    /// Whether this is the bank of `seed` for `pixels` pixels and colour noise `color_sigma`.
    pub fn is_for(&self, seed: u64, pixels: usize, color_sigma: f32) -> bool {
        self.seed == seed && self.pixels == pixels && self.color_sigma == color_sigma
    }

    /// Frame `frame_index`'s standard normals (one per pixel) and colour levels (one per
    /// channel), from the frame's own offset.
    pub fn frame(&self, frame_index: u64) -> (&[f32], &[i8]) {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(frame_index);
        let n = self.pixels.max(1) as u64;
        let (od, oc) = (
            (rng.next_u64() % n) as usize,
            (rng.next_u64() % (3 * n)) as usize,
        );
        (
            &self.depth[od..od + self.pixels],
            &self.color[oc..oc + 3 * self.pixels],
        )
    }
}

thread_local! {
    /// The bank of the episode this thread renders (episodes on other threads keep their own).
    static BANK: std::cell::RefCell<Option<NoiseBank>> = const { std::cell::RefCell::new(None) };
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
    /// The episode's [`NoiseBank`] is drawn on the first frame of `seed` this thread sees and kept
    /// for the frames after it.
    pub fn apply(&self, out: &mut RenderOutput, range: (f32, f32), seed: u64, frame_index: u64) {
        if !self.enabled {
            self.finish_depth(&mut out.depth, range);
            return;
        }
        let pixels = out.width as usize * out.height as usize;
        BANK.with_borrow_mut(|bank| {
            let bank = match bank {
                Some(b) if b.is_for(seed, pixels, self.color_sigma) => b,
                _ => bank.insert(NoiseBank::new(seed, pixels, self.color_sigma)),
            };
            self.apply_with(out, range, bank, frame_index);
        });
    }

    /// [`Self::apply`] with the draws of an explicit bank (drawn for this image size).
    pub fn apply_with(
        &self,
        out: &mut RenderOutput,
        range: (f32, f32),
        bank: &NoiseBank,
        frame_index: u64,
    ) {
        let (w, h) = (out.width as usize, out.height as usize);
        if !self.enabled || bank.pixels != w * h || w == 0 {
            self.finish_depth(&mut out.depth, range);
            return;
        }
        let (normals, levels) = bank.frame(frame_index);
        let e = self.edge_relative_jump;
        let k = self.depth_rms_per_m2;
        // A neighbour across a jump (or missing: the background) marks a discontinuity. Out of
        // the image a pixel is its own neighbour, which never jumps. `|`, not `||`: no branches.
        let jump = |a: f32, b: f32| (a - b).abs() > e * a.max(b);
        // In place, row by row: the ideal rows above and at `y` are kept in two row buffers; the
        // row below is still ideal in the image.
        let mut above = vec![0.0f32; w];
        let mut here = vec![0.0f32; w];
        let depth = &mut out.depth[..w * h];
        for y in 0..h {
            here.copy_from_slice(&depth[y * w..(y + 1) * w]);
            if y == 0 {
                above.copy_from_slice(&here);
            }
            let (row_out, rest) = depth[y * w..].split_at_mut(w);
            let below: &[f32] = if y + 1 < h { &rest[..w] } else { &here };
            let noise = &normals[y * w..(y + 1) * w];
            let pixel = |z: f32, l: f32, r: f32, a: f32, b: f32, n: f32| {
                let edge = jump(z, l) | jump(z, r) | jump(z, a) | jump(z, b);
                self.finish(if edge { 0.0 } else { z + n * k * z * z }, range)
            };
            // The first and last pixels of the row on their own, the rest over zipped slices
            // (no index arithmetic, no bounds checks: the compiler can vectorise it).
            let last = w - 1;
            row_out[0] = pixel(
                here[0],
                here[0],
                here[1.min(last)],
                above[0],
                below[0],
                noise[0],
            );
            if w > 1 {
                row_out[last] = pixel(
                    here[last],
                    here[last - 1],
                    here[last],
                    above[last],
                    below[last],
                    noise[last],
                );
            }
            if w > 2 {
                let inner = row_out[1..last]
                    .iter_mut()
                    .zip(here.windows(3))
                    .zip(above[1..last].iter().zip(&below[1..last]))
                    .zip(&noise[1..last]);
                for (((o, lzr), (a, b)), n) in inner {
                    *o = pixel(lzr[1], lzr[0], lzr[2], *a, *b, *n);
                }
            }
            std::mem::swap(&mut above, &mut here);
        }
        for (c, n) in out.color.iter_mut().zip(levels) {
            *c = c.saturating_add_signed(*n);
        }
    }

    /// The range check and the z16 quantisation of one depth (0 = invalid).
    #[inline]
    fn finish(&self, z: f32, range: (f32, f32)) -> f32 {
        if z < range.0 || z > range.1 || !z.is_finite() {
            0.0
        } else {
            // z > 0 here, so adding ½ and truncating is `round` (half away from zero) without a
            // libm call per pixel.
            ((z / self.depth_unit + 0.5) as u32) as f32 * self.depth_unit
        }
    }

    /// The range check and the z16 quantisation of a whole image.
    fn finish_depth(&self, depth: &mut [f32], range: (f32, f32)) {
        for z in depth.iter_mut() {
            *z = self.finish(*z, range);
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
        let bank = NoiseBank::new(5, 400_000, 2.0);
        let draws: Vec<f64> = bank.frame(0).0.iter().map(|x| *x as f64).collect();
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

    /// Pearson correlation of two equally long series.
    fn correlation(a: &[f64], b: &[f64]) -> f64 {
        let n = a.len() as f64;
        let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
        let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
        let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
        let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
        cov / (va * vb).sqrt()
    }

    #[test]
    fn the_depth_noise_has_the_specified_rms_and_is_white_over_frames() {
        let (w, h, z) = (64u32, 48u32, 2.0f32);
        let model = SensorNoise {
            depth_unit: 1e-6,
            ..SensorNoise::default()
        };
        let frames: Vec<Vec<f64>> = (0..40)
            .map(|f| {
                let mut o = flat(z, w, h);
                model.apply(&mut o, (0.1, 10.0), 11, f);
                o.depth.iter().map(|d| (*d - z) as f64).collect()
            })
            .collect();
        let all: Vec<f64> = frames.iter().flatten().copied().collect();
        let rms = (all.iter().map(|e| e * e).sum::<f64>() / all.len() as f64).sqrt();
        let want = model.depth_rms(z) as f64;
        assert!(
            (rms / want - 1.0).abs() < 0.02,
            "rms {rms}, specified {want}"
        );
        // The same pixel in consecutive frames, and neighbouring pixels in one frame: uncorrelated.
        for f in 0..39 {
            let r = correlation(&frames[f], &frames[f + 1]);
            assert!(r.abs() < 0.06, "frames {f} and {}: {r}", f + 1);
        }
        let f = &frames[0];
        let r = correlation(&f[..f.len() - 1], &f[1..]);
        assert!(r.abs() < 0.06, "neighbours: {r}");
        // A pixel's noise averaged over the frames shrinks like white noise's (1/√40).
        let mean_rms = ((0..f.len())
            .map(|p| (frames.iter().map(|fr| fr[p]).sum::<f64>() / 40.0).powi(2))
            .sum::<f64>()
            / f.len() as f64)
            .sqrt();
        assert!(
            (mean_rms / (want / 40f64.sqrt()) - 1.0).abs() < 0.1,
            "per-pixel mean over 40 frames: rms {mean_rms}"
        );
    }

    #[test]
    fn colour_noise_has_the_specified_sigma() {
        let mut o = flat(1.0, 200, 200);
        let model = SensorNoise::default();
        model.apply(&mut o, (0.1, 10.0), 2, 3);
        let n = o.color.len() as f64;
        let var = o
            .color
            .iter()
            .map(|c| (*c as f64 - 128.0).powi(2))
            .sum::<f64>()
            / n;
        // Rounding to whole levels adds 1/12 to the variance.
        let want = (model.color_sigma as f64).powi(2) + 1.0 / 12.0;
        assert!(
            (var / want - 1.0).abs() < 0.05,
            "variance {var}, about {want}"
        );
    }

    #[test]
    fn an_explicit_bank_gives_the_frames_apply_gives() {
        let model = SensorNoise::default();
        let bank = NoiseBank::new(8, 16 * 16, model.color_sigma);
        for f in [0, 1, 99] {
            let (mut a, mut b) = (flat(1.5, 16, 16), flat(1.5, 16, 16));
            model.apply(&mut a, (0.1, 10.0), 8, f);
            model.apply_with(&mut b, (0.1, 10.0), &bank, f);
            assert_eq!(a, b);
        }
    }
}
