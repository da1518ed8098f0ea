//! docs/bringup.md, steps 2 and 3, run as written: `bumble building init` on two floors of the
//! Willow Garage map, the page's edits (description, floor names, the elevator: its doorway
//! cleared in the maps, the landmark and edge lines of the page's YAML block), then lint has no
//! error and the route the page prints goes through the elevator. The commands that need a
//! robot or a GPU (capture, the Grounded-SAM server, `run --robot ros2`) are not run here.

mod common;

use common::{bumble, clear_cells, copy_dir, root};

fn run(args: &[&str], bundle: &std::path::Path) -> String {
    let out = bumble()
        .args(args)
        .arg("--bundle")
        .arg(bundle)
        .output()
        .expect("run bumble");
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{args:?}:\n{text}");
    text
}

#[test]
fn the_bringup_page_turns_willow_into_a_two_floor_building_that_routes_through_the_elevator() {
    let page = std::fs::read_to_string(root().join("docs/bringup.md")).expect("bringup.md");
    let tmp = tempfile::tempdir().expect("tempdir");
    let bundle = tmp.path();
    for d in ["skills.d", "prompts.d"] {
        copy_dir(&root().join(d), &bundle.join(d));
    }
    std::fs::copy(root().join("bumble.yaml"), bundle.join("bumble.yaml")).expect("manifest");
    std::fs::create_dir(bundle.join("buildings.d")).expect("buildings.d");
    let map = root().join("tests/fixtures/maps/willow/willow-2010-02-18-0.10.yaml");
    let map = map.to_str().expect("utf-8");

    // step 2: the counts the page shows
    let init = run(
        &["building", "init", "w1", "--map", map, "--map", map],
        bundle,
    );
    for floor in ["floor 1", "floor 2"] {
        let line = init
            .lines()
            .find(|l| l.trim_start().starts_with(floor))
            .expect("a line per floor");
        let counts = line.split("): ").nth(1).expect("counts");
        assert!(page.contains(counts), "the page shows `{counts}`");
    }
    // the page's capture and first trial start at a landmark init proposes on floor 1
    let drafted =
        std::fs::read_to_string(bundle.join("buildings.d/w1/building.yaml")).expect("yaml");
    let starts: Vec<&str> = page
        .lines()
        .filter(|l| l.contains("--building w1 --start "))
        .filter_map(|l| l.split("--start ").nth(1)?.split_whitespace().next())
        .collect();
    assert!(starts.len() >= 2, "{starts:?}");
    for start in starts {
        assert!(
            drafted.contains(&format!("{{ id: {start}, floor: 1,")),
            "--start {start} of the page is a floor-1 landmark of w1"
        );
    }
    let lint = run(&["lint"], bundle);
    let summary = lint.lines().last().expect("summary");
    assert!(page.contains(summary), "the page shows `{summary}`");

    // step 3: the page's edits
    let w1 = bundle.join("buildings.d/w1");
    let path = w1.join("building.yaml");
    let mut yaml = std::fs::read_to_string(&path).expect("building.yaml");
    yaml = yaml.replacen(
        "name: w1\n",
        "name: w1\ndescription: Two floors of the Willow Garage office plan.\n",
        1,
    );
    yaml = yaml
        .replace("{ id: 1, map:", "{ id: 1, name: ground, map:")
        .replace("{ id: 2, map:", "{ id: 2, name: first, map:");
    let block = |prefix: &str| -> String {
        page.lines()
            .filter(|l| l.starts_with(prefix))
            .map(|l| format!("{l}\n"))
            .collect()
    };
    let landmarks = block("  - { id: elevator_");
    let edges = block("  - { from: elevator_");
    let stops = block("      - { floor: ");
    assert_eq!(landmarks.lines().count(), 2, "{landmarks}");
    assert_eq!(edges.lines().count(), 3, "{edges}");
    assert_eq!(stops.lines().count(), 2, "{stops}");
    yaml = yaml.replacen("landmarks:\n", &format!("landmarks:\n{landmarks}"), 1);
    yaml = yaml.replacen("edges:\n", &format!("edges:\n{edges}"), 1);
    let placeholder = "      - { floor: 1 }\n      - { floor: 2 }\n";
    assert!(yaml.contains(placeholder), "the placeholder stops");
    yaml = yaml.replace(placeholder, &stops);
    std::fs::write(&path, yaml).expect("write building.yaml");
    // the doorway, 1.2 m wide along the wall (1.309 − π/2 rad) and 0.5 m deep, as in
    // add-a-building.md's route 2
    for f in ["floor1.pgm", "floor2.pgm"] {
        clear_cells(
            &w1.join("maps").join(f),
            0.1,
            [26.36, 13.42],
            1.309 - std::f64::consts::FRAC_PI_2,
            0.6,
            0.25,
        );
    }
    let lint = run(&["lint", "--format", "json"], bundle);
    let diags: Vec<serde_json::Value> = serde_json::from_str(&lint).expect("JSON");
    let errors: Vec<&serde_json::Value> =
        diags.iter().filter(|d| d["severity"] == "error").collect();
    assert!(errors.is_empty(), "{errors:#?}");
    assert!(
        !diags
            .iter()
            .any(|d| ["W008", "W011"].contains(&d["code"].as_str().unwrap_or(""))),
        "description, names and the elevator are filled in"
    );

    // the route the page prints
    let route = run(
        &[
            "route",
            "--building",
            "w1",
            "--from",
            "room3_1",
            "--to",
            "room3_2",
        ],
        bundle,
    );
    // (the page shortens the third line after its second landmark)
    for line in route.lines().take(3) {
        let shown: String = line.chars().take(45).collect();
        assert!(page.contains(&shown), "the page shows `{shown}`:\n{route}");
    }
    assert!(route.contains("ride  elevator main"), "{route}");
    let png = bundle.join("floor1.png");
    run(
        &[
            "map",
            "--building",
            "w1",
            "--floor",
            "1",
            "--route",
            "room3_1,elevator_1",
            "--out",
            png.to_str().expect("utf-8"),
        ],
        bundle,
    );
    assert!(png.is_file());
}
