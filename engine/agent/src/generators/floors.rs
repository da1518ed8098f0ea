//! `floors`: the floors of the building, as a target floor (ids are the floor numbers).

use super::{Binding, Candidate, GenContext, Generated};
use serde_json::json;
use std::sync::Arc;

/// Runs the generator.
pub fn generate(ctx: &mut GenContext<'_>) -> Result<Generated, String> {
    let current = ctx.obs.state.floor;
    let candidates: Vec<Candidate> = ctx
        .world
        .floors()
        .map(|f| {
            let mut explanation = format!("floor {}", f.id);
            if let Some(n) = &f.name {
                explanation.push_str(&format!(" ({n})"));
            }
            if f.id == current {
                explanation.push_str(", the current floor");
            }
            Candidate {
                id: f.id.to_string(),
                explanation,
                payload: json!({"floor": f.id}),
                distance_m: None,
                feasible: true,
                binding: Binding::Floor(f.id),
            }
        })
        .collect();
    if candidates.is_empty() {
        return Err(format!("building `{}` has no floors", ctx.world.name()));
    }
    Ok(Generated {
        candidates,
        image: Arc::new(ctx.image.clone()),
        free_text: false,
        image_static: false,
    })
}
