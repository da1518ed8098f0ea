//! Memory and traces: the long-term memory store with BM25 retrieval ([`memory`]), turning a
//! flagged mistake in a trace into a memory entry ([`add`], `bumble memory add`), the trace
//! journal reader ([`trace`]) and the self-contained `report.html` ([`report`]).
#![deny(missing_docs)]

pub mod add;
pub mod memory;
pub mod report;
pub mod trace;

pub use add::{AddOptions, add_from_trace, add_from_trace_with};
pub use memory::{Hit, LongTermMemory, Lookup};
pub use report::write_report;
pub use trace::{Journal, JournalLine, read_journal};

use std::path::PathBuf;

/// Why a memory or trace operation failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MemoryError {
    /// The trace is unreadable or lacks what was asked for.
    #[error("trace: {0}")]
    Trace(String),
    /// The request itself is wrong (empty answer, unknown stage).
    #[error("{0}")]
    Usage(String),
    /// The lesson template is missing or does not render.
    #[error("lesson prompt: {0}")]
    Template(String),
    /// The VLM failed or gave no lesson.
    #[error("lesson from the VLM: {0}")]
    Vlm(String),
    /// Writing or re-reading the YAML failed.
    #[error("memory entry YAML: {0}")]
    Yaml(String),
    /// A file could not be read or written.
    #[error("{}: {message}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}
