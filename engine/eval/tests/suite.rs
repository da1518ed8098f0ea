//! The harness on the shipped bundle: the smoke suite with the oracle, noisy deciders and the
//! failure analysis, a provider answering 429 under concurrency. The sweeps that take minutes
//! are `#[ignore]`d: `cargo test -p bumble-eval --test suite -- --ignored`.

mod common;

use bumble_bundle::Bundle;
use bumble_eval::analysis::Category;
use bumble_eval::decider::Label;
use bumble_eval::runner::{EvalPlan, RunOptions};
use bumble_eval::{Overrides, expand};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn bundle() -> Bundle {
    Bundle::load(&root()).unwrap_or_else(|r| panic!("bundle: {}", r.human()))
}

fn plan(b: &Bundle, suite: &str, vlm: &str, over: Overrides, concurrency: usize) -> EvalPlan {
    let s = b.suites.get(suite).expect("suite");
    EvalPlan {
        suite: suite.into(),
        bundle: root(),
        vlm: vlm.into(),
        concurrency,
        max_infrastructure_fraction: s.max_infrastructure_fraction,
        rows: s
            .rows
            .iter()
            .map(|r| (r.id.value.clone(), r.label()))
            .collect(),
        variants: over
            .variants
            .clone()
            .unwrap_or_else(|| s.variants.iter().map(|v| v.value.clone()).collect()),
        variant_labels: b.variant_labels(),
        trials: expand(b, s, &over).expect("expand"),
    }
}

#[test]
fn smoke_suite_with_the_oracle_succeeds_everywhere_and_writes_every_output() {
    let b = bundle();
    let p = plan(&b, "smoke", "oracle", Overrides::default(), 4);
    assert_eq!(p.trials.len(), 8, "2 rows × 2 variants × 2 seeds");
    let dir = tempfile::tempdir().expect("tmp");
    let out = bumble_eval::run(&b, &p, dir.path(), &RunOptions::default()).expect("run");
    assert!(!out.interrupted);
    assert_eq!(out.records.len(), 8);
    for r in &out.records {
        assert!(
            r.success,
            "{} failed: {} ({:?})",
            r.id, r.end_reason, r.category
        );
        assert_eq!(r.category, None);
        assert_eq!(r.agreed, r.decisions, "the oracle agrees with itself");
        let trial = dir.path().join(&r.trace);
        assert!(trial.join("journal.jsonl").is_file(), "{}", trial.display());
        assert!(trial.join("report.html").is_file());
    }
    assert_eq!(out.summary.overall["bumble"].successes, 4);
    assert_eq!(out.summary.overall["come"].successes, 4);
    // one line per trial, each id once
    let (records, bad) = bumble_eval::results::read(dir.path()).expect("read");
    assert!(bad.is_empty());
    let mut ids: Vec<&str> = records.iter().map(|r| r.id.as_str()).collect();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), 8);
    let md = std::fs::read_to_string(dir.path().join("table.md")).expect("table.md");
    assert!(
        md.contains("| task | BUMBLE | COME |"),
        "variants are headed by their labels in bumble.yaml: {md}"
    );
    assert!(
        md.contains("| Retrieve marker (B1) | 2/2 (100 %, 34–100) | 2/2 (100 %, 34–100) |"),
        "{md}"
    );
    let csv = std::fs::read_to_string(dir.path().join("table.csv")).expect("table.csv");
    assert_eq!(csv.lines().count(), 1 + 4 + 2, "{csv}");
    assert!(
        csv.contains(",bumble,BUMBLE,") && csv.contains(",come,COME,"),
        "{csv}"
    );
    let html = std::fs::read_to_string(dir.path().join("report.html")).expect("report.html");
    assert!(html.contains("<svg") && html.contains("PRIVILEGED"));
    for r in &out.records {
        assert!(
            html.contains(&format!("href=\"{}/report.html\"", r.trace)),
            "{}",
            r.id
        );
    }
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("summary.json")).expect("summary.json"),
    )
    .expect("json");
    assert_eq!(summary["finished"], 8);
}

#[test]
fn a_decider_that_is_always_wrong_fails_on_its_first_decision_as_wrong_skill() {
    let b = bundle();
    let mut p = plan(
        &b,
        "smoke",
        "noisy:1.0:3",
        Overrides {
            variants: Some(vec!["bumble".into()]),
            seeds: Some(vec![1]),
        },
        2,
    );
    for t in &mut p.trials {
        t.max_steps = 4;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let out = bumble_eval::run(&b, &p, dir.path(), &RunOptions::default()).expect("run");
    assert_eq!(out.records.len(), 2);
    for r in &out.records {
        assert!(!r.success, "{}", r.id);
        assert_eq!(r.category, Some(Category::WrongSkill), "{r:?}");
        assert_eq!(r.first_wrong_step, Some(1));
        assert_eq!(r.agreed, 0, "noisy:1 never agrees with the oracle");
        assert!(r.decisions >= 4, "{r:?}");
        let shadow = dir.path().join(&r.trace).join("shadow.jsonl");
        assert!(
            std::fs::read_to_string(shadow)
                .expect("shadow")
                .lines()
                .count()
                >= 4
        );
    }
}

fn labels(dir: &Path, r: &bumble_eval::results::TrialRecord) -> Vec<Label> {
    std::fs::read_to_string(dir.join(&r.trace).join("shadow.jsonl"))
        .expect("shadow")
        .lines()
        .map(|l| serde_json::from_str(l).expect("label"))
        .collect()
}

#[test]
fn no_som_trials_are_graded_by_the_segment_their_words_resolve_to() {
    let b = bundle();
    let no_som = |vlm: &str, max_steps: Option<u32>| {
        let mut p = plan(
            &b,
            "smoke",
            vlm,
            Overrides {
                variants: Some(vec!["no_som".into()]),
                seeds: Some(vec![1]),
            },
            1,
        );
        p.trials.retain(|t| t.row == "soda_b1");
        assert_eq!(p.trials.len(), 1);
        if let Some(m) = max_steps {
            p.trials[0].max_steps = m;
        }
        p
    };
    let run = |p: &EvalPlan, hook: bumble_eval::runner::DeciderHook| {
        let dir = tempfile::tempdir().expect("tmp");
        let opts = RunOptions {
            decider: Some(hook),
            ..RunOptions::default()
        };
        let out = bumble_eval::run(&b, p, dir.path(), &opts).expect("run");
        assert_eq!(out.records.len(), 1);
        let r = out.records[0].clone();
        let l = labels(dir.path(), &r);
        (r, l)
    };
    // the oracle (shadowed by a second oracle) names every object in words, and succeeds
    let (r, l) = run(&no_som("oracle", None), common::oracle_hook());
    assert!(r.success, "{r:?}");
    let words: Vec<&Label> = l.iter().filter(|l| l.expected_words.is_some()).collect();
    assert!(!words.is_empty(), "the soda task names objects: {l:?}");
    for w in &words {
        assert!(w.agrees(), "the same words resolve to the same mark: {w:?}");
        assert!(w.expected.is_some() && w.actual_words.is_some());
    }
    assert_eq!(r.agreed, r.decisions);
    // a trial the same decider fails for another reason (its step budget ends at the first
    // object it names) is no wrong parameter
    let first_named = words.iter().map(|w| w.step).min();
    let (short, l) = run(&no_som("oracle", first_named), common::oracle_hook());
    assert!(!short.success, "{short:?}");
    assert_eq!(short.category, Some(Category::Budget), "{short:?}");
    assert!(l.iter().any(|l| l.expected_words.is_some() && l.agrees()));
    // a wrong description is a wrong parameter, at the first object named
    let (wrong, l) = run(&no_som("oracle", None), common::wrong_words_hook());
    assert!(!wrong.success, "{wrong:?}");
    assert_eq!(wrong.category, Some(Category::WrongParameter), "{wrong:?}");
    assert_eq!(wrong.first_wrong_step, first_named, "{wrong:?}");
    let bad = l
        .iter()
        .find(|l| l.expected_words.is_some() && !l.agrees())
        .expect("a disagreeing free-text label");
    assert_ne!(bad.actual_words, bad.expected_words, "{bad:?}");
}

/// A local OpenAI-compatible server that refuses every other request with 429 and otherwise
/// always answers `done`.
async fn flaky_server() -> (
    std::net::SocketAddr,
    std::sync::Arc<std::sync::atomic::AtomicU64>,
) {
    use axum::{Router, http::StatusCode, response::IntoResponse, routing::post};
    use std::sync::atomic::{AtomicU64, Ordering};
    let hits = std::sync::Arc::new(AtomicU64::new(0));
    let h = hits.clone();
    let app = Router::new().route(
        "/v1/chat/completions",
        post(move || {
            let h = h.clone();
            async move {
                let n = h.fetch_add(1, Ordering::SeqCst);
                if n.is_multiple_of(2) {
                    return (
                        StatusCode::TOO_MANY_REQUESTS,
                        [("retry-after", "0")],
                        "{\"error\":{\"message\":\"slow down\"}}",
                    )
                        .into_response();
                }
                let content = serde_json::json!({"reasoning": "r", "subtask": "stop", "skill_name": "done"}).to_string();
                axum::Json(serde_json::json!({
                    "id": format!("c{n}"), "object": "chat.completion", "model": "flaky",
                    "choices": [{"index": 0, "finish_reason": "stop", "message": {"role": "assistant", "content": content}}],
                    "usage": {"prompt_tokens": 10, "completion_tokens": 5}
                }))
                .into_response()
            }
        }),
    );
    let listener = tokio::net::TcpListener::bind(("127.0.0.1", 0))
        .await
        .expect("bind");
    let addr = listener.local_addr().expect("addr");
    tokio::spawn(async move {
        let _ = axum::serve(listener, app).await;
    });
    (addr, hits)
}

#[test]
fn a_429_under_concurrency_slows_trials_but_fails_none() {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .expect("rt");
    let (addr, hits) = rt.block_on(flaky_server());
    let b = bundle();
    let vlm = format!("openai:flaky@http://{addr}/v1");
    let p = plan(&b, "smoke", &vlm, Overrides::default(), 4);
    let dir = tempfile::tempdir().expect("tmp");
    let out = bumble_eval::run(&b, &p, dir.path(), &RunOptions::default()).expect("run");
    assert_eq!(out.records.len(), 8);
    for r in &out.records {
        // `done` at step 1 is a wrong skill, never an infrastructure failure
        assert_ne!(r.category, Some(Category::Infrastructure), "{r:?}");
        assert_eq!(r.category, Some(Category::WrongSkill), "{r:?}");
        assert_eq!(r.end, "done");
    }
    let n = hits.load(std::sync::atomic::Ordering::SeqCst);
    assert!(
        n >= 16,
        "every answer needed a retry after a 429: {n} requests"
    );
    assert_eq!(out.infrastructure_fraction, 0.0);
}

/// Slow: P = 0 / 0.2 / 0.5 on the smoke rows with 6 seeds; success is monotone and the
/// failures are explained.
#[test]
#[ignore = "a sweep of 72 trials (minutes); run with --ignored"]
fn noisy_sweep_is_monotone_and_its_failures_are_categorised() {
    let b = bundle();
    let mut rates = Vec::new();
    for p_noise in ["0", "0.2", "0.5"] {
        let p = plan(
            &b,
            "smoke",
            &format!("noisy:{p_noise}:1"),
            Overrides {
                variants: None,
                seeds: Some((1..=6).collect()),
            },
            4,
        );
        let dir = tempfile::tempdir().expect("tmp");
        let out = bumble_eval::run(&b, &p, dir.path(), &RunOptions::default()).expect("run");
        let ok = out.records.iter().filter(|r| r.success).count();
        let failed: Vec<_> = out.records.iter().filter(|r| !r.success).collect();
        for r in &failed {
            assert!(r.category.is_some(), "{r:?}");
            assert_ne!(r.category, Some(Category::Infrastructure), "{r:?}");
        }
        eprintln!(
            "noisy:{p_noise}: {ok}/{} successes; failures {:?}",
            out.records.len(),
            out.summary
                .overall
                .values()
                .map(|c| c.failures.clone())
                .collect::<Vec<_>>()
        );
        rates.push(ok);
    }
    assert_eq!(rates[0], 24, "P = 0 is the oracle");
    assert!(rates[0] >= rates[1] && rates[1] >= rates[2], "{rates:?}");
    assert!(rates[2] < rates[0], "{rates:?}");
}
