//! The deterministic grounded planner: parses the instruction families a teleoperator uses and
//! grounds referents in the ST-OVSG, in two modes.
//!
//! - **Latency-aware**: grounds the referent in the frame graph the operator was seeing when the
//!   command was issued (τ_u), then follows that track to its current state (its last known pose
//!   when it is occluded now).
//! - **Naive**: grounds in the newest frame the robot has captured when the command arrives, as a
//!   planner that ignores latency.
//!
//! Matching of class words goes through the text encoder's similarity, not a class list; colour
//! words are checked against the node's colour histogram; size words pick the largest/smallest;
//! a landmark relation ("next to the bowl") must hold in the frame graph used for grounding.

use std::collections::HashMap;

use glam::Vec3;

use serde::{Deserialize, Serialize};
use stovsg_perception::features::cosine;
use stovsg_perception::features::{EncodeError, LexicalEncoder, TextEncoder};
use stovsg_perception::frame_graph::{FrameGraph, Node};
use stovsg_perception::lifting::Footprint;
use stovsg_perception::spatial::Relation;
use stovsg_perception::tracking::TrackId;

use crate::plan::{
    AbstainReason, Abstention, Action, Decision, Destination, Grounding, PlaceRelation, Plan,
    SCHEMA,
};
use crate::scene::GroundingScene;

/// Which frame graph referents are grounded in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// The frame the operator saw at τ_u, followed to the current state.
    LatencyAware,
    /// The newest frame the robot has when the command arrives.
    Naive,
}

/// Why a grounded plan could not be made.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum GroundError {
    /// No recognised verb.
    #[error(
        "no action verb in `{0}` (pick up, grasp, grab, take, collect, fetch, move, place, put, drop, give)"
    )]
    NoVerb(String),
    /// No frame graph at the needed time.
    #[error("no frame graph had arrived by t = {0} s")]
    NoFrame(f64),
    /// The text encoder failed.
    #[error(transparent)]
    Encode(#[from] EncodeError),
}

pub use stovsg_perception::graph::{GONE_FRAMES, MISS_WINDOW};

/// How much lower than the original referent's class score a substitute for a gone referent may
/// score: a substitute must be of the same class, not merely above the floor.
const SUBSTITUTE_MARGIN: f64 = 0.05;

const PICK_VERBS: [&str; 8] = [
    "pick up", "pick", "grasp", "grab", "take", "collect", "fetch", "move",
];
const PLACE_VERBS: [&str; 5] = ["place", "put", "drop", "give", "move"];
const COLOURS: [&str; 9] = [
    "red", "blue", "green", "yellow", "white", "black", "grey", "brown", "purple",
];
const STOP: [&str; 12] = [
    "the", "a", "an", "it", "up", "one", "that", "which", "is", "was", "just", "please",
];
const RELATIONS: [(&str, Relation); 9] = [
    ("in front of", Relation::InFrontOf),
    ("next to", Relation::NextTo),
    ("beside", Relation::NextTo),
    ("near", Relation::NextTo),
    ("left of", Relation::LeftOf),
    ("right of", Relation::RightOf),
    ("behind", Relation::Behind),
    ("on", Relation::On),
    ("in", Relation::Inside),
];

/// A parsed referent: "the small red mug next to the bowl".
#[derive(Clone, Debug, PartialEq)]
struct Referent {
    text: String,
    class: String,
    colour: Option<&'static str>,
    size: Option<bool>,
    landmark: Option<(Relation, Box<Referent>)>,
    moved: bool,
}

fn parse_referent(phrase: &str) -> Referent {
    let p = phrase.trim();
    // A landmark relation splits the phrase ("mug next to the bowl").
    for (word, rel) in RELATIONS {
        let pat = format!(" {word} ");
        if let Some(i) = format!(" {p} ").find(&pat) {
            let padded = format!(" {p} ");
            let (head, tail) = (&padded[..i], &padded[i + pat.len()..]);
            if !head.trim().is_empty() && !tail.trim().is_empty() {
                let mut r = parse_referent(head);
                r.text = p.to_string();
                r.landmark = Some((rel, Box::new(parse_referent(tail))));
                return r;
            }
        }
    }
    let mut colour = None;
    let mut size = None;
    let mut class = Vec::new();
    let moved = p.contains("moved");
    for w in p.split_whitespace() {
        let w = if w == "gray" { "grey" } else { w };
        if let Some(c) = COLOURS.iter().find(|c| **c == w) {
            colour = Some(*c);
        } else if ["big", "large", "larger", "bigger", "biggest", "largest"].contains(&w) {
            size = Some(true);
        } else if ["small", "little", "smaller", "smallest", "tiny"].contains(&w) {
            size = Some(false);
        } else if !STOP.contains(&w) && !["moved", "was", "there", "before"].contains(&w) {
            class.push(w);
        }
    }
    Referent {
        text: p.to_string(),
        class: class.join(" "),
        colour,
        size,
        landmark: None,
        moved,
    }
}

/// The mean colour of a node: its pixels' mean, or else from its colour histogram (4 bins per
/// channel, coarse).
fn node_colour(n: &Node) -> Option<[f32; 3]> {
    if let Some(c) = n.colour {
        return Some(c.map(|x| x as f32));
    }
    let b = (n.f_img.len() as f32).cbrt().round() as usize;
    if b == 0 || b * b * b != n.f_img.len() {
        return None;
    }
    let (mut sum, mut w) = ([0.0f32; 3], 0.0f32);
    for (k, v) in n.f_img.iter().enumerate() {
        let count = v * v;
        let idx = [k / (b * b), (k / b) % b, k % b];
        for c in 0..3 {
            sum[c] += count * (idx[c] as f32 + 0.5) * 256.0 / b as f32;
        }
        w += count;
    }
    (w > 0.0).then(|| sum.map(|s| s / w))
}

/// The colour word of an RGB colour (0–255), by hue, saturation and value, so that shading and
/// sRGB encoding do not change the answer.
fn colour_name(c: [f32; 3]) -> &'static str {
    let [r, g, b] = c.map(|x| x / 255.0);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let (v, d) = (max, max - min);
    let s = if max > 0.0 { d / max } else { 0.0 };
    if v < 0.2 {
        return "black";
    }
    if s < 0.2 {
        return if v > 0.75 { "white" } else { "grey" };
    }
    let h = if d == 0.0 {
        0.0
    } else if max == r {
        60.0 * (((g - b) / d).rem_euclid(6.0))
    } else if max == g {
        60.0 * ((b - r) / d + 2.0)
    } else {
        60.0 * ((r - g) / d + 4.0)
    };
    match h {
        h if !(15.0..345.0).contains(&h) => "red",
        h if h < 40.0 => {
            if v < 0.6 {
                "brown"
            } else {
                "orange"
            }
        }
        h if h < 70.0 => "yellow",
        h if h < 170.0 => "green",
        h if h < 260.0 => "blue",
        _ => "purple",
    }
}

/// An instruction parsed: what to pick and, when it says, where to put it.
#[derive(Clone, Debug, PartialEq)]
struct Command {
    /// The pick phrase ("the small red mug next to the bowl").
    pick_phrase: String,
    /// It parsed.
    referent: Referent,
    /// The destination phrase, parsed, and the relation.
    destination: Option<(String, Referent, PlaceRelation)>,
}

impl Command {
    /// Parses the instruction families a teleoperator uses.
    fn parse(instruction: &str) -> Result<Self, GroundError> {
        let text: String = instruction
            .to_lowercase()
            .chars()
            .map(|c| {
                if c.is_alphanumeric() || c == ' ' {
                    c
                } else {
                    ' '
                }
            })
            .collect();
        let text = format!(
            " {} ",
            text.split_whitespace().collect::<Vec<_>>().join(" ")
        );
        // The pick phrase: after the first pick verb, up to a place clause or destination.
        let (verb, start) = PICK_VERBS
            .iter()
            .filter_map(|v| text.find(&format!(" {v} ")).map(|i| (*v, i + v.len() + 2)))
            // The earliest verb; at the same place the longer one ("pick up" over "pick").
            .min_by_key(|(v, i)| (*i - v.len(), std::cmp::Reverse(v.len())))
            .or_else(|| {
                PLACE_VERBS
                    .iter()
                    .filter_map(|v| text.find(&format!(" {v} ")).map(|i| (*v, i + v.len() + 2)))
                    .min_by_key(|(_, i)| *i)
            })
            .ok_or_else(|| GroundError::NoVerb(instruction.to_string()))?;
        let rest = &text[start..];
        let markers = [
            " then ",
            " and place",
            " and put",
            " and drop",
            " and give",
            " into ",
            " onto ",
            " to the ",
        ];
        // With a verb that places ("put the X in the Y", "move the X next to the L onto the
        // Y"), the last destination word starts the destination; after a verb that only picks,
        // "in"/"on" describe the object ("pick up the block in the bowl").
        let places = PLACE_VERBS.contains(&verb);
        let cut = markers
            .iter()
            .filter_map(|m| find_marker(rest, m))
            .min()
            .or_else(|| {
                places
                    .then(|| [" in ", " on "].iter().filter_map(|m| rest.rfind(m)).max())
                    .flatten()
            })
            .unwrap_or(rest.len());
        let pick_phrase = rest[..cut].trim().to_string();
        let after = &rest[cut..];
        let referent = parse_referent(&pick_phrase);
        // The destination: "(place it) in/into/on/onto/next to/to the X".
        let dest = [
            (" into ", PlaceRelation::In),
            (" in ", PlaceRelation::In),
            (" onto ", PlaceRelation::On),
            (" on ", PlaceRelation::On),
            (" next to ", PlaceRelation::NextTo),
            (" to ", PlaceRelation::In),
        ]
        .iter()
        .filter_map(|(m, rel)| find_marker(after, m).map(|i| (i, m.len(), *rel)))
        .min_by_key(|x| x.0)
        .map(|(i, len, relation)| {
            let phrase = after[i + len..].trim().to_string();
            let r = parse_referent(&phrase);
            (phrase, r, relation)
        });
        Ok(Self {
            pick_phrase,
            referent,
            destination: dest,
        })
    }
}

/// The pick phrase of an instruction and, when it names one, its destination phrase and the
/// relation ("in", "on", "next to"): the planner's parse, for planners that name objects
/// without grounding them.
pub fn parse_command(
    instruction: &str,
) -> Result<(String, Option<(String, PlaceRelation)>), GroundError> {
    let c = Command::parse(instruction)?;
    Ok((c.pick_phrase, c.destination.map(|(p, _, r)| (p, r))))
}

/// The first occurrence of `marker` in `text` that is not the "to" of "next to".
fn find_marker(text: &str, marker: &str) -> Option<usize> {
    let mut from = 0;
    while let Some(i) = text[from..].find(marker).map(|i| i + from) {
        let is_to = marker.trim_start().starts_with("to ");
        if !(is_to && text[..i].ends_with(" next")) {
            return Some(i);
        }
        from = i + 1;
    }
    None
}

/// Embeddings of the words a plan compares.
type Vocab = HashMap<String, Vec<f32>>;

/// When a referent's class matches a label: the text encoder's cosine between the referent's
/// class word and the label or one of its aliases must reach `floor`, and beat every other label
/// in the frame by `margin` (unless it is an [`EXACT`] match). Below either, the planner abstains
/// instead of grounding on another class.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClassThresholds {
    /// Smallest similarity of a match.
    pub floor: f64,
    /// Smallest lead of the best label over the runner-up.
    pub margin: f64,
}

/// A similarity this high is the word itself (or one of its aliases): no margin is asked.
pub const EXACT: f64 = 0.98;

impl ClassThresholds {
    /// The thresholds measured for a text encoder by `stovsg bench encoders` (BENCHMARKS.md,
    /// "Class matching"): the lexical hashing encoder and all-MiniLM-L6-v2; another encoder
    /// gets MiniLM's, the stricter.
    pub fn calibrated(encoder: &str) -> Self {
        if encoder.starts_with("lexical") {
            LEXICAL_THRESHOLDS
        } else {
            MINILM_THRESHOLDS
        }
    }
}

/// Measured for the lexical encoder (see [`ClassThresholds::calibrated`]).
pub const LEXICAL_THRESHOLDS: ClassThresholds = ClassThresholds {
    floor: 0.62,
    margin: 0.05,
};
/// Measured for all-MiniLM-L6-v2 (see [`ClassThresholds::calibrated`]).
pub const MINILM_THRESHOLDS: ClassThresholds = ClassThresholds {
    floor: 0.60,
    margin: 0.05,
};

/// What a referent's class word picks among labels.
#[derive(Clone, Debug, PartialEq)]
pub enum ClassDecision {
    /// This label.
    Match(String),
    /// No label reaches the floor; the closest and its similarity.
    NotFound(Option<(String, f64)>),
    /// Two labels match about as well.
    Ambiguous((String, f64), (String, f64)),
}

impl ClassThresholds {
    /// The decision on labels ranked best first by similarity (one entry per label).
    pub fn decide(&self, ranked: &[(String, f64)]) -> ClassDecision {
        match ranked {
            [] => ClassDecision::NotFound(None),
            [(label, best), ..] if *best < self.floor => {
                ClassDecision::NotFound(Some((label.clone(), *best)))
            }
            [(label, best), (other, next), ..] if *best < EXACT && best - next < self.margin => {
                ClassDecision::Ambiguous((label.clone(), *best), (other.clone(), *next))
            }
            [(label, _), ..] => ClassDecision::Match(label.clone()),
        }
    }
}

/// The labels of `aliases` ranked by how well `class` names each (the best cosine over the
/// label and its aliases with `text`), best first: how the planner scores classes, for
/// calibrating [`ClassThresholds`].
pub fn rank_classes(
    text: &dyn TextEncoder,
    class: &str,
    aliases: &stovsg_perception::detector::Aliases,
) -> Result<Vec<(String, f64)>, EncodeError> {
    let c = text.encode(class)?;
    let mut ranked = Vec::new();
    for (label, words) in aliases {
        let mut best = cosine(&c, &text.encode(label)?);
        for w in words {
            best = best.max(cosine(&c, &text.encode(w)?));
        }
        ranked.push((label.clone(), best));
    }
    ranked.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    Ok(ranked)
}

/// How well `class` names `label`: the best cosine over the label and its aliases.
fn label_score(class: &str, label: &str, graph: &dyn GroundingScene, vocab: &Vocab) -> f64 {
    let Some(c) = vocab.get(class) else {
        return 0.0;
    };
    graph
        .words_for(label)
        .iter()
        .filter_map(|w| vocab.get(w))
        .map(|v| cosine(c, v))
        .fold(0.0, f64::max)
}

/// The deterministic grounded planner.
pub struct GroundedPlanner {
    /// Grounding mode.
    pub mode: Mode,
    text: Box<dyn TextEncoder>,
    /// When a class matches (the text encoder's calibrated thresholds by default).
    pub classes: ClassThresholds,
    /// The gripper, when known: a target too wide for it is abstained on before anything moves.
    pub gripper: Option<GraspFit>,
}

/// What fits between the gripper's fingers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GraspFit {
    /// Widest opening (m).
    pub max_width: f64,
    /// Room the open fingers need beyond the object (m).
    pub margin: f64,
}

impl GraspFit {
    /// The width across the narrower horizontal side of a grounded target (its oriented
    /// footprint when it has one, else its box), and whether it fits.
    pub fn check(&self, size: Vec3, footprint: Option<Footprint>) -> (f64, bool) {
        let w = match footprint {
            Some(f) => f.extents[0].min(f.extents[1]),
            None => size.x.min(size.y),
        } as f64;
        (w, w + self.margin <= self.max_width)
    }
}

impl GroundedPlanner {
    /// A planner in `mode` with the default lexical text encoder.
    pub fn new(mode: Mode) -> Self {
        Self::with_encoder(mode, Box::new(LexicalEncoder::default()))
    }

    /// A planner with another text encoder (e.g. a learned one).
    pub fn with_encoder(mode: Mode, text: Box<dyn TextEncoder>) -> Self {
        Self {
            mode,
            classes: ClassThresholds::calibrated(text.name()),
            text,
            gripper: None,
        }
    }

    /// The name of the text encoder.
    pub fn encoder_name(&self) -> &str {
        self.text.name()
    }

    /// The embeddings of every class word of `referents` (landmarks included) and of every label
    /// in `graph`, computed once per plan so grounding itself cannot fail on the encoder.
    fn vocabulary(
        &self,
        graph: &dyn GroundingScene,
        referents: &[&Referent],
    ) -> Result<Vocab, EncodeError> {
        let mut words: Vec<String> = Vec::new();
        let mut stack: Vec<&Referent> = referents.to_vec();
        while let Some(r) = stack.pop() {
            words.push(r.class.clone());
            if let Some((_, lm)) = &r.landmark {
                stack.push(lm);
            }
        }
        for l in graph.labels() {
            words.extend(graph.words_for(&l));
            words.push(l);
        }
        words.sort();
        words.dedup();
        words
            .into_iter()
            .map(|w| Ok((w.clone(), self.text.encode(&w)?)))
            .collect()
    }

    /// How well the node's track label (its majority label over the graph) matches the class, and
    /// that label.
    fn class_score(
        &self,
        r: &Referent,
        n: &Node,
        graph: &dyn GroundingScene,
        vocab: &Vocab,
    ) -> (f64, String) {
        let label = graph
            .track_label(n.track)
            .unwrap_or_else(|| n.label.clone());
        if r.class.is_empty() {
            return (1.0, label);
        }
        (label_score(&r.class, &label, graph, vocab), label)
    }

    /// Whether the class of `r` picks one label among those of `frame`: `Ok` when the best label
    /// clears the floor and leads by the margin, else the abstention saying why.
    fn class_verdict(
        &self,
        r: &Referent,
        phrase: &str,
        frame: &FrameGraph,
        graph: &dyn GroundingScene,
        vocab: &Vocab,
    ) -> Result<(), Abstention> {
        if r.class.is_empty() {
            return Ok(());
        }
        let mut scores: Vec<(f64, String)> = frame
            .nodes
            .iter()
            .map(|n| self.class_score(r, n, graph, vocab))
            .collect();
        scores.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        scores.dedup_by(|a, b| a.1 == b.1);
        let ranked: Vec<(String, f64)> = scores.into_iter().map(|(s, l)| (l, s)).collect();
        let t = self.classes;
        match t.decide(&ranked) {
            ClassDecision::Match(_) => Ok(()),
            ClassDecision::NotFound(None) => Err(Abstention {
                reason: AbstainReason::NotFound,
                detail: format!("nothing in frame {} to match `{phrase}`", frame.frame),
            }),
            ClassDecision::NotFound(Some((label, best))) => Err(Abstention {
                reason: AbstainReason::NotFound,
                detail: format!(
                    "nothing in frame {} matches `{phrase}`: the closest is `{label}` (similarity {best:.2}, floor {:.2})",
                    frame.frame, t.floor
                ),
            }),
            ClassDecision::Ambiguous((label, best), (other, next)) => Err(Abstention {
                reason: AbstainReason::Ambiguous,
                detail: format!(
                    "`{phrase}` matches `{label}` ({best:.2}) and `{other}` ({next:.2}) about as well (margin {:.2})",
                    t.margin
                ),
            }),
        }
    }

    /// The node of `frame` that `r` refers to among those whose class scores at least `floor`
    /// (tracks in `exclude` left out).
    fn ground<'a>(
        &self,
        r: &Referent,
        frame: &'a FrameGraph,
        graph: &dyn GroundingScene,
        vocab: &Vocab,
        floor: f64,
        exclude: &[TrackId],
    ) -> Option<Match<'a>> {
        let mut cands: Vec<(&Node, f64, String)> = frame
            .nodes
            .iter()
            .filter(|n| !exclude.contains(&n.track))
            .map(|n| {
                let (score, label) = self.class_score(r, n, graph, vocab);
                (n, score, label)
            })
            .filter(|(_, s, _)| *s >= floor)
            .collect();
        if let Some(c) = r.colour {
            cands.retain(|(n, _, _)| node_colour(n).is_some_and(|nc| colour_name(nc) == c));
        }
        if r.moved {
            cands.retain(|(n, _, _)| graph.has_moved(n.track, frame));
        }
        let mut why = String::new();
        if let Some((rel, lm)) = &r.landmark {
            let landmark = self.ground(lm, frame, graph, vocab, self.classes.floor, &[])?;
            let l = landmark.node;
            cands.retain(|(n, _, _)| {
                n.track != l.track
                    && frame
                        .spatial
                        .iter()
                        .any(|e| e.subject == n.track && e.object == l.track && e.relation == *rel)
            });
            why = format!(
                ", {rel:?} track {} (`{}` → `{}`, similarity {:.2})",
                l.track.0, lm.text, landmark.label, landmark.score
            );
            // Among several, the one closest to the landmark.
            cands.sort_by(|a, b| {
                a.0.centroid
                    .distance(l.centroid)
                    .total_cmp(&b.0.centroid.distance(l.centroid))
            });
        } else {
            match r.size {
                Some(big) => {
                    // Each by its typical size over its recent views up to this frame.
                    let vol = |n: &Node| {
                        graph
                            .typical_volume(n.track, frame.capture_time)
                            .unwrap_or(n.size.x * n.size.y * n.size.z)
                    };
                    cands.sort_by(|a, b| vol(b.0).total_cmp(&vol(a.0)));
                    if !big {
                        cands.reverse();
                    }
                    why = format!(", the {} one", if big { "largest" } else { "smallest" });
                }
                // Best class score; ties keep the frame's order.
                None => cands.sort_by(|a, b| b.1.total_cmp(&a.1)),
            }
        }
        cands.into_iter().next().map(|(node, score, label)| Match {
            why: format!(
                "`{}` matched track label `{label}` (similarity {score:.2}){why}",
                r.class
            ),
            node,
            score,
            label,
            frame: frame.frame,
        })
    }

    /// [`Self::ground`] in `frame`, or else in the frames captured up to [`MISS_WINDOW`] before
    /// it (newest first): a detector that misses an object in one frame does not take it out of
    /// the scene someone was looking at.
    fn ground_around<'a>(
        &self,
        r: &Referent,
        frame: &'a FrameGraph,
        graph: &'a dyn GroundingScene,
        vocab: &Vocab,
    ) -> Option<Match<'a>> {
        let floor = self.classes.floor;
        if let Some(m) = self.ground(r, frame, graph, vocab, floor, &[]) {
            return Some(m);
        }
        graph.missed_in(frame).into_iter().find_map(|g| {
            self.ground(r, g, graph, vocab, floor, &[]).map(|mut m| {
                m.why = format!("{} (not detected in frame {})", m.why, frame.frame);
                m
            })
        })
    }

    /// Grounds `r` for acting at `received_at`: in this mode's frame, then (latency-aware) checks
    /// that the referent is still where it was; when the robot's frames show its place empty, a
    /// substitute of the same class in the newest frame, else `Err` with the abstention.
    fn ground_for_action<'a>(
        &self,
        r: &Referent,
        phrase: &str,
        frame: &'a FrameGraph,
        graph: &'a dyn GroundingScene,
        vocab: &Vocab,
        received_at: f64,
    ) -> Result<Match<'a>, Abstention> {
        let Some(m) = self.ground_around(r, frame, graph, vocab) else {
            self.class_verdict(r, phrase, frame, graph, vocab)?;
            return Err(Abstention {
                reason: AbstainReason::NotFound,
                detail: format!(
                    "nothing in frame {} matches `{phrase}` as described",
                    frame.frame
                ),
            });
        };
        // The class must stand out where it was found, not merely clear the floor.
        // (In `frame` itself, with the tracks it was taken together with; see [`scene_around`].)
        let found = if m.frame == frame.frame {
            Some(frame)
        } else {
            graph.frame(m.frame)
        };
        if let Some(found) = found {
            self.class_verdict(r, phrase, found, graph, vocab)?;
        }
        if self.mode != Mode::LatencyAware || !graph.gone_by(m.node.track, received_at) {
            return Ok(m);
        }
        let gone = format!(
            "`{phrase}` (track {}, `{}`) is gone: the robot's camera sees its place empty",
            m.node.track.0, m.label
        );
        let newest = graph
            .captured_by(received_at)
            .filter(|g| g.frame != m.frame);
        let floor = (m.score - SUBSTITUTE_MARGIN).max(self.classes.floor);
        // A substitute is a track the operator did not see (the same object tracked anew): an
        // object that was in view when the command was issued, and was not the one described,
        // is not what the operator meant.
        let mut seen = graph.seen_around(frame);
        seen.push(m.node.track);
        match newest.and_then(|g| self.ground(r, g, graph, vocab, floor, &seen)) {
            Some(mut sub) => {
                sub.why = format!("{gone}; in its stead {}", sub.why);
                Ok(sub)
            }
            None => Err(Abstention {
                reason: AbstainReason::NotFound,
                detail: format!("{gone}, and nothing else in the newest frame matches"),
            }),
        }
    }

    /// The frame to ground in for this mode.
    fn frame<'a>(
        &self,
        graph: &'a dyn GroundingScene,
        issued_at: f64,
        received_at: f64,
    ) -> Result<&'a FrameGraph, GroundError> {
        match self.mode {
            // What the operator was looking at when issuing: frames reach them late.
            Mode::LatencyAware => graph
                .seen_at(issued_at)
                .ok_or(GroundError::NoFrame(issued_at)),
            // What the robot sees when the command arrives.
            Mode::Naive => graph
                .captured_by(received_at)
                .ok_or(GroundError::NoFrame(received_at)),
        }
    }

    /// The state to act on, and how it was found: latency-aware follows the track to where it
    /// is now, from its views there (see [`SceneGraph::current_view`]); naive acts on the node it
    /// grounded.
    fn act_on(&self, graph: &dyn GroundingScene, n: &Node) -> (Node, String) {
        match self.mode {
            Mode::LatencyAware => match graph.current_view(n.track) {
                Some((node, source)) => (node, format!("; acting on {source}")),
                None => (n.clone(), String::new()),
            },
            Mode::Naive => (n.clone(), String::new()),
        }
    }

    /// Plans `instruction` issued at `issued_at` and received at `received_at`: a plan, or an
    /// abstention when no class in the graph matches by [`Self::classes`] or
    /// (latency-aware) the referent is gone by the command's arrival with nothing of its class in
    /// its stead.
    pub fn plan(
        &self,
        graph: &dyn GroundingScene,
        instruction: &str,
        issued_at: f64,
        received_at: f64,
    ) -> Result<Decision, GroundError> {
        let scene = graph.scene_around(self.frame(graph, issued_at, received_at)?);
        let frame = &scene;
        let Command {
            pick_phrase,
            referent,
            destination: dest,
        } = Command::parse(instruction)?;
        let mut referents = vec![&referent];
        referents.extend(dest.as_ref().map(|d| &d.1));
        let vocab = self.vocabulary(graph, &referents)?;
        let pick = match self.ground_for_action(
            &referent,
            &pick_phrase,
            frame,
            graph,
            &vocab,
            received_at,
        ) {
            Ok(m) => m,
            Err(a) => return Ok(Decision::Abstain(a)),
        };
        let (target, view) = self.act_on(graph, pick.node);
        if let Some(fit) = self.gripper {
            let (width, fits) = fit.check(target.size, target.footprint);
            if !fits {
                return Ok(Decision::Abstain(Abstention {
                    reason: AbstainReason::CannotGrasp,
                    detail: format!(
                        "cannot grasp `{pick_phrase}` (track {}): wider than the gripper, {:.3} m across its narrower side where the gripper opens {:.3} m with {:.3} m to spare",
                        pick.node.track.0, width, fit.max_width, fit.margin
                    ),
                }));
            }
        }
        let mut actions = vec![Action::Pick {
            target: pick.node.track,
            centroid: target.centroid,
            size: target.size,
            footprint: target.footprint,
        }];
        let mut grounding = vec![Grounding {
            phrase: pick_phrase,
            track: pick.node.track,
            frame: pick.frame,
            why: format!(
                "{} in frame {} ({:?}){view}",
                pick.why, pick.frame, self.mode
            ),
        }];
        if let Some((phrase, r, relation)) = dest {
            let m = match self.ground_for_action(&r, &phrase, frame, graph, &vocab, received_at) {
                Ok(m) => m,
                Err(a) => return Ok(Decision::Abstain(a)),
            };
            let (d, view) = self.act_on(graph, m.node);
            actions.push(Action::Place {
                destination: Destination::Object {
                    track: m.node.track,
                    centroid: d.centroid,
                    size: d.size,
                    relation,
                },
            });
            grounding.push(Grounding {
                phrase,
                track: m.node.track,
                frame: m.frame,
                why: format!("{} in frame {} ({:?}){view}", m.why, m.frame, self.mode),
            });
        }
        Ok(Decision::Act(Plan {
            schema: SCHEMA.into(),
            planner: format!(
                "grounded-{}",
                if self.mode == Mode::LatencyAware {
                    "latency-aware"
                } else {
                    "naive"
                }
            ),
            instruction: instruction.to_string(),
            actions,
            grounding,
        }))
    }
}

/// A node a phrase was grounded to: the node, its class score and track label, the frame, why.
struct Match<'a> {
    node: &'a Node,
    score: f64,
    label: String,
    frame: u64,
    why: String,
}
