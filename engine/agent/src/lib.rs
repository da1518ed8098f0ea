//! bumble's decision loop (paper §III-B): one generic, bundle-driven loop that observes,
//! perceives, asks the VLM for a subtask and a skill (stage 1), then for each of the skill's
//! parameters (stage 2, candidates from a [`generators`] generator), guards the call, executes
//! it through the robot backend and remembers the outcome before the next step.
//!
//! Nothing here knows a skill by name: skills, their parameter generators, guards and executor
//! bindings come from `skills.d/`, prompts from `prompts.d/`. Adding a skill that reuses the
//! built-in generators and primitives is a YAML file.
//!
//! Module map: [`settings`] (variants resolved), [`prompt`] (templates and their contexts),
//! [`answer`] (answer schemas, extraction, validation), [`generators`] (candidates + overlays),
//! [`guards`], [`executor`] (primitive calls from bindings), [`memory`] (short-term memory),
//! [`journal`] (the trace folder), [`operator`] (approve / veto before a call runs), [`images`] (encode once), [`trial`] (the loop itself).
#![deny(missing_docs)]

pub mod answer;
pub mod capture;
pub mod executor;
pub mod generators;
pub mod guards;
pub mod images;
pub mod journal;
pub mod jpeg;
pub mod memory;
pub mod operator;
pub mod prompt;
pub mod settings;
pub mod trial;

pub use journal::{compare_decisions, compare_decisions_prefix};
pub use operator::{Operator, Recorded, Review, Ruling, Verdict};
pub use settings::Settings;
pub use trial::{EndReason, StepEvent, Stepper, TrialParts, TrialResult, TrialSpec, run_trial};
