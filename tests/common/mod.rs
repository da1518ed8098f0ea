//! What the end-to-end tests of the binary share: the binary run from the repository root,
//! the repository root (the shipped bundle), a trace's journal, and a folder copy.
#![allow(dead_code)]

use std::path::Path;
use std::process::Command;

/// The `bumble` binary, run from the repository root (the shipped bundle).
pub fn bumble() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_bumble"));
    c.current_dir(root());
    c
}

/// The repository root.
pub fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A trace folder's `journal.jsonl`, one JSON value per line.
pub fn journal(dir: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join("journal.jsonl"))
        .expect("journal.jsonl")
        .lines()
        .map(|l| serde_json::from_str(l).expect("every journal line is JSON"))
        .collect()
}

/// Copies the folder `from` into `to` (created), recursively.
pub fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("mkdir");
    for e in std::fs::read_dir(from).expect("read_dir").flatten() {
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).expect("copy");
        }
    }
}
