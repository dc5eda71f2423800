//! `stovsg serve-planner`: an OpenAI-compatible chat-completions server on loopback that answers
//! with the `subgraph` planner, so that `--planner lvlm` runs its whole HTTP path (prompt, image
//! parts, reply parsing, validation, re-asks, timeouts) against a deterministic model in CI.
//!
//! Served with `tiny_http` (small, blocking, HTTP/1.1 keep-alive; an async stack would buy
//! nothing for a loopback stand-in): `POST /v1/chat/completions`, `GET /v1/models` and
//! `GET /health`. A request it cannot read gets 400 with the reason; an instruction the planner
//! cannot plan gets 422 with the planner's error.

use std::sync::Arc;

use crate::SubgraphPlanner;

/// The model name the server reports.
pub const MODEL: &str = "stovsg-subgraph";

/// Why the server could not start.
#[derive(Debug, thiserror::Error)]
#[error("cannot serve on {addr}: {message}")]
pub struct ServeError {
    /// The address asked for.
    pub addr: String,
    /// Why.
    pub message: String,
}

/// A running server.
pub struct PlannerServer {
    server: Arc<tiny_http::Server>,
    /// The base URL to give `--lvlm-url`, e.g. `http://127.0.0.1:8765/v1`.
    pub base_url: String,
    workers: Vec<std::thread::JoinHandle<()>>,
}

impl PlannerServer {
    /// Binds `addr` (`host:port`; port 0 picks a free one) and answers with `planner` on
    /// `threads` worker threads.
    pub fn start(addr: &str, planner: SubgraphPlanner, threads: usize) -> Result<Self, ServeError> {
        let server = tiny_http::Server::http(addr).map_err(|e| ServeError {
            addr: addr.into(),
            message: e.to_string(),
        })?;
        let base_url = match server.server_addr().to_ip() {
            Some(a) => format!("http://{a}/v1"),
            None => {
                return Err(ServeError {
                    addr: addr.into(),
                    message: "not an IP address".into(),
                });
            }
        };
        let server = Arc::new(server);
        let planner = Arc::new(planner);
        let workers = (0..threads.max(1))
            .map(|_| {
                let (server, planner) = (server.clone(), planner.clone());
                std::thread::spawn(move || {
                    for request in server.incoming_requests() {
                        answer(request, &planner);
                    }
                })
            })
            .collect();
        Ok(Self {
            server,
            base_url,
            workers,
        })
    }

    /// Serves until the process ends.
    pub fn wait(mut self) {
        for w in std::mem::take(&mut self.workers) {
            let _ = w.join();
        }
    }
}

impl Drop for PlannerServer {
    fn drop(&mut self) {
        self.server.unblock();
    }
}

fn json_response(status: u16, body: String) -> tiny_http::Response<std::io::Cursor<Vec<u8>>> {
    let header =
        tiny_http::Header::from_bytes("Content-Type", "application/json").expect("a valid header");
    tiny_http::Response::from_string(body)
        .with_status_code(status)
        .with_header(header)
}

fn error_body(message: &str) -> String {
    serde_json::json!({"error": {"message": message, "type": "invalid_request_error"}}).to_string()
}

/// Answers one request.
fn answer(mut request: tiny_http::Request, planner: &SubgraphPlanner) {
    let method = request.method().clone();
    let url = request.url().to_string();
    let response = match (method, url.trim_end_matches('/')) {
        (tiny_http::Method::Get, "/health") => json_response(200, "{\"status\":\"ok\"}".into()),
        (tiny_http::Method::Get, "/v1/models") => json_response(
            200,
            serde_json::json!({"object": "list", "data": [{"id": MODEL, "object": "model", "owned_by": "stovsg"}]})
                .to_string(),
        ),
        (tiny_http::Method::Post, "/v1/chat/completions") => {
            let mut body = String::new();
            match std::io::Read::read_to_string(request.as_reader(), &mut body) {
                Err(e) => json_response(400, error_body(&format!("cannot read the body: {e}"))),
                Ok(_) => match serde_json::from_str::<serde_json::Value>(&body) {
                    Err(e) => json_response(400, error_body(&format!("the body is not JSON: {e}"))),
                    Ok(req) => match planner.answer_chat(&req) {
                        Ok(content) => json_response(200, completion(&req, &content)),
                        Err(e) => json_response(422, error_body(&e)),
                    },
                },
            }
        }
        (m, u) => json_response(404, error_body(&format!("no route {m} {u}"))),
    };
    if let Err(e) = request.respond(response) {
        tracing::warn!("serve-planner: cannot answer {url}: {e}");
    }
}

/// A chat completion carrying `content`.
fn completion(req: &serde_json::Value, content: &str) -> String {
    serde_json::json!({
        "id": "chatcmpl-stovsg",
        "object": "chat.completion",
        "created": 0,
        "model": req["model"].as_str().unwrap_or(MODEL),
        "choices": [{
            "index": 0,
            "message": {"role": "assistant", "content": content},
            "finish_reason": "stop",
        }],
    })
    .to_string()
}
