//! The oracle solves every task × instruction variant of the fixture building for seeds 1–10,
//! through a minimal two-stage driver (the agent crate's loop is not available to this crate).
mod common;
use common::driver;

#[test]
fn oracle_solves_every_fixture_task_for_seeds_1_to_10() {
    let dir = tempfile::tempdir().expect("tmp");
    let bundle = common::bundle(dir.path());
    let mut failures = Vec::new();
    for (_, bb) in &bundle.buildings {
        for task in &bb.tasks {
            for (vi, instruction) in task.instructions.iter().enumerate() {
                for seed in 1..=10u64 {
                    let mut set = bumble_sim::SimSet::for_task(&bundle, &task.id.value, seed, Default::default()).expect("sim");
                    let (log, ok) = driver::run(&bundle, &mut set, instruction, 40);
                    if !ok {
                        failures.push(format!("{} v{vi} seed {seed}: {:#?}", task.id.value, log));
                    }
                }
            }
        }
    }
    assert!(failures.is_empty(), "{} failure(s):\n{}", failures.len(), failures.join("\n"));
}

#[test]
fn oracle_trials_are_deterministic_and_take_the_paper_route() {
    let dir = tempfile::tempdir().expect("tmp");
    let bundle = common::bundle(dir.path());
    let run = |task: &str, seed: u64| {
        let mut set = bumble_sim::SimSet::for_task(&bundle, task, seed, Default::default()).expect("sim");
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
    assert!(skills.contains(&"call_elevator") && skills.contains(&"use_elevator"), "{skills:?}");
    assert_eq!(skills.last(), Some(&"done"));
}
