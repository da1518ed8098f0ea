//! One module per command; `dispatch` routes a parsed command to it.

pub mod lint;
pub mod route;
pub mod schema;
pub mod tasks;

use crate::cli::Command;
use std::process::ExitCode;

/// Runs a parsed command.
pub fn dispatch(cmd: Command) -> anyhow::Result<ExitCode> {
    match cmd {
        Command::Lint { bundle, format } => lint::run(&bundle, format),
        Command::Schema { kind, write } => schema::run(kind.as_deref(), write.as_deref()),
        Command::Tasks { bundle, building, format } => tasks::run(&bundle, building.as_deref(), format),
        Command::Route { bundle, building, from, to, format } => route::route(&bundle, &building, &from, &to, format),
        Command::Map { bundle, building, floor, out, route, generate } => {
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

/// Loads a bundle or turns its lint report into an error that says what to fix.
pub fn load_bundle(dir: &std::path::Path) -> anyhow::Result<bumble_bundle::Bundle> {
    bumble_bundle::Bundle::load(dir).map_err(|report| {
        anyhow::anyhow!(
            "the bundle at `{}` has errors; fix them first (`bumble lint {}`):\n\n{}",
            dir.display(),
            dir.display(),
            report.human()
        )
    })
}
