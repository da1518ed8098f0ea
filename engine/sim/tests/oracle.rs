//! The oracle solves every task × instruction variant of the fixture building for seeds 1–10,
//! through a minimal two-stage driver (the agent crate's loop is not available to this crate).
mod common;
use common::driver;

#[test]
fn oracle_solves_every_fixture_task_for_seeds_1_to_10() {
    let dir = tempfile::tempdir().expect("tmp");
    let bundle = common::bundle(dir.path());
    let mut failures = Vec::new();
    for bb in bundle.buildings.values() {
        for task in &bb.tasks {
            for (vi, instruction) in task.instructions.iter().enumerate() {
                for seed in 1..=10u64 {
                    let mut set = bumble_sim::SimSet::for_task(
                        &bundle,
                        &task.id.value,
                        seed,
                        Default::default(),
                    )
                    .expect("sim");
                    let (log, ok) = driver::run(&bundle, &mut set, instruction, 40);
                    if !ok {
                        failures.push(format!("{} v{vi} seed {seed}: {:#?}", task.id.value, log));
                    }
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} failure(s):\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn oracle_trials_are_deterministic_and_take_the_paper_route() {
    let dir = tempfile::tempdir().expect("tmp");
    let bundle = common::bundle(dir.path());
    let run = |task: &str, seed: u64| {
        let mut set =
            bumble_sim::SimSet::for_task(&bundle, task, seed, Default::default()).expect("sim");
        driver::run(&bundle, &mut set, "x", 40)
    };
    for task in ["t1_soda", "t1_marker_sky", "t1_chairs"] {
        let (a, ok) = run(task, 3);
        let (b, _) = run(task, 3);
        assert!(ok, "{task}: {a:#?}");
        assert_eq!(a, b, "same seed, same decisions and outcomes");
        if std::env::var("SHOW").is_ok() {
            eprintln!("{task}: {a:#?}");
        }
    }
    // the marker lives upstairs: the trial calls and rides the elevator
    let (log, _) = run("t1_marker_sky", 1);
    let skills: Vec<&str> = log.iter().map(|s| s.skill.as_str()).collect();
    assert!(
        skills.contains(&"call_elevator") && skills.contains(&"use_elevator"),
        "{skills:?}"
    );
    assert_eq!(skills.last(), Some(&"done"));
}

/// The shipped buildings (repository root bundle). Ignored by default: the buildings are being
/// written; run with `cargo test -p bumble-sim --test oracle -- --ignored` (SEEDS=N limits seeds).
#[test]
#[ignore]
fn oracle_solves_the_shipped_buildings() {
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let bundle = match bumble_bundle::Bundle::load(&root) {
        Ok(b) => b,
        Err(r) => panic!("{}", r.human()),
    };
    let seeds: u64 = std::env::var("SEEDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10);
    let (mut ok, mut failures) = (0, Vec::new());
    for bb in bundle.buildings.values() {
        for task in &bb.tasks {
            for (vi, instruction) in task.instructions.iter().enumerate() {
                for seed in 1..=seeds {
                    let mut set = bumble_sim::SimSet::for_task(
                        &bundle,
                        &task.id.value,
                        seed,
                        Default::default(),
                    )
                    .expect("sim");
                    let (log, success) =
                        driver::run(&bundle, &mut set, instruction, task.max_steps.unwrap_or(40));
                    if success {
                        ok += 1;
                    } else {
                        let last: Vec<String> = log
                            .iter()
                            .rev()
                            .take(4)
                            .map(|s| format!("{} {:?} {:?}", s.skill, s.params, s.reason))
                            .collect();
                        failures.push(format!(
                            "{} v{vi} seed {seed}: {} steps, last: {last:?}",
                            task.id.value,
                            log.len()
                        ));
                    }
                }
            }
        }
    }
    eprintln!("{ok} solved, {} failed", failures.len());
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
