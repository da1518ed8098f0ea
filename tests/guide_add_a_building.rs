//! Walks through route 1 of `docs/add-a-building.md` from scratch: a temporary bundle with the
//! shipped skills and prompts and no building, the guide's files (every block that starts
//! with `# file: PATH`), `bumble map --generate`, `bumble sim render-landmarks` (which must run
//! while lint still reports the missing images), then `bumble lint` (0 errors, 0 warnings) and
//! the guide's task with the oracle, which must succeed.

mod common;

use common::{bumble, copy_dir, journal, root};
use std::path::Path;

/// (path in the bundle, text) of every fenced block whose first line is `# file: PATH`.
fn guide_files(guide: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut lines = guide.lines();
    while let Some(l) = lines.next() {
        if !l.trim_start().starts_with("```") {
            continue;
        }
        let body: Vec<&str> = lines
            .by_ref()
            .take_while(|l| !l.trim_start().starts_with("```"))
            .collect();
        if let Some(path) = body.first().and_then(|f| f.trim().strip_prefix("# file: ")) {
            out.push((path.trim().to_string(), body[1..].join("\n") + "\n"));
        }
    }
    out
}

fn ok(cmd: &mut std::process::Command, what: &str) -> String {
    let out = cmd.output().expect(what);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{what} failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr)
}

fn lint_json(bundle: &Path) -> Vec<serde_json::Value> {
    let out = bumble()
        .args(["lint", "--format", "json"])
        .arg(bundle)
        .output()
        .expect("lint");
    serde_json::from_slice::<serde_json::Value>(&out.stdout)
        .expect("lint prints JSON")
        .as_array()
        .cloned()
        .unwrap_or_default()
}

#[test]
fn the_add_a_building_guide_builds_a_building_that_lints_clean_and_runs() {
    let guide = std::fs::read_to_string(root().join("docs/add-a-building.md")).expect("guide");
    let files = guide_files(&guide);
    assert_eq!(files.len(), 4, "layout, building, scene, tasks");
    let tmp = tempfile::tempdir().expect("tempdir");
    let bundle = tmp.path().join("bundle");
    for d in ["skills.d", "prompts.d"] {
        copy_dir(&root().join(d), &bundle.join(d));
    }
    std::fs::copy(root().join("bumble.yaml"), bundle.join("bumble.yaml")).expect("manifest");
    for (path, text) in &files {
        let p = bundle.join(path);
        std::fs::create_dir_all(p.parent().expect("parent")).expect("mkdir");
        std::fs::write(&p, text).expect("write guide file");
    }

    ok(
        bumble()
            .args(["map", "--generate", "--building", "g1", "--bundle"])
            .arg(&bundle),
        "map --generate",
    );
    // before the images exist lint reports them, and only them
    let before = lint_json(&bundle);
    assert!(!before.is_empty(), "the landmark images are missing yet");
    for d in &before {
        assert_eq!(d["code"], "E044", "only missing landmark images: {d}");
    }
    let rendered = ok(
        bumble()
            .args(["sim", "render-landmarks", "--building", "g1", "--bundle"])
            .arg(&bundle),
        "render-landmarks",
    );
    assert!(
        rendered.contains("do not stop render-landmarks"),
        "it says it ran despite errors: {rendered}"
    );
    let after = lint_json(&bundle);
    assert!(
        after.is_empty(),
        "the guide's building lints clean: {after:#?}"
    );

    let out = tmp.path().join("trace");
    ok(
        bumble()
            .args(["run", "--bundle"])
            .arg(&bundle)
            .args(["--task-id", "g1_kitchen", "--out"])
            .arg(&out),
        "the guide's task with the oracle",
    );
    let lines = journal(&out);
    assert_eq!(
        lines.last().map(|l| l["success"].clone()),
        Some(serde_json::Value::Bool(true))
    );
    assert!(
        lines.iter().any(|l| l["type"] == "execute"
            && l["skill"] == "use_elevator"
            && l["success"] == true),
        "the trial rode the guide's elevator"
    );
}
