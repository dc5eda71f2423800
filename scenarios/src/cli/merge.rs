//! `stovsg merge`: the output folders of a sharded sweep, merged into one summary.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use stovsg_sweep as sweep;

/// Options of `merge`.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// Shard output folders.
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Exit non-zero when the gate fails.
    #[arg(long)]
    assert: bool,
}

/// Merges the shards.
pub(super) fn run(a: Args) -> Result<()> {
    let (info, mut records) = sweep::read_shards(&a.dirs)?;
    let summary = sweep::write_outputs(&a.out, &info, &mut records)
        .with_context(|| format!("writing {}", a.out.display()))?;
    outln!("{}", sweep::markdown(&summary));
    if records.len() != info.total_episodes {
        outln!(
            "warning: {} of the suite's {} episodes are present",
            records.len(),
            info.total_episodes
        );
    }
    if a.assert && (!summary.gate_pass || records.len() != info.total_episodes) {
        bail!(
            "the gate of suite `{}` failed or shards are missing",
            info.suite
        );
    }
    Ok(())
}
