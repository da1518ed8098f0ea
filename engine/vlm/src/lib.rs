//! VLM providers for bumble, all behind [`bumble_core::vlm::VlmProvider`].
//!
//! A [`VlmSpec`] (`openai:gpt-4o`, `openai:qwen2-vl@http://127.0.0.1:8000/v1`,
//! `anthropic:claude-sonnet-4-5`, `gemini:gemini-2.5-flash`, `replay:runs/t1`, `oracle`) names
//! the decider; [`build_provider`] turns it plus the `vlm:` settings of `bumble.yaml` into a
//! provider. Each HTTP provider is a dialect (`providers/`, one file each, listed in
//! [`providers::names`]) over one machinery ([`http`]): images re-encoded with the
//! right MIME type, the answer's JSON schema sent as each API takes it (with a remembered
//! fallback to JSON-in-text when a server rejects schemas), timeouts, retries with backoff
//! and `Retry-After`, a process-wide concurrency limit and Ctrl-C cancellation. Keys come only
//! from environment variables and never appear in errors, logs or `Debug` output.
//! [`Ledger`] turns the responses of a run into a cost/latency summary.

#![deny(missing_docs)]

pub mod batch;
#[cfg(feature = "test-server")]
pub mod batch_server;
mod cancel;
mod context;
mod dialect;
mod dry_run;
pub mod estimate;
#[cfg(feature = "test-server")]
pub mod fault_server;
mod http;
mod images;
mod json;
mod ledger;
mod pacer;
pub mod progress;
pub mod providers;
mod replay;
#[cfg(feature = "test-server")]
mod serving;
mod spec;
#[cfg(feature = "test-server")]
pub mod test_server;
mod wire;

pub use cancel::Cancel;
pub use context::{
    DEFAULT_KEY_VARIABLES, EnvLookup, Pacer, ProviderContext, build_provider,
    register_configured_secrets,
};
pub use dry_run::DryRun;
pub use json::extract_json;
pub use ledger::{Ledger, LedgerSummary, Metered, ModelSummary, cost_usd, price_of};
pub use providers::to_gemini_schema;
pub use replay::{ReplayProvider, ResumeProvider};
pub use spec::VlmSpec;
