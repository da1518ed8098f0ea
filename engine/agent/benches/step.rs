//! The real decision step (`cargo bench -p bumble-agent --bench step`): one step of the loop's
//! own code ([`bumble_agent::Stepper`] — observe, perceive, select skill, estimate, guard,
//! execute, remember), through request serialisation (the OpenAI-compatible provider's own
//! image preparation and body builder, up to the bytes it would POST: [`bumble_vlm::DryRun`])
//! and the trace writes (journal, prompts, images), on three frames — the simulator render, a
//! real photo (`fixtures/coffee.png`, CC0) and noise — at 640×480 and 1280×720, with 0 / 5 / 20
//! steps of history and 5 / 25 / 100 segments. What stands in for the outside world answers
//! from memory: the camera returns the frame (a fresh buffer each step, as a robot's does),
//! Grounded-SAM is asked through the real client's body building and JSON serialisation
//! ([`bumble_perception::gsam::DryRun`]: the frame as the trace's encode of it, base64) and
//! answers with run-length masks decoded by the client's own code, the VLM's answers are
//! canned (pick up the first object). The step is measured from
//! observe to remember; `ms` is the median over the measured steps, `bytes` the stage-1
//! request body (the one that carries history images).
//!
//! `cargo bench -p bumble-agent --bench step -- camera 1280x720` runs the configurations whose
//! line contains every word given; `--format=png|jpeg` overrides `vlm.image_format` and
//! `--steps=N` sets how many steps are measured per configuration (default 15). Run without `--bench` (as `cargo test --benches` does) it
//! runs one small configuration as a smoke test. The old figure, the engine core without I/O,
//! is `--bench core`.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)] // bench setup

use async_trait::async_trait;
use bumble_agent::{Settings, Stepper, TrialParts, TrialSpec};
use bumble_bundle::Bundle;
use bumble_core::vlm::{Query, Usage, VlmError, VlmProvider, VlmRequest, VlmResponse};
use bumble_core::{BackendError, Observation, Outcome, PrimitiveCall, RobotBackend};
use bumble_geom::Mask;
use bumble_geom::mask::PixelBox;
use bumble_memory::LongTermMemory;
use bumble_perception::gsam::{self, SegmentResponse, WireSegment};
use bumble_vlm::{DryRun, ProviderContext, VlmSpec};
use bumble_world::BuildingWorld;
use rand::{Rng, SeedableRng};
use serde_json::json;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

const TASK: &str = "b1_diet_soda_cluttered";

/// The camera: the same picture every step, in a fresh buffer (a robot's frame is new memory).
struct Camera {
    template: Observation,
    seq: u64,
}

impl RobotBackend for Camera {
    fn label(&self) -> String {
        "bench camera (a fixed frame)".into()
    }
    fn observe(&mut self) -> Result<Observation, BackendError> {
        self.seq += 1;
        let mut obs = self.template.clone();
        obs.frame.seq = self.seq;
        obs.frame.rgb = Arc::new(self.template.frame.rgb.as_ref().clone());
        Ok(obs)
    }
    fn execute(&mut self, _call: &PrimitiveCall) -> Outcome {
        Outcome::ok()
    }
}

/// The VLM's answers: pick up, then the first candidate.
struct Answers;

#[async_trait]
impl VlmProvider for Answers {
    fn label(&self) -> String {
        "bench answers".into()
    }
    async fn complete(&self, request: &VlmRequest) -> Result<VlmResponse, VlmError> {
        let text = match &request.query {
            Query::SkillSelection { .. } => json!({
                "reasoning": "The cup is on the table in front of the robot, within reach.",
                "subtask": "pick up the cup on the table",
                "skill_name": "pick_up_object"}),
            Query::Parameter {
                parameter,
                candidates,
                ..
            } => json!({
                "reasoning": "Mark 0 is the cup.",
                parameter.as_str(): candidates.first().map(|c| c.id.clone()).unwrap_or_default()}),
            other => return Err(VlmError::Config(format!("unexpected query {other:?}"))),
        };
        Ok(VlmResponse {
            text: text.to_string(),
            json: None,
            model: "gpt-4o".into(),
            usage: Usage {
                input_tokens: 1500,
                output_tokens: 60,
                ..Default::default()
            },
            latency_ms: 0,
            retries: 0,
            meta: BTreeMap::new(),
            discarded: Vec::new(),
        })
    }
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The simulator's first observation of the task at `w`×`h` (the robot's state and camera
/// come from it for every frame kind).
fn sim_observation(bundle: &Bundle, w: u32, h: u32) -> Observation {
    let mut bundle = bundle.clone();
    bundle.manifest.robot.camera.width_px = w;
    bundle.manifest.robot.camera.height_px = h;
    let mut set = bumble_sim::SimSet::for_task(&bundle, TASK, 1, Default::default())
        .unwrap_or_else(|e| panic!("sim: {e}"));
    set.backend.observe().expect("sim observes")
}

/// The photo cropped to the aspect of `w`×`h` (centred) and resized to it.
fn photo(w: u32, h: u32) -> Vec<u8> {
    let img =
        image::open(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("benches/fixtures/coffee.png"))
            .expect("benches/fixtures/coffee.png")
            .to_rgb8();
    let (pw, ph) = img.dimensions();
    let (cw, ch) = if pw * h > ph * w {
        (ph * w / h, ph)
    } else {
        (pw, pw * h / w)
    };
    let crop = image::imageops::crop_imm(&img, (pw - cw) / 2, (ph - ch) / 2, cw, ch).to_image();
    image::imageops::resize(&crop, w, h, image::imageops::FilterType::Lanczos3).into_raw()
}

fn noise(w: u32, h: u32) -> Vec<u8> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    (0..w * h * 3).map(|_| rng.random::<u8>()).collect()
}

/// `n` segments on a grid (best first), as Grounded-SAM sends them: boxes and RLE masks.
fn gsam_response(w: u32, h: u32, n: u32) -> SegmentResponse {
    let cols = (n as f64).sqrt().ceil() as u32;
    let rows = n.div_ceil(cols);
    let (cw, ch) = (w / cols, h / rows);
    let segments = (0..n)
        .map(|i| {
            let (c, r) = (i % cols, i / cols);
            let b = PixelBox {
                x_min: c * cw + cw / 5,
                y_min: r * ch + ch / 5,
                x_max: c * cw + cw * 4 / 5,
                y_max: r * ch + ch * 4 / 5,
            };
            WireSegment {
                label: if i == 0 { "cup" } else { "object" }.into(),
                score: 0.95 - f64::from(i) * 0.005,
                bbox: [b.x_min, b.y_min, b.x_max, b.y_max].map(f64::from),
                mask_rle: Some(gsam::encode_rle(&Mask::from_box(w, h, b))),
            }
        })
        .collect();
    SegmentResponse {
        segments,
        error: None,
    }
}

struct Config {
    frame: &'static str,
    w: u32,
    h: u32,
    history: u32,
    segments: u32,
}

impl Config {
    fn line(&self) -> String {
        format!(
            "step frame={} size={}x{} history={} segments={}",
            self.frame, self.w, self.h, self.history, self.segments
        )
    }
}

struct Measured {
    ms: f64,
    bytes: u64,
}

#[allow(clippy::too_many_arguments)]
fn measure(
    rt: &tokio::runtime::Runtime,
    bundle: &Bundle,
    world: &BuildingWorld,
    ltm: &LongTermMemory,
    template: &Observation,
    cfg: &Config,
    steps: usize,
    format: Option<&str>,
    dir: &std::path::Path,
) -> Measured {
    let mut settings = Settings::resolve(bundle, "bumble").expect("variant bumble");
    settings.memory.history_steps = cfg.history as usize;
    if let Some(f) = format {
        settings.vlm.image_format = f.to_string();
    }
    let spec = TrialSpec {
        instruction: "Bring me the cup from the table".into(),
        task_id: None,
        building: template.state.building.clone(),
        scene: "bench".into(),
        seed: 1,
        settings: settings.clone(),
        max_steps: 1000,
        out_dir: dir.to_path_buf(),
        cancel: bumble_vlm::Cancel::new(),
    };
    let mut camera = Camera {
        template: template.clone(),
        seq: 0,
    };
    let mut perception = gsam::DryRun::new(
        &gsam::GsamOptions::default(),
        gsam_response(cfg.w, cfg.h, cfg.segments),
    );
    let ctx = ProviderContext::new(&settings.vlm).with_env(|_| None);
    let vlm = Arc::new(
        DryRun::new(
            &VlmSpec::http("openai", "gpt-4o", Some("http://127.0.0.1:9/v1")),
            &settings.vlm,
            &ctx,
            Arc::new(Answers),
        )
        .expect("dry run"),
    );
    let mut stepper = Stepper::start(TrialParts {
        bundle,
        world,
        spec: &spec,
        backend: &mut camera,
        perception: &mut perception,
        vlm: vlm.clone(),
        ltm,
    })
    .expect("stepper");
    let mut step = || {
        let t0 = Instant::now();
        rt.block_on(stepper.step(&mut |_| {})).expect("step");
        t0.elapsed().as_secs_f64() * 1e3
    };
    // fill the history, then one more step so every cache is as warm as it gets in a trial
    for _ in 0..=cfg.history {
        step();
    }
    vlm.take_body_bytes();
    let mut ms: Vec<f64> = (0..steps).map(|_| step()).collect();
    ms.sort_by(f64::total_cmp);
    let bytes = vlm.take_body_bytes();
    Measured {
        ms: ms[ms.len() / 2],
        // each step asks twice (skill, then the object): the first carries the history
        bytes: bytes.first().copied().unwrap_or(0),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let bench = args.iter().any(|a| a == "--bench");
    let words: Vec<&String> = args.iter().filter(|a| !a.starts_with('-')).collect();
    let option = |name: &str| {
        args.iter()
            .find_map(|a| a.strip_prefix(&format!("--{name}=")).map(str::to_string))
    };
    let format = option("format");
    let bundle = Bundle::load(&repo()).unwrap_or_else(|r| panic!("bundle:\n{}", r.human()));
    let (bb, _) = bundle.task(TASK).expect("task");
    let world =
        BuildingWorld::from_bundle(bb, bundle.manifest.robot.footprint_radius_m).expect("world");
    let ltm = LongTermMemory::from_bundle(&bundle);
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime");
    let tmp = tempfile::tempdir().expect("tmp");

    let sizes: &[(u32, u32)] = if bench {
        &[(640, 480), (1280, 720)]
    } else {
        &[(640, 480)]
    };
    let (histories, counts, steps): (&[u32], &[u32], usize) = if bench {
        (
            &[0, 5, 20],
            &[5, 25, 100],
            option("steps").and_then(|s| s.parse().ok()).unwrap_or(15),
        )
    } else {
        (&[1], &[5], 2)
    };
    let frames: &[&str] = if bench {
        &["sim", "camera", "noise"]
    } else {
        &["camera"]
    };
    let mut rows = Vec::new();
    for &(w, h) in sizes {
        let sim = sim_observation(&bundle, w, h);
        for &frame in frames {
            let mut template = sim.clone();
            if frame != "sim" {
                template.frame.rgb = Arc::new(if frame == "camera" {
                    photo(w, h)
                } else {
                    noise(w, h)
                });
                // a depth camera's: a table 0.9 m away, 3.8 % of the pixels invalid
                template.frame.depth_m = Arc::new(
                    (0..w * h)
                        .map(|i| if i % 26 == 0 { f32::NAN } else { 0.9 })
                        .collect(),
                );
            }
            for &history in histories {
                for &segments in counts {
                    let cfg = Config {
                        frame,
                        w,
                        h,
                        history,
                        segments,
                    };
                    let line = cfg.line();
                    if !words.iter().all(|w| line.contains(w.as_str())) {
                        continue;
                    }
                    let dir = tmp
                        .path()
                        .join(format!("{frame}-{w}x{h}-{history}-{segments}"));
                    let m = measure(
                        &rt,
                        &bundle,
                        &world,
                        &ltm,
                        &template,
                        &cfg,
                        steps,
                        format.as_deref(),
                        &dir,
                    );
                    println!("{line} ms={:.2} bytes={}", m.ms, m.bytes);
                    rows.push((cfg, m));
                }
            }
        }
    }
    println!();
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!(
        "vlm.image_format {} (JPEG by {} on up to {} threads), {steps} measured steps per \
         configuration, load average {}",
        format
            .as_deref()
            .unwrap_or(&bundle.manifest.vlm.image_format),
        bumble_agent::jpeg::Backend::best().name(),
        bumble_agent::images::encode_threads(),
        load.split_whitespace()
            .take(3)
            .collect::<Vec<_>>()
            .join(" ")
    );
    println!("| frame | size | segments | ms h=0 | ms h=5 | ms h=20 | MB h=0 | MB h=5 | MB h=20 |");
    println!("|---|---|---|---|---|---|---|---|---|");
    let mut keys: Vec<(&str, u32, u32, u32)> = Vec::new();
    for (c, _) in &rows {
        let key = (c.frame, c.w, c.h, c.segments);
        if !keys.contains(&key) {
            keys.push(key);
        }
    }
    for (frame, w, h, segments) in keys {
        let cell = |history: u32, f: &dyn Fn(&Measured) -> String| {
            rows.iter()
                .find(|(c, _)| {
                    (c.frame, c.w, c.h, c.segments, c.history) == (frame, w, h, segments, history)
                })
                .map(|(_, m)| f(m))
                .unwrap_or_else(|| "-".into())
        };
        let ms = |m: &Measured| format!("{:.2}", m.ms);
        let mb = |m: &Measured| format!("{:.3}", m.bytes as f64 / 1e6);
        println!(
            "| {frame} | {w}x{h} | {segments} | {} | {} | {} | {} | {} | {} |",
            cell(0, &ms),
            cell(5, &ms),
            cell(20, &ms),
            cell(0, &mb),
            cell(5, &mb),
            cell(20, &mb),
        );
    }
}
