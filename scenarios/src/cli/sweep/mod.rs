//! `stovsg sweep`: a suite of episodes in parallel, written as per-episode JSON lines, summaries
//! and plots, with the suite's gate. The options are here; `run.rs` runs a sweep (fresh, or
//! resumed from its folder's own command line) through `stovsg_sweep` and prints it.

use std::path::PathBuf;

use anyhow::{Result, bail};
use stovsg_sweep::suite;

use super::Globals;
use super::common::{PlannerKind, SceneModelArg};

mod run;

pub(crate) use run::execute;

/// How the robot estimates the clocks' offset.
#[derive(Clone, Copy, clap::ValueEnum)]
enum Sync {
    /// NTP-style probes over the link.
    Ntp,
    /// None: the clocks are taken to agree.
    None,
}

/// Options of `sweep`.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// A built-in suite name (`ci`, `smoke`), a suite file, or a folder of scenario files.
    #[arg(long, required_unless_present = "resume")]
    suite: Option<String>,
    /// Planners, comma-separated (default: the suite's).
    #[arg(long, value_delimiter = ',', value_enum)]
    planners: Option<Vec<PlannerKind>>,
    /// One-way latencies (s), comma-separated, replacing the suite's (controls keep theirs).
    #[arg(long, value_delimiter = ',')]
    latencies: Option<Vec<f64>>,
    /// Episode seeds per scenario × latency × planner (default: the suite's).
    #[arg(long)]
    seeds: Option<u32>,
    /// An axis over the detector's time per frame (s, comma-separated; 0 is free): every
    /// scenario runs at each (frames arriving while it is busy are dropped).
    #[arg(long, value_delimiter = ',')]
    detector_times: Option<Vec<f64>>,
    /// An axis over the clocks' offset (operator minus robot, s, comma-separated).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    clock_offsets: Option<Vec<f64>>,
    /// How the robot estimates the offset on the clock axes: `ntp` (probes over the link) or
    /// `none`.
    #[arg(long, value_enum)]
    clock_sync: Option<Sync>,
    /// An axis over the operator clock's drift (ppm, comma-separated).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    clock_drifts: Option<Vec<f64>>,
    /// An axis over the link's jitter (s, comma-separated): both directions uniform around the
    /// sweep's latency, the mean kept (the jitter at most twice the latency).
    #[arg(long, value_delimiter = ',')]
    link_jitters: Option<Vec<f64>>,
    /// Parallel episodes (default: the number of cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Run only shard i of n (`i/n`, 0-based): every n-th episode from the i-th.
    #[arg(long)]
    shard: Option<stovsg_sweep::Shard>,
    /// Output folder.
    #[arg(long, required_unless_present = "resume")]
    out: Option<PathBuf>,
    /// Go on with the sweep whose output folder this is (killed part-way): its own command line
    /// (from `sweep.json`) runs the episodes `episodes.jsonl` does not hold yet.
    #[arg(long, conflicts_with_all = ["suite", "out"])]
    resume: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
    /// Exit non-zero when the suite's gate fails.
    #[arg(long)]
    assert: bool,
    /// OpenAI-compatible base URL for the `lvlm` and `lvlm-raw` planners (default
    /// `STOVSG_LVLM_URL` or http://127.0.0.1:8000/v1).
    #[arg(long)]
    lvlm_url: Option<String>,
    /// Model name for the `lvlm` and `lvlm-raw` planners (default `STOVSG_LVLM_MODEL`).
    #[arg(long)]
    lvlm_model: Option<String>,
    #[command(flatten)]
    detector: super::common::DetectorOpts,
    /// What the skills check their moves against, in every episode: `perceived` (the robot's
    /// scene graph at execution start) or `none` (default: each scenario's `[skills]
    /// scene_model`).
    #[arg(long, value_parser = SceneModelArg::parser(&["perceived", "none"]))]
    pub scene_model: Option<SceneModelArg>,
    /// Write Rerun recordings (`<index>.rrd`, the index of `episodes.jsonl`) into this folder.
    #[arg(long)]
    rerun_dir: Option<PathBuf>,
    /// Which recordings to keep: `failures` (the default) or `all`.
    #[arg(long, value_enum, default_value = "failures")]
    rerun_keep: Keep,
}

/// Which Rerun recordings a sweep keeps.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Keep {
    /// Only the episodes that did not succeed.
    Failures,
    /// Every episode.
    All,
}

/// Runs the sweep and writes its outputs; prints the summary and checks the gate.
pub(super) fn run(a: Args, g: &Globals) -> Result<()> {
    let swept = run::execute(&a, g)?;
    if a.assert && !swept.summary.gate_pass {
        bail!(
            "the gate of suite `{}` failed (see {})",
            swept.suite.name,
            a.out().join("summary.md").display()
        );
    }
    Ok(())
}

impl Args {
    /// The output folder.
    pub(crate) fn out(&self) -> PathBuf {
        match (&self.out, &self.resume) {
            (Some(o), _) | (None, Some(o)) => o.clone(),
            (None, None) => PathBuf::from("out"),
        }
    }
}

impl Args {
    /// The suite's overrides these options give.
    fn overrides(&self) -> Result<suite::Overrides> {
        Ok(suite::Overrides {
            planners: self
                .planners
                .as_ref()
                .map(|ps| ps.iter().map(|p| p.name().to_string()).collect()),
            latencies: self.latencies.clone(),
            seeds: self.seeds,
            detector_times: self.detector_times.clone(),
            clock_offsets: self.clock_offsets.clone(),
            clock_sync: self.clock_sync.map(|s| match s {
                Sync::Ntp => stovsg_latency::SyncMode::Ntp,
                Sync::None => stovsg_latency::SyncMode::None,
            }),
            clock_drifts: self.clock_drifts.clone(),
            link_jitters: self.link_jitters.clone(),
            detector: Some(self.detector.choice()?),
            rerun_dir: self.rerun_dir.clone(),
            scene_model: self.scene_model.and_then(SceneModelArg::source),
        })
    }
}
