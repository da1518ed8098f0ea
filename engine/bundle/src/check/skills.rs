//! Skills (`skills.d/`): names, parameters and their generator options, guards, executor
//! arguments against the registry's contract, and whether any task could use a skill.

use super::templates::check_template_names;
use crate::diag::{Diagnostic, Pos, Sources, Unique, codes};
use crate::diag::{known_hint, pos, unknown, value_pos, word_pos};
use crate::load::{FromFile, Parsed};
use crate::model::{Parameter, Skill, Spanned};
use crate::registry::{self, Need};
use crate::spec::{Direction, GeneratorKind, PrimitiveKind, SkillSpec};
use std::collections::BTreeSet;

pub(crate) fn check_skills(parsed: &Parsed, sources: &Sources, diags: &mut Vec<Diagnostic>) {
    let mut seen = Unique::new(
        codes::DUPLICATE_SKILL,
        "skill name",
        "skill names must be unique: rename one of them",
    );
    for s in &parsed.skills {
        let skill = &s.value;
        let name = &skill.name;
        diags.extend(seen.see(&name.value, &s.file, pos(name)));
        if !is_identifier(&name.value) {
            diags.push(
                Diagnostic::error(
                    codes::WRONG_TYPE,
                    &s.file,
                    pos(name),
                    format!("skill name `{}` is not an identifier", name.value),
                )
                .hint("use lower_snake_case letters, digits and `_`"),
            );
        }
        let before = diags.len();
        check_skill(s, parsed, sources.get(&s.file).map(String::as_str), diags);
        // lint clean means it runs: a skill lint found no error in converts to the engine's
        // spec; when it does not, lint has a gap and says so rather than let the run fail
        let clean = !diags[before..]
            .iter()
            .any(|d| d.severity == crate::diag::Severity::Error);
        if clean && let Err(e) = SkillSpec::from_model(skill) {
            diags.push(
                Diagnostic::error(codes::SKILL_SPEC, &s.file, pos(name), format!("skill `{}`: {e}", name.value))
                    .hint("lint accepted something the engine cannot run: please report this with the skill file"),
            );
        }
    }
}

fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

fn check_template_ref(
    file: &str,
    at: Pos,
    name: &str,
    parsed: &Parsed,
    diags: &mut Vec<Diagnostic>,
) {
    if !parsed.templates.contains_key(name) {
        let known: Vec<&str> = parsed
            .templates
            .keys()
            .map(String::as_str)
            .filter(|k| k.starts_with("params/"))
            .collect();
        diags.push(
            Diagnostic::error(
                codes::UNKNOWN_TEMPLATE,
                file,
                at,
                format!("prompt template `{name}` is not in prompts.d/"),
            )
            .hint(format!(
                "create prompts.d/{name}; {}",
                known_hint(name, "parameter templates", &known)
            )),
        );
    }
}

fn check_skill(
    s: &FromFile<Skill>,
    parsed: &Parsed,
    text: Option<&str>,
    diags: &mut Vec<Diagnostic>,
) {
    let skill = &s.value;
    let file = s.file.as_str();
    if let Some(p) = &skill.prompt {
        check_template_ref(file, pos(p), &p.value, parsed, diags);
    }
    let names: Vec<&str> = skill.parameters.keys().map(String::as_str).collect();
    for (idx, (pname, param)) in skill.parameters.iter().enumerate() {
        let gpos = pos(&param.generator);
        if !is_identifier(pname) {
            diags.push(
                Diagnostic::error(
                    codes::WRONG_TYPE,
                    file,
                    gpos,
                    format!("parameter name `{pname}` is not an identifier"),
                )
                .hint("use lower_snake_case"),
            );
        }
        let Some(info) = registry::generator(&param.generator.value) else {
            let known: Vec<&str> = registry::GENERATORS.iter().map(|g| g.name).collect();
            diags.push(unknown(
                codes::UNKNOWN_GENERATOR,
                file,
                gpos,
                format!(
                    "parameter `{pname}` names unknown generator `{}`",
                    param.generator.value
                ),
                &param.generator.value,
                "generators",
                &known,
            ));
            continue;
        };
        for (opt, present) in param.options_given() {
            let need = info.need(opt);
            match (need, present) {
                (Some(Need::Required), false) => diags.push(
                    Diagnostic::error(
                        codes::GENERATOR_OPTION,
                        file,
                        gpos,
                        format!(
                            "generator `{}` of parameter `{pname}` needs `{opt}`",
                            info.name
                        ),
                    )
                    .hint(format!("add `{opt}:` to parameter `{pname}`")),
                ),
                (None, true) => diags.push(
                    Diagnostic::error(
                        codes::GENERATOR_OPTION,
                        file,
                        gpos,
                        format!(
                            "generator `{}` does not take `{opt}` (parameter `{pname}`)",
                            info.name
                        ),
                    )
                    .hint(format!(
                        "remove `{opt}:`; `{}` takes: {}",
                        info.name,
                        option_list(info)
                    )),
                ),
                _ => {}
            }
        }
        if let Some(step) = param.step_m
            && !(step.is_finite() && step > 0.0)
        {
            diags.push(
                Diagnostic::error(
                    codes::GENERATOR_OPTION,
                    file,
                    value_pos(text, "step_m", gpos.line),
                    format!("parameter `{pname}`: step_m must be positive, got {step}"),
                )
                .hint("e.g. step_m: 0.3"),
            );
        }
        if let Some(dirs) = &param.directions {
            if dirs.is_empty() {
                diags.push(
                    Diagnostic::error(
                        codes::GENERATOR_OPTION,
                        file,
                        value_pos(text, "directions", gpos.line),
                        format!("parameter `{pname}`: directions is empty"),
                    )
                    .hint("list at least one of forward, backward, left, right"),
                );
            }
            for d in dirs {
                if Direction::from_name(d).is_none() {
                    diags.push(
                        Diagnostic::error(
                            codes::GENERATOR_OPTION,
                            file,
                            word_pos(text, d, gpos.line, gpos),
                            format!("parameter `{pname}`: unknown direction `{d}`"),
                        )
                        .hint(known_hint(
                            d,
                            "directions",
                            &Direction::ALL.map(Direction::name),
                        )),
                    );
                }
            }
        }
        if let Some(marks) = &param.marks {
            if marks.is_empty() {
                diags.push(
                    Diagnostic::error(
                        codes::GENERATOR_OPTION,
                        file,
                        value_pos(text, "marks", gpos.line),
                        format!("parameter `{pname}`: marks is empty"),
                    )
                    .hint("give at least one mark"),
                );
            }
            let mut ids = Unique::new(
                codes::GENERATOR_OPTION,
                format!("parameter `{pname}`: mark id"),
                "mark ids must be unique",
            );
            let marks_line = value_pos(text, "marks", gpos.line).line;
            let mut at = marks_line;
            for m in marks {
                let mpos = word_pos(text, &m.id, at, gpos);
                at = mpos.line + 1;
                diags.extend(ids.see(&m.id, file, mpos));
                if !(0.0..=1.0).contains(&m.x_frac) || !(0.0..=1.0).contains(&m.y_frac) {
                    diags.push(
                        Diagnostic::error(
                            codes::GENERATOR_OPTION,
                            file,
                            mpos,
                            format!(
                                "parameter `{pname}`: mark `{}` lies outside the image (x_frac {}, y_frac {})",
                                m.id, m.x_frac, m.y_frac
                            ),
                        )
                        .hint("x_frac and y_frac are fractions between 0 and 1"),
                    );
                }
            }
        }
        if let Some(q) = &param.query
            && q.trim().is_empty()
        {
            diags.push(
                Diagnostic::error(
                    codes::GENERATOR_OPTION,
                    file,
                    value_pos(text, "query", gpos.line),
                    format!("parameter `{pname}`: query is empty"),
                )
                .hint("e.g. query: all objects"),
            );
        }
        if let Some(of) = &param.of {
            match names.iter().position(|n| *n == of.value) {
                None => diags.push(
                    Diagnostic::error(
                        codes::BAD_OF_REFERENCE,
                        file,
                        pos(of),
                        format!(
                            "parameter `{pname}` has `of: {}`, but the skill has no such parameter",
                            of.value
                        ),
                    )
                    .hint(format!(
                        "name an earlier parameter: {}",
                        names[..idx].join(", ")
                    )),
                ),
                Some(j) if j >= idx => diags.push(
                    Diagnostic::error(
                        codes::BAD_OF_REFERENCE,
                        file,
                        pos(of),
                        format!(
                            "parameter `{pname}` has `of: {}`, which is declared after it",
                            of.value
                        ),
                    )
                    .hint(format!(
                        "move `{}` before `{pname}`: parameters are asked in order",
                        of.value
                    )),
                ),
                Some(j) => {
                    let target = &skill.parameters[j];
                    if kind(target) != Some(GeneratorKind::Segments) {
                        diags.push(
                            Diagnostic::error(
                                codes::BAD_OF_REFERENCE,
                                file,
                                pos(of),
                                format!(
                                    "`of: {}` must name a `segments` parameter, but it uses `{}`",
                                    of.value, target.generator.value
                                ),
                            )
                            .hint("push directions are drawn from a selected object"),
                        );
                    }
                }
            }
        }
        let template = param
            .prompt
            .as_ref()
            .map(|p| (p.value.clone(), pos(p)))
            .or_else(|| skill.prompt.as_ref().map(|p| (p.value.clone(), pos(p))))
            .unwrap_or_else(|| (info.default_template.to_string(), gpos));
        if param.prompt.is_some() || skill.prompt.is_none() {
            check_template_ref(file, template.1, &template.0, parsed, diags);
        }
    }

    // guards
    let g = &skill.guards;
    let guards_line = value_pos(text, "guards", 0).line.saturating_sub(1);
    let gpos_guard = Pos::from(skill.name.referenced);
    for (label, v) in [
        ("max_distance_m", g.max_distance_m),
        ("min_distance_m", g.min_distance_m),
    ] {
        if let Some(v) = v
            && !(v.is_finite() && v >= 0.0)
        {
            diags.push(
                Diagnostic::error(
                    codes::BAD_GUARD,
                    file,
                    value_pos(text, label, guards_line),
                    format!("guard {label} must be a non-negative number, got {v}"),
                )
                .hint("distances are metres"),
            );
        }
    }
    if let Some(t) = &g.target {
        if !skill.parameters.contains_key(t) {
            diags.push(
                Diagnostic::error(
                    codes::BAD_GUARD,
                    file,
                    value_pos(text, "target", guards_line),
                    format!(
                        "guards.target names `{t}`, which is not a parameter of `{}`",
                        skill.name.value
                    ),
                )
                .hint(known_hint(t, "parameters", &names)),
            );
        }
    } else if (g.max_distance_m.is_some()
        || g.min_distance_m.is_some()
        || !g.forbid_tags.is_empty()
        || !g.require_tags.is_empty())
        && !skill
            .parameters
            .values()
            .any(|p| kind(p) == Some(GeneratorKind::Segments))
    {
        diags.push(
            Diagnostic::error(
                codes::BAD_GUARD,
                file,
                if guards_line > 0 {
                    Pos::new(guards_line, 1)
                } else {
                    gpos_guard
                },
                format!(
                    "skill `{}` has guards but no `segments` parameter for them to look at",
                    skill.name.value
                ),
            )
            .hint("set guards.target, or remove the guards"),
        );
    }

    // executor
    let prim = &skill.executor.primitive;
    match registry::primitive(&prim.value) {
        None => {
            let known: Vec<&str> = registry::PRIMITIVES.iter().map(|p| p.name).collect();
            diags.push(unknown(
                codes::UNKNOWN_PRIMITIVE,
                file,
                pos(prim),
                format!("executor names unknown primitive `{}`", prim.value),
                &prim.value,
                "primitives",
                &known,
            ));
        }
        Some(info) => check_executor_args(file, skill, info, diags),
    }
}

/// Checks a skill's `executor.args` against its primitive's contract in the registry: every
/// required argument is given, every given one exists, each is filled with something the
/// argument takes, and argument templates name only parameters and their candidates' fields.
fn check_executor_args(
    file: &str,
    skill: &Skill,
    info: &registry::PrimitiveInfo,
    diags: &mut Vec<Diagnostic>,
) {
    let prim = &skill.executor.primitive;
    for arg in info.args {
        if arg.need == Need::Required && !skill.executor.args.contains_key(arg.name) {
            diags.push(
                Diagnostic::error(
                    codes::PRIMITIVE_ARGUMENT,
                    file,
                    pos(prim),
                    format!("primitive `{}` needs argument `{}`", info.name, arg.name),
                )
                .hint(format!(
                    "add `{}:` under executor.args; it takes {}",
                    arg.name,
                    arg.accepts()
                )),
            );
        }
    }
    let generator_of = |p: &str| skill.parameters.get(p).and_then(kind);
    for (name, tmpl) in &skill.executor.args {
        // a parameter with an unknown generator is reported already (E020)
        if registry::sole_variable(&tmpl.value)
            .and_then(|p| skill.parameters.get(p))
            .is_some_and(|param| kind(param).is_none())
        {
            continue;
        }
        let Some(arg) = info.arg(name) else {
            let known: Vec<&str> = info.args.iter().map(|a| a.name).collect();
            diags.push(unknown(
                codes::PRIMITIVE_ARGUMENT,
                file,
                pos(tmpl),
                format!("primitive `{}` has no argument `{name}`", info.name),
                name,
                "arguments",
                &known,
            ));
            continue;
        };
        if !check_arg_template(file, tmpl, skill, diags) {
            continue;
        }
        match registry::classify_arg(info.name, arg, &tmpl.value, generator_of) {
            Err(m) => diags.push(
                Diagnostic::error(codes::PRIMITIVE_ARGUMENT, file, pos(tmpl), m)
                    .hint(arg_hint(arg, skill)),
            ),
            Ok(registry::ArgSource::Candidate(p)) => {
                // a fixed_marks parameter fills a word argument with its mark ids
                if let (registry::TextArg::OneOf(words), Some(marks)) = (
                    arg.text,
                    skill.parameters.get(p).and_then(|x| x.marks.as_ref()),
                ) {
                    for m in marks.iter().filter(|m| !words.contains(&m.id.as_str())) {
                        diags.push(
                            Diagnostic::error(
                                codes::PRIMITIVE_ARGUMENT,
                                file,
                                pos(tmpl),
                                format!(
                                    "parameter `{p}` fills argument `{}` of `{}` with mark `{}`, but the argument must be {}",
                                    arg.name,
                                    info.name,
                                    m.id,
                                    arg.accepts()
                                ),
                            )
                            .hint(format!("give `{p}` marks with these ids only")),
                        );
                    }
                }
            }
            Ok(registry::ArgSource::Text) => {}
        }
    }
}

/// Which parameters of the skill could fill `arg`, for a hint.
fn arg_hint(arg: &registry::ArgInfo, skill: &Skill) -> String {
    let fitting: Vec<&str> = skill
        .parameters
        .iter()
        .filter(|(_, p)| kind(p).is_some_and(|k| arg.generators.contains(&k)))
        .map(|(n, _)| n.as_str())
        .collect();
    match (fitting.as_slice(), arg.generators) {
        ([one, ..], _) => format!("write `{}: \"{{{{ {one} }}}}\"`", arg.name),
        ([], []) => format!("`{}` takes {}", arg.name, arg.accepts()),
        ([], gens) => format!(
            "add a parameter with generator `{}` and write `{}: \"{{{{ <that parameter> }}}}\"`",
            gens[0].name(),
            arg.name
        ),
    }
}

fn option_list(info: &registry::GeneratorInfo) -> String {
    if info.options.is_empty() {
        "no options".into()
    } else {
        info.options
            .iter()
            .map(|(o, _)| *o)
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Compiles an executor argument template and checks what it names: parameters of the skill
/// and, as `p.field`, fields of their candidates. False when it names something unknown (the
/// contract check is then skipped: it would only repeat the problem).
fn check_arg_template(
    file: &str,
    tmpl: &Spanned<String>,
    skill: &Skill,
    diags: &mut Vec<Diagnostic>,
) -> bool {
    let env = registry::template_env();
    let params: Vec<&str> = skill.parameters.keys().map(String::as_str).collect();
    let t = match env.template_from_str(&tmpl.value) {
        Err(e) => {
            diags.push(
                Diagnostic::error(
                    codes::TEMPLATE_SYNTAX,
                    file,
                    pos(tmpl),
                    format!(
                        "executor argument `{}` does not compile: {}",
                        tmpl.value,
                        e.detail().unwrap_or("syntax error")
                    ),
                )
                .hint("argument templates look like \"{{ parameter }}\" or \"light.{{ room.landmark }}\""),
            );
            return false;
        }
        Ok(t) => t,
    };
    let mut ok = check_template_names(file, pos(tmpl), &tmpl.value, diags);
    let mut vars: Vec<String> = t.undeclared_variables(true).into_iter().collect();
    vars.sort();
    for v in vars {
        let mut parts = v.split('.');
        let top = parts.next().unwrap_or_default();
        if registry::TEMPLATE_GLOBALS.contains(&top) {
            continue;
        }
        let Some(param) = skill.parameters.get(top) else {
            ok = false;
            diags.push(
                Diagnostic::error(
                    codes::UNKNOWN_PARAMETER,
                    file,
                    pos(tmpl),
                    format!(
                        "executor argument uses `{top}`, which is not a parameter of this skill"
                    ),
                )
                .hint(if params.is_empty() {
                    "this skill declares no parameters".to_string()
                } else {
                    known_hint(top, "parameters", &params)
                }),
            );
            continue;
        };
        let (Some(field), Some(info)) = (parts.next(), registry::generator(&param.generator.value))
        else {
            continue;
        };
        if !info.has_field(field) {
            ok = false;
            diags.push(unknown(
                codes::UNKNOWN_PARAMETER,
                file,
                pos(tmpl),
                format!(
                    "executor argument uses `{top}.{field}`, but a `{}` candidate has no field `{field}`",
                    info.name
                ),
                field,
                &format!("fields of `{top}`"),
                &info.field_names(),
            ));
        }
    }
    ok
}

pub(crate) fn check_skill_usability(parsed: &Parsed, diags: &mut Vec<Diagnostic>) {
    let buildings: Vec<&crate::model::Building> = parsed
        .buildings
        .iter()
        .filter_map(|b| b.building.as_ref().map(|f| &f.value))
        .collect();
    if buildings.is_empty() {
        return;
    }
    let any_elevator = buildings.iter().any(|b| !b.elevators.is_empty());
    let any_landmark = buildings.iter().any(|b| !b.landmarks.is_empty());
    let any_door = parsed
        .buildings
        .iter()
        .any(|b| b.scenes.iter().any(|s| !s.value.doors.is_empty()));
    let states: BTreeSet<&str> = parsed
        .buildings
        .iter()
        .flat_map(|b| {
            b.scenes
                .iter()
                .flat_map(|s| s.value.state.keys().map(String::as_str))
        })
        .collect();
    for s in &parsed.skills {
        let sk = &s.value;
        let prim = PrimitiveKind::from_name(&sk.executor.primitive.value);
        let uses = |k: GeneratorKind| sk.parameters.values().any(|p| kind(p) == Some(k));
        let why = if (prim == Some(PrimitiveKind::PressButton) || uses(GeneratorKind::Floors))
            && !any_elevator
        {
            Some("it presses elevator buttons, but no building has an elevator")
        } else if uses(GeneratorKind::Landmarks) && !any_landmark {
            Some("it chooses landmarks, but no building has any")
        } else if prim == Some(PrimitiveKind::OpenDoor) && !any_door {
            Some("it opens doors, but no scene has a door")
        } else if prim == Some(PrimitiveKind::SetState) {
            let key = sk
                .executor
                .args
                .get("key")
                .map(|k| k.value.as_str())
                .unwrap_or_default();
            (!key.contains("{{") && !states.contains(key))
                .then_some("its set_state key is declared by no scene")
        } else {
            None
        };
        if let Some(why) = why {
            diags.push(
                Diagnostic::warning(
                    codes::SKILL_UNUSABLE,
                    &s.file,
                    pos(&sk.name),
                    format!("no task could use skill `{}`: {why}", sk.name.value),
                )
                .hint("add what it needs to a building or scene, or remove the skill"),
            );
        }
    }
}

/// The generator a parsed parameter names, when the engine has one of that name.
fn kind(p: &Parameter) -> Option<GeneratorKind> {
    GeneratorKind::from_name(&p.generator.value)
}
