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

pub use bumble_bundle::layout::{BuildingLayout, FloorLayout, Opening, Rect, parse_layout};

use crate::error::WorldError;

/// Reads and checks a layout file with the bundle's parser (the one `bumble lint` runs), so
/// what lint accepts is what is generated. Every problem is in the error, each at its
/// `file:line:col`; `shown` is the name used for the file in them (e.g. the path relative to
/// the bundle root).
pub fn load_layout(path: &Path, shown: &str) -> Result<BuildingLayout, WorldError> {
    let text = std::fs::read_to_string(path).map_err(|e| WorldError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let (layout, diags) = parse_layout(shown, &text);
    match layout {
        Some(l) => Ok(l),
        None => Err(WorldError::Layout {
            path: path.to_path_buf(),
            message: format!(
                "{} problem(s):\n{}",
                diags.len(),
                diags
                    .iter()
                    .map(|d| format!(
                        "  {}:{}:{}: {}[{}]: {}{}",
                        d.file,
                        d.line,
                        d.column,
                        match d.severity {
                            bumble_bundle::Severity::Error => "error",
                            bumble_bundle::Severity::Warning => "warning",
                            bumble_bundle::Severity::Note => "note",
                        },
                        d.code,
                        d.message,
                        d.hint
                            .as_deref()
                            .map(|h| format!(" (hint: {h})"))
                            .unwrap_or_default()
                    ))
                    .collect::<Vec<_>>()
                    .join("\n")
            ),
            diagnostics: diags,
            text,
        }),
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
    let path = building_dir.join("layout.yaml");
    let layout = load_layout(&path, &path.display().to_string())?;
    write_maps(&layout, out_dir)
}

/// Writes every floor of a checked layout as `<out_dir>/maps/floor<id>.yaml` + `.pgm`.
pub fn write_maps(layout: &BuildingLayout, out_dir: &Path) -> Result<Vec<PathBuf>, WorldError> {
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
