//! `base_offsets {step_m, directions}` (MoveBase): the base pose after moving `step_m` in each
//! direction of the base frame, drawn as arrows. A move whose end pose puts the robot's
//! footprint into a wall or off the map (geom's parry2d collision against the floor map) is
//! still listed but flagged `feasible: false`, drawn crossed out and explained "blocked".
//!
//! Arrows end at the projected end pose when that ground point is in view; the head camera
//! rarely sees the ground within 0.3 m of the base, so otherwise the arrow points the same way
//! from a fixed origin near the bottom of the image.

use super::{Binding, Candidate, GenContext, Generated};
use bumble_bundle::spec::Direction;
use bumble_geom::collision::{Obstacle, footprint_collision};
use bumble_geom::nalgebra::{Point2, Point3};
use bumble_geom::{Footprint, Pose2};
use bumble_perception::{ArrowStyle, draw_arrow};
use serde_json::json;

/// The arrow origin, as fractions of the image size.
pub const ORIGIN_FRAC: (f32, f32) = (0.5, 0.78);

fn fallback_end(direction: Direction, w: f32, h: f32) -> (f32, f32) {
    match direction {
        Direction::Forward => (0.5 * w, 0.52 * h),
        Direction::Backward => (0.5 * w, 0.97 * h),
        Direction::Left => (0.22 * w, ORIGIN_FRAC.1 * h),
        Direction::Right => (0.78 * w, ORIGIN_FRAC.1 * h),
    }
}

/// Whether the footprint fits at `pose` on the robot's floor, with the reason when it does not.
pub fn feasibility(ctx: &GenContext<'_>, pose: Pose2) -> Result<(), String> {
    let floor = ctx.obs.state.floor;
    let Some(f) = ctx.world.floor(floor) else {
        return Err(format!("blocked: floor {floor} has no map"));
    };
    let footprint = Footprint::Circle {
        radius_m: ctx.settings.robot.footprint_radius_m,
    };
    match footprint_collision(&f.grid, &[], &footprint, pose) {
        Ok(None) => Ok(()),
        Ok(Some(c)) => Err(match c.with {
            Obstacle::Map => format!(
                "blocked: the base would hit a wall or leave the map near ({:.2}, {:.2})",
                c.point.x, c.point.y
            ),
            Obstacle::Overlay(id) => format!("blocked: the base would hit {id}"),
        }),
        Err(e) => Err(format!("blocked: {e}")),
    }
}

/// Runs the generator.
pub fn generate(
    step_m: f64,
    directions: &[Direction],
    ctx: &mut GenContext<'_>,
) -> Result<Generated, String> {
    let base = ctx.obs.state.pose;
    let camera = ctx.obs.frame.camera;
    let text = super::segments::text_mask(ctx.step);
    let mut image = ctx.image.clone();
    // printed text stays visible under the arrows and their labels
    let guard = bumble_perception::TextGuard::save(&image, text.as_deref());
    let (w, h) = (image.width() as f32, image.height() as f32);
    let origin = (ORIGIN_FRAC.0 * w, ORIGIN_FRAC.1 * h);
    let mut candidates = Vec::new();
    for &dir in directions {
        let direction = dir.name().to_string();
        let (ux, uy) = dir.base_xy();
        let (dx_m, dy_m) = (ux * step_m, uy * step_m);
        let end = base.transform_point(Point2::new(dx_m, dy_m));
        let end_pose = Pose2::new(end.x, end.y, base.yaw_rad);
        let blocked = feasibility(ctx, end_pose).err();
        let feasible = blocked.is_none();
        let to = camera
            .project_base(Point3::new(dx_m, dy_m, 0.0))
            .map(|p| (p.x as f32, p.y as f32))
            .filter(|p| p.0 >= 0.0 && p.1 >= 0.0 && p.0 < w && p.1 < h)
            .unwrap_or_else(|| fallback_end(dir, w, h));
        let label = draw_arrow(
            &mut image,
            origin,
            to,
            Some(&direction),
            ArrowStyle::of(feasible),
        );
        let mut explanation = format!("move the base {step_m:.2} m {direction}");
        if let Some(b) = &blocked {
            explanation.push_str(&format!(" — {b}"));
        }
        let mut c = Candidate {
            payload: json!({"direction": direction, "dx_m": dx_m, "dy_m": dy_m,
                "end_pose": [end_pose.x_m, end_pose.y_m, end_pose.yaw_rad], "feasible": feasible}),
            id: direction.clone(),
            explanation,
            distance_m: None,
            feasible,
            binding: Binding::Offset {
                direction,
                dx_m,
                dy_m,
            },
        };
        if let Some(r) = &label {
            c.mark_rect(r, image.dimensions());
        }
        candidates.push(c);
    }
    Ok(Generated::drawn(candidates, image, &guard))
}
