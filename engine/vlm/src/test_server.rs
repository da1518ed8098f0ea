//! A small OpenAI-compatible HTTP server on 127.0.0.1 that answers from any
//! [`VlmProvider`] — typically the simulator's oracle — so that the whole HTTP path
//! (request shape, images, schema, usage) runs end to end without a network. The client
//! sends the structured question in the `X-Bumble-Query` header (base64 of its JSON; set
//! `send_query_header: true` for the provider in `bumble.yaml`).

use axum::Router;
use axum::body::Bytes;
use axum::extract::State;
use axum::http::{HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::post;
use base64::Engine as _;
use bumble_core::vlm::{
    ImageMime, ImagePart, Message, Part, Query, Role, VlmError, VlmProvider, VlmRequest,
};
use serde_json::{Value, json};
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use tokio::task::JoinHandle;

struct ServerState {
    answer: Arc<dyn VlmProvider>,
    counter: AtomicU64,
}

/// Serves `POST /v1/chat/completions` (and `/chat/completions`) on `127.0.0.1:<free port>`,
/// answering each request with `answer.complete`. Returns the address and the server task
/// (abort it to stop the server).
pub async fn serve_openai_compatible(answer: Arc<dyn VlmProvider>) -> (SocketAddr, JoinHandle<()>) {
    let state = Arc::new(ServerState {
        answer,
        counter: AtomicU64::new(0),
    });
    let app = Router::new()
        .route("/v1/chat/completions", post(chat))
        .route("/chat/completions", post(chat))
        .with_state(state);
    // Binding the loopback interface cannot fail for lack of a free port in practice; if it
    // does, there is nothing a test could do but stop.
    #[allow(clippy::expect_used)]
    let listener = tokio::net::TcpListener::bind(("127.0.0.1", 0))
        .await
        .expect("bind 127.0.0.1:0");
    #[allow(clippy::expect_used)]
    let addr = listener.local_addr().expect("local address");
    let task = tokio::spawn(async move {
        if let Err(e) = axum::serve(listener, app).await {
            tracing::warn!("test server stopped: {e}");
        }
    });
    (addr, task)
}

fn error(status: StatusCode, message: impl Into<String>, kind: &str) -> Response {
    let body = json!({"error": {"message": message.into(), "type": kind, "code": Value::Null}});
    (status, axum::Json(body)).into_response()
}

fn decode_query(headers: &HeaderMap) -> Result<Query, String> {
    let Some(value) = headers.get("x-bumble-query") else {
        return Ok(Query::Other);
    };
    let text = value
        .to_str()
        .map_err(|e| format!("X-Bumble-Query is not ASCII: {e}"))?;
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(text.trim())
        .map_err(|e| format!("X-Bumble-Query is not base64: {e}"))?;
    serde_json::from_slice(&bytes).map_err(|e| format!("X-Bumble-Query is not a Query: {e}"))
}

fn image_from_data_url(url: &str) -> Result<ImagePart, String> {
    let rest = url
        .strip_prefix("data:")
        .ok_or("image_url is not a data: URL")?;
    let (_mime, data) = rest
        .split_once(";base64,")
        .ok_or("image_url is not base64")?;
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(data)
        .map_err(|e| format!("image is not base64: {e}"))?;
    let mime = ImageMime::sniff(&bytes).ok_or("image is neither PNG nor JPEG")?;
    let (width_px, height_px) = image::ImageReader::new(std::io::Cursor::new(&bytes))
        .with_guessed_format()
        .map_err(|e| e.to_string())?
        .into_dimensions()
        .map_err(|e| format!("cannot read the image: {e}"))?;
    Ok(ImagePart {
        mime,
        data: Arc::new(bytes),
        width_px,
        height_px,
        trace_path: None,
    })
}

fn messages(body: &Value) -> Result<Vec<Message>, String> {
    let list = body
        .get("messages")
        .and_then(Value::as_array)
        .ok_or("`messages` is missing")?;
    list.iter()
        .map(|m| {
            let role = match m.get("role").and_then(Value::as_str) {
                Some("system") | Some("developer") => Role::System,
                Some("user") => Role::User,
                Some("assistant") => Role::Assistant,
                other => return Err(format!("unknown role {other:?}")),
            };
            let parts = match m.get("content") {
                Some(Value::String(s)) => vec![Part::Text { text: s.clone() }],
                Some(Value::Array(items)) => items
                    .iter()
                    .map(|p| match p.get("type").and_then(Value::as_str) {
                        Some("text") => Ok(Part::Text {
                            text: p.get("text").and_then(Value::as_str).unwrap_or("").into(),
                        }),
                        Some("image_url") => {
                            let url = p
                                .pointer("/image_url/url")
                                .and_then(Value::as_str)
                                .unwrap_or("");
                            image_from_data_url(url).map(Part::Image)
                        }
                        other => Err(format!("unknown content part {other:?}")),
                    })
                    .collect::<Result<_, _>>()?,
                _ => Vec::new(),
            };
            Ok(Message { role, parts })
        })
        .collect()
}

async fn chat(State(state): State<Arc<ServerState>>, headers: HeaderMap, body: Bytes) -> Response {
    let body: Value = match serde_json::from_slice(&body) {
        Ok(v) => v,
        Err(e) => {
            return error(
                StatusCode::BAD_REQUEST,
                format!("body is not JSON: {e}"),
                "invalid_request_error",
            );
        }
    };
    let query = match decode_query(&headers) {
        Ok(q) => q,
        Err(e) => return error(StatusCode::BAD_REQUEST, e, "invalid_request_error"),
    };
    let messages = match messages(&body) {
        Ok(m) => m,
        Err(e) => return error(StatusCode::BAD_REQUEST, e, "invalid_request_error"),
    };
    let schema_spec = body.pointer("/response_format/json_schema");
    let request = VlmRequest {
        messages,
        schema: schema_spec
            .and_then(|s| s.get("schema"))
            .cloned()
            .unwrap_or(Value::Null),
        schema_name: schema_spec
            .and_then(|s| s.get("name"))
            .and_then(Value::as_str)
            .unwrap_or("answer")
            .to_string(),
        temperature: body
            .get("temperature")
            .and_then(Value::as_f64)
            .unwrap_or(0.0),
        max_tokens: body
            .get("max_completion_tokens")
            .or_else(|| body.get("max_tokens"))
            .and_then(Value::as_u64)
            .map_or(1024, |v| v.min(u64::from(u32::MAX)) as u32),
        seed: body.get("seed").and_then(Value::as_u64),
        query,
    };
    let model = body
        .get("model")
        .and_then(Value::as_str)
        .unwrap_or("test-server")
        .to_string();
    match state.answer.complete(&request).await {
        Ok(answer) => {
            let n = state.counter.fetch_add(1, Ordering::Relaxed) + 1;
            let content = match (&answer.json, answer.text.trim().is_empty()) {
                (Some(json), true) => json.to_string(),
                _ => answer.text.clone(),
            };
            let (input, output) = (answer.usage.input_tokens, answer.usage.output_tokens);
            let created = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs());
            axum::Json(json!({
                "id": format!("chatcmpl-bumble-{n}"),
                "object": "chat.completion",
                "created": created,
                "model": model,
                "choices": [{
                    "index": 0,
                    "message": {"role": "assistant", "content": content, "refusal": Value::Null},
                    "logprobs": Value::Null,
                    "finish_reason": "stop"
                }],
                "usage": {"prompt_tokens": input, "completion_tokens": output, "total_tokens": input + output}
            }))
            .into_response()
        }
        // Transient failures stay transient (the client retries); the rest are final.
        Err(e @ VlmError::Exhausted { .. }) | Err(e @ VlmError::Cancelled) => error(
            StatusCode::SERVICE_UNAVAILABLE,
            e.to_string(),
            "server_error",
        ),
        Err(e) => error(
            StatusCode::UNPROCESSABLE_ENTITY,
            e.to_string(),
            "bumble_error",
        ),
    }
}
