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
}

/// Every generator the engine has.
pub const GENERATORS: &[GeneratorInfo] = &[
    GeneratorInfo {
        name: "landmarks",
        summary: "landmark goal images of the current floor as lettered tiles; payload: map pose",
        options: &[],
        default_template: "params/landmarks.j2",
    },
    GeneratorInfo {
        name: "segments",
        summary: "perception segments for a query (`all objects`, `buttons`, `door`) with marks",
        options: &[("query", Need::Required)],
        default_template: "params/segments.j2",
    },
    GeneratorInfo {
        name: "base_offsets",
        summary: "the base pose after moving step_m each way, drawn as arrows (infeasible crossed)",
        options: &[("step_m", Need::Required), ("directions", Need::Optional)],
        default_template: "params/base_offsets.j2",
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
    },
    GeneratorInfo {
        name: "fixed_marks",
        summary: "marks at fixed image positions (OpenDoor's left / right)",
        options: &[("marks", Need::Required)],
        default_template: "params/fixed_marks.j2",
    },
    GeneratorInfo {
        name: "floors",
        summary: "the floors of the building (a target floor)",
        options: &[],
        default_template: "params/floors.j2",
    },
];

/// The generator of that name.
pub fn generator(name: &str) -> Option<&'static GeneratorInfo> {
    GENERATORS.iter().find(|g| g.name == name)
}

/// Directions the `base_offsets` and `push_directions` generators know.
pub const DIRECTIONS: &[&str] = &["forward", "backward", "left", "right"];

/// A built-in executor primitive.
#[derive(Debug, Clone, Copy)]
pub struct PrimitiveInfo {
    /// The name used in `executor.primitive`.
    pub name: &'static str,
    /// What it does.
    pub summary: &'static str,
    /// Its arguments.
    pub args: &'static [(&'static str, Need)],
}

/// Every primitive every backend implements.
pub const PRIMITIVES: &[PrimitiveInfo] = &[
    PrimitiveInfo {
        name: "navigate_to_pose",
        summary: "plan and drive to a map pose (a landmark) on the current floor",
        args: &[("target", Need::Required)],
    },
    PrimitiveInfo {
        name: "navigate_near",
        summary: "drive to the nearest free ground point next to an object",
        args: &[("object", Need::Required)],
    },
    PrimitiveInfo {
        name: "move_base_relative",
        summary: "move the base a short step in a direction (collision-checked)",
        args: &[("direction", Need::Required)],
    },
    PrimitiveInfo {
        name: "pick",
        summary: "grasp an object within arm reach",
        args: &[("object", Need::Required)],
    },
    PrimitiveInfo {
        name: "push",
        summary: "push an object on the ground in a direction",
        args: &[("object", Need::Required), ("direction", Need::Required)],
    },
    PrimitiveInfo {
        name: "open_door",
        summary: "open a push door in front of the robot with the left or right arm",
        args: &[("side", Need::Required)],
    },
    PrimitiveInfo {
        name: "press_button",
        summary: "press a button; `action: call` boards the elevator, `action: ride` rides it",
        args: &[("button", Need::Required), ("action", Need::Optional)],
    },
    PrimitiveInfo {
        name: "set_state",
        summary: "set a named scene state (for config-only skills such as switching a light)",
        args: &[("key", Need::Required), ("value", Need::Required)],
    },
    PrimitiveInfo {
        name: "done",
        summary: "end the trial",
        args: &[("answer", Need::Optional)],
    },
];

/// The primitive of that name.
pub fn primitive(name: &str) -> Option<&'static PrimitiveInfo> {
    PRIMITIVES.iter().find(|p| p.name == name)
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

const COMMON: [ContextVar; 8] = [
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
];

/// Stage 1's variables.
pub const STAGE1_CONTEXT: &[ContextVar] = &[
    COMMON[0],
    COMMON[1],
    COMMON[2],
    COMMON[3],
    COMMON[4],
    COMMON[5],
    COMMON[6],
    COMMON[7],
    ContextVar {
        name: "skills",
        doc: "skill catalogue: list of {name, arguments, description}",
        fields: &[],
    },
    ContextVar {
        name: "marks",
        doc: "marked segments: list of {id, distance_m (none = unknown), label}",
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
];

/// Stage 2's variables.
pub const PARAM_CONTEXT: &[ContextVar] = &[
    COMMON[0],
    COMMON[1],
    COMMON[2],
    COMMON[3],
    COMMON[4],
    COMMON[5],
    COMMON[6],
    COMMON[7],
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
];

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
