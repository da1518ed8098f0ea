//! A cancellation handle shared by every call of a run: the CLI triggers it on Ctrl-C and
//! every in-flight `complete` returns [`VlmError::Cancelled`](bumble_core::vlm::VlmError)
//! promptly (waits for a permit, HTTP requests and backoff sleeps all race against it).

use std::sync::{Arc, Mutex};
use tokio::sync::watch;

/// A clonable cancellation flag; all clones see the same state.
#[derive(Debug, Clone)]
pub struct Cancel {
    flag: Arc<watch::Sender<bool>>,
    reason: Arc<Mutex<Option<String>>>,
}

impl Default for Cancel {
    fn default() -> Self {
        Self::new()
    }
}

impl Cancel {
    /// A handle that is not cancelled.
    pub fn new() -> Self {
        let (tx, _rx) = watch::channel(false);
        Self {
            flag: Arc::new(tx),
            reason: Arc::new(Mutex::new(None)),
        }
    }

    /// Cancels every call using this handle (idempotent).
    pub fn cancel(&self) {
        self.flag.send_replace(true);
    }

    /// Cancels, saying why (`interrupted (Ctrl-C)`, `terminated (SIGTERM)`); the first reason
    /// given is kept.
    pub fn cancel_because(&self, reason: &str) {
        if let Ok(mut r) = self.reason.lock()
            && r.is_none()
        {
            *r = Some(reason.to_string());
        }
        self.cancel();
    }

    /// Why the handle was cancelled (`cancelled (Ctrl-C)` when no reason was given).
    pub fn reason(&self) -> String {
        self.reason
            .lock()
            .ok()
            .and_then(|r| r.clone())
            .unwrap_or_else(|| "cancelled (Ctrl-C)".to_string())
    }

    /// True once [`Cancel::cancel`] was called.
    pub fn is_cancelled(&self) -> bool {
        *self.flag.borrow()
    }

    /// Resolves when the handle is cancelled (immediately if it already is).
    pub async fn cancelled(&self) {
        let mut rx = self.flag.subscribe();
        // The sender lives as long as `self`, so `wait_for` cannot fail while we wait.
        let _ = rx.wait_for(|cancelled| *cancelled).await;
    }

    /// Spawns a task that cancels this handle on the first Ctrl-C (needs a tokio runtime).
    pub fn cancel_on_ctrl_c(&self) -> tokio::task::JoinHandle<()> {
        let this = self.clone();
        tokio::spawn(async move {
            if tokio::signal::ctrl_c().await.is_ok() {
                tracing::warn!("Ctrl-C: cancelling VLM calls in flight");
                this.cancel_because("interrupted (Ctrl-C)");
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn cancel_wakes_waiters_and_sticks() {
        let cancel = Cancel::new();
        assert!(!cancel.is_cancelled());
        let waiter = {
            let c = cancel.clone();
            tokio::spawn(async move { c.cancelled().await })
        };
        cancel.cancel();
        waiter.await.expect("waiter");
        assert!(cancel.is_cancelled());
        // Already cancelled: resolves at once.
        cancel.cancelled().await;
    }
}
