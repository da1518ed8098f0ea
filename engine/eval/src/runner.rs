//! Running an evaluation: N trials in flight, each on its own worker thread with its own
//! simulator, all VLM providers sharing one [`bumble_vlm::ProviderContext`] (one concurrency
//! limit, one cancellation). Every finished trial is appended to `results.jsonl` at once; the
//! tables and the report are rewritten at the end (and when the run is interrupted).
//!
//! Folder layout (`--out DIR`): `plan.json` (what runs, written first), `results.jsonl`,
//! `summary.json`, `table.md`, `table.csv`, `report.html`, `trials/<trial id>/` (each trial's
//! trace folder with its own `report.html` and the shadow oracle's `shadow.jsonl`).

use crate::analysis::{self, Ending};
use crate::decider::{DeciderSpec, Noisy, Shadow, shadow_log, stable_hash};
use crate::html;
use crate::plan::TrialPlan;
use crate::results::{self, Appender, TrialRecord};
use crate::stats::{self, Summary};
use crate::words::{FreeText, LastSeen, Watched};
use bumble_agent::{EndReason, Settings, TrialSpec};
use bumble_bundle::Bundle;
use bumble_bundle::suite::ClutterLevel;
use bumble_core::SuccessJudge;
use bumble_core::vlm::VlmProvider;
use bumble_vlm::{Cancel, ProviderContext};
use bumble_world::BuildingWorld;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::time::{Duration, Instant};

/// `DIR/plan.json`: everything needed to run (or resume) the evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalPlan {
    /// Suite name (or file).
    pub suite: String,
    /// Bundle folder.
    pub bundle: PathBuf,
    /// The VLM spec.
    pub vlm: String,
    /// Trials in flight.
    pub concurrency: usize,
    /// Exit 3 above this fraction of infrastructure failures.
    pub max_infrastructure_fraction: f64,
    /// Rows (id, label) in table order.
    pub rows: Vec<(String, String)>,
    /// Variants in table order.
    pub variants: Vec<String>,
    /// Variant → its heading in tables ([`Bundle::variant_labels`]); a variant missing here is
    /// headed by its name (plans written before labels existed).
    #[serde(default)]
    pub variant_labels: BTreeMap<String, String>,
    /// The trials.
    pub trials: Vec<TrialPlan>,
}

impl EvalPlan {
    /// The plan file of an evaluation folder.
    pub fn path(dir: &Path) -> PathBuf {
        dir.join("plan.json")
    }

    /// Reads `DIR/plan.json`.
    pub fn read(dir: &Path) -> Result<EvalPlan, String> {
        let p = Self::path(dir);
        let text = std::fs::read_to_string(&p).map_err(|e| {
            format!(
                "cannot read {}: {e} (is `{}` a `bumble eval --out` folder?)",
                p.display(),
                dir.display()
            )
        })?;
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", p.display()))
    }

    /// Writes `DIR/plan.json`.
    pub fn write(&self, dir: &Path) -> Result<(), String> {
        let text = serde_json::to_string_pretty(self).map_err(|e| e.to_string())?;
        std::fs::write(Self::path(dir), text)
            .map_err(|e| format!("cannot write {}: {e}", Self::path(dir).display()))
    }
}

/// The future a [`DeciderHook`] returns (it runs on the trial's worker thread, so it may
/// start a local server on that thread's runtime).
pub type HookFuture =
    std::pin::Pin<Box<dyn std::future::Future<Output = Result<Arc<dyn VlmProvider>, String>>>>;

/// Builds the decider of a trial from the trial's plan, its acting oracle and the simulator
/// (tests and benchmarks put fakes here).
pub type DeciderHook =
    Arc<dyn Fn(TrialPlan, bumble_sim::Oracle, bumble_sim::SimHandle) -> HookFuture + Send + Sync>;

/// Called once per finished trial with the record and the running totals.
pub type OnTrial = Arc<dyn Fn(&TrialRecord, &Tally) + Send + Sync>;

/// What runs the trials besides the plan.
#[derive(Clone)]
pub struct RunOptions {
    /// Replaces the decider the spec names (tests and benchmarks).
    pub decider: Option<DeciderHook>,
    /// Shared by every HTTP provider of the run (concurrency limit, cancellation).
    pub provider_context: Option<ProviderContext>,
    /// Cancels the run (Ctrl-C): trials in flight stop and are not recorded.
    pub cancel: Cancel,
    /// Called once per finished trial with (record, finished, planned).
    pub on_trial: Option<OnTrial>,
    /// Write the tables and report at the end.
    pub write_outputs: bool,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            decider: None,
            provider_context: None,
            cancel: Cancel::new(),
            on_trial: None,
            write_outputs: true,
        }
    }
}

/// Running totals for progress displays.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Tally {
    /// Trials finished (including earlier runs of a resumed evaluation).
    pub finished: u64,
    /// Trials planned.
    pub planned: u64,
    /// Successes among the finished.
    pub successes: u64,
    /// Cost so far, USD (a lower bound when `cost_unknown`).
    pub cost_usd: f64,
    /// Some finished trial's cost is unknown.
    pub cost_unknown: bool,
}

/// What an evaluation produced.
#[derive(Debug, Clone)]
pub struct EvalOutcome {
    /// Every finished trial (earlier runs included), in plan order.
    pub records: Vec<TrialRecord>,
    /// The summary.
    pub summary: Summary,
    /// True when the run was cancelled before every trial finished.
    pub interrupted: bool,
    /// Trials run by this invocation.
    pub ran: u64,
    /// Fraction of finished trials that failed for infrastructure reasons.
    pub infrastructure_fraction: f64,
}

/// Why an evaluation could not run at all.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// Bad input: the suite, the spec, the folder.
    #[error("{0}")]
    Input(String),
    /// Writing results failed.
    #[error("{0}")]
    Io(String),
}

fn io_err(what: &str, path: &Path, e: impl std::fmt::Display) -> EvalError {
    EvalError::Io(format!("{what} {}: {e}", path.display()))
}

/// Runs (or resumes) the evaluation in `dir`: trials of `plan` that `results.jsonl` does not
/// hold yet run; the partial trace folders of trials killed in flight are removed first.
pub fn run(
    bundle: &Bundle,
    plan: &EvalPlan,
    dir: &Path,
    opts: &RunOptions,
) -> Result<EvalOutcome, EvalError> {
    let spec = DeciderSpec::parse(&plan.vlm).map_err(EvalError::Input)?;
    check_ocr(bundle).map_err(EvalError::Input)?;
    std::fs::create_dir_all(dir.join("trials")).map_err(|e| io_err("cannot create", dir, e))?;
    // what is done already; a cut-off last line is dropped and the file rewritten clean
    let (done, bad) = results::read(dir).map_err(|e| io_err("cannot read results in", dir, e))?;
    let planned: BTreeSet<&str> = plan.trials.iter().map(|t| t.id.as_str()).collect();
    let mut seen = BTreeSet::new();
    let done: Vec<TrialRecord> = done
        .into_iter()
        .filter(|r| planned.contains(r.id.as_str()) && seen.insert(r.id.clone()))
        .collect();
    if !bad.is_empty() {
        results::rewrite(dir, &done).map_err(|e| io_err("cannot rewrite results in", dir, e))?;
    }
    let done_ids: BTreeSet<String> = done.iter().map(|r| r.id.clone()).collect();
    let todo: VecDeque<TrialPlan> = plan
        .trials
        .iter()
        .filter(|t| !done_ids.contains(&t.id))
        .cloned()
        .collect();
    for t in &todo {
        let folder = dir.join("trials").join(&t.id);
        if folder.exists() {
            std::fs::remove_dir_all(&folder)
                .map_err(|e| io_err("cannot clear the unfinished trial folder", &folder, e))?;
        }
    }
    let mut appender = Appender::open(dir).map_err(|e| io_err("cannot open results in", dir, e))?;
    let ctx = opts.provider_context.clone().unwrap_or_else(|| {
        ProviderContext::new(&bundle.manifest.vlm).with_cancel(opts.cancel.clone())
    });
    let mut tally = Tally {
        finished: done.len() as u64,
        planned: plan.trials.len() as u64,
        successes: done.iter().filter(|r| r.success).count() as u64,
        cost_usd: done.iter().map(|r| r.cost_usd).sum::<f64>() + 0.0,
        cost_unknown: done.iter().any(|r| r.cost_unknown),
    };
    let queue = Arc::new(Mutex::new(todo));
    // one world per building for every worker: its maps are loaded and inflated, and its
    // landmark grids built, once for the whole evaluation
    let worlds: Worlds = Mutex::new(BTreeMap::new());
    let worlds = &worlds;
    let workers = plan.concurrency.max(1).min(queue_len(&queue).max(1));
    let (tx, rx) = mpsc::channel::<Result<TrialRecord, String>>();
    let mut records = done;
    let mut ran = 0;
    let mut worker_errors = Vec::new();
    std::thread::scope(|scope| {
        for _ in 0..workers {
            let tx = tx.clone();
            let queue = queue.clone();
            let spec = spec.clone();
            let ctx = ctx.clone();
            scope.spawn(move || worker(bundle, &spec, dir, &queue, worlds, &ctx, opts, &tx));
        }
        drop(tx);
        for msg in rx {
            match msg {
                Ok(r) => {
                    if let Err(e) = appender.append(&r) {
                        worker_errors.push(format!("cannot append to results.jsonl: {e}"));
                        opts.cancel.cancel();
                        continue;
                    }
                    ran += 1;
                    tally.finished += 1;
                    tally.successes += u64::from(r.success);
                    tally.cost_usd += r.cost_usd;
                    tally.cost_unknown |= r.cost_unknown;
                    if let Some(cb) = &opts.on_trial {
                        cb(&r, &tally);
                    }
                    records.push(r);
                }
                Err(e) => worker_errors.push(e),
            }
        }
    });
    if let Some(e) = worker_errors.first() {
        return Err(EvalError::Io(e.clone()));
    }
    let order: BTreeMap<&str, usize> = plan
        .trials
        .iter()
        .enumerate()
        .map(|(i, t)| (t.id.as_str(), i))
        .collect();
    records.sort_by_key(|r| order.get(r.id.as_str()).copied().unwrap_or(usize::MAX));
    let summary = summarize(plan, &spec, &records);
    if opts.write_outputs {
        write_outputs(dir, &summary, &records)?;
    }
    let infra = summary.infrastructure_failures as f64 / (records.len().max(1)) as f64;
    Ok(EvalOutcome {
        interrupted: records.len() < plan.trials.len(),
        records,
        summary,
        ran,
        infrastructure_fraction: infra,
    })
}

fn queue_len(q: &Mutex<VecDeque<TrialPlan>>) -> usize {
    q.lock().map(|q| q.len()).unwrap_or(0)
}

/// The summary of finished records under a plan.
pub fn summarize(plan: &EvalPlan, spec: &DeciderSpec, records: &[TrialRecord]) -> Summary {
    stats::summarize(
        &plan.suite,
        &plan.vlm,
        spec.privileged(),
        plan.trials.len() as u64,
        plan.rows.clone(),
        plan.variants
            .iter()
            .map(|v| {
                let label = plan.variant_labels.get(v).unwrap_or(v);
                (v.clone(), label.clone())
            })
            .collect(),
        records,
    )
}

/// Writes `summary.json`, `table.md`, `table.csv` and `report.html`.
pub fn write_outputs(dir: &Path, s: &Summary, records: &[TrialRecord]) -> Result<(), EvalError> {
    let write = |name: &str, text: String| {
        let p = dir.join(name);
        std::fs::write(&p, text).map_err(|e| io_err("cannot write", &p, e))
    };
    write(
        "summary.json",
        serde_json::to_string_pretty(s).map_err(|e| EvalError::Io(e.to_string()))? + "\n",
    )?;
    write("table.md", stats::table_md(s))?;
    write("table.csv", stats::table_csv(s))?;
    write("report.html", html::report_html(s, records))
}

/// The worlds of the buildings trials ran in so far, shared by the workers.
type Worlds = Mutex<BTreeMap<String, Arc<BuildingWorld>>>;

/// The world of `building`, built the first time a worker asks for it (under the lock, so
/// never twice).
fn world_of(
    bundle: &Bundle,
    worlds: &Worlds,
    building: &str,
) -> Result<Arc<BuildingWorld>, String> {
    let mut worlds = worlds
        .lock()
        .map_err(|_| "a worker panicked while building a world".to_string())?;
    if let Some(w) = worlds.get(building) {
        return Ok(w.clone());
    }
    let b = bundle
        .buildings
        .get(building)
        .ok_or_else(|| format!("unknown building `{building}`"))?;
    let w = BuildingWorld::from_bundle(b, bundle.manifest.robot.footprint_radius_m)
        .map_err(|e| format!("building `{building}`: {e}"))?;
    let w = Arc::new(w);
    worlds.insert(building.to_string(), w.clone());
    Ok(w)
}

#[allow(clippy::too_many_arguments)]
fn worker(
    bundle: &Bundle,
    spec: &DeciderSpec,
    dir: &Path,
    queue: &Mutex<VecDeque<TrialPlan>>,
    worlds: &Worlds,
    ctx: &ProviderContext,
    opts: &RunOptions,
    tx: &mpsc::Sender<Result<TrialRecord, String>>,
) {
    let runtime = match tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
    {
        Ok(r) => r,
        Err(e) => {
            let _ = tx.send(Err(format!("cannot start an async runtime: {e}")));
            return;
        }
    };
    loop {
        if opts.cancel.is_cancelled() {
            return;
        }
        let Some(plan) = queue.lock().ok().and_then(|mut q| q.pop_front()) else {
            return;
        };
        let world = match world_of(bundle, worlds, &plan.building) {
            Ok(w) => w,
            Err(e) => {
                let _ = tx.send(Err(e));
                return;
            }
        };
        let out = runtime.block_on(run_one(bundle, &world, spec, dir, &plan, ctx, opts));
        match out {
            Ok(Some(r)) => {
                if tx.send(Ok(r)).is_err() {
                    return;
                }
            }
            // cancelled by the user: not recorded, rerun on resume
            Ok(None) => return,
            Err(e) => {
                let _ = tx.send(Err(e));
                return;
            }
        }
    }
}

/// The simulator options of a trial's perturbations.
pub(crate) fn sim_options(p: &TrialPlan) -> bumble_sim::SimOptions {
    bumble_sim::SimOptions {
        clutter: p.perturbations.clutter.map(|c| match c {
            ClutterLevel::None => bumble_sim::Clutter::None,
            ClutterLevel::Few => bumble_sim::Clutter::Few,
            ClutterLevel::Many => bumble_sim::Clutter::Many,
        }),
        nan_depth_prob: p.perturbations.nan_depth_prob,
        lidar_dropout_prob: p.perturbations.lidar_dropout_prob,
        start_landmark: None,
        random_obstacles: p.perturbations.random_obstacles.unwrap_or(true),
        focus: Vec::new(),
    }
}

/// A trial that could not even start (the simulator or provider could not be built) is
/// recorded as an infrastructure failure, not a crash of the evaluation.
fn infra_record(plan: &TrialPlan, dir: &Path, reason: String) -> TrialRecord {
    let out_dir = dir.join("trials").join(&plan.id);
    let _ = std::fs::create_dir_all(&out_dir);
    let _ = std::fs::write(out_dir.join("error.txt"), format!("{reason}\n"));
    record(
        plan,
        false,
        0,
        "error",
        reason,
        analysis::Analysis {
            category: Some(analysis::Category::Infrastructure),
            first_wrong_step: None,
            decisions: 0,
            agreed: 0,
        },
        TrialUsage::default(),
        0.0,
    )
}

/// What a trial's VLM calls came to, as a results row records it.
#[derive(Debug, Clone, Copy, Default)]
struct TrialUsage {
    calls: u64,
    input_tokens: u64,
    output_tokens: u64,
    /// The priced part of the cost (all of it unless `cost_unknown`).
    cost_usd: f64,
    /// Some call's cost is unknown (no usage reported, or no price for its model).
    cost_unknown: bool,
}

impl TrialUsage {
    fn of(u: &bumble_vlm::LedgerSummary) -> TrialUsage {
        TrialUsage {
            calls: u.total_calls,
            input_tokens: u.models.iter().map(|m| m.input_tokens).sum(),
            output_tokens: u.models.iter().map(|m| m.output_tokens).sum(),
            // + 0.0 turns a -0.0 sum into 0.0
            cost_usd: u.priced_cost_usd + 0.0,
            cost_unknown: u.unpriced,
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn record(
    plan: &TrialPlan,
    success: bool,
    steps: u32,
    end: &str,
    end_reason: String,
    a: analysis::Analysis,
    usage: TrialUsage,
    wall_secs: f64,
) -> TrialRecord {
    TrialRecord {
        id: plan.id.clone(),
        row: plan.row.clone(),
        row_label: plan.row_label.clone(),
        task: plan.task.clone(),
        building: plan.building.clone(),
        instruction_index: plan.instruction_index,
        variant: plan.variant.clone(),
        seed: plan.seed,
        clutter: plan
            .perturbations
            .clutter
            .map(|c| c.as_str().to_string())
            .unwrap_or_else(|| "scene".into()),
        success,
        steps,
        end: end.to_string(),
        end_reason,
        category: a.category,
        first_wrong_step: a.first_wrong_step,
        decisions: a.decisions,
        agreed: a.agreed,
        vlm_calls: usage.calls,
        input_tokens: usage.input_tokens,
        output_tokens: usage.output_tokens,
        cost_usd: usage.cost_usd,
        cost_unknown: usage.cost_unknown,
        wall_secs: (wall_secs * 1000.0).round() / 1000.0,
        trace: format!("trials/{}", plan.id),
    }
}

/// The decider of one trial and the oracle that shadows it.
pub struct Deciders {
    /// What answers the loop.
    pub decider: Arc<dyn VlmProvider>,
    /// The oracle that labels, when the decider is not the oracle itself.
    pub shadow: Option<Arc<dyn VlmProvider>>,
}

/// Builds the decider and its shadow for a trial on a built simulator.
#[allow(clippy::too_many_arguments)]
pub async fn deciders(
    bundle: &Bundle,
    spec: &DeciderSpec,
    plan: &TrialPlan,
    set_oracle: bumble_sim::Oracle,
    handle: &bumble_sim::SimHandle,
    settings: &Settings,
    ctx: &ProviderContext,
    hook: Option<&DeciderHook>,
) -> Result<Deciders, String> {
    let predicate = bundle.task(&plan.task).map(|(_, t)| t.success.clone());
    let second = || -> Arc<dyn VlmProvider> {
        Arc::new(bumble_sim::Oracle::new(
            handle.clone(),
            bundle,
            predicate.clone(),
        ))
    };
    if let Some(h) = hook {
        return Ok(Deciders {
            decider: h(plan.clone(), set_oracle, handle.clone()).await?,
            shadow: Some(second()),
        });
    }
    Ok(match spec {
        DeciderSpec::Oracle => Deciders {
            decider: Arc::new(set_oracle),
            shadow: None,
        },
        DeciderSpec::Noisy { p, seed } => Deciders {
            decider: Arc::new(Noisy::new(
                Arc::new(set_oracle.offering_wrong_words()),
                *p,
                seed ^ stable_hash(&plan.id),
            )),
            shadow: Some(second()),
        },
        DeciderSpec::Provider(s) => Deciders {
            decider: bumble_vlm::build_provider(s, &settings.vlm, ctx)
                .map_err(|e| e.to_string())?,
            shadow: Some(second()),
        },
    })
}

/// Evaluations run on the simulator's own perception: its OCR stage is the simulator's OCR
/// engine (`perception.ocr: sim`) or none, never a server's.
pub(crate) fn check_ocr(bundle: &Bundle) -> Result<(), String> {
    match bundle.manifest.perception.ocr_source() {
        Ok(bumble_bundle::model::OcrSource::Http(url)) => Err(format!(
            "bumble.yaml: perception.ocr `{url}`: evaluations run on the simulator's own              perception; set `ocr: sim` (the simulator's OCR engine) or `ocr: off`"
        )),
        Ok(_) => Ok(()),
        Err(e) => Err(format!("bumble.yaml: {e}")),
    }
}

/// The simulator's faces a trial runs on, and the robot's latest observation (what
/// [`FreeText`] grades words on).
pub(crate) struct SimFaces {
    pub(crate) backend: bumble_sim::SimBackend,
    pub(crate) perception: bumble_sim::SimPerception,
    pub(crate) judge: bumble_sim::SimJudge,
    pub(crate) seen: LastSeen,
}

/// The loop's spec of a planned trial.
pub(crate) fn trial_spec(
    bundle: &Bundle,
    plan: &TrialPlan,
    settings: Settings,
    out_dir: &Path,
    cancel: &Cancel,
) -> TrialSpec {
    TrialSpec {
        instruction: plan.instruction.clone(),
        task_id: Some(plan.task.clone()),
        building: plan.building.clone(),
        scene: bundle
            .task(&plan.task)
            .map(|(_, t)| t.scene.value.clone())
            .unwrap_or_default(),
        seed: plan.seed,
        settings,
        max_steps: plan.max_steps,
        out_dir: out_dir.to_path_buf(),
        cancel: cancel.clone(),
    }
}

/// A planned trial's simulator (its task, seed and perturbations): the faces the loop runs on,
/// the acting oracle and the shared state.
/// The simulator runs in `world` (the building's, shared with the loop and the other trials of
/// the building: its maps are loaded and inflated once, not per trial).
pub(crate) fn open_sim(
    bundle: &Bundle,
    world: &Arc<BuildingWorld>,
    plan: &TrialPlan,
) -> Result<(SimFaces, bumble_sim::Oracle, bumble_sim::SimHandle), String> {
    let set = bumble_sim::SimSet::for_task_in(
        bundle,
        world.clone(),
        &plan.task,
        plan.seed,
        sim_options(plan),
    )
    .map_err(|e| format!("trial {}: simulator: {e}", plan.id))?;
    let faces = SimFaces {
        backend: set.backend,
        perception: set.perception,
        judge: set.judge,
        seen: LastSeen::default(),
    };
    Ok((faces, set.oracle, set.handle))
}

/// A grader of free-text answers on a trial's simulator, looking at the frames `seen` holds.
pub(crate) fn free_text(
    bundle: &Bundle,
    world: &Arc<BuildingWorld>,
    settings: &Settings,
    handle: &bumble_sim::SimHandle,
    seen: &LastSeen,
) -> FreeText {
    FreeText::new(
        bundle,
        world.clone(),
        settings.clone(),
        Box::new(bumble_sim::SimPerception::new(handle.clone())),
        seen.clone(),
    )
}

/// Runs a trial on the simulator with the bundle's long-term memory; the robot's observations
/// go to `sim.seen`.
pub(crate) async fn run_in_sim(
    bundle: &Bundle,
    world: &BuildingWorld,
    spec: &TrialSpec,
    sim: &mut SimFaces,
    vlm: Arc<dyn VlmProvider>,
    events: &mut dyn FnMut(&bumble_agent::StepEvent),
) -> bumble_agent::TrialResult {
    let ltm = bumble_memory::LongTermMemory::from_bundle(bundle);
    let mut backend = Watched::new(&mut sim.backend, sim.seen.clone());
    let judge: &mut dyn SuccessJudge = &mut sim.judge;
    bumble_agent::run_trial(
        bumble_agent::TrialParts {
            bundle,
            world,
            spec,
            backend: &mut backend,
            perception: &mut sim.perception,
            vlm,
            ltm: &ltm,
        },
        Some(judge),
        events,
        None,
    )
    .await
}

/// Runs one trial; `Ok(None)` when the user cancelled it (it is then not recorded).
async fn run_one(
    bundle: &Bundle,
    world: &Arc<BuildingWorld>,
    spec: &DeciderSpec,
    dir: &Path,
    plan: &TrialPlan,
    ctx: &ProviderContext,
    opts: &RunOptions,
) -> Result<Option<TrialRecord>, String> {
    let started = Instant::now();
    let out_dir = dir.join("trials").join(&plan.id);
    let settings = match Settings::resolve(bundle, &plan.variant) {
        Ok(s) => s,
        Err(e) => return Ok(Some(infra_record(plan, dir, e.to_string()))),
    };
    let (mut sim, oracle, handle) = match open_sim(bundle, world, plan) {
        Ok(s) => s,
        Err(e) => return Ok(Some(infra_record(plan, dir, e))),
    };
    let d = match deciders(
        bundle,
        spec,
        plan,
        oracle,
        &handle,
        &settings,
        ctx,
        opts.decider.as_ref(),
    )
    .await
    {
        Ok(d) => d,
        Err(e) => return Ok(Some(infra_record(plan, dir, format!("VLM: {e}")))),
    };
    if let Err(e) = std::fs::create_dir_all(&out_dir) {
        return Err(format!("cannot create {}: {e}", out_dir.display()));
    }
    let free_text = free_text(bundle, world, &settings, &handle, &sim.seen);
    let shadow = match Shadow::new(d.decider, d.shadow, Some(&shadow_log(&out_dir))) {
        Ok(s) => Arc::new(s.with_free_text(free_text)),
        Err(e) => return Err(format!("cannot write {}: {e}", out_dir.display())),
    };
    let trial_cancel = Cancel::new();
    let timed_out = Arc::new(AtomicBool::new(false));
    let timeout = plan
        .timeout_secs
        .filter(|t| *t > 0.0 && t.is_finite())
        .map(Duration::from_secs_f64);
    let watcher = {
        let (global, trial, flag) = (opts.cancel.clone(), trial_cancel.clone(), timed_out.clone());
        tokio::spawn(async move {
            let sleep = async {
                match timeout {
                    Some(t) => tokio::time::sleep(t).await,
                    None => std::future::pending::<()>().await,
                }
            };
            tokio::select! {
                () = global.cancelled() => {}
                () = sleep => flag.store(true, Ordering::SeqCst),
            }
            trial.cancel();
        })
    };
    let tspec = trial_spec(bundle, plan, settings, &out_dir, &trial_cancel);
    // steps of an oracle never yield to the watcher: check the clock between steps too
    let mut events = |_: &bumble_agent::StepEvent| {
        if opts.cancel.is_cancelled() {
            trial_cancel.cancel();
        }
        if let Some(t) = timeout
            && started.elapsed() >= t
        {
            timed_out.store(true, Ordering::SeqCst);
            trial_cancel.cancel();
        }
    };
    let result = run_in_sim(bundle, world, &tspec, &mut sim, shadow.clone(), &mut events).await;
    watcher.abort();
    let timed_out = timed_out.load(Ordering::SeqCst);
    if matches!(result.end, EndReason::Cancelled) && !timed_out {
        return Ok(None);
    }
    let (end, ending, reason) = match &result.end {
        EndReason::Done => ("done", Ending::Done, result.reason.clone()),
        EndReason::StepBudget => ("step_budget", Ending::StepBudget, result.reason.clone()),
        // The same failure step after step: the task failed (not an infrastructure error).
        EndReason::RepeatingFailure(_) => (
            "repeating_failure",
            Ending::StepBudget,
            result.reason.clone(),
        ),
        EndReason::Error(_) => ("error", Ending::Error, result.reason.clone()),
        EndReason::Cancelled => (
            "timeout",
            Ending::Error,
            format!(
                "stopped after the trial timeout of {:.0} s",
                plan.timeout_secs.unwrap_or(0.0)
            ),
        ),
    };
    let outcomes = match bumble_memory::trace::read_journal(&out_dir) {
        Ok(j) => analysis::outcomes(&j),
        Err(_) => Vec::new(),
    };
    let labels = shadow.labels();
    let a = analysis::analyse(result.success, ending, &labels, &outcomes);
    let usage = TrialUsage::of(&result.usage);
    Ok(Some(record(
        plan,
        result.success == Some(true),
        result.steps,
        end,
        reason,
        a,
        usage,
        started.elapsed().as_secs_f64(),
    )))
}
