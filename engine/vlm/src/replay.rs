//! `replay:TRACE_DIR`: answers recorded in a trace's `journal.jsonl`, in call order, for
//! deterministic re-runs. Each request's structured query is checked against the recorded
//! one so that a re-run that diverges says where.

use async_trait::async_trait;
use bumble_core::vlm::{Query, VlmError, VlmProvider, VlmRequest, VlmResponse};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Replays the `"type": "vlm"` lines of a trace journal.
#[derive(Debug)]
pub struct ReplayProvider {
    journal: PathBuf,
    recorded: Vec<(Query, VlmResponse)>,
    skipped_lines: usize,
    next: Mutex<usize>,
}

#[derive(Deserialize)]
struct VlmLine {
    query: Query,
    response: VlmResponse,
}

impl ReplayProvider {
    /// Reads `TRACE_DIR/journal.jsonl`. Lines that are not JSON objects, and `vlm` lines that
    /// do not hold a query and a response, are skipped and counted.
    pub fn open(trace_dir: &Path) -> Result<Self, VlmError> {
        let journal = trace_dir.join("journal.jsonl");
        let text = std::fs::read_to_string(&journal).map_err(|e| {
            VlmError::Config(format!("replay: cannot read {}: {e}", journal.display()))
        })?;
        Ok(Self::from_journal_text(journal, &text))
    }

    /// Builds a replay from journal text (`journal` names it in messages).
    pub fn from_journal_text(journal: PathBuf, text: &str) -> Self {
        let mut recorded = Vec::new();
        let mut skipped_lines = 0;
        for line in text.lines().filter(|l| !l.trim().is_empty()) {
            let Ok(value) = serde_json::from_str::<serde_json::Value>(line) else {
                skipped_lines += 1;
                continue;
            };
            if value.get("type").and_then(|t| t.as_str()) != Some("vlm") {
                if !value.is_object() {
                    skipped_lines += 1;
                }
                continue;
            }
            match serde_json::from_value::<VlmLine>(value) {
                Ok(l) => recorded.push((l.query, l.response)),
                Err(_) => skipped_lines += 1,
            }
        }
        if skipped_lines > 0 {
            tracing::warn!(journal = %journal.display(), skipped_lines, "replay skipped unreadable journal lines");
        }
        Self {
            journal,
            recorded,
            skipped_lines,
            next: Mutex::new(0),
        }
    }

    /// How many recorded answers the trace holds.
    pub fn len(&self) -> usize {
        self.recorded.len()
    }

    /// True when the trace holds no answers.
    pub fn is_empty(&self) -> bool {
        self.recorded.is_empty()
    }

    /// How many journal lines could not be read.
    pub fn skipped_lines(&self) -> usize {
        self.skipped_lines
    }
}

impl ReplayProvider {
    /// Replays the recorded answers, then asks `live` (resuming a killed trial: the simulator
    /// re-executes what was journaled, then the VLM decides again).
    pub fn then_ask(self, live: std::sync::Arc<dyn VlmProvider>) -> ResumeProvider {
        ResumeProvider { replay: self, live }
    }

    fn has_next(&self) -> bool {
        self.next
            .lock()
            .map(|n| *n < self.recorded.len())
            .unwrap_or(false)
    }
}

/// Recorded answers first, then a live provider ([`ReplayProvider::then_ask`]). Its label and
/// privilege are the live provider's.
pub struct ResumeProvider {
    replay: ReplayProvider,
    live: std::sync::Arc<dyn VlmProvider>,
}

impl std::fmt::Debug for ResumeProvider {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ResumeProvider")
            .field("recorded", &self.replay.len())
            .field("live", &self.live.label())
            .finish()
    }
}

#[async_trait]
impl VlmProvider for ResumeProvider {
    fn label(&self) -> String {
        self.live.label()
    }

    fn privileged(&self) -> bool {
        self.live.privileged()
    }

    async fn complete(&self, request: &VlmRequest) -> Result<VlmResponse, VlmError> {
        if self.replay.has_next() {
            let mut r = self.replay.complete(request).await?;
            r.meta.insert("resumed".into(), "replayed".into());
            return Ok(r);
        }
        self.live.complete(request).await
    }
}

/// `kind/skill/parameter/step`, the identity a replayed query must keep.
fn describe(q: &Query) -> String {
    match q {
        Query::SkillSelection { step, .. } => format!("skill selection at step {step}"),
        Query::Parameter {
            skill,
            parameter,
            step,
            ..
        } => {
            format!("parameter `{parameter}` of skill `{skill}` at step {step}")
        }
        Query::Lesson => "a lesson".into(),
        Query::Other => "an untyped query".into(),
    }
}

fn same_question(a: &Query, b: &Query) -> bool {
    match (a, b) {
        (Query::SkillSelection { step: s1, .. }, Query::SkillSelection { step: s2, .. }) => {
            s1 == s2
        }
        (
            Query::Parameter {
                skill: k1,
                parameter: p1,
                step: s1,
                ..
            },
            Query::Parameter {
                skill: k2,
                parameter: p2,
                step: s2,
                ..
            },
        ) => k1 == k2 && p1 == p2 && s1 == s2,
        (Query::Lesson, Query::Lesson) | (Query::Other, Query::Other) => true,
        _ => false,
    }
}

#[async_trait]
impl VlmProvider for ReplayProvider {
    fn label(&self) -> String {
        format!(
            "replay:{}",
            self.journal.parent().unwrap_or(&self.journal).display()
        )
    }

    async fn complete(&self, request: &VlmRequest) -> Result<VlmResponse, VlmError> {
        let mut next = self
            .next
            .lock()
            .map_err(|_| VlmError::Replay("replay state poisoned".into()))?;
        let call = *next + 1;
        let Some((query, response)) = self.recorded.get(*next) else {
            return Err(VlmError::Replay(format!(
                "trace has {} recorded answers; call {call} ({}) has none (journal {})",
                self.recorded.len(),
                describe(&request.query),
                self.journal.display()
            )));
        };
        if !same_question(query, &request.query) {
            return Err(VlmError::Replay(format!(
                "the run diverged from the trace at call {call}: the trace recorded {}, this run \
                 asks {} (journal {})",
                describe(query),
                describe(&request.query),
                self.journal.display()
            )));
        }
        *next += 1;
        let mut response = response.clone();
        response.meta.insert("replayed".into(), "true".into());
        if self.skipped_lines > 0 {
            response.meta.insert(
                "replay_skipped_lines".into(),
                self.skipped_lines.to_string(),
            );
        }
        Ok(response)
    }
}
