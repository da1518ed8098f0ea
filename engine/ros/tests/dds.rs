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
use bumble_ros::peer::Endpoint;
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
    /// The camera's transform on `/tf` (a moving camera) this much older than each image;
    /// None: once on `/tf_static`.
    camera_tf_lag_secs: Option<f64>,
}

const GOOD: Camera = Camera {
    color_encoding: "bgr8",
    depth_encoding: "16UC1",
    age_secs: 0.0,
    tf: true,
    camera_tf_lag_secs: None,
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
                let mut moving = Vec::new();
                match cam.camera_tf_lag_secs {
                    None if first => {
                        let _ = tf_static.publish(TfMessage {
                            transforms: vec![tr],
                        });
                        first = false;
                    }
                    None => {}
                    Some(lag) => moving.push(TransformStamped {
                        header: Header {
                            stamp: Time::from_secs_f64(stamp.as_secs_f64() - lag),
                            ..tr.header
                        },
                        ..tr
                    }),
                }
                let _ = tf.publish(TfMessage {
                    transforms: moving
                        .into_iter()
                        .chain([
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
                        ])
                        .collect(),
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
    let got = f.camera.mount.camera_in_base();
    let want = MOUNT.camera_in_base();
    assert!(
        (got.translation.vector - want.translation.vector).norm() < 1e-9
            && got.rotation.angle_to(&want.rotation) < 1e-9,
        "{got:?}"
    );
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

/// A camera whose transform comes on `/tf` (a moving head): with it at each image's stamp the
/// frame has that mount; when it lags the images by more than `ros2.tf_timeout_secs` the
/// observation is an error naming the setting, never a frame with an old camera pose.
#[test]
#[ignore = "opens DDS sockets: run by .ci/run under unshare -n"]
fn a_camera_tf_at_the_image_stamp_or_an_error_when_it_lags() {
    if !in_namespace() {
        return;
    }
    let s = settings(29);
    {
        let _p = peer(
            &s,
            Camera {
                camera_tf_lag_secs: Some(0.0),
                ..GOOD
            },
        );
        let mut b = backend(&s);
        let o = b.observe().expect("a frame with the camera on /tf");
        let got = o.frame.camera.mount.camera_in_base();
        assert!(
            got.rotation.angle_to(&MOUNT.camera_in_base().rotation) < 1e-9,
            "{got:?}"
        );
    }
    let mut s = settings(30);
    s.tf_timeout_secs = 0.3;
    let _p = peer(
        &s,
        Camera {
            camera_tf_lag_secs: Some(1.0),
            ..GOOD
        },
    );
    let mut b = backend(&s);
    let e = b.observe().expect_err("the camera's TF lags");
    assert!(
        e.0.contains("ros2.tf_timeout_secs (0.3 s)") && e.0.contains("camera_color_optical_frame"),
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
    assert!(o.is_infrastructure(), "no Nav2 ends the trial (exit 3)");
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
    assert!(!o.is_infrastructure(), "a rejection is the robot's answer");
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
    // the robot's message is the reason (what the model reads); the code is journaled
    assert_eq!(o.reason.as_deref(), Some("no valid path found"), "{o:?}");
    assert_eq!(o.details["nav2_error"], "NO_VALID_PATH", "{o:?}");
    assert_eq!(o.details["nav2_error_code"], 208, "{o:?}");
    // this fake robot publishes no TF: where it ended up is unknown, and the journal says why
    assert!(o.details.contains_key("ended_at_unknown"), "{o:?}");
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

/// Runs `body` on its own link in a thread until the returned peer is dropped.
fn serve_thread(
    s: &Ros2Settings,
    name: &'static str,
    body: impl FnOnce(Link, Arc<AtomicBool>) + Send + 'static,
) -> Peer {
    let stop = Arc::new(AtomicBool::new(false));
    let (sp, s) = (stop.clone(), s.clone());
    let thread = std::thread::spawn(move || {
        let l = Link::new(&s, name, "/").expect("peer link");
        body(l, sp);
    });
    Peer {
        stop,
        thread: Some(thread),
    }
}

type Shared<T> = Arc<std::sync::Mutex<Vec<T>>>;

fn move_call(direction: &str, dx_m: f64, dy_m: f64) -> PrimitiveCall {
    PrimitiveCall::MoveBaseRelative {
        direction: direction.into(),
        dx_m,
        dy_m,
    }
}

#[test]
#[ignore = "opens DDS sockets: run by .ci/run under unshare -n"]
fn move_base_relative_drives_the_nav2_behaviours() {
    if !in_namespace() {
        return;
    }
    let s = settings(20);
    let spins: Shared<SpinGoal> = Arc::default();
    let drives: Shared<(String, DriveOnHeadingGoal)> = Arc::default();
    let (sg, dg) = (spins.clone(), drives.clone());
    let _p = serve_thread(&s, "fake_behaviors", move |mut l, stop| {
        let mut spin: Endpoint<SpinGoal, BehaviorResult, SpinFeedback> =
            Endpoint::new(&mut l, "/spin", "nav2_msgs/action/Spin").expect("spin");
        let mut drive: Endpoint<DriveOnHeadingGoal, BehaviorResult, DriveOnHeadingFeedback> =
            Endpoint::new(
                &mut l,
                "/drive_on_heading",
                "nav2_msgs/action/DriveOnHeading",
            )
            .expect("drive");
        let mut backup: Endpoint<DriveOnHeadingGoal, BehaviorResult, DriveOnHeadingFeedback> =
            Endpoint::new(&mut l, "/backup", "nav2_msgs/action/BackUp").expect("backup");
        while !stop.load(Ordering::Relaxed) {
            spin.poll(|g| {
                sg.lock().expect("lock").push(g);
                (GoalStatusEnum::Succeeded, BehaviorResult::default(), None)
            });
            drive.poll(|g| {
                let mut d = dg.lock().expect("lock");
                d.push(("drive".into(), g));
                if d.len() == 1 {
                    (GoalStatusEnum::Succeeded, BehaviorResult::default(), None)
                } else {
                    // the second drive meets an obstacle: Nav2's COLLISION_AHEAD
                    let r = BehaviorResult {
                        error_code: 704,
                        error_msg: "collision ahead".into(),
                        ..Default::default()
                    };
                    (GoalStatusEnum::Aborted, r, None)
                }
            });
            backup.poll(|g| {
                dg.lock().expect("lock").push(("backup".into(), g));
                (GoalStatusEnum::Succeeded, BehaviorResult::default(), None)
            });
            std::thread::sleep(Duration::from_millis(2));
        }
    });
    let mut b = backend(&s);
    // left: turn a quarter, then drive 0.5 m
    let o = b.execute(&move_call("left", 0.0, 0.5));
    assert!(o.success, "{o:?}");
    assert_eq!(o.details.get("moved_m").and_then(|v| v.as_f64()), Some(0.5));
    {
        let sp = spins.lock().expect("lock");
        assert_eq!(sp.len(), 1);
        assert!((f64::from(sp[0].target_yaw) - std::f64::consts::FRAC_PI_2).abs() < 1e-6);
        let d = drives.lock().expect("lock");
        assert_eq!(d.len(), 1);
        assert_eq!(d[0].0, "drive");
        assert!((d[0].1.target.x - 0.5).abs() < 1e-12 && d[0].1.target.y == 0.0);
        assert!((f64::from(d[0].1.speed) - 0.2).abs() < 1e-6);
        assert!(d[0].1.time_allowance.sec > 0);
    }
    // straight back: BackUp with a negative x, no turn
    let o = b.execute(&move_call("backward", -0.3, 0.0));
    assert!(o.success, "{o:?}");
    assert_eq!(spins.lock().expect("lock").len(), 1, "no spin to back up");
    {
        let d = drives.lock().expect("lock");
        assert_eq!(d[1].0, "backup");
        assert!((d[1].1.target.x + 0.3).abs() < 1e-12);
    }
    // forward into an obstacle: a recorded collision with its Nav2 code
    let o = b.execute(&move_call("forward", 0.4, 0.0));
    assert!(!o.success);
    assert_eq!(o.failure, Some(FailureKind::Collision));
    assert_eq!(
        o.details.get("nav2_error_code").and_then(|v| v.as_u64()),
        Some(704)
    );
    assert!(o.reason.unwrap_or_default().contains("collision ahead"));
    // a step longer than a metre is refused before anything is sent
    let o = b.execute(&move_call("forward", 2.0, 0.0));
    assert_eq!(o.failure, Some(FailureKind::InvalidCall));
    assert_eq!(drives.lock().expect("lock").len(), 3);
}

/// A drive the operator cancels (Ctrl-C) reports the distance the robot said it had driven,
/// not the one asked for; without feedback it claims no distance at all. The goals are
/// cancelled on the robot.
#[test]
#[ignore = "opens DDS sockets: run by .ci/run under unshare -n"]
fn a_cancelled_drive_reports_only_the_distance_driven() {
    if !in_namespace() {
        return;
    }
    let s = settings(23);
    let cancels: Shared<()> = Arc::default();
    let c = cancels.clone();
    // a DriveOnHeading that reports 0.12 m on its first goal, nothing on later ones, and
    // never finishes
    let _p = serve_thread(&s, "slow_drive", move |mut l, stop| {
        let mapping = l.mapping();
        let server: ros2_client::action::ActionServer<
            DriveOnHeadingGoal,
            BehaviorResult,
            DriveOnHeadingFeedback,
        > = l
            .node
            .create_action_server(
                mapping,
                &link::ros_name("/drive_on_heading").expect("name"),
                &action_type("nav2_msgs", "DriveOnHeading"),
                link::action_server_qos(),
            )
            .expect("server");
        let mut goals = 0;
        while !stop.load(Ordering::Relaxed) {
            while let Ok(Some((req, g))) = server.receive_goal() {
                goals += 1;
                let _ = server.send_goal_response(
                    req,
                    ros2_client::action::SendGoalResponse {
                        accepted: true,
                        stamp: ros2_client::builtin_interfaces::Time::now(),
                    },
                );
                if goals == 1 {
                    for _ in 0..3 {
                        std::thread::sleep(Duration::from_millis(100));
                        let _ = server.send_feedback(
                            g.goal_id,
                            DriveOnHeadingFeedback {
                                distance_traveled: 0.12,
                            },
                        );
                    }
                }
            }
            while let Ok(Some(_)) = server.receive_result_request() {}
            while let Ok(Some((req, _))) = server.receive_cancel_request() {
                c.lock().expect("lock").push(());
                let _ = server.send_cancel_response(
                    req,
                    ros2_client::action_msgs::CancelGoalResponse {
                        return_code: ros2_client::action_msgs::CancelGoalResponseEnum::None,
                        goals_canceling: Vec::new(),
                    },
                );
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    });
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    let mut b = RosBackend::connect(
        world(),
        RosOptions {
            settings: s.clone(),
            start_floor: 1,
            cancel: Some(Arc::new(move || f.load(Ordering::Relaxed))),
        },
    )
    .expect("backend");
    for (want, what) in [(Some(0.12), "with feedback"), (None, "without feedback")] {
        flag.store(false, Ordering::Relaxed);
        let fl = flag.clone();
        let ctrl_c = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(1500));
            fl.store(true, Ordering::Relaxed);
        });
        let o = b.execute(&move_call("forward", 0.8, 0.0));
        ctrl_c.join().expect("ctrl-c");
        assert!(!o.success, "{what}: {o:?}");
        assert_eq!(
            o.details.get("ros_error").and_then(|v| v.as_str()),
            Some("cancelled"),
            "{what}: {o:?}"
        );
        let moved = o.details.get("moved_m").and_then(|v| v.as_f64());
        match want {
            Some(d) => assert!(moved.is_some_and(|m| (m - d).abs() < 1e-6), "{what}: {o:?}"),
            None => assert_eq!(moved, None, "{what}: no distance claimed: {o:?}"),
        }
    }
    assert_eq!(
        cancels.lock().expect("lock").len(),
        2,
        "both goals were cancelled"
    );
}

#[test]
#[ignore = "opens DDS sockets: run by .ci/run under unshare -n"]
fn move_base_relative_by_cmd_vel_publishes_a_timed_twist() {
    if !in_namespace() {
        return;
    }
    let mut s = settings(21);
    s.move_base = bumble_bundle::ros2::MoveBaseMode::CmdVel;
    let twists: Shared<Twist> = Arc::default();
    let tw = twists.clone();
    let _p = serve_thread(&s, "fake_base", move |mut l, stop| {
        let sub = sensors::subscribe::<Twist>(
            &mut l,
            "/cmd_vel",
            "geometry_msgs",
            "Twist",
            &link::reliable(100),
        )
        .expect("sub");
        while !stop.load(Ordering::Relaxed) {
            while let Ok(Some((t, _))) = sub.take() {
                tw.lock().expect("lock").push(t);
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    });
    let mut b = backend(&s);
    let o = b.execute(&move_call("left", 0.0, 0.1));
    assert!(o.success, "{o:?}");
    std::thread::sleep(Duration::from_millis(500));
    let t = twists.lock().expect("lock");
    // 0.1 m at 0.2 m/s: half a second of 0.2 m/s sideways at 20 Hz, then a stop
    assert!(t.len() >= 5, "{} twists", t.len());
    let moving = &t[..t.len() - 1];
    assert!(
        moving
            .iter()
            .all(|m| (m.linear.y - 0.2).abs() < 1e-12 && m.linear.x.abs() < 1e-12),
        "{moving:?}"
    );
    assert_eq!(
        t.last().copied(),
        Some(Twist::default()),
        "ends with a stop"
    );
}

#[test]
#[ignore = "opens DDS sockets: run by .ci/run under unshare -n"]
fn a_cmd_vel_without_subscriber_is_a_recorded_failure() {
    if !in_namespace() {
        return;
    }
    let mut s = settings(22);
    s.move_base = bumble_bundle::ros2::MoveBaseMode::CmdVel;
    s.timeouts.discovery_secs = 1.0;
    let mut b = backend(&s);
    let o = b.execute(&move_call("forward", 0.1, 0.0));
    assert!(!o.success);
    assert!(o.is_infrastructure(), "no base controller ends the trial");
    let r = o.reason.unwrap_or_default();
    assert!(
        r.contains("/cmd_vel") && r.contains("ROS_DOMAIN_ID=22"),
        "{r}"
    );
}

fn bind(s: &mut Ros2Settings, primitive: &str, kind: &str, name: &str, ty: &str, data: &str) {
    let b: bumble_bundle::ros2::Binding = serde_json::from_value(serde_json::json!({
        "kind": kind, "name": name, "type": ty, "fields": {"data": data},
    }))
    .expect("binding");
    s.bindings.insert(primitive.into(), b);
}

#[test]
#[ignore = "opens DDS sockets: run by .ci/run under unshare -n"]
fn a_generic_topic_binding_publishes_the_rendered_template() {
    if !in_namespace() {
        return;
    }
    let mut s = settings(23);
    bind(
        &mut s,
        "set_state",
        "topic",
        "/lights",
        "std_msgs/msg/String",
        "{{ key }}={{ value }}",
    );
    let got: Shared<String> = Arc::default();
    let g = got.clone();
    let _p = serve_thread(&s, "fake_lights", move |mut l, stop| {
        let sub = sensors::subscribe::<StringMsg>(
            &mut l,
            "/lights",
            "std_msgs",
            "String",
            &link::reliable(10),
        )
        .expect("sub");
        while !stop.load(Ordering::Relaxed) {
            while let Ok(Some((m, _))) = sub.take() {
                g.lock().expect("lock").push(m.data);
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    });
    let mut b = backend(&s);
    let o = b.execute(&PrimitiveCall::SetState {
        key: "lamp".into(),
        value: "on".into(),
    });
    assert!(o.success, "{o:?}");
    let end = std::time::Instant::now() + Duration::from_secs(3);
    while got.lock().expect("lock").is_empty() && std::time::Instant::now() < end {
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(*got.lock().expect("lock"), vec!["lamp=on".to_string()]);
}

/// A `std_srvs/Trigger` server at `name` answering with `reply` (None: never answers).
fn trigger_server(s: &Ros2Settings, name: &'static str, reply: Option<TriggerResponse>) -> Peer {
    serve_thread(s, "fake_trigger", move |mut l, stop| {
        let mapping = l.mapping();
        let server: ros2_client::Server<Empty, TriggerResponse> = l
            .node
            .create_server(
                mapping,
                &link::ros_name(name).expect("name"),
                &srv_type("std_srvs", "Trigger"),
                link::reliable(10),
                link::reliable(10),
            )
            .expect("server");
        while !stop.load(Ordering::Relaxed) {
            while let Ok(Some((id, _))) = server.receive_request() {
                if let Some(r) = &reply {
                    let _ = server.send_response(id, r.clone());
                }
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    })
}

#[test]
#[ignore = "opens DDS sockets: run by .ci/run under unshare -n"]
fn a_generic_service_binding_reports_the_reply() {
    if !in_namespace() {
        return;
    }
    let mut s = settings(24);
    bind(
        &mut s,
        "open_door",
        "service",
        "/door/open",
        "std_srvs/srv/Trigger",
        "",
    );
    let _p = trigger_server(
        &s,
        "/door/open",
        Some(TriggerResponse {
            success: false,
            message: "the door is locked".into(),
        }),
    );
    let mut b = backend(&s);
    let o = b.execute(&PrimitiveCall::OpenDoor {
        side: bumble_core::Side::Left,
    });
    assert!(!o.success);
    assert!(
        o.reason.unwrap_or_default().contains("the door is locked"),
        "the robot's message reaches the VLM"
    );
}

#[test]
#[ignore = "opens DDS sockets: run by .ci/run under unshare -n"]
fn a_silent_service_is_a_timeout_not_a_hang() {
    if !in_namespace() {
        return;
    }
    let mut s = settings(25);
    s.timeouts.service_secs = 1.0;
    bind(
        &mut s,
        "open_door",
        "service",
        "/door/open",
        "std_srvs/srv/Trigger",
        "",
    );
    let _p = trigger_server(&s, "/door/open", None);
    let mut b = backend(&s);
    let o = b.execute(&PrimitiveCall::OpenDoor {
        side: bumble_core::Side::Right,
    });
    assert!(!o.success);
    assert!(
        o.is_infrastructure(),
        "a robot that never answers ends the trial"
    );
    assert_eq!(
        o.details.get("ros_error").and_then(|v| v.as_str()),
        Some("timeout")
    );
    let r = o.reason.unwrap_or_default();
    assert!(r.contains("/door/open did not reply within 1 s"), "{r}");
    assert!(r.contains("RMW"), "names the usual cause: {r}");
}

#[test]
#[ignore = "opens DDS sockets: run by .ci/run under unshare -n"]
fn a_goal_without_result_is_cancelled_at_the_timeout() {
    if !in_namespace() {
        return;
    }
    let mut s = settings(26);
    s.timeouts.navigation_secs = 2.0;
    let cancels: Shared<()> = Arc::default();
    let c = cancels.clone();
    // a Nav2 that accepts every goal and never finishes one
    let _p = serve_thread(&s, "stuck_nav2", move |mut l, stop| {
        let mapping = l.mapping();
        let server: ros2_client::action::ActionServer<
            NavigateToPoseGoal,
            NavigateToPoseResult,
            NavigateToPoseFeedback,
        > = l
            .node
            .create_action_server(
                mapping,
                &link::ros_name("/navigate_to_pose").expect("name"),
                &action_type("nav2_msgs", "NavigateToPose"),
                link::action_server_qos(),
            )
            .expect("server");
        while !stop.load(Ordering::Relaxed) {
            while let Ok(Some((req, _))) = server.receive_goal() {
                let _ = server.send_goal_response(
                    req,
                    ros2_client::action::SendGoalResponse {
                        accepted: true,
                        stamp: ros2_client::builtin_interfaces::Time::now(),
                    },
                );
            }
            while let Ok(Some(_)) = server.receive_result_request() {}
            while let Ok(Some((req, _))) = server.receive_cancel_request() {
                c.lock().expect("lock").push(());
                let _ = server.send_cancel_response(
                    req,
                    ros2_client::action_msgs::CancelGoalResponse {
                        return_code: ros2_client::action_msgs::CancelGoalResponseEnum::None,
                        goals_canceling: Vec::new(),
                    },
                );
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    });
    let mut b = backend(&s);
    let o = b.execute(&nav_call());
    assert!(!o.success);
    assert!(o.is_infrastructure());
    assert_eq!(
        o.details.get("ros_error").and_then(|v| v.as_str()),
        Some("timeout")
    );
    let r = o.reason.unwrap_or_default();
    assert!(
        r.contains("gave no result within 2 s") && r.contains("cancelled"),
        "{r}"
    );
    assert_eq!(
        cancels.lock().expect("lock").len(),
        1,
        "the goal was cancelled on the robot"
    );
}

mod real_maps;

/// Rides the elevator of the real-map building (Willow Garage 566×608 cells, Nav2's depot
/// 604×307) up and down against the map server `sim serve` runs (`peer::MapServer`: the
/// floor's map on `/map`, then the reply) and an elevator whose rides arrive at 2, then 1.
#[test]
#[ignore = "opens DDS sockets: run by .ci/run under unshare -n"]
fn a_ride_loads_a_real_size_map_from_the_simulators_map_server() {
    if !in_namespace() {
        return;
    }
    let s = settings(27);
    let rb = real_maps::building();
    let maps: Vec<(String, OccupancyGridMsg)> = [1, 2]
        .iter()
        .map(|f| {
            let fl = rb.world.floor(*f).expect("floor");
            (
                fl.map_path.display().to_string(),
                bumble_ros::peer::grid_msg(&fl.grid),
            )
        })
        .collect();
    let urls: Vec<String> = maps.iter().map(|(u, _)| u.clone()).collect();
    let served: Shared<String> = Arc::default();
    let log = served.clone();
    let _cam = peer(&s, GOOD);
    let ss = s.clone();
    let _robot = serve_thread(&s, "fake_map_server", move |mut l, stop| {
        let mut map_server = bumble_ros::peer::MapServer::new(&mut l, &ss).expect("map server");
        map_server.publish(maps[0].1.clone()).expect("floor 1 map");
        let mut button: Endpoint<PressButtonGoal, ManipulationResult, ManipulationFeedback> =
            Endpoint::new(
                &mut l,
                "/bumble/press_button",
                "bumble_interfaces/action/PressButton",
            )
            .expect("press_button");
        let mut rides = vec![2, 1].into_iter();
        while !stop.load(Ordering::Relaxed) {
            button.poll(|_| {
                let details = serde_json::json!({"arrived_floor": rides.next()});
                (
                    GoalStatusEnum::Succeeded,
                    ManipulationResult {
                        success: true,
                        details_json: details.to_string(),
                        ..Default::default()
                    },
                    None,
                )
            });
            map_server.poll(|url| {
                log.lock().expect("log").push(url.to_string());
                maps.iter().find(|(u, _)| u == url).map(|(_, m)| m.clone())
            });
            std::thread::sleep(Duration::from_millis(2));
        }
    });
    let cabs = rb.cabs;
    let mut b = RosBackend::connect(
        rb.world,
        RosOptions {
            settings: s.clone(),
            start_floor: 1,
            cancel: None,
        },
    )
    .expect("backend");
    let o = b.observe().expect("a frame");
    let up = b.execute(&real_maps::floor_button(&o.frame));
    assert!(up.success, "{up:?}");
    assert_eq!(
        up.details.get("map_url").and_then(|v| v.as_str()),
        Some(urls[1].as_str())
    );
    assert_eq!(
        up.details.get("map_size"),
        Some(&serde_json::json!([604, 307])),
        "{up:?}"
    );
    assert!(!up.details.contains_key("map_mismatch"), "{up:?}");
    // whichever came first: the map on /map (all its cells) or the reply (metadata only)
    let cells = |o: &bumble_core::Outcome| {
        (
            o.details["map_confirmed_by"].as_str().map(str::to_string),
            o.details["map_cells"].as_u64(),
        )
    };
    let want = |n: u64| {
        [
            (Some("/map".to_string()), Some(n)),
            (Some("reply".to_string()), Some(0)),
        ]
    };
    assert!(want(604 * 307).contains(&cells(&up)), "{up:?}");
    let cab2 = cabs[1];
    assert_eq!(
        up.details.get("initial_pose"),
        Some(&serde_json::json!([cab2.x_m, cab2.y_m, cab2.yaw_rad]))
    );
    let o = b.observe().expect("a frame");
    assert_eq!(o.state.floor, 2);
    let down = b.execute(&real_maps::floor_button(&o.frame));
    assert!(down.success, "{down:?}");
    assert_eq!(
        down.details.get("map_size"),
        Some(&serde_json::json!([566, 608])),
        "{down:?}"
    );
    assert!(want(566 * 608).contains(&cells(&down)), "{down:?}");
    assert_eq!(b.observe().expect("a frame").state.floor, 1);
    eprintln!("up: {:?}\ndown: {:?}", up.details, down.details);
    assert_eq!(
        *served.lock().expect("log"),
        [urls[1].clone(), urls[0].clone()]
    );
}
