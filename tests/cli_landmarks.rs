//! `bumble landmarks capture` on the simulator (`--robot sim`, no DDS): the images it takes
//! from each landmark's pose are the ones `bumble sim render-landmarks` renders, it resumes
//! (images there are skipped; `--landmark ID --overwrite` takes one again), records the poses
//! reached, `--here` adds a landmark to building.yaml keeping every line a person wrote, and
//! bad flags are usage errors that move nothing. The same capture over ROS 2, against `sim
//! serve --ros2`, is in `ros2_e2e.rs`.

mod common;

use common::{bumble, bundle_copy, image_diff};
use std::path::Path;

fn capture(bundle: &Path, args: &[&str]) -> (Option<i32>, String, String) {
    let o = bumble()
        .args(["landmarks", "capture", "--bundle"])
        .arg(bundle)
        .args(args)
        .output()
        .expect("run bumble");
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// b1's floor-1 landmarks whose images the tests take away.
const TAKEN: [&str; 3] = ["corridor_w_1", "kitchen_1", "elevator_1"];

#[test]
fn capture_on_the_simulator_writes_what_render_landmarks_renders_and_resumes() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (cap, reference) = (tmp.path().join("cap"), tmp.path().join("ref"));
    bundle_copy(&cap);
    bundle_copy(&reference);
    let o = bumble()
        .args(["sim", "render-landmarks", "--building", "b1", "--bundle"])
        .arg(&reference)
        .output()
        .expect("render-landmarks");
    assert!(o.status.success(), "{o:?}");
    let lm = |b: &Path, id: &str| b.join(format!("buildings.d/b1/landmarks/{id}.png"));
    for id in TAKEN {
        std::fs::remove_file(lm(&cap, id)).expect("remove");
    }

    let (code, out, err) = capture(
        &cap,
        &[
            "--robot",
            "sim",
            "--building",
            "b1",
            "--start",
            "corridor_w_1",
        ],
    );
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert!(out.contains("11 landmark(s) of b1 floor 1"), "{out}");
    assert!(
        out.contains("captured 3, skipped 8 (image there), failed 0"),
        "{out}"
    );
    for id in TAKEN {
        assert!(
            out.lines()
                .any(|l| l.contains(&format!("{id}: wrote landmarks/{id}.png"))),
            "a progress line for {id}: {out}"
        );
        // the simulator renders the same pixels from the same pose
        let d = image_diff(&lm(&cap, id), &lm(&reference, id));
        assert_eq!(d.max_abs, 0, "{id}: {d:?}");
    }
    let log: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(cap.join("buildings.d/b1/landmarks/capture.json")).expect("log"),
    )
    .expect("json");
    let recorded: Vec<&String> = log["landmarks"]
        .as_object()
        .expect("landmarks")
        .keys()
        .collect();
    assert_eq!(recorded, ["corridor_w_1", "elevator_1", "kitchen_1"]);
    let k = &log["landmarks"]["kitchen_1"];
    assert_eq!(k["landmark_pose"], serde_json::json!([9.6, 10.2, 1.372]));
    assert!(k["off_m"].as_f64().expect("off_m") < 1e-6, "{k}");
    assert_eq!(k["image"], "landmarks/kitchen_1.png");
    assert!(k["sharpness"].as_f64().expect("sharpness") > 10.0, "{k}");

    // resumed: nothing left to take
    let (code, out, _) = capture(
        &cap,
        &[
            "--robot",
            "sim",
            "--building",
            "b1",
            "--start",
            "corridor_w_1",
        ],
    );
    assert_eq!(code, Some(0), "{out}");
    assert!(out.contains("captured 0, skipped 11"), "{out}");
    assert!(
        out.contains("kitchen_1: skipped, landmarks/kitchen_1.png is there"),
        "{out}"
    );

    // one taken again, on purpose
    let before = std::fs::metadata(lm(&cap, "corridor_w_1"))
        .and_then(|m| m.modified())
        .expect("mtime");
    let (code, out, err) = capture(
        &cap,
        &[
            "--robot",
            "sim",
            "--building",
            "b1",
            "--start",
            "corridor_w_1",
            "--landmark",
            "kitchen_1",
            "--overwrite",
        ],
    );
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert!(
        out.contains("1 landmark(s)") && out.contains("captured 1, skipped 0"),
        "{out}"
    );
    let after = std::fs::metadata(lm(&cap, "corridor_w_1"))
        .and_then(|m| m.modified())
        .expect("mtime");
    assert_eq!(before, after, "the others are left alone");
    assert_eq!(
        image_diff(&lm(&cap, "kitchen_1"), &lm(&reference, "kitchen_1")).max_abs,
        0
    );
}

#[test]
fn here_adds_a_landmark_at_the_robots_pose_keeping_building_yaml_as_written() {
    let tmp = tempfile::tempdir().expect("tmp");
    let b = tmp.path().join("b");
    bundle_copy(&b);
    let yaml = b.join("buildings.d/b1/building.yaml");
    let before = std::fs::read_to_string(&yaml).expect("yaml");
    let (code, out, err) = capture(
        &b,
        &[
            "--robot",
            "sim",
            "--building",
            "b1",
            "--start",
            "reception_1",
            "--here",
            "front_desk_1",
            "--room",
            "reception",
        ],
    );
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert!(
        out.contains("front_desk_1: wrote landmarks/front_desk_1.png"),
        "{out}"
    );
    assert!(out.contains("added landmark front_desk_1"), "{out}");
    let after = std::fs::read_to_string(&yaml).expect("yaml");
    // the old text, every comment and line of it, with one line added after the last landmark
    let added: Vec<&str> = after
        .lines()
        .filter(|l| !before.lines().any(|o| o == *l))
        .collect();
    assert_eq!(
        added,
        [
            "  - { id: front_desk_1, floor: 1, pose: [5.5, 5.4, -1.571], image: landmarks/front_desk_1.png, room: reception }"
        ]
    );
    let without: Vec<&str> = after.lines().filter(|l| !added.contains(l)).collect();
    assert_eq!(without, before.lines().collect::<Vec<_>>());
    assert!(b.join("buildings.d/b1/landmarks/front_desk_1.png").exists());
    // the bundle still loads with the new landmark (lint: warnings at most)
    let lint = bumble().arg("lint").arg(&b).output().expect("lint");
    let said = String::from_utf8_lossy(&lint.stdout);
    assert_eq!(lint.status.code(), Some(0), "{said}");
    let route = bumble()
        .args([
            "route",
            "--building",
            "b1",
            "--from",
            "front_desk_1",
            "--to",
            "reception_1",
            "--bundle",
        ])
        .arg(&b)
        .output()
        .expect("route");
    // a new landmark has no edges yet: the route says so rather than failing on its id
    assert_ne!(route.status.code(), Some(2), "{route:?}");

    // the same id again is refused before the robot is asked anything
    let (code, _, err) = capture(
        &b,
        &[
            "--robot",
            "sim",
            "--building",
            "b1",
            "--start",
            "reception_1",
            "--here",
            "front_desk_1",
        ],
    );
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("already has that landmark")
            && err.contains("--landmark front_desk_1 --overwrite"),
        "{err}"
    );
}

#[test]
fn bad_flags_are_usage_errors_that_move_nothing() {
    let tmp = tempfile::tempdir().expect("tmp");
    let b = tmp.path().join("b");
    bundle_copy(&b);
    let cases: [(&[&str], &str); 5] = [
        (
            &[
                "--robot",
                "sim",
                "--building",
                "b1",
                "--start",
                "corridor_w",
            ],
            "--start `corridor_w` is not a landmark of building `b1`; did you mean `corridor_w_1`?",
        ),
        (
            &[
                "--robot",
                "sim",
                "--building",
                "b1",
                "--start",
                "corridor_w_1",
                "--landmark",
                "kitchen_2",
            ],
            "--landmark `kitchen_2` is on floor 2, the robot on floor 1",
        ),
        (
            &[
                "--robot",
                "sim",
                "--building",
                "b1",
                "--start",
                "corridor_w_1",
                "--landmark",
                "kichen_1",
            ],
            "did you mean `kitchen_1`?",
        ),
        (
            &[
                "--robot",
                "sim",
                "--building",
                "b1",
                "--start",
                "corridor_w_1",
                "--here",
                "9lives",
            ],
            "starts with `9`, not a letter",
        ),
        (
            &[
                "--robot",
                "ros",
                "--building",
                "b1",
                "--start",
                "corridor_w_1",
            ],
            "did you mean `ros2`",
        ),
    ];
    for (args, want) in cases {
        let (code, out, err) = capture(&b, args);
        assert_eq!(code, Some(2), "{args:?}: {out}\n{err}");
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(!out.contains("wrote"), "{args:?}: {out}");
    }
    assert!(!b.join("buildings.d/b1/landmarks/capture.json").exists());
}
