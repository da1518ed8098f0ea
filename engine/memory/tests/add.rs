//! `bumble memory add`: a flagged mistake in a trace becomes a memory entry, with a given lesson
//! or one asked of a (scripted) VLM.

mod common;

use bumble_bundle::Bundle;
use bumble_bundle::model::{Manifest, MemoryEntry};
use bumble_core::VlmProvider;
use bumble_core::vlm::{Part, Query, VlmError, VlmRequest, VlmResponse};
use bumble_memory::add::{AddOptions, add_from_trace, add_from_trace_with, extract_lesson};
use bumble_memory::{LongTermMemory, Lookup, MemoryError};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::{Arc, Mutex};

fn bundle(root: &Path, lesson_template: bool) -> Bundle {
    let mut templates = BTreeMap::new();
    if lesson_template {
        templates.insert(
            "lesson.j2".to_string(),
            "Instruction: {{ instruction }}\nSubtask: {{ subtask }}\nStage: {{ stage }} ({{ skill }}{% if parameter %}, {{ parameter }}{% endif %})\nPredicted {{ wrong }}, correct {{ correct }}. Outcome: {{ outcome }}.\n{% include 'partials/ask.j2' %}".to_string(),
        );
        templates.insert(
            "partials/ask.j2".to_string(),
            "Answer {\"lesson\": \"...\"}".to_string(),
        );
    }
    Bundle {
        root: root.to_path_buf(),
        manifest: Manifest::default(),
        skills: Vec::new(),
        templates,
        buildings: BTreeMap::new(),
        suites: BTreeMap::new(),
        memory: Vec::new(),
        warnings: Vec::new(),
    }
}

/// A VLM that answers every request with a fixed text and records what it was asked.
struct Scripted {
    answer: String,
    seen: Mutex<Vec<VlmRequest>>,
}

#[async_trait::async_trait]
impl VlmProvider for Scripted {
    fn label(&self) -> String {
        "scripted".into()
    }
    async fn complete(&self, request: &VlmRequest) -> Result<VlmResponse, VlmError> {
        self.seen.lock().expect("lock").push(request.clone());
        Ok(VlmResponse {
            text: self.answer.clone(),
            json: None,
            model: "scripted".into(),
            usage: Default::default(),
            latency_ms: 1,
            retries: 0,
            meta: BTreeMap::new(),
            discarded: Vec::new(),
        })
    }
}

fn read_entry(p: &Path) -> MemoryEntry {
    serde_saphyr::from_str(&std::fs::read_to_string(p).expect("yaml"))
        .expect("loads back as MemoryEntry")
}

#[tokio::test]
async fn given_lesson_writes_a_parameter_entry_with_its_image() {
    let trace = tempfile::tempdir().expect("tmp");
    let root = tempfile::tempdir().expect("tmp");
    common::write_trace(trace.path(), false);
    let b = bundle(root.path(), false);
    // step 2 failed (vetoed) and chose a parameter: the default is that parameter
    let p = add_from_trace(
        &b,
        trace.path(),
        2,
        "5",
        Some("the diet soda is the silver can".into()),
        None,
    )
    .await
    .expect("added");
    assert_eq!(p, root.path().join("memory.d/0001-pick_up_object.yaml"));
    let e = read_entry(&p);
    assert_eq!(e.stage, "parameter");
    assert_eq!(e.skill.as_deref(), Some("pick_up_object"));
    assert_eq!(e.parameter.as_deref(), Some("object"));
    assert_eq!((e.wrong.as_str(), e.correct.as_str()), ("3", "5"));
    assert_eq!(e.subtask.as_deref(), Some("pick up the diet soda"));
    assert_eq!(e.instruction, "Bring me a diet soda from the kitchen");
    assert_eq!(e.lesson, "the diet soda is the silver can");
    assert_eq!(e.image.as_deref(), Some("0001-pick_up_object.png"));
    let png = std::fs::read(root.path().join("memory.d/0001-pick_up_object.png")).expect("png");
    assert_eq!(
        png,
        std::fs::read(trace.path().join("images/step2_object.png")).expect("orig"),
        "the annotated image"
    );

    // never overwrite: the same add makes 0002
    let p2 = add_from_trace(&b, trace.path(), 2, "5", Some("again".into()), None)
        .await
        .expect("added");
    assert_eq!(
        p2.file_name().and_then(|n| n.to_str()),
        Some("0002-pick_up_object.yaml")
    );
    assert_eq!(
        read_entry(&p).lesson,
        "the diet soda is the silver can",
        "first entry untouched"
    );

    // step 1 succeeded: the default is its skill selection
    let p3 = add_from_trace(
        &b,
        trace.path(),
        1,
        "pick_up_object",
        Some("look first".into()),
        None,
    )
    .await
    .expect("added");
    let e3 = read_entry(&p3);
    assert_eq!(
        (e3.stage.as_str(), e3.wrong.as_str(), e3.parameter.as_ref()),
        ("skill_selection", "goto_landmark", None)
    );
    assert_eq!(
        p3.file_name().and_then(|n| n.to_str()),
        Some("0003-goto_landmark.yaml")
    );
    let png3 = std::fs::read(root.path().join("memory.d/0003-goto_landmark.png")).expect("png");
    assert_eq!(
        png3,
        std::fs::read(trace.path().join("images/step1_som.png")).expect("orig"),
        "the stage-1 prompt image"
    );

    // the written entries feed retrieval
    let entries: Vec<MemoryEntry> = [&p, &p2, &p3].iter().map(|p| read_entry(p)).collect();
    let m = LongTermMemory::from_entries(entries);
    let hits = m.retrieve(
        &Lookup {
            stage: "parameter",
            skill: Some("pick_up_object"),
            parameter: Some("object"),
            instruction: "bring me a diet soda",
            subtask: "pick up the silver can",
        },
        1,
    );
    assert_eq!(hits[0].lesson, "the diet soda is the silver can");
}

#[tokio::test]
async fn lesson_is_asked_of_the_vlm_with_the_lesson_template() {
    let trace = tempfile::tempdir().expect("tmp");
    let root = tempfile::tempdir().expect("tmp");
    common::write_trace(trace.path(), true);
    let b = bundle(root.path(), true);
    let vlm = Arc::new(Scripted {
        answer: "```json\n{\"lesson\": \"Diet sodas are silver cans.\"}\n```".into(),
        seen: Mutex::new(Vec::new()),
    });
    let p = add_from_trace(
        &b,
        trace.path(),
        2,
        "5",
        None,
        Some(vlm.clone() as Arc<dyn VlmProvider>),
    )
    .await
    .expect("added");
    assert_eq!(read_entry(&p).lesson, "Diet sodas are silver cans.");
    let seen = vlm.seen.lock().expect("lock");
    assert_eq!(seen.len(), 1);
    let req = &seen[0];
    assert_eq!(req.query, Query::Lesson);
    assert_eq!(req.schema["required"][0], "lesson");
    let Part::Text { text } = &req.messages[0].parts[0] else {
        panic!("text first")
    };
    assert!(
        text.contains("Instruction: Bring me a diet soda from the kitchen"),
        "{text}"
    );
    assert!(
        text.contains("Stage: parameter (pick_up_object, object)"),
        "{text}"
    );
    assert!(
        text.contains(
            "Predicted 3, correct 5. Outcome: vetoed by a guard: object 3 is tagged fragile."
        ),
        "{text}"
    );
    assert!(
        text.contains("Answer {\"lesson\""),
        "includes resolve: {text}"
    );
    assert!(
        matches!(&req.messages[0].parts[1], Part::Image(i) if i.width_px == 320),
        "the step image is attached"
    );
}

#[tokio::test]
async fn stage_and_parameter_select_and_bad_requests_fail_clearly() {
    let trace = tempfile::tempdir().expect("tmp");
    let root = tempfile::tempdir().expect("tmp");
    common::write_trace(trace.path(), false);
    let b = bundle(root.path(), false);
    let opts = |stage: Option<&str>, parameter: Option<&str>| AddOptions {
        step: 2,
        correct: "5".into(),
        lesson: Some("x".into()),
        stage: stage.map(Into::into),
        parameter: parameter.map(Into::into),
    };
    let p = add_from_trace_with(&b, trace.path(), &opts(Some("skill_selection"), None), None)
        .await
        .expect("added");
    assert_eq!(read_entry(&p).wrong, "pick_up_object");
    let header = std::fs::read_to_string(&p).expect("entry");
    assert!(
        header.starts_with("# bumble long-term memory entry (bumble memory add, from ")
            && header
                .lines()
                .next()
                .is_some_and(|l| l.ends_with(" step 2)")),
        "{header}"
    );
    // the answer the step already gave is no correction
    let e = add_from_trace(&b, trace.path(), 2, "3", Some("x".into()), None)
        .await
        .expect_err("same answer");
    assert!(
        matches!(e, MemoryError::Usage(_)) && e.to_string().contains("already chose"),
        "{e}"
    );
    let e = add_from_trace_with(
        &b,
        trace.path(),
        &AddOptions {
            correct: "pick_up_object".into(),
            ..opts(Some("skill_selection"), None)
        },
        None,
    )
    .await
    .expect_err("same skill");
    assert!(
        e.to_string().contains("the skill step 2 already chose"),
        "{e}"
    );
    let e = add_from_trace_with(&b, trace.path(), &opts(None, Some("direction")), None)
        .await
        .expect_err("no such parameter");
    assert!(
        e.to_string()
            .contains("chose no parameter `direction` (it chose: object)"),
        "{e}"
    );
    let e = add_from_trace_with(&b, trace.path(), &opts(Some("lesson"), None), None)
        .await
        .expect_err("bad stage");
    assert!(matches!(e, MemoryError::Usage(_)), "{e}");
    let e = add_from_trace(&b, trace.path(), 9, "5", Some("x".into()), None)
        .await
        .expect_err("no step 9");
    assert!(e.to_string().contains("no step 9 (steps: 1..=2)"), "{e}");
    let e = add_from_trace(&b, trace.path(), 2, "5", None, None)
        .await
        .expect_err("no lesson, no vlm");
    assert!(e.to_string().contains("--lesson"), "{e}");
    let vlm: Arc<dyn VlmProvider> = Arc::new(Scripted {
        answer: "{\"lesson\": \"x\"}".into(),
        seen: Mutex::new(Vec::new()),
    });
    let e = add_from_trace(&b, trace.path(), 2, "5", None, Some(vlm))
        .await
        .expect_err("no template");
    assert!(e.to_string().contains("lesson.j2"), "{e}");
    let b2 = bundle(root.path(), true);
    let vague: Arc<dyn VlmProvider> = Arc::new(Scripted {
        answer: "I think the robot should be careful".into(),
        seen: Mutex::new(Vec::new()),
    });
    let e = add_from_trace(&b2, trace.path(), 2, "5", None, Some(vague))
        .await
        .expect_err("no lesson in the answer");
    assert!(e.to_string().contains("without a `lesson`"), "{e}");
    let e = add_from_trace(
        &b,
        &trace.path().join("missing"),
        2,
        "5",
        Some("x".into()),
        None,
    )
    .await
    .expect_err("no trace");
    assert!(e.to_string().contains("journal.jsonl"), "{e}");
}

#[test]
fn lessons_are_found_in_answers() {
    assert_eq!(
        extract_lesson(None, "{\"lesson\": \"a\"}").as_deref(),
        Some("a")
    );
    assert_eq!(
        extract_lesson(None, "Sure! {\"lesson\": \"b {c}\"} done").as_deref(),
        Some("b {c}")
    );
    assert_eq!(
        extract_lesson(Some(&serde_json::json!({"lesson": " d "})), "").as_deref(),
        Some("d")
    );
    assert_eq!(extract_lesson(None, "{\"lesson\": \"\"}"), None);
    assert_eq!(extract_lesson(None, "no json"), None);
}
