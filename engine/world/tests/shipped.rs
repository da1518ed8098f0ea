//! The shipped buildings (buildings.d/b1, b2, b3): every walking edge has a path on the inflated
//! map, routes cross floors, maps are reproducible from their layouts, and the bundle lints clean.
#![allow(clippy::unwrap_used, clippy::panic)]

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
                EdgeKind::Walk {
                    unusable: Some(why),
                    ..
                } => Some(format!("{} → {}: {why}", e.from, e.to)),
                _ => None,
            })
            .collect();
        assert!(blocked.is_empty(), "{name}: {blocked:#?}");
        for f in w.floors() {
            assert!(
                w.landmarks_on_floor(f.id).len() >= 6,
                "{name} floor {} has < 6 landmarks",
                f.id
            );
        }
    }
}

#[test]
fn shipped_buildings_lint_without_errors() {
    let report = bumble_bundle::lint(&repo());
    let ours: Vec<_> = report
        .diagnostics
        .iter()
        .filter(|d| {
            d.severity == bumble_bundle::Severity::Error && d.file.starts_with("buildings.d")
        })
        .collect();
    assert!(
        report.sources.contains_key("buildings.d/b1/building.yaml"),
        "lint did not read the shipped buildings"
    );
    for d in report
        .diagnostics
        .iter()
        .filter(|d| d.file.starts_with("buildings.d"))
    {
        eprintln!(
            "{:?} {} {}:{}: {}",
            d.severity, d.code, d.file, d.line, d.message
        );
    }
    assert!(
        ours.is_empty(),
        "lint errors under buildings.d/:\n{}",
        report.human()
    );
}

#[test]
fn committed_maps_are_reproducible_from_their_layouts() {
    for name in ["b1", "b2", "b3"] {
        let dir = repo().join("buildings.d").join(name);
        let tmp = tempfile::tempdir().unwrap();
        let written = bumble_world::layout::generate_building_maps_into(&dir, tmp.path()).unwrap();
        assert!(written.len() >= 2, "{name}");
        for yaml in written {
            for ext in ["yaml", "pgm"] {
                let fresh = yaml.with_extension(ext);
                let file = fresh.file_name().unwrap();
                let committed = dir.join("maps").join(file);
                let (a, b) = (
                    std::fs::read(&fresh).unwrap(),
                    std::fs::read(&committed).unwrap(),
                );
                assert!(
                    a == b,
                    "{name}: {} differs from a fresh generation",
                    committed.display()
                );
            }
        }
    }
}

#[test]
fn shipped_routes_cross_floors() {
    let w = building("b1");
    let r = w.route("reception_1", "art_studio_3").unwrap();
    let kinds: Vec<&str> = r
        .legs
        .iter()
        .map(|l| match l {
            Leg::Walk { .. } => "walk",
            Leg::Elevator { .. } => "ride",
        })
        .collect();
    assert_eq!(kinds, ["walk", "ride", "walk"]);
    assert!(matches!(
        &r.legs[1],
        Leg::Elevator {
            from_floor: 1,
            to_floor: 3,
            ..
        }
    ));
    assert!(r.total_walk_m > 5.0);
    let w3 = building("b3");
    // b3 has two elevators; from the north end the freight one is closer
    let r = w3.route("workshop_1", "archive_2").unwrap();
    assert!(
        r.legs
            .iter()
            .any(|l| matches!(l, Leg::Elevator { elevator, .. } if elevator == "freight")),
        "{:#?}",
        r.legs
    );
    let r = w3.route("reception_1", "break_room_2").unwrap();
    assert!(
        r.legs
            .iter()
            .any(|l| matches!(l, Leg::Elevator { elevator, .. } if elevator == "main")),
        "{:#?}",
        r.legs
    );
}

/// Everything a scene places on a floor must stand in free space of that floor's map, and
/// furniture must leave the landmarks clear.
#[test]
fn scene_furniture_objects_and_slots_lie_in_free_space() {
    use bumble_bundle::model::Scene;
    for name in ["b1", "b2", "b3"] {
        let w = building(name);
        let dir = repo().join("buildings.d").join(name).join("scenes");
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            let text = std::fs::read_to_string(&path).unwrap();
            let scene: Scene =
                bumble_bundle::load::parse_yaml(&path.display().to_string(), &text, "scene")
                    .unwrap();
            let free = |floor: i32, x: f64, y: f64| {
                let g = &w.floor(floor).unwrap().grid;
                g.world_to_cell(x, y).is_some_and(|c| g.is_free(c))
            };
            for f in &scene.furniture {
                let [x, y] = f.center.value;
                assert!(
                    free(f.floor.value, x, y),
                    "{name}: furniture {} at ({x}, {y})",
                    f.id.value
                );
                for l in w.landmarks_on_floor(f.floor.value) {
                    let d = (l.pose.x_m - x).hypot(l.pose.y_m - y);
                    assert!(
                        d > 1.0,
                        "{name}: furniture {} is {d:.2} m from landmark {}",
                        f.id.value,
                        l.id
                    );
                }
            }
            for o in &scene.objects {
                if let (Some(fl), Some([x, y])) = (o.floor, o.at) {
                    assert!(
                        free(fl, x, y),
                        "{name}: object {} at ({x}, {y})",
                        o.id.value
                    );
                }
            }
            for r in &scene.random {
                for s in &r.slots {
                    if let (Some(fl), Some([x, y])) = (s.floor, s.at) {
                        assert!(free(fl, x, y), "{name}: {} slot at ({x}, {y})", r.role);
                    }
                }
            }
            for p in &scene.elevator_panels {
                assert!(
                    w.floor(p.floor)
                        .unwrap()
                        .grid
                        .contains_world(p.at[0], p.at[1])
                );
            }
        }
    }
}

#[test]
fn route_report_prints_every_leg() {
    let w = building("b2");
    let rep = bumble_world::route_report(&w, "reception_1", "shower_room_2").unwrap();
    let text = rep.to_string();
    eprintln!("{text}");
    assert_eq!(rep.floors, vec![1, 2]);
    assert_eq!(
        rep.landmarks.first().map(String::as_str),
        Some("reception_1")
    );
    assert_eq!(
        rep.landmarks.last().map(String::as_str),
        Some("shower_room_2")
    );
    assert!(
        text.contains("ride  elevator lift: floor 1 → floor 2 (elevator_1 → elevator_2)"),
        "{text}"
    );
    assert_eq!(text.lines().count(), 5, "{text}");
}

#[test]
fn a_landmark_grid_asked_for_by_many_trials_at_once_is_built_once_per_floor() {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let w = building("b1");
    let builds = AtomicUsize::new(0);
    let grids: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..16)
            .map(|i| {
                let (w, builds) = (&w, &builds);
                s.spawn(move || {
                    w.landmark_grid(i % 2, || {
                        builds.fetch_add(1, Ordering::SeqCst);
                        // slow enough that every thread asks while the first build runs
                        std::thread::sleep(std::time::Duration::from_millis(100));
                        image::RgbImage::from_pixel(4, 4, image::Rgb([i as u8 % 2, 0, 0]))
                    })
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(builds.load(Ordering::SeqCst), 2, "one build per floor");
    for (i, g) in grids.iter().enumerate() {
        assert_eq!(g.get_pixel(0, 0)[0], i as u8 % 2, "floor {}'s grid", i % 2);
        assert!(std::sync::Arc::ptr_eq(g, &grids[i % 2]), "shared pixels");
    }
}
