//! Segment post-processing: a segment's mask is back-projected through the frame's depth into
//! map-frame points, from which come the centroid, the distance to the robot ("unknown" when no
//! masked pixel has valid depth), a mask pixel near the middle of the mask (where a mark goes and
//! where the oracle looks), and optionally the free ground pose next to the object.
//!
//! Geometry is `bumble_geom`'s: one [`DepthView`] per frame (the camera, base pose and depth
//! checked once; the same back-projection [`bumble_geom::Camera::back_project`] uses), walked
//! in one pass per mask that also sums the pixel centroid, and bounded to
//! [`MAX_POINTS_PER_SEGMENT`] points per segment.
//!
//! Nothing here fails: a segment whose mask does not fit the frame is kept with all its pixels
//! counted invalid and the reason in [`Perceived::problem`], so one bad segment never hides the
//! others.

use bumble_core::{Frame, Segment, Target};
use bumble_geom::nalgebra::{Point2, Point3};
use bumble_geom::{DepthView, InflatedMap, OccupancyGrid, Overlay, Pose2};

/// Robot radius used by [`postprocess`] when it inflates a plain occupancy grid.
pub const DEFAULT_ROBOT_RADIUS_M: f64 = 0.3;
/// Furthest the ground pose may be from the object's footprint in [`postprocess`].
pub const DEFAULT_MAX_STANDOFF_M: f64 = 1.0;

/// A segment with its back-projected geometry.
#[derive(Debug, Clone)]
pub struct Perceived {
    /// The segment as perception returned it.
    pub segment: Segment,
    /// Mask pixels with valid depth.
    pub valid_points: usize,
    /// Mask pixels with NaN, infinite or non-positive depth.
    pub invalid_points: usize,
    /// Centroid of the valid points in the map frame `[x, y, z]`; None when none was valid.
    pub centroid_map: Option<[f64; 3]>,
    /// Horizontal distance from the base to the nearest valid point; None means "distance
    /// unknown" (all depth invalid) and prompts must say so.
    pub distance_m: Option<f64>,
    /// The free ground pose next to the object, facing it (None without a map, or when no free
    /// cell lies within the standoff).
    pub nearest_ground: Option<Pose2>,
    /// A mask pixel nearest the mask's centroid `(u, v)` (for an empty mask, the bbox centre).
    pub pixel: (u32, u32),
    /// Safety tags copied from [`Segment::tags`].
    pub tags: Vec<String>,
    /// The colour a captioner would name for the segment (`red`, `light grey`), from the median
    /// of its pixels in the frame; None when the mask does not fit the image.
    pub colour: Option<String>,
    /// Why back-projection could not run (mask or depth of the wrong size), if it could not.
    pub problem: Option<String>,
}

impl Perceived {
    /// Fraction of the mask's pixels with invalid depth, in [0, 1] (1 for an empty mask).
    pub fn invalid_fraction(&self) -> f64 {
        let total = self.valid_points + self.invalid_points;
        if total == 0 {
            1.0
        } else {
            self.invalid_points as f64 / total as f64
        }
    }

    /// The segment as a primitive's [`Target`] in frame `frame_seq`.
    pub fn to_target(&self, frame_seq: u64) -> Target {
        Target {
            frame_seq,
            bbox: self.segment.bbox,
            mask: self.segment.mask.clone(),
            centroid_map: self.centroid_map,
            distance_m: self.distance_m,
            valid_points: self.valid_points,
            invalid_points: self.invalid_points,
        }
    }

    /// The `segments` generator's candidate payload (docs/contracts.md): `segment` is the
    /// segment's index in the perception result, `frame_seq` the frame it came from.
    pub fn payload(&self, frame_seq: u64, segment: usize) -> serde_json::Value {
        let b = self.segment.bbox;
        serde_json::json!({
            "frame_seq": frame_seq,
            "segment": segment,
            "bbox": [b.x_min, b.y_min, b.x_max, b.y_max],
            "pixel": [self.pixel.0, self.pixel.1],
            "centroid_map": self.centroid_map,
            "distance_m": self.distance_m,
            "label": self.segment.label,
            "colour": self.colour,
        })
    }
}

/// The map the ground pose is searched on, built once per floor and shared between steps.
#[derive(Debug, Clone, Copy)]
pub struct Ground<'a> {
    /// The floor map inflated by the robot radius.
    pub map: &'a InflatedMap,
    /// Dynamic obstacles (closed doors, chairs) the robot may not stand on.
    pub overlays: &'a [Overlay],
    /// Furthest the pose may be from the object's footprint.
    pub max_standoff_m: f64,
}

/// Post-processes `segments` of `frame`; with `grid`, also finds each object's nearest ground
/// pose (the grid is inflated by [`DEFAULT_ROBOT_RADIUS_M`] once per call; callers on a hot path
/// build an [`InflatedMap`] once and use [`postprocess_on`]).
pub fn postprocess(
    frame: &Frame,
    segments: Vec<Segment>,
    grid: Option<&OccupancyGrid>,
) -> Vec<Perceived> {
    let inflated = grid.and_then(|g| InflatedMap::new(g, DEFAULT_ROBOT_RADIUS_M).ok());
    let ground = inflated.as_ref().map(|map| Ground {
        map,
        overlays: &[],
        max_standoff_m: DEFAULT_MAX_STANDOFF_M,
    });
    postprocess_on(frame, segments, ground)
}

/// [`postprocess`] against a prepared [`Ground`] (or none).
pub fn postprocess_on(
    frame: &Frame,
    segments: Vec<Segment>,
    ground: Option<Ground<'_>>,
) -> Vec<Perceived> {
    let view = frame
        .camera
        .depth_view(frame.base_pose, &frame.depth_m)
        .map_err(|e| e.to_string());
    segments
        .into_iter()
        .map(|s| one(&view, frame, s, ground))
        .collect()
}

/// Geometry is computed from at most this many valid pixels per segment, taken at an even
/// stride over the mask; counts of valid and invalid pixels are always exact. 512 evenly spread
/// points keep the centroid and the nearest distance within a few pixels' footprint of the full
/// computation, while 25 large segments stay well under a millisecond.
pub const MAX_POINTS_PER_SEGMENT: usize = 512;

fn one(
    view: &Result<DepthView<'_>, String>,
    frame: &Frame,
    segment: Segment,
    ground: Option<Ground<'_>>,
) -> Perceived {
    let tags = segment.tags.clone();
    let mut out = Perceived {
        valid_points: 0,
        invalid_points: segment.mask.count(),
        centroid_map: None,
        distance_m: None,
        nearest_ground: None,
        pixel: (0, 0),
        tags,
        colour: None,
        problem: None,
        segment,
    };
    let mask = out.segment.mask.clone();
    let view = match view.as_ref().map(|v| v.check_mask(&mask).map(|()| v)) {
        Ok(Ok(v)) => v,
        Ok(Err(e)) => {
            out.colour = colour_of(frame, &mask);
            out.pixel = central_pixel(&out.segment);
            out.problem = Some(e.to_string());
            return out;
        }
        Err(e) => {
            out.colour = colour_of(frame, &mask);
            out.pixel = central_pixel(&out.segment);
            out.problem = Some(e.clone());
            return out;
        }
    };
    // one walk over the mask in row-major order, a 64-pixel word at a time: every
    // `stride`-th pixel with valid depth is back-projected and every colour-stride-th pixel
    // sampled for the colour (see `colour_of`); the rest is counted, not visited
    let mut colour = ColourSamples::new(frame, &mask);
    let stride = mask.count().div_ceil(MAX_POINTS_PER_SEGMENT).max(1);
    let (_, sx, sy) = mask.pixel_sums();
    let mut valid = 0usize;
    let mut points_map: Vec<Point3<f64>> =
        Vec::with_capacity(mask.count().min(MAX_POINTS_PER_SEGMENT + 1));
    let mut sum = bumble_geom::nalgebra::Vector3::zeros();
    let mut nearest = f64::INFINITY;
    let w = mask.width() as usize;
    // the index (among the mask's pixels, among its valid ones) of the next one taken
    let (mut walked, mut next_sample, mut next_point) = (0usize, 0usize, 0usize);
    let (first, words) = mask.words();
    for (k, &bits) in words.iter().enumerate() {
        if bits == 0 {
            continue;
        }
        let base = (first + k) * 64;
        if let Some(c) = colour.as_mut() {
            let n = bits.count_ones() as usize;
            let mut set = SetBits::new(bits);
            while next_sample < walked + n {
                c.take(frame, base + set.take(next_sample - walked));
                next_sample += c.stride;
            }
            walked += n;
        }
        let with_depth = bits & view.valid_word(first + k);
        let n = with_depth.count_ones() as usize;
        let mut set = SetBits::new(with_depth);
        while next_point < valid + n {
            let i = base + set.take(next_point - valid);
            let (x, y) = ((i % w) as u32, (i / w) as u32);
            if let Some(z) = view.depth_at(x, y) {
                let p = view.point(x, y, z);
                nearest = nearest.min(p.base.x.hypot(p.base.y));
                sum += p.map.coords;
                points_map.push(p.map);
            }
            next_point += stride;
        }
        valid += n;
    }
    let n = mask.count();
    out.colour = colour.map(ColourSamples::name);
    out.valid_points = valid;
    out.invalid_points = n - valid;
    out.pixel = if n == 0 {
        central_pixel(&out.segment)
    } else {
        nearest_on_mask(&mask, sx as f64 / n as f64, sy as f64 / n as f64)
    };
    if !points_map.is_empty() {
        let c = sum / points_map.len() as f64;
        out.centroid_map = Some([c.x, c.y, c.z]);
        out.distance_m = Some(nearest);
        if let Some(g) = ground {
            out.nearest_ground = nearest_ground(g, &points_map, frame.base_pose);
        }
    }
    out
}

/// Pixels sampled per segment for its colour.
const COLOUR_SAMPLES: usize = 400;

/// The colour name of the median pixel of `mask` in `frame` (per channel, so printed ink and
/// highlights do not shift it), from every `n / COLOUR_SAMPLES`-th mask pixel.
fn colour_of(frame: &Frame, mask: &bumble_geom::Mask) -> Option<String> {
    let mut samples = ColourSamples::new(frame, mask)?;
    for (x, y) in mask.iter() {
        samples.offer(frame, x, y);
    }
    Some(samples.name())
}

/// The pixels a segment's colour is named from: every `stride`-th pixel of its mask, in walk
/// order; None when the mask is empty or does not fit the frame.
struct ColourSamples {
    stride: usize,
    skip: usize,
    channels: [Vec<u8>; 3],
}

impl ColourSamples {
    fn new(frame: &Frame, mask: &bumble_geom::Mask) -> Option<ColourSamples> {
        let (w, h) = (frame.width, frame.height);
        let n = mask.count();
        if n == 0
            || mask.width() != w
            || mask.height() != h
            || frame.rgb.len() != (w * h * 3) as usize
        {
            return None;
        }
        let cap = COLOUR_SAMPLES + 1;
        Some(ColourSamples {
            stride: n.div_ceil(COLOUR_SAMPLES).max(1),
            skip: 0,
            channels: [
                Vec::with_capacity(cap),
                Vec::with_capacity(cap),
                Vec::with_capacity(cap),
            ],
        })
    }

    /// The next mask pixel of the walk.
    #[inline]
    fn offer(&mut self, frame: &Frame, x: u32, y: u32) {
        if self.skip > 0 {
            self.skip -= 1;
            return;
        }
        self.skip = self.stride - 1;
        self.take(frame, (y * frame.width + x) as usize);
    }

    /// Samples the pixel at row-major index `i` (a mask pixel the walk takes).
    #[inline]
    fn take(&mut self, frame: &Frame, i: usize) {
        let i = i * 3;
        for (c, v) in self.channels.iter_mut().zip(&frame.rgb[i..i + 3]) {
            c.push(*v);
        }
    }

    fn name(self) -> String {
        let med = |v: Vec<u8>| median(&v);
        let [r, g, b] = self.channels;
        colour_name([med(r), med(g), med(b)]).to_string()
    }
}

/// A plain colour name for an RGB value, the words people use for objects: greys by lightness,
/// brown / beige for dark or pale oranges, otherwise the hue.
pub fn colour_name(rgb: [u8; 3]) -> &'static str {
    let [r, g, b] = rgb.map(|v| f64::from(v) / 255.0);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let (v, c) = (max, max - min);
    let s = if max > 0.0 { c / max } else { 0.0 };
    if v < 0.15 {
        return "black";
    }
    if s < 0.18 || c < 0.08 {
        return match v {
            v if v > 0.85 => "white",
            v if v > 0.6 => "light grey",
            v if v > 0.35 => "grey",
            _ => "dark grey",
        };
    }
    let hue = if max == r {
        60.0 * (((g - b) / c).rem_euclid(6.0))
    } else if max == g {
        60.0 * ((b - r) / c + 2.0)
    } else {
        60.0 * ((r - g) / c + 4.0)
    };
    match hue {
        h if !(15.0..345.0).contains(&h) => {
            if v < 0.45 && s < 0.7 {
                "brown"
            } else if s < 0.45 && v > 0.75 {
                "pink"
            } else {
                "red"
            }
        }
        h if h < 45.0 => {
            if v < 0.65 {
                "brown"
            } else if s < 0.35 {
                "beige"
            } else {
                "orange"
            }
        }
        h if h < 70.0 => {
            if v < 0.55 {
                "olive"
            } else if s < 0.35 {
                "beige"
            } else {
                "yellow"
            }
        }
        h if h < 160.0 => "green",
        h if h < 200.0 => "cyan",
        h if h < 260.0 => "blue",
        h if h < 300.0 => "purple",
        _ => "pink",
    }
}

/// The value at index `len / 2` of `v` sorted (0 when empty), counted rather than sorted.
fn median(v: &[u8]) -> u8 {
    let mut counts = [0usize; 256];
    for &c in v {
        counts[usize::from(c)] += 1;
    }
    let mut below = 0;
    for (value, &n) in counts.iter().enumerate() {
        below += n;
        if below > v.len() / 2 {
            return value as u8;
        }
    }
    0
}

/// The set bits of a word, taken in increasing order.
struct SetBits {
    /// The bits not taken or passed yet, and how many were taken or passed.
    rest: u64,
    passed: usize,
}

impl SetBits {
    fn new(bits: u64) -> SetBits {
        SetBits {
            rest: bits,
            passed: 0,
        }
    }

    /// The index of the `k`-th set bit of the word (from bit 0; `k` at least the last `k` taken
    /// plus one and below the popcount); the bits before it are passed.
    #[inline]
    fn take(&mut self, k: usize) -> usize {
        for _ in self.passed..k {
            self.rest &= self.rest - 1;
        }
        let i = self.rest.trailing_zeros() as usize;
        self.rest &= self.rest.wrapping_sub(1);
        self.passed = k + 1;
        i
    }
}

fn nearest_ground(g: Ground<'_>, points_map: &[Point3<f64>], base: Pose2) -> Option<Pose2> {
    if points_map.is_empty() {
        return None;
    }
    bumble_geom::approach::approach_pose(
        g.map,
        g.overlays,
        points_map,
        Point2::new(base.x_m, base.y_m),
        g.max_standoff_m,
    )
}

/// The mask pixel nearest the mask's centroid (ties: the first in row order); the bbox centre
/// for an empty mask.
pub fn central_pixel(segment: &Segment) -> (u32, u32) {
    let mask = &segment.mask;
    let n = mask.count();
    if n == 0 {
        let b = segment.bbox;
        return (
            b.x_min + (b.x_max.saturating_sub(b.x_min)) / 2,
            b.y_min + (b.y_max.saturating_sub(b.y_min)) / 2,
        );
    }
    let (_, sx, sy) = mask.pixel_sums();
    nearest_on_mask(mask, sx as f64 / n as f64, sy as f64 / n as f64)
}

/// The mask pixel nearest (cx, cy): the rounded point itself when it is on the mask (the common,
/// cheap case; at most half a pixel from the centroid either way), else a scan.
fn nearest_on_mask(mask: &bumble_geom::Mask, cx: f64, cy: f64) -> (u32, u32) {
    mask.nearest_pixel(cx, cy).unwrap_or((0, 0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use bumble_geom::mask::PixelBox;
    use bumble_geom::{Camera, HeadMount, Intrinsics, Mask};
    use std::sync::Arc;

    /// The walk `one` made before it went a word at a time: every pixel visited (the
    /// reference the word-at-a-time walk must agree with exactly).
    #[allow(clippy::too_many_lines)]
    fn one_plain(
        view: &Result<DepthView<'_>, String>,
        frame: &Frame,
        segment: Segment,
        ground: Option<Ground<'_>>,
    ) -> Perceived {
        let tags = segment.tags.clone();
        let mut out = Perceived {
            valid_points: 0,
            invalid_points: segment.mask.count(),
            centroid_map: None,
            distance_m: None,
            nearest_ground: None,
            pixel: (0, 0),
            tags,
            colour: None,
            problem: None,
            segment,
        };
        let mask = out.segment.mask.clone();
        let view = match view.as_ref().map(|v| v.check_mask(&mask).map(|()| v)) {
            Ok(Ok(v)) => v,
            Ok(Err(e)) => {
                out.colour = colour_of(frame, &mask);
                out.pixel = central_pixel(&out.segment);
                out.problem = Some(e.to_string());
                return out;
            }
            Err(e) => {
                out.colour = colour_of(frame, &mask);
                out.pixel = central_pixel(&out.segment);
                out.problem = Some(e.clone());
                return out;
            }
        };
        // the colour's samples are taken in the same walk over the mask (see `colour_of`)
        let mut colour = ColourSamples::new(frame, &mask);
        let stride = mask.count().div_ceil(MAX_POINTS_PER_SEGMENT).max(1);
        let (mut sx, mut sy) = (0u64, 0u64);
        let mut valid = 0usize;
        let mut points_map: Vec<Point3<f64>> =
            Vec::with_capacity(mask.count().min(MAX_POINTS_PER_SEGMENT + 1));
        let mut sum = bumble_geom::nalgebra::Vector3::zeros();
        let mut nearest = f64::INFINITY;
        let mut skip = 0usize;
        for (x, y) in mask.iter() {
            sx += u64::from(x);
            sy += u64::from(y);
            if let Some(c) = colour.as_mut() {
                c.offer(frame, x, y);
            }
            let Some(z) = view.depth_at(x, y) else {
                continue;
            };
            valid += 1;
            if skip > 0 {
                skip -= 1;
                continue;
            }
            skip = stride - 1;
            let p = view.point(x, y, z);
            nearest = nearest.min(p.base.x.hypot(p.base.y));
            sum += p.map.coords;
            points_map.push(p.map);
        }
        let n = mask.count();
        out.colour = colour.map(ColourSamples::name);
        out.valid_points = valid;
        out.invalid_points = n - valid;
        out.pixel = if n == 0 {
            central_pixel(&out.segment)
        } else {
            nearest_on_mask(&mask, sx as f64 / n as f64, sy as f64 / n as f64)
        };
        if !points_map.is_empty() {
            let c = sum / points_map.len() as f64;
            out.centroid_map = Some([c.x, c.y, c.z]);
            out.distance_m = Some(nearest);
            if let Some(g) = ground {
                out.nearest_ground = nearest_ground(g, &points_map, frame.base_pose);
            }
        }
        out
    }

    /// xorshift64*: the same frames and masks on every run.
    struct Rng(u64);

    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
        }
        fn below(&mut self, n: u32) -> u32 {
            ((self.next() >> 33) % u64::from(n.max(1))) as u32
        }
    }

    fn frame(rng: &mut Rng, w: u32, h: u32) -> Frame {
        let n = (w * h) as usize;
        let depth = (0..n)
            .map(|i| match rng.below(40) {
                0 => f32::NAN,
                1 => f32::INFINITY,
                2 => -0.5,
                3 => 0.0,
                4 => f32::MIN_POSITIVE / 4.0, // subnormal, still positive
                5 => -0.0,
                6 => -f32::NAN,
                7 => f32::NEG_INFINITY,
                8 => f32::MAX,
                9 => f32::from_bits(1), // the smallest positive
                _ => 0.4 + (i % 97) as f32 * 0.03 + rng.below(100) as f32 * 0.001,
            })
            .collect();
        Frame {
            seq: 3,
            width: w,
            height: h,
            rgb: Arc::new((0..n * 3).map(|_| rng.below(256) as u8).collect()),
            depth_m: Arc::new(depth),
            camera: Camera {
                intrinsics: Intrinsics::from_hfov(w, h, 1.1),
                mount: HeadMount {
                    height_m: 1.1,
                    pan_rad: 0.1,
                    tilt_rad: 0.35,
                }
                .into(),
            },
            base_pose: bumble_geom::Pose2::new(1.5, -2.0, 0.7),
        }
    }

    fn masks(rng: &mut Rng, w: u32, h: u32) -> Vec<Mask> {
        let mut out = vec![Mask::new(w, h)];
        // every pixel, the last pixel only, a whole last row
        out.push(Mask::from_box(
            w,
            h,
            PixelBox {
                x_min: 0,
                y_min: 0,
                x_max: w - 1,
                y_max: h - 1,
            },
        ));
        let mut last = Mask::new(w, h);
        last.set(w - 1, h - 1, true);
        out.push(last);
        out.push(Mask::from_box(
            w,
            h,
            PixelBox {
                x_min: 0,
                y_min: h - 1,
                x_max: w - 1,
                y_max: h - 1,
            },
        ));
        for _ in 0..40 {
            let (x0, y0) = (rng.below(w), rng.below(h));
            let b = PixelBox {
                x_min: x0,
                y_min: y0,
                x_max: (x0 + rng.below(w / 2 + 1)).min(w - 1),
                y_max: (y0 + rng.below(h / 2 + 1)).min(h - 1),
            };
            let mut m = Mask::from_box(w, h, b);
            // holes and speckle: rows that straddle words, runs of every length
            for _ in 0..rng.below(2000) {
                m.set(rng.below(w), rng.below(h), rng.below(3) == 0);
            }
            out.push(m);
        }
        out
    }

    fn segment(mask: Mask) -> Segment {
        Segment {
            label: "object".into(),
            score: 0.5,
            bbox: mask.bbox().unwrap_or(PixelBox {
                x_min: 0,
                y_min: 0,
                x_max: 0,
                y_max: 0,
            }),
            mask: Arc::new(mask),
            tags: vec!["fragile".into()],
        }
    }

    #[test]
    fn the_word_walk_gives_what_the_pixel_walk_gave() {
        let mut rng = Rng(0x5EED_1234_ABCD_0001);
        let mut compared = 0;
        for (w, h) in [
            (640, 480),
            (100, 37),
            (63, 65),
            (1280, 720),
            (1, 1),
            (64, 1),
        ] {
            let frame = frame(&mut rng, w, h);
            let view = frame
                .camera
                .depth_view(frame.base_pose, &frame.depth_m)
                .map_err(|e| e.to_string());
            for mask in masks(&mut rng, w, h) {
                let fast = one(&view, &frame, segment(mask.clone()), None);
                let plain = one_plain(&view, &frame, segment(mask), None);
                assert_eq!(format!("{fast:?}"), format!("{plain:?}"), "{w}x{h}");
                compared += usize::from(plain.distance_m.is_some());
            }
        }
        assert!(compared > 100, "{compared} segments with a distance");
    }

    #[test]
    fn the_counted_median_is_the_sorted_one() {
        let mut rng = Rng(77);
        assert_eq!(median(&[]), 0);
        for len in [1usize, 2, 3, 4, 5, 399, 400, 401] {
            for spread in [1u32, 7, 256] {
                let v: Vec<u8> = (0..len)
                    .map(|_| (rng.below(spread) * 3 % 256) as u8)
                    .collect();
                let mut sorted = v.clone();
                sorted.sort_unstable();
                assert_eq!(median(&v), sorted[len / 2], "{v:?}");
            }
        }
    }
}
