//! Feature encoders behind traits; the learned ones on ONNX Runtime are in [`crate::learned`].
//!
//! Defaults, both deterministic and dependency-free:
//! - [`ColourHistogram`]: a joint RGB histogram (4 bins per channel) of the masked pixels,
//!   L2-normalised; enough to tell a red mug from a blue one.
//! - [`LexicalEncoder`]: feature hashing (FNV-1a) of lower-cased words and character trigrams
//!   into 256 dimensions, L2-normalised; "coffee mug" is near "mug", far from "banana".

use crate::RgbdFrame;
use crate::lifting::Mask;

/// Cosine similarity; 1 when either vector is empty or zero (no visual evidence either way).
pub fn cosine(a: &[f32], b: &[f32]) -> f64 {
    let (mut ab, mut aa, mut bb) = (0.0f64, 0.0f64, 0.0f64);
    for (x, y) in a.iter().zip(b) {
        ab += (*x as f64) * (*y as f64);
        aa += (*x as f64) * (*x as f64);
        bb += (*y as f64) * (*y as f64);
    }
    if aa == 0.0 || bb == 0.0 || a.len() != b.len() {
        return 1.0;
    }
    ab / (aa.sqrt() * bb.sqrt())
}

/// Why an encoder could not produce a feature (a learned model failing at run time).
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[error("{encoder}: {message}")]
pub struct EncodeError {
    /// The encoder's name.
    pub encoder: String,
    /// What went wrong.
    pub message: String,
}

/// Image features of a masked region.
pub trait VisualEncoder: Send + Sync {
    /// Name written into results.
    fn name(&self) -> &str;
    /// The feature of the pixels under `mask` (same size as the frame).
    fn encode(&self, frame: &RgbdFrame, mask: &Mask) -> Result<Vec<f32>, EncodeError>;
}

/// Text features.
pub trait TextEncoder: Send + Sync {
    /// Name written into results.
    fn name(&self) -> &str;
    /// The feature of a phrase.
    fn encode(&self, text: &str) -> Result<Vec<f32>, EncodeError>;
}

/// A borrowed encoder is an encoder (e.g. behind a [`crate::learned::CachedText`]).
impl<T: TextEncoder + ?Sized> TextEncoder for &T {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn encode(&self, text: &str) -> Result<Vec<f32>, EncodeError> {
        (**self).encode(text)
    }
}

/// A shared encoder is an encoder: one loaded model serves every episode of a sweep.
impl<T: TextEncoder + ?Sized> TextEncoder for std::sync::Arc<T> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn encode(&self, text: &str) -> Result<Vec<f32>, EncodeError> {
        (**self).encode(text)
    }
}

impl<T: VisualEncoder + ?Sized> VisualEncoder for std::sync::Arc<T> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn encode(&self, frame: &RgbdFrame, mask: &Mask) -> Result<Vec<f32>, EncodeError> {
        (**self).encode(frame, mask)
    }
}

/// Scales `v` to unit length (a zero vector stays zero).
pub fn normalise(mut v: Vec<f32>) -> Vec<f32> {
    let n = v.iter().map(|x| x * x).sum::<f32>().sqrt();
    if n > 0.0 {
        for x in &mut v {
            *x /= n;
        }
    }
    v
}

/// Joint RGB histogram with `bins` levels per channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ColourHistogram {
    /// Levels per channel (default 4, giving 64 dimensions).
    pub bins: usize,
}

impl Default for ColourHistogram {
    fn default() -> Self {
        Self { bins: 4 }
    }
}

impl VisualEncoder for ColourHistogram {
    fn name(&self) -> &str {
        "colour-histogram"
    }

    fn encode(&self, frame: &RgbdFrame, mask: &Mask) -> Result<Vec<f32>, EncodeError> {
        let b = self.bins.max(1);
        let mut h = vec![0.0f32; b * b * b];
        let level = |c: u8| (c as usize * b / 256).min(b - 1);
        for &k in &mask.pixels {
            let k = k as usize;
            let Some(px) = frame.color.get(3 * k..3 * k + 3) else {
                continue;
            };
            h[(level(px[0]) * b + level(px[1])) * b + level(px[2])] += 1.0;
        }
        Ok(normalise(h))
    }
}

/// The mean colour (sRGB, 0–255) of a mask's pixels: what colour words ("the red block") are
/// judged by. A histogram's bins are too coarse for it: a red block's shaded pixels fall in bins
/// whose centres average to orange.
pub fn mean_colour(frame: &RgbdFrame, mask: &Mask) -> Option<[u8; 3]> {
    let (mut sum, mut n) = ([0u64; 3], 0u64);
    for &k in &mask.pixels {
        let k = k as usize;
        if let Some(px) = frame.color.get(3 * k..3 * k + 3) {
            for c in 0..3 {
                sum[c] += px[c] as u64;
            }
            n += 1;
        }
    }
    (n > 0).then(|| sum.map(|s| (s / n) as u8))
}

/// Hashed bag of words and character trigrams.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LexicalEncoder {
    /// Output dimension (default 256).
    pub dim: usize,
}

impl Default for LexicalEncoder {
    fn default() -> Self {
        Self { dim: 256 }
    }
}

fn fnv1a(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

impl TextEncoder for LexicalEncoder {
    fn name(&self) -> &str {
        "lexical-hash"
    }

    fn encode(&self, text: &str) -> Result<Vec<f32>, EncodeError> {
        let d = self.dim.max(1);
        let mut v = vec![0.0f32; d];
        let lower = text.to_lowercase();
        for word in lower
            .split(|c: char| !c.is_alphanumeric())
            .filter(|w| !w.is_empty())
        {
            v[(fnv1a(word) % d as u64) as usize] += 2.0;
            let padded: Vec<char> = format!(" {word} ").chars().collect();
            for t in padded.windows(3) {
                let g: String = t.iter().collect();
                v[(fnv1a(&g) % d as u64) as usize] += 1.0;
            }
        }
        Ok(normalise(v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Intrinsics, Pose};

    #[test]
    fn colour_histograms_tell_red_from_blue() {
        let k = Intrinsics {
            width: 2,
            height: 1,
            fx: 1.0,
            fy: 1.0,
            cx: 1.0,
            cy: 0.5,
        };
        let f = RgbdFrame {
            index: 0,
            capture_time: 0.0,
            latency: 0.0,
            intrinsics: k,
            world_from_camera: Pose::IDENTITY,
            color: vec![200, 20, 20, 20, 20, 200],
            depth: vec![1.0; 2],
            ids: None,
        };
        let enc = ColourHistogram::default();
        let red = enc
            .encode(&f, &Mask::from_bits(2, 1, &[true, false]))
            .unwrap();
        let blue = enc
            .encode(&f, &Mask::from_bits(2, 1, &[false, true]))
            .unwrap();
        assert_eq!(red.len(), 64);
        // (200, 20, 20) falls in bins (3, 0, 0): index 48.
        assert_eq!(red[48], 1.0);
        assert_eq!(cosine(&red, &blue), 0.0);
    }

    #[test]
    fn lexical_similarity_follows_shared_words() {
        let e = LexicalEncoder::default();
        let enc = |t: &str| e.encode(t).unwrap();
        let mug = enc("mug");
        assert!(cosine(&mug, &enc("coffee mug")) > 0.5);
        assert!(cosine(&mug, &enc("Mug")) > 0.999);
        assert!(cosine(&mug, &enc("banana")) < 0.3);
        assert_eq!(enc("mug"), enc("mug"));
    }
}
