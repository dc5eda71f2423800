//! `stovsg bench …`: the benchmarks behind BENCHMARKS.md. This file dispatches; the options are in
//! `options.rs`, the printing in `episode.rs`, `sim.rs` (render, physics, pick), `robot.rs` (xArm,
//! soak, IK) and `perception.rs` (graph, encoders); the work is `stovsg_bench`'s.

use anyhow::Result;

use super::Globals;
use super::common::{SceneModelArg, or_builtin};

mod episode;
mod options;
mod perception;
mod robot;
mod sim;

pub(crate) use options::Command;
use options::{ClutterArg, SleepingArg, TABLETOP};

/// Runs a benchmark and prints its figures.
pub(crate) fn run(c: Command, g: &Globals) -> Result<()> {
    match c {
        Command::Render {
            scene,
            frames,
            json,
        } => sim::render(or_builtin(scene, TABLETOP)?, frames, json),
        Command::Episode {
            scenario,
            runs,
            profile,
            full_frames,
            json,
        } => {
            let path = or_builtin(scenario, "scenarios/occlusion_after_command.toml")?;
            episode::episode(&path, runs, profile, full_frames, json, g)
        }
        Command::Pick {
            trials,
            seed,
            clutter,
            scene_model,
            json,
        } => {
            use stovsg_robot_sim::pick_bench::{Clutter, PickOptions};
            let options = PickOptions {
                clutter: match clutter {
                    ClutterArg::Sparse => Clutter::Sparse,
                    ClutterArg::Dense => Clutter::Dense,
                },
                scene_model: matches!(scene_model, SceneModelArg::Truth),
            };
            sim::pick(trials, seed, options, json)
        }
        Command::Physics {
            scene,
            steps,
            sleeping,
            free_chain_iterations,
            json,
        } => {
            let runs = match sleeping {
                SleepingArg::Both => stovsg_bench::SleepRuns::Both,
                SleepingArg::On => stovsg_bench::SleepRuns::On,
                SleepingArg::Off => stovsg_bench::SleepRuns::Off,
            };
            let scene = or_builtin(scene, TABLETOP)?;
            sim::physics(&scene, steps, runs, free_chain_iterations, json)
        }
        Command::Xarm {
            trials,
            time_scale,
            json,
        } => robot::xarm(trials, time_scale, json),
        Command::Soak {
            seconds,
            python,
            sdk_client,
            time_scale,
            assert,
            rss_slack,
            json,
        } => {
            let cfg = stovsg_bench::soak::SoakConfig {
                seconds,
                python,
                sdk_client,
                time_scale,
            };
            robot::soak(&cfg, assert.then_some(rss_slack), json)
        }
        Command::Encoders { scene, json } => {
            perception::encoders(or_builtin(scene, TABLETOP)?, json, g)
        }
        Command::Graph { scene, json } => perception::graph(&or_builtin(scene, TABLETOP)?, json),
        Command::Ik { poses, seed, json } => robot::ik(poses, seed, json),
    }
}
