//! Writing frames and their ground truth as a rosbag2 MCAP file (`stovsg render|run --bag`), on the
//! topics [`crate::bag`] reads, so a written bag reads back into the same frames.

use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use stovsg_core::TrueFrame;
use stovsg_core::recording::RecordedInstance;
use stovsg_core::{Pose, RgbdFrame};

use super::msgs::{
    self, CameraInfo, Header, Image, MsgType, Quaternion, RegionOfInterest, StringMsg, TfMessage,
    Time, Transform, TransformStamped, Vector3,
};
use super::{BagInfo, INFO_FORMAT, Topics};
use crate::FormatsError;

/// The camera's optical frame in written bags (realsense-ros's name).
pub(super) const CAMERA_FRAME: &str = "camera_color_optical_frame";
/// The world frame in written bags.
pub(super) const WORLD_FRAME: &str = "world";

/// rosbag2's QoS of a latched topic (transient local, keep last 1), so `ros2 bag play` hands
/// `/tf_static` and `/stovsg/recording` to late subscribers.
const LATCHED_QOS: &str = "- history: 1\n  depth: 1\n  reliability: 1\n  durability: 1\n  \
deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    \
nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    \
nsec: 4294967295\n  avoid_ros_namespace_conventions: false";

#[derive(Clone, Copy)]
struct Channels {
    color: u16,
    info: u16,
    depth: u16,
    ids: u16,
    truth: u16,
    recording: u16,
    tf: u16,
    tf_static: u16,
}

/// An MCAP bag being written, one frame at a time.
pub struct BagWriter {
    path: PathBuf,
    out: mcap::Writer<BufWriter<std::fs::File>>,
    ch: Channels,
    sequence: u32,
    static_pose: Option<Pose>,
    first_stamp: Option<u64>,
    info: BagInfo,
}

impl std::fmt::Debug for BagWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BagWriter")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

fn stamp_ns(info: &BagInfo, t: f64) -> u64 {
    info.time_origin_ns + (t.max(0.0) * 1e9).round() as u64
}

impl BagWriter {
    /// Creates `path` for a recording of `source` (seed, noise and depth range as the sensor's),
    /// with zstd-compressed chunks.
    pub fn create(
        path: &Path,
        source: &str,
        seed: u64,
        noise: bool,
        depth_range: [f32; 2],
    ) -> Result<Self, FormatsError> {
        let err = |e: mcap::McapError| FormatsError::Container {
            file: path.display().to_string(),
            message: e.to_string(),
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| FormatsError::Io {
                file: dir.display().to_string(),
                source,
            })?;
        }
        let file = std::fs::File::create(path).map_err(|source| FormatsError::Io {
            file: path.display().to_string(),
            source,
        })?;
        let mut out = mcap::WriteOptions::new()
            .profile("ros2")
            .compression(Some(mcap::Compression::Zstd))
            .library(concat!("stovsg ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(err)?;
        let topics = Topics::default();
        let mut schema =
            |t: MsgType| out.add_schema(t.name(), "ros2msg", t.definition().as_bytes());
        let image = schema(MsgType::Image).map_err(err)?;
        let info = schema(MsgType::CameraInfo).map_err(err)?;
        let tfm = schema(MsgType::TfMessage).map_err(err)?;
        let string = schema(MsgType::String).map_err(err)?;
        let plain = BTreeMap::new();
        let latched =
            BTreeMap::from([("offered_qos_profiles".to_string(), LATCHED_QOS.to_string())]);
        let mut channel = |schema: u16, topic: &str, meta: &BTreeMap<String, String>| {
            out.add_channel(schema, topic, "cdr", meta)
        };
        let ch = Channels {
            color: channel(image, &topics.color, &plain).map_err(err)?,
            info: channel(info, &topics.color_info, &plain).map_err(err)?,
            depth: channel(image, &topics.depth, &plain).map_err(err)?,
            ids: channel(image, &topics.ids, &plain).map_err(err)?,
            truth: channel(string, &topics.truth, &plain).map_err(err)?,
            recording: channel(string, &topics.info, &latched).map_err(err)?,
            tf: channel(tfm, &topics.tf, &plain).map_err(err)?,
            tf_static: channel(tfm, &topics.tf_static, &latched).map_err(err)?,
        };
        Ok(Self {
            path: path.to_path_buf(),
            out,
            ch,
            sequence: 0,
            static_pose: None,
            first_stamp: None,
            info: BagInfo {
                format: INFO_FORMAT.to_string(),
                source: source.to_string(),
                seed,
                noise,
                depth_range,
                time_origin_ns: 0,
                instances: Vec::new(),
            },
        })
    }

    /// [`BagWriter::create`] for the recording of `sensor` (its seed, noise and depth range).
    pub fn for_sensor(
        path: &Path,
        source: &str,
        sensor: &stovsg_sim::RgbdSensor,
    ) -> Result<Self, FormatsError> {
        let c = &sensor.camera;
        Self::create(
            path,
            source,
            sensor.seed,
            sensor.noise.enabled,
            [c.depth_min, c.depth_max],
        )
    }

    /// [`BagWriter::finish`] with the instances of `world`.
    pub fn finish_with_world(self, world: &stovsg_sim::SimWorld) -> Result<(), FormatsError> {
        self.finish(
            world
                .instances()
                .iter()
                .map(RecordedInstance::from)
                .collect(),
        )
    }

    fn put(&mut self, channel: u16, stamp: u64, data: &[u8]) -> Result<(), FormatsError> {
        self.sequence += 1;
        self.out
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: self.sequence,
                    log_time: stamp,
                    publish_time: stamp,
                },
                data,
            )
            .map_err(|e| FormatsError::Container {
                file: self.path.display().to_string(),
                message: e.to_string(),
            })
    }

    /// Writes one frame (colour, camera info, depth, ids when it has them, the camera pose when it
    /// changed) and its ground truth when given.
    pub fn frame(
        &mut self,
        frame: &RgbdFrame,
        truth: Option<&TrueFrame>,
    ) -> Result<(), FormatsError> {
        let stamp = stamp_ns(&self.info, frame.capture_time);
        self.first_stamp.get_or_insert(stamp);
        let k = frame.intrinsics;
        let (w, h) = (k.width, k.height);
        let header = Header {
            stamp: Time::from_nanos(stamp),
            frame_id: CAMERA_FRAME.to_string(),
        };
        let image = |encoding: &str, bpp: u32, data: &[u8]| {
            msgs::encode(&Image {
                header: header.clone(),
                height: h,
                width: w,
                encoding: encoding.to_string(),
                is_bigendian: 0,
                step: w * bpp,
                data,
            })
        };
        match self.static_pose {
            None => {
                self.static_pose = Some(frame.world_from_camera);
                let m = tf_message(&frame.world_from_camera, Time::default());
                self.put(self.ch.tf_static, stamp, &m)?;
            }
            Some(p) if p != frame.world_from_camera => {
                let m = tf_message(&frame.world_from_camera, header.stamp);
                self.put(self.ch.tf, stamp, &m)?;
            }
            Some(_) => {}
        }
        let c = image("rgb8", 3, &frame.color);
        self.put(self.ch.color, stamp, &c)?;
        let (fx, fy, cx, cy) = (k.fx as f64, k.fy as f64, k.cx as f64, k.cy as f64);
        let info = msgs::encode(&CameraInfo {
            header: header.clone(),
            height: h,
            width: w,
            distortion_model: "plumb_bob".into(),
            d: vec![0.0; 5],
            k: [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
            binning_x: 0,
            binning_y: 0,
            roi: RegionOfInterest::default(),
        });
        self.put(self.ch.info, stamp, &info)?;
        let mm: Vec<u8> = frame
            .depth
            .iter()
            .flat_map(|z| {
                let v = if z.is_finite() && *z > 0.0 {
                    (z * 1000.0).round().min(u16::MAX as f32) as u16
                } else {
                    0
                };
                v.to_le_bytes()
            })
            .collect();
        let d = image("16UC1", 2, &mm);
        self.put(self.ch.depth, stamp, &d)?;
        if let Some(ids) = &frame.ids {
            let raw: Vec<u8> = ids
                .iter()
                .flat_map(|i| (i32::try_from(*i).unwrap_or(i32::MAX)).to_le_bytes())
                .collect();
            let m = image("32SC1", 4, &raw);
            self.put(self.ch.ids, stamp, &m)?;
        }
        if let Some(t) = truth {
            let json = serde_json::to_string(t).unwrap_or_default();
            let m = msgs::encode(&StringMsg { data: json });
            self.put(self.ch.truth, stamp, &m)?;
        }
        Ok(())
    }

    /// Writes `/stovsg/recording` with the instances and closes the file.
    pub fn finish(mut self, instances: Vec<RecordedInstance>) -> Result<(), FormatsError> {
        self.info.instances = instances;
        let json = serde_json::to_string(&self.info).unwrap_or_default();
        let m = msgs::encode(&StringMsg { data: json });
        let stamp = self.first_stamp.unwrap_or(0);
        self.put(self.ch.recording, stamp, &m)?;
        self.out.finish().map_err(|e| FormatsError::Container {
            file: self.path.display().to_string(),
            message: e.to_string(),
        })?;
        Ok(())
    }
}

/// `/tf(_static)`: `world -> camera_color_optical_frame`.
fn tf_message(pose: &Pose, stamp: Time) -> Vec<u8> {
    let (t, q) = (pose.translation, pose.rotation);
    msgs::encode(&TfMessage {
        transforms: vec![TransformStamped {
            header: Header {
                stamp,
                frame_id: WORLD_FRAME.to_string(),
            },
            child_frame_id: CAMERA_FRAME.to_string(),
            transform: Transform {
                translation: Vector3 {
                    x: t.x as f64,
                    y: t.y as f64,
                    z: t.z as f64,
                },
                rotation: Quaternion {
                    x: q.x as f64,
                    y: q.y as f64,
                    z: q.z as f64,
                    w: q.w as f64,
                },
            },
        }],
    })
}
