//! # stovsg-scenarios
//!
//! Wires the crates together for the `stovsg` command line: rendering a scene to a recording
//! folder, the arm's kinematics, scenario files, the latency link, the closed-loop episode runner,
//! suites and sweeps with their metrics and reports, and the benchmarks (renderer, physics, IK,
//! pick-and-place, graph, episodes, encoders).

pub mod assets;
pub mod bag;
pub mod bench;
pub mod clock;
pub mod compute;
pub mod encoder_bench;
pub mod episode;
pub mod execute;
pub mod generator;
pub mod graph;
pub mod journal;
pub mod link;
pub mod metrics;
pub mod raster;
pub mod render;
pub mod rerun_log;
pub mod scenario;
pub mod scene_model;
pub mod serve;
pub mod soak;
pub mod suite;
pub mod sweep;
