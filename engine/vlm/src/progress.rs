//! What a terminal spinner shows while a VLM call is in flight: how many calls are waiting
//! and how many retries this process made (process-wide counters; the CLI polls them).

use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

static IN_FLIGHT: AtomicU64 = AtomicU64::new(0);
static RETRIES: AtomicU64 = AtomicU64::new(0);
static LAST_RETRY: Mutex<String> = Mutex::new(String::new());

/// Calls in flight right now.
pub fn in_flight() -> u64 {
    IN_FLIGHT.load(Ordering::Relaxed)
}

/// Retries made by this process so far.
pub fn retries() -> u64 {
    RETRIES.load(Ordering::Relaxed)
}

/// Why the last retry happened (already redacted).
pub fn last_retry() -> String {
    LAST_RETRY.lock().map(|s| s.clone()).unwrap_or_default()
}

pub(crate) fn note_retry(_retry: u32, why: &str) {
    RETRIES.fetch_add(1, Ordering::Relaxed);
    if let Ok(mut s) = LAST_RETRY.lock() {
        *s = why.chars().take(120).collect();
    }
}

/// Counts a call as in flight until dropped.
pub(crate) struct InFlight;

impl InFlight {
    pub(crate) fn start() -> Self {
        IN_FLIGHT.fetch_add(1, Ordering::Relaxed);
        InFlight
    }
}

impl Drop for InFlight {
    fn drop(&mut self) {
        IN_FLIGHT.fetch_sub(1, Ordering::Relaxed);
    }
}
