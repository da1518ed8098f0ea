//! The simulator's faces to the decision loop: [`SimBackend`] (the robot), [`SimPerception`]
//! (ground-truth segments) and [`SimJudge`] (the task's success predicate).

use crate::SimHandle;
use bumble_bundle::model::Predicate;
use bumble_core::{
    BackendError, Frame, Judgement, Observation, Outcome, Perception, PerceptionError,
    PrimitiveCall, RobotBackend, Segment, SuccessJudge, TextReader, TextReading,
};

/// The simulated robot.
#[derive(Debug, Clone)]
pub struct SimBackend {
    handle: SimHandle,
}

impl SimBackend {
    /// The robot of a shared simulator.
    pub fn new(handle: SimHandle) -> Self {
        SimBackend { handle }
    }
}

impl RobotBackend for SimBackend {
    fn label(&self) -> String {
        let sim = self.handle.lock();
        format!("sim {} scene {} seed {}", sim.building, sim.scene, sim.seed)
    }

    fn settings(&self) -> std::collections::BTreeMap<String, serde_json::Value> {
        let sim = self.handle.lock();
        let distractors = sim
            .objects
            .iter()
            .filter(|o| o.role == "distractors")
            .count();
        let clutter = match sim.clutter {
            Some(crate::Clutter::None) => "none",
            Some(crate::Clutter::Few) => "few (5–10 distractors, where the task's objects are)",
            Some(crate::Clutter::Many) => "many (20–25 distractors, where the task's objects are)",
            None => "the scene's own count",
        };
        let mut out = std::collections::BTreeMap::new();
        out.insert(
            "clutter".to_string(),
            serde_json::Value::from(format!("{clutter}: {distractors} distractor(s) placed")),
        );
        out.insert(
            "nan_depth_prob".to_string(),
            serde_json::Value::from(sim.nan_depth_prob),
        );
        out.insert(
            "nan_depth".to_string(),
            serde_json::Value::from(
                "each object's depth is invalid (NaN) in a frame with probability nan_depth_prob, \
                 drawn anew for every observation",
            ),
        );
        out.insert(
            "lidar_dropout_prob".to_string(),
            serde_json::Value::from(sim.lidar_dropout_prob),
        );
        out
    }

    fn observe(&mut self) -> Result<Observation, BackendError> {
        self.handle.lock().observe()
    }

    fn execute(&mut self, call: &PrimitiveCall) -> Outcome {
        self.handle.lock().execute(call)
    }
}

/// Ground-truth perception of a shared simulator: Grounded-SAM's answers
/// ([`crate::Sim::segments`]) and, when the OCR stage is on, the simulator's OCR engine
/// ([`crate::Sim::read_text`]).
#[derive(Debug, Clone)]
pub struct SimPerception {
    handle: SimHandle,
    ocr: bool,
}

impl SimPerception {
    /// Perception of a shared simulator, without the OCR stage.
    pub fn new(handle: SimHandle) -> Self {
        SimPerception { handle, ocr: false }
    }

    /// The same with the OCR stage on (`perception.ocr: sim`) or off.
    pub fn with_ocr(mut self, on: bool) -> Self {
        self.ocr = on;
        self
    }
}

impl Perception for SimPerception {
    fn label(&self) -> String {
        "sim ground truth".into()
    }

    fn segments(&mut self, frame: &Frame, query: &str) -> Result<Vec<Segment>, PerceptionError> {
        self.handle.lock().segments(frame, query)
    }

    fn read_text(&mut self, frame: &Frame) -> Result<Option<Vec<TextReading>>, PerceptionError> {
        if !self.ocr {
            return Ok(None);
        }
        self.handle.lock().read_text(frame).map(Some)
    }
}

/// The simulator's OCR engine on its own ([`crate::Sim::read_text`]), for a perception that is
/// not the simulator's (Grounded-SAM on the simulator's frames).
#[derive(Debug, Clone)]
pub struct SimOcr {
    handle: SimHandle,
}

impl SimOcr {
    /// The OCR engine of a shared simulator.
    pub fn new(handle: SimHandle) -> Self {
        SimOcr { handle }
    }
}

impl TextReader for SimOcr {
    fn label(&self) -> String {
        "sim ocr".into()
    }

    fn read(&mut self, frame: &Frame) -> Result<Vec<TextReading>, PerceptionError> {
        self.handle.lock().read_text(frame)
    }
}

/// Judges a task's success predicate on the simulator's state.
#[derive(Debug, Clone)]
pub struct SimJudge {
    handle: SimHandle,
    predicate: Option<Predicate>,
}

impl SimJudge {
    /// A judge of `predicate` (None: a free instruction, never a success).
    pub fn new(handle: SimHandle, predicate: Option<Predicate>) -> Self {
        SimJudge { handle, predicate }
    }

    /// The predicate judged.
    pub fn predicate(&self) -> Option<&Predicate> {
        self.predicate.as_ref()
    }
}

impl SuccessJudge for SimJudge {
    fn judge(&mut self) -> Judgement {
        match &self.predicate {
            Some(p) => crate::judge::evaluate(p, &self.handle.lock()),
            None => Judgement {
                success: false,
                detail: "no success predicate (free instruction)".into(),
            },
        }
    }
}
