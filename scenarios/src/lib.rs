//! # stovsg-scenarios
//!
//! Wires the crates together for the `stovsg` command line: rendering a scene to a recording
//! folder, the arm's kinematics, and the benchmarks (renderer, physics, IK, pick-and-place). Scenario files, the latency link and the episode runner
//! arrive with issue 6.

pub mod bench;
pub mod episode;
pub mod execute;
pub mod generator;
pub mod graph_cmd;
pub mod link;
pub mod metrics;
pub mod render_cmd;
pub mod robot_cmd;
pub mod scenario;
pub mod suite;
pub mod sweep;
