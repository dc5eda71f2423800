//! The closed loop of one episode.
//!
//! The sim clock runs physics at its fixed step. The camera renders at its rate; the remote side
//! (the robot's computer) builds the ST-OVSG online from every frame, stamped with its capture
//! time τ_n; the downlink delays each frame by Δt_n before the operator sees it (the latency tag of
//! its frame graph). The operator issues the command at τ_u; the uplink delays it; on arrival the
//! planner plans on the graph so far, and the skill executor runs the plan on the simulated arm
//! while the scene keeps evolving and the camera keeps running. The episode ends when the plan
//! is done (then the scene settles and is judged), on a failure, or at the timeout.
//!
//! Everything random is drawn from generators seeded from the episode seed, so the same seed gives
//! the same record, byte for byte.
//!
//! This file holds what an episode is ([`EpisodeSpec`]: the scenario, the planner, the detector)
//! and [`run_episode`]; the crate's root lists where the rest is.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use stovsg_latency::LatencyModel;
use stovsg_perception::detector::{GroundTruthDetector, GtNoise};
use stovsg_perception::learned::Encoders;
use stovsg_planner::{
    GraspFit, GroundedPlanner, LvlmConfig, LvlmPlanner, Mode, Plan, Planner, SubgraphPlanner,
};
use stovsg_scenario::Scenario;
use stovsg_sim::{InstanceId, RecordedInstance, SimWorld};

use crate::EpisodeError;
use crate::record::{EpisodeConfig, EpisodeMetrics, EpisodeRecord, Outcome, Profile};

/// Points kept per graph node in an episode (fewer than the default: an episode's graph holds
/// hundreds of frames).
pub(crate) const NODE_POINTS: usize = 32;

/// Which planner runs at the command's arrival.
#[derive(Clone, Debug)]
pub enum PlannerChoice {
    /// The latency-aware grounded planner.
    Grounded,
    /// The naive grounded planner (newest frame at arrival).
    Naive,
    /// The grounded planner fed only the task subgraph JSON (the CI stand-in for an LVLM).
    Subgraph,
    /// An LVLM over an OpenAI-compatible server, given the task subgraph (and the seen frame).
    Lvlm(LvlmConfig),
    /// An LVLM given only the newest frame the operator saw and the instruction: the paper's
    /// "without ST-OVSG" baseline. Its steps name objects, not tracks: nothing is executed
    /// (outcome `no_plan`) and the plan is scored by plan similarity.
    LvlmRaw(LvlmConfig),
}

impl PlannerChoice {
    /// Parses `grounded`, `naive`, `subgraph`, `lvlm` or `lvlm-raw` (the LVLM is configured
    /// from `STOVSG_LVLM_*`).
    pub fn parse(s: &str) -> Result<Self, EpisodeError> {
        match s {
            "grounded" | "latency-aware" | "aware" => Ok(PlannerChoice::Grounded),
            "naive" => Ok(PlannerChoice::Naive),
            "subgraph" => Ok(PlannerChoice::Subgraph),
            "lvlm" => Ok(PlannerChoice::Lvlm(LvlmConfig::from_env()?)),
            "lvlm-raw" => Ok(PlannerChoice::LvlmRaw(LvlmConfig::from_env()?)),
            _ => Err(EpisodeError::UnknownPlanner(s.to_string())),
        }
    }

    /// The name used in records.
    pub fn name(&self) -> &'static str {
        match self {
            PlannerChoice::Grounded => "grounded",
            PlannerChoice::Naive => "naive",
            PlannerChoice::Subgraph => "subgraph",
            PlannerChoice::Lvlm(_) => "lvlm",
            PlannerChoice::LvlmRaw(_) => "lvlm-raw",
        }
    }

    /// Whether the planner is given the frame the operator saw as an image.
    pub fn wants_image(&self) -> bool {
        matches!(self, PlannerChoice::Lvlm(_) | PlannerChoice::LvlmRaw(_))
    }

    /// The planner, using `enc` for its text comparisons (the one construction `run`, `sweep`
    /// and `plan` share).
    /// `gripper`, when given, lets a grounded planner refuse a target too wide to grasp.
    pub fn build(
        &self,
        enc: &Encoders,
        gripper: Option<GraspFit>,
    ) -> Result<Box<dyn Planner>, EpisodeError> {
        let grounded = |mode| {
            let mut p = GroundedPlanner::with_encoder(mode, Box::new(enc.text.clone()));
            p.gripper = gripper;
            p
        };
        Ok(match self {
            PlannerChoice::Grounded => Box::new(grounded(Mode::LatencyAware)),
            PlannerChoice::Naive => Box::new(grounded(Mode::Naive)),
            PlannerChoice::Subgraph => {
                let mut p = SubgraphPlanner::new(enc.text.clone(), gripper);
                p.image_text = enc.image_text.clone();
                Box::new(p)
            }
            PlannerChoice::Lvlm(c) => {
                let p = LvlmPlanner::new(c.clone())?;
                Box::new(p.with_encoders(enc.text.clone(), enc.image_text.clone()))
            }
            PlannerChoice::LvlmRaw(_) => {
                return Err(EpisodeError::RawPlanner);
            }
        })
    }
}

/// Which detector the episode's perception runs.
#[derive(Clone, Debug, Default)]
pub enum DetectorChoice {
    /// The simulator's ground truth (instance ids), with the scenario's detector noise.
    #[default]
    GroundTruth,
    /// The detection–description LVLM on an OpenAI-compatible server: every processed frame is
    /// sent to it; a frame it fails on is recorded and has no graph, and the episode goes on.
    Lvlm(LvlmConfig),
}

impl DetectorChoice {
    /// Parses `gt` or `lvlm` (configured from `STOVSG_LVLM_*`).
    pub fn parse(s: &str) -> Result<Self, EpisodeError> {
        match s {
            "gt" | "ground-truth" => Ok(DetectorChoice::GroundTruth),
            "lvlm" => Ok(DetectorChoice::Lvlm(LvlmConfig::from_env()?)),
            _ => Err(EpisodeError::UnknownDetector(s.to_string())),
        }
    }
}

/// One episode to run.
#[derive(Clone, Debug)]
pub struct EpisodeSpec {
    /// The scenario.
    pub scenario: Arc<Scenario>,
    /// The planner.
    pub planner: PlannerChoice,
    /// Replace both directions of the link by this fixed one-way latency (s).
    pub latency: Option<f64>,
    /// Replace the scenario's seed.
    pub seed: Option<u64>,
    /// Index in a sweep.
    pub index: usize,
    /// Write frames, truth and a per-step log here.
    pub record: Option<PathBuf>,
    /// The feature encoders (shared by the episodes of a sweep).
    pub encoders: Encoders,
    /// The detector.
    pub detector: DetectorChoice,
    /// Write a Rerun recording of the episode here (`.rrd`).
    pub rerun: Option<PathBuf>,
    /// Write the camera's frames and their truth as a ROS 2 bag (MCAP) here.
    pub bag: Option<PathBuf>,
    /// Draw every frame in full instead of over the renderer's cached static background (the
    /// frames are the same; this is the check, and the baseline of its timing).
    pub full_frames: bool,
}

/// What an episode gives: its record (deterministic) and where the time went (not).
#[derive(Clone, Debug)]
pub struct EpisodeOutcome {
    /// The JSON-line record.
    pub record: EpisodeRecord,
    /// Wall-clock profile.
    pub profile: Profile,
    /// The validated plan, when the planner gave one (for running it on another backend).
    pub plan: Option<Plan>,
}

/// The link of an episode: the scenario's, or a fixed one-way latency both ways.
pub fn episode_link(s: &Scenario, latency: Option<f64>) -> (LatencyModel, LatencyModel) {
    match latency {
        Some(l) if s.file.link.jitter > 0.0 => {
            // Uniform around l, the mean kept: the jitter capped at twice the latency.
            let j = s.file.link.jitter.min(2.0 * l);
            let m = LatencyModel::Uniform {
                latency: l - j / 2.0,
                jitter: j,
            };
            (m.clone(), m)
        }
        Some(l) => (
            LatencyModel::Fixed { latency: l },
            LatencyModel::Fixed { latency: l },
        ),
        None => (
            s.file.link.downlink.get_ref().clone(),
            s.file.link.uplink.get_ref().clone(),
        ),
    }
}

/// Runs one episode; any failure inside it (set-up included) is recorded as its failure.
pub fn run_episode(spec: &EpisodeSpec) -> EpisodeOutcome {
    let start = Instant::now();
    let s = &spec.scenario;
    let (down, up) = episode_link(s, spec.latency);
    let seed = spec.seed.unwrap_or(s.file.scenario.seed);
    let anchors = s.anchors(&down, &up);
    let config = EpisodeConfig {
        scenario: s.file.scenario.name.clone(),
        source: s.source.display().to_string(),
        family: s.file.scenario.family.clone(),
        planner: spec.planner.name().to_string(),
        latency: down.mean_delay(),
        downlink: down.clone(),
        uplink: up.clone(),
        seed,
        instruction: s.file.operator.instruction.clone(),
        anchors,
        camera_rate: s.scene.camera.rate_hz,
        sensor_noise: s.file.scenario.sensor_noise,
        detector_noise: s.file.scenario.detector_noise,
        text_encoder: spec.encoders.text.name().to_string(),
        visual_encoder: spec.encoders.visual.name().to_string(),
        tags: s.file.scenario.tags.clone(),
        detector: match &spec.detector {
            DetectorChoice::GroundTruth => "ground-truth".into(),
            DetectorChoice::Lvlm(c) => format!("lvlm-desc:{}", c.model),
        },
        compute: s.file.compute,
        clocks: s.file.clocks,
        axis: {
            let mut a = Vec::new();
            if !s.file.compute.is_free() {
                a.push(s.file.compute.describe());
            }
            if !s.file.clocks.is_default() {
                a.push(s.file.clocks.describe());
            }
            // A jitter the scenario drew itself is part of its world, not a condition of the run.
            if s.file.link.jitter > 0.0 && s.file.link.jitter_swept {
                a.push(format!("link jitter {:.3} s", s.file.link.jitter));
            }
            (!a.is_empty()).then(|| a.join("; "))
        },
    };
    let mut metrics = EpisodeMetrics {
        intended: s.file.operator.target.get_ref().clone(),
        expect: s.file.operator.expect,
        expect_reason: s.file.operator.reason.as_ref().map(|r| *r.get_ref()),
        ..Default::default()
    };
    let mut profile = Profile::default();
    let mut plan = None;
    let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        crate::run::closed_loop(
            spec,
            &down,
            &up,
            seed,
            &mut metrics,
            &mut profile,
            &mut plan,
        )
    }));
    let failed = match run {
        Ok(Ok(())) => None,
        Ok(Err(detail)) => Some(detail.to_string()),
        Err(panic) => Some(format!(
            "panicked: {}",
            panic
                .downcast_ref::<String>()
                .map(|s| s.as_str())
                .or_else(|| panic.downcast_ref::<&str>().copied())
                .unwrap_or("(no message)")
        )),
    };
    if let Some(detail) = failed {
        metrics.success = false;
        metrics.outcome = Outcome::Error;
        metrics.outcome_detail = Some(detail);
    }
    profile.total = start.elapsed().as_secs_f64();
    profile.physics =
        (profile.total - profile.rendering - profile.perception - profile.planning).max(0.0);
    EpisodeOutcome {
        record: EpisodeRecord {
            index: spec.index,
            config,
            metrics,
        },
        profile,
        plan,
    }
}

/// The seeded ground-truth detector for the objects of `world` (bodies of other roles — the
/// table, the robot's links — are never reported), with the noise model on or off.
pub fn ground_truth_detector(world: &SimWorld, noise: bool, seed: u64) -> GroundTruthDetector {
    let instances: Vec<RecordedInstance> = world
        .instances()
        .iter()
        .map(RecordedInstance::from)
        .collect();
    let noise = if noise {
        GtNoise::default()
    } else {
        GtNoise::off()
    };
    GroundTruthDetector::for_instances(&instances, noise, seed)
}

/// The bodies that are not scene-graph objects (the table, the robot's links), by their role.
pub fn not_objects(world: &SimWorld) -> Vec<InstanceId> {
    world
        .instances()
        .iter()
        .filter(|i| !i.role.is_object())
        .map(|i| i.id)
        .collect()
}

/// Loads the scenario at `path` as one episode to run (for `stovsg run`): `configure` fills in
/// the rest of the spec (planner, latency, seed, recordings, encoders, detector).
pub fn spec_for_file(
    path: &Path,
    configure: impl FnOnce(Arc<Scenario>) -> EpisodeSpec,
) -> Result<EpisodeSpec, stovsg_scenario::ScenarioError> {
    Ok(configure(Arc::new(Scenario::load(path)?)))
}
