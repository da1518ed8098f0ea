//! A trial per shipped building on the simulator with the privileged oracle, through the real
//! loop (prompts rendered, answers validated, primitives executed by the simulator), then a
//! replay of the first trace that must make identical decisions.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use bumble_agent::{EndReason, Settings, TrialParts, TrialSpec, compare_decisions, run_trial};
use bumble_bundle::Bundle;
use bumble_memory::LongTermMemory;
use bumble_sim::{SimOptions, SimSet};
use bumble_world::BuildingWorld;
use std::path::Path;
use std::sync::Arc;

mod common;

use common::shipped;

async fn trial(
    bundle: &Bundle,
    task_id: &str,
    out: &Path,
    vlm: Option<Arc<dyn bumble_core::vlm::VlmProvider>>,
    max_steps: Option<u32>,
) -> bumble_agent::TrialResult {
    let (bb, task) = bundle.task(task_id).expect("task");
    let world =
        BuildingWorld::from_bundle(bb, bundle.manifest.robot.footprint_radius_m).expect("world");
    let SimSet {
        mut backend,
        mut perception,
        mut judge,
        oracle,
        ..
    } = SimSet::for_task(bundle, task_id, 1, SimOptions::default()).expect("sim");
    let spec = TrialSpec {
        instruction: task.instructions[0].clone(),
        task_id: Some(task_id.to_string()),
        building: bb.config.name.value.clone(),
        scene: task.scene.value.clone(),
        seed: 1,
        settings: Settings::resolve(bundle, "bumble").expect("variant"),
        max_steps: max_steps
            .unwrap_or(task.max_steps.unwrap_or(bundle.manifest.defaults.max_steps)),
        out_dir: out.to_path_buf(),
        cancel: bumble_vlm::Cancel::new(),
    };
    let ltm = LongTermMemory::from_bundle(bundle);
    let vlm: Arc<dyn bumble_core::vlm::VlmProvider> = vlm.unwrap_or_else(|| Arc::new(oracle));
    let mut trace = Vec::new();
    let result = run_trial(
        TrialParts {
            bundle,
            world: &world,
            spec: &spec,
            backend: &mut backend,
            perception: &mut perception,
            vlm,
            ltm: &ltm,
        },
        Some(&mut judge),
        &mut |e| {
            trace.push(format!(
                "{} {:?} {:?} {:?} -> {} {:?}",
                e.step, e.subtask, e.skill, e.params, e.success, e.reason
            ))
        },
        None,
    )
    .await;
    println!("{task_id}: {:?}\n{}", result.end, trace.join("\n"));
    result
}

/// The loop drives the simulator with the oracle in every building: every step's answers are
/// valid (the oracle answers the loop's own queries), every call reaches the simulator, the
/// trace is complete, and a replay of it makes identical decisions.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn oracle_drives_the_loop_in_every_building_and_replays_identically() {
    let bundle = shipped();
    let tmp = tempfile::tempdir().unwrap();
    for task in ["b1_diet_soda", "b2_diet_soda", "b3_diet_soda"] {
        let out = tmp.path().join(task);
        let result = trial(&bundle, task, &out, None, Some(6)).await;
        assert!(
            !matches!(result.end, EndReason::Error(_)),
            "{task}: {}",
            result.reason
        );
        let journal: Vec<serde_json::Value> = std::fs::read_to_string(out.join("journal.jsonl"))
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(journal[0]["privileged"], true);
        assert_eq!(journal.last().unwrap()["type"], "end");
        let vlm: Vec<_> = journal.iter().filter(|l| l["type"] == "vlm").collect();
        assert!(
            vlm.iter().all(|l| l["valid"] == true),
            "{task}: the oracle's answers validate"
        );
        let executed = journal.iter().filter(|l| l["type"] == "execute").count();
        assert_eq!(executed as u32, result.steps, "{task}: one call per step");
        assert!(out.join("report.html").is_file() || !result.warnings.is_empty());
        let again = tmp.path().join(format!("{task}_replayed"));
        let replay = Arc::new(bumble_vlm::ReplayProvider::open(&out).expect("replay"));
        trial(&bundle, task, &again, Some(replay), Some(6)).await;
        compare_decisions(&out, &again).expect("replay makes identical decisions");
    }
}

/// The oracle solves the diet-soda task through the loop: judged a success by the simulator.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn oracle_solves_the_diet_soda_task_in_b2_and_b3() {
    solve(&["b2_diet_soda", "b3_diet_soda"]).await;
}

/// The same in b1 (start on another floor than the kitchen).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn oracle_solves_the_diet_soda_task_in_b1() {
    solve(&["b1_diet_soda"]).await;
}

async fn solve(tasks: &[&str]) {
    let bundle = shipped();
    let tmp = tempfile::tempdir().unwrap();
    for task in tasks {
        let result = trial(&bundle, task, &tmp.path().join(task), None, None).await;
        assert_eq!(result.end, EndReason::Done, "{task}: {}", result.reason);
        assert_eq!(result.success, Some(true), "{task}: {:?}", result.judgement);
    }
}
