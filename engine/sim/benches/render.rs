//! Frame budget: one 640×480 RGB + depth + instance render with 50 labelled objects in view.
use criterion::{Criterion, criterion_main};

#[path = "../tests/common/mod.rs"]
mod common;

fn scene_with_50_objects() -> String {
    let mut objects = String::new();
    for i in 0..50 {
        let (col, row) = (i % 10, i / 10);
        let (x, y) = (11.0 + col as f64 * 0.45, 4.4 + row as f64 * 0.3);
        if i % 2 == 0 {
            objects.push_str(&format!("  - {{ id: can{i}, category: soda_can, label: DIET COLA, shape: cylinder, size_m: [0.1, 0.1, 0.25], floor: 1, at: [{x}, {y}], color: red, tags: [graspable] }}\n"));
        } else {
            objects.push_str(&format!("  - {{ id: box{i}, category: box, label: FRAGILE, size_m: [0.2, 0.2, 0.3], floor: 1, at: [{x}, {y}], color: cardboard, tags: [pushable] }}\n"));
        }
    }
    common::SCENE
        .replace("objects:\n", &format!("objects:\n{objects}"))
        .replace("  - role: obstacle", "  - role: unused")
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("tmp");
    let bundle = common::bundle_with_scene(dir.path(), &scene_with_50_objects());
    let mut sim = bumble_sim::Sim::new(
        &bundle,
        "t1",
        "default",
        1,
        &bumble_sim::SimOptions::default(),
    )
    .expect("sim");
    let pose = bumble_geom::Pose2::new(9.0, 5.0, 0.0);
    let out = sim.render_at(1, pose).expect("render");
    let visible: std::collections::BTreeSet<u32> = out
        .instance
        .iter()
        .copied()
        .filter(|i| matches!(sim.thing(*i), Some(bumble_sim::world::Thing::Object(_))))
        .collect();
    eprintln!("objects in view: {}", visible.len());
    if std::env::var("BUMBLE_BENCH_PNG").is_ok() {
        out.to_image().save("/tmp/bench_frame.png").expect("png");
    }
    c.bench_function("render_640x480_rgbd_instance_50_objects", |b| {
        b.iter(|| sim.render_at(1, pose).expect("render"))
    });
}

#[allow(missing_docs)]
mod group {
    criterion::criterion_group!(benches, super::bench);
}
use group::benches;
criterion_main!(benches);
