//! Anthropic Messages API: system prompt at the top level, images as base64 `image` blocks,
//! the answer schema as a tool that `tool_choice` forces (its input is the answer).

use crate::dialect::{
    BatchApi, BatchLimits, BatchState, BatchStatus, Dialect, Endpoint, Failure, LineResult,
    Prepared, PreparedMessage, PreparedPart, Reading, Remote, Stop, Submitted, count, json_body,
    ok_body, or_none, reported_or_unknown,
};
use crate::json::excerpt;
use bumble_core::vlm::{Role, Usage};
use serde_json::{Value, json};
use std::collections::BTreeMap;

/// The Anthropic Messages dialect.
pub(crate) struct Anthropic;

impl Dialect for Anthropic {
    fn name(&self) -> &'static str {
        "anthropic"
    }

    fn default_base_url(&self) -> &'static str {
        "https://api.anthropic.com"
    }

    fn key_variables(&self) -> &'static [&'static str] {
        &["ANTHROPIC_API_KEY"]
    }

    fn endpoint(&self, base: &str, _model: &str) -> Result<Endpoint, String> {
        let url = if base.ends_with("/v1") {
            format!("{base}/messages")
        } else {
            format!("{base}/v1/messages")
        };
        let official =
            reqwest::Url::parse(&url).is_ok_and(|u| u.host_str() == Some("api.anthropic.com"));
        Ok(Endpoint::full(url, official))
    }

    fn auth_header(&self, key: &str) -> (&'static str, String) {
        ("x-api-key", key.to_string())
    }

    fn fixed_headers(&self) -> &'static [(&'static str, &'static str)] {
        &[("anthropic-version", "2023-06-01")]
    }

    fn answer_schema(&self, schema: &Value) -> Value {
        crate::wire::anthropic_schema(schema)
    }

    fn body(&self, p: &Prepared<'_>) -> Value {
        body(p)
    }

    fn read(&self, body: &str) -> Result<Reading, Failure> {
        read(body)
    }

    fn error_text(&self, body: &str) -> Option<String> {
        error_text(body)
    }

    fn batch(&self) -> Option<&dyn BatchApi> {
        Some(self)
    }

    #[cfg(feature = "test-server")]
    fn server(&self) -> &dyn crate::serving::ServerSide {
        self
    }
}

/// Anthropic takes at most this many `cache_control` breakpoints per request.
const MAX_BREAKPOINTS: usize = 4;

/// The message's blocks; a cache break puts a `cache_control` breakpoint on the block before
/// it (while `breakpoints` stays under [`MAX_BREAKPOINTS`]): Anthropic caches the request up
/// to there (tools, system, the static text) and bills later reads at a tenth.
fn content(m: &PreparedMessage, breakpoints: &mut usize) -> Vec<Value> {
    let mut blocks: Vec<Value> = Vec::with_capacity(m.parts.len());
    for part in &m.parts {
        match part {
            PreparedPart::Text(t) => blocks.push(json!({"type": "text", "text": t})),
            PreparedPart::Image(img) => blocks.push(json!({
                "type": "image",
                "source": {"type": "base64", "media_type": img.mime.as_str(), "data": crate::wire::image_slot(img, false)},
            })),
            PreparedPart::CacheBreak => {
                if *breakpoints < MAX_BREAKPOINTS
                    && let Some(last) = blocks.last_mut()
                {
                    last["cache_control"] = json!({"type": "ephemeral"});
                    *breakpoints += 1;
                }
            }
        }
    }
    blocks
}

fn body(p: &Prepared<'_>) -> Value {
    let system: Vec<String> = p
        .messages
        .iter()
        .filter(|m| m.role == Role::System)
        .map(PreparedMessage::joined_text)
        .collect();
    let mut breakpoints = 0;
    let messages: Vec<Value> = p
        .messages
        .iter()
        .filter(|m| m.role != Role::System)
        .map(|m| {
            let role = if m.role == Role::Assistant {
                "assistant"
            } else {
                "user"
            };
            json!({"role": role, "content": content(m, &mut breakpoints)})
        })
        .collect();
    let mut body = json!({
        "model": p.model,
        "max_tokens": p.max_tokens,
        "messages": messages,
    });
    if let Some(t) = p.temperature {
        body["temperature"] = json!(t);
    }
    if !system.is_empty() {
        body["system"] = json!(system.join("\n\n"));
    }
    if p.structured {
        body["tools"] = json!([{
            "name": p.schema_name,
            "description": "Give your answer. The input is the answer and must satisfy the schema.",
            "input_schema": Anthropic.answer_schema(p.schema),
        }]);
        body["tool_choice"] = json!({"type": "tool", "name": p.schema_name});
    }
    body
}

fn read(body: &str) -> Result<Reading, Failure> {
    let v = json_body(body)?;
    if v.get("type").and_then(Value::as_str) == Some("error") {
        let err = error_text(body).unwrap_or_else(|| excerpt(body));
        return Err(Failure::transient(format!(
            "the server answered HTTP 200 with an error: {err}"
        )));
    }
    // Anthropic's `input_tokens` leaves out what was read from or written to the cache.
    let reported = v.get("usage").map(|u| {
        let (read, write) = (
            count(Some(u), "cache_read_input_tokens"),
            count(Some(u), "cache_creation_input_tokens"),
        );
        Usage {
            input_tokens: count(Some(u), "input_tokens") + read + write,
            output_tokens: count(Some(u), "output_tokens"),
            cached_input_tokens: read,
            cache_write_input_tokens: write,
            ..Usage::default()
        }
    });
    let model = v.get("model").and_then(Value::as_str).map(str::to_string);
    let Some(blocks) = v.get("content").and_then(Value::as_array) else {
        return Err(Failure::transient(format!(
            "the response has no `content`: {}",
            excerpt(body)
        ))
        .with_usage(reported, model));
    };
    let stop_reason = v.get("stop_reason").and_then(Value::as_str).unwrap_or("");
    let text: String = blocks
        .iter()
        .filter(|b| b.get("type").and_then(Value::as_str) == Some("text"))
        .filter_map(|b| b.get("text").and_then(Value::as_str))
        .collect::<Vec<_>>()
        .join("");
    let tool_input = blocks
        .iter()
        .find(|b| b.get("type").and_then(Value::as_str) == Some("tool_use"))
        .and_then(|b| b.get("input"))
        .cloned();
    let stop = match stop_reason {
        "max_tokens" => Stop::Length,
        "refusal" => Stop::Unusable(format!(
            "the model refused to answer (stop_reason `refusal`): {}",
            excerpt(&text)
        )),
        // Asking again cannot fit the same conversation: the partial answer is billed, not
        // re-asked.
        "model_context_window_exceeded" => Stop::Unusable(format!(
            "the request does not fit the model's context window (stop_reason \
             `model_context_window_exceeded`); shorten the prompt (memory.history_images, \
             memory.history_steps). It starts {}",
            excerpt(&text)
        )),
        _ => Stop::Complete,
    };
    let no_answer = format!(
        "the answer has no text and no tool input (stop_reason `{}`, {} block(s))",
        or_none(stop_reason),
        blocks.len()
    );
    let (text, json) = match tool_input {
        Some(input @ Value::Object(_)) if stop == Stop::Complete => {
            (input.to_string(), Some(input))
        }
        _ => (text, None),
    };
    Ok(Reading {
        text,
        json,
        model,
        usage: reported_or_unknown(reported),
        stop,
        finish_reason: stop_reason.to_string(),
        finish_field: "stop_reason",
        request_id: v.get("id").and_then(Value::as_str).map(str::to_string),
        no_answer,
        meta: Default::default(),
    })
}

/// `{"type":"error","error":{"type","message"}}`.
fn error_text(body: &str) -> Option<String> {
    let v: Value = serde_json::from_str(body).ok()?;
    let err = v.get("error")?;
    let message = err.get("message").and_then(Value::as_str)?;
    Some(match err.get("type").and_then(Value::as_str) {
        Some(t) => format!("{message} (type: {t})"),
        None => message.to_string(),
    })
}
fn parse_json(what: &str, body: &str) -> Result<Value, String> {
    serde_json::from_str(body).map_err(|e| format!("{what}: not JSON ({e}): {}", excerpt(body)))
}

/// Message Batches: `POST /v1/messages/batches` with `requests: [{custom_id, params}]`, poll
/// `GET /v1/messages/batches/{id}` until `processing_status: ended`, read `results_url`
/// (JSONL keyed by `custom_id`: `succeeded` with the message, `errored`, `canceled`,
/// `expired`).
#[async_trait::async_trait]
impl BatchApi for Anthropic {
    fn limits(&self) -> BatchLimits {
        // 100,000 requests or 256 MB per message batch
        BatchLimits {
            max_lines: 100_000,
            max_bytes: 240_000_000,
        }
    }

    async fn submit(
        &self,
        at: Remote<'_>,
        lines: &[(String, bytes::Bytes)],
    ) -> Result<String, String> {
        let Remote { t, endpoint } = at;
        let mut body = b"{\"requests\":[".to_vec();
        for (i, (id, params)) in lines.iter().enumerate() {
            if i > 0 {
                body.push(b',');
            }
            body.extend_from_slice(b"{\"custom_id\":");
            body.extend_from_slice(json!(id).to_string().as_bytes());
            body.extend_from_slice(b",\"params\":");
            body.extend_from_slice(params);
            body.push(b'}');
        }
        body.extend_from_slice(b"]}");
        let created = ok_body(
            "creating the message batch",
            t.post_json(&format!("{}/batches", endpoint.url), body)
                .await?,
        )?;
        parse_json("the created batch", &created)?
            .get("id")
            .and_then(Value::as_str)
            .map(str::to_string)
            .ok_or_else(|| "the created batch has no id".to_string())
    }

    async fn poll(&self, at: Remote<'_>, id: &str) -> Result<BatchStatus, String> {
        let Remote { t, endpoint } = at;
        let body = ok_body(
            "polling the message batch",
            t.get(&format!("{}/batches/{id}", endpoint.url)).await?,
        )?;
        let v = parse_json("the message batch", &body)?;
        let status = v
            .get("processing_status")
            .and_then(Value::as_str)
            .unwrap_or("")
            .to_string();
        let n = |k: &str| {
            v.pointer(&format!("/request_counts/{k}"))
                .and_then(Value::as_u64)
                .unwrap_or(0)
        };
        let (ok, errored, canceled, expired, processing) = (
            n("succeeded"),
            n("errored"),
            n("canceled"),
            n("expired"),
            n("processing"),
        );
        let state = match status.as_str() {
            "ended" if expired > 0 => BatchState::Expired,
            "ended" => BatchState::Ended,
            _ => BatchState::InProgress,
        };
        Ok(BatchStatus {
            state,
            total: ok + errored + canceled + expired + processing,
            succeeded: ok,
            failed: errored + canceled + expired,
            provider_status: status,
        })
    }

    async fn results(
        &self,
        at: Remote<'_>,
        batch: Submitted<'_>,
    ) -> Result<BTreeMap<String, LineResult>, String> {
        let Remote { t, endpoint } = at;
        let Submitted { id, .. } = batch;
        let batch = parse_json(
            "the message batch",
            &ok_body(
                "reading the message batch",
                t.get(&format!("{}/batches/{id}", endpoint.url)).await?,
            )?,
        )?;
        let url = batch
            .get("results_url")
            .and_then(Value::as_str)
            .ok_or("the ended batch has no results_url")?;
        let text = ok_body("reading the batch results", t.get(url).await?)?;
        let mut out = BTreeMap::new();
        for line in text.lines().filter(|l| !l.trim().is_empty()) {
            let v = parse_json("a result line", line)?;
            let Some(custom_id) = v.get("custom_id").and_then(Value::as_str) else {
                continue;
            };
            let result = match v.pointer("/result/type").and_then(Value::as_str) {
                Some("succeeded") => v
                    .pointer("/result/message")
                    .map(Value::to_string)
                    .ok_or_else(|| "a succeeded line has no message".to_string()),
                Some("errored") => Err(v
                    .pointer("/result/error")
                    .and_then(|e| error_text(&e.to_string()))
                    .unwrap_or_else(|| "errored".into())),
                Some(other) => Err(format!("the line was {other}")),
                None => Err("the line has no result".into()),
            };
            out.insert(custom_id.to_string(), result);
        }
        Ok(out)
    }
}

/// The test server's side of this dialect (feature `test-server`).
#[cfg(feature = "test-server")]
mod server {
    use super::Anthropic;
    use crate::serving::{ServerSide, answer_text, image_from_base64, max_tokens};
    use bumble_core::vlm::{Message, Part, Query, Role, VlmRequest, VlmResponse};
    use serde_json::{Value, json};

    /// A message's content; a block with a `cache_control` breakpoint is followed by a
    /// [`Part::CacheBreak`] (the end of the prefix the cache holds).
    fn anthropic_content(content: Option<&Value>) -> Result<Vec<Part>, String> {
        match content {
            Some(Value::String(s)) => Ok(vec![Part::Text { text: s.clone() }]),
            Some(Value::Array(blocks)) => {
                let mut parts = Vec::new();
                for b in blocks {
                    parts.push(match b.get("type").and_then(Value::as_str) {
                        Some("text") => Part::Text {
                            text: b.get("text").and_then(Value::as_str).unwrap_or("").into(),
                        },
                        Some("image") => {
                            let data = b
                                .pointer("/source/data")
                                .and_then(Value::as_str)
                                .ok_or("an image block has no source.data")?;
                            Part::Image(image_from_base64(data)?)
                        }
                        other => return Err(format!("unknown content block {other:?}")),
                    });
                    if b.get("cache_control").is_some() {
                        parts.push(Part::CacheBreak);
                    }
                }
                Ok(parts)
            }
            _ => Err("a message has no content".into()),
        }
    }

    impl ServerSide for Anthropic {
        fn routes(&self) -> &'static [&'static str] {
            &["/v1/messages"]
        }

        fn read_request(&self, _path: &str, body: &Value) -> Result<(VlmRequest, String), String> {
            let mut messages = Vec::new();
            if let Some(system) = body.get("system") {
                let parts = anthropic_content(Some(system))?;
                let text: Vec<String> = parts
                    .into_iter()
                    .filter_map(|p| match p {
                        Part::Text { text } => Some(text),
                        Part::Image(_) | Part::CacheBreak => None,
                    })
                    .collect();
                messages.push(Message::text(Role::System, text.join("\n\n")));
            }
            for m in body
                .get("messages")
                .and_then(Value::as_array)
                .ok_or("`messages` is missing")?
            {
                let role = match m.get("role").and_then(Value::as_str) {
                    Some("user") => Role::User,
                    Some("assistant") => Role::Assistant,
                    other => return Err(format!("unknown role {other:?}")),
                };
                messages.push(Message {
                    role,
                    parts: anthropic_content(m.get("content"))?,
                });
            }
            let tool = body.pointer("/tools/0");
            let request = VlmRequest {
                messages,
                schema: tool
                    .and_then(|t| t.get("input_schema"))
                    .cloned()
                    .unwrap_or(Value::Null),
                schema_name: tool
                    .and_then(|t| t.get("name"))
                    .and_then(Value::as_str)
                    .unwrap_or("answer")
                    .to_string(),
                temperature: body
                    .get("temperature")
                    .and_then(Value::as_f64)
                    .unwrap_or(0.0),
                max_tokens: max_tokens(body.get("max_tokens")),
                seed: None,
                query: Query::Other,
            };
            let model = body
                .get("model")
                .and_then(Value::as_str)
                .ok_or("`model` is missing")?
                .to_string();
            Ok((request, model))
        }

        fn write_answer(
            &self,
            answer: &VlmResponse,
            model: &str,
            structured: bool,
            n: u64,
        ) -> Value {
            let u = &answer.usage;
            let (content, stop) = match (&answer.json, structured) {
                (Some(json), true) => (
                    json!([{"type": "tool_use", "id": format!("toolu_bumble_{n}"), "name": "answer", "input": json}]),
                    "tool_use",
                ),
                _ => (
                    json!([{"type": "text", "text": answer_text(answer)}]),
                    "end_turn",
                ),
            };
            json!({
                "id": format!("msg_bumble_{n}"),
                "type": "message",
                "role": "assistant",
                "model": model,
                "content": content,
                "stop_reason": stop,
                "stop_sequence": Value::Null,
                // `input_tokens` counts only what was neither read from nor written to the cache.
                "usage": {"input_tokens": u.input_tokens
                        .saturating_sub(u.cached_input_tokens)
                        .saturating_sub(u.cache_write_input_tokens),
                    "output_tokens": u.output_tokens,
                    "cache_creation_input_tokens": u.cache_write_input_tokens,
                    "cache_read_input_tokens": u.cached_input_tokens}
            })
        }

        fn write_error(&self, _status: u16, message: &str, kind: &str) -> Value {
            json!({"type": "error", "error": {"type": kind, "message": message}})
        }
    }
}
