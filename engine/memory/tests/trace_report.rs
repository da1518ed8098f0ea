//! The journal reader and report.html on a trace with every line type.

mod common;

use bumble_memory::trace::{JournalLine, parse_line, read_journal};
use bumble_memory::write_report;

#[test]
fn every_line_type_reads_and_bad_lines_are_counted() {
    let dir = tempfile::tempdir().expect("tmp");
    common::write_trace(dir.path(), true);
    let j = read_journal(dir.path()).expect("readable");
    let kinds: Vec<&str> = j.lines.iter().map(JournalLine::kind).collect();
    for k in [
        "start",
        "observe",
        "perceive",
        "prompt",
        "vlm",
        "decision",
        "parameter",
        "guard",
        "execute",
        "error",
        "end",
        "mystery",
    ] {
        assert!(kinds.contains(&k), "{k} missing from {kinds:?}");
    }
    assert_eq!(j.lines.len(), 20);
    assert_eq!(
        j.skipped.len(),
        2,
        "the garbage line and the cut-off last line: {:?}",
        j.skipped
    );
    assert_eq!(j.skipped[0].line_no, 21);
    assert_eq!(j.steps(), vec![1, 2]);
    let start = j.start().expect("start");
    assert!(start.privileged);
    assert_eq!(start.seed, Some(42));
    assert_eq!(j.end().and_then(|e| e.success), Some(false));
    let exec: Vec<_> = j
        .lines
        .iter()
        .filter_map(|l| {
            if let JournalLine::Execute(e) = l {
                Some(e)
            } else {
                None
            }
        })
        .collect();
    assert_eq!(exec[0].params["landmark"], "B");
    assert!(!exec[1].success);
    // the journal file itself may be named
    assert_eq!(
        read_journal(&dir.path().join("journal.jsonl"))
            .expect("file")
            .lines
            .len(),
        20
    );
}

#[test]
fn parse_line_reports_what_is_wrong() {
    assert!(parse_line("[1, 2]").expect_err("array").contains("object"));
    assert!(
        parse_line("{\"step\": 1}")
            .expect_err("no type")
            .contains("type")
    );
    let e = parse_line("{\"type\": \"execute\", \"step\": \"one\"}").expect_err("wrong type");
    assert!(e.contains("execute"), "{e}");
    assert!(
        matches!(parse_line("{\"type\": \"end\", \"success\": null}"), Ok(JournalLine::End(e)) if e.success.is_none())
    );
}

#[test]
fn a_missing_journal_is_a_clear_error() {
    let dir = tempfile::tempdir().expect("tmp");
    let e = read_journal(&dir.path().join("nope"))
        .expect_err("missing")
        .to_string();
    assert!(e.contains("journal.jsonl"), "{e}");
}

#[test]
fn report_is_self_contained_and_shows_the_trace() {
    let dir = tempfile::tempdir().expect("tmp");
    common::write_trace(dir.path(), true);
    let path = write_report(dir.path()).expect("report");
    assert_eq!(path, dir.path().join("report.html"));
    let html = std::fs::read_to_string(&path).expect("html");
    // to look at it (headless Chromium): BUMBLE_KEEP_REPORT=/some/dir keeps the whole trace folder
    if let Some(keep) = std::env::var_os("BUMBLE_KEEP_REPORT") {
        let keep = std::path::PathBuf::from(keep);
        std::fs::create_dir_all(&keep).expect("keep dir");
        std::fs::copy(&path, keep.join("report.html")).expect("copy");
    }
    // header
    for s in [
        "diet soda",
        "Bring me a diet soda from the kitchen",
        "b1",
        "oracle (privileged)",
        "PRIVILEGED",
        "bumble",
        "42",
        "FAILURE",
        "step budget exhausted",
        "expected",
    ] {
        assert!(html.contains(s), "header lacks {s}");
    }
    // the run's settings: scene, variant, clutter, sensor faults
    assert!(html.contains("b1 (scene default)"), "scene");
    assert!(
        html.contains("<td>clutter</td><td>many (20–25 distractors): 23 distractor(s) placed</td>"),
        "clutter"
    );
    assert!(
        html.contains(
            "<td>sensor faults</td><td>NaN depth 20 % of observations; lidar dropout 0 % of navigations</td>"
        ),
        "sensor faults"
    );
    assert!(
        html.contains("3 VLM call(s) (1 invalid)")
            && html.contains("3400 input + 70 output tokens"),
        "cost summary"
    );
    // steps: skill in blue, subtask, params, failure in red with reason, veto, error, attempts
    assert!(
        html.contains("<span class=\"skill\">goto_landmark</span>")
            && html.contains("<span class=\"skill\">pick_up_object</span>")
    );
    assert!(html.contains("go to the kitchen") && html.contains("pick up the diet soda"));
    assert!(html.contains("object = <code>3</code>") && html.contains("a red can, 0.6 m away"));
    assert!(html.contains("class=\"result failed\"") && html.contains("[vetoed]"));
    assert!(
        html.contains("tagged fragile &lt;script&gt;"),
        "text is escaped"
    );
    assert_eq!(
        html.matches("<script").count(),
        1,
        "only the page's own image viewer script"
    );
    assert!(html.contains("guard veto") && html.contains("provider timed out"));
    assert!(html.contains("<details><summary>VLM attempts (2, 1 invalid)</summary>"));
    assert!(html.contains("skill_name must be one of"));
    assert!(
        html.contains("&lt;b&gt;Instruction&lt;/b&gt;"),
        "prompt text embedded, escaped"
    );
    assert!(html.contains("2 journal line(s) could not be read"));
    // images embedded: the stage-1 SoM image of step 1, step 2's view and its object image;
    // each opens full size on click and says which step it is from
    assert_eq!(html.matches("src=\"data:image/png;base64,").count(), 3);
    assert_eq!(html.matches("onclick=\"zoom(this)\"").count(), 3);
    assert!(html.contains("step 1: current view (stage 1)") && html.contains("step 2: object = 3"));
    // where the robot was: floor, pose and a small trajectory map
    assert!(html.contains("floor 1, pose x 0.00 m, y 0.00 m, heading 0°"));
    assert!(html.contains("<svg") && html.contains("trajectory on this floor up to step 1"));
    // the judgement in words, the variant's flags in words
    assert!(html.contains("not achieved") && html.contains("expected: diet soda"));
    assert!(html.contains("bumble — images, chain-of-thought"));
    // self-contained: no external fetches of any kind
    for s in [
        "http://",
        "https://",
        "src=\"images/",
        "<link",
        "@import",
        "<script src",
    ] {
        assert!(!html.contains(s), "report references {s}");
    }
}

#[test]
fn report_of_a_crashed_trial_says_unfinished() {
    let dir = tempfile::tempdir().expect("tmp");
    std::fs::write(
        dir.path().join("journal.jsonl"),
        "{\"type\":\"start\",\"t_ms\":0,\"instruction\":\"go\",\"privileged\":false,\"vlm\":\"openai:gpt-4o\"}\n{\"type\":\"observe\",\"t_ms\":1,\"step\":1,\"frame_seq\":1,\"image\":\"../../etc/passwd\"}\n{\"type\":\"decision\",\"t_ms\":2,\"step\":1,\"subtask\":\"look\",\"skill\":\"move_base\"}\n{\"type\":\"param",
    )
    .expect("write");
    let html = std::fs::read_to_string(write_report(dir.path()).expect("report")).expect("html");
    assert!(html.contains("unfinished"));
    assert!(!html.contains("PRIVILEGED"));
    assert!(
        html.contains("outside the trace"),
        "paths escaping the trace are not read"
    );
    assert!(html.contains("move_base"));
}
