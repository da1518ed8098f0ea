//! Planner tests: correctness against Dijkstra (proptest), overlays, blockers, errors.
mod common;

use std::collections::BinaryHeap;

use bumble_geom::map::{FREE, OCCUPIED, UNKNOWN};
use bumble_geom::nalgebra::Point2;
use bumble_geom::{Cell, Endpoint, InflatedMap, OccupancyGrid, Overlay, PlanError, Planner, Pose2};
use proptest::prelude::*;

fn grid(rows: &[&str]) -> OccupancyGrid {
    // rows given top first, '#' occupied, '.' free, '?' unknown
    let h = rows.len() as u32;
    let w = rows[0].len() as u32;
    let mut data = vec![FREE; (w * h) as usize];
    for (r, row) in rows.iter().enumerate() {
        for (x, ch) in row.chars().enumerate() {
            let y = h as usize - 1 - r;
            data[y * w as usize + x] = match ch {
                '#' => OCCUPIED,
                '?' => UNKNOWN,
                _ => FREE,
            };
        }
    }
    OccupancyGrid::new(w, h, 1.0, Pose2::default(), data).expect("grid")
}

fn centre(x: u32, y: u32) -> Point2<f64> {
    Point2::new(f64::from(x) + 0.5, f64::from(y) + 0.5)
}

/// Reference Dijkstra with the same moves (8-connected, no corner cutting), f64 costs.
fn dijkstra(m: &InflatedMap, s: Cell, t: Cell) -> Option<f64> {
    dijkstra_with(m, s, t, |c| m.is_blocked(c))
}

/// [`dijkstra`] where `blocked` says which in-grid cells are closed.
fn dijkstra_with(m: &InflatedMap, s: Cell, t: Cell, blocked: impl Fn(Cell) -> bool) -> Option<f64> {
    let (w, h) = (m.grid().width() as i64, m.grid().height() as i64);
    let free = |x: i64, y: i64| {
        x >= 0
            && y >= 0
            && x < w
            && y < h
            && !blocked(Cell {
                x: x as u32,
                y: y as u32,
            })
    };
    let mut dist = vec![f64::INFINITY; (w * h) as usize];
    let mut heap = BinaryHeap::new();
    dist[(s.y as i64 * w + s.x as i64) as usize] = 0.0;
    heap.push((std::cmp::Reverse(0u64), s.x as i64, s.y as i64));
    while let Some((std::cmp::Reverse(db), x, y)) = heap.pop() {
        let d = f64::from_bits(db);
        if d > dist[(y * w + x) as usize] {
            continue;
        }
        if (x, y) == (t.x as i64, t.y as i64) {
            return Some(d);
        }
        for (dx, dy) in [
            (1, 0),
            (-1, 0),
            (0, 1),
            (0, -1),
            (1, 1),
            (1, -1),
            (-1, 1),
            (-1, -1),
        ] {
            let (nx, ny) = (x + dx, y + dy);
            if !free(nx, ny) || (dx != 0 && dy != 0 && !(free(x + dx, y) && free(x, y + dy))) {
                continue;
            }
            let nd = d + if dx != 0 && dy != 0 {
                std::f64::consts::SQRT_2
            } else {
                1.0
            };
            let i = (ny * w + nx) as usize;
            if nd < dist[i] {
                dist[i] = nd;
                heap.push((std::cmp::Reverse(nd.to_bits()), nx, ny));
            }
        }
    }
    None
}

fn assert_valid(m: &InflatedMap, p: &bumble_geom::Path) {
    for w in p.cells.windows(2) {
        let (dx, dy) = (
            i64::from(w[1].x) - i64::from(w[0].x),
            i64::from(w[1].y) - i64::from(w[0].y),
        );
        assert!(
            dx.abs() <= 1 && dy.abs() <= 1 && (dx, dy) != (0, 0),
            "connected"
        );
        if dx != 0 && dy != 0 {
            assert!(
                !m.is_blocked(Cell {
                    x: w[1].x,
                    y: w[0].y
                }) && !m.is_blocked(Cell {
                    x: w[0].x,
                    y: w[1].y
                }),
                "no corner cutting"
            );
        }
    }
    assert!(p.cells.iter().all(|&c| !m.is_blocked(c)), "collision-free");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]
    #[test]
    fn astar_cost_equals_dijkstra(w in 2u32..28, h in 2u32..28, density in 0.0f64..0.45, seed in any::<u64>(), radius in prop_oneof![Just(0.0), Just(1.0), Just(1.5)]) {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let data: Vec<i8> = (0..w * h).map(|_| if rng.random::<f64>() < density { OCCUPIED } else { FREE }).collect();
        let g = OccupancyGrid::new(w, h, 0.5, Pose2::new(-3.0, 1.0, 0.0), data).expect("grid");
        let m = InflatedMap::new(&g, radius * 0.5).expect("inflate");
        let s = Cell { x: rng.random_range(0..w), y: rng.random_range(0..h) };
        let t = Cell { x: rng.random_range(0..w), y: rng.random_range(0..h) };
        let mut planner = Planner::new();
        let res = planner.plan(&m, &[], g.cell_to_world(s), g.cell_to_world(t));
        if m.is_blocked(s) || m.is_blocked(t) {
            let is_collision = matches!(res, Err(PlanError::InCollision { by: None, .. }));
            prop_assert!(is_collision);
        } else {
            match (res, dijkstra(&m, s, t)) {
                (Ok(p), Some(d)) => {
                    prop_assert!((p.length_m - d * 0.5).abs() < 1e-9, "astar {} dijkstra {}", p.length_m, d * 0.5);
                    prop_assert_eq!(p.cells[0], s);
                    prop_assert_eq!(*p.cells.last().expect("cells"), t);
                    assert_valid(&m, &p);
                    let simple = planner.simplify(&m, &[], &p);
                    prop_assert!(simple.length_m <= p.length_m + 1e-9);
                    prop_assert_eq!(simple.cells[0], s);
                    prop_assert_eq!(*simple.cells.last().expect("cells"), t);
                }
                (Err(PlanError::NoPath), None) => {}
                (r, d) => prop_assert!(false, "astar {:?} vs dijkstra {:?}", r.map(|p| p.length_m), d),
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// Overlays (closed lazily, never copied into the map) give the Dijkstra cost over the cells
    /// the map or an overlay closes; when only the overlays close the way, they are reported. One
    /// planner serves every query and map, so no state leaks between searches.
    #[test]
    fn overlays_match_dijkstra_and_blockers_are_reported(w in 3u32..30, h in 3u32..30, density in 0.0f64..0.3, seed in any::<u64>(), n_overlays in 0usize..5) {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let data: Vec<i8> = (0..w * h).map(|_| if rng.random::<f64>() < density { OCCUPIED } else { FREE }).collect();
        let g = OccupancyGrid::new(w, h, 0.5, Pose2::new(1.0, -2.0, 0.0), data).expect("grid");
        let m = InflatedMap::new(&g, 0.0).expect("inflate");
        let at = |rng: &mut rand_chacha::ChaCha8Rng| Point2::new(1.0 + rng.random::<f64>() * f64::from(w) * 0.5, -2.0 + rng.random::<f64>() * f64::from(h) * 0.5);
        let overlays: Vec<Overlay> = (0..n_overlays).map(|k| match k % 3 {
            0 => Overlay::disc(format!("disc_{k}"), at(&mut rng), rng.random::<f64>() * 1.5),
            1 => Overlay::segment(format!("door_{k}"), at(&mut rng), at(&mut rng)),
            _ => { let c = at(&mut rng); Overlay::polygon(format!("box_{k}"), vec![c, c + nalgebra_v(1.0, 0.0), c + nalgebra_v(1.0, 1.5), c + nalgebra_v(0.0, 1.5)]) }
        }).collect();
        let mut planner = Planner::new();
        for _ in 0..3 {
            let s = Cell { x: rng.random_range(0..w), y: rng.random_range(0..h) };
            let t = Cell { x: rng.random_range(0..w), y: rng.random_range(0..h) };
            let closed: Vec<bool> = (0..h).flat_map(|y| (0..w).map(move |x| Cell { x, y })).map(|c| planner.is_blocked(&m, &overlays, c)).collect();
            let by_overlay = |c: Cell| closed[(c.y * w + c.x) as usize];
            let res = planner.plan(&m, &overlays, g.cell_to_world(s), g.cell_to_world(t));
            // the start is checked first, the map before the overlays
            if let Some((which, c)) = [(Endpoint::Start, s), (Endpoint::Goal, t)].into_iter().find(|&(_, c)| m.is_blocked(c) || by_overlay(c)) {
                let on_map = m.is_blocked(c);
                prop_assert!(matches!(res, Err(PlanError::InCollision { which: wh, ref by, .. }) if wh == which && by.is_none() == on_map), "{:?}", res);
                continue;
            }
            match (res, dijkstra_with(&m, s, t, by_overlay), dijkstra(&m, s, t)) {
                (Ok(p), Some(d), _) => {
                    prop_assert!((p.length_m - d * 0.5).abs() < 1e-9, "astar {} dijkstra {}", p.length_m, d * 0.5);
                    prop_assert!(p.cells.iter().all(|&c| !by_overlay(c)));
                    prop_assert_eq!(p.cells[0], s);
                    prop_assert_eq!(*p.cells.last().expect("cells"), t);
                    assert_valid(&m, &p);
                    for w2 in p.cells.windows(2) {
                        if w2[0].x != w2[1].x && w2[0].y != w2[1].y {
                            prop_assert!(!by_overlay(Cell { x: w2[1].x, y: w2[0].y }) && !by_overlay(Cell { x: w2[0].x, y: w2[1].y }), "no corner cutting past overlays");
                        }
                    }
                }
                (Err(PlanError::Blocked { by }), None, Some(_)) => {
                    // `by` lists the overlays on the cells of the static-map path; it can be empty
                    // when that path only cuts an overlay's corner diagonally
                    let ids: Vec<&str> = overlays.iter().map(|o| o.id.as_str()).filter(|id| by.iter().any(|b| b == id)).collect();
                    prop_assert_eq!(ids.len(), by.len(), "blockers in overlay order: {:?}", by);
                }
                (Err(PlanError::NoPath), None, None) => {}
                (r, d, d0) => prop_assert!(false, "astar {:?} vs dijkstra {:?} / static {:?}", r.map(|p| p.length_m), d, d0),
            }
        }
    }
}

fn nalgebra_v(x: f64, y: f64) -> bumble_geom::nalgebra::Vector2<f64> {
    bumble_geom::nalgebra::Vector2::new(x, y)
}

#[test]
fn inflation_blocks_cells_within_radius_and_unknown() {
    let g = grid(&[
        "..........",
        "..........",
        ".....#....",
        "..........",
        "?.........",
    ]);
    let m = InflatedMap::new(&g, 1.5).expect("inflate");
    assert!(m.is_blocked(Cell { x: 5, y: 2 }));
    assert!(
        m.is_blocked(Cell { x: 6, y: 3 }),
        "diagonal neighbour at 1.41"
    );
    assert!(!m.is_blocked(Cell { x: 7, y: 2 }), "2 cells away");
    assert!(m.is_blocked(Cell { x: 1, y: 1 }), "near unknown");
    assert!(m.is_blocked(Cell { x: 99, y: 0 }), "outside");
    assert!(InflatedMap::new(&g, -1.0).is_err());
    assert!(InflatedMap::new(&g, f64::NAN).is_err());
}

#[test]
fn no_corner_cutting_through_diagonal_walls() {
    let g = grid(&[".#", "#."]);
    // (0,1) and (1,0) touch only at a corner between two walls
    let m = InflatedMap::new(&g, 0.0).expect("m");
    let mut p = Planner::new();
    let r = p.plan(&m, &[], centre(0, 1), centre(1, 0));
    assert_eq!(r, Err(PlanError::NoPath));
}

#[test]
fn overlay_that_closes_the_only_door_is_named() {
    let g = grid(&[
        "....#....",
        "....#....",
        ".........",
        "....#....",
        "....#....",
    ]);
    let m = InflatedMap::new(&g, 0.0).expect("m");
    let mut p = Planner::new();
    let open = p
        .plan(&m, &[], centre(0, 2), centre(8, 2))
        .expect("open door");
    assert!((open.length_m - 8.0).abs() < 1e-9);
    let door = Overlay::segment("door_1", Point2::new(4.5, 1.9), Point2::new(4.5, 3.1));
    let chair = Overlay::disc("chair", Point2::new(1.5, 4.5), 0.3);
    let r = p.plan(
        &m,
        &[chair.clone(), door.clone()],
        centre(0, 2),
        centre(8, 2),
    );
    assert_eq!(
        r,
        Err(PlanError::Blocked {
            by: vec!["door_1".into()]
        })
    );
    assert!(r.expect_err("blocked").to_string().contains("door_1"));
    // goal covered by an overlay
    let r = p.plan(&m, &[chair], centre(0, 2), centre(1, 4));
    assert!(
        matches!(r, Err(PlanError::InCollision { which: Endpoint::Goal, by: Some(ref b), .. }) if b == "chair"),
        "{r:?}"
    );
    // walls all round: NoPath, not Blocked
    let g2 = grid(&["..#..", "..#..", "..#.."]);
    let m2 = InflatedMap::new(&g2, 0.0).expect("m2");
    assert_eq!(
        p.plan(&m2, &[door], centre(0, 0), centre(4, 0)),
        Err(PlanError::NoPath)
    );
}

#[test]
fn polygon_overlay_forces_a_detour() {
    let g = OccupancyGrid::filled(40, 40, 0.1, Pose2::default(), FREE).expect("g");
    let m = InflatedMap::new(&g, 0.15).expect("m");
    let mut p = Planner::new();
    let a = Point2::new(0.5, 2.0);
    let b = Point2::new(3.5, 2.0);
    let straight = p.plan(&m, &[], a, b).expect("straight");
    let boxy = Overlay::polygon(
        "box",
        vec![
            Point2::new(1.5, 1.0),
            Point2::new(2.5, 1.0),
            Point2::new(2.5, 3.0),
            Point2::new(1.5, 3.0),
        ],
    );
    let around = p
        .plan(&m, std::slice::from_ref(&boxy), a, b)
        .expect("around");
    assert!(around.length_m > straight.length_m + 1.0);
    for c in &around.points {
        assert!(
            boxy.distance_m(*c) > 0.15,
            "keeps the radius from the box at {c:?}"
        );
    }
    let s = p.simplify(&m, &[boxy], &around);
    assert!(s.cells.len() < around.cells.len() && s.length_m <= around.length_m);
}

#[test]
fn endpoint_errors_say_which_and_where() {
    let g = grid(&["....", ".#..", "...."]);
    let m = InflatedMap::new(&g, 0.0).expect("m");
    let mut p = Planner::new();
    let r = p.plan(&m, &[], Point2::new(-1.0, 0.5), centre(3, 0));
    assert_eq!(
        r,
        Err(PlanError::OutsideMap {
            which: Endpoint::Start,
            x_m: -1.0,
            y_m: 0.5
        })
    );
    assert!(
        r.expect_err("e")
            .to_string()
            .contains("start (-1.000, 0.500) m is outside the map")
    );
    let r = p.plan(&m, &[], centre(0, 0), centre(1, 1));
    assert!(matches!(
        r,
        Err(PlanError::InCollision {
            which: Endpoint::Goal,
            by: None,
            ..
        })
    ));
    assert!(
        r.expect_err("e")
            .to_string()
            .contains("goal (1.500, 1.500) m is in collision with the map")
    );
    let r = p.plan(&m, &[], Point2::new(f64::NAN, 0.0), centre(0, 0));
    assert!(matches!(
        r,
        Err(PlanError::NotFinite {
            which: Endpoint::Start,
            ..
        })
    ));
    let empty = OccupancyGrid::new(0, 0, 1.0, Pose2::default(), vec![]).expect("empty");
    let em = InflatedMap::new(&empty, 0.3).expect("em");
    assert!(matches!(
        p.plan(&em, &[], Point2::new(0.0, 0.0), Point2::new(0.0, 0.0)),
        Err(PlanError::OutsideMap { .. })
    ));
    // start == goal is a one-cell path
    let same = p.plan(&m, &[], centre(0, 0), centre(0, 0)).expect("same");
    assert_eq!((same.cells.len(), same.length_m), (1, 0.0));
}

#[test]
fn willow_floor_far_apart_path() {
    let g =
        OccupancyGrid::load_yaml(&common::maps_dir().join("willow/willow-2010-02-18-0.10.yaml"))
            .expect("willow");
    let m = InflatedMap::new(&g, 0.3).expect("inflate");
    let mut p = Planner::new();
    // pick the free cells farthest apart along the diagonal that the planner can connect
    let free: Vec<Cell> = (0..g.height())
        .flat_map(|y| (0..g.width()).map(move |x| Cell { x, y }))
        .filter(|&c| !m.is_blocked(c))
        .collect();
    let a = *free.iter().min_by_key(|c| c.x + c.y).expect("free");
    let b = *free.iter().max_by_key(|c| c.x + c.y).expect("free");
    match p.plan(&m, &[], g.cell_to_world(a), g.cell_to_world(b)) {
        Ok(path) => {
            assert_valid(&m, &path);
            let d = dijkstra(&m, a, b).expect("dijkstra agrees a path exists");
            assert!((path.length_m - d * 0.1).abs() < 1e-9);
        }
        Err(e) => assert_eq!(dijkstra(&m, a, b), None, "{e}"),
    }
}

/// The planner keeps the rasters of overlays it saw before; a planner that has served many
/// queries (the same overlays again, the same overlay moved, maps that differ only in origin,
/// resolution or inflation) plans exactly as a new one.
#[test]
fn a_planner_reused_across_overlays_and_maps_plans_as_a_new_one() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
    let (w, h) = (24u32, 18u32);
    let data: Vec<i8> = (0..w * h)
        .map(|_| {
            if rng.random::<f64>() < 0.12 {
                OCCUPIED
            } else {
                FREE
            }
        })
        .collect();
    // same cells, different geometry: each must get its own rasters
    let maps: Vec<InflatedMap> = [
        (0.5, Pose2::new(0.0, 0.0, 0.0), 0.0),
        (0.5, Pose2::new(0.25, 0.0, 0.0), 0.0),
        (0.4, Pose2::new(0.0, 0.0, 0.0), 0.0),
        (0.5, Pose2::new(0.0, 0.0, 0.3), 0.0),
        (0.5, Pose2::new(0.0, 0.0, 0.0), 0.3),
    ]
    .iter()
    .map(|&(res, origin, radius)| {
        let g = OccupancyGrid::new(w, h, res, origin, data.clone()).expect("grid");
        InflatedMap::new(&g, radius).expect("inflate")
    })
    .collect();
    let at = |rng: &mut rand_chacha::ChaCha8Rng| {
        Point2::new(rng.random_range(0.0..11.0), rng.random_range(0.0..8.0))
    };
    let mut pool: Vec<Overlay> = (0..12)
        .map(|k| match k % 3 {
            0 => Overlay::disc(
                format!("disc_{k}"),
                at(&mut rng),
                rng.random_range(0.1..1.2),
            ),
            1 => Overlay::segment(format!("door_{k}"), at(&mut rng), at(&mut rng)),
            _ => {
                let c = at(&mut rng);
                Overlay::polygon(
                    format!("box_{k}"),
                    vec![c, c + nalgebra_v(1.0, 0.0), c + nalgebra_v(1.0, 1.5)],
                )
            }
        })
        .collect();
    let mut reused = Planner::new();
    let (mut found, mut blocked) = (0, 0);
    for q in 0..400 {
        if q % 5 == 0 {
            // move one overlay, keeping its id
            let i = rng.random_range(0..pool.len());
            if let Some(Overlay { shape, .. }) = pool.get_mut(i)
                && let bumble_geom::OverlayShape::Disc { center, .. } = shape
            {
                *center = at(&mut rng);
            }
        }
        let m = &maps[rng.random_range(0..maps.len())];
        let n = rng.random_range(1..9);
        let overlays: Vec<Overlay> = (0..n)
            .map(|_| pool[rng.random_range(0..pool.len())].clone())
            .collect();
        let (s, t) = (at(&mut rng), at(&mut rng));
        let fresh = Planner::new().plan(m, &overlays, s, t);
        let again = reused.plan(m, &overlays, s, t);
        match (&fresh, &again) {
            (Ok(a), Ok(b)) => {
                assert_eq!(a.cells, b.cells, "query {q}");
                found += 1;
            }
            (a, b) => {
                assert_eq!(a, b, "query {q}");
                blocked += usize::from(matches!(a, Err(PlanError::Blocked { .. })));
            }
        }
        let cell = m.grid().world_to_cell(s.x, s.y);
        if let Some(c) = cell {
            assert_eq!(
                Planner::new().is_blocked(m, &overlays, c),
                reused.is_blocked(m, &overlays, c),
                "query {q}: blocked at {c:?}"
            );
        }
    }
    assert!(
        found > 50 && blocked > 10,
        "{found} paths, {blocked} blocked"
    );
}
