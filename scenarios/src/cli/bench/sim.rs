//! `bench render`, `bench physics` and `bench pick`: the simulator's figures.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};

use crate::cli::common::assets_root;

/// Physics steps per second with the arm moving, with sleeping on and off.
pub(super) fn physics(
    scene: &Path,
    steps: u32,
    runs: stovsg_bench::SleepRuns,
    free_chain_iterations: Option<usize>,
    json: bool,
) -> Result<()> {
    let b = stovsg_bench::physics_bench(scene, steps.max(1), runs, free_chain_iterations)?;
    if json {
        outln!("{}", serde_json::to_string(&b)?);
    } else {
        outln!(
            "physics: scene `{}`, {} bodies, dt {:.5} s, {} steps with the arm moving, {} substeps in contact, {} for the arm near nothing",
            b.scene,
            b.bodies,
            b.timestep,
            b.steps,
            b.solver_iterations,
            b.free_chain_iterations
        );
        for (name, run) in [("sleeping on", &b.sleeping), ("sleeping off", &b.no_sleep)] {
            if let Some(r) = run {
                let a = &r.awake_at_end;
                outln!(
                    "  {name}: {:.0} steps/s; the arm on its free substeps in {} of {} steps; its links' clearance measured {} times; awake at the end: {} of {} dynamic bodies ({} of them the arm's links), {} touching contact pairs with a body awake",
                    r.steps_per_s,
                    r.free_chain_steps,
                    b.steps,
                    r.clearance_measurements,
                    a.awake_bodies,
                    a.dynamic_bodies,
                    a.awake_arm_links,
                    a.awake_contact_pairs
                );
            }
        }
    }
    Ok(())
}

pub(super) fn render(scene: PathBuf, frames: u32, json: bool) -> Result<()> {
    if frames == 0 {
        bail!("--frames must be at least 1");
    }
    let b = stovsg_bench::render_bench(&scene, frames)?;
    if json {
        outln!("{}", serde_json::to_string(&b)?);
        return Ok(());
    }
    outln!(
        "renderer on {} ({}, {}), scene `{}` with {} instances",
        b.adapter.name,
        b.adapter.backend,
        b.adapter.device_type,
        b.scene,
        b.instances
    );
    outln!("{:>10} {:>10} {:>12}", "size", "frames/s", "median ms");
    for r in &b.results {
        outln!(
            "{:>10} {:>10.1} {:>12.2}",
            format!("{}x{}", r.width, r.height),
            r.fps,
            r.median_ms
        );
    }
    Ok(())
}

pub(super) fn pick(
    trials: usize,
    seed: u64,
    options: stovsg_robot_sim::pick_bench::PickOptions,
    json: bool,
) -> Result<()> {
    if trials == 0 {
        bail!("--trials must be at least 1");
    }
    let bar = ProgressBar::new(trials as u64).with_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} trials {elapsed}")
            .context("progress bar template")?,
    );
    let r =
        stovsg_robot_sim::pick_bench::run_options(&assets_root()?, trials, seed, options, |n| {
            bar.set_position(n as u64)
        })?;
    bar.finish_and_clear();
    if json {
        outln!("{}", serde_json::to_string(&r)?);
        return Ok(());
    }
    outln!(
        "pick-and-place: {}/{} succeeded ({:.1} %), largest slip in transport {:.1} mm, {:.1} other objects on the table per trial",
        r.successes,
        r.trials,
        100.0 * r.success_rate,
        1e3 * r.max_slip,
        r.mean_distractors
    );
    for (cause, n) in &r.failures {
        outln!("  {n:>4} × {cause}");
    }
    if options.scene_model {
        outln!(
            "scene model checks: {} trials abstained before a move that would collide; {} that acted disturbed another object > 1 cm; one move's check {:.2} ms median, {:.2} ms 95th percentile",
            r.abstentions,
            r.collateral,
            1e3 * r.check_time_median,
            1e3 * r.check_time_p95
        );
        let avoided: Vec<String> = r
            .avoided
            .iter()
            .map(|(skill, n)| format!("{skill} in {n}"))
            .collect();
        outln!(
            "collisions avoided by another way (trials): {}",
            if avoided.is_empty() {
                "none".to_string()
            } else {
                avoided.join(", ")
            }
        );
        outln!(
            "planning time per skill and trial (checks and searches), median / 95th percentile:"
        );
        for (skill, p) in &r.planning {
            outln!(
                "  {skill:<10} {:>7.2} ms / {:>7.2} ms ({} trials)",
                1e3 * p.median,
                1e3 * p.p95,
                p.count
            );
        }
    } else {
        outln!(
            "{} trials that acted disturbed another object > 1 cm",
            r.collateral
        );
    }
    let pct = |t: &stovsg_robot_sim::pick_bench::Tally| {
        format!(
            "{}/{} ({:.1} %)",
            t.successes,
            t.trials,
            100.0 * t.successes as f64 / t.trials.max(1) as f64
        )
    };
    outln!(
        "by grasp width (wide-ish: {:.0} mm or more across the narrower side, of the 85 mm stroke):",
        1e3 * stovsg_robot_sim::pick_bench::WIDE_FROM
    );
    for (w, t) in &r.by_width {
        outln!("  {w:<10} {}", pct(t));
    }
    outln!("by object:");
    for (o, t) in &r.by_object {
        outln!("  {o:<14} {}", pct(t));
    }
    Ok(())
}
