//! Pushes: scoring a push by where the push primitive's own sweep leaves the object, and
//! planning rows of chairs (`aligned`, `objects_near`).

use super::{
    Intent, Memo, Oracle, PushMode, Row, VISIBLE_PX, View, direction_vector, pixel_counts,
    same_pose, visible_counts, wrap_angle,
};
use crate::judge::matches;
use crate::primitives::PushEnd;
use crate::world::{Sim, Thing};
use bumble_bundle::model::{ObjectFilter, Predicate};
use bumble_bundle::spec::Direction;
use bumble_geom::Pose2;
use bumble_geom::plan::PlanError;
use nalgebra::{Point2, Vector2};
use std::collections::BTreeMap;

impl Oracle {
    /// Where an object would end after a push in a map direction: (end, travelled, hit).
    pub(super) fn simulate_push(
        sim: &Sim,
        robot: Point2<f64>,
        instance: u32,
        dir: Vector2<f64>,
        distance_m: f64,
    ) -> Option<(Pose2, bool)> {
        let Some(Thing::Object(i)) = sim.thing(instance) else {
            return None;
        };
        // the push primitive's own sweep
        match sim
            .push_sweep(i, robot, dir.y.atan2(dir.x), distance_m)
            .ok()?
        {
            PushEnd::Free { end, .. } => Some((end, false)),
            PushEnd::Hit { end, .. } => Some((end, true)),
            PushEnd::Stuck(_) => None,
        }
    }

    /// Scores a push by a robot at `robot` for its mode (higher is better; None: not worth doing).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn push_score(
        &self,
        sim: &Sim,
        robot: Point2<f64>,
        instance: u32,
        mode: &PushMode,
        row: Option<&Row>,
        dir: Vector2<f64>,
        distance_m: f64,
    ) -> Option<f64> {
        let (end, hit) = Self::simulate_push(sim, robot, instance, dir, distance_m)?;
        let Some(Thing::Object(i)) = sim.thing(instance) else {
            return None;
        };
        match mode {
            PushMode::Clear(goal) => {
                if hit {
                    return None;
                }
                let mut overlays = sim.overlays(sim.robot.floor, Some(&sim.objects[i].id));
                let mut moved = sim.objects[i].clone();
                moved.pose = end;
                overlays.push(moved.overlay());
                let floor = sim.robot.floor;
                let to = Pose2::new(goal.x, goal.y, 0.0);
                let clear = match sim.world.plan(floor, sim.robot.pose, to, &overlays) {
                    Ok(_) => true,
                    Err(PlanError::Blocked { by }) => !by.contains(&moved.id),
                    Err(_) => false,
                };
                let path = sim.world.plan(floor, sim.robot.pose, to, &[]).ok()?;
                let off = path
                    .points
                    .iter()
                    .map(|p| moved.overlay().distance_m(*p))
                    .fold(f64::INFINITY, f64::min);
                Some(if clear { 100.0 + off } else { off })
            }
            PushMode::Row => {
                let row = row?;
                if hit {
                    return None;
                }
                if let Some((c, within)) = row.near
                    && (end.position() - c).norm() > within - 0.1
                    && (end.position() - c).norm() > (sim.objects[i].pose.position() - c).norm()
                {
                    return None;
                }
                let before =
                    (row.normal.dot(&sim.objects[i].pose.position().coords) - row.offset_m).abs();
                let after = (row.normal.dot(&end.position().coords) - row.offset_m).abs();
                (after < before - 0.1).then_some(before - after)
            }
        }
    }

    /// The `objects_near` limit the task puts on the objects of `filter` (landmark position and
    /// radius), if any.
    pub(super) fn near_limit(
        &self,
        sim: &Sim,
        filter: &ObjectFilter,
    ) -> Option<(Point2<f64>, f64)> {
        fn find<'a>(p: &'a Predicate, filter: &ObjectFilter) -> Option<(&'a str, f64)> {
            match p {
                Predicate::ObjectsNear {
                    filter: f,
                    landmark,
                    within_m,
                    ..
                } if f == filter => Some((landmark.as_str(), *within_m)),
                Predicate::AllOf(ps) | Predicate::AnyOf(ps) => {
                    ps.iter().find_map(|p| find(p, filter))
                }
                _ => None,
            }
        }
        let (landmark, within) = find(self.predicate.as_ref()?, filter)?;
        Some((sim.landmark(landmark)?.pose.position(), within))
    }

    /// The row the objects are pushed into, chosen from the robot's heading: along or across the
    /// view, through one of the objects, the one that needs the least pushing (then residues of
    /// the push step, then closeness to the robot).
    pub(super) fn plan_row(
        sim: &Sim,
        chairs: &[Point2<f64>],
        step: f64,
        near: Option<(Point2<f64>, f64)>,
    ) -> Row {
        let yaw = sim.robot.pose.yaw_rad;
        let here = sim.robot.pose.position();
        let mut best: Option<((f64, f64), Row)> = None;
        for normal in [
            Vector2::new(-yaw.sin(), yaw.cos()),
            Vector2::new(yaw.cos(), yaw.sin()),
        ] {
            let lat: Vec<f64> = chairs.iter().map(|p| normal.dot(&p.coords)).collect();
            for &c in &lat {
                let total: f64 = lat.iter().map(|l| (l - c).abs()).sum();
                let resid = lat
                    .iter()
                    .map(|l| {
                        let r = (l - c).rem_euclid(step);
                        r.min(step - r)
                    })
                    .fold(0.0, f64::max);
                let key = (
                    (total / step).round() + resid / step,
                    (normal.dot(&here.coords) - c).abs(),
                );
                if best.as_ref().is_none_or(|b| key < b.0) {
                    best = Some((
                        key,
                        Row {
                            normal,
                            offset_m: c,
                            near,
                        },
                    ));
                }
            }
        }
        best.map_or(
            Row {
                normal: Vector2::new(1.0, 0.0),
                offset_m: 0.0,
                near,
            },
            |b| b.1,
        )
    }

    /// The map direction the push generator calls `forward` for `instance` and a robot at
    /// `pose`: from the base to the centroid of the thing's points in `view` when that is a frame
    /// taken from `pose` showing it (what perception reports, so the directions are the
    /// candidates' own), else to the thing's centre.
    fn push_forward(
        sim: &Sim,
        pose: Pose2,
        instance: u32,
        view: Option<View<'_>>,
    ) -> Option<Vector2<f64>> {
        let Some(Thing::Object(i)) = sim.thing(instance) else {
            return None;
        };
        let at = view
            .filter(|v| v.frame.base_pose == pose)
            .and_then(|v| v.centroid(instance))
            .unwrap_or_else(|| sim.objects[i].pose.position());
        let to = at - pose.position();
        Some(if to.norm() > 1e-6 {
            to.normalize()
        } else {
            direction_vector(Direction::Forward, pose.yaw_rad)
        })
    }

    /// The gain (metres toward the row) of the best push of `instance` by a robot at `pose`,
    /// in the directions the push generator offers there (`view`: see [`Self::push_forward`]).
    pub(super) fn row_push_from(
        &self,
        sim: &Sim,
        pose: Pose2,
        instance: u32,
        row: &Row,
        view: Option<View<'_>>,
    ) -> Option<f64> {
        let (step_m, directions) = self.push_options()?;
        let Some(Thing::Object(i)) = sim.thing(instance) else {
            return None;
        };
        if sim.objects[i].distance_from(pose.position()) > sim.robot.push_range_m {
            return None;
        }
        let forward = Self::push_forward(sim, pose, instance, view)?;
        let axis = forward.y.atan2(forward.x);
        directions
            .iter()
            .map(|&d| direction_vector(d, axis))
            .filter_map(|v| {
                self.push_score(
                    sim,
                    pose.position(),
                    instance,
                    &PushMode::Row,
                    Some(row),
                    v,
                    step_m,
                )
            })
            .max_by(f64::total_cmp)
    }

    /// The first of `chairs` a robot at `pose` would see and could push toward the row.
    pub(super) fn row_pushable_at(
        &self,
        sim: &mut Sim,
        pose: Pose2,
        chairs: &[(u32, String, Point2<f64>)],
        row: &Row,
    ) -> Option<String> {
        let k = sim.robot.camera.intrinsics;
        let half_fov = (f64::from(k.width) / 2.0 / k.fx).atan();
        for (instance, id, p) in chairs {
            let to = p - pose.position();
            let bearing = wrap_angle(to.y.atan2(to.x) - pose.yaw_rad);
            if bearing.abs() > half_fov + 0.05 {
                continue;
            }
            if self
                .row_push_from(sim, pose, *instance, row, None)
                .is_some()
                && Self::pixels_from(sim, pose, *instance) >= VISIBLE_PX + 10
            {
                return Some(id.clone());
            }
        }
        None
    }

    pub(super) fn row_step(
        &self,
        filter: &ObjectFilter,
        sim: &mut Sim,
        memo: &mut Memo,
    ) -> Option<(Intent, String, String)> {
        let chairs: Vec<(u32, String, Point2<f64>, i32)> = sim
            .objects
            .iter()
            .filter(|o| matches(filter, o) && o.on_floor())
            .map(|o| (o.instance, o.id.clone(), o.pose.position(), o.floor))
            .collect();
        let floor = chairs.first()?.3;
        let n = chairs.len() as f64;
        let c = chairs
            .iter()
            .fold(Vector2::zeros(), |a, o| a + o.2.coords / n);
        let room = sim.nearest_landmark(floor, Point2::from(c))?.clone();
        if sim.robot.floor != floor
            || sim.robot.in_elevator.is_some()
            || (memo.row.is_none()
                && (room.pose.position() - sim.robot.pose.position()).norm() >= 0.3)
        {
            return self.reach_landmark(sim, &room.id);
        }
        let (step, _) = self.push_options()?;
        if memo.row.is_none() {
            let near = self.near_limit(sim, filter);
            let points: Vec<Point2<f64>> = chairs.iter().map(|o| o.2).collect();
            memo.row = Some(Self::plan_row(sim, &points, step, near));
        }
        let row = memo.row.clone()?;
        let off_row: Vec<&(u32, String, Point2<f64>, i32)> = chairs
            .iter()
            .filter(|o| {
                let off = row.normal.dot(&o.2.coords) - row.offset_m;
                off.abs() > step / 2.0 + 0.01 && !memo.stuck.contains(&o.0)
            })
            .collect();
        if off_row.is_empty() {
            return None;
        }
        // a push from here
        let counts = visible_counts(sim);
        let here = sim.robot.pose;
        for o in &off_row {
            let visible = counts.get(&o.0).copied().unwrap_or(0) >= VISIBLE_PX;
            if visible
                && self
                    .row_push_from(sim, here, o.0, &row, View::latest(sim))
                    .is_some()
            {
                let off = row.normal.dot(&o.2.coords) - row.offset_m;
                return Some((
                    Intent::Push {
                        instance: o.0,
                        mode: PushMode::Row,
                    },
                    "push a chair into the row".into(),
                    format!("{} is {off:+.2} m off the row", o.1),
                ));
            }
        }
        // else a viewpoint (rendered from ground truth) from which one can be pushed, directly
        // or after one more viewpoint change, or from which one is in view
        let off_ids: Vec<(u32, String, Point2<f64>)> =
            off_row.iter().map(|o| (o.0, o.1.clone(), o.2)).collect();
        let options = self.view_options(sim);
        let mut best: Option<((u8, f64), usize, String)> = None;
        for (idx, (_, pose, _)) in options.iter().enumerate() {
            let revisits = memo
                .row_views
                .iter()
                .filter(|(f, v)| *f == floor && same_pose(*v, *pose))
                .count();
            if same_pose(*pose, here) || revisits >= 3 {
                continue;
            }
            let travel = (pose.position() - here.position()).norm();
            if let Some(id) = self.row_pushable_at(sim, *pose, &off_ids, &row) {
                if best.as_ref().is_none_or(|b| (0, travel) < b.0) {
                    best = Some(((0, travel), idx, id));
                }
                continue;
            }
            if best.as_ref().is_some_and(|b| b.0.0 == 0) {
                continue;
            }
            // one more hop: the options from there (the robot put there for the prediction)
            let saved = sim.robot.pose;
            sim.robot.pose = *pose;
            // what the robot would see there: the frame `navigate_near` would read from
            let there = sim.unshaded_frame_at(floor, *pose).ok();
            let counts_there: BTreeMap<u32, usize> = there
                .as_ref()
                .map(|(_, ids)| pixel_counts(ids))
                .unwrap_or_default();
            let second = self.view_options_with(
                sim,
                there
                    .as_ref()
                    .map(|(frame, instance)| View { frame, instance }),
            );
            let mut hop: Option<(f64, String)> = None;
            for (_, p2, _) in &second {
                if same_pose(*p2, *pose) || same_pose(*p2, here) {
                    continue;
                }
                let t = travel + (p2.position() - pose.position()).norm();
                if hop.as_ref().is_some_and(|h| h.0 <= t) {
                    continue;
                }
                if let Some(id) = self.row_pushable_at(sim, *p2, &off_ids, &row) {
                    hop = Some((t, id));
                }
            }
            sim.robot.pose = saved;
            if let Some((t, id)) = hop {
                if best.as_ref().is_none_or(|b| (1, t) < b.0) {
                    best = Some(((1, t), idx, id));
                }
                continue;
            }
            for o in &off_ids {
                if counts.get(&o.0).copied().unwrap_or(0) < VISIBLE_PX
                    && counts_there.get(&o.0).copied().unwrap_or(0) >= VISIBLE_PX + 10
                    && best.as_ref().is_none_or(|b| (2, travel) < b.0)
                {
                    best = Some(((2, travel), idx, o.1.clone()));
                }
                // else closer to a chair off the row (exploring)
                let d_there = (o.2 - pose.position()).norm();
                if d_there < (o.2 - here.position()).norm() - 0.2
                    && best.as_ref().is_none_or(|b| (3, d_there) < b.0)
                {
                    best = Some(((3, d_there), idx, o.1.clone()));
                }
            }
        }
        let Some(((rank, _), idx, id)) = best else {
            for o in &off_row {
                memo.stuck.insert(o.0);
            }
            return None;
        };
        let (intent, pose, subtask) = options.into_iter().nth(idx)?;
        memo.row_views.push((floor, pose));
        let why = match rank {
            0 => format!("from there {id} can be pushed toward the row"),
            1 => format!("from there {id} can be pushed toward the row after one more move"),
            2 => format!("from there {id} is in view"),
            _ => format!("{id} is not in view; that gets closer to it"),
        };
        Some(match &intent {
            Intent::Move(_) => (intent, subtask, why),
            _ => self.walk_to(sim, pose.position(), intent, subtask, why),
        })
    }
}
