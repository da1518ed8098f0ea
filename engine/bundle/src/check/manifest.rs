//! `bumble.yaml` (defaults, variants, robot, the `ros2:` section) and long-term memory
//! (`memory.d/`).

use super::buildings::{check_image, resolve};
use crate::diag::{Diagnostic, Sources, codes};
use crate::diag::{find_key, known_hint, unknown, value_pos, word_pos};
use crate::fsio::Root;
use crate::load::Parsed;
use crate::model::Skill;
use std::collections::BTreeMap;
use std::path::Path;

pub(crate) fn check_memory(
    root: &Root,
    parsed: &Parsed,
    sources: &Sources,
    diags: &mut Vec<Diagnostic>,
) {
    let skills: BTreeMap<&str, &Skill> = parsed
        .skills
        .iter()
        .map(|s| (s.value.name.value.as_str(), &s.value))
        .collect();
    for m in &parsed.memory {
        let e = &m.value;
        let file = m.file.as_str();
        let text = sources.get(file).map(String::as_str);
        if e.stage != "skill_selection" && e.stage != "parameter" {
            diags.push(
                Diagnostic::error(
                    codes::MEMORY_INVALID,
                    file,
                    value_pos(text, "stage", 0),
                    format!(
                        "memory stage `{}` is neither `skill_selection` nor `parameter`",
                        e.stage
                    ),
                )
                .hint("stage: skill_selection | parameter"),
            );
        }
        match e.skill.as_deref().map(|s| (s, skills.get(s))) {
            Some((s, None)) => diags.push(unknown(
                codes::MEMORY_INVALID,
                file,
                value_pos(text, "skill", 0),
                format!("memory entry names unknown skill `{s}`"),
                s,
                "skills",
                &skills.keys().copied().collect::<Vec<_>>(),
            )),
            Some((_, Some(skill))) => {
                if let Some(p) = &e.parameter
                    && !skill.parameters.contains_key(p)
                {
                    let params: Vec<&str> = skill.parameters.keys().map(String::as_str).collect();
                    diags.push(unknown(
                        codes::MEMORY_INVALID,
                        file,
                        value_pos(text, "parameter", 0),
                        format!(
                            "memory entry names parameter `{p}`, which skill `{}` does not have",
                            skill.name.value
                        ),
                        p,
                        &format!("parameters of `{}`", skill.name.value),
                        &params,
                    ));
                }
            }
            None if e.stage == "parameter" => diags.push(
                Diagnostic::error(
                    codes::MEMORY_INVALID,
                    file,
                    value_pos(text, "stage", 0),
                    "a parameter memory entry needs `skill:` and `parameter:`",
                )
                .hint("say which skill's parameter the lesson is for"),
            ),
            None => {}
        }
        if let Some(img) = &e.image {
            let base = Path::new(file)
                .parent()
                .map(Path::to_path_buf)
                .unwrap_or_default();
            let at = value_pos(text, "image", 0);
            if let Some(rel) = resolve(root, file, at, &base, img, diags) {
                check_image(
                    root,
                    file,
                    at,
                    &rel,
                    "memory image",
                    codes::MEMORY_INVALID,
                    diags,
                );
            }
        }
    }
}

/// `providers`: the registered VLM providers (empty: not checked, see
/// [`crate::LintOptions::providers`]).
pub(crate) fn check_manifest(
    parsed: &Parsed,
    providers: &[&str],
    sources: &Sources,
    diags: &mut Vec<Diagnostic>,
) {
    let Some(m) = &parsed.manifest else { return };
    let tx = sources.get(&m.file).map(String::as_str);
    let dline = find_key(tx, "defaults", 0).map_or(0, |(l, _)| l);
    // the top-level `vlm:` section (not `defaults.vlm`)
    let vline = tx
        .and_then(|t| t.lines().position(|l| l.starts_with("vlm:")))
        .map_or(0, |i| i as u64 + 1);
    let v = &m.value;
    match crate::vlm_spec::VlmSpec::parse(&v.defaults.vlm) {
        Err(e) => diags.push(
            Diagnostic::error(
                codes::MANIFEST_REFERENCE,
                &m.file,
                value_pos(tx, "vlm", dline),
                format!("defaults.vlm: {e}"),
            )
            .hint("e.g. vlm: oracle, or vlm: openai:gpt-4o"),
        ),
        Ok(crate::vlm_spec::VlmSpec::Http { provider, .. })
            if !providers.is_empty() && !providers.contains(&provider.as_str()) =>
        {
            diags.push(unknown(
                codes::MANIFEST_REFERENCE,
                &m.file,
                value_pos(tx, "vlm", dline),
                format!(
                    "defaults.vlm `{}` names the provider `{provider}`, which bumble does not speak",
                    v.defaults.vlm
                ),
                &provider,
                "providers (besides oracle and replay:TRACE_DIR)",
                providers,
            ));
        }
        Ok(_) => {}
    }
    // `vlm.providers.NAME`: a misspelt name would be settings nobody reads
    if !providers.is_empty() {
        for name in v.vlm.providers.keys() {
            if !providers.contains(&name.as_str()) {
                let at = word_pos(tx, name, vline, crate::diag::Pos::FILE);
                diags.push(unknown(
                    codes::MANIFEST_REFERENCE,
                    &m.file,
                    at,
                    format!("vlm.providers.{name}: bumble speaks no provider `{name}`"),
                    name,
                    "providers",
                    providers,
                ));
            }
        }
    }
    if !v.variants.is_empty() && !v.variants.contains_key(&v.defaults.variant) {
        diags.push(
            Diagnostic::error(
                codes::MANIFEST_REFERENCE,
                &m.file,
                value_pos(tx, "variant", dline),
                format!(
                    "defaults.variant `{}` is not one of the variants",
                    v.defaults.variant
                ),
            )
            .hint(known_hint(
                &v.defaults.variant,
                "variants",
                &v.variants.keys().map(String::as_str).collect::<Vec<_>>(),
            )),
        );
    }
    if crate::backends::backend(&v.defaults.robot).is_none() {
        diags.push(
            Diagnostic::error(
                codes::MANIFEST_REFERENCE,
                &m.file,
                value_pos(tx, "robot", dline),
                format!("defaults.robot `{}` is not a backend", v.defaults.robot),
            )
            .hint(known_hint(
                &v.defaults.robot,
                "robot backends",
                &crate::backends::names(),
            )),
        );
    }
    if let Err(e) = v.perception.ocr_source() {
        let pline = tx
            .and_then(|t| t.lines().position(|l| l.starts_with("perception:")))
            .map_or(0, |i| i as u64 + 1);
        diags.push(
            Diagnostic::error(
                codes::MANIFEST_REFERENCE,
                &m.file,
                value_pos(tx, "ocr", pline),
                e,
            )
            .hint("ocr: off | sim | http://127.0.0.1:8766 (docs/ocr-protocol.md)"),
        );
    }
    if !(0.0..=1.0).contains(&v.perception.ocr_min_score) {
        let pline = tx
            .and_then(|t| t.lines().position(|l| l.starts_with("perception:")))
            .map_or(0, |i| i as u64 + 1);
        diags.push(
            Diagnostic::error(
                codes::WRONG_TYPE,
                &m.file,
                value_pos(tx, "ocr_min_score", pline),
                format!(
                    "perception.ocr_min_score must be in [0, 1], got {}",
                    v.perception.ocr_min_score
                ),
            )
            .hint("e.g. ocr_min_score: 0.5"),
        );
    }
    if v.defaults.max_steps == 0 {
        diags.push(
            Diagnostic::error(
                codes::WRONG_TYPE,
                &m.file,
                value_pos(tx, "max_steps", dline),
                "defaults.max_steps must be at least 1",
            )
            .hint("e.g. max_steps: 40"),
        );
    }
    if v.vlm.max_attempts == 0 {
        diags.push(
            Diagnostic::error(
                codes::WRONG_TYPE,
                &m.file,
                value_pos(tx, "max_attempts", vline),
                "vlm.max_attempts must be at least 1",
            )
            .hint("how often an invalid answer is asked again; e.g. 3"),
        );
    }
    if v.vlm.image_format != "png" && v.vlm.image_format != "jpeg" {
        diags.push(
            Diagnostic::error(
                codes::WRONG_TYPE,
                &m.file,
                value_pos(tx, "image_format", vline),
                format!(
                    "vlm.image_format `{}` is neither png nor jpeg",
                    v.vlm.image_format
                ),
            )
            .hint("image_format: png | jpeg"),
        );
    }
    for (name, p) in &v.vlm.prices {
        if !(p.input_per_mtok_usd >= 0.0 && p.output_per_mtok_usd >= 0.0) {
            diags.push(
                Diagnostic::error(
                    codes::WRONG_TYPE,
                    &m.file,
                    value_pos(tx, name, vline),
                    format!("price of `{name}` must be non-negative"),
                )
                .hint("USD per million tokens"),
            );
        }
    }
}

pub(crate) fn check_ros2(parsed: &Parsed, sources: &Sources, diags: &mut Vec<Diagnostic>) {
    let Some(m) = &parsed.manifest else { return };
    let tx = sources.get(&m.file).map(String::as_str);
    // keys are looked up inside the top-level `ros2:` section
    let rline = tx
        .and_then(|t| t.lines().position(|l| l.starts_with("ros2:")))
        .map_or(0, |i| i as u64 + 1);
    for p in crate::ros2::lint(&m.value.ros2) {
        diags.push(
            Diagnostic::error(
                codes::ROS2_SETTING,
                &m.file,
                // the enclosing keys first (`bindings:` → `pick:`), then the key in them
                value_pos(
                    tx,
                    p.key,
                    p.within.iter().fold(rline, |line, k| {
                        find_key(tx, k, line).map_or(line, |(l, _)| l)
                    }),
                ),
                p.message,
            )
            .hint(p.hint),
        );
    }
}
