//! A small TF buffer: the `/tf_static` and `/tf` transforms of a bag, looked up as
//! `target_from_source` at a time, the way `tf2`'s `lookupTransform` does (static edges hold at
//! all times; dynamic ones are interpolated between their samples).

use std::collections::HashMap;

use glam::{DQuat, DVec3};

use super::msgs::TransformStamped;

/// How far past its first or last sample a dynamic edge is held (s).
pub const EXTRAPOLATION_LIMIT: f64 = 0.1;

/// One edge's pose `parent_from_child` in f64.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rigid {
    /// Translation (m).
    pub translation: DVec3,
    /// Rotation (unit).
    pub rotation: DQuat,
}

impl Rigid {
    /// The identity.
    pub const IDENTITY: Self = Self {
        translation: DVec3::ZERO,
        rotation: DQuat::IDENTITY,
    };

    /// `self ∘ rhs`.
    pub fn compose(&self, rhs: &Rigid) -> Rigid {
        Rigid {
            translation: self.translation + self.rotation * rhs.translation,
            rotation: (self.rotation * rhs.rotation).normalize(),
        }
    }

    fn lerp(&self, other: &Rigid, s: f64) -> Rigid {
        Rigid {
            translation: self.translation.lerp(other.translation, s),
            rotation: self.rotation.slerp(other.rotation, s),
        }
    }
}

/// Why a transform could not be looked up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TfError {
    /// No edge has this frame as its child, and it is not the target.
    #[error(
        "frame `{frame}` does not connect to `{target}`: no transform has it as child_frame_id"
    )]
    Unconnected {
        /// The frame with no parent.
        frame: String,
        /// The frame looked for.
        target: String,
    },
    /// The frames form a loop.
    #[error("the transforms from `{0}` form a loop")]
    Loop(String),
    /// A dynamic edge has no sample near the time.
    #[error(
        "no transform `{parent}` -> `{child}` within {EXTRAPOLATION_LIMIT} s of t = {t:.3} s (samples from {first:.3} to {last:.3} s)"
    )]
    Extrapolation {
        /// Parent frame.
        parent: String,
        /// Child frame.
        child: String,
        /// The time asked for (s).
        t: f64,
        /// First sample (s).
        first: f64,
        /// Last sample (s).
        last: f64,
    },
}

#[derive(Clone, Debug, Default)]
struct Edge {
    parent: String,
    /// Static pose, when the edge came from `/tf_static`.
    fixed: Option<Rigid>,
    /// Dynamic samples (time in s, pose), sorted by time.
    samples: Vec<(f64, Rigid)>,
}

/// The transforms of a bag, by child frame.
#[derive(Clone, Debug, Default)]
pub struct TfBuffer {
    edges: HashMap<String, Edge>,
}

/// The pose of a `TransformStamped`, or `None` when it is not finite or its rotation has no
/// direction.
pub fn rigid_of(t: &TransformStamped) -> Option<Rigid> {
    let v = t.transform.translation;
    let q = t.transform.rotation;
    let translation = DVec3::new(v.x, v.y, v.z);
    let rotation = DQuat::from_xyzw(q.x, q.y, q.z, q.w);
    let len = rotation.length();
    (translation.is_finite() && rotation.is_finite() && len > 1e-9).then(|| Rigid {
        translation,
        rotation: rotation / len,
    })
}

impl TfBuffer {
    /// Adds an edge `parent_from_child`: static, or a sample at time `t` (s).
    pub fn add(&mut self, parent: &str, child: &str, pose: Rigid, t: Option<f64>) {
        let e = self.edges.entry(child.to_string()).or_default();
        e.parent = parent.to_string();
        match t {
            None => e.fixed = Some(pose),
            Some(t) => {
                let at = e.samples.partition_point(|(s, _)| *s <= t);
                e.samples.insert(at, (t, pose));
            }
        }
    }

    /// Whether no transform was added.
    pub fn is_empty(&self) -> bool {
        self.edges.is_empty()
    }

    /// The parent of `frame`, if any edge has it as child.
    pub fn parent(&self, frame: &str) -> Option<&str> {
        self.edges.get(frame).map(|e| e.parent.as_str())
    }

    /// The root of `frame`'s chain (the frame itself when it has no parent).
    pub fn root_of(&self, frame: &str) -> Result<String, TfError> {
        let mut f = frame.to_string();
        for _ in 0..=self.edges.len() {
            match self.parent(&f) {
                Some(p) => f = p.to_string(),
                None => return Ok(f),
            }
        }
        Err(TfError::Loop(frame.to_string()))
    }

    fn edge_at(&self, child: &str, e: &Edge, t: f64) -> Result<Rigid, TfError> {
        if let Some(p) = e.fixed
            && e.samples.is_empty()
        {
            return Ok(p);
        }
        let s = &e.samples;
        let (first, last) = (s[0].0, s[s.len() - 1].0);
        if t < first - EXTRAPOLATION_LIMIT || t > last + EXTRAPOLATION_LIMIT {
            if let Some(p) = e.fixed {
                return Ok(p);
            }
            return Err(TfError::Extrapolation {
                parent: e.parent.clone(),
                child: child.to_string(),
                t,
                first,
                last,
            });
        }
        let k = s.partition_point(|(u, _)| *u <= t);
        Ok(match k {
            0 => s[0].1,
            k if k == s.len() => s[k - 1].1,
            k => {
                let (t0, a) = s[k - 1];
                let (t1, b) = s[k];
                let w = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
                a.lerp(&b, w)
            }
        })
    }

    /// `target_from_source` at time `t` (s), walking from `source` up to `target`.
    pub fn lookup(&self, target: &str, source: &str, t: f64) -> Result<Rigid, TfError> {
        let mut pose = Rigid::IDENTITY;
        let mut frame = source.to_string();
        for _ in 0..=self.edges.len() {
            if frame == target {
                return Ok(pose);
            }
            let Some(e) = self.edges.get(&frame) else {
                return Err(TfError::Unconnected {
                    frame,
                    target: target.to_string(),
                });
            };
            pose = self.edge_at(&frame, e, t)?.compose(&pose);
            frame = e.parent.clone();
        }
        Err(TfError::Loop(source.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shift(x: f64, y: f64, z: f64) -> Rigid {
        Rigid {
            translation: DVec3::new(x, y, z),
            rotation: DQuat::IDENTITY,
        }
    }

    #[test]
    fn chains_compose_parent_first() {
        let mut tf = TfBuffer::default();
        // world -> base rotated 90° about z, base -> camera 1 m along the base's x.
        tf.add(
            "world",
            "base",
            Rigid {
                translation: DVec3::new(0.0, 0.0, 1.0),
                rotation: DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2),
            },
            None,
        );
        tf.add("base", "camera", shift(1.0, 0.0, 0.0), None);
        let p = tf.lookup("world", "camera", 0.0).unwrap();
        // The camera sits 1 m along world y, 1 m up.
        assert!((p.translation - DVec3::new(0.0, 1.0, 1.0)).length() < 1e-12);
        assert_eq!(tf.root_of("camera").unwrap(), "world");
        assert_eq!(tf.lookup("camera", "camera", 0.0).unwrap(), Rigid::IDENTITY);
    }

    #[test]
    fn dynamic_edges_interpolate_and_refuse_to_extrapolate() {
        let mut tf = TfBuffer::default();
        tf.add("world", "cam", shift(0.0, 0.0, 0.0), Some(1.0));
        tf.add("world", "cam", shift(1.0, 0.0, 0.0), Some(2.0));
        let p = tf.lookup("world", "cam", 1.25).unwrap();
        assert!((p.translation.x - 0.25).abs() < 1e-12);
        assert!((tf.lookup("world", "cam", 2.05).unwrap().translation.x - 1.0).abs() < 1e-12);
        assert!(matches!(
            tf.lookup("world", "cam", 3.0),
            Err(TfError::Extrapolation { .. })
        ));
        assert!(matches!(
            tf.lookup("map", "cam", 1.0),
            Err(TfError::Unconnected { .. })
        ));
    }

    #[test]
    fn loops_are_errors_not_hangs() {
        let mut tf = TfBuffer::default();
        tf.add("a", "b", Rigid::IDENTITY, None);
        tf.add("b", "a", Rigid::IDENTITY, None);
        assert!(matches!(
            tf.lookup("world", "a", 0.0),
            Err(TfError::Loop(_))
        ));
        assert!(matches!(tf.root_of("a"), Err(TfError::Loop(_))));
    }
}
