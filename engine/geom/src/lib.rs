//! Pure geometry shared by the simulator, the ROS 2 backend, the config linter and the decision
//! loop: ROS map_server occupancy maps ([`map`]), grid A* with dynamic overlays ([`plan`]), the
//! pinhole camera and depth back-projection ([`camera`]), footprint collision and push sweeps
//! ([`collision`]), and the structure of the free space — clearance, skeleton, room-like maxima,
//! geodesic distances — that landmark proposals start from ([`free_space`]). No dependency on
//! other bumble crates.
//!
//! Frames: the map frame is the occupancy grid's (x, y in metres, yaw about z); the base frame is
//! the robot's (x forward, y left, z up, REP-103); the camera frame is OpenCV's optical frame
//! (x right, y down, z forward).
#![deny(missing_docs)]

pub mod approach;
pub mod camera;
pub mod collision;
pub mod error;
pub mod free_space;
pub mod map;
pub mod mask;
pub mod plan;
pub mod pose;
pub mod seen;
pub mod shape;

pub use approach::{approach_pose, approach_poses};
pub use camera::{BackProjection, Camera, DepthView, HeadMount, Intrinsics, Mount, PixelPoint};
pub use collision::{Collision, Obstacle, PushOutcome};
pub use error::{Error, ErrorKind, MapProblem, Result};
pub use free_space::{Basins, FreeSpace, Geodesic, Regions, Saddle, Skeleton};
pub use map::{Cell, MapInfo, MapMode, OccupancyGrid};
pub use mask::{Mask, PixelBox};
pub use nalgebra;
pub use plan::{Endpoint, InflatedMap, Path, PlanError, Planner, reachable_within};
pub use pose::Pose2;
pub use seen::SeenObstacles;
pub use shape::{Footprint, Overlay, OverlayShape};
