//! The benchmarks of `stovsg bench`: the renderer (frames per second, all three images read
//! back), physics, IK, the graph, and the xArm driver against its emulator.

use std::path::Path;
use std::time::Instant;

use serde::Serialize;
use stovsg_perception::{Intrinsics, Resolution};
use stovsg_robot_sim::SimScene;
use stovsg_sim::render::AdapterDescription;
use stovsg_sim::{Renderer, Scene};

/// Throughput at one image size.
#[derive(Clone, Debug, Serialize)]
pub struct SizeResult {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Frames timed.
    pub frames: u32,
    /// Frames per second (render + read back colour, depth and ids).
    pub fps: f64,
    /// Median time of one frame (ms).
    pub median_ms: f64,
}

/// The whole benchmark.
#[derive(Clone, Debug, Serialize)]
pub struct RenderBench {
    /// Scene rendered.
    pub scene: String,
    /// Instances drawn.
    pub instances: usize,
    /// The adapter.
    pub adapter: AdapterDescription,
    /// One entry per size.
    pub results: Vec<SizeResult>,
}

/// Renders `scene` (with its robot) at the three D435i sizes, `frames` timed frames each after a
/// short warm-up.
pub fn render_bench(scene: &Path, frames: u32) -> anyhow::Result<RenderBench> {
    let scene_spec = Scene::load(scene)?;
    let world = SimScene::new(&scene_spec)?.world;
    let cam = scene_spec.camera.world_from_camera;
    let mut renderer = Renderer::new(Intrinsics::default())?;
    // Every frame drawn whole: the world here stands still, and a composited frame of a still
    // world reads nothing back (`bench episode` measures the compositing, on a moving scene).
    renderer.set_compositing(false);
    let mut results = Vec::new();
    for res in Resolution::ALL {
        renderer.set_intrinsics(Intrinsics::d435i(res))?;
        for _ in 0..10 {
            renderer.render(&world, &cam)?;
        }
        let mut out = stovsg_sim::RenderOutput::default();
        let mut times = Vec::with_capacity(frames as usize);
        let start = Instant::now();
        for _ in 0..frames {
            let t = Instant::now();
            renderer.render_into(&world, &cam, &mut out)?;
            std::hint::black_box(&out);
            times.push(t.elapsed().as_secs_f64());
        }
        let total = start.elapsed().as_secs_f64();
        times.sort_by(f64::total_cmp);
        let (width, height) = res.size();
        results.push(SizeResult {
            width,
            height,
            frames,
            fps: frames as f64 / total,
            median_ms: times[times.len() / 2] * 1e3,
        });
    }
    Ok(RenderBench {
        scene: scene_spec.name,
        instances: world.instances().len(),
        adapter: renderer.adapter().clone(),
        results,
    })
}

/// Which of the physics benchmark's two runs to take.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SleepRuns {
    /// Sleeping on, then sleeping off.
    Both,
    /// Only with Rapier's sleeping on (e.g. to profile that run alone).
    On,
    /// Only with sleeping off for every body.
    Off,
}

/// What is still awake at the end of a physics run: what the next step pays for.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Awake {
    /// Dynamic bodies in the world.
    pub dynamic_bodies: usize,
    /// Dynamic bodies awake.
    pub awake_bodies: usize,
    /// Of the awake bodies, the links of the arm's multibody.
    pub awake_arm_links: usize,
    /// Contact pairs touching now (an active contact) with at least one body awake: the ones
    /// the contact solver works on.
    pub awake_contact_pairs: usize,
}

/// One timed run of the physics benchmark.
#[derive(Clone, Debug, Serialize)]
pub struct PhysicsRun {
    /// Steps per second.
    pub steps_per_s: f64,
    /// What was awake at the end of the run.
    pub awake_at_end: Awake,
    /// Of the timed steps, those the arm was planned on the free chain's substeps for (none of
    /// its links near anything, nothing else awake; [`stovsg_sim::SimWorld::chain_substeps`]).
    pub free_chain_steps: u32,
    /// Shape-to-shape clearance measurements of the arm's link colliders during the timed
    /// steps; the other link-steps were decided by the motion bound
    /// ([`stovsg_sim::clearance::ChainClearance`]).
    pub clearance_measurements: u64,
}

/// Physics throughput.
#[derive(Clone, Debug, Serialize)]
pub struct PhysicsBench {
    /// Scene stepped.
    pub scene: String,
    /// Rigid bodies in the world (objects, table, robot links).
    pub bodies: usize,
    /// Fixed step (s).
    pub timestep: f64,
    /// Steps timed in each run.
    pub steps: u32,
    /// Rapier's substeps per step for bodies in contact (the scene's `solver_iterations`).
    pub solver_iterations: usize,
    /// Substeps per step for the arm's multibody while none of its links touches anything.
    pub free_chain_iterations: usize,
    /// With Rapier's sleeping on (resting objects sleep; the arm, moving all along here, never
    /// does); `None` when that run was not taken.
    pub sleeping: Option<PhysicsRun>,
    /// With sleeping off for every body; `None` when that run was not taken.
    pub no_sleep: Option<PhysicsRun>,
}

/// Counts what is awake in `sim` now.
pub fn awake(sim: &SimScene) -> Awake {
    let physics = sim.world.physics();
    let is_awake = |h| {
        physics
            .bodies
            .get(h)
            .is_some_and(|b| b.is_dynamic() && !b.is_sleeping())
    };
    let awake_bodies: Vec<_> = physics
        .bodies
        .iter()
        .filter(|(_, b)| b.is_dynamic() && !b.is_sleeping())
        .map(|(h, _)| h)
        .collect();
    let awake_contact_pairs = physics
        .narrow_phase
        .contact_pairs()
        .filter(|pair| pair.has_any_active_contact())
        .filter(|pair| {
            [pair.collider1, pair.collider2].iter().any(|c| {
                physics
                    .colliders
                    .get(*c)
                    .and_then(|c| c.parent())
                    .is_some_and(is_awake)
            })
        })
        .count();
    Awake {
        dynamic_bodies: physics
            .bodies
            .iter()
            .filter(|(_, b)| b.is_dynamic())
            .count(),
        awake_bodies: awake_bodies.len(),
        awake_arm_links: awake_bodies
            .iter()
            .filter(|h| physics.multibody_joints.rigid_body_link(**h).is_some())
            .count(),
        awake_contact_pairs,
    }
}

/// Steps the standard scene with the arm moving back and forth between two poses, with
/// sleeping on, off, or both (`runs`); `free_chain_iterations`, when given, replaces the scene's.
pub fn physics_bench(
    scene: &Path,
    steps: u32,
    runs: SleepRuns,
    free_chain_iterations: Option<usize>,
) -> anyhow::Result<PhysicsBench> {
    use stovsg_robot::trajectory::joint_move;
    let mut spec = Scene::load(scene)?;
    if let Some(n) = free_chain_iterations {
        let p = &spec.physics;
        anyhow::ensure!(
            (1..=p.solver_iterations).contains(&n),
            "--free-chain-iterations must be in 1..={} (the scene's solver_iterations), got {n}",
            p.solver_iterations
        );
        spec.physics.free_chain_iterations = Some(n);
    }
    let mut bodies = 0;
    let mut timestep = 0.0;
    let mut run = |sleep: bool| -> anyhow::Result<PhysicsRun> {
        let mut sim = SimScene::new(&spec)?;
        let model = sim.model.as_ref().ok_or_else(|| {
            anyhow::anyhow!(
                "{}: the physics benchmark needs a [robot] in the scene",
                scene.display()
            )
        })?;
        let limits = stovsg_robot::skills::joint_limits(model, std::f64::consts::PI, 20.0);
        let names = model.joint_names();
        if !sleep {
            for (_, b) in sim.world.physics_mut().bodies.iter_mut() {
                *b.activation_mut() =
                    stovsg_sim::rapier3d::prelude::RigidBodyActivation::cannot_sleep();
            }
        }
        let a = stovsg_robot::SkillConfig::default().home;
        let b = vec![0.6, 0.1, -1.3, 0.4, 1.1, 0.8];
        let there = joint_move(&names, &limits, &a, &b, 0.01);
        let back = joint_move(&names, &limits, &b, &a, 0.01);
        bodies = sim.world.physics().bodies.len();
        timestep = sim.world.timestep();
        // Let objects settle first, then time `steps` steps with the arm moving all along.
        sim.step_until(0.5);
        let mut leg = 0;
        let mut next_switch = sim.world.time();
        let mut free_chain_steps = 0;
        let measured_before = sim.world.clearance_measurements();
        let start = Instant::now();
        for _ in 0..steps {
            if sim.world.time() >= next_switch {
                let traj = if leg % 2 == 0 {
                    there.clone()
                } else {
                    back.clone()
                };
                next_switch = sim.world.time() + traj.duration() + 0.05;
                if let Some(arm) = &mut sim.arm {
                    arm.follow(&sim.world, traj);
                }
                leg += 1;
            }
            if sim.world.chain_substeps() < spec.physics.solver_iterations {
                free_chain_steps += 1;
            }
            sim.step();
        }
        let steps_per_s = steps as f64 / start.elapsed().as_secs_f64();
        Ok(PhysicsRun {
            steps_per_s,
            awake_at_end: awake(&sim),
            free_chain_steps,
            clearance_measurements: sim.world.clearance_measurements() - measured_before,
        })
    };
    let sleeping = match runs {
        SleepRuns::Both | SleepRuns::On => Some(run(true)?),
        SleepRuns::Off => None,
    };
    let no_sleep = match runs {
        SleepRuns::Both | SleepRuns::Off => Some(run(false)?),
        SleepRuns::On => None,
    };
    Ok(PhysicsBench {
        solver_iterations: spec.physics.solver_iterations,
        free_chain_iterations: spec.physics.free_chain_substeps(),
        scene: spec.name,
        bodies,
        timestep,
        steps,
        sleeping,
        no_sleep,
    })
}

/// IK accuracy and speed over random reachable poses.
#[derive(Clone, Debug, Serialize)]
pub struct IkBench {
    /// Poses tried (FK of random in-limit joints).
    pub poses: usize,
    /// Solved to 0.1 mm and 1 mrad.
    pub solved: usize,
    /// Median solve time (µs).
    pub median_us: f64,
    /// 95th-percentile solve time (µs).
    pub p95_us: f64,
}

/// Runs IK on `poses` random reachable poses from a fixed start configuration.
pub fn ik_bench(assets: &Path, poses: usize, seed: u64) -> anyhow::Result<IkBench> {
    use rand::{RngExt, SeedableRng};
    let model = stovsg_robot::RobotModel::xarm6(assets)?;
    let kin = stovsg_robot::Kinematics::new(&model);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let current = stovsg_robot::SkillConfig::default().home;
    let mut times = Vec::with_capacity(poses);
    let mut solved = 0;
    for _ in 0..poses {
        let q: Vec<f64> = kin
            .joints()
            .iter()
            .map(|j| rng.random_range(j.lower.max(-3.1)..j.upper.min(3.1)))
            .collect();
        let target = kin.fk(&q)?;
        let t = Instant::now();
        let r = kin.ik(&target, &current);
        times.push(t.elapsed().as_secs_f64() * 1e6);
        if let Ok(sol) = r {
            let (dp, da) = stovsg_robot::pose_error(&kin.fk(&sol)?, &target);
            if dp <= 1e-4 && da <= 1e-3 {
                solved += 1;
            }
        }
    }
    times.sort_by(f64::total_cmp);
    let at = |p: f64| times[((times.len() - 1) as f64 * p) as usize];
    Ok(IkBench {
        poses,
        solved,
        median_us: at(0.5),
        p95_us: at(0.95),
    })
}

/// Perception speed.
#[derive(Clone, Debug, Serialize)]
pub struct GraphBench {
    /// Tracks and detections per frame in the update benchmark.
    pub objects: usize,
    /// Median time of one graph update (association + spatial edges) for `objects` detections (ms).
    pub update_ms: f64,
    /// Median time to lift every mask of a rendered 640×480 tabletop frame, the depth filter on
    /// (the default configuration) (ms).
    pub lift_frame_ms: f64,
    /// The same with the depth filter off (ms): the filter's own cost is the difference.
    pub lift_frame_unfiltered_ms: f64,
    /// Masks lifted in that frame.
    pub lifted_masks: usize,
    /// Median time of one 100×100 assignment on the stored scipy reference matrices (µs).
    pub assignment_100_us: f64,
}

/// The median of `v` (NaN when empty).
pub(crate) fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The first frame of `scene` (after 0.3 s of physics, sensor noise on) and the ground-truth
/// mask of every instance in it but the background and the table.
pub(crate) fn object_masks(
    scene: &Path,
) -> anyhow::Result<(
    stovsg_perception::RgbdFrame,
    Vec<stovsg_perception::lifting::Mask>,
)> {
    use stovsg_perception::lifting::Mask;
    let spec = Scene::load(scene)?;
    let mut sim = SimScene::new(&spec)?;
    sim.step_until(0.3);
    let mut r = Renderer::new(spec.camera.intrinsics)?;
    let sensor =
        stovsg_sim::RgbdSensor::new(spec.camera, stovsg_sim::SensorNoise::default(), spec.seed);
    let frame = sensor.capture(&mut r, &sim.world, 0)?;
    let ids = frame.ids.clone().unwrap_or_default();
    let k = frame.intrinsics;
    let masks = Mask::all_from_ids(&ids, k.width, k.height)
        .into_iter()
        .filter(|(id, _)| *id > 1)
        .map(|(_, m)| m)
        .collect();
    Ok((frame, masks))
}

/// The assignment reference cases (scipy's answers to seeded cost matrices).
const LSAP_REFERENCE: &str = include_str!("../../perception/tests/data/lsap_reference.json");

/// Times the graph update for 50 objects, lifting a frame, and a 100×100 assignment.
pub fn graph_bench(scene: &Path) -> anyhow::Result<GraphBench> {
    use rand::{RngExt, SeedableRng};
    use stovsg_perception::assignment::{CostMatrix, solve};
    use stovsg_perception::frame_graph::Node;
    use stovsg_perception::lifting::{LiftConfig, lift};
    use stovsg_perception::pipeline::spatial_edges;
    use stovsg_perception::spatial::SpatialConfig;
    use stovsg_perception::tracking::{Observation, TrackId, Tracker, TrackerConfig};
    // Graph update: 50 objects jittering a little each frame, 300 frames.
    let objects = 50;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let base: Vec<Observation> = (0..objects)
        .map(|k| Observation {
            label: format!("class{}", k % 12),
            centroid: glam::Vec3::new(
                rng.random_range(0.2..0.8),
                rng.random_range(-0.4..0.4),
                0.05,
            ),
            size: glam::Vec3::splat(0.06),
            f_img: (0..64).map(|_| rng.random_range(0.0f32..1.0)).collect(),
            bbox: [0; 4],
        })
        .collect();
    let cam = stovsg_perception::Pose::look_at(
        glam::Vec3::new(1.5, 0.3, 1.0),
        glam::Vec3::new(0.4, 0.0, 0.1),
        glam::Vec3::Z,
    )
    .ok_or_else(|| anyhow::anyhow!("camera"))?;
    let mut tracker = Tracker::new(TrackerConfig::default());
    let mut times = Vec::new();
    for f in 0..300u64 {
        let obs: Vec<Observation> = base
            .iter()
            .map(|o| Observation {
                centroid: o.centroid
                    + glam::Vec3::new(
                        rng.random_range(-0.003..0.003),
                        rng.random_range(-0.003..0.003),
                        0.0,
                    ),
                ..o.clone()
            })
            .collect();
        let t = Instant::now();
        let a = tracker.update(f, f as f64 / 30.0, &obs)?;
        let nodes: Vec<Node> = obs
            .iter()
            .zip(&a.tracks)
            .map(|(o, tr)| Node {
                track: *tr,
                label: o.label.clone(),
                score: 1.0,
                bbox: [0; 4],
                centroid: o.centroid,
                size: o.size,
                footprint: None,
                points: vec![],
                f_img: o.f_img.clone(),
                colour: None,
                f_txt: vec![],
                observed_at: 0.0,
                gt_id: None,
            })
            .collect();
        std::hint::black_box(spatial_edges(&nodes, &cam, &SpatialConfig::default()));
        times.push(t.elapsed().as_secs_f64() * 1e3);
        std::hint::black_box(TrackId(0));
    }
    let update_ms = median(times);
    // Lifting: every object mask of the standard scene, ideal render with noise.
    let (frame, masks) = object_masks(scene)?;
    let lift_ms = |cfg: LiftConfig| {
        let times = (0..30)
            .map(|_| {
                let t = Instant::now();
                for m in &masks {
                    let _ = std::hint::black_box(lift(&frame, m, &cfg));
                }
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        median(times)
    };
    let lift_frame_ms = lift_ms(LiftConfig::default());
    let lift_frame_unfiltered_ms = lift_ms(LiftConfig {
        depth_median: 0,
        ..LiftConfig::default()
    });
    // Assignment on the stored 100×100 reference matrices (the ones `scripts/bench_scipy_lsap.py`
    // times scipy on), built into the binary so the benchmark runs from anywhere.
    let v: serde_json::Value = serde_json::from_str(LSAP_REFERENCE)?;
    let mut times = Vec::new();
    for c in v["cases"]
        .as_array()
        .into_iter()
        .flatten()
        .filter(|c| c["rows"] == 100 && c["cols"] == 100)
    {
        let cost: Vec<f64> = serde_json::from_value(c["cost"].clone())?;
        let m = CostMatrix::new(100, 100, cost)?;
        for _ in 0..50 {
            let t = Instant::now();
            std::hint::black_box(solve(&m)?);
            times.push(t.elapsed().as_secs_f64() * 1e6);
        }
    }
    Ok(GraphBench {
        objects,
        update_ms,
        lift_frame_ms,
        lift_frame_unfiltered_ms,
        lifted_masks: masks.len(),
        assignment_100_us: median(times),
    })
}

/// `stovsg bench xarm`: the xArm driver against the emulator on loopback.
#[derive(Clone, Debug, Serialize)]
pub struct XArmBench {
    /// Median round trip of GET_STATE through the driver and emulator (µs).
    pub round_trip_us: f64,
    /// 95th percentile of it (µs).
    pub round_trip_p95_us: f64,
    /// Report frames the driver received per second.
    pub report_hz: f64,
    /// Pick-and-place trials run each way.
    pub trials: usize,
    /// Successes on the simulated arm directly.
    pub direct_successes: usize,
    /// Successes through TCP (driver + emulator).
    pub tcp_successes: usize,
    /// Trials whose outcome (success or failure cause) differs between the two.
    pub differing_outcomes: usize,
    /// Emulator time scale of the TCP trials.
    pub time_scale: f64,
    /// Wall seconds per trial, direct.
    pub direct_s_per_trial: f64,
    /// Wall seconds per trial, through TCP.
    pub tcp_s_per_trial: f64,
    /// Simulated seconds per trial, direct.
    pub direct_sim_s_per_trial: f64,
    /// Simulated seconds per trial, through TCP (point-to-point segments, polling).
    pub tcp_sim_s_per_trial: f64,
}

/// Times request round trips and runs `trials` pick-and-place trials both ways.
pub fn xarm_bench(assets: &Path, trials: usize, time_scale: f64) -> anyhow::Result<XArmBench> {
    use stovsg_robot::xarm::command::Command;
    use stovsg_robot::xarm::driver::MotionMode;
    use stovsg_robot::xarm::{DriverConfig, XArmDriver};
    use stovsg_robot_sim::pick_bench;
    use stovsg_robot_sim::xarm::pick::trial_through_emulator;
    use stovsg_robot_sim::xarm::{Controller, Emulator, EmulatorConfig};
    let model = stovsg_robot::RobotModel::xarm6(assets)?;
    let c = Controller::from_scene(&assets.join("scenes/tabletop.toml"))?;
    let em = Emulator::start(
        c,
        &EmulatorConfig {
            port: 0,
            report_port: 0,
            ..EmulatorConfig::default()
        },
    )?;
    let mut d = XArmDriver::connect(
        DriverConfig {
            port: em.command_addr.port(),
            report_port: em.report_addr.port(),
            ..DriverConfig::new("127.0.0.1")
        },
        &model,
    )?;
    let mut times = Vec::new();
    for _ in 0..1000 {
        let t = Instant::now();
        d.call(&Command::GetState)?;
        times.push(t.elapsed().as_secs_f64() * 1e6);
    }
    times.sort_by(f64::total_cmp);
    let round_trip_us = times[times.len() / 2];
    let round_trip_p95_us = times[times.len() * 95 / 100];
    // Report rate: frames counted over two seconds.
    let n0 = d.report_frames();
    std::thread::sleep(std::time::Duration::from_secs(2));
    let frames = (d.report_frames() - n0) as f64 / 2.0;
    drop(d);
    drop(em);
    let t = Instant::now();
    let direct = pick_bench::run(assets, trials, 1, |_| {})?;
    let direct_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let tcp = pick_bench::run_with(
        assets,
        trials,
        1,
        |_| {},
        |trial, model| trial_through_emulator(trial, model, time_scale, MotionMode::PointToPoint),
    )?;
    let tcp_s = t.elapsed().as_secs_f64();
    let mean_sim = |r: &pick_bench::PickReport| {
        r.results.iter().map(|t| t.sim_time).sum::<f64>() / r.results.len().max(1) as f64
    };
    let differing = direct
        .results
        .iter()
        .zip(&tcp.results)
        .filter(|(a, b)| a.success != b.success || a.failure != b.failure)
        .count();
    Ok(XArmBench {
        round_trip_us,
        round_trip_p95_us,
        report_hz: frames,
        trials,
        direct_successes: direct.successes,
        tcp_successes: tcp.successes,
        differing_outcomes: differing,
        time_scale,
        direct_s_per_trial: direct_s / trials.max(1) as f64,
        tcp_s_per_trial: tcp_s / trials.max(1) as f64,
        direct_sim_s_per_trial: mean_sim(&direct),
        tcp_sim_s_per_trial: mean_sim(&tcp),
    })
}

/// Closed-loop episodes on one thread: real-time factor and where the time goes.
#[derive(Clone, Debug, Serialize)]
pub struct EpisodeBench {
    /// Scenario name.
    pub scenario: String,
    /// Episodes run.
    pub runs: usize,
    /// Episodes per minute on one core.
    pub episodes_per_minute_one_core: f64,
    /// Median real-time factor (simulated over wall time).
    pub real_time_factor_median: f64,
    /// Simulated seconds per episode.
    pub simulated_s_per_episode: f64,
    /// Wall seconds per episode.
    pub wall_s_per_episode: f64,
    /// Share of the wall time in physics, rendering, perception and planning.
    pub share: EpisodeShare,
    /// Wall seconds per part, summed over the runs, with the parts' own parts.
    pub profile: crate::metrics::Profile,
}

/// Where an episode's wall time goes (shares of the total).
#[derive(Clone, Debug, Serialize)]
pub struct EpisodeShare {
    /// Physics steps.
    pub physics: f64,
    /// Rendering frames.
    pub rendering: f64,
    /// Perception (the ST-OVSG update).
    pub perception: f64,
    /// Planning.
    pub planning: f64,
}

/// Runs `runs` episodes of `scenario` (seeds from the scenario's, one after another) with the
/// latency-aware planner; `full_frames` draws every frame in full (no compositing).
pub fn episode_bench(
    scenario: &Path,
    runs: usize,
    encoders: &stovsg_perception::learned::Encoders,
    full_frames: bool,
) -> anyhow::Result<EpisodeBench> {
    use crate::episode::{EpisodeSpec, PlannerChoice, run_episode};
    let s = std::sync::Arc::new(crate::scenario::Scenario::load(scenario)?);
    let runs = runs.max(1);
    let mut total = crate::metrics::Profile::default();
    let mut rtf = Vec::new();
    let t0 = Instant::now();
    for k in 0..runs {
        let o = run_episode(&EpisodeSpec {
            scenario: s.clone(),
            planner: PlannerChoice::Grounded,
            latency: None,
            seed: Some(s.file.scenario.seed + k as u64),
            index: k,
            record: None,
            encoders: encoders.clone(),
            detector: Default::default(),
            rerun: None,
            bag: None,
            full_frames,
        });
        if !o.record.metrics.success {
            tracing::warn!(
                "run {k}: {} ({:?})",
                o.record.metrics.outcome.name(),
                o.record.metrics.outcome_detail
            );
        }
        rtf.push(o.profile.sim_time / o.profile.total.max(1e-9));
        total.add(&o.profile);
    }
    let wall = t0.elapsed().as_secs_f64();
    let share = |x: f64| x / total.total.max(1e-9);
    Ok(EpisodeBench {
        scenario: s.file.scenario.name.clone(),
        runs,
        episodes_per_minute_one_core: runs as f64 / wall * 60.0,
        real_time_factor_median: median(rtf),
        simulated_s_per_episode: total.sim_time / runs as f64,
        wall_s_per_episode: total.total / runs as f64,
        share: EpisodeShare {
            physics: share(total.physics),
            rendering: share(total.rendering),
            perception: share(total.perception),
            planning: share(total.planning),
        },
        profile: total,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tabletop() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/scenes/tabletop.toml")
    }

    /// With sleeping on, what the benchmark's steps pay for at the end is the moving arm alone:
    /// every resting object asleep, no contact left to solve, every arm link awake.
    #[test]
    fn with_sleeping_on_only_the_moving_arm_is_awake() {
        let b = physics_bench(&tabletop(), 1500, SleepRuns::On, None).unwrap();
        assert_eq!(
            (b.solver_iterations, b.free_chain_iterations),
            (4, 1),
            "the defaults"
        );
        assert!(b.no_sleep.is_none());
        let run = b.sleeping.unwrap();
        assert!(run.steps_per_s > 0.0);
        // The arm passes near nothing and nothing else is awake: the free count almost all along.
        assert!(
            run.free_chain_steps >= b.steps * 9 / 10,
            "free on {} of {} steps",
            run.free_chain_steps,
            b.steps
        );
        // Its 9 links' clearances are bounded by their motion between measurements: measured
        // on a small part of the link-steps (about 1 in 15 here), not on every one.
        assert!(
            run.clearance_measurements > 0 && run.clearance_measurements < 9 * b.steps as u64 / 4,
            "measured {} times in {} steps",
            run.clearance_measurements,
            b.steps
        );
        let a = run.awake_at_end;
        assert_eq!(a.awake_arm_links, 9, "{a:?}");
        assert_eq!(a.awake_bodies, a.awake_arm_links, "{a:?}");
        assert_eq!(a.awake_contact_pairs, 0, "{a:?}");
        assert!(a.dynamic_bodies >= a.awake_bodies + 20, "{a:?}");
    }

    /// With sleeping off every dynamic body stays awake, and the resting objects' contacts
    /// with the table stay in the solver.
    #[test]
    fn with_sleeping_off_every_body_stays_awake() {
        let b = physics_bench(&tabletop(), 1500, SleepRuns::Off, Some(4)).unwrap();
        assert_eq!(b.free_chain_iterations, 4);
        assert!(b.sleeping.is_none());
        let run = b.no_sleep.unwrap();
        assert_eq!(run.free_chain_steps, 0, "4 substeps is the full count");
        let a = run.awake_at_end;
        assert_eq!(a.awake_bodies, a.dynamic_bodies, "{a:?}");
        assert_eq!(a.awake_arm_links, 9, "{a:?}");
        assert!(a.awake_contact_pairs >= 20, "{a:?}");
    }

    #[test]
    fn a_free_chain_count_outside_the_scenes_solver_iterations_is_refused() {
        for n in [0, 5] {
            let err = physics_bench(&tabletop(), 10, SleepRuns::On, Some(n))
                .unwrap_err()
                .to_string();
            assert!(
                err.contains("--free-chain-iterations must be in 1..=4"),
                "{err}"
            );
        }
    }
}
