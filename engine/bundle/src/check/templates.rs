//! Templates (`prompts.d/`): syntax, the variables each stage gives, filters and tests,
//! includes, imports and macros (from minijinja's own tokenizer), cycles and unused templates.

use crate::diag::{Diagnostic, Pos, codes};
use crate::diag::{find_pos, known_hint, unknown};
use crate::load::Parsed;
use crate::registry::{self, Stage};
use crate::tmpl;
use std::collections::{BTreeMap, BTreeSet};

/// The templates named by `{% include %}`, `{% import %}`, `{% from %}` and `{% extends %}`.
pub fn included_templates(source: &str) -> Vec<String> {
    let mut out: Vec<String> = tmpl::names(source)
        .map(|n| n.refs.into_iter().map(|r| r.target.name).collect())
        .unwrap_or_default();
    out.sort();
    out.dedup();
    out
}

/// Checks the filters and tests a template uses against the engine's template environment.
/// `at`: where to report (None: at each name's own place in `src`). False when one is unknown.
pub(crate) fn check_template_names(
    file: &str,
    at: Pos,
    src: &str,
    diags: &mut Vec<Diagnostic>,
) -> bool {
    check_filters_and_tests(file, Some(at), src, diags)
}

fn check_filters_and_tests(
    file: &str,
    at: Option<Pos>,
    src: &str,
    diags: &mut Vec<Diagnostic>,
) -> bool {
    let Some(names) = tmpl::names(src) else {
        return true;
    };
    let mut ok = true;
    let place = |n: &tmpl::Named| at.unwrap_or(Pos::new(n.line, n.column));
    let mut seen = BTreeSet::new();
    for f in &names.filters {
        if !tmpl::filter_exists(&f.name) && seen.insert(("f", f.name.clone())) {
            ok = false;
            diags.push(unknown(
                codes::TEMPLATE_NAME,
                file,
                place(f),
                format!(
                    "template uses filter `{}`, which the engine does not have",
                    f.name
                ),
                &f.name,
                "filters",
                &tmpl::known_filters(),
            ));
        }
    }
    for t in &names.tests {
        if !tmpl::test_exists(&t.name) && seen.insert(("t", t.name.clone())) {
            ok = false;
            let message = format!(
                "template uses test `is {}`, which the engine does not have",
                t.name
            );
            // Python's `None` is Jinja's `none`
            if matches!(t.name.as_str(), "null" | "None" | "nil") {
                diags.push(
                    Diagnostic::error(codes::TEMPLATE_NAME, file, place(t), message)
                        .hint("write `is none` (a missing value is `none` in templates)"),
                );
                continue;
            }
            diags.push(unknown(
                codes::TEMPLATE_NAME,
                file,
                place(t),
                message,
                &t.name,
                "tests",
                &tmpl::known_tests(),
            ));
        }
    }
    ok
}

/// Includes, imports and macros across `prompts.d/`: every included template exists, no
/// template includes itself directly or through others, every `from … import` name is a macro
/// of that template, and no macro calls itself.
fn check_template_refs(parsed: &Parsed, diags: &mut Vec<Diagnostic>) {
    let names: BTreeMap<&str, tmpl::Names> = parsed
        .templates
        .iter()
        .filter_map(|(k, src)| tmpl::names(src).map(|n| (k.as_str(), n)))
        .collect();
    let known: Vec<&str> = parsed.templates.keys().map(String::as_str).collect();
    for (name, n) in &names {
        let file = format!("prompts.d/{name}");
        for r in &n.refs {
            let at = Pos::new(r.target.line, r.target.column);
            let Some(target) = names.get(r.target.name.as_str()) else {
                if !parsed.templates.contains_key(&r.target.name) {
                    diags.push(
                        Diagnostic::error(
                            codes::UNKNOWN_TEMPLATE,
                            &file,
                            at,
                            format!(
                                "template includes `{}`, which is not in prompts.d/",
                                r.target.name
                            ),
                        )
                        .hint(format!(
                            "create prompts.d/{}; {}",
                            r.target.name,
                            known_hint(&r.target.name, "templates", &known)
                        )),
                    );
                }
                continue;
            };
            if r.target.name == *name {
                diags.push(
                    Diagnostic::error(
                        codes::TEMPLATE_CYCLE,
                        &file,
                        at,
                        format!("template `{name}` includes itself"),
                    )
                    .hint("rendering it would never end; include a different partial"),
                );
            } else if let Some(path) = include_path(&names, &r.target.name, name) {
                diags.push(
                    Diagnostic::error(
                        codes::TEMPLATE_CYCLE,
                        &file,
                        at,
                        format!(
                            "including `{}` leads back to `{name}`: {name} → {}",
                            r.target.name,
                            path.join(" → ")
                        ),
                    )
                    .hint("rendering it would never end; break the cycle of includes"),
                );
            }
            let defined: Vec<&str> = target.macros.iter().map(|m| m.name.name.as_str()).collect();
            for imported in &r.names {
                if !defined.contains(&imported.name.as_str()) {
                    diags.push(unknown(
                        codes::TEMPLATE_NAME,
                        &file,
                        Pos::new(imported.line, imported.column),
                        format!(
                            "template imports `{}` from `{}`, which defines no such macro",
                            imported.name, r.target.name
                        ),
                        &imported.name,
                        &format!("macros of `{}`", r.target.name),
                        &defined,
                    ));
                }
            }
        }
        for m in &n.macros {
            if let Some(c) = m.unconditional_calls.iter().find(|c| c.name == m.name.name) {
                diags.push(
                    Diagnostic::error(
                        codes::TEMPLATE_CYCLE,
                        &file,
                        Pos::new(c.line, c.column),
                        format!(
                            "macro `{}` calls itself on every run, so it never ends",
                            m.name.name
                        ),
                    )
                    .hint(
                        "call it again only inside an `{% if %}` that becomes false, or use a loop",
                    ),
                );
            }
        }
    }
}

/// The chain of includes from `from` to `to` (`from` first, `to` last), if there is one.
fn include_path(names: &BTreeMap<&str, tmpl::Names>, from: &str, to: &str) -> Option<Vec<String>> {
    let mut prev: BTreeMap<String, String> = BTreeMap::new();
    let mut queue = std::collections::VecDeque::from([from.to_string()]);
    let mut seen = BTreeSet::from([from.to_string()]);
    while let Some(cur) = queue.pop_front() {
        if cur == to {
            let mut path = vec![cur.clone()];
            let mut at = cur;
            while let Some(p) = prev.get(&at) {
                path.push(p.clone());
                at = p.clone();
            }
            path.reverse();
            return Some(path);
        }
        for r in names
            .get(cur.as_str())
            .map(|n| n.refs.as_slice())
            .unwrap_or(&[])
        {
            if seen.insert(r.target.name.clone()) {
                prev.insert(r.target.name.clone(), cur.clone());
                queue.push_back(r.target.name.clone());
            }
        }
    }
    None
}

/// Which stage each template is rendered for: the stage templates, the parameter templates
/// skills name (and generator defaults), and partials included from them (inheriting their
/// includer's stages).
pub fn template_stages(parsed: &Parsed) -> BTreeMap<String, BTreeSet<Stage>> {
    let mut stages: BTreeMap<String, BTreeSet<Stage>> = BTreeMap::new();
    stages
        .entry(registry::STAGE1_TEMPLATE.into())
        .or_default()
        .insert(Stage::SkillSelection);
    stages
        .entry(registry::LESSON_TEMPLATE.into())
        .or_default()
        .insert(Stage::Lesson);
    {
        let sys = stages.entry(registry::SYSTEM_TEMPLATE.into()).or_default();
        sys.insert(Stage::SkillSelection);
        sys.insert(Stage::Parameter);
    }
    // every generator's default template is in use: any skill may rely on it
    for g in registry::GENERATORS {
        if parsed.templates.contains_key(g.default_template) {
            stages
                .entry(g.default_template.into())
                .or_default()
                .insert(Stage::Parameter);
        }
    }
    for s in &parsed.skills {
        for p in s.value.parameters.values() {
            let name = p
                .prompt
                .as_ref()
                .or(s.value.prompt.as_ref())
                .map(|p| p.value.clone())
                .or_else(|| {
                    registry::generator(&p.generator.value).map(|g| g.default_template.to_string())
                });
            if let Some(n) = name {
                stages.entry(n).or_default().insert(Stage::Parameter);
            }
        }
    }
    // propagate through includes (bounded: a partial chain cannot be longer than the number of templates)
    for _ in 0..parsed.templates.len().max(1) {
        let mut changed = false;
        let snapshot = stages.clone();
        for (name, st) in &snapshot {
            if let Some(src) = parsed.templates.get(name) {
                for inc in included_templates(src) {
                    let e = stages.entry(inc).or_default();
                    for s in st {
                        changed |= e.insert(*s);
                    }
                }
            }
        }
        if !changed {
            break;
        }
    }
    stages
}

pub(crate) fn check_templates(parsed: &Parsed, diags: &mut Vec<Diagnostic>) {
    let mut env = minijinja::Environment::new();
    env.set_undefined_behavior(minijinja::UndefinedBehavior::Strict);
    let mut compiled = BTreeSet::new();
    for (name, src) in &parsed.templates {
        let file = format!("prompts.d/{name}");
        match env.add_template_owned(name.clone(), src.clone()) {
            Ok(()) => {
                compiled.insert(name.clone());
            }
            Err(e) => {
                let line = e.line().unwrap_or(0) as u64;
                let col = e
                    .range()
                    .and_then(|r| {
                        src.get(..r.start).map(|before| {
                            before
                                .rsplit('\n')
                                .next()
                                .map(|l| l.chars().count() as u64 + 1)
                                .unwrap_or(1)
                        })
                    })
                    .unwrap_or(if line > 0 { 1 } else { 0 });
                diags.push(
                    Diagnostic::error(
                        codes::TEMPLATE_SYNTAX,
                        file,
                        Pos::new(line, col),
                        format!(
                            "template does not compile: {}",
                            e.detail().unwrap_or("syntax error")
                        ),
                    )
                    .hint(
                        "see the minijinja (Jinja2) syntax; every {% block %} needs its {% end… %}",
                    ),
                );
            }
        }
    }
    if !parsed.templates.contains_key(registry::STAGE1_TEMPLATE) {
        diags.push(
            Diagnostic::error(
                codes::UNKNOWN_TEMPLATE,
                "prompts.d",
                Pos::FILE,
                format!(
                    "the stage-1 template prompts.d/{} is missing",
                    registry::STAGE1_TEMPLATE
                ),
            )
            .hint("every bundle needs a stage-1 (subtask + skill) template"),
        );
    }
    check_template_refs(parsed, diags);
    check_cache_order(parsed, diags);
    let stages = template_stages(parsed);
    for (name, src) in &parsed.templates {
        let file = format!("prompts.d/{name}");
        if compiled.contains(name) {
            check_filters_and_tests(&file, None, src, diags);
        }
        let Some(st) = stages.get(name) else {
            diags.push(
                Diagnostic::warning(codes::UNUSED_TEMPLATE, &file, Pos::FILE, format!("template `{name}` is not used by any stage or skill"))
                    .hint("name it in a skill's `prompt:`, include it from another template, or delete it"),
            );
            continue;
        };
        if !compiled.contains(name) {
            continue;
        }
        let Ok(t) = env.get_template(name) else {
            continue;
        };
        let mut vars: Vec<String> = t.undeclared_variables(true).into_iter().collect();
        vars.sort();
        for stage in st {
            let ctx = stage.context();
            for v in &vars {
                let mut parts = v.split('.');
                let top = parts.next().unwrap_or_default();
                if registry::TEMPLATE_GLOBALS.contains(&top) {
                    continue;
                }
                match ctx.iter().find(|c| c.name == top) {
                    None => {
                        let known: Vec<&str> = ctx.iter().map(|c| c.name).collect();
                        diags.push(
                            Diagnostic::error(codes::UNDECLARED_VARIABLE, &file, find_pos(src, top), format!("template uses `{top}`, which the engine does not provide to the {} stage", stage.as_str()))
                                .hint(format!("variables of this stage: {}", known.join(", "))),
                        );
                    }
                    Some(c) => {
                        if let Some(field) = parts.next()
                            && !c.fields.is_empty()
                            && !c.fields.contains(&field)
                        {
                            diags.push(
                                Diagnostic::error(
                                    codes::UNDECLARED_VARIABLE,
                                    &file,
                                    find_pos(src, &format!("{top}.{field}")),
                                    format!("`{top}` has no field `{field}`"),
                                )
                                .hint(format!("fields of `{top}`: {}", c.fields.join(", "))),
                            );
                        }
                    }
                }
            }
        }
    }
}

/// Variables whose value changes from step to step (or trial to trial): text built from them
/// ends a request's static prefix.
const PER_STEP: &[&str] = &[
    "instruction",
    "robot",
    "step",
    "marks",
    "history",
    "history_omitted",
    "scene_description",
    "lessons",
    "subtask",
    "candidates",
    "chosen",
];

/// The per-step variables `src` reads, with the byte offset of each first use (includes of
/// templates that read one count at the include).
fn per_step_uses(
    src: &str,
    templates: &BTreeMap<String, String>,
    depth: usize,
) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut rest = 0;
    while let Some(open) = src[rest..].find(['{']).map(|i| rest + i) {
        let Some(kind) = src[open + 1..].chars().next() else {
            break;
        };
        let close = match kind {
            '{' => "}}",
            '%' => "%}",
            _ => {
                rest = open + 1;
                continue;
            }
        };
        let Some(end) = src[open..].find(close).map(|i| open + i) else {
            break;
        };
        let inner = &src[open + 2..end];
        if kind == '%' && inner.trim_start().starts_with("include") {
            if depth < 8
                && let Some(name) = inner.split(['"', '\'']).nth(1)
                && let Some(included) = templates.get(name)
                && let Some((_, var)) = per_step_uses(included, templates, depth + 1).first()
            {
                out.push((open, var.clone()));
            }
        } else {
            for word in inner.split(|c: char| !(c.is_ascii_alphanumeric() || c == '_')) {
                if PER_STEP.contains(&word) {
                    out.push((open, word.to_string()));
                    break;
                }
            }
        }
        rest = end + close.len();
    }
    out
}

/// Warns when a template that marks its static prefix (`{{ cache_break }}`) puts per-step
/// text before the mark.
fn check_cache_order(parsed: &Parsed, diags: &mut Vec<Diagnostic>) {
    for (name, src) in &parsed.templates {
        let Some(mark) = src.find("cache_break") else {
            continue;
        };
        let Some((at, var)) = per_step_uses(&src[..mark], &parsed.templates, 0)
            .into_iter()
            .next()
        else {
            continue;
        };
        let line = src[..at].matches('\n').count() as u64 + 1;
        let column = (at - src[..at].rfind('\n').map_or(0, |i| i + 1)) as u64 + 1;
        diags.push(
            Diagnostic::warning(
                codes::PROMPT_NOT_CACHEABLE,
                format!("prompts.d/{name}"),
                Pos::new(line, column),
                format!(
                    "`{var}` changes every step but comes before `{{{{ cache_break }}}}`: \
                     the static prefix providers cache ends here"
                ),
            )
            .hint("move it after `{{ cache_break }}`; keep the skills, how to decide and the answer format before it"),
        );
    }
}
