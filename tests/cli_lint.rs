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
    for kind in ["manifest", "skill", "building", "scene", "tasks", "memory"] {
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
