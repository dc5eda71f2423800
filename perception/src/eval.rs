//! Evaluation of the scene graph against ground truth (the paper's Tables I–II, measured
//! automatically where the paper used human judges, plus MOT-style identity metrics).
//!
//! - **Node accuracy**: a track is correct when one ground-truth instance accounts for most of its
//!   observations, its most frequent label is that instance's label or a synonym, and its mean
//!   centroid error against that instance is within `centroid_tol`. Tracks with no ground-truth
//!   instance (false positives) count as wrong.
//! - **Spatial-edge accuracy**: a predicted edge (subject, relation, object) in a frame is correct
//!   when both ends map to instances and the relation holds between the instances' true boxes
//!   (same inference and thresholds).
//! - **Temporal-edge accuracy**: both ends of the edge are the same true instance and the label is
//!   right: `appeared` when the instance had not been visible before; `disappeared` when it is not
//!   visible at the edge's frame; `reappeared` when both ends are the same instance; `moved` when its
//!   true displacement is at least half the moved threshold; `same_instance` when it is at most the
//!   threshold.
//! - **Identity switches** and **fragmentations** per ground-truth instance, over the frames it is
//!   detected in (as in the CLEAR MOT metrics).

use std::collections::{BTreeMap, BTreeSet, HashMap};

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::Pose;
use crate::graph::SceneGraph;
use crate::spatial::{Box3, SpatialConfig, relations};
use crate::tracking::{TemporalLabel, TrackId};

/// One instance's truth in one frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrueInstance {
    /// Instance id (as in the id images).
    pub id: u32,
    /// Label.
    pub label: String,
    /// Synonyms.
    pub synonyms: Vec<String>,
    /// Axis-aligned box centre (m).
    pub centre: Vec3,
    /// Axis-aligned box size (m).
    pub size: Vec3,
    /// Pixels of it the camera sees.
    pub visible_pixels: usize,
}

/// The truth of one frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrueFrame {
    /// Frame index.
    pub frame: u64,
    /// Camera pose.
    pub world_from_camera: Pose,
    /// Instances (visible or not).
    pub instances: Vec<TrueInstance>,
}

/// Tolerances of the evaluation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalConfig {
    /// Largest mean centroid error of a correct node (m), or half the object's largest extent if
    /// that is more: the estimate must lie within the object. The lifted centroid is that of the
    /// visible surface, off the body centre by up to half the object's depth, and more for
    /// objects cut by the image border or L-shaped ones.
    pub centroid_tol: f32,
    /// An instance counts as visible with at least this many pixels.
    pub min_visible: usize,
    /// Tracks observed fewer times are tentative and not scored (the tracker's `min_hits`).
    pub min_track_observations: usize,
    /// The tracker's moved threshold (m).
    pub moved_threshold: f32,
    /// Spatial thresholds (must be the ones the graph was built with).
    pub spatial: SpatialConfig,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            centroid_tol: 0.05,
            min_visible: 20,
            min_track_observations: 3,
            moved_threshold: 0.03,
            spatial: SpatialConfig::default(),
        }
    }
}

/// The accuracies of one sequence.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    /// Tracks.
    pub tracks: usize,
    /// Correct tracks.
    pub correct_tracks: usize,
    /// Node accuracy.
    pub node_accuracy: f64,
    /// Spatial edges evaluated.
    pub spatial_edges: usize,
    /// Spatial-edge accuracy.
    pub spatial_accuracy: f64,
    /// Temporal edges evaluated.
    pub temporal_edges: usize,
    /// Temporal-edge accuracy.
    pub temporal_accuracy: f64,
    /// Identity switches.
    pub id_switches: usize,
    /// Fragmentations.
    pub fragmentations: usize,
    /// Temporal-edge outcomes by label: (correct, total).
    pub temporal_by_label: BTreeMap<String, (usize, usize)>,
    /// Why each wrong track is wrong.
    pub wrong_tracks: Vec<String>,
}

fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 { 1.0 } else { a as f64 / b as f64 }
}

/// One observation of a track: frame, ground-truth instance, label, centroid.
type Seen = (u64, Option<u32>, String, Vec3);

/// Evaluates a scene graph against per-frame truth (frames matched by index).
pub fn evaluate(graph: &SceneGraph, truth: &[TrueFrame], cfg: &EvalConfig) -> EvalReport {
    let truth_of: HashMap<u64, &TrueFrame> = truth.iter().map(|t| (t.frame, t)).collect();
    let inst = |f: u64, id: u32| {
        truth_of
            .get(&f)
            .and_then(|t| t.instances.iter().find(|i| i.id == id))
    };
    let visible =
        |f: u64, id: u32| inst(f, id).is_some_and(|i| i.visible_pixels >= cfg.min_visible);
    // Each track's observations: (frame, gt id, label, centroid).
    let mut obs: BTreeMap<TrackId, Vec<Seen>> = BTreeMap::new();
    for g in &graph.frames {
        for n in &g.nodes {
            obs.entry(n.track)
                .or_default()
                .push((g.frame, n.gt_id, n.label.clone(), n.centroid));
        }
    }
    // Track → its majority instance (when that instance is most of its observations).
    let mut owner: HashMap<TrackId, u32> = HashMap::new();
    let mut correct_tracks = 0;
    let mut wrong = Vec::new();
    for (t, list) in obs
        .iter()
        .filter(|(_, l)| l.len() >= cfg.min_track_observations)
    {
        let mut count: HashMap<u32, usize> = HashMap::new();
        for (_, g, _, _) in list {
            if let Some(g) = g {
                *count.entry(*g).or_default() += 1;
            }
        }
        let Some((&gid, &c)) = count
            .iter()
            .max_by_key(|(id, c)| (**c, std::cmp::Reverse(**id)))
        else {
            wrong.push(format!(
                "track {}: no ground-truth instance ({} observations)",
                t.0,
                list.len()
            ));
            continue;
        };
        if 2 * c <= list.len() {
            wrong.push(format!(
                "track {}: instance {gid} is only {c} of {} observations",
                t.0,
                list.len()
            ));
            continue;
        }
        owner.insert(*t, gid);
        let mut labels: HashMap<&str, usize> = HashMap::new();
        for (_, _, l, _) in list {
            *labels.entry(l.as_str()).or_default() += 1;
        }
        let label = labels
            .iter()
            .max_by_key(|(l, c)| (**c, std::cmp::Reverse(**l)))
            .map(|x| *x.0)
            .unwrap_or("");
        let mine: Vec<(u64, Vec3)> = list
            .iter()
            .filter(|o| o.1 == Some(gid))
            .map(|o| (o.0, o.3))
            .collect();
        let errs: Vec<f32> = mine
            .iter()
            .filter_map(|(f, c)| inst(*f, gid).map(|i| i.centre.distance(*c)))
            .collect();
        let mean_err = errs.iter().sum::<f32>() / errs.len().max(1) as f32;
        let label_ok = mine
            .first()
            .and_then(|(f, _)| inst(*f, gid))
            .is_some_and(|i| i.label == label || i.synonyms.iter().any(|s| s == label));
        let extent = mine
            .first()
            .and_then(|(f, _)| inst(*f, gid))
            .map(|i| i.size.max_element())
            .unwrap_or(0.0);
        let tol = cfg.centroid_tol.max(0.5 * extent);
        if label_ok && !errs.is_empty() && mean_err <= tol {
            correct_tracks += 1;
        } else {
            wrong.push(format!(
                "track {} (instance {gid}): label `{label}` {}, mean centroid error {mean_err:.3} m",
                t.0,
                if label_ok { "right" } else { "wrong" }
            ));
        }
    }
    let scored = obs
        .values()
        .filter(|l| l.len() >= cfg.min_track_observations)
        .count();
    // Spatial edges.
    let (mut sp_ok, mut sp_all) = (0, 0);
    for g in &graph.frames {
        let Some(tf) = truth_of.get(&g.frame) else {
            continue;
        };
        for e in &g.spatial {
            sp_all += 1;
            let (Some(a), Some(b)) = (owner.get(&e.subject), owner.get(&e.object)) else {
                continue;
            };
            let (Some(ia), Some(ib)) = (inst(g.frame, *a), inst(g.frame, *b)) else {
                continue;
            };
            let ba = Box3 {
                centre: ia.centre,
                size: ia.size,
            };
            let bb = Box3 {
                centre: ib.centre,
                size: ib.size,
            };
            if a != b
                && relations(&ba, &bb, &tf.world_from_camera, &cfg.spatial).contains(&e.relation)
            {
                sp_ok += 1;
            }
        }
    }
    // Temporal edges.
    let mut first_visible: HashMap<u32, u64> = HashMap::new();
    let mut frames_sorted: Vec<u64> = truth.iter().map(|t| t.frame).collect();
    frames_sorted.sort();
    for &f in &frames_sorted {
        for i in &truth_of[&f].instances {
            if i.visible_pixels >= cfg.min_visible {
                first_visible.entry(i.id).or_insert(f);
            }
        }
    }
    let gt_at = |track: TrackId, frame: u64| -> Option<u32> {
        obs.get(&track)?
            .iter()
            .find(|o| o.0 == frame)
            .and_then(|o| o.1)
    };
    let mut by_label: BTreeMap<String, (usize, usize)> = BTreeMap::new();
    let (mut te_ok, mut te_all) = (0, 0);
    for g in &graph.frames {
        for e in &g.temporal {
            te_all += 1;
            let name = format!("{:?}", e.label).to_lowercase();
            let entry = by_label.entry(name).or_default();
            entry.1 += 1;
            let ok = match e.label {
                TemporalLabel::Appeared => gt_at(e.track, e.to_frame)
                    .is_some_and(|id| first_visible.get(&id).is_some_and(|f| e.to_frame <= f + 2)),
                TemporalLabel::Disappeared => {
                    gt_at(e.track, e.from_frame).is_some_and(|id| !visible(e.to_frame, id))
                }
                TemporalLabel::Reappeared | TemporalLabel::Moved | TemporalLabel::SameInstance => {
                    match (gt_at(e.track, e.from_frame), gt_at(e.track, e.to_frame)) {
                        (Some(a), Some(b)) if a == b => {
                            let d = match (inst(e.from_frame, a), inst(e.to_frame, a)) {
                                (Some(x), Some(y)) => x.centre.distance(y.centre),
                                _ => f32::NAN,
                            };
                            match e.label {
                                // The gap is there by construction; the ends must agree.
                                TemporalLabel::Reappeared => true,
                                TemporalLabel::Moved => d >= 0.5 * cfg.moved_threshold,
                                _ => d <= cfg.moved_threshold,
                            }
                        }
                        _ => false,
                    }
                }
            };
            if ok {
                te_ok += 1;
                entry.0 += 1;
            }
        }
    }
    // Identity switches and fragmentations per instance.
    let (mut switches, mut frags) = (0, 0);
    let ids: BTreeSet<u32> = truth
        .iter()
        .flat_map(|t| t.instances.iter().map(|i| i.id))
        .collect();
    for id in ids {
        let mut last_track: Option<TrackId> = None;
        let mut was_tracked = false;
        let mut gap = false;
        for g in &graph.frames {
            if !visible(g.frame, id) {
                continue;
            }
            match g.nodes.iter().find(|n| n.gt_id == Some(id)) {
                Some(n) => {
                    if last_track.is_some_and(|t| t != n.track) {
                        switches += 1;
                    }
                    if gap && was_tracked {
                        frags += 1;
                    }
                    last_track = Some(n.track);
                    was_tracked = true;
                    gap = false;
                }
                None => gap = true,
            }
        }
    }
    EvalReport {
        tracks: scored,
        correct_tracks,
        node_accuracy: ratio(correct_tracks, scored),
        spatial_edges: sp_all,
        spatial_accuracy: ratio(sp_ok, sp_all),
        temporal_edges: te_all,
        temporal_accuracy: ratio(te_ok, te_all),
        id_switches: switches,
        fragmentations: frags,
        temporal_by_label: by_label,
        wrong_tracks: wrong,
    }
}
