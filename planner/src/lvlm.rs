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
        let mut content = vec![json!({
            "type": "text",
            "text": format!("Instruction (issued at t = {issued_at:.3} s): {instruction}\nScene graph:\n{graph}"),
        })];
        for png in frames_png {
            let b64 = base64::engine::general_purpose::STANDARD.encode(png);
            content.push(json!({"type": "image_url", "image_url": {"url": format!("data:image/png;base64,{b64}")}}));
        }
        let mut messages = vec![
            json!({"role": "system", "content": SYSTEM_PROMPT}),
            json!({"role": "user", "content": content}),
        ];
        let known: Vec<TrackId> = subgraph.nodes.iter().map(|n| n.track).collect();
        let mut last = String::new();
        for ask in 1..=self.chat.config.max_reasks + 1 {
            let reply = self.chat.complete(&messages)?;
            match self.check(&reply, instruction, &known) {
                Ok(plan) => return Ok(plan),
                Err(e) => {
                    tracing::warn!(ask, "invalid LVLM plan: {e}");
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

    /// Parses and validates one reply.
    fn check(&self, reply: &str, instruction: &str, known: &[TrackId]) -> Result<Decision, String> {
        // Tolerate a fenced code block around the JSON, nothing else.
        let t = crate::chat::strip_code_fence(reply);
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
                    frame: 0,
                    why: g.why,
                })
                .collect(),
        };
        validate(&plan, known, &self.workspace).map_err(|e: PlanError| e.to_string())?;
        Ok(Decision::Act(plan))
    }
}
