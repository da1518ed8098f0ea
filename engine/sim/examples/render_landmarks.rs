//! Renders the landmark goal images of the buildings named on the command line (default: all)
//! of the bundle at `BUMBLE_BUNDLE` (default: the repository root), like
//! `bumble sim render-landmarks`.
use std::path::PathBuf;

fn main() -> std::process::ExitCode {
    let root = std::env::var("BUMBLE_BUNDLE")
        .map(PathBuf::from)
        .unwrap_or_else(|_| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../.."));
    let bundle = match bumble_bundle::Bundle::load(&root) {
        Ok(b) => b,
        Err(report) => {
            eprintln!("{}", report.human());
            return std::process::ExitCode::from(1);
        }
    };
    let names: Vec<String> = std::env::args().skip(1).collect();
    let names = if names.is_empty() {
        bundle.buildings.keys().cloned().collect()
    } else {
        names
    };
    for b in names {
        match bumble_sim::render_landmark_images(&bundle, &b) {
            Ok(paths) => paths.iter().for_each(|p| println!("{}", p.display())),
            Err(e) => {
                eprintln!("{b}: {e}");
                return std::process::ExitCode::from(1);
            }
        }
    }
    std::process::ExitCode::SUCCESS
}
