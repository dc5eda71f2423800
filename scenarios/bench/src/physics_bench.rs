//! `bench physics`: steps per second of the standard scene with the arm moving, with Rapier's
//! sleeping on and off, and what is still awake at the end.

use std::path::Path;
use std::time::Instant;

use serde::Serialize;
use stovsg_robot_sim::SimScene;
use stovsg_sim::Scene;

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
    /// ([`stovsg_sim::chain_clearance::ChainClearance`]).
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

#[cfg(test)]
mod tests {
    use super::*;

    fn tabletop() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/tabletop.toml")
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
