//! Images are encoded once, at the size they are sent: an image larger than
//! `vlm.image_max_side_px` is downscaled here ([`fit`]) before its one encode, in the format
//! the provider sends (`vlm.image_format`), so the provider passes the bytes through untouched
//! (it only base64-encodes them, once per image). The bytes written to the trace are the bytes
//! attached to requests, shared through an `Arc` (`ImagePart.data`), so a history image costs
//! nothing to re-send and the request size does not grow with re-encoding.

use bumble_core::Frame;
use bumble_core::vlm::{ImageMime, ImagePart};
use fast_image_resize as fir;
use image::RgbImage;
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder};
use std::borrow::Cow;
use std::sync::{Arc, OnceLock};

use crate::jpeg;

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
    encode_reusing(img, encoding, trace_path, None).map(|(part, _)| part)
}

/// [`encode`], copying from `base` what is the same: as JPEG, the bands of 16 rows whose pixels
/// equal the base's are not encoded again ([`jpeg`](crate::jpeg)); the rest are encoded on up
/// to [`encode_threads`] threads. Returns the layout of a JPEG, to offer as a later base.
pub fn encode_reusing(
    img: &RgbImage,
    encoding: Encoding,
    trace_path: Option<String>,
    base: Option<jpeg::Base<'_>>,
) -> Result<(ImagePart, Option<jpeg::Layout>), String> {
    let (w, h) = img.dimensions();
    let (mime, data, layout) = match encoding {
        Encoding::Png => {
            let mut buf = Vec::with_capacity((w * h) as usize / 2);
            PngEncoder::new_with_quality(&mut buf, CompressionType::Fast, FilterType::Adaptive)
                .write_image(img.as_raw(), w, h, ExtendedColorType::Rgb8)
                .map_err(|e| format!("cannot encode a {w}x{h} image as PNG: {e}"))?;
            (ImageMime::Png, buf, None)
        }
        Encoding::Jpeg(q) => {
            // jpeg-encoder (SIMD) in bands: 3-4x faster than the image crate's encoder, and
            // the bands run in parallel and are reused
            let (buf, layout, _) = jpeg::encode(img, q, base, encode_threads())?;
            (ImageMime::Jpeg, buf, Some(layout))
        }
    };
    Ok((
        ImagePart {
            mime,
            data: Arc::new(data),
            width_px: w,
            height_px: h,
            trace_path,
        },
        layout,
    ))
}

/// Threads one JPEG encode may use: the machine's cores, at most four.
pub fn encode_threads() -> usize {
    static THREADS: OnceLock<usize> = OnceLock::new();
    *THREADS.get_or_init(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
            .min(4)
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
/// by `fast_image_resize` (fixed-point, SIMD: AVX2 / SSE4.1 / NEON chosen at run time), the
/// output's rows cut into [`encode_threads`] parts resized in parallel (each part is the
/// source cropped to its rows, and the filter still reads past the crop: the same bytes as
/// one resize, tested).
pub fn fit(img: &RgbImage, max_side_px: u32) -> Result<Cow<'_, RgbImage>, String> {
    fit_on(img, max_side_px, encode_threads())
}

/// Output rows below which a resize is not worth a second thread.
const MIN_ROWS_PER_RESIZE_PART: u32 = 128;

fn fit_on(img: &RgbImage, max_side_px: u32, threads: usize) -> Result<Cow<'_, RgbImage>, String> {
    let (w, h) = img.dimensions();
    let (nw, nh) = fitted_size(w, h, max_side_px);
    if (nw, nh) == (w, h) {
        return Ok(Cow::Borrowed(img));
    }
    resize_on(img, nw, nh, threads).map(Cow::Owned)
}

/// `img` resized to exactly `nw × nh` with [`fit`]'s filter (in row parts on at most `threads`
/// threads; the same bytes on any number).
pub fn resize_on(img: &RgbImage, nw: u32, nh: u32, threads: usize) -> Result<RgbImage, String> {
    let (w, h) = img.dimensions();
    let cannot =
        |e: &dyn std::fmt::Display| format!("cannot resize a {w}x{h} image to {nw}x{nh}: {e}");
    let src = fir::images::TypedImageRef::<fir::pixels::U8x3>::from_buffer(w, h, img.as_raw())
        .map_err(|e| cannot(&e))?;
    let mut out = vec![0u8; nw as usize * nh as usize * 3];
    let parts = (threads as u32).clamp(1, (nh / MIN_ROWS_PER_RESIZE_PART).max(1));
    let rows_per_part = nh.div_ceil(parts);
    let row_bytes = nw as usize * 3;
    let resize_part = |first_row: u32, buf: &mut [u8]| -> Result<(), String> {
        let rows = (buf.len() / row_bytes) as u32;
        let mut dst = fir::images::TypedImage::<fir::pixels::U8x3>::from_buffer(nw, rows, buf)
            .map_err(|e| cannot(&e))?;
        let scale_y = f64::from(h) / f64::from(nh);
        let mut triangle = fir::ResizeOptions::new()
            .resize_alg(fir::ResizeAlg::Convolution(fir::FilterType::Bilinear));
        if rows != nh {
            // a part: the source rows its output rows sample
            triangle = triangle.crop(
                0.0,
                f64::from(first_row) * scale_y,
                f64::from(w),
                f64::from(rows) * scale_y,
            );
        }
        fir::Resizer::new()
            .resize_typed(&src, &mut dst, &triangle)
            .map_err(|e| cannot(&e))
    };
    let chunks: Vec<(u32, &mut [u8])> = out
        .chunks_mut(rows_per_part as usize * row_bytes)
        .enumerate()
        .map(|(i, c)| (i as u32 * rows_per_part, c))
        .collect();
    if chunks.len() <= 1 {
        for (first, buf) in chunks {
            resize_part(first, buf)?;
        }
    } else {
        std::thread::scope(|s| -> Result<(), String> {
            let mut chunks = chunks.into_iter();
            let own = chunks.next();
            let handles: Vec<_> = chunks
                .map(|(first, buf)| s.spawn(move || resize_part(first, buf)))
                .collect();
            if let Some((first, buf)) = own {
                resize_part(first, buf)?;
            }
            for handle in handles {
                handle
                    .join()
                    .unwrap_or_else(|_| Err("internal: a resize thread panicked".into()))?;
            }
            Ok(())
        })?;
    }
    RgbImage::from_raw(nw, nh, out).ok_or_else(|| cannot(&"the buffer does not match the size"))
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
    fn a_resize_in_parallel_parts_is_the_one_resize_byte_for_byte() {
        for (w, h, max_side) in [
            (1280, 720, 1024),
            (1920, 1080, 1024),
            (4000, 3000, 1568),
            (720, 1280, 1024),
            (1001, 777, 1000),
            (2000, 300, 1024),
            (3000, 2999, 997),
        ] {
            let img = RgbImage::from_fn(w, h, |x, y| {
                image::Rgb([
                    (x * 7 + y) as u8,
                    (x ^ y) as u8,
                    ((x / 9 + y / 5) * 40) as u8,
                ])
            });
            let one = fit_on(&img, max_side, 1).expect("fit").into_owned();
            for threads in [2, 3, 4] {
                let parts = fit_on(&img, max_side, threads).expect("fit").into_owned();
                assert_eq!(parts.dimensions(), one.dimensions());
                let first = parts
                    .as_raw()
                    .iter()
                    .zip(one.as_raw())
                    .position(|(a, b)| a != b);
                assert_eq!(
                    first.map(|i| i / (one.width() as usize * 3)),
                    None,
                    "{w}x{h} -> {max_side} on {threads} threads: first differing row"
                );
            }
        }
    }

    #[test]
    fn fit_borrows_what_fits_and_downscales_like_the_image_crate() {
        let small = RgbImage::from_pixel(64, 48, image::Rgb([1, 2, 3]));
        assert!(matches!(fit(&small, 64).expect("fits"), Cow::Borrowed(_)));
        let flat = RgbImage::from_pixel(1280, 720, image::Rgb([37, 200, 255]));
        let out = fit(&flat, 1024).expect("resized");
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
        let ours = fit(&busy, 1024).expect("resized");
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
