//! A sweep into its output folder: `sweep.json` written first (or checked, when resuming), every
//! finished episode appended to the journal, the Rerun recordings of the successes removed unless
//! all are kept, and at the end the sorted records, summaries, plots and `timing.json`.

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use stovsg_episode::{EpisodeOutcome, EpisodeRecord};

use crate::suite::Suite;
use crate::summary::Summary;
use crate::{Journal, Shard, SweepError, SweepInfo, fingerprint, run_except, write_outputs};

/// How a sweep into a folder runs.
#[derive(Clone, Debug)]
pub struct FolderOptions {
    /// The output folder.
    pub out: PathBuf,
    /// The shard of the suite this folder holds.
    pub shard: Shard,
    /// Parallel episodes.
    pub jobs: usize,
    /// The command line that made the sweep (after the program name), kept for `--resume`.
    pub command: Vec<String>,
    /// Go on with the sweep the folder holds: run only the episodes its journal lacks.
    pub resume: bool,
    /// The folder of Rerun recordings (`<index>.rrd`) and whether to keep the successes' too.
    pub rerun: Option<(PathBuf, bool)>,
}

/// A sweep that ran and wrote its outputs.
pub struct Swept {
    /// The suite, its episodes' specs by index.
    pub suite: Suite,
    /// The records, sorted by index.
    pub records: Vec<EpisodeRecord>,
    /// Their summary.
    pub summary: Summary,
    /// Episodes the journal already held when resuming.
    pub resumed: usize,
    /// Wall time of the episodes run now (s).
    pub wall_s: f64,
}

/// Reads a sweep folder's `sweep.json`.
pub fn read_info(dir: &Path) -> Result<SweepInfo, SweepError> {
    let f = dir.join("sweep.json");
    let text = std::fs::read_to_string(&f).map_err(|e| SweepError::File {
        file: f.clone(),
        message: format!("cannot read ({e}); is {} a sweep's folder?", dir.display()),
    })?;
    serde_json::from_str(&text).map_err(|e| SweepError::File {
        file: f.clone(),
        message: format!("not a sweep's info: {e}"),
    })
}

/// How many episodes of `suite` the sweep will run now (the shard's, less those already done).
pub fn to_run(suite: &Suite, shard: Shard, done: &HashSet<usize>) -> usize {
    suite
        .episodes
        .iter()
        .filter(|e| e.index % shard.count == shard.index && !done.contains(&e.index))
        .count()
}

/// Runs `suite` into `o.out`. `started(to_run, already_done)` is called once before the first
/// episode, `progress` after each.
pub fn sweep_into(
    suite: Suite,
    o: &FolderOptions,
    started: impl FnOnce(usize, usize),
    progress: &(dyn Fn(&EpisodeOutcome) + Sync),
) -> Result<Swept, SweepError> {
    let out = &o.out;
    if let Some((d, _)) = &o.rerun {
        std::fs::create_dir_all(d).map_err(SweepError::io(d))?;
    }
    let mut info = SweepInfo {
        suite: suite.name.clone(),
        total_episodes: suite.episodes.len(),
        shard: o.shard,
        gate: suite.gate.clone(),
        fingerprint: fingerprint(&suite.episodes),
        command: o.command.clone(),
    };
    std::fs::create_dir_all(out).map_err(SweepError::io(out))?;
    let journal_path = out.join("episodes.jsonl");
    let (journal, done) = if o.resume {
        let old = read_info(out)?;
        if old.fingerprint != info.fingerprint || old.shard != info.shard {
            return Err(SweepError::Mismatch(format!(
                "{}: the sweep recorded there ({} episodes, fingerprint {}, shard {:?}) is not \
                 the one its command line makes now ({}, {}, {:?}): the suite or the assets changed",
                out.display(),
                old.total_episodes,
                old.fingerprint,
                old.shard,
                info.total_episodes,
                info.fingerprint,
                info.shard
            )));
        }
        // The command that made the sweep stays its command (not `sweep --resume DIR`).
        info.command = old.command;
        Journal::resume(&journal_path, &suite.episodes)?
    } else {
        let f = out.join("sweep.json");
        let text = serde_json::to_string_pretty(&info).map_err(|e| SweepError::File {
            file: f.clone(),
            message: e.to_string(),
        })?;
        std::fs::write(&f, text).map_err(SweepError::io(&f))?;
        (Journal::create(&journal_path)?, Vec::new())
    };
    let done_set: HashSet<usize> = done.iter().map(|r| r.index).collect();
    started(to_run(&suite, o.shard, &done_set), done.len());
    let t0 = Instant::now();
    let journal_error = Mutex::new(None);
    let (mut records, profile) = run_except(&suite, o.shard, o.jobs, &done_set, &|e| {
        if let Err(err) = journal.append(&e.record) {
            journal_error
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .get_or_insert(err);
        }
        if let Some((d, false)) = &o.rerun
            && e.record.metrics.success
        {
            // Only the failures' recordings are kept.
            let _ = std::fs::remove_file(d.join(format!("{}.rrd", e.record.index)));
        }
        progress(e);
    })?;
    if let Some(e) = journal_error
        .into_inner()
        .unwrap_or_else(|p| p.into_inner())
    {
        return Err(e);
    }
    drop(journal);
    let wall = t0.elapsed().as_secs_f64();
    records.extend(done);
    let summary = write_outputs(out, &info, &mut records).map_err(SweepError::io(out))?;
    let timing = serde_json::json!({
        "wall_s": wall, "jobs": o.jobs, "episodes": records.len(),
        "episodes_per_minute": records.len() as f64 / wall * 60.0,
        "simulated_s": profile.sim_time, "profile_s": profile,
    });
    let f = out.join("timing.json");
    let text = serde_json::to_string_pretty(&timing).map_err(|e| SweepError::File {
        file: f.clone(),
        message: e.to_string(),
    })?;
    std::fs::write(&f, text).map_err(SweepError::io(&f))?;
    Ok(Swept {
        suite,
        records,
        summary,
        resumed: done_set.len(),
        wall_s: wall,
    })
}
