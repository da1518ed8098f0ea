//! Trials per second at concurrency 1 / 8 / 32 with a decider of fixed latency (the oracle
//! behind a 200 ms sleep per call, a stand-in for a remote VLM), and the wall time of the
//! paper suite with the oracle.
//!
//! `cargo bench -p bumble-eval --bench concurrency` (env `BUMBLE_BENCH_LATENCY_MS`, default
//! 200; `BUMBLE_BENCH_PAPER=0` skips the paper suite). Prints one line per measurement.

use bumble_bundle::Bundle;
use bumble_core::vlm::VlmProvider;
use bumble_eval::decider::Delayed;
use bumble_eval::runner::{DeciderHook, EvalPlan, HookFuture, RunOptions};
use bumble_eval::{Overrides, expand};
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

fn plan(b: &Bundle, suite: &str, seeds: Option<Vec<u64>>, concurrency: usize) -> EvalPlan {
    let s = b.suites.get(suite).expect("suite");
    let over = Overrides {
        variants: Some(vec!["bumble".into()]),
        seeds,
    };
    EvalPlan {
        suite: suite.into(),
        bundle: b.root.clone(),
        vlm: "oracle".into(),
        concurrency,
        max_infrastructure_fraction: 1.0,
        rows: s
            .rows
            .iter()
            .map(|r| (r.id.value.clone(), r.label()))
            .collect(),
        variants: vec!["bumble".into()],
        variant_labels: b.variant_labels(),
        trials: expand(b, s, &over).expect("expand"),
    }
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let b = Bundle::load(&root).unwrap_or_else(|r| panic!("{}", r.human()));
    let latency_ms: u64 = std::env::var("BUMBLE_BENCH_LATENCY_MS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(200);
    let latency = Duration::from_millis(latency_ms);
    let hook: DeciderHook = Arc::new(move |_p, oracle, _h| -> HookFuture {
        Box::pin(async move {
            Ok(Arc::new(Delayed::new(Arc::new(oracle), latency)) as Arc<dyn VlmProvider>)
        })
    });
    let mut base = None;
    for c in [1usize, 8, 32] {
        // the smoke rows (2 tasks) with enough seeds for two waves of `c` trials
        let seeds: Vec<u64> = (1..=(c.max(2) as u64)).collect();
        let p = plan(&b, "smoke", Some(seeds), c);
        let n = p.trials.len();
        let dir = tempfile::tempdir().expect("tmp");
        let opts = RunOptions {
            decider: Some(hook.clone()),
            write_outputs: false,
            ..RunOptions::default()
        };
        let t0 = Instant::now();
        let out = bumble_eval::run(&b, &p, dir.path(), &opts).expect("run");
        let secs = t0.elapsed().as_secs_f64();
        let rate = n as f64 / secs;
        let calls: u64 = out.records.iter().map(|r| r.vlm_calls).sum();
        let b1 = *base.get_or_insert(rate);
        println!(
            "concurrency {c:>2}: {n} trials, {calls} calls of {latency_ms} ms, {secs:.1} s → {rate:.3} trials/s = {:.2}× concurrency 1 ({:.0} % of linear)",
            rate / b1,
            100.0 * rate / (b1 * c as f64)
        );
    }
    if std::env::var("BUMBLE_BENCH_PAPER").as_deref() != Ok("0") {
        let s = b.suites.get("paper").expect("paper suite");
        let p = EvalPlan {
            suite: "paper".into(),
            bundle: b.root.clone(),
            vlm: "oracle".into(),
            concurrency: 2,
            max_infrastructure_fraction: 1.0,
            rows: s
                .rows
                .iter()
                .map(|r| (r.id.value.clone(), r.label()))
                .collect(),
            variants: s.variants.iter().map(|v| v.value.clone()).collect(),
            variant_labels: b.variant_labels(),
            trials: expand(&b, s, &Overrides::default()).expect("expand"),
        };
        let dir = tempfile::tempdir().expect("tmp");
        let t0 = Instant::now();
        let out = bumble_eval::run(&b, &p, dir.path(), &RunOptions::default()).expect("run");
        let ok = out.records.iter().filter(|r| r.success).count();
        println!(
            "paper suite with the oracle, 2 trials in flight: {} trials ({ok} successes) in {:.1} s",
            out.records.len(),
            t0.elapsed().as_secs_f64()
        );
    }
}
