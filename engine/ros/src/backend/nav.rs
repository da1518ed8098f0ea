//! Navigation of the ROS 2 backend: Nav2 `NavigateToPose` (with where the robot ended up when
//! it aborts) and `navigate_near` — its approach poses from the target's mask and depth, the
//! obstacles the robot sees (`ros2.obstacles`) and the next-best goal when Nav2 rejects one.

use super::{NavClient, RosBackend, secs};
use crate::call;
use crate::convert;
use crate::link;
use crate::msg::*;
use crate::nav2;
use bumble_bundle::ros2::{NavigateNearMode, ObstacleSource};
use bumble_core::{FailureKind, Frame, Outcome, Target};
use bumble_geom::{OccupancyGrid, Pose2, SeenObstacles};
use ros2_client::action_msgs::GoalStatusEnum;
use std::sync::Arc;
use std::time::{Duration, Instant};

impl RosBackend {
    pub(super) fn navigate(&mut self, goal_pose: Pose2, landmark: Option<&str>) -> Outcome {
        let name = self.s.actions.navigate_to_pose.clone();
        let ty = "nav2_msgs/action/NavigateToPose";
        if let Err(e) = call::wait_action_server(&self.link, &name, ty, self.discovery()) {
            return self.call_failure(e, "navigation");
        }
        let goal = NavigateToPoseGoal {
            pose: PoseStamped {
                header: Header {
                    stamp: Time::now(),
                    frame_id: self.s.frames.map.clone(),
                },
                pose: Pose::planar(goal_pose),
            },
            behavior_tree: String::new(),
        };
        let timeout = secs(self.s.timeouts.navigation_secs);
        let resp = secs(self.s.timeouts.service_secs);
        let mut last_fb: Option<NavigateToPoseFeedback> = None;
        let on_fb = |f: &NavigateToPoseFeedback| {
            tracing::info!(
                distance_remaining_m = f.distance_remaining,
                recoveries = f.number_of_recoveries,
                "nav2 feedback"
            );
        };
        let r =
            match &self.nav {
                NavClient::Jazzy(c) => {
                    call::run_action(c, &name, goal, timeout, resp, self.cancel.as_ref(), on_fb)
                        .map(|end| {
                            last_fb = end.feedback.last().cloned();
                            (
                                end.status,
                                Some(end.result),
                                end.feedback_count,
                                end.elapsed,
                            )
                        })
                }
                NavClient::Humble(c) => {
                    call::run_action(c, &name, goal, timeout, resp, self.cancel.as_ref(), on_fb)
                        .map(|end| {
                            last_fb = end.feedback.last().cloned();
                            (end.status, None, end.feedback_count, end.elapsed)
                        })
                }
            };
        self.motion_end = Some(Time::now());
        let (status, result, fb_count, elapsed) = match r {
            Ok(x) => x,
            Err(e) => return self.call_failure(e, "navigation"),
        };
        let mut out = match status {
            GoalStatusEnum::Succeeded => Outcome::ok(),
            GoalStatusEnum::Aborted => match &result {
                Some(r) => {
                    // the robot's own words, as the model would read them from any robot (the
                    // simulator says in process what it says here); the code goes to the journal
                    let (kind, code_name) = nav2::failure_of(r.error_code);
                    let reason = if r.error_msg.trim().is_empty() {
                        format!("Nav2 aborted the goal ({code_name}, code {})", r.error_code)
                    } else {
                        r.error_msg.clone()
                    };
                    Outcome::fail(kind, reason)
                        .with("nav2_error_code", r.error_code)
                        .with("nav2_error", code_name)
                }
                None => Outcome::fail(
                    FailureKind::Backend,
                    "Nav2 aborted the goal (Humble gives no error code)",
                ),
            },
            GoalStatusEnum::Canceled => Outcome::fail(
                FailureKind::Backend,
                "the navigation goal was cancelled on the robot",
            ),
            other => Outcome::fail(
                FailureKind::Backend,
                format!("navigation ended with goal status {other:?}"),
            ),
        };
        out = out.with("feedback_count", fb_count).with(
            "elapsed_s",
            (elapsed.as_secs_f64() * 1000.0).round() / 1000.0,
        );
        if let Some(f) = last_fb {
            out = out
                .with("last_distance_remaining_m", f64::from(f.distance_remaining))
                .with("recoveries", i64::from(f.number_of_recoveries));
        }
        if let Some(l) = landmark {
            out = out.with("landmark", l);
        }
        if !out.success {
            // where the robot ended up: TF stamped after the goal ended, else the newest
            let end = Time::now();
            let deadline = Instant::now() + secs(self.s.tf_timeout_secs.max(0.5));
            let pose = loop {
                let g = self.sensors.lock();
                if let Some(p) = g.base_pose_since(&self.s, end) {
                    break Ok(p);
                }
                if Instant::now() >= deadline {
                    break g.base_pose(&self.s).map_err(|e| e.to_string());
                }
                drop(g);
                std::thread::sleep(Duration::from_millis(10));
            };
            // where the robot is not known (no TF, no AMCL pose), the journal says why
            out = match pose {
                Ok(p) => out.with("ended_at", bumble_core::approach::pose_detail(p)),
                Err(why) => out.with("ended_at_unknown", why),
            };
        }
        out
    }

    /// The obstacles the robot sees for `navigate_near` (`ros2.obstacles`): the newest costmap
    /// stamped after the previous primitive was sent (waiting up to `timeouts.service_secs` for
    /// one; with `auto`, no costmap at all means the depth frame), or a grid from the target's
    /// depth frame. With the source's name for the journal.
    fn seen_grid(
        &mut self,
        frame: &Frame,
        floor_grid: &OccupancyGrid,
    ) -> Result<(Option<Arc<OccupancyGrid>>, &'static str), Outcome> {
        let depth = |frame: &Frame| {
            SeenObstacles::grid_from_depth(
                floor_grid,
                &frame.camera,
                frame.base_pose,
                &frame.depth_m,
                2,
            )
            .map(|g| (Some(Arc::new(g)), "depth"))
            .map_err(|e| {
                Outcome::fail(
                    FailureKind::SensorFault,
                    format!("obstacles from the depth frame: {e}"),
                )
            })
        };
        match self.s.obstacles {
            ObstacleSource::None => return Ok((None, "none")),
            ObstacleSource::Depth => return depth(frame),
            ObstacleSource::Auto | ObstacleSource::Costmap => {}
        }
        let since = self.previous_call;
        let fresh = |t: &Time| since.is_none_or(|s| t.as_nanos() >= s.as_nanos());
        let wait = secs(self.s.timeouts.service_secs);
        let end = Instant::now() + wait;
        loop {
            while let Ok(Some((m, _))) = self.costmap_sub.take() {
                match convert::grid_of_msg(&m) {
                    Ok(g) => self.costmap = Some((m.header.stamp, Arc::new(g))),
                    Err(e) => tracing::warn!("costmap on {}: {e}", self.s.topics.costmap),
                }
            }
            match &self.costmap {
                Some((t, g)) if fresh(t) => return Ok((Some(Arc::clone(g)), "costmap")),
                None if self.s.obstacles == ObstacleSource::Auto
                    && self
                        .link
                        .remote_writers(&link::dds_topic(&self.s.topics.costmap))
                        == 0 =>
                {
                    return depth(frame);
                }
                _ => {}
            }
            if Instant::now() >= end {
                return match (&self.costmap, self.s.obstacles) {
                    (Some((_, g)), _) => {
                        tracing::warn!(
                            "no costmap on {} newer than the last primitive within {:.1} s: using the newest",
                            self.s.topics.costmap,
                            wait.as_secs_f64()
                        );
                        Ok((Some(Arc::clone(g)), "costmap (stale)"))
                    }
                    (None, ObstacleSource::Auto) => depth(frame),
                    (None, _) => Err(Outcome::fail(
                        FailureKind::SensorFault,
                        format!(
                            "no costmap on {} within {:.1} s (ros2.obstacles: costmap): is Nav2's global costmap publishing? `ros2.obstacles: depth` uses the depth frame instead",
                            self.s.topics.costmap,
                            wait.as_secs_f64()
                        ),
                    )),
                };
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    pub(super) fn navigate_near(&mut self, target: &Target) -> Outcome {
        match self.s.navigate_near {
            NavigateNearMode::Action => {
                let goal = match self.target_msg(target) {
                    Ok(t) => NavigateNearGoal { target: t },
                    Err(o) => return o,
                };
                let name = self.s.actions.navigate_near.clone();
                let ty = "bumble_interfaces/action/NavigateNear";
                if self.near.is_none() {
                    match call::action_client(&mut self.link, &name, ty) {
                        Ok(c) => self.near = Some(call::settled(c)),
                        Err(e) => return Outcome::fail(FailureKind::Backend, e.0),
                    }
                }
                let out = match &self.near {
                    Some(c) => self.manip_call(c, &name, ty, goal),
                    None => Outcome::fail(FailureKind::Backend, "no NavigateNear client"),
                };
                self.motion_end = Some(Time::now());
                out
            }
            NavigateNearMode::Nav2 => self.navigate_near_nav2(target),
        }
    }

    /// `navigate_near: nav2`: the approach poses of the target on the floor map plus the
    /// obstacles the robot sees, sent to Nav2 in turn while it rejects them without moving —
    /// the simulator's own `navigate_near` step for step (`bumble_core::approach`).
    fn navigate_near_nav2(&mut self, target: &Target) -> Outcome {
        let Some((_, frame)) = self.stamp_of(target.frame_seq) else {
            return Outcome::fail(
                FailureKind::InvalidCall,
                format!(
                    "the target comes from frame {}, which is no longer available; observe again",
                    target.frame_seq
                ),
            );
        };
        let frame = frame.clone();
        let world = Arc::clone(&self.world);
        let Some(fl) = world.floor(self.floor) else {
            return Outcome::fail(
                FailureKind::Backend,
                format!("no map of floor {}", self.floor),
            );
        };
        let (grid, source) = match self.seen_grid(&frame, &fl.grid) {
            Ok(x) => x,
            Err(o) => return o,
        };
        let seen = match grid
            .as_deref()
            .map(|g| bumble_core::approach::seen_obstacles(&fl.inflated, g))
            .transpose()
        {
            Ok(s) => s,
            Err(o) => return o,
        };
        let goals =
            match bumble_core::approach::goals(&frame, &target.mask, &fl.inflated, seen.as_ref()) {
                Ok(g) => g,
                Err(o) => return o.with("obstacles", source),
            };
        let mut tried = Vec::new();
        let mut here = frame.base_pose;
        for goal in &goals {
            let before = self.sensors.lock().base_pose(&self.s).unwrap_or(here);
            let o = self.navigate(*goal, None);
            tried.push(*goal);
            here = o
                .details
                .get("ended_at")
                .and_then(|v| serde_json::from_value::<[f64; 3]>(v.clone()).ok())
                .map_or(*goal, |[x, y, yaw]| Pose2::new(x, y, yaw));
            let moved_m = (here.position() - before.position()).norm();
            if !bumble_core::approach::try_next(&o, moved_m) {
                return bumble_core::approach::annotate(o, &tried, here).with("obstacles", source);
            }
        }
        let o = Outcome::fail(
            FailureKind::NoPath,
            "navigation found no path to any free pose next to the object",
        );
        bumble_core::approach::annotate(o, &tried, here).with("obstacles", source)
    }
}
