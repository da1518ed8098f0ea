//! The checks of a building that need its maps: landmarks in free, known space the robot fits
//! in, walking edges the planner can drive, elevator cabs, doors and panels where the robot can
//! use them, scene doors in a wall opening, edge doors that a scene defines, and objects some
//! free pose can reach. Planning uses geom's A* on the map inflated by the robot's footprint
//! radius — the planner `bumble route`, the simulator and the oracle use.
//!
//! Each check runs only on floors whose map loaded; `check` notes the others as skipped.

use crate::diag::{Diagnostic, Pos, codes};
use crate::diag::{pos, unknown, value_pos, word_pos};
use crate::load::FromFile;
use crate::model::{Building, RobotSettings, Scene};
use bumble_geom::nalgebra::Point2;
use bumble_geom::{
    Footprint, InflatedMap, OccupancyGrid, Overlay, PlanError, Planner, Pose2, reachable_within,
};
use std::collections::BTreeMap;

/// One floor with a loaded map, and that map inflated by the footprint radius.
struct Space<'a> {
    grid: &'a OccupancyGrid,
    inflated: InflatedMap,
}

/// What a map says about a point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Cell {
    /// Free, and the robot fits (not within its radius of a wall or unknown cell).
    Fits,
    /// Free, but within the robot's radius of a wall or unknown cell.
    Tight,
    /// A wall or obstacle.
    Occupied,
    /// Never seen by the mapping run.
    Unknown,
    /// Outside the map.
    Outside,
}

impl Space<'_> {
    fn cell(&self, x: f64, y: f64) -> Cell {
        let Some(c) = self.grid.world_to_cell(x, y) else {
            return Cell::Outside;
        };
        if self.grid.is_occupied(c) {
            Cell::Occupied
        } else if !self.grid.is_free(c) {
            Cell::Unknown
        } else if self.inflated.is_blocked(c) {
            Cell::Tight
        } else {
            Cell::Fits
        }
    }
}

fn describe(cell: Cell, radius_m: f64) -> String {
    match cell {
        Cell::Fits => "free".into(),
        Cell::Tight => format!(
            "closer than the robot's footprint radius ({radius_m:.2} m) to a wall or unknown cell"
        ),
        Cell::Occupied => "in an occupied cell (a wall or obstacle)".into(),
        Cell::Unknown => "in an unknown cell (space the map never saw)".into(),
        Cell::Outside => "outside the map".into(),
    }
}

/// Runs the space checks of one building.
pub(crate) fn check_space(
    file: &str,
    bld: &Building,
    floors: &BTreeMap<i32, Option<OccupancyGrid>>,
    scenes: &[FromFile<Scene>],
    robot: &RobotSettings,
    sources: &BTreeMap<String, String>,
    diags: &mut Vec<Diagnostic>,
) {
    let text = sources.get(file).map(String::as_str);
    let radius = robot.footprint_radius_m;
    let spaces: BTreeMap<i32, Space<'_>> = floors
        .iter()
        .filter_map(|(f, g)| {
            let g = g.as_ref()?;
            let inflated = InflatedMap::new(g, radius).ok()?;
            Some((*f, Space { grid: g, inflated }))
        })
        .collect();
    let mut planner = Planner::new();

    // landmarks: known, free space the robot fits in (occupied and outside are E042/E043)
    let mut fits: BTreeMap<&str, (i32, Pose2)> = BTreeMap::new();
    for l in &bld.landmarks {
        let Some(sp) = spaces.get(&l.floor.value) else {
            continue;
        };
        let [x, y, yaw] = l.pose.value;
        match sp.cell(x, y) {
            Cell::Fits => {
                fits.insert(&l.id.value, (l.floor.value, Pose2::new(x, y, yaw)));
            }
            c @ (Cell::Unknown | Cell::Tight) => diags.push(
                Diagnostic::error(
                    codes::LANDMARK_SPACE,
                    file,
                    pos(&l.pose),
                    format!(
                        "landmark `{}` at ({x}, {y}) lies {} on floor {}",
                        l.id.value,
                        describe(c, radius),
                        l.floor.value
                    ),
                )
                .hint("move the pose into free space the robot fits in (see it with `bumble map`)"),
            ),
            Cell::Occupied | Cell::Outside => {}
        }
    }

    // walking edges: the planner finds a path between their landmarks
    for e in bld.edges.iter().filter(|e| e.via.is_none()) {
        let (Some((fa, a)), Some((fb, b))) = (
            fits.get(e.from.value.as_str()),
            fits.get(e.to.value.as_str()),
        ) else {
            continue;
        };
        if fa != fb {
            continue;
        }
        let Some(sp) = spaces.get(fa) else { continue };
        if let Err(err) = planner.plan(&sp.inflated, &[], a.position(), b.position()) {
            diags.push(
                Diagnostic::error(
                    codes::EDGE_NO_PATH,
                    file,
                    pos(&e.from),
                    format!(
                        "the robot cannot drive from `{}` to `{}` on floor {fa}: {}",
                        e.from.value,
                        e.to.value,
                        plan_reason(&err)
                    ),
                )
                .hint(format!(
                    "open the way on the map, or move a landmark (the robot needs {:.2} m from walls)",
                    radius
                )),
            );
        }
    }

    // edge doors: a scene defines each
    let mut door_ids: Vec<&str> = scenes
        .iter()
        .flat_map(|s| s.value.doors.iter().map(|d| d.id.value.as_str()))
        .collect();
    door_ids.sort_unstable();
    door_ids.dedup();
    for e in &bld.edges {
        if let Some(d) = &e.door
            && !door_ids.contains(&d.as_str())
        {
            let at = word_pos(text, d, e.from.referenced.line(), pos(&e.from));
            diags.push(unknown(
                codes::BAD_EDGE,
                file,
                at,
                format!(
                    "edge `{}` → `{}` goes through door `{d}`, which no scene of the building defines",
                    e.from.value, e.to.value
                ),
                d,
                "doors of the scenes",
                &door_ids,
            ));
        }
    }

    // elevators: the cab and the door point in free space, and the robot can drive out
    for el in &bld.elevators {
        for st in &el.stops {
            let Some(sp) = spaces.get(&st.floor.value) else {
                continue;
            };
            // a placeholder stop (no cab or door yet) is warned about in `check`
            let cab = st
                .cab
                .as_ref()
                .map(|c| (c, sp.cell(c.value[0], c.value[1])));
            // the cab or the door point (`part`) at `[x, y]`, where the robot cannot be
            let lies = |part: &str, at: Pos, [x, y]: [f64; 2], cell: Cell, hint: &str| {
                let message = format!(
                    "elevator `{}` {part} on floor {} at ({x}, {y}) lies {}",
                    el.id.value,
                    st.floor.value,
                    describe(cell, radius)
                );
                Diagnostic::error(codes::ELEVATOR_POSE, file, at, message).hint(hint)
            };
            if let Some((at, cell)) = cab
                && cell != Cell::Fits
            {
                let [cx, cy, _] = at.value;
                diags.push(lies(
                    "cab",
                    pos(at),
                    [cx, cy],
                    cell,
                    "the cab pose is where the robot stands inside the elevator: put it in the cab's free space",
                ));
            }
            if let Some([dx, dy]) = st.door {
                let door = sp.cell(dx, dy);
                if matches!(door, Cell::Occupied | Cell::Unknown | Cell::Outside) {
                    let at = value_pos(text, "door", st.floor.referenced.line());
                    diags.push(lies(
                        "door",
                        at,
                        [dx, dy],
                        door,
                        "the door point is the middle of the elevator's doorway, in free space",
                    ));
                }
            }
            let Some((at, Cell::Fits)) = cab else {
                continue;
            };
            let [cx, cy, cyaw] = at.value;
            let exit = bld.landmarks.iter().find(|l| {
                l.floor.value == st.floor.value
                    && l.elevator.as_ref().is_some_and(|e| e.value == el.id.value)
            });
            if let Some(l) = exit
                && let Some((_, lp)) = fits.get(l.id.value.as_str())
                && let Err(err) = planner.plan(
                    &sp.inflated,
                    &[],
                    Pose2::new(cx, cy, cyaw).position(),
                    lp.position(),
                )
            {
                diags.push(
                    Diagnostic::error(
                        codes::ELEVATOR_POSE,
                        file,
                        pos(at),
                        format!(
                            "the robot cannot drive out of elevator `{}` on floor {} to landmark `{}`: {}",
                            el.id.value,
                            st.floor.value,
                            l.id.value,
                            plan_reason(&err)
                        ),
                    )
                    .hint("the cab and its landmark must be joined by free space through the doorway; a SLAM map made while the doors were closed has a wall across it: clear the doorway's cells in the PGM"),
                );
            }
        }
    }

    for s in scenes {
        let stext = sources.get(&s.file).map(String::as_str);
        check_scene_space(&s.file, &s.value, &spaces, robot, stext, diags);
    }
}

fn plan_reason(err: &PlanError) -> String {
    match err {
        PlanError::NoPath => "no free path joins them on the map".into(),
        other => other.to_string(),
    }
}

fn furniture_overlays(scene: &Scene, floor: i32) -> Vec<Overlay> {
    scene
        .furniture
        .iter()
        .filter(|f| f.floor.value == floor)
        .map(|f| {
            Overlay::from_footprint(
                f.id.value.clone(),
                &Footprint::Rectangle {
                    half_x_m: f.size_m[0] / 2.0,
                    half_y_m: f.size_m[1] / 2.0,
                },
                Pose2::new(f.center.value[0], f.center.value[1], f.yaw_rad),
            )
        })
        .collect()
}

fn check_scene_space(
    file: &str,
    scene: &Scene,
    spaces: &BTreeMap<i32, Space<'_>>,
    robot: &RobotSettings,
    text: Option<&str>,
    diags: &mut Vec<Diagnostic>,
) {
    // doors: the middle in free space, an end at a wall (a door closes an opening)
    for d in &scene.doors {
        let Some(sp) = spaces.get(&d.floor.value) else {
            continue;
        };
        let [ax, ay] = d.from;
        let [bx, by] = d.to;
        let (mx, my) = ((ax + bx) / 2.0, (ay + by) / 2.0);
        let mid = sp.cell(mx, my);
        let near_wall = |x: f64, y: f64| wall_within(sp.grid, x, y, 0.3);
        let at = value_pos(text, "from", d.id.referenced.line());
        let misplaced = if matches!(mid, Cell::Occupied | Cell::Unknown | Cell::Outside) {
            Some(format!(
                "door `{}`: its middle ({mx:.2}, {my:.2}) lies {} on floor {}",
                d.id.value,
                describe(mid, 0.0),
                d.floor.value
            ))
        } else if !near_wall(ax, ay) && !near_wall(bx, by) {
            Some(format!(
                "door `{}` on floor {} is not in a wall opening: no wall within 0.3 m of either end",
                d.id.value, d.floor.value
            ))
        } else {
            None
        };
        if let Some(message) = misplaced {
            diags.push(
                Diagnostic::error(codes::DOOR_PLACEMENT, file, at, message)
                    .hint("a door spans a wall opening: `from` and `to` are the two jambs"),
            );
        }
    }
    // elevator panels: a pose the robot fits at within arm reach
    for p in &scene.elevator_panels {
        let Some(sp) = spaces.get(&p.floor) else {
            continue;
        };
        let [x, y] = p.at;
        let overlays = furniture_overlays(scene, p.floor);
        if !reachable_within(
            &sp.inflated,
            &overlays,
            Point2::new(x, y),
            robot.arm_reach_m,
        ) {
            diags.push(
                Diagnostic::error(
                    codes::ELEVATOR_POSE,
                    file,
                    value_pos(text, "at", p.elevator.referenced.line()),
                    format!(
                        "elevator `{}` panel on floor {} at ({x}, {y}): no pose the robot fits at is within arm reach ({:.2} m)",
                        p.elevator.value, p.floor, robot.arm_reach_m
                    ),
                )
                .hint("put the panel on the wall next to free space (a call panel beside the doorway, a cab panel inside the cab)"),
            );
        }
    }
    // fixed objects: some free pose within arm reach
    for o in &scene.objects {
        let placed = match (&o.on, o.floor, o.at) {
            (Some(on), _, at) => scene
                .furniture
                .iter()
                .find(|f| f.id.value == on.value)
                .map(|f| {
                    let off = at.unwrap_or([0.0, 0.0]);
                    let q = Pose2::new(f.center.value[0], f.center.value[1], f.yaw_rad)
                        .transform_point(Point2::new(off[0], off[1]));
                    (f.floor.value, q)
                }),
            (None, Some(fl), Some([x, y])) => Some((fl, Point2::new(x, y))),
            _ => None,
        };
        let Some((fl, q)) = placed else { continue };
        let Some(sp) = spaces.get(&fl) else { continue };
        let overlays = furniture_overlays(scene, fl);
        // the arm reaches the object's side, not its centre
        let half_m = o.size_m[0].max(o.size_m[1]) / 2.0;
        if !reachable_within(&sp.inflated, &overlays, q, robot.arm_reach_m + half_m) {
            diags.push(
                Diagnostic::warning(
                    codes::OBJECT_UNREACHABLE,
                    file,
                    pos(&o.id),
                    format!(
                        "object `{}` at ({:.2}, {:.2}) on floor {fl}: no pose the robot fits at is within arm reach ({:.2} m)",
                        o.id.value, q.x, q.y, robot.arm_reach_m
                    ),
                )
                .hint("move it (or its furniture) to where the robot can stand next to it"),
            );
        }
    }
}

/// Whether an occupied cell lies within `r_m` of a point.
fn wall_within(grid: &OccupancyGrid, x: f64, y: f64, r_m: f64) -> bool {
    let res = grid.resolution_m();
    let n = (r_m / res).ceil() as i32;
    for i in -n..=n {
        for j in -n..=n {
            let (qx, qy) = (x + f64::from(i) * res, y + f64::from(j) * res);
            if (qx - x).hypot(qy - y) <= r_m
                && grid
                    .world_to_cell(qx, qy)
                    .is_some_and(|c| grid.is_occupied(c))
            {
                return true;
            }
        }
    }
    false
}
