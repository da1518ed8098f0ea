//! The renderer: what the head camera sees, as RGB, depth (metres along the optical axis, NaN
//! where invalid) and an instance buffer (which scene thing each pixel shows).
//!
//! Two passes keep it fast enough for the frame budget. Walls, floor and ceiling come from the
//! occupancy grid by ray casting: one 2-D DDA per azimuth bin (bins are precomputed per camera,
//! so a tilted head still works; every renderer of the process shares them), then a per-pixel
//! choice between wall, floor and ceiling. Floor and ceiling are planes, so where each pixel's
//! ray meets them, and their fogged colour there, are precomputed per camera with the bins; a
//! frame only casts its walls. Then furniture, objects, doors, elevator doors and buttons are
//! z-buffered convex polygons (boxes and cylinders, each triangle tested only over the columns
//! of each row it can cover); one pass then composes walls, floor and ceiling under them (a
//! thing's pixel stays where it is nearer than the background, else the pixel takes the
//! background's depth, id and colour; wall fog comes from a table of exact colours by depth),
//! and printed labels ("DIET COLA", "ELEVATOR", floor numbers, ▲/▼) are drawn on the things'
//! front faces where they are large enough to read. [`Renderer::count_instance`] draws only the
//! window one thing can cover, for questions about a single thing.

use ab_glyph::{Font, FontRef, PxScale, ScaleFont, point};
use bumble_geom::mask::PixelBox;
use bumble_geom::{Camera, Pose2};
use image::RgbImage;
use nalgebra::{Isometry3, Point3, Vector3};
use std::sync::{Arc, Mutex};

pub use crate::floor_raster::FloorRaster;
use crate::floor_raster::MAX_RAY_M;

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
/// Labels smaller than this (font height in pixels) are not drawn.
const MIN_TEXT_PX: f32 = 8.0;
/// Printed text at least this tall (font height in pixels) is legible: a reader (OCR, a
/// captioner, a VLM) can make it out.
pub const LEGIBLE_TEXT_PX: f32 = 11.0;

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

/// Printed text (or a printed symbol) the renderer drew on one thing's face: what an OCR
/// engine could read of it follows from the pixels — the glyphs' height, how much of their ink
/// is in view — not from what it says.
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
    /// How many pixels of ink it would have left with nothing in front of it and the whole
    /// face in the frame (`ink_px` of it were drawn).
    pub printed_px: u32,
    /// The box of the ink pixels drawn (None when none was).
    pub bbox: Option<PixelBox>,
}

/// The share of a text's ink that must be in view for it to be read (a word half hidden by
/// another can, or cut by the frame's edge, is not).
pub const LEGIBLE_INK_FRACTION: f32 = 0.8;

impl DrawnText {
    /// The share of its ink in view, in [0, 1].
    pub fn visible_fraction(&self) -> f32 {
        if self.printed_px == 0 {
            0.0
        } else {
            (self.ink_px as f32 / self.printed_px as f32).min(1.0)
        }
    }

    /// Whether it is large enough to read and enough of it is in view.
    pub fn legible(&self) -> bool {
        self.font_px >= LEGIBLE_TEXT_PX
            && self.ink_px > 0
            && self.visible_fraction() >= LEGIBLE_INK_FRACTION
    }
}

/// Grows `bbox` to hold pixel `(x, y)`.
fn grow(bbox: &mut Option<PixelBox>, x: u32, y: u32) {
    *bbox = Some(match *bbox {
        None => PixelBox {
            x_min: x,
            y_min: y,
            x_max: x,
            y_max: y,
        },
        Some(b) => PixelBox {
            x_min: b.x_min.min(x),
            y_min: b.y_min.min(y),
            x_max: b.x_max.max(x),
            y_max: b.y_max.max(y),
        },
    });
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

/// Per-camera precomputation: each pixel's ray in the base frame and its azimuth bin, and what
/// of a frame does not depend on where the base stands: floor and ceiling are planes at fixed
/// heights, so the optical depth at which a pixel's ray meets them, its fog and its shaded colour
/// are the same in every frame (only walls and things move with the base).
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
    /// Per pixel: where its ray meets the floor or the ceiling, whichever comes first.
    pixel_plane: Vec<PlaneHit>,
}

/// Where a pixel's ray meets the floor or the ceiling (whichever is nearer), with the colours it
/// is shaded in there.
#[derive(Debug, Clone, Copy)]
struct PlaneHit {
    /// Optical depth of the hit, metres (∞: the ray is level and meets neither).
    t_m: f32,
    /// Horizontal distance from the camera to the hit per unit of the heading (`t_m` times the
    /// ray's horizontal length): the floor tile under a pixel is the base position plus this
    /// along the pixel's heading.
    reach_m: f32,
    /// The floor (else the ceiling).
    floor: bool,
    /// Shaded colour: on the floor, for even and odd tiles; on the ceiling, twice the same.
    rgb: [[u8; 3]; 2],
}

/// The ceiling's colour, the floor tiles' colours (even, odd) and the walls' colour.
const CEILING_RGB: [u8; 3] = [238, 238, 234];
const FLOOR_RGB: [[u8; 3]; 2] = [[178, 172, 160], [160, 154, 142]];
const WALL_RGB: [u8; 3] = [226, 221, 206];
/// The skirting board at the foot of the walls.
const SKIRTING_RGB: [u8; 3] = [120, 108, 96];
/// Shade of each wall face (see [`FloorRaster::cast`] for the face numbers).
const FACE_TINT: [f64; 4] = [1.0, 0.84, 0.93, 0.76];

/// Optical depths at which a ray with vertical component `dz` per metre of optical depth, from a
/// camera `cz` above the floor, meets the floor and the ceiling (∞ when it does not).
fn plane_depths(cz: f32, dz: f32) -> (f32, f32) {
    let wall_h = WALL_HEIGHT_M as f32;
    let tf = if dz < -1e-7 { -cz / dz } else { f32::INFINITY };
    let tc = if dz > 1e-7 {
        (wall_h - cz) / dz
    } else {
        f32::INFINITY
    };
    (tf, tc)
}

impl RayCache {
    fn new(camera: &Camera) -> Self {
        let k = &camera.intrinsics;
        // the simulator's camera is a pan/tilt head on the base's z axis (a `HeadMount`): walls
        // are cast from the base's position, the camera's height and rotation are the mount's
        let rot = camera.mount.camera_in_base().rotation;
        let n = k.width as usize * k.height as usize;
        let cz = camera.mount.height_m() as f32;
        let mut az = Vec::with_capacity(n);
        let mut pixel_h = Vec::with_capacity(n);
        let mut pixel_dz = Vec::with_capacity(n);
        let mut pixel_plane = Vec::with_capacity(n);
        for v in 0..k.height {
            for u in 0..k.width {
                let dc = Vector3::new(
                    (f64::from(u) + 0.5 - k.cx) / k.fx,
                    (f64::from(v) + 0.5 - k.cy) / k.fy,
                    1.0,
                );
                let db = rot * dc;
                az.push(db.y.atan2(db.x));
                let hh = db.x.hypot(db.y) as f32;
                pixel_h.push(hh);
                pixel_dz.push(db.z as f32);
                let (tf, tc) = plane_depths(cz, db.z as f32);
                pixel_plane.push(if tf <= tc {
                    let f = fog(f64::from(tf));
                    PlaneHit {
                        t_m: tf,
                        reach_m: tf * hh,
                        floor: true,
                        rgb: [scale(FLOOR_RGB[0], f), scale(FLOOR_RGB[1], f)],
                    }
                } else {
                    let c = scale(CEILING_RGB, fog(f64::from(tc)));
                    PlaneHit {
                        t_m: tc,
                        reach_m: tc * hh,
                        floor: false,
                        rgb: [c, c],
                    }
                });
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
            pixel_plane,
        }
    }
}

/// The renderer; keeps per-camera caches and the label font between frames.
pub struct Renderer {
    font: Option<FontRef<'static>>,
    cache: Option<Arc<RayCache>>,
    /// Render the way the renderer did before the pose-independent floor and ceiling, the
    /// deferred background colours and the row spans (the tests compare the two pixel for pixel).
    #[cfg(test)]
    reference: bool,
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

/// `v.floor() as i64`, without a call to `floorf` (this build's target has no SSE4.1 `roundss`):
/// the same value for every `f32`, NaN and infinities included.
#[inline]
fn floor_i64(v: f32) -> i64 {
    let t = v as i64; // toward zero, saturating; NaN → 0
    if (t as f32) > v && t != i64::MIN {
        t - 1
    } else {
        t
    }
}

/// `c` times `f`, each channel clamped to 0–255 (a float-to-int `as` saturates, and NaN goes
/// to 0, exactly as clamping first would give).
fn scale(c: [u8; 3], f: f64) -> [u8; 3] {
    [
        (f64::from(c[0]) * f) as u8,
        (f64::from(c[1]) * f) as u8,
        (f64::from(c[2]) * f) as u8,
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

/// The columns `[xs, xe)` of row `py` (within `[x0, x1)`) that can hold pixels of triangle
/// `a b c` by the inside test of [`raster_triangle`]: a conservative bound, so testing only those
/// columns draws exactly the pixels testing the whole bounding box draws.
///
/// Along a row each barycentric weight is linear in the column, `w(px) = w(p0) + s·(px − p0)`.
/// The test computes each weight with rounding error at most `eps` (a few units in the last
/// place of the largest product it forms: `mag` bounds `|x|·|y|` over the coordinates involved),
/// so a pixel it accepts has exact weights ≥ −eps, which puts it within `eps / |s|` of the
/// exact edge. The bound keeps one more pixel of margin on each side; a weight that changes too
/// little along the row to place its edge to within half a pixel bounds nothing.
#[allow(clippy::too_many_arguments)]
#[inline]
fn span(
    a: [f64; 3],
    b: [f64; 3],
    c: [f64; 3],
    inv: f64,
    py: f64,
    mag: f64,
    x0: usize,
    x1: usize,
) -> (usize, usize) {
    let eps = 256.0 * f64::EPSILON * (4.0 * mag * inv.abs() + 1.0);
    let p0 = x0 as f64 + 0.5;
    // the weights at the row's first column and their change per column
    let w0 = ((b[0] - p0) * (c[1] - py) - (b[1] - py) * (c[0] - p0)) * inv;
    let w1 = ((c[0] - p0) * (a[1] - py) - (c[1] - py) * (a[0] - p0)) * inv;
    let w2 = 1.0 - w0 - w1;
    let s0 = (b[1] - c[1]) * inv;
    let s1 = (c[1] - a[1]) * inv;
    let s2 = (a[1] - b[1]) * inv;
    let (mut lo, mut hi) = (x0 as f64, x1 as f64);
    for (w, s) in [(w0, s0), (w1, s1), (w2, s2)] {
        let slack = eps / s.abs();
        if slack.is_nan() || slack > 0.5 {
            continue; // flat along the row (or not finite): no bound from this edge
        }
        // the column where the weight crosses zero, as a pixel centre's offset from p0
        let root = p0 - w / s;
        if s > 0.0 {
            lo = lo.max(root - 0.5 - slack - 1.0);
        } else {
            hi = hi.min(root - 0.5 + slack + 2.0);
        }
    }
    if lo.is_nan() || hi.is_nan() || lo >= hi {
        return (x0, x0);
    }
    let xs = (lo.floor().max(x0 as f64) as usize).min(x1);
    let xe = (hi.ceil().min(x1 as f64) as usize).max(xs);
    (xs, xe)
}

type RasterFn = fn(&mut Buffers<'_>, [f64; 3], [f64; 3], [f64; 3], u32, [u8; 3]);

/// A rectangle of frame pixels: columns `[x0, x1)`, rows `[y0, y1)`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Window {
    x0: usize,
    y0: usize,
    x1: usize,
    y1: usize,
}

impl Window {
    fn full(w: usize, h: usize) -> Self {
        Window {
            x0: 0,
            y0: 0,
            x1: w,
            y1: h,
        }
    }

    fn width(&self) -> usize {
        self.x1 - self.x0
    }

    fn pixels(&self) -> usize {
        self.width() * (self.y1 - self.y0)
    }

    fn union(self, o: Window) -> Window {
        Window {
            x0: self.x0.min(o.x0),
            y0: self.y0.min(o.y0),
            x1: self.x1.max(o.x1),
            y1: self.y1.max(o.y1),
        }
    }
}

/// The frame pixels triangle `a b c` (vertices (u, v, 1/z)) may cover in a `w × h` frame: its
/// bounding box, clipped to the frame; None for a degenerate triangle or one off the frame.
#[inline]
fn triangle_bounds(w: usize, h: usize, a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> Option<Window> {
    let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
    if area.abs() < 1e-9 {
        return None;
    }
    let x0 = a[0].min(b[0]).min(c[0]).floor().max(0.0) as usize;
    let x1 = (a[0].max(b[0]).max(c[0]).ceil().min(w as f64)) as usize;
    let y0 = a[1].min(b[1]).min(c[1]).floor().max(0.0) as usize;
    let y1 = (a[1].max(b[1]).max(c[1]).ceil().min(h as f64)) as usize;
    (x0 < x1 && y0 < y1).then_some(Window { x0, y0, x1, y1 })
}

/// Rasterises a triangle with perspective-correct depth (vertices (u, v, 1/z)) in a `w × h`
/// frame, over the pixels of `win` only: `plot` gets each covered pixel's index in the window
/// (row-major, `win.width()` a row) and its depth. A pixel is covered or not exactly as in a
/// render of the whole frame: the window only skips pixels, it changes no test.
#[inline(always)]
fn raster_in(
    w: usize,
    h: usize,
    win: Window,
    a: [f64; 3],
    b: [f64; 3],
    c: [f64; 3],
    mut plot: impl FnMut(usize, f32),
) {
    let Some(Window { x0, y0, x1, y1 }) = triangle_bounds(w, h, a, b, c) else {
        return;
    };
    let area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
    let inv = 1.0 / area;
    // Bounds on the coordinates in the edge functions, for their rounding error (see `span`).
    let mag_x = a[0].abs().max(b[0].abs()).max(c[0].abs()).max(x1 as f64) + 1.0;
    let stride = win.width();
    for y in y0.max(win.y0)..y1.min(win.y1) {
        let py = y as f64 + 0.5;
        let row = (y - win.y0) * stride;
        let mag_y = a[1].abs().max(b[1].abs()).max(c[1].abs()).max(py) + 1.0;
        let (xs, xe) = span(a, b, c, inv, py, mag_x * mag_y, x0, x1);
        for x in xs.max(win.x0)..xe.min(win.x1) {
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
            plot(row + x - win.x0, (1.0 / iz) as f32);
        }
    }
}

/// Rasterises a triangle with perspective-correct depth: vertices are (u, v, 1/z).
#[inline(never)]
fn raster_triangle(
    buf: &mut Buffers<'_>,
    a: [f64; 3],
    b: [f64; 3],
    c: [f64; 3],
    id: u32,
    color: [u8; 3],
) {
    let (w, h) = (buf.w, buf.h);
    raster_in(w, h, Window::full(w, h), a, b, c, |i, z| {
        if z < buf.depth[i] {
            buf.depth[i] = z;
            buf.inst[i] = id;
            buf.rgb[i * 3..i * 3 + 3].copy_from_slice(&color);
        }
    });
}

/// Calls `each(prim, a, b, c, colour)` for every triangle of the faces of `prims` the camera
/// on a base at `base` sees the front of (clipped to the near plane, projected to (u, v, 1/z)),
/// in drawing order. The colour is the face's shaded and fogged colour with `shade`, else black.
fn for_each_triangle(
    camera: &Camera,
    base: Pose2,
    prims: &[Prim],
    shade: bool,
    mut each: impl FnMut(&Prim, [f64; 3], [f64; 3], [f64; 3], [u8; 3]),
) {
    let k = camera.intrinsics;
    let cam_map: Isometry3<f64> = camera.camera_in_map(base);
    let map_to_cam = cam_map.inverse();
    let cam_pos = Point3::from(cam_map.translation.vector);
    let light = Vector3::new(0.35, 0.25, 1.0).normalize();
    for prim in prims {
        for face in faces_of(&prim.shape) {
            let Some(&p0) = face.points.first() else {
                continue;
            };
            if face.normal.dot(&(cam_pos - p0)) <= 0.0 {
                continue;
            }
            let cam_pts: Vec<Point3<f64>> = face.points.iter().map(|p| map_to_cam * p).collect();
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
                let f = (0.5 + 0.3 * lambert + 0.25 * face.normal.dot(&view).abs()) * fog(dist);
                scale(prim.color, f)
            } else {
                [0, 0, 0]
            };
            let proj: Vec<[f64; 3]> = clipped
                .iter()
                .map(|p| [k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy, 1.0 / p.z])
                .collect();
            for i in 1..proj.len() - 1 {
                each(prim, proj[0], proj[i], proj[i + 1], color);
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
            #[cfg(test)]
            reference: false,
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
        self.render_unshaded(camera, base, walls, prims).instance
    }

    /// [`Renderer::render`] without shading, fog, printed markings or the text mask: the same
    /// instance and depth buffers pixel for pixel, the colour buffer black. For predicting what
    /// the robot would do with a frame from there (its depth is what `navigate_near` reads), at
    /// the cost of [`Renderer::render_instances`].
    pub fn render_unshaded(
        &mut self,
        camera: &Camera,
        base: Pose2,
        walls: &FloorRaster,
        prims: &[Prim],
    ) -> RenderOutput {
        self.render_with(camera, base, walls, prims, false)
    }

    /// The ray cache of `camera` (this renderer's, else the process's shared one).
    fn ray_cache(&mut self, camera: &Camera) -> Arc<RayCache> {
        match &self.cache {
            Some(c) if c.camera == *camera => c.clone(),
            _ => {
                let c = shared_ray_cache(camera);
                self.cache = Some(c.clone());
                c
            }
        }
    }

    /// How many pixels of [`Renderer::render_instances`] would show `instance` (the same count),
    /// rendering only the window its triangles can cover: the oracle asks this of many poses
    /// it predicts from, for one thing each, and a thing is a small part of a frame. Walls,
    /// floor, ceiling and other things are drawn over the window exactly as in the whole frame,
    /// so whatever hides part of the thing hides the same pixels. Ids below
    /// [`FIRST_DYNAMIC_INSTANCE`] (walls, floor, ceiling, which cover the frame) are counted on
    /// a whole render.
    pub fn count_instance(
        &mut self,
        camera: &Camera,
        base: Pose2,
        walls: &FloorRaster,
        prims: &[Prim],
        instance: u32,
    ) -> usize {
        if instance < FIRST_DYNAMIC_INSTANCE {
            let ids = self.render_instances(camera, base, walls, prims);
            return ids.iter().filter(|&&i| i == instance).count();
        }
        let cache = self.ray_cache(camera);
        let k = camera.intrinsics;
        let (w, h) = (k.width as usize, k.height as usize);
        let mut tris: Vec<(u32, [[f64; 3]; 3])> = Vec::new();
        let mut win: Option<Window> = None;
        for_each_triangle(camera, base, prims, false, |prim, a, b, c, _| {
            if prim.instance == instance
                && let Some(t) = triangle_bounds(w, h, a, b, c)
            {
                win = Some(win.map_or(t, |u| u.union(t)));
            }
            tris.push((prim.instance, [a, b, c]));
        });
        let Some(win) = win else {
            return 0;
        };
        let n = win.pixels();
        let mut depth = vec![f32::INFINITY; n];
        let mut inst = vec![INSTANCE_NONE; n];
        let rays = cast_walls(&cache, base, walls, win);
        for (id, [a, b, c]) in tris {
            raster_in(w, h, win, a, b, c, |i, z| {
                if z < depth[i] {
                    depth[i] = z;
                    inst[i] = id;
                }
            });
        }
        compose(&cache, &rays, base, win, &mut depth, &mut inst, None);
        inst.iter().filter(|&&i| i == instance).count()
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
        let cache = self.ray_cache(camera);
        let k = camera.intrinsics;
        let (w, h) = (k.width as usize, k.height as usize);
        let n = w * h;
        let mut rgb = vec![0u8; n * 3];
        let mut depth = vec![f32::INFINITY; n];
        let mut inst = vec![INSTANCE_NONE; n];
        let mut text_mask = vec![false; n];
        let mut texts = Vec::new();
        // the reference renderer (tests) draws its background first and composes nothing
        #[cfg(test)]
        let rays = if self.reference {
            tests::reference_background(
                &cache, camera, base, walls, &mut rgb, &mut depth, &mut inst, shade,
            );
            None
        } else {
            Some(cast_walls(&cache, base, walls, Window::full(w, h)))
        };
        #[cfg(not(test))]
        let rays = Some(cast_walls(&cache, base, walls, Window::full(w, h)));
        #[cfg(test)]
        let raster: RasterFn = if self.reference {
            tests::reference_raster_triangle
        } else {
            raster_triangle
        };
        #[cfg(not(test))]
        let raster: RasterFn = raster_triangle;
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
            for_each_triangle(camera, base, prims, shade, |prim, a, b, c, color| {
                raster(&mut buf, a, b, c, prim.instance, color)
            });
            if let Some(rays) = rays.as_ref() {
                let rgb = shade.then_some(&mut *buf.rgb);
                compose(
                    &cache,
                    rays,
                    base,
                    Window::full(w, h),
                    buf.depth,
                    buf.inst,
                    rgb,
                );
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
                let mut bbox = None;
                // the whole symbol, in the frame or not
                let printed_px = {
                    let (ya, yb) = (tip.min(base).floor(), tip.max(base).ceil());
                    let mut n = 0u32;
                    let mut y = ya;
                    while y < yb {
                        let frac = ((y + 0.5 - tip) / (base - tip)).clamp(0.0, 1.0);
                        let half = s * frac;
                        n += ((cx + half).ceil() - (cx - half).floor()).max(0.0) as u32;
                        y += 1.0;
                    }
                    n
                };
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
                            grow(&mut bbox, x as u32, y as u32);
                        }
                    }
                }
                Some(DrawnText {
                    instance: prim.instance,
                    text: if up { "▲" } else { "▼" }.to_string(),
                    font_px: (2.0 * s) as f32,
                    ink_px,
                    printed_px,
                    bbox,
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
                let mut printed_px = 0u32;
                let mut bbox = None;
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
                            if cov <= 0.05 {
                                return;
                            }
                            printed_px += 1;
                            let xx = bounds.min.x as i64 + i64::from(gx);
                            let yy = bounds.min.y as i64 + i64::from(gy);
                            if xx < 0 || yy < 0 || xx >= buf.w as i64 || yy >= buf.h as i64 {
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
                                grow(&mut bbox, xx as u32, yy as u32);
                            }
                        });
                    }
                }
                Some(DrawnText {
                    instance: prim.instance,
                    text: words.join(" "),
                    font_px: px,
                    ink_px,
                    printed_px,
                    bbox,
                })
            }
        }
    }
}

/// The walls one frame sees: per azimuth bin of the ray cache, the distance to the first wall,
/// the face it hits and the bin's map-frame heading.
struct WallRays {
    dist: Vec<f32>,
    face: Vec<u8>,
    heading: Vec<(f32, f32)>,
}

impl WallRays {
    /// Optical depth at which a pixel's ray (of bin `b`, horizontal length `hh` per metre of
    /// optical depth) meets its bin's wall (∞ when it never does).
    #[inline]
    fn wall_depth(&self, b: u32, hh: f32) -> f32 {
        if hh > 1e-6 {
            self.dist.get(b as usize).copied().unwrap_or(0.0) / hh
        } else {
            f32::INFINITY
        }
    }
}

/// The rows of `win` as runs of frame pixel indices in a frame `frame_w` wide (the whole
/// frame: one run).
fn window_runs(win: Window, frame_w: usize, frame_h: usize) -> Vec<std::ops::Range<usize>> {
    if win == Window::full(frame_w, frame_h) {
        std::iter::once(0..win.pixels()).collect()
    } else {
        (win.y0..win.y1)
            .map(|y| y * frame_w + win.x0..y * frame_w + win.x1)
            .collect()
    }
}

/// Casts the walls of one frame from a base at `base`: per azimuth bin, the distance to the
/// first wall. Only the bins the rays of `win`'s pixels fall in are cast (the others' walls are
/// left at distance 0, and no pixel of the window reads them).
fn cast_walls(cache: &RayCache, base: Pose2, walls: &FloorRaster, win: Window) -> WallRays {
    let bins = cache.bin_az.len();
    let k = cache.camera.intrinsics;
    let (fw, fh) = (k.width as usize, k.height as usize);
    let cast = if win == Window::full(fw, fh) {
        0..bins
    } else {
        let runs = window_runs(win, fw, fh);
        let seen = runs.iter().flat_map(|r| &cache.pixel_bin[r.clone()]);
        let (lo, hi) = seen.fold((u32::MAX, 0), |(lo, hi), &b| (lo.min(b), hi.max(b)));
        lo as usize..(hi as usize + 1).min(bins).max(lo as usize)
    };
    let mut rays = WallRays {
        dist: vec![0f32; bins],
        face: vec![0u8; bins],
        heading: vec![(0f32, 0f32); bins],
    };
    for b in cast {
        let a = base.yaw_rad + cache.bin_az[b];
        let (s, c) = a.sin_cos();
        let (d, f) = walls.cast(base.x_m, base.y_m, c, s);
        rays.dist[b] = d as f32;
        rays.face[b] = f;
        rays.heading[b] = (c as f32, s as f32);
    }
    rays
}

/// Walls, floor and ceiling, composed under the things already drawn, in one pass over the
/// pixels of `win` (`depth`, `inst` and `rgb` hold the window's pixels row by row): each
/// pixel's ray meets the nearest of its bin's wall, the floor and the ceiling, and a thing
/// drawn there stays only where it is nearer than that; elsewhere the pixel takes the
/// background's depth and id and, with `rgb`, its colour (floor and ceiling shaded in the ray
/// cache, walls fogged by distance). Exactly what drawing the background first and the things
/// over it with the depth test gives: a thing's pixel is kept where its depth is below the
/// background's, the nearest of the things (the first drawn, on a tie) either way.
#[inline(never)]
fn compose(
    cache: &RayCache,
    rays: &WallRays,
    base: Pose2,
    win: Window,
    depth: &mut [f32],
    inst: &mut [u32],
    mut rgb: Option<&mut [u8]>,
) {
    let k = cache.camera.intrinsics;
    let (fw, fh) = (k.width as usize, k.height as usize);
    let czf = cache.camera.mount.height_m() as f32;
    let (bx, by) = (base.x_m as f32, base.y_m as f32);
    let lut = wall_lut();
    let mut done = 0;
    for run in window_runs(win, fw, fh) {
        let n = run.len();
        let pixels = cache.pixel_plane[run.clone()]
            .iter()
            .zip(&cache.pixel_bin[run.clone()])
            .zip(cache.pixel_h[run.clone()].iter().zip(&cache.pixel_dz[run]))
            .zip(
                depth[done..done + n]
                    .iter_mut()
                    .zip(&mut inst[done..done + n]),
            )
            .enumerate();
        for (j, (((plane, &b), (&hh, &dz)), (depth, inst))) in pixels {
            let tw = rays.wall_depth(b, hh);
            let wall = tw <= plane.t_m;
            let t = if wall { tw } else { plane.t_m };
            // a thing drawn here is nearer than the background (only things lower the depth)
            let background_depth = if t.is_finite() { t } else { f32::INFINITY };
            if *depth < background_depth {
                continue;
            }
            if t.is_finite() {
                *depth = t;
                *inst = if wall {
                    INSTANCE_WALL
                } else if plane.floor {
                    INSTANCE_FLOOR
                } else {
                    INSTANCE_CEILING
                };
            }
            let Some(rgb) = rgb.as_deref_mut() else {
                continue;
            };
            let b = b as usize;
            let color = if wall {
                let z = czf + tw * dz;
                let paint = if z < 0.09 {
                    SKIRTING_PAINT
                } else {
                    usize::from(rays.face.get(b).copied().unwrap_or(0) & 3)
                };
                lut.colour(paint, tw)
            } else if plane.floor {
                let (c, s) = rays.heading.get(b).copied().unwrap_or((0.0, 0.0));
                let x = bx + plane.reach_m * c;
                let y = by + plane.reach_m * s;
                let tile = floor_i64(x / 0.6).wrapping_add(floor_i64(y / 0.6)) & 1;
                plane.rgb[tile as usize]
            } else {
                plane.rgb[0]
            };
            let i = (done + j) * 3;
            rgb[i..i + 3].copy_from_slice(&color);
        }
        done += n;
    }
}

/// The paint of the skirting board in [`WallLut`] (0–3 are the wall faces).
const SKIRTING_PAINT: usize = 4;

/// A wall pixel's colour at optical depth `t_m` in one of the five paints: a wall face's
/// tinted colour, or the skirting board's; fogged by distance.
fn wall_paint(paint: usize, t_m: f64) -> [u8; 3] {
    if paint == SKIRTING_PAINT {
        scale(SKIRTING_RGB, fog(t_m))
    } else {
        scale(WALL_RGB, FACE_TINT[paint & 3] * fog(t_m))
    }
}

/// Wall colours by depth, so a frame needs no `exp` for most of its wall pixels: per bucket of
/// optical depth (1 mm to [`WALL_LUT_FINE_M`], where fog changes fastest, then 1 cm to
/// [`MAX_RAY_M`]) and paint, the colour when every depth in the bucket gives the same one, else
/// nothing and the pixel is computed exactly. [`wall_paint`]
/// only falls with depth (fog is monotone, and so is every rounding step), so equal colours at
/// both ends of a bucket widened by 1 % (far more than the rounding of the bucket index) mean
/// one colour throughout: the table gives exactly the colours [`wall_paint`] does.
struct WallLut {
    /// Per bucket: the colour of each paint, and which of them hold (bit `paint`).
    buckets: Vec<([[u8; 3]; 5], u8)>,
}

/// Buckets per metre below [`WALL_LUT_FINE_M`], and beyond it.
const WALL_LUT_FINE_PER_M: f32 = 1000.0;
const WALL_LUT_PER_M: f32 = 100.0;
/// Depth to which the table has fine buckets, metres.
const WALL_LUT_FINE_M: f32 = 8.0;
/// Bucket index of [`WALL_LUT_FINE_M`] in the coarse buckets' numbering, less the fine ones.
const WALL_LUT_COARSE_OFFSET: usize =
    ((WALL_LUT_FINE_PER_M - WALL_LUT_PER_M) * WALL_LUT_FINE_M) as usize;

impl WallLut {
    fn new() -> Self {
        let fine = (WALL_LUT_FINE_M * WALL_LUT_FINE_PER_M) as usize;
        let coarse = ((MAX_RAY_M as f32 - WALL_LUT_FINE_M) * WALL_LUT_PER_M) as usize;
        let buckets = (0..fine + coarse)
            .map(|k| {
                // the bucket's depths, widened by 1 % of its width at each end
                let (first, per_m) = if k < fine {
                    (k as f64, f64::from(WALL_LUT_FINE_PER_M))
                } else {
                    (
                        (k - WALL_LUT_COARSE_OFFSET) as f64,
                        f64::from(WALL_LUT_PER_M),
                    )
                };
                let lo = ((first - 0.01) / per_m).max(0.0);
                let hi = (first + 1.01) / per_m;
                let mut colours = [[0u8; 3]; 5];
                let mut hold = 0u8;
                for (p, c) in colours.iter_mut().enumerate() {
                    let (a, b) = (wall_paint(p, lo), wall_paint(p, hi));
                    if a == b {
                        *c = a;
                        hold |= 1 << p;
                    }
                }
                (colours, hold)
            })
            .collect();
        WallLut { buckets }
    }

    /// The bucket of a depth (`as` saturates: ∞ and depths past the table index past its end).
    #[inline]
    fn bucket(t_m: f32) -> usize {
        if t_m < WALL_LUT_FINE_M {
            (t_m * WALL_LUT_FINE_PER_M) as usize
        } else {
            ((t_m * WALL_LUT_PER_M) as usize).saturating_add(WALL_LUT_COARSE_OFFSET)
        }
    }

    #[inline]
    fn colour(&self, paint: usize, t_m: f32) -> [u8; 3] {
        match self.buckets.get(Self::bucket(t_m)) {
            Some((colours, hold)) if t_m >= 0.0 && hold & (1 << paint) != 0 => colours[paint],
            _ => wall_paint(paint, f64::from(t_m)),
        }
    }
}

fn wall_lut() -> &'static WallLut {
    static LUT: std::sync::OnceLock<WallLut> = std::sync::OnceLock::new();
    LUT.get_or_init(WallLut::new)
}

#[cfg(test)]
mod tests {
    //! The renderer against the way it rendered before its speed-ups (floor and ceiling from the
    //! ray cache, background colours only where no thing covers them, row spans in the
    //! rasteriser): the same pixels, depths, ids, text mask and texts, compared, over many
    //! random views of a random building.
    use super::*;
    use bumble_geom::OccupancyGrid;
    use bumble_geom::camera::{HeadMount, Intrinsics};
    use rand::{Rng, SeedableRng};

    /// The background pass as it was: every pixel shaded, floor and ceiling computed per frame.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn reference_background(
        cache: &RayCache,
        camera: &Camera,
        base: Pose2,
        walls: &FloorRaster,
        rgb: &mut [u8],
        depth: &mut [f32],
        inst: &mut [u32],
        shade: bool,
    ) {
        let cz = camera.mount.height_m();
        let bins = cache.bin_az.len();
        let mut dist = vec![0f32; bins];
        let mut face = vec![0u8; bins];
        let mut cs = vec![(0f32, 0f32); bins];
        for b in 0..bins {
            let a = base.yaw_rad + cache.bin_az[b];
            let (s, c) = a.sin_cos();
            let (d, f) = reference_cast(walls, base.x_m, base.y_m, c, s);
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

    /// The ray cast as it was: bounds tested at every cell.
    fn reference_cast(walls: &FloorRaster, x_m: f64, y_m: f64, c: f64, s: f64) -> (f64, u8) {
        let (oc, os) = (walls.origin.yaw_rad.cos(), walls.origin.yaw_rad.sin());
        let (dx, dy) = (x_m - walls.origin.x_m, y_m - walls.origin.y_m);
        let px = (oc * dx + os * dy) / walls.res_m;
        let py = (-os * dx + oc * dy) / walls.res_m;
        let rx = oc * c + os * s;
        let ry = -os * c + oc * s;
        let mut ix = px.floor() as i64;
        let mut iy = py.floor() as i64;
        if !walls.is_free(ix, iy) {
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
        let max_t = MAX_RAY_M / walls.res_m;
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
            if !walls.is_free(ix, iy) {
                return (t * walls.res_m, face);
            }
        }
    }

    /// The rasteriser as it was: every pixel of the bounding box tested.
    pub(super) fn reference_raster_triangle(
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

    /// A 12 m × 10 m floor: outer walls, a few wall blocks and a corridor, on a rotated grid.
    fn walls(rng: &mut impl Rng) -> FloorRaster {
        let (w, h) = (240u32, 200u32);
        let mut data = vec![0i8; (w * h) as usize];
        for y in 0..h {
            for x in 0..w {
                // outer walls with gaps (rays that leave the grid), an inner wall with doorways
                let outer =
                    ((x < 3 || x >= w - 3) && y % 40 > 6) || ((y < 3 || y >= h - 3) && x % 60 > 6);
                if outer || (x == 120 && y % 50 > 8) {
                    data[(y * w + x) as usize] = 100;
                }
            }
        }
        for _ in 0..12 {
            let (bx, by) = (rng.random_range(10..w - 20), rng.random_range(10..h - 20));
            let (bw, bh) = (rng.random_range(1..12), rng.random_range(1..12));
            for y in by..by + bh {
                for x in bx..bx + bw {
                    data[(y * w + x) as usize] = 100;
                }
            }
        }
        let grid = OccupancyGrid::new(w, h, 0.05, Pose2::new(-0.3, 0.2, 0.05), data).expect("grid");
        FloorRaster::new(&grid)
    }

    /// Boxes, cylinders, printed labels and call-button arrows, some on furniture, and a lintel
    /// that shares the walls' instance id.
    fn things(rng: &mut impl Rng) -> Vec<Prim> {
        let mut out = Vec::new();
        for i in 0..40u32 {
            let center = [rng.random_range(-0.2..11.5), rng.random_range(0.3..10.0)];
            let z0_m = if i % 4 == 0 { 0.75 } else { 0.0 };
            let shape = if i % 3 == 0 {
                PrimShape::Cylinder {
                    center,
                    radius_m: rng.random_range(0.03..0.4),
                    z0_m,
                    height_m: rng.random_range(0.1..1.8),
                }
            } else {
                PrimShape::Box {
                    center,
                    yaw_rad: rng.random_range(-3.2..3.2),
                    size_m: [
                        rng.random_range(0.05..1.6),
                        rng.random_range(0.02..1.0),
                        rng.random_range(0.05..2.2),
                    ],
                    z0_m,
                }
            };
            let marking = match i % 5 {
                0 => Some(Marking::Text("DIET COLA".into())),
                1 => Some(Marking::ArrowUp),
                2 => Some(Marking::ArrowDown),
                3 => Some(Marking::Text("3".into())),
                _ => None,
            };
            out.push(Prim {
                instance: FIRST_DYNAMIC_INSTANCE + i,
                shape,
                color: [rng.random(), rng.random(), rng.random()],
                marking,
            });
        }
        out.push(Prim {
            instance: INSTANCE_WALL,
            shape: PrimShape::Box {
                center: [6.0, 5.0],
                yaw_rad: 0.3,
                size_m: [1.2, 0.1, 0.4],
                z0_m: 2.1,
            },
            color: [220, 215, 200],
            marking: None,
        });
        out
    }

    fn camera(tilt_deg: f64, height_m: f64) -> Camera {
        Camera {
            intrinsics: Intrinsics::from_hfov(320, 240, 70f64.to_radians()),
            mount: HeadMount {
                height_m,
                pan_rad: 0.1,
                tilt_rad: tilt_deg.to_radians(),
            }
            .into(),
        }
    }

    fn same(a: &RenderOutput, b: &RenderOutput, what: &str) {
        assert_eq!(a.rgb, b.rgb, "colours of {what}");
        let bits = |d: &[f32]| d.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.depth_m), bits(&b.depth_m), "depths of {what}");
        assert_eq!(a.instance, b.instance, "ids of {what}");
        assert_eq!(a.text_mask, b.text_mask, "text mask of {what}");
        assert_eq!(a.texts, b.texts, "texts of {what}");
    }

    /// Random views: per camera (looking down, level — rays that meet neither floor nor
    /// ceiling — and up), `floors` random floors with random things, `views` random base poses
    /// on each; `f` gets the camera, the floor, the things, the pose and a description.
    fn each_random_view(
        seed: u64,
        floors: usize,
        views: usize,
        mut f: impl FnMut(&Camera, &FloorRaster, &[Prim], Pose2, &str),
    ) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        for (tilt_deg, height_m) in [(20.0, 1.2), (0.0, 1.0), (-15.0, 0.6)] {
            let cam = camera(tilt_deg, height_m);
            for _ in 0..floors {
                let floor = walls(&mut rng);
                let prims = things(&mut rng);
                for _ in 0..views {
                    let base = Pose2::new(
                        rng.random_range(0.5..11.0),
                        rng.random_range(0.5..9.5),
                        rng.random_range(-3.2..3.2),
                    );
                    let what = format!("the view from {base:?}, tilt {tilt_deg}°");
                    f(&cam, &floor, &prims, base, &what);
                }
            }
        }
    }

    #[test]
    fn renders_the_same_frames_as_the_unoptimised_renderer() {
        let (mut fast, mut slow) = (Renderer::new(), Renderer::new());
        slow.reference = true;
        let (mut things_px, mut floor_px, mut ceiling_px, mut text_px) = (0, 0, 0, 0);
        each_random_view(7, 4, 6, |cam, floor, prims, base, what| {
            let a = fast.render(cam, base, floor, prims);
            let b = slow.render(cam, base, floor, prims);
            same(&a, &b, what);
            assert_eq!(
                fast.render_instances(cam, base, floor, prims),
                b.instance,
                "instance-only render of {what}"
            );
            let count = |f: &dyn Fn(u32) -> bool| a.instance.iter().filter(|&&i| f(i)).count();
            things_px += count(&|i| i >= FIRST_DYNAMIC_INSTANCE);
            floor_px += count(&|i| i == INSTANCE_FLOOR);
            ceiling_px += count(&|i| i == INSTANCE_CEILING);
            text_px += a.text_mask.iter().filter(|&&t| t).count();
        });
        // the views really show things, floor, ceiling and printed text
        assert!(things_px > 100_000, "{things_px} pixels of things");
        assert!(floor_px > 100_000, "{floor_px} floor pixels");
        assert!(ceiling_px > 10_000, "{ceiling_px} ceiling pixels");
        assert!(text_px > 100, "{text_px} text pixels");
    }

    #[test]
    fn counts_a_things_pixels_over_its_window_as_a_whole_render_does() {
        let mut r = Renderer::new();
        let (mut seen, mut hidden_part, mut total_px) = (0, 0, 0);
        each_random_view(11, 3, 5, |cam, floor, prims, base, what| {
            let ids = r.render_instances(cam, base, floor, prims);
            // every thing, the walls' id (a lintel shares it) and an id nothing has
            let asked =
                prims
                    .iter()
                    .map(|p| p.instance)
                    .chain([INSTANCE_WALL, INSTANCE_FLOOR, 999]);
            for id in asked {
                let whole = ids.iter().filter(|&&i| i == id).count();
                let windowed = r.count_instance(cam, base, floor, prims, id);
                assert_eq!(windowed, whole, "pixels of {id} in {what}");
                if id >= FIRST_DYNAMIC_INSTANCE && whole > 0 {
                    seen += 1;
                    total_px += whole;
                    // in view but partly hidden: the window drew what hides it
                    let alone: Vec<Prim> =
                        prims.iter().filter(|p| p.instance == id).cloned().collect();
                    if r.count_instance(cam, base, floor, &alone, id) > whole {
                        hidden_part += 1;
                    }
                }
            }
        });
        assert!(seen > 100, "{seen} things in view");
        assert!(
            hidden_part > 20,
            "{hidden_part} things partly hidden by others"
        );
        assert!(total_px > 50_000, "{total_px} pixels of things");
    }

    #[test]
    fn wall_colours_from_the_table_are_the_computed_ones_at_every_depth() {
        let lut = wall_lut();
        let held: usize = lut
            .buckets
            .iter()
            .map(|(_, h)| h.count_ones() as usize)
            .sum();
        // most buckets hold their colour (the table saves the exp), some fall back
        assert!(held > lut.buckets.len() * 5 * 8 / 10, "{held} held");
        assert!(held < lut.buckets.len() * 5, "every bucket held: {held}");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
        // a dense sweep over the table's range and past it, every bucket edge and its
        // neighbouring floats, random depths
        let sweep = (0..700_000).map(|i| i as f32 * 1e-4);
        let fine = (0..=8001).map(|k| k as f32 / WALL_LUT_FINE_PER_M);
        let coarse = (800..=6001).map(|k| k as f32 / WALL_LUT_PER_M);
        let edges = fine
            .chain(coarse)
            .flat_map(|e| [e.next_down(), e, e.next_up()]);
        let random = (0..200_000).map(|_| rng.random_range(0.0f32..80.0));
        let special = [0.0, f32::INFINITY, f32::MAX, 1e-30];
        for t in sweep.chain(edges).chain(random).chain(special) {
            for paint in 0..5 {
                assert_eq!(
                    lut.colour(paint, t),
                    wall_paint(paint, f64::from(t)),
                    "paint {paint} at {t:e} m"
                );
            }
        }
    }

    #[test]
    fn rays_hit_the_same_walls_as_with_bounds_tests_at_every_cell() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let floor = walls(&mut rng);
        let (mut hits, mut outside) = (0, 0);
        for _ in 0..20_000 {
            // inside, next to and outside the grid
            let (x, y) = (rng.random_range(-1.0..13.0), rng.random_range(-1.0..11.0));
            let a: f64 = rng.random_range(-3.2..3.2);
            let (s, c) = a.sin_cos();
            let got = floor.cast(x, y, c, s);
            assert_eq!(
                got,
                reference_cast(&floor, x, y, c, s),
                "from ({x}, {y}) at {a}"
            );
            hits += usize::from(got.0 > 0.0);
            outside += usize::from(got.0 == 0.0);
        }
        assert!(
            hits > 10_000 && outside > 1_000,
            "{hits} hits, {outside} from walls"
        );
    }

    #[test]
    fn scaling_saturates_like_clamping() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
        let special = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            2.0,
            1e300,
            -1e300,
            f64::INFINITY,
            f64::NAN,
        ];
        let random = (0..100_000).map(|_| rng.random_range(-0.5..1.5));
        for f in special.into_iter().chain(random) {
            for c in [[0u8, 1, 255], [226, 221, 206], [127, 128, 129]] {
                let clamped = c.map(|v| (f64::from(v) * f).clamp(0.0, 255.0) as u8);
                assert_eq!(scale(c, f), clamped, "{c:?} × {f}");
            }
        }
    }

    #[test]
    fn floor_without_floorf_is_floor() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let special = [
            0.0f32,
            -0.0,
            0.5,
            -0.5,
            -1.0,
            1.0,
            -2.5,
            2.5,
            1e-30,
            -1e-30,
            8_388_607.5,
            -8_388_607.5,
            16_777_217.0,
            -9.3e18,
            9.3e18,
            -9.223_372e18,
            f32::MAX,
            f32::MIN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
        ];
        let random = (0..100_000).map(|_| f32::from_bits(rng.random()));
        for v in special.into_iter().chain(random) {
            assert_eq!(floor_i64(v), v.floor() as i64, "floor of {v:e}");
        }
    }

    #[test]
    fn rows_spans_hold_every_pixel_of_thin_steep_and_huge_triangles() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let (w, h) = (97usize, 61usize);
        let mut drawn = 0;
        for k in 0..3000 {
            let mut v = || -> [f64; 3] {
                let spread = match k % 3 {
                    0 => 60.0,
                    1 => 400.0,
                    _ => 1.0e5,
                };
                [
                    rng.random_range(-spread..spread) + 48.0,
                    rng.random_range(-spread..spread) + 30.0,
                    rng.random_range(0.01..5.0),
                ]
            };
            let (a, mut b, c) = (v(), v(), v());
            if k % 7 == 0 {
                // nearly degenerate: b almost on the line a–c
                b = [
                    (a[0] + c[0]) / 2.0 + 1e-3,
                    (a[1] + c[1]) / 2.0,
                    (a[2] + c[2]) / 2.0,
                ];
            }
            let run = |f: RasterFn| {
                let (mut rgb, mut depth) = (vec![0u8; w * h * 3], vec![f32::INFINITY; w * h]);
                let (mut inst, mut text) = (vec![0u32; w * h], vec![false; w * h]);
                let mut buf = Buffers {
                    w,
                    h,
                    rgb: &mut rgb,
                    depth: &mut depth,
                    inst: &mut inst,
                    text: &mut text,
                };
                f(&mut buf, a, b, c, 42, [1, 2, 3]);
                inst
            };
            let fast = run(raster_triangle);
            assert_eq!(
                fast,
                run(reference_raster_triangle),
                "triangle {a:?} {b:?} {c:?}"
            );
            drawn += fast.iter().filter(|&&i| i == 42).count();
        }
        assert!(drawn > 100_000, "{drawn} pixels drawn");
    }
}
