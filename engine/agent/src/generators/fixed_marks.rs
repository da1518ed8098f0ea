//! `fixed_marks {marks}`: marks at fixed image positions (OpenDoor's `left` / `right`).

use super::{Binding, Candidate, GenContext, Generated};
use bumble_bundle::model::FixedMark;
use bumble_perception::fixed_mark;
use serde_json::json;

/// Runs the generator.
pub fn generate(marks: &[FixedMark], ctx: &mut GenContext<'_>) -> Result<Generated, String> {
    if marks.is_empty() {
        return Err("a fixed_marks parameter needs at least one mark".into());
    }
    let text = super::segments::text_mask(ctx.step);
    let mut image = ctx.image.clone();
    // printed text stays visible under the arrows and their labels
    let guard = bumble_perception::TextGuard::save(&image, text.as_deref());
    let size = image.dimensions();
    let candidates = marks
        .iter()
        .map(|m| {
            let rect = fixed_mark(&mut image, m.x_frac, m.y_frac, &m.id);
            let mut c = Candidate {
                id: m.id.clone(),
                explanation: m.explanation.clone(),
                payload: json!({"id": m.id}),
                distance_m: None,
                feasible: true,
                binding: Binding::Mark(m.id.clone()),
            };
            c.mark_rect(&rect, size);
            c
        })
        .collect();
    Ok(Generated::drawn(candidates, image, &guard))
}
