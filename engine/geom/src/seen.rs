//! Obstacles the robot sees beyond its floor map: furniture, objects on the floor, a closed
//! door. A robot knows them from a costmap (Nav2's `/global_costmap/costmap`, whose lethal cells
//! are obstacles) or from its own depth frame ([`SeenObstacles::grid_from_depth`]); the
//! simulator gives the same kind of grid for its true obstacles
//! ([`SeenObstacles::grid_of_overlays`]). `navigate_near` chooses its approach pose on the floor
//! map plus these ([`crate::approach::approach_poses`]), in process and on a robot alike.

use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::map::{OCCUPIED, OCCUPIED_MIN, OccupancyGrid, UNKNOWN};
use crate::plan::InflatedMap;
use crate::pose::Pose2;
use crate::shape::Overlay;
use nalgebra::Point2;

/// Lowest point above the floor that counts as an obstacle in a depth frame, metres (below it:
/// the floor itself, a cable, depth noise).
pub const DEPTH_OBSTACLE_MIN_HEIGHT_M: f64 = 0.05;
/// Highest point that counts as an obstacle in a depth frame, metres (above it the robot passes
/// under).
pub const DEPTH_OBSTACLE_MAX_HEIGHT_M: f64 = 1.8;
/// Furthest depth reading used for the local grid, metres (beyond it a depth camera's noise
/// grows past a cell).
pub const DEPTH_OBSTACLE_MAX_RANGE_M: f64 = 6.0;

/// A grid of seen obstacles (cells whose value is [`OCCUPIED`], 100: Nav2's lethal cost in an
/// `OccupancyGrid`; everything else, unknown included, is not an obstacle) and how far the robot
/// centre must stay from the centre of one. Its geometry is its own (a costmap's resolution and
/// origin need not be the floor map's).
#[derive(Debug, Clone)]
pub struct SeenObstacles {
    /// The lethal cells (the floor map's walls left out) inflated by the clearance.
    inflated: InflatedMap,
    obstacle_cells: usize,
    clearance_m: f64,
}

impl SeenObstacles {
    /// The obstacles of `grid` (lethal cells where the floor map is free: the map's walls are
    /// `map`'s to keep the robot from) for a robot planning on `map`: a pose is blocked
    /// when a lethal cell's centre is within the map's inflation radius plus half a map cell
    /// (the margin the planner keeps from an overlay) plus √2/2 of a grid cell (a lethal cell
    /// stands for an obstacle anywhere in it). So a pose clear of the seen obstacles is clear,
    /// for the planner, of the obstacles they were drawn from; a finer grid loses less ground
    /// next to furniture.
    pub fn new(grid: &OccupancyGrid, map: &InflatedMap) -> Result<Self> {
        let res = grid.resolution_m();
        let clearance_m = map.radius_m()
            + 0.5 * map.grid().resolution_m()
            + std::f64::consts::FRAC_1_SQRT_2 * res;
        let r_cells = clearance_m / res;
        if !(r_cells.is_finite() && r_cells < 1000.0) {
            return Err(Error::input(format!(
                "an obstacle grid of {res} m cells cannot keep {clearance_m} m clearance"
            )));
        }
        // a lethal cell where the floor map is not free is the map's own wall (a costmap's
        // static layer): the inflated map keeps the robot from it already, at its own margin
        let walls = map.grid();
        let w = grid.width() as usize;
        let data: Vec<i8> = grid
            .data()
            .iter()
            .enumerate()
            .map(|(i, &v)| {
                let lethal = v >= OCCUPIED && {
                    let c = crate::map::Cell {
                        x: (i % w.max(1)) as u32,
                        y: (i / w.max(1)) as u32,
                    };
                    let p = grid.cell_to_world(c);
                    walls
                        .world_to_cell(p.x, p.y)
                        .is_none_or(|m| walls.is_free(m))
                };
                if lethal { OCCUPIED } else { 0 }
            })
            .collect();
        let obstacle_cells = data.iter().filter(|&&v| v == OCCUPIED).count();
        let only = OccupancyGrid::new(grid.width(), grid.height(), res, grid.origin(), data)?;
        // blocked where a lethal cell's centre is within the clearance: one distance transform
        // when the grid changes, one lookup per pose asked
        Ok(SeenObstacles {
            inflated: InflatedMap::new(&only, clearance_m)?,
            obstacle_cells,
            clearance_m,
        })
    }

    /// The grid of `overlays` over `map`, each map cell split into `split × split` cells: a
    /// cell is an obstacle when an overlay reaches into it (its centre within √2/2 of a cell of
    /// the overlay), and every cell of a map cell the floor map marks occupied is one too (a
    /// costmap's static layer); the rest is free, unknown where the map is unknown. What the
    /// simulator publishes as its costmap and uses in process.
    pub fn grid_of_overlays(
        map: &OccupancyGrid,
        split: u32,
        overlays: &[Overlay],
    ) -> Result<OccupancyGrid> {
        let k = split.max(1);
        let (mw, mh) = (map.width(), map.height());
        let (w, h) = (mw * k, mh * k);
        let mut data = vec![0i8; w as usize * h as usize];
        for (i, &v) in map.data().iter().enumerate() {
            let v = if v == UNKNOWN {
                UNKNOWN
            } else if v >= OCCUPIED_MIN {
                OCCUPIED
            } else {
                continue;
            };
            let (mx, my) = ((i as u32 % mw) * k, (i as u32 / mw) * k);
            for y in my..my + k {
                let row = y as usize * w as usize;
                data[row + mx as usize..row + (mx + k) as usize].fill(v);
            }
        }
        let res = map.resolution_m() / f64::from(k);
        let mut grid = OccupancyGrid::new(w, h, res, map.origin(), data)?;
        let reach = std::f64::consts::FRAC_1_SQRT_2 * res;
        for o in overlays.iter().filter(|o| o.is_valid()) {
            let (lo, hi) = o.bounds();
            let (gx0, gy0, gx1, gy1) = grid.grid_box(lo, hi, reach);
            let clamp = |v: f64, hi: u32| v.floor().clamp(0.0, f64::from(hi)) as u32;
            for y in clamp(gy0, h)..clamp(gy1 + 1.0, h) {
                for x in clamp(gx0, w)..clamp(gx1 + 1.0, w) {
                    let c = crate::map::Cell { x, y };
                    if o.distance_m(grid.cell_to_world(c)) <= reach {
                        grid.set(c, OCCUPIED);
                    }
                }
            }
        }
        Ok(grid)
    }

    /// The obstacles in one depth frame, on `like`'s geometry: every valid depth pixel (every
    /// `stride`-th in each direction) within [`DEPTH_OBSTACLE_MAX_RANGE_M`] whose point lies
    /// between [`DEPTH_OBSTACLE_MIN_HEIGHT_M`] and [`DEPTH_OBSTACLE_MAX_HEIGHT_M`] above the floor
    /// marks its cell; a cell where only the floor was seen is free, the rest unknown (a depth
    /// frame says nothing of what it does not see). For a robot that publishes no costmap.
    pub fn grid_from_depth(
        like: &OccupancyGrid,
        camera: &Camera,
        base: Pose2,
        depth_m: &[f32],
        stride: u32,
    ) -> Result<OccupancyGrid> {
        let view = camera.depth_view(base, depth_m)?;
        let mut data = vec![UNKNOWN; like.data().len()];
        let step = stride.max(1) as usize;
        let w = like.width() as usize;
        for y in (0..view.height()).step_by(step) {
            for x in (0..view.width()).step_by(step) {
                let Some(z) = view.depth_at(x, y) else {
                    continue;
                };
                if z > DEPTH_OBSTACLE_MAX_RANGE_M {
                    continue;
                }
                let p = view.point(x, y, z);
                let Some(c) = like.world_to_cell(p.map.x, p.map.y) else {
                    continue;
                };
                let i = c.y as usize * w + c.x as usize;
                if (DEPTH_OBSTACLE_MIN_HEIGHT_M..=DEPTH_OBSTACLE_MAX_HEIGHT_M).contains(&p.map.z) {
                    data[i] = OCCUPIED;
                } else if p.map.z < DEPTH_OBSTACLE_MIN_HEIGHT_M && data[i] == UNKNOWN {
                    data[i] = 0;
                }
            }
        }
        OccupancyGrid::new(
            like.width(),
            like.height(),
            like.resolution_m(),
            like.origin(),
            data,
        )
    }

    /// Whether the robot centre may not stand at `p` (map frame) for these obstacles; a point
    /// off this grid is not blocked by it (the floor map decides there).
    pub fn blocks(&self, p: Point2<f64>) -> bool {
        self.inflated
            .grid()
            .world_to_cell(p.x, p.y)
            .is_some_and(|c| self.inflated.is_blocked(c))
    }

    /// Lethal cells of the grid this was built from that are not the floor map's walls.
    pub fn obstacle_cells(&self) -> usize {
        self.obstacle_cells
    }

    /// How far a pose stays from a lethal cell's centre, metres.
    pub fn clearance_m(&self) -> f64 {
        self.clearance_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{HeadMount, Intrinsics, Mount};
    use crate::map::Cell;

    fn free(w: u32, h: u32) -> OccupancyGrid {
        OccupancyGrid::new(w, h, 0.05, Pose2::default(), vec![0; (w * h) as usize]).expect("grid")
    }

    #[test]
    fn only_lethal_cells_are_obstacles() {
        let mut g = free(40, 40);
        g.set(Cell { x: 20, y: 20 }, OCCUPIED);
        g.set(Cell { x: 5, y: 5 }, 99); // inscribed cost: not an obstacle itself
        g.set(Cell { x: 30, y: 5 }, UNKNOWN);
        // 0.2 m + half a map cell + √2/2 of a grid cell = 0.26 m = 5.2 cells
        let map = InflatedMap::new(&free(40, 40), 0.2).expect("map");
        let s = SeenObstacles::new(&g, &map).expect("seen");
        assert!(
            (s.clearance_m() - 0.2604).abs() < 1e-3,
            "{}",
            s.clearance_m()
        );
        assert_eq!(s.obstacle_cells(), 1);
        let at = |c: Cell| g.cell_to_world(c);
        assert!(s.blocks(at(Cell { x: 20, y: 20 })));
        assert!(s.blocks(at(Cell { x: 25, y: 20 })), "within the radius");
        assert!(s.blocks(at(Cell { x: 23, y: 23 })), "within the radius");
        assert!(!s.blocks(at(Cell { x: 24, y: 24 })), "beyond the radius");
        assert!(!s.blocks(at(Cell { x: 26, y: 20 })), "beyond the radius");
        assert!(!s.blocks(at(Cell { x: 5, y: 5 })));
        assert!(
            !s.blocks(at(Cell { x: 30, y: 5 })),
            "unknown is not an obstacle"
        );
        assert!(!s.blocks(Point2::new(-5.0, -5.0)), "off the grid");
        // the same lethal cell where the floor map has its wall: the map's, not a seen obstacle
        let mut walls = free(40, 40);
        walls.set(Cell { x: 20, y: 20 }, OCCUPIED);
        let map = InflatedMap::new(&walls, 0.2).expect("map");
        let s = SeenObstacles::new(&g, &map).expect("seen");
        assert_eq!(s.obstacle_cells(), 0);
        assert!(!s.blocks(at(Cell { x: 25, y: 20 })));
    }

    #[test]
    fn overlays_are_drawn_where_they_stand_and_walls_stay() {
        let mut map = free(40, 40);
        map.set(Cell { x: 0, y: 0 }, OCCUPIED);
        map.set(Cell { x: 1, y: 0 }, UNKNOWN);
        let disc = Overlay::disc("chair", Point2::new(1.0, 1.0), 0.2);
        let g =
            SeenObstacles::grid_of_overlays(&map, 1, std::slice::from_ref(&disc)).expect("grid");
        assert_eq!(g.get(Cell { x: 0, y: 0 }), Some(OCCUPIED));
        assert_eq!(g.get(Cell { x: 1, y: 0 }), Some(UNKNOWN));
        let c = map.world_to_cell(1.0, 1.0).expect("cell");
        assert_eq!(g.get(c), Some(OCCUPIED));
        let edge = map.world_to_cell(1.21, 1.0).expect("cell");
        assert_eq!(g.get(edge), Some(OCCUPIED));
        let out = map.world_to_cell(1.4, 1.0).expect("cell");
        assert_eq!(g.get(out), Some(0));
        let n = g.data().iter().filter(|&&v| v == OCCUPIED).count();
        // π·0.2² / 0.05² ≈ 50 cells inside, plus the boundary ring and the wall cell
        assert!((50..=110).contains(&n), "{n} cells");
        // split in two: a wall cell is four, the disc drawn finer (its edge half as far out)
        let fine = SeenObstacles::grid_of_overlays(&map, 2, &[disc]).expect("grid");
        assert_eq!((fine.width(), fine.height()), (80, 80));
        assert!((fine.resolution_m() - 0.025).abs() < 1e-12);
        for c in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            assert_eq!(fine.get(Cell { x: c.0, y: c.1 }), Some(OCCUPIED));
        }
        assert_eq!(fine.get(Cell { x: 2, y: 0 }), Some(UNKNOWN));
        let edge = fine.world_to_cell(1.23, 1.0).expect("cell");
        assert_eq!(
            fine.get(edge),
            Some(0),
            "a 2.5 cm cell past the edge is free"
        );
    }

    #[test]
    fn a_depth_frame_marks_what_stands_on_the_floor_and_frees_the_floor_it_sees() {
        // a camera 1 m up looking straight ahead (it sees the floor from 2 m on); a wall 4 m
        // ahead fills the upper half of the image, the lower half sees the floor up to it
        let k = Intrinsics::from_hfov(64, 48, 1.2);
        let mount: Mount = HeadMount {
            height_m: 1.0,
            ..HeadMount::default()
        }
        .into();
        let camera = Camera {
            intrinsics: k,
            mount,
        };
        let mut depth = vec![f32::NAN; 64 * 48];
        for y in 0..48u32 {
            for x in 0..64u32 {
                let i = (y * 64 + x) as usize;
                // a ray through the pixel centre: below the horizon it meets the floor
                let v = (f64::from(y) + 0.5 - k.cy) / k.fy;
                let floor_z = if v > 0.0 { 1.0 / v } else { f64::INFINITY };
                depth[i] = floor_z.min(4.0) as f32;
            }
        }
        let like = OccupancyGrid::new(200, 200, 0.05, Pose2::new(-5.0, -5.0, 0.0), vec![0; 40_000])
            .expect("grid");
        let g = SeenObstacles::grid_from_depth(&like, &camera, Pose2::default(), &depth, 1)
            .expect("grid");
        let wall = like.world_to_cell(4.0, 0.0).expect("cell");
        assert_eq!(g.get(wall), Some(OCCUPIED), "the wall 4 m ahead");
        // the floor between 2 m and the wall: seen free (rows are sparse there), never an obstacle
        let (mut free_cells, mut obstacles) = (0, 0);
        for i in 0..50 {
            for j in -6..=6 {
                let c = like
                    .world_to_cell(2.0 + 0.03 * f64::from(i), 0.05 * f64::from(j))
                    .expect("cell");
                match g.get(c) {
                    Some(0) => free_cells += 1,
                    Some(OCCUPIED) => obstacles += 1,
                    _ => {}
                }
            }
        }
        assert!(
            free_cells > 20 && obstacles == 0,
            "{free_cells} free, {obstacles} obstacles"
        );
        let behind = like.world_to_cell(-1.0, 0.0).expect("cell");
        assert_eq!(
            g.get(behind),
            Some(UNKNOWN),
            "nothing is seen behind the robot"
        );
        assert!(
            SeenObstacles::grid_from_depth(&like, &camera, Pose2::default(), &depth[1..], 1)
                .is_err()
        );
    }
}
