//! `bench xarm`, `bench soak` and `bench ik`: the robot's figures.

use anyhow::{Result, bail};
use indicatif::{ProgressBar, ProgressStyle};

use crate::cli::common::assets_root;

/// IK success rate and solve time over random reachable poses.
pub(super) fn ik(poses: usize, seed: u64, json: bool) -> Result<()> {
    let b = stovsg_bench::ik_bench(&assets_root()?, poses.max(1), seed)?;
    if json {
        outln!("{}", serde_json::to_string(&b)?);
    } else {
        outln!(
            "IK: {}/{} solved to 0.1 mm / 1 mrad; median {:.0} µs, p95 {:.0} µs",
            b.solved,
            b.poses,
            b.median_us,
            b.p95_us
        );
    }
    Ok(())
}

pub(super) fn xarm(trials: usize, time_scale: f64, json: bool) -> Result<()> {
    let b = stovsg_bench::xarm_bench(&assets_root()?, trials.max(1), time_scale)?;
    if json {
        outln!("{}", serde_json::to_string(&b)?);
        return Ok(());
    }
    outln!(
        "xArm driver <-> emulator on loopback: GET_STATE round trip median {:.0} µs (p95 {:.0} µs); {:.0} report frames/s",
        b.round_trip_us,
        b.round_trip_p95_us,
        b.report_hz
    );
    outln!(
        "pick and place, {} trials: direct {} ok ({:.1} s simulated, {:.2} s wall each), through TCP {} ok ({:.1} s simulated, {:.2} s wall each at time scale {}); {} outcomes differ",
        b.trials,
        b.direct_successes,
        b.direct_sim_s_per_trial,
        b.direct_s_per_trial,
        b.tcp_successes,
        b.tcp_sim_s_per_trial,
        b.tcp_s_per_trial,
        b.time_scale,
        b.differing_outcomes
    );
    Ok(())
}

pub(super) fn soak(
    cfg: &stovsg_bench::soak::SoakConfig,
    slack: Option<f64>,
    json: bool,
) -> Result<()> {
    let bar = ProgressBar::new((cfg.seconds * 10.0) as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {elapsed}/{duration} {msg}")
            .expect("a valid template"),
    );
    let r = stovsg_bench::soak::run(&assets_root()?, cfg, |s| {
        bar.set_position((s.t * 10.0) as u64);
        bar.set_message(format!(
            "{} cycles, {:.1} MiB, {} threads, {} fds",
            s.cycles, s.rss_mib, s.threads, s.fds
        ));
    })?;
    bar.finish_and_clear();
    if json {
        outln!("{}", serde_json::to_string(&r)?);
    } else {
        outln!(
            "xArm soak, {:.0} s: {} driver and {} SDK cycles (connect, move there and back, disconnect), {} failed",
            r.seconds,
            r.driver_cycles,
            r.sdk_cycles,
            r.failures.len()
        );
        outln!("| sample | t (s) | cycles | resident (MiB) | threads | fds |");
        outln!("|---|---|---|---|---|---|");
        for (name, s) in [("first", r.first), ("middle", r.middle), ("last", r.last)] {
            outln!(
                "| {name} | {:.0} | {} | {:.1} | {} | {} |",
                s.t,
                s.cycles,
                s.rss_mib,
                s.threads,
                s.fds
            );
        }
        outln!(
            "peak: {:.1} MiB, {} threads",
            r.peak_rss_mib,
            r.peak_threads
        );
        for f in &r.failures {
            outln!("failed: {f}");
        }
    }
    if let Some(slack) = slack
        && let Some(why) = r.not_flat(slack)
    {
        bail!("the soak is not flat: {why}");
    }
    Ok(())
}
