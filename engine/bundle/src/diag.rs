//! Diagnostics: what the loader and the linter report, rendered like rustc (`error[E002]: …`,
//! `--> file:line:col`, the source line with a caret, a hint) or as JSON.
//!
//! Every problem the bundle loader finds becomes one [`Diagnostic`]; the loader never stops at
//! the first, so a user fixes a whole bundle in one pass.

use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// How bad a diagnostic is: errors fail `bumble lint`, warnings do not.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    /// The bundle cannot be run as it is.
    Error,
    /// Probably a mistake, but the bundle still runs.
    Warning,
}

/// One problem found in a bundle, with where it is and how to fix it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Diagnostic {
    /// Error or warning.
    pub severity: Severity,
    /// A stable code such as `E002`; the table is in [`codes`].
    pub code: &'static str,
    /// The file, relative to the bundle root, with `/` separators.
    pub file: String,
    /// 1-based line; 0 when the problem concerns the whole file.
    pub line: u64,
    /// 1-based column; 0 when the problem concerns the whole file.
    pub column: u64,
    /// What is wrong.
    pub message: String,
    /// How to fix it.
    pub hint: Option<String>,
}

impl Diagnostic {
    /// An error at a location.
    pub fn error(
        code: &'static str,
        file: impl Into<String>,
        at: Pos,
        message: impl Into<String>,
    ) -> Self {
        Self {
            severity: Severity::Error,
            code,
            file: file.into(),
            line: at.line,
            column: at.column,
            message: message.into(),
            hint: None,
        }
    }

    /// A warning at a location.
    pub fn warning(
        code: &'static str,
        file: impl Into<String>,
        at: Pos,
        message: impl Into<String>,
    ) -> Self {
        Self {
            severity: Severity::Warning,
            ..Self::error(code, file, at, message)
        }
    }

    /// Attach a hint that says how to fix the problem.
    #[must_use]
    pub fn hint(mut self, hint: impl Into<String>) -> Self {
        self.hint = Some(hint.into());
        self
    }
}

/// A 1-based line and column in a file (0:0 means "the whole file").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, PartialOrd, Ord)]
pub struct Pos {
    /// 1-based line.
    pub line: u64,
    /// 1-based column.
    pub column: u64,
}

impl Pos {
    /// The whole file, no particular place.
    pub const FILE: Pos = Pos { line: 0, column: 0 };

    /// A position from 1-based line and column.
    pub fn new(line: u64, column: u64) -> Self {
        Self { line, column }
    }
}

impl From<serde_saphyr::Location> for Pos {
    fn from(loc: serde_saphyr::Location) -> Self {
        Pos {
            line: loc.line(),
            column: loc.column(),
        }
    }
}

/// The table of diagnostic codes (one place, so docs and tests agree).
pub mod codes {
    /// YAML syntax error.
    pub const YAML_SYNTAX: &str = "E001";
    /// A key the schema does not know.
    pub const UNKNOWN_KEY: &str = "E002";
    /// A value of the wrong type or an invalid value.
    pub const WRONG_TYPE: &str = "E003";
    /// A required field is missing.
    pub const MISSING_FIELD: &str = "E004";
    /// The file is empty.
    pub const EMPTY_FILE: &str = "E005";
    /// The file cannot be read as text (I/O error, directory, too large, not UTF-8).
    pub const UNREADABLE: &str = "E006";
    /// Two skills with one name.
    pub const DUPLICATE_SKILL: &str = "E010";
    /// Two landmarks with one id in a building.
    pub const DUPLICATE_LANDMARK: &str = "E011";
    /// Two buildings with one name.
    pub const DUPLICATE_BUILDING: &str = "E012";
    /// Two tasks with one id.
    pub const DUPLICATE_TASK: &str = "E013";
    /// Two of something else with one id (floors, objects, doors, elevators, scenes).
    pub const DUPLICATE_ID: &str = "E014";
    /// A parameter names a generator that does not exist.
    pub const UNKNOWN_GENERATOR: &str = "E020";
    /// An executor names a primitive that does not exist.
    pub const UNKNOWN_PRIMITIVE: &str = "E021";
    /// A prompt template that is not in `prompts.d/`.
    pub const UNKNOWN_TEMPLATE: &str = "E022";
    /// An executor argument template names a parameter the skill does not declare.
    pub const UNKNOWN_PARAMETER: &str = "E023";
    /// `of:` names a parameter that is missing or declared later.
    pub const BAD_OF_REFERENCE: &str = "E024";
    /// A generator option is missing, unknown or out of range.
    pub const GENERATOR_OPTION: &str = "E025";
    /// A primitive argument is missing or unknown.
    pub const PRIMITIVE_ARGUMENT: &str = "E026";
    /// A guard is invalid.
    pub const BAD_GUARD: &str = "E027";
    /// A template does not compile.
    pub const TEMPLATE_SYNTAX: &str = "E030";
    /// A template uses a variable the engine does not provide to that stage.
    pub const UNDECLARED_VARIABLE: &str = "E031";
    /// The occupancy map YAML is invalid.
    pub const MAP_INVALID: &str = "E040";
    /// The occupancy map image is missing or unreadable.
    pub const MAP_IMAGE: &str = "E041";
    /// A landmark pose lies outside its floor's map.
    pub const LANDMARK_OUTSIDE: &str = "E042";
    /// A landmark pose lies in an occupied cell.
    pub const LANDMARK_OCCUPIED: &str = "E043";
    /// A landmark image is missing or not an image.
    pub const LANDMARK_IMAGE: &str = "E044";
    /// A landmark names a floor the building does not have.
    pub const UNKNOWN_FLOOR: &str = "E045";
    /// An edge names an unknown landmark.
    pub const EDGE_UNKNOWN_LANDMARK: &str = "E050";
    /// A floor cannot be reached from the others.
    pub const FLOOR_UNREACHABLE: &str = "E051";
    /// An elevator does not serve the floors its edges claim.
    pub const ELEVATOR_FLOORS: &str = "E052";
    /// An edge is malformed (walking edge across floors, elevator edge on one floor, unknown elevator).
    pub const BAD_EDGE: &str = "E053";
    /// A task names an unknown category, object, landmark or scene.
    pub const TASK_REFERENCE: &str = "E060";
    /// A scene entry is invalid (object off the map, unknown elevator, …).
    pub const SCENE_INVALID: &str = "E061";
    /// A long-term memory entry is invalid.
    pub const MEMORY_INVALID: &str = "E062";
    /// A path escapes the bundle.
    pub const PATH_ESCAPES: &str = "E070";
    /// The manifest names something that does not exist.
    pub const MANIFEST_REFERENCE: &str = "E080";
    /// A template in `prompts.d/` that nothing uses.
    pub const UNUSED_TEMPLATE: &str = "W001";
    /// A landmark without edges.
    pub const LANDMARK_WITHOUT_EDGES: &str = "W002";
    /// A skill no task could use.
    pub const SKILL_UNUSABLE: &str = "W003";
    /// A file in a config folder that bumble does not read.
    pub const IGNORED_FILE: &str = "W004";
}

/// Source texts of the files read, for snippets in human output.
pub type Sources = BTreeMap<String, String>;

/// Sorts diagnostics by file, line, column, code (deterministic output).
pub fn sort(diags: &mut [Diagnostic]) {
    diags.sort_by(|a, b| {
        (&a.file, a.line, a.column, a.code, &a.message)
            .cmp(&(&b.file, b.line, b.column, b.code, &b.message))
    });
}

/// Renders diagnostics like rustc, with a source snippet where the line is known, and a summary.
pub fn render_human(diags: &[Diagnostic], sources: &Sources) -> String {
    let mut out = String::new();
    for d in diags {
        let sev = match d.severity {
            Severity::Error => "error",
            Severity::Warning => "warning",
        };
        let _ = writeln!(out, "{sev}[{}]: {}", d.code, d.message);
        if d.line == 0 {
            let _ = writeln!(out, "  --> {}", d.file);
        } else {
            let _ = writeln!(out, "  --> {}:{}:{}", d.file, d.line, d.column);
            if let Some(text) = sources
                .get(&d.file)
                .and_then(|s| s.lines().nth((d.line - 1) as usize))
            {
                let num = d.line.to_string();
                let pad = " ".repeat(num.len());
                let shown: String = text.chars().take(160).collect();
                let caret_at = (d.column.max(1) - 1) as usize;
                let lead: String = shown
                    .chars()
                    .take(caret_at)
                    .map(|c| if c == '\t' { '\t' } else { ' ' })
                    .collect();
                let _ = writeln!(out, " {pad} |");
                let _ = writeln!(out, " {num} | {shown}");
                let _ = writeln!(out, " {pad} | {lead}^");
            }
        }
        if let Some(h) = &d.hint {
            let _ = writeln!(out, "   = hint: {h}");
        }
        out.push('\n');
    }
    let errors = diags
        .iter()
        .filter(|d| d.severity == Severity::Error)
        .count();
    let warnings = diags.len() - errors;
    let _ = writeln!(out, "{errors} error(s), {warnings} warning(s)");
    out
}

/// Renders diagnostics as a JSON array of objects (severity, code, file, line, column, message, hint).
pub fn render_json(diags: &[Diagnostic]) -> String {
    serde_json::to_string_pretty(diags).unwrap_or_else(|e| {
        format!(
            "[{{\"severity\":\"error\",\"code\":\"E999\",\"message\":{:?}}}]",
            e.to_string()
        )
    })
}
