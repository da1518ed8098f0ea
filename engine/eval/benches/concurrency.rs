//! Trials per second at concurrency 1 / 8 / 32 with a decider of fixed latency (the oracle
//! behind a 200 ms sleep per call, a stand-in for a remote VLM), and the wall time of the
//! paper suite with the oracle.
//!
//! Two figures per concurrency, both against `c` × concurrency 1:
//! - **sustained**: VLM calls answered per second while the queue still holds trials (from the
//!   start to the moment the last trial starts), i.e. while all `c` slots are busy — what a
//!   long evaluation (the paper suite's 210 trials) runs at. Calls, not trials, because the
//!   trials differ in length and the concurrency-1 run sees only four of them;
//! - **makespan**: trials over the wall time of the whole run, drain included. With four waves
//!   of `c` trials of uneven length the last wave's stragglers leave slots idle, so this one
//!   stays below linear even with free CPU.
//!
//! Each line also gives the CPU time the process used per VLM call (all threads, from
//! `/proc/self/stat`): the figure that decides how many trials two cores keep in flight, and
//! one that varies less with the machine's load than the wall-clock ones.
//!
//! `cargo bench -p bumble-eval --bench concurrency` (env `BUMBLE_BENCH_LATENCY_MS`, default
//! 200; `BUMBLE_BENCH_PAPER=0` skips the paper suite). Prints one line per measurement.

use bumble_bundle::Bundle;
use bumble_core::vlm::{VlmError, VlmProvider, VlmRequest, VlmResponse};
use bumble_eval::decider::Delayed;
use bumble_eval::runner::{DeciderHook, EvalPlan, HookFuture, RunOptions};
use bumble_eval::{Overrides, expand};
use std::path::Path;
use std::sync::{Arc, Mutex};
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

/// CPU seconds this process has used (user + system, all threads), from `/proc/self/stat`
/// (None where it cannot be read).
fn cpu_secs() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // fields after the command name (which is in parentheses and may hold spaces)
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    // USER_HZ is 100 on Linux
    Some(ticks / 100.0)
}

/// The decider, noting when each answer arrived.
struct Timed {
    inner: Arc<dyn VlmProvider>,
    answered: Arc<Mutex<Vec<Instant>>>,
}

#[async_trait::async_trait]
impl VlmProvider for Timed {
    fn label(&self) -> String {
        self.inner.label()
    }

    fn privileged(&self) -> bool {
        self.inner.privileged()
    }

    async fn complete(&self, request: &VlmRequest) -> Result<VlmResponse, VlmError> {
        let r = self.inner.complete(request).await;
        self.answered.lock().expect("lock").push(Instant::now());
        r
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
    let mut base: Option<(f64, f64)> = None;
    for c in [1usize, 8, 32] {
        // the smoke rows (2 tasks), four waves of `c` trials (concurrency 1: four trials)
        let seeds: Vec<u64> = (1..=(2 * c).max(2) as u64).collect();
        let p = plan(&b, "smoke", Some(seeds), c);
        let n = p.trials.len();
        let dir = tempfile::tempdir().expect("tmp");
        let starts: Arc<Mutex<Vec<Instant>>> = Arc::default();
        let answered: Arc<Mutex<Vec<Instant>>> = Arc::default();
        let hook: DeciderHook = {
            let (starts, answered) = (starts.clone(), answered.clone());
            Arc::new(move |_p, oracle, _h| -> HookFuture {
                starts.lock().expect("lock").push(Instant::now());
                let answered = answered.clone();
                Box::pin(async move {
                    let delayed = Arc::new(Delayed::new(Arc::new(oracle), latency));
                    Ok(Arc::new(Timed {
                        inner: delayed,
                        answered,
                    }) as Arc<dyn VlmProvider>)
                })
            })
        };
        let opts = RunOptions {
            decider: Some(hook),
            write_outputs: false,
            ..RunOptions::default()
        };
        let (t0, cpu0) = (Instant::now(), cpu_secs());
        let out = bumble_eval::run(&b, &p, dir.path(), &opts).expect("run");
        let secs = t0.elapsed().as_secs_f64();
        let cpu = cpu_secs().zip(cpu0).map(|(a, b)| a - b);
        let rate = n as f64 / secs;
        let calls: u64 = out.records.iter().map(|r| r.vlm_calls).sum();
        let last_start = starts
            .lock()
            .expect("lock")
            .iter()
            .copied()
            .max()
            .unwrap_or(t0);
        let window = last_start.duration_since(t0).as_secs_f64().max(1e-9);
        let in_window = answered
            .lock()
            .expect("lock")
            .iter()
            .filter(|t| **t <= last_start)
            .count();
        let sustained = in_window as f64 / window;
        let (b_sustained, b_rate) = *base.get_or_insert((sustained, rate));
        println!(
            "concurrency {c:>2}: sustained {sustained:.2} calls/s over {window:.1} s = {:.0} % of linear; \
             makespan {n} trials, {calls} calls of {latency_ms} ms in {secs:.1} s → {rate:.3} trials/s = {:.0} % of linear; \
             CPU {} ms per call",
            100.0 * sustained / (b_sustained * c as f64),
            100.0 * rate / (b_rate * c as f64),
            cpu.map_or("?".to_string(), |s| format!(
                "{:.1}",
                1000.0 * s / calls.max(1) as f64
            ))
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
