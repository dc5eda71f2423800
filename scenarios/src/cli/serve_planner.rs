//! `stovsg serve-planner`: the `subgraph` planner behind an OpenAI-compatible chat-completions
//! endpoint on loopback (see `stovsg_planner::serve`).

use anyhow::Result;
use clap::ValueEnum;
use stovsg_planner::SubgraphPlanner;
use stovsg_planner::serve::PlannerServer;

use super::Globals;

/// What answers the requests.
#[derive(Clone, Copy, ValueEnum)]
enum Answerer {
    /// The grounded planner on the request's subgraph JSON alone.
    Subgraph,
}

/// Options of `serve-planner`.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// Port (0: a free one; the URL is printed).
    #[arg(long, default_value_t = 8765)]
    port: u16,
    /// Address to bind (loopback by default: this server has no authentication).
    #[arg(long, default_value = "127.0.0.1")]
    host: String,
    /// The planner that answers.
    #[arg(long, value_enum, default_value = "subgraph")]
    planner: Answerer,
    /// Worker threads.
    #[arg(long, default_value_t = 4)]
    threads: usize,
}

/// Serves until killed; prints `listening on URL` once it accepts requests.
pub(super) fn run(a: Args, g: &Globals) -> Result<()> {
    let enc = g.encoders()?;
    let planner = match a.planner {
        Answerer::Subgraph => {
            let mut p = SubgraphPlanner::new(enc.text.clone(), None);
            p.image_text = enc.image_text.clone();
            p
        }
    };
    let server = PlannerServer::start(&format!("{}:{}", a.host, a.port), planner, a.threads)?;
    outln!("listening on {}", server.base_url);
    server.wait();
    Ok(())
}
