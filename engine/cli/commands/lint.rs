//! `bumble lint`: both loader phases over a bundle, every diagnostic printed.

use crate::cli::Format;
use std::path::Path;
use std::process::ExitCode;

/// Lints `bundle` and prints the report; exit 1 when any error was found, 2 (a usage error)
/// when `bundle` is no folder at all — the report still says why, in the chosen format.
pub fn run(bundle: &Path, format: Format) -> anyhow::Result<ExitCode> {
    let not_a_folder = !bundle.is_dir();
    let report = bumble_bundle::lint_with(bundle, &super::lint_options());
    match format {
        Format::Human => {
            if report.diagnostics.is_empty() {
                crate::term::out(&format!("{}: no problems found", bundle.display()));
            } else {
                crate::term::out(report.human().trim_end_matches('\n'));
            }
        }
        Format::Json => crate::term::raw(&report.json()),
    }
    Ok(if not_a_folder {
        ExitCode::from(crate::cli::exit::USAGE)
    } else if report.has_errors() {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}
