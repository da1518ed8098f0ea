//! The `ros2:` section of `bumble.yaml`: how the ROS 2 backend maps bumble's primitives, camera,
//! pose and floors onto a robot's topics, frames, actions and services. Every default follows
//! REP-105 (`map`, `odom`, `base_link`), Nav2 (`/navigate_to_pose`, `/map_server/load_map`, the
//! behaviour servers) and the usual RGB-D driver names (`/camera/color/image_raw`, …), so a stock
//! Nav2 robot needs no section at all.

use crate::registry::PrimitiveKind;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The ROS 2 distribution the robot runs: message definitions differ between them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Distro {
    /// Jazzy Jalisco (LTS, 2024): `NavigateToPose` results carry `error_code` + `error_msg`.
    #[default]
    Jazzy,
    /// Humble Hawksbill (LTS, 2022): `NavigateToPose` has an empty result and the behaviour
    /// actions carry no `error_msg`.
    Humble,
}

/// The RMW implementation of the robot (`RMW_IMPLEMENTATION`): it decides where the request id
/// of a service or action request travels on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub enum Rmw {
    /// eProsima Fast DDS, Jazzy's and Humble's default (RTPS related-sample-identity).
    #[serde(rename = "rmw_fastrtps_cpp")]
    FastRtps,
    /// Eclipse Cyclone DDS (16 request-id bytes before the payload).
    #[serde(rename = "rmw_cyclonedds_cpp")]
    CycloneDds,
    /// RTI Connext DDS (basic request/reply mapping).
    #[serde(rename = "rmw_connextdds")]
    Connext,
}

impl Rmw {
    /// The `RMW_IMPLEMENTATION` value.
    pub fn as_str(self) -> &'static str {
        match self {
            Rmw::FastRtps => "rmw_fastrtps_cpp",
            Rmw::CycloneDds => "rmw_cyclonedds_cpp",
            Rmw::Connext => "rmw_connextdds",
        }
    }

    /// Parses an `RMW_IMPLEMENTATION` value.
    pub fn parse(s: &str) -> Option<Rmw> {
        match s.trim() {
            "rmw_fastrtps_cpp" | "rmw_fastrtps_dynamic_cpp" => Some(Rmw::FastRtps),
            "rmw_cyclonedds_cpp" => Some(Rmw::CycloneDds),
            "rmw_connextdds" => Some(Rmw::Connext),
            _ => None,
        }
    }
}

/// Reliability of a subscription.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Reliability {
    /// Matches best-effort and reliable publishers (camera drivers often publish best-effort).
    BestEffort,
    /// Matches only reliable publishers.
    Reliable,
}

/// How `move_base_relative` moves the base.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum MoveBaseMode {
    /// Nav2 behaviour actions: `/spin` to the direction, then `/drive_on_heading` (or `/backup`
    /// straight back), collision-checked by Nav2.
    #[default]
    Nav2Behaviors,
    /// A timed `geometry_msgs/Twist` on `/cmd_vel` (no collision checking).
    CmdVel,
}

/// How `navigate_near` reaches an object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum NavigateNearMode {
    /// bumble picks the nearest free pose next to the object on the floor's map and sends it
    /// to Nav2 `NavigateToPose`.
    #[default]
    Nav2,
    /// The robot picks the pose: `bumble_interfaces/action/NavigateNear` with the target.
    Action,
}

/// Where `navigate_near` (in `nav2` mode) learns the obstacles its floor map lacks — furniture,
/// objects on the floor, a closed door — so the approach pose is not inside one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ObstacleSource {
    /// The costmap on `topics.costmap` when the robot publishes one, else the depth frame.
    #[default]
    Auto,
    /// Only the costmap (`nav_msgs/OccupancyGrid`; lethal cells, 100, are obstacles); without
    /// one `navigate_near` fails and says so.
    Costmap,
    /// A local grid from the depth frame the target was seen in.
    Depth,
    /// The floor map alone (a robot whose map already holds its furniture).
    None,
}

/// The kind of ROS endpoint a primitive is bound to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum EndpointKind {
    /// An action (goal, feedback, result).
    Action,
    /// A service (request, response).
    Service,
    /// A topic (publish one message; success as soon as it is sent).
    Topic,
}

/// The binding of one primitive to a ROS action, service or topic.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Binding {
    /// Action, service or topic.
    pub kind: EndpointKind,
    /// Its ROS name (`/bumble/pick`).
    pub name: String,
    /// Its type (`bumble_interfaces/action/Pick`, `std_msgs/msg/String`, `std_srvs/srv/SetBool`).
    #[serde(rename = "type")]
    pub type_name: String,
    /// Goal / request / message fields as templates over the call's arguments (`{{ value }}`),
    /// for the generic types; the bumble_interfaces actions fill their goals themselves.
    #[serde(default)]
    pub fields: BTreeMap<String, String>,
}

/// The ROS types a generic binding may name (the `bumble_interfaces` actions are typed).
pub const GENERIC_TYPES: &[&str] = &[
    "std_msgs/msg/String",
    "std_msgs/msg/Bool",
    "std_msgs/msg/Empty",
    "std_srvs/srv/Trigger",
    "std_srvs/srv/SetBool",
    "std_srvs/srv/Empty",
];

/// The `bumble_interfaces` action that carries a primitive by default (at
/// `/bumble/<primitive>`), or None for one no binding carries: navigation and base motion go
/// through Nav2 (`ros2.actions`), `done` ends the trial. A new primitive gets its arm here.
pub fn interface_action(kind: PrimitiveKind) -> Option<&'static str> {
    match kind {
        PrimitiveKind::Pick => Some("bumble_interfaces/action/Pick"),
        PrimitiveKind::Push => Some("bumble_interfaces/action/Push"),
        PrimitiveKind::OpenDoor => Some("bumble_interfaces/action/OpenDoor"),
        PrimitiveKind::PressButton => Some("bumble_interfaces/action/PressButton"),
        PrimitiveKind::SetState => Some("bumble_interfaces/action/SetState"),
        PrimitiveKind::NavigateToPose
        | PrimitiveKind::NavigateNear
        | PrimitiveKind::MoveBaseRelative
        | PrimitiveKind::Done => None,
    }
}

/// The primitives a `bindings:` entry may name (those with a `bumble_interfaces` action), in
/// the registry's order.
pub fn bindable_primitives() -> impl Iterator<Item = PrimitiveKind> {
    PrimitiveKind::ALL
        .into_iter()
        .filter(|k| interface_action(*k).is_some())
}

/// Frames (REP-105).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Frames {
    /// The global frame goals are given in.
    pub map: String,
    /// The odometry frame.
    pub odom: String,
    /// The robot base.
    pub base: String,
    /// The colour camera's optical frame (overrides camera_info's `frame_id` when set).
    pub camera: Option<String>,
}

impl Default for Frames {
    fn default() -> Self {
        Frames {
            map: "map".into(),
            odom: "odom".into(),
            base: "base_link".into(),
            camera: None,
        }
    }
}

/// Topic names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Topics {
    /// Colour image (`sensor_msgs/Image`: rgb8, bgr8, rgba8 or bgra8).
    pub color: String,
    /// Depth aligned to the colour image (`sensor_msgs/Image`: 16UC1 in mm or 32FC1 in m).
    pub depth: String,
    /// Colour camera intrinsics (`sensor_msgs/CameraInfo`).
    pub camera_info: String,
    /// Transforms (`tf2_msgs/TFMessage`).
    pub tf: String,
    /// Static transforms (transient-local).
    pub tf_static: String,
    /// AMCL's pose estimate, used when TF has no map → base chain.
    pub amcl_pose: String,
    /// Where a new floor's start pose is announced (Nav2 / AMCL `initialpose`).
    pub initial_pose: String,
    /// The map server's map (`nav_msgs/OccupancyGrid`, transient-local): a new map here after
    /// a `LoadMap` request confirms the floor change as the reply does.
    pub map: String,
    /// Velocity commands for `move_base: cmd_vel`.
    pub cmd_vel: String,
    /// The simulator's task verdict (`std_msgs/String`, JSON), latched.
    pub task_outcome: String,
    /// Nav2's global costmap (`nav_msgs/OccupancyGrid`, transient-local), the obstacles
    /// `navigate_near` keeps clear of (`obstacles:`).
    pub costmap: String,
}

impl Default for Topics {
    fn default() -> Self {
        Topics {
            color: "/camera/color/image_raw".into(),
            depth: "/camera/aligned_depth_to_color/image_raw".into(),
            camera_info: "/camera/color/camera_info".into(),
            tf: "/tf".into(),
            tf_static: "/tf_static".into(),
            amcl_pose: "/amcl_pose".into(),
            initial_pose: "/initialpose".into(),
            map: "/map".into(),
            cmd_vel: "/cmd_vel".into(),
            task_outcome: "/bumble/task_outcome".into(),
            costmap: "/global_costmap/costmap".into(),
        }
    }
}

/// Nav2 action names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Actions {
    /// `nav2_msgs/action/NavigateToPose`.
    pub navigate_to_pose: String,
    /// `nav2_msgs/action/DriveOnHeading`.
    pub drive_on_heading: String,
    /// `nav2_msgs/action/BackUp`.
    pub backup: String,
    /// `nav2_msgs/action/Spin`.
    pub spin: String,
    /// `bumble_interfaces/action/NavigateNear` (for `navigate_near: action`).
    pub navigate_near: String,
}

impl Default for Actions {
    fn default() -> Self {
        Actions {
            navigate_to_pose: "/navigate_to_pose".into(),
            drive_on_heading: "/drive_on_heading".into(),
            backup: "/backup".into(),
            spin: "/spin".into(),
            navigate_near: "/bumble/navigate_near".into(),
        }
    }
}

/// Service names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Services {
    /// `nav2_msgs/srv/LoadMap` of the map server.
    pub load_map: String,
}

impl Default for Services {
    fn default() -> Self {
        Services {
            load_map: "/map_server/load_map".into(),
        }
    }
}

/// QoS of the sensor subscriptions (services and actions are always reliable).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Qos {
    /// Camera and depth reliability.
    pub sensors: Reliability,
    /// Keep-last depth of the camera subscriptions.
    pub sensor_depth: u32,
}

impl Default for Qos {
    fn default() -> Self {
        Qos {
            sensors: Reliability::BestEffort,
            sensor_depth: 5,
        }
    }
}

/// Timeouts and tolerances.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Timeouts {
    /// How long to wait for a publisher, action server or service to be discovered.
    pub discovery_secs: f64,
    /// How long one navigation may take.
    pub navigation_secs: f64,
    /// How long a manipulation or behaviour action may take.
    pub action_secs: f64,
    /// How long a service call may take.
    pub service_secs: f64,
    /// A camera frame older than this is an error, never a silently stale image.
    pub frame_max_age_secs: f64,
    /// Colour and depth are paired when their stamps differ by at most this.
    pub stamp_slop_secs: f64,
}

impl Default for Timeouts {
    fn default() -> Self {
        Timeouts {
            discovery_secs: 10.0,
            navigation_secs: 300.0,
            action_secs: 120.0,
            service_secs: 10.0,
            frame_max_age_secs: 2.0,
            stamp_slop_secs: 0.05,
        }
    }
}

/// One floor's map for the map server.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FloorMap {
    /// The `map_url` sent to `LoadMap` (a map YAML path on the robot).
    pub map_url: String,
}

/// The `ros2:` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Ros2Settings {
    /// Message definitions: `jazzy` (default) or `humble`.
    pub distro: Distro,
    /// DDS domain; unset: `ROS_DOMAIN_ID`, else 0.
    pub domain_id: Option<u16>,
    /// Service wire mapping; unset: `RMW_IMPLEMENTATION`, else `rmw_fastrtps_cpp`.
    pub rmw: Option<Rmw>,
    /// Name of bumble's node.
    pub node_name: String,
    /// Namespace of bumble's node (relative topic names resolve in it).
    pub namespace: String,
    /// Frames.
    pub frames: Frames,
    /// Topics.
    pub topics: Topics,
    /// Nav2 actions.
    pub actions: Actions,
    /// Services.
    pub services: Services,
    /// Sensor QoS.
    pub qos: Qos,
    /// Timeouts.
    pub timeouts: Timeouts,
    /// How far the transforms bumble needs may lag an image, seconds: the camera's pose on the
    /// robot is looked up at each image's stamp (a moving head, an arm camera), waiting at most
    /// this long for a transform at that stamp, and a transform this much older than the image
    /// (the camera's, or `map → base_link`) is an error, never a guess.
    pub tf_timeout_secs: f64,
    /// How `move_base_relative` moves.
    pub move_base: MoveBaseMode,
    /// Speed of `move_base_relative` motions, m/s.
    pub move_speed_mps: f64,
    /// How `navigate_near` picks its goal.
    pub navigate_near: NavigateNearMode,
    /// Where `navigate_near: nav2` learns the obstacles the floor map lacks.
    pub obstacles: ObstacleSource,
    /// Per floor number, the map sent to `LoadMap` after an elevator ride (default: the
    /// building's map YAML path as the bundle names it).
    pub floors: BTreeMap<i32, FloorMap>,
    /// Primitive → ROS endpoint. Unlisted manipulation primitives use their
    /// `bumble_interfaces` action at `/bumble/<primitive>`.
    pub bindings: BTreeMap<String, Binding>,
}

impl Default for Ros2Settings {
    fn default() -> Self {
        Ros2Settings {
            distro: Distro::Jazzy,
            domain_id: None,
            rmw: None,
            node_name: "bumble".into(),
            namespace: "/".into(),
            frames: Frames::default(),
            topics: Topics::default(),
            actions: Actions::default(),
            services: Services::default(),
            qos: Qos::default(),
            timeouts: Timeouts::default(),
            tf_timeout_secs: 0.5,
            move_base: MoveBaseMode::default(),
            move_speed_mps: 0.2,
            navigate_near: NavigateNearMode::default(),
            obstacles: ObstacleSource::default(),
            floors: BTreeMap::new(),
            bindings: BTreeMap::new(),
        }
    }
}

impl Ros2Settings {
    /// The binding of a manipulation primitive: the configured one, else its
    /// `bumble_interfaces` action at `/bumble/<primitive>`. None for primitives that are not
    /// bound to an endpoint (navigation, motion, `done`).
    pub fn binding(&self, primitive: PrimitiveKind) -> Option<Binding> {
        let action = interface_action(primitive)?;
        if let Some(b) = self.bindings.get(primitive.name()) {
            return Some(b.clone());
        }
        Some(Binding {
            kind: EndpointKind::Action,
            name: format!("/bumble/{}", primitive.name()),
            type_name: action.to_string(),
            fields: BTreeMap::new(),
        })
    }
}

/// Checks a ROS name (topic, service, action): `/`-separated tokens of letters, digits and `_`,
/// no token starting with a digit, no `//`, no trailing `/`. Returns what is wrong.
pub fn check_ros_name(name: &str) -> Result<(), String> {
    if name.is_empty() {
        return Err("is empty".into());
    }
    if name.len() > 1 && name.ends_with('/') {
        return Err("ends with `/`".into());
    }
    let body = name.strip_prefix('/').unwrap_or(name);
    let body = body.strip_prefix("~/").unwrap_or(body);
    for token in body.split('/') {
        if token.is_empty() {
            return Err("has an empty token (`//`)".into());
        }
        if token.starts_with(|c: char| c.is_ascii_digit()) {
            return Err(format!("token `{token}` starts with a digit"));
        }
        if let Some(c) = token
            .chars()
            .find(|c| !(c.is_ascii_alphanumeric() || *c == '_'))
        {
            return Err(format!("has the character `{c}`"));
        }
    }
    Ok(())
}

/// A problem in the `ros2:` section: the YAML key it concerns, what is wrong, how to fix it.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// The key the problem is found at (its last occurrence is pointed at).
    pub key: &'static str,
    /// What is wrong.
    pub message: String,
    /// How to fix it.
    pub hint: String,
    /// The keys enclosing `key` (`["bindings", "pick"]`), outermost first; empty when `key`
    /// is unique in the section.
    pub within: Vec<String>,
}

/// Checks the `ros2:` section beyond its types: ROS names, timeouts, speeds, bindings.
pub fn lint(s: &Ros2Settings) -> Vec<Problem> {
    let mut out = Vec::new();
    let name = |key: &'static str, what: &str, value: &str, out: &mut Vec<Problem>| {
        if let Err(e) = check_ros_name(value) {
            out.push(Problem {
                key,
                message: format!("ros2 {what} `{value}` is not a valid ROS name: it {e}"),
                hint: "ROS names are `/`-separated tokens of letters, digits and `_`, e.g. /camera/color/image_raw".into(),
within: Vec::new(),
            });
        }
    };
    let t = &s.topics;
    for (key, v) in [
        ("color", &t.color),
        ("depth", &t.depth),
        ("camera_info", &t.camera_info),
        ("tf", &t.tf),
        ("tf_static", &t.tf_static),
        ("amcl_pose", &t.amcl_pose),
        ("initial_pose", &t.initial_pose),
        ("map", &t.map),
        ("cmd_vel", &t.cmd_vel),
        ("task_outcome", &t.task_outcome),
        ("costmap", &t.costmap),
    ] {
        name(key, "topic", v, &mut out);
    }
    let a = &s.actions;
    for (key, v) in [
        ("navigate_to_pose", &a.navigate_to_pose),
        ("drive_on_heading", &a.drive_on_heading),
        ("backup", &a.backup),
        ("spin", &a.spin),
        ("navigate_near", &a.navigate_near),
    ] {
        name(key, "action", v, &mut out);
    }
    name("load_map", "service", &s.services.load_map, &mut out);
    if check_ros_name(&s.node_name).is_err() || s.node_name.contains('/') {
        out.push(Problem {
            key: "node_name",
            message: format!("ros2 node_name `{}` is not a valid node name", s.node_name),
            hint: "one token of letters, digits and `_`, e.g. bumble".into(),
            within: Vec::new(),
        });
    }
    if !s.namespace.starts_with('/')
        || (s.namespace != "/" && check_ros_name(&s.namespace).is_err())
    {
        out.push(Problem {
            key: "namespace",
            message: format!(
                "ros2 namespace `{}` is not an absolute ROS namespace",
                s.namespace
            ),
            hint: "e.g. namespace: / or namespace: /robot1".into(),
            within: Vec::new(),
        });
    }
    for (key, v) in [
        ("map", &s.frames.map),
        ("odom", &s.frames.odom),
        ("base", &s.frames.base),
    ] {
        if v.trim().is_empty() || v.starts_with('/') {
            out.push(Problem {
                key,
                message: format!(
                    "ros2 frame `{v}` must be a non-empty frame id without a leading `/`"
                ),
                hint: "REP-105 names: map, odom, base_link".into(),
                within: Vec::new(),
            });
        }
    }
    let to = &s.timeouts;
    for (key, v) in [
        ("discovery_secs", to.discovery_secs),
        ("navigation_secs", to.navigation_secs),
        ("action_secs", to.action_secs),
        ("service_secs", to.service_secs),
        ("frame_max_age_secs", to.frame_max_age_secs),
        ("stamp_slop_secs", to.stamp_slop_secs),
    ] {
        if !(v.is_finite() && v > 0.0) {
            out.push(Problem {
                key,
                message: format!(
                    "ros2 timeouts.{key} must be a positive number of seconds, got {v}"
                ),
                hint: "e.g. discovery_secs: 10".into(),
                within: Vec::new(),
            });
        }
    }
    if !(s.tf_timeout_secs.is_finite() && s.tf_timeout_secs > 0.0) {
        out.push(Problem {
            key: "tf_timeout_secs",
            message: format!(
                "ros2 tf_timeout_secs must be a positive number of seconds, got {}",
                s.tf_timeout_secs
            ),
            hint: "how far a transform may lag an image; e.g. tf_timeout_secs: 0.5".into(),
            within: Vec::new(),
        });
    }
    if !(s.move_speed_mps.is_finite() && s.move_speed_mps > 0.0 && s.move_speed_mps <= 2.0) {
        out.push(Problem {
            key: "move_speed_mps",
            message: format!(
                "ros2 move_speed_mps must be in (0, 2] m/s, got {}",
                s.move_speed_mps
            ),
            hint: "e.g. move_speed_mps: 0.2".into(),
            within: Vec::new(),
        });
    }
    if s.qos.sensor_depth == 0 {
        out.push(Problem {
            key: "sensor_depth",
            message: "ros2 qos.sensor_depth must be at least 1".into(),
            hint: "e.g. sensor_depth: 5".into(),
            within: Vec::new(),
        });
    }
    for (floor, f) in &s.floors {
        if f.map_url.trim().is_empty() {
            out.push(Problem {
                key: "map_url",
                message: format!("ros2 floors.{floor}.map_url is empty"),
                hint: "the map YAML path on the robot, e.g. /maps/floor2.yaml".into(),
                within: Vec::new(),
            });
        }
    }
    for (prim, b) in &s.bindings {
        let first = out.len();
        check_binding(prim, b, &mut out);
        for p in &mut out[first..] {
            p.within = vec!["bindings".into(), prim.clone()];
        }
    }
    out
}

/// The problems of one `bindings:` entry (keys relative to the entry).
fn check_binding(prim: &str, b: &Binding, out: &mut Vec<Problem>) {
    let problem = |key: &'static str, message: String, hint: String| Problem {
        key,
        message,
        hint,
        within: Vec::new(),
    };
    let kind = PrimitiveKind::from_name(prim).filter(|k| interface_action(*k).is_some());
    if kind.is_none() {
        let known: Vec<&str> = bindable_primitives().map(PrimitiveKind::name).collect();
        out.push(problem(
            "kind",
            format!("ros2 bindings: `{prim}` is not a primitive that can be bound"),
            crate::diag::known_hint(prim, "bindable primitives", &known),
        ));
    }
    let what = match b.kind {
        EndpointKind::Action => "action",
        EndpointKind::Service => "service",
        EndpointKind::Topic => "topic",
    };
    if let Err(e) = check_ros_name(&b.name) {
        out.push(problem(
            "name",
            format!("ros2 {what} `{}` is not a valid ROS name: it {e}", b.name),
            "ROS names are `/`-separated tokens of letters, digits and `_`, e.g. /camera/color/image_raw".into(),
        ));
    }
    let interface = bindable_primitives().any(|k| interface_action(k) == Some(&b.type_name));
    let generic = GENERIC_TYPES.contains(&b.type_name.as_str());
    if !(interface || generic) {
        out.push(problem(
            "type",
            format!(
                "ros2 bindings.{prim}: type `{}` is not supported",
                b.type_name
            ),
            format!(
                "supported: the bumble_interfaces actions ({}) and {}",
                bindable_primitives()
                    .filter_map(interface_action)
                    .collect::<Vec<_>>()
                    .join(", "),
                GENERIC_TYPES.join(", ")
            ),
        ));
        return;
    }
    // a bumble_interfaces action carries only its own primitive (its goal is that primitive's)
    if let Some(k) = kind
        && interface
        && interface_action(k) != Some(b.type_name.as_str())
    {
        out.push(problem(
            "type",
            format!(
                "ros2 bindings.{prim}: `{}` carries another primitive's goal",
                b.type_name
            ),
            format!(
                "bind `{prim}` to `{}` or to a generic type ({})",
                interface_action(k).unwrap_or_default(),
                GENERIC_TYPES.join(", ")
            ),
        ));
    }
    let kind_ok = match b.kind {
        EndpointKind::Action => b.type_name.contains("/action/"),
        EndpointKind::Service => b.type_name.contains("/srv/"),
        EndpointKind::Topic => b.type_name.contains("/msg/"),
    };
    if !kind_ok {
        out.push(problem(
            "type",
            format!(
                "ros2 bindings.{prim}: a {what} cannot have type `{}`",
                b.type_name
            ),
            "actions have `pkg/action/T`, services `pkg/srv/T`, topics `pkg/msg/T`".into(),
        ));
    }
    let allowed = generic_fields(&b.type_name);
    for (field, template) in &b.fields {
        if interface {
            out.push(problem(
                "fields",
                format!(
                    "ros2 bindings.{prim}: `{}` fills its goal itself; field `{field}` is not used",
                    b.type_name
                ),
                "remove `fields:` for bumble_interfaces actions".into(),
            ));
            break;
        }
        if !allowed.contains(&field.as_str()) {
            out.push(problem(
                "fields",
                format!(
                    "ros2 bindings.{prim}: `{}` has no field `{field}`",
                    b.type_name
                ),
                if allowed.is_empty() {
                    "this type has no fields".into()
                } else {
                    format!("fields: {}", allowed.join(", "))
                },
            ));
        }
        if let Err(e) = minijinja::Environment::new().template_from_str(template) {
            out.push(problem(
                "fields",
                format!("ros2 bindings.{prim}.fields.{field}: template does not parse: {e}"),
                "templates use the call's arguments, e.g. \"{{ value }}\"".into(),
            ));
        }
    }
}

/// The fields of a generic binding type's message or request.
pub fn generic_fields(type_name: &str) -> &'static [&'static str] {
    match type_name {
        "std_msgs/msg/String" => &["data"],
        "std_msgs/msg/Bool" | "std_srvs/srv/SetBool" => &["data"],
        _ => &[],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ros_names() {
        assert!(check_ros_name("/camera/color/image_raw").is_ok());
        assert!(check_ros_name("navigate_to_pose").is_ok());
        assert!(check_ros_name("/a//b").is_err());
        assert!(check_ros_name("/a/1b").is_err());
        assert!(check_ros_name("/a b").is_err());
        assert!(check_ros_name("").is_err());
    }

    #[test]
    fn default_bindings_are_the_interface_actions() {
        let s = Ros2Settings::default();
        let b = s.binding(PrimitiveKind::Pick).expect("pick is bound");
        assert_eq!(b.name, "/bumble/pick");
        assert_eq!(b.type_name, "bumble_interfaces/action/Pick");
        for k in [
            PrimitiveKind::NavigateToPose,
            PrimitiveKind::NavigateNear,
            PrimitiveKind::MoveBaseRelative,
            PrimitiveKind::Done,
        ] {
            assert!(s.binding(k).is_none(), "{k:?}");
        }
        let bindable: Vec<&str> = bindable_primitives().map(PrimitiveKind::name).collect();
        assert_eq!(
            bindable,
            ["pick", "push", "open_door", "press_button", "set_state"]
        );
    }

    #[test]
    fn lint_finds_bad_settings() {
        let mut s = Ros2Settings::default();
        assert!(lint(&s).is_empty(), "{:?}", lint(&s));
        s.topics.color = "/camera/color image".into();
        s.timeouts.discovery_secs = 0.0;
        s.bindings.insert(
            "set_state".into(),
            Binding {
                kind: EndpointKind::Topic,
                name: "/lights".into(),
                type_name: "std_msgs/msg/Float64".into(),
                fields: BTreeMap::new(),
            },
        );
        let p = lint(&s);
        let keys: Vec<&str> = p.iter().map(|p| p.key).collect();
        assert_eq!(keys, ["color", "discovery_secs", "type"], "{p:?}");
        assert!(p[2].message.contains("std_msgs/msg/Float64"));
        assert_eq!(p[2].within, ["bindings", "set_state"]);
    }

    #[test]
    fn a_binding_names_a_bindable_primitive_and_its_own_action() {
        let action = |t: &str| Binding {
            kind: EndpointKind::Action,
            name: "/arm/grasp".into(),
            type_name: t.into(),
            fields: BTreeMap::new(),
        };
        let mut s = Ros2Settings::default();
        s.bindings
            .insert("pik".into(), action("bumble_interfaces/action/Pick"));
        s.bindings.insert(
            "navigate_to_pose".into(),
            action("bumble_interfaces/action/Pick"),
        );
        s.bindings
            .insert("push".into(), action("bumble_interfaces/action/Pick"));
        let p = lint(&s);
        let got: Vec<(&str, &str)> = p.iter().map(|p| (p.within[1].as_str(), p.key)).collect();
        assert_eq!(
            got,
            [
                ("navigate_to_pose", "kind"),
                ("pik", "kind"),
                ("push", "type")
            ],
            "{p:?}"
        );
        assert!(
            p[1].hint.starts_with("did you mean `pick`?"),
            "{}",
            p[1].hint
        );
        assert!(
            p[1].hint
                .contains("pick, push, open_door, press_button, set_state")
        );
        assert!(
            p[2].hint.contains("bumble_interfaces/action/Push"),
            "{}",
            p[2].hint
        );
    }
}
