//! A local OpenAI-compatible chat-completions server with scripted replies, for the LVLM planner
//! and detector tests.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpListener;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// One scripted reply: HTTP status, assistant content (or raw body), delay.
pub struct Scripted {
    /// HTTP status.
    pub status: u16,
    /// Assistant content on 200, else the raw body.
    pub content: String,
    /// Delay before answering (ms).
    pub delay_ms: u64,
}

/// A 200 reply with `content`, at once.
pub fn ok(content: &str) -> Scripted {
    Scripted {
        status: 200,
        content: content.into(),
        delay_ms: 0,
    }
}

/// Serves the replies in order, one connection each; returns the base URL and the request bodies.
pub fn server(replies: Vec<Scripted>) -> (String, Arc<Mutex<Vec<String>>>) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let url = format!("http://{}/v1", listener.local_addr().unwrap());
    let seen = Arc::new(Mutex::new(Vec::new()));
    let log = seen.clone();
    std::thread::spawn(move || {
        for r in replies {
            let Ok((mut stream, _)) = listener.accept() else {
                return;
            };
            let mut reader = BufReader::new(stream.try_clone().unwrap());
            let mut len = 0usize;
            loop {
                let mut line = String::new();
                if reader.read_line(&mut line).unwrap_or(0) == 0 || line == "\r\n" {
                    break;
                }
                if let Some(v) = line.to_ascii_lowercase().strip_prefix("content-length:") {
                    len = v.trim().parse().unwrap_or(0);
                }
            }
            let mut body = vec![0; len];
            let _ = reader.read_exact(&mut body);
            log.lock()
                .unwrap()
                .push(String::from_utf8_lossy(&body).into_owned());
            std::thread::sleep(Duration::from_millis(r.delay_ms));
            let payload = if r.status == 200 {
                serde_json::json!({"choices": [{"message": {"role": "assistant", "content": r.content}}]}).to_string()
            } else {
                r.content.clone()
            };
            let _ = write!(
                stream,
                "HTTP/1.1 {} X\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{}",
                r.status,
                payload.len(),
                payload
            );
        }
    });
    (url, seen)
}
