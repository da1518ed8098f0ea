//! Gemini generateContent against wiremock on 127.0.0.1.

mod common;

use bumble_core::vlm::VlmError;
use common::*;
use serde_json::{Value, json};
use std::time::{Duration, Instant, SystemTime};
use wiremock::matchers::{header, method, path};
use wiremock::{Mock, MockServer, ResponseTemplate};

const PATH: &str = "/v1beta/models/gemini-2.5-flash:generateContent";

fn generated(text: &str, finish: &str) -> Value {
    json!({
        "candidates": [{
            "content": {"parts": [{"text": text}], "role": "model"},
            "finishReason": finish,
            "index": 0
        }],
        "usageMetadata": {"promptTokenCount": 1290, "candidatesTokenCount": 38, "thoughtsTokenCount": 12, "totalTokenCount": 1340},
        "modelVersion": "gemini-2.5-flash",
        "responseId": "abcXYZ"
    })
}

async fn server_with(template: ResponseTemplate) -> MockServer {
    serve(PATH, template).await
}

fn build(server: &MockServer) -> std::sync::Arc<dyn bumble_core::vlm::VlmProvider> {
    keyed_provider(
        "gemini",
        "gemini:gemini-2.5-flash",
        "GEMINI_API_KEY",
        server,
    )
}

#[tokio::test]
async fn request_shape_and_response_parsing() {
    let server = MockServer::start().await;
    Mock::given(method("POST"))
        .and(path(PATH))
        .and(header("x-goog-api-key", KEY))
        .respond_with(
            ResponseTemplate::new(200).set_body_json(generated(&answer().to_string(), "STOP")),
        )
        .mount(&server)
        .await;
    let r = build(&server).complete(&request()).await.expect("complete");
    assert_eq!(r.json, Some(answer()));
    assert_eq!(
        (r.usage.input_tokens, r.usage.output_tokens),
        (1290, 50),
        "thinking tokens count as output"
    );
    assert_eq!(r.model, "gemini-2.5-flash");
    assert_eq!(r.meta["finish_reason"], "STOP");
    let reqs = server.received_requests().await.expect("recorded");
    assert!(
        reqs[0].url.query().is_none(),
        "the key is a header, never in the URL"
    );

    let body = body_of(&server, 0).await;
    assert_eq!(
        body["systemInstruction"],
        json!({"parts": [{"text": "You control a mobile robot."}]})
    );
    let contents = body["contents"].as_array().expect("contents");
    let roles: Vec<&str> = contents
        .iter()
        .map(|c| c["role"].as_str().expect("role"))
        .collect();
    assert_eq!(roles, ["user", "model", "user"]);
    let parts = contents[0]["parts"].as_array().expect("parts");
    assert_eq!(parts[0], json!({"text": "Current view:"}));
    assert_eq!(parts[1]["inline_data"]["mime_type"], "image/png");
    assert_eq!(parts[2]["inline_data"]["mime_type"], "image/jpeg");
    assert!(
        parts[2]["inline_data"]["data"]
            .as_str()
            .expect("data")
            .starts_with("/9j/")
    );
    let config = &body["generationConfig"];
    assert_eq!(config["temperature"], 0.0);
    assert_eq!(config["maxOutputTokens"], 256);
    assert_eq!(config["seed"], 7);
    assert_eq!(config["responseMimeType"], "application/json");
    assert_eq!(
        config["responseSchema"],
        json!({"type": "OBJECT", "properties": {
            "reasoning": {"type": "STRING"},
            "subtask": {"type": "STRING"},
            "skill_name": {"type": "STRING", "enum": ["goto", "pick", "done"]}
        }, "required": ["subtask", "skill_name"]}),
        "additionalProperties dropped, types in Gemini's spelling"
    );
}

#[tokio::test]
async fn error_bodies_carry_the_server_text() {
    for (status, body, needle) in [
        (
            400,
            json!({"error": {"code": 400, "message": "API key not valid. Please pass a valid API key.", "status": "INVALID_ARGUMENT", "details": [{"@type": "type.googleapis.com/google.rpc.ErrorInfo", "reason": "API_KEY_INVALID"}]}}),
            "API key not valid",
        ),
        (
            403,
            json!({"error": {"code": 403, "message": "Permission denied: Consumer 'api_key:xyz' has been suspended.", "status": "PERMISSION_DENIED"}}),
            "PERMISSION_DENIED",
        ),
        (
            404,
            json!({"error": {"code": 404, "message": "models/gemini-9 is not found for API version v1beta", "status": "NOT_FOUND"}}),
            "check the model name",
        ),
    ] {
        let server = server_with(ResponseTemplate::new(status).set_body_json(body)).await;
        let err = build(&server)
            .complete(&request())
            .await
            .expect_err("final");
        assert!(
            matches!(&err, VlmError::Rejected { status: s, .. } if *s == status),
            "{err:?}"
        );
        assert!(err.to_string().contains(needle), "{err}");
        assert_eq!(count(&server).await, 1);
    }
}

#[tokio::test]
async fn unavailable_then_ok_honours_an_http_date_retry_after() {
    let server = MockServer::start().await;
    let at = httpdate::fmt_http_date(SystemTime::now() + Duration::from_secs(2));
    Mock::given(method("POST"))
        .respond_with(
            ResponseTemplate::new(503)
                .insert_header("retry-after", at.as_str())
                .set_body_json(json!({"error": {"code": 503, "message": "The model is overloaded. Please try again later.", "status": "UNAVAILABLE"}})),
        )
        .up_to_n_times(1)
        .with_priority(1)
        .mount(&server)
        .await;
    Mock::given(method("POST"))
        .respond_with(
            ResponseTemplate::new(200).set_body_json(generated(&answer().to_string(), "STOP")),
        )
        .mount(&server)
        .await;
    let start = Instant::now();
    let r = build(&server)
        .complete(&request())
        .await
        .expect("second attempt");
    // HTTP-dates have 1 s resolution: the wait is between 1 and 2 s.
    assert!(
        start.elapsed() >= Duration::from_millis(900),
        "{:?}",
        start.elapsed()
    );
    assert_eq!(r.retries, 1);
}

#[tokio::test]
async fn blocked_truncated_empty_and_malformed_are_bad_responses() {
    let safety = json!({"candidates": [{"finishReason": "SAFETY", "index": 0, "safetyRatings": [{"category": "HARM_CATEGORY_DANGEROUS_CONTENT", "probability": "HIGH"}]}],
        "usageMetadata": {"promptTokenCount": 10, "totalTokenCount": 10}});
    let blocked = json!({"promptFeedback": {"blockReason": "SAFETY"}, "usageMetadata": {"promptTokenCount": 10}});
    let cases = [
        (safety, "finishReason `SAFETY`"),
        (blocked, "blockReason `SAFETY`"),
        (json!({"candidates": []}), "no candidates"),
        (
            generated(r#"{"reasoning": "The"#, "MAX_TOKENS"),
            "cut off at max_tokens = 256",
        ),
    ];
    for (body, needle) in cases {
        let server = server_with(ResponseTemplate::new(200).set_body_json(body)).await;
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
    let server = server_with(
        ResponseTemplate::new(200)
            .set_body_string(r#"{"candidates": [{"content": {"parts": [{"text": "{\"sk"#),
    )
    .await;
    let err = build(&server)
        .complete(&request())
        .await
        .expect_err("truncated body");
    assert!(err.to_string().contains("not valid JSON"), "{err}");
}

#[tokio::test]
async fn schema_rejection_falls_back_to_json_in_text() {
    let server = MockServer::builder().start().await;
    Mock::given(method("POST"))
        .and(wiremock::matchers::body_partial_json(json!({"generationConfig": {"responseMimeType": "application/json"}})))
        .respond_with(ResponseTemplate::new(400).set_body_json(json!({"error": {"code": 400,
            "message": "Invalid JSON payload received. Unknown name \"enum\" at 'generation_config.response_schema.properties[2].value': Cannot find field.",
            "status": "INVALID_ARGUMENT"}})))
        .with_priority(1)
        .mount(&server)
        .await;
    Mock::given(method("POST"))
        .respond_with(
            ResponseTemplate::new(200)
                .set_body_json(generated(&format!("Sure: {}", answer()), "STOP")),
        )
        .mount(&server)
        .await;
    let r = build(&server).complete(&request()).await.expect("fallback");
    assert_eq!(r.json, Some(answer()));
    assert_eq!(r.meta["structured_output"], "fallback");
    let retry = body_of(&server, 1).await;
    assert!(retry["generationConfig"].get("responseSchema").is_none());
    let last = retry["contents"][2]["parts"].as_array().expect("parts");
    assert!(
        last.last().expect("instruction")["text"]
            .as_str()
            .expect("text")
            .contains("JSON schema")
    );
}

#[tokio::test]
async fn key_from_google_api_key_is_sent_and_never_shown() {
    let server = server_with(ResponseTemplate::new(400).set_body_json(json!({"error": {"code": 400, "message": format!("bad key {KEY}"), "status": "INVALID_ARGUMENT"}}))).await;
    let s = settings_for("gemini", &server.uri());
    let p = provider(
        "gemini:gemini-2.5-flash",
        &s,
        &ctx_with(&s, &[("GOOGLE_API_KEY", KEY)]),
    )
    .expect("build");
    let err = p.complete(&request()).await.expect_err("400");
    let reqs = server.received_requests().await.expect("recorded");
    assert_eq!(
        reqs[0].headers.get("x-goog-api-key").expect("key header"),
        KEY
    );
    assert_no_key(&[err.to_string(), format!("{err:?}")]);
    assert!(err.to_string().contains("bad key [redacted]"), "{err}");
}
