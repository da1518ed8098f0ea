//! The typed model of every config kind in a bundle. Every struct denies unknown keys, so a typo
//! in a key is an error with its line and column, never a silently ignored setting.
//!
//! Values that later checks must point at (names, ids, references, paths, poses) are
//! [`Spanned`], so a cross-reference error names the exact line and column.

use indexmap::IndexMap;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A value with the place in its YAML file where it was written.
pub type Spanned<T> = serde_saphyr::Spanned<T>;

fn default_true() -> bool {
    true
}

// ───────────────────────────── bumble.yaml ─────────────────────────────

/// The bundle manifest `bumble.yaml`: defaults for runs, memory, limits, VLM settings, variants.
#[derive(Debug, Clone, Default, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// What a run uses when the command line does not say.
    #[serde(default)]
    pub defaults: RunDefaults,
    /// Short- and long-term memory settings.
    #[serde(default)]
    pub memory: MemorySettings,
    /// VLM request settings, per-provider settings and the price table.
    #[serde(default)]
    pub vlm: VlmSettings,
    /// The robot's body: footprint, reach, push range, camera.
    #[serde(default)]
    pub robot: RobotSettings,
    /// Perception stages beside the segmenter (the OCR stage).
    #[serde(default)]
    pub perception: PerceptionSettings,
    /// Named overlays chosen with `--variant` (the paper's ablations).
    #[serde(default)]
    pub variants: BTreeMap<String, Variant>,
    /// The ROS 2 backend's mapping onto a robot (`--robot ros2`).
    #[serde(default)]
    pub ros2: crate::ros2::Ros2Settings,
}

/// Defaults for `bumble run`.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RunDefaults {
    /// Robot backend: `sim` or `ros2`.
    #[serde(default = "RunDefaults::robot")]
    pub robot: String,
    /// VLM spec: `oracle`, `openai:MODEL[@URL]`, `anthropic:MODEL`, `gemini:MODEL`, `replay:TRACE`.
    #[serde(default = "RunDefaults::vlm")]
    pub vlm: String,
    /// Perception source: `sim` (ground truth segments) or `gsam@URL`.
    #[serde(default = "RunDefaults::perception")]
    pub perception: String,
    /// The step budget of one trial.
    #[serde(default = "RunDefaults::max_steps")]
    pub max_steps: u32,
    /// Seed of the simulator's scenario randomisation.
    #[serde(default = "RunDefaults::seed")]
    pub seed: u64,
    /// The variant used when `--variant` is not given.
    #[serde(default = "RunDefaults::variant")]
    pub variant: String,
}

impl RunDefaults {
    fn robot() -> String {
        "sim".into()
    }
    fn vlm() -> String {
        "oracle".into()
    }
    fn perception() -> String {
        "sim".into()
    }
    fn max_steps() -> u32 {
        40
    }
    fn seed() -> u64 {
        1
    }
    fn variant() -> String {
        "bumble".into()
    }
}

impl Default for RunDefaults {
    fn default() -> Self {
        Self {
            robot: Self::robot(),
            vlm: Self::vlm(),
            perception: Self::perception(),
            max_steps: Self::max_steps(),
            seed: Self::seed(),
            variant: Self::variant(),
        }
    }
}

/// Perception stages beside the segmenter (`perception:` in bumble.yaml).
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PerceptionSettings {
    /// The OCR stage, which reads printed text in the frame for the prompts: `off` (the
    /// default: the model reads text in the image itself, if it can), `sim` (the simulator's
    /// OCR engine, which reads the text rendered at a legible size; robot `sim` only) or the
    /// URL of an OCR server (`http://127.0.0.1:8766`, docs/ocr-protocol.md; `bumble sim serve
    /// --gsam ADDR` answers it too).
    #[serde(default = "PerceptionSettings::ocr")]
    pub ocr: String,
    /// Readings an OCR server scores below this are dropped.
    #[serde(default = "PerceptionSettings::ocr_min_score")]
    pub ocr_min_score: f64,
}

impl PerceptionSettings {
    fn ocr() -> String {
        "off".into()
    }
    fn ocr_min_score() -> f64 {
        0.5
    }

    /// Where the OCR stage reads from, or why the setting is not one.
    pub fn ocr_source(&self) -> Result<OcrSource, String> {
        OcrSource::parse(&self.ocr)
    }
}

impl Default for PerceptionSettings {
    fn default() -> Self {
        PerceptionSettings {
            ocr: Self::ocr(),
            ocr_min_score: Self::ocr_min_score(),
        }
    }
}

/// Where the OCR stage reads from (`perception.ocr`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum OcrSource {
    /// No OCR stage.
    Off,
    /// The simulator's OCR engine.
    Sim,
    /// An OCR server at this base URL.
    Http(String),
}

impl OcrSource {
    /// Parses `off`, `sim` or an `http(s)://` URL.
    pub fn parse(s: &str) -> Result<OcrSource, String> {
        match s.trim() {
            "off" | "" => Ok(OcrSource::Off),
            "sim" => Ok(OcrSource::Sim),
            url if url.starts_with("http://") || url.starts_with("https://") => {
                Ok(OcrSource::Http(url.to_string()))
            }
            other => Err(format!(
                "perception.ocr `{other}` is none of `off`, `sim` or an http(s):// URL of an OCR server"
            )),
        }
    }
}

/// Memory settings.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MemorySettings {
    /// How many of the most recent history steps keep their image in the stage-1 prompt; older
    /// steps are sent as text only, so the request size stays flat as a trial grows.
    #[serde(default = "MemorySettings::history_images")]
    pub history_images: usize,
    /// How many history steps are shown at all (older ones are summarised by count).
    #[serde(default = "MemorySettings::history_steps")]
    pub history_steps: usize,
    /// Whether long-term memory lessons are used (variants may turn it off).
    #[serde(default = "default_true")]
    pub long_term: bool,
    /// How many lessons are retrieved per query.
    #[serde(default = "MemorySettings::top_k")]
    pub top_k: usize,
    /// Folder of long-term memory entries, relative to the bundle.
    #[serde(default = "MemorySettings::dir")]
    pub dir: String,
}

impl MemorySettings {
    fn history_images() -> usize {
        3
    }
    fn history_steps() -> usize {
        30
    }
    fn top_k() -> usize {
        3
    }
    fn dir() -> String {
        "memory.d".into()
    }
}

impl Default for MemorySettings {
    fn default() -> Self {
        Self {
            history_images: Self::history_images(),
            history_steps: Self::history_steps(),
            long_term: true,
            top_k: Self::top_k(),
            dir: Self::dir(),
        }
    }
}

/// VLM request settings shared by every provider, per-provider overrides and prices.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct VlmSettings {
    /// How many times an invalid answer is re-asked (with the validation error) before the step
    /// is recorded as failed.
    #[serde(default = "VlmSettings::max_attempts")]
    pub max_attempts: u32,
    /// Sampling temperature.
    #[serde(default)]
    pub temperature: f64,
    /// Maximum output tokens per answer.
    #[serde(default = "VlmSettings::max_tokens")]
    pub max_tokens: u32,
    /// Sampling seed where the API supports one.
    #[serde(default)]
    pub seed: Option<u64>,
    /// Images larger than this (longest side, pixels) are downscaled before sending.
    #[serde(default = "VlmSettings::image_max_side_px")]
    pub image_max_side_px: u32,
    /// Image encoding sent to the provider: `png` or `jpeg`.
    #[serde(default = "VlmSettings::image_format")]
    pub image_format: String,
    /// OpenAI's image `detail`: `low`, `high` or `auto`.
    #[serde(default = "VlmSettings::image_detail")]
    pub image_detail: String,
    /// TCP connect timeout.
    #[serde(default = "VlmSettings::connect_timeout_secs")]
    pub connect_timeout_secs: f64,
    /// Whole-request timeout.
    #[serde(default = "VlmSettings::request_timeout_secs")]
    pub request_timeout_secs: f64,
    /// Retries on 408/409/429/5xx and connection errors.
    #[serde(default = "VlmSettings::max_retries")]
    pub max_retries: u32,
    /// First backoff delay; doubles per retry, with jitter.
    #[serde(default = "VlmSettings::backoff_initial_secs")]
    pub backoff_initial_secs: f64,
    /// Longest backoff delay.
    #[serde(default = "VlmSettings::backoff_max_secs")]
    pub backoff_max_secs: f64,
    /// Requests in flight at once, shared by everything in one process.
    #[serde(default = "VlmSettings::concurrency")]
    pub concurrency: usize,
    /// Longest response body read from a provider; a longer one is refused with an error
    /// naming this setting (a runaway answer is never stored or sent back).
    #[serde(default = "VlmSettings::max_response_bytes")]
    pub max_response_bytes: usize,
    /// A trial ends with "repeating failure: …" after this many consecutive steps failed
    /// with the same error (0: never).
    #[serde(default = "VlmSettings::repeat_failure_limit")]
    pub repeat_failure_limit: u32,
    /// Per-provider settings, keyed by provider (`openai`, `anthropic`, `gemini`).
    #[serde(default)]
    pub providers: BTreeMap<String, ProviderSettings>,
    /// Prices per model in USD per million tokens, for the cost summary.
    #[serde(default)]
    pub prices: BTreeMap<String, Price>,
}

impl VlmSettings {
    fn max_attempts() -> u32 {
        3
    }
    fn max_tokens() -> u32 {
        1024
    }
    fn image_max_side_px() -> u32 {
        1024
    }
    fn image_format() -> String {
        // JPEG keeps a camera frame with 3 history images under 1.5 MB (PNG: ~2.8 MB at
        // 640x480) at ~2 ms an encode; see the step benchmark (engine/agent/benches/step.rs)
        "jpeg".into()
    }
    fn image_detail() -> String {
        "auto".into()
    }
    fn connect_timeout_secs() -> f64 {
        10.0
    }
    fn request_timeout_secs() -> f64 {
        120.0
    }
    fn max_retries() -> u32 {
        4
    }
    fn backoff_initial_secs() -> f64 {
        1.0
    }
    fn backoff_max_secs() -> f64 {
        30.0
    }
    fn concurrency() -> usize {
        4
    }
    fn max_response_bytes() -> usize {
        2 * 1024 * 1024
    }
    fn repeat_failure_limit() -> u32 {
        3
    }
}

impl Default for VlmSettings {
    fn default() -> Self {
        Self {
            max_attempts: Self::max_attempts(),
            temperature: 0.0,
            max_tokens: Self::max_tokens(),
            seed: None,
            image_max_side_px: Self::image_max_side_px(),
            image_format: Self::image_format(),
            image_detail: Self::image_detail(),
            connect_timeout_secs: Self::connect_timeout_secs(),
            request_timeout_secs: Self::request_timeout_secs(),
            max_retries: Self::max_retries(),
            backoff_initial_secs: Self::backoff_initial_secs(),
            backoff_max_secs: Self::backoff_max_secs(),
            concurrency: Self::concurrency(),
            max_response_bytes: Self::max_response_bytes(),
            repeat_failure_limit: Self::repeat_failure_limit(),
            providers: BTreeMap::new(),
            prices: BTreeMap::new(),
        }
    }
}

/// Settings of one provider; every field overrides the shared [`VlmSettings`].
#[derive(Debug, Clone, Default, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ProviderSettings {
    /// Name of the environment variable holding the API key (keys never live in files).
    #[serde(default)]
    pub api_key_env: Option<String>,
    /// Base URL of the API: an OpenAI-compatible server or proxy (`…/v1`), an Anthropic proxy,
    /// Gemini's `…/v1beta` (default) or `…/v1`. A non-default base URL needs no key unless
    /// its server asks for one.
    #[serde(default)]
    pub base_url: Option<String>,
    /// Sampling temperature.
    #[serde(default)]
    pub temperature: Option<f64>,
    /// Maximum output tokens.
    #[serde(default)]
    pub max_tokens: Option<u32>,
    /// Sampling seed.
    #[serde(default)]
    pub seed: Option<u64>,
    /// Send the answer's JSON schema as structured output (`false`: JSON-in-text only).
    #[serde(default)]
    pub structured_output: Option<bool>,
    /// Whole-request timeout.
    #[serde(default)]
    pub request_timeout_secs: Option<f64>,
    /// Send the structured question as JSON (base64) in the `X-Bumble-Query` header, for
    /// bumble-aware OpenAI-compatible servers (the oracle test server); off by default.
    #[serde(default)]
    pub send_query_header: Option<bool>,
    /// Extra HTTP headers (not secrets: use `api_key_env`).
    #[serde(default)]
    pub headers: BTreeMap<String, String>,
    /// Model-name prefixes whose requests carry no `temperature` (Anthropic's models from
    /// Opus 4.7 on reject it): no request is spent learning it.
    #[serde(default)]
    pub omit_temperature_for: Vec<String>,
}

/// The price of a model, USD per million tokens, as listed on the provider's page on the
/// day `as_of` says.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Price {
    /// Input (prompt) tokens.
    pub input_per_mtok_usd: f64,
    /// Output (completion) tokens.
    pub output_per_mtok_usd: f64,
    /// Prompt tokens served from the provider's prompt cache (OpenAI cached input, Anthropic
    /// cache reads, Gemini cached content; default: the input price).
    #[serde(default)]
    pub cached_input_per_mtok_usd: Option<f64>,
    /// Prompt tokens written to the prompt cache (Anthropic's 5-minute cache writes; default:
    /// the input price).
    #[serde(default)]
    pub cache_write_per_mtok_usd: Option<f64>,
    /// The fraction of these prices a batch API bills (default 0.5: OpenAI Batch, Anthropic
    /// Message Batches and Gemini batch mode all bill half).
    #[serde(default)]
    pub batch_fraction: Option<f64>,
    /// The day these prices were read (`2026-12-13`), so a reader knows how old they are.
    #[serde(default)]
    pub as_of: Option<String>,
}

/// The robot's body, as the simulator and the skills' guards see it.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RobotSettings {
    /// Radius of the base footprint (planning inflates the map by it).
    #[serde(default = "RobotSettings::footprint_radius_m")]
    pub footprint_radius_m: f64,
    /// How far from the base centre the arm reaches.
    #[serde(default = "RobotSettings::arm_reach_m")]
    pub arm_reach_m: f64,
    /// How far away an object may be to be pushed.
    #[serde(default = "RobotSettings::push_range_m")]
    pub push_range_m: f64,
    /// The head camera.
    #[serde(default)]
    pub camera: CameraSettings,
}

impl RobotSettings {
    fn footprint_radius_m() -> f64 {
        0.3
    }
    fn arm_reach_m() -> f64 {
        0.7
    }
    fn push_range_m() -> f64 {
        3.0
    }
}

impl Default for RobotSettings {
    fn default() -> Self {
        Self {
            footprint_radius_m: Self::footprint_radius_m(),
            arm_reach_m: Self::arm_reach_m(),
            push_range_m: Self::push_range_m(),
            camera: CameraSettings::default(),
        }
    }
}

/// The head camera: image size, field of view and mount.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CameraSettings {
    /// Image width in pixels.
    #[serde(default = "CameraSettings::width_px")]
    pub width_px: u32,
    /// Image height in pixels.
    #[serde(default = "CameraSettings::height_px")]
    pub height_px: u32,
    /// Horizontal field of view.
    #[serde(default = "CameraSettings::hfov_deg")]
    pub hfov_deg: f64,
    /// Camera height above the floor.
    #[serde(default = "CameraSettings::height_m")]
    pub height_m: f64,
    /// Head tilt, positive looking down.
    #[serde(default = "CameraSettings::tilt_deg")]
    pub tilt_deg: f64,
    /// Head pan, positive to the left.
    #[serde(default)]
    pub pan_deg: f64,
}

impl CameraSettings {
    fn width_px() -> u32 {
        640
    }
    fn height_px() -> u32 {
        480
    }
    fn hfov_deg() -> f64 {
        70.0
    }
    fn height_m() -> f64 {
        1.2
    }
    fn tilt_deg() -> f64 {
        20.0
    }
}

impl Default for CameraSettings {
    fn default() -> Self {
        Self {
            width_px: Self::width_px(),
            height_px: Self::height_px(),
            hfov_deg: Self::hfov_deg(),
            height_m: Self::height_m(),
            tilt_deg: Self::tilt_deg(),
            pan_deg: 0.0,
        }
    }
}

/// A named overlay of settings (`--variant NAME`), e.g. the paper's ablations.
#[derive(Debug, Clone, Default, Deserialize, JsonSchema, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Variant {
    /// What the variant is, for tables and reports.
    #[serde(default)]
    pub description: Option<String>,
    /// Its column heading in evaluation tables and plots (the paper's names: `BUMBLE w/o CoT`);
    /// the variant's name when not given.
    #[serde(default)]
    pub label: Option<String>,
    /// Use long-term memory lessons.
    #[serde(default)]
    pub long_term_memory: Option<bool>,
    /// Send images to the VLM (`false`: a language scene description instead).
    #[serde(default)]
    pub images: Option<bool>,
    /// Ask for chain-of-thought reasoning before the answer.
    #[serde(default)]
    pub chain_of_thought: Option<bool>,
    /// Set-of-Mark prompting (`false`: the VLM names objects in words and perception is re-queried).
    #[serde(default)]
    pub set_of_marks: Option<bool>,
}

// ───────────────────────────── skills.d/*.yaml ─────────────────────────────

/// One skill (`skills.d/NAME.yaml`): what the VLM is told, how its parameters are generated,
/// which guards veto it and which executor primitive runs it.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Skill {
    /// The skill name the VLM selects (an enum value in the stage-1 answer schema).
    #[schemars(with = "String")]
    pub name: Spanned<String>,
    /// The arguments text shown in the skill catalogue (the paper's `arguments:` line).
    #[serde(default)]
    pub arguments: String,
    /// The description shown to the VLM for skill selection.
    pub description: String,
    /// Parameters in the order they are asked for; each is produced by a generator.
    #[serde(default)]
    pub parameters: IndexMap<String, Parameter>,
    /// Guards that veto a call before the backend sees it.
    #[serde(default)]
    pub guards: Guards,
    /// The executor primitive and its argument templates.
    pub executor: Executor,
    /// Parameter prompt template for every parameter of this skill (relative to `prompts.d/`);
    /// a parameter's own `prompt` wins, the generator's default template is the fallback.
    #[serde(default)]
    #[schemars(with = "Option<String>")]
    pub prompt: Option<Spanned<String>>,
    /// The wording a variant without images (`inner_monologue`) shows instead, where the
    /// arguments or the description speak of images ("Selected landmark image"); what it
    /// leaves out is the same for both.
    #[serde(default)]
    pub text_only: Option<TextOnly>,
}

/// A skill's wording for a model that sees no images.
#[derive(Debug, Clone, Deserialize, JsonSchema, Default)]
#[serde(deny_unknown_fields)]
pub struct TextOnly {
    /// The arguments line.
    #[serde(default)]
    pub arguments: Option<String>,
    /// The description.
    #[serde(default)]
    pub description: Option<String>,
}

/// One parameter of a skill. The generator decides which of the options apply; the linter checks
/// that exactly the generator's options are given.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Parameter {
    /// The generator that produces candidates: `landmarks`, `segments`, `base_offsets`,
    /// `push_directions`, `fixed_marks`, `floors`.
    #[schemars(with = "String")]
    pub generator: Spanned<String>,
    /// `segments`: the perception query (`all objects`, `buttons`, `door`).
    #[serde(default)]
    pub query: Option<String>,
    /// `push_directions`: the earlier parameter whose object is pushed.
    #[serde(default)]
    #[schemars(with = "Option<String>")]
    pub of: Option<Spanned<String>>,
    /// `base_offsets`, `push_directions`: how far each move goes.
    #[serde(default)]
    pub step_m: Option<f64>,
    /// `base_offsets`, `push_directions`: which directions are offered
    /// (`forward`, `backward`, `left`, `right`).
    #[serde(default)]
    pub directions: Option<Vec<String>>,
    /// `fixed_marks`: marks at fixed image positions.
    #[serde(default)]
    pub marks: Option<Vec<FixedMark>>,
    /// What the parameter means, shown in the parameter prompt.
    #[serde(default)]
    pub description: Option<String>,
    /// What the parameter means to a model that sees no images (default: `description`).
    #[serde(default)]
    pub description_text_only: Option<String>,
    /// Prompt template for this parameter (relative to `prompts.d/`).
    #[serde(default)]
    #[schemars(with = "Option<String>")]
    pub prompt: Option<Spanned<String>>,
}

/// The perception query of a `segments` parameter that names none.
pub const DEFAULT_SEGMENTS_QUERY: &str = "all objects";

impl Parameter {
    /// The perception query a `segments` parameter segments the frame with: its `query`, else
    /// [`DEFAULT_SEGMENTS_QUERY`].
    pub fn segments_query(&self) -> String {
        self.query
            .clone()
            .unwrap_or_else(|| DEFAULT_SEGMENTS_QUERY.to_string())
    }

    /// Each generator option and whether this parameter gives it (lint and the typed spec
    /// compare them with the generator's options).
    pub fn options_given(&self) -> [(&'static str, bool); 5] {
        [
            ("query", self.query.is_some()),
            ("of", self.of.is_some()),
            ("step_m", self.step_m.is_some()),
            ("directions", self.directions.is_some()),
            ("marks", self.marks.is_some()),
        ]
    }
}

/// A mark at a fixed position in the image (OpenDoor's left/right).
#[derive(Debug, Clone, Deserialize, JsonSchema, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FixedMark {
    /// The candidate id the VLM answers with.
    pub id: String,
    /// What choosing it means.
    pub explanation: String,
    /// Horizontal position as a fraction of the image width (0 left, 1 right).
    pub x_frac: f64,
    /// Vertical position as a fraction of the image height (0 top, 1 bottom).
    pub y_frac: f64,
}

/// Guards declared per skill.
#[derive(Debug, Clone, Default, Deserialize, JsonSchema, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Guards {
    /// Veto when the target is farther than this from the robot (unknown distance is vetoed too).
    #[serde(default)]
    pub max_distance_m: Option<f64>,
    /// Veto when the target is nearer than this.
    #[serde(default)]
    pub min_distance_m: Option<f64>,
    /// Veto when the target carries one of these tags (`fragile`, `person`, `wet_floor_sign`).
    #[serde(default)]
    pub forbid_tags: Vec<String>,
    /// Veto unless the target carries all of these tags.
    #[serde(default)]
    pub require_tags: Vec<String>,
    /// Which parameter the guards look at (default: the first `segments` parameter).
    #[serde(default)]
    pub target: Option<String>,
}

/// The executor binding of a skill.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Executor {
    /// The primitive: `navigate_to_pose`, `navigate_near`, `move_base_relative`, `pick`, `push`,
    /// `open_door`, `press_button`, `set_state`, `done`.
    #[schemars(with = "String")]
    pub primitive: Spanned<String>,
    /// Argument templates over the parameters, e.g. `object: "{{ object }}"`.
    #[serde(default)]
    #[schemars(with = "BTreeMap<String, String>")]
    pub args: BTreeMap<String, Spanned<String>>,
}

// ───────────────────────────── buildings.d/<id>/building.yaml ─────────────────────────────

/// A building: floors with occupancy maps, landmarks, topological edges, elevators.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Building {
    /// The building's name (unique in the bundle; `--building NAME`).
    #[schemars(with = "String")]
    pub name: Spanned<String>,
    /// What the building is.
    #[serde(default)]
    pub description: Option<String>,
    /// Floors, each with a ROS map_server map.
    pub floors: Vec<Floor>,
    /// Landmarks: nodes of the topological map, each with a goal image.
    #[serde(default)]
    pub landmarks: Vec<Landmark>,
    /// Edges between landmarks: walking edges on a floor, elevator edges between floors.
    #[serde(default)]
    pub edges: Vec<Edge>,
    /// Elevators.
    #[serde(default)]
    pub elevators: Vec<Elevator>,
}

/// One floor of a building.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Floor {
    /// Floor number (1 = ground floor).
    #[schemars(with = "i32")]
    pub id: Spanned<i32>,
    /// A human name.
    #[serde(default)]
    pub name: Option<String>,
    /// What is on this floor, for the model's building directory (`Offices, the kitchen and
    /// the print room`).
    #[serde(default)]
    pub description: Option<String>,
    /// The rooms of this floor the model may be told about, each with an optional
    /// description; rooms named by the floor's landmarks (`room:`) are in the directory
    /// whether listed here or not.
    #[serde(default)]
    pub rooms: Vec<Room>,
    /// Path of the map_server YAML, relative to the building folder.
    #[schemars(with = "String")]
    pub map: Spanned<String>,
}

/// A room of a floor, as the building directory describes it.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Room {
    /// The room's name, as landmarks name it in `room:` (`kitchen`).
    #[schemars(with = "String")]
    pub name: Spanned<String>,
    /// What is in it (`coffee machine, fridge and a table; drinks are kept here`).
    #[serde(default)]
    pub description: Option<String>,
}

/// A landmark: a pose on a floor with a goal image.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Landmark {
    /// Unique id in the building.
    #[schemars(with = "String")]
    pub id: Spanned<String>,
    /// The floor number.
    #[schemars(with = "i32")]
    pub floor: Spanned<i32>,
    /// `[x_m, y_m, yaw_rad]` in the floor's map frame.
    #[schemars(with = "[f64; 3]")]
    pub pose: Spanned<[f64; 3]>,
    /// Goal image, relative to the building folder.
    #[schemars(with = "String")]
    pub image: Spanned<String>,
    /// The room it is in (`reception`, `kitchen`, …).
    #[serde(default)]
    pub room: Option<String>,
    /// The elevator this landmark stands in front of, if any.
    #[serde(default)]
    #[schemars(with = "Option<String>")]
    pub elevator: Option<Spanned<String>>,
}

/// A topological edge.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Edge {
    /// One end (a landmark id).
    #[schemars(with = "String")]
    pub from: Spanned<String>,
    /// The other end (a landmark id).
    #[schemars(with = "String")]
    pub to: Spanned<String>,
    /// For an elevator ride: the elevator id. Absent for a walking edge on one floor.
    #[serde(default)]
    #[schemars(with = "Option<String>")]
    pub via: Option<Spanned<String>>,
    /// A door on this edge (a door id of the building's scenes), if any.
    #[serde(default)]
    pub door: Option<String>,
}

/// An elevator.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Elevator {
    /// Unique id in the building.
    #[schemars(with = "String")]
    pub id: Spanned<String>,
    /// The floors it serves, with where its door and cab are on each.
    pub stops: Vec<ElevatorStop>,
}

/// Where an elevator is on one floor.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ElevatorStop {
    /// The floor number.
    #[schemars(with = "i32")]
    pub floor: Spanned<i32>,
    /// Pose inside the cab `[x_m, y_m, yaw_rad]` (facing the doors). A stop without `cab` or
    /// `door` is a placeholder still to fill in (`bumble building init` writes one per floor):
    /// lint warns about it, and no edge may ride the elevator to that floor until it is filled.
    #[serde(default)]
    #[schemars(with = "Option<[f64; 3]>")]
    pub cab: Option<Spanned<[f64; 3]>>,
    /// Centre of the elevator doors on the corridor wall `[x_m, y_m]`.
    #[serde(default)]
    pub door: Option<[f64; 2]>,
}

impl ElevatorStop {
    /// The cab pose and the door point, when both are filled in (None for a placeholder).
    pub fn placed(&self) -> Option<([f64; 3], [f64; 2])> {
        Some((self.cab.as_ref()?.value, self.door?))
    }
}

// ───────────────────────────── buildings.d/<id>/scenes/*.yaml ─────────────────────────────

/// A simulator scene: doors, furniture, objects, obstacles and how to randomise them.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Scene name, unique in its building.
    #[schemars(with = "String")]
    pub name: Spanned<String>,
    /// Landmarks a trial may start at (chosen from the seed).
    #[serde(default)]
    pub start: Vec<StartSpec>,
    /// Doors (push doors between rooms).
    #[serde(default)]
    pub doors: Vec<Door>,
    /// Furniture: tables, counters, shelves (static boxes objects stand on).
    #[serde(default)]
    pub furniture: Vec<Furniture>,
    /// Objects placed as written.
    #[serde(default)]
    pub objects: Vec<ObjectSpec>,
    /// Randomised placements, drawn from the seed.
    #[serde(default)]
    pub random: Vec<RandomPlacement>,
    /// Per-floor elevator panels (call buttons) and cab panel options.
    #[serde(default)]
    pub elevator_panels: Vec<ElevatorPanel>,
    /// Sensor faults.
    #[serde(default)]
    pub faults: Faults,
    /// Named state values a `set_state` skill may change (e.g. `light.kitchen_2: off`).
    #[serde(default)]
    pub state: BTreeMap<String, String>,
}

/// A possible start of a trial.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct StartSpec {
    /// Landmark id.
    #[schemars(with = "String")]
    pub landmark: Spanned<String>,
}

/// A push door.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Door {
    /// Unique id in the building.
    #[schemars(with = "String")]
    pub id: Spanned<String>,
    /// Floor number.
    #[schemars(with = "i32")]
    pub floor: Spanned<i32>,
    /// One end of the door leaf `[x_m, y_m]`.
    pub from: [f64; 2],
    /// The other end `[x_m, y_m]`.
    pub to: [f64; 2],
    /// Closed at the start (a `random` entry may change it).
    #[serde(default)]
    pub closed: bool,
    /// Which arm opens it from the side the robot approaches: `left` or `right`.
    pub opens_with: String,
}

/// A static box objects can stand on.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Furniture {
    /// Unique id in the scene.
    #[schemars(with = "String")]
    pub id: Spanned<String>,
    /// `table`, `counter`, `shelf`, `sofa`, …
    pub kind: String,
    /// Floor number.
    #[schemars(with = "i32")]
    pub floor: Spanned<i32>,
    /// Centre `[x_m, y_m]`.
    #[schemars(with = "[f64; 2]")]
    pub center: Spanned<[f64; 2]>,
    /// Size `[width_m, depth_m, height_m]`.
    pub size_m: [f64; 3],
    /// Rotation about z.
    #[serde(default)]
    pub yaw_rad: f64,
    /// Colour name or `#rrggbb`.
    #[serde(default)]
    pub color: Option<String>,
}

/// An object in the scene.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    /// Unique id in the scene (generated ids get a suffix).
    #[schemars(with = "String")]
    pub id: Spanned<String>,
    /// Category (`soda_can`, `marker`, `chair`, `wet_floor_sign`, `box`, `towel`, …).
    pub category: String,
    /// Printed label, readable in the rendered image ("DIET COLA").
    #[serde(default)]
    pub label: Option<String>,
    /// Shape: `box` or `cylinder`.
    #[serde(default = "ObjectSpec::shape")]
    pub shape: String,
    /// Size `[width_m, depth_m, height_m]` (cylinder: diameter, diameter, height).
    pub size_m: [f64; 3],
    /// Colour name or `#rrggbb`.
    #[serde(default)]
    pub color: Option<String>,
    /// Floor number (when not on furniture).
    #[serde(default)]
    pub floor: Option<i32>,
    /// `[x_m, y_m]` on the floor, or the offset from the furniture centre when `on` is set.
    #[serde(default)]
    pub at: Option<[f64; 2]>,
    /// Furniture id it stands on.
    #[serde(default)]
    #[schemars(with = "Option<String>")]
    pub on: Option<Spanned<String>>,
    /// Rotation about z.
    #[serde(default)]
    pub yaw_rad: f64,
    /// Free attributes (`brand: coke`, `diet: "true"`, `colour: blue`).
    #[serde(default)]
    pub attributes: BTreeMap<String, String>,
    /// Tags (`graspable`, `pushable`, `fragile`, `person`, `wet_floor_sign`, `absorbent`).
    #[serde(default)]
    pub tags: Vec<String>,
}

impl ObjectSpec {
    fn shape() -> String {
        "box".into()
    }
}

/// A randomised placement: choose `count` items from `pool` and put them at `slots`.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RandomPlacement {
    /// What this placement is for (`target`, `distractors`, `obstacle`, `door`).
    pub role: String,
    /// How many to place: `[min, max]` inclusive, drawn from the seed.
    pub count: [u32; 2],
    /// Candidate objects (templates: the id gets a numeric suffix).
    #[serde(default)]
    pub pool: Vec<ObjectSpec>,
    /// `role: distractors`: more candidates for a clutter level only (`--clutter few|many`),
    /// the paper's clutter categories the everyday pool lacks (cups, boxes, signs); a level
    /// draws from `pool` and these together.
    #[serde(default)]
    pub clutter_pool: Vec<ObjectSpec>,
    /// Places to put them: furniture ids or floor points.
    #[serde(default)]
    pub slots: Vec<Slot>,
    /// For `role: door`: door ids that may be closed.
    #[serde(default)]
    pub doors: Vec<String>,
}

/// A place a random object may go.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Slot {
    /// Furniture id (anywhere on its top).
    #[serde(default)]
    pub on: Option<String>,
    /// Floor number for a floor point.
    #[serde(default)]
    pub floor: Option<i32>,
    /// A floor point `[x_m, y_m]`.
    #[serde(default)]
    pub at: Option<[f64; 2]>,
}

/// Elevator call panel on a floor.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ElevatorPanel {
    /// Elevator id.
    #[schemars(with = "String")]
    pub elevator: Spanned<String>,
    /// Floor number.
    pub floor: i32,
    /// Panel centre `[x_m, y_m]` on the wall beside the door.
    pub at: [f64; 2],
}

/// Injectable sensor faults (probabilities per observation).
#[derive(Debug, Clone, Default, Deserialize, JsonSchema, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Faults {
    /// Probability that an object's depth is invalid (NaN) in a frame, drawn per object and frame.
    #[serde(default)]
    pub nan_depth_prob: f64,
    /// Probability that a navigation fails with a lidar dropout.
    #[serde(default)]
    pub lidar_dropout_prob: f64,
}

// ───────────────────────────── buildings.d/<id>/tasks/*.yaml ─────────────────────────────

/// A task: instruction variants and a success predicate on simulator state.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Task {
    /// Unique id in the bundle (`--task-id`).
    #[schemars(with = "String")]
    pub id: Spanned<String>,
    /// The scene it runs in (a scene name of the building).
    #[schemars(with = "String")]
    pub scene: Spanned<String>,
    /// Instruction variants (`--variant-index K`).
    pub instructions: Vec<String>,
    /// When the trial succeeded.
    pub success: Predicate,
    /// Step budget override.
    #[serde(default)]
    pub max_steps: Option<u32>,
}

/// A success predicate over simulator state.
#[derive(Debug, Clone, Deserialize, JsonSchema, Serialize, PartialEq)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Predicate {
    /// The robot holds an object matching the filter.
    Holding(ObjectFilter),
    /// The robot is within `within_m` of a landmark.
    RobotAt {
        /// Landmark id.
        landmark: String,
        /// Distance.
        #[serde(default = "Predicate::default_within")]
        within_m: f64,
    },
    /// Every object matching the filter lies within `within_m` of the landmark (or region).
    ObjectsNear {
        /// Which objects.
        filter: ObjectFilter,
        /// Landmark id.
        landmark: String,
        /// Distance.
        within_m: f64,
        /// At least this many must match.
        #[serde(default = "Predicate::default_min_count")]
        min_count: u32,
    },
    /// Objects matching the filter are arranged in a row: their centres lie within
    /// `tolerance_m` of one line and no two are closer than `min_gap_m`.
    Aligned {
        /// Which objects.
        filter: ObjectFilter,
        /// Allowed distance from the fitted line.
        tolerance_m: f64,
        /// Minimum spacing.
        #[serde(default)]
        min_gap_m: f64,
    },
    /// A scene state key has a value.
    State {
        /// Key.
        key: String,
        /// Value.
        value: String,
    },
    /// All of these hold.
    AllOf(Vec<Predicate>),
    /// Any of these holds.
    AnyOf(Vec<Predicate>),
}

impl Predicate {
    fn default_within() -> f64 {
        1.0
    }
    fn default_min_count() -> u32 {
        1
    }
}

/// Which objects a predicate is about.
#[derive(Debug, Clone, Default, Deserialize, JsonSchema, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ObjectFilter {
    /// Category.
    #[serde(default)]
    pub category: Option<String>,
    /// Object id (exact, or a pool id prefix).
    #[serde(default)]
    pub object: Option<String>,
    /// Attributes that must match.
    #[serde(default)]
    pub attributes: BTreeMap<String, String>,
    /// Tags that must be present.
    #[serde(default)]
    pub tags: Vec<String>,
}

/// A tasks file: a list of tasks.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TaskFile {
    /// The tasks.
    pub tasks: Vec<Task>,
}

// ───────────────────────────── memory.d/*.yaml ─────────────────────────────

/// A long-term memory entry: a flagged mistake and the lesson drawn from it.
#[derive(Debug, Clone, Deserialize, Serialize, JsonSchema, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MemoryEntry {
    /// `skill_selection` or `parameter`.
    pub stage: String,
    /// The skill (for `parameter` entries; for `skill_selection` the skill that was wrongly chosen).
    #[serde(default)]
    pub skill: Option<String>,
    /// The parameter (for `parameter` entries).
    #[serde(default)]
    pub parameter: Option<String>,
    /// The user instruction of the trial.
    pub instruction: String,
    /// The subtask predicted at that step.
    #[serde(default)]
    pub subtask: Option<String>,
    /// The image of the step, relative to the memory folder.
    #[serde(default)]
    pub image: Option<String>,
    /// What the VLM predicted.
    pub wrong: String,
    /// What it should have predicted.
    pub correct: String,
    /// The lesson, shown in future prompts.
    pub lesson: String,
}
