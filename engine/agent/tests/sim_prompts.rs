//! Golden prompts from the real simulator: what a text-only model (`inner_monologue`) and a
//! model with marks (`bumble`) are told about the scene at the elevator panel and at the can —
//! what a robot's perception knows: the query's noun, colour, position, size, distance, and,
//! with the OCR stage on, the text legible in the frame — as reviewed snapshots. The trial is
//! the oracle's, so the steps are the ones a solved trial has. And no prompt of the default
//! bundle carries what only the simulator knows: a printed label, an id, a tag.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use bumble_bundle::Bundle;
use bumble_sim::SimOptions;
use common::shipped;
use std::path::{Path, PathBuf};

async fn run(bundle: &Bundle, variant: &str, out: &Path, ocr: bool) {
    run_task_with(
        bundle,
        "b1_diet_soda",
        1,
        variant,
        out,
        ocr,
        SimOptions::default(),
    )
    .await;
}

async fn run_task(bundle: &Bundle, task_id: &str, seed: u64, variant: &str, out: &Path) {
    run_task_with(
        bundle,
        task_id,
        seed,
        variant,
        out,
        false,
        SimOptions::default(),
    )
    .await;
}

/// The oracle's trial of `task_id` (first instruction) with `seed` under `variant`, the OCR
/// stage on or off; it must succeed. The simulator's objects (for the leak check).
async fn run_task_with(
    bundle: &Bundle,
    task_id: &str,
    seed: u64,
    variant: &str,
    out: &Path,
    ocr: bool,
    options: SimOptions,
) -> Vec<bumble_sim::world::SimObject> {
    let (r, handle) =
        common::oracle_trial(bundle, task_id, seed, variant, Some(40), ocr, options, out).await;
    assert_eq!(r.success, Some(true), "{task_id} {variant}: {}", r.reason);
    handle.lock().objects.clone()
}

/// The prompt file of the first step whose decision was `skill`, for `param` (None: stage 1).
fn prompt_of(out: &Path, skill: &str, param: Option<&str>) -> String {
    let journal = std::fs::read_to_string(out.join("journal.jsonl")).unwrap();
    let step = journal
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .find(|v| v["type"] == "decision" && v["skill"] == skill)
        .and_then(|v| v["step"].as_u64())
        .unwrap_or_else(|| panic!("no {skill} step"));
    let file = match param {
        Some(p) => format!("steps/{step:03}/parameter_{p}.txt"),
        None => format!("steps/{step:03}/skill_selection.txt"),
    };
    scene_part(&std::fs::read_to_string(out.join(&file)).unwrap())
}

/// The part of a prompt about the scene and the candidates (the rest has its own goldens).
fn scene_part(text: &str) -> String {
    text.lines()
        .skip_while(|l| {
            !(l.starts_with("Scene")
                || l.starts_with("What the perception")
                || l.starts_with("Candidates")
                || l.starts_with("Options"))
        })
        .take_while(|l| !l.starts_with("Answer"))
        .collect::<Vec<_>>()
        .join("\n")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn scene_descriptions_say_what_perception_knows_and_ocr_reads_legible_text() {
    let bundle = shipped();
    let tmp = tempfile::tempdir().unwrap();
    for (variant, ocr) in [
        ("inner_monologue", false),
        ("bumble", false),
        ("inner_monologue", true),
    ] {
        let out = tmp.path().join(format!("{variant}{ocr}"));
        run(&bundle, variant, &out, ocr).await;
        for (skill, param) in [
            ("use_elevator", Some("button")),
            ("pick_up_object", Some("object_of_interest")),
            ("pick_up_object", None),
        ] {
            let name = format!(
                "{variant}{}__{skill}__{}",
                if ocr { "_ocr" } else { "" },
                param.unwrap_or("stage1")
            );
            insta::assert_snapshot!(name, prompt_of(&out, skill, param));
        }
    }
}

/// Every prompt file of a trace, concatenated.
fn all_prompts(out: &Path) -> String {
    let mut text = String::new();
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(out.join("steps"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    dirs.sort();
    for d in dirs {
        for e in std::fs::read_dir(d).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "txt") {
                text.push_str(&std::fs::read_to_string(p).unwrap());
            }
        }
    }
    text
}

/// The default bundle (OCR off) tells the model nothing only the simulator knows: no printed
/// label of any object in the scene (many distractors, so there are many), no object id (of
/// the ids that are not plain words), no tag, in any prompt of any variant.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn no_prompt_of_the_default_bundle_carries_simulator_ground_truth() {
    let bundle = shipped();
    let tmp = tempfile::tempdir().unwrap();
    let mut checked = 0;
    for (task, variant) in [
        ("b1_diet_soda", "bumble"),
        ("b1_diet_soda", "inner_monologue"),
        ("b1_diet_soda", "no_som"),
        ("b2_marker_grass", "inner_monologue"),
        ("b1_chairs", "bumble"),
    ] {
        let out = tmp.path().join(format!("{task}-{variant}"));
        let objects = run_task_with(
            &bundle,
            task,
            1,
            variant,
            &out,
            false,
            SimOptions {
                clutter: Some(bumble_sim::Clutter::Many),
                ..SimOptions::default()
            },
        )
        .await;
        let prompts = all_prompts(&out).to_lowercase();
        for o in &objects {
            // an id that is a plain word (`towel`) is a word of the building directory too
            let mut secrets: Vec<String> = Vec::new();
            if o.id.contains(|c: char| c == '_' || c.is_ascii_digit()) {
                secrets.push(o.id.to_lowercase());
            }
            secrets.extend(o.label.iter().map(|l| format!("\"{}\"", l.to_lowercase())));
            secrets.extend(
                o.label
                    .iter()
                    .map(|l| format!("reads {}", l.to_lowercase())),
            );
            for s in secrets {
                assert!(
                    !prompts.contains(&s),
                    "{task} {variant}: a prompt says `{s}` ({})",
                    o.id
                );
            }
            checked += 1;
        }
        for word in ["tagged", "fragile", "wet_floor_sign", "reads \""] {
            assert!(
                !prompts.contains(word),
                "{task} {variant}: a prompt says `{word}`"
            );
        }
    }
    assert!(checked > 100, "{checked} objects checked");
}

/// `no_som` at the reception's four identical chairs (`b1_chairs`, seed 2: the trial that
/// failed while the answer could only be "chair reception", which resolved to the chair next
/// to the robot, and the push hit the robot). Pinned: what the model is told about the scene
/// at the first such answer, and every answer of the trial that needed the scene
/// description's own position or distance words, with the segment the loop's resolution
/// picked — the oracle's target, the one chair that fits the words.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn no_som_names_one_of_identical_reception_chairs_by_where_it_is() {
    let bundle = shipped();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("chairs");
    run_task(&bundle, "b1_chairs", 2, "no_som", &out).await;
    let journal = std::fs::read_to_string(out.join("journal.jsonl")).unwrap();
    let qualified: Vec<serde_json::Value> = journal
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .filter(|v| {
            v["type"] == "parameter"
                && v["explanation"]
                    .as_str()
                    .is_some_and(|e| e.starts_with("the match for"))
        })
        .collect();
    assert!(
        !qualified.is_empty(),
        "no answer used position or distance words"
    );
    let first = &qualified[0];
    let (step, name) = (
        first["step"].as_u64().unwrap(),
        first["name"].as_str().unwrap(),
    );
    let prompt =
        std::fs::read_to_string(out.join(format!("steps/{step:03}/parameter_{name}.txt"))).unwrap();
    for p in &qualified {
        let e = p["explanation"].as_str().unwrap();
        assert!(
            e.contains(" 1 of them fit "),
            "the words name one chair alone: {e}"
        );
    }
    // every answer in words of the trial, with the segment it resolved to
    let answers: Vec<String> = qualified
        .iter()
        .map(|p| {
            format!(
                "step {}: {}\n  oracle: {}\n  resolved: {}",
                p["step"],
                p["candidate"].as_str().unwrap(),
                p["reasoning"].as_str().unwrap_or(""),
                p["explanation"].as_str().unwrap()
            )
        })
        .collect();
    insta::assert_snapshot!(
        "no_som__b1_chairs_seed2__reception_chairs",
        format!("{}\n\n{}\n", scene_part(&prompt), answers.join("\n"))
    );
}
