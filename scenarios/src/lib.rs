//! # stovsg-scenarios
//!
//! Wires the crates together for the `stovsg` command line: rendering a scene to a recording
//! folder and benchmarking the renderer. Scenario files, the latency link and the episode runner
//! arrive with issue 6.

pub mod bench;
pub mod render_cmd;
