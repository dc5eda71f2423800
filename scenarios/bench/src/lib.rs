//! # stovsg-bench
//!
//! The work of `stovsg bench`: each benchmark returns a serialisable report the command prints.
//! - `render_bench.rs`, `physics_bench.rs`, `ik_bench.rs`, `graph_bench.rs`, `xarm_bench.rs`,
//!   `episode_bench.rs`: one benchmark each (the renderer, physics, IK, perception's speed, the
//!   xArm driver, whole episodes);
//! - [`encoders`]: how the text encoders rank the object library, and what encoders cost;
//! - [`soak`]: the xArm soak (driver and SDK clients against one emulator).

pub mod encoders;
mod episode_bench;
mod graph_bench;
mod ik_bench;
mod physics_bench;
mod render_bench;
pub mod soak;
mod xarm_bench;

pub use episode_bench::{EpisodeBench, EpisodeShare, episode_bench};
pub use graph_bench::{GraphBench, graph_bench};
pub use ik_bench::{IkBench, ik_bench};
pub use physics_bench::{Awake, PhysicsBench, PhysicsRun, SleepRuns, awake, physics_bench};
pub use render_bench::{RenderBench, SizeResult, render_bench};
pub use xarm_bench::{XArmBench, xarm_bench};
