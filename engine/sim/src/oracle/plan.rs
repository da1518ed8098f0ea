//! Planning: the next intent from the state — the goal's predicate, routes and floor changes,
//! what blocks the way, where to look from, and which base move helps.

use super::{
    CLEAR_RANGE_M, Intent, Memo, Oracle, PushMode, VISIBLE_PX, View, blanked, direction_vector,
    glob_match, pixel_counts, room_landmark, same_pose, visible_counts, wrap_angle,
};
use crate::judge::{self, matches};
use crate::world::{ButtonKind, Sim, Thing};
use bumble_bundle::model::{ObjectFilter, Predicate};
use bumble_bundle::spec::{Direction, PrimitiveSpec};
use bumble_core::FailureKind;
use bumble_geom::collision::footprint_collision;
use bumble_geom::plan::PlanError;
use bumble_geom::{Footprint, OccupancyGrid, Overlay, Pose2, SeenObstacles};
use bumble_world::{LandmarkNode, Leg};
use nalgebra::{Point2, Vector2};

impl Oracle {
    /// The next intent, a subtask and the reasoning.
    pub(super) fn decide(&self, sim: &mut Sim, memo: &mut Memo) -> (Intent, String, String) {
        let Some(pred) = &self.predicate else {
            return (
                Intent::Done,
                "stop".into(),
                "no success predicate: the oracle cannot plan this instruction".into(),
            );
        };
        if judge::evaluate(pred, sim).success {
            return (
                Intent::Done,
                "report completion".into(),
                "the task's success predicate holds".into(),
            );
        }
        match self.goal_step(pred, sim, memo) {
            Some(step) => step,
            None => (
                Intent::Done,
                "give up".into(),
                "no skill of the bundle can make progress on the predicate".into(),
            ),
        }
    }

    pub(super) fn goal_step(
        &self,
        pred: &Predicate,
        sim: &mut Sim,
        memo: &mut Memo,
    ) -> Option<(Intent, String, String)> {
        match pred {
            Predicate::AllOf(ps) => ps
                .iter()
                .filter(|p| !judge::evaluate(p, sim).success)
                .collect::<Vec<_>>()
                .into_iter()
                .find_map(|p| self.goal_step(p, sim, memo)),
            Predicate::AnyOf(ps) => ps.iter().find_map(|p| self.goal_step(p, sim, memo)),
            Predicate::Holding(filter) => self.hold_step(filter, sim, memo),
            Predicate::RobotAt { landmark, .. } => self.reach_landmark(sim, landmark),
            Predicate::Aligned { filter, .. } => self.row_step(filter, sim, memo),
            Predicate::ObjectsNear { filter, .. } => self.row_step(filter, sim, memo),
            Predicate::State { key, value } => self.state_step(sim, key, value),
        }
    }

    /// A `state` goal: a `set_state` skill whose key and value templates can render the wanted
    /// key and value, used where the key's landmark is (the simulator changes a state only
    /// near it, as a real switch is).
    pub(super) fn state_step(
        &self,
        sim: &Sim,
        key: &str,
        value: &str,
    ) -> Option<(Intent, String, String)> {
        let skill = self.skills.iter().find(|s| match &s.executor {
            PrimitiveSpec::SetState { key: k, value: v } => {
                glob_match(&blanked(k), key) && glob_match(&blanked(v), value)
            }
            _ => false,
        })?;
        if let Some(l) = sim.state_landmark(key) {
            let d = (l.pose.position() - sim.robot.pose.position()).norm();
            if l.floor != sim.robot.floor
                || sim.robot.in_elevator.is_some()
                || d > crate::primitives::STATE_REACH_M - 0.3
            {
                let id = l.id.clone();
                return self
                    .reach_landmark(sim, &id)
                    .map(|(i, sub, why)| (i, sub, format!("{why}; `{key}` is changed at {id}")));
            }
        }
        Some((
            Intent::SetState {
                skill: skill.name.clone(),
                key: key.to_string(),
                value: value.to_string(),
            },
            format!("set {key} to {value}"),
            format!(
                "the task wants state `{key}` = `{value}`; skill {} sets it",
                skill.name
            ),
        ))
    }

    /// Route to a landmark: elevator if on another floor, then walk (clearing the way).
    pub(super) fn reach_landmark(
        &self,
        sim: &Sim,
        landmark: &str,
    ) -> Option<(Intent, String, String)> {
        let l = sim.landmark(landmark)?;
        if let Some(step) = self.change_floor(sim, l) {
            return Some(step);
        }
        if (l.pose.position() - sim.robot.pose.position()).norm() < 0.3 {
            return None;
        }
        Some(self.walk_to(
            sim,
            l.pose.position(),
            Intent::GoTo(l.id.clone()),
            format!("go to {}", l.room.clone().unwrap_or_else(|| l.id.clone())),
            format!("landmark {} is on this floor", l.id),
        ))
    }

    /// Steps that bring the robot to the floor of `goal` (None when it is there and outside the
    /// cab), by the elevator the world's route takes from the landmark nearest the robot.
    pub(super) fn change_floor(
        &self,
        sim: &Sim,
        goal: &LandmarkNode,
    ) -> Option<(Intent, String, String)> {
        let floor = goal.floor;
        let here = sim.robot.floor;
        if let Some(e) = &sim.robot.in_elevator {
            return Some((
                Intent::Ride(floor),
                format!("ride the elevator to floor {floor}"),
                format!(
                    "the robot is inside elevator {e} on floor {here}; the goal is on floor {floor}"
                ),
            ));
        }
        if here == floor {
            return None;
        }
        let up = floor > here;
        let counts = visible_counts(sim);
        let p = sim.robot.pose.position();
        let call = sim.buttons.iter().find(|b| {
            b.floor == here
                && b.kind == ButtonKind::Call { up }
                && counts.get(&b.instance).copied().unwrap_or(0) >= 12
        });
        if let Some(b) = call {
            let d = (Point2::new(b.center.x, b.center.y) - p).norm();
            if d <= 1.4 {
                return Some((
                    Intent::Call { up },
                    format!("go to floor {floor} from floor {here}"),
                    format!(
                        "the {} call button is {d:.2} m away",
                        if up { "up" } else { "down" }
                    ),
                ));
            }
            // too far to press: on to the elevator landmark of the route (below); a
            // `navigate_near` skill cannot take a button (its candidates are objects)
        }
        // board where the route's first ride starts
        let start = sim.nearest_landmark(here, p)?;
        let route = sim.world.route(&start.id, &goal.id).ok()?;
        let board = route.legs.iter().find_map(|l| match l {
            Leg::Elevator { from, .. } => Some(from.as_str()),
            Leg::Walk { .. } => None,
        })?;
        let lm = sim.landmark(board)?;
        if (lm.pose.position() - p).norm() < 1.2 {
            // the call panel is not in view from the landmark: shift the base toward it
            let hidden = sim.buttons.iter().find(|b| {
                b.floor == here
                    && b.kind == ButtonKind::Call { up }
                    && lm.elevator.as_deref() == Some(b.elevator.as_str())
            })?;
            self.best_move(sim, hidden.instance, false)?;
            return Some((
                Intent::MoveToward(hidden.instance),
                "move the base so the elevator call buttons are in view".into(),
                "the call buttons are beside the elevator doors, out of the camera's view".into(),
            ));
        }
        Some(self.walk_to(
            sim,
            lm.pose.position(),
            Intent::GoTo(lm.id.clone()),
            format!("go to the elevator on floor {here}"),
            format!("the goal is on floor {floor}; the robot is on floor {here}"),
        ))
    }

    /// Either the navigation itself, or clearing what blocks it when the robot stands before it.
    pub(super) fn walk_to(
        &self,
        sim: &Sim,
        goal: Point2<f64>,
        nav: Intent,
        subtask: String,
        why: String,
    ) -> (Intent, String, String) {
        if let Some(step) = self.clear_step(sim, goal) {
            return step;
        }
        (nav, subtask, why)
    }

    /// The first overlay blocking the way to `goal`, along the static path.
    pub(super) fn first_blocker(sim: &Sim, goal: Point2<f64>) -> Option<(String, f64)> {
        let floor = sim.robot.floor;
        let fl = sim.floor(floor)?;
        let overlays = sim.overlays(floor, None);
        let start = sim.robot.pose.position();
        let to = Pose2::new(goal.x, goal.y, 0.0);
        let by = match sim.world.plan(floor, sim.robot.pose, to, &overlays) {
            Ok(_) => return None,
            Err(PlanError::Blocked { by }) => by,
            Err(PlanError::InCollision {
                which: bumble_geom::plan::Endpoint::Goal,
                by: Some(b),
                ..
            }) => vec![b],
            Err(_) => return None,
        };
        let path = sim.world.plan(floor, sim.robot.pose, to, &[]).ok()?;
        let r = fl.inflated.radius_m() + 0.05;
        let blocking: Vec<&Overlay> = overlays.iter().filter(|o| by.contains(&o.id)).collect();
        for p in &path.points {
            if let Some(o) = blocking.iter().find(|o| o.distance_m(*p) < r) {
                return Some((o.id.clone(), o.distance_m(start)));
            }
        }
        blocking
            .first()
            .map(|o| (o.id.clone(), o.distance_m(start)))
    }

    pub(super) fn clear_step(
        &self,
        sim: &Sim,
        goal: Point2<f64>,
    ) -> Option<(Intent, String, String)> {
        let (id, dist) = Self::first_blocker(sim, goal)?;
        if dist > CLEAR_RANGE_M {
            return None;
        }
        if let Some(di) = sim.doors.iter().position(|d| d.id == id) {
            if sim.door_in_front() == Some(di) {
                let side = sim.doors[di].opens_with;
                return Some((
                    Intent::Open(side),
                    "open the closed door in front".into(),
                    format!("a closed door blocks the way; it opens with the {side:?} arm"),
                ));
            }
            return None;
        }
        let obj = sim.object(&id)?;
        let counts = visible_counts(sim);
        let visible = counts.get(&obj.instance).copied().unwrap_or(0) >= VISIBLE_PX;
        if !obj.has_tag("pushable")
            || !visible
            || obj.distance_from(sim.robot.pose.position()) > sim.robot.push_range_m
        {
            return None;
        }
        Some((
            Intent::Push {
                instance: obj.instance,
                mode: PushMode::Clear(goal),
            },
            // the subtask reaches later prompts: only words a model could have (no category)
            "push the obstacle out of the way".to_string(),
            format!(
                "{} ({}) blocks the path {dist:.2} m ahead",
                obj.id, obj.category
            ),
        ))
    }

    pub(super) fn hold_step(
        &self,
        filter: &ObjectFilter,
        sim: &mut Sim,
        memo: &mut Memo,
    ) -> Option<(Intent, String, String)> {
        if sim.robot.holding.is_some() {
            return None;
        }
        let here = sim.robot.floor;
        let p = sim.robot.pose.position();
        let reach = sim.robot.arm_reach_m;
        // out of the arm's reach from every free spot around it (its half-extent allowed for):
        // never a target, however close the robot gets
        let unreachable = |o: &crate::world::SimObject| {
            !sim.floor(o.floor).is_some_and(|fl| {
                crate::world::arm_can_reach(
                    fl,
                    &sim.furniture,
                    o.pose.position(),
                    reach + 0.06 + o.size_m[0].max(o.size_m[1]) / 2.0,
                )
            })
        };
        let wanted =
            |o: &crate::world::SimObject| !o.held && matches(filter, o) && o.has_tag("graspable");
        let valid = |o: &crate::world::SimObject| wanted(o) && !unreachable(o);
        if !sim.objects.iter().any(valid) {
            let out_of_reach: Vec<String> = sim
                .objects
                .iter()
                .filter(|o| wanted(o))
                .map(|o| o.id.clone())
                .collect();
            if out_of_reach.is_empty() {
                return None;
            }
            return Some((
                Intent::Done,
                "report that the object is out of reach".into(),
                format!(
                    "unreachable: {} is beyond the arm's reach ({reach:.2} m) from every free spot around it",
                    out_of_reach.join(", ")
                ),
            ));
        }
        let counts = visible_counts(sim);
        let seen = |o: &crate::world::SimObject| {
            o.floor == here && counts.get(&o.instance).copied().unwrap_or(0) >= VISIBLE_PX
        };
        let kept = memo
            .target
            .as_ref()
            .and_then(|id| sim.object(id))
            .filter(|o| valid(o))
            // a target in view is preferred to one out of view
            .filter(|o| seen(o) || !sim.objects.iter().any(|x| valid(x) && seen(x)))
            .map(|o| o.id.clone());
        let target_id = match kept {
            Some(id) => id,
            None => {
                // nearest first on this floor, objects the arm can reach from free ground first
                let mut cands: Vec<(bool, bool, bool, f64, String)> = sim
                    .objects
                    .iter()
                    .filter(|o| valid(o))
                    .map(|o| {
                        let reachable = sim.floor(o.floor).is_some_and(|fl| {
                            crate::world::arm_can_reach(
                                fl,
                                &sim.furniture,
                                o.pose.position(),
                                reach + 0.06,
                            )
                        });
                        (
                            o.floor != here,
                            !reachable,
                            !seen(o),
                            (o.pose.position() - p).norm(),
                            o.id.clone(),
                        )
                    })
                    .collect();
                cands.sort_by(|a, b| {
                    a.0.cmp(&b.0)
                        .then(a.1.cmp(&b.1))
                        .then(a.2.cmp(&b.2))
                        .then(a.3.total_cmp(&b.3))
                        .then(a.4.cmp(&b.4))
                });
                cands.first()?.4.clone()
            }
        };
        memo.target = Some(target_id.clone());
        let target = sim.object(&target_id)?.clone();
        let what = format!(
            "{} ({})",
            target.id,
            target
                .label
                .clone()
                .unwrap_or_else(|| target.category.clone())
        );
        let room = room_landmark(sim, target.floor, target.pose.position()).cloned();
        if let Some(step) = room.as_ref().and_then(|r| self.change_floor(sim, r)) {
            return Some((
                step.0,
                step.1,
                format!("{}; the target {what} is on floor {}", step.2, target.floor),
            ));
        }
        let visible = counts.get(&target.instance).copied().unwrap_or(0) >= VISIBLE_PX;
        let d = target.distance_from(p);
        if visible && d <= reach {
            let nan_before = matches!(&sim.last, Some((prim, o)) if prim == "pick" && o.failure == Some(FailureKind::DepthInvalid));
            if nan_before && self.best_move(sim, target.instance, true).is_some() {
                return Some((
                    Intent::MoveToward(target.instance),
                    "reposition the base to see the object again".into(),
                    "the last grasp failed on NaN depth; move the base and look again".into(),
                ));
            }
            return Some((
                Intent::Pick(target.instance),
                // what the instruction asks for, not the label or category the simulator knows
                "pick up the object the instruction asks for".to_string(),
                format!("{what} is {d:.2} m away, within reach"),
            ));
        }
        if visible && d <= 1.3 && self.best_move(sim, target.instance, false).is_some() {
            return Some((
                Intent::MoveToward(target.instance),
                "move the base closer to the object".into(),
                format!("{what} is {d:.2} m away, beyond the arm's reach"),
            ));
        }
        if target.floor != here {
            // no way to change floors from here: never walk to a landmark of another floor
            return None;
        }
        let room = room?;
        let at_room = (room.pose.position() - p).norm() < 0.3;
        if let Some(step) = self.view_step(sim, memo, &target, &what, at_room) {
            return Some(step);
        }
        let room_visited = memo
            .visited
            .iter()
            .any(|(f, v)| *f == room.floor && same_pose(*v, room.pose));
        if !at_room && !room_visited {
            return Some(self.walk_to(
                sim,
                room.pose.position(),
                Intent::GoTo(room.id.clone()),
                format!(
                    "go to the {}",
                    room.room.clone().unwrap_or_else(|| room.id.clone())
                ),
                format!("{what} is near landmark {}", room.id),
            ));
        }
        None
    }

    /// Where `navigate_near` would take the robot for a thing it chose in `view`: the
    /// primitive's own first goal, from the thing's pixels there (its segment) over the view's
    /// depth and the costmap `seen`. Exact for the latest frame, and for a pose the robot is
    /// only imagined at when `view` is rendered there.
    pub(super) fn near_pose(
        sim: &Sim,
        seen: &SeenObstacles,
        view: View<'_>,
        instance: u32,
    ) -> Option<Pose2> {
        let fl = sim.floor(sim.robot.floor)?;
        bumble_core::approach::goals(view.frame, &view.mask(instance), &fl.inflated, Some(seen))
            .ok()?
            .into_iter()
            .next()
    }

    /// Pixels of `instance` a frame taken from `pose` on the robot's floor would show.
    pub(super) fn pixels_from(sim: &mut Sim, pose: Pose2, instance: u32) -> usize {
        let floor = sim.robot.floor;
        sim.instance_pixels_at(floor, pose, instance).unwrap_or(0)
    }

    /// The viewpoints one step away: next to a visible object, a landmark of this floor, a base
    /// move (each with the pose it leads to).
    pub(super) fn view_options(&self, sim: &Sim) -> Vec<(Intent, Pose2, String)> {
        self.view_options_with(sim, View::latest(sim))
    }

    /// [`Self::view_options`] for the robot's pose with `view` the frame taken there (None:
    /// nothing in view).
    pub(super) fn view_options_with(
        &self,
        sim: &Sim,
        view: Option<View<'_>>,
    ) -> Vec<(Intent, Pose2, String)> {
        let floor = sim.robot.floor;
        let here = sim.robot.pose;
        let mut options: Vec<(Intent, Pose2, String)> = Vec::new();
        let near = self.skill_for(&Intent::Near(0)).is_some();
        let seen = if near && view.is_some() {
            sim.seen_obstacles(floor)
        } else {
            None
        };
        if let (Some(seen), Some(view), true) = (&seen, view, near) {
            for (&id, &n) in &pixel_counts(view.instance) {
                if n < VISIBLE_PX {
                    continue;
                }
                let Some(Thing::Object(_)) = sim.thing(id) else {
                    continue;
                };
                if let Some(pose) = Self::near_pose(sim, seen, view, id) {
                    options.push((
                        Intent::Near(id),
                        pose,
                        "go next to the object in view".to_string(),
                    ));
                }
            }
        }
        if self.skill_for(&Intent::GoTo(String::new())).is_some() {
            for l in sim.landmarks().iter().filter(|l| l.floor == floor) {
                options.push((
                    Intent::GoTo(l.id.clone()),
                    l.pose,
                    format!("go to {}", l.room.clone().unwrap_or_else(|| l.id.clone())),
                ));
            }
        }
        if let Some((step_m, directions)) = self.move_options() {
            for &dir in directions {
                let v = direction_vector(dir, here.yaw_rad);
                if self.move_free(sim, v * step_m) {
                    let q = here.position() + v * step_m;
                    options.push((
                        Intent::Move(dir),
                        Pose2::new(q.x, q.y, here.yaw_rad),
                        format!("move the base {}", dir.name()),
                    ));
                }
            }
        }
        options
    }

    /// A change of viewpoint that brings the target into view (within reach when it can): next
    /// to a visible object, to a landmark of this floor, or a base move; each predicted pose is
    /// rendered from ground truth. Poses already decided from are not revisited. Without a pose
    /// that shows the target, a move that gets closer to it when the robot is near it.
    pub(super) fn view_step(
        &self,
        sim: &mut Sim,
        memo: &Memo,
        target: &crate::world::SimObject,
        what: &str,
        at_room: bool,
    ) -> Option<(Intent, String, String)> {
        let floor = sim.robot.floor;
        let here = sim.robot.pose;
        let reach = sim.robot.arm_reach_m;
        let k = sim.robot.camera.intrinsics;
        let half_fov = (f64::from(k.width) / 2.0 / k.fx).atan();
        let mut options = self.view_options(sim);
        let d_now = target.distance_from(here.position());
        let explore = at_room || d_now <= 5.0;
        let mut best: Option<((u8, f64), usize, usize)> = None;
        for (k, (_, pose, _)) in options.iter().enumerate() {
            if same_pose(*pose, here)
                || memo
                    .visited
                    .iter()
                    .any(|(f, v)| *f == floor && same_pose(*v, *pose))
            {
                continue;
            }
            let d = target.distance_from(pose.position());
            let to = target.pose.position() - pose.position();
            let bearing = wrap_angle(to.y.atan2(to.x) - pose.yaw_rad);
            let in_fov = bearing.abs() <= half_fov + 0.05;
            let px = if d <= 6.0 && in_fov {
                Self::pixels_from(sim, *pose, target.instance)
            } else {
                0
            };
            let seen = px >= VISIBLE_PX + 10;
            let rank = if seen && d <= reach {
                0
            } else if seen {
                1
            } else if explore && in_fov && d < d_now - 0.2 {
                2
            } else if explore && d < d_now - 0.2 {
                3
            } else {
                continue;
            };
            if best.is_none_or(|b| (rank, d) < b.0) {
                best = Some(((rank, d), k, px));
            }
        }
        let ((rank, d), k, px) = best?;
        let (intent, pose, subtask) = options.swap_remove(k);
        let why = match rank {
            0 => format!("from there {what} is in view ({px} px) and within reach ({d:.2} m)"),
            1 => format!("from there {what} is in view ({px} px), {d:.2} m away"),
            _ => format!("{what} is not in view; that gets closer to it ({d:.2} m)"),
        };
        Some(match &intent {
            Intent::Move(_) => (intent, subtask, why),
            _ => self.walk_to(sim, pose.position(), intent, subtask, why),
        })
    }

    /// Whether a base move by `delta` (map frame) is collision-free.
    pub(super) fn move_free(&self, sim: &Sim, delta: Vector2<f64>) -> bool {
        let Some(fl) = sim.floor(sim.robot.floor) else {
            return false;
        };
        let overlays = sim.overlays(sim.robot.floor, None);
        let foot = Footprint::Circle {
            radius_m: sim.robot.footprint_radius_m,
        };
        free_along(sim, &fl.grid, &overlays, &foot, delta)
    }

    /// The best feasible base move of the move skill toward an object (or, with `any`, any
    /// feasible move that keeps it within reach).
    pub(super) fn best_move(
        &self,
        sim: &Sim,
        instance: u32,
        any: bool,
    ) -> Option<(Direction, f64)> {
        let (step_m, offered) = self.move_options()?;
        let dist: Box<dyn Fn(Point2<f64>) -> f64> = match sim.thing(instance)? {
            Thing::Object(i) => {
                let o = sim.objects[i].clone();
                Box::new(move |p| o.distance_from(p))
            }
            Thing::Button(i) => {
                let c = Point2::new(sim.buttons[i].center.x, sim.buttons[i].center.y);
                Box::new(move |p| (p - c).norm())
            }
            _ => return None,
        };
        let fl = sim.floor(sim.robot.floor)?;
        let overlays = sim.overlays(sim.robot.floor, None);
        let foot = Footprint::Circle {
            radius_m: sim.robot.footprint_radius_m,
        };
        let here = sim.robot.pose.position();
        let now = match sim.thing(instance) {
            Some(Thing::Button(b)) => {
                let to = Point2::new(sim.buttons[b].center.x, sim.buttons[b].center.y) - here;
                let bearing = (to.y.atan2(to.x) - sim.robot.pose.yaw_rad + std::f64::consts::PI)
                    .rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI;
                bearing.abs() + (dist(here) - 1.3).max(0.0)
            }
            _ => dist(here),
        };
        let mut best: Option<(Direction, f64)> = None;
        // ties go to the first in this order of preference
        let preference = [
            Direction::Forward,
            Direction::Left,
            Direction::Right,
            Direction::Backward,
        ];
        for name in preference.into_iter().filter(|d| offered.contains(d)) {
            let v = direction_vector(name, sim.robot.pose.yaw_rad);
            let p = sim.robot.pose.position() + v * step_m;
            if !free_along(sim, &fl.grid, &overlays, &foot, v * step_m) {
                continue;
            }
            let d = match sim.thing(instance) {
                // a button: bring it into view and reach (bearing in radians plus distance beyond reach)
                Some(Thing::Button(b)) => {
                    let c = Point2::new(sim.buttons[b].center.x, sim.buttons[b].center.y);
                    let to = c - p;
                    let bearing = (to.y.atan2(to.x) - sim.robot.pose.yaw_rad
                        + std::f64::consts::PI)
                        .rem_euclid(std::f64::consts::TAU)
                        - std::f64::consts::PI;
                    bearing.abs() + (dist(p) - 1.3).max(0.0)
                }
                _ => dist(p),
            };
            let ok = if any {
                d <= sim.robot.arm_reach_m
            } else {
                d < now - 0.1
            };
            if ok && best.as_ref().is_none_or(|b| d < b.1) {
                best = Some((name, d));
            }
        }
        best
    }
}

/// Whether the robot's footprint, its pose moved by `delta` (map frame), is free of `grid`
/// and `overlays` halfway and at the end.
fn free_along(
    sim: &Sim,
    grid: &OccupancyGrid,
    overlays: &[Overlay],
    foot: &Footprint,
    delta: Vector2<f64>,
) -> bool {
    [0.5, 1.0].iter().all(|f| {
        let q = sim.robot.pose.position() + delta * *f;
        matches!(
            footprint_collision(
                grid,
                overlays,
                foot,
                Pose2::new(q.x, q.y, sim.robot.pose.yaw_rad)
            ),
            Ok(None)
        )
    })
}
