//! Running a sweep into its folder, fresh or resumed, with a progress bar, and printing its
//! summary.

use std::io::Write;

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use stovsg_sweep::{self as sweep, Swept, suite};

use super::{Args, Keep};
use crate::cli::Globals;

/// Runs the sweep of `a` (or goes on with the one `--resume` names), writes its outputs and prints
/// its summary.
pub(crate) fn execute(a: &Args, g: &Globals) -> Result<Swept> {
    let Some(dir) = &a.resume else {
        return execute_in(a, g, false);
    };
    let f = dir.join("sweep.json");
    let info = sweep::read_info(dir)?;
    if info.command.is_empty() {
        bail!(
            "{}: no command line recorded (a sweep from before --resume existed)",
            f.display()
        );
    }
    let cli = <crate::cli::Cli as clap::Parser>::try_parse_from(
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
        crate::cli::Command::Sweep(a) => a,
        crate::cli::Command::Report(r) => r.into_sweep(),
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
    let out = a.out();
    let suite_name = a.suite.as_deref().unwrap_or_default();
    let mut suite = suite::load(suite_name, &a.overrides()?, &g.encoders()?)?;
    for e in &mut suite.episodes {
        if let stovsg_episode::PlannerChoice::Lvlm(c) | stovsg_episode::PlannerChoice::LvlmRaw(c) =
            &mut e.planner
        {
            if let Some(u) = &a.lvlm_url {
                c.base_url = u.clone();
            }
            if let Some(m) = &a.lvlm_model {
                c.model = m.clone();
            }
        }
    }
    let jobs = a.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    let options = sweep::FolderOptions {
        out: out.clone(),
        shard: a.shard.unwrap_or_else(sweep::Shard::all),
        jobs,
        command: std::env::args().skip(1).collect(),
        resume: resuming,
        rerun: a.rerun_dir.clone().map(|d| (d, a.rerun_keep == Keep::All)),
    };
    let bar = ProgressBar::hidden();
    let failures = std::sync::atomic::AtomicUsize::new(0);
    let mut start_error = None;
    let swept = sweep::sweep_into(
        suite,
        &options,
        |to_run, done| {
            if resuming
                && let Err(e) = writeln!(
                    std::io::stdout(),
                    "resuming {}: {done} episodes recorded, the rest run now",
                    out.display()
                )
            {
                start_error = Some(e);
            }
            bar.set_length(to_run as u64);
            bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
            match ProgressStyle::with_template(
                "{bar:40} {pos}/{len} episodes, {elapsed} elapsed, eta {eta} {msg}",
            ) {
                Ok(style) => bar.set_style(style),
                Err(e) => tracing::warn!("progress bar template: {e}"),
            }
        },
        &|o| {
            if !o.record.metrics.success {
                let n = failures.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                bar.set_message(format!("({n} failed)"));
            }
            bar.inc(1);
        },
    )?;
    bar.finish_and_clear();
    if let Some(e) = start_error {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            std::process::exit(0);
        }
        return Err(e.into());
    }
    let (n, wall) = (swept.records.len(), swept.wall_s);
    if a.json {
        outln!("{}", serde_json::to_string(&swept.summary)?);
    } else {
        outln!("{}", sweep::markdown(&swept.summary));
        outln!(
            "{n} episodes in {wall:.0} s on {jobs} jobs ({:.0} per minute); results in {}",
            n as f64 / wall * 60.0,
            out.display()
        );
    }
    Ok(swept)
}
