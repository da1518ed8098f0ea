//! The ROS 2 robot backend (`--robot ros2`) over ros2-client (rustdds), and the built-in
//! simulator served as a ROS 2 robot (`bumble sim serve --ros2`).
//!
//! - [`msg`]: ROS message, service and action types as serde structs in ROS field order
//!   (Jazzy; Humble differences noted and selected by `ros2.distro`).
//! - [`link`]: one DDS participant and node; domain id, RMW service mapping, QoS, DDS names.
//! - [`sensors`]: camera, depth, camera_info, TF and AMCL subscriptions → [`bumble_core::Frame`].
//! - [`call`]: actions and services with discovery and deadlines.
//! - [`backend`]: [`RosBackend`], a [`bumble_core::RobotBackend`] on Nav2 + `bumble_interfaces`.
//! - [`serve`]: the simulator as a ROS 2 robot.
//! - [`mcap_export`]: a trace folder as MCAP with ROS 2 encodings (`bumble export mcap`).
//! - [`nav2`]: Nav2 error codes ↔ bumble's failure kinds.
//!
//! Every DDS test runs in a private network namespace (see [`net::private_namespace`]).
#![deny(missing_docs)]

pub mod backend;
pub mod call;
pub mod convert;
pub mod gsam_server;
pub mod judge;
pub mod link;
pub mod mcap_export;
pub mod msg;
pub mod nav2;
pub mod net;
pub mod sensors;
pub mod serve;

pub use backend::{RosBackend, RosOptions};
