//! One module per command; `dispatch` routes a parsed command to it.

pub mod building;
pub mod console;
pub mod eval;
#[cfg(feature = "mcap")]
pub mod export;
pub mod landmarks;
pub mod lint;
pub mod memory;
pub mod ocr;
pub mod robots;
pub mod route;
pub mod run;
pub mod run_args;
pub mod schema;
#[cfg(feature = "serve")]
pub mod serve;
mod signals;
pub mod sim;
pub mod tasks;

use crate::cli::{Command, DatasetCommand, ExportCommand, MemoryCommand, SimCommand};
use std::process::ExitCode;

/// Runs a parsed command.
pub fn dispatch(cmd: Command) -> anyhow::Result<ExitCode> {
    match cmd {
        Command::Lint {
            bundle,
            bundle_flag,
            format,
        } => lint::run(
            &bundle
                .or(bundle_flag)
                .unwrap_or_else(|| std::path::PathBuf::from(".")),
            format,
        ),
        Command::Building(c) => building::run(c),
        Command::Landmarks(c) => landmarks::run(c),
        Command::Schema { kind, write } => schema::run(kind.as_deref(), write.as_deref()),
        Command::Tasks {
            bundle,
            building,
            format,
        } => tasks::run(&bundle, building.as_deref(), format),
        Command::Route {
            bundle,
            building,
            from,
            to,
            format,
        } => route::route(&bundle, &building, &from, &to, format),
        Command::Run(f) if f.resume.is_some() => {
            let f = *f;
            let op = console::OperatorFlags {
                ui: f.ui,
                ui_token: f.ui_token,
                confirm: f.confirm,
            };
            let dir = f.resume.unwrap_or_default();
            run::resume(&dir, f.vlm, f.format, op)
        }
        Command::Run(f) => {
            let f = *f;
            let dry_run = f.dry_run;
            let op = console::OperatorFlags {
                ui: f.ui,
                ui_token: f.ui_token,
                confirm: f.confirm,
            };
            let args = run::RunArgs {
                bundle: f.bundle,
                building: f.building,
                task: f.task,
                task_id: f.task_id,
                variant_index: f.variant_index,
                scene: f.scene,
                robot: f.robot,
                vlm: f.vlm,
                perception: f.perception,
                seed: f.seed,
                max_steps: f.max_steps,
                out: f.out,
                variant: f.variant,
                clutter: f.clutter,
                nan_depth_prob: f.nan_depth_prob,
                lidar_dropout_prob: f.lidar_dropout_prob,
                start: f.start,
            };
            if dry_run {
                run::dry_run(args, f.format)
            } else {
                run::run_cli(args, f.format, op)
            }
        }
        Command::Replay {
            dir,
            out,
            bundle,
            format,
        } => run::replay(&dir, out, bundle, format),
        Command::Report { dir } => run::report(&dir),
        Command::View {
            dir,
            ui,
            ui_token,
            bundle,
            vlm,
        } => console::view(&dir, &ui, ui_token, bundle, vlm),
        Command::Sim(SimCommand::View {
            bundle,
            building,
            scene,
            seed,
            at,
            out,
            depth,
            instances,
        }) => sim::view(
            &bundle,
            &building,
            scene.as_deref(),
            seed,
            at.as_deref(),
            &out,
            depth.as_deref(),
            instances.as_deref(),
        ),
        #[cfg(feature = "serve")]
        Command::Sim(SimCommand::Serve {
            bundle,
            ros2,
            building,
            task_id,
            scene,
            seed,
            start,
            gsam,
            rate_hz,
            max_secs,
            no_obstacles,
        }) => serve::serve(serve::ServeArgs {
            bundle,
            building,
            task_id,
            scene,
            seed,
            start,
            ros2,
            gsam,
            rate_hz,
            max_secs,
            no_obstacles,
        }),
        #[cfg(not(feature = "serve"))]
        Command::Sim(SimCommand::Serve { .. }) => {
            Err(missing_feature("serve", "`bumble sim serve`"))
        }
        Command::Sim(SimCommand::RenderLandmarks { bundle, building }) => {
            sim::render_landmarks(&bundle, &building)
        }
        Command::Memory(MemoryCommand::Add {
            bundle,
            trace,
            step,
            correct,
            lesson,
            stage,
            parameter,
            vlm,
            format,
        }) => memory::add(
            &bundle, &trace, step, &correct, lesson, stage, parameter, vlm, format,
        ),
        Command::Eval(f) => eval::eval(eval::EvalArgs {
            bundle: f.bundle,
            suite: f.suite,
            resume: f.resume,
            dataset: f.dataset,
            vlm: f.vlm,
            variants: f.variants,
            seeds: f.seeds,
            concurrency: f.concurrency.unwrap_or(0),
            out: f.out,
            batch: f.batch,
            batch_poll_secs: f.batch_poll_secs,
            dry_run: f.dry_run,
            format: f.format,
        }),
        #[cfg(feature = "mcap")]
        Command::Export(ExportCommand::Mcap { trace, out, format }) => {
            export::mcap(&trace, &out, format)
        }
        #[cfg(not(feature = "mcap"))]
        Command::Export(ExportCommand::Mcap { .. }) => {
            Err(missing_feature("mcap", "`bumble export mcap`"))
        }
        Command::Dataset(DatasetCommand::Build {
            bundle,
            suite,
            seeds,
            out,
        }) => eval::dataset_build(&bundle, &suite, seeds.as_deref(), &out),
        Command::Memory(MemoryCommand::Collect(f)) => eval::memory_collect(
            &f.bundle,
            &f.dataset,
            &f.vlm,
            f.per_skill,
            &f.variant,
            f.batch.then_some(f.batch_poll_secs),
        ),
        Command::Map {
            bundle,
            building,
            floor,
            out,
            route,
            generate,
        } => {
            if generate {
                route::generate(&bundle, &building)
            } else {
                match (floor, out) {
                    (Some(f), Some(o)) => route::map(&bundle, &building, f, &o, route.as_deref()),
                    _ => anyhow::bail!("--floor and --out are required (or --generate)"),
                }
            }
        }
    }
}

/// The usage error (exit 2) of a command or option this bumble was built without: `what`
/// needs the cargo feature `feature` (on by default).
pub fn missing_feature(feature: &str, what: &str) -> anyhow::Error {
    anyhow::anyhow!(
        "{what} needs the cargo feature `{feature}`, which this bumble was built without: \
         rebuild with it (`cargo build --features {feature}`, or `cargo install` without \
         --no-default-features: every feature is on by default)"
    )
}

/// Errors about positions and images: what `bumble map` shows and `bumble sim
/// render-landmarks` fixes, so they do not stop those commands.
pub const POSITION_CODES: &[&str] = &[
    bumble_bundle::diag::codes::LANDMARK_OUTSIDE,
    bumble_bundle::diag::codes::LANDMARK_OCCUPIED,
    bumble_bundle::diag::codes::LANDMARK_IMAGE,
    bumble_bundle::diag::codes::LANDMARK_SPACE,
    bumble_bundle::diag::codes::EDGE_NO_PATH,
    bumble_bundle::diag::codes::ELEVATOR_POSE,
    bumble_bundle::diag::codes::DOOR_PLACEMENT,
    bumble_bundle::diag::codes::SCENE_INVALID,
];

/// What lint checks against that bumble-bundle cannot see: the VLM providers bumble-vlm
/// registers (its `DIALECTS`, the one list), so `defaults.vlm: opnai:gpt-4o` is an error.
pub fn lint_options() -> bumble_bundle::LintOptions<'static> {
    static NAMES: std::sync::OnceLock<Vec<&'static str>> = std::sync::OnceLock::new();
    bumble_bundle::LintOptions {
        providers: NAMES.get_or_init(bumble_vlm::providers::names),
    }
}

/// Loads a bundle for a command on one building that helps fix some errors (`what` names the
/// command): errors elsewhere, or with a code in `tolerated`, are reported as a warning and
/// the command runs; other errors in the building's files stop it like [`load_bundle`].
pub fn load_bundle_for(
    dir: &std::path::Path,
    building: &str,
    tolerated: &[&str],
    what: &str,
) -> anyhow::Result<bumble_bundle::Bundle> {
    let b = bumble_bundle::Bundle::load_for_building(dir, building, tolerated).map_err(|report| {
        anyhow::anyhow!(
            "the bundle at `{}` has errors that stop {what} on building `{building}`; fix them first (`bumble lint {}`):\n\n{}",
            dir.display(),
            dir.display(),
            report.human()
        )
    })?;
    let errors = b
        .warnings
        .iter()
        .filter(|d| d.severity == bumble_bundle::Severity::Error)
        .count();
    if errors > 0 {
        crate::term::err(&format!(
            "warning: the bundle has {errors} error(s) that do not stop {what}; running anyway (see `bumble lint {}`)",
            dir.display()
        ));
    }
    Ok(b)
}

/// Loads a bundle or turns its lint report into an error that says what to fix.
pub fn load_bundle(dir: &std::path::Path) -> anyhow::Result<bumble_bundle::Bundle> {
    bumble_bundle::Bundle::load_with(dir, &lint_options()).map_err(|report| {
        anyhow::anyhow!(
            "the bundle at `{}` has errors; fix them first (`bumble lint {}`):\n\n{}",
            dir.display(),
            dir.display(),
            report.human()
        )
    })
}

/// The ids of a building's landmarks, in file order.
pub(crate) fn landmark_ids(bb: &bumble_bundle::BuildingBundle) -> Vec<&str> {
    bb.config
        .landmarks
        .iter()
        .map(|l| l.id.value.as_str())
        .collect()
}

/// The hint for `id`, which is none of the landmarks `ids`: a close name, else the whole list
/// (a robot's user must find where it stands).
pub(crate) fn landmark_hint(ids: &[&str], id: &str) -> String {
    match bumble_bundle::diag::suggest(id, ids.iter().copied()) {
        Some(s) => format!("did you mean `{s}`?"),
        None => format!("its landmarks: {}", ids.join(", ")),
    }
}
