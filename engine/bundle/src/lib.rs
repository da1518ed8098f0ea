//! The bundle: typed config (skills, prompts, buildings, scenes, tasks, memory, manifest), the
//! two-phase loader that reports every problem with file:line:col, and the linter.
//!
//! Phase 1 ([`load`]) parses every file and collects all parse errors; phase 2 ([`check`])
//! checks references across files. A [`Bundle`] that loaded without errors is valid: the
//! engine never re-checks it.

pub mod backends;
pub mod check;
pub mod diag;
pub mod edit;
pub mod fsio;
pub mod imghash;
pub mod layout;
pub mod load;
pub mod model;
pub mod reference;
pub mod registry;
pub mod ros2;
pub mod schema;
mod space;
pub mod spec;
pub mod suite;
pub mod tmpl;
mod unfinished;
pub mod vlm_spec;
pub mod yaml;

pub use diag::{Diagnostic, Severity, Sources};
pub use load::FromFile;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What linting a bundle found.
#[derive(Debug, Clone, Default)]
pub struct LintReport {
    /// Every problem, sorted by file, line, column.
    pub diagnostics: Vec<Diagnostic>,
    /// The texts of the files read (for snippets).
    pub sources: Sources,
}

impl LintReport {
    /// Whether any error (not just warnings) was found.
    pub fn has_errors(&self) -> bool {
        self.diagnostics
            .iter()
            .any(|d| d.severity == Severity::Error)
    }

    /// Human (rustc-like) rendering.
    pub fn human(&self) -> String {
        diag::render_human(&self.diagnostics, &self.sources)
    }

    /// JSON rendering.
    pub fn json(&self) -> String {
        diag::render_json(&self.diagnostics)
    }
}

/// One building with its scenes and tasks, validated.
#[derive(Debug, Clone)]
pub struct BuildingBundle {
    /// The building folder, absolute.
    pub dir: PathBuf,
    /// The building config.
    pub config: model::Building,
    /// Scenes by name.
    pub scenes: BTreeMap<String, model::Scene>,
    /// Tasks in file order.
    pub tasks: Vec<model::Task>,
}

/// A name that names nothing of its kind in the bundle (`bumble run --building b9`).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "unknown {kind} `{name}`{}; known: {}",
    suggestion.as_deref().map(|s| format!(" (did you mean `{s}`?)")).unwrap_or_default(),
    if known.is_empty() { "none".to_string() } else { known.join(", ") }
)]
pub struct UnknownName {
    /// What was looked up (`building`).
    pub kind: &'static str,
    /// The name asked for.
    pub name: String,
    /// The names there are, sorted.
    pub known: Vec<String>,
    /// The closest known name, when one is close (edit distance ≤ 2).
    pub suggestion: Option<String>,
}

impl UnknownName {
    /// The error for `name`, with the known names and the closest one.
    pub fn new<'a>(
        kind: &'static str,
        name: &str,
        known: impl IntoIterator<Item = &'a str>,
    ) -> Self {
        let known: Vec<&str> = known.into_iter().collect();
        UnknownName {
            kind,
            name: name.to_string(),
            suggestion: diag::suggest(name, known.iter().copied()).map(str::to_string),
            known: known.into_iter().map(str::to_string).collect(),
        }
    }
}

/// A loaded, validated bundle.
#[derive(Debug, Clone)]
pub struct Bundle {
    /// The bundle root (canonical).
    pub root: PathBuf,
    /// `bumble.yaml` (defaults when absent).
    pub manifest: model::Manifest,
    /// Skills in file-name order, typed (phase 2's [`spec::SkillSpec`]).
    pub skills: Vec<spec::SkillSpec>,
    /// Templates: name relative to `prompts.d/` → source.
    pub templates: BTreeMap<String, String>,
    /// Buildings by name.
    pub buildings: BTreeMap<String, BuildingBundle>,
    /// Long-term memory entries with the folder they live in (for images).
    pub memory: Vec<(PathBuf, model::MemoryEntry)>,
    /// Evaluation suites of `evals.d/` by file stem.
    pub suites: BTreeMap<String, suite::Suite>,
    /// Warnings found while loading (errors make [`Bundle::load`] fail; after
    /// [`Bundle::load_for_building`] this also holds the errors it tolerated).
    pub warnings: Vec<Diagnostic>,
}

/// What lint checks against that this crate does not own.
#[derive(Debug, Clone, Copy, Default)]
pub struct LintOptions<'a> {
    /// The VLM providers `defaults.vlm` and `vlm.providers` may name: the HTTP dialects that
    /// `bumble-vlm` registers (its `providers::names()`, passed in by the binary: the list has
    /// one home, there). Empty: provider names are not checked, only the spec's shape.
    pub providers: &'a [&'a str],
}

/// Lints a bundle: both phases, every problem.
pub fn lint(root: &Path) -> LintReport {
    lint_with(root, &LintOptions::default())
}

/// [`lint`], checking also what `options` names (the registered VLM providers).
pub fn lint_with(root: &Path, options: &LintOptions<'_>) -> LintReport {
    let mut report = LintReport::default();
    let (_, report2) = load_parsed(root, options, &mut report);
    report2
}

fn load_parsed(
    root_path: &Path,
    options: &LintOptions<'_>,
    report: &mut LintReport,
) -> (Option<(fsio::Root, load::Parsed)>, LintReport) {
    let root = match fsio::Root::open(root_path) {
        Ok(r) => r,
        Err(m) => {
            report.diagnostics.push(
                Diagnostic::error(
                    diag::codes::UNREADABLE,
                    root_path.display().to_string(),
                    diag::Pos::FILE,
                    m,
                )
                .hint("pass the folder that holds skills.d/, prompts.d/ and buildings.d/"),
            );
            return (None, std::mem::take(report));
        }
    };
    let parsed = load::parse_bundle(&root, &mut report.sources, &mut report.diagnostics);
    check::check(
        &root,
        &parsed,
        options,
        &mut report.sources,
        &mut report.diagnostics,
    );
    diag::sort(&mut report.diagnostics);
    (Some((root, parsed)), std::mem::take(report))
}

impl Bundle {
    /// Variant name → its heading in tables (`label`, else the name), for every variant of
    /// `bumble.yaml`.
    pub fn variant_labels(&self) -> BTreeMap<String, String> {
        self.manifest
            .variants
            .iter()
            .map(|(name, v)| {
                (
                    name.clone(),
                    v.label.clone().unwrap_or_else(|| name.clone()),
                )
            })
            .collect()
    }

    /// Loads and validates a bundle; on any error returns the whole report.
    pub fn load(root: &Path) -> Result<Bundle, LintReport> {
        Self::load_with(root, &LintOptions::default())
    }

    /// [`Bundle::load`], checking also what `options` names.
    pub fn load_with(root: &Path, options: &LintOptions<'_>) -> Result<Bundle, LintReport> {
        let mut report = LintReport::default();
        let (parsed, report) = load_parsed(root, options, &mut report);
        let Some((root, parsed)) = parsed else {
            return Err(report);
        };
        if report.has_errors() {
            return Err(report);
        }
        Ok(Self::assemble(root, parsed, report.diagnostics))
    }

    /// Loads a bundle for a command that works on one building and helps fix some of its
    /// errors (`bumble sim render-landmarks` writes the missing landmark images; `bumble map`
    /// draws the maps that show where a pose is wrong). Errors with a code in `tolerated`, and
    /// errors outside the building's folder, do not stop it: they are returned as
    /// `Bundle::warnings` (still errors, for the command to mention). Any other error in the
    /// building's own files fails the load with the whole report.
    pub fn load_for_building(
        root: &Path,
        building: &str,
        tolerated: &[&str],
    ) -> Result<Bundle, LintReport> {
        let mut report = LintReport::default();
        let (parsed, report) = load_parsed(root, &LintOptions::default(), &mut report);
        let Some((root, parsed)) = parsed else {
            return Err(report);
        };
        let folder = parsed
            .buildings
            .iter()
            .find(|bf| {
                bf.building
                    .as_ref()
                    .is_some_and(|b| b.value.name.value == building)
            })
            .map(|bf| fsio::Root::display(&bf.dir_rel));
        let Some(folder) = folder else {
            return Err(report);
        };
        let prefix = format!("{folder}/");
        let blocking = report.diagnostics.iter().any(|d| {
            d.severity == Severity::Error
                && d.file.starts_with(&prefix)
                && !tolerated.contains(&d.code)
        });
        if blocking {
            return Err(report);
        }
        Ok(Self::assemble(root, parsed, report.diagnostics))
    }

    fn assemble(root: fsio::Root, parsed: load::Parsed, diagnostics: Vec<Diagnostic>) -> Bundle {
        let mut buildings = BTreeMap::new();
        for bf in parsed.buildings {
            let Some(b) = bf.building else { continue };
            buildings.insert(
                b.value.name.value.clone(),
                BuildingBundle {
                    dir: root.canonical.join(&bf.dir_rel),
                    config: b.value,
                    scenes: bf
                        .scenes
                        .into_iter()
                        .map(|s| (s.value.name.value.clone(), s.value))
                        .collect(),
                    tasks: bf.tasks.into_iter().map(|t| t.value).collect(),
                },
            );
        }
        Bundle {
            manifest: parsed.manifest.map(|m| m.value).unwrap_or_default(),
            // lint converts every skill it found no error in (E028), so a skill is left out here
            // only by `load_for_building`, whose tolerated errors are in `warnings`
            skills: parsed
                .skills
                .iter()
                .filter_map(|s| spec::SkillSpec::from_model(&s.value).ok())
                .collect(),
            templates: parsed.templates,
            buildings,
            suites: parsed
                .suites
                .iter()
                .map(|s| (suite_name(&s.file), s.value.clone()))
                .collect(),
            memory: parsed
                .memory
                .into_iter()
                .map(|m| {
                    (
                        root.canonical
                            .join(Path::new(&m.file).parent().unwrap_or(Path::new(""))),
                        m.value,
                    )
                })
                .collect(),
            warnings: diagnostics,
            root: root.canonical,
        }
    }

    /// The building of that name, or an error that lists the buildings there are.
    pub fn building(&self, name: &str) -> Result<&BuildingBundle, UnknownName> {
        self.buildings.get(name).ok_or_else(|| {
            UnknownName::new("building", name, self.buildings.keys().map(String::as_str))
        })
    }

    /// What suites may refer to in this bundle (tasks, variants).
    pub fn suite_context(&self) -> suite::SuiteContext {
        suite::SuiteContext {
            tasks: self
                .buildings
                .values()
                .flat_map(|b| b.tasks.iter())
                .map(|t| (t.id.value.clone(), t.instructions.len()))
                .collect(),
            variants: if self.manifest.variants.is_empty() {
                ["bumble".to_string()].into_iter().collect()
            } else {
                self.manifest.variants.keys().cloned().collect()
            },
        }
    }

    /// The skill of that name.
    pub fn skill(&self, name: &str) -> Option<&spec::SkillSpec> {
        self.skills.iter().find(|s| s.name == name)
    }

    /// A task by id, with its building.
    pub fn task(&self, id: &str) -> Option<(&BuildingBundle, &model::Task)> {
        self.buildings
            .values()
            .find_map(|b| b.tasks.iter().find(|t| t.id.value == id).map(|t| (b, t)))
    }

    /// The variant overlay of that name (built-in `bumble` when the manifest has none).
    pub fn variant(&self, name: &str) -> Option<model::Variant> {
        if self.manifest.variants.is_empty() && name == "bumble" {
            return Some(model::Variant::default());
        }
        self.manifest.variants.get(name).cloned()
    }
}

/// The suite name of an `evals.d/` file: its stem.
fn suite_name(file: &str) -> String {
    Path::new(file)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::UnknownName;

    #[test]
    fn unknown_name_lists_the_known_and_suggests_a_close_one() {
        let e = UnknownName::new("building", "b9", ["b1", "tb"]);
        assert_eq!(
            e.to_string(),
            "unknown building `b9` (did you mean `b1`?); known: b1, tb"
        );
        let e = UnknownName::new("building", "warehouse", ["b1", "tb"]);
        assert_eq!(e.to_string(), "unknown building `warehouse`; known: b1, tb");
        let e = UnknownName::new("building", "b1", []);
        assert_eq!(e.to_string(), "unknown building `b1`; known: none");
    }
}
