//! The paper's clutter where decisions are made: the oracle runs every shipped task at clutter
//! levels none / few / many (seeds 1–3, first instruction, variant `bumble`) and this counts
//! the segments perception returns in the view of each pick / push decision (the `all objects`
//! segments of a step that chose `pick_up_object` or `push_object_on_ground`). It prints the
//! README's table: per level, the median over the shipped tasks of each task's median segments
//! per decision view, with the range over tasks and the oracle's solve rate. Ignored (a few
//! minutes): `cargo test --workspace --test clutter_views -- --ignored --nocapture`.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use bumble_bundle::Bundle;
use bumble_sim::{Clutter, SimOptions};
use common::shipped;
use std::collections::BTreeMap;
use std::path::Path;

/// The skills whose object decision the paper's clutter is about.
const DECISIONS: [&str; 2] = ["pick_up_object", "push_object_on_ground"];

/// One oracle trial: whether it succeeded, and the segments of each pick / push decision view.
async fn trial(
    bundle: &Bundle,
    task_id: &str,
    seed: u64,
    level: Clutter,
    out: &Path,
) -> (bool, Vec<usize>) {
    let options = SimOptions {
        clutter: Some(level),
        ..SimOptions::default()
    };
    let (r, _) =
        common::oracle_trial(bundle, task_id, seed, "bumble", None, false, options, out).await;
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(out.join("journal.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let mut views = Vec::new();
    for d in lines
        .iter()
        .filter(|v| v["type"] == "decision" && DECISIONS.iter().any(|s| v["skill"] == *s))
    {
        let step = &d["step"];
        if let Some(p) = lines
            .iter()
            .find(|v| v["type"] == "perceive" && &v["step"] == step)
        {
            views.push(p["segments"].as_array().map_or(0, Vec::len));
        }
    }
    (r.success == Some(true), views)
}

fn median(v: &mut [usize]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_unstable();
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2] as f64
    } else {
        (v[n / 2 - 1] + v[n / 2]) as f64 / 2.0
    })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "a few minutes: every shipped task x 3 clutter levels x seeds 1-3; prints the README's table"]
async fn segments_per_decision_view_at_each_clutter_level() {
    let bundle = shipped();
    let tmp = tempfile::tempdir().unwrap();
    let tasks: Vec<String> = bundle
        .buildings
        .values()
        .flat_map(|b| b.tasks.iter().map(|t| t.id.value.clone()))
        .collect();
    let mut rows: Vec<String> = Vec::new();
    let mut medians_by_level: BTreeMap<&str, f64> = BTreeMap::new();
    let mut n = 0;
    for level in [Clutter::None, Clutter::Few, Clutter::Many] {
        let mut per_task: Vec<(String, f64)> = Vec::new();
        let (mut solved, mut trials, mut views_all) = (0, 0, Vec::new());
        for task in &tasks {
            let mut views = Vec::new();
            for seed in 1..=3 {
                n += 1;
                let out = tmp.path().join(format!("t{n}"));
                let (ok, v) = trial(&bundle, task, seed, level, &out).await;
                trials += 1;
                solved += usize::from(ok);
                if !ok {
                    eprintln!(
                        "not solved: {task} seed {seed} at clutter {level:?} ({})",
                        out.display()
                    );
                }
                views.extend(v);
                if ok {
                    std::fs::remove_dir_all(&out).ok();
                }
            }
            views_all.extend(views.iter().copied());
            if let Some(m) = median(&mut views) {
                per_task.push((task.clone(), m));
            }
        }
        let mut ms: Vec<f64> = per_task.iter().map(|(_, m)| *m).collect();
        ms.sort_by(f64::total_cmp);
        let mid = if ms.is_empty() {
            f64::NAN
        } else if ms.len() % 2 == 1 {
            ms[ms.len() / 2]
        } else {
            (ms[ms.len() / 2 - 1] + ms[ms.len() / 2]) / 2.0
        };
        medians_by_level.insert(level.as_str(), mid);
        eprintln!(
            "{}: {:?}",
            level.as_str(),
            per_task
                .iter()
                .map(|(t, m)| format!("{t} {m}"))
                .collect::<Vec<_>>()
        );
        let (lo, hi) = level.range();
        rows.push(format!(
            "| {} ({lo}–{hi} distractors) | {mid} | {}–{} | {} | {} | {solved}/{trials} |",
            level.as_str(),
            ms.first().copied().unwrap_or(f64::NAN),
            ms.last().copied().unwrap_or(f64::NAN),
            per_task.len(),
            views_all.len(),
        ));
    }
    println!(
        "| clutter | segments per pick/push view (median over tasks) | range over tasks | tasks with such a view | views | oracle solved |"
    );
    println!("|---|---|---|---|---|---|");
    for r in &rows {
        println!("{r}");
    }
    assert!(
        medians_by_level["many"] >= 15.0 && medians_by_level["many"] > medians_by_level["few"],
        "{medians_by_level:?}"
    );
    assert!(
        medians_by_level["few"] > medians_by_level["none"],
        "{medians_by_level:?}"
    );
}
