//! A* benchmarks: bumble-geom's `Planner` side by side with the `pathfinding` crate's `astar` on
//! the same inflated grid, same 8-neighbourhood (no corner cutting) and octile costs (pathfinding
//! needs integer costs: 10000 / 14142 per straight / diagonal move).
// criterion's macros generate an undocumented `pub fn benches`.
#![allow(missing_docs)]

use std::hint::black_box;
use std::path::PathBuf;

use bumble_geom::map::{FREE, OCCUPIED};
use bumble_geom::{Cell, InflatedMap, OccupancyGrid, Planner, Pose2};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};

struct Case {
    name: &'static str,
    map: InflatedMap,
    start: Cell,
    goal: Cell,
}

fn open_grid() -> Case {
    let g = OccupancyGrid::filled(2000, 2000, 0.05, Pose2::default(), FREE).expect("grid");
    Case {
        name: "open_2000",
        map: InflatedMap::new(&g, 0.0).expect("m"),
        start: Cell { x: 5, y: 700 },
        goal: Cell { x: 1990, y: 1500 },
    }
}

/// Rooms of 40 cells with walls that have 2 random doorways each, plus 15% random clutter.
fn maze_grid() -> Case {
    let (w, h) = (2000u32, 2000u32);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut data = vec![FREE; (w * h) as usize];
    for c in &mut data {
        if rng.random::<f64>() < 0.15 {
            *c = OCCUPIED;
        }
    }
    let room = 40;
    for k in (room..w).step_by(room as usize) {
        for i in 0..w {
            data[(k * w + i) as usize] = OCCUPIED; // horizontal wall y = k
            data[(i * w + k) as usize] = OCCUPIED; // vertical wall x = k
        }
    }
    for k in (room..w).step_by(room as usize) {
        for seg in (0..w).step_by(room as usize) {
            for _ in 0..2 {
                let d = seg + rng.random_range(1..room - 3);
                for j in 0..3 {
                    data[(k * w + d + j) as usize] = FREE;
                    data[((d + j) * w + k) as usize] = FREE;
                }
            }
        }
    }
    data[(w + 1) as usize] = FREE;
    data[((h - 2) * w + w - 2) as usize] = FREE;
    let g = OccupancyGrid::new(w, h, 0.05, Pose2::default(), data).expect("grid");
    Case {
        name: "maze_2000",
        map: InflatedMap::new(&g, 0.0).expect("m"),
        start: Cell { x: 1, y: 1 },
        goal: Cell { x: w - 2, y: h - 2 },
    }
}

fn willow() -> Case {
    let yaml = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/maps/willow/willow-2010-02-18-0.10.yaml");
    let g = OccupancyGrid::load_yaml(&yaml)
        .unwrap_or_else(|e| panic!("willow map (shared/ beside the repo?): {e}"));
    let map = InflatedMap::new(&g, 0.3).expect("m");
    // the largest 4-connected free component, then its two cells farthest apart by x + y
    let (w, h) = (g.width() as usize, g.height() as usize);
    let mut seen = vec![false; w * h];
    let mut best: Vec<usize> = Vec::new();
    let blocked = |i: usize| {
        map.is_blocked(Cell {
            x: (i % w) as u32,
            y: (i / w) as u32,
        })
    };
    for seed in 0..w * h {
        if seen[seed] || blocked(seed) {
            continue;
        }
        let mut members = vec![seed];
        seen[seed] = true;
        let mut k = 0;
        while k < members.len() {
            let c = members[k];
            k += 1;
            let (x, y) = (c % w, c / w);
            for (nx, ny) in [
                (x + 1, y),
                (x.wrapping_sub(1), y),
                (x, y + 1),
                (x, y.wrapping_sub(1)),
            ] {
                if nx < w && ny < h && !seen[ny * w + nx] && !blocked(ny * w + nx) {
                    seen[ny * w + nx] = true;
                    members.push(ny * w + nx);
                }
            }
        }
        if members.len() > best.len() {
            best = members;
        }
    }
    let cell = |i: usize| Cell {
        x: (i % w) as u32,
        y: (i / w) as u32,
    };
    let start = cell(
        *best
            .iter()
            .min_by_key(|&&i| i % w + i / w)
            .expect("free cells"),
    );
    let goal = cell(
        *best
            .iter()
            .max_by_key(|&&i| i % w + i / w)
            .expect("free cells"),
    );
    Case {
        name: "willow",
        map,
        start,
        goal,
    }
}

fn pathfinding_astar(blocked: &[bool], w: u32, h: u32, s: Cell, t: Cell) -> Option<u32> {
    let (w, h) = (w as i32, h as i32);
    let free =
        |x: i32, y: i32| x >= 0 && y >= 0 && x < w && y < h && !blocked[(y * w + x) as usize];
    let (tx, ty) = (t.x as i32, t.y as i32);
    pathfinding::prelude::astar(
        &(s.x as i32, s.y as i32),
        |&(x, y)| {
            let mut out = Vec::with_capacity(8);
            let (e, wv, n, sv) = (
                free(x + 1, y),
                free(x - 1, y),
                free(x, y + 1),
                free(x, y - 1),
            );
            for (ok, p) in [
                (e, (x + 1, y)),
                (wv, (x - 1, y)),
                (n, (x, y + 1)),
                (sv, (x, y - 1)),
            ] {
                if ok {
                    out.push((p, 10000u32));
                }
            }
            for (ok, p) in [
                (e && n, (x + 1, y + 1)),
                (wv && n, (x - 1, y + 1)),
                (e && sv, (x + 1, y - 1)),
                (wv && sv, (x - 1, y - 1)),
            ] {
                if ok && free(p.0, p.1) {
                    out.push((p, 14142u32));
                }
            }
            out
        },
        |&(x, y)| {
            let (dx, dy) = ((x - tx).unsigned_abs(), (y - ty).unsigned_abs());
            10000 * dx.max(dy) + 4142 * dx.min(dy)
        },
        |&p| p == (tx, ty),
    )
    .map(|(_, c)| c)
}

fn bench(c: &mut Criterion) {
    for case in [open_grid(), maze_grid(), willow()] {
        let g = case.map.grid();
        let (w, h) = (g.width(), g.height());
        let blocked: Vec<bool> = (0..h)
            .flat_map(|y| (0..w).map(move |x| Cell { x, y }))
            .map(|c| case.map.is_blocked(c))
            .collect();
        let (a, b) = (g.cell_to_world(case.start), g.cell_to_world(case.goal));
        let mut planner = Planner::new();
        let ours = planner.plan(&case.map, &[], a, b).expect("path");
        let theirs =
            pathfinding_astar(&blocked, w, h, case.start, case.goal).expect("pathfinding path");
        let theirs_m = f64::from(theirs) / 10000.0 * g.resolution_m();
        assert!(
            (ours.length_m - theirs_m).abs() < 1e-3 * ours.length_m.max(1.0),
            "same cost: {} vs {}",
            ours.length_m,
            theirs_m
        );
        eprintln!(
            "{}: {}x{}, path {:.2} m, {} cells expanded",
            case.name,
            w,
            h,
            ours.length_m,
            planner.last_expanded()
        );
        let mut group = c.benchmark_group(format!("astar/{}", case.name));
        group.sample_size(10);
        group.bench_function("bumble_geom", |bch| {
            bch.iter(|| black_box(planner.plan(&case.map, &[], a, b).map(|p| p.length_m)))
        });
        group.bench_function("pathfinding", |bch| {
            bch.iter(|| black_box(pathfinding_astar(&blocked, w, h, case.start, case.goal)))
        });
        group.finish();
    }
    let g = OccupancyGrid::load_yaml(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../../shared/maps/willow/willow-2010-02-18-0.10.yaml"),
    )
    .expect("willow");
    c.bench_function("inflate/willow_0.3m", |bch| {
        bch.iter(|| black_box(InflatedMap::new(&g, 0.3).map(|m| m.blocked_count())))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
