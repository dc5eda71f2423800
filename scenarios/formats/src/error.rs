//! The crate's error.

/// Why a bag, a recording folder, a Rerun recording, a plot or a scene graph could not be read or
/// written. Names the file, and for bags the topic, message index (0-based, per topic, in file
/// order) and field where one is at fault.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FormatsError {
    /// The file cannot be read or written.
    #[error("{file}: {source}")]
    Io {
        /// The file.
        file: String,
        /// Why.
        source: std::io::Error,
    },
    /// The MCAP container is malformed or truncated.
    #[error("{file}: {message}")]
    Container {
        /// The file.
        file: String,
        /// What is wrong, and after which message.
        message: String,
    },
    /// A topic the reader needs is missing or has the wrong type.
    #[error("{file}: topic {topic}: {message}")]
    Topic {
        /// The file.
        file: String,
        /// The topic.
        topic: String,
        /// What is wrong.
        message: String,
    },
    /// One message is malformed.
    #[error("{file}: topic {topic}, message {index}: {field}: {message}")]
    Message {
        /// The file.
        file: String,
        /// The topic.
        topic: String,
        /// The message's index on its topic.
        index: usize,
        /// The field at fault (`cdr` when the bytes do not decode).
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A Rerun recording could not be written.
    #[error("Rerun recording {path}: {message}")]
    Rerun {
        /// The file.
        path: String,
        /// Why.
        message: String,
    },
    /// An SVG plot could not be rasterised.
    #[error("SVG to PNG: {0}")]
    Svg(String),
    /// The scene, the renderer, a recording folder or its frames.
    #[error(transparent)]
    Sim(#[from] stovsg_sim::SimError),
    /// A recording folder or one of its frames.
    #[error(transparent)]
    Recording(#[from] stovsg_core::recording::RecordingError),
    /// The scene's robot.
    #[error(transparent)]
    Model(#[from] stovsg_robot::ModelError),
    /// Perception of a recorded frame.
    #[error(transparent)]
    Pipeline(#[from] stovsg_perception::pipeline::PipelineError),
    /// The LVLM detector or the task subgraph.
    #[error(transparent)]
    Lvlm(#[from] stovsg_planner::LvlmError),
    /// The task subgraph of a command.
    #[error(transparent)]
    Subgraph(#[from] stovsg_perception::subgraph::SubgraphError),
    /// A file that is not what it should be (a graph, a truth file, a recording's manifest).
    #[error("{}: {message}", file.display())]
    File {
        /// The file.
        file: std::path::PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A recording with nothing to score or query.
    #[error("{0}")]
    Empty(String),
}
