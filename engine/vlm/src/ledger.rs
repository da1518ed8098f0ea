//! Accounting for one run: every response a provider billed — the answers used, the ones
//! retried, cut off or refused — counted per model with its tokens (cache reads and writes,
//! batch or not), retries, latency and cost. A cost is only ever a number when it is known:
//! a response without usage, or tokens of a model without a price, make it unknown (`None`,
//! shown as such, and `unpriced`), never zero. Printed at the end of `bumble run` and
//! written to the journal and the report.

use bumble_bundle::model::Price;
use bumble_core::vlm::{Usage, VlmError, VlmProvider, VlmRequest, VlmResponse};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt;
use std::sync::Mutex;

/// Token sums of one billing tier (synchronous or batch).
#[derive(Debug, Default, Clone, Copy)]
struct Tokens {
    input: u64,
    cached: u64,
    cache_write: u64,
    output: u64,
}

impl Tokens {
    fn add(&mut self, u: &Usage) {
        self.input += u.input_tokens;
        self.cached += u.cached_input_tokens;
        self.cache_write += u.cache_write_input_tokens;
        self.output += u.output_tokens;
    }

    fn is_zero(&self) -> bool {
        self.input == 0 && self.output == 0
    }
}

#[derive(Debug, Default)]
struct Entries {
    calls: u64,
    failed_calls: u64,
    unknown_calls: u64,
    batch_calls: u64,
    sync: Tokens,
    batch: Tokens,
    retries: u64,
    latencies_ms: Vec<u64>,
}

impl Entries {
    fn bill(&mut self, usage: &Usage, failed: bool) {
        self.calls += 1;
        self.failed_calls += u64::from(failed);
        self.unknown_calls += u64::from(usage.unknown);
        if usage.batch {
            self.batch_calls += 1;
            self.batch.add(usage);
        } else {
            self.sync.add(usage);
        }
    }
}

/// Collects the responses of a run (thread-safe; share it behind an `Arc`).
#[derive(Debug)]
pub struct Ledger {
    prices: BTreeMap<String, Price>,
    models: Mutex<BTreeMap<String, Entries>>,
}

/// Totals of one model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModelSummary {
    /// The model as the responses named it.
    pub model: String,
    /// Billed responses (answers used, retried, cut off, refused).
    pub calls: u64,
    /// Of those, responses that gave no answer bumble used (retried, cut off at
    /// max_tokens, refused, withheld by a safety filter).
    pub failed_calls: u64,
    /// Of those, responses that reported no usage: their tokens, and so the cost, are unknown.
    pub unknown_usage_calls: u64,
    /// Of those, responses billed through a batch API.
    pub batch_calls: u64,
    /// Prompt tokens (cache reads and writes included).
    pub input_tokens: u64,
    /// Of the prompt tokens, those served from the provider's prompt cache.
    pub cached_input_tokens: u64,
    /// Of the prompt tokens, those written to the provider's prompt cache.
    pub cache_write_input_tokens: u64,
    /// Completion tokens.
    pub output_tokens: u64,
    /// Retries needed.
    pub retries: u64,
    /// Median latency (nearest rank).
    pub p50_latency_ms: u64,
    /// Slowest call.
    pub max_latency_ms: u64,
    /// Cost in USD; `None` when it is unknown: `vlm.prices` has no price for a model that
    /// billed tokens, or a response reported no usage.
    pub cost_usd: Option<f64>,
}

/// The summary of a run, one row per model (sorted by model).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LedgerSummary {
    /// Per-model rows.
    pub models: Vec<ModelSummary>,
    /// Billed responses in all.
    pub total_calls: u64,
    /// The cost of everything; `None` when some of it is unknown (then see
    /// `priced_cost_usd` and `unpriced`).
    pub total_cost_usd: Option<f64>,
    /// The cost of the rows whose cost is known (a lower bound when `unpriced`).
    pub priced_cost_usd: f64,
    /// True when some cost is unknown (a model without a price, usage not reported).
    pub unpriced: bool,
}

/// The price `prices` gives `model`: its exact name, else the longest key the name starts
/// with (`gpt-4o` prices `gpt-4o-2024-08-06`).
pub fn price_of<'a>(prices: &'a BTreeMap<String, Price>, model: &str) -> Option<&'a Price> {
    prices.get(model).or_else(|| {
        prices
            .iter()
            .filter(|(k, _)| model.starts_with(k.as_str()))
            .max_by_key(|(k, _)| k.len())
            .map(|(_, p)| p)
    })
}

/// What `usage` costs at `price` in USD: uncached input, cache reads and cache writes at
/// their own prices, output at the output price, all times the batch fraction for a batch
/// call.
pub fn cost_usd(price: &Price, usage: &Usage) -> f64 {
    let mut t = Tokens::default();
    t.add(usage);
    tier_cost(price, &t, usage.batch)
}

fn tier_cost(p: &Price, t: &Tokens, batch: bool) -> f64 {
    let cached = t.cached.min(t.input);
    let write = t.cache_write.min(t.input - cached);
    let fresh = t.input - cached - write;
    let usd = (fresh as f64 * p.input_per_mtok_usd
        + cached as f64 * p.cached_input_per_mtok_usd.unwrap_or(p.input_per_mtok_usd)
        + write as f64 * p.cache_write_per_mtok_usd.unwrap_or(p.input_per_mtok_usd)
        + t.output as f64 * p.output_per_mtok_usd)
        / 1_000_000.0;
    let fraction = if batch {
        p.batch_fraction.unwrap_or(0.5)
    } else {
        1.0
    };
    non_negative_zero(usd * fraction)
}

impl Ledger {
    /// A ledger with the price table of `vlm.prices`.
    pub fn new(prices: BTreeMap<String, Price>) -> Self {
        Self {
            prices,
            models: Mutex::new(BTreeMap::new()),
        }
    }

    fn with_model(&self, model: &str, f: impl FnOnce(&mut Entries)) {
        if let Ok(mut models) = self.models.lock() {
            f(models.entry(model.to_string()).or_default());
        }
    }

    /// Records one answered call, and the billed responses it retried before the answer.
    pub fn record(&self, response: &VlmResponse) {
        self.with_model(&response.model, |e| {
            e.bill(&response.usage, false);
            e.retries += u64::from(response.retries);
            e.latencies_ms.push(response.latency_ms);
        });
        for d in &response.discarded {
            self.with_model(&d.model, |e| e.bill(&d.usage, true));
        }
    }

    /// Records a call the provider billed but that gave no usable answer (cut off, refused);
    /// calls without usage worth counting are not counted.
    pub fn record_failure(&self, model: &str, usage: &Usage) {
        if usage.billed() {
            self.with_model(model, |e| e.bill(usage, true));
        }
    }

    /// Records what a failed call billed: the unusable answer of a
    /// [`VlmError::BadResponse`] and the retried responses of any error.
    pub fn record_error(&self, error: &VlmError) {
        match error {
            VlmError::BadResponse {
                model,
                usage,
                discarded,
                ..
            } => {
                self.record_failure(model, usage);
                for d in discarded.iter() {
                    self.record_failure(&d.model, &d.usage);
                }
            }
            VlmError::Exhausted { discarded, .. } => {
                for d in discarded.iter() {
                    self.record_failure(&d.model, &d.usage);
                }
            }
            _ => {}
        }
    }

    /// The price of a model (see [`price_of`]).
    pub fn price(&self, model: &str) -> Option<&Price> {
        price_of(&self.prices, model)
    }

    /// Totals so far.
    pub fn summary(&self) -> LedgerSummary {
        let models = self.models.lock().map(|m| {
            m.iter()
                .map(|(model, e)| {
                    let mut lat = e.latencies_ms.clone();
                    lat.sort_unstable();
                    let p50 = if lat.is_empty() {
                        0
                    } else {
                        lat[(lat.len() - 1) / 2]
                    };
                    // Known zero tokens cost nothing whatever the price; unknown usage is
                    // unknown cost.
                    let cost = if e.unknown_calls > 0 {
                        None
                    } else if e.sync.is_zero() && e.batch.is_zero() {
                        Some(0.0)
                    } else {
                        self.price(model).map(|p| {
                            non_negative_zero(
                                tier_cost(p, &e.sync, false) + tier_cost(p, &e.batch, true),
                            )
                        })
                    };
                    ModelSummary {
                        model: model.clone(),
                        calls: e.calls,
                        failed_calls: e.failed_calls,
                        unknown_usage_calls: e.unknown_calls,
                        batch_calls: e.batch_calls,
                        input_tokens: e.sync.input + e.batch.input,
                        cached_input_tokens: e.sync.cached + e.batch.cached,
                        cache_write_input_tokens: e.sync.cache_write + e.batch.cache_write,
                        output_tokens: e.sync.output + e.batch.output,
                        retries: e.retries,
                        p50_latency_ms: p50,
                        max_latency_ms: lat.last().copied().unwrap_or(0),
                        cost_usd: cost,
                    }
                })
                .collect::<Vec<_>>()
        });
        let models = models.unwrap_or_default();
        let unpriced = models.iter().any(|m| m.cost_usd.is_none());
        let priced = non_negative_zero(models.iter().filter_map(|m| m.cost_usd).sum());
        LedgerSummary {
            total_calls: models.iter().map(|m| m.calls).sum(),
            total_cost_usd: (!unpriced).then_some(priced),
            priced_cost_usd: priced,
            unpriced,
            models,
        }
    }
}

/// `-0.0` (and rounding noise around zero) as `0.0`, so no cost ever prints as `-0.0000`.
fn non_negative_zero(x: f64) -> f64 {
    if x.abs() < 5e-9 { 0.0 } else { x }
}

impl ModelSummary {
    /// The cost cell: the amount, or why it is unknown.
    fn cost_text(&self) -> String {
        match self.cost_usd {
            Some(c) => format!("{c:.4}"),
            None if self.unknown_usage_calls > 0 => "unknown (no usage reported)".into(),
            None => "unknown (no price)".into(),
        }
    }
}

impl LedgerSummary {
    /// The total as text: the amount, or what is known of it.
    pub fn total_text(&self) -> String {
        match self.total_cost_usd {
            Some(c) => format!("{c:.4}"),
            None if self.priced_cost_usd > 0.0 => {
                format!("at least {:.4} + unknown", self.priced_cost_usd)
            }
            None => "unknown".into(),
        }
    }
}

impl fmt::Display for LedgerSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let header = [
            "model",
            "calls",
            "tokens in",
            "tokens out",
            "retries",
            "p50 ms",
            "max ms",
            "cost USD",
        ];
        let mut rows: Vec<[String; 8]> = self
            .models
            .iter()
            .map(|m| {
                let mut calls = m.calls.to_string();
                let mut notes = Vec::new();
                if m.failed_calls > 0 {
                    notes.push(format!("{} failed", m.failed_calls));
                }
                if m.batch_calls > 0 {
                    notes.push(format!("{} batch", m.batch_calls));
                }
                if !notes.is_empty() {
                    calls = format!("{calls} ({})", notes.join(", "));
                }
                let mut cache = Vec::new();
                if m.cached_input_tokens > 0 {
                    cache.push(format!("{} cached", m.cached_input_tokens));
                }
                if m.cache_write_input_tokens > 0 {
                    cache.push(format!("{} cache write", m.cache_write_input_tokens));
                }
                let input = if m.unknown_usage_calls > 0 {
                    format!("{} + unknown", m.input_tokens)
                } else if cache.is_empty() {
                    m.input_tokens.to_string()
                } else {
                    format!("{} ({})", m.input_tokens, cache.join(", "))
                };
                [
                    m.model.clone(),
                    calls,
                    input,
                    m.output_tokens.to_string(),
                    m.retries.to_string(),
                    m.p50_latency_ms.to_string(),
                    m.max_latency_ms.to_string(),
                    m.cost_text(),
                ]
            })
            .collect();
        rows.push([
            "total".into(),
            self.total_calls.to_string(),
            self.models
                .iter()
                .map(|m| m.input_tokens)
                .sum::<u64>()
                .to_string(),
            self.models
                .iter()
                .map(|m| m.output_tokens)
                .sum::<u64>()
                .to_string(),
            self.models
                .iter()
                .map(|m| m.retries)
                .sum::<u64>()
                .to_string(),
            String::new(),
            String::new(),
            self.total_text(),
        ]);
        let mut widths = header.map(str::len);
        for row in &rows {
            for (w, cell) in widths.iter_mut().zip(row) {
                *w = (*w).max(cell.chars().count());
            }
        }
        let line = |f: &mut fmt::Formatter<'_>, cells: &[String]| -> fmt::Result {
            for (i, (cell, w)) in cells.iter().zip(widths).enumerate() {
                let sep = if i + 1 == cells.len() { "" } else { "  " };
                if i == 0 {
                    write!(f, "{cell:<w$}{sep}")?;
                } else {
                    write!(f, "{cell:>w$}{sep}")?;
                }
            }
            writeln!(f)
        };
        line(f, &header.map(String::from))?;
        for row in &rows {
            line(f, row)?;
        }
        Ok(())
    }
}

/// A provider whose every answer, and whatever a failed call billed, goes to a ledger.
pub struct Metered {
    /// The provider asked.
    pub inner: std::sync::Arc<dyn VlmProvider>,
    /// Where its calls are counted.
    pub ledger: std::sync::Arc<Ledger>,
}

#[async_trait::async_trait]
impl VlmProvider for Metered {
    fn label(&self) -> String {
        self.inner.label()
    }
    fn privileged(&self) -> bool {
        self.inner.privileged()
    }
    async fn complete(&self, request: &VlmRequest) -> Result<VlmResponse, VlmError> {
        let r = self.inner.complete(request).await;
        match &r {
            Ok(response) => self.ledger.record(response),
            Err(e) => self.ledger.record_error(e),
        }
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bumble_core::vlm::Billed;

    fn response(
        model: &str,
        input: u64,
        output: u64,
        latency_ms: u64,
        retries: u32,
    ) -> VlmResponse {
        VlmResponse {
            text: String::new(),
            json: None,
            model: model.into(),
            usage: Usage {
                input_tokens: input,
                output_tokens: output,
                ..Usage::default()
            },
            latency_ms,
            retries,
            meta: Default::default(),
            discarded: Vec::new(),
        }
    }

    fn price(input: f64, output: f64) -> Price {
        Price {
            input_per_mtok_usd: input,
            output_per_mtok_usd: output,
            cached_input_per_mtok_usd: None,
            cache_write_per_mtok_usd: None,
            batch_fraction: None,
            as_of: None,
        }
    }

    #[test]
    fn sums_prices_and_prints_a_table() {
        let prices = BTreeMap::from([("gpt-4o".to_string(), price(2.5, 10.0))]);
        let ledger = Ledger::new(prices);
        ledger.record(&response("gpt-4o-2024-08-06", 1_000_000, 100_000, 300, 0));
        ledger.record(&response("gpt-4o-2024-08-06", 0, 0, 100, 2));
        ledger.record(&response("gpt-4o-2024-08-06", 0, 0, 900, 0));
        ledger.record(&response("qwen2-vl", 10, 5, 50, 1));
        let s = ledger.summary();
        assert_eq!(s.total_calls, 4);
        let gpt = &s.models[0];
        assert_eq!(
            (
                gpt.calls,
                gpt.retries,
                gpt.p50_latency_ms,
                gpt.max_latency_ms
            ),
            (3, 2, 300, 900)
        );
        assert_eq!(gpt.cost_usd, Some(3.5));
        assert_eq!(s.models[1].cost_usd, None);
        assert!(s.unpriced);
        assert_eq!((s.total_cost_usd, s.priced_cost_usd), (None, 3.5));
        let table = s.to_string();
        assert!(table.contains("unknown (no price)"), "{table}");
        assert!(table.contains("at least 3.5000 + unknown"), "{table}");
        assert!(
            table.lines().next().is_some_and(|l| l.starts_with("model")),
            "{table}"
        );
        let json = serde_json::to_value(&s).expect("serialise");
        assert_eq!(json["models"][0]["cost_usd"], 3.5);
        assert_eq!(json["total_cost_usd"], serde_json::Value::Null);
    }

    #[test]
    fn cached_tokens_at_the_cached_price_and_billed_failures_counted() {
        let mut p = price(2.0, 10.0);
        p.cached_input_per_mtok_usd = Some(0.5);
        let ledger = Ledger::new(BTreeMap::from([("m".to_string(), p)]));
        let mut r = response("m", 1_000_000, 0, 10, 0);
        r.usage.cached_input_tokens = 500_000;
        ledger.record(&r);
        ledger.record_failure(
            "m",
            &Usage {
                output_tokens: 100_000,
                ..Usage::default()
            },
        );
        ledger.record_failure("m", &Usage::default());
        let s = ledger.summary();
        let m = &s.models[0];
        assert_eq!(
            (m.calls, m.failed_calls, m.cached_input_tokens),
            (2, 1, 500_000)
        );
        // 0.5 M at 2.0 + 0.5 M at 0.5 + 0.1 M out at 10.0
        assert_eq!(m.cost_usd, Some(1.0 + 0.25 + 1.0));
        let table = s.to_string();
        assert!(table.contains("2 (1 failed)"), "{table}");
        assert!(table.contains("(500000 cached)"), "{table}");
    }

    #[test]
    fn cache_writes_and_batch_calls_at_their_rates() {
        let mut p = price(3.0, 15.0);
        p.cached_input_per_mtok_usd = Some(0.3);
        p.cache_write_per_mtok_usd = Some(3.75);
        let ledger = Ledger::new(BTreeMap::from([("claude".to_string(), p.clone())]));
        // 1 M in: 0.2 M read, 0.3 M written, 0.5 M fresh; 0.1 M out
        let usage = Usage {
            input_tokens: 1_000_000,
            output_tokens: 100_000,
            cached_input_tokens: 200_000,
            cache_write_input_tokens: 300_000,
            ..Usage::default()
        };
        let sync = 0.5 * 3.0 + 0.2 * 0.3 + 0.3 * 3.75 + 0.1 * 15.0;
        assert!((cost_usd(&p, &usage) - sync).abs() < 1e-9);
        let mut r = response("claude", 0, 0, 1, 0);
        r.usage = usage;
        ledger.record(&r);
        r.usage.batch = true;
        ledger.record(&r);
        let s = ledger.summary();
        let m = &s.models[0];
        assert_eq!((m.calls, m.batch_calls), (2, 1));
        assert!(
            (m.cost_usd.expect("priced") - 1.5 * sync).abs() < 1e-9,
            "{m:?}"
        );
        assert!(s.to_string().contains("2 (1 batch)"), "{s}");
    }

    #[test]
    fn unknown_usage_is_unknown_cost_never_zero() {
        let ledger = Ledger::new(BTreeMap::from([("m".to_string(), price(1.0, 1.0))]));
        let mut r = response("m", 0, 0, 1, 0);
        r.usage = Usage::unknown();
        ledger.record(&r);
        let s = ledger.summary();
        assert_eq!(s.models[0].cost_usd, None);
        assert_eq!((s.total_cost_usd, s.unpriced), (None, true));
        let table = s.to_string();
        assert!(table.contains("unknown (no usage reported)"), "{table}");
        assert!(!table.contains("0.0000"), "{table}");
        // A decider that reports zero tokens (the oracle) costs a known nothing.
        let ledger = Ledger::new(BTreeMap::new());
        ledger.record(&response("oracle (privileged)", 0, 0, 1, 0));
        assert_eq!(ledger.summary().total_cost_usd, Some(0.0));
    }

    #[test]
    fn retried_and_failed_responses_are_counted() {
        let ledger = Ledger::new(BTreeMap::from([("m".to_string(), price(1.0, 1.0))]));
        let billed = |n| Billed {
            model: "m".into(),
            usage: Usage {
                input_tokens: n,
                output_tokens: 1,
                ..Usage::default()
            },
            why: "retried: tool_calls".into(),
        };
        let mut r = response("m", 100, 1, 1, 1);
        r.discarded = vec![billed(100)];
        ledger.record(&r);
        ledger.record_error(&VlmError::Exhausted {
            provider: "p".into(),
            attempts: 3,
            last: "x".into(),
            discarded: vec![billed(10), billed(10), billed(10)].into(),
        });
        let s = ledger.summary();
        assert_eq!((s.total_calls, s.models[0].failed_calls), (5, 4));
        assert_eq!(s.models[0].input_tokens, 230);
    }

    #[test]
    fn no_negative_zero_cost() {
        let ledger = Ledger::new(BTreeMap::from([("m".to_string(), price(-0.0, -0.0))]));
        ledger.record(&response("m", 10, 10, 1, 0));
        let table = ledger.summary().to_string();
        assert!(!table.contains("-0.0"), "{table}");
    }
}
