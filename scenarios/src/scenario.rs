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

use std::collections::BTreeMap;
use std::ops::Range;
use std::path::{Path, PathBuf};

use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};
use stovsg_perception::Pose;
use stovsg_planner::PlaceRelation;
use stovsg_sim::scene::NewObject;
use stovsg_sim::{BodyKind, PoseTrack, Scene};
use toml::Spanned;

use crate::clock::ClockSpec;
use crate::compute::ComputeSpec;
use crate::link::LatencyModel;

/// Share of the change window (first event start to arrival) an anchored event may take.
pub const WINDOW_SHARE: f64 = 0.6;
/// Depth below the table top where objects wait before they appear (m).
pub const HIDDEN_DEPTH: f32 = 0.5;
/// Height an object is lifted to when it is removed (m above where it was).
pub const REMOVE_HEIGHT: f32 = 3.0;

/// A scenario file that failed to load or validate.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[error("{file}:{line}:{column}: {field}: {message}")]
pub struct ScenarioError {
    /// The file.
    pub file: PathBuf,
    /// 1-based line (0 when the error is not about one place in the file).
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    /// The field at fault (dotted path).
    pub field: String,
    /// What is wrong.
    pub message: String,
}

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
    fn duration_or(&self, d: f64) -> f64 {
        self.duration.as_ref().map_or(d, |x| *x.get_ref())
    }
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
    pub expect: crate::metrics::Expect,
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
    fn of(&self, a: Anchor) -> f64 {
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
    ScenarioError {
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
pub(crate) fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.chars().rev().take_while(|c| *c != '\n').count() + 1;
    (line, column)
}

impl Scenario {
    /// Loads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError {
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
            ScenarioError {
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

    /// A resting object must stand on the table (its centre over the top) and not overlap a
    /// resting object placed before it.
    fn check_resting(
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
        let footprint = |o: &stovsg_sim::PlacedObject| {
            let m = glam::Mat3::from_quat(o.pose.rotation);
            let h = o.kind.shape.half_extents();
            let half = Vec3::new(m.row(0).abs().dot(h), m.row(1).abs().dot(h), 0.0);
            (o.pose.translation - half, o.pose.translation + half)
        };
        let (lo, hi) = footprint(placed);
        // Resting objects only (their bottom on the table): stacked or raised ones may overlap.
        let resting = |o: &stovsg_sim::PlacedObject| {
            (o.pose.translation.z
                - stovsg_sim::scene::resting_height(&o.kind.shape, o.pose.rotation))
            .abs()
                < 1e-4
        };
        const SLACK: f32 = 0.002;
        for other in scene.objects.iter().filter(|o| resting(o)) {
            let (ol, oh) = footprint(other);
            if lo.x + SLACK < oh.x
                && ol.x + SLACK < hi.x
                && lo.y + SLACK < oh.y
                && ol.y + SLACK < hi.y
            {
                return Err(self.error(
                    span,
                    &field,
                    format!(
                        "`{}` at ({:.3}, {:.3}) overlaps `{}` at ({:.3}, {:.3}) on the table",
                        placed.name,
                        c.x,
                        c.y,
                        other.name,
                        other.pose.translation.x,
                        other.pose.translation.y
                    ),
                ));
            }
        }
        Ok(())
    }

    fn validate(&mut self) -> Result<(), ScenarioError> {
        let f = self.file.clone();
        let base = self.source.parent().unwrap_or(Path::new(".")).to_path_buf();
        let mut scene = self.scene.clone();
        if let Some(rate) = &f.scenario.camera_rate {
            let r = *rate.get_ref();
            if !(r.is_finite() && r > 0.0 && r <= 120.0) {
                return Err(self.error(
                    rate.span(),
                    "scenario.camera_rate",
                    format!("must be in (0, 120] Hz, got {r}"),
                ));
            }
            scene.camera.rate_hz = r;
        }
        let t = *f.scenario.timeout.get_ref();
        if !(t.is_finite() && t > 0.0 && t <= 600.0) {
            return Err(self.error(
                f.scenario.timeout.span(),
                "scenario.timeout",
                format!("must be in (0, 600] s, got {t}"),
            ));
        }
        for (k, o) in f.object.iter().enumerate() {
            let field = format!("object[{k}]");
            let name = o.name.get_ref();
            if scene.objects.iter().any(|p| &p.name == name) {
                return Err(self.error(
                    o.name.span(),
                    &format!("{field}.name"),
                    format!("instance name `{name}` is used twice"),
                ));
            }
            if scene.library.get(o.kind.get_ref()).is_none() {
                let known: Vec<&str> = scene.library.iter().map(|k| k.name.as_str()).collect();
                return Err(self.error(
                    o.kind.span(),
                    &format!("{field}.kind"),
                    format!(
                        "unknown object `{}` (the libraries have: {})",
                        o.kind.get_ref(),
                        known.join(", ")
                    ),
                ));
            }
            let placed = scene
                .place_object(
                    &self.source,
                    &field,
                    &NewObject {
                        name,
                        kind: o.kind.get_ref(),
                        position: o.position.get_ref(),
                        rpy: o.rpy,
                        body: o.body,
                    },
                )
                .map_err(|e| {
                    self.error(o.position.span(), &format!("{field}.position"), e.detail())
                })?;
            if o.position.get_ref().len() == 2 {
                self.check_resting(&scene, &placed, o.position.span(), &field)?;
            }
            scene.objects.push(placed);
        }
        let known = |n: &str| scene.objects.iter().any(|p| p.name == n);
        for (k, e) in f.event.iter().enumerate() {
            let obj = &e.object;
            if !known(obj.get_ref()) {
                return Err(self.error(
                    obj.span(),
                    &format!("event[{k}].object"),
                    format!("no object `{}` in the scene or the scenario", obj.get_ref()),
                ));
            }
            let at = &e.at;
            if !at.get_ref().is_finite() {
                return Err(self.error(at.span(), &format!("event[{k}].at"), "must be finite"));
            }
            let field = |n: &str| format!("event[{k}].{n}");
            let not_for = |name: &str, present: bool| -> Result<(), ScenarioError> {
                if present {
                    Err(self.error(
                        obj.span(),
                        &field(name),
                        format!("`{name}` does not apply to a `{:?}` event", e.kind).to_lowercase(),
                    ))
                } else {
                    Ok(())
                }
            };
            if e.kind != EventKind::Move {
                not_for("path", e.path.is_some())?;
                not_for("speed", e.speed.is_some())?;
                not_for("turn", e.turn.is_some())?;
            }
            if e.kind != EventKind::Push {
                not_for("velocity", e.velocity.is_some())?;
            } else {
                not_for("duration", e.duration.is_some())?;
                let Some(v) = &e.velocity else {
                    return Err(self.error(
                        obj.span(),
                        &field("velocity"),
                        "a push event needs the `velocity` change [vx, vy, vz] (m/s)",
                    ));
                };
                let [x, y, z] = *v.get_ref();
                let n = (x * x + y * y + z * z).sqrt();
                if !(n.is_finite() && n <= 10.0) {
                    return Err(self.error(
                        v.span(),
                        &field("velocity"),
                        format!("must be finite and at most 10 m/s, got {n} m/s"),
                    ));
                }
            }
            if e.kind != EventKind::Occlude {
                not_for("target", e.target.is_some())?;
                not_for("fraction", e.fraction.is_some())?;
                not_for("side", e.side.is_some())?;
                not_for("shift", e.shift.is_some())?;
            }
            for (name, v) in [("shift", &e.shift), ("turn", &e.turn)] {
                if let Some(v) = v
                    && !(v.get_ref().is_finite() && v.get_ref().abs() <= 10.0)
                {
                    return Err(self.error(
                        v.span(),
                        &field(name),
                        format!("must be finite and at most 10 in size, got {}", v.get_ref()),
                    ));
                }
            }
            if let Some(d) = &e.duration {
                let v = *d.get_ref();
                if !(v.is_finite() && v > 0.0 && v <= 60.0) {
                    return Err(self.error(
                        d.span(),
                        &field("duration"),
                        format!("must be in (0, 60] s, got {v}"),
                    ));
                }
            }
            match e.kind {
                EventKind::Occlude => {
                    let Some(target) = &e.target else {
                        return Err(self.error(
                            obj.span(),
                            &field("target"),
                            "an occlude event needs the `target` it hides",
                        ));
                    };
                    if !known(target.get_ref()) {
                        return Err(self.error(
                            target.span(),
                            &field("target"),
                            format!(
                                "no object `{}` in the scene or the scenario",
                                target.get_ref()
                            ),
                        ));
                    }
                    if let Some(fr) = &e.fraction {
                        let v = *fr.get_ref();
                        if !(v > 0.0 && v < 1.0) {
                            return Err(self.error(
                                fr.span(),
                                &field("fraction"),
                                format!("must be in (0, 1), got {v}"),
                            ));
                        }
                    }
                }
                EventKind::Move => {
                    match &e.path {
                        Some(p) if !p.get_ref().is_empty() => {}
                        Some(p) => {
                            return Err(self.error(
                                p.span(),
                                &field("path"),
                                "needs at least one waypoint",
                            ));
                        }
                        None => {
                            return Err(self.error(
                                obj.span(),
                                &field("path"),
                                "a move event needs a `path` of waypoints",
                            ));
                        }
                    }
                    match (&e.speed, &e.duration) {
                        (Some(v), None) => {
                            let x = *v.get_ref();
                            if !(x.is_finite() && x > 0.0) {
                                return Err(self.error(
                                    v.span(),
                                    &field("speed"),
                                    format!("must be > 0 m/s, got {x}"),
                                ));
                            }
                        }
                        (None, Some(_)) => {}
                        _ => {
                            return Err(self.error(
                                obj.span(),
                                &field("speed"),
                                "give exactly one of `speed` (> 0 m/s) or `duration` (> 0 s)",
                            ));
                        }
                    }
                }
                EventKind::Appear | EventKind::Remove | EventKind::Push => {}
            }
        }
        let op = &f.operator;
        if op.instruction.trim().is_empty() {
            return Err(self.error(0..0, "operator.instruction", "is empty"));
        }
        if !known(op.target.get_ref()) {
            return Err(self.error(
                op.target.span(),
                "operator.target",
                format!(
                    "the target `{}` is not in the scene or the scenario",
                    op.target.get_ref()
                ),
            ));
        }
        if let Some(d) = &op.destination
            && !known(d.get_ref())
        {
            return Err(self.error(
                d.span(),
                "operator.destination",
                format!(
                    "the destination `{}` is not in the scene or the scenario",
                    d.get_ref()
                ),
            ));
        }
        match (&op.issue_time, &op.seen_for) {
            (Some(t), None) | (None, Some(t)) => {
                if !(t.get_ref().is_finite() && *t.get_ref() >= 0.0) {
                    let which = if op.issue_time.is_some() {
                        "operator.issue_time"
                    } else {
                        "operator.seen_for"
                    };
                    return Err(self.error(
                        t.span(),
                        which,
                        format!("must be ≥ 0 s, got {}", t.get_ref()),
                    ));
                }
            }
            _ => {
                return Err(self.error(
                    0..0,
                    "operator.issue_time",
                    "give exactly one of `issue_time` (τ_u, s) or `seen_for` (s after the first frames arrive)",
                ));
            }
        }
        self.scene = scene;
        let mut link = f.link.clone();
        for (name, m) in [
            ("link.downlink", &mut link.downlink),
            ("link.uplink", &mut link.uplink),
        ] {
            let span = m.span();
            let resolved = m
                .get_ref()
                .resolve(&base)
                .map_err(|e| self.error(span.clone(), name, e.to_string()))?;
            resolved
                .validate()
                .map_err(|e| self.error(span.clone(), name, e.to_string()))?;
            *m = Spanned::new(span, resolved);
        }
        self.file.link = link;
        if !(f.link.jitter.is_finite() && f.link.jitter >= 0.0) {
            return Err(self.error(
                0..0,
                "link.jitter",
                format!("must be ≥ 0 s, got {}", f.link.jitter),
            ));
        }
        if let Err(e) = f.compute.validate() {
            return Err(self.error(0..0, "compute", e));
        }
        if let Err(e) = f.clocks.validate() {
            return Err(self.error(0..0, "clocks", e));
        }
        let tol = &f.success;
        for (name, v) in [
            ("success.grounding", tol.grounding),
            ("success.size", tol.size),
            ("success.placement", tol.placement),
            ("success.settle", tol.settle),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(self.error(0..0, name, format!("must be ≥ 0, got {v}")));
            }
        }
        // Events must give a valid timeline with the file's own link.
        let (down, up) = (
            self.file.link.downlink.get_ref().clone(),
            self.file.link.uplink.get_ref().clone(),
        );
        self.build(&down, &up)?;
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

    /// The scene of an episode over this link: objects with their scripted motion compiled from
    /// the events.
    pub fn build(&self, down: &LatencyModel, up: &LatencyModel) -> Result<Scene, ScenarioError> {
        let anchors = self.anchors(down, up);
        let mut scene = self.scene.clone();
        let camera = scene.camera.world_from_camera.translation;
        // Per object: keyframes so far, and whether it ends kinematic.
        let mut keys: BTreeMap<String, Vec<(f64, Pose)>> = BTreeMap::new();
        let mut removed: Vec<String> = Vec::new();
        let mut order: Vec<(f64, usize)> = self
            .file
            .event
            .iter()
            .enumerate()
            .map(|(k, e)| {
                let (at, from) = (&e.at, e.from);
                (anchors.of(from) + at.get_ref(), k)
            })
            .collect();
        // Occlusions are placed after the motions of their targets are known.
        order.sort_by(|a, b| {
            let occ = |k: usize| self.file.event[k].kind == EventKind::Occlude;
            (occ(a.1), a.0, a.1)
                .partial_cmp(&(occ(b.1), b.0, b.1))
                .expect("finite times")
        });
        let pose_of =
            |scene: &Scene, keys: &BTreeMap<String, Vec<(f64, Pose)>>, name: &str, t: f64| {
                match keys.get(name) {
                    Some(k) if !k.is_empty() => PoseTrack::new(k.clone())
                        .map(|tr| tr.sample(t))
                        .unwrap_or(k[0].1),
                    _ => scene
                        .objects
                        .iter()
                        .find(|o| o.name == name)
                        .map(|o| o.pose)
                        .unwrap_or(Pose::IDENTITY),
                }
            };
        for (start, k) in order {
            let e = &self.file.event[k];
            let (at, from) = (&e.at, e.from);
            let field = format!("event[{k}].at");
            if start < 0.0 {
                return Err(self.error(
                    at.span(),
                    &field,
                    format!(
                        "the event starts at {start:.3} s, before time 0 (anchor `{from:?}` is at {:.3} s)",
                        anchors.of(from)
                    ),
                ));
            }
            let name = e.object.get_ref().clone();
            if e.kind == EventKind::Push {
                // No script: the body stays dynamic and physics takes the push.
                let v = *e.velocity.as_ref().expect("validated").get_ref();
                let o = scene
                    .objects
                    .iter_mut()
                    .find(|o| o.name == name)
                    .expect("validated");
                if o.body != BodyKind::Dynamic || keys.contains_key(&name) {
                    return Err(self.error(
                        e.object.span(),
                        &format!("event[{k}].object"),
                        format!("`{name}` can be pushed only when dynamic and not scripted"),
                    ));
                }
                o.pushes.push(stovsg_sim::Push {
                    at: start,
                    velocity: Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32),
                });
                continue;
            }
            let placed = scene
                .objects
                .iter()
                .find(|o| o.name == name)
                .expect("validated")
                .clone();
            let now = pose_of(&scene, &keys, &name, start);
            // The longest an anchored event may take.
            let cap = match from {
                Anchor::Seen | Anchor::Issue => {
                    Some(((anchors.arrival - start) * WINDOW_SHARE).max(1e-3))
                }
                _ => None,
            };
            let fit = |d: f64| cap.map_or(d, |c| d.min(c)).max(1e-3);
            let mut new_keys: Vec<(f64, Pose)> = Vec::new();
            match e.kind {
                // Handled above: no keyframes.
                EventKind::Push => continue,
                EventKind::Move => {
                    let path = e.path.as_ref().expect("validated");
                    let turn = e.turn.as_ref().map_or(0.0, |t| *t.get_ref());
                    let mut poses = Vec::new();
                    for (j, p) in path.get_ref().iter().enumerate() {
                        let f = format!("event[{k}].path[{j}]");
                        let o = scene
                            .place_object(
                                &self.source,
                                &f,
                                &NewObject {
                                    name: &name,
                                    kind: &placed.kind.name,
                                    position: p,
                                    rpy: [0.0; 3],
                                    body: placed.body,
                                },
                            )
                            .map_err(|err| self.error(path.span(), &f, err.detail()))?;
                        // The object keeps its orientation, turned about the vertical by its
                        // share of `turn` (by waypoint); a resting waypoint keeps it resting at
                        // the height of the object as it is turned then.
                        let share = (j + 1) as f32 / path.get_ref().len() as f32;
                        let rotation = Quat::from_rotation_z(turn * share) * now.rotation;
                        let mut at = o.pose.translation;
                        if p.len() == 2 {
                            at.z = stovsg_sim::scene::resting_height(&placed.kind.shape, rotation);
                        }
                        poses.push(Pose::new(at, rotation));
                    }
                    let mut lengths = Vec::new();
                    let mut last = now.translation;
                    for p in &poses {
                        lengths.push(last.distance(p.translation) as f64);
                        last = p.translation;
                    }
                    let total: f64 = lengths.iter().sum::<f64>().max(1e-6);
                    let d = fit(match &e.speed {
                        Some(v) => total / v.get_ref(),
                        None => e.duration_or(1.0),
                    });
                    new_keys.push((start, now));
                    let mut t = start;
                    for (p, l) in poses.iter().zip(&lengths) {
                        t += d * (l / total).max(1e-6);
                        new_keys.push((t, *p));
                    }
                }
                EventKind::Occlude => {
                    let target = e.target.as_ref().expect("validated");
                    let fraction = e
                        .fraction
                        .as_ref()
                        .map_or(DEFAULT_FRACTION, |f| *f.get_ref());
                    let d = fit(e.duration_or(DEFAULT_SLIDE));
                    let c = pose_of(&scene, &keys, target.get_ref(), start + d).translation;
                    let mut p = c + (camera - c) * fraction as f32;
                    if let Some(s) = &e.shift {
                        // Across the line of sight, in its vertical plane.
                        let ray = (camera - c).normalize_or_zero();
                        let up = (Vec3::Z - ray * ray.dot(Vec3::Z)).normalize_or_zero();
                        p += up * *s.get_ref();
                    }
                    let towards = Vec3::new(camera.x - p.x, camera.y - p.y, 0.0);
                    let yaw = towards.y.atan2(towards.x);
                    // Turned to face the camera, keeping the object's own orientation in the
                    // file (a forearm lying across the line of sight).
                    let at_p = Pose::new(p, Quat::from_rotation_z(yaw) * placed.pose.rotation);
                    let from_pose = match e.side {
                        Some(s) => {
                            let lateral = Vec3::new(-towards.y, towards.x, 0.0).normalize_or_zero();
                            let waiting = Pose::new(p + lateral * s, at_p.rotation);
                            // It waits to the side from the start.
                            if let Some(o) = scene.objects.iter_mut().find(|o| o.name == name)
                                && !keys.contains_key(&name)
                            {
                                o.pose = waiting;
                            }
                            waiting
                        }
                        None => now,
                    };
                    new_keys.push((start, from_pose));
                    new_keys.push((start + d, at_p));
                }
                EventKind::Appear => {
                    let d = fit(e.duration_or(DEFAULT_SLIDE));
                    let mut hidden = placed.pose;
                    hidden.translation.z = -HIDDEN_DEPTH;
                    if let Some(o) = scene.objects.iter_mut().find(|o| o.name == name)
                        && !keys.contains_key(&name)
                    {
                        o.pose = hidden;
                    }
                    new_keys.push((start, hidden));
                    new_keys.push((start + d, placed.pose));
                }
                EventKind::Remove => {
                    let d = fit(e.duration_or(DEFAULT_SLIDE));
                    let mut up = now;
                    up.translation.z += REMOVE_HEIGHT;
                    new_keys.push((start, now));
                    new_keys.push((start + d, up));
                    removed.push(name.clone());
                }
            }
            let list = keys.entry(name.clone()).or_default();
            if let Some((t_end, _)) = list.last()
                && new_keys[0].0 < *t_end - 1e-9
            {
                return Err(self.error(
                    at.span(),
                    &field,
                    format!(
                        "`{name}` is still in an earlier event until {t_end:.3} s; this one starts at {:.3} s",
                        new_keys[0].0
                    ),
                ));
            }
            for kf in new_keys {
                if list.last().is_none_or(|l| kf.0 > l.0 + 1e-9) {
                    list.push(kf);
                }
            }
        }
        if let Some(o) = scene
            .objects
            .iter()
            .find(|o| !o.pushes.is_empty() && keys.contains_key(&o.name))
        {
            return Err(self.error(
                0..0,
                "event",
                format!(
                    "`{}` is pushed and also scripted: a scripted body is not moved by physics",
                    o.name
                ),
            ));
        }
        for o in &mut scene.objects {
            if let Some(mut k) = keys.remove(&o.name) {
                if k[0].0 > 0.0 {
                    k.insert(0, (0.0, o.pose));
                }
                o.motion = Some(PoseTrack::new(k).map_err(|e| {
                    self.error(0..0, &format!("event (object `{}`)", o.name), e.to_string())
                })?);
                if removed.contains(&o.name) {
                    o.body = BodyKind::Kinematic;
                }
                if o.body == BodyKind::Fixed {
                    o.body = BodyKind::Kinematic;
                }
            }
        }
        Ok(scene)
    }
}
