//! Every failure mode of the primitives, reached through observations and targets built from
//! perception segments, the way the decision loop drives the simulator.
mod common;

use bumble_core::{ButtonAction, FailureKind, Outcome, PrimitiveCall, RobotBackend, Side};
use bumble_geom::Pose2;
use bumble_sim::world::{ButtonKind, Thing};
use bumble_sim::{SimOptions, SimSet};

fn set_with(
    scene: &str,
    task: &str,
    start: &str,
) -> (tempfile::TempDir, bumble_bundle::Bundle, SimSet) {
    let dir = tempfile::tempdir().expect("tmp");
    let bundle = common::bundle_with_scene(dir.path(), scene);
    let set = SimSet::for_task(
        &bundle,
        task,
        1,
        SimOptions {
            start_landmark: Some(start.into()),
            ..SimOptions::default()
        },
    )
    .expect("sim");
    (dir, bundle, set)
}

/// The default scene with the random obstacle and door placements replaced by `extra` objects.
fn scene_with(objects: &str, door_closed: bool) -> String {
    let mut s = common::SCENE
        .replace("  - role: obstacle", "  - role: unused_obstacle")
        .replace(
            "count: [0, 1]\n    doors: [door_kitchen]",
            "count: [0, 0]\n    doors: [door_kitchen]",
        );
    s = s.replace("objects:\n", &format!("objects:\n{objects}"));
    if door_closed {
        s = s.replace("opens_with: left }", "opens_with: left, closed: true }");
    }
    s
}

fn goto(set: &mut SimSet, landmark: &str) -> Outcome {
    let (floor, pose) = {
        let sim = set.handle.lock();
        let l = sim.landmark(landmark).expect("landmark");
        (l.floor, l.pose)
    };
    set.backend.execute(&PrimitiveCall::NavigateToPose {
        landmark: Some(landmark.into()),
        floor,
        pose,
    })
}

fn assert_fail(o: &Outcome, kind: FailureKind, words: &str) {
    assert!(!o.success, "expected a failure, got {o:?}");
    assert_eq!(o.failure, Some(kind), "{o:?}");
    assert!(
        o.reason.as_deref().unwrap_or_default().contains(words),
        "reason {:?} lacks {words:?}",
        o.reason
    );
}

const CHAIR_WALL: &str = "  - { id: c1, category: chair, size_m: [0.5, 0.5, 0.9], floor: 1, at: [13.0, 4.4], tags: [pushable] }\n  - { id: c2, category: chair, size_m: [0.5, 0.5, 0.9], floor: 1, at: [13.0, 5.0], tags: [pushable] }\n  - { id: c3, category: chair, size_m: [0.5, 0.5, 0.9], floor: 1, at: [13.0, 5.6], tags: [pushable] }\n";

#[test]
fn chairs_across_the_corridor_block_the_path_and_the_robot_stops_facing_them() {
    let (_d, _b, mut set) = set_with(&scene_with(CHAIR_WALL, false), "t1_soda", "lobby_1");
    let o = goto(&mut set, "kitchen_1");
    assert_fail(&o, FailureKind::PathBlocked, "path blocked by an obstacle");
    let sim = set.handle.lock();
    let p = sim.robot.pose;
    let nearest = ["c1", "c2", "c3"]
        .iter()
        .map(|c| sim.object(c).expect("chair").distance_from(p.position()))
        .fold(f64::INFINITY, f64::min);
    assert!(
        (0.9..1.4).contains(&nearest),
        "stopped {nearest} m from the chairs"
    );
    assert!(
        p.yaw_rad.cos() > 0.8,
        "faces the chairs (east), yaw {}",
        p.yaw_rad
    );
    drop(sim);
    let obs = set.backend.observe().expect("observe");
    assert!(
        common::target_for(
            &mut set,
            &obs,
            "all objects",
            common::object(|o| o.category == "chair")
        )
        .is_some(),
        "the chairs are in view"
    );
}

#[test]
fn wet_floor_signs_block_the_path_and_perception_sees_them_as_grounded_sam_would() {
    let signs: String = [4.25, 4.75, 5.25, 5.75].iter().enumerate().map(|(i, y)| format!("  - {{ id: s{i}, category: wet_floor_sign, size_m: [0.3, 0.3, 0.6], floor: 1, at: [13.0, {y}], tags: [pushable, wet_floor_sign] }}\n")).collect();
    let (_d, _b, mut set) = set_with(&scene_with(&signs, false), "t1_soda", "lobby_1");
    assert_fail(
        &goto(&mut set, "kitchen_1"),
        FailureKind::PathBlocked,
        "path blocked by an obstacle",
    );
    let obs = set.backend.observe().expect("observe");
    let segs = bumble_core::Perception::segments(&mut set.perception, &obs.frame, "all objects")
        .expect("segments");
    // segments of the query, labelled with its phrase; no tag from ground truth (Grounded-SAM
    // reports none either), so nothing but the image tells the model it is a sign
    assert!(!segs.is_empty(), "the signs are in view");
    assert!(
        segs.iter()
            .all(|s| s.tags.is_empty() && s.label == "all objects"),
        "{:?}",
        segs.iter().map(|s| (&s.label, &s.tags)).collect::<Vec<_>>()
    );
}

#[test]
fn a_closed_door_blocks_opens_only_on_the_correct_side_then_the_way_is_free() {
    let (_d, _b, mut set) = set_with(&scene_with("", true), "t1_soda", "lobby_1");
    assert_fail(
        &goto(&mut set, "kitchen_1"),
        FailureKind::PathBlocked,
        "a closed door blocks the way",
    );
    assert_fail(
        &set.backend
            .execute(&PrimitiveCall::OpenDoor { side: Side::Right }),
        FailureKind::DoorNotOpened,
        "pushed on the hinge side",
    );
    let o = set
        .backend
        .execute(&PrimitiveCall::OpenDoor { side: Side::Left });
    assert!(o.success, "{o:?}");
    assert!(goto(&mut set, "kitchen_1").success);
    assert_fail(
        &set.backend
            .execute(&PrimitiveCall::OpenDoor { side: Side::Left }),
        FailureKind::DoorNotOpened,
        "no closed door",
    );
}

fn soda_target(set: &mut SimSet) -> Option<bumble_core::Target> {
    let obs = set.backend.observe().expect("observe");
    common::target_for(
        set,
        &obs,
        "all objects",
        common::object(|o| o.category == "soda_can"),
    )
}

#[test]
fn pick_fails_beyond_reach_then_succeeds_next_to_the_object() {
    let (_d, _b, mut set) = set_with(&scene_with("", false), "t1_soda", "kitchen_1");
    let t = soda_target(&mut set).expect("a can in view");
    assert_fail(
        &set.backend
            .execute(&PrimitiveCall::Pick { target: t.clone() }),
        FailureKind::OutOfReach,
        "beyond the arm's reach",
    );
    assert!(
        set.backend
            .execute(&PrimitiveCall::NavigateNear { target: t })
            .success
    );
    let t = soda_target(&mut set).expect("the can in view up close");
    let o = set
        .backend
        .execute(&PrimitiveCall::Pick { target: t.clone() });
    assert!(o.success, "{o:?}");
    assert!(set.handle.lock().robot.holding.is_some());
    assert_fail(
        &set.backend.execute(&PrimitiveCall::Pick { target: t }),
        FailureKind::InvalidCall,
        "already holds",
    );
}

#[test]
fn pick_fails_on_nan_depth() {
    let dir = tempfile::tempdir().expect("tmp");
    let bundle = common::bundle_with_scene(dir.path(), &scene_with("", false));
    let mut set = SimSet::for_task(
        &bundle,
        "t1_soda",
        1,
        SimOptions {
            start_landmark: Some("kitchen_1".into()),
            nan_depth_prob: Some(0.5),
            ..SimOptions::default()
        },
    )
    .expect("sim");
    // navigate_near needs the target's depth, as on a robot: refused where it is all NaN, done
    // from a frame where it is valid
    let (mut refused, mut near) = (false, false);
    for _ in 0..200 {
        let Some(t) = soda_target(&mut set) else {
            continue;
        };
        if t.valid_points == 0 && !refused {
            let o = set
                .backend
                .execute(&PrimitiveCall::NavigateNear { target: t });
            assert_fail(
                &o,
                FailureKind::DepthInvalid,
                "depth under the target is invalid",
            );
            assert_eq!(o.details["depth_invalid"], true, "{o:?}");
            refused = true;
        } else if t.valid_points > 0 && !near {
            let o = set
                .backend
                .execute(&PrimitiveCall::NavigateNear { target: t });
            assert!(o.success, "{o:?}");
            near = true;
        }
        if refused && near {
            break;
        }
    }
    assert!(refused && near, "refused {refused}, near {near}");
    for _ in 0..200 {
        let Some(t) = soda_target(&mut set) else {
            continue;
        };
        if t.invalid_points > t.valid_points {
            assert_fail(
                &set.backend.execute(&PrimitiveCall::Pick { target: t }),
                FailureKind::DepthInvalid,
                "depth NaN",
            );
            return;
        }
    }
    panic!("no frame put the NaN region over the can");
}

#[test]
fn pick_fails_on_a_chair_and_push_into_a_wall_is_a_recorded_failure() {
    let (_d, _b, mut set) = set_with(&scene_with("", false), "t1_chairs", "reception_1");
    let obs = set.backend.observe().expect("observe");
    let chair = |set: &mut SimSet, obs| {
        common::target_for(
            set,
            obs,
            "all objects",
            common::object(|o| o.id == "chair_a"),
        )
        .expect("chair_a in view")
    };
    let t = chair(&mut set, &obs);
    assert_fail(
        &set.backend
            .execute(&PrimitiveCall::Pick { target: t.clone() }),
        FailureKind::NotGraspable,
        "cannot be picked up",
    );
    // chair_a at (6.2, 1.8); the south wall is at y = 0.1: pushing south 3 m hits it
    let o = set.backend.execute(&PrimitiveCall::Push {
        target: t,
        direction: "left".into(),
        direction_map: [0.0, -1.0],
        distance_m: 3.0,
    });
    assert_fail(&o, FailureKind::PushBlocked, "hit a wall");
    assert!(o.details.contains_key("contact_xy"));
    let y = set.handle.lock().object("chair_a").expect("chair").pose.y_m;
    assert!(
        (0.3..0.45).contains(&y),
        "the chair stopped at the wall, y = {y}"
    );
    // face it again: pushing it into the robot stops at the robot, a free push moves it by the step
    set.handle.lock().robot.pose = Pose2::new(6.2, 1.7, -std::f64::consts::FRAC_PI_2);
    let obs = set.backend.observe().expect("observe");
    let t = chair(&mut set, &obs);
    let o = set.backend.execute(&PrimitiveCall::Push {
        target: t.clone(),
        direction: "backward".into(),
        direction_map: [0.0, 1.0],
        distance_m: 1.0,
    });
    assert_fail(&o, FailureKind::PushBlocked, "hit the robot");
    let x = set.handle.lock().object("chair_a").expect("chair").pose.x_m;
    let o = set.backend.execute(&PrimitiveCall::Push {
        target: t,
        direction: "left".into(),
        direction_map: [1.0, 0.0],
        distance_m: 0.5,
    });
    assert!(o.success, "{o:?}");
    let x2 = set.handle.lock().object("chair_a").expect("chair").pose.x_m;
    assert!((x2 - x - 0.5).abs() < 1e-6, "{x} -> {x2}");
}

#[test]
fn move_base_into_a_wall_collides() {
    let (_d, _b, mut set) = set_with(&scene_with("", false), "t1_soda", "elevator_1");
    let mut last = None;
    for _ in 0..8 {
        let o = set.backend.execute(&PrimitiveCall::MoveBaseRelative {
            direction: "backward".into(),
            dx_m: -0.3,
            dy_m: 0.0,
        });
        if !o.success {
            last = Some(o);
            break;
        }
    }
    let o = last.expect("the corridor wall behind within 8 steps");
    assert_fail(&o, FailureKind::Collision, "would hit a wall");
}

fn button(set: &mut SimSet, want: ButtonKind) -> Option<bumble_core::Target> {
    let obs = set.backend.observe().expect("observe");
    common::target_for(
        set,
        &obs,
        "buttons",
        move |t, sim| matches!(t, Thing::Button(b) if sim.buttons[b].kind == want),
    )
}

#[test]
fn elevator_buttons_call_ride_and_a_wrong_button_goes_to_the_wrong_floor() {
    let (_d, _b, mut set) = set_with(&scene_with("", false), "t1_marker_sky", "elevator_1");
    let up = button(&mut set, ButtonKind::Call { up: true })
        .expect("up button in view at the elevator landmark");
    assert_fail(
        &set.backend.execute(&PrimitiveCall::PressButton {
            target: up.clone(),
            action: ButtonAction::Ride,
        }),
        FailureKind::ElevatorState,
        "not inside the elevator",
    );
    // from too far away
    set.handle.lock().robot.pose = Pose2::new(2.2, 4.3, std::f64::consts::FRAC_PI_2);
    let far = button(&mut set, ButtonKind::Call { up: true }).expect("up button in view");
    assert_fail(
        &set.backend.execute(&PrimitiveCall::PressButton {
            target: far,
            action: ButtonAction::Call,
        }),
        FailureKind::OutOfReach,
        "m away",
    );
    set.handle.lock().robot.pose = Pose2::new(2.2, 4.8, std::f64::consts::FRAC_PI_2);
    let up = button(&mut set, ButtonKind::Call { up: true }).expect("up button");
    assert!(
        set.backend
            .execute(&PrimitiveCall::PressButton {
                target: up,
                action: ButtonAction::Call
            })
            .success
    );
    assert_eq!(set.handle.lock().robot.in_elevator.as_deref(), Some("main"));
    // the task wants floor 2; pressing 3 takes the robot to floor 3
    let three =
        button(&mut set, ButtonKind::Cab { floor: 3 }).expect("cab button 3 in view from the cab");
    let o = set.backend.execute(&PrimitiveCall::PressButton {
        target: three,
        action: ButtonAction::Ride,
    });
    assert!(o.success, "{o:?}");
    let sim = set.handle.lock();
    assert_eq!((sim.robot.floor, sim.robot.in_elevator.clone()), (3, None));
    assert_eq!(
        sim.robot_state().nearest_landmark.as_deref(),
        Some("elevator_3")
    );
}

#[test]
fn navigation_to_another_floor_and_lidar_dropout_fail_with_reasons() {
    let dir = tempfile::tempdir().expect("tmp");
    let bundle = common::bundle_with_scene(dir.path(), &scene_with("", false));
    let mut set = SimSet::for_task(
        &bundle,
        "t1_soda",
        1,
        SimOptions {
            start_landmark: Some("lobby_1".into()),
            lidar_dropout_prob: Some(1.0),
            ..SimOptions::default()
        },
    )
    .expect("sim");
    assert_fail(
        &goto(&mut set, "office_2"),
        FailureKind::WrongFloor,
        "take the elevator",
    );
    assert_fail(
        &goto(&mut set, "kitchen_1"),
        FailureKind::SensorFault,
        "lidar dropout",
    );
    assert_eq!(
        set.handle.lock().robot_state().nearest_landmark.as_deref(),
        Some("lobby_1")
    );
}

#[test]
fn a_target_from_a_forgotten_frame_is_an_invalid_call() {
    let (_d, _b, mut set) = set_with(&scene_with("", false), "t1_soda", "kitchen_1");
    let t = soda_target(&mut set).expect("can");
    for _ in 0..10 {
        set.backend.observe().expect("observe");
    }
    assert_fail(
        &set.backend.execute(&PrimitiveCall::Pick { target: t }),
        FailureKind::InvalidCall,
        "no longer available",
    );
}

#[test]
fn set_state_needs_the_robot_near_the_landmark_its_key_names() {
    let (_d, _b, mut set) = set_with(&scene_with("", false), "t1_soda", "lobby_1");
    let switch = |set: &mut SimSet, key: &str| {
        set.backend.execute(&PrimitiveCall::SetState {
            key: key.into(),
            value: "off".into(),
        })
    };
    // kitchen_1 is 6.8 m from the lobby
    assert_fail(
        &switch(&mut set, "light.kitchen_1"),
        FailureKind::OutOfReach,
        "is changed at kitchen_1",
    );
    assert_eq!(
        set.handle
            .lock()
            .state
            .get("light.kitchen_1")
            .map(String::as_str),
        Some("on"),
        "a refused switch changes nothing"
    );
    // a landmark of another floor
    assert_fail(
        &switch(&mut set, "light.office_2"),
        FailureKind::WrongFloor,
        "on floor 2",
    );
    // a key that names no landmark has no place
    assert!(switch(&mut set, "machine.coffee").success);
    // at the landmark it works
    assert!(goto(&mut set, "kitchen_1").success);
    let o = switch(&mut set, "light.kitchen_1");
    assert!(o.success, "{o:?}");
    assert_eq!(
        set.handle
            .lock()
            .state
            .get("light.kitchen_1")
            .map(String::as_str),
        Some("off")
    );
}

/// Free-text queries (the `no_som` variant's answers) find buttons by their words: `up`, `2`,
/// `button 3`, not only objects by category and label.
#[test]
fn free_text_queries_find_buttons_by_their_words() {
    let (_d, _b, mut set) = set_with(&scene_with("", false), "t1_marker_sky", "elevator_1");
    let top = |set: &mut SimSet, q: &str| -> Option<ButtonKind> {
        let obs = set.backend.observe().expect("observe");
        let sim = set.handle.lock();
        let found = sim
            .segments_with_instances(obs.frame.seq, q)
            .expect("segments");
        match sim.thing(found.first()?.0)? {
            Thing::Button(b) => Some(sim.buttons[b].kind),
            _ => None,
        }
    };
    for q in ["up", "the up button", "elevator call button up"] {
        assert_eq!(top(&mut set, q), Some(ButtonKind::Call { up: true }), "{q}");
    }
    let up = button(&mut set, ButtonKind::Call { up: true }).expect("up button");
    assert!(
        set.backend
            .execute(&PrimitiveCall::PressButton {
                target: up,
                action: ButtonAction::Call
            })
            .success
    );
    for (q, floor) in [("2", 2), ("button 3", 3), ("the button for floor 1", 1)] {
        assert_eq!(top(&mut set, q), Some(ButtonKind::Cab { floor }), "{q}");
    }
    // words nothing carries find nothing
    assert_eq!(top(&mut set, "giraffe"), None);
}
