//! `stovsg sweep`: a suite of episodes in parallel, written as per-episode JSON lines, summaries
//! and plots, with the suite's gate.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use stovsg_scenarios::journal::Journal;
use stovsg_scenarios::scenario::SceneModelSource;
use stovsg_scenarios::{suite, sweep};

use super::Globals;

/// `sweep --scene-model`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum SceneModelArg {
    /// The robot's scene graph at execution start.
    Perceived,
    /// Moves are not checked.
    None,
}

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
pub struct Args {
    /// A built-in suite name (`ci`, `smoke`), a suite file, or a folder of scenario files.
    #[arg(long, required_unless_present = "resume")]
    suite: Option<String>,
    /// Planners, comma-separated (default: the suite's).
    #[arg(long, value_delimiter = ',')]
    planners: Option<Vec<String>>,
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
    shard: Option<String>,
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
    #[arg(long, value_enum)]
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

/// A sweep that ran and wrote its outputs.
pub struct Swept {
    /// The suite, its episodes' specs by index.
    pub suite: suite::Suite,
    /// The records, sorted by index.
    pub records: Vec<stovsg_scenarios::metrics::EpisodeRecord>,
    /// Their summary.
    pub summary: sweep::Summary,
}

/// Runs the sweep and writes its outputs; prints the summary and checks the gate.
pub fn run(a: Args, g: &Globals) -> Result<()> {
    let swept = execute(&a, g)?;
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
    pub fn out(&self) -> PathBuf {
        match (&self.out, &self.resume) {
            (Some(o), _) | (None, Some(o)) => o.clone(),
            (None, None) => PathBuf::from("out"),
        }
    }
}

/// Runs the sweep of `a` (or goes on with the one `--resume` names), writes its outputs and prints
/// its summary.
pub fn execute(a: &Args, g: &Globals) -> Result<Swept> {
    let Some(dir) = &a.resume else {
        return execute_in(a, g, false);
    };
    let f = dir.join("sweep.json");
    let text = std::fs::read_to_string(&f).with_context(|| {
        format!(
            "{}: cannot read; is {} a sweep's folder?",
            f.display(),
            dir.display()
        )
    })?;
    let info: sweep::SweepInfo = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a sweep's info", f.display()))?;
    if info.command.is_empty() {
        bail!(
            "{}: no command line recorded (a sweep from before --resume existed)",
            f.display()
        );
    }
    let cli = <super::Cli as clap::Parser>::try_parse_from(
        std::iter::once("stovsg".to_string()).chain(info.command.iter().cloned()),
    )
    .with_context(|| {
        format!(
            "{}: its command line does not parse: {:?}",
            f.display(),
            info.command
        )
    })?;
    let args = match cli.command {
        super::Command::Sweep(a) => a,
        super::Command::Report(r) => r.into_sweep(),
        _ => bail!(
            "{}: not a sweep's command line: {:?}",
            f.display(),
            info.command
        ),
    };
    if args.out.as_deref() != Some(dir.as_path()) {
        tracing::warn!(
            "{} was written as {:?}; resuming it in place",
            dir.display(),
            args.out
        );
    }
    let args = Args {
        out: Some(dir.clone()),
        resume: None,
        ..args
    };
    execute_in(&args, &cli.globals, true)
}

/// Runs the sweep of `a`; with `resuming`, only the episodes its folder's journal lacks.
fn execute_in(a: &Args, g: &Globals, resuming: bool) -> Result<Swept> {
    let out = &a.out();
    let suite_name = a.suite.as_deref().unwrap_or_default();
    let overrides = suite::Overrides {
        planners: a.planners.clone(),
        latencies: a.latencies.clone(),
        seeds: a.seeds,
        detector_times: a.detector_times.clone(),
        clock_offsets: a.clock_offsets.clone(),
        clock_sync: a.clock_sync.map(|s| match s {
            Sync::Ntp => stovsg_scenarios::clock::SyncMode::Ntp,
            Sync::None => stovsg_scenarios::clock::SyncMode::None,
        }),
        clock_drifts: a.clock_drifts.clone(),
        link_jitters: a.link_jitters.clone(),
        detector: Some(a.detector.choice()?),
        rerun_dir: a.rerun_dir.clone(),
        scene_model: a.scene_model.map(|m| match m {
            SceneModelArg::Perceived => SceneModelSource::Perceived,
            SceneModelArg::None => SceneModelSource::None,
        }),
    };
    if let Some(d) = &a.rerun_dir {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    let mut suite = suite::load(suite_name, &overrides, &g.encoders()?)?;
    for e in &mut suite.episodes {
        if let stovsg_scenarios::episode::PlannerChoice::Lvlm(c)
        | stovsg_scenarios::episode::PlannerChoice::LvlmRaw(c) = &mut e.planner
        {
            if let Some(u) = &a.lvlm_url {
                c.base_url = u.clone();
            }
            if let Some(m) = &a.lvlm_model {
                c.model = m.clone();
            }
        }
    }
    let shard = match &a.shard {
        Some(s) => sweep::Shard::parse(s).map_err(anyhow::Error::msg)?,
        None => sweep::Shard::all(),
    };
    let jobs = a.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    let mut info = sweep::SweepInfo {
        suite: suite.name.clone(),
        total_episodes: suite.episodes.len(),
        shard,
        gate: suite.gate.clone(),
        fingerprint: sweep::fingerprint(&suite.episodes),
        command: std::env::args().skip(1).collect(),
    };
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let journal_path = out.join("episodes.jsonl");
    let (journal, done) = if resuming {
        let f = out.join("sweep.json");
        let old: sweep::SweepInfo = serde_json::from_str(&std::fs::read_to_string(&f)?)
            .with_context(|| format!("{}: not a sweep's info", f.display()))?;
        if old.fingerprint != info.fingerprint || old.shard != info.shard {
            bail!(
                "{}: the sweep recorded there ({} episodes, fingerprint {}, shard {:?}) is not \
                 the one its command line makes now ({}, {}, {:?}): the suite or the assets changed",
                out.display(),
                old.total_episodes,
                old.fingerprint,
                old.shard,
                info.total_episodes,
                info.fingerprint,
                info.shard
            );
        }
        // The command that made the sweep stays its command (not `sweep --resume DIR`).
        info.command = old.command;
        Journal::resume(&journal_path, &suite.episodes)?
    } else {
        std::fs::write(out.join("sweep.json"), serde_json::to_string_pretty(&info)?)
            .with_context(|| format!("writing {}", out.join("sweep.json").display()))?;
        (Journal::create(&journal_path)?, Vec::new())
    };
    let done_set: std::collections::HashSet<usize> = done.iter().map(|r| r.index).collect();
    if resuming {
        outln!(
            "resuming {}: {} episodes recorded, the rest run now",
            out.display(),
            done.len()
        );
    }
    let mine = suite
        .episodes
        .iter()
        .filter(|e| e.index % shard.count == shard.index && !done_set.contains(&e.index))
        .count();
    let bar = ProgressBar::new(mine as u64).with_style(
        ProgressStyle::with_template(
            "{bar:40} {pos}/{len} episodes, {elapsed} elapsed, eta {eta} {msg}",
        )
        .context("progress bar template")?,
    );
    let failures = std::sync::atomic::AtomicUsize::new(0);
    let t0 = std::time::Instant::now();
    let keep_all = a.rerun_keep == Keep::All;
    let journal_error = std::sync::Mutex::new(None);
    let (mut records, profile) = sweep::run_except(&suite, shard, jobs, &done_set, &|o| {
        if let Err(e) = journal.append(&o.record) {
            journal_error
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .get_or_insert(e);
        }
        if !o.record.metrics.success {
            let n = failures.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            bar.set_message(format!("({n} failed)"));
        } else if let (Some(d), false) = (&a.rerun_dir, keep_all) {
            // Only the failures' recordings are kept.
            let _ = std::fs::remove_file(d.join(format!("{}.rrd", o.record.index)));
        }
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    if let Some(e) = journal_error
        .into_inner()
        .unwrap_or_else(|p| p.into_inner())
    {
        return Err(e.into());
    }
    drop(journal);
    let wall = t0.elapsed().as_secs_f64();
    records.extend(done);
    let summary = sweep::write_outputs(out, &info, &mut records)
        .with_context(|| format!("writing {}", out.display()))?;
    let timing = serde_json::json!({
        "wall_s": wall, "jobs": jobs, "episodes": records.len(),
        "episodes_per_minute": records.len() as f64 / wall * 60.0,
        "simulated_s": profile.sim_time, "profile_s": profile,
    });
    std::fs::write(
        out.join("timing.json"),
        serde_json::to_string_pretty(&timing)?,
    )?;
    if a.json {
        outln!("{}", serde_json::to_string(&summary)?);
    } else {
        outln!("{}", sweep::markdown(&summary));
        outln!(
            "{} episodes in {:.0} s on {} jobs ({:.0} per minute); results in {}",
            records.len(),
            wall,
            jobs,
            records.len() as f64 / wall * 60.0,
            out.display()
        );
    }
    Ok(Swept {
        suite,
        records,
        summary,
    })
}
