//! Grid path planning: A* over 8-connected cells with the octile heuristic, on a map inflated by
//! the robot's radius ([`InflatedMap`], computed once per map and radius with an exact Euclidean
//! distance transform and stored as a bitset), with dynamic [`Overlay`]s rasterised per query into
//! small bounding-box bitsets instead of copying the map.
//!
//! A [`Planner`] owns reusable scratch buffers (one u64 per cell: unreached, closed by an overlay,
//! or cost so far; only the cells a search touched are reset), so repeated queries allocate
//! nothing. Costs are exact integers (a Pell approximation of √2 chosen per map so that integer
//! and real costs order identically, see `MoveCosts`), which lets the open list be a monotone
//! radix heap, last-in-first-out among equal f (deepest first, so open floors expand about the
//! path only), and paths be rebuilt from costs alone. The map is stored with a one-cell blocked
//! border, so neighbour indices are fixed offsets with no edge tests.
//!
//! Diagonal moves never cut a corner: both orthogonal neighbours must be free. When overlays make
//! the goal unreachable, the planner re-plans without them and reports the overlays on that path as
//! the blockers ([`PlanError::Blocked`]), distinct from a static map with no path at all.

use std::fmt;

use nalgebra::Point2;

use crate::error::{Error, Result};
use crate::map::{Cell, OccupancyGrid};
use crate::shape::Overlay;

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
    /// Blocked cells of the grid padded by a one-cell blocked border: cell (x, y) is bit
    /// `(y + 1) * pw + x + 1`, so every neighbour of an in-grid cell is a valid index.
    blocked: BitSet,
    /// Padded width, `width + 2`.
    pw: usize,
    /// Integer move costs (see [`MoveCosts`]).
    costs: MoveCosts,
}

/// Integer costs of a straight and a diagonal move: `diag / straight` is a convergent of the
/// continued fraction of √2 (a ratio of Pell numbers) with `straight` larger than the number of
/// cells plus width and height of the map. By the best-approximation property of convergents,
/// `|q√2 − p| ≥ |straight·√2 − diag| = ε` for every integer `p` and `0 < q < straight`, so two
/// move mixes (a straight, b diagonal) and (a', b') with `|b − b'| < straight` (always true for
/// the costs A* compares: a simple path has fewer diagonal moves than there are cells) satisfy
/// `|straight·Δreal| ≥ straight·ε > |Δb|·ε ≥ |Δinteger − straight·Δreal|`: the integer costs order
/// and tie exactly as the real costs `a + b√2` do, so integer A* is exactly optimal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct MoveCosts {
    straight: u64,
    diag: u64,
}

impl MoveCosts {
    /// The smallest Pell convergent whose denominator exceeds `bound`, capped where the largest
    /// f-value, at most `bound` diagonal moves, would overflow u64 (only for grids above ~2·10⁹
    /// cells, where exactness then holds for paths with fewer than ~10⁹ diagonal moves).
    fn for_bound(bound: u64) -> Self {
        let (mut q0, mut p0, mut q, mut p) = (0u64, 1u64, 1u64, 1u64);
        while q <= bound {
            let (q1, p1) = (2 * q + q0, 2 * p + p0);
            if p1.checked_mul(bound.max(1)).is_none() {
                break;
            }
            (q0, p0, q, p) = (q, p, q1, p1);
        }
        MoveCosts {
            straight: q,
            diag: p,
        }
    }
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
        let (pw, ph) = (w + 2, h + 2);
        if pw * ph > u32::MAX as usize {
            return Err(Error::input(format!(
                "grid of {w}x{h} cells is too large to plan on (max 2^32 cells)"
            )));
        }
        let mut blocked = BitSet::new(pw * ph);
        for x in 0..pw {
            blocked.set(x);
            blocked.set((ph - 1) * pw + x);
        }
        for y in 0..ph {
            blocked.set(y * pw);
            blocked.set(y * pw + pw - 1);
        }
        let pad = |i: usize| (i / w.max(1) + 1) * pw + i % w.max(1) + 1;
        let r_cells = radius_m / map.resolution_m();
        let data = map.data();
        if r_cells < 1.0 {
            // No other cell centre is within the radius: only the obstacles themselves.
            for (i, _) in data
                .iter()
                .enumerate()
                .filter(|(_, v)| !(0..=crate::map::FREE_MAX).contains(*v))
            {
                blocked.set(pad(i));
            }
        } else {
            let d2 = squared_distance_transform(w, h, |i| {
                !(0..=crate::map::FREE_MAX).contains(&data[i])
            });
            let lim = r_cells * r_cells + 1e-9;
            for (i, d) in d2.iter().enumerate() {
                if f64::from(*d) <= lim {
                    blocked.set(pad(i));
                }
            }
        }
        Ok(InflatedMap {
            grid: map.clone(),
            radius_m,
            blocked,
            pw,
            costs: MoveCosts::for_bound((w * h + w + h) as u64),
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
        self.grid.index(cell).is_none() || self.blocked.get(self.padded(cell))
    }

    /// Number of blocked cells (for diagnostics).
    pub fn blocked_count(&self) -> usize {
        let (w, h) = (self.grid.width() as usize, self.grid.height() as usize);
        self.blocked.count_ones() - (2 * (w + 2) + 2 * h)
    }

    /// Index of an in-grid cell in the padded arrays.
    #[inline]
    fn padded(&self, cell: Cell) -> usize {
        (cell.y as usize + 1) * self.pw + cell.x as usize + 1
    }
}

/// Exact squared Euclidean distance (in cells) to the nearest obstacle cell, Felzenszwalb &
/// Huttenlocher's separable transform. Distances saturate at a large value when there is none.
pub(crate) fn squared_distance_transform(
    w: usize,
    h: usize,
    is_obstacle: impl Fn(usize) -> bool,
) -> Vec<f32> {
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

/// Whether some pose the robot fits at (free on `map`, at least its radius plus 2 cm from every
/// overlay) lies within `reach_m` of `p`: rings from the robot radius out to `reach_m` in 4 cm
/// steps, 48 headings each. Lint warns about objects and panels that fail it (the simulator's
/// random placement uses the same rule with an 8 cm margin).
pub fn reachable_within(
    map: &InflatedMap,
    overlays: &[Overlay],
    p: Point2<f64>,
    reach_m: f64,
) -> bool {
    let radius = map.radius_m();
    let mut r = radius;
    while r <= reach_m {
        for k in 0..48 {
            let a = f64::from(k) * std::f64::consts::TAU / 48.0;
            let q = Point2::new(p.x + a.cos() * r, p.y + a.sin() * r);
            let free = map
                .grid()
                .world_to_cell(q.x, q.y)
                .is_some_and(|c| !map.is_blocked(c))
                && overlays.iter().all(|o| o.distance_m(q) >= radius + 0.02);
            if free {
                return true;
            }
        }
        r += 0.04;
    }
    false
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

/// Node value of a cell no search has reached (every node is this between searches).
const UNSEEN: u64 = u64::MAX;
/// Node value of a cell closed by an overlay in this search. Nodes reached by the search hold
/// `g + 1` (the integer cost so far, plus one), so a relaxation `g' + 1 < value` never enters a
/// wall, and a closed node (whose `g` is final) never improves either.
const WALL: u64 = 0;

/// A monotone radix heap over u64 keys (A* f-values, never below the last key popped, since the
/// heuristic is consistent) with last-in-first-out order among equal keys: among equal f, the
/// node pushed last, the deepest one, comes first, so open grids expand little more than the path.
#[derive(Default)]
struct RadixQueue {
    last: u64,
    /// Bucket 0 holds keys equal to `last`, bucket i keys whose highest bit differing from
    /// `last` is bit i − 1.
    buckets: Vec<Vec<(u64, u32)>>,
    /// Bit i set when bucket i is not empty.
    nonempty: u128,
}

impl RadixQueue {
    fn clear(&mut self) {
        self.buckets.resize_with(65, Vec::new);
        for b in &mut self.buckets {
            b.clear();
        }
        self.last = 0;
        self.nonempty = 0;
    }

    #[inline]
    fn bucket(last: u64, key: u64) -> usize {
        (64 - (key ^ last).leading_zeros()) as usize
    }

    #[inline]
    fn push(&mut self, key: u64, value: u32) {
        debug_assert!(key >= self.last, "radix heap keys must be monotone");
        let b = Self::bucket(self.last, key);
        if let Some(v) = self.buckets.get_mut(b) {
            v.push((key, value));
            self.nonempty |= 1 << b;
        }
    }

    #[inline]
    fn pop(&mut self) -> Option<(u64, u32)> {
        if self.nonempty & 1 == 0 {
            if self.nonempty == 0 {
                return None;
            }
            let i = self.nonempty.trailing_zeros() as usize;
            let moved = std::mem::take(self.buckets.get_mut(i)?);
            let last = moved.iter().map(|e| e.0).min()?;
            self.last = last;
            self.nonempty &= !(1 << i);
            for &(k, v) in &moved {
                let b = Self::bucket(last, k);
                if let Some(dst) = self.buckets.get_mut(b) {
                    dst.push((k, v));
                    self.nonempty |= 1 << b;
                }
            }
            let mut moved = moved;
            moved.clear();
            self.buckets[i] = moved;
        }
        let b0 = self.buckets.first_mut()?;
        let e = b0.pop();
        if b0.is_empty() {
            self.nonempty &= !1;
        }
        e
    }
}

/// Exact division by a fixed divisor (Lemire, Kaser & Kurz, "Faster remainder by direct
/// computation", 2019): exact for every 32-bit numerator and divisor.
#[derive(Clone, Copy)]
struct FastDiv {
    m: u64,
}

impl FastDiv {
    fn new(d: u32) -> Self {
        FastDiv {
            m: (u64::MAX / u64::from(d.max(1))).wrapping_add(1),
        }
    }

    #[inline]
    fn div(self, n: u32) -> u32 {
        ((u128::from(self.m) * u128::from(n)) >> 64) as u32
    }
}

#[derive(Clone)]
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
    /// Per padded cell: [`UNSEEN`], [`WALL`] or `g + 1`.
    nodes: Vec<u64>,
    /// Indices of the nodes the last search changed, to reset before the next.
    touched: Vec<u32>,
    queue: RadixQueue,
    rasters: Vec<Raster>,
    // union bounding box of rasters: x0, y0, x1 (excl), y1 (excl)
    ubox: (u32, u32, u32, u32),
    expanded: usize,
    /// Overlays rasterised before, newest last: a raster depends only on the overlay, the grid's
    /// geometry and the margin, so an overlay that stays put (furniture, a closed door) is
    /// rasterised once, not once a query.
    raster_memo: std::collections::VecDeque<(RasterKey, Overlay, Raster)>,
}

/// What besides the overlay a raster depends on: the grid's size, resolution and origin, and
/// the margin (as bits, so equal means bit-for-bit equal).
#[derive(Clone, Copy, PartialEq, Eq)]
struct RasterKey {
    width: u32,
    height: u32,
    bits: [u64; 5],
}

/// Rasters kept by one planner (a few floors' furniture, doors and objects).
const RASTER_MEMO_LEN: usize = 512;

impl fmt::Debug for Planner {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Planner")
            .field("capacity_cells", &self.nodes.len())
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
    ) -> std::result::Result<Cell, PlanError> {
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
        Ok(cell)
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
        let o = grid.origin();
        let key = RasterKey {
            width: grid.width(),
            height: grid.height(),
            bits: [res, o.x_m, o.y_m, o.yaw_rad, margin].map(f64::to_bits),
        };
        for o in overlays {
            let known = self
                .raster_memo
                .iter()
                .rev()
                .find(|(k, m, _)| *k == key && m == o)
                .map(|(_, _, r)| r.clone());
            let r = match known {
                Some(r) => r,
                None => {
                    let r = Self::raster(grid, margin, o);
                    if self.raster_memo.len() >= RASTER_MEMO_LEN {
                        self.raster_memo.pop_front();
                    }
                    self.raster_memo.push_back((key, o.clone(), r.clone()));
                    r
                }
            };
            if r.w > 0 && r.h > 0 {
                let u = &mut self.ubox;
                *u = (
                    u.0.min(r.x0),
                    u.1.min(r.y0),
                    u.2.max(r.x0 + r.w),
                    u.3.max(r.y0 + r.h),
                );
            }
            self.rasters.push(r);
        }
    }

    /// The cells of `grid` whose centres lie within `margin` of an overlay (empty for an invalid
    /// overlay or one off the grid).
    fn raster(grid: &OccupancyGrid, margin: f64, o: &Overlay) -> Raster {
        let mut r = Raster {
            x0: 0,
            y0: 0,
            w: 0,
            h: 0,
            bits: BitSet::default(),
        };
        if !(o.is_valid() && grid.width() > 0 && grid.height() > 0) {
            return r;
        }
        let (lo, hi) = o.bounds();
        // bounding box of the inflated shape in grid coordinates
        let (gx0, gy0, gx1, gy1) = grid.grid_box(lo, hi, margin);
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
        }
        r
    }

    /// Resets the nodes the last search touched (all of them when that is cheaper) and makes room.
    fn prepare(&mut self, n: usize) {
        if self.touched.len() > self.nodes.len() / 8 {
            self.nodes.fill(UNSEEN);
        } else {
            for &i in &self.touched {
                if let Some(v) = self.nodes.get_mut(i as usize) {
                    *v = UNSEEN;
                }
            }
        }
        self.touched.clear();
        if self.nodes.len() < n {
            self.nodes.resize(n, UNSEEN);
        }
        self.queue.clear();
        self.expanded = 0;
    }

    /// A* from `s` to `t`; true when `t` was reached. Leaves `g + 1` in the nodes it reached
    /// (and overlay cells as [`WALL`] when `use_overlays`), for [`Self::reconstruct`].
    fn search(&mut self, map: &InflatedMap, s: Cell, t: Cell, use_overlays: bool) -> bool {
        let pw = map.pw;
        let ph = map.grid.height() as usize + 2;
        self.prepare(pw * ph);
        let Planner {
            nodes,
            touched,
            queue,
            rasters,
            expanded,
            ..
        } = self;
        if use_overlays {
            for r in rasters.iter() {
                for dy in 0..r.h {
                    for dx in 0..r.w {
                        if r.bits.get((dy * r.w + dx) as usize) {
                            let i = (r.y0 + dy + 1) as usize * pw + (r.x0 + dx + 1) as usize;
                            if let Some(v) = nodes.get_mut(i) {
                                if *v == UNSEEN {
                                    touched.push(i as u32);
                                }
                                *v = WALL;
                            }
                        }
                    }
                }
            }
        }
        let nodes = &mut nodes[..pw * ph];
        let blocked = &map.blocked;
        let MoveCosts {
            straight: cs,
            diag: cd,
        } = map.costs;
        let (tx, ty) = (u64::from(t.x) + 1, u64::from(t.y) + 1);
        // octile distance in integer costs: consistent, and exact on an empty grid
        let heur = |x: u64, y: u64| -> u64 {
            let (dx, dy) = (x.abs_diff(tx), y.abs_diff(ty));
            let (lo, hi) = if dx < dy { (dx, dy) } else { (dy, dx) };
            hi * cs + lo * (cd - cs)
        };
        let div = FastDiv::new(pw as u32);
        let si = map.padded(s);
        let ti = map.padded(t) as u32;
        nodes[si] = 1;
        touched.push(si as u32);
        queue.push(heur(u64::from(s.x) + 1, u64::from(s.y) + 1), si as u32);
        let pw32 = pw as u32;
        while let Some((f, c)) = queue.pop() {
            let ci = c as usize;
            let vc = nodes[ci];
            let y = div.div(c);
            let x = c - y * pw32;
            let (x, y) = (u64::from(x), u64::from(y));
            if vc.wrapping_sub(1).wrapping_add(heur(x, y)) != f {
                continue; // stale: the node was reached more cheaply since
            }
            *expanded += 1;
            if c == ti {
                return true;
            }
            let free = |nodes: &[u64], i: usize| !blocked.get(i) && nodes[i] != WALL;
            let e = free(nodes, ci + 1);
            let wv = free(nodes, ci - 1);
            let n = free(nodes, ci + pw);
            let sv = free(nodes, ci - pw);
            macro_rules! relax {
                ($i:expr, $step:expr, $nx:expr, $ny:expr) => {{
                    let i = $i;
                    let ng = vc + $step;
                    let old = nodes[i];
                    if ng < old {
                        if old == UNSEEN {
                            touched.push(i as u32);
                        }
                        nodes[i] = ng;
                        queue.push(ng - 1 + heur($nx, $ny), i as u32);
                    }
                }};
            }
            if e {
                relax!(ci + 1, cs, x + 1, y);
            }
            if wv {
                relax!(ci - 1, cs, x - 1, y);
            }
            if n {
                relax!(ci + pw, cs, x, y + 1);
            }
            if sv {
                relax!(ci - pw, cs, x, y - 1);
            }
            if e && n && !blocked.get(ci + pw + 1) {
                relax!(ci + pw + 1, cd, x + 1, y + 1);
            }
            if wv && n && !blocked.get(ci + pw - 1) {
                relax!(ci + pw - 1, cd, x - 1, y + 1);
            }
            if e && sv && !blocked.get(ci - pw + 1) {
                relax!(ci - pw + 1, cd, x + 1, y - 1);
            }
            if wv && sv && !blocked.get(ci - pw - 1) {
                relax!(ci - pw - 1, cd, x - 1, y - 1);
            }
        }
        false
    }

    /// The path the last (successful) search found, walking back from `t` through neighbours
    /// whose cost plus the move equals the cell's: no parent pointers are stored. Every such
    /// neighbour holds its optimal cost (its cost plus the move is optimal for the cell, and no
    /// cost is below optimal), and the node that set the cell's cost is one, so the walk always
    /// continues, strictly down in cost, to `s`.
    fn reconstruct(&self, map: &InflatedMap, s: Cell, t: Cell) -> Path {
        let pw = map.pw;
        let nodes = &self.nodes;
        let blocked = &map.blocked;
        let MoveCosts {
            straight: cs,
            diag: cd,
        } = map.costs;
        let si = map.padded(s);
        let free = |i: usize| !blocked.get(i) && nodes.get(i).is_some_and(|&v| v != WALL);
        // a reached, non-wall, unblocked neighbour whose cost plus `step` is `vc`
        let pred = |i: usize, step: u64, vc: u64| {
            nodes
                .get(i)
                .is_some_and(|&v| v != WALL && v != UNSEEN && v + step == vc)
                && !blocked.get(i)
        };
        let mut c = map.padded(t);
        let mut idx = vec![c];
        while c != si {
            let Some(&vc) = nodes.get(c) else { break };
            let straight = [c + 1, c - 1, c + pw, c - pw];
            let diagonal = [
                (c + pw + 1, c + 1, c + pw),
                (c + pw - 1, c - 1, c + pw),
                (c - pw + 1, c + 1, c - pw),
                (c - pw - 1, c - 1, c - pw),
            ];
            let prev = straight.into_iter().find(|&i| pred(i, cs, vc)).or_else(|| {
                diagonal
                    .into_iter()
                    .find(|&(i, a, b)| pred(i, cd, vc) && free(a) && free(b))
                    .map(|(i, _, _)| i)
            });
            let Some(p) = prev else {
                break; // defensive: cannot happen after a successful search
            };
            c = p;
            idx.push(c);
            if idx.len() > nodes.len() {
                break;
            }
        }
        idx.reverse();
        let cells = idx
            .into_iter()
            .map(|i| Cell {
                x: (i % pw - 1) as u32,
                y: (i / pw - 1) as u32,
            })
            .collect();
        make_path(&map.grid, cells)
    }
}

fn make_path(grid: &OccupancyGrid, cells: Vec<Cell>) -> Path {
    let points: Vec<Point2<f64>> = cells.iter().map(|&c| grid.cell_to_world(c)).collect();
    // A fold from +0.0, not `sum()`: the float `Sum` of no items is -0.0, and a path of one
    // cell (start and goal in the same cell) was journaled as `"path_length_m": -0.0`.
    let length_m = points
        .windows(2)
        .map(|w| (w[1] - w[0]).norm())
        .fold(0.0, |a, d| a + d);
    Path {
        cells,
        points,
        length_m,
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_one_cell_path_has_length_plus_zero() {
        let grid = super::OccupancyGrid::new(4, 4, 0.1, crate::Pose2::default(), vec![0; 16])
            .expect("grid");
        let p = super::make_path(&grid, vec![super::Cell { x: 1, y: 1 }]);
        assert!(
            p.length_m == 0.0 && p.length_m.is_sign_positive(),
            "{}",
            p.length_m
        );
        assert_eq!(serde_json::json!(p.length_m).to_string(), "0.0");
    }

    use super::MoveCosts;

    /// Sign of `da + db·√2`, exactly.
    fn real_sign(da: i64, db: i64) -> std::cmp::Ordering {
        use std::cmp::Ordering::*;
        match (da.signum(), db.signum()) {
            (0, 0) => Equal,
            (a, b) if a >= 0 && b >= 0 => Greater,
            (a, b) if a <= 0 && b <= 0 => Less,
            // opposite signs: compare |da| with |db|·√2 by squares
            (a, _) => {
                let (l, r) = (da * da, 2 * db * db);
                if (l > r) == (a > 0) { Greater } else { Less }
            }
        }
    }

    #[test]
    fn integer_costs_order_move_mixes_like_real_costs() {
        for bound in [3u64, 10, 40] {
            let c = MoveCosts::for_bound(bound);
            assert!(c.straight > bound, "{c:?}");
            let (s, d) = (c.straight as i64, c.diag as i64);
            let lim = bound as i64;
            for a1 in 0..=lim {
                for b1 in 0..=lim {
                    for a2 in 0..=lim {
                        for b2 in 0..=lim {
                            let int = (a1 * s + b1 * d).cmp(&(a2 * s + b2 * d));
                            assert_eq!(
                                int,
                                real_sign(a1 - a2, b1 - b2),
                                "{c:?} ({a1},{b1}) ({a2},{b2})"
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn costs_are_pell_convergents_without_overflow() {
        let c = MoveCosts::for_bound(4_008_000);
        assert_eq!((c.straight, c.diag), (6_625_109, 9_369_319));
        let huge = (u32::MAX as u64) * 2;
        let c = MoveCosts::for_bound(huge);
        assert!(c.diag.checked_mul(huge).is_some());
        // diag² − 2·straight² = ±1 (Pell)
        let (s, d) = (i128::from(c.straight), i128::from(c.diag));
        assert_eq!((d * d - 2 * s * s).abs(), 1);
    }
}
