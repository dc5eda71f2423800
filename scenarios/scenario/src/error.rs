//! The crate's error.

use std::path::PathBuf;

/// Why a scenario could not be loaded, validated, generated or built, or the assets found.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum ScenarioError {
    /// A field of a scenario file (or of a generated variant) at fault.
    #[error("{file}:{line}:{column}: {field}: {message}")]
    Field {
        /// The file (`generated:<family>/<seed>/<index>` for a generated variant).
        file: PathBuf,
        /// 1-based line (0 when the error is not about one place in the file).
        line: usize,
        /// 1-based column.
        column: usize,
        /// The field at fault (dotted path).
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A folder named by `--assets` or `STOVSG_ASSETS` is not there.
    #[error("{source_name}: {} is not a folder", path.display())]
    AssetsMissing {
        /// `--assets` or `STOVSG_ASSETS`.
        source_name: &'static str,
        /// The folder.
        path: PathBuf,
    },
    /// The assets embedded in the binary could not be written out.
    #[error("writing the built-in assets to {}: {message}", path.display())]
    AssetsUnpack {
        /// The cache folder.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}
