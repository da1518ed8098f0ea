//! The answer schema on the wire, per provider: properties in the order the prompt asks for
//! them (reasoning, then subtask, then the answer) in the raw request bytes, and only the
//! keywords that provider's structured-output mode documents (`minLength` stays in bumble's
//! own validation).

mod common;

use bumble_core::vlm::{Query, VlmRequest};
use bumble_vlm::fault_server::{Fault, serve_faults};
use common::{ctx_with, provider, settings_for};
use serde_json::{Value, json};
use std::collections::BTreeSet;

/// The stage-1 schema as the agent builds it: insertion order travels in `propertyOrdering`,
/// the keys themselves are sorted (alphabetical would put `skill_name` before `subtask`).
fn agent_schema() -> Value {
    json!({
        "type": "object",
        "propertyOrdering": ["reasoning", "subtask", "skill_name"],
        "properties": {
            "reasoning": {"type": "string", "description": "step-by-step reasoning before the answer"},
            "subtask": {"type": "string", "minLength": 1, "description": "the next subtask"},
            "skill_name": {"type": "string", "enum": ["goto_landmark", "done"]}
        },
        "required": ["reasoning", "subtask", "skill_name"],
        "additionalProperties": false
    })
}

fn request() -> VlmRequest {
    VlmRequest {
        messages: vec![bumble_core::vlm::Message::text(
            bumble_core::vlm::Role::User,
            "pick a skill",
        )],
        schema: agent_schema(),
        schema_name: "stage1".into(),
        temperature: 0.0,
        max_tokens: 64,
        seed: None,
        query: Query::Other,
    }
}

/// The raw body the provider sent, and where its schema sits in it.
async fn wire_body(provider_name: &str, spec: &str, base: &str) -> String {
    let (addr, log, server) = serve_faults(
        vec![Fault::status(404, r#"{"error":{"message":"nope"}}"#)],
        None,
    )
    .await;
    let settings = settings_for(provider_name, &format!("http://{addr}{base}"));
    let ctx = ctx_with(&settings, &[]);
    let p = provider(spec, &settings, &ctx).expect("provider");
    let _ = p.complete(&request()).await;
    server.abort();
    log.bodies().into_iter().next().expect("one request")
}

fn assert_order(raw: &str, schema_at: &str) {
    let from = raw
        .find(schema_at)
        .unwrap_or_else(|| panic!("no {schema_at} in {raw}"));
    let rest = &raw[from..];
    let props = rest.find("\"properties\":{").expect("properties") + from;
    let at = |key: &str| {
        raw[props..]
            .find(&format!("\"{key}\":{{"))
            .unwrap_or_else(|| panic!("{key} not in the properties: {raw}"))
    };
    let (r, s, k) = (at("reasoning"), at("subtask"), at("skill_name"));
    assert!(r < s && s < k, "properties out of order: {}", &raw[props..]);
}

fn keywords(schema: &Value, out: &mut BTreeSet<String>) {
    if let Value::Object(o) = schema {
        for (k, v) in o {
            out.insert(k.clone());
            match k.as_str() {
                "properties" => {
                    if let Value::Object(props) = v {
                        props.values().for_each(|p| keywords(p, out));
                    }
                }
                "items" => keywords(v, out),
                "anyOf" => {
                    if let Value::Array(a) = v {
                        a.iter().for_each(|p| keywords(p, out));
                    }
                }
                _ => {}
            }
        }
    }
}

fn assert_keywords(schema: &Value, allowed: &[&str]) {
    let mut used = BTreeSet::new();
    keywords(schema, &mut used);
    let extra: Vec<&String> = used
        .iter()
        .filter(|k| !allowed.contains(&k.as_str()))
        .collect();
    assert!(
        extra.is_empty(),
        "keywords outside the documented subset: {extra:?} in {schema}"
    );
}

#[tokio::test]
async fn openai_strict_schema_keeps_order_and_its_subset() {
    let raw = wire_body("openai", "openai:gpt-4o", "/v1").await;
    assert_order(&raw, "\"response_format\"");
    let body: Value = serde_json::from_str(&raw).expect("json");
    let rf = &body["response_format"]["json_schema"];
    assert_eq!(rf["strict"], true, "closed, all required: strict");
    assert_keywords(
        &rf["schema"],
        &[
            "type",
            "properties",
            "required",
            "additionalProperties",
            "description",
            "enum",
        ],
    );
    assert!(
        !raw.contains("minLength") && !raw.contains("propertyOrdering"),
        "{raw}"
    );
}

#[tokio::test]
async fn anthropic_tool_schema_keeps_order_and_its_subset() {
    let raw = wire_body("anthropic", "anthropic:claude-sonnet-4-5", "").await;
    assert_order(&raw, "\"input_schema\"");
    let body: Value = serde_json::from_str(&raw).expect("json");
    assert_keywords(
        &body["tools"][0]["input_schema"],
        &[
            "type",
            "properties",
            "required",
            "additionalProperties",
            "description",
            "enum",
        ],
    );
    assert!(
        !raw.contains("minLength") && !raw.contains("propertyOrdering"),
        "{raw}"
    );
}

#[tokio::test]
async fn gemini_response_schema_has_property_ordering_and_its_subset() {
    let raw = wire_body("gemini", "gemini:gemini-2.5-flash", "/v1beta").await;
    assert_order(&raw, "\"responseSchema\"");
    let body: Value = serde_json::from_str(&raw).expect("json");
    let schema = &body["generationConfig"]["responseSchema"];
    assert_eq!(
        schema["propertyOrdering"],
        json!(["reasoning", "subtask", "skill_name"])
    );
    assert_keywords(
        schema,
        &[
            "type",
            "properties",
            "required",
            "description",
            "enum",
            "propertyOrdering",
        ],
    );
    assert!(
        !raw.contains("minLength") && !raw.contains("additionalProperties"),
        "{raw}"
    );
}

#[tokio::test]
async fn gemini_v1_sends_no_v1beta_only_fields() {
    let raw = wire_body("gemini", "gemini:gemini-2.5-flash", "/v1").await;
    let body: Value = serde_json::from_str(&raw).expect("json");
    assert!(body.get("systemInstruction").is_none(), "{raw}");
    assert!(
        body["generationConfig"].get("responseSchema").is_none(),
        "{raw}"
    );
    // The schema is asked for in the prompt instead, still in order.
    let text = body["contents"][0]["parts"]
        .as_array()
        .expect("parts")
        .iter()
        .filter_map(|p| p["text"].as_str())
        .collect::<String>();
    assert!(text.contains("JSON schema"), "{text}");
    let (r, s) = (
        text.find("\"reasoning\":{").expect("reasoning"),
        text.find("\"subtask\":{").expect("subtask"),
    );
    assert!(r < s, "{text}");
}
