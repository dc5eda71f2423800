//! # stovsg-latency
//!
//! The delays of a teleoperation episode, every draw from a seeded generator:
//! - `link.rs`: each direction of the link ([`LatencyModel`]: fixed, uniform, normal, bursty,
//!   traces) and the [`Channel`] that delays messages by it;
//! - `clock.rs`: the operator's and the robot's clocks ([`ClockSpec`]) and the robot's NTP-style
//!   estimate of offset and latency ([`ClockEstimator`]);
//! - `compute.rs`: the detector's, the graph's and the planner's compute time ([`ComputeSpec`])
//!   and the perception clock that moves results later ([`PerceptionClock`]);
//! - `error.rs`: [`LatencyError`], naming the field or file line at fault.
//!
//! No other stovsg crate is a dependency: scenarios, episodes and sweeps all build on this one.

mod clock;
mod compute;
mod error;
mod link;

pub use clock::{ClockEstimator, ClockSpec, Exchange, SyncMode};
pub use compute::{BusyPolicy, ComputeSpec, ComputeTime, FrameFate, PerceptionClock};
pub use error::LatencyError;
pub use link::{Channel, LatencyModel};
