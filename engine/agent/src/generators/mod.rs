//! Parameter generators (the paper's appendix): each turns the current observation into
//! candidates (id, explanation, payload per contracts.md, and a typed [`Binding`] the executor
//! uses) and draws them on a copy of the image. One file per generator; [`generate`] is the one
//! place they are registered (names as in `bumble_bundle::registry::GENERATORS`).

pub mod base_offsets;
pub mod fixed_marks;
pub mod floors;
pub mod landmarks;
pub mod push_directions;
pub mod segments;

use crate::settings::Settings;
use bumble_bundle::spec::GeneratorSpec;
use bumble_core::{Observation, Perception, Target};
use bumble_geom::Pose2;
use bumble_perception::Perceived;
use bumble_world::BuildingWorld;
use image::RgbImage;
use serde_json::Value;
use std::collections::BTreeMap;
use std::sync::Arc;

/// What choosing a candidate means to the executor.
#[derive(Debug, Clone)]
pub enum Binding {
    /// A segmented object (with its safety tags, for guards).
    Object {
        /// The target the primitive acts on.
        target: Target,
        /// Safety tags the detector attached.
        tags: Vec<String>,
    },
    /// A landmark pose.
    Landmark {
        /// Landmark id.
        id: String,
        /// Floor.
        floor: i32,
        /// Pose in the floor's map frame.
        pose: Pose2,
    },
    /// A short base move.
    Offset {
        /// Direction name.
        direction: String,
        /// Forward motion, base frame.
        dx_m: f64,
        /// Leftward motion, base frame.
        dy_m: f64,
    },
    /// A push of an earlier chosen object.
    Push {
        /// Direction name.
        direction: String,
        /// Unit direction in the map frame.
        direction_map: [f64; 2],
        /// Push distance.
        distance_m: f64,
    },
    /// A fixed mark (its id: `left`, `right`).
    Mark(String),
    /// A floor number.
    Floor(i32),
}

impl Binding {
    /// The binding as a plain string (for arguments that are strings: side, key, value).
    pub fn as_text(&self) -> String {
        match self {
            Binding::Object { target, .. } => format!("object in frame {}", target.frame_seq),
            Binding::Landmark { id, .. } => id.clone(),
            Binding::Offset { direction, .. } | Binding::Push { direction, .. } => {
                direction.clone()
            }
            Binding::Mark(id) => id.clone(),
            Binding::Floor(f) => f.to_string(),
        }
    }
}

/// One candidate value of a parameter.
#[derive(Debug, Clone)]
pub struct Candidate {
    /// The id the answer uses (`3`, `B`, `left`, `2`).
    pub id: String,
    /// What choosing it means, shown to the VLM.
    pub explanation: String,
    /// The payload per contracts.md (what the oracle reads).
    pub payload: Value,
    /// Distance to the robot, for object candidates.
    pub distance_m: Option<f64>,
    /// False for a move the map says is blocked (still listed, drawn crossed).
    pub feasible: bool,
    /// What the executor gets.
    pub binding: Binding,
}

impl Candidate {
    /// What the id stands for in a few words, when the id alone does not say: the landmark's
    /// name (`kitchen_3`), an object's noun, OCR text and distance (`object "DIET COLA", 0.64 m`);
    /// `None` for ids that are their own meaning (directions, floors, `left`).
    pub fn meaning(&self) -> Option<String> {
        if let Some(l) = self.payload.get("landmark").and_then(Value::as_str) {
            return (l != self.id).then(|| l.to_string());
        }
        let label = self.payload.get("label").and_then(Value::as_str)?;
        // the noun of the query phrase the detector matched (`all objects` → `object`)
        let mut m = bumble_perception::scene::noun(label);
        if let Some(t) = self.payload.get("text").and_then(Value::as_str) {
            m.push_str(&format!(" \"{t}\""));
        }
        match self.distance_m {
            Some(d) => m.push_str(&format!(", {d:.2} m")),
            None => m.push_str(", distance unknown"),
        }
        Some(m)
    }
}

impl Candidate {
    /// Records where the candidate's mark is in its generator's image: the pixel box
    /// `[x0, y0, x1, y1]` of an image `size_px` (width, height) goes into the payload's `mark`
    /// as fractions of the image (so they hold for the image at any size it is sent or shown
    /// at). The console and the report highlight the chosen candidate there.
    pub fn mark_at(&mut self, box_px: [f64; 4], size_px: (u32, u32)) {
        let (w, h) = (f64::from(size_px.0.max(1)), f64::from(size_px.1.max(1)));
        let f = |v: f64, d: f64| ((v / d).clamp(0.0, 1.0) * 10_000.0).round() / 10_000.0;
        if let Some(o) = self.payload.as_object_mut() {
            o.insert(
                "mark".into(),
                serde_json::json!([
                    f(box_px[0], w),
                    f(box_px[1], h),
                    f(box_px[2], w),
                    f(box_px[3], h)
                ]),
            );
        }
    }

    /// [`Candidate::mark_at`] for a drawn label's rectangle.
    pub fn mark_rect(&mut self, r: &bumble_perception::MarkRect, size_px: (u32, u32)) {
        self.mark_at(
            [
                f64::from(r.x_px),
                f64::from(r.y_px),
                f64::from(r.x_px + r.width_px),
                f64::from(r.y_px + r.height_px),
            ],
            size_px,
        );
    }
}

/// A generator's result.
#[derive(Debug, Clone)]
pub struct Generated {
    /// The candidates, in id order.
    pub candidates: Vec<Candidate>,
    /// The annotated image (marks, arrows, tiles); shared, so an image drawn once a step (a
    /// query's marks) is handed on without a copy.
    pub image: Arc<RgbImage>,
    /// True when the answer is a free-text description instead of an id (no Set-of-Mark:
    /// [`resolve_free_text`] turns it into a candidate).
    pub free_text: bool,
    /// The image is the same for every question it is asked with (the landmark tiles of a
    /// floor), so it goes into the request's static prefix, before the cache break.
    pub image_static: bool,
}

impl Generated {
    /// Candidates drawn on `image`, a copy of the frame: `guard` puts the printed text it
    /// saved back over the drawing, so it stays readable.
    pub fn drawn(
        candidates: Vec<Candidate>,
        mut image: RgbImage,
        guard: &bumble_perception::TextGuard,
    ) -> Self {
        guard.restore(&mut image);
        Self {
            candidates,
            image: Arc::new(image),
            free_text: false,
            image_static: false,
        }
    }
}

/// Perception results of one step, by query, so stage 1 and every `segments` parameter with
/// the same query see the same segments and mark ids.
#[derive(Debug, Default)]
pub struct StepCache {
    /// Post-processed segments by query.
    pub perceived: BTreeMap<String, Vec<Perceived>>,
    /// What the OCR stage read in the frame (empty when it is off).
    pub texts: Vec<bumble_core::TextReading>,
    /// The boxes of `texts` as a mask, so marks keep clear of them (None: no text read).
    pub text_mask: Option<std::sync::Arc<bumble_geom::Mask>>,
    /// The camera image with a query's marks drawn, by query: a `segments` parameter asking
    /// the query stage 1 drew shows that same image, not drawn again.
    pub marked: BTreeMap<String, Arc<RgbImage>>,
}

/// Everything a generator may look at.
pub struct GenContext<'a> {
    /// The building.
    pub world: &'a BuildingWorld,
    /// This step's observation.
    pub obs: &'a Observation,
    /// The raw camera image of this step.
    pub image: &'a RgbImage,
    /// Perception, for `segments` queries.
    pub perception: &'a mut dyn Perception,
    /// Resolved settings.
    pub settings: &'a Settings,
    /// Candidates chosen for the earlier parameters of this call.
    pub chosen: &'a BTreeMap<String, Candidate>,
    /// This step's perception cache.
    pub step: &'a mut StepCache,
}

impl std::fmt::Debug for GenContext<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GenContext")
            .field("frame", &self.obs.frame.seq)
            .finish_non_exhaustive()
    }
}

/// Runs a parameter's generator (the one registration of every generator: a new one is a new
/// variant of [`GeneratorSpec`], which makes this match incomplete until it is added).
pub fn generate(spec: &GeneratorSpec, ctx: &mut GenContext<'_>) -> Result<Generated, String> {
    match spec {
        GeneratorSpec::Landmarks => landmarks::generate(ctx),
        GeneratorSpec::Segments { query } => segments::generate(query, ctx),
        GeneratorSpec::BaseOffsets { step_m, directions } => {
            base_offsets::generate(*step_m, directions, ctx)
        }
        GeneratorSpec::PushDirections {
            of,
            step_m,
            directions,
        } => push_directions::generate(of, *step_m, directions, ctx),
        GeneratorSpec::FixedMarks { marks } => fixed_marks::generate(marks, ctx),
        GeneratorSpec::Floors => floors::generate(ctx),
    }
}

/// Turns a free-text answer (no Set-of-Mark) into a candidate by re-querying perception.
pub fn resolve_free_text(
    spec: &GeneratorSpec,
    text: &str,
    ctx: &mut GenContext<'_>,
) -> Result<Candidate, String> {
    match spec {
        GeneratorSpec::Segments { query } => segments::resolve_description(text, query, ctx),
        GeneratorSpec::Landmarks
        | GeneratorSpec::BaseOffsets { .. }
        | GeneratorSpec::PushDirections { .. }
        | GeneratorSpec::FixedMarks { .. }
        | GeneratorSpec::Floors => Err(format!(
            "generator `{}` does not take a free-text answer",
            spec.kind().name()
        )),
    }
}
