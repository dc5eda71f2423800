//! `stovsg generate`: randomised scenario variants of a family, written as TOML files.

use std::path::PathBuf;

use anyhow::{Context, Result};

use super::common::or_builtin;

/// Options of `generate`.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// The family.
    #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(stovsg_scenario::generator::FAMILIES))]
    family: String,
    /// Number of variants.
    #[arg(long, default_value_t = 10)]
    count: usize,
    /// Generator seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Base scene (default: the built-in work cell).
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
}

/// Writes the variants and prints their paths.
pub(super) fn run(a: Args) -> Result<()> {
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let scene = or_builtin(a.scene, "scenes/workcell.toml")?;
    let scene = scene
        .canonicalize()
        .with_context(|| format!("{}", scene.display()))?;
    for k in 0..a.count {
        let s = stovsg_scenario::generator::generate(&a.family, a.seed, k, &scene)?;
        let f = a.out.join(format!("{}.toml", s.file.scenario.name));
        std::fs::write(&f, &s.text).with_context(|| format!("writing {}", f.display()))?;
        outln!("{}", f.display());
    }
    Ok(())
}
