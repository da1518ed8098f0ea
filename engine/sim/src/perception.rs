//! Ground-truth perception: the segments Grounded-SAM would return for a query, with masks
//! taken from the instance buffer of the frame — and nothing Grounded-SAM would not return.
//! A query is split into phrases at `.` as Grounding DINO's prompt is (`button . door`); each
//! segment is labelled with the phrase it matched, as written in the query (`all objects`,
//! `buttons`, `the silver can`), never with the thing's category, printed text, tags or id.
//! The fixed phrases (`all objects`, `buttons`, `door`) match every object, button or door;
//! any other phrase matches things by their words (category, label, attributes; a button's
//! printed text and what it does) and ranks them by the share of the phrase's words they carry
//! — the simulator's stand-in for a detector's grounding, which it uses only to choose and
//! score segments.
//!
//! Printed text reaches the decider only through the OCR stage ([`Sim::read_text`], the
//! simulator's OCR engine), which reads what the renderer printed at a legible size.

use crate::world::{ButtonKind, Sim, Thing};
use bumble_core::{Frame, PerceptionError, Segment, TextReading};
use bumble_geom::Mask;
use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;

/// What a query asks for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum QueryKind {
    /// Every object (graspable things, obstacles, chairs).
    Objects,
    /// Elevator buttons.
    Buttons,
    /// Push doors.
    Doors,
    /// Things carrying one of these words (an object's category, label or attributes; a
    /// button's printed text and what it does, `up`, `2`; a door), ranked by the share of the
    /// words they carry.
    Words(Vec<String>),
}

impl QueryKind {
    /// Classifies a query phrase.
    pub fn of(query: &str) -> QueryKind {
        let q = query.trim().to_lowercase();
        match q.as_str() {
            "all objects" | "objects" | "object" | "all object" => QueryKind::Objects,
            "buttons" | "button" | "elevator buttons" | "all buttons" => QueryKind::Buttons,
            "door" | "doors" | "the door" => QueryKind::Doors,
            _ => QueryKind::Words(words_of(&q)),
        }
    }
}

/// Words that say nothing about which thing is meant (articles, prepositions, politeness).
const STOP_WORDS: &[&str] = &[
    "a", "an", "the", "of", "on", "in", "to", "with", "and", "or", "for", "at", "from", "near",
    "that", "this", "its", "is", "one", "which", "please", "labelled", "labeled", "saying",
];

/// The words of a phrase: lower case, split at anything not alphanumeric, stop words dropped,
/// a plural `s` dropped (`cans` is `can`), digits and short words such as `up` kept.
pub fn words_of(phrase: &str) -> Vec<String> {
    phrase
        .to_lowercase()
        .split(|c: char| !c.is_alphanumeric())
        .filter(|w| !w.is_empty() && !STOP_WORDS.contains(w))
        .map(singular)
        .collect()
}

fn singular(w: &str) -> String {
    match w.strip_suffix('s') {
        Some(stem) if stem.len() >= 3 && !stem.ends_with('s') => stem.to_string(),
        _ => w.to_string(),
    }
}

/// The phrases of a query, as Grounding DINO's prompt splits it: the parts between dots,
/// trimmed, empty ones dropped (`button . door .` → `button`, `door`). A query with no phrase
/// is one empty phrase (it matches nothing).
pub fn phrases(query: &str) -> Vec<&str> {
    let out: Vec<&str> = query
        .split('.')
        .map(str::trim)
        .filter(|p| !p.is_empty())
        .collect();
    if out.is_empty() { vec![""] } else { out }
}

/// Minimum pixels for a segment to be reported.
fn min_pixels(kind: &QueryKind, thing: Option<Thing>) -> usize {
    match (kind, thing) {
        (QueryKind::Buttons, _) | (QueryKind::Words(_), Some(Thing::Button(_))) => 12,
        (QueryKind::Doors, _) | (QueryKind::Words(_), Some(Thing::Door(_))) => 300,
        _ => 30,
    }
}

fn splitmix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^ (x >> 31)
}

impl Sim {
    /// The words a detector and a reader would attach to the thing under `instance` (its
    /// category phrase, printed label, attributes; a button's printed text and what it does; a
    /// door), for free-text queries. None for walls, furniture and fixtures.
    pub fn thing_words(&self, instance: u32) -> Option<BTreeSet<String>> {
        let mut text = String::new();
        match self.thing(instance)? {
            Thing::Object(i) => {
                let o = &self.objects[i];
                text.push_str(&o.category.replace('_', " "));
                if let Some(l) = &o.label {
                    text.push(' ');
                    text.push_str(l);
                }
                for v in o.attributes.values() {
                    text.push(' ');
                    text.push_str(v);
                }
            }
            Thing::Button(b) => {
                text.push_str("elevator button");
                match self.buttons[b].kind {
                    ButtonKind::Call { up } => {
                        text.push_str(if up {
                            " call up arrow"
                        } else {
                            " call down arrow"
                        });
                    }
                    ButtonKind::Cab { floor } => text.push_str(&format!(" floor {floor}")),
                }
            }
            Thing::Door(_) => text.push_str("door"),
            Thing::Furniture(_) | Thing::Fixture => return None,
        }
        Some(words_of(&text).into_iter().collect())
    }

    /// How well the thing under `instance` answers `kind`: 1 for the fixed queries, the share of
    /// the query's words it carries for a free-text query (None: not at all).
    pub(crate) fn match_share(&self, instance: u32, kind: &QueryKind) -> Option<f32> {
        match (self.thing(instance), kind) {
            (Some(Thing::Object(_)), QueryKind::Objects)
            | (Some(Thing::Button(_)), QueryKind::Buttons)
            | (Some(Thing::Door(_)), QueryKind::Doors) => Some(1.0),
            (Some(_), QueryKind::Words(words)) if !words.is_empty() => {
                let have = self.thing_words(instance)?;
                let hits = words.iter().filter(|w| have.contains(*w)).count();
                (hits > 0).then(|| hits as f32 / words.len() as f32)
            }
            _ => None,
        }
    }

    /// How well the thing under `instance` answers `query` (each of its phrases): the best
    /// phrase (its index among [`phrases`]) and [`Sim::match_share`] for it. None: no phrase
    /// matches it. A fixed phrase (`buttons`) beats a free-text one of the same share.
    pub fn query_match(&self, instance: u32, query: &str) -> Option<(usize, f32)> {
        let mut best: Option<(usize, f32)> = None;
        for (i, phrase) in phrases(query).into_iter().enumerate() {
            if let Some(share) = self.match_share(instance, &QueryKind::of(phrase))
                && best.is_none_or(|(_, b)| share > b)
            {
                best = Some((i, share));
            }
        }
        best
    }

    /// Segments of `frame` for `query`, best first.
    pub fn segments(&self, frame: &Frame, query: &str) -> Result<Vec<Segment>, PerceptionError> {
        Ok(self
            .segments_with_instances(frame.seq, query)?
            .into_iter()
            .map(|(_, s)| s)
            .collect())
    }

    /// [`Self::segments`] of the stored frame `seq`, each with the instance it shows (for the
    /// oracle, which checks what its words would find).
    pub fn segments_with_instances(
        &self,
        seq: u64,
        query: &str,
    ) -> Result<Vec<(u32, Segment)>, PerceptionError> {
        let stored = self.stored_frame(seq).ok_or_else(|| {
            PerceptionError(format!(
                "frame {seq} is not one of the simulator's last frames"
            ))
        })?;
        let phrases = phrases(query);
        let kinds: Vec<QueryKind> = phrases.iter().map(|p| QueryKind::of(p)).collect();
        // the runs of equal ids along the rows (a row of one thing is one run): each id is looked
        // up once per run, and its mask filled a run at a time
        let mut runs: BTreeMap<u32, (usize, Vec<(usize, usize)>)> = BTreeMap::new();
        let mut relevant: BTreeMap<u32, Option<(usize, f32)>> = BTreeMap::new();
        let ids = stored.instance.as_slice();
        let mut start = 0;
        while let Some(&id) = ids.get(start) {
            let len = ids[start..]
                .iter()
                .position(|&i| i != id)
                .unwrap_or(ids.len() - start);
            let ok = relevant
                .entry(id)
                .or_insert_with(|| self.query_match(id, query))
                .is_some();
            if ok {
                let (count, id_runs) = runs.entry(id).or_default();
                *count += len;
                id_runs.push((start, len));
            }
            start += len;
        }
        let (w, h) = (
            stored.width,
            (stored.instance.len() / stored.width.max(1) as usize) as u32,
        );
        let mut out = Vec::new();
        for (id, (count, id_runs)) in runs {
            let Some((phrase, share)) = relevant.get(&id).copied().flatten() else {
                continue;
            };
            let kind = &kinds[phrase];
            if count < min_pixels(kind, self.thing(id)) {
                continue;
            }
            let mut mask = Mask::new(w, h);
            for (start, len) in id_runs {
                mask.fill_run(start, len);
            }
            let Some(bbox) = mask.bbox() else { continue };
            let noise = (splitmix(self.seed ^ splitmix(seq ^ splitmix(u64::from(id)))) % 1000)
                as f32
                / 1000.0;
            out.push((
                id,
                Segment {
                    // the phrase as written in the query, as Grounding DINO returns it
                    label: phrases[phrase].to_string(),
                    // a free-text phrase ranks by the share of its words matched first
                    score: if matches!(kind, QueryKind::Words(_)) {
                        0.5 + 0.45 * share - 0.02 * noise
                    } else {
                        0.95 - 0.1 * noise
                    },
                    bbox,
                    mask: Arc::new(mask),
                    tags: Vec::new(),
                },
            ));
        }
        out.sort_by(|a, b| b.1.score.total_cmp(&a.1.score).then(a.0.cmp(&b.0)));
        Ok(out)
    }

    /// The simulator's OCR engine: the printed text an OCR engine would read in `frame` —
    /// every text the renderer printed whose glyphs are at least [`LEGIBLE_TEXT_PX`] tall and
    /// whose ink is at least [`LEGIBLE_INK_FRACTION`] in view (not hidden by something in
    /// front, not cut by the frame's edge), with the box of its ink. Symbols (a call button's
    /// arrow) are not text and are not read. The score grows with the glyph height and the
    /// share in view, as a reader's confidence does. Best first, then left to right.
    ///
    /// [`LEGIBLE_TEXT_PX`]: crate::render::LEGIBLE_TEXT_PX
    /// [`LEGIBLE_INK_FRACTION`]: crate::render::LEGIBLE_INK_FRACTION
    pub fn read_text(&self, frame: &Frame) -> Result<Vec<TextReading>, PerceptionError> {
        let stored = self.stored_frame(frame.seq).ok_or_else(|| {
            PerceptionError(format!(
                "frame {} is not one of the simulator's last frames",
                frame.seq
            ))
        })?;
        let legible = crate::render::LEGIBLE_TEXT_PX;
        let mut out: Vec<TextReading> = stored
            .texts
            .iter()
            .filter(|t| t.legible() && t.text.chars().any(char::is_alphanumeric))
            .filter_map(|t| {
                let bbox = t.bbox?;
                let size = ((t.font_px - legible) / legible).clamp(0.0, 1.0);
                let score = (0.6 + 0.39 * size) * t.visible_fraction().min(1.0);
                Some(TextReading {
                    text: t.text.clone(),
                    score: (score * 1000.0).round() / 1000.0,
                    bbox,
                })
            })
            .collect();
        out.sort_by(|a, b| {
            b.score
                .total_cmp(&a.score)
                .then(a.bbox.x_min.cmp(&b.bbox.x_min))
                .then(a.bbox.y_min.cmp(&b.bbox.y_min))
        });
        Ok(out)
    }
}
