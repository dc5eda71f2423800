//! Temporal association, as published: detections are matched to tracks by optimal assignment on
//! the cost C = w_pos·min(‖ĉ_track − c_i‖ / d_max, 1) + w_vis·(1 − cos(f_track, f_i)) +
//! δ_cls·[label differs], accepted when C < η. Unmatched detections start tracks; unmatched tracks
//! become disappeared and can be matched again within a grace period, which gives a temporal edge
//! across the gap.
//!
//! Two additions the paper leaves open: ĉ_track is the track's last centroid or that centroid
//! moved on at its velocity ([`Track::predicted`]), whichever is nearer the detection (so an
//! object slid fast is found where it has got to, and one that stood still where it was), and a
//! track that the depth shows still in place (hidden behind something, or there but not
//! detected) can be held to it ([`Hold`]), so a look-alike coming into view within d_max does not take
//! its identity.

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::assignment::{AssignmentError, CostMatrix, solve_gated};
use crate::features::cosine;

/// Weights and thresholds of the temporal association (documented defaults).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrackerConfig {
    /// w_pos: weight of the (normalised, capped) centroid distance.
    pub w_pos: f64,
    /// w_vis: weight of the visual-feature cosine distance.
    pub w_vis: f64,
    /// δ_cls: penalty when the labels differ.
    pub delta_cls: f64,
    /// d_max (m): distance at which the position term saturates.
    pub d_max: f64,
    /// η: a match is accepted when its cost is below this.
    pub eta: f64,
    /// Grace period (s): a disappeared track can be matched again for this long.
    pub grace_period: f64,
    /// A matched track whose centroid moved more than this (m) since its last observation gets a
    /// `moved` edge.
    pub moved_threshold: f64,
    /// Observations before a track is confirmed; a tentative track that is missed is dropped at
    /// once (a one-frame false positive never becomes an object).
    pub min_hits: u32,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            w_pos: 0.5,
            w_vis: 0.3,
            delta_cls: 0.2,
            d_max: 0.3,
            eta: 0.5,
            grace_period: 3.0,
            moved_threshold: 0.03,
            min_hits: 3,
        }
    }
}

/// A detection lifted to 3D with its features, ready to be associated.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// Open-vocabulary label.
    pub label: String,
    /// Centroid (m, world frame).
    pub centroid: Vec3,
    /// Size (m).
    pub size: Vec3,
    /// Visual feature (unit or any length; compared by cosine).
    pub f_img: Vec<f32>,
    /// Pixel box of the detection (u_min, v_min, u_max, v_max); all zero when unknown.
    #[serde(default)]
    pub bbox: [u32; 4],
}

/// Weight of a new view in a track's running appearance (the rest is what it looked like).
pub const APPEARANCE_RATE: f32 = 0.3;

/// A stable track id.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(transparent)]
pub struct TrackId(pub u64);

/// What a temporal edge says about a track between two observations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TemporalLabel {
    /// Seen again where it was.
    SameInstance,
    /// Seen again, displaced by more than the threshold.
    Moved,
    /// First seen.
    Appeared,
    /// Not seen this frame (occluded, removed or missed).
    Disappeared,
    /// Seen again after a gap shorter than the grace period.
    Reappeared,
}

/// A temporal edge of one track.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TemporalEdge {
    /// The track.
    pub track: TrackId,
    /// Frame of the earlier observation (equal to `to_frame` for `appeared`).
    pub from_frame: u64,
    /// Frame of this event.
    pub to_frame: u64,
    /// What happened.
    pub label: TemporalLabel,
    /// Centroid displacement since the earlier observation (m).
    pub displacement: f32,
}

/// Whether a track is being seen.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "state")]
pub enum TrackState {
    /// Matched in the latest frame.
    Active,
    /// Unmatched since `since` (s); can still be matched within the grace period.
    Lost {
        /// Time of the first frame it was missed in.
        since: f64,
    },
    /// Lost for longer than the grace period.
    Gone,
}

/// A track: its last observation and when it was seen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Track {
    /// Stable id.
    pub id: TrackId,
    /// The last observation.
    pub last: Observation,
    /// Frame of the last observation.
    pub last_frame: u64,
    /// Observation time τ + Δt of the last observation (s).
    pub last_seen: f64,
    /// State.
    pub state: TrackState,
    /// Times matched (including the first observation).
    pub hits: u32,
    /// Velocity (m/s) between its last two observations; zero when it moved less than the
    /// moved threshold (noise) or was just seen again after a gap.
    #[serde(default)]
    pub velocity: Vec3,
    /// Its largest horizontal extent over its observations (m): its size when its last view was
    /// only a sliver of it.
    #[serde(default)]
    pub extent: f32,
}

/// Longest time (s) a track's centroid is extrapolated at its velocity.
pub const PREDICT_HORIZON: f64 = 0.5;
/// Fastest velocity (m/s) a track is credited with.
pub const MAX_SPEED: f32 = 2.0;

impl Track {
    /// The predicted centroid ĉ at time `t`: the last centroid moved on at the track's velocity
    /// (for at most [`PREDICT_HORIZON`]), so a fast-moving object is matched where it has got
    /// to, not where it was a frame ago.
    pub fn predicted(&self, t: f64) -> Vec3 {
        let dt = (t - self.last_seen).clamp(0.0, PREDICT_HORIZON) as f32;
        self.last.centroid + self.velocity * dt
    }

    /// Whether the track has been seen often enough to count as an object.
    pub fn confirmed(&self, cfg: &TrackerConfig) -> bool {
        self.hits >= cfg.min_hits
    }
}

/// The outcome of one frame's association.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FrameAssociation {
    /// The track each observation was assigned to, by observation index.
    pub tracks: Vec<TrackId>,
    /// Temporal edges created by this frame.
    pub edges: Vec<TemporalEdge>,
}

/// The association cost between a track's last observation and a detection.
pub fn association_cost(cfg: &TrackerConfig, track: &Observation, det: &Observation) -> f64 {
    cost_from(cfg, track.centroid, track, det)
}

/// The association cost with the track's centroid taken at `centre` (its prediction ĉ).
fn cost_from(cfg: &TrackerConfig, centre: Vec3, track: &Observation, det: &Observation) -> f64 {
    let d = centre.distance(det.centroid) as f64;
    let pos = (d / cfg.d_max).min(1.0);
    let vis = 1.0 - cosine(&track.f_img, &det.f_img);
    let cls = if track.label == det.label { 0.0 } else { 1.0 };
    cfg.w_pos * pos + cfg.w_vis * vis + cfg.delta_cls * cls
}

/// A track that the frame's depth shows still in place (behind something, or there and not
/// detected): it can only be matched within `radius` (m) of where it was last seen, or to a
/// detection of its label whose pixel box meets its last one (what is left visible of it, whose
/// centre can smear far in depth; not the occluder in front of it, whose box meets its too). An object that is still where it was has not jumped to a look-alike that
/// came into view elsewhere in the image.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Hold {
    /// The track.
    pub track: TrackId,
    /// How far from its last centroid a detection may still be it (m).
    pub radius: f32,
}

/// Whether two pixel boxes overlap (false when either is unknown, all zero).
fn boxes_meet(a: [u32; 4], b: [u32; 4]) -> bool {
    let known = |x: [u32; 4]| x != [0; 4];
    known(a) && known(b) && a[0] <= b[2] && b[0] <= a[2] && a[1] <= b[3] && b[1] <= a[3]
}

/// The tracker: all tracks so far.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Tracker {
    /// Settings.
    pub config: TrackerConfig,
    tracks: Vec<Track>,
    next_id: u64,
}

impl Tracker {
    /// A tracker with the given settings.
    pub fn new(config: TrackerConfig) -> Self {
        Self {
            config,
            tracks: Vec::new(),
            next_id: 1,
        }
    }

    /// Every track, in id order.
    pub fn tracks(&self) -> &[Track] {
        &self.tracks
    }

    /// The track with this id.
    pub fn track(&self, id: TrackId) -> Option<&Track> {
        self.tracks.iter().find(|t| t.id == id)
    }

    /// Associates the observations of frame `frame` observed at time `t` (τ_n + Δt_n).
    pub fn update(
        &mut self,
        frame: u64,
        t: f64,
        observations: &[Observation],
    ) -> Result<FrameAssociation, AssignmentError> {
        self.update_held(frame, t, observations, &[])
    }

    /// As [`Tracker::update`], with tracks known to be still in place: each [`Hold`] keeps its
    /// track from matching a detection farther than its radius from where it was last seen.
    pub fn update_held(
        &mut self,
        frame: u64,
        t: f64,
        observations: &[Observation],
        holds: &[Hold],
    ) -> Result<FrameAssociation, AssignmentError> {
        let cfg = self.config;
        // Tracks that can be matched: active, or lost within the grace period.
        for tr in &mut self.tracks {
            if let TrackState::Lost { since } = tr.state
                && t - since > cfg.grace_period
            {
                tr.state = TrackState::Gone;
            }
        }
        let candidates: Vec<usize> = (0..self.tracks.len())
            .filter(|&i| self.tracks[i].state != TrackState::Gone)
            .collect();
        let costs: Vec<f64> = candidates
            .iter()
            .flat_map(|&i| observations.iter().map(move |o| (i, o)))
            .map(|(i, o)| {
                let tr = &self.tracks[i];
                let held = holds.iter().find(|h| h.track == tr.id);
                match held {
                    // Far above η (rejected), finite for the assignment.
                    Some(h)
                        if tr.last.centroid.distance(o.centroid) > h.radius
                            && !(o.label == tr.last.label && boxes_meet(tr.last.bbox, o.bbox)) =>
                    {
                        1e6
                    }
                    // From where it was predicted to be or from where it was last seen,
                    // whichever is nearer: a velocity made of clipped views' shifting centres
                    // must not carry the track away from an object that stood still.
                    _ => cost_from(&cfg, tr.predicted(t), &tr.last, o)
                        .min(association_cost(&cfg, &tr.last, o)),
                }
            })
            .collect();
        let m = CostMatrix::new(candidates.len(), observations.len(), costs)?;
        let pairs = solve_gated(&m, cfg.eta)?;
        let mut out = FrameAssociation {
            tracks: vec![TrackId(0); observations.len()],
            edges: Vec::new(),
        };
        let mut matched_track = vec![false; candidates.len()];
        let mut matched_obs = vec![false; observations.len()];
        for (r, c) in pairs {
            matched_track[r] = true;
            matched_obs[c] = true;
            let tr = &mut self.tracks[candidates[r]];
            let displacement = tr.last.centroid.distance(observations[c].centroid);
            let dt = (t - tr.last_seen) as f32;
            tr.velocity = if matches!(tr.state, TrackState::Active)
                && dt > 0.0
                && displacement as f64 > cfg.moved_threshold
            {
                let v = (observations[c].centroid - tr.last.centroid) / dt;
                v.clamp_length_max(MAX_SPEED)
            } else {
                Vec3::ZERO
            };
            let label = match tr.state {
                TrackState::Lost { .. } => TemporalLabel::Reappeared,
                _ if displacement as f64 > cfg.moved_threshold => TemporalLabel::Moved,
                _ => TemporalLabel::SameInstance,
            };
            out.edges.push(TemporalEdge {
                track: tr.id,
                from_frame: tr.last_frame,
                to_frame: frame,
                label,
                displacement,
            });
            // The appearance the track is matched by is a running mean of its unit features,
            // so one partly occluded view (a histogram mixed with the occluder's colours) does
            // not replace what the object looks like.
            let mut obs = observations[c].clone();
            if tr.last.f_img.len() == obs.f_img.len() {
                let unit = |f: &[f32]| {
                    let n = f.iter().map(|x| x * x).sum::<f32>().sqrt().max(1e-12);
                    f.iter().map(|x| x / n).collect::<Vec<f32>>()
                };
                let (old, new) = (unit(&tr.last.f_img), unit(&obs.f_img));
                obs.f_img = old
                    .iter()
                    .zip(&new)
                    .map(|(a, b)| (1.0 - APPEARANCE_RATE) * a + APPEARANCE_RATE * b)
                    .collect();
            }
            tr.extent = tr.extent.max(obs.size.x.max(obs.size.y));
            tr.last = obs;
            tr.last_frame = frame;
            tr.last_seen = t;
            tr.state = TrackState::Active;
            tr.hits += 1;
            out.tracks[c] = tr.id;
        }
        for (r, &i) in candidates.iter().enumerate() {
            let tr = &mut self.tracks[i];
            if !matched_track[r] && tr.state == TrackState::Active {
                // A tentative track that is missed was never an object.
                tr.state = if tr.hits < cfg.min_hits {
                    TrackState::Gone
                } else {
                    TrackState::Lost { since: t }
                };
                out.edges.push(TemporalEdge {
                    track: tr.id,
                    from_frame: tr.last_frame,
                    to_frame: frame,
                    label: TemporalLabel::Disappeared,
                    displacement: 0.0,
                });
            }
        }
        for (c, o) in observations
            .iter()
            .enumerate()
            .filter(|(c, _)| !matched_obs[*c])
        {
            let id = TrackId(self.next_id.max(1));
            self.next_id = id.0 + 1;
            self.tracks.push(Track {
                id,
                last: o.clone(),
                last_frame: frame,
                last_seen: t,
                state: TrackState::Active,
                hits: 1,
                velocity: Vec3::ZERO,
                extent: o.size.x.max(o.size.y),
            });
            out.tracks[c] = id;
            out.edges.push(TemporalEdge {
                track: id,
                from_frame: frame,
                to_frame: frame,
                label: TemporalLabel::Appeared,
                displacement: 0.0,
            });
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obs(label: &str, x: f32, f: [f32; 2]) -> Observation {
        Observation {
            label: label.into(),
            centroid: Vec3::new(x, 0.0, 0.05),
            size: Vec3::splat(0.08),
            f_img: f.to_vec(),
            bbox: [0; 4],
        }
    }

    #[test]
    fn the_cost_formula_on_hand_computed_values() {
        let cfg = TrackerConfig::default();
        // 0.15 m apart (half of d_max), orthogonal features, same label:
        // 0.5·0.5 + 0.3·(1 − 0) + 0 = 0.55.
        let c = association_cost(
            &cfg,
            &obs("mug", 0.0, [1.0, 0.0]),
            &obs("mug", 0.15, [0.0, 1.0]),
        );
        assert!((c - 0.55).abs() < 1e-6, "{c}");
        // 1 m apart saturates at 1; identical features; labels differ: 0.5 + 0 + 0.2 = 0.7.
        let c = association_cost(
            &cfg,
            &obs("mug", 0.0, [1.0, 1.0]),
            &obs("cup", 1.0, [2.0, 2.0]),
        );
        assert!((c - 0.7).abs() < 1e-6, "{c}");
        // 60° between features: cos = 0.5 → 0.3·0.5 = 0.15.
        let c = association_cost(
            &cfg,
            &obs("mug", 0.0, [1.0, 0.0]),
            &obs("mug", 0.0, [0.5, 0.866_025_4]),
        );
        assert!((c - 0.15).abs() < 1e-6, "{c}");
        assert_eq!(cosine(&[], &[1.0]), 1.0);
    }

    #[test]
    fn tracks_persist_move_disappear_and_reappear_within_the_grace_period() {
        // Confirm tracks at once, to follow each step by hand.
        let mut t = Tracker::new(TrackerConfig {
            min_hits: 1,
            ..TrackerConfig::default()
        });
        let red = [1.0, 0.0];
        let blue = [0.0, 1.0];
        let f0 = t
            .update(0, 0.0, &[obs("mug", 0.0, red), obs("mug", 0.3, blue)])
            .unwrap();
        assert_eq!(f0.tracks, vec![TrackId(1), TrackId(2)]);
        assert!(f0.edges.iter().all(|e| e.label == TemporalLabel::Appeared));
        // Frame 1: the red mug moved 5 cm; listed second.
        let f1 = t
            .update(1, 0.1, &[obs("mug", 0.3, blue), obs("mug", 0.05, red)])
            .unwrap();
        assert_eq!(f1.tracks, vec![TrackId(2), TrackId(1)]);
        let e = f1.edges.iter().find(|e| e.track == TrackId(1)).unwrap();
        assert_eq!(e.label, TemporalLabel::Moved);
        assert!((e.displacement - 0.05).abs() < 1e-6);
        // Frame 2: the red mug is occluded.
        let f2 = t.update(2, 0.2, &[obs("mug", 0.3, blue)]).unwrap();
        assert!(
            f2.edges
                .iter()
                .any(|e| e.track == TrackId(1) && e.label == TemporalLabel::Disappeared)
        );
        assert!(matches!(
            t.track(TrackId(1)).unwrap().state,
            TrackState::Lost { .. }
        ));
        // Frame 3, 1.5 s later (within the 3 s grace period): it is back with its old id.
        let f3 = t
            .update(3, 1.7, &[obs("mug", 0.3, blue), obs("mug", 0.06, red)])
            .unwrap();
        assert_eq!(f3.tracks, vec![TrackId(2), TrackId(1)]);
        let e = f3.edges.iter().find(|e| e.track == TrackId(1)).unwrap();
        assert_eq!(
            (e.label, e.from_frame, e.to_frame),
            (TemporalLabel::Reappeared, 1, 3)
        );
        // A look-alike far away is a new track, not a re-identification.
        let f4 = t
            .update(
                4,
                1.8,
                &[
                    obs("mug", 0.3, blue),
                    obs("mug", 0.06, red),
                    obs("mug", 2.0, red),
                ],
            )
            .unwrap();
        assert_eq!(f4.tracks[2], TrackId(3));
    }

    #[test]
    fn a_held_track_is_not_matched_to_a_look_alike_elsewhere() {
        // A red mug is tracked, then hidden; a red mug appears 0.15 m away (within d_max).
        let red = [1.0, 0.0];
        let mut free = Tracker::new(TrackerConfig::default());
        for k in 0..3 {
            free.update(k, 0.1 * k as f64, &[obs("mug", 0.0, red)])
                .unwrap();
        }
        let mut held = free.clone();
        let mut sliver = free.clone();
        // Unheld, the association takes it for the mug that moved.
        let a = free.update(3, 0.3, &[obs("mug", 0.15, red)]).unwrap();
        assert_eq!(a.tracks, [TrackId(1)]);
        // Held where it was (its place is occluded), the look-alike is a new track, and the
        // mug, hidden, is lost (not moved).
        let hold = Hold {
            track: TrackId(1),
            radius: 0.1,
        };
        let a = held
            .update_held(3, 0.3, &[obs("mug", 0.15, red)], &[hold])
            .unwrap();
        assert_eq!(a.tracks, [TrackId(2)]);
        assert!(
            a.edges
                .iter()
                .any(|e| e.track == TrackId(1) && e.label == TemporalLabel::Disappeared)
        );
        // What is left visible of it, smeared far in depth but in the same part of the image,
        // is still it.
        sliver.tracks[0].last.bbox = [100, 100, 140, 150];
        let far = Observation {
            bbox: [120, 90, 150, 110],
            ..obs("mug", 0.15, red)
        };
        let a = sliver.update_held(3, 0.3, &[far], &[hold]).unwrap();
        assert_eq!(a.tracks, [TrackId(1)]);
        // Within the radius it is matched as before.
        let a = held
            .update_held(
                4,
                0.4,
                &[obs("mug", 0.05, red), obs("mug", 0.15, red)],
                &[hold],
            )
            .unwrap();
        assert_eq!(a.tracks[0], TrackId(1));
    }

    #[test]
    fn a_fast_moving_track_is_matched_where_it_is_predicted_to_be() {
        // A mug slides at 1.2 m/s (12 cm a frame at 10 Hz) and is missed in two frames: 36 cm
        // from its last view the next time, where the position term saturates (cost 0.5, not
        // below η), and 0 from its prediction ĉ.
        let red = [1.0, 0.0];
        let mut t = Tracker::new(TrackerConfig::default());
        for k in 0..3 {
            t.update(k, 0.1 * k as f64, &[obs("mug", 0.12 * k as f32, red)])
                .unwrap();
        }
        assert!((t.tracks()[0].velocity.x - 1.2).abs() < 1e-3);
        let mut still = t.clone();
        still.tracks[0].velocity = Vec3::ZERO;
        for tr in [&mut t, &mut still] {
            tr.update(3, 0.3, &[]).unwrap();
            tr.update(4, 0.4, &[]).unwrap();
        }
        assert_eq!(
            t.update(5, 0.5, &[obs("mug", 0.60, red)]).unwrap().tracks,
            [TrackId(1)]
        );
        // From its last centroid alone it would be a new object.
        assert_ne!(
            still
                .update(5, 0.5, &[obs("mug", 0.60, red)])
                .unwrap()
                .tracks,
            [TrackId(1)]
        );
        // Standing still, a track has no velocity: noise below the moved threshold is not one.
        let mut s = Tracker::new(TrackerConfig::default());
        for k in 0..3 {
            s.update(k, 0.1 * k as f64, &[obs("mug", 0.01 * (k % 2) as f32, red)])
                .unwrap();
        }
        assert_eq!(s.tracks()[0].velocity, Vec3::ZERO);
    }

    #[test]
    fn a_tentative_track_that_is_missed_is_dropped() {
        let mut t = Tracker::new(TrackerConfig::default());
        t.update(
            0,
            0.0,
            &[obs("ball", 0.0, [1.0, 0.0]), obs("ghost", 0.5, [0.0, 1.0])],
        )
        .unwrap();
        for k in 1..3 {
            t.update(k, 0.1 * k as f64, &[obs("ball", 0.0, [1.0, 0.0])])
                .unwrap();
        }
        let cfg = t.config;
        assert!(t.track(TrackId(1)).unwrap().confirmed(&cfg));
        assert_eq!(t.track(TrackId(2)).unwrap().state, TrackState::Gone);
        // The confirmed one survives a miss.
        t.update(3, 0.3, &[]).unwrap();
        assert!(matches!(
            t.track(TrackId(1)).unwrap().state,
            TrackState::Lost { .. }
        ));
    }

    #[test]
    fn after_the_grace_period_a_track_is_gone() {
        let mut t = Tracker::new(TrackerConfig {
            min_hits: 1,
            ..TrackerConfig::default()
        });
        t.update(0, 0.0, &[obs("ball", 0.0, [1.0, 0.0])]).unwrap();
        t.update(1, 0.1, &[]).unwrap();
        let f = t.update(2, 5.0, &[obs("ball", 0.0, [1.0, 0.0])]).unwrap();
        assert_eq!(f.tracks, vec![TrackId(2)]);
        assert_eq!(t.track(TrackId(1)).unwrap().state, TrackState::Gone);
    }
}
