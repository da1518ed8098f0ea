//! The perception interface: a frame and a text query in, segments (label, box, mask, score)
//! out — what Grounded-SAM returns — and, when the bundle turns the OCR stage on
//! (`perception.ocr`), the printed text an OCR engine reads in the frame ([`TextReading`]).
//! The simulator's ground truth and the GSAM HTTP client implement [`Perception`]; neither
//! tells more than a robot's perception could: a segment's label is the query phrase it
//! matched (as GroundingDINO's is), and text comes only from the OCR stage, never from a
//! segment.

use crate::robot::Frame;
use bumble_geom::Mask;
use bumble_geom::mask::PixelBox;
use std::sync::Arc;

/// One segment.
#[derive(Debug, Clone)]
pub struct Segment {
    /// The query phrase it matched (`objects`, `button`, `door`).
    pub label: String,
    /// Detection score in [0, 1].
    pub score: f32,
    /// Bounding box.
    pub bbox: PixelBox,
    /// Pixels.
    pub mask: Arc<Mask>,
    /// Tags a detector of a robot's own attaches (`fragile`, `person`); guards veto on them.
    /// Grounded-SAM returns none, and neither does the simulator (what it would know from
    /// ground truth no robot's perception reports).
    pub tags: Vec<String>,
}

/// A line of printed text an OCR stage read in a frame: what it says, how sure the reader is,
/// and where it is (docs/ocr-protocol.md).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TextReading {
    /// The text as read (`DIET COLA`, `3`).
    pub text: String,
    /// The reader's confidence in [0, 1].
    pub score: f32,
    /// Where the text is, pixels, inclusive.
    pub bbox: PixelBox,
}

/// Perception failed for this query (server down, bad response).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("perception: {0}")]
pub struct PerceptionError(pub String);

/// Segments a frame for a text query.
pub trait Perception: Send {
    /// A label for journals (`sim ground truth`, `gsam@http://…`).
    fn label(&self) -> String;

    /// The segments matching `query` in `frame`, best first.
    fn segments(&mut self, frame: &Frame, query: &str) -> Result<Vec<Segment>, PerceptionError>;

    /// The OCR stage: the printed text legible in `frame`, as an OCR engine reads it (the
    /// loop tells the model what it says and keeps marks clear of it). `None`: the stage is off
    /// (the default) — the model then reads text in the image itself, if it can.
    fn read_text(&mut self, frame: &Frame) -> Result<Option<Vec<TextReading>>, PerceptionError> {
        let _ = frame;
        Ok(None)
    }

    /// `image` is `frame` as the loop encoded it for the trace (PNG or JPEG, full size): a
    /// backend that sends the frame over the wire sends these bytes instead of encoding it
    /// again. Called before the step's first [`Perception::segments`]; ignored by default.
    fn frame_encoded(&mut self, frame: &Frame, image: &crate::vlm::ImagePart) {
        let _ = (frame, image);
    }
}

/// An OCR stage on its own (an OCR server's client, the simulator's OCR engine): what
/// [`Perception::read_text`] answers when a perception is given one (`WithOcr` in
/// `bumble-perception`).
pub trait TextReader: Send {
    /// A label for journals (`ocr@http://…`, `sim ocr`).
    fn label(&self) -> String;

    /// The printed text legible in `frame`, best first.
    fn read(&mut self, frame: &Frame) -> Result<Vec<TextReading>, PerceptionError>;

    /// `image` is `frame` as the loop encoded it (see [`Perception::frame_encoded`]).
    fn frame_encoded(&mut self, frame: &Frame, image: &crate::vlm::ImagePart) {
        let _ = (frame, image);
    }
}

impl<P: Perception + ?Sized> Perception for Box<P> {
    fn label(&self) -> String {
        (**self).label()
    }
    fn segments(&mut self, frame: &Frame, query: &str) -> Result<Vec<Segment>, PerceptionError> {
        (**self).segments(frame, query)
    }
    fn read_text(&mut self, frame: &Frame) -> Result<Option<Vec<TextReading>>, PerceptionError> {
        (**self).read_text(frame)
    }
    fn frame_encoded(&mut self, frame: &Frame, image: &crate::vlm::ImagePart) {
        (**self).frame_encoded(frame, image);
    }
}

impl<R: TextReader + ?Sized> TextReader for Box<R> {
    fn label(&self) -> String {
        (**self).label()
    }
    fn read(&mut self, frame: &Frame) -> Result<Vec<TextReading>, PerceptionError> {
        (**self).read(frame)
    }
    fn frame_encoded(&mut self, frame: &Frame, image: &crate::vlm::ImagePart) {
        (**self).frame_encoded(frame, image);
    }
}
