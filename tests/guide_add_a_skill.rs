//! Walks through `docs/add-a-skill.md`: copies the shipped bundle (one building), removes the
//! skill the guide replaces, writes every block of the guide that starts with `# file: PATH`,
//! lints the result (no errors) and runs the guide's tasks with the oracle, which must succeed
//! with the guide's skills (section 1's navigation skill, section 2's config-only `set_state`
//! skill).

mod common;

use common::{bumble, copy_dir, journal, root};
use std::path::Path;

/// The guide's files: (path in the bundle, text) of every fenced block whose first line is
/// `# file: PATH`.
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

/// The shipped bundle with building b1 only, in a temp dir.
fn shipped_copy(to: &Path) {
    for d in ["skills.d", "prompts.d"] {
        copy_dir(&root().join(d), &to.join(d));
    }
    copy_dir(&root().join("buildings.d/b1"), &to.join("buildings.d/b1"));
    std::fs::copy(root().join("bumble.yaml"), to.join("bumble.yaml")).expect("manifest");
}

#[test]
fn the_add_a_skill_guide_builds_a_skill_that_lints_clean_and_runs() {
    let guide = std::fs::read_to_string(root().join("docs/add-a-skill.md")).expect("guide");
    let files = guide_files(&guide);
    let paths: Vec<&str> = files.iter().map(|(p, _)| p.as_str()).collect();
    assert_eq!(
        paths,
        [
            "skills.d/walk_to_room.yaml",
            "buildings.d/b1/tasks/guide.yaml",
            "skills.d/switch_off_light.yaml",
            "buildings.d/b1/tasks/guide_light.yaml"
        ],
        "the guide's files"
    );
    let tmp = tempfile::tempdir().expect("tempdir");
    let bundle = tmp.path().join("bundle");
    shipped_copy(&bundle);
    std::fs::remove_file(bundle.join("skills.d/goto_landmark.yaml")).expect("replaced skill");
    for (path, text) in &files {
        std::fs::write(bundle.join(path), text).expect("write guide file");
    }

    let lint = bumble()
        .args(["lint", "--format", "json"])
        .arg(&bundle)
        .output()
        .expect("lint");
    let diags: serde_json::Value = serde_json::from_slice(&lint.stdout).expect("lint prints JSON");
    let errors: Vec<&serde_json::Value> = diags
        .as_array()
        .expect("array")
        .iter()
        .filter(|d| d["severity"] == "error")
        .collect();
    assert!(
        errors.is_empty(),
        "the guide's bundle lints clean: {errors:#?}"
    );
    assert_eq!(lint.status.code(), Some(0));

    // section 1: the oracle walks with the guide's skill; section 2: it switches the light off
    // with the config-only set_state skill, at the kitchen
    for (task, skill) in [
        ("guide_walk_to_kitchen", "walk_to_room"),
        ("guide_kitchen_light_off", "switch_off_light"),
    ] {
        let out = tmp.path().join(task);
        let run = bumble()
            .args(["run", "--bundle"])
            .arg(&bundle)
            .args(["--task-id", task, "--out"])
            .arg(&out)
            .output()
            .expect("run");
        assert_eq!(
            run.status.code(),
            Some(0),
            "{task} succeeds with the oracle:\n{}\n{}",
            String::from_utf8_lossy(&run.stdout),
            String::from_utf8_lossy(&run.stderr)
        );
        let lines = journal(&out);
        assert!(
            lines
                .iter()
                .any(|l| l["type"] == "execute" && l["skill"] == skill && l["success"] == true),
            "{task}: the oracle used the guide's skill {skill}"
        );
        assert_eq!(
            lines.last().map(|l| l["success"].clone()),
            Some(serde_json::Value::Bool(true)),
            "{task}: judged a success"
        );
    }
    // the light of the kitchen it asked for (the simulator refuses a switch far from it)
    let lines = journal(&tmp.path().join("guide_kitchen_light_off"));
    let switched = lines
        .iter()
        .find(|l| l["type"] == "execute" && l["skill"] == "switch_off_light")
        .expect("the switch step");
    assert_eq!(switched["details"]["key"], "light.kitchen_1", "{switched}");
}
