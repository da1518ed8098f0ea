//! A floor's walls for the renderer's ray caster.

use bumble_geom::{OccupancyGrid, Pose2};

/// Longest ray the caster walks, metres (a ray that meets no wall ends there).
pub(crate) const MAX_RAY_M: f64 = 60.0;

/// The walls of one floor in a form the ray caster reads quickly: free cells as booleans, with a
/// border of wall cells around the grid (outside the grid is wall to the caster), so a ray's
/// walk needs no bounds test per cell.
#[derive(Debug, Clone)]
pub struct FloorRaster {
    pub(crate) width: i64,
    pub(crate) height: i64,
    pub(crate) res_m: f64,
    pub(crate) origin: Pose2,
    /// `origin.yaw_rad`'s cosine and sine.
    pub(crate) origin_cs: (f64, f64),
    /// `(width + 2) × (height + 2)` cells, row-major: the grid's cells at `(x + 1, y + 1)`, the
    /// border not free.
    pub(crate) free: Vec<bool>,
}

impl FloorRaster {
    /// From an occupancy grid: every cell that is not free is a wall.
    pub fn new(grid: &OccupancyGrid) -> Self {
        let (w, h) = (grid.width() as usize, grid.height() as usize);
        let mut free = vec![false; (w + 2) * (h + 2)];
        if w > 0 {
            for (y, row) in grid.data().chunks_exact(w).take(h).enumerate() {
                let out = &mut free[(y + 1) * (w + 2) + 1..(y + 1) * (w + 2) + 1 + w];
                for (f, v) in out.iter_mut().zip(row) {
                    *f = (0..=25).contains(v);
                }
            }
        }
        let origin = grid.origin();
        FloorRaster {
            width: w as i64,
            height: h as i64,
            res_m: grid.resolution_m(),
            origin,
            origin_cs: (origin.yaw_rad.cos(), origin.yaw_rad.sin()),
            free,
        }
    }

    /// Whether grid cell `(x, y)` is free (outside the grid is not).
    pub(crate) fn is_free(&self, x: i64, y: i64) -> bool {
        x >= 0
            && y >= 0
            && x < self.width
            && y < self.height
            && self.free[((y + 1) * (self.width + 2) + x + 1) as usize]
    }

    /// Horizontal distance from `(x_m, y_m)` along map-frame heading `(c, s)` to the first wall,
    /// and which face was hit (0: -x face, 1: +x face, 2: -y face, 3: +y face, grid-local).
    #[inline(never)]
    pub(crate) fn cast(&self, x_m: f64, y_m: f64, c: f64, s: f64) -> (f64, u8) {
        let (oc, os) = self.origin_cs;
        let (dx, dy) = (x_m - self.origin.x_m, y_m - self.origin.y_m);
        let px = (oc * dx + os * dy) / self.res_m;
        let py = (-os * dx + oc * dy) / self.res_m;
        let rx = oc * c + os * s;
        let ry = -os * c + oc * s;
        let ix = px.floor() as i64;
        let iy = py.floor() as i64;
        if !self.is_free(ix, iy) {
            return (0.0, 0);
        }
        let step_x: i64 = if rx > 0.0 { 1 } else { -1 };
        let step_y: i64 = if ry > 0.0 { 1 } else { -1 };
        let t_dx = if rx.abs() > 1e-12 {
            1.0 / rx.abs()
        } else {
            f64::INFINITY
        };
        let t_dy = if ry.abs() > 1e-12 {
            1.0 / ry.abs()
        } else {
            f64::INFINITY
        };
        let mut t_mx = if rx > 0.0 {
            (ix as f64 + 1.0 - px) * t_dx
        } else {
            (px - ix as f64) * t_dx
        };
        let mut t_my = if ry > 0.0 {
            (iy as f64 + 1.0 - py) * t_dy
        } else {
            (py - iy as f64) * t_dy
        };
        let max_t = MAX_RAY_M / self.res_m;
        // the walk in padded cells: it stops at the first cell that is not free, the border at
        // the latest, so it never leaves the padded grid
        let stride = self.width + 2;
        let mut at = (iy + 1) * stride + ix + 1;
        let (dx_at, dy_at) = (step_x, step_y * stride);
        let (face_x, face_y) = (
            if step_x > 0 { 0 } else { 1 },
            if step_y > 0 { 2 } else { 3 },
        );
        loop {
            let (t, face) = if t_mx < t_my {
                at += dx_at;
                let t = t_mx;
                t_mx += t_dx;
                (t, face_x)
            } else {
                at += dy_at;
                let t = t_my;
                t_my += t_dy;
                (t, face_y)
            };
            if t > max_t {
                return (MAX_RAY_M, face);
            }
            if !self.free.get(at as usize).copied().unwrap_or(false) {
                return (t * self.res_m, face);
            }
        }
    }
}
