//! Test fixtures: a small two-floor bundle built in a temp dir (the shipped skills and prompts
//! plus a test building with generated maps), a scripted robot backend, a scripted perception
//! and a scripted VLM provider (real trait implementations that return given data).
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use async_trait::async_trait;
use bumble_agent::{Settings, StepEvent, TrialParts, TrialResult, TrialSpec, run_trial};
use bumble_bundle::Bundle;
use bumble_core::vlm::{Part, Query, VlmError, VlmProvider, VlmRequest, VlmResponse};
use bumble_core::{
    BackendError, Frame, Observation, Outcome, Perception, PerceptionError, PrimitiveCall,
    RobotBackend, RobotState, Segment,
};
use bumble_geom::mask::PixelBox;
use bumble_geom::{Camera, HeadMount, Intrinsics, Mask, OccupancyGrid, Pose2};
use bumble_memory::LongTermMemory;
use bumble_world::BuildingWorld;
use serde_json::json;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

pub const W: u32 = 640;
pub const H: u32 = 480;

pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The shipped bundle (the repository root).
pub fn shipped() -> Bundle {
    match Bundle::load(&repo_root()) {
        Ok(b) => b,
        Err(r) => panic!("the shipped bundle does not load:\n{}", r.human()),
    }
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).unwrap();
        }
    }
}

/// A bundle: the shipped skills.d, prompts.d and bumble.yaml variants, plus building `tb`.
pub fn fixture_bundle(
    dir: &Path,
    extra_skills: &[(&str, &str)],
    memory: &[(&str, &str)],
) -> Bundle {
    let root = repo_root();
    copy_dir(&root.join("skills.d"), &dir.join("skills.d"));
    copy_dir(&root.join("prompts.d"), &dir.join("prompts.d"));
    for (name, yaml) in extra_skills {
        std::fs::write(dir.join("skills.d").join(name), yaml).unwrap();
    }
    std::fs::write(
        dir.join("bumble.yaml"),
        "memory: { history_images: 3, history_steps: 30, top_k: 3 }\nvlm: { max_attempts: 3 }\nvariants:\n  bumble: {}\n  come: { long_term_memory: false }\n  inner_monologue: { images: false, long_term_memory: false }\n  no_cot: { chain_of_thought: false }\n  no_som: { set_of_marks: false }\n",
    )
    .unwrap();
    if !memory.is_empty() {
        std::fs::create_dir_all(dir.join("memory.d")).unwrap();
        for (name, yaml) in memory {
            std::fs::write(dir.join("memory.d").join(name), yaml).unwrap();
        }
    }
    let b = dir.join("buildings.d/tb");
    std::fs::create_dir_all(b.join("maps")).unwrap();
    std::fs::create_dir_all(b.join("landmarks")).unwrap();
    for floor in [1, 2] {
        // 12 m x 8 m, 0.1 m cells, walls around the border.
        let (w, h) = (120u32, 80u32);
        let mut data = vec![0i8; (w * h) as usize];
        for y in 0..h {
            for x in 0..w {
                if x < 2 || y < 2 || x >= w - 2 || y >= h - 2 {
                    data[(y * w + x) as usize] = 100;
                }
            }
        }
        let grid = OccupancyGrid::new(w, h, 0.1, Pose2::new(0.0, 0.0, 0.0), data).unwrap();
        grid.save(&b.join(format!("maps/floor{floor}.yaml")))
            .unwrap();
    }
    let landmarks = [
        ("lobby_1", 1, [2.0, 4.0, 0.0]),
        ("kitchen_1", 1, [9.0, 4.0, 0.0]),
        ("elevator_1", 1, [1.0, 1.0, 0.0]),
        ("office_2", 2, [6.0, 4.0, 0.0]),
        ("elevator_2", 2, [1.0, 1.0, 0.0]),
    ];
    for (i, (id, _, _)) in landmarks.iter().enumerate() {
        let img = image::RgbImage::from_pixel(
            64,
            48,
            image::Rgb([40 * i as u8, 120, 200 - 30 * i as u8]),
        );
        img.save(b.join(format!("landmarks/{id}.png"))).unwrap();
    }
    let mut yaml = String::from(
        "name: tb\nfloors:\n  - { id: 1, name: Ground, map: maps/floor1.yaml }\n  - { id: 2, name: Upper, map: maps/floor2.yaml }\nlandmarks:\n",
    );
    for (id, floor, p) in landmarks {
        let room = id.split('_').next().unwrap();
        let elev = if id.starts_with("elevator") {
            ", elevator: main"
        } else {
            ""
        };
        yaml.push_str(&format!(
            "  - {{ id: {id}, floor: {floor}, pose: [{}, {}, {}], image: landmarks/{id}.png, room: {room}{elev} }}\n",
            p[0], p[1], p[2]
        ));
    }
    yaml.push_str("edges:\n  - { from: lobby_1, to: kitchen_1 }\n  - { from: lobby_1, to: elevator_1 }\n  - { from: office_2, to: elevator_2 }\n  - { from: elevator_1, to: elevator_2, via: main }\nelevators:\n  - id: main\n    stops:\n      - { floor: 1, cab: [1.0, 1.0, 0.0], door: [1.0, 1.5] }\n      - { floor: 2, cab: [1.0, 1.0, 0.0], door: [1.0, 1.5] }\n");
    std::fs::write(b.join("building.yaml"), yaml).unwrap();
    match Bundle::load(dir) {
        Ok(b) => b,
        Err(r) => panic!("fixture bundle does not load:\n{}", r.human()),
    }
}

pub fn world(bundle: &Bundle) -> BuildingWorld {
    BuildingWorld::from_bundle(&bundle.buildings["tb"], 0.3).expect("world")
}

pub fn camera() -> Camera {
    Camera {
        intrinsics: Intrinsics::from_hfov(W, H, 70f64.to_radians()),
        mount: HeadMount {
            height_m: 1.2,
            pan_rad: 0.0,
            tilt_rad: 20f64.to_radians(),
        }
        .into(),
    }
}

/// A deterministic textured frame with depth `depth_m` everywhere (NaN allowed).
pub fn frame(seq: u64, pose: Pose2, depth_m: f32) -> Frame {
    let mut rgb = Vec::with_capacity((W * H * 3) as usize);
    for y in 0..H {
        for x in 0..W {
            let shade = ((x / 40 + y / 40) % 2) as u8;
            rgb.extend_from_slice(&[
                90 + 60 * shade,
                (y % 256) as u8 / 2 + 60,
                150 - 40 * shade + (seq % 7) as u8,
            ]);
        }
    }
    Frame {
        seq,
        width: W,
        height: H,
        rgb: Arc::new(rgb),
        depth_m: Arc::new(vec![depth_m; (W * H) as usize]),
        camera: camera(),
        base_pose: pose,
    }
}

/// A robot that does what it is told, except failures a test scripts by primitive name.
pub struct ScriptedBackend {
    pub state: RobotState,
    pub seq: u64,
    pub depth_m: f32,
    pub calls: Arc<Mutex<Vec<PrimitiveCall>>>,
    pub fail: BTreeMap<&'static str, String>,
    /// Primitives whose call finds the robot unreachable ([`Outcome::unreachable`]).
    pub unreachable: BTreeMap<&'static str, String>,
}

impl ScriptedBackend {
    pub fn new() -> Self {
        ScriptedBackend {
            state: RobotState {
                building: "tb".into(),
                floor: 1,
                floor_name: Some("Ground".into()),
                pose: Pose2::new(2.0, 4.0, 0.0),
                nearest_landmark: Some("lobby_1".into()),
                holding: false,
                in_elevator: None,
            },
            seq: 0,
            depth_m: 1.0,
            calls: Arc::new(Mutex::new(Vec::new())),
            fail: BTreeMap::new(),
            unreachable: BTreeMap::new(),
        }
    }
}

impl RobotBackend for ScriptedBackend {
    fn label(&self) -> String {
        "scripted test robot".into()
    }
    fn observe(&mut self) -> Result<Observation, BackendError> {
        self.seq += 1;
        Ok(Observation {
            frame: frame(self.seq, self.state.pose, self.depth_m),
            state: self.state.clone(),
        })
    }
    fn execute(&mut self, call: &PrimitiveCall) -> Outcome {
        self.calls.lock().unwrap().push(call.clone());
        if let Some(reason) = self.fail.get(call.name()) {
            return Outcome::fail(bumble_core::FailureKind::OutOfReach, reason.clone());
        }
        if let Some(reason) = self.unreachable.get(call.name()) {
            return Outcome::unreachable(reason.clone());
        }
        match call {
            PrimitiveCall::NavigateToPose { landmark, pose, .. } => {
                self.state.pose = *pose;
                self.state.nearest_landmark = landmark.clone();
            }
            PrimitiveCall::Pick { .. } => self.state.holding = true,
            _ => {}
        }
        Outcome::ok()
    }
}

/// Boxes (x0, y0, x1, y1) with tags, per query; every query not listed returns `default`.
pub struct ScriptedPerception {
    pub by_query: BTreeMap<String, Vec<(PixelBox, Vec<String>, f32)>>,
    pub default: Vec<(PixelBox, Vec<String>, f32)>,
    pub queries: Arc<Mutex<Vec<String>>>,
}

pub fn bx(x0: u32, y0: u32, x1: u32, y1: u32) -> PixelBox {
    PixelBox {
        x_min: x0,
        y_min: y0,
        x_max: x1,
        y_max: y1,
    }
}

/// `n` boxes in a grid across the image.
pub fn grid_boxes(n: usize) -> Vec<(PixelBox, Vec<String>, f32)> {
    (0..n)
        .map(|i| {
            let (c, r) = ((i % 8) as u32, (i / 8) as u32);
            (
                bx(10 + c * 78, 10 + r * 90, 60 + c * 78, 70 + r * 90),
                vec![],
                0.9 - i as f32 * 0.001,
            )
        })
        .collect()
}

impl ScriptedPerception {
    pub fn new(default: Vec<(PixelBox, Vec<String>, f32)>) -> Self {
        ScriptedPerception {
            by_query: BTreeMap::new(),
            default,
            queries: Arc::new(Mutex::new(Vec::new())),
        }
    }
}

impl Perception for ScriptedPerception {
    fn label(&self) -> String {
        "scripted test perception".into()
    }
    fn segments(&mut self, frame: &Frame, query: &str) -> Result<Vec<Segment>, PerceptionError> {
        self.queries.lock().unwrap().push(query.to_string());
        let boxes = self.by_query.get(query).unwrap_or(&self.default);
        Ok(boxes
            .iter()
            .map(|(b, tags, score)| Segment {
                label: if query == "all objects" {
                    "objects".into()
                } else {
                    query.into()
                },
                score: *score,
                bbox: *b,
                mask: Arc::new(Mask::from_box(frame.width, frame.height, *b)),
                tags: tags.clone(),
            })
            .collect())
    }
}

type Responder = Box<dyn Fn(&VlmRequest, usize) -> Result<String, VlmError> + Send + Sync>;

/// A provider answering each request with a responder's text (call index from 0).
pub struct ScriptedVlm {
    pub respond: Responder,
    pub requests: Mutex<Vec<VlmRequest>>,
}

impl ScriptedVlm {
    pub fn new(
        respond: impl Fn(&VlmRequest, usize) -> Result<String, VlmError> + Send + Sync + 'static,
    ) -> Arc<Self> {
        Arc::new(ScriptedVlm {
            respond: Box::new(respond),
            requests: Mutex::new(Vec::new()),
        })
    }
    /// Answers in order from a list; past its end, `{"subtask": "stop", "skill_name": "done"}`.
    pub fn sequence(answers: Vec<String>) -> Arc<Self> {
        ScriptedVlm::new(move |_, i| {
            Ok(answers.get(i).cloned().unwrap_or_else(|| {
                r#"{"reasoning": "finished", "subtask": "stop", "skill_name": "done"}"#.into()
            }))
        })
    }
    pub fn requests(&self) -> Vec<VlmRequest> {
        self.requests.lock().unwrap().clone()
    }
}

#[async_trait]
impl VlmProvider for ScriptedVlm {
    fn label(&self) -> String {
        "scripted test vlm".into()
    }
    async fn complete(&self, request: &VlmRequest) -> Result<VlmResponse, VlmError> {
        let i = {
            let mut r = self.requests.lock().unwrap();
            r.push(request.clone());
            r.len() - 1
        };
        let text = (self.respond)(request, i)?;
        Ok(VlmResponse {
            text,
            json: None,
            model: "scripted".into(),
            usage: bumble_core::vlm::Usage {
                input_tokens: 100,
                output_tokens: 10,
                ..Default::default()
            },
            latency_ms: 1,
            retries: 0,
            meta: BTreeMap::new(),
            discarded: Vec::new(),
        })
    }
}

pub fn spec(bundle: &Bundle, dir: &Path, variant: &str, max_steps: u32) -> TrialSpec {
    TrialSpec {
        instruction: "Bring me a diet soda from the kitchen".into(),
        task_id: None,
        building: "tb".into(),
        scene: "test".into(),
        seed: 1,
        settings: Settings::resolve(bundle, variant).expect("variant"),
        max_steps,
        out_dir: dir.to_path_buf(),
        cancel: bumble_vlm::Cancel::new(),
    }
}

/// The oracle's trial of `task_id` (first instruction, `seed`) on the simulator of `options`
/// under `variant`, written to `out`, with the simulator's OCR stage on or off and the task's
/// step budget unless `max_steps` says otherwise: its result and the simulator (for what a test
/// checks of it afterwards).
#[allow(clippy::too_many_arguments)]
pub async fn oracle_trial(
    bundle: &Bundle,
    task_id: &str,
    seed: u64,
    variant: &str,
    max_steps: Option<u32>,
    ocr: bool,
    options: bumble_sim::SimOptions,
    out: &Path,
) -> (TrialResult, bumble_sim::SimHandle) {
    let (bb, task) = bundle.task(task_id).unwrap();
    let world = BuildingWorld::from_bundle(bb, bundle.manifest.robot.footprint_radius_m).unwrap();
    let bumble_sim::SimSet {
        mut backend,
        perception,
        mut judge,
        oracle,
        handle,
    } = bumble_sim::SimSet::for_task(bundle, task_id, seed, options).unwrap();
    let mut perception = perception.with_ocr(ocr);
    let spec = TrialSpec {
        instruction: task.instructions[0].clone(),
        task_id: Some(task_id.into()),
        building: bb.config.name.value.clone(),
        scene: task.scene.value.clone(),
        seed,
        settings: Settings::resolve(bundle, variant).unwrap(),
        max_steps: max_steps
            .or(task.max_steps)
            .unwrap_or(bundle.manifest.defaults.max_steps),
        out_dir: out.to_path_buf(),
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
    (result, handle)
}

pub struct Run {
    pub result: TrialResult,
    pub events: Vec<StepEvent>,
    pub journal: Vec<serde_json::Value>,
}

pub async fn run(
    bundle: &Bundle,
    spec: &TrialSpec,
    backend: &mut ScriptedBackend,
    perception: &mut ScriptedPerception,
    vlm: Arc<dyn VlmProvider>,
) -> Run {
    let world = world(bundle);
    let ltm = LongTermMemory::from_bundle(bundle);
    let mut events = Vec::new();
    let result = run_trial(
        TrialParts {
            bundle,
            world: &world,
            spec,
            backend,
            perception,
            vlm,
            ltm: &ltm,
        },
        None,
        &mut |e| events.push(e.clone()),
        None,
    )
    .await;
    let journal = journal(&spec.out_dir);
    Run {
        result,
        events,
        journal,
    }
}

pub fn journal(dir: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join("journal.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

pub fn lines<'a>(j: &'a [serde_json::Value], kind: &str) -> Vec<&'a serde_json::Value> {
    j.iter().filter(|l| l["type"] == kind).collect()
}

/// Images attached to a request.
pub fn image_count(r: &VlmRequest) -> usize {
    r.messages
        .iter()
        .flat_map(|m| &m.parts)
        .filter(|p| matches!(p, Part::Image(_)))
        .count()
}

/// The text of a request's user message.
pub fn user_text(r: &VlmRequest) -> String {
    r.messages
        .iter()
        .filter(|m| m.role == bumble_core::vlm::Role::User)
        .flat_map(|m| &m.parts)
        .filter_map(|p| match p {
            Part::Text { text } => Some(text.as_str()),
            Part::Image(_) | Part::CacheBreak => None,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// A responder that plays a plan: per step the skill and, per parameter, the candidate id
/// (after the plan: `done`).
pub fn plan(
    steps: Vec<(&'static str, Vec<(&'static str, &'static str)>)>,
) -> impl Fn(&VlmRequest, usize) -> Result<String, VlmError> {
    plan_with(steps, false)
}

/// [`plan`]; with `free_text`, `segments` parameters are answered in words ("the red can").
pub fn plan_with(
    steps: Vec<(&'static str, Vec<(&'static str, &'static str)>)>,
    free_text: bool,
) -> impl Fn(&VlmRequest, usize) -> Result<String, VlmError> {
    move |r, _| {
        Ok(match &r.query {
            Query::SkillSelection { step, .. } => {
                let (skill, _) = steps
                    .get(*step as usize - 1)
                    .cloned()
                    .unwrap_or(("done", vec![]));
                json!({"reasoning": "plan", "subtask": format!("do {skill}"), "skill_name": skill})
                    .to_string()
            }
            Query::Parameter {
                step,
                parameter,
                generator,
                ..
            } => {
                let (_, params) = steps
                    .get(*step as usize - 1)
                    .cloned()
                    .unwrap_or(("done", vec![]));
                let id = params
                    .iter()
                    .find(|(p, _)| p == parameter)
                    .map(|(_, id)| *id)
                    .unwrap_or("?");
                let id = if free_text && generator == "segments" {
                    "the red can"
                } else {
                    id
                };
                json!({"reasoning": "plan", parameter.as_str(): id}).to_string()
            }
            _ => "{}".into(),
        })
    }
}
