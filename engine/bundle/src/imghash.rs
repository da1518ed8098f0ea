//! A perceptual hash of landmark images, so lint can tell when two goal images of one floor
//! look alike to a model (W006). The hash is a difference hash (dHash) on a 17 × 16 greyscale
//! thumbnail: bit `(r, c)` is set when pixel `c` of row `r` is brighter than pixel `c + 1`,
//! 256 bits in all. It keeps the coarse layout of light and dark (walls, doorways, furniture)
//! and drops detail, noise and small colour changes, which is what makes two tiles hard to tell
//! apart at tile size. Two images are compared by the Hamming distance of their hashes, and by
//! an 8 × 6 colour thumbnail (luminance alone cannot tell a blue sofa from a brown desk of the
//! same outline). Only the upper 11/20 of the image is hashed: the floor in front of the robot
//! is alike in every room of a building and carries no identity, while the phase of its tiling
//! (which changes with every step of the pose) would otherwise dominate the hash.

use image::imageops::FilterType;

/// `img` reduced by an area average (a box over whole source pixels) to no less than
/// `min_w` × `min_h`; an image already that small is returned as it is.
fn prereduce(img: &image::DynamicImage, min_w: u32, min_h: u32) -> image::DynamicImage {
    let (w, h) = (img.width(), img.height());
    reduce(&img.to_rgb8(), w, h, min_w, min_h).unwrap_or_else(|| img.clone())
}

/// [`prereduce`] of the top-left `w` × `h` pixels of `rgb`; None when they are already that
/// small (no reduction).
fn reduce(
    rgb: &image::RgbImage,
    w: u32,
    h: u32,
    min_w: u32,
    min_h: u32,
) -> Option<image::DynamicImage> {
    let fx = (w / min_w.max(1)).max(1);
    let fy = (h / min_h.max(1)).max(1);
    if fx == 1 && fy == 1 {
        return None;
    }
    let (ow, oh) = (w / fx, h / fy);
    let n = fx * fy;
    let out = image::RgbImage::from_fn(ow, oh, |x, y| {
        let mut sum = [0u32; 3];
        for sy in y * fy..(y + 1) * fy {
            for sx in x * fx..(x + 1) * fx {
                let p = rgb.get_pixel(sx, sy).0;
                for (s, v) in sum.iter_mut().zip(p) {
                    *s += u32::from(v);
                }
            }
        }
        image::Rgb(sum.map(|s| ((s + n / 2) / n) as u8))
    });
    Some(image::DynamicImage::ImageRgb8(out))
}

/// Bits of a hash.
pub const HASH_BITS: u32 = 256;
const W: u32 = 17;
const H: u32 = 16;
/// The part of the image that is hashed: its upper `UPPER_NUM / UPPER_DEN`.
const UPPER_NUM: u32 = 11;
const UPPER_DEN: u32 = 20;

/// The difference hash of an image and its colour thumbnail (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DHash(pub [u64; 4], pub [[u8; 3]; (CW * CH) as usize]);

/// The colour thumbnail's size.
const CW: u32 = 8;
const CH: u32 = 6;

impl DHash {
    /// Hashes a decoded image.
    pub fn of(img: &image::DynamicImage) -> Self {
        let (w, h) = (img.width(), img.height());
        let upper_h = (h * UPPER_NUM / UPPER_DEN).max(1);
        // An area average down to a few times the hash size first, then the triangle filter:
        // the same thumbnail as a triangle filter over the whole image, for a fraction of the
        // cost (a triangle filter's support grows with the reduction, which made this hash a
        // fifth of a whole `bumble run`, paid at every bundle load). An RGB image is averaged
        // in place over its upper rows, without copying them out first (the copy cost as much
        // as the rest of the hash).
        let upper = match img.as_rgb8() {
            Some(rgb) if upper_h <= h => reduce(rgb, w, upper_h, W * 4, H * 4)
                .unwrap_or_else(|| img.crop_imm(0, 0, w, upper_h)),
            _ => prereduce(&img.crop_imm(0, 0, w, upper_h), W * 4, H * 4),
        };
        Self::of_reduced(&upper)
    }

    /// The hash of the upper part of an image, reduced by [`prereduce`].
    fn of_reduced(upper: &image::DynamicImage) -> Self {
        let small = upper.resize_exact(W, H, FilterType::Triangle).to_luma8();
        let mut bits = [0u64; 4];
        let mut i = 0usize;
        for r in 0..H {
            for c in 0..W - 1 {
                let a = small.get_pixel(c, r)[0];
                let b = small.get_pixel(c + 1, r)[0];
                if a > b {
                    bits[i / 64] |= 1 << (i % 64);
                }
                i += 1;
            }
        }
        let thumb = upper.resize_exact(CW, CH, FilterType::Triangle).to_rgb8();
        let mut colour = [[0u8; 3]; (CW * CH) as usize];
        for (i, p) in thumb.pixels().enumerate() {
            colour[i] = p.0;
        }
        DHash(bits, colour)
    }

    /// The mean absolute difference of the colour thumbnails, 0–255 per channel.
    pub fn colour_distance(&self, other: &DHash) -> f64 {
        let sum: u32 = self
            .1
            .iter()
            .zip(other.1.iter())
            .flat_map(|(a, b)| {
                a.iter()
                    .zip(b.iter())
                    .map(|(x, y)| u32::from(x.abs_diff(*y)))
            })
            .sum();
        f64::from(sum) / f64::from(CW * CH * 3)
    }

    /// How many of the 256 bits differ (0 = the same picture at this scale).
    pub fn distance(&self, other: &DHash) -> u32 {
        self.0
            .iter()
            .zip(other.0.iter())
            .map(|(a, b)| (a ^ b).count_ones())
            .sum()
    }
}

/// Two images whose hashes differ in fewer bits than this may be near-duplicates (W006).
pub const NEAR_DUPLICATE_BITS: u32 = 40;
/// … when their colour thumbnails also differ by less than this (mean per channel, 0–255).
pub const NEAR_DUPLICATE_COLOUR: f64 = 3.0;

impl DHash {
    /// Whether two images are near-duplicates: the same light-and-dark layout (fewer than
    /// [`NEAR_DUPLICATE_BITS`] of 256 bits apart) and the same colours (colour thumbnails less
    /// than [`NEAR_DUPLICATE_COLOUR`] apart).
    ///
    /// The thresholds were chosen on the shipped buildings' renders (the `landmark_hashes`
    /// example prints every same-floor pair): the views a person cannot tell apart (the same
    /// desk in rooms of one size: b1 office_201 / office_202 / conference_room_2, b3
    /// corridor_s / corridor_m) were 9–29 bits and 0.1–0.9 colour apart; the closest pairs a
    /// person tells apart at a glance were either ≥ 40 bits apart (the same desk seen in a
    /// narrower room, corner walls in view) or ≥ 6 colour apart (a blue sofa where the other
    /// has a brown desk: the luminance layout alone scores those 20 bits). The area pre-reduction
    /// (added later, for speed) moved the shipped pairs by at most 9 bits and 0.2 colour and
    /// changed no verdict.
    pub fn near_duplicate(&self, other: &DHash) -> bool {
        self.distance(other) < NEAR_DUPLICATE_BITS
            && self.colour_distance(other) < NEAR_DUPLICATE_COLOUR
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::{DynamicImage, Rgb, RgbImage};

    fn scene(door_x: u32, shade: u8, door: [u8; 3]) -> DynamicImage {
        DynamicImage::ImageRgb8(RgbImage::from_fn(240, 180, |x, y| {
            if x >= door_x && x < door_x + 40 && y > 30 && y < 95 {
                Rgb(door)
            } else if y > 100 {
                Rgb([shade, shade, shade])
            } else {
                Rgb([200, 200, 190])
            }
        }))
    }

    #[test]
    fn alike_views_are_near_duplicates_and_different_ones_are_not() {
        let a = DHash::of(&scene(60, 120, [40, 30, 20]));
        // the same view with another floor (the lower part is not hashed)
        let other_floor = DHash::of(&scene(60, 20, [40, 30, 20]));
        assert_eq!(a.distance(&other_floor), 0);
        assert!(a.near_duplicate(&other_floor));
        // the door somewhere else is another view
        let moved = DHash::of(&scene(170, 120, [40, 30, 20]));
        assert!(!a.near_duplicate(&moved), "{}", a.distance(&moved));
        // the same outline in another colour is another view
        let blue = DHash::of(&scene(60, 120, [40, 60, 160]));
        assert!(a.colour_distance(&blue) >= NEAR_DUPLICATE_COLOUR);
        assert!(!a.near_duplicate(&blue));
        assert_eq!(a.distance(&a), 0);
    }

    #[test]
    fn an_rgb_image_hashes_as_its_copied_upper_part_does() {
        // the in-place average over the upper rows against the path that copies them out (the
        // one every non-RGB image takes): same bits, same colours, at sizes that reduce by
        // uneven factors and at sizes too small to reduce
        for (w, h) in [(640, 480), (333, 251), (97, 61), (60, 40), (17, 2)] {
            let img = DynamicImage::ImageRgb8(RgbImage::from_fn(w, h, |x, y| {
                Rgb([
                    ((x * 7 + y * 3) % 256) as u8,
                    ((x * y) % 251) as u8,
                    ((x / 5 + y * y) % 256) as u8,
                ])
            }));
            let upper_h = (h * UPPER_NUM / UPPER_DEN).max(1);
            let copied = prereduce(&img.crop_imm(0, 0, w, upper_h), W * 4, H * 4);
            assert_eq!(DHash::of(&img), DHash::of_reduced(&copied), "{w}×{h}");
        }
    }
}
