//! The answers the VLM gives, per contracts.md "Answers": their JSON schemas (built from the
//! bundle: skill names and candidate ids as string enums), extraction from the model's text
//! (fences, prose and braces inside the reasoning tolerated, via [`bumble_vlm::extract_json`])
//! and validation with `jsonschema`.
//!
//! Schemas are closed objects with every property required, so providers can use strict
//! structured output. Keys an answer adds beyond the schema (a privileged decider's
//! `"privileged": true`, reasoning when chain-of-thought is off) are dropped before validation;
//! the journal keeps the raw answer.

use bumble_core::vlm::VlmResponse;
use serde_json::{Map, Value, json};

/// What an answer must look like, with its compiled validator.
pub struct AnswerSpec {
    /// The JSON schema sent in the request.
    pub schema: Value,
    /// The schema's short name (`stage1`, `param_object`).
    pub name: String,
    /// The key holding the answer (`skill_name`, the parameter name, `lesson`).
    pub key: String,
    validator: jsonschema::Validator,
}

impl std::fmt::Debug for AnswerSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AnswerSpec")
            .field("name", &self.name)
            .field("schema", &self.schema)
            .finish()
    }
}

fn object_schema(props: Vec<(&str, Value)>) -> Value {
    let required: Vec<Value> = props
        .iter()
        .map(|(k, _)| Value::String((*k).to_string()))
        .collect();
    let properties: Map<String, Value> =
        props.into_iter().map(|(k, v)| (k.to_string(), v)).collect();
    // `propertyOrdering` keeps the order the prompt asks for (reasoning, subtask, answer) on
    // the wire; validators ignore it, providers write `properties` in that order.
    json!({"type": "object", "propertyOrdering": required.clone(), "properties": properties,
        "required": required, "additionalProperties": false})
}

fn reasoning() -> Value {
    json!({"type": "string", "description": "step-by-step reasoning before the answer"})
}

impl AnswerSpec {
    fn new(schema: Value, name: String, key: &str) -> Result<AnswerSpec, String> {
        let validator = jsonschema::validator_for(&schema)
            .map_err(|e| format!("internal: answer schema `{name}` is invalid: {e}"))?;
        Ok(AnswerSpec {
            schema,
            name,
            key: key.to_string(),
            validator,
        })
    }

    /// Stage 1: `{reasoning?, subtask, skill_name ∈ skills}` (reasoning first and required with
    /// chain-of-thought).
    pub fn stage1(skills: &[String], chain_of_thought: bool) -> Result<AnswerSpec, String> {
        let mut props = Vec::new();
        if chain_of_thought {
            props.push(("reasoning", reasoning()));
        }
        props.push(("subtask", json!({"type": "string", "minLength": 1, "description": "the next subtask, one sentence"})));
        props.push((
            "skill_name",
            json!({"type": "string", "enum": skills, "description": "the skill that carries out the subtask"}),
        ));
        AnswerSpec::new(object_schema(props), "stage1".into(), "skill_name")
    }

    /// Stage 2 for parameter `param`: `{reasoning?, <param> ∈ ids}`; with `ids = None` the
    /// parameter is a free-text description (no Set-of-Mark: perception is re-queried with it).
    pub fn parameter(
        param: &str,
        ids: Option<&[String]>,
        chain_of_thought: bool,
    ) -> Result<AnswerSpec, String> {
        let mut props = Vec::new();
        if chain_of_thought {
            props.push(("reasoning", reasoning()));
        }
        let value = match ids {
            Some(ids) => json!({"type": "string", "enum": ids}),
            None => json!({"type": "string", "minLength": 1,
                "description": "a short description of the object in words, as a detector query"}),
        };
        props.push((param, value));
        AnswerSpec::new(object_schema(props), format!("param_{param}"), param)
    }

    /// The lesson stage: `{lesson}`.
    pub fn lesson() -> Result<AnswerSpec, String> {
        AnswerSpec::new(
            object_schema(vec![("lesson", json!({"type": "string", "minLength": 1}))]),
            "lesson".into(),
            "lesson",
        )
    }

    /// The answer object in a response: the provider's parsed JSON if it has one, else the JSON
    /// found in the text; unknown keys dropped, then validated. The error says what is wrong
    /// in words the model can act on.
    pub fn check(&self, response: &VlmResponse) -> Result<Map<String, Value>, String> {
        let value = match &response.json {
            Some(v @ Value::Object(_)) => v.clone(),
            _ => bumble_vlm::extract_json(&response.text)?,
        };
        self.check_value(value)
    }

    /// Validates an already extracted answer value (see [`AnswerSpec::check`]).
    pub fn check_value(&self, value: Value) -> Result<Map<String, Value>, String> {
        let Value::Object(mut obj) = value else {
            return Err("the answer must be a JSON object".into());
        };
        if let Some(Value::Object(props)) = self.schema.get("properties") {
            obj.retain(|k, _| props.contains_key(k));
        }
        let value = Value::Object(obj);
        let errors: Vec<String> = self
            .validator
            .iter_errors(&value)
            .map(|e| {
                let path = e.instance_path().to_string();
                if path.is_empty() {
                    e.to_string()
                } else {
                    format!("`{}`: {e}", path.trim_start_matches('/'))
                }
            })
            .collect();
        if !errors.is_empty() {
            return Err(errors.join("; "));
        }
        match value {
            Value::Object(obj) => Ok(obj),
            _ => Err("the answer must be a JSON object".into()),
        }
    }
}

/// The string value of `key` in a validated answer ("" when absent, which validation excludes).
pub fn string_field(answer: &Map<String, Value>, key: &str) -> String {
    answer
        .get(key)
        .and_then(Value::as_str)
        .unwrap_or_default()
        .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn resp(text: &str) -> VlmResponse {
        VlmResponse {
            text: text.into(),
            json: None,
            model: "m".into(),
            usage: Default::default(),
            latency_ms: 0,
            retries: 0,
            meta: Default::default(),
            discarded: Vec::new(),
        }
    }

    #[test]
    fn stage1_enum_and_required_reasoning() {
        let spec = AnswerSpec::stage1(&["goto".into(), "done".into()], true).expect("schema");
        assert_eq!(
            spec.schema["required"],
            json!(["reasoning", "subtask", "skill_name"])
        );
        let ok = spec.check(&resp(
            r#"```json
{"reasoning": "a {brace}", "subtask": "go", "skill_name": "goto", "privileged": true}
```"#,
        ));
        let ok = ok.expect("valid");
        assert!(!ok.contains_key("privileged"));
        let e = spec
            .check(&resp(
                r#"{"reasoning": "r", "subtask": "go", "skill_name": "fly"}"#,
            ))
            .expect_err("enum");
        assert!(e.contains("skill_name") && e.contains("fly"), "{e}");
        let e = spec
            .check(&resp(r#"{"subtask": "go", "skill_name": "goto"}"#))
            .expect_err("no reasoning");
        assert!(e.contains("reasoning"), "{e}");
        assert!(
            spec.check(&resp("I think goto"))
                .expect_err("garbage")
                .contains("no JSON object")
        );
    }

    #[test]
    fn without_cot_reasoning_is_dropped_not_rejected() {
        let spec = AnswerSpec::stage1(&["goto".into()], false).expect("schema");
        let ok = spec
            .check(&resp(
                r#"{"reasoning": "r", "subtask": "go", "skill_name": "goto"}"#,
            ))
            .expect("valid");
        assert_eq!(ok.keys().collect::<Vec<_>>(), vec!["skill_name", "subtask"]);
    }

    #[test]
    fn parameter_ids_and_free_text() {
        let ids = vec!["1".to_string(), "2".to_string()];
        let spec = AnswerSpec::parameter("object", Some(&ids), false).expect("schema");
        assert!(spec.check(&resp(r#"{"object": "2"}"#)).is_ok());
        assert!(
            spec.check(&resp(r#"{"object": "3"}"#))
                .expect_err("id")
                .contains("object")
        );
        assert!(spec.check(&resp(r#"{"object": 2}"#)).is_err());
        let free = AnswerSpec::parameter("object", None, true).expect("schema");
        assert!(
            free.check(&resp(
                r#"{"reasoning": "r", "object": "the blue diet cola can"}"#
            ))
            .is_ok()
        );
        assert!(
            free.check(&resp(r#"{"reasoning": "r", "object": ""}"#))
                .is_err()
        );
    }
}
