//! Blocked-motion detection, as the xArm controller does it (its C31, "collision caused abnormal
//! current"): a joint that lags far behind its trajectory while the move runs, or that has not
//! reached its goal a while after the trajectory ended, is blocked by something. The xArm
//! emulator ([`crate::xarm::controller`]) and the episode's simulated backend
//! ([`crate::sim_backend`]) both watch their moves with a [`BlockedMotion`], so a scripted program
//! and an episode meet a blocked arm in the same way.
//!
//! The simulated arm has no current sensing worth the name (its motors are PD-driven joint
//! motors), so tracking error stands in for the controller's current model: a blocked joint
//! shows both.

/// Joint tracking error while a move runs (rad) beyond which it counts as blocked, by collision
/// sensitivity 1–5 (0 turns the check off; the controller's default is 3). Free moves of the
/// simulated arm track their trajectories within about 3 mrad (the scripted checks' moves at up
/// to 60°/s, `robot/sim/tests/integration/check_moves.rs`; the 0.17 rad once measured for a wrist
/// move from home was the gripper pushing the soda can), so these limits catch only gross
/// blocking early; blocking of any size is caught at the goal ([`SETTLE_TOLERANCE`]).
pub const COLLISION_TRACKING: [f64; 6] = [f64::INFINITY, 1.2, 0.9, 0.6, 0.45, 0.35];
/// Once a move's trajectory has ended and [`SETTLE_TIME`] has passed, every joint must be within
/// this of its goal (rad, 0.5°) or the arm is blocked at it, unless the check is off.
pub const SETTLE_TOLERANCE: f64 = 0.5 * std::f64::consts::PI / 180.0;
/// How long the tracking error must last to count (s): contact, not a transient.
pub const COLLISION_DWELL: f64 = 0.05;
/// How long after its trajectory ends a move may take to settle on its goal (s).
pub const SETTLE_TIME: f64 = 0.5;
/// The controller's default collision sensitivity.
pub const DEFAULT_SENSITIVITY: u8 = 3;

/// Where a finished move stands on its goal.
#[derive(Clone, Debug, PartialEq)]
pub enum Settle {
    /// Within [`SETTLE_TOLERANCE`] (or the check is off and the settling time has passed).
    Settled,
    /// Not yet, but still within its settling time.
    Settling,
    /// Short of its goal after the settling time: blocked (the reason).
    Blocked(String),
}

/// The collision check of one arm's moves.
#[derive(Clone, Debug)]
pub struct BlockedMotion {
    sensitivity: u8,
    /// Time the tracking error has been beyond the limit (s).
    blocked_for: f64,
    /// Largest tracking error since the last [`BlockedMotion::reset`] (rad).
    peak: f64,
}

impl Default for BlockedMotion {
    fn default() -> Self {
        Self::new(DEFAULT_SENSITIVITY)
    }
}

impl BlockedMotion {
    /// A check at collision sensitivity `sensitivity` (0 = off, 1–5; larger values count as 5).
    pub fn new(sensitivity: u8) -> Self {
        Self {
            sensitivity: sensitivity.min(5),
            blocked_for: 0.0,
            peak: 0.0,
        }
    }

    /// The collision sensitivity (0 = off, 1–5).
    pub fn sensitivity(&self) -> u8 {
        self.sensitivity
    }

    /// Changes the sensitivity (0 = off, 1–5; larger values count as 5).
    pub fn set_sensitivity(&mut self, sensitivity: u8) {
        self.sensitivity = sensitivity.min(5);
    }

    /// Largest joint tracking error (rad) seen since the last reset.
    pub fn peak(&self) -> f64 {
        self.peak
    }

    /// Forgets the peak and any dwell in progress (the controller's `clean_error`).
    pub fn reset(&mut self) {
        self.peak = 0.0;
        self.blocked_for = 0.0;
    }

    /// One step of `dt` seconds of a running move whose largest joint error from where its
    /// trajectory has the joints now is `err` (rad): the reason when the arm is blocked (the
    /// error beyond the sensitivity's limit for [`COLLISION_DWELL`]).
    pub fn track(&mut self, err: f64, dt: f64) -> Option<String> {
        self.peak = self.peak.max(err);
        let limit = COLLISION_TRACKING[self.sensitivity as usize];
        if err > limit {
            self.blocked_for += dt;
        } else {
            self.blocked_for = 0.0;
        }
        if self.blocked_for + 1e-9 < COLLISION_DWELL {
            return None;
        }
        self.blocked_for = 0.0;
        Some(format!(
            "tracking error {err:.3} rad beyond {limit} rad for {COLLISION_DWELL} s"
        ))
    }

    /// A finished move `since_end` seconds after its trajectory ended, `off` (rad, largest joint)
    /// from its goal.
    pub fn settle(&self, off: f64, since_end: f64) -> Settle {
        if off <= SETTLE_TOLERANCE {
            Settle::Settled
        } else if since_end < SETTLE_TIME {
            Settle::Settling
        } else if self.sensitivity == 0 {
            Settle::Settled
        } else {
            Settle::Blocked(format!(
                "{off:.4} rad short of the goal {SETTLE_TIME} s after the move"
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tracking_counts_only_after_the_dwell_and_restarts_below_the_limit() {
        let mut b = BlockedMotion::new(3);
        let dt = 0.002;
        // 24 steps (0.048 s) beyond the limit, one below: not blocked.
        for _ in 0..24 {
            assert_eq!(b.track(0.7, dt), None);
        }
        assert_eq!(b.track(0.1, dt), None);
        for _ in 0..24 {
            assert_eq!(b.track(0.7, dt), None);
        }
        // The 25th consecutive step makes 0.05 s.
        assert!(b.track(0.7, dt).unwrap().contains("0.700 rad beyond 0.6"));
        assert_eq!(b.peak(), 0.7);
        b.reset();
        assert_eq!(b.peak(), 0.0);
    }

    #[test]
    fn sensitivity_sets_the_limit_and_zero_turns_the_check_off() {
        let dt = 0.01;
        let blocked_at = |s: u8, err: f64| {
            let mut b = BlockedMotion::new(s);
            (0..10).any(|_| b.track(err, dt).is_some())
        };
        assert!(!blocked_at(0, 100.0));
        assert!(!blocked_at(1, 1.1) && blocked_at(1, 1.3));
        assert!(!blocked_at(5, 0.3) && blocked_at(5, 0.4));
        assert!(blocked_at(9, 0.4), "values above 5 count as 5");
    }

    #[test]
    fn settling_allows_its_time_then_calls_the_arm_blocked() {
        let b = BlockedMotion::new(3);
        assert_eq!(b.settle(0.001, 0.0), Settle::Settled);
        assert_eq!(b.settle(0.02, 0.4), Settle::Settling);
        assert!(matches!(b.settle(0.02, 0.5), Settle::Blocked(r) if r.contains("0.0200 rad")));
        assert_eq!(BlockedMotion::new(0).settle(0.02, 0.5), Settle::Settled);
    }
}
