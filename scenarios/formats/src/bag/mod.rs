//! ROS 2 bags in MCAP storage (the rosbag2 default since Iron), in and out: read a RealSense
//! recording into posed RGB-D frames for the ST-OVSG, and write simulated frames with their ground
//! truth so they play in ROS 2 tools and Foxglove.
//!
//! Storage is the [`mcap`](https://docs.rs/mcap) crate (Foxglove's reference implementation, with
//! zstd and lz4 chunks; already in the build through `rerun`), messages are CDR
//! ([`msgs`]). The topics default to realsense-ros 4.x's (`camera_namespace:=camera`,
//! `camera_name:=camera`, `align_depth.enable:=true`):
//!
//! | what | topic | type |
//! | --- | --- | --- |
//! | colour | `/camera/camera/color/image_raw` | `sensor_msgs/msg/Image` rgb8, bgr8, rgba8, bgra8 |
//! | intrinsics | `/camera/camera/color/camera_info` | `sensor_msgs/msg/CameraInfo` |
//! | depth aligned to colour | `/camera/camera/aligned_depth_to_color/image_raw` | `Image` 16UC1 (mm) or 32FC1 (m) |
//! | camera pose | `/tf_static`, `/tf` | `tf2_msgs/msg/TFMessage` |
//! | ground-truth instance ids (stovsg) | `/stovsg/instance_ids` | `Image` 32SC1 |
//! | ground truth per frame (stovsg) | `/stovsg/truth` | `std_msgs/msg/String`, a [`TrueFrame`](stovsg_core::TrueFrame) as JSON |
//! | the recording's instances and seed (stovsg) | `/stovsg/recording` | `std_msgs/msg/String`, a [`BagInfo`] as JSON |
//!
//! A frame is a colour message, the depth message with the nearest stamp (within
//! [`Topics::sync_tolerance`]) and the camera pose `world_from_<colour frame_id>` from TF at the
//! colour stamp. Its capture time is the colour stamp minus [`BagInfo::time_origin_ns`] (0 in
//! bags stovsg writes), or minus the first colour stamp when the bag has no `/stovsg/recording`.

mod index;
pub mod msgs;
mod read;
mod records;
pub mod tf;
mod write;

use serde::{Deserialize, Serialize};
use stovsg_core::recording::RecordedInstance;

pub use read::BagReader;
pub use write::BagWriter;

/// Format tag of [`BagInfo`].
pub const INFO_FORMAT: &str = "stovsg-bag/1";

/// The topics and frames a bag is read with (defaults: realsense-ros 4.x's, see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct Topics {
    /// Colour images.
    pub color: String,
    /// Colour camera info.
    pub color_info: String,
    /// Depth aligned to colour.
    pub depth: String,
    /// Ground-truth instance ids (optional in a bag).
    pub ids: String,
    /// Ground truth per frame (optional).
    pub truth: String,
    /// The recording's instances and seed (optional).
    pub info: String,
    /// Dynamic transforms.
    pub tf: String,
    /// Static transforms.
    pub tf_static: String,
    /// The camera's optical frame (default: the colour images' `frame_id`).
    pub camera_frame: Option<String>,
    /// The world frame (default: the root of the camera frame's TF tree).
    pub world_frame: Option<String>,
    /// Largest stamp difference between a colour image and its depth image (s).
    pub sync_tolerance: f64,
}

impl Default for Topics {
    fn default() -> Self {
        Self {
            color: "/camera/camera/color/image_raw".into(),
            color_info: "/camera/camera/color/camera_info".into(),
            depth: "/camera/camera/aligned_depth_to_color/image_raw".into(),
            ids: "/stovsg/instance_ids".into(),
            truth: "/stovsg/truth".into(),
            info: "/stovsg/recording".into(),
            tf: "/tf".into(),
            tf_static: "/tf_static".into(),
            camera_frame: None,
            world_frame: None,
            sync_tolerance: 0.01,
        }
    }
}

/// What `/stovsg/recording` carries: the recording's metadata that no ROS message has.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BagInfo {
    /// Always [`INFO_FORMAT`].
    pub format: String,
    /// Scene or device name.
    pub source: String,
    /// Seed of the episode (the ground-truth detector's noise is seeded with it).
    pub seed: u64,
    /// Whether the sensor noise model was on.
    pub noise: bool,
    /// Valid depth range (m).
    pub depth_range: [f32; 2],
    /// The stamp of capture time 0 (ns).
    #[serde(default)]
    pub time_origin_ns: u64,
    /// Every instance in the id images.
    pub instances: Vec<RecordedInstance>,
}

#[cfg(test)]
mod tests;
