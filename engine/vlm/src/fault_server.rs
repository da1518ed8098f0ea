//! A fault-injecting HTTP/1.1 server on 127.0.0.1 for tests (cargo feature `test-server`):
//! request *n* gets the *n*-th scripted [`Fault`] — an HTTP status with headers and body, a
//! malformed 200, a hang past the client's timeout, a connection closed mid-body or before
//! any answer — and requests past the script (or scripted [`Fault::Pass`]) are forwarded to
//! an upstream server (typically [`crate::test_server::serve_openai_compatible`] answering
//! from the oracle), optionally with a text planted in the answer. Every request body is
//! recorded, so tests can assert retries, re-asks and what was sent.

use serde_json::Value;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::io::{AsyncReadExt as _, AsyncWriteExt as _};
use tokio::net::{TcpListener, TcpStream};
use tokio::task::JoinHandle;

/// What the server does with one request.
#[derive(Debug, Clone)]
pub enum Fault {
    /// Answer with this status, extra headers and body.
    Status {
        /// HTTP status.
        status: u16,
        /// Extra headers (`Retry-After`, …).
        headers: Vec<(String, String)>,
        /// Body.
        body: String,
    },
    /// Sleep this long, then close without answering (a hang past the timeout).
    Hang {
        /// Seconds.
        secs: f64,
    },
    /// Send the headers of a 200 with a long `Content-Length`, part of the body, then close.
    CloseMidBody,
    /// Close the connection without answering.
    Close,
    /// Forward to the upstream server.
    Pass,
    /// Forward to the upstream server and append this text to the answer's `reasoning` (or,
    /// without one, to the answer text): a server that echoes something into a normal answer.
    PassWithPlanted(String),
}

impl Fault {
    /// A status with a JSON or text body and no extra headers.
    pub fn status(status: u16, body: impl Into<String>) -> Fault {
        Fault::Status {
            status,
            headers: Vec::new(),
            body: body.into(),
        }
    }

    /// A 200 with this body.
    pub fn ok_body(body: impl Into<String>) -> Fault {
        Fault::status(200, body)
    }
}

/// What the server saw.
#[derive(Debug, Default)]
pub struct FaultLog {
    bodies: Mutex<Vec<String>>,
}

impl FaultLog {
    /// The request bodies received, in order.
    pub fn bodies(&self) -> Vec<String> {
        self.bodies.lock().map(|b| b.clone()).unwrap_or_default()
    }

    /// How many requests arrived.
    pub fn count(&self) -> usize {
        self.bodies.lock().map(|b| b.len()).unwrap_or(0)
    }
}

struct State {
    script: Vec<Fault>,
    upstream: Option<SocketAddr>,
    log: Arc<FaultLog>,
    client: reqwest::Client,
}

/// Serves on `127.0.0.1:<free port>`; request *n* (from 0) gets `script[n]`, later ones
/// [`Fault::Pass`]. Returns the address, the log and the server task.
pub async fn serve_faults(
    script: Vec<Fault>,
    upstream: Option<SocketAddr>,
) -> (SocketAddr, Arc<FaultLog>, JoinHandle<()>) {
    #[allow(clippy::expect_used)]
    let listener = TcpListener::bind(("127.0.0.1", 0))
        .await
        .expect("bind 127.0.0.1:0");
    #[allow(clippy::expect_used)]
    let addr = listener.local_addr().expect("local address");
    let log = Arc::new(FaultLog::default());
    let state = Arc::new(State {
        script,
        upstream,
        log: log.clone(),
        client: reqwest::Client::builder()
            .no_proxy()
            .build()
            .unwrap_or_default(),
    });
    let task = tokio::spawn(async move {
        while let Ok((stream, _)) = listener.accept().await {
            let state = state.clone();
            tokio::spawn(async move {
                let _ = handle(stream, state).await;
            });
        }
    });
    (addr, log, task)
}

/// Reads one request: its head lines and body.
async fn read_request(stream: &mut TcpStream) -> std::io::Result<(Vec<(String, String)>, Vec<u8>)> {
    let mut buf = Vec::new();
    let mut chunk = [0u8; 8192];
    let head_end = loop {
        if let Some(i) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            break i + 4;
        }
        let n = stream.read(&mut chunk).await?;
        if n == 0 {
            return Err(std::io::ErrorKind::UnexpectedEof.into());
        }
        buf.extend_from_slice(&chunk[..n]);
    };
    let head = String::from_utf8_lossy(&buf[..head_end]).to_string();
    let headers: Vec<(String, String)> = head
        .lines()
        .skip(1)
        .filter_map(|l| l.split_once(':'))
        .map(|(k, v)| (k.trim().to_ascii_lowercase(), v.trim().to_string()))
        .collect();
    let length: usize = headers
        .iter()
        .find(|(k, _)| k == "content-length")
        .and_then(|(_, v)| v.parse().ok())
        .unwrap_or(0);
    let mut body = buf[head_end..].to_vec();
    while body.len() < length {
        let n = stream.read(&mut chunk).await?;
        if n == 0 {
            break;
        }
        body.extend_from_slice(&chunk[..n]);
    }
    Ok((headers, body))
}

fn reason(status: u16) -> &'static str {
    match status {
        200 => "OK",
        400 => "Bad Request",
        401 => "Unauthorized",
        404 => "Not Found",
        408 => "Request Timeout",
        429 => "Too Many Requests",
        500 => "Internal Server Error",
        502 => "Bad Gateway",
        503 => "Service Unavailable",
        529 => "Overloaded",
        _ => "Status",
    }
}

async fn respond(
    stream: &mut TcpStream,
    status: u16,
    headers: &[(String, String)],
    body: &[u8],
) -> std::io::Result<()> {
    let mut head = format!(
        "HTTP/1.1 {status} {}\r\ncontent-type: application/json\r\ncontent-length: {}\r\nconnection: close\r\n",
        reason(status),
        body.len()
    );
    for (k, v) in headers {
        head.push_str(&format!("{k}: {v}\r\n"));
    }
    head.push_str("\r\n");
    stream.write_all(head.as_bytes()).await?;
    stream.write_all(body).await?;
    stream.flush().await
}

async fn handle(mut stream: TcpStream, state: Arc<State>) -> std::io::Result<()> {
    let (headers, body) = read_request(&mut stream).await?;
    let n = {
        let mut bodies = state
            .log
            .bodies
            .lock()
            .map_err(|_| std::io::Error::other("log poisoned"))?;
        bodies.push(String::from_utf8_lossy(&body).into_owned());
        bodies.len() - 1
    };
    let fault = state.script.get(n).cloned().unwrap_or(Fault::Pass);
    match fault {
        Fault::Status {
            status,
            headers: extra,
            body,
        } => respond(&mut stream, status, &extra, body.as_bytes()).await,
        Fault::Hang { secs } => {
            tokio::time::sleep(Duration::from_secs_f64(secs)).await;
            Ok(())
        }
        Fault::CloseMidBody => {
            let head = "HTTP/1.1 200 OK\r\ncontent-type: application/json\r\ncontent-length: 4000\r\nconnection: close\r\n\r\n{\"id\":\"x\",\"choices\":[{\"mess";
            stream.write_all(head.as_bytes()).await?;
            stream.flush().await?;
            Ok(())
        }
        Fault::Close => Ok(()),
        Fault::Pass | Fault::PassWithPlanted(_) => {
            let Some(up) = state.upstream else {
                return respond(
                    &mut stream,
                    502,
                    &[],
                    br#"{"error":{"message":"no upstream"}}"#,
                )
                .await;
            };
            let mut req = state
                .client
                .post(format!("http://{up}/v1/chat/completions"))
                .body(body);
            for (k, v) in &headers {
                if k == "authorization" || k == "x-bumble-query" || k == "content-type" {
                    req = req.header(k.as_str(), v.as_str());
                }
            }
            let (status, mut text) = match req.send().await {
                Ok(r) => (r.status().as_u16(), r.text().await.unwrap_or_default()),
                Err(e) => (
                    502,
                    format!("{{\"error\":{{\"message\":\"upstream: {e}\"}}}}"),
                ),
            };
            if let (Fault::PassWithPlanted(planted), 200) = (&state.script_at(n), status) {
                text = plant(&text, planted);
            }
            respond(&mut stream, status, &[], text.as_bytes()).await
        }
    }
}

impl State {
    fn script_at(&self, n: usize) -> Fault {
        self.script.get(n).cloned().unwrap_or(Fault::Pass)
    }
}

/// Appends `planted` to the answer's reasoning (or its text) inside an OpenAI response body.
fn plant(body: &str, planted: &str) -> String {
    let Ok(mut v) = serde_json::from_str::<Value>(body) else {
        return body.to_string();
    };
    let Some(content) = v
        .pointer("/choices/0/message/content")
        .and_then(Value::as_str)
        .map(str::to_string)
    else {
        return body.to_string();
    };
    let new_content = match serde_json::from_str::<Value>(&content) {
        Ok(mut answer) if answer.get("reasoning").is_some_and(Value::is_string) => {
            let r = answer["reasoning"].as_str().unwrap_or("").to_string();
            answer["reasoning"] = Value::String(format!("{r} {planted}"));
            answer.to_string()
        }
        _ => format!("{content} {planted}"),
    };
    if let Some(slot) = v.pointer_mut("/choices/0/message/content") {
        *slot = Value::String(new_content);
    }
    v.to_string()
}
