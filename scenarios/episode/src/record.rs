//! What an episode measured: the per-episode record written as one JSON line, and its parts.
//!
//! A trial succeeds, as in the ST-OVSG paper, when the right target was chosen and its grounded
//! 3D parameters were accurate enough to execute; here it must also have been executed: the
//! intended object was held, ends at the destination, and no other body was moved or lost. Or,
//! where the scenario expects it, the planner abstained. Each stage (grounding, grasp, placement,
//! collateral) has its own verdict, so a failure is attributed to the stage that caused it.

use serde::{Deserialize, Serialize};

use stovsg_latency::LatencyModel;
use stovsg_scenario::{Anchors, Expect};

/// How an episode ended: exactly one outcome per episode.
///
/// Precedence (the first that applies, in this order, is the outcome; the later stages are still
/// recorded in the stage fields):
/// 1. `error` — the episode could not be set up or crashed;
/// 2. `abstained_correctly` / `abstained_wrongly` — the planner abstained where the scenario
///    expects abstention (for the reason it names, when it names one) / action (or for another
///    reason);
/// 3. `no_plan` — the planner gave neither a valid plan nor an abstention;
/// 4. `wrong_target` — the planned track belongs to another instance than the intended one (or
///    the planner acted where the scenario expects abstention);
/// 5. `grounding_inaccurate` — right track, but the planned centroid or size is off by more than
///    the tolerances;
/// 6. `skill_failed` — a skill could not run (IK, reach, width, the arm's own checks);
/// 7. `timeout` — execution ran past the scenario's timeout;
/// 8. `grasp_missed` — the intended object was never held (lifted clear of the table with both
///    fingers on it for a sustained interval), or another object was;
/// 9. `dropped` — it was held and fell out on the way;
/// 10. `object_lost` — a body (the target or another) fell off the table during execution;
/// 11. `missed_destination` — the target is not at the destination in the stated relation;
/// 12. `collateral_damage` — another body moved more than the collateral tolerance;
/// 13. `success` — none of the above.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Crashed or could not be set up (recorded; the sweep goes on).
    #[default]
    Error,
    /// Abstained where the scenario expects abstention.
    AbstainedCorrectly,
    /// Abstained where the scenario expects action, or for another reason than it names.
    AbstainedWrongly,
    /// No valid plan and no abstention.
    NoPlan,
    /// Grounded on another instance (or acted where abstention was expected).
    WrongTarget,
    /// Right instance, planned centroid or size beyond the tolerances.
    GroundingInaccurate,
    /// A skill could not run.
    SkillFailed,
    /// Past the timeout.
    Timeout,
    /// The intended object was never held.
    GraspMissed,
    /// Held, then lost on the way.
    Dropped,
    /// A body fell off the table.
    ObjectLost,
    /// Not at the destination.
    MissedDestination,
    /// Another body was moved.
    CollateralDamage,
    /// Everything right.
    Success,
}

impl Outcome {
    /// Every outcome, in precedence order.
    pub const ALL: [Outcome; 14] = [
        Outcome::Error,
        Outcome::AbstainedCorrectly,
        Outcome::AbstainedWrongly,
        Outcome::NoPlan,
        Outcome::WrongTarget,
        Outcome::GroundingInaccurate,
        Outcome::SkillFailed,
        Outcome::Timeout,
        Outcome::GraspMissed,
        Outcome::Dropped,
        Outcome::ObjectLost,
        Outcome::MissedDestination,
        Outcome::CollateralDamage,
        Outcome::Success,
    ];

    /// The snake-case name.
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Error => "error",
            Outcome::AbstainedCorrectly => "abstained_correctly",
            Outcome::AbstainedWrongly => "abstained_wrongly",
            Outcome::NoPlan => "no_plan",
            Outcome::WrongTarget => "wrong_target",
            Outcome::GroundingInaccurate => "grounding_inaccurate",
            Outcome::SkillFailed => "skill_failed",
            Outcome::Timeout => "timeout",
            Outcome::GraspMissed => "grasp_missed",
            Outcome::Dropped => "dropped",
            Outcome::ObjectLost => "object_lost",
            Outcome::MissedDestination => "missed_destination",
            Outcome::CollateralDamage => "collateral_damage",
            Outcome::Success => "success",
        }
    }

    /// Whether the episode counts as a success: it did what the scenario expects.
    pub fn is_success(self) -> bool {
        matches!(self, Outcome::Success | Outcome::AbstainedCorrectly)
    }
}

/// Frames the detector failed on.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DetectorFailures {
    /// How many.
    pub frames: usize,
    /// The first few: (frame, why).
    pub first: Vec<(u64, String)>,
}

impl DetectorFailures {
    /// Failures kept in full.
    pub const KEPT: usize = 5;

    /// Whether there were none.
    pub fn is_empty(&self) -> bool {
        self.frames == 0
    }

    /// Adds one.
    pub fn add(&mut self, frame: u64, why: String) {
        self.frames += 1;
        if self.first.len() < Self::KEPT {
            self.first.push((frame, why));
        }
    }
}

/// Times of one component over an episode (s).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ComponentTimes {
    /// Runs.
    pub runs: usize,
    /// Mean time per run (s).
    pub mean: f64,
    /// Longest run (s).
    pub max: f64,
}

impl ComponentTimes {
    /// Adds one run.
    pub fn add(&mut self, t: f64) {
        self.mean = (self.mean * self.runs as f64 + t) / (self.runs + 1) as f64;
        self.runs += 1;
        self.max = self.max.max(t);
    }
}

/// The compute latency an episode had (simulated seconds; see `scenarios::compute`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ComputeRecord {
    /// Detection per processed frame.
    pub detector: ComponentTimes,
    /// Graph update per processed frame.
    pub graph: ComponentTimes,
    /// The planner's time.
    pub planner: f64,
    /// Frames dropped while the detector was busy.
    pub dropped: usize,
}

/// The clocks of an episode and the robot's estimates at the command's arrival (see
/// `scenarios::clock`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ClockRecord {
    /// The true offset (operator minus robot clock) at τ_u (s).
    pub offset: f64,
    /// The robot's estimate of it at arrival (s).
    pub offset_estimate: Option<f64>,
    /// τ_u on the operator's clock, as the command carries it (s).
    pub issued_operator: f64,
    /// τ̂_u: the issue time the planner was given, on the robot's clock (s).
    pub issued_estimate: Option<f64>,
    /// The true latency of the frame the planner aligned to (s).
    pub seen_latency: Option<f64>,
    /// Its latency tag, as estimated (s).
    pub seen_latency_estimate: Option<f64>,
    /// Tag minus truth (s).
    pub latency_error: Option<f64>,
}

/// Whether the task subgraph built for the command (the one the `subgraph` and `lvlm` planners
/// are given; built in every episode, whatever the planner) holds the intended objects: a node
/// whose track is, by its detections' ground truth, the intended instance.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SubgraphRecall {
    /// Nodes in the subgraph.
    pub nodes: usize,
    /// The intended target is among them; `None` when the operator's scene at τ_u holds no track
    /// of it (nothing to recall, as when it was removed before the command).
    pub target: Option<bool>,
    /// The intended destination is among them; `None` without a destination or a track of it in
    /// the operator's scene.
    pub destination: Option<bool>,
    /// Why no subgraph was built, when none was.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// The grounding stage: which true instance the planned track is, against the intended one.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GroundingStage {
    /// The track the plan picks.
    pub track: Option<u64>,
    /// The true instance owning that track at execution start (its latest observation then).
    pub instance: Option<String>,
    /// Whether it is the intended instance (false when acting where abstention is expected;
    /// none when nothing was planned or the detector gives no ground-truth ids).
    pub correct: Option<bool>,
    /// Planned pick centroid vs the intended object's true centre at execution start (m).
    pub error_m: Option<f64>,
    /// Largest per-axis error of the planned size vs the intended object's true size (m).
    pub size_error_m: Option<f64>,
}

/// What the arm left when the episode ended.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "state", rename_all = "snake_case")]
pub enum EndState {
    /// Nothing in the gripper (the plan ran, or stopped with nothing held).
    #[default]
    Idle,
    /// A body still lifted between the fingers: a skill failed with it held, and it could not
    /// be set back down.
    Holding {
        /// The body held.
        instance: String,
        /// Its centre (m, world frame).
        position: [f64; 3],
    },
    /// A skill failed with the object held, and it was set back down where it was picked.
    Returned {
        /// The body set back.
        instance: String,
        /// How far its centre ended from where it was when the plan started (m).
        error_m: f64,
    },
}

impl EndState {
    /// What the outcome detail adds about it (nothing when idle).
    pub fn note(&self) -> Option<String> {
        match self {
            EndState::Idle => None,
            EndState::Holding { instance, position } => Some(format!(
                "`{instance}` left held in the gripper at ({:.3}, {:.3}, {:.3})",
                position[0], position[1], position[2]
            )),
            EndState::Returned { instance, error_m } => Some(format!(
                "`{instance}` set back down where it was picked ({error_m:.3} m from its place)"
            )),
        }
    }
}

/// The grasp stage.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GraspStage {
    /// Whether a body was held: lifted clear of the table by the gripper, both fingers in contact,
    /// for a sustained interval ([`HOLD_TIME`]).
    pub held: bool,
    /// The body held first.
    pub instance: Option<String>,
}

/// How long (s) a body must stay lifted clear of the table between both fingers to count as held.
pub(crate) const HOLD_TIME: f64 = 0.3;
/// Height (m) of a body's bottom above the table top for it to count as lifted.
pub(crate) const LIFT_CLEARANCE: f32 = 0.01;

/// The placement stage.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlacementStage {
    /// Horizontal distance of the intended object's final centre from the destination's (m).
    pub error_m: Option<f64>,
    /// Whether it ended at the destination in the stated relation (none without a destination or
    /// when nothing was executed).
    pub ok: Option<bool>,
    /// Where it is instead, when it is not there.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detail: Option<String>,
}

/// A body other than the target that the episode moved or lost.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Collateral {
    /// Instance name.
    pub name: String,
    /// How far its centre moved during execution and settling (m).
    pub displacement_m: f64,
    /// Whether it fell off the table.
    pub lost: bool,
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
    /// Capture time of the newest frame the operator had really seen at τ_u (by the link's true
    /// delays, every rendered frame, processed or not); `seen_capture` − this is how far the
    /// planner's alignment is off.
    #[serde(default)]
    pub operator_capture: Option<f64>,
    /// Capture time of the newest frame graph the planner had at the command's arrival.
    #[serde(default)]
    pub newest_capture: Option<f64>,
    /// When the plan existed: the arrival plus the planner's compute time.
    #[serde(default)]
    pub plan_ready: Option<f64>,
    /// Execution start (when the plan existed).
    pub execution_start: Option<f64>,
    /// Execution end.
    pub execution_end: Option<f64>,
    /// End of the episode (after settling).
    pub end: f64,
}

/// Graph accuracies of the episode (`stovsg_perception::eval`); `None` where there was nothing
/// to score.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GraphScores {
    /// Frames processed.
    pub frames: usize,
    /// Node accuracy.
    pub node_accuracy: Option<f64>,
    /// Share of the visible objects with a correct track.
    pub object_recall: Option<f64>,
    /// Spatial-edge accuracy.
    pub spatial_accuracy: Option<f64>,
    /// Temporal-edge accuracy.
    pub temporal_accuracy: Option<f64>,
    /// Identity switches.
    pub id_switches: usize,
}

/// The metrics of one episode: the outcome, and a verdict per stage.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMetrics {
    /// `outcome` is `success` or `abstained_correctly`.
    pub success: bool,
    /// How it ended (see [`Outcome`] for the precedence).
    pub outcome: Outcome,
    /// Details of the outcome.
    pub outcome_detail: Option<String>,
    /// What the scenario expects.
    pub expect: Expect,
    /// What the arm left at the end: idle, holding a body, or a body set back where it was
    /// picked after a failed place.
    #[serde(default)]
    pub end_state: EndState,
    /// The reason an expected abstention must give, when the scenario names one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub expect_reason: Option<stovsg_planner::AbstainReason>,
    /// Intended target (instance name).
    pub intended: String,
    /// The planner's abstention, when it abstained.
    pub abstained: Option<stovsg_planner::Abstention>,
    /// Grounding stage.
    pub grounding: GroundingStage,
    /// Grasp stage.
    pub grasp: GraspStage,
    /// Placement stage.
    pub placement: PlacementStage,
    /// Every other body moved more than the collateral tolerance, or lost.
    pub collateral: Vec<Collateral>,
    /// The intended object's true centre and size at execution start (m).
    pub true_box: Option<[[f32; 3]; 2]>,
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
    /// What the task subgraph for the command holds.
    #[serde(default)]
    pub subgraph: SubgraphRecall,
    /// Compute latency.
    #[serde(default)]
    pub compute: ComputeRecord,
    /// Frames the detector failed on (the episode went on without their graphs).
    #[serde(default, skip_serializing_if = "DetectorFailures::is_empty")]
    pub detector_failures: DetectorFailures,
    /// Clocks and their estimates.
    #[serde(default)]
    pub clock: ClockRecord,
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
    /// The scenario's tags (what it exercises).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tags: Vec<String>,
    /// The detector (`ground-truth` or `lvlm-desc:<model>`).
    #[serde(default = "gt_detector")]
    pub detector: String,
    /// Compute latency (absent: free).
    #[serde(default, skip_serializing_if = "stovsg_latency::ComputeSpec::is_free")]
    pub compute: stovsg_latency::ComputeSpec,
    /// Clocks (absent: the defaults, agreeing clocks estimated by NTP probes).
    #[serde(default, skip_serializing_if = "stovsg_latency::ClockSpec::is_default")]
    pub clocks: stovsg_latency::ClockSpec,
    /// What sets this episode apart on a compute or clock axis, in words (absent: neither);
    /// summaries group it apart from its family and the gate leaves it out.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axis: Option<String>,
}

fn gt_detector() -> String {
    "ground-truth".into()
}

impl EpisodeConfig {
    /// The group a summary puts it in: its family, and its axis if it has one.
    pub fn group(&self) -> String {
        match &self.axis {
            Some(a) => format!("{} @ {a}", self.family),
            None => self.family.clone(),
        }
    }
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
    /// Of `rendering`: the renderer (colour, depth, ids, read back).
    #[serde(default)]
    pub render: f64,
    /// Of `rendering`: the sensor model.
    #[serde(default)]
    pub noise: f64,
    /// Of `perception`: the pipeline's stages (the rest is the graph's evaluation).
    #[serde(default)]
    pub stages: stovsg_perception::pipeline::StageTimes,
    /// How the renderer drew the frames: in full, redrawing its static background, or over it.
    #[serde(default)]
    pub frames: stovsg_sim::CompositeStats,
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
        self.render += o.render;
        self.noise += o.noise;
        self.stages.add(&o.stages);
        self.frames.add(&o.frames);
    }
}

/// Why execution stopped before the plan's end, as the skill executor and the loop saw it.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum ExecStop {
    /// A skill could not run.
    Skill(String),
    /// Past the timeout.
    Timeout(String),
    /// The fingers closed on nothing.
    GraspMissed(String),
    /// The held object fell out.
    Dropped(String),
    /// The skills' collision checks refused a move (`cannot reach without collision`).
    CannotReach {
        /// The executor's sentence.
        detail: String,
        /// Whether the arm had moved for the plan before (otherwise the refusal is an
        /// abstention: nothing was done).
        moved: bool,
    },
}

/// What the planner did, for [`decide`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Planned<'a> {
    /// It abstained (the abstention is in the metrics).
    Abstained,
    /// It gave no plan, for this reason.
    Failed(&'a str),
    /// The plan ran; `stop` says why it ended early, if it did.
    Acted {
        /// Why execution stopped early.
        stop: Option<&'a ExecStop>,
        /// Whether the intended object fell off the table.
        target_lost: bool,
    },
}

/// The outcome of an episode from its stage verdicts, by the precedence of [`Outcome`]
/// (`error` is decided by the caller, which has the crash). `grounding_tol` and `size_tol` are the
/// scenario's tolerances (m).
pub(crate) fn decide(
    m: &EpisodeMetrics,
    planned: Planned,
    grounding_tol: f64,
    size_tol: f64,
) -> (Outcome, String) {
    let (stop, target_lost) = match planned {
        Planned::Abstained => {
            let why = m
                .abstained
                .as_ref()
                .map(|a| format!("{}: {}", a.reason.name(), a.detail))
                .unwrap_or_default();
            let given = m.abstained.as_ref().map(|a| a.reason);
            return match m.expect {
                Expect::Abstain => match m.expect_reason {
                    Some(r) if given != Some(r) => (
                        Outcome::AbstainedWrongly,
                        format!(
                            "abstained for another reason than the scenario's `{}` ({why})",
                            r.name()
                        ),
                    ),
                    _ => (Outcome::AbstainedCorrectly, why),
                },
                Expect::Act => (
                    Outcome::AbstainedWrongly,
                    format!("abstained where the scenario expects action ({why})"),
                ),
            };
        }
        Planned::Failed(why) => return (Outcome::NoPlan, why.to_string()),
        Planned::Acted { stop, target_lost } => (stop, target_lost),
    };
    let g = &m.grounding;
    let planned_on = format!(
        "track {} (`{}`)",
        g.track.map_or("?".into(), |t| t.to_string()),
        g.instance.as_deref().unwrap_or("no instance")
    );
    if m.expect == Expect::Abstain {
        return (
            Outcome::WrongTarget,
            format!("acted on {planned_on} where the scenario expects abstention"),
        );
    }
    if g.correct == Some(false) {
        return (
            Outcome::WrongTarget,
            format!("planned {planned_on}, meant `{}`", m.intended),
        );
    }
    // Off when unknown or beyond the tolerance (NaN counts as off).
    let off = |e: Option<f64>, tol: f64| e.is_none_or(|e| e.is_nan() || e > tol);
    if off(g.error_m, grounding_tol) || off(g.size_error_m, size_tol) {
        return (
            Outcome::GroundingInaccurate,
            format!(
                "centroid error {} m (tolerance {grounding_tol}), size error {} m (tolerance {size_tol})",
                g.error_m.map_or("?".into(), |e| format!("{e:.3}")),
                g.size_error_m.map_or("?".into(), |e| format!("{e:.3}")),
            ),
        );
    }
    match stop {
        Some(ExecStop::Skill(d)) => return (Outcome::SkillFailed, d.clone()),
        Some(ExecStop::CannotReach { detail, .. }) => {
            return (Outcome::SkillFailed, detail.clone());
        }
        Some(ExecStop::Timeout(d)) => return (Outcome::Timeout, d.clone()),
        Some(ExecStop::GraspMissed(d)) => return (Outcome::GraspMissed, d.clone()),
        _ => {}
    }
    if !m.grasp.held {
        return (
            Outcome::GraspMissed,
            "nothing was ever lifted clear of the table between both fingers".into(),
        );
    }
    if m.grasp.instance.as_deref() != Some(m.intended.as_str()) {
        return (
            Outcome::GraspMissed,
            format!(
                "held `{}`, not the target `{}`",
                m.grasp.instance.as_deref().unwrap_or("?"),
                m.intended
            ),
        );
    }
    if let Some(ExecStop::Dropped(d)) = stop {
        return (Outcome::Dropped, d.clone());
    }
    let lost: Vec<&str> = m
        .collateral
        .iter()
        .filter(|c| c.lost)
        .map(|c| c.name.as_str())
        .collect();
    if target_lost || !lost.is_empty() {
        let mut names = lost;
        if target_lost {
            names.insert(0, m.intended.as_str());
        }
        return (
            Outcome::ObjectLost,
            format!("fell off the table: {}", names.join(", ")),
        );
    }
    if m.placement.ok == Some(false) {
        return (
            Outcome::MissedDestination,
            m.placement
                .detail
                .clone()
                .unwrap_or_else(|| "the target is not at the destination".into()),
        );
    }
    if !m.collateral.is_empty() {
        let moved: Vec<String> = m
            .collateral
            .iter()
            .map(|c| format!("`{}` moved {:.3} m", c.name, c.displacement_m))
            .collect();
        return (Outcome::CollateralDamage, moved.join(", "));
    }
    (Outcome::Success, String::new())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An episode where every stage went right.
    fn good() -> EpisodeMetrics {
        EpisodeMetrics {
            intended: "mug".into(),
            grounding: GroundingStage {
                track: Some(3),
                instance: Some("mug".into()),
                correct: Some(true),
                error_m: Some(0.01),
                size_error_m: Some(0.01),
            },
            grasp: GraspStage {
                held: true,
                instance: Some("mug".into()),
            },
            placement: PlacementStage {
                error_m: Some(0.02),
                ok: Some(true),
                detail: None,
            },
            ..Default::default()
        }
    }

    fn acted(stop: Option<&ExecStop>) -> Planned<'_> {
        Planned::Acted {
            stop,
            target_lost: false,
        }
    }

    fn outcome(m: &EpisodeMetrics, p: Planned) -> Outcome {
        decide(m, p, 0.03, 0.04).0
    }

    #[test]
    fn each_stage_gives_its_outcome_in_precedence_order() {
        let m = good();
        assert_eq!(outcome(&m, acted(None)), Outcome::Success);
        // Collateral, then placement, then lost bodies, each overriding the one before.
        let mut m = good();
        m.collateral.push(Collateral {
            name: "bowl".into(),
            displacement_m: 0.096,
            lost: false,
        });
        assert_eq!(outcome(&m, acted(None)), Outcome::CollateralDamage);
        m.placement.ok = Some(false);
        assert_eq!(outcome(&m, acted(None)), Outcome::MissedDestination);
        m.collateral[0].lost = true;
        assert_eq!(outcome(&m, acted(None)), Outcome::ObjectLost);
        let mut m = good();
        let lost = Planned::Acted {
            stop: None,
            target_lost: true,
        };
        assert_eq!(outcome(&m, lost), Outcome::ObjectLost);
        // The grasp: dropped, never held, or another body held.
        let dropped = ExecStop::Dropped("fell".into());
        assert_eq!(outcome(&m, acted(Some(&dropped))), Outcome::Dropped);
        m.grasp.instance = Some("blue_mug".into());
        assert_eq!(outcome(&m, acted(None)), Outcome::GraspMissed);
        m.grasp = GraspStage::default();
        assert_eq!(outcome(&m, acted(Some(&dropped))), Outcome::GraspMissed);
        // Skills and time before the grasp.
        let t = ExecStop::Timeout("late".into());
        assert_eq!(outcome(&m, acted(Some(&t))), Outcome::Timeout);
        let s = ExecStop::Skill("no IK".into());
        assert_eq!(outcome(&m, acted(Some(&s))), Outcome::SkillFailed);
        // Grounding before everything that follows it.
        m.grounding.error_m = Some(0.05);
        assert_eq!(outcome(&m, acted(Some(&s))), Outcome::GroundingInaccurate);
        m.grounding.error_m = None;
        assert_eq!(outcome(&m, acted(None)), Outcome::GroundingInaccurate);
        m.grounding.correct = Some(false);
        assert_eq!(outcome(&m, acted(None)), Outcome::WrongTarget);
        // Planning.
        assert_eq!(outcome(&m, Planned::Failed("bad JSON")), Outcome::NoPlan);
    }

    #[test]
    fn the_end_state_says_what_was_left() {
        assert_eq!(EndState::Idle.note(), None);
        let held = EndState::Holding {
            instance: "apple".into(),
            position: [0.4, 0.1, 0.25],
        };
        assert_eq!(
            held.note().as_deref(),
            Some("`apple` left held in the gripper at (0.400, 0.100, 0.250)")
        );
        let back = EndState::Returned {
            instance: "apple".into(),
            error_m: 0.004,
        };
        assert!(
            back.note()
                .unwrap()
                .contains("set back down where it was picked (0.004 m")
        );
        let json = serde_json::to_value(&back).unwrap();
        assert_eq!(json["state"], "returned");
        assert_eq!(
            serde_json::to_value(EndState::Idle).unwrap()["state"],
            "idle"
        );
    }

    #[test]
    fn abstention_is_right_only_where_expected_and_acting_there_is_wrong() {
        let mut m = good();
        m.abstained = Some(stovsg_planner::Abstention {
            reason: stovsg_planner::AbstainReason::NotFound,
            detail: "gone".into(),
        });
        assert_eq!(outcome(&m, Planned::Abstained), Outcome::AbstainedWrongly);
        m.expect = Expect::Abstain;
        let (o, why) = decide(&m, Planned::Abstained, 0.03, 0.04);
        assert_eq!(
            (o, why.as_str()),
            (Outcome::AbstainedCorrectly, "not_found: gone")
        );
        assert!(o.is_success() && Outcome::Success.is_success());
        // For another reason than the one the scenario names: wrong.
        m.expect_reason = Some(stovsg_planner::AbstainReason::Ambiguous);
        let (o, why) = decide(&m, Planned::Abstained, 0.03, 0.04);
        assert_eq!(o, Outcome::AbstainedWrongly);
        assert!(
            why.contains("`ambiguous`") && why.contains("not_found: gone"),
            "{why}"
        );
        m.expect_reason = Some(stovsg_planner::AbstainReason::NotFound);
        assert_eq!(outcome(&m, Planned::Abstained), Outcome::AbstainedCorrectly);
        // Acting where abstention is expected fails, however well it went.
        m.abstained = None;
        assert_eq!(outcome(&m, acted(None)), Outcome::WrongTarget);
        assert!(Outcome::ALL.iter().filter(|o| o.is_success()).count() == 2);
    }
}
