//! Interop with an independent DDS implementation: `tests/interop/cyclone_nav2_peer.py`, a
//! Nav2 robot on Eclipse Cyclone DDS (PyPI `cyclonedds` 11.0.1, which bundles the C library),
//! publishes a 640×480 camera, depth, camera_info and TF with the standard ROS 2 type names and
//! serves `/navigate_to_pose` with the request header of `rmw_cyclonedds_cpp`. bumble's backend
//! (ros2-client / RustDDS, `rmw: rmw_cyclonedds_cpp`) builds a frame from it and sends it a
//! goal; the peer checks the goal's pose and frame and reports.
//!
//! Opens DDS sockets: `#[ignore]`d, run by `.ci/run` inside `unshare -n`. Skipped (with the
//! reason) outside a private namespace or where `python3 -c 'import cyclonedds'` fails.

use bumble_bundle::ros2::{Rmw, Ros2Settings};
use bumble_core::{PrimitiveCall, RobotBackend};
use bumble_geom::Pose2;
use bumble_geom::camera::HeadMount;
use bumble_ros::{RosBackend, RosOptions, convert};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn peer_script() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/cyclone_nav2_peer.py")
}

/// Why the test cannot run here, if it cannot.
fn skip_reason() -> Option<String> {
    if let Err(why) = bumble_ros::net::private_namespace() {
        return Some(why);
    }
    match Command::new("python3")
        .args(["-c", "import cyclonedds"])
        .output()
    {
        Ok(o) if o.status.success() => None,
        Ok(o) => Some(format!(
            "skipped: python3 cannot import cyclonedds ({}); install it with `pip install cyclonedds==11.0.1` (.ci/run does)",
            String::from_utf8_lossy(&o.stderr)
                .lines()
                .last()
                .unwrap_or("")
        )),
        Err(e) => Some(format!("skipped: no python3 ({e})")),
    }
}

fn planar(x: f64, y: f64, yaw: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(x, y, 0.0),
        UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
    )
}

fn seven(iso: &Isometry3<f64>) -> [f64; 7] {
    let t = convert::transform(iso);
    [
        t.translation.x,
        t.translation.y,
        t.translation.z,
        t.rotation.x,
        t.rotation.y,
        t.rotation.z,
        t.rotation.w,
    ]
}

struct Peer(std::process::Child);

impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
#[ignore = "opens DDS sockets: run by .ci/run under unshare -n"]
fn a_cyclone_dds_nav2_robot_gives_frames_and_tf_and_takes_a_goal() {
    if let Some(why) = skip_reason() {
        eprintln!("{why}");
        return;
    }
    let domain = 31u16;
    let map_odom = planar(1.0, 2.0, 0.3);
    let odom_base = planar(2.0, 0.5, 0.2);
    let mount = HeadMount {
        height_m: 1.1,
        pan_rad: 0.0,
        tilt_rad: 0.4,
    };
    let goal = Pose2::new(4.5, -1.25, 2.0);
    let cfg = serde_json::json!({
        "domain": domain,
        "width": 640, "height": 480,
        "camera_frame": "camera_color_optical_frame",
        "map_odom": seven(&map_odom),
        "odom_base": seven(&odom_base),
        "base_camera": seven(&mount.camera_in_base()),
        "expect_goal": {"frame_id": "map", "x": goal.x_m, "y": goal.y_m, "yaw": goal.yaw_rad},
        "timeout_secs": 60,
    });
    let mut child = Command::new("python3")
        .arg(peer_script())
        .arg(cfg.to_string())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("python3 starts the peer");
    let stdout = child.stdout.take().expect("peer stdout");
    let mut peer = Peer(child);
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            eprintln!("peer: {}", line.chars().take(400).collect::<String>());
            let _ = tx.send(line);
        }
    });

    let mut s = Ros2Settings {
        domain_id: Some(domain),
        rmw: Some(Rmw::CycloneDds),
        ..Default::default()
    };
    s.timeouts.discovery_secs = 20.0;
    s.timeouts.service_secs = 10.0;
    s.timeouts.navigation_secs = 20.0;
    s.timeouts.frame_max_age_secs = 3.0;
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let bundle = bumble_bundle::Bundle::load(&root).expect("repo bundle loads");
    let world =
        bumble_world::BuildingWorld::from_bundle(bundle.buildings.get("b1").expect("b1"), 0.3)
            .expect("world");
    let mut b = RosBackend::connect(
        world,
        RosOptions {
            settings: s,
            start_floor: 1,
            cancel: None,
        },
    )
    .expect("backend");

    // frames and TF from the Cyclone peer
    let t0 = Instant::now();
    let o = loop {
        match b.observe() {
            Ok(o) => break o,
            Err(e) if t0.elapsed() < Duration::from_secs(30) => {
                if let Ok(Some(st)) = peer.0.try_wait() {
                    panic!("the Cyclone DDS peer exited ({st}) before bumble got a frame: {e}");
                }
                eprintln!("no frame yet: {e}");
            }
            Err(e) => panic!("no frame from the Cyclone DDS peer: {e}"),
        }
    };
    let f = &o.frame;
    assert_eq!((f.width, f.height), (640, 480));
    let px = |x: usize, y: usize| {
        let i = (y * 640 + x) * 3;
        [f.rgb[i], f.rgb[i + 1], f.rgb[i + 2]]
    };
    // bgr8 (B = x, G = y, R = 77) → rgb8
    assert_eq!(px(0, 0), [77, 0, 0]);
    assert_eq!(px(300, 200), [77, 200, 44]);
    assert_eq!(px(639, 479), [77, (479 % 256) as u8, (639 % 256) as u8]);
    assert!(f.depth_m[0].is_nan(), "0 mm is no return");
    let d = f.depth_m[200 * 640 + 300];
    assert!((d - 1.5).abs() < 1e-6, "{d}");
    let want = map_odom * odom_base;
    assert!(
        (f.base_pose.x_m - want.translation.x).abs() < 1e-9,
        "{:?}",
        f.base_pose
    );
    assert!(
        (f.base_pose.y_m - want.translation.y).abs() < 1e-9,
        "{:?}",
        f.base_pose
    );
    assert!(
        (f.base_pose.yaw_rad - 0.5).abs() < 1e-9,
        "{:?}",
        f.base_pose
    );
    assert!((f.camera.mount.tilt_rad - 0.4).abs() < 1e-9);
    assert!((f.camera.mount.height_m - 1.1).abs() < 1e-9);
    assert!((f.camera.intrinsics.fx - 500.0).abs() < 1e-12);

    // a NavigateToPose goal, answered over Cyclone's request header
    let out = b.execute(&PrimitiveCall::NavigateToPose {
        landmark: None,
        floor: 1,
        pose: goal,
    });
    assert!(out.success, "{out:?}");
    assert!(
        out.details
            .get("feedback_count")
            .and_then(|v| v.as_u64())
            .is_some_and(|n| n >= 1),
        "{out:?}"
    );
    assert_eq!(
        out.details
            .get("last_distance_remaining_m")
            .and_then(|v| v.as_f64()),
        Some(1.25)
    );

    // the peer's own verdict on what it received
    let end = Instant::now() + Duration::from_secs(20);
    let report = loop {
        let left = end.saturating_duration_since(Instant::now());
        match rx.recv_timeout(left) {
            Ok(l) => {
                if let Some(j) = l.strip_prefix("PEER_REPORT ") {
                    break serde_json::from_str::<serde_json::Value>(j).expect("report is JSON");
                }
            }
            Err(_) => panic!("the peer gave no report within 20 s"),
        }
    };
    let status = peer.0.wait().expect("peer exits");
    assert!(report["ok"] == true, "peer report: {report}");
    assert!(status.success(), "peer exit {status:?}: {report}");
    assert_eq!(report["goal"]["frame_id"], "map");
    assert!((report["goal"]["x"].as_f64().unwrap_or(f64::NAN) - 4.5).abs() < 1e-12);
    assert!((report["goal"]["y"].as_f64().unwrap_or(f64::NAN) + 1.25).abs() < 1e-12);
    assert!((report["goal"]["yaw"].as_f64().unwrap_or(f64::NAN) - 2.0).abs() < 1e-9);
    let services: Vec<&str> = report["requests"]
        .as_array()
        .map(|a| a.iter().filter_map(|r| r["service"].as_str()).collect())
        .unwrap_or_default();
    assert!(
        services.contains(&"send_goal") && services.contains(&"get_result"),
        "{report}"
    );
}
