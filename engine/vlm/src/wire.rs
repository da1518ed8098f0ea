//! The answer schema as each provider's structured-output mode takes it, and request bodies
//! written with the schema's properties in the order the prompt asks for them.
//!
//! OpenAI strict mode and Gemini write an answer's keys in schema order, so the order of
//! `properties` on the wire decides whether the model reasons before it answers. Our JSON
//! values keep their keys sorted (`BTreeMap`, deterministic journals), so the order travels as
//! a `propertyOrdering` list (Gemini's own keyword; the agent's schemas carry it) and
//! [`to_vec`] writes `properties` in that order. For providers that do not take
//! `propertyOrdering` the list is moved to a private key that [`to_vec`] reads and never writes.
//!
//! Each provider gets only the keywords its documented structured-output subset supports;
//! the rest (`minLength`, `maxLength`, …) stay in the agent's own validation of the answer,
//! which always checks the full schema.

use crate::images::EncodedImage;
use serde_json::{Map, Value};
use std::io::Write as _;
use std::sync::Arc;

/// Gemini's keyword for the order of `properties`.
pub(crate) const PROPERTY_ORDERING: &str = "propertyOrdering";

/// Where the order goes for providers that do not take `propertyOrdering`: never written.
const ORDER_MARKER: &str = "\u{0}bumble_property_order";

/// Where an image goes in a body built as a [`Value`]: the body holds this short placeholder
/// (the image's address), and [`to_vec_with_images`] writes the image's cached base64 in its
/// place, straight into the body — megabytes of base64 are copied once, never through an
/// intermediate `String` or `Value`.
const IMAGE_MARKER: &str = "\u{0}bumble_image:";

/// The structure keywords both OpenAI's strict structured outputs and Anthropic's strict tool
/// schemas accept: structure, `enum`/`const`, `anyOf`, `$ref`/`$defs`, string `pattern` and
/// `format`.
const STRUCTURE: &[&str] = &[
    "type",
    "description",
    "title",
    "properties",
    "required",
    "additionalProperties",
    "items",
    "enum",
    "const",
    "anyOf",
    "$ref",
    "$defs",
    "definitions",
    "pattern",
    "format",
];

/// What OpenAI accepts besides [`STRUCTURE`] (its "supported schemas" list: numeric bounds
/// and `multipleOf`, array `minItems`/`maxItems`). String lengths are not among them.
const OPENAI: &[&str] = &[
    "minimum",
    "maximum",
    "exclusiveMinimum",
    "exclusiveMaximum",
    "multipleOf",
    "minItems",
    "maxItems",
];

/// What Anthropic accepts besides [`STRUCTURE`]: `allOf` and `default`; numeric,
/// string-length and array bounds are rejected.
const ANTHROPIC: &[&str] = &["allOf", "default"];

/// Keys whose value is a map of sub-schemas by name (its keys are names, not keywords).
const SCHEMA_MAPS: &[&str] = &["properties", "$defs", "definitions"];

/// Keys whose value is one sub-schema or a list of them.
const SCHEMA_VALUES: &[&str] = &["items", "anyOf", "allOf", "oneOf", "additionalProperties"];

/// The schema for OpenAI's `response_format` (strict or not).
pub(crate) fn openai_schema(schema: &Value) -> Value {
    keep_only(schema, OPENAI)
}

/// The schema for an Anthropic tool's `input_schema`.
pub(crate) fn anthropic_schema(schema: &Value) -> Value {
    keep_only(schema, ANTHROPIC)
}

/// `node` with only the [`STRUCTURE`] keywords and `extra` (a provider's own), in every
/// sub-schema.
fn keep_only(node: &Value, extra: &[&str]) -> Value {
    let allowed_key = |k: &str| STRUCTURE.contains(&k) || extra.contains(&k);
    let Value::Object(o) = node else {
        return node.clone();
    };
    let mut out = Map::new();
    for (k, v) in o {
        if k == PROPERTY_ORDERING {
            out.insert(ORDER_MARKER.into(), v.clone());
        } else if !allowed_key(k) {
            continue;
        } else if SCHEMA_MAPS.contains(&k.as_str()) {
            let map = match v {
                Value::Object(m) => Value::Object(
                    m.iter()
                        .map(|(name, s)| (name.clone(), keep_only(s, extra)))
                        .collect(),
                ),
                other => other.clone(),
            };
            out.insert(k.clone(), map);
        } else if SCHEMA_VALUES.contains(&k.as_str()) {
            let sub = match v {
                Value::Array(items) => {
                    Value::Array(items.iter().map(|s| keep_only(s, extra)).collect())
                }
                Value::Object(_) => keep_only(v, extra),
                other => other.clone(),
            };
            out.insert(k.clone(), sub);
        } else {
            out.insert(k.clone(), v.clone());
        }
    }
    Value::Object(out)
}

/// The placeholder of `img` in a body: `data_url` writes `data:MIME;base64,…` (OpenAI's
/// `image_url`), otherwise the bare base64 (Anthropic, Gemini).
pub(crate) fn image_slot(img: &Arc<EncodedImage>, data_url: bool) -> Value {
    let kind = if data_url { "url" } else { "raw" };
    Value::String(format!(
        "{IMAGE_MARKER}{:x}:{kind}",
        Arc::as_ptr(img) as usize
    ))
}

/// Writes the image a placeholder names, as a JSON string; false when `s` is no placeholder.
fn write_image(
    out: &mut Vec<u8>,
    s: &str,
    images: &[Arc<EncodedImage>],
) -> Result<bool, serde_json::Error> {
    let Some(rest) = s.strip_prefix(IMAGE_MARKER) else {
        return Ok(false);
    };
    let Some((addr, kind)) = rest.split_once(':') else {
        return Ok(false);
    };
    let Some(img) = images
        .iter()
        .find(|i| format!("{:x}", Arc::as_ptr(i) as usize) == addr)
    else {
        return Err(serde::ser::Error::custom(
            "internal: an image placeholder names no image of the request",
        ));
    };
    out.reserve(img.base64.len() + 32);
    out.push(b'"');
    if kind == "url" {
        out.extend_from_slice(b"data:");
        out.extend_from_slice(img.mime.as_str().as_bytes());
        out.extend_from_slice(b";base64,");
    }
    // Base64 (standard alphabet) and MIME types need no JSON escaping.
    out.extend_from_slice(img.base64.as_bytes());
    out.push(b'"');
    Ok(true)
}

/// A request body as bytes: like `serde_json::to_vec`, except that an object holding
/// `properties` and an order list (`propertyOrdering` or the private marker) writes its
/// properties in that order (names missing from the list follow, sorted), and the private
/// marker itself is never written.
pub(crate) fn to_vec(value: &Value) -> Result<Vec<u8>, serde_json::Error> {
    to_vec_with_images(value, &[])
}

/// [`to_vec`] for a body whose images are [`image_slot`] placeholders: each is written as the
/// image's base64, copied once into the body.
pub(crate) fn to_vec_with_images(
    value: &Value,
    images: &[Arc<EncodedImage>],
) -> Result<Vec<u8>, serde_json::Error> {
    let image_bytes: usize = images.iter().map(|i| i.base64.len() + 32).sum();
    let mut out = Vec::with_capacity(16 * 1024 + image_bytes);
    write_value(&mut out, value, None, images)?;
    Ok(out)
}

fn write_value(
    out: &mut Vec<u8>,
    value: &Value,
    order: Option<&Vec<Value>>,
    images: &[Arc<EncodedImage>],
) -> Result<(), serde_json::Error> {
    match value {
        Value::Object(map) => write_object(out, map, order, images),
        Value::Array(items) => {
            out.push(b'[');
            for (i, item) in items.iter().enumerate() {
                if i > 0 {
                    out.push(b',');
                }
                write_value(out, item, None, images)?;
            }
            out.push(b']');
            Ok(())
        }
        Value::String(s) if !images.is_empty() && write_image(out, s, images)? => Ok(()),
        scalar => serde_json::to_writer(&mut *out, scalar),
    }
}

/// Writes `map`; `order` (when given) is the order of its keys.
fn write_object(
    out: &mut Vec<u8>,
    map: &Map<String, Value>,
    order: Option<&Vec<Value>>,
    images: &[Arc<EncodedImage>],
) -> Result<(), serde_json::Error> {
    let mut keys: Vec<&String> = Vec::with_capacity(map.len());
    if let Some(order) = order {
        for name in order.iter().filter_map(Value::as_str) {
            if let Some((k, _)) = map.get_key_value(name)
                && !keys.contains(&k)
            {
                keys.push(k);
            }
        }
    }
    for k in map.keys() {
        if k != ORDER_MARKER && !keys.contains(&k) {
            keys.push(k);
        }
    }
    // The order list of this object (a schema) applies to its `properties`.
    let child_order = map
        .get(PROPERTY_ORDERING)
        .or_else(|| map.get(ORDER_MARKER))
        .and_then(Value::as_array);
    out.push(b'{');
    for (i, k) in keys.iter().enumerate() {
        if i > 0 {
            out.push(b',');
        }
        serde_json::to_writer(&mut *out, k)?;
        out.push(b':');
        let v = &map[k.as_str()];
        let sub_order = if k.as_str() == "properties" {
            child_order
        } else {
            None
        };
        write_value(out, v, sub_order, images)?;
    }
    out.push(b'}');
    Ok(())
}

/// [`to_vec`] as a string, for prompts that carry the schema as text.
pub(crate) fn to_string(value: &Value) -> String {
    to_vec(value)
        .ok()
        .and_then(|b| String::from_utf8(b).ok())
        .unwrap_or_else(|| {
            let mut s = Vec::new();
            let _ = write!(s, "{value}");
            String::from_utf8_lossy(&s).into_owned()
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn schema() -> Value {
        json!({
            "type": "object",
            "additionalProperties": false,
            "propertyOrdering": ["reasoning", "subtask", "skill_name"],
            "properties": {
                "skill_name": {"type": "string", "enum": ["goto", "done"]},
                "subtask": {"type": "string", "minLength": 1, "maxLength": 200},
                "reasoning": {"type": "string"}
            },
            "required": ["reasoning", "subtask", "skill_name"]
        })
    }

    #[test]
    fn properties_follow_the_ordering_and_the_marker_is_never_written() {
        let text = to_string(&openai_schema(&schema()));
        let (r, s, k) = (
            text.find("\"reasoning\":").expect("reasoning"),
            text.find("\"subtask\":").expect("subtask"),
            text.find("\"skill_name\":").expect("skill_name"),
        );
        assert!(r < s && s < k, "{text}");
        assert!(!text.contains("bumble_property_order"), "{text}");
        assert!(!text.contains("propertyOrdering"), "{text}");
        assert!(
            !text.contains("minLength") && !text.contains("maxLength"),
            "{text}"
        );
        // Still valid JSON with the same content.
        let back: Value = serde_json::from_str(&text).expect("json");
        assert_eq!(back["properties"]["subtask"], json!({"type": "string"}));
    }

    #[test]
    fn image_placeholders_are_written_as_the_base64_serde_json_would_write() {
        use bumble_core::vlm::ImageMime;
        let img = |mime, b64: &str| {
            Arc::new(EncodedImage {
                mime,
                base64: b64.into(),
                width_px: 4,
                height_px: 3,
            })
        };
        let (a, b) = (
            img(ImageMime::Png, "iVBORw0K+/=="),
            img(ImageMime::Jpeg, "/9j/4AAQ"),
        );
        let slots = json!({"m": [{"url": image_slot(&a, true), "d": "auto"}, {"data": image_slot(&b, false)}],
            "text": "\u{0}bumble_image: looks like one but is text"});
        let inline = json!({"m": [{"url": "data:image/png;base64,iVBORw0K+/==", "d": "auto"}, {"data": "/9j/4AAQ"}],
            "text": "\u{0}bumble_image: looks like one but is text"});
        let written = to_vec_with_images(&slots, &[a, b.clone()]).expect("body");
        assert_eq!(written, serde_json::to_vec(&inline).expect("json"));
        // A placeholder whose image is not in the list is an error, never a silent hole.
        assert!(
            to_vec_with_images(
                &json!({"data": image_slot(&img(ImageMime::Png, "x"), false)}),
                &[b]
            )
            .is_err()
        );
    }

    #[test]
    fn plain_values_serialise_like_serde_json() {
        let v = json!({"b": [1, 2.5, "x\"y", null, true], "a": {"c": "é\n"}});
        assert_eq!(to_string(&v), v.to_string());
    }
}
