//! Real robot maps as building floors: the Willow Garage office (gmapping, 0.10 m) and Nav2's
//! depot (0.05 m), planned across between two landmarks far apart in free space.
#![allow(clippy::unwrap_used, clippy::panic)]

use std::collections::VecDeque;
use std::path::{Path, PathBuf};

use bumble_geom::{Cell, InflatedMap};
use bumble_world::{BuildingWorld, Leg, render_map};

fn maps() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/maps")
}

/// The two cells of the largest free component of `m` that lie furthest apart along x + y.
fn far_apart(m: &InflatedMap) -> ([f64; 2], [f64; 2]) {
    let g = m.grid();
    let (w, h) = (g.width(), g.height());
    let mut comp = vec![u32::MAX; (w * h) as usize];
    let mut best: (usize, Vec<Cell>) = (0, Vec::new());
    for start in 0..w * h {
        let c0 = Cell {
            x: start % w,
            y: start / w,
        };
        if comp[start as usize] != u32::MAX || m.is_blocked(c0) {
            continue;
        }
        let mut cells = Vec::new();
        let mut q = VecDeque::from([c0]);
        comp[start as usize] = start;
        while let Some(c) = q.pop_front() {
            cells.push(c);
            for (dx, dy) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
                let (nx, ny) = (i64::from(c.x) + dx, i64::from(c.y) + dy);
                if nx < 0 || ny < 0 || nx >= i64::from(w) || ny >= i64::from(h) {
                    continue;
                }
                let n = Cell {
                    x: nx as u32,
                    y: ny as u32,
                };
                let i = (n.y * w + n.x) as usize;
                if comp[i] == u32::MAX && !m.is_blocked(n) {
                    comp[i] = start;
                    q.push_back(n);
                }
            }
        }
        if cells.len() > best.0 {
            best = (cells.len(), cells);
        }
    }
    let key = |c: &&Cell| c.x + c.y;
    let a = best.1.iter().min_by_key(key).unwrap();
    let b = best.1.iter().max_by_key(key).unwrap();
    let (pa, pb) = (g.cell_to_world(*a), g.cell_to_world(*b));
    ([pa.x, pa.y], [pb.x, pb.y])
}

#[test]
fn willow_and_depot_floors_plan_across_far_apart_landmarks() {
    let willow = maps().join("willow/willow-2010-02-18-0.10.yaml");
    let depot = maps().join("nav2-depot/depot.yaml");
    // Landmark poses come from the maps themselves: first load the floors with no landmarks.
    let probe = format!(
        "name: real\nfloors:\n  - {{ id: 1, map: {} }}\n  - {{ id: 2, map: {} }}\n",
        willow.display(),
        depot.display()
    );
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("building.yaml"), &probe).unwrap();
    let w0 = BuildingWorld::load_dir(tmp.path(), 0.3).unwrap();
    let f1 = w0.floor(1).unwrap();
    assert_eq!((f1.grid.width(), f1.grid.height()), (566, 608));
    let (a1, b1) = far_apart(&w0.floor(1).unwrap().inflated);
    let (a2, b2) = far_apart(&w0.floor(2).unwrap().inflated);
    let straight1 = (b1[0] - a1[0]).hypot(b1[1] - a1[1]);
    let straight2 = (b2[0] - a2[0]).hypot(b2[1] - a2[1]);
    assert!(
        straight1 > 30.0,
        "willow landmarks only {straight1:.1} m apart"
    );
    assert!(
        straight2 > 10.0,
        "depot landmarks only {straight2:.1} m apart"
    );

    let text = format!(
        "{probe}landmarks:
  - {{ id: w_a, floor: 1, pose: [{}, {}, 0.0], image: a.png }}
  - {{ id: w_b, floor: 1, pose: [{}, {}, 0.0], image: b.png, elevator: e }}
  - {{ id: d_a, floor: 2, pose: [{}, {}, 0.0], image: c.png, elevator: e }}
  - {{ id: d_b, floor: 2, pose: [{}, {}, 0.0], image: d.png }}
edges:
  - {{ from: w_a, to: w_b }}
  - {{ from: w_b, to: d_a, via: e }}
  - {{ from: d_a, to: d_b }}
elevators:
  - {{ id: e, stops: [{{ floor: 1, cab: [{}, {}, 0.0], door: [0.0, 0.0] }}, {{ floor: 2, cab: [{}, {}, 0.0], door: [0.0, 0.0] }}] }}
",
        a1[0], a1[1], b1[0], b1[1], a2[0], a2[1], b2[0], b2[1], b1[0], b1[1], a2[0], a2[1]
    );
    std::fs::write(tmp.path().join("building.yaml"), text).unwrap();
    let w = BuildingWorld::load_dir(tmp.path(), 0.3).unwrap();
    assert!(
        w.edges().all(|e| e.is_usable()),
        "an edge of the real maps has no path"
    );
    let r = w.route("w_a", "d_b").unwrap();
    assert_eq!(r.legs.len(), 3, "{:#?}", r.legs);
    let Leg::Walk {
        length_m: l1,
        path: p1,
        ..
    } = &r.legs[0]
    else {
        panic!()
    };
    let Leg::Walk { length_m: l2, .. } = &r.legs[2] else {
        panic!()
    };
    // A real office: the path winds, so it is at least the straight line and not absurdly longer.
    assert!(
        *l1 >= straight1 - 0.2 && *l1 < 4.0 * straight1,
        "willow {l1:.1} m vs {straight1:.1} m"
    );
    assert!(
        *l2 >= straight2 - 0.2 && *l2 < 4.0 * straight2,
        "depot {l2:.1} m vs {straight2:.1} m"
    );
    // every vertex of the path is in a free cell of the inflated map
    let inf = &w.floor(1).unwrap().inflated;
    for p in p1 {
        let c = inf.grid().world_to_cell(p[0], p[1]).unwrap();
        assert!(!inf.is_blocked(c), "path vertex {p:?} is blocked");
    }
    eprintln!(
        "willow: {straight1:.1} m apart, walked {l1:.1} m; depot: {straight2:.1} m apart, walked {l2:.1} m"
    );
    let img = render_map(&w, 1, Some(&r));
    assert!(img.width() >= 800);
}
