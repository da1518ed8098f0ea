//! `landmarks`: the landmark goal images of the robot's current floor as a lettered grid of
//! tiles (`A`, `B`, …, `Z`, `AA`, …). The grid is built once per floor per
//! [`bumble_world::BuildingWorld`] (so once for all trials of a building that share it).

use super::{Binding, Candidate, GenContext, Generated};
use bumble_perception::{letters, tile_grid};
use image::{Rgb, RgbImage};
use serde_json::json;

/// Tiles per row.
pub const TILE_COLUMNS: u32 = 4;
/// Size of one tile (width, height) in pixels.
pub const TILE_SIZE_PX: (u32, u32) = (240, 180);

/// Runs the generator.
pub fn generate(ctx: &mut GenContext<'_>) -> Result<Generated, String> {
    let floor = ctx.obs.state.floor;
    let landmarks = ctx.world.landmarks_on_floor(floor);
    if landmarks.is_empty() {
        return Err(format!(
            "floor {floor} of building `{}` has no landmarks",
            ctx.world.name()
        ));
    }
    let candidates: Vec<Candidate> = landmarks
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let id = letters(i);
            let mut explanation = format!("landmark {}", l.id);
            if let Some(room) = &l.room {
                explanation.push_str(&format!(" (room: {room})"));
            }
            if let Some(e) = &l.elevator {
                explanation.push_str(&format!(", in front of elevator {e}"));
            }
            Candidate {
                explanation,
                payload: json!({"landmark": l.id, "floor": l.floor, "pose": [l.pose.x_m, l.pose.y_m, l.pose.yaw_rad]}),
                distance_m: None,
                feasible: true,
                binding: Binding::Landmark { id: l.id.clone(), floor: l.floor, pose: l.pose },
                id,
            }
        })
        .collect();
    // The grid depends only on the floor's goal images: built once per world (shared by every
    // trial of the building in `bumble eval`), not once per step or per trial.
    let grid = ctx.world.landmark_grid(floor, || {
        let tiles: Vec<(String, RgbImage)> = landmarks
            .iter()
            .enumerate()
            .map(|(i, l)| {
                // A missing or broken goal image (lint warns about it) becomes a grey tile:
                // the letter and the explanation still identify the landmark.
                let img = image::open(&l.image)
                    .map(|i| i.to_rgb8())
                    .unwrap_or_else(|_| {
                        RgbImage::from_pixel(TILE_SIZE_PX.0, TILE_SIZE_PX.1, Rgb([90, 90, 90]))
                    });
                (letters(i), img)
            })
            .collect();
        tile_grid(&tiles, TILE_COLUMNS, TILE_SIZE_PX)
    });
    Ok(Generated {
        candidates,
        image: grid,
        free_text: false,
    })
}
