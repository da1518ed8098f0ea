//! The fault matrix at the provider: a local fault-injecting server (127.0.0.1) scripts each
//! failure once, then answers well; every case asserts how many requests were made (retries),
//! the outcome and the recorded reason. Transient faults (malformed 200s, resets, 5xx, 429,
//! hangs, connections closed mid-body) are retried; permanent ones (401, an oversized
//! answer, an answer cut off at max_tokens) are not.

mod common;

use bumble_core::vlm::VlmError;
use bumble_vlm::fault_server::{Fault, serve_faults};
use common::{KEY, answer, ctx_with, provider, request, settings_for};
use serde_json::{Value, json};

fn ok_body(content: &str) -> String {
    json!({
        "id": "chatcmpl-1",
        "model": "m",
        "choices": [{"index": 0, "finish_reason": "stop",
            "message": {"role": "assistant", "content": content}}],
        "usage": {"prompt_tokens": 12, "completion_tokens": 4,
            "prompt_tokens_details": {"cached_tokens": 8}}
    })
    .to_string()
}

fn good() -> Fault {
    Fault::ok_body(ok_body(&answer().to_string()))
}

struct Case {
    name: &'static str,
    first: Fault,
    /// Requests the provider makes for one call.
    requests: usize,
    /// `Ok(retries)` or the error text it must contain.
    outcome: Result<u32, &'static str>,
}

async fn run_case(case: Case, timeout_secs: f64) {
    let (addr, log, server) = serve_faults(vec![case.first, good()], None).await;
    let mut settings = settings_for("openai", &format!("http://{addr}/v1"));
    settings.request_timeout_secs = timeout_secs;
    settings.max_response_bytes = 64 * 1024;
    let ctx = ctx_with(&settings, &[("OPENAI_API_KEY", KEY)]);
    let p = provider("openai:m", &settings, &ctx).expect("provider");
    let result = p.complete(&request()).await;
    assert_eq!(log.count(), case.requests, "{}: requests made", case.name);
    match (case.outcome, result) {
        (Ok(retries), Ok(r)) => {
            assert_eq!(r.retries, retries, "{}: retries", case.name);
            assert_eq!(
                r.json,
                Some(answer()),
                "{}: the answer after the fault",
                case.name
            );
            assert_eq!(r.usage.cached_input_tokens, 8, "{}", case.name);
        }
        (Err(needle), Err(e)) => {
            let text = e.to_string();
            assert!(
                text.contains(needle),
                "{}: `{text}` lacks `{needle}`",
                case.name
            );
            assert!(!text.contains(KEY), "{}: key leaked: {text}", case.name);
        }
        (want, got) => panic!("{}: wanted {want:?}, got {got:?}", case.name),
    }
    server.abort();
}

#[tokio::test]
async fn transient_faults_are_retried_and_permanent_ones_are_not() {
    let cases = vec![
        Case {
            name: "truncated 200 body",
            first: Fault::ok_body(r#"{"id":"x","choices":[{"message":{"content":"{\"sub"#),
            requests: 2,
            outcome: Ok(1),
        },
        Case {
            name: "non-JSON 200",
            first: Fault::ok_body("<html>gateway says hi</html>"),
            requests: 2,
            outcome: Ok(1),
        },
        Case {
            name: "empty choices",
            first: Fault::ok_body(r#"{"id":"x","choices":[]}"#),
            requests: 2,
            outcome: Ok(1),
        },
        Case {
            name: "429 with Retry-After",
            first: Fault::Status {
                status: 429,
                headers: vec![("retry-after".into(), "0".into())],
                body: r#"{"error":{"message":"slow down"}}"#.into(),
            },
            requests: 2,
            outcome: Ok(1),
        },
        Case {
            name: "500",
            first: Fault::status(500, "internal error"),
            requests: 2,
            outcome: Ok(1),
        },
        Case {
            name: "503",
            first: Fault::status(503, r#"{"error":{"message":"overloaded"}}"#),
            requests: 2,
            outcome: Ok(1),
        },
        Case {
            name: "connection closed mid-body",
            first: Fault::CloseMidBody,
            requests: 2,
            outcome: Ok(1),
        },
        Case {
            name: "connection closed before an answer",
            first: Fault::Close,
            requests: 2,
            outcome: Ok(1),
        },
        Case {
            name: "401",
            first: Fault::status(401, r#"{"error":{"message":"bad key"}}"#),
            requests: 1,
            outcome: Err("OPENAI_API_KEY"),
        },
        Case {
            name: "answer larger than max_response_bytes",
            first: Fault::ok_body(ok_body(&"x".repeat(100_000))),
            requests: 1,
            outcome: Err("vlm.max_response_bytes"),
        },
        Case {
            name: "answer cut off at max_tokens",
            first: Fault::ok_body(
                json!({"choices": [{"finish_reason": "length",
                    "message": {"content": "{\"reasoning\": \"long"}}],
                    "usage": {"prompt_tokens": 50, "completion_tokens": 256}})
                .to_string(),
            ),
            requests: 1,
            outcome: Err("max_tokens"),
        },
    ];
    for case in cases {
        run_case(case, 5.0).await;
    }
}

#[tokio::test]
async fn a_hang_past_the_timeout_is_retried() {
    run_case(
        Case {
            name: "hang past request_timeout_secs",
            first: Fault::Hang { secs: 3.0 },
            requests: 2,
            outcome: Ok(1),
        },
        0.5,
    )
    .await;
}

#[tokio::test]
async fn retries_are_bounded() {
    let script = vec![Fault::status(502, "bad gateway"); 10];
    let (addr, log, server) = serve_faults(script, None).await;
    let settings = settings_for("openai", &format!("http://{addr}/v1"));
    let ctx = ctx_with(&settings, &[]);
    let p = provider("openai:m", &settings, &ctx).expect("provider");
    let err = p.complete(&request()).await.expect_err("exhausted");
    // max_retries = 2 in the test settings: 3 attempts in all.
    assert_eq!(log.count(), 3);
    assert!(
        matches!(&err, VlmError::Exhausted { attempts: 3, last, .. } if last.contains("502")),
        "{err}"
    );
    server.abort();
}

#[tokio::test]
async fn a_billed_failure_carries_its_usage() {
    let body = json!({"model": "m-2024", "choices": [{"finish_reason": "length",
        "message": {"content": "{\"reasoning\": \"long"}}],
        "usage": {"prompt_tokens": 50, "completion_tokens": 256}})
    .to_string();
    let (addr, _log, server) = serve_faults(vec![Fault::ok_body(body)], None).await;
    let settings = settings_for("openai", &format!("http://{addr}/v1"));
    let ctx = ctx_with(&settings, &[]);
    let p = provider("openai:m", &settings, &ctx).expect("provider");
    match p.complete(&request()).await {
        Err(VlmError::BadResponse { usage, model, .. }) => {
            assert_eq!((usage.input_tokens, usage.output_tokens), (50, 256));
            assert_eq!(model, "m-2024");
        }
        other => panic!("expected a billed BadResponse, got {other:?}"),
    }
    server.abort();
}

#[tokio::test]
async fn a_rejected_temperature_is_left_out_from_then_on() {
    let reject = Fault::status(
        400,
        r#"{"error":{"message":"Unsupported value: 'temperature' does not support 0.0 with this model.","type":"invalid_request_error","param":"temperature"}}"#,
    );
    let (addr, log, server) = serve_faults(vec![reject, good(), good()], None).await;
    let settings = settings_for("openai", &format!("http://{addr}/v1"));
    let ctx = ctx_with(&settings, &[]);
    let p = provider("openai:temperature-shy", &settings, &ctx).expect("provider");
    p.complete(&request())
        .await
        .expect("answered after dropping temperature");
    p.complete(&request()).await.expect("second call");
    let bodies: Vec<Value> = log
        .bodies()
        .iter()
        .map(|b| serde_json::from_str(b).expect("json"))
        .collect();
    assert_eq!(bodies.len(), 3);
    assert!(bodies[0].get("temperature").is_some());
    assert!(bodies[1].get("temperature").is_none(), "{}", bodies[1]);
    assert!(bodies[2].get("temperature").is_none(), "remembered");
    server.abort();
}

/// A key planted in JSON and text error bodies at every offset around the 200-character
/// excerpt boundary, and in answers: no error, no answer text, no parsed JSON holds any part
/// of it that could identify it.
#[tokio::test]
async fn planted_keys_never_come_back_whole_or_in_part() {
    const PLANTED: &str = "sk-live-PLANTED-do-not-leak-0123456789";
    let mut script = Vec::new();
    for offset in 150..=210 {
        let pad = "p".repeat(offset);
        script.push(Fault::status(
            400,
            format!("{pad}Bearer {PLANTED} trailing text"),
        ));
        script.push(Fault::status(
            401,
            json!({"error": {"message": format!("{pad}{PLANTED}")}}).to_string(),
        ));
    }
    let n_errors = script.len();
    script.push(Fault::ok_body(ok_body(
        &json!({"reasoning": format!("your key is {PLANTED}"), "subtask": "go", "skill_name": "goto"})
            .to_string(),
    )));
    let (addr, _log, server) = serve_faults(script, None).await;
    let settings = settings_for("openai", &format!("http://{addr}/v1"));
    let ctx = ctx_with(&settings, &[("OPENAI_API_KEY", PLANTED)]);
    let p = provider("openai:m", &settings, &ctx).expect("provider");
    let fragment = &PLANTED[..12];
    for _ in 0..n_errors {
        let text = p
            .complete(&request())
            .await
            .expect_err("error body")
            .to_string();
        assert!(!text.contains(fragment), "a part of the key leaked: {text}");
    }
    let r = p.complete(&request()).await.expect("answer");
    let all = format!("{} {:?} {:?}", r.text, r.json, r.meta);
    assert!(!all.contains(fragment), "the echoed key leaked: {all}");
    assert!(all.contains("[redacted]"), "{all}");
    server.abort();
}

/// A 429 seen by one call holds back every call of the same context (concurrent eval
/// trials share one backoff): a second provider that starts after the 429 waits out the
/// server's Retry-After although its own request would have been answered at once.
#[tokio::test]
async fn a_429_holds_back_every_call_of_the_context() {
    let (addr, log, server) = serve_faults(
        vec![
            Fault::Status {
                status: 429,
                headers: vec![("retry-after".into(), "1".into())],
                body: r#"{"error":{"message":"rate limited"}}"#.into(),
            },
            good(),
            good(),
        ],
        None,
    )
    .await;
    let settings = settings_for("openai", &format!("http://{addr}/v1"));
    let ctx = ctx_with(&settings, &[("OPENAI_API_KEY", KEY)]);
    let first = provider("openai:m", &settings, &ctx).expect("provider");
    let second = provider("openai:m", &settings, &ctx).expect("provider");
    let a = tokio::spawn(async move { first.complete(&request()).await });
    // the second call starts once the 429 has been answered
    while log.count() == 0 {
        tokio::time::sleep(std::time::Duration::from_millis(5)).await;
    }
    tokio::time::sleep(std::time::Duration::from_millis(50)).await;
    let t0 = std::time::Instant::now();
    let b = second.complete(&request()).await.expect("second call");
    let waited = t0.elapsed();
    assert!(
        waited >= std::time::Duration::from_millis(800),
        "the second call went out after {waited:?}, inside the server's Retry-After"
    );
    assert_eq!(b.retries, 0, "it waited; it was not refused");
    let a = a.await.expect("join").expect("first call");
    assert_eq!(a.retries, 1);
    assert_eq!(log.count(), 3);
    // a separate context is not held back
    let other = ctx_with(&settings, &[("OPENAI_API_KEY", KEY)]);
    assert!(other.pacer.wait().is_zero());
    server.abort();
}
