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

use std::time::Duration;

use base64::Engine;
use serde::Deserialize;
use serde_json::json;
use stovsg_perception::subgraph::Subgraph;
use stovsg_perception::tracking::TrackId;

use crate::plan::{Action, Grounding, Plan, PlanError, SCHEMA, Workspace, validate};

/// Where and how to reach the server.
#[derive(Clone)]
pub struct LvlmConfig {
    /// Base URL of the OpenAI-compatible API, e.g. `http://127.0.0.1:8000/v1` (vLLM) or
    /// `http://127.0.0.1:11434/v1` (Ollama).
    pub base_url: String,
    /// Model name, e.g. `Qwen/Qwen2.5-VL-7B-Instruct` or `qwen2.5vl:7b`.
    pub model: String,
    /// Sampling temperature.
    pub temperature: f32,
    /// Bearer token, if the server wants one. Never logged.
    pub api_key: Option<String>,
    /// Timeout of one HTTP request.
    pub timeout: Duration,
    /// Retries of one request on 429/5xx/timeouts/connection errors.
    pub max_retries: u32,
    /// First backoff; doubles with every retry.
    pub backoff: Duration,
    /// Times the model is asked again after an invalid reply.
    pub max_reasks: u32,
    /// Largest reply, in tokens.
    pub max_tokens: u32,
}

impl std::fmt::Debug for LvlmConfig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LvlmConfig")
            .field("base_url", &self.base_url)
            .field("model", &self.model)
            .field("temperature", &self.temperature)
            .field("api_key", &self.api_key.as_ref().map(|_| "<redacted>"))
            .field("timeout", &self.timeout)
            .field("max_retries", &self.max_retries)
            .field("max_reasks", &self.max_reasks)
            .finish()
    }
}

impl Default for LvlmConfig {
    fn default() -> Self {
        Self {
            base_url: "http://127.0.0.1:8000/v1".into(),
            model: "Qwen/Qwen2.5-VL-7B-Instruct".into(),
            temperature: 0.0,
            api_key: None,
            timeout: Duration::from_secs(60),
            max_retries: 3,
            backoff: Duration::from_millis(500),
            max_reasks: 2,
            max_tokens: 1024,
        }
    }
}

impl LvlmConfig {
    /// The defaults overridden by `STOVSG_LVLM_URL`, `STOVSG_LVLM_MODEL`,
    /// `STOVSG_LVLM_TEMPERATURE`, `STOVSG_LVLM_TIMEOUT_S` and `STOVSG_LVLM_API_KEY` (or
    /// `OPENAI_API_KEY`).
    pub fn from_env() -> Result<Self, LvlmError> {
        let mut c = Self::default();
        if let Ok(v) = std::env::var("STOVSG_LVLM_URL") {
            c.base_url = v;
        }
        if let Ok(v) = std::env::var("STOVSG_LVLM_MODEL") {
            c.model = v;
        }
        if let Ok(v) = std::env::var("STOVSG_LVLM_TEMPERATURE") {
            c.temperature = v.parse().map_err(|_| {
                LvlmError::Config(format!("STOVSG_LVLM_TEMPERATURE `{v}` is not a number"))
            })?;
        }
        if let Ok(v) = std::env::var("STOVSG_LVLM_TIMEOUT_S") {
            let s: f64 = v.parse().map_err(|_| {
                LvlmError::Config(format!("STOVSG_LVLM_TIMEOUT_S `{v}` is not a number"))
            })?;
            c.timeout = Duration::from_secs_f64(s.max(0.001));
        }
        c.api_key = std::env::var("STOVSG_LVLM_API_KEY")
            .ok()
            .or_else(|| std::env::var("OPENAI_API_KEY").ok());
        Ok(c)
    }
}

/// Why the LVLM planner gave no plan.
#[derive(Debug, thiserror::Error)]
pub enum LvlmError {
    /// Bad configuration.
    #[error("LVLM configuration: {0}")]
    Config(String),
    /// The server kept failing (status and the start of its body).
    #[error("LVLM server answered {status} after {attempts} attempts: {body}")]
    Http {
        /// HTTP status.
        status: u16,
        /// Attempts made.
        attempts: u32,
        /// Start of the body.
        body: String,
    },
    /// No answer in time.
    #[error("LVLM server did not answer within {timeout:?} ({attempts} attempts)")]
    Timeout {
        /// The per-request timeout.
        timeout: Duration,
        /// Attempts made.
        attempts: u32,
    },
    /// Could not connect.
    #[error("cannot reach the LVLM server at {url} ({attempts} attempts): {message}")]
    Connection {
        /// The URL.
        url: String,
        /// Attempts made.
        attempts: u32,
        /// Why.
        message: String,
    },
    /// The server's answer is not a chat completion.
    #[error("LVLM server reply is not a chat completion: {0}")]
    Protocol(String),
    /// The model never produced a valid plan.
    #[error("no valid plan after {asks} replies; last problem: {last}")]
    InvalidPlan {
        /// Replies received.
        asks: u32,
        /// The last validation error.
        last: String,
    },
}

/// The system prompt: the action schema and the rules.
pub const SYSTEM_PROMPT: &str = r#"You control a UFACTORY xArm 6 with a parallel gripper on a tabletop, commanded by a remote operator over a delayed link.
You receive the operator's instruction, the time it was issued, and a task-oriented scene graph (JSON): tracked objects with track ids, classes, centroids and sizes in metres (world frame: x forward, y left, z up), their relations, motion history and latest state. The graph is aligned to what the operator was seeing when they spoke; act on each object's "latest" state.
Reply with JSON only, exactly of this form:
{"actions": [ACTION, ...], "grounding": [{"phrase": "...", "track": ID, "why": "..."}]}
where ACTION is one of
{"action": "pick", "target": TRACK_ID, "centroid": [x, y, z], "size": [sx, sy, sz]}
{"action": "place", "destination": {"kind": "object", "track": TRACK_ID, "centroid": [x, y, z], "size": [sx, sy, sz], "relation": "in" | "on" | "next_to"}}
{"action": "place", "destination": {"kind": "point", "point": [x, y, z]}}
Use only track ids from the scene graph and copy their centroids and sizes. Every place follows a pick."#;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Reply {
    actions: Vec<Action>,
    #[serde(default)]
    grounding: Vec<ReplyGrounding>,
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
    /// Settings.
    pub config: LvlmConfig,
    /// Workspace the plan must stay in.
    pub workspace: Workspace,
    client: reqwest::blocking::Client,
}

fn snippet(s: &str) -> String {
    s.chars().take(300).collect()
}

impl LvlmPlanner {
    /// A planner for a server.
    pub fn new(config: LvlmConfig) -> Result<Self, LvlmError> {
        let client = reqwest::blocking::Client::builder()
            .timeout(config.timeout)
            .build()
            .map_err(|e| LvlmError::Config(e.to_string()))?;
        Ok(Self {
            config,
            workspace: Workspace::default(),
            client,
        })
    }

    /// The request body for a conversation.
    pub fn request_body(&self, messages: &[serde_json::Value]) -> serde_json::Value {
        json!({
            "model": self.config.model,
            "temperature": self.config.temperature,
            "max_tokens": self.config.max_tokens,
            "response_format": {"type": "json_object"},
            "messages": messages,
        })
    }

    /// One chat completion, with retries; returns the assistant's text.
    fn complete(&self, messages: &[serde_json::Value]) -> Result<String, LvlmError> {
        let url = format!(
            "{}/chat/completions",
            self.config.base_url.trim_end_matches('/')
        );
        let body = self.request_body(messages);
        let mut attempt = 0;
        loop {
            attempt += 1;
            let mut req = self.client.post(&url).json(&body);
            if let Some(k) = &self.config.api_key {
                req = req.bearer_auth(k);
            }
            let retryable: LvlmError = match req.send() {
                Ok(resp) => {
                    let status = resp.status().as_u16();
                    let text = resp.text().unwrap_or_default();
                    if status == 200 {
                        let v: serde_json::Value = serde_json::from_str(&text)
                            .map_err(|e| LvlmError::Protocol(format!("{e}: {}", snippet(&text))))?;
                        return v["choices"][0]["message"]["content"]
                            .as_str()
                            .map(str::to_string)
                            .ok_or_else(|| {
                                LvlmError::Protocol(format!(
                                    "no choices[0].message.content in {}",
                                    snippet(&text)
                                ))
                            });
                    }
                    let err = LvlmError::Http {
                        status,
                        attempts: attempt,
                        body: snippet(&text),
                    };
                    if status != 429 && status < 500 {
                        return Err(err);
                    }
                    err
                }
                Err(e) if e.is_timeout() => LvlmError::Timeout {
                    timeout: self.config.timeout,
                    attempts: attempt,
                },
                Err(e) => LvlmError::Connection {
                    url: url.clone(),
                    attempts: attempt,
                    message: e.to_string(),
                },
            };
            if attempt > self.config.max_retries {
                return Err(retryable);
            }
            let wait = self.config.backoff * 2u32.saturating_pow(attempt - 1);
            tracing::warn!(attempt, ?wait, "LVLM request failed, retrying: {retryable}");
            std::thread::sleep(wait);
        }
    }

    /// Plans `instruction` (issued at `issued_at`) on `subgraph`, with optional PNG frames.
    pub fn plan(
        &self,
        subgraph: &Subgraph,
        instruction: &str,
        issued_at: f64,
        frames_png: &[Vec<u8>],
    ) -> Result<Plan, LvlmError> {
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
        for ask in 1..=self.config.max_reasks + 1 {
            let reply = self.complete(&messages)?;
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
            asks: self.config.max_reasks + 1,
            last,
        })
    }

    /// Parses and validates one reply.
    fn check(&self, reply: &str, instruction: &str, known: &[TrackId]) -> Result<Plan, String> {
        // Tolerate a fenced code block around the JSON, nothing else.
        let t = reply.trim();
        let t = t
            .strip_prefix("```json")
            .or_else(|| t.strip_prefix("```"))
            .map(|s| s.trim_end().trim_end_matches("```"))
            .unwrap_or(t);
        let r: Reply =
            serde_json::from_str(t).map_err(|e| format!("not a valid plan JSON: {e}"))?;
        let plan = Plan {
            schema: SCHEMA.into(),
            planner: format!("lvlm:{}", self.config.model),
            instruction: instruction.into(),
            actions: r.actions,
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
        Ok(plan)
    }
}
