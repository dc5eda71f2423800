//! One episode's loop, phase by phase: set up, observe until the command arrives, plan, execute
//! (the executor a client of this loop, see [`crate::arm_worker`]), settle, judge. The loop owns
//! the world and steps it in one place ([`Episode::advance`]): the arm's controller, physics, then
//! the robot's side (camera, perception, downlink, the grasp watch).

use std::time::Instant;

use glam::Vec3;
use stovsg_latency::{Channel, ClockEstimator, LatencyModel, PerceptionClock};
use stovsg_perception::config::GraphConfig;
use stovsg_perception::eval::evaluate;
use stovsg_perception::graph::SceneGraph;
use stovsg_perception::pipeline::Pipeline;
use stovsg_planner::{Decision, GraspFit, Plan, PlanRequest};
use stovsg_robot::{Arm, Gripper, RobotModel};
use stovsg_robot_sim::sim_backend::FingerWait;
use stovsg_robot_sim::{SimBackend, SimScene};
use stovsg_scenario::SceneModelSource;
use stovsg_sim::{InstanceId, RecordingWriter, RgbdSensor, SensorNoise};

use crate::EpisodeError;
use crate::arm_worker::{ArmRequest, Reply, Request, Worker};
use crate::judge::{
    SceneBefore, centre, intended_plan_similarity, intended_sentences, judge_grounding,
    judge_placement, plan_summary, verdict,
};
use crate::record::{
    ClockRecord, ComputeRecord, EndState, EpisodeMetrics, ExecStop, GraphScores, GraspStage,
    Planned, Profile,
};
use crate::remote::{HoldMonitor, Remote, take_renderer};
use crate::spec::{
    DetectorChoice, EpisodeSpec, NODE_POINTS, PlannerChoice, ground_truth_detector, not_objects,
};

/// What the planner answered: a decision, or why it could not plan.
type PlannerAnswer = Result<Decision, EpisodeError>;

/// An episode in progress.
struct Episode<'a> {
    spec: &'a EpisodeSpec,
    /// The world with the arm: stepped only by [`Self::advance`].
    backend: SimBackend,
    model: RobotModel,
    remote: Remote,
    target: InstanceId,
    destination: Option<InstanceId>,
    /// Centres at t = 0 of the scenario's objects.
    start_centres: Vec<(InstanceId, Vec3)>,
    /// Where the target was when the plan started, once the executor has set it back down
    /// there after a failed place.
    returned_from: Option<Vec3>,
}

/// Runs the episode's loop; errors are set-up or internal failures (the caller records them).
pub(crate) fn closed_loop(
    spec: &EpisodeSpec,
    down: &LatencyModel,
    up: &LatencyModel,
    seed: u64,
    m: &mut EpisodeMetrics,
    profile: &mut Profile,
    plan_out: &mut Option<Plan>,
) -> Result<(), EpisodeError> {
    let mut ep = Episode::new(spec, down, up, seed)?;
    let s = &spec.scenario;
    let mut uplink = Channel::new(up.clone(), seed ^ 0x0b_1111)?;
    let issued = s.anchors(down, up).issue;
    let arrival = issued + uplink.next_delay();
    m.timings.issued_at = issued;
    m.timings.arrived_at = arrival;
    // Until the command arrives: the scene evolves, the camera runs, the arm holds home.
    ep.remote.on_step(&ep.backend.world);
    ep.run_until(arrival);
    ep.check()?;
    let t_plan = Instant::now();
    if let PlannerChoice::LvlmRaw(cfg) = &spec.planner {
        let answer = ep.plan_raw(cfg, issued, arrival, m)?;
        let wall = t_plan.elapsed().as_secs_f64();
        profile.planning += wall;
        ep.wait_for_plan(arrival, wall, m);
        let why = answer.err().map(|e| e.to_string());
        let planned = match &why {
            None => Planned::Abstained,
            Some(why) => Planned::Failed(why),
        };
        (m.outcome, m.outcome_detail) = verdict(m, planned, &s.file.success);
        m.success = m.outcome.is_success();
        return ep.finish(m, profile);
    }
    let (graph, decision) = ep.plan(issued, arrival, m)?;
    let wall = t_plan.elapsed().as_secs_f64();
    profile.planning += wall;
    ep.wait_for_plan(arrival, wall, m);
    let tol = s.file.success;
    let plan = match decision {
        Ok(Decision::Act(p)) => p,
        Ok(Decision::Abstain(a)) => {
            // The arm does not move; the scene keeps going until it would have been judged.
            m.abstained = Some(a);
            (m.outcome, m.outcome_detail) = verdict(m, Planned::Abstained, &tol);
            m.success = m.outcome.is_success();
            return ep.finish(m, profile);
        }
        Err(why) => {
            let why = why.to_string();
            (m.outcome, m.outcome_detail) = verdict(m, Planned::Failed(&why), &tol);
            return ep.finish(m, profile);
        }
    };
    m.plan = serde_json::to_value(plan_summary(&plan)).ok();
    ep.log_plan(&plan, issued, arrival)?;
    m.plan_similarity = Some(intended_plan_similarity(
        s,
        &ep.backend.world,
        &graph,
        &plan,
        spec,
    )?);
    *plan_out = Some(plan.clone());
    // Execute while the scene keeps evolving, then let it settle.
    ep.remote.phase = "execute";
    m.timings.execution_start = Some(ep.backend.world.time());
    let before = SceneBefore::take(&ep.backend.world, &ep.start_centres, ep.target);
    judge_grounding(m, &plan, &graph, &ep.backend.world, ep.target);
    let deadline = arrival + s.file.scenario.timeout.get_ref();
    let outcome = ep.execute(&plan, deadline, m);
    ep.run_for(tol.settle);
    ep.check()?;
    ep.judge(m, outcome, &before);
    ep.finish(m, profile)
}

impl<'a> Episode<'a> {
    /// Builds the scene, the arm, the perception pipeline, the camera and the downlink.
    fn new(
        spec: &'a EpisodeSpec,
        down: &LatencyModel,
        up: &LatencyModel,
        seed: u64,
    ) -> Result<Self, EpisodeError> {
        let s = &spec.scenario;
        let scene = s.build(down, up)?;
        let sim = SimScene::new(&scene)?;
        let (Some(arm), Some(model)) = (sim.arm, sim.model) else {
            return Err(EpisodeError::NoRobot);
        };
        let world = sim.world;
        let id_of = |name: &str| {
            world
                .find(name)
                .map(|i| i.id)
                .ok_or_else(|| EpisodeError::NoInstance(name.to_string()))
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
        let start_centres = logged
            .iter()
            .filter_map(|(_, id)| centre(&world, *id).map(|c| (*id, c.0)))
            .collect();
        let detector: Box<dyn stovsg_perception::detector::Detector> = match &spec.detector {
            DetectorChoice::GroundTruth => Box::new(ground_truth_detector(
                &world,
                s.file.scenario.detector_noise,
                seed,
            )),
            DetectorChoice::Lvlm(c) => Box::new(stovsg_planner::LvlmDetector::new(
                stovsg_planner::DescConfig::new(c.clone()),
            )?),
        };
        let pipeline = Pipeline::new(
            detector,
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
        let mut renderer = take_renderer(scene.camera.intrinsics)?;
        renderer.set_compositing(!spec.full_frames);
        let (recorder, step_log) = match &spec.record {
            Some(dir) => {
                let rec = RecordingWriter::create(dir, &s.source.display().to_string(), &sensor)?;
                let path = dir.join("steps.jsonl");
                let log = std::fs::File::create(&path)
                    .map_err(|source| EpisodeError::Io { path, source })?;
                (Some(rec), Some(std::io::BufWriter::new(log)))
            }
            None => (None, None),
        };
        let bag = match &spec.bag {
            Some(p) => Some(stovsg_formats::bag::BagWriter::for_sensor(
                p,
                &s.source.display().to_string(),
                &sensor,
            )?),
            None => None,
        };
        let wants_image = spec.planner.wants_image();
        let hold = HoldMonitor {
            fingers: arm.finger_ids().to_vec(),
            not_objects: not_objects(&world),
            table: world.table(),
            current: None,
            held: None,
        };
        let remote = Remote {
            sensor,
            renderer: Some(renderer),
            pipeline,
            down: Channel::new(down.clone(), seed ^ 0xd0_3a11)?,
            next: 0,
            truth: Vec::new(),
            keep_image_until: wants_image.then_some(s.anchors(down, up).issue),
            seen_image: None,
            recorder,
            bag,
            step_log,
            logged,
            phase: "observe",
            hold,
            rendering: 0.0,
            render: 0.0,
            noise: 0.0,
            perception: 0.0,
            error: None,
            worker: PerceptionClock::new(s.file.compute, seed),
            ready: Vec::new(),
            compute: ComputeRecord::default(),
            issue: s.anchors(down, up).issue,
            operator_capture: None,
            tolerate_detector: matches!(spec.detector, DetectorChoice::Lvlm(_)),
            detector_failures: Default::default(),
            rerun: match &spec.rerun {
                Some(p) => {
                    let rr = stovsg_formats::RerunLog::create(p, &s.file.scenario.name)?;
                    let instances: Vec<stovsg_sim::RecordedInstance> =
                        world.instances().iter().map(Into::into).collect();
                    rr.instance_classes(&instances)?;
                    Some(rr)
                }
                None => None,
            },
        };
        Ok(Self {
            spec,
            backend: SimBackend::new(world, arm),
            model,
            remote,
            target,
            destination,
            start_centres,
            returned_from: None,
        })
    }

    /// One physics step of the world with the arm, then the robot's side sees it.
    fn advance(&mut self) {
        advance(&mut self.backend, &mut self.remote);
    }

    /// Steps until the clock reaches `t` (s).
    fn run_until(&mut self, t: f64) {
        while self.backend.world.time() + 0.5 * self.backend.world.timestep() < t {
            self.advance();
        }
    }

    /// Steps for `seconds`.
    fn run_for(&mut self, seconds: f64) {
        let end = self.backend.world.time() + seconds;
        self.run_until(end);
    }

    /// The robot side's error, if it had one (a frame that failed to render or be perceived).
    fn check(&mut self) -> Result<(), EpisodeError> {
        match self.remote.error.take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// Plans on the graph as the robot has it at the command's arrival: the graph planned on and
    /// the planner's answer (set-up errors are the outer `Err`).
    fn plan(
        &mut self,
        issued: f64,
        arrival: f64,
        m: &mut EpisodeMetrics,
    ) -> Result<(SceneGraph, PlannerAnswer), EpisodeError> {
        let r = &self.remote;
        let image = r.seen_image.as_ref().and_then(|(_, c)| {
            stovsg_perception::frame::rgb_png(
                c,
                r.sensor.camera.intrinsics.width,
                r.sensor.camera.intrinsics.height,
            )
        });
        let (graph, issued) = self.graph_at(issued, arrival, m)?;
        m.subgraph = subgraph_recall(
            &graph,
            &self.spec.scenario.file.operator.instruction,
            issued,
            &self.spec.encoders,
            self.target,
            self.destination,
        );
        let frames_png: Vec<Vec<u8>> = image.into_iter().collect();
        let gripper = self.model.gripper.as_ref().map(|g| GraspFit {
            max_width: g.max_width(),
            margin: stovsg_robot::skills::GRASP_MARGIN,
        });
        let mut planner = self.spec.planner.build(&self.spec.encoders, gripper)?;
        let decision = planner
            .plan(&PlanRequest {
                instruction: &self.spec.scenario.file.operator.instruction,
                issued_at: issued,
                received_at: arrival,
                graph: &graph,
                frames_png: &frames_png,
            })
            .map_err(EpisodeError::from);
        Ok((graph, decision))
    }

    /// The graph as the robot has it at the command's arrival, and τ̂_u on the robot's clock:
    /// the frame graphs that exist by then (compute latency), their latency tags estimated and
    /// the command's issue time converted with the estimated clock offset (see
    /// [`stovsg_latency`]). Fills the timings, clock and compute records.
    fn graph_at(
        &self,
        issued: f64,
        arrival: f64,
        m: &mut EpisodeMetrics,
    ) -> Result<(SceneGraph, f64), EpisodeError> {
        let r = &self.remote;
        let s = &self.spec.scenario;
        // The planner runs at the first physics step at or after the arrival.
        let now = self.backend.world.time().max(arrival);
        let mut graph = r.pipeline.scene_graph();
        graph.frames.retain(|g| {
            r.ready
                .iter()
                .any(|(n, ready)| *n == g.frame && *ready <= now)
        });
        let clocks = s.file.clocks;
        let (down, up) = crate::spec::episode_link(s, self.spec.latency);
        let seed = self.spec.seed.unwrap_or(s.file.scenario.seed);
        let est = ClockEstimator::probe(clocks, &down, &up, seed, now)?;
        let true_latency: Vec<(u64, f64)> =
            graph.frames.iter().map(|g| (g.frame, g.latency)).collect();
        for g in &mut graph.frames {
            // A frame no probe has yet covered cannot be placed in time: it is not shown.
            let tag = est.latency(g.capture_time, now).unwrap_or(f64::INFINITY);
            g.latency = tag;
            for n in &mut g.nodes {
                n.observed_at = g.capture_time + tag;
            }
        }
        let offset_estimate = est.offset(now);
        let issued_operator = clocks.operator_time(issued);
        let issued_estimate = offset_estimate.map(|o| issued_operator - o);
        let tau_u = issued_estimate.unwrap_or(f64::NEG_INFINITY);
        let seen = graph.seen_at(tau_u);
        let seen_latency = seen.and_then(|g| {
            true_latency
                .iter()
                .find(|(n, _)| *n == g.frame)
                .map(|x| x.1)
        });
        m.clock = ClockRecord {
            offset: issued_operator - issued,
            offset_estimate,
            issued_operator,
            issued_estimate,
            seen_latency,
            seen_latency_estimate: seen.map(|g| g.latency),
            latency_error: seen.zip(seen_latency).map(|(g, t)| g.latency - t),
        };
        m.timings.seen_capture = seen.map(|g| g.capture_time);
        m.timings.operator_capture = r.operator_capture;
        m.timings.newest_capture = graph.frames.last().map(|g| g.capture_time);
        Ok((graph, tau_u))
    }

    /// The plan's pick and place boxes and the intended object's true box at execution start,
    /// into the Rerun recording.
    fn log_plan(&self, plan: &Plan, _issued: f64, _arrival: f64) -> Result<(), EpisodeError> {
        let Some(rr) = &self.remote.rerun else {
            return Ok(());
        };
        rr.at(self.backend.world.time(), None);
        for a in &plan.actions {
            match a {
                stovsg_planner::Action::Pick {
                    target,
                    centroid,
                    size,
                    ..
                } => rr.boxed(
                    "world/plan/target",
                    *centroid,
                    *size,
                    &format!("planned pick: track {}", target.0),
                )?,
                stovsg_planner::Action::Place {
                    destination:
                        stovsg_planner::Destination::Object {
                            track,
                            centroid,
                            size,
                            ..
                        },
                } => rr.boxed(
                    "world/plan/destination",
                    *centroid,
                    *size,
                    &format!("planned place: track {}", track.0),
                )?,
                stovsg_planner::Action::Place { .. } => {}
            }
        }
        if let Some((c, lo, hi)) = centre(&self.backend.world, self.target) {
            rr.boxed("world/truth/target", c, hi - lo, "intended target (truth)")?;
        }
        Ok(())
    }

    /// The planner's compute time (its wall time `wall` where measured): the world runs on until
    /// the plan exists.
    fn wait_for_plan(&mut self, arrival: f64, wall: f64, m: &mut EpisodeMetrics) {
        let t = self.remote.worker.plan_time(wall);
        m.compute.planner = t;
        m.timings.plan_ready = Some(arrival + t);
        self.run_until(arrival + t);
    }

    /// Plans without a scene graph (`lvlm-raw`): the seen frame and the instruction to the LVLM,
    /// its steps and their similarity to the operator's intent into the metrics. `Ok` when it
    /// abstained, else why nothing is executed (set-up errors are the outer `Err`).
    fn plan_raw(
        &mut self,
        cfg: &stovsg_planner::LvlmConfig,
        issued: f64,
        arrival: f64,
        m: &mut EpisodeMetrics,
    ) -> Result<Result<(), EpisodeError>, EpisodeError> {
        let (_, issued) = self.graph_at(issued, arrival, m)?;
        let r = &self.remote;
        let image = r.seen_image.as_ref().and_then(|(_, c)| {
            stovsg_perception::frame::rgb_png(
                c,
                r.sensor.camera.intrinsics.width,
                r.sensor.camera.intrinsics.height,
            )
        });
        let frames: Vec<Vec<u8>> = image.into_iter().collect();
        let planner = stovsg_planner::LvlmPlanner::new(cfg.clone())?;
        let s = &self.spec.scenario;
        match planner.plan_raw(&s.file.operator.instruction, issued, &frames) {
            Err(e) => Ok(Err(e.into())),
            Ok(stovsg_planner::lvlm::RawDecision::Abstain(a)) => {
                m.abstained = Some(a);
                Ok(Ok(()))
            }
            Ok(stovsg_planner::lvlm::RawDecision::Act(steps)) => {
                let planned: Vec<String> = steps.iter().map(|x| x.sentence()).collect();
                m.plan_similarity = Some(stovsg_planner::similarity::plan_similarity(
                    &planned,
                    &intended_sentences(s, &self.backend.world),
                    self.spec.encoders.text.as_ref(),
                )?);
                m.plan = Some(serde_json::json!({
                    "planner": format!("lvlm-raw:{}", cfg.model),
                    "steps": steps,
                    "sentences": planned,
                }));
                Ok(Err(EpisodeError::NotExecutable))
            }
        }
    }

    /// Runs `plan` on the arm, skill by skill, stopping at `deadline` (s); then the arm goes home
    /// if the plan ran to its end. The executor's every request is answered here.
    fn execute(
        &mut self,
        plan: &Plan,
        deadline: f64,
        m: &mut EpisodeMetrics,
    ) -> Result<(), ExecStop> {
        let names = self.backend.joint_names();
        let max_width = self.backend.gripper_max_width();
        // What the robot perceives now, never the simulator's truth.
        let scene = match self.spec.scenario.file.skills.scene_model {
            SceneModelSource::Perceived => Some(crate::scene_model::from_graph(
                &self.remote.pipeline.scene_graph(),
                self.backend.world.table_top() as f64,
            )),
            SceneModelSource::None => None,
        };
        let Episode {
            backend,
            remote,
            model,
            target,
            returned_from,
            ..
        } = self;
        let mut result = Err(ExecStop::Skill("the skill executor stopped".into()));
        // Whether any trajectory was sent: a refusal before that is an abstention.
        let mut moved = false;
        // Whether the executor set a held object back down after a failure (and succeeded).
        let mut set_back = None;
        let start = backend.world.pose(*target).map(|p| p.translation);
        std::thread::scope(|scope| {
            let worker = Worker::start(scope, plan, model, names, max_width, scene);
            while let Some(request) = worker.next() {
                let reply = match request {
                    Request::PlanDone(r) => {
                        m.timings.execution_end = Some(backend.world.time());
                        remote.phase = "settle";
                        let home = r.is_ok();
                        result = r.map_err(|e| match e {
                            ExecStop::CannotReach { detail, .. } => {
                                ExecStop::CannotReach { detail, moved }
                            }
                            other => other,
                        });
                        Reply::Home(home)
                    }
                    Request::SkillDone { skill, ok } => {
                        if skill == "set_back" {
                            set_back = Some(ok);
                        }
                        let t = backend.world.time();
                        Reply::Proceed((ok && t > deadline).then(|| {
                            format!(
                                "still running ({skill}) at {t:.2} s, past the timeout at {deadline:.2} s"
                            )
                        }))
                    }
                    Request::Arm(a) => {
                        moved |= matches!(a, ArmRequest::Send(_));
                        answer(backend, remote, a)
                    }
                };
                worker.answer(reply);
            }
        });
        if set_back == Some(true) {
            *returned_from = start;
        }
        result
    }

    /// The grasp, collateral, placement and outcome once the scene has settled.
    fn judge(&self, m: &mut EpisodeMetrics, outcome: Result<(), ExecStop>, before: &SceneBefore) {
        let world = &self.backend.world;
        let s = &self.spec.scenario;
        let tol = s.file.success;
        let held = self.remote.hold.held;
        m.grasp = GraspStage {
            held: held.is_some(),
            instance: held.and_then(|id| world.instance(id).map(|i| i.name.clone())),
        };
        m.collateral = before.collateral(world, tol.collateral);
        let name = |id: InstanceId| world.instance(id).map_or("?".into(), |i| i.name.clone());
        m.end_state = match (self.remote.hold.current, self.returned_from) {
            (Some((id, _)), _) => EndState::Holding {
                instance: name(id),
                position: world
                    .pose(id)
                    .map_or([f64::NAN; 3], |p| p.translation.as_dvec3().to_array()),
            },
            (None, Some(from)) => EndState::Returned {
                instance: name(self.target),
                error_m: world.pose(self.target).map_or(f64::NAN, |p| {
                    (p.translation.distance(from) as f64 * 1000.0).round() / 1000.0
                }),
            },
            (None, None) => EndState::Idle,
        };
        m.placement = judge_placement(
            world,
            self.target,
            self.destination,
            s.file.operator.relation,
            tol.placement,
        );
        let stop = outcome.err();
        let target_lost = world.lost().contains(&self.target) && !before.lost_before(self.target);
        // The skills refused before the arm moved, on a plan that was to act: the robot
        // abstained (`cannot_reach`). Where the scenario expects abstention for no stated
        // reason, the planner's plan to act is what is judged; where it names the reason, the
        // abstention is judged by it.
        let refused = match &stop {
            Some(ExecStop::CannotReach {
                detail,
                moved: false,
            }) if m.expect == stovsg_scenario::Expect::Act || m.expect_reason.is_some() => {
                Some(detail.clone())
            }
            _ => None,
        };
        let planned = match refused {
            Some(detail) => {
                m.abstained = Some(stovsg_planner::Abstention {
                    reason: stovsg_planner::AbstainReason::CannotReach,
                    detail,
                });
                Planned::Abstained
            }
            None => Planned::Acted {
                stop: stop.as_ref(),
                target_lost,
            },
        };
        (m.outcome, m.outcome_detail) = verdict(m, planned, &tol);
        if let Some(note) = m.end_state.note() {
            m.outcome_detail = Some(match m.outcome_detail.take() {
                Some(d) => format!("{d}; {note}"),
                None => note,
            });
        }
        m.success = m.outcome.is_success();
    }

    /// Scores the graph, closes the recording and adds the robot side's time to the profile.
    fn finish(mut self, m: &mut EpisodeMetrics, profile: &mut Profile) -> Result<(), EpisodeError> {
        let world = &self.backend.world;
        let r = &mut self.remote;
        m.timings.end = world.time();
        m.detector_failures = r.detector_failures.clone();
        if let Some(rr) = r.rerun.take() {
            let t = m.timings.issued_at;
            rr.at(t, None);
            rr.note("events/operator", "command issued (τ_u)", false)?;
            rr.at(m.timings.arrived_at, None);
            rr.note("events/operator", "command arrived", false)?;
            rr.at(world.time(), None);
            let verdict = format!(
                "{}{}",
                m.outcome.name(),
                m.outcome_detail
                    .as_deref()
                    .map(|d| format!(": {d}"))
                    .unwrap_or_default()
            );
            rr.note("verdict", &verdict, !m.success)?;
            rr.finish()?;
        }
        let planner = m.compute.planner;
        m.compute = ComputeRecord {
            planner,
            ..r.compute.clone()
        };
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
        profile.render += r.render;
        profile.noise += r.noise;
        profile.perception += r.perception;
        profile.stages.add(&r.pipeline.times);
        if let Some(renderer) = &r.renderer {
            profile.frames.add(&renderer.composite_stats());
        }
        if let Some(rec) = r.recorder.take() {
            rec.finish(world)?;
        }
        if let Some(bag) = r.bag.take() {
            bag.finish_with_world(world)?;
        }
        if let Some(mut log) = r.step_log.take() {
            use std::io::Write;
            log.flush().map_err(|source| EpisodeError::Io {
                path: self
                    .spec
                    .record
                    .clone()
                    .unwrap_or_default()
                    .join("steps.jsonl"),
                source,
            })?;
        }
        Ok(())
    }
}

/// One physics step of the world with the arm, then the robot's side sees it: the one place an
/// episode steps its world.
fn advance(backend: &mut SimBackend, remote: &mut Remote) {
    backend.step();
    remote.on_step(&backend.world);
}

/// Answers one of the arm's or gripper's requests; a wait steps the world until it is over.
fn answer(b: &mut SimBackend, remote: &mut Remote, request: ArmRequest) -> Reply {
    match request {
        ArmRequest::Positions => Reply::Positions(b.arm.joint_positions(&b.world)),
        ArmRequest::Send(t) => Reply::Sent(b.send_joint_trajectory(t)),
        ArmRequest::Stop => Reply::Done(b.stop()),
        ArmRequest::GripperMove { width, effort } => Reply::Fingers(b.gripper_move(width, effort)),
        ArmRequest::GripperState => Reply::Gripper(b.gripper_state()),
        ArmRequest::WaitJoints { tolerance, timeout } => {
            let mut w = b.joint_wait(tolerance, timeout);
            loop {
                if let Some(r) = b.check_joints(&mut w) {
                    break Reply::Done(r);
                }
                advance(b, remote);
            }
        }
        ArmRequest::WaitFingers { timeout } => {
            let mut w = FingerWait::new(&b.world, timeout);
            loop {
                advance(b, remote);
                if let Some(r) = w.check(&b.arm, &b.world) {
                    break Reply::Gripper(r);
                }
            }
        }
    }
}

/// The task subgraph the `subgraph` and `lvlm` planners would be given for the command, and
/// whether it holds the intended target and destination (by the ground truth of the tracks'
/// detections).
fn subgraph_recall(
    graph: &SceneGraph,
    instruction: &str,
    issued: f64,
    enc: &stovsg_perception::learned::Encoders,
    target: InstanceId,
    destination: Option<InstanceId>,
) -> crate::record::SubgraphRecall {
    use stovsg_perception::subgraph::{SubgraphConfig, task_subgraph};
    let sub = match task_subgraph(
        graph,
        instruction,
        issued,
        enc.text.as_ref(),
        enc.image_text.as_deref(),
        &SubgraphConfig::default(),
    ) {
        Ok(s) => s,
        Err(e) => {
            return crate::record::SubgraphRecall {
                error: Some(e.to_string()),
                ..Default::default()
            };
        }
    };
    let owner = |track| graph_owner(graph, track);
    // What the operator's scene held: only those can be recalled.
    let scene: Vec<Option<InstanceId>> = graph
        .seen_at(issued)
        .map(|f| graph.seen_around(f).into_iter().map(owner).collect())
        .unwrap_or_default();
    let recalled = |id: InstanceId| {
        scene
            .contains(&Some(id))
            .then(|| sub.nodes.iter().any(|n| owner(n.track) == Some(id)))
    };
    crate::record::SubgraphRecall {
        nodes: sub.nodes.len(),
        target: recalled(target),
        destination: destination.and_then(recalled),
        error: None,
    }
}

/// The true instance a track is: the one its detections were of most often.
fn graph_owner(
    graph: &SceneGraph,
    track: stovsg_perception::tracking::TrackId,
) -> Option<InstanceId> {
    let mut counts: Vec<(InstanceId, usize)> = Vec::new();
    for id in graph
        .frames
        .iter()
        .flat_map(|g| g.nodes.iter().filter(|n| n.track == track))
        .filter_map(|n| n.gt_id)
    {
        match counts.iter_mut().find(|(i, _)| *i == id) {
            Some((_, c)) => *c += 1,
            None => counts.push((id, 1)),
        }
    }
    let best = counts.iter().map(|c| c.1).max()?;
    counts.into_iter().find(|c| c.1 == best).map(|c| c.0)
}
