//! Camera geometry tests: frames, projection round trips, masks, back-projection, approach poses.
use bumble_geom::approach::approach_pose;
use bumble_geom::map::{FREE, OCCUPIED};
use bumble_geom::mask::PixelBox;
use bumble_geom::nalgebra::{Point2, Point3};
use bumble_geom::{
    Camera, HeadMount, InflatedMap, Intrinsics, Mask, OccupancyGrid, Overlay, Pose2,
};
use rand::{Rng, SeedableRng};

fn cam(tilt_rad: f64, pan_rad: f64) -> Camera {
    Camera {
        intrinsics: Intrinsics {
            width: 64,
            height: 48,
            fx: 50.0,
            fy: 52.0,
            cx: 31.5,
            cy: 24.25,
        },
        mount: HeadMount {
            height_m: 1.2,
            pan_rad,
            tilt_rad,
        }
        .into(),
    }
}

#[test]
fn level_camera_looks_along_base_x() {
    let c = cam(0.0, 0.0);
    let p = c
        .project_base(Point3::new(3.0, 0.0, 1.2))
        .expect("in front");
    assert!((p.x - 31.5).abs() < 1e-9 && (p.y - 24.25).abs() < 1e-9);
    let left = c.project_base(Point3::new(3.0, 0.5, 1.2)).expect("left");
    assert!(left.x < 31.5, "base +y is image left");
    let low = c.project_base(Point3::new(3.0, 0.0, 0.0)).expect("low");
    assert!(low.y > 24.25, "floor is image down");
    assert_eq!(c.project_base(Point3::new(-1.0, 0.0, 1.2)), None, "behind");
    // tilt down 90°: optical axis points at the floor
    let down = cam(std::f64::consts::FRAC_PI_2, 0.0);
    let p = down
        .project_base(Point3::new(0.0, 0.0, 0.0))
        .expect("below");
    assert!((p.x - 31.5).abs() < 1e-6 && (p.y - 24.25).abs() < 1e-6);
    // pan left 90°: base +y straight ahead
    let panned = cam(0.0, std::f64::consts::FRAC_PI_2);
    let p = panned
        .project_base(Point3::new(0.0, 2.0, 1.2))
        .expect("left ahead");
    assert!((p.x - 31.5).abs() < 1e-6);
}

#[test]
fn project_then_back_project_recovers_points() {
    let c = cam(0.4, -0.3);
    let base = Pose2::new(4.0, -2.0, 2.1);
    let (w, h) = (c.intrinsics.width, c.intrinsics.height);
    // render a depth image of a sloped plane in front of the robot
    let mut depth = vec![f32::NAN; (w * h) as usize];
    let cam_map = c.camera_in_map(base);
    let mut truth = Vec::new();
    for v in 0..h {
        for u in 0..w {
            let z = 2.0 + 0.01 * f64::from(u) + 0.02 * f64::from(v);
            let pc = c
                .intrinsics
                .back_project(f64::from(u) + 0.5, f64::from(v) + 0.5, z);
            depth[(v * w + u) as usize] = z as f32;
            truth.push(cam_map * pc);
        }
    }
    depth[5] = 0.0;
    depth[6] = f32::INFINITY;
    let mask = Mask::from_box(
        w,
        h,
        PixelBox {
            x_min: 0,
            y_min: 0,
            x_max: 20,
            y_max: 10,
        },
    );
    let bp = c.back_project(base, &depth, &mask).expect("bp");
    assert_eq!(
        (bp.total, bp.invalid, bp.points_map.len()),
        (21 * 11, 2, 21 * 11 - 2)
    );
    for p in &bp.points_map {
        let px = c.project_map(base, *p).expect("visible");
        let (u, v) = (px.x.floor() as u32, px.y.floor() as u32);
        assert!(
            (px.x - (f64::from(u) + 0.5)).abs() < 1e-4
                && (px.y - (f64::from(v) + 0.5)).abs() < 1e-4
        );
        let t = truth[(v * w + u) as usize];
        assert!((t - p).norm() < 1e-5, "{t} vs {p}");
    }
    for (pb, pm) in bp.points_base.iter().zip(&bp.points_map) {
        let back = base.to_isometry3() * pb;
        assert!((back - pm).norm() < 1e-9);
    }
    let cb = bp.centroid_base().expect("centroid");
    assert!((bp.centroid_distance_m().expect("d") - cb.x.hypot(cb.y)).abs() < 1e-12);
    assert!(bp.nearest_distance_m().expect("near") <= bp.centroid_distance_m().expect("d") + 1e-9);
    assert!(bp.centroid_map().is_some());
}

/// Any mount (here 30 cm ahead of and 10 cm beside the base axis, tilted, panned and rolled):
/// a point seen by the camera back-projects to where it is, and its distance to the robot is
/// measured from the base's axis, not from the camera. A pan/tilt head is the same mount as
/// its transform.
#[test]
fn an_offset_rolled_camera_back_projects_and_measures_from_the_base() {
    use bumble_geom::Mount;
    use bumble_geom::nalgebra::{Isometry3, Translation3, UnitQuaternion};
    let head = HeadMount {
        height_m: 0.0,
        pan_rad: 0.2,
        tilt_rad: 0.5,
    };
    let mut iso = head.camera_in_base()
        * Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.4),
        );
    iso.translation = Translation3::new(0.3, -0.1, 1.1);
    let c = Camera {
        intrinsics: cam(0.0, 0.0).intrinsics,
        mount: Mount::new(iso).expect("finite"),
    };
    let base = Pose2::new(1.0, 2.0, 0.7);
    // a point 1.5 m ahead of the base, 0.2 m left, on the floor
    let p_base = Point3::new(1.5, 0.2, 0.0);
    let p_map = base.to_isometry3() * p_base;
    let px = c.project_map(base, p_map).expect("in view");
    let z = (c.camera_in_map(base).inverse() * p_map).z;
    let (w, h) = (c.intrinsics.width, c.intrinsics.height);
    let (u, v) = (px.x.floor() as u32, px.y.floor() as u32);
    // the depth that pixel's centre ray meets the floor at
    let ray = c
        .intrinsics
        .back_project(f64::from(u) + 0.5, f64::from(v) + 0.5, 1.0);
    let ray_map = c.camera_in_map(base) * ray - c.camera_in_map(base).translation.vector;
    let origin = c.camera_in_map(base).translation.vector;
    let t = -origin.z / ray_map.z;
    let mut depth = vec![f32::NAN; (w * h) as usize];
    depth[(v * w + u) as usize] = t as f32;
    let mut mask = Mask::new(w, h);
    mask.set(u, v, true);
    let bp = c.back_project(base, &depth, &mask).expect("bp");
    let got = bp.points_map[0];
    assert!(got.z.abs() < 1e-5, "on the floor: {got}");
    // within the footprint of one pixel of the point
    assert!((got - p_map).norm() < 0.03, "{got} vs {p_map} (z {z})");
    let d = bp.nearest_distance_m().expect("distance");
    let b = bp.points_base[0];
    assert!((d - b.x.hypot(b.y)).abs() < 1e-12);
    assert!((d - p_base.x.hypot(p_base.y)).abs() < 0.03, "{d}");
    // the camera sits 0.3 m ahead: its own distance to the point is shorter
    let from_camera = (b.x - 0.3).hypot(b.y + 0.1);
    assert!(d - from_camera > 0.2, "{d} vs {from_camera}");
    // a head is its transform
    let as_head = Camera {
        intrinsics: c.intrinsics,
        mount: head.into(),
    };
    assert_eq!(as_head.mount.camera_in_base(), head.camera_in_base());
    assert_eq!(as_head.mount.height_m(), 0.0);
    assert!(
        Mount::new(Isometry3::from_parts(
            Translation3::new(0.0, f64::INFINITY, 0.0),
            UnitQuaternion::identity()
        ))
        .is_err()
    );
}

#[test]
fn back_projection_counts_all_invalid_and_rejects_bad_input() {
    let c = cam(0.0, 0.0);
    let n = (64 * 48) as usize;
    let depth = vec![f32::NAN; n];
    let mut mask = Mask::new(64, 48);
    mask.set(3, 4, true);
    mask.set(63, 47, true);
    let bp = c.back_project(Pose2::default(), &depth, &mask).expect("bp");
    assert_eq!((bp.total, bp.invalid), (2, 2));
    assert_eq!(bp.centroid_map(), None);
    assert_eq!(bp.nearest_distance_m(), None);
    assert!(
        c.back_project(Pose2::default(), &depth[1..], &mask)
            .is_err()
    );
    assert!(
        c.back_project(Pose2::new(f64::NAN, 0.0, 0.0), &depth, &mask)
            .is_err()
    );
    assert!(
        c.back_project(Pose2::default(), &depth, &Mask::new(3, 3))
            .is_err()
    );
    let mut bad = c;
    bad.intrinsics.width = 0;
    assert!(
        bad.back_project(Pose2::default(), &[], &Mask::new(0, 48))
            .is_err()
    );
    assert_eq!(
        c.project_map(Pose2::new(0.0, f64::NAN, 0.0), Point3::new(1.0, 0.0, 0.0)),
        None
    );
}

#[test]
fn mask_bitset_basics() {
    let mut m = Mask::new(70, 3);
    assert!(m.is_empty() && m.bbox().is_none());
    m.set(69, 0, true);
    m.set(2, 2, true);
    m.set(2, 2, true);
    m.set(100, 1, true); // ignored
    assert_eq!(m.count(), 2);
    assert_eq!(m.iter().collect::<Vec<_>>(), vec![(69, 0), (2, 2)]);
    assert_eq!(
        m.bbox(),
        Some(PixelBox {
            x_min: 2,
            y_min: 0,
            x_max: 69,
            y_max: 2
        })
    );
    m.set(69, 0, false);
    assert_eq!(m.count(), 1);
    assert!(Mask::from_bools(2, 2, &[true, false, true]).is_err());
    let b = Mask::from_bools(2, 2, &[true, false, false, true]).expect("mask");
    assert!(b.get(0, 0) && b.get(1, 1) && !b.get(1, 0) && !b.get(5, 5));
}

#[test]
fn mask_walks_only_its_rows_and_agrees_with_a_full_scan() {
    // pixels set every way (set, runs, boxes, bools), some cleared again: the walk, the box and
    // equality agree with a scan of every pixel
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    for case in 0..60 {
        // narrow masks put several rows in one word, wide ones one row across many
        let (w, h) = [(97u32, 61u32), (5, 40), (200, 9)][case % 3];
        let mut m = Mask::new(w, h);
        for _ in 0..rng.random_range(0..6) {
            let start = rng.random_range(0..(w * h) as usize);
            m.fill_run(start, rng.random_range(0..300));
        }
        for _ in 0..rng.random_range(0..20) {
            let (x, y) = (rng.random_range(0..w + 3), rng.random_range(0..h + 3));
            m.set(x, y, rng.random_bool(0.7));
        }
        let scan: Vec<(u32, u32)> = (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .filter(|&(x, y)| m.get(x, y))
            .collect();
        assert_eq!(m.iter().collect::<Vec<_>>(), scan, "case {case}");
        assert_eq!(m.count(), scan.len(), "case {case}");
        let bbox = (!scan.is_empty()).then(|| PixelBox {
            x_min: scan.iter().map(|p| p.0).min().unwrap_or(0),
            y_min: scan[0].1,
            x_max: scan.iter().map(|p| p.0).max().unwrap_or(0),
            y_max: scan[scan.len() - 1].1,
        });
        assert_eq!(m.bbox(), bbox, "case {case}");
        let sums = (
            scan.len(),
            scan.iter().map(|p| u64::from(p.0)).sum::<u64>(),
            scan.iter().map(|p| u64::from(p.1)).sum::<u64>(),
        );
        assert_eq!(m.pixel_sums(), sums, "case {case}");
        let bools: Vec<bool> = (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .map(|(x, y)| m.get(x, y))
            .collect();
        assert_eq!(
            Mask::from_bools(w, h, &bools).expect("mask"),
            m,
            "case {case}"
        );
    }
    let (w, h) = (97u32, 61u32);
    let b = PixelBox {
        x_min: 90,
        y_min: 59,
        x_max: 200,
        y_max: 300,
    };
    let clipped = Mask::from_box(w, h, b);
    assert_eq!(clipped.count(), 7 * 2);
    assert_eq!(
        clipped.bbox(),
        Some(PixelBox {
            x_min: 90,
            y_min: 59,
            x_max: 96,
            y_max: 60
        })
    );
}

#[test]
fn a_mask_stores_only_its_rows_and_agrees_with_a_plain_bitmap() {
    // a mask made by any mix of operations, in any order (bottom-up grows the stored words at
    // the front), holds exactly the pixels a plain array of booleans does, and masks with the
    // same pixels are equal however their words were stored
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    for case in 0..80 {
        let (w, h) = [(97u32, 61u32), (5, 40), (200, 9), (640, 48), (1, 1)][case % 5];
        let n = (w * h) as usize;
        let mut m = Mask::new(w, h);
        let mut plain = vec![false; n];
        for _ in 0..rng.random_range(0..40) {
            match rng.random_range(0..4) {
                0 => {
                    let start = rng.random_range(0..n + 10);
                    let len = rng.random_range(0..200);
                    m.fill_run(start, len);
                    for p in plain.iter_mut().take((start + len).min(n)).skip(start) {
                        *p = true;
                    }
                }
                1 => {
                    // a column from the bottom up
                    let x = rng.random_range(0..w);
                    for y in (0..h).rev().step_by(rng.random_range(1..4)) {
                        m.set(x, y, true);
                        plain[(y * w + x) as usize] = true;
                    }
                }
                _ => {
                    let (x, y) = (rng.random_range(0..w + 2), rng.random_range(0..h + 2));
                    let v = rng.random_bool(0.6);
                    m.set(x, y, v);
                    if x < w && y < h {
                        plain[(y * w + x) as usize] = v;
                    }
                }
            }
        }
        for y in 0..h + 2 {
            for x in 0..w + 2 {
                let want = x < w && y < h && plain[(y * w + x) as usize];
                assert_eq!(m.get(x, y), want, "case {case} ({x}, {y})");
            }
        }
        assert_eq!(
            m.count(),
            plain.iter().filter(|&&p| p).count(),
            "case {case}"
        );
        let (first, words) = m.words();
        let mut from_words = vec![false; n];
        for (k, &word) in words.iter().enumerate() {
            for bit in 0..64 {
                if (word >> bit) & 1 == 1 {
                    from_words[(first + k) * 64 + bit] = true;
                }
            }
        }
        assert_eq!(from_words, plain, "case {case}: the stored words");
        let walked: Vec<(u32, u32)> = m.iter().collect();
        let want: Vec<(u32, u32)> = (0..n as u32)
            .filter(|&i| plain[i as usize])
            .map(|i| (i % w, i / w))
            .collect();
        assert_eq!(walked, want, "case {case}");
        // the same pixels set top-down (other stored words): equal; one pixel more: not
        let mut again = Mask::new(w, h);
        for &(x, y) in &want {
            again.set(x, y, true);
        }
        assert_eq!(again, m, "case {case}");
        if let Some(i) = plain.iter().position(|&p| !p) {
            again.set(i as u32 % w, i as u32 / w, true);
            assert_ne!(again, m, "case {case}");
        }
        // run lengths: alternating unset/set runs of the plain array, from an unset run
        let mut runs = vec![0u64];
        let mut cur = false;
        for &p in &plain {
            if p != cur {
                runs.push(0);
                cur = p;
            }
            *runs.last_mut().expect("a run") += 1;
        }
        assert_eq!(m.run_lengths(), runs, "case {case}: run lengths");
        assert_eq!(
            Mask::from_run_lengths(w, h, &runs).as_ref(),
            Ok(&m),
            "case {case}: decoded runs"
        );
        let mut short = runs.clone();
        *short.last_mut().expect("a run") += 1;
        assert!(
            Mask::from_run_lengths(w, h, &short).is_err(),
            "case {case}: too many pixels"
        );
        // the nearest set pixel of a random point: the plain array's, by brute force
        let (px, py) = (
            rng.random_range(-3.0..f64::from(w) + 3.0),
            rng.random_range(-3.0..f64::from(h) + 3.0),
        );
        let brute = want.iter().copied().min_by(|a, b| {
            let d = |q: &(u32, u32)| (f64::from(q.0) - px).powi(2) + (f64::from(q.1) - py).powi(2);
            d(a).total_cmp(&d(b))
        });
        let got = m.nearest_pixel(px, py);
        match (got, brute) {
            (Some(g), Some(b)) => {
                let d =
                    |q: (u32, u32)| (f64::from(q.0) - px).powi(2) + (f64::from(q.1) - py).powi(2);
                assert!(
                    m.get(g.0, g.1) && d(g) <= d(b) + 0.5 + 1e-9,
                    "case {case}: {g:?} vs {b:?}"
                );
            }
            (None, None) => {}
            other => panic!("case {case}: {other:?}"),
        }
    }
}

#[test]
fn approach_pose_is_free_near_the_object_and_faces_it() {
    let mut g = OccupancyGrid::filled(60, 60, 0.05, Pose2::default(), FREE).expect("g");
    // a wall along x = 2.0 m
    for y in 0..60 {
        g.set(bumble_geom::Cell { x: 40, y }, OCCUPIED);
    }
    let m = InflatedMap::new(&g, 0.25).expect("m");
    // object: a 0.2 m box against the wall at (1.85, 1.5)
    let pts: Vec<Point3<f64>> = (0..10)
        .flat_map(|i| {
            (0..10).map(move |j| {
                Point3::new(1.75 + 0.02 * f64::from(i), 1.4 + 0.02 * f64::from(j), 0.3)
            })
        })
        .collect();
    let pose = approach_pose(&m, &[], &pts, Point2::new(0.3, 1.5), 0.8).expect("pose");
    let cell = g.world_to_cell(pose.x_m, pose.y_m).expect("on map");
    assert!(!m.is_blocked(cell));
    assert!(
        pose.x_m < 1.75,
        "on the robot's side of the object, not behind the wall: {pose:?}"
    );
    let d = pts
        .iter()
        .map(|p| (p.x - pose.x_m).hypot(p.y - pose.y_m))
        .fold(f64::INFINITY, f64::min);
    assert!(
        (0.25 - 0.05..=0.8).contains(&d),
        "keeps the robot radius (to within a cell): {d}"
    );
    let to_obj = (1.5 - pose.y_m).atan2(1.84 - pose.x_m);
    assert!((pose.yaw_rad - to_obj).abs() < 0.2, "faces the object");
    // blocked by an overlay all around → None
    let ring = Overlay::disc("crowd", Point2::new(1.5, 1.5), 1.2);
    assert_eq!(
        approach_pose(&m, &[ring], &pts, Point2::new(0.3, 1.5), 0.8),
        None
    );
    assert_eq!(
        approach_pose(&m, &[], &[], Point2::new(0.3, 1.5), 0.8),
        None
    );
    assert_eq!(
        approach_pose(&m, &[], &pts, Point2::new(0.3, 1.5), f64::NAN),
        None
    );
}

#[test]
fn pose2_transforms_and_serde() {
    let p = Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2);
    let q = p.transform_point(Point2::new(1.0, 0.0));
    assert!((q.x - 1.0).abs() < 1e-12 && (q.y - 3.0).abs() < 1e-12);
    let back = p.inverse_transform_point(q);
    assert!((back.x - 1.0).abs() < 1e-12 && back.y.abs() < 1e-12);
    let m = p.moved(0.0, 2.0);
    assert!((m.y_m - 4.0).abs() < 1e-12);
    let json = serde_json::to_string(&p).expect("ser");
    assert_eq!(
        json,
        r#"{"x_m":1.0,"y_m":2.0,"yaw_rad":1.5707963267948966}"#
    );
    assert_eq!(serde_json::from_str::<Pose2>(&json).expect("de"), p);
    assert!(serde_json::from_str::<Pose2>(r#"{"x":1,"y_m":2,"yaw_rad":0}"#).is_err());
    let k = Intrinsics::from_hfov(640, 480, 1.2);
    assert!(k.validate().is_ok() && (k.cx - 320.0).abs() < 1e-12);
}

#[test]
fn depth_view_is_the_back_projection_checked_once() {
    let c = cam(0.3, 0.1);
    let base = Pose2::new(1.0, 2.0, 0.7);
    let (w, h) = (c.intrinsics.width, c.intrinsics.height);
    let mut depth = vec![1.5f32; (w * h) as usize];
    depth[0] = f32::NAN;
    depth[1] = -1.0;
    let view = c.depth_view(base, &depth).expect("view");
    assert_eq!((view.width(), view.height()), (w, h));
    assert_eq!(view.depth_at(0, 0), None, "NaN");
    assert_eq!(view.depth_at(1, 0), None, "negative");
    assert_eq!(view.depth_at(w, 0), None, "outside the image");
    assert_eq!(view.depth_at(0, h), None, "outside the image");
    assert_eq!(view.depth_at(2, 0), Some(1.5));
    let mut mask = Mask::new(w, h);
    mask.set(2, 0, true);
    mask.set(40, 30, true);
    let bp = c.back_project(base, &depth, &mask).expect("bp");
    let p = view.point(40, 30, 1.5);
    assert_eq!(
        (bp.points_camera[1], bp.points_base[1], bp.points_map[1]),
        (p.camera, p.base, p.map)
    );
    assert!((p.map - c.camera_in_map(base) * p.camera).norm() < 1e-12);
    assert!(view.check_mask(&mask).is_ok());
    assert!(view.check_mask(&Mask::new(w, h + 1)).is_err());
    assert!(c.depth_view(base, &depth[1..]).is_err());
    assert!(
        c.depth_view(Pose2::new(0.0, f64::INFINITY, 0.0), &depth)
            .is_err()
    );
}
