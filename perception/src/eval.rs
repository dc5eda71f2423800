//! Evaluation of the scene graph against ground truth (the paper's Tables I–II, measured
//! automatically where the paper used human judges, plus MOT-style identity metrics).
//!
//! Truth comes from the simulator, never from the pipeline's own rules:
//! - **Node accuracy**: a track is correct when one ground-truth instance accounts for most of its
//!   observations, its most frequent label is that instance's label or a synonym, and its mean
//!   centroid error against that instance is within `centroid_tol` (or half the object's largest
//!   extent). Tracks with no ground-truth instance (false positives) count as wrong.
//! - **Object recall**: of the instances visible in at least the tracker's `min_hits` frames, the
//!   share that own a correct track (a missed object lowers it; node accuracy alone would not).
//! - **Spatial-edge accuracy**: a predicted edge is correct when both ends map to instances and
//!   the relation holds between them in the simulator: `on` = resting contact with the support's
//!   top face, `inside` = the centre within the container's interior (both recorded by the
//!   simulator in [`TrueInstance`]); `next_to` and the view relations from the true boxes with the
//!   evaluator's own thresholds ([`EvalConfig`]), not the graph's [`crate::spatial`] rules.
//! - **Temporal-edge accuracy**: both ends of the edge are the same true instance and the label is
//!   right: `appeared` when the instance became visible at most `min_hits` frames before;
//!   `disappeared` when it is not visible at the edge's frame; `reappeared` when it was really
//!   unseen in every frame in between; `moved` when its true displacement is at least half the
//!   tracker's moved threshold, `same_instance` when it is less (the bands do not overlap).
//! - **Identity switches** and **fragmentations** per ground-truth instance, over the frames it is
//!   detected in (as in the CLEAR MOT metrics).
//!
//! Thresholds shared with the graph (the moved threshold, `min_hits`) are read from the tracker
//! settings the graph carries ([`SceneGraph::tracker`]), so they are defined once. A figure over zero items has no value: it is
//! `None` (JSON `null`) with the reason, never 1.

use std::collections::{BTreeMap, BTreeSet, HashMap};

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::graph::SceneGraph;
use crate::spatial::Relation;
use crate::tracking::{TemporalLabel, TrackId};

pub use stovsg_core::truth::{TrueFrame, TrueInstance};
use stovsg_core::{InstanceId, Pose};

/// Tolerances of the evaluation, the evaluator's own (thresholds it shares with the graph come
/// from the tracker's configuration, see [`evaluate`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalConfig {
    /// Largest mean centroid error of a correct node (m), or half the object's largest extent if
    /// that is more: the estimate must lie within the object. The lifted centroid is that of the
    /// visible surface, off the body centre by up to half the object's depth, and more for
    /// objects cut by the image border or L-shaped ones.
    pub centroid_tol: f32,
    /// An instance counts as visible with at least this many pixels.
    pub min_visible: usize,
    /// True `next_to`: footprint gap of the true boxes below this (m), neither on nor in the other.
    pub near_gap: f32,
    /// True view relations only for pairs whose true centres are closer than this (m).
    pub view_range: f32,
    /// True view relations: camera-frame offset of the true centres beyond this (m).
    pub view_margin: f32,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            centroid_tol: 0.05,
            min_visible: 20,
            near_gap: 0.10,
            view_range: 0.5,
            view_margin: 0.03,
        }
    }
}

/// A share of correct items, absent (with the reason) when there was nothing to score.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Accuracy {
    /// Correct items.
    pub correct: usize,
    /// Items scored.
    pub total: usize,
    /// `correct / total`; `None` when `total` is 0.
    pub value: Option<f64>,
    /// Why there is no value.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

impl Accuracy {
    /// `correct` of `total` `what` (a plural noun for the reason: "tracks", "spatial edges").
    pub fn of(correct: usize, total: usize, what: &str) -> Self {
        Self {
            correct,
            total,
            value: (total > 0).then(|| correct as f64 / total as f64),
            reason: (total == 0).then(|| format!("no {what} to score")),
        }
    }
}

/// The accuracies of one sequence.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    /// Node accuracy over the confirmed tracks.
    pub node_accuracy: Accuracy,
    /// Share of the visible instances that own a correct track.
    pub object_recall: Accuracy,
    /// Spatial-edge accuracy.
    pub spatial_accuracy: Accuracy,
    /// Temporal-edge accuracy.
    pub temporal_accuracy: Accuracy,
    /// Identity switches.
    pub id_switches: usize,
    /// Fragmentations.
    pub fragmentations: usize,
    /// Temporal-edge outcomes by label: (correct, total).
    pub temporal_by_label: BTreeMap<String, (usize, usize)>,
    /// Why each wrong track is wrong.
    pub wrong_tracks: Vec<String>,
}

impl EvalReport {
    /// Whether any graph figure could be computed (there was at least one track to score).
    pub fn scored(&self) -> bool {
        self.node_accuracy.value.is_some()
    }
}

/// One observation of a track: frame, ground-truth instance, label, centroid.
type Seen = (u64, Option<InstanceId>, String, Vec3);

/// Box of a true instance.
fn true_box(i: &TrueInstance) -> (Vec3, Vec3) {
    (i.centre - i.size / 2.0, i.centre + i.size / 2.0)
}

/// Whether `relation(a, b)` holds between two true instances (the evaluator's truth, see the
/// module documentation).
pub fn true_relation(
    relation: Relation,
    a: &TrueInstance,
    b: &TrueInstance,
    world_from_camera: &Pose,
    cfg: &EvalConfig,
) -> bool {
    let on_or_in =
        |x: &TrueInstance, y: &TrueInstance| x.on.contains(&y.id) || x.inside == Some(y.id);
    match relation {
        Relation::On => a.on.contains(&b.id),
        Relation::Inside => a.inside == Some(b.id),
        Relation::NextTo => {
            let ((alo, ahi), (blo, bhi)) = (true_box(a), true_box(b));
            let gx = (alo.x - bhi.x).max(blo.x - ahi.x).max(0.0);
            let gy = (alo.y - bhi.y).max(blo.y - ahi.y).max(0.0);
            !on_or_in(a, b) && !on_or_in(b, a) && gx.hypot(gy) < cfg.near_gap
        }
        Relation::LeftOf | Relation::RightOf | Relation::InFrontOf | Relation::Behind => {
            if a.centre.distance(b.centre) > cfg.view_range {
                return false;
            }
            let cam = world_from_camera.inverse();
            let d = cam.transform_point(a.centre) - cam.transform_point(b.centre);
            match relation {
                Relation::LeftOf => d.x < -cfg.view_margin,
                Relation::RightOf => d.x > cfg.view_margin,
                Relation::InFrontOf => d.z < -cfg.view_margin,
                _ => d.z > cfg.view_margin,
            }
        }
    }
}

/// What scoring a graph against its truth reads: the truth by frame, and each track's
/// observations (frame, gt id, label, centroid).
struct Scoring<'a> {
    graph: &'a SceneGraph,
    truth: &'a [TrueFrame],
    cfg: &'a EvalConfig,
    truth_of: HashMap<u64, &'a TrueFrame>,
    obs: BTreeMap<TrackId, Vec<Seen>>,
    /// Observations a track needs to be scored (the tracker's `min_hits`).
    min_obs: usize,
    moved_threshold: f32,
}

/// The node stage's results: each scored track's owner, the instances owned by a right track,
/// how many tracks were right, and why the others were wrong.
struct Nodes {
    owner: HashMap<TrackId, InstanceId>,
    correct_owners: BTreeSet<InstanceId>,
    correct_tracks: usize,
    wrong: Vec<String>,
}

impl<'a> Scoring<'a> {
    fn new(graph: &'a SceneGraph, truth: &'a [TrueFrame], cfg: &'a EvalConfig) -> Self {
        let mut obs: BTreeMap<TrackId, Vec<Seen>> = BTreeMap::new();
        for g in &graph.frames {
            for n in &g.nodes {
                obs.entry(n.track).or_default().push((
                    g.frame,
                    n.gt_id,
                    n.label.clone(),
                    n.centroid,
                ));
            }
        }
        Self {
            graph,
            truth,
            cfg,
            truth_of: truth.iter().map(|t| (t.frame, t)).collect(),
            obs,
            min_obs: graph.tracker.min_hits.max(1) as usize,
            moved_threshold: graph.tracker.moved_threshold as f32,
        }
    }

    /// Instance `id` in frame `f`'s truth.
    fn inst(&self, f: u64, id: InstanceId) -> Option<&'a stovsg_core::TrueInstance> {
        self.truth_of
            .get(&f)
            .and_then(|t| t.instances.iter().find(|i| i.id == id))
    }

    /// Whether instance `id` shows enough pixels in frame `f`.
    fn visible(&self, f: u64, id: InstanceId) -> bool {
        self.inst(f, id)
            .is_some_and(|i| i.visible_pixels >= self.cfg.min_visible)
    }

    /// Track → its majority instance (when that instance is most of its observations), and
    /// whether the track is right: its label the instance's (or a synonym) and its centroids
    /// within the tolerance.
    fn nodes(&self) -> Nodes {
        let mut owner: HashMap<TrackId, InstanceId> = HashMap::new();
        let mut correct_owners: BTreeSet<InstanceId> = BTreeSet::new();
        let mut correct_tracks = 0;
        let mut wrong = Vec::new();
        for (t, list) in self.obs.iter().filter(|(_, l)| l.len() >= self.min_obs) {
            let mut count: HashMap<InstanceId, usize> = HashMap::new();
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
                .filter_map(|(f, c)| self.inst(*f, gid).map(|i| i.centre.distance(*c)))
                .collect();
            let mean_err = errs.iter().sum::<f32>() / errs.len().max(1) as f32;
            let first = mine.first().and_then(|(f, _)| self.inst(*f, gid));
            let label_ok =
                first.is_some_and(|i| i.label == label || i.synonyms.iter().any(|s| s == label));
            let extent = first.map(|i| i.size.max_element()).unwrap_or(0.0);
            let tol = self.cfg.centroid_tol.max(0.5 * extent);
            if label_ok && !errs.is_empty() && mean_err <= tol {
                correct_tracks += 1;
                correct_owners.insert(gid);
            } else {
                wrong.push(format!(
                    "track {} (instance {gid}): label `{label}` {}, mean centroid error {mean_err:.3} m",
                    t.0,
                    if label_ok { "right" } else { "wrong" }
                ));
            }
        }
        Nodes {
            owner,
            correct_owners,
            correct_tracks,
            wrong,
        }
    }

    /// Object recall: of the instances visible in at least `min_obs` frames of the graph, those
    /// a right track owns; and how many there are.
    fn recall(&self, correct_owners: &BTreeSet<InstanceId>) -> (usize, usize) {
        // Object recall: instances visible in at least `self.min_obs` frames of the graph.
        let mut visible_frames: BTreeMap<InstanceId, usize> = BTreeMap::new();
        for g in &self.graph.frames {
            if let Some(tf) = self.truth_of.get(&g.frame) {
                for i in tf
                    .instances
                    .iter()
                    .filter(|i| i.visible_pixels >= self.cfg.min_visible)
                {
                    *visible_frames.entry(i.id).or_default() += 1;
                }
            }
        }
        let objects: Vec<InstanceId> = visible_frames
            .iter()
            .filter(|(_, n)| **n >= self.min_obs)
            .map(|(id, _)| *id)
            .collect();
        let recalled = objects
            .iter()
            .filter(|id| correct_owners.contains(id))
            .count();
        (recalled, objects.len())
    }

    /// Spatial edges between owned tracks that hold between their instances: (right, all).
    fn spatial(&self, owner: &HashMap<TrackId, InstanceId>) -> (usize, usize) {
        // Spatial edges.
        let (mut sp_ok, mut sp_all) = (0, 0);
        for g in &self.graph.frames {
            let Some(tf) = self.truth_of.get(&g.frame) else {
                continue;
            };
            for e in &g.spatial {
                sp_all += 1;
                let (Some(a), Some(b)) = (owner.get(&e.subject), owner.get(&e.object)) else {
                    continue;
                };
                let (Some(ia), Some(ib)) = (self.inst(g.frame, *a), self.inst(g.frame, *b)) else {
                    continue;
                };
                if a != b && true_relation(e.relation, ia, ib, &tf.world_from_camera, self.cfg) {
                    sp_ok += 1;
                }
            }
        }
        (sp_ok, sp_all)
    }

    /// Temporal edges that are true of the instances they are about: (right, all, by label).
    fn temporal(&self) -> (usize, usize, BTreeMap<String, (usize, usize)>) {
        // Temporal edges.
        let mut first_visible: HashMap<InstanceId, u64> = HashMap::new();
        let mut frames_sorted: Vec<u64> = self.truth.iter().map(|t| t.frame).collect();
        frames_sorted.sort();
        for &f in &frames_sorted {
            for i in &self.truth_of[&f].instances {
                if i.visible_pixels >= self.cfg.min_visible {
                    first_visible.entry(i.id).or_insert(f);
                }
            }
        }
        let gt_at = |track: TrackId, frame: u64| -> Option<InstanceId> {
            self.obs
                .get(&track)?
                .iter()
                .find(|o| o.0 == frame)
                .and_then(|o| o.1)
        };
        let mut by_label: BTreeMap<String, (usize, usize)> = BTreeMap::new();
        let (mut te_ok, mut te_all) = (0, 0);
        for g in &self.graph.frames {
            for e in &g.temporal {
                te_all += 1;
                let name = format!("{:?}", e.label).to_lowercase();
                let entry = by_label.entry(name).or_default();
                entry.1 += 1;
                let ok = match e.label {
                    TemporalLabel::Appeared => gt_at(e.track, e.to_frame).is_some_and(|id| {
                        first_visible
                            .get(&id)
                            .is_some_and(|f| e.to_frame < f + self.min_obs as u64)
                    }),
                    TemporalLabel::Disappeared => {
                        gt_at(e.track, e.from_frame).is_some_and(|id| !self.visible(e.to_frame, id))
                    }
                    TemporalLabel::Reappeared
                    | TemporalLabel::Moved
                    | TemporalLabel::SameInstance => {
                        match (gt_at(e.track, e.from_frame), gt_at(e.track, e.to_frame)) {
                            (Some(a), Some(b)) if a == b => {
                                let d = match (self.inst(e.from_frame, a), self.inst(e.to_frame, a))
                                {
                                    (Some(x), Some(y)) => x.centre.distance(y.centre),
                                    _ => f32::NAN,
                                };
                                match e.label {
                                    // Really unseen in every frame in between (and there is one).
                                    TemporalLabel::Reappeared => {
                                        let between: Vec<u64> = frames_sorted
                                            .iter()
                                            .copied()
                                            .filter(|f| *f > e.from_frame && *f < e.to_frame)
                                            .collect();
                                        !between.is_empty()
                                            && between.iter().all(|f| !self.visible(*f, a))
                                    }
                                    TemporalLabel::Moved => d >= 0.5 * self.moved_threshold,
                                    _ => d < 0.5 * self.moved_threshold,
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
        (te_ok, te_all, by_label)
    }

    /// Identity switches and fragmentations over the instances' visible frames.
    fn switches(&self) -> (usize, usize) {
        // Identity switches and fragmentations per instance.
        let (mut switches, mut frags) = (0, 0);
        let ids: BTreeSet<InstanceId> = self
            .truth
            .iter()
            .flat_map(|t| t.instances.iter().map(|i| i.id))
            .collect();
        for id in ids {
            let mut last_track: Option<TrackId> = None;
            let mut was_tracked = false;
            let mut gap = false;
            for g in &self.graph.frames {
                if !self.visible(g.frame, id) {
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
        (switches, frags)
    }
}

/// Evaluates a scene graph against per-frame truth (frames matched by index); the thresholds it
/// shares with the graph (the moved threshold, `min_hits`) are the graph's own tracker settings.
pub fn evaluate(graph: &SceneGraph, truth: &[TrueFrame], cfg: &EvalConfig) -> EvalReport {
    let s = Scoring::new(graph, truth, cfg);
    let nodes = s.nodes();
    let scored = s.obs.values().filter(|l| l.len() >= s.min_obs).count();
    let (recalled, objects) = s.recall(&nodes.correct_owners);
    let (sp_ok, sp_all) = s.spatial(&nodes.owner);
    let (te_ok, te_all, by_label) = s.temporal();
    let (switches, frags) = s.switches();
    EvalReport {
        node_accuracy: Accuracy::of(nodes.correct_tracks, scored, "tracks"),
        object_recall: Accuracy::of(recalled, objects, "visible objects"),
        spatial_accuracy: Accuracy::of(sp_ok, sp_all, "spatial edges"),
        temporal_accuracy: Accuracy::of(te_ok, te_all, "temporal edges"),
        id_switches: switches,
        fragmentations: frags,
        temporal_by_label: by_label,
        wrong_tracks: nodes.wrong,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame_graph::{FrameGraph, Node, SpatialEdge};
    use crate::tracking::TemporalEdge;

    const MUG: u32 = 2;
    const BOWL: u32 = 3;

    fn truth_instance(id: u32, label: &str, x: f32) -> TrueInstance {
        TrueInstance {
            id: InstanceId(id),
            label: label.into(),
            synonyms: vec![],
            centre: Vec3::new(x, 0.0, 1.0),
            size: Vec3::splat(0.08),
            visible_pixels: 100,
            on: vec![],
            inside: None,
        }
    }

    /// Three frames of a mug at x = 0 and a bowl at x = 0.15 (camera = world: the mug is left of
    /// the bowl and next to it; nothing is in front of the other).
    fn truth() -> Vec<TrueFrame> {
        (0..3)
            .map(|f| TrueFrame {
                frame: f,
                world_from_camera: Pose::IDENTITY,
                instances: vec![
                    truth_instance(MUG, "mug", 0.0),
                    truth_instance(BOWL, "bowl", 0.15),
                ],
            })
            .collect()
    }

    fn node(track: u64, gt: u32, label: &str) -> Node {
        let x = if gt == MUG { 0.0 } else { 0.15 };
        Node {
            track: TrackId(track),
            label: label.into(),
            score: 1.0,
            bbox: [0; 4],
            centroid: Vec3::new(x, 0.0, 1.0),
            size: Vec3::splat(0.08),
            footprint: None,
            points: vec![],
            f_img: vec![],
            colour: None,
            f_txt: vec![],
            observed_at: 0.0,
            gt_id: Some(InstanceId(gt)),
        }
    }

    fn edge(t: u64, from: u64, to: u64, label: TemporalLabel) -> TemporalEdge {
        TemporalEdge {
            track: TrackId(t),
            from_frame: from,
            to_frame: to,
            label,
            displacement: 0.0,
        }
    }

    fn spatial(s: u64, relation: Relation, o: u64) -> SpatialEdge {
        SpatialEdge {
            subject: TrackId(s),
            relation,
            object: TrackId(o),
            proposed: false,
        }
    }

    /// Track 1 follows the mug and track 2 the bowl in every frame, with the true relations and
    /// temporal edges: 2 tracks, 6 spatial edges, 6 temporal edges, all correct.
    fn perfect() -> SceneGraph {
        SceneGraph::new(
            (0..3u64)
                .map(|f| FrameGraph {
                    frame: f,
                    capture_time: f as f64 * 0.1,
                    latency: 0.0,
                    nodes: vec![node(1, MUG, "mug"), node(2, BOWL, "bowl")],
                    temporal: if f == 0 {
                        vec![
                            edge(1, 0, 0, TemporalLabel::Appeared),
                            edge(2, 0, 0, TemporalLabel::Appeared),
                        ]
                    } else {
                        vec![
                            edge(1, f - 1, f, TemporalLabel::SameInstance),
                            edge(2, f - 1, f, TemporalLabel::SameInstance),
                        ]
                    },
                    spatial: vec![
                        spatial(1, Relation::LeftOf, 2),
                        spatial(1, Relation::NextTo, 2),
                    ],
                    skipped: vec![],
                    unseen: vec![],
                    camera: None,
                })
                .collect(),
        )
    }

    fn eval(g: &SceneGraph) -> EvalReport {
        evaluate(g, &truth(), &EvalConfig::default())
    }

    fn figures(r: &EvalReport) -> [Option<f64>; 4] {
        [
            r.node_accuracy.value,
            r.object_recall.value,
            r.spatial_accuracy.value,
            r.temporal_accuracy.value,
        ]
    }

    #[test]
    fn a_perfect_graph_scores_one_everywhere() {
        let r = eval(&perfect());
        assert_eq!(figures(&r), [Some(1.0); 4]);
        assert_eq!(
            (
                r.node_accuracy.total,
                r.object_recall.total,
                r.spatial_accuracy.total,
                r.temporal_accuracy.total
            ),
            (2, 2, 6, 6)
        );
        assert_eq!((r.id_switches, r.fragmentations), (0, 0));
        assert!(r.scored());
    }

    #[test]
    fn an_empty_graph_scores_nothing_and_says_why() {
        let r = eval(&SceneGraph::default());
        assert_eq!(
            [
                r.node_accuracy.value,
                r.spatial_accuracy.value,
                r.temporal_accuracy.value
            ],
            [None; 3]
        );
        assert_eq!(
            r.node_accuracy.reason.as_deref(),
            Some("no tracks to score")
        );
        assert_eq!(
            r.spatial_accuracy.reason.as_deref(),
            Some("no spatial edges to score")
        );
        // No frame graph at all: no frame in which anything was visible either.
        assert_eq!(r.object_recall.value, None);
        assert!(!r.scored());
        let j = serde_json::to_value(&r.node_accuracy).unwrap();
        assert!(
            j["value"].is_null() && j["reason"] == "no tracks to score",
            "{j}"
        );
    }

    #[test]
    fn a_wrong_label_costs_its_track_and_its_object() {
        let mut g = perfect();
        for f in &mut g.frames {
            f.nodes[0].label = "cup".into();
        }
        let r = eval(&g);
        // 1 of 2 tracks, 1 of 2 objects; edges are judged on identity, not labels.
        assert_eq!(figures(&r), [Some(0.5), Some(0.5), Some(1.0), Some(1.0)]);
        assert!(
            r.wrong_tracks[0].contains("label `cup` wrong"),
            "{:?}",
            r.wrong_tracks
        );
    }

    #[test]
    fn a_swapped_identity_breaks_its_temporal_edges_and_counts_switches() {
        let mut g = perfect();
        // In frame 2 the tracks swap objects.
        g.frames[2].nodes = vec![node(1, BOWL, "bowl"), node(2, MUG, "mug")];
        let r = eval(&g);
        // Each track still mostly follows its object (2 of 3 observations): tracks stay correct,
        // but both same-instance edges into frame 2 join two different instances: 4 of 6.
        assert_eq!(r.temporal_accuracy.value, Some(4.0 / 6.0));
        assert_eq!(r.node_accuracy.value, Some(1.0));
        assert_eq!(r.id_switches, 2);
    }

    #[test]
    fn a_missing_object_lowers_recall() {
        let mut g = perfect();
        for f in &mut g.frames {
            f.nodes.truncate(1);
            f.spatial.clear();
            f.temporal.retain(|e| e.track == TrackId(1));
        }
        let r = eval(&g);
        assert_eq!(figures(&r), [Some(1.0), Some(0.5), None, Some(1.0)]);
        assert_eq!(
            r.spatial_accuracy.reason.as_deref(),
            Some("no spatial edges to score")
        );
    }

    #[test]
    fn an_invented_edge_and_a_wrong_temporal_label_each_cost_one() {
        let mut g = perfect();
        // Nothing is behind anything (same depth).
        g.frames[0].spatial.push(spatial(1, Relation::Behind, 2));
        // The mug did not move between frames 0 and 1.
        g.frames[1].temporal[0].label = TemporalLabel::Moved;
        let r = eval(&g);
        assert_eq!(r.spatial_accuracy.value, Some(6.0 / 7.0));
        assert_eq!(r.temporal_accuracy.value, Some(5.0 / 6.0));
        assert_eq!(r.temporal_by_label["moved"], (0, 1));
    }

    #[test]
    fn reappeared_is_right_only_when_the_object_was_really_unseen() {
        let mut g = perfect();
        // The mug is missed in frame 1 and "reappears" in frame 2.
        g.frames[1].nodes.remove(0);
        g.frames[1].temporal[0] = edge(1, 0, 1, TemporalLabel::Disappeared);
        g.frames[2].temporal[0] = edge(1, 0, 2, TemporalLabel::Reappeared);
        // It was in plain view in frame 1: both edges are wrong.
        let r = eval(&g);
        assert_eq!(r.temporal_by_label["reappeared"], (0, 1));
        assert_eq!(r.temporal_by_label["disappeared"], (0, 1));
        // Hidden in frame 1: both are right.
        let mut t = truth();
        t[1].instances[0].visible_pixels = 0;
        let r = evaluate(&g, &t, &EvalConfig::default());
        assert_eq!(r.temporal_by_label["reappeared"], (1, 1));
        assert_eq!(r.temporal_by_label["disappeared"], (1, 1));
    }

    #[test]
    fn moved_and_same_bands_do_not_overlap() {
        let thr = crate::tracking::TrackerConfig::default().moved_threshold as f32;
        for (d, moved_ok, same_ok) in [
            (0.0, false, true),
            (0.49 * thr, false, true),
            (0.51 * thr, true, false),
            (2.0 * thr, true, false),
        ] {
            let mut t = truth();
            t[1].instances[0].centre.x += d;
            t[2].instances[0].centre.x += d;
            for (label, ok) in [
                (TemporalLabel::Moved, moved_ok),
                (TemporalLabel::SameInstance, same_ok),
            ] {
                let mut g = perfect();
                g.frames[1].temporal[0].label = label;
                let r = evaluate(&g, &t, &EvalConfig::default());
                let name = format!("{label:?}").to_lowercase();
                let (c, n) = r.temporal_by_label[&name];
                // The edge under test is the only one of its label in frame 1.
                let frame1_ok = if label == TemporalLabel::Moved {
                    c == 1
                } else {
                    c == n
                };
                assert_eq!(frame1_ok, ok, "{label:?} at displacement {d}");
            }
        }
    }

    #[test]
    fn spatial_truth_comes_from_contact_interiors_and_true_boxes() {
        let cfg = EvalConfig::default();
        let cam = Pose::IDENTITY;
        let mut mug = truth_instance(MUG, "mug", 0.0);
        let mut tray = truth_instance(4, "tray", 0.0);
        tray.centre.y = 0.06;
        let bowl = truth_instance(BOWL, "bowl", 0.15);
        // On: only with the simulator's resting contact on the top face.
        assert!(!true_relation(Relation::On, &mug, &tray, &cam, &cfg));
        mug.on = vec![InstanceId(4)];
        assert!(true_relation(Relation::On, &mug, &tray, &cam, &cfg));
        // Resting on the tray, it is not "next to" it even though the boxes touch.
        assert!(!true_relation(Relation::NextTo, &mug, &tray, &cam, &cfg));
        // Inside: only when the container's interior holds the centre.
        assert!(!true_relation(Relation::Inside, &mug, &bowl, &cam, &cfg));
        mug.inside = Some(InstanceId(BOWL));
        assert!(true_relation(Relation::Inside, &mug, &bowl, &cam, &cfg));
        let mut free = truth_instance(5, "apple", 0.0);
        // Left / right along camera x, in front / behind along camera z, within range only.
        assert!(true_relation(Relation::LeftOf, &free, &bowl, &cam, &cfg));
        assert!(true_relation(Relation::RightOf, &bowl, &free, &cam, &cfg));
        assert!(!true_relation(
            Relation::InFrontOf,
            &free,
            &bowl,
            &cam,
            &cfg
        ));
        free.centre.z = 0.8;
        assert!(true_relation(Relation::InFrontOf, &free, &bowl, &cam, &cfg));
        assert!(true_relation(Relation::Behind, &bowl, &free, &cam, &cfg));
        free.centre.x = -1.0;
        assert!(!true_relation(Relation::LeftOf, &free, &bowl, &cam, &cfg));
        // Next to: a footprint gap under the evaluator's own threshold.
        let near = truth_instance(6, "can", 0.15 + 0.08 + 0.09);
        let far = truth_instance(7, "can", 0.15 + 0.08 + 0.11);
        assert!(true_relation(Relation::NextTo, &near, &bowl, &cam, &cfg));
        assert!(!true_relation(Relation::NextTo, &far, &bowl, &cam, &cfg));
    }
}
