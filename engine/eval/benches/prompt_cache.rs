//! What the prompt cache saves on the paper suite at list prices, per provider.
//!
//! Each trial of the suite runs in the simulator with bumble's real HTTP provider of each
//! dialect (OpenAI, Anthropic, Gemini) talking to the local test server on 127.0.0.1, where
//! the oracle answers; the server reports usage the way that provider does — prompt tokens
//! counted from the request it received ([`bumble_vlm::estimate`]: o200k text, the
//! provider's image rule) and the cached part from a cache that follows the provider's
//! documented rules (OpenAI and Gemini: any shared prefix in 128-token blocks from 1,024;
//! Anthropic: the prefix up to a `cache_control` breakpoint, written once, read after). So
//! what is measured is what the bytes bumble sends share, read back through each provider's
//! usage fields into the ledger.
//!
//! Prints, per provider: trials, questions, input tokens per trial, the cached fraction,
//! and the suite's cost with the cache and without it (the same tokens all at the input
//! price), at `vlm.prices`.
//!
//! `cargo bench --workspace --bench prompt_cache` (env `BUMBLE_BENCH_SUITE`, default
//! `paper`; `BUMBLE_BENCH_SEEDS`, e.g. `1..2`, to run fewer trials).

use bumble_bundle::Bundle;
use bumble_core::vlm::{Usage, VlmError, VlmProvider, VlmRequest, VlmResponse};
use bumble_eval::runner::{DeciderHook, EvalPlan, HookFuture, RunOptions};
use bumble_eval::{Overrides, expand};
use bumble_vlm::estimate::{CacheSim, cache_rule, count_request, text_tokens};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// The oracle, answering with the usage the provider would report for the request as the
/// server received it.
struct Caching {
    oracle: bumble_sim::Oracle,
    provider: &'static str,
    detail: String,
    cache: Arc<Mutex<CacheSim>>,
}

#[async_trait::async_trait]
impl VlmProvider for Caching {
    fn label(&self) -> String {
        "oracle behind a caching fake".into()
    }
    async fn complete(&self, request: &VlmRequest) -> Result<VlmResponse, VlmError> {
        let mut r = self.oracle.complete(request).await?;
        let t = count_request(self.provider, request, &self.detail);
        let out = text_tokens(&r.json.as_ref().map(|j| j.to_string()).unwrap_or_default());
        r.usage = self.cache.lock().expect("lock").usage(&t, out);
        Ok(r)
    }
}

/// The usage bumble's provider read back, per trial.
#[derive(Default, Clone, Copy)]
struct Sums {
    calls: u64,
    usage: Usage,
}

struct Tally {
    inner: Arc<dyn VlmProvider>,
    trial: String,
    sums: Arc<Mutex<BTreeMap<String, Sums>>>,
}

#[async_trait::async_trait]
impl VlmProvider for Tally {
    fn label(&self) -> String {
        self.inner.label()
    }
    async fn complete(&self, request: &VlmRequest) -> Result<VlmResponse, VlmError> {
        let r = self.inner.complete(request).await?;
        let mut s = self.sums.lock().expect("lock");
        let e = s.entry(self.trial.clone()).or_default();
        e.calls += 1;
        e.usage.input_tokens += r.usage.input_tokens;
        e.usage.output_tokens += r.usage.output_tokens;
        e.usage.cached_input_tokens += r.usage.cached_input_tokens;
        e.usage.cache_write_input_tokens += r.usage.cache_write_input_tokens;
        Ok(r)
    }
}

fn plan(b: &Bundle, suite: &str, seeds: Option<Vec<u64>>) -> EvalPlan {
    let s = b.suites.get(suite).expect("suite");
    let over = Overrides {
        variants: None,
        seeds,
    };
    EvalPlan {
        suite: suite.into(),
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
        trials: expand(b, s, &over).expect("expand"),
    }
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let b = Bundle::load(&root).unwrap_or_else(|r| panic!("{}", r.human()));
    let suite = std::env::var("BUMBLE_BENCH_SUITE").unwrap_or_else(|_| "paper".into());
    let seeds = std::env::var("BUMBLE_BENCH_SEEDS")
        .ok()
        .map(|s| bumble_bundle::suite::parse_seed_range(&s).expect("BUMBLE_BENCH_SEEDS: 1..N"));
    let p = plan(&b, &suite, seeds);
    println!(
        "prompt cache on suite {suite}: {} trials (variants {}), the oracle answering behind each provider's fake",
        p.trials.len(),
        p.variants.join(", ")
    );
    println!(
        "{:<30} {:>6} {:>9} {:>12} {:>8} {:>12} {:>12} {:>7}",
        "provider",
        "trials",
        "questions",
        "in / trial",
        "cached",
        "USD cached",
        "USD plain",
        "saved"
    );
    for (provider, model, base) in [
        ("openai", "gpt-4o", "/v1"),
        ("anthropic", "claude-sonnet-4-5", ""),
        ("gemini", "gemini-2.5-flash", ""),
    ] {
        let mut settings = b.manifest.vlm.clone();
        settings
            .providers
            .entry(provider.into())
            .or_default()
            .send_query_header = Some(true);
        let cache = Arc::new(Mutex::new(CacheSim::new(cache_rule(provider, model))));
        let sums: Arc<Mutex<BTreeMap<String, Sums>>> = Arc::default();
        let detail = settings.image_detail.clone();
        let hook: DeciderHook = {
            let (cache, sums, settings) = (cache.clone(), sums.clone(), settings.clone());
            Arc::new(move |trial, oracle, _h| -> HookFuture {
                let (cache, sums, settings) = (cache.clone(), sums.clone(), settings.clone());
                let detail = detail.clone();
                Box::pin(async move {
                    let fake: Arc<dyn VlmProvider> = Arc::new(Caching {
                        oracle,
                        provider,
                        detail,
                        cache,
                    });
                    let (addr, _server) = bumble_vlm::test_server::serve(fake).await;
                    let spec = bumble_vlm::VlmSpec::http(
                        provider,
                        model,
                        Some(&format!("http://{addr}{base}")),
                    );
                    let ctx = bumble_vlm::ProviderContext::new(&settings);
                    let http = bumble_vlm::build_provider(&spec, &settings, &ctx)
                        .map_err(|e| e.to_string())?;
                    Ok(Arc::new(Tally {
                        inner: http,
                        trial: trial.id.clone(),
                        sums,
                    }) as Arc<dyn VlmProvider>)
                })
            })
        };
        let dir = tempfile::tempdir().expect("tmp");
        let opts = RunOptions {
            decider: Some(hook),
            write_outputs: false,
            ..RunOptions::default()
        };
        let t0 = Instant::now();
        bumble_eval::run(&b, &p, dir.path(), &opts).expect("run");
        let sums = sums.lock().expect("lock").clone();
        let mut all = Sums::default();
        for s in sums.values() {
            all.calls += s.calls;
            all.usage.input_tokens += s.usage.input_tokens;
            all.usage.output_tokens += s.usage.output_tokens;
            all.usage.cached_input_tokens += s.usage.cached_input_tokens;
            all.usage.cache_write_input_tokens += s.usage.cache_write_input_tokens;
        }
        let price = bumble_vlm::price_of(&b.manifest.vlm.prices, model).expect("a list price");
        let cached_usd = bumble_vlm::cost_usd(price, &all.usage);
        let plain_usd = bumble_vlm::cost_usd(
            price,
            &Usage {
                cached_input_tokens: 0,
                cache_write_input_tokens: 0,
                ..all.usage
            },
        );
        let trials = sums.len().max(1) as u64;
        println!(
            "{:<30} {:>6} {:>9} {:>12} {:>7.1}% {:>12.2} {:>12.2} {:>6.1}%   ({:.0} s; {} written to the cache)",
            format!("{provider}:{model}"),
            sums.len(),
            all.calls,
            all.usage.input_tokens / trials,
            100.0 * all.usage.cached_input_tokens as f64 / all.usage.input_tokens.max(1) as f64,
            cached_usd,
            plain_usd,
            100.0 * (1.0 - cached_usd / plain_usd.max(1e-12)),
            t0.elapsed().as_secs_f64(),
            all.usage.cache_write_input_tokens
        );
    }
}
