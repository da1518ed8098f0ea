//! Pictures of a building for people: a floor map with landmarks, walking edges, elevator stops and
//! a route ([`render_map`]), and placeholder landmark goal images (room name over a crop of the map
//! around the pose, [`render_landmark_placeholder`]) until the simulator renders real views.
//!
//! Small maps are scaled up by a whole factor so labels stay readable (at least
//! [`MIN_MAP_WIDTH_PX`] wide); text uses the bundled DejaVu font, so no system font is needed.

use std::path::PathBuf;
use std::sync::Arc;

use ab_glyph::{FontRef, PxScale};
use image::{Rgb, RgbImage};
use imageproc::drawing::{
    draw_filled_circle_mut, draw_filled_rect_mut, draw_hollow_rect_mut, draw_text_mut, text_size,
};
use imageproc::rect::Rect;

use crate::error::WorldError;
use crate::route::{Leg, Route};
use crate::world::{BuildingWorld, EdgeKind, LandmarkNode, MapPicture};

/// Maps narrower than this are scaled up by a whole factor.
pub const MIN_MAP_WIDTH_PX: u32 = 800;
/// Colour of a route's path.
pub const ROUTE_COLOUR: Rgb<u8> = Rgb([230, 0, 110]);
/// Colour of walking edges.
pub const EDGE_COLOUR: Rgb<u8> = Rgb([110, 160, 230]);
/// Colour of walking edges the map blocks.
pub const BLOCKED_EDGE_COLOUR: Rgb<u8> = Rgb([240, 150, 40]);
/// Colour of landmark dots.
pub const LANDMARK_COLOUR: Rgb<u8> = Rgb([20, 70, 200]);
/// Colour of elevator stops.
pub const ELEVATOR_COLOUR: Rgb<u8> = Rgb([0, 150, 70]);

const FREE_PX: Rgb<u8> = Rgb([255, 255, 255]);
const OCC_PX: Rgb<u8> = Rgb([0, 0, 0]);
const UNKNOWN_PX: Rgb<u8> = Rgb([190, 190, 190]);
const TEXT: Rgb<u8> = Rgb([20, 20, 20]);
const HEADER_PX: u32 = 64;
const FOOTER_PX: u32 = 40;

fn font() -> Option<FontRef<'static>> {
    FontRef::try_from_slice(dejavu::sans::bold()).ok()
}

/// Grid-to-pixel transform of a rendered map.
struct View {
    scale: u32,
    top: u32,
    height_cells: u32,
    origin: (f64, f64, f64),
    res: f64,
}

impl View {
    /// The transform as `[a, b, c, d, e, f]`: `u = a·x + b·y + c`, `v = d·x + e·y + f`.
    fn affine(&self) -> [f64; 6] {
        let (ox, oy, yaw) = self.origin;
        let (s, c) = yaw.sin_cos();
        let k = f64::from(self.scale) / self.res;
        // u = k·(c·(x−ox) + s·(y−oy)); v = top + H·scale − k·(−s·(x−ox) + c·(y−oy))
        let top = f64::from(self.top) + f64::from(self.height_cells) * f64::from(self.scale);
        // `+ 0.0` turns a -0.0 into 0.0 (journaled as is)
        [
            k * c + 0.0,
            k * s + 0.0,
            -k * (c * ox + s * oy) + 0.0,
            k * s + 0.0,
            -k * c + 0.0,
            top - k * (s * ox - c * oy) + 0.0,
        ]
    }

    fn px(&self, x_m: f64, y_m: f64) -> (f32, f32) {
        let (ox, oy, yaw) = self.origin;
        let (dx, dy) = (x_m - ox, y_m - oy);
        let (s, c) = yaw.sin_cos();
        let gx = (c * dx + s * dy) / self.res;
        let gy = (-s * dx + c * dy) / self.res;
        let sc = f64::from(self.scale);
        (
            (gx * sc) as f32,
            (f64::from(self.top) + (f64::from(self.height_cells) - gy) * sc) as f32,
        )
    }
}

fn cell_colour(v: i8) -> Rgb<u8> {
    if (0..=bumble_geom::map::FREE_MAX).contains(&v) {
        FREE_PX
    } else if v >= bumble_geom::map::OCCUPIED_MIN {
        OCC_PX
    } else {
        UNKNOWN_PX
    }
}

/// A path of map points (metres) drawn as thick lines between consecutive points.
fn polyline(img: &mut RgbImage, view: &View, path: &[[f64; 2]], width_px: i32, c: Rgb<u8>) {
    for pair in path.windows(2) {
        thick_line(
            img,
            view.px(pair[0][0], pair[0][1]),
            view.px(pair[1][0], pair[1][1]),
            width_px,
            c,
        );
    }
}

fn thick_line(img: &mut RgbImage, a: (f32, f32), b: (f32, f32), width_px: i32, c: Rgb<u8>) {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let n = dx.abs().max(dy.abs()).ceil().max(1.0) as i32;
    let r = (width_px / 2).max(1);
    for i in 0..=n {
        let t = i as f32 / n as f32;
        let p = (a.0 + t * dx, a.1 + t * dy);
        draw_filled_circle_mut(img, (p.0.round() as i32, p.1.round() as i32), r, c);
    }
}

fn label(img: &mut RgbImage, font: Option<&FontRef<'_>>, x: i32, y: i32, size: f32, text: &str) {
    let Some(f) = font else { return };
    let scale = PxScale::from(size);
    let (w, h) = text_size(scale, f, text);
    draw_filled_rect_mut(
        img,
        Rect::at(x - 2, y - 1).of_size(w + 4, h + 4),
        Rgb([255, 255, 230]),
    );
    draw_text_mut(img, TEXT, x, y, scale, f, text);
}

/// Renders one floor: the map (free white, occupied black, unknown grey), walking edges along
/// the path planned for them (blocked ones as a straight orange line), elevator stops (green square at the cab, bar at the door), landmarks
/// as labelled dots with a heading tick, the route's path on this floor in [`ROUTE_COLOUR`], and a
/// title (building, floor) and a scale bar in metres. An unknown floor gives a small image that
/// says so.
pub fn render_map(world: &BuildingWorld, floor: i32, route: Option<&Route>) -> RgbImage {
    render_map_with_transform(world, floor, route).0
}

/// [`render_map`] and the transform from the floor's map frame (metres) to the picture's pixels
/// as `[a, b, c, d, e, f]` (`u = a·x + b·y + c`, `v = d·x + e·y + f`), for drawing on it
/// afterwards (the console's path and pose); None for an unknown floor.
pub fn render_map_with_transform(
    world: &BuildingWorld,
    floor: i32,
    route: Option<&Route>,
) -> (RgbImage, Option<[f64; 6]>) {
    let font = font();
    let Some(f) = world.floor(floor) else {
        let mut img = RgbImage::from_pixel(MIN_MAP_WIDTH_PX, 120, Rgb([255, 255, 255]));
        label(
            &mut img,
            font.as_ref(),
            10,
            40,
            22.0,
            &format!("{}: no floor {floor}", world.name()),
        );
        return (img, None);
    };
    let grid = &f.grid;
    let (w, h) = (grid.width().max(1), grid.height().max(1));
    let scale = MIN_MAP_WIDTH_PX.div_ceil(w).clamp(1, 16);
    let (iw, ih) = (w * scale, h * scale + HEADER_PX + FOOTER_PX);
    let mut img = RgbImage::from_pixel(iw, ih, Rgb([250, 250, 250]));
    let data = grid.data();
    for cy in 0..grid.height() {
        for cx in 0..grid.width() {
            let v = data[cy as usize * grid.width() as usize + cx as usize];
            let c = cell_colour(v);
            let py0 = HEADER_PX + (grid.height() - 1 - cy) * scale;
            let px0 = cx * scale;
            for py in py0..py0 + scale {
                for px in px0..px0 + scale {
                    img.put_pixel(px, py, c);
                }
            }
        }
    }
    let o = grid.origin();
    let view = View {
        scale,
        top: HEADER_PX,
        height_cells: grid.height(),
        origin: (o.x_m, o.y_m, o.yaw_rad),
        res: grid.resolution_m(),
    };
    // walking edges
    for e in world.edges() {
        let EdgeKind::Walk {
            floor: ef,
            unusable,
            path,
            ..
        } = &e.kind
        else {
            continue;
        };
        if *ef != floor {
            continue;
        }
        let (Some(a), Some(b)) = (world.landmark(&e.from), world.landmark(&e.to)) else {
            continue;
        };
        if unusable.is_some() || path.len() < 2 {
            thick_line(
                &mut img,
                view.px(a.pose.x_m, a.pose.y_m),
                view.px(b.pose.x_m, b.pose.y_m),
                2,
                BLOCKED_EDGE_COLOUR,
            );
            continue;
        }
        // the way the robot drives it, so an edge never seems to cross a wall
        polyline(&mut img, &view, path, 2, EDGE_COLOUR);
    }
    // the route
    if let Some(r) = route {
        for leg in &r.legs {
            if let Leg::Walk {
                floor: lf, path, ..
            } = leg
            {
                if *lf != floor {
                    continue;
                }
                polyline(&mut img, &view, path, 5, ROUTE_COLOUR);
            }
        }
    }
    // elevator stops
    for el in world.elevators() {
        let Some(stop) = el.stops.get(&floor) else {
            continue;
        };
        let (cx, cy) = view.px(stop.cab.x_m, stop.cab.y_m);
        let half = (scale * 6) as i32;
        draw_filled_rect_mut(
            &mut img,
            Rect::at(cx as i32 - half, cy as i32 - half).of_size(half as u32 * 2, half as u32 * 2),
            ELEVATOR_COLOUR,
        );
        let (dx, dy) = view.px(stop.door[0], stop.door[1]);
        draw_filled_circle_mut(&mut img, (dx as i32, dy as i32), 4, ELEVATOR_COLOUR);
        label(
            &mut img,
            font.as_ref(),
            cx as i32 + half + 2,
            cy as i32 - half,
            13.0,
            &format!("lift {}", el.id),
        );
    }
    // landmarks
    for l in world.landmarks_on_floor(floor) {
        let (x, y) = view.px(l.pose.x_m, l.pose.y_m);
        let tick = 0.8;
        let (tx, ty) = view.px(
            l.pose.x_m + tick * l.pose.yaw_rad.cos(),
            l.pose.y_m + tick * l.pose.yaw_rad.sin(),
        );
        thick_line(&mut img, (x, y), (tx, ty), 3, LANDMARK_COLOUR);
        draw_filled_circle_mut(&mut img, (x as i32, y as i32), 6, LANDMARK_COLOUR);
        draw_filled_circle_mut(&mut img, (x as i32, y as i32), 2, Rgb([255, 255, 255]));
        label(
            &mut img,
            font.as_ref(),
            x as i32 + 8,
            y as i32 + 4,
            14.0,
            &l.id,
        );
    }
    // header: title and legend
    draw_filled_rect_mut(
        &mut img,
        Rect::at(0, 0).of_size(iw, HEADER_PX),
        Rgb([235, 238, 245]),
    );
    if let Some(fo) = font.as_ref() {
        let title = match &f.name {
            Some(n) => format!("{} — floor {floor} ({n})", world.name()),
            None => format!("{} — floor {floor}", world.name()),
        };
        draw_text_mut(&mut img, TEXT, 10, 6, PxScale::from(22.0), fo, &title);
        let mut x = 10;
        for (c, text) in [
            (LANDMARK_COLOUR, "landmark"),
            (EDGE_COLOUR, "walking edge"),
            (BLOCKED_EDGE_COLOUR, "blocked edge"),
            (ELEVATOR_COLOUR, "elevator"),
            (ROUTE_COLOUR, "route"),
        ] {
            draw_filled_rect_mut(&mut img, Rect::at(x, 40).of_size(16, 14), c);
            draw_text_mut(&mut img, TEXT, x + 20, 38, PxScale::from(15.0), fo, text);
            let (tw, _) = text_size(PxScale::from(15.0), fo, text);
            x += 20 + tw as i32 + 18;
        }
    }
    // footer: scale bar
    let px_per_m = f64::from(scale) / grid.resolution_m();
    let bar_m = [1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0]
        .into_iter()
        .find(|m| m * px_per_m >= f64::from(iw) / 8.0)
        .unwrap_or(100.0);
    let bar_px = (bar_m * px_per_m).round().min(f64::from(iw - 20)) as u32;
    let y0 = ih - FOOTER_PX + 14;
    draw_filled_rect_mut(
        &mut img,
        Rect::at(10, y0 as i32).of_size(bar_px.max(1), 8),
        TEXT,
    );
    if let Some(fo) = font.as_ref() {
        draw_text_mut(
            &mut img,
            TEXT,
            20 + bar_px as i32,
            y0 as i32 - 6,
            PxScale::from(16.0),
            fo,
            &format!("{bar_m} m"),
        );
    }
    let to_px = view.affine();
    (img, Some(to_px))
}

/// Width and height of a placeholder landmark image.
pub const PLACEHOLDER_SIZE_PX: (u32, u32) = (320, 240);

/// A placeholder goal image for a landmark: its room and id over a north-up crop of the floor map
/// around the pose (about 8 m × 5 m) with the robot's heading drawn as an arrow.
pub fn render_landmark_placeholder(world: &BuildingWorld, landmark: &LandmarkNode) -> RgbImage {
    let (w, h) = PLACEHOLDER_SIZE_PX;
    let mut img = RgbImage::from_pixel(w, h, Rgb([230, 230, 230]));
    let font = font();
    let header = 44u32;
    if let Some(f) = world.floor(landmark.floor) {
        let grid = &f.grid;
        let px_per_m = 40.0;
        let (cx, cy) = (landmark.pose.x_m, landmark.pose.y_m);
        let mid_y = f64::from(header + (h - header) / 2);
        for py in header..h {
            for px in 0..w {
                let x = cx + (f64::from(px) - f64::from(w) / 2.0) / px_per_m;
                let y = cy - (f64::from(py) - mid_y) / px_per_m;
                let c = match grid.world_to_cell(x, y).and_then(|c| grid.get(c)) {
                    Some(v) => cell_colour(v),
                    None => UNKNOWN_PX,
                };
                img.put_pixel(px, py, c);
            }
        }
        let at = (w as f32 / 2.0, mid_y as f32);
        let tip = (
            at.0 + 40.0 * landmark.pose.yaw_rad.cos() as f32,
            at.1 - 40.0 * landmark.pose.yaw_rad.sin() as f32,
        );
        thick_line(&mut img, at, tip, 4, ROUTE_COLOUR);
        draw_filled_circle_mut(&mut img, (at.0 as i32, at.1 as i32), 7, LANDMARK_COLOUR);
    }
    draw_filled_rect_mut(
        &mut img,
        Rect::at(0, 0).of_size(w, header),
        Rgb([40, 50, 70]),
    );
    draw_hollow_rect_mut(&mut img, Rect::at(0, 0).of_size(w, h), Rgb([40, 50, 70]));
    if let Some(fo) = font.as_ref() {
        let room = landmark
            .room
            .as_deref()
            .unwrap_or(&landmark.id)
            .replace('_', " ");
        draw_text_mut(
            &mut img,
            Rgb([255, 255, 255]),
            8,
            2,
            PxScale::from(22.0),
            fo,
            &room.to_uppercase(),
        );
        draw_text_mut(
            &mut img,
            Rgb([200, 210, 230]),
            8,
            26,
            PxScale::from(14.0),
            fo,
            &format!("{} · floor {}", landmark.id, landmark.floor),
        );
    }
    img
}

/// Writes a placeholder image for every landmark whose image file is missing (or for all of them
/// with `overwrite`), creating folders as needed. Returns the files written.
pub fn write_placeholder_landmark_images(
    world: &BuildingWorld,
    overwrite: bool,
) -> Result<Vec<PathBuf>, WorldError> {
    let mut out = Vec::new();
    for l in world.landmarks() {
        if !overwrite && l.image.exists() {
            continue;
        }
        if let Some(dir) = l.image.parent() {
            std::fs::create_dir_all(dir).map_err(|e| WorldError::Io {
                path: dir.to_path_buf(),
                message: e.to_string(),
            })?;
        }
        render_landmark_placeholder(world, l)
            .save(&l.image)
            .map_err(|e| WorldError::Io {
                path: l.image.clone(),
                message: e.to_string(),
            })?;
        out.push(l.image.clone());
    }
    Ok(out)
}

/// The floor pictures a world keeps (here, beside the drawing, so `world.rs` needs no import of
/// this file).
impl BuildingWorld {
    /// `floor`'s map as people see it ([`render_map`] without a route) encoded as
    /// PNG, with the transform from the map frame to its pixels; rendered and encoded once per
    /// world, so every trial of a building that writes it into its trace shares the bytes. None
    /// for a floor the building does not have or a picture that cannot be encoded.
    pub fn map_picture(&self, floor: i32) -> Option<Arc<MapPicture>> {
        let make = || {
            let (img, to_px) = render_map_with_transform(self, floor, None);
            let mut png = std::io::Cursor::new(Vec::new());
            img.write_to(&mut png, image::ImageFormat::Png).ok()?;
            Some(Arc::new(MapPicture {
                png: png.into_inner(),
                width_px: img.width(),
                height_px: img.height(),
                to_px: to_px?,
            }))
        };
        self.floor(floor)?;
        let cell = match self.map_pictures.lock() {
            Ok(mut m) => m.entry(floor).or_default().clone(),
            Err(_) => return make(),
        };
        cell.get_or_init(make).clone()
    }
}
