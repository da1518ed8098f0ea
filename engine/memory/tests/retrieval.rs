//! Long-term memory ranking: similar entries first, filters hold, k respected, deterministic.

use bumble_bundle::model::MemoryEntry;
use bumble_memory::{LongTermMemory, Lookup};

fn entry(
    stage: &str,
    skill: Option<&str>,
    param: Option<&str>,
    instruction: &str,
    subtask: &str,
    lesson: &str,
) -> MemoryEntry {
    MemoryEntry {
        stage: stage.into(),
        skill: skill.map(Into::into),
        parameter: param.map(Into::into),
        instruction: instruction.into(),
        subtask: Some(subtask.into()),
        image: None,
        wrong: "3".into(),
        correct: "5".into(),
        lesson: lesson.into(),
    }
}

fn store() -> LongTermMemory {
    LongTermMemory::from_entries(vec![
        entry(
            "parameter",
            Some("pick_up_object"),
            Some("object"),
            "bring me a diet soda",
            "pick up the diet soda can",
            "the silver can is diet; the red one is regular",
        ),
        entry(
            "parameter",
            Some("pick_up_object"),
            Some("object"),
            "get an apple from the kitchen",
            "pick up the apple",
            "apples are in the bowl, not on the shelf",
        ),
        entry(
            "parameter",
            Some("push_object_on_ground"),
            Some("direction"),
            "clear the hallway",
            "push the box aside",
            "push towards the wall, not into the corridor",
        ),
        entry(
            "skill_selection",
            Some("goto_landmark"),
            None,
            "bring me a diet soda",
            "go to the kitchen",
            "open the door before going through it",
        ),
        entry(
            "parameter",
            Some("pick_up_object"),
            Some("object"),
            "fetch the remote",
            "pick up the remote",
            "the remote is black and small",
        ),
        entry(
            "parameter",
            Some("pick_up_object"),
            Some("object"),
            "bring me a diet soda",
            "pick up the diet soda can",
            "duplicate of the first, later in file order",
        ),
    ])
}

#[test]
fn the_more_similar_entry_ranks_first() {
    let m = store();
    let hits = m.retrieve(
        &Lookup {
            stage: "parameter",
            skill: Some("pick_up_object"),
            parameter: Some("object"),
            instruction: "bring me a diet coke",
            subtask: "pick up the diet can",
        },
        3,
    );
    assert_eq!(hits.len(), 3);
    assert!(
        hits[0].lesson.starts_with("the silver can"),
        "{:?}",
        hits[0].lesson
    );
    assert!(
        hits[1].lesson.starts_with("duplicate"),
        "equal text: file order breaks the tie"
    );
    let hits = m.retrieve(
        &Lookup {
            stage: "parameter",
            skill: Some("pick_up_object"),
            parameter: None,
            instruction: "I want an apple",
            subtask: "pick up the apple",
        },
        1,
    );
    assert_eq!(hits[0].lesson, "apples are in the bowl, not on the shelf");
}

#[test]
fn filters_hold() {
    let m = store();
    for h in m.retrieve(
        &Lookup {
            stage: "parameter",
            skill: Some("pick_up_object"),
            parameter: Some("object"),
            instruction: "clear the hallway box",
            subtask: "push",
        },
        10,
    ) {
        assert_eq!(h.skill.as_deref(), Some("pick_up_object"));
    }
    let s1 = m.retrieve(
        &Lookup {
            stage: "skill_selection",
            skill: None,
            parameter: None,
            instruction: "bring me a diet soda",
            subtask: "",
        },
        10,
    );
    assert_eq!(s1.len(), 1);
    assert_eq!(s1[0].stage, "skill_selection");
    assert!(
        m.retrieve(
            &Lookup {
                stage: "parameter",
                skill: Some("open_door"),
                parameter: None,
                instruction: "open the door",
                subtask: ""
            },
            5
        )
        .is_empty(),
        "no entry of that skill"
    );
    assert!(
        m.retrieve(
            &Lookup {
                stage: "lesson",
                skill: None,
                parameter: None,
                instruction: "x",
                subtask: ""
            },
            5
        )
        .is_empty(),
        "unknown stage"
    );
    let dir = m.retrieve(
        &Lookup {
            stage: "parameter",
            skill: None,
            parameter: Some("direction"),
            instruction: "anything",
            subtask: "",
        },
        5,
    );
    assert_eq!(dir.len(), 1);
    assert_eq!(dir[0].parameter.as_deref(), Some("direction"));
}

#[test]
fn k_is_respected_and_unmatched_entries_fill_in_file_order() {
    let m = store();
    assert!(
        m.retrieve(
            &Lookup {
                stage: "parameter",
                skill: None,
                parameter: None,
                instruction: "diet soda",
                subtask: ""
            },
            0
        )
        .is_empty()
    );
    assert_eq!(
        m.retrieve(
            &Lookup {
                stage: "parameter",
                skill: None,
                parameter: None,
                instruction: "diet soda",
                subtask: ""
            },
            2
        )
        .len(),
        2
    );
    // no shared word: the filtered entries still come, in file order
    let hits = m.retrieve_hits(
        &Lookup {
            stage: "parameter",
            skill: Some("pick_up_object"),
            parameter: None,
            instruction: "zzz",
            subtask: "qqq",
        },
        10,
    );
    assert_eq!(
        hits.iter().map(|h| h.index).collect::<Vec<_>>(),
        vec![0, 1, 4, 5]
    );
    assert!(hits.iter().all(|h| h.score == 0.0));
    // scored entries come before unscored ones
    let hits = m.retrieve_hits(
        &Lookup {
            stage: "parameter",
            skill: None,
            parameter: None,
            instruction: "remote",
            subtask: "",
        },
        5,
    );
    assert_eq!(hits[0].index, 4);
    assert!(hits[0].score > 0.0 && hits[1].score == 0.0);
}

#[test]
fn retrieval_is_deterministic_and_case_insensitive() {
    let a = store();
    let b = store();
    let q = |m: &LongTermMemory| {
        m.retrieve_hits(
            &Lookup {
                stage: "parameter",
                skill: None,
                parameter: None,
                instruction: "Bring me a DIET soda!",
                subtask: "pick up the can",
            },
            4,
        )
        .iter()
        .map(|h| (h.index, h.score))
        .collect::<Vec<_>>()
    };
    assert_eq!(q(&a), q(&b));
    assert_eq!(q(&a), q(&a));
    assert_eq!(q(&a)[0].0, 0);
    assert!(
        LongTermMemory::from_entries(Vec::new())
            .retrieve(
                &Lookup {
                    stage: "parameter",
                    skill: None,
                    parameter: None,
                    instruction: "x",
                    subtask: "y"
                },
                3
            )
            .is_empty()
    );
}
