//! `bumble eval --dry-run` and `bumble run --dry-run`: the plan runs with the oracle in the
//! simulator and is priced for the model named, and not one request leaves bumble — the
//! spec points at a listening socket on 127.0.0.1 that must see no connection.

mod common;

use common::bumble;
use serde_json::Value;
use std::net::TcpListener;

fn listener() -> (TcpListener, String) {
    let l = TcpListener::bind("127.0.0.1:0").expect("bind");
    l.set_nonblocking(true).expect("nonblocking");
    let addr = l.local_addr().expect("addr").to_string();
    (l, addr)
}

fn assert_untouched(l: &TcpListener) {
    match l.accept() {
        Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {}
        other => panic!("a dry run connected to the provider: {other:?}"),
    }
}

#[test]
fn eval_dry_run_prices_the_suite_without_a_request() {
    let (l, addr) = listener();
    let tmp = tempfile::tempdir().expect("tmp");
    let out = bumble()
        .args([
            "eval",
            "--suite",
            "smoke",
            "--seeds",
            "1..1",
            "--variants",
            "bumble",
        ])
        .args(["--vlm", &format!("openai:gpt-4o@http://{addr}/v1")])
        .args(["--dry-run", "--format", "json", "--out"])
        .arg(tmp.path().join("ev"))
        .output()
        .expect("run");
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_untouched(&l);
    assert!(!tmp.path().join("ev").exists(), "a dry run writes nothing");
    let v: Value = serde_json::from_slice(&out.stdout).expect("json");
    let t = &v["total"];
    let questions = t["questions"].as_u64().expect("questions");
    assert!(questions >= 20, "{v}");
    let plain = t["cost_usd"].as_f64().expect("priced");
    let cached = t["cost_cached_usd"].as_f64().expect("priced");
    assert!(plain > 0.0 && cached < plain, "{plain} {cached}");
    // the trials depend on the answers: no batch price
    assert!(t["cost_batch_usd"].is_null());
    // stage 1 of a trial shares a prefix OpenAI caches (1,024 tokens and more)
    let s1 = &v["kinds"]["stage 1 (skill)"];
    assert!(
        s1["cached_input_tokens"].as_u64().expect("cached") >= 1024,
        "{s1}"
    );
    // every question priced is the oracle's: as many as the trials asked
    let per_trial: u64 = v["trials"]
        .as_object()
        .expect("trials")
        .values()
        .map(|t| t["questions"].as_u64().unwrap_or(0))
        .sum();
    assert_eq!(per_trial, questions);
}

#[test]
fn run_dry_run_prices_one_trial_for_claude_with_cache_writes_and_reads() {
    let (l, addr) = listener();
    let out = bumble()
        .args(["run", "--task-id", "b1_diet_soda"])
        .args([
            "--vlm",
            &format!("anthropic:claude-sonnet-4-5@http://{addr}"),
        ])
        .args(["--dry-run", "--format", "json"])
        .output()
        .expect("run");
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_untouched(&l);
    let v: Value = serde_json::from_slice(&out.stdout).expect("json");
    let t = &v["total"];
    assert!(
        t["cache_write_input_tokens"].as_u64().expect("writes") > 0,
        "{t}"
    );
    assert!(t["cached_input_tokens"].as_u64().expect("reads") > 0, "{t}");
    assert!(
        t["cost_cached_usd"].as_f64() < t["cost_usd"].as_f64(),
        "{t}"
    );
    assert!(
        v["assumptions"].to_string().contains("o200k_base"),
        "Claude's counts are said to be estimates: {v}"
    );
}

#[test]
fn a_dry_run_of_a_decider_that_costs_nothing_is_a_usage_error() {
    let out = bumble()
        .args(["eval", "--suite", "smoke", "--vlm", "oracle", "--dry-run"])
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("costs nothing"));
}
