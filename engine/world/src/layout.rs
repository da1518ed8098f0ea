//! Reproducible floor maps from a small layout description (`buildings.d/<b>/layout.yaml`):
//! rooms as rectangles whose outlines become walls, openings cut into walls (doors, corridor
//! mouths), and interior blocks (pillars, counters) that are part of the building. The same layout
//! always gives the same bytes, so the committed maps can be checked against their layout.
//!
//! Rasterisation, in order, on a grid covering `[0, size_m[0]] × [0, size_m[1]]` (map origin at
//! 0, 0): every cell unknown; cells whose centre lies inside a room free; cells whose centre lies
//! within half the wall thickness of a room's outline occupied; cells within half the wall
//! thickness (plus one cell) of an opening segment, between its ends, free again; cells inside a
//! block occupied. Rooms sharing an edge share one wall.

use std::path::{Path, PathBuf};

use bumble_geom::{Cell, OccupancyGrid, Pose2};
use serde::{Deserialize, Serialize};

use crate::error::WorldError;

/// The layout of a whole building (`layout.yaml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BuildingLayout {
    /// The floors.
    pub floors: Vec<FloorLayout>,
}

/// The layout of one floor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FloorLayout {
    /// Floor number; the map is written to `maps/floor<id>.yaml`.
    pub id: i32,
    /// Extent of the map `[width_m, height_m]`, from the origin (0, 0).
    pub size_m: [f64; 2],
    /// Metres per cell.
    #[serde(default = "FloorLayout::resolution_m")]
    pub resolution_m: f64,
    /// Thickness of every wall.
    #[serde(default = "FloorLayout::wall_thickness_m")]
    pub wall_thickness_m: f64,
    /// Rooms (corridors too): free inside, walled on their outline.
    pub rooms: Vec<Rect>,
    /// Gaps cut into walls: doors, corridor openings.
    #[serde(default)]
    pub openings: Vec<Opening>,
    /// Obstacles that are part of the building (pillars, fixed counters).
    #[serde(default)]
    pub blocks: Vec<Rect>,
}

impl FloorLayout {
    fn resolution_m() -> f64 {
        0.05
    }
    fn wall_thickness_m() -> f64 {
        0.2
    }
}

/// A named axis-aligned rectangle `[x0, y0, x1, y1]` in metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rect {
    /// Name (`reception`, `corridor`, `pillar_1`).
    pub name: String,
    /// `[x0, y0, x1, y1]`, any corner order.
    pub rect: [f64; 4],
}

impl Rect {
    fn bounds(&self) -> (f64, f64, f64, f64) {
        let [a, b, c, d] = self.rect;
        (a.min(c), b.min(d), a.max(c), b.max(d))
    }
}

/// A gap in a wall: the segment from `from` to `to` along the wall line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Opening {
    /// Name (`door_kitchen`, `elevator_main`).
    #[serde(default)]
    pub name: Option<String>,
    /// One end `[x_m, y_m]`.
    pub from: [f64; 2],
    /// The other end `[x_m, y_m]`.
    pub to: [f64; 2],
}

impl BuildingLayout {
    /// Reads and checks a layout file.
    pub fn load(path: &Path) -> Result<Self, WorldError> {
        let text = std::fs::read_to_string(path).map_err(|e| WorldError::Io {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let layout: BuildingLayout =
            serde_saphyr::from_str(&text).map_err(|e| WorldError::Layout {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
        layout.validate().map_err(|message| WorldError::Layout {
            path: path.to_path_buf(),
            message,
        })?;
        Ok(layout)
    }

    /// Checks every floor: sizes and thicknesses positive and finite, rectangles non-empty and on
    /// the map, floor ids unique. The first problem is returned.
    pub fn validate(&self) -> Result<(), String> {
        let mut ids = std::collections::BTreeSet::new();
        if self.floors.is_empty() {
            return Err("the layout has no floors".into());
        }
        for f in &self.floors {
            if !ids.insert(f.id) {
                return Err(format!("floor {} is listed twice", f.id));
            }
            f.validate().map_err(|m| format!("floor {}: {m}", f.id))?;
        }
        Ok(())
    }
}

impl FloorLayout {
    /// Checks sizes, thickness and rectangles (see [`BuildingLayout::validate`]).
    pub fn validate(&self) -> Result<(), String> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !(pos(self.size_m[0]) && pos(self.size_m[1])) {
            return Err(format!(
                "size_m {:?} must be two positive numbers",
                self.size_m
            ));
        }
        if !pos(self.resolution_m) {
            return Err(format!(
                "resolution_m {} must be positive",
                self.resolution_m
            ));
        }
        if !(self.wall_thickness_m.is_finite() && self.wall_thickness_m >= 0.0) {
            return Err(format!(
                "wall_thickness_m {} must be ≥ 0",
                self.wall_thickness_m
            ));
        }
        let cells = (self.size_m[0] / self.resolution_m) * (self.size_m[1] / self.resolution_m);
        if cells > 64e6 {
            return Err(format!(
                "{}×{} m at {} m per cell is {cells:.0} cells; keep maps under 64 million cells",
                self.size_m[0], self.size_m[1], self.resolution_m
            ));
        }
        if self.rooms.is_empty() {
            return Err("no rooms".into());
        }
        for (what, r) in self
            .rooms
            .iter()
            .map(|r| ("room", r))
            .chain(self.blocks.iter().map(|b| ("block", b)))
        {
            if r.rect.iter().any(|v| !v.is_finite()) {
                return Err(format!("{what} `{}` has a non-finite corner", r.name));
            }
            let (x0, y0, x1, y1) = r.bounds();
            if x1 - x0 <= 0.0 || y1 - y0 <= 0.0 {
                return Err(format!("{what} `{}` {:?} is empty", r.name, r.rect));
            }
            if x0 < 0.0 || y0 < 0.0 || x1 > self.size_m[0] || y1 > self.size_m[1] {
                return Err(format!(
                    "{what} `{}` {:?} reaches outside the map (0..{}, 0..{})",
                    r.name, r.rect, self.size_m[0], self.size_m[1]
                ));
            }
        }
        for o in &self.openings {
            if o.from.iter().chain(&o.to).any(|v| !v.is_finite()) {
                return Err(format!(
                    "opening `{}` has a non-finite end",
                    o.name.as_deref().unwrap_or("?")
                ));
            }
        }
        Ok(())
    }
}

/// Rasterises a floor layout (see the module docs for the rules). An invalid layout (check it
/// with [`FloorLayout::validate`]) gives whatever its numbers draw, never a panic; a non-positive
/// size gives a 1×1 unknown grid.
pub fn generate_floor(layout: &FloorLayout) -> OccupancyGrid {
    let res = if layout.resolution_m.is_finite() && layout.resolution_m > 0.0 {
        layout.resolution_m
    } else {
        0.05
    };
    let cells = |m: f64| {
        let n = (m / res).round();
        if n.is_finite() && n >= 1.0 {
            (n as u32).min(20_000)
        } else {
            1
        }
    };
    let (w, h) = (cells(layout.size_m[0]), cells(layout.size_m[1]));
    let mut data = vec![bumble_geom::map::UNKNOWN; w as usize * h as usize];
    let centre = |i: u32| (f64::from(i) + 0.5) * res;
    // cell index range whose centres lie in [a, b]
    let span = |a: f64, b: f64, n: u32| -> (u32, u32) {
        let lo = ((a / res) - 0.5).ceil().max(0.0);
        let hi = ((b / res) - 0.5).floor().min(f64::from(n) - 1.0);
        if !(lo.is_finite() && hi.is_finite()) || hi < lo {
            (1, 0)
        } else {
            (lo as u32, hi as u32)
        }
    };
    let mut fill = |x0: f64, y0: f64, x1: f64, y1: f64, v: i8, pred: &dyn Fn(f64, f64) -> bool| {
        let (cx0, cx1) = span(x0, x1, w);
        let (cy0, cy1) = span(y0, y1, h);
        if cx1 < cx0 || cy1 < cy0 {
            return;
        }
        for cy in cy0..=cy1 {
            for cx in cx0..=cx1 {
                if pred(centre(cx), centre(cy)) {
                    data[cy as usize * w as usize + cx as usize] = v;
                }
            }
        }
    };
    let half = layout.wall_thickness_m.max(0.0) / 2.0;
    let any = |_: f64, _: f64| true;
    for r in &layout.rooms {
        let (x0, y0, x1, y1) = r.bounds();
        fill(x0, y0, x1, y1, bumble_geom::map::FREE, &any);
    }
    for r in &layout.rooms {
        let (x0, y0, x1, y1) = r.bounds();
        // the outline as four bands, corners included
        fill(
            x0 - half,
            y0 - half,
            x1 + half,
            y0 + half,
            bumble_geom::map::OCCUPIED,
            &any,
        );
        fill(
            x0 - half,
            y1 - half,
            x1 + half,
            y1 + half,
            bumble_geom::map::OCCUPIED,
            &any,
        );
        fill(
            x0 - half,
            y0 - half,
            x0 + half,
            y1 + half,
            bumble_geom::map::OCCUPIED,
            &any,
        );
        fill(
            x1 - half,
            y0 - half,
            x1 + half,
            y1 + half,
            bumble_geom::map::OCCUPIED,
            &any,
        );
    }
    let reach = half + res;
    for o in &layout.openings {
        let ([ax, ay], [bx, by]) = (o.from, o.to);
        let (dx, dy) = (bx - ax, by - ay);
        let len2 = dx * dx + dy * dy;
        let inside = move |x: f64, y: f64| {
            if len2 <= 0.0 {
                return false;
            }
            let t = ((x - ax) * dx + (y - ay) * dy) / len2;
            if !(0.0..=1.0).contains(&t) {
                return false;
            }
            let (px, py) = (ax + t * dx, ay + t * dy);
            (x - px).hypot(y - py) <= reach
        };
        fill(
            ax.min(bx) - reach,
            ay.min(by) - reach,
            ax.max(bx) + reach,
            ay.max(by) + reach,
            bumble_geom::map::FREE,
            &inside,
        );
    }
    for b in &layout.blocks {
        let (x0, y0, x1, y1) = b.bounds();
        fill(x0, y0, x1, y1, bumble_geom::map::OCCUPIED, &any);
    }
    // Invariant, not input: w, h ≥ 1, data has w·h cells, res is positive and finite and the
    // origin is 0, which are all OccupancyGrid::new checks.
    #[allow(clippy::expect_used)]
    OccupancyGrid::new(w, h, res, Pose2::new(0.0, 0.0, 0.0), data)
        .expect("generated grid dimensions are consistent")
}

/// Whether a cell of a generated grid is free (helper for tests and tools).
pub fn is_free_at(grid: &OccupancyGrid, x_m: f64, y_m: f64) -> bool {
    grid.world_to_cell(x_m, y_m)
        .is_some_and(|c: Cell| grid.is_free(c))
}

/// Reads `<building_dir>/layout.yaml` and writes every floor's map as
/// `<out_dir>/maps/floor<id>.yaml` + `.pgm` (map_server format). Returns the YAML paths.
pub fn generate_building_maps_into(
    building_dir: &Path,
    out_dir: &Path,
) -> Result<Vec<PathBuf>, WorldError> {
    let layout = BuildingLayout::load(&building_dir.join("layout.yaml"))?;
    let maps = out_dir.join("maps");
    std::fs::create_dir_all(&maps).map_err(|e| WorldError::Io {
        path: maps.clone(),
        message: e.to_string(),
    })?;
    let mut out = Vec::new();
    for f in &layout.floors {
        let grid = generate_floor(f);
        let path = maps.join(format!("floor{}.yaml", f.id));
        grid.save(&path).map_err(|source| WorldError::Map {
            floor: f.id,
            path: path.clone(),
            source,
        })?;
        out.push(path);
    }
    Ok(out)
}

/// Regenerates a building's committed maps in place: `<building_dir>/maps/floor<id>.yaml`.
pub fn generate_building_maps(building_dir: &Path) -> Result<Vec<PathBuf>, WorldError> {
    generate_building_maps_into(building_dir, building_dir)
}
