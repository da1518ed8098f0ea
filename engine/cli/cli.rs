//! Command-line definitions: every flag is defined once, here; `--help` is generated from it.

use clap::{Parser, Subcommand, ValueEnum};
use std::path::PathBuf;
use std::process::ExitCode;

/// bumble — building-wide mobile manipulation driven by vision-language models.
///
/// A declarative engine: skills, prompts and buildings live in a bundle (skills.d/, prompts.d/,
/// buildings.d/, bumble.yaml); one generic two-stage VLM decision loop runs them, on the
/// built-in simulator or on a robot.
#[derive(Debug, Parser)]
#[command(name = "bumble", version, propagate_version = true)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Output format of commands that print reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// For people.
    Human,
    /// For scripts: one JSON document on stdout.
    Json,
}

/// The bumble commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Check a bundle: every YAML file, template, map, landmark, edge, scene and task.
    ///
    /// Reports all problems at once with file:line:col and a hint. Exit 0 when clean (warnings
    /// allowed), 1 when any error was found, 2 on usage errors.
    Lint {
        /// The bundle folder (holds skills.d/, prompts.d/, buildings.d/).
        #[arg(default_value = ".")]
        bundle: PathBuf,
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
    /// Exit 1 with the reason when no route exists (e.g. a floor joined by no elevator edge).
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
}

/// Parses the command line and runs the command; returns the process exit code.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match crate::commands::dispatch(cli.command) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}
