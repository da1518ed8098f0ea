//! Skills as the engine runs them. Phase 1 parses a skill into the flat, spanned
//! [`model::Skill`], so lint can point at the exact line of every value; once phase 2 found no
//! error, each skill becomes a [`SkillSpec`]: every parameter a [`GeneratorSpec`] (one variant
//! per generator, holding its options with their defaults filled in here, once) and the executor
//! a [`PrimitiveSpec`] (one variant per primitive, each argument already classified by the
//! registry's contract, [`registry::classify_arg`]).
//!
//! Code that acts on a generator or a primitive matches these enums with no catch-all arm, so a
//! new generator or primitive is a compile error everywhere it must be handled: the agent's
//! generators and executor, the oracle, the backends.
//!
//! [`SkillSpec::from_model`] is the one conversion; lint runs it on every skill it found no
//! error in and reports a failure, so a bundle that lints clean always converts.

use crate::model::{self, FixedMark};
use crate::registry::{self, ArgSource};
pub use crate::registry::{Direction, GeneratorKind, PrimitiveKind};
use bumble_core::{ButtonAction, Side};
use indexmap::IndexMap;

/// The directions a `base_offsets` parameter offers when it names none: every way.
pub const DEFAULT_BASE_DIRECTIONS: [Direction; 4] = Direction::ALL;

/// The directions a `push_directions` parameter offers when it names none: away from the robot
/// and to either side (a push cannot pull an object back toward the robot).
pub const DEFAULT_PUSH_DIRECTIONS: [Direction; 3] =
    [Direction::Forward, Direction::Left, Direction::Right];

/// A parameter's generator with its options, typed.
#[derive(Debug, Clone, PartialEq)]
pub enum GeneratorSpec {
    /// Landmark goal images of the current floor.
    Landmarks,
    /// Perception segments for `query`.
    Segments {
        /// The perception query (`all objects`, `buttons`, `door`).
        query: String,
    },
    /// The base pose after moving `step_m` each way.
    BaseOffsets {
        /// How far each move goes.
        step_m: f64,
        /// The directions offered, in order.
        directions: Vec<Direction>,
    },
    /// Where the object of parameter `of` ends up after a push.
    PushDirections {
        /// The earlier `segments` parameter whose object is pushed.
        of: String,
        /// How far the object is pushed.
        step_m: f64,
        /// The directions offered, in order.
        directions: Vec<Direction>,
    },
    /// Marks at fixed image positions.
    FixedMarks {
        /// The marks, in order.
        marks: Vec<FixedMark>,
    },
    /// The building's floors.
    Floors,
}

impl GeneratorSpec {
    /// Which generator it is.
    pub fn kind(&self) -> GeneratorKind {
        match self {
            GeneratorSpec::Landmarks => GeneratorKind::Landmarks,
            GeneratorSpec::Segments { .. } => GeneratorKind::Segments,
            GeneratorSpec::BaseOffsets { .. } => GeneratorKind::BaseOffsets,
            GeneratorSpec::PushDirections { .. } => GeneratorKind::PushDirections,
            GeneratorSpec::FixedMarks { .. } => GeneratorKind::FixedMarks,
            GeneratorSpec::Floors => GeneratorKind::Floors,
        }
    }

    /// The perception query of a `segments` parameter.
    pub fn segments_query(&self) -> Option<&str> {
        match self {
            GeneratorSpec::Segments { query } => Some(query),
            _ => None,
        }
    }

    /// The typed spec of a parsed parameter; the error says what is wrong in lint's words
    /// (lint reports each of these problems with its place first).
    pub fn from_param(p: &model::Parameter) -> Result<GeneratorSpec, String> {
        let name = p.generator.value.as_str();
        let kind =
            GeneratorKind::from_name(name).ok_or_else(|| format!("unknown generator `{name}`"))?;
        let info = kind.info();
        for (opt, present) in p.options_given() {
            let need = info.need(opt);
            match (need, present) {
                (Some(registry::Need::Required), false) => {
                    return Err(format!("generator `{name}` needs `{opt}`"));
                }
                (None, true) => return Err(format!("generator `{name}` does not take `{opt}`")),
                _ => {}
            }
        }
        let step = || match p.step_m {
            Some(s) if s.is_finite() && s > 0.0 => Ok(s),
            other => Err(format!("step_m must be positive, got {other:?}")),
        };
        let directions = |default: &[Direction]| match &p.directions {
            None => Ok(default.to_vec()),
            Some(d) if d.is_empty() => Err("directions is empty".to_string()),
            Some(d) => Direction::parse_list(d).map_err(|n| format!("unknown direction `{n}`")),
        };
        Ok(match kind {
            GeneratorKind::Landmarks => GeneratorSpec::Landmarks,
            GeneratorKind::Segments => {
                let query = p.segments_query();
                if query.trim().is_empty() {
                    return Err("query is empty".into());
                }
                GeneratorSpec::Segments { query }
            }
            GeneratorKind::BaseOffsets => GeneratorSpec::BaseOffsets {
                step_m: step()?,
                directions: directions(&DEFAULT_BASE_DIRECTIONS)?,
            },
            GeneratorKind::PushDirections => GeneratorSpec::PushDirections {
                of: p
                    .of
                    .as_ref()
                    .map(|o| o.value.clone())
                    .ok_or("push_directions needs `of`")?,
                step_m: step()?,
                directions: directions(&DEFAULT_PUSH_DIRECTIONS)?,
            },
            GeneratorKind::FixedMarks => {
                let marks = p.marks.clone().unwrap_or_default();
                if marks.is_empty() {
                    return Err("marks is empty".into());
                }
                GeneratorSpec::FixedMarks { marks }
            }
            GeneratorKind::Floors => GeneratorSpec::Floors,
        })
    }
}

/// One parameter of a skill.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamSpec {
    /// Its generator and options.
    pub generator: GeneratorSpec,
    /// What the parameter means, shown in the parameter prompt.
    pub description: Option<String>,
    /// What it means to a model that sees no images (`description_text_only`, else
    /// `description`).
    pub description_text_only: Option<String>,
    /// The prompt template asking for it (relative to `prompts.d/`): the parameter's `prompt`,
    /// else the skill's, else the generator's default.
    pub template: String,
}

impl ParamSpec {
    /// Which generator it uses.
    pub fn kind(&self) -> GeneratorKind {
        self.generator.kind()
    }
}

/// A primitive argument that is either a parameter's chosen candidate or a fixed word.
#[derive(Debug, Clone, PartialEq)]
pub enum Choice<T> {
    /// The chosen candidate of this parameter.
    Parameter(String),
    /// A value written in the skill.
    Fixed(T),
}

/// A skill's executor, typed: the primitive and where each argument comes from. A `String`
/// named after a candidate (`object`, `target`) is the parameter whose chosen candidate fills
/// it; `key`, `value` and `answer` are templates over the chosen candidates' fields.
#[derive(Debug, Clone, PartialEq)]
pub enum PrimitiveSpec {
    /// Drive to the landmark chosen for parameter `target` (a `landmarks` parameter).
    NavigateToPose {
        /// The `landmarks` parameter.
        target: String,
    },
    /// Drive next to the object of parameter `object` (a `segments` parameter).
    NavigateNear {
        /// The `segments` parameter.
        object: String,
    },
    /// The move chosen for parameter `direction` (a `base_offsets` parameter).
    MoveBaseRelative {
        /// The `base_offsets` parameter.
        direction: String,
    },
    /// Grasp the object of parameter `object`.
    Pick {
        /// The `segments` parameter.
        object: String,
    },
    /// Push the object of `object` the way chosen for `direction`.
    Push {
        /// The `segments` parameter.
        object: String,
        /// The `push_directions` parameter.
        direction: String,
    },
    /// Push a door open on a side.
    OpenDoor {
        /// A `fixed_marks` parameter whose mark ids are `left` / `right`, or a fixed side.
        side: Choice<Side>,
    },
    /// Press the button of parameter `button`.
    PressButton {
        /// The `segments` parameter.
        button: String,
        /// Call the elevator or ride it.
        action: ButtonAction,
    },
    /// Set a scene state.
    SetState {
        /// The state's name (a template).
        key: String,
        /// Its new value (a template).
        value: String,
    },
    /// End the trial.
    Done {
        /// A final answer (a template), if given.
        answer: Option<String>,
    },
}

impl PrimitiveSpec {
    /// Which primitive it is.
    pub fn kind(&self) -> PrimitiveKind {
        match self {
            PrimitiveSpec::NavigateToPose { .. } => PrimitiveKind::NavigateToPose,
            PrimitiveSpec::NavigateNear { .. } => PrimitiveKind::NavigateNear,
            PrimitiveSpec::MoveBaseRelative { .. } => PrimitiveKind::MoveBaseRelative,
            PrimitiveSpec::Pick { .. } => PrimitiveKind::Pick,
            PrimitiveSpec::Push { .. } => PrimitiveKind::Push,
            PrimitiveSpec::OpenDoor { .. } => PrimitiveKind::OpenDoor,
            PrimitiveSpec::PressButton { .. } => PrimitiveKind::PressButton,
            PrimitiveSpec::SetState { .. } => PrimitiveKind::SetState,
            PrimitiveSpec::Done { .. } => PrimitiveKind::Done,
        }
    }

    /// The typed executor of a parsed skill (its parameters give the generators its arguments
    /// are checked against). The error says what is wrong in lint's words.
    pub fn from_model(skill: &model::Skill) -> Result<PrimitiveSpec, String> {
        let name = skill.executor.primitive.value.as_str();
        let kind =
            PrimitiveKind::from_name(name).ok_or_else(|| format!("unknown primitive `{name}`"))?;
        let info = kind.info();
        for given in skill.executor.args.keys() {
            if info.arg(given).is_none() {
                return Err(format!("primitive `{name}` has no argument `{given}`"));
            }
        }
        let generator_of = |p: &str| {
            skill
                .parameters
                .get(p)
                .and_then(|param| GeneratorKind::from_name(&param.generator.value))
        };
        // how a given argument is filled, and its template
        let source = |arg: &str| -> Result<Option<(ArgSource<'_>, &str)>, String> {
            let Some(t) = skill.executor.args.get(arg) else {
                return Ok(None);
            };
            let info_arg = info
                .arg(arg)
                .ok_or_else(|| format!("primitive `{name}` has no argument `{arg}`"))?;
            let src = registry::classify_arg(name, info_arg, &t.value, generator_of)?;
            Ok(Some((src, t.value.as_str())))
        };
        let required = |arg: &str| {
            source(arg)?.ok_or_else(|| format!("primitive `{name}` needs argument `{arg}`"))
        };
        let candidate = |arg: &str| match required(arg)? {
            (ArgSource::Candidate(p), _) => Ok(p.to_string()),
            (ArgSource::Text, t) => Err(format!(
                "argument `{arg}` of `{name}` takes {}, got `{t}`",
                info.arg(arg).map(|a| a.accepts()).unwrap_or_default()
            )),
        };
        let text = |arg: &str| required(arg).map(|(_, t)| t.to_string());
        Ok(match kind {
            PrimitiveKind::NavigateToPose => PrimitiveSpec::NavigateToPose {
                target: candidate("target")?,
            },
            PrimitiveKind::NavigateNear => PrimitiveSpec::NavigateNear {
                object: candidate("object")?,
            },
            PrimitiveKind::MoveBaseRelative => PrimitiveSpec::MoveBaseRelative {
                direction: candidate("direction")?,
            },
            PrimitiveKind::Pick => PrimitiveSpec::Pick {
                object: candidate("object")?,
            },
            PrimitiveKind::Push => PrimitiveSpec::Push {
                object: candidate("object")?,
                direction: candidate("direction")?,
            },
            PrimitiveKind::OpenDoor => PrimitiveSpec::OpenDoor {
                side: match required("side")? {
                    (ArgSource::Candidate(p), _) => Choice::Parameter(p.to_string()),
                    (ArgSource::Text, t) => Choice::Fixed(match t.trim() {
                        "left" => Side::Left,
                        "right" => Side::Right,
                        other => {
                            return Err(format!(
                                "argument `side` of `open_door` must be `left` or `right`, got `{other}`"
                            ));
                        }
                    }),
                },
            },
            PrimitiveKind::PressButton => PrimitiveSpec::PressButton {
                button: candidate("button")?,
                action: match source("action")? {
                    None => ButtonAction::Call,
                    Some((_, t)) => match t.trim() {
                        "call" => ButtonAction::Call,
                        "ride" => ButtonAction::Ride,
                        other => {
                            return Err(format!(
                                "argument `action` of `press_button` must be `call` or `ride`, got `{other}`"
                            ));
                        }
                    },
                },
            },
            PrimitiveKind::SetState => PrimitiveSpec::SetState {
                key: text("key")?,
                value: text("value")?,
            },
            PrimitiveKind::Done => PrimitiveSpec::Done {
                answer: source("answer")?.map(|(_, t)| t.to_string()),
            },
        })
    }
}

/// A skill as the engine runs it.
#[derive(Debug, Clone, PartialEq)]
pub struct SkillSpec {
    /// The name the VLM selects.
    pub name: String,
    /// The arguments line of the skill catalogue.
    pub arguments: String,
    /// The description shown for skill selection.
    pub description: String,
    /// The arguments line for a model that sees no images (`text_only.arguments`, else
    /// `arguments`).
    pub arguments_text_only: String,
    /// The description for a model that sees no images (`text_only.description`, else
    /// `description`).
    pub description_text_only: String,
    /// Parameters in the order they are asked for.
    pub parameters: IndexMap<String, ParamSpec>,
    /// Guards, with `target` resolved: `guards.target`, else the first `segments` parameter.
    pub guards: model::Guards,
    /// The executor.
    pub executor: PrimitiveSpec,
}

impl SkillSpec {
    /// The typed skill of a parsed one; the error names the parameter or argument at fault.
    pub fn from_model(skill: &model::Skill) -> Result<SkillSpec, String> {
        let mut parameters = IndexMap::new();
        for (pname, p) in &skill.parameters {
            let generator =
                GeneratorSpec::from_param(p).map_err(|e| format!("parameter `{pname}`: {e}"))?;
            if let GeneratorSpec::PushDirections { of, .. } = &generator {
                let before = parameters.get(of).map(ParamSpec::kind);
                if before != Some(GeneratorKind::Segments) {
                    return Err(format!(
                        "parameter `{pname}`: `of: {of}` must name an earlier `segments` parameter"
                    ));
                }
            }
            let template = p
                .prompt
                .as_ref()
                .or(skill.prompt.as_ref())
                .map(|t| t.value.clone())
                .unwrap_or_else(|| generator.kind().info().default_template.to_string());
            parameters.insert(
                pname.clone(),
                ParamSpec {
                    generator,
                    description: p.description.as_ref().map(|d| d.trim().to_string()),
                    description_text_only: p
                        .description_text_only
                        .as_ref()
                        .or(p.description.as_ref())
                        .map(|d| d.trim().to_string()),
                    template,
                },
            );
        }
        let mut guards = skill.guards.clone();
        if guards.target.is_none() {
            guards.target = parameters
                .iter()
                .find(|(_, p)| p.kind() == GeneratorKind::Segments)
                .map(|(n, _)| n.clone());
        }
        Ok(SkillSpec {
            name: skill.name.value.clone(),
            arguments: skill.arguments.trim().to_string(),
            description: skill.description.trim().to_string(),
            arguments_text_only: skill
                .text_only
                .as_ref()
                .and_then(|t| t.arguments.as_deref())
                .unwrap_or(&skill.arguments)
                .trim()
                .to_string(),
            description_text_only: skill
                .text_only
                .as_ref()
                .and_then(|t| t.description.as_deref())
                .unwrap_or(&skill.description)
                .trim()
                .to_string(),
            executor: PrimitiveSpec::from_model(skill)?,
            parameters,
            guards,
        })
    }

    /// The first parameter using this generator.
    pub fn parameter_of(&self, kind: GeneratorKind) -> Option<(&str, &ParamSpec)> {
        self.parameters
            .iter()
            .find(|(_, p)| p.kind() == kind)
            .map(|(n, p)| (n.as_str(), p))
    }

    /// Whether some parameter uses this generator.
    pub fn uses(&self, kind: GeneratorKind) -> bool {
        self.parameter_of(kind).is_some()
    }

    /// The generator of parameter `name`.
    pub fn generator_of(&self, name: &str) -> Option<GeneratorKind> {
        self.parameters.get(name).map(ParamSpec::kind)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn skill(yaml: &str) -> model::Skill {
        crate::load::parse_yaml("skills.d/t.yaml", yaml, "skill").expect("skill parses")
    }

    #[test]
    fn kinds_and_the_registry_agree_in_order_and_number() {
        assert_eq!(GeneratorKind::ALL.len(), registry::GENERATORS.len());
        assert_eq!(PrimitiveKind::ALL.len(), registry::PRIMITIVES.len());
        for k in GeneratorKind::ALL {
            assert_eq!(GeneratorKind::from_name(k.name()), Some(k));
        }
        for k in PrimitiveKind::ALL {
            assert_eq!(PrimitiveKind::from_name(k.name()), Some(k));
        }
        for d in Direction::ALL {
            assert_eq!(Direction::from_name(d.name()), Some(d));
            let (x, y) = d.base_xy();
            let a = d.yaw_offset_rad();
            assert!((a.cos() - x).abs() < 1e-12 && (a.sin() - y).abs() < 1e-12);
        }
    }

    /// Regression: without `directions:` the oracle assumed forward/left/right while the loop
    /// offered four; the default now lives here, once.
    #[test]
    fn push_directions_default_once_in_the_spec() {
        let s = skill(
            "name: push\ndescription: d\nparameters:\n  object: { generator: segments, query: all objects }\n  \
             direction: { generator: push_directions, of: object, step_m: 0.5 }\n\
             executor: { primitive: push, args: { object: \"{{ object }}\", direction: \"{{ direction }}\" } }\n",
        );
        let spec = SkillSpec::from_model(&s).expect("converts");
        assert_eq!(
            spec.parameters["direction"].generator,
            GeneratorSpec::PushDirections {
                of: "object".into(),
                step_m: 0.5,
                directions: DEFAULT_PUSH_DIRECTIONS.to_vec(),
            }
        );
        assert_eq!(
            spec.executor,
            PrimitiveSpec::Push {
                object: "object".into(),
                direction: "direction".into()
            }
        );
        assert_eq!(spec.guards.target.as_deref(), Some("object"));
        assert_eq!(spec.parameters["object"].template, "params/segments.j2");
    }

    #[test]
    fn executors_convert_with_their_words_and_defaults() {
        let s = skill(
            "name: call\ndescription: d\nparameters:\n  button: { generator: segments, query: buttons }\n\
             executor: { primitive: press_button, args: { button: \"{{ button }}\" } }\n",
        );
        assert_eq!(
            SkillSpec::from_model(&s).expect("converts").executor,
            PrimitiveSpec::PressButton {
                button: "button".into(),
                action: ButtonAction::Call
            }
        );
        let s = skill(
            "name: open\ndescription: d\nexecutor: { primitive: open_door, args: { side: right } }\n",
        );
        assert_eq!(
            SkillSpec::from_model(&s).expect("converts").executor,
            PrimitiveSpec::OpenDoor {
                side: Choice::Fixed(Side::Right)
            }
        );
        let s = skill(
            "name: go\ndescription: d\nparameters:\n  floor: { generator: floors }\n\
             executor: { primitive: navigate_to_pose, args: { target: \"{{ floor }}\" } }\n",
        );
        let err = SkillSpec::from_model(&s).expect_err("floors cannot fill a target");
        assert!(err.contains("takes a `landmarks` parameter"), "{err}");
    }
}
