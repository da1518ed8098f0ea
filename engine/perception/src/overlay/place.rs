//! Segment marks: greedy placement in request order, labels beside small segments with leader
//! lines, printed text kept clear, and the blocked-position maps that make crowded images fast.

use super::mark::{MarkOptions, MarkRect, MarkRequest, PlacedMark, contrasting, palette_colour};
use super::text::{draw_label, label_size, rect_centred};

use bumble_geom::Mask;
use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_filled_circle_mut, draw_line_segment_mut};

struct MaskInfo {
    anchor: (u32, u32),
    bbox: Option<MarkRect>,
}

fn mask_info(mask: &Mask) -> MaskInfo {
    let n = mask.count();
    let Some(b) = mask.bbox() else {
        return MaskInfo {
            anchor: (mask.width() / 2, mask.height() / 2),
            bbox: None,
        };
    };
    // sums a word at a time: a mark costs its mask's words, not its pixels
    let (_, sx, sy) = mask.pixel_sums();
    let (cx, cy) = (sx as f64 / n as f64, sy as f64 / n as f64);
    // the centroid itself when it is on the mask (cheap, the common case); else the nearest pixel
    let anchor = mask.nearest_pixel(cx, cy).unwrap_or((b.x_min, b.y_min));
    let bbox = MarkRect {
        x_px: b.x_min,
        y_px: b.y_min,
        width_px: b.x_max - b.x_min + 1,
        height_px: b.y_max - b.y_min + 1,
    };
    MaskInfo {
        anchor,
        bbox: Some(bbox),
    }
}

fn inflate(r: MarkRect, by: u32) -> MarkRect {
    let x = r.x_px.saturating_sub(by);
    let y = r.y_px.saturating_sub(by);
    MarkRect {
        x_px: x,
        y_px: y,
        width_px: r.right_px() + by - x,
        height_px: r.bottom_px() + by - y,
    }
}

/// Pixels no label may cover (printed text), with O(1) rectangle queries: a summed-area table
/// over the text's bounding box (clipped to the image), so building it costs the text's area,
/// not the image's.
struct KeepClear {
    /// The table's first column and row in the image, and its size in pixels.
    x0: usize,
    y0: usize,
    w: usize,
    h: usize,
    /// `(w + 1) * (h + 1)` prefix sums.
    sat: Vec<u32>,
}

/// Labels keep this many pixels away from printed text, so glyph edges stay crisp.
const TEXT_MARGIN_PX: u32 = 2;

impl KeepClear {
    fn new(mask: Option<&Mask>, dims: (u32, u32)) -> Option<KeepClear> {
        let b = mask?.bbox()?;
        let mask = mask?;
        let (x0, y0) = (b.x_min as usize, b.y_min as usize);
        let x1 = (b.x_max as usize + 1).min(dims.0 as usize);
        let y1 = (b.y_max as usize + 1).min(dims.1 as usize);
        if x0 >= x1 || y0 >= y1 {
            return None;
        }
        let (w, h) = (x1 - x0, y1 - y0);
        let mut sat = vec![0u32; (w + 1) * (h + 1)];
        for y in 0..h {
            let mut row = 0u32;
            for x in 0..w {
                row += u32::from(mask.get((x0 + x) as u32, (y0 + y) as u32));
                sat[(y + 1) * (w + 1) + x + 1] = sat[y * (w + 1) + x + 1] + row;
            }
        }
        (sat[(w + 1) * (h + 1) - 1] > 0).then_some(KeepClear { x0, y0, w, h, sat })
    }

    /// Whether any kept-clear pixel lies in `r` grown by the margin.
    fn hits(&self, r: &MarkRect) -> bool {
        // the grown rectangle in table coordinates, clipped to the table (no text outside it)
        let clip = |v: usize, origin: usize, len: usize| v.saturating_sub(origin).min(len);
        let x0 = clip(
            r.x_px.saturating_sub(TEXT_MARGIN_PX) as usize,
            self.x0,
            self.w,
        );
        let y0 = clip(
            r.y_px.saturating_sub(TEXT_MARGIN_PX) as usize,
            self.y0,
            self.h,
        );
        let x1 = clip((r.right_px() + TEXT_MARGIN_PX) as usize, self.x0, self.w);
        let y1 = clip((r.bottom_px() + TEXT_MARGIN_PX) as usize, self.y0, self.h);
        if x0 >= x1 || y0 >= y1 {
            return false;
        }
        let at = |x: usize, y: usize| self.sat[y * (self.w + 1) + x];
        at(x1, y1) + at(x0, y0) > at(x0, y1) + at(x1, y0)
    }
}

/// Rectangles bucketed by the grid cells they touch, so "does `r` meet any of them" tests only
/// the rectangles near `r` (with 100 marks the placement search tests thousands of positions
/// per mark against every label placed and every small segment).
struct Rects {
    rects: Vec<MarkRect>,
    cols: usize,
    rows: usize,
    cells: Vec<Vec<u32>>,
}

/// The side of a [`Rects`] cell, pixels (about two labels).
const RECTS_CELL_PX: u32 = 32;

impl Rects {
    fn new(dims: (u32, u32)) -> Rects {
        let cols = dims.0.div_ceil(RECTS_CELL_PX).max(1) as usize;
        let rows = dims.1.div_ceil(RECTS_CELL_PX).max(1) as usize;
        Rects {
            rects: Vec::new(),
            cols,
            rows,
            cells: vec![Vec::new(); cols * rows],
        }
    }

    fn with(dims: (u32, u32), rects: impl IntoIterator<Item = MarkRect>) -> Rects {
        let mut out = Rects::new(dims);
        for r in rects {
            out.push(r);
        }
        out
    }

    /// The cells `r` touches (clamped to the grid: rectangles past the image edge go to the
    /// border cells, so every intersection is still found).
    fn span(&self, r: &MarkRect) -> Option<(usize, usize, usize, usize)> {
        if r.width_px == 0 || r.height_px == 0 {
            return None;
        }
        let c = |v: u32, n: usize| ((v / RECTS_CELL_PX) as usize).min(n - 1);
        Some((
            c(r.x_px, self.cols),
            c(r.right_px() - 1, self.cols),
            c(r.y_px, self.rows),
            c(r.bottom_px() - 1, self.rows),
        ))
    }

    fn push(&mut self, r: MarkRect) {
        let i = self.rects.len() as u32;
        self.rects.push(r);
        if let Some((x0, x1, y0, y1)) = self.span(&r) {
            for y in y0..=y1 {
                for x in x0..=x1 {
                    self.cells[y * self.cols + x].push(i);
                }
            }
        }
    }

    fn meets(&self, r: &MarkRect) -> bool {
        let Some((x0, x1, y0, y1)) = self.span(r) else {
            return false;
        };
        (y0..=y1).any(|y| {
            (x0..=x1).any(|x| {
                self.cells[y * self.cols + x]
                    .iter()
                    .any(|&i| self.rects[i as usize].intersects(r))
            })
        })
    }
}

/// What a candidate label position must keep clear of.
struct Clear<'a> {
    placed: Option<&'a Rects>,
    avoid: &'a Rects,
    text: Option<&'a KeepClear>,
}

impl Clear<'_> {
    fn free(&self, r: &MarkRect) -> bool {
        !self.placed.is_some_and(|p| p.meets(r))
            && !self.avoid.meets(r)
            && !self.text.is_some_and(|t| t.hits(r))
    }
}

/// The label positions (top-left corners) of one label size that meet a small segment's box
/// or a placed label, a byte per position: the placement search's free test in one load instead
/// of a walk over the nearby rectangles, and counts of the open positions, so a search that
/// cannot succeed anywhere is not run. Built for a size the first time a mark of that size needs
/// a long search, then kept up to date as labels are placed. Printed text is not in it (the
/// text test is O(1) already and is made on the positions found open).
struct Blocked {
    size: (u32, u32),
    /// Positions per row (`x` in `0..nx`) and rows (`y` in `0..ny`).
    nx: usize,
    ny: usize,
    /// [`NEAR_SMALL`] | [`NEAR_PLACED`] per position.
    cells: Vec<u8>,
    /// Positions that meet no small segment and no placed label.
    open: usize,
    /// Positions that meet no small segment (labels may overlap: the crowded search).
    open_crowded: usize,
}

/// A label here would meet a small segment's box.
const NEAR_SMALL: u8 = 1;
/// A label here would meet a label placed before.
const NEAR_PLACED: u8 = 2;

impl Blocked {
    /// The positions of a `size` label in a `dims` image; None when it does not fit.
    fn new(size: (u32, u32), dims: (u32, u32), avoid: &Rects, placed: &Rects) -> Option<Blocked> {
        if size.0 == 0 || size.1 == 0 || size.0 > dims.0 || size.1 > dims.1 {
            return None;
        }
        let (nx, ny) = (
            (dims.0 - size.0 + 1) as usize,
            (dims.1 - size.1 + 1) as usize,
        );
        let mut b = Blocked {
            size,
            nx,
            ny,
            cells: vec![0; nx * ny],
            open: nx * ny,
            open_crowded: nx * ny,
        };
        // painted uncounted, then counted once
        for r in &avoid.rects {
            b.fill(r, NEAR_SMALL, false);
        }
        for r in &placed.rects {
            b.fill(r, NEAR_PLACED, false);
        }
        b.open = b.cells.iter().filter(|&&c| c == 0).count();
        b.open_crowded = b.cells.iter().filter(|&&c| c & NEAR_SMALL == 0).count();
        Some(b)
    }

    /// Marks the positions where a label would share a pixel with `o` (a label at `x` meets
    /// `o` when `x < o.right` and `o.x < x + width`, and likewise down), keeping the counts.
    fn paint(&mut self, o: &MarkRect, bit: u8) {
        self.fill(o, bit, true);
    }

    /// [`Blocked::paint`]; the counts are kept only when `count`.
    fn fill(&mut self, o: &MarkRect, bit: u8, count: bool) {
        if o.width_px == 0 || o.height_px == 0 {
            return; // an empty rectangle meets nothing (as in `Rects`)
        }
        let span = |lo: u32, len: u32, end: u32, n: usize| {
            let first = (i64::from(lo) - i64::from(len) + 1).max(0);
            let last = (i64::from(end) - 1).min(n as i64 - 1);
            (first <= last).then_some((first as usize, last as usize))
        };
        let (Some((x0, x1)), Some((y0, y1))) = (
            span(o.x_px, self.size.0, o.right_px(), self.nx),
            span(o.y_px, self.size.1, o.bottom_px(), self.ny),
        ) else {
            return;
        };
        // every position painted is closed (bit is not 0): it was open if its byte was 0, and
        // open to the crowded search if it had no NEAR_SMALL
        for y in y0..=y1 {
            let row = &mut self.cells[y * self.nx + x0..=y * self.nx + x1];
            if count {
                self.open -= row.iter().filter(|&&c| c == 0).count();
                if bit & NEAR_SMALL != 0 {
                    self.open_crowded -= row.iter().filter(|&&c| c & NEAR_SMALL == 0).count();
                }
            }
            for c in row.iter_mut() {
                *c |= bit;
            }
        }
    }

    /// [`raster_search`] read from the map: the same positions in the same order (every second
    /// one, nearest the anchor wins, the first in raster order among equals), one byte each.
    fn raster(
        &self,
        anchor: (u32, u32),
        crowded: bool,
        text: Option<&KeepClear>,
    ) -> Option<MarkRect> {
        let (sw, sh) = self.size;
        let near = if crowded { NEAR_SMALL } else { u8::MAX };
        let mut best: Option<(u64, MarkRect)> = None;
        for y in (0..self.ny).step_by(2) {
            let row = &self.cells[y * self.nx..(y + 1) * self.nx];
            for x in (0..self.nx).step_by(2) {
                if row[x] & near != 0 {
                    continue;
                }
                let r = MarkRect {
                    x_px: x as u32,
                    y_px: y as u32,
                    width_px: sw,
                    height_px: sh,
                };
                if text.is_some_and(|t| t.hits(&r)) {
                    continue;
                }
                let dx = i64::from(r.x_px + sw / 2) - i64::from(anchor.0);
                let dy = i64::from(r.y_px + sh / 2) - i64::from(anchor.1);
                let d = (dx * dx + dy * dy) as u64;
                if best.is_none_or(|(bd, _)| d < bd) {
                    best = Some((d, r));
                }
            }
        }
        best.map(|(_, r)| r)
    }

    /// [`Clear::free`] for `r` (labels placed count unless `crowded`); None when `r` is not a
    /// position of this map (another size, or not inside the image).
    fn free(&self, r: &MarkRect, crowded: bool, text: Option<&KeepClear>) -> Option<bool> {
        let (x, y) = (r.x_px as usize, r.y_px as usize);
        if (r.width_px, r.height_px) != self.size || x >= self.nx || y >= self.ny {
            return None;
        }
        let c = self.cells[y * self.nx + x];
        let near = if crowded { c & NEAR_SMALL } else { c };
        Some(near == 0 && !text.is_some_and(|t| t.hits(r)))
    }
}

/// `cos` and `sin` of the ring positions [`place`] tries (ring `k` has `8k` angles), computed
/// once per drawing rather than once per try.
#[derive(Default)]
struct Rings {
    rings: Vec<Vec<(f64, f64)>>,
}

impl Rings {
    fn ring(&mut self, k: u32) -> &[(f64, f64)] {
        let k = k as usize;
        while self.rings.len() <= k {
            let n = 8 * self.rings.len() as u32;
            self.rings.push(
                (0..n)
                    .map(|j| {
                        let a = std::f64::consts::TAU * f64::from(j) / f64::from(n);
                        (a.cos(), a.sin())
                    })
                    .collect(),
            );
        }
        &self.rings[k]
    }
}

/// What a placement search came to.
enum Search {
    Found(MarkRect),
    /// Every position was tried: none is free.
    Nowhere,
    /// The try budget ran out first.
    GaveUp,
}

/// The label a search places: the anchor of its segment, the segment's box when it is small
/// (the label then goes beside it), and the label's size.
#[derive(Debug, Clone, Copy)]
struct Want {
    anchor: (u32, u32),
    small_box: Option<MarkRect>,
    size: (u32, u32),
}

/// Finds a free place for a label of `size`, trying centres best first: for an ordinary segment
/// its anchor and then rings around it; for a small one the eight places beside its box first.
/// Rings are generated lazily, so an uncrowded mark costs one or two tests. `free` is the test
/// ([`Clear::free`] or its [`Blocked`] map); after `budget` tries the search gives up.
fn place(
    want: Want,
    img: (u32, u32),
    free: &dyn Fn(&MarkRect) -> bool,
    rings: &mut Rings,
    budget: usize,
) -> Search {
    let Want {
        anchor,
        small_box,
        size,
    } = want;
    let tries = std::cell::Cell::new(0usize);
    let try_at = |cx: f64, cy: f64| {
        tries.set(tries.get() + 1);
        let r = rect_centred(cx, cy, size, img);
        free(&r).then_some(r)
    };
    let (ax, ay) = (f64::from(anchor.0), f64::from(anchor.1));
    let (lw, lh) = (f64::from(size.0), f64::from(size.1));
    if let Some(b) = small_box {
        let gap = 3.0;
        let (x0, y0, x1, y1) = (
            f64::from(b.x_px),
            f64::from(b.y_px),
            f64::from(b.right_px()),
            f64::from(b.bottom_px()),
        );
        let (mx, my) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        for k in 0..4 {
            let g = gap + f64::from(k) * lh / 2.0;
            let (dx, dy) = (lw / 2.0 + g, lh / 2.0 + g);
            let beside = [
                (x1 + dx, my),
                (x0 - dx, my),
                (mx, y0 - dy),
                (mx, y1 + dy),
                (x1 + dx, y0 - dy),
                (x0 - dx, y0 - dy),
                (x1 + dx, y1 + dy),
                (x0 - dx, y1 + dy),
            ];
            if let Some(r) = beside.iter().find_map(|&(cx, cy)| try_at(cx, cy)) {
                return Search::Found(r);
            }
        }
    } else if let Some(r) = try_at(ax, ay) {
        return Search::Found(r);
    }
    let step = (lh / 2.0).max(4.0);
    let max_r = f64::from(img.0.max(img.1));
    let mut k = 1u32;
    while f64::from(k) * step <= max_r {
        let r = f64::from(k) * step;
        for &(cos, sin) in rings.ring(k) {
            if let Some(found) = try_at(ax + r * cos, ay + r * sin) {
                return Search::Found(found);
            }
        }
        if tries.get() > budget {
            return Search::GaveUp;
        }
        k += 1;
    }
    Search::Nowhere
}

/// Plain searches try at most this many positions before the mark's [`Blocked`] map is built
/// (an uncrowded mark needs one or two; a crowded one thousands).
const PLAIN_TRIES: usize = 200;

/// How a mark's label is placed: the plain tests, or (`fast`) the [`Blocked`] maps.
struct Placer<'a> {
    dims: (u32, u32),
    avoid: &'a Rects,
    text: Option<&'a KeepClear>,
    rings: Rings,
    /// Maps by label size, kept up to date as labels are placed.
    maps: Vec<Blocked>,
    fast: bool,
}

impl Placer<'_> {
    /// Where the label `want` of a segment goes, and whether it had to
    /// overlap another label (same result whether `fast` or not).
    fn find(&mut self, want: Want, placed: &Rects) -> Option<(MarkRect, bool)> {
        if !self.fast {
            return self.plain(want, placed);
        }
        let dims = self.dims;
        let clear = Clear {
            placed: Some(placed),
            avoid: self.avoid,
            text: self.text,
        };
        let mut ring_done = false;
        if !self.maps.iter().any(|m| m.size == want.size) {
            match place(want, dims, &|r| clear.free(r), &mut self.rings, PLAIN_TRIES) {
                Search::Found(r) => return Some((r, false)),
                Search::Nowhere => ring_done = true,
                Search::GaveUp => {}
            }
            match Blocked::new(want.size, dims, self.avoid, placed) {
                Some(map) => self.maps.push(map),
                None => return self.plain(want, placed),
            }
        }
        let map = self.maps.iter().find(|m| m.size == want.size)?;
        let text = self.text;
        let free = |r: &MarkRect| map.free(r, false, text).unwrap_or_else(|| clear.free(r));
        let found = if map.open == 0 {
            None
        } else {
            let ring = if ring_done {
                None
            } else {
                match place(want, dims, &free, &mut self.rings, usize::MAX) {
                    Search::Found(r) => Some(r),
                    Search::Nowhere | Search::GaveUp => None,
                }
            };
            ring.or_else(|| map.raster(want.anchor, false, text))
        };
        found.map(|r| (r, false)).or_else(|| {
            (map.open_crowded > 0)
                .then(|| map.raster(want.anchor, true, text))
                .flatten()
                .map(|r| (r, true))
        })
    }

    /// [`Placer::find`] with the plain tests only: every position tested against the
    /// rectangles themselves.
    fn plain(&mut self, want: Want, placed: &Rects) -> Option<(MarkRect, bool)> {
        let dims = self.dims;
        let clear = Clear {
            placed: Some(placed),
            avoid: self.avoid,
            text: self.text,
        };
        // no room anywhere: overlap another label rather than printed text or a small face
        let crowded = Clear {
            placed: None,
            ..clear
        };
        let ring = place(want, dims, &|r| clear.free(r), &mut self.rings, usize::MAX);
        let ring = match ring {
            Search::Found(r) => Some(r),
            Search::Nowhere | Search::GaveUp => None,
        };
        ring.or_else(|| raster_search(want.anchor, want.size, dims, &|r| clear.free(r)))
            .map(|r| (r, false))
            .or_else(|| {
                raster_search(want.anchor, want.size, dims, &|r| crowded.free(r)).map(|r| (r, true))
            })
    }

    /// Records a placed label in the maps.
    fn placed(&mut self, r: &MarkRect) {
        for m in &mut self.maps {
            m.paint(r, NEAR_PLACED);
        }
    }
}

/// Draws `marks` on `img` and returns where each went, in request order. Labels never overlap
/// each other and stay inside the image (unless the image cannot hold them, then `forced`);
/// small segments are never covered by any label. See [`draw_segment_marks_clear_of`] to keep
/// printed text visible too.
pub fn draw_segment_marks(
    img: &mut RgbImage,
    marks: &[MarkRequest<'_>],
    opts: MarkOptions,
) -> Vec<PlacedMark> {
    draw_segment_marks_clear_of(img, marks, opts, None)
}

/// [`draw_segment_marks`] that also keeps every pixel of `text` (printed text and symbols, as a
/// text detector found them) visible: no label is placed on it (a label that finds no room
/// elsewhere overlaps another label rather than text), and leader lines and dots that cross it
/// are drawn under it. Result: 0 mark pixels on text pixels.
pub fn draw_segment_marks_clear_of(
    img: &mut RgbImage,
    marks: &[MarkRequest<'_>],
    opts: MarkOptions,
    text: Option<&Mask>,
) -> Vec<PlacedMark> {
    let guard = TextGuard::save(img, text);
    let placed = draw_marks_inner(img, marks, opts, text, true);
    guard.restore(img);
    placed
}

/// Keeps printed text visible under whatever is drawn between [`TextGuard::save`] and
/// [`TextGuard::restore`] (arrows, leader lines, fixed marks): it saves the pixels of the text
/// mask and puts them back.
#[derive(Debug, Clone, Default)]
pub struct TextGuard {
    saved: Vec<(u32, u32, Rgb<u8>)>,
}

impl TextGuard {
    /// Saves the pixels of `img` under `text` (nothing when there is no mask).
    pub fn save(img: &RgbImage, text: Option<&Mask>) -> TextGuard {
        let Some(mask) = text else {
            return TextGuard::default();
        };
        let (w, h) = img.dimensions();
        TextGuard {
            saved: mask
                .iter()
                .filter(|&(x, y)| x < w && y < h)
                .map(|(x, y)| (x, y, *img.get_pixel(x, y)))
                .collect(),
        }
    }

    /// Puts the saved pixels back.
    pub fn restore(&self, img: &mut RgbImage) {
        for &(x, y, p) in &self.saved {
            img.put_pixel(x, y, p);
        }
    }
}

/// Places and draws the marks; `fast` (always, but for the tests that compare the two) finds
/// the same places with the [`Blocked`] maps.
fn draw_marks_inner(
    img: &mut RgbImage,
    marks: &[MarkRequest<'_>],
    opts: MarkOptions,
    text: Option<&Mask>,
    fast: bool,
) -> Vec<PlacedMark> {
    let dims = img.dimensions();
    let keep_clear = KeepClear::new(text, dims);
    let infos: Vec<MaskInfo> = marks.iter().map(|m| mask_info(m.mask)).collect();
    if opts.outlines {
        for (i, m) in marks.iter().enumerate() {
            draw_outline(img, m.mask, palette_colour(i));
        }
    }
    // small segments' boxes are kept clear of every label
    let avoid = Rects::with(
        dims,
        marks
            .iter()
            .zip(&infos)
            .filter(|(m, _)| m.small)
            .filter_map(|(_, i)| i.bbox.map(|b| inflate(b, 1))),
    );
    let mut placed_rects = Rects::new(dims);
    let mut placer = Placer {
        dims,
        avoid: &avoid,
        text: keep_clear.as_ref(),
        rings: Rings::default(),
        maps: Vec::new(),
        fast,
    };
    let mut out = Vec::with_capacity(marks.len());
    for (m, info) in marks.iter().zip(&infos) {
        let font_px = if m.small {
            opts.small_font_px
        } else {
            opts.font_px
        };
        let size = label_size(&m.id, font_px, opts.padding_px);
        let small_box = if m.small { info.bbox } else { None };
        let fits = size.0 <= dims.0 && size.1 <= dims.1;
        let found = if fits {
            placer.find(
                Want {
                    anchor: info.anchor,
                    small_box,
                    size,
                },
                &placed_rects,
            )
        } else {
            None
        };
        let (rect, forced) = match found {
            Some(found) => found,
            None => (
                rect_centred(
                    f64::from(info.anchor.0),
                    f64::from(info.anchor.1),
                    size,
                    dims,
                ),
                true,
            ),
        };
        placed_rects.push(rect);
        placer.placed(&rect);
        out.push(PlacedMark {
            id: m.id.clone(),
            rect,
            anchor: info.anchor,
            forced,
        });
    }
    // leader lines first, so labels sit on top of them; a small segment's line stops at its
    // edge so its face stays visible
    for (i, ((m, p), info)) in marks.iter().zip(&out).zip(&infos).enumerate() {
        if m.small {
            if let Some(b) = info.bbox {
                draw_leader_to_edge(img, p.rect, inflate(b, 1), palette_colour(i));
            }
        } else if !p.rect.contains(p.anchor.0, p.anchor.1) {
            draw_leader(img, p, palette_colour(i));
        }
    }
    for (i, (m, p)) in marks.iter().zip(&out).enumerate() {
        let font_px = if m.small {
            opts.small_font_px
        } else {
            opts.font_px
        };
        draw_label(
            img,
            p.rect,
            &m.id,
            font_px,
            opts.padding_px,
            palette_colour(i),
        );
    }
    out
}

/// Every position on a coarse raster, nearest to the anchor first (the last resort in crowded
/// images).
fn raster_search(
    anchor: (u32, u32),
    size: (u32, u32),
    dims: (u32, u32),
    free: &dyn Fn(&MarkRect) -> bool,
) -> Option<MarkRect> {
    let step = 2u32;
    let mut best: Option<(u64, MarkRect)> = None;
    let mut y = 0;
    while y + size.1 <= dims.1 {
        let mut x = 0;
        while x + size.0 <= dims.0 {
            let r = MarkRect {
                x_px: x,
                y_px: y,
                width_px: size.0,
                height_px: size.1,
            };
            if free(&r) {
                let dx = i64::from(x + size.0 / 2) - i64::from(anchor.0);
                let dy = i64::from(y + size.1 / 2) - i64::from(anchor.1);
                let d = (dx * dx + dy * dy) as u64;
                if best.is_none_or(|(bd, _)| d < bd) {
                    best = Some((d, r));
                }
            }
            x += step;
        }
        y += step;
    }
    best.map(|(_, r)| r)
}

fn draw_leader(img: &mut RgbImage, p: &PlacedMark, colour: Rgb<u8>) {
    let r = p.rect;
    let (ax, ay) = (p.anchor.0 as f32, p.anchor.1 as f32);
    let nx = ax.clamp(r.x_px as f32, (r.right_px().saturating_sub(1)) as f32);
    let ny = ay.clamp(r.y_px as f32, (r.bottom_px().saturating_sub(1)) as f32);
    let shadow = contrasting(colour);
    draw_line_segment_mut(img, (ax + 1.0, ay), (nx + 1.0, ny), shadow);
    draw_line_segment_mut(img, (ax, ay), (nx, ny), colour);
    draw_filled_circle_mut(img, (p.anchor.0 as i32, p.anchor.1 as i32), 2, colour);
}

/// A leader line from the label `rect` to just outside `target` (a small segment's box, grown
/// by a pixel): it points at the segment and touches none of its pixels.
fn draw_leader_to_edge(img: &mut RgbImage, rect: MarkRect, target: MarkRect, colour: Rgb<u8>) {
    let centre = |r: MarkRect| {
        (
            (f64::from(r.x_px) + f64::from(r.right_px())) / 2.0,
            (f64::from(r.y_px) + f64::from(r.bottom_px())) / 2.0,
        )
    };
    let (lx, ly) = centre(rect);
    // the point of the target box nearest the label, one pixel outside it
    let tx = lx.clamp(f64::from(target.x_px) - 1.0, f64::from(target.right_px()));
    let ty = ly.clamp(f64::from(target.y_px) - 1.0, f64::from(target.bottom_px()));
    // the label's point nearest that
    let sx = tx.clamp(
        f64::from(rect.x_px),
        f64::from(rect.right_px().saturating_sub(1)),
    );
    let sy = ty.clamp(
        f64::from(rect.y_px),
        f64::from(rect.bottom_px().saturating_sub(1)),
    );
    if target.contains(sx as u32, sy as u32) {
        return;
    }
    let (sx, sy, tx, ty) = (sx as f32, sy as f32, tx as f32, ty as f32);
    let shadow = contrasting(colour);
    let (w, h) = img.dimensions();
    let mut put = |x: f32, y: f32, c: Rgb<u8>| {
        let (xi, yi) = (x.round() as i64, y.round() as i64);
        if xi >= 0 && yi >= 0 && (xi as u32) < w && (yi as u32) < h {
            let (xu, yu) = (xi as u32, yi as u32);
            if !target.contains(xu, yu) {
                img.put_pixel(xu, yu, c);
            }
        }
    };
    let n = ((tx - sx).abs().max((ty - sy).abs()).ceil() as i32).max(1);
    for k in 0..=n {
        let t = k as f32 / n as f32;
        let (x, y) = (sx + (tx - sx) * t, sy + (ty - sy) * t);
        put(x + 1.0, y, shadow);
        put(x, y + 1.0, shadow);
    }
    for k in 0..=n {
        let t = k as f32 / n as f32;
        put(sx + (tx - sx) * t, sy + (ty - sy) * t, colour);
    }
}

/// Draws the outline of `mask` (pixels with a 4-neighbour outside the mask) in `colour`.
pub fn draw_outline(img: &mut RgbImage, mask: &Mask, colour: Rgb<u8>) {
    let (w, h) = img.dimensions();
    for (x, y) in mask.iter() {
        if x >= w || y >= h {
            continue;
        }
        let edge = x == 0
            || y == 0
            || !mask.get(x - 1, y)
            || !mask.get(x + 1, y)
            || !mask.get(x, y - 1)
            || !mask.get(x, y + 1);
        if edge {
            img.put_pixel(x, y, colour);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::overlay::letters;
    use bumble_geom::mask::PixelBox;

    /// A small seeded generator (xorshift64*), so the scenes are the same on every run.
    struct Rng(u64);

    impl Rng {
        fn below(&mut self, n: u32) -> u32 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            ((self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 33) % u64::from(n.max(1))) as u32
        }
    }

    fn boxed(w: u32, h: u32, x: u32, y: u32, bw: u32, bh: u32) -> Mask {
        Mask::from_box(
            w,
            h,
            PixelBox {
                x_min: x.min(w - 1),
                y_min: y.min(h - 1),
                x_max: (x + bw).min(w - 1),
                y_max: (y + bh).min(h - 1),
            },
        )
    }

    /// A scene: segment masks (some small, some on a crowded grid like the step benchmark's,
    /// some piled up in one place) and, for some, printed text as rectangles of text pixels.
    fn scene(seed: u64, w: u32, h: u32, n: u32) -> (Vec<Mask>, Vec<bool>, Option<Mask>) {
        let mut rng = Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
        let grid = rng.below(2) == 0;
        let cols = (f64::from(n).sqrt().ceil() as u32).max(1);
        let rows = n.div_ceil(cols);
        let mut masks = Vec::new();
        let mut small = Vec::new();
        for i in 0..n {
            let m = if grid {
                let (cw, ch) = (w / cols, h / rows);
                let (c, r) = (i % cols, i / cols);
                boxed(
                    w,
                    h,
                    c * cw + cw / 5,
                    r * ch + ch / 5,
                    cw * 3 / 5,
                    ch * 3 / 5,
                )
            } else if rng.below(4) == 0 {
                // piled up near one spot
                boxed(w, h, w / 2 + rng.below(20), h / 2 + rng.below(20), 20, 15)
            } else {
                let (bw, bh) = (5 + rng.below(w / 3), 5 + rng.below(h / 3));
                boxed(w, h, rng.below(w), rng.below(h), bw, bh)
            };
            let b = m
                .bbox()
                .map_or(0, |b| (b.x_max - b.x_min + 1) * (b.y_max - b.y_min + 1));
            small.push(m.count() < 900 || b < 8_000 || rng.below(5) == 0);
            masks.push(m);
        }
        let text = (rng.below(2) == 0).then(|| {
            let mut t = Mask::new(w, h);
            for _ in 0..1 + rng.below(12) {
                let (x, y) = (rng.below(w), rng.below(h));
                let (tw, th) = (3 + rng.below(40), 3 + rng.below(12));
                for yy in y..(y + th).min(h) {
                    for xx in x..(x + tw).min(w) {
                        if rng.below(3) > 0 {
                            t.set(xx, yy, true);
                        }
                    }
                }
            }
            t
        });
        (masks, small, text)
    }

    fn draw(
        masks: &[Mask],
        small: &[bool],
        text: Option<&Mask>,
        letters_ids: bool,
        fast: bool,
        dims: (u32, u32),
    ) -> (RgbImage, Vec<PlacedMark>) {
        let reqs: Vec<MarkRequest<'_>> = masks
            .iter()
            .zip(small)
            .enumerate()
            .map(|(i, (m, &s))| MarkRequest {
                id: if letters_ids {
                    letters(i)
                } else {
                    (i + 1).to_string()
                },
                mask: m,
                small: s,
            })
            .collect();
        let mut img = RgbImage::from_fn(dims.0, dims.1, |x, y| {
            Rgb([(x % 251) as u8, (y % 241) as u8, ((x ^ y) % 256) as u8])
        });
        let guard = TextGuard::save(&img, text);
        let placed = draw_marks_inner(&mut img, &reqs, MarkOptions::default(), text, fast);
        guard.restore(&mut img);
        (img, placed)
    }

    #[test]
    fn the_blocked_maps_place_every_mark_where_the_plain_search_does() {
        let mut compared = 0;
        let mut forced = 0;
        for (seed, (w, h), n) in [
            (1, (640, 480), 100),
            (2, (640, 480), 100),
            (3, (640, 480), 25),
            (4, (640, 480), 60),
            (5, (320, 240), 40),
            (6, (320, 240), 80),
            (7, (200, 150), 30),
            (8, (160, 120), 12),
            (9, (640, 480), 5),
            (10, (1280, 720), 100),
            (11, (320, 240), 120),
            (12, (64, 48), 6),
        ] {
            let (masks, small, text) = scene(seed, w, h, n);
            for letters_ids in [false, true] {
                let plain = draw(&masks, &small, text.as_ref(), letters_ids, false, (w, h));
                let fast = draw(&masks, &small, text.as_ref(), letters_ids, true, (w, h));
                assert_eq!(plain.1, fast.1, "scene {seed}: placements differ");
                assert!(
                    plain.0.as_raw() == fast.0.as_raw(),
                    "scene {seed}: the images differ"
                );
                compared += plain.1.len();
                forced += plain.1.iter().filter(|p| p.forced).count();
            }
        }
        // the scenes exercise both the easy and the crowded searches
        assert!(
            compared > 1000 && forced > 100,
            "{compared} marks, {forced} forced"
        );
    }

    #[test]
    fn the_text_table_finds_exactly_the_text_pixels_a_scan_finds() {
        let mut rng = Rng(99);
        for case in 0..30u32 {
            let dims = (90 + case % 7, 60 + case % 5);
            // masks of the image's size, and some of another size (pixels outside the image)
            let (mw, mh) = if case % 4 == 0 {
                (dims.0 + 20, dims.1 - 10)
            } else {
                dims
            };
            let mut text = Mask::new(mw, mh);
            for _ in 0..rng.below(30) {
                text.set(rng.below(mw), rng.below(mh), true);
            }
            let table = KeepClear::new(Some(&text), dims);
            let scan = |r: &MarkRect| {
                let m = TEXT_MARGIN_PX;
                let (x0, y0) = (r.x_px.saturating_sub(m), r.y_px.saturating_sub(m));
                let x1 = (r.right_px() + m).min(dims.0);
                let y1 = (r.bottom_px() + m).min(dims.1);
                (y0..y1).any(|y| (x0..x1).any(|x| text.get(x, y)))
            };
            let in_image = (0..dims.1).any(|y| (0..dims.0).any(|x| text.get(x, y)));
            assert_eq!(table.is_some(), in_image, "case {case}");
            for _ in 0..300 {
                let r = MarkRect {
                    x_px: rng.below(dims.0 + 5),
                    y_px: rng.below(dims.1 + 5),
                    width_px: 1 + rng.below(30),
                    height_px: 1 + rng.below(20),
                };
                let hit = table.as_ref().is_some_and(|t| t.hits(&r));
                assert_eq!(hit, scan(&r), "case {case} {r:?}");
            }
        }
    }

    #[test]
    fn a_blocked_map_agrees_with_the_rectangles_at_every_position() {
        let dims = (120, 90);
        let avoid = Rects::with(
            dims,
            [
                MarkRect {
                    x_px: 10,
                    y_px: 10,
                    width_px: 30,
                    height_px: 20,
                },
                MarkRect {
                    x_px: 0,
                    y_px: 70,
                    width_px: 121,
                    height_px: 25,
                },
                MarkRect {
                    x_px: 100,
                    y_px: 0,
                    width_px: 1,
                    height_px: 1,
                },
            ],
        );
        let mut placed = Rects::with(
            dims,
            [MarkRect {
                x_px: 50,
                y_px: 30,
                width_px: 24,
                height_px: 22,
            }],
        );
        let size = (24, 22);
        let mut map = Blocked::new(size, dims, &avoid, &placed).expect("fits");
        let late = MarkRect {
            x_px: 80,
            y_px: 40,
            width_px: 24,
            height_px: 22,
        };
        placed.push(late);
        map.paint(&late, NEAR_PLACED);
        let (mut open, mut open_crowded) = (0, 0);
        for y in 0..=dims.1 - size.1 {
            for x in 0..=dims.0 - size.0 {
                let r = MarkRect {
                    x_px: x,
                    y_px: y,
                    width_px: size.0,
                    height_px: size.1,
                };
                let clear = Clear {
                    placed: Some(&placed),
                    avoid: &avoid,
                    text: None,
                };
                let crowded = Clear {
                    placed: None,
                    avoid: &avoid,
                    text: None,
                };
                assert_eq!(map.free(&r, false, None), Some(clear.free(&r)), "{r:?}");
                assert_eq!(map.free(&r, true, None), Some(crowded.free(&r)), "{r:?}");
                open += usize::from(clear.free(&r));
                open_crowded += usize::from(crowded.free(&r));
            }
        }
        assert_eq!((map.open, map.open_crowded), (open, open_crowded));
        assert!(open > 0 && open < open_crowded);
        let outside = MarkRect {
            x_px: dims.0 - size.0 + 1,
            y_px: 0,
            width_px: size.0,
            height_px: size.1,
        };
        assert_eq!(map.free(&outside, false, None), None);
    }
}
