//! Builds the [`PrimitiveCall`] of a skill from its executor binding (`executor:` in skills.d).
//! An argument written exactly `{{ p }}` takes parameter `p`'s chosen candidate (its typed
//! binding: target, pose, direction, side, floor); any other argument is a template over the
//! parameters' candidate ids rendered to a string (e.g. `action: call`).

use crate::generators::{Binding, Candidate};
use bumble_bundle::model::Skill;
use bumble_core::{ButtonAction, PrimitiveCall, Side, Target};
use std::collections::BTreeMap;

/// An argument's value: a parameter's binding, or a rendered string.
#[derive(Debug, Clone)]
enum Arg<'a> {
    Param(&'a str, &'a Binding),
    Text(String),
}

/// `p` when `template` is exactly `{{ p }}` (whitespace inside the braces allowed).
pub fn sole_variable(template: &str) -> Option<&str> {
    let inner = template
        .trim()
        .strip_prefix("{{")?
        .strip_suffix("}}")?
        .trim();
    (!inner.is_empty() && inner.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'))
        .then_some(inner)
}

fn args<'a>(
    skill: &'a Skill,
    chosen: &'a BTreeMap<String, Candidate>,
) -> Result<BTreeMap<&'a str, Arg<'a>>, String> {
    let mut out = BTreeMap::new();
    let ids: BTreeMap<&str, &str> = chosen
        .iter()
        .map(|(k, c)| (k.as_str(), c.id.as_str()))
        .collect();
    for (name, tmpl) in &skill.executor.args {
        let tmpl = tmpl.value.as_str();
        let arg = match sole_variable(tmpl) {
            Some(p) => match chosen.get(p) {
                Some(c) => Arg::Param(p, &c.binding),
                None => {
                    return Err(format!(
                        "executor argument `{name}` names parameter `{p}`, which has no chosen value"
                    ));
                }
            },
            None => {
                let mut env = minijinja::Environment::new();
                env.set_undefined_behavior(minijinja::UndefinedBehavior::Strict);
                let text = env
                    .render_str(tmpl, minijinja::Value::from(minijinja::value::Serde(&ids)))
                    .map_err(|e| {
                        format!(
                            "executor argument `{name}` of skill `{}`: {e}",
                            skill.name.value
                        )
                    })?;
                Arg::Text(text)
            }
        };
        out.insert(name.as_str(), arg);
    }
    Ok(out)
}

fn need<'a>(
    args: &'a BTreeMap<&str, Arg<'a>>,
    name: &str,
    primitive: &str,
) -> Result<&'a Arg<'a>, String> {
    args.get(name)
        .ok_or_else(|| format!("primitive `{primitive}` needs argument `{name}`"))
}

fn target(arg: &Arg<'_>, name: &str) -> Result<Target, String> {
    match arg {
        Arg::Param(_, Binding::Object { target, .. }) => Ok(target.clone()),
        Arg::Param(p, _) => Err(format!(
            "argument `{name}` needs an object, but parameter `{p}` is not a segment"
        )),
        Arg::Text(t) => Err(format!(
            "argument `{name}` needs an object parameter, got the text `{t}`"
        )),
    }
}

fn text(arg: &Arg<'_>) -> String {
    match arg {
        Arg::Param(_, b) => b.as_text(),
        Arg::Text(t) => t.clone(),
    }
}

/// The call for a skill with its chosen parameters.
pub fn build_call(
    skill: &Skill,
    chosen: &BTreeMap<String, Candidate>,
) -> Result<PrimitiveCall, String> {
    let args = args(skill, chosen)?;
    let prim = skill.executor.primitive.value.as_str();
    let call = match prim {
        "navigate_to_pose" => match need(&args, "target", prim)? {
            Arg::Param(_, Binding::Landmark { id, floor, pose }) => PrimitiveCall::NavigateToPose {
                landmark: Some(id.clone()),
                floor: *floor,
                pose: *pose,
            },
            _ => {
                return Err(
                    "argument `target` of navigate_to_pose needs a landmark parameter".into(),
                );
            }
        },
        "navigate_near" => PrimitiveCall::NavigateNear {
            target: target(need(&args, "object", prim)?, "object")?,
        },
        "move_base_relative" => match need(&args, "direction", prim)? {
            Arg::Param(
                _,
                Binding::Offset {
                    direction,
                    dx_m,
                    dy_m,
                },
            ) => PrimitiveCall::MoveBaseRelative {
                direction: direction.clone(),
                dx_m: *dx_m,
                dy_m: *dy_m,
            },
            _ => {
                return Err(
                    "argument `direction` of move_base_relative needs a base_offsets parameter"
                        .into(),
                );
            }
        },
        "pick" => PrimitiveCall::Pick {
            target: target(need(&args, "object", prim)?, "object")?,
        },
        "push" => {
            let target = target(need(&args, "object", prim)?, "object")?;
            match need(&args, "direction", prim)? {
                Arg::Param(
                    _,
                    Binding::Push {
                        direction,
                        direction_map,
                        distance_m,
                    },
                ) => PrimitiveCall::Push {
                    target,
                    direction: direction.clone(),
                    direction_map: *direction_map,
                    distance_m: *distance_m,
                },
                _ => {
                    return Err(
                        "argument `direction` of push needs a push_directions parameter".into(),
                    );
                }
            }
        }
        "open_door" => {
            let side = text(need(&args, "side", prim)?);
            let side = match side.trim().to_ascii_lowercase().as_str() {
                "left" => Side::Left,
                "right" => Side::Right,
                other => {
                    return Err(format!(
                        "argument `side` of open_door must be `left` or `right`, got `{other}`"
                    ));
                }
            };
            PrimitiveCall::OpenDoor { side }
        }
        "press_button" => {
            let target = target(need(&args, "button", prim)?, "button")?;
            let action = match args.get("action").map(text).as_deref().map(str::trim) {
                None | Some("call") => ButtonAction::Call,
                Some("ride") => ButtonAction::Ride,
                Some(other) => {
                    return Err(format!(
                        "argument `action` of press_button must be `call` or `ride`, got `{other}`"
                    ));
                }
            };
            PrimitiveCall::PressButton { target, action }
        }
        "set_state" => PrimitiveCall::SetState {
            key: text(need(&args, "key", prim)?),
            value: text(need(&args, "value", prim)?),
        },
        "done" => PrimitiveCall::Done {
            answer: args.get("answer").map(text).filter(|a| !a.is_empty()),
        },
        other => {
            return Err(format!(
                "skill `{}` uses primitive `{other}`, which this engine does not have",
                skill.name.value
            ));
        }
    };
    Ok(call)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sole_variable_only_for_plain_references() {
        assert_eq!(sole_variable("{{ object }}"), Some("object"));
        assert_eq!(sole_variable("{{object}}"), Some("object"));
        assert_eq!(sole_variable("call"), None);
        assert_eq!(sole_variable("{{ a }}-{{ b }}"), None);
        assert_eq!(sole_variable("{{ a | upper }}"), None);
    }
}
