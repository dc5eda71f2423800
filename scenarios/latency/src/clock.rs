//! The operator's and the robot's clocks, and how the robot estimates the link's latency and the
//! clocks' offset (`[clocks]` in a scenario).
//!
//! Simulated time is the robot's clock. The operator's clock reads
//! `op(t) = t + offset + drift·t`; the command carries τ_u on it. The robot sends an NTP-style
//! probe every `period` seconds over the same link (the downlink's and uplink's models, with
//! their jitter and bursts, on channels of their own) and gets the four timestamps back:
//! t1 (sent, robot clock), t2 = t3 (received and answered, operator clock), t4 (back, robot
//! clock). Each exchange gives an offset θ = ((t2 − t1) + (t3 − t4)) / 2 and a round trip
//! δ = (t4 − t1) − (t3 − t2); as NTP's clock filter does, the exchange with the least round trip
//! among those near a time stands for it.
//!
//! At planning the robot tags every frame graph with its estimated latency ΔT̂_n = δ/2 of the
//! exchange standing for its capture time, and puts the command's issue time on its own clock,
//! τ̂_u = τ_u − θ̂. With steady, symmetric or not, delays the two errors cancel exactly
//! (θ̂ + ΔT̂ = offset + the downlink delay, which is what alignment needs); jitter, bursts and
//! drift leave what the records show. `sync = "none"` takes the clocks to agree (θ̂ = 0) and
//! still measures round trips. Estimates are rounded to the microsecond, a timestamp's
//! resolution.

use serde::{Deserialize, Serialize};

use crate::LatencyError;
use crate::link::{Channel, LatencyModel};

/// How the robot learns the clocks' offset.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SyncMode {
    /// NTP-style four-timestamp exchanges over the link.
    #[default]
    Ntp,
    /// None: the clocks are taken to agree.
    None,
}

/// `[clocks]` of a scenario.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClockSpec {
    /// The operator's clock minus the robot's at t = 0 (s).
    #[serde(default)]
    pub offset: f64,
    /// The operator's clock's rate error (parts per million).
    #[serde(default)]
    pub drift_ppm: f64,
    /// How the offset is estimated.
    #[serde(default)]
    pub sync: SyncMode,
    /// Seconds between probes.
    #[serde(default = "default_period")]
    pub period: f64,
    /// Probes on each side of a time among which the least round trip stands for it.
    #[serde(default = "default_window")]
    pub window: usize,
}

fn default_period() -> f64 {
    1.0
}
fn default_window() -> usize {
    4
}

impl Default for ClockSpec {
    fn default() -> Self {
        Self {
            offset: 0.0,
            drift_ppm: 0.0,
            sync: SyncMode::Ntp,
            period: default_period(),
            window: default_window(),
        }
    }
}

impl ClockSpec {
    /// Checks the fields; `Err` names the one at fault.
    pub fn validate(&self) -> Result<(), LatencyError> {
        let bad = |field: &str, message: String| {
            LatencyError::invalid(format!("clocks.{field}"), message)
        };
        if !self.offset.is_finite() {
            return Err(bad(
                "offset",
                format!("must be finite, got {}", self.offset),
            ));
        }
        if !self.drift_ppm.is_finite() || self.drift_ppm.abs() > 1e5 {
            return Err(bad(
                "drift_ppm",
                format!("must be within ±100000, got {}", self.drift_ppm),
            ));
        }
        if !(self.period.is_finite() && self.period > 0.0) {
            return Err(bad("period", format!("must be > 0 s, got {}", self.period)));
        }
        Ok(())
    }

    /// Whether these are the defaults.
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// In words, for summaries ("offset 0.200 s, sync none").
    pub fn describe(&self) -> String {
        let mut w = format!("clock offset {:.3} s", self.offset);
        if self.drift_ppm != 0.0 {
            w.push_str(&format!(", drift {} ppm", self.drift_ppm));
        }
        w.push_str(match self.sync {
            SyncMode::Ntp => ", sync ntp",
            SyncMode::None => ", sync none",
        });
        w
    }

    /// The operator's clock at robot time `t`.
    pub fn operator_time(&self, t: f64) -> f64 {
        t + self.offset + self.drift_ppm * 1e-6 * t
    }
}

/// One probe's four timestamps.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Exchange {
    /// Sent (robot clock).
    pub t1: f64,
    /// Received and answered (operator clock).
    pub t2: f64,
    /// Back (robot clock).
    pub t4: f64,
}

impl Exchange {
    /// Its offset estimate θ (operator minus robot, s).
    pub fn offset(&self) -> f64 {
        ((self.t2 - self.t1) + (self.t2 - self.t4)) / 2.0
    }
    /// Its round trip δ (s).
    pub fn round_trip(&self) -> f64 {
        self.t4 - self.t1
    }
}

/// Rounds to the microsecond.
fn micros(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

/// The robot's estimate of the clocks and the link.
#[derive(Clone, Debug)]
pub struct ClockEstimator {
    spec: ClockSpec,
    exchanges: Vec<Exchange>,
}

impl ClockEstimator {
    /// Probes from t = 0 every `spec.period` up to `until` (robot clock) over channels with the
    /// link's models, seeded from `seed`.
    pub fn probe(
        spec: ClockSpec,
        down: &LatencyModel,
        up: &LatencyModel,
        seed: u64,
        until: f64,
    ) -> Result<Self, LatencyError> {
        let mut d = Channel::new(down.clone(), seed ^ 0x5e_c0d0)?;
        let mut u = Channel::new(up.clone(), seed ^ 0x5e_c0e0)?;
        let mut exchanges = Vec::new();
        let mut k = 0u64;
        loop {
            let t1 = k as f64 * spec.period;
            if t1 > until {
                break;
            }
            let arrive = t1 + d.next_delay();
            let t2 = spec.operator_time(arrive);
            let t4 = arrive + u.next_delay();
            exchanges.push(Exchange { t1, t2, t4 });
            k += 1;
        }
        Ok(Self { spec, exchanges })
    }

    /// The exchange standing for robot time `t` with what is back by `now`: the least round
    /// trip among the `window` probes sent on each side of `t` (the nearest back by `now` when
    /// none of those is).
    fn standing(&self, t: f64, now: f64) -> Option<&Exchange> {
        let back: Vec<&Exchange> = self.exchanges.iter().filter(|e| e.t4 <= now).collect();
        let k = (t / self.spec.period).round();
        let w = self.spec.window as f64;
        back.iter()
            .filter(|e| ((e.t1 / self.spec.period) - k).abs() <= w)
            .min_by(|a, b| a.round_trip().total_cmp(&b.round_trip()))
            .or_else(|| {
                back.iter()
                    .min_by(|a, b| (a.t1 - t).abs().total_cmp(&(b.t1 - t).abs()))
            })
            .copied()
    }

    /// The estimated one-way latency of a frame captured at `capture`, with what is back by
    /// `now` (s); `None` before any probe is back.
    pub fn latency(&self, capture: f64, now: f64) -> Option<f64> {
        self.standing(capture, now)
            .map(|e| micros(e.round_trip() / 2.0))
    }

    /// The estimated offset (operator minus robot) at `now`; zero without synchronisation.
    pub fn offset(&self, now: f64) -> Option<f64> {
        match self.spec.sync {
            SyncMode::None => Some(0.0),
            SyncMode::Ntp => self.standing(now, now).map(|e| micros(e.offset())),
        }
    }

    /// The probes.
    pub fn exchanges(&self) -> &[Exchange] {
        &self.exchanges
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn est(spec: ClockSpec, down: f64, up: f64) -> ClockEstimator {
        ClockEstimator::probe(
            spec,
            &LatencyModel::Fixed { latency: down },
            &LatencyModel::Fixed { latency: up },
            1,
            10.0,
        )
        .unwrap()
    }

    #[test]
    fn steady_links_are_estimated_exactly_whatever_the_offset_or_asymmetry() {
        for (offset, down, up) in [(0.0, 0.5, 0.5), (0.2, 0.5, 0.5), (-1.3, 0.25, 1.0)] {
            let spec = ClockSpec {
                offset,
                ..Default::default()
            };
            let e = est(spec, down, up);
            let now = 8.0;
            let (lat, off) = (e.latency(3.0, now).unwrap(), e.offset(now).unwrap());
            // What alignment needs: capture + ΔT̂ on the operator's clock is when it was seen.
            assert!(
                (lat + off - (offset + down)).abs() < 1e-6,
                "{offset} {down} {up}: {lat} {off}"
            );
            if down == up {
                assert_eq!((lat, off), (down, offset));
            }
        }
        // Without synchronisation the offset is taken as zero: alignment is off by it.
        let e = est(
            ClockSpec {
                offset: 0.2,
                sync: SyncMode::None,
                ..Default::default()
            },
            0.5,
            0.5,
        );
        assert_eq!((e.latency(3.0, 8.0), e.offset(8.0)), (Some(0.5), Some(0.0)));
        // Nothing is back before the first round trip.
        assert_eq!(est(ClockSpec::default(), 0.5, 0.5).latency(0.0, 0.9), None);
    }

    #[test]
    fn jitter_leaves_an_error_the_least_round_trip_keeps_small() {
        let spec = ClockSpec::default();
        let jittery = LatencyModel::Uniform {
            latency: 0.5,
            jitter: 0.2,
        };
        let e = ClockEstimator::probe(spec, &jittery, &jittery, 7, 30.0).unwrap();
        let lat = e.latency(15.0, 30.0).unwrap();
        assert!((0.5..0.7).contains(&lat), "{lat}");
        assert!(e.offset(30.0).unwrap().abs() < 0.1);
    }
}
