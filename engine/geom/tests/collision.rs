//! Collision tests: footprint vs map and overlays, push sweeps.
use bumble_geom::collision::{footprint_collision, sweep_push};
use bumble_geom::map::{FREE, OCCUPIED, UNKNOWN};
use bumble_geom::nalgebra::Point2;
use bumble_geom::{Cell, Footprint, Obstacle, OccupancyGrid, Overlay, Pose2, PushOutcome};

/// 10 m x 10 m room at 0.1 m, wall along x = 8.0..8.1 m.
fn room() -> OccupancyGrid {
    let mut g = OccupancyGrid::filled(100, 100, 0.1, Pose2::default(), FREE).expect("g");
    for y in 0..100 {
        g.set(Cell { x: 80, y }, OCCUPIED);
    }
    g
}

#[test]
fn footprint_feasible_or_colliding_with_map_or_overlay() {
    let g = room();
    let robot = Footprint::Circle { radius_m: 0.3 };
    assert_eq!(
        footprint_collision(&g, &[], &robot, Pose2::new(5.0, 5.0, 0.0)).expect("ok"),
        None
    );
    let c = footprint_collision(&g, &[], &robot, Pose2::new(7.8, 5.0, 0.0))
        .expect("ok")
        .expect("wall");
    assert_eq!(c.with, Obstacle::Map);
    assert!(
        (c.point.x - 8.0).abs() < 0.02 && (c.point.y - 5.0).abs() < 0.05,
        "{:?}",
        c.point
    );
    let chair = Overlay::disc("chair", Point2::new(5.5, 5.0), 0.25);
    let c = footprint_collision(
        &g,
        std::slice::from_ref(&chair),
        &robot,
        Pose2::new(5.0, 5.0, 0.0),
    )
    .expect("ok")
    .expect("chair");
    assert_eq!(c.with, Obstacle::Overlay("chair".into()));
    // rectangle rotated to fit between chair and wall
    let rect = Footprint::Rectangle {
        half_x_m: 0.5,
        half_y_m: 0.1,
    };
    assert!(
        footprint_collision(&g, &[], &rect, Pose2::new(7.55, 5.0, 0.0))
            .expect("ok")
            .is_some()
    );
    assert!(
        footprint_collision(
            &g,
            &[],
            &rect,
            Pose2::new(7.55, 5.0, std::f64::consts::FRAC_PI_2)
        )
        .expect("ok")
        .is_none()
    );
    // a door segment
    let door = Overlay::segment("door", Point2::new(2.0, 4.0), Point2::new(2.0, 6.0));
    let c = footprint_collision(&g, &[door], &robot, Pose2::new(2.2, 5.0, 0.0))
        .expect("ok")
        .expect("door");
    assert_eq!(c.with, Obstacle::Overlay("door".into()));
    // unknown and off-grid count as collisions
    let mut u = room();
    u.set(Cell { x: 50, y: 50 }, UNKNOWN);
    assert!(
        footprint_collision(&u, &[], &robot, Pose2::new(5.0, 5.0, 0.0))
            .expect("ok")
            .is_some()
    );
    assert!(
        footprint_collision(&g, &[], &robot, Pose2::new(0.1, 5.0, 0.0))
            .expect("ok")
            .is_some()
    );
    // bad input
    assert!(footprint_collision(&g, &[], &robot, Pose2::new(f64::NAN, 0.0, 0.0)).is_err());
    assert!(
        footprint_collision(
            &g,
            &[],
            &Footprint::Circle { radius_m: -1.0 },
            Pose2::new(5.0, 5.0, 0.0)
        )
        .is_err()
    );
    assert!(
        footprint_collision(
            &g,
            &[],
            &Footprint::Polygon {
                vertices: vec![Point2::new(0.0, 0.0)]
            },
            Pose2::new(5.0, 5.0, 0.0)
        )
        .is_err()
    );
}

#[test]
fn push_into_wall_stops_at_contact() {
    let g = room();
    let obj = Footprint::Circle { radius_m: 0.2 };
    match sweep_push(&g, &[], &obj, Pose2::new(6.0, 5.0, 0.0), 0.0, 3.0).expect("sweep") {
        PushOutcome::Hit {
            travelled_m,
            contact,
        } => {
            assert!((travelled_m - 1.8).abs() < 1e-3, "{travelled_m}");
            assert_eq!(contact.with, Obstacle::Map);
            assert!(
                (contact.point.x - 8.0).abs() < 1e-3 && (contact.point.y - 5.0).abs() < 1e-3,
                "{:?}",
                contact.point
            );
        }
        o => panic!("expected wall hit, got {o:?}"),
    }
}

#[test]
fn push_into_other_object_reports_its_id() {
    let g = room();
    let obj = Footprint::Rectangle {
        half_x_m: 0.2,
        half_y_m: 0.2,
    };
    let other = Overlay::from_footprint(
        "box_2",
        &Footprint::Rectangle {
            half_x_m: 0.3,
            half_y_m: 0.3,
        },
        Pose2::new(3.0, 5.0, 0.3),
    );
    let bin = Overlay::disc("bin", Point2::new(5.0, 2.0), 0.2);
    let out = sweep_push(
        &g,
        &[bin, other],
        &obj,
        Pose2::new(5.0, 5.0, 0.0),
        std::f64::consts::PI,
        2.5,
    )
    .expect("sweep");
    match out {
        PushOutcome::Hit {
            travelled_m,
            contact,
        } => {
            assert_eq!(contact.with, Obstacle::Overlay("box_2".into()));
            // box_2 rotated 0.3 rad: its rightmost extent is 3.0 + 0.3(cos+sin)
            let reach = 3.0 + 0.3 * (0.3f64.cos() + 0.3f64.sin());
            assert!(
                travelled_m > 0.5 && travelled_m < 5.0 - 0.2 - 3.0,
                "{travelled_m}"
            );
            assert!(contact.point.x <= reach + 1e-3);
        }
        o => panic!("expected object hit, got {o:?}"),
    }
}

#[test]
fn free_push_and_start_in_collision() {
    let g = room();
    let obj = Footprint::Circle { radius_m: 0.2 };
    assert_eq!(
        sweep_push(
            &g,
            &[],
            &obj,
            Pose2::new(5.0, 5.0, 0.0),
            std::f64::consts::FRAC_PI_2,
            1.0
        )
        .expect("sweep"),
        PushOutcome::Free { travelled_m: 1.0 }
    );
    let overlap = Overlay::disc("cone", Point2::new(5.1, 5.0), 0.2);
    match sweep_push(&g, &[overlap], &obj, Pose2::new(5.0, 5.0, 0.0), 0.0, 1.0).expect("sweep") {
        PushOutcome::StartsInCollision(c) => assert_eq!(c.with, Obstacle::Overlay("cone".into())),
        o => panic!("{o:?}"),
    }
    match sweep_push(
        &g,
        &[],
        &obj,
        Pose2::new(7.9, 5.0, 0.0),
        std::f64::consts::PI,
        1.0,
    )
    .expect("sweep")
    {
        PushOutcome::StartsInCollision(c) => assert_eq!(c.with, Obstacle::Map),
        o => panic!("{o:?}"),
    }
    assert!(sweep_push(&g, &[], &obj, Pose2::new(5.0, 5.0, 0.0), f64::NAN, 1.0).is_err());
    assert!(sweep_push(&g, &[], &obj, Pose2::new(5.0, 5.0, 0.0), 0.0, -1.0).is_err());
    assert!(sweep_push(&g, &[], &obj, Pose2::new(5.0, 5.0, 0.0), 0.0, 1e9).is_err());
}
