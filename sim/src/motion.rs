//! Scripted poses over time for kinematic bodies.

use glam::Vec3;
use stovsg_core::Pose;

/// A piecewise path of poses: linear interpolation of position and spherical interpolation of
/// orientation between keyframes; held at the first pose before it starts and at the last after.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseTrack {
    keys: Vec<(f64, Pose)>,
}

/// Why a set of keyframes is not a track.
#[derive(Debug, PartialEq, thiserror::Error)]
pub enum TrackError {
    /// No keyframes.
    #[error("a motion needs at least one keyframe")]
    Empty,
    /// Times that are not finite, negative or not strictly increasing.
    #[error(
        "keyframe {index}: time {time} s must be finite, ≥ 0 and later than the keyframe before"
    )]
    BadTime {
        /// Index of the keyframe.
        index: usize,
        /// Its time.
        time: f64,
    },
}

impl PoseTrack {
    /// A track from `(time, pose)` keyframes with strictly increasing, non-negative times.
    pub fn new(keys: Vec<(f64, Pose)>) -> Result<Self, TrackError> {
        if keys.is_empty() {
            return Err(TrackError::Empty);
        }
        let mut last = f64::NEG_INFINITY;
        for (index, (time, _)) in keys.iter().enumerate() {
            if !(time.is_finite() && *time >= 0.0 && *time > last) {
                return Err(TrackError::BadTime { index, time: *time });
            }
            last = *time;
        }
        Ok(Self { keys })
    }

    /// The keyframes.
    pub fn keys(&self) -> &[(f64, Pose)] {
        &self.keys
    }

    /// Time of the last keyframe (s).
    pub fn end_time(&self) -> f64 {
        self.keys.last().map(|k| k.0).unwrap_or(0.0)
    }

    /// The pose at time `t` (s).
    pub fn sample(&self, t: f64) -> Pose {
        let i = self.keys.partition_point(|(kt, _)| *kt <= t);
        if i == 0 {
            return self.keys[0].1;
        }
        if i == self.keys.len() {
            return self.keys[i - 1].1;
        }
        let (t0, p0) = self.keys[i - 1];
        let (t1, p1) = self.keys[i];
        let s = ((t - t0) / (t1 - t0)) as f32;
        Pose::new(
            p0.translation.lerp(p1.translation, s),
            p0.rotation.slerp(p1.rotation, s).normalize(),
        )
    }

    /// Mean linear speed between keyframes `i` and `i + 1` (m/s), for reports.
    pub fn segment_speed(&self, i: usize) -> Option<f32> {
        let (t0, p0) = self.keys.get(i)?;
        let (t1, p1) = self.keys.get(i + 1)?;
        Some(Vec3::distance(p0.translation, p1.translation) / (t1 - t0) as f32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(x: f32, yaw: f32) -> Pose {
        Pose::from_xyz_rpy([x, 0.0, 0.0], [0.0, 0.0, yaw])
    }

    #[test]
    fn interpolates_and_holds_at_the_ends() {
        let tr = PoseTrack::new(vec![(1.0, at(0.0, 0.0)), (3.0, at(1.0, 1.0))]).unwrap();
        assert_eq!(tr.sample(0.0), at(0.0, 0.0));
        assert_eq!(tr.sample(5.0), at(1.0, 1.0));
        let mid = tr.sample(2.0);
        assert!((mid.translation.x - 0.5).abs() < 1e-6);
        assert!((mid.rotation.angle_between(at(0.0, 0.5).rotation)).abs() < 1e-5);
        assert!((tr.segment_speed(0).unwrap() - 0.5).abs() < 1e-6);
    }

    #[test]
    fn rejects_bad_times() {
        assert_eq!(PoseTrack::new(vec![]), Err(TrackError::Empty));
        let e = PoseTrack::new(vec![(1.0, at(0.0, 0.0)), (1.0, at(1.0, 0.0))]).unwrap_err();
        assert_eq!(
            e,
            TrackError::BadTime {
                index: 1,
                time: 1.0
            }
        );
        assert!(PoseTrack::new(vec![(f64::NAN, at(0.0, 0.0))]).is_err());
    }
}
