//! The one list of what the engine provides: parameter generators with their options, executor
//! primitives with their arguments, and the variables each prompt stage's template receives.
//!
//! The decision loop renders templates with exactly these contexts and the linter checks every
//! template against them, so a template that lints clean never meets an undefined variable.

/// How a generator option is used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Need {
    /// Must be given.
    Required,
    /// May be given.
    Optional,
}

/// A built-in parameter generator.
#[derive(Debug, Clone, Copy)]
pub struct GeneratorInfo {
    /// The name used in `generator:`.
    pub name: &'static str,
    /// What it produces, for docs and `--help`.
    pub summary: &'static str,
    /// The options it takes (keys of the parameter besides `generator`, `description`, `prompt`).
    pub options: &'static [(&'static str, Need)],
    /// Template used when neither the parameter nor the skill names one.
    pub default_template: &'static str,
    /// What an executor argument template sees of the chosen candidate: `{{ p.FIELD }}`
    /// (besides [`CANDIDATE_FIELDS`]). The values come from the candidate's payload.
    pub fields: &'static [Field],
    /// The field `{{ p }}` alone renders to in a text argument.
    pub display: &'static str,
}

/// One field of a chosen candidate in an executor argument template.
#[derive(Debug, Clone, Copy)]
pub struct Field {
    /// Field name (`p.NAME`).
    pub name: &'static str,
    /// What it holds.
    pub doc: &'static str,
}

/// Fields every chosen candidate has in an executor argument template.
pub const CANDIDATE_FIELDS: &[Field] = &[
    Field {
        name: "mark",
        doc: "the candidate id the VLM answered (`3`, `B`, `left`, `2`)",
    },
    Field {
        name: "explanation",
        doc: "what choosing it means, as shown to the VLM",
    },
];

impl GeneratorInfo {
    /// Whether it needs or allows option `opt` (`None`: it does not take it).
    pub fn need(&self, opt: &str) -> Option<Need> {
        self.options
            .iter()
            .find(|(o, _)| *o == opt)
            .map(|(_, n)| *n)
    }

    /// Whether `{{ p.name }}` is defined for a candidate of this generator.
    pub fn has_field(&self, name: &str) -> bool {
        self.fields
            .iter()
            .chain(CANDIDATE_FIELDS)
            .any(|f| f.name == name)
    }

    /// Every field name of its candidates, own fields first.
    pub fn field_names(&self) -> Vec<&'static str> {
        self.fields
            .iter()
            .chain(CANDIDATE_FIELDS)
            .map(|f| f.name)
            .collect()
    }
}

/// Every generator the engine has, in the order of [`GeneratorKind::ALL`] (a test holds them
/// together).
pub const GENERATORS: &[GeneratorInfo] = &[
    GeneratorInfo {
        name: "landmarks",
        summary: "landmark goal images of the current floor as lettered tiles; payload: map pose",
        options: &[],
        default_template: "params/landmarks.j2",
        fields: &[
            Field {
                name: "landmark",
                doc: "the landmark id (`kitchen_1`)",
            },
            Field {
                name: "floor",
                doc: "its floor number",
            },
            Field {
                name: "pose",
                doc: "its map pose `[x, y, yaw]`",
            },
        ],
        display: "landmark",
    },
    GeneratorInfo {
        name: "segments",
        summary: "perception segments for a query (`all objects`, `buttons`, `door`) with marks",
        options: &[("query", Need::Required)],
        default_template: "params/segments.j2",
        fields: &[
            Field {
                name: "label",
                doc: "what perception calls the segment",
            },
            Field {
                name: "distance_m",
                doc: "distance from the camera (none = unknown)",
            },
            Field {
                name: "bbox",
                doc: "bounding box `[x0, y0, x1, y1]` in pixels",
            },
            Field {
                name: "centroid_map",
                doc: "3-D centroid in the map frame (none = unknown)",
            },
            Field {
                name: "frame_seq",
                doc: "the frame the segment was seen in",
            },
        ],
        display: "label",
    },
    GeneratorInfo {
        name: "base_offsets",
        summary: "the base pose after moving step_m each way, drawn as arrows (infeasible crossed)",
        options: &[("step_m", Need::Required), ("directions", Need::Optional)],
        default_template: "params/base_offsets.j2",
        fields: &[
            Field {
                name: "direction",
                doc: "the direction name (`forward`)",
            },
            Field {
                name: "dx_m",
                doc: "forward motion in the base frame",
            },
            Field {
                name: "dy_m",
                doc: "leftward motion in the base frame",
            },
            Field {
                name: "end_pose",
                doc: "the pose after the move `[x, y, yaw]`",
            },
            Field {
                name: "feasible",
                doc: "false when the map says the move is blocked",
            },
        ],
        display: "direction",
    },
    GeneratorInfo {
        name: "push_directions",
        summary: "where the object of an earlier parameter ends up after a push, drawn as arrows",
        options: &[
            ("of", Need::Required),
            ("step_m", Need::Required),
            ("directions", Need::Optional),
        ],
        default_template: "params/push_directions.j2",
        fields: &[
            Field {
                name: "direction",
                doc: "the direction name (`left`)",
            },
            Field {
                name: "distance_m",
                doc: "how far the object is pushed",
            },
            Field {
                name: "direction_map",
                doc: "unit push direction in the map frame `[dx, dy]`",
            },
            Field {
                name: "end_xy",
                doc: "where the object ends up `[x, y]`",
            },
        ],
        display: "direction",
    },
    GeneratorInfo {
        name: "fixed_marks",
        summary: "marks at fixed image positions (OpenDoor's left / right)",
        options: &[("marks", Need::Required)],
        default_template: "params/fixed_marks.j2",
        fields: &[Field {
            name: "id",
            doc: "the mark id (`left`)",
        }],
        display: "id",
    },
    GeneratorInfo {
        name: "floors",
        summary: "the floors of the building (a target floor)",
        options: &[],
        default_template: "params/floors.j2",
        fields: &[Field {
            name: "floor",
            doc: "the floor number",
        }],
        display: "floor",
    },
];

/// The generator of that name.
pub fn generator(name: &str) -> Option<&'static GeneratorInfo> {
    GeneratorKind::from_name(name).map(GeneratorKind::info)
}

/// What text an executor argument accepts besides a parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TextArg {
    /// No text: the argument must be a parameter written `{{ p }}`.
    Refused,
    /// Any text (a template over the chosen candidates' fields).
    Any,
    /// Exactly one of these words, written literally.
    OneOf(&'static [&'static str]),
}

/// One argument of a primitive: what it is, and what may fill it.
#[derive(Debug, Clone, Copy)]
pub struct ArgInfo {
    /// The key under `executor.args`.
    pub name: &'static str,
    /// Whether it must be given.
    pub need: Need,
    /// What it means.
    pub doc: &'static str,
    /// The generators whose parameter, written alone as `{{ p }}`, fills it with the chosen
    /// candidate itself (an object, a pose, a move).
    pub generators: &'static [GeneratorKind],
    /// What text it accepts instead.
    pub text: TextArg,
}

impl ArgInfo {
    /// What fills the argument, in words (for hints and the reference page).
    pub fn accepts(&self) -> String {
        let mut parts: Vec<String> = self
            .generators
            .iter()
            .map(|g| format!("a `{}` parameter", g.name()))
            .collect();
        match self.text {
            TextArg::Refused => {}
            TextArg::Any => parts.push("text".into()),
            TextArg::OneOf(words) => parts.push(format!(
                "one of {}",
                words
                    .iter()
                    .map(|w| format!("`{w}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )),
        }
        parts.join(" or ")
    }
}

/// A built-in executor primitive.
#[derive(Debug, Clone, Copy)]
pub struct PrimitiveInfo {
    /// The name used in `executor.primitive`.
    pub name: &'static str,
    /// What it does.
    pub summary: &'static str,
    /// Its arguments.
    pub args: &'static [ArgInfo],
}

impl PrimitiveInfo {
    /// The argument of that name.
    pub fn arg(&self, name: &str) -> Option<&'static ArgInfo> {
        self.args.iter().find(|a| a.name == name)
    }
}

const OBJECT: &[GeneratorKind] = &[GeneratorKind::Segments];

/// Every primitive every backend implements, in the order of [`PrimitiveKind::ALL`], with the
/// contract of its arguments. Lint checks
/// skills against it and the executor builds calls with it, so the two cannot disagree.
pub const PRIMITIVES: &[PrimitiveInfo] = &[
    PrimitiveInfo {
        name: "navigate_to_pose",
        summary: "plan and drive to a map pose (a landmark) on the current floor",
        args: &[ArgInfo {
            name: "target",
            need: Need::Required,
            doc: "the landmark to drive to",
            generators: &[GeneratorKind::Landmarks],
            text: TextArg::Refused,
        }],
    },
    PrimitiveInfo {
        name: "navigate_near",
        summary: "drive to the nearest free ground point next to an object",
        args: &[ArgInfo {
            name: "object",
            need: Need::Required,
            doc: "the object to drive next to",
            generators: OBJECT,
            text: TextArg::Refused,
        }],
    },
    PrimitiveInfo {
        name: "move_base_relative",
        summary: "move the base a short step in a direction (collision-checked)",
        args: &[ArgInfo {
            name: "direction",
            need: Need::Required,
            doc: "the move",
            generators: &[GeneratorKind::BaseOffsets],
            text: TextArg::Refused,
        }],
    },
    PrimitiveInfo {
        name: "pick",
        summary: "grasp an object within arm reach",
        args: &[ArgInfo {
            name: "object",
            need: Need::Required,
            doc: "the object to grasp",
            generators: OBJECT,
            text: TextArg::Refused,
        }],
    },
    PrimitiveInfo {
        name: "push",
        summary: "push an object on the ground in a direction",
        args: &[
            ArgInfo {
                name: "object",
                need: Need::Required,
                doc: "the object to push",
                generators: OBJECT,
                text: TextArg::Refused,
            },
            ArgInfo {
                name: "direction",
                need: Need::Required,
                doc: "where the object ends up",
                generators: &[GeneratorKind::PushDirections],
                text: TextArg::Refused,
            },
        ],
    },
    PrimitiveInfo {
        name: "open_door",
        summary: "open a push door in front of the robot with the left or right arm",
        args: &[ArgInfo {
            name: "side",
            need: Need::Required,
            doc: "the arm that pushes (a `fixed_marks` parameter's mark ids must be these words)",
            generators: &[GeneratorKind::FixedMarks],
            text: TextArg::OneOf(&["left", "right"]),
        }],
    },
    PrimitiveInfo {
        name: "press_button",
        summary: "press a button; `action: call` calls the elevator and boards it, `action: ride` rides it to the floor of the button",
        args: &[
            ArgInfo {
                name: "button",
                need: Need::Required,
                doc: "the button to press",
                generators: OBJECT,
                text: TextArg::Refused,
            },
            ArgInfo {
                name: "action",
                need: Need::Optional,
                doc: "`call` (default) or `ride`",
                generators: &[],
                text: TextArg::OneOf(&["call", "ride"]),
            },
        ],
    },
    PrimitiveInfo {
        name: "set_state",
        summary: "set a named scene state (for config-only skills such as switching a light)",
        args: &[
            ArgInfo {
                name: "key",
                need: Need::Required,
                doc: "the state's name (a template: `light.{{ room }}`)",
                generators: &[],
                text: TextArg::Any,
            },
            ArgInfo {
                name: "value",
                need: Need::Required,
                doc: "its new value",
                generators: &[],
                text: TextArg::Any,
            },
        ],
    },
    PrimitiveInfo {
        name: "done",
        summary: "end the trial",
        args: &[ArgInfo {
            name: "answer",
            need: Need::Optional,
            doc: "a final answer",
            generators: &[],
            text: TextArg::Any,
        }],
    },
];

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

/// How an executor argument is filled, decided from the skill alone (lint and the executor
/// call this one function, so they cannot disagree).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ArgSource<'a> {
    /// `{{ p }}` with `p`'s generator among the argument's generators: the chosen candidate
    /// itself.
    Candidate(&'a str),
    /// A template rendered to text over the chosen candidates' fields (a literal is a
    /// template without variables).
    Text,
}

/// Decides how `template` fills argument `arg` of primitive `primitive`; `generator_of` gives
/// the generator of a skill parameter. The error says what is wrong in the project's words.
pub fn classify_arg<'a>(
    primitive: &str,
    arg: &ArgInfo,
    template: &'a str,
    generator_of: impl Fn(&str) -> Option<GeneratorKind>,
) -> Result<ArgSource<'a>, String> {
    if let Some(p) = sole_variable(template)
        && let Some(g) = generator_of(p)
    {
        if arg.generators.contains(&g) {
            return Ok(ArgSource::Candidate(p));
        }
        return match arg.text {
            TextArg::Any => Ok(ArgSource::Text),
            _ => Err(format!(
                "argument `{}` of `{primitive}` takes {}, but parameter `{p}` comes from generator `{}`",
                arg.name,
                arg.accepts(),
                g.name()
            )),
        };
    }
    match arg.text {
        TextArg::Any => Ok(ArgSource::Text),
        TextArg::OneOf(words) => {
            if words.contains(&template.trim()) {
                Ok(ArgSource::Text)
            } else {
                Err(format!(
                    "argument `{}` of `{primitive}` must be {}, got `{template}`",
                    arg.name,
                    arg.accepts()
                ))
            }
        }
        TextArg::Refused => Err(format!(
            "argument `{}` of `{primitive}` takes {} written `{{{{ parameter }}}}`, got `{template}`",
            arg.name,
            arg.accepts()
        )),
    }
}

/// The template environment every bundle template is compiled and rendered with (prompts,
/// executor arguments, lessons): strict about undefined values, built-in filters and tests
/// only. Lint checks templates against this same environment.
pub fn template_env<'s>() -> minijinja::Environment<'s> {
    let mut env = minijinja::Environment::new();
    env.set_undefined_behavior(minijinja::UndefinedBehavior::Strict);
    env
}

/// [`template_env`] as prompts are rendered with it: blocks trimmed (`trim_blocks`,
/// `lstrip_blocks`), the trailing newline kept, nothing escaped. The loop renders every
/// prompt in it, and lint renders sample prompts in it.
pub fn prompt_env<'s>() -> Result<minijinja::Environment<'s>, String> {
    let mut env = template_env();
    let syntax = minijinja::syntax::SyntaxConfig::builder()
        .trim_blocks(true)
        .lstrip_blocks(true)
        .keep_trailing_newline(true)
        .build()
        .map_err(|e| format!("internal: template syntax: {e}"))?;
    env.set_syntax(syntax);
    env.set_auto_escape_callback(|_| minijinja::AutoEscape::None);
    Ok(env)
}

/// The primitive of that name.
pub fn primitive(name: &str) -> Option<&'static PrimitiveInfo> {
    PrimitiveKind::from_name(name).map(PrimitiveKind::info)
}

/// One variable of a template context: its name, what it holds, and the fields of an object.
#[derive(Debug, Clone, Copy)]
pub struct ContextVar {
    /// Top-level name.
    pub name: &'static str,
    /// What it is.
    pub doc: &'static str,
    /// Fields, for an object (empty: a scalar or a list whose items are not checked).
    pub fields: &'static [&'static str],
}

const ROBOT_FIELDS: &[&str] = &[
    "building",
    "floor",
    "floor_name",
    "nearest_landmark",
    "pose",
    "holding",
    "in_elevator",
];

/// The prompt stages, each with the variables its template receives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Stage {
    /// Stage 1: subtask and skill (`prompts.d/stage1.j2`).
    SkillSelection,
    /// Stage 2: one parameter (`prompts.d/params/*.j2`).
    Parameter,
    /// Drawing a lesson from a flagged mistake (`prompts.d/lesson.j2`).
    Lesson,
}

impl Stage {
    /// The name used in journals and memory entries.
    pub fn as_str(self) -> &'static str {
        match self {
            Stage::SkillSelection => "skill_selection",
            Stage::Parameter => "parameter",
            Stage::Lesson => "lesson",
        }
    }

    /// The variables the engine passes to this stage's templates.
    pub fn context(self) -> &'static [ContextVar] {
        match self {
            Stage::SkillSelection => STAGE1_CONTEXT,
            Stage::Parameter => PARAM_CONTEXT,
            Stage::Lesson => LESSON_CONTEXT,
        }
    }
}

/// Path of the stage-1 template in `prompts.d/`.
pub const STAGE1_TEMPLATE: &str = "stage1.j2";
/// Path of the lesson template in `prompts.d/`.
pub const LESSON_TEMPLATE: &str = "lesson.j2";
/// Path of the system prompt in `prompts.d/` (rendered with the stage's context).
pub const SYSTEM_TEMPLATE: &str = "system.j2";

/// What `{{ cache_break }}` renders to: the loop splits the rendered prompt there. Everything
/// before it (with the system prompt) is the request's static prefix — the same bytes for
/// every step of every trial of the bundle — which providers cache (Anthropic marks it with a
/// `cache_control` breakpoint, OpenAI and Gemini cache the shared prefix by themselves).
pub const CACHE_BREAK: &str = "\u{1}bumble:cache-break\u{1}";

const COMMON: [ContextVar; 10] = [
    ContextVar {
        name: "instruction",
        doc: "the user's instruction",
        fields: &[],
    },
    ContextVar {
        name: "robot",
        doc: "robot state",
        fields: ROBOT_FIELDS,
    },
    ContextVar {
        name: "building",
        doc: "the building directory from building.yaml, the same for the whole trial: {name, description (none = not given), floors: list of {id, name, description, rooms: list of {name, description}}}",
        fields: &["name", "description", "floors"],
    },
    ContextVar {
        name: "chain_of_thought",
        doc: "true: ask for reasoning before the answer",
        fields: &[],
    },
    ContextVar {
        name: "images",
        doc: "true: an image is attached; false: read scene_description",
        fields: &[],
    },
    ContextVar {
        name: "set_of_marks",
        doc: "true: the image carries marks",
        fields: &[],
    },
    ContextVar {
        name: "scene_description",
        doc: "language description of the segments (no images)",
        fields: &[],
    },
    ContextVar {
        name: "lessons",
        doc: "long-term memory lessons for this stage (list)",
        fields: &[],
    },
    ContextVar {
        name: "step",
        doc: "the step number, from 1",
        fields: &[],
    },
    ContextVar {
        name: "cache_break",
        doc: "write `{{ cache_break }}` where the static text (the same for every step: skills, how to decide, the answer format) ends and the step's own text begins; providers cache what comes before it",
        fields: &[],
    },
];

/// `COMMON` followed by a stage's own variables (`N` is `COMMON.len()` more than `B`; a wrong
/// `N` fails the build).
const fn with_common<const B: usize, const N: usize>(own: [ContextVar; B]) -> [ContextVar; N] {
    assert!(N == COMMON.len() + B, "N must be COMMON.len() + B");
    let mut out = [COMMON[0]; N];
    let mut i = 0;
    while i < N {
        out[i] = if i < COMMON.len() {
            COMMON[i]
        } else {
            own[i - COMMON.len()]
        };
        i += 1;
    }
    out
}

/// Stage 1's variables.
pub const STAGE1_CONTEXT: &[ContextVar] = &with_common::<5, { COMMON.len() + 5 }>([
    ContextVar {
        name: "skills",
        doc: "skill catalogue: list of {name, arguments, description}",
        fields: &[],
    },
    ContextVar {
        name: "marks",
        doc: "marked segments: list of {id, distance_m (none = unknown), label (the noun of the query phrase perception matched: `object`), text (what the OCR stage read on it; none: nothing, or the stage is off)}",
        fields: &[],
    },
    ContextVar {
        name: "history",
        doc: "short-term memory: list of {step, subtask, skill, params, success, reason, image}",
        fields: &[],
    },
    ContextVar {
        name: "history_omitted",
        doc: "how many older steps are not shown",
        fields: &[],
    },
    ContextVar {
        name: "max_steps",
        doc: "the step budget",
        fields: &[],
    },
]);

/// Stage 2's variables.
pub const PARAM_CONTEXT: &[ContextVar] = &with_common::<5, { COMMON.len() + 5 }>([
    ContextVar {
        name: "subtask",
        doc: "the subtask predicted in stage 1",
        fields: &[],
    },
    ContextVar {
        name: "skill",
        doc: "the chosen skill",
        fields: &["name", "arguments", "description"],
    },
    ContextVar {
        name: "parameter",
        doc: "the parameter being asked for",
        fields: &["name", "generator", "description", "of"],
    },
    ContextVar {
        name: "candidates",
        doc: "list of {id, explanation, distance_m, feasible}",
        fields: &[],
    },
    ContextVar {
        name: "chosen",
        doc: "earlier parameters of this call: name → explanation",
        fields: &[],
    },
]);

/// The lesson stage's variables.
pub const LESSON_CONTEXT: &[ContextVar] = &[
    ContextVar {
        name: "instruction",
        doc: "the user's instruction",
        fields: &[],
    },
    ContextVar {
        name: "subtask",
        doc: "the subtask of the flagged step",
        fields: &[],
    },
    ContextVar {
        name: "stage",
        doc: "`skill_selection` or `parameter`",
        fields: &[],
    },
    ContextVar {
        name: "skill",
        doc: "the skill of the step",
        fields: &[],
    },
    ContextVar {
        name: "parameter",
        doc: "the parameter (parameter stage)",
        fields: &[],
    },
    ContextVar {
        name: "wrong",
        doc: "what was predicted",
        fields: &[],
    },
    ContextVar {
        name: "correct",
        doc: "what should have been predicted",
        fields: &[],
    },
    ContextVar {
        name: "outcome",
        doc: "what happened when it ran",
        fields: &[],
    },
];

/// Names minijinja provides itself (functions, loop helpers); never reported as undeclared.
pub const TEMPLATE_GLOBALS: &[&str] = &[
    "range",
    "dict",
    "namespace",
    "debug",
    "loop",
    "cycler",
    "joiner",
    "super",
    "self",
    "varargs",
    "kwargs",
    "caller",
    "none",
    "true",
    "false",
];

/// The generators the engine has (names in `generator:`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum GeneratorKind {
    /// `landmarks`: landmark goal images of the current floor as lettered tiles.
    Landmarks,
    /// `segments`: perception segments for a query, with marks.
    Segments,
    /// `base_offsets`: the base pose after a short move each way.
    BaseOffsets,
    /// `push_directions`: where an earlier parameter's object ends up after a push.
    PushDirections,
    /// `fixed_marks`: marks at fixed image positions.
    FixedMarks,
    /// `floors`: the building's floors.
    Floors,
}

impl GeneratorKind {
    /// Every generator, in the registry's order.
    pub const ALL: [GeneratorKind; 6] = [
        GeneratorKind::Landmarks,
        GeneratorKind::Segments,
        GeneratorKind::BaseOffsets,
        GeneratorKind::PushDirections,
        GeneratorKind::FixedMarks,
        GeneratorKind::Floors,
    ];

    /// Its entry in [`GENERATORS`] (options, default template, candidate fields).
    pub fn info(self) -> &'static GeneratorInfo {
        &GENERATORS[self as usize]
    }

    /// The name written in `generator:`.
    pub fn name(self) -> &'static str {
        self.info().name
    }

    /// The generator of that name.
    pub fn from_name(name: &str) -> Option<GeneratorKind> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// The primitives every backend implements (names in `executor.primitive`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum PrimitiveKind {
    /// `navigate_to_pose`: drive to a landmark's pose.
    NavigateToPose,
    /// `navigate_near`: drive next to an object.
    NavigateNear,
    /// `move_base_relative`: a short base move.
    MoveBaseRelative,
    /// `pick`: grasp an object.
    Pick,
    /// `push`: push an object on the ground.
    Push,
    /// `open_door`: push a door open.
    OpenDoor,
    /// `press_button`: call or ride the elevator.
    PressButton,
    /// `set_state`: set a named scene state.
    SetState,
    /// `done`: end the trial.
    Done,
}

impl PrimitiveKind {
    /// Every primitive, in the registry's order.
    pub const ALL: [PrimitiveKind; 9] = [
        PrimitiveKind::NavigateToPose,
        PrimitiveKind::NavigateNear,
        PrimitiveKind::MoveBaseRelative,
        PrimitiveKind::Pick,
        PrimitiveKind::Push,
        PrimitiveKind::OpenDoor,
        PrimitiveKind::PressButton,
        PrimitiveKind::SetState,
        PrimitiveKind::Done,
    ];

    /// Its entry in [`PRIMITIVES`] (the argument contract).
    pub fn info(self) -> &'static PrimitiveInfo {
        &PRIMITIVES[self as usize]
    }

    /// The name written in `executor.primitive`.
    pub fn name(self) -> &'static str {
        self.info().name
    }

    /// The primitive of that name.
    pub fn from_name(name: &str) -> Option<PrimitiveKind> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// A direction of a base move or a push, relative to the robot's heading.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Direction {
    /// Ahead.
    Forward,
    /// Behind.
    Backward,
    /// To the left.
    Left,
    /// To the right.
    Right,
}

impl Direction {
    /// Every direction.
    pub const ALL: [Direction; 4] = [
        Direction::Forward,
        Direction::Backward,
        Direction::Left,
        Direction::Right,
    ];

    /// Its name in `directions:`, journals and answers.
    pub fn name(self) -> &'static str {
        match self {
            Direction::Forward => "forward",
            Direction::Backward => "backward",
            Direction::Left => "left",
            Direction::Right => "right",
        }
    }

    /// The direction of that name.
    pub fn from_name(name: &str) -> Option<Direction> {
        Self::ALL.into_iter().find(|d| d.name() == name)
    }

    /// Its angle from the robot's heading, counter-clockwise, in radians.
    pub fn yaw_offset_rad(self) -> f64 {
        use std::f64::consts::{FRAC_PI_2, PI};
        match self {
            Direction::Forward => 0.0,
            Direction::Left => FRAC_PI_2,
            Direction::Backward => PI,
            Direction::Right => -FRAC_PI_2,
        }
    }

    /// Its unit vector in the base frame (x forward, y left).
    pub fn base_xy(self) -> (f64, f64) {
        match self {
            Direction::Forward => (1.0, 0.0),
            Direction::Backward => (-1.0, 0.0),
            Direction::Left => (0.0, 1.0),
            Direction::Right => (0.0, -1.0),
        }
    }

    /// The directions of a list of names, in order; the first unknown name is the error.
    pub fn parse_list(names: &[String]) -> Result<Vec<Direction>, String> {
        names
            .iter()
            .map(|n| Direction::from_name(n).ok_or_else(|| n.clone()))
            .collect()
    }

    /// The names of a list, joined by `, `.
    pub fn names(list: &[Direction]) -> String {
        list.iter().map(|d| d.name()).collect::<Vec<_>>().join(", ")
    }
}
