//! The crate's error: a latency, clock or compute model that cannot be used.

/// Why a link, clock or compute model is not usable. Every variant names the field (or the
/// file and line) at fault.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum LatencyError {
    /// A delay, jitter, probability, offset or time out of range.
    #[error("{field}: {message}")]
    Invalid {
        /// The field, dotted from the table that holds it (`compute.detector.seconds`).
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A trace file could not be read.
    #[error("{file}: line {line}: {message}")]
    Trace {
        /// The file.
        file: String,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
}

impl LatencyError {
    /// An [`LatencyError::Invalid`] for `field`.
    pub(crate) fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        LatencyError::Invalid {
            field: field.into(),
            message: message.into(),
        }
    }

    /// The same error with its field put under `table` (`seconds` → `compute.detector.seconds`).
    pub(crate) fn within(self, table: &str) -> Self {
        match self {
            LatencyError::Invalid { field, message } => LatencyError::Invalid {
                field: format!("{table}.{field}"),
                message,
            },
            other => other,
        }
    }
}
