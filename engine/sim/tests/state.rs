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
