//! Arrows (MoveBase, push), fixed marks (a door's `left` / `right`) and the lettered grid of
//! landmark goal images.

use super::mark::{MarkRect, palette_colour};
use super::text::{draw_label, label_size, rect_centred};

use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_filled_circle_mut, draw_line_segment_mut, draw_polygon_mut};
use imageproc::point::Point;

/// How an arrow is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ArrowStyle {
    /// A reachable end pose: a solid arrow.
    Feasible,
    /// An end pose the robot cannot reach: a grey arrow crossed out in red.
    Infeasible,
}

impl ArrowStyle {
    /// The style for an end pose that is (`true`) or is not reachable.
    pub fn of(feasible: bool) -> Self {
        if feasible {
            ArrowStyle::Feasible
        } else {
            ArrowStyle::Infeasible
        }
    }
}

const ARROW_COLOUR: Rgb<u8> = Rgb([255, 210, 0]);
const INFEASIBLE_COLOUR: Rgb<u8> = Rgb([150, 150, 150]);
const CROSS_COLOUR: Rgb<u8> = Rgb([230, 20, 20]);
const OUTLINE_COLOUR: Rgb<u8> = Rgb([0, 0, 0]);

fn clamp_px(v: f32) -> f32 {
    if v.is_finite() {
        v.clamp(-100_000.0, 100_000.0)
    } else {
        0.0
    }
}

fn thick_line(img: &mut RgbImage, a: (f32, f32), b: (f32, f32), half_w: f32, colour: Rgb<u8>) {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len = dx.hypot(dy);
    if len < 0.5 {
        draw_filled_circle_mut(img, (a.0 as i32, a.1 as i32), half_w.ceil() as i32, colour);
        return;
    }
    let (nx, ny) = (-dy / len * half_w, dx / len * half_w);
    let pts = [
        Point::new((a.0 + nx).round() as i32, (a.1 + ny).round() as i32),
        Point::new((b.0 + nx).round() as i32, (b.1 + ny).round() as i32),
        Point::new((b.0 - nx).round() as i32, (b.1 - ny).round() as i32),
        Point::new((a.0 - nx).round() as i32, (a.1 - ny).round() as i32),
    ];
    if pts[0] != pts[3] && pts[0] != pts[1] {
        draw_polygon_mut(img, &pts, colour);
    } else {
        draw_line_segment_mut(img, a, b, colour);
    }
}

fn arrow_shape(
    img: &mut RgbImage,
    from: (f32, f32),
    to: (f32, f32),
    half_w: f32,
    head: f32,
    colour: Rgb<u8>,
) {
    let (dx, dy) = (to.0 - from.0, to.1 - from.1);
    let len = dx.hypot(dy);
    if len < 1.0 {
        draw_filled_circle_mut(
            img,
            (to.0 as i32, to.1 as i32),
            (half_w + head / 3.0) as i32,
            colour,
        );
        return;
    }
    let (ux, uy) = (dx / len, dy / len);
    let head_len = head.min(len);
    let base = (to.0 - ux * head_len, to.1 - uy * head_len);
    thick_line(img, from, base, half_w, colour);
    let (nx, ny) = (-uy * head * 0.6, ux * head * 0.6);
    let tri = [
        Point::new(to.0.round() as i32, to.1.round() as i32),
        Point::new((base.0 + nx).round() as i32, (base.1 + ny).round() as i32),
        Point::new((base.0 - nx).round() as i32, (base.1 - ny).round() as i32),
    ];
    if tri[0] != tri[1] && tri[1] != tri[2] && tri[0] != tri[2] {
        draw_polygon_mut(img, &tri, colour);
    }
    draw_filled_circle_mut(
        img,
        (from.0 as i32, from.1 as i32),
        (half_w + 2.0) as i32,
        colour,
    );
}

/// Draws an arrow from `from_px` to `to_px` (pixel coordinates; ends may lie outside the
/// image), with a dot at the start, a head at the end and `label` beside the head. Infeasible
/// arrows are grey and crossed out in red. Returns the label's rectangle.
pub fn draw_arrow(
    img: &mut RgbImage,
    from_px: (f32, f32),
    to_px: (f32, f32),
    label: Option<&str>,
    style: ArrowStyle,
) -> Option<MarkRect> {
    let from = (clamp_px(from_px.0), clamp_px(from_px.1));
    let to = (clamp_px(to_px.0), clamp_px(to_px.1));
    let colour = match style {
        ArrowStyle::Feasible => ARROW_COLOUR,
        ArrowStyle::Infeasible => INFEASIBLE_COLOUR,
    };
    arrow_shape(img, from, to, 5.0, 18.0, OUTLINE_COLOUR);
    arrow_shape(img, from, to, 3.0, 15.0, colour);
    if style == ArrowStyle::Infeasible {
        let m = ((from.0 + to.0) / 2.0, (from.1 + to.1) / 2.0);
        let s = 10.0;
        thick_line(
            img,
            (m.0 - s, m.1 - s),
            (m.0 + s, m.1 + s),
            2.5,
            CROSS_COLOUR,
        );
        thick_line(
            img,
            (m.0 - s, m.1 + s),
            (m.0 + s, m.1 - s),
            2.5,
            CROSS_COLOUR,
        );
    }
    let text = label?;
    let font_px = 18.0;
    let size = label_size(text, font_px, 2);
    let (dx, dy) = (to.0 - from.0, to.1 - from.1);
    let len = dx.hypot(dy).max(1e-3);
    let (ux, uy) = (dx / len, dy / len);
    // just past the tip: half the label's extent along the arrow, plus a gap
    let off = ux.abs() * size.0 as f32 / 2.0 + uy.abs() * size.1 as f32 / 2.0 + 4.0;
    let (cx, cy) = (to.0 + ux * off, to.1 + uy * off);
    let rect = rect_centred(f64::from(cx), f64::from(cy), size, img.dimensions());
    let bg = match style {
        ArrowStyle::Feasible => ARROW_COLOUR,
        ArrowStyle::Infeasible => CROSS_COLOUR,
    };
    draw_label(img, rect, text, font_px, 2, bg);
    Some(rect)
}

/// Draws `label` centred at a fixed place given as fractions of the image size (a door's
/// `left`/`right`, clamped inside the image). Returns the label's rectangle.
pub fn fixed_mark(img: &mut RgbImage, x_frac: f64, y_frac: f64, label: &str) -> MarkRect {
    let fx = if x_frac.is_finite() {
        x_frac.clamp(0.0, 1.0)
    } else {
        0.5
    };
    let fy = if y_frac.is_finite() {
        y_frac.clamp(0.0, 1.0)
    } else {
        0.5
    };
    let (w, h) = img.dimensions();
    let size = label_size(label, 22.0, 3);
    let rect = rect_centred(fx * f64::from(w), fy * f64::from(h), size, (w, h));
    draw_label(img, rect, label, 22.0, 3, Rgb([255, 225, 25]));
    rect
}

/// The size a `w × h` tile takes in [`tile_grid`]'s box of `tile_size` (at least 8 × 8): scaled
/// to fit, aspect kept.
pub fn tile_fit_size(w: u32, h: u32, tile_size: (u32, u32)) -> (u32, u32) {
    let (tw, th) = (tile_size.0.max(8), tile_size.1.max(8));
    let s = (f64::from(tw) / f64::from(w.max(1))).min(f64::from(th) / f64::from(h.max(1)));
    (
        ((f64::from(w) * s).round() as u32).clamp(1, tw),
        ((f64::from(h) * s).round() as u32).clamp(1, th),
    )
}

/// A grid of labelled tiles (the lettered landmark goal images): `cols` per row, each image
/// scaled to fit `tile_size` (width, height) keeping its aspect, its label in a caption strip
/// *above* the picture, so no label ever hides part of a landmark view (which may show printed
/// signs). An empty list gives one blank tile.
/// A tile already at its [`tile_fit_size`] is placed as it is.
pub fn tile_grid(tiles: &[(String, RgbImage)], cols: u32, tile_size: (u32, u32)) -> RgbImage {
    let gap = 6u32;
    let (tw, th) = (tile_size.0.max(8), tile_size.1.max(8));
    let font_px = (th as f32 / 8.0).clamp(14.0, 32.0);
    let strip_h = label_size("A", font_px, 3).1;
    let cols = cols
        .max(1)
        .min(u32::try_from(tiles.len()).unwrap_or(u32::MAX).max(1));
    let rows = u32::try_from(tiles.len())
        .unwrap_or(u32::MAX)
        .div_ceil(cols)
        .max(1);
    let cell_h = strip_h + th;
    let (w, h) = (
        cols * tw + (cols + 1) * gap,
        rows * cell_h + (rows + 1) * gap,
    );
    let mut out = RgbImage::from_pixel(w, h, Rgb([40, 40, 40]));
    for (i, (label, tile)) in tiles.iter().enumerate() {
        let i = u32::try_from(i).unwrap_or(u32::MAX);
        let (cx, cy) = (
            gap + (i % cols) * (tw + gap),
            gap + (i / cols) * (cell_h + gap),
        );
        let py = cy + strip_h;
        if tile.width() > 0 && tile.height() > 0 {
            let (sw, sh) = tile_fit_size(tile.width(), tile.height(), (tw, th));
            // a tile already scaled to its box (the landmarks generator does that, faster) is
            // placed as it is
            let scaled = if tile.dimensions() == (sw, sh) {
                std::borrow::Cow::Borrowed(tile)
            } else {
                std::borrow::Cow::Owned(image::imageops::resize(
                    tile,
                    sw,
                    sh,
                    image::imageops::FilterType::Triangle,
                ))
            };
            image::imageops::replace(
                &mut out,
                &*scaled,
                i64::from(cx + (tw - sw) / 2),
                i64::from(py + (th - sh) / 2),
            );
        }
        let size = label_size(label, font_px, 3);
        let rect = MarkRect {
            x_px: cx,
            y_px: cy,
            width_px: size.0.min(tw),
            height_px: strip_h,
        };
        draw_label(
            &mut out,
            rect,
            label,
            font_px,
            3,
            palette_colour(i as usize),
        );
    }
    out
}

/// The picture area of tile `i` in a [`tile_grid`] of the same arguments (below its caption).
pub fn tile_picture_rect(i: usize, cols: u32, tile_size: (u32, u32)) -> MarkRect {
    let gap = 6u32;
    let (tw, th) = (tile_size.0.max(8), tile_size.1.max(8));
    let font_px = (th as f32 / 8.0).clamp(14.0, 32.0);
    let strip_h = label_size("A", font_px, 3).1;
    let cols = cols.max(1);
    let i = u32::try_from(i).unwrap_or(u32::MAX);
    MarkRect {
        x_px: gap + (i % cols) * (tw + gap),
        y_px: gap + (i / cols) * (strip_h + th + gap) + strip_h,
        width_px: tw,
        height_px: th,
    }
}
