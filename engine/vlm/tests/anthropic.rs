//! Anthropic Messages API against wiremock on 127.0.0.1.

mod common;

use bumble_bundle::model::ProviderSettings;
use bumble_core::vlm::VlmError;
use common::*;
use serde_json::{Value, json};
use std::time::Duration;
use wiremock::matchers::{header, method, path};
use wiremock::{Mock, MockServer, ResponseTemplate};

fn message(content: Value, stop_reason: &str) -> Value {
    json!({
        "id": "msg_01XFDUDYJgAACzvnptvVoYEL",
        "type": "message",
        "role": "assistant",
        "model": "claude-sonnet-4-5-20250929",
        "content": content,
        "stop_reason": stop_reason,
        "stop_sequence": null,
        "usage": {"input_tokens": 1520, "output_tokens": 64, "cache_creation_input_tokens": 0, "cache_read_input_tokens": 0}
    })
}

fn tool_answer() -> Value {
    message(
        json!([{"type": "tool_use", "id": "toolu_01A", "name": "stage1", "input": answer()}]),
        "tool_use",
    )
}

async fn server_with(template: ResponseTemplate) -> MockServer {
    serve("/v1/messages", template).await
}

fn build(server: &MockServer) -> std::sync::Arc<dyn bumble_core::vlm::VlmProvider> {
    keyed_provider(
        "anthropic",
        "anthropic:claude-sonnet-4-5",
        "ANTHROPIC_API_KEY",
        server,
    )
}

#[tokio::test]
async fn request_shape_and_tool_answer() {
    let server = MockServer::start().await;
    Mock::given(method("POST"))
        .and(path("/v1/messages"))
        .and(header("x-api-key", KEY))
        .and(header("anthropic-version", "2023-06-01"))
        .respond_with(ResponseTemplate::new(200).set_body_json(tool_answer()))
        .mount(&server)
        .await;
    let r = build(&server).complete(&request()).await.expect("complete");
    assert_eq!(r.json, Some(answer()));
    assert_eq!(
        serde_json::from_str::<Value>(&r.text).expect("text is the JSON"),
        answer()
    );
    assert_eq!(r.model, "claude-sonnet-4-5-20250929");
    assert_eq!((r.usage.input_tokens, r.usage.output_tokens), (1520, 64));
    assert_eq!(r.meta["finish_reason"], "tool_use");

    let body = body_of(&server, 0).await;
    assert_eq!(body["model"], "claude-sonnet-4-5");
    assert_eq!(body["max_tokens"], 256);
    assert_eq!(body["system"], "You control a mobile robot.");
    assert!(body.get("seed").is_none(), "Anthropic has no seed");
    let m = body["messages"].as_array().expect("messages");
    let roles: Vec<&str> = m
        .iter()
        .map(|m| m["role"].as_str().expect("role"))
        .collect();
    assert_eq!(roles, ["user", "assistant", "user"], "system is top-level");
    let content = m[0]["content"].as_array().expect("blocks");
    assert_eq!(content[0], json!({"type": "text", "text": "Current view:"}));
    assert_eq!(content[1]["type"], "image");
    assert_eq!(content[1]["source"]["type"], "base64");
    assert_eq!(content[1]["source"]["media_type"], "image/png");
    assert_eq!(content[2]["source"]["media_type"], "image/jpeg");
    assert!(
        content[1]["source"]["data"]
            .as_str()
            .expect("data")
            .starts_with("iVBORw0KGgo"),
        "PNG bytes"
    );
    assert!(
        content[2]["source"]["data"]
            .as_str()
            .expect("data")
            .starts_with("/9j/"),
        "JPEG bytes"
    );
    assert_eq!(body["tools"][0]["name"], "stage1");
    assert_eq!(body["tools"][0]["input_schema"], schema());
    assert_eq!(
        body["tool_choice"],
        json!({"type": "tool", "name": "stage1"})
    );
}

#[tokio::test]
async fn json_instruction_mode_reads_text_blocks() {
    let server = server_with(ResponseTemplate::new(200).set_body_json(message(
        json!([{"type": "text", "text": format!("Reasoning first.\n```json\n{}\n```", answer())}]),
        "end_turn",
    )))
    .await;
    let mut s = settings_for("anthropic", &server.uri());
    if let Some(p) = s.providers.get_mut("anthropic") {
        p.structured_output = Some(false);
    }
    let p = provider(
        "anthropic:claude-sonnet-4-5",
        &s,
        &ctx_with(&s, &[("ANTHROPIC_API_KEY", KEY)]),
    )
    .expect("build");
    let r = p.complete(&request()).await.expect("complete");
    assert_eq!(r.json, Some(answer()));
    let body = body_of(&server, 0).await;
    assert!(body.get("tools").is_none() && body.get("tool_choice").is_none());
    let last = body["messages"][2]["content"].as_array().expect("blocks");
    assert!(
        last.last().expect("instruction")["text"]
            .as_str()
            .expect("text")
            .contains("JSON schema")
    );
}

#[tokio::test]
async fn error_bodies_carry_the_server_text() {
    let body = json!({"type": "error", "error": {"type": "invalid_request_error", "message": "messages.0.content.1.image.source.base64.media_type: Input should be 'image/jpeg', 'image/png', 'image/gif' or 'image/webp'"}});
    let server = server_with(ResponseTemplate::new(400).set_body_json(body)).await;
    let err = build(&server).complete(&request()).await.expect_err("400");
    let VlmError::Rejected {
        provider,
        status,
        message,
        ..
    } = &err
    else {
        panic!("{err:?}")
    };
    assert_eq!((provider.as_str(), *status), ("anthropic", 400));
    assert!(
        message.contains("media_type: Input should be")
            && message.contains("invalid_request_error"),
        "{message}"
    );

    let auth = json!({"type": "error", "error": {"type": "authentication_error", "message": "invalid x-api-key"}});
    let server = server_with(ResponseTemplate::new(401).set_body_json(auth)).await;
    let err = build(&server)
        .complete(&request())
        .await
        .expect_err("401")
        .to_string();
    assert!(
        err.contains("invalid x-api-key") && err.contains("ANTHROPIC_API_KEY"),
        "{err}"
    );
    assert!(err.contains("claude-sonnet-4-5"), "{err}");
    assert_no_key(&[err]);
}

#[tokio::test]
async fn overloaded_then_ok() {
    let server = MockServer::start().await;
    let overloaded =
        json!({"type": "error", "error": {"type": "overloaded_error", "message": "Overloaded"}});
    Mock::given(method("POST"))
        .respond_with(ResponseTemplate::new(529).set_body_json(overloaded))
        .up_to_n_times(2)
        .with_priority(1)
        .mount(&server)
        .await;
    Mock::given(method("POST"))
        .respond_with(ResponseTemplate::new(200).set_body_json(tool_answer()))
        .mount(&server)
        .await;
    let r = build(&server)
        .complete(&request())
        .await
        .expect("third attempt");
    assert_eq!(r.retries, 2);
    assert_eq!(count(&server).await, 3);
}

#[tokio::test]
async fn storm_timeout_and_bad_bodies() {
    let server = server_with(ResponseTemplate::new(503)).await;
    let err = build(&server)
        .complete(&request())
        .await
        .expect_err("storm");
    assert!(
        matches!(err, VlmError::Exhausted { attempts: 3, .. }),
        "{err:?}"
    );

    let server = server_with(
        ResponseTemplate::new(200)
            .set_body_json(tool_answer())
            .set_delay(Duration::from_secs(3)),
    )
    .await;
    let mut s = settings_for("anthropic", &server.uri());
    s.request_timeout_secs = 0.2;
    s.max_retries = 0;
    let p = provider(
        "anthropic:claude-sonnet-4-5",
        &s,
        &ctx_with(&s, &[("ANTHROPIC_API_KEY", KEY)]),
    )
    .expect("build");
    let err = p.complete(&request()).await.expect_err("timeout");
    assert!(
        matches!(&err, VlmError::Exhausted { attempts: 1, last, .. } if last.contains("0.2 s")),
        "{err:?}"
    );

    let truncated = message(
        json!([{"type": "text", "text": "{\"reasoning\": \"The mug"}]),
        "max_tokens",
    );
    for (template, needle) in [
        (
            ResponseTemplate::new(200).set_body_json(truncated),
            "cut off at max_tokens = 256",
        ),
        (
            ResponseTemplate::new(200).set_body_string(
                r#"{"id":"msg_1","type":"message","content":[{"type":"tool_use","in"#,
            ),
            "not valid JSON",
        ),
        (
            ResponseTemplate::new(200).set_body_json(message(json!([]), "end_turn")),
            "no text and no tool input",
        ),
        (
            ResponseTemplate::new(200).set_body_json(
                json!({"type": "error", "error": {"type": "api_error", "message": "Internal"}}),
            ),
            "Internal",
        ),
    ] {
        let server = server_with(template).await;
        let err = build(&server).complete(&request()).await.expect_err(needle);
        assert!(
            // Complete answers that cannot be used fail at once; broken or empty bodies are
            // transient and retried until the retries run out.
            matches!(&err, VlmError::BadResponse { message, .. } if message.contains(needle))
                || matches!(&err, VlmError::Exhausted { attempts: 3, last, .. }
                    if last.contains(needle) && last.contains("HTTP 200 with an unreadable answer")),
            "{needle}: {err}"
        );
    }
}

#[tokio::test]
async fn missing_key_names_the_variable() {
    let mut s = settings();
    s.providers.insert(
        "anthropic".into(),
        ProviderSettings {
            api_key_env: Some("CLAUDE_KEY".into()),
            ..Default::default()
        },
    );
    let err = build_err(
        "anthropic:claude-sonnet-4-5",
        &s,
        &ctx_with(&s, &[("ANTHROPIC_API_KEY", KEY)]),
    );
    assert!(
        matches!(&err, VlmError::Config(m) if m.contains("CLAUDE_KEY")),
        "{err}"
    );
    let s = settings();
    let err = build_err("anthropic:claude-sonnet-4-5", &s, &ctx_with(&s, &[]));
    assert!(err.to_string().contains("ANTHROPIC_API_KEY"), "{err}");
}
