//! `bumble sim view` and `bumble sim render-landmarks`: what the robot sees.

use anyhow::Context as _;
use std::path::Path;
use std::process::ExitCode;

/// Renders the head-camera view (RGB; optionally depth and instance images) to PNGs.
#[allow(clippy::too_many_arguments)]
pub fn view(
    bundle: &Path,
    building: &str,
    scene: Option<&str>,
    seed: u64,
    at: Option<&str>,
    out: &Path,
    depth: Option<&Path>,
    instances: Option<&Path>,
) -> anyhow::Result<ExitCode> {
    let b = super::load_bundle(bundle)?;
    let (img, raw) = bumble_sim::render_view(
        &b,
        building,
        scene,
        seed,
        at,
        bumble_sim::SimOptions::default(),
    )
    .map_err(|e| anyhow::anyhow!("{e}"))?;
    img.save(out)
        .with_context(|| format!("cannot write `{}`", out.display()))?;
    crate::term::out(&format!(
        "wrote {} ({}×{})",
        out.display(),
        img.width(),
        img.height()
    ));
    if let Some(p) = depth {
        // depth as 16-bit grey in millimetres (0 = invalid), a common RGB-D convention
        let mm: Vec<u16> = raw
            .depth_m
            .iter()
            .map(|d| {
                if d.is_finite() && *d > 0.0 {
                    (d * 1000.0).round().min(65535.0) as u16
                } else {
                    0
                }
            })
            .collect();
        let g =
            image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(raw.width, raw.height, mm)
                .ok_or_else(|| anyhow::anyhow!("depth buffer size mismatch"))?;
        g.save(p)
            .with_context(|| format!("cannot write `{}`", p.display()))?;
        crate::term::out(&format!(
            "wrote {} (depth, 16-bit millimetres, 0 = invalid)",
            p.display()
        ));
    }
    if let Some(p) = instances {
        let mut rgb = image::RgbImage::new(raw.width, raw.height);
        for (px, id) in rgb.pixels_mut().zip(raw.instance.iter()) {
            let h = id.wrapping_mul(2_654_435_761);
            *px = if *id == 0 {
                image::Rgb([0, 0, 0])
            } else {
                image::Rgb([(h >> 16) as u8, (h >> 8) as u8, h as u8])
            };
        }
        rgb.save(p)
            .with_context(|| format!("cannot write `{}`", p.display()))?;
        crate::term::out(&format!(
            "wrote {} (instance ids, false colour)",
            p.display()
        ));
    }
    Ok(ExitCode::SUCCESS)
}

/// Renders every landmark's goal image from its pose and writes it where the building says.
pub fn render_landmarks(bundle: &Path, building: &str) -> anyhow::Result<ExitCode> {
    let b = super::load_bundle_for(bundle, building, super::POSITION_CODES, "render-landmarks")?;
    let written =
        bumble_sim::render_landmark_images(&b, building).map_err(|e| anyhow::anyhow!("{e}"))?;
    for p in &written {
        crate::term::out(&format!("wrote {}", p.display()));
    }
    crate::term::out(&format!("{} landmark image(s)", written.len()));
    Ok(ExitCode::SUCCESS)
}
