//! Prints the perceptual-hash distance of every pair of landmark images on one floor of each
//! building (closest first), the data the W006 threshold was chosen on:
//! `cargo run -p bumble-bundle --example landmark_hashes -- [BUNDLE]`.

use bumble_bundle::Bundle;
use bumble_bundle::imghash::DHash;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    use std::io::Write as _;
    let root = std::env::args().nth(1).unwrap_or_else(|| ".".into());
    let bundle = Bundle::load(std::path::Path::new(&root)).map_err(|r| r.human())?;
    let mut pairs = Vec::new();
    for (name, b) in &bundle.buildings {
        let mut hashed = Vec::new();
        for l in &b.config.landmarks {
            let img = image::open(b.dir.join(&l.image.value))?;
            hashed.push((l.floor.value, l.id.value.clone(), DHash::of(&img)));
        }
        for (i, (fa, a, ha)) in hashed.iter().enumerate() {
            for (fb, bb, hb) in hashed.iter().skip(i + 1) {
                if fa == fb {
                    pairs.push((
                        ha.distance(hb),
                        ha.near_duplicate(hb),
                        format!(
                            "{name} floor {fa}: {a} / {bb}  colour {:.1}",
                            ha.colour_distance(hb)
                        ),
                    ));
                }
            }
        }
    }
    pairs.sort();
    for (d, near, what) in &pairs {
        let mark = if *near { "  <- W006" } else { "" };
        if writeln!(std::io::stdout(), "{d:4}  {what}{mark}").is_err() {
            break; // a closed pipe (`| head`)
        }
    }
    Ok(())
}
