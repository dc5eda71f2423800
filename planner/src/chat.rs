//! The OpenAI-compatible chat-completions client shared by the LVLM planner and the
//! detection–description detector: plain HTTP with `reqwest`, a timeout on every request, retries
//! with exponential backoff on 429, 5xx, timeouts and connection errors, and typed errors.

use std::time::Duration;

use serde_json::json;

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

/// A chat-completions client for one server and model.
pub struct ChatClient {
    /// Settings.
    pub config: LvlmConfig,
    client: reqwest::blocking::Client,
}

/// The assistant's text of a chat-completion response body: `choices[0].message.content`.
pub fn reply_content(body: &str) -> Result<String, LvlmError> {
    let v: serde_json::Value = serde_json::from_str(body)
        .map_err(|e| LvlmError::Protocol(format!("{e}: {}", snippet(body))))?;
    v["choices"][0]["message"]["content"]
        .as_str()
        .map(str::to_string)
        .ok_or_else(|| {
            LvlmError::Protocol(format!(
                "no choices[0].message.content in {}",
                snippet(body)
            ))
        })
}

/// A reply with one fenced code block around it (```json … ``` or ``` … ```) unwrapped; other
/// text is left as it is.
pub fn strip_code_fence(reply: &str) -> &str {
    let t = reply.trim();
    t.strip_prefix("```json")
        .or_else(|| t.strip_prefix("```"))
        .map(|s| s.trim_end().trim_end_matches("```"))
        .unwrap_or(t)
}

/// The first 300 characters of a reply, for error messages.
pub fn snippet(s: &str) -> String {
    s.chars().take(300).collect()
}

impl ChatClient {
    /// A client for the server of `config`.
    pub fn new(config: LvlmConfig) -> Result<Self, LvlmError> {
        let client = reqwest::blocking::Client::builder()
            .timeout(config.timeout)
            .build()
            .map_err(|e| LvlmError::Config(e.to_string()))?;
        Ok(Self { config, client })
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
    pub fn complete(&self, messages: &[serde_json::Value]) -> Result<String, LvlmError> {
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
                        return reply_content(&text);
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
}
