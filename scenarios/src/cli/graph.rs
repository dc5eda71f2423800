//! `stovsg graph build|eval|query`: the ST-OVSG of a recording folder.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Subcommand, ValueEnum};
use stovsg_perception::eval::Accuracy;
use stovsg_planner::LvlmConfig;
use stovsg_scenarios::graph;

use super::Globals;
use super::plan::CommandOpts;

/// Which detector builds the graph.
#[derive(Clone, Copy, ValueEnum)]
pub enum DetectorKind {
    /// The recording's ground truth with the noise model.
    Gt,
    /// The detection–description model on the server of `STOVSG_LVLM_*`.
    Lvlm,
}

/// The `graph` subcommands.
#[derive(Subcommand)]
pub enum Command {
    /// Build the graph of a recording folder (as `stovsg render` writes) and save it as JSON.
    Build {
        /// Recording folder.
        #[arg(long)]
        frames: PathBuf,
        /// Output file.
        #[arg(long, default_value = "graph.json")]
        out: PathBuf,
        /// Detector.
        #[arg(long, value_enum, default_value = "gt")]
        detector: DetectorKind,
        /// Also write a Rerun recording of the frames and their graphs (`.rrd`).
        #[arg(long)]
        rerun: Option<PathBuf>,
    },
    /// Build the graph and score it against the recording's truth.json.
    Eval {
        /// Recording folder.
        #[arg(long)]
        frames: PathBuf,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Print the task-oriented subgraph JSON of a command.
    Query {
        #[command(flatten)]
        cmd: CommandOpts,
    },
}

/// Runs a `graph` subcommand.
pub fn run(c: Command, g: &Globals) -> Result<()> {
    match c {
        Command::Build {
            frames,
            out,
            detector,
            rerun,
        } => build(&frames, &out, detector, rerun.as_deref(), g),
        Command::Eval { frames, json } => eval(&frames, json, g),
        Command::Query { cmd } => {
            let s = graph::query(&cmd.graph, &cmd.command, cmd.issued_at, &g.encoders()?)?;
            outln!("{}", serde_json::to_string_pretty(&s)?);
            Ok(())
        }
    }
}

fn build(
    frames: &std::path::Path,
    out: &std::path::Path,
    d: DetectorKind,
    rerun: Option<&std::path::Path>,
    g: &Globals,
) -> Result<()> {
    let lvlm = match d {
        DetectorKind::Gt => None,
        DetectorKind::Lvlm => Some(LvlmConfig::from_env()?),
    };
    let built = graph::build_logged(frames, &g.encoders()?, lvlm.as_ref(), rerun)?;
    std::fs::write(out, serde_json::to_string(&built)?)
        .with_context(|| format!("{}: cannot write", out.display()))?;
    outln!(
        "graph of {} frames ({} unreadable, {} detections dropped), {} tracks, written to {}",
        built.frames,
        built.bad_frames.len(),
        built.skipped_detections,
        built
            .graph
            .frames
            .iter()
            .flat_map(|g| g.nodes.iter().map(|n| n.track))
            .collect::<std::collections::BTreeSet<_>>()
            .len(),
        out.display()
    );
    for b in &built.bad_frames {
        eprintln!("warning: {b}");
    }
    Ok(())
}

fn eval(frames: &std::path::Path, json: bool, g: &Globals) -> Result<()> {
    let e = graph::eval(frames, &g.encoders()?, None)?;
    if json {
        outln!("{}", serde_json::to_string(&e)?);
    } else {
        let r = &e.report;
        let acc = |a: &Accuracy| match a.value {
            Some(v) => format!("{v:.3} ({}/{})", a.correct, a.total),
            None => format!("none ({})", a.reason.as_deref().unwrap_or("")),
        };
        outln!(
            "node accuracy {}, object recall {}, spatial-edge accuracy {}, temporal-edge accuracy {}, {} ID switches, {} fragmentations; {} frames, {} unreadable",
            acc(&r.node_accuracy),
            acc(&r.object_recall),
            acc(&r.spatial_accuracy),
            acc(&r.temporal_accuracy),
            r.id_switches,
            r.fragmentations,
            e.frames,
            e.bad_frames.len()
        );
    }
    if !e.report.scored() {
        bail!(
            "{}: nothing could be scored ({}): no accuracy to report",
            frames.display(),
            e.report.node_accuracy.reason.as_deref().unwrap_or("")
        );
    }
    Ok(())
}
