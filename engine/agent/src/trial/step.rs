//! One decision step as the paper's phases (Figure 2): [`observe`](Loop::observe) →
//! [`perceive`](Loop::perceive) → [`select_skill`](Loop::select_skill) (stage 1) →
//! [`estimate`](Loop::estimate) each parameter (stage 2) → [`guard`](Loop::guard) →
//! [`confirm`](Loop::confirm) (the operator, when one is asked) → [`execute`](Loop::execute) →
//! [`remember`](Loop::remember).
//!
//! Each phase is one method whose inputs and outputs are the small types below: [`Seen`] (what
//! the robot saw), [`Scene`] (what perception made of it), [`Selected`] (the subtask and skill),
//! the chosen [`Candidate`]s, the primitive call, the [`Outcome`]. A phase that ends the step
//! before the call reaches the backend returns a [`Stop`]; [`Loop::step`] then goes straight to
//! `remember`, so every step is journaled and remembered the same way however it ended. A variant
//! changes one phase by changing one method; the journal lines each phase writes are listed in
//! docs/contracts.md ("Trace folder").

use super::{Asked, Fatal, Loop, STAGE1_QUERY, StepEnd, StepEvent, round2};
use crate::answer::{AnswerSpec, string_field};
use crate::executor::build_call;
use crate::generators::{self, Candidate, GenContext, StepCache, segments};
use crate::guards;
use crate::images;
use crate::journal::{file_safe, step_dir};
use crate::memory::StepRecord;
use crate::operator::{Review, Verdict};
use crate::prompt::{CandidateCtx, MarkCtx, ParamCtx, ParamInfoCtx, SkillCtx, Stage1Ctx};
use bumble_bundle::registry::{self, Stage};
use bumble_bundle::spec::{ParamSpec, SkillSpec};
use bumble_core::vlm::{CandidateInfo, ImagePart, Query};
use bumble_core::{FailureKind, Observation, Outcome, PrimitiveCall};
use bumble_perception::Perceived;
use image::RgbImage;
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Instant;

/// Observe's output: what the robot saw at this step.
pub(super) struct Seen {
    /// The step number, from 1.
    pub step: u32,
    /// The backend's observation (frame, robot state).
    pub obs: Observation,
    /// The frame's RGB image (the base of every annotated image of the step), shared with the
    /// step's encoded images.
    pub raw: Arc<RgbImage>,
}

/// Perceive's output: the stage-1 segments (cached for generators that ask the same query)
/// and the text description used when images are off. (A perception failure never makes a
/// scene: it ends the trial in [`Loop::perceive`].)
pub(super) struct Scene {
    /// Post-processed segments by query; stage 1's are under [`STAGE1_QUERY`].
    pub cache: StepCache,
    /// The scene in words (empty when images are sent).
    pub description: String,
}

impl Scene {
    /// The stage-1 segments (`all objects`).
    fn stage1(&self) -> &[Perceived] {
        self.cache
            .perceived
            .get(STAGE1_QUERY)
            .map(Vec::as_slice)
            .unwrap_or_default()
    }
}

/// Select-skill's output: the VLM's subtask and the skill it chose.
pub(super) struct Selected<'a> {
    /// The subtask, in the VLM's words.
    pub subtask: String,
    /// The chosen skill.
    pub skill: &'a SkillSpec,
}

/// Why a step ends before its call reaches the backend (no valid answer, no candidates, no call
/// could be built, a guard veto): an outcome that is remembered, not an error of the trial.
pub(super) struct Stop {
    kind: FailureKind,
    reason: String,
    /// The query perception returned no segment for, when that is why the step stopped
    /// (journaled as the outcome's [`Outcome::PERCEPTION_MISS`] detail).
    perception_miss: Option<String>,
}

impl Stop {
    fn invalid(reason: String) -> Stop {
        Stop {
            kind: FailureKind::InvalidCall,
            reason,
            perception_miss: None,
        }
    }

    fn missed(mut self, query: Option<String>) -> Stop {
        self.perception_miss = query;
        self
    }
}

/// The query perception returned no segment for among `queries` asked this step (from the
/// step's cache, which holds what perception returned for each query): `Some` only when every
/// one of them came back empty.
fn perception_missed<'q>(
    cache: &StepCache,
    queries: impl IntoIterator<Item = &'q str>,
) -> Option<String> {
    let mut first = None;
    for q in queries {
        match cache.perceived.get(q) {
            Some(found) if found.is_empty() => {
                first.get_or_insert_with(|| q.to_string());
            }
            _ => return None,
        }
    }
    first
}

/// What the step has decided so far; `remember` records it however the step ended.
pub(super) struct Decided<'a> {
    /// The stage-1 image (the one short-term memory shows again in later prompts).
    pub view: ImagePart,
    /// The subtask, once stage 1 answered.
    pub subtask: Option<String>,
    /// The skill, once stage 1 answered.
    pub skill: Option<&'a SkillSpec>,
    /// Parameters estimated so far: name → candidate.
    pub chosen: BTreeMap<String, Candidate>,
}

/// The id of each parameter's chosen candidate (the call's `params` in the journal).
fn chosen_ids(chosen: &BTreeMap<String, Candidate>) -> BTreeMap<String, String> {
    chosen
        .iter()
        .map(|(k, c)| (k.clone(), c.id.clone()))
        .collect()
}

/// What each chosen candidate means, for the parameters whose candidate says.
fn chosen_meanings(chosen: &BTreeMap<String, Candidate>) -> BTreeMap<String, String> {
    chosen
        .iter()
        .filter_map(|(k, c)| c.meaning().map(|m| (k.clone(), m)))
        .collect()
}

impl<'a> Loop<'a> {
    /// Runs one step through every phase; a [`Stop`] in any phase goes straight to `remember`.
    pub(super) async fn step(
        &mut self,
        step: u32,
        events: &mut dyn FnMut(&StepEvent),
    ) -> Result<StepEnd, Fatal> {
        let seen = self.observe(step)?;
        let mut scene = self.perceive(&seen)?;
        let (view, selected) = self.select_skill(&seen, &mut scene).await?;
        let mut decided = Decided {
            view,
            subtask: None,
            skill: None,
            chosen: BTreeMap::new(),
        };
        let selected = match selected {
            Ok(s) => s,
            Err(stop) => return self.remember_stop(step, decided, stop, events),
        };
        decided.subtask = Some(selected.subtask.clone());
        decided.skill = Some(selected.skill);
        for (name, param) in &selected.skill.parameters {
            let estimated = self
                .estimate(&seen, &mut scene, &selected, name, param, &decided.chosen)
                .await?;
            match estimated {
                Ok(candidate) => {
                    decided.chosen.insert(name.clone(), candidate);
                }
                Err(stop) => return self.remember_stop(step, decided, stop, events),
            }
        }
        let call = match self.guard(step, selected.skill, &decided.chosen)? {
            Ok(call) => call,
            Err(stop) => return self.remember_stop(step, decided, stop, events),
        };
        if let Err(stop) = self
            .confirm(step, selected.skill, &decided.chosen, &call)
            .await?
        {
            return self.remember_stop(step, decided, stop, events);
        }
        let (outcome, ms) = self.execute(&call);
        self.remember(step, decided, &outcome, ms, events)?;
        if outcome.is_infrastructure() {
            return Err(Fatal::new(format!(
                "the robot failed: {} (an infrastructure failure: the trial stops before paying \
                 for more VLM calls)",
                outcome.reason.as_deref().unwrap_or("unreachable")
            )));
        }
        Ok(if call.name() == "done" {
            StepEnd::Done
        } else {
            StepEnd::Continue
        })
    }

    /// Observe: the backend's frame and state; the raw image goes to the trace.
    /// Journal: `observe`.
    fn observe(&mut self, step: u32) -> Result<Seen, Fatal> {
        let obs = self
            .on
            .backend
            .observe()
            .map_err(|e| Fatal::new(e.to_string()))?;
        let raw = Arc::new(images::frame_image(&obs.frame).map_err(Fatal::new)?);
        self.journal_map(obs.state.floor)?;
        self.step_images.clear();
        // the frame as captured (full size: it is never sent, the trace keeps what was seen)
        let raw_part = self.encode_as_is(&raw, &format!("{}/observe", step_dir(step)))?;
        // perception sends these bytes (a Grounded-SAM request) rather than encoding the frame again
        self.on.perception.frame_encoded(&obs.frame, &raw_part);
        self.journal.line(
            "observe",
            json!({"step": step, "frame_seq": obs.frame.seq, "image": raw_part.trace_path, "robot": obs.state}),
        )?;
        Ok(Seen { step, obs, raw })
    }

    /// Perceive: segments for [`STAGE1_QUERY`], back-projected. A perception failure (server
    /// unreachable, bad response) ends the trial as an infrastructure error right here, before
    /// a VLM call is paid for a view without segments. Journal: `perceive`.
    fn perceive(&mut self, seen: &Seen) -> Result<Scene, Fatal> {
        let frame = &seen.obs.frame;
        let mut cache = StepCache::default();
        let t0 = Instant::now();
        let mut error = match self.on.perception.segments(frame, STAGE1_QUERY) {
            Ok(segs) => {
                cache.perceived.insert(
                    STAGE1_QUERY.to_string(),
                    bumble_perception::scene::perceived(frame, segs, STAGE1_QUERY),
                );
                None
            }
            Err(e) => Some(e.to_string()),
        };
        // the OCR stage (off unless the bundle turns it on): what the options may say is read
        let ocr = match self.on.perception.read_text(frame) {
            Ok(texts) => texts,
            Err(e) => {
                error.get_or_insert(e.to_string());
                None
            }
        };
        if let Some(texts) = &ocr {
            cache.texts = texts.clone();
            // where the text is, so no mark of this step covers it
            cache.text_mask =
                segments::mask_of_texts(texts, frame.width, frame.height).map(Arc::new);
        }
        let mut scene = Scene {
            cache,
            description: String::new(),
        };
        let perceived = scene.stage1();
        self.journal.line(
            "perceive",
            json!({"step": seen.step, "query": STAGE1_QUERY, "ms": t0.elapsed().as_millis() as u64,
                "error": error,
                "segments": perceived.iter().enumerate().map(|(i, p)| json!({
                    "mark": segments::mark_id(i),
                    "bbox": [p.segment.bbox.x_min, p.segment.bbox.y_min, p.segment.bbox.x_max, p.segment.bbox.y_max],
                    "score": p.segment.score, "distance_m": p.distance_m, "invalid_fraction": p.invalid_fraction(),
                })).collect::<Vec<_>>(),
                "ocr": ocr.as_ref().map(|texts| texts.iter().map(|t| json!({
                    "text": t.text, "score": t.score,
                    "bbox": [t.bbox.x_min, t.bbox.y_min, t.bbox.x_max, t.bbox.y_max],
                })).collect::<Vec<_>>())}),
        )?;
        if let Some(e) = &error {
            return Err(Fatal::new(format!(
                "{e} (perception is an infrastructure failure: the trial stops before paying \
                 for more VLM calls)"
            )));
        }
        // in words when the model has no image, or no marks to answer with
        let flags = self.on.spec.settings.flags;
        if !(flags.images && flags.set_of_marks) {
            scene.description = segments::describe_segments(
                perceived,
                &scene.cache.texts,
                frame.width,
                frame.height,
                STAGE1_QUERY,
                flags.set_of_marks,
            );
        }
        Ok(scene)
    }

    /// Select skill (stage 1): the marked view, the skill catalogue, short-term memory and
    /// lessons → the VLM's subtask and skill. Returns the stage-1 image (remembered whatever
    /// happens) and the selection, or a [`Stop`] when no valid answer came.
    /// Journal: `prompt`, `vlm` (per attempt), `decision`.
    async fn select_skill(
        &mut self,
        seen: &Seen,
        scene: &mut Scene,
    ) -> Result<(ImagePart, Result<Selected<'a>, Stop>), Fatal> {
        let step = seen.step;
        let flags = self.on.spec.settings.flags;
        let marked = if flags.set_of_marks {
            let mut marked = RgbImage::clone(&seen.raw);
            let text = scene.cache.text_mask.clone();
            segments::draw_marks(&mut marked, scene.stage1(), STAGE1_QUERY, text.as_deref());
            Arc::new(marked)
        } else {
            seen.raw.clone()
        };
        let view = self.encode(&marked, &format!("{}/skill_selection", step_dir(step)))?;
        if flags.set_of_marks {
            scene.cache.marked.insert(STAGE1_QUERY.to_string(), marked);
        }
        let scene: &Scene = scene;
        let perceived = scene.stage1();
        // a text-only model is sent no history images, and told of none
        let history = self.memory.view(
            self.on.spec.settings.memory.history_steps,
            if flags.images {
                self.on.spec.settings.memory.history_images
            } else {
                0
            },
        );
        let last_subtask = self.last_subtask.clone();
        let ctx = Stage1Ctx {
            common: self.common(
                &seen.obs,
                step,
                scene.description.clone(),
                self.lessons(Stage::SkillSelection, None, None, &last_subtask),
            ),
            skills: self
                .on
                .bundle
                .skills
                .iter()
                .map(|s| SkillCtx::from_skill(s, flags.images))
                .collect(),
            marks: if flags.set_of_marks {
                let view = bumble_perception::View {
                    perceived,
                    texts: &scene.cache.texts,
                    width_px: seen.obs.frame.width,
                    height_px: seen.obs.frame.height,
                    query: STAGE1_QUERY,
                };
                perceived
                    .iter()
                    .enumerate()
                    .map(|(i, p)| MarkCtx {
                        id: segments::mark_id(i),
                        distance_m: round2(p.distance_m),
                        label: bumble_perception::scene::noun(&p.segment.label),
                        text: view.texts_on(i).first().map(|t| t.text.clone()),
                    })
                    .collect()
            } else {
                Vec::new()
            },
            history: history.items,
            history_omitted: history.omitted,
            max_steps: self.on.spec.max_steps,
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
        let mut imgs = history.images;
        imgs.push(("current view".to_string(), view.clone()));
        let image_paths: Vec<Option<String>> = if flags.images {
            imgs.iter().map(|(_, p)| p.trace_path.clone()).collect()
        } else {
            vec![]
        };
        self.journal.line(
            "prompt",
            json!({"step": step, "stage": Stage::SkillSelection.as_str(), "parameter": Value::Null, "file": file, "images": image_paths}),
        )?;
        let messages = self.messages(system, text, imgs, false);
        let spec =
            AnswerSpec::stage1(&self.skill_names, flags.chain_of_thought).map_err(Fatal::new)?;
        let query = Query::SkillSelection {
            instruction: self.on.spec.instruction.clone(),
            skills: self.skill_names.clone(),
            step,
        };
        let answer = match self
            .ask(step, Stage::SkillSelection, None, messages, &spec, query)
            .await?
        {
            Asked::Valid(a) => a,
            Asked::Invalid(e) => {
                return Ok((view, Err(Stop::invalid(format!("skill selection: {e}")))));
            }
        };
        let subtask = string_field(&answer, "subtask");
        let skill_name = string_field(&answer, "skill_name");
        self.last_subtask = subtask.clone();
        self.journal.line(
            "decision",
            json!({"step": step, "subtask": subtask, "skill": skill_name, "reasoning": answer.get("reasoning")}),
        )?;
        let bundle: &'a bumble_bundle::Bundle = self.on.bundle;
        let Some(skill) = bundle.skill(&skill_name) else {
            // The schema's enum makes this unreachable with a valid answer.
            return Err(Fatal::new(format!(
                "internal: validated skill `{skill_name}` is not in the bundle"
            )));
        };
        Ok((view, Ok(Selected { subtask, skill })))
    }

    /// The generators' view of this step.
    fn generator_context<'s>(
        &'s mut self,
        seen: &'s Seen,
        cache: &'s mut StepCache,
        chosen: &'s BTreeMap<String, Candidate>,
    ) -> GenContext<'s> {
        GenContext {
            world: self.on.world,
            obs: &seen.obs,
            image: &seen.raw,
            perception: &mut *self.on.perception,
            settings: &self.on.spec.settings,
            chosen,
            step: cache,
        }
    }

    /// Estimate one parameter (stage 2): its generator's candidates and annotated image, the
    /// parameter prompt → the VLM's candidate (or free text, resolved by the generator). A
    /// [`Stop`] when there are no candidates or no valid answer came.
    /// Journal: `prompt`, `vlm` (per attempt), `parameter`.
    async fn estimate(
        &mut self,
        seen: &Seen,
        scene: &mut Scene,
        selected: &Selected<'a>,
        name: &String,
        param: &ParamSpec,
        chosen: &BTreeMap<String, Candidate>,
    ) -> Result<Result<Candidate, Stop>, Fatal> {
        let step = seen.step;
        let flags = self.on.spec.settings.flags;
        let skill = selected.skill;
        let skill_name = &skill.name;
        let stop = |e: String| Ok(Err(Stop::invalid(format!("parameter `{name}`: {e}"))));
        let generated = generators::generate(
            &param.generator,
            &mut self.generator_context(seen, &mut scene.cache, chosen),
        );
        let generated = match generated {
            Ok(g) if g.candidates.is_empty() && !g.free_text => {
                let query = param.generator.segments_query();
                let missed = query.and_then(|q| perception_missed(&scene.cache, [q]));
                return Ok(Err(Stop::invalid(format!(
                    "parameter `{name}`: no candidates for `{name}` (generator `{}`{})",
                    param.kind().name(),
                    query
                        .map(|q| format!(", query `{q}`: perception found nothing"))
                        .unwrap_or_default()
                ))
                .missed(missed)));
            }
            Ok(g) => g,
            Err(e) => return stop(e),
        };
        let stem = format!("parameter_{}", file_safe(name));
        let part = self.encode(&generated.image, &format!("{}/{stem}", step_dir(step)))?;
        // in words (no image, or no marks): what the parameter's own query finds, so a
        // button is chosen from a description of the buttons, not of `all objects`
        let description = match param.generator.segments_query() {
            Some(query) if !(flags.images && flags.set_of_marks) && query != STAGE1_QUERY => {
                let mut gen_ctx = self.generator_context(seen, &mut scene.cache, chosen);
                match segments::perceive(&mut gen_ctx, query) {
                    Ok(()) => segments::describe_segments(
                        scene.cache.perceived.get(query).map_or(&[], Vec::as_slice),
                        &scene.cache.texts,
                        seen.obs.frame.width,
                        seen.obs.frame.height,
                        query,
                        flags.set_of_marks,
                    ),
                    Err(e) => return stop(e),
                }
            }
            _ => scene.description.clone(),
        };
        let ctx = ParamCtx {
            common: self.common(
                &seen.obs,
                step,
                description,
                self.lessons(
                    Stage::Parameter,
                    Some(skill_name),
                    Some(name),
                    &selected.subtask,
                ),
            ),
            subtask: selected.subtask.clone(),
            skill: SkillCtx::from_skill(skill, flags.images),
            parameter: ParamInfoCtx::from_param(name, param, flags.images),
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
        let template = &param.template;
        let system = self
            .prompts
            .render(registry::SYSTEM_TEMPLATE, &ctx)
            .map_err(Fatal::new)?;
        let text = self.prompts.render(template, &ctx).map_err(Fatal::new)?;
        let file = self.write_prompt(step, &stem, &system, &text)?;
        self.journal.line(
            "prompt",
            json!({"step": step, "stage": Stage::Parameter.as_str(), "parameter": name, "file": file,
                "images": if flags.images { vec![part.trace_path.clone()] } else { vec![] }}),
        )?;
        let ids: Vec<String> = generated.candidates.iter().map(|c| c.id.clone()).collect();
        let spec = AnswerSpec::parameter(
            name,
            (!generated.free_text).then_some(ids.as_slice()),
            flags.chain_of_thought,
        )
        .map_err(Fatal::new)?;
        let query = Query::Parameter {
            instruction: self.on.spec.instruction.clone(),
            subtask: selected.subtask.clone(),
            skill: skill_name.clone(),
            parameter: name.clone(),
            generator: param.kind().name().to_string(),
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
            vec![(format!("candidates for {name}"), part.clone())],
            generated.image_static,
        );
        let answer = match self
            .ask(step, Stage::Parameter, Some(name), messages, &spec, query)
            .await?
        {
            Asked::Valid(a) => a,
            Asked::Invalid(e) => return stop(e),
        };
        let value = string_field(&answer, name);
        let candidate = if generated.free_text {
            let asked: Vec<String> = scene.cache.perceived.keys().cloned().collect();
            let resolved = generators::resolve_free_text(
                &param.generator,
                &value,
                &mut self.generator_context(seen, &mut scene.cache, chosen),
            );
            match resolved {
                Ok(c) => c,
                Err(e) => {
                    // the queries the resolution asked perception (new this step, else the
                    // words themselves when asked before): a miss when all came back empty
                    let mut queries: Vec<&str> = scene
                        .cache
                        .perceived
                        .keys()
                        .map(String::as_str)
                        .filter(|k| !asked.iter().any(|a| a == k))
                        .collect();
                    if queries.is_empty() {
                        queries.push(value.trim());
                    }
                    let missed = perception_missed(&scene.cache, queries);
                    return Ok(Err(
                        Stop::invalid(format!("parameter `{name}`: {e}")).missed(missed)
                    ));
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
            json!({"step": step, "name": name, "candidate": candidate.id, "explanation": candidate.explanation,
                "reasoning": answer.get("reasoning"), "image": part.trace_path}),
        )?;
        Ok(Ok(candidate))
    }

    /// Guard: the skill's guards veto the call before the backend sees it (journal: `guard`);
    /// then the call is built from the executor binding. A [`Stop`] on a veto or a binding that
    /// cannot be built.
    fn guard(
        &mut self,
        step: u32,
        skill: &SkillSpec,
        chosen: &BTreeMap<String, Candidate>,
    ) -> Result<Result<PrimitiveCall, Stop>, Fatal> {
        if let Some(veto) = guards::veto(skill, chosen) {
            self.journal.line(
                "guard",
                json!({"step": step, "skill": skill.name, "reason": veto.reason}),
            )?;
            return Ok(Err(Stop {
                kind: veto.kind,
                reason: format!("vetoed by a guard: {}", veto.reason),
                perception_miss: None,
            }));
        }
        Ok(build_call(skill, chosen).map_err(Stop::invalid))
    }

    /// Confirm: the operator, when one reviews this step, approves or vetoes the call the guard
    /// let through (journal: `confirm` before the wait, `operator` with the ruling). A veto is a
    /// [`Stop`] remembered like a failed skill; the trial's cancellation (the operator's stop,
    /// Ctrl-C) ends the wait and the trial.
    async fn confirm(
        &mut self,
        step: u32,
        skill: &SkillSpec,
        chosen: &BTreeMap<String, Candidate>,
        call: &PrimitiveCall,
    ) -> Result<Result<(), Stop>, Fatal> {
        let Some(operator) = self.operator.as_deref_mut() else {
            return Ok(Ok(()));
        };
        if !operator.reviews(step) {
            return Ok(Ok(()));
        }
        let (params, meanings) = (chosen_ids(chosen), chosen_meanings(chosen));
        self.journal.line(
            "confirm",
            json!({"step": step, "skill": skill.name, "params": params, "meanings": meanings,
                "call": call}),
        )?;
        let review = Review {
            step,
            skill: &skill.name,
            params: &params,
            meanings: &meanings,
            call,
        };
        let cancel = &self.on.spec.cancel;
        let ruling = tokio::select! {
            r = operator.review(&review) => r,
            () = cancel.cancelled() => return Err(Fatal::cancelled(cancel)),
        };
        let (verdict, reason) = match &ruling.verdict {
            Verdict::Approve => ("approve", None),
            Verdict::Veto(r) => ("veto", Some(r.as_str())),
        };
        self.journal.line(
            "operator",
            json!({"step": step, "verdict": verdict, "reason": reason, "by": ruling.by}),
        )?;
        Ok(match ruling.verdict {
            Verdict::Approve => Ok(()),
            Verdict::Veto(reason) => Err(Stop {
                kind: FailureKind::Vetoed,
                reason: if reason.trim().is_empty() {
                    "vetoed by the operator".to_string()
                } else {
                    format!("vetoed by the operator: {}", reason.trim())
                },
                perception_miss: None,
            }),
        })
    }

    /// Execute: the backend runs the primitive; its outcome and how long it took.
    fn execute(&mut self, call: &PrimitiveCall) -> (Outcome, u64) {
        let t0 = Instant::now();
        let outcome = self.on.backend.execute(call);
        (outcome, t0.elapsed().as_millis() as u64)
    }

    /// Remember a step that stopped before the backend: its failure is the outcome.
    fn remember_stop(
        &mut self,
        step: u32,
        decided: Decided<'_>,
        stop: Stop,
        events: &mut dyn FnMut(&StepEvent),
    ) -> Result<StepEnd, Fatal> {
        let mut outcome = Outcome::fail(stop.kind, stop.reason);
        if let Some(query) = stop.perception_miss {
            outcome = outcome.with(Outcome::PERCEPTION_MISS, query);
        }
        self.remember(step, decided, &outcome, 0, events)?;
        Ok(StepEnd::Continue)
    }

    /// Remember: the step goes to the journal (`execute`), to short-term memory (shown in the
    /// next prompts) and to the caller's event, before the next step starts.
    fn remember(
        &mut self,
        step: u32,
        decided: Decided<'_>,
        outcome: &Outcome,
        ms: u64,
        events: &mut dyn FnMut(&StepEvent),
    ) -> Result<(), Fatal> {
        let Decided {
            view,
            subtask,
            skill,
            chosen,
        } = decided;
        let (params, meanings) = (chosen_ids(&chosen), chosen_meanings(&chosen));
        self.journal.line(
            "execute",
            json!({"step": step, "skill": skill.map(|s| s.name.clone()),
                "primitive": skill.map(|s| s.executor.kind().name()),
                "params": params, "success": outcome.success, "reason": outcome.reason,
                "failure": outcome.failure, "details": outcome.details, "ms": ms}),
        )?;
        self.memory.push(StepRecord {
            step,
            subtask: subtask.clone(),
            skill: skill.map(|s| s.name.clone()),
            params: chosen
                .into_iter()
                .map(|(k, c)| (k, (c.id, c.explanation)))
                .collect(),
            success: outcome.success,
            reason: outcome.reason.clone(),
            failure: outcome.failure,
            image: Some(view),
        });
        self.note_repeat(&skill.map(|s| s.name.clone()), &params, outcome);
        events(&StepEvent {
            step,
            subtask,
            skill: skill.map(|s| s.name.clone()),
            params,
            meanings,
            success: outcome.success,
            reason: outcome.reason.clone(),
            failure: outcome.failure,
        });
        Ok(())
    }

    /// Counts consecutive steps that failed the same way (same skill, parameters and reason);
    /// at `vlm.repeat_failure_limit` the loop ends the trial with "repeating failure: …"
    /// instead of paying for more calls that will fail alike.
    fn note_repeat(
        &mut self,
        skill: &Option<String>,
        params: &BTreeMap<String, String>,
        outcome: &Outcome,
    ) {
        if outcome.success {
            self.repeat = None;
            return;
        }
        let key = format!(
            "{} {:?}: {}",
            skill.as_deref().unwrap_or("(no skill)"),
            params,
            outcome.reason.as_deref().unwrap_or("failed")
        );
        let count = match &self.repeat {
            Some((last, n)) if *last == key => n + 1,
            _ => 1,
        };
        self.repeat = Some((key, count));
        let limit = self.on.spec.settings.vlm.repeat_failure_limit;
        if limit > 0 && count >= limit {
            self.repeating = Some(format!(
                "repeating failure: {count} steps in a row failed the same way ({} {}: {})",
                skill.as_deref().unwrap_or("no skill"),
                if params.is_empty() {
                    String::new()
                } else {
                    format!(
                        "[{}]",
                        params
                            .iter()
                            .map(|(k, v)| format!("{k}={v}"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    )
                },
                outcome.reason.as_deref().unwrap_or("failed")
            ));
        }
    }
}
