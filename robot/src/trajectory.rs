//! Time-parameterised joint trajectories (as ROS `trajectory_msgs/JointTrajectory`) and their
//! generation within speed and acceleration limits.

use serde::{Deserialize, Serialize};

use crate::limits::JointLimit;

/// One waypoint: positions and velocities of every joint at a time from the start.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryPoint {
    /// Joint positions (rad or m).
    pub positions: Vec<f64>,
    /// Joint velocities (rad/s or m/s).
    pub velocities: Vec<f64>,
    /// Time from the start of the trajectory (s).
    pub time_from_start: f64,
}

/// A joint trajectory; points are strictly increasing in time, the first at t ≥ 0.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectory {
    /// Joint names, in the order of every point's values.
    pub joint_names: Vec<String>,
    /// The waypoints.
    pub points: Vec<TrajectoryPoint>,
}

/// Why a trajectory is refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TrajectoryError {
    /// No points.
    #[error("the trajectory has no points")]
    Empty,
    /// A point with the wrong number of values.
    #[error("point {point}: {got} values for {expected} joints")]
    Width {
        /// Point index.
        point: usize,
        /// Values present.
        got: usize,
        /// Joints named.
        expected: usize,
    },
    /// Times not finite, negative or not increasing.
    #[error("point {point}: time {time} s is not after the point before")]
    Time {
        /// Point index.
        point: usize,
        /// Its time.
        time: f64,
    },
    /// A position outside the joint's limits.
    #[error("point {point}: joint `{joint}` at {value:.4} outside [{lower:.4}, {upper:.4}]")]
    Position {
        /// Point index.
        point: usize,
        /// Joint name.
        joint: String,
        /// Value.
        value: f64,
        /// Lower limit.
        lower: f64,
        /// Upper limit.
        upper: f64,
    },
    /// A speed above the joint's limit (given or implied by consecutive points).
    #[error("point {point}: joint `{joint}` moves at {speed:.3} rad/s, above its limit {limit:.3}")]
    Speed {
        /// Point index.
        point: usize,
        /// Joint name.
        joint: String,
        /// The speed.
        speed: f64,
        /// The limit.
        limit: f64,
    },
}

impl JointTrajectory {
    /// Duration (s): the last point's time.
    pub fn duration(&self) -> f64 {
        self.points.last().map(|p| p.time_from_start).unwrap_or(0.0)
    }

    /// The final positions.
    pub fn goal(&self) -> Option<&[f64]> {
        self.points.last().map(|p| p.positions.as_slice())
    }

    /// Checks structure, limits and speeds (with 1 % slack for rounding).
    pub fn validate(&self, limits: &[JointLimit]) -> Result<(), TrajectoryError> {
        if self.points.is_empty() {
            return Err(TrajectoryError::Empty);
        }
        let n = self.joint_names.len();
        let mut last_t = f64::NEG_INFINITY;
        for (i, p) in self.points.iter().enumerate() {
            for got in [p.positions.len(), p.velocities.len()] {
                if got != n || limits.len() != n {
                    return Err(TrajectoryError::Width {
                        point: i,
                        got,
                        expected: n,
                    });
                }
            }
            if !(p.time_from_start.is_finite()
                && p.time_from_start >= 0.0
                && p.time_from_start > last_t)
            {
                return Err(TrajectoryError::Time {
                    point: i,
                    time: p.time_from_start,
                });
            }
            for (k, l) in limits.iter().enumerate() {
                let v = p.positions[k];
                if l.check(v).is_err() {
                    return Err(TrajectoryError::Position {
                        point: i,
                        joint: self.joint_names[k].clone(),
                        value: v,
                        lower: l.lower,
                        upper: l.upper,
                    });
                }
                let mut speed = p.velocities[k].abs();
                if i > 0 {
                    let prev = &self.points[i - 1];
                    let dt = p.time_from_start - prev.time_from_start;
                    speed = speed.max((v - prev.positions[k]).abs() / dt);
                }
                if speed.is_nan() || speed > l.velocity * 1.01 {
                    return Err(TrajectoryError::Speed {
                        point: i,
                        joint: self.joint_names[k].clone(),
                        speed,
                        limit: l.velocity,
                    });
                }
            }
            last_t = p.time_from_start;
        }
        Ok(())
    }

    /// Positions and velocities at time `t` (cubic Hermite between points; held at the ends).
    pub fn sample(&self, t: f64) -> (Vec<f64>, Vec<f64>) {
        let pts = &self.points;
        let i = pts.partition_point(|p| p.time_from_start <= t);
        if i == 0 {
            return (pts[0].positions.clone(), vec![0.0; pts[0].positions.len()]);
        }
        if i == pts.len() {
            let last = &pts[i - 1];
            return (last.positions.clone(), vec![0.0; last.positions.len()]);
        }
        let (a, b) = (&pts[i - 1], &pts[i]);
        let h = b.time_from_start - a.time_from_start;
        let s = (t - a.time_from_start) / h;
        let (h00, h10, h01, h11) = (
            2.0 * s.powi(3) - 3.0 * s * s + 1.0,
            s.powi(3) - 2.0 * s * s + s,
            -2.0 * s.powi(3) + 3.0 * s * s,
            s.powi(3) - s * s,
        );
        let (d00, d10, d01, d11) = (
            6.0 * s * s - 6.0 * s,
            3.0 * s * s - 4.0 * s + 1.0,
            -6.0 * s * s + 6.0 * s,
            3.0 * s * s - 2.0 * s,
        );
        let mut pos = Vec::with_capacity(a.positions.len());
        let mut vel = Vec::with_capacity(a.positions.len());
        for k in 0..a.positions.len() {
            let (p0, p1, v0, v1) = (
                a.positions[k],
                b.positions[k],
                a.velocities[k],
                b.velocities[k],
            );
            pos.push(h00 * p0 + h10 * h * v0 + h01 * p1 + h11 * h * v1);
            vel.push((d00 * p0 + d10 * h * v0 + d01 * p1 + d11 * h * v1) / h);
        }
        (pos, vel)
    }
}

/// Position and velocity at time `t` of a rest-to-rest trapezoidal (or triangular) profile that
/// covers `d ≥ 0` in time `total` with acceleration ramps of `t_acc` each.
fn trapezoid(d: f64, total: f64, t_acc: f64, t: f64) -> (f64, f64) {
    if d == 0.0 || total <= 0.0 {
        return (0.0, 0.0);
    }
    let v = d / (total - t_acc);
    let a = v / t_acc;
    if t <= t_acc {
        (0.5 * a * t * t, a * t)
    } else if t <= total - t_acc {
        (0.5 * a * t_acc * t_acc + v * (t - t_acc), v)
    } else {
        let r = (total - t).max(0.0);
        (d - 0.5 * a * r * r, a * r)
    }
}

/// A synchronised rest-to-rest joint move from `start` to `goal`: every joint follows a trapezoidal
/// profile of the same duration, the shortest that keeps each within its speed and acceleration
/// limit; sampled every `dt` seconds.
pub fn joint_move(
    names: &[String],
    limits: &[JointLimit],
    start: &[f64],
    goal: &[f64],
    dt: f64,
) -> JointTrajectory {
    // The slowest joint sets the duration; the ramp time is shared (v/a of that joint).
    let mut total: f64 = 0.0;
    let mut t_acc: f64 = 0.0;
    for (k, l) in limits.iter().enumerate() {
        let d = (goal[k] - start[k]).abs();
        let t = l.min_move_time(d);
        if t > total {
            total = t;
            t_acc = if d * l.acceleration <= l.velocity * l.velocity {
                t / 2.0
            } else {
                l.velocity / l.acceleration
            };
        }
    }
    let total = total.max(dt);
    let t_acc = t_acc.clamp(dt / 2.0, total / 2.0);
    let steps = (total / dt).ceil().max(1.0) as usize;
    let points = (0..=steps)
        .map(|i| {
            let t = total * i as f64 / steps as f64;
            let (mut positions, mut velocities) = (Vec::new(), Vec::new());
            for k in 0..start.len() {
                let d = goal[k] - start[k];
                let (s, v) = trapezoid(d.abs(), total, t_acc, t);
                positions.push(start[k] + s * d.signum());
                velocities.push(v * d.signum());
            }
            TrajectoryPoint {
                positions,
                velocities,
                time_from_start: t,
            }
        })
        .collect();
    JointTrajectory {
        joint_names: names.to_vec(),
        points,
    }
}

/// A trajectory through `waypoints` (joint positions) timed so that the tool moves along them at
/// `speed` along `distances` (cumulative path length at each waypoint, m), with a trapezoidal
/// speed profile of acceleration `accel` (m/s²), slowed down if any joint would exceed its limit.
pub fn timed_path(
    names: &[String],
    limits: &[JointLimit],
    waypoints: &[Vec<f64>],
    distances: &[f64],
    speed: f64,
    accel: f64,
) -> JointTrajectory {
    let length = *distances.last().unwrap_or(&0.0);
    let mut speed = speed;
    loop {
        let t_acc = (speed / accel).min((length / accel).sqrt());
        let v = if t_acc > 0.0 {
            (accel * t_acc).min(speed)
        } else {
            speed
        };
        let total = if length <= 0.0 {
            0.05
        } else {
            length / v + t_acc
        };
        // Time at which the profile has covered distance s.
        let time_at = |s: f64| -> f64 {
            if length <= 0.0 {
                return total * s;
            }
            let s_acc = 0.5 * v * t_acc;
            if s <= s_acc {
                (2.0 * s / accel).sqrt()
            } else if s <= length - s_acc {
                t_acc + (s - s_acc) / v
            } else {
                total - (2.0 * (length - s).max(0.0) / accel).sqrt()
            }
        };
        let times: Vec<f64> = distances.iter().map(|s| time_at(*s)).collect();
        let mut points: Vec<TrajectoryPoint> = Vec::with_capacity(waypoints.len());
        let mut too_fast = false;
        for (i, q) in waypoints.iter().enumerate() {
            let vel: Vec<f64> = if i == 0 || i + 1 == waypoints.len() {
                vec![0.0; q.len()]
            } else {
                let dtt = times[i + 1] - times[i - 1];
                (0..q.len())
                    .map(|k| (waypoints[i + 1][k] - waypoints[i - 1][k]) / dtt)
                    .collect()
            };
            if i > 0 {
                let dtt = times[i] - times[i - 1];
                too_fast |= (0..q.len())
                    .any(|k| (q[k] - waypoints[i - 1][k]).abs() / dtt > limits[k].velocity * 0.95);
            }
            let t = if i > 0 && times[i] <= points[i - 1].time_from_start {
                points[i - 1].time_from_start + 1e-4
            } else {
                times[i]
            };
            points.push(TrajectoryPoint {
                positions: q.clone(),
                velocities: vel,
                time_from_start: t,
            });
        }
        if !too_fast || speed < 1e-3 {
            return JointTrajectory {
                joint_names: names.to_vec(),
                points,
            };
        }
        speed *= 0.7;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> Vec<JointLimit> {
        vec![
            JointLimit {
                lower: -3.0,
                upper: 3.0,
                velocity: std::f64::consts::PI,
                acceleration: 20.0,
            };
            2
        ]
    }

    #[test]
    fn joint_moves_respect_limits_and_arrive() {
        let names = vec!["a".to_string(), "b".to_string()];
        let t = joint_move(&names, &limits(), &[0.0, 0.0], &[2.5, -0.3], 0.01);
        t.validate(&limits()).unwrap();
        assert_eq!(t.goal().unwrap(), &[2.5, -0.3]);
        let expected = limits()[0].min_move_time(2.5);
        assert!(
            (t.duration() - expected).abs() < 0.011,
            "{} vs {expected}",
            t.duration()
        );
        // Sampled accelerations stay within the limit (finite differences, some slack for sampling).
        for w in t.points.windows(2) {
            let dt = w[1].time_from_start - w[0].time_from_start;
            for k in 0..2 {
                let a = (w[1].velocities[k] - w[0].velocities[k]).abs() / dt;
                assert!(a <= 20.0 * 1.05, "acceleration {a}");
            }
        }
        let (p, v) = t.sample(t.duration() + 1.0);
        assert_eq!(p, vec![2.5, -0.3]);
        assert_eq!(v, vec![0.0, 0.0]);
    }

    #[test]
    fn validation_names_the_fault() {
        let names = vec!["a".to_string(), "b".to_string()];
        let mut t = joint_move(&names, &limits(), &[0.0, 0.0], &[1.0, 1.0], 0.01);
        t.points[3].positions[1] = 5.0;
        assert!(matches!(
            t.validate(&limits()),
            Err(TrajectoryError::Position { point: 3, .. })
        ));
        let mut t = joint_move(&names, &limits(), &[0.0, 0.0], &[1.0, 1.0], 0.01);
        t.points[5].time_from_start = 0.0;
        assert!(matches!(
            t.validate(&limits()),
            Err(TrajectoryError::Time { point: 5, .. })
        ));
        let fast = JointTrajectory {
            joint_names: names.clone(),
            points: vec![
                TrajectoryPoint {
                    positions: vec![0.0, 0.0],
                    velocities: vec![0.0, 0.0],
                    time_from_start: 0.0,
                },
                TrajectoryPoint {
                    positions: vec![1.0, 0.0],
                    velocities: vec![0.0, 0.0],
                    time_from_start: 0.1,
                },
            ],
        };
        assert!(matches!(
            fast.validate(&limits()),
            Err(TrajectoryError::Speed { .. })
        ));
    }

    #[test]
    fn timed_paths_slow_down_for_joint_limits() {
        let names = vec!["a".to_string(), "b".to_string()];
        let wps: Vec<Vec<f64>> = (0..=10).map(|i| vec![i as f64 * 0.3, 0.0]).collect();
        let dist: Vec<f64> = (0..=10).map(|i| i as f64 * 0.01).collect();
        // 0.1 m at 1 m/s would need 30 rad/s on joint a.
        let t = timed_path(&names, &limits(), &wps, &dist, 1.0, 2.0);
        t.validate(&limits()).unwrap();
    }
}
