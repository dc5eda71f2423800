//! Box-to-mask segmentation, for detectors that give boxes only (a detection–description LVLM).
//!
//! [`DepthBoxSegmenter`], the default, uses the depth image and the camera pose: the support under
//! the object is the median world height of the box's border ring (mostly table around an
//! object); the mask is the largest 4-connected set of box pixels standing more than `min_height`
//! above it. It assumes a horizontal support, as on a tabletop. A learned segmentation model
//! (SAM-like, prompted with the box) plugs in through [`BoxSegmenter`].

use crate::RgbdFrame;
use crate::lifting::Mask;

/// Turns a detection box into a pixel mask.
pub trait BoxSegmenter: Send + Sync {
    /// Name written into results.
    fn name(&self) -> &str;
    /// The mask of the object in `bbox` (u_min, v_min, u_max, v_max, inclusive); may be empty.
    fn segment(&self, frame: &RgbdFrame, bbox: [u32; 4]) -> Mask;
}

/// Box pixels above the support plane estimated from the box's border.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DepthBoxSegmenter {
    /// Height above the support a pixel must have to belong to the object (m).
    pub min_height: f32,
    /// Width of the border ring the support is estimated from (pixels).
    pub ring: u32,
}

impl Default for DepthBoxSegmenter {
    fn default() -> Self {
        Self {
            min_height: 0.008,
            ring: 2,
        }
    }
}

impl BoxSegmenter for DepthBoxSegmenter {
    fn name(&self) -> &str {
        "depth-box"
    }

    fn segment(&self, frame: &RgbdFrame, bbox: [u32; 4]) -> Mask {
        let (w, h) = (frame.intrinsics.width, frame.intrinsics.height);
        let empty = Mask::empty(w, h);
        if w == 0 || h == 0 || frame.depth.len() != frame.intrinsics.pixel_count() {
            return empty;
        }
        let [u0, v0, u1, v1] = [
            bbox[0].min(w - 1),
            bbox[1].min(h - 1),
            bbox[2].min(w - 1),
            bbox[3].min(h - 1),
        ];
        if u1 < u0 || v1 < v0 {
            return empty;
        }
        let (bw, bh) = ((u1 - u0 + 1) as usize, (v1 - v0 + 1) as usize);
        let mut height = vec![f32::NAN; bw * bh];
        let mut ring = Vec::new();
        for v in v0..=v1 {
            for u in u0..=u1 {
                if let Some(p) = frame.point_world(u, v) {
                    height[(v - v0) as usize * bw + (u - u0) as usize] = p.z;
                    let edge = (u - u0).min(u1 - u).min(v - v0).min(v1 - v);
                    if edge < self.ring {
                        ring.push(p.z);
                    }
                }
            }
        }
        if ring.is_empty() {
            return empty;
        }
        ring.sort_by(f32::total_cmp);
        let support = ring[ring.len() / 2];
        let keep: Vec<bool> = height
            .iter()
            .map(|z| z.is_finite() && *z > support + self.min_height)
            .collect();
        // The largest 4-connected component of kept pixels.
        let mut label = vec![0u32; keep.len()];
        let (mut best, mut best_size, mut next) = (0u32, 0usize, 0u32);
        let mut stack = Vec::new();
        for start in 0..keep.len() {
            if !keep[start] || label[start] != 0 {
                continue;
            }
            next += 1;
            label[start] = next;
            stack.push(start);
            let mut size = 0;
            while let Some(i) = stack.pop() {
                size += 1;
                let (x, y) = (i % bw, i / bw);
                let mut visit = |j: usize| {
                    if keep[j] && label[j] == 0 {
                        label[j] = next;
                        stack.push(j);
                    }
                };
                if x > 0 {
                    visit(i - 1);
                }
                if x + 1 < bw {
                    visit(i + 1);
                }
                if y > 0 {
                    visit(i - bw);
                }
                if y + 1 < bh {
                    visit(i + bw);
                }
            }
            if size > best_size {
                (best, best_size) = (next, size);
            }
        }
        let mut pixels = Vec::with_capacity(best_size);
        for (i, &l) in label.iter().enumerate() {
            if best != 0 && l == best {
                let (x, y) = ((i % bw) as u32 + u0, (i / bw) as u32 + v0);
                pixels.push(y * w + x);
            }
        }
        pixels.sort_unstable();
        Mask {
            width: w,
            height: h,
            pixels,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Intrinsics, Pose};
    use glam::Vec3;

    /// A camera 1 m above a table at z = 0, looking straight down; a 0.1 m-high block fills
    /// pixels 8..12 × 8..12 of a 20×20 image.
    fn frame() -> RgbdFrame {
        let k = Intrinsics {
            width: 20,
            height: 20,
            fx: 20.0,
            fy: 20.0,
            cx: 10.0,
            cy: 10.0,
        };
        let cam = Pose::look_at(Vec3::new(0.0, 0.0, 1.0), Vec3::ZERO, Vec3::X).unwrap();
        let mut depth = vec![1.0f32; 400];
        for v in 8..12 {
            for u in 8..12 {
                depth[v * 20 + u] = 0.9;
            }
        }
        RgbdFrame {
            index: 0,
            capture_time: 0.0,
            latency: 0.0,
            intrinsics: k,
            world_from_camera: cam,
            color: vec![0; 1200],
            depth,
            ids: None,
        }
    }

    #[test]
    fn the_mask_is_what_stands_above_the_table() {
        let m = DepthBoxSegmenter::default().segment(&frame(), [5, 5, 14, 14]);
        assert_eq!(m.area(), 16);
        assert_eq!(m.bbox(), Some([8, 8, 11, 11]));
        // A box on bare table gives nothing; a box outside the image is clipped, not a panic.
        assert_eq!(
            DepthBoxSegmenter::default()
                .segment(&frame(), [0, 0, 4, 4])
                .area(),
            0
        );
        assert_eq!(
            DepthBoxSegmenter::default()
                .segment(&frame(), [30, 30, 40, 40])
                .area(),
            0
        );
    }
}
