//! What the model is told agrees with itself and with the robot:
//! - a variant that sends no images (`images: false`, `inner_monologue`) is never told about
//!   images: the skills' text-only wording (`text_only:`, `description_text_only:`) and every
//!   template such a variant renders — rendered with a sample context of that variant — must
//!   not mention an image, a picture, a photo, an arrow or an attachment (W012);
//! - the distances a skill's description states (`up to 3 m away`, `by 0.3 meters`) are limits
//!   the skill really has: its guards, its generators' steps, the robot's arm reach or push
//!   range for its primitive (W013).

use crate::diag::{Diagnostic, Pos, codes, find_key};
use crate::load::Parsed;
use crate::model::{RobotSettings, Skill};
use crate::registry::{self, PrimitiveKind};
use crate::spec::{GeneratorSpec, SkillSpec};
use serde_json::{Value, json};

/// Words that speak of an image to a model that receives none.
const IMAGE_WORDS: &[&str] = &[
    "image",
    "images",
    "picture",
    "pictures",
    "photo",
    "photos",
    "photograph",
    "photographs",
    "attached",
    "arrow",
    "arrows",
];

/// The first image word of `text`, if any.
pub(crate) fn image_word(text: &str) -> Option<String> {
    text.split(|c: char| !c.is_alphanumeric())
        .map(str::to_lowercase)
        .find(|w| IMAGE_WORDS.contains(&w.as_str()))
}

/// Runs both checks.
pub(crate) fn check_wording(
    parsed: &Parsed,
    sources: &crate::diag::Sources,
    diags: &mut Vec<Diagnostic>,
) {
    check_text_only(parsed, sources, diags);
    check_limits(parsed, sources, diags);
}

fn pos_of(sources: &crate::diag::Sources, file: &str, key: &str, from: u64) -> Pos {
    find_key(sources.get(file).map(String::as_str), key, from).map_or(Pos::FILE, |(_, p)| p)
}

fn check_text_only(parsed: &Parsed, sources: &crate::diag::Sources, diags: &mut Vec<Diagnostic>) {
    let Some(manifest) = &parsed.manifest else {
        return;
    };
    let text_only: Vec<(&String, &crate::model::Variant)> = manifest
        .value
        .variants
        .iter()
        .filter(|(_, v)| v.images == Some(false))
        .collect();
    if text_only.is_empty() {
        return;
    }
    let names = text_only
        .iter()
        .map(|(n, _)| format!("`{n}`"))
        .collect::<Vec<_>>()
        .join(", ");
    let specs: Vec<(&crate::load::FromFile<Skill>, SkillSpec)> = parsed
        .skills
        .iter()
        .filter_map(|s| SkillSpec::from_model(&s.value).ok().map(|spec| (s, spec)))
        .collect();
    // the skills' own text-only wording, pointed at in their files
    for (s, spec) in &specs {
        let mut said: Vec<(&str, &str, String)> = vec![
            (
                "arguments",
                "text_only.arguments",
                spec.arguments_text_only.clone(),
            ),
            (
                "description",
                "text_only.description",
                spec.description_text_only.clone(),
            ),
        ];
        for (pname, p) in &spec.parameters {
            if let Some(d) = &p.description_text_only {
                said.push((
                    "description",
                    "description_text_only",
                    format!("{pname}\u{0}{d}"),
                ));
            }
        }
        for (key, fix, text) in said {
            let (param, text) = match text.split_once('\u{0}') {
                Some((p, t)) => (Some(p.to_string()), t.to_string()),
                None => (None, text),
            };
            let Some(word) = image_word(&text) else {
                continue;
            };
            let from = param
                .as_deref()
                .and_then(|p| find_key(sources.get(&s.file).map(String::as_str), p, 0))
                .map_or(0, |(l, _)| l);
            let what = match &param {
                Some(p) => format!("parameter `{p}`'s description"),
                None => format!("the {key}"),
            };
            diags.push(
                Diagnostic::warning(
                    codes::TEXT_ONLY_MENTIONS_IMAGE,
                    &s.file,
                    pos_of(sources, &s.file, key, from),
                    format!(
                        "variant(s) {names} send no images, but {what} of skill `{}` they show says `{word}`",
                        spec.name
                    ),
                )
                .hint(format!(
                    "give a text-only wording without images: `{fix}:` (a model without images reads it instead)"
                )),
            );
        }
    }
    // every template a text-only variant renders, with the skills' texts left out
    let Ok(mut env) = registry::prompt_env() else {
        return;
    };
    for (name, src) in &parsed.templates {
        if env.add_template_owned(name.clone(), src.clone()).is_err() {
            return; // a syntax error: E030 says so
        }
    }
    let (variant, v) = text_only[0];
    let set_of_marks = v.set_of_marks.unwrap_or(true);
    let chain_of_thought = v.chain_of_thought.unwrap_or(true);
    let mut rendered: Vec<(String, String)> = Vec::new();
    let stage1 = stage1_sample(&specs, set_of_marks, chain_of_thought);
    for t in [registry::SYSTEM_TEMPLATE, registry::STAGE1_TEMPLATE] {
        if let Ok(tmpl) = env.get_template(t)
            && let Ok(text) = tmpl.render(minijinja::Value::from(minijinja::value::Serde(&stage1)))
        {
            rendered.push((t.to_string(), text));
        }
    }
    for (_, spec) in &specs {
        for (pname, p) in &spec.parameters {
            let ctx = param_sample(spec, pname, p, set_of_marks, chain_of_thought);
            if let Ok(tmpl) = env.get_template(&p.template)
                && let Ok(text) = tmpl.render(minijinja::Value::from(minijinja::value::Serde(&ctx)))
                && !rendered.iter().any(|(n, _)| n == &p.template)
            {
                rendered.push((p.template.clone(), text));
            }
        }
    }
    for (template, text) in rendered {
        let Some(word) = image_word(&text) else {
            continue;
        };
        // where the word is written: the template itself or a template it includes
        let mut files = vec![template.clone()];
        let mut i = 0;
        while i < files.len() && i < 32 {
            if let Some(src) = parsed.templates.get(&files[i]) {
                for inc in super::included_templates(src) {
                    if !files.contains(&inc) {
                        files.push(inc);
                    }
                }
            }
            i += 1;
        }
        let at = files.iter().find_map(|f| {
            let src = parsed.templates.get(f)?;
            let line = src
                .lines()
                .position(|l| image_word(&literal_text(l)).as_deref() == Some(&word))?;
            Some((f.clone(), Pos::new(line as u64 + 1, 1)))
        });
        let (file, pos) = at.unwrap_or((template.clone(), Pos::FILE));
        diags.push(
            Diagnostic::warning(
                codes::TEXT_ONLY_MENTIONS_IMAGE,
                format!("prompts.d/{file}"),
                pos,
                format!(
                    "variant `{variant}` sends no images, but its rendered `{template}` says `{word}`{}",
                    if text_only.len() > 1 {
                        format!(" (and so would {names})")
                    } else {
                        String::new()
                    }
                ),
            )
            .hint("put that text under `{% if images %}`, or say it without images"),
        );
    }
}

/// A template line without its `{{ … }}`, `{% … %}` and `{# … #}` blocks: the text it writes.
fn literal_text(line: &str) -> String {
    let mut out = String::new();
    let mut rest = line;
    while let Some(open) = rest.find('{') {
        let close = match rest[open + 1..].chars().next() {
            Some('{') => "}}",
            Some('%') => "%}",
            Some('#') => "#}",
            _ => {
                out.push_str(&rest[..=open]);
                rest = &rest[open + 1..];
                continue;
            }
        };
        out.push_str(&rest[..open]);
        match rest[open..].find(close) {
            Some(end) => rest = &rest[open + end + 2..],
            None => return out,
        }
    }
    out.push_str(rest);
    out
}

/// A stage-1 context of a text-only variant, the skills' texts as placeholders.
fn stage1_sample(
    specs: &[(&crate::load::FromFile<Skill>, SkillSpec)],
    set_of_marks: bool,
    chain_of_thought: bool,
) -> Value {
    let mut ctx = common_sample(set_of_marks, chain_of_thought);
    ctx["skills"] = Value::Array(
        specs
            .iter()
            .map(|(_, s)| json!({"name": s.name, "arguments": "(arguments)", "description": "(description)"}))
            .collect(),
    );
    ctx["marks"] = json!([{"id": "1", "distance_m": 1.25, "label": "object", "text": null}]);
    ctx["history"] = json!([
        {"step": 1, "subtask": "(subtask)", "skill": "(skill)", "params": {"p": "(value)"},
         "success": false, "reason": "(reason)", "image": null},
        {"step": 2, "subtask": "(subtask)", "skill": "(skill)", "params": {},
         "success": true, "reason": null, "image": null}
    ]);
    ctx["history_omitted"] = json!(1);
    ctx["max_steps"] = json!(40);
    ctx
}

/// A stage-2 context of a text-only variant for parameter `pname` of `spec`.
fn param_sample(
    spec: &SkillSpec,
    pname: &str,
    p: &crate::spec::ParamSpec,
    set_of_marks: bool,
    chain_of_thought: bool,
) -> Value {
    let mut ctx = common_sample(set_of_marks, chain_of_thought);
    ctx["subtask"] = json!("(subtask)");
    ctx["skill"] =
        json!({"name": spec.name, "arguments": "(arguments)", "description": "(description)"});
    let of = match &p.generator {
        GeneratorSpec::PushDirections { of, .. } => Some(of.clone()),
        _ => None,
    };
    ctx["parameter"] = json!({"name": pname, "generator": p.kind().name(), "description": "(description)", "of": of});
    ctx["candidates"] = json!([
        {"id": "1", "explanation": "(explanation)", "distance_m": 1.25, "feasible": true},
        {"id": "2", "explanation": "(explanation)", "distance_m": null, "feasible": false}
    ]);
    ctx["chosen"] = json!({"earlier": "(explanation)"});
    ctx
}

/// The variables every stage shares, as a text-only variant has them.
fn common_sample(set_of_marks: bool, chain_of_thought: bool) -> Value {
    let mut ctx = json!({
        "instruction": "(instruction)",
        "robot": {"building": "b", "floor": 1, "floor_name": "Ground floor", "nearest_landmark": "l",
                  "pose": {"x_m": 1.0, "y_m": 2.0, "yaw_rad": 0.5}, "holding": false, "in_elevator": null},
        "building": {"name": "b", "description": "(building)", "floors": [
            {"id": 1, "name": "Ground floor", "description": "(floor)",
             "rooms": [{"name": "kitchen", "description": "(room)"}, {"name": "lobby", "description": null}]}]},
        "chain_of_thought": chain_of_thought,
        "images": false,
        "set_of_marks": set_of_marks,
        "scene_description": "(scene description)",
        "lessons": [{"lesson": "(lesson)", "wrong": "1", "correct": "2", "instruction": "(instruction)", "subtask": null}],
        "step": 2,
        "cache_break": "",
    });
    // any variable the registry lists that the sample does not give yet (a new one) is empty
    if let Some(o) = ctx.as_object_mut() {
        for v in registry::Stage::Parameter
            .context()
            .iter()
            .chain(registry::Stage::SkillSelection.context())
        {
            o.entry(v.name).or_insert(Value::String(String::new()));
        }
    }
    ctx
}

/// The distances (metres) a text states: `3 m`, `0.3 meters`, `2-3m` (both ends), `50 cm`.
pub(crate) fn stated_distances_m(text: &str) -> Vec<f64> {
    let chars: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    let number = |i: &mut usize| -> Option<f64> {
        let start = *i;
        while *i < chars.len() && (chars[*i].is_ascii_digit() || chars[*i] == '.') {
            *i += 1;
        }
        let s: String = chars[start..*i].iter().collect();
        let s = s.trim_end_matches('.');
        s.parse::<f64>().ok()
    };
    while i < chars.len() {
        let boundary = i == 0 || !(chars[i - 1].is_alphanumeric() || chars[i - 1] == '.');
        if !(chars[i].is_ascii_digit() && boundary) {
            i += 1;
            continue;
        }
        let Some(a) = number(&mut i) else {
            i += 1;
            continue;
        };
        let mut values = vec![a];
        // a range: `2-3`, `2 – 3`, `2 to 3`
        let mut j = i;
        while j < chars.len() && chars[j] == ' ' {
            j += 1;
        }
        let rest: String = chars[j..chars.len().min(j + 3)].iter().collect();
        let dash = chars.get(j).is_some_and(|c| matches!(c, '-' | '–'));
        let to = rest.starts_with("to ");
        if dash || to {
            let mut k = j + if dash { 1 } else { 3 };
            while k < chars.len() && chars[k] == ' ' {
                k += 1;
            }
            if chars.get(k).is_some_and(char::is_ascii_digit) {
                let mut kk = k;
                if let Some(b) = number(&mut kk) {
                    values.push(b);
                    i = kk;
                }
            }
        }
        let mut u = i;
        while u < chars.len() && chars[u] == ' ' {
            u += 1;
        }
        let unit: String = chars[u..]
            .iter()
            .take_while(|c| c.is_alphabetic())
            .collect::<String>()
            .to_lowercase();
        let scale = match unit.as_str() {
            "m" | "meter" | "meters" | "metre" | "metres" => Some(1.0),
            "cm" | "centimeter" | "centimeters" | "centimetre" | "centimetres" => Some(0.01),
            _ => None,
        };
        if let Some(k) = scale {
            out.extend(values.into_iter().map(|v| v * k));
        }
    }
    out
}

/// The distance limits a skill has, with where each comes from.
fn limits(spec: &SkillSpec, robot: &RobotSettings) -> Vec<(f64, String)> {
    let mut out = Vec::new();
    if let Some(m) = spec.guards.max_distance_m {
        out.push((m, format!("guards.max_distance_m {m} m")));
    }
    if let Some(m) = spec.guards.min_distance_m {
        out.push((m, format!("guards.min_distance_m {m} m")));
    }
    for (pname, p) in &spec.parameters {
        match &p.generator {
            GeneratorSpec::BaseOffsets { step_m, .. }
            | GeneratorSpec::PushDirections { step_m, .. } => {
                out.push((*step_m, format!("{pname}.step_m {step_m} m")));
            }
            _ => {}
        }
    }
    match spec.executor.kind() {
        PrimitiveKind::Pick => out.push((
            robot.arm_reach_m,
            format!("robot.arm_reach_m {} m", robot.arm_reach_m),
        )),
        PrimitiveKind::Push => out.push((
            robot.push_range_m,
            format!("robot.push_range_m {} m", robot.push_range_m),
        )),
        _ => {}
    }
    out
}

fn check_limits(parsed: &Parsed, sources: &crate::diag::Sources, diags: &mut Vec<Diagnostic>) {
    let robot = parsed
        .manifest
        .as_ref()
        .map(|m| m.value.robot.clone())
        .unwrap_or_default();
    for s in &parsed.skills {
        let Ok(spec) = SkillSpec::from_model(&s.value) else {
            continue;
        };
        let have = limits(&spec, &robot);
        let mut texts: Vec<(&str, &str)> = Vec::new();
        for (key, text) in [
            ("description", spec.description.as_str()),
            ("arguments", spec.arguments.as_str()),
            ("description", spec.description_text_only.as_str()),
            ("arguments", spec.arguments_text_only.as_str()),
        ] {
            if !texts.iter().any(|(_, t)| *t == text) {
                texts.push((key, text));
            }
        }
        for (key, text) in texts {
            for d in stated_distances_m(text) {
                if have.iter().any(|(m, _)| (m - d).abs() <= 0.011) {
                    continue;
                }
                let known = if have.is_empty() {
                    "it has no distance limit lint knows of".to_string()
                } else {
                    format!(
                        "its limits are {}",
                        have.iter()
                            .map(|(_, w)| w.clone())
                            .collect::<Vec<_>>()
                            .join(", ")
                    )
                };
                diags.push(
                    Diagnostic::warning(
                        codes::SKILL_LIMIT_MISMATCH,
                        &s.file,
                        pos_of(sources, &s.file, key, 0),
                        format!(
                            "skill `{}` tells the model {d} m, but {known}",
                            spec.name
                        ),
                    )
                    .hint("state the distances the skill really has (or change the guard, the step or bumble.yaml robot:)"),
                );
                break;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances_in_words() {
        assert_eq!(
            stated_distances_m("objects that are 2-3m away"),
            vec![2.0, 3.0]
        );
        assert_eq!(stated_distances_m("by 0.3 meters, w.r.t."), vec![0.3]);
        assert_eq!(stated_distances_m("up to 3 m away; 50 cm"), vec![3.0, 0.5]);
        assert_eq!(stated_distances_m("2 to 3 metres"), vec![2.0, 3.0]);
        assert_eq!(
            stated_distances_m("floor 2, B2, 3 chairs"),
            Vec::<f64>::new()
        );
        assert_eq!(
            stated_distances_m("reach (0.7 m from the base)."),
            vec![0.7]
        );
    }

    #[test]
    fn image_words() {
        assert_eq!(
            image_word("Selected landmark image from"),
            Some("image".into())
        );
        assert_eq!(
            image_word("[image of step 2 attached]"),
            Some("image".into())
        );
        assert_eq!(image_word("each arrow ends"), Some("arrow".into()));
        assert_eq!(image_word("the imaginary view"), None);
    }
}
