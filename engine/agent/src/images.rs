//! Images are encoded once: the bytes written to the trace are the bytes attached to requests,
//! shared through an `Arc` (`ImagePart.data`), so a history image costs nothing to re-send and
//! the request size does not grow with re-encoding.

use bumble_core::Frame;
use bumble_core::vlm::{ImageMime, ImagePart};
use image::RgbImage;
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder};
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
}
