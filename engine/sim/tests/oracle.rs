//! The oracle solves every task × instruction variant of the fixture building for seeds 1–10,
//! through a minimal two-stage driver (the agent crate's loop is not available to this crate).
mod common;
use bumble_bundle::spec::GeneratorKind;
use common::driver;
use std::collections::BTreeSet;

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

fn shipped_bundle() -> bumble_bundle::Bundle {
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    match bumble_bundle::Bundle::load(&root) {
        Ok(b) => b,
        Err(r) => panic!("{}", r.human()),
    }
}

/// Runs the oracle on the shipped tasks the filter keeps, every instruction variant (or only the
/// first), seeds `1..=seeds`; panics listing the failures.
fn solve_shipped(keep: &dyn Fn(&str) -> bool, all_variants: bool, seeds: u64) {
    let bundle = shipped_bundle();
    let (mut ok, mut failures) = (0, Vec::new());
    for bb in bundle.buildings.values() {
        for task in bb.tasks.iter().filter(|t| keep(&t.id.value)) {
            let variants = if all_variants {
                task.instructions.len()
            } else {
                1
            };
            for (vi, instruction) in task.instructions.iter().take(variants).enumerate() {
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

/// A representative subset of the shipped buildings (repository root bundle), fast enough for
/// CI: every building's diet-soda and sky-marker tasks, first instruction, seeds 1–3.
#[test]
fn oracle_solves_the_shipped_soda_and_marker_tasks_for_seeds_1_to_3() {
    solve_shipped(
        &|id| id.ends_with("_diet_soda") || id.ends_with("_marker_sky"),
        false,
        3,
    );
}

/// Every fetch task of the shipped buildings (diet soda, cluttered, markers, spill, moisture),
/// every instruction variant. Seeds 1–3 by default; `SEEDS=10` for the full sweep.
#[test]
#[ignore = "slow: the sweep over every fetch task; run with --ignored (SEEDS=N sets the seeds)"]
fn oracle_solves_the_shipped_fetch_tasks() {
    let seeds: u64 = std::env::var("SEEDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3);
    solve_shipped(&|id| !id.ends_with("_chairs"), true, seeds);
}

/// The chair-row task of b1, every instruction variant: the oracle pushes the scattered
/// reception chairs into one row. Seeds 1–2 by default; `SEEDS=10` for the full sweep.
#[test]
fn oracle_solves_the_shipped_chairs_task() {
    let seeds: u64 = std::env::var("SEEDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2);
    solve_shipped(&|id| id.ends_with("_chairs"), true, seeds);
}

/// The oracle changes floors by the elevator of the world's route (what `bumble route` prints):
/// in the two-elevator building, from every landmark of floor 1 to every landmark of floor 2,
/// it reaches the goal and the cab that moved is the one its itinerary rides. (From
/// `corridor_n_1` the freight call buttons are in view, 12 px each and too far to press: the
/// oracle walks on to the elevator landmark of its route instead of asking to go next to
/// them, which no skill can do.)
#[test]
fn oracle_rides_the_elevator_of_the_world_route() {
    use bumble_bundle::model::Predicate;
    let bundle = shipped_bundle();
    let ids = |floor: i32| -> Vec<String> {
        bundle.buildings["b3"]
            .config
            .landmarks
            .iter()
            .filter(|l| l.floor.value == floor && l.elevator.is_none())
            .map(|l| l.id.value.clone())
            .collect()
    };
    let (mut rides, mut failures) = (BTreeSet::new(), Vec::new());
    for a in ids(1) {
        for b in ids(2) {
            let options = bumble_sim::SimOptions {
                start_landmark: Some(a.clone()),
                random_obstacles: false,
                focus: Vec::new(),
                ..Default::default()
            };
            let mut set = bumble_sim::build(&bundle, "b3", "default", 1, options).expect("sim");
            let goal = Predicate::RobotAt {
                landmark: b.clone(),
                within_m: 0.3,
            };
            set.oracle = bumble_sim::Oracle::new(set.handle.clone(), &bundle, Some(goal.clone()));
            set.judge = bumble_sim::SimJudge::new(set.handle.clone(), Some(goal));
            let route = set.oracle.itinerary(&a, &b).expect("itinerary");
            let planned: Vec<&str> = route
                .legs
                .iter()
                .filter_map(|l| match l {
                    bumble_world::Leg::Elevator { elevator, .. } => Some(elevator.as_str()),
                    bumble_world::Leg::Walk { .. } => None,
                })
                .collect();
            let (log, ok) = driver::run(&bundle, &mut set, "go there", 20);
            let sim = set.handle.lock();
            let moved: Vec<&str> = sim
                .elevators
                .iter()
                .filter(|e| e.current_floor == 2)
                .map(|e| e.id.as_str())
                .collect();
            if !ok || moved != planned {
                failures.push(format!(
                    "{a} → {b}: planned {planned:?}, rode {moved:?}, {log:?}"
                ));
            }
            rides.extend(moved.iter().map(|s| s.to_string()));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert_eq!(
        rides.len(),
        2,
        "both elevators are taken by some pair: {rides:?}"
    );
}

/// An object in the middle of a large table is out of the arm's reach from every free spot: the
/// oracle says so and stops, instead of shuffling the base along the table edge until the step
/// budget runs out.
#[test]
fn the_oracle_reports_an_object_beyond_reach_from_everywhere_instead_of_oscillating() {
    let scene = common::SCENE
        .replace(
            "center: [16.5, 8.8], size_m: [1.4, 0.8, 0.75]",
            "center: [16.5, 8.8], size_m: [2.4, 1.6, 0.75]",
        )
        .replace("role: target\n    count: [1, 1]", "role: target\n    count: [0, 0]")
        .replace(
            "objects:\n",
            "objects:\n  - { id: diet_far, category: soda_can, label: DIET COLA, shape: cylinder, size_m: [0.066, 0.066, 0.122], on: kitchen_table, at: [0.0, 0.0], color: silver, attributes: { brand: cola, diet: \"true\" }, tags: [graspable] }\n",
        );
    let dir = tempfile::tempdir().expect("tmp");
    let bundle = common::bundle_with_scene(dir.path(), &scene);
    let mut set =
        bumble_sim::SimSet::for_task(&bundle, "t1_soda", 1, Default::default()).expect("sim");
    let (log, ok) = driver::run(&bundle, &mut set, "a diet soda", 40);
    assert!(!ok, "not solvable: {log:#?}");
    let last = log.last().expect("steps");
    assert_eq!(last.skill, "done", "{log:#?}");
    assert!(
        last.reasoning.contains("unreachable") && last.reasoning.contains("diet_far"),
        "{log:#?}"
    );
    assert!(log.len() <= 3, "it stops at once: {log:#?}");
    // the same object at the table's edge is fetched
    let near = scene.replace(
        "on: kitchen_table, at: [0.0, 0.0]",
        "on: kitchen_table, at: [0.0, -0.6]",
    );
    let dir = tempfile::tempdir().expect("tmp");
    let bundle = common::bundle_with_scene(dir.path(), &near);
    let mut set =
        bumble_sim::SimSet::for_task(&bundle, "t1_soda", 1, Default::default()).expect("sim");
    let (log, ok) = driver::run(&bundle, &mut set, "a diet soda", 40);
    assert!(ok, "{log:#?}");
    assert!(log.len() <= 8, "{log:#?}");
}

/// The oracle says in its response meta when no candidate shows what it means to act on (its
/// answer is then a stand-in: a perception miss for the failure analysis), and, built to offer
/// them, gives free-text questions (`no_som`) wrong words: each names another thing among the
/// parameter's segments, never the intended one.
#[test]
fn the_oracle_flags_stand_in_answers_and_offers_wrong_words_on_request() {
    use bumble_core::vlm::{CandidateInfo, Query};
    use bumble_core::{Perception, RobotBackend};
    let bundle = shipped_bundle();
    let task = "b1_diet_soda";
    let (_, t) = bundle.task(task).expect("task");
    let instruction = t.instructions[0].clone();
    let build = || {
        let mut set =
            bumble_sim::SimSet::for_task(&bundle, task, 1, Default::default()).expect("sim");
        set.oracle = bumble_sim::Oracle::new(set.handle.clone(), &bundle, Some(t.success.clone()))
            .offering_wrong_words();
        set
    };
    // the first step that names an object among segments
    let (log, ok) = driver::run(&bundle, &mut build(), &instruction, 40);
    assert!(ok, "{log:?}");
    let (at, skill, param) = log
        .iter()
        .enumerate()
        .find_map(|(i, s)| {
            let sk = bundle.skill(&s.skill)?;
            let (name, p) = sk.parameter_of(GeneratorKind::Segments)?;
            Some((
                i,
                sk,
                (name.to_string(), p.generator.segments_query()?.to_string()),
            ))
        })
        .expect("a step with a segments parameter");
    let mut set = build();
    driver::run(&bundle, &mut set, &instruction, at as u32);
    let step = at as u32 + 1;
    let obs = set.backend.observe().expect("observe");
    let skills: Vec<String> = bundle.skills.iter().map(|s| s.name.clone()).collect();
    let chose = driver::ask_full(
        &set.oracle,
        Query::SkillSelection {
            instruction: instruction.clone(),
            skills,
            step,
        },
    );
    assert_eq!(
        chose.json.as_ref().and_then(|j| j["skill_name"].as_str()),
        Some(skill.name.as_str())
    );
    let question = |candidates: Vec<CandidateInfo>| Query::Parameter {
        instruction: instruction.clone(),
        subtask: String::new(),
        skill: skill.name.clone(),
        parameter: param.0.clone(),
        generator: "segments".into(),
        candidates,
        step,
    };
    // free text: the right words, and wrong words that name other segments of the query
    let free = driver::ask_full(&set.oracle, question(Vec::new()));
    let right = free.json.as_ref().expect("json")[&param.0]
        .as_str()
        .expect("words")
        .to_string();
    assert!(!right.is_empty());
    assert_ne!(
        free.meta
            .get(bumble_sim::oracle::META_FOUND)
            .map(String::as_str),
        Some("false")
    );
    let wrong: Vec<String> = serde_json::from_str(
        free.meta
            .get(bumble_sim::oracle::META_WRONG_WORDS)
            .expect("wrong words offered"),
    )
    .expect("a JSON array");
    let segments = set
        .perception
        .segments(&obs.frame, &param.1)
        .expect("segments");
    assert!(segments.len() > 1, "other things in view: {segments:?}");
    assert!(!wrong.is_empty(), "wrong words for the other segments");
    assert!(!wrong.contains(&right), "{right} among {wrong:?}");
    // a candidate that shows nothing the oracle means: a stand-in answer, flagged
    let bogus = CandidateInfo {
        id: "1".into(),
        explanation: String::new(),
        payload: serde_json::json!({"frame_seq": obs.frame.seq, "segment": 1, "bbox": [0, 0, 2, 2], "pixel": [1, 1], "centroid_map": [-50.0, -50.0, 0.0], "distance_m": 60.0, "label": "nothing"}),
    };
    let stand_in = driver::ask_full(&set.oracle, question(vec![bogus]));
    assert_eq!(
        stand_in
            .meta
            .get(bumble_sim::oracle::META_FOUND)
            .map(String::as_str),
        Some("false"),
        "{stand_in:?}"
    );
    // without the offer, no wrong words (they cost a perception query each)
    let plain = bumble_sim::Oracle::new(set.handle.clone(), &bundle, Some(t.success.clone()));
    let _ = driver::ask_full(
        &plain,
        Query::SkillSelection {
            instruction: instruction.clone(),
            skills: bundle.skills.iter().map(|s| s.name.clone()).collect(),
            step,
        },
    );
    let free = driver::ask_full(&plain, question(Vec::new()));
    assert!(!free.meta.contains_key(bumble_sim::oracle::META_WRONG_WORDS));
}
