//! `stovsg report`: the question a user of stovsg asks, answered in one folder. A sweep (by default
//! the `smoke` suite with the latency-aware and the naive planner) writes its summary, per-stage
//! tables and plots (SVG and PNG); then one failed and one successful episode of the same cell are
//! run again with a Rerun recording each, and the headline is printed.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use stovsg_episode::{EpisodeRecord, run_episode};
use stovsg_sweep::{Cell, Swept};

use super::Globals;
use super::sweep;

/// Options of `report`: those of `sweep`, plus where the recordings go.
#[derive(clap::Args)]
pub(crate) struct Args {
    #[command(flatten)]
    sweep: sweep::Args,
    /// The Rerun recordings' folder (default: `recordings/` in the output folder).
    #[arg(long)]
    recordings: Option<PathBuf>,
}

impl Args {
    /// The sweep's options alone.
    pub(crate) fn into_sweep(self) -> sweep::Args {
        self.sweep
    }
}

/// The planner the latency-aware headline is about, and the one it is set against.
const AWARE: &str = "grounded";
const NAIVE: &str = "naive";

fn cell_key(r: &EpisodeRecord) -> (String, u64, u64) {
    (
        r.config.scenario.clone(),
        (r.config.latency * 1e6).round() as u64,
        r.config.seed,
    )
}

/// One failed and one successful episode, of the same scenario, latency and seed when the
/// latency-aware planner succeeded where the naive one failed.
fn pick(records: &[EpisodeRecord]) -> (Option<&EpisodeRecord>, Option<&EpisodeRecord>) {
    let adversarial = |r: &&EpisodeRecord| r.config.family != "control";
    for failed in records
        .iter()
        .filter(adversarial)
        .filter(|r| r.config.planner == NAIVE && !r.metrics.success)
    {
        if let Some(ok) = records.iter().find(|r| {
            r.config.planner == AWARE && r.metrics.success && cell_key(r) == cell_key(failed)
        }) {
            return (Some(failed), Some(ok));
        }
    }
    (
        records.iter().find(|r| !r.metrics.success),
        records.iter().find(|r| r.metrics.success),
    )
}

/// Runs the episode `r` of `swept` again with a Rerun recording at `path`; says whether its record
/// came out as in the sweep (episodes are deterministic).
fn record_again(swept: &Swept, r: &EpisodeRecord, path: &Path) -> Result<bool> {
    let mut spec = swept
        .suite
        .episodes
        .get(r.index)
        .with_context(|| format!("episode {} is not in the suite", r.index))?
        .clone();
    spec.rerun = Some(path.to_path_buf());
    let again = run_episode(&spec);
    Ok(serde_json::to_value(&again.record)? == serde_json::to_value(r)?)
}

fn rate(s: &Cell) -> String {
    format!("{:.1} % ({}/{})", 100.0 * s.rate, s.successes, s.episodes)
}

/// Runs the report.
pub(super) fn run(a: Args, g: &Globals) -> Result<()> {
    let out = a.sweep.out();
    let swept = sweep::execute(&a.sweep, g)?;
    let dir = a.recordings.unwrap_or_else(|| out.join("recordings"));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let (failed, ok) = pick(&swept.records);
    let mut lines = Vec::new();
    for (what, r) in [("failed", failed), ("succeeded", ok)] {
        let Some(r) = r else {
            lines.push(format!("no episode {what}: no recording of one"));
            continue;
        };
        let path = dir.join(format!(
            "{what}-{}-{}-{:.2}s.rrd",
            r.config.planner, r.config.scenario, r.config.latency
        ));
        let same = record_again(&swept, r, &path)?;
        lines.push(format!(
            "{what}: {} planner, {} at {:.2} s one-way (episode {}, outcome {}){}\n    rerun {}",
            r.config.planner,
            r.config.scenario,
            r.config.latency,
            r.index,
            serde_json::to_value(r.metrics.outcome)?
                .as_str()
                .unwrap_or("?"),
            if same {
                ""
            } else {
                " — WARNING: the re-run's record differs from the sweep's"
            },
            path.display()
        ));
    }
    let s = &swept.summary;
    let adversarial = |planner: &str| {
        let mut c = Cell::default();
        for (fam, cell) in s.families.get(planner).into_iter().flatten() {
            if fam != "control" && !fam.contains(" @ ") {
                c.episodes += cell.episodes;
                c.successes += cell.successes;
            }
        }
        c.rate = c.successes as f64 / c.episodes.max(1) as f64;
        c
    };
    outln!("\nreport in {}:", out.display());
    outln!(
        "  summary.md (success by family × latency, per-stage tables), summary.json, episodes.jsonl"
    );
    outln!("  plots/*.svg, plots/*.png (success vs latency per family)");
    for l in &lines {
        outln!("  {l}");
    }
    outln!(
        "\nheadline, suite `{}`, adversarial families: latency-aware ({AWARE}) {} vs naive {}",
        s.suite,
        rate(&adversarial(AWARE)),
        rate(&adversarial(NAIVE))
    );
    Ok(())
}
