//! Builds the [`PrimitiveCall`] of a skill from its executor binding (`executor:` in skills.d),
//! following the primitive's contract in `bumble_bundle::registry::PRIMITIVES` — the same
//! contract lint checks skills against. An argument written exactly `{{ p }}`, where `p`'s
//! generator is one the argument accepts, takes the chosen candidate itself (an object, a
//! landmark pose, a move); any other argument is a template rendered to text over the chosen
//! candidates' fields (`light.{{ room.landmark }}`; `{{ room }}` alone renders the generator's
//! display field, e.g. the landmark id).

use crate::generators::{Binding, Candidate};
use bumble_bundle::model::Skill;
use bumble_bundle::registry::{self, ArgSource, TextArg};
use bumble_core::{ButtonAction, PrimitiveCall, Side, Target};
use minijinja::Value;
use minijinja::value::{Enumerator, Object, ObjectRepr};
use std::collections::BTreeMap;
use std::sync::Arc;

pub use bumble_bundle::registry::sole_variable;

/// An argument's value: a parameter's binding, or a rendered string.
#[derive(Debug, Clone)]
enum Arg<'a> {
    Param(&'a str, &'a Binding),
    Text(String),
}

/// A chosen candidate as an executor template sees it: the fields the registry declares for
/// its generator (taken from the payload), rendering as its display field.
#[derive(Debug)]
struct CandidateValue {
    fields: BTreeMap<&'static str, Value>,
    display: Value,
}

impl Object for CandidateValue {
    fn repr(self: &Arc<Self>) -> ObjectRepr {
        ObjectRepr::Map
    }

    fn get_value(self: &Arc<Self>, key: &Value) -> Option<Value> {
        key.as_str().and_then(|k| self.fields.get(k).cloned())
    }

    fn enumerate(self: &Arc<Self>) -> Enumerator {
        let keys: Vec<Value> = self.fields.keys().map(|k| Value::from(*k)).collect();
        Enumerator::Iter(Box::new(keys.into_iter()))
    }

    fn render(self: &Arc<Self>, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        std::fmt::Display::fmt(&self.display, f)
    }
}

/// What the executor template sees of candidate `c` of a parameter using generator `generator`.
pub fn candidate_fields(generator: &str, c: &Candidate) -> BTreeMap<&'static str, Value> {
    let mut fields = BTreeMap::new();
    fields.insert("mark", Value::from(c.id.clone()));
    fields.insert("explanation", Value::from(c.explanation.clone()));
    if let Some(info) = registry::generator(generator) {
        for f in info.fields {
            let v = c
                .payload
                .get(f.name)
                .map(|v| Value::from(minijinja::value::Serde(v)))
                .unwrap_or(Value::from(()));
            fields.insert(f.name, v);
        }
    }
    fields
}

fn candidate_value(generator: &str, c: &Candidate) -> Value {
    let fields = candidate_fields(generator, c);
    let display = registry::generator(generator)
        .and_then(|g| fields.get(g.display).cloned())
        .unwrap_or_else(|| Value::from(c.id.clone()));
    Value::from_object(CandidateValue { fields, display })
}

fn args<'a>(
    skill: &'a Skill,
    chosen: &'a BTreeMap<String, Candidate>,
) -> Result<BTreeMap<&'a str, Arg<'a>>, String> {
    let prim = skill.executor.primitive.value.as_str();
    let Some(info) = registry::primitive(prim) else {
        return Err(format!(
            "skill `{}` uses primitive `{prim}`, which this engine does not have",
            skill.name.value
        ));
    };
    let generator_of = |p: &str| {
        skill
            .parameters
            .get(p)
            .map(|param| param.generator.value.as_str())
    };
    let mut ctx: BTreeMap<&str, Value> = BTreeMap::new();
    for (k, c) in chosen {
        if let Some(g) = generator_of(k) {
            ctx.insert(k.as_str(), candidate_value(g, c));
        }
    }
    let env = registry::template_env();
    let mut out = BTreeMap::new();
    for (name, tmpl) in &skill.executor.args {
        let Some(arg_info) = info.arg(name) else {
            return Err(format!("primitive `{prim}` has no argument `{name}`"));
        };
        let tmpl = tmpl.value.as_str();
        let arg = match registry::classify_arg(prim, arg_info, tmpl, generator_of)? {
            ArgSource::Candidate(p) => match chosen.get(p) {
                Some(c) => Arg::Param(p, &c.binding),
                None => {
                    return Err(format!(
                        "executor argument `{name}` names parameter `{p}`, which has no chosen value"
                    ));
                }
            },
            ArgSource::Text => {
                let text = env.render_str(tmpl, &ctx).map_err(|e| {
                    format!(
                        "executor argument `{name}` of skill `{}`: {e}",
                        skill.name.value
                    )
                })?;
                if let TextArg::OneOf(words) = arg_info.text
                    && !words.contains(&text.trim())
                {
                    return Err(format!(
                        "argument `{name}` of `{prim}` must be {}, got `{text}`",
                        arg_info.accepts()
                    ));
                }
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
    use bumble_geom::Pose2;
    use serde_json::json;

    fn skill(yaml: &str) -> Skill {
        bumble_bundle::load::parse_yaml("skills.d/t.yaml", yaml, "skill").expect("skill parses")
    }

    fn landmark(letter: &str, id: &str) -> Candidate {
        Candidate {
            id: letter.into(),
            explanation: format!("landmark {letter}"),
            payload: json!({"landmark": id, "floor": 1, "pose": [1.0, 2.0, 0.0]}),
            distance_m: None,
            feasible: true,
            binding: Binding::Landmark {
                id: id.into(),
                floor: 1,
                pose: Pose2::new(1.0, 2.0, 0.0),
            },
        }
    }

    #[test]
    fn sole_variable_only_for_plain_references() {
        assert_eq!(sole_variable("{{ object }}"), Some("object"));
        assert_eq!(sole_variable("{{object}}"), Some("object"));
        assert_eq!(sole_variable("call"), None);
        assert_eq!(sole_variable("{{ a }}-{{ b }}"), None);
        assert_eq!(sole_variable("{{ a | upper }}"), None);
    }

    /// Regression: `key: "light.{{ room }}"` wrote the tile letter (`light.C`) and
    /// `{{ room.landmark }}` failed at run time although lint accepted it.
    #[test]
    fn text_arguments_render_candidate_fields_not_ids() {
        let s = skill(
            "name: light_on\ndescription: d\nparameters:\n  room: { generator: landmarks }\n\
             executor:\n  primitive: set_state\n  args:\n    key: \"light.{{ room }}\"\n    \
             value: \"on at floor {{ room.floor }} ({{ room.landmark }}, tile {{ room.mark }})\"\n",
        );
        let chosen = BTreeMap::from([("room".to_string(), landmark("C", "kitchen_1"))]);
        match build_call(&s, &chosen) {
            Ok(PrimitiveCall::SetState { key, value }) => {
                assert_eq!(key, "light.kitchen_1");
                assert_eq!(value, "on at floor 1 (kitchen_1, tile C)");
            }
            other => panic!("expected set_state, got {other:?}"),
        }
    }

    #[test]
    fn a_landmark_fills_navigate_to_pose_with_its_pose() {
        let s = skill(
            "name: go\ndescription: d\nparameters:\n  landmark: { generator: landmarks }\n\
             executor: { primitive: navigate_to_pose, args: { target: \"{{ landmark }}\" } }\n",
        );
        let chosen = BTreeMap::from([("landmark".to_string(), landmark("A", "lobby_1"))]);
        match build_call(&s, &chosen) {
            Ok(PrimitiveCall::NavigateToPose {
                landmark, floor, ..
            }) => {
                assert_eq!(landmark.as_deref(), Some("lobby_1"));
                assert_eq!(floor, 1);
            }
            other => panic!("expected navigate_to_pose, got {other:?}"),
        }
    }

    /// The executor refuses exactly what lint refuses (one contract, `registry::classify_arg`).
    #[test]
    fn the_executor_refuses_what_lint_refuses() {
        let floors = skill(
            "name: go\ndescription: d\nparameters:\n  floor: { generator: floors }\n\
             executor: { primitive: navigate_to_pose, args: { target: \"{{ floor }}\" } }\n",
        );
        let chosen = BTreeMap::from([(
            "floor".to_string(),
            Candidate {
                id: "2".into(),
                explanation: "floor 2".into(),
                payload: json!({"floor": 2}),
                distance_m: None,
                feasible: true,
                binding: Binding::Floor(2),
            },
        )]);
        let err = build_call(&floors, &chosen).expect_err("floors cannot fill a target");
        assert!(err.contains("takes a `landmarks` parameter"), "{err}");
        let toggle = skill(
            "name: t\ndescription: d\nparameters:\n  button: { generator: segments, query: buttons }\n\
             executor: { primitive: press_button, args: { button: \"{{ button }}\", action: toggle } }\n",
        );
        let err = build_call(&toggle, &BTreeMap::new()).expect_err("toggle is not an action");
        assert!(
            err.contains("must be one of `call`, `ride`, got `toggle`"),
            "{err}"
        );
    }
}
