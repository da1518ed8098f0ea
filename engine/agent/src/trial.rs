//! The loop itself (the paper's §III-B; the journal it writes is in docs/contracts.md): [`run_trial`] runs steps until the `done`
//! primitive runs, the step budget is spent, or an unrecoverable error (the provider failed
//! after its retries, the backend cannot observe, Ctrl-C): an `error` line is journaled and the
//! `end` line is always written. One step is the paper's phases, one method each, in
//! `trial/step.rs`: observe → perceive (`all objects`) → select skill (stage 1) → estimate each
//! parameter (stage 2) → guard → execute → remember (journal + short-term memory) before the
//! next step. This file holds what the phases share: the trial's state (`Loop`), prompt
//! contexts, messages, image encoding and asking with re-asks (`Loop::ask`).
//!
//! Failures of a step (an answer still invalid after `vlm.max_attempts`, no candidates, a guard
//! veto, a failed primitive) are outcomes: recorded, shown in the next prompt, and the loop
//! goes on.

mod step;

use crate::answer::AnswerSpec;
use crate::images::{self, Encoding};
use crate::journal::{Journal, JournalError, step_dir};
use crate::jpeg;
use crate::memory::ShortTermMemory;
use crate::operator::Operator;
use crate::prompt::{CommonCtx, LessonCtx, Prompts, RobotCtx};
use crate::settings::Settings;
use bumble_bundle::Bundle;
use bumble_bundle::registry::Stage;
use bumble_core::vlm::{
    ImagePart, Message, Part, Query, Role, VlmError, VlmProvider, VlmRequest, VlmResponse,
};
use bumble_core::{FailureKind, Judgement, Observation, Perception, RobotBackend, SuccessJudge};
use bumble_memory::{LongTermMemory, Lookup};
use bumble_vlm::{Cancel, Ledger, LedgerSummary};
use bumble_world::BuildingWorld;
use image::RgbImage;
use serde::Serialize;
use serde_json::{Map, Value, json};
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

/// The stage-1 perception query.
pub const STAGE1_QUERY: &str = "all objects";

/// One trial to run.
#[derive(Debug, Clone)]
pub struct TrialSpec {
    /// The user's instruction.
    pub instruction: String,
    /// The task id, when the instruction comes from a task.
    pub task_id: Option<String>,
    /// Building name.
    pub building: String,
    /// Scene name (journaled; the backend was built with it).
    pub scene: String,
    /// Seed (journaled; the backend was built with it).
    pub seed: u64,
    /// The resolved variant and manifest settings.
    pub settings: Settings,
    /// The step budget.
    pub max_steps: u32,
    /// The trace folder.
    pub out_dir: PathBuf,
    /// Cancellation (Ctrl-C); shared with the VLM providers.
    pub cancel: Cancel,
}

/// Why a trial ended.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case", tag = "kind", content = "message")]
pub enum EndReason {
    /// The VLM selected the `done` skill and it ran.
    Done,
    /// The step budget was spent.
    StepBudget,
    /// An unrecoverable error.
    Error(String),
    /// Cancelled (SIGINT/SIGTERM).
    Cancelled,
    /// `vlm.repeat_failure_limit` consecutive steps failed the same way.
    RepeatingFailure(String),
}

/// The result of a trial.
#[derive(Debug, Clone, Serialize)]
pub struct TrialResult {
    /// The judge's verdict; None without a judge.
    pub success: Option<bool>,
    /// Why the trial ended, in words.
    pub reason: String,
    /// Why the trial ended.
    pub end: EndReason,
    /// The judge's full verdict.
    pub judgement: Option<Judgement>,
    /// Steps taken.
    pub steps: u32,
    /// VLM usage and cost.
    pub usage: LedgerSummary,
    /// The trace folder.
    pub out_dir: PathBuf,
    /// `report.html`, when it could be written.
    pub report: Option<PathBuf>,
    /// Problems that did not stop the trial (report not written, …).
    pub warnings: Vec<String>,
}

/// What the CLI prints as each step ends.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepEvent {
    /// Step number, from 1.
    pub step: u32,
    /// The subtask (None when stage 1 gave no valid answer).
    pub subtask: Option<String>,
    /// The skill.
    pub skill: Option<String>,
    /// Parameters: name → candidate id.
    pub params: BTreeMap<String, String>,
    /// Parameters: name → what the chosen id means, where the id alone does not say
    /// (`kitchen_3` for landmark `K`, `soda can, 0.64 m` for object `2`).
    pub meanings: BTreeMap<String, String>,
    /// Whether the call succeeded.
    pub success: bool,
    /// Why not.
    pub reason: Option<String>,
    /// Why not, as a code.
    pub failure: Option<FailureKind>,
}

/// An error that ends the trial.
#[derive(Debug)]
struct Fatal {
    /// What happened, for the journal's `error` line and the end reason.
    message: String,
    /// Whether the trial was cancelled (Ctrl-C, SIGTERM) rather than failed.
    cancelled: bool,
}

impl Fatal {
    fn new(msg: impl Into<String>) -> Fatal {
        Fatal {
            message: msg.into(),
            cancelled: false,
        }
    }
    /// Cancelled, with the reason the canceller gave (`interrupted (Ctrl-C)`,
    /// `terminated (SIGTERM)`).
    fn cancelled(cancel: &Cancel) -> Fatal {
        Fatal {
            message: cancel.reason(),
            cancelled: true,
        }
    }
}

impl From<JournalError> for Fatal {
    fn from(e: JournalError) -> Fatal {
        Fatal::new(format!("cannot write the trace: {e}"))
    }
}

/// A response as the journal stores it: its parsed `json` is left out when it is exactly the
/// JSON of its `text` (replay and the report parse the text again), so an answer is stored
/// once, not twice.
fn journaled_response(response: &VlmResponse) -> Value {
    let mut v = json!(response);
    let derivable = response.json.as_ref().is_some_and(|j| {
        serde_json::from_str::<Value>(response.text.trim()).is_ok_and(|t| &t == j)
    });
    if derivable && let Some(o) = v.as_object_mut() {
        o.remove("json");
    }
    v
}

/// The longest excerpt of an invalid answer sent back with a re-ask.
pub const REASK_EXCERPT_CHARS: usize = 2000;

/// An invalid answer as it goes back to the model in a re-ask: redacted, then at most
/// [`REASK_EXCERPT_CHARS`] characters, saying how long it was when cut.
fn reask_excerpt(text: &str) -> String {
    let n = text.chars().count();
    let mut out = bumble_core::secrets::redacted_excerpt(text, REASK_EXCERPT_CHARS);
    if n > REASK_EXCERPT_CHARS {
        out.push_str(&format!(
            "\n[answer cut to {REASK_EXCERPT_CHARS} of {n} characters]"
        ));
    }
    out
}

/// The outcome of asking one question.
enum Asked {
    Valid(Map<String, Value>),
    Invalid(String),
}

/// What a trial runs on: the bundle and its building, the trial's own spec, the robot,
/// perception, the decider and long-term memory.
pub struct TrialParts<'a> {
    /// The bundle (skills, prompts, settings).
    pub bundle: &'a Bundle,
    /// The building of the trial, at run time.
    pub world: &'a BuildingWorld,
    /// The trial: instruction, budget, settings, trace folder.
    pub spec: &'a TrialSpec,
    /// The robot.
    pub backend: &'a mut dyn RobotBackend,
    /// The robot's perception.
    pub perception: &'a mut dyn Perception,
    /// The decider (a VLM provider or the oracle).
    pub vlm: Arc<dyn VlmProvider>,
    /// The lessons the prompts may show.
    pub ltm: &'a LongTermMemory,
}

struct Loop<'a> {
    /// What the trial runs on.
    on: TrialParts<'a>,
    prompts: Prompts,
    journal: Journal,
    ledger: Ledger,
    memory: ShortTermMemory,
    encoding: Encoding,
    /// The images encoded this step: the same pixels again at the same size (a parameter
    /// image equal to the stage-1 view, the view without marks equal to the frame) reuse the
    /// bytes instead of a second resize and encode, and an image that differs from one of them
    /// only in places (the frame with marks) re-encodes only the JPEG bands that differ.
    step_images: Vec<StepImage>,
    skill_names: Vec<String>,
    /// The building directory every prompt shows (built once: it never changes in a trial).
    building: crate::prompt::BuildingCtx,
    last_subtask: String,
    /// The last step's failure and how many steps in a row failed that way.
    repeat: Option<(String, u32)>,
    /// Set when the repeat limit is reached: the trial ends after this step.
    repeating: Option<String>,
    /// Who approves each call before it runs (None: nobody is asked).
    operator: Option<&'a mut dyn Operator>,
    /// The floors whose map picture is in the trace already.
    maps: std::collections::BTreeSet<i32>,
}

/// One image encoded this step.
struct StepImage {
    /// The pixels given to encode (shared with the caller: not a copy).
    source: Arc<RgbImage>,
    /// The pixels encoded, when they were downscaled from `source`.
    fitted: Option<RgbImage>,
    /// The encoded image.
    part: ImagePart,
    /// Its JPEG bands (none for PNG).
    layout: Option<jpeg::Layout>,
}

enum StepEnd {
    Continue,
    Done,
}

/// Runs one trial and writes its trace folder (journal, prompts, images, `report.html`);
/// `operator`, when given, approves or vetoes each call before it runs ([`crate::operator`];
/// `bumble run --confirm`, the console, a resumed trial's recorded verdicts).
/// Never panics on bad input: every problem ends up in the result and the journal.
pub async fn run_trial<'a>(
    parts: TrialParts<'a>,
    judge: Option<&mut dyn SuccessJudge>,
    events: &mut dyn FnMut(&StepEvent),
    operator: Option<&'a mut dyn Operator>,
) -> TrialResult {
    let spec = parts.spec;
    let started = Instant::now();
    let ledger = Ledger::new(spec.settings.vlm.prices.clone());
    let failed = |msg: String, ledger: &Ledger| TrialResult {
        success: None,
        reason: msg.clone(),
        end: EndReason::Error(msg),
        judgement: None,
        steps: 0,
        usage: ledger.summary(),
        out_dir: spec.out_dir.clone(),
        report: None,
        warnings: Vec::new(),
    };
    let mut lp = match Loop::open(parts, ledger, operator) {
        Ok(lp) => lp,
        Err((msg, ledger)) => return failed(msg, &ledger),
    };
    let mut warnings = Vec::new();

    let mut steps = 0;
    let mut end = EndReason::StepBudget;
    for step in 1..=spec.max_steps {
        if spec.cancel.is_cancelled() {
            end = EndReason::Cancelled;
            let _ = lp.journal.line(
                "error",
                json!({"step": step, "message": spec.cancel.reason()}),
            );
            break;
        }
        steps = step;
        match lp.step(step, events).await {
            Ok(StepEnd::Continue) => {
                if let Some(msg) = lp.repeating.take() {
                    let _ = lp
                        .journal
                        .line("error", json!({"step": step, "message": msg}));
                    end = EndReason::RepeatingFailure(msg);
                    break;
                }
            }
            Ok(StepEnd::Done) => {
                end = EndReason::Done;
                break;
            }
            Err(Fatal {
                message: msg,
                cancelled,
            }) => {
                let _ = lp
                    .journal
                    .line("error", json!({"step": step, "message": msg}));
                end = if cancelled {
                    EndReason::Cancelled
                } else {
                    EndReason::Error(msg)
                };
                break;
            }
        }
    }
    let judgement = judge.map(|j| j.judge());
    let reason = match &end {
        EndReason::Done => format!("the VLM selected done at step {steps}"),
        EndReason::StepBudget => format!("the step budget of {} steps was spent", spec.max_steps),
        EndReason::Error(m) => format!("stopped by an error: {m}"),
        EndReason::Cancelled => spec.cancel.reason(),
        EndReason::RepeatingFailure(m) => m.clone(),
    };
    let usage = lp.ledger.summary();
    let success = judgement.as_ref().map(|j| j.success);
    let kind = match &end {
        EndReason::Done => "done",
        EndReason::StepBudget => "step_budget",
        EndReason::Error(_) => "error",
        EndReason::Cancelled => "cancelled",
        EndReason::RepeatingFailure(_) => "repeating_failure",
    };
    if let Err(e) = lp.journal.line(
        "end",
        json!({"success": success, "kind": kind, "reason": reason, "judgement": judgement, "steps": steps,
            "usage": usage, "ms": started.elapsed().as_millis() as u64}),
    ) {
        warnings.push(format!("cannot write the end line: {e}"));
    }
    let report = match bumble_memory::report::write_report(&spec.out_dir) {
        Ok(p) => Some(p),
        Err(e) => {
            warnings.push(format!("report.html not written: {e}"));
            None
        }
    };
    TrialResult {
        success,
        reason,
        end,
        judgement,
        steps,
        usage,
        out_dir: spec.out_dir.clone(),
        report,
        warnings,
    }
}

/// The loop one step at a time, for benchmarks and tools that drive the steps themselves
/// (the step benchmark measures [`Stepper::step`]): the same trace folder, journal, prompts,
/// short-term memory and phases as [`run_trial`], without the step budget, the judge, the
/// `end` line or `report.html`.
pub struct Stepper<'a> {
    lp: Loop<'a>,
    next: u32,
}

impl<'a> Stepper<'a> {
    /// Opens the trace folder and writes the `start` line, as [`run_trial`] does.
    pub fn start(parts: TrialParts<'a>) -> Result<Stepper<'a>, String> {
        let ledger = Ledger::new(parts.spec.settings.vlm.prices.clone());
        let lp = Loop::open(parts, ledger, None).map_err(|(msg, _)| msg)?;
        Ok(Stepper { lp, next: 1 })
    }

    /// Runs the next step through every phase; true when the `done` primitive ran. An error
    /// ends the trial in [`run_trial`] (it is journaled there; here it is only returned).
    pub async fn step(&mut self, events: &mut dyn FnMut(&StepEvent)) -> Result<bool, String> {
        let step = self.next;
        self.next += 1;
        match self.lp.step(step, events).await {
            Ok(StepEnd::Done) => Ok(true),
            Ok(StepEnd::Continue) => Ok(false),
            Err(f) => Err(f.message),
        }
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u32 {
        self.next - 1
    }
}

fn robot_ctx(obs: &Observation) -> RobotCtx {
    RobotCtx::from_state(&obs.state)
}

fn round2(v: Option<f64>) -> Option<f64> {
    v.map(|d| (d * 100.0).round() / 100.0)
}

impl<'a> Loop<'a> {
    /// The trace folder, prompts and encoding of a trial, its `start` line written.
    fn open(
        on: TrialParts<'a>,
        ledger: Ledger,
        operator: Option<&'a mut dyn Operator>,
    ) -> Result<Loop<'a>, (String, Ledger)> {
        let (bundle, spec) = (on.bundle, on.spec);
        let journal = match Journal::create(&spec.out_dir) {
            Ok(j) => j,
            Err(e) => return Err((format!("cannot create the trace folder: {e}"), ledger)),
        };
        let prompts = match Prompts::from_bundle(bundle) {
            Ok(p) => p,
            Err(e) => return Err((e, ledger)),
        };
        let encoding = match Encoding::from_setting(&spec.settings.vlm.image_format) {
            Ok(e) => e,
            Err(e) => return Err((e, ledger)),
        };
        let mut lp = Loop {
            on,
            prompts,
            journal,
            ledger,
            memory: ShortTermMemory::new(),
            encoding,
            step_images: Vec::new(),
            skill_names: bundle.skills.iter().map(|s| s.name.clone()).collect(),
            building: crate::prompt::BuildingCtx::from_bundle(bundle, &spec.building),
            last_subtask: String::new(),
            repeat: None,
            repeating: None,
            operator,
            maps: std::collections::BTreeSet::new(),
        };
        if let Err(e) = lp.start_line() {
            return Err((format!("cannot write the trace: {e}"), lp.ledger));
        }
        Ok(lp)
    }

    fn start_line(&mut self) -> Result<(), JournalError> {
        let s = &self.on.spec.settings;
        self.journal.line(
            "start",
            json!({
                "task": self.on.spec.task_id.clone().unwrap_or_else(|| self.on.spec.instruction.clone()),
                "task_id": self.on.spec.task_id,
                "instruction": self.on.spec.instruction,
                "building": self.on.spec.building,
                "scene": self.on.spec.scene,
                "seed": self.on.spec.seed,
                "variant": s.variant,
                "settings": {
                    "long_term_memory": s.flags.long_term_memory,
                    "images": s.flags.images,
                    "chain_of_thought": s.flags.chain_of_thought,
                    "set_of_marks": s.flags.set_of_marks,
                    "history_images": s.memory.history_images,
                    "history_steps": s.memory.history_steps,
                    "max_attempts": s.vlm.max_attempts,
                },
                "vlm": self.on.vlm.label(),
                "privileged": self.on.vlm.privileged(),
                "robot": self.on.backend.label(),
                "robot_settings": self.on.backend.settings(),
                "perception": self.on.perception.label(),
                "max_steps": self.on.spec.max_steps,
                "bumble_version": env!("CARGO_PKG_VERSION"),
                "journal_format": crate::journal::JOURNAL_FORMAT,
            }),
        )
    }

    /// The first time the robot observes on `floor`, its map picture goes into the trace
    /// (`maps/floor_<n>.png`, encoded once per world) with a `map` line saying how map
    /// coordinates fall on it, so the console and the report draw the path on the real map.
    /// A floor the world has no picture of is skipped: the pages then draw the path alone.
    fn journal_map(&mut self, floor: i32) -> Result<(), Fatal> {
        if !self.maps.insert(floor) {
            return Ok(());
        }
        let Some(pic) = self.on.world.map_picture(floor) else {
            return Ok(());
        };
        let rel = format!("maps/floor_{floor}.png");
        let rel = self.journal.file(&rel, &pic.png)?;
        let name = self.on.world.floor(floor).and_then(|f| f.name.clone());
        self.journal.line(
            "map",
            json!({"floor": floor, "name": name, "image": rel,
                "size_px": [pic.width_px, pic.height_px], "to_px": pic.to_px}),
        )?;
        Ok(())
    }

    fn lessons(
        &self,
        stage: Stage,
        skill: Option<&str>,
        parameter: Option<&str>,
        subtask: &str,
    ) -> Vec<LessonCtx> {
        if !self.on.spec.settings.flags.long_term_memory {
            return Vec::new();
        }
        self.on
            .ltm
            .retrieve(
                &Lookup {
                    stage: stage.as_str(),
                    skill,
                    parameter,
                    instruction: &self.on.spec.instruction,
                    subtask,
                },
                self.on.spec.settings.memory.top_k,
            )
            .into_iter()
            .map(LessonCtx::from_entry)
            .collect()
    }

    fn common(
        &self,
        obs: &Observation,
        step: u32,
        scene_description: String,
        lessons: Vec<LessonCtx>,
    ) -> CommonCtx {
        let f = self.on.spec.settings.flags;
        CommonCtx {
            instruction: self.on.spec.instruction.clone(),
            robot: robot_ctx(obs),
            building: self.building.clone(),
            chain_of_thought: f.chain_of_thought,
            images: f.images,
            set_of_marks: f.set_of_marks,
            scene_description,
            lessons,
            step,
            cache_break: bumble_bundle::registry::CACHE_BREAK,
        }
    }

    /// An image as it is sent: fitted to `vlm.image_max_side_px`, encoded once in the sent
    /// format, and those same bytes written to the trace.
    fn encode(&mut self, img: &Arc<RgbImage>, rel_stem: &str) -> Result<ImagePart, Fatal> {
        let max_side_px = self.on.spec.settings.vlm.image_max_side_px;
        self.encode_once(img, max_side_px, rel_stem)
    }

    /// An image encoded at its own size, written to the trace.
    fn encode_as_is(&mut self, img: &Arc<RgbImage>, rel_stem: &str) -> Result<ImagePart, Fatal> {
        self.encode_once(img, 0, rel_stem)
    }

    /// `img` fitted to `max_side_px` (0: as is), encoded and written to the trace. Pixels already
    /// encoded this step at the same size are neither resized nor encoded again: their bytes
    /// (shared) are written under the new name. Otherwise the image encoded this step at the
    /// same size that shares the most JPEG bands with it is the base its unchanged bands are
    /// copied from.
    fn encode_once(
        &mut self,
        img: &Arc<RgbImage>,
        max_side_px: u32,
        rel_stem: &str,
    ) -> Result<ImagePart, Fatal> {
        let rel = format!("{rel_stem}.{}", self.encoding.extension());
        let (w, h) = img.dimensions();
        let size = images::fitted_size(w, h, max_side_px);
        let known = self.step_images.iter().find(|si| {
            (si.part.width_px, si.part.height_px) == size
                && (Arc::ptr_eq(&si.source, img)
                    || (si.source.dimensions() == img.dimensions()
                        && si.source.as_raw() == img.as_raw()))
        });
        let part = match known {
            Some(si) => ImagePart {
                trace_path: Some(rel.clone()),
                ..si.part.clone()
            },
            None => {
                let fitted = images::fit(img, max_side_px).map_err(Fatal::new)?;
                let mut bases: Vec<jpeg::Base<'_>> = self
                    .step_images
                    .iter()
                    .filter_map(|si| {
                        let layout = si.layout.as_ref()?;
                        let pixels = si.fitted.as_ref().unwrap_or(si.source.as_ref());
                        (pixels.dimensions() == size).then(|| jpeg::Base {
                            pixels,
                            bytes: si.part.data.as_slice(),
                            layout,
                        })
                    })
                    .collect();
                // scored only when there is a choice: the encode compares the bands itself
                let base = if bases.len() > 1 {
                    bases
                        .iter()
                        .copied()
                        .max_by_key(|b| jpeg::shared_bands(&fitted, b))
                } else {
                    bases.pop()
                };
                let (part, layout) =
                    images::encode_reusing(&fitted, self.encoding, Some(rel.clone()), base)
                        .map_err(Fatal::new)?;
                let fitted = match fitted {
                    Cow::Owned(f) => Some(f),
                    Cow::Borrowed(_) => None,
                };
                self.step_images.push(StepImage {
                    source: Arc::clone(img),
                    fitted,
                    part: part.clone(),
                    layout,
                });
                part
            }
        };
        self.journal.file(&rel, &part.data)?;
        Ok(part)
    }

    /// System + user messages: the rendered text, then captioned images. Where the template
    /// wrote `{{ cache_break }}` the text is split and a [`Part::CacheBreak`] marks the end of
    /// the static prefix (the same bytes every step), so the parts that change come after it;
    /// `images_static` images (the landmark tiles of a floor) go before the mark, into the
    /// prefix.
    fn messages(
        &self,
        system: String,
        text: String,
        images: Vec<(String, ImagePart)>,
        images_static: bool,
    ) -> Vec<Message> {
        let mut image_parts = Vec::new();
        if self.on.spec.settings.flags.images {
            for (caption, img) in images {
                image_parts.push(Part::Text {
                    text: format!("[{caption}]"),
                });
                image_parts.push(Part::Image(img));
            }
        }
        let mut parts = Vec::new();
        match text.split_once(bumble_bundle::registry::CACHE_BREAK) {
            Some((head, tail)) => {
                parts.push(Part::Text {
                    text: head.trim_end().to_string(),
                });
                if images_static {
                    parts.append(&mut image_parts);
                }
                parts.push(Part::CacheBreak);
                parts.push(Part::Text {
                    text: tail
                        .replace(bumble_bundle::registry::CACHE_BREAK, "")
                        .trim_start()
                        .to_string(),
                });
            }
            None => parts.push(Part::Text { text }),
        }
        parts.append(&mut image_parts);
        vec![
            Message::text(Role::System, system),
            Message {
                role: Role::User,
                parts,
            },
        ]
    }

    fn write_prompt(
        &self,
        step: u32,
        stem: &str,
        system: &str,
        text: &str,
    ) -> Result<String, Fatal> {
        let rel = format!("{}/{stem}.txt", step_dir(step));
        let text = text.replace(bumble_bundle::registry::CACHE_BREAK, "");
        let body = format!("=== system ===\n{system}\n=== user ===\n{text}");
        Ok(self.journal.file(&rel, body.as_bytes())?)
    }

    #[allow(clippy::too_many_arguments)]
    async fn ask(
        &mut self,
        step: u32,
        stage: Stage,
        parameter: Option<&str>,
        mut messages: Vec<Message>,
        spec: &AnswerSpec,
        query: Query,
    ) -> Result<Asked, Fatal> {
        let v = &self.on.spec.settings.vlm;
        let max_attempts = v.max_attempts.max(1);
        let mut last_error = String::new();
        for attempt in 1..=max_attempts {
            let request = VlmRequest {
                messages: messages.clone(),
                schema: spec.schema.clone(),
                schema_name: spec.name.clone(),
                temperature: v.temperature,
                max_tokens: v.max_tokens,
                seed: v.seed,
                query: query.clone(),
            };
            if self.on.spec.cancel.is_cancelled() {
                return Err(Fatal::cancelled(&self.on.spec.cancel));
            }
            let result: Result<VlmResponse, VlmError> = tokio::select! {
                r = self.on.vlm.complete(&request) => r,
                () = self.on.spec.cancel.cancelled() => Err(VlmError::Cancelled),
            };
            let response = match result {
                Ok(r) => r,
                Err(e) => {
                    self.journal.line(
                        "vlm",
                        json!({"step": step, "stage": stage.as_str(), "parameter": parameter, "attempt": attempt,
                            "query": query, "response": Value::Null, "valid": false, "error": e.to_string()}),
                    )?;
                    // Whatever the provider billed (an answer cut off or refused, the 200s it
                    // retried) is counted, whatever happens next.
                    self.ledger.record_error(&e);
                    return match e {
                        VlmError::Cancelled => Err(Fatal::cancelled(&self.on.spec.cancel)),
                        // A complete answer that cannot be used (cut off at max_tokens,
                        // refused, withheld, past the context window): asking the same again
                        // gets the same bill, so the question ends here, a recorded failure
                        // naming the reason.
                        VlmError::BadResponse { message, .. } => Ok(Asked::Invalid(format!(
                            "the VLM {} gave no usable answer: {message}",
                            self.on.vlm.label()
                        ))),
                        e => Err(Fatal::new(format!(
                            "the VLM {} failed: {e}",
                            self.on.vlm.label()
                        ))),
                    };
                }
            };
            self.ledger.record(&response);
            let checked = spec.check(&response);
            // the trial's cost so far, for the console's running total
            let so_far = self.ledger.summary();
            self.journal.line(
                "vlm",
                json!({"step": step, "stage": stage.as_str(), "parameter": parameter, "attempt": attempt,
                    "query": query, "response": journaled_response(&response), "valid": checked.is_ok(),
                    "error": checked.as_ref().err(), "trial_cost_usd": so_far.priced_cost_usd,
                    "trial_cost_unpriced": so_far.unpriced}),
            )?;
            match checked {
                Ok(answer) => return Ok(Asked::Valid(answer)),
                Err(e) => {
                    // The invalid answer goes back bounded (secrets redacted first): a runaway
                    // answer must not make every re-ask as large as itself.
                    messages.push(Message::text(
                        Role::Assistant,
                        reask_excerpt(&response.text),
                    ));
                    messages.push(Message::text(
                        Role::User,
                        format!(
                            "Your answer is invalid: {e}\nAnswer again with exactly one JSON object that satisfies the schema (keys: {}).",
                            spec.schema["required"]
                                .as_array()
                                .map(|a| a.iter().filter_map(Value::as_str).collect::<Vec<_>>().join(", "))
                                .unwrap_or_default()
                        ),
                    ));
                    last_error = e;
                }
            }
        }
        Ok(Asked::Invalid(format!(
            "no valid answer after {max_attempts} attempt(s): {last_error}"
        )))
    }
}
