//! The OpenAI-compatible chat-completions client shared by the LVLM planner and the
//! detection–description detector: plain HTTP with `reqwest`, a timeout on every request, retries
//! with exponential backoff on 429, 5xx, timeouts and connection errors, and typed errors.
//! Optional request fields a server refuses are left out ([`OPTIONAL_FIELDS`]), and replies are
//! read as the servers in use write them ([`reply_content`], [`reply_json`]).

use std::sync::Mutex;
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
    /// The optional request fields this server refused, left out of its later requests.
    refused: Mutex<Vec<&'static str>>,
}

/// Request fields a server may refuse, each left out once it does (the prompts ask for JSON and
/// replies are checked anyway): JSON mode (LM Studio accepts only `json_schema` there), the
/// temperature (reasoning models take only their default), and the reply's length, asked for as
/// `max_tokens` and then, where that is refused, as `max_completion_tokens` (OpenAI's newer
/// models).
pub const OPTIONAL_FIELDS: [&str; 4] = [
    "response_format",
    "temperature",
    "max_tokens",
    "max_completion_tokens",
];

/// The assistant's text of a chat-completion response body: `choices[0].message.content`, a
/// string or, as some servers send it, an array of parts whose `text` parts are joined.
pub fn reply_content(body: &str) -> Result<String, LvlmError> {
    let v: serde_json::Value = serde_json::from_str(body)
        .map_err(|e| LvlmError::Protocol(format!("{e}: {}", snippet(body))))?;
    let missing = |what: &str| {
        LvlmError::Protocol(format!(
            "{what} in choices[0].message.content of {}",
            snippet(body)
        ))
    };
    match &v["choices"][0]["message"]["content"] {
        serde_json::Value::String(s) => Ok(s.clone()),
        serde_json::Value::Array(parts) => {
            let texts: Vec<&str> = parts
                .iter()
                .filter(|p| matches!(p["type"].as_str(), Some("text" | "output_text")))
                .filter_map(|p| p["text"].as_str())
                .collect();
            if texts.is_empty() {
                Err(missing("no text part"))
            } else {
                Ok(texts.concat())
            }
        }
        _ => Err(missing("no text")),
    }
}

/// The JSON of a reply: a reasoning model's leading `<think>…</think>` block dropped (the
/// opening tag may be missing where the chat template put it in the prompt), then one fenced
/// code block around the rest (```` ```json ````, ```` ```JSON ```` or a bare ```` ``` ````)
/// unwrapped. Other text is left as it is, so it fails to parse and the model is asked again.
pub fn reply_json(reply: &str) -> &str {
    let mut t = reply.trim();
    if !t.starts_with(['{', '[', '`'])
        && let Some(end) = t.find("</think>")
    {
        t = t[end + "</think>".len()..].trim();
    }
    let Some(rest) = t.strip_prefix("```") else {
        return t;
    };
    let tag = rest.len()
        - rest
            .trim_start_matches(|c: char| c.is_ascii_alphanumeric())
            .len();
    if tag > 0 && !rest[..tag].eq_ignore_ascii_case("json") {
        return t;
    }
    let body = rest[tag..].trim_end();
    body.strip_suffix("```").unwrap_or(body).trim()
}

/// What an error reply says, without any copy of the request it may echo: OpenAI's
/// `error.message` and `error.param`, a plain `error` or `message` string, FastAPI's `detail`
/// (its `msg` and `loc`); the whole text where it is not JSON.
pub fn error_text(body: &str) -> String {
    let Ok(v) = serde_json::from_str::<serde_json::Value>(body) else {
        return body.to_string();
    };
    let mut said: Vec<&str> = Vec::new();
    for x in [
        &v["error"],
        &v["error"]["message"],
        &v["error"]["param"],
        &v["message"],
        &v["detail"],
    ] {
        said.extend(x.as_str());
    }
    for d in v["detail"].as_array().into_iter().flatten() {
        said.extend(d["msg"].as_str());
        said.extend(
            d["loc"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(|l| l.as_str()),
        );
    }
    said.join("\n")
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
        Ok(Self {
            config,
            client,
            refused: Mutex::new(Vec::new()),
        })
    }

    /// The optional fields this client has stopped sending, in the order they were refused.
    pub fn refused_fields(&self) -> Vec<&'static str> {
        self.refused.lock().map(|r| r.clone()).unwrap_or_default()
    }

    /// The request body for a conversation, without the [`OPTIONAL_FIELDS`] the server refused.
    pub fn request_body(&self, messages: &[serde_json::Value]) -> serde_json::Value {
        let refused = self.refused_fields();
        let sends = |field: &str| !refused.contains(&field);
        let mut body = json!({"model": self.config.model, "messages": messages});
        if sends("response_format") {
            body["response_format"] = json!({"type": "json_object"});
        }
        if sends("temperature") {
            body["temperature"] = json!(self.config.temperature);
        }
        // The reply's length as `max_tokens`, or where that was refused as `max_completion_tokens`.
        let length = if sends("max_tokens") {
            Some("max_tokens")
        } else {
            sends("max_completion_tokens").then_some("max_completion_tokens")
        };
        if let Some(field) = length {
            body[field] = json!(self.config.max_tokens);
        }
        body
    }

    /// The optional field of `body` that the error reply `text` names, now refused for good.
    fn refuse_field(&self, body: &serde_json::Value, text: &str) -> Option<&'static str> {
        let said = error_text(text);
        let field = OPTIONAL_FIELDS
            .into_iter()
            .find(|f| body.get(*f).is_some() && said.contains(*f))?;
        self.refused.lock().ok()?.push(field);
        Some(field)
    }

    /// One chat completion, with retries; returns the assistant's text.
    pub fn complete(&self, messages: &[serde_json::Value]) -> Result<String, LvlmError> {
        let url = format!(
            "{}/chat/completions",
            self.config.base_url.trim_end_matches('/')
        );
        let mut body = self.request_body(messages);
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
                    // A field the server does not take: the same request again without it,
                    // not counted as a retry (each field at most once, so this ends).
                    if matches!(status, 400 | 422)
                        && let Some(field) = self.refuse_field(&body, &text)
                    {
                        tracing::warn!(
                            status,
                            "the server refused `{field}`; asking without it: {}",
                            snippet(&text)
                        );
                        body = self.request_body(messages);
                        attempt -= 1;
                        continue;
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

#[cfg(test)]
mod tests {
    use super::*;

    fn body(content: serde_json::Value) -> String {
        json!({"choices": [{"message": {"role": "assistant", "content": content}}]}).to_string()
    }

    #[test]
    fn content_is_a_string_or_the_text_parts_joined() {
        assert_eq!(
            reply_content(&body(json!("{\"a\": 1}"))).unwrap(),
            "{\"a\": 1}"
        );
        let parts = json!([
            {"type": "text", "text": "{\"a\": "},
            {"type": "image_url", "image_url": {"url": "data:,"}},
            {"type": "output_text", "text": "1}"}
        ]);
        assert_eq!(reply_content(&body(parts)).unwrap(), "{\"a\": 1}");
        for bad in [
            json!(null),
            json!(3),
            json!([]),
            json!([{"type": "image_url"}]),
        ] {
            let e = reply_content(&body(bad.clone())).unwrap_err().to_string();
            assert!(e.contains("choices[0].message.content"), "{bad}: {e}");
        }
        assert!(reply_content("{\"choices\": []}").is_err());
        assert!(reply_content("not json").is_err());
    }

    #[test]
    fn refused_fields_are_left_out_and_echoed_requests_do_not_count() {
        let c = ChatClient::new(LvlmConfig::default()).unwrap();
        let msgs = [json!({"role": "user", "content": "x"})];
        let first = c.request_body(&msgs);
        for f in ["response_format", "temperature", "max_tokens"] {
            assert!(first.get(f).is_some(), "{f}: {first}");
        }
        assert!(first.get("max_completion_tokens").is_none());
        // FastAPI's 422 echoes the request in `input`: not a refusal of any field there.
        let echo = json!({"detail": [{"type": "missing", "loc": ["body", "messages", 0, "role"],
            "msg": "Field required", "input": first}]})
        .to_string();
        assert_eq!(c.refuse_field(&first, &echo), None);
        // OpenAI's answer for its newer models: the length is asked for under the other name.
        let openai = json!({"error": {"message": "Unsupported parameter: 'max_tokens' is not supported with this model. Use 'max_completion_tokens' instead.", "param": "max_tokens", "type": "invalid_request_error"}}).to_string();
        assert_eq!(c.refuse_field(&first, &openai), Some("max_tokens"));
        let second = c.request_body(&msgs);
        assert!(second.get("max_tokens").is_none());
        assert_eq!(second["max_completion_tokens"], 1024);
        let lm_studio = r#"{"error": "'response_format.type' must be 'json_schema' or 'text'"}"#;
        assert_eq!(c.refuse_field(&second, lm_studio), Some("response_format"));
        assert_eq!(
            c.refuse_field(&second, "temperature: unsupported value"),
            Some("temperature")
        );
        let third = c.request_body(&msgs);
        assert_eq!(third.as_object().unwrap().len(), 3, "{third}");
        assert_eq!(
            c.refuse_field(&third, "'max_completion_tokens' too large"),
            Some("max_completion_tokens")
        );
        let last = c.request_body(&msgs);
        assert_eq!(
            last.as_object().unwrap().keys().collect::<Vec<_>>(),
            ["messages", "model"]
        );
        // Nothing left to leave out: the error is the server's.
        assert_eq!(c.refuse_field(&last, &openai), None);
        assert_eq!(
            c.refused_fields(),
            [
                "max_tokens",
                "response_format",
                "temperature",
                "max_completion_tokens"
            ]
        );
    }

    #[test]
    fn thoughts_and_one_fence_around_the_json_are_dropped_nothing_else() {
        let j = "{\"actions\": []}";
        for reply in [
            j.to_string(),
            format!("  {j}\n"),
            format!("```json\n{j}\n```"),
            format!("```JSON\n{j}\n```\n"),
            format!("```\n{j}\n```"),
            format!("```json{j}```"),
            format!("<think>\nThe orange is track 2.\n</think>\n\n{j}"),
            format!("The orange is track 2 {{maybe}}.\n</think>\n```json\n{j}\n```"),
        ] {
            assert_eq!(reply_json(&reply), j, "{reply:?}");
        }
        // Prose and other fences stay, so the reply fails to parse and is asked again.
        for reply in [
            format!("Here is the plan: {j}"),
            format!("```python\n{j}\n```"),
            format!("<think>unfinished {j}"),
        ] {
            assert_ne!(reply_json(&reply), j, "{reply:?}");
            assert!(serde_json::from_str::<serde_json::Value>(reply_json(&reply)).is_err());
        }
        // A string holding the closing tag inside the JSON is left alone.
        let inner = "{\"detail\": \"</think>\"}";
        assert_eq!(reply_json(inner), inner);
    }
}
