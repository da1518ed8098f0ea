//! Traces recorded before the simulator moved onto `bumble-world` (tests/fixtures/traces: each a
//! `run.json` and `journal.jsonl` of one oracle trial, images left out) still come out the same:
//! `bumble replay` of each is identical, and so is a fresh oracle run of the same arguments.
//! "The same" is every robot state observed, every perceived segment, every executed call with
//! its outcome and details (path lengths, distances), and the end; timings are left out.
//!
//! (`b2_spill-s4-faults` was recorded again when NaN depth became per object: its faults are
//! the simulator's, not the decisions'. All were recorded again when `navigate_near` began to
//! approach as a robot does — from the target's mask and depth and a costmap of the obstacles
//! — and failed navigations began to journal `ended_at`: the approach poses moved by
//! centimetres, the decisions and outcomes are the same skills.)
//!
//! To record a new fixture: `bumble run --task-id ID --seed N --out DIR`, then keep `DIR/run.json`
//! (with `"bundle": "."` and `"out": null`) and `DIR/journal.jsonl`.

mod common;
use common::{bumble, journal, root};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Fixtures the oracle now decides differently in, on purpose: it boards the elevator of the
/// world's route (the freight elevator, as `bumble route` does) where it used to board the one
/// nearest in a straight line. Their replays are still identical; a fresh run does the same
/// skills with the same outcomes and ends the same.
const REROUTED: &[&str] = &["b3_marker_sky-s1"];

fn fixtures() -> Vec<PathBuf> {
    let dir = root().join("tests/fixtures/traces");
    let mut out: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("tests/fixtures/traces")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.join("run.json").is_file())
        .collect();
    out.sort();
    assert!(
        out.len() >= 6,
        "expected the recorded traces in {}",
        dir.display()
    );
    out
}

/// What must not change: the lines of a journal without timings, prompt files and image paths.
fn outcomes(dir: &Path) -> Vec<Value> {
    journal(dir)
        .into_iter()
        .filter(|v| {
            matches!(
                v["type"].as_str(),
                Some(
                    "observe" | "perceive" | "decision" | "parameter" | "guard" | "execute" | "end"
                )
            )
        })
        .map(|mut v| {
            if let Some(o) = v.as_object_mut() {
                // words, not behaviour: since perception parity (issue 22) options say what
                // Grounded-SAM would (`object 2`, not `soda can 2 … reads "COKE ZERO"`), the
                // oracle's subtasks name no label, and `perceive` lines carry the OCR stage's
                // readings (`ocr`); the decisions, calls and outcomes are compared as recorded
                for k in [
                    "t_ms",
                    "ms",
                    "image",
                    "usage",
                    "ocr",
                    "explanation",
                    "subtask",
                    "reasoning",
                ] {
                    o.remove(k);
                }
                // how the trial ended, as a code: journals gained it after these were recorded
                if o.get("type").and_then(Value::as_str) == Some("end") {
                    o.remove("kind");
                }
            }
            v
        })
        .collect()
}

fn assert_same(fixture: &Path, got: &Path, what: &str) {
    let (want, have) = (outcomes(fixture), outcomes(got));
    for (i, (w, h)) in want.iter().zip(&have).enumerate() {
        assert_eq!(
            w,
            h,
            "{what} of {}: journal line {} differs",
            fixture.display(),
            i + 1
        );
    }
    assert_eq!(
        want.len(),
        have.len(),
        "{what} of {}: line count differs",
        fixture.display()
    );
    let end = have.last().expect("an end line");
    assert_eq!(end["type"], "end");
    assert_eq!(end["success"], true, "{what} of {}", fixture.display());
}

#[test]
fn recorded_traces_replay_identically() {
    let tmp = tempfile::tempdir().expect("tmp");
    for fixture in fixtures() {
        let name = fixture.file_name().expect("name").to_owned();
        let copy = tmp.path().join(&name);
        std::fs::create_dir_all(&copy).expect("mkdir");
        for f in ["run.json", "journal.jsonl"] {
            std::fs::copy(fixture.join(f), copy.join(f)).expect("copy fixture");
        }
        let out = tmp
            .path()
            .join(format!("{}-replay", name.to_string_lossy()));
        let run = bumble()
            .arg("replay")
            .arg(&copy)
            .arg("--out")
            .arg(&out)
            .output()
            .expect("run bumble replay");
        let stdout = String::from_utf8_lossy(&run.stdout);
        assert!(
            run.status.success() && stdout.contains("replay identical"),
            "replay of {}:\n{stdout}\n{}",
            fixture.display(),
            String::from_utf8_lossy(&run.stderr)
        );
        assert_same(&fixture, &out, "the replay");
    }
}

#[test]
fn recorded_traces_are_what_the_oracle_decides_today() {
    let tmp = tempfile::tempdir().expect("tmp");
    for fixture in fixtures() {
        let args: Value = serde_json::from_str(
            &std::fs::read_to_string(fixture.join("run.json")).expect("run.json"),
        )
        .expect("run.json is JSON");
        let name = fixture
            .file_name()
            .expect("name")
            .to_string_lossy()
            .into_owned();
        let out = tmp.path().join(&name);
        let mut cmd = bumble();
        cmd.arg("run").arg("--out").arg(&out);
        let flags = [
            ("building", "--building"),
            ("task", "--task"),
            ("task_id", "--task-id"),
            ("scene", "--scene"),
            ("robot", "--robot"),
            ("vlm", "--vlm"),
            ("perception", "--perception"),
            ("max_steps", "--max-steps"),
            ("variant", "--variant"),
            ("clutter", "--clutter"),
            ("variant_index", "--variant-index"),
            ("seed", "--seed"),
            ("nan_depth_prob", "--nan-depth-prob"),
            ("lidar_dropout_prob", "--lidar-dropout-prob"),
            ("start", "--start"),
        ];
        for (key, flag) in flags {
            match &args[key] {
                Value::Null => {}
                Value::String(s) => {
                    cmd.arg(flag).arg(s);
                }
                v => {
                    cmd.arg(flag).arg(v.to_string());
                }
            }
        }
        let run = cmd.output().expect("run bumble");
        assert!(
            run.status.success(),
            "oracle run of {}:\n{}\n{}",
            fixture.display(),
            String::from_utf8_lossy(&run.stdout),
            String::from_utf8_lossy(&run.stderr)
        );
        if REROUTED.contains(&name.as_str()) {
            assert_same_skills(&fixture, &out);
        } else {
            assert_same(&fixture, &out, "a fresh oracle run");
        }
    }
}

/// The executed skills with their success, and the end line.
fn assert_same_skills(fixture: &Path, got: &Path) {
    let summary = |dir: &Path| -> Vec<Value> {
        outcomes(dir)
            .into_iter()
            .filter_map(|v| match v["type"].as_str() {
                Some("execute") => Some(serde_json::json!([v["skill"], v["success"]])),
                Some("end") => Some(serde_json::json!([v["success"], v["steps"]])),
                _ => None,
            })
            .collect()
    };
    assert_eq!(summary(fixture), summary(got), "{}", fixture.display());
}
