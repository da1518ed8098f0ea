//! Short-term memory: what happened at each step of this trial (subtask, skill, parameters,
//! outcome, failure reason, the image the VLM saw), shown in the stage-1 prompt.
//!
//! Only the last `memory.history_images` steps keep their image in the request; older steps are
//! text, and only the last `memory.history_steps` are shown at all, so the request size stays
//! flat however long a trial runs. Images are the already-encoded parts (shared `Arc` bytes).

use bumble_core::FailureKind;
use bumble_core::vlm::ImagePart;
use serde::Serialize;
use std::collections::BTreeMap;

/// One remembered step.
#[derive(Debug, Clone)]
pub struct StepRecord {
    /// Step number, from 1.
    pub step: u32,
    /// The subtask of stage 1 (None when stage 1 failed).
    pub subtask: Option<String>,
    /// The skill (None when stage 1 failed).
    pub skill: Option<String>,
    /// Parameters: name → (candidate id, explanation).
    pub params: BTreeMap<String, (String, String)>,
    /// Whether the step achieved its call.
    pub success: bool,
    /// Why not.
    pub reason: Option<String>,
    /// Why not, as a code.
    pub failure: Option<FailureKind>,
    /// The (annotated) image the VLM saw at this step.
    pub image: Option<ImagePart>,
}

/// A history entry as the stage-1 template sees it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HistoryItem {
    /// Step number.
    pub step: u32,
    /// Subtask (`none` when stage 1 failed).
    pub subtask: Option<String>,
    /// Skill.
    pub skill: Option<String>,
    /// name → `id (explanation)`.
    pub params: BTreeMap<String, String>,
    /// Outcome.
    pub success: bool,
    /// Failure reason.
    pub reason: Option<String>,
    /// The caption of this step's attached image, when it is attached.
    pub image: Option<String>,
}

/// The memory of one trial.
#[derive(Debug, Clone, Default)]
pub struct ShortTermMemory {
    records: Vec<StepRecord>,
}

/// What the stage-1 prompt gets from memory.
#[derive(Debug, Clone, Default)]
pub struct HistoryView {
    /// The steps shown, oldest first.
    pub items: Vec<HistoryItem>,
    /// How many older steps are not shown.
    pub omitted: usize,
    /// The images attached, with their captions, oldest first.
    pub images: Vec<(String, ImagePart)>,
}

/// The caption of a history image (also written in the history item that refers to it).
pub fn history_caption(step: u32) -> String {
    format!("image of step {step}")
}

impl ShortTermMemory {
    /// An empty memory.
    pub fn new() -> Self {
        Self::default()
    }

    /// Remembers a step.
    pub fn push(&mut self, record: StepRecord) {
        self.records.push(record);
    }

    /// Every step remembered, oldest first.
    pub fn records(&self) -> &[StepRecord] {
        &self.records
    }

    /// The last `max_steps` steps, the last `max_images` of them with their image.
    pub fn view(&self, max_steps: usize, max_images: usize) -> HistoryView {
        let start = self.records.len().saturating_sub(max_steps);
        let image_from = self.records.len().saturating_sub(max_images);
        let mut view = HistoryView {
            omitted: start,
            ..HistoryView::default()
        };
        for (i, r) in self.records.iter().enumerate().skip(start) {
            let caption = match (&r.image, i >= image_from) {
                (Some(img), true) => {
                    let c = history_caption(r.step);
                    view.images.push((c.clone(), img.clone()));
                    Some(c)
                }
                _ => None,
            };
            view.items.push(HistoryItem {
                step: r.step,
                subtask: r.subtask.clone(),
                skill: r.skill.clone(),
                params: r
                    .params
                    .iter()
                    .map(|(k, (id, ex))| (k.clone(), format!("{id} ({ex})")))
                    .collect(),
                success: r.success,
                reason: r.reason.clone(),
                image: caption,
            });
        }
        view
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bumble_core::vlm::ImageMime;
    use std::sync::Arc;

    #[test]
    fn view_bounds_steps_and_images() {
        let mut m = ShortTermMemory::new();
        let part = ImagePart {
            mime: ImageMime::Png,
            data: Arc::new(vec![1, 2, 3]),
            width_px: 1,
            height_px: 1,
            trace_path: None,
        };
        for step in 1..=10 {
            m.push(StepRecord {
                step,
                subtask: Some(format!("sub {step}")),
                skill: Some("move_base".into()),
                params: BTreeMap::from([("direction".into(), ("left".into(), "move left".into()))]),
                success: step % 2 == 0,
                reason: (step % 2 == 1).then(|| "blocked".into()),
                failure: None,
                image: Some(part.clone()),
            });
        }
        let v = m.view(5, 3);
        assert_eq!(v.omitted, 5);
        assert_eq!(
            v.items.iter().map(|i| i.step).collect::<Vec<_>>(),
            vec![6, 7, 8, 9, 10]
        );
        assert_eq!(
            v.images.iter().map(|(c, _)| c.as_str()).collect::<Vec<_>>(),
            vec!["image of step 8", "image of step 9", "image of step 10"]
        );
        assert_eq!(v.items[0].image, None);
        assert_eq!(v.items[4].params["direction"], "left (move left)");
        // Shared bytes: no copy of the encoded image.
        assert!(Arc::ptr_eq(&v.images[0].1.data, &part.data));
    }
}
