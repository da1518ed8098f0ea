//! Scenes and tasks of a building: doors, furniture, objects on floors and furniture, and the
//! task predicates' references to categories, objects and landmarks.

use crate::diag::{Diagnostic, Pos, Unique, codes};
use crate::diag::{pos, unknown};
use crate::load::FromFile;
use crate::model::{ObjectFilter, Predicate};
use bumble_geom::OccupancyGrid;
use std::collections::{BTreeMap, BTreeSet};

pub(crate) fn floor_hint(floors: &BTreeMap<i32, Option<OccupancyGrid>>) -> String {
    format!(
        "the building's floors: {}",
        floors
            .keys()
            .map(|f| f.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    )
}

/// A field of a scene whose value is one of a few words.
struct Choice {
    field: &'static str,
    words: &'static [&'static str],
    hint: &'static str,
}

/// The arm that pushes a door open.
const OPENS_WITH: Choice = Choice {
    field: "opens_with",
    words: &["left", "right"],
    hint: "which arm pushes it open",
};

/// An object's shape.
const SHAPE: Choice = Choice {
    field: "shape",
    words: &["box", "cylinder"],
    hint: "shape: box | cylinder",
};

impl Choice {
    /// The error when `thing`'s value (at `at`) is none of the words.
    fn check(&self, file: &str, at: Pos, thing: &str, value: &str) -> Option<Diagnostic> {
        if self.words.contains(&value) {
            return None;
        }
        let words: Vec<String> = self.words.iter().map(|w| format!("`{w}`")).collect();
        let message = format!(
            "{thing}: {} must be {}, not `{value}`",
            self.field,
            words.join(" or ")
        );
        Some(Diagnostic::error(codes::WRONG_TYPE, file, at, message).hint(self.hint))
    }
}

pub(crate) fn check_scene(
    s: &FromFile<crate::model::Scene>,
    floors: &BTreeMap<i32, Option<OccupancyGrid>>,
    landmarks: &BTreeMap<&str, (i32, Pos)>,
    elevators: &BTreeMap<&str, BTreeSet<i32>>,
    diags: &mut Vec<Diagnostic>,
) {
    let file = s.file.as_str();
    let scene = &s.value;
    for st in &scene.start {
        if !landmarks.contains_key(st.landmark.value.as_str()) {
            diags.push(
                Diagnostic::error(
                    codes::SCENE_INVALID,
                    file,
                    pos(&st.landmark),
                    format!(
                        "start landmark `{}` is not a landmark of this building",
                        st.landmark.value
                    ),
                )
                .hint("use a landmark id from building.yaml"),
            );
        }
    }
    let mut furniture = BTreeSet::new();
    let mut furniture_ids = Unique::new(
        codes::DUPLICATE_ID,
        "furniture id",
        "ids must be unique in a scene",
    );
    for f in &scene.furniture {
        furniture.insert(f.id.value.as_str());
        diags.extend(furniture_ids.see(&f.id.value, file, pos(&f.id)));
        check_on_floor(
            file,
            pos(&f.center),
            &format!("furniture `{}`", f.id.value),
            f.floor.value,
            f.center.value,
            floors,
            diags,
        );
    }
    let mut doors = BTreeSet::new();
    let mut door_ids = Unique::new(
        codes::DUPLICATE_ID,
        "door id",
        "ids must be unique in a scene",
    );
    for d in &scene.doors {
        doors.insert(d.id.value.as_str());
        diags.extend(door_ids.see(&d.id.value, file, pos(&d.id)));
        if !floors.contains_key(&d.floor.value) {
            diags.push(
                Diagnostic::error(
                    codes::UNKNOWN_FLOOR,
                    file,
                    pos(&d.floor),
                    format!(
                        "door `{}` is on floor {}, which the building does not have",
                        d.id.value, d.floor.value
                    ),
                )
                .hint(floor_hint(floors)),
            );
        }
        let door = format!("door `{}`", d.id.value);
        diags.extend(OPENS_WITH.check(file, pos(&d.id), &door, &d.opens_with));
    }
    let mut objects = BTreeSet::new();
    let check_object = |o: &crate::model::ObjectSpec, diags: &mut Vec<Diagnostic>| {
        let object = format!("object `{}`", o.id.value);
        diags.extend(SHAPE.check(file, pos(&o.id), &object, &o.shape));
        if o.size_m.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            diags.push(
                Diagnostic::error(
                    codes::WRONG_TYPE,
                    file,
                    pos(&o.id),
                    format!("object `{}`: every size must be positive", o.id.value),
                )
                .hint("size_m is [width, depth, height] in metres"),
            );
        }
        if let Some(on) = &o.on {
            if !furniture.contains(on.value.as_str()) {
                diags.push(unknown(
                    codes::SCENE_INVALID,
                    file,
                    pos(on),
                    format!(
                        "object `{}` stands on unknown furniture `{}`",
                        o.id.value, on.value
                    ),
                    &on.value,
                    "furniture of this scene",
                    &furniture.iter().copied().collect::<Vec<_>>(),
                ));
            }
        } else if let (Some(fl), Some(at)) = (o.floor, o.at) {
            check_on_floor(
                file,
                pos(&o.id),
                &format!("object `{}`", o.id.value),
                fl,
                at,
                floors,
                diags,
            );
        }
    };
    let mut object_ids = Unique::new(
        codes::DUPLICATE_ID,
        "object id",
        "ids must be unique in a scene",
    );
    for o in &scene.objects {
        objects.insert(o.id.value.clone());
        diags.extend(object_ids.see(&o.id.value, file, pos(&o.id)));
        if o.on.is_none() && (o.floor.is_none() || o.at.is_none()) {
            diags.push(
                Diagnostic::error(
                    codes::MISSING_FIELD,
                    file,
                    pos(&o.id),
                    format!(
                        "object `{}` needs `on: <furniture>` or both `floor:` and `at:`",
                        o.id.value
                    ),
                )
                .hint("say where the object is"),
            );
        }
        check_object(o, diags);
    }
    for r in &scene.random {
        if r.count[0] > r.count[1] {
            diags.push(
                Diagnostic::error(
                    codes::SCENE_INVALID,
                    file,
                    Pos::FILE,
                    format!(
                        "random `{}`: count [{}, {}] has min > max",
                        r.role, r.count[0], r.count[1]
                    ),
                )
                .hint("count is [min, max]"),
            );
        }
        for o in &r.pool {
            check_object(o, diags);
        }
        for sl in &r.slots {
            if let Some(on) = &sl.on
                && !furniture.contains(on.as_str())
            {
                diags.push(
                    Diagnostic::error(
                        codes::SCENE_INVALID,
                        file,
                        Pos::FILE,
                        format!("random `{}`: slot on unknown furniture `{on}`", r.role),
                    )
                    .hint("name a furniture id of this scene"),
                );
            }
        }
        for d in &r.doors {
            if !doors.contains(d.as_str()) {
                diags.push(
                    Diagnostic::error(
                        codes::SCENE_INVALID,
                        file,
                        Pos::FILE,
                        format!("random `{}`: unknown door `{d}`", r.role),
                    )
                    .hint("name a door id of this scene"),
                );
            }
        }
    }
    for p in &scene.elevator_panels {
        match elevators.get(p.elevator.value.as_str()) {
            None => diags.push(unknown(
                codes::SCENE_INVALID,
                file,
                pos(&p.elevator),
                format!(
                    "elevator panel names unknown elevator `{}`",
                    p.elevator.value
                ),
                &p.elevator.value,
                "elevators of building.yaml",
                &elevators.keys().copied().collect::<Vec<_>>(),
            )),
            Some(served) if !served.contains(&p.floor) => diags.push(
                Diagnostic::error(
                    codes::ELEVATOR_FLOORS,
                    file,
                    pos(&p.elevator),
                    format!(
                        "elevator `{}` does not stop at floor {}",
                        p.elevator.value, p.floor
                    ),
                )
                .hint("panels belong on floors the elevator serves"),
            ),
            _ => {}
        }
    }
    for (k, v) in [
        ("nan_depth_prob", scene.faults.nan_depth_prob),
        ("lidar_dropout_prob", scene.faults.lidar_dropout_prob),
    ] {
        if !(0.0..=1.0).contains(&v) {
            diags.push(
                Diagnostic::error(
                    codes::SCENE_INVALID,
                    file,
                    Pos::FILE,
                    format!("faults.{k} = {v} is not a probability"),
                )
                .hint("use a number between 0 and 1"),
            );
        }
    }
}

fn check_on_floor(
    file: &str,
    at: Pos,
    what: &str,
    floor: i32,
    xy: [f64; 2],
    floors: &BTreeMap<i32, Option<OccupancyGrid>>,
    diags: &mut Vec<Diagnostic>,
) {
    match floors.get(&floor) {
        None => diags.push(
            Diagnostic::error(
                codes::UNKNOWN_FLOOR,
                file,
                at,
                format!("{what} is on floor {floor}, which the building does not have"),
            )
            .hint(floor_hint(floors)),
        ),
        Some(Some(g)) if !g.contains_world(xy[0], xy[1]) => diags.push(
            Diagnostic::error(
                codes::SCENE_INVALID,
                file,
                at,
                format!(
                    "{what} at ({}, {}) lies outside floor {floor}'s map",
                    xy[0], xy[1]
                ),
            )
            .hint("positions are in the floor map's frame (metres)"),
        ),
        _ => {}
    }
}

fn scene_categories(scene: &crate::model::Scene) -> BTreeSet<String> {
    let mut out: BTreeSet<String> = scene.objects.iter().map(|o| o.category.clone()).collect();
    for r in &scene.random {
        out.extend(r.pool.iter().map(|o| o.category.clone()));
    }
    out
}

fn scene_object_ids(scene: &crate::model::Scene) -> BTreeSet<String> {
    let mut out: BTreeSet<String> = scene.objects.iter().map(|o| o.id.value.clone()).collect();
    for r in &scene.random {
        out.extend(r.pool.iter().map(|o| o.id.value.clone()));
    }
    out
}

pub(crate) fn check_predicate(
    file: &str,
    locate: &dyn Fn(&str) -> Pos,
    task: &str,
    p: &Predicate,
    scene: &crate::model::Scene,
    landmarks: &BTreeMap<&str, (i32, Pos)>,
    diags: &mut Vec<Diagnostic>,
) {
    let check_filter = |f: &ObjectFilter, diags: &mut Vec<Diagnostic>| {
        if let Some(c) = &f.category {
            let cats = scene_categories(scene);
            if !cats.contains(c) {
                diags.push(
                    Diagnostic::error(codes::TASK_REFERENCE, file, locate(c), format!("task `{task}`: success names category `{c}`, which no object of scene `{}` has", scene.name.value))
                        .hint(format!("categories in the scene: {}", cats.into_iter().collect::<Vec<_>>().join(", "))),
                );
            }
        }
        if let Some(o) = &f.object
            && !scene_object_ids(scene).contains(o)
        {
            diags.push(
                Diagnostic::error(
                    codes::TASK_REFERENCE,
                    file,
                    locate(o),
                    format!(
                        "task `{task}`: success names object `{o}`, which scene `{}` does not have",
                        scene.name.value
                    ),
                )
                .hint("use an object id of the scene"),
            );
        }
    };
    let check_landmark = |l: &str, diags: &mut Vec<Diagnostic>| {
        if !landmarks.contains_key(l) {
            let ids: Vec<&str> = landmarks.keys().copied().collect();
            diags.push(unknown(
                codes::TASK_REFERENCE,
                file,
                locate(l),
                format!("task `{task}`: success names unknown landmark `{l}`"),
                l,
                "landmarks",
                &ids,
            ));
        }
    };
    match p {
        Predicate::Holding(f) => check_filter(f, diags),
        Predicate::RobotAt { landmark, .. } => check_landmark(landmark, diags),
        Predicate::ObjectsNear {
            filter, landmark, ..
        } => {
            check_filter(filter, diags);
            check_landmark(landmark, diags);
        }
        Predicate::Aligned { filter, .. } => check_filter(filter, diags),
        Predicate::State { key, .. } => {
            if !scene.state.contains_key(key) {
                diags.push(Diagnostic::error(codes::TASK_REFERENCE, file, locate(key), format!("task `{task}`: success names state `{key}`, which scene `{}` does not declare", scene.name.value)).hint("declare it under the scene's `state:`"));
            }
        }
        Predicate::AllOf(ps) | Predicate::AnyOf(ps) => {
            for q in ps {
                check_predicate(file, locate, task, q, scene, landmarks, diags);
            }
        }
    }
}
