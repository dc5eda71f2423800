//! Scenario files: a scene, a timeline of scripted events, the operator and the link.
//!
//! A scenario is TOML written by hand (the built-in ones are in `assets/scenarios/`):
//!
//! ```toml
//! [scenario]
//! name = "occlusion_red_block"
//! family = "occlusion"              # what the summary groups it under
//! scene = "../scenes/workcell.toml" # table, camera, robot, libraries (and any objects it has)
//! seed = 7                          # every random draw of the episode derives from it
//! camera_rate = 10.0                # Hz (default: the scene's)
//! timeout = 30.0                    # s after the command arrives (the episode fails after it)
//!
//! [[object]]                        # objects as in scene files
//! name = "target"
//! kind = "block_red"
//! position = [0.45, 0.10]           # [x, y] rests it on the table; [x, y, z] places its centre
//!
//! [[event]]                         # move | occlude | appear | remove | push
//! type = "move"
//! object = "target"
//! at = 0.05                         # s after the anchor
//! from = "seen"                     # start | seen | issue | arrival
//! path = [[0.45, -0.12]]            # waypoints, as positions
//! speed = 0.3                       # m/s (or `duration` in s)
//!                                   # push: velocity = [vx, vy, vz], a bump (m/s)
//!
//! [operator]
//! instruction = "Pick up the red block and put it in the bowl"
//! seen_for = 2.0                    # issues it 2 s after the first frames reach them (or issue_time)
//! target = "target"                 # ground truth: the object meant
//! destination = "bowl"              # and where it should end up
//! expect = "act"                    # or "abstain": the right answer is to refuse
//! reason = "not_found"              # with "abstain": the reason it must give (default: any)
//!
//! [link]                            # each: fixed | uniform | gilbert_elliott | trace | trace_file
//! downlink = { model = "fixed", latency = 0.5 }
//! uplink = { model = "fixed", latency = 0.5 }
//! jitter = 0.0                      # when a sweep's latency replaces the link: uniform jitter
//!                                   # around it (s), the mean kept
//!
//! [compute]                         # optional; each: none | fixed | uniform | normal | measured
//! detector = { kind = "fixed", seconds = 0.3 }  # per frame
//! graph = { kind = "none" }                     # per frame
//! planner = { kind = "measured", scale = 1.0 }  # per plan
//! policy = "drop"                   # frames captured while the detector is busy: drop | queue
//!
//! [clocks]                          # optional
//! offset = 0.2                      # operator clock − robot clock (s)
//! drift_ppm = 0.0
//! sync = "ntp"                      # ntp (four-timestamp probes over the link) | none
//!
//! [skills]                          # optional
//! scene_model = "perceived"         # check every move against the robot's scene graph (default) | none
//!
//! [success]
//! grounding = 0.03                  # m, planned vs true centroid at execution start
//! ```
//!
//! Anchors: `seen` is the capture time of the newest frame the operator can have seen when they
//! issue the command (issue time − the downlink's smallest delay), `issue` is τ_u, `arrival` is
//! τ_u + the uplink's smallest delay. An event anchored at `seen` or `issue` is finished by 60 %
//! of the way to the arrival at the latest (faster than its `speed` if need be), so the change is
//! complete, and observed, before the command lands whatever the latency.
//!
//! Every error names the file, the line and column, and the field.

use std::ops::Range;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use stovsg_planner::PlaceRelation;
use stovsg_sim::{BodyKind, Scene};
use toml::Spanned;

use stovsg_latency::{ClockSpec, ComputeSpec, LatencyError, LatencyModel};

use crate::error::ScenarioError;

/// Share of the change window (first event start to arrival) an anchored event may take.
pub const WINDOW_SHARE: f64 = 0.6;
/// Depth below the table top where objects wait before they appear (m).
pub const HIDDEN_DEPTH: f32 = 0.5;
/// Height an object is lifted to when it is removed (m above where it was).
pub const REMOVE_HEIGHT: f32 = 3.0;

/// The `[scenario]` table.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Header {
    /// Scenario name.
    pub name: String,
    /// Family it is reported under (occlusion, moved_target, distractor, moved_reference,
    /// control, demo, or anything else).
    #[serde(default = "default_family")]
    pub family: String,
    /// Free text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Base scene file, relative to this file.
    pub scene: Spanned<PathBuf>,
    /// Episode seed.
    #[serde(default)]
    pub seed: u64,
    /// Camera rate (Hz); default the scene's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_rate: Option<Spanned<f32>>,
    /// Seconds after the command's arrival before the episode times out.
    #[serde(default = "default_timeout")]
    pub timeout: Spanned<f64>,
    /// Sensor noise (depth, colour) on.
    #[serde(default = "yes")]
    pub sensor_noise: bool,
    /// Detector noise (missed detections, mask erosion, label swaps) on.
    #[serde(default = "yes")]
    pub detector_noise: bool,
    /// Labels of what the scenario exercises (`occluder=forearm`, `speed=slow`, …; the generator
    /// sets them), carried into the records and summarised per tag.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tags: Vec<String>,
}

fn default_family() -> String {
    "custom".into()
}
fn default_timeout() -> Spanned<f64> {
    Spanned::new(0..0, 30.0)
}
fn yes() -> bool {
    true
}

/// An object placed by the scenario.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    /// Unique instance name.
    pub name: Spanned<String>,
    /// Library kind.
    pub kind: Spanned<String>,
    /// `[x, y]` resting on the table or `[x, y, z]` centre (m).
    pub position: Spanned<Vec<f32>>,
    /// Roll, pitch, yaw (rad).
    #[serde(default)]
    pub rpy: [f32; 3],
    /// Body kind (dynamic by default; a dynamic object with events is carried through them and
    /// released to physics after the last).
    #[serde(default)]
    pub body: BodyKind,
}

/// What an event's `at` counts from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Anchor {
    /// t = 0.
    #[default]
    Start,
    /// Capture time of the newest frame the operator can have seen at the issue time.
    Seen,
    /// The issue time τ_u.
    Issue,
    /// The command's arrival at the robot.
    Arrival,
}

/// What an event does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// Move the object along `path` at `speed` (or over `duration`).
    Move,
    /// Slide the object (an occluder) onto the line of sight from the camera to `target`.
    Occlude,
    /// Bring the object in: it waits below the table and rises to its position.
    Appear,
    /// Take the object away: lifted out of view (it stays kinematic).
    Remove,
    /// Bump the object: its velocity gains `velocity` at once (it stays dynamic), as a person's
    /// hand knocking it, in the gripper or on the table.
    Push,
}

/// A scripted event (one flat table, so every field keeps its place in the file for errors).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EventSpec {
    /// What happens.
    #[serde(rename = "type")]
    pub kind: EventKind,
    /// The object it happens to.
    pub object: Spanned<String>,
    /// Start (s after the anchor).
    pub at: Spanned<f64>,
    /// Anchor of `at`.
    #[serde(default)]
    pub from: Anchor,
    /// `move`: waypoints (`[x, y]` resting or `[x, y, z]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path: Option<Spanned<Vec<Vec<f32>>>>,
    /// `move`: speed (m/s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed: Option<Spanned<f64>>,
    /// Duration (s): the move, slide, rise or lift time (default 0.4 s except for `move`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration: Option<Spanned<f64>>,
    /// `occlude`: what it hides.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target: Option<Spanned<String>>,
    /// `occlude`: where on the line of sight, 0 = at the target, 1 = at the camera (default 0.45).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fraction: Option<Spanned<f64>>,
    /// `occlude`: wait this far (m) to the side of the line of sight instead of at the object's
    /// own position.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub side: Option<f32>,
    /// `occlude`: shift (m) of the occluder's spot off the line of sight, across it in the
    /// vertical plane (+ up, − down), so that it hides the target only in part.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shift: Option<Spanned<f32>>,
    /// `move`: turn (rad) about the vertical over the move, counter-clockwise seen from above
    /// (default 0: the object keeps its orientation).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub turn: Option<Spanned<f32>>,
    /// `push`: the velocity change (m/s, world frame; at most 10 m/s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity: Option<Spanned<[f64; 3]>>,
}

/// Slide, rise and lift time when not given (s).
pub const DEFAULT_SLIDE: f64 = 0.4;
/// Where an occluder goes on the line of sight when not given.
pub const DEFAULT_FRACTION: f64 = 0.45;

impl EventSpec {
    pub(crate) fn duration_or(&self, d: f64) -> f64 {
        self.duration.as_ref().map_or(d, |x| *x.get_ref())
    }
}

/// What the scenario expects of the robot.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Expect {
    /// Carry out the instruction.
    #[default]
    Act,
    /// Refuse and tell the operator (e.g. the referent is gone).
    Abstain,
}

/// The operator.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperatorSpec {
    /// The natural-language command.
    pub instruction: String,
    /// τ_u (s); or give `seen_for`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub issue_time: Option<Spanned<f64>>,
    /// τ_u = the downlink's smallest delay + this (s): how long the operator watches first.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seen_for: Option<Spanned<f64>>,
    /// Ground truth: the object meant.
    pub target: Spanned<String>,
    /// Ground truth: where it should go (none for a pick only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub destination: Option<Spanned<String>>,
    /// How it should end up relative to the destination.
    #[serde(default = "default_relation")]
    pub relation: PlaceRelation,
    /// What the robot should do: `act` (default) or `abstain` (e.g. the referent is taken away
    /// before the command arrives: the right answer is to refuse and tell the operator).
    #[serde(default)]
    pub expect: Expect,
    /// With `expect = "abstain"`: the reason the abstention must give (`not_found`,
    /// `ambiguous`, `cannot_grasp`, `cannot_reach`); an abstention for another reason is
    /// `abstained_wrongly`. Any reason counts when not given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<Spanned<stovsg_planner::AbstainReason>>,
}

fn default_relation() -> PlaceRelation {
    PlaceRelation::In
}

/// The `[link]` table.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkSpec {
    /// Camera frames to the operator.
    #[serde(default = "zero_link")]
    pub downlink: Spanned<LatencyModel>,
    /// Commands to the robot.
    #[serde(default = "zero_link")]
    pub uplink: Spanned<LatencyModel>,
    /// When a sweep's latency replaces this link: uniform jitter (s) around that latency in both
    /// directions, the mean kept (so at most twice the latency; a sweep axis, `--link-jitters`).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub jitter: f64,
    /// Whether `jitter` was set by a sweep's axis (`--link-jitters`), a condition the sweep runs
    /// the scenario under and groups apart, rather than drawn with the scenario (the generator's
    /// `link=reordering` variants), which stays in its family. Not in files.
    #[serde(skip)]
    pub jitter_swept: bool,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

fn zero_link() -> Spanned<LatencyModel> {
    Spanned::new(0..0, LatencyModel::Fixed { latency: 0.0 })
}

impl Default for LinkSpec {
    fn default() -> Self {
        Self {
            downlink: zero_link(),
            uplink: zero_link(),
            jitter: 0.0,
            jitter_swept: false,
        }
    }
}

/// Success tolerances.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tolerances {
    /// Largest distance between the planned and the true centroid at execution start (m).
    #[serde(default = "default_grounding")]
    pub grounding: f64,
    /// Largest error of the planned size, per axis (m).
    #[serde(default = "default_size")]
    pub size: f64,
    /// Slack around the destination's footprint for the placed object's centre (m).
    #[serde(default = "default_placement")]
    pub placement: f64,
    /// Time the scene settles after execution before it is judged (s).
    #[serde(default = "default_settle")]
    pub settle: f64,
    /// A body other than the target that moves more than this during execution is collateral
    /// damage (m).
    #[serde(default = "default_collateral")]
    pub collateral: f64,
}

fn default_grounding() -> f64 {
    0.03
}
fn default_size() -> f64 {
    0.04
}
fn default_placement() -> f64 {
    0.01
}
fn default_settle() -> f64 {
    0.5
}
fn default_collateral() -> f64 {
    0.02
}

impl Default for Tolerances {
    fn default() -> Self {
        Self {
            grounding: default_grounding(),
            size: default_size(),
            placement: default_placement(),
            settle: default_settle(),
            collateral: default_collateral(),
        }
    }
}

/// A scenario file as written.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Header.
    pub scenario: Header,
    /// Objects added to the scene.
    #[serde(default)]
    pub object: Vec<ObjectSpec>,
    /// Timeline.
    #[serde(default)]
    pub event: Vec<EventSpec>,
    /// Operator and ground truth.
    pub operator: OperatorSpec,
    /// Link.
    #[serde(default)]
    pub link: LinkSpec,
    /// Tolerances.
    #[serde(default)]
    pub success: Tolerances,
    /// Compute latency of the detector, the graph update and the planner (free by default).
    #[serde(default, skip_serializing_if = "ComputeSpec::is_free")]
    pub compute: ComputeSpec,
    /// The operator's and the robot's clocks, and how the offset is estimated.
    #[serde(default, skip_serializing_if = "ClockSpec::is_default")]
    pub clocks: ClockSpec,
    /// How the skills see the scene.
    #[serde(default, skip_serializing_if = "SkillsSpec::is_default")]
    pub skills: SkillsSpec,
}

/// `[skills]` of a scenario.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SkillsSpec {
    /// What the skill executor checks its moves against.
    #[serde(default)]
    pub scene_model: SceneModelSource,
}

impl SkillsSpec {
    fn is_default(&self) -> bool {
        *self == Self::default()
    }
}

/// Where the skills' collision model of the scene comes from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SceneModelSource {
    /// The robot's scene graph at execution start (`scene_model::from_graph`): a move that would
    /// touch a perceived object is refused before it is sent, or replaced by one that clears it.
    /// The default: an executor that knows what it sees does not drive a finger into it.
    #[default]
    Perceived,
    /// No model: the moves are not checked.
    None,
}

/// A loaded, validated scenario.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// The file as written (overrides are applied on top by the runner).
    pub file: ScenarioFile,
    /// Where it came from (a path, or a generator's name).
    pub source: PathBuf,
    /// Its text, for line numbers in errors found later.
    pub text: String,
    /// The base scene with the scenario's objects added (no motion yet).
    pub scene: Scene,
}

/// Times the events are anchored to, for one link.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Anchors {
    /// Newest capture the operator can have seen at τ_u (s).
    pub seen: f64,
    /// τ_u (s).
    pub issue: f64,
    /// Earliest arrival of the command (s).
    pub arrival: f64,
}

impl Anchors {
    pub(crate) fn of(&self, a: Anchor) -> f64 {
        match a {
            Anchor::Start => 0.0,
            Anchor::Seen => self.seen,
            Anchor::Issue => self.issue,
            Anchor::Arrival => self.arrival,
        }
    }
}

/// An error at `span` of `text` (line and column 0 for an empty span at 0: not one place).
fn error_at(
    file: &Path,
    text: &str,
    span: Range<usize>,
    field: &str,
    message: String,
) -> ScenarioError {
    let (line, column) = if span.is_empty() && span.start == 0 {
        (0, 0)
    } else {
        line_col(text, span.start)
    };
    ScenarioError::Field {
        file: file.to_path_buf(),
        line,
        column,
        field: field.into(),
        message,
    }
}

/// For an "unknown field `k`" error spanning a table, the offset of the key `k` itself in that
/// table (the error then points at the misspelled key's own line).
fn unknown_key_at(text: &str, span: Range<usize>, message: &str) -> Option<usize> {
    let key = message.strip_prefix("unknown field `")?.split('`').next()?;
    let region = text.get(span.clone())?;
    let mut offset = 0;
    for line in region.split_inclusive('\n') {
        let t = line.trim_start();
        if let Some(rest) = t.strip_prefix(key)
            && rest.trim_start().starts_with('=')
        {
            return Some(span.start + offset + (line.len() - t.len()));
        }
        offset += line.len();
    }
    None
}

/// 1-based line and column of byte `offset` in `text`.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.chars().rev().take_while(|c| *c != '\n').count() + 1;
    (line, column)
}

impl Scenario {
    /// Loads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Field {
            file: path.to_path_buf(),
            line: 0,
            column: 0,
            field: "file".into(),
            message: e.to_string(),
        })?;
        Self::from_toml(path, &text)
    }

    /// Parses and validates scenario text; `path` names it and anchors relative paths.
    pub fn from_toml(path: &Path, text: &str) -> Result<Scenario, ScenarioError> {
        let file: ScenarioFile = toml::from_str(text).map_err(|e| {
            let at = e
                .span()
                .map(|s| unknown_key_at(text, s.clone(), e.message()).unwrap_or(s.start));
            let (line, column) = at.map(|s| line_col(text, s)).unwrap_or((0, 0));
            ScenarioError::Field {
                file: path.to_path_buf(),
                line,
                column,
                field: "toml".into(),
                message: e.message().trim().to_string(),
            }
        })?;
        // The base scene first: the rest is checked against it.
        let at = |span: Range<usize>, field: &str, message: String| {
            error_at(path, text, span, field, message)
        };
        let base = path.parent().unwrap_or(Path::new("."));
        let span = file.scenario.scene.span();
        let scene = Scene::load(&base.join(file.scenario.scene.get_ref())).map_err(|e| {
            at(
                span.clone(),
                "scenario.scene",
                format!("cannot load the scene: {e}"),
            )
        })?;
        if scene.robot.is_none() {
            return Err(at(
                span,
                "scenario.scene",
                "the scene has no [robot]; a scenario needs the arm".into(),
            ));
        }
        let mut s = Scenario {
            file,
            source: path.to_path_buf(),
            text: text.to_string(),
            scene,
        };
        s.validate()?;
        Ok(s)
    }

    /// An error at `span` of this scenario's text.
    pub fn error(
        &self,
        span: Range<usize>,
        field: &str,
        message: impl Into<String>,
    ) -> ScenarioError {
        error_at(&self.source, &self.text, span, field, message.into())
    }

    /// A compute or clock model's error as this scenario's, at the field it names (else at
    /// `table`).
    pub(crate) fn latency_error(&self, table: &str, e: LatencyError) -> ScenarioError {
        match e {
            LatencyError::Invalid { field, message } => self.error(0..0, &field, message),
            other => self.error(0..0, table, other.to_string()),
        }
    }

    /// A resting object must stand on the table (its centre over the top) and not overlap a
    /// resting object placed before it while both are there (see `occupancy.rs`).
    pub(crate) fn check_resting(
        &self,
        scene: &Scene,
        placed: &stovsg_sim::PlacedObject,
        span: Range<usize>,
        field: &str,
    ) -> Result<(), ScenarioError> {
        let field = format!("{field}.position");
        let t = &scene.table;
        let c = placed.pose.translation;
        let (hx, hy) = (t.size[0] / 2.0, t.size[1] / 2.0);
        if (c.x - t.centre[0]).abs() > hx || (c.y - t.centre[1]).abs() > hy {
            return Err(self.error(
                span,
                &field,
                format!(
                    "({:.3}, {:.3}) is off the table (x {:.3}..{:.3}, y {:.3}..{:.3}); give [x, y, z] to place it elsewhere",
                    c.x,
                    c.y,
                    t.centre[0] - hx,
                    t.centre[0] + hx,
                    t.centre[1] - hy,
                    t.centre[1] + hy
                ),
            ));
        }
        let footprint = crate::occupancy::footprint;
        let spot = footprint(placed);
        // Resting objects only (their bottom on the table): stacked or raised ones may overlap.
        let resting = |o: &stovsg_sim::PlacedObject| {
            (o.pose.translation.z
                - stovsg_sim::scene::resting_height(&o.kind.shape, o.pose.rotation))
            .abs()
                < 1e-4
        };
        const SLACK: f32 = 0.002;
        let events = &self.file.event;
        for other in scene.objects.iter().filter(|o| resting(o)) {
            if !crate::occupancy::overlap(spot, footprint(other), SLACK) {
                continue;
            }
            // One of them appears only after the other has left the spot.
            if crate::occupancy::frees_for(events, other, placed)
                || crate::occupancy::frees_for(events, placed, other)
            {
                continue;
            }
            return Err(self.error(
                span,
                &field,
                format!(
                    "`{}` at ({:.3}, {:.3}) overlaps `{}` at ({:.3}, {:.3}) on the table (an object that appears there may, once the other has left by a `remove` or a `move` that ends before it appears, on the same or an earlier anchor)",
                    placed.name,
                    c.x,
                    c.y,
                    other.name,
                    other.pose.translation.x,
                    other.pose.translation.y
                ),
            ));
        }
        Ok(())
    }

    /// The anchor times for a link.
    pub fn anchors(&self, down: &LatencyModel, up: &LatencyModel) -> Anchors {
        let op = &self.file.operator;
        let issue = match (&op.issue_time, &op.seen_for) {
            (Some(t), _) => *t.get_ref(),
            (None, Some(s)) => down.min_delay() + s.get_ref(),
            (None, None) => 0.0,
        };
        Anchors {
            seen: issue - down.min_delay(),
            issue,
            arrival: issue + up.min_delay(),
        }
    }
}
