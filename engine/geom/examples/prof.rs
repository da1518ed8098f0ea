#![allow(missing_docs, clippy::unwrap_used)]
use std::hint::black_box;
use std::path::PathBuf;
use bumble_geom::map::{FREE, OCCUPIED};
use bumble_geom::{Cell, InflatedMap, OccupancyGrid, Planner, Pose2};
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


fn main() {
    let which = std::env::args().nth(1).unwrap_or_else(|| "maze".into());
    let reps: usize = std::env::args().nth(2).and_then(|s| s.parse().ok()).unwrap_or(5);
    let case = match which.as_str() { "open" => open_grid(), "willow" => willow(), _ => maze_grid() };
    let g = case.map.grid();
    let (a, b) = (g.cell_to_world(case.start), g.cell_to_world(case.goal));
    let mut planner = Planner::new();
    let mut best = f64::MAX;
    for _ in 0..reps {
        let t0 = std::time::Instant::now();
        let r = black_box(planner.plan(&case.map, &[], a, b).map(|p| p.length_m));
        let dt = t0.elapsed().as_secs_f64();
        best = best.min(dt); if reps <= 12 { eprintln!("  {:.1} ms", dt * 1e3); }
        let _ = r;
    }
    eprintln!("{} best {:.1} us, expanded {}", case.name, best * 1e6, planner.last_expanded());
}
