//! The LVLM planner for any OpenAI-compatible chat-completions server (vLLM, SGLang, llama.cpp
//! server, Ollama, LM Studio; e.g. Qwen2.5-VL as in the paper), over plain HTTP with `reqwest`.
//!
//! The request carries a system prompt stating the action schema, the task subgraph JSON, the
//! instruction with its issue time, and optionally recent RGB frames as base64 PNG image parts.
//! The reply must be JSON; it is parsed and validated strictly (unknown action, a track not in the
//! subgraph, coordinates outside the workspace, missing fields) and on failure the model is asked
//! again with the validation error, a bounded number of times, then a typed error. Nothing
//! unvalidated is ever returned. Transport: a timeout on every request, retries with exponential
//! backoff on 429, 5xx, timeouts and connection errors.

use std::sync::Arc;

use base64::Engine;
use serde::Deserialize;
use serde_json::json;
use stovsg_perception::features::{LexicalEncoder, TextEncoder};
use stovsg_perception::subgraph::Subgraph;
use stovsg_perception::tracking::TrackId;

use crate::chat::ChatClient;
use crate::plan::{
    Abstention, Action, Decision, Grounding, Plan, PlanError, SCHEMA, Workspace, validate,
};

pub use crate::chat::{LvlmConfig, LvlmError};

/// The system prompt: the action schema and the rules.
pub const SYSTEM_PROMPT: &str = r#"You control a UFACTORY xArm 6 with a parallel gripper on a tabletop, commanded by a remote operator over a delayed link.
You receive the operator's instruction, the time it was issued, and a task-oriented scene graph (JSON): tracked objects with track ids, classes, centroids and sizes in metres (world frame: x forward, y left, z up), their relations, motion history and latest state. The graph is aligned to what the operator was seeing when they spoke; act on each object's "latest" state.
Reply with JSON only, exactly of this form:
{"actions": [ACTION, ...], "grounding": [{"phrase": "...", "track": ID, "why": "..."}]}
where ACTION is one of
{"action": "pick", "target": TRACK_ID, "centroid": [x, y, z], "size": [sx, sy, sz]}
{"action": "place", "destination": {"kind": "object", "track": TRACK_ID, "centroid": [x, y, z], "size": [sx, sy, sz], "relation": "in" | "on" | "next_to"}}
{"action": "place", "destination": {"kind": "point", "point": [x, y, z]}}
Use only track ids from the scene graph and copy their centroids and sizes. Every place follows a pick.
If the object the operator means is not in the scene graph (any more), several fit equally well, or it cannot be grasped, do not guess: reply instead
{"abstain": {"reason": "not_found" | "ambiguous" | "cannot_grasp", "detail": "a sentence for the operator"}}"#;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Reply {
    #[serde(default)]
    actions: Option<Vec<Action>>,
    #[serde(default)]
    grounding: Vec<ReplyGrounding>,
    #[serde(default)]
    abstain: Option<Abstention>,
}

#[derive(Deserialize)]
struct ReplyGrounding {
    phrase: String,
    track: TrackId,
    #[serde(default)]
    why: String,
    /// The frame graph it was grounded in, when the model says.
    #[serde(default)]
    frame: u64,
}

/// The start of the user message's text, before the issue time.
const INSTRUCTION_HEAD: &str = "Instruction (issued at t = ";
/// Between the instruction and the subgraph JSON.
const GRAPH_HEAD: &str = "\nScene graph:\n";

/// The text part of the user message: the instruction, its issue time and the subgraph JSON.
pub fn user_text(instruction: &str, issued_at: f64, subgraph_json: &str) -> String {
    format!("{INSTRUCTION_HEAD}{issued_at:.3} s): {instruction}{GRAPH_HEAD}{subgraph_json}")
}

/// The instruction and the subgraph JSON of a user message's text written by [`user_text`], or
/// `None` when it is not one.
pub fn parse_user_text(text: &str) -> Option<(&str, &str)> {
    let rest = text.strip_prefix(INSTRUCTION_HEAD)?;
    let (_, rest) = rest.split_once(" s): ")?;
    rest.split_once(GRAPH_HEAD)
}

/// The planner.
pub struct LvlmPlanner {
    /// The server.
    pub chat: ChatClient,
    /// Workspace the plan must stay in.
    pub workspace: Workspace,
    /// The encoder of the subgraph's text scores.
    pub text: Arc<dyn TextEncoder>,
    /// The image encoder's text tower, when f_img lives in a text–image space (β term).
    pub image_text: Option<Arc<dyn TextEncoder>>,
}

impl LvlmPlanner {
    /// A planner for a server, with the lexical text encoder.
    pub fn new(config: LvlmConfig) -> Result<Self, LvlmError> {
        Ok(Self {
            chat: ChatClient::new(config)?,
            workspace: Workspace::default(),
            text: Arc::new(LexicalEncoder::default()),
            image_text: None,
        })
    }

    /// Uses `text` for the subgraph's text scores and `image_text` (a CLIP-like model's text
    /// tower) for its image term.
    pub fn with_encoders(
        mut self,
        text: Arc<dyn TextEncoder>,
        image_text: Option<Arc<dyn TextEncoder>>,
    ) -> Self {
        self.text = text;
        self.image_text = image_text;
        self
    }

    /// The server settings.
    pub fn config(&self) -> &LvlmConfig {
        &self.chat.config
    }

    /// Plans `instruction` (issued at `issued_at`) on `subgraph`, with optional PNG frames: a
    /// validated plan, or the model's abstention.
    pub fn plan(
        &self,
        subgraph: &Subgraph,
        instruction: &str,
        issued_at: f64,
        frames_png: &[Vec<u8>],
    ) -> Result<Decision, LvlmError> {
        let graph =
            serde_json::to_string(subgraph).map_err(|e| LvlmError::Protocol(e.to_string()))?;
        let known: Vec<TrackId> = subgraph.nodes.iter().map(|n| n.track).collect();
        self.ask(
            SYSTEM_PROMPT,
            &user_text(instruction, issued_at, &graph),
            frames_png,
            |reply| self.check_reply(reply, instruction, &known),
        )
    }

    /// Asks the model with the system prompt, the user text and the frames as image parts, and
    /// asks again with the problem while `check` rejects the reply, a bounded number of times.
    fn ask<T>(
        &self,
        system: &str,
        text: &str,
        frames_png: &[Vec<u8>],
        check: impl Fn(&str) -> Result<T, String>,
    ) -> Result<T, LvlmError> {
        let mut content = vec![json!({"type": "text", "text": text})];
        for png in frames_png {
            let b64 = base64::engine::general_purpose::STANDARD.encode(png);
            content.push(json!({"type": "image_url", "image_url": {"url": format!("data:image/png;base64,{b64}")}}));
        }
        let mut messages = vec![
            json!({"role": "system", "content": system}),
            json!({"role": "user", "content": content}),
        ];
        let mut last = String::new();
        for ask in 1..=self.chat.config.max_reasks + 1 {
            let reply = self.chat.complete(&messages)?;
            match check(&reply) {
                Ok(answer) => return Ok(answer),
                Err(e) => {
                    tracing::warn!(ask, "invalid LVLM reply: {e}");
                    last = e.clone();
                    messages.push(json!({"role": "assistant", "content": reply}));
                    messages.push(json!({
                        "role": "user",
                        "content": format!("Your reply was rejected: {e}. Reply again with JSON only, following the schema."),
                    }));
                }
            }
        }
        Err(LvlmError::InvalidPlan {
            asks: self.chat.config.max_reasks + 1,
            last,
        })
    }

    /// Parses and validates one reply against the tracks the subgraph held (`known`): the
    /// decision, or why the reply is rejected (what the model is told when it is asked again).
    pub fn check_reply(
        &self,
        reply: &str,
        instruction: &str,
        known: &[TrackId],
    ) -> Result<Decision, String> {
        // Tolerate thoughts before and a fenced code block around the JSON, nothing else.
        let t = crate::chat::reply_json(reply);
        let r: Reply =
            serde_json::from_str(t).map_err(|e| format!("not a valid plan JSON: {e}"))?;
        let actions = match (r.actions, r.abstain) {
            (Some(a), None) => a,
            (None, Some(abstention)) => return Ok(Decision::Abstain(abstention)),
            (Some(_), Some(_)) => {
                return Err("the reply has both `actions` and `abstain`; give one".into());
            }
            (None, None) => return Err("the reply has neither `actions` nor `abstain`".into()),
        };
        let plan = Plan {
            schema: SCHEMA.into(),
            planner: format!("lvlm:{}", self.chat.config.model),
            instruction: instruction.into(),
            actions,
            grounding: r
                .grounding
                .into_iter()
                .map(|g| Grounding {
                    phrase: g.phrase,
                    track: g.track,
                    frame: g.frame,
                    why: g.why,
                })
                .collect(),
        };
        validate(&plan, known, &self.workspace).map_err(|e: PlanError| e.to_string())?;
        Ok(Decision::Act(plan))
    }
}

/// The system prompt without a scene graph (the paper's "without ST-OVSG" baseline).
pub const RAW_SYSTEM_PROMPT: &str = r#"You control a UFACTORY xArm 6 with a parallel gripper on a tabletop, commanded by a remote operator over a delayed link.
You receive the operator's instruction, the time it was issued, and the newest camera image(s) the operator saw. There is no scene graph.
Reply with JSON only, exactly of this form:
{"actions": [STEP, ...]}
where STEP is one of
{"action": "pick", "object": "a short noun phrase naming the object"}
{"action": "place", "object": "a short noun phrase naming the destination", "relation": "in" | "on" | "next_to"}
Every place follows a pick. If the object the operator means is not in the image(s) or several fit equally well, reply instead
{"abstain": {"reason": "not_found" | "ambiguous" | "cannot_grasp", "detail": "a sentence for the operator"}}"#;

/// What follows the instruction in a request without a scene graph.
const RAW_TAIL: &str = "\nNo scene graph: plan from the image(s).";

/// The text part of a request without a scene graph.
pub fn raw_user_text(instruction: &str, issued_at: f64) -> String {
    format!("{INSTRUCTION_HEAD}{issued_at:.3} s): {instruction}{RAW_TAIL}")
}

/// The instruction of a user message's text written by [`raw_user_text`].
pub fn parse_raw_user_text(text: &str) -> Option<&str> {
    let rest = text.strip_prefix(INSTRUCTION_HEAD)?;
    let (_, rest) = rest.split_once(" s): ")?;
    rest.strip_suffix(RAW_TAIL)
}

/// One step of a plan made without a scene graph: it names objects, it cannot point at tracks.
#[derive(Clone, Debug, PartialEq, serde::Serialize, Deserialize)]
#[serde(tag = "action", rename_all = "snake_case", deny_unknown_fields)]
pub enum RawStep {
    /// Pick the object the phrase names.
    Pick {
        /// A noun phrase.
        object: String,
    },
    /// Place the held object in/on/next to the object the phrase names.
    Place {
        /// A noun phrase.
        object: String,
        /// How.
        relation: crate::plan::PlaceRelation,
    },
}

impl RawStep {
    /// The imperative sentence of the step ("pick up the red mug", "place it in the bowl").
    pub fn sentence(&self) -> String {
        let noun = |o: &str| {
            let o = o.trim();
            let bare = ["the ", "a ", "an "]
                .iter()
                .find_map(|a| o.strip_prefix(a))
                .unwrap_or(o);
            format!("the {bare}")
        };
        match self {
            RawStep::Pick { object } => format!("pick up {}", noun(object)),
            RawStep::Place { object, relation } => {
                format!("place it {} {}", relation.phrase(), noun(object))
            }
        }
    }
}

/// What a planner without a scene graph answered.
#[derive(Clone, Debug, PartialEq)]
pub enum RawDecision {
    /// The steps.
    Act(Vec<RawStep>),
    /// It declined.
    Abstain(Abstention),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawReply {
    #[serde(default)]
    actions: Option<Vec<RawStep>>,
    #[serde(default)]
    abstain: Option<Abstention>,
}

impl LvlmPlanner {
    /// Plans `instruction` from the images alone (no scene graph): the paper's baseline. The
    /// steps name objects and cannot be executed; they are scored by plan similarity.
    pub fn plan_raw(
        &self,
        instruction: &str,
        issued_at: f64,
        frames_png: &[Vec<u8>],
    ) -> Result<RawDecision, LvlmError> {
        self.ask(
            RAW_SYSTEM_PROMPT,
            &raw_user_text(instruction, issued_at),
            frames_png,
            |reply| {
                let t = crate::chat::reply_json(reply);
                let r: RawReply =
                    serde_json::from_str(t).map_err(|e| format!("not a valid plan JSON: {e}"))?;
                match (r.actions, r.abstain) {
                    (Some(a), None) if a.is_empty() => Err("the plan has no steps".to_string()),
                    (Some(a), None) => Ok(RawDecision::Act(a)),
                    (None, Some(x)) => Ok(RawDecision::Abstain(x)),
                    (Some(_), Some(_)) => {
                        Err("the reply has both `actions` and `abstain`; give one".into())
                    }
                    (None, None) => Err("the reply has neither `actions` nor `abstain`".into()),
                }
            },
        )
    }
}
