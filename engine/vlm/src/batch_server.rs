//! Fake batch APIs on 127.0.0.1 for tests (feature `test-server`), written from the
//! providers' API references: OpenAI Files + Batches (`POST /v1/files` multipart with
//! `purpose=batch`, `POST /v1/batches`, `GET /v1/batches/{id}` going `validating` →
//! `in_progress` → `completed` | `expired`, `GET /v1/files/{id}/content` with output and
//! error files whose lines are `{id, custom_id, response: {status_code, request_id, body},
//! error}` in no particular order) and Anthropic Message Batches (`POST
//! /v1/messages/batches` with `requests: [{custom_id, params}]`, `GET …/{id}` going
//! `in_progress` → `ended` with `request_counts` and `results_url`, JSONL results
//! `{custom_id, result: {type: succeeded|errored|expired, …}}`) and Gemini batch mode
//! (`POST /v1beta/models/{model}:batchGenerateContent` with inline requests
//! `{request, metadata: {key}}`, an operation `batches/{id}` whose `metadata.state` goes
//! `BATCH_STATE_PENDING` → `BATCH_STATE_RUNNING` → `BATCH_STATE_SUCCEEDED` |
//! `BATCH_STATE_EXPIRED`, int64 counts as strings in `metadata.batchStats`, and once `done`
//! `response.inlinedResponses.inlinedResponses` in request order; with
//! `BatchFaults::gemini_keys` false the responses carry no `metadata.key`, as observed of the
//! real API). Each line is answered by a
//! [`VlmProvider`] through the dialect's own server side, so the bodies are exactly what the
//! synchronous test server would answer. Faults: lines that fail, a batch that expires half
//! done, a number of polls before it ends; every submission is counted (resume must never
//! submit twice). The synchronous routes are served too (a failed line is asked again
//! synchronously; `memory collect` asks its lessons so), each call counted.

use crate::providers::find;
use crate::serving::ServerSide;
use axum::Router;
use axum::body::Bytes;
use axum::extract::{Path, State};
use axum::http::{HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use bumble_core::vlm::VlmProvider;
use serde_json::{Value, json};
use std::collections::{BTreeMap, BTreeSet};
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use tokio::task::JoinHandle;

/// How the fake batch APIs behave.
#[derive(Debug, Clone, Default)]
pub struct BatchFaults {
    /// Polls that still answer "in progress" before a batch ends.
    pub polls_before_done: u32,
    /// Custom ids whose line fails (an error line instead of an answer).
    pub fail: BTreeSet<String>,
    /// The batch expires: only the first half of its lines get an answer.
    pub expire: bool,
    /// Gemini's inline responses echo each request's `metadata.key` (false: they come by
    /// position only).
    pub gemini_keys: bool,
}

/// What the fake servers saw, for assertions.
#[derive(Debug, Default)]
pub struct BatchLog {
    /// Batches created.
    pub submissions: AtomicU64,
    /// Lines submitted, over all batches.
    pub lines: AtomicU64,
    /// Polls of a batch's status.
    pub polls: AtomicU64,
    /// Synchronous calls (a failed line asked again, a lesson).
    pub sync_calls: AtomicU64,
}

struct Batch {
    provider: &'static str,
    /// The synchronous route its lines would have gone to.
    route: String,
    lines: Vec<(String, Value)>,
    polls: u32,
    /// custom id → the line's result, once the batch ended.
    results: Option<Vec<(String, Result<Value, String>)>>,
}

struct ServerState {
    addr: SocketAddr,
    answer: Arc<dyn VlmProvider>,
    faults: BatchFaults,
    log: Arc<BatchLog>,
    files: Mutex<BTreeMap<String, Vec<u8>>>,
    batches: Mutex<BTreeMap<String, Batch>>,
    counter: AtomicU64,
}

impl ServerState {
    fn next(&self, prefix: &str) -> String {
        format!(
            "{prefix}{}",
            self.counter.fetch_add(1, Ordering::Relaxed) + 1
        )
    }

    /// Records a submitted batch of `lines` for `provider` (whose synchronous route is
    /// `route`); its new id, `prefix` and a number.
    fn submit(
        &self,
        prefix: &str,
        provider: &'static str,
        route: &str,
        lines: Vec<(String, Value)>,
    ) -> String {
        let id = self.next(prefix);
        self.log.submissions.fetch_add(1, Ordering::Relaxed);
        self.log
            .lines
            .fetch_add(lines.len() as u64, Ordering::Relaxed);
        if let Ok(mut b) = self.batches.lock() {
            b.insert(
                id.clone(),
                Batch {
                    provider,
                    route: route.into(),
                    lines,
                    polls: 0,
                    results: None,
                },
            );
        }
        id
    }
}

/// Serves the fake OpenAI and Anthropic batch APIs on `127.0.0.1:<free port>`.
pub async fn serve_batches(
    answer: Arc<dyn VlmProvider>,
    faults: BatchFaults,
) -> (SocketAddr, Arc<BatchLog>, JoinHandle<()>) {
    let (listener, addr) = crate::serving::loopback_listener().await;
    let log = Arc::new(BatchLog::default());
    let state = Arc::new(ServerState {
        addr,
        answer,
        faults,
        log: log.clone(),
        files: Mutex::new(BTreeMap::new()),
        batches: Mutex::new(BTreeMap::new()),
        counter: AtomicU64::new(0),
    });
    let app = Router::new()
        .route("/v1/files", post(openai_upload))
        .route("/v1/files/{id}/content", get(openai_file))
        .route("/v1/batches", post(openai_create))
        .route("/v1/batches/{id}", get(openai_batch))
        .route("/v1/messages/batches", post(anthropic_create))
        .route("/v1/messages/batches/{id}", get(anthropic_batch))
        .route("/v1/messages/batches/{id}/results", get(anthropic_results))
        .route("/v1beta/models/{model}", post(gemini_create))
        // the synchronous routes too: a failed line asked again, a lesson
        .route("/v1/chat/completions", post(openai_sync))
        .route("/v1/messages", post(anthropic_sync))
        .route("/v1beta/batches/{id}", get(gemini_batch))
        .with_state(state);
    let task = crate::serving::spawn_server(listener, app, "batch test server");
    (addr, log, task)
}

fn bad(message: impl Into<String>) -> Response {
    let body = json!({"error": {"message": message.into(), "type": "invalid_request_error"}});
    (StatusCode::BAD_REQUEST, axum::Json(body)).into_response()
}

fn not_found(what: &str) -> Response {
    let body = json!({"error": {"message": format!("no such {what}"), "type": "not_found_error"}});
    (StatusCode::NOT_FOUND, axum::Json(body)).into_response()
}

/// The file part of a multipart/form-data body, and the `purpose` field.
fn multipart_file(headers: &HeaderMap, body: &[u8]) -> Result<(String, Vec<u8>), String> {
    let ct = headers
        .get("content-type")
        .and_then(|v| v.to_str().ok())
        .ok_or("no content-type")?;
    let boundary = ct
        .split(';')
        .find_map(|p| p.trim().strip_prefix("boundary="))
        .ok_or("no multipart boundary")?;
    let delimiter = format!("--{boundary}");
    let text = String::from_utf8_lossy(body);
    let (mut purpose, mut file) = (String::new(), None);
    for part in text.split(delimiter.as_str()) {
        let Some((head, content)) = part.split_once("\r\n\r\n") else {
            continue;
        };
        let content = content.strip_suffix("\r\n").unwrap_or(content);
        if head.contains("name=\"purpose\"") {
            purpose = content.to_string();
        } else if head.contains("name=\"file\"") {
            file = Some(content.as_bytes().to_vec());
        }
    }
    Ok((purpose, file.ok_or("no file part")?))
}

async fn openai_upload(
    State(state): State<Arc<ServerState>>,
    headers: HeaderMap,
    body: Bytes,
) -> Response {
    let (purpose, file) = match multipart_file(&headers, &body) {
        Ok(f) => f,
        Err(e) => return bad(e),
    };
    if purpose != "batch" {
        return bad(format!("purpose must be batch, not `{purpose}`"));
    }
    let id = state.next("file-");
    let bytes = file.len();
    if let Ok(mut files) = state.files.lock() {
        files.insert(id.clone(), file);
    }
    axum::Json(
        json!({"id": id, "object": "file", "bytes": bytes, "created_at": 1_700_000_000,
        "filename": "bumble-batch.jsonl", "purpose": "batch"}),
    )
    .into_response()
}

async fn openai_create(State(state): State<Arc<ServerState>>, body: Bytes) -> Response {
    let Ok(req) = serde_json::from_slice::<Value>(&body) else {
        return bad("body is not JSON");
    };
    if req.get("completion_window").and_then(Value::as_str) != Some("24h")
        || req.get("endpoint").and_then(Value::as_str) != Some("/v1/chat/completions")
    {
        return bad("endpoint must be /v1/chat/completions and completion_window 24h");
    }
    let Some(file_id) = req.get("input_file_id").and_then(Value::as_str) else {
        return bad("input_file_id is required");
    };
    let Some(file) = state
        .files
        .lock()
        .ok()
        .and_then(|f| f.get(file_id).cloned())
    else {
        return not_found("file");
    };
    let mut lines = Vec::new();
    for line in String::from_utf8_lossy(&file)
        .lines()
        .filter(|l| !l.trim().is_empty())
    {
        let Ok(v) = serde_json::from_str::<Value>(line) else {
            return bad("a line of the input file is not JSON");
        };
        let (Some(id), Some(body)) = (v.get("custom_id").and_then(Value::as_str), v.get("body"))
        else {
            return bad("a line has no custom_id or body");
        };
        if v.get("method").and_then(Value::as_str) != Some("POST") {
            return bad("a line's method must be POST");
        }
        lines.push((id.to_string(), body.clone()));
    }
    let id = state.submit("batch_", "openai", "/v1/chat/completions", lines);
    openai_batch(State(state), Path(id)).await
}

/// Runs a batch's lines once it is due; returns its provider status and counts.
async fn advance(state: &Arc<ServerState>, id: &str) -> Option<(bool, u64, u64, u64)> {
    let (provider, route, lines, due) = {
        let mut batches = state.batches.lock().ok()?;
        let b = batches.get_mut(id)?;
        if b.results.is_none() {
            b.polls += 1;
        }
        let due = b.results.is_none() && b.polls > state.faults.polls_before_done;
        (b.provider, b.route.clone(), b.lines.clone(), due)
    };
    if due {
        let side: &dyn ServerSide = find(provider)?.server();
        let route = route.as_str();
        let answered = if state.faults.expire {
            lines.len() / 2
        } else {
            lines.len()
        };
        let mut results = Vec::new();
        for (n, (custom_id, body)) in lines.iter().enumerate() {
            let result = if n >= answered {
                Err("expired".to_string())
            } else if state.faults.fail.contains(custom_id) {
                Err(format!("line {custom_id} failed (injected)"))
            } else {
                match side.read_request(route, body) {
                    Err(e) => Err(e),
                    Ok((request, model)) => match state.answer.complete(&request).await {
                        Ok(a) => {
                            Ok(side.write_answer(&a, &model, !request.schema.is_null(), n as u64))
                        }
                        Err(e) => Err(e.to_string()),
                    },
                }
            };
            results.push((custom_id.clone(), result));
        }
        // OpenAI and Anthropic results are not in input order; Gemini's inline responses are.
        if provider != "gemini" {
            results.reverse();
        }
        if let Ok(mut batches) = state.batches.lock()
            && let Some(b) = batches.get_mut(id)
        {
            b.results = Some(results);
        }
    }
    let batches = state.batches.lock().ok()?;
    let b = batches.get(id)?;
    let total = b.lines.len() as u64;
    Some(match &b.results {
        None => (false, total, 0, 0),
        Some(r) => {
            let ok = r.iter().filter(|(_, x)| x.is_ok()).count() as u64;
            (true, total, ok, total - ok)
        }
    })
}

async fn openai_batch(State(state): State<Arc<ServerState>>, Path(id): Path<String>) -> Response {
    state.log.polls.fetch_add(1, Ordering::Relaxed);
    let Some((ended, total, ok, failed)) = advance(&state, &id).await else {
        return not_found("batch");
    };
    let status = match (ended, state.faults.expire) {
        (false, _) => "in_progress",
        (true, true) => "expired",
        (true, false) => "completed",
    };
    let (output, error) = if ended {
        (
            Value::String(format!("{id}-output")),
            if failed > 0 {
                Value::String(format!("{id}-errors"))
            } else {
                Value::Null
            },
        )
    } else {
        (Value::Null, Value::Null)
    };
    axum::Json(
        json!({"id": id, "object": "batch", "endpoint": "/v1/chat/completions", "errors": null,
        "input_file_id": "file-1", "completion_window": "24h", "status": status,
        "output_file_id": output, "error_file_id": error, "created_at": 1_700_000_000,
        "request_counts": {"total": total, "completed": ok, "failed": failed}}),
    )
    .into_response()
}

async fn openai_file(State(state): State<Arc<ServerState>>, Path(id): Path<String>) -> Response {
    let (batch, want_errors) = if let Some(b) = id.strip_suffix("-output") {
        (b.to_string(), false)
    } else if let Some(b) = id.strip_suffix("-errors") {
        (b.to_string(), true)
    } else {
        return match state.files.lock().ok().and_then(|f| f.get(&id).cloned()) {
            Some(f) => f.into_response(),
            None => not_found("file"),
        };
    };
    let Some(results) = state
        .batches
        .lock()
        .ok()
        .and_then(|b| b.get(&batch).and_then(|b| b.results.clone()))
    else {
        return not_found("file");
    };
    let mut out = String::new();
    for (n, (custom_id, r)) in results.iter().enumerate() {
        let line = match (r, want_errors) {
            (Ok(body), false) => json!({"id": format!("batch_req_{n}"), "custom_id": custom_id,
                "response": {"status_code": 200, "request_id": format!("req_{n}"), "body": body}, "error": null}),
            (Err(e), true) if e == "expired" => {
                json!({"id": format!("batch_req_{n}"), "custom_id": custom_id,
                "response": null, "error": {"code": "batch_expired",
                "message": "This request could not be executed before the completion window expired."}})
            }
            (Err(e), true) => json!({"id": format!("batch_req_{n}"), "custom_id": custom_id,
                "response": {"status_code": 400, "request_id": format!("req_{n}"),
                "body": {"error": {"message": e, "type": "invalid_request_error", "code": null}}}, "error": null}),
            _ => continue,
        };
        out.push_str(&line.to_string());
        out.push('\n');
    }
    out.into_response()
}

async fn anthropic_create(State(state): State<Arc<ServerState>>, body: Bytes) -> Response {
    let Ok(req) = serde_json::from_slice::<Value>(&body) else {
        return bad("body is not JSON");
    };
    let Some(requests) = req.get("requests").and_then(Value::as_array) else {
        return bad("requests is required");
    };
    let mut lines = Vec::new();
    for r in requests {
        let (Some(id), Some(params)) =
            (r.get("custom_id").and_then(Value::as_str), r.get("params"))
        else {
            return bad("a request has no custom_id or params");
        };
        lines.push((id.to_string(), params.clone()));
    }
    let id = state.submit("msgbatch_", "anthropic", "/v1/messages", lines);
    anthropic_batch(State(state), Path(id)).await
}

async fn anthropic_batch(
    State(state): State<Arc<ServerState>>,
    Path(id): Path<String>,
) -> Response {
    state.log.polls.fetch_add(1, Ordering::Relaxed);
    let Some((ended, total, _, _)) = advance(&state, &id).await else {
        return not_found("message batch");
    };
    let counts = state
        .batches
        .lock()
        .ok()
        .and_then(|b| b.get(&id).and_then(|b| b.results.clone()))
        .map(|r| {
            let kind = |k: &str| {
                r.iter()
                    .filter(|(_, x)| match x {
                        Ok(_) => k == "succeeded",
                        Err(e) if e == "expired" => k == "expired",
                        Err(_) => k == "errored",
                    })
                    .count()
            };
            json!({"processing": 0, "succeeded": kind("succeeded"), "errored": kind("errored"),
                "canceled": 0, "expired": kind("expired")})
        })
        .unwrap_or_else(|| {
            json!({"processing": total, "succeeded": 0, "errored": 0, "canceled": 0, "expired": 0})
        });
    let results_url = if ended {
        Value::String(format!(
            "http://{}/v1/messages/batches/{id}/results",
            state.addr
        ))
    } else {
        Value::Null
    };
    axum::Json(json!({"id": id, "type": "message_batch",
        "processing_status": if ended { "ended" } else { "in_progress" },
        "request_counts": counts, "ended_at": null, "created_at": "2026-12-13T00:00:00Z",
        "expires_at": "2026-12-14T00:00:00Z", "cancel_initiated_at": null, "results_url": results_url}))
    .into_response()
}

async fn anthropic_results(
    State(state): State<Arc<ServerState>>,
    Path(id): Path<String>,
) -> Response {
    let Some(results) = state
        .batches
        .lock()
        .ok()
        .and_then(|b| b.get(&id).and_then(|b| b.results.clone()))
    else {
        return not_found("message batch results");
    };
    let mut out = String::new();
    for (custom_id, r) in &results {
        let result = match r {
            Ok(message) => json!({"type": "succeeded", "message": message}),
            Err(e) if e == "expired" => json!({"type": "expired"}),
            Err(e) => json!({"type": "errored", "error": {"type": "error",
                "error": {"type": "invalid_request_error", "message": e}}}),
        };
        out.push_str(&json!({"custom_id": custom_id, "result": result}).to_string());
        out.push('\n');
    }
    out.into_response()
}

/// A synchronous call, answered the way the dialect's synchronous server answers it.
async fn sync(state: &Arc<ServerState>, provider: &str, path: &str, body: &[u8]) -> Response {
    state.log.sync_calls.fetch_add(1, Ordering::Relaxed);
    let Some(side) = find(provider).map(|d| d.server()) else {
        return not_found("provider");
    };
    let Ok(body) = serde_json::from_slice::<Value>(body) else {
        return bad("body is not JSON");
    };
    let (request, model) = match side.read_request(path, &body) {
        Ok(r) => r,
        Err(e) => return bad(e),
    };
    match state.answer.complete(&request).await {
        Ok(a) => {
            let n = state.counter.fetch_add(1, Ordering::Relaxed);
            axum::Json(side.write_answer(&a, &model, !request.schema.is_null(), n)).into_response()
        }
        Err(e) => bad(e.to_string()),
    }
}

async fn openai_sync(State(state): State<Arc<ServerState>>, body: Bytes) -> Response {
    sync(&state, "openai", "/v1/chat/completions", &body).await
}

async fn anthropic_sync(State(state): State<Arc<ServerState>>, body: Bytes) -> Response {
    sync(&state, "anthropic", "/v1/messages", &body).await
}

async fn gemini_create(
    State(state): State<Arc<ServerState>>,
    Path(model): Path<String>,
    body: Bytes,
) -> Response {
    if model.ends_with(":generateContent") {
        return sync(&state, "gemini", &format!("/v1beta/models/{model}"), &body).await;
    }
    let Some(model) = model.strip_suffix(":batchGenerateContent") else {
        return not_found("method (MODEL:generateContent or MODEL:batchGenerateContent)");
    };
    let Ok(req) = serde_json::from_slice::<Value>(&body) else {
        return bad("body is not JSON");
    };
    if req.pointer("/batch/display_name").is_none() && req.pointer("/batch/displayName").is_none() {
        return bad("batch.display_name is required");
    }
    let Some(requests) = req
        .pointer("/batch/input_config/requests/requests")
        .or_else(|| req.pointer("/batch/inputConfig/requests/requests"))
        .and_then(Value::as_array)
    else {
        return bad("batch.input_config.requests.requests is required");
    };
    let mut lines = Vec::new();
    for (n, r) in requests.iter().enumerate() {
        let Some(request) = r.get("request") else {
            return bad("an inlined request has no `request`");
        };
        let key = r
            .pointer("/metadata/key")
            .and_then(Value::as_str)
            .map_or_else(|| format!("#{n}"), str::to_string);
        lines.push((key, request.clone()));
    }
    let id = state.next("batches/bumble-");
    state.log.submissions.fetch_add(1, Ordering::Relaxed);
    state
        .log
        .lines
        .fetch_add(lines.len() as u64, Ordering::Relaxed);
    if let Ok(mut b) = state.batches.lock() {
        b.insert(
            id.clone(),
            Batch {
                provider: "gemini",
                route: format!("/v1beta/models/{model}:generateContent"),
                lines,
                polls: 0,
                results: None,
            },
        );
    }
    gemini_operation(&state, &id).await
}

async fn gemini_batch(State(state): State<Arc<ServerState>>, Path(id): Path<String>) -> Response {
    gemini_operation(&state, &format!("batches/{id}")).await
}

async fn gemini_operation(state: &Arc<ServerState>, id: &str) -> Response {
    state.log.polls.fetch_add(1, Ordering::Relaxed);
    let Some((ended, total, ok, failed)) = advance(state, id).await else {
        return not_found("batch");
    };
    let st = match (ended, state.faults.expire) {
        (false, _) if total > 0 => "BATCH_STATE_RUNNING",
        (false, _) => "BATCH_STATE_PENDING",
        (true, true) => "BATCH_STATE_EXPIRED",
        (true, false) => "BATCH_STATE_SUCCEEDED",
    };
    let mut op = json!({"name": id, "metadata": {
        "@type": "type.googleapis.com/google.ai.generativelanguage.v1main.GenerateContentBatch",
        "model": "models/gemini", "displayName": "bumble", "name": id, "state": st,
        "createTime": "2026-12-13T00:00:00Z", "updateTime": "2026-12-13T00:00:00Z",
        "batchStats": {"requestCount": total.to_string(),
            "pendingRequestCount": if ended { "0".to_string() } else { total.to_string() },
            "successfulRequestCount": ok.to_string(), "failedRequestCount": failed.to_string()}}});
    if ended {
        let results = state
            .batches
            .lock()
            .ok()
            .and_then(|b| b.get(id).and_then(|b| b.results.clone()))
            .unwrap_or_default();
        let inlined: Vec<Value> = results
            .iter()
            .map(|(key, r)| {
                let mut line = match r {
                    Ok(body) => json!({"response": body}),
                    Err(e) => json!({"error": {"code": 13, "message": e}}),
                };
                if state.faults.gemini_keys
                    && let Some(m) = line.as_object_mut()
                {
                    m.insert("metadata".into(), json!({"key": key}));
                }
                line
            })
            .collect();
        if let Some(m) = op.as_object_mut() {
            m.insert("done".into(), json!(true));
            m.insert(
                "response".into(),
                json!({"@type": "type.googleapis.com/google.ai.generativelanguage.v1main.GenerateContentBatchOutput",
                    "inlinedResponses": {"inlinedResponses": inlined}}),
            );
        }
    }
    axum::Json(op).into_response()
}
