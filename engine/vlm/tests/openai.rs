//! OpenAI Chat Completions and OpenAI-compatible servers, against wiremock on 127.0.0.1.

mod common;

use base64::Engine as _;
use bumble_bundle::model::ProviderSettings;
use bumble_core::vlm::{ImageMime, Part, VlmError};
use common::*;
use serde_json::{Value, json};
use std::time::{Duration, Instant};
use wiremock::matchers::method;
use wiremock::{Mock, MockServer, ResponseTemplate};

fn completion(content: &str) -> Value {
    json!({
        "id": "chatcmpl-abc123",
        "object": "chat.completion",
        "created": 1_700_000_000,
        "model": "gpt-4o-2024-08-06",
        "choices": [{
            "index": 0,
            "message": {"role": "assistant", "content": content, "refusal": null},
            "logprobs": null,
            "finish_reason": "stop"
        }],
        "usage": {"prompt_tokens": 812, "completion_tokens": 41, "total_tokens": 853},
        "system_fingerprint": "fp_1"
    })
}

fn ok(content: &str) -> ResponseTemplate {
    ResponseTemplate::new(200).set_body_json(completion(content))
}

async fn server_with(template: ResponseTemplate) -> MockServer {
    serve("/v1/chat/completions", template).await
}

fn spec(server: &MockServer) -> String {
    format!("openai:gpt-4o@{}/v1", server.uri())
}

#[tokio::test]
async fn request_shape_and_response_parsing() {
    let server = server_with(ok(&answer().to_string())).await;
    let mut s = settings();
    s.image_format = "keep".into(); // send each image as it is (the default re-encodes to PNG)
    let p = provider(
        &spec(&server),
        &s,
        &ctx_with(&s, &[("OPENAI_API_KEY", KEY)]),
    )
    .expect("build");
    let r = p.complete(&request()).await.expect("complete");

    assert_eq!(r.json, Some(answer()));
    assert_eq!(r.model, "gpt-4o-2024-08-06");
    assert_eq!((r.usage.input_tokens, r.usage.output_tokens), (812, 41));
    assert_eq!(r.retries, 0);
    assert_eq!(r.meta["finish_reason"], "stop");
    assert_eq!(r.meta["request_id"], "chatcmpl-abc123");
    assert_eq!(r.meta["structured_output"], "native");

    let reqs = server.received_requests().await.expect("recorded");
    assert_eq!(reqs.len(), 1);
    assert_eq!(
        reqs[0]
            .headers
            .get("authorization")
            .expect("auth")
            .to_str()
            .expect("ascii"),
        format!("Bearer {KEY}")
    );
    assert!(
        reqs[0].headers.get("x-bumble-query").is_none(),
        "query header is opt-in"
    );
    let body = body_of(&server, 0).await;
    assert_eq!(body["model"], "gpt-4o");
    assert_eq!(body["temperature"], 0.0);
    assert_eq!(body["max_tokens"], 256, "compatible servers get max_tokens");
    assert_eq!(body["seed"], 7);
    let m = body["messages"].as_array().expect("messages");
    let roles: Vec<&str> = m
        .iter()
        .map(|m| m["role"].as_str().expect("role"))
        .collect();
    assert_eq!(roles, ["system", "user", "assistant", "user"]);
    assert_eq!(m[0]["content"], "You control a mobile robot.");
    assert_eq!(m[2]["content"], r#"{"skill_name": "fly"}"#);
    assert_eq!(m[3]["content"], "`fly` is not a skill. Answer again.");
    let parts = m[1]["content"].as_array().expect("parts");
    assert_eq!(parts[0], json!({"type": "text", "text": "Current view:"}));
    assert_eq!(
        parts[3],
        json!({"type": "text", "text": "Pick the next skill."})
    );
    // The PNG is labelled PNG and the JPEG JPEG, each with its own bytes.
    let req = request();
    for (part, original) in [
        (&parts[1], &req.messages[1].parts[1]),
        (&parts[2], &req.messages[1].parts[2]),
    ] {
        let Part::Image(img) = original else {
            panic!("image part")
        };
        assert_eq!(part["type"], "image_url");
        assert_eq!(part["image_url"]["detail"], "auto");
        let url = part["image_url"]["url"].as_str().expect("url");
        let expected_prefix = format!("data:{};base64,", img.mime.as_str());
        assert!(url.starts_with(&expected_prefix), "{}", &url[..40]);
        let bytes = base64::engine::general_purpose::STANDARD
            .decode(&url[expected_prefix.len()..])
            .expect("b64");
        assert_eq!(bytes, *img.data);
    }
    assert!(
        parts[1]["image_url"]["url"]
            .as_str()
            .expect("url")
            .starts_with("data:image/png;base64,")
    );
    assert!(
        parts[2]["image_url"]["url"]
            .as_str()
            .expect("url")
            .starts_with("data:image/jpeg;base64,")
    );
    assert_eq!(
        body["response_format"],
        json!({"type": "json_schema", "json_schema": {"name": "stage1", "schema": schema(), "strict": false}})
    );
}

#[tokio::test]
async fn strict_flag_is_set_only_for_closed_fully_required_schemas() {
    let server = server_with(ok(r#"{"a": "x"}"#)).await;
    let s = settings();
    let p = provider(&spec(&server), &s, &ctx_with(&s, &[])).expect("build");
    let mut req = request();
    req.schema = json!({"type": "object", "additionalProperties": false,
        "properties": {"a": {"type": "string"}}, "required": ["a"]});
    p.complete(&req).await.expect("complete");
    assert_eq!(
        body_of(&server, 0).await["response_format"]["json_schema"]["strict"],
        true
    );
}

#[tokio::test]
async fn local_server_needs_no_key_and_sends_no_authorization() {
    let server = server_with(ok(&answer().to_string())).await;
    let s = settings();
    let p = provider(&spec(&server), &s, &ctx_with(&s, &[])).expect("no key needed for 127.0.0.1");
    p.complete(&request()).await.expect("complete");
    let reqs = server.received_requests().await.expect("recorded");
    assert!(reqs[0].headers.get("authorization").is_none());
}

#[tokio::test]
async fn missing_key_names_the_variable() {
    let s = settings();
    let err = build_err("openai:gpt-4o", &s, &ctx_with(&s, &[]));
    assert!(
        matches!(&err, VlmError::Config(m) if m.contains("OPENAI_API_KEY")),
        "{err}"
    );
    let mut s = settings();
    s.providers.insert(
        "openai".into(),
        ProviderSettings {
            api_key_env: Some("MY_OPENROUTER_KEY".into()),
            ..Default::default()
        },
    );
    let err = build_err(
        "openai:qwen@https://openrouter.ai/api/v1",
        &s,
        &ctx_with(&s, &[("OPENAI_API_KEY", KEY)]),
    );
    assert!(err.to_string().contains("MY_OPENROUTER_KEY"), "{err}");
}

#[tokio::test]
async fn oracle_is_supplied_by_the_caller() {
    let s = settings();
    let err = build_err("oracle", &s, &ctx_with(&s, &[]));
    assert!(
        matches!(&err, VlmError::Config(m) if m.contains("caller supplies it")),
        "{err}"
    );
}

#[tokio::test]
async fn too_many_requests_then_ok_honours_retry_after() {
    let server = MockServer::start().await;
    Mock::given(method("POST"))
        .respond_with(
            ResponseTemplate::new(429)
                .insert_header("retry-after", "1")
                .set_body_json(json!({"error": {"message": "Rate limit reached for gpt-4o", "type": "requests", "code": "rate_limit_exceeded"}})),
        )
        .up_to_n_times(1)
        .with_priority(1)
        .mount(&server)
        .await;
    Mock::given(method("POST"))
        .respond_with(ok(&answer().to_string()))
        .mount(&server)
        .await;
    let s = settings(); // backoff 0.01 s: only Retry-After explains a 1 s wait
    let p = provider(&spec(&server), &s, &ctx_with(&s, &[])).expect("build");
    let start = Instant::now();
    let r = p
        .complete(&request())
        .await
        .expect("second attempt succeeds");
    let waited = start.elapsed();
    assert!(waited >= Duration::from_millis(950), "waited {waited:?}");
    assert!(waited < Duration::from_secs(3), "waited {waited:?}");
    assert_eq!(r.retries, 1);
    assert!(r.latency_ms >= 950);
    assert_eq!(count(&server).await, 2);
}

#[tokio::test]
async fn server_error_storm_exhausts_retries() {
    let server = server_with(
        ResponseTemplate::new(500).set_body_json(json!({"error": {"message": "The server had an error while processing your request.", "type": "server_error", "code": null}})),
    )
    .await;
    let s = settings(); // max_retries 2
    let p = provider(&spec(&server), &s, &ctx_with(&s, &[])).expect("build");
    let err = p.complete(&request()).await.expect_err("storm");
    match &err {
        VlmError::Exhausted { attempts, last, .. } => {
            assert_eq!(*attempts, 3);
            assert!(
                last.contains("HTTP 500") && last.contains("The server had an error"),
                "{last}"
            );
            assert!(last.contains("gpt-4o"), "{last}");
        }
        other => panic!("expected Exhausted, got {other:?}"),
    }
    assert_eq!(count(&server).await, 3);
}

#[tokio::test]
async fn timeout_is_retried_then_reported() {
    let server = server_with(ok("{}").set_delay(Duration::from_secs(3))).await;
    let mut s = settings();
    s.request_timeout_secs = 0.2;
    s.max_retries = 1;
    let p = provider(&spec(&server), &s, &ctx_with(&s, &[])).expect("build");
    let start = Instant::now();
    let err = p.complete(&request()).await.expect_err("timeout");
    assert!(
        start.elapsed() < Duration::from_secs(2),
        "{:?}",
        start.elapsed()
    );
    match &err {
        VlmError::Exhausted {
            attempts: 2, last, ..
        } => {
            assert!(last.contains("no complete answer within 0.2 s"), "{last}")
        }
        other => panic!("expected Exhausted after 2 attempts, got {other:?}"),
    }
}

#[tokio::test]
async fn connection_refused_is_retried_then_reported() {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    let addr = listener.local_addr().expect("addr");
    drop(listener); // nothing listens there now
    let s = settings();
    let p = provider(
        &format!("openai:m@http://{addr}/v1"),
        &s,
        &ctx_with(&s, &[]),
    )
    .expect("build");
    let err = p.complete(&request()).await.expect_err("refused");
    assert!(
        matches!(&err, VlmError::Exhausted { attempts: 3, last, .. } if last.contains("cannot connect")),
        "{err}"
    );
}

#[tokio::test]
async fn unauthorized_is_not_retried_and_names_model_variable_and_server_text() {
    let server = server_with(ResponseTemplate::new(401).set_body_json(json!({"error": {
        "message": format!("Incorrect API key provided: {KEY}. You can find your API key at https://platform.openai.com/account/api-keys."),
        "type": "invalid_request_error", "param": null, "code": "invalid_api_key"}})))
    .await;
    let mut s = settings();
    s.providers.insert(
        "openai".into(),
        ProviderSettings {
            api_key_env: Some("BUMBLE_TEST_KEY".into()),
            ..Default::default()
        },
    );
    let p = provider(
        &spec(&server),
        &s,
        &ctx_with(&s, &[("BUMBLE_TEST_KEY", KEY)]),
    )
    .expect("build");
    let err = p.complete(&request()).await.expect_err("401");
    let VlmError::Rejected {
        status,
        model,
        message,
        ..
    } = &err
    else {
        panic!("{err:?}")
    };
    assert_eq!((*status, model.as_str()), (401, "gpt-4o"));
    assert!(
        message.contains("Incorrect API key provided: [redacted]"),
        "{message}"
    );
    assert!(
        message.contains("invalid_api_key") && message.contains("BUMBLE_TEST_KEY"),
        "{message}"
    );
    assert_no_key(&[err.to_string(), format!("{err:?}")]);
    assert_eq!(count(&server).await, 1, "no retry on 401");
}

#[tokio::test]
async fn not_found_and_bad_request_are_final() {
    for (status, body, needle) in [
        (
            404,
            json!({"error": {"message": "The model `gpt-5o` does not exist or you do not have access to it.", "type": "invalid_request_error", "code": "model_not_found"}}),
            "check the model name",
        ),
        // vLLM's error body.
        (
            400,
            json!({"object": "error", "message": "This model's maximum context length is 4096 tokens.", "type": "BadRequestError", "param": null, "code": 400}),
            "maximum context length",
        ),
        (
            403,
            json!({"error": {"message": "Project does not have access to model", "type": "invalid_request_error"}}),
            "may not have access",
        ),
    ] {
        let server = server_with(ResponseTemplate::new(status).set_body_json(body)).await;
        let s = settings();
        let p = provider(&spec(&server), &s, &ctx_with(&s, &[])).expect("build");
        let err = p.complete(&request()).await.expect_err("final");
        assert!(
            matches!(&err, VlmError::Rejected { status: st, .. } if *st == status),
            "{err:?}"
        );
        assert!(err.to_string().contains(needle), "{err}");
        assert_eq!(count(&server).await, 1);
    }
}

#[tokio::test]
async fn schema_rejection_falls_back_to_json_in_text_and_is_remembered() {
    // A server of its own (not from wiremock's pool): the fallback is remembered per provider
    // URL for the whole process, and pooled servers are reused by other tests.
    let server = MockServer::builder().start().await;
    Mock::given(method("POST"))
        .and(wiremock::matchers::body_partial_json(json!({"response_format": {"type": "json_schema"}})))
        .respond_with(ResponseTemplate::new(400).set_body_json(json!({"error": {
            "message": "Invalid schema for response_format 'stage1': In context=(), 'required' is required to be supplied and to be an array including every key in properties. Missing 'reasoning'.",
            "type": "invalid_request_error", "param": "response_format", "code": null}})))
        .with_priority(1)
        .mount(&server)
        .await;
    let fenced = format!("Here you go:\n```json\n{}\n```", answer());
    Mock::given(method("POST"))
        .respond_with(ok(&fenced))
        .mount(&server)
        .await;
    let s = settings();
    let p = provider(&spec(&server), &s, &ctx_with(&s, &[])).expect("build");

    let r = p.complete(&request()).await.expect("fallback answer");
    assert_eq!(r.json, Some(answer()), "JSON found in the fenced text");
    assert_eq!(r.meta["structured_output"], "fallback");
    assert_eq!(count(&server).await, 2);
    let retry = body_of(&server, 1).await;
    assert!(retry.get("response_format").is_none());
    let last_user = &retry["messages"][3]["content"];
    let text = last_user.as_str().expect("text-only message");
    assert!(
        text.starts_with("`fly` is not a skill. Answer again."),
        "{text}"
    );
    assert!(
        text.contains("JSON schema") && text.contains("\"skill_name\""),
        "{text}"
    );

    // Remembered: the next call goes straight to JSON-in-text.
    let r = p.complete(&request()).await.expect("second call");
    assert_eq!(r.meta["structured_output"], "fallback");
    assert_eq!(count(&server).await, 3);
    assert!(body_of(&server, 2).await.get("response_format").is_none());
}

#[tokio::test]
async fn structured_output_off_sends_the_schema_as_an_instruction() {
    let server = server_with(ok(&format!("I think {{so}}. {}", answer()))).await;
    let mut s = settings();
    s.providers.insert(
        "openai".into(),
        ProviderSettings {
            structured_output: Some(false),
            temperature: Some(0.7),
            max_tokens: Some(99),
            seed: Some(42),
            headers: [("X-Title".to_string(), "bumble".to_string())].into(),
            ..Default::default()
        },
    );
    let p = provider(&spec(&server), &s, &ctx_with(&s, &[])).expect("build");
    let r = p.complete(&request()).await.expect("complete");
    assert_eq!(r.json, Some(answer()));
    assert_eq!(r.meta["structured_output"], "instruction");
    let body = body_of(&server, 0).await;
    assert!(body.get("response_format").is_none());
    assert_eq!(
        (
            body["temperature"].clone(),
            body["max_tokens"].clone(),
            body["seed"].clone()
        ),
        (json!(0.7), json!(99), json!(42))
    );
    assert!(
        body["messages"][3]["content"]
            .as_str()
            .expect("text")
            .contains("JSON schema")
    );
    let reqs = server.received_requests().await.expect("recorded");
    assert_eq!(
        reqs[0].headers.get("x-title").expect("extra header"),
        "bumble"
    );
}

#[tokio::test]
async fn malformed_truncated_and_empty_bodies_are_retried_cut_and_refused_ones_are_not() {
    let truncated = r#"{"id":"chatcmpl-1","choices":[{"index":0,"message":{"role":"assistant","content":"{\"subt"#;
    let mut length = completion(r#"{"reasoning": "The mug is"#);
    length["choices"][0]["finish_reason"] = json!("length");
    let mut refusal = completion("");
    refusal["choices"][0]["message"]["content"] = Value::Null;
    refusal["choices"][0]["message"]["refusal"] = json!("I can't help with that.");
    let mut empty = completion("");
    empty["choices"] = json!([]);
    let cases = [
        (
            ResponseTemplate::new(200).set_body_string("<html>Bad gateway</html>"),
            "not valid JSON",
        ),
        (
            ResponseTemplate::new(200).set_body_string(truncated),
            "not valid JSON",
        ),
        (
            ResponseTemplate::new(200).set_body_json(empty),
            "empty `choices`",
        ),
        (
            ResponseTemplate::new(200).set_body_json(json!({"object": "list"})),
            "no `choices`",
        ),
        (
            ResponseTemplate::new(200).set_body_json(length),
            "cut off at max_tokens = 256",
        ),
        (ResponseTemplate::new(200).set_body_json(refusal), "refused"),
    ];
    for (template, needle) in cases {
        let server = server_with(template).await;
        let s = settings();
        let p = provider(&spec(&server), &s, &ctx_with(&s, &[])).expect("build");
        let err = p.complete(&request()).await.expect_err(needle);
        assert!(
            // Complete answers that cannot be used fail at once; broken or empty bodies are
            // transient and retried until the retries run out.
            matches!(&err, VlmError::BadResponse { message, .. } if message.contains(needle))
                || matches!(&err, VlmError::Exhausted { attempts: 3, last, .. }
                    if last.contains(needle) && last.contains("HTTP 200 with an unreadable answer")),
            "{needle}: {err}"
        );
        let requests = if matches!(err, VlmError::Exhausted { .. }) {
            3
        } else {
            1
        };
        assert_eq!(count(&server).await, requests, "{needle}: requests");
    }
}

#[tokio::test]
async fn unparseable_answer_text_is_returned_without_json() {
    let server = server_with(ok("I would go to the kitchen.")).await;
    let s = settings();
    let p = provider(&spec(&server), &s, &ctx_with(&s, &[])).expect("build");
    let r = p.complete(&request()).await.expect("complete");
    assert_eq!(r.json, None);
    assert_eq!(r.text, "I would go to the kitchen.");
    assert!(
        r.meta["json_error"].contains("no JSON object"),
        "{:?}",
        r.meta
    );
}

#[tokio::test]
async fn query_header_carries_the_structured_question() {
    let server = server_with(ok(&answer().to_string())).await;
    let mut s = settings();
    s.providers.insert(
        "openai".into(),
        ProviderSettings {
            send_query_header: Some(true),
            ..Default::default()
        },
    );
    let p = provider(&spec(&server), &s, &ctx_with(&s, &[])).expect("build");
    p.complete(&request()).await.expect("complete");
    let reqs = server.received_requests().await.expect("recorded");
    let header = reqs[0]
        .headers
        .get("x-bumble-query")
        .expect("header")
        .to_str()
        .expect("ascii");
    let json = base64::engine::general_purpose::STANDARD
        .decode(header)
        .expect("b64");
    let query: bumble_core::vlm::Query = serde_json::from_slice(&json).expect("query");
    assert_eq!(query, request().query);
}

#[tokio::test]
async fn images_are_downscaled_to_the_max_side_keeping_their_type() {
    let server = server_with(ok(&answer().to_string())).await;
    let mut s = settings();
    s.image_max_side_px = 16;
    s.image_format = "keep".into();
    s.image_detail = "low".into();
    let p = provider(&spec(&server), &s, &ctx_with(&s, &[])).expect("build");
    let mut req = request();
    req.messages[1].parts = vec![Part::Image(image(ImageMime::Jpeg, 64, 32))];
    p.complete(&req).await.expect("complete");
    let body = body_of(&server, 0).await;
    let part = &body["messages"][1]["content"][0]["image_url"];
    assert_eq!(part["detail"], "low");
    let url = part["url"].as_str().expect("url");
    let b64 = url
        .strip_prefix("data:image/jpeg;base64,")
        .expect("jpeg data url");
    let img = image::load_from_memory(
        &base64::engine::general_purpose::STANDARD
            .decode(b64)
            .expect("b64"),
    )
    .expect("decode");
    assert_eq!((img.width(), img.height()), (16, 8));
}

#[tokio::test]
async fn cancel_returns_promptly() {
    let server = server_with(ok("{}").set_delay(Duration::from_secs(5))).await;
    let s = settings();
    let ctx = ctx_with(&s, &[]);
    let p = provider(&spec(&server), &s, &ctx).expect("build");
    let cancel = ctx.cancel.clone();
    let start = Instant::now();
    let call = tokio::spawn(async move { p.complete(&request()).await });
    tokio::time::sleep(Duration::from_millis(100)).await;
    cancel.cancel();
    let result = call.await.expect("join");
    assert_eq!(result, Err(VlmError::Cancelled));
    assert!(
        start.elapsed() < Duration::from_secs(1),
        "{:?}",
        start.elapsed()
    );
}

#[tokio::test]
async fn cancel_interrupts_backoff_sleeps() {
    let server = server_with(ResponseTemplate::new(503).insert_header("retry-after", "30")).await;
    let mut s = settings();
    s.backoff_max_secs = 60.0;
    let ctx = ctx_with(&s, &[]);
    let p = provider(&spec(&server), &s, &ctx).expect("build");
    let cancel = ctx.cancel.clone();
    let start = Instant::now();
    let call = tokio::spawn(async move { p.complete(&request()).await });
    tokio::time::sleep(Duration::from_millis(200)).await;
    cancel.cancel();
    assert_eq!(call.await.expect("join"), Err(VlmError::Cancelled));
    assert!(start.elapsed() < Duration::from_secs(2));
}

#[tokio::test]
async fn retry_after_longer_than_bumble_waits_gives_up_with_a_message() {
    let server = server_with(ResponseTemplate::new(429).insert_header("retry-after", "3600")).await;
    let s = settings();
    let p = provider(&spec(&server), &s, &ctx_with(&s, &[])).expect("build");
    let err = p.complete(&request()).await.expect_err("too long");
    assert!(err.to_string().contains("asks to wait 3600 s"), "{err}");
    assert_eq!(count(&server).await, 1);
}

#[tokio::test]
async fn concurrency_limit_is_shared_by_every_provider_of_a_context() {
    let server = server_with(ok(&answer().to_string()).set_delay(Duration::from_millis(300))).await;
    let mut s = settings();
    s.concurrency = 1;
    let ctx = ctx_with(&s, &[]);
    let a = provider(&spec(&server), &s, &ctx).expect("build");
    let b = provider(&spec(&server), &s, &ctx).expect("build");
    let start = Instant::now();
    let req = request();
    let (ra, rb) = tokio::join!(a.complete(&req), b.complete(&req));
    ra.expect("a");
    rb.expect("b");
    assert!(
        start.elapsed() >= Duration::from_millis(600),
        "{:?}: calls overlapped",
        start.elapsed()
    );
}

#[tokio::test]
async fn the_key_never_appears_in_any_output() {
    let s = settings();
    let mut outputs = Vec::new();
    let echo = format!("bad key {KEY}");
    let templates = [
        ResponseTemplate::new(401)
            .set_body_json(json!({"error": {"message": echo, "type": "invalid_request_error"}})),
        ResponseTemplate::new(400).set_body_string(format!("plain text error mentioning {KEY}")),
        ResponseTemplate::new(500).set_body_json(json!({"error": {"message": echo}})),
        ResponseTemplate::new(200).set_body_string(format!("not json {KEY}")),
        ResponseTemplate::new(200).set_body_json(completion(&format!("no json here {KEY}"))),
        ok("{}").set_delay(Duration::from_secs(2)),
    ];
    for template in templates {
        let server = server_with(template).await;
        let mut s = s.clone();
        s.request_timeout_secs = 0.3;
        s.max_retries = 1;
        s.providers.insert(
            "openai".into(),
            ProviderSettings {
                base_url: Some(format!("{}/v1", server.uri())),
                ..Default::default()
            },
        );
        // Official-looking spec without URL, so the key is required and sent.
        let p = provider(
            "openai:gpt-4o",
            &s,
            &ctx_with(&s, &[("OPENAI_API_KEY", KEY)]),
        )
        .expect("build");
        outputs.push(p.label());
        match p.complete(&request()).await {
            Ok(r) => outputs.push(format!("{:?}", r.meta)),
            Err(e) => outputs.extend([e.to_string(), format!("{e:?}")]),
        }
    }
    // Missing and unusable keys.
    let err = build_err("anthropic:claude", &s, &ctx_with(&s, &[]));
    outputs.extend([err.to_string(), format!("{err:?}")]);
    let ctx = ctx_with(&s, &[("OPENAI_API_KEY", KEY)]);
    outputs.push(format!("{ctx:?}"));
    assert!(
        outputs.iter().any(|o| o.contains("[redacted]")),
        "redaction happened somewhere"
    );
    assert_no_key(&outputs);
}
