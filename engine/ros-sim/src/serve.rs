//! `bumble sim serve --ros2`: the built-in simulator as a ROS 2 robot. It publishes the head
//! camera (`rgb8`), aligned depth (`32FC1`), camera_info, TF (`map → odom → base_link` on
//! `/tf`, `base_link → camera` on `/tf_static`) and `/amcl_pose`; serves Nav2's
//! `/global_costmap/costmap` (the true obstacles, as Nav2's costmap with an obstacle layer),
//! `/navigate_to_pose`, `/drive_on_heading`, `/backup`, `/spin`, the map server's `load_map`
//! (the loaded floor's map on `/map`, see [`bumble_ros::peer::MapServer`]), and the `bumble_interfaces` actions;
//! and latches the task verdict on
//! `/bumble/task_outcome` (`std_msgs/String`, JSON).
//!
//! A frame is rendered once at the start and once after every executed goal (before the goal
//! is answered), then re-published with fresh stamps at the publication rate, as a camera
//! looking at a still scene does. Goals are executed by the simulator at once.

use bumble_bundle::registry::PrimitiveKind;
use bumble_bundle::ros2::Ros2Settings;
use bumble_core::{
    ButtonAction, FailureKind, Frame, Outcome, PrimitiveCall, Side, SuccessJudge, Target,
};
use bumble_geom::Pose2;
use bumble_geom::mask::PixelBox;
use bumble_ros::link::{self, Link, LinkError};
use bumble_ros::msg::*;
use bumble_ros::peer::{Behavior, Endpoint, MapServer, Nav2Endpoint, grid_msg};
use bumble_ros::{convert, nav2, sensors};
use ros2_client::Publisher;
use ros2_client::action_msgs::GoalStatusEnum;
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Settings of the server.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// Topic, action and frame names (the same section the backend reads).
    pub settings: Ros2Settings,
    /// Camera and TF publication rate.
    pub rate_hz: f64,
    /// The colour camera's optical frame.
    pub camera_frame: String,
}

/// The latest rendered frame and the stamps it was published with, shared with the
/// Grounded-SAM endpoint.
#[derive(Debug, Default)]
pub struct Published {
    /// The latest rendered frame.
    pub frame: Option<Frame>,
    /// stamp (ns) → frame seq, most recent last.
    pub stamps: VecDeque<(i64, u64)>,
}

impl Published {
    /// The frame seq published with `stamp`.
    pub fn seq_of(&self, stamp: Time) -> Option<u64> {
        let n = stamp.as_nanos();
        self.stamps
            .iter()
            .rev()
            .find(|(t, _)| *t == n)
            .map(|(_, s)| *s)
    }
}

/// What the server needs of the simulator.
pub trait SimRobot: Send {
    /// Renders a new frame of the current state.
    fn observe(&mut self) -> Result<(Frame, i32), String>;
    /// Executes a primitive.
    fn execute(&mut self, call: &PrimitiveCall) -> Outcome;
    /// The robot's pose and floor now.
    fn pose(&mut self) -> (Pose2, i32);
    /// The task verdict now.
    fn judge(&mut self) -> (bool, String);
    /// The landmark whose pose this is on `floor`, if any.
    fn landmark_at(&self, floor: i32, pose: Pose2) -> Option<String>;
    /// The map of a floor and its map YAML path.
    fn floor_map(&self, floor: i32) -> Option<(std::path::PathBuf, OccupancyGridMsg)>;
    /// The map YAML paths of every floor.
    fn floor_maps(&self) -> Vec<(i32, std::path::PathBuf)>;
    /// What a Nav2 global costmap (static and obstacle layers) holds on the robot's floor
    /// now: the floor map's walls and the true obstacles ([`bumble_sim::Sim::costmap`]).
    fn costmap(&mut self) -> Option<std::sync::Arc<bumble_geom::OccupancyGrid>>;
}

/// The simulator, its judge and its building, as a [`SimRobot`].
pub struct SimAdapter {
    /// The simulator's robot.
    pub backend: bumble_sim::SimBackend,
    /// Its judge.
    pub judge: bumble_sim::SimJudge,
    /// The shared state (for the pose).
    pub handle: bumble_sim::SimHandle,
    /// The building (landmarks, maps).
    pub world: bumble_world::BuildingWorld,
}

impl SimRobot for SimAdapter {
    fn observe(&mut self) -> Result<(Frame, i32), String> {
        use bumble_core::RobotBackend;
        let o = self.backend.observe().map_err(|e| e.to_string())?;
        Ok((o.frame, o.state.floor))
    }

    fn execute(&mut self, call: &PrimitiveCall) -> Outcome {
        use bumble_core::RobotBackend;
        self.backend.execute(call)
    }

    fn pose(&mut self) -> (Pose2, i32) {
        let s = self.handle.lock();
        (s.robot.pose, s.robot.floor)
    }

    fn judge(&mut self) -> (bool, String) {
        let j = self.judge.judge();
        (j.success, j.detail)
    }

    fn landmark_at(&self, floor: i32, pose: Pose2) -> Option<String> {
        self.world
            .landmarks_on_floor(floor)
            .into_iter()
            .find(|l| (l.pose.x_m - pose.x_m).hypot(l.pose.y_m - pose.y_m) < 0.01)
            .map(|l| l.id.clone())
    }

    fn floor_map(&self, floor: i32) -> Option<(std::path::PathBuf, OccupancyGridMsg)> {
        let f = self.world.floor(floor)?;
        Some((f.map_path.clone(), grid_msg(&f.grid)))
    }

    fn floor_maps(&self) -> Vec<(i32, std::path::PathBuf)> {
        self.world
            .floors()
            .map(|f| (f.id, f.map_path.clone()))
            .collect()
    }

    fn costmap(&mut self) -> Option<std::sync::Arc<bumble_geom::OccupancyGrid>> {
        let s = self.handle.lock();
        s.costmap(s.robot.floor)
    }
}

fn outcome_result(o: &Outcome) -> (GoalStatusEnum, ManipulationResult) {
    let r = ManipulationResult {
        success: o.success,
        failure_kind: o.failure.map(nav2::kind_name).unwrap_or_default(),
        message: o.reason.clone().unwrap_or_default(),
        details_json: serde_json::to_string(&o.details).unwrap_or_default(),
    };
    (
        if o.success {
            GoalStatusEnum::Succeeded
        } else {
            GoalStatusEnum::Aborted
        },
        r,
    )
}

fn nav_result(o: &Outcome) -> (GoalStatusEnum, NavigateToPoseResult) {
    if o.success {
        (GoalStatusEnum::Succeeded, NavigateToPoseResult::default())
    } else {
        (
            GoalStatusEnum::Aborted,
            NavigateToPoseResult {
                error_code: o
                    .failure
                    .map(nav2::code_of)
                    .unwrap_or(nav2::code::NAVIGATOR_UNKNOWN),
                error_msg: o.reason.clone().unwrap_or_default(),
            },
        )
    }
}

fn behavior_result(o: &Outcome) -> (GoalStatusEnum, BehaviorResult) {
    if o.success {
        (GoalStatusEnum::Succeeded, BehaviorResult::default())
    } else {
        let code = match o.failure {
            Some(FailureKind::Collision | FailureKind::PathBlocked) => nav2::code::COLLISION_AHEAD,
            _ => 701,
        };
        (
            GoalStatusEnum::Aborted,
            BehaviorResult {
                total_elapsed_time: bumble_ros::msg::Duration::default(),
                error_code: code,
                error_msg: o.reason.clone().unwrap_or_default(),
            },
        )
    }
}

/// Rebuilds a target from its message and the frames published.
fn target_of(t: &TargetMsg, published: &Published) -> Result<Target, Outcome> {
    let seq = published.seq_of(t.image_header.stamp).ok_or_else(|| {
        Outcome::fail(
            FailureKind::InvalidCall,
            format!(
                "the target's image stamp {}.{:09} is not one the simulator published recently",
                t.image_header.stamp.sec, t.image_header.stamp.nanosec
            ),
        )
    })?;
    let (w, h) = published
        .frame
        .as_ref()
        .map(|f| (f.width, f.height))
        .unwrap_or((0, 0));
    let mask = convert::mask_from_rle(&t.mask_rle, w, h)
        .map_err(|e| Outcome::fail(FailureKind::InvalidCall, format!("target mask: {e}")))?;
    let bbox = PixelBox {
        x_min: t.bbox.x_offset,
        y_min: t.bbox.y_offset,
        x_max: (t.bbox.x_offset + t.bbox.width).saturating_sub(1),
        y_max: (t.bbox.y_offset + t.bbox.height).saturating_sub(1),
    };
    Ok(Target {
        frame_seq: seq,
        bbox,
        mask: Arc::new(mask),
        centroid_map: t
            .point_valid
            .then_some([t.point.point.x, t.point.point.y, t.point.point.z]),
        distance_m: t.distance_m.is_finite().then_some(t.distance_m),
        valid_points: t.valid_points as usize,
        invalid_points: t.invalid_points as usize,
    })
}

/// Serves `robot` over ROS 2 until `stop` is set. Returns the number of goals executed.
pub fn serve(
    robot: &mut dyn SimRobot,
    opts: &ServeOptions,
    published: Arc<Mutex<Published>>,
    stop: Arc<AtomicBool>,
) -> Result<u64, LinkError> {
    let s = &opts.settings;
    let mut link = Link::new(s, "bumble_sim", "/")?;
    let t = &s.topics;
    let sensor_qos = link::reliable(2);
    let color: Publisher<Image> =
        sensors::publisher(&mut link, &t.color, "sensor_msgs", "Image", &sensor_qos)?;
    let depth: Publisher<Image> =
        sensors::publisher(&mut link, &t.depth, "sensor_msgs", "Image", &sensor_qos)?;
    let info: Publisher<CameraInfo> = sensors::publisher(
        &mut link,
        &t.camera_info,
        "sensor_msgs",
        "CameraInfo",
        &sensor_qos,
    )?;
    let tf: Publisher<TfMessage> = sensors::publisher(
        &mut link,
        &t.tf,
        "tf2_msgs",
        "TFMessage",
        &link::reliable(10),
    )?;
    let tf_static: Publisher<TfMessage> = sensors::publisher(
        &mut link,
        &t.tf_static,
        "tf2_msgs",
        "TFMessage",
        &link::latched(1),
    )?;
    let amcl: Publisher<PoseWithCovarianceStamped> = sensors::publisher(
        &mut link,
        &t.amcl_pose,
        "geometry_msgs",
        "PoseWithCovarianceStamped",
        &link::latched(1),
    )?;
    let outcome: Publisher<StringMsg> = sensors::publisher(
        &mut link,
        &t.task_outcome,
        "std_msgs",
        "String",
        &link::latched(1),
    )?;
    // Nav2's global costmap: transient-local, published when it changes and once a second
    // (Nav2's publish_frequency), as a robot with an obstacle layer does
    let costmap: Publisher<OccupancyGridMsg> = sensors::publisher(
        &mut link,
        &t.costmap,
        "nav_msgs",
        "OccupancyGrid",
        &link::latched(1),
    )?;
    let initial_pose = sensors::subscribe::<PoseWithCovarianceStamped>(
        &mut link,
        &t.initial_pose,
        "geometry_msgs",
        "PoseWithCovarianceStamped",
        &link::reliable(1),
    )?;
    let a = &s.actions;
    let d = s.distro;
    let mut nav: Nav2Endpoint<
        NavigateToPoseGoal,
        NavigateToPoseResult,
        Empty,
        NavigateToPoseFeedback,
    > = Nav2Endpoint::new(
        &mut link,
        &a.navigate_to_pose,
        "nav2_msgs/action/NavigateToPose",
        d,
        |_| Empty::default(),
    )?;
    let humble_behavior = |r: &BehaviorResult| BehaviorResultHumble {
        total_elapsed_time: r.total_elapsed_time,
    };
    let mut drive: Behavior<DriveOnHeadingGoal, DriveOnHeadingFeedback> = Nav2Endpoint::new(
        &mut link,
        &a.drive_on_heading,
        "nav2_msgs/action/DriveOnHeading",
        d,
        humble_behavior,
    )?;
    let mut backup: Behavior<DriveOnHeadingGoal, DriveOnHeadingFeedback> = Nav2Endpoint::new(
        &mut link,
        &a.backup,
        "nav2_msgs/action/BackUp",
        d,
        humble_behavior,
    )?;
    let mut spin: Behavior<SpinGoal, SpinFeedback> = Nav2Endpoint::new(
        &mut link,
        &a.spin,
        "nav2_msgs/action/Spin",
        d,
        humble_behavior,
    )?;
    let mut near: Endpoint<NavigateNearGoal, ManipulationResult, ManipulationFeedback> =
        Endpoint::new(
            &mut link,
            &a.navigate_near,
            "bumble_interfaces/action/NavigateNear",
        )?;
    let b = |p: PrimitiveKind| {
        s.binding(p)
            .map(|b| b.name)
            .unwrap_or_else(|| format!("/bumble/{}", p.name()))
    };
    let mut pick: Endpoint<PickGoal, ManipulationResult, ManipulationFeedback> = Endpoint::new(
        &mut link,
        &b(PrimitiveKind::Pick),
        "bumble_interfaces/action/Pick",
    )?;
    let mut push: Endpoint<PushGoal, ManipulationResult, ManipulationFeedback> = Endpoint::new(
        &mut link,
        &b(PrimitiveKind::Push),
        "bumble_interfaces/action/Push",
    )?;
    let mut door: Endpoint<OpenDoorGoal, ManipulationResult, ManipulationFeedback> = Endpoint::new(
        &mut link,
        &b(PrimitiveKind::OpenDoor),
        "bumble_interfaces/action/OpenDoor",
    )?;
    let mut button: Endpoint<PressButtonGoal, ManipulationResult, ManipulationFeedback> =
        Endpoint::new(
            &mut link,
            &b(PrimitiveKind::PressButton),
            "bumble_interfaces/action/PressButton",
        )?;
    let mut state: Endpoint<SetStateGoal, ManipulationResult, ManipulationFeedback> =
        Endpoint::new(
            &mut link,
            &b(PrimitiveKind::SetState),
            "bumble_interfaces/action/SetState",
        )?;
    let mut map_server = MapServer::new(&mut link, s)?;
    let start_floor = robot.pose().1;
    if let Some((_, map)) = robot.floor_map(start_floor) {
        map_server.publish(map)?;
    }

    let frames = s.frames.clone();
    let cam_frame = opts.camera_frame.clone();
    let period = Duration::from_secs_f64(1.0 / opts.rate_hz.clamp(0.5, 100.0));
    let mut pending_yaw = 0.0f64;
    let mut executed = 0u64;
    let mut last_static: Option<Transform> = None;

    // render, publish, remember
    let render = |robot: &mut dyn SimRobot| -> Result<(), LinkError> {
        let (frame, _floor) = robot.observe().map_err(LinkError)?;
        let mut p = published
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        p.frame = Some(frame);
        Ok(())
    };
    let publish_outcome = |robot: &mut dyn SimRobot| {
        let (success, detail) = robot.judge();
        let floor = robot.pose().1;
        let o = TaskOutcome {
            success,
            detail,
            floor,
        };
        let _ = outcome.publish(StringMsg {
            data: serde_json::to_string(&o).unwrap_or_default(),
        });
    };
    // after every goal (what it changed is in the next costmap) and once a second
    let mut costmap_at: Option<Instant> = None;
    let map_frame = frames.map.clone();
    let mut publish_costmap = move |robot: &mut dyn SimRobot, after_goal: bool| {
        if !after_goal && costmap_at.is_some_and(|t| t.elapsed() < Duration::from_secs(1)) {
            return;
        }
        costmap_at = Some(Instant::now());
        let Some(g) = robot.costmap() else {
            return;
        };
        let mut m = grid_msg(&g);
        m.header.frame_id = map_frame.clone();
        if let Err(e) = costmap.publish(m) {
            tracing::warn!("costmap: {e}");
        }
    };
    render(robot)?;
    publish_outcome(robot);
    publish_costmap(robot, true);
    let mut next_pub = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        let mut worked = false;
        if now >= next_pub {
            next_pub = now + period;
            publish_costmap(robot, false);
            let stamp = Time::now();
            let (pose, _floor) = robot.pose();
            let p = published
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            let mut p = p;
            if let Some(f) = p.frame.clone() {
                let mount = convert::transform(&f.camera.mount.camera_in_base());
                if last_static != Some(mount) {
                    let _ = tf_static.publish(TfMessage {
                        transforms: vec![TransformStamped {
                            header: Header {
                                stamp,
                                frame_id: frames.base.clone(),
                            },
                            child_frame_id: cam_frame.clone(),
                            transform: mount,
                        }],
                    });
                    last_static = Some(mount);
                }
                let odom = Transform::default();
                let base = convert::transform(&pose.to_isometry3());
                let _ = tf.publish(TfMessage {
                    transforms: vec![
                        TransformStamped {
                            header: Header {
                                stamp,
                                frame_id: frames.map.clone(),
                            },
                            child_frame_id: frames.odom.clone(),
                            transform: odom,
                        },
                        TransformStamped {
                            header: Header {
                                stamp,
                                frame_id: frames.odom.clone(),
                            },
                            child_frame_id: frames.base.clone(),
                            transform: base,
                        },
                    ],
                });
                let _ = amcl.publish(PoseWithCovarianceStamped {
                    header: Header {
                        stamp,
                        frame_id: frames.map.clone(),
                    },
                    pose: PoseWithCovariance {
                        pose: Pose::planar(pose),
                        covariance: [0.0; 36],
                    },
                });
                let _ = info.publish(convert::camera_info(
                    &f.camera.intrinsics,
                    stamp,
                    &cam_frame,
                ));
                let _ = depth.publish(convert::depth_image(
                    &f.depth_m, f.width, f.height, stamp, &cam_frame,
                ));
                let _ = color.publish(convert::rgb_image(
                    &f.rgb, f.width, f.height, stamp, &cam_frame,
                ));
                p.stamps.push_back((stamp.as_nanos(), f.seq));
                while p.stamps.len() > 600 {
                    p.stamps.pop_front();
                }
            }
        }
        // every goal: execute, render the new state, then answer
        let mut run = |robot: &mut dyn SimRobot, call: PrimitiveCall| -> Outcome {
            let o = robot.execute(&call);
            executed += 1;
            if let Err(e) = render(robot) {
                tracing::warn!("render after {}: {e}", call.name());
            }
            publish_costmap(robot, true);
            publish_outcome(robot);
            next_pub = Instant::now();
            o
        };
        let snapshot = |published: &Arc<Mutex<Published>>| {
            let p = published
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            Published {
                frame: p.frame.clone(),
                stamps: p.stamps.clone(),
            }
        };
        let pubs = snapshot(&published);
        worked |= nav.poll(|g| {
            let (_, floor) = robot.pose();
            let pose = g.pose.pose.to_pose2();
            let landmark = robot.landmark_at(floor, pose);
            let o = run(
                robot,
                PrimitiveCall::NavigateToPose {
                    landmark,
                    floor,
                    pose,
                },
            );
            let (st, r) = nav_result(&o);
            let fb = NavigateToPoseFeedback {
                current_pose: PoseStamped {
                    header: Header {
                        stamp: Time::now(),
                        frame_id: frames.map.clone(),
                    },
                    pose: Pose::planar(robot.pose().0),
                },
                ..Default::default()
            };
            (st, r, Some(fb))
        });
        worked |= spin.poll(|g| {
            // the simulator has no turn in place: the turn is applied to the next drive
            pending_yaw += f64::from(g.target_yaw);
            (GoalStatusEnum::Succeeded, BehaviorResult::default(), None)
        });
        for (ep, sign) in [(&mut drive, 1.0), (&mut backup, -1.0)] {
            worked |= ep.poll(|g| {
                let d = g.target.x.abs() * sign;
                let (dx, dy) = (d * pending_yaw.cos(), d * pending_yaw.sin());
                let direction = direction_name(dy.atan2(dx));
                pending_yaw = 0.0;
                let o = run(
                    robot,
                    PrimitiveCall::MoveBaseRelative {
                        direction,
                        dx_m: dx,
                        dy_m: dy,
                    },
                );
                let (st, r) = behavior_result(&o);
                (st, r, None)
            });
        }
        let with_target = |t: &TargetMsg,
                           f: &mut dyn FnMut(Target) -> Outcome|
         -> (
            GoalStatusEnum,
            ManipulationResult,
            Option<ManipulationFeedback>,
        ) {
            let o = match target_of(t, &pubs) {
                Ok(target) => f(target),
                Err(o) => o,
            };
            let (st, r) = outcome_result(&o);
            (st, r, None)
        };
        worked |= near.poll(|g| {
            with_target(&g.target, &mut |target| {
                run(robot, PrimitiveCall::NavigateNear { target })
            })
        });
        worked |= pick.poll(|g| {
            with_target(&g.target, &mut |target| {
                run(robot, PrimitiveCall::Pick { target })
            })
        });
        worked |= push.poll(|g| {
            let (direction, dm, distance_m) = (
                g.direction.clone(),
                [g.direction_map.x, g.direction_map.y],
                g.distance_m,
            );
            with_target(&g.target, &mut |target| {
                run(
                    robot,
                    PrimitiveCall::Push {
                        target,
                        direction: direction.clone(),
                        direction_map: dm,
                        distance_m,
                    },
                )
            })
        });
        worked |= button.poll(|g| {
            let action = match g.action.as_str() {
                "call" => Some(ButtonAction::Call),
                "ride" => Some(ButtonAction::Ride),
                _ => None,
            };
            match action {
                Some(action) => with_target(&g.target, &mut |target| {
                    run(robot, PrimitiveCall::PressButton { target, action })
                }),
                None => {
                    let (st, r) = outcome_result(&Outcome::fail(
                        FailureKind::InvalidCall,
                        format!("press_button action `{}`: use call or ride", g.action),
                    ));
                    (st, r, None)
                }
            }
        });
        worked |= door.poll(|g| {
            let o = match g.side.as_str() {
                "left" => run(robot, PrimitiveCall::OpenDoor { side: Side::Left }),
                "right" => run(robot, PrimitiveCall::OpenDoor { side: Side::Right }),
                other => Outcome::fail(
                    FailureKind::InvalidCall,
                    format!("open_door side `{other}`: use left or right"),
                ),
            };
            let (st, r) = outcome_result(&o);
            (st, r, None)
        });
        worked |= state.poll(|g| {
            let o = run(
                robot,
                PrimitiveCall::SetState {
                    key: g.key,
                    value: g.value,
                },
            );
            let (st, r) = outcome_result(&o);
            (st, r, None)
        });
        worked |= map_server.poll(|url| {
            let want = std::path::Path::new(url);
            let floor = robot
                .floor_maps()
                .into_iter()
                .find(|(_, p)| {
                    p == want || p.file_name() == want.file_name() && want.file_name().is_some()
                })
                .map(|(f, _)| f)?;
            robot.floor_map(floor).map(|(_, m)| m)
        });
        while let Ok(Some((m, _))) = initial_pose.take() {
            worked = true;
            tracing::info!(
                x = m.pose.pose.position.x,
                y = m.pose.pose.position.y,
                "initialpose received (the simulator knows its pose)"
            );
        }
        if !worked {
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    Ok(executed)
}

/// The direction name of a heading in the base frame.
pub fn direction_name(heading_rad: f64) -> String {
    let a = heading_rad.to_degrees();
    if a.abs() <= 45.0 {
        "forward"
    } else if a.abs() >= 135.0 {
        "backward"
    } else if a > 0.0 {
        "left"
    } else {
        "right"
    }
    .into()
}
