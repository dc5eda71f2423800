//! What an episode measured: the per-episode record written as one JSON line, and its parts.
//!
//! A trial succeeds, as in the ST-OVSG paper, when the right target was chosen and its grounded
//! 3D parameters were accurate enough to execute; here it must also have been executed: the
//! intended object ends at the destination, and nothing else was put there.

use serde::{Deserialize, Serialize};

use crate::link::LatencyModel;
use crate::scenario::Anchors;

/// Why an episode failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureCause {
    /// The planner gave no valid plan (nothing matched, no frame, invalid plan).
    NoPlan,
    /// The gripper closed on another object than the intended one.
    WrongTarget,
    /// The fingers closed on nothing.
    GraspMissed,
    /// The object fell out on the way.
    Dropped,
    /// A skill could not run (IK, reach, width).
    SkillFailed,
    /// Executed, but the object is not at the destination.
    MissedDestination,
    /// Another object ended up at the destination.
    Disturbed,
    /// Right target and placement, but the grounded centroid or size was off by more than the
    /// tolerance.
    GroundingInaccurate,
    /// The episode ran past its timeout.
    Timeout,
    /// The episode could not be set up or crashed (recorded; the sweep goes on).
    Error,
}

impl FailureCause {
    /// Every cause, in report order.
    pub const ALL: [FailureCause; 10] = [
        FailureCause::NoPlan,
        FailureCause::WrongTarget,
        FailureCause::GraspMissed,
        FailureCause::Dropped,
        FailureCause::SkillFailed,
        FailureCause::MissedDestination,
        FailureCause::Disturbed,
        FailureCause::GroundingInaccurate,
        FailureCause::Timeout,
        FailureCause::Error,
    ];

    /// The snake-case name.
    pub fn name(self) -> &'static str {
        match self {
            FailureCause::NoPlan => "no_plan",
            FailureCause::WrongTarget => "wrong_target",
            FailureCause::GraspMissed => "grasp_missed",
            FailureCause::Dropped => "dropped",
            FailureCause::SkillFailed => "skill_failed",
            FailureCause::MissedDestination => "missed_destination",
            FailureCause::Disturbed => "disturbed",
            FailureCause::GroundingInaccurate => "grounding_inaccurate",
            FailureCause::Timeout => "timeout",
            FailureCause::Error => "error",
        }
    }
}

/// Simulated times of an episode (s).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Timings {
    /// τ_u.
    pub issued_at: f64,
    /// Capture time of the frame the operator was looking at when issuing (none: no frame yet).
    pub seen_capture: Option<f64>,
    /// When the command reached the robot.
    pub arrived_at: f64,
    /// Execution start (the plan was made at arrival).
    pub execution_start: Option<f64>,
    /// Execution end.
    pub execution_end: Option<f64>,
    /// End of the episode (after settling).
    pub end: f64,
}

/// Graph accuracies of the episode (the perception issue's evaluation).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GraphScores {
    /// Frames processed.
    pub frames: usize,
    /// Node accuracy.
    pub node_accuracy: f64,
    /// Spatial-edge accuracy.
    pub spatial_accuracy: f64,
    /// Temporal-edge accuracy.
    pub temporal_accuracy: f64,
    /// Identity switches.
    pub id_switches: usize,
}

/// The metrics of one episode.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMetrics {
    /// Trial success: right target, accurate grounding, executed.
    pub success: bool,
    /// The body the gripper grasped is the intended one.
    pub target_correct: bool,
    /// Planned centroid and size within the tolerances.
    pub grounding_accurate: bool,
    /// The intended object ended at the destination, nothing else there.
    pub execution_success: bool,
    /// Why not, when it failed.
    pub failure: Option<FailureCause>,
    /// Details of the failure.
    pub failure_detail: Option<String>,
    /// Intended target (instance name).
    pub intended: String,
    /// What was grasped (instance name).
    pub grasped: Option<String>,
    /// Planned pick centroid vs the intended object's true centre at execution start (m).
    pub grounding_error: Option<f64>,
    /// Largest per-axis error of the planned size vs the true size (m).
    pub size_error: Option<f64>,
    /// The intended object's true centre and size at execution start (m).
    pub true_box: Option<[[f32; 3]; 2]>,
    /// Horizontal distance of the intended object's final centre from the destination's (m).
    pub placement_error: Option<f64>,
    /// Track the plan picked, and the phrase grounding notes.
    pub plan: Option<serde_json::Value>,
    /// The paper's plan similarity (in [−1, 1]) of the plan to the operator's intended one
    /// ("pick up the <target> / place it <relation> the <destination>"), with the episode's text
    /// encoder. Sentences name classes, so it cannot tell which of two oranges was picked.
    #[serde(default)]
    pub plan_similarity: Option<f64>,
    /// Simulated timings.
    pub timings: Timings,
    /// Graph accuracies.
    pub graph: GraphScores,
}

/// The configuration an episode ran with (enough to run it again).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeConfig {
    /// Scenario name.
    pub scenario: String,
    /// Where it came from (file or generator).
    pub source: String,
    /// Family.
    pub family: String,
    /// Planner name.
    pub planner: String,
    /// The latency axis value of the sweep (one-way, s): the mean downlink delay.
    pub latency: f64,
    /// Downlink model.
    pub downlink: LatencyModel,
    /// Uplink model.
    pub uplink: LatencyModel,
    /// Episode seed.
    pub seed: u64,
    /// The instruction.
    pub instruction: String,
    /// The anchors the events were placed by.
    pub anchors: Anchors,
    /// Camera rate (Hz).
    pub camera_rate: f32,
    /// Sensor noise on.
    pub sensor_noise: bool,
    /// Detector noise on.
    pub detector_noise: bool,
    /// Encoder of text features (f_txt and the planners' text comparisons).
    pub text_encoder: String,
    /// Encoder of image features (f_img).
    #[serde(default)]
    pub visual_encoder: String,
}

/// One JSON line of a sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// Index in the sweep.
    pub index: usize,
    /// Configuration.
    pub config: EpisodeConfig,
    /// Metrics.
    pub metrics: EpisodeMetrics,
}

/// Wall-clock seconds an episode spent per part (not part of the record: it differs run to run).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Profile {
    /// Whole episode.
    pub total: f64,
    /// Physics (arm controller and world steps).
    pub physics: f64,
    /// Rendering and the sensor model.
    pub rendering: f64,
    /// ST-OVSG (detector, lifting, features, association, relations) and its evaluation.
    pub perception: f64,
    /// Planning.
    pub planning: f64,
    /// Simulated seconds.
    pub sim_time: f64,
}

impl Profile {
    /// Adds another profile.
    pub fn add(&mut self, o: &Profile) {
        self.total += o.total;
        self.physics += o.physics;
        self.rendering += o.rendering;
        self.perception += o.perception;
        self.planning += o.planning;
        self.sim_time += o.sim_time;
    }
}
