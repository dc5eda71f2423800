//! The RGB-D frame: images, intrinsics, camera pose and the latency tag.

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::{Intrinsics, Pose};

/// One posed RGB-D frame, as a D435i (real or simulated) delivers it.
///
/// Images are row-major, top-left first. Depth is metres along the optical axis (0 = no data);
/// `ids` is the ground-truth instance id per pixel (0 = background) and exists only for
/// simulated frames; it is used by the ground-truth detector and by evaluation, never by the
/// method itself.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RgbdFrame {
    /// Sequence number of the frame in its stream.
    pub index: u64,
    /// Capture time τ_n, seconds since the start of the episode.
    pub capture_time: f64,
    /// Transmission latency Δt_n of this frame over the link, seconds (0 until a link delays it).
    pub latency: f64,
    /// Camera intrinsics.
    pub intrinsics: Intrinsics,
    /// Camera pose `world_from_camera_optical`.
    pub world_from_camera: Pose,
    /// Colour, RGB8, `width * height * 3` bytes.
    pub color: Vec<u8>,
    /// Depth in metres, `width * height` values, 0 where invalid.
    pub depth: Vec<f32>,
    /// Ground-truth instance ids, `width * height` values, 0 = background.
    pub ids: Option<Vec<u32>>,
}

/// An 8-bit RGB image of `w`×`h` as PNG; `None` when `rgb` does not have 3·w·h bytes.
pub fn rgb_png(rgb: &[u8], w: u32, h: u32) -> Option<Vec<u8>> {
    if rgb.len() != 3 * w as usize * h as usize {
        return None;
    }
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().ok()?;
        wr.write_image_data(rgb).ok()?;
    }
    Some(out)
}

impl RgbdFrame {
    /// The colour image as an 8-bit RGB PNG (what image-reading models are sent); `None` when
    /// the colour buffer does not match the intrinsics.
    pub fn color_png(&self) -> Option<Vec<u8>> {
        rgb_png(&self.color, self.intrinsics.width, self.intrinsics.height)
    }

    /// Index of pixel `(i, j)` (column, row) in the image buffers.
    pub fn pixel_index(&self, i: u32, j: u32) -> usize {
        j as usize * self.intrinsics.width as usize + i as usize
    }

    /// The 3D point of pixel `(i, j)` in the optical frame, or `None` where depth is invalid.
    pub fn point_camera(&self, i: u32, j: u32) -> Option<Vec3> {
        let z = *self.depth.get(self.pixel_index(i, j))?;
        (z > 0.0 && z.is_finite()).then(|| self.intrinsics.deproject(i as f32, j as f32, z))
    }

    /// The 3D point of pixel `(i, j)` in the world frame, or `None` where depth is invalid.
    pub fn point_world(&self, i: u32, j: u32) -> Option<Vec3> {
        self.point_camera(i, j)
            .map(|p| self.world_from_camera.transform_point(p))
    }

    /// World-frame points of every pixel whose ground-truth id is `id` and whose depth is valid.
    /// Empty when the frame has no id image.
    pub fn points_of_instance(&self, id: u32) -> Vec<Vec3> {
        let Some(ids) = &self.ids else {
            return Vec::new();
        };
        let w = self.intrinsics.width;
        ids.iter()
            .enumerate()
            .filter(|&(_, &v)| v == id)
            .filter_map(|(k, _)| self.point_world(k as u32 % w, k as u32 / w))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pixels_back_project_through_the_pose() {
        let k = Intrinsics {
            width: 4,
            height: 2,
            fx: 2.0,
            fy: 2.0,
            cx: 2.0,
            cy: 1.0,
        };
        let pose = Pose::new(Vec3::new(0.0, 0.0, 1.0), glam::Quat::IDENTITY);
        let mut frame = RgbdFrame {
            index: 0,
            capture_time: 0.0,
            latency: 0.0,
            intrinsics: k,
            world_from_camera: pose,
            color: vec![0; 24],
            depth: vec![2.0; 8],
            ids: Some(vec![0, 0, 7, 0, 0, 0, 0, 7]),
        };
        frame.depth[3] = 0.0;
        assert_eq!(frame.point_camera(3, 0), None);
        // Pixel (2, 1) is the principal point: straight ahead.
        let p = frame.point_world(2, 1).unwrap();
        assert!((p - Vec3::new(0.0, 0.0, 3.0)).length() < 1e-6);
        let pts = frame.points_of_instance(7);
        assert_eq!(pts.len(), 2);
        // Pixel (2, 0): one pixel above the centre at depth 2 m -> y = (0 - 1) / 2 * 2 = -1.
        assert!((pts[0] - Vec3::new(0.0, -1.0, 3.0)).length() < 1e-6);
    }
}
