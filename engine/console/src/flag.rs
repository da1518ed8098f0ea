//! `POST /api/flag`: a step's decision flagged as a mistake becomes the long-term-memory entry
//! `bumble memory add` writes (`bumble_memory::add`, the same code): the right option, and a
//! lesson typed on the page or, when none is typed, written by the VLM with
//! `prompts.d/lesson.j2`. That call is billed like any other: its tokens and cost are counted in
//! the console's own ledger and returned with the entry.

use bumble_bundle::Bundle;
use bumble_core::VlmProvider;
use bumble_memory::add::{AddOptions, add_from_trace_with};
use bumble_vlm::Ledger;
use serde::Deserialize;
use serde_json::{Value, json};
use std::path::Path;
use std::sync::Arc;

/// The request body.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlagRequest {
    /// The step of the mistake.
    pub step: u32,
    /// The parameter whose choice was wrong; null: the skill selection.
    #[serde(default)]
    pub parameter: Option<String>,
    /// The right answer: a skill name or one of the candidates the step offered.
    pub correct: String,
    /// The lesson; null or empty: the VLM writes it.
    #[serde(default)]
    pub lesson: Option<String>,
}

/// Who writes lessons nobody typed, and the ledger their calls are counted in.
#[derive(Clone)]
pub struct LessonWriter {
    /// The VLM.
    pub vlm: Arc<dyn VlmProvider>,
    /// Its calls' usage and cost.
    pub ledger: Arc<Ledger>,
}

impl std::fmt::Debug for LessonWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LessonWriter")
            .field("vlm", &self.vlm.label())
            .finish()
    }
}

/// Writes the entry; `Err((status, message))` for a request that cannot be honoured.
pub async fn flag(
    bundle: &Bundle,
    trace_dir: &Path,
    req: FlagRequest,
    writer: Option<&LessonWriter>,
) -> Result<Value, (u16, String)> {
    let lesson = req
        .lesson
        .as_deref()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .map(str::to_string);
    let vlm: Option<Arc<dyn VlmProvider>> = match (&lesson, writer) {
        (Some(_), _) => None,
        (None, Some(w)) if w.vlm.privileged() => {
            return Err((
                400,
                format!(
                    "{} reads simulator ground truth and cannot write a lesson: type the lesson",
                    w.vlm.label()
                ),
            ));
        }
        (None, Some(w)) => Some(Arc::new(bumble_vlm::Metered {
            inner: Arc::clone(&w.vlm),
            ledger: Arc::clone(&w.ledger),
        })),
        (None, None) => {
            return Err((
                400,
                "type the lesson: no VLM is set up to write one (`bumble view … --vlm SPEC` gives one)".into(),
            ));
        }
    };
    let before = writer.map(|w| w.ledger.summary());
    let opts = AddOptions {
        step: req.step,
        correct: req.correct.trim().to_string(),
        lesson,
        stage: req
            .parameter
            .is_none()
            .then(|| "skill_selection".to_string()),
        parameter: req.parameter.clone(),
    };
    let path = add_from_trace_with(bundle, trace_dir, &opts, vlm)
        .await
        .map_err(|e| {
            let status = match e {
                bumble_memory::MemoryError::Vlm(_) => 502,
                bumble_memory::MemoryError::Io { .. } | bumble_memory::MemoryError::Yaml(_) => 500,
                _ => 400,
            };
            (status, e.to_string())
        })?;
    let entry: Option<bumble_bundle::model::MemoryEntry> = std::fs::read_to_string(&path)
        .ok()
        .and_then(|t| serde_saphyr::from_str(&t).ok());
    let after = writer.map(|w| w.ledger.summary());
    let cost = match (before, after) {
        (Some(b), Some(a)) if a.total_calls > b.total_calls => Some(json!({
            "calls": a.total_calls - b.total_calls,
            "cost_usd": a.priced_cost_usd - b.priced_cost_usd,
            "unpriced": a.unpriced,
            "console_total_cost_usd": a.priced_cost_usd,
        })),
        _ => None,
    };
    Ok(json!({
        "entry": path.display().to_string(),
        "image": entry.as_ref().and_then(|e| e.image.clone()),
        "lesson": entry.as_ref().map(|e| e.lesson.clone()),
        "stage": entry.as_ref().map(|e| e.stage.clone()),
        "wrong": entry.as_ref().map(|e| e.wrong.clone()),
        "correct": entry.as_ref().map(|e| e.correct.clone()),
        "lesson_call": cost,
    }))
}
