//! The OCR stage over HTTP (`perception.ocr: http://…` in bumble.yaml): sends the frame to
//! `POST {URL}/read` and turns the answer (text, score, box per line) into
//! [`TextReading`]s. The protocol is documented in `docs/ocr-protocol.md`; it is Grounded-SAM's
//! in style (the same image fields, the same `{"error": …}`), and the frame goes as the bytes
//! the loop already encoded for the trace, as it does to Grounded-SAM. `bumble sim serve --gsam
//! ADDR` answers it from the simulator's OCR engine ([`bumble_core::Perception::read_text`] of
//! the simulator), so a trial over ROS 2 reads the same text as one in process.
//!
//! [`WithOcr`] puts the stage beside any [`Perception`] (a Grounded-SAM client, the simulator).

use crate::gsam::{GsamOptions, RequestBuilder};
use crate::http::{WireError, Worker};
use bumble_core::vlm::ImagePart;
use bumble_core::{Frame, Perception, PerceptionError, Segment, TextReader, TextReading};
use bumble_geom::mask::PixelBox;
use serde::{Deserialize, Serialize};

/// The request body of `POST /read`: the frame in exactly one of the two image fields.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ReadRequest {
    /// The RGB frame as PNG, base64 (standard alphabet, padded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub image_png_base64: Option<String>,
    /// The RGB frame as JPEG, base64 (standard alphabet, padded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub image_jpeg_base64: Option<String>,
}

/// One line of text in a response.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WireText {
    /// What it says.
    pub text: String,
    /// The reader's confidence in [0, 1].
    pub score: f64,
    /// `[x0, y0, x1, y1]`, pixels, inclusive.
    #[serde(rename = "box")]
    pub bbox: [f64; 4],
}

/// The response body of `POST /read`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ReadResponse {
    /// The lines read, any order (the client sorts them best first).
    #[serde(default)]
    pub texts: Vec<WireText>,
    /// An error message instead of texts.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

impl WireError for ReadResponse {
    fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }
}

impl ReadRequest {
    /// The frame's encoded bytes and format, as [`crate::gsam::SegmentRequest::image`] reads
    /// them (the same fields).
    pub fn image(&self) -> Result<(bumble_core::vlm::ImageMime, Vec<u8>), String> {
        crate::gsam::SegmentRequest {
            image_png_base64: self.image_png_base64.clone(),
            image_jpeg_base64: self.image_jpeg_base64.clone(),
            query: String::new(),
            box_threshold: 0.0,
            text_threshold: 0.0,
        }
        .image()
    }
}

/// Settings of an [`OcrClient`].
#[derive(Debug, Clone, PartialEq)]
pub struct OcrOptions {
    /// Readings below this confidence are dropped (a reader's guesses).
    pub min_score: f64,
    /// TCP connect timeout.
    pub connect_timeout_secs: f64,
    /// Whole-request timeout.
    pub request_timeout_secs: f64,
}

impl Default for OcrOptions {
    fn default() -> Self {
        OcrOptions {
            min_score: 0.5,
            connect_timeout_secs: 5.0,
            request_timeout_secs: 30.0,
        }
    }
}

/// The response as readings for a `width × height` frame: best score first (ties keep the
/// server's order), those under `min_score` dropped, boxes clamped to the frame, text trimmed.
/// A malformed line (score outside [0, 1], a box that is not one, no text) fails the whole
/// response with its index: bumble never acts on half an answer.
pub fn parse_response(
    resp: ReadResponse,
    width: u32,
    height: u32,
    min_score: f64,
) -> Result<Vec<TextReading>, String> {
    if let Some(e) = resp.error {
        return Err(format!("server error: {e}"));
    }
    let mut out = Vec::new();
    for (i, t) in resp.texts.into_iter().enumerate() {
        let ctx = |m: String| format!("text {i} (`{}`): {m}", t.text);
        if !(t.score.is_finite() && (0.0..=1.0).contains(&t.score)) {
            return Err(ctx(format!("score {} is not in [0, 1]", t.score)));
        }
        let [x0, y0, x1, y1] = t.bbox;
        if !t.bbox.iter().all(|v| v.is_finite()) || x1 < x0 || y1 < y0 {
            return Err(ctx(format!(
                "box {:?} is not [x0, y0, x1, y1] with x0 <= x1, y0 <= y1",
                t.bbox
            )));
        }
        let text = t.text.trim();
        if text.is_empty() {
            return Err(ctx("the text is empty".into()));
        }
        if t.score < min_score {
            continue;
        }
        let cl = |v: f64, hi: u32| v.round().clamp(0.0, f64::from(hi.saturating_sub(1))) as u32;
        out.push(TextReading {
            text: text.to_string(),
            score: t.score as f32,
            bbox: PixelBox {
                x_min: cl(x0, width),
                y_min: cl(y0, height),
                x_max: cl(x1, width),
                y_max: cl(y1, height),
            },
        });
    }
    out.sort_by(|a, b| b.score.total_cmp(&a.score));
    Ok(out)
}

/// Readings as a response body (for servers written in Rust: `bumble sim serve`).
pub fn to_response(readings: &[TextReading]) -> ReadResponse {
    ReadResponse {
        texts: readings
            .iter()
            .map(|t| WireText {
                text: t.text.clone(),
                score: f64::from(t.score),
                bbox: t.bbox.corners(),
            })
            .collect(),
        error: None,
    }
}

fn err(url: &str, msg: impl std::fmt::Display) -> PerceptionError {
    PerceptionError(format!("ocr@{url}: {msg}"))
}

/// An OCR server reached over HTTP.
pub struct OcrClient {
    base_url: String,
    options: OcrOptions,
    worker: Worker<ReadRequest, ReadResponse>,
    requests: RequestBuilder,
}

impl std::fmt::Debug for OcrClient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OcrClient")
            .field("base_url", &self.base_url)
            .field("options", &self.options)
            .finish()
    }
}

impl OcrClient {
    /// A client for the server at `base_url` (`http://127.0.0.1:8766`; a trailing `/` is fine).
    /// Fails on a URL that is not http(s), bad settings, or when the helper thread cannot start.
    pub fn new(base_url: &str, options: OcrOptions) -> Result<OcrClient, PerceptionError> {
        let base_url = crate::http::base_url(base_url).map_err(|(u, m)| err(&u, m))?;
        if !(options.min_score.is_finite() && (0.0..=1.0).contains(&options.min_score)) {
            return Err(err(
                &base_url,
                format!("min_score must be in [0, 1], got {}", options.min_score),
            ));
        }
        let worker = Worker::start(
            format!("{base_url}/read"),
            options.connect_timeout_secs,
            options.request_timeout_secs,
            "ocr-client",
        )
        .map_err(|m| err(&base_url, m))?;
        Ok(OcrClient {
            base_url,
            options,
            worker,
            requests: RequestBuilder::new(&GsamOptions::default()),
        })
    }

    /// The server's base URL.
    pub fn base_url(&self) -> &str {
        &self.base_url
    }
}

impl TextReader for OcrClient {
    fn label(&self) -> String {
        format!("ocr@{}", self.base_url)
    }

    fn read(&mut self, frame: &Frame) -> Result<Vec<TextReading>, PerceptionError> {
        let (png, jpeg) = self.requests.image_fields(frame)?;
        let resp = self
            .worker
            .call(ReadRequest {
                image_png_base64: png,
                image_jpeg_base64: jpeg,
            })
            .map_err(|m| err(&self.base_url, m))?;
        parse_response(resp, frame.width, frame.height, self.options.min_score)
            .map_err(|m| err(&self.base_url, m))
    }

    fn frame_encoded(&mut self, frame: &Frame, image: &ImagePart) {
        self.requests.offer(frame, image);
    }
}

/// A perception with an OCR stage beside it: segments from `inner`, text from `reader` (an
/// [`OcrClient`], the simulator's OCR engine).
#[derive(Debug)]
pub struct WithOcr<P, R> {
    inner: P,
    reader: R,
}

impl<P: Perception, R: TextReader> WithOcr<P, R> {
    /// `inner` with `reader` as its OCR stage.
    pub fn new(inner: P, reader: R) -> Self {
        WithOcr { inner, reader }
    }
}

impl<P: Perception, R: TextReader> Perception for WithOcr<P, R> {
    fn label(&self) -> String {
        format!("{} + {}", self.inner.label(), self.reader.label())
    }

    fn segments(&mut self, frame: &Frame, query: &str) -> Result<Vec<Segment>, PerceptionError> {
        self.inner.segments(frame, query)
    }

    fn read_text(&mut self, frame: &Frame) -> Result<Option<Vec<TextReading>>, PerceptionError> {
        self.reader.read(frame).map(Some)
    }

    fn frame_encoded(&mut self, frame: &Frame, image: &ImagePart) {
        self.inner.frame_encoded(frame, image);
        self.reader.frame_encoded(frame, image);
    }
}
