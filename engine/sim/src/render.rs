//! The renderer: what the head camera sees, as RGB, depth (metres along the optical axis, NaN
//! where invalid) and an instance buffer (which scene thing each pixel shows).
//!
//! Two passes keep it fast enough for the frame budget. Walls, floor and ceiling come from the
//! occupancy grid by ray casting: one 2-D DDA per azimuth bin (bins are precomputed per camera,
//! so a tilted head still works; every renderer of the process shares them), then a per-pixel
//! choice between wall, floor and ceiling. Then furniture, objects, doors, elevator doors and
//! buttons are z-buffered convex polygons (boxes and cylinders), and printed labels ("DIET
//! COLA", "ELEVATOR", floor numbers, ▲/▼) are drawn on their front faces where they are large
//! enough to read.

use ab_glyph::{Font, FontRef, PxScale, ScaleFont, point};
use bumble_geom::{Camera, OccupancyGrid, Pose2};
use image::RgbImage;
use nalgebra::{Isometry3, Point3, Vector3};
use std::sync::{Arc, Mutex};

/// Instance id of pixels that show nothing (never written by the renderer itself).
pub const INSTANCE_NONE: u32 = 0;
/// Instance id of the floor.
pub const INSTANCE_FLOOR: u32 = 1;
/// Instance id of the ceiling.
pub const INSTANCE_CEILING: u32 = 2;
/// Instance id of the walls (every cell of the map that is not free).
pub const INSTANCE_WALL: u32 = 3;
/// The first id scene things (doors, furniture, objects, buttons) may use.
pub const FIRST_DYNAMIC_INSTANCE: u32 = 16;
/// Height the walls of the occupancy grid are extruded to.
pub const WALL_HEIGHT_M: f64 = 2.5;

const NEAR_M: f64 = 0.05;
const MAX_RAY_M: f64 = 60.0;
/// Labels smaller than this (font height in pixels) are not drawn.
const MIN_TEXT_PX: f32 = 8.0;
/// Printed text at least this tall (font height in pixels) is legible: a reader (OCR, a
/// captioner, a VLM) can make it out.
pub const LEGIBLE_TEXT_PX: f32 = 11.0;

/// The walls of one floor in a form the ray caster reads quickly.
#[derive(Debug, Clone)]
pub struct FloorRaster {
    width: i64,
    height: i64,
    res_m: f64,
    origin: Pose2,
    free: Vec<bool>,
}

impl FloorRaster {
    /// From an occupancy grid: every cell that is not free is a wall.
    pub fn new(grid: &OccupancyGrid) -> Self {
        let free = grid.data().iter().map(|v| (0..=25).contains(v)).collect();
        FloorRaster {
            width: i64::from(grid.width()),
            height: i64::from(grid.height()),
            res_m: grid.resolution_m(),
            origin: grid.origin(),
            free,
        }
    }

    fn is_free(&self, x: i64, y: i64) -> bool {
        x >= 0
            && y >= 0
            && x < self.width
            && y < self.height
            && self.free[(y * self.width + x) as usize]
    }

    /// Horizontal distance from `(x_m, y_m)` along map-frame heading `(c, s)` to the first wall,
    /// and which face was hit (0: -x face, 1: +x face, 2: -y face, 3: +y face, grid-local).
    fn cast(&self, x_m: f64, y_m: f64, c: f64, s: f64) -> (f64, u8) {
        let (oc, os) = (self.origin.yaw_rad.cos(), self.origin.yaw_rad.sin());
        let (dx, dy) = (x_m - self.origin.x_m, y_m - self.origin.y_m);
        let px = (oc * dx + os * dy) / self.res_m;
        let py = (-os * dx + oc * dy) / self.res_m;
        let rx = oc * c + os * s;
        let ry = -os * c + oc * s;
        let mut ix = px.floor() as i64;
        let mut iy = py.floor() as i64;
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
        loop {
            let (t, face) = if t_mx < t_my {
                ix += step_x;
                let t = t_mx;
                t_mx += t_dx;
                (t, if step_x > 0 { 0 } else { 1 })
            } else {
                iy += step_y;
                let t = t_my;
                t_my += t_dy;
                (t, if step_y > 0 { 2 } else { 3 })
            };
            if t > max_t {
                return (MAX_RAY_M, face);
            }
            if !self.is_free(ix, iy) {
                return (t * self.res_m, face);
            }
        }
    }
}

/// The geometry of a renderable thing, in the map frame (z up from the floor).
#[derive(Debug, Clone, PartialEq)]
pub enum PrimShape {
    /// A box standing on `z0_m`.
    Box {
        /// Centre `[x, y]`.
        center: [f64; 2],
        /// Rotation about z.
        yaw_rad: f64,
        /// `[width (local x), depth (local y), height]`.
        size_m: [f64; 3],
        /// Height of the bottom face.
        z0_m: f64,
    },
    /// An upright cylinder standing on `z0_m`.
    Cylinder {
        /// Centre `[x, y]`.
        center: [f64; 2],
        /// Radius.
        radius_m: f64,
        /// Height of the bottom face.
        z0_m: f64,
        /// Height.
        height_m: f64,
    },
}

/// What is printed on a thing's front face.
#[derive(Debug, Clone, PartialEq)]
pub enum Marking {
    /// Text, one word per line when that reads larger.
    Text(String),
    /// An upward triangle (call button "up").
    ArrowUp,
    /// A downward triangle (call button "down").
    ArrowDown,
}

/// One renderable part. Several parts may share an instance id (a table's top and legs).
#[derive(Debug, Clone, PartialEq)]
pub struct Prim {
    /// Instance id written to the instance buffer.
    pub instance: u32,
    /// Geometry.
    pub shape: PrimShape,
    /// Base colour.
    pub color: [u8; 3],
    /// Printed marking, if any.
    pub marking: Option<Marking>,
}

/// Printed text (or a printed symbol) the renderer drew on one thing's face.
#[derive(Debug, Clone, PartialEq)]
pub struct DrawnText {
    /// The thing it is printed on.
    pub instance: u32,
    /// What it says (`▲` / `▼` for call-button arrows).
    pub text: String,
    /// The font height it was drawn at, pixels (symbols: their height).
    pub font_px: f32,
    /// How many pixels of ink it left in the image (0 when fully hidden).
    pub ink_px: u32,
}

impl DrawnText {
    /// Whether it is large enough to read.
    pub fn legible(&self) -> bool {
        self.font_px >= LEGIBLE_TEXT_PX && self.ink_px > 0
    }
}

/// A rendered frame.
#[derive(Debug, Clone)]
pub struct RenderOutput {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// RGB8, row-major, top row first.
    pub rgb: Vec<u8>,
    /// Depth along the optical axis, metres.
    pub depth_m: Vec<f32>,
    /// Instance id per pixel.
    pub instance: Vec<u32>,
    /// Per pixel: printed text or a printed symbol was drawn there (the text mask; marks
    /// drawn on the image later must never cover these pixels).
    pub text_mask: Vec<bool>,
    /// Every printed text drawn, in drawing order.
    pub texts: Vec<DrawnText>,
}

impl RenderOutput {
    /// The RGB buffer as an image.
    pub fn to_image(&self) -> RgbImage {
        RgbImage::from_raw(self.width, self.height, self.rgb.clone())
            .unwrap_or_else(|| RgbImage::new(self.width, self.height))
    }
}

/// Per-camera precomputation: each pixel's ray in the base frame and its azimuth bin.
#[derive(Debug, Clone)]
struct RayCache {
    camera: Camera,
    /// Base-frame azimuth of each bin.
    bin_az: Vec<f64>,
    pixel_bin: Vec<u32>,
    /// Horizontal length of the ray per metre of optical depth.
    pixel_h: Vec<f32>,
    /// Vertical component of the ray per metre of optical depth.
    pixel_dz: Vec<f32>,
}

impl RayCache {
    fn new(camera: &Camera) -> Self {
        let k = &camera.intrinsics;
        let rot = camera.mount.camera_in_base().rotation;
        let n = k.width as usize * k.height as usize;
        let mut az = Vec::with_capacity(n);
        let mut pixel_h = Vec::with_capacity(n);
        let mut pixel_dz = Vec::with_capacity(n);
        for v in 0..k.height {
            for u in 0..k.width {
                let dc = Vector3::new(
                    (f64::from(u) + 0.5 - k.cx) / k.fx,
                    (f64::from(v) + 0.5 - k.cy) / k.fy,
                    1.0,
                );
                let db = rot * dc;
                az.push(db.y.atan2(db.x));
                pixel_h.push(db.x.hypot(db.y) as f32);
                pixel_dz.push(db.z as f32);
            }
        }
        let lo = az.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = az.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let hfov = 2.0 * (f64::from(k.width) / 2.0 / k.fx).atan();
        let step = (hfov / (2.0 * f64::from(k.width.max(1)))).max(1e-5);
        let bins = (((hi - lo) / step).ceil() as usize + 1).clamp(1, 1 << 16);
        let step = if bins > 1 {
            (hi - lo) / (bins - 1) as f64
        } else {
            1.0
        };
        let bin_az = (0..bins).map(|i| lo + i as f64 * step).collect();
        let pixel_bin = az
            .iter()
            .map(|a| (((a - lo) / step).round() as u32).min(bins as u32 - 1))
            .collect();
        RayCache {
            camera: *camera,
            bin_az,
            pixel_bin,
            pixel_h,
            pixel_dz,
        }
    }
}

/// The renderer; keeps per-camera caches and the label font between frames.
pub struct Renderer {
    font: Option<FontRef<'static>>,
    cache: Option<Arc<RayCache>>,
}

/// The ray caches built so far in this process, one per camera: every simulator (every trial of
/// an evaluation) with the same camera reads the same precomputed rays instead of building them.
fn shared_ray_cache(camera: &Camera) -> Arc<RayCache> {
    static CACHES: Mutex<Vec<Arc<RayCache>>> = Mutex::new(Vec::new());
    let Ok(mut caches) = CACHES.lock() else {
        return Arc::new(RayCache::new(camera));
    };
    if let Some(c) = caches.iter().find(|c| c.camera == *camera) {
        return c.clone();
    }
    let c = Arc::new(RayCache::new(camera));
    // a handful of cameras at most in one process; keep the newest few
    if caches.len() >= 8 {
        caches.remove(0);
    }
    caches.push(c.clone());
    c
}

impl std::fmt::Debug for Renderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Renderer")
            .field("font", &self.font.is_some())
            .finish()
    }
}

impl Default for Renderer {
    fn default() -> Self {
        Self::new()
    }
}

fn fog(t_m: f64) -> f64 {
    0.55 + 0.45 * (-t_m / 9.0).exp()
}

fn scale(c: [u8; 3], f: f64) -> [u8; 3] {
    [
        (f64::from(c[0]) * f).clamp(0.0, 255.0) as u8,
        (f64::from(c[1]) * f).clamp(0.0, 255.0) as u8,
        (f64::from(c[2]) * f).clamp(0.0, 255.0) as u8,
    ]
}

/// A convex face in the map frame with its outward normal.
struct Face {
    points: Vec<Point3<f64>>,
    normal: Vector3<f64>,
}

fn box_corners(center: [f64; 2], yaw: f64, size: [f64; 3], z0: f64) -> [Point3<f64>; 8] {
    let (s, c) = yaw.sin_cos();
    let (hx, hy) = (size[0] / 2.0, size[1] / 2.0);
    let at = |lx: f64, ly: f64, z: f64| {
        Point3::new(center[0] + c * lx - s * ly, center[1] + s * lx + c * ly, z)
    };
    let z1 = z0 + size[2];
    [
        at(-hx, -hy, z0),
        at(hx, -hy, z0),
        at(hx, hy, z0),
        at(-hx, hy, z0),
        at(-hx, -hy, z1),
        at(hx, -hy, z1),
        at(hx, hy, z1),
        at(-hx, hy, z1),
    ]
}

fn faces_of(shape: &PrimShape) -> Vec<Face> {
    match *shape {
        PrimShape::Box {
            center,
            yaw_rad,
            size_m,
            z0_m,
        } => {
            let p = box_corners(center, yaw_rad, size_m, z0_m);
            let (s, c) = yaw_rad.sin_cos();
            let ex = Vector3::new(c, s, 0.0);
            let ey = Vector3::new(-s, c, 0.0);
            vec![
                Face {
                    points: vec![p[0], p[1], p[5], p[4]],
                    normal: -ey,
                },
                Face {
                    points: vec![p[1], p[2], p[6], p[5]],
                    normal: ex,
                },
                Face {
                    points: vec![p[2], p[3], p[7], p[6]],
                    normal: ey,
                },
                Face {
                    points: vec![p[3], p[0], p[4], p[7]],
                    normal: -ex,
                },
                Face {
                    points: vec![p[4], p[5], p[6], p[7]],
                    normal: Vector3::z(),
                },
                Face {
                    points: vec![p[0], p[3], p[2], p[1]],
                    normal: -Vector3::z(),
                },
            ]
        }
        PrimShape::Cylinder {
            center,
            radius_m,
            z0_m,
            height_m,
        } => {
            const SIDES: usize = 16;
            let z1 = z0_m + height_m;
            let ring: Vec<(f64, f64)> = (0..SIDES)
                .map(|i| {
                    let a = i as f64 * std::f64::consts::TAU / SIDES as f64;
                    (
                        center[0] + radius_m * a.cos(),
                        center[1] + radius_m * a.sin(),
                    )
                })
                .collect();
            let mut faces = Vec::with_capacity(SIDES + 2);
            for i in 0..SIDES {
                let (a, b) = (ring[i], ring[(i + 1) % SIDES]);
                let mid = (i as f64 + 0.5) * std::f64::consts::TAU / SIDES as f64;
                faces.push(Face {
                    points: vec![
                        Point3::new(a.0, a.1, z0_m),
                        Point3::new(b.0, b.1, z0_m),
                        Point3::new(b.0, b.1, z1),
                        Point3::new(a.0, a.1, z1),
                    ],
                    normal: Vector3::new(mid.cos(), mid.sin(), 0.0),
                });
            }
            faces.push(Face {
                points: ring.iter().map(|&(x, y)| Point3::new(x, y, z1)).collect(),
                normal: Vector3::z(),
            });
            faces.push(Face {
                points: ring
                    .iter()
                    .rev()
                    .map(|&(x, y)| Point3::new(x, y, z0_m))
                    .collect(),
                normal: -Vector3::z(),
            });
            faces
        }
    }
}

/// Clips a camera-frame polygon to z ≥ NEAR_M.
fn clip_near(poly: &[Point3<f64>]) -> Vec<Point3<f64>> {
    let mut out = Vec::with_capacity(poly.len() + 2);
    for i in 0..poly.len() {
        let a = poly[i];
        let b = poly[(i + 1) % poly.len()];
        let ina = a.z >= NEAR_M;
        let inb = b.z >= NEAR_M;
        if ina {
            out.push(a);
        }
        if ina != inb {
            let t = (NEAR_M - a.z) / (b.z - a.z);
            out.push(a + (b - a) * t);
        }
    }
    out
}

struct Buffers<'a> {
    w: usize,
    h: usize,
    rgb: &'a mut [u8],
    depth: &'a mut [f32],
    inst: &'a mut [u32],
    text: &'a mut [bool],
}

/// Rasterises a triangle with perspective-correct depth: vertices are (u, v, 1/z).
fn raster_triangle(
    buf: &mut Buffers<'_>,
    a: [f64; 3],
    b: [f64; 3],
    c: [f64; 3],
    id: u32,
    color: [u8; 3],
) {
    let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
    if area.abs() < 1e-9 {
        return;
    }
    let x0 = a[0].min(b[0]).min(c[0]).floor().max(0.0) as usize;
    let x1 = (a[0].max(b[0]).max(c[0]).ceil().min(buf.w as f64)) as usize;
    let y0 = a[1].min(b[1]).min(c[1]).floor().max(0.0) as usize;
    let y1 = (a[1].max(b[1]).max(c[1]).ceil().min(buf.h as f64)) as usize;
    if x0 >= x1 || y0 >= y1 {
        return;
    }
    let inv = 1.0 / area;
    for y in y0..y1 {
        let py = y as f64 + 0.5;
        let row = y * buf.w;
        for x in x0..x1 {
            let px = x as f64 + 0.5;
            let w0 = ((b[0] - px) * (c[1] - py) - (b[1] - py) * (c[0] - px)) * inv;
            let w1 = ((c[0] - px) * (a[1] - py) - (c[1] - py) * (a[0] - px)) * inv;
            let w2 = 1.0 - w0 - w1;
            if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                continue;
            }
            let iz = w0 * a[2] + w1 * b[2] + w2 * c[2];
            if iz <= 0.0 {
                continue;
            }
            let z = (1.0 / iz) as f32;
            let i = row + x;
            if z < buf.depth[i] {
                buf.depth[i] = z;
                buf.inst[i] = id;
                buf.rgb[i * 3..i * 3 + 3].copy_from_slice(&color);
            }
        }
    }
}

impl Renderer {
    /// A renderer with the bundled DejaVu Sans Bold for labels (labels are skipped if the font
    /// cannot be read, which would be a packaging bug, never a panic).
    pub fn new() -> Self {
        Renderer {
            font: FontRef::try_from_slice(dejavu::sans::bold()).ok(),
            cache: None,
        }
    }

    /// Renders the view of `camera` on a base at `base` in a floor with walls `walls` and
    /// things `prims`.
    pub fn render(
        &mut self,
        camera: &Camera,
        base: Pose2,
        walls: &FloorRaster,
        prims: &[Prim],
    ) -> RenderOutput {
        self.render_with(camera, base, walls, prims, true)
    }

    /// Only the instance buffer of [`Renderer::render`] (the same ids pixel for pixel), without
    /// shading, fog, printed markings or the text mask: for questions about what a view would
    /// show (the oracle's predictions), at a fraction of the cost. Markings never change the
    /// instance buffer (they are printed on a face already drawn), so leaving them out changes
    /// no id.
    pub fn render_instances(
        &mut self,
        camera: &Camera,
        base: Pose2,
        walls: &FloorRaster,
        prims: &[Prim],
    ) -> Vec<u32> {
        self.render_with(camera, base, walls, prims, false).instance
    }

    /// [`Renderer::render`]; without `shade` the colour buffer stays black and markings are not
    /// drawn (instances and depth are the same).
    fn render_with(
        &mut self,
        camera: &Camera,
        base: Pose2,
        walls: &FloorRaster,
        prims: &[Prim],
        shade: bool,
    ) -> RenderOutput {
        if self.cache.as_ref().is_none_or(|c| c.camera != *camera) {
            self.cache = Some(shared_ray_cache(camera));
        }
        let k = camera.intrinsics;
        let (w, h) = (k.width as usize, k.height as usize);
        let n = w * h;
        let mut rgb = vec![0u8; n * 3];
        let mut depth = vec![f32::INFINITY; n];
        let mut inst = vec![INSTANCE_NONE; n];
        let mut text_mask = vec![false; n];
        let mut texts = Vec::new();
        if let Some(cache) = self.cache.as_ref() {
            background(
                cache, camera, base, walls, &mut rgb, &mut depth, &mut inst, shade,
            );
        }
        let cam_map: Isometry3<f64> = camera.camera_in_map(base);
        let map_to_cam = cam_map.inverse();
        let cam_pos = Point3::from(cam_map.translation.vector);
        {
            let mut buf = Buffers {
                w,
                h,
                rgb: &mut rgb,
                depth: &mut depth,
                inst: &mut inst,
                text: &mut text_mask,
            };
            let light = Vector3::new(0.35, 0.25, 1.0).normalize();
            for prim in prims {
                for face in faces_of(&prim.shape) {
                    let Some(&p0) = face.points.first() else {
                        continue;
                    };
                    if face.normal.dot(&(cam_pos - p0)) <= 0.0 {
                        continue;
                    }
                    let cam_pts: Vec<Point3<f64>> =
                        face.points.iter().map(|p| map_to_cam * p).collect();
                    let clipped = clip_near(&cam_pts);
                    if clipped.len() < 3 {
                        continue;
                    }
                    let color = if shade {
                        let centroid = face
                            .points
                            .iter()
                            .fold(Vector3::zeros(), |a, p| a + p.coords)
                            / face.points.len() as f64;
                        let view = (cam_pos.coords - centroid).normalize();
                        let dist = (cam_pos.coords - centroid).norm();
                        let lambert = face.normal.dot(&light).max(0.0);
                        let f =
                            (0.5 + 0.3 * lambert + 0.25 * face.normal.dot(&view).abs()) * fog(dist);
                        scale(prim.color, f)
                    } else {
                        [0, 0, 0]
                    };
                    let proj: Vec<[f64; 3]> = clipped
                        .iter()
                        .map(|p| [k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy, 1.0 / p.z])
                        .collect();
                    for i in 1..proj.len() - 1 {
                        raster_triangle(
                            &mut buf,
                            proj[0],
                            proj[i],
                            proj[i + 1],
                            prim.instance,
                            color,
                        );
                    }
                }
            }
            for prim in prims.iter().filter(|_| shade) {
                if let Some(marking) = &prim.marking
                    && let Some(t) =
                        self.draw_marking(&mut buf, camera, &map_to_cam, cam_pos, prim, marking)
                {
                    texts.push(t);
                }
            }
        }
        // Anything the rays never reached (no walls within range, no floor) has no depth.
        for d in depth.iter_mut() {
            if !d.is_finite() {
                *d = f32::NAN;
            }
        }
        RenderOutput {
            width: k.width,
            height: k.height,
            rgb,
            depth_m: depth,
            instance: inst,
            text_mask,
            texts,
        }
    }

    /// The quad on the front face of a thing, map frame, for printing on.
    fn label_quad(shape: &PrimShape, cam: Point3<f64>) -> Option<[Point3<f64>; 4]> {
        match *shape {
            PrimShape::Box { size_m, z0_m, .. } => {
                let faces = faces_of(shape);
                let z_lo = z0_m + 0.1 * size_m[2];
                let z_hi = z0_m + 0.9 * size_m[2];
                let mut best: Option<(f64, usize)> = None;
                for (i, f) in faces.iter().enumerate().take(4) {
                    let c = f.points.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / 4.0;
                    let d = f.normal.dot(&(cam.coords - c).normalize());
                    if d > 0.15 && best.is_none_or(|(bd, _)| d > bd) {
                        best = Some((d, i));
                    }
                }
                let (_, i) = best?;
                let f = &faces[i];
                let (a, b) = (f.points[0], f.points[1]);
                let off = f.normal * 0.002;
                Some([
                    Point3::new(a.x, a.y, z_hi) + off,
                    Point3::new(b.x, b.y, z_hi) + off,
                    Point3::new(b.x, b.y, z_lo) + off,
                    Point3::new(a.x, a.y, z_lo) + off,
                ])
            }
            PrimShape::Cylinder {
                center,
                radius_m,
                z0_m,
                height_m,
            } => {
                let v = nalgebra::Vector2::new(cam.x - center[0], cam.y - center[1]);
                let n = v.norm();
                if n < 1e-6 {
                    return None;
                }
                let v = v / n;
                let p = nalgebra::Vector2::new(-v.y, v.x);
                let c = nalgebra::Vector2::new(center[0], center[1]) + v * radius_m * 0.95;
                let (z_lo, z_hi) = (z0_m + 0.15 * height_m, z0_m + 0.85 * height_m);
                let l = c + p * radius_m * 0.75;
                let r = c - p * radius_m * 0.75;
                Some([
                    Point3::new(l.x, l.y, z_hi),
                    Point3::new(r.x, r.y, z_hi),
                    Point3::new(r.x, r.y, z_lo),
                    Point3::new(l.x, l.y, z_lo),
                ])
            }
        }
    }

    fn draw_marking(
        &self,
        buf: &mut Buffers<'_>,
        camera: &Camera,
        map_to_cam: &Isometry3<f64>,
        cam: Point3<f64>,
        prim: &Prim,
        marking: &Marking,
    ) -> Option<DrawnText> {
        let quad = Self::label_quad(&prim.shape, cam)?;
        let k = camera.intrinsics;
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for p in quad {
            let px = k.project(map_to_cam * p)?;
            lo = [lo[0].min(px.x), lo[1].min(px.y)];
            hi = [hi[0].max(px.x), hi[1].max(px.y)];
        }
        let (bw, bh) = (hi[0] - lo[0], hi[1] - lo[1]);
        if bw < MIN_TEXT_PX as f64 || bh < MIN_TEXT_PX as f64 {
            return None;
        }
        let lum = 0.3 * f64::from(prim.color[0])
            + 0.59 * f64::from(prim.color[1])
            + 0.11 * f64::from(prim.color[2]);
        let ink: [u8; 3] = if lum > 120.0 {
            [20, 20, 20]
        } else {
            [250, 250, 250]
        };
        match marking {
            Marking::ArrowUp | Marking::ArrowDown => {
                let cx = (lo[0] + hi[0]) / 2.0;
                let s = bw.min(bh) * 0.32;
                let cy = (lo[1] + hi[1]) / 2.0;
                let up = matches!(marking, Marking::ArrowUp);
                let (tip, base) = if up {
                    (cy - s, cy + s)
                } else {
                    (cy + s, cy - s)
                };
                let (y0, y1) = (
                    tip.min(base).floor().max(0.0) as usize,
                    (tip.max(base).ceil() as usize).min(buf.h),
                );
                let mut ink_px = 0u32;
                for y in y0..y1 {
                    let fy = y as f64 + 0.5;
                    let frac = ((fy - tip) / (base - tip)).clamp(0.0, 1.0);
                    let half = s * frac;
                    let (x0, x1) = (
                        (cx - half).floor().max(0.0) as usize,
                        ((cx + half).ceil() as usize).min(buf.w),
                    );
                    for x in x0..x1 {
                        let i = y * buf.w + x;
                        if buf.inst[i] == prim.instance {
                            buf.rgb[i * 3..i * 3 + 3].copy_from_slice(&ink);
                            buf.text[i] = true;
                            ink_px += 1;
                        }
                    }
                }
                Some(DrawnText {
                    instance: prim.instance,
                    text: if up { "▲" } else { "▼" }.to_string(),
                    font_px: (2.0 * s) as f32,
                    ink_px,
                })
            }
            Marking::Text(text) => {
                let font = self.font.as_ref()?;
                let words: Vec<&str> = text.split_whitespace().collect();
                if words.is_empty() {
                    return None;
                }
                let one_line = vec![words.join(" ")];
                let per_word: Vec<String> = words.iter().map(|s| s.to_string()).collect();
                let fit = |lines: &[String]| -> f32 {
                    let unit = font.as_scaled(PxScale::from(1.0));
                    let widest = lines
                        .iter()
                        .map(|l| {
                            l.chars()
                                .map(|ch| unit.h_advance(font.glyph_id(ch)))
                                .sum::<f32>()
                        })
                        .fold(0.0f32, f32::max)
                        .max(1e-3);
                    let by_w = (bw as f32 * 0.92) / widest;
                    let by_h = (bh as f32 * 0.9) / (lines.len() as f32 * 1.1);
                    by_w.min(by_h)
                };
                let (lines, px) = {
                    let a = fit(&one_line);
                    let b = fit(&per_word);
                    if b > a * 1.15 {
                        (per_word, b)
                    } else {
                        (one_line, a)
                    }
                };
                let px = px.min(64.0);
                if px < MIN_TEXT_PX {
                    return None;
                }
                let mut ink_px = 0u32;
                let sf = font.as_scaled(PxScale::from(px));
                let line_h = px * 1.1;
                let total_h = line_h * lines.len() as f32;
                let top = ((lo[1] + hi[1]) / 2.0) as f32 - total_h / 2.0;
                for (li, line) in lines.iter().enumerate() {
                    let lw: f32 = line.chars().map(|ch| sf.h_advance(font.glyph_id(ch))).sum();
                    let mut x = ((lo[0] + hi[0]) / 2.0) as f32 - lw / 2.0;
                    let baseline = top
                        + li as f32 * line_h
                        + sf.ascent()
                        + (line_h - (sf.ascent() - sf.descent())) / 2.0;
                    for ch in line.chars() {
                        let gid = font.glyph_id(ch);
                        let glyph =
                            gid.with_scale_and_position(PxScale::from(px), point(x, baseline));
                        x += sf.h_advance(gid);
                        let Some(outline) = font.outline_glyph(glyph) else {
                            continue;
                        };
                        let bounds = outline.px_bounds();
                        outline.draw(|gx, gy, cov| {
                            let xx = bounds.min.x as i64 + i64::from(gx);
                            let yy = bounds.min.y as i64 + i64::from(gy);
                            if xx < 0
                                || yy < 0
                                || xx >= buf.w as i64
                                || yy >= buf.h as i64
                                || cov <= 0.05
                            {
                                return;
                            }
                            let i = yy as usize * buf.w + xx as usize;
                            if buf.inst[i] != prim.instance {
                                return;
                            }
                            let c = cov.min(1.0);
                            for (px, ink) in buf.rgb[i * 3..i * 3 + 3].iter_mut().zip(ink) {
                                *px = (f32::from(*px) * (1.0 - c) + f32::from(ink) * c) as u8;
                            }
                            if !buf.text[i] {
                                buf.text[i] = true;
                                ink_px += 1;
                            }
                        });
                    }
                }
                Some(DrawnText {
                    instance: prim.instance,
                    text: words.join(" "),
                    font_px: px,
                    ink_px,
                })
            }
        }
    }
}

/// Walls, floor and ceiling by per-bin ray casting (colours only with `shade`).
#[allow(clippy::too_many_arguments)]
fn background(
    cache: &RayCache,
    camera: &Camera,
    base: Pose2,
    walls: &FloorRaster,
    rgb: &mut [u8],
    depth: &mut [f32],
    inst: &mut [u32],
    shade: bool,
) {
    let cz = camera.mount.height_m;
    let bins = cache.bin_az.len();
    let mut dist = vec![0f32; bins];
    let mut face = vec![0u8; bins];
    let mut cs = vec![(0f32, 0f32); bins];
    for b in 0..bins {
        let a = base.yaw_rad + cache.bin_az[b];
        let (s, c) = a.sin_cos();
        let (d, f) = walls.cast(base.x_m, base.y_m, c, s);
        dist[b] = d as f32;
        face[b] = f;
        cs[b] = (c as f32, s as f32);
    }
    const WALL: [u8; 3] = [226, 221, 206];
    const FACE_TINT: [f64; 4] = [1.0, 0.84, 0.93, 0.76];
    let wall_h = WALL_HEIGHT_M as f32;
    let czf = cz as f32;
    let (bx, by) = (base.x_m as f32, base.y_m as f32);
    for i in 0..cache.pixel_bin.len() {
        let b = cache.pixel_bin[i] as usize;
        let hh = cache.pixel_h[i];
        let dz = cache.pixel_dz[i];
        let tw = if hh > 1e-6 {
            dist[b] / hh
        } else {
            f32::INFINITY
        };
        let tf = if dz < -1e-7 { -czf / dz } else { f32::INFINITY };
        let tc = if dz > 1e-7 {
            (wall_h - czf) / dz
        } else {
            f32::INFINITY
        };
        let (t, id) = if tw <= tf && tw <= tc {
            (tw, INSTANCE_WALL)
        } else if tf <= tc {
            (tf, INSTANCE_FLOOR)
        } else {
            (tc, INSTANCE_CEILING)
        };
        if t.is_finite() {
            depth[i] = t;
            inst[i] = id;
        }
        if !shade {
            continue;
        }
        let color = match id {
            INSTANCE_WALL => {
                let z = czf + tw * dz;
                if z < 0.09 {
                    scale([120, 108, 96], fog(f64::from(tw)))
                } else {
                    scale(WALL, FACE_TINT[face[b] as usize] * fog(f64::from(tw)))
                }
            }
            INSTANCE_FLOOR => {
                let (c, s) = cs[b];
                let x = bx + tf * hh * c;
                let y = by + tf * hh * s;
                let tile = ((x / 0.6).floor() as i64 + (y / 0.6).floor() as i64) & 1;
                let base_c = if tile == 0 {
                    [178, 172, 160]
                } else {
                    [160, 154, 142]
                };
                scale(base_c, fog(f64::from(tf)))
            }
            _ => scale([238, 238, 234], fog(f64::from(tc))),
        };
        rgb[i * 3..i * 3 + 3].copy_from_slice(&color);
    }
}
