//! `bumble route` and `bumble map`: check a building's topology before trusting it on a robot.

use crate::cli::Format;
use anyhow::Context as _;
use bumble_world::BuildingWorld;
use std::path::Path;
use std::process::ExitCode;

/// Loads one building of a bundle as a world.
pub fn load_world(
    bundle_dir: &Path,
    building: &str,
) -> anyhow::Result<(bumble_bundle::Bundle, BuildingWorld)> {
    let bundle = super::load_bundle(bundle_dir)?;
    let world = world_of(&bundle, building)?;
    Ok((bundle, world))
}

/// The world of a building of a loaded bundle.
pub fn world_of(bundle: &bumble_bundle::Bundle, building: &str) -> anyhow::Result<BuildingWorld> {
    let b = bundle.building(building)?;
    BuildingWorld::from_bundle(b, bundle.manifest.robot.footprint_radius_m)
        .with_context(|| format!("building `{building}`"))
}

/// Prints the route between two landmarks; exit 1 when there is none, 2 when a landmark id is
/// unknown (a usage error, with the closest id as a suggestion).
pub fn route(
    bundle: &Path,
    building: &str,
    from: &str,
    to: &str,
    format: Format,
) -> anyhow::Result<ExitCode> {
    let (_, world) = load_world(bundle, building)?;
    match bumble_world::route_report(&world, from, to) {
        Ok(r) => {
            match format {
                Format::Human => crate::term::out(r.to_string().trim_end()),
                Format::Json => crate::term::json(&serde_json::to_value(&r)?),
            }
            Ok(ExitCode::SUCCESS)
        }
        Err(e) => {
            let code = match e {
                bumble_world::RouteError::UnknownLandmark { .. } => crate::cli::exit::USAGE,
                _ => 1,
            };
            match format {
                Format::Human => crate::term::err(&format!("error: {e}")),
                Format::Json => {
                    crate::term::json(&serde_json::json!({ "error": e.to_string(), "exit": code }))
                }
            }
            Ok(ExitCode::from(code))
        }
    }
}

/// Renders a floor map (with an optional route) to a PNG.
pub fn map(
    bundle: &Path,
    building: &str,
    floor: i32,
    out: &Path,
    route: Option<&str>,
) -> anyhow::Result<ExitCode> {
    let b = super::load_bundle_for(bundle, building, super::POSITION_CODES, "`bumble map`")?;
    let world = world_of(&b, building)?;
    if world.floor(floor).is_none() {
        let floors: Vec<String> = world.floors().map(|f| f.id.to_string()).collect();
        anyhow::bail!(
            "building `{building}` has no floor {floor}; floors: {}",
            floors.join(", ")
        );
    }
    let r = match route {
        None => None,
        Some(spec) => {
            let (a, b) = spec.split_once(',').ok_or_else(|| {
                anyhow::anyhow!("--route takes FROM,TO (two landmark ids), got `{spec}`")
            })?;
            Some(
                world
                    .route(a.trim(), b.trim())
                    .map_err(|e| anyhow::anyhow!("{e}"))?,
            )
        }
    };
    let img = bumble_world::render_map(&world, floor, r.as_ref());
    img.save(out)
        .with_context(|| format!("cannot write `{}`", out.display()))?;
    crate::term::out(&format!(
        "wrote {} ({}×{} px)",
        out.display(),
        img.width(),
        img.height()
    ));
    Ok(ExitCode::SUCCESS)
}

/// Regenerates a building's maps from its `layout.yaml`.
pub fn generate(bundle: &Path, building: &str) -> anyhow::Result<ExitCode> {
    let dir = bundle.join("buildings.d").join(building);
    let shown = format!("buildings.d/{building}/layout.yaml");
    let layout = match bumble_world::layout::load_layout(&dir.join("layout.yaml"), &shown) {
        Ok(l) => l,
        Err(bumble_world::WorldError::Layout {
            mut diagnostics,
            text,
            ..
        }) => {
            bumble_bundle::diag::sort(&mut diagnostics);
            // the same report as `bumble lint`, naming the real file, every problem
            let sources = std::collections::BTreeMap::from([(shown.clone(), text)]);
            eprint!(
                "{}",
                bumble_bundle::diag::render_human(&diagnostics, &sources)
            );
            crate::term::err(&format!(
                "error: `{shown}` is not a valid layout; no map was written"
            ));
            return Ok(ExitCode::from(1));
        }
        Err(e) => {
            return Err(anyhow::anyhow!("{e}"))
                .with_context(|| format!("generating maps of `{}`", dir.display()));
        }
    };
    let written = bumble_world::layout::write_maps(&layout, &dir)
        .with_context(|| format!("generating maps of `{}`", dir.display()))?;
    for p in written {
        crate::term::out(&format!("wrote {}", p.display()));
    }
    Ok(ExitCode::SUCCESS)
}
