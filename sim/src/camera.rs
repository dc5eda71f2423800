//! The simulated Intel RealSense D435i colour camera: intrinsics, mount pose, depth range, rate.

use serde::{Deserialize, Serialize};
use stovsg_core::{Intrinsics, Pose};

/// A camera mounted in the world.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimCamera {
    /// Pinhole intrinsics (D435i colour stream at 640×480 by default).
    pub intrinsics: Intrinsics,
    /// Mount pose `world_from_camera_optical` (REP-103 optical frame: z forward, x right, y down).
    pub world_from_camera: Pose,
    /// Nearest valid depth (m); the D435i's is about 0.1 m at 640×480.
    pub depth_min: f32,
    /// Farthest valid depth (m); 10 m for the D435i.
    pub depth_max: f32,
    /// Frame rate (Hz).
    pub rate_hz: f32,
}

impl SimCamera {
    /// Default D435i depth range, metres.
    pub const D435I_RANGE: (f32, f32) = (0.1, 10.0);

    /// A D435i at the default resolution with the given mount pose.
    pub fn d435i(world_from_camera: Pose) -> Self {
        Self {
            intrinsics: Intrinsics::default(),
            world_from_camera,
            depth_min: Self::D435I_RANGE.0,
            depth_max: Self::D435I_RANGE.1,
            rate_hz: 30.0,
        }
    }

    /// Capture time of frame `n` at the camera rate (s).
    pub fn frame_time(&self, n: u64) -> f64 {
        n as f64 / self.rate_hz as f64
    }
}
