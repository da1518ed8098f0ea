//! Determinism of scene instantiation and rendering, perception against the instance buffer,
//! and the success predicates.
mod common;

use bumble_bundle::model::{ObjectFilter, Predicate};
use bumble_core::{Perception, PrimitiveCall, RobotBackend, SuccessJudge};
use bumble_sim::world::Thing;
use bumble_sim::{Clutter, SimOptions, SimSet};
use std::collections::hash_map::DefaultHasher;
use std::hash::{Hash, Hasher};

fn fingerprint(set: &mut SimSet) -> (Vec<String>, u64) {
    let objs = set
        .handle
        .lock()
        .objects
        .iter()
        .map(|o| {
            format!(
                "{} {} {:.6} {:.6} {:?}",
                o.id, o.floor, o.pose.x_m, o.pose.y_m, o.on
            )
        })
        .collect();
    let obs = set.backend.observe().expect("observe");
    let mut h = DefaultHasher::new();
    obs.frame.rgb.hash(&mut h);
    obs.frame
        .depth_m
        .iter()
        .for_each(|d| d.to_bits().hash(&mut h));
    (objs, h.finish())
}

#[test]
fn same_seed_same_scene_and_frames_other_seeds_differ() {
    let dir = tempfile::tempdir().expect("tmp");
    let bundle = common::bundle(dir.path());
    let opts = || SimOptions {
        start_landmark: Some("kitchen_1".into()),
        ..SimOptions::default()
    };
    let a = fingerprint(&mut SimSet::for_task(&bundle, "t1_soda", 7, opts()).expect("sim"));
    let b = fingerprint(&mut SimSet::for_task(&bundle, "t1_soda", 7, opts()).expect("sim"));
    assert_eq!(a, b);
    let others: Vec<_> = (1..=4)
        .map(|s| fingerprint(&mut SimSet::for_task(&bundle, "t1_soda", s, opts()).expect("sim")).0)
        .collect();
    assert!(others.iter().any(|o| *o != a.0), "seeds change the scene");
}

#[test]
fn clutter_knob_sets_the_distractor_count() {
    let dir = tempfile::tempdir().expect("tmp");
    let bundle = common::bundle(dir.path());
    for (clutter, range) in [(Clutter::Few, 5..=10), (Clutter::Many, 20..=25)] {
        for seed in 1..=3 {
            let set = SimSet::for_task(
                &bundle,
                "t1_soda",
                seed,
                SimOptions {
                    clutter: Some(clutter),
                    ..SimOptions::default()
                },
            )
            .expect("sim");
            let n = set
                .handle
                .lock()
                .objects
                .iter()
                .filter(|o| o.role == "distractors")
                .count();
            // a full table top may take fewer than drawn, never more
            assert!(
                n <= *range.end() && n >= 5.min(*range.start()),
                "{clutter:?} seed {seed}: {n}"
            );
        }
    }
}

#[test]
fn a_clutter_level_puts_its_distractors_where_the_tasks_objects_are_and_changes_nothing_else() {
    let dir = tempfile::tempdir().expect("tmp");
    let bundle = common::bundle(dir.path());
    let scene_of = |level: Option<Clutter>, seed: u64| {
        let set = SimSet::for_task(
            &bundle,
            "t1_soda",
            seed,
            SimOptions {
                clutter: level,
                ..SimOptions::default()
            },
        )
        .expect("sim");
        let sim = set.handle.lock();
        let others: Vec<String> = sim
            .objects
            .iter()
            .filter(|o| o.role != "distractors")
            .map(|o| format!("{} {:.6} {:.6}", o.id, o.pose.x_m, o.pose.y_m))
            .collect();
        let distractors: Vec<(String, Option<String>)> = sim
            .objects
            .iter()
            .filter(|o| o.role == "distractors")
            .map(|o| (o.id.clone(), o.on.clone()))
            .collect();
        let targets: Vec<Option<String>> = sim
            .objects
            .iter()
            .filter(|o| {
                o.category == "soda_can"
                    && o.attributes.get("diet").map(String::as_str) == Some("true")
            })
            .map(|o| o.on.clone())
            .collect();
        let doors: Vec<bool> = sim.doors.iter().map(|d| d.closed).collect();
        (others, distractors, targets, doors, sim.robot.pose)
    };
    for seed in 1..=3 {
        let default = scene_of(None, seed);
        for level in [Clutter::None, Clutter::Few, Clutter::Many] {
            let got = scene_of(Some(level), seed);
            // every other object, door and the start are the scene's own at every level
            assert_eq!(got.0, default.0, "{level:?} seed {seed}");
            assert_eq!(got.3, default.3, "{level:?} seed {seed}");
            assert_eq!(got.4, default.4, "{level:?} seed {seed}");
            let (lo, hi) = level.range();
            let n = got.1.len() as u32;
            assert!(n <= hi, "{level:?} seed {seed}: {n}");
            // the fixture's one kitchen table is small: it may fill before the level's count
            assert!(n >= lo.min(5), "{level:?} seed {seed}: {n}");
            // on the furniture the task's diet sodas stand on (the only surface near them)
            for (id, on) in &got.1 {
                assert!(
                    got.2.contains(on),
                    "{level:?} seed {seed}: {id} on {on:?}, the targets on {:?}",
                    got.2
                );
            }
        }
    }
}

#[test]
fn nan_depth_makes_each_objects_depth_invalid_with_its_probability_in_every_frame() {
    let dir = tempfile::tempdir().expect("tmp");
    let bundle = common::bundle(dir.path());
    for (p, lo, hi) in [(0.0, 0.0, 0.0), (0.5, 0.3, 0.7), (1.0, 1.0, 1.0)] {
        let mut set = SimSet::for_task(
            &bundle,
            "t1_soda",
            1,
            SimOptions {
                start_landmark: Some("kitchen_1".into()),
                nan_depth_prob: Some(p),
                ..SimOptions::default()
            },
        )
        .expect("sim");
        let (mut seen, mut invalid) = (0usize, 0usize);
        for _ in 0..12 {
            let obs = set.backend.observe().expect("observe");
            let segs = set
                .perception
                .segments(&obs.frame, "all objects")
                .expect("segments");
            for p in bumble_perception::postprocess(&obs.frame, segs, None) {
                seen += 1;
                // an object's depth is all there or all gone, never a patch of the frame
                assert!(
                    p.invalid_fraction() == 0.0 || p.invalid_fraction() == 1.0,
                    "{}",
                    p.invalid_fraction()
                );
                invalid += usize::from(p.distance_m.is_none());
            }
        }
        assert!(seen >= 12, "objects in view: {seen}");
        let share = invalid as f64 / seen as f64;
        assert!(
            (lo..=hi).contains(&share),
            "p {p}: {invalid}/{seen} invalid"
        );
    }
}

#[test]
fn segments_are_the_instance_buffer_and_carry_no_privileged_labels() {
    let dir = tempfile::tempdir().expect("tmp");
    let bundle = common::bundle(dir.path());
    let mut set = SimSet::for_task(
        &bundle,
        "t1_soda",
        2,
        SimOptions {
            start_landmark: Some("kitchen_1".into()),
            clutter: Some(Clutter::Many),
            ..SimOptions::default()
        },
    )
    .expect("sim");
    let obs = set.backend.observe().expect("observe");
    let segs = set
        .perception
        .segments(&obs.frame, "all objects")
        .expect("segments");
    assert!(segs.len() >= 5, "{} segments", segs.len());
    let sim = set.handle.lock();
    let f = sim.stored_frame(obs.frame.seq).expect("frame");
    for s in &segs {
        // what Grounded-SAM returns: no tags, a score, the query phrase as the label
        assert!(s.tags.is_empty(), "{:?}", s.tags);
        assert!((0.8..=0.95).contains(&s.score));
        let (x, y) = s.mask.iter().next().expect("pixel");
        let id = f.instance[y as usize * 640 + x as usize];
        let Some(Thing::Object(i)) = sim.thing(id) else {
            panic!("segment of a non-object")
        };
        // the phrase the detector matched, as written in the query: never the category, label
        // or id of what it shows
        assert_eq!(s.label, "all objects");
        assert_ne!(s.label, sim.objects[i].id);
        // the mask is exactly that instance's pixels
        let n = f.instance.iter().filter(|&&i| i == id).count();
        assert_eq!(n, s.mask.count());
        assert!(
            s.mask
                .iter()
                .all(|(x, y)| f.instance[y as usize * 640 + x as usize] == id)
        );
        let b = s.mask.bbox().expect("bbox");
        assert_eq!(b, s.bbox);
    }
    drop(sim);
    assert!(
        set.perception
            .segments(&obs.frame, "door")
            .expect("doors")
            .is_empty(),
        "no door in the kitchen view"
    );
    let mut stale = obs.frame.clone();
    stale.seq = 999;
    assert!(set.perception.segments(&stale, "all objects").is_err());
}

#[test]
fn predicates_judge_sim_state() {
    let dir = tempfile::tempdir().expect("tmp");
    let bundle = common::bundle(dir.path());
    let mut set = SimSet::for_task(
        &bundle,
        "t1_soda",
        1,
        SimOptions {
            start_landmark: Some("kitchen_1".into()),
            ..SimOptions::default()
        },
    )
    .expect("sim");
    let j = set.judge.judge();
    assert!(!j.success && j.detail.contains("holding nothing"), "{j:?}");
    let judge = |p: Predicate, set: &SimSet| bumble_sim::judge::evaluate(&p, &set.handle.lock());
    let at = |l: &str| Predicate::RobotAt {
        landmark: l.into(),
        within_m: 0.5,
    };
    assert!(judge(at("kitchen_1"), &set).success);
    assert!(!judge(at("lobby_1"), &set).success);
    assert!(judge(Predicate::AnyOf(vec![at("lobby_1"), at("kitchen_1")]), &set).success);
    assert!(!judge(Predicate::AllOf(vec![at("lobby_1"), at("kitchen_1")]), &set).success);
    let state = Predicate::State {
        key: "light.kitchen_1".into(),
        value: "off".into(),
    };
    assert!(!judge(state.clone(), &set).success);
    assert!(
        set.backend
            .execute(&PrimitiveCall::SetState {
                key: "light.kitchen_1".into(),
                value: "off".into()
            })
            .success
    );
    assert!(judge(state, &set).success);
    let chairs = ObjectFilter {
        category: Some("chair".into()),
        attributes: [("area".to_string(), "reception".to_string())].into(),
        ..ObjectFilter::default()
    };
    let aligned = Predicate::Aligned {
        filter: chairs.clone(),
        tolerance_m: 0.3,
        min_gap_m: 0.5,
    };
    assert!(
        !judge(aligned.clone(), &set).success,
        "the fixture's chairs start scattered"
    );
    {
        let mut sim = set.handle.lock();
        for (i, o) in sim
            .objects
            .iter_mut()
            .filter(|o| o.attributes.get("area").is_some_and(|a| a == "reception"))
            .enumerate()
        {
            o.pose.x_m = 4.0 + i as f64;
            o.pose.y_m = 2.0;
        }
    }
    assert!(judge(aligned, &set).success);
    let near = Predicate::ObjectsNear {
        filter: chairs,
        landmark: "reception_1".into(),
        within_m: 4.0,
        min_count: 3,
    };
    assert!(judge(near, &set).success);
    let by_prefix = ObjectFilter {
        object: Some("diet".into()),
        ..ObjectFilter::default()
    };
    assert!(
        !set.handle
            .lock()
            .objects
            .iter()
            .any(|o| bumble_sim::judge::matches(&by_prefix, o)),
        "a prefix matches only whole pool ids"
    );
}
