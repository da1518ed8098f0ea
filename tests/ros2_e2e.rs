//! End to end over DDS: an oracle trial in the simulator writes a trace; `bumble sim serve
//! --ros2` serves the same task and seed as a ROS 2 robot (with a Grounded-SAM endpoint), and
//! `bumble run --robot ros2 --vlm replay:<trace> --perception gsam@…` in another process makes
//! the same decisions and succeeds — on a task that rides the elevator (b2_diet_soda: floor 1 →
//! floor 2, LoadMap + /initialpose on arrival).
//!
//! Opens DDS sockets: `#[ignore]`d, run by `.ci/run` inside `unshare -n`; elsewhere it says why
//! and returns.

mod common;

use common::Server;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn bumble() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_bumble"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

#[test]
#[ignore = "opens DDS sockets: run by .ci/run under unshare -n"]
fn replayed_oracle_trial_over_dds_rides_the_elevator_and_succeeds() {
    if let Err(why) = bumble_ros::net::private_namespace() {
        eprintln!("{why}");
        return;
    }
    let tmp = tempfile::tempdir().expect("tmp");
    // the repository's bundle, with the simulator's own approach for navigate_near (the
    // simulator sees obstacles its floor maps lack, as a robot's costmap would)
    let bundle = tmp.path().join("bundle");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for d in ["buildings.d", "skills.d", "prompts.d", "memory.d"] {
        if root.join(d).exists() {
            copy_dir(&root.join(d), &bundle.join(d));
        }
    }
    let manifest = read(&root.join("bumble.yaml")) + "\nros2:\n  navigate_near: action\n";
    std::fs::write(bundle.join("bumble.yaml"), manifest).expect("manifest");
    let oracle = tmp.path().join("oracle");
    let bundle_s = bundle.display().to_string();
    let task = [
        "--bundle",
        &bundle_s,
        "--task-id",
        "b2_diet_soda",
        "--seed",
        "1",
        "--start",
        "lounge_1",
    ];
    let st = bumble()
        .args(["run", "--out"])
        .arg(&oracle)
        .args(task)
        .stdout(Stdio::null())
        .status()
        .expect("run oracle");
    assert!(st.success(), "the oracle trial fails in the simulator");
    let journal = std::fs::read_to_string(oracle.join("journal.jsonl")).expect("journal");
    assert!(
        journal.contains("use_elevator"),
        "the trace does not ride the elevator"
    );

    let domain = "42";
    let (server, port) = common::serve_ros2(&task, 42, &tmp.path().join("serve.log"))
        .unwrap_or_else(|e| panic!("{e}"));
    let ros = tmp.path().join("ros");
    let out = bumble()
        .args(["run", "--robot", "ros2", "--out"])
        .arg(&ros)
        .arg("--vlm")
        .arg(format!("replay:{}", oracle.display()))
        .args(["--perception", &format!("gsam@http://127.0.0.1:{port}")])
        .args(task)
        .env("ROS_DOMAIN_ID", domain)
        .output()
        .expect("run over ros2");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    drop(server);
    assert!(
        out.status.success(),
        "bumble run --robot ros2 failed\nstdout:\n{stdout}\nstderr:\n{stderr}\nserver:\n{}",
        read(&tmp.path().join("serve.log"))
    );
    assert!(stdout.contains("SUCCESS"), "{stdout}");
    assert!(
        stdout.contains("/bumble/task_outcome"),
        "the verdict comes from the served simulator: {stdout}"
    );
    bumble_agent::compare_decisions(&oracle, &ros).unwrap_or_else(|e| panic!("{e}\n{stdout}"));
    let j = std::fs::read_to_string(ros.join("journal.jsonl")).expect("ros journal");
    assert!(j.contains("\"floor\":2"), "the robot never reached floor 2");
    assert!(j.contains("map_url"), "no LoadMap after the ride");
}

/// `bumble landmarks capture --robot ros2` against `bumble sim serve --ros2 --no-obstacles`:
/// the images the robot's camera gives over DDS from each landmark's pose are the ones `bumble
/// sim render-landmarks` renders — within a mean absolute difference of 1 level per channel
/// and 99.5 % of pixels within 8 levels (measured: identical, max difference 0; rgb8 over DDS
/// is lossless and the served simulator reaches each pose exactly). Then Ctrl-C (SIGINT)
/// during a capture with --overwrite stops it with exit 130 and keeps the images it took.
#[test]
#[ignore = "opens DDS sockets: run by .ci/run under unshare -n"]
fn landmarks_capture_over_dds_matches_render_landmarks() {
    if let Err(why) = bumble_ros::net::private_namespace() {
        eprintln!("{why}");
        return;
    }
    let tmp = tempfile::tempdir().expect("tmp");
    let (cap, reference) = (tmp.path().join("cap"), tmp.path().join("ref"));
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for b in [&cap, &reference] {
        for d in ["buildings.d", "skills.d", "prompts.d", "memory.d"] {
            if root.join(d).exists() {
                copy_dir(&root.join(d), &b.join(d));
            }
        }
        std::fs::copy(root.join("bumble.yaml"), b.join("bumble.yaml")).expect("manifest");
    }
    let st = bumble()
        .args(["sim", "render-landmarks", "--building", "b1", "--bundle"])
        .arg(&reference)
        .stdout(Stdio::null())
        .status()
        .expect("render-landmarks");
    assert!(st.success());
    let lm = |b: &Path, id: &str| b.join(format!("buildings.d/b1/landmarks/{id}.png"));
    let taken = ["corridor_w_1", "kitchen_1", "corridor_m_1", "lounge_1"];
    for id in taken {
        std::fs::remove_file(lm(&cap, id)).expect("remove");
    }
    let domain = "43";
    let log_path = tmp.path().join("serve.log");
    let log = std::fs::File::create(&log_path).expect("log");
    let _server = Server(
        bumble()
            .args([
                "sim",
                "serve",
                "--ros2",
                "--building",
                "b1",
                "--start",
                "corridor_w_1",
            ])
            .args(["--no-obstacles", "--max-secs", "600", "--bundle"])
            .arg(&cap)
            .env("ROS_DOMAIN_ID", domain)
            .stdout(log.try_clone().expect("log"))
            .stderr(log)
            .spawn()
            .expect("sim serve"),
    );
    let end = Instant::now() + Duration::from_secs(120);
    while !read(&log_path).contains("serving b1") {
        assert!(
            Instant::now() < end,
            "sim serve did not start: {}",
            read(&log_path)
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let capture = |extra: &[&str]| {
        let mut c = bumble();
        c.args([
            "landmarks",
            "capture",
            "--robot",
            "ros2",
            "--building",
            "b1",
        ])
        .args(["--start", "corridor_w_1", "--bundle"])
        .arg(&cap)
        .args(extra)
        .env("ROS_DOMAIN_ID", domain);
        c
    };
    let out = capture(&[]).output().expect("capture");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "capture failed\nstdout:\n{stdout}\nstderr:\n{stderr}\nserver:\n{}",
        read(&log_path)
    );
    eprintln!("{stdout}");
    assert!(stdout.contains("on ros2"), "{stdout}");
    assert!(stdout.contains("captured 4, skipped 7"), "{stdout}");
    for id in taken {
        let d = common::image_diff(&lm(&cap, id), &lm(&reference, id));
        eprintln!("{id}: {d:?}");
        assert!(d.mean_abs <= 1.0 && d.within_8 >= 0.995, "{id}: {d:?}");
    }
    let log: serde_json::Value =
        serde_json::from_str(&read(&cap.join("buildings.d/b1/landmarks/capture.json")))
            .expect("capture.json");
    for id in taken {
        let r = &log["landmarks"][id];
        assert!(r["off_m"].as_f64().is_some_and(|m| m < 0.01), "{id}: {r}");
        assert!(
            r["robot"].as_str().is_some_and(|s| s.starts_with("ros2")),
            "{r}"
        );
    }

    // Ctrl-C after the first image of a capture that takes all eleven again
    let mut child = capture(&["--overwrite"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("capture");
    let stdout = child.stdout.take().expect("stdout");
    let lines = std::sync::Arc::new(std::sync::Mutex::new(Vec::<String>::new()));
    let reader = {
        let lines = lines.clone();
        std::thread::spawn(move || {
            use std::io::BufRead;
            for l in std::io::BufReader::new(stdout)
                .lines()
                .map_while(Result::ok)
            {
                lines.lock().expect("lines").push(l);
            }
        })
    };
    let end = Instant::now() + Duration::from_secs(120);
    while !lines
        .lock()
        .expect("lines")
        .iter()
        .any(|l| l.contains(": wrote "))
    {
        assert!(Instant::now() < end, "no image within 120 s");
        std::thread::sleep(Duration::from_millis(20));
    }
    let st = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill");
    assert!(st.success());
    let out = child.wait_with_output().expect("wait");
    let _ = reader.join();
    let stdout = lines.lock().expect("lines").join("\n");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{stdout}\n{stderr}");
    assert!(stderr.contains("interrupted"), "{stderr}");
    let wrote = stdout.lines().filter(|l| l.contains(": wrote ")).count();
    assert!(
        (1..11).contains(&wrote),
        "{wrote} images before Ctrl-C: {stdout}"
    );
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("mkdir");
    for e in std::fs::read_dir(from).expect("read_dir").flatten() {
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).expect("copy");
        }
    }
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_default()
}
