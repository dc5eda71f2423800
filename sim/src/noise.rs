//! A RealSense-like sensor model applied on top of the ideal render.
//!
//! In order: depth discontinuities (and pixels next to the background) become invalid, Gaussian
//! depth noise with RMS `σ(z) = k·z²` is added (k = 0.01 m⁻¹ gives 2 % of distance at 2 m, the
//! D435i datasheet figure, and 1 % at 1 m), depths outside the camera's range become invalid,
//! depth is quantised to the z16 unit (1 mm), and mild Gaussian noise is added to each colour
//! channel. Every draw comes from a ChaCha8 generator seeded with the episode seed and keyed by the
//! frame index, so a frame's noise does not depend on which frames were rendered before it.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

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
            let ideal = out.depth.clone();
            let jump = |a: f32, b: f32| (a - b).abs() > self.edge_relative_jump * a.max(b);
            for y in 0..h {
                for x in 0..w {
                    let k = y * w + x;
                    let z = ideal[k];
                    if z <= 0.0 {
                        continue;
                    }
                    let edge = (x > 0 && jump(z, ideal[k - 1]))
                        || (x + 1 < w && jump(z, ideal[k + 1]))
                        || (y > 0 && jump(z, ideal[k - w]))
                        || (y + 1 < h && jump(z, ideal[k + w]));
                    out.depth[k] = if edge {
                        0.0
                    } else {
                        let n: f32 = StandardNormal.sample(&mut rng);
                        z + n * self.depth_rms(z)
                    };
                }
            }
            for c in out.color.iter_mut() {
                let n: f32 = StandardNormal.sample(&mut rng);
                *c = (*c as f32 + n * self.color_sigma).round().clamp(0.0, 255.0) as u8;
            }
        }
        for z in out.depth.iter_mut() {
            *z = if *z < range.0 || *z > range.1 || !z.is_finite() {
                0.0
            } else {
                (*z / self.depth_unit).round() * self.depth_unit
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
