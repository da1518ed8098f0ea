//! `bumble eval` end to end: bad input exits 2; a run killed with SIGKILL in the middle of the
//! smoke suite and resumed finishes with every trial exactly once.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn bumble() -> Command {
    Command::new(env!("CARGO_BIN_EXE_bumble"))
}

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn result_lines(dir: &Path) -> Vec<String> {
    std::fs::read_to_string(dir.join("results.jsonl"))
        .unwrap_or_default()
        .lines()
        .map(String::from)
        .collect()
}

fn id_of(line: &str) -> String {
    let v: serde_json::Value = serde_json::from_str(line).expect("a results line is JSON");
    v["id"].as_str().expect("id").to_string()
}

#[test]
fn bad_suite_input_exits_2_with_the_place_of_the_error() {
    let dir = tempfile::tempdir().expect("tmp");
    let suite = dir.path().join("bad.yaml");
    std::fs::write(
        &suite,
        "seeds: 1..2\nrows:\n  - { id: r, tasks: [b1_marker_skyy] }\n",
    )
    .expect("write");
    let out = bumble()
        .args(["eval", "--bundle"])
        .arg(root())
        .arg("--suite")
        .arg(&suite)
        .output()
        .expect("run");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("bad.yaml:3:") && err.contains("b1_marker_sky"),
        "{err}"
    );
    let out = bumble()
        .args(["eval", "--bundle"])
        .arg(root())
        .args(["--suite", "no_such_suite"])
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("smoke"));
    let out = bumble()
        .args(["eval", "--bundle"])
        .arg(root())
        .args(["--suite", "smoke", "--vlm", "noisy:2"])
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn resume_after_kill_9_runs_no_trial_twice_and_misses_none() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("ev");
    let mut child = bumble()
        .args(["eval", "--bundle"])
        .arg(root())
        .args([
            "--suite",
            "smoke",
            "--vlm",
            "oracle",
            "--concurrency",
            "2",
            // enough trials that a kill after the first few is mid-suite however fast they run
            "--seeds",
            "1..20",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn");
    // the smoke suite's rows (2 tasks) × variants (bumble, come) × 20 seeds
    let total = 80;
    let t0 = Instant::now();
    while result_lines(&out).len() < 2 {
        assert!(
            t0.elapsed() < Duration::from_secs(600),
            "no trial finished in 10 minutes"
        );
        if let Ok(Some(status)) = child.try_wait() {
            panic!("bumble eval ended before it was killed: {status}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    child.kill().expect("SIGKILL"); // std sends SIGKILL on Unix
    let _ = child.wait();
    let before = result_lines(&out);
    assert!(
        (2..total).contains(&before.len()),
        "killed mid-suite: {} of {total} finished",
        before.len()
    );
    // the trials in flight at the kill left partial trace folders (when the kill came after
    // they started); resume clears them and reruns those trials
    let folders = std::fs::read_dir(out.join("trials"))
        .expect("trials")
        .count();
    assert!(folders >= before.len());

    let resumed = bumble()
        .arg("eval")
        .arg("--resume")
        .arg(&out)
        .output()
        .expect("resume");
    let text = String::from_utf8_lossy(&resumed.stdout);
    assert_eq!(resumed.status.code(), Some(0), "{text}");
    let after = result_lines(&out);
    assert_eq!(after.len(), total, "{after:?}");
    assert_eq!(
        &after[..before.len()],
        &before[..],
        "finished trials are kept as they were"
    );
    let mut ids: Vec<String> = after.iter().map(|l| id_of(l)).collect();
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), total, "no trial twice, none missing");
    // each trace folder holds exactly one trial (the killed partial ones were cleared)
    for id in &ids {
        let journal = std::fs::read_to_string(out.join("trials").join(id).join("journal.jsonl"))
            .expect("journal");
        let starts = journal
            .lines()
            .filter(|l| l.contains("\"type\":\"start\""))
            .count();
        assert_eq!(starts, 1, "{id}");
    }
    assert!(out.join("report.html").is_file() && out.join("table.md").is_file());
    assert!(
        text.contains(&format!("{total} trials ({} done before)", before.len())),
        "{text}"
    );
    // no negative zero anywhere in what an evaluation writes (issue 25: a one-cell path
    // journaled `path_length_m: -0.0`)
    let mut files = vec![out.join("results.jsonl"), out.join("summary.json")];
    files.extend(
        ids.iter()
            .map(|id| out.join("trials").join(id).join("journal.jsonl")),
    );
    for f in files {
        let text = std::fs::read_to_string(&f).expect("read");
        assert_eq!(negative_zero(&text), None, "{}", f.display());
    }
}

/// The first JSON number in `text` that is a negative zero (`-0`, `-0.0`, `-0.00`, …), with
/// what surrounds it.
fn negative_zero(text: &str) -> Option<String> {
    let b = text.as_bytes();
    for (i, w) in b.windows(2).enumerate() {
        if w != b"-0" || (i > 0 && !matches!(b[i - 1], b':' | b'[' | b',' | b' ')) {
            continue;
        }
        let mut j = i + 2;
        if b.get(j) == Some(&b'.') {
            j += 1;
            while b.get(j) == Some(&b'0') {
                j += 1;
            }
        }
        if matches!(b.get(j), Some(b',' | b']' | b'}' | b'\n') | None) {
            let lo = i.saturating_sub(40);
            return Some(String::from_utf8_lossy(&b[lo..(j + 1).min(b.len())]).into_owned());
        }
    }
    None
}

/// `--concurrency` above the provider limit `vlm.concurrency` says so and how to raise it (it
/// used to cap requests in flight without a word); the oracle shares no limiter and says nothing.
#[test]
fn concurrency_above_the_provider_limit_says_so() {
    use std::io::{BufRead, BufReader};
    // a server that accepts and never answers: the note comes before any request could
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    let url = format!("http://{}/v1", listener.local_addr().expect("addr"));
    let tmp = tempfile::tempdir().expect("tmp");
    let mut child = bumble()
        .args(["eval", "--bundle"])
        .arg(root())
        .args(["--suite", "smoke", "--concurrency", "8", "--vlm"])
        .arg(format!("openai:gpt-4o@{url}"))
        .arg("--out")
        .arg(tmp.path().join("ev"))
        .env("OPENAI_API_KEY", "sk-test")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    let stderr = child.stderr.take().expect("stderr");
    let note = BufReader::new(stderr)
        .lines()
        .map_while(Result::ok)
        .find(|l| l.contains("vlm.concurrency"));
    let _ = child.kill();
    let _ = child.wait();
    drop(listener);
    let note = note.expect("a note about vlm.concurrency on stderr");
    assert!(
        note.contains("--concurrency 8")
            && note.contains("allows 4 VLM request(s)")
            && note.contains("concurrency: 8"),
        "{note}"
    );

    let out = bumble()
        .args(["eval", "--bundle"])
        .arg(root())
        .args([
            "--suite",
            "smoke",
            "--vlm",
            "oracle",
            "--concurrency",
            "8",
            "--seeds",
            "1..1",
            "--out",
        ])
        .arg(tmp.path().join("oracle"))
        .output()
        .expect("run");
    assert!(
        !String::from_utf8_lossy(&out.stderr).contains("vlm.concurrency"),
        "the oracle has no provider limit"
    );
}
