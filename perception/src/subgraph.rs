//! The task-oriented subgraph for a command u issued at τ_u: g_u = Φ_t(u); every node of the scene
//! the operator was seeing at τ_u (the frame graph seen then, with the tracks its detector just
//! missed, see [`SceneGraph::scene_around`]) and every track the robot has found since is scored
//! s_i = cos(g_u, f_txt,i) + β·cos(g'_u, f_img,i), where g'_u is the command embedded by the image
//! encoder's own text tower (a CLIP-like model); without one the image term is dropped (β = 0),
//! since f_img then shares no space with any text. The top K are kept (and every node tied with
//! the K-th: a ranking that cannot tell two nodes apart does not get to drop one of them),
//! expanded with their spatial neighbours and their temporal history, and serialised to compact
//! JSON for the planner (schema: `assets/schemas/subgraph.schema.json`).
//!
//! Each node carries what a planner needs to ground a description and act on it without the
//! rest of the graph: its class and the words that mean it, its colour, its typical volume, its
//! relations then and now, whether it has moved, whether the operator saw it, whether the
//! robot's depth shows its place empty now, and its current state (centre, size, footprint) as
//! [`SceneGraph::current_view`] finds it.

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::features::cosine;
use crate::features::{EncodeError, TextEncoder};
use crate::frame_graph::{FrameGraph, Node};
use crate::graph::{GONE_FRAMES, SIZE_VIEWS, SceneGraph};
use crate::spatial::Relation;
use crate::tracking::{TemporalLabel, TrackId};

/// Version tag of the subgraph JSON.
pub const SCHEMA: &str = "stovsg-subgraph/2";

/// Settings of the subgraph.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SubgraphConfig {
    /// Nodes kept by score.
    pub top_k: usize,
    /// β, the weight of the image–text similarity (used when an image-space text encoder is given).
    pub beta: f64,
    /// History entries kept per node (most recent).
    pub history: usize,
    /// Changes listed in the dynamics summary, at most.
    pub dynamics: usize,
}

impl Default for SubgraphConfig {
    fn default() -> Self {
        Self {
            top_k: 5,
            beta: 0.5,
            history: 8,
            dynamics: 12,
        }
    }
}

/// A relation of a subgraph node to another node.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RelationOut {
    /// The relation, the node being the subject.
    pub relation: Relation,
    /// The other node's track.
    pub object: TrackId,
}

/// One past observation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HistoryOut {
    /// Observation time τ + Δt (s).
    pub t: f64,
    /// Centroid then (m).
    pub centroid: [f32; 3],
}

/// A node's current state: where it is now and how big, from its views (see
/// [`SceneGraph::current_view`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurrentOut {
    /// Observation time of the view it comes from, τ + Δt (s).
    pub t: f64,
    /// Centroid (m, world).
    pub centroid: [f32; 3],
    /// Size (m).
    pub size: [f32; 3],
    /// Oriented footprint on the table, when lifting found one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub footprint: Option<crate::lifting::Footprint>,
    /// Which view it is, in words.
    pub source: String,
}

/// A node of the subgraph.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NodeOut {
    /// Track id.
    pub track: TrackId,
    /// Class label: the label the track's detections gave most often.
    pub class: String,
    /// Other words the detector's vocabulary has for the class.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub aliases: Vec<String>,
    /// Mean colour of its pixels (sRGB, 0–255) in the view the centroid comes from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub colour: Option<[u8; 3]>,
    /// Median box volume (m³) over its recent views up to the aligned frame (up to the newest
    /// frame for a track the operator did not see).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub volume: Option<f32>,
    /// Whether the operator had it in view at τ_u (else the robot found it since).
    pub seen: bool,
    /// Whether its history shows it moving.
    pub moved: bool,
    /// Whether the robot's depth shows its place empty in its newest frames (gone, not hidden).
    pub gone: bool,
    /// Centroid in the aligned frame (m, world); in the newest frame for a track not seen.
    pub centroid: [f32; 3],
    /// Size (m), from the same view.
    pub size: [f32; 3],
    /// Relevance score s_i (absent for nodes added as neighbours).
    pub score: Option<f64>,
    /// Why it is in the subgraph: `top_k` or `neighbour`.
    pub reason: String,
    /// Relations in the aligned scene (the newest frame for a track not seen).
    pub relations: Vec<RelationOut>,
    /// Relations in the newest frame, when it is in it.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub relations_now: Vec<RelationOut>,
    /// Recent observations, oldest first.
    pub history: Vec<HistoryOut>,
    /// Its current state, the one to execute on.
    pub latest: CurrentOut,
    /// Whether it is in the newest frame (else occluded or gone since).
    pub visible_now: bool,
}

/// The latency tag used for alignment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AlignmentOut {
    /// Frame index n of the aligned frame graph.
    pub frame: u64,
    /// Its capture time τ_n (s).
    pub capture_time: f64,
    /// Its latency Δt_n (s).
    pub latency: f64,
    /// The newest frame at hand.
    pub newest_frame: u64,
}

/// The subgraph JSON document.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Subgraph {
    /// Always [`SCHEMA`].
    pub schema: String,
    /// The command text.
    pub command: String,
    /// τ_u (s, operator's clock).
    pub issued_at: f64,
    /// The frame graph the operator was seeing.
    pub alignment: AlignmentOut,
    /// Nodes: top K first, then neighbours.
    pub nodes: Vec<NodeOut>,
    /// Short sentences on recent scene dynamics (appeared, moved, disappeared, reappeared).
    pub dynamics: Vec<String>,
}

/// Why no subgraph could be built.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SubgraphError {
    /// No frame had reached the operator by τ_u.
    #[error("no frame graph had reached the operator by t = {0} s")]
    NothingSeen(f64),
    /// An encoder failed.
    #[error(transparent)]
    Encode(#[from] EncodeError),
}

/// Scores closer than this are a tie.
const TIE: f64 = 1e-9;

fn arr(v: Vec3) -> [f32; 3] {
    v.to_array()
}

/// Builds the task-oriented subgraph of `command` issued at `issued_at`. `text` is the encoder of
/// the nodes' f_txt; `image_text`, when given, embeds the command into the space of f_img.
pub fn task_subgraph(
    graph: &SceneGraph,
    command: &str,
    issued_at: f64,
    text: &dyn TextEncoder,
    image_text: Option<&dyn TextEncoder>,
    cfg: &SubgraphConfig,
) -> Result<Subgraph, SubgraphError> {
    let aligned = graph
        .seen_at(issued_at)
        .ok_or(SubgraphError::NothingSeen(issued_at))?;
    let scene = graph.scene_around(aligned);
    let seen = graph.seen_around(aligned);
    let newest_frame = graph.frames.last().unwrap_or(aligned);
    // The operator's scene, then the tracks the robot found since (in its newest frame).
    let mut cands: Vec<(&Node, &FrameGraph, bool)> =
        scene.nodes.iter().map(|n| (n, &scene, true)).collect();
    cands.extend(
        newest_frame
            .nodes
            .iter()
            .filter(|n| !seen.contains(&n.track))
            .map(|n| (n, newest_frame, false)),
    );
    let g_u = text.encode(command)?;
    let g_img = image_text.map(|e| e.encode(command)).transpose()?;
    let mut scored: Vec<(f64, usize)> = Vec::with_capacity(cands.len());
    for (i, (n, _, _)) in cands.iter().enumerate() {
        // f_txt is not stored in saved graphs; recompute it from the label.
        let f_txt = if n.f_txt.is_empty() {
            text.encode(&n.label)?
        } else {
            n.f_txt.clone()
        };
        let image_term = g_img
            .as_ref()
            .map_or(0.0, |g| cfg.beta * cosine(g, &n.f_img));
        scored.push((cosine(&g_u, &f_txt) + image_term, i));
    }
    scored.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    // The top K, and every node tied with the K-th.
    let cut = scored
        .get(cfg.top_k.max(1) - 1)
        .map_or(f64::NEG_INFINITY, |s| s.0 - TIE);
    let top: Vec<(f64, usize)> = scored
        .into_iter()
        .enumerate()
        .take_while(|(k, (s, _))| *k < cfg.top_k || *s >= cut)
        .map(|(_, x)| x)
        .collect();
    let top_tracks: Vec<TrackId> = top.iter().map(|(_, i)| cands[*i].0.track).collect();
    let mut chosen: Vec<(usize, Option<f64>)> = top.iter().map(|(s, i)| (*i, Some(*s))).collect();
    for (frame, is_seen) in [(&scene, true), (newest_frame, false)] {
        for e in &frame.spatial {
            for (a, b) in [(e.subject, e.object), (e.object, e.subject)] {
                if top_tracks.contains(&a)
                    && cands.iter().any(|(n, _, s)| n.track == a && *s == is_seen)
                    && !chosen.iter().any(|(i, _)| cands[*i].0.track == b)
                    && let Some(j) = cands.iter().position(|(n, _, _)| n.track == b)
                {
                    chosen.push((j, None));
                }
            }
        }
    }
    let relations = |frame: &FrameGraph, t: TrackId| -> Vec<RelationOut> {
        frame
            .spatial
            .iter()
            .filter(|e| e.subject == t)
            .map(|e| RelationOut {
                relation: e.relation,
                object: e.object,
            })
            .collect()
    };
    let now = newest_frame.capture_time;
    let nodes = chosen
        .iter()
        .map(|(i, score)| {
            let (n, frame, is_seen) = cands[*i];
            let history = graph.history(n.track);
            let keep = history.len().saturating_sub(cfg.history);
            let (_, visible_now) = graph.current(n.track).expect("the node is in the graph");
            let current = graph
                .current_view(n.track)
                .expect("the node is in the graph");
            let class = graph
                .track_label(n.track)
                .unwrap_or_else(|| n.label.clone());
            NodeOut {
                track: n.track,
                aliases: graph.aliases.get(&class).cloned().unwrap_or_default(),
                class,
                colour: n.colour,
                volume: graph.typical_volume(n.track, frame.capture_time, SIZE_VIEWS),
                seen: is_seen,
                moved: graph.has_moved(n.track, frame),
                gone: graph.gone_by(n.track, now, GONE_FRAMES),
                centroid: arr(n.centroid),
                size: arr(n.size),
                score: *score,
                reason: if score.is_some() {
                    "top_k".into()
                } else {
                    "neighbour".into()
                },
                relations: relations(frame, n.track),
                relations_now: if visible_now && frame.frame != newest_frame.frame {
                    relations(newest_frame, n.track)
                } else {
                    Vec::new()
                },
                history: history[keep..]
                    .iter()
                    .map(|h| HistoryOut {
                        t: h.observed_at,
                        centroid: arr(h.centroid),
                    })
                    .collect(),
                latest: CurrentOut {
                    t: current.node.observed_at,
                    centroid: arr(current.node.centroid),
                    size: arr(current.node.size),
                    footprint: current.node.footprint,
                    source: current.source.to_string(),
                },
                visible_now,
            }
        })
        .collect();
    let label_of = |t: TrackId| -> String {
        graph
            .current(t)
            .map(|(n, _)| n.label.clone())
            .unwrap_or_else(|| "object".into())
    };
    let mut dynamics: Vec<String> = graph
        .frames
        .iter()
        .flat_map(|g| g.temporal.iter().map(move |e| (g, e)))
        .filter(|(_, e)| e.label != TemporalLabel::SameInstance)
        .map(|(g, e)| {
            let t = g.capture_time + g.latency;
            let what = match e.label {
                TemporalLabel::Moved => format!("moved {:.2} m", e.displacement),
                TemporalLabel::Appeared => "appeared".into(),
                TemporalLabel::Disappeared => "disappeared".into(),
                TemporalLabel::Reappeared => "reappeared".into(),
                TemporalLabel::SameInstance => unreachable!("filtered out"),
            };
            format!(
                "track {} ({}) {what} at {t:.2} s",
                e.track.0,
                label_of(e.track)
            )
        })
        .collect();
    let keep = dynamics.len().saturating_sub(cfg.dynamics);
    dynamics.drain(..keep);
    Ok(Subgraph {
        schema: SCHEMA.into(),
        command: command.into(),
        issued_at,
        alignment: AlignmentOut {
            frame: aligned.frame,
            capture_time: aligned.capture_time,
            latency: aligned.latency,
            newest_frame: newest_frame.frame,
        },
        nodes,
        dynamics,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::LexicalEncoder;
    use crate::frame_graph::{FrameGraph, Node, SpatialEdge};
    use crate::tracking::TemporalEdge;

    fn node(track: u64, label: &str, x: f32, at: f64) -> Node {
        let enc = LexicalEncoder::default();
        Node {
            track: TrackId(track),
            label: label.into(),
            score: 1.0,
            bbox: [0; 4],
            centroid: Vec3::new(x, 0.0, 0.0),
            size: Vec3::splat(0.08),
            footprint: None,
            points: vec![],
            f_img: vec![1.0],
            colour: None,
            f_txt: enc.encode(label).unwrap(),
            observed_at: at,
            gt_id: None,
        }
    }

    #[test]
    fn top_k_by_text_similarity_with_neighbours_history_and_alignment() {
        let next_to = SpatialEdge {
            subject: TrackId(1),
            relation: Relation::NextTo,
            object: TrackId(3),
            proposed: false,
        };
        let frames = vec![
            FrameGraph {
                frame: 0,
                capture_time: 0.0,
                latency: 0.5,
                nodes: vec![
                    node(1, "mug", 0.0, 0.5),
                    node(2, "banana", 0.5, 0.5),
                    node(3, "bowl", 0.1, 0.5),
                ],
                temporal: vec![],
                spatial: vec![next_to.clone()],
                skipped: vec![],
                unseen: vec![],
                camera: None,
            },
            // Later the mug moved; the operator (issuing at 0.6 s) had not seen that yet.
            FrameGraph {
                frame: 1,
                capture_time: 0.5,
                latency: 0.5,
                nodes: vec![node(1, "mug", 0.3, 1.0), node(2, "banana", 0.5, 1.0)],
                temporal: vec![TemporalEdge {
                    track: TrackId(1),
                    from_frame: 0,
                    to_frame: 1,
                    label: TemporalLabel::Moved,
                    displacement: 0.3,
                }],
                spatial: vec![],
                skipped: vec![],
                unseen: vec![],
                camera: None,
            },
        ];
        let g = SceneGraph::new(frames);
        let cfg = SubgraphConfig {
            top_k: 1,
            ..Default::default()
        };
        let s = task_subgraph(
            &g,
            "pick up the coffee mug",
            0.6,
            &LexicalEncoder::default(),
            None,
            &cfg,
        )
        .unwrap();
        assert_eq!(s.alignment.frame, 0);
        assert_eq!(s.alignment.newest_frame, 1);
        // The mug ranks first; the bowl joins as its spatial neighbour; the banana does not.
        assert_eq!(s.nodes.len(), 2);
        assert_eq!(
            (s.nodes[0].track, s.nodes[0].reason.as_str()),
            (TrackId(1), "top_k")
        );
        assert_eq!(
            (s.nodes[1].track, s.nodes[1].reason.as_str()),
            (TrackId(3), "neighbour")
        );
        assert_eq!(
            s.nodes[0].relations,
            vec![RelationOut {
                relation: Relation::NextTo,
                object: TrackId(3)
            }]
        );
        // Aligned centroid is where the operator saw it; latest is where it is now.
        assert_eq!(s.nodes[0].centroid[0], 0.0);
        assert!((s.nodes[0].latest.centroid[0] - 0.3).abs() < 1e-6 && s.nodes[0].visible_now);
        assert!(!s.nodes[1].visible_now);
        assert_eq!(s.nodes[0].history.len(), 2);
        assert_eq!(s.dynamics, vec!["track 1 (mug) moved 0.30 m at 1.00 s"]);
        let json = serde_json::to_value(&s).unwrap();
        assert_eq!(json["schema"], SCHEMA);
        assert_eq!(json["nodes"][0]["relations"][0]["relation"], "next_to");
        assert!(task_subgraph(&g, "mug", 0.1, &LexicalEncoder::default(), None, &cfg).is_err());
    }

    #[test]
    fn ties_with_the_kth_are_kept_and_tracks_found_since_are_marked_unseen() {
        let frame = |n: u64, nodes: Vec<Node>| FrameGraph {
            frame: n,
            capture_time: n as f64,
            latency: 0.5,
            nodes,
            temporal: vec![],
            spatial: vec![],
            skipped: vec![],
            unseen: vec![],
            camera: None,
        };
        // Three mugs the ranking cannot tell apart; a fourth mug appears after τ_u.
        let g = SceneGraph::new(vec![
            frame(
                0,
                vec![
                    node(1, "mug", 0.0, 0.5),
                    node(2, "mug", 0.2, 0.5),
                    node(3, "mug", 0.4, 0.5),
                    node(4, "banana", 0.6, 0.5),
                ],
            ),
            frame(1, vec![node(1, "mug", 0.0, 1.5), node(5, "mug", 0.8, 1.5)]),
        ]);
        let cfg = SubgraphConfig {
            top_k: 1,
            ..Default::default()
        };
        let s = task_subgraph(&g, "the mug", 0.6, &LexicalEncoder::default(), None, &cfg).unwrap();
        let tracks: Vec<(u64, bool)> = s.nodes.iter().map(|n| (n.track.0, n.seen)).collect();
        assert_eq!(tracks, vec![(1, true), (2, true), (3, true), (5, false)]);
        // Its current state comes from the view the robot has now.
        assert_eq!(s.nodes[3].centroid[0], 0.8);
        assert!(s.nodes[3].visible_now && !s.nodes[1].visible_now);
    }

    /// A text encoder into a two-dimensional "image" space: red things along x, the rest along y.
    struct ToyImageText;
    impl TextEncoder for ToyImageText {
        fn name(&self) -> &str {
            "toy"
        }
        fn encode(&self, text: &str) -> Result<Vec<f32>, EncodeError> {
            Ok(if text.contains("red") {
                vec![1.0, 0.0]
            } else {
                vec![0.0, 1.0]
            })
        }
    }

    #[test]
    fn the_image_term_counts_only_with_an_image_space_text_encoder() {
        // Two mugs with the same label; only their image features tell red from blue.
        let mut red = node(1, "mug", 0.0, 0.0);
        red.f_img = vec![1.0, 0.0];
        let mut blue = node(2, "mug", 0.2, 0.0);
        blue.f_img = vec![0.0, 1.0];
        let g = SceneGraph::new(vec![FrameGraph {
            frame: 0,
            capture_time: 0.0,
            latency: 0.0,
            nodes: vec![blue, red],
            temporal: vec![],
            spatial: vec![],
            skipped: vec![],
            unseen: vec![],
            camera: None,
        }]);
        let cfg = SubgraphConfig {
            top_k: 1,
            ..Default::default()
        };
        let lex = LexicalEncoder::default();
        let with = task_subgraph(&g, "the red mug", 0.5, &lex, Some(&ToyImageText), &cfg).unwrap();
        assert_eq!(with.nodes[0].track, TrackId(1));
        let score = with.nodes[0].score.unwrap();
        let text_only = task_subgraph(&g, "the red mug", 0.5, &lex, None, &cfg).unwrap();
        // Without it the mugs tie on text and the frame's order decides; with it, β·1 is added.
        assert_eq!(text_only.nodes[0].track, TrackId(2));
        assert!((score - text_only.nodes[0].score.unwrap() - cfg.beta).abs() < 1e-6);
    }
}
