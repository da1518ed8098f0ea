//! `bumble run` and `bumble replay`: one trial on a robot backend with a VLM, traced to a folder.
//!
//! The run's own arguments are written to `run.json` in the trace folder, so `bumble replay DIR`
//! can rebuild the same simulator and re-run the trial from the recorded answers.

use anyhow::Context as _;
use bumble_agent::{Settings, StepEvent, TrialResult, TrialSpec};
use bumble_bundle::Bundle;
use bumble_core::{Perception, RobotBackend, SuccessJudge, VlmProvider};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

/// Everything that defines a trial (what `run.json` holds).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RunArgs {
    /// Bundle folder.
    pub bundle: PathBuf,
    /// Building (inferred from the task when a task id is given).
    pub building: Option<String>,
    /// Free instruction.
    pub task: Option<String>,
    /// Task id.
    pub task_id: Option<String>,
    /// Instruction variant of the task.
    pub variant_index: usize,
    /// Scene (default: the task's, else `default`).
    pub scene: Option<String>,
    /// Robot backend.
    pub robot: Option<String>,
    /// VLM spec.
    pub vlm: Option<String>,
    /// Perception source.
    pub perception: Option<String>,
    /// Seed.
    pub seed: Option<u64>,
    /// Step budget.
    pub max_steps: Option<u32>,
    /// Trace folder.
    pub out: Option<PathBuf>,
    /// Variant (ablation) name.
    pub variant: Option<String>,
    /// Clutter knob: few | many.
    pub clutter: Option<String>,
    /// Probability of a NaN region in a depth frame.
    pub nan_depth_prob: Option<f64>,
    /// Probability of a lidar dropout per navigation.
    pub lidar_dropout_prob: Option<f64>,
    /// Start landmark (default: drawn from the seed).
    pub start: Option<String>,
}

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
                anyhow::anyhow!("no task `{id}` in the bundle; list them with `bumble tasks`")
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
            (
                ins,
                b,
                args.scene.clone().unwrap_or_else(|| t.scene.value.clone()),
                t.max_steps,
            )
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
    let settings = Settings::resolve(bundle, &variant).map_err(|e| anyhow::anyhow!("{e}"))?;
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
    println!(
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
    );
}

/// Builds the VLM from the simulator's oracle instead of the `--vlm` spec (tests use it to put
/// the oracle behind a real HTTP server).
pub type VlmFactory =
    Box<dyn FnOnce(bumble_sim::Oracle, &Settings) -> anyhow::Result<Arc<dyn VlmProvider>>>;

/// Runs one trial; exit 0 on task success, 1 on failure.
pub fn run(args: RunArgs) -> anyhow::Result<ExitCode> {
    run_with(args, None).map(|(code, _)| code)
}

/// [`run`] with an optional VLM factory; also returns the trial's result.
pub fn run_with(
    args: RunArgs,
    factory: Option<VlmFactory>,
) -> anyhow::Result<(ExitCode, TrialResult)> {
    let bundle = super::load_bundle(&args.bundle)?;
    let r = resolve(&bundle, &args)?;
    if r.out.exists()
        && std::fs::read_dir(&r.out)
            .map(|mut d| d.next().is_some())
            .unwrap_or(false)
    {
        anyhow::bail!(
            "the trace folder `{}` is not empty; choose another --out (traces are never overwritten)",
            r.out.display()
        );
    }
    std::fs::create_dir_all(&r.out)
        .with_context(|| format!("cannot create `{}`", r.out.display()))?;
    let mut recorded = args.clone();
    recorded.out = Some(r.out.clone());
    std::fs::write(
        r.out.join("run.json"),
        serde_json::to_string_pretty(&recorded)?,
    )
    .context("writing run.json")?;
    let result = trial(&bundle, &args, &r, factory)?;
    summarize(&result);
    let code = match result.success {
        Some(true) => ExitCode::SUCCESS,
        Some(false) => ExitCode::from(1),
        None => {
            if matches!(result.end, bumble_agent::EndReason::Done) {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            }
        }
    };
    Ok((code, result))
}

fn sim_options(args: &RunArgs) -> anyhow::Result<bumble_sim::SimOptions> {
    let mut o = bumble_sim::SimOptions::default();
    if let Some(c) = &args.clutter {
        o.clutter = Some(c.parse().map_err(|e: String| anyhow::anyhow!(e))?);
    }
    for (name, p) in [
        ("--nan-depth-prob", args.nan_depth_prob),
        ("--lidar-dropout-prob", args.lidar_dropout_prob),
    ] {
        if let Some(p) = p
            && !(0.0..=1.0).contains(&p)
        {
            anyhow::bail!("{name} must be a probability between 0 and 1, got {p}");
        }
    }
    o.nan_depth_prob = args.nan_depth_prob;
    o.lidar_dropout_prob = args.lidar_dropout_prob;
    o.start_landmark = args.start.clone();
    Ok(o)
}

fn trial(
    bundle: &Bundle,
    args: &RunArgs,
    r: &Resolved,
    factory: Option<VlmFactory>,
) -> anyhow::Result<TrialResult> {
    let d = &bundle.manifest.defaults;
    let robot = args.robot.clone().unwrap_or_else(|| d.robot.clone());
    if robot != "sim" {
        anyhow::bail!(
            "robot backend `{robot}` is not available in this build: use --robot sim (the ROS 2 backend is not built yet)"
        );
    }
    let world = super::route::world_of(bundle, &r.building)?;
    let opts = sim_options(args)?;
    let set = match &args.task_id {
        Some(id) => bumble_sim::SimSet::for_task(bundle, id, r.seed, opts),
        None => bumble_sim::build(bundle, &r.building, &r.scene, r.seed, opts),
    }
    .map_err(|e| anyhow::anyhow!("simulator: {e}"))?;
    let bumble_sim::SimSet {
        mut backend,
        perception: sim_perception,
        mut judge,
        oracle,
        ..
    } = set;

    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    let cancel = bumble_vlm::Cancel::new();
    let spec_str = args.vlm.clone().unwrap_or_else(|| d.vlm.clone());
    let vlm: Arc<dyn VlmProvider> = if let Some(make) = factory {
        make(oracle, &r.settings)?
    } else if spec_str == "oracle" {
        Arc::new(oracle)
    } else {
        let spec = bumble_vlm::VlmSpec::parse(&spec_str).map_err(|e| anyhow::anyhow!("{e}"))?;
        let ctx = bumble_vlm::ProviderContext::new(&r.settings.vlm).with_cancel(cancel.clone());
        bumble_vlm::build_provider(&spec, &r.settings.vlm, &ctx)
            .map_err(|e| anyhow::anyhow!("{e}"))?
    };
    let perception_str = args
        .perception
        .clone()
        .unwrap_or_else(|| d.perception.clone());
    let mut gsam;
    let mut sim_p = sim_perception;
    let perception: &mut dyn Perception = if perception_str == "sim" {
        &mut sim_p
    } else if let Some(url) = perception_str.strip_prefix("gsam@") {
        gsam = bumble_perception::gsam::GsamClient::new(
            url,
            bumble_perception::gsam::GsamOptions::default(),
        )
        .map_err(|e| anyhow::anyhow!("{e}"))?;
        &mut gsam
    } else {
        anyhow::bail!("unknown perception `{perception_str}`: use `sim` or `gsam@URL`");
    };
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
    println!(
        "bumble run: {} in {} (scene {}, seed {}, variant {}) with {}{}",
        args.task_id
            .clone()
            .unwrap_or_else(|| "free instruction".into()),
        r.building,
        r.scene,
        r.seed,
        r.settings.variant,
        vlm.label(),
        if vlm.privileged() {
            " — PRIVILEGED: the oracle reads simulator ground truth"
        } else {
            ""
        }
    );
    println!("instruction: {}", r.instruction);
    let has_task = args.task_id.is_some();
    let backend_dyn: &mut dyn RobotBackend = &mut backend;
    let judge_dyn: Option<&mut dyn SuccessJudge> = if has_task { Some(&mut judge) } else { None };
    let result = runtime.block_on(async {
        let _ctrl_c = cancel.cancel_on_ctrl_c();
        bumble_agent::run_trial(
            bundle,
            &world,
            &spec,
            backend_dyn,
            perception,
            vlm.clone(),
            judge_dyn,
            &ltm,
            &mut print_step,
        )
        .await
    });
    Ok(result)
}

fn summarize(result: &TrialResult) {
    println!();
    let verdict = match result.success {
        Some(true) => "SUCCESS",
        Some(false) => "FAILURE",
        None => "ENDED (no success predicate)",
    };
    println!(
        "{verdict} after {} step(s): {}",
        result.steps, result.reason
    );
    if let Some(j) = &result.judgement {
        println!("judgement: {}", j.detail);
    }
    print!("{}", result.usage);
    for w in &result.warnings {
        println!("warning: {w}");
    }
    println!("trace: {}", result.out_dir.display());
    if let Some(r) = &result.report {
        println!("report: {}", r.display());
    }
}

/// Re-runs a recorded trial from its answers and checks the decisions are identical.
pub fn replay(dir: &Path, out: Option<PathBuf>) -> anyhow::Result<ExitCode> {
    let text = std::fs::read_to_string(dir.join("run.json")).with_context(|| {
        format!(
            "`{}` has no run.json: is it a bumble trace folder?",
            dir.display()
        )
    })?;
    let mut args: RunArgs = serde_json::from_str(&text)
        .with_context(|| format!("reading {}/run.json", dir.display()))?;
    args.vlm = Some(format!("replay:{}", dir.display()));
    let target =
        out.unwrap_or_else(|| free_dir(&PathBuf::from(format!("{}-replay", dir.display()))));
    args.out = Some(target.clone());
    let code = run(args)?;
    match bumble_agent::compare_decisions(dir, &target) {
        Ok(()) => {
            println!(
                "replay identical: every decision and outcome matches {}",
                dir.display()
            );
            Ok(code)
        }
        Err(e) => {
            eprintln!("replay DIVERGED from {}: {e}", dir.display());
            Ok(ExitCode::from(1))
        }
    }
}
