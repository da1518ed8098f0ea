//! Command-line definitions: every flag is defined once, here; `--help` is generated from it.

use clap::{Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// bumble — building-wide mobile manipulation driven by vision-language models.
///
/// A declarative engine: skills, prompts and buildings live in a bundle (skills.d/, prompts.d/,
/// buildings.d/, bumble.yaml); one generic two-stage VLM decision loop runs them, on the
/// built-in simulator or on a robot.
#[derive(Debug, Parser)]
#[command(name = "bumble", version, propagate_version = true, after_help = EXIT_CODES)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
    /// More log output on stderr (-v: debug, -vv: trace). `RUST_LOG` overrides it.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
    /// Only errors on stderr and no step lines (the exit code still tells the outcome).
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    pub quiet: bool,
}

/// The exit codes of every command, shown in `--help`.
pub const EXIT_CODES: &str = "Exit codes: 0 success (task succeeded, bundle clean) · 1 task \
failed (or lint found errors, no route) · 2 usage or config error · 3 infrastructure error \
(VLM, perception, robot unreachable or failing) · 130 interrupted (Ctrl-C, or stopped by the \
operator) · 143 terminated (SIGTERM).\n\nLogging: warnings go to stderr; -v / -vv or RUST_LOG=bumble=debug show more.";

/// Process exit codes (README "Exit codes").
pub mod exit {
    /// The task succeeded (or the command did its job).
    pub const SUCCESS: u8 = 0;
    /// The task failed (lint: errors found; route: no route).
    pub const FAILED: u8 = 1;
    /// Bad arguments or configuration.
    pub const USAGE: u8 = 2;
    /// The VLM, perception or robot was unreachable or failing.
    pub const INFRASTRUCTURE: u8 = 3;
    /// Interrupted (SIGINT, Ctrl-C, or the operator's stop from the console or terminal).
    pub const INTERRUPTED: u8 = 130;
    /// Terminated (SIGTERM).
    pub const TERMINATED: u8 = 143;
}

/// An error that ends the process with a specific exit code (others exit 2).
#[derive(Debug)]
pub struct ExitError {
    /// The exit code.
    pub code: u8,
    /// What happened.
    pub message: String,
}

impl std::fmt::Display for ExitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for ExitError {}

/// An infrastructure error (exit 3): the VLM, perception or robot failed.
pub fn infrastructure(message: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(ExitError {
        code: exit::INFRASTRUCTURE,
        message: message.into(),
    })
}

/// Output format of commands that print reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// For people.
    Human,
    /// For scripts: one JSON document on stdout.
    Json,
}

const LINT_EXAMPLES: &str = "Examples:
  bumble lint .                      every problem of the bundle in this folder, rustc-style
  bumble lint my-bundle --format json
  bumble lint --bundle my-bundle     the same, as the other commands take a bundle";

const RUN_EXAMPLES: &str = "Examples:
  bumble run --building b1 --task-id b1_diet_soda              the oracle on the simulator (no keys)
  bumble run --task-id b1_marker_sky --seed 3 --variant no_som
  bumble run --task-id b1_diet_soda --vlm openai:gpt-4o        a real VLM (OPENAI_API_KEY)
  bumble run --task-id b1_diet_soda --clutter many --nan-depth-prob 0.2
  bumble run --resume out/b1_diet_soda-seed1-bumble            continue a killed trial
  bumble run --task-id b1_diet_soda --vlm openai:gpt-4o --dry-run   its price, nothing sent
  bumble run --robot ros2 --building b1 --start reception_1 --task \"Bring me a soda\" \\
      --vlm anthropic:claude-sonnet-4-5 --perception gsam@http://127.0.0.1:8765";

const EVAL_EXAMPLES: &str = "Examples:
  bumble eval --suite paper --vlm noisy:0.3 --out out/eval    the paper's protocol, offline
  bumble eval --suite paper --variants bumble,no_som --seeds 1..3 --concurrency 4
  bumble eval --resume out/eval                                  continue an interrupted evaluation
  bumble dataset build --out out/ds && bumble eval --dataset out/ds --vlm openai:gpt-4o
  bumble eval --dataset out/ds --vlm openai:gpt-4o --batch --out out/ds-batch   half price
  bumble eval --resume out/ds-batch                                  re-attach to its batches
  bumble eval --suite paper --vlm anthropic:claude-sonnet-4-5 --dry-run     what it would cost";

const SERVE_EXAMPLES: &str =
    "Examples (DDS multicast: run it where it cannot leave the machine, e.g. `unshare -n`):
  bumble sim serve --ros2 --building b1 --task-id b1_diet_soda
  bumble sim serve --ros2 --building b2 --task-id b2_diet_soda --gsam 127.0.0.1:8766";

/// The bumble commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Check a bundle: every YAML file, template, map, landmark, edge, scene and task.
    ///
    /// Reports all problems at once with file:line:col and a hint. Exit 0 when clean (warnings
    /// allowed), 1 when any error was found, 2 on usage errors.
    #[command(after_help = LINT_EXAMPLES)]
    Lint {
        /// The bundle folder (holds skills.d/, prompts.d/, buildings.d/).
        #[arg(value_name = "BUNDLE", conflicts_with = "bundle_flag")]
        bundle: Option<PathBuf>,
        /// The bundle folder, as every other command takes it (default `.`).
        #[arg(long = "bundle", value_name = "DIR")]
        bundle_flag: Option<PathBuf>,
        /// Output format.
        #[arg(long, value_enum, default_value_t = Format::Human)]
        format: Format,
    },
    /// Print the JSON Schema of a config kind (all kinds when none is named).
    ///
    /// Put `# yaml-language-server: $schema=<path>/skill.schema.json` at the top of a config
    /// file and editors with the YAML language server check it while you type.
    Schema {
        /// manifest, skill, building, scene, tasks or memory.
        kind: Option<String>,
        /// Write every schema as <DIR>/<kind>.schema.json instead of printing.
        #[arg(long)]
        write: Option<PathBuf>,
    },
    /// List the bundle's tasks with their buildings and instruction variants.
    Tasks {
        /// The bundle folder.
        #[arg(long, default_value = ".")]
        bundle: PathBuf,
        /// Only tasks of this building.
        #[arg(long)]
        building: Option<String>,
        /// Output format.
        #[arg(long, value_enum, default_value_t = Format::Human)]
        format: Format,
    },
    /// Print the route between two landmarks: landmarks, floors, elevator rides, metres per leg.
    ///
    /// Exit 1 with the reason when no route exists (e.g. a floor joined by no elevator edge),
    /// 2 when a landmark id is unknown (with the closest id).
    Route {
        /// The bundle folder.
        #[arg(long, default_value = ".")]
        bundle: PathBuf,
        /// Building name.
        #[arg(long)]
        building: String,
        /// Start landmark id.
        #[arg(long)]
        from: String,
        /// Goal landmark id.
        #[arg(long)]
        to: String,
        /// Output format.
        #[arg(long, value_enum, default_value_t = Format::Human)]
        format: Format,
    },
    /// Render a floor's map with landmarks, edges and an optional route to a PNG — a picture to
    /// check before trusting a building. With --generate, rebuild the building's maps from its
    /// layout.yaml instead.
    Map {
        /// The bundle folder.
        #[arg(long, default_value = ".")]
        bundle: PathBuf,
        /// Building name (its folder under buildings.d/).
        #[arg(long)]
        building: String,
        /// Floor number to render.
        #[arg(long, required_unless_present = "generate")]
        floor: Option<i32>,
        /// Output PNG.
        #[arg(long, required_unless_present = "generate")]
        out: Option<PathBuf>,
        /// Draw the route between two landmarks: FROM,TO.
        #[arg(long)]
        route: Option<String>,
        /// Regenerate maps/ from layout.yaml (reproducible PGM maps).
        #[arg(long, conflicts_with_all = ["floor", "out", "route"])]
        generate: bool,
    },
    /// Run one trial: prints each step as it happens, writes the trace folder (journal.jsonl,
    /// prompts, images, report.html). Exit 0 on task success, 1 on failure, 3 when the VLM,
    /// perception or robot failed, 130/143 when interrupted/terminated (the trace is complete:
    /// an `end` line and the report are written).
    ///
    /// With the defaults (`--robot sim --vlm oracle`) it needs no robot, no keys and no network.
    /// `--resume DIR` continues a killed trial: the simulator re-executes the journaled answers,
    /// then the VLM (the recorded one, or `--vlm`) is asked again.
    #[command(after_help = RUN_EXAMPLES)]
    Run(Box<RunFlags>),
    /// Re-run a recorded trial from its answers (`replay:DIR`) and check that every decision and
    /// outcome is identical. Exit 0 when identical, 1 when it diverged; a trace of a killed trial
    /// replays as "partial".
    Replay {
        /// The trace folder of the recorded trial.
        dir: PathBuf,
        /// Where the replay's own trace goes (default: DIR-replay).
        #[arg(long)]
        out: Option<PathBuf>,
        /// The bundle (default: the one the trial was run with).
        #[arg(long)]
        bundle: Option<PathBuf>,
        /// Output format (json: one object on stdout, the human text on stderr).
        #[arg(long, value_enum, default_value_t = Format::Human)]
        format: Format,
    },
    /// Serve a trace folder in the operator console: live while a trial (`bumble run`,
    /// `bumble eval`) writes it, complete after; flag a decision as a lesson there. Runs until
    /// Ctrl-C. The HTTP API is in docs/console.md.
    View {
        /// The trace folder.
        dir: PathBuf,
        /// Address to serve on, e.g. 127.0.0.1:8080 (another address than loopback needs
        /// --ui-token).
        #[arg(long, value_name = "ADDR")]
        ui: String,
        /// The token every request must carry (default: the BUMBLE_UI_TOKEN variable).
        #[arg(long, value_name = "TOKEN")]
        ui_token: Option<String>,
        /// The bundle flagged lessons go to (default: the one run.json names, else `.`).
        #[arg(long)]
        bundle: Option<PathBuf>,
        /// VLM that writes a lesson the operator does not type (default: none; type it).
        #[arg(long)]
        vlm: Option<String>,
    },
    /// Rebuild a trace folder's report.html from its journal (any journal: a killed trial's
    /// torn last line is skipped and the page says the trial did not finish).
    Report {
        /// The trace folder (or its journal.jsonl).
        dir: PathBuf,
    },
    /// Evaluate a decider on a suite of trials (evals.d/) or on the offline skill dataset.
    ///
    /// Writes DIR/results.jsonl (one line per finished trial, appended as it finishes),
    /// summary.json, table.md and table.csv (the paper's Table I with 95 % Wilson intervals),
    /// report.html (plots, failure analysis, every trial linked) and every trace under
    /// DIR/trials/. Exit 0 when the evaluation ran (whatever the success rate), 2 on bad input,
    /// 3 when more trials failed for infrastructure reasons than the suite allows, 130 when
    /// interrupted (continue with --resume DIR).
    #[command(after_help = EVAL_EXAMPLES)]
    Eval(EvalFlags),
    /// The offline skill dataset: decision points of oracle trials with the correct answers.
    #[command(subcommand)]
    Dataset(DatasetCommand),
    /// Bring up a building: `building init` proposes one from SLAM maps.
    #[command(subcommand)]
    Building(crate::commands::building::BuildingCommand),
    /// Landmarks of a building: `landmarks capture` takes their goal images with the robot.
    #[command(subcommand)]
    Landmarks(crate::commands::landmarks::LandmarksCommand),
    /// The built-in simulator: render views and landmark goal images.
    #[command(subcommand)]
    Sim(SimCommand),
    /// Long-term memory (memory.d/): lessons from flagged mistakes.
    #[command(subcommand)]
    Memory(MemoryCommand),
    /// Convert a finished trace to other formats (MCAP for Foxglove).
    #[command(subcommand)]
    Export(ExportCommand),
}

/// `bumble export …`
#[derive(Debug, Subcommand)]
pub enum ExportCommand {
    /// A trace folder as MCAP with ROS 2 message encodings (camera images as
    /// sensor_msgs/CompressedImage, the pose as /tf and geometry_msgs/PoseStamped, decisions and
    /// outcomes as JSON channels), for Foxglove. A trace of a killed trial exports what it has
    /// and says what is missing. Exit 0 when written, 2 when TRACE is not a trace.
    Mcap {
        /// The trace folder (`bumble run --out DIR`).
        #[arg(value_name = "TRACE")]
        trace: PathBuf,
        /// The MCAP file to write (overwritten).
        #[arg(long)]
        out: PathBuf,
        /// Output format of the summary.
        #[arg(long, value_enum, default_value_t = Format::Human)]
        format: Format,
    },
}

/// `bumble run` flags.
#[derive(Debug, clap::Args)]
pub struct RunFlags {
    /// Continue the killed trial in this trace folder (its run.json gives every other
    /// setting; only --vlm may be given with it).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["building", "task", "task_id", "scene",
        "robot", "perception", "seed", "max_steps", "out", "variant", "clutter",
        "nan_depth_prob", "lidar_dropout_prob", "start"])]
    pub resume: Option<PathBuf>,
    /// Price the trial for --vlm without sending anything: the oracle runs it in the
    /// simulator and every question is counted (tokens of the rendered prompts and images)
    /// and priced at vlm.prices, with and without the prompt cache (needs --task-id).
    #[arg(long, conflicts_with_all = ["resume", "out"])]
    pub dry_run: bool,
    /// Output format (json: the result as one object on stdout, the steps on stderr).
    #[arg(long, value_enum, default_value_t = Format::Human)]
    pub format: Format,
    /// The bundle folder.
    #[arg(long, default_value = ".")]
    pub bundle: PathBuf,
    /// Building name (implied by --task-id).
    #[arg(long)]
    pub building: Option<String>,
    /// A free instruction (the trial ends on `done` or the step budget; no success predicate).
    #[arg(long, conflicts_with = "task_id")]
    pub task: Option<String>,
    /// A task of the bundle (`bumble tasks` lists them).
    #[arg(long)]
    pub task_id: Option<String>,
    /// Which of the task's instruction variants.
    #[arg(long, default_value_t = 0)]
    pub variant_index: usize,
    /// Scene of the building (default: the task's, else `default`).
    #[arg(long)]
    pub scene: Option<String>,
    /// Robot backend: sim, or ros2 (a ROS 2 robot with Nav2: needs --start and
    /// --perception gsam@URL; see docs/ros2.md). Default from bumble.yaml.
    #[arg(long)]
    pub robot: Option<String>,
    /// VLM: oracle, noisy:P[:SEED] (the oracle, wrong with probability P), openai:MODEL,
    /// openai:MODEL@BASE_URL, anthropic:MODEL, gemini:MODEL, replay:TRACE_DIR.
    #[arg(long)]
    pub vlm: Option<String>,
    /// Perception: sim (ground truth) or gsam@URL (a Grounded-SAM server, docs/gsam-protocol.md).
    #[arg(long)]
    pub perception: Option<String>,
    /// Seed of the scenario randomisation and sensor faults.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Step budget.
    #[arg(long)]
    pub max_steps: Option<u32>,
    /// Trace folder (default: out/<task>-seed<N>-<variant>, never overwritten).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Variant from bumble.yaml: bumble, come, inner_monologue, no_cot, no_som.
    #[arg(long)]
    pub variant: Option<String>,
    /// Distractor clutter: none, few (5–10) or many (20–25), placed where the task's objects
    /// are (on their furniture and the furniture near them).
    #[arg(long)]
    pub clutter: Option<String>,
    /// Probability that an object's depth is invalid (NaN) in a frame, drawn per object and
    /// frame (sensor fault: the chosen object's depth is invalid with this probability).
    #[arg(long)]
    pub nan_depth_prob: Option<f64>,
    /// Probability that a navigation fails with a lidar dropout (sensor fault).
    #[arg(long)]
    pub lidar_dropout_prob: Option<f64>,
    /// Start landmark (default: drawn from the seed among the scene's starts). On a robot
    /// (--robot ros2) it is required: where the robot stands, which gives its floor.
    #[arg(long)]
    pub start: Option<String>,
    /// Serve the operator console on this address while the trial runs (e.g. 127.0.0.1:8080;
    /// port 0 picks one). Another address than loopback needs --ui-token. Off by default.
    #[arg(long, value_name = "ADDR")]
    pub ui: Option<String>,
    /// The token every console request must carry (default: the BUMBLE_UI_TOKEN variable).
    #[arg(long, value_name = "TOKEN", requires = "ui")]
    pub ui_token: Option<String>,
    /// Every step waits, after its decision and guard, for the operator: approve, veto (with a
    /// reason the VLM reads) or stop, in the console or by typing y / n REASON / s here.
    #[arg(long)]
    pub confirm: bool,
}

/// `bumble eval` flags.
#[derive(Debug, clap::Args)]
pub struct EvalFlags {
    /// The bundle folder.
    #[arg(long, default_value = ".")]
    pub bundle: PathBuf,
    /// The suite: a name in evals.d/ (smoke, paper) or a suite file.
    #[arg(long, conflicts_with_all = ["resume", "dataset"])]
    pub suite: Option<String>,
    /// Continue an evaluation folder: trials already in results.jsonl are skipped.
    #[arg(long, conflicts_with = "dataset")]
    pub resume: Option<PathBuf>,
    /// Evaluate on an offline skill dataset (`bumble dataset build`) instead of trials.
    #[arg(long)]
    pub dataset: Option<PathBuf>,
    /// VLM: oracle, noisy:P[:SEED], openai:MODEL[@URL], anthropic:MODEL, gemini:MODEL (default: the suite's, else bumble.yaml's).
    #[arg(long)]
    pub vlm: Option<String>,
    /// Decision variants to compare, comma-separated (default: the suite's).
    #[arg(long)]
    pub variants: Option<String>,
    /// Seeds: 1..N (inclusive) or 1,2,5 (default: the suite's).
    #[arg(long)]
    pub seeds: Option<String>,
    /// Trials in flight at once; they share one VLM concurrency limit (default 4).
    #[arg(long)]
    pub concurrency: Option<usize>,
    /// Output folder (default: out/eval-<suite>, never overwritten).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// With --dataset: ask every item through the provider's batch API (OpenAI Batch,
    /// Anthropic Message Batches, Gemini batch mode) at the batch price; the batch ids are
    /// written to OUT/batch.json first, and `--resume OUT` re-attaches to them.
    #[arg(long, requires = "dataset")]
    pub batch: bool,
    /// Seconds between two polls of a batch's status.
    #[arg(long, default_value_t = 30, value_name = "S")]
    pub batch_poll_secs: u64,
    /// Price the evaluation for --vlm without sending anything: the plan's trials (or the
    /// dataset's items) run with the oracle in the simulator, every question is counted and
    /// priced at vlm.prices with and without the prompt cache (and the batch price for a
    /// dataset). Writes nothing.
    #[arg(long, conflicts_with_all = ["resume", "batch"])]
    pub dry_run: bool,
    /// Output format of the summary on stdout.
    #[arg(long, value_enum, default_value_t = Format::Human)]
    pub format: Format,
}

/// `bumble dataset …`
#[derive(Debug, Subcommand)]
pub enum DatasetCommand {
    /// Run a suite's trials with the privileged oracle and save every decision point of the
    /// successful ones (frame, prompt, options, the correct skill or parameter, distractor
    /// level) into DIR/dataset.json with the traces under DIR/trials/.
    Build {
        /// The bundle folder.
        #[arg(long, default_value = ".")]
        bundle: PathBuf,
        /// The suite (a name in evals.d/ or a file); its rows, seeds and perturbations.
        #[arg(long)]
        suite: String,
        /// Seeds (default: the suite's).
        #[arg(long)]
        seeds: Option<String>,
        /// The dataset folder (must not exist yet).
        #[arg(long)]
        out: PathBuf,
    },
}

/// `bumble sim …`
#[derive(Debug, Subcommand)]
pub enum SimCommand {
    /// Render what the robot's head camera sees to a PNG.
    View {
        /// The bundle folder.
        #[arg(long, default_value = ".")]
        bundle: PathBuf,
        /// Building.
        #[arg(long)]
        building: String,
        /// Scene (default: `default`).
        #[arg(long)]
        scene: Option<String>,
        /// Seed of the scene randomisation.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Stand at this landmark (default: the start drawn from the seed).
        #[arg(long)]
        at: Option<String>,
        /// Output PNG (RGB).
        #[arg(long)]
        out: PathBuf,
        /// Also write the depth image (16-bit PNG, millimetres, 0 = invalid).
        #[arg(long)]
        depth: Option<PathBuf>,
        /// Also write the instance buffer (false colour PNG).
        #[arg(long)]
        instances: Option<PathBuf>,
    },
    /// Serve the simulator as a ROS 2 robot: camera, depth, camera_info, TF, amcl_pose, the Nav2
    /// actions, load_map, the bumble_interfaces actions and the task verdict.
    ///
    /// Point RViz or Foxglove at it, or `bumble run --robot ros2 --perception gsam@http://ADDR`
    /// with `--gsam ADDR`. DDS discovery uses multicast: on a shared network set ROS_DOMAIN_ID.
    #[command(after_help = SERVE_EXAMPLES)]
    Serve {
        /// The bundle folder.
        #[arg(long, default_value = ".")]
        bundle: PathBuf,
        /// Serve over ROS 2 (required: the only transport).
        #[arg(long)]
        ros2: bool,
        /// Building (inferred from --task-id).
        #[arg(long)]
        building: Option<String>,
        /// Task whose scene and success predicate to serve.
        #[arg(long)]
        task_id: Option<String>,
        /// Scene when no task is given (default: `default`).
        #[arg(long)]
        scene: Option<String>,
        /// Seed of the scene randomisation.
        #[arg(long)]
        seed: Option<u64>,
        /// Start landmark (default: drawn from the seed).
        #[arg(long)]
        start: Option<String>,
        /// Also answer the Grounded-SAM protocol on HOST:PORT with ground-truth segments.
        #[arg(long)]
        gsam: Option<String>,
        /// Camera and TF publication rate, Hz.
        #[arg(long, default_value_t = 10.0)]
        rate_hz: f64,
        /// Stop after this many seconds (default: run until Ctrl-C).
        #[arg(long)]
        max_secs: Option<f64>,
        /// Leave out the scene's random obstacles and closed doors: the building as `sim
        /// render-landmarks` draws it (rehearse `landmarks capture` against it).
        #[arg(long)]
        no_obstacles: bool,
    },
    /// Render every landmark's goal image from its pose and write it where building.yaml says.
    RenderLandmarks {
        /// The bundle folder.
        #[arg(long, default_value = ".")]
        bundle: PathBuf,
        /// Building.
        #[arg(long)]
        building: String,
    },
}

/// `bumble memory …`
#[derive(Debug, Subcommand)]
pub enum MemoryCommand {
    /// Turn a flagged mistake of a trace into a memory.d/ entry (YAML + PNG).
    ///
    /// Without --lesson the VLM writes the lesson from prompts.d/lesson.j2.
    Add {
        /// The bundle folder.
        #[arg(long, default_value = ".")]
        bundle: PathBuf,
        /// The trace folder.
        #[arg(long)]
        trace: PathBuf,
        /// The step of the mistake.
        #[arg(long)]
        step: u32,
        /// The correct answer: a skill name (skill selection) or a candidate id (parameter).
        #[arg(long)]
        correct: String,
        /// The lesson text (otherwise the VLM is asked).
        #[arg(long)]
        lesson: Option<String>,
        /// skill_selection or parameter (default: the step's failed parameter, else the skill).
        #[arg(long)]
        stage: Option<String>,
        /// The parameter (implies --stage parameter).
        #[arg(long)]
        parameter: Option<String>,
        /// VLM that writes the lesson (default from bumble.yaml).
        #[arg(long)]
        vlm: Option<String>,
        /// Output format (json: the new entry as one object on stdout).
        #[arg(long, value_enum, default_value_t = Format::Human)]
        format: Format,
    },
    /// Ask a VLM every item of an offline skill dataset and write a lesson into memory.d/ for
    /// each wrong answer (up to --per-skill per skill), with the item's image.
    Collect(CollectFlags),
}

/// `bumble memory collect` flags.
#[derive(Debug, clap::Args)]
pub struct CollectFlags {
    /// The bundle folder (lessons go to its memory.d/).
    #[arg(long, default_value = ".")]
    pub bundle: PathBuf,
    /// The dataset folder (`bumble dataset build`).
    #[arg(long)]
    pub dataset: PathBuf,
    /// The VLM whose mistakes become lessons (it also writes them with prompts.d/lesson.j2).
    #[arg(long)]
    pub vlm: String,
    /// At most this many lessons per skill and stage.
    #[arg(long, default_value_t = 3)]
    pub per_skill: usize,
    /// The variant the VLM is asked under.
    #[arg(long, default_value = "bumble")]
    pub variant: String,
    /// Ask the items through the provider's batch API at the batch price (state in
    /// DATASET/collect-batch/batch.json: the same command again re-attaches after a kill).
    #[arg(long)]
    pub batch: bool,
    /// Seconds between two polls of a batch's status.
    #[arg(long, default_value_t = 30, value_name = "S")]
    pub batch_poll_secs: u64,
}

/// Installs the `tracing` subscriber: warnings by default, `-v` debug, `-vv` trace, `-q`
/// errors only; `RUST_LOG` (e.g. `bumble_vlm=debug`) wins when set. Log lines go to stderr,
/// redacted and with control characters escaped.
pub fn init_logging(verbose: u8, quiet: bool) {
    use tracing_subscriber::Layer as _;
    use tracing_subscriber::filter::{LevelFilter, Targets};
    use tracing_subscriber::layer::SubscriberExt as _;
    use tracing_subscriber::util::SubscriberInitExt as _;
    let level = match (quiet, verbose) {
        (true, _) => LevelFilter::ERROR,
        (false, 0) => LevelFilter::WARN,
        (false, 1) => LevelFilter::DEBUG,
        (false, _) => LevelFilter::TRACE,
    };
    // RUST_LOG takes `level` or `target=level,…` (e.g. `bumble_vlm=debug`).
    let filter = std::env::var("RUST_LOG")
        .ok()
        .and_then(|v| match v.trim().parse::<Targets>() {
            Ok(t) => Some(t),
            Err(e) => {
                crate::term::err(&format!("warning: RUST_LOG `{v}` is not understood ({e})"));
                None
            }
        })
        .unwrap_or_else(|| Targets::new().with_default(level));
    let fmt = tracing_subscriber::fmt::layer()
        .with_writer(crate::term::LogWriter)
        .with_ansi(false)
        .with_target(verbose > 0)
        .without_time();
    let _ = tracing_subscriber::registry()
        .with(fmt.with_filter(filter))
        .try_init();
}

/// The exit code an error ends the process with: its [`ExitError`] code, else 2 (usage or
/// configuration).
pub fn exit_code_of(e: &anyhow::Error) -> u8 {
    e.chain()
        .find_map(|c| c.downcast_ref::<ExitError>())
        .map_or(exit::USAGE, |x| x.code)
}
