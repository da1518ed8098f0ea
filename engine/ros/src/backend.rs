//! [`RosBackend`]: bumble's robot over ROS 2. Navigation goes to Nav2, short motions to the
//! Nav2 behaviour servers (or `/cmd_vel`), manipulation to the `bumble_interfaces` actions (or
//! a generic binding), camera and pose come from the subscriptions of [`crate::sensors`].
//! After an elevator ride the new floor's map is loaded into the map server and the cab pose
//! sent as `/initialpose`; the load is confirmed by `LoadMap`'s reply or by the new map on
//! `/map`, whichever arrives first.

use crate::call::{self, CallError, CancelFlag};
use crate::convert;
use crate::link::{self, Link, LinkError};
use crate::msg::*;
use crate::nav2;
use crate::sensors::{self, FrameError, SensorThread};
use bumble_bundle::registry::PrimitiveKind;
use bumble_bundle::ros2::{Distro, EndpointKind, MoveBaseMode, Ros2Settings, interface_action};
use bumble_core::{
    BackendError, FailureKind, Frame, Observation, Outcome, PrimitiveCall, RobotBackend,
    RobotState, Target,
};
use bumble_geom::{OccupancyGrid, Pose2};
use bumble_world::BuildingWorld;
use ros2_client::action::ActionClient;
use ros2_client::action_msgs::GoalStatusEnum;
use ros2_client::service::Client;
use ros2_client::{Message, Publisher, Subscription};
use std::collections::{BTreeMap, VecDeque};
use std::sync::Arc;
use std::time::{Duration, Instant};

mod nav;

type Manip<G> = ActionClient<G, ManipulationResult, ManipulationFeedback>;

enum NavClient {
    Jazzy(ActionClient<NavigateToPoseGoal, NavigateToPoseResult, NavigateToPoseFeedback>),
    Humble(ActionClient<NavigateToPoseGoal, EmptyResult, NavigateToPoseFeedback>),
}

enum BehaviorClient<G: Message + Clone + 'static, F: Message + 'static> {
    Jazzy(ActionClient<G, BehaviorResult, F>),
    Humble(ActionClient<G, BehaviorResultHumble, F>),
}

/// A primitive's endpoint, created on first use.
enum Endpoint {
    Pick(Manip<PickGoal>),
    Push(Manip<PushGoal>),
    OpenDoor(Manip<OpenDoorGoal>),
    PressButton(Manip<PressButtonGoal>),
    SetState(Manip<SetStateGoal>),
    StringTopic(Publisher<StringMsg>),
    BoolTopic(Publisher<BoolMsg>),
    EmptyTopic(Publisher<Empty>),
    Trigger(Client<Empty, TriggerResponse>),
    SetBool(Client<SetBoolRequest, TriggerResponse>),
    EmptyService(Client<Empty, Empty>),
}

/// The primitive a call is (one arm per primitive: a new one is flagged here).
fn primitive_kind(call: &PrimitiveCall) -> PrimitiveKind {
    match call {
        PrimitiveCall::NavigateToPose { .. } => PrimitiveKind::NavigateToPose,
        PrimitiveCall::NavigateNear { .. } => PrimitiveKind::NavigateNear,
        PrimitiveCall::MoveBaseRelative { .. } => PrimitiveKind::MoveBaseRelative,
        PrimitiveCall::Pick { .. } => PrimitiveKind::Pick,
        PrimitiveCall::Push { .. } => PrimitiveKind::Push,
        PrimitiveCall::OpenDoor { .. } => PrimitiveKind::OpenDoor,
        PrimitiveCall::PressButton { .. } => PrimitiveKind::PressButton,
        PrimitiveCall::SetState { .. } => PrimitiveKind::SetState,
        PrimitiveCall::Done { .. } => PrimitiveKind::Done,
    }
}

/// Where the robot starts and what the backend knows about the building.
#[derive(Clone)]
pub struct RosOptions {
    /// The `ros2:` settings.
    pub settings: Ros2Settings,
    /// The floor the robot is on at the start.
    pub start_floor: i32,
    /// Stops the current goal when it returns true (Ctrl-C).
    pub cancel: Option<CancelFlag>,
}

/// The ROS 2 robot.
pub struct RosBackend {
    link: Link,
    s: Ros2Settings,
    world: Arc<BuildingWorld>,
    floor: i32,
    holding: bool,
    in_elevator: Option<String>,
    sensors: SensorThread,
    nav: NavClient,
    near: Option<Manip<NavigateNearGoal>>,
    drive: Option<BehaviorClient<DriveOnHeadingGoal, DriveOnHeadingFeedback>>,
    backup: Option<BehaviorClient<DriveOnHeadingGoal, DriveOnHeadingFeedback>>,
    spin: Option<BehaviorClient<SpinGoal, SpinFeedback>>,
    cmd_vel: Option<Publisher<Twist>>,
    load_map: Option<Client<LoadMapRequest, LoadMapResponse>>,
    /// The map server's `/map` (transient-local): a new map there confirms a `LoadMap`.
    map_sub: Subscription<OccupancyGridMsg>,
    /// `map_load_time` of the newest map seen on `/map`.
    last_map_load: Option<Time>,
    /// The robot's costmap (`topics.costmap`, transient-local), for `navigate_near`.
    costmap_sub: Subscription<OccupancyGridMsg>,
    /// The newest costmap received on this floor: its stamp and grid.
    costmap: Option<(Time, Arc<OccupancyGrid>)>,
    /// When the primitive before the current one was sent: a costmap older than that may not
    /// show what it changed.
    previous_call: Option<Time>,
    /// When the current primitive was sent.
    this_call: Option<Time>,
    initial_pose: Publisher<PoseWithCovarianceStamped>,
    endpoints: BTreeMap<PrimitiveKind, Endpoint>,
    seq: u64,
    /// Recent frames: seq → (colour stamp, frame), for targets.
    frames: VecDeque<(u64, Time, Frame)>,
    motion_end: Option<Time>,
    cancel: Option<CancelFlag>,
    sensors_checked: bool,
}

impl std::fmt::Debug for RosBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RosBackend")
            .field("domain_id", &self.link.domain_id)
            .field("floor", &self.floor)
            .finish_non_exhaustive()
    }
}

fn secs(s: f64) -> Duration {
    Duration::from_secs_f64(s.max(0.0))
}

fn le(e: LinkError) -> BackendError {
    BackendError(e.0)
}

impl RosBackend {
    /// Joins the ROS domain, subscribes to the sensors and creates the Nav2 clients. Fails
    /// only on DDS setup errors; a missing robot shows at the first observation, by name. The
    /// building may be shared with the decision loop (`Arc`).
    pub fn connect(
        world: impl Into<Arc<BuildingWorld>>,
        opts: RosOptions,
    ) -> Result<RosBackend, BackendError> {
        let world = world.into();
        let s = opts.settings;
        if world.floor(opts.start_floor).is_none() {
            return Err(BackendError(format!(
                "building `{}` has no floor {}",
                world.name(),
                opts.start_floor
            )));
        }
        let mut link = Link::new(&s, &s.node_name, &s.namespace).map_err(le)?;
        let sensors = SensorThread::start(&mut link, &s).map_err(le)?;
        let nav_type = "nav2_msgs/action/NavigateToPose";
        let nav = match s.distro {
            Distro::Jazzy => NavClient::Jazzy(
                call::action_client(&mut link, &s.actions.navigate_to_pose, nav_type)
                    .map_err(le)?,
            ),
            Distro::Humble => NavClient::Humble(
                call::action_client(&mut link, &s.actions.navigate_to_pose, nav_type)
                    .map_err(le)?,
            ),
        };
        let initial_pose = sensors::publisher(
            &mut link,
            &s.topics.initial_pose,
            "geometry_msgs",
            "PoseWithCovarianceStamped",
            &link::reliable(1),
        )
        .map_err(le)?;
        // subscribed from the start, so the map already loaded is known before a ride
        let map_sub = sensors::subscribe(
            &mut link,
            &s.topics.map,
            "nav_msgs",
            "OccupancyGrid",
            &link::latched(1),
        )
        .map_err(le)?;
        let costmap_sub = sensors::subscribe(
            &mut link,
            &s.topics.costmap,
            "nav_msgs",
            "OccupancyGrid",
            &link::latched(1),
        )
        .map_err(le)?;
        Ok(RosBackend {
            link,
            map_sub,
            last_map_load: None,
            costmap_sub,
            costmap: None,
            previous_call: None,
            this_call: None,
            world,
            floor: opts.start_floor,
            holding: false,
            in_elevator: None,
            sensors,
            nav,
            near: None,
            drive: None,
            backup: None,
            spin: None,
            cmd_vel: None,
            load_map: None,
            initial_pose,
            endpoints: BTreeMap::new(),
            seq: 0,
            frames: VecDeque::new(),
            motion_end: None,
            cancel: opts.cancel,
            sensors_checked: false,
            s,
        })
    }

    /// The DDS domain in use.
    pub fn domain_id(&self) -> u16 {
        self.link.domain_id
    }

    fn discovery(&self) -> Duration {
        secs(self.s.timeouts.discovery_secs)
    }

    /// Waits for publishers of colour, depth and camera_info; names the missing ones.
    fn check_sensor_publishers(&mut self) -> Result<(), BackendError> {
        if self.sensors_checked {
            return Ok(());
        }
        let t = &self.s.topics;
        let topics = [
            (t.color.clone(), "sensor_msgs/msg/Image"),
            (t.depth.clone(), "sensor_msgs/msg/Image"),
            (t.camera_info.clone(), "sensor_msgs/msg/CameraInfo"),
        ];
        let timeout = self.discovery();
        let ok = self.link.wait_until(timeout, || {
            topics
                .iter()
                .all(|(n, _)| self.link.remote_writers(&link::dds_topic(n)) > 0)
        });
        if !ok {
            let missing: Vec<String> = topics
                .iter()
                .filter(|(n, _)| self.link.remote_writers(&link::dds_topic(n)) == 0)
                .map(|(n, ty)| format!("{n} ({ty})"))
                .collect();
            return Err(BackendError(format!(
                "no publisher on {} after {:.0} s on ROS_DOMAIN_ID={}: check that the camera driver runs (`ros2 topic list`, `ros2 topic info -v TOPIC`), that ROS_DOMAIN_ID matches the robot's, and the topic names in bumble.yaml's ros2.topics",
                missing.join(", "),
                timeout.as_secs_f64(),
                self.link.domain_id
            )));
        }
        self.sensors_checked = true;
        Ok(())
    }

    /// The next frame (waits up to the frame age limit for one, e.g. after a motion).
    fn frame(&mut self) -> Result<Frame, BackendError> {
        self.check_sensor_publishers()?;
        let wait = secs(self.s.timeouts.frame_max_age_secs.max(1.0));
        let end = Instant::now() + wait;
        // since when the newest image has waited for the camera's transform at its stamp
        let mut tf_wait: Option<Instant> = None;
        loop {
            let attempt = {
                let g = self.sensors.lock();
                g.frame(&self.s, self.seq + 1, self.motion_end, Time::now())
            };
            match attempt {
                Err(FrameError::Tf(m)) => return Err(BackendError(m)),
                Err(FrameError::TfPending(m))
                    if tf_wait
                        .get_or_insert_with(Instant::now)
                        .elapsed()
                        .as_secs_f64()
                        >= self.s.tf_timeout_secs =>
                {
                    return Err(BackendError(format!(
                        "{m}, and no newer transform arrived within ros2.tf_timeout_secs ({} s)",
                        self.s.tf_timeout_secs
                    )));
                }
                Ok((frame, stamp)) => {
                    self.seq += 1;
                    self.frames.push_back((frame.seq, stamp, frame.clone()));
                    while self.frames.len() > 8 {
                        self.frames.pop_front();
                    }
                    return Ok(frame);
                }
                Err(e) if Instant::now() >= end => {
                    return Err(BackendError(match e {
                        FrameError::Missing(topic) => format!(
                            "nothing usable received on {topic} within {:.1} s although a publisher is there: check its QoS (ros2.qos.sensors: best_effort matches every publisher) and `ros2 topic hz {topic}`",
                            wait.as_secs_f64()
                        ),
                        FrameError::Stale(m) => format!("camera stale: {m}"),
                        FrameError::Bad(m) | FrameError::Tf(m) | FrameError::TfPending(m) => m,
                    }));
                }
                Err(_) => std::thread::sleep(Duration::from_millis(5)),
            }
        }
    }

    fn state(&self, pose: Pose2) -> RobotState {
        let floor_name = self.world.floor(self.floor).and_then(|f| f.name.clone());
        let nearest = self
            .world
            .landmarks_on_floor(self.floor)
            .into_iter()
            .min_by(|a, b| {
                let da = (a.pose.x_m - pose.x_m).hypot(a.pose.y_m - pose.y_m);
                let db = (b.pose.x_m - pose.x_m).hypot(b.pose.y_m - pose.y_m);
                da.total_cmp(&db)
            })
            .map(|l| l.id.clone());
        RobotState {
            building: self.world.name().to_string(),
            floor: self.floor,
            floor_name,
            pose,
            nearest_landmark: nearest,
            holding: self.holding,
            in_elevator: self.in_elevator.clone(),
        }
    }

    fn stamp_of(&self, seq: u64) -> Option<(Time, &Frame)> {
        self.frames
            .iter()
            .find(|(s, _, _)| *s == seq)
            .map(|(_, t, f)| (*t, f))
    }

    fn target_msg(&self, t: &Target) -> Result<TargetMsg, Outcome> {
        let Some((stamp, frame)) = self.stamp_of(t.frame_seq) else {
            return Err(Outcome::fail(
                FailureKind::InvalidCall,
                format!(
                    "the target comes from frame {}, which is no longer among the recent frames",
                    t.frame_seq
                ),
            ));
        };
        let cam_frame = self.s.frames.camera.clone().unwrap_or_default();
        let (point, valid) = match t.centroid_map {
            Some(c) => (
                Point {
                    x: c[0],
                    y: c[1],
                    z: c[2],
                },
                true,
            ),
            None => (Point::default(), false),
        };
        Ok(TargetMsg {
            image_header: Header {
                stamp,
                frame_id: cam_frame,
            },
            point: PointStamped {
                header: Header {
                    stamp,
                    frame_id: self.s.frames.map.clone(),
                },
                point,
            },
            point_valid: valid,
            distance_m: t.distance_m.unwrap_or(f64::NAN),
            bbox: RegionOfInterest {
                x_offset: t.bbox.x_min,
                y_offset: t.bbox.y_min,
                height: t.bbox.y_max.saturating_sub(t.bbox.y_min) + 1,
                width: t.bbox.x_max.saturating_sub(t.bbox.x_min) + 1,
                do_rectify: false,
            },
            mask_rle: if t.mask.width() == frame.width && t.mask.height() == frame.height {
                convert::mask_rle(&t.mask)
            } else {
                Vec::new()
            },
            valid_points: t.valid_points as u32,
            invalid_points: t.invalid_points as u32,
        })
    }

    fn call_failure(&self, e: CallError, what: &str) -> Outcome {
        let kind = FailureKind::Backend;
        let label = match &e {
            CallError::NoServer(_) => "server missing",
            CallError::Rejected(_) => "goal rejected",
            CallError::Timeout(_) => "timeout",
            CallError::Cancelled(_) => "cancelled",
            CallError::Dds(_) => "dds",
        };
        let reason = format!("{what}: {e}");
        // the robot never answered: an infrastructure failure that ends the trial (exit 3);
        // a rejected goal is the robot's own answer, a recorded outcome
        let out = match e {
            CallError::NoServer(_) | CallError::Timeout(_) | CallError::Dds(_) => {
                Outcome::unreachable(reason)
            }
            CallError::Rejected(_) | CallError::Cancelled(_) => Outcome::fail(kind, reason),
        };
        out.with("ros_error", label)
    }

    fn manip_call<G: Message + Clone + 'static>(
        &self,
        c: &Manip<G>,
        name: &str,
        ty: &str,
        goal: G,
    ) -> Outcome {
        if let Err(e) = call::wait_action_server(&self.link, name, ty, self.discovery()) {
            return self.call_failure(e, name);
        }
        let r = call::run_action(
            c,
            name,
            goal,
            secs(self.s.timeouts.action_secs),
            secs(self.s.timeouts.service_secs),
            self.cancel.as_ref(),
            |f: &ManipulationFeedback| tracing::info!(phase = %f.phase, "{name} feedback"),
        );
        match r {
            Ok(end) => manip_outcome(end.status, &end.result, name),
            Err(e) => self.call_failure(e, name),
        }
    }

    fn move_base(&mut self, direction: &str, dx: f64, dy: f64) -> Outcome {
        let dist = dx.hypot(dy);
        if !(dist.is_finite()) || dist > 1.0 {
            return Outcome::fail(
                FailureKind::InvalidCall,
                format!("move_base takes short finite steps, got ({dx}, {dy}) m"),
            );
        }
        let speed = self.s.move_speed_mps;
        let out = match self.s.move_base {
            MoveBaseMode::CmdVel => self.move_cmd_vel(dx, dy, speed),
            MoveBaseMode::Nav2Behaviors => self.move_behaviors(dx, dy, speed),
        };
        self.motion_end = Some(Time::now());
        out.with("direction", direction)
    }

    fn move_cmd_vel(&mut self, dx: f64, dy: f64, speed: f64) -> Outcome {
        if self.cmd_vel.is_none() {
            match sensors::publisher(
                &mut self.link,
                &self.s.topics.cmd_vel,
                "geometry_msgs",
                "Twist",
                &link::reliable(1),
            ) {
                Ok(p) => self.cmd_vel = Some(call::settled(p)),
                Err(e) => return Outcome::fail(FailureKind::Backend, e.0),
            }
        }
        let topic = self.s.topics.cmd_vel.clone();
        if !self.link.wait_until(self.discovery(), || {
            self.link.remote_readers(&link::dds_topic(&topic)) > 0
        }) {
            // no base controller: the robot is not reachable (the trial ends, exit 3)
            return Outcome::unreachable(format!(
                "nobody subscribes to {topic} (geometry_msgs/msg/Twist) on ROS_DOMAIN_ID={}: is the base controller running?",
                self.link.domain_id
            ));
        }
        let Some(p) = &self.cmd_vel else {
            return Outcome::fail(FailureKind::Backend, "no cmd_vel publisher");
        };
        let dist = dx.hypot(dy);
        let (vx, vy) = if dist > 0.0 {
            (dx / dist * speed, dy / dist * speed)
        } else {
            (0.0, 0.0)
        };
        let twist = Twist {
            linear: Point {
                x: vx,
                y: vy,
                z: 0.0,
            },
            angular: Point::default(),
        };
        let mut send = |t: &Twist| p.publish(*t).map_err(|e| format!("{e:?}"));
        timed_twist(
            &mut send,
            &twist,
            dist,
            secs(dist / speed),
            self.cancel.as_ref(),
            &topic,
        )
    }

    fn move_behaviors(&mut self, dx: f64, dy: f64, speed: f64) -> Outcome {
        let dist = dx.hypot(dy);
        if dist == 0.0 {
            return Outcome::ok().with("moved_m", 0.0);
        }
        let heading = dy.atan2(dx);
        let backwards = (heading.abs() - std::f64::consts::PI).abs() < 1e-6;
        let allowance = Duration::from_secs_f64(dist / speed * 3.0 + 5.0);
        let allowance_msg = crate::msg::Duration::from_secs_f64(allowance.as_secs_f64());
        let distro = self.s.distro;
        if !backwards && heading.abs() > 1e-6 {
            let name = self.s.actions.spin.clone();
            if self.spin.is_none() {
                match behavior_client(&mut self.link, &name, "nav2_msgs/action/Spin", distro) {
                    Ok(c) => self.spin = Some(call::settled(c)),
                    Err(e) => return Outcome::fail(FailureKind::Backend, e.0),
                }
            }
            let goal = SpinGoal {
                target_yaw: heading as f32,
                time_allowance: allowance_msg,
            };
            if let Some(c) = &self.spin {
                let o = self.behavior(c, &name, "nav2_msgs/action/Spin", goal, allowance, |_| {});
                if !o.success {
                    // turned (maybe part way), not moved
                    return o;
                }
            }
        }
        let (name, ty, slot) = if backwards {
            (
                self.s.actions.backup.clone(),
                "nav2_msgs/action/BackUp",
                &mut self.backup,
            )
        } else {
            (
                self.s.actions.drive_on_heading.clone(),
                "nav2_msgs/action/DriveOnHeading",
                &mut self.drive,
            )
        };
        if slot.is_none() {
            match behavior_client(&mut self.link, &name, ty, distro) {
                Ok(c) => *slot = Some(call::settled(c)),
                Err(e) => return Outcome::fail(FailureKind::Backend, e.0),
            }
        }
        let goal = DriveOnHeadingGoal {
            target: Point {
                x: if backwards { -dist } else { dist },
                y: 0.0,
                z: 0.0,
            },
            speed: speed as f32,
            time_allowance: allowance_msg,
        };
        let c = if backwards {
            self.backup.as_ref()
        } else {
            self.drive.as_ref()
        };
        // the distance the robot reported so far: what a cancelled or aborted drive did
        let mut traveled: Option<f32> = None;
        let track = |f: &DriveOnHeadingFeedback| traveled = Some(f.distance_traveled);
        let out = match c {
            Some(c) => self.behavior(c, &name, ty, goal, allowance, track),
            None => return Outcome::fail(FailureKind::Backend, "no behaviour client"),
        };
        match (out.success, traveled) {
            (true, _) => out.with("moved_m", dist),
            (false, Some(d)) => out.with("moved_m", f64::from(d).abs()),
            // the drive ended without the robot saying how far it got: no distance is claimed
            (false, None) => out,
        }
    }

    fn behavior<G: Message + Clone + 'static, F: Message + Clone + 'static>(
        &self,
        c: &BehaviorClient<G, F>,
        name: &str,
        ty: &str,
        goal: G,
        allowance: Duration,
        mut on_feedback: impl FnMut(&F),
    ) -> Outcome {
        if let Err(e) = call::wait_action_server(&self.link, name, ty, self.discovery()) {
            return self.call_failure(e, name);
        }
        let resp = secs(self.s.timeouts.service_secs);
        let timeout = allowance + Duration::from_secs(5);
        let cancel = self.cancel.as_ref();
        let r = match c {
            BehaviorClient::Jazzy(c) => {
                call::run_action(c, name, goal, timeout, resp, cancel, &mut on_feedback)
                    .map(|e| (e.status, e.result.error_code, e.result.error_msg))
            }
            BehaviorClient::Humble(c) => {
                call::run_action(c, name, goal, timeout, resp, cancel, &mut on_feedback)
                    .map(|e| (e.status, 0, String::new()))
            }
        };
        match r {
            Ok((GoalStatusEnum::Succeeded, _, _)) => Outcome::ok(),
            Ok((status, code, msg)) => {
                let kind = if code == nav2::code::COLLISION_AHEAD {
                    FailureKind::Collision
                } else {
                    nav2::failure_of(code).0
                };
                Outcome::fail(
                    kind,
                    format!("{name} ended {status:?}: {msg} (code {code})"),
                )
                .with("nav2_error_code", code)
            }
            Err(e) => self.call_failure(e, name),
        }
    }

    /// The endpoint that carries `kind` (created on first use): its `bumble_interfaces` action,
    /// or the generic topic or service a `bindings:` entry names.
    fn endpoint(&mut self, kind: PrimitiveKind) -> Result<(), Outcome> {
        if self.endpoints.contains_key(&kind) {
            return Ok(());
        }
        let primitive = kind.name();
        let Some(b) = self.s.binding(kind) else {
            return Err(Outcome::fail(
                FailureKind::InvalidCall,
                format!("`{primitive}` has no ROS binding"),
            ));
        };
        let l = &mut self.link;
        let n = b.name.as_str();
        let ty = b.type_name.as_str();
        let fail = |e: LinkError| Outcome::fail(FailureKind::Backend, e.0);
        let cannot_carry = || {
            Outcome::fail(
                FailureKind::InvalidCall,
                format!(
                    "`{primitive}` is bound to a {:?} of type `{ty}`, which cannot carry it (see `bumble lint`)",
                    b.kind
                ),
            )
        };
        let own_action = b.kind == EndpointKind::Action && interface_action(kind) == Some(ty);
        let ep = if own_action {
            match kind {
                PrimitiveKind::Pick => Endpoint::Pick(call::action_client(l, n, ty).map_err(fail)?),
                PrimitiveKind::Push => Endpoint::Push(call::action_client(l, n, ty).map_err(fail)?),
                PrimitiveKind::OpenDoor => {
                    Endpoint::OpenDoor(call::action_client(l, n, ty).map_err(fail)?)
                }
                PrimitiveKind::PressButton => {
                    Endpoint::PressButton(call::action_client(l, n, ty).map_err(fail)?)
                }
                PrimitiveKind::SetState => {
                    Endpoint::SetState(call::action_client(l, n, ty).map_err(fail)?)
                }
                // Nav2 carries these (`ros2.actions`), not a binding: `binding` has none for them
                PrimitiveKind::NavigateToPose
                | PrimitiveKind::NavigateNear
                | PrimitiveKind::MoveBaseRelative
                | PrimitiveKind::Done => return Err(cannot_carry()),
            }
        } else {
            match (b.kind, ty) {
                (EndpointKind::Topic, "std_msgs/msg/String") => Endpoint::StringTopic(
                    sensors::publisher(l, n, "std_msgs", "String", &link::reliable(1))
                        .map_err(fail)?,
                ),
                (EndpointKind::Topic, "std_msgs/msg/Bool") => Endpoint::BoolTopic(
                    sensors::publisher(l, n, "std_msgs", "Bool", &link::reliable(1))
                        .map_err(fail)?,
                ),
                (EndpointKind::Topic, "std_msgs/msg/Empty") => Endpoint::EmptyTopic(
                    sensors::publisher(l, n, "std_msgs", "Empty", &link::reliable(1))
                        .map_err(fail)?,
                ),
                (EndpointKind::Service, "std_srvs/srv/Trigger") => {
                    Endpoint::Trigger(call::service_client(l, n, ty).map_err(fail)?)
                }
                (EndpointKind::Service, "std_srvs/srv/SetBool") => {
                    Endpoint::SetBool(call::service_client(l, n, ty).map_err(fail)?)
                }
                (EndpointKind::Service, "std_srvs/srv/Empty") => {
                    Endpoint::EmptyService(call::service_client(l, n, ty).map_err(fail)?)
                }
                _ => return Err(cannot_carry()),
            }
        };
        self.endpoints.insert(kind, call::settled(ep));
        Ok(())
    }

    fn render_field(
        &self,
        kind: PrimitiveKind,
        field: &str,
        call: &PrimitiveCall,
    ) -> Result<String, Outcome> {
        let primitive = kind.name();
        let b = self.s.binding(kind);
        let Some(tpl) = b.as_ref().and_then(|b| b.fields.get(field)) else {
            return Ok(String::new());
        };
        let ctx = serde_json::to_value(call).unwrap_or_default();
        minijinja::Environment::new()
            .render_str(tpl, minijinja::Value::from(minijinja::value::Serde(&ctx)))
            .map_err(|e| {
                Outcome::fail(
                    FailureKind::InvalidCall,
                    format!("ros2 bindings.{primitive}.fields.{field}: {e}"),
                )
            })
    }

    fn manipulate(&mut self, call: &PrimitiveCall) -> Outcome {
        let kind = primitive_kind(call);
        let primitive = kind.name();
        if let Err(o) = self.endpoint(kind) {
            return o;
        }
        let Some(b) = self.s.binding(kind) else {
            return Outcome::fail(FailureKind::InvalidCall, "unbound");
        };
        let name = b.name.clone();
        let ty = b.type_name.clone();
        let Some(ep) = self.endpoints.get(&kind) else {
            return Outcome::fail(FailureKind::Backend, "endpoint vanished");
        };
        let target = |t: &Target| self.target_msg(t);
        match (ep, call) {
            (Endpoint::Pick(c), PrimitiveCall::Pick { target: t }) => match target(t) {
                Ok(tm) => self.manip_call(c, &name, &ty, PickGoal { target: tm }),
                Err(o) => o,
            },
            (
                Endpoint::Push(c),
                PrimitiveCall::Push {
                    target: t,
                    direction,
                    direction_map,
                    distance_m,
                },
            ) => match target(t) {
                Ok(tm) => self.manip_call(
                    c,
                    &name,
                    &ty,
                    PushGoal {
                        target: tm,
                        direction: direction.clone(),
                        direction_map: Point {
                            x: direction_map[0],
                            y: direction_map[1],
                            z: 0.0,
                        },
                        distance_m: *distance_m,
                    },
                ),
                Err(o) => o,
            },
            (Endpoint::OpenDoor(c), PrimitiveCall::OpenDoor { side }) => {
                let side = serde_json::to_value(side)
                    .ok()
                    .and_then(|v| v.as_str().map(str::to_string))
                    .unwrap_or_default();
                self.manip_call(c, &name, &ty, OpenDoorGoal { side })
            }
            (Endpoint::PressButton(c), PrimitiveCall::PressButton { target: t, action }) => {
                match target(t) {
                    Ok(tm) => {
                        let action = serde_json::to_value(action)
                            .ok()
                            .and_then(|v| v.as_str().map(str::to_string))
                            .unwrap_or_default();
                        self.manip_call(c, &name, &ty, PressButtonGoal { target: tm, action })
                    }
                    Err(o) => o,
                }
            }
            (Endpoint::SetState(c), PrimitiveCall::SetState { key, value }) => self.manip_call(
                c,
                &name,
                &ty,
                SetStateGoal {
                    key: key.clone(),
                    value: value.clone(),
                },
            ),
            (Endpoint::StringTopic(p), _) => match self.render_field(kind, "data", call) {
                Ok(data) => {
                    publish_once(&self.link, p, &name, StringMsg { data }, self.discovery())
                }
                Err(o) => o,
            },
            (Endpoint::BoolTopic(p), _) => match self.render_field(kind, "data", call) {
                Ok(data) => match parse_bool(&data) {
                    Some(v) => {
                        publish_once(&self.link, p, &name, BoolMsg { data: v }, self.discovery())
                    }
                    None => Outcome::fail(
                        FailureKind::InvalidCall,
                        format!(
                            "bindings.{primitive}.fields.data rendered `{data}`, not true/false"
                        ),
                    ),
                },
                Err(o) => o,
            },
            (Endpoint::EmptyTopic(p), _) => {
                publish_once(&self.link, p, &name, Empty::default(), self.discovery())
            }
            (Endpoint::Trigger(c), _) => self.service_bool(c, &name, &ty, Empty::default()),
            (Endpoint::SetBool(c), _) => match self.render_field(kind, "data", call) {
                Ok(data) => match parse_bool(&data) {
                    Some(v) => self.service_bool(c, &name, &ty, SetBoolRequest { data: v }),
                    None => Outcome::fail(
                        FailureKind::InvalidCall,
                        format!(
                            "bindings.{primitive}.fields.data rendered `{data}`, not true/false"
                        ),
                    ),
                },
                Err(o) => o,
            },
            (Endpoint::EmptyService(c), _) => {
                if let Err(e) = call::wait_service(&self.link, &name, &ty, self.discovery()) {
                    return self.call_failure(e, &name);
                }
                match call::call_service(
                    c,
                    &name,
                    Empty::default(),
                    secs(self.s.timeouts.service_secs),
                ) {
                    Ok(_) => Outcome::ok(),
                    Err(e) => self.call_failure(e, &name),
                }
            }
            _ => Outcome::fail(
                FailureKind::InvalidCall,
                format!("`{primitive}` is bound to `{ty}`, which does not carry it"),
            ),
        }
    }

    fn service_bool<Q: Message + Clone + 'static>(
        &self,
        c: &Client<Q, TriggerResponse>,
        name: &str,
        ty: &str,
        req: Q,
    ) -> Outcome {
        if let Err(e) = call::wait_service(&self.link, name, ty, self.discovery()) {
            return self.call_failure(e, name);
        }
        match call::call_service(c, name, req, secs(self.s.timeouts.service_secs)) {
            Ok(r) if r.success => Outcome::ok().with("message", r.message),
            Ok(r) => Outcome::fail(FailureKind::Backend, format!("{name}: {}", r.message)),
            Err(e) => self.call_failure(e, name),
        }
    }

    /// After a ride: load the new floor's map into the map server and announce the cab pose.
    fn change_floor(
        &mut self,
        floor: i32,
        elevator: Option<&str>,
    ) -> Result<BTreeMap<String, serde_json::Value>, Outcome> {
        let mut details = BTreeMap::new();
        let Some(fl) = self.world.floor(floor) else {
            return Err(Outcome::fail(
                FailureKind::WrongFloor,
                format!("the elevator arrived at floor {floor}, which the building does not have"),
            ));
        };
        let map_url = self
            .s
            .floors
            .get(&floor)
            .map(|f| f.map_url.clone())
            .unwrap_or_else(|| fl.map_path.display().to_string());
        let (own_size, own_path) = ((fl.grid.width(), fl.grid.height()), fl.map_path.clone());
        let name = self.s.services.load_map.clone();
        let ty = "nav2_msgs/srv/LoadMap";
        if self.load_map.is_none() {
            match call::service_client(&mut self.link, &name, ty) {
                Ok(c) => self.load_map = Some(call::settled(c)),
                Err(e) => return Err(Outcome::fail(FailureKind::Backend, e.0)),
            }
        }
        if let Err(e) = call::wait_service(&self.link, &name, ty, self.discovery()) {
            return Err(self.call_failure(e, "loading the new floor's map"));
        }
        // the map the server had before: a map on /map only confirms the load when it is newer
        while let Ok(Some((m, _))) = self.map_sub.take() {
            self.last_map_load = Some(m.info.map_load_time);
        }
        let Some(c) = &self.load_map else {
            return Err(Outcome::fail(FailureKind::Backend, "no load_map client"));
        };
        let (map_sub, before) = (&self.map_sub, self.last_map_load);
        let sent = Time::now();
        let slack = self.s.timeouts.frame_max_age_secs.max(1.0);
        let mut newest = None;
        // nav2's map_server publishes the loaded map on /map before it replies; a reply large
        // enough to be fragmented may be lost on the way (see docs/ros2.md), the map is not
        let answer = call::call_service_or(
            c,
            &name,
            LoadMapRequest {
                map_url: map_url.clone(),
            },
            secs(self.s.timeouts.service_secs),
            || {
                while let Ok(Some((m, _))) = map_sub.take() {
                    let t = m.info.map_load_time;
                    newest = Some(t);
                    let is_new = before != Some(t) && t.as_secs_f64() >= sent.as_secs_f64() - slack;
                    if is_new {
                        return Some(m);
                    }
                }
                None
            },
        );
        if let Some(t) = newest {
            self.last_map_load = Some(t);
        }
        let map = match answer {
            Ok(call::Answer::Reply(r)) if r.result == load_map_result::SUCCESS => {
                details.insert("map_confirmed_by".into(), "reply".into());
                r.map
            }
            Ok(call::Answer::Reply(r)) => {
                return Err(Outcome::fail(
                    FailureKind::Backend,
                    format!(
                        "{name} could not load `{map_url}` (result {}): set ros2.floors.{floor}.map_url to the map's path on the robot",
                        r.result
                    ),
                ));
            }
            Ok(call::Answer::Other(m)) => {
                details.insert("map_confirmed_by".into(), self.s.topics.map.clone().into());
                m
            }
            Err(CallError::Timeout(m)) => {
                return Err(self.call_failure(
                    CallError::Timeout(format!(
                        "{m}; nor did a new map arrive on {}",
                        self.s.topics.map
                    )),
                    "loading the new floor's map",
                ));
            }
            Err(e) => return Err(self.call_failure(e, "loading the new floor's map")),
        };
        if map.info.width > 0 {
            details.insert(
                "map_size".into(),
                serde_json::json!([map.info.width, map.info.height]),
            );
            // the cells received (a reply may carry the metadata alone, as `sim serve`'s does)
            details.insert("map_cells".into(), map.data.len().into());
            let (w, h) = own_size;
            if (map.info.width, map.info.height) != (w, h) {
                details.insert(
                    "map_mismatch".into(),
                    format!(
                        "the robot's map of floor {floor} is {}x{} cells, bumble's ({}) {w}x{h}: poses may not agree",
                        map.info.width,
                        map.info.height,
                        own_path.display()
                    )
                    .into(),
                );
            }
        }
        details.insert("map_url".into(), serde_json::Value::from(map_url));
        let cab = elevator
            .and_then(|e| self.world.elevator(e))
            .and_then(|e| e.stops.get(&floor))
            .map(|s| s.cab);
        if let Some(cab) = cab {
            let mut cov = [0.0; 36];
            cov[0] = 0.05;
            cov[7] = 0.05;
            cov[35] = 0.02;
            let sent = self.initial_pose.publish(PoseWithCovarianceStamped {
                header: Header {
                    stamp: Time::now(),
                    frame_id: self.s.frames.map.clone(),
                },
                pose: PoseWithCovariance {
                    pose: Pose::planar(cab),
                    covariance: cov,
                },
            });
            // localisation would go on believing the robot is on the floor it left
            if let Err(e) = sent {
                return Err(Outcome::unreachable(format!(
                    "the new floor's map is loaded but the cab pose could not be published on {}: {e:?}",
                    self.s.topics.initial_pose
                )));
            }
            details.insert(
                "initial_pose".into(),
                serde_json::json!([cab.x_m, cab.y_m, cab.yaw_rad]),
            );
        }
        Ok(details)
    }

    fn nearest_elevator(&self) -> Option<String> {
        let pose = self.sensors.lock().base_pose(&self.s).ok()?;
        self.world
            .landmarks_on_floor(self.floor)
            .into_iter()
            .filter(|l| l.elevator.is_some())
            .min_by(|a, b| {
                let da = (a.pose.x_m - pose.x_m).hypot(a.pose.y_m - pose.y_m);
                let db = (b.pose.x_m - pose.x_m).hypot(b.pose.y_m - pose.y_m);
                da.total_cmp(&db)
            })
            .and_then(|l| l.elevator.clone())
    }
}

fn parse_bool(s: &str) -> Option<bool> {
    match s.trim().to_ascii_lowercase().as_str() {
        "true" | "1" | "on" | "yes" => Some(true),
        "false" | "0" | "off" | "no" => Some(false),
        _ => None,
    }
}

fn publish_once<M: serde::Serialize + std::fmt::Debug>(
    link: &Link,
    p: &Publisher<M>,
    name: &str,
    m: M,
    discovery: Duration,
) -> Outcome {
    if !link.wait_until(discovery, || {
        link.remote_readers(&link::dds_topic(name)) > 0
    }) {
        return Outcome::unreachable(format!(
            "nobody subscribes to {name} on ROS_DOMAIN_ID={} after {:.0} s",
            link.domain_id,
            discovery.as_secs_f64()
        ));
    }
    match p.publish(m) {
        Ok(()) => Outcome::ok(),
        Err(e) => Outcome::fail(FailureKind::Backend, format!("publishing on {name}: {e:?}")),
    }
}

/// How often a timed `/cmd_vel` twist is repeated (base controllers stop without one).
const TWIST_PERIOD: Duration = Duration::from_millis(50);

/// Drives `dist_m` open loop: `twist` through `send` every [`TWIST_PERIOD`] for `duration`,
/// then the stop (a zero twist). Only what happened is reported: a publish that fails — the
/// stop included — is an error outcome that ends the trial (the robot may still be moving; the
/// stop is still tried after a failed twist), and a cancelled motion is stopped at once and
/// reports how long it was commanded (`commanded_s`), never the distance it was asked for.
pub fn timed_twist(
    send: &mut dyn FnMut(&Twist) -> Result<(), String>,
    twist: &Twist,
    dist_m: f64,
    duration: Duration,
    cancel: Option<&CancelFlag>,
    topic: &str,
) -> Outcome {
    let t0 = Instant::now();
    let end = t0 + duration;
    let mut failed = None;
    let mut cancelled = false;
    while Instant::now() < end {
        if cancel.is_some_and(|c| c()) {
            cancelled = true;
            break;
        }
        if let Err(e) = send(twist) {
            failed = Some(e);
            break;
        }
        std::thread::sleep(TWIST_PERIOD.min(end.saturating_duration_since(Instant::now())));
    }
    let commanded_s = (t0.elapsed().as_secs_f64() * 1000.0).round() / 1000.0;
    let stop = send(&Twist::default());
    match (failed, stop) {
        (Some(e), stop) => Outcome::unreachable(format!(
            "publishing the motion on {topic} failed after {commanded_s:.2} s: {e}; {}",
            match stop {
                Ok(()) => "the stop command was sent".to_string(),
                Err(s) => format!("the stop command failed too ({s}): the robot may still be moving"),
            }
        ))
        .with("commanded_s", commanded_s),
        (None, Err(e)) => Outcome::unreachable(format!(
            "the stop command on {topic} could not be sent: {e}; the robot may still be moving"
        ))
        .with("commanded_s", commanded_s),
        (None, Ok(())) if cancelled => Outcome::fail(
            FailureKind::Backend,
            format!(
                "interrupted: the motion on {topic} was stopped after {commanded_s:.2} s of {:.2} s",
                duration.as_secs_f64()
            ),
        )
        .with("ros_error", "cancelled")
        .with("commanded_s", commanded_s),
        (None, Ok(())) => Outcome::ok().with("moved_m", dist_m),
    }
}

fn behavior_client<G: Message + Clone + 'static, F: Message + 'static>(
    link: &mut Link,
    name: &str,
    ty: &str,
    distro: Distro,
) -> Result<BehaviorClient<G, F>, LinkError> {
    Ok(match distro {
        Distro::Jazzy => BehaviorClient::Jazzy(call::action_client(link, name, ty)?),
        Distro::Humble => BehaviorClient::Humble(call::action_client(link, name, ty)?),
    })
}

/// The outcome of a bumble_interfaces result.
pub fn manip_outcome(status: GoalStatusEnum, r: &ManipulationResult, name: &str) -> Outcome {
    let mut out = if status == GoalStatusEnum::Succeeded && r.success {
        Outcome::ok()
    } else {
        let kind = nav2::kind_of(&r.failure_kind).unwrap_or(FailureKind::Backend);
        let msg = if r.message.is_empty() {
            format!("{name} ended {status:?} without a message")
        } else {
            r.message.clone()
        };
        Outcome::fail(kind, msg)
    };
    if !r.details_json.trim().is_empty()
        && let Ok(serde_json::Value::Object(m)) = serde_json::from_str(&r.details_json)
    {
        for (k, v) in m {
            out.details.insert(k, v);
        }
    }
    out
}

impl RobotBackend for RosBackend {
    fn label(&self) -> String {
        format!(
            "ros2 {}{} (ROS_DOMAIN_ID={}, {})",
            self.s.namespace.trim_end_matches('/'),
            if self.s.namespace == "/" { "" } else { "/" },
            self.link.domain_id,
            self.link.rmw.as_str()
        )
        .replace("ros2  ", "ros2 ")
    }

    fn observe(&mut self) -> Result<Observation, BackendError> {
        let frame = self.frame()?;
        let state = self.state(frame.base_pose);
        Ok(Observation { frame, state })
    }

    fn execute(&mut self, call: &PrimitiveCall) -> Outcome {
        self.previous_call = self.this_call.replace(Time::now());
        match call {
            PrimitiveCall::NavigateToPose {
                landmark,
                floor,
                pose,
            } => {
                if *floor != self.floor {
                    return Outcome::fail(
                        FailureKind::WrongFloor,
                        format!(
                            "the goal is on floor {floor} but the robot is on floor {}: ride the elevator first",
                            self.floor
                        ),
                    );
                }
                self.navigate(*pose, landmark.as_deref())
            }
            PrimitiveCall::NavigateNear { target } => self.navigate_near(target),
            PrimitiveCall::MoveBaseRelative {
                direction,
                dx_m,
                dy_m,
            } => self.move_base(direction, *dx_m, *dy_m),
            PrimitiveCall::Done { .. } => Outcome::ok(),
            PrimitiveCall::PressButton { action, .. } => {
                let elevator = self.in_elevator.clone().or_else(|| self.nearest_elevator());
                let mut out = self.manipulate(call);
                self.motion_end = Some(Time::now());
                if !out.success {
                    return out;
                }
                match action {
                    bumble_core::ButtonAction::Call => {
                        if let Some(e) = &elevator {
                            self.in_elevator = Some(e.clone());
                        }
                    }
                    bumble_core::ButtonAction::Ride => {
                        let arrived = out.details.get("arrived_floor").and_then(|v| v.as_i64());
                        self.in_elevator = None;
                        if let Some(f) = arrived {
                            let f = f as i32;
                            if f != self.floor {
                                match self.change_floor(f, elevator.as_deref()) {
                                    Ok(d) => {
                                        self.floor = f;
                                        // the last floor's costmap: wait for this floor's
                                        self.costmap = None;
                                        for (k, v) in d {
                                            out.details.insert(k, v);
                                        }
                                    }
                                    Err(o) => return o,
                                }
                            }
                        }
                    }
                }
                out
            }
            PrimitiveCall::Pick { .. } => {
                let out = self.manipulate(call);
                if out.success {
                    self.holding = true;
                }
                self.motion_end = Some(Time::now());
                out
            }
            _ => {
                let out = self.manipulate(call);
                self.motion_end = Some(Time::now());
                out
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};

    fn forward() -> Twist {
        Twist {
            linear: Point {
                x: 0.2,
                y: 0.0,
                z: 0.0,
            },
            angular: Point::default(),
        }
    }

    /// A sender that records every twist and fails the `fail_at`-th one (0-based).
    fn recorder(
        log: &mut Vec<Twist>,
        fail_at: Option<usize>,
    ) -> impl FnMut(&Twist) -> Result<(), String> + '_ {
        move |t: &Twist| {
            let n = log.len();
            log.push(*t);
            if fail_at == Some(n) {
                Err("DDS write failed".into())
            } else {
                Ok(())
            }
        }
    }

    #[test]
    fn a_timed_twist_moves_then_stops() {
        let mut log = Vec::new();
        let o = timed_twist(
            &mut recorder(&mut log, None),
            &forward(),
            0.04,
            Duration::from_millis(200),
            None,
            "/cmd_vel",
        );
        assert!(o.success, "{o:?}");
        assert_eq!(o.details.get("moved_m"), Some(&serde_json::json!(0.04)));
        assert!(log.len() >= 3, "{} twists", log.len());
        assert_eq!(log.last(), Some(&Twist::default()), "ends with the stop");
        assert!(log[..log.len() - 1].iter().all(|t| *t == forward()));
    }

    #[test]
    fn a_failed_motion_publish_is_an_error_and_still_stops() {
        let mut log = Vec::new();
        let o = timed_twist(
            &mut recorder(&mut log, Some(1)),
            &forward(),
            0.1,
            Duration::from_millis(500),
            None,
            "/cmd_vel",
        );
        assert!(!o.success && o.is_infrastructure(), "ends the trial: {o:?}");
        let r = o.reason.clone().unwrap_or_default();
        assert!(
            r.contains("/cmd_vel") && r.contains("DDS write failed"),
            "{r}"
        );
        assert!(r.contains("the stop command was sent"), "{r}");
        assert!(
            !o.details.contains_key("moved_m"),
            "no distance claimed: {o:?}"
        );
        assert_eq!(log.len(), 3, "twist, failed twist, stop");
        assert_eq!(log.last(), Some(&Twist::default()));
    }

    #[test]
    fn a_failed_stop_is_an_error() {
        let mut log = Vec::new();
        // 0.1 s at 50 ms: two or three twists, then the stop, which fails
        let mut fails_on_stop = |t: &Twist| {
            log.push(*t);
            if *t == Twist::default() {
                Err("DDS write failed".to_string())
            } else {
                Ok(())
            }
        };
        let o = timed_twist(
            &mut fails_on_stop,
            &forward(),
            0.02,
            Duration::from_millis(100),
            None,
            "/cmd_vel",
        );
        assert!(!o.success && o.is_infrastructure(), "{o:?}");
        let r = o.reason.clone().unwrap_or_default();
        assert!(
            r.contains("stop command") && r.contains("may still be moving"),
            "{r}"
        );
        assert!(!o.details.contains_key("moved_m"), "{o:?}");
        assert_eq!(log.last(), Some(&Twist::default()));
    }

    #[test]
    fn a_cancelled_motion_stops_and_claims_no_distance() {
        let mut log = Vec::new();
        let flag = Arc::new(AtomicBool::new(false));
        let f = flag.clone();
        let cancel: CancelFlag = Arc::new(move || f.load(Ordering::Relaxed));
        let mut sends = 0;
        let mut send = |t: &Twist| {
            log.push(*t);
            sends += 1;
            if sends == 2 {
                // Ctrl-C while the second twist is out
                flag.store(true, Ordering::Relaxed);
            }
            Ok(())
        };
        let o = timed_twist(
            &mut send,
            &forward(),
            1.0,
            Duration::from_secs(5),
            Some(&cancel),
            "/cmd_vel",
        );
        assert!(!o.success, "{o:?}");
        assert!(
            !o.is_infrastructure(),
            "a cancel is the operator's, not a link failure"
        );
        assert_eq!(
            o.details.get("ros_error"),
            Some(&serde_json::json!("cancelled"))
        );
        assert!(
            !o.details.contains_key("moved_m"),
            "no distance claimed: {o:?}"
        );
        let commanded = o.details["commanded_s"].as_f64().expect("commanded_s");
        assert!(commanded < 1.0, "stopped at once: {commanded} s of 5 s");
        assert_eq!(log.len(), 3, "two twists, then the stop");
        assert_eq!(log.last(), Some(&Twist::default()));
    }
}
