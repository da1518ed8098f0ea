//! Accounting for one run: calls, tokens, retries, latency and cost per model, printed at the
//! end of `bumble run` and written to the report.

use bumble_bundle::model::Price;
use bumble_core::vlm::VlmResponse;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt;
use std::sync::Mutex;

#[derive(Debug, Default)]
struct Entries {
    calls: u64,
    failed_calls: u64,
    input_tokens: u64,
    cached_input_tokens: u64,
    output_tokens: u64,
    retries: u64,
    latencies_ms: Vec<u64>,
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
    /// Calls answered (billed failures included).
    pub calls: u64,
    /// Of those, calls the provider billed that gave no usable answer (cut off at
    /// max_tokens, refused, withheld by a safety filter).
    pub failed_calls: u64,
    /// Prompt tokens.
    pub input_tokens: u64,
    /// Of the prompt tokens, those served from the provider's prompt cache.
    pub cached_input_tokens: u64,
    /// Completion tokens.
    pub output_tokens: u64,
    /// Retries needed.
    pub retries: u64,
    /// Median latency (nearest rank).
    pub p50_latency_ms: u64,
    /// Slowest call.
    pub max_latency_ms: u64,
    /// Cost in USD; `None` when `vlm.prices` has no price for the model.
    pub cost_usd: Option<f64>,
}

/// The summary of a run, one row per model (sorted by model).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LedgerSummary {
    /// Per-model rows.
    pub models: Vec<ModelSummary>,
    /// Calls in all.
    pub total_calls: u64,
    /// Cost of the priced models.
    pub total_cost_usd: f64,
    /// True when some model had no price (the total then leaves it out).
    pub unpriced: bool,
}

impl Ledger {
    /// A ledger with the price table of `vlm.prices`.
    pub fn new(prices: BTreeMap<String, Price>) -> Self {
        Self {
            prices,
            models: Mutex::new(BTreeMap::new()),
        }
    }

    /// Records one answered call.
    pub fn record(&self, response: &VlmResponse) {
        let Ok(mut models) = self.models.lock() else {
            return;
        };
        let e = models.entry(response.model.clone()).or_default();
        e.calls += 1;
        e.input_tokens += response.usage.input_tokens;
        e.cached_input_tokens += response.usage.cached_input_tokens;
        e.output_tokens += response.usage.output_tokens;
        e.retries += u64::from(response.retries);
        e.latencies_ms.push(response.latency_ms);
    }

    /// Records a call the provider billed but that gave no usable answer
    /// (`VlmError::BadResponse` with usage); calls without tokens are not counted.
    pub fn record_failure(&self, model: &str, usage: &bumble_core::vlm::Usage) {
        if usage.input_tokens == 0 && usage.output_tokens == 0 {
            return;
        }
        let Ok(mut models) = self.models.lock() else {
            return;
        };
        let e = models.entry(model.to_string()).or_default();
        e.calls += 1;
        e.failed_calls += 1;
        e.input_tokens += usage.input_tokens;
        e.cached_input_tokens += usage.cached_input_tokens;
        e.output_tokens += usage.output_tokens;
    }

    /// The price of a model: exact name, else the longest price key the name starts with
    /// (`gpt-4o` prices `gpt-4o-2024-08-06`).
    fn price(&self, model: &str) -> Option<&Price> {
        self.prices.get(model).or_else(|| {
            self.prices
                .iter()
                .filter(|(k, _)| model.starts_with(k.as_str()))
                .max_by_key(|(k, _)| k.len())
                .map(|(_, p)| p)
        })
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
                    let cost = self.price(model).map(|p| {
                        let cached = e.cached_input_tokens.min(e.input_tokens);
                        let cached_price =
                            p.cached_input_per_mtok_usd.unwrap_or(p.input_per_mtok_usd);
                        non_negative_zero(
                            ((e.input_tokens - cached) as f64 * p.input_per_mtok_usd
                                + cached as f64 * cached_price
                                + e.output_tokens as f64 * p.output_per_mtok_usd)
                                / 1_000_000.0,
                        )
                    });
                    ModelSummary {
                        model: model.clone(),
                        calls: e.calls,
                        failed_calls: e.failed_calls,
                        input_tokens: e.input_tokens,
                        cached_input_tokens: e.cached_input_tokens,
                        output_tokens: e.output_tokens,
                        retries: e.retries,
                        p50_latency_ms: p50,
                        max_latency_ms: lat.last().copied().unwrap_or(0),
                        cost_usd: cost,
                    }
                })
                .collect::<Vec<_>>()
        });
        let models = models.unwrap_or_default();
        LedgerSummary {
            total_calls: models.iter().map(|m| m.calls).sum(),
            total_cost_usd: non_negative_zero(models.iter().filter_map(|m| m.cost_usd).sum()),
            unpriced: models.iter().any(|m| m.cost_usd.is_none()),
            models,
        }
    }
}

/// `-0.0` (and rounding noise around zero) as `0.0`, so no cost ever prints as `-0.0000`.
fn non_negative_zero(x: f64) -> f64 {
    if x.abs() < 5e-9 { 0.0 } else { x }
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
                [
                    m.model.clone(),
                    if m.failed_calls > 0 {
                        format!("{} ({} failed)", m.calls, m.failed_calls)
                    } else {
                        m.calls.to_string()
                    },
                    if m.cached_input_tokens > 0 {
                        format!("{} ({} cached)", m.input_tokens, m.cached_input_tokens)
                    } else {
                        m.input_tokens.to_string()
                    },
                    m.output_tokens.to_string(),
                    m.retries.to_string(),
                    m.p50_latency_ms.to_string(),
                    m.max_latency_ms.to_string(),
                    m.cost_usd
                        .map_or_else(|| "no price".into(), |c| format!("{c:.4}")),
                ]
            })
            .collect();
        let total_cost = if self.unpriced && self.total_cost_usd == 0.0 {
            "no price".to_string()
        } else if self.unpriced {
            format!("{:.4} + unpriced", self.total_cost_usd)
        } else {
            format!("{:.4}", self.total_cost_usd)
        };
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
            total_cost,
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

#[cfg(test)]
mod tests {
    use super::*;
    use bumble_core::vlm::Usage;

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
        }
    }

    #[test]
    fn sums_prices_and_prints_a_table() {
        let mut prices = BTreeMap::new();
        prices.insert(
            "gpt-4o".to_string(),
            Price {
                input_per_mtok_usd: 2.5,
                output_per_mtok_usd: 10.0,
                cached_input_per_mtok_usd: None,
            },
        );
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
        let table = s.to_string();
        assert!(table.contains("no price"), "{table}");
        assert!(table.contains("3.5000 + unpriced"), "{table}");
        assert!(
            table.lines().next().is_some_and(|l| l.starts_with("model")),
            "{table}"
        );
        let json = serde_json::to_value(&s).expect("serialise");
        assert_eq!(json["models"][0]["cost_usd"], 3.5);
    }

    #[test]
    fn cached_tokens_at_the_cached_price_and_billed_failures_counted() {
        let mut prices = BTreeMap::new();
        prices.insert(
            "m".to_string(),
            Price {
                input_per_mtok_usd: 2.0,
                output_per_mtok_usd: 10.0,
                cached_input_per_mtok_usd: Some(0.5),
            },
        );
        let ledger = Ledger::new(prices);
        let mut r = response("m", 1_000_000, 0, 10, 0);
        r.usage.cached_input_tokens = 500_000;
        ledger.record(&r);
        ledger.record_failure(
            "m",
            &Usage {
                input_tokens: 0,
                output_tokens: 100_000,
                cached_input_tokens: 0,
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
    fn no_negative_zero_cost() {
        let mut prices = BTreeMap::new();
        prices.insert(
            "m".to_string(),
            Price {
                input_per_mtok_usd: -0.0,
                output_per_mtok_usd: -0.0,
                cached_input_per_mtok_usd: None,
            },
        );
        let ledger = Ledger::new(prices);
        ledger.record(&response("m", 10, 10, 1, 0));
        let table = ledger.summary().to_string();
        assert!(!table.contains("-0.0"), "{table}");
    }
}
