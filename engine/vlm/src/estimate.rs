//! What a request will cost before it is sent: its tokens — text with OpenAI's `o200k_base`
//! tokenizer (exact for GPT-4o, GPT-4.1 and GPT-5 text; an estimate for Claude and Gemini,
//! whose tokenizers are not public), images by each provider's documented rule — and what a
//! run of such requests costs at `vlm.prices` with and without the provider's prompt cache
//! and at the batch price. `bumble run --dry-run` and `bumble eval --dry-run` price an
//! oracle pass with it; the prompt-cache benchmark's fake server counts with it.
//!
//! The cache is simulated the way each provider documents it: OpenAI caches a prompt's
//! shared prefix automatically once the prompt has 1,024 tokens, in steps of 128; Anthropic
//! caches up to a `cache_control` breakpoint when the block has the model's minimum (1,024
//! tokens for Sonnet and Opus, 2,048 for Haiku), writing it the first time (at the write
//! price) and reading it after; Gemini caches a shared prefix implicitly from 1,024 tokens
//! (2.5 Flash; 4,096 for Pro models). The prefix is the request's static part — the answer
//! schema, the system prompt and the text before its cache break — and a request hits when
//! an earlier one had the same prefix (caches are assumed warm for the whole run: they live
//! five minutes or more and each hit renews them).

use bumble_bundle::model::Price;
use bumble_core::vlm::{Part, Role, Usage, VlmRequest};
use serde::Serialize;
use std::collections::BTreeSet;
use std::sync::OnceLock;

fn bpe() -> Option<&'static tiktoken_rs::CoreBPE> {
    static BPE: OnceLock<Option<tiktoken_rs::CoreBPE>> = OnceLock::new();
    BPE.get_or_init(|| tiktoken_rs::o200k_base().ok()).as_ref()
}

/// The tokens of `text` (`o200k_base`; about 4 characters a token if the tokenizer could not
/// be built).
pub fn text_tokens(text: &str) -> u64 {
    match bpe() {
        Some(b) => b.encode_ordinary(text).len() as u64,
        None => (text.len() as u64).div_ceil(4),
    }
}

/// The input tokens of one image of `width_px` × `height_px` for `provider` (`detail` is
/// OpenAI's image detail: `low`, `high` or `auto`, counted as `high`).
pub fn image_tokens(provider: &str, width_px: u32, height_px: u32, detail: &str) -> u64 {
    let (w, h) = (f64::from(width_px.max(1)), f64::from(height_px.max(1)));
    match provider {
        // OpenAI's vision guide: fit 2048×2048, then the short side to 768, 170 a 512-px
        // tile plus 85; `low` is 85
        "openai" => {
            if detail == "low" {
                return 85;
            }
            let s = (2048.0 / w.max(h)).min(1.0);
            let (w, h) = (w * s, h * s);
            let s = (768.0 / w.min(h)).min(1.0);
            let (w, h) = (w * s, h * s);
            let tiles = (w / 512.0).ceil() * (h / 512.0).ceil();
            170 * tiles as u64 + 85
        }
        // Anthropic's vision guide: about w × h / 750 after fitting 1,568 px on the long side
        "anthropic" => {
            let s = (1568.0 / w.max(h)).min(1.0);
            ((w * s) * (h * s) / 750.0).ceil() as u64
        }
        // Gemini: 258 up to 384 px both ways, else 258 per 768 × 768 tile
        _ => {
            if w <= 384.0 && h <= 384.0 {
                258
            } else {
                258 * ((w / 768.0).ceil() * (h / 768.0).ceil()) as u64
            }
        }
    }
}

/// Anthropic's system prompt for a forced tool (the answer schema is one), per its tool-use
/// documentation.
const ANTHROPIC_TOOL_PROMPT_TOKENS: u64 = 313;
/// Tokens of the message framing per message (role markers), per OpenAI's counting guide.
const PER_MESSAGE_TOKENS: u64 = 4;

/// The tokens of one request as a provider would count its input.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct RequestTokens {
    /// All input tokens (text, images, schema, framing).
    pub input: u64,
    /// Of those, the images'.
    pub images: u64,
    /// Of those, the static prefix: the schema, the system messages and the text up to the
    /// first cache break (0 when the request marks none).
    pub static_prefix: u64,
    /// A hash of the static prefix's content (equal prefixes, equal hashes).
    #[serde(skip)]
    pub prefix_hash: u64,
    /// Hashes of the request's first `1024 + 128 k` tokens (k = 0, 1, …), for caches that
    /// reuse any shared prefix (OpenAI, Gemini): `(length, hash)`.
    #[serde(skip)]
    pub blocks: Vec<(u64, u64)>,
}

/// The first block length hashed, and the step between block lengths.
const BLOCK_START: u64 = 1024;
const BLOCK_STEP: u64 = 128;

fn fnv(h: &mut u64, bytes: &[u8]) {
    for b in bytes {
        *h = (*h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3);
    }
}

/// Counts `request` for `provider` (`openai`, `anthropic`, `gemini`); `detail` is OpenAI's
/// image detail.
pub fn count_request(provider: &str, request: &VlmRequest, detail: &str) -> RequestTokens {
    let mut t = RequestTokens::default();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    // the request as a stream of token ids (images and framing as stand-in ids), hashed at
    // the block lengths a prefix cache matches on
    let mut stream = Stream::default();
    let schema = if request.schema.is_null() {
        0
    } else {
        let text = request.schema.to_string();
        fnv(&mut h, text.as_bytes());
        stream.text(&text)
            + if provider == "anthropic" {
                stream.filler(0x7001, ANTHROPIC_TOOL_PROMPT_TOKENS)
            } else {
                0
            }
    };
    t.input += schema;
    // the prefix ends at the first cache break; without one, after the system messages
    let has_break = request
        .messages
        .iter()
        .any(|m| m.parts.iter().any(|p| matches!(p, Part::CacheBreak)));
    let mut in_prefix = true;
    let mut prefix = schema;
    for m in &request.messages {
        if !has_break && m.role != Role::System {
            in_prefix = false;
        }
        t.input += stream.filler(0x7100 + m.role as u64, PER_MESSAGE_TOKENS);
        if in_prefix {
            prefix += PER_MESSAGE_TOKENS;
        }
        for p in &m.parts {
            let n = match p {
                Part::Text { text } => {
                    if in_prefix {
                        fnv(&mut h, text.as_bytes());
                    }
                    stream.text(text)
                }
                Part::Image(img) => {
                    if in_prefix {
                        fnv(&mut h, &img.data);
                    }
                    let n = image_tokens(provider, img.width_px, img.height_px, detail);
                    let mut ih: u64 = 0xcbf2_9ce4_8422_2325;
                    fnv(&mut ih, &img.data);
                    stream.filler(ih, n);
                    t.images += n;
                    n
                }
                Part::CacheBreak => {
                    in_prefix = false;
                    0
                }
            };
            t.input += n;
            if in_prefix {
                prefix += n;
            }
        }
    }
    t.static_prefix = prefix;
    t.blocks = stream.blocks;
    t.prefix_hash = h;
    t
}

/// A request's tokens as they stream in, hashed at each block length.
#[derive(Default)]
struct Stream {
    len: u64,
    hash: u64,
    blocks: Vec<(u64, u64)>,
}

impl Stream {
    fn push(&mut self, id: u64) {
        if self.len == 0 {
            self.hash = 0xcbf2_9ce4_8422_2325;
        }
        fnv(&mut self.hash, &id.to_le_bytes());
        self.len += 1;
        if self.len >= BLOCK_START && (self.len - BLOCK_START).is_multiple_of(BLOCK_STEP) {
            self.blocks.push((self.len, self.hash));
        }
    }

    /// Text's tokens; how many.
    fn text(&mut self, text: &str) -> u64 {
        match bpe() {
            Some(b) => {
                let ids = b.encode_ordinary(text);
                for id in &ids {
                    self.push(u64::from(*id));
                }
                ids.len() as u64
            }
            None => {
                let n = text_tokens(text);
                for (i, chunk) in text.as_bytes().chunks(4).enumerate() {
                    let mut h = i as u64;
                    fnv(&mut h, chunk);
                    self.push(h);
                }
                n
            }
        }
    }

    /// `n` stand-in tokens of something that is not text (an image, framing); `n`.
    fn filler(&mut self, id: u64, n: u64) -> u64 {
        for i in 0..n {
            self.push(id ^ (i << 40) ^ 0x5eed);
        }
        n
    }
}

/// How a provider's prompt cache works (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct CacheRule {
    /// Prefixes shorter than this are not cached.
    pub min_tokens: u64,
    /// Cached lengths are the minimum plus whole steps of this (OpenAI: 128; 1: any length).
    pub step_tokens: u64,
    /// The first request writes the cache at the write price (Anthropic breakpoints).
    pub writes: bool,
    /// Any shared prefix is reused, not only the one up to a cache break (OpenAI, Gemini:
    /// matched in blocks of 128 tokens from the minimum on).
    pub any_prefix: bool,
}

/// The cache rule of `provider`'s `model`.
pub fn cache_rule(provider: &str, model: &str) -> CacheRule {
    match provider {
        "openai" => CacheRule {
            min_tokens: 1024,
            step_tokens: BLOCK_STEP,
            writes: false,
            any_prefix: true,
        },
        "anthropic" => CacheRule {
            min_tokens: if model.contains("haiku") { 2048 } else { 1024 },
            step_tokens: 1,
            writes: true,
            any_prefix: false,
        },
        _ => CacheRule {
            min_tokens: if model.contains("pro") { 4096 } else { 1024 },
            step_tokens: BLOCK_STEP,
            writes: false,
            any_prefix: true,
        },
    }
}

impl CacheRule {
    /// The part of a `prefix`-token static prefix the cache can hold (0: too short).
    pub fn cacheable(&self, prefix: u64) -> u64 {
        if prefix < self.min_tokens {
            0
        } else {
            self.min_tokens + (prefix - self.min_tokens) / self.step_tokens * self.step_tokens
        }
    }
}

/// The prompt cache of one provider and model over a run: which prefixes it holds.
#[derive(Debug, Clone)]
pub struct CacheSim {
    rule: CacheRule,
    seen: BTreeSet<u64>,
    blocks: BTreeSet<(u64, u64)>,
}

impl CacheSim {
    /// An empty cache.
    pub fn new(rule: CacheRule) -> Self {
        CacheSim {
            rule,
            seen: BTreeSet::new(),
            blocks: BTreeSet::new(),
        }
    }

    /// The usage a request of `tokens` input and `output` output tokens reports, the cache
    /// applied. A cache that reuses any prefix (OpenAI, Gemini) reads the longest block of
    /// the request an earlier request began with, and holds this request's blocks after;
    /// one with breakpoints (Anthropic) reads the static prefix when it was written before,
    /// and writes it otherwise (when it is long enough).
    pub fn usage(&mut self, tokens: &RequestTokens, output: u64) -> Usage {
        let mut u = Usage {
            input_tokens: tokens.input,
            output_tokens: output,
            ..Usage::default()
        };
        if self.rule.any_prefix {
            u.cached_input_tokens = tokens
                .blocks
                .iter()
                .filter(|b| b.0 >= self.rule.min_tokens && self.blocks.contains(b))
                .map(|b| b.0)
                .max()
                .unwrap_or(0);
            self.blocks.extend(tokens.blocks.iter().copied());
            return u;
        }
        let cacheable = self.rule.cacheable(tokens.static_prefix);
        if cacheable > 0 {
            if self.seen.insert(tokens.prefix_hash) {
                if self.rule.writes {
                    u.cache_write_input_tokens = cacheable;
                }
            } else {
                u.cached_input_tokens = cacheable;
            }
        }
        u
    }
}

/// What a run of requests costs, estimated: the sums of its tokens and its cost four ways.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Estimate {
    /// Questions asked.
    pub questions: u64,
    /// Input tokens.
    pub input_tokens: u64,
    /// Of those, images'.
    pub image_tokens: u64,
    /// Of those, read from the prompt cache (caching on).
    pub cached_input_tokens: u64,
    /// Of those, written to it (Anthropic).
    pub cache_write_input_tokens: u64,
    /// Output tokens (estimated: see `bumble_eval::dry_run`).
    pub output_tokens: u64,
    /// Every input token at the input price (`None`: no price for the model).
    pub cost_usd: Option<f64>,
    /// With the provider's prompt cache.
    pub cost_cached_usd: Option<f64>,
    /// Through the batch API (at its fraction of the price), no cache.
    pub cost_batch_usd: Option<f64>,
    /// Through the batch API with the cache.
    pub cost_batch_cached_usd: Option<f64>,
}

/// Sums requests into an [`Estimate`] for one provider, model and price.
#[derive(Debug, Clone)]
pub struct Estimator {
    provider: String,
    detail: String,
    price: Option<Price>,
    cache: CacheSim,
    /// The running estimate.
    pub estimate: Estimate,
    plain: Usage,
    cached: Usage,
}

fn add(sum: &mut Usage, u: &Usage) {
    sum.input_tokens += u.input_tokens;
    sum.output_tokens += u.output_tokens;
    sum.cached_input_tokens += u.cached_input_tokens;
    sum.cache_write_input_tokens += u.cache_write_input_tokens;
}

impl Estimator {
    /// An estimator for `provider`'s `model` at `price` (`None`: costs unknown); `detail`
    /// is OpenAI's image detail.
    pub fn new(provider: &str, model: &str, price: Option<Price>, detail: &str) -> Self {
        Estimator {
            provider: provider.to_string(),
            detail: detail.to_string(),
            price,
            cache: CacheSim::new(cache_rule(provider, model)),
            estimate: Estimate::default(),
            plain: Usage::default(),
            cached: Usage::default(),
        }
    }

    /// Adds one request whose answer is `output_tokens` long; its tokens.
    pub fn add(&mut self, request: &VlmRequest, output_tokens: u64) -> RequestTokens {
        let t = count_request(&self.provider, request, &self.detail);
        let t2 = t.clone();
        let e = &mut self.estimate;
        e.questions += 1;
        e.input_tokens += t.input;
        e.image_tokens += t.images;
        e.output_tokens += output_tokens;
        let cached = self.cache.usage(&t2, output_tokens);
        e.cached_input_tokens += cached.cached_input_tokens;
        e.cache_write_input_tokens += cached.cache_write_input_tokens;
        add(
            &mut self.plain,
            &Usage {
                input_tokens: t.input,
                output_tokens,
                ..Usage::default()
            },
        );
        add(&mut self.cached, &cached);
        if let Some(p) = &self.price {
            let batch = |u: &Usage| Usage { batch: true, ..*u };
            e.cost_usd = Some(crate::cost_usd(p, &self.plain));
            e.cost_cached_usd = Some(crate::cost_usd(p, &self.cached));
            e.cost_batch_usd = Some(crate::cost_usd(p, &batch(&self.plain)));
            e.cost_batch_cached_usd = Some(crate::cost_usd(p, &batch(&self.cached)));
        }
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_rules_match_the_providers_examples() {
        // OpenAI's guide: 1024 × 1024 high is 765 tokens, 2048 × 4096 is 1105, low is 85
        assert_eq!(image_tokens("openai", 1024, 1024, "high"), 765);
        assert_eq!(image_tokens("openai", 2048, 4096, "auto"), 1105);
        assert_eq!(image_tokens("openai", 4096, 8192, "low"), 85);
        // Anthropic's guide: 1092 × 1092 is about 1,590 tokens
        assert_eq!(image_tokens("anthropic", 1092, 1092, "auto"), 1590);
        // Gemini: small images 258, a 1024 × 768 one two tiles
        assert_eq!(image_tokens("gemini", 300, 200, "auto"), 258);
        assert_eq!(image_tokens("gemini", 1024, 768, "auto"), 516);
    }

    #[test]
    fn text_is_counted_with_o200k() {
        assert_eq!(text_tokens(""), 0);
        assert_eq!(text_tokens("hello world"), 2);
    }

    #[test]
    fn the_cache_reads_a_prefix_it_has_seen_in_the_providers_steps() {
        let t = RequestTokens {
            input: 3000,
            images: 0,
            static_prefix: 1300,
            prefix_hash: 7,
            blocks: vec![(1024, 1), (1152, 2), (1280, 3), (1408, 4)],
        };
        let mut openai = CacheSim::new(cache_rule("openai", "gpt-4o"));
        assert_eq!(openai.usage(&t, 10).cached_input_tokens, 0);
        assert_eq!(openai.usage(&t, 10).cached_input_tokens, 1408);
        // a request sharing the first 1,152 tokens (its later blocks differ)
        let other = RequestTokens {
            blocks: vec![(1024, 1), (1152, 2), (1280, 99)],
            ..t.clone()
        };
        assert_eq!(openai.usage(&other, 10).cached_input_tokens, 1152);
        let mut claude = CacheSim::new(cache_rule("anthropic", "claude-sonnet-4-5"));
        assert_eq!(claude.usage(&t, 10).cache_write_input_tokens, 1300);
        assert_eq!(claude.usage(&t, 10).cached_input_tokens, 1300);
        let mut haiku = CacheSim::new(cache_rule("anthropic", "claude-haiku-4-5"));
        haiku.usage(&t, 10);
        assert_eq!(haiku.usage(&t, 10).cached_input_tokens, 0, "under 2,048");
    }
}
