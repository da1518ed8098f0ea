//! The building simulator and the privileged oracle: the embedded default robot and decider, so
//! `bumble run` does the whole job with no robot and no network.
//!
//! One [`world::Sim`] holds a building's floors and a scene instantiated from a seed; four roles
//! share it through a [`SimHandle`]: [`SimBackend`] (the robot: observe and execute primitives
//! with the paper's failure modes), [`SimPerception`] (ground-truth segments from the instance
//! buffer, no privileged labels), [`SimJudge`] (a task's success predicate on sim state) and
//! [`Oracle`] (a [`bumble_core::VlmProvider`] that answers stage-1 and stage-2 questions from
//! ground truth, labelled privileged everywhere). [`build`] and [`SimSet::for_task`] make all four.
//!
//! Rendering ([`render`]) is column-binned ray casting for the walls plus z-buffered boxes and
//! cylinders for everything else; [`views`] renders the `bumble sim view` frame and landmark goal
//! images.
#![deny(missing_docs)]

pub mod backend;
pub mod color;
mod floor_raster;
pub mod judge;
pub mod oracle;
pub mod perception;
mod primitives;
mod prims;
pub mod render;
pub mod views;
pub mod world;

pub use backend::{SimBackend, SimJudge, SimOcr, SimPerception};
pub use oracle::Oracle;
pub use views::{render_landmark_images, render_view};
pub use world::Sim;

use bumble_bundle::Bundle;
use std::sync::{Arc, Mutex, MutexGuard};

/// Why a simulator could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// No such building in the bundle (the names there are, and the closest one).
    #[error(transparent)]
    UnknownBuilding(#[from] bumble_bundle::UnknownName),
    /// No such scene in the building.
    #[error("building `{building}` has no scene `{scene}` (scenes: {known})")]
    UnknownScene {
        /// Building.
        building: String,
        /// The scene asked for.
        scene: String,
        /// The scenes there are.
        known: String,
    },
    /// No such task.
    #[error("no task `{0}` in the bundle (list them with `bumble tasks`)")]
    UnknownTask(String),
    /// No such floor.
    #[error("the building has no floor {0}")]
    UnknownFloor(i32),
    /// No such landmark.
    #[error("no landmark `{0}` in this building")]
    UnknownLandmark(String),
    /// The building's world (floor maps, landmark graph) could not be built.
    #[error("{0}")]
    World(String),
    /// The scene cannot be instantiated.
    #[error("scene: {0}")]
    Scene(String),
    /// Writing an image failed.
    #[error("writing {path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
}

/// How many distractors to place (the paper's clutter levels), overriding the scene's count.
/// At a level, the distractors go where the task's objects are (on the furniture they stand
/// on and the furniture near them, [`SimOptions::focus`]), so the decisions about those objects
/// see them; the rest of the scene is the scene's own, the same at every level.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Clutter {
    /// No distractors.
    None,
    /// 5–10 distractors.
    Few,
    /// 20–25 distractors.
    Many,
}

impl Clutter {
    /// How many distractors the level places, `[min, max]`.
    pub fn range(self) -> (u32, u32) {
        match self {
            Clutter::None => (0, 0),
            Clutter::Few => (5, 10),
            Clutter::Many => (20, 25),
        }
    }

    /// The level's name.
    pub fn as_str(self) -> &'static str {
        match self {
            Clutter::None => "none",
            Clutter::Few => "few",
            Clutter::Many => "many",
        }
    }
}

impl std::str::FromStr for Clutter {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "none" => Ok(Clutter::None),
            "few" => Ok(Clutter::Few),
            "many" => Ok(Clutter::Many),
            other => Err(format!(
                "clutter `{other}`: use `none`, `few` (5–10 distractors) or `many` (20–25)"
            )),
        }
    }
}

/// Knobs a run may set on top of the scene.
#[derive(Debug, Clone, PartialEq)]
pub struct SimOptions {
    /// Distractor count override.
    pub clutter: Option<Clutter>,
    /// NaN-depth fault probability per observation (overrides the scene).
    pub nan_depth_prob: Option<f64>,
    /// Lidar-dropout probability per navigation (overrides the scene).
    pub lidar_dropout_prob: Option<f64>,
    /// Start at this landmark instead of one drawn from the scene's `start` list.
    pub start_landmark: Option<String>,
    /// Place the scene's random obstacles and close its random doors (`false` for landmark images).
    pub random_obstacles: bool,
    /// The objects the task is about (its success predicate's filters): a clutter level puts
    /// its distractors where they are. Empty: anywhere the scene's distractor slots allow.
    /// [`SimSet::for_task_in`] fills it from the task.
    pub focus: Vec<bumble_bundle::model::ObjectFilter>,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            clutter: None,
            nan_depth_prob: None,
            lidar_dropout_prob: None,
            start_landmark: None,
            random_obstacles: true,
            focus: Vec::new(),
        }
    }
}

/// The shared simulator state.
#[derive(Debug, Clone)]
pub struct SimHandle(Arc<Mutex<Sim>>);

impl SimHandle {
    /// Wraps a simulator.
    pub fn new(sim: Sim) -> Self {
        SimHandle(Arc::new(Mutex::new(sim)))
    }

    /// Locks the state. A panic elsewhere while it was held leaves the state as it was; the
    /// simulator keeps going with it rather than propagating the poison.
    pub fn lock(&self) -> MutexGuard<'_, Sim> {
        self.0
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

/// The four roles of one simulator, sharing its state.
#[derive(Debug)]
pub struct SimSet {
    /// The robot.
    pub backend: SimBackend,
    /// Ground-truth perception.
    pub perception: SimPerception,
    /// The success judge (no predicate for a free instruction).
    pub judge: SimJudge,
    /// The privileged oracle decider.
    pub oracle: Oracle,
    /// The shared state.
    pub handle: SimHandle,
}

/// Builds a simulator of `building` with `scene` from `seed`, and its four roles. Without a
/// task the judge has no predicate and the oracle can only say `done`.
pub fn build(
    bundle: &Bundle,
    building: &str,
    scene: &str,
    seed: u64,
    options: SimOptions,
) -> Result<SimSet, SimError> {
    let sim = Sim::new(bundle, building, scene, seed, &options)?;
    Ok(assemble(bundle, sim, None))
}

/// [`build`] on an already built world of the building (see [`Sim::in_world`]).
pub fn build_in(
    bundle: &Bundle,
    world: std::sync::Arc<bumble_world::BuildingWorld>,
    scene: &str,
    seed: u64,
    options: SimOptions,
) -> Result<SimSet, SimError> {
    let sim = Sim::in_world(bundle, world, scene, seed, &options)?;
    Ok(assemble(bundle, sim, None))
}

fn assemble(
    bundle: &Bundle,
    sim: Sim,
    predicate: Option<bumble_bundle::model::Predicate>,
) -> SimSet {
    let handle = SimHandle::new(sim);
    // the simulator's OCR engine when the bundle turns the stage on (`perception.ocr: sim`)
    let ocr = matches!(
        bundle.manifest.perception.ocr_source(),
        Ok(bumble_bundle::model::OcrSource::Sim)
    );
    SimSet {
        backend: SimBackend::new(handle.clone()),
        perception: SimPerception::new(handle.clone()).with_ocr(ocr),
        judge: SimJudge::new(handle.clone(), predicate.clone()),
        oracle: Oracle::new(handle.clone(), bundle, predicate),
        handle,
    }
}

impl SimSet {
    /// A simulator for a task of the bundle: its building and scene, its predicate for the judge
    /// and the oracle.
    pub fn for_task(
        bundle: &Bundle,
        task_id: &str,
        seed: u64,
        options: SimOptions,
    ) -> Result<SimSet, SimError> {
        let (bb, _) = bundle
            .task(task_id)
            .ok_or_else(|| SimError::UnknownTask(task_id.to_string()))?;
        let world =
            bumble_world::BuildingWorld::from_bundle(bb, bundle.manifest.robot.footprint_radius_m)
                .map_err(|e| SimError::World(e.to_string()))?;
        SimSet::for_task_in(bundle, std::sync::Arc::new(world), task_id, seed, options)
    }

    /// [`SimSet::for_task`] on an already built world of the task's building (see
    /// [`Sim::in_world`]): what `bumble eval` uses, so the trials of one building share its
    /// loaded and inflated maps and its landmark grids.
    pub fn for_task_in(
        bundle: &Bundle,
        world: std::sync::Arc<bumble_world::BuildingWorld>,
        task_id: &str,
        seed: u64,
        options: SimOptions,
    ) -> Result<SimSet, SimError> {
        let (bb, task) = bundle
            .task(task_id)
            .ok_or_else(|| SimError::UnknownTask(task_id.to_string()))?;
        if world.name() != bb.config.name.value {
            return Err(SimError::World(format!(
                "task `{task_id}` is in building `{}`, the world given is building `{}`",
                bb.config.name.value,
                world.name()
            )));
        }
        let mut options = options;
        if options.focus.is_empty() {
            options.focus = filters_of(&task.success);
        }
        let sim = Sim::in_world(bundle, world, &task.scene.value, seed, &options)?;
        Ok(assemble(bundle, sim, Some(task.success.clone())))
    }
}

/// The object filters a predicate is about (the task's objects), in order.
pub fn filters_of(p: &bumble_bundle::model::Predicate) -> Vec<bumble_bundle::model::ObjectFilter> {
    use bumble_bundle::model::Predicate;
    match p {
        Predicate::Holding(f)
        | Predicate::ObjectsNear { filter: f, .. }
        | Predicate::Aligned { filter: f, .. } => vec![f.clone()],
        Predicate::RobotAt { .. } | Predicate::State { .. } => Vec::new(),
        Predicate::AllOf(ps) | Predicate::AnyOf(ps) => {
            let mut out: Vec<bumble_bundle::model::ObjectFilter> = Vec::new();
            for f in ps.iter().flat_map(filters_of) {
                if !out.contains(&f) {
                    out.push(f);
                }
            }
            out
        }
    }
}
