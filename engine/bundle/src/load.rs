//! Phase 1 of loading: find every config file of the bundle, read it safely, parse it into
//! the typed model, and collect every problem instead of stopping at the first.

use crate::diag::{Diagnostic, Pos, Sources, codes};
use crate::fsio::{self, Root};
use crate::model::{Building, Manifest, MemoryEntry, Scene, Skill, Task, TaskFile};
pub use crate::yaml::parse_yaml;
use serde::de::DeserializeOwned;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A parsed value with the file it came from (relative to the bundle root, `/` separators).
#[derive(Debug, Clone)]
pub struct FromFile<T> {
    /// The file.
    pub file: String,
    /// The value.
    pub value: T,
}

/// One building folder: its `building.yaml`, scenes and tasks.
#[derive(Debug, Clone)]
pub struct BuildingFiles {
    /// The folder name under `buildings.d/`.
    pub folder: String,
    /// Folder relative to the bundle root.
    pub dir_rel: PathBuf,
    /// `building.yaml`.
    pub building: Option<FromFile<Building>>,
    /// `scenes/*.yaml`.
    pub scenes: Vec<FromFile<Scene>>,
    /// `tasks/*.yaml`, one [`FromFile`] per task.
    pub tasks: Vec<FromFile<Task>>,
    /// `layout.yaml`, when the folder has one and it is valid (its problems are diagnostics).
    pub layout: Option<FromFile<crate::layout::BuildingLayout>>,
}

/// Everything phase 1 parsed, whether or not it is valid yet.
#[derive(Debug, Clone, Default)]
pub struct Parsed {
    /// Manifest, if present and parsable (defaults otherwise).
    pub manifest: Option<FromFile<Manifest>>,
    /// Skills, in file-name order.
    pub skills: Vec<FromFile<Skill>>,
    /// Template name (path relative to `prompts.d/`) → source.
    pub templates: BTreeMap<String, String>,
    /// Buildings by folder name.
    pub buildings: Vec<BuildingFiles>,
    /// Memory entries with their file.
    pub memory: Vec<FromFile<MemoryEntry>>,
    /// Evaluation suites of `evals.d/`.
    pub suites: Vec<FromFile<crate::suite::Suite>>,
}

fn is_yaml(p: &Path) -> bool {
    matches!(
        p.extension().and_then(|e| e.to_str()),
        Some("yaml") | Some("yml")
    )
}

/// Reads and parses one YAML file, recording the source for snippets.
fn load_one<T: DeserializeOwned>(
    root: &Root,
    rel: &Path,
    what: &str,
    sources: &mut Sources,
    diags: &mut Vec<Diagnostic>,
) -> Option<FromFile<T>> {
    let file = Root::display(rel);
    match fsio::read_text(root, rel) {
        Ok(text) => {
            let r = parse_yaml::<T>(&file, &text, what);
            sources.insert(file.clone(), text);
            match r {
                Ok(value) => Some(FromFile { file, value }),
                Err(d) => {
                    diags.push(d);
                    None
                }
            }
        }
        Err(d) => {
            diags.push(d);
            None
        }
    }
}

/// Lists YAML files of a folder, warning about files bumble does not read there.
fn yaml_files(root: &Root, rel: &Path, diags: &mut Vec<Diagnostic>) -> Vec<PathBuf> {
    yaml_files_beside(root, rel, &[], diags)
}

/// Like [`yaml_files`], but files ending in one of `companions` belong in the folder too (the
/// images `memory add` writes beside its entries).
fn yaml_files_beside(
    root: &Root,
    rel: &Path,
    companions: &[&str],
    diags: &mut Vec<Diagnostic>,
) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for (p, name) in fsio::list_dir(root, rel, diags) {
        if is_yaml(&p) {
            out.push(p);
        } else if !name.ends_with(".md")
            && !companions
                .iter()
                .any(|c| name.to_ascii_lowercase().ends_with(c))
        {
            diags.push(fsio::ignored(
                &p,
                "a .yaml file",
                "config files in this folder end in .yaml",
            ));
        }
    }
    out
}

/// The error for a folder every bundle has, missing from this one.
fn missing_folder(name: &str, hint: &str) -> Diagnostic {
    Diagnostic::error(
        codes::UNREADABLE,
        name,
        Pos::FILE,
        format!("the bundle has no `{name}/` folder"),
    )
    .hint(hint)
}

/// Phase 1: parse the whole bundle.
pub fn parse_bundle(root: &Root, sources: &mut Sources, diags: &mut Vec<Diagnostic>) -> Parsed {
    let mut parsed = Parsed::default();
    let manifest_rel = Path::new("bumble.yaml");
    if fsio::exists(root, manifest_rel) {
        parsed.manifest =
            load_one::<Manifest>(root, manifest_rel, "bundle manifest", sources, diags);
    }

    let skills_rel = Path::new("skills.d");
    if fsio::exists(root, skills_rel) {
        for p in yaml_files(root, skills_rel, diags) {
            if let Some(s) = load_one::<Skill>(root, &p, "skill", sources, diags) {
                parsed.skills.push(s);
            }
        }
    } else {
        diags.push(missing_folder(
            "skills.d",
            "a bundle needs skills.d/, prompts.d/ and buildings.d/ (see README)",
        ));
    }

    let prompts_rel = Path::new("prompts.d");
    if fsio::exists(root, prompts_rel) {
        collect_templates(
            root,
            prompts_rel,
            prompts_rel,
            &mut parsed.templates,
            sources,
            diags,
            0,
        );
    } else {
        diags.push(missing_folder(
            "prompts.d",
            "a bundle needs prompts.d/ with stage1.j2 and the parameter templates",
        ));
    }

    let buildings_rel = Path::new("buildings.d");
    if fsio::exists(root, buildings_rel) {
        for (dir, folder) in fsio::list_dir(root, buildings_rel, diags) {
            if !fsio::is_dir(root, &dir) {
                if let Err(m) = root.contain(&dir) {
                    diags.push(fsio::contain_error(&Root::display(&dir), &m));
                } else if !folder.ends_with(".md") {
                    diags.push(fsio::ignored(
                        &dir,
                        "a building folder",
                        "each building is a folder buildings.d/<name>/ with a building.yaml",
                    ));
                }
                continue;
            }
            let mut bf = BuildingFiles {
                folder: folder.clone(),
                dir_rel: dir.clone(),
                building: None,
                scenes: Vec::new(),
                tasks: Vec::new(),
                layout: None,
            };
            let lyaml = dir.join("layout.yaml");
            if fsio::exists(root, &lyaml) {
                let file = Root::display(&lyaml);
                match fsio::read_text(root, &lyaml) {
                    Ok(text) => {
                        let (layout, found) = crate::layout::parse_layout(&file, &text);
                        diags.extend(found);
                        sources.insert(file.clone(), text);
                        bf.layout = layout.map(|value| FromFile { file, value });
                    }
                    Err(d) => diags.push(d),
                }
            }
            let byaml = dir.join("building.yaml");
            if fsio::exists(root, &byaml) {
                bf.building = load_one::<Building>(root, &byaml, "building", sources, diags);
            } else {
                diags.push(
                    Diagnostic::error(
                        codes::UNREADABLE,
                        Root::display(&dir),
                        Pos::FILE,
                        format!(
                            "building folder `{}` has no building.yaml",
                            Root::display(&dir)
                        ),
                    )
                    .hint("add building.yaml (floors, landmarks, edges, elevators)"),
                );
            }
            let scenes = dir.join("scenes");
            if fsio::exists(root, &scenes) {
                for p in yaml_files(root, &scenes, diags) {
                    if let Some(s) = load_one::<Scene>(root, &p, "scene", sources, diags) {
                        bf.scenes.push(s);
                    }
                }
            }
            let tasks = dir.join("tasks");
            if fsio::exists(root, &tasks) {
                for p in yaml_files(root, &tasks, diags) {
                    if let Some(tf) = load_one::<TaskFile>(root, &p, "task file", sources, diags) {
                        for t in tf.value.tasks {
                            bf.tasks.push(FromFile {
                                file: tf.file.clone(),
                                value: t,
                            });
                        }
                    }
                }
            }
            parsed.buildings.push(bf);
        }
    } else {
        diags.push(missing_folder(
            "buildings.d",
            "a bundle needs buildings.d/<name>/building.yaml for at least one building",
        ));
    }

    let memory_dir = parsed
        .manifest
        .as_ref()
        .map(|m| m.value.memory.dir.clone())
        .unwrap_or_else(|| "memory.d".into());
    match fsio::join_config_path(Path::new(""), &memory_dir) {
        Ok(mem_rel) => {
            if fsio::exists(root, &mem_rel) {
                for p in yaml_files_beside(root, &mem_rel, &[".png", ".jpg", ".jpeg"], diags) {
                    if let Some(e) =
                        load_one::<MemoryEntry>(root, &p, "memory entry", sources, diags)
                    {
                        parsed.memory.push(e);
                    }
                }
            }
        }
        Err(m) => diags.push(Diagnostic::error(
            codes::PATH_ESCAPES,
            "bumble.yaml",
            Pos::FILE,
            format!("memory.dir: {m}"),
        )),
    }
    let evals = Path::new("evals.d");
    if fsio::exists(root, evals) {
        for p in yaml_files(root, evals, diags) {
            if let Some(s) = load_one::<crate::suite::Suite>(root, &p, "eval suite", sources, diags)
            {
                parsed.suites.push(s);
            }
        }
    }
    parsed
}

/// Templates nest at most this deep under prompts.d (guards against link loops).
const MAX_TEMPLATE_DEPTH: usize = 8;

fn collect_templates(
    root: &Root,
    base: &Path,
    rel: &Path,
    out: &mut BTreeMap<String, String>,
    sources: &mut Sources,
    diags: &mut Vec<Diagnostic>,
    depth: usize,
) {
    if depth > MAX_TEMPLATE_DEPTH {
        diags.push(
            Diagnostic::error(
                codes::UNREADABLE,
                Root::display(rel),
                Pos::FILE,
                format!(
                    "`{}` nests deeper than {MAX_TEMPLATE_DEPTH} folders",
                    Root::display(rel)
                ),
            )
            .hint("flatten prompts.d, or remove a link loop"),
        );
        return;
    }
    for (p, name) in fsio::list_dir(root, rel, diags) {
        if fsio::is_dir(root, &p) {
            collect_templates(root, base, &p, out, sources, diags, depth + 1);
        } else if name.ends_with(".j2") {
            match fsio::read_text(root, &p) {
                Ok(text) => {
                    let key = p
                        .strip_prefix(base)
                        .map(Root::display)
                        .unwrap_or_else(|_| Root::display(&p));
                    sources.insert(Root::display(&p), text.clone());
                    out.insert(key, text);
                }
                Err(d) => diags.push(d),
            }
        } else if let Err(m) = root.contain(&p) {
            diags.push(fsio::contain_error(&Root::display(&p), &m));
        } else if !name.ends_with(".md") {
            diags.push(fsio::ignored(
                &p,
                "a .j2 template",
                "templates in prompts.d end in .j2",
            ));
        }
    }
}
