//! OpenAI Chat Completions, as spoken by api.openai.com and by OpenAI-compatible servers
//! (vLLM, Ollama, llama.cpp server, LM Studio, OpenRouter, Gemini's OpenAI endpoint).

use crate::dialect::{
    BatchApi, BatchLimits, BatchState, BatchStatus, Dialect, Endpoint, Failure, LineResult,
    Prepared, PreparedPart, Reading, Remote, Stop, Submitted, Upload, count, json_body, ok_body,
    or_none, reported_or_unknown, static_prefix,
};
use crate::json::excerpt;
use bumble_core::vlm::{Role, Usage};
use serde_json::{Value, json};
use std::collections::BTreeMap;

/// The OpenAI dialect.
pub(crate) struct OpenAi;

impl Dialect for OpenAi {
    fn name(&self) -> &'static str {
        "openai"
    }

    fn default_base_url(&self) -> &'static str {
        "https://api.openai.com/v1"
    }

    fn key_variables(&self) -> &'static [&'static str] {
        &["OPENAI_API_KEY"]
    }

    fn endpoint(&self, base: &str, _model: &str) -> Result<Endpoint, String> {
        let url = if base.ends_with("/chat/completions") {
            base.to_string()
        } else {
            format!("{base}/chat/completions")
        };
        let official =
            reqwest::Url::parse(&url).is_ok_and(|u| u.host_str() == Some("api.openai.com"));
        Ok(Endpoint::full(url, official))
    }

    fn auth_header(&self, key: &str) -> (&'static str, String) {
        ("authorization", format!("Bearer {key}"))
    }

    fn provider_name(&self, endpoint: &Endpoint, base_url: Option<&str>) -> String {
        match base_url {
            Some(b) if !endpoint.official => format!("openai-compatible server {b}"),
            _ => "openai".into(),
        }
    }

    /// OpenAI's reasoning models take no `temperature` (only the default).
    fn takes_temperature(&self, model: &str) -> bool {
        let m = model.to_ascii_lowercase();
        let m = m.rsplit('/').next().unwrap_or(&m);
        !(m.starts_with("o1")
            || m.starts_with("o3")
            || m.starts_with("o4")
            || m.starts_with("gpt-5"))
    }

    fn answer_schema(&self, schema: &Value) -> Value {
        crate::wire::openai_schema(schema)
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

fn role(r: Role) -> &'static str {
    match r {
        Role::System => "system",
        Role::User => "user",
        Role::Assistant => "assistant",
    }
}

/// Strict mode needs every object closed and every property required; other schemas are
/// sent non-strict (servers still use them for guided decoding).
fn strict_compatible(schema: &Value) -> bool {
    match schema {
        Value::Object(o) => {
            let is_object = o.get("type").and_then(Value::as_str) == Some("object")
                || o.contains_key("properties");
            if is_object {
                if o.get("additionalProperties") != Some(&Value::Bool(false)) {
                    return false;
                }
                let props = o.get("properties").and_then(Value::as_object);
                let required: Vec<&str> = o
                    .get("required")
                    .and_then(Value::as_array)
                    .map(|r| r.iter().filter_map(Value::as_str).collect())
                    .unwrap_or_default();
                if let Some(props) = props
                    && props.keys().any(|k| !required.contains(&k.as_str()))
                {
                    return false;
                }
            }
            o.iter()
                .filter(|(k, _)| k.as_str() != "enum" && k.as_str() != "const")
                .all(|(_, v)| strict_compatible(v))
        }
        Value::Array(items) => items.iter().all(strict_compatible),
        _ => true,
    }
}

/// FNV-1a: a stable 64-bit hash (the same key in every process).
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

fn body(p: &Prepared<'_>) -> Value {
    let messages: Vec<Value> = p
        .messages
        .iter()
        .map(|m| {
            // Text-only messages as a plain string: every compatible server takes that.
            if m.role != Role::User || !m.has_images() {
                return json!({"role": role(m.role), "content": m.joined_text()});
            }
            let parts: Vec<Value> = m
                .parts
                .iter()
                .filter_map(|part| match part {
                    PreparedPart::Text(t) => Some(json!({"type": "text", "text": t})),
                    PreparedPart::Image(img) => Some(json!({
                        "type": "image_url",
                        "image_url": {
                            // `data:MIME;base64,…`, written straight into the body
                            "url": crate::wire::image_slot(img, true),
                            "detail": p.detail,
                        }
                    })),
                    // OpenAI caches a shared prefix by itself.
                    PreparedPart::CacheBreak => None,
                })
                .collect();
            json!({"role": "user", "content": parts})
        })
        .collect();
    let mut body = json!({
        "model": p.model,
        "messages": messages,
    });
    if let Some(t) = p.temperature {
        body["temperature"] = json!(t);
    }
    let limit = if p.endpoint.official {
        "max_completion_tokens"
    } else {
        "max_tokens"
    };
    body[limit] = json!(p.max_tokens);
    if let Some(seed) = p.seed {
        body["seed"] = json!(seed);
    }
    // Requests with the same static prefix (one bundle's stage) share a cache key, so
    // OpenAI routes them to the same cache; compatible servers may refuse unknown fields.
    let prefix = static_prefix(p);
    if p.endpoint.official && !prefix.is_empty() {
        body["prompt_cache_key"] = json!(format!("bumble-{:016x}", fnv1a(prefix.as_bytes())));
    }
    if p.structured {
        let schema = OpenAi.answer_schema(p.schema);
        body["response_format"] = json!({
            "type": "json_schema",
            "json_schema": {
                "name": p.schema_name,
                "strict": strict_compatible(&schema),
                "schema": schema,
            }
        });
    }
    body
}

fn read(body: &str) -> Result<Reading, Failure> {
    let v = json_body(body)?;
    let usage = v.get("usage");
    let reported = usage.map(|u| Usage {
        input_tokens: count(Some(u), "prompt_tokens"),
        output_tokens: count(Some(u), "completion_tokens"),
        cached_input_tokens: u
            .pointer("/prompt_tokens_details/cached_tokens")
            .and_then(Value::as_u64)
            .unwrap_or(0),
        ..Usage::default()
    });
    let model = v.get("model").and_then(Value::as_str).map(str::to_string);
    let Some(choices) = v.get("choices").and_then(Value::as_array) else {
        if let Some(err) = error_text(body) {
            return Err(Failure::transient(format!(
                "the server answered HTTP 200 with an error: {err}"
            )));
        }
        return Err(Failure::transient(format!(
            "the response has no `choices`: {}",
            excerpt(body)
        ))
        .with_usage(reported, model));
    };
    let Some(choice) = choices.first() else {
        return Err(Failure::transient(
            "the response has an empty `choices` list: the server returned no answer",
        )
        .with_usage(reported, model));
    };
    let finish = choice
        .get("finish_reason")
        .and_then(Value::as_str)
        .unwrap_or("");
    let message = choice.get("message").unwrap_or(&Value::Null);
    let text = match message.get("content") {
        Some(Value::String(s)) => s.clone(),
        // Some servers send content as a list of parts.
        Some(Value::Array(parts)) => parts
            .iter()
            .filter_map(|p| p.get("text").and_then(Value::as_str))
            .collect::<Vec<_>>()
            .join(""),
        _ => String::new(),
    };
    let stop = if let Some(refusal) = message.get("refusal").and_then(Value::as_str) {
        Stop::Unusable(format!("the model refused to answer: {refusal}"))
    } else if finish == "length" {
        Stop::Length
    } else if finish == "content_filter" {
        Stop::Unusable(
            "the provider's content filter withheld the answer (finish_reason `content_filter`)"
                .into(),
        )
    } else {
        Stop::Complete
    };
    let mut meta = std::collections::BTreeMap::new();
    if reported.is_none() {
        meta.insert("usage".into(), "not reported".into());
    }
    Ok(Reading {
        no_answer: format!(
            "the first choice has no text (finish_reason `{}`)",
            or_none(finish)
        ),
        text,
        json: None,
        model,
        usage: reported_or_unknown(reported),
        stop,
        finish_reason: finish.to_string(),
        finish_field: "finish_reason",
        request_id: v.get("id").and_then(Value::as_str).map(str::to_string),
        meta,
    })
}

/// The server's own error text: OpenAI `{"error":{"message","type","code"}}`, vLLM
/// `{"object":"error","message"}`, Ollama/llama.cpp `{"error":"…"}`.
fn error_text(body: &str) -> Option<String> {
    let v: Value = serde_json::from_str(body).ok()?;
    let err = v.get("error");
    if let Some(s) = err.and_then(Value::as_str) {
        return Some(s.to_string());
    }
    let holder = match err {
        Some(e @ Value::Object(_)) => e,
        _ => &v,
    };
    let message = holder.get("message").and_then(Value::as_str)?;
    let mut extra = Vec::new();
    for key in ["type", "code", "param"] {
        match holder.get(key) {
            Some(Value::String(s)) => extra.push(format!("{key}: {s}")),
            Some(n @ Value::Number(_)) => extra.push(format!("{key}: {n}")),
            _ => {}
        }
    }
    Some(if extra.is_empty() {
        message.to_string()
    } else {
        format!("{message} ({})", extra.join(", "))
    })
}

/// The API root of an endpoint (`…/v1`), where `/files` and `/batches` live.
fn api_root(endpoint: &Endpoint) -> &str {
    endpoint
        .url
        .strip_suffix("/chat/completions")
        .unwrap_or(&endpoint.url)
}

/// The path a batch line names: the chat endpoint's path below the API root's host
/// (`/v1/chat/completions`).
fn line_url(endpoint: &Endpoint) -> String {
    reqwest::Url::parse(&endpoint.url)
        .map(|u| u.path().to_string())
        .unwrap_or_else(|_| "/v1/chat/completions".into())
}

fn parse_json(what: &str, body: &str) -> Result<Value, String> {
    serde_json::from_str(body).map_err(|e| format!("{what}: not JSON ({e}): {}", excerpt(body)))
}

/// OpenAI Batch: the lines go up as a JSONL file (`POST /files`, purpose `batch`), a batch
/// is created on it (`POST /batches`, 24 h window), polled (`GET /batches/{id}`), and its
/// output and error files read (`GET /files/{id}/content`; lines in any order, keyed by
/// `custom_id`).
#[async_trait::async_trait]
impl BatchApi for OpenAi {
    fn limits(&self) -> BatchLimits {
        // 50,000 requests and a 200 MB input file per batch
        BatchLimits {
            max_lines: 50_000,
            max_bytes: 190_000_000,
        }
    }

    async fn submit(
        &self,
        at: Remote<'_>,
        lines: &[(String, bytes::Bytes)],
    ) -> Result<String, String> {
        let Remote { t, endpoint } = at;
        let url = line_url(endpoint);
        let mut file = Vec::new();
        for (id, body) in lines {
            // The body is the synchronous request's bytes, written in unchanged.
            file.extend_from_slice(b"{\"custom_id\":");
            file.extend_from_slice(json!(id).to_string().as_bytes());
            file.extend_from_slice(b",\"method\":\"POST\",\"url\":");
            file.extend_from_slice(json!(url).to_string().as_bytes());
            file.extend_from_slice(b",\"body\":");
            file.extend_from_slice(body);
            file.extend_from_slice(b"}\n");
        }
        let root = api_root(endpoint);
        let uploaded = ok_body(
            "uploading the batch file",
            t.post_file(
                &format!("{root}/files"),
                Upload {
                    fields: &[("purpose", "batch")],
                    file_name: "bumble-batch.jsonl",
                    file,
                },
            )
            .await?,
        )?;
        let file_id = parse_json("the uploaded file", &uploaded)?
            .get("id")
            .and_then(Value::as_str)
            .map(str::to_string)
            .ok_or("the uploaded file has no id")?;
        let body = json!({"input_file_id": file_id, "endpoint": url, "completion_window": "24h"});
        let created = ok_body(
            "creating the batch",
            t.post_json(&format!("{root}/batches"), body.to_string().into_bytes())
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
            "polling the batch",
            t.get(&format!("{}/batches/{id}", api_root(endpoint)))
                .await?,
        )?;
        let v = parse_json("the batch", &body)?;
        let status = v
            .get("status")
            .and_then(Value::as_str)
            .unwrap_or("")
            .to_string();
        let state = match status.as_str() {
            "completed" => BatchState::Ended,
            "expired" => BatchState::Expired,
            "failed" => BatchState::Failed,
            "cancelled" => BatchState::Cancelled,
            _ => BatchState::InProgress,
        };
        let n = |k: &str| {
            v.pointer(&format!("/request_counts/{k}"))
                .and_then(Value::as_u64)
                .unwrap_or(0)
        };
        Ok(BatchStatus {
            state,
            total: n("total"),
            succeeded: n("completed"),
            failed: n("failed"),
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
        let root = api_root(endpoint);
        let batch = parse_json(
            "the batch",
            &ok_body(
                "reading the batch",
                t.get(&format!("{root}/batches/{id}")).await?,
            )?,
        )?;
        let mut out = BTreeMap::new();
        for key in ["output_file_id", "error_file_id"] {
            let Some(file) = batch.get(key).and_then(Value::as_str) else {
                continue;
            };
            let text = ok_body(
                "reading the batch results",
                t.get(&format!("{root}/files/{file}/content")).await?,
            )?;
            for line in text.lines().filter(|l| !l.trim().is_empty()) {
                let v = parse_json("a result line", line)?;
                let Some(custom_id) = v.get("custom_id").and_then(Value::as_str) else {
                    continue;
                };
                let status = v.pointer("/response/status_code").and_then(Value::as_u64);
                let result = match (status, v.pointer("/response/body")) {
                    (Some(200..=299), Some(body)) => Ok(body.to_string()),
                    (Some(code), body) => Err(format!(
                        "HTTP {code}: {}",
                        body.and_then(|b| error_text(&b.to_string()))
                            .unwrap_or_else(|| "no error text".into())
                    )),
                    (None, _) => Err(v
                        .get("error")
                        .and_then(|e| e.get("message"))
                        .and_then(Value::as_str)
                        .unwrap_or("the line has no response")
                        .to_string()),
                };
                out.insert(custom_id.to_string(), result);
            }
        }
        Ok(out)
    }
}

/// The test server's side of this dialect (feature `test-server`).
#[cfg(feature = "test-server")]
mod server {
    use super::OpenAi;
    use crate::serving::{ServerSide, answer_text, image_from_data_url, max_tokens, unix_secs};
    use bumble_core::vlm::{Message, Part, Query, Role, VlmRequest, VlmResponse};
    use serde_json::{Value, json};

    fn openai_messages(body: &Value) -> Result<Vec<Message>, String> {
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

    impl ServerSide for OpenAi {
        fn routes(&self) -> &'static [&'static str] {
            &["/v1/chat/completions", "/chat/completions"]
        }

        fn read_request(&self, _path: &str, body: &Value) -> Result<(VlmRequest, String), String> {
            let schema_spec = body.pointer("/response_format/json_schema");
            let request = VlmRequest {
                messages: openai_messages(body)?,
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
                max_tokens: max_tokens(
                    body.get("max_completion_tokens")
                        .or_else(|| body.get("max_tokens")),
                ),
                seed: body.get("seed").and_then(Value::as_u64),
                query: Query::Other,
            };
            let model = body
                .get("model")
                .and_then(Value::as_str)
                .unwrap_or("test-server")
                .to_string();
            Ok((request, model))
        }

        fn write_answer(
            &self,
            answer: &VlmResponse,
            model: &str,
            _structured: bool,
            n: u64,
        ) -> Value {
            let (input, output) = (answer.usage.input_tokens, answer.usage.output_tokens);
            json!({
                "id": format!("chatcmpl-bumble-{n}"),
                "object": "chat.completion",
                "created": unix_secs(),
                "model": model,
                "choices": [{
                    "index": 0,
                    "message": {"role": "assistant", "content": answer_text(answer), "refusal": Value::Null},
                    "logprobs": Value::Null,
                    "finish_reason": "stop"
                }],
                "usage": {"prompt_tokens": input, "completion_tokens": output, "total_tokens": input + output,
                    "prompt_tokens_details": {"cached_tokens": answer.usage.cached_input_tokens}}
            })
        }

        fn write_error(&self, _status: u16, message: &str, kind: &str) -> Value {
            json!({"error": {"message": message, "type": kind, "code": Value::Null}})
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strictness() {
        let strict = json!({"type": "object", "additionalProperties": false,
            "properties": {"a": {"type": "string", "enum": ["x"]}}, "required": ["a"]});
        assert!(strict_compatible(&strict));
        let optional = json!({"type": "object", "additionalProperties": false,
            "properties": {"a": {"type": "string"}, "b": {"type": "string"}}, "required": ["a"]});
        assert!(!strict_compatible(&optional));
        let open =
            json!({"type": "object", "properties": {"a": {"type": "string"}}, "required": ["a"]});
        assert!(!strict_compatible(&open));
    }

    #[test]
    fn error_bodies_of_compatible_servers() {
        assert_eq!(
            error_text(r#"{"error":{"message":"Bad key","type":"invalid_request_error","code":"invalid_api_key","param":null}}"#).as_deref(),
            Some("Bad key (type: invalid_request_error, code: invalid_api_key)")
        );
        assert_eq!(
            error_text(r#"{"object":"error","message":"model not found","type":"NotFoundError","param":null,"code":404}"#).as_deref(),
            Some("model not found (type: NotFoundError, code: 404)")
        );
        assert_eq!(
            error_text(r#"{"error":"model 'llava' not found"}"#).as_deref(),
            Some("model 'llava' not found")
        );
        assert_eq!(error_text("<html>502</html>"), None);
    }
}
