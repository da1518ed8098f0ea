//! The batch APIs (OpenAI Files + Batches, Anthropic Message Batches) against fake servers on
//! 127.0.0.1 written from the providers' API references: the synchronous bodies go up as
//! batch lines, the status is polled until it ends, every line's answer comes back under its
//! custom id with its usage marked batch (priced at half), failed and expired lines are
//! reported, and a second client re-attaches to the batch by its id without a second
//! submission.

mod common;

use async_trait::async_trait;
use bumble_bundle::model::Price;
use bumble_core::vlm::{Usage, VlmError, VlmProvider, VlmRequest, VlmResponse};
use bumble_vlm::batch::{BatchClient, BatchItem, BatchState};
use bumble_vlm::batch_server::{BatchFaults, serve_batches};
use bumble_vlm::{Ledger, VlmSpec};
use common::*;
use serde_json::json;
use std::collections::BTreeMap;
use std::sync::Arc;

/// Answers with the first value of the schema's `skill_name` enum.
struct FirstOption;

#[async_trait]
impl VlmProvider for FirstOption {
    fn label(&self) -> String {
        "first option".into()
    }
    async fn complete(&self, request: &VlmRequest) -> Result<VlmResponse, VlmError> {
        let first = request.schema["properties"]["skill_name"]["enum"][0].clone();
        Ok(VlmResponse {
            text: String::new(),
            json: Some(json!({"subtask": "go", "skill_name": first})),
            model: "m".into(),
            usage: Usage {
                input_tokens: 1_000_000,
                output_tokens: 100_000,
                ..Usage::default()
            },
            latency_ms: 0,
            retries: 0,
            meta: Default::default(),
            discarded: Vec::new(),
        })
    }
}

fn items(n: usize) -> Vec<BatchItem> {
    (0..n)
        .map(|i| BatchItem {
            custom_id: format!("q{i}"),
            request: request(),
        })
        .collect()
}

fn client(provider: &str, model: &str, addr: std::net::SocketAddr) -> BatchClient {
    let s = settings();
    // OpenAI's base URL ends in /v1 (its routes hang below it); Anthropic's is the host.
    let base = if provider == "openai" {
        format!("http://{addr}/v1")
    } else {
        format!("http://{addr}")
    };
    let spec = VlmSpec::parse(&format!("{provider}:{model}@{base}")).expect("spec");
    BatchClient::new(&spec, &s, &ctx_with(&s, &[])).expect("batch client")
}

async fn until_ended(c: &BatchClient, id: &str) -> bumble_vlm::batch::BatchStatus {
    for _ in 0..20 {
        let st = c.poll(id).await.expect("poll");
        if st.state != BatchState::InProgress {
            return st;
        }
    }
    panic!("batch {id} never ended");
}

const PROVIDERS: [(&str, &str); 3] = [
    ("openai", "gpt-4o"),
    ("anthropic", "claude-sonnet-4-5"),
    ("gemini", "gemini-2.5-flash"),
];

#[tokio::test]
async fn openai_anthropic_and_gemini_batches_submit_poll_and_read_every_line() {
    for (provider, model) in PROVIDERS {
        let faults = BatchFaults {
            polls_before_done: 2,
            fail: ["q2".to_string()].into(),
            expire: false,
            gemini_keys: true,
        };
        let (addr, log, task) = serve_batches(Arc::new(FirstOption), faults).await;
        let c = client(provider, model, addr);
        let id = c.submit(&items(4)).await.expect("submit");
        let status = until_ended(&c, &id).await;
        assert_eq!(status.state, BatchState::Ended, "{provider}: {status:?}");
        assert_eq!(
            (status.total, status.succeeded, status.failed),
            (4, 3, 1),
            "{provider}"
        );
        let results = c.results(&id, 256).await.expect("results");
        assert_eq!(results.len(), 4, "{provider}");
        let prices = BTreeMap::from([(
            model.to_string(),
            Price {
                input_per_mtok_usd: 2.0,
                output_per_mtok_usd: 10.0,
                cached_input_per_mtok_usd: None,
                cache_write_per_mtok_usd: None,
                batch_fraction: None,
                as_of: None,
            },
        )]);
        let ledger = Ledger::new(prices);
        for (custom_id, r) in &results {
            match (custom_id.as_str(), r) {
                ("q2", Err(e)) => assert!(e.to_string().contains("failed (injected)"), "{e}"),
                (_, Ok(r)) => {
                    assert_eq!(
                        r.json.as_ref().map(|j| j["skill_name"].clone()),
                        Some(json!("goto"))
                    );
                    assert!(r.usage.batch, "{provider}: usage marked batch");
                    assert_eq!(r.meta["batch_id"], id);
                    ledger.record(r);
                }
                (id, other) => panic!("{provider} {id}: {other:?}"),
            }
        }
        // 3 answers of (1 M in at 2 + 0.1 M out at 10) = 3 x 3.0 USD, billed at half
        let sum = ledger.summary();
        assert_eq!(sum.models[0].batch_calls, 3);
        assert!(
            (sum.total_cost_usd.expect("priced") - 4.5).abs() < 1e-9,
            "{sum:?}"
        );

        // Another client (a resumed run) re-attaches by id: no second submission.
        let again = client(provider, model, addr);
        assert_eq!(
            again.poll(&id).await.expect("poll").state,
            BatchState::Ended
        );
        assert_eq!(again.results(&id, 256).await.expect("results").len(), 4);
        assert_eq!(
            log.submissions.load(std::sync::atomic::Ordering::Relaxed),
            1
        );
        assert_eq!(log.lines.load(std::sync::atomic::Ordering::Relaxed), 4);
        task.abort();
    }
}

/// Gemini's inline responses are in request order and may carry no key: they are matched
/// to the custom ids by position (the client submits in custom-id order).
#[tokio::test]
async fn gemini_responses_without_keys_are_matched_by_position() {
    let faults = BatchFaults {
        gemini_keys: false,
        fail: ["q1".to_string()].into(),
        ..Default::default()
    };
    let (addr, _log, task) = serve_batches(Arc::new(FirstOption), faults).await;
    let c = client("gemini", "gemini-2.5-flash", addr);
    // submitted out of order: the client sorts by custom id
    let mut its = items(3);
    its.reverse();
    let id = c.submit(&its).await.expect("submit");
    assert!(id.starts_with("batches/"), "{id}");
    until_ended(&c, &id).await;
    let ids: Vec<String> = ["q2", "q0", "q1"].iter().map(|s| s.to_string()).collect();
    let results = c.results_of(&id, 256, &ids).await.expect("results");
    assert_eq!(results.len(), 3);
    assert!(
        results["q0"].is_ok() && results["q2"].is_ok(),
        "{results:?}"
    );
    let e = results["q1"].as_ref().expect_err("q1 failed");
    assert!(e.to_string().contains("q1 failed (injected)"), "{e}");
    task.abort();
}

#[tokio::test]
async fn an_expired_batch_is_reported_with_the_lines_it_finished() {
    for (provider, model) in PROVIDERS {
        let faults = BatchFaults {
            expire: true,
            ..Default::default()
        };
        let (addr, _log, task) = serve_batches(Arc::new(FirstOption), faults).await;
        let c = client(provider, model, addr);
        let id = c.submit(&items(4)).await.expect("submit");
        let status = until_ended(&c, &id).await;
        assert_eq!(status.state, BatchState::Expired, "{provider}: {status:?}");
        let ids: Vec<String> = (0..4).map(|i| format!("q{i}")).collect();
        let results = c.results_of(&id, 256, &ids).await.expect("results");
        let ok = results.values().filter(|r| r.is_ok()).count();
        assert_eq!(ok, 2, "{provider}: half answered");
        assert!(
            results
                .values()
                .filter_map(|r| r.as_ref().err())
                .all(|e| e.to_string().contains("expire")),
            "{provider}: {results:?}"
        );
        task.abort();
    }
}

#[tokio::test]
async fn a_decider_that_is_no_http_provider_has_no_batch() {
    let s = settings();
    let spec = VlmSpec::parse("replay:/nonexistent/trace").expect("spec");
    let err = BatchClient::new(&spec, &s, &ctx_with(&s, &[])).expect_err("no batch");
    assert!(err.to_string().contains("not an HTTP provider"), "{err}");
}
