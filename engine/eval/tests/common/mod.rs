//! Deciders the evaluation tests put behind the loop (real `VlmProvider`s answering from the
//! simulator, as the oracle does).

use bumble_core::vlm::{Query, VlmError, VlmProvider, VlmRequest, VlmResponse};
use bumble_eval::runner::{DeciderHook, HookFuture};
use serde_json::Value;
use std::sync::Arc;

/// Answers like the oracle, except that every object it names in words (no Set-of-Mark) is
/// another thing in view than the oracle's: a wrong description.
pub struct WrongWords {
    pub oracle: bumble_sim::Oracle,
    pub handle: bumble_sim::SimHandle,
}

impl WrongWords {
    /// The category of a visible object the oracle's `right` words do not find first (words
    /// that find nothing when no such object is in view).
    fn other_words(&self, right: &str) -> String {
        let sim = self.handle.lock();
        let Some(seq) = sim.latest_frame().map(|f| f.seq) else {
            return "purple elephant".into();
        };
        let top = |words: &str| {
            sim.segments_with_instances(seq, words)
                .ok()
                .and_then(|found| found.first().map(|s| s.0))
        };
        let meant = top(right);
        let in_view = sim
            .segments_with_instances(seq, "all objects")
            .unwrap_or_default();
        for (instance, _) in in_view {
            let Some(o) = sim.objects.iter().find(|o| o.instance == instance) else {
                continue;
            };
            let words = o.category.replace('_', " ");
            let found = top(&words);
            if found.is_some() && found != meant {
                return words;
            }
        }
        "purple elephant".into()
    }
}

#[async_trait::async_trait]
impl VlmProvider for WrongWords {
    fn label(&self) -> String {
        "wrong words".into()
    }

    async fn complete(&self, request: &VlmRequest) -> Result<VlmResponse, VlmError> {
        let mut r = self.oracle.complete(request).await?;
        if let Query::Parameter {
            parameter,
            generator,
            candidates,
            ..
        } = &request.query
            && generator == "segments"
            && candidates.is_empty()
            && let Some(Value::Object(m)) = r.json.as_mut()
        {
            let right = m
                .get(parameter)
                .and_then(Value::as_str)
                .unwrap_or_default()
                .to_string();
            let wrong = self.other_words(&right);
            m.insert(parameter.clone(), Value::String(wrong));
            r.text = Value::Object(m.clone()).to_string();
        }
        Ok(r)
    }
}

/// Each trial's decider is a [`WrongWords`] over its acting oracle.
pub fn wrong_words_hook() -> DeciderHook {
    Arc::new(|_plan, oracle, handle| -> HookFuture {
        Box::pin(async move {
            let d: Arc<dyn VlmProvider> = Arc::new(WrongWords { oracle, handle });
            Ok(d)
        })
    })
}

/// Each trial's decider is its acting oracle itself (so a second oracle shadows it).
#[allow(dead_code, reason = "each test crate uses its own part of this module")]
pub fn oracle_hook() -> DeciderHook {
    Arc::new(|_plan, oracle, _handle| -> HookFuture {
        Box::pin(async move {
            let d: Arc<dyn VlmProvider> = Arc::new(oracle);
            Ok(d)
        })
    })
}
