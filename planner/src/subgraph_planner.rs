//! The `subgraph` planner: the grounded planner fed only what an LVLM would be fed, the task
//! subgraph JSON of the command and the instruction. It is the deterministic stand-in for an LVLM
//! in CI, and a test that the subgraph carries what grounding needs: every query grounding makes
//! ([`GroundingScene`]) is answered from the subgraph's nodes alone.
//!
//! What it cannot see that the full graph shows: nodes outside the top K and their neighbours,
//! frames before the aligned one beyond each node's history, and the frames between the aligned
//! and the newest one (a referent the detector missed in the operator's whole scene is not looked
//! for in older frames).

use std::sync::Arc;

use glam::Vec3;
use stovsg_perception::features::TextEncoder;
use stovsg_perception::frame_graph::{FrameGraph, Node, SpatialEdge};
use stovsg_perception::subgraph::{NodeOut, RelationOut, SCHEMA, Subgraph, SubgraphConfig};
use stovsg_perception::tracking::TrackId;

use crate::grounded::{GraspFit, GroundError, GroundedPlanner, Mode};
use crate::plan::Decision;
use crate::planner::{PlanRequest, Planner, PlannerError};
use crate::scene::GroundingScene;

/// Why a subgraph document could not be planned on.
#[derive(Debug, thiserror::Error)]
pub enum SubgraphPlanError {
    /// Not a subgraph document.
    #[error("not a task subgraph document: {0}")]
    Parse(String),
    /// A subgraph of another version.
    #[error("subgraph schema `{found}`, expected `{SCHEMA}`")]
    Schema {
        /// The schema tag found.
        found: String,
    },
    /// Grounding failed.
    #[error(transparent)]
    Ground(#[from] GroundError),
}

/// A task subgraph as a scene grounding can query: the operator's scene (the nodes they saw, at
/// their aligned state) and the robot's newest frame (the nodes visible now, at their current
/// state).
pub struct SubgraphScene {
    sub: Subgraph,
    operator: FrameGraph,
    newest: FrameGraph,
}

fn node_of(n: &NodeOut, centroid: [f32; 3], size: [f32; 3], t: f64) -> Node {
    Node {
        track: n.track,
        label: n.class.clone(),
        score: 1.0,
        bbox: [0; 4],
        centroid: Vec3::from_array(centroid),
        size: Vec3::from_array(size),
        footprint: None,
        points: Vec::new(),
        f_img: Vec::new(),
        colour: n.colour,
        f_txt: Vec::new(),
        observed_at: t,
        gt_id: None,
    }
}

fn edges(n: &NodeOut, relations: &[RelationOut]) -> impl Iterator<Item = SpatialEdge> {
    relations.iter().map(move |r| SpatialEdge {
        subject: n.track,
        relation: r.relation,
        object: r.object,
        proposed: false,
    })
}

impl SubgraphScene {
    /// The scene of a subgraph document.
    pub fn new(sub: Subgraph) -> Self {
        let a = &sub.alignment;
        let mut operator = FrameGraph {
            frame: a.frame,
            capture_time: a.capture_time,
            latency: a.latency,
            nodes: Vec::new(),
            temporal: Vec::new(),
            spatial: Vec::new(),
            skipped: Vec::new(),
            unseen: Vec::new(),
            camera: None,
        };
        let mut newest = FrameGraph {
            frame: a.newest_frame,
            capture_time: f64::INFINITY,
            latency: 0.0,
            ..operator.clone()
        };
        let t_seen = a.capture_time + a.latency;
        for n in &sub.nodes {
            if n.seen {
                operator.nodes.push(node_of(n, n.centroid, n.size, t_seen));
                operator.spatial.extend(edges(n, &n.relations));
            }
            if n.visible_now {
                newest
                    .nodes
                    .push(node_of(n, n.latest.centroid, n.latest.size, n.latest.t));
                let now = if n.seen {
                    &n.relations_now
                } else {
                    &n.relations
                };
                newest.spatial.extend(edges(n, now));
            }
        }
        Self {
            sub,
            operator,
            newest,
        }
    }

    /// Parses a subgraph document (JSON) and checks its version.
    pub fn from_json(json: &str) -> Result<Self, SubgraphPlanError> {
        let sub: Subgraph =
            serde_json::from_str(json).map_err(|e| SubgraphPlanError::Parse(e.to_string()))?;
        if sub.schema != SCHEMA {
            return Err(SubgraphPlanError::Schema { found: sub.schema });
        }
        Ok(Self::new(sub))
    }

    /// The document.
    pub fn subgraph(&self) -> &Subgraph {
        &self.sub
    }

    fn node(&self, track: TrackId) -> Option<&NodeOut> {
        self.sub.nodes.iter().find(|n| n.track == track)
    }
}

impl GroundingScene for SubgraphScene {
    fn seen_at(&self, _t: f64) -> Option<&FrameGraph> {
        Some(&self.operator)
    }
    fn captured_by(&self, _t: f64) -> Option<&FrameGraph> {
        Some(&self.newest)
    }
    fn frame(&self, n: u64) -> Option<&FrameGraph> {
        [&self.operator, &self.newest]
            .into_iter()
            .find(|g| g.frame == n)
    }
    fn scene_around(&self, frame: &FrameGraph) -> FrameGraph {
        frame.clone()
    }
    fn missed_in(&self, _frame: &FrameGraph) -> Vec<&FrameGraph> {
        Vec::new()
    }
    fn seen_around(&self, _frame: &FrameGraph) -> Vec<TrackId> {
        self.sub
            .nodes
            .iter()
            .filter(|n| n.seen)
            .map(|n| n.track)
            .collect()
    }
    fn track_label(&self, track: TrackId) -> Option<String> {
        self.node(track).map(|n| n.class.clone())
    }
    fn words_for(&self, label: &str) -> Vec<String> {
        let mut w = vec![label.to_string()];
        if let Some(n) = self.sub.nodes.iter().find(|n| n.class == label) {
            w.extend(n.aliases.iter().cloned());
        }
        w
    }
    fn labels(&self) -> Vec<String> {
        let mut l: Vec<String> = self.sub.nodes.iter().map(|n| n.class.clone()).collect();
        l.sort();
        l.dedup();
        l
    }
    fn has_moved(&self, track: TrackId, _frame: &FrameGraph) -> bool {
        self.node(track).is_some_and(|n| n.moved)
    }
    fn typical_volume(&self, track: TrackId, _t: f64) -> Option<f32> {
        self.node(track).and_then(|n| n.volume)
    }
    fn gone_by(&self, track: TrackId, _t: f64) -> bool {
        self.node(track).is_some_and(|n| n.gone)
    }
    fn current_view(&self, track: TrackId) -> Option<(Node, String)> {
        let n = self.node(track)?;
        let mut node = node_of(n, n.latest.centroid, n.latest.size, n.latest.t);
        node.footprint = n.latest.footprint;
        Some((node, n.latest.source.clone()))
    }
}

/// The planner: latency-aware grounding on the subgraph scene.
pub struct SubgraphPlanner {
    grounded: GroundedPlanner,
    /// The encoder of the subgraph's text scores.
    pub text: Arc<dyn TextEncoder>,
    /// The image encoder's text tower, when f_img lives in a text–image space (β term).
    pub image_text: Option<Arc<dyn TextEncoder>>,
    /// Subgraph settings (K, β, history).
    pub config: SubgraphConfig,
}

/// The name written into its plans.
pub const NAME: &str = "subgraph";

impl SubgraphPlanner {
    /// A planner comparing words with `text` (also the subgraph's scorer), refusing targets too
    /// wide for `gripper`.
    pub fn new(text: Arc<dyn TextEncoder>, gripper: Option<GraspFit>) -> Self {
        let mut grounded =
            GroundedPlanner::with_encoder(Mode::LatencyAware, Box::new(text.clone()));
        grounded.gripper = gripper;
        Self {
            grounded,
            text,
            image_text: None,
            config: SubgraphConfig::default(),
        }
    }

    /// Plans `instruction` on a subgraph document alone.
    pub fn plan_json(
        &self,
        subgraph_json: &str,
        instruction: &str,
    ) -> Result<Decision, SubgraphPlanError> {
        let scene = SubgraphScene::from_json(subgraph_json)?;
        let t = scene.subgraph().issued_at;
        let mut d = self.grounded.plan(&scene, instruction, t, t)?;
        if let Decision::Act(p) = &mut d {
            p.planner = NAME.into();
        }
        Ok(d)
    }
}

impl Planner for SubgraphPlanner {
    fn name(&self) -> String {
        NAME.into()
    }

    fn plan(&mut self, req: &PlanRequest) -> Result<Decision, PlannerError> {
        let sub = stovsg_perception::subgraph::task_subgraph(
            req.graph,
            req.instruction,
            req.issued_at,
            self.text.as_ref(),
            self.image_text.as_deref(),
            &self.config,
        )?;
        // Through the serialisation an LVLM request uses: the planner sees the JSON only.
        let json =
            serde_json::to_string(&sub).map_err(|e| PlannerError::Document(e.to_string()))?;
        let d = self
            .plan_json(&json, req.instruction)
            .map_err(|e| match e {
                SubgraphPlanError::Ground(g) => PlannerError::Ground(g),
                other => PlannerError::Document(other.to_string()),
            })?;
        if let Decision::Act(p) = &d {
            let known: Vec<TrackId> = sub.nodes.iter().map(|n| n.track).collect();
            crate::plan::validate(p, &known, &crate::plan::Workspace::default())?;
        }
        Ok(d)
    }
}

/// The text parts of a chat message's `content` (a string, or an array of typed parts).
fn texts(content: &serde_json::Value) -> Vec<&str> {
    match content {
        serde_json::Value::String(s) => vec![s.as_str()],
        serde_json::Value::Array(parts) => parts
            .iter()
            .filter(|p| p["type"] == "text")
            .filter_map(|p| p["text"].as_str())
            .collect(),
        _ => Vec::new(),
    }
}

impl SubgraphPlanner {
    /// The assistant's reply (JSON text in the LVLM planner's reply schema) to an OpenAI
    /// chat-completions request body whose first user message the LVLM planner wrote (see
    /// [`crate::lvlm::user_text`]): what an LVLM server would answer, planned by this planner.
    /// `Err` says what is wrong with the request or why no plan could be made.
    pub fn answer_chat(&self, request: &serde_json::Value) -> Result<String, String> {
        let messages = request["messages"]
            .as_array()
            .ok_or("the request has no `messages` array")?;
        let user: Vec<&str> = messages
            .iter()
            .filter(|m| m["role"] == "user")
            .flat_map(|m| texts(&m["content"]))
            .collect();
        // Without a scene graph (`lvlm-raw`), the stand-in can only restate the instruction's
        // objects: it sees no image.
        if let Some(instruction) = user
            .iter()
            .find_map(|t| crate::lvlm::parse_raw_user_text(t))
        {
            let (pick, dest) =
                crate::grounded::parse_command(instruction).map_err(|e| e.to_string())?;
            let mut steps = vec![crate::lvlm::RawStep::Pick { object: pick }];
            steps.extend(
                dest.map(|(object, relation)| crate::lvlm::RawStep::Place { object, relation }),
            );
            return Ok(serde_json::json!({ "actions": steps }).to_string());
        }
        let (instruction, graph) = user
            .iter()
            .find_map(|t| crate::lvlm::parse_user_text(t))
            .ok_or("no user message carries an instruction and a scene graph")?;
        let reply = match self
            .plan_json(graph, instruction)
            .map_err(|e| e.to_string())?
        {
            Decision::Act(p) => serde_json::json!({
                "actions": p.actions,
                "grounding": p.grounding.iter().map(|g| serde_json::json!({
                    "phrase": g.phrase, "track": g.track, "why": g.why, "frame": g.frame,
                })).collect::<Vec<_>>(),
            }),
            Decision::Abstain(a) => serde_json::json!({ "abstain": a }),
        };
        Ok(reply.to_string())
    }
}
