//! The `bumble` binary as a library, so end-to-end tests can run commands in-process.
//! `cli` parses the command line (clap) and dispatches to one module per command.

pub mod cli;
pub mod commands;
pub mod term;
