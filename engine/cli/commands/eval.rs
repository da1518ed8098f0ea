//! `bumble eval`, `bumble dataset build` and `bumble memory collect`: wiring of `bumble-eval`.
//!
//! Exit codes of `bumble eval`: 0 the evaluation ran (whatever the success rate), 2 bad input
//! (suite, flags, spec, folder), 3 more trials failed for infrastructure reasons than the
//! suite's `max_infrastructure_fraction` allows, 130 interrupted (Ctrl-C; `--resume DIR`
//! continues).

use crate::cli::Format;
use bumble_bundle::Bundle;
use bumble_eval::progress::Progress;
use bumble_eval::runner::{EvalError, EvalPlan, RunOptions};
use bumble_eval::{DeciderSpec, Overrides};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

/// Exit code: bad input.
pub const EXIT_INPUT: u8 = 2;
/// Exit code: too many infrastructure failures.
pub const EXIT_INFRA: u8 = 3;
/// Exit code: interrupted.
pub const EXIT_INTERRUPTED: u8 = 130;

/// The flags of `bumble eval`.
#[derive(Debug, Clone)]
pub struct EvalArgs {
    /// Bundle folder.
    pub bundle: PathBuf,
    /// Suite name or file.
    pub suite: Option<String>,
    /// Folder to resume.
    pub resume: Option<PathBuf>,
    /// Dataset folder to evaluate on.
    pub dataset: Option<PathBuf>,
    /// VLM spec.
    pub vlm: Option<String>,
    /// Variants.
    pub variants: Option<String>,
    /// Seeds.
    pub seeds: Option<String>,
    /// Trials in flight.
    pub concurrency: usize,
    /// Output folder.
    pub out: Option<PathBuf>,
    /// Ask the dataset through the provider's batch API.
    pub batch: bool,
    /// Seconds between batch polls.
    pub batch_poll_secs: u64,
    /// Price the plan instead of running it.
    pub dry_run: bool,
    /// Output format.
    pub format: Format,
}

fn input_error(msg: impl std::fmt::Display) -> anyhow::Result<ExitCode> {
    crate::term::err(&format!("error: {msg}"));
    Ok(ExitCode::from(EXIT_INPUT))
}

/// Finds a suite by name (`evals.d/NAME.yaml`) or reads it from a file and checks it.
pub fn load_suite(
    bundle: &Bundle,
    name: &str,
) -> Result<(String, bumble_bundle::suite::Suite), String> {
    if let Some(s) = bundle.suites.get(name) {
        return Ok((name.to_string(), s.clone()));
    }
    let path = Path::new(name);
    if path.is_file() {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read `{}`: {e}", path.display()))?;
        let file = path.display().to_string();
        let suite: bumble_bundle::suite::Suite =
            bumble_bundle::load::parse_yaml(&file, &text, "eval suite")
                .map_err(|d| render(&[d], &file, &text))?;
        let diags = bumble_bundle::suite::check_suite(&file, &suite, &bundle.suite_context());
        if !diags.is_empty() {
            return Err(render(&diags, &file, &text));
        }
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| name.to_string());
        return Ok((stem, suite));
    }
    let known: Vec<&str> = bundle.suites.keys().map(String::as_str).collect();
    Err(format!(
        "no suite `{name}`: suites in evals.d/: {}; or give a path to a suite file",
        if known.is_empty() {
            "(none)".to_string()
        } else {
            known.join(", ")
        }
    ))
}

fn render(diags: &[bumble_bundle::diag::Diagnostic], file: &str, text: &str) -> String {
    let mut sources = bumble_bundle::diag::Sources::new();
    sources.insert(file.to_string(), text.to_string());
    bumble_bundle::diag::render_human(diags, &sources)
}

/// Parses `--seeds 1..N` or `--seeds 1,2,5`.
pub fn parse_seeds(text: &str) -> Result<Vec<u64>, String> {
    if text.contains("..") {
        return bumble_bundle::suite::parse_seed_range(text);
    }
    text.split(',')
        .map(|s| {
            s.trim()
                .parse::<u64>()
                .map_err(|_| format!("--seeds `{text}`: write 1..N or a list like 1,2,5"))
        })
        .collect()
}

fn parse_variants(text: &str) -> Vec<String> {
    text.split(',')
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .collect()
}

fn fresh_out(suite: &str) -> PathBuf {
    let base = PathBuf::from("out").join(format!("eval-{suite}"));
    if !base.exists() {
        return base;
    }
    (2..)
        .map(|i| PathBuf::from(format!("{}-{i}", base.display())))
        .find(|p| !p.exists())
        .unwrap_or(base)
}

/// Ctrl-C cancels the run: a small runtime listens for the signal.
fn ctrl_c_cancel() -> anyhow::Result<(bumble_vlm::Cancel, tokio::runtime::Runtime)> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()?;
    let cancel = bumble_vlm::Cancel::new();
    {
        let _g = rt.enter();
        cancel.cancel_on_ctrl_c();
    }
    Ok((cancel, rt))
}

/// `bumble eval …`.
pub fn eval(args: EvalArgs) -> anyhow::Result<ExitCode> {
    if let Some(ds) = &args.dataset {
        return eval_dataset(&args, ds);
    }
    if let Some(dir) = &args.resume
        && dir.join(bumble_eval::batch::STATE_FILE).exists()
    {
        return resume_batch(&args, dir);
    }
    let (plan, dir, bundle) = match (&args.resume, &args.suite) {
        (Some(_), Some(_)) => return input_error("give --suite NAME or --resume DIR, not both"),
        (None, None) => {
            return input_error(
                "give --suite NAME|FILE (suites live in evals.d/), --resume DIR or --dataset DIR",
            );
        }
        (Some(dir), None) => {
            if args.vlm.is_some() || args.variants.is_some() || args.seeds.is_some() {
                return input_error(
                    "--resume continues the plan in DIR/plan.json; --vlm, --variants and --seeds cannot change it",
                );
            }
            let mut plan = match EvalPlan::read(dir) {
                Ok(p) => p,
                Err(e) => return input_error(e),
            };
            if args.concurrency > 0 {
                plan.concurrency = args.concurrency;
            }
            let bundle = super::load_bundle(&plan.bundle)?;
            if plan.variant_labels.is_empty() {
                // a plan written before variants had labels
                plan.variant_labels = bundle.variant_labels();
            }
            (plan, dir.clone(), bundle)
        }
        (None, Some(name)) => {
            let bundle = super::load_bundle(&args.bundle)?;
            let (suite_name, suite) = match load_suite(&bundle, name) {
                Ok(s) => s,
                Err(e) => return input_error(e),
            };
            let over = Overrides {
                variants: args.variants.as_deref().map(parse_variants),
                seeds: match args.seeds.as_deref().map(parse_seeds).transpose() {
                    Ok(s) => s,
                    Err(e) => return input_error(e),
                },
            };
            let trials = match bumble_eval::expand(&bundle, &suite, &over) {
                Ok(t) => t,
                Err(e) => return input_error(e),
            };
            let vlm = args
                .vlm
                .clone()
                .or(suite.vlm.clone())
                .unwrap_or_else(|| bundle.manifest.defaults.vlm.clone());
            if let Err(e) = DeciderSpec::parse(&vlm) {
                return input_error(e);
            }
            let variants = over
                .variants
                .clone()
                .unwrap_or_else(|| suite.variants.iter().map(|v| v.value.clone()).collect());
            let mut plan = EvalPlan {
                suite: suite_name,
                bundle: args.bundle.clone(),
                vlm,
                concurrency: if args.concurrency == 0 {
                    4
                } else {
                    args.concurrency
                },
                max_infrastructure_fraction: suite.max_infrastructure_fraction,
                rows: suite
                    .rows
                    .iter()
                    .map(|r| (r.id.value.clone(), r.label()))
                    .collect(),
                variants,
                variant_labels: bundle.variant_labels(),
                trials,
            };
            if args.dry_run {
                // A dry run prices the trials: it has no rows and stops at no infrastructure share.
                plan.max_infrastructure_fraction = 1.0;
                plan.rows = Vec::new();
                return dry_run_suite(&bundle, &plan, args.format == Format::Json);
            }
            let dir = args.out.clone().unwrap_or_else(|| fresh_out(&plan.suite));
            if dir.join("plan.json").exists() || dir.join("results.jsonl").exists() {
                return input_error(format!(
                    "`{}` already holds an evaluation; continue it with `bumble eval --resume {}` or choose another --out",
                    dir.display(),
                    dir.display()
                ));
            }
            if let Err(e) = std::fs::create_dir_all(&dir) {
                return input_error(format!("cannot create `{}`: {e}", dir.display()));
            }
            if let Err(e) = plan.write(&dir) {
                return input_error(e);
            }
            (plan, dir, bundle)
        }
    };
    let json = args.format == Format::Json;
    let spec = DeciderSpec::parse(&plan.vlm).map_err(|e| anyhow::anyhow!(e))?;
    if let Some(note) = concurrency_note(&spec, plan.concurrency, &bundle) {
        crate::term::err(&note);
    }
    let done_before = bumble_eval::results::read(&dir)
        .map(|(r, _)| r.len() as u64)
        .unwrap_or(0);
    if !json {
        crate::term::out(&format!(
            "bumble eval: suite {} · {} trials ({} done before) · {} at a time · VLM {}{}\nresults: {}",
            plan.suite,
            plan.trials.len(),
            done_before,
            plan.concurrency,
            plan.vlm,
            if spec.privileged() {
                " — PRIVILEGED: reads simulator ground truth"
            } else {
                ""
            },
            dir.display()
        ));
    }
    let progress = Arc::new(Progress::new(plan.trials.len() as u64, done_before, json));
    let (cancel, _rt) = ctrl_c_cancel()?;
    let p2 = progress.clone();
    let opts = RunOptions {
        cancel: cancel.clone(),
        on_trial: Some(Arc::new(move |r, t| p2.trial(r, t))),
        ..RunOptions::default()
    };
    let outcome = match bumble_eval::run(&bundle, &plan, &dir, &opts) {
        Ok(o) => o,
        Err(EvalError::Input(e)) => return input_error(e),
        Err(e) => {
            progress.finish();
            crate::term::err(&format!("error: {e}"));
            return Ok(ExitCode::from(EXIT_INFRA));
        }
    };
    progress.finish();
    if json {
        crate::term::raw(&serde_json::to_string_pretty(&outcome.summary)?);
    } else {
        crate::term::out(&format!(
            "\n{}",
            bumble_eval::stats::table_md(&outcome.summary)
        ));
        crate::term::out(&format!(
            "wrote {}/results.jsonl, summary.json, table.md, table.csv, report.html",
            dir.display()
        ));
    }
    if outcome.interrupted {
        crate::term::err(&format!(
            "interrupted: {} of {} trials finished; continue with `bumble eval --resume {}`",
            outcome.records.len(),
            plan.trials.len(),
            dir.display()
        ));
        return Ok(ExitCode::from(EXIT_INTERRUPTED));
    }
    if outcome.infrastructure_fraction > plan.max_infrastructure_fraction {
        crate::term::err(&format!(
            "error: {:.0} % of the trials failed for infrastructure reasons (VLM, robot, timeouts), more than the suite allows ({:.0} %); see the `infrastructure` rows of {}/results.jsonl",
            outcome.infrastructure_fraction * 100.0,
            plan.max_infrastructure_fraction * 100.0,
            dir.display()
        ));
        return Ok(ExitCode::from(EXIT_INFRA));
    }
    Ok(ExitCode::SUCCESS)
}

fn eval_dataset(args: &EvalArgs, ds: &Path) -> anyhow::Result<ExitCode> {
    if args.suite.is_some() || args.resume.is_some() || args.seeds.is_some() {
        return input_error(
            "--dataset evaluates the dataset's items: --suite, --resume and --seeds do not apply",
        );
    }
    let bundle = super::load_bundle(&args.bundle)?;
    let vlm = args
        .vlm
        .clone()
        .unwrap_or_else(|| bundle.manifest.defaults.vlm.clone());
    if let Err(e) = DeciderSpec::parse(&vlm) {
        return input_error(e);
    }
    let variants = args
        .variants
        .as_deref()
        .map(parse_variants)
        .unwrap_or_else(|| vec!["bumble".to_string()]);
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| ds.join(format!("eval-{}", vlm.replace([':', '/', '@'], "_"))));
    let json = args.format == Format::Json;
    if args.dry_run {
        return match bumble_eval::dry_run::dataset(&bundle, ds, &vlm, &variants) {
            Ok(r) => print_dry_run(&r, json),
            Err(e) => input_error(e),
        };
    }
    if args.batch {
        if out.join(bumble_eval::batch::STATE_FILE).exists() {
            return input_error(format!(
                "`{}` already holds a batch run; continue it with `bumble eval --resume {}` (it \
                 re-attaches to its batches) or choose another --out",
                out.display(),
                out.display()
            ));
        }
        if let Err(e) = std::fs::create_dir_all(&out) {
            return input_error(format!("cannot create `{}`: {e}", out.display()));
        }
        let mut run = bumble_eval::batch::BatchRun {
            purpose: bumble_eval::batch::Purpose::Eval,
            bundle: args.bundle.clone(),
            dataset: ds.to_path_buf(),
            vlm,
            variants,
            poll_secs: args.batch_poll_secs,
            submitting: None,
            submitted_all: false,
            batches: Vec::new(),
        };
        if let Err(e) = run.write(&out) {
            return input_error(e);
        }
        return run_batch(&bundle, &mut run, &out, json);
    }
    let mut log = |l: &str| {
        if !json {
            crate::term::out(l);
        }
    };
    match bumble_eval::dataset::evaluate(&bundle, ds, &vlm, &variants, &out, None, &mut log) {
        Ok(s) => {
            print_dataset_summary(&s, &out, json)?;
            Ok(ExitCode::SUCCESS)
        }
        Err(e) => input_error(e),
    }
}

fn dry_run_suite(bundle: &Bundle, plan: &EvalPlan, json: bool) -> anyhow::Result<ExitCode> {
    if !json {
        crate::term::out(&format!(
            "bumble eval --dry-run: suite {} · {} trials with the oracle in the simulator · priced for {}",
            plan.suite,
            plan.trials.len(),
            plan.vlm
        ));
    }
    let (cancel, _rt) = ctrl_c_cancel()?;
    match bumble_eval::dry_run::suite(bundle, plan, &cancel) {
        Ok(r) => print_dry_run(&r, json),
        Err(e) => input_error(e),
    }
}

fn print_dry_run(r: &bumble_eval::dry_run::DryRun, json: bool) -> anyhow::Result<ExitCode> {
    if json {
        crate::term::raw(&serde_json::to_string_pretty(r)?);
    } else {
        crate::term::out(&bumble_eval::dry_run::text(r));
    }
    Ok(ExitCode::SUCCESS)
}

fn print_dataset_summary(
    s: &bumble_eval::dataset::DatasetSummary,
    out: &Path,
    json: bool,
) -> anyhow::Result<()> {
    if json {
        crate::term::raw(&serde_json::to_string_pretty(s)?);
    } else {
        crate::term::out(&format!("\n{}", bumble_eval::dataset::table_md(s)));
        if let Some(cost) = &s.cost {
            crate::term::out(&cost.to_string());
        }
        crate::term::out(&format!(
            "wrote {}/answers.jsonl, summary.json, table.md",
            out.display()
        ));
    }
    Ok(())
}

/// `bumble eval --resume DIR` of a batch run: re-attaches to the batches DIR/batch.json names.
fn resume_batch(args: &EvalArgs, dir: &Path) -> anyhow::Result<ExitCode> {
    if args.vlm.is_some() || args.variants.is_some() || args.seeds.is_some() || args.batch {
        return input_error(
            "--resume continues the batch run in DIR/batch.json; --vlm, --variants, --seeds and --batch cannot change it",
        );
    }
    let mut run = match bumble_eval::batch::BatchRun::read(dir) {
        Ok(Some(r)) => r,
        Ok(None) => return input_error(format!("`{}` holds no batch run", dir.display())),
        Err(e) => return input_error(e),
    };
    let bundle = super::load_bundle(&run.bundle)?;
    let json = args.format == Format::Json;
    run_batch(&bundle, &mut run, dir, json)
}

fn run_batch(
    bundle: &Bundle,
    run: &mut bumble_eval::batch::BatchRun,
    out: &Path,
    json: bool,
) -> anyhow::Result<ExitCode> {
    use bumble_eval::batch::{BatchError, BatchOptions, Purpose};
    let (cancel, _rt) = ctrl_c_cancel()?;
    let opts = BatchOptions { cancel };
    let mut log = |l: &str| {
        if !json {
            crate::term::out(l);
        }
    };
    if !json {
        crate::term::out(&format!(
            "batch run: dataset {} · {} · variants {} · state in {}",
            run.dataset.display(),
            run.vlm,
            run.variants.join(","),
            out.join(bumble_eval::batch::STATE_FILE).display()
        ));
    }
    let result = match &run.purpose {
        Purpose::Eval => bumble_eval::batch::evaluate(bundle, run, out, &opts, &mut log)
            .map(|s| print_dataset_summary(&s, out, json)),
        Purpose::Collect { memory_dir, .. } => {
            let memory_dir = memory_dir.clone();
            bumble_eval::batch::collect(bundle, run, out, &opts, &mut log).map(|written| {
                crate::term::out(&format!(
                    "{} lesson(s) written into {}",
                    written.len(),
                    memory_dir.display()
                ));
                Ok(())
            })
        }
    };
    match result {
        Ok(printed) => {
            printed?;
            Ok(ExitCode::SUCCESS)
        }
        Err(BatchError::Input(e)) => input_error(e),
        Err(BatchError::Interrupted) => {
            crate::term::err(&format!(
                "interrupted; the batches go on at the provider: continue with `bumble eval --resume {}`",
                out.display()
            ));
            Ok(ExitCode::from(EXIT_INTERRUPTED))
        }
        Err(BatchError::Provider(e)) => {
            crate::term::err(&format!("error: {e}"));
            crate::term::err(&format!(
                "the batch run's state is in {}; `bumble eval --resume {}` continues it",
                out.join(bumble_eval::batch::STATE_FILE).display(),
                out.display()
            ));
            Ok(ExitCode::from(EXIT_INFRA))
        }
    }
}

/// `bumble dataset build`.
pub fn dataset_build(
    bundle_dir: &Path,
    suite: &str,
    seeds: Option<&str>,
    out: &Path,
) -> anyhow::Result<ExitCode> {
    let bundle = super::load_bundle(bundle_dir)?;
    let (name, s) = match load_suite(&bundle, suite) {
        Ok(s) => s,
        Err(e) => return input_error(e),
    };
    if out.join("dataset.json").exists() {
        return input_error(format!("`{}` already holds a dataset", out.display()));
    }
    let over = Overrides {
        variants: Some(vec!["bumble".to_string()]),
        seeds: match seeds.map(parse_seeds).transpose() {
            Ok(s) => s,
            Err(e) => return input_error(e),
        },
    };
    let trials = match bumble_eval::expand(&bundle, &s, &over) {
        Ok(t) => t,
        Err(e) => return input_error(e),
    };
    crate::term::out(&format!(
        "bumble dataset build: {} oracle trials of suite {name} → {}",
        trials.len(),
        out.display()
    ));
    let mut log = |l: &str| crate::term::out(l);
    match bumble_eval::dataset::build(&bundle, &name, trials, out, &mut log) {
        Ok(ds) => {
            let mut per: std::collections::BTreeMap<String, usize> = Default::default();
            for i in &ds.items {
                *per.entry(format!(
                    "{} {}{}",
                    i.stage,
                    i.skill,
                    i.parameter
                        .as_ref()
                        .map(|p| format!(".{p}"))
                        .unwrap_or_default()
                ))
                .or_default() += 1;
            }
            crate::term::out(&format!(
                "{} items from {} trials:",
                ds.items.len(),
                ds.trials.len()
            ));
            for (k, n) in per {
                crate::term::out(&format!("  {n:>4}  {k}"));
            }
            Ok(ExitCode::SUCCESS)
        }
        Err(e) => {
            crate::term::err(&format!("error: {e}"));
            Ok(ExitCode::from(EXIT_INFRA))
        }
    }
}

/// `bumble memory collect` (`batch`: the seconds between polls of a batch run).
pub fn memory_collect(
    bundle_dir: &Path,
    dataset: &Path,
    vlm: &str,
    per_skill: usize,
    variant: &str,
    batch: Option<u64>,
) -> anyhow::Result<ExitCode> {
    let bundle = super::load_bundle(bundle_dir)?;
    if let Err(e) = DeciderSpec::parse(vlm) {
        return input_error(e);
    }
    let dir = bumble_memory::add::memory_dir(&bundle);
    if let Some(poll_secs) = batch {
        let out = dataset.join("collect-batch");
        let fresh = bumble_eval::batch::BatchRun {
            purpose: bumble_eval::batch::Purpose::Collect {
                per_skill,
                memory_dir: dir.clone(),
            },
            bundle: bundle_dir.to_path_buf(),
            dataset: dataset.to_path_buf(),
            vlm: vlm.to_string(),
            variants: vec![variant.to_string()],
            poll_secs,
            submitting: None,
            submitted_all: false,
            batches: Vec::new(),
        };
        let mut run = match bumble_eval::batch::BatchRun::read(&out) {
            Err(e) => return input_error(e),
            // the same command again re-attaches to the batches of the run it started
            Ok(Some(old))
                if old.vlm == fresh.vlm
                    && old.variants == fresh.variants
                    && old.purpose == fresh.purpose =>
            {
                crate::term::out(&format!(
                    "continuing the batch run in {}",
                    out.join(bumble_eval::batch::STATE_FILE).display()
                ));
                old
            }
            Ok(Some(old)) => {
                return input_error(format!(
                    "{} holds a batch run of {} under variant {}; finish it with the same \
                     command, or remove the folder to start another",
                    out.join(bumble_eval::batch::STATE_FILE).display(),
                    old.vlm,
                    old.variants.join(",")
                ));
            }
            Ok(None) => {
                if let Err(e) = std::fs::create_dir_all(&out)
                    .map_err(|e| e.to_string())
                    .and_then(|()| fresh.write(&out))
                {
                    return input_error(format!(
                        "cannot start the batch run in {}: {e}",
                        out.display()
                    ));
                }
                fresh
            }
        };
        return run_batch(&bundle, &mut run, &out, false);
    }
    let mut log = |l: &str| crate::term::out(l);
    match bumble_eval::dataset::collect(
        &bundle, dataset, vlm, variant, per_skill, &dir, None, &mut log,
    ) {
        Ok(written) => {
            crate::term::out(&format!(
                "{} lesson(s) written into {}",
                written.len(),
                dir.display()
            ));
            Ok(ExitCode::SUCCESS)
        }
        Err(e) => input_error(e),
    }
}

/// When more trials run at once than `vlm.concurrency` lets requests be in flight, the extra
/// trials wait on the provider's limiter: say so, and how to raise it, rather than run slower
/// than asked without a word. Only HTTP providers share that limiter.
fn concurrency_note(spec: &DeciderSpec, trials_at_once: usize, bundle: &Bundle) -> Option<String> {
    let DeciderSpec::Provider(bumble_vlm::VlmSpec::Http { .. }) = spec else {
        return None;
    };
    let limit = bundle.manifest.vlm.concurrency.max(1);
    (trials_at_once > limit).then(|| {
        format!(
            "note: --concurrency {trials_at_once} runs {trials_at_once} trials at a time, but \
             vlm.concurrency in {} allows {limit} VLM request(s) in flight, so at most {limit} \
             trial(s) wait on the VLM at once; to use {trials_at_once}, set `vlm: {{ concurrency: \
             {trials_at_once} }}` there (within your provider's rate limit)",
            bundle.root.join("bumble.yaml").display()
        )
    })
}
