//! The layout of a recorded RGB-D sequence (what `stovsg render` writes), shared by writers and
//! readers so that simulated and real recordings look the same.
//!
//! A recording folder holds, per frame `NNNNNN` (zero-padded index):
//! - `color_NNNNNN.png`: RGB8;
//! - `depth_NNNNNN.png`: 16-bit greyscale z16, in units of `depth_unit` metres (0 = no data);
//! - `ids_NNNNNN.npy`: the ground-truth instance ids as a NumPy array, dtype `<u4`, shape
//!   `(height, width)`, C order (`numpy.load` reads it; see [`encode_npy_u32`]);
//! - `ids_NNNNNN.png`: a false-colour view of the ids, for people;
//!
//! and once: `camera.json` (a [`RecordingManifest`]) and `instances.json` (id, name, label,
//! synonyms of every instance).

use serde::{Deserialize, Serialize};

use crate::{BodyRole, InstanceId, Intrinsics, Pose};

/// Format tag written into every manifest.
pub const FORMAT: &str = "stovsg-recording/1";

/// `camera.json`: intrinsics, extrinsics and per-frame timestamps of a recording.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RecordingManifest {
    /// Always [`FORMAT`].
    pub format: String,
    /// Scene or device name.
    pub source: String,
    /// Camera intrinsics.
    pub intrinsics: Intrinsics,
    /// Camera pose `world_from_camera_optical` (fixed mount).
    pub world_from_camera: Pose,
    /// The same pose as a row-major 4×4 matrix.
    pub world_from_camera_matrix: [[f32; 4]; 4],
    /// Metres per z16 unit.
    pub depth_unit: f32,
    /// Valid depth range (m).
    pub depth_range: [f32; 2],
    /// Whether the sensor noise model was on.
    pub noise: bool,
    /// Seed of the episode.
    pub seed: u64,
    /// The frames, in order.
    pub frames: Vec<FrameEntry>,
}

/// One frame of a recording.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameEntry {
    /// Frame index.
    pub index: u64,
    /// Capture time τ_n (s since the episode start).
    pub capture_time: f64,
    /// Colour file name.
    pub color: String,
    /// Depth file name.
    pub depth: String,
    /// Raw id file name, when ground truth is present.
    pub ids: Option<String>,
}

impl RecordingManifest {
    /// The row-major matrix of a pose, for [`RecordingManifest::world_from_camera_matrix`].
    pub fn matrix_of(pose: &Pose) -> [[f32; 4]; 4] {
        let m = pose.to_mat4().transpose();
        m.to_cols_array_2d()
    }
}

/// Encodes a row-major `height × width` u32 image as a NumPy `.npy` (format 1.0) file.
pub fn encode_npy_u32(data: &[u32], width: u32, height: u32) -> Vec<u8> {
    let mut header =
        format!("{{'descr': '<u4', 'fortran_order': False, 'shape': ({height}, {width}), }}");
    // Magic (6) + version (2) + length (2) + header + '\n' must be a multiple of 64.
    let total = 10 + header.len() + 1;
    header.push_str(&" ".repeat(total.next_multiple_of(64) - total));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + data.len() * 4);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in data {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// Why a `.npy` file could not be decoded.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum NpyError {
    /// The file does not start with the NumPy magic or is too short.
    #[error("byte {0}: not a NumPy .npy file (bad magic or truncated header)")]
    Magic(usize),
    /// The header is not a `<u4`, C-order, two-dimensional array.
    #[error("header: {0}")]
    Header(String),
    /// The data is shorter or longer than the shape says.
    #[error("byte {offset}: expected {expected} bytes of data, found {found}")]
    Length {
        /// Offset of the data.
        offset: usize,
        /// Bytes the shape calls for.
        expected: usize,
        /// Bytes present.
        found: usize,
    },
}

/// Decodes a `.npy` written by [`encode_npy_u32`] (or NumPy, for a `<u4` C-order 2-D array):
/// returns `(data, width, height)`.
pub fn decode_npy_u32(bytes: &[u8]) -> Result<(Vec<u32>, u32, u32), NpyError> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(NpyError::Magic(0));
    }
    let (len, start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        ),
        _ => return Err(NpyError::Magic(6)),
    };
    let header = bytes
        .get(start..start + len)
        .and_then(|h| std::str::from_utf8(h).ok())
        .ok_or(NpyError::Magic(start))?;
    let compact: String = header.chars().filter(|c| !c.is_whitespace()).collect();
    if !compact.contains("'descr':'<u4'") {
        return Err(NpyError::Header(format!("dtype must be '<u4': {header}")));
    }
    if !compact.contains("'fortran_order':False") {
        return Err(NpyError::Header("array must be in C order".into()));
    }
    let shape = compact
        .split("'shape':(")
        .nth(1)
        .and_then(|s| s.split(')').next())
        .ok_or_else(|| NpyError::Header(format!("no shape in {header}")))?;
    let dims: Vec<u32> = shape
        .split(',')
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse()
                .map_err(|_| NpyError::Header(format!("bad shape ({shape})")))
        })
        .collect::<Result<_, _>>()?;
    let [height, width] = dims[..] else {
        return Err(NpyError::Header(format!(
            "shape ({shape}) is not two-dimensional"
        )));
    };
    let offset = start + len;
    let expected = width as usize * height as usize * 4;
    let found = bytes.len() - offset;
    if found != expected {
        return Err(NpyError::Length {
            offset,
            expected,
            found,
        });
    }
    let data = bytes[offset..]
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    Ok((data, width, height))
}

/// One instance listed in `instances.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RecordedInstance {
    /// Id in the id images.
    pub id: InstanceId,
    /// Instance name.
    pub name: String,
    /// Open-vocabulary label.
    pub label: String,
    /// Synonyms.
    #[serde(default)]
    pub synonyms: Vec<String>,
    /// What it is: only objects are detected and scored (the table and the robot are not).
    #[serde(default)]
    pub role: BodyRole,
}

/// Why a recording (or one of its frames) could not be read; always names the file.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// A file is missing or unreadable.
    #[error("{}: {source}", file.display())]
    Io {
        /// The file.
        file: std::path::PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A file's content is malformed.
    #[error("{}: {message}", file.display())]
    Format {
        /// The file.
        file: std::path::PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// Reads the folder `stovsg render` (or a real-camera recorder) writes.
#[derive(Clone, Debug)]
pub struct RecordingReader {
    dir: std::path::PathBuf,
    /// `camera.json`.
    pub manifest: RecordingManifest,
    /// `instances.json`, when present.
    pub instances: Vec<RecordedInstance>,
}

fn read_bytes(path: &std::path::Path) -> Result<Vec<u8>, RecordingError> {
    std::fs::read(path).map_err(|source| RecordingError::Io {
        file: path.to_path_buf(),
        source,
    })
}

fn format_err(path: &std::path::Path, message: impl Into<String>) -> RecordingError {
    RecordingError::Format {
        file: path.to_path_buf(),
        message: message.into(),
    }
}

/// Decodes a PNG; returns (width, height, colour type, bit depth, bytes).
fn decode_png(
    path: &std::path::Path,
) -> Result<(u32, u32, png::ColorType, png::BitDepth, Vec<u8>), RecordingError> {
    let bytes = read_bytes(path)?;
    let dec = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = dec
        .read_info()
        .map_err(|e| format_err(path, format!("not a PNG: {e}")))?;
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| format_err(path, "PNG too large"))?;
    let mut buf = vec![0; size];
    let info = reader
        .next_frame(&mut buf)
        .map_err(|e| format_err(path, format!("corrupt PNG: {e}")))?;
    buf.truncate(info.buffer_size());
    Ok((
        info.width,
        info.height,
        info.color_type,
        info.bit_depth,
        buf,
    ))
}

impl RecordingReader {
    /// Opens a recording folder: reads and checks `camera.json` (and `instances.json` if present).
    pub fn open(dir: &std::path::Path) -> Result<Self, RecordingError> {
        let cam = dir.join("camera.json");
        let manifest: RecordingManifest = serde_json::from_slice(&read_bytes(&cam)?)
            .map_err(|e| format_err(&cam, format!("not a recording manifest: {e}")))?;
        if manifest.format != FORMAT {
            return Err(format_err(
                &cam,
                format!("format `{}`, expected `{FORMAT}`", manifest.format),
            ));
        }
        manifest
            .intrinsics
            .validate()
            .map_err(|e| format_err(&cam, e.to_string()))?;
        if !(manifest.depth_unit.is_finite() && manifest.depth_unit > 0.0) {
            return Err(format_err(
                &cam,
                format!("depth_unit {} must be > 0", manifest.depth_unit),
            ));
        }
        let inst = dir.join("instances.json");
        let instances = if inst.is_file() {
            serde_json::from_slice(&read_bytes(&inst)?)
                .map_err(|e| format_err(&inst, format!("not an instance list: {e}")))?
        } else {
            Vec::new()
        };
        Ok(Self {
            dir: dir.to_path_buf(),
            manifest,
            instances,
        })
    }

    /// Number of frames listed.
    pub fn len(&self) -> usize {
        self.manifest.frames.len()
    }

    /// Whether no frame is listed.
    pub fn is_empty(&self) -> bool {
        self.manifest.frames.is_empty()
    }

    /// Reads frame `k` of the list (colour, depth in metres, ids when recorded).
    pub fn frame(&self, k: usize) -> Result<crate::RgbdFrame, RecordingError> {
        let cam = self.dir.join("camera.json");
        let e = self.manifest.frames.get(k).ok_or_else(|| {
            format_err(
                &cam,
                format!("no frame {k} (the recording has {})", self.len()),
            )
        })?;
        let kx = self.manifest.intrinsics;
        let (w, h) = (kx.width, kx.height);
        let cpath = self.dir.join(&e.color);
        let (cw, ch, ct, cd, color) = decode_png(&cpath)?;
        if (cw, ch) != (w, h) || ct != png::ColorType::Rgb || cd != png::BitDepth::Eight {
            return Err(format_err(
                &cpath,
                format!("expected {w}×{h} RGB8, found {cw}×{ch} {ct:?} {cd:?}"),
            ));
        }
        let dpath = self.dir.join(&e.depth);
        let (dw, dh, dt, dd, raw) = decode_png(&dpath)?;
        if (dw, dh) != (w, h) || dt != png::ColorType::Grayscale || dd != png::BitDepth::Sixteen {
            return Err(format_err(
                &dpath,
                format!("expected {w}×{h} 16-bit greyscale, found {dw}×{dh} {dt:?} {dd:?}"),
            ));
        }
        let unit = self.manifest.depth_unit;
        let depth = raw
            .chunks_exact(2)
            .map(|b| u16::from_be_bytes([b[0], b[1]]) as f32 * unit)
            .collect();
        let ids = match &e.ids {
            None => None,
            Some(name) => {
                let ipath = self.dir.join(name);
                let (ids, iw, ih) = decode_npy_u32(&read_bytes(&ipath)?)
                    .map_err(|er| format_err(&ipath, er.to_string()))?;
                if (iw, ih) != (w, h) {
                    return Err(format_err(
                        &ipath,
                        format!("ids are {iw}×{ih}, expected {w}×{h}"),
                    ));
                }
                Some(ids)
            }
        };
        Ok(crate::RgbdFrame {
            index: e.index,
            capture_time: e.capture_time,
            latency: 0.0,
            intrinsics: kx,
            world_from_camera: self.manifest.world_from_camera,
            color,
            depth,
            ids,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn npy_round_trips_and_is_aligned() {
        let data: Vec<u32> = (0..12).map(|i| i * 1_000_003).collect();
        let bytes = encode_npy_u32(&data, 4, 3);
        let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!((10 + header_len) % 64, 0);
        assert_eq!(decode_npy_u32(&bytes), Ok((data, 4, 3)));
    }

    #[test]
    fn npy_errors_name_the_byte() {
        let bytes = encode_npy_u32(&[1, 2, 3, 4], 2, 2);
        let data_at = bytes.len() - 16;
        let e = decode_npy_u32(&bytes[..bytes.len() - 1]).unwrap_err();
        assert!(
            e.to_string().starts_with(&format!("byte {data_at}:")),
            "{e}"
        );
        assert_eq!(decode_npy_u32(b"hello").unwrap_err(), NpyError::Magic(0));
    }

    proptest! {
        #[test]
        fn npy_decoder_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
            let _ = decode_npy_u32(&bytes);
        }
    }
}
