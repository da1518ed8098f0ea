//! ROS 2 message, service and action types as serde structs, fields in the order of their ROS
//! definitions (CDR is positional: a field out of order corrupts everything after it). The
//! definitions are those of ROS 2 **Jazzy**; where Humble differs the type says so and
//! [`crate::Distro`]-dependent code picks the right one.
//!
//! Type names on the wire are `pkg::msg::dds_::Name_` (ros2-client adds the `dds_` part and
//! the trailing underscore from the [`MessageTypeName`]s below).

use ros2_client::{ActionTypeName, Message, MessageTypeName, ServiceTypeName};
use serde::{Deserialize, Serialize};
use serde_big_array::BigArray;

macro_rules! message {
    ($($t:ty),* $(,)?) => { $(impl Message for $t {})* };
}

// ───────────────────────── builtin_interfaces / std_msgs ─────────────────────────

/// `builtin_interfaces/Time`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Time {
    /// Seconds since the epoch.
    pub sec: i32,
    /// Nanoseconds within the second, `[0, 1e9)`.
    pub nanosec: u32,
}

impl Time {
    /// From seconds as a float.
    pub fn from_secs_f64(t: f64) -> Time {
        let sec = t.floor();
        let nanosec = ((t - sec) * 1e9).round().clamp(0.0, 999_999_999.0) as u32;
        Time {
            sec: sec as i32,
            nanosec,
        }
    }

    /// As seconds.
    pub fn as_secs_f64(&self) -> f64 {
        f64::from(self.sec) + f64::from(self.nanosec) * 1e-9
    }

    /// As nanoseconds.
    pub fn as_nanos(&self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }

    /// From nanoseconds since the epoch.
    pub fn from_nanos(n: i64) -> Time {
        Time {
            sec: n.div_euclid(1_000_000_000) as i32,
            nanosec: n.rem_euclid(1_000_000_000) as u32,
        }
    }

    /// The system clock now.
    pub fn now() -> Time {
        let d = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default();
        Time {
            sec: d.as_secs() as i32,
            nanosec: d.subsec_nanos(),
        }
    }
}

/// `builtin_interfaces/Duration`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Duration {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds.
    pub nanosec: u32,
}

impl Duration {
    /// From seconds as a float (non-negative).
    pub fn from_secs_f64(t: f64) -> Duration {
        let t = Time::from_secs_f64(t.max(0.0));
        Duration {
            sec: t.sec,
            nanosec: t.nanosec,
        }
    }

    /// As seconds.
    pub fn as_secs_f64(&self) -> f64 {
        f64::from(self.sec) + f64::from(self.nanosec) * 1e-9
    }
}

/// `std_msgs/Header`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Acquisition time.
    pub stamp: Time,
    /// Coordinate frame.
    pub frame_id: String,
}

/// `std_msgs/String`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StringMsg {
    /// The text.
    pub data: String,
}

/// `std_msgs/Bool`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BoolMsg {
    /// The value.
    pub data: bool,
}

/// `std_msgs/Empty` (and the empty request of `std_srvs/Empty` / `std_srvs/Trigger`). CDR
/// writes one padding byte for an empty struct, as rosidl does.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Empty {
    /// rosidl's placeholder byte.
    pub structure_needs_at_least_one_member: u8,
}

/// `std_srvs/Trigger` response (request: [`Empty`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TriggerResponse {
    /// Whether it worked.
    pub success: bool,
    /// Why not, or a note.
    pub message: String,
}

/// `std_srvs/SetBool` request (response: [`TriggerResponse`], same layout).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SetBoolRequest {
    /// The value.
    pub data: bool,
}

// ───────────────────────────── geometry_msgs ─────────────────────────────

/// `geometry_msgs/Point`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/Vector3`.
pub type Vector3 = Point;

/// `geometry_msgs/Quaternion`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

impl Quaternion {
    /// A rotation about z.
    pub fn from_yaw(yaw_rad: f64) -> Quaternion {
        let (s, c) = (yaw_rad / 2.0).sin_cos();
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        }
    }

    /// The yaw (rotation about z) of this rotation.
    pub fn yaw(&self) -> f64 {
        let siny = 2.0 * (self.w * self.z + self.x * self.y);
        let cosy = 1.0 - 2.0 * (self.y * self.y + self.z * self.z);
        siny.atan2(cosy)
    }
}

/// `geometry_msgs/Pose`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

impl Pose {
    /// A planar pose.
    pub fn planar(p: bumble_geom::Pose2) -> Pose {
        Pose {
            position: Point {
                x: p.x_m,
                y: p.y_m,
                z: 0.0,
            },
            orientation: Quaternion::from_yaw(p.yaw_rad),
        }
    }

    /// Its planar part.
    pub fn to_pose2(&self) -> bumble_geom::Pose2 {
        bumble_geom::Pose2::new(self.position.x, self.position.y, self.orientation.yaw())
    }
}

/// `geometry_msgs/PoseStamped`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    /// Stamp and frame.
    pub header: Header,
    /// The pose.
    pub pose: Pose,
}

/// `geometry_msgs/PoseWithCovariance` (36 covariance values, row-major 6×6).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    /// The pose.
    pub pose: Pose,
    /// Row-major 6×6 covariance of x, y, z, rot x, rot y, rot z.
    #[serde(with = "BigArray")]
    pub covariance: [f64; 36],
}

impl Default for PoseWithCovariance {
    fn default() -> Self {
        PoseWithCovariance {
            pose: Pose::default(),
            covariance: [0.0; 36],
        }
    }
}

/// `geometry_msgs/PoseWithCovarianceStamped` (`/amcl_pose`, `/initialpose`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovarianceStamped {
    /// Stamp and frame.
    pub header: Header,
    /// Pose with covariance.
    pub pose: PoseWithCovariance,
}

/// `geometry_msgs/PointStamped`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PointStamped {
    /// Stamp and frame.
    pub header: Header,
    /// The point.
    pub point: Point,
}

/// `geometry_msgs/Transform`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    /// Translation.
    pub translation: Vector3,
    /// Rotation.
    pub rotation: Quaternion,
}

/// `geometry_msgs/TransformStamped`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    /// Stamp and parent frame.
    pub header: Header,
    /// Child frame.
    pub child_frame_id: String,
    /// Child in parent.
    pub transform: Transform,
}

/// `geometry_msgs/Twist`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    /// Linear velocity, m/s.
    pub linear: Vector3,
    /// Angular velocity, rad/s.
    pub angular: Vector3,
}

/// `tf2_msgs/TFMessage`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TfMessage {
    /// Transforms.
    pub transforms: Vec<TransformStamped>,
}

// ───────────────────────────── sensor_msgs ─────────────────────────────

/// `sensor_msgs/Image`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Image {
    /// Stamp and optical frame.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// `rgb8`, `bgr8`, `rgba8`, `bgra8`, `16UC1`, `32FC1`, …
    pub encoding: String,
    /// 1 when multi-byte values are big-endian.
    pub is_bigendian: u8,
    /// Bytes per row.
    pub step: u32,
    /// Pixels.
    #[serde(with = "serde_bytes_vec")]
    pub data: Vec<u8>,
}

/// `sensor_msgs/CompressedImage`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CompressedImage {
    /// Stamp and optical frame.
    pub header: Header,
    /// `png` or `jpeg` (image_transport also writes e.g. `rgb8; jpeg compressed bgr8`).
    pub format: String,
    /// The encoded image.
    #[serde(with = "serde_bytes_vec")]
    pub data: Vec<u8>,
}

/// `sensor_msgs/RegionOfInterest`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct RegionOfInterest {
    /// Left column.
    pub x_offset: u32,
    /// Top row.
    pub y_offset: u32,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Whether a rectified sub-window is meant.
    pub do_rectify: bool,
}

/// `sensor_msgs/CameraInfo`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CameraInfo {
    /// Stamp and optical frame.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// `plumb_bob`, …
    pub distortion_model: String,
    /// Distortion coefficients.
    pub d: Vec<f64>,
    /// Intrinsic matrix, row-major 3×3.
    pub k: [f64; 9],
    /// Rectification matrix.
    pub r: [f64; 9],
    /// Projection matrix, row-major 3×4.
    pub p: [f64; 12],
    /// Horizontal binning.
    pub binning_x: u32,
    /// Vertical binning.
    pub binning_y: u32,
    /// Region of interest.
    pub roi: RegionOfInterest,
}

// ───────────────────────────── nav_msgs ─────────────────────────────

/// `nav_msgs/MapMetaData`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MapMetaData {
    /// When the map was loaded.
    pub map_load_time: Time,
    /// Metres per cell.
    pub resolution: f32,
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// Pose of cell (0, 0).
    pub origin: Pose,
}

/// `nav_msgs/OccupancyGrid`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct OccupancyGridMsg {
    /// Stamp and frame.
    pub header: Header,
    /// Geometry.
    pub info: MapMetaData,
    /// Cells, row-major from (0, 0): -1 unknown, 0 free … 100 occupied.
    pub data: Vec<i8>,
}

// ───────────────────────────── nav2_msgs ─────────────────────────────

/// `nav2_msgs/srv/LoadMap` request.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LoadMapRequest {
    /// The map YAML path or URL.
    pub map_url: String,
}

/// `nav2_msgs/srv/LoadMap` response.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LoadMapResponse {
    /// The loaded map.
    pub map: OccupancyGridMsg,
    /// [`load_map_result`] code.
    pub result: u8,
}

/// `LoadMap` result codes.
pub mod load_map_result {
    /// Loaded.
    pub const SUCCESS: u8 = 0;
    /// No such map.
    pub const MAP_DOES_NOT_EXIST: u8 = 1;
    /// The image could not be read.
    pub const INVALID_MAP_DATA: u8 = 2;
    /// The YAML could not be read.
    pub const INVALID_MAP_METADATA: u8 = 3;
    /// Anything else.
    pub const UNDEFINED_FAILURE: u8 = 255;
}

/// `nav2_msgs/action/NavigateToPose` goal.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct NavigateToPoseGoal {
    /// Where to go.
    pub pose: PoseStamped,
    /// A behaviour tree file (empty: the navigator's default).
    pub behavior_tree: String,
}

/// `nav2_msgs/action/NavigateToPose` result in Jazzy (Humble: empty, see
/// [`EmptyResult`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct NavigateToPoseResult {
    /// 0 on success, else a Nav2 error code (see [`crate::nav2::failure_of`]).
    pub error_code: u16,
    /// What went wrong.
    pub error_msg: String,
}

/// An empty action result (Humble's `NavigateToPose`).
pub type EmptyResult = Empty;

/// `nav2_msgs/action/NavigateToPose` feedback.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct NavigateToPoseFeedback {
    /// Where the robot is.
    pub current_pose: PoseStamped,
    /// Time since the goal started.
    pub navigation_time: Duration,
    /// Estimated time left.
    pub estimated_time_remaining: Duration,
    /// Recoveries run so far.
    pub number_of_recoveries: i16,
    /// Path length left, m.
    pub distance_remaining: f32,
}

/// `nav2_msgs/action/DriveOnHeading` (and `BackUp`) goal. Jazzy has no
/// `disable_collision_checks` (Kilted adds it).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DriveOnHeadingGoal {
    /// Displacement in the base frame (x forward; BackUp: negative x), m.
    pub target: Point,
    /// Speed, m/s.
    pub speed: f32,
    /// Time limit.
    pub time_allowance: Duration,
}

/// `nav2_msgs/action/DriveOnHeading`, `BackUp` and `Spin` result in Jazzy (Humble: only
/// `total_elapsed_time` — see [`BehaviorResultHumble`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BehaviorResult {
    /// How long it took.
    pub total_elapsed_time: Duration,
    /// 0 on success; 701–707 behaviour error codes.
    pub error_code: u16,
    /// What went wrong.
    pub error_msg: String,
}

/// The behaviour result of Humble.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BehaviorResultHumble {
    /// How long it took.
    pub total_elapsed_time: Duration,
}

/// `nav2_msgs/action/DriveOnHeading` / `BackUp` feedback.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DriveOnHeadingFeedback {
    /// Metres so far.
    pub distance_traveled: f32,
}

/// `nav2_msgs/action/Spin` goal.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SpinGoal {
    /// Relative yaw to turn, rad.
    pub target_yaw: f32,
    /// Time limit.
    pub time_allowance: Duration,
}

/// `nav2_msgs/action/Spin` feedback.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SpinFeedback {
    /// Radians so far.
    pub angular_distance_traveled: f32,
}

// ───────────────────────────── bumble_interfaces ─────────────────────────────

/// `bumble_interfaces/msg/Target`: an object the robot acts on, as bumble perceived it.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TargetMsg {
    /// Stamp and frame of the colour image the object was segmented in.
    pub image_header: Header,
    /// The object's centroid in `map` (back-projected from depth).
    pub point: PointStamped,
    /// Whether `point` is valid (false when no mask pixel had valid depth).
    pub point_valid: bool,
    /// Horizontal distance from the base to the nearest valid point, m (NaN when unknown).
    pub distance_m: f64,
    /// The mask's bounding box in the image.
    pub bbox: RegionOfInterest,
    /// The mask: run lengths over the image's pixels in row-major order, alternating 0 and 1,
    /// starting with a run of 0s.
    pub mask_rle: Vec<u32>,
    /// Mask pixels with valid depth.
    pub valid_points: u32,
    /// Mask pixels with invalid depth.
    pub invalid_points: u32,
}

/// The common result of every bumble_interfaces action.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ManipulationResult {
    /// Whether the primitive achieved its effect.
    pub success: bool,
    /// Why not, as one of bumble's failure kinds (`out_of_reach`, `not_graspable`, …; empty on
    /// success).
    pub failure_kind: String,
    /// Why not, in words.
    pub message: String,
    /// Measurements worth journaling, as a JSON object (may be empty).
    pub details_json: String,
}

/// The common feedback of every bumble_interfaces action.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ManipulationFeedback {
    /// What the robot is doing (`approaching`, `grasping`).
    pub phase: String,
}

/// `bumble_interfaces/action/Pick` goal.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PickGoal {
    /// The object.
    pub target: TargetMsg,
}

/// `bumble_interfaces/action/Push` goal.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PushGoal {
    /// The object.
    pub target: TargetMsg,
    /// Direction name (`forward`, `left`, …).
    pub direction: String,
    /// Unit push direction in `map`.
    pub direction_map: Vector3,
    /// How far, m.
    pub distance_m: f64,
}

/// `bumble_interfaces/action/OpenDoor` goal.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct OpenDoorGoal {
    /// `left` or `right` arm.
    pub side: String,
}

/// `bumble_interfaces/action/PressButton` goal.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PressButtonGoal {
    /// The button.
    pub target: TargetMsg,
    /// `call` (outside the cab) or `ride` (a floor button inside).
    pub action: String,
}

/// `bumble_interfaces/action/SetState` goal.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SetStateGoal {
    /// Key.
    pub key: String,
    /// Value.
    pub value: String,
}

/// `bumble_interfaces/action/NavigateNear` goal.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct NavigateNearGoal {
    /// The object to stop next to.
    pub target: TargetMsg,
}

/// `bumble_interfaces/srv/GetTaskOutcome` is not used: the simulator latches its verdict on a
/// `std_msgs/String` topic as JSON ([`TaskOutcome`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TaskOutcome {
    /// Whether the task's success predicate holds.
    pub success: bool,
    /// What was checked.
    pub detail: String,
    /// The floor the robot is on.
    pub floor: i32,
}

message!(
    Time,
    Header,
    StringMsg,
    BoolMsg,
    Empty,
    TriggerResponse,
    SetBoolRequest,
    Point,
    Quaternion,
    Pose,
    PoseStamped,
    PoseWithCovariance,
    PoseWithCovarianceStamped,
    PointStamped,
    Transform,
    TransformStamped,
    Twist,
    TfMessage,
    Image,
    CompressedImage,
    RegionOfInterest,
    CameraInfo,
    MapMetaData,
    OccupancyGridMsg,
    LoadMapRequest,
    LoadMapResponse,
    NavigateToPoseGoal,
    NavigateToPoseResult,
    NavigateToPoseFeedback,
    DriveOnHeadingGoal,
    BehaviorResult,
    BehaviorResultHumble,
    DriveOnHeadingFeedback,
    SpinGoal,
    SpinFeedback,
    TargetMsg,
    ManipulationResult,
    ManipulationFeedback,
    PickGoal,
    PushGoal,
    OpenDoorGoal,
    PressButtonGoal,
    SetStateGoal,
    NavigateNearGoal,
);

/// `pkg/msg/Name` for ros2-client.
pub fn msg_type(pkg: &str, name: &str) -> MessageTypeName {
    MessageTypeName::new(pkg, name)
}

/// `pkg/srv/Name` for ros2-client.
pub fn srv_type(pkg: &str, name: &str) -> ServiceTypeName {
    ServiceTypeName::new(pkg, name)
}

/// `pkg/action/Name` for ros2-client.
pub fn action_type(pkg: &str, name: &str) -> ActionTypeName {
    ActionTypeName::new(pkg, name)
}

/// Splits `pkg/kind/Name` into its package and name.
pub fn split_type(full: &str) -> Option<(&str, &str)> {
    let mut it = full.split('/');
    let (pkg, _kind, name) = (it.next()?, it.next()?, it.next()?);
    if it.next().is_some() || pkg.is_empty() || name.is_empty() {
        return None;
    }
    Some((pkg, name))
}

/// `uint8[]` as one CDR sequence (serde's default would be element by element; the wire format
/// is the same, this is just faster for images).
mod serde_bytes_vec {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &[u8], s: S) -> Result<S::Ok, S::Error> {
        s.serialize_bytes(v)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<u8>, D::Error> {
        let b: serde_bytes_buf::ByteBuf = Deserialize::deserialize(d)?;
        Ok(b.0)
    }

    mod serde_bytes_buf {
        use serde::de::{Deserialize, Deserializer, SeqAccess, Visitor};
        use std::fmt;

        pub struct ByteBuf(pub Vec<u8>);

        impl<'de> Deserialize<'de> for ByteBuf {
            fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                struct V;
                impl<'de> Visitor<'de> for V {
                    type Value = ByteBuf;
                    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                        f.write_str("bytes")
                    }
                    fn visit_bytes<E>(self, v: &[u8]) -> Result<ByteBuf, E> {
                        Ok(ByteBuf(v.to_vec()))
                    }
                    fn visit_byte_buf<E>(self, v: Vec<u8>) -> Result<ByteBuf, E> {
                        Ok(ByteBuf(v))
                    }
                    fn visit_seq<A: SeqAccess<'de>>(self, mut a: A) -> Result<ByteBuf, A::Error> {
                        let mut out = Vec::with_capacity(a.size_hint().unwrap_or(0));
                        while let Some(b) = a.next_element::<u8>()? {
                            out.push(b);
                        }
                        Ok(ByteBuf(out))
                    }
                }
                d.deserialize_bytes(V)
            }
        }
    }
}
