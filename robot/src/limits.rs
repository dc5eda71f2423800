//! Joint limits shared by trajectory generation and the skill executor.

use serde::{Deserialize, Serialize};

/// Position, velocity and acceleration limits of one revolute joint (rad, rad/s, rad/s²).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointLimit {
    /// Lowest position (rad).
    pub lower: f64,
    /// Highest position (rad).
    pub upper: f64,
    /// Speed limit (rad/s).
    pub velocity: f64,
    /// Acceleration limit (rad/s²).
    pub acceleration: f64,
}

/// A joint command that breaks a [`JointLimit`].
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("joint position {value} rad outside [{lower}, {upper}]")]
pub struct LimitError {
    /// The offending value.
    pub value: f64,
    /// Lower bound.
    pub lower: f64,
    /// Upper bound.
    pub upper: f64,
}

impl JointLimit {
    /// Checks a position against the limits (NaN is rejected).
    pub fn check(&self, q: f64) -> Result<(), LimitError> {
        if q >= self.lower && q <= self.upper {
            Ok(())
        } else {
            Err(LimitError {
                value: q,
                lower: self.lower,
                upper: self.upper,
            })
        }
    }

    /// Shortest time to move `dq` rad from rest to rest under the speed and acceleration limits
    /// (a trapezoidal or triangular velocity profile).
    pub fn min_move_time(&self, dq: f64) -> f64 {
        let d = dq.abs();
        let (v, a) = (self.velocity, self.acceleration);
        if d * a <= v * v {
            2.0 * (d / a).sqrt()
        } else {
            d / v + v / a
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const L: JointLimit = JointLimit {
        lower: -1.0,
        upper: 2.0,
        velocity: std::f64::consts::PI,
        acceleration: 20.0,
    };

    #[test]
    fn check_rejects_out_of_range_and_nan() {
        assert!(L.check(0.5).is_ok());
        assert!(L.check(2.5).is_err());
        assert!(L.check(f64::NAN).is_err());
    }

    #[test]
    fn move_time_matches_the_profiles() {
        // Triangular: d = a t²/4.
        let t = L.min_move_time(0.2);
        assert!((20.0 * t * t / 4.0 - 0.2).abs() < 1e-12);
        // Trapezoidal: cruise at v, ramps of v/a each.
        let t = L.min_move_time(3.0);
        assert!((t - (3.0 / L.velocity + L.velocity / 20.0)).abs() < 1e-12);
    }
}
