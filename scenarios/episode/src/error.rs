//! The crate's error: why an episode could not be set up or run. An episode records it as its
//! `error` outcome's detail (the sweep goes on); the texts of the lower crates' errors are kept.

use std::path::PathBuf;

/// Why an episode could not be set up or went wrong inside (not a verdict: a planner that gives
/// no plan or a skill that fails are outcomes, judged and recorded).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EpisodeError {
    /// The scenario file, or building its scene.
    #[error(transparent)]
    Scenario(#[from] stovsg_scenario::ScenarioError),
    /// A link, clock or compute model.
    #[error(transparent)]
    Latency(#[from] stovsg_latency::LatencyError),
    /// The simulator: its renderer, sensor or recording.
    #[error(transparent)]
    Sim(#[from] stovsg_sim::SimError),
    /// The robot in the scene (its URDF, its model).
    #[error(transparent)]
    Model(#[from] stovsg_robot::ModelError),
    /// The episode's ROS 2 bag or Rerun recording.
    #[error(transparent)]
    Formats(#[from] stovsg_formats::FormatsError),
    /// The LVLM client (planner or detector) could not be made or asked.
    #[error(transparent)]
    Lvlm(#[from] stovsg_planner::LvlmError),
    /// The planner could not plan.
    #[error(transparent)]
    Planner(#[from] stovsg_planner::PlannerError),
    /// The text encoder, scoring a plan.
    #[error(transparent)]
    Encode(#[from] stovsg_perception::features::EncodeError),
    /// A frame failed to render, be perceived, or be written (`what` says which: `frame `, `bag
    /// frame `, `recording frame `).
    #[error("{what}{frame}: {source}")]
    Frame {
        /// Which step of the frame.
        what: &'static str,
        /// The frame's index.
        frame: u64,
        /// Why.
        source: Box<EpisodeError>,
    },
    /// Perception of a frame.
    #[error(transparent)]
    Pipeline(#[from] stovsg_perception::pipeline::PipelineError),
    /// A file of the episode's recording.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The scene has no robot.
    #[error("the scene has no robot")]
    NoRobot,
    /// The scenario names an object the built world lacks.
    #[error("no instance `{0}`")]
    NoInstance(String),
    /// The camera's renderer is gone.
    #[error("no renderer")]
    NoRenderer,
    /// `lvlm-raw` asked for a planner over the scene graph.
    #[error("`lvlm-raw` plans without a scene graph: see `plan_raw`")]
    RawPlanner,
    /// A plan made without a scene graph: nothing to execute.
    #[error(
        "a plan made without a scene graph names objects, not tracks: nothing to execute (scored by plan similarity)"
    )]
    NotExecutable,
    /// A planner name that is none of the known ones.
    #[error("unknown planner `{0}` (grounded, naive, subgraph, lvlm or lvlm-raw)")]
    UnknownPlanner(String),
    /// A detector name that is none of the known ones.
    #[error("unknown detector `{0}` (gt or lvlm)")]
    UnknownDetector(String),
}

impl EpisodeError {
    /// This error as frame `frame`'s (`what`: `frame `, `bag frame `, `recording frame `).
    pub(crate) fn at_frame(self, what: &'static str, frame: u64) -> EpisodeError {
        EpisodeError::Frame {
            what,
            frame,
            source: Box::new(self),
        }
    }
}
