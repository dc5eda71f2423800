//! A sentence-transformers text encoder on ONNX Runtime: all-MiniLM-L6-v2 by default.
//!
//! Tokenisation follows sentence-transformers, not the padding/truncation stored in the model's
//! `tokenizer.json` (fixed 128): no padding for one sentence and truncation at `max_seq_length`
//! (256, read from `sentence_bert_config.json` when present). The graph's `last_hidden_state` is
//! mean-pooled over the attention mask and L2-normalised, as `SentenceTransformer.encode(...,
//! normalize_embeddings=True)` does.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use ort::session::Session;
use ort::value::Tensor;
use tokenizers::{Tokenizer, TruncationParams};

use super::runtime::{OnnxError, check_io, require, session, token_rows};
use crate::features::{EncodeError, TextEncoder, normalise};

/// The folder of the default model under the models folder.
pub const MINILM_DIR: &str = "all-MiniLM-L6-v2";

/// A sentence-transformers encoder (tokenizer + ONNX BERT + mean pooling).
pub struct SentenceEncoder {
    name: String,
    model: PathBuf,
    session: Mutex<Session>,
    tokenizer: Tokenizer,
}

fn tokenizer_error(path: &Path, e: impl std::fmt::Display) -> OnnxError {
    OnnxError::Tokenizer {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

impl SentenceEncoder {
    /// Loads `dir/model.onnx` and `dir/tokenizer.json` (and `dir/sentence_bert_config.json` for
    /// the truncation length, 256 without it). The encoder is named after the folder.
    pub fn load(dir: &Path) -> Result<Self, OnnxError> {
        let model = dir.join("model.onnx");
        let tok_path = dir.join("tokenizer.json");
        require(&model)?;
        require(&tok_path)?;
        let max_len = match std::fs::read_to_string(dir.join("sentence_bert_config.json")) {
            Ok(text) => serde_json::from_str::<serde_json::Value>(&text)
                .ok()
                .and_then(|v| v.get("max_seq_length").and_then(|m| m.as_u64()))
                .ok_or_else(|| OnnxError::Config {
                    field: format!(
                        "{}: max_seq_length",
                        dir.join("sentence_bert_config.json").display()
                    ),
                    message: "expected a positive integer".into(),
                })? as usize,
            Err(_) => 256,
        };
        let mut tokenizer =
            Tokenizer::from_file(&tok_path).map_err(|e| tokenizer_error(&tok_path, e))?;
        tokenizer.with_padding(None);
        tokenizer
            .with_truncation(Some(TruncationParams {
                max_length: max_len,
                ..Default::default()
            }))
            .map_err(|e| tokenizer_error(&tok_path, e))?;
        let session = session(&model)?;
        for input in ["input_ids", "attention_mask"] {
            check_io(&session, &model, "input", input)?;
        }
        check_io(&session, &model, "output", "last_hidden_state")?;
        let folder = dir
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_else(|| "sentence-model".into());
        Ok(Self {
            name: format!("{folder} (onnx)"),
            model,
            session: Mutex::new(session),
            tokenizer,
        })
    }

    fn fail(&self, message: impl std::fmt::Display) -> EncodeError {
        EncodeError {
            encoder: self.name.clone(),
            message: format!("{}: {message}", self.model.display()),
        }
    }
}

impl TextEncoder for SentenceEncoder {
    fn name(&self) -> &str {
        &self.name
    }

    fn encode(&self, text: &str) -> Result<Vec<f32>, EncodeError> {
        let (ids, mask) = token_rows(&self.tokenizer, text).map_err(|e| self.fail(e))?;
        let n = ids.len();
        let ids = Tensor::from_array(([1usize, n], ids)).map_err(|e| self.fail(e))?;
        let mask_t = Tensor::from_array(([1usize, n], mask.clone())).map_err(|e| self.fail(e))?;
        let mut session = self.session.lock().unwrap_or_else(|e| e.into_inner());
        let outputs = session
            .run(ort::inputs!["input_ids" => ids, "attention_mask" => mask_t])
            .map_err(|e| self.fail(e))?;
        let (shape, hidden) = outputs["last_hidden_state"]
            .try_extract_tensor::<f32>()
            .map_err(|e| self.fail(e))?;
        let dim = match shape.as_ref() {
            [1, s, d] if *s as usize == n && *d > 0 => *d as usize,
            other => return Err(self.fail(format!("last_hidden_state has shape {other:?}"))),
        };
        // Mean over the tokens the attention mask keeps.
        let mut pooled = vec![0.0f32; dim];
        let mut count = 0.0f32;
        for (t, &m) in mask.iter().enumerate() {
            if m != 0 {
                for (p, h) in pooled.iter_mut().zip(&hidden[t * dim..(t + 1) * dim]) {
                    *p += h;
                }
                count += 1.0;
            }
        }
        if count > 0.0 {
            for p in &mut pooled {
                *p /= count;
            }
        }
        Ok(normalise(pooled))
    }
}
