//! `bumble eval --dataset DIR --batch` end to end against the fake batch APIs on 127.0.0.1
//! (`bumble_vlm::batch_server`, written from the providers' API references): the batch id
//! is in OUT/batch.json before the run waits on it; a run killed with SIGKILL while the
//! batch is in progress and resumed with `--resume OUT` re-attaches to the same batch (one
//! submission in all) and grades every item, priced at the batch rate.

mod common;

use bumble_core::vlm::{Usage, VlmError, VlmProvider, VlmRequest, VlmResponse};
use bumble_vlm::batch_server::{BatchFaults, serve_batches};
use common::{bumble, copy_dir, root};
use serde_json::{Value, json};
use std::path::Path;
use std::process::Stdio;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// Answers every question with the first option its schema allows, 1,000 tokens in and 100
/// out (so the cost is known).
struct FirstOption;

#[async_trait::async_trait]
impl VlmProvider for FirstOption {
    fn label(&self) -> String {
        "first option".into()
    }
    async fn complete(&self, request: &VlmRequest) -> Result<VlmResponse, VlmError> {
        let mut answer = serde_json::Map::new();
        if let Some(props) = request.schema["properties"].as_object() {
            for (name, p) in props {
                let v = match p["enum"].get(0) {
                    Some(first) => first.clone(),
                    None => json!("the soda can on the table"),
                };
                answer.insert(name.clone(), v);
            }
        }
        Ok(VlmResponse {
            text: String::new(),
            json: Some(Value::Object(answer)),
            model: "gpt-4o".into(),
            usage: Usage {
                input_tokens: 1_000,
                output_tokens: 100,
                ..Usage::default()
            },
            latency_ms: 0,
            retries: 0,
            meta: Default::default(),
            discarded: Vec::new(),
        })
    }
}

fn batch_ids(out: &Path) -> Vec<String> {
    std::fs::read_to_string(out.join("batch.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<Value>(&t).ok())
        .and_then(|v| v["batches"].as_array().cloned())
        .unwrap_or_default()
        .iter()
        .filter_map(|b| b["id"].as_str().map(String::from))
        .collect()
}

/// The diet soda task of b1, seed 1, as a dataset (oracle trials).
fn dataset(dir: &Path) -> usize {
    let suite = dir.join("soda.yaml");
    std::fs::write(
        &suite,
        "seeds: [1]\nrows:\n  - { id: soda, tasks: [b1_diet_soda] }\n",
    )
    .expect("suite");
    let ds = dir.join("ds");
    let built = bumble()
        .args(["dataset", "build", "--suite"])
        .arg(&suite)
        .arg("--out")
        .arg(&ds)
        .output()
        .expect("dataset build");
    assert!(
        built.status.success(),
        "{}",
        String::from_utf8_lossy(&built.stderr)
    );
    let v: Value =
        serde_json::from_str(&std::fs::read_to_string(ds.join("dataset.json")).expect("json"))
            .expect("dataset.json");
    v["items"].as_array().expect("items").len()
}

#[test]
fn batch_eval_killed_while_waiting_resumes_on_the_same_batch() {
    let tmp = tempfile::tempdir().expect("tmp");
    let items = dataset(tmp.path());
    assert!(items > 3, "{items} items");
    let rt = tokio::runtime::Runtime::new().expect("runtime");
    let faults = BatchFaults {
        // the batch stays in progress for a few polls: long enough to kill the first run
        polls_before_done: 3,
        ..Default::default()
    };
    let (addr, log, _server) = rt.block_on(serve_batches(Arc::new(FirstOption), faults));
    let out = tmp.path().join("ev");
    let vlm = format!("openai:gpt-4o@http://{addr}/v1");
    let mut child = bumble()
        .args(["eval", "--dataset"])
        .arg(tmp.path().join("ds"))
        .args(["--vlm", &vlm, "--batch", "--batch-poll-secs", "2", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn");
    let t0 = Instant::now();
    while batch_ids(&out).is_empty() {
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "no batch id written in 5 minutes"
        );
        if let Ok(Some(status)) = child.try_wait() {
            panic!("bumble eval --batch ended before it was killed: {status}");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().expect("SIGKILL");
    let _ = child.wait();
    assert_eq!(log.submissions.load(Ordering::Relaxed), 1);
    assert_eq!(log.lines.load(Ordering::Relaxed), items as u64);
    assert!(
        !out.join("answers.jsonl").exists(),
        "killed before the batch ended"
    );
    let before = batch_ids(&out);

    let resumed = bumble()
        .arg("eval")
        .arg("--resume")
        .arg(&out)
        .output()
        .expect("resume");
    let text = String::from_utf8_lossy(&resumed.stdout);
    assert_eq!(
        resumed.status.code(),
        Some(0),
        "{text}{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    assert!(text.contains("re-attaching to 1 batch(es)"), "{text}");
    assert_eq!(
        log.submissions.load(Ordering::Relaxed),
        1,
        "never a second submission"
    );
    assert_eq!(batch_ids(&out), before);
    let answers = std::fs::read_to_string(out.join("answers.jsonl")).expect("answers");
    let answers: Vec<Value> = answers
        .lines()
        .map(|l| serde_json::from_str(l).expect("json"))
        .collect();
    assert_eq!(answers.len(), items, "one answer per item");
    assert!(
        answers.iter().all(|a| a["error"].is_null()),
        "every item answered by the batch: {answers:?}"
    );
    // every line billed once, at half of gpt-4o's list price (2.50 in / 10.00 out per M):
    // 1,000 in and 100 out is 0.0035 USD, 0.00175 in a batch
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("summary"))
            .expect("json");
    let m = &summary["cost"]["models"][0];
    assert_eq!(m["calls"], items as u64, "{summary}");
    assert_eq!(m["batch_calls"], items as u64);
    let cost = summary["cost"]["total_cost_usd"].as_f64().expect("priced");
    assert!(
        (cost - 0.00175 * items as f64).abs() < 1e-9,
        "{cost} for {items} items"
    );
    assert!(text.contains("batch"), "{text}");

    // memory collect --batch: the items go up as one more batch; the lessons are asked
    // synchronously (a few calls, at the synchronous price) and written into the bundle's
    // memory.d/
    let bundle = tmp.path().join("bundle");
    for sub in ["skills.d", "prompts.d", "buildings.d", "evals.d"] {
        copy_dir(&root().join(sub), &bundle.join(sub));
    }
    std::fs::copy(root().join("bumble.yaml"), bundle.join("bumble.yaml")).expect("manifest");
    let collected = bumble()
        .args(["memory", "collect", "--bundle"])
        .arg(&bundle)
        .arg("--dataset")
        .arg(tmp.path().join("ds"))
        .args([
            "--vlm",
            &vlm,
            "--batch",
            "--batch-poll-secs",
            "0",
            "--per-skill",
            "1",
        ])
        .output()
        .expect("collect");
    let text = String::from_utf8_lossy(&collected.stdout);
    assert_eq!(
        collected.status.code(),
        Some(0),
        "{text}{}",
        String::from_utf8_lossy(&collected.stderr)
    );
    assert_eq!(log.submissions.load(Ordering::Relaxed), 2, "{text}");
    assert!(
        tmp.path().join("ds/collect-batch/batch.json").is_file(),
        "{text}"
    );
    let lessons = std::fs::read_dir(bundle.join("memory.d"))
        .map(|d| {
            d.flatten()
                .filter(|e| e.path().extension().is_some_and(|x| x == "yaml"))
                .count()
        })
        .unwrap_or(0);
    assert!(lessons >= 1, "{text}");
    assert_eq!(
        log.sync_calls.load(Ordering::Relaxed),
        lessons as u64,
        "one synchronous call per lesson: {text}"
    );
}

fn summary(out: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("summary"))
        .expect("json")
}

fn answers(out: &Path) -> Vec<Value> {
    std::fs::read_to_string(out.join("answers.jsonl"))
        .expect("answers")
        .lines()
        .map(|l| serde_json::from_str(l).expect("json"))
        .collect()
}

#[test]
fn a_failed_line_is_asked_again_synchronously_and_an_expired_batch_is_reported() {
    let tmp = tempfile::tempdir().expect("tmp");
    let items = dataset(tmp.path());
    let rt = tokio::runtime::Runtime::new().expect("runtime");

    // first its price: a dataset dry run says what the batch would cost, and sends nothing
    let dry = bumble()
        .args(["eval", "--dataset"])
        .arg(tmp.path().join("ds"))
        .args(["--vlm", "anthropic:claude-sonnet-4-5@http://127.0.0.1:9"])
        .args(["--dry-run", "--format", "json"])
        .output()
        .expect("dry run");
    assert_eq!(
        dry.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&dry.stderr)
    );
    let v: Value = serde_json::from_slice(&dry.stdout).expect("json");
    assert_eq!(v["total"]["questions"], items as u64, "{v}");
    assert_eq!(v["batchable"], true);
    let (plain, batch) = (
        v["total"]["cost_usd"].as_f64().expect("priced"),
        v["total"]["cost_batch_usd"].as_f64().expect("priced"),
    );
    assert!((batch - plain / 2.0).abs() < 1e-9, "{plain} {batch}");

    let run = |faults: BatchFaults, out: &Path| {
        let (addr, log, server) = rt.block_on(serve_batches(Arc::new(FirstOption), faults));
        let r = bumble()
            .args(["eval", "--dataset"])
            .arg(tmp.path().join("ds"))
            .args([
                "--vlm",
                &format!("anthropic:claude-sonnet-4-5@http://{addr}"),
            ])
            .args(["--batch", "--batch-poll-secs", "0", "--out"])
            .arg(out)
            .output()
            .expect("run");
        server.abort();
        (r, log)
    };

    // one line fails: it is asked again synchronously, at the synchronous price
    let out = tmp.path().join("failed");
    let faults = BatchFaults {
        fail: ["v0-i1".to_string()].into(),
        ..Default::default()
    };
    let (r, log) = run(faults, &out);
    let text = String::from_utf8_lossy(&r.stdout);
    assert_eq!(r.status.code(), Some(0), "{text}");
    assert!(
        text.contains("1 failed line(s) asked again synchronously"),
        "{text}"
    );
    assert_eq!(log.sync_calls.load(Ordering::Relaxed), 1);
    assert!(answers(&out).iter().all(|a| a["error"].is_null()));
    let m = &summary(&out)["cost"]["models"][0];
    assert_eq!(m["calls"], items as u64, "{m}");
    assert_eq!(m["batch_calls"], items as u64 - 1, "{m}");

    // the batch expires half done: the rest is reported, not asked again
    let out = tmp.path().join("expired");
    let faults = BatchFaults {
        expire: true,
        ..Default::default()
    };
    let (r, log) = run(faults, &out);
    let text = String::from_utf8_lossy(&r.stdout);
    assert_eq!(r.status.code(), Some(0), "{text}");
    assert!(text.contains("EXPIRED"), "{text}");
    let unanswered = items - items / 2;
    assert!(
        text.contains(&format!("{unanswered} line(s) expired")),
        "{text}"
    );
    assert_eq!(log.sync_calls.load(Ordering::Relaxed), 0, "not asked again");
    let errors = answers(&out)
        .iter()
        .filter(|a| a["error"].as_str().is_some_and(|e| e.contains("expire")))
        .count();
    assert_eq!(errors, unanswered);
}

#[test]
fn batch_needs_an_http_provider_and_a_fresh_folder() {
    let tmp = tempfile::tempdir().expect("tmp");
    let ds = tmp.path().join("ds");
    std::fs::create_dir_all(&ds).expect("mkdir");
    std::fs::write(
        ds.join("dataset.json"),
        r#"{"suite": "x", "trials": [], "items": []}"#,
    )
    .expect("dataset");
    let out = bumble()
        .args(["eval", "--dataset"])
        .arg(&ds)
        .args(["--vlm", "oracle", "--batch", "--out"])
        .arg(tmp.path().join("o"))
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("not an HTTP provider"), "{err}");
    // a folder that already holds a batch run is continued with --resume, never restarted
    let again = bumble()
        .args(["eval", "--dataset"])
        .arg(&ds)
        .args([
            "--vlm",
            "openai:gpt-4o@http://127.0.0.1:9/v1",
            "--batch",
            "--out",
        ])
        .arg(tmp.path().join("o"))
        .output()
        .expect("run");
    assert_eq!(again.status.code(), Some(2));
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(err.contains("--resume"), "{err}");
    let _ = root();
}
