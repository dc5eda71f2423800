//! The ROS 2 messages a camera bag carries, as serde types in their CDR wire layout, with their
//! `ros2msg` definitions (what an MCAP schema record holds, and what ROS 2 tools read to decode).
//!
//! Field order and types follow the ROS 2 interface definitions (`builtin_interfaces`,
//! `std_msgs`, `sensor_msgs`, `geometry_msgs`, `tf2_msgs`); the encoding is
//! [`re_cdr`](https://docs.rs/re_cdr), the CDR codec Rerun's MCAP importer uses, already in the
//! build through the `rerun` crate.

use serde::{Deserialize, Serialize};

/// `builtin_interfaces/msg/Time`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, `0..1e9`.
    pub nanosec: u32,
}

impl Time {
    /// The time of `ns` nanoseconds since the epoch (saturating at `i32::MAX` seconds).
    pub fn from_nanos(ns: u64) -> Self {
        Self {
            sec: (ns / 1_000_000_000).min(i32::MAX as u64) as i32,
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }

    /// Nanoseconds since the epoch; `None` for a negative time or `nanosec ≥ 1e9`.
    pub fn nanos(&self) -> Option<u64> {
        (self.sec >= 0 && self.nanosec < 1_000_000_000)
            .then(|| self.sec as u64 * 1_000_000_000 + self.nanosec as u64)
    }
}

/// `std_msgs/msg/Header`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Capture time.
    pub stamp: Time,
    /// The frame the data is expressed in.
    pub frame_id: String,
}

/// `sensor_msgs/msg/Image`, borrowing its pixels from the message bytes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Image<'a> {
    /// Stamp and optical frame.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// `rgb8`, `bgr8`, `16UC1`, `32FC1`, `32SC1`, ...
    pub encoding: String,
    /// 1 when multi-byte pixels are big-endian.
    pub is_bigendian: u8,
    /// Bytes per row.
    pub step: u32,
    /// Pixels, row-major.
    #[serde(borrow)]
    pub data: &'a [u8],
}

/// `sensor_msgs/msg/RegionOfInterest`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RegionOfInterest {
    /// Leftmost column.
    pub x_offset: u32,
    /// Topmost row.
    pub y_offset: u32,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Whether to rectify.
    pub do_rectify: bool,
}

/// `sensor_msgs/msg/CameraInfo`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraInfo {
    /// Stamp and optical frame.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// `plumb_bob`, `rational_polynomial`, ...
    pub distortion_model: String,
    /// Distortion coefficients.
    pub d: Vec<f64>,
    /// Intrinsic matrix, row-major: `[fx 0 cx; 0 fy cy; 0 0 1]`.
    pub k: [f64; 9],
    /// Rectification rotation, row-major.
    pub r: [f64; 9],
    /// Projection matrix, row-major 3×4.
    pub p: [f64; 12],
    /// Horizontal binning.
    pub binning_x: u32,
    /// Vertical binning.
    pub binning_y: u32,
    /// Region of interest.
    pub roi: RegionOfInterest,
}

/// `geometry_msgs/msg/Vector3`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

/// `geometry_msgs/msg/Transform`: the child frame's pose in the parent frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    /// Translation (m).
    pub translation: Vector3,
    /// Rotation.
    pub rotation: Quaternion,
}

/// `geometry_msgs/msg/TransformStamped`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    /// Stamp and parent frame.
    pub header: Header,
    /// Child frame.
    pub child_frame_id: String,
    /// `parent_from_child`.
    pub transform: Transform,
}

/// `tf2_msgs/msg/TFMessage` (`/tf`, `/tf_static`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TfMessage {
    /// Transforms.
    pub transforms: Vec<TransformStamped>,
}

/// `std_msgs/msg/String`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StringMsg {
    /// Text.
    pub data: String,
}

/// The CDR encapsulation header, little-endian plain CDR (what ROS 2 publishes on x86 and ARM).
const CDR_LE: [u8; 4] = [0, 1, 0, 0];

/// Why a message's bytes did not decode.
#[derive(Debug, thiserror::Error)]
pub enum CdrError {
    /// Fewer than 4 bytes, or an encapsulation other than plain CDR.
    #[error("not a CDR message: {0}")]
    Encapsulation(String),
    /// The body does not match the type.
    #[error("{0}")]
    Body(#[from] re_cdr::Error),
}

/// Encodes a message as CDR with its encapsulation header.
pub fn encode<T: Serialize>(msg: &T) -> Vec<u8> {
    let mut out = CDR_LE.to_vec();
    // Serialising these plain structs into a Vec cannot fail.
    let body = re_cdr::to_vec::<T, re_cdr::LittleEndian>(msg).unwrap_or_default();
    out.extend_from_slice(&body);
    out
}

/// Decodes a CDR message (either byte order) of type `T`.
pub fn decode<'a, T: Deserialize<'a>>(bytes: &'a [u8]) -> Result<T, CdrError> {
    let Some((head, body)) = bytes.split_first_chunk::<4>() else {
        return Err(CdrError::Encapsulation(format!(
            "{} bytes, fewer than the 4-byte header",
            bytes.len()
        )));
    };
    let value = match (head[0], head[1]) {
        (0, 0) => re_cdr::from_bytes::<T, re_cdr::BigEndian>(body)?.0,
        (0, 1) => re_cdr::from_bytes::<T, re_cdr::LittleEndian>(body)?.0,
        _ => {
            return Err(CdrError::Encapsulation(format!(
                "encapsulation {:02x}{:02x} is not plain CDR (0000 or 0001)",
                head[0], head[1]
            )));
        }
    };
    Ok(value)
}

const SEPARATOR: &str =
    "================================================================================\n";

const TIME: &str = "int32 sec\nuint32 nanosec\n";
const HEADER: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
const IMAGE: &str = "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\n\
uint8 is_bigendian\nuint32 step\nuint8[] data\n";
const ROI: &str =
    "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n";
const CAMERA_INFO: &str = "std_msgs/Header header\nuint32 height\nuint32 width\n\
string distortion_model\nfloat64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\n\
uint32 binning_x\nuint32 binning_y\nsensor_msgs/RegionOfInterest roi\n";
const VECTOR3: &str = "float64 x\nfloat64 y\nfloat64 z\n";
const QUATERNION: &str = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
const TRANSFORM: &str = "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n";
const TRANSFORM_STAMPED: &str =
    "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n";
const TF_MESSAGE: &str = "geometry_msgs/TransformStamped[] transforms\n";
const STRING: &str = "string data\n";

/// A message type: its ROS 2 name and its `ros2msg` schema text (the definition followed by
/// every type it uses, each after a separator line and `MSG: pkg/Type`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MsgType {
    /// `sensor_msgs/msg/Image`.
    Image,
    /// `sensor_msgs/msg/CameraInfo`.
    CameraInfo,
    /// `tf2_msgs/msg/TFMessage`.
    TfMessage,
    /// `std_msgs/msg/String`.
    String,
}

impl MsgType {
    /// The type's name as ROS 2 writes it in a bag.
    pub fn name(self) -> &'static str {
        match self {
            Self::Image => "sensor_msgs/msg/Image",
            Self::CameraInfo => "sensor_msgs/msg/CameraInfo",
            Self::TfMessage => "tf2_msgs/msg/TFMessage",
            Self::String => "std_msgs/msg/String",
        }
    }

    /// The `ros2msg` schema text.
    pub fn definition(self) -> String {
        let (main, deps): (&str, &[(&str, &str)]) = match self {
            Self::Image => (
                IMAGE,
                &[
                    ("std_msgs/Header", HEADER),
                    ("builtin_interfaces/Time", TIME),
                ],
            ),
            Self::CameraInfo => (
                CAMERA_INFO,
                &[
                    ("std_msgs/Header", HEADER),
                    ("builtin_interfaces/Time", TIME),
                    ("sensor_msgs/RegionOfInterest", ROI),
                ],
            ),
            Self::TfMessage => (
                TF_MESSAGE,
                &[
                    ("geometry_msgs/TransformStamped", TRANSFORM_STAMPED),
                    ("std_msgs/Header", HEADER),
                    ("builtin_interfaces/Time", TIME),
                    ("geometry_msgs/Transform", TRANSFORM),
                    ("geometry_msgs/Vector3", VECTOR3),
                    ("geometry_msgs/Quaternion", QUATERNION),
                ],
            ),
            Self::String => (STRING, &[]),
        };
        let mut text = main.to_string();
        for (name, def) in deps {
            text.push_str(SEPARATOR);
            text.push_str(&format!("MSG: {name}\n{def}"));
        }
        text
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_image_round_trips_and_has_ros_layout() {
        let pixels = [1u8, 2, 3, 4, 5, 6];
        let img = Image {
            header: Header {
                stamp: Time::from_nanos(1_500_000_000),
                frame_id: "cam".into(),
            },
            height: 1,
            width: 2,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: 6,
            data: &pixels,
        };
        let bytes = encode(&img);
        // header, sec=1, nanosec=5e8, frame_id "cam\0" (len 4), height 1, width 2 ...
        assert_eq!(&bytes[..4], &[0, 1, 0, 0]);
        assert_eq!(&bytes[4..8], &1i32.to_le_bytes());
        assert_eq!(&bytes[8..12], &500_000_000u32.to_le_bytes());
        assert_eq!(&bytes[12..16], &4u32.to_le_bytes());
        assert_eq!(&bytes[16..20], b"cam\0");
        assert_eq!(&bytes[bytes.len() - 6..], &pixels);
        let back: Image = decode(&bytes).unwrap();
        assert_eq!(back, img);
    }

    #[test]
    fn truncated_and_foreign_bytes_are_errors() {
        let info = CameraInfo {
            header: Header::default(),
            height: 480,
            width: 640,
            distortion_model: "plumb_bob".into(),
            d: vec![0.0; 5],
            k: [1.0; 9],
            r: [0.0; 9],
            p: [0.0; 12],
            binning_x: 0,
            binning_y: 0,
            roi: RegionOfInterest::default(),
        };
        let bytes = encode(&info);
        assert_eq!(decode::<CameraInfo>(&bytes).unwrap(), info);
        for n in 0..bytes.len() {
            assert!(
                decode::<CameraInfo>(&bytes[..n]).is_err(),
                "{n} bytes decoded"
            );
        }
        let mut xcdr = bytes.clone();
        xcdr[1] = 7;
        assert!(matches!(
            decode::<CameraInfo>(&xcdr),
            Err(CdrError::Encapsulation(_))
        ));
    }

    #[test]
    fn definitions_name_their_dependencies() {
        let d = MsgType::TfMessage.definition();
        assert!(d.starts_with("geometry_msgs/TransformStamped[] transforms\n"));
        assert!(d.contains("MSG: geometry_msgs/Quaternion\n"));
        assert_eq!(MsgType::String.definition(), "string data\n");
    }
}
