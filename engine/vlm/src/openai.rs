//! OpenAI Chat Completions, as spoken by api.openai.com and by OpenAI-compatible servers
//! (vLLM, Ollama, llama.cpp server, LM Studio, OpenRouter, Gemini's OpenAI endpoint).

use crate::http::{Failure, Parsed, Prepared, PreparedPart};
use crate::json::excerpt;
use bumble_core::vlm::{Role, Usage};
use serde_json::{Value, json};

pub(crate) fn role(r: Role) -> &'static str {
    match r {
        Role::System => "system",
        Role::User => "user",
        Role::Assistant => "assistant",
    }
}

/// Strict mode needs every object closed and every property required; other schemas are
/// sent non-strict (servers still use them for guided decoding).
pub(crate) fn strict_compatible(schema: &Value) -> bool {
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

pub(crate) fn body(p: &Prepared<'_>) -> Value {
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
                .map(|part| match part {
                    PreparedPart::Text(t) => json!({"type": "text", "text": t}),
                    PreparedPart::Image(img) => json!({
                        "type": "image_url",
                        "image_url": {
                            // `data:MIME;base64,…`, written straight into the body
                            "url": crate::wire::image_slot(img, true),
                            "detail": p.detail,
                        }
                    }),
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
    let limit = if p.max_completion_tokens {
        "max_completion_tokens"
    } else {
        "max_tokens"
    };
    body[limit] = json!(p.max_tokens);
    if let Some(seed) = p.seed {
        body["seed"] = json!(seed);
    }
    if p.structured {
        let schema = crate::wire::openai_schema(p.schema);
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

pub(crate) fn parse(body: &str, max_tokens: u32) -> Result<Parsed, Failure> {
    let v: Value = serde_json::from_str(body).map_err(|e| {
        Failure::transient(format!(
            "the body is not valid JSON ({e}); it starts {}",
            excerpt(body)
        ))
    })?;
    let usage = v.get("usage");
    let count = |k: &str| {
        usage
            .and_then(|u| u.get(k))
            .and_then(Value::as_u64)
            .unwrap_or(0)
    };
    let billed = Usage {
        input_tokens: count("prompt_tokens"),
        output_tokens: count("completion_tokens"),
        cached_input_tokens: usage
            .and_then(|u| u.pointer("/prompt_tokens_details/cached_tokens"))
            .and_then(Value::as_u64)
            .unwrap_or(0),
    };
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
        )));
    };
    let Some(choice) = choices.first() else {
        return Err(Failure::transient(
            "the response has an empty `choices` list: the server returned no answer",
        ));
    };
    let finish = choice
        .get("finish_reason")
        .and_then(Value::as_str)
        .unwrap_or("");
    let message = choice.get("message").unwrap_or(&Value::Null);
    if let Some(refusal) = message.get("refusal").and_then(Value::as_str) {
        return Err(Failure::billed(
            format!("the model refused to answer: {refusal}"),
            billed,
            model,
        ));
    }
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
    if finish == "length" {
        return Err(Failure::billed(
            format!(
                "the answer was cut off at max_tokens = {max_tokens} (finish_reason `length`); \
                 raise vlm.max_tokens. It starts {}",
                excerpt(&text)
            ),
            billed,
            model,
        ));
    }
    if finish == "content_filter" {
        return Err(Failure::billed(
            "the provider's content filter withheld the answer (finish_reason `content_filter`)",
            billed,
            model,
        ));
    }
    if text.trim().is_empty() {
        return Err(Failure::transient(format!(
            "the first choice has no text (finish_reason `{}`)",
            if finish.is_empty() { "none" } else { finish }
        )));
    }
    let mut parsed = Parsed {
        text,
        json: None,
        model,
        usage: billed,
        meta: Default::default(),
    };
    if !finish.is_empty() {
        parsed.meta.insert("finish_reason".into(), finish.into());
    }
    if let Some(id) = v.get("id").and_then(Value::as_str) {
        parsed.meta.insert("request_id".into(), id.into());
    }
    if usage.is_none() {
        parsed.meta.insert("usage".into(), "not reported".into());
    }
    Ok(parsed)
}

/// The server's own error text: OpenAI `{"error":{"message","type","code"}}`, vLLM
/// `{"object":"error","message"}`, Ollama/llama.cpp `{"error":"…"}`.
pub(crate) fn error_text(body: &str) -> Option<String> {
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
