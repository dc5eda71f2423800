//! The ONNX Runtime library and the models folder.
//!
//! The library is loaded once per process from `ORT_DYLIB_PATH`, else from
//! `<models>/onnxruntime/libonnxruntime.so.1.31.1` (unpacked from the PyPI `onnxruntime` wheel by
//! `scripts/fetch_models.sh`). The models folder is `STOVSG_MODELS`, else `models/` at the
//! repository root.

use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

use ort::environment::Environment;
use ort::session::Session;
use ort::session::builder::GraphOptimizationLevel;

/// The ONNX Runtime version the fetch script installs (`ort`'s `api-31` needs ≥ 1.31).
pub const ORT_VERSION: &str = "1.31.1";

/// Why a learned model could not be loaded.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum OnnxError {
    /// A file the model needs is missing.
    #[error("{path}: missing ({hint})")]
    Missing {
        /// The file.
        path: PathBuf,
        /// How to get it.
        hint: String,
    },
    /// The ONNX Runtime library could not be loaded.
    #[error("{path}: cannot load ONNX Runtime: {message}")]
    Library {
        /// The library file.
        path: PathBuf,
        /// The loader's message.
        message: String,
    },
    /// ONNX Runtime refused the model file.
    #[error("{path}: {message}")]
    Model {
        /// The model file.
        path: PathBuf,
        /// ONNX Runtime's message.
        message: String,
    },
    /// The model does not have an input or output the configuration names.
    #[error("{path}: no {kind} named `{name}` (the model has {available:?})")]
    Io {
        /// The model file.
        path: PathBuf,
        /// "input" or "output".
        kind: &'static str,
        /// The configured name.
        name: String,
        /// The names the model has.
        available: Vec<String>,
    },
    /// The tokenizer file could not be read.
    #[error("{path}: tokenizer: {message}")]
    Tokenizer {
        /// The tokenizer.json.
        path: PathBuf,
        /// The tokenizer's message.
        message: String,
    },
    /// A configuration value is invalid.
    #[error("{field}: {message}")]
    Config {
        /// The field at fault.
        field: String,
        /// What is wrong.
        message: String,
    },
}

/// The models folder: `STOVSG_MODELS`, else `models/` at the repository root.
pub fn models_dir() -> PathBuf {
    std::env::var_os("STOVSG_MODELS")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../models"))
}

/// The ONNX Runtime library file to load.
pub fn library_path() -> PathBuf {
    std::env::var_os("ORT_DYLIB_PATH")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            models_dir()
                .join("onnxruntime")
                .join(format!("libonnxruntime.so.{ORT_VERSION}"))
        })
}

const FETCH_HINT: &str = "run scripts/fetch_models.sh";

/// The process's ONNX Runtime environment, loading the library on first use.
pub fn environment() -> Result<&'static Environment, OnnxError> {
    static ENV: OnceLock<Result<Environment, OnnxError>> = OnceLock::new();
    static INIT: Mutex<()> = Mutex::new(());
    let _guard = INIT.lock().unwrap_or_else(|e| e.into_inner());
    ENV.get_or_init(|| {
        let path = library_path();
        if !path.is_file() {
            return Err(OnnxError::Missing {
                path,
                hint: format!("{FETCH_HINT}, or point ORT_DYLIB_PATH at libonnxruntime.so"),
            });
        }
        let library = |message: String| OnnxError::Library {
            path: path.clone(),
            message,
        };
        ort::init_from(&path)
            .map_err(|e| library(e.to_string()))?
            .with_name("stovsg")
            .build()
            .map_err(|e| library(e.to_string()))
    })
    .as_ref()
    .map_err(Clone::clone)
}

/// A session on `model` with one intra-op thread (episodes run in parallel already, and one
/// thread keeps results bit-for-bit reproducible).
pub fn session(model: &Path) -> Result<Session, OnnxError> {
    if !model.is_file() {
        return Err(OnnxError::Missing {
            path: model.to_path_buf(),
            hint: FETCH_HINT.into(),
        });
    }
    let env = environment()?;
    let err = |message: String| OnnxError::Model {
        path: model.to_path_buf(),
        message,
    };
    Session::builder(env)
        .map_err(|e| err(e.to_string()))?
        .with_intra_threads(1)
        .map_err(|e| err(e.to_string()))?
        .with_optimization_level(GraphOptimizationLevel::Level3)
        .map_err(|e| err(e.to_string()))?
        .commit_from_file(model)
        .map_err(|e| err(e.to_string()))
}

/// Checks that `session` has an input (or output) called `name`.
pub fn check_io(
    session: &Session,
    model: &Path,
    kind: &'static str,
    name: &str,
) -> Result<(), OnnxError> {
    let names: Vec<String> = if kind == "input" {
        session
            .inputs()
            .iter()
            .map(|o| o.name().to_string())
            .collect()
    } else {
        session
            .outputs()
            .iter()
            .map(|o| o.name().to_string())
            .collect()
    };
    if names.iter().any(|n| n == name) {
        Ok(())
    } else {
        Err(OnnxError::Io {
            path: model.to_path_buf(),
            kind,
            name: name.into(),
            available: names,
        })
    }
}

/// The token ids and attention mask of `text` (special tokens added), as the int64 rows an ONNX
/// text model takes.
pub fn token_rows(
    tokenizer: &tokenizers::Tokenizer,
    text: &str,
) -> Result<(Vec<i64>, Vec<i64>), tokenizers::Error> {
    let enc = tokenizer.encode(text, true)?;
    Ok((
        enc.get_ids().iter().map(|&i| i as i64).collect(),
        enc.get_attention_mask().iter().map(|&m| m as i64).collect(),
    ))
}

/// Checks that a file exists, naming it and how to get it when not.
pub fn require(path: &Path) -> Result<(), OnnxError> {
    if path.is_file() {
        Ok(())
    } else {
        Err(OnnxError::Missing {
            path: path.to_path_buf(),
            hint: FETCH_HINT.into(),
        })
    }
}
