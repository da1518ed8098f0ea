//! Landmark images and views render; set BUMBLE_SIM_PNG_DIR to keep the PNGs for a look.
mod common;
use bumble_core::{PrimitiveCall, RobotBackend};
use bumble_sim::SimOptions;

fn keep(name: &str, img: &image::RgbImage) {
    if let Ok(dir) = std::env::var("BUMBLE_SIM_PNG_DIR") {
        img.save(format!("{dir}/{name}.png")).expect("save");
    }
}

#[test]
fn landmark_images_and_views_render() {
    let dir = tempfile::tempdir().expect("tmp");
    let bundle = common::bundle(dir.path());
    let paths = bumble_sim::render_landmark_images(&bundle, "t1").expect("landmarks");
    assert_eq!(paths.len(), 8);
    for p in &paths {
        let img = image::open(p).expect("png").to_rgb8();
        assert_eq!(img.dimensions(), (640, 480));
        keep(
            &format!(
                "landmark_{}",
                p.file_stem().expect("test data").to_string_lossy()
            ),
            &img,
        );
    }
    let (img, out) = bumble_sim::render_view(
        &bundle,
        "t1",
        None,
        1,
        Some("elevator_1"),
        SimOptions::default(),
    )
    .expect("view");
    assert!(
        out.depth_m.iter().all(|d| d.is_finite() && *d > 0.0),
        "every pixel sees a wall, floor or thing"
    );
    keep("view_elevator_1", &img);
    // up close to the can: the printed label is readable
    let mut set = bumble_sim::SimSet::for_task(
        &bundle,
        "t1_soda",
        1,
        SimOptions {
            start_landmark: Some("kitchen_1".into()),
            ..SimOptions::default()
        },
    )
    .expect("sim");
    let obs = set.backend.observe().expect("observe");
    let t = common::target_for(
        &mut set,
        &obs,
        "all objects",
        common::object(|o| o.attributes.get("diet").is_some_and(|d| d == "true")),
    )
    .expect("diet can");
    assert!(
        set.backend
            .execute(&PrimitiveCall::NavigateNear { target: t })
            .success
    );
    let obs = set.backend.observe().expect("observe");
    keep(
        "closeup_can",
        &image::RgbImage::from_raw(640, 480, obs.frame.rgb.to_vec()).expect("img"),
    );
    // inside the cab
    {
        let mut sim = set.handle.lock();
        sim.robot.pose = sim.elevators[0].stops[&1].cab;
    }
    let obs = set.backend.observe().expect("observe");
    keep(
        "cab",
        &image::RgbImage::from_raw(640, 480, obs.frame.rgb.to_vec()).expect("img"),
    );
}

#[test]
fn the_instance_only_render_gives_the_full_renders_ids_from_every_landmark() {
    let dir = tempfile::tempdir().expect("tmp");
    let bundle = common::bundle(dir.path());
    let set =
        bumble_sim::SimSet::for_task(&bundle, "t1_soda", 1, SimOptions::default()).expect("sim");
    let mut sim = set.handle.lock();
    let views: Vec<(i32, bumble_geom::Pose2)> =
        sim.landmarks().iter().map(|l| (l.floor, l.pose)).collect();
    assert!(views.len() >= 8, "the test building has its landmarks");
    let mut things_seen = 0;
    for (floor, pose) in views {
        let full = sim.render_at(floor, pose).expect("render");
        let ids = sim.instances_at(floor, pose).expect("instances");
        assert_eq!(
            ids, full.instance,
            "instances from {pose:?} on floor {floor}"
        );
        if ids.iter().any(|&i| i > bumble_sim::render::INSTANCE_WALL) {
            things_seen += 1;
        }
    }
    assert!(
        things_seen > 0,
        "some view shows a thing, not only walls and floor"
    );
}

#[test]
fn a_simulator_in_a_shared_world_sees_what_one_with_its_own_world_sees() {
    let dir = tempfile::tempdir().expect("tmp");
    let bundle = common::bundle(dir.path());
    let b = bundle.building("t1").expect("building");
    let world = std::sync::Arc::new(
        bumble_world::BuildingWorld::from_bundle(b, bundle.manifest.robot.footprint_radius_m)
            .expect("world"),
    );
    let opts = || SimOptions {
        start_landmark: Some("kitchen_1".into()),
        ..SimOptions::default()
    };
    let mut own = bumble_sim::SimSet::for_task(&bundle, "t1_soda", 3, opts()).expect("sim");
    let mut shared = bumble_sim::SimSet::for_task_in(&bundle, world.clone(), "t1_soda", 3, opts())
        .expect("sim in world");
    let mut again = bumble_sim::SimSet::for_task_in(&bundle, world, "t1_soda", 3, opts())
        .expect("second sim in the same world");
    let a = own.backend.observe().expect("observe");
    let b = shared.backend.observe().expect("observe");
    let c = again.backend.observe().expect("observe");
    assert_eq!(a.frame.rgb, b.frame.rgb);
    assert_eq!(a.frame.rgb, c.frame.rgb);
    assert_eq!(format!("{:?}", a.state), format!("{:?}", b.state));
}

#[test]
fn segment_masks_are_exactly_their_pixels_and_ocr_reads_only_legible_text() {
    // perception builds masks a run of pixels at a time: each segment's mask must be exactly
    // the pixels of its thing in the frame's instance buffer; the OCR engine reads exactly the
    // printed texts drawn large enough and enough in view, each with the box of its ink
    let dir = tempfile::tempdir().expect("tmp");
    let bundle = common::bundle(dir.path());
    let set =
        bumble_sim::SimSet::for_task(&bundle, "t1_soda", 1, SimOptions::default()).expect("sim");
    let mut sim = set.handle.lock();
    let views: Vec<(i32, bumble_geom::Pose2)> =
        sim.landmarks().iter().map(|l| (l.floor, l.pose)).collect();
    let (mut segments, mut read, mut illegible) = (0, 0, 0);
    for (floor, pose) in views {
        sim.robot.floor = floor;
        sim.robot.pose = pose;
        let obs = sim.observe().expect("observe");
        let stored = sim.stored_frame(obs.frame.seq).expect("stored").clone();
        for query in ["all objects", "buttons", "door", "diet soda can"] {
            for (id, seg) in sim
                .segments_with_instances(obs.frame.seq, query)
                .expect("segments")
            {
                let want: Vec<bool> = stored.instance.iter().map(|&i| i == id).collect();
                let got: Vec<bool> = (0..stored.instance.len() as u32)
                    .map(|i| seg.mask.get(i % 640, i / 640))
                    .collect();
                assert_eq!(got, want, "mask of {id} for `{query}` from {pose:?}");
                assert_eq!(seg.mask.count(), want.iter().filter(|&&b| b).count());
                // the label is the query's phrase, whatever the thing is
                assert_eq!(seg.label, query, "label of {id} for `{query}`");
                segments += 1;
            }
        }
        let readings = sim.read_text(&obs.frame).expect("ocr");
        for r in &readings {
            let drawn = stored
                .texts
                .iter()
                .find(|t| t.bbox == Some(r.bbox) && t.text == r.text)
                .unwrap_or_else(|| panic!("{r:?} was not printed in the frame from {pose:?}"));
            assert!(drawn.legible(), "{drawn:?} read although illegible");
            assert!(drawn.font_px >= bumble_sim::render::LEGIBLE_TEXT_PX);
            assert!((0.0..=1.0).contains(&r.score));
        }
        for t in stored.texts.iter() {
            let is_text = t.text.chars().any(char::is_alphanumeric);
            if is_text && t.legible() {
                assert!(
                    readings
                        .iter()
                        .any(|r| r.text == t.text && Some(r.bbox) == t.bbox),
                    "{t:?} is legible but was not read"
                );
            } else if is_text && t.ink_px > 0 {
                illegible += 1;
                assert!(
                    !readings.iter().any(|r| Some(r.bbox) == t.bbox),
                    "{t:?} is not legible but was read"
                );
            }
        }
        read += readings.len();
    }
    assert!(segments >= 5, "{segments} segments compared");
    assert!(read > 0, "some view shows legible text");
    assert!(
        illegible > 0,
        "some view shows text too small or hidden to read"
    );
}
