//! `stovsg bench render`: frames per second of the renderer, all three images read back.

use std::path::Path;
use std::time::Instant;

use serde::Serialize;
use stovsg_perception::{Intrinsics, Resolution};
use stovsg_robot::SimScene;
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

/// Physics throughput.
#[derive(Clone, Debug, Serialize)]
pub struct PhysicsBench {
    /// Scene stepped.
    pub scene: String,
    /// Rigid bodies in the world (objects, table, robot links).
    pub bodies: usize,
    /// Fixed step (s).
    pub timestep: f64,
    /// Steps timed.
    pub steps: u32,
    /// Steps per second with Rapier's sleeping on (resting objects sleep; the arm never does).
    pub steps_per_s: f64,
    /// Steps per second with sleeping off for every body.
    pub steps_per_s_no_sleep: f64,
}

/// Steps the standard scene with the arm moving back and forth between two poses.
pub fn physics_bench(scene: &Path, steps: u32) -> anyhow::Result<PhysicsBench> {
    use stovsg_robot::trajectory::joint_move;
    let spec = Scene::load(scene)?;
    let run = |sleep: bool| -> anyhow::Result<(f64, usize, f64)> {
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
        let bodies = sim.world.physics().bodies.len();
        let dt = sim.world.timestep();
        // Let objects settle first, then time `steps` steps with the arm moving all along.
        sim.step_until(0.5);
        let mut leg = 0;
        let mut next_switch = sim.world.time();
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
            sim.step();
        }
        Ok((steps as f64 / start.elapsed().as_secs_f64(), bodies, dt))
    };
    let (with_sleep, bodies, dt) = run(true)?;
    let (no_sleep, _, _) = run(false)?;
    Ok(PhysicsBench {
        scene: spec.name,
        bodies,
        timestep: dt,
        steps,
        steps_per_s: with_sleep,
        steps_per_s_no_sleep: no_sleep,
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
