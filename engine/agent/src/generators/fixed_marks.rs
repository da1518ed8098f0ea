//! `fixed_marks {marks}`: marks at fixed image positions (OpenDoor's `left` / `right`).

use super::{Binding, Candidate, GenContext, Generated};
use bumble_bundle::model::Parameter;
use bumble_perception::fixed_mark;
use serde_json::json;

/// Runs the generator.
pub fn generate(param: &Parameter, ctx: &mut GenContext<'_>) -> Result<Generated, String> {
    let marks = param.marks.as_deref().unwrap_or_default();
    if marks.is_empty() {
        return Err("a fixed_marks parameter needs at least one mark".into());
    }
    let mut image = ctx.image.clone();
    let candidates = marks
        .iter()
        .map(|m| {
            fixed_mark(&mut image, m.x_frac, m.y_frac, &m.id);
            Candidate {
                id: m.id.clone(),
                explanation: m.explanation.clone(),
                payload: json!({"id": m.id}),
                distance_m: None,
                feasible: true,
                binding: Binding::Mark(m.id.clone()),
            }
        })
        .collect();
    Ok(Generated {
        candidates,
        image,
        free_text: false,
    })
}
