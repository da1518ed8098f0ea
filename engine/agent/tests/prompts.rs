//! Golden prompts: the rendered stage-1 and stage-2 prompts of a scripted trial, per variant
//! and per generator, as reviewed snapshots (tests/snapshots/). A prompt change shows up as a
//! snapshot diff to review.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::*;

const MEMORY: [(&str, &str); 2] = [
    (
        "0001-pick.yaml",
        "stage: parameter\nskill: pick_up_object\nparameter: object_of_interest\ninstruction: bring me a diet soda\nsubtask: pick the diet soda\nwrong: \"3\"\ncorrect: \"1\"\nlesson: Read the can's label; a regular cola is not a diet soda.\n",
    ),
    (
        "0002-select.yaml",
        "stage: skill_selection\nskill: pick_up_object\ninstruction: bring me a diet soda\nwrong: pick_up_object\ncorrect: move_base\nlesson: Objects farther than arm reach need the base moved first.\n",
    ),
];

fn read(dir: &std::path::Path, rel: &str) -> String {
    std::fs::read_to_string(dir.join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

#[tokio::test]
async fn prompts_per_variant() {
    let tmp = tempfile::tempdir().unwrap();
    let bundle = fixture_bundle(&tmp.path().join("bundle"), &[], &MEMORY);
    for variant in ["bumble", "come", "inner_monologue", "no_cot", "no_som"] {
        let out = tmp.path().join(variant);
        let mut backend = ScriptedBackend::new();
        let mut boxes = grid_boxes(3);
        boxes[2].1 = vec!["fragile".into()];
        let mut perception = ScriptedPerception::new(boxes);
        perception
            .by_query
            .insert("the red can".into(), grid_boxes(1));
        let vlm = ScriptedVlm::new(plan_with(
            vec![
                ("goto_landmark", vec![("landmark", "B")]),
                ("pick_up_object", vec![("object_of_interest", "1")]),
            ],
            variant == "no_som",
        ));
        let run = run(
            &bundle,
            &spec(&bundle, &out, variant, 2),
            &mut backend,
            &mut perception,
            vlm,
        )
        .await;
        assert_eq!(
            lines(&run.journal, "execute").len(),
            2,
            "{variant}: {:?}",
            run.result
        );
        insta::assert_snapshot!(
            format!("{variant}__stage1_step2"),
            read(&out, "steps/002/skill_selection.txt")
        );
        insta::assert_snapshot!(
            format!("{variant}__landmarks"),
            read(&out, "steps/001/parameter_landmark.txt")
        );
        insta::assert_snapshot!(
            format!("{variant}__segments"),
            read(&out, "steps/002/parameter_object_of_interest.txt")
        );
    }
}

#[tokio::test]
async fn prompts_per_generator() {
    let tmp = tempfile::tempdir().unwrap();
    let bundle = fixture_bundle(&tmp.path().join("bundle"), &[], &[]);
    let out = tmp.path().join("trace");
    let mut backend = ScriptedBackend::new();
    let mut perception = ScriptedPerception::new(grid_boxes(2));
    perception.by_query.insert(
        "buttons".into(),
        vec![
            (bx(300, 200, 315, 215), vec![], 0.9),
            (bx(300, 240, 315, 255), vec![], 0.9),
        ],
    );
    let vlm = ScriptedVlm::new(plan_with(
        vec![
            ("move_base", vec![("direction", "forward")]),
            (
                "push_object_on_ground",
                vec![("object", "2"), ("direction", "left")],
            ),
            ("open_door", vec![("door_side", "right")]),
            ("call_elevator", vec![("button", "A")]),
        ],
        false,
    ));
    let run = run(
        &bundle,
        &spec(&bundle, &out, "bumble", 4),
        &mut backend,
        &mut perception,
        vlm,
    )
    .await;
    assert_eq!(lines(&run.journal, "execute").len(), 4, "{:?}", run.result);
    insta::assert_snapshot!(
        "base_offsets",
        read(&out, "steps/001/parameter_direction.txt")
    );
    insta::assert_snapshot!(
        "push_directions",
        read(&out, "steps/002/parameter_direction.txt")
    );
    insta::assert_snapshot!(
        "fixed_marks",
        read(&out, "steps/003/parameter_door_side.txt")
    );
    insta::assert_snapshot!(
        "segments_buttons",
        read(&out, "steps/004/parameter_button.txt")
    );
    insta::assert_snapshot!("stage1_step4", read(&out, "steps/004/skill_selection.txt"));
}

#[test]
fn shipped_prompts_lint_clean() {
    let report = bumble_bundle::lint(&repo_root());
    let mine: Vec<_> = report
        .diagnostics
        .iter()
        .filter(|d| d.file.starts_with("prompts.d"))
        .collect();
    assert!(mine.is_empty(), "{}", report.human());
}
