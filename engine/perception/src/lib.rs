//! Perception for the decision loop: segment post-processing (mask → points → distance, see
//! [`post`]), Set-of-Mark drawing (marks, arrows, fixed marks, landmark tiles, see [`overlay`]),
//! the words that tell segments apart and their resolution back to a segment ([`describe`]),
//! the one function from segments, depth and OCR readings to option texts and scene
//! descriptions ([`scene`]), the Grounded-SAM HTTP client ([`gsam`], protocol in
//! `docs/gsam-protocol.md`) and the OCR HTTP client ([`ocr`], `docs/ocr-protocol.md`).
#![deny(missing_docs)]

pub mod describe;
pub mod gsam;
mod http;
pub mod ocr;
pub mod overlay;
pub mod post;
pub mod scene;

pub use describe::{
    Description, Qualifier, Resolution, position_words, resolve, size_word, view_position,
};
pub use gsam::{GsamClient, GsamOptions};
pub use ocr::{OcrClient, WithOcr};
pub use overlay::{
    ArrowStyle, MarkOptions, MarkRect, MarkRequest, PlacedMark, TextGuard, draw_arrow,
    draw_segment_marks, draw_segment_marks_clear_of, fixed_mark, letters, tile_fit_size, tile_grid,
};
pub use post::{Ground, Perceived, postprocess, postprocess_on};
pub use scene::View;
