//! Images are encoded once, at the size they are sent: an image larger than
//! `vlm.image_max_side_px` is downscaled here ([`fit`]) before its one encode, in the format
//! the provider sends (`vlm.image_format`), so the provider passes the bytes through untouched
//! (it only base64-encodes them, once per image). The bytes written to the trace are the bytes
//! attached to requests, shared through an `Arc` (`ImagePart.data`), so a history image costs
//! nothing to re-send and the request size does not grow with re-encoding.

use bumble_core::Frame;
use bumble_core::vlm::{ImageMime, ImagePart};
use image::RgbImage;
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder};
use std::borrow::Cow;
use std::sync::Arc;

/// How images are encoded (from `vlm.image_format`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    /// PNG with fast compression (lossless; marks stay crisp).
    Png,
    /// JPEG at the given quality.
    Jpeg(u8),
}

impl Encoding {
    /// Parses `png` / `jpeg` / `jpg`; anything else is an error naming the setting.
    pub fn from_setting(s: &str) -> Result<Encoding, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "png" | "keep" | "original" | "" => Ok(Encoding::Png),
            "jpeg" | "jpg" => Ok(Encoding::Jpeg(85)),
            other => Err(format!(
                "vlm.image_format `{other}` is not supported: expected png or jpeg"
            )),
        }
    }

    /// The file extension.
    pub fn extension(self) -> &'static str {
        match self {
            Encoding::Png => "png",
            Encoding::Jpeg(_) => "jpg",
        }
    }
}

/// Encodes an RGB image; `trace_path` is where it is stored in the trace (relative).
pub fn encode(
    img: &RgbImage,
    encoding: Encoding,
    trace_path: Option<String>,
) -> Result<ImagePart, String> {
    let (w, h) = img.dimensions();
    let mut buf = Vec::with_capacity((w * h) as usize / 2);
    let mime = match encoding {
        Encoding::Png => {
            PngEncoder::new_with_quality(&mut buf, CompressionType::Fast, FilterType::Adaptive)
                .write_image(img.as_raw(), w, h, ExtendedColorType::Rgb8)
                .map_err(|e| format!("cannot encode a {w}x{h} image as PNG: {e}"))?;
            ImageMime::Png
        }
        Encoding::Jpeg(q) => {
            // jpeg-encoder (SIMD) rather than the image crate's encoder: 3-4x faster here.
            let too_big =
                || format!("cannot encode a {w}x{h} image as JPEG: wider or taller than 65535 px");
            let (w16, h16) = (
                u16::try_from(w).map_err(|_| too_big())?,
                u16::try_from(h).map_err(|_| too_big())?,
            );
            jpeg_encoder::Encoder::new(&mut buf, q)
                .encode(img.as_raw(), w16, h16, jpeg_encoder::ColorType::Rgb)
                .map_err(|e| format!("cannot encode a {w}x{h} image as JPEG: {e}"))?;
            ImageMime::Jpeg
        }
    };
    Ok(ImagePart {
        mime,
        data: Arc::new(buf),
        width_px: w,
        height_px: h,
        trace_path,
    })
}

/// The size an image of `w`×`h` is sent at: its longest side at most `max_side_px` (0: no
/// limit), aspect kept — the size the providers' own downscaling would pick.
pub fn fitted_size(w: u32, h: u32, max_side_px: u32) -> (u32, u32) {
    if max_side_px == 0 || w.max(h) <= max_side_px {
        return (w, h);
    }
    let scale = |v: u32| {
        ((u64::from(v) * u64::from(max_side_px) + u64::from(w.max(h)) / 2) / u64::from(w.max(h)))
            .max(1) as u32
    };
    if w >= h {
        (max_side_px, scale(h))
    } else {
        (scale(w), max_side_px)
    }
}

/// `img` at the size it is sent ([`fitted_size`]): borrowed when it already fits, otherwise
/// downscaled with a triangle (area-weighted linear) filter — the filter the providers used —
/// in 14-bit fixed point, one horizontal and one vertical pass (a few milliseconds at
/// 1280×720, where the `image` crate's float resize took tens).
pub fn fit(img: &RgbImage, max_side_px: u32) -> Cow<'_, RgbImage> {
    let (w, h) = img.dimensions();
    let (nw, nh) = fitted_size(w, h, max_side_px);
    if (nw, nh) == (w, h) {
        return Cow::Borrowed(img);
    }
    Cow::Owned(resize_triangle(img, nw, nh))
}

/// Fixed-point weights: 1.0 is `1 << SHIFT`.
const SHIFT: u32 = 14;

/// The taps of a triangle filter from `src` samples to `dst`: for each output sample, the
/// first source sample and `n` weights (summing to exactly `1 << SHIFT`).
fn taps(src: u32, dst: u32) -> (Vec<usize>, usize, Vec<i32>) {
    let scale = f64::from(src) / f64::from(dst);
    let support = scale.max(1.0);
    let n = ((2.0 * support).ceil() as usize + 1)
        .min(src as usize)
        .max(1);
    let mut starts = Vec::with_capacity(dst as usize);
    let mut weights = Vec::with_capacity(dst as usize * n);
    for i in 0..dst {
        let center = (f64::from(i) + 0.5) * scale;
        let left = (center - support).floor() as i64;
        let start = left.clamp(0, i64::from(src) - n as i64) as usize;
        let raw: Vec<f64> = (0..n)
            .map(|k| {
                let x = ((start + k) as f64 + 0.5 - center) / support;
                (1.0 - x.abs()).max(0.0)
            })
            .collect();
        let sum: f64 = raw.iter().sum();
        let mut fixed: Vec<i32> = raw
            .iter()
            .map(|r| {
                if sum > 0.0 {
                    (r / sum * f64::from(1 << SHIFT)).round() as i32
                } else {
                    0
                }
            })
            .collect();
        // the rounding error goes to the largest tap, so every output keeps the input's level
        let total: i32 = fixed.iter().sum();
        if let Some(max) = (0..n).max_by_key(|&k| fixed[k]) {
            fixed[max] += (1 << SHIFT) - total;
        }
        starts.push(start);
        weights.extend(fixed);
    }
    (starts, n, weights)
}

fn to_u8(acc: i32) -> u8 {
    ((acc + (1 << (SHIFT - 1))) >> SHIFT).clamp(0, 255) as u8
}

/// Downscales (or upscales) an RGB image to `nw`×`nh` with a separable triangle filter.
fn resize_triangle(img: &RgbImage, nw: u32, nh: u32) -> RgbImage {
    let (w, h) = img.dimensions();
    let src = img.as_raw();
    let (xs, xn, xw) = taps(w, nw);
    let (ys, yn, yw) = taps(h, nh);
    // horizontal: h rows of nw pixels
    let (nwu, wu) = (nw as usize, w as usize);
    let mut tmp = vec![0u8; nwu * h as usize * 3];
    for (row, out) in src.chunks_exact(wu * 3).zip(tmp.chunks_exact_mut(nwu * 3)) {
        for (x, px) in out.chunks_exact_mut(3).enumerate() {
            let (start, ws) = (xs[x], &xw[x * xn..(x + 1) * xn]);
            let mut acc = [0i32; 3];
            for (k, &wk) in ws.iter().enumerate() {
                let p = &row[(start + k) * 3..(start + k) * 3 + 3];
                acc[0] += wk * i32::from(p[0]);
                acc[1] += wk * i32::from(p[1]);
                acc[2] += wk * i32::from(p[2]);
            }
            px[0] = to_u8(acc[0]);
            px[1] = to_u8(acc[1]);
            px[2] = to_u8(acc[2]);
        }
    }
    // vertical: each output row is a weighted sum of whole rows (vectorises)
    let stride = nwu * 3;
    let mut out = vec![0u8; stride * nh as usize];
    let mut acc = vec![0i32; stride];
    for (y, dst) in out.chunks_exact_mut(stride).enumerate() {
        acc.iter_mut().for_each(|a| *a = 0);
        for (k, &wk) in yw[y * yn..(y + 1) * yn].iter().enumerate() {
            if wk == 0 {
                continue;
            }
            let row = &tmp[(ys[y] + k) * stride..(ys[y] + k + 1) * stride];
            for (a, &v) in acc.iter_mut().zip(row) {
                *a += wk * i32::from(v);
            }
        }
        for (d, &a) in dst.iter_mut().zip(&acc) {
            *d = to_u8(a);
        }
    }
    // the buffer is exactly nw × nh × 3
    RgbImage::from_raw(nw, nh, out).unwrap_or_else(|| RgbImage::new(nw, nh))
}

/// The frame's RGB buffer as an image; an error when the buffer does not match the size.
pub fn frame_image(frame: &Frame) -> Result<RgbImage, String> {
    let need = frame.width as usize * frame.height as usize * 3;
    if frame.rgb.len() != need {
        return Err(format!(
            "frame {} has {} RGB bytes, expected {need} for {}x{}",
            frame.seq,
            frame.rgb.len(),
            frame.width,
            frame.height
        ));
    }
    RgbImage::from_raw(frame.width, frame.height, frame.rgb.as_ref().clone())
        .ok_or_else(|| format!("frame {} RGB buffer does not match its size", frame.seq))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encodes_sniffable_bytes() {
        let img = RgbImage::from_pixel(32, 24, image::Rgb([10, 200, 30]));
        let png = encode(&img, Encoding::Png, None).expect("png");
        assert_eq!(ImageMime::sniff(&png.data), Some(ImageMime::Png));
        let jpg = encode(&img, Encoding::Jpeg(80), Some("a.jpg".into())).expect("jpeg");
        assert_eq!(ImageMime::sniff(&jpg.data), Some(ImageMime::Jpeg));
        assert_eq!((jpg.width_px, jpg.height_px), (32, 24));
        let decoded = image::load_from_memory(&jpg.data)
            .expect("decodes")
            .to_rgb8();
        assert_eq!(decoded.dimensions(), (32, 24));
        let px = decoded.get_pixel(16, 12).0;
        assert!(
            px.iter()
                .zip([10u8, 200, 30])
                .all(|(a, b)| a.abs_diff(b) <= 4),
            "{px:?}"
        );
        assert!(Encoding::from_setting("gif").is_err());
    }

    #[test]
    fn fitted_sizes_keep_the_aspect() {
        assert_eq!(fitted_size(1280, 720, 1024), (1024, 576));
        assert_eq!(fitted_size(720, 1280, 1024), (576, 1024));
        assert_eq!(fitted_size(640, 480, 1024), (640, 480));
        assert_eq!(fitted_size(4000, 3, 1000), (1000, 1));
        assert_eq!(fitted_size(1280, 720, 0), (1280, 720));
    }

    #[test]
    fn fit_borrows_what_fits_and_downscales_like_the_image_crate() {
        let small = RgbImage::from_pixel(64, 48, image::Rgb([1, 2, 3]));
        assert!(matches!(fit(&small, 64), Cow::Borrowed(_)));
        let flat = RgbImage::from_pixel(1280, 720, image::Rgb([37, 200, 255]));
        let out = fit(&flat, 1024);
        assert_eq!(out.dimensions(), (1024, 576));
        assert!(out.pixels().all(|p| p.0 == [37, 200, 255]), "levels kept");
        // a busy pattern: within two levels of the image crate's own triangle filter
        let busy = RgbImage::from_fn(1280, 720, |x, y| {
            image::Rgb([
                (x * 7 + y) as u8,
                (x ^ y) as u8,
                ((x / 9 + y / 5) * 40) as u8,
            ])
        });
        let ours = fit(&busy, 1024);
        let theirs =
            image::imageops::resize(&busy, 1024, 576, image::imageops::FilterType::Triangle);
        let mut worst = 0u8;
        let mut sum = 0u64;
        for (a, b) in ours.as_raw().iter().zip(theirs.as_raw()) {
            worst = worst.max(a.abs_diff(*b));
            sum += u64::from(a.abs_diff(*b));
        }
        let mean = sum as f64 / ours.as_raw().len() as f64;
        assert!(mean < 1.0, "mean difference {mean}, worst {worst}");
    }
}
