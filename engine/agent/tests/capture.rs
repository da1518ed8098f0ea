//! Landmark capture (`bumble_agent::capture`) on the simulator's robot: a robot whose
//! navigation stops short is recorded where it stood and flagged beyond 0.3 m; a robot still
//! rolling is waited for, and one that never stops fails that landmark alone; a cancel stops
//! the capture after the image in hand. (The CLI's runs on the simulator and over ROS 2 are in
//! the root package's `cli_landmarks.rs` and `ros2_e2e.rs`.)

use bumble_agent::capture::{self, Event, Plan, Settle, Stop, Target};
use bumble_core::{BackendError, Observation, Outcome, PrimitiveCall, RobotBackend};
use bumble_geom::Pose2;
use bumble_sim::{SimBackend, SimOptions};
use std::cell::Cell;
use std::path::Path;
use std::time::Duration;

fn shipped() -> bumble_bundle::Bundle {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    bumble_bundle::Bundle::load(&root).unwrap_or_else(|r| panic!("{}", r.human()))
}

fn sim(bundle: &bumble_bundle::Bundle) -> SimBackend {
    let opts = SimOptions {
        start_landmark: Some("corridor_w_1".into()),
        random_obstacles: false,
        ..SimOptions::default()
    };
    bumble_sim::build(bundle, "b1", "default", 1, opts)
        .expect("sim")
        .backend
}

fn targets(bundle: &bumble_bundle::Bundle, dir: &Path, ids: &[&str]) -> Vec<Target> {
    let b = &bundle.buildings["b1"];
    ids.iter()
        .map(|id| {
            let l = b
                .config
                .landmarks
                .iter()
                .find(|l| l.id.value == *id)
                .expect("landmark");
            let [x, y, yaw] = l.pose.value;
            Target {
                id: id.to_string(),
                floor: l.floor.value,
                pose: Some(Pose2::new(x, y, yaw)),
                image: dir.join(format!("{id}.png")),
                image_rel: format!("landmarks/{id}.png"),
            }
        })
        .collect()
}

fn quick() -> Settle {
    Settle {
        gap: Duration::from_millis(10),
        timeout: Duration::from_secs(1),
        ..Settle::default()
    }
}

/// The simulator's robot, whose navigation ends `short_m` before the goal (a costmap keeping
/// it off an obstacle the map lacks): it really stands there, and its camera sees from there.
struct StopsShort {
    inner: SimBackend,
    short_m: f64,
}

impl RobotBackend for StopsShort {
    fn label(&self) -> String {
        self.inner.label()
    }
    fn observe(&mut self) -> Result<Observation, BackendError> {
        self.inner.observe()
    }
    fn execute(&mut self, call: &PrimitiveCall) -> Outcome {
        match call {
            PrimitiveCall::NavigateToPose {
                landmark: _,
                floor,
                pose,
            } => self.inner.execute(&PrimitiveCall::NavigateToPose {
                landmark: None,
                floor: *floor,
                pose: pose.moved(std::f64::consts::PI, self.short_m),
            }),
            other => self.inner.execute(other),
        }
    }
}

#[test]
fn a_robot_that_stops_short_is_recorded_where_it_stood_and_flagged() {
    let bundle = shipped();
    let tmp = tempfile::tempdir().expect("tmp");
    let mut robot = StopsShort {
        inner: sim(&bundle),
        short_m: 0.5,
    };
    let never = || false;
    let plan = Plan {
        targets: targets(&bundle, tmp.path(), &["corridor_m_1"]),
        overwrite: false,
        settle: quick(),
        log_path: tmp.path().join("capture.json"),
        cancel: &never,
    };
    let sum = capture::capture(&mut robot, &plan, &mut |_| {});
    assert_eq!(sum.captured, ["corridor_m_1"], "{sum:?}");
    assert_eq!(sum.far, ["corridor_m_1"]);
    let log = capture::CaptureLog::load(&plan.log_path).expect("log");
    let r = &log.landmarks["corridor_m_1"];
    assert!((r.off_m - 0.5).abs() < 0.02, "{r:?}");
    assert!(r.off_deg.abs() < 0.5, "{r:?}");
    assert!(r.is_far());
    assert_eq!(r.landmark_pose, Some([15.0, 8.2, 0.0]));
    assert!(tmp.path().join("corridor_m_1.png").exists());
}

/// The simulator's robot whose reported pose still changes for its first looks after a goal
/// (a base coasting to a stop) by `step_m` each: after the n-th goal for `after_goal[n]` looks
/// (`u32::MAX`: it never stops).
struct Rolling {
    inner: SimBackend,
    rolling: Cell<u32>,
    after_goal: std::collections::VecDeque<u32>,
    step_m: f64,
}

impl RobotBackend for Rolling {
    fn label(&self) -> String {
        self.inner.label()
    }
    fn observe(&mut self) -> Result<Observation, BackendError> {
        let mut o = self.inner.observe()?;
        let left = self.rolling.get();
        if left > 0 {
            self.rolling.set(left - 1);
            o.frame.base_pose.x_m += self.step_m * f64::from(left % 1000);
        }
        Ok(o)
    }
    fn execute(&mut self, call: &PrimitiveCall) -> Outcome {
        self.rolling.set(self.after_goal.pop_front().unwrap_or(0));
        self.inner.execute(call)
    }
}

#[test]
fn a_rolling_robot_is_waited_for_and_one_that_never_stops_fails_alone() {
    let bundle = shipped();
    let mut robot = Rolling {
        inner: sim(&bundle),
        rolling: Cell::new(4),
        after_goal: [u32::MAX, 5].into(),
        step_m: 0.05,
    };
    let never = || false;
    let shot = capture::settle(&mut robot, &quick(), &never).expect("settles");
    assert_eq!(robot.rolling.get(), 0, "every rolling look was waited out");
    assert!(
        (shot.frame.base_pose.x_m - 7.5).abs() < 1e-9,
        "{:?}",
        shot.frame.base_pose
    );

    // in a capture: the landmark where it never stops fails alone, the next one is taken
    let tmp = tempfile::tempdir().expect("tmp");
    let plan = Plan {
        targets: targets(&bundle, tmp.path(), &["corridor_w_1", "kitchen_1"]),
        overwrite: false,
        settle: quick(),
        log_path: tmp.path().join("capture.json"),
        cancel: &never,
    };
    let mut events = Vec::new();
    let sum = capture::capture(&mut robot, &plan, &mut |e| match e {
        Event::Failed { target, reason, .. } => {
            events.push(format!("{} failed: {reason}", target.id))
        }
        Event::Captured { target, .. } => events.push(format!("{} captured", target.id)),
        _ => {}
    });
    assert_eq!(events.len(), 2, "{events:?}");
    assert!(
        events[0].starts_with(
            "corridor_w_1 failed: not still and sharp within 1 s: the robot still moves"
        ),
        "{events:?}"
    );
    assert_eq!(events[1], "kitchen_1 captured");
    assert_eq!(sum.captured, ["kitchen_1"]);
    assert!(!tmp.path().join("corridor_w_1.png").exists());
    assert!(sum.stopped.is_none(), "{sum:?}");
}

#[test]
fn a_cancel_stops_after_the_image_in_hand() {
    let bundle = shipped();
    let tmp = tempfile::tempdir().expect("tmp");
    let mut robot = sim(&bundle);
    let images = Cell::new(0u32);
    let cancel = || images.get() >= 1;
    let plan = Plan {
        targets: targets(
            &bundle,
            tmp.path(),
            &["corridor_w_1", "kitchen_1", "lounge_1"],
        ),
        overwrite: false,
        settle: quick(),
        log_path: tmp.path().join("capture.json"),
        cancel: &cancel,
    };
    let sum = capture::capture(&mut robot, &plan, &mut |e| {
        if matches!(e, Event::Captured { .. }) {
            images.set(images.get() + 1);
        }
    });
    assert_eq!(sum.captured, ["corridor_w_1"]);
    assert_eq!(sum.stopped, Some(Stop::Cancelled));
    assert!(!tmp.path().join("kitchen_1.png").exists());
    let log = capture::CaptureLog::load(&plan.log_path).expect("log");
    assert_eq!(log.landmarks.keys().collect::<Vec<_>>(), ["corridor_w_1"]);
}
