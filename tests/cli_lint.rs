//! End-to-end tests of `bumble lint` and `bumble schema` against the shipped bundle (the
//! repository root) and the lint fixtures.

mod common;

use common::{bumble, copy_dir, root};

#[test]
fn shipped_bundle_lints_clean() {
    let out = bumble()
        .arg("lint")
        .arg(root())
        .output()
        .expect("run bumble");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "bumble lint on the repository root must exit 0:\n{stdout}"
    );
    assert!(!stdout.contains("error["), "{stdout}");
}

#[test]
fn lint_json_is_valid_json() {
    let out = bumble()
        .args(["lint", "--format", "json"])
        .arg(root())
        .output()
        .expect("run bumble");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("valid JSON on stdout");
    assert!(v.is_array());
}

#[test]
fn lint_exit_codes() {
    let broken = root().join("tests/fixtures/lint/unknown_key");
    // a fixture case alone is not a bundle: lint reports the missing folders and exits 1
    let out = bumble()
        .arg("lint")
        .arg(&broken)
        .output()
        .expect("run bumble");
    assert_eq!(out.status.code(), Some(1));
    let out = bumble()
        .args(["lint", "--format", "yaml"])
        .output()
        .expect("run bumble");
    assert_eq!(out.status.code(), Some(2), "a usage error exits 2");
    let out = bumble()
        .args(["lint", "--no-such-flag"])
        .output()
        .expect("run bumble");
    assert_eq!(out.status.code(), Some(2));
    // a path that is no folder is a usage error too, and the report still says what is wrong
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("bumble.yaml");
    std::fs::write(&file, "").expect("write");
    for path in [dir.path().join("nonexistent"), file] {
        for format in ["human", "json"] {
            let out = bumble()
                .arg("lint")
                .arg(&path)
                .args(["--format", format])
                .output()
                .expect("run bumble");
            let stdout = String::from_utf8_lossy(&out.stdout);
            assert_eq!(out.status.code(), Some(2), "{}: {stdout}", path.display());
            assert!(stdout.contains("E006"), "{stdout}");
        }
    }
}

#[test]
fn lint_reports_every_error_of_a_broken_bundle() {
    let out = bumble()
        .args(["lint", "--format", "json"])
        .arg(root().join("tests/fixtures/lint/_base"))
        .output()
        .expect("run");
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let dir = tempfile::tempdir().expect("tempdir");
    copy_dir(&root().join("tests/fixtures/lint/_base"), dir.path());
    std::fs::write(
        dir.path().join("skills.d/x.yaml"),
        "name: x\ndescripton: typo\nexecutor: { primitive: fly }\n",
    )
    .expect("write");
    std::fs::write(
        dir.path().join("skills.d/y.yaml"),
        "name: y\ndescription: ok\nexecutor: { primitive: fly }\n",
    )
    .expect("write");
    let out = bumble()
        .args(["lint", "--format", "json"])
        .arg(dir.path())
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(1));
    let v: Vec<serde_json::Value> = serde_json::from_slice(&out.stdout).expect("json");
    let codes: Vec<&str> = v.iter().filter_map(|d| d["code"].as_str()).collect();
    assert!(
        codes.contains(&"E002") && codes.contains(&"E021"),
        "both files' errors in one pass: {codes:?}"
    );
    let y = v.iter().find(|d| d["code"] == "E021").expect("E021");
    assert_eq!(y["file"], "skills.d/y.yaml");
    assert_eq!(y["line"], 3);
    assert_eq!(y["column"], 24);
}

#[test]
fn schema_prints_each_kind_and_rejects_unknown() {
    for kind in [
        "manifest", "skill", "building", "layout", "scene", "tasks", "memory",
    ] {
        let out = bumble().args(["schema", kind]).output().expect("run");
        assert_eq!(out.status.code(), Some(0));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json schema");
        let committed: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(root().join(format!("schemas/{kind}.schema.json")))
                .expect("committed"),
        )
        .expect("json");
        assert_eq!(
            v, committed,
            "`bumble schema {kind}` equals schemas/{kind}.schema.json"
        );
    }
    let out = bumble().args(["schema", "nope"]).output().expect("run");
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn schema_layout_describes_the_layout_keys() {
    let out = bumble().args(["schema", "layout"]).output().expect("run");
    assert_eq!(out.status.code(), Some(0));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json schema");
    assert_eq!(v["additionalProperties"], serde_json::Value::Bool(false));
    let floor = &v["$defs"]["FloorLayout"]["properties"];
    for key in [
        "id",
        "size_m",
        "resolution_m",
        "wall_thickness_m",
        "rooms",
        "openings",
        "blocks",
    ] {
        assert!(floor.get(key).is_some(), "FloorLayout has {key}: {v:#}");
    }
}

/// `bumble map --generate` runs the parser lint runs: on a broken layout it reports every
/// problem at the real file's line and column (the same diagnostics as `bumble lint`), writes
/// no map and exits 1; once lint is clean, it generates.
#[test]
fn map_generate_reports_every_layout_problem_like_lint() {
    let dir = tempfile::tempdir().expect("tempdir");
    copy_dir(&root().join("tests/fixtures/lint/_base"), dir.path());
    for case in ["layout_keys_and_types", "layout_opening_not_on_wall"] {
        let layout = dir.path().join("buildings.d/tb/layout.yaml");
        std::fs::copy(
            root().join(format!(
                "tests/fixtures/lint/{case}/buildings.d/tb/layout.yaml"
            )),
            &layout,
        )
        .expect("copy layout");
        let lint = bumble()
            .args(["lint", "--format", "json"])
            .arg(dir.path())
            .output()
            .expect("lint");
        let lint: Vec<serde_json::Value> = serde_json::from_slice(&lint.stdout).expect("json");
        let from_lint: Vec<String> = lint
            .iter()
            .filter(|d| d["file"] == "buildings.d/tb/layout.yaml")
            .map(|d| {
                format!(
                    "{}:{}:{}",
                    d["file"].as_str().unwrap_or(""),
                    d["line"],
                    d["column"]
                )
            })
            .collect();
        assert!(from_lint.len() >= 3, "{case}: several problems: {lint:#?}");
        let out = bumble()
            .args(["map", "--generate", "--building", "tb", "--bundle"])
            .arg(dir.path())
            .output()
            .expect("map --generate");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{case}: {err}");
        assert!(!err.contains("<input>"), "{case}: names the file: {err}");
        for at in &from_lint {
            assert!(err.contains(&format!("--> {at}")), "{case}: {at} in {err}");
        }
        assert!(
            err.contains(&format!("{} error(s)", from_lint.len())),
            "{case}: all of them: {err}"
        );
    }
    // fixed, it generates the maps lint then checks
    std::fs::write(
        dir.path().join("buildings.d/tb/layout.yaml"),
        "floors:\n  - { id: 1, size_m: [4.0, 4.0], rooms: [{ name: a, rect: [0.2, 0.2, 3.8, 3.8] }] }\n  - { id: 2, size_m: [4.0, 4.0], rooms: [{ name: b, rect: [0.2, 0.2, 3.8, 3.8] }] }\n",
    )
    .expect("write");
    let out = bumble()
        .args(["map", "--generate", "--building", "tb", "--bundle"])
        .arg(dir.path())
        .output()
        .expect("map --generate");
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("floor2.yaml"));
    // `-q` keeps stdout quiet (the maps are written all the same)
    std::fs::remove_file(dir.path().join("buildings.d/tb/maps/floor2.yaml")).expect("rm");
    let out = bumble()
        .args(["-q", "map", "--generate", "--building", "tb", "--bundle"])
        .arg(dir.path())
        .output()
        .expect("map --generate -q");
    assert_eq!(out.status.code(), Some(0));
    assert_eq!(String::from_utf8_lossy(&out.stdout), "", "quiet");
    assert!(dir.path().join("buildings.d/tb/maps/floor2.yaml").exists());
}

/// Regression: provider names moved into bumble-vlm's registry, and lint stopped checking
/// them (`opnai:gpt-4o` passed). The binary passes the registered names to lint again.
#[test]
fn a_misspelt_provider_in_defaults_vlm_or_vlm_providers_is_a_lint_error() {
    let dir = tempfile::tempdir().expect("tempdir");
    copy_dir(&root().join("tests/fixtures/lint/_base"), dir.path());
    std::fs::write(
        dir.path().join("bumble.yaml"),
        "defaults: { vlm: opnai:gpt-4o, max_steps: 20, variant: bumble }\nvariants:\n  bumble: {}\n\
         vlm:\n  providers:\n    anthropc: { temperature: 0.0 }\n",
    )
    .expect("write");
    let out = bumble()
        .args(["lint", "--format", "json"])
        .arg(dir.path())
        .output()
        .expect("run");
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let v: Vec<serde_json::Value> = serde_json::from_slice(&out.stdout).expect("json");
    let text = |d: &serde_json::Value| format!("{} {}", d["message"], d["hint"]);
    let spec = v
        .iter()
        .find(|d| text(d).contains("opnai"))
        .expect("defaults.vlm diagnosed");
    assert_eq!(spec["severity"], "error");
    assert_eq!(
        (spec["line"].as_u64(), spec["file"].as_str()),
        (Some(1), Some("bumble.yaml"))
    );
    assert!(
        text(spec).contains("did you mean `openai`"),
        "{}",
        text(spec)
    );
    let key = v
        .iter()
        .find(|d| text(d).contains("anthropc"))
        .expect("vlm.providers key diagnosed");
    assert_eq!(key["line"], 6);
    assert!(
        text(key).contains("did you mean `anthropic`"),
        "{}",
        text(key)
    );
    // a registered provider is fine
    std::fs::write(
        dir.path().join("bumble.yaml"),
        "defaults: { vlm: openai:gpt-4o, max_steps: 20, variant: bumble }\nvariants:\n  bumble: {}\n",
    )
    .expect("write");
    let out = bumble()
        .args(["lint"])
        .arg(dir.path())
        .output()
        .expect("run");
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
}
