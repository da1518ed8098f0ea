//! Conversions between ROS messages and bumble's types: colour and depth images to the
//! [`bumble_core::Frame`] buffers, `CameraInfo` + the camera's extrinsics to a
//! [`bumble_geom::Camera`], masks to run lengths and back, and a small TF buffer that composes
//! `map → odom → base_link` from whichever publishers send its pieces.

use crate::msg::{CameraInfo, Image, Time, Transform, TransformStamped};
use bumble_geom::camera::{Intrinsics, Mount};
use bumble_geom::{Camera, Mask, Pose2};
use nalgebra::{Isometry3, Quaternion as NQuat, Translation3, UnitQuaternion};
use std::collections::BTreeMap;

/// An error unless `img`'s step and data hold its rows of `bytes_per_px`-byte pixels (`what`
/// names the image: `colour`, `depth`).
fn holds_pixels(img: &Image, what: &str, bytes_per_px: usize) -> Result<(), String> {
    let (w, h, step) = (img.width as usize, img.height as usize, img.step as usize);
    if step < w * bytes_per_px || img.data.len() < step * h {
        return Err(format!(
            "{what} image {w}x{h} {}: step {} and {} data bytes do not hold the pixels",
            img.encoding,
            img.step,
            img.data.len()
        ));
    }
    Ok(())
}

/// Colour pixels as RGB8, row-major, top row first.
///
/// One allocation, one pass: each encoding has its own loop over exact-size rows and pixels
/// with constant channel offsets, so the compiler drops the bounds checks and unrolls it
/// (this is most of the cost of a frame, see `benches/frame.rs`).
pub fn color_to_rgb(img: &Image) -> Result<Vec<u8>, String> {
    let (w, h) = (img.width as usize, img.height as usize);
    let (channels, swap) = match img.encoding.as_str() {
        "rgb8" => (3, false),
        "bgr8" => (3, true),
        "rgba8" => (4, false),
        "bgra8" => (4, true),
        other => {
            return Err(format!(
                "colour image encoding `{other}` is not supported: publish rgb8, bgr8, rgba8 or bgra8"
            ));
        }
    };
    let step = img.step as usize;
    holds_pixels(img, "colour", channels)?;
    let mut out = vec![0u8; w * h * 3];
    if w == 0 || h == 0 {
        return Ok(out);
    }
    // rows without their padding; when there is none, the image is one long row
    let (src, dst_row) = if step == w * channels {
        (
            img.data[..w * h * channels].chunks_exact(w * h * channels),
            w * h * 3,
        )
    } else {
        (img.data[..step * h].chunks_exact(step), w * 3)
    };
    for (s, d) in src.zip(out.chunks_exact_mut(dst_row)) {
        match (channels, swap) {
            (3, false) => d.copy_from_slice(&s[..d.len()]),
            (3, true) => swizzle::<3, true>(s, d),
            (4, false) => swizzle::<4, false>(s, d),
            _ => swizzle::<4, true>(s, d),
        }
    }
    Ok(out)
}

/// RGB from `C`-byte pixels (RGB order, or BGR when `SWAP`).
#[inline(always)]
fn swizzle<const C: usize, const SWAP: bool>(src: &[u8], dst: &mut [u8]) {
    for (s, d) in src.chunks_exact(C).zip(dst.chunks_exact_mut(3)) {
        let (r, b) = if SWAP { (s[2], s[0]) } else { (s[0], s[2]) };
        d[0] = r;
        d[1] = s[1];
        d[2] = b;
    }
}

/// Depth in metres, NaN where invalid (0 in `16UC1`, non-finite or ≤ 0 in `32FC1`).
///
/// One allocation, one branch-free pass per row (see [`color_to_rgb`]).
pub fn depth_to_m(img: &Image) -> Result<Vec<f32>, String> {
    let (w, h) = (img.width as usize, img.height as usize);
    let step = img.step as usize;
    let big = img.is_bigendian != 0;
    let bytes = match img.encoding.as_str() {
        "16UC1" | "mono16" => 2,
        "32FC1" => 4,
        other => {
            return Err(format!(
                "depth image encoding `{other}` is not supported: publish 16UC1 (millimetres) or 32FC1 (metres)"
            ));
        }
    };
    holds_pixels(img, "depth", bytes)?;
    let mut out = vec![0f32; w * h];
    if w == 0 || h == 0 {
        return Ok(out);
    }
    let (src, dst_row) = if step == w * bytes {
        (img.data[..w * h * bytes].chunks_exact(w * h * bytes), w * h)
    } else {
        (img.data[..step * h].chunks_exact(step), w)
    };
    for (s, d) in src.zip(out.chunks_exact_mut(dst_row)) {
        match (bytes, big) {
            (2, false) => depth_row::<2>(s, d, |b| mm_to_m(u16::from_le_bytes([b[0], b[1]]))),
            (2, true) => depth_row::<2>(s, d, |b| mm_to_m(u16::from_be_bytes([b[0], b[1]]))),
            (_, false) => depth_row::<4>(s, d, |b| {
                metres(f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            }),
            _ => depth_row::<4>(s, d, |b| {
                metres(f32::from_be_bytes([b[0], b[1], b[2], b[3]]))
            }),
        }
    }
    Ok(out)
}

#[inline(always)]
fn depth_row<const B: usize>(src: &[u8], dst: &mut [f32], f: impl Fn(&[u8]) -> f32) {
    for (s, d) in src.chunks_exact(B).zip(dst.iter_mut()) {
        *d = f(s);
    }
}

/// Millimetres to metres; 0 is "no return".
#[inline(always)]
fn mm_to_m(mm: u16) -> f32 {
    if mm == 0 {
        f32::NAN
    } else {
        f32::from(mm) * 0.001
    }
}

/// Metres, NaN unless finite and positive.
#[inline(always)]
fn metres(m: f32) -> f32 {
    if m.is_finite() && m > 0.0 {
        m
    } else {
        f32::NAN
    }
}

/// An RGB8 buffer as a `rgb8` image.
pub fn rgb_image(rgb: &[u8], width: u32, height: u32, stamp: Time, frame: &str) -> Image {
    image(rgb.to_vec(), (width, height, 3), "rgb8", stamp, frame)
}

/// An image of `size` (width, height, bytes per pixel) in `encoding`, rows packed.
fn image(data: Vec<u8>, size: (u32, u32, u32), encoding: &str, stamp: Time, frame: &str) -> Image {
    let (width, height, bytes_per_px) = size;
    Image {
        header: crate::msg::Header {
            stamp,
            frame_id: frame.into(),
        },
        height,
        width,
        encoding: encoding.into(),
        is_bigendian: 0,
        step: width * bytes_per_px,
        data,
    }
}

/// Depth in metres as a `32FC1` image (NaN stays NaN: "no return").
pub fn depth_image(depth_m: &[f32], width: u32, height: u32, stamp: Time, frame: &str) -> Image {
    let mut data = Vec::with_capacity(depth_m.len() * 4);
    for d in depth_m {
        data.extend_from_slice(&d.to_le_bytes());
    }
    image(data, (width, height, 4), "32FC1", stamp, frame)
}

/// Intrinsics from `CameraInfo.k`.
pub fn intrinsics(info: &CameraInfo) -> Result<Intrinsics, String> {
    let k = &info.k;
    let i = Intrinsics {
        width: info.width,
        height: info.height,
        fx: k[0],
        fy: k[4],
        cx: k[2],
        cy: k[5],
    };
    i.validate()
        .map_err(|e| format!("camera_info is not usable: {e}"))?;
    Ok(i)
}

/// `CameraInfo` for intrinsics (no distortion).
pub fn camera_info(i: &Intrinsics, stamp: Time, frame: &str) -> CameraInfo {
    CameraInfo {
        header: crate::msg::Header {
            stamp,
            frame_id: frame.into(),
        },
        height: i.height,
        width: i.width,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k: [i.fx, 0.0, i.cx, 0.0, i.fy, i.cy, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [
            i.fx, 0.0, i.cx, 0.0, 0.0, i.fy, i.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
        ],
        binning_x: 0,
        binning_y: 0,
        roi: crate::msg::RegionOfInterest::default(),
    }
}

/// A transform message's isometry.
pub fn isometry(t: &Transform) -> Isometry3<f64> {
    let q = UnitQuaternion::from_quaternion(NQuat::new(
        t.rotation.w,
        t.rotation.x,
        t.rotation.y,
        t.rotation.z,
    ));
    Isometry3::from_parts(
        Translation3::new(t.translation.x, t.translation.y, t.translation.z),
        q,
    )
}

/// A `nav_msgs/OccupancyGrid` (a map or a costmap) as a grid. The resolution travels as a
/// float32: it is read back as the shortest decimal that float prints as (0.025, not
/// 0.02500000037252903), so a grid sent by bumble is the grid it was, cell for cell.
pub fn grid_of_msg(m: &crate::msg::OccupancyGridMsg) -> Result<bumble_geom::OccupancyGrid, String> {
    let res: f64 = m
        .info
        .resolution
        .to_string()
        .parse()
        .map_err(|e| format!("{e}"))?;
    bumble_geom::OccupancyGrid::new(
        m.info.width,
        m.info.height,
        res,
        m.info.origin.to_pose2(),
        m.data.clone(),
    )
    .map_err(|e| e.to_string())
}

/// An isometry as a transform message.
pub fn transform(iso: &Isometry3<f64>) -> Transform {
    let q = iso.rotation;
    Transform {
        translation: crate::msg::Point {
            x: iso.translation.x,
            y: iso.translation.y,
            z: iso.translation.z,
        },
        rotation: crate::msg::Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
    }
}

/// The camera model from intrinsics and the optical frame's pose in the base frame (any
/// mount: offset, tilted, rolled; fails only on a transform that is not finite).
pub fn camera(i: Intrinsics, camera_in_base: &Isometry3<f64>) -> Result<Camera, String> {
    let mount = Mount::new(*camera_in_base).map_err(|e| e.to_string())?;
    Ok(Camera {
        intrinsics: i,
        mount,
    })
}

/// Run lengths of a mask (alternating 0 and 1 runs in row-major order, from a 0 run).
pub fn mask_rle(mask: &Mask) -> Vec<u32> {
    // a run is at most width × height pixels, and a camera image has fewer than 2^32
    mask.run_lengths()
        .into_iter()
        .map(|r| u32::try_from(r).unwrap_or(u32::MAX))
        .collect()
}

/// A mask from run lengths; errors when they do not cover `width × height` exactly.
pub fn mask_from_rle(counts: &[u32], width: u32, height: u32) -> Result<Mask, String> {
    let runs: Vec<u64> = counts.iter().map(|c| u64::from(*c)).collect();
    Mask::from_run_lengths(width, height, &runs)
}

/// How long dynamic transforms are kept (for images stamped in the past: an image a second
/// old still finds the head pose it was taken with).
pub const TF_HISTORY_SECS: f64 = 10.0;

/// Why a transform at a given time cannot be had (yet).
#[derive(Debug, Clone, PartialEq)]
pub enum TfAtError {
    /// The frames are not connected, or the time is before what the buffer holds.
    Unavailable(String),
    /// A dynamic transform on the way has no sample at or after the time yet: its newest
    /// sample is `newest` (a later one may still arrive).
    Pending {
        /// The child frame of that transform.
        frame: String,
        /// Its newest sample's stamp.
        newest: Time,
    },
}

#[derive(Debug, Clone)]
enum Samples {
    /// `/tf_static`: one transform for all time.
    Static(Isometry3<f64>, Time),
    /// `/tf`: samples in stamp order, the last [`TF_HISTORY_SECS`] of them.
    Dynamic(std::collections::VecDeque<(Time, Isometry3<f64>)>),
}

impl Samples {
    fn newest(&self) -> (Time, Isometry3<f64>) {
        match self {
            Samples::Static(iso, t) => (*t, *iso),
            Samples::Dynamic(q) => q
                .back()
                .map_or((Time::default(), Isometry3::identity()), |(t, i)| (*t, *i)),
        }
    }

    /// The transform at `at`: a static one as it is, a dynamic one interpolated between the
    /// samples around `at` (linear in translation, spherical in rotation, as tf2 does).
    fn at(&self, child: &str, at: Time) -> Result<Isometry3<f64>, TfAtError> {
        let q = match self {
            Samples::Static(iso, _) => return Ok(*iso),
            Samples::Dynamic(q) => q,
        };
        let (Some(first), Some(last)) = (q.front(), q.back()) else {
            return Err(TfAtError::Unavailable(format!(
                "no transform of `{child}` yet"
            )));
        };
        if at > last.0 {
            return Err(TfAtError::Pending {
                frame: child.to_string(),
                newest: last.0,
            });
        }
        if at < first.0 {
            return Err(TfAtError::Unavailable(format!(
                "the time {:.3} is before the oldest transform of `{child}` kept ({:.3}, {TF_HISTORY_SECS} s of history)",
                at.as_secs_f64(),
                first.0.as_secs_f64()
            )));
        }
        // the first sample at or after `at`, and the one before it
        let i = q.partition_point(|(t, _)| *t < at);
        let (t1, iso1) = q[i];
        if t1 == at || i == 0 {
            return Ok(iso1);
        }
        let (t0, iso0) = q[i - 1];
        let span = (t1.as_nanos() - t0.as_nanos()) as f64;
        let frac = (at.as_nanos() - t0.as_nanos()) as f64 / span;
        Ok(iso0.lerp_slerp(&iso1, frac))
    }
}

/// Transforms by child frame, static (`/tf_static`) and dynamic (`/tf`, with
/// [`TF_HISTORY_SECS`] of history), composed on lookup — the latest ([`TfBuffer::lookup`]) or at
/// an image's stamp ([`TfBuffer::lookup_at`]: a camera on a moving head or an arm).
#[derive(Debug, Default, Clone)]
pub struct TfBuffer {
    /// child → (parent, samples)
    edges: BTreeMap<String, (String, Samples)>,
}

impl TfBuffer {
    /// Adds transforms (from `/tf` or, with `is_static`, `/tf_static`).
    pub fn add(&mut self, transforms: &[TransformStamped], is_static: bool) {
        for t in transforms {
            let child = t.child_frame_id.trim_start_matches('/').to_string();
            let parent = t.header.frame_id.trim_start_matches('/').to_string();
            if child.is_empty() || parent.is_empty() || child == parent {
                continue;
            }
            let iso = isometry(&t.transform);
            let stamp = t.header.stamp;
            let entry = self
                .edges
                .entry(child)
                .or_insert_with(|| (parent.clone(), Samples::Dynamic(Default::default())));
            // a frame re-parented, or moved between /tf and /tf_static, starts over
            let kind_changed = matches!(entry.1, Samples::Static(..)) != is_static;
            if entry.0 != parent || kind_changed {
                *entry = (parent, Samples::Dynamic(Default::default()));
            }
            match (&mut entry.1, is_static) {
                (samples, true) => *samples = Samples::Static(iso, stamp),
                (Samples::Dynamic(q), false) => {
                    // in stamp order (DDS may deliver out of order); a repeated stamp replaces
                    let i = q.partition_point(|(s, _)| *s < stamp);
                    if q.get(i).is_some_and(|(s, _)| *s == stamp) {
                        q[i].1 = iso;
                    } else {
                        q.insert(i, (stamp, iso));
                    }
                    let newest = q.back().map_or(stamp, |(s, _)| *s).as_secs_f64();
                    while q
                        .front()
                        .is_some_and(|(s, _)| newest - s.as_secs_f64() > TF_HISTORY_SECS)
                    {
                        q.pop_front();
                    }
                }
                (samples, false) => *samples = Samples::Dynamic([(stamp, iso)].into()),
            }
        }
    }

    /// The frames from `frame` up to its root (`frame` first).
    fn chain(&self, frame: &str) -> Vec<String> {
        let mut chain = vec![frame.to_string()];
        let mut cur = frame;
        while let Some((parent, _)) = self.edges.get(cur) {
            if chain.iter().any(|c| c == parent) || chain.len() > 64 {
                break;
            }
            chain.push(parent.clone());
            cur = parent;
        }
        chain
    }

    /// `frame` in its root frame, each transform on the way taken by `sample`.
    fn to_root<E>(
        &self,
        chain: &[String],
        mut sample: impl FnMut(&str, &Samples) -> Result<Isometry3<f64>, E>,
    ) -> Result<Isometry3<f64>, E> {
        let mut iso = Isometry3::identity();
        for child in &chain[..chain.len() - 1] {
            if let Some((_, s)) = self.edges.get(child) {
                iso = sample(child, s)? * iso;
            }
        }
        Ok(iso)
    }

    /// The chains from `child` and from `parent` up to their nearest common frame (each ends
    /// with it): only the transforms below it matter, so a lookup of the camera in the base
    /// does not need `map → odom` at the image's stamp.
    fn connected(&self, parent: &str, child: &str) -> Result<(Vec<String>, Vec<String>), String> {
        let (mut cchain, mut pchain) = (self.chain(child), self.chain(parent));
        let Some(common) = cchain.iter().position(|f| pchain.contains(f)) else {
            return Err(format!(
                "no transform from `{parent}` to `{child}`: `{child}` reaches {} and `{parent}` reaches {}",
                cchain.join(" → "),
                pchain.join(" → ")
            ));
        };
        cchain.truncate(common + 1);
        let meet = &cchain[common];
        if let Some(p) = pchain.iter().position(|f| f == meet) {
            pchain.truncate(p + 1);
        }
        Ok((cchain, pchain))
    }

    /// `child` in `parent` from the newest transforms, and the oldest dynamic stamp on the way;
    /// a message naming the frames each side reaches when they are not connected.
    pub fn lookup(
        &self,
        parent: &str,
        child: &str,
    ) -> Result<(Isometry3<f64>, Option<Time>), String> {
        let (cchain, pchain) = self.connected(parent, child)?;
        let mut oldest: Option<Time> = None;
        let mut newest = |_: &str, s: &Samples| -> Result<Isometry3<f64>, String> {
            let (t, iso) = s.newest();
            if matches!(s, Samples::Dynamic(_)) {
                oldest = Some(oldest.map_or(t, |o| o.min(t)));
            }
            Ok(iso)
        };
        let c = self.to_root(&cchain, &mut newest)?;
        let p = self.to_root(&pchain, &mut newest)?;
        Ok((p.inverse() * c, oldest))
    }

    /// `child` in `parent` at time `at` (an image's stamp): every dynamic transform on the way
    /// interpolated at `at`. [`TfAtError::Pending`] while a dynamic transform has no sample at
    /// or after `at` yet — the caller decides how long to wait (`ros2.tf_timeout_secs`).
    pub fn lookup_at(
        &self,
        parent: &str,
        child: &str,
        at: Time,
    ) -> Result<Isometry3<f64>, TfAtError> {
        let (cchain, pchain) = self
            .connected(parent, child)
            .map_err(TfAtError::Unavailable)?;
        let mut sample = |frame: &str, s: &Samples| s.at(frame, at);
        let c = self.to_root(&cchain, &mut sample)?;
        let p = self.to_root(&pchain, &mut sample)?;
        Ok(p.inverse() * c)
    }

    /// The base's planar pose in `map`.
    pub fn base_pose(&self, map: &str, base: &str) -> Result<(Pose2, Option<Time>), String> {
        let (iso, stamp) = self.lookup(map, base)?;
        let (_, _, yaw) = iso.rotation.euler_angles();
        Ok((Pose2::new(iso.translation.x, iso.translation.y, yaw), stamp))
    }

    /// Whether any transform was received.
    pub fn is_empty(&self) -> bool {
        self.edges.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::Header;

    #[test]
    fn colour_encodings_agree() {
        let rgb: Vec<u8> = (0..4 * 3 * 2).map(|i| i as u8).collect();
        let base = rgb_image(&rgb, 4, 2, Time::default(), "cam");
        assert_eq!(color_to_rgb(&base).expect("rgb8"), rgb);
        let mut bgra = base.clone();
        bgra.encoding = "bgra8".into();
        bgra.step = 4 * 4 + 3; // padded rows
        bgra.data = vec![0; (bgra.step * 2) as usize];
        for y in 0..2 {
            for x in 0..4 {
                let s = (y * 4 + x) * 3;
                let d = y * bgra.step as usize + x * 4;
                bgra.data[d] = rgb[s + 2];
                bgra.data[d + 1] = rgb[s + 1];
                bgra.data[d + 2] = rgb[s];
                bgra.data[d + 3] = 255;
            }
        }
        assert_eq!(color_to_rgb(&bgra).expect("bgra8"), rgb);
        // every encoding, tight and with padded rows
        for (enc, c, order) in [
            ("rgb8", 3, [0, 1, 2]),
            ("bgr8", 3, [2, 1, 0]),
            ("rgba8", 4, [0, 1, 2]),
            ("bgra8", 4, [2, 1, 0]),
        ] {
            for pad in [0usize, 5] {
                let step = 4 * c + pad;
                let mut data = vec![7u8; step * 2];
                for y in 0..2 {
                    for x in 0..4 {
                        let (s, d) = ((y * 4 + x) * 3, y * step + x * c);
                        for k in 0..3 {
                            data[d + order[k]] = rgb[s + k];
                        }
                        if c == 4 {
                            data[d + 3] = 255;
                        }
                    }
                }
                let img = Image {
                    encoding: enc.into(),
                    step: step as u32,
                    data,
                    ..base.clone()
                };
                assert_eq!(color_to_rgb(&img).expect(enc), rgb, "{enc}, padding {pad}");
                let short = Image {
                    data: img.data[..img.data.len() - 1].to_vec(),
                    ..img.clone()
                };
                let e = color_to_rgb(&short).expect_err("short");
                assert!(e.contains("do not hold"), "{e}");
            }
        }
        let mut bad = base;
        bad.encoding = "yuv422".into();
        let e = color_to_rgb(&bad).expect_err("yuv");
        assert!(e.contains("yuv422") && e.contains("rgb8"), "{e}");
    }

    #[test]
    fn depth_encodings_agree() {
        let m = [0.5f32, f32::NAN, 2.25, 1.0];
        let img = depth_image(&m, 2, 2, Time::default(), "cam");
        let back = depth_to_m(&img).expect("32FC1");
        assert!(back[1].is_nan() && back[0] == 0.5 && back[2] == 2.25);
        let mut mm = img.clone();
        mm.encoding = "16UC1".into();
        mm.step = 4;
        mm.data = [500u16, 0, 2250, 1000]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let back = depth_to_m(&mm).expect("16UC1");
        assert!(back[1].is_nan() && (back[2] - 2.25).abs() < 1e-6);
        assert!((back[0] - 0.5).abs() < 1e-6 && (back[3] - 1.0).abs() < 1e-6);
        // big-endian, padded rows
        let mut be = mm.clone();
        be.is_bigendian = 1;
        be.step = 6;
        be.data = [[500u16, 0], [2250, 1000]]
            .iter()
            .flat_map(|row| {
                row.iter()
                    .flat_map(|v| v.to_be_bytes())
                    .chain([9, 9])
                    .collect::<Vec<u8>>()
            })
            .collect();
        let back = depth_to_m(&be).expect("16UC1 big-endian");
        assert!((back[0] - 0.5).abs() < 1e-6 && back[1].is_nan(), "{back:?}");
        assert!((back[2] - 2.25).abs() < 1e-6 && (back[3] - 1.0).abs() < 1e-6);
        let mut f = img.clone();
        f.is_bigendian = 1;
        f.data = [0.5f32, -1.0, f32::INFINITY, 1.0]
            .iter()
            .flat_map(|v| v.to_be_bytes())
            .collect();
        let back = depth_to_m(&f).expect("32FC1 big-endian");
        assert!(back[0] == 0.5 && back[1].is_nan() && back[2].is_nan() && back[3] == 1.0);
        let short = Image {
            data: f.data[..15].to_vec(),
            ..f
        };
        assert!(
            depth_to_m(&short)
                .expect_err("short")
                .contains("do not hold")
        );
        mm.encoding = "8UC1".into();
        assert!(depth_to_m(&mm).expect_err("8UC1").contains("16UC1"));
    }

    #[test]
    fn mask_runs_round_trip() {
        let mut m = Mask::new(5, 3);
        for (x, y) in [(0, 0), (1, 0), (4, 1), (0, 2), (2, 2)] {
            m.set(x, y, true);
        }
        let rle = mask_rle(&m);
        assert_eq!(rle.iter().sum::<u32>(), 15);
        assert_eq!(mask_from_rle(&rle, 5, 3).expect("rle"), m);
        assert!(mask_from_rle(&rle, 4, 3).is_err());
    }

    fn tf(parent: &str, child: &str, x: f64, yaw: f64, sec: i32) -> TransformStamped {
        TransformStamped {
            header: Header {
                stamp: Time { sec, nanosec: 0 },
                frame_id: parent.into(),
            },
            child_frame_id: child.into(),
            transform: Transform {
                translation: crate::msg::Point { x, y: 0.0, z: 0.0 },
                rotation: crate::msg::Quaternion::from_yaw(yaw),
            },
        }
    }

    #[test]
    fn tf_composes_map_odom_base() {
        let mut b = TfBuffer::default();
        assert!(b.base_pose("map", "base_link").is_err());
        b.add(
            &[tf("map", "odom", 1.0, std::f64::consts::FRAC_PI_2, 5)],
            false,
        );
        b.add(&[tf("odom", "base_link", 2.0, 0.0, 7)], false);
        let (p, stamp) = b.base_pose("map", "base_link").expect("chain");
        assert!(
            (p.x_m - 1.0).abs() < 1e-12 && (p.y_m - 2.0).abs() < 1e-12,
            "{p:?}"
        );
        assert!((p.yaw_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!(stamp, Some(Time { sec: 5, nanosec: 0 }));
        let e = b.lookup("map", "camera").expect_err("no camera");
        assert!(e.contains("camera"), "{e}");
    }

    fn at(sec: f64) -> Time {
        Time::from_secs_f64(sec)
    }

    fn head(stamp: f64, pan: f64) -> TransformStamped {
        TransformStamped {
            header: Header {
                stamp: at(stamp),
                frame_id: "base_link".into(),
            },
            child_frame_id: "head".into(),
            transform: Transform {
                translation: crate::msg::Point {
                    x: 0.1 + stamp,
                    y: 0.0,
                    z: 1.0,
                },
                rotation: crate::msg::Quaternion::from_yaw(pan),
            },
        }
    }

    /// A moving head (dynamic `base_link → head`) carrying a camera (static `head → cam`):
    /// looked up at a stamp between two samples, the head's transform is interpolated; at a
    /// sample it is that sample; after the newest it is pending; before the history it is an
    /// error naming the frame.
    #[test]
    fn tf_at_a_stamp_interpolates_a_moving_head() {
        let mut b = TfBuffer::default();
        // out of order, as DDS may deliver them
        b.add(&[head(10.2, 0.4), head(10.0, 0.0)], false);
        b.add(&[head(10.1, 0.2)], false);
        let cam = TransformStamped {
            header: Header {
                stamp: at(0.0),
                frame_id: "head".into(),
            },
            child_frame_id: "cam".into(),
            transform: Transform {
                translation: crate::msg::Point {
                    x: 0.05,
                    y: 0.0,
                    z: 0.0,
                },
                rotation: crate::msg::Quaternion::from_yaw(0.0),
            },
        };
        b.add(&[cam], true);
        let iso = b.lookup_at("base_link", "cam", at(10.15)).expect("between");
        let (_, _, yaw) = iso.rotation.euler_angles();
        assert!((yaw - 0.3).abs() < 1e-9, "{yaw}");
        // head x = 0.1 + 10.15 (interpolated), then the camera 5 cm ahead along the head's yaw
        let x = 0.1 + 10.15 + 0.05 * 0.3f64.cos();
        assert!((iso.translation.x - x).abs() < 1e-6, "{iso:?}");
        assert!((iso.translation.z - 1.0).abs() < 1e-12);
        let exact = b
            .lookup_at("base_link", "cam", at(10.1))
            .expect("at a sample");
        assert!((exact.rotation.euler_angles().2 - 0.2).abs() < 1e-9);
        assert_eq!(
            b.lookup_at("base_link", "cam", at(10.3)),
            Err(TfAtError::Pending {
                frame: "head".into(),
                newest: at(10.2)
            })
        );
        match b.lookup_at("base_link", "cam", at(9.0)) {
            Err(TfAtError::Unavailable(m)) => assert!(m.contains("`head`"), "{m}"),
            other => panic!("{other:?}"),
        }
        // the newest transforms (lookup) are the last sample's
        let (latest, oldest) = b.lookup("base_link", "cam").expect("latest");
        assert!((latest.rotation.euler_angles().2 - 0.4).abs() < 1e-9);
        assert_eq!(oldest, Some(at(10.2)));
        // the history keeps TF_HISTORY_SECS
        b.add(&[head(10.2 + TF_HISTORY_SECS + 1.0, 0.0)], false);
        assert!(matches!(
            b.lookup_at("base_link", "cam", at(10.15)),
            Err(TfAtError::Unavailable(_))
        ));
    }

    /// The camera model takes any mount: an offset, rolled camera keeps its transform.
    #[test]
    fn any_mount_is_a_camera() {
        let i = Intrinsics::from_hfov(64, 48, 1.0);
        let iso = Isometry3::from_parts(
            Translation3::new(0.25, -0.1, 0.9),
            UnitQuaternion::from_euler_angles(0.3, -0.2, 0.5),
        );
        let c = camera(i, &iso).expect("camera");
        assert_eq!(c.mount.camera_in_base(), iso);
        let broken = Isometry3::from_parts(Translation3::new(f64::NAN, 0.0, 0.0), iso.rotation);
        assert!(camera(i, &broken).expect_err("nan").contains("not finite"));
    }
}
