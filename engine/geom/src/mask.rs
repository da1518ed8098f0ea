//! A pixel [`Mask`] (a segment of an image), stored as the 64-pixel words of the rows it may
//! touch, with its bounding [`PixelBox`], set-pixel iteration and the operations perception and
//! the overlays share.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// A binary pixel mask (bitset), e.g. one segment. It stores only the range of 64-bit words
/// that may hold set pixels, so making a segment's mask costs its rows, not the whole image's
/// (a hundred segments of a 1280×720 frame are not a hundred 115 KB buffers to zero), and so
/// does walking it ([`Mask::iter`], [`Mask::bbox`]).
#[derive(Debug, Clone)]
pub struct Mask {
    width: u32,
    height: u32,
    /// Words `span.0..span.1` of the row-major bitset (bit `k` of word `i`: pixel `64 i + k`).
    bits: Vec<u64>,
    count: usize,
    /// The words stored; all others are zero (a superset of the set words; empty: `(0, 0)`).
    span: (usize, usize),
}

impl PartialEq for Mask {
    fn eq(&self, other: &Mask) -> bool {
        if (self.width, self.height, self.count) != (other.width, other.height, other.count) {
            return false;
        }
        let spans = [self.span, other.span];
        let stored = spans.iter().filter(|(lo, hi)| lo < hi);
        let lo = stored.clone().map(|s| s.0).min().unwrap_or(0);
        let hi = stored.map(|s| s.1).max().unwrap_or(0);
        (lo..hi).all(|wi| self.word(wi) == other.word(wi))
    }
}

impl Eq for Mask {}

/// The set pixels of a [`Mask`] as (x, y), row by row ([`Mask::iter`]).
#[derive(Debug, Clone)]
pub struct MaskPixels<'a> {
    /// The mask's stored words; the first is word `first` of the bitset.
    bits: &'a [u64],
    first: usize,
    width: usize,
    /// The next stored word to load, and one past the last.
    next_word: usize,
    end_word: usize,
    /// The loaded word's remaining bits and the pixel index of its bit 0.
    word: u64,
    base: usize,
    /// The row of the last pixel returned and the pixel index of that row's start.
    y: usize,
    row_start: usize,
}

impl Iterator for MaskPixels<'_> {
    type Item = (u32, u32);

    #[inline]
    fn next(&mut self) -> Option<(u32, u32)> {
        while self.word == 0 {
            if self.next_word >= self.end_word {
                return None;
            }
            self.word = self.bits[self.next_word];
            self.base = (self.first + self.next_word) * 64;
            self.next_word += 1;
        }
        let i = self.base + self.word.trailing_zeros() as usize;
        self.word &= self.word - 1;
        // rows advance as the index grows: no division per pixel
        while i >= self.row_start + self.width {
            self.row_start += self.width;
            self.y += 1;
        }
        Some(((i - self.row_start) as u32, self.y as u32))
    }
}

/// An inclusive pixel bounding box.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct PixelBox {
    /// Leftmost column.
    pub x_min: u32,
    /// Topmost row.
    pub y_min: u32,
    /// Rightmost column (inclusive).
    pub x_max: u32,
    /// Bottom row (inclusive).
    pub y_max: u32,
}

impl PixelBox {
    /// `[x_min, y_min, x_max, y_max]` as numbers: the box as the Grounded-SAM and OCR
    /// protocols write it.
    pub fn corners(&self) -> [f64; 4] {
        [
            f64::from(self.x_min),
            f64::from(self.y_min),
            f64::from(self.x_max),
            f64::from(self.y_max),
        ]
    }
}

impl Mask {
    /// An empty mask.
    pub fn new(width: u32, height: u32) -> Self {
        Mask {
            width,
            height,
            bits: Vec::new(),
            count: 0,
            span: (0, 0),
        }
    }

    /// Word `wi` of the bitset (zero when not stored).
    #[inline]
    fn word(&self, wi: usize) -> u64 {
        if wi >= self.span.0 && wi < self.span.1 {
            self.bits[wi - self.span.0]
        } else {
            0
        }
    }

    /// Widens the stored words to cover words `lo..hi` (the new ones zero). Growing towards
    /// the start takes at least as many words again as are stored, so a mask set from the
    /// bottom up is not copied once per word.
    #[inline]
    fn cover(&mut self, lo: usize, hi: usize) {
        let (a, b) = self.span;
        if a == b {
            self.bits.clear();
            self.bits.resize(hi - lo, 0);
            self.span = (lo, hi);
            return;
        }
        if lo < a {
            let new_a = lo.min(a.saturating_sub(b - a));
            self.bits.splice(0..0, std::iter::repeat_n(0, a - new_a));
            self.span.0 = new_a;
        }
        if hi > self.span.1 {
            self.bits.resize(hi - self.span.0, 0);
            self.span.1 = hi;
        }
    }

    /// Sets the pixel at row-major index `i` (inside the image).
    #[inline]
    fn set_index(&mut self, i: usize) {
        let wi = i >> 6;
        self.cover(wi, wi + 1);
        let word = &mut self.bits[wi - self.span.0];
        if (*word >> (i & 63)) & 1 == 0 {
            *word |= 1 << (i & 63);
            self.count += 1;
        }
    }

    /// A mask from row-major booleans; fails when `values.len() != width * height`.
    pub fn from_bools(width: u32, height: u32, values: &[bool]) -> Result<Self> {
        if values.len() != width as usize * height as usize {
            return Err(Error::input(format!(
                "mask has {} values, expected {width}x{height}",
                values.len()
            )));
        }
        let mut m = Mask::new(width, height);
        for (i, _) in values.iter().enumerate().filter(|(_, v)| **v) {
            m.set_index(i);
        }
        Ok(m)
    }

    /// A mask with every pixel of the inclusive box set (clipped to the image).
    pub fn from_box(width: u32, height: u32, b: PixelBox) -> Self {
        let mut m = Mask::new(width, height);
        let x_max = b.x_max.min(width.saturating_sub(1));
        if b.x_min <= x_max {
            for y in b.y_min..=b.y_max.min(height.saturating_sub(1)) {
                let start = y as usize * width as usize + b.x_min as usize;
                m.fill_run(start, (x_max - b.x_min) as usize + 1);
            }
        }
        m
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }
    /// Number of set pixels.
    pub fn count(&self) -> usize {
        self.count
    }
    /// Whether no pixel is set.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Whether (x, y) is set; false outside the image.
    pub fn get(&self, x: u32, y: u32) -> bool {
        if x >= self.width || y >= self.height {
            return false;
        }
        let i = y as usize * self.width as usize + x as usize;
        (self.word(i >> 6) >> (i & 63)) & 1 == 1
    }

    /// The set pixel nearest to (`x`, `y`): that pixel itself when it is set, else the set pixel
    /// at the smallest distance (ties to the first in row-major order); None for an empty mask.
    /// Perception's ground point and the marks' anchors use it.
    pub fn nearest_pixel(&self, x: f64, y: f64) -> Option<(u32, u32)> {
        let (rx, ry) = (x.round(), y.round());
        if rx >= 0.0 && ry >= 0.0 && rx <= f64::from(u32::MAX) && ry <= f64::from(u32::MAX) {
            let (px, py) = (rx as u32, ry as u32);
            if self.get(px, py) {
                return Some((px, py));
            }
        }
        let mut best = None;
        let mut best_d = f64::INFINITY;
        for (px, py) in self.iter() {
            let d = (f64::from(px) - x).powi(2) + (f64::from(py) - y).powi(2);
            if d < best_d {
                best_d = d;
                best = Some((px, py));
            }
        }
        best
    }

    /// Run lengths in row-major order, alternating unset and set runs and starting with an
    /// unset one (0 when the first pixel is set): the COCO-style coding of the Grounded-SAM
    /// protocol and of `bumble_interfaces` targets.
    pub fn run_lengths(&self) -> Vec<u64> {
        let mut counts = Vec::new();
        let mut current = false;
        let mut run = 0u64;
        for y in 0..self.height {
            for x in 0..self.width {
                let v = self.get(x, y);
                if v != current {
                    counts.push(run);
                    run = 0;
                    current = v;
                }
                run += 1;
            }
        }
        counts.push(run);
        counts
    }

    /// The mask of [`Mask::run_lengths`] runs; an error when they do not cover `width × height`
    /// exactly.
    pub fn from_run_lengths(
        width: u32,
        height: u32,
        runs: &[u64],
    ) -> std::result::Result<Mask, String> {
        let total = u64::from(width) * u64::from(height);
        let sum = runs
            .iter()
            .try_fold(0u64, |a, c| a.checked_add(*c))
            .ok_or("the mask's run lengths overflow")?;
        if sum != total {
            return Err(format!(
                "the mask's runs cover {sum} pixels, the image has {total} ({width} x {height})"
            ));
        }
        let mut mask = Mask::new(width, height);
        let mut pos = 0u64;
        for (i, &run) in runs.iter().enumerate() {
            if i % 2 == 1 && run > 0 {
                // sum == width * height: every index is in range
                mask.fill_run(pos as usize, run as usize);
            }
            pos += run;
        }
        Ok(mask)
    }

    /// Sets or clears (x, y); ignored outside the image.
    pub fn set(&mut self, x: u32, y: u32, value: bool) {
        if x >= self.width || y >= self.height {
            return;
        }
        let i = y as usize * self.width as usize + x as usize;
        let was = (self.word(i >> 6) >> (i & 63)) & 1 == 1;
        if value && !was {
            self.set_index(i);
        } else if !value && was {
            self.bits[(i >> 6) - self.span.0] &= !(1 << (i & 63));
            self.count -= 1;
        }
    }

    /// The set pixels as (x, y), row by row; the walk covers only the words that may hold
    /// set pixels.
    pub fn iter(&self) -> MaskPixels<'_> {
        let width = self.width as usize;
        let (lo, hi) = if width == 0 { (0, 0) } else { self.span };
        let y = (lo * 64).checked_div(width).unwrap_or(0);
        MaskPixels {
            bits: &self.bits,
            first: lo,
            width,
            next_word: 0,
            end_word: hi - lo,
            word: 0,
            base: 0,
            y,
            row_start: y * width,
        }
    }

    /// The words that may hold set pixels and the index of the first: bit `k` of word `i` is the
    /// pixel at row-major index `64 * i + k` (the words [`Mask::iter`] walks, in its order).
    pub fn words(&self) -> (usize, &[u64]) {
        (self.span.0, &self.bits)
    }

    /// Sets the `len` pixels from row-major index `start` on (a run of a run-length mask), a
    /// 64-bit word at a time; pixels past the end are ignored.
    pub fn fill_run(&mut self, start: usize, len: usize) {
        let n = self.width as usize * self.height as usize;
        let end = start.saturating_add(len).min(n);
        if start >= end {
            return;
        }
        self.cover(start >> 6, ((end - 1) >> 6) + 1);
        let mut i = start;
        while i < end {
            let bit = i & 63;
            let take = (64 - bit).min(end - i);
            let ones = if take == 64 {
                u64::MAX
            } else {
                ((1u64 << take) - 1) << bit
            };
            let word = &mut self.bits[(i >> 6) - self.span.0];
            self.count += (ones & !*word).count_ones() as usize;
            *word |= ones;
            i += take;
        }
    }

    /// Bounding box of the set pixels, None when empty; a word at a time (each row's part of a
    /// word gives its leftmost and rightmost pixel), so it costs the mask's words, not pixels.
    pub fn bbox(&self) -> Option<PixelBox> {
        let mut b: Option<PixelBox> = None;
        self.for_each_row_part(|y, x0, x1, _| {
            b = Some(match b {
                None => PixelBox {
                    x_min: x0,
                    y_min: y,
                    x_max: x1,
                    y_max: y,
                },
                Some(b) => PixelBox {
                    x_min: b.x_min.min(x0),
                    y_min: b.y_min,
                    x_max: b.x_max.max(x1),
                    y_max: y,
                },
            });
        });
        b
    }

    /// The number of set pixels and the sums of their x and of their y (the centroid is
    /// `(sum_x / n, sum_y / n)`), a word at a time: the x of a word's pixels sum from popcounts.
    pub fn pixel_sums(&self) -> (usize, u64, u64) {
        let (mut n, mut sx, mut sy) = (0usize, 0u64, 0u64);
        self.for_each_row_part(|y, _, _, (bits, x_of_bit0)| {
            let c = u64::from(bits.count_ones());
            // the sum of the indices of the set bits: bit k of each index, weighted 2^k
            const BIT_OF_INDEX: [u64; 6] = [
                0xAAAA_AAAA_AAAA_AAAA,
                0xCCCC_CCCC_CCCC_CCCC,
                0xF0F0_F0F0_F0F0_F0F0,
                0xFF00_FF00_FF00_FF00,
                0xFFFF_0000_FFFF_0000,
                0xFFFF_FFFF_0000_0000,
            ];
            let index_sum: u64 = BIT_OF_INDEX
                .iter()
                .enumerate()
                .map(|(k, m)| u64::from((bits & m).count_ones()) << k)
                .sum();
            n += c as usize;
            // x = x_of_bit0 + index (x_of_bit0 may be negative for a word that began a row earlier)
            sx = sx.wrapping_add(index_sum.wrapping_add(c.wrapping_mul(x_of_bit0 as u64)));
            sy += c * u64::from(y);
        });
        (n, sx, sy)
    }

    /// Calls `f(y, x_first, x_last, (bits, x_of_bit0))` for each row's part of each nonzero
    /// word: the row, its first and last set pixel in the part, the part's bits (in the word's
    /// positions) and the x that bit 0 of the word has on that row.
    fn for_each_row_part(&self, mut f: impl FnMut(u32, u32, u32, (u64, i64))) {
        let w = self.width as usize;
        if w == 0 {
            return;
        }
        for (k, &stored) in self.bits.iter().enumerate() {
            let mut word = stored;
            let base = (self.span.0 + k) * 64;
            while word != 0 {
                let first = base + word.trailing_zeros() as usize;
                let y = first / w;
                let row_start = y * w;
                // the bits of this word that lie on row y
                let in_row_bits = (row_start + w).saturating_sub(base);
                let part = if in_row_bits >= 64 {
                    word
                } else {
                    word & ((1u64 << in_row_bits) - 1)
                };
                let last = base + 63 - part.leading_zeros() as usize;
                f(
                    y as u32,
                    (first - row_start) as u32,
                    (last - row_start) as u32,
                    (part, base as i64 - row_start as i64),
                );
                word &= !part;
            }
        }
    }
}
