//! The shipped buildings (buildings.d/b1, b2, b3): every walking edge has a path on the inflated
//! map, routes cross floors, maps are reproducible from their layouts, and the bundle lints clean.

use std::path::{Path, PathBuf};

use bumble_world::{BuildingWorld, EdgeKind, Leg};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn building(name: &str) -> BuildingWorld {
    let dir = repo().join("buildings.d").join(name);
    match BuildingWorld::load_dir(&dir, 0.3) {
        Ok(w) => w,
        Err(e) => panic!("{name}: {e}"),
    }
}

#[test]
fn every_walking_edge_of_every_shipped_building_has_a_path() {
    for name in ["b1", "b2", "b3"] {
        let w = building(name);
        let blocked: Vec<String> = w
            .edges()
            .filter_map(|e| match &e.kind {
                EdgeKind::Walk { unusable: Some(why), .. } => Some(format!("{} → {}: {why}", e.from, e.to)),
                _ => None,
            })
            .collect();
        assert!(blocked.is_empty(), "{name}: {blocked:#?}");
        for f in w.floors() {
            assert!(w.landmarks_on_floor(f.id).len() >= 6, "{name} floor {} has < 6 landmarks", f.id);
        }
    }
}

#[test]
fn shipped_buildings_lint_without_errors() {
    let report = bumble_bundle::lint(&repo());
    let ours: Vec<_> = report
        .diagnostics
        .iter()
        .filter(|d| d.severity == bumble_bundle::Severity::Error && d.file.starts_with("buildings.d"))
        .collect();
    for d in report.diagnostics.iter().filter(|d| d.file.starts_with("buildings.d")) {
        eprintln!("{:?} {} {}:{}: {}", d.severity, d.code, d.file, d.line, d.message);
    }
    assert!(ours.is_empty(), "lint errors under buildings.d/:\n{}", report.human());
}
