//! Google Gemini `generateContent`: `systemInstruction`, `inline_data` images, and the answer
//! schema as `responseSchema` in Gemini's OpenAPI subset.

use crate::dialect::{
    BatchApi, BatchLimits, BatchState, BatchStatus, Dialect, Endpoint, Failure, LineResult,
    Prepared, PreparedMessage, PreparedPart, Reading, Remote, Stop, Submitted, count, json_body,
    ok_body, reported_or_unknown,
};
use bumble_core::vlm::{Role, Usage};
use serde_json::{Map, Value, json};
use std::collections::BTreeMap;

/// The Gemini `generateContent` dialect.
pub(crate) struct Gemini;

impl Dialect for Gemini {
    fn name(&self) -> &'static str {
        "gemini"
    }

    fn default_base_url(&self) -> &'static str {
        "https://generativelanguage.googleapis.com"
    }

    fn key_variables(&self) -> &'static [&'static str] {
        &["GEMINI_API_KEY", "GOOGLE_API_KEY"]
    }

    fn model_name(&self, spec_model: &str) -> String {
        spec_model
            .strip_prefix("models/")
            .unwrap_or(spec_model)
            .to_string()
    }

    fn endpoint(&self, base: &str, model: &str) -> Result<Endpoint, String> {
        let versioned = base.ends_with("/v1beta") || base.ends_with("/v1");
        if !versioned && (base.ends_with("/v1alpha") || base.contains("/v1beta/")) {
            return Err(format!(
                "base URL `{base}` names an API version bumble does not speak: end it with \
                 `/v1beta` (default, structured output) or `/v1` (answers as JSON in text), or \
                 give the host only"
            ));
        }
        let prefix = if versioned {
            base.to_string()
        } else {
            format!("{base}/v1beta")
        };
        let url = format!("{prefix}/models/{model}:generateContent");
        // The v1 API has no `systemInstruction` and no `responseSchema`.
        let v1 = url.contains("/v1/models/");
        let official = reqwest::Url::parse(&url)
            .is_ok_and(|u| u.host_str() == Some("generativelanguage.googleapis.com"));
        Ok(Endpoint {
            url,
            native_schema: !v1,
            system_message: !v1,
            official,
        })
    }

    // The key goes in a header, not in `?key=`, so URLs in errors stay clean.
    fn auth_header(&self, key: &str) -> (&'static str, String) {
        ("x-goog-api-key", key.to_string())
    }

    fn answer_schema(&self, schema: &Value) -> Value {
        to_gemini_schema(schema)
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

/// Converts a JSON schema to the OpenAPI subset Gemini's `responseSchema` accepts.
///
/// Local `$ref`s (`#/$defs/…`, `#/definitions/…`) are inlined; `type: [T, "null"]` becomes
/// `type: T, nullable: true`; `const` becomes a one-value `enum`; `oneOf` becomes `anyOf`;
/// enums of non-strings and keywords Gemini rejects (`additionalProperties`, `$schema`,
/// `$id`, `examples`, `not`, `if`, `patternProperties`, `minLength`, `pattern`, …) are
/// dropped; types are upper-case; `propertyOrdering` is kept (restricted to the properties).
pub fn to_gemini_schema(schema: &Value) -> Value {
    convert(schema, schema, 0)
}

/// The keywords Gemini's structured output documents for `responseSchema` (besides `type`,
/// `enum`, `properties`, `required`, `items` and `anyOf`, which are converted below). String
/// lengths and patterns are not in it: the agent validates them itself.
const KEEP: &[&str] = &[
    "format",
    "title",
    "description",
    "nullable",
    "minItems",
    "maxItems",
    "minimum",
    "maximum",
];

fn resolve<'a>(root: &'a Value, reference: &str) -> Option<&'a Value> {
    let path = reference.strip_prefix("#/")?;
    path.split('/').try_fold(root, |node, key| {
        node.get(key.replace("~1", "/").replace("~0", "~"))
    })
}

fn convert(node: &Value, root: &Value, depth: usize) -> Value {
    let Value::Object(o) = node else {
        return json!({});
    };
    if depth > 32 {
        return json!({});
    }
    if let Some(target) = o
        .get("$ref")
        .and_then(Value::as_str)
        .and_then(|r| resolve(root, r))
    {
        return convert(target, root, depth + 1);
    }
    let mut out = Map::new();
    match o.get("type") {
        Some(Value::String(t)) => {
            if t == "null" {
                out.insert("nullable".into(), json!(true));
            } else {
                out.insert("type".into(), json!(t.to_uppercase()));
            }
        }
        Some(Value::Array(types)) => {
            let names: Vec<&str> = types.iter().filter_map(Value::as_str).collect();
            if names.contains(&"null") {
                out.insert("nullable".into(), json!(true));
            }
            if let Some(t) = names.iter().find(|t| **t != "null") {
                out.insert("type".into(), json!(t.to_uppercase()));
            }
        }
        _ => {}
    }
    for key in KEEP {
        if let Some(v) = o.get(*key) {
            out.insert((*key).into(), v.clone());
        }
    }
    let string_enum = |values: &[Value]| -> Option<Value> {
        values
            .iter()
            .all(Value::is_string)
            .then(|| Value::Array(values.to_vec()))
    };
    if let Some(e) = o
        .get("enum")
        .and_then(Value::as_array)
        .and_then(|e| string_enum(e))
    {
        out.insert("enum".into(), e);
    } else if let Some(c @ Value::String(_)) = o.get("const") {
        out.insert("enum".into(), json!([c]));
    }
    if out.contains_key("enum") && !out.contains_key("type") {
        out.insert("type".into(), json!("STRING"));
    }
    if let Some(Value::Object(props)) = o.get("properties") {
        let converted: Map<String, Value> = props
            .iter()
            .map(|(k, v)| (k.clone(), convert(v, root, depth + 1)))
            .collect();
        if let Some(Value::Array(required)) = o.get("required") {
            let required: Vec<Value> = required
                .iter()
                .filter(|r| r.as_str().is_some_and(|r| props.contains_key(r)))
                .cloned()
                .collect();
            out.insert("required".into(), Value::Array(required));
        }
        // Gemini writes keys in `propertyOrdering` order: keep the schema's order (names it
        // has), so reasoning comes before the answer.
        if let Some(Value::Array(order)) = o.get(crate::wire::PROPERTY_ORDERING) {
            let order: Vec<Value> = order
                .iter()
                .filter(|n| n.as_str().is_some_and(|n| props.contains_key(n)))
                .cloned()
                .collect();
            out.insert(crate::wire::PROPERTY_ORDERING.into(), Value::Array(order));
        }
        out.insert("properties".into(), Value::Object(converted));
        out.entry("type").or_insert(json!("OBJECT"));
    }
    if let Some(items) = o.get("items") {
        out.insert("items".into(), convert(items, root, depth + 1));
        out.entry("type").or_insert(json!("ARRAY"));
    }
    let alternatives = o
        .get("anyOf")
        .or_else(|| o.get("oneOf"))
        .and_then(Value::as_array);
    if let Some(alts) = alternatives {
        let alts: Vec<Value> = alts.iter().map(|a| convert(a, root, depth + 1)).collect();
        out.insert("anyOf".into(), Value::Array(alts));
    }
    Value::Object(out)
}

fn parts(m: &PreparedMessage) -> Vec<Value> {
    m.parts
        .iter()
        .filter_map(|part| match part {
            PreparedPart::Text(t) => Some(json!({"text": t})),
            PreparedPart::Image(img) => Some(
                json!({"inline_data": {"mime_type": img.mime.as_str(), "data": crate::wire::image_slot(img, false)}}),
            ),
            // Gemini caches a shared prefix implicitly.
            PreparedPart::CacheBreak => None,
        })
        .collect()
}

fn body(p: &Prepared<'_>) -> Value {
    let system: Vec<Value> = p
        .messages
        .iter()
        .filter(|m| m.role == Role::System)
        .flat_map(parts)
        .collect();
    let mut contents: Vec<Value> = p
        .messages
        .iter()
        .filter(|m| m.role != Role::System)
        .map(|m| {
            let role = if m.role == Role::Assistant {
                "model"
            } else {
                "user"
            };
            json!({"role": role, "parts": parts(m)})
        })
        .collect();
    // The v1 API has no `systemInstruction`: the system text leads the first user turn.
    let system = if !p.endpoint.system_message && !system.is_empty() {
        if let Some(first) = contents
            .iter_mut()
            .find(|c| c["role"] == "user")
            .and_then(|c| c.get_mut("parts"))
            .and_then(Value::as_array_mut)
        {
            let mut merged = system;
            merged.append(first);
            *first = merged;
        }
        Vec::new()
    } else {
        system
    };
    let mut config = json!({"maxOutputTokens": p.max_tokens});
    if let Some(t) = p.temperature {
        config["temperature"] = json!(t);
    }
    if let Some(seed) = p.seed {
        // Gemini's seed is an int32.
        config["seed"] = json!(seed % (i32::MAX as u64));
    }
    if p.structured {
        config["responseMimeType"] = json!("application/json");
        config["responseSchema"] = to_gemini_schema(p.schema);
    }
    let mut body = json!({"contents": contents, "generationConfig": config});
    if !system.is_empty() {
        body["systemInstruction"] = json!({"parts": system});
    }
    body
}

fn read(body: &str) -> Result<Reading, Failure> {
    let v = json_body(body)?;
    if let Some(err) = v.get("error").and_then(|_| error_text(body)) {
        return Err(Failure::transient(format!(
            "the server answered HTTP 200 with an error: {err}"
        )));
    }
    let reported = v.get("usageMetadata").map(|u| Usage {
        input_tokens: count(Some(u), "promptTokenCount"),
        // Thinking tokens are billed as output.
        output_tokens: count(Some(u), "candidatesTokenCount")
            + count(Some(u), "thoughtsTokenCount"),
        cached_input_tokens: count(Some(u), "cachedContentTokenCount"),
        ..Usage::default()
    });
    let model = v
        .get("modelVersion")
        .and_then(Value::as_str)
        .map(str::to_string);
    let candidates = v.get("candidates").and_then(Value::as_array);
    let Some(candidate) = candidates.and_then(|c| c.first()) else {
        let block = v
            .pointer("/promptFeedback/blockReason")
            .and_then(Value::as_str);
        return Err(match block {
            Some(reason) => Failure::billed(
                format!("Gemini blocked the prompt (blockReason `{reason}`): no candidates"),
                reported_or_unknown(reported),
                model,
            ),
            None => {
                Failure::transient("the response has no candidates: the server returned no answer")
                    .with_usage(reported, model)
            }
        });
    };
    let finish = candidate
        .get("finishReason")
        .and_then(Value::as_str)
        .unwrap_or("");
    let texts: Vec<&str> = candidate
        .pointer("/content/parts")
        .and_then(Value::as_array)
        .map(|ps| {
            ps.iter()
                .filter(|p| p.get("thought").and_then(Value::as_bool) != Some(true))
                .filter_map(|p| p.get("text").and_then(Value::as_str))
                .collect()
        })
        .unwrap_or_default();
    let text = texts.join("");
    let empty = text.trim().is_empty();
    let stop = match finish {
        "MAX_TOKENS" => Stop::Length,
        // Withheld for safety or recitation: asking the same again gets the same, so even a
        // partial answer is a billed failure, never re-asked.
        "SAFETY" | "PROHIBITED_CONTENT" | "BLOCKLIST" | "SPII" | "RECITATION" | "IMAGE_SAFETY" => {
            Stop::Unusable(if empty {
                format!(
                    "Gemini withheld the answer (finishReason `{finish}`): the candidate has no parts"
                )
            } else {
                format!(
                    "Gemini withheld the answer (finishReason `{finish}`) after {} characters: \
                     {}",
                    text.chars().count(),
                    crate::json::excerpt(&text)
                )
            })
        }
        _ => Stop::Complete,
    };
    let no_answer = if finish.is_empty() {
        "the candidate has no text".to_string()
    } else {
        format!("the candidate has no text (finishReason `{finish}`)")
    };
    Ok(Reading {
        text,
        json: None,
        model,
        usage: reported_or_unknown(reported),
        stop,
        finish_reason: finish.to_string(),
        finish_field: "finishReason",
        request_id: v
            .get("responseId")
            .and_then(Value::as_str)
            .map(str::to_string),
        no_answer,
        meta: Default::default(),
    })
}

/// `{"error":{"code","message","status"}}` (sometimes wrapped in a one-element array).
fn error_text(body: &str) -> Option<String> {
    let v: Value = serde_json::from_str(body).ok()?;
    let v = match &v {
        Value::Array(a) => a.first()?.clone(),
        _ => v,
    };
    let err = v.get("error")?;
    let message = err.get("message").and_then(Value::as_str)?;
    Some(match err.get("status").and_then(Value::as_str) {
        Some(s) => format!("{message} (status: {s})"),
        None => message.to_string(),
    })
}

/// The test server's side of this dialect (feature `test-server`).
#[cfg(feature = "test-server")]
mod server {
    use super::Gemini;
    use crate::serving::{ServerSide, answer_text, image_from_base64, max_tokens};
    use bumble_core::vlm::{Message, Part, Query, Role, VlmRequest, VlmResponse};
    use serde_json::{Value, json};

    fn gemini_parts(parts: Option<&Value>) -> Result<Vec<Part>, String> {
        parts
            .and_then(Value::as_array)
            .ok_or("a content has no parts")?
            .iter()
            .map(|p| {
                if let Some(text) = p.get("text").and_then(Value::as_str) {
                    Ok(Part::Text { text: text.into() })
                } else if let Some(data) = p.pointer("/inline_data/data").and_then(Value::as_str) {
                    image_from_base64(data).map(Part::Image)
                } else {
                    Err(format!("unknown part {p}"))
                }
            })
            .collect()
    }

    impl ServerSide for Gemini {
        fn routes(&self) -> &'static [&'static str] {
            &["/v1beta/models/{model}", "/v1/models/{model}"]
        }

        fn read_request(&self, path: &str, body: &Value) -> Result<(VlmRequest, String), String> {
            let model = path
                .rsplit('/')
                .next()
                .and_then(|m| m.strip_suffix(":generateContent"))
                .ok_or_else(|| format!("`{path}` is not MODEL:generateContent"))?
                .to_string();
            let mut messages = Vec::new();
            if let Some(system) = body.get("systemInstruction") {
                let text: Vec<String> = gemini_parts(system.get("parts"))?
                    .into_iter()
                    .filter_map(|p| match p {
                        Part::Text { text } => Some(text),
                        Part::Image(_) | Part::CacheBreak => None,
                    })
                    .collect();
                messages.push(Message::text(Role::System, text.join("\n\n")));
            }
            for c in body
                .get("contents")
                .and_then(Value::as_array)
                .ok_or("`contents` is missing")?
            {
                let role = match c.get("role").and_then(Value::as_str) {
                    Some("user") => Role::User,
                    Some("model") => Role::Assistant,
                    other => return Err(format!("unknown role {other:?}")),
                };
                messages.push(Message {
                    role,
                    parts: gemini_parts(c.get("parts"))?,
                });
            }
            let config = body.get("generationConfig");
            let request = VlmRequest {
                messages,
                schema: config
                    .and_then(|c| c.get("responseSchema"))
                    .cloned()
                    .unwrap_or(Value::Null),
                schema_name: "answer".into(),
                temperature: config
                    .and_then(|c| c.get("temperature"))
                    .and_then(Value::as_f64)
                    .unwrap_or(0.0),
                max_tokens: max_tokens(config.and_then(|c| c.get("maxOutputTokens"))),
                seed: config.and_then(|c| c.get("seed")).and_then(Value::as_u64),
                query: Query::Other,
            };
            Ok((request, model))
        }

        fn write_answer(
            &self,
            answer: &VlmResponse,
            model: &str,
            _structured: bool,
            n: u64,
        ) -> Value {
            let u = &answer.usage;
            json!({
                "candidates": [{
                    "content": {"parts": [{"text": answer_text(answer)}], "role": "model"},
                    "finishReason": "STOP",
                    "index": 0
                }],
                "usageMetadata": {"promptTokenCount": u.input_tokens, "candidatesTokenCount": u.output_tokens,
                    "cachedContentTokenCount": u.cached_input_tokens,
                    "totalTokenCount": u.input_tokens + u.output_tokens},
                "modelVersion": model,
                "responseId": format!("bumble-{n}")
            })
        }

        fn write_error(&self, status: u16, message: &str, kind: &str) -> Value {
            let status_name = match status {
                400 => "INVALID_ARGUMENT",
                503 => "UNAVAILABLE",
                _ => kind,
            };
            json!({"error": {"code": status, "message": message, "status": status_name}})
        }
    }
}

/// The API root of an endpoint (`…/v1beta`), where `batches/{id}` lives.
fn api_root(endpoint: &Endpoint) -> &str {
    endpoint
        .url
        .rsplit_once("/models/")
        .map_or(endpoint.url.as_str(), |(root, _)| root)
}

fn parse(what: &str, text: &str) -> Result<Value, String> {
    serde_json::from_str(text).map_err(|e| format!("{what} is not JSON: {e}"))
}

/// An int64 count, which the API writes as a string (`"12"`).
fn count_of(v: &Value, pointer: &str) -> u64 {
    match v.pointer(pointer) {
        Some(Value::String(s)) => s.parse().unwrap_or(0),
        Some(n) => n.as_u64().unwrap_or(0),
        None => 0,
    }
}

/// Gemini batch mode: the lines go inline (`models/{model}:batchGenerateContent` with
/// `batch.input_config.requests.requests: [{request, metadata: {key}}]`), which returns a
/// long-running operation named `batches/{id}`; `GET batches/{id}` reports
/// `metadata.state` (`BATCH_STATE_PENDING` / `RUNNING` / `SUCCEEDED` / `FAILED` /
/// `CANCELLED` / `EXPIRED`) and `metadata.batchStats`, and once `done` its
/// `response.inlinedResponses.inlinedResponses` hold one `{response | error, metadata}` per
/// request in request order.
#[async_trait::async_trait]
impl BatchApi for Gemini {
    fn limits(&self) -> BatchLimits {
        // inline requests are limited to 20 MB per batch
        BatchLimits {
            max_lines: 50_000,
            max_bytes: 19_000_000,
        }
    }

    async fn submit(
        &self,
        at: Remote<'_>,
        lines: &[(String, bytes::Bytes)],
    ) -> Result<String, String> {
        let Remote { t, endpoint } = at;
        let url = endpoint
            .url
            .strip_suffix(":generateContent")
            .map(|u| format!("{u}:batchGenerateContent"))
            .ok_or("the endpoint is not MODEL:generateContent")?;
        let mut body =
            b"{\"batch\":{\"display_name\":\"bumble\",\"input_config\":{\"requests\":{\"requests\":["
                .to_vec();
        for (i, (id, request)) in lines.iter().enumerate() {
            if i > 0 {
                body.push(b',');
            }
            // the synchronous request's bytes, unchanged
            body.extend_from_slice(b"{\"request\":");
            body.extend_from_slice(request);
            body.extend_from_slice(b",\"metadata\":{\"key\":");
            body.extend_from_slice(json!(id).to_string().as_bytes());
            body.extend_from_slice(b"}}");
        }
        body.extend_from_slice(b"]}}}}");
        let created = ok_body("creating the batch", t.post_json(&url, body).await?)?;
        parse("the created batch", &created)?
            .get("name")
            .and_then(Value::as_str)
            .map(str::to_string)
            .ok_or_else(|| "the created batch operation has no name".to_string())
    }

    async fn poll(&self, at: Remote<'_>, id: &str) -> Result<BatchStatus, String> {
        let Remote { t, endpoint } = at;
        let body = ok_body(
            "polling the batch",
            t.get(&format!("{}/{id}", api_root(endpoint))).await?,
        )?;
        let v = parse("the batch", &body)?;
        let status = v
            .pointer("/metadata/state")
            .and_then(Value::as_str)
            .unwrap_or("")
            .to_string();
        let word = status
            .trim_start_matches("BATCH_STATE_")
            .trim_start_matches("JOB_STATE_");
        let done = v.get("done").and_then(Value::as_bool).unwrap_or(false);
        let state = match word {
            "SUCCEEDED" => BatchState::Ended,
            "EXPIRED" => BatchState::Expired,
            "FAILED" => BatchState::Failed,
            "CANCELLED" => BatchState::Cancelled,
            _ if done && v.get("error").is_some() => BatchState::Failed,
            _ if done => BatchState::Ended,
            _ => BatchState::InProgress,
        };
        Ok(BatchStatus {
            state,
            total: count_of(&v, "/metadata/batchStats/requestCount"),
            succeeded: count_of(&v, "/metadata/batchStats/successfulRequestCount"),
            failed: count_of(&v, "/metadata/batchStats/failedRequestCount"),
            provider_status: status,
        })
    }

    async fn results(
        &self,
        at: Remote<'_>,
        batch: Submitted<'_>,
    ) -> Result<BTreeMap<String, LineResult>, String> {
        let Remote { t, endpoint } = at;
        let Submitted { id, custom_ids } = batch;
        let body = ok_body(
            "reading the batch",
            t.get(&format!("{}/{id}", api_root(endpoint))).await?,
        )?;
        let v = parse("the batch", &body)?;
        let Some(lines) = v
            .pointer("/response/inlinedResponses/inlinedResponses")
            .and_then(Value::as_array)
        else {
            if v.pointer("/response/responsesFile").is_some() {
                return Err(
                    "the batch answered in a responses file; bumble submits inline \
                            requests and reads inline responses only"
                        .into(),
                );
            }
            return Ok(BTreeMap::new());
        };
        let mut out = BTreeMap::new();
        for (n, line) in lines.iter().enumerate() {
            // the key when the API echoes it, else the request at the same position
            let Some(custom_id) = line
                .pointer("/metadata/key")
                .and_then(Value::as_str)
                .map(str::to_string)
                .or_else(|| custom_ids.get(n).cloned())
            else {
                continue;
            };
            let result = match (line.get("response"), line.get("error")) {
                (Some(r), _) => Ok(r.to_string()),
                (None, Some(e)) => Err(e
                    .get("message")
                    .and_then(Value::as_str)
                    .unwrap_or("the line failed")
                    .to_string()),
                (None, None) => Err("the line has no response".into()),
            };
            out.insert(custom_id, result);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schema_conversion_drops_what_gemini_rejects() {
        let schema = json!({
            "$schema": "https://json-schema.org/draft/2020-12/schema",
            "type": "object",
            "additionalProperties": false,
            "properties": {
                "reasoning": {"type": ["string", "null"], "description": "why"},
                "skill_name": {"type": "string", "enum": ["goto", "pick"]},
                "kind": {"const": "stage1"},
                "count": {"type": "integer", "enum": [1, 2], "minimum": 0},
                "ids": {"type": "array", "items": {"$ref": "#/$defs/id"}, "maxItems": 3},
                "choice": {"oneOf": [{"type": "string"}, {"type": "number"}]}
            },
            "required": ["skill_name", "missing"],
            "$defs": {"id": {"type": "string", "pattern": "^[A-Z]$", "examples": ["A"]}}
        });
        let expected = json!({
            "type": "OBJECT",
            "properties": {
                "reasoning": {"type": "STRING", "nullable": true, "description": "why"},
                "skill_name": {"type": "STRING", "enum": ["goto", "pick"]},
                "kind": {"type": "STRING", "enum": ["stage1"]},
                "count": {"type": "INTEGER", "minimum": 0},
                "ids": {"type": "ARRAY", "items": {"type": "STRING"}, "maxItems": 3},
                "choice": {"anyOf": [{"type": "STRING"}, {"type": "NUMBER"}]}
            },
            "required": ["skill_name"]
        });
        assert_eq!(to_gemini_schema(&schema), expected);
    }

    #[test]
    fn error_body_variants() {
        let body =
            r#"{"error":{"code":400,"message":"API key not valid.","status":"INVALID_ARGUMENT"}}"#;
        assert_eq!(
            error_text(body).as_deref(),
            Some("API key not valid. (status: INVALID_ARGUMENT)")
        );
        let wrapped = format!("[{body}]");
        assert_eq!(
            error_text(&wrapped).as_deref(),
            Some("API key not valid. (status: INVALID_ARGUMENT)")
        );
    }
}
