//! End-to-end trials: `bumble run` (the README's first command) on the simulator with the
//! oracle, its trace and report, `bumble replay`, and a whole trial through the `openai:`
//! provider against a local OpenAI-compatible server (127.0.0.1) that answers from the oracle.

mod common;

use common::{bumble, copy_dir, journal, root};
use std::path::Path;
use std::sync::Arc;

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

/// A free instruction has no success predicate; the oracle plans only toward one, so
/// `bumble run` says so (the README's own example) as a usage error, before any trace folder
/// exists, instead of selecting `done` as if the task were carried out.
#[test]
fn the_oracle_refuses_a_free_instruction_it_cannot_plan() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = tmp.path().join("free");
    for vlm in ["oracle", "noisy:0.2"] {
        let run = bumble()
            .current_dir(root())
            .args([
                "run",
                "--building",
                "b2",
                "--task",
                "Go to the lounge and pick up a towel",
                "--max-steps",
                "3",
                "--vlm",
                vlm,
                "--out",
            ])
            .arg(&out)
            .output()
            .expect("run");
        assert_eq!(run.status.code(), Some(2), "a usage error with --vlm {vlm}");
        let said = String::from_utf8_lossy(&run.stderr);
        assert!(
            said.contains("the oracle cannot plan this instruction")
                && said.contains("Go to the lounge and pick up a towel")
                && said.contains("--task-id"),
            "the terminal says why and what to do: {said}"
        );
        assert!(!out.exists(), "no trace folder for a refused run");
    }
}

#[test]
fn a_noisy_oracle_runs_in_bumble_run_too() {
    let tmp = tempfile::tempdir().expect("tempdir");
    // P = 1: every answer a wrong valid option, marked as such in the journal
    let out = tmp.path().join("noisy");
    let run = bumble()
        .current_dir(root())
        .args([
            "run",
            "--task-id",
            "b1_diet_soda",
            "--vlm",
            "noisy:1:7",
            "--max-steps",
            "3",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .expect("run bumble");
    assert_eq!(
        run.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let j = journal(&out);
    let vlm: Vec<_> = j.iter().filter(|l| l["type"] == "vlm").collect();
    assert!(!vlm.is_empty());
    assert!(
        vlm.iter()
            .all(|l| l["response"]["meta"]["noisy"] == "wrong"),
        "every answer is a deliberate mistake"
    );
    // P = 0 is the oracle itself
    let out0 = tmp.path().join("noisy0");
    let run = bumble()
        .current_dir(root())
        .args(["run", "--task-id", "b1_diet_soda", "--vlm", "noisy:0"])
        .arg("--out")
        .arg(&out0)
        .output()
        .expect("run bumble");
    assert_eq!(
        run.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&run.stdout)
    );
    let bad = bumble()
        .current_dir(root())
        .args(["run", "--task-id", "b1_diet_soda", "--vlm", "noisy:1.5"])
        .arg("--out")
        .arg(tmp.path().join("never"))
        .output()
        .expect("run bumble");
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("not a probability"));
    assert!(
        !tmp.path().join("never").exists(),
        "no trace folder for a bad argument"
    );
}

#[test]
fn run_refuses_bad_arguments_clearly() {
    let out = bumble()
        .current_dir(root())
        .args(["run", "--task-id", "b1_diet_sod"])
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(2), "a usage error");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bumble tasks"), "{err}");
    assert!(err.contains("did you mean `b1_diet_soda`"), "{err}");
    // Errors found after the bundle is read leave no trace folder behind.
    let tmp = tempfile::tempdir().expect("tmp");
    for bad in [
        &["--vlm", "nonsense:model"][..],
        &["--perception", "lidar"][..],
        &["--start", "kitchen_99"][..],
        &["--scene", "other"][..],
        &["--variant", "no_comt"][..],
    ] {
        let dir = tmp.path().join("never");
        let out = bumble()
            .current_dir(root())
            .args(["run", "--task-id", "b1_diet_soda"])
            .args(bad)
            .arg("--out")
            .arg(&dir)
            .output()
            .expect("run");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{bad:?}: {err}");
        assert!(!dir.exists(), "{bad:?} left a trace folder behind");
        if bad[0] == "--variant" {
            assert!(err.contains("did you mean `no_cot`"), "{err}");
        }
        if bad[0] == "--scene" {
            assert!(err.contains("cannot change it"), "{err}");
        }
    }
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

/// Copies the parts of the shipped bundle a trial in b2 needs into `to` (memory.d stays empty).
fn copy_bundle_b2(to: &Path) {
    for d in ["skills.d", "prompts.d", "buildings.d/b2"] {
        copy_dir(&root().join(d), &to.join(d));
    }
    std::fs::copy(root().join("bumble.yaml"), to.join("bumble.yaml")).expect("manifest");
}

#[test]
fn memory_add_turns_a_trace_step_into_an_entry_that_lints_and_is_retrieved() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let bundle = tmp.path().join("bundle");
    copy_bundle_b2(&bundle);
    let trace = tmp.path().join("trace");
    let run = bumble()
        .args(["run", "--bundle"])
        .arg(&bundle)
        .args(["--task-id", "b2_diet_soda", "--max-steps", "2", "--out"])
        .arg(&trace)
        .output()
        .expect("run");
    assert!(
        trace.join("journal.jsonl").exists(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let add = bumble()
        .args(["memory", "add", "--bundle"])
        .arg(&bundle)
        .arg("--trace")
        .arg(&trace)
        .args([
            "--step",
            "1",
            "--stage",
            "skill_selection",
            "--correct",
            "navigate_to_point_on_ground",
            "--lesson",
            "Look around the kitchen before going elsewhere.",
        ])
        .output()
        .expect("memory add");
    assert_eq!(
        add.status.code(),
        Some(0),
        "{}\n{}",
        String::from_utf8_lossy(&add.stdout),
        String::from_utf8_lossy(&add.stderr)
    );
    let entries: Vec<_> = std::fs::read_dir(bundle.join("memory.d"))
        .expect("memory.d")
        .flatten()
        .map(|e| e.path())
        .collect();
    let yaml = entries
        .iter()
        .find(|p| p.extension().is_some_and(|e| e == "yaml"))
        .expect("an entry YAML");
    let text = std::fs::read_to_string(yaml).expect("read");
    assert!(text.contains("Look around the kitchen"), "{text}");
    assert!(
        entries
            .iter()
            .any(|p| p.extension().is_some_and(|e| e == "png")),
        "the step image is stored beside it"
    );
    let lint = bumble().arg("lint").arg(&bundle).output().expect("lint");
    assert_eq!(
        lint.status.code(),
        Some(0),
        "the new entry lints clean:\n{}",
        String::from_utf8_lossy(&lint.stdout)
    );
    // without --lesson and with the oracle as VLM, the error says what to do
    let no = bumble()
        .args(["memory", "add", "--bundle"])
        .arg(&bundle)
        .arg("--trace")
        .arg(&trace)
        .args(["--step", "1", "--correct", "done"])
        .output()
        .expect("memory add");
    assert_eq!(no.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&no.stderr).contains("--lesson"));
    // --correct is checked against what the step could have chosen.
    for (args, needle) in [
        (
            &["--step", "1", "--correct", "7"][..],
            "is not a skill name",
        ),
        (
            &["--step", "1", "--correct", "navigate_to_pont_on_ground"][..],
            "did you mean `navigate_to_point_on_ground`",
        ),
        (
            &["--step", "1", "--parameter", "landmark", "--correct", "ZZ"][..],
            "candidates step 1 offered",
        ),
    ] {
        let out = bumble()
            .args(["memory", "add", "--bundle"])
            .arg(&bundle)
            .arg("--trace")
            .arg(&trace)
            .args(args)
            .args(["--lesson", "x"])
            .output()
            .expect("memory add");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}
