//! Learned encoders on ONNX Runtime, offline.
//!
//! - [`runtime`]: finding and loading the ONNX Runtime shared library (`ort` with `load-dynamic`:
//!   nothing is downloaded at build or run time) and the models folder.
//! - [`sentence`]: a sentence-transformers text encoder (all-MiniLM-L6-v2 by default): `tokenizers`
//!   with sentence-transformers' settings, the ONNX graph, mean pooling, L2 normalisation.
//! - [`clip`]: an image encoder for any CLIP-like ONNX model (input size, mean/std, input and output
//!   names configurable) on masked crops, and the same model's text tower.
//! - [`cache`]: a memo in front of a text encoder (labels repeat every frame).
//! - [`select`]: the default encoders: MiniLM when its files are present, else the lexical
//!   encoder, with the choice logged.
//!
//! Crates chosen: `ort` 2.0 (the maintained ONNX Runtime binding; `load-dynamic` lets the library
//! come from the PyPI wheel that `scripts/fetch_models.sh` unpacks) and `tokenizers` (Hugging
//! Face's own Rust tokenizer, which reads `tokenizer.json` exactly as the Python side does).

pub mod cache;
pub mod clip;
pub mod runtime;
pub mod select;
pub mod sentence;

pub use cache::CachedText;
pub use clip::{ClipConfig, ClipImageEncoder, ClipTextEncoder};
pub use runtime::{OnnxError, models_dir};
pub use select::{Encoders, TextChoice, text_encoder, text_encoder_in};
pub use sentence::SentenceEncoder;
