//! The commands of `stovsg`, one module each. A command parses into its own typed options
//! (`Args`) and calls the library; nothing here is exported from `stovsg-scenarios`.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Parser, Subcommand};

/// `println!` that stops quietly when stdout is closed (e.g. piped into `head`).
macro_rules! outln {
    ($($t:tt)*) => {{
        use std::io::Write;
        if let Err(e) = writeln!(std::io::stdout(), $($t)*) {
            if e.kind() == std::io::ErrorKind::BrokenPipe {
                std::process::exit(0);
            }
            return Err(e.into());
        }
    }};
}

mod bench;
mod common;
mod embed;
mod emulator;
mod generate;
mod graph;
mod merge;
mod plan;
mod render;
mod report;
mod robot;
mod run;
mod serve_planner;
mod sweep;

pub(crate) use common::Globals;

/// Latency-robust teleoperation testbed: simulated tabletop, RGB-D camera, ST-OVSG.
#[derive(Parser)]
#[command(name = "stovsg", version, about)]
pub(crate) struct Cli {
    #[command(subcommand)]
    command: Command,
    #[command(flatten)]
    globals: Globals,
}

#[derive(Subcommand)]
pub(crate) enum Command {
    /// Print the text encoder's embeddings of phrases (and their cosine similarities).
    Embed(embed::Args),
    /// Run one scenario episode in closed loop and print its metrics.
    Run(run::Args),
    /// Serve the xArm controller's TCP protocol (command and report ports) in front of the
    /// simulated arm of a scene, for the xArm driver or UFACTORY's Python SDK.
    Emulator(emulator::Args),
    /// Run a suite of episodes in parallel and write per-episode JSON lines, summaries and plots.
    Sweep(sweep::Args),
    /// Run a sweep (by default: `smoke`, latency-aware vs naive) and write the report a user reads:
    /// summary, per-stage tables, plots as SVG and PNG, a Rerun recording of one failed and one
    /// successful episode, and the headline.
    Report(report::Args),
    /// Merge the output folders of a sharded sweep into one summary.
    Merge(merge::Args),
    /// Write randomised scenario variants of a family as TOML files.
    Generate(generate::Args),
    /// Render a scene's RGB-D frames (colour, z16 depth, instance ids) into a folder.
    Render(render::Args),
    /// Benchmarks.
    Bench {
        #[command(subcommand)]
        what: bench::Command,
    },
    /// The arm's kinematics.
    Robot {
        #[command(subcommand)]
        what: robot::Command,
    },
    /// A plan for a command, from a saved scene graph.
    Plan(plan::Args),
    /// Serve the `subgraph` planner as an OpenAI-compatible chat-completions endpoint, the
    /// stand-in LVLM for `--planner lvlm`.
    ServePlanner(serve_planner::Args),
    /// The spatio-temporal open-vocabulary scene graph of a recording.
    Graph {
        #[command(subcommand)]
        what: graph::Command,
    },
}

impl Cli {
    /// The `--assets` folder, if given.
    pub(crate) fn assets(&self) -> Option<PathBuf> {
        self.globals.assets.clone()
    }

    /// Runs the command.
    pub(crate) fn run(self) -> Result<()> {
        let g = &self.globals;
        match self.command {
            Command::Embed(a) => embed::run(a, g),
            Command::Run(a) => run::run(a, g),
            Command::Emulator(a) => emulator::run(a),
            Command::Sweep(a) => sweep::run(a, g),
            Command::Report(a) => report::run(a, g),
            Command::Merge(a) => merge::run(a),
            Command::Generate(a) => generate::run(a),
            Command::Render(a) => render::run(a),
            Command::Bench { what } => bench::run(what, g),
            Command::Robot { what } => robot::run(what),
            Command::Plan(a) => plan::run(a, g),
            Command::ServePlanner(a) => serve_planner::run(a, g),
            Command::Graph { what } => graph::run(what, g),
        }
    }
}
