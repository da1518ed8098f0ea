//! Where the robot stands to act on an object: the free cells next to its footprint on the
//! floor map, minus the dynamic overlays and the obstacles the robot sees
//! ([`SeenObstacles`]), best first. `navigate_near` uses it in the simulator and on a robot; the
//! decision loop uses it for the ground pose of each perceived object.

use nalgebra::{Point2, Point3};

use crate::map::Cell;
use crate::plan::{InflatedMap, Planner};
use crate::pose::Pose2;
use crate::seen::SeenObstacles;
use crate::shape::Overlay;

/// The free ground pose next to an object, facing it: among the cells the robot may stand on
/// (`map` inflated by the robot radius, plus `overlays`) whose centre lies in the ring between the
/// robot radius ([`InflatedMap::radius_m`], so the robot does not overlap the object) and
/// `max_standoff_m` from the object's footprint (its map-frame points projected to the floor), the one closest to the
/// footprint, ties within one cell broken by closeness to `robot` (the approach side). The yaw
/// faces the footprint's centroid. None when no such cell exists or the input is empty/non-finite.
pub fn approach_pose(
    map: &InflatedMap,
    overlays: &[Overlay],
    object_points_map: &[Point3<f64>],
    robot: Point2<f64>,
    max_standoff_m: f64,
) -> Option<Pose2> {
    approach_poses(
        map,
        None,
        overlays,
        object_points_map,
        robot,
        max_standoff_m,
        1,
    )
    .into_iter()
    .next()
}

/// A next-best approach pose stands at least this far from every pose offered before it: the
/// cell beside a goal Nav2 rejected would most likely be rejected for the same reason.
pub const APPROACH_ALTERNATIVE_SPACING_M: f64 = 0.3;

/// Up to `max_count` approach poses, best first: the first is [`approach_pose`]'s (with `seen`
/// obstacles blocking as well), the next ones the best remaining candidates (closest to the
/// footprint, then to `robot`) each at least [`APPROACH_ALTERNATIVE_SPACING_M`] from the ones
/// before: what `navigate_near` tries in turn when navigation rejects a goal. `seen` are the
/// obstacles the robot sees beyond the floor map (a costmap, a grid from its depth frame, or the
/// simulator's true obstacles as one), so the pose is not inside furniture the map lacks.
pub fn approach_poses(
    map: &InflatedMap,
    seen: Option<&SeenObstacles>,
    overlays: &[Overlay],
    object_points_map: &[Point3<f64>],
    robot: Point2<f64>,
    max_standoff_m: f64,
    max_count: usize,
) -> Vec<Pose2> {
    let grid = map.grid();
    if !(max_standoff_m.is_finite() && max_standoff_m > 0.0)
        || grid.width() == 0
        || grid.height() == 0
        || max_count == 0
    {
        return Vec::new();
    }
    // footprint as a deduplicated set of grid cells (points off the grid are kept as points)
    let mut foot: Vec<Point2<f64>> = Vec::new();
    let mut seen_cells = std::collections::HashSet::new();
    for p in object_points_map
        .iter()
        .filter(|p| p.x.is_finite() && p.y.is_finite())
    {
        let key = grid.world_to_cell(p.x, p.y).map(|c| (c.x, c.y));
        match key {
            Some(k) if !seen_cells.insert(k) => {}
            Some(k) => foot.push(grid.cell_to_world(Cell { x: k.0, y: k.1 })),
            None => foot.push(Point2::new(p.x, p.y)),
        }
    }
    if foot.is_empty() {
        return Vec::new();
    }
    let c = foot
        .iter()
        .fold(nalgebra::Vector2::zeros(), |a, p| a + p.coords)
        / foot.len() as f64;
    let (lo, hi) = crate::shape::bounds_of(&foot);
    // one planner per thread: its overlay rasters outlive the call (see `Planner::rasterise`)
    thread_local! {
        static PLANNER: std::cell::RefCell<Planner> = std::cell::RefCell::new(Planner::new());
    }
    let ranked = PLANNER.with_borrow_mut(|planner| {
        planner.set_overlays(map, overlays);
        approach_cells(map, planner, seen, &foot, lo, hi, robot, max_standoff_m)
    });
    let mut out: Vec<Point2<f64>> = Vec::new();
    for p in ranked {
        if out.len() >= max_count {
            break;
        }
        if out
            .iter()
            .all(|q| (p - q).norm() >= APPROACH_ALTERNATIVE_SPACING_M)
        {
            out.push(p);
        }
    }
    out.into_iter()
        .map(|p| Pose2::new(p.x, p.y, (c.y - p.y).atan2(c.x - p.x)))
        .collect()
}

/// [`approach_poses`]'s search, with `planner` holding the overlays: the centres of the cells
/// the robot may stand on, best first. The best are those within one cell of the footprint's
/// nearest, by closeness to `robot`; after them the rest, by closeness to the footprint.
#[allow(clippy::too_many_arguments)]
fn approach_cells(
    map: &InflatedMap,
    planner: &Planner,
    seen: Option<&SeenObstacles>,
    foot: &[Point2<f64>],
    lo: Point2<f64>,
    hi: Point2<f64>,
    robot: Point2<f64>,
    max_standoff_m: f64,
) -> Vec<Point2<f64>> {
    let grid = map.grid();
    let res = grid.resolution_m();
    let (gx0, gy0, gx1, gy1) = grid.grid_box(lo, hi, max_standoff_m + res);
    let clamp = |v: f64, hi: u32| v.floor().clamp(0.0, f64::from(hi)) as u32;
    let mut candidates: Vec<(f64, f64, Cell)> = Vec::new();
    for y in clamp(gy0, grid.height())..clamp(gy1 + 1.0, grid.height()) {
        for x in clamp(gx0, grid.width())..clamp(gx1 + 1.0, grid.width()) {
            let cell = Cell { x, y };
            let p = grid.cell_to_world(cell);
            let d = foot
                .iter()
                .map(|f| (p - f).norm())
                .fold(f64::INFINITY, f64::min);
            if d > max_standoff_m
                || d < map.radius_m()
                || planner.blocked_with_overlays(map, cell)
                || seen.is_some_and(|s| s.blocks(p))
            {
                continue;
            }
            let dr = (p - robot).norm();
            candidates.push((d, if dr.is_finite() { dr } else { 0.0 }, cell));
        }
    }
    let d_min = candidates.iter().map(|c| c.0).fold(f64::INFINITY, f64::min);
    let near = |c: &(f64, f64, Cell)| c.0 <= d_min + res;
    candidates.sort_by(|a, b| {
        near(b).cmp(&near(a)).then_with(|| {
            if near(a) {
                a.1.total_cmp(&b.1).then(a.0.total_cmp(&b.0))
            } else {
                a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1))
            }
            .then(a.2.cmp(&b.2))
        })
    });
    candidates
        .into_iter()
        .map(|(_, _, cell)| grid.cell_to_world(cell))
        .collect()
}
