//! Views for people and for the building's goal images: `bumble sim view` (what the robot sees
//! at a landmark or at its start) and `bumble sim render-landmarks` (each landmark's goal image,
//! rendered from its pose in the scene `default` without random obstacles).

use crate::render::RenderOutput;
use crate::{Sim, SimError, SimOptions};
use bumble_bundle::Bundle;
use image::RgbImage;
use std::path::PathBuf;

/// The scene used for views when none is named: `default`, else the first by name.
pub fn default_scene(bundle: &Bundle, building: &str) -> Result<String, SimError> {
    let bb = bundle.building(building)?;
    if bb.scenes.contains_key("default") {
        return Ok("default".into());
    }
    bb.scenes
        .keys()
        .next()
        .cloned()
        .ok_or_else(|| SimError::Scene(format!("building `{building}` has no scenes")))
}

/// Renders what the robot sees in `building` (scene `scene` or the default one, instantiated
/// from `seed`) at landmark `at`, or at the scene's start when `at` is None. Returns the RGB
/// image and the full render (depth, instance buffer).
pub fn render_view(
    bundle: &Bundle,
    building: &str,
    scene: Option<&str>,
    seed: u64,
    at: Option<&str>,
    options: SimOptions,
) -> Result<(RgbImage, RenderOutput), SimError> {
    let scene = match scene {
        Some(s) => s.to_string(),
        None => default_scene(bundle, building)?,
    };
    let mut sim = Sim::new(bundle, building, &scene, seed, &options)?;
    let (floor, pose) = match at {
        Some(id) => {
            let l = sim
                .landmark(id)
                .ok_or_else(|| SimError::UnknownLandmark(id.to_string()))?;
            (l.floor, l.pose)
        }
        None => (sim.robot.floor, sim.robot.pose),
    };
    let out = sim.render_at(floor, pose)?;
    Ok((out.to_image(), out))
}

/// Renders every landmark's goal image of `building` (scene `default` or the first, no random
/// obstacles, the manifest's default seed) and writes each to the path the building names.
/// Returns the paths written.
pub fn render_landmark_images(bundle: &Bundle, building: &str) -> Result<Vec<PathBuf>, SimError> {
    let scene = default_scene(bundle, building)?;
    let options = SimOptions {
        random_obstacles: false,
        focus: Vec::new(),
        ..SimOptions::default()
    };
    let mut sim = Sim::new(
        bundle,
        building,
        &scene,
        bundle.manifest.defaults.seed,
        &options,
    )?;
    let mut written = Vec::new();
    let landmarks = sim.landmarks().to_vec();
    for l in &landmarks {
        let img = sim.render_at(l.floor, l.pose)?.to_image();
        if let Some(dir) = l.image.parent() {
            std::fs::create_dir_all(dir).map_err(|e| SimError::Io {
                path: dir.display().to_string(),
                message: e.to_string(),
            })?;
        }
        img.save(&l.image).map_err(|e| SimError::Io {
            path: l.image.display().to_string(),
            message: e.to_string(),
        })?;
        written.push(l.image.clone());
    }
    Ok(written)
}
