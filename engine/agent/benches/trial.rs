//! A whole oracle trial through the real loop on the simulator: `b2_diet_soda`, seed 1 (walk to
//! the kitchen, approach, pick, done), including the trace written to disk (journal, PNGs,
//! report.html). Aim: under 1 s.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)] // criterion macros; bench setup

use bumble_agent::{Settings, TrialParts, TrialSpec, run_trial};
use bumble_bundle::Bundle;
use bumble_memory::LongTermMemory;
use bumble_sim::{SimOptions, SimSet};
use bumble_world::BuildingWorld;
use criterion::{Criterion, criterion_group, criterion_main};
use std::path::PathBuf;
use std::sync::Arc;

fn bench(c: &mut Criterion) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let bundle = Bundle::load(&root).unwrap_or_else(|r| panic!("bundle:\n{}", r.human()));
    let task_id = "b2_diet_soda";
    let (bb, task) = bundle.task(task_id).expect("task");
    let world =
        BuildingWorld::from_bundle(bb, bundle.manifest.robot.footprint_radius_m).expect("world");
    let ltm = LongTermMemory::from_bundle(&bundle);
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime");
    let tmp = tempfile::tempdir().expect("tmp");
    let mut n = 0u32;
    let mut g = c.benchmark_group("oracle_trial");
    g.sample_size(10);
    g.bench_function("b2_diet_soda_seed1_with_trace", |b| {
        b.iter(|| {
            n += 1;
            let SimSet {
                mut backend,
                mut perception,
                mut judge,
                oracle,
                ..
            } = SimSet::for_task(&bundle, task_id, 1, SimOptions::default()).expect("sim");
            let spec = TrialSpec {
                instruction: task.instructions[0].clone(),
                task_id: Some(task_id.into()),
                building: bb.config.name.value.clone(),
                scene: task.scene.value.clone(),
                seed: 1,
                settings: Settings::resolve(&bundle, "bumble").expect("variant"),
                max_steps: 40,
                out_dir: tmp.path().join(format!("t{n}")),
                cancel: bumble_vlm::Cancel::new(),
            };
            let r = rt.block_on(run_trial(
                TrialParts {
                    bundle: &bundle,
                    world: &world,
                    spec: &spec,
                    backend: &mut backend,
                    perception: &mut perception,
                    vlm: Arc::new(oracle),
                    ltm: &ltm,
                },
                Some(&mut judge),
                &mut |_| {},
                None,
            ));
            assert_eq!(r.success, Some(true), "{}", r.reason);
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
