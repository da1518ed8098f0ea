//! End-to-end trials: `bumble run` (the README's first command) on the simulator with the
//! oracle, its trace and report, `bumble replay`, and a whole trial through the `openai:`
//! provider against a local OpenAI-compatible server (127.0.0.1) that answers from the oracle.

use std::path::Path;
use std::process::Command;
use std::sync::Arc;

fn bumble() -> Command {
    Command::new(env!("CARGO_BIN_EXE_bumble"))
}

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn journal(dir: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join("journal.jsonl"))
        .expect("journal.jsonl")
        .lines()
        .map(|l| serde_json::from_str(l).expect("every journal line is JSON"))
        .collect()
}

#[test]
fn readme_demo_succeeds_and_replays_identically() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = tmp.path().join("demo");
    let run = bumble()
        .current_dir(root())
        .args([
            "run",
            "--building",
            "b1",
            "--task-id",
            "b1_diet_soda",
            "--out",
        ])
        .arg(&out)
        .output()
        .expect("run bumble");
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert_eq!(
        run.status.code(),
        Some(0),
        "the demo trial must succeed:\n{stdout}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(
        stdout.contains("step  1"),
        "steps are printed as they happen:\n{stdout}"
    );
    assert!(
        stdout.contains("PRIVILEGED"),
        "the oracle is labelled privileged:\n{stdout}"
    );
    let lines = journal(&out);
    assert_eq!(
        lines.first().map(|l| l["type"].clone()),
        Some("start".into())
    );
    let last = lines.last().expect("lines");
    assert_eq!(last["type"], "end");
    assert_eq!(last["success"], true);
    let executes: Vec<&serde_json::Value> =
        lines.iter().filter(|l| l["type"] == "execute").collect();
    assert!(
        executes.len() >= 3,
        "a building-wide trial takes several calls"
    );
    for e in &executes {
        for k in ["skill", "params", "success", "reason"] {
            assert!(e.get(k).is_some(), "execute line lacks {k}: {e}");
        }
    }
    assert!(
        lines.iter().any(|l| l["type"] == "execute"
            && l["skill"] == "pick_up_object"
            && l["success"] == true)
    );
    let report = std::fs::read_to_string(out.join("report.html")).expect("report.html");
    assert!(
        report.contains("privileged"),
        "the report marks the oracle as privileged"
    );
    for external in ["src=\"http", "href=\"http", "url(http", "@import"] {
        assert!(
            !report.contains(external),
            "report.html must be self-contained (found {external})"
        );
    }

    let replay_out = tmp.path().join("replayed");
    let rep = bumble()
        .current_dir(root())
        .arg("replay")
        .arg(&out)
        .arg("--out")
        .arg(&replay_out)
        .output()
        .expect("replay");
    let rs = String::from_utf8_lossy(&rep.stdout);
    assert_eq!(
        rep.status.code(),
        Some(0),
        "replay must be identical:\n{rs}\n{}",
        String::from_utf8_lossy(&rep.stderr)
    );
    assert!(rs.contains("replay identical"), "{rs}");
}

#[test]
fn free_instruction_runs_without_a_predicate() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = tmp.path().join("free");
    let run = bumble()
        .current_dir(root())
        .args([
            "run",
            "--building",
            "b2",
            "--task",
            "Go to the kitchen",
            "--max-steps",
            "3",
            "--out",
        ])
        .arg(&out)
        .output()
        .expect("run");
    let lines = journal(&out);
    let last = lines.last().expect("end line");
    assert_eq!(last["type"], "end");
    assert!(
        last["success"].is_null(),
        "no success predicate for a free instruction: {last}"
    );
    assert!(run.status.code() == Some(0) || run.status.code() == Some(1));
}

#[test]
fn run_refuses_bad_arguments_clearly() {
    let out = bumble()
        .current_dir(root())
        .args(["run", "--task-id", "no_such_task"])
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("bumble tasks"));
    let out = bumble()
        .current_dir(root())
        .args(["run", "--task-id", "b1_diet_soda", "--variant-index", "7"])
        .output()
        .expect("run");
    assert!(String::from_utf8_lossy(&out.stderr).contains("out of range"));
    let out = bumble()
        .current_dir(root())
        .args(["run", "--task-id", "b1_diet_soda", "--nan-depth-prob", "3"])
        .output()
        .expect("run");
    assert!(String::from_utf8_lossy(&out.stderr).contains("probability"));
}

#[test]
fn whole_trial_through_openai_provider_over_http() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = tmp.path().join("http");
    let args = bumble::commands::run::RunArgs {
        bundle: root().to_path_buf(),
        building: None,
        task: None,
        task_id: Some("b2_diet_soda".into()),
        variant_index: 1,
        scene: None,
        robot: None,
        vlm: Some("openai:oracle-over-http".into()),
        perception: None,
        seed: Some(1),
        max_steps: None,
        out: Some(out.clone()),
        variant: None,
        clutter: None,
        nan_depth_prob: None,
        lidar_dropout_prob: None,
        start: None,
    };
    let factory: bumble::commands::run::VlmFactory = Box::new(|oracle, settings| {
        // a real HTTP server on 127.0.0.1 in its own runtime, answering from the oracle
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let rt = tokio::runtime::Builder::new_multi_thread()
                .worker_threads(1)
                .enable_all()
                .build()
                .expect("runtime");
            rt.block_on(async move {
                let (addr, handle) =
                    bumble_vlm::test_server::serve_openai_compatible(Arc::new(oracle)).await;
                tx.send(addr).expect("send addr");
                let _ = handle.await;
            });
        });
        let addr = rx.recv().expect("server address");
        let mut vlm = settings.vlm.clone();
        let p = vlm.providers.entry("openai".into()).or_default();
        p.send_query_header = Some(true);
        let spec = bumble_vlm::VlmSpec::parse(&format!("openai:oracle-over-http@http://{addr}/v1"))
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let ctx = bumble_vlm::ProviderContext::new(&vlm).with_env(|_| None);
        bumble_vlm::build_provider(&spec, &vlm, &ctx).map_err(|e| anyhow::anyhow!("{e}"))
    });
    let (_, result) = bumble::commands::run::run_with(args, Some(factory)).expect("trial runs");
    assert_eq!(
        result.success,
        Some(true),
        "the trial completes through the openai: provider: {}",
        result.reason
    );
    let lines = journal(&out);
    let start = &lines[0];
    assert!(
        start["vlm"]
            .as_str()
            .is_some_and(|v| v.starts_with("openai")),
        "{start}"
    );
    let vlm_lines: Vec<&serde_json::Value> = lines.iter().filter(|l| l["type"] == "vlm").collect();
    assert!(!vlm_lines.is_empty());
    assert!(
        vlm_lines
            .iter()
            .all(|l| l["response"]["usage"]["input_tokens"].as_u64().is_some()),
        "usage journaled per call"
    );
}
