//! The backend against a robot peer over real DDS (loopback only): every failure of the
//! issue's list — no publisher, action server missing, goal rejected, goal aborted with its
//! Nav2 code, TF missing, camera stale, wrong encoding — and a good frame.
//!
//! These tests open DDS sockets, so they are `#[ignore]`d and run only by `.ci/run` inside
//! `unshare -n` (a private network namespace with loopback alone); run anywhere else they
//! print why and return.

use bumble_bundle::ros2::Ros2Settings;
use bumble_core::{FailureKind, PrimitiveCall, RobotBackend};
use bumble_geom::Pose2;
use bumble_geom::camera::{HeadMount, Intrinsics};
use bumble_ros::link::{self, Link};
use bumble_ros::msg::*;
use bumble_ros::serve::Endpoint;
use bumble_ros::{RosBackend, RosOptions, convert, sensors};
use ros2_client::action_msgs::GoalStatusEnum;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

fn in_namespace() -> bool {
    match bumble_ros::net::private_namespace() {
        Ok(()) => true,
        Err(why) => {
            eprintln!("{why}");
            false
        }
    }
}

fn settings(domain: u16) -> Ros2Settings {
    let mut s = Ros2Settings {
        domain_id: Some(domain),
        ..Default::default()
    };
    s.timeouts.discovery_secs = 3.0;
    s.timeouts.service_secs = 3.0;
    s.timeouts.navigation_secs = 10.0;
    s
}

fn world() -> bumble_world::BuildingWorld {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let bundle = bumble_bundle::Bundle::load(&root).expect("repo bundle loads");
    let b = bundle.buildings.get("b1").expect("b1");
    bumble_world::BuildingWorld::from_bundle(b, 0.3).expect("world")
}

fn backend(s: &Ros2Settings) -> RosBackend {
    RosBackend::connect(
        world(),
        RosOptions {
            settings: s.clone(),
            start_floor: 1,
            cancel: None,
        },
    )
    .expect("backend")
}

/// What the peer robot publishes.
#[derive(Clone)]
struct Camera {
    color_encoding: &'static str,
    depth_encoding: &'static str,
    age_secs: f64,
    tf: bool,
}

const GOOD: Camera = Camera {
    color_encoding: "bgr8",
    depth_encoding: "16UC1",
    age_secs: 0.0,
    tf: true,
};

/// A peer publishing a 64×48 camera, depth, camera_info and TF at 20 Hz until dropped.
struct Peer {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Drop for Peer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

const POSE: Pose2 = Pose2 {
    x_m: 3.0,
    y_m: 4.0,
    yaw_rad: 0.5,
};
const MOUNT: HeadMount = HeadMount {
    height_m: 1.2,
    pan_rad: 0.0,
    tilt_rad: 0.35,
};

fn peer(s: &Ros2Settings, cam: Camera) -> Peer {
    let stop = Arc::new(AtomicBool::new(false));
    let sp = stop.clone();
    let s = s.clone();
    let thread = std::thread::spawn(move || {
        let mut l = Link::new(&s, "fake_robot", "/").expect("peer link");
        let t = &s.topics;
        let q = link::reliable(2);
        let color =
            sensors::publisher::<Image>(&mut l, &t.color, "sensor_msgs", "Image", &q).expect("pub");
        let depth =
            sensors::publisher::<Image>(&mut l, &t.depth, "sensor_msgs", "Image", &q).expect("pub");
        let info = sensors::publisher::<CameraInfo>(
            &mut l,
            &t.camera_info,
            "sensor_msgs",
            "CameraInfo",
            &q,
        )
        .expect("pub");
        let tf = sensors::publisher::<TfMessage>(
            &mut l,
            &t.tf,
            "tf2_msgs",
            "TFMessage",
            &link::reliable(10),
        )
        .expect("pub");
        let tf_static = sensors::publisher::<TfMessage>(
            &mut l,
            &t.tf_static,
            "tf2_msgs",
            "TFMessage",
            &link::latched(1),
        )
        .expect("pub");
        let (w, h) = (64u32, 48u32);
        let intr = Intrinsics::from_hfov(w, h, 70f64.to_radians());
        let frame = "camera_color_optical_frame";
        let mut first = true;
        while !sp.load(Ordering::Relaxed) {
            let stamp = Time::from_secs_f64(Time::now().as_secs_f64() - cam.age_secs);
            if cam.tf {
                let tr = TransformStamped {
                    header: Header {
                        stamp,
                        frame_id: "base_link".into(),
                    },
                    child_frame_id: frame.into(),
                    transform: convert::transform(&MOUNT.camera_in_base()),
                };
                if first {
                    let _ = tf_static.publish(TfMessage {
                        transforms: vec![tr],
                    });
                    first = false;
                }
                let _ = tf.publish(TfMessage {
                    transforms: vec![
                        TransformStamped {
                            header: Header {
                                stamp,
                                frame_id: "map".into(),
                            },
                            child_frame_id: "odom".into(),
                            transform: Transform::default(),
                        },
                        TransformStamped {
                            header: Header {
                                stamp,
                                frame_id: "odom".into(),
                            },
                            child_frame_id: "base_link".into(),
                            transform: convert::transform(&POSE.to_isometry3()),
                        },
                    ],
                });
            }
            let _ = info.publish(convert::camera_info(&intr, stamp, frame));
            let (bpp, data) = match cam.color_encoding {
                "bgr8" => (
                    3,
                    (0..w * h)
                        .flat_map(|i| [10u8, 20, (i % 256) as u8])
                        .collect::<Vec<u8>>(),
                ),
                _ => (2, vec![128u8; (w * h * 2) as usize]),
            };
            let _ = color.publish(Image {
                header: Header {
                    stamp,
                    frame_id: frame.into(),
                },
                height: h,
                width: w,
                encoding: cam.color_encoding.into(),
                is_bigendian: 0,
                step: w * bpp,
                data,
            });
            let mm: Vec<u8> = (0..w * h)
                .flat_map(|i| if i == 0 { 0u16 } else { 1500u16 }.to_le_bytes())
                .collect();
            let _ = depth.publish(Image {
                header: Header {
                    stamp,
                    frame_id: frame.into(),
                },
                height: h,
                width: w,
                encoding: cam.depth_encoding.into(),
                is_bigendian: 0,
                step: w * 2,
                data: mm,
            });
            std::thread::sleep(Duration::from_millis(50));
        }
    });
    Peer {
        stop,
        thread: Some(thread),
    }
}

#[test]
#[ignore = "opens DDS sockets: run by .ci/run under unshare -n"]
fn no_publisher_names_the_topic_and_domain() {
    if !in_namespace() {
        return;
    }
    let mut s = settings(11);
    s.timeouts.discovery_secs = 1.0;
    let mut b = backend(&s);
    let e = b.observe().expect_err("nobody publishes");
    assert!(e.0.contains("/camera/color/image_raw"), "{e}");
    assert!(e.0.contains("ROS_DOMAIN_ID=11"), "{e}");
}

#[test]
#[ignore = "opens DDS sockets: run by .ci/run under unshare -n"]
fn a_good_frame_pairs_colour_depth_camera_and_pose() {
    if !in_namespace() {
        return;
    }
    let s = settings(12);
    let _p = peer(&s, GOOD);
    let mut b = backend(&s);
    let o = b.observe().expect("frame");
    let f = &o.frame;
    assert_eq!((f.width, f.height), (64, 48));
    // bgr8 → rgb8: the peer wrote (10, 20, i) as B, G, R
    assert_eq!(&f.rgb[..3], &[0, 20, 10]);
    assert!(f.depth_m[0].is_nan(), "0 mm is no return");
    assert!((f.depth_m[1] - 1.5).abs() < 1e-6);
    assert!((f.base_pose.x_m - 3.0).abs() < 1e-9 && (f.base_pose.y_m - 4.0).abs() < 1e-9);
    assert!((f.base_pose.yaw_rad - 0.5).abs() < 1e-9);
    assert!((f.camera.mount.tilt_rad - 0.35).abs() < 1e-9);
    assert!((f.camera.mount.height_m - 1.2).abs() < 1e-9);
    assert_eq!(o.state.floor, 1);
}

#[test]
#[ignore = "opens DDS sockets: run by .ci/run under unshare -n"]
fn missing_tf_is_an_error_naming_the_frames() {
    if !in_namespace() {
        return;
    }
    let s = settings(13);
    let _p = peer(&s, Camera { tf: false, ..GOOD });
    let mut b = backend(&s);
    let e = b.observe().expect_err("no tf");
    assert!(
        e.0.contains("camera_color_optical_frame") && e.0.contains("base_link"),
        "{e}"
    );
}

#[test]
#[ignore = "opens DDS sockets: run by .ci/run under unshare -n"]
fn a_stale_camera_is_an_error() {
    if !in_namespace() {
        return;
    }
    let s = settings(14);
    let _p = peer(
        &s,
        Camera {
            age_secs: 10.0,
            ..GOOD
        },
    );
    let mut b = backend(&s);
    let e = b.observe().expect_err("stale");
    assert!(e.0.contains("camera stale"), "{e}");
}

#[test]
#[ignore = "opens DDS sockets: run by .ci/run under unshare -n"]
fn a_wrong_encoding_is_an_error() {
    if !in_namespace() {
        return;
    }
    let s = settings(15);
    let _p = peer(
        &s,
        Camera {
            color_encoding: "yuv422",
            ..GOOD
        },
    );
    let mut b = backend(&s);
    let e = b.observe().expect_err("yuv");
    assert!(e.0.contains("yuv422") && e.0.contains("rgb8"), "{e}");
}

fn nav_call() -> PrimitiveCall {
    PrimitiveCall::NavigateToPose {
        landmark: None,
        floor: 1,
        pose: Pose2::new(5.0, 6.0, 1.0),
    }
}

#[test]
#[ignore = "opens DDS sockets: run by .ci/run under unshare -n"]
fn a_missing_action_server_is_a_recorded_failure() {
    if !in_namespace() {
        return;
    }
    let mut s = settings(16);
    s.timeouts.discovery_secs = 1.0;
    let mut b = backend(&s);
    let o = b.execute(&nav_call());
    assert!(!o.success);
    assert_eq!(o.failure, Some(FailureKind::Backend));
    let r = o.reason.unwrap_or_default();
    assert!(
        r.contains("/navigate_to_pose") && r.contains("ROS_DOMAIN_ID=16"),
        "{r}"
    );
}

/// A Nav2 stand-in that answers each goal with `answer`, recording the goals.
fn nav_server(
    s: &Ros2Settings,
    answer: Option<(GoalStatusEnum, u16)>,
) -> (Peer, Arc<std::sync::Mutex<Vec<NavigateToPoseGoal>>>) {
    let stop = Arc::new(AtomicBool::new(false));
    let got = Arc::new(std::sync::Mutex::new(Vec::new()));
    let (sp, g2, s) = (stop.clone(), got.clone(), s.clone());
    let thread = std::thread::spawn(move || {
        let mut l = Link::new(&s, "fake_nav2", "/").expect("link");
        let mut ep: Endpoint<NavigateToPoseGoal, NavigateToPoseResult, NavigateToPoseFeedback> =
            Endpoint::new(
                &mut l,
                "/navigate_to_pose",
                "nav2_msgs/action/NavigateToPose",
            )
            .expect("server");
        while !sp.load(Ordering::Relaxed) {
            ep.poll_or_reject(|goal| {
                g2.lock().expect("lock").push(goal);
                answer.map(|(st, code)| {
                    (
                        st,
                        NavigateToPoseResult {
                            error_code: code,
                            error_msg: if code == 0 {
                                String::new()
                            } else {
                                "no valid path found".into()
                            },
                        },
                        Some(NavigateToPoseFeedback {
                            distance_remaining: 1.5,
                            ..Default::default()
                        }),
                    )
                })
            });
            std::thread::sleep(Duration::from_millis(2));
        }
    });
    (
        Peer {
            stop,
            thread: Some(thread),
        },
        got,
    )
}

#[test]
#[ignore = "opens DDS sockets: run by .ci/run under unshare -n"]
fn a_rejected_goal_is_a_recorded_failure() {
    if !in_namespace() {
        return;
    }
    let s = settings(17);
    let (_p, _) = nav_server(&s, None);
    let mut b = backend(&s);
    let o = b.execute(&nav_call());
    assert!(!o.success);
    let r = o.reason.unwrap_or_default();
    assert!(r.contains("rejected"), "{r}");
}

#[test]
#[ignore = "opens DDS sockets: run by .ci/run under unshare -n"]
fn an_aborted_goal_maps_its_nav2_error_code() {
    if !in_namespace() {
        return;
    }
    let s = settings(18);
    let (_p, got) = nav_server(&s, Some((GoalStatusEnum::Aborted, 208)));
    let mut b = backend(&s);
    let o = b.execute(&nav_call());
    assert!(!o.success);
    assert_eq!(o.failure, Some(FailureKind::PathBlocked));
    let r = o.reason.unwrap_or_default();
    assert!(r.contains("NO_VALID_PATH") && r.contains("208"), "{r}");
    let goals = got.lock().expect("lock");
    assert_eq!(goals.len(), 1);
    let g = &goals[0].pose;
    assert_eq!(g.header.frame_id, "map");
    assert!(
        (g.pose.position.x - 5.0).abs() < 1e-12 && (g.pose.to_pose2().yaw_rad - 1.0).abs() < 1e-12
    );
}

#[test]
#[ignore = "opens DDS sockets: run by .ci/run under unshare -n"]
fn a_succeeded_goal_journals_its_feedback() {
    if !in_namespace() {
        return;
    }
    let s = settings(19);
    let (_p, _) = nav_server(&s, Some((GoalStatusEnum::Succeeded, 0)));
    let mut b = backend(&s);
    let o = b.execute(&nav_call());
    assert!(o.success, "{o:?}");
    assert!(o.details.contains_key("feedback_count"), "{o:?}");
}
