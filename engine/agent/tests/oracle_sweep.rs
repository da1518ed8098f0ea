//! The oracle sweep through the real loop: shipped tasks × agent variants (`bumble`, `come`,
//! `inner_monologue`, `no_cot`, `no_som`) × instruction variants × seeds, each trial judged by
//! the simulator. The trials run with the OCR stage on (the simulator's OCR engine; the oracle
//! decides the same either way, it reads no prompt), and every stage image of every trial is
//! checked against the boxes of the text it read (the labels and digits legible in the frame):
//! **0 mark pixels on legible text**, where a mark pixel is one the overlay changed (the stage
//! image differs from the raw camera frame of that step). CI runs a subset; the full sweep is
//! `#[ignore]`d.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use bumble_agent::{Settings, TrialParts, TrialSpec, run_trial};
use bumble_bundle::Bundle;
use bumble_core::{Frame, Perception, PerceptionError, Segment, TextReading};
use bumble_geom::Mask;
use bumble_memory::LongTermMemory;
use bumble_sim::{SimOptions, SimPerception, SimSet};
use bumble_world::BuildingWorld;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// The agent variants of the shipped manifest.
const VARIANTS: [&str; 5] = ["bumble", "come", "inner_monologue", "no_cot", "no_som"];

fn shipped() -> Bundle {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    match Bundle::load(&root) {
        Ok(b) => b,
        Err(r) => panic!("the shipped bundle does not load:\n{}", r.human()),
    }
}

/// The simulator's perception with its OCR stage, remembering the boxes of the text it read in
/// every frame it is asked about (what the test compares stage images with).
struct Recording {
    inner: SimPerception,
    masks: Arc<Mutex<BTreeMap<u64, Mask>>>,
    /// Segment masks by (frame, query), kept only when asked for (fixture writing).
    segments: Option<SegmentLog>,
}

/// Segment masks by (frame, query).
type SegmentLog = Arc<Mutex<BTreeMap<(u64, String), Vec<Mask>>>>;

impl Recording {
    fn remember(&mut self, frame: &Frame) {
        let known = self.masks.lock().unwrap().contains_key(&frame.seq);
        if !known && let Ok(Some(texts)) = self.inner.read_text(frame) {
            let m = bumble_agent::generators::segments::mask_of_texts(
                &texts,
                frame.width,
                frame.height,
            )
            .unwrap_or_else(|| Mask::new(frame.width, frame.height));
            self.masks.lock().unwrap().insert(frame.seq, m);
        }
    }
}

impl Perception for Recording {
    fn label(&self) -> String {
        self.inner.label()
    }
    fn segments(&mut self, frame: &Frame, query: &str) -> Result<Vec<Segment>, PerceptionError> {
        self.remember(frame);
        let segs = self.inner.segments(frame, query)?;
        if let Some(keep) = &self.segments {
            keep.lock().unwrap().insert(
                (frame.seq, query.to_string()),
                segs.iter().map(|s| (*s.mask).clone()).collect(),
            );
        }
        Ok(segs)
    }
    fn read_text(&mut self, frame: &Frame) -> Result<Option<Vec<TextReading>>, PerceptionError> {
        self.remember(frame);
        self.inner.read_text(frame)
    }
}

/// What the image check of one trial found.
#[derive(Debug, Default, Clone, Copy)]
struct ImageCheck {
    /// Stage images compared with their raw frame.
    images: usize,
    /// Pixels the overlays changed, summed.
    mark_px: usize,
    /// Text pixels in the frames of those images, summed.
    text_px: usize,
    /// Mark pixels on text pixels (must be 0).
    covered_px: usize,
}

/// The settings with lossless trace images: marks are found as the pixels that differ from
/// the raw frame, which JPEG (the default format) would blur into every pixel.
fn lossless(mut settings: Settings) -> Settings {
    settings.vlm.image_format = "png".into();
    settings
}

/// Compares every stage image of a trace with its step's raw frame and text mask.
fn check_images(out: &Path, masks: &BTreeMap<u64, Mask>, what: &str) -> ImageCheck {
    let journal = std::fs::read_to_string(out.join("journal.jsonl")).unwrap();
    let mut c = ImageCheck::default();
    for line in journal.lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        if v["type"] != "observe" {
            continue;
        }
        let seq = v["frame_seq"].as_u64().unwrap();
        let Some(raw_rel) = v["image"].as_str() else {
            continue;
        };
        let raw = image::open(out.join(raw_rel)).unwrap().to_rgb8();
        let mask = masks
            .get(&seq)
            .unwrap_or_else(|| panic!("{what}: no text mask recorded for frame {seq}"));
        let step_dir = out.join(raw_rel).parent().unwrap().to_path_buf();
        let mut files: Vec<PathBuf> = std::fs::read_dir(&step_dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "png" || e == "jpg"))
            .filter(|p| p.file_stem().is_some_and(|s| s != "observe"))
            .collect();
        files.sort();
        for f in files {
            let img = image::open(&f).unwrap().to_rgb8();
            if img.dimensions() != raw.dimensions() {
                continue; // the landmark tile grid: not drawn on the camera frame
            }
            c.images += 1;
            for (x, y, p) in img.enumerate_pixels() {
                let text = mask.get(x, y);
                let marked = p != raw.get_pixel(x, y);
                c.mark_px += usize::from(marked);
                c.text_px += usize::from(text);
                if marked && text {
                    c.covered_px += 1;
                }
            }
        }
    }
    c
}

struct TrialOutcome {
    success: bool,
    reason: String,
    images: ImageCheck,
}

async fn trial(
    bundle: &Bundle,
    task_id: &str,
    instruction: usize,
    variant: &str,
    seed: u64,
    out: &Path,
) -> TrialOutcome {
    let (bb, task) = bundle.task(task_id).expect("task");
    let world =
        BuildingWorld::from_bundle(bb, bundle.manifest.robot.footprint_radius_m).expect("world");
    let SimSet {
        mut backend,
        perception,
        mut judge,
        oracle,
        ..
    } = SimSet::for_task(bundle, task_id, seed, SimOptions::default()).expect("sim");
    let masks = Arc::new(Mutex::new(BTreeMap::new()));
    let mut perception = Recording {
        inner: perception.with_ocr(true),
        masks: masks.clone(),
        segments: None,
    };
    let spec = TrialSpec {
        instruction: task.instructions[instruction].clone(),
        task_id: Some(task_id.to_string()),
        building: bb.config.name.value.clone(),
        scene: task.scene.value.clone(),
        seed,
        settings: lossless(Settings::resolve(bundle, variant).expect("variant")),
        max_steps: task.max_steps.unwrap_or(bundle.manifest.defaults.max_steps),
        out_dir: out.to_path_buf(),
        cancel: bumble_vlm::Cancel::new(),
    };
    let ltm = LongTermMemory::from_bundle(bundle);
    let result = run_trial(
        TrialParts {
            bundle,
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
    )
    .await;
    let what = format!("{task_id} i{instruction} {variant} seed {seed}");
    let images = check_images(out, &masks.lock().unwrap(), &what);
    TrialOutcome {
        success: result.success == Some(true),
        reason: result.reason,
        images,
    }
}

/// Runs the sweep; panics listing every failed trial and every image with covered text.
async fn sweep(keep: &dyn Fn(&str) -> bool, variants: &[&str], all_instructions: bool, seeds: u64) {
    let bundle = shipped();
    let tmp = tempfile::tempdir().unwrap();
    let mut tasks: Vec<(String, usize)> = Vec::new();
    for bb in bundle.buildings.values() {
        for t in bb.tasks.iter().filter(|t| keep(&t.id.value)) {
            tasks.push((t.id.value.clone(), t.instructions.len()));
        }
    }
    let (mut ok, mut failures) = (0usize, Vec::new());
    let mut totals = ImageCheck::default();
    let mut per_variant: BTreeMap<&str, (usize, usize)> = BTreeMap::new();
    let mut n = 0usize;
    for (task, n_instr) in &tasks {
        let instrs = if all_instructions { *n_instr } else { 1 };
        for variant in variants {
            for instruction in 0..instrs {
                for seed in 1..=seeds {
                    n += 1;
                    let out = tmp.path().join(format!("t{n}"));
                    let r = trial(&bundle, task, instruction, variant, seed, &out).await;
                    let e = per_variant.entry(variant).or_default();
                    e.1 += 1;
                    let what = format!("{task} i{instruction} {variant} seed {seed}");
                    if r.success {
                        ok += 1;
                        e.0 += 1;
                    } else {
                        eprintln!("{what}: not solved: {}", r.reason);
                        failures.push(format!("{what}: not solved: {}", r.reason));
                    }
                    if r.images.covered_px > 0 {
                        failures.push(format!(
                            "{what}: {} mark pixel(s) cover printed text",
                            r.images.covered_px
                        ));
                    }
                    totals.images += r.images.images;
                    totals.mark_px += r.images.mark_px;
                    totals.text_px += r.images.text_px;
                    totals.covered_px += r.images.covered_px;
                    let _ = std::fs::remove_dir_all(&out);
                }
            }
        }
    }
    for (v, (s, t)) in &per_variant {
        eprintln!("variant {v}: {s}/{t} solved");
    }
    eprintln!(
        "{ok}/{n} solved; {} stage images, {} mark pixels, {} text pixels, {} mark pixels on text",
        totals.images, totals.mark_px, totals.text_px, totals.covered_px
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert!(
        totals.images > 0 && totals.mark_px > 0 && totals.text_px > 0,
        "the check saw marks and text: {totals:?}"
    );
}

/// CI subset: the diet-soda task of every building (elevator panels and labelled cans), first
/// instruction, seed 1, every agent variant (`no_som`: the oracle names the can and the buttons
/// in words, which perception resolves).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn oracle_sweep_subset_solves_every_variant_and_no_mark_covers_text() {
    sweep(&|id| id.ends_with("_diet_soda"), &VARIANTS, false, 1).await;
}

/// The full sweep: every shipped task, every instruction, every agent variant, seeds 1–3
/// (`SEEDS=N` for more; `TASKS=b1_chairs,…` and `VARIANTS=no_som,…` run only those).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "slow: every shipped task x variant x instruction; run with --ignored (SEEDS=N sets the seeds, TASKS / VARIANTS narrow it)"]
async fn oracle_sweep_full_solves_every_variant_and_no_mark_covers_text() {
    let seeds: u64 = std::env::var("SEEDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3);
    let only = |var: &str| -> Option<Vec<String>> {
        std::env::var(var)
            .ok()
            .map(|v| v.split(',').map(|s| s.trim().to_string()).collect())
    };
    let tasks = only("TASKS");
    let variants: Vec<&str> = match only("VARIANTS") {
        Some(v) => VARIANTS
            .iter()
            .copied()
            .filter(|k| v.iter().any(|x| x == k))
            .collect(),
        None => VARIANTS.to_vec(),
    };
    assert!(!variants.is_empty(), "VARIANTS names none of {VARIANTS:?}");
    let keep = |id: &str| tasks.as_ref().is_none_or(|t| t.iter().any(|x| x == id));
    sweep(&keep, &variants, true, seeds).await;
}

/// Writes the Set-of-Mark fixture of `engine/perception/tests/fixtures/som/`: the raw frame,
/// the text mask and the segment masks of the elevator-panel step and the can step of
/// `b1_diet_soda` (seed 1). Run with `--ignored` to regenerate it after a renderer change.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "writes the perception crate's Set-of-Mark fixture"]
async fn write_som_fixture() {
    let bundle = shipped();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("trace");
    let (bb, task) = bundle.task("b1_diet_soda").unwrap();
    let world = BuildingWorld::from_bundle(bb, 0.3).unwrap();
    let SimSet {
        mut backend,
        perception,
        mut judge,
        oracle,
        ..
    } = SimSet::for_task(&bundle, "b1_diet_soda", 1, SimOptions::default()).unwrap();
    let masks = Arc::new(Mutex::new(BTreeMap::new()));
    let segs = Arc::new(Mutex::new(BTreeMap::new()));
    let mut perception = Recording {
        inner: perception.with_ocr(true),
        masks: masks.clone(),
        segments: Some(segs.clone()),
    };
    let spec = TrialSpec {
        instruction: task.instructions[0].clone(),
        task_id: Some("b1_diet_soda".into()),
        building: "b1".into(),
        scene: task.scene.value.clone(),
        seed: 1,
        settings: lossless(Settings::resolve(&bundle, "bumble").unwrap()),
        max_steps: 40,
        out_dir: out.clone(),
        cancel: bumble_vlm::Cancel::new(),
    };
    run_trial(
        TrialParts {
            bundle: &bundle,
            world: &world,
            spec: &spec,
            backend: &mut backend,
            perception: &mut perception,
            vlm: Arc::new(oracle),
            ltm: &LongTermMemory::from_bundle(&bundle),
        },
        Some(&mut judge),
        &mut |_| {},
        None,
    )
    .await;
    let dest = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../perception/tests/fixtures/som");
    std::fs::create_dir_all(&dest).unwrap();
    let journal = std::fs::read_to_string(out.join("journal.jsonl")).unwrap();
    let lines: Vec<serde_json::Value> = journal
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    for (skill, query, name) in [
        ("use_elevator", "buttons", "elevator_panel"),
        ("pick_up_object", "all objects", "can"),
    ] {
        let step = lines
            .iter()
            .find(|v| v["type"] == "decision" && v["skill"] == skill)
            .unwrap()["step"]
            .as_u64()
            .unwrap();
        let obs = lines
            .iter()
            .find(|v| v["type"] == "observe" && v["step"] == step)
            .unwrap();
        let seq = obs["frame_seq"].as_u64().unwrap();
        std::fs::copy(
            out.join(obs["image"].as_str().unwrap()),
            dest.join(format!("{name}_raw.png")),
        )
        .unwrap();
        let text = masks.lock().unwrap().get(&seq).unwrap().clone();
        let (w, h) = (text.width(), text.height());
        image::GrayImage::from_fn(w, h, |x, y| {
            image::Luma([if text.get(x, y) { 255 } else { 0 }])
        })
        .save(dest.join(format!("{name}_text.png")))
        .unwrap();
        let s = segs
            .lock()
            .unwrap()
            .get(&(seq, query.to_string()))
            .unwrap()
            .clone();
        // segment i as grey level i + 1 (0: no segment)
        image::GrayImage::from_fn(w, h, |x, y| {
            image::Luma([s
                .iter()
                .position(|m| m.get(x, y))
                .map_or(0, |i| i as u8 + 1)])
        })
        .save(dest.join(format!("{name}_segments.png")))
        .unwrap();
    }
}
