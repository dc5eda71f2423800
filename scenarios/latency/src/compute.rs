//! Compute latency: the time the detector takes per frame, the graph update per frame and the
//! planner per plan, as simulated time that moves results later (`[compute]` in a scenario).
//!
//! Perception runs on the robot's computer (the paper's setup: the ST-OVSG and the planner sit
//! with the robot), one frame at a time: frame n captured at τ_n starts when the detector is free
//! and its graph exists from start + t_detect + t_graph on. Frames captured while the detector is
//! busy are dropped (`policy = "drop"`, the camera driver's newest-frame behaviour) or wait in an
//! unbounded FIFO (`policy = "queue"`). The planner's plan exists at the command's arrival +
//! t_plan, the scene moving meanwhile. The operator's video is not held up by any of this.
//!
//! Times are drawn from ChaCha8 generators seeded from the episode seed, keyed by frame index, so
//! the same seed gives the same times; `measured` takes the component's own wall time (times a
//! scale) and is the one kind that is not reproducible byte for byte.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::LatencyError;

/// How long one run of a component takes (s).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ComputeTime {
    /// Free (what every episode had before compute latency was modelled).
    #[default]
    None,
    /// The same time every run.
    Fixed {
        /// Seconds.
        seconds: f64,
    },
    /// Uniform in [min, max].
    Uniform {
        /// Least seconds.
        min: f64,
        /// Most seconds.
        max: f64,
    },
    /// Normal, cut at zero.
    Normal {
        /// Mean seconds.
        mean: f64,
        /// Standard deviation (s).
        std: f64,
    },
    /// The component's own wall time on this machine, times `scale` (not reproducible).
    Measured {
        /// Factor on the wall time (e.g. 10 for a detector ten times slower than ours).
        #[serde(default = "one")]
        scale: f64,
    },
}

fn one() -> f64 {
    1.0
}

impl ComputeTime {
    /// Checks the parameters; `Err` names the field.
    pub fn validate(&self) -> Result<(), LatencyError> {
        let bad = |what: &str, v: f64| -> Result<(), LatencyError> {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(LatencyError::invalid(
                    what,
                    format!("must be a finite number ≥ 0, got {v}"),
                ))
            }
        };
        match *self {
            ComputeTime::None => Ok(()),
            ComputeTime::Fixed { seconds } => bad("seconds", seconds),
            ComputeTime::Uniform { min, max } => {
                bad("min", min)?;
                bad("max", max)?;
                if min > max {
                    return Err(LatencyError::invalid(
                        "min",
                        format!("{min} is above `max` ({max})"),
                    ));
                }
                Ok(())
            }
            ComputeTime::Normal { mean, std } => {
                bad("mean", mean)?;
                bad("std", std)
            }
            ComputeTime::Measured { scale } => bad("scale", scale),
        }
    }

    /// Whether it is free.
    pub fn is_none(&self) -> bool {
        matches!(self, ComputeTime::None)
    }

    /// The time of run `n` (s): drawn from `seed` keyed by `n`, or `wall` (the run's wall time,
    /// s) scaled.
    pub fn draw(&self, seed: u64, n: u64, wall: f64) -> f64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(n);
        match *self {
            ComputeTime::None => 0.0,
            ComputeTime::Fixed { seconds } => seconds,
            ComputeTime::Uniform { min, max } => rng.random_range(min..=max),
            ComputeTime::Normal { mean, std } => {
                // Box–Muller from two uniforms of the keyed stream.
                let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
                let u2: f64 = rng.random_range(0.0..1.0);
                let z = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
                (mean + std * z).max(0.0)
            }
            ComputeTime::Measured { scale } => wall * scale,
        }
    }
}

/// What happens to a frame captured while the detector is busy.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BusyPolicy {
    /// Dropped: the detector takes the newest frame when it is free.
    #[default]
    Drop,
    /// Queued: every frame is processed, in order, however late.
    Queue,
}

/// `[compute]` of a scenario.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ComputeSpec {
    /// Detection (and description) per frame.
    #[serde(default)]
    pub detector: ComputeTime,
    /// The graph update per frame (lifting, features, tracking, edges).
    #[serde(default)]
    pub graph: ComputeTime,
    /// The planner per plan.
    #[serde(default)]
    pub planner: ComputeTime,
    /// Frames captured while the detector is busy.
    #[serde(default)]
    pub policy: BusyPolicy,
}

impl ComputeSpec {
    /// Checks every time; `Err` names the component and the field.
    pub fn validate(&self) -> Result<(), LatencyError> {
        for (what, t) in [
            ("detector", &self.detector),
            ("graph", &self.graph),
            ("planner", &self.planner),
        ] {
            t.validate()
                .map_err(|e| e.within(&format!("compute.{what}")))?;
        }
        Ok(())
    }

    /// In words, for summaries ("detector fixed 1.000 s").
    pub fn describe(&self) -> String {
        let time = |t: &ComputeTime| match *t {
            ComputeTime::None => None,
            ComputeTime::Fixed { seconds } => Some(format!("fixed {seconds:.3} s")),
            ComputeTime::Uniform { min, max } => Some(format!("uniform {min:.3}–{max:.3} s")),
            ComputeTime::Normal { mean, std } => Some(format!("normal {mean:.3} ± {std:.3} s")),
            ComputeTime::Measured { scale } => Some(format!("measured × {scale}")),
        };
        let mut parts: Vec<String> = [
            ("detector", &self.detector),
            ("graph", &self.graph),
            ("planner", &self.planner),
        ]
        .iter()
        .filter_map(|(w, t)| time(t).map(|d| format!("{w} {d}")))
        .collect();
        if self.policy == BusyPolicy::Queue && !self.detector.is_none() {
            parts.push("queued".into());
        }
        parts.join(", ")
    }

    /// Whether every component is free.
    pub fn is_free(&self) -> bool {
        self.detector.is_none() && self.graph.is_none() && self.planner.is_none()
    }
}

/// The robot's perception worker: when each frame starts and when its graph exists.
#[derive(Clone, Debug)]
pub struct PerceptionClock {
    spec: ComputeSpec,
    seed: u64,
    busy_until: f64,
}

/// What the worker does with one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FrameFate {
    /// Dropped: the detector was busy.
    Dropped,
    /// Processed; its graph exists from `ready` on.
    Processed {
        /// Detection time (s).
        detect: f64,
        /// Graph update time (s).
        graph: f64,
        /// When its graph exists (s).
        ready: f64,
    },
}

impl PerceptionClock {
    /// A worker with the times of `spec`, drawn from `seed`.
    pub fn new(spec: ComputeSpec, seed: u64) -> Self {
        Self {
            spec,
            seed,
            busy_until: f64::NEG_INFINITY,
        }
    }

    /// Whether frame `n`, captured at `capture`, is dropped (the detector busy and the policy
    /// `drop`).
    pub fn drops(&self, capture: f64) -> bool {
        self.spec.policy == BusyPolicy::Drop && capture < self.busy_until
    }

    /// Frame `n`, captured at `capture`, processed in `wall` seconds of this machine's time (for
    /// `measured`; the detector's share is taken as the whole): when it starts and is ready.
    pub fn process(&mut self, n: u64, capture: f64, wall: f64) -> FrameFate {
        if self.drops(capture) {
            return FrameFate::Dropped;
        }
        let detect = self.spec.detector.draw(self.seed ^ 0xde7e_c700, n, wall);
        let graph = self.spec.graph.draw(self.seed ^ 0x6a4a_f000, n, 0.0);
        let start = capture.max(self.busy_until);
        let ready = start + detect + graph;
        self.busy_until = ready;
        FrameFate::Processed {
            detect,
            graph,
            ready,
        }
    }

    /// The planner's time for a plan that took `wall` seconds here.
    pub fn plan_time(&self, wall: f64) -> f64 {
        self.spec.planner.draw(self.seed ^ 0x9_1a77, 0, wall)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_busy_detector_drops_or_queues_and_times_are_reproducible() {
        let spec = ComputeSpec {
            detector: ComputeTime::Fixed { seconds: 0.1 },
            ..Default::default()
        };
        let mut drop = PerceptionClock::new(spec, 1);
        let period = 0.04;
        let fates: Vec<FrameFate> = (0..7)
            .map(|n| drop.process(n, n as f64 * period, 0.0))
            .collect();
        // 0.1 s per frame at 25 Hz: frames 0 (busy until 0.1), 3 (at 0.12, busy until 0.22)
        // and 6 (at 0.24) are processed.
        let kept: Vec<usize> = fates
            .iter()
            .enumerate()
            .filter(|(_, f)| matches!(f, FrameFate::Processed { .. }))
            .map(|(i, _)| i)
            .collect();
        assert_eq!(kept, [0, 3, 6]);
        let mut queue = PerceptionClock::new(
            ComputeSpec {
                policy: BusyPolicy::Queue,
                ..spec
            },
            1,
        );
        let last = (0..7)
            .map(|n| queue.process(n, n as f64 * period, 0.0))
            .last()
            .unwrap();
        // Queued: seven frames back to back from 0, the last ready at 0.7 s.
        assert!(matches!(last, FrameFate::Processed { ready, .. } if (ready - 0.7).abs() < 1e-9));
        let normal = ComputeTime::Normal {
            mean: 0.3,
            std: 0.1,
        };
        let a: Vec<f64> = (0..50).map(|n| normal.draw(9, n, 0.0)).collect();
        let b: Vec<f64> = (0..50).map(|n| normal.draw(9, n, 0.0)).collect();
        assert_eq!(a, b);
        let mean = a.iter().sum::<f64>() / 50.0;
        assert!(
            (mean - 0.3).abs() < 0.05 && a.iter().all(|x| *x >= 0.0),
            "{mean}"
        );
        assert!(
            ComputeTime::Uniform { min: 1.0, max: 0.5 }
                .validate()
                .is_err()
        );
        assert!(ComputeTime::Fixed { seconds: -1.0 }.validate().is_err());
        assert_eq!(ComputeTime::Measured { scale: 3.0 }.draw(0, 0, 0.02), 0.06);
    }
}
