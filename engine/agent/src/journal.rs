//! The trace folder (`--out DIR`, contracts.md "Trace folder"): `journal.jsonl`, one JSON object
//! per line, each with `type` and `t_ms`, flushed after every line so a crash leaves a readable
//! trace; prompts and images as files beside it (`steps/NNN/…`), named by relative path.
//!
//! [`compare_decisions`] is `bumble replay`'s check: two traces made the same decisions when
//! their `execute` lines agree in skill, parameters and success.

use serde_json::{Map, Value, json};
use std::fs::{self, File};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The journal format the `start` line names (`journal_format`). 2: a step that stopped because
/// perception returned no segment for a query says so in its `execute` line's
/// `details.perception_miss` (the query). Journals without the field were written before.
pub const JOURNAL_FORMAT: u32 = 2;

/// Writes one trial's trace folder.
#[derive(Debug)]
pub struct Journal {
    dir: PathBuf,
    file: File,
    started: Instant,
    lines: usize,
}

/// The trace folder could not be written.
#[derive(Debug, thiserror::Error)]
#[error("trace {path}: {source}")]
pub struct JournalError {
    /// The file.
    pub path: String,
    /// The I/O error.
    #[source]
    pub source: std::io::Error,
}

impl Journal {
    /// Creates `dir` (and parents) and a fresh `journal.jsonl` in it.
    pub fn create(dir: &Path) -> Result<Journal, JournalError> {
        let err = |p: &Path| {
            let p = p.display().to_string();
            move |source| JournalError { path: p, source }
        };
        fs::create_dir_all(dir).map_err(err(dir))?;
        let path = dir.join("journal.jsonl");
        let file = File::create(&path).map_err(err(&path))?;
        Ok(Journal {
            dir: dir.to_path_buf(),
            file,
            started: Instant::now(),
            lines: 0,
        })
    }

    /// The trace folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Milliseconds since the trial started.
    pub fn t_ms(&self) -> u64 {
        self.started.elapsed().as_millis() as u64
    }

    /// Lines written so far.
    pub fn lines(&self) -> usize {
        self.lines
    }

    /// Appends a line of `kind` with `fields` (a JSON object; `type` and `t_ms` are added
    /// first) and flushes it.
    pub fn line(&mut self, kind: &str, fields: Value) -> Result<(), JournalError> {
        let mut obj = Map::new();
        obj.insert("type".into(), Value::String(kind.into()));
        obj.insert("t_ms".into(), json!(self.t_ms()));
        if let Value::Object(f) = fields {
            obj.extend(f);
        }
        // Every registered secret (API keys) is redacted from every line: a key a server
        // echoed inside an answer or an error never reaches the trace.
        let mut text = bumble_core::secrets::redact(&Value::Object(obj).to_string()).into_owned();
        text.push('\n');
        let path = self.dir.join("journal.jsonl");
        self.file
            .write_all(text.as_bytes())
            .and_then(|()| self.file.flush())
            .map_err(|source| JournalError {
                path: path.display().to_string(),
                source,
            })?;
        self.lines += 1;
        Ok(())
    }

    /// Writes a file of the trace at `rel` (creating folders); returns `rel`. Text files
    /// (prompts) are written with every registered secret redacted.
    pub fn file(&self, rel: &str, bytes: &[u8]) -> Result<String, JournalError> {
        let redacted;
        let bytes = match std::str::from_utf8(bytes) {
            Ok(text) if bumble_core::secrets::any() => {
                redacted = bumble_core::secrets::redact(text).into_owned();
                redacted.as_bytes()
            }
            _ => bytes,
        };
        let path = self.dir.join(rel);
        if let Some(parent) = path.parent() {
            fs::create_dir_all(parent).map_err(|source| JournalError {
                path: parent.display().to_string(),
                source,
            })?;
        }
        fs::write(&path, bytes).map_err(|source| JournalError {
            path: path.display().to_string(),
            source,
        })?;
        Ok(rel.to_string())
    }
}

/// The folder of step `n` in the trace (`steps/007`).
pub fn step_dir(step: u32) -> String {
    format!("steps/{step:03}")
}

/// A name safe as a file-name part (parameter names come from YAML keys).
pub fn file_safe(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// One executed (or vetoed, or failed) call as `compare_decisions` sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct Decision {
    /// Step number.
    pub step: u64,
    /// Skill name (null when stage 1 failed).
    pub skill: Value,
    /// Parameters: name → candidate id.
    pub params: Value,
    /// Whether the call succeeded.
    pub success: Value,
}

/// The `execute` lines of a trace's journal; unparseable lines are skipped (a crashed trial
/// may end in a torn line).
pub fn decisions(trace_dir: &Path) -> Result<Vec<Decision>, String> {
    let path = trace_dir.join("journal.jsonl");
    let text =
        fs::read_to_string(&path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    Ok(text
        .lines()
        .filter_map(|l| serde_json::from_str::<Value>(l).ok())
        .filter(|v| v.get("type").and_then(Value::as_str) == Some("execute"))
        .map(|v| Decision {
            step: v.get("step").and_then(Value::as_u64).unwrap_or(0),
            skill: v.get("skill").cloned().unwrap_or(Value::Null),
            params: v.get("params").cloned().unwrap_or(Value::Null),
            success: v.get("success").cloned().unwrap_or(Value::Null),
        })
        .collect())
}

/// Whether two traces made identical decisions: the same `execute` lines in order, equal in
/// skill, parameters and success. The error names the first difference.
pub fn compare_decisions(a: &Path, b: &Path) -> Result<(), String> {
    let (da, db) = (decisions(a)?, decisions(b)?);
    for (i, (x, y)) in da.iter().zip(&db).enumerate() {
        if x != y {
            return Err(format!(
                "decision {} differs: {} made step {} skill {} params {} success {}; {} made step {} skill {} params {} success {}",
                i + 1,
                a.display(),
                x.step,
                x.skill,
                x.params,
                x.success,
                b.display(),
                y.step,
                y.skill,
                y.params,
                y.success
            ));
        }
    }
    if da.len() != db.len() {
        return Err(format!(
            "{} has {} executed calls, {} has {}",
            a.display(),
            da.len(),
            b.display(),
            db.len()
        ));
    }
    Ok(())
}

/// For a trace that did not finish (`bumble replay` of a killed trial): every decision of
/// `recorded` is made identically by `replayed`, which may have made more or stopped where
/// the recording does. Returns how many were compared.
pub fn compare_decisions_prefix(recorded: &Path, replayed: &Path) -> Result<usize, String> {
    let (da, db) = (decisions(recorded)?, decisions(replayed)?);
    for (i, (x, y)) in da.iter().zip(&db).enumerate() {
        if x != y {
            return Err(format!(
                "decision {} differs: {} made step {} skill {} params {}; {} made step {} skill {} params {}",
                i + 1,
                recorded.display(),
                x.step,
                x.skill,
                x.params,
                replayed.display(),
                y.step,
                y.skill,
                y.params
            ));
        }
    }
    if db.len() < da.len() {
        return Err(format!(
            "{} recorded {} executed calls, the replay made only {}",
            recorded.display(),
            da.len(),
            db.len()
        ));
    }
    Ok(da.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_are_flushed_and_compared() {
        let tmp = tempfile::tempdir().expect("tmp");
        let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
        for (dir, success) in [(&a, true), (&b, false)] {
            let mut j = Journal::create(dir).expect("journal");
            j.line("start", json!({"task": "t"})).expect("line");
            j.line(
                "execute",
                json!({"step": 1, "skill": "pick", "params": {"object": "2"}, "success": success}),
            )
            .expect("line");
            // Already on disk before the journal is dropped.
            let text = fs::read_to_string(dir.join("journal.jsonl")).expect("read");
            assert_eq!(text.lines().count(), 2);
            let first: Value =
                serde_json::from_str(text.lines().next().unwrap_or_default()).expect("json");
            assert_eq!(first["type"], "start");
            assert!(first["t_ms"].is_u64(), "{text}");
        }
        assert!(compare_decisions(&a, &a).is_ok());
        let e = compare_decisions(&a, &b).expect_err("differs");
        assert!(e.contains("decision 1 differs"), "{e}");
        assert_eq!(file_safe("a/b c"), "a_b_c");
    }
}
