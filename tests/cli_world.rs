//! End-to-end tests of `bumble route`, `bumble map` and `bumble tasks` on the shipped buildings.

mod common;

use common::bumble;

#[test]
fn route_across_floors_as_json_and_text() {
    let out = bumble()
        .args([
            "route",
            "--building",
            "b1",
            "--from",
            "reception_1",
            "--to",
            "kitchen_2",
            "--format",
            "json",
        ])
        .output()
        .expect("run");
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    assert_eq!(v["floors"], serde_json::json!([1, 2]));
    assert_eq!(v["elevator_rides"], 1);
    let legs = v["legs"].as_array().expect("legs");
    assert_eq!(legs.len(), 3, "walk → ride → walk: {v}");
    assert!(v["total_walk_m"].as_f64().is_some_and(|m| m > 5.0));
    let text = bumble()
        .args([
            "route",
            "--building",
            "b1",
            "--from",
            "reception_1",
            "--to",
            "kitchen_2",
        ])
        .output()
        .expect("run");
    let s = String::from_utf8_lossy(&text.stdout);
    assert!(s.contains("ride") && s.contains("elevator main"), "{s}");
}

#[test]
fn route_errors_are_clear() {
    let out = bumble()
        .args([
            "route",
            "--building",
            "b1",
            "--from",
            "reception_1",
            "--to",
            "kitchen_9",
        ])
        .output()
        .expect("run");
    // an unknown landmark is a usage error (2), with the closest id; "no route" is 1
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("unknown landmark `kitchen_9`"), "{stderr}");
    assert!(stderr.contains("did you mean `kitchen_"), "{stderr}");
    let out = bumble()
        .args([
            "route",
            "--building",
            "b1",
            "--from",
            "reception_1",
            "--to",
            "kitchen_9",
            "--format",
            "json",
        ])
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(2));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(v["exit"], 2);
    assert!(
        v["error"]
            .as_str()
            .unwrap_or_default()
            .contains("kitchen_9")
    );
    let out = bumble()
        .args(["route", "--building", "b9", "--from", "a", "--to", "b"])
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("unknown building `b9`"), "{stderr}");
    assert!(stderr.contains("did you mean `b1`?"), "{stderr}");
    assert!(stderr.contains("known: b1, b2"), "{stderr}");
}

#[test]
fn map_renders_a_png_with_the_route() {
    let tmp = tempfile::tempdir().expect("tmp");
    let png = tmp.path().join("f1.png");
    let out = bumble()
        .args([
            "map",
            "--building",
            "b2",
            "--floor",
            "1",
            "--route",
            "reception_1,kitchen_1",
            "--out",
        ])
        .arg(&png)
        .output()
        .expect("run");
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let img = image::open(&png).expect("a PNG").to_rgb8();
    assert!(img.width() >= 800);
    let out = bumble()
        .args(["map", "--building", "b2", "--floor", "7", "--out"])
        .arg(&png)
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no floor 7"));
}

#[test]
fn tasks_lists_every_building() {
    let out = bumble()
        .args(["tasks", "--format", "json"])
        .output()
        .expect("run");
    let v: Vec<serde_json::Value> = serde_json::from_slice(&out.stdout).expect("json");
    for b in ["b1", "b2", "b3"] {
        assert!(
            v.iter().any(|t| t["building"] == b
                && t["id"].as_str().is_some_and(|id| id.ends_with("diet_soda"))),
            "{b}"
        );
    }
    let chairs = v
        .iter()
        .find(|t| t["id"] == "b1_chairs")
        .expect("chairs task in b1");
    assert_eq!(chairs["instructions"].as_array().map(Vec::len), Some(3));
}

/// Output that cannot be written is an error, never silent: to a full disk (`/dev/full`) the
/// command says so on stderr and exits 3; to a reader that closed the pipe (`| head`), quietly
/// and with the command's own code.
#[test]
fn output_that_cannot_be_written_is_an_error_and_a_closed_pipe_is_not() {
    let args = [
        "route",
        "--building",
        "b1",
        "--from",
        "reception_1",
        "--to",
        "kitchen_2",
    ];
    if let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") {
        let out = bumble().args(args).stdout(full).output().expect("run");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(3), "{err}");
        assert!(err.contains("writing to stdout failed"), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    let mut child = bumble()
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run");
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("wait");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert_eq!(err, "", "a closed pipe is no error");
}
