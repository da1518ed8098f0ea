//! The privileged oracle: a [`VlmProvider`] that answers the same stage-1 (skill selection) and
//! stage-2 (parameter) questions a VLM gets, from the simulator's ground truth and the task's
//! success predicate. It finds skills by their executor primitive and generators (never by
//! name), reads candidates through their payloads (a segment's `pixel` is looked up in the
//! instance buffer of its frame), and is labelled privileged in every answer.
//!
//! Each stage-1 answer is planned afresh from the state (where the target is, what blocks the
//! way, what the last outcome was), so it reacts to failures; the intent is kept for the
//! stage-2 questions of the same step. It is deterministic.
//!
//! The files: this one holds the oracle, its intents and memo, and how it answers the
//! provider interface; `plan` picks the next intent from the state (routes, floors, blockers,
//! viewpoints, base moves), `push` plans pushes (clearing the way, chairs into a row) with the
//! push primitive's own sweep, `choose` answers skill-selection and parameter questions, and
//! `words` finds the words that name a thing under `no_som`.

use crate::SimHandle;
use crate::world::Sim;
use bumble_bundle::Bundle;
use bumble_bundle::model::Predicate;
use bumble_bundle::spec::{Direction, GeneratorKind, GeneratorSpec, PrimitiveSpec, SkillSpec};
use bumble_core::Frame;
use bumble_core::vlm::{CandidateInfo, Query, Usage, VlmRequest};
use bumble_core::{ButtonAction, Side, VlmError, VlmProvider, VlmResponse};
use bumble_geom::{Mask, Pose2};
use bumble_world::{LandmarkNode, Route, RouteError};
use nalgebra::{Point2, Vector2};
use serde_json::{Value, json};
use std::collections::{BTreeMap, BTreeSet};
use std::sync::{Arc, Mutex};

mod choose;
mod plan;
mod push;
mod words;

/// The oracle's label.
pub const LABEL: &str = "oracle (privileged)";
/// Pixels an instance needs in the latest frame to count as visible (as perception does).
const VISIBLE_PX: usize = 30;
/// How close the robot must be to a blocker to deal with it rather than drive up to it.
const CLEAR_RANGE_M: f64 = 1.8;

/// What the oracle means to do this step.
#[derive(Debug, Clone, PartialEq)]
enum Intent {
    GoTo(String),
    Call {
        up: bool,
    },
    Ride(i32),
    Near(u32),
    Pick(u32),
    MoveToward(u32),
    /// A base move in this direction (a viewpoint change).
    Move(Direction),
    Push {
        instance: u32,
        mode: PushMode,
    },
    Open(Side),
    /// A `set_state` skill that sets `key` to `value`.
    SetState {
        skill: String,
        key: String,
        value: String,
    },
    Done,
}

#[derive(Debug, Clone, PartialEq)]
enum PushMode {
    /// Clear the way to this goal.
    Clear(Point2<f64>),
    /// Move into the row.
    Row,
}

/// The row the chairs are pushed into: points `p` with `normal · p = offset_m`.
#[derive(Debug, Clone, PartialEq)]
struct Row {
    normal: Vector2<f64>,
    offset_m: f64,
    /// The landmark position and radius the objects must stay within (an `objects_near`).
    near: Option<(Point2<f64>, f64)>,
}

#[derive(Debug, Default)]
struct Memo {
    intent: Option<Intent>,
    row: Option<Row>,
    stuck: BTreeSet<u32>,
    /// Viewpoints chosen to push chairs from (floor, pose), oldest first.
    row_views: Vec<(i32, Pose2)>,
    /// Where the robot has been asked to decide from (floor, pose), oldest first.
    visited: Vec<(i32, Pose2)>,
    /// The object the oracle set out to fetch (kept while it still answers the predicate).
    target: Option<String>,
}

/// The privileged oracle decider.
#[derive(Debug)]
pub struct Oracle {
    handle: SimHandle,
    /// The bundle's skills; the oracle finds them by executor primitive and generators.
    skills: Vec<SkillSpec>,
    predicate: Option<Predicate>,
    memo: Mutex<Memo>,
    /// Whether free-text answers carry wrong words too (see [`Oracle::offering_wrong_words`]).
    wrong_words: bool,
}

/// Response meta key: `false` when the oracle found nothing in view to answer with (no candidate
/// shows what it means to act on, or no words name it), so its answer is a stand-in.
pub const META_FOUND: &str = "oracle_found";
/// Response meta key: a JSON array of wrong but valid free-text answers (words that name
/// something else in view), with [`Oracle::offering_wrong_words`].
pub const META_WRONG_WORDS: &str = "oracle_wrong_words";

/// The map direction of a direction for a robot heading.
fn direction_vector(d: Direction, yaw: f64) -> Vector2<f64> {
    let a = yaw + d.yaw_offset_rad();
    Vector2::new(a.cos(), a.sin())
}

/// Whether a skill's executor does what the intent needs (exhaustive over primitives: a new
/// primitive is a compile error here until the oracle knows when to use it).
fn serves(skill: &SkillSpec, intent: &Intent) -> bool {
    match &skill.executor {
        PrimitiveSpec::NavigateToPose { .. } => matches!(intent, Intent::GoTo(_)),
        PrimitiveSpec::NavigateNear { .. } => matches!(intent, Intent::Near(_)),
        PrimitiveSpec::MoveBaseRelative { .. } => {
            matches!(intent, Intent::MoveToward(_) | Intent::Move(_))
        }
        PrimitiveSpec::Pick { .. } => matches!(intent, Intent::Pick(_)),
        PrimitiveSpec::Push { .. } => matches!(intent, Intent::Push { .. }),
        PrimitiveSpec::OpenDoor { .. } => matches!(intent, Intent::Open(_)),
        PrimitiveSpec::PressButton { action, .. } => match action {
            ButtonAction::Call => matches!(intent, Intent::Call { .. }),
            ButtonAction::Ride => matches!(intent, Intent::Ride(_)),
        },
        PrimitiveSpec::SetState { .. } => {
            matches!(intent, Intent::SetState { skill: name, .. } if *name == skill.name)
        }
        PrimitiveSpec::Done { .. } => matches!(intent, Intent::Done),
    }
}

/// An angle in (-π, π].
fn wrap_angle(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

/// Two poses within 0.15 m and about 17° of each other.
fn same_pose(a: Pose2, b: Pose2) -> bool {
    (a.position() - b.position()).norm() < 0.15 && wrap_angle(a.yaw_rad - b.yaw_rad).abs() < 0.3
}

/// The landmark of the room a point is in: the nearest landmark of the floor with a clear line
/// of sight to it in the map (the last 0.6 m, furniture blocks, excepted), else the nearest one.
fn room_landmark(sim: &Sim, floor: i32, p: Point2<f64>) -> Option<&LandmarkNode> {
    let grid = &sim.floor(floor)?.grid;
    let clear = |a: Point2<f64>| {
        let v = p - a;
        let len = v.norm();
        let n = (len / 0.05).ceil() as usize;
        (0..=n).all(|i| {
            let q = a + v * (i as f64 / n.max(1) as f64);
            (p - q).norm() < 0.6
                || grid
                    .world_to_cell(q.x, q.y)
                    .is_some_and(|c| !grid.is_occupied(c))
        })
    };
    let by_distance = |a: &&LandmarkNode, b: &&LandmarkNode| {
        (a.pose.position() - p)
            .norm()
            .total_cmp(&(b.pose.position() - p).norm())
            .then(a.id.cmp(&b.id))
    };
    let on_floor = || sim.landmarks().iter().filter(|l| l.floor == floor);
    on_floor()
        .filter(|l| clear(l.pose.position()))
        .min_by(by_distance)
        .or_else(|| on_floor().min_by(by_distance))
}

/// A frame the oracle predicts from — the latest one, or one rendered where the robot is only
/// imagined ([`Sim::unshaded_frame_at`]) — with its instance buffer: what perception would
/// segment there and what `navigate_near` and the push generator would read.
#[derive(Clone, Copy)]
struct View<'a> {
    frame: &'a Frame,
    instance: &'a [u32],
}

impl View<'_> {
    /// The latest frame, if it was taken on the robot's floor.
    fn latest(sim: &Sim) -> Option<View<'_>> {
        sim.latest_frame()
            .filter(|f| f.floor == sim.robot.floor)
            .map(|f| View {
                frame: &f.frame,
                instance: &f.instance,
            })
    }

    /// The mask of `instance`'s pixels (what a perfect segmenter returns for it).
    fn mask(&self, instance: u32) -> Mask {
        let h = (self.instance.len() / self.frame.width.max(1) as usize) as u32;
        let mut mask = Mask::new(self.frame.width, h);
        let mut i = 0;
        while i < self.instance.len() {
            let run = self.instance[i..]
                .iter()
                .position(|&id| id != self.instance[i])
                .unwrap_or(self.instance.len() - i);
            if self.instance[i] == instance {
                mask.fill_run(i, run);
            }
            i += run;
        }
        mask
    }

    /// The centroid (map frame) of `instance`'s points with valid depth, as perception reports
    /// it; None when none are in view.
    fn centroid(&self, instance: u32) -> Option<Point2<f64>> {
        let c = self
            .frame
            .camera
            .back_project(
                self.frame.base_pose,
                &self.frame.depth_m,
                &self.mask(instance),
            )
            .ok()?
            .centroid_map()?;
        Some(Point2::new(c.x, c.y))
    }
}

fn visible_counts(sim: &Sim) -> BTreeMap<u32, usize> {
    sim.latest_frame()
        .map(|f| pixel_counts(&f.instance))
        .unwrap_or_default()
}

/// Pixels per instance id in an instance buffer. Counted a run of equal ids at a time (a row
/// of one thing is one map update, not one per pixel).
fn pixel_counts(ids: &[u32]) -> BTreeMap<u32, usize> {
    let mut counts = BTreeMap::new();
    let mut rest = ids;
    while let Some(&id) = rest.first() {
        let run = rest.iter().position(|&i| i != id).unwrap_or(rest.len());
        *counts.entry(id).or_insert(0usize) += run;
        rest = &rest[run..];
    }
    counts
}

/// Why the oracle refuses a free instruction.
pub fn cannot_plan(instruction: &str) -> String {
    format!(
        "the oracle cannot plan this instruction: `{instruction}` comes with no success predicate, \
         and the oracle plans only toward a task's predicate; run a task (`--task-id`, see \
         `bumble tasks`) or give a real VLM (`--vlm`)"
    )
}

/// The text of a JSON value as a template prints it.
fn value_text(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Null => String::new(),
        other => other.to_string(),
    }
}

/// An executor argument template with `{{ parameter }}` and `{{ parameter.FIELD }}` filled from
/// candidate `c` (the fields a template sees: its mark, explanation and the generator's payload
/// fields; alone, the generator's display field). Other expressions are left as they are.
fn fill_template(
    tmpl: &str,
    parameter: &str,
    generator: GeneratorKind,
    c: &CandidateInfo,
) -> String {
    let field = |name: &str| -> Option<String> {
        match name {
            "mark" => Some(c.id.clone()),
            "explanation" => Some(c.explanation.clone()),
            f => c.payload.get(f).map(value_text),
        }
    };
    map_expressions(tmpl, |expr| {
        if expr == parameter {
            field(generator.info().display).or_else(|| Some(c.id.clone()))
        } else {
            expr.strip_prefix(parameter)
                .and_then(|r| r.strip_prefix('.'))
                .and_then(field)
        }
    })
}

/// `tmpl` with each `{{ … }}` replaced by what `f` makes of the expression inside (trimmed);
/// where `f` gives nothing the expression stays as written. An unclosed `{{` ends the
/// replacing.
fn map_expressions(tmpl: &str, mut f: impl FnMut(&str) -> Option<String>) -> String {
    let mut out = String::new();
    let mut rest = tmpl;
    while let Some(start) = rest.find("{{") {
        let Some(len) = rest[start..].find("}}") else {
            break;
        };
        out.push_str(&rest[..start]);
        let whole = &rest[start..start + len + 2];
        let filled = f(whole[2..whole.len() - 2].trim());
        out.push_str(filled.as_deref().unwrap_or(whole));
        rest = &rest[start + len + 2..];
    }
    out.push_str(rest);
    out
}

/// A template with every remaining `{{ … }}` turned into `\u{0}` (a wildcard for
/// [`glob_match`]), trimmed as the executor trims rendered text.
fn blanked(tmpl: &str) -> String {
    map_expressions(tmpl, |_| Some("\u{0}".to_string()))
        .trim()
        .to_string()
}

/// Whether `text` can be what `pattern` renders to, `\u{0}` standing for any text.
fn glob_match(pattern: &str, text: &str) -> bool {
    let parts: Vec<&str> = pattern.split('\u{0}').collect();
    if parts.len() == 1 {
        return pattern == text;
    }
    let (first, last) = (parts[0], parts[parts.len() - 1]);
    if !text.starts_with(first) || !text[first.len()..].ends_with(last) {
        return false;
    }
    let mut at = first.len();
    let end = text.len() - last.len();
    for mid in &parts[1..parts.len() - 1] {
        match text[at..end].find(mid) {
            Some(i) => at += i + mid.len(),
            None => return false,
        }
    }
    at <= end
}

impl Oracle {
    /// An oracle over a shared simulator, for a task's predicate (None: it answers `done`).
    pub fn new(handle: SimHandle, bundle: &Bundle, predicate: Option<Predicate>) -> Self {
        Oracle {
            handle,
            skills: bundle.skills.clone(),
            predicate,
            memo: Mutex::new(Memo::default()),
            wrong_words: false,
        }
    }

    /// Free-text answers (`no_som`) also carry, in the response meta under
    /// [`META_WRONG_WORDS`], words that name other things in view: the wrong valid options a
    /// decider that errs on purpose (`noisy:P`) chooses among. Resolving them costs a
    /// perception query each, so only such deciders ask for them.
    #[must_use]
    pub fn offering_wrong_words(mut self) -> Self {
        self.wrong_words = true;
        self
    }

    /// The oracle's itinerary between two landmarks: the route of the building's world, legs
    /// and lengths, exactly what `bumble route` prints. The oracle boards the elevator of its
    /// first ride when it changes floors.
    pub fn itinerary(&self, from: &str, to: &str) -> Result<Route, RouteError> {
        let world = Arc::clone(&self.handle.lock().world);
        world.route(from, to)
    }

    fn skill_for(&self, intent: &Intent) -> Option<&SkillSpec> {
        self.skills.iter().find(|s| serves(s, intent))
    }

    /// The push skill's step and directions (its `push_directions` parameter's).
    fn push_options(&self) -> Option<(f64, &[Direction])> {
        self.skills.iter().find_map(|s| match &s.executor {
            PrimitiveSpec::Push { direction, .. } => {
                match &s.parameters.get(direction)?.generator {
                    GeneratorSpec::PushDirections {
                        step_m, directions, ..
                    } => Some((*step_m, directions.as_slice())),
                    _ => None,
                }
            }
            _ => None,
        })
    }

    /// The base-move skill's step and directions (its `base_offsets` parameter's).
    fn move_options(&self) -> Option<(f64, &[Direction])> {
        self.skills.iter().find_map(|s| match &s.executor {
            PrimitiveSpec::MoveBaseRelative { direction } => {
                match &s.parameters.get(direction)?.generator {
                    GeneratorSpec::BaseOffsets { step_m, directions } => {
                        Some((*step_m, directions.as_slice()))
                    }
                    _ => None,
                }
            }
            _ => None,
        })
    }
}

#[async_trait::async_trait]
impl VlmProvider for Oracle {
    fn label(&self) -> String {
        LABEL.into()
    }

    fn privileged(&self) -> bool {
        true
    }

    async fn complete(&self, request: &VlmRequest) -> Result<VlmResponse, VlmError> {
        if self.predicate.is_none()
            && let Query::SkillSelection { instruction, .. } | Query::Parameter { instruction, .. } =
                &request.query
        {
            return Err(VlmError::Config(cannot_plan(instruction)));
        }
        let (answer, mut meta) = {
            let mut sim = self.handle.lock();
            match &request.query {
                Query::SkillSelection { skills, .. } => {
                    (self.skill_selection(&mut sim, skills), BTreeMap::new())
                }
                Query::Parameter {
                    skill,
                    parameter,
                    candidates,
                    ..
                } => self.parameter(&mut sim, skill, parameter, candidates),
                Query::Lesson => (
                    json!({"lesson": "[privileged oracle] the oracle draws no lessons; it reads ground truth"}),
                    BTreeMap::new(),
                ),
                Query::Other => {
                    return Err(VlmError::Config(
                        "the oracle answers only skill-selection, parameter and lesson questions"
                            .into(),
                    ));
                }
            }
        };
        let text = answer.to_string();
        meta.insert("privileged".to_string(), "true".to_string());
        Ok(VlmResponse {
            text,
            json: Some(answer),
            model: LABEL.into(),
            usage: Usage::default(),
            latency_ms: 0,
            retries: 0,
            meta,
            discarded: Vec::new(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn landmark(id: &str, mark: &str) -> CandidateInfo {
        CandidateInfo {
            id: mark.into(),
            explanation: format!("landmark {id}"),
            payload: json!({"landmark": id, "floor": 1, "pose": [0.0, 0.0, 0.0]}),
        }
    }

    #[test]
    fn set_state_templates_are_filled_from_one_parameter_and_matched_with_the_rest_open() {
        let c = landmark("kitchen_1", "B");
        let key = "light.{{ room.landmark }}";
        assert_eq!(
            fill_template(key, "room", GeneratorKind::Landmarks, &c),
            "light.kitchen_1"
        );
        // alone, the generator's display field (the landmark id); the mark by its field name
        assert_eq!(
            fill_template(
                "{{room}}/{{ room.mark }}",
                "room",
                GeneratorKind::Landmarks,
                &c
            ),
            "kitchen_1/B"
        );
        // another parameter's placeholder stays open
        let two = fill_template(
            "{{ dev }}.{{ room.landmark }}",
            "room",
            GeneratorKind::Landmarks,
            &c,
        );
        assert!(glob_match(&blanked(&two), "light.kitchen_1"));
        assert!(!glob_match(&blanked(&two), "light.kitchen_2"));
        assert!(glob_match(&blanked(" off "), "off"));
        assert!(!glob_match(&blanked("off"), "on"));
        assert!(glob_match(&blanked("a{{ x }}b{{ y }}c"), "aXbYc"));
        assert!(!glob_match(&blanked("a{{ x }}b{{ y }}c"), "aXYc"));
        assert!(!glob_match(&blanked("ab{{ x }}ba"), "aba"), "no overlap");
    }
}
