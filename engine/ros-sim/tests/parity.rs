//! Perception parity: a frame gives the same words in process and through the protocols a robot
//! uses. The decision loop runs trials in process with the oracle on the simulator (OCR stage
//! on, many distractors); every frame and query it perceives is also answered through the
//! simulator's HTTP endpoints (`bumble sim serve --gsam`: Grounded-SAM `POST /segment`, OCR
//! `POST /read`, on 127.0.0.1) by the loop's own clients (`GsamClient`, `OcrClient`), and the
//! option texts and scene descriptions built from either answer
//! (`bumble_perception::scene::View`) must be identical. The options the loop's stage-2
//! prompts show are checked to be exactly the in-process ones, so the words compared are the
//! words the model reads. No DDS: only HTTP on loopback.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use bumble_agent::{Settings, TrialParts, TrialSpec, run_trial};
use bumble_bundle::Bundle;
use bumble_core::{Frame, Perception, PerceptionError, Segment, TextReader, TextReading};
use bumble_memory::LongTermMemory;
use bumble_perception::Perceived;
use bumble_perception::gsam::{GsamClient, GsamOptions};
use bumble_perception::ocr::{OcrClient, OcrOptions};
use bumble_perception::scene::{View, perceived};
use bumble_ros_sim::serve::Published;
use bumble_sim::{Clutter, SimOptions, SimPerception, SimSet};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

fn shipped() -> Bundle {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    match Bundle::load(&root) {
        Ok(b) => b,
        Err(r) => panic!("the shipped bundle does not load:\n{}", r.human()),
    }
}

/// What one frame and query gave on both paths.
#[derive(Debug, Default)]
struct Tally {
    /// (frame, query) pairs compared.
    views: usize,
    /// Options compared.
    options: usize,
    /// Options that say what the OCR stage read.
    reads: usize,
    /// Differences found (must stay empty).
    differences: Vec<String>,
    /// The in-process options by (frame, query).
    in_process: BTreeMap<(u64, String), Vec<(String, String)>>,
}

/// The simulator's perception (the loop's), comparing every answer with the HTTP path's.
struct Compare {
    inner: SimPerception,
    published: Arc<Mutex<Published>>,
    gsam: GsamClient,
    ocr: OcrClient,
    tally: Arc<Mutex<Tally>>,
}

fn words(
    perceived: &[Perceived],
    texts: &[TextReading],
    frame: &Frame,
    query: &str,
) -> (Vec<(String, String)>, String) {
    let view = View {
        perceived,
        texts,
        width_px: frame.width,
        height_px: frame.height,
        query,
    };
    (view.options(), view.describe(true))
}

impl Perception for Compare {
    fn label(&self) -> String {
        self.inner.label()
    }

    fn segments(&mut self, frame: &Frame, query: &str) -> Result<Vec<Segment>, PerceptionError> {
        let here = self.inner.segments(frame, query)?;
        let here_texts = self.inner.read_text(frame)?.unwrap_or_default();
        // the endpoint answers from the frame the simulator published last: publish this one
        self.published.lock().unwrap().frame = Some(frame.clone());
        let wire = self.gsam.segments(frame, query)?;
        let wire_texts = self.ocr.read(frame)?;
        let a = perceived(frame, here.clone(), query);
        let b = perceived(frame, wire, query);
        let (opts_a, scene_a) = words(&a, &here_texts, frame, query);
        let (opts_b, scene_b) = words(&b, &wire_texts, frame, query);
        let mut t = self.tally.lock().unwrap();
        t.views += 1;
        t.options += opts_a.len();
        t.reads += opts_a
            .iter()
            .filter(|(_, o)| o.contains(" reads \""))
            .count();
        let what = format!("frame {} `{query}`", frame.seq);
        if opts_a.len() != opts_b.len() {
            t.differences.push(format!(
                "{what}: {} options in process, {} over HTTP",
                opts_a.len(),
                opts_b.len()
            ));
        }
        for (x, y) in opts_a.iter().zip(&opts_b) {
            if x != y {
                t.differences
                    .push(format!("{what}: in process `{x:?}`, over HTTP `{y:?}`"));
            }
        }
        if scene_a != scene_b {
            t.differences.push(format!(
                "{what}: scene descriptions differ:\n{scene_a}\n---\n{scene_b}"
            ));
        }
        if here_texts != wire_texts {
            t.differences.push(format!(
                "{what}: OCR in process {here_texts:?}, over HTTP {wire_texts:?}"
            ));
        }
        t.in_process.insert((frame.seq, query.to_string()), opts_a);
        Ok(here)
    }

    fn read_text(&mut self, frame: &Frame) -> Result<Option<Vec<TextReading>>, PerceptionError> {
        self.inner.read_text(frame)
    }
}

/// The `- ID: TEXT` option lines of a stage-2 prompt file.
fn prompt_options(text: &str) -> Vec<(String, String)> {
    let Some(at) = text.find("\nOptions:\n") else {
        return Vec::new();
    };
    text[at + 10..]
        .lines()
        .take_while(|l| l.starts_with("- "))
        .filter_map(|l| {
            let (id, rest) = l[2..].split_once(": ")?;
            Some((id.to_string(), rest.to_string()))
        })
        .collect()
}

async fn trial(
    bundle: &Bundle,
    task_id: &str,
    variant: &str,
    seed: u64,
    tally: &Arc<Mutex<Tally>>,
) {
    let (bb, task) = bundle.task(task_id).expect("task");
    let world =
        bumble_world::BuildingWorld::from_bundle(bb, bundle.manifest.robot.footprint_radius_m)
            .expect("world");
    let SimSet {
        mut backend,
        perception,
        mut judge,
        oracle,
        ..
    } = SimSet::for_task(
        bundle,
        task_id,
        seed,
        SimOptions {
            clutter: Some(Clutter::Many),
            ..SimOptions::default()
        },
    )
    .expect("sim");
    let inner = perception.with_ocr(true);
    let published = Arc::new(Mutex::new(Published::default()));
    let segmenter: bumble_ros_sim::gsam_server::Segmenter = Arc::new(Mutex::new(inner.clone()));
    let addr = bumble_ros_sim::gsam_server::start(
        "127.0.0.1:0".parse().unwrap(),
        published.clone(),
        segmenter,
    )
    .expect("endpoint");
    let url = format!("http://{addr}");
    let mut perception = Compare {
        inner,
        published,
        gsam: GsamClient::new(&url, GsamOptions::default()).expect("gsam client"),
        ocr: OcrClient::new(&url, OcrOptions::default()).expect("ocr client"),
        tally: tally.clone(),
    };
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("trace");
    let spec = TrialSpec {
        instruction: task.instructions[0].clone(),
        task_id: Some(task_id.to_string()),
        building: bb.config.name.value.clone(),
        scene: task.scene.value.clone(),
        seed,
        settings: Settings::resolve(bundle, variant).expect("variant"),
        max_steps: 40,
        out_dir: out.clone(),
        cancel: bumble_vlm::Cancel::new(),
    };
    let result = run_trial(
        TrialParts {
            bundle,
            world: &world,
            spec: &spec,
            backend: &mut backend,
            perception: &mut perception,
            vlm: Arc::new(oracle),
            ltm: &LongTermMemory::from_bundle(bundle),
        },
        Some(&mut judge),
        &mut |_| {},
        None,
    )
    .await;
    assert_eq!(
        result.success,
        Some(true),
        "{task_id} {variant} seed {seed}: {}",
        result.reason
    );
    // the options the model read are the in-process words of that step's frame and query
    let journal = std::fs::read_to_string(out.join("journal.jsonl")).unwrap();
    let lines: Vec<serde_json::Value> = journal
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let seq_of = |step: u64| {
        lines
            .iter()
            .find(|v| v["type"] == "observe" && v["step"] == step)
            .and_then(|v| v["frame_seq"].as_u64())
            .unwrap()
    };
    let mut checked = 0;
    for v in lines
        .iter()
        .filter(|v| v["type"] == "prompt" && v["stage"] == "parameter")
    {
        let step = v["step"].as_u64().unwrap();
        let decision = lines
            .iter()
            .find(|d| d["type"] == "decision" && d["step"] == step)
            .unwrap();
        let skill = decision["skill"].as_str().unwrap();
        let param = v["parameter"].as_str().unwrap();
        let Some(query) = bundle
            .skills
            .iter()
            .find(|s| s.name == skill)
            .and_then(|s| s.parameters.get(param))
            .and_then(|p| p.generator.segments_query())
        else {
            continue;
        };
        if variant == "no_som" {
            continue; // the model names the object in words: no options
        }
        let text = std::fs::read_to_string(out.join(v["file"].as_str().unwrap())).unwrap();
        let shown = prompt_options(&text);
        let t = tally.lock().unwrap();
        let Some(ours) = t.in_process.get(&(seq_of(step), query.to_string())) else {
            assert!(
                shown.is_empty(),
                "{task_id} step {step}: options shown for a query never perceived"
            );
            continue;
        };
        assert_eq!(&shown, ours, "{task_id} {variant} step {step} `{param}`");
        checked += 1;
    }
    if variant != "no_som" {
        assert!(checked > 0, "{task_id}: no segments parameter was asked");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_frame_gives_the_same_option_texts_in_process_and_over_the_robots_protocols() {
    let bundle = shipped();
    let tally = Arc::new(Mutex::new(Tally::default()));
    for (task, variant) in [
        ("b1_diet_soda", "bumble"),
        ("b1_diet_soda", "no_som"),
        ("b2_marker_sky", "inner_monologue"),
        ("b1_chairs", "bumble"),
    ] {
        trial(&bundle, task, variant, 1, &tally).await;
    }
    let t = tally.lock().unwrap();
    eprintln!(
        "{} views, {} options, {} of them with OCR text",
        t.views, t.options, t.reads
    );
    assert!(t.differences.is_empty(), "{}", t.differences.join("\n"));
    assert!(t.views >= 20 && t.options >= 50, "{t:?}");
    assert!(t.reads > 0, "some option says what the OCR stage read");
}
