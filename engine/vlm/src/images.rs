//! Images as the APIs want them: downscaled to the configured longest side, encoded in the
//! configured format, and labelled with the MIME type of the bytes actually sent (sniffed,
//! never assumed — the reference code labelled PNG as JPEG).

use base64::Engine as _;
use bumble_core::vlm::{ImageMime, ImagePart, VlmError};
use image::ImageFormat;
use std::io::Cursor;
use std::sync::{Arc, Mutex, Weak};

/// How images are prepared for sending.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct ImageOptions {
    /// Longest side in pixels; 0 disables downscaling.
    pub max_side_px: u32,
    /// Encoding to send; `None` keeps the image's own.
    pub format: Option<ImageMime>,
}

impl ImageOptions {
    /// Reads `vlm.image_max_side_px` / `vlm.image_format`.
    pub fn from_settings(max_side_px: u32, format: &str) -> Result<Self, VlmError> {
        let format = match format.trim().to_ascii_lowercase().as_str() {
            "png" => Some(ImageMime::Png),
            "jpeg" | "jpg" => Some(ImageMime::Jpeg),
            "keep" | "original" | "" => None,
            other => {
                return Err(VlmError::Config(format!(
                    "vlm.image_format `{other}` is not supported: expected png, jpeg or keep"
                )));
            }
        };
        Ok(Self {
            max_side_px,
            format,
        })
    }
}

/// An image ready for a request body.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct EncodedImage {
    /// MIME type of the encoded bytes.
    pub mime: ImageMime,
    /// Base64 (standard alphabet, padded) of the bytes.
    pub base64: String,
    /// Width after downscaling.
    pub width_px: u32,
    /// Height after downscaling.
    pub height_px: u32,
}

fn image_error(part: &ImagePart, what: impl std::fmt::Display) -> VlmError {
    let name = part
        .trace_path
        .as_deref()
        .unwrap_or("an image of the request");
    VlmError::Config(format!("cannot prepare {name} for the VLM: {what}"))
}

/// Downscales and re-encodes an image as configured.
pub(crate) fn prepare(part: &ImagePart, opts: ImageOptions) -> Result<EncodedImage, VlmError> {
    let bytes = part.data.as_slice();
    let actual = ImageMime::sniff(bytes)
        .ok_or_else(|| image_error(part, "the bytes are neither PNG nor JPEG"))?;
    let (mut w, mut h) = (part.width_px, part.height_px);
    if w == 0 || h == 0 {
        let dims = image::ImageReader::with_format(Cursor::new(bytes), to_format(actual))
            .into_dimensions()
            .map_err(|e| image_error(part, e))?;
        (w, h) = dims;
    }
    let too_big = opts.max_side_px > 0 && w.max(h) > opts.max_side_px;
    let target = opts.format.unwrap_or(actual);
    if !too_big && target == actual {
        return Ok(EncodedImage {
            mime: actual,
            base64: base64::engine::general_purpose::STANDARD.encode(bytes),
            width_px: w,
            height_px: h,
        });
    }

    let mut img = image::load_from_memory_with_format(bytes, to_format(actual))
        .map_err(|e| image_error(part, e))?;
    if too_big {
        img = img.resize(
            opts.max_side_px,
            opts.max_side_px,
            image::imageops::FilterType::Triangle,
        );
    }
    let mut out = Vec::new();
    match target {
        ImageMime::Png => img
            .write_to(&mut Cursor::new(&mut out), ImageFormat::Png)
            .map_err(|e| image_error(part, e))?,
        // JPEG has no alpha channel: flatten to RGB first. jpeg-encoder (SIMD) is 3-4x faster
        // than the image crate's encoder.
        ImageMime::Jpeg => {
            let rgb = img.to_rgb8();
            let side = |v: u32| {
                u16::try_from(v).map_err(|_| image_error(part, "wider or taller than 65535 px"))
            };
            jpeg_encoder::Encoder::new(&mut out, 90)
                .encode(
                    rgb.as_raw(),
                    side(rgb.width())?,
                    side(rgb.height())?,
                    jpeg_encoder::ColorType::Rgb,
                )
                .map_err(|e| image_error(part, e))?;
        }
    }
    let mime = ImageMime::sniff(&out).ok_or_else(|| image_error(part, "re-encoding failed"))?;
    Ok(EncodedImage {
        mime,
        base64: base64::engine::general_purpose::STANDARD.encode(&out),
        width_px: img.width(),
        height_px: img.height(),
    })
}

/// Images already prepared, by the address of their shared bytes (`ImagePart.data`): an image
/// sent again — a history image on every later step, a re-ask, a retry — is not decoded,
/// resized, re-encoded or base64-encoded again. An entry lives as long as the image's bytes do
/// (a weak reference), so the cache holds no more than the images the loop still keeps.
#[derive(Debug, Default)]
pub(crate) struct PreparedCache {
    entries: Mutex<Vec<CacheEntry>>,
}

/// The bytes an image was prepared from (weakly) and what they became.
type CacheEntry = (Weak<Vec<u8>>, Arc<EncodedImage>);

impl PreparedCache {
    /// [`prepare`], once per image.
    pub fn prepare(
        &self,
        part: &ImagePart,
        opts: ImageOptions,
    ) -> Result<Arc<EncodedImage>, VlmError> {
        let key = Arc::as_ptr(&part.data);
        {
            let mut entries = self.entries.lock().unwrap_or_else(|e| e.into_inner());
            entries.retain(|(bytes, _)| bytes.strong_count() > 0);
            // A live weak reference with the same address is the same allocation.
            if let Some((_, e)) = entries.iter().find(|(bytes, _)| bytes.as_ptr() == key) {
                return Ok(e.clone());
            }
        }
        let encoded = Arc::new(prepare(part, opts)?);
        self.entries
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push((Arc::downgrade(&part.data), encoded.clone()));
        Ok(encoded)
    }
}

fn to_format(mime: ImageMime) -> ImageFormat {
    match mime {
        ImageMime::Png => ImageFormat::Png,
        ImageMime::Jpeg => ImageFormat::Jpeg,
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use std::sync::Arc;

    /// A small test image encoded as `mime`.
    pub(crate) fn image_part(mime: ImageMime, w: u32, h: u32) -> ImagePart {
        let img =
            image::RgbImage::from_fn(w, h, |x, y| image::Rgb([(x * 7) as u8, (y * 5) as u8, 90]));
        let mut out = Vec::new();
        let format = to_format(mime);
        image::DynamicImage::ImageRgb8(img)
            .write_to(&mut Cursor::new(&mut out), format)
            .expect("encode");
        ImagePart {
            mime,
            data: Arc::new(out),
            width_px: w,
            height_px: h,
            trace_path: None,
        }
    }

    fn decode(e: &EncodedImage) -> image::DynamicImage {
        let bytes = base64::engine::general_purpose::STANDARD
            .decode(&e.base64)
            .expect("b64");
        image::load_from_memory(&bytes).expect("decode")
    }

    #[test]
    fn small_png_passes_through_labelled_png() {
        let part = image_part(ImageMime::Png, 20, 10);
        let e = prepare(
            &part,
            ImageOptions {
                max_side_px: 64,
                format: Some(ImageMime::Png),
            },
        )
        .expect("prepare");
        assert_eq!(e.mime, ImageMime::Png);
        assert_eq!((e.width_px, e.height_px), (20, 10));
        assert_eq!(
            base64::engine::general_purpose::STANDARD
                .decode(&e.base64)
                .expect("b64"),
            *part.data
        );
    }

    #[test]
    fn mislabelled_part_is_sent_with_the_sniffed_mime() {
        let mut part = image_part(ImageMime::Png, 8, 8);
        part.mime = ImageMime::Jpeg; // lies, as the reference code did
        let e = prepare(
            &part,
            ImageOptions {
                max_side_px: 0,
                format: None,
            },
        )
        .expect("prepare");
        assert_eq!(e.mime, ImageMime::Png);
    }

    #[test]
    fn large_image_is_downscaled_keeping_aspect_and_format() {
        let part = image_part(ImageMime::Jpeg, 200, 100);
        let e = prepare(
            &part,
            ImageOptions {
                max_side_px: 50,
                format: None,
            },
        )
        .expect("prepare");
        assert_eq!(e.mime, ImageMime::Jpeg);
        assert_eq!((e.width_px, e.height_px), (50, 25));
        let img = decode(&e);
        assert_eq!((img.width(), img.height()), (50, 25));
    }

    #[test]
    fn reencodes_to_the_configured_format() {
        let part = image_part(ImageMime::Png, 16, 16);
        let e = prepare(
            &part,
            ImageOptions::from_settings(1024, "jpeg").expect("opts"),
        )
        .expect("prepare");
        assert_eq!(e.mime, ImageMime::Jpeg);
        assert_eq!(decode(&e).width(), 16);
        assert!(ImageOptions::from_settings(1024, "webp").is_err());
    }

    #[test]
    fn an_image_sent_again_is_prepared_once_while_its_bytes_live() {
        let cache = PreparedCache::default();
        let opts = ImageOptions::from_settings(50, "jpeg").expect("opts");
        let part = image_part(ImageMime::Png, 200, 100);
        let first = cache.prepare(&part, opts).expect("prepare");
        assert_eq!(*first, prepare(&part, opts).expect("prepare"));
        let again = cache.prepare(&part.clone(), opts).expect("prepare");
        assert!(Arc::ptr_eq(&first, &again), "the clone shares the bytes");
        // Same pixels, other bytes: prepared on its own.
        let other = image_part(ImageMime::Png, 200, 100);
        assert!(!Arc::ptr_eq(
            &first,
            &cache.prepare(&other, opts).expect("prepare")
        ));
        drop((part, other));
        let fresh = image_part(ImageMime::Png, 20, 10);
        let e = cache.prepare(&fresh, opts).expect("prepare");
        assert_eq!((e.width_px, e.height_px), (20, 10));
        assert_eq!(
            cache.entries.lock().expect("lock").len(),
            1,
            "dead images left"
        );
    }

    #[test]
    fn garbage_bytes_are_a_clear_error() {
        let part = ImagePart {
            mime: ImageMime::Png,
            data: Arc::new(b"GIF89a....".to_vec()),
            width_px: 1,
            height_px: 1,
            trace_path: Some("images/step3.png".into()),
        };
        let err = prepare(
            &part,
            ImageOptions {
                max_side_px: 0,
                format: None,
            },
        )
        .expect_err("gif")
        .to_string();
        assert!(
            err.contains("images/step3.png") && err.contains("neither PNG nor JPEG"),
            "{err}"
        );
    }
}
