//! Regenerates a building's floor maps from its `layout.yaml`, and writes placeholder landmark
//! images for landmarks that have none yet.
//!
//! ```text
//! cargo run -p bumble-world --example gen_maps -- buildings.d/b1 [buildings.d/b2 …] [--landmarks] [--force-landmarks]
//! ```
//! `--landmarks` writes missing placeholder goal images (`landmarks/<id>.png`);
//! `--force-landmarks` rewrites all of them; `--render DIR` writes `DIR/<building>_floor<N>.png`
//! map pictures (landmarks, edges, elevators).

use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let mut dirs = Vec::new();
    let (mut landmarks, mut force) = (false, false);
    let mut render: Option<PathBuf> = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--render" => match args.next() {
                Some(d) => render = Some(PathBuf::from(d)),
                None => {
                    eprintln!("--render needs a folder");
                    return ExitCode::from(2);
                }
            },
            "--landmarks" => landmarks = true,
            "--force-landmarks" => {
                landmarks = true;
                force = true;
            }
            "-h" | "--help" => {
                println!(
                    "usage: gen_maps BUILDING_DIR… [--landmarks] [--force-landmarks] [--render DIR]"
                );
                return ExitCode::SUCCESS;
            }
            _ => dirs.push(PathBuf::from(a)),
        }
    }
    if dirs.is_empty() {
        eprintln!("usage: gen_maps BUILDING_DIR… [--landmarks] [--force-landmarks] [--render DIR]");
        return ExitCode::from(2);
    }
    for dir in &dirs {
        match bumble_world::generate_building_maps(dir) {
            Ok(paths) => {
                for p in paths {
                    println!("wrote {}", p.display());
                }
            }
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::FAILURE;
            }
        }
        if landmarks || render.is_some() {
            let world = match bumble_world::BuildingWorld::load_dir(dir, 0.3) {
                Ok(w) => w,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::FAILURE;
                }
            };
            if let Some(out) = &render {
                if let Err(e) = std::fs::create_dir_all(out) {
                    eprintln!("error: {}: {e}", out.display());
                    return ExitCode::FAILURE;
                }
                for f in world.floors() {
                    let p = out.join(format!("{}_floor{}.png", world.name(), f.id));
                    if let Err(e) = bumble_world::render_map(&world, f.id, None).save(&p) {
                        eprintln!("error: {}: {e}", p.display());
                        return ExitCode::FAILURE;
                    }
                    println!("wrote {}", p.display());
                }
            }
            if !landmarks {
                continue;
            }
            match bumble_world::write_placeholder_landmark_images(&world, force) {
                Ok(paths) => println!("{}: {} landmark images written", dir.display(), paths.len()),
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::FAILURE;
                }
            }
        }
    }
    ExitCode::SUCCESS
}
