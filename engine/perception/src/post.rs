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
            "text": self.segment.text,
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
        let i = (y * frame.width + x) as usize * 3;
        for (c, v) in self.channels.iter_mut().zip(&frame.rgb[i..i + 3]) {
            c.push(*v);
        }
    }

    fn name(self) -> String {
        let med = |mut v: Vec<u8>| {
            v.sort_unstable();
            v.get(v.len() / 2).copied().unwrap_or(0)
        };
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

fn nearest_ground(g: Ground<'_>, points_map: &[Point3<f64>], base: Pose2) -> Option<Pose2> {
    if points_map.is_empty() {
        return None;
    }
    bumble_geom::camera::approach_pose(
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
    let (rx, ry) = (cx.round(), cy.round());
    if rx >= 0.0 && ry >= 0.0 && mask.get(rx as u32, ry as u32) {
        return (rx as u32, ry as u32);
    }
    let mut best = (0u32, 0u32);
    let mut best_d = f64::INFINITY;
    for (x, y) in mask.iter() {
        let d = (f64::from(x) - cx).powi(2) + (f64::from(y) - cy).powi(2);
        if d < best_d {
            best_d = d;
            best = (x, y);
        }
    }
    best
}
