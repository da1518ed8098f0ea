//! Lints a generated bundle of 1,000 skills and 20 buildings (2 floors of 400×400 cells each,
//! 12 landmarks per floor, scenes and tasks). Aim: under 500 ms for the whole lint.
#![allow(missing_docs)] // criterion_group! generates undocumented items

use criterion::{Criterion, criterion_group, criterion_main};
use std::fmt::Write as _;
use std::fs;
use std::path::Path;

fn write(p: &Path, s: impl AsRef<[u8]>) {
    if let Some(d) = p.parent() {
        fs::create_dir_all(d).expect("mkdir");
    }
    fs::write(p, s).expect("write");
}

fn pgm(w: usize, h: usize) -> Vec<u8> {
    let mut out = format!("P5\n{w} {h}\n255\n").into_bytes();
    for y in 0..h {
        for x in 0..w {
            let wall =
                x == 0 || y == 0 || x == w - 1 || y == h - 1 || (x == w * 3 / 4 && y % 50 > 5);
            out.push(if wall { 0 } else { 254 });
        }
    }
    out
}

fn png_tiny() -> Vec<u8> {
    let img = image::RgbImage::from_pixel(32, 24, image::Rgb([120, 160, 200]));
    let mut buf = std::io::Cursor::new(Vec::new());
    img.write_to(&mut buf, image::ImageFormat::Png)
        .expect("png");
    buf.into_inner()
}

fn generate(root: &Path) {
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/lint/_base");
    for t in [
        "stage1.j2",
        "lesson.j2",
        "partials/history.j2",
        "params/landmarks.j2",
        "params/segments.j2",
    ] {
        write(
            &root.join("prompts.d").join(t),
            fs::read(base.join("prompts.d").join(t)).expect("template"),
        );
    }
    for i in 0..1000 {
        let s = format!(
            "name: skill_{i}\narguments: object\ndescription: Generated skill number {i} that picks an object.\nparameters:\n  object: {{ generator: segments, query: all objects }}\nguards: {{ max_distance_m: 1.5, forbid_tags: [fragile] }}\nexecutor:\n  primitive: pick\n  args: {{ object: \"{{{{ object }}}}\" }}\n"
        );
        write(&root.join(format!("skills.d/skill_{i:04}.yaml")), s);
    }
    write(
        &root.join("skills.d/goto.yaml"),
        "name: goto\ndescription: go\nparameters:\n  l: { generator: landmarks }\nexecutor: { primitive: navigate_to_pose, args: { target: \"{{ l }}\" } }\n",
    );
    write(
        &root.join("skills.d/ride.yaml"),
        "name: ride\ndescription: ride\nparameters:\n  b: { generator: segments, query: buttons }\nexecutor: { primitive: press_button, args: { button: \"{{ b }}\", action: ride } }\n",
    );
    let map = pgm(400, 400);
    let img = png_tiny();
    for b in 0..20 {
        let dir = root.join(format!("buildings.d/b{b:02}"));
        let mut y = format!("name: b{b:02}\nfloors:\n");
        for f in 1..=2 {
            write(&dir.join(format!("maps/f{f}.pgm")), &map);
            write(
                &dir.join(format!("maps/f{f}.yaml")),
                format!(
                    "image: f{f}.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
                ),
            );
            let _ = writeln!(y, "  - {{ id: {f}, map: maps/f{f}.yaml }}");
        }
        y.push_str("landmarks:\n");
        let mut edges = String::from("edges:\n");
        for f in 1..=2 {
            for l in 0..12 {
                let id = format!("l{f}_{l}");
                write(&dir.join(format!("landmarks/{id}.png")), &img);
                let el = if l == 0 { ", elevator: main" } else { "" };
                let _ = writeln!(
                    y,
                    "  - {{ id: {id}, floor: {f}, pose: [{}.0, {}.5, 0.0], image: landmarks/{id}.png{el} }}",
                    2 + l,
                    3 + f
                );
                if l > 0 {
                    let _ = writeln!(edges, "  - {{ from: l{f}_{}, to: {id} }}", l - 1);
                }
            }
        }
        edges.push_str("  - { from: l1_0, to: l2_0, via: main }\n");
        y.push_str(&edges);
        y.push_str("elevators:\n  - id: main\n    stops:\n      - { floor: 1, cab: [1.0, 1.0, 0.0], door: [1.2, 1.0] }\n      - { floor: 2, cab: [1.0, 1.0, 0.0], door: [1.2, 1.0] }\n");
        write(&dir.join("building.yaml"), y);
        write(
            &dir.join("scenes/default.yaml"),
            "name: default\nstart: [{ landmark: l1_3 }]\nobjects:\n  - { id: can, category: soda_can, size_m: [0.07, 0.07, 0.12], floor: 1, at: [5.0, 5.0], tags: [graspable] }\n",
        );
        write(
            &dir.join("tasks/tasks.yaml"),
            format!(
                "tasks:\n  - id: t{b}\n    scene: default\n    instructions: [get a can]\n    success: {{ holding: {{ category: soda_can }} }}\n"
            ),
        );
    }
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("tempdir");
    generate(dir.path());
    let report = bumble_bundle::lint(dir.path());
    assert!(
        !report.has_errors(),
        "generated bundle must lint clean:\n{}",
        report.human()
    );
    let mut g = c.benchmark_group("lint");
    g.sample_size(10);
    g.bench_function("1000_skills_20_buildings", |b| {
        b.iter(|| bumble_bundle::lint(dir.path()))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
