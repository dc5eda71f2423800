//! Errors of the simulator, each naming the file and the field at fault where there is one.

use std::path::PathBuf;

/// Everything that can go wrong while loading, simulating or rendering a scene.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A file could not be read or written.
    #[error("{}: {source}", file.display())]
    Io {
        /// The file.
        file: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A TOML file is not valid TOML or does not match the schema (the message has line and column).
    #[error("{}: {message}", file.display())]
    Parse {
        /// The file.
        file: PathBuf,
        /// The parser's message, with line, column and the key at fault.
        message: String,
    },
    /// A value is out of range or inconsistent.
    #[error("{}: field `{field}`: {message}", file.display())]
    Invalid {
        /// The file.
        file: PathBuf,
        /// Dotted path to the field, e.g. `object[3].shape.radius`.
        field: String,
        /// What is wrong with it.
        message: String,
    },
    /// A mesh file could not be loaded.
    #[error("{}: field `{field}`: mesh {}: {message}", file.display(), mesh.display())]
    Mesh {
        /// The file that refers to the mesh.
        file: PathBuf,
        /// The field holding the mesh path.
        field: String,
        /// The mesh path as resolved.
        mesh: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// No graphics adapter, or the device could not be created or lost.
    #[error("renderer: {0}")]
    Render(String),
    /// A query named an instance id that does not exist.
    #[error("no instance with id {0}")]
    UnknownInstance(u32),
}

/// Shorthand for results in this crate.
pub type SimResult<T> = Result<T, SimError>;

impl SimError {
    /// What is wrong, without the file and field (for a caller that names them itself).
    pub fn detail(&self) -> String {
        match self {
            SimError::Invalid { message, .. } | SimError::Parse { message, .. } => message.clone(),
            other => other.to_string(),
        }
    }

    /// An [`SimError::Invalid`] for `field` of `file`.
    pub fn invalid(
        file: &std::path::Path,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        SimError::Invalid {
            file: file.to_path_buf(),
            field: field.into(),
            message: message.into(),
        }
    }
}
