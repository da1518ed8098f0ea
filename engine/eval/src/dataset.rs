//! The offline skill dataset (the paper's appendix table) and automatic long-term memory.
//!
//! **Build** (`bumble dataset build --suite NAME --out DIR`): the suite's trials run with the
//! privileged oracle; every question of a successful trial becomes an item — its frame and
//! annotated image, its prompt, its valid options, the correct skill or parameter, the
//! distractor level. Items and the trials they come from are in `DIR/dataset.json`; the traces
//! (frames, prompts) under `DIR/trials/`.
//!
//! **Evaluate** (`bumble eval --dataset DIR --vlm SPEC --variants …`): each dataset trial is
//! re-run in the simulator (same task, seed and perturbations, so the oracle walks the same
//! decision points) with the oracle acting and the decider under test *probed* at every item:
//! it gets the prompt the variant renders at that point (its own images, chain-of-thought,
//! lessons from `memory.d/`), and its answer is graded against the item. An item whose options
//! differ from the recorded ones (the bundle changed since the build) counts as `diverged`.
//! Without Set-of-Mark (`no_som`) an object is answered in words: they are resolved the way the
//! loop resolves them ([`crate::words`]) and the answer is right when they resolve to the
//! item's correct segment; such an item diverged when the parameter's query no longer finds
//! the segments the item recorded.
//! The result is the parameter table (rows skill × parameter × distractor level, columns
//! variants) and skill-selection accuracy per skill, overall and per variant.
//!
//! **Collect** (`bumble memory collect --dataset DIR --vlm SPEC --per-skill K`): the same
//! probing; for up to K wrong answers per skill a lesson is written into `memory.d/` (by the
//! VLM from `prompts.d/lesson.j2`, or from a template when the VLM draws no lessons), with the
//! item's image.

use crate::decider::{DeciderSpec, Noisy, chosen, options};
use crate::plan::TrialPlan;
use crate::runner::{DeciderHook, free_text, open_sim, run_in_sim, trial_spec};
use crate::words::{FreeText, MarkedSegment};
use bumble_agent::Settings;
use bumble_bundle::Bundle;
use bumble_bundle::model::MemoryEntry;
use bumble_bundle::spec::GeneratorKind;
use bumble_core::vlm::{Query, VlmError, VlmProvider, VlmRequest, VlmResponse};
use bumble_memory::trace::JournalLine;
use bumble_vlm::{Cancel, Ledger, LedgerSummary, ProviderContext};
use bumble_world::BuildingWorld;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// One decision point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Item {
    /// `<trial>-s<step>-<stage>[-<parameter>]`.
    pub id: String,
    /// The trial it comes from (an id of `trials`).
    pub trial: String,
    /// Task.
    pub task: String,
    /// Distractor level (`few`, `many`, `scene`).
    pub clutter: String,
    /// Step.
    pub step: u32,
    /// `skill_selection` or `parameter`.
    pub stage: String,
    /// The correct skill (stage 1) or the skill the parameter belongs to.
    pub skill: String,
    /// The parameter (stage 2).
    pub parameter: Option<String>,
    /// The generator of the candidates (stage 2).
    pub generator: Option<String>,
    /// The correct answer (skill name or candidate id).
    pub correct: String,
    /// The valid options when it was recorded.
    pub options: Vec<String>,
    /// A `segments` parameter: the frame's segments for the parameter's query, as the options
    /// marked them (what a free-text answer of `no_som` is graded against: it is right when its
    /// words resolve to the segment of `correct`). Empty for other questions, and in datasets
    /// built before it was recorded.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub segments: Vec<MarkedSegment>,
    /// The instruction.
    pub instruction: String,
    /// The subtask (stage 2; stage 1 items carry the oracle's).
    pub subtask: Option<String>,
    /// The image the question was asked with, relative to the dataset folder.
    pub image: Option<String>,
    /// The rendered prompt, relative to the dataset folder.
    pub prompt: Option<String>,
}

/// `DIR/dataset.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dataset {
    /// The suite it was built from.
    pub suite: String,
    /// The trials the items come from.
    pub trials: Vec<TrialPlan>,
    /// The items.
    pub items: Vec<Item>,
}

impl Dataset {
    /// Reads `DIR/dataset.json`.
    pub fn read(dir: &Path) -> Result<Dataset, String> {
        let p = dir.join("dataset.json");
        let text = std::fs::read_to_string(&p).map_err(|e| {
            format!(
                "cannot read {}: {e} (build one with `bumble dataset build`)",
                p.display()
            )
        })?;
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", p.display()))
    }
}

/// The key of a question within a trial.
pub(crate) type QKey = (u32, String, Option<String>);

pub(crate) fn qkey(q: &Query) -> Option<QKey> {
    match q {
        Query::SkillSelection { step, .. } => Some((*step, "skill_selection".into(), None)),
        Query::Parameter {
            step, parameter, ..
        } => Some((*step, "parameter".into(), Some(parameter.clone()))),
        _ => None,
    }
}

/// What the oracle answered to one question (dataset build).
#[derive(Debug, Clone)]
struct Recorded {
    key: QKey,
    query: Query,
    answer: Option<String>,
    subtask: Option<String>,
    /// The valid options (for a free-text question: the marks its words were graded against).
    options: Vec<String>,
    segments: Vec<MarkedSegment>,
}

/// The segments a `segments` question's candidates show (their payloads' boxes), in mark order.
fn candidate_segments(query: &Query) -> Vec<MarkedSegment> {
    let Query::Parameter {
        generator,
        candidates,
        ..
    } = query
    else {
        return Vec::new();
    };
    if GeneratorKind::from_name(generator) != Some(GeneratorKind::Segments) {
        return Vec::new();
    }
    candidates
        .iter()
        .filter_map(|c| {
            let b: Vec<u32> = c
                .payload
                .get("bbox")?
                .as_array()?
                .iter()
                .map(|v| v.as_u64().and_then(|v| u32::try_from(v).ok()))
                .collect::<Option<_>>()?;
            Some(MarkedSegment {
                id: c.id.clone(),
                bbox: b.try_into().ok()?,
            })
        })
        .collect()
}

/// A free-text question (`no_som`: a `segments` parameter asked without candidates).
fn free_text_question(query: &Query) -> Option<(&str, &str)> {
    match query {
        Query::Parameter {
            skill,
            parameter,
            generator,
            candidates,
            ..
        } if GeneratorKind::from_name(generator) == Some(GeneratorKind::Segments)
            && candidates.is_empty() =>
        {
            Some((skill.as_str(), parameter.as_str()))
        }
        _ => None,
    }
}

/// Records the oracle's answers while it acts (dataset build); a free-text answer is recorded
/// as the mark its words resolve to.
struct Recorder {
    inner: Arc<dyn VlmProvider>,
    log: Mutex<Vec<Recorded>>,
    free_text: FreeText,
}

#[async_trait::async_trait]
impl VlmProvider for Recorder {
    fn label(&self) -> String {
        self.inner.label()
    }
    fn privileged(&self) -> bool {
        self.inner.privileged()
    }
    async fn complete(&self, request: &VlmRequest) -> Result<VlmResponse, VlmError> {
        let r = self.inner.complete(request).await?;
        if let Some(key) = qkey(&request.query) {
            let subtask = match &request.query {
                Query::Parameter { subtask, .. } => Some(subtask.clone()),
                _ => r
                    .json
                    .as_ref()
                    .and_then(|j| j.get("subtask"))
                    .and_then(|v| v.as_str())
                    .map(String::from),
            };
            let mut answer = chosen(&request.query, &r);
            let (options, segments) = match free_text_question(&request.query) {
                Some((skill, parameter)) => {
                    let resolved = answer
                        .as_ref()
                        .and_then(|w| self.free_text.resolve(skill, parameter, w).ok());
                    answer = resolved.as_ref().and_then(|r| r.mark.clone());
                    let marks = resolved.map(|r| r.marks).unwrap_or_default();
                    (marks.iter().map(|m| m.id.clone()).collect(), marks)
                }
                None => (options(&request.query), candidate_segments(&request.query)),
            };
            self.log
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .push(Recorded {
                    key,
                    query: request.query.clone(),
                    answer,
                    subtask,
                    options,
                    segments,
                });
        }
        Ok(r)
    }
}

/// What the probed decider answered to one item.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Answer {
    /// Item id.
    pub item: String,
    /// Variant.
    pub variant: String,
    /// The decider's answer (None: unreadable or the call failed); for a free-text question the
    /// mark its words resolve to (None: none).
    pub answer: Option<String>,
    /// A free-text question (`no_som`): the decider's words.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub words: Option<String>,
    /// Graded correct.
    pub correct: bool,
    /// The decision point did not reproduce (options differ from the recorded ones).
    pub diverged: bool,
    /// The call failed (an error message).
    pub error: Option<String>,
}

/// The oracle acts; the decider under test is asked every item's question and graded.
struct Probe {
    acting: Arc<dyn VlmProvider>,
    probed: Arc<dyn VlmProvider>,
    items: BTreeMap<QKey, Item>,
    variant: String,
    answers: Mutex<Vec<Answer>>,
    free_text: FreeText,
}

#[async_trait::async_trait]
impl VlmProvider for Probe {
    fn label(&self) -> String {
        format!(
            "{} probed while {} acts",
            self.probed.label(),
            self.acting.label()
        )
    }
    fn privileged(&self) -> bool {
        self.probed.privileged()
    }
    async fn complete(&self, request: &VlmRequest) -> Result<VlmResponse, VlmError> {
        let acted = self.acting.complete(request).await?;
        let Some(item) = qkey(&request.query).and_then(|k| self.items.get(&k)) else {
            return Ok(acted);
        };
        let already = self
            .answers
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .iter()
            .any(|a| a.item == item.id);
        if already {
            return Ok(acted);
        }
        let (mut answer, error) = match self.probed.complete(request).await {
            Ok(r) => (chosen(&request.query, &r), None),
            Err(e) => (None, Some(e.to_string())),
        };
        let (mut words, mut error) = (None, error);
        let diverged = match free_text_question(&request.query) {
            // graded by the segment the words resolve to; the point reproduced when the
            // parameter's query finds the segments the item recorded
            Some((skill, parameter)) => {
                words = answer.take();
                match self
                    .free_text
                    .resolve(skill, parameter, words.as_deref().unwrap_or_default())
                {
                    Ok(resolved) => {
                        answer = resolved.mark;
                        resolved.marks != item.segments
                    }
                    Err(e) => {
                        error.get_or_insert(format!("cannot grade the words: {e}"));
                        true
                    }
                }
            }
            None => options(&request.query) != item.options,
        };
        self.answers
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .push(Answer {
                item: item.id.clone(),
                variant: self.variant.clone(),
                correct: !diverged && answer.as_deref() == Some(item.correct.as_str()),
                answer,
                words,
                diverged,
                error,
            });
        Ok(acted)
    }
}

pub(crate) fn worlds(bundle: &Bundle) -> Result<BTreeMap<String, Arc<BuildingWorld>>, String> {
    bundle
        .buildings
        .iter()
        .map(|(name, b)| {
            BuildingWorld::from_bundle(b, bundle.manifest.robot.footprint_radius_m)
                .map(|w| (name.clone(), Arc::new(w)))
                .map_err(|e| format!("building `{name}`: {e}"))
        })
        .collect()
}

pub(crate) fn runtime() -> Result<tokio::runtime::Runtime, String> {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| format!("cannot start an async runtime: {e}"))
}

fn journal_files(trace: &Path, rel_to: &Path) -> BTreeMap<QKey, (Option<String>, Option<String>)> {
    let mut out = BTreeMap::new();
    let Ok(j) = bumble_memory::trace::read_journal(trace) else {
        return out;
    };
    let rel = |p: &str| -> String {
        let full = trace.join(p);
        full.strip_prefix(rel_to)
            .map(|r| r.to_string_lossy().replace('\\', "/"))
            .unwrap_or_else(|_| full.display().to_string())
    };
    for l in &j.lines {
        if let JournalLine::Prompt(p) = l {
            let key = (p.step, p.stage.clone(), p.parameter.clone());
            let image = p.images.last().map(|s| rel(s));
            let file = p.file.as_deref().map(rel);
            out.insert(key, (image, file));
        }
    }
    out
}

/// Builds a dataset from a suite's trials with the oracle; returns it (also written to
/// `DIR/dataset.json`). `progress` gets one line per trial.
pub fn build(
    bundle: &Bundle,
    suite: &str,
    trials: Vec<TrialPlan>,
    dir: &Path,
    progress: &mut dyn FnMut(&str),
) -> Result<Dataset, String> {
    crate::runner::check_ocr(bundle)?;
    std::fs::create_dir_all(dir.join("trials"))
        .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let worlds = worlds(bundle)?;
    let rt = runtime()?;
    let mut items = Vec::new();
    let mut kept = Vec::new();
    for plan in trials {
        let settings = Settings::resolve(bundle, &plan.variant).map_err(|e| e.to_string())?;
        let world = worlds
            .get(&plan.building)
            .ok_or_else(|| format!("unknown building `{}`", plan.building))?;
        let (mut sim, oracle, handle) = open_sim(bundle, world, &plan)?;
        let recorder = Arc::new(Recorder {
            inner: Arc::new(oracle),
            log: Mutex::new(Vec::new()),
            free_text: free_text(bundle, world, &settings, &handle, &sim.seen),
        });
        let out = dir.join("trials").join(&plan.id);
        if out.exists() {
            std::fs::remove_dir_all(&out).map_err(|e| format!("{}: {e}", out.display()))?;
        }
        let spec = trial_spec(bundle, &plan, settings, &out, &Cancel::new());
        let result = rt.block_on(run_in_sim(
            bundle,
            world,
            &spec,
            &mut sim,
            recorder.clone(),
            &mut |_| {},
        ));
        let success = result.success == Some(true);
        let log = recorder
            .log
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .clone();
        progress(&format!(
            "{} {}: {} questions{}",
            if success { "kept   " } else { "skipped" },
            plan.id,
            log.len(),
            if success {
                String::new()
            } else {
                " (the oracle failed this trial; its labels are not trusted)".into()
            }
        ));
        if !success {
            continue;
        }
        let files = journal_files(&out, dir);
        let clutter = plan
            .perturbations
            .clutter
            .map(|c| c.as_str().to_string())
            .unwrap_or_else(|| "scene".into());
        // the last answer of each question counts (a re-ask replaces the first)
        let mut by_key: BTreeMap<QKey, Recorded> = BTreeMap::new();
        for r in log {
            by_key.insert(r.key.clone(), r);
        }
        for (key, r) in by_key {
            let Some(correct) = r.answer.clone() else {
                continue;
            };
            let (skill, generator) = match &r.query {
                Query::Parameter {
                    skill, generator, ..
                } => (skill.clone(), Some(generator.clone())),
                _ => (correct.clone(), None),
            };
            let (image, prompt) = files.get(&key).cloned().unwrap_or((None, None));
            items.push(Item {
                id: format!(
                    "{}-s{}-{}{}",
                    plan.id,
                    key.0,
                    key.1,
                    key.2.as_ref().map(|p| format!("-{p}")).unwrap_or_default()
                ),
                trial: plan.id.clone(),
                task: plan.task.clone(),
                clutter: clutter.clone(),
                step: key.0,
                stage: key.1.clone(),
                skill,
                parameter: key.2.clone(),
                generator,
                correct,
                options: r.options.clone(),
                segments: r.segments.clone(),
                instruction: plan.instruction.clone(),
                subtask: r.subtask.clone(),
                image,
                prompt,
            });
        }
        kept.push(plan);
    }
    let ds = Dataset {
        suite: suite.to_string(),
        trials: kept,
        items,
    };
    let text = serde_json::to_string_pretty(&ds).map_err(|e| e.to_string())?;
    std::fs::write(dir.join("dataset.json"), text + "\n")
        .map_err(|e| format!("cannot write {}/dataset.json: {e}", dir.display()))?;
    Ok(ds)
}

/// One trial's probing: the answers and the probed decider (still alive, to ask lessons).
pub(crate) struct Probed {
    pub(crate) answers: Vec<Answer>,
    pub(crate) probed: Arc<dyn VlmProvider>,
}

/// Builds the decider under test for one dataset trial.
async fn probed_decider(
    bundle: &Bundle,
    spec: &DeciderSpec,
    plan: &TrialPlan,
    handle: &bumble_sim::SimHandle,
    settings: &Settings,
    ctx: &ProviderContext,
    hook: Option<&DeciderHook>,
) -> Result<Arc<dyn VlmProvider>, String> {
    let predicate = bundle.task(&plan.task).map(|(_, t)| t.success.clone());
    let oracle = || bumble_sim::Oracle::new(handle.clone(), bundle, predicate.clone());
    if let Some(h) = hook {
        return h(plan.clone(), oracle(), handle.clone()).await;
    }
    Ok(match spec {
        DeciderSpec::Oracle => Arc::new(oracle()),
        DeciderSpec::Noisy { p, seed } => Arc::new(Noisy::new(
            Arc::new(oracle().offering_wrong_words()),
            *p,
            seed ^ crate::decider::stable_hash(&plan.id),
        )),
        DeciderSpec::Provider(s) => {
            bumble_vlm::build_provider(s, &settings.vlm, ctx).map_err(|e| e.to_string())?
        }
    })
}

/// Probes the decider on every item of the dataset under one variant; `each` runs after each
/// trial with its answers and the live probed decider (memory collect asks lessons there).
/// `ledger`, when given, counts every call of the probed decider (the batch path counts its
/// own).
#[allow(clippy::too_many_arguments)]
pub(crate) async fn probe_variant(
    bundle: &Bundle,
    ds: &Dataset,
    spec: &DeciderSpec,
    variant: &str,
    out: &Path,
    hook: Option<&DeciderHook>,
    ledger: Option<&Arc<Ledger>>,
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<Probed>, String> {
    if bundle.variant(variant).is_none() {
        return Err(format!("unknown variant `{variant}`"));
    }
    let settings = Settings::resolve(bundle, variant).map_err(|e| e.to_string())?;
    if !settings.flags.set_of_marks
        && let Some(old) = ds.items.iter().find(|i| {
            i.generator.as_deref().and_then(GeneratorKind::from_name)
                == Some(GeneratorKind::Segments)
                && i.segments.is_empty()
        })
    {
        return Err(format!(
            "variant `{variant}` turns Set-of-Mark off: its object answers are words, graded by \
             the segment they resolve to, but item `{}` has no segments recorded (the dataset \
             was built by an older bumble); rebuild it with `bumble dataset build`",
            old.id
        ));
    }
    let worlds = worlds(bundle)?;
    let ctx = ProviderContext::new(&bundle.manifest.vlm);
    let mut all = Vec::new();
    for plan in &ds.trials {
        let items: BTreeMap<QKey, Item> = ds
            .items
            .iter()
            .filter(|i| i.trial == plan.id)
            .map(|i| ((i.step, i.stage.clone(), i.parameter.clone()), i.clone()))
            .collect();
        if items.is_empty() {
            continue;
        }
        let world = worlds
            .get(&plan.building)
            .ok_or_else(|| format!("unknown building `{}`", plan.building))?;
        let (mut sim, oracle, handle) = open_sim(bundle, world, plan)?;
        let mut probed = probed_decider(bundle, spec, plan, &handle, &settings, &ctx, hook).await?;
        if let Some(l) = ledger {
            probed = Arc::new(bumble_vlm::Metered {
                inner: probed,
                ledger: l.clone(),
            });
        }
        let probe = Arc::new(Probe {
            acting: Arc::new(oracle),
            probed: probed.clone(),
            items: items.clone(),
            variant: variant.to_string(),
            answers: Mutex::new(Vec::new()),
            free_text: free_text(bundle, world, &settings, &handle, &sim.seen),
        });
        let trace = out.join(variant).join(&plan.id);
        if trace.exists() {
            std::fs::remove_dir_all(&trace).map_err(|e| format!("{}: {e}", trace.display()))?;
        }
        let tspec = trial_spec(bundle, plan, settings.clone(), &trace, &Cancel::new());
        let _ = run_in_sim(bundle, world, &tspec, &mut sim, probe.clone(), &mut |_| {}).await;
        let mut answers = probe
            .answers
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .clone();
        // items the trial never reached did not reproduce
        for item in items.values() {
            if !answers.iter().any(|a| a.item == item.id) {
                answers.push(Answer {
                    item: item.id.clone(),
                    variant: variant.to_string(),
                    answer: None,
                    words: None,
                    correct: false,
                    diverged: true,
                    error: None,
                });
            }
        }
        let right = answers.iter().filter(|a| a.correct).count();
        progress(&format!(
            "{variant} {}: {right}/{} items right",
            plan.id,
            answers.len()
        ));
        all.push(Probed { answers, probed });
    }
    Ok(all)
}

/// Accuracy of a group of answers.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Acc {
    /// Items graded (diverged ones excluded).
    pub n: u64,
    /// Correct.
    pub correct: u64,
    /// Items that did not reproduce.
    pub diverged: u64,
}

impl Acc {
    fn add(&mut self, a: &Answer) {
        if a.diverged {
            self.diverged += 1;
        } else {
            self.n += 1;
            self.correct += u64::from(a.correct);
        }
    }

    /// `k/n (pct %)`.
    pub fn text(&self) -> String {
        if self.n == 0 {
            return "–".into();
        }
        format!(
            "{}/{} ({:.0} %)",
            self.correct,
            self.n,
            100.0 * self.correct as f64 / self.n as f64
        )
    }

    /// Accuracy in [0, 1] (0 without items).
    pub fn rate(&self) -> f64 {
        if self.n == 0 {
            0.0
        } else {
            self.correct as f64 / self.n as f64
        }
    }
}

/// The dataset evaluation's tables.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DatasetSummary {
    /// The decider.
    pub vlm: String,
    /// Variants in column order.
    pub variants: Vec<String>,
    /// Variant → its column heading (`label` in `bumble.yaml`, else the name).
    pub variant_labels: BTreeMap<String, String>,
    /// "skill / parameter / clutter" → variant → accuracy.
    pub parameters: BTreeMap<String, BTreeMap<String, Acc>>,
    /// correct skill → variant → skill-selection accuracy.
    pub skill_selection: BTreeMap<String, BTreeMap<String, Acc>>,
    /// variant → skill-selection accuracy over all items.
    pub skill_selection_overall: BTreeMap<String, Acc>,
    /// variant → parameter accuracy over all items.
    pub parameters_overall: BTreeMap<String, Acc>,
    /// What the probed decider's calls cost (every billed response, batch calls at the batch
    /// price); `None` before an evaluation fills it in.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cost: Option<LedgerSummary>,
}

/// Tabulates answers; `labels` head the variants' columns (missing: the name).
pub fn summarize(
    ds: &Dataset,
    vlm: &str,
    variants: &[String],
    labels: &BTreeMap<String, String>,
    answers: &[Answer],
) -> DatasetSummary {
    let items: BTreeMap<&str, &Item> = ds.items.iter().map(|i| (i.id.as_str(), i)).collect();
    let mut s = DatasetSummary {
        vlm: vlm.to_string(),
        variants: variants.to_vec(),
        variant_labels: variants
            .iter()
            .map(|v| {
                (
                    v.clone(),
                    labels.get(v).cloned().unwrap_or_else(|| v.clone()),
                )
            })
            .collect(),
        parameters: BTreeMap::new(),
        skill_selection: BTreeMap::new(),
        skill_selection_overall: BTreeMap::new(),
        parameters_overall: BTreeMap::new(),
        cost: None,
    };
    for a in answers {
        let Some(item) = items.get(a.item.as_str()) else {
            continue;
        };
        if item.stage == "skill_selection" {
            s.skill_selection
                .entry(item.skill.clone())
                .or_default()
                .entry(a.variant.clone())
                .or_default()
                .add(a);
            s.skill_selection_overall
                .entry(a.variant.clone())
                .or_default()
                .add(a);
        } else {
            let row = format!(
                "{} / {} / {}",
                item.skill,
                item.parameter.clone().unwrap_or_default(),
                item.clutter
            );
            s.parameters
                .entry(row)
                .or_default()
                .entry(a.variant.clone())
                .or_default()
                .add(a);
            s.parameters_overall
                .entry(a.variant.clone())
                .or_default()
                .add(a);
        }
    }
    s
}

/// The Markdown tables: parameter accuracy (the paper's appendix table) and skill selection.
pub fn table_md(s: &DatasetSummary) -> String {
    let mut o = String::new();
    let head = |o: &mut String, first: &str| {
        let headings: Vec<&str> = s
            .variants
            .iter()
            .map(|v| s.variant_labels.get(v).map(String::as_str).unwrap_or(v))
            .collect();
        let _ = writeln!(o, "| {first} | {} |", headings.join(" | "));
        let _ = writeln!(o, "|---|{}", "---|".repeat(s.variants.len()));
    };
    let cells = |m: Option<&BTreeMap<String, Acc>>| -> String {
        s.variants
            .iter()
            .map(|v| {
                m.and_then(|m| m.get(v))
                    .map(Acc::text)
                    .unwrap_or_else(|| "–".into())
            })
            .collect::<Vec<_>>()
            .join(" | ")
    };
    let _ = writeln!(o, "# Offline skill dataset — {}\n", s.vlm);
    let _ = writeln!(
        o,
        "Parameter accuracy (skill / parameter / distractor level).\n"
    );
    head(&mut o, "skill / parameter / distractors");
    for (row, m) in &s.parameters {
        let _ = writeln!(o, "| {row} | {} |", cells(Some(m)));
    }
    let _ = writeln!(
        o,
        "| **all parameters** | {} |",
        cells(Some(&s.parameters_overall))
    );
    let _ = writeln!(o, "\nSkill-selection accuracy per correct skill.\n");
    head(&mut o, "skill");
    for (row, m) in &s.skill_selection {
        let _ = writeln!(o, "| {row} | {} |", cells(Some(m)));
    }
    let _ = writeln!(
        o,
        "| **all skills** | {} |",
        cells(Some(&s.skill_selection_overall))
    );
    let diverged: u64 = s
        .parameters
        .values()
        .chain(s.skill_selection.values())
        .flat_map(|m| m.values())
        .map(|a| a.diverged)
        .sum();
    if diverged > 0 {
        let _ = writeln!(
            o,
            "\n{diverged} item answer(s) did not reproduce (the bundle changed since the dataset was built) and are not graded."
        );
    }
    o
}

/// Evaluates a decider on a dataset under each variant; writes `answers.jsonl`,
/// `summary.json` (with the cost of every billed call) and `table.md` into `out`.
pub fn evaluate(
    bundle: &Bundle,
    ds_dir: &Path,
    vlm: &str,
    variants: &[String],
    out: &Path,
    hook: Option<&DeciderHook>,
    progress: &mut dyn FnMut(&str),
) -> Result<DatasetSummary, String> {
    let ds = Dataset::read(ds_dir)?;
    let spec = DeciderSpec::parse(vlm)?;
    std::fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let rt = runtime()?;
    let ledger = Arc::new(Ledger::new(bundle.manifest.vlm.prices.clone()));
    let mut answers = Vec::new();
    for v in variants {
        let a = rt.block_on(probe_variant(
            bundle,
            &ds,
            &spec,
            v,
            out,
            hook,
            Some(&ledger),
            progress,
        ))?;
        answers.extend(a.into_iter().flat_map(|p| p.answers));
    }
    write_outputs(bundle, &ds, vlm, variants, &answers, &ledger, out)
}

/// Writes `answers.jsonl`, `summary.json` and `table.md` of an evaluation into `out`.
pub(crate) fn write_outputs(
    bundle: &Bundle,
    ds: &Dataset,
    vlm: &str,
    variants: &[String],
    answers: &[Answer],
    ledger: &Ledger,
    out: &Path,
) -> Result<DatasetSummary, String> {
    let mut lines = String::new();
    for a in answers {
        let _ = writeln!(
            lines,
            "{}",
            serde_json::to_string(a).map_err(|e| e.to_string())?
        );
    }
    let w = |name: &str, text: String| {
        std::fs::write(out.join(name), text)
            .map_err(|e| format!("cannot write {}/{name}: {e}", out.display()))
    };
    w("answers.jsonl", lines)?;
    let mut s = summarize(ds, vlm, variants, &bundle.variant_labels(), answers);
    s.cost = Some(ledger.summary());
    w(
        "summary.json",
        serde_json::to_string_pretty(&s).map_err(|e| e.to_string())? + "\n",
    )?;
    w("table.md", table_md(&s))?;
    Ok(s)
}

/// The lesson a template writes when the VLM draws none.
fn template_lesson(item: &Item, wrong: &str) -> String {
    match &item.parameter {
        Some(p) => format!(
            "When the instruction is \"{}\" and the subtask is \"{}\", the `{p}` of {} is candidate {}, not {wrong}: look again at which candidate really matches the instruction.",
            item.instruction,
            item.subtask.clone().unwrap_or_default(),
            item.skill,
            item.correct
        ),
        None => format!(
            "When the instruction is \"{}\", the right skill here is {}, not {wrong}.",
            item.instruction, item.skill
        ),
    }
}

/// `bumble memory collect`: probes the decider under `variant`; for up to `per_skill` wrong
/// answers per skill, writes a lesson entry (with the item's image) into `memory_dir`.
/// Returns the paths written.
#[allow(clippy::too_many_arguments)]
pub fn collect(
    bundle: &Bundle,
    ds_dir: &Path,
    vlm: &str,
    variant: &str,
    per_skill: usize,
    memory_dir: &Path,
    hook: Option<&DeciderHook>,
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<PathBuf>, String> {
    let ds = Dataset::read(ds_dir)?;
    let spec = DeciderSpec::parse(vlm)?;
    let scratch = ds_dir.join("collect");
    let rt = runtime()?;
    let ledger = Arc::new(Ledger::new(bundle.manifest.vlm.prices.clone()));
    let written = rt.block_on(async {
        let probed = probe_variant(
            bundle,
            &ds,
            &spec,
            variant,
            &scratch,
            hook,
            Some(&ledger),
            progress,
        )
        .await?;
        write_lessons(
            bundle, &ds, ds_dir, &probed, None, variant, per_skill, memory_dir, progress,
        )
        .await
    })?;
    progress(&ledger.summary().to_string());
    Ok(written)
}

/// Writes a lesson for up to `per_skill` wrong answers per skill of `probed` (asked under
/// `variant`) into `memory_dir`; the lesson is asked of `asker` (else of the trial's probed decider), or
/// written from a template when the decider is privileged or cannot write one.
#[allow(clippy::too_many_arguments)]
pub(crate) async fn write_lessons(
    bundle: &Bundle,
    ds: &Dataset,
    ds_dir: &Path,
    probed: &[Probed],
    asker: Option<&Arc<dyn VlmProvider>>,
    variant: &str,
    per_skill: usize,
    memory_dir: &Path,
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<PathBuf>, String> {
    let items: BTreeMap<String, Item> =
        ds.items.iter().map(|i| (i.id.clone(), i.clone())).collect();
    {
        let mut written = Vec::new();
        let mut per: BTreeMap<String, usize> = BTreeMap::new();
        for p in probed {
            for a in p
                .answers
                .iter()
                .filter(|a| !a.correct && !a.diverged && a.error.is_none())
            {
                let Some(item) = items.get(&a.item) else {
                    continue;
                };
                // per skill, whichever stage asked: `--per-skill K` means K lessons about it
                let n = per.entry(item.skill.clone()).or_insert(0);
                if *n >= per_skill {
                    continue;
                }
                *n += 1;
                let wrong = a
                    .answer
                    .clone()
                    .unwrap_or_else(|| "(no valid answer)".into());
                // the item's image as PNG (trace images may be JPEG); a lesson without its
                // image is still written, but the user is told
                let png = match &item.image {
                    None => None,
                    Some(rel) => match bumble_memory::add::read_png(&ds_dir.join(rel)) {
                        Ok(b) => Some(b),
                        Err(e) => {
                            progress(&format!(
                                "warning: {}: its image cannot be kept with the lesson: {e}",
                                item.id
                            ));
                            None
                        }
                    },
                };
                let mut entry = MemoryEntry {
                    stage: item.stage.clone(),
                    skill: Some(item.skill.clone()),
                    parameter: item.parameter.clone(),
                    instruction: item.instruction.clone(),
                    subtask: item.subtask.clone(),
                    image: None,
                    wrong: wrong.clone(),
                    correct: item.correct.clone(),
                    lesson: String::new(),
                };
                let mistake = bumble_memory::add::Mistake {
                    entry: entry.clone(),
                    image: None,
                    outcome: format!(
                        "answered {wrong}; the right answer was {} (offline skill dataset)",
                        item.correct
                    ),
                };
                let asker = asker.unwrap_or(&p.probed);
                entry.lesson = if asker.privileged() {
                    template_lesson(item, &wrong)
                } else {
                    match bumble_memory::add::ask_lesson(
                        bundle,
                        &mistake,
                        png.as_deref(),
                        asker.as_ref(),
                    )
                    .await
                    {
                        Ok(l) => l,
                        Err(e) => {
                            progress(&format!(
                                "warning: {}: {e}; a template lesson was written instead",
                                item.id
                            ));
                            template_lesson(item, &wrong)
                        }
                    }
                };
                let origin = format!(
                    "bumble memory collect, offline skill dataset item {} under {variant}",
                    item.id
                );
                let path =
                    bumble_memory::add::write_entry(memory_dir, entry, png.as_deref(), &origin)
                        .map_err(|e| format!("{}: {e}", item.id))?;
                progress(&format!("wrote {} ({})", path.display(), item.id));
                written.push(path);
            }
        }
        Ok(written)
    }
}
