//! `evals.d/<suite>.yaml`: an evaluation suite (`bumble eval --suite NAME`). A suite is rows of
//! tasks (the rows of the paper's Table I), the decision variants to compare (its columns),
//! the seeds, scene perturbations, a step budget and a per-trial timeout. [`check_suite`] is
//! the phase-2 check lint runs on every file of `evals.d/` and `bumble eval` runs on a suite
//! given as a file; [`Suite::seeds`] and the expansion in `bumble-eval` turn it into trials.

use crate::diag::{Diagnostic, Pos, Unique, codes};
use crate::model::Spanned;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};

fn default_variants() -> Vec<Spanned<String>> {
    vec![Spanned {
        value: "bumble".to_string(),
        referenced: serde_saphyr::Location::UNKNOWN,
        defined: serde_saphyr::Location::UNKNOWN,
    }]
}

fn default_infra() -> f64 {
    0.2
}

/// An evaluation suite (`evals.d/<name>.yaml`).
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Suite {
    /// What the suite measures, for reports.
    #[serde(default)]
    pub description: Option<String>,
    /// Default VLM spec (`--vlm` overrides; else the manifest's default).
    #[serde(default)]
    pub vlm: Option<String>,
    /// Decision variants to compare (names in `bumble.yaml` `variants:`); `--variants` overrides.
    #[serde(default = "default_variants")]
    #[schemars(with = "Vec<String>")]
    pub variants: Vec<Spanned<String>>,
    /// Seeds: `"1..10"` (inclusive) or a list of numbers; `--seeds` overrides.
    pub seeds: Seeds,
    /// Step budget of every trial (a row or the task may set its own).
    #[serde(default)]
    pub max_steps: Option<u32>,
    /// Wall-clock limit of one trial, seconds (the trial is stopped and counted as
    /// infrastructure failure).
    #[serde(default)]
    pub timeout_secs: Option<f64>,
    /// Scene perturbations of every row (a row's own override these).
    #[serde(default)]
    pub perturbations: Perturbations,
    /// `bumble eval` exits 3 when more than this fraction of trials failed for
    /// infrastructure reasons (VLM or robot errors, timeouts).
    #[serde(default = "default_infra")]
    pub max_infrastructure_fraction: f64,
    /// The rows of the table.
    pub rows: Vec<SuiteRow>,
}

/// Seeds of a suite: an inclusive range `"A..B"` or a list.
#[derive(Debug, Clone, Deserialize, JsonSchema, PartialEq)]
#[serde(untagged)]
pub enum Seeds {
    /// `"1..10"`.
    Range(String),
    /// `[1, 2, 5]`.
    List(Vec<u64>),
}

/// Which instruction variants of a task a row runs.
#[derive(Debug, Clone, Copy, Default, Deserialize, Serialize, JsonSchema, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum InstructionPolicy {
    /// One trial per seed; the instruction variant cycles with the seed (the paper's protocol).
    #[default]
    Cycle,
    /// Every instruction variant for every seed.
    All,
    /// Only the first instruction.
    First,
}

/// Distractor levels (the paper's clutter).
#[derive(
    Debug, Clone, Copy, Deserialize, Serialize, JsonSchema, PartialEq, Eq, PartialOrd, Ord,
)]
#[serde(rename_all = "snake_case")]
pub enum ClutterLevel {
    /// No distractors.
    None,
    /// 5–10 distractors.
    Few,
    /// 20–25 distractors.
    Many,
}

impl ClutterLevel {
    /// The name used on the command line and in tables.
    pub fn as_str(self) -> &'static str {
        match self {
            ClutterLevel::None => "none",
            ClutterLevel::Few => "few",
            ClutterLevel::Many => "many",
        }
    }
}

/// Scene perturbations applied on top of a task's scene.
#[derive(Debug, Clone, Default, Deserialize, Serialize, JsonSchema, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Perturbations {
    /// Distractor count override.
    #[serde(default)]
    pub clutter: Option<ClutterLevel>,
    /// Probability that an object's depth is invalid (NaN) in a frame, per object and frame (sensor fault).
    #[serde(default)]
    pub nan_depth_prob: Option<f64>,
    /// Probability of a lidar dropout per navigation (sensor fault).
    #[serde(default)]
    pub lidar_dropout_prob: Option<f64>,
    /// Place the scene's random obstacles and close its random doors (default true).
    #[serde(default)]
    pub random_obstacles: Option<bool>,
}

impl Perturbations {
    /// `self` with every field `over` sets replaced.
    pub fn overlaid(&self, over: &Perturbations) -> Perturbations {
        Perturbations {
            clutter: over.clutter.or(self.clutter),
            nan_depth_prob: over.nan_depth_prob.or(self.nan_depth_prob),
            lidar_dropout_prob: over.lidar_dropout_prob.or(self.lidar_dropout_prob),
            random_obstacles: over.random_obstacles.or(self.random_obstacles),
        }
    }
}

/// One row of the table: tasks that count together (e.g. the three marker colours of B1).
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SuiteRow {
    /// Short id (part of every trial id: letters, digits, `_`, `-`).
    #[schemars(with = "String")]
    pub id: Spanned<String>,
    /// The row's label in tables (default: the id).
    #[serde(default)]
    pub label: Option<String>,
    /// Task ids; seed k runs task `(k-1) mod len` so a row of three tasks spreads its seeds.
    #[schemars(with = "Vec<String>")]
    pub tasks: Vec<Spanned<String>>,
    /// Which instruction variants run.
    #[serde(default)]
    pub instructions: InstructionPolicy,
    /// Perturbations of this row (over the suite's).
    #[serde(default)]
    pub perturbations: Option<Perturbations>,
    /// Step budget of this row.
    #[serde(default)]
    pub max_steps: Option<u32>,
}

impl SuiteRow {
    /// The label in tables.
    pub fn label(&self) -> String {
        self.label.clone().unwrap_or_else(|| self.id.value.clone())
    }
}

/// Parses a seed range `"A..B"` (inclusive) or `"A..=B"`, or a single number.
pub fn parse_seed_range(text: &str) -> Result<Vec<u64>, String> {
    let t = text.trim();
    let bad =
        || format!("seeds `{t}`: write a range like `1..10` (inclusive) or a list like [1, 2, 3]");
    if let Some((a, b)) = t.split_once("..") {
        let b = b.strip_prefix('=').unwrap_or(b);
        let a: u64 = a.trim().parse().map_err(|_| bad())?;
        let b: u64 = b.trim().parse().map_err(|_| bad())?;
        if b < a {
            return Err(format!("seeds `{t}`: the range is empty ({b} < {a})"));
        }
        if b - a >= 100_000 {
            return Err(format!("seeds `{t}`: more than 100000 seeds"));
        }
        Ok((a..=b).collect())
    } else {
        t.parse::<u64>().map(|s| vec![s]).map_err(|_| bad())
    }
}

impl Suite {
    /// The seeds, in order, without duplicates.
    pub fn seeds(&self) -> Result<Vec<u64>, String> {
        let list = match &self.seeds {
            Seeds::Range(r) => parse_seed_range(r)?,
            Seeds::List(l) => l.clone(),
        };
        let mut seen = BTreeSet::new();
        let out: Vec<u64> = list.into_iter().filter(|s| seen.insert(*s)).collect();
        if out.is_empty() {
            return Err("the suite has no seeds".into());
        }
        Ok(out)
    }
}

/// What a suite may refer to: the bundle's tasks (id → number of instruction variants) and
/// variant names.
#[derive(Debug, Clone, Default)]
pub struct SuiteContext {
    /// Task id → how many instruction variants it has.
    pub tasks: BTreeMap<String, usize>,
    /// Variant names of the manifest.
    pub variants: BTreeSet<String>,
}

fn at<T>(s: &Spanned<T>) -> Pos {
    Pos {
        line: s.referenced.line(),
        column: s.referenced.column(),
    }
}

fn is_id(s: &str) -> bool {
    !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

fn check_prob(file: &str, what: &str, p: Option<f64>, diags: &mut Vec<Diagnostic>) {
    if let Some(p) = p
        && !(0.0..=1.0).contains(&p)
    {
        diags.push(
            Diagnostic::error(
                codes::SUITE_INVALID,
                file,
                Pos::FILE,
                format!("{what} = {p} is not a probability"),
            )
            .hint("use a number between 0 and 1"),
        );
    }
}

/// Checks a suite against what the bundle has: every task and variant exists, row ids are
/// unique identifiers, seeds parse, probabilities are probabilities.
pub fn check_suite(file: &str, suite: &Suite, ctx: &SuiteContext) -> Vec<Diagnostic> {
    let mut diags = Vec::new();
    if let Err(e) = suite.seeds() {
        diags.push(
            Diagnostic::error(codes::SUITE_INVALID, file, Pos::FILE, e)
                .hint("seeds: \"1..10\" or seeds: [1, 2, 3]"),
        );
    }
    if suite.rows.is_empty() {
        diags.push(
            Diagnostic::error(
                codes::SUITE_INVALID,
                file,
                Pos::FILE,
                "the suite has no rows",
            )
            .hint("add rows: [{ id: marker_b1, tasks: [b1_marker_sky] }]"),
        );
    }
    if suite.variants.is_empty() {
        diags.push(
            Diagnostic::error(
                codes::SUITE_INVALID,
                file,
                Pos::FILE,
                "the suite has no variants",
            )
            .hint("variants: [bumble, come, inner_monologue]"),
        );
    }
    for v in &suite.variants {
        if !ctx.variants.contains(&v.value) {
            let known: Vec<&str> = ctx.variants.iter().map(String::as_str).collect();
            diags.push(
                Diagnostic::error(
                    codes::SUITE_INVALID,
                    file,
                    at(v),
                    format!("unknown variant `{}`", v.value),
                )
                .hint(format!("variants in bumble.yaml: {}", known.join(", "))),
            );
        }
    }
    if !(0.0..=1.0).contains(&suite.max_infrastructure_fraction) {
        diags.push(Diagnostic::error(
            codes::SUITE_INVALID,
            file,
            Pos::FILE,
            format!(
                "max_infrastructure_fraction = {} is not a fraction between 0 and 1",
                suite.max_infrastructure_fraction
            ),
        ));
    }
    if let Some(t) = suite.timeout_secs
        && !(t > 0.0 && t.is_finite())
    {
        diags.push(Diagnostic::error(
            codes::SUITE_INVALID,
            file,
            Pos::FILE,
            format!("timeout_secs = {t} must be a positive number of seconds"),
        ));
    }
    let check_p = |p: &Perturbations, diags: &mut Vec<Diagnostic>| {
        check_prob(file, "nan_depth_prob", p.nan_depth_prob, diags);
        check_prob(file, "lidar_dropout_prob", p.lidar_dropout_prob, diags);
    };
    check_p(&suite.perturbations, &mut diags);
    let mut ids = Unique::new(
        codes::SUITE_INVALID,
        "row id",
        "row ids must be unique in a suite (each is part of its trials' folder names)",
    );
    for row in &suite.rows {
        if !is_id(&row.id.value) {
            diags.push(
                Diagnostic::error(
                    codes::SUITE_INVALID,
                    file,
                    at(&row.id),
                    format!("row id `{}` is not an identifier", row.id.value),
                )
                .hint("use letters, digits, `_` and `-` (it is part of every trial folder name)"),
            );
        }
        diags.extend(ids.see(&row.id.value, file, at(&row.id)));
        if row.tasks.is_empty() {
            diags.push(Diagnostic::error(
                codes::SUITE_INVALID,
                file,
                at(&row.id),
                format!("row `{}` has no tasks", row.id.value),
            ));
        }
        if row.max_steps == Some(0) {
            diags.push(Diagnostic::error(
                codes::SUITE_INVALID,
                file,
                at(&row.id),
                "max_steps must be at least 1",
            ));
        }
        if let Some(p) = &row.perturbations {
            check_p(p, &mut diags);
        }
        for t in &row.tasks {
            if !ctx.tasks.contains_key(&t.value) {
                let mut d = Diagnostic::error(
                    codes::SUITE_INVALID,
                    file,
                    at(t),
                    format!("unknown task `{}`", t.value),
                );
                d = d.hint(
                    match crate::diag::suggest(&t.value, ctx.tasks.keys().map(String::as_str)) {
                        Some(s) => format!("did you mean `{s}`? (`bumble tasks` lists them)"),
                        None => "`bumble tasks` lists the bundle's tasks".to_string(),
                    },
                );
                diags.push(d);
            }
        }
    }
    if suite.max_steps == Some(0) {
        diags.push(Diagnostic::error(
            codes::SUITE_INVALID,
            file,
            Pos::FILE,
            "max_steps must be at least 1",
        ));
    }
    diags
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_ranges() {
        assert_eq!(parse_seed_range("1..3"), Ok(vec![1, 2, 3]));
        assert_eq!(parse_seed_range("2..=2"), Ok(vec![2]));
        assert_eq!(parse_seed_range("7"), Ok(vec![7]));
        assert!(parse_seed_range("3..1").is_err());
        assert!(parse_seed_range("a..b").is_err());
    }

    #[test]
    fn unknown_task_and_variant_are_located() {
        let text = "seeds: 1..2\nvariants: [bumble, nope]\nrows:\n  - { id: r, tasks: [b1_marker_skyy] }\n";
        let s: Suite = serde_saphyr::from_str(text).expect("parse");
        let ctx = SuiteContext {
            tasks: [("b1_marker_sky".to_string(), 1)].into_iter().collect(),
            variants: ["bumble".to_string()].into_iter().collect(),
        };
        let d = check_suite("evals.d/x.yaml", &s, &ctx);
        assert_eq!(d.len(), 2, "{d:?}");
        assert!(d.iter().any(|d| d.message.contains("nope") && d.line == 2));
        assert!(d.iter().any(|d| {
            d.line == 4
                && d.hint
                    .as_deref()
                    .is_some_and(|h| h.contains("b1_marker_sky"))
        }));
    }
}
