//! Grid path planning: A* over 8-connected cells with the octile heuristic, on a map inflated by
//! the robot's radius ([`InflatedMap`], computed once per map and radius with an exact Euclidean
//! distance transform and stored as a bitset), with dynamic [`Overlay`]s rasterised per query into
//! small bounding-box bitsets instead of copying the map.
//!
//! A [`Planner`] owns generation-stamped scratch buffers, so repeated queries allocate nothing.
//! Diagonal moves never cut a corner: both orthogonal neighbours must be free. When overlays make
//! the goal unreachable, the planner re-plans without them and reports the overlays on that path as
//! the blockers ([`PlanError::Blocked`]), distinct from a static map with no path at all.

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::fmt;

use nalgebra::Point2;

use crate::error::{Error, Result};
use crate::map::{Cell, OccupancyGrid};
use crate::shape::Overlay;

const SQRT2: f64 = std::f64::consts::SQRT_2;

/// A fixed-size bitset.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub(crate) struct BitSet {
    words: Vec<u64>,
}

impl BitSet {
    pub(crate) fn new(len: usize) -> Self {
        BitSet {
            words: vec![0; len.div_ceil(64)],
        }
    }
    #[inline]
    pub(crate) fn get(&self, i: usize) -> bool {
        self.words
            .get(i >> 6)
            .is_some_and(|w| (w >> (i & 63)) & 1 == 1)
    }
    #[inline]
    pub(crate) fn set(&mut self, i: usize) {
        if let Some(w) = self.words.get_mut(i >> 6) {
            *w |= 1 << (i & 63);
        }
    }
    pub(crate) fn count_ones(&self) -> usize {
        self.words.iter().map(|w| w.count_ones() as usize).sum()
    }
}

/// A map inflated by a robot radius: a cell is blocked when it is not free in the map or its
/// centre lies within `radius_m` of the centre of a cell that is not free (unknown counts as an
/// obstacle). Build once per (map, radius) and share between queries.
#[derive(Debug, Clone)]
pub struct InflatedMap {
    grid: OccupancyGrid,
    radius_m: f64,
    blocked: BitSet,
}

impl InflatedMap {
    /// Inflates `map` by `radius_m` (≥ 0). Fails for a negative or non-finite radius.
    pub fn new(map: &OccupancyGrid, radius_m: f64) -> Result<Self> {
        if !(radius_m.is_finite() && radius_m >= 0.0) {
            return Err(Error::input(format!(
                "inflation radius must be ≥ 0 m, got {radius_m}"
            )));
        }
        let (w, h) = (map.width() as usize, map.height() as usize);
        let mut blocked = BitSet::new(w * h);
        let r_cells = radius_m / map.resolution_m();
        let data = map.data();
        if r_cells < 1.0 {
            // No other cell centre is within the radius: only the obstacles themselves.
            for (i, _) in data
                .iter()
                .enumerate()
                .filter(|(_, v)| !(0..=crate::map::FREE_MAX).contains(*v))
            {
                blocked.set(i);
            }
        } else {
            let d2 = squared_distance_transform(w, h, |i| {
                !(0..=crate::map::FREE_MAX).contains(&data[i])
            });
            let lim = r_cells * r_cells + 1e-9;
            for (i, d) in d2.iter().enumerate() {
                if f64::from(*d) <= lim {
                    blocked.set(i);
                }
            }
        }
        Ok(InflatedMap {
            grid: map.clone(),
            radius_m,
            blocked,
        })
    }

    /// The map this was built from.
    pub fn grid(&self) -> &OccupancyGrid {
        &self.grid
    }

    /// The inflation radius in metres.
    pub fn radius_m(&self) -> f64 {
        self.radius_m
    }

    /// Whether the robot centre may not be in `cell` (outside the grid is blocked). Overlays are not
    /// considered: see [`Planner::is_blocked`].
    pub fn is_blocked(&self, cell: Cell) -> bool {
        self.grid.index(cell).is_none_or(|i| self.blocked.get(i))
    }

    /// Number of blocked cells (for diagnostics).
    pub fn blocked_count(&self) -> usize {
        self.blocked.count_ones()
    }

    #[inline]
    fn blocked_idx(&self, i: usize) -> bool {
        self.blocked.get(i)
    }
}

/// Exact squared Euclidean distance (in cells) to the nearest obstacle cell, Felzenszwalb &
/// Huttenlocher's separable transform. Distances saturate at a large value when there is none.
fn squared_distance_transform(w: usize, h: usize, is_obstacle: impl Fn(usize) -> bool) -> Vec<f32> {
    const INF: f32 = 1e20;
    let mut grid = vec![INF; w * h];
    for (i, g) in grid.iter_mut().enumerate() {
        if is_obstacle(i) {
            *g = 0.0;
        }
    }
    let n = w.max(h);
    let mut f = vec![0f32; n];
    let mut d = vec![0f32; n];
    let mut v = vec![0usize; n];
    let mut z = vec![0f64; n + 1];
    // columns
    for x in 0..w {
        for y in 0..h {
            f[y] = grid[y * w + x];
        }
        dt_1d(&f[..h], &mut d[..h], &mut v, &mut z);
        for y in 0..h {
            grid[y * w + x] = d[y];
        }
    }
    // rows
    for y in 0..h {
        f[..w].copy_from_slice(&grid[y * w..(y + 1) * w]);
        dt_1d(&f[..w], &mut d[..w], &mut v, &mut z);
        grid[y * w..(y + 1) * w].copy_from_slice(&d[..w]);
    }
    grid
}

fn dt_1d(f: &[f32], d: &mut [f32], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    if n == 0 {
        return;
    }
    let fq = |q: usize| f64::from(f[q]) + (q * q) as f64;
    let mut k = 0usize;
    v[0] = 0;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in 1..n {
        let mut s = (fq(q) - fq(v[k])) / (2.0 * (q - v[k]) as f64);
        while k > 0 && s <= z[k] {
            // z[0] is -inf, so this stops at k == 0
            k -= 1;
            s = (fq(q) - fq(v[k])) / (2.0 * (q - v[k]) as f64);
        }
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = f64::INFINITY;
    }
    k = 0;
    for (q, dq) in d.iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        let diff = q as f64 - p as f64;
        *dq = (diff * diff + f64::from(f[p])) as f32;
    }
}

/// Which end of a query is at fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Endpoint {
    /// The start pose.
    Start,
    /// The goal pose.
    Goal,
}

impl fmt::Display for Endpoint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Endpoint::Start => "start",
            Endpoint::Goal => "goal",
        })
    }
}

/// Why no path was returned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// The start or goal coordinates are NaN or infinite.
    #[error("{which} ({x_m}, {y_m}) is not a finite point")]
    NotFinite {
        /// Start or goal.
        which: Endpoint,
        /// Given x.
        x_m: f64,
        /// Given y.
        y_m: f64,
    },
    /// The start or goal lies outside the map.
    #[error("{which} ({x_m:.3}, {y_m:.3}) m is outside the map")]
    OutsideMap {
        /// Start or goal.
        which: Endpoint,
        /// Given x in the map frame.
        x_m: f64,
        /// Given y in the map frame.
        y_m: f64,
    },
    /// The start or goal cell is blocked for the robot: by the (inflated) map when `by` is None,
    /// else by that overlay.
    #[error("{which} ({x_m:.3}, {y_m:.3}) m is in collision with {}", by.as_deref().map_or("the map (within the robot radius of an obstacle or unknown cell)".to_string(), |b| format!("overlay `{b}`")))]
    InCollision {
        /// Start or goal.
        which: Endpoint,
        /// Given x in the map frame.
        x_m: f64,
        /// Given y in the map frame.
        y_m: f64,
        /// The overlay id, or None for the static map.
        by: Option<String>,
    },
    /// A path exists on the static map but these overlays close it.
    #[error("path blocked by {}", by.iter().map(|b| format!("`{b}`")).collect::<Vec<_>>().join(", "))]
    Blocked {
        /// Ids of the overlays crossing the path the static map allows, in overlay order.
        by: Vec<String>,
    },
    /// Start and goal are not connected even on the static map.
    #[error("no path: start and goal are not connected in the map")]
    NoPath,
}

/// A planned path.
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    /// The cells from start to goal, inclusive.
    pub cells: Vec<Cell>,
    /// Cell centres in the map frame, one per cell.
    pub points: Vec<Point2<f64>>,
    /// Length of the polyline through `points`, metres.
    pub length_m: f64,
}

struct Raster {
    x0: u32,
    y0: u32,
    w: u32,
    h: u32,
    bits: BitSet,
}

impl Raster {
    #[inline]
    fn hit(&self, x: u32, y: u32) -> bool {
        let (dx, dy) = (x.wrapping_sub(self.x0), y.wrapping_sub(self.y0));
        dx < self.w && dy < self.h && self.bits.get((dy * self.w + dx) as usize)
    }
}

/// A* planner owning reusable scratch buffers. One per thread; reuse it across queries and maps.
#[derive(Default)]
pub struct Planner {
    g: Vec<f64>,
    parent: Vec<u32>,
    state: Vec<u32>,
    generation: u32,
    heap: BinaryHeap<Reverse<(u64, u64, u32)>>,
    rasters: Vec<Raster>,
    // union bounding box of rasters: x0, y0, x1 (excl), y1 (excl)
    ubox: (u32, u32, u32, u32),
    expanded: usize,
}

impl fmt::Debug for Planner {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Planner")
            .field("capacity_cells", &self.g.len())
            .finish()
    }
}

impl Planner {
    /// A planner with empty buffers (they grow to the largest map planned on).
    pub fn new() -> Self {
        Self::default()
    }

    /// Cells expanded by the last search (for benchmarks and diagnostics).
    pub fn last_expanded(&self) -> usize {
        self.expanded
    }

    /// Plans from `start` to `goal` (map-frame metres) on `map` with `overlays` closed.
    pub fn plan(
        &mut self,
        map: &InflatedMap,
        overlays: &[Overlay],
        start: Point2<f64>,
        goal: Point2<f64>,
    ) -> std::result::Result<Path, PlanError> {
        self.rasterise(map, overlays);
        let s = self.endpoint(map, overlays, Endpoint::Start, start)?;
        let g = self.endpoint(map, overlays, Endpoint::Goal, goal)?;
        if self.search(map, s, g, true) {
            return Ok(self.reconstruct(map, s, g));
        }
        if self.rasters.is_empty() || !self.search(map, s, g, false) {
            return Err(PlanError::NoPath);
        }
        let free_path = self.reconstruct(map, s, g);
        let by: Vec<String> = overlays
            .iter()
            .zip(&self.rasters)
            .filter(|(_, r)| free_path.cells.iter().any(|c| r.hit(c.x, c.y)))
            .map(|(o, _)| o.id.clone())
            .collect();
        Err(PlanError::Blocked { by })
    }

    /// Whether the robot centre may not be in `cell` given `overlays` (rasterises them).
    pub fn is_blocked(&mut self, map: &InflatedMap, overlays: &[Overlay], cell: Cell) -> bool {
        self.rasterise(map, overlays);
        self.blocked_with_overlays(map, cell)
    }

    /// Rasterises overlays once for many [`Self::blocked_with_overlays`] calls.
    pub(crate) fn set_overlays(&mut self, map: &InflatedMap, overlays: &[Overlay]) {
        self.rasterise(map, overlays);
    }

    /// Blocked by the inflated map or the overlays last rasterised.
    pub(crate) fn blocked_with_overlays(&self, map: &InflatedMap, cell: Cell) -> bool {
        map.is_blocked(cell) || self.overlay_at(cell.x, cell.y).is_some()
    }

    /// Shortcuts a path with line-of-sight checks on the inflated grid and overlays: keeps the
    /// fewest waypoints such that every straight leg crosses only unblocked cells.
    pub fn simplify(&mut self, map: &InflatedMap, overlays: &[Overlay], path: &Path) -> Path {
        self.rasterise(map, overlays);
        let cells = &path.cells;
        if cells.len() <= 2 {
            return path.clone();
        }
        let mut out = vec![cells[0]];
        let mut i = 0;
        while i + 1 < cells.len() {
            let mut j = i + 1;
            while j + 1 < cells.len() && self.line_of_sight(map, cells[i], cells[j + 1]) {
                j += 1;
            }
            out.push(cells[j]);
            i = j;
        }
        make_path(map.grid(), out)
    }

    /// Whether the straight segment between two cell centres crosses only unblocked cells (no
    /// corner cutting where it passes exactly through a cell corner).
    pub fn line_of_sight(&self, map: &InflatedMap, a: Cell, b: Cell) -> bool {
        let blocked = |x: i64, y: i64| {
            x < 0
                || y < 0
                || x >= i64::from(map.grid.width())
                || y >= i64::from(map.grid.height())
                || map.is_blocked(Cell {
                    x: x as u32,
                    y: y as u32,
                })
                || self.overlay_at(x as u32, y as u32).is_some()
        };
        let (mut x, mut y) = (i64::from(a.x), i64::from(a.y));
        let (nx, ny) = ((i64::from(b.x) - x).abs(), (i64::from(b.y) - y).abs());
        let (sx, sy) = ((i64::from(b.x) - x).signum(), (i64::from(b.y) - y).signum());
        if blocked(x, y) {
            return false;
        }
        let (mut ix, mut iy) = (0i64, 0i64);
        while ix < nx || iy < ny {
            let decision = (1 + 2 * ix) * ny - (1 + 2 * iy) * nx;
            if decision == 0 {
                if blocked(x + sx, y) || blocked(x, y + sy) {
                    return false;
                }
                x += sx;
                y += sy;
                ix += 1;
                iy += 1;
            } else if decision < 0 {
                x += sx;
                ix += 1;
            } else {
                y += sy;
                iy += 1;
            }
            if blocked(x, y) {
                return false;
            }
        }
        true
    }

    fn endpoint(
        &self,
        map: &InflatedMap,
        overlays: &[Overlay],
        which: Endpoint,
        p: Point2<f64>,
    ) -> std::result::Result<usize, PlanError> {
        let (x_m, y_m) = (p.x, p.y);
        if !(x_m.is_finite() && y_m.is_finite()) {
            return Err(PlanError::NotFinite { which, x_m, y_m });
        }
        let cell = map
            .grid
            .world_to_cell(x_m, y_m)
            .ok_or(PlanError::OutsideMap { which, x_m, y_m })?;
        if map.is_blocked(cell) {
            return Err(PlanError::InCollision {
                which,
                x_m,
                y_m,
                by: None,
            });
        }
        if let Some(k) = self.overlay_at(cell.x, cell.y) {
            let by = overlays.get(k).map(|o| o.id.clone());
            return Err(PlanError::InCollision {
                which,
                x_m,
                y_m,
                by,
            });
        }
        Ok(cell.y as usize * map.grid.width() as usize + cell.x as usize)
    }

    #[inline]
    fn overlay_at(&self, x: u32, y: u32) -> Option<usize> {
        let (x0, y0, x1, y1) = self.ubox;
        if x < x0 || y < y0 || x >= x1 || y >= y1 {
            return None;
        }
        self.rasters.iter().position(|r| r.hit(x, y))
    }

    fn rasterise(&mut self, map: &InflatedMap, overlays: &[Overlay]) {
        self.rasters.clear();
        self.ubox = (u32::MAX, u32::MAX, 0, 0);
        let grid = &map.grid;
        let res = grid.resolution_m();
        // Half a cell more than the radius so that a zero-width segment always blocks an
        // 8-connected chain of cells (which, with no corner cutting, is a wall).
        let margin = map.radius_m + 0.5 * res;
        for o in overlays {
            let mut r = Raster {
                x0: 0,
                y0: 0,
                w: 0,
                h: 0,
                bits: BitSet::default(),
            };
            if o.is_valid() && grid.width() > 0 && grid.height() > 0 {
                let (lo, hi) = o.bounds();
                // bounding box of the inflated shape in grid coordinates (handles origin yaw)
                let corners = [
                    (lo.x - margin, lo.y - margin),
                    (hi.x + margin, lo.y - margin),
                    (lo.x - margin, hi.y + margin),
                    (hi.x + margin, hi.y + margin),
                ];
                let (mut gx0, mut gy0, mut gx1, mut gy1) = (
                    f64::INFINITY,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    f64::NEG_INFINITY,
                );
                for (x, y) in corners {
                    let (gx, gy) = grid.world_to_grid(x, y);
                    gx0 = gx0.min(gx);
                    gy0 = gy0.min(gy);
                    gx1 = gx1.max(gx);
                    gy1 = gy1.max(gy);
                }
                let clamp = |v: f64, hi: u32| v.floor().clamp(0.0, f64::from(hi)) as u32;
                let (x0, y0) = (clamp(gx0, grid.width()), clamp(gy0, grid.height()));
                let (x1, y1) = (
                    clamp(gx1 + 1.0, grid.width()),
                    clamp(gy1 + 1.0, grid.height()),
                );
                if x1 > x0 && y1 > y0 {
                    r = Raster {
                        x0,
                        y0,
                        w: x1 - x0,
                        h: y1 - y0,
                        bits: BitSet::new(((x1 - x0) * (y1 - y0)) as usize),
                    };
                    for y in y0..y1 {
                        for x in x0..x1 {
                            if o.distance_m(grid.cell_to_world(Cell { x, y })) <= margin {
                                r.bits.set(((y - y0) * r.w + (x - x0)) as usize);
                            }
                        }
                    }
                    let u = &mut self.ubox;
                    *u = (u.0.min(x0), u.1.min(y0), u.2.max(x1), u.3.max(y1));
                }
            }
            self.rasters.push(r);
        }
    }

    fn prepare(&mut self, n: usize) {
        if self.g.len() < n {
            self.g.resize(n, 0.0);
            self.parent.resize(n, 0);
            self.state.resize(n, 0);
        }
        self.generation = self.generation.wrapping_add(1);
        if self.generation >= (u32::MAX >> 1) || self.generation == 0 {
            self.state.iter_mut().for_each(|s| *s = 0);
            self.generation = 1;
        }
        self.heap.clear();
        self.expanded = 0;
    }

    /// A* from flat index `s` to `t`; true when `t` was reached. Fills g/parent.
    fn search(&mut self, map: &InflatedMap, s: usize, t: usize, use_overlays: bool) -> bool {
        let (w, h) = (map.grid.width() as usize, map.grid.height() as usize);
        self.prepare(w * h);
        let open = self.generation << 1;
        let closed = open | 1;
        let (tx, ty) = ((t % w) as i64, (t / w) as i64);
        let heur = |i: usize| {
            let dx = ((i % w) as i64 - tx).unsigned_abs() as f64;
            let dy = ((i / w) as i64 - ty).unsigned_abs() as f64;
            let (lo, hi) = if dx < dy { (dx, dy) } else { (dy, dx) };
            hi + (SQRT2 - 1.0) * lo
        };
        let overlays = use_overlays && !self.rasters.is_empty();
        let free = |this: &Self, x: usize, y: usize| -> bool {
            let i = y * w + x;
            !(map.blocked_idx(i) || overlays && this.overlay_at(x as u32, y as u32).is_some())
        };
        self.g[s] = 0.0;
        self.state[s] = open;
        self.parent[s] = s as u32;
        let h0 = heur(s);
        self.heap
            .push(Reverse((h0.to_bits(), h0.to_bits(), s as u32)));
        while let Some(Reverse((_, _, ci))) = self.heap.pop() {
            let c = ci as usize;
            if self.state[c] == closed {
                continue;
            }
            self.state[c] = closed;
            self.expanded += 1;
            if c == t {
                return true;
            }
            let (x, y) = (c % w, c / w);
            let gc = self.g[c];
            // orthogonal neighbours: E, W, N, S
            let e = x + 1 < w && free(self, x + 1, y);
            let wv = x > 0 && free(self, x - 1, y);
            let n = y + 1 < h && free(self, x, y + 1);
            let sv = y > 0 && free(self, x, y - 1);
            let relax = |this: &mut Self, ni: usize, cost: f64| {
                let st = this.state[ni];
                if st == closed {
                    return;
                }
                let ng = gc + cost;
                if st != open || ng < this.g[ni] {
                    this.g[ni] = ng;
                    this.parent[ni] = ci;
                    this.state[ni] = open;
                    let hh = heur(ni);
                    this.heap
                        .push(Reverse(((ng + hh).to_bits(), hh.to_bits(), ni as u32)));
                }
            };
            if e {
                relax(self, c + 1, 1.0);
            }
            if wv {
                relax(self, c - 1, 1.0);
            }
            if n {
                relax(self, c + w, 1.0);
            }
            if sv {
                relax(self, c - w, 1.0);
            }
            if e && n && free(self, x + 1, y + 1) {
                relax(self, c + w + 1, SQRT2);
            }
            if wv && n && free(self, x - 1, y + 1) {
                relax(self, c + w - 1, SQRT2);
            }
            if e && sv && free(self, x + 1, y - 1) {
                relax(self, c - w + 1, SQRT2);
            }
            if wv && sv && free(self, x - 1, y - 1) {
                relax(self, c - w - 1, SQRT2);
            }
        }
        false
    }

    fn reconstruct(&self, map: &InflatedMap, s: usize, t: usize) -> Path {
        let w = map.grid.width() as usize;
        let mut idx = vec![t];
        let mut c = t;
        while c != s {
            c = self.parent[c] as usize;
            idx.push(c);
            if idx.len() > self.g.len() {
                break; // defensive: a corrupt parent chain must not loop forever
            }
        }
        idx.reverse();
        let cells = idx
            .into_iter()
            .map(|i| Cell {
                x: (i % w) as u32,
                y: (i / w) as u32,
            })
            .collect();
        make_path(&map.grid, cells)
    }
}

fn make_path(grid: &OccupancyGrid, cells: Vec<Cell>) -> Path {
    let points: Vec<Point2<f64>> = cells.iter().map(|&c| grid.cell_to_world(c)).collect();
    let length_m = points.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    Path {
        cells,
        points,
        length_m,
    }
}
