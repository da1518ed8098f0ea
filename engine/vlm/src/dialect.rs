//! What an HTTP provider is: a [`Dialect`] — the one trait each file of `providers/`
//! implements (its name, default base URL, key variables, auth header, endpoint, what it
//! accepts, request body, response reading, error text) — and the wire types every dialect
//! and the transport (`http.rs`) share. This module sits below both: providers import it,
//! `http.rs` imports it and the registry (`providers/mod.rs`), and nothing imports back.
//!
//! A dialect only reads what its provider wrote ([`Dialect::read`] → [`Reading`]); what an
//! answer means for the caller — cut off, refused, empty, usable — is decided once, for
//! every provider, by [`conclude`].

use crate::images::EncodedImage;
use crate::json::excerpt;
use bumble_core::vlm::{Role, Usage};
use serde_json::Value;
use std::collections::BTreeMap;
use std::sync::Arc;

/// One provider's wire format and conventions. Implemented once per file in
/// `engine/vlm/src/providers/` and registered in `providers::DIALECTS`; everything that
/// differs between providers is a method here, so `http.rs` and `context.rs` have no
/// per-provider arm.
pub(crate) trait Dialect: Send + Sync + 'static {
    /// The spec prefix and the key of `vlm.providers` (`openai`).
    fn name(&self) -> &'static str;

    /// The API's own base URL, used when neither the spec nor `vlm.providers.NAME.base_url`
    /// names one.
    fn default_base_url(&self) -> &'static str;

    /// The environment variables the key is read from when `api_key_env` names none, in
    /// order of preference.
    fn key_variables(&self) -> &'static [&'static str];

    /// The model name as the API wants it, from the spec's (`gemini` drops a `models/`).
    fn model_name(&self, spec_model: &str) -> String {
        spec_model.to_string()
    }

    /// The URL to POST to for `model`, from a base URL without a trailing slash; an error
    /// says what is wrong with the base URL.
    fn endpoint(&self, base: &str, model: &str) -> Result<Endpoint, String>;

    /// The header that carries the key (name, value). The value is marked sensitive.
    fn auth_header(&self, key: &str) -> (&'static str, String);

    /// Headers every request carries (an API version).
    fn fixed_headers(&self) -> &'static [(&'static str, &'static str)] {
        &[]
    }

    /// How errors and the ledger name the provider (`openai-compatible server http://…`).
    fn provider_name(&self, endpoint: &Endpoint, base_url: Option<&str>) -> String {
        let _ = (endpoint, base_url);
        self.name().to_string()
    }

    /// Whether requests for `model` may carry `temperature` (OpenAI's reasoning models take
    /// only the default).
    fn takes_temperature(&self, model: &str) -> bool {
        let _ = model;
        true
    }

    /// The answer schema with only the keywords this provider's structured output accepts
    /// (the agent validates the full schema itself).
    fn answer_schema(&self, schema: &Value) -> Value;

    /// The request body; images are [`crate::wire::image_slot`] placeholders.
    fn body(&self, request: &Prepared<'_>) -> Value;

    /// Reads a 2xx body: text or native JSON, model, usage, why it stopped. A body that is
    /// no answer at all (not JSON, an error object, no candidates) is a [`Failure`].
    fn read(&self, body: &str) -> Result<Reading, Failure>;

    /// The server's own error text in an error body, if it has one.
    fn error_text(&self, body: &str) -> Option<String>;

    /// The provider's batch API, if it has one bumble speaks.
    fn batch(&self) -> Option<&dyn BatchApi> {
        None
    }

    /// The local test server's side of this dialect (feature `test-server`): the path it
    /// serves, the request read back, and an answer written the way the provider writes one.
    #[cfg(feature = "test-server")]
    fn server(&self) -> &dyn crate::serving::ServerSide;
}

/// Where a dialect's requests go, and what that endpoint takes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Endpoint {
    /// The URL to POST to.
    pub url: String,
    /// The endpoint takes the answer schema natively (Gemini `v1`: no).
    pub native_schema: bool,
    /// The endpoint takes a system message (Gemini `v1`: no; the system text then leads
    /// the first user turn).
    pub system_message: bool,
    /// The provider's own API (not a compatible server or proxy): OpenAI's names the token
    /// limit `max_completion_tokens`.
    pub official: bool,
}

impl Endpoint {
    /// An endpoint that takes schemas and system messages.
    pub fn full(url: String, official: bool) -> Self {
        Self {
            url,
            native_schema: true,
            system_message: true,
            official,
        }
    }
}

/// One message with its images encoded.
#[derive(Debug, Clone)]
pub(crate) struct PreparedMessage {
    pub role: Role,
    pub parts: Vec<PreparedPart>,
}

impl PreparedMessage {
    /// True when the message marks the end of a static prefix.
    pub fn has_cache_break(&self) -> bool {
        self.parts
            .iter()
            .any(|p| matches!(p, PreparedPart::CacheBreak))
    }

    /// The text parts joined by blank lines.
    pub fn joined_text(&self) -> String {
        let texts: Vec<&str> = self
            .parts
            .iter()
            .filter_map(|p| match p {
                PreparedPart::Text(t) => Some(t.as_str()),
                PreparedPart::Image(_) | PreparedPart::CacheBreak => None,
            })
            .collect();
        texts.join("\n\n")
    }

    /// True when the message has images.
    pub fn has_images(&self) -> bool {
        self.parts
            .iter()
            .any(|p| matches!(p, PreparedPart::Image(_)))
    }
}

/// A part with its image encoded.
#[derive(Debug, Clone)]
pub(crate) enum PreparedPart {
    Text(String),
    Image(Arc<EncodedImage>),
    /// The end of the static prefix ([`bumble_core::vlm::Part::CacheBreak`]).
    CacheBreak,
}

/// What a dialect needs to write a request body.
#[derive(Debug, Clone)]
pub(crate) struct Prepared<'a> {
    pub model: &'a str,
    pub messages: Vec<PreparedMessage>,
    pub schema: &'a Value,
    pub schema_name: String,
    /// `None` when the model does not take a temperature.
    pub temperature: Option<f64>,
    pub max_tokens: u32,
    pub seed: Option<u64>,
    /// OpenAI image `detail`.
    pub detail: &'a str,
    /// Send the schema natively (false: it is in the last user message as an instruction).
    pub structured: bool,
    /// The endpoint the body goes to.
    pub endpoint: &'a Endpoint,
}

/// Why a 2xx response gave no usable answer.
#[derive(Debug, Clone, Default)]
pub(crate) struct Failure {
    pub message: String,
    /// A malformed, truncated or empty body: worth asking again.
    pub transient: bool,
    /// What the provider billed for it (an answer cut at max_tokens, a refusal; for a
    /// transient failure only what its body reported, zero when it reported nothing).
    pub usage: Usage,
    pub model: Option<String>,
}

impl Failure {
    /// A body that is broken in transit or empty: retried.
    pub fn transient(message: impl Into<String>) -> Self {
        Self {
            message: message.into(),
            transient: true,
            ..Self::default()
        }
    }

    /// What the provider billed for a transient failure it reported usage for (a 200 with
    /// an empty or tool-call answer is retried, and still paid for).
    pub fn with_usage(mut self, usage: Option<Usage>, model: Option<String>) -> Self {
        self.usage = usage.unwrap_or_default();
        self.model = model;
        self
    }

    /// A complete answer that cannot be used (cut off, refused, withheld): not retried,
    /// but billed.
    pub fn billed(message: impl Into<String>, usage: Usage, model: Option<String>) -> Self {
        Self {
            message: message.into(),
            transient: false,
            usage,
            model,
        }
    }
}

/// Why the model stopped, as far as the caller is concerned.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Stop {
    /// It finished (or the provider did not say).
    Complete,
    /// It hit the output limit (`max_tokens`).
    Length,
    /// A complete answer that cannot be used; the message says why in the provider's words.
    Unusable(String),
}

/// What a dialect read from a 2xx body, before [`conclude`] decides what it means.
#[derive(Debug, Clone)]
pub(crate) struct Reading {
    /// The answer's text (for native JSON, the JSON's text).
    pub text: String,
    /// JSON the provider gave natively (Anthropic tool input).
    pub json: Option<Value>,
    pub model: Option<String>,
    pub usage: Usage,
    pub stop: Stop,
    /// The stop reason as the provider wrote it (empty: none given).
    pub finish_reason: String,
    /// The field that holds it (`finish_reason`, `stop_reason`, `finishReason`), for messages.
    pub finish_field: &'static str,
    pub request_id: Option<String>,
    /// What the answer lacks when it has no text and no JSON (a transient failure).
    pub no_answer: String,
    /// Other details worth journaling.
    pub meta: BTreeMap<String, String>,
}

/// What [`conclude`] makes of a usable answer.
#[derive(Debug, Clone, Default)]
pub(crate) struct Parsed {
    pub text: String,
    /// JSON given natively (Anthropic tool input).
    pub json: Option<Value>,
    pub model: Option<String>,
    pub usage: Usage,
    pub meta: BTreeMap<String, String>,
}

/// The tail every dialect's parse shares: an answer cut off at the limit or unusable is a
/// billed failure, an empty one is transient, anything else is the answer with its finish
/// reason and request id in `meta`.
pub(crate) fn conclude(r: Reading, max_tokens: u32) -> Result<Parsed, Failure> {
    match r.stop {
        Stop::Unusable(message) => return Err(Failure::billed(message, r.usage, r.model)),
        Stop::Length => {
            return Err(Failure::billed(
                format!(
                    "the answer was cut off at max_tokens = {max_tokens} ({} `{}`); raise \
                     vlm.max_tokens. It starts {}",
                    r.finish_field,
                    r.finish_reason,
                    excerpt(&r.text)
                ),
                r.usage,
                r.model,
            ));
        }
        Stop::Complete => {}
    }
    if r.json.is_none() && r.text.trim().is_empty() {
        return Err(Failure::transient(r.no_answer).with_usage(Some(r.usage), r.model));
    }
    let mut meta = r.meta;
    if !r.finish_reason.is_empty() {
        meta.insert("finish_reason".into(), r.finish_reason);
    }
    if let Some(id) = r.request_id {
        meta.insert("request_id".into(), id);
    }
    Ok(Parsed {
        text: r.text,
        json: r.json,
        model: r.model,
        usage: r.usage,
        meta,
    })
}

/// The text of a request's static prefix: the system messages and every text before the
/// first cache break (empty when the request marks none).
pub(crate) fn static_prefix(p: &Prepared<'_>) -> String {
    let mut out = String::new();
    let Some(end) = p.messages.iter().position(PreparedMessage::has_cache_break) else {
        return out;
    };
    for m in &p.messages[..=end] {
        for part in &m.parts {
            match part {
                PreparedPart::Text(t) => out.push_str(t),
                PreparedPart::Image(img) => out.push_str(&img.base64),
                PreparedPart::CacheBreak => return out,
            }
        }
    }
    out
}

/// Reads `body` as JSON; a body that is not is a transient failure (cut in transit).
pub(crate) fn json_body(body: &str) -> Result<Value, Failure> {
    serde_json::from_str(body).map_err(|e| {
        Failure::transient(format!(
            "the body is not valid JSON ({e}); it starts {}",
            excerpt(body)
        ))
    })
}

/// The usage a response reported (`None`: it has no usage object), for a final answer
/// [`Usage::unknown`] when it reported none.
pub(crate) fn reported_or_unknown(reported: Option<Usage>) -> Usage {
    reported.unwrap_or_else(Usage::unknown)
}

/// A token count of a usage object (`0` when absent).
pub(crate) fn count(usage: Option<&Value>, key: &str) -> u64 {
    usage
        .and_then(|u| u.get(key))
        .and_then(Value::as_u64)
        .unwrap_or(0)
}

/// `reason`, or `none` when the provider gave none (for messages).
pub(crate) fn or_none(reason: &str) -> &str {
    if reason.is_empty() { "none" } else { reason }
}

impl std::fmt::Debug for dyn Dialect {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// How far a provider's batch is.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct BatchStatus {
    /// `in_progress` while the provider works on it; `ended` when results can be read;
    /// `expired`, `failed` or `cancelled` when it will not finish (results of the lines
    /// that did may still be read).
    pub state: BatchState,
    /// Lines in the batch.
    pub total: u64,
    /// Lines answered so far.
    pub succeeded: u64,
    /// Lines that failed so far.
    pub failed: u64,
    /// The provider's own status word (`in_progress`, `finalizing`, `ended`, …).
    pub provider_status: String,
}

/// The lifecycle of a batch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BatchState {
    /// Still running.
    InProgress,
    /// Done: every line has a result.
    Ended,
    /// The provider's window (24 h) passed first: unfinished lines expired.
    Expired,
    /// The batch failed as a whole (a bad input file).
    Failed,
    /// Cancelled.
    Cancelled,
}

/// How big one batch may be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BatchLimits {
    /// Lines per batch.
    pub max_lines: usize,
    /// Bytes of request bodies per batch.
    pub max_bytes: usize,
}

/// One line's result as the provider wrote it: the response body it would have sent
/// synchronously, or its error text.
pub(crate) type LineResult = Result<String, String>;

/// A multipart form: its fields, then one file part.
pub(crate) struct Upload<'a> {
    /// `(name, value)` of each field.
    pub fields: &'a [(&'a str, &'a str)],
    /// The file part's file name.
    pub file_name: &'a str,
    /// The file's bytes.
    pub file: Vec<u8>,
}

/// The HTTP calls a batch API needs, done by `batch.rs` with the provider's key and headers.
#[async_trait::async_trait]
pub(crate) trait BatchTransport: Send + Sync {
    /// POSTs a JSON body to `url`; the status and body of the answer.
    async fn post_json(&self, url: &str, body: Vec<u8>) -> Result<(u16, String), String>;
    /// POSTs a multipart form to `url`.
    async fn post_file(&self, url: &str, form: Upload<'_>) -> Result<(u16, String), String>;
    /// GETs `url`.
    async fn get(&self, url: &str) -> Result<(u16, String), String>;
}

/// A provider's batch API (OpenAI Files + Batches, Anthropic Message Batches): submit the
/// exact bodies the synchronous calls would POST, poll, read every line's result.
#[async_trait::async_trait]
pub(crate) trait BatchApi: Send + Sync {
    /// The most lines and request bytes one batch may hold (the provider's documented
    /// limits, with a margin for the envelope): larger submissions are split.
    fn limits(&self) -> BatchLimits;
    /// Submits `(custom_id, request body)` lines; the batch id.
    async fn submit(
        &self,
        at: Remote<'_>,
        lines: &[(String, bytes::Bytes)],
    ) -> Result<String, String>;
    /// The status of batch `id`.
    async fn poll(&self, at: Remote<'_>, id: &str) -> Result<BatchStatus, String>;
    /// Every line's result that exists, by custom id.
    async fn results(
        &self,
        at: Remote<'_>,
        batch: Submitted<'_>,
    ) -> Result<BTreeMap<String, LineResult>, String>;
}

/// Where a batch API's calls go: the transport (with the provider's key and headers) and
/// the synchronous endpoint the batch stands in for.
#[derive(Clone, Copy)]
pub(crate) struct Remote<'a> {
    /// The HTTP calls.
    pub t: &'a dyn BatchTransport,
    /// The endpoint the lines would have been POSTed to one by one.
    pub endpoint: &'a Endpoint,
}

/// A batch the provider holds: its id, and its lines' custom ids in the order they were
/// submitted (for an API that may answer by position only).
#[derive(Clone, Copy)]
pub(crate) struct Submitted<'a> {
    /// The provider's batch id.
    pub id: &'a str,
    /// The lines' custom ids.
    pub custom_ids: &'a [String],
}

/// `(status, body)` as `Ok(body)` for a 2xx, else an error naming the status and text.
pub(crate) fn ok_body(what: &str, reply: (u16, String)) -> Result<String, String> {
    let (status, body) = reply;
    if (200..300).contains(&status) {
        Ok(body)
    } else {
        Err(format!("{what}: HTTP {status}: {}", excerpt(body.trim())))
    }
}
