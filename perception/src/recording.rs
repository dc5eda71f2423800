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

use crate::{Intrinsics, Pose};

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
