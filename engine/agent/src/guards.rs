//! Safety guards declared per skill (`guards:` in skills.d): reach (max/min distance of the
//! target) and tags (forbid / require). A guard vetoes a call before the backend sees it; the
//! veto is a failure with its reason in short-term memory and the journal.

use crate::generators::{Binding, Candidate};
use bumble_bundle::model::Guards;
use bumble_bundle::spec::SkillSpec;
use bumble_core::FailureKind;
use std::collections::BTreeMap;

fn has_guards(g: &Guards) -> bool {
    g.max_distance_m.is_some()
        || g.min_distance_m.is_some()
        || !g.forbid_tags.is_empty()
        || !g.require_tags.is_empty()
}

/// Why a guard stopped a call.
#[derive(Debug, Clone, PartialEq)]
pub struct Veto {
    /// In words, for short-term memory and the journal.
    pub reason: String,
    /// How the outcome is recorded: [`FailureKind::DepthInvalid`] when the target's depth was
    /// invalid (a reach guard cannot tell how far it is: the paper's NaN-depth failure),
    /// otherwise [`FailureKind::Vetoed`].
    pub kind: FailureKind,
}

/// Why the call must not run, or None when the guards allow it.
pub fn veto(skill: &SkillSpec, chosen: &BTreeMap<String, Candidate>) -> Option<Veto> {
    veto_reason(skill, chosen).map(|(reason, depth)| Veto {
        reason,
        kind: if depth {
            FailureKind::DepthInvalid
        } else {
            FailureKind::Vetoed
        },
    })
}

/// The veto's words, and whether it is for invalid depth.
fn veto_reason(skill: &SkillSpec, chosen: &BTreeMap<String, Candidate>) -> Option<(String, bool)> {
    let g = &skill.guards;
    if !has_guards(g) {
        return None;
    }
    // `guards.target`, else the skill's first `segments` parameter (resolved in the spec)
    let name = skill.guards.target.as_deref()?;
    let cand = chosen.get(name)?;
    let Binding::Object { target, tags } = &cand.binding else {
        return None;
    };
    let what = format!("{} `{}` ({name})", skill.name, cand.id);
    if let Some(max) = g.max_distance_m {
        match target.distance_m {
            None => {
                return Some((
                    format!(
                        "{what}: the target's distance is unknown (no valid depth); the guard allows at most {max:.2} m"
                    ),
                    true,
                ));
            }
            Some(d) if d > max => {
                return Some((
                    format!(
                        "{what}: the target is {d:.2} m away, farther than the {max:.2} m the guard allows"
                    ),
                    false,
                ));
            }
            _ => {}
        }
    }
    if let (Some(min), Some(d)) = (g.min_distance_m, target.distance_m)
        && d < min
    {
        return Some((
            format!(
                "{what}: the target is {d:.2} m away, nearer than the {min:.2} m the guard requires"
            ),
            false,
        ));
    }
    if let Some(t) = g.forbid_tags.iter().find(|t| tags.contains(t)) {
        return Some((
            format!("{what}: the target is tagged `{t}`, which this skill must not act on"),
            false,
        ));
    }
    if let Some(t) = g.require_tags.iter().find(|t| !tags.contains(t)) {
        return Some((
            format!("{what}: the target is not tagged `{t}`, which this skill requires"),
            false,
        ));
    }
    None
}
