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

use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use glam::Vec3;
use stovsg_perception::config::GraphConfig;
use stovsg_perception::detector::{GroundTruthDetector, GtNoise, InstanceLabel};
use stovsg_perception::eval::{TrueFrame, evaluate};
use stovsg_perception::graph::SceneGraph;
use stovsg_perception::learned::Encoders;
use stovsg_perception::pipeline::Pipeline;
use stovsg_planner::{
    Action, Decision, GroundedPlanner, LvlmConfig, LvlmPlanner, Mode, PlaceRelation, Plan,
    PlanRequest, Planner,
};
use stovsg_robot::skills::joint_limits;
use stovsg_robot::{SkillConfig, SkillError, SkillExecutor};
use stovsg_robot_sim::{SimBackend, SimScene};
use stovsg_sim::recording::true_frame;
use stovsg_sim::{InstanceId, RecordingWriter, Renderer, RgbdSensor, Scene, SensorNoise, SimWorld};

use crate::execute::execute_with;
use crate::link::{Channel, LatencyModel};
use crate::metrics::{
    Collateral, EpisodeConfig, EpisodeMetrics, EpisodeRecord, ExecStop, GraphScores, GraspStage,
    HOLD_TIME, LIFT_CLEARANCE, Outcome, Planned, Profile, decide,
};
use crate::scenario::Scenario;

/// Points kept per graph node in an episode (fewer than the default: an episode's graph holds
/// hundreds of frames).
pub const NODE_POINTS: usize = 32;
/// Which planner runs at the command's arrival.
#[derive(Clone, Debug)]
pub enum PlannerChoice {
    /// The latency-aware grounded planner.
    Grounded,
    /// The naive grounded planner (newest frame at arrival).
    Naive,
    /// An LVLM over an OpenAI-compatible server.
    Lvlm(LvlmConfig),
}

impl PlannerChoice {
    /// Parses `grounded`, `naive` or `lvlm` (the LVLM is configured from `STOVSG_LVLM_*`).
    pub fn parse(s: &str) -> Result<Self, String> {
        match s {
            "grounded" | "latency-aware" | "aware" => Ok(PlannerChoice::Grounded),
            "naive" => Ok(PlannerChoice::Naive),
            "lvlm" => LvlmConfig::from_env()
                .map(PlannerChoice::Lvlm)
                .map_err(|e| e.to_string()),
            _ => Err(format!("unknown planner `{s}` (grounded, naive or lvlm)")),
        }
    }

    /// The name used in records.
    pub fn name(&self) -> &'static str {
        match self {
            PlannerChoice::Grounded => "grounded",
            PlannerChoice::Naive => "naive",
            PlannerChoice::Lvlm(_) => "lvlm",
        }
    }

    /// The planner, using `enc` for its text comparisons (the one construction `run`, `sweep`
    /// and `plan` share).
    pub fn build(&self, enc: &Encoders) -> Result<Box<dyn Planner>, String> {
        Ok(match self {
            PlannerChoice::Grounded => Box::new(GroundedPlanner::with_encoder(
                Mode::LatencyAware,
                Box::new(enc.text.clone()),
            )),
            PlannerChoice::Naive => Box::new(GroundedPlanner::with_encoder(
                Mode::Naive,
                Box::new(enc.text.clone()),
            )),
            PlannerChoice::Lvlm(c) => {
                let p = LvlmPlanner::new(c.clone()).map_err(|e| e.to_string())?;
                Box::new(p.with_encoders(enc.text.clone(), enc.image_text.clone()))
            }
        })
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

thread_local! {
    /// One renderer per worker thread, reused across episodes (creating a device is slow).
    static RENDERER: RefCell<Option<Renderer>> = const { RefCell::new(None) };
}

/// The robot side: camera, perception and the downlink, fed every physics step.
struct Remote {
    sensor: RgbdSensor,
    renderer: Renderer,
    pipeline: Pipeline,
    down: Channel,
    next: u64,
    truth: Vec<TrueFrame>,
    /// Seen-frame PNG for image-reading planners: (capture time, colour) of the newest frame that
    /// reached the operator by τ_u.
    keep_image_until: Option<f64>,
    seen_image: Option<(f64, Vec<u8>)>,
    recorder: Option<RecordingWriter>,
    step_log: Option<std::io::BufWriter<std::fs::File>>,
    logged: Vec<(String, InstanceId)>,
    phase: &'static str,
    hold: HoldMonitor,
    rendering: f64,
    perception: f64,
    error: Option<String>,
}

impl Remote {
    /// Captures every frame due by the world's time (and watches the grasp while executing).
    fn on_step(&mut self, world: &SimWorld) {
        if self.phase == "execute" {
            self.hold.on_step(world);
        }
        if let Some(log) = &mut self.step_log {
            use std::io::Write;
            let poses: Vec<serde_json::Value> = self
                .logged
                .iter()
                .filter_map(|(n, id)| {
                    let p = world.pose(*id)?;
                    Some(serde_json::json!({"name": n, "position": p.translation.to_array()}))
                })
                .collect();
            let line =
                serde_json::json!({"t": world.time(), "phase": self.phase, "objects": poses});
            let _ = writeln!(log, "{line}");
        }
        let half = 0.5 * world.timestep();
        while self.sensor.camera.frame_time(self.next) <= world.time() + half {
            if self.error.is_some() {
                return;
            }
            let n = self.next;
            self.next += 1;
            let t0 = Instant::now();
            let frame = self.sensor.capture(&mut self.renderer, world, n);
            self.rendering += t0.elapsed().as_secs_f64();
            let mut frame = match frame {
                Ok(f) => f,
                Err(e) => {
                    self.error = Some(format!("frame {n}: {e}"));
                    return;
                }
            };
            frame.latency = self.down.next_delay();
            if let Some(until) = self.keep_image_until
                && frame.capture_time + frame.latency <= until
            {
                self.seen_image = Some((frame.capture_time, frame.color.clone()));
            }
            let t1 = Instant::now();
            let truth = true_frame(world, &frame);
            if let Err(e) = self.pipeline.process(&frame) {
                self.error = Some(format!("frame {n}: {e}"));
            }
            self.perception += t1.elapsed().as_secs_f64();
            if let Some(r) = &mut self.recorder
                && let Err(e) = r.write_frame_and_truth(&frame, truth.clone())
            {
                self.error = Some(format!("recording frame {n}: {e}"));
            }
            // The graph is scored on the objects only (the table and the arm are not detected).
            let mut truth = truth;
            truth
                .instances
                .retain(|i| !self.hold.not_objects.contains(&i.id));
            self.truth.push(truth);
        }
    }
}

/// Watches the gripper every physics step: a body is *held* once it has stayed lifted clear of the
/// table (bottom [`LIFT_CLEARANCE`] above the top, no contact with the table) between both fingers
/// for [`HOLD_TIME`]. Touching is not holding.
struct HoldMonitor {
    fingers: Vec<InstanceId>,
    /// Robot links and the table: never what is held.
    not_objects: Vec<InstanceId>,
    table: InstanceId,
    /// The body lifted between the fingers now, and since when (s).
    current: Option<(InstanceId, f64)>,
    /// The first body held.
    held: Option<InstanceId>,
}

impl HoldMonitor {
    fn on_step(&mut self, world: &SimWorld) {
        let [a, b] = self.fingers[..] else {
            return;
        };
        let cb = world.contacts(b);
        let between = world
            .contacts(a)
            .into_iter()
            .find(|x| cb.contains(x) && !self.not_objects.contains(x));
        let lifted = between.filter(|id| {
            world.state(*id).is_ok_and(|s| {
                s.aabb_min.z > world.table_top() + LIFT_CLEARANCE
                    && !s.contacts.contains(&self.table)
            })
        });
        let t = world.time();
        self.current = match (lifted, self.current) {
            (Some(id), Some((c, since))) if c == id => Some((c, since)),
            (Some(id), _) => Some((id, t)),
            (None, _) => None,
        };
        if let Some((id, since)) = self.current
            && self.held.is_none()
            && t - since + 0.5 * world.timestep() >= HOLD_TIME
        {
            self.held = Some(id);
        }
    }
}

/// The remote side, even if a panic poisoned its lock (the episode is then recorded as failed).
fn lock(r: &Arc<Mutex<Remote>>) -> std::sync::MutexGuard<'_, Remote> {
    r.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// The link of an episode: the scenario's, or a fixed one-way latency both ways.
pub fn episode_link(s: &Scenario, latency: Option<f64>) -> (LatencyModel, LatencyModel) {
    match latency {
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
    };
    let mut metrics = EpisodeMetrics {
        intended: s.file.operator.target.get_ref().clone(),
        expect: s.file.operator.expect,
        ..Default::default()
    };
    let mut profile = Profile::default();
    let mut plan = None;
    let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        closed_loop(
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
        Ok(Err(detail)) => Some(detail),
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
    let labels = world
        .instances()
        .iter()
        .map(|i| {
            (
                i.id,
                InstanceLabel {
                    label: i.label.clone(),
                    synonyms: i.synonyms.clone(),
                },
            )
        })
        .collect();
    let mut d = GroundTruthDetector::new(
        labels,
        if noise {
            GtNoise::default()
        } else {
            GtNoise::off()
        },
        seed,
    );
    d.ignore = not_objects(world);
    d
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

fn centre(world: &SimWorld, id: InstanceId) -> Option<(Vec3, Vec3, Vec3)> {
    let st = world.state(id).ok()?;
    Some(((st.aabb_min + st.aabb_max) / 2.0, st.aabb_min, st.aabb_max))
}

/// The loop; errors are set-up or internal failures (the caller records them).
fn closed_loop(
    spec: &EpisodeSpec,
    down: &LatencyModel,
    up: &LatencyModel,
    seed: u64,
    m: &mut EpisodeMetrics,
    profile: &mut Profile,
    plan_out: &mut Option<Plan>,
) -> Result<(), String> {
    let s = &spec.scenario;
    let scene: Scene = s.build(down, up).map_err(|e| e.to_string())?;
    let anchors = s.anchors(down, up);
    let mut sim = SimScene::new(&scene).map_err(|e| e.to_string())?;
    let arm = sim.arm.as_ref().ok_or("the scene has no robot")?;
    let world = &sim.world;
    let ignore_ids = not_objects(world);
    let id_of = |name: &str| {
        world
            .find(name)
            .map(|i| i.id)
            .ok_or_else(|| format!("no instance `{name}`"))
    };
    let target = id_of(s.file.operator.target.get_ref())?;
    let destination = match &s.file.operator.destination {
        Some(d) => Some(id_of(d.get_ref())?),
        None => None,
    };
    let logged: Vec<(String, InstanceId)> = scene
        .objects
        .iter()
        .filter_map(|o| world.find(&o.name).map(|i| (o.name.clone(), i.id)))
        .collect();
    let start_centres: Vec<(InstanceId, Vec3)> = logged
        .iter()
        .filter_map(|(_, id)| centre(world, *id).map(|c| (*id, c.0)))
        .collect();
    let pipeline = Pipeline::new(
        Box::new(ground_truth_detector(
            world,
            s.file.scenario.detector_noise,
            seed,
        )),
        Box::new(spec.encoders.visual.clone()),
        Box::new(spec.encoders.text.clone()),
        GraphConfig {
            node_points: NODE_POINTS,
            ..GraphConfig::default()
        },
    );
    let noise = if s.file.scenario.sensor_noise {
        SensorNoise::default()
    } else {
        SensorNoise::off()
    };
    let sensor = RgbdSensor::new(scene.camera, noise, seed);
    let mut renderer = match RENDERER.with(|r| r.borrow_mut().take()) {
        Some(r) => r,
        None => Renderer::new(scene.camera.intrinsics).map_err(|e| e.to_string())?,
    };
    renderer.clear_geometry();
    let (recorder, step_log) = match &spec.record {
        Some(dir) => {
            let rec = RecordingWriter::create(dir, &s.source.display().to_string(), &sensor)
                .map_err(|e| e.to_string())?;
            let log = std::fs::File::create(dir.join("steps.jsonl"))
                .map_err(|e| format!("{}: {e}", dir.join("steps.jsonl").display()))?;
            (Some(rec), Some(std::io::BufWriter::new(log)))
        }
        None => (None, None),
    };
    let wants_image = matches!(spec.planner, PlannerChoice::Lvlm(_));
    let remote = Arc::new(Mutex::new(Remote {
        sensor,
        renderer,
        pipeline,
        down: Channel::new(down.clone(), seed ^ 0xd0_3a11).map_err(|e| e.to_string())?,
        next: 0,
        truth: Vec::new(),
        keep_image_until: wants_image.then_some(anchors.issue),
        seen_image: None,
        recorder,
        step_log,
        logged,
        phase: "observe",
        hold: HoldMonitor {
            fingers: arm.finger_ids().to_vec(),
            not_objects: ignore_ids.clone(),
            table: world.table(),
            current: None,
            held: None,
        },
        rendering: 0.0,
        perception: 0.0,
        error: None,
    }));
    let mut uplink = Channel::new(up.clone(), seed ^ 0x0b_1111).map_err(|e| e.to_string())?;
    let issued = anchors.issue;
    let arrival = issued + uplink.next_delay();
    m.timings.issued_at = issued;
    m.timings.arrived_at = arrival;
    // Until the command arrives: the scene evolves, the camera runs, the arm holds home.
    sim.step_until(0.0);
    lock(&remote).on_step(&sim.world);
    while sim.world.time() + 0.5 * sim.world.timestep() < arrival {
        sim.step();
        lock(&remote).on_step(&sim.world);
    }
    if let Some(e) = lock(&remote).error.take() {
        return Err(e);
    }
    // Plan on the graph as the robot has it now.
    let t_plan = Instant::now();
    let (graph, image) = {
        let r = lock(&remote);
        let img = r.seen_image.as_ref().map(|(t, c)| {
            (
                *t,
                stovsg_perception::frame::rgb_png(
                    c,
                    r.sensor.camera.intrinsics.width,
                    r.sensor.camera.intrinsics.height,
                ),
            )
        });
        (r.pipeline.scene_graph(), img)
    };
    m.timings.seen_capture = graph.seen_at(issued).map(|g| g.capture_time);
    let frames_png: Vec<Vec<u8>> = image.into_iter().filter_map(|(_, p)| p).collect();
    let mut planner = spec.planner.build(&spec.encoders)?;
    let decision = planner.plan(&PlanRequest {
        instruction: &s.file.operator.instruction,
        issued_at: issued,
        received_at: arrival,
        graph: &graph,
        frames_png: &frames_png,
    });
    profile.planning += t_plan.elapsed().as_secs_f64();
    let deadline = arrival + s.file.scenario.timeout.get_ref();
    let tol = s.file.success;
    let finish = |m: &mut EpisodeMetrics,
                  remote: &Arc<Mutex<Remote>>,
                  world: &SimWorld,
                  profile: &mut Profile|
     -> Result<(), String> {
        let mut r = lock(remote);
        m.timings.end = world.time();
        profile.sim_time = world.time();
        let t = Instant::now();
        let report = evaluate(
            &r.pipeline.scene_graph(),
            &r.truth,
            &r.pipeline.config().eval,
        );
        r.perception += t.elapsed().as_secs_f64();
        m.graph = GraphScores {
            frames: r.truth.len(),
            node_accuracy: report.node_accuracy.value,
            object_recall: report.object_recall.value,
            spatial_accuracy: report.spatial_accuracy.value,
            temporal_accuracy: report.temporal_accuracy.value,
            id_switches: report.id_switches,
        };
        profile.rendering += r.rendering;
        profile.perception += r.perception;
        if let Some(rec) = r.recorder.take() {
            rec.finish(world).map_err(|e| e.to_string())?;
        }
        if let Some(mut log) = r.step_log.take() {
            use std::io::Write;
            log.flush().map_err(|e| e.to_string())?;
        }
        Ok(())
    };
    let plan = match decision {
        Ok(Decision::Act(p)) => p,
        Ok(Decision::Abstain(a)) => {
            // The arm does not move; the scene keeps going until it would have been judged.
            m.abstained = Some(a);
            (m.outcome, m.outcome_detail) = verdict(m, Planned::Abstained, &tol);
            m.success = m.outcome.is_success();
            finish(m, &remote, &sim.world, profile)?;
            give_back(&remote);
            return Ok(());
        }
        Err(e) => {
            let why = e.to_string();
            (m.outcome, m.outcome_detail) = verdict(m, Planned::Failed(&why), &tol);
            finish(m, &remote, &sim.world, profile)?;
            give_back(&remote);
            return Ok(());
        }
    };
    m.plan = serde_json::to_value(plan_summary(&plan)).ok();
    m.plan_similarity = Some(intended_plan_similarity(
        s, &sim.world, &graph, &plan, spec,
    )?);
    *plan_out = Some(plan.clone());
    // Execute while the scene keeps evolving.
    let SimScene { world, arm, model } = sim;
    let model = model.ok_or("the scene has no robot model")?;
    let config = SkillConfig::default();
    let limits = joint_limits(&model, config.joint_speed, config.joint_accel);
    let mut backend = SimBackend::new(world, arm.ok_or("no arm")?, limits);
    {
        let r = remote.clone();
        backend.set_observer(Box::new(move |w: &SimWorld| {
            r.lock().unwrap_or_else(|p| p.into_inner()).on_step(w)
        }));
    }
    lock(&remote).phase = "execute";
    let mut exec = SkillExecutor::new(backend, &model, config);
    m.timings.execution_start = Some(exec.backend.world.time());
    let before = SceneBefore::take(&exec.backend.world, &start_centres, target);
    judge_grounding(m, &plan, &graph, &exec.backend.world, target);
    let outcome = run_plan(&plan, &mut exec, deadline);
    m.timings.execution_end = Some(exec.backend.world.time());
    lock(&remote).phase = "settle";
    if outcome.is_ok() {
        let _ = exec.home();
    }
    exec.backend.run_for(tol.settle);
    if let Some(e) = lock(&remote).error.take() {
        return Err(e);
    }
    let world = &exec.backend.world;
    m.grasp = {
        let held = lock(&remote).hold.held;
        GraspStage {
            held: held.is_some(),
            instance: held.and_then(|id| world.instance(id).map(|i| i.name.clone())),
        }
    };
    m.collateral = before.collateral(world, tol.collateral);
    m.placement = judge_placement(
        world,
        target,
        destination,
        s.file.operator.relation,
        tol.placement,
    );
    let stop = outcome.err();
    let target_lost = world.lost().contains(&target) && !before.lost.contains(&target);
    (m.outcome, m.outcome_detail) = verdict(
        m,
        Planned::Acted {
            stop: stop.as_ref(),
            target_lost,
        },
        &tol,
    );
    m.success = m.outcome.is_success();
    finish(m, &remote, world, profile)?;
    drop(exec);
    give_back(&remote);
    Ok(())
}

/// The outcome and its detail (none for a success without one), by [`decide`].
fn verdict(
    m: &EpisodeMetrics,
    planned: Planned,
    tol: &crate::scenario::Tolerances,
) -> (Outcome, Option<String>) {
    let (o, detail) = decide(m, planned, tol.grounding, tol.size);
    (o, (!detail.is_empty()).then_some(detail))
}

/// The grounding stage at execution start: the true instance behind the planned pick track (its
/// latest observation in the graph the plan was made on) and the planned centroid and size
/// against the intended object's true box.
fn judge_grounding(
    m: &mut EpisodeMetrics,
    plan: &Plan,
    graph: &SceneGraph,
    world: &SimWorld,
    target: InstanceId,
) {
    let Some(Action::Pick {
        target: track,
        centroid,
        size,
        ..
    }) = plan.actions.first()
    else {
        return;
    };
    let owner = graph
        .frames
        .iter()
        .rev()
        .find_map(|g| g.nodes.iter().find(|n| n.track == *track))
        .and_then(|n| n.gt_id);
    m.grounding.track = Some(track.0);
    m.grounding.instance = owner.and_then(|id| world.instance(id).map(|i| i.name.clone()));
    m.grounding.correct = owner.map(|id| id == target);
    if let Some((c, lo, hi)) = centre(world, target) {
        m.grounding.error_m = Some(centroid.distance(c) as f64);
        m.true_box = Some([c.to_array(), (hi - lo).to_array()]);
        m.grounding.size_error_m = Some((*size - (hi - lo)).abs().max_element() as f64);
    }
}

/// What the scene was at execution start, to measure what execution changed.
struct SceneBefore {
    /// Centres of the bodies physics (and so the arm) can move: dynamic, without a script.
    movable: Vec<(InstanceId, Vec3)>,
    /// Bodies already lost.
    lost: Vec<InstanceId>,
}

impl SceneBefore {
    /// The scene's movable bodies other than `target` (among `objects`), now.
    fn take(world: &SimWorld, objects: &[(InstanceId, Vec3)], target: InstanceId) -> Self {
        let movable = objects
            .iter()
            .filter(|(id, _)| *id != target)
            .filter(|(id, _)| {
                world.instance(*id).is_some_and(|i| {
                    i.body_kind == stovsg_sim::BodyKind::Dynamic && i.motion.is_none()
                })
            })
            .filter_map(|(id, _)| centre(world, *id).map(|c| (*id, c.0)))
            .collect();
        Self {
            movable,
            lost: world.lost().to_vec(),
        }
    }

    /// Every movable body that moved more than `tolerance` (m) since, or was lost since.
    fn collateral(&self, world: &SimWorld, tolerance: f64) -> Vec<Collateral> {
        self.movable
            .iter()
            .filter_map(|(id, c0)| {
                let (c1, _, _) = centre(world, *id)?;
                let displacement = c1.distance(*c0) as f64;
                let lost = world.lost().contains(id) && !self.lost.contains(id);
                (lost || displacement > tolerance).then(|| Collateral {
                    name: world
                        .instance(*id)
                        .map(|i| i.name.clone())
                        .unwrap_or_default(),
                    displacement_m: (displacement * 1000.0).round() / 1000.0,
                    lost,
                })
            })
            .collect()
    }
}

/// Puts the renderer back for the next episode on this thread (the executor, whose observer
/// shares the remote side, must have been dropped).
fn give_back(remote: &Arc<Mutex<Remote>>) {
    if let Ok(m) = Arc::try_unwrap(remote.clone()) {
        let r = m
            .into_inner()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        RENDERER.with(|slot| *slot.borrow_mut() = Some(r.renderer));
    }
}

/// The plan-similarity metric of `plan` against the operator's intended plan, object classes
/// taken from the world's labels (intended) and the graph's track labels (planned).
fn intended_plan_similarity(
    s: &Scenario,
    world: &SimWorld,
    graph: &SceneGraph,
    plan: &Plan,
    spec: &EpisodeSpec,
) -> Result<f64, String> {
    use stovsg_planner::similarity::{plan_similarity, sentence, sentences};
    let label = |name: &str| {
        world
            .find(name)
            .map(|i| i.label.clone())
            .unwrap_or_else(|| name.to_string())
    };
    let op = &s.file.operator;
    let mut intended = vec![format!("pick up the {}", label(op.target.get_ref()))];
    if let Some(d) = &op.destination {
        let place = Action::Place {
            destination: stovsg_planner::Destination::Object {
                track: stovsg_perception::tracking::TrackId(0),
                centroid: Vec3::ZERO,
                size: Vec3::ZERO,
                relation: op.relation,
            },
        };
        intended.push(sentence(&place, &|_| label(d.get_ref())));
    }
    let planned = sentences(plan, &|t| {
        graph
            .track_label(stovsg_perception::tracking::TrackId(t))
            .unwrap_or_else(|| "object".into())
    });
    plan_similarity(&planned, &intended, spec.encoders.text.as_ref()).map_err(|e| e.to_string())
}

#[derive(serde::Serialize)]
struct PlanSummary<'a> {
    planner: &'a str,
    actions: &'a [Action],
    grounding: Vec<String>,
}

fn plan_summary(p: &Plan) -> PlanSummary<'_> {
    PlanSummary {
        planner: &p.planner,
        actions: &p.actions,
        grounding: p
            .grounding
            .iter()
            .map(|g| format!("`{}` → track {} ({})", g.phrase, g.track.0, g.why))
            .collect(),
    }
}

fn skill_stop(e: &SkillError) -> ExecStop {
    match e {
        SkillError::GraspMissed { .. } => ExecStop::GraspMissed(e.to_string()),
        SkillError::ObjectDropped { .. } => ExecStop::Dropped(e.to_string()),
        _ => ExecStop::Skill(e.to_string()),
    }
}

/// Why a running plan stopped.
enum Stop {
    Skill(SkillError),
    Timeout(String),
}

impl From<SkillError> for Stop {
    fn from(e: SkillError) -> Self {
        Stop::Skill(e)
    }
}

/// Runs the plan skill by skill, stopping at the deadline.
fn run_plan(
    plan: &Plan,
    exec: &mut SkillExecutor<SimBackend>,
    deadline: f64,
) -> Result<(), ExecStop> {
    execute_with(plan, exec, |skill, exec, result| {
        let t = exec.backend.world.time();
        if result.is_ok() && t > deadline {
            return Err(Stop::Timeout(format!(
                "still running ({skill}) at {t:.2} s, past the timeout at {deadline:.2} s"
            )));
        }
        Ok(())
    })
    .map_err(|s| match s {
        Stop::Skill(e) => skill_stop(&e),
        Stop::Timeout(d) => ExecStop::Timeout(d),
    })
}

/// The placement stage: whether the intended object ended at the destination in the stated
/// relation (none without a destination).
fn judge_placement(
    world: &SimWorld,
    target: InstanceId,
    destination: Option<InstanceId>,
    relation: PlaceRelation,
    slack: f64,
) -> crate::metrics::PlacementStage {
    use crate::metrics::PlacementStage;
    let Some(dest) = destination else {
        return PlacementStage::default();
    };
    let (Some((c, lo, hi)), Some((dc, dlo, dhi))) = (centre(world, target), centre(world, dest))
    else {
        return PlacementStage {
            ok: Some(false),
            detail: Some("the target or the destination is not in the world".into()),
            ..Default::default()
        };
    };
    let error_m = Some(Vec3::new(c.x - dc.x, c.y - dc.y, 0.0).length() as f64);
    let slack = slack as f32;
    let over = |p: Vec3| {
        p.x >= dlo.x - slack && p.x <= dhi.x + slack && p.y >= dlo.y - slack && p.y <= dhi.y + slack
    };
    let touching = world.contacts(target).contains(&dest);
    let ok = match relation {
        PlaceRelation::In | PlaceRelation::On => {
            over(c) && touching && lo.z >= dlo.z - 0.01 && lo.z <= dhi.z + 0.01
        }
        PlaceRelation::NextTo => {
            let gap_x = (lo.x - dhi.x).max(dlo.x - hi.x).max(0.0);
            let gap_y = (lo.y - dhi.y).max(dlo.y - hi.y).max(0.0);
            !over(c) && gap_x.hypot(gap_y) < 0.10
        }
    };
    PlacementStage {
        error_m,
        ok: Some(ok),
        detail: (!ok).then(|| {
            format!(
                "the target's centre ({:.3}, {:.3}, {:.3}) is not {} the destination \
                 ({:.3}..{:.3}, {:.3}..{:.3}, top {:.3}); touching it: {touching}",
                c.x,
                c.y,
                c.z,
                relation.phrase(),
                dlo.x,
                dhi.x,
                dlo.y,
                dhi.y,
                dhi.z
            )
        }),
    }
}

/// Runs the scenario at `path` once (for `stovsg run`).
pub fn run_file(
    path: &Path,
    planner: PlannerChoice,
    latency: Option<f64>,
    seed: Option<u64>,
    record: Option<PathBuf>,
    encoders: Encoders,
) -> Result<EpisodeOutcome, crate::scenario::ScenarioError> {
    let scenario = Scenario::load(path)?;
    Ok(run_episode(&EpisodeSpec {
        scenario: Arc::new(scenario),
        planner,
        latency,
        seed,
        index: 0,
        record,
        encoders,
    }))
}
