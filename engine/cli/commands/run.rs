//! `bumble run` and `bumble replay`: one trial on a robot backend with a VLM, traced to a folder.
//!
//! The run's own arguments are written to `run.json` in the trace folder, so `bumble replay DIR`
//! can rebuild the same simulator and re-run the trial from the recorded answers, and
//! `bumble run --resume DIR` can continue a killed trial (the simulator re-executes the
//! journaled answers, then the VLM is asked again). The trace folder is created only once
//! every argument was checked. Exit codes: `crate::cli::exit`.

use super::console::OperatorFlags;
use crate::cli::{Format, exit};
use crate::term;
use anyhow::Context as _;
use bumble_agent::{Settings, StepEvent, TrialResult, TrialSpec};
use bumble_bundle::Bundle;
use bumble_core::{Perception, RobotBackend, SuccessJudge, VlmProvider};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicU8, Ordering};

pub use super::run_args::RunArgs;

/// What was resolved from the arguments and the bundle.
struct Resolved {
    instruction: String,
    building: String,
    scene: String,
    seed: u64,
    max_steps: u32,
    out: PathBuf,
    settings: Settings,
}

fn resolve(bundle: &Bundle, args: &RunArgs) -> anyhow::Result<Resolved> {
    let d = &bundle.manifest.defaults;
    let (instruction, building, scene, task_steps) = match (&args.task_id, &args.task) {
        (Some(_), Some(_)) => anyhow::bail!("give --task TEXT or --task-id ID, not both"),
        (None, None) => anyhow::bail!(
            "give --task TEXT (a free instruction) or --task-id ID (see `bumble tasks`)"
        ),
        (Some(id), None) => {
            let (bb, t) = bundle.task(id).ok_or_else(|| {
                let ids = bundle
                    .buildings
                    .values()
                    .flat_map(|b| b.tasks.iter().map(|t| t.id.value.as_str()));
                anyhow::anyhow!(
                    "no task `{id}` in the bundle{}; list them with `bumble tasks`",
                    term::did_you_mean(id, ids)
                )
            })?;
            let b = bb.config.name.value.clone();
            if let Some(want) = &args.building
                && want != &b
            {
                anyhow::bail!("task `{id}` belongs to building `{b}`, not `{want}`");
            }
            let ins = t.instructions.get(args.variant_index).cloned().ok_or_else(|| {
                anyhow::anyhow!("task `{id}` has {} instruction variant(s); --variant-index {} is out of range", t.instructions.len(), args.variant_index)
            })?;
            if let Some(scene) = &args.scene
                && scene != &t.scene.value
            {
                anyhow::bail!(
                    "task `{id}` is set in scene `{}`; --scene {scene} cannot change it (its \
                     success predicate names that scene's objects): drop --scene, or give a free \
                     instruction with --task and --building",
                    t.scene.value
                );
            }
            (ins, b, t.scene.value.clone(), t.max_steps)
        }
        (None, Some(text)) => {
            let b = args
                .building
                .clone()
                .ok_or_else(|| anyhow::anyhow!("--task needs --building"))?;
            bundle.building(&b)?;
            (
                text.clone(),
                b,
                args.scene.clone().unwrap_or_else(|| "default".into()),
                None,
            )
        }
    };
    let variant = args.variant.clone().unwrap_or_else(|| d.variant.clone());
    let settings = Settings::resolve(bundle, &variant).map_err(|e| {
        anyhow::anyhow!(
            "{e}{}",
            term::did_you_mean(&variant, e.known.split(", ").collect::<Vec<_>>())
        )
    })?;
    if let Some(start) = &args.start
        && let Some(bb) = bundle.buildings.get(&building)
        && !bb.config.landmarks.iter().any(|l| &l.id.value == start)
    {
        let hint = super::landmark_hint(&super::landmark_ids(bb), start);
        anyhow::bail!("--start `{start}` is not a landmark of building `{building}`; {hint}");
    }
    let seed = args.seed.unwrap_or(d.seed);
    let max_steps = args.max_steps.or(task_steps).unwrap_or(d.max_steps);
    if max_steps == 0 {
        anyhow::bail!("--max-steps must be at least 1");
    }
    let out = match &args.out {
        Some(o) => o.clone(),
        None => free_dir(&PathBuf::from("out").join(format!(
            "{}-seed{seed}-{variant}",
            args.task_id.clone().unwrap_or_else(|| "trial".into())
        ))),
    };
    Ok(Resolved {
        instruction,
        building,
        scene,
        seed,
        max_steps,
        out,
        settings,
    })
}

/// `base`, or `base-2`, `base-3`, … — never overwrite an earlier trace.
fn free_dir(base: &Path) -> PathBuf {
    if !base.exists() {
        return base.to_path_buf();
    }
    (2..)
        .map(|i| PathBuf::from(format!("{}-{i}", base.display())))
        .find(|p| !p.exists())
        .unwrap_or_else(|| base.to_path_buf())
}

fn print_step(e: &StepEvent) {
    let params: Vec<String> = e
        .params
        .iter()
        .map(|(k, v)| match e.meanings.get(k) {
            Some(m) => format!("{k}={v} ({m})"),
            None => format!("{k}={v}"),
        })
        .collect();
    let outcome = if e.success {
        "ok".to_string()
    } else {
        format!("FAILED: {}", e.reason.clone().unwrap_or_default())
    };
    term::out(&format!(
        "step {:>2}  {:<28} {}{}  → {}",
        e.step,
        e.skill.clone().unwrap_or_else(|| "-".into()),
        if params.is_empty() {
            String::new()
        } else {
            format!("[{}] ", params.join(", "))
        },
        e.subtask
            .clone()
            .map(|s| format!("({s})"))
            .unwrap_or_default(),
        outcome
    ));
}

/// Builds the VLM from the simulator's oracle instead of the `--vlm` spec (tests use it to put
/// the oracle behind a real HTTP server).
pub type VlmFactory =
    Box<dyn FnOnce(bumble_sim::Oracle, &Settings) -> anyhow::Result<Arc<dyn VlmProvider>>>;

/// The signal that cancelled the trial (0: none, 2: SIGINT, 15: SIGTERM).
static SIGNAL: AtomicU8 = AtomicU8::new(0);

/// The exit code of a finished trial (README "Exit codes").
pub fn exit_code(result: &TrialResult) -> u8 {
    use bumble_agent::EndReason;
    match (&result.end, result.success) {
        (EndReason::Cancelled, _) => super::signals::exit_code(SIGNAL.load(Ordering::Relaxed)),
        (EndReason::Error(_), _) => exit::INFRASTRUCTURE,
        (_, Some(true)) => exit::SUCCESS,
        (_, Some(false)) => exit::FAILED,
        (EndReason::Done, None) => exit::SUCCESS,
        (_, None) => exit::FAILED,
    }
}

/// Runs one trial; the exit code says how it ended.
pub fn run(args: RunArgs) -> anyhow::Result<ExitCode> {
    run_with(args, None).map(|(code, _)| code)
}

/// `bumble run`: [`run`] with `--format` (json: the result as one object on stdout) and the
/// operator's console and confirmation (`--ui`, `--confirm`).
pub fn run_cli(args: RunArgs, format: Format, op: OperatorFlags) -> anyhow::Result<ExitCode> {
    term::human_to_stderr(format == Format::Json);
    let (code, result) = run_inner(args, None, None, &op, None)?;
    if format == Format::Json {
        print_result_json(&result);
    }
    Ok(code)
}

fn print_result_json(result: &TrialResult) {
    let mut v = serde_json::to_value(result).unwrap_or(serde_json::Value::Null);
    v["exit_code"] = serde_json::json!(exit_code(result));
    term::json(&v);
}

/// `bumble run --dry-run`: the oracle runs the task in the simulator (its trace in a scratch
/// folder, removed after) and every question is priced for `--vlm`; nothing is sent.
pub fn dry_run(mut args: RunArgs, format: Format) -> anyhow::Result<ExitCode> {
    let json = format == Format::Json;
    term::human_to_stderr(json);
    let bundle = super::load_bundle(&args.bundle)?;
    let vlm = args
        .vlm
        .clone()
        .unwrap_or_else(|| bundle.manifest.defaults.vlm.clone());
    let target =
        bumble_eval::dry_run::Target::new(&bundle, &vlm).map_err(|e| anyhow::anyhow!(e))?;
    let Some(task) = args.task_id.clone() else {
        anyhow::bail!(
            "--dry-run runs the task with the oracle, which plans toward a task's success \
             predicate: give --task-id (a free --task cannot be priced this way)"
        );
    };
    if args.robot.as_deref().is_some_and(|r| r != "sim") {
        anyhow::bail!("--dry-run runs in the simulator: leave out --robot");
    }
    let scratch = std::env::temp_dir().join(format!("bumble-dry-run-{}", std::process::id()));
    args.out = Some(scratch.clone());
    args.vlm = Some("oracle".into());
    let priced = Arc::new(std::sync::Mutex::new(None));
    let keep = priced.clone();
    let b2 = bundle.clone();
    let factory: VlmFactory = Box::new(move |oracle, _settings| {
        let (p, t) = bumble_eval::dry_run::trial_pricer(&b2, &target, &task, Arc::new(oracle));
        *keep
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner) = Some(t);
        Ok(p)
    });
    let ran = run_with(args, Some(factory));
    let _ = std::fs::remove_dir_all(&scratch);
    let (code, _) = ran?;
    let Some(t) = priced
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .take()
    else {
        anyhow::bail!("the dry run ended before its first question");
    };
    let report = bumble_eval::dry_run::finish(t);
    if json {
        term::json(&serde_json::to_value(&report)?);
    } else {
        term::out(&format!("\n{}", bumble_eval::dry_run::text(&report)));
    }
    Ok(code)
}

/// [`run`] with an optional VLM factory; also returns the trial's result.
pub fn run_with(
    args: RunArgs,
    factory: Option<VlmFactory>,
) -> anyhow::Result<(ExitCode, TrialResult)> {
    run_inner(args, factory, None, &OperatorFlags::default(), None)
}

/// What a resumed trial replays before it asks the VLM again.
struct ResumeFrom {
    /// The journal of the killed run.
    journal_text: String,
    journal_path: PathBuf,
}

/// `verdicts`: a journal whose operator verdicts rule the steps it executed (resume, replay).
fn run_inner(
    args: RunArgs,
    factory: Option<VlmFactory>,
    resume: Option<ResumeFrom>,
    op: &OperatorFlags,
    verdicts: Option<String>,
) -> anyhow::Result<(ExitCode, TrialResult)> {
    let bundle = super::load_bundle(&args.bundle)?;
    let r = resolve(&bundle, &args)?;
    // what the backend allows, and (below) that the oracle plans only toward a task's success
    // predicate: usage errors, said before anything is connected or a trace folder exists
    let d = &bundle.manifest.defaults;
    let vlm_spec = args.vlm.clone().unwrap_or_else(|| d.vlm.clone());
    let info = super::robots::lookup(&args.robot.clone().unwrap_or_else(|| d.robot.clone()))?;
    check_backend(
        info,
        &args,
        &vlm_spec,
        &args
            .perception
            .clone()
            .unwrap_or_else(|| d.perception.clone()),
        factory.is_some(),
        resume.is_some(),
    )?;
    if factory.is_none() && resume.is_none() && oracle_spec(&vlm_spec) && args.task_id.is_none() {
        anyhow::bail!("{}", bumble_sim::oracle::cannot_plan(&r.instruction));
    }
    if resume.is_none()
        && r.out.exists()
        && std::fs::read_dir(&r.out)
            .map(|mut d| d.next().is_some())
            .unwrap_or(false)
    {
        anyhow::bail!(
            "the trace folder `{}` is not empty; choose another --out (traces are never overwritten)",
            r.out.display()
        );
    }
    let mut recorded = args.clone();
    recorded.out = Some(r.out.clone());
    // the backend it ran on, so `--resume` and `replay` know it whatever the bundle says later
    recorded.robot = Some(info.name.to_string());
    let verdicts = verdicts.or_else(|| resume.as_ref().map(|f| f.journal_text.clone()));
    let result = trial(
        &bundle, info, &args, &r, factory, &recorded, resume, op, verdicts,
    )?;
    summarize(&result);
    let code = exit_code(&result);
    Ok((ExitCode::from(code), result))
}

/// `bumble run --resume DIR [--vlm SPEC]`: continues a killed, interrupted (Ctrl-C, SIGTERM)
/// or operator-stopped trial in DIR. The old journal is kept as `journal.killed.jsonl`; the new
/// journal replays its answers and operator verdicts on the re-built simulator (so every state
/// and line up to the stop comes back identical) and then asks the VLM — the recorded one, or
/// `--vlm` — for the rest.
pub fn resume(
    dir: &Path,
    vlm: Option<String>,
    format: Format,
    op: OperatorFlags,
) -> anyhow::Result<ExitCode> {
    term::human_to_stderr(format == Format::Json);
    let mut args = read_run_json(dir)?;
    re_executable(&args, dir, "resuming")?;
    let journal_path = dir.join("journal.jsonl");
    let journal_text = std::fs::read_to_string(&journal_path).with_context(|| {
        format!(
            "`{}` has no readable journal.jsonl: nothing to resume",
            dir.display()
        )
    })?;
    let j = bumble_memory::trace::read_journal(dir).map_err(|e| anyhow::anyhow!("{e}"))?;
    if let Some(end) = j.end()
        && !j.ended_cancelled()
    {
        anyhow::bail!(
            "the trial in `{}` already ended ({}); nothing to resume — start a new one with \
             `bumble run` (or `bumble replay {}`)",
            dir.display(),
            end.reason.as_deref().unwrap_or("no reason recorded"),
            dir.display()
        );
    }
    let kept = free_file(&dir.join("journal.killed.jsonl"));
    std::fs::rename(&journal_path, &kept)
        .with_context(|| format!("keeping the killed journal as `{}`", kept.display()))?;
    let _ = std::fs::remove_file(dir.join("report.html"));
    if let Some(spec) = vlm {
        args.vlm = Some(spec);
    }
    args.out = Some(dir.to_path_buf());
    term::out(&format!(
        "resuming {}: replaying the journaled answers of {}, then asking the VLM",
        dir.display(),
        kept.display()
    ));
    let (code, result) = run_inner(
        args,
        None,
        Some(ResumeFrom {
            journal_text,
            journal_path: kept,
        }),
        &op,
        None,
    )?;
    if format == Format::Json {
        print_result_json(&result);
    }
    Ok(code)
}

/// Fails unless the trial recorded in `dir` ran on a backend that can run its journal again
/// (`what`: resuming, replaying); said before anything in `dir` changes.
fn re_executable(args: &RunArgs, dir: &Path, what: &str) -> anyhow::Result<()> {
    // traces written before run.json named the backend ran on the simulator
    let Some(robot) = &args.robot else {
        return Ok(());
    };
    let info = super::robots::lookup(robot)?;
    if info.re_executable {
        return Ok(());
    }
    anyhow::bail!(
        "`{}` was recorded on robot `{robot}`: {what} re-runs its steps, and the robot would move \
         without anyone asking; to run the recorded answers on the robot on purpose, give \
         `bumble run --robot {robot} --vlm replay:{} …` the trial's arguments",
        dir.display(),
        dir.display()
    )
}

/// `path`, or `stem-2.ext`, `stem-3.ext`, … — never overwrite a kept file.
fn free_file(path: &Path) -> PathBuf {
    if !path.exists() {
        return path.to_path_buf();
    }
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("file");
    let ext = path.extension().and_then(|s| s.to_str()).unwrap_or("");
    (2..)
        .map(|i| path.with_file_name(format!("{stem}-{i}.{ext}")))
        .find(|p| !p.exists())
        .unwrap_or_else(|| path.to_path_buf())
}

fn read_run_json(dir: &Path) -> anyhow::Result<RunArgs> {
    let text = std::fs::read_to_string(dir.join("run.json")).with_context(|| {
        format!(
            "`{}` has no run.json: is it a bumble trace folder?",
            dir.display()
        )
    })?;
    serde_json::from_str(&text).with_context(|| format!("reading {}/run.json", dir.display()))
}

/// `bumble report DIR`: rebuilds report.html from the journal.
pub fn report(dir: &Path) -> anyhow::Result<ExitCode> {
    let j = bumble_memory::trace::read_journal(dir).map_err(|e| anyhow::anyhow!("{e}"))?;
    let path = bumble_memory::report::write_report(dir).map_err(|e| anyhow::anyhow!("{e}"))?;
    term::out(&format!("report: {}", path.display()));
    if j.end().is_none() {
        term::out(
            "note: the journal has no `end` line: the trial did not finish (killed?); the \
             report shows what was recorded. `bumble run --resume DIR` continues it.",
        );
    }
    if !j.skipped.is_empty() {
        term::out(&format!(
            "note: {} unreadable journal line(s) skipped (a torn last line after a kill is \
             normal)",
            j.skipped.len()
        ));
    }
    Ok(ExitCode::SUCCESS)
}

/// What a trial's arguments ask of its backend, checked against what the backend allows
/// (`bumble_bundle::backends`) before anything is connected or written.
fn check_backend(
    info: &bumble_bundle::backends::BackendInfo,
    args: &RunArgs,
    vlm_spec: &str,
    perception: &str,
    factory: bool,
    resume: bool,
) -> anyhow::Result<()> {
    let name = info.name;
    super::robots::check_built(info)?;
    if !info.oracle {
        if factory {
            anyhow::bail!(
                "--robot {name} cannot use the simulator's oracle: there is no simulator"
            );
        }
        if oracle_spec(vlm_spec) {
            anyhow::bail!(
                "--vlm {vlm_spec} reads simulator ground truth and cannot drive robot `{name}`: use a provider (openai:MODEL, …) or replay:TRACE"
            );
        }
    }
    if perception == "sim" && !info.ground_truth_perception {
        anyhow::bail!(
            "--robot {name} needs --perception gsam@URL (`sim` is the simulator's ground truth)"
        );
    }
    if perception != "sim" && !perception.starts_with("gsam@") {
        anyhow::bail!("unknown perception `{perception}`: use `sim` or `gsam@URL`");
    }
    if info.start_required && args.start.is_none() {
        anyhow::bail!(
            "on robot `{name}`, give --start LANDMARK: the landmark the robot stands at, so bumble knows its floor (it does not teleport)"
        );
    }
    if info.simulator_knobs {
        super::robots::check_sim_options(args)?;
    } else {
        for (flag, given) in [
            ("--clutter", args.clutter.is_some()),
            ("--nan-depth-prob", args.nan_depth_prob.is_some()),
            ("--lidar-dropout-prob", args.lidar_dropout_prob.is_some()),
        ] {
            if given {
                anyhow::bail!(
                    "{flag} is a knob of the simulator; robot `{name}` has none: drop it"
                );
            }
        }
    }
    if resume && !info.re_executable {
        anyhow::bail!(
            "a trial on robot `{name}` cannot be resumed: the robot is not where the journal began, and re-running its steps would move it; start a new trial"
        );
    }
    Ok(())
}

/// Whether a VLM spec is the simulator's privileged oracle (alone or made noisy).
fn oracle_spec(spec: &str) -> bool {
    let spec = spec.trim();
    spec == "oracle" || spec.starts_with("noisy:")
}

/// One trial on any backend: the backend is connected from its registry entry
/// ([`super::robots`]), everything else is the same.
#[allow(clippy::too_many_arguments)]
fn trial(
    bundle: &Bundle,
    info: &bumble_bundle::backends::BackendInfo,
    args: &RunArgs,
    r: &Resolved,
    factory: Option<VlmFactory>,
    recorded: &RunArgs,
    resume: Option<ResumeFrom>,
    op: &OperatorFlags,
    verdicts: Option<String>,
) -> anyhow::Result<TrialResult> {
    let d = &bundle.manifest.defaults;
    let spec_str = args.vlm.clone().unwrap_or_else(|| d.vlm.clone());
    let perception_str = args
        .perception
        .clone()
        .unwrap_or_else(|| d.perception.clone());
    // one world for the loop and the robot: the maps are loaded and inflated once
    let world = Arc::new(super::route::world_of(bundle, &r.building)?);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    let cancel = bumble_vlm::Cancel::new();
    let ctx = bumble_vlm::ProviderContext::new(&r.settings.vlm).with_cancel(cancel.clone());
    // Every configured key is redacted from everything this run writes, used or not.
    bumble_vlm::register_configured_secrets(&r.settings.vlm, &ctx);
    let mut robot = super::robots::connect(
        info,
        super::robots::Connect {
            bundle,
            world: world.clone(),
            args,
            scene: &r.scene,
            seed: r.seed,
            cancel: cancel.clone(),
        },
    )?;
    let vlm: Arc<dyn VlmProvider> = match (factory, robot.oracle.take()) {
        (Some(make), Some(oracle)) => make(oracle, &r.settings)?,
        (None, Some(oracle)) if spec_str.trim() == "oracle" => Arc::new(oracle),
        (None, Some(oracle)) if spec_str.trim().starts_with("noisy:") => {
            // the oracle answering a wrong valid option with probability P (as in `bumble eval`)
            match bumble_eval::decider::DeciderSpec::parse(&spec_str)
                .map_err(|e| anyhow::anyhow!(e))?
            {
                bumble_eval::decider::DeciderSpec::Noisy { p, seed } => {
                    Arc::new(bumble_eval::decider::Noisy::new(
                        Arc::new(oracle.offering_wrong_words()),
                        p,
                        seed ^ r.seed,
                    ))
                }
                _ => anyhow::bail!("VLM spec `{spec_str}`: write noisy:P[:SEED]"),
            }
        }
        // check_backend refused both on a backend without an oracle
        (Some(_), None) => anyhow::bail!("--robot {} has no simulator oracle", info.name),
        (None, _) => {
            let spec = bumble_vlm::VlmSpec::parse(&spec_str).map_err(|e| anyhow::anyhow!("{e}"))?;
            bumble_vlm::build_provider(&spec, &r.settings.vlm, &ctx)
                .map_err(|e| anyhow::anyhow!("{e}"))?
        }
    };
    // the VLM as asked live (lessons for flags must not consume a resume's recorded answers)
    let live_vlm = vlm.clone();
    let vlm: Arc<dyn VlmProvider> = match resume {
        Some(from) => Arc::new(
            bumble_vlm::ReplayProvider::from_journal_text(from.journal_path, &from.journal_text)
                .then_ask(vlm),
        ),
        None => vlm,
    };
    let own = perception_str == "sim" && robot.ground_truth.is_some();
    let perception: Box<dyn Perception> = match (robot.ground_truth.take(), &perception_str) {
        (Some(truth), p) if p == "sim" => truth,
        (_, p) => {
            // check_backend accepted only `sim` (with ground truth) or `gsam@URL`
            let url = p.strip_prefix("gsam@").unwrap_or(p);
            Box::new(
                bumble_perception::gsam::GsamClient::new(
                    url,
                    bumble_perception::gsam::GsamOptions::default(),
                )
                .map_err(|e| anyhow::anyhow!("{e}"))?,
            )
        }
    };
    // the bundle's OCR stage (`perception.ocr`) beside it
    let mut perception = super::ocr::attach(bundle, perception, robot.sim.as_ref(), own)?;
    let ltm = bumble_memory::LongTermMemory::from_bundle(bundle);
    let spec = TrialSpec {
        instruction: r.instruction.clone(),
        task_id: args.task_id.clone(),
        building: r.building.clone(),
        scene: r.scene.clone(),
        seed: r.seed,
        settings: r.settings.clone(),
        max_steps: r.max_steps,
        out_dir: r.out.clone(),
        cancel: cancel.clone(),
    };
    // Every argument is valid: only now does the trace folder appear.
    std::fs::create_dir_all(&r.out)
        .with_context(|| format!("cannot create `{}`", r.out.display()))?;
    std::fs::write(
        r.out.join("run.json"),
        serde_json::to_string_pretty(recorded)?,
    )
    .context("writing run.json")?;
    term::out(&format!(
        "bumble run: {} in {} (scene {}, seed {}, variant {}) on {} with {}{}",
        args.task_id
            .clone()
            .unwrap_or_else(|| "free instruction".into()),
        r.building,
        r.scene,
        r.seed,
        r.settings.variant,
        robot.label,
        vlm.label(),
        if vlm.privileged() {
            " — PRIVILEGED: the oracle reads simulator ground truth"
        } else {
            ""
        }
    ));
    term::out(&format!("instruction: {}", r.instruction));
    let operated = super::console::setup(op, &cancel, &runtime, &r.out, bundle, &live_vlm)?;
    let mut operator = operated.operator(verdicts.as_deref());
    let judge: Option<&mut dyn SuccessJudge> = match &args.task_id {
        Some(_) => Some(robot.judge.as_mut()),
        None => None,
    };
    let backend: &mut dyn RobotBackend = robot.backend.as_mut();
    let spinner = term::Spinner::start();
    let result = runtime.block_on(async {
        let _signals = cancel_on_signals(cancel.clone());
        bumble_agent::run_trial(
            bumble_agent::TrialParts {
                bundle,
                world: &world,
                spec: &spec,
                backend,
                perception: &mut *perception,
                vlm: vlm.clone(),
                ltm: &ltm,
            },
            judge,
            &mut print_step,
            match operator.as_mut() {
                Some(o) => Some(o.as_mut()),
                None => None,
            },
        )
        .await
    });
    drop(spinner);
    operated.finish(&runtime);
    Ok(result)
}

/// SIGINT and SIGTERM cancel the trial: the loop journals an `error` and the `end` line and
/// writes the report, then the process exits 130 / 143. A second signal exits at once.
fn cancel_on_signals(cancel: bumble_vlm::Cancel) -> tokio::task::JoinHandle<()> {
    tokio::spawn(async move {
        let mut signals = super::signals::Signals::listen();
        let mut count = 0u8;
        while let Some(which) = signals.next().await {
            count += 1;
            if count > 1 {
                super::signals::exit_now(which);
            }
            SIGNAL.store(which, Ordering::Relaxed);
            let why = if which == 15 {
                "terminated (SIGTERM)"
            } else {
                "interrupted (Ctrl-C)"
            };
            term::err(&format!(
                "{why}: ending the trial (journal end line and report are written)"
            ));
            cancel.cancel_because(why);
        }
    })
}

fn summarize(result: &TrialResult) {
    term::out("");
    let verdict = match (&result.end, result.success) {
        // Ctrl-C, SIGTERM, the operator's stop: not the task's verdict, and resumable
        (bumble_agent::EndReason::Cancelled, _) => {
            "STOPPED (`bumble run --resume DIR` continues it)"
        }
        (_, Some(true)) => "SUCCESS",
        (_, Some(false)) => "FAILURE",
        (_, None) => "ENDED (no success predicate)",
    };
    term::out(&format!(
        "{verdict} after {} step(s): {}",
        result.steps, result.reason
    ));
    if let Some(j) = &result.judgement {
        term::out(&format!("judgement: {}", j.detail));
    }
    term::out(result.usage.to_string().trim_end_matches('\n'));
    for w in &result.warnings {
        term::err(&format!("warning: {w}"));
    }
    term::out(&format!("trace: {}", result.out_dir.display()));
    if let Some(r) = &result.report {
        term::out(&format!("report: {}", r.display()));
    }
}

/// Re-runs a recorded trial from its answers and checks the decisions are identical. A trace
/// without an `end` line (a killed trial) replays as "partial": its recorded decisions must
/// match, and the replay stops where the recording does.
pub fn replay(
    dir: &Path,
    out: Option<PathBuf>,
    bundle: Option<PathBuf>,
    format: Format,
) -> anyhow::Result<ExitCode> {
    term::human_to_stderr(format == Format::Json);
    let mut args = read_run_json(dir)?;
    if let Some(b) = bundle {
        args.bundle = b;
    }
    re_executable(&args, dir, "replaying")?;
    let partial = bumble_memory::trace::read_journal(dir)
        .map(|j| j.end().is_none() || j.ended_cancelled())
        .unwrap_or(true);
    // the operator's vetoes are part of the recording: the replay refuses the same calls
    let verdicts = std::fs::read_to_string(dir.join(bumble_memory::trace::JOURNAL_FILE)).ok();
    args.vlm = Some(format!("replay:{}", dir.display()));
    let target =
        out.unwrap_or_else(|| free_dir(&PathBuf::from(format!("{}-replay", dir.display()))));
    args.out = Some(target.clone());
    let (code, result) = run_inner(args, None, None, &OperatorFlags::default(), verdicts)?;
    let compared = if partial {
        bumble_agent::compare_decisions_prefix(dir, &target)
    } else {
        bumble_agent::compare_decisions(dir, &target).map(|()| 0)
    };
    let (verdict, code) = match (&compared, partial) {
        (Ok(n), true) => {
            term::out(&format!(
                "replay partial: {} has no `end` line (the trial did not finish); its {n} \
                 recorded decision(s) replayed identically",
                dir.display()
            ));
            ("partial", ExitCode::SUCCESS)
        }
        (Ok(_), false) => {
            term::out(&format!(
                "replay identical: every decision and outcome matches {}",
                dir.display()
            ));
            ("identical", code)
        }
        (Err(e), _) => {
            term::err(&format!("replay DIVERGED from {}: {e}", dir.display()));
            ("diverged", ExitCode::from(exit::FAILED))
        }
    };
    if format == Format::Json {
        let mut v = serde_json::to_value(&result).unwrap_or(serde_json::Value::Null);
        v["replay"] = serde_json::json!(verdict);
        v["replay_error"] = serde_json::json!(compared.err());
        term::json(&v);
    }
    Ok(code)
}
