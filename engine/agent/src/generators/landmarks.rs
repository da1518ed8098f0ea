//! `landmarks`: the landmark goal images of the robot's current floor as a lettered grid of
//! tiles (`A`, `B`, …, `Z`, `AA`, …). The grid is built once per floor per
//! [`bumble_world::BuildingWorld`] (so once for all trials of a building that share it).

use super::{Binding, Candidate, GenContext, Generated};
use bumble_perception::overlay::tile_picture_rect;
use bumble_perception::{letters, tile_fit_size, tile_grid};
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
    let mut candidates: Vec<Candidate> = landmarks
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
        let paths: Vec<&std::path::Path> = landmarks.iter().map(|l| l.image.as_path()).collect();
        let tiles: Vec<(String, RgbImage)> = goal_tiles(&paths)
            .into_iter()
            .enumerate()
            .map(|(i, img)| (letters(i), img))
            .collect();
        tile_grid(&tiles, TILE_COLUMNS, TILE_SIZE_PX)
    });
    for (i, c) in candidates.iter_mut().enumerate() {
        c.mark_rect(
            &tile_picture_rect(i, TILE_COLUMNS, TILE_SIZE_PX),
            grid.dimensions(),
        );
    }
    Ok(Generated {
        candidates,
        image: grid,
        free_text: false,
        image_static: true,
    })
}

/// The goal images at their tile size, in order: each decoded and scaled (the SIMD resize of
/// [`crate::images`]) on its own thread, a few at a time. A missing or broken goal image (lint
/// warns about it) becomes a grey tile: the letter and the explanation still identify the
/// landmark.
fn goal_tiles(paths: &[&std::path::Path]) -> Vec<RgbImage> {
    let grey = || RgbImage::from_pixel(TILE_SIZE_PX.0, TILE_SIZE_PX.1, Rgb([90, 90, 90]));
    let tile = |path: &std::path::Path| -> RgbImage {
        let Ok(img) = image::open(path).map(|i| i.to_rgb8()) else {
            return grey();
        };
        let (w, h) = tile_fit_size(img.width(), img.height(), TILE_SIZE_PX);
        // on failure tile_grid scales the image itself
        crate::images::resize_on(&img, w, h, 1).unwrap_or(img)
    };
    let threads = crate::images::encode_threads();
    let per_thread = paths.len().div_ceil(threads).max(1);
    std::thread::scope(|s| {
        let handles: Vec<_> = paths
            .chunks(per_thread)
            .map(|chunk| s.spawn(move || chunk.iter().map(|p| tile(p)).collect::<Vec<_>>()))
            .collect();
        handles
            .into_iter()
            .zip(paths.chunks(per_thread))
            .flat_map(|(h, chunk)| {
                // a panicking decoder leaves grey tiles, never a lost landmark
                h.join()
                    .unwrap_or_else(|_| chunk.iter().map(|_| grey()).collect())
            })
            .collect()
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::panic)]
mod tests {
    use super::*;

    #[test]
    fn goal_tiles_are_scaled_to_fit_in_order_and_a_missing_image_is_grey() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../buildings.d/b1");
        let mut paths: Vec<std::path::PathBuf> = std::fs::read_dir(dir.join("landmarks"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "png"))
            .take(5)
            .collect();
        paths.sort();
        assert_eq!(paths.len(), 5);
        paths.insert(2, dir.join("landmarks/no_such_goal.png"));
        let refs: Vec<&std::path::Path> = paths.iter().map(|p| p.as_path()).collect();
        let tiles = goal_tiles(&refs);
        assert_eq!(tiles.len(), paths.len());
        for (p, t) in paths.iter().zip(&tiles) {
            let Ok(img) = image::open(p).map(|i| i.to_rgb8()) else {
                assert_eq!(t.dimensions(), TILE_SIZE_PX);
                assert!(t.pixels().all(|px| *px == Rgb([90, 90, 90])), "grey");
                continue;
            };
            let (w, h) = tile_fit_size(img.width(), img.height(), TILE_SIZE_PX);
            assert_eq!(t.dimensions(), (w, h), "{}", p.display());
            // the same picture as the image crate's triangle filter gives, within rounding
            let reference =
                image::imageops::resize(&img, w, h, image::imageops::FilterType::Triangle);
            let diff: u64 = t
                .as_raw()
                .iter()
                .zip(reference.as_raw())
                .map(|(a, b)| u64::from(a.abs_diff(*b)))
                .sum();
            let mean = diff as f64 / t.as_raw().len() as f64;
            assert!(mean < 3.0, "{}: mean difference {mean}", p.display());
        }
    }
}
