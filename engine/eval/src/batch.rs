//! The offline skill dataset through a provider's batch API, at the batch price
//! (`bumble eval --dataset DIR --batch`, `bumble memory collect --batch`).
//!
//! The dataset's questions do not depend on the probed model's answers (the oracle acts), so
//! they can all be asked at once. Three passes over the dataset's trials, all in the simulator:
//!
//! 1. **collect**: each trial runs with the oracle acting and a collector in the probed
//!    decider's place, which keeps every item's request (the exact bytes a synchronous call
//!    would POST) and sends nothing;
//! 2. **submit and wait**: the requests go up in as few batches as the provider's limits
//!    allow. Before each submission `OUT/batch.json` says one is under way; right after it,
//!    the batch id is written there (so a kill never loses a batch, and a resume never
//!    submits one twice). The batches are polled every `--batch-poll-secs` with a progress
//!    line, then every line's result is read and counted in the ledger (batch calls at the
//!    batch price);
//! 3. **grade**: the trials run again, and the probed decider answers each item with its
//!    batch result, so grading — free-text answers included, which need the question's own
//!    frame — is exactly the synchronous path's. A line that failed is asked again
//!    synchronously (full price, counted); a line of an expired batch is reported.
//!
//! `bumble eval --resume OUT` after a kill reads `OUT/batch.json` and re-attaches to the
//! batches it names; it re-collects (pass 1) only when not every line was submitted.

use crate::dataset::{
    Dataset, DatasetSummary, Probed, QKey, probe_variant, qkey, write_lessons, write_outputs,
};
use crate::decider::DeciderSpec;
use crate::runner::{DeciderHook, HookFuture};
use bumble_bundle::Bundle;
use bumble_core::vlm::{Part, VlmError, VlmProvider, VlmRequest, VlmResponse};
use bumble_vlm::batch::{BatchClient, BatchItem, BatchState, BatchStatus};
use bumble_vlm::{Cancel, Ledger, ProviderContext, VlmSpec};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The file in the output folder that holds a batch run's state.
pub const STATE_FILE: &str = "batch.json";

/// What a batch run is for.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Purpose {
    /// `bumble eval --dataset`: tables of the answers.
    Eval,
    /// `bumble memory collect`: lessons from the wrong answers.
    Collect {
        /// Lessons per skill and stage at most.
        per_skill: usize,
        /// Where the lessons go.
        memory_dir: PathBuf,
    },
}

/// A batch run, as `OUT/batch.json` keeps it (rewritten after every change).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatchRun {
    /// What the answers are for.
    pub purpose: Purpose,
    /// The bundle folder.
    pub bundle: PathBuf,
    /// The dataset folder.
    pub dataset: PathBuf,
    /// The probed decider (an HTTP provider's spec).
    pub vlm: String,
    /// The variants asked, in order (custom ids number them).
    pub variants: Vec<String>,
    /// Seconds between polls.
    pub poll_secs: u64,
    /// A submission had started and its batch id was not written yet: after a kill here a
    /// batch may exist that bumble does not know, so a resume stops and says so instead of
    /// submitting again.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub submitting: Option<Submitting>,
    /// Every line is in one of `batches`.
    #[serde(default)]
    pub submitted_all: bool,
    /// The batches submitted, in order.
    #[serde(default)]
    pub batches: Vec<Submitted>,
}

/// A submission under way.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Submitting {
    /// When it started (seconds since the Unix epoch).
    pub started_unix_secs: u64,
    /// Lines in it.
    pub lines: usize,
}

/// One submitted batch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Submitted {
    /// The provider's batch id.
    pub id: String,
    /// When it was created (seconds since the Unix epoch).
    pub submitted_unix_secs: u64,
    /// Custom id → digest of the request sent under it (a re-collected request that differs
    /// is reported: the bundle or dataset changed since the submission).
    pub lines: BTreeMap<String, String>,
    /// The latest status polled.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub status: Option<BatchStatus>,
}

impl BatchRun {
    /// Reads `DIR/batch.json` (`None` when there is none).
    pub fn read(dir: &Path) -> Result<Option<BatchRun>, String> {
        let p = dir.join(STATE_FILE);
        if !p.exists() {
            return Ok(None);
        }
        let text =
            std::fs::read_to_string(&p).map_err(|e| format!("cannot read {}: {e}", p.display()))?;
        serde_json::from_str(&text)
            .map(Some)
            .map_err(|e| format!("{}: {e}", p.display()))
    }

    /// Writes `DIR/batch.json` whole or not at all (a temporary file renamed over it, synced
    /// first: a kill leaves the old state or the new one).
    pub fn write(&self, dir: &Path) -> Result<(), String> {
        use std::io::Write as _;
        let p = dir.join(STATE_FILE);
        let tmp = dir.join(format!("{STATE_FILE}.tmp"));
        let text = serde_json::to_string_pretty(self).map_err(|e| e.to_string())? + "\n";
        let mut f = std::fs::File::create(&tmp)
            .map_err(|e| format!("cannot write {}: {e}", tmp.display()))?;
        f.write_all(text.as_bytes())
            .and_then(|()| f.sync_all())
            .map_err(|e| format!("cannot write {}: {e}", tmp.display()))?;
        std::fs::rename(&tmp, &p).map_err(|e| format!("cannot write {}: {e}", p.display()))
    }

    fn submitted(&self) -> BTreeSet<&str> {
        self.batches
            .iter()
            .flat_map(|b| b.lines.keys().map(String::as_str))
            .collect()
    }
}

/// Why a batch run stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BatchError {
    /// Bad input: the spec, the dataset, the folder.
    #[error("{0}")]
    Input(String),
    /// The provider or the run failed (the state file says where it stands).
    #[error("{0}")]
    Provider(String),
    /// Ctrl-C while waiting; `--resume` continues.
    #[error("interrupted")]
    Interrupted,
}

fn unix_secs() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

/// The custom id of item `n` under variant `v` (`[A-Za-z0-9_-]`, short: every provider
/// takes it).
fn custom_id(v: usize, n: usize) -> String {
    format!("v{v}-i{n}")
}

/// FNV-1a of a request: its JSON (without image bytes, which serde skips) and its images.
fn digest(request: &VlmRequest) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for b in bytes {
            h = (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    eat(&serde_json::to_vec(request).unwrap_or_default());
    for m in &request.messages {
        for p in &m.parts {
            if let Part::Image(img) = p {
                eat(&img.data);
            }
        }
    }
    format!("{h:016x}")
}

/// The custom id of each item of one variant, by (trial, question).
type Ids = BTreeMap<(String, QKey), String>;

fn ids_of(ds: &Dataset, v: usize) -> Ids {
    ds.items
        .iter()
        .enumerate()
        .map(|(n, i)| {
            (
                (
                    i.trial.clone(),
                    (i.step, i.stage.clone(), i.parameter.clone()),
                ),
                custom_id(v, n),
            )
        })
        .collect()
}

/// Pass 1's probed decider: keeps each item's request, sends nothing.
struct Collector {
    ids: Ids,
    asked: Mutex<Vec<BatchItem>>,
}

struct CollectFor {
    trial: String,
    c: Arc<Collector>,
}

#[async_trait::async_trait]
impl VlmProvider for CollectFor {
    fn label(&self) -> String {
        "batch collector".into()
    }
    async fn complete(&self, request: &VlmRequest) -> Result<VlmResponse, VlmError> {
        if let Some(key) = qkey(&request.query)
            && let Some(id) = self.c.ids.get(&(self.trial.clone(), key))
        {
            self.c
                .asked
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .push(BatchItem {
                    custom_id: id.clone(),
                    request: request.clone(),
                });
        }
        Err(VlmError::Config("asked in a batch".into()))
    }
}

/// Every line's result, for pass 3.
struct Lines {
    results: BTreeMap<String, Result<VlmResponse, VlmError>>,
    digests: BTreeMap<String, String>,
    expired: BTreeSet<String>,
    sync: Arc<dyn VlmProvider>,
    ledger: Arc<Ledger>,
}

/// Pass 3's probed decider of one variant: answers each item with its batch line's result.
struct Answers {
    ids: Ids,
    lines: Arc<Lines>,
    changed: AtomicU64,
    retried: AtomicU64,
    missing: AtomicU64,
}

struct AnswersFor {
    trial: String,
    a: Arc<Answers>,
}

#[async_trait::async_trait]
impl VlmProvider for AnswersFor {
    fn label(&self) -> String {
        self.a.lines.sync.label()
    }
    async fn complete(&self, request: &VlmRequest) -> Result<VlmResponse, VlmError> {
        let a = &self.a;
        let l = &a.lines;
        let Some(id) = qkey(&request.query).and_then(|k| a.ids.get(&(self.trial.clone(), k)))
        else {
            return Err(VlmError::Config("not an item of the dataset".into()));
        };
        if l.digests.get(id).is_some_and(|d| *d != digest(request)) {
            a.changed.fetch_add(1, Ordering::Relaxed);
        }
        match l.results.get(id) {
            Some(Ok(r)) => Ok(r.clone()),
            // an unusable answer (cut off, refused) is final, as it is synchronously
            Some(Err(e @ VlmError::BadResponse { .. })) => Err(e.clone()),
            Some(Err(e)) if l.expired.contains(id) => Err(e.clone()),
            Some(Err(_)) => {
                // the line failed: asked once more, synchronously, at the synchronous price
                a.retried.fetch_add(1, Ordering::Relaxed);
                let r = l.sync.complete(request).await;
                match &r {
                    Ok(resp) => l.ledger.record(resp),
                    Err(e) => l.ledger.record_error(e),
                }
                r
            }
            None => {
                a.missing.fetch_add(1, Ordering::Relaxed);
                Err(VlmError::Config(format!(
                    "item {id} was not in the batch (the dataset changed since it was submitted)"
                )))
            }
        }
    }
}

/// What a batch run needs besides its state.
#[derive(Debug, Clone, Default)]
pub struct BatchOptions {
    /// Stops the polling (Ctrl-C); the run is then resumable.
    pub cancel: Cancel,
}

/// `bumble eval --dataset --batch` (and `--resume` of one): the answers of every item of
/// the dataset under each variant, asked through the provider's batch API; writes
/// `answers.jsonl`, `summary.json` (with the cost) and `table.md` into `out`, where `run`'s
/// state is kept (`out/batch.json`).
pub fn evaluate(
    bundle: &Bundle,
    run: &mut BatchRun,
    out: &Path,
    opts: &BatchOptions,
    progress: &mut dyn FnMut(&str),
) -> Result<DatasetSummary, BatchError> {
    let ds = Dataset::read(&run.dataset).map_err(BatchError::Input)?;
    let ledger = Arc::new(Ledger::new(bundle.manifest.vlm.prices.clone()));
    let rt = crate::dataset::runtime().map_err(BatchError::Provider)?;
    let probed = rt.block_on(answers(bundle, &ds, run, out, opts, &ledger, progress))?;
    let answers: Vec<_> = probed.into_iter().flat_map(|p| p.answers).collect();
    write_outputs(bundle, &ds, &run.vlm, &run.variants, &answers, &ledger, out)
        .map_err(BatchError::Provider)
}

/// `bumble memory collect --batch`: the answers through the batch API, then a lesson for up
/// to `per_skill` wrong answers per skill (asked synchronously: a few calls) into the
/// purpose's memory folder. `out` keeps the run's state.
pub fn collect(
    bundle: &Bundle,
    run: &mut BatchRun,
    out: &Path,
    opts: &BatchOptions,
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<PathBuf>, BatchError> {
    let Purpose::Collect {
        per_skill,
        memory_dir,
    } = run.purpose.clone()
    else {
        return Err(BatchError::Input(format!(
            "{}: this batch run evaluates the dataset; continue it with `bumble eval --resume {}`",
            out.join(STATE_FILE).display(),
            out.display()
        )));
    };
    let ds = Dataset::read(&run.dataset).map_err(BatchError::Input)?;
    let ledger = Arc::new(Ledger::new(bundle.manifest.vlm.prices.clone()));
    let rt = crate::dataset::runtime().map_err(BatchError::Provider)?;
    let written = rt.block_on(async {
        let probed = answers(bundle, &ds, run, out, opts, &ledger, progress).await?;
        let asker = sync_provider(bundle, &run.vlm)?;
        let asker: Arc<dyn VlmProvider> = Arc::new(bumble_vlm::Metered {
            inner: asker,
            ledger: ledger.clone(),
        });
        write_lessons(
            bundle,
            &ds,
            &run.dataset,
            &probed,
            Some(&asker),
            run.variants.first().map_or("bumble", String::as_str),
            per_skill,
            &memory_dir,
            progress,
        )
        .await
        .map_err(BatchError::Provider)
    })?;
    progress(&ledger.summary().to_string());
    Ok(written)
}

fn http_spec(vlm: &str) -> Result<VlmSpec, BatchError> {
    match DeciderSpec::parse(vlm).map_err(BatchError::Input)? {
        DeciderSpec::Provider(s) if !matches!(s, VlmSpec::Replay { .. }) => Ok(s),
        _ => Err(BatchError::Input(format!(
            "--batch sends the questions to a provider's batch API; `{vlm}` is not an HTTP \
             provider (give openai:MODEL, anthropic:MODEL or gemini:MODEL)"
        ))),
    }
}

fn sync_provider(bundle: &Bundle, vlm: &str) -> Result<Arc<dyn VlmProvider>, BatchError> {
    let spec = http_spec(vlm)?;
    let ctx = ProviderContext::new(&bundle.manifest.vlm);
    bumble_vlm::build_provider(&spec, &bundle.manifest.vlm, &ctx)
        .map_err(|e| BatchError::Input(e.to_string()))
}

fn hook_with<F>(make: F) -> DeciderHook
where
    F: Fn(String) -> Arc<dyn VlmProvider> + Send + Sync + 'static,
{
    Arc::new(move |plan, _oracle, _handle| -> HookFuture {
        let p = make(plan.id.clone());
        Box::pin(async move { Ok(p) })
    })
}

/// The dataset's questions of `variant` asked through `spec`, each trial's decider made by
/// `make` from the trial's id (pass 1 collects the requests, pass 3 answers them).
async fn probe_with<F>(
    bundle: &Bundle,
    ds: &Dataset,
    spec: &VlmSpec,
    variant: &str,
    scratch: &Path,
    make: F,
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<Probed>, BatchError>
where
    F: Fn(String) -> Arc<dyn VlmProvider> + Send + Sync + 'static,
{
    let hook = hook_with(make);
    let dspec = DeciderSpec::Provider(spec.clone());
    probe_variant(
        bundle,
        ds,
        &dspec,
        variant,
        scratch,
        Some(&hook),
        None,
        progress,
    )
    .await
    .map_err(BatchError::Input)
}

/// The three passes (module docs); the probes of pass 3, one per trial and variant.
async fn answers(
    bundle: &Bundle,
    ds: &Dataset,
    run: &mut BatchRun,
    out: &Path,
    opts: &BatchOptions,
    ledger: &Arc<Ledger>,
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<Probed>, BatchError> {
    let spec = http_spec(&run.vlm)?;
    let settings = &bundle.manifest.vlm;
    let ctx = ProviderContext::new(settings).with_cancel(opts.cancel.clone());
    bumble_vlm::register_configured_secrets(settings, &ctx);
    let client =
        BatchClient::new(&spec, settings, &ctx).map_err(|e| BatchError::Input(e.to_string()))?;
    let scratch = out.join("probe");
    if let Some(s) = &run.submitting {
        return Err(BatchError::Provider(format!(
            "{}: a batch submission of {} line(s) was under way when bumble stopped (at Unix \
             time {}), before the provider's answer with its id was written; a batch may exist \
             that bumble does not know. Look for it in the provider's batch list (cancel it, or \
             keep its results by hand); then delete the `submitting` entry of {} to submit the \
             missing lines again",
            out.join(STATE_FILE).display(),
            s.lines,
            s.started_unix_secs,
            STATE_FILE
        )));
    }

    if !run.batches.is_empty() {
        progress(&format!(
            "re-attaching to {} batch(es) of {}: {}",
            run.batches.len(),
            client.label(),
            run.batches
                .iter()
                .map(|b| b.id.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    // pass 1: collect and submit what is not submitted yet
    if !run.submitted_all {
        let already: BTreeSet<String> = run.submitted().into_iter().map(String::from).collect();
        let mut todo = Vec::new();
        for (v, variant) in run.variants.clone().iter().enumerate() {
            let c = Arc::new(Collector {
                ids: ids_of(ds, v),
                asked: Mutex::new(Vec::new()),
            });
            let c2 = c.clone();
            let collect = move |trial: String| -> Arc<dyn VlmProvider> {
                Arc::new(CollectFor {
                    trial,
                    c: c2.clone(),
                })
            };
            probe_with(bundle, ds, &spec, variant, &scratch, collect, &mut |_| {}).await?;
            let asked = std::mem::take(
                &mut *c
                    .asked
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner),
            );
            progress(&format!(
                "{variant}: {} question(s) collected from {} trial(s)",
                asked.len(),
                ds.trials.len()
            ));
            todo.extend(
                asked
                    .into_iter()
                    .filter(|i| !already.contains(&i.custom_id)),
            );
        }
        let chunks = client
            .split(todo)
            .map_err(|e| BatchError::Input(e.to_string()))?;
        let n_chunks = chunks.len();
        for (k, chunk) in chunks.into_iter().enumerate() {
            run.submitting = Some(Submitting {
                started_unix_secs: unix_secs(),
                lines: chunk.len(),
            });
            run.write(out).map_err(BatchError::Provider)?;
            let id = match client.submit(&chunk).await {
                Ok(id) => id,
                Err(e) => {
                    // An answer with a status means nothing was created; without one (a
                    // timeout, a reset) a batch may exist: the marker stays.
                    let text = e.to_string();
                    if text.contains(": HTTP ") {
                        run.submitting = None;
                        run.write(out).map_err(BatchError::Provider)?;
                    }
                    return Err(BatchError::Provider(format!("submitting a batch: {text}")));
                }
            };
            run.batches.push(Submitted {
                id: id.clone(),
                submitted_unix_secs: unix_secs(),
                lines: chunk
                    .iter()
                    .map(|i| (i.custom_id.clone(), digest(&i.request)))
                    .collect(),
                status: None,
            });
            run.submitting = None;
            run.submitted_all = k + 1 == n_chunks;
            run.write(out).map_err(BatchError::Provider)?;
            progress(&format!(
                "submitted batch {id} ({} line(s)) to {}; its id is in {}",
                chunk.len(),
                client.label(),
                out.join(STATE_FILE).display()
            ));
        }
        run.submitted_all = true;
        run.write(out).map_err(BatchError::Provider)?;
    }

    // pass 2: wait for every batch, then read every line
    let started = Instant::now();
    loop {
        let mut open = 0;
        for b in &mut run.batches {
            if b.status
                .as_ref()
                .is_some_and(|s| s.state != BatchState::InProgress)
            {
                continue;
            }
            let st = client
                .poll(&b.id)
                .await
                .map_err(|e| BatchError::Provider(format!("polling batch {}: {e}", b.id)))?;
            progress(&format!(
                "batch {}: {} ({}), {}/{} answered, {} failed · {} s",
                b.id,
                match st.state {
                    BatchState::InProgress => "in progress",
                    BatchState::Ended => "ended",
                    BatchState::Expired => "EXPIRED",
                    BatchState::Failed => "FAILED",
                    BatchState::Cancelled => "CANCELLED",
                },
                st.provider_status,
                st.succeeded,
                st.total,
                st.failed,
                started.elapsed().as_secs()
            ));
            open += usize::from(st.state == BatchState::InProgress);
            b.status = Some(st);
        }
        run.write(out).map_err(BatchError::Provider)?;
        if open == 0 {
            break;
        }
        tokio::select! {
            () = tokio::time::sleep(Duration::from_secs(run.poll_secs)) => {}
            () = opts.cancel.cancelled() => return Err(BatchError::Interrupted),
        }
    }
    let max_tokens = settings.max_tokens;
    let mut results = BTreeMap::new();
    let mut digests = BTreeMap::new();
    let mut expired = BTreeSet::new();
    for b in &run.batches {
        let state = b.status.as_ref().map_or(BatchState::Ended, |s| s.state);
        if state == BatchState::Failed {
            progress(&format!(
                "warning: batch {} failed as a whole; its {} line(s) are asked again synchronously",
                b.id,
                b.lines.len()
            ));
        }
        let ids: Vec<String> = b.lines.keys().cloned().collect();
        let mut lines = client
            .results_of(&b.id, max_tokens, &ids)
            .await
            .map_err(|e| BatchError::Provider(format!("reading batch {}: {e}", b.id)))?;
        for (id, d) in &b.lines {
            digests.insert(id.clone(), d.clone());
            let r = lines.remove(id).unwrap_or_else(|| {
                if state == BatchState::Expired {
                    expired.insert(id.clone());
                }
                Err(VlmError::Exhausted {
                    provider: client.label(),
                    attempts: 1,
                    last: format!("batch {} has no result for line {id} ({state:?})", b.id),
                    discarded: Box::default(),
                })
            });
            // what a line billed is counted once, here, whatever pass 3 makes of it
            match &r {
                Ok(resp) => ledger.record(resp),
                Err(e) => ledger.record_error(e),
            }
            if r.as_ref()
                .err()
                .is_some_and(|e| e.to_string().contains("expired"))
            {
                expired.insert(id.clone());
            }
            results.insert(id.clone(), r);
        }
    }
    if !expired.is_empty() {
        progress(&format!(
            "warning: {} line(s) expired before the provider answered them (its 24-hour \
             window); they are reported as errors in answers.jsonl, not asked again",
            expired.len()
        ));
    }

    // pass 3: grade, the batch results answering
    let lines = Arc::new(Lines {
        results,
        digests,
        expired,
        sync: sync_provider(bundle, &run.vlm)?,
        ledger: ledger.clone(),
    });
    let mut all = Vec::new();
    for (v, variant) in run.variants.clone().iter().enumerate() {
        let av = Arc::new(Answers {
            ids: ids_of(ds, v),
            lines: lines.clone(),
            changed: AtomicU64::new(0),
            retried: AtomicU64::new(0),
            missing: AtomicU64::new(0),
        });
        let av2 = av.clone();
        let answer = move |trial: String| -> Arc<dyn VlmProvider> {
            Arc::new(AnswersFor {
                trial,
                a: av2.clone(),
            })
        };
        let probed = probe_with(bundle, ds, &spec, variant, &scratch, answer, progress).await?;
        let (changed, retried, missing) = (
            av.changed.load(Ordering::Relaxed),
            av.retried.load(Ordering::Relaxed),
            av.missing.load(Ordering::Relaxed),
        );
        if retried > 0 {
            progress(&format!(
                "{variant}: {retried} failed line(s) asked again synchronously"
            ));
        }
        if changed > 0 || missing > 0 {
            progress(&format!(
                "warning: {variant}: {changed} question(s) differ from what was submitted and \
                 {missing} were never submitted (the bundle or dataset changed since)"
            ));
        }
        all.extend(probed);
    }
    Ok(all)
}
