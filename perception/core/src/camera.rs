//! Pinhole camera intrinsics, with the Intel RealSense D435i colour-stream presets.

use glam::Vec3;
use serde::{Deserialize, Serialize};

/// Errors from camera-model construction.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CameraError {
    /// A resolution string that is not `WIDTHxHEIGHT` with positive integers.
    #[error("invalid resolution `{0}`: expected WIDTHxHEIGHT, e.g. 640x480")]
    BadResolution(String),
    /// An intrinsic parameter that is not finite and positive (focal lengths) or finite (centre).
    #[error("invalid intrinsics: {0}")]
    BadIntrinsics(String),
}

/// The D435i colour-stream resolutions that have presets.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Resolution {
    /// 640×480 (the default).
    R640x480,
    /// 848×480.
    R848x480,
    /// 1280×720.
    R1280x720,
}

impl Resolution {
    /// Image size in pixels (width, height).
    pub fn size(self) -> (u32, u32) {
        match self {
            Resolution::R640x480 => (640, 480),
            Resolution::R848x480 => (848, 480),
            Resolution::R1280x720 => (1280, 720),
        }
    }

    /// All presets, smallest first.
    pub const ALL: [Resolution; 3] = [
        Resolution::R640x480,
        Resolution::R848x480,
        Resolution::R1280x720,
    ];
}

/// Pinhole intrinsics, OpenCV / librealsense convention: a point (x, y, z) in the optical frame
/// projects to continuous pixel coordinates u = fx·x/z + cx, v = fy·y/z + cy, where the integer
/// pixel index (i, j) has its centre at u = i, v = j. No lens distortion (the D435i colour stream
/// is rectified).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Focal length along x, in pixels.
    pub fx: f32,
    /// Focal length along y, in pixels.
    pub fy: f32,
    /// Principal point x, in pixels.
    pub cx: f32,
    /// Principal point y, in pixels.
    pub cy: f32,
}

impl Default for Intrinsics {
    fn default() -> Self {
        Self::d435i(Resolution::R640x480)
    }
}

impl Intrinsics {
    /// D435i colour-stream intrinsics for a preset resolution.
    ///
    /// 640×480 uses fx = fy = 615, cx = 320, cy = 240 (a vertical field of view of 42.6°). The other
    /// presets keep that vertical field of view: 848×480 has fx = fy = 615, cx = 424, cy = 240, and
    /// 1280×720 has fx = fy = 922.5, cx = 640, cy = 360.
    pub fn d435i(resolution: Resolution) -> Self {
        let (width, height) = resolution.size();
        let f = 615.0 * height as f32 / 480.0;
        Self {
            width,
            height,
            fx: f,
            fy: f,
            cx: width as f32 / 2.0,
            cy: height as f32 / 2.0,
        }
    }

    /// D435i-like intrinsics for any image size: the preset's vertical field of view, centred.
    pub fn d435i_like(width: u32, height: u32) -> Result<Self, CameraError> {
        let k = Self {
            width,
            height,
            fx: 615.0 * height as f32 / 480.0,
            fy: 615.0 * height as f32 / 480.0,
            cx: width as f32 / 2.0,
            cy: height as f32 / 2.0,
        };
        k.validate()?;
        Ok(k)
    }

    /// Parses `WIDTHxHEIGHT` and returns [`Intrinsics::d435i_like`] for it.
    pub fn parse_resolution(s: &str) -> Result<(u32, u32), CameraError> {
        let bad = || CameraError::BadResolution(s.to_string());
        let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
        let w: u32 = w.trim().parse().map_err(|_| bad())?;
        let h: u32 = h.trim().parse().map_err(|_| bad())?;
        if w == 0 || h == 0 || w > 8192 || h > 8192 {
            return Err(bad());
        }
        Ok((w, h))
    }

    /// Checks that the parameters describe a usable camera.
    pub fn validate(&self) -> Result<(), CameraError> {
        if self.width == 0 || self.height == 0 || self.width > 8192 || self.height > 8192 {
            return Err(CameraError::BadIntrinsics(format!(
                "image size {}x{} must be between 1 and 8192 pixels per side",
                self.width, self.height
            )));
        }
        for (name, v) in [("fx", self.fx), ("fy", self.fy)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(CameraError::BadIntrinsics(format!(
                    "{name} = {v} must be finite and > 0"
                )));
            }
        }
        for (name, v) in [("cx", self.cx), ("cy", self.cy)] {
            if !v.is_finite() {
                return Err(CameraError::BadIntrinsics(format!(
                    "{name} = {v} must be finite"
                )));
            }
        }
        Ok(())
    }

    /// Number of pixels.
    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Back-projects pixel `(u, v)` at depth `z` (metres along the optical axis) into the optical
    /// frame: x_c = z · K⁻¹ [u v 1]ᵀ.
    pub fn deproject(&self, u: f32, v: f32, z: f32) -> Vec3 {
        Vec3::new((u - self.cx) / self.fx * z, (v - self.cy) / self.fy * z, z)
    }

    /// Projects a point in the optical frame to continuous pixel coordinates; `None` behind the camera.
    pub fn project(&self, p: Vec3) -> Option<(f32, f32)> {
        (p.z > 0.0).then(|| (self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy))
    }

    /// The unit-z ray direction (optical frame) through the centre of pixel `(i, j)`, scaled so that
    /// its z component is 1: a point at depth z along it is `z * ray`.
    pub fn pixel_ray(&self, i: u32, j: u32) -> Vec3 {
        self.deproject(i as f32, j as f32, 1.0)
    }

    /// Vertical field of view in radians.
    pub fn vertical_fov(&self) -> f32 {
        2.0 * (self.height as f32 / (2.0 * self.fy)).atan()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn d435i_default_matches_the_datasheet_values() {
        let k = Intrinsics::default();
        assert_eq!(
            (k.width, k.height, k.fx, k.fy, k.cx, k.cy),
            (640, 480, 615.0, 615.0, 320.0, 240.0)
        );
        let deg = k.vertical_fov().to_degrees();
        assert!((deg - 42.6).abs() < 0.1, "vertical fov {deg}");
        let hd = Intrinsics::d435i(Resolution::R1280x720);
        assert!((hd.vertical_fov() - k.vertical_fov()).abs() < 1e-6);
    }

    #[test]
    fn resolution_strings_parse_or_fail_clearly() {
        assert_eq!(Intrinsics::parse_resolution("848x480"), Ok((848, 480)));
        assert!(matches!(
            Intrinsics::parse_resolution("848"),
            Err(CameraError::BadResolution(_))
        ));
        assert!(Intrinsics::parse_resolution("0x480").is_err());
        assert!(Intrinsics::parse_resolution("axb").is_err());
    }

    #[test]
    fn validate_rejects_non_physical_parameters() {
        for fx in [-1.0, 0.0, f32::NAN] {
            let k = Intrinsics {
                fx,
                ..Intrinsics::default()
            };
            assert!(k.validate().is_err(), "fx = {fx} accepted");
        }
    }

    proptest! {
        #[test]
        fn project_inverts_deproject(u in 0.0f32..1280.0, v in 0.0f32..720.0, z in 0.1f32..10.0) {
            let k = Intrinsics::d435i(Resolution::R1280x720);
            let p = k.deproject(u, v, z);
            let (u2, v2) = k.project(p).unwrap();
            prop_assert!((u - u2).abs() < 1e-2 && (v - v2).abs() < 1e-2);
        }
    }
}
