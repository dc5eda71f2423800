//! A CLIP-like image encoder on ONNX Runtime, and the same model's text tower.
//!
//! f_img of a detection is the image tower's embedding of its masked crop:
//! 1. the mask's bounding box, grown by `crop_padding` of its width/height on each side and
//!    clipped to the image;
//! 2. pixels outside the mask set to the normalisation mean (they become 0 after step 4), so the
//!    crop shows the object, not its neighbours (`fill_background = false` keeps them);
//! 3. bilinear resize to `size` = [height, width] with half-pixel centres (output pixel j samples
//!    the crop at (j + 0.5)·w_crop/w_out − 0.5, clamped to the crop), as PIL/torchvision do
//!    without antialiasing;
//! 4. values / 255, then (v − mean) / std per channel, laid out NCHW;
//! 5. the output embedding, L2-normalised.
//!
//! The text tower (when given) embeds commands into the same space, so the subgraph's β term
//! cos(g'_u, f_img) compares like with like. `scripts/gen_tiny_clip.py` writes a small model of
//! this shape and numpy's result for a test; README explains exporting CLIP or OpenCLIP.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use ort::session::Session;
use ort::value::Tensor;
use serde::{Deserialize, Serialize};
use tokenizers::{PaddingParams, PaddingStrategy, Tokenizer, TruncationParams};

use super::runtime::{OnnxError, check_io, require, session, token_rows};
use crate::RgbdFrame;
use crate::features::{EncodeError, TextEncoder, VisualEncoder, normalise};
use crate::lifting::Mask;

/// Settings of a CLIP-like model (a TOML file people write; paths relative to it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClipConfig {
    /// Name written into results (default: the image model's file stem).
    #[serde(default)]
    pub name: Option<String>,
    /// The image tower's ONNX file.
    pub image_model: PathBuf,
    /// Its input, NCHW float32 (default `pixel_values`).
    #[serde(default = "default_image_input")]
    pub image_input: String,
    /// Its output, [1, D] float32 (default `image_embeds`).
    #[serde(default = "default_image_output")]
    pub image_output: String,
    /// Input [height, width] (default [224, 224]).
    #[serde(default = "default_size")]
    pub size: [u32; 2],
    /// Per-channel mean of values in [0, 1] (default CLIP's).
    #[serde(default = "default_mean")]
    pub mean: [f32; 3],
    /// Per-channel standard deviation (default CLIP's).
    #[serde(default = "default_std")]
    pub std: [f32; 3],
    /// Fraction of the box's width/height added on each side of the crop (default 0.1).
    #[serde(default = "default_padding")]
    pub crop_padding: f32,
    /// Whether pixels outside the mask are set to the mean (default true).
    #[serde(default = "default_true")]
    pub fill_background: bool,
    /// The text tower's ONNX file, if any.
    #[serde(default)]
    pub text_model: Option<PathBuf>,
    /// The text tower's tokenizer.json (required with `text_model`).
    #[serde(default)]
    pub tokenizer: Option<PathBuf>,
    /// The text tower's token input, int64 [1, L] (default `input_ids`).
    #[serde(default = "default_text_input")]
    pub text_input: String,
    /// The text tower's attention-mask input, if it has one.
    #[serde(default)]
    pub text_mask_input: Option<String>,
    /// The text tower's output, [1, D] float32 (default `text_embeds`).
    #[serde(default = "default_text_output")]
    pub text_output: String,
    /// Pad and truncate token sequences to this length (CLIP: 77); none keeps their length.
    #[serde(default)]
    pub text_length: Option<usize>,
}

fn default_image_input() -> String {
    "pixel_values".into()
}
fn default_image_output() -> String {
    "image_embeds".into()
}
fn default_text_input() -> String {
    "input_ids".into()
}
fn default_text_output() -> String {
    "text_embeds".into()
}
fn default_size() -> [u32; 2] {
    [224, 224]
}
fn default_mean() -> [f32; 3] {
    [0.481_454_66, 0.457_827_5, 0.408_210_73]
}
fn default_std() -> [f32; 3] {
    [0.268_629_54, 0.261_302_6, 0.275_777_1]
}
fn default_padding() -> f32 {
    0.1
}
fn default_true() -> bool {
    true
}

impl ClipConfig {
    /// Reads a TOML file; relative model paths are taken relative to it.
    pub fn from_file(path: &Path) -> Result<Self, OnnxError> {
        let text = std::fs::read_to_string(path).map_err(|e| OnnxError::Config {
            field: path.display().to_string(),
            message: format!("cannot read: {e}"),
        })?;
        let mut cfg: Self = toml::from_str(&text).map_err(|e| OnnxError::Config {
            field: path.display().to_string(),
            message: e.to_string().trim_end().replace('\n', " "),
        })?;
        let base = path.parent().unwrap_or(Path::new("."));
        let rebase = |p: &mut PathBuf| {
            if p.is_relative() {
                *p = base.join(&*p);
            }
        };
        rebase(&mut cfg.image_model);
        if let Some(p) = cfg.text_model.as_mut() {
            rebase(p);
        }
        if let Some(p) = cfg.tokenizer.as_mut() {
            rebase(p);
        }
        cfg.check(path)?;
        Ok(cfg)
    }

    /// Checks the values, naming the field at fault.
    pub fn check(&self, file: &Path) -> Result<(), OnnxError> {
        let bad = |field: &str, message: &str| {
            Err(OnnxError::Config {
                field: format!("{}: {field}", file.display()),
                message: message.into(),
            })
        };
        if self.size[0] == 0 || self.size[1] == 0 || self.size[0] > 4096 || self.size[1] > 4096 {
            return bad("size", "expected [height, width], each in 1..=4096");
        }
        if self.std.iter().any(|s| !s.is_finite() || *s <= 0.0) {
            return bad("std", "expected three positive numbers");
        }
        if self.mean.iter().any(|m| !m.is_finite()) {
            return bad("mean", "expected three finite numbers");
        }
        if !self.crop_padding.is_finite() || !(0.0..=2.0).contains(&self.crop_padding) {
            return bad("crop_padding", "expected a fraction in [0, 2]");
        }
        if self.text_model.is_some() != self.tokenizer.is_some() {
            return bad("tokenizer", "text_model and tokenizer go together");
        }
        if self.text_length == Some(0) {
            return bad("text_length", "expected a positive length");
        }
        Ok(())
    }

    fn display_name(&self) -> String {
        self.name.clone().unwrap_or_else(|| {
            self.image_model
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "clip".into())
        })
    }
}

/// The normalised NCHW input of the crop of `mask` in `frame` (steps 1–4 of the module docs), or
/// `None` for an empty mask or one that does not fit the frame.
pub fn preprocess(frame: &RgbdFrame, mask: &Mask, cfg: &ClipConfig) -> Option<Vec<f32>> {
    let (w, h) = (frame.intrinsics.width, frame.intrinsics.height);
    if mask.width != w || mask.height != h || frame.color.len() != 3 * (w as usize) * (h as usize) {
        return None;
    }
    let [u0, v0, u1, v1] = mask.bbox()?;
    let pad_u = (cfg.crop_padding * (u1 - u0 + 1) as f32) as u32;
    let pad_v = (cfg.crop_padding * (v1 - v0 + 1) as f32) as u32;
    let (x0, y0) = (u0.saturating_sub(pad_u), v0.saturating_sub(pad_v));
    let (x1, y1) = ((u1 + pad_u).min(w - 1), (v1 + pad_v).min(h - 1));
    let (cw, ch) = ((x1 - x0 + 1) as usize, (y1 - y0 + 1) as usize);
    // The crop in 0..255, background filled with the mean.
    let mut inside = vec![!cfg.fill_background; cw * ch];
    for &k in &mask.pixels {
        let (u, v) = (k % w, k / w);
        if (x0..=x1).contains(&u) && (y0..=y1).contains(&v) {
            inside[(v - y0) as usize * cw + (u - x0) as usize] = true;
        }
    }
    let mut crop = vec![0.0f64; 3 * cw * ch];
    for y in 0..ch {
        for x in 0..cw {
            let i = y * cw + x;
            let k = (y0 as usize + y) * w as usize + x0 as usize + x;
            for c in 0..3 {
                crop[3 * i + c] = if inside[i] {
                    frame.color[3 * k + c] as f64
                } else {
                    cfg.mean[c] as f64 * 255.0
                };
            }
        }
    }
    let (oh, ow) = (cfg.size[0] as usize, cfg.size[1] as usize);
    let mut out = vec![0.0f32; 3 * oh * ow];
    let axis = |j: usize, n_in: usize, n_out: usize| {
        let s = ((j as f64 + 0.5) * n_in as f64 / n_out as f64 - 0.5).clamp(0.0, (n_in - 1) as f64);
        let i0 = s.floor() as usize;
        (i0, (i0 + 1).min(n_in - 1), s - i0 as f64)
    };
    for j in 0..oh {
        let (ya, yb, fy) = axis(j, ch, oh);
        for i in 0..ow {
            let (xa, xb, fx) = axis(i, cw, ow);
            for c in 0..3 {
                let p = |x: usize, y: usize| crop[3 * (y * cw + x) + c];
                let top = p(xa, ya) * (1.0 - fx) + p(xb, ya) * fx;
                let bottom = p(xa, yb) * (1.0 - fx) + p(xb, yb) * fx;
                let v = (top * (1.0 - fy) + bottom * fy) / 255.0;
                out[(c * oh + j) * ow + i] = ((v - cfg.mean[c] as f64) / cfg.std[c] as f64) as f32;
            }
        }
    }
    Some(out)
}

fn run_embedding(
    session: &Mutex<Session>,
    inputs: Vec<(
        std::borrow::Cow<'static, str>,
        ort::session::SessionInputValue<'static>,
    )>,
    output: &str,
) -> Result<Vec<f32>, String> {
    let mut s = session.lock().unwrap_or_else(|e| e.into_inner());
    let outputs = s.run(inputs).map_err(|e| e.to_string())?;
    let (shape, data) = outputs[output]
        .try_extract_tensor::<f32>()
        .map_err(|e| e.to_string())?;
    match shape.as_ref() {
        [1, d] if *d > 0 => Ok(normalise(data.to_vec())),
        other => Err(format!(
            "output `{output}` has shape {other:?}, expected [1, D]"
        )),
    }
}

/// The image tower of a CLIP-like model, as the [`VisualEncoder`] of f_img.
pub struct ClipImageEncoder {
    name: String,
    cfg: ClipConfig,
    session: Mutex<Session>,
}

impl ClipImageEncoder {
    /// Loads the image tower named by `cfg`.
    pub fn load(cfg: &ClipConfig) -> Result<Self, OnnxError> {
        let session = session(&cfg.image_model)?;
        check_io(&session, &cfg.image_model, "input", &cfg.image_input)?;
        check_io(&session, &cfg.image_model, "output", &cfg.image_output)?;
        Ok(Self {
            name: format!("{} (onnx image)", cfg.display_name()),
            cfg: cfg.clone(),
            session: Mutex::new(session),
        })
    }

    fn fail(&self, message: impl std::fmt::Display) -> EncodeError {
        EncodeError {
            encoder: self.name.clone(),
            message: format!("{}: {message}", self.cfg.image_model.display()),
        }
    }
}

impl VisualEncoder for ClipImageEncoder {
    fn name(&self) -> &str {
        &self.name
    }

    fn encode(&self, frame: &RgbdFrame, mask: &Mask) -> Result<Vec<f32>, EncodeError> {
        let Some(pixels) = preprocess(frame, mask, &self.cfg) else {
            return Err(self.fail(format!(
                "frame {}: empty mask or mask size differs from the frame",
                frame.index
            )));
        };
        let [h, w] = self.cfg.size;
        let input = Tensor::from_array(([1usize, 3, h as usize, w as usize], pixels))
            .map_err(|e| self.fail(e))?;
        run_embedding(
            &self.session,
            ort::inputs![self.cfg.image_input.clone() => input],
            &self.cfg.image_output,
        )
        .map_err(|e| self.fail(e))
    }
}

/// The text tower of a CLIP-like model: commands embedded into f_img's space.
pub struct ClipTextEncoder {
    name: String,
    cfg: ClipConfig,
    model: PathBuf,
    session: Mutex<Session>,
    tokenizer: Tokenizer,
}

impl ClipTextEncoder {
    /// Loads the text tower named by `cfg`; `None` when the configuration has none.
    pub fn load(cfg: &ClipConfig) -> Result<Option<Self>, OnnxError> {
        let (Some(model), Some(tok_path)) = (&cfg.text_model, &cfg.tokenizer) else {
            return Ok(None);
        };
        require(tok_path)?;
        let session = session(model)?;
        check_io(&session, model, "input", &cfg.text_input)?;
        if let Some(m) = &cfg.text_mask_input {
            check_io(&session, model, "input", m)?;
        }
        check_io(&session, model, "output", &cfg.text_output)?;
        let tok_err = |e: tokenizers::Error| OnnxError::Tokenizer {
            path: tok_path.clone(),
            message: e.to_string(),
        };
        let mut tokenizer = Tokenizer::from_file(tok_path).map_err(tok_err)?;
        match cfg.text_length {
            Some(len) => {
                let pad = tokenizer.get_padding().cloned().unwrap_or_default();
                tokenizer.with_padding(Some(PaddingParams {
                    strategy: PaddingStrategy::Fixed(len),
                    ..pad
                }));
                tokenizer
                    .with_truncation(Some(TruncationParams {
                        max_length: len,
                        ..Default::default()
                    }))
                    .map_err(tok_err)?;
            }
            None => {
                tokenizer.with_padding(None);
            }
        }
        Ok(Some(Self {
            name: format!("{} (onnx text)", cfg.display_name()),
            cfg: cfg.clone(),
            model: model.clone(),
            session: Mutex::new(session),
            tokenizer,
        }))
    }

    fn fail(&self, message: impl std::fmt::Display) -> EncodeError {
        EncodeError {
            encoder: self.name.clone(),
            message: format!("{}: {message}", self.model.display()),
        }
    }
}

impl TextEncoder for ClipTextEncoder {
    fn name(&self) -> &str {
        &self.name
    }

    fn encode(&self, text: &str) -> Result<Vec<f32>, EncodeError> {
        let (ids, mask) = token_rows(&self.tokenizer, text).map_err(|e| self.fail(e))?;
        let n = ids.len();
        let mut inputs = ort::inputs![
            self.cfg.text_input.clone() => Tensor::from_array(([1usize, n], ids)).map_err(|e| self.fail(e))?
        ];
        if let Some(m) = &self.cfg.text_mask_input {
            inputs.push((
                m.clone().into(),
                Tensor::from_array(([1usize, n], mask))
                    .map_err(|e| self.fail(e))?
                    .into(),
            ));
        }
        run_embedding(&self.session, inputs, &self.cfg.text_output).map_err(|e| self.fail(e))
    }
}
