//! The per-frame pipeline: detect → lift → featurise → associate, producing one frame graph per
//! frame with its latency tag (τ_n, Δt_n) and every node's observation time τ_n + Δt_n.
//!
//! The frame graphs' types are in [`crate::frame_graph`]; the spatio-temporal graph over them,
//! with its queries, in [`crate::graph`].

use glam::Vec3;

use crate::RgbdFrame;
use crate::assignment::AssignmentError;
use crate::config::GraphConfig;
use crate::detector::RelationProposal;
use crate::detector::{DetectError, Detector};
use crate::features::{EncodeError, TextEncoder, VisualEncoder};
use crate::graph::SceneGraph;
use crate::lifting::lift;
use crate::spatial::{Box2, Box3, ResolveWeights, SpatialConfig, relations, resolve};
use crate::tracking::{Hold, Observation, TrackId, TrackState, Tracker};
use crate::visibility::{Unseen, Visibility, classify};

use crate::frame_graph::{FrameGraph, Node, SpatialEdge};

/// How far beyond its own horizontal size (its largest seen) a track held in place may still be
/// matched (m): the shift of a partly hidden view's centre, and the noise of the centroid.
pub const HOLD_MARGIN: f32 = 0.03;
/// Speed (m/s) below which a track counts as standing still, and so can be held in place.
pub const STILL_SPEED: f32 = 0.05;

/// Resolves relation proposals: for each proposal of node `i`, the partner among the nodes with
/// the proposed label whose pair box best explains the interaction zone (unique minimum cost).
pub fn proposed_edges(
    nodes: &[Node],
    proposals: &[Vec<RelationProposal>],
    w: &ResolveWeights,
) -> Vec<SpatialEdge> {
    let b2 = |n: &Node| {
        Box2([
            n.bbox[0] as f32,
            n.bbox[1] as f32,
            n.bbox[2] as f32 + 1.0,
            n.bbox[3] as f32 + 1.0,
        ])
    };
    let mut out = Vec::new();
    for (i, props) in proposals.iter().enumerate() {
        for p in props {
            let cands: Vec<usize> = (0..nodes.len())
                .filter(|&j| j != i && nodes[j].label == p.partner)
                .collect();
            let boxes: Vec<Box2> = cands.iter().map(|&j| b2(&nodes[j])).collect();
            if let Some(k) = resolve(&b2(&nodes[i]), &boxes, &Box2(p.zone), w) {
                out.push(SpatialEdge {
                    subject: nodes[i].track,
                    relation: p.relation,
                    object: nodes[cands[k]].track,
                    proposed: true,
                });
            }
        }
    }
    out
}

/// Every relation between every ordered pair of nodes.
pub fn spatial_edges(
    nodes: &[Node],
    world_from_camera: &crate::Pose,
    cfg: &SpatialConfig,
) -> Vec<SpatialEdge> {
    let boxes: Vec<Box3> = nodes
        .iter()
        .map(|n| Box3 {
            centre: n.centroid,
            size: n.size,
        })
        .collect();
    let mut out = Vec::new();
    for (i, a) in nodes.iter().enumerate() {
        for (j, b) in nodes.iter().enumerate() {
            if i != j {
                for relation in relations(&boxes[i], &boxes[j], world_from_camera, cfg) {
                    out.push(SpatialEdge {
                        subject: a.track,
                        relation,
                        object: b.track,
                        proposed: false,
                    });
                }
            }
        }
    }
    out
}

/// Why a frame could not be processed at all.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PipelineError {
    /// The detector failed.
    #[error(transparent)]
    Detect(#[from] DetectError),
    /// An encoder failed.
    #[error(transparent)]
    Encode(#[from] EncodeError),
    /// Association failed (non-finite costs from non-finite inputs).
    #[error(transparent)]
    Assign(#[from] AssignmentError),
    /// Frame buffers do not match the intrinsics.
    #[error("frame {frame}: {what} has {got} values, expected {expected}")]
    BufferSize {
        /// Frame index.
        frame: u64,
        /// Which buffer.
        what: &'static str,
        /// Values present.
        got: usize,
        /// Values expected.
        expected: usize,
    },
}

/// Wall seconds a [`Pipeline`] spent per stage, summed over the frames it processed.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StageTimes {
    /// Frames processed.
    pub frames: u64,
    /// The detector.
    pub detector: f64,
    /// Lifting masks to 3D (depth filter, points, box, footprint).
    pub lifting: f64,
    /// Visual and text features and the node's colour.
    pub features: f64,
    /// Depth visibility of known tracks and the Hungarian association.
    pub association: f64,
    /// Spatial relations and their resolution.
    pub relations: f64,
}

impl StageTimes {
    /// Adds another's.
    pub fn add(&mut self, o: &StageTimes) {
        self.frames += o.frames;
        self.detector += o.detector;
        self.lifting += o.lifting;
        self.features += o.features;
        self.association += o.association;
        self.relations += o.relations;
    }
}

/// Detect, lift, featurise and associate, frame after frame.
pub struct Pipeline {
    /// Wall time spent in each stage so far (for profiles; never part of a result).
    pub times: StageTimes,
    detector: Box<dyn Detector>,
    visual: Box<dyn VisualEncoder>,
    text: Box<dyn TextEncoder>,
    config: GraphConfig,
    tracker: Tracker,
    graphs: Vec<FrameGraph>,
    /// Each track's surface points from its last observation (world frame), and the height of
    /// its box's bottom then (what it stood on).
    last_points: std::collections::HashMap<TrackId, (Vec<Vec3>, f32)>,
}

impl Pipeline {
    /// A pipeline over the given detector and encoders, with every setting from `config`.
    pub fn new(
        detector: Box<dyn Detector>,
        visual: Box<dyn VisualEncoder>,
        text: Box<dyn TextEncoder>,
        config: GraphConfig,
    ) -> Self {
        Self {
            times: StageTimes::default(),
            detector,
            visual,
            text,
            tracker: Tracker::new(config.tracker),
            config,
            graphs: Vec::new(),
            last_points: std::collections::HashMap::new(),
        }
    }

    /// The settings it runs with.
    pub fn config(&self) -> &GraphConfig {
        &self.config
    }

    /// The spatio-temporal graph so far, with the tracker settings it was built with.
    pub fn scene_graph(&self) -> SceneGraph {
        let mut g = SceneGraph::with_tracker(self.graphs.clone(), self.config.tracker);
        g.aliases = self.detector.vocabulary();
        g
    }

    /// The frame graphs so far.
    pub fn graphs(&self) -> &[FrameGraph] {
        &self.graphs
    }

    /// The names of the visual and the text encoder (written into result files).
    pub fn encoder_names(&self) -> (&str, &str) {
        (self.visual.name(), self.text.name())
    }

    /// The tracker.
    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    /// Processes one frame and returns its graph.
    pub fn process(&mut self, frame: &RgbdFrame) -> Result<&FrameGraph, PipelineError> {
        let n = frame.intrinsics.pixel_count();
        for (what, got, expected) in [
            ("depth", frame.depth.len(), n),
            ("color", frame.color.len(), 3 * n),
        ] {
            if got != expected {
                return Err(PipelineError::BufferSize {
                    frame: frame.index,
                    what,
                    got,
                    expected,
                });
            }
        }
        let clock = std::time::Instant::now();
        let mut lap = {
            let mut last = clock;
            move || {
                let now = std::time::Instant::now();
                let d = (now - last).as_secs_f64();
                last = now;
                d
            }
        };
        let detections = self.detector.detect(frame)?;
        self.times.detector += lap();
        let observed_at = frame.capture_time + frame.latency;
        let mut nodes = Vec::new();
        let mut observations = Vec::new();
        let mut proposals = Vec::new();
        let mut skipped = Vec::new();
        for d in detections {
            lap();
            let lifted = lift(frame, &d.mask, &self.config.lift);
            self.times.lifting += lap();
            match lifted {
                Ok(l) => {
                    let f_img = self.visual.encode(frame, &d.mask)?;
                    proposals.push(d.relations.clone());
                    observations.push(Observation {
                        label: d.label.clone(),
                        centroid: l.box_centre,
                        size: l.size,
                        f_img: f_img.clone(),
                        bbox: d.bbox,
                    });
                    nodes.push(Node {
                        track: TrackId(0),
                        f_txt: self.text.encode(&d.label)?,
                        label: d.label,
                        score: d.score,
                        bbox: d.bbox,
                        centroid: l.box_centre,
                        size: l.size,
                        footprint: l.footprint,
                        points: {
                            let stride = l
                                .points
                                .len()
                                .div_ceil(self.config.node_points.max(1))
                                .max(1);
                            l.points.iter().step_by(stride).copied().collect()
                        },
                        f_img,
                        colour: crate::features::mean_colour(frame, &d.mask),
                        observed_at,
                        gt_id: d.gt_id,
                    });
                }
                Err(e) => skipped.push(format!("`{}` at {:?}: {e}", d.label, d.bbox)),
            }
            self.times.features += lap();
        }
        // What the depth says at every confirmed track's last seen surface, before matching:
        // a track still in place (hidden behind something, or there) is held to it.
        let places = self.places(frame);
        let holds: Vec<Hold> = places
            .iter()
            .filter(|(_, v)| matches!(v, Visibility::Occluded | Visibility::Undetected))
            .filter_map(|(id, _)| {
                let t = self.tracker.track(*id)?;
                // A track last seen moving is not held where it was: it is likely still moving.
                (t.velocity.length() < STILL_SPEED).then_some(())?;
                Some(Hold {
                    track: *id,
                    radius: t.extent + HOLD_MARGIN,
                })
            })
            .collect();
        let assoc = self
            .tracker
            .update_held(frame.index, observed_at, &observations, &holds)?;
        for (node, track) in nodes.iter_mut().zip(&assoc.tracks) {
            node.track = *track;
            let base = node.centroid.z - node.size.z / 2.0;
            self.last_points.insert(*track, (node.points.clone(), base));
        }
        // The confirmed tracks this frame did not match, by what the depth says of their place.
        let unseen = places
            .into_iter()
            .filter(|(id, _)| !assoc.tracks.contains(id))
            .map(|(track, visibility)| Unseen { track, visibility })
            .collect();
        self.times.association += lap();
        let mut spatial = spatial_edges(&nodes, &frame.world_from_camera, &self.config.spatial);
        spatial.extend(proposed_edges(&nodes, &proposals, &self.config.resolve));
        self.times.relations += lap();
        self.times.frames += 1;
        self.graphs.push(FrameGraph {
            frame: frame.index,
            capture_time: frame.capture_time,
            latency: frame.latency,
            nodes,
            temporal: assoc.edges,
            spatial,
            skipped,
            unseen,
            camera: Some(frame.world_from_camera.translation),
        });
        Ok(self.graphs.last().expect("just pushed"))
    }

    /// The confirmed, not yet gone tracks, each classified by the depth of `frame` at its last
    /// seen surface.
    fn places(&self, frame: &RgbdFrame) -> Vec<(TrackId, Visibility)> {
        self.tracker
            .tracks()
            .iter()
            .filter(|t| t.confirmed(&self.tracker.config) && t.state != TrackState::Gone)
            .filter_map(|t| {
                let (points, base) = self.last_points.get(&t.id)?;
                Some((
                    t.id,
                    classify(points, *base, frame, &self.config.visibility),
                ))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detector::Detection;
    use crate::features::{ColourHistogram, LexicalEncoder};
    use crate::lifting::Mask;
    use crate::spatial::Relation;
    use crate::{Intrinsics, Pose};

    /// Reports fixed detections: a hand between two oranges, proposing "next to an orange" with
    /// an interaction zone over the hand and the left orange.
    struct Scripted;

    fn det(label: &str, u0: u32, u1: u32, relations: Vec<RelationProposal>) -> Detection {
        let mut bits = vec![false; 40 * 20];
        for v in 5..15 {
            for u in u0..u1 {
                bits[v * 40 + u as usize] = true;
            }
        }
        let mask = Mask::from_bits(40, 20, &bits);
        Detection {
            bbox: mask.bbox().unwrap(),
            mask,
            label: label.into(),
            score: 0.9,
            gt_id: None,
            relations,
        }
    }

    impl Detector for Scripted {
        fn name(&self) -> &str {
            "scripted"
        }
        fn detect(&mut self, _: &RgbdFrame) -> Result<Vec<Detection>, DetectError> {
            let zone = [2.0, 5.0, 20.0, 15.0];
            Ok(vec![
                det("orange", 2, 8, vec![]),
                det(
                    "hand",
                    12,
                    20,
                    vec![RelationProposal {
                        relation: Relation::NextTo,
                        partner: "orange".into(),
                        zone,
                    }],
                ),
                det("orange", 30, 36, vec![]),
            ])
        }
    }

    #[test]
    fn relation_proposals_resolve_to_the_partner_the_zone_covers() {
        let frame = RgbdFrame {
            index: 0,
            capture_time: 0.0,
            latency: 0.25,
            intrinsics: Intrinsics {
                width: 40,
                height: 20,
                fx: 20.0,
                fy: 20.0,
                cx: 20.0,
                cy: 10.0,
            },
            world_from_camera: Pose::IDENTITY,
            color: vec![100; 40 * 20 * 3],
            depth: vec![1.0; 40 * 20],
            ids: None,
        };
        let mut p = Pipeline::new(
            Box::new(Scripted),
            Box::new(ColourHistogram::default()),
            Box::new(LexicalEncoder::default()),
            GraphConfig::default(),
        );
        let g = p.process(&frame).unwrap();
        let hand = g.nodes[1].track;
        let left_orange = g.nodes[0].track;
        let e: Vec<&SpatialEdge> = g.spatial.iter().filter(|e| e.proposed).collect();
        assert_eq!(e.len(), 1);
        assert_eq!(
            (e[0].subject, e[0].relation, e[0].object),
            (hand, Relation::NextTo, left_orange)
        );
        assert!(g.nodes.iter().all(|n| n.observed_at == 0.25));
        // Frames whose buffers do not match their intrinsics are refused, not processed.
        let mut bad = frame.clone();
        bad.depth.pop();
        assert!(matches!(
            p.process(&bad),
            Err(PipelineError::BufferSize { what: "depth", .. })
        ));
    }
}
