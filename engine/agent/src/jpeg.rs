//! Baseline JPEG in bands: one restart interval per MCU row, so each band of 16 pixel rows
//! (8 at quality ≥ 90, where chroma is not subsampled) is an entropy-coded segment of its own —
//! its DC prediction starts from zero and it ends on a byte boundary. That gives two things a
//! whole-image encode cannot:
//!
//! - **bands encode in parallel**: the image is cut into runs of bands, each run is encoded by
//!   `jpeg-encoder` on its own thread, and the runs' segments are stitched under one header;
//! - **bands are reused**: an image that differs from one encoded before (the stage-1 view is
//!   the frame plus marks) encodes only the bands whose pixels differ and copies the rest's
//!   bytes from the earlier file.
//!
//! Two libraries encode ([`Backend`]): libjpeg-turbo (the system's, through the small C shim in
//! `csrc/jpeg_turbo.c`, when `build.rs` found its headers) and the pure-Rust `jpeg-encoder`
//! as the fallback. Either way the file is byte for byte what that library writes for the
//! whole image with the same quality, sampling and restart interval (the tests compare, for
//! every backend built in), so any JPEG decoder reads it:
//! restart markers are part of baseline JPEG (ITU T.81 §B.2.1) and common in camera files.
//! They cost about two bytes and a few bits per band (under 0.2 % at 640×480).

use image::RgbImage;
use jpeg_encoder::{ColorType, Encoder, SamplingFactor};
use std::ops::Range;

/// The library that encodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Backend {
    /// The system's libjpeg-turbo (SIMD colour conversion, DCT and Huffman coding).
    LibjpegTurbo,
    /// `jpeg-encoder` (pure Rust, AVX2 colour conversion and DCT).
    JpegEncoder,
}

impl Backend {
    /// The fastest backend built in: libjpeg-turbo when `build.rs` found it.
    pub fn best() -> Backend {
        if cfg!(bumble_libjpeg) {
            Backend::LibjpegTurbo
        } else {
            Backend::JpegEncoder
        }
    }

    /// Every backend built in, the best first.
    pub fn available() -> Vec<Backend> {
        let mut all = vec![Backend::best()];
        if Backend::best() != Backend::JpegEncoder {
            all.push(Backend::JpegEncoder);
        }
        all
    }

    /// Its name, for benchmarks and logs.
    pub fn name(self) -> &'static str {
        match self {
            Backend::LibjpegTurbo => "libjpeg-turbo",
            Backend::JpegEncoder => "jpeg-encoder",
        }
    }

    /// Packed RGB rows as one JPEG with a restart marker after every MCU row.
    fn encode_rows(self, rgb: &[u8], w: u32, h: u32, quality: u8) -> Result<Vec<u8>, String> {
        match self {
            Backend::JpegEncoder => encode_rows(rgb, w, h, quality),
            #[cfg(bumble_libjpeg)]
            Backend::LibjpegTurbo => turbo::encode_rows(rgb, w, h, quality, quality < 90),
            #[cfg(not(bumble_libjpeg))]
            Backend::LibjpegTurbo => Err(format!(
                "cannot encode a {w}x{h} image with libjpeg-turbo: this build has no \
                 libjpeg-turbo (its headers were missing when it was compiled)"
            )),
        }
    }
}

/// Where each band's entropy-coded segment sits in an encoded file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layout {
    backend: Backend,
    width_px: u32,
    height_px: u32,
    quality: u8,
    /// Bytes before the first segment: SOI … SOS.
    header: Range<usize>,
    /// One per band, top to bottom, without the RST marker that follows it.
    segments: Vec<Range<usize>>,
}

impl Layout {
    /// Number of bands.
    pub fn bands(&self) -> usize {
        self.segments.len()
    }
}

/// An image encoded before, offered for reuse: its pixels (at the encoded size), its bytes and
/// their layout.
#[derive(Debug, Clone, Copy)]
pub struct Base<'a> {
    /// The pixels that were encoded.
    pub pixels: &'a RgbImage,
    /// The encoded file.
    pub bytes: &'a [u8],
    /// Its bands.
    pub layout: &'a Layout,
}

/// What [`encode`] did, for benchmarks and tests.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Work {
    /// Bands in the image.
    pub bands: usize,
    /// Bands encoded (the rest were copied from the base).
    pub encoded: usize,
    /// Encoder runs (one per stretch of changed bands, long stretches cut for threads).
    pub runs: usize,
    /// Threads the runs were spread over.
    pub threads: usize,
}

/// Pixel rows in one band at `quality` (the MCU height: 16 with 4:2:0 chroma, 8 without).
pub fn band_rows(quality: u8) -> u32 {
    if quality < 90 { 16 } else { 8 }
}

fn sampling(quality: u8) -> SamplingFactor {
    // jpeg-encoder's own default, made explicit because the band height depends on it
    if quality < 90 {
        SamplingFactor::F_2_2
    } else {
        SamplingFactor::F_1_1
    }
}

/// How many of `img`'s bands `base` could give: bands whose pixels are equal, when the size
/// matches (the quality is checked by [`encode`]).
pub fn shared_bands(img: &RgbImage, base: &Base<'_>) -> usize {
    let (w, h) = img.dimensions();
    if base.pixels.dimensions() != (w, h) || base.layout.segments.is_empty() {
        return 0;
    }
    let band = (band_rows(base.layout.quality) as usize * w as usize * 3).max(1);
    img.as_raw()
        .chunks(band)
        .zip(base.pixels.as_raw().chunks(band))
        .filter(|(a, b)| a == b)
        .count()
}

/// Fewest bands worth a thread of their own (a thread costs tens of microseconds).
const MIN_BANDS_PER_RUN: usize = 4;

/// Encodes `img` at `quality` with the [best](Backend::best) backend: see [`encode_with`].
pub fn encode(
    img: &RgbImage,
    quality: u8,
    base: Option<Base<'_>>,
    threads: usize,
) -> Result<(Vec<u8>, Layout, Work), String> {
    encode_with(Backend::best(), img, quality, base, threads)
}

/// Encodes `img` at `quality` with a restart marker after every band, on up to `threads`
/// threads, copying the bands whose pixels equal `base`'s (same size, quality and backend)
/// instead of encoding them. Returns the file, its layout and what was done.
pub fn encode_with(
    backend: Backend,
    img: &RgbImage,
    quality: u8,
    base: Option<Base<'_>>,
    threads: usize,
) -> Result<(Vec<u8>, Layout, Work), String> {
    let (w, h) = img.dimensions();
    let too_big =
        || format!("cannot encode a {w}x{h} image as JPEG: wider or taller than 65535 px");
    u16::try_from(w).map_err(|_| too_big())?;
    u16::try_from(h).map_err(|_| too_big())?;
    if w == 0 || h == 0 {
        return Err(format!(
            "cannot encode a {w}x{h} image as JPEG: it has no pixels"
        ));
    }
    let rows = band_rows(quality);
    let bands = h.div_ceil(rows) as usize;
    let row_bytes = w as usize * 3;
    let band_bytes = |k: usize| {
        let y0 = k * rows as usize;
        let y1 = ((k + 1) * rows as usize).min(h as usize);
        y0 * row_bytes..y1 * row_bytes
    };
    let base = base.filter(|b| {
        b.pixels.dimensions() == (w, h)
            && (b.layout.width_px, b.layout.height_px, b.layout.quality) == (w, h, quality)
            && b.layout.backend == backend
            && b.layout.segments.len() == bands
    });
    let dirty: Vec<bool> = (0..bands)
        .map(|k| match base {
            Some(b) => img.as_raw()[band_bytes(k)] != b.pixels.as_raw()[band_bytes(k)],
            None => true,
        })
        .collect();
    let runs = plan_runs(&dirty, threads.max(1));
    let (encoded_runs, threads_used) =
        encode_runs(backend, img, quality, &runs, threads.max(1), band_bytes)?;

    // the header: the base's (same size and quality), else the first run's with the full height
    let mut out = Vec::with_capacity(row_bytes * h as usize / 6);
    match (base, encoded_runs.first()) {
        (Some(b), _) => out.extend_from_slice(&b.bytes[b.layout.header.clone()]),
        (None, Some((bytes, parsed))) => {
            out.extend_from_slice(&bytes[parsed.header.clone()]);
            set_height(&mut out, h)?;
        }
        (None, None) => return Err("internal: nothing to encode and no base".into()),
    }
    let header = 0..out.len();
    let mut segments = Vec::with_capacity(bands);
    let mut next_run = encoded_runs.iter().zip(&runs).peekable();
    let mut k = 0;
    while k < bands {
        match next_run.peek() {
            Some(((bytes, parsed), run)) if run.start == k => {
                for seg in &parsed.segments {
                    push_segment(&mut out, &mut segments, &bytes[seg.clone()], bands);
                }
                k = run.end;
                next_run.next();
            }
            _ => {
                let Some(b) = base else {
                    return Err(format!("internal: band {k} is neither encoded nor reused"));
                };
                push_segment(
                    &mut out,
                    &mut segments,
                    &b.bytes[b.layout.segments[k].clone()],
                    bands,
                );
                k += 1;
            }
        }
    }
    if segments.len() != bands {
        return Err(format!(
            "internal: {} segments for {bands} bands",
            segments.len()
        ));
    }
    out.extend_from_slice(&[0xFF, 0xD9]);
    let work = Work {
        bands,
        encoded: runs.iter().map(|r| r.len()).sum(),
        runs: runs.len(),
        threads: threads_used,
    };
    let layout = Layout {
        backend,
        width_px: w,
        height_px: h,
        quality,
        header,
        segments,
    };
    Ok((out, layout, work))
}

/// Appends one band's segment and, unless it is the last band, the restart marker after it.
fn push_segment(out: &mut Vec<u8>, segments: &mut Vec<Range<usize>>, seg: &[u8], bands: usize) {
    let start = out.len();
    out.extend_from_slice(seg);
    segments.push(start..out.len());
    let k = segments.len() - 1;
    if k + 1 < bands {
        out.extend_from_slice(&[0xFF, 0xD0 + (k % 8) as u8]);
    }
}

/// The dirty bands as runs of consecutive bands, the longer runs cut so the work spreads over
/// `threads` (nothing is cut when there are fewer than two threads' worth of
/// [`MIN_BANDS_PER_RUN`], and no piece is shorter than that).
fn plan_runs(dirty: &[bool], threads: usize) -> Vec<Range<usize>> {
    let total = dirty.iter().filter(|d| **d).count();
    let per = if threads > 1 && total >= 2 * MIN_BANDS_PER_RUN {
        total.div_ceil(threads).max(MIN_BANDS_PER_RUN)
    } else {
        usize::MAX
    };
    let mut runs = Vec::new();
    let mut k = 0;
    while k < dirty.len() {
        if !dirty[k] {
            k += 1;
            continue;
        }
        let mut end = k;
        while end < dirty.len() && dirty[end] {
            end += 1;
        }
        let mut start = k;
        while start < end {
            let stop = start.saturating_add(per).min(end);
            runs.push(start..stop);
            start = stop;
        }
        k = end;
    }
    runs
}

type EncodedRun = (Vec<u8>, Parsed);

/// Encodes each run of bands as an image of its own rows (the rows are contiguous in the
/// buffer: no copy), the runs spread over up to `threads` threads. The results keep the runs'
/// order; with them, how many threads ran.
fn encode_runs(
    backend: Backend,
    img: &RgbImage,
    quality: u8,
    runs: &[Range<usize>],
    threads: usize,
    band_bytes: impl Fn(usize) -> Range<usize> + Sync,
) -> Result<(Vec<EncodedRun>, usize), String> {
    let (w, _) = img.dimensions();
    let one = |run: &Range<usize>| -> Result<EncodedRun, String> {
        let bytes = band_bytes(run.start).start..band_bytes(run.end - 1).end;
        let rows = (bytes.len() / (w as usize * 3)) as u32;
        let encoded = backend.encode_rows(&img.as_raw()[bytes], w, rows, quality)?;
        let parsed = parse(&encoded)?;
        if parsed.segments.len() != run.len() {
            return Err(format!(
                "internal: {} wrote {} restart segments for {} bands",
                backend.name(),
                parsed.segments.len(),
                run.len()
            ));
        }
        Ok((encoded, parsed))
    };
    let groups = group_runs(runs, threads);
    if groups.len() <= 1 {
        return Ok((
            runs.iter().map(one).collect::<Result<_, _>>()?,
            groups.len(),
        ));
    }
    let encode_group = |group: &[Range<usize>]| -> Vec<Result<EncodedRun, String>> {
        group.iter().map(one).collect()
    };
    std::thread::scope(|s| {
        let handles: Vec<_> = groups[1..]
            .iter()
            .map(|group| s.spawn(move || encode_group(group)))
            .collect();
        let mut out = encode_group(groups[0]);
        for handle in handles {
            match handle.join() {
                Ok(results) => out.extend(results),
                Err(_) => out.push(Err("internal: a JPEG encoding thread panicked".into())),
            }
        }
        Ok((out.into_iter().collect::<Result<_, _>>()?, groups.len()))
    })
}

/// The runs in at most `threads` consecutive groups of about equal bands, one per thread.
fn group_runs(runs: &[Range<usize>], threads: usize) -> Vec<&[Range<usize>]> {
    let total: usize = runs.iter().map(|r| r.len()).sum();
    let threads = threads.clamp(1, runs.len().max(1));
    let target = total.div_ceil(threads).max(1);
    let mut groups = Vec::with_capacity(threads);
    let (mut start, mut bands) = (0, 0);
    for (i, run) in runs.iter().enumerate() {
        bands += run.len();
        if bands >= target && groups.len() + 1 < threads {
            groups.push(&runs[start..=i]);
            start = i + 1;
            bands = 0;
        }
    }
    if start < runs.len() {
        groups.push(&runs[start..]);
    }
    groups
}

/// `jpeg-encoder` on packed RGB rows, with a restart marker after every MCU row.
fn encode_rows(rgb: &[u8], w: u32, h: u32, quality: u8) -> Result<Vec<u8>, String> {
    let (w16, h16) = (w as u16, h as u16);
    let mut buf = Vec::with_capacity(rgb.len() / 6);
    let mut enc = Encoder::new(&mut buf, quality);
    let samp = sampling(quality);
    enc.set_sampling_factor(samp);
    // the MCUs are square: as wide as a band is tall
    let per_row = u16::try_from(w.div_ceil(band_rows(quality)))
        .map_err(|_| format!("cannot encode a {w}x{h} image as JPEG: too wide"))?;
    enc.set_restart_interval(per_row);
    enc.encode(rgb, w16, h16, ColorType::Rgb)
        .map_err(|e| format!("cannot encode a {w}x{h} image as JPEG: {e}"))?;
    Ok(buf)
}

/// libjpeg-turbo through `csrc/jpeg_turbo.c`: the one place bumble calls C.
#[cfg(bumble_libjpeg)]
#[allow(unsafe_code)] // an FFI call, its contract stated at the call
mod turbo {
    use std::ffi::{CStr, c_char, c_int, c_uchar, c_uint, c_ulong};

    unsafe extern "C" {
        fn bumble_jpeg_encode(
            rgb: *const c_uchar,
            width: c_uint,
            height: c_uint,
            quality: c_int,
            subsample: c_int,
            out: *mut *mut c_uchar,
            out_len: *mut c_ulong,
            message: *mut c_char,
            message_len: usize,
        ) -> c_int;
        fn bumble_jpeg_free(p: *mut c_uchar);
    }

    /// Packed RGB rows (`w`×`h`×3 bytes) as a JPEG, a restart marker after every MCU row.
    pub(super) fn encode_rows(
        rgb: &[u8],
        w: u32,
        h: u32,
        quality: u8,
        subsample: bool,
    ) -> Result<Vec<u8>, String> {
        if w == 0 || h == 0 || rgb.len() != w as usize * h as usize * 3 {
            return Err(format!(
                "cannot encode a {w}x{h} image from {} RGB bytes",
                rgb.len()
            ));
        }
        let mut out: *mut c_uchar = std::ptr::null_mut();
        let mut len: c_ulong = 0;
        let mut message = [0 as c_char; 256];
        // SAFETY: `rgb` holds w×h×3 bytes (checked above) and is only read; `out`, `len` and
        // `message` are valid for writes, and the shim writes at most `message.len() - 1`
        // bytes of message, so it stays NUL-terminated. The shim catches libjpeg's errors
        // itself (setjmp/longjmp in C), so nothing unwinds into Rust.
        let rc = unsafe {
            bumble_jpeg_encode(
                rgb.as_ptr(),
                w,
                h,
                c_int::from(quality),
                c_int::from(subsample),
                &mut out,
                &mut len,
                message.as_mut_ptr(),
                message.len(),
            )
        };
        if rc != 0 || out.is_null() {
            // SAFETY: `message` is NUL-terminated (zeroed, and written with a NUL at most at
            // its last byte).
            let why = unsafe { CStr::from_ptr(message.as_ptr()) }.to_string_lossy();
            return Err(format!(
                "libjpeg-turbo cannot encode a {w}x{h} image: {why}"
            ));
        }
        // SAFETY: on success `out` points to `len` bytes the shim malloc'd; they are copied
        // here and freed once, below.
        let bytes = unsafe { std::slice::from_raw_parts(out, len as usize) }.to_vec();
        // SAFETY: `out` came from the shim's malloc and is not used after this.
        unsafe { bumble_jpeg_free(out) };
        Ok(bytes)
    }
}

/// A JPEG file cut at its scan: the header and the scan's restart segments.
#[derive(Debug)]
struct Parsed {
    header: Range<usize>,
    segments: Vec<Range<usize>>,
}

/// Walks the marker segments up to the (single) scan, then cuts the entropy-coded data at its
/// restart markers (inside the data a 0xFF byte is always followed by 0x00, so a marker is
/// unambiguous), up to EOI.
fn parse(bytes: &[u8]) -> Result<Parsed, String> {
    let bad = |what: &str| format!("internal: unexpected JPEG from jpeg-encoder: {what}");
    if bytes.get(..2) != Some(&[0xFF, 0xD8]) {
        return Err(bad("no SOI"));
    }
    let mut i = 2;
    let header_end = loop {
        if bytes.get(i) != Some(&0xFF) {
            return Err(bad("a marker expected"));
        }
        let marker = *bytes.get(i + 1).ok_or_else(|| bad("truncated"))?;
        let len = bytes
            .get(i + 2..i + 4)
            .map(|b| usize::from(u16::from_be_bytes([b[0], b[1]])))
            .ok_or_else(|| bad("truncated segment length"))?;
        let end = i + 2 + len;
        if end > bytes.len() {
            return Err(bad("a segment runs past the end"));
        }
        if marker == 0xDA {
            break end;
        }
        i = end;
    };
    let mut segments = Vec::new();
    let mut start = header_end;
    let mut j = header_end;
    loop {
        match bytes.get(j) {
            None => return Err(bad("no EOI")),
            Some(0xFF) => match bytes.get(j + 1) {
                Some(0x00) => j += 2,
                Some(0xD0..=0xD7) => {
                    segments.push(start..j);
                    j += 2;
                    start = j;
                }
                Some(0xD9) => {
                    segments.push(start..j);
                    break;
                }
                _ => return Err(bad("an unexpected marker in the scan")),
            },
            Some(_) => j += 1,
        }
    }
    Ok(Parsed {
        header: 0..header_end,
        segments,
    })
}

/// Sets the frame height in a header's SOF0 segment.
fn set_height(header: &mut [u8], h: u32) -> Result<(), String> {
    let mut i = 2;
    while i + 4 <= header.len() {
        let marker = header[i + 1];
        let len = usize::from(u16::from_be_bytes([header[i + 2], header[i + 3]]));
        if marker == 0xC0 {
            let h16 = u16::try_from(h).map_err(|_| format!("a height of {h} px"))?;
            let at = i + 5;
            header
                .get_mut(at..at + 2)
                .ok_or_else(|| "internal: a truncated SOF0".to_string())?
                .copy_from_slice(&h16.to_be_bytes());
            return Ok(());
        }
        i += 2 + len;
    }
    Err("internal: no SOF0 in jpeg-encoder's header".into())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn busy(w: u32, h: u32, seed: u64) -> RgbImage {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        RgbImage::from_fn(w, h, |x, y| {
            let n: u8 = rng.random_range(0..24);
            image::Rgb([
                ((x * 3 + y) as u8).wrapping_add(n),
                ((x ^ y) as u8) / 2 + n,
                (((x / 7 + y / 5) * 30) as u8).wrapping_add(n),
            ])
        })
    }

    /// What the backend writes for the whole image in one run.
    fn whole(backend: Backend, img: &RgbImage, quality: u8) -> Vec<u8> {
        backend
            .encode_rows(img.as_raw(), img.width(), img.height(), quality)
            .expect("encodes")
    }

    #[test]
    fn bands_in_parallel_are_the_whole_image_encode_byte_for_byte() {
        for backend in Backend::available() {
            for (w, h) in [
                (640, 480),
                (1024, 576),
                (100, 37),
                (17, 16),
                (1, 1),
                (33, 200),
            ] {
                let img = busy(w, h, u64::from(w * h));
                for quality in [85, 95] {
                    let expected = whole(backend, &img, quality);
                    for threads in [1, 2, 3, 8] {
                        let at = format!("{} {w}x{h} q{quality} {threads} threads", backend.name());
                        let (bytes, layout, work) =
                            encode_with(backend, &img, quality, None, threads).expect("encodes");
                        assert_eq!(bytes, expected, "{at}");
                        assert_eq!(layout.bands(), h.div_ceil(band_rows(quality)) as usize);
                        assert_eq!(work.encoded, work.bands);
                        if threads > 1 && work.bands >= 2 * MIN_BANDS_PER_RUN {
                            assert!(work.runs > 1, "{at}: {work:?}");
                            assert_eq!(work.threads, work.runs.min(threads), "{at}: {work:?}");
                        } else {
                            assert_eq!(work.threads, 1, "{at}: {work:?}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn changed_bands_are_encoded_and_the_rest_copied_byte_for_byte() {
        for backend in Backend::available() {
            let raw = busy(640, 480, 7);
            let (base_bytes, base_layout, _) =
                encode_with(backend, &raw, 85, None, 2).expect("encodes");
            // marks: a box across bands 2-5 and a dot in the last band
            let mut marked = raw.clone();
            for y in 40..90 {
                for x in 100..180 {
                    marked.put_pixel(x, y, image::Rgb([255, 0, 0]));
                }
            }
            marked.put_pixel(639, 479, image::Rgb([0, 255, 0]));
            let base = Base {
                pixels: &raw,
                bytes: &base_bytes,
                layout: &base_layout,
            };
            assert_eq!(shared_bands(&marked, &base), 25);
            for threads in [1, 2] {
                let (bytes, layout, work) =
                    encode_with(backend, &marked, 85, Some(base), threads).expect("encodes");
                assert_eq!(bytes, whole(backend, &marked, 85), "{threads} threads");
                assert_eq!(work.bands, 30);
                assert_eq!(work.encoded, 5, "bands 2, 3, 4, 5 and 29: {work:?}");
                assert_eq!(layout.bands(), 30);
            }
            // the same pixels: every band copied
            let (bytes, _, work) = encode_with(backend, &raw, 85, Some(base), 2).expect("encodes");
            assert_eq!(bytes, base_bytes);
            assert_eq!(work.encoded, 0);
            // a base of another quality or from another library is not used
            let (bytes, _, work) =
                encode_with(backend, &marked, 95, Some(base), 2).expect("encodes");
            assert_eq!(bytes, whole(backend, &marked, 95));
            assert_eq!(work.encoded, work.bands);
            for other in Backend::available().into_iter().filter(|b| *b != backend) {
                let (bytes, _, work) =
                    encode_with(other, &marked, 85, Some(base), 2).expect("encodes");
                assert_eq!(bytes, whole(other, &marked, 85));
                assert_eq!(work.encoded, work.bands);
            }
        }
    }

    #[test]
    fn libjpeg_turbo_is_built_in_where_its_headers_are() {
        // CI installs libjpeg62-turbo-dev (.ci/run): there the fast path must not be lost
        // silently; elsewhere BUMBLE_NO_LIBJPEG or missing headers choose the fallback
        if std::path::Path::new("/usr/include/jpeglib.h").exists()
            && option_env!("BUMBLE_NO_LIBJPEG").is_none()
        {
            assert_eq!(Backend::best(), Backend::LibjpegTurbo);
        }
        assert!(Backend::available().contains(&Backend::JpegEncoder));
    }

    #[test]
    fn another_decoder_reads_the_stitched_file() {
        for backend in Backend::available() {
            // smooth, so the decoded pixels are close to the encoded ones
            let raw = RgbImage::from_fn(320, 200, |x, y| {
                image::Rgb([(x * 255 / 320) as u8, (y * 255 / 200) as u8, 128])
            });
            let (base_bytes, base_layout, _) =
                encode_with(backend, &raw, 85, None, 4).expect("encodes");
            let mut marked = raw.clone();
            for y in 98..102 {
                for x in 0..320 {
                    marked.put_pixel(x, y, image::Rgb([0, 0, 0]));
                }
            }
            let base = Base {
                pixels: &raw,
                bytes: &base_bytes,
                layout: &base_layout,
            };
            let (bytes, _, work) =
                encode_with(backend, &marked, 85, Some(base), 2).expect("encodes");
            assert_eq!(work.encoded, 1, "{work:?}");
            // the image crate's decoder (zune-jpeg), not jpeg-encoder
            let decoded = image::load_from_memory_with_format(&bytes, image::ImageFormat::Jpeg)
                .expect("decodes")
                .to_rgb8();
            assert_eq!(decoded.dimensions(), (320, 200));
            let mut worst_band_mean = 0.0f64;
            for band in 0..(200 / 16 + 1) {
                let (y0, y1) = (band * 16, ((band + 1) * 16).min(200));
                let (mut sum, mut n) = (0.0, 0.0);
                for y in y0..y1 {
                    for x in 0..320 {
                        for c in 0..3 {
                            let a = decoded.get_pixel(x, y).0[c];
                            let b = marked.get_pixel(x, y).0[c];
                            sum += f64::from(a.abs_diff(b));
                            n += 1.0;
                        }
                    }
                }
                worst_band_mean = worst_band_mean.max(sum / n);
            }
            assert!(
                worst_band_mean < 6.0,
                "every band decodes close to its pixels: {worst_band_mean}"
            );
            let line = (0..320)
                .map(|x| f64::from(decoded.get_pixel(x, 100).0[1]))
                .sum::<f64>()
                / 320.0;
            assert!(line < 20.0, "the black line is where it was drawn: {line}");
        }
    }

    #[test]
    fn scattered_changes_run_on_no_more_threads_than_given() {
        let mut dirty = vec![false; 30];
        for k in [0, 3, 6, 7, 10, 20, 21, 22, 23, 24] {
            dirty[k] = true;
        }
        let runs = plan_runs(&dirty, 2);
        assert_eq!(runs, vec![0..1, 3..4, 6..8, 10..11, 20..25]);
        let groups = group_runs(&runs, 2);
        assert_eq!(groups.len(), 2);
        assert_eq!(groups.concat(), runs, "every run once, in order");
        let bands: Vec<usize> = groups
            .iter()
            .map(|g| g.iter().map(|r| r.len()).sum())
            .collect();
        assert_eq!(bands, vec![5, 5]);
        assert_eq!(group_runs(&runs, 1).len(), 1);
        let many = group_runs(&runs, 16);
        assert!(many.len() <= runs.len(), "{many:?}");
        assert_eq!(many.concat(), runs);
        // one long stretch is cut for the threads, short ones are not
        assert_eq!(plan_runs(&[true; 30], 2), vec![0..15, 15..30]);
        assert_eq!(plan_runs(&[true; 6], 2), vec![0..6]);
        assert_eq!(plan_runs(&[true; 9], 2), vec![0..5, 5..9]);
        assert_eq!(plan_runs(&[true; 30], 1), vec![0..30]);
    }

    #[test]
    fn bad_sizes_are_errors_not_panics() {
        assert!(encode(&RgbImage::new(0, 10), 85, None, 2).is_err());
        assert!(encode(&RgbImage::new(70_000, 1), 85, None, 2).is_err());
    }
}
