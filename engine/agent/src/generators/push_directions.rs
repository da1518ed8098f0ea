//! `push_directions {of, step_m, directions}` (PushObjOnGround's second question): where the
//! object chosen for parameter `of` ends up after a push of `step_m`, drawn as arrows from the
//! object's centroid. Directions are in the robot's frame: `forward` is away from the robot
//! (along the line from the base to the object), `left` / `right` perpendicular to it. An end
//! point off the free space of the floor map is flagged infeasible and drawn crossed.

use super::{Binding, Candidate, GenContext, Generated};
use bumble_bundle::spec::Direction;
use bumble_geom::nalgebra::Point3;
use bumble_perception::{ArrowStyle, draw_arrow};
use serde_json::json;

/// Runs the generator.
pub fn generate(
    of: &str,
    step_m: f64,
    directions: &[Direction],
    ctx: &mut GenContext<'_>,
) -> Result<Generated, String> {
    let chosen = ctx
        .chosen
        .get(of)
        .ok_or_else(|| format!("push_directions: parameter `{of}` has no chosen object yet"))?;
    let Binding::Object { target, .. } = &chosen.binding else {
        return Err(format!(
            "push_directions: parameter `{of}` is not an object"
        ));
    };
    let Some(c) = target.centroid_map else {
        return Err(format!(
            "the object chosen for `{of}` has no valid depth, so where it would be pushed is unknown"
        ));
    };
    let of_id = chosen.id.clone();
    let base = ctx.obs.frame.base_pose;
    let (fx, fy) = {
        let (dx, dy) = (c[0] - base.x_m, c[1] - base.y_m);
        let n = dx.hypot(dy);
        if n > 1e-6 {
            (dx / n, dy / n)
        } else {
            (base.yaw_rad.cos(), base.yaw_rad.sin())
        }
    };
    let camera = ctx.obs.frame.camera;
    let grid = ctx.world.floor(ctx.obs.state.floor).map(|f| &f.grid);
    let text = super::segments::text_mask(ctx.step);
    let mut image = ctx.image.clone();
    // printed text stays visible under the arrows and their labels
    let guard = bumble_perception::TextGuard::save(&image, text.as_deref());
    let project = |x: f64, y: f64| {
        camera
            .project_map(base, Point3::new(x, y, c[2]))
            .map(|p| (p.x as f32, p.y as f32))
    };
    let from = project(c[0], c[1]);
    let mut candidates = Vec::new();
    for &dir in directions {
        let direction = dir.name().to_string();
        let (dx, dy) = match dir {
            Direction::Forward => (fx, fy),
            Direction::Backward => (-fx, -fy),
            Direction::Left => (-fy, fx),
            Direction::Right => (fy, -fx),
        };
        let end = [c[0] + dx * step_m, c[1] + dy * step_m];
        let feasible = grid.is_none_or(|g| {
            g.world_to_cell(end[0], end[1])
                .is_some_and(|cell| g.is_free(cell))
        });
        let mut label = None;
        if let (Some(a), Some(b)) = (from, project(end[0], end[1])) {
            label = draw_arrow(&mut image, a, b, Some(&direction), ArrowStyle::of(feasible));
        }
        let mut explanation = format!("push object {of_id} {step_m:.2} m {direction}");
        if !feasible {
            explanation.push_str(" — blocked: it would end in a wall or off the map");
        }
        let mut c = Candidate {
            payload: json!({"direction": direction, "direction_map": [dx, dy], "distance_m": step_m,
                "end_xy": end, "of": of_id}),
            id: direction.clone(),
            explanation,
            distance_m: None,
            feasible,
            binding: Binding::Push {
                direction,
                direction_map: [dx, dy],
                distance_m: step_m,
            },
        };
        if let Some(r) = &label {
            c.mark_rect(r, image.dimensions());
        }
        candidates.push(c);
    }
    Ok(Generated::drawn(candidates, image, &guard))
}
