//! The `bumble` command-line tool.
fn main() {}
