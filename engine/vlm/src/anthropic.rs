//! Anthropic Messages API: system prompt at the top level, images as base64 `image` blocks,
//! the answer schema as a tool that `tool_choice` forces (its input is the answer).

use crate::http::{Failure, Parsed, Prepared, PreparedMessage, PreparedPart};
use crate::json::excerpt;
use bumble_core::vlm::{Role, Usage};
use serde_json::{Value, json};

fn content(m: &PreparedMessage) -> Vec<Value> {
    m.parts
        .iter()
        .map(|part| match part {
            PreparedPart::Text(t) => json!({"type": "text", "text": t}),
            PreparedPart::Image(img) => json!({
                "type": "image",
                "source": {"type": "base64", "media_type": img.mime.as_str(), "data": crate::wire::image_slot(img, false)},
            }),
        })
        .collect()
}

pub(crate) fn body(p: &Prepared<'_>) -> Value {
    let system: Vec<String> = p
        .messages
        .iter()
        .filter(|m| m.role == Role::System)
        .map(PreparedMessage::joined_text)
        .collect();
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
            json!({"role": role, "content": content(m)})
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
            "input_schema": crate::wire::anthropic_schema(p.schema),
        }]);
        body["tool_choice"] = json!({"type": "tool", "name": p.schema_name});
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
    if v.get("type").and_then(Value::as_str) == Some("error") {
        let err = error_text(body).unwrap_or_else(|| excerpt(body));
        return Err(Failure::transient(format!(
            "the server answered HTTP 200 with an error: {err}"
        )));
    }
    let usage = v.get("usage");
    let count = |k: &str| {
        usage
            .and_then(|u| u.get(k))
            .and_then(Value::as_u64)
            .unwrap_or(0)
    };
    // Anthropic's `input_tokens` leaves out what was read from or written to the cache.
    let billed = Usage {
        input_tokens: count("input_tokens")
            + count("cache_read_input_tokens")
            + count("cache_creation_input_tokens"),
        output_tokens: count("output_tokens"),
        cached_input_tokens: count("cache_read_input_tokens"),
    };
    let model = v.get("model").and_then(Value::as_str).map(str::to_string);
    let Some(blocks) = v.get("content").and_then(Value::as_array) else {
        return Err(Failure::transient(format!(
            "the response has no `content`: {}",
            excerpt(body)
        )));
    };
    let stop = v.get("stop_reason").and_then(Value::as_str).unwrap_or("");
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
    if stop == "max_tokens" {
        return Err(Failure::billed(
            format!(
                "the answer was cut off at max_tokens = {max_tokens} (stop_reason `max_tokens`); \
                 raise vlm.max_tokens. It starts {}",
                excerpt(&text)
            ),
            billed,
            model,
        ));
    }
    if stop == "refusal" {
        return Err(Failure::billed(
            format!(
                "the model refused to answer (stop_reason `refusal`): {}",
                excerpt(&text)
            ),
            billed,
            model,
        ));
    }
    let (text, json) = match tool_input {
        Some(input @ Value::Object(_)) => (input.to_string(), Some(input)),
        _ if text.trim().is_empty() => {
            return Err(Failure::transient(format!(
                "the answer has no text and no tool input (stop_reason `{}`, {} block(s))",
                if stop.is_empty() { "none" } else { stop },
                blocks.len()
            )));
        }
        _ => (text, None),
    };
    let mut parsed = Parsed {
        text,
        json,
        model,
        usage: billed,
        meta: Default::default(),
    };
    if !stop.is_empty() {
        parsed.meta.insert("finish_reason".into(), stop.into());
    }
    if let Some(id) = v.get("id").and_then(Value::as_str) {
        parsed.meta.insert("request_id".into(), id.into());
    }
    Ok(parsed)
}

/// `{"type":"error","error":{"type","message"}}`.
pub(crate) fn error_text(body: &str) -> Option<String> {
    let v: Value = serde_json::from_str(body).ok()?;
    let err = v.get("error")?;
    let message = err.get("message").and_then(Value::as_str)?;
    Some(match err.get("type").and_then(Value::as_str) {
        Some(t) => format!("{message} (type: {t})"),
        None => message.to_string(),
    })
}
