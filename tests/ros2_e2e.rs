//! End to end over DDS: an oracle trial in the simulator writes a trace; `bumble sim serve
//! --ros2` serves the same task and seed as a ROS 2 robot (with a Grounded-SAM endpoint), and
//! `bumble run --robot ros2 --vlm replay:<trace> --perception gsam@…` in another process makes
//! the same decisions and succeeds — on a task that rides the elevator (b2_diet_soda: floor 1 →
//! floor 2, LoadMap + /initialpose on arrival).
//!
//! Opens DDS sockets: `#[ignore]`d, run by `.ci/run` inside `unshare -n`; elsewhere it says why
//! and returns.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn bumble() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_bumble"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

struct Server(std::process::Child);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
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

    let port = free_port();
    let domain = "42";
    let log = std::fs::File::create(tmp.path().join("serve.log")).expect("log");
    let server = Server(
        bumble()
            .args([
                "sim",
                "serve",
                "--ros2",
                "--gsam",
                &format!("127.0.0.1:{port}"),
                "--max-secs",
                "600",
            ])
            .args(task)
            .env("ROS_DOMAIN_ID", domain)
            .stdout(log.try_clone().expect("log"))
            .stderr(log)
            .spawn()
            .expect("sim serve"),
    );
    // the GSAM endpoint is up once the server has built its simulator
    let end = Instant::now() + Duration::from_secs(120);
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(
            Instant::now() < end,
            "sim serve did not start: {}",
            read(&tmp.path().join("serve.log"))
        );
        std::thread::sleep(Duration::from_millis(100));
    }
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
