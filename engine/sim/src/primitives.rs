//! Observation and the executor primitives, with the failure modes the paper lists: blocked
//! paths (chairs, wet-floor signs, closed doors), lidar dropouts, collisions, arm reach, NaN
//! depth, non-graspable objects, pushes that hit walls, doors pushed on the hinge side, elevator
//! buttons pressed from the wrong place. Targets are resolved from the instance buffer of the
//! frame they were segmented in: the robot acts on what is there, never on an id it was told.

use crate::render::{INSTANCE_CEILING, INSTANCE_FLOOR, INSTANCE_NONE, INSTANCE_WALL};
use crate::world::{ButtonKind, KEPT_FRAMES, Sim, StoredFrame, Thing};
use bumble_core::{
    BackendError, ButtonAction, FailureKind, Frame, Observation, Outcome, PrimitiveCall,
    RobotState, Side, Target,
};
use bumble_geom::collision::{footprint_collision, sweep_push};
use bumble_geom::plan::PlanError;
use bumble_geom::{Footprint, Obstacle, Overlay, OverlayShape, Pose2, PushOutcome};
use nalgebra::{Point2, Vector2};
use rand::Rng;
use std::collections::BTreeSet;
use std::sync::Arc;

/// How far from a blocking obstacle the robot stops (so the next frame shows it).
const STOP_BEFORE_M: f64 = 1.0;
/// How far away a button may be pressed from.
const BUTTON_REACH_M: f64 = 1.5;
/// How far in front a door may be opened from.
const DOOR_REACH_M: f64 = 1.5;
/// How near the landmark a `set_state` key names the robot must be to change that state.
pub(crate) const STATE_REACH_M: f64 = 2.0;

/// What a target's pixels show in its frame.
pub(crate) struct Resolved {
    pub thing: Thing,
    pub invalid_fraction: f64,
}

fn round3(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

fn overlay_center(o: &Overlay) -> Point2<f64> {
    match &o.shape {
        OverlayShape::Disc { center, .. } => *center,
        OverlayShape::Segment { a, b } => nalgebra::center(a, b),
        OverlayShape::Polygon { vertices } => {
            let s = vertices.iter().fold(Vector2::zeros(), |a, p| a + p.coords);
            Point2::from(s / vertices.len().max(1) as f64)
        }
    }
}

/// Where a pushed object ends ([`Sim::push_sweep`]).
#[derive(Debug, Clone)]
pub(crate) enum PushEnd {
    /// It travelled the whole distance.
    Free {
        /// Its pose after the push.
        end: Pose2,
        /// How far it went.
        travelled_m: f64,
    },
    /// It hit something and stopped.
    Hit {
        /// Its pose after the push.
        end: Pose2,
        /// How far it went.
        moved_m: f64,
        /// What it hit and where.
        contact: bumble_geom::collision::Collision,
    },
    /// It already touches something at its start.
    Stuck(bumble_geom::collision::Collision),
}

impl Sim {
    /// Renders a frame from the robot's head camera, applies the depth fault, keeps its
    /// instance buffer and returns the observation.
    pub fn observe(&mut self) -> Result<Observation, BackendError> {
        let (floor, pose) = (self.robot.floor, self.robot.pose);
        let out = self
            .render_at(floor, pose)
            .map_err(|e| BackendError(e.to_string()))?;
        let mut depth = out.depth_m;
        // The paper's NaN-depth failure: a depth camera loses an object's surface (shiny cans,
        // dark or thin things) from one viewpoint and not the next. Each object's depth is
        // invalid in this frame with probability nan_depth_prob, so whichever object a decision
        // chooses has invalid depth with that probability. One draw per object of the scene,
        // in scene order, in every frame: the fault stream does not depend on the probability
        // or on what is in view.
        let nan: BTreeSet<u32> = self
            .objects
            .iter()
            .map(|o| o.instance)
            .collect::<Vec<_>>()
            .into_iter()
            .filter(|_| self.fault_rng.random::<f64>() < self.nan_depth_prob)
            .collect();
        if !nan.is_empty() {
            for (d, id) in depth.iter_mut().zip(out.instance.iter()) {
                if nan.contains(id) {
                    *d = f32::NAN;
                }
            }
        }
        let seq = self.next_seq;
        self.next_seq += 1;
        let depth = Arc::new(depth);
        let frame = Frame {
            seq,
            width: out.width,
            height: out.height,
            rgb: Arc::new(out.rgb),
            depth_m: depth.clone(),
            camera: self.robot.camera,
            base_pose: pose,
        };
        self.frames.push_back(StoredFrame {
            seq,
            floor,
            base_pose: pose,
            instance: Arc::new(out.instance),
            depth_m: depth,
            width: out.width,
            texts: Arc::new(out.texts),
            frame: frame.clone(),
        });
        while self.frames.len() > KEPT_FRAMES {
            self.frames.pop_front();
        }
        Ok(Observation {
            frame,
            state: self.robot_state(),
        })
    }

    /// The robot's state as the robot knows it.
    pub fn robot_state(&self) -> RobotState {
        RobotState {
            building: self.building.clone(),
            floor: self.robot.floor,
            floor_name: self
                .world
                .floor(self.robot.floor)
                .and_then(|f| f.name.clone()),
            pose: self.robot.pose,
            nearest_landmark: self
                .nearest_landmark(self.robot.floor, self.robot.pose.position())
                .map(|l| l.id.clone()),
            holding: self.robot.holding.is_some(),
            in_elevator: self.robot.in_elevator.clone(),
        }
    }

    /// What the pixels of `mask` in frame `frame_seq` show (the majority scene thing, when at
    /// least a quarter of the mask shows things rather than walls and floor).
    pub(crate) fn resolve(&self, target: &Target) -> Result<Resolved, Outcome> {
        let frame = self.stored_frame(target.frame_seq).ok_or_else(|| {
            Outcome::fail(
                FailureKind::InvalidCall,
                format!(
                    "the target comes from frame {}, which is no longer available; observe again",
                    target.frame_seq
                ),
            )
        })?;
        if frame.floor != self.robot.floor {
            return Err(Outcome::fail(
                FailureKind::InvalidCall,
                "the target was seen on another floor",
            ));
        }
        let w = frame.width as usize;
        if target.mask.width() != frame.width
            || target.mask.height() as usize * w != frame.instance.len()
        {
            return Err(Outcome::fail(
                FailureKind::InvalidCall,
                "the target's mask does not match the camera image size",
            ));
        }
        let mut counts: std::collections::BTreeMap<u32, usize> = std::collections::BTreeMap::new();
        let (mut total, mut invalid) = (0usize, 0usize);
        for (x, y) in target.mask.iter() {
            let i = y as usize * w + x as usize;
            total += 1;
            let d = frame.depth_m[i];
            if !(d.is_finite() && d > 0.0) {
                invalid += 1;
            }
            let id = frame.instance[i];
            if ![
                INSTANCE_NONE,
                INSTANCE_FLOOR,
                INSTANCE_CEILING,
                INSTANCE_WALL,
            ]
            .contains(&id)
            {
                *counts.entry(id).or_default() += 1;
            }
        }
        let best = counts.iter().max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(a.0)));
        match best {
            Some((&id, &n)) if n * 4 >= total.max(1) => match self.thing(id) {
                Some(thing) => Ok(Resolved {
                    thing,
                    invalid_fraction: invalid as f64 / total.max(1) as f64,
                }),
                None => Err(Outcome::fail(
                    FailureKind::InvalidCall,
                    "nothing the robot can act on is under the selected segment",
                )),
            },
            _ => Err(Outcome::fail(
                FailureKind::InvalidCall,
                "nothing the robot can act on is under the selected segment",
            )),
        }
    }

    /// Executes one primitive call.
    pub fn execute(&mut self, call: &PrimitiveCall) -> Outcome {
        let out = match call {
            PrimitiveCall::NavigateToPose {
                landmark,
                floor,
                pose,
            } => self.navigate_to_pose(landmark.as_deref(), *floor, *pose),
            PrimitiveCall::NavigateNear { target } => self.navigate_near(target),
            PrimitiveCall::MoveBaseRelative {
                direction,
                dx_m,
                dy_m,
            } => self.move_base(direction, *dx_m, *dy_m),
            PrimitiveCall::Pick { target } => self.pick(target),
            PrimitiveCall::Push {
                target,
                direction,
                direction_map,
                distance_m,
            } => self.push(target, direction, *direction_map, *distance_m),
            PrimitiveCall::OpenDoor { side } => self.open_door(*side),
            PrimitiveCall::PressButton { target, action } => self.press_button(target, *action),
            PrimitiveCall::SetState { key, value } => self.set_state(key, value),
            PrimitiveCall::Done { answer } => {
                self.finished = Some(answer.clone());
                Outcome::ok()
            }
        };
        self.last = Some((call.name().to_string(), out.clone()));
        out
    }

    /// `set_state`: a state whose key names a landmark (`light.kitchen_1`) is changed there, as
    /// a real switch is: the robot must be on that floor (else `WrongFloor`) and within
    /// [`STATE_REACH_M`] of the landmark (else `OutOfReach`). A key naming no landmark has no
    /// place and is changed from anywhere.
    fn set_state(&mut self, key: &str, value: &str) -> Outcome {
        if let Some(o) = self.not_in_cab() {
            return o;
        }
        if let Some(l) = self.state_landmark(key) {
            if l.floor != self.robot.floor {
                return Outcome::fail(
                    FailureKind::WrongFloor,
                    format!(
                        "`{key}` is changed at {} on floor {}, but the robot is on floor {}: take the elevator first",
                        l.id, l.floor, self.robot.floor
                    ),
                );
            }
            let d = (l.pose.position() - self.robot.pose.position()).norm();
            if d > STATE_REACH_M {
                return Outcome::fail(
                    FailureKind::OutOfReach,
                    format!(
                        "`{key}` is changed at {}, {d:.2} m away: go within {STATE_REACH_M} m of it first",
                        l.id
                    ),
                )
                .with("distance_m", round3(d));
            }
        }
        let old = self.state.insert(key.to_string(), value.to_string());
        Outcome::ok().with("key", key.to_string()).with(
            "previous",
            old.map_or(serde_json::Value::Null, serde_json::Value::from),
        )
    }

    fn not_in_cab(&self) -> Option<Outcome> {
        self.robot.in_elevator.as_ref().map(|_| {
            Outcome::fail(
                FailureKind::ElevatorState,
                "the robot is inside the elevator; press a floor button to ride it first",
            )
        })
    }

    fn navigate_to_pose(&mut self, landmark: Option<&str>, floor: i32, pose: Pose2) -> Outcome {
        if let Some(o) = self.not_in_cab() {
            return o;
        }
        if floor != self.robot.floor {
            let what = landmark.map_or("that pose".to_string(), |l| format!("landmark {l}"));
            return Outcome::fail(
                FailureKind::WrongFloor,
                format!(
                    "{what} is on floor {floor}, but the robot is on floor {}; take the elevator",
                    self.robot.floor
                ),
            );
        }
        if !pose.is_finite() {
            return Outcome::fail(FailureKind::InvalidCall, "the goal pose is not finite");
        }
        if self.fault_rng.random::<f64>() < self.lidar_dropout_prob {
            return Outcome::fail(
                FailureKind::SensorFault,
                "lidar dropout: the robot lost localisation and stopped",
            );
        }
        self.drive_to(pose)
    }

    /// Plans to `goal` with the floor's overlays; when an overlay blocks the way, drives along
    /// the static path to about a metre before it and turns to face it, like a local planner.
    /// Drives to `goal` as Nav2 would; a failure says where the robot ended up (`ended_at`), as
    /// the ROS 2 backend's does.
    fn drive_to(&mut self, goal: Pose2) -> Outcome {
        let o = self.drive_to_inner(goal);
        if o.success {
            o
        } else {
            o.with(
                "ended_at",
                bumble_core::approach::pose_detail(self.robot.pose),
            )
        }
    }

    fn drive_to_inner(&mut self, goal: Pose2) -> Outcome {
        let floor = self.robot.floor;
        let world = Arc::clone(&self.world);
        let Some(fl) = world.floor(floor) else {
            return Outcome::fail(FailureKind::Backend, format!("floor {floor} has no map"));
        };
        let overlays = self.overlays(floor, None);
        let start = self.robot.pose.position();
        let blockers = match world.plan(floor, self.robot.pose, goal, &overlays) {
            Ok(path) => {
                self.robot.pose = goal;
                return Outcome::ok().with("path_length_m", round3(path.length_m));
            }
            Err(PlanError::Blocked { by }) => by,
            Err(PlanError::InCollision {
                which: bumble_geom::plan::Endpoint::Goal,
                by: Some(by),
                ..
            }) => vec![by],
            Err(PlanError::InCollision {
                which: bumble_geom::plan::Endpoint::Start,
                by,
                ..
            }) => {
                return Outcome::fail(
                    FailureKind::Collision,
                    format!(
                        "the robot is boxed in{}",
                        if by.is_some() {
                            " by an obstacle"
                        } else {
                            " by a wall"
                        }
                    ),
                );
            }
            Err(e) => {
                return Outcome::fail(
                    FailureKind::NoPath,
                    format!("no path to the goal on this floor's map ({e})"),
                );
            }
        };
        let Ok(path) = world.plan(floor, self.robot.pose, goal, &[]) else {
            return Outcome::fail(
                FailureKind::NoPath,
                "no path to the goal on this floor's map",
            );
        };
        let blocking: Vec<&Overlay> = overlays
            .iter()
            .filter(|o| blockers.contains(&o.id))
            .collect();
        let r = fl.inflated.radius_m() + 0.05;
        let hit = path.points.iter().enumerate().find_map(|(i, p)| {
            blocking
                .iter()
                .find(|o| o.distance_m(*p) < r)
                .map(|o| (i, *o))
        });
        let Some((hit_i, blocker)) = hit.or_else(|| {
            blocking
                .first()
                .map(|o| (path.points.len().saturating_sub(1), *o))
        }) else {
            return Outcome::fail(FailureKind::PathBlocked, "path blocked by an obstacle");
        };
        let mut stop = start;
        for p in path.points[..=hit_i.min(path.points.len().saturating_sub(1))]
            .iter()
            .rev()
        {
            let free = !world.is_blocked(floor, &overlays, p.x, p.y);
            if blocker.distance_m(*p) >= STOP_BEFORE_M && free {
                stop = *p;
                break;
            }
        }
        let travelled = (stop - start).norm();
        let c = overlay_center(blocker);
        let yaw = (c.y - stop.y).atan2(c.x - stop.x);
        self.robot.pose = Pose2::new(stop.x, stop.y, yaw);
        let is_door = self.doors.iter().any(|d| d.id == blocker.id);
        let reason = if is_door {
            "a closed door blocks the way"
        } else {
            "path blocked by an obstacle"
        };
        Outcome::fail(FailureKind::PathBlocked, reason).with("travelled_m", round3(travelled))
    }

    /// Near the target, as a robot does it: the target's points come from its mask over the
    /// depth of the frame it was seen in (not the thing's true outline), the approach pose is
    /// chosen on the floor map plus the costmap ([`Sim::costmap`], what `sim serve --ros2`
    /// publishes), and when navigation rejects a goal without moving (no path to it) the
    /// next-best pose is tried — the ROS 2 backend's `navigate_near` step for step.
    fn navigate_near(&mut self, target: &Target) -> Outcome {
        if let Some(o) = self.not_in_cab() {
            return o;
        }
        // what is under the mask does not matter (a robot navigates near whatever it sees)
        let Some(stored) = self.stored_frame(target.frame_seq) else {
            return Outcome::fail(
                FailureKind::InvalidCall,
                format!(
                    "the target comes from frame {}, which is no longer available; observe again",
                    target.frame_seq
                ),
            );
        };
        let floor = self.robot.floor;
        if stored.floor != floor {
            return Outcome::fail(
                FailureKind::InvalidCall,
                "the target was seen on another floor",
            );
        }
        let frame = stored.frame.clone();
        let world = Arc::clone(&self.world);
        let Some(fl) = world.floor(floor) else {
            return Outcome::fail(FailureKind::Backend, format!("floor {floor} has no map"));
        };
        let Some(seen) = self.seen_obstacles(floor) else {
            return Outcome::fail(
                FailureKind::Backend,
                format!("floor {floor} has no costmap"),
            );
        };
        let goals =
            match bumble_core::approach::goals(&frame, &target.mask, &fl.inflated, Some(&seen)) {
                Ok(g) => g,
                Err(o) => return o,
            };
        if self.fault_rng.random::<f64>() < self.lidar_dropout_prob {
            return Outcome::fail(
                FailureKind::SensorFault,
                "lidar dropout: the robot lost localisation and stopped",
            );
        }
        let mut tried = Vec::new();
        for goal in &goals {
            let before = self.robot.pose;
            let o = self.drive_to(*goal);
            let moved_m = (self.robot.pose.position() - before.position()).norm();
            tried.push(*goal);
            if !bumble_core::approach::try_next(&o, moved_m) {
                return bumble_core::approach::annotate(o, &tried, self.robot.pose);
            }
        }
        // every goal was rejected: the last refusal, with what was tried
        let o = Outcome::fail(
            FailureKind::NoPath,
            "navigation found no path to any free pose next to the object",
        );
        bumble_core::approach::annotate(o, &tried, self.robot.pose)
    }

    fn move_base(&mut self, direction: &str, dx_m: f64, dy_m: f64) -> Outcome {
        if let Some(o) = self.not_in_cab() {
            return o;
        }
        if !(dx_m.is_finite() && dy_m.is_finite()) || dx_m.hypot(dy_m) > 1.0 {
            return Outcome::fail(
                FailureKind::InvalidCall,
                format!("move_base takes short finite steps, got ({dx_m}, {dy_m}) m"),
            );
        }
        let floor = self.robot.floor;
        let world = Arc::clone(&self.world);
        let Some(fl) = world.floor(floor) else {
            return Outcome::fail(FailureKind::Backend, format!("floor {floor} has no map"));
        };
        let overlays = self.overlays(floor, None);
        let foot = Footprint::Circle {
            radius_m: self.robot.footprint_radius_m,
        };
        let pose = self.robot.pose;
        for frac in [0.5, 1.0] {
            let p = pose.transform_point(Point2::new(dx_m * frac, dy_m * frac));
            let at = Pose2::new(p.x, p.y, pose.yaw_rad);
            match footprint_collision(&fl.grid, &overlays, &foot, at) {
                Ok(None) => {}
                Ok(Some(c)) => {
                    let with = match c.with {
                        Obstacle::Map => "a wall",
                        Obstacle::Overlay(_) => "an obstacle",
                    };
                    return Outcome::fail(
                        FailureKind::Collision,
                        format!("moving {direction} would hit {with}"),
                    )
                    .with("contact_xy", vec![round3(c.point.x), round3(c.point.y)]);
                }
                Err(e) => return Outcome::fail(FailureKind::InvalidCall, e.to_string()),
            }
        }
        let p = pose.transform_point(Point2::new(dx_m, dy_m));
        self.robot.pose = Pose2::new(p.x, p.y, pose.yaw_rad);
        Outcome::ok()
    }

    fn pick(&mut self, target: &Target) -> Outcome {
        if self.robot.holding.is_some() {
            return Outcome::fail(
                FailureKind::InvalidCall,
                "the gripper already holds an object",
            );
        }
        let r = match self.resolve(target) {
            Ok(r) => r,
            Err(o) => return o,
        };
        let Thing::Object(i) = r.thing else {
            return Outcome::fail(
                FailureKind::NotGraspable,
                "that is not an object the arm can grasp",
            );
        };
        if r.invalid_fraction > 0.5 {
            return Outcome::fail(FailureKind::DepthInvalid, "depth NaN: the depth readings of the object are invalid, so no grasp pose could be computed")
                .with("invalid_fraction", round3(r.invalid_fraction));
        }
        let obj = &self.objects[i];
        if !obj.has_tag("graspable") {
            return Outcome::fail(
                FailureKind::NotGraspable,
                "the object cannot be picked up (too heavy, too large or fixed)",
            );
        }
        let d = obj.distance_from(self.robot.pose.position());
        if d > self.robot.arm_reach_m {
            return Outcome::fail(FailureKind::OutOfReach, format!("no IK solution: the object is {d:.2} m from the base, beyond the arm's reach of {:.2} m", self.robot.arm_reach_m))
                .with("distance_m", round3(d));
        }
        let id = obj.id.clone();
        self.objects[i].held = true;
        self.robot.holding = Some(id);
        Outcome::ok().with("distance_m", round3(d))
    }

    fn push(
        &mut self,
        target: &Target,
        direction: &str,
        direction_map: [f64; 2],
        distance_m: f64,
    ) -> Outcome {
        if let Some(o) = self.not_in_cab() {
            return o;
        }
        let r = match self.resolve(target) {
            Ok(r) => r,
            Err(o) => return o,
        };
        let Thing::Object(i) = r.thing else {
            return Outcome::fail(FailureKind::PushBlocked, "that cannot be pushed");
        };
        let dir = Vector2::new(direction_map[0], direction_map[1]);
        if !(dir.x.is_finite() && dir.y.is_finite())
            || dir.norm() < 1e-9
            || !(distance_m.is_finite() && distance_m > 0.0 && distance_m <= 3.0)
        {
            return Outcome::fail(
                FailureKind::InvalidCall,
                format!(
                    "push needs a direction and a distance in (0, 3] m, got {direction_map:?}, {distance_m} m"
                ),
            );
        }
        let obj = self.objects[i].clone();
        if !obj.has_tag("pushable") {
            return Outcome::fail(
                FailureKind::PushBlocked,
                "the object cannot be pushed (too heavy or fixed)",
            );
        }
        if !obj.on_floor() {
            return Outcome::fail(FailureKind::PushBlocked, "the object is not on the ground");
        }
        let d = obj.distance_from(self.robot.pose.position());
        if d > self.robot.push_range_m {
            return Outcome::fail(
                FailureKind::OutOfReach,
                format!(
                    "the object is {d:.2} m away, beyond the push range of {:.1} m",
                    self.robot.push_range_m
                ),
            )
            .with("distance_m", round3(d));
        }
        let dir = dir.normalize();
        let angle = dir.y.atan2(dir.x);
        let describe = |with: &Obstacle| -> String {
            match with {
                Obstacle::Map => "a wall".into(),
                Obstacle::Overlay(id) if id == "robot" => "the robot".into(),
                Obstacle::Overlay(id) if self.doors.iter().any(|d| &d.id == id) => {
                    "a closed door".into()
                }
                Obstacle::Overlay(id) if id.starts_with("elevator ") => "the elevator doors".into(),
                Obstacle::Overlay(_) => "another object".into(),
            }
        };
        match self.push_sweep(i, self.robot.pose.position(), angle, distance_m) {
            Ok(PushEnd::Free { end, travelled_m }) => {
                self.objects[i].pose = end;
                Outcome::ok()
                    .with("pushed_m", round3(travelled_m))
                    .with("direction", direction.to_string())
            }
            Ok(PushEnd::Hit {
                end,
                moved_m: moved,
                contact,
            }) => {
                self.objects[i].pose = end;
                Outcome::fail(
                    FailureKind::PushBlocked,
                    format!(
                        "the object hit {} after {moved:.2} m of {distance_m:.2} m",
                        describe(&contact.with)
                    ),
                )
                .with("pushed_m", round3(moved))
                .with(
                    "contact_xy",
                    vec![round3(contact.point.x), round3(contact.point.y)],
                )
            }
            Ok(PushEnd::Stuck(c)) => Outcome::fail(
                FailureKind::PushBlocked,
                format!("the object is stuck against {}", describe(&c.with)),
            ),
            Err(e) => Outcome::fail(FailureKind::InvalidCall, e),
        }
    }

    /// Where object `i` ends when a robot standing at `robot` pushes it `distance_m` along map
    /// angle `angle_rad`, on the robot's floor, against walls, closed doors, the other things
    /// and the robot itself. The push primitive moves objects with it and the oracle predicts
    /// pushes with it, so prediction and physics cannot drift apart.
    pub(crate) fn push_sweep(
        &self,
        i: usize,
        robot: Point2<f64>,
        angle_rad: f64,
        distance_m: f64,
    ) -> Result<PushEnd, String> {
        let obj = &self.objects[i];
        let floor = self.robot.floor;
        let fl = self
            .world
            .floor(floor)
            .ok_or_else(|| format!("floor {floor} has no map"))?;
        let mut obstacles = self.overlays(floor, Some(&obj.id));
        obstacles.push(Overlay::disc("robot", robot, self.robot.footprint_radius_m));
        let along = |m: f64| obj.pose.moved(angle_rad - obj.pose.yaw_rad, m);
        Ok(
            match sweep_push(
                &fl.grid,
                &obstacles,
                &obj.footprint(),
                obj.pose,
                angle_rad,
                distance_m,
            )
            .map_err(|e| e.to_string())?
            {
                PushOutcome::Free { travelled_m } => PushEnd::Free {
                    end: along(travelled_m),
                    travelled_m,
                },
                PushOutcome::Hit {
                    travelled_m,
                    contact,
                } => {
                    // the object stops a centimetre short of what it hit
                    let moved_m = (travelled_m - 0.01).max(0.0);
                    PushEnd::Hit {
                        end: along(moved_m),
                        moved_m,
                        contact,
                    }
                }
                PushOutcome::StartsInCollision(c) => PushEnd::Stuck(c),
            },
        )
    }

    /// The closed door nearest in front of the robot within reach.
    pub(crate) fn door_in_front(&self) -> Option<usize> {
        let p = self.robot.pose.position();
        let heading = Vector2::new(self.robot.pose.yaw_rad.cos(), self.robot.pose.yaw_rad.sin());
        self.doors
            .iter()
            .enumerate()
            .filter(|(_, d)| d.floor == self.robot.floor && d.closed)
            .filter_map(|(i, d)| {
                let ov = d.overlay();
                let dist = ov.distance_m(p);
                let mid = nalgebra::center(&d.a, &d.b);
                let to = mid - p;
                let cos = if to.norm() > 1e-9 {
                    heading.dot(&to.normalize())
                } else {
                    1.0
                };
                (dist <= DOOR_REACH_M && cos >= 0.5).then_some((i, dist))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i)
    }

    fn open_door(&mut self, side: Side) -> Outcome {
        if let Some(o) = self.not_in_cab() {
            return o;
        }
        let Some(i) = self.door_in_front() else {
            return Outcome::fail(
                FailureKind::DoorNotOpened,
                format!(
                    "the door did not open: there is no closed door in front of the robot within {DOOR_REACH_M} m"
                ),
            );
        };
        let p = self.robot.pose.position();
        let door = &self.doors[i];
        if side != door.opens_with {
            return Outcome::fail(
                FailureKind::DoorNotOpened,
                "the door did not open: pushed on the hinge side",
            );
        }
        let (_, hinge) = door.end_on_side(p, door.opens_with);
        let mid = nalgebra::center(&door.a, &door.b);
        let v = door.b - door.a;
        let n = Vector2::new(-v.y, v.x).normalize();
        let away = if n.dot(&(mid - p)) > 0.0 { n } else { -n };
        let leaf = (hinge, hinge + away * v.norm());
        let d = &mut self.doors[i];
        d.closed = false;
        d.open_leaf = Some(leaf);
        Outcome::ok()
    }

    fn press_button(&mut self, target: &Target, action: ButtonAction) -> Outcome {
        let r = match self.resolve(target) {
            Ok(r) => r,
            Err(o) => {
                return Outcome::fail(
                    FailureKind::NoButton,
                    o.reason
                        .unwrap_or_else(|| "the press did not hit a button".into()),
                );
            }
        };
        let Thing::Button(bi) = r.thing else {
            return Outcome::fail(FailureKind::NoButton, "the press did not hit a button");
        };
        let button = self.buttons[bi].clone();
        let dist =
            (Point2::new(button.center.x, button.center.y) - self.robot.pose.position()).norm();
        match (action, &self.robot.in_elevator) {
            (ButtonAction::Call, Some(_)) => {
                return Outcome::fail(
                    FailureKind::ElevatorState,
                    "the robot is already inside the elevator; press a floor button to ride it",
                );
            }
            (ButtonAction::Ride, None) => {
                return Outcome::fail(
                    FailureKind::ElevatorState,
                    "the robot is not inside the elevator: call the elevator first",
                );
            }
            _ => {}
        }
        if dist > BUTTON_REACH_M {
            return Outcome::fail(FailureKind::OutOfReach, format!("the button is {dist:.2} m away; the arm presses buttons within {BUTTON_REACH_M} m")).with("distance_m", round3(dist));
        }
        let Some(ei) = self.elevators.iter().position(|e| e.id == button.elevator) else {
            return Outcome::fail(
                FailureKind::Backend,
                format!("elevator {} is not simulated", button.elevator),
            );
        };
        match (action, button.kind) {
            (ButtonAction::Call, ButtonKind::Call { up }) => {
                let floor = self.robot.floor;
                let Some(stop) = self.elevators[ei].stops.get(&floor).cloned() else {
                    return Outcome::fail(
                        FailureKind::ElevatorState,
                        format!("the elevator does not stop on floor {floor}"),
                    );
                };
                self.elevators[ei].current_floor = floor;
                self.robot.pose = stop.cab;
                self.robot.in_elevator = Some(button.elevator.clone());
                Outcome::ok()
                    .with("called", if up { "up" } else { "down" })
                    .with("elevator_floor", floor)
            }
            (ButtonAction::Ride, ButtonKind::Cab { floor }) => {
                let from = self.robot.floor;
                let Some(stop) = self.elevators[ei].stops.get(&floor).cloned() else {
                    return Outcome::fail(
                        FailureKind::ElevatorState,
                        format!("the elevator does not stop on floor {floor}"),
                    );
                };
                self.elevators[ei].current_floor = floor;
                let exit = self
                    .landmarks()
                    .iter()
                    .find(|l| {
                        l.floor == floor && l.elevator.as_deref() == Some(button.elevator.as_str())
                    })
                    .map(|l| l.pose)
                    .unwrap_or_else(|| {
                        let p = stop.door + stop.normal * 1.0;
                        Pose2::new(p.x, p.y, stop.normal.y.atan2(stop.normal.x))
                    });
                self.robot.floor = floor;
                self.robot.pose = exit;
                self.robot.in_elevator = None;
                self.frames.clear();
                Outcome::ok()
                    .with("from_floor", from)
                    .with("arrived_floor", floor)
            }
            (ButtonAction::Call, ButtonKind::Cab { .. }) => Outcome::fail(
                FailureKind::NoButton,
                "that is a floor button inside the cab, not a call button",
            ),
            (ButtonAction::Ride, ButtonKind::Call { .. }) => Outcome::fail(
                FailureKind::NoButton,
                "that is a call button outside the cab, not a floor button",
            ),
        }
    }
}
