//! Building the simulated scene of a scenario over a link: the events, in time order, compiled to
//! keyframed motions of their objects (moves, occluders sliding onto the line of sight, objects
//! appearing and being removed) and pushes that physics takes.

use std::collections::BTreeMap;

use glam::{Quat, Vec3};
use stovsg_latency::LatencyModel;
use stovsg_perception::Pose;
use stovsg_sim::scene::NewObject;
use stovsg_sim::{BodyKind, PlacedObject, PoseTrack, Scene};

use crate::ScenarioError;
use crate::scenario::{
    Anchor, Anchors, DEFAULT_FRACTION, DEFAULT_SLIDE, EventKind, EventSpec, HIDDEN_DEPTH,
    REMOVE_HEIGHT, Scenario, WINDOW_SHARE,
};

/// Keyframes per object so far.
type Keys = BTreeMap<String, Vec<(f64, Pose)>>;

/// The scene being built: its objects, their keyframes so far, and the removed ones.
struct Timeline {
    scene: Scene,
    keys: Keys,
    removed: Vec<String>,
    camera: Vec3,
}

/// One event being compiled: its index, start time (s), object and that object's pose then.
struct Step<'a> {
    k: usize,
    e: &'a EventSpec,
    start: f64,
    name: String,
    placed: PlacedObject,
    now: Pose,
    /// The longest an anchored event may take (s).
    cap: Option<f64>,
}

impl Step<'_> {
    /// A duration `d` (s) held to the event's cap.
    fn fit(&self, d: f64) -> f64 {
        self.cap.map_or(d, |c| d.min(c)).max(1e-3)
    }
}

impl Timeline {
    /// Where `name` is at `t` (s): on its keyframes so far, else where it was placed.
    fn pose_of(&self, name: &str, t: f64) -> Pose {
        match self.keys.get(name) {
            Some(k) if !k.is_empty() => PoseTrack::new(k.clone())
                .map(|tr| tr.sample(t))
                .unwrap_or(k[0].1),
            _ => self
                .scene
                .objects
                .iter()
                .find(|o| o.name == name)
                .map(|o| o.pose)
                .unwrap_or(Pose::IDENTITY),
        }
    }

    /// Sets where `name` starts, unless earlier keyframes already decide it.
    fn start_at(&mut self, name: &str, pose: Pose) {
        if let Some(o) = self.scene.objects.iter_mut().find(|o| o.name == name)
            && !self.keys.contains_key(name)
        {
            o.pose = pose;
        }
    }
}

impl Scenario {
    /// The scene of an episode over this link: objects with their scripted motion compiled from
    /// the events.
    pub fn build(&self, down: &LatencyModel, up: &LatencyModel) -> Result<Scene, ScenarioError> {
        let anchors = self.anchors(down, up);
        let scene = self.scene.clone();
        let mut tl = Timeline {
            camera: scene.camera.world_from_camera.translation,
            scene,
            keys: BTreeMap::new(),
            removed: Vec::new(),
        };
        for (start, k) in self.event_order(&anchors) {
            let e = &self.file.event[k];
            let (at, from) = (&e.at, e.from);
            if start < 0.0 {
                return Err(self.error(
                    at.span(),
                    &format!("event[{k}].at"),
                    format!(
                        "the event starts at {start:.3} s, before time 0 (anchor `{from:?}` is at {:.3} s)",
                        anchors.of(from)
                    ),
                ));
            }
            let name = e.object.get_ref().clone();
            if e.kind == EventKind::Push {
                self.push(&mut tl, k, start)?;
                continue;
            }
            let placed = tl
                .scene
                .objects
                .iter()
                .find(|o| o.name == name)
                .expect("validated")
                .clone();
            let cap = match from {
                Anchor::Seen | Anchor::Issue => {
                    Some(((anchors.arrival - start) * WINDOW_SHARE).max(1e-3))
                }
                _ => None,
            };
            let step = Step {
                k,
                e,
                start,
                now: tl.pose_of(&name, start),
                name,
                placed,
                cap,
            };
            let new_keys = match e.kind {
                // Handled above: no keyframes.
                EventKind::Push => continue,
                EventKind::Move => self.move_keys(&mut tl, &step)?,
                EventKind::Occlude => occlude_keys(&mut tl, &step),
                EventKind::Appear => appear_keys(&mut tl, &step),
                EventKind::Remove => remove_keys(&mut tl, &step),
            };
            self.add_keys(&mut tl, &step, new_keys)?;
        }
        self.motions(tl)
    }

    /// The events in the order they are compiled: by start time, occlusions after everything
    /// else (they are placed once the motions of their targets are known).
    fn event_order(&self, anchors: &Anchors) -> Vec<(f64, usize)> {
        let mut order: Vec<(f64, usize)> = self
            .file
            .event
            .iter()
            .enumerate()
            .map(|(k, e)| {
                let (at, from) = (&e.at, e.from);
                (anchors.of(from) + at.get_ref(), k)
            })
            .collect();
        order.sort_by(|a, b| {
            let occ = |k: usize| self.file.event[k].kind == EventKind::Occlude;
            (occ(a.1), a.0, a.1)
                .partial_cmp(&(occ(b.1), b.0, b.1))
                .expect("finite times")
        });
        order
    }

    /// A push: no script, the body stays dynamic and physics takes the push.
    fn push(&self, tl: &mut Timeline, k: usize, start: f64) -> Result<(), ScenarioError> {
        let e = &self.file.event[k];
        let name = e.object.get_ref();
        let v = *e.velocity.as_ref().expect("validated").get_ref();
        let o = tl
            .scene
            .objects
            .iter_mut()
            .find(|o| &o.name == name)
            .expect("validated");
        if o.body != BodyKind::Dynamic || tl.keys.contains_key(name) {
            return Err(self.error(
                e.object.span(),
                &format!("event[{k}].object"),
                format!("`{name}` can be pushed only when dynamic and not scripted"),
            ));
        }
        o.pushes.push(stovsg_sim::Push {
            at: start,
            velocity: Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32),
        });
        Ok(())
    }

    /// A move along its waypoints, at its speed or in its duration, turning about the vertical
    /// by its share of `turn` at each waypoint.
    fn move_keys(&self, tl: &mut Timeline, s: &Step) -> Result<Vec<(f64, Pose)>, ScenarioError> {
        let (e, k, now) = (s.e, s.k, s.now);
        let path = e.path.as_ref().expect("validated");
        let turn = e.turn.as_ref().map_or(0.0, |t| *t.get_ref());
        let mut poses = Vec::new();
        for (j, p) in path.get_ref().iter().enumerate() {
            let f = format!("event[{k}].path[{j}]");
            let o = tl
                .scene
                .place_object(
                    &self.source,
                    &f,
                    &NewObject {
                        name: &s.name,
                        kind: &s.placed.kind.name,
                        position: p,
                        rpy: [0.0; 3],
                        body: s.placed.body,
                    },
                )
                .map_err(|err| self.error(path.span(), &f, err.detail()))?;
            // The object keeps its orientation, turned about the vertical by its share of `turn`
            // (by waypoint); a resting waypoint keeps it resting at the height of the object as
            // it is turned then.
            let share = (j + 1) as f32 / path.get_ref().len() as f32;
            let rotation = Quat::from_rotation_z(turn * share) * now.rotation;
            let mut at = o.pose.translation;
            if p.len() == 2 {
                at.z = stovsg_sim::scene::resting_height(&s.placed.kind.shape, rotation);
            }
            poses.push(Pose::new(at, rotation));
        }
        let mut lengths = Vec::new();
        let mut last = now.translation;
        for p in &poses {
            lengths.push(last.distance(p.translation) as f64);
            last = p.translation;
        }
        let total: f64 = lengths.iter().sum::<f64>().max(1e-6);
        let d = s.fit(match &e.speed {
            Some(v) => total / v.get_ref(),
            None => e.duration_or(1.0),
        });
        let mut new_keys = vec![(s.start, now)];
        let mut t = s.start;
        for (p, l) in poses.iter().zip(&lengths) {
            t += d * (l / total).max(1e-6);
            new_keys.push((t, *p));
        }
        Ok(new_keys)
    }

    /// The event's keyframes after the object's earlier ones; an event that starts before the
    /// last one of its object ends is refused.
    fn add_keys(
        &self,
        tl: &mut Timeline,
        s: &Step,
        new_keys: Vec<(f64, Pose)>,
    ) -> Result<(), ScenarioError> {
        let list = tl.keys.entry(s.name.clone()).or_default();
        if let Some((t_end, _)) = list.last()
            && new_keys[0].0 < *t_end - 1e-9
        {
            return Err(self.error(
                s.e.at.span(),
                &format!("event[{}].at", s.k),
                format!(
                    "`{}` is still in an earlier event until {t_end:.3} s; this one starts at {:.3} s",
                    s.name, new_keys[0].0
                ),
            ));
        }
        for kf in new_keys {
            if list.last().is_none_or(|l| kf.0 > l.0 + 1e-9) {
                list.push(kf);
            }
        }
        Ok(())
    }

    /// Every scripted object's keyframes as its motion (from t = 0); scripted and removed bodies
    /// become kinematic.
    fn motions(&self, tl: Timeline) -> Result<Scene, ScenarioError> {
        let Timeline {
            mut scene,
            mut keys,
            removed,
            ..
        } = tl;
        if let Some(o) = scene
            .objects
            .iter()
            .find(|o| !o.pushes.is_empty() && keys.contains_key(&o.name))
        {
            return Err(self.error(
                0..0,
                "event",
                format!(
                    "`{}` is pushed and also scripted: a scripted body is not moved by physics",
                    o.name
                ),
            ));
        }
        for o in &mut scene.objects {
            if let Some(mut k) = keys.remove(&o.name) {
                if k[0].0 > 0.0 {
                    k.insert(0, (0.0, o.pose));
                }
                o.motion = Some(PoseTrack::new(k).map_err(|e| {
                    self.error(0..0, &format!("event (object `{}`)", o.name), e.to_string())
                })?);
                if removed.contains(&o.name) {
                    o.body = BodyKind::Kinematic;
                }
                if o.body == BodyKind::Fixed {
                    o.body = BodyKind::Kinematic;
                }
            }
        }
        Ok(scene)
    }
}

/// An occluder sliding onto the line of sight from the camera to its target, `fraction` of the way
/// (shifted across it by `shift`), turned to face the camera; from `side` when given.
fn occlude_keys(tl: &mut Timeline, s: &Step) -> Vec<(f64, Pose)> {
    let e = s.e;
    let camera = tl.camera;
    let target = e.target.as_ref().expect("validated");
    let fraction = e
        .fraction
        .as_ref()
        .map_or(DEFAULT_FRACTION, |f| *f.get_ref());
    let d = s.fit(e.duration_or(DEFAULT_SLIDE));
    let c = tl.pose_of(target.get_ref(), s.start + d).translation;
    let mut p = c + (camera - c) * fraction as f32;
    if let Some(shift) = &e.shift {
        // Across the line of sight, in its vertical plane.
        let ray = (camera - c).normalize_or_zero();
        let up = (Vec3::Z - ray * ray.dot(Vec3::Z)).normalize_or_zero();
        p += up * *shift.get_ref();
    }
    let towards = Vec3::new(camera.x - p.x, camera.y - p.y, 0.0);
    let yaw = towards.y.atan2(towards.x);
    // Turned to face the camera, keeping the object's own orientation in the file (a forearm
    // lying across the line of sight).
    let at_p = Pose::new(p, Quat::from_rotation_z(yaw) * s.placed.pose.rotation);
    let from_pose = match e.side {
        Some(side) => {
            let lateral = Vec3::new(-towards.y, towards.x, 0.0).normalize_or_zero();
            let waiting = Pose::new(p + lateral * side, at_p.rotation);
            // It waits to the side from the start.
            tl.start_at(&s.name, waiting);
            waiting
        }
        None => s.now,
    };
    vec![(s.start, from_pose), (s.start + d, at_p)]
}

/// An object rising from under the table to where it was placed.
fn appear_keys(tl: &mut Timeline, s: &Step) -> Vec<(f64, Pose)> {
    let d = s.fit(s.e.duration_or(DEFAULT_SLIDE));
    let mut hidden = s.placed.pose;
    hidden.translation.z = -HIDDEN_DEPTH;
    tl.start_at(&s.name, hidden);
    vec![(s.start, hidden), (s.start + d, s.placed.pose)]
}

/// An object lifted out of view.
fn remove_keys(tl: &mut Timeline, s: &Step) -> Vec<(f64, Pose)> {
    let d = s.fit(s.e.duration_or(DEFAULT_SLIDE));
    let mut up = s.now;
    up.translation.z += REMOVE_HEIGHT;
    tl.removed.push(s.name.clone());
    vec![(s.start, s.now), (s.start + d, up)]
}
