//! The loop itself (DESIGN.md "The decision loop"). Each step: observe → perceive (`all
//! objects`) → stage 1 (subtask + skill) → stage 2 (each parameter in declared order: generator,
//! annotated image, question) → guards → execute → remember (journal + short-term memory)
//! before the next step. The trial ends when the `done` primitive runs, when the step budget is
//! spent, or on an unrecoverable error (the provider failed after its retries, the backend
//! cannot observe, Ctrl-C): an `error` line is journaled and the `end` line is always written.
//!
//! Failures of a step (an answer still invalid after `vlm.max_attempts`, no candidates, a guard
//! veto, a failed primitive) are outcomes: recorded, shown in the next prompt, and the loop
//! goes on.

use crate::answer::{AnswerSpec, string_field};
use crate::executor::build_call;
use crate::generators::{self, Candidate, GenContext, StepCache, TrialCache, segments};
use crate::guards;
use crate::images::{self, Encoding};
use crate::journal::{Journal, JournalError, file_safe, step_dir};
use crate::memory::{ShortTermMemory, StepRecord};
use crate::prompt::{
    CandidateCtx, CommonCtx, LessonCtx, MarkCtx, ParamCtx, ParamInfoCtx, Prompts, RobotCtx,
    SkillCtx, Stage1Ctx,
};
use crate::settings::Settings;
use bumble_bundle::Bundle;
use bumble_bundle::model::Skill;
use bumble_bundle::registry::{self, Stage};
use bumble_core::vlm::{
    CandidateInfo, ImagePart, Message, Part, Query, Role, VlmError, VlmProvider, VlmRequest,
    VlmResponse,
};
use bumble_core::{
    FailureKind, Judgement, Observation, Outcome, Perception, RobotBackend, SuccessJudge,
};
use bumble_memory::LongTermMemory;
use bumble_vlm::{Cancel, Ledger, LedgerSummary};
use bumble_world::BuildingWorld;
use image::RgbImage;
use serde::Serialize;
use serde_json::{Map, Value, json};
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
    /// Cancelled (Ctrl-C).
    Cancelled,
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
    /// Whether the call succeeded.
    pub success: bool,
    /// Why not.
    pub reason: Option<String>,
    /// Why not, as a code.
    pub failure: Option<FailureKind>,
}

/// An error that ends the trial.
#[derive(Debug)]
struct Fatal(String, bool);

impl Fatal {
    fn new(msg: impl Into<String>) -> Fatal {
        Fatal(msg.into(), false)
    }
    fn cancelled() -> Fatal {
        Fatal("cancelled (Ctrl-C)".into(), true)
    }
}

impl From<JournalError> for Fatal {
    fn from(e: JournalError) -> Fatal {
        Fatal::new(format!("cannot write the trace: {e}"))
    }
}

/// The outcome of asking one question.
enum Asked {
    Valid(Map<String, Value>),
    Invalid(String),
}

struct Loop<'a> {
    bundle: &'a Bundle,
    world: &'a BuildingWorld,
    spec: &'a TrialSpec,
    backend: &'a mut dyn RobotBackend,
    perception: &'a mut dyn Perception,
    vlm: Arc<dyn VlmProvider>,
    ltm: &'a LongTermMemory,
    prompts: Prompts,
    journal: Journal,
    ledger: Ledger,
    memory: ShortTermMemory,
    trial_cache: TrialCache,
    encoding: Encoding,
    skill_names: Vec<String>,
    last_subtask: String,
}

enum StepEnd {
    Continue,
    Done,
}

/// Runs one trial and writes its trace folder (journal, prompts, images, `report.html`).
/// Never panics on bad input: every problem ends up in the result and the journal.
#[allow(clippy::too_many_arguments)]
pub async fn run_trial(
    bundle: &Bundle,
    world: &BuildingWorld,
    spec: &TrialSpec,
    backend: &mut dyn RobotBackend,
    perception: &mut dyn Perception,
    vlm: Arc<dyn VlmProvider>,
    judge: Option<&mut dyn SuccessJudge>,
    ltm: &LongTermMemory,
    events: &mut dyn FnMut(&StepEvent),
) -> TrialResult {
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
    let journal = match Journal::create(&spec.out_dir) {
        Ok(j) => j,
        Err(e) => return failed(format!("cannot create the trace folder: {e}"), &ledger),
    };
    let prompts = match Prompts::from_bundle(bundle) {
        Ok(p) => p,
        Err(e) => return failed(e, &ledger),
    };
    let encoding = match Encoding::from_setting(&spec.settings.vlm.image_format) {
        Ok(e) => e,
        Err(e) => return failed(e, &ledger),
    };
    let mut lp = Loop {
        bundle,
        world,
        spec,
        backend,
        perception,
        vlm,
        ltm,
        prompts,
        journal,
        ledger,
        memory: ShortTermMemory::new(),
        trial_cache: TrialCache::default(),
        encoding,
        skill_names: bundle.skills.iter().map(|s| s.name.value.clone()).collect(),
        last_subtask: String::new(),
    };
    let mut warnings = Vec::new();
    if let Err(e) = lp.start_line() {
        return failed(format!("cannot write the trace: {e}"), &lp.ledger);
    }

    let mut steps = 0;
    let mut end = EndReason::StepBudget;
    for step in 1..=spec.max_steps {
        if spec.cancel.is_cancelled() {
            end = EndReason::Cancelled;
            let _ = lp.journal.line(
                "error",
                json!({"step": step, "message": "cancelled (Ctrl-C)"}),
            );
            break;
        }
        steps = step;
        match lp.step(step, events).await {
            Ok(StepEnd::Continue) => {}
            Ok(StepEnd::Done) => {
                end = EndReason::Done;
                break;
            }
            Err(Fatal(msg, cancelled)) => {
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
        EndReason::Cancelled => "cancelled (Ctrl-C)".to_string(),
    };
    let usage = lp.ledger.summary();
    let success = judgement.as_ref().map(|j| j.success);
    if let Err(e) = lp.journal.line(
        "end",
        json!({"success": success, "reason": reason, "judgement": judgement, "steps": steps, "usage": usage,
            "ms": started.elapsed().as_millis() as u64}),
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

fn robot_ctx(obs: &Observation) -> RobotCtx {
    RobotCtx::from_state(&obs.state)
}

fn round2(v: Option<f64>) -> Option<f64> {
    v.map(|d| (d * 100.0).round() / 100.0)
}

impl Loop<'_> {
    fn start_line(&mut self) -> Result<(), JournalError> {
        let s = &self.spec.settings;
        self.journal.line(
            "start",
            json!({
                "task": self.spec.task_id.clone().unwrap_or_else(|| self.spec.instruction.clone()),
                "task_id": self.spec.task_id,
                "instruction": self.spec.instruction,
                "building": self.spec.building,
                "scene": self.spec.scene,
                "seed": self.spec.seed,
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
                "vlm": self.vlm.label(),
                "privileged": self.vlm.privileged(),
                "robot": self.backend.label(),
                "perception": self.perception.label(),
                "max_steps": self.spec.max_steps,
                "bumble_version": env!("CARGO_PKG_VERSION"),
            }),
        )
    }

    fn lessons(
        &self,
        stage: Stage,
        skill: Option<&str>,
        parameter: Option<&str>,
        subtask: &str,
    ) -> Vec<LessonCtx> {
        if !self.spec.settings.flags.long_term_memory {
            return Vec::new();
        }
        self.ltm
            .retrieve(
                stage.as_str(),
                skill,
                parameter,
                &self.spec.instruction,
                subtask,
                self.spec.settings.memory.top_k,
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
        let f = self.spec.settings.flags;
        CommonCtx {
            instruction: self.spec.instruction.clone(),
            robot: robot_ctx(obs),
            chain_of_thought: f.chain_of_thought,
            images: f.images,
            set_of_marks: f.set_of_marks,
            scene_description,
            lessons,
            step,
        }
    }

    fn encode(&self, img: &RgbImage, rel_stem: &str) -> Result<ImagePart, Fatal> {
        let rel = format!("{rel_stem}.{}", self.encoding.extension());
        let part = images::encode(img, self.encoding, Some(rel.clone())).map_err(Fatal::new)?;
        self.journal.file(&rel, &part.data)?;
        Ok(part)
    }

    /// System + user messages: the rendered text, then captioned images.
    fn messages(
        &self,
        system: String,
        text: String,
        images: Vec<(String, ImagePart)>,
    ) -> Vec<Message> {
        let mut parts = vec![Part::Text { text }];
        if self.spec.settings.flags.images {
            for (caption, img) in images {
                parts.push(Part::Text {
                    text: format!("[{caption}]"),
                });
                parts.push(Part::Image(img));
            }
        }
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
        let v = &self.spec.settings.vlm;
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
            if self.spec.cancel.is_cancelled() {
                return Err(Fatal::cancelled());
            }
            let result: Result<VlmResponse, VlmError> = tokio::select! {
                r = self.vlm.complete(&request) => r,
                () = self.spec.cancel.cancelled() => Err(VlmError::Cancelled),
            };
            let response = match result {
                Ok(r) => r,
                Err(e) => {
                    self.journal.line(
                        "vlm",
                        json!({"step": step, "stage": stage.as_str(), "parameter": parameter, "attempt": attempt,
                            "query": query, "response": Value::Null, "valid": false, "error": e.to_string()}),
                    )?;
                    return Err(match e {
                        VlmError::Cancelled => Fatal::cancelled(),
                        e => Fatal::new(format!("the VLM {} failed: {e}", self.vlm.label())),
                    });
                }
            };
            self.ledger.record(&response);
            let checked = spec.check(&response);
            self.journal.line(
                "vlm",
                json!({"step": step, "stage": stage.as_str(), "parameter": parameter, "attempt": attempt,
                    "query": query, "response": response, "valid": checked.is_ok(),
                    "error": checked.as_ref().err()}),
            )?;
            match checked {
                Ok(answer) => return Ok(Asked::Valid(answer)),
                Err(e) => {
                    messages.push(Message::text(Role::Assistant, response.text.clone()));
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

    /// Ends a step whose call never reached the backend (no valid parameter, no call could be
    /// built, a guard veto): the failure goes to short-term memory and the journal.
    #[allow(clippy::too_many_arguments)]
    fn end_step_unexecuted(
        &mut self,
        step: u32,
        subtask: String,
        skill: &Skill,
        chosen: &BTreeMap<String, Candidate>,
        kind: FailureKind,
        reason: String,
        image: ImagePart,
        events: &mut dyn FnMut(&StepEvent),
    ) -> Result<StepEnd, Fatal> {
        let outcome = Outcome::fail(kind, reason);
        self.remember(
            step,
            Some(subtask),
            Some(skill),
            chosen,
            &outcome,
            0,
            Some(image),
            events,
        )?;
        Ok(StepEnd::Continue)
    }

    /// Records a step that ended without (or with a vetoed) execution, or after one.
    #[allow(clippy::too_many_arguments)]
    fn remember(
        &mut self,
        step: u32,
        subtask: Option<String>,
        skill: Option<&Skill>,
        chosen: &BTreeMap<String, Candidate>,
        outcome: &Outcome,
        ms: u64,
        image: Option<ImagePart>,
        events: &mut dyn FnMut(&StepEvent),
    ) -> Result<(), Fatal> {
        let params: BTreeMap<String, String> = chosen
            .iter()
            .map(|(k, c)| (k.clone(), c.id.clone()))
            .collect();
        self.journal.line(
            "execute",
            json!({"step": step, "skill": skill.map(|s| s.name.value.clone()),
                "primitive": skill.map(|s| s.executor.primitive.value.clone()),
                "params": params, "success": outcome.success, "reason": outcome.reason,
                "failure": outcome.failure, "details": outcome.details, "ms": ms}),
        )?;
        self.memory.push(StepRecord {
            step,
            subtask: subtask.clone(),
            skill: skill.map(|s| s.name.value.clone()),
            params: chosen
                .iter()
                .map(|(k, c)| (k.clone(), (c.id.clone(), c.explanation.clone())))
                .collect(),
            success: outcome.success,
            reason: outcome.reason.clone(),
            failure: outcome.failure,
            image,
        });
        events(&StepEvent {
            step,
            subtask,
            skill: skill.map(|s| s.name.value.clone()),
            params,
            success: outcome.success,
            reason: outcome.reason.clone(),
            failure: outcome.failure,
        });
        Ok(())
    }

    async fn step(
        &mut self,
        step: u32,
        events: &mut dyn FnMut(&StepEvent),
    ) -> Result<StepEnd, Fatal> {
        let dir = step_dir(step);
        let flags = self.spec.settings.flags;
        // 1. observe
        let obs = self
            .backend
            .observe()
            .map_err(|e| Fatal::new(e.to_string()))?;
        let raw = images::frame_image(&obs.frame).map_err(Fatal::new)?;
        let raw_part = self.encode(&raw, &format!("{dir}/observe"))?;
        self.journal.line(
            "observe",
            json!({"step": step, "frame_seq": obs.frame.seq, "image": raw_part.trace_path, "robot": obs.state}),
        )?;

        // 2. perceive
        let mut step_cache = StepCache::default();
        let t0 = Instant::now();
        let perception_error = match self.perception.segments(&obs.frame, STAGE1_QUERY) {
            Ok(segs) => {
                step_cache.perceived.insert(
                    STAGE1_QUERY.to_string(),
                    bumble_perception::postprocess_on(&obs.frame, segs, None),
                );
                None
            }
            Err(e) => Some(e.to_string()),
        };
        let perceived = step_cache
            .perceived
            .get(STAGE1_QUERY)
            .cloned()
            .unwrap_or_default();
        self.journal.line(
            "perceive",
            json!({"step": step, "query": STAGE1_QUERY, "ms": t0.elapsed().as_millis() as u64,
                "error": perception_error,
                "segments": perceived.iter().enumerate().map(|(i, p)| json!({
                    "mark": segments::mark_id(i),
                    "bbox": [p.segment.bbox.x_min, p.segment.bbox.y_min, p.segment.bbox.x_max, p.segment.bbox.y_max],
                    "score": p.segment.score, "distance_m": p.distance_m, "invalid_fraction": p.invalid_fraction(),
                })).collect::<Vec<_>>()}),
        )?;

        // 3. stage 1
        let mut stage1_img = raw.clone();
        if flags.set_of_marks {
            segments::draw_marks(&mut stage1_img, &perceived);
        }
        let stage1_part = self.encode(&stage1_img, &format!("{dir}/skill_selection"))?;
        let scene_description = if flags.images {
            String::new()
        } else {
            let mut d = segments::describe_scene(
                &perceived,
                obs.frame.width,
                obs.frame.height,
                STAGE1_QUERY,
            );
            if let Some(e) = &perception_error {
                d.push_str(&format!("Perception failed: {e}\n"));
            }
            d
        };
        let view = self.memory.view(
            self.spec.settings.memory.history_steps,
            self.spec.settings.memory.history_images,
        );
        let last_subtask = self.last_subtask.clone();
        let ctx = Stage1Ctx {
            common: self.common(
                &obs,
                step,
                scene_description.clone(),
                self.lessons(Stage::SkillSelection, None, None, &last_subtask),
            ),
            skills: self
                .bundle
                .skills
                .iter()
                .map(SkillCtx::from_skill)
                .collect(),
            marks: if flags.set_of_marks {
                perceived
                    .iter()
                    .enumerate()
                    .map(|(i, p)| MarkCtx {
                        id: segments::mark_id(i),
                        distance_m: round2(p.distance_m),
                        label: p.segment.label.clone(),
                    })
                    .collect()
            } else {
                Vec::new()
            },
            history: view.items,
            history_omitted: view.omitted,
            max_steps: self.spec.max_steps,
        };
        let system = self
            .prompts
            .render(registry::SYSTEM_TEMPLATE, &ctx)
            .map_err(Fatal::new)?;
        let text = self
            .prompts
            .render(registry::STAGE1_TEMPLATE, &ctx)
            .map_err(Fatal::new)?;
        let file = self.write_prompt(step, Stage::SkillSelection.as_str(), &system, &text)?;
        let mut imgs = view.images;
        imgs.push(("current view".to_string(), stage1_part.clone()));
        let image_paths: Vec<Option<String>> = if flags.images {
            imgs.iter().map(|(_, p)| p.trace_path.clone()).collect()
        } else {
            vec![]
        };
        self.journal.line(
            "prompt",
            json!({"step": step, "stage": Stage::SkillSelection.as_str(), "parameter": Value::Null, "file": file, "images": image_paths}),
        )?;
        let messages = self.messages(system, text, imgs);
        let spec =
            AnswerSpec::stage1(&self.skill_names, flags.chain_of_thought).map_err(Fatal::new)?;
        let query = Query::SkillSelection {
            instruction: self.spec.instruction.clone(),
            skills: self.skill_names.clone(),
            step,
        };
        let empty = BTreeMap::new();
        let answer = match self
            .ask(step, Stage::SkillSelection, None, messages, &spec, query)
            .await?
        {
            Asked::Valid(a) => a,
            Asked::Invalid(e) => {
                let outcome =
                    Outcome::fail(FailureKind::InvalidCall, format!("skill selection: {e}"));
                self.remember(
                    step,
                    None,
                    None,
                    &empty,
                    &outcome,
                    0,
                    Some(stage1_part),
                    events,
                )?;
                return Ok(StepEnd::Continue);
            }
        };
        let subtask = string_field(&answer, "subtask");
        let skill_name = string_field(&answer, "skill_name");
        self.last_subtask = subtask.clone();
        self.journal.line(
            "decision",
            json!({"step": step, "subtask": subtask, "skill": skill_name, "reasoning": answer.get("reasoning")}),
        )?;
        let bundle = self.bundle;
        let Some(skill) = bundle.skill(&skill_name) else {
            // The schema's enum makes this unreachable with a valid answer.
            return Err(Fatal::new(format!(
                "internal: validated skill `{skill_name}` is not in the bundle"
            )));
        };

        // 4. stage 2
        let mut chosen: BTreeMap<String, Candidate> = BTreeMap::new();
        for (pname, param) in &skill.parameters {
            let generated = {
                let mut g = GenContext {
                    world: self.world,
                    obs: &obs,
                    image: &raw,
                    perception: &mut *self.perception,
                    settings: &self.spec.settings,
                    chosen: &chosen,
                    step: &mut step_cache,
                    trial: &mut self.trial_cache,
                };
                generators::generate(pname, param, &mut g)
            };
            let generated = match generated {
                Ok(g) if g.candidates.is_empty() && !g.free_text => Err(format!(
                    "no candidates for `{pname}` (generator `{}`{})",
                    param.generator.value,
                    param
                        .query
                        .as_ref()
                        .map(|q| format!(", query `{q}`: perception found nothing"))
                        .unwrap_or_default()
                )),
                other => other,
            };
            let generated = match generated {
                Ok(g) => g,
                Err(e) => {
                    return self.end_step_unexecuted(
                        step,
                        subtask,
                        skill,
                        &chosen,
                        FailureKind::InvalidCall,
                        format!("parameter `{pname}`: {e}"),
                        stage1_part,
                        events,
                    );
                }
            };
            let stem = format!("parameter_{}", file_safe(pname));
            let part = self.encode(&generated.image, &format!("{dir}/{stem}"))?;
            let ctx = ParamCtx {
                common: self.common(
                    &obs,
                    step,
                    scene_description.clone(),
                    self.lessons(Stage::Parameter, Some(&skill_name), Some(pname), &subtask),
                ),
                subtask: subtask.clone(),
                skill: SkillCtx::from_skill(skill),
                parameter: ParamInfoCtx::from_param(pname, param),
                candidates: generated
                    .candidates
                    .iter()
                    .map(|c| CandidateCtx {
                        id: c.id.clone(),
                        explanation: c.explanation.clone(),
                        distance_m: round2(c.distance_m),
                        feasible: c.feasible,
                    })
                    .collect(),
                chosen: chosen
                    .iter()
                    .map(|(k, c)| (k.clone(), format!("{} ({})", c.id, c.explanation)))
                    .collect(),
            };
            let template = bundle.parameter_template(skill, param);
            let system = self
                .prompts
                .render(registry::SYSTEM_TEMPLATE, &ctx)
                .map_err(Fatal::new)?;
            let text = self.prompts.render(&template, &ctx).map_err(Fatal::new)?;
            let file = self.write_prompt(step, &stem, &system, &text)?;
            self.journal.line(
                "prompt",
                json!({"step": step, "stage": Stage::Parameter.as_str(), "parameter": pname, "file": file,
                    "images": if flags.images { vec![part.trace_path.clone()] } else { vec![] }}),
            )?;
            let ids: Vec<String> = generated.candidates.iter().map(|c| c.id.clone()).collect();
            let spec = AnswerSpec::parameter(
                pname,
                (!generated.free_text).then_some(ids.as_slice()),
                flags.chain_of_thought,
            )
            .map_err(Fatal::new)?;
            let query = Query::Parameter {
                instruction: self.spec.instruction.clone(),
                subtask: subtask.clone(),
                skill: skill_name.clone(),
                parameter: pname.clone(),
                generator: param.generator.value.clone(),
                candidates: generated
                    .candidates
                    .iter()
                    .map(|c| CandidateInfo {
                        id: c.id.clone(),
                        explanation: c.explanation.clone(),
                        payload: c.payload.clone(),
                    })
                    .collect(),
                step,
            };
            let messages = self.messages(
                system,
                text,
                vec![(format!("candidates for {pname}"), part.clone())],
            );
            let answer = match self
                .ask(step, Stage::Parameter, Some(pname), messages, &spec, query)
                .await?
            {
                Asked::Valid(a) => a,
                Asked::Invalid(e) => {
                    return self.end_step_unexecuted(
                        step,
                        subtask,
                        skill,
                        &chosen,
                        FailureKind::InvalidCall,
                        format!("parameter `{pname}`: {e}"),
                        stage1_part,
                        events,
                    );
                }
            };
            let value = string_field(&answer, pname);
            let candidate = if generated.free_text {
                let mut g = GenContext {
                    world: self.world,
                    obs: &obs,
                    image: &raw,
                    perception: &mut *self.perception,
                    settings: &self.spec.settings,
                    chosen: &chosen,
                    step: &mut step_cache,
                    trial: &mut self.trial_cache,
                };
                match generators::resolve_free_text(param, &value, &mut g) {
                    Ok(c) => c,
                    Err(e) => {
                        return self.end_step_unexecuted(
                            step,
                            subtask,
                            skill,
                            &chosen,
                            FailureKind::InvalidCall,
                            format!("parameter `{pname}`: {e}"),
                            stage1_part,
                            events,
                        );
                    }
                }
            } else {
                match generated.candidates.into_iter().find(|c| c.id == value) {
                    Some(c) => c,
                    None => {
                        return Err(Fatal::new(format!(
                            "internal: validated candidate `{value}` not found"
                        )));
                    }
                }
            };
            self.journal.line(
                "parameter",
                json!({"step": step, "name": pname, "candidate": candidate.id, "explanation": candidate.explanation,
                    "reasoning": answer.get("reasoning"), "image": part.trace_path}),
            )?;
            chosen.insert(pname.clone(), candidate);
        }

        // 5. guard and execute
        if let Some(reason) = guards::veto(skill, &chosen) {
            self.journal.line(
                "guard",
                json!({"step": step, "skill": skill_name, "reason": reason}),
            )?;
            return self.end_step_unexecuted(
                step,
                subtask,
                skill,
                &chosen,
                FailureKind::Vetoed,
                format!("vetoed by a guard: {reason}"),
                stage1_part,
                events,
            );
        }
        let call = match build_call(skill, &chosen) {
            Ok(c) => c,
            Err(e) => {
                return self.end_step_unexecuted(
                    step,
                    subtask,
                    skill,
                    &chosen,
                    FailureKind::InvalidCall,
                    e,
                    stage1_part,
                    events,
                );
            }
        };
        let t0 = Instant::now();
        let outcome = self.backend.execute(&call);
        let ms = t0.elapsed().as_millis() as u64;
        let is_done = call.name() == "done";
        self.remember(
            step,
            Some(subtask),
            Some(skill),
            &chosen,
            &outcome,
            ms,
            Some(stage1_part),
            events,
        )?;
        Ok(if is_done {
            StepEnd::Done
        } else {
            StepEnd::Continue
        })
    }
}
