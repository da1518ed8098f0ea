//! Priced dry runs (`bumble eval … --dry-run`, `bumble run … --dry-run`): the plan runs in
//! the simulator with the privileged oracle acting, and every question it is asked is
//! rendered exactly as for the model under test (prompts, images at their sent size,
//! schema), counted ([`bumble_vlm::estimate`]) and priced at `vlm.prices` — with and
//! without the provider's prompt cache, and for a dataset through the batch API — and sent
//! nowhere: no provider is ever built.
//!
//! What it assumes, and says: the questions are the oracle's (a model that errs takes more
//! steps, so this is a lower bound on the questions); an answer is its fields as the oracle
//! gives them plus [`REASONING_TOKENS`] of reasoning where the schema asks for reasoning;
//! text is counted with `o200k_base` (exact for OpenAI's current models, an estimate for
//! Claude and Gemini).

use crate::dataset::{Dataset, probe_variant};
use crate::decider::DeciderSpec;
use crate::runner::{DeciderHook, EvalPlan, HookFuture, RunOptions};
use bumble_bundle::Bundle;
use bumble_core::vlm::{Query, VlmError, VlmProvider, VlmRequest, VlmResponse};
use bumble_vlm::estimate::{Estimate, Estimator, text_tokens};
use bumble_vlm::{Cancel, VlmSpec, price_of};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// Output tokens assumed for the reasoning of one answer with chain-of-thought.
pub const REASONING_TOKENS: u64 = 150;

/// The model a dry run prices for.
#[derive(Debug, Clone, Serialize)]
pub struct Target {
    /// The spec as given.
    pub spec: String,
    /// The provider (`openai`, `anthropic`, `gemini`).
    pub provider: String,
    /// The model.
    pub model: String,
    /// Its price, when `vlm.prices` has one.
    #[serde(skip)]
    pub price: Option<bumble_bundle::model::Price>,
}

impl Target {
    /// The HTTP provider `vlm` names, priced from the bundle; an error for the oracle,
    /// `noisy:` and replay (they cost nothing).
    pub fn new(bundle: &Bundle, vlm: &str) -> Result<Target, String> {
        match DeciderSpec::parse(vlm)? {
            DeciderSpec::Provider(VlmSpec::Http {
                provider, model, ..
            }) => Ok(Target {
                spec: vlm.to_string(),
                price: price_of(&bundle.manifest.vlm.prices, &model).cloned(),
                provider,
                model,
            }),
            _ => Err(format!(
                "--dry-run prices the questions for a model with a price: `{vlm}` costs \
                 nothing; give --vlm openai:MODEL, anthropic:MODEL or gemini:MODEL"
            )),
        }
    }
}

/// One trial's (or dataset trial's) questions.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct TrialTokens {
    /// Questions asked.
    pub questions: u64,
    /// Input tokens.
    pub input_tokens: u64,
    /// Output tokens (estimated).
    pub output_tokens: u64,
    /// The longest static prefix of its requests (the part a prompt cache can hold).
    pub max_static_prefix_tokens: u64,
}

/// The questions of one kind (stage 1, or stage 2 of one generator).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct KindTokens {
    /// Questions asked.
    pub questions: u64,
    /// Input tokens.
    pub input_tokens: u64,
    /// Of those, read from the prompt cache.
    pub cached_input_tokens: u64,
    /// The shortest and the longest static prefix (what a prompt cache can hold).
    pub static_prefix_tokens: (u64, u64),
}

/// A priced plan.
#[derive(Debug, Clone, Serialize)]
pub struct DryRun {
    /// The model priced for.
    pub target: Target,
    /// What was planned (`suite smoke`, `dataset out/ds`, `trial b1_diet_soda`).
    pub plan: String,
    /// Whether the batch price applies (a dataset: the questions do not depend on the
    /// answers).
    pub batchable: bool,
    /// Per trial (and variant), sorted.
    pub trials: BTreeMap<String, TrialTokens>,
    /// Per kind of question (`stage 1`, `stage 2 landmarks`, …).
    pub kinds: BTreeMap<String, KindTokens>,
    /// The sums and costs.
    pub total: Estimate,
    /// What the figures assume.
    pub assumptions: Vec<String>,
}

struct Shared {
    estimator: Estimator,
    trials: BTreeMap<String, TrialTokens>,
    kinds: BTreeMap<String, KindTokens>,
}

fn kind_of(request: &VlmRequest) -> String {
    match &request.query {
        Query::SkillSelection { .. } => "stage 1 (skill)".into(),
        Query::Parameter { generator, .. } => format!("stage 2 ({generator})"),
        Query::Lesson => "lesson".into(),
        Query::Other => "other".into(),
    }
}

/// The oracle acting (or nobody, for a dataset probe), every question priced.
struct Pricer {
    trial: String,
    acting: Option<Arc<dyn VlmProvider>>,
    shared: Arc<Mutex<Shared>>,
}

/// The tokens of the answer `r` to `request`: its fields without the reasoning, plus
/// [`REASONING_TOKENS`] where the schema asks for reasoning.
fn output_tokens(request: &VlmRequest, r: Option<&VlmResponse>) -> u64 {
    let asks_reasoning = request.schema["properties"].get("reasoning").is_some();
    let fields = r
        .and_then(|r| r.json.clone())
        .map(|mut j| {
            if let Some(m) = j.as_object_mut() {
                m.remove("reasoning");
            }
            text_tokens(&j.to_string())
        })
        .unwrap_or(20);
    fields + if asks_reasoning { REASONING_TOKENS } else { 0 }
}

#[async_trait::async_trait]
impl VlmProvider for Pricer {
    fn label(&self) -> String {
        "oracle (privileged; dry run: nothing is sent)".into()
    }
    fn privileged(&self) -> bool {
        true
    }
    async fn complete(&self, request: &VlmRequest) -> Result<VlmResponse, VlmError> {
        let answer = match &self.acting {
            Some(a) => Some(a.complete(request).await?),
            None => None,
        };
        let out = output_tokens(request, answer.as_ref());
        {
            let mut s = self
                .shared
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            let cached_before = s.estimator.estimate.cached_input_tokens;
            let t = s.estimator.add(request, out);
            let cached = s.estimator.estimate.cached_input_tokens - cached_before;
            let k = s.kinds.entry(kind_of(request)).or_default();
            k.static_prefix_tokens = if k.questions == 0 {
                (t.static_prefix, t.static_prefix)
            } else {
                (
                    k.static_prefix_tokens.0.min(t.static_prefix),
                    k.static_prefix_tokens.1.max(t.static_prefix),
                )
            };
            k.questions += 1;
            k.input_tokens += t.input;
            k.cached_input_tokens += cached;
            let e = s.trials.entry(self.trial.clone()).or_default();
            e.questions += 1;
            e.input_tokens += t.input;
            e.output_tokens += out;
            e.max_static_prefix_tokens = e.max_static_prefix_tokens.max(t.static_prefix);
        }
        answer.ok_or_else(|| VlmError::Config("dry run: the question was priced, not asked".into()))
    }
}

fn shared(bundle: &Bundle, target: &Target) -> Arc<Mutex<Shared>> {
    Arc::new(Mutex::new(Shared {
        estimator: Estimator::new(
            &target.provider,
            &target.model,
            target.price.clone(),
            &bundle.manifest.vlm.image_detail,
        ),
        trials: BTreeMap::new(),
        kinds: BTreeMap::new(),
    }))
}

fn assumptions(target: &Target, batchable: bool) -> Vec<String> {
    let mut a = vec![
        "the questions are the privileged oracle's: a model that errs takes more steps and asks more".to_string(),
        format!("an answer is its fields plus {REASONING_TOKENS} tokens of reasoning where the prompt asks for reasoning"),
        "caches stay warm for the whole run (each hit renews them)".to_string(),
    ];
    if target.provider != "openai" {
        a.push(format!(
            "text is counted with OpenAI's o200k_base tokenizer: {}'s own tokenizer is not public, so its counts differ somewhat",
            target.provider
        ));
    }
    if !batchable {
        a.push("trials depend on the model's answers: no batch price".into());
    }
    if target.price.is_none() {
        a.push(format!(
            "vlm.prices has no price for `{}`: the cost is unknown",
            target.model
        ));
    }
    a
}

fn report(sh: &Arc<Mutex<Shared>>, target: Target, plan: String, batchable: bool) -> DryRun {
    let s = sh.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    let mut total = s.estimator.estimate.clone();
    if !batchable {
        total.cost_batch_usd = None;
        total.cost_batch_cached_usd = None;
    }
    DryRun {
        assumptions: assumptions(&target, batchable),
        target,
        plan,
        batchable,
        trials: s.trials.clone(),
        kinds: s.kinds.clone(),
        total,
    }
}

fn scratch() -> PathBuf {
    std::env::temp_dir().join(format!(
        "bumble-dry-run-{}-{}",
        std::process::id(),
        rand::random::<u32>()
    ))
}

/// Prices an evaluation plan: its trials run with the oracle (in a scratch folder, removed
/// after), every question priced for `plan.vlm`.
pub fn suite(bundle: &Bundle, plan: &EvalPlan, cancel: &Cancel) -> Result<DryRun, String> {
    let target = Target::new(bundle, &plan.vlm)?;
    let sh = shared(bundle, &target);
    let sh2 = sh.clone();
    let hook: DeciderHook = Arc::new(move |trial, oracle, _handle| -> HookFuture {
        let p: Arc<dyn VlmProvider> = Arc::new(Pricer {
            trial: trial.id.clone(),
            acting: Some(Arc::new(oracle)),
            shared: sh2.clone(),
        });
        Box::pin(async move { Ok(p) })
    });
    let dir = scratch();
    let opts = RunOptions {
        decider: Some(hook),
        cancel: cancel.clone(),
        write_outputs: false,
        ..RunOptions::default()
    };
    let result = crate::runner::run(bundle, plan, &dir, &opts);
    let _ = std::fs::remove_dir_all(&dir);
    result.map_err(|e| e.to_string())?;
    Ok(report(
        &sh,
        target,
        format!("suite {} ({} trials)", plan.suite, plan.trials.len()),
        false,
    ))
}

/// Prices a dataset evaluation: each dataset trial runs with the oracle acting and every
/// item's question, as each variant renders it, priced for `vlm` (batchable).
pub fn dataset(
    bundle: &Bundle,
    ds_dir: &Path,
    vlm: &str,
    variants: &[String],
) -> Result<DryRun, String> {
    let target = Target::new(bundle, vlm)?;
    let ds = Dataset::read(ds_dir)?;
    let spec = DeciderSpec::parse(vlm)?;
    let sh = shared(bundle, &target);
    let dir = scratch();
    let rt = crate::dataset::runtime()?;
    for v in variants {
        let sh2 = sh.clone();
        let variant = v.clone();
        let hook: DeciderHook = Arc::new(move |trial, _oracle, _handle| -> HookFuture {
            let p: Arc<dyn VlmProvider> = Arc::new(Pricer {
                trial: format!("{} ({variant})", trial.id),
                acting: None,
                shared: sh2.clone(),
            });
            Box::pin(async move { Ok(p) })
        });
        let r = rt.block_on(probe_variant(
            bundle,
            &ds,
            &spec,
            v,
            &dir,
            Some(&hook),
            None,
            &mut |_| {},
        ));
        if let Err(e) = r {
            let _ = std::fs::remove_dir_all(&dir);
            return Err(e);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(report(
        &sh,
        target,
        format!(
            "dataset {} ({} items × {} variant(s))",
            ds_dir.display(),
            ds.items.len(),
            variants.len()
        ),
        true,
    ))
}

/// The oracle of one trial wrapped to price its questions for `target` (`bumble run
/// --dry-run`); [`finish`] turns what it saw into the report.
pub fn trial_pricer(
    bundle: &Bundle,
    target: &Target,
    trial: &str,
    oracle: Arc<dyn VlmProvider>,
) -> (Arc<dyn VlmProvider>, PricedTrial) {
    let sh = shared(bundle, target);
    let p = Arc::new(Pricer {
        trial: trial.to_string(),
        acting: Some(oracle),
        shared: sh.clone(),
    });
    (
        p,
        PricedTrial {
            shared: sh,
            target: target.clone(),
            trial: trial.to_string(),
        },
    )
}

/// What [`trial_pricer`]'s decider priced.
pub struct PricedTrial {
    shared: Arc<Mutex<Shared>>,
    target: Target,
    trial: String,
}

/// The report of a priced trial.
pub fn finish(p: PricedTrial) -> DryRun {
    report(&p.shared, p.target, format!("trial {}", p.trial), false)
}

fn usd(x: Option<f64>) -> String {
    x.map_or_else(|| "unknown (no price)".into(), |v| format!("{v:.4} USD"))
}

fn k(n: u64) -> String {
    if n >= 10_000 {
        format!("{:.1}k", n as f64 / 1000.0)
    } else {
        n.to_string()
    }
}

/// The report as text for the terminal.
pub fn text(d: &DryRun) -> String {
    use std::fmt::Write as _;
    let mut o = String::new();
    let price = d.target.price.as_ref().map_or_else(
        || "no price in vlm.prices".to_string(),
        |p| {
            format!(
                "{} / {} / {} USD per M in / cached in / out{}",
                p.input_per_mtok_usd,
                p.cached_input_per_mtok_usd
                    .map_or_else(|| "–".to_string(), |c| c.to_string()),
                p.output_per_mtok_usd,
                p.as_of
                    .as_ref()
                    .map(|a| format!(", as of {a}"))
                    .unwrap_or_default()
            )
        },
    );
    let _ = writeln!(
        o,
        "dry run: {} priced for {} ({price}); nothing was sent",
        d.plan, d.target.spec
    );
    let _ = writeln!(
        o,
        "{:<48} {:>9} {:>10} {:>10} {:>14}",
        "trial", "questions", "tokens in", "tokens out", "static prefix"
    );
    for (id, t) in &d.trials {
        let _ = writeln!(
            o,
            "{id:<48} {:>9} {:>10} {:>10} {:>14}",
            t.questions,
            k(t.input_tokens),
            k(t.output_tokens),
            t.max_static_prefix_tokens
        );
    }
    let _ = writeln!(
        o,
        "{:<48} {:>9} {:>10} {:>10} {:>14}",
        "kind of question", "questions", "tokens in", "cached", "static prefix"
    );
    for (kind, t) in &d.kinds {
        let (lo, hi) = t.static_prefix_tokens;
        let _ = writeln!(
            o,
            "{kind:<48} {:>9} {:>10} {:>10} {:>14}",
            t.questions,
            k(t.input_tokens),
            k(t.cached_input_tokens),
            if lo == hi {
                lo.to_string()
            } else {
                format!("{lo}-{hi}")
            }
        );
    }
    let e = &d.total;
    let _ = writeln!(
        o,
        "total: {} questions, {} tokens in ({} of them images; {} read from the prompt cache, {} written to it), {} out",
        e.questions,
        k(e.input_tokens),
        k(e.image_tokens),
        k(e.cached_input_tokens),
        k(e.cache_write_input_tokens),
        k(e.output_tokens)
    );
    let _ = writeln!(
        o,
        "cost: {} without the prompt cache, {} with it",
        usd(e.cost_usd),
        usd(e.cost_cached_usd)
    );
    if d.batchable {
        let _ = writeln!(
            o,
            "      {} through the batch API, {} batch with the cache (--batch)",
            usd(e.cost_batch_usd),
            usd(e.cost_batch_cached_usd)
        );
    }
    for a in &d.assumptions {
        let _ = writeln!(o, "assumes: {a}");
    }
    o
}
