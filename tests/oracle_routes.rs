//! One world: the oracle's itinerary between two landmarks is the route `bumble route` prints —
//! the same legs (walks with their paths, elevator rides) and the same lengths, for every pair of
//! landmarks of every shipped building, unreachable pairs included (the same reason).

mod common;
use common::{bumble, root};

fn bundle() -> bumble_bundle::Bundle {
    match bumble_bundle::Bundle::load(root()) {
        Ok(b) => b,
        Err(r) => panic!("{}", r.human()),
    }
}

fn oracle_of(bundle: &bumble_bundle::Bundle, building: &str) -> bumble_sim::SimSet {
    let scene = bundle.buildings[building]
        .scenes
        .keys()
        .next()
        .expect("a scene")
        .clone();
    bumble_sim::build(bundle, building, &scene, 1, Default::default()).expect("sim")
}

#[test]
fn oracle_itinerary_is_bumble_route_for_every_landmark_pair() {
    let bundle = bundle();
    let mut pairs = 0;
    for name in bundle.buildings.keys() {
        let world = bumble::commands::route::world_of(&bundle, name).expect("world");
        let set = oracle_of(&bundle, name);
        let ids: Vec<String> = world.landmarks().iter().map(|l| l.id.clone()).collect();
        for a in &ids {
            for b in &ids {
                let printed = bumble_world::route_report(&world, a, b);
                let oracle = set.oracle.itinerary(a, b);
                match (printed, oracle) {
                    (Ok(r), Ok(it)) => {
                        assert_eq!(r.legs, it.legs, "{name}: {a} → {b}");
                        assert_eq!(r.total_walk_m, it.total_walk_m, "{name}: {a} → {b}");
                    }
                    (Err(e), Err(f)) => assert_eq!(e, f, "{name}: {a} → {b}"),
                    (r, it) => panic!("{name}: {a} → {b}: route {r:?}, oracle {it:?}"),
                }
                pairs += 1;
            }
        }
    }
    assert!(pairs > 300, "{pairs} pairs");
}

/// The printed command itself (JSON) for the floor-changing pairs of the two-elevator building.
#[test]
fn oracle_itinerary_is_what_the_route_command_prints() {
    let bundle = bundle();
    let set = oracle_of(&bundle, "b3");
    let world = bumble::commands::route::world_of(&bundle, "b3").expect("world");
    let on = |f: i32| -> Vec<String> {
        world
            .landmarks()
            .iter()
            .filter(|l| l.floor == f)
            .map(|l| l.id.clone())
            .collect()
    };
    let (first, second) = (on(1), on(2));
    for (a, b) in [
        (first[0].clone(), second[second.len() - 1].clone()),
        (second[0].clone(), first[first.len() - 1].clone()),
        (
            first[first.len() / 2].clone(),
            second[second.len() / 2].clone(),
        ),
    ] {
        let out = bumble()
            .args(["route", "--building", "b3", "--from", &a, "--to", &b])
            .args(["--format", "json"])
            .output()
            .expect("run bumble route");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let printed: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
        let it = set.oracle.itinerary(&a, &b).expect("itinerary");
        assert_eq!(
            printed["legs"],
            serde_json::to_value(&it.legs).expect("legs"),
            "{a} → {b}"
        );
        assert_eq!(printed["total_walk_m"], it.total_walk_m, "{a} → {b}");
        assert_eq!(printed["elevator_rides"], 1, "{a} → {b}: {printed}");
    }
}
