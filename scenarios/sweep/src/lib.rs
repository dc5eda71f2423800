//! # stovsg-sweep
//!
//! Many episodes and what they add up to:
//! - [`suite`]: suite files (which scenarios, planners and latencies; the gate) and overrides;
//! - `shard.rs`: `--shard i/n` ([`Shard`]), a folder's `sweep.json` ([`SweepInfo`]) and the
//!   [`fingerprint`] that tells one sweep's shards from another's;
//! - `parallel.rs`: a shard of a suite run on a rayon pool ([`run`], [`run_except`]);
//! - `journal.rs`: the flushed per-episode journal that `--resume` continues ([`Journal`]);
//! - `folder.rs`: a sweep into its output folder, fresh or resumed ([`sweep_into`]);
//! - `summary.rs`: the summary by planner × family × latency and the gate's checks
//!   ([`summarise`]); `markdown.rs`, `plot.rs` and `outputs.rs` write it out;
//! - `merge.rs`: the folders of a sharded sweep read back as one ([`read_shards`]);
//! - `error.rs`: [`SweepError`].

mod error;
mod folder;
mod journal;
mod markdown;
mod merge;
mod outputs;
mod parallel;
mod plot;
mod shard;
pub mod suite;
mod summary;

pub use error::SweepError;
pub use folder::{FolderOptions, Swept, read_info, sweep_into, to_run};
pub use journal::{Journal, episode_key, record_key};
pub use markdown::markdown;
pub use merge::read_shards;
pub use outputs::write_outputs;
pub use parallel::{run, run_except};
pub use plot::svg_plot;
pub use shard::{Shard, SweepInfo, fingerprint};
pub use summary::{Cell, Check, Summary, summarise};
