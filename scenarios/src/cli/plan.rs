//! `stovsg plan`: a plan (or an abstention) for a command, from a saved scene graph.

use std::path::PathBuf;

use anyhow::Result;
use stovsg_planner::{Decision, PlanRequest};

use super::Globals;
use super::common::PlannerOpts;

/// A command to plan or query, on a saved scene graph.
#[derive(clap::Args, Clone)]
pub(crate) struct CommandOpts {
    /// A graph saved by `graph build`.
    #[arg(long)]
    pub graph: PathBuf,
    /// The instruction.
    #[arg(long)]
    pub command: String,
    /// Issue time τ_u on the operator's side (s).
    #[arg(long, allow_negative_numbers = true)]
    pub issued_at: f64,
}

/// Options of `plan`.
#[derive(clap::Args)]
pub(crate) struct Args {
    #[command(flatten)]
    cmd: CommandOpts,
    /// Time the command reached the robot (s); default: the issue time.
    #[arg(long, allow_negative_numbers = true)]
    received_at: Option<f64>,
    #[command(flatten)]
    planner: PlannerOpts,
}

/// Prints the validated plan, or `{"abstain": {"reason": …, "detail": …}}`.
pub(super) fn run(a: Args, g: &Globals) -> Result<()> {
    let graph = stovsg_formats::recording_graph::load_graph(&a.cmd.graph)?;
    let mut planner = a
        .planner
        .choice()?
        .build(&g.encoders()?, None)
        .map_err(anyhow::Error::msg)?;
    let decision = planner.plan(&PlanRequest {
        instruction: &a.cmd.command,
        issued_at: a.cmd.issued_at,
        received_at: a.received_at.unwrap_or(a.cmd.issued_at),
        graph: &graph,
        frames_png: &[],
    })?;
    match decision {
        Decision::Act(plan) => outln!("{}", serde_json::to_string_pretty(&plan)?),
        Decision::Abstain(abstention) => outln!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({ "abstain": abstention }))?
        ),
    }
    Ok(())
}
