//! Google Gemini `generateContent`: `systemInstruction`, `inline_data` images, and the answer
//! schema as `responseSchema` in Gemini's OpenAPI subset.

use crate::http::{Failure, Parsed, Prepared, PreparedMessage, PreparedPart};
use crate::json::excerpt;
use bumble_core::vlm::{Role, Usage};
use serde_json::{Map, Value, json};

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
        .map(|part| match part {
            PreparedPart::Text(t) => json!({"text": t}),
            PreparedPart::Image(img) => {
                json!({"inline_data": {"mime_type": img.mime.as_str(), "data": crate::wire::image_slot(img, false)}})
            }
        })
        .collect()
}

pub(crate) fn body(p: &Prepared<'_>) -> Value {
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
    let system = if p.system_inline && !system.is_empty() {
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

pub(crate) fn parse(body: &str, max_tokens: u32) -> Result<Parsed, Failure> {
    let v: Value = serde_json::from_str(body).map_err(|e| {
        Failure::transient(format!(
            "the body is not valid JSON ({e}); it starts {}",
            excerpt(body)
        ))
    })?;
    if let Some(err) = v.get("error").and_then(|_| error_text(body)) {
        return Err(Failure::transient(format!(
            "the server answered HTTP 200 with an error: {err}"
        )));
    }
    let usage = v.get("usageMetadata");
    let count = |k: &str| {
        usage
            .and_then(|u| u.get(k))
            .and_then(Value::as_u64)
            .unwrap_or(0)
    };
    let billed = Usage {
        input_tokens: count("promptTokenCount"),
        // Thinking tokens are billed as output.
        output_tokens: count("candidatesTokenCount") + count("thoughtsTokenCount"),
        cached_input_tokens: count("cachedContentTokenCount"),
    };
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
                billed,
                model,
            ),
            None => {
                Failure::transient("the response has no candidates: the server returned no answer")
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
    if finish == "MAX_TOKENS" {
        return Err(Failure::billed(
            format!(
                "the answer was cut off at max_tokens = {max_tokens} (finishReason `MAX_TOKENS`); \
                 raise vlm.max_tokens. It starts {}",
                excerpt(&text)
            ),
            billed,
            model,
        ));
    }
    if text.trim().is_empty() {
        return Err(match finish {
            "SAFETY" | "PROHIBITED_CONTENT" | "BLOCKLIST" | "SPII" | "RECITATION" => {
                Failure::billed(
                    format!(
                        "Gemini withheld the answer (finishReason `{finish}`): the candidate has \
                         no parts"
                    ),
                    billed,
                    model,
                )
            }
            "" => Failure::transient("the candidate has no text"),
            other => Failure::transient(format!(
                "the candidate has no text (finishReason `{other}`)"
            )),
        });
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
    if let Some(id) = v.get("responseId").and_then(Value::as_str) {
        parsed.meta.insert("request_id".into(), id.into());
    }
    Ok(parsed)
}

/// `{"error":{"code","message","status"}}` (sometimes wrapped in a one-element array).
pub(crate) fn error_text(body: &str) -> Option<String> {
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
