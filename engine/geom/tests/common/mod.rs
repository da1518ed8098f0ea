//! Shared test helpers.
#![allow(dead_code)]
use std::path::PathBuf;

/// The shared real-maps folder (../../../shared/maps from this crate), or a clear failure.
pub fn maps_dir() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/maps");
    assert!(
        dir.is_dir(),
        "real ROS maps not found at {}: clone the repo with a copy of shared/ beside it (same layout as /work/main and /work/shared)",
        dir.display()
    );
    dir
}
