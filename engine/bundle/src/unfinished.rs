//! The warnings for a building that is drawn but not finished: what a person still has to fill
//! in after `bumble building init` proposed it from a SLAM map — the building's description
//! and its floors' names (W008), the rooms of its landmarks (W009), the goal images not yet
//! photographed (W010), and the elevator stops that are placeholders (W011). None of them stops
//! a run: the loop shows a grey tile for a missing image and rides no placeholder elevator, and
//! a placeholder stop keeps lint from calling its floor unreachable (E051) until it is filled.

use crate::diag::{Diagnostic, Pos, codes, pos};
use crate::fsio::{self, Root};
use crate::model::{Building, Landmark};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// What W008 tells a building without a description.
const DESCRIPTION_HINT: &str =
    "add `description:` with a sentence on what the building is (an office floor, a lab, a depot)";
/// What W008 tells a floor without a name.
const FLOOR_NAME_HINT: &str = "add `name:` (ground, first, basement…): the prompts name the robot's floor by it and the floors generator offers it";
/// What W009 tells a landmark without a room.
const ROOM_HINT: &str = "add `room:` (kitchen, corridor, office…): the model reads it beside the landmark's image when it picks where to go";

/// Whether a text a person writes is missing or blank.
fn blank(text: Option<&str>) -> bool {
    text.is_none_or(|t| t.trim().is_empty())
}

/// W008: a building without a description, floors without a name (the prompts call a floor by
/// it: "on floor 2 (first)", and the floors generator offers it by name).
pub(crate) fn check_descriptions(file: &str, bld: &Building, diags: &mut Vec<Diagnostic>) {
    let mut unwritten: Vec<(Pos, String, &str)> = Vec::new();
    if blank(bld.description.as_deref()) {
        let message = format!("building `{}` has no description", bld.name.value);
        unwritten.push((pos(&bld.name), message, DESCRIPTION_HINT));
    }
    for f in bld.floors.iter().filter(|f| blank(f.name.as_deref())) {
        let message = format!("floor {} has no name", f.id.value);
        unwritten.push((pos(&f.id), message, FLOOR_NAME_HINT));
    }
    for (at, message, hint) in unwritten {
        diags.push(Diagnostic::warning(codes::DESCRIPTION_MISSING, file, at, message).hint(hint));
    }
}

/// W009: a landmark that names no room and stands at no elevator: the model choosing where to
/// go reads only its id beside its image.
pub(crate) fn check_landmark_rooms(file: &str, bld: &Building, diags: &mut Vec<Diagnostic>) {
    let roomless = |l: &&Landmark| l.elevator.is_none() && blank(l.room.as_deref());
    for l in bld.landmarks.iter().filter(roomless) {
        let message = format!("landmark `{}` names no room", l.id.value);
        let at = pos(&l.id);
        diags.push(
            Diagnostic::warning(codes::LANDMARK_ROOM_MISSING, file, at, message).hint(ROOM_HINT),
        );
    }
}

/// W010: a landmark whose goal image does not exist yet (`rel`, relative to the bundle).
/// Returns whether it was missing (then nothing else is checked about the image).
pub(crate) fn landmark_image_missing(
    root: &Root,
    file: &str,
    l: &Landmark,
    rel: &Path,
    building: &str,
    diags: &mut Vec<Diagnostic>,
) -> bool {
    if fsio::exists(root, rel) {
        return false;
    }
    diags.push(
        Diagnostic::warning(
            codes::LANDMARK_IMAGE_MISSING,
            file,
            pos(&l.image),
            format!(
                "landmark `{}` has no goal image yet: `{}` does not exist",
                l.id.value,
                Root::display(rel)
            ),
        )
        .hint(format!(
            "photograph it from the robot (`bumble landmarks capture --robot ros2 --building {building} --start <landmark> --landmark {}`), render it in the simulator (`bumble sim render-landmarks --building {building}`), or add the picture; until then the model sees a grey tile",
            l.id.value
        )),
    );
    true
}

/// The floors of each elevator whose stop is a placeholder (no `cab` or `door` yet).
pub(crate) fn placeholder_stops(bld: &Building) -> BTreeMap<&str, BTreeSet<i32>> {
    let mut out: BTreeMap<&str, BTreeSet<i32>> = BTreeMap::new();
    for e in &bld.elevators {
        for s in e.stops.iter().filter(|s| s.placed().is_none()) {
            out.entry(e.id.value.as_str())
                .or_default()
                .insert(s.floor.value);
        }
    }
    out
}

/// Whether an elevator placeholder stands on floor `a` or `b`: the floors are not joined yet
/// because the elevator is not filled in, which W011 says.
pub(crate) fn joined_later(pending: &BTreeMap<&str, BTreeSet<i32>>, a: i32, b: i32) -> bool {
    pending.values().any(|f| f.contains(&a) || f.contains(&b))
}

/// W011: every elevator stop that is a placeholder.
pub(crate) fn check_elevator_placeholders(file: &str, bld: &Building, diags: &mut Vec<Diagnostic>) {
    for e in &bld.elevators {
        for s in e.stops.iter().filter(|s| s.placed().is_none()) {
            let missing = match (&s.cab, &s.door) {
                (None, None) => "no cab pose and no door point",
                (None, Some(_)) => "no cab pose",
                _ => "no door point",
            };
            let id = &e.id.value;
            let hint = if bld.floors.len() < 2 {
                "a building of one floor needs no elevator: delete `elevators:` (or fill the stop in once another floor is mapped)".to_string()
            } else {
                format!(
                    "find the elevator on the map (`bumble map`), set `cab: [x_m, y_m, yaw_rad]` (inside the cab, facing the doors) and `door: [x_m, y_m]` (the middle of the doorway, its cells cleared in the PGM), add `elevator: {id}` to the landmark where the robot waits on this floor, and join the floors with an edge `{{ from: <landmark>, to: <landmark>, via: {id} }}`"
                )
            };
            diags.push(
                Diagnostic::warning(
                    codes::ELEVATOR_PLACEHOLDER,
                    file,
                    pos(&s.floor),
                    format!(
                        "elevator `{id}` has {missing} on floor {} yet: nothing can ride it there",
                        s.floor.value
                    ),
                )
                .hint(hint),
            );
        }
    }
}
