//! A small HTTP server on 127.0.0.1 that speaks every registered provider dialect (OpenAI
//! Chat Completions, Anthropic Messages, Gemini generateContent: each dialect's
//! `serving::ServerSide`, in its file of `providers/`) and answers from any [`VlmProvider`] — typically the simulator's oracle —
//! so that the whole HTTP path (request shape, images, schema, usage) runs end to end without
//! a network. The client sends the structured question in the `X-Bumble-Query` header (base64
//! of its JSON; set `send_query_header: true` for the provider in `bumble.yaml`).

use crate::providers::DIALECTS;
use crate::serving::ServerSide;
use axum::Router;
use axum::body::Bytes;
use axum::extract::State;
use axum::http::{HeaderMap, StatusCode, Uri};
use axum::response::{IntoResponse, Response};
use axum::routing::post;
use base64::Engine as _;
use bumble_core::vlm::{Query, VlmError, VlmProvider};
use serde_json::Value;
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use tokio::task::JoinHandle;

struct ServerState {
    answer: Arc<dyn VlmProvider>,
    counter: AtomicU64,
}

/// Serves every registered dialect (`POST /v1/chat/completions` and `/chat/completions`,
/// `/v1/messages`, `/v1beta/models/MODEL:generateContent`, …) on `127.0.0.1:<free port>`,
/// answering each request with `answer.complete`. Returns the address and the server task
/// (abort it to stop the server).
pub async fn serve_openai_compatible(answer: Arc<dyn VlmProvider>) -> (SocketAddr, JoinHandle<()>) {
    serve(answer).await
}

/// [`serve_openai_compatible`]: the server speaks every registered dialect.
pub async fn serve(answer: Arc<dyn VlmProvider>) -> (SocketAddr, JoinHandle<()>) {
    let state = Arc::new(ServerState {
        answer,
        counter: AtomicU64::new(0),
    });
    let mut app = Router::new();
    for dialect in DIALECTS {
        let side = dialect.server();
        for route in side.routes() {
            app = app.route(
                route,
                post(
                    move |State(state): State<Arc<ServerState>>,
                          uri: Uri,
                          headers: HeaderMap,
                          body: Bytes| async move {
                        handle(side, state, uri, headers, body).await
                    },
                ),
            );
        }
    }
    let app = app.with_state(state);
    let (listener, addr) = crate::serving::loopback_listener().await;
    let task = crate::serving::spawn_server(listener, app, "test server");
    (addr, task)
}

fn error(
    side: &dyn ServerSide,
    status: StatusCode,
    message: impl Into<String>,
    kind: &str,
) -> Response {
    let body = side.write_error(status.as_u16(), &message.into(), kind);
    (status, axum::Json(body)).into_response()
}

async fn handle(
    side: &'static dyn ServerSide,
    state: Arc<ServerState>,
    uri: Uri,
    headers: HeaderMap,
    body: Bytes,
) -> Response {
    let body: Value = match serde_json::from_slice(&body) {
        Ok(v) => v,
        Err(e) => {
            return error(
                side,
                StatusCode::BAD_REQUEST,
                format!("body is not JSON: {e}"),
                "invalid_request_error",
            );
        }
    };
    let query = match decode_query(&headers) {
        Ok(q) => q,
        Err(e) => return error(side, StatusCode::BAD_REQUEST, e, "invalid_request_error"),
    };
    let (mut request, model) = match side.read_request(uri.path(), &body) {
        Ok(r) => r,
        Err(e) => return error(side, StatusCode::BAD_REQUEST, e, "invalid_request_error"),
    };
    request.query = query;
    let structured = !request.schema.is_null();
    match state.answer.complete(&request).await {
        Ok(answer) => {
            let n = state.counter.fetch_add(1, Ordering::Relaxed) + 1;
            axum::Json(side.write_answer(&answer, &model, structured, n)).into_response()
        }
        // Transient failures stay transient (the client retries); the rest are final.
        Err(e @ VlmError::Exhausted { .. }) | Err(e @ VlmError::Cancelled) => error(
            side,
            StatusCode::SERVICE_UNAVAILABLE,
            e.to_string(),
            "server_error",
        ),
        Err(e) => error(
            side,
            StatusCode::UNPROCESSABLE_ENTITY,
            e.to_string(),
            "bumble_error",
        ),
    }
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
