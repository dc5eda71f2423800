//! The crate's error.

use std::path::PathBuf;

use stovsg_scenario::ScenarioError;

/// Why a suite could not be loaded, a sweep run or resumed, or shards merged. Every variant names
/// the file (and line or field) at fault.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SweepError {
    /// A suite file, a sweep's `sweep.json` or a shard's records that cannot be read or do not
    /// parse; the message names the field or line.
    #[error("{}: {message}", file.display())]
    File {
        /// The file.
        file: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A line of a journal before its last that does not parse or does not belong to the suite.
    #[error("{}: line {line}: {message}", file.display())]
    Line {
        /// The file.
        file: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A file or folder that cannot be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A scenario of the suite.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// Folders that are not shards of one sweep, or a folder to resume whose sweep is not the one
    /// its command line makes now.
    #[error("{0}")]
    Mismatch(String),
    /// A `--shard` that is not `i/n` with 0 ≤ i < n.
    #[error("shard `{shard}`: {message}")]
    Shard {
        /// As given.
        shard: String,
        /// What is wrong.
        message: String,
    },
    /// The worker threads could not be started.
    #[error("cannot start the sweep's worker threads: {0}")]
    Threads(#[from] rayon::ThreadPoolBuildError),
}

impl SweepError {
    /// An [`SweepError::Io`] at `path`.
    pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> SweepError {
        let path = path.into();
        move |source| SweepError::Io { path, source }
    }
}
