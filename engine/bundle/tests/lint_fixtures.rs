//! Fixture-driven lint tests. Each folder `tests/fixtures/lint/<case>/` (at the repository root)
//! is laid over the valid bundle `tests/fixtures/lint/_base/`; a file `REMOVE` in a case lists
//! base paths to delete first. The human diagnostics of each case are a reviewed snapshot, so
//! adding a case is adding a folder. Cases that cannot be committed as files (a 50 MB file, a
//! FIFO, symlinks) are built in code below.

use bumble_bundle::{Severity, lint};
use std::fs;
use std::path::{Path, PathBuf};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/lint")
}

fn copy_tree(from: &Path, to: &Path) {
    fs::create_dir_all(to).expect("mkdir");
    for e in fs::read_dir(from).expect("read_dir") {
        let e = e.expect("entry");
        let src = e.path();
        let dst = to.join(e.file_name());
        let meta = fs::symlink_metadata(&src).expect("meta");
        if meta.file_type().is_symlink() {
            let target = fs::read_link(&src).expect("read_link");
            let _ = fs::remove_file(&dst);
            std::os::unix::fs::symlink(target, &dst).expect("symlink");
        } else if meta.is_dir() {
            copy_tree(&src, &dst);
        } else {
            fs::copy(&src, &dst).expect("copy");
        }
    }
}

/// Lays a case over the base bundle in a fresh temp dir.
fn build_case(case: &Path) -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("tempdir");
    copy_tree(&fixtures().join("_base"), dir.path());
    if let Ok(list) = fs::read_to_string(case.join("REMOVE")) {
        for line in list.lines().map(str::trim).filter(|l| !l.is_empty()) {
            let p = dir.path().join(line);
            if p.is_dir() {
                fs::remove_dir_all(&p).expect("rm dir");
            } else {
                fs::remove_file(&p).expect("rm file");
            }
        }
    }
    for e in fs::read_dir(case).expect("case dir") {
        let e = e.expect("entry");
        if e.file_name() == "REMOVE" || e.file_name() == "README" {
            continue;
        }
        let src = e.path();
        let dst = dir.path().join(e.file_name());
        if src.is_dir() {
            copy_tree(&src, &dst);
        } else {
            fs::copy(&src, &dst).expect("copy");
        }
    }
    dir
}

/// The report with the temp dir's path taken out, so snapshots are stable.
fn report_for(dir: &Path) -> (String, bumble_bundle::LintReport) {
    let report = lint(dir);
    let human = report
        .human()
        .replace(&dir.display().to_string(), "<bundle>");
    (human, report)
}

#[test]
fn base_bundle_is_clean() {
    let dir = build_case(&fixtures().join("_base"));
    let (human, report) = report_for(dir.path());
    assert!(
        report.diagnostics.is_empty(),
        "the base fixture must lint clean:\n{human}"
    );
}

#[test]
fn lint_cases() {
    let mut cases: Vec<PathBuf> = fs::read_dir(fixtures())
        .expect("fixtures")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.is_dir()
                && !p
                    .file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with('_'))
        })
        .collect();
    cases.sort();
    assert!(
        cases.len() >= 25,
        "expected at least 25 lint fixture cases, found {}",
        cases.len()
    );
    for case in cases {
        let name = case
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let dir = build_case(&case);
        let (human, report) = report_for(dir.path());
        // every case exists to show at least one problem
        assert!(
            !report.diagnostics.is_empty(),
            "case {name} produced no diagnostics"
        );
        // JSON output is valid and carries every field
        let json: serde_json::Value = serde_json::from_str(&report.json()).expect("valid JSON");
        for d in json.as_array().expect("array") {
            for k in [
                "severity", "code", "file", "line", "column", "message", "hint",
            ] {
                assert!(d.get(k).is_some(), "case {name}: JSON diagnostic lacks {k}");
            }
        }
        insta::assert_snapshot!(format!("lint__{name}"), human);
    }
}

fn only_codes(report: &bumble_bundle::LintReport) -> Vec<&'static str> {
    report
        .diagnostics
        .iter()
        .filter(|d| d.severity == Severity::Error)
        .map(|d| d.code)
        .collect()
}

#[test]
fn huge_file_is_refused_not_read() {
    let dir = build_case(&fixtures().join("_base"));
    let f = fs::File::create(dir.path().join("skills.d/huge.yaml")).expect("create");
    f.set_len(50 * 1024 * 1024).expect("50 MB");
    let (human, report) = report_for(dir.path());
    assert_eq!(only_codes(&report), vec!["E006"], "{human}");
    assert!(human.contains("larger than"), "{human}");
}

#[test]
fn fifo_is_not_read() {
    let dir = build_case(&fixtures().join("_base"));
    let status = std::process::Command::new("mkfifo")
        .arg(dir.path().join("skills.d/pipe.yaml"))
        .status()
        .expect("mkfifo");
    assert!(status.success());
    let (human, report) = report_for(dir.path());
    assert_eq!(only_codes(&report), vec!["E006"], "{human}");
    assert!(human.contains("not a regular file"), "{human}");
}

#[test]
fn symlink_outside_the_bundle_is_refused() {
    let outside = tempfile::tempdir().expect("tempdir");
    let secret = outside.path().join("secret.yaml");
    fs::write(
        &secret,
        "name: x\ndescription: y\nexecutor: { primitive: done }\n",
    )
    .expect("write");
    let dir = build_case(&fixtures().join("_base"));
    std::os::unix::fs::symlink(&secret, dir.path().join("skills.d/linked.yaml")).expect("symlink");
    let (human, report) = report_for(dir.path());
    assert_eq!(only_codes(&report), vec!["E070"], "{human}");
    assert!(human.contains("outside the bundle"), "{human}");
}

#[test]
fn symlink_loop_gets_a_diagnostic() {
    let dir = build_case(&fixtures().join("_base"));
    let a = dir.path().join("skills.d/a.yaml");
    let b = dir.path().join("skills.d/b.yaml");
    std::os::unix::fs::symlink(&b, &a).expect("symlink");
    std::os::unix::fs::symlink(&a, &b).expect("symlink");
    let (human, report) = report_for(dir.path());
    let codes = only_codes(&report);
    assert_eq!(codes, vec!["E006", "E006"], "{human}");
    assert!(human.contains("symlink loop"), "{human}");
}

#[test]
fn symlinked_folder_loop_in_prompts_terminates() {
    let dir = build_case(&fixtures().join("_base"));
    std::os::unix::fs::symlink(
        dir.path().join("prompts.d"),
        dir.path().join("prompts.d/params/again"),
    )
    .expect("symlink");
    let (human, report) = report_for(dir.path());
    assert!(report.has_errors(), "{human}");
}

#[test]
fn missing_bundle_is_an_error_not_a_panic() {
    let report = lint(Path::new("/nonexistent/bundle/path"));
    assert_eq!(only_codes(&report), vec!["E006"]);
}
