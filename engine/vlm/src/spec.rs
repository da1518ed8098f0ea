//! The VLM spec of `--vlm` and `defaults.vlm` (`oracle`, `openai:MODEL[@URL]`, …). The parser
//! lives in `bumble_bundle::vlm_spec`, so lint checks `defaults.vlm` with the parser a run uses.

pub use bumble_bundle::vlm_spec::VlmSpec;
