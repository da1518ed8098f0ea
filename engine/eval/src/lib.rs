//! bumble's evaluation harness (`bumble eval`, `bumble dataset`, `bumble memory collect`): the
//! paper's evaluation from one command.
//!
//! A suite (`evals.d/<name>.yaml`, typed in [`bumble_bundle::suite`]) expands into trials
//! ([`plan`]); [`runner`] runs them N at a time on the simulator, each decider wrapped in a
//! [`decider::Shadow`] whose oracle labels every decision without acting; [`analysis`] turns
//! the labels and the journal into a failure category and the first wrong step;
//! [`results`] appends one line per finished trial (resume reads it back); [`stats`] writes
//! Table I with 95 % Wilson intervals; [`html`] the self-contained report; [`progress`] the
//! progress bar or plain lines. [`dataset`] builds and evaluates the offline skill dataset and
//! collects long-term memory from its mistakes. [`words`] grades free-text (`no_som`) answers
//! by the segment they resolve to, for the shadow and the dataset alike.
#![deny(missing_docs)]

pub mod analysis;
pub mod batch;
pub mod dataset;
pub mod decider;
pub mod dry_run;
pub mod html;
pub mod plan;
pub mod progress;
pub mod results;
pub mod runner;
pub mod stats;
pub mod words;

pub use decider::DeciderSpec;
pub use plan::{Overrides, TrialPlan, expand};
pub use runner::{EvalOutcome, EvalPlan, RunOptions, run};
