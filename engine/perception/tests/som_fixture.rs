//! The Set-of-Mark before/after pair the issue asked to keep: the simulator's elevator panel
//! (floor buttons printed 3 / 2 / 1) and a can printed "COKE ZERO", as the oracle trial of
//! `b1_diet_soda` (seed 1) saw them. `*_raw.png` is the camera frame, `*_text.png` the
//! renderer's text mask, `*_segments.png` the perception segments (grey level i + 1 is segment
//! i), `*_before.png` what the overlay drew before marks respected text (numbered marks on the
//! digits: "3 1 2" over "3 2 1"; "C[2]E ZERO"), `*_after.png` what it draws now. Regenerate the
//! inputs with `cargo test -p bumble-agent --test oracle_sweep -- --ignored write_som_fixture`
//! and the golden with `BUMBLE_WRITE_SOM_GOLDEN=1`.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use bumble_geom::Mask;
use bumble_perception::overlay::{MarkOptions, MarkRequest, draw_segment_marks_clear_of, letters};
use image::RgbImage;
use std::path::PathBuf;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/som")
        .join(name)
}

fn load(name: &str) -> (RgbImage, Mask, Vec<Mask>) {
    let raw = image::open(fixture(&format!("{name}_raw.png")))
        .unwrap()
        .to_rgb8();
    let (w, h) = raw.dimensions();
    let t = image::open(fixture(&format!("{name}_text.png")))
        .unwrap()
        .to_luma8();
    let mut text = Mask::new(w, h);
    for (x, y, p) in t.enumerate_pixels() {
        text.set(x, y, p.0[0] > 127);
    }
    let s = image::open(fixture(&format!("{name}_segments.png")))
        .unwrap()
        .to_luma8();
    let n = s.pixels().map(|p| p.0[0]).max().unwrap_or(0);
    let mut segs: Vec<Mask> = (0..n).map(|_| Mask::new(w, h)).collect();
    for (x, y, p) in s.enumerate_pixels() {
        if p.0[0] > 0 {
            segs[usize::from(p.0[0]) - 1].set(x, y, true);
        }
    }
    (raw, text, segs)
}

/// Pixels of `img` that differ from `raw` and lie on `text`.
fn covered(img: &RgbImage, raw: &RgbImage, text: &Mask) -> usize {
    img.enumerate_pixels()
        .filter(|&(x, y, p)| p != raw.get_pixel(x, y) && text.get(x, y))
        .count()
}

fn check(name: &str, ids: &dyn Fn(usize) -> String, small: &dyn Fn(&Mask) -> bool, panel: bool) {
    let (raw, text, mut segs) = load(name);
    if panel {
        // as the agent orders buttons: top to bottom, so A is the top one
        segs.sort_by_key(|m| m.bbox().map(|b| (b.y_min + b.y_max, b.x_min)));
    }
    assert!(text.count() > 50, "{name}: the frame shows printed text");
    let before = image::open(fixture(&format!("{name}_before.png")))
        .unwrap()
        .to_rgb8();
    let hidden = covered(&before, &raw, &text);
    assert!(
        hidden > 20,
        "{name}: the old overlay covered printed text ({hidden} px)"
    );
    let reqs: Vec<MarkRequest> = segs
        .iter()
        .enumerate()
        .map(|(i, m)| MarkRequest {
            id: ids(i),
            mask: m,
            small: small(m),
        })
        .collect();
    let mut after = raw.clone();
    let placed =
        draw_segment_marks_clear_of(&mut after, &reqs, MarkOptions::default(), Some(&text));
    assert!(placed.iter().all(|p| !p.forced), "{name}: {placed:?}");
    assert_eq!(
        covered(&after, &raw, &text),
        0,
        "{name}: a mark covers text"
    );
    for (i, (m, r)) in segs.iter().zip(&reqs).enumerate() {
        if r.small {
            let face = m
                .iter()
                .filter(|&(x, y)| after.get_pixel(x, y) != raw.get_pixel(x, y))
                .count();
            assert_eq!(face, 0, "{name}: mark {i} is drawn on its segment's face");
        }
    }
    let golden = fixture(&format!("{name}_after.png"));
    if std::env::var_os("BUMBLE_WRITE_SOM_GOLDEN").is_some() {
        after.save(&golden).unwrap();
    }
    let want = image::open(&golden).unwrap().to_rgb8();
    assert!(
        want == after,
        "{name}: the overlay differs from {}",
        golden.display()
    );
}

/// The elevator panel: lettered marks beside the buttons (A top), digits and faces untouched.
#[test]
fn elevator_panel_marks_leave_the_floor_digits_readable() {
    check("elevator_panel", &letters, &|_| true, true);
}

/// The can: its label "COKE ZERO" stays whole; small objects get their mark beside them.
#[test]
fn can_mark_leaves_its_label_readable() {
    let small = |m: &Mask| {
        let b = m.bbox().unwrap();
        m.count() < 900 || (b.x_max - b.x_min + 1) * (b.y_max - b.y_min + 1) < 8_000
    };
    check("can", &|i| (i + 1).to_string(), &small, false);
}
