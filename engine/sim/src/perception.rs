//! Ground-truth perception: the segments Grounded-SAM would return for the queries skills use
//! (`all objects`, `buttons`, `door`), with masks taken from the instance buffer of the frame.
//! A segment's label is the phrase an open-vocabulary detector would return for it: the
//! object's category phrase (`soda can`) for `all objects` (as Grounded-SAM queried with the
//! category vocabulary returns the phrase that matched), `button` / `door` for those queries,
//! the query's own phrase for a free-text query (which matches objects, buttons and doors by
//! their words and ranks them by the share of the query's words they carry). Its text is the
//! printed text the renderer drew on it when that is large enough to read, and its tags are
//! only the safety tags a detector would also report; no id or hidden attribute leaks to the
//! decider.

use crate::world::{ButtonKind, Sim, Thing};
use bumble_core::{Frame, PerceptionError, Segment};
use bumble_geom::Mask;
use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;

/// Safety tags perception reports (guards veto on them).
pub const SAFETY_TAGS: &[&str] = &["fragile", "person", "wet_floor_sign"];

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

/// The label a segment gets: the query without a leading article or `all`.
pub fn query_label(query: &str) -> String {
    let q = query.trim().to_lowercase();
    let q = q
        .strip_prefix("all ")
        .or_else(|| q.strip_prefix("the "))
        .unwrap_or(&q);
    q.to_string()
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
        let kind = QueryKind::of(query);
        let query_phrase = query_label(query);
        // the runs of equal ids along the rows (a row of one thing is one run): each id is looked
        // up once per run, and its mask filled a run at a time
        let mut runs: BTreeMap<u32, (usize, Vec<(usize, usize)>)> = BTreeMap::new();
        let mut relevant: BTreeMap<u32, Option<f32>> = BTreeMap::new();
        let ids = stored.instance.as_slice();
        let mut start = 0;
        while let Some(&id) = ids.get(start) {
            let len = ids[start..]
                .iter()
                .position(|&i| i != id)
                .unwrap_or(ids.len() - start);
            let ok = relevant
                .entry(id)
                .or_insert_with(|| self.match_share(id, &kind))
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
            if count < min_pixels(&kind, self.thing(id)) {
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
            let tags = match self.thing(id) {
                Some(Thing::Object(i)) => {
                    let o = &self.objects[i];
                    let mut t: Vec<String> = o
                        .tags
                        .iter()
                        .filter(|t| SAFETY_TAGS.contains(&t.as_str()))
                        .cloned()
                        .collect();
                    if o.category == "wet_floor_sign" && !t.iter().any(|t| t == "wet_floor_sign") {
                        t.push("wet_floor_sign".into());
                    }
                    t
                }
                _ => Vec::new(),
            };
            let label = match (&kind, self.thing(id)) {
                (QueryKind::Objects, Some(Thing::Object(i))) => {
                    self.objects[i].category.replace('_', " ")
                }
                (QueryKind::Buttons, _) => "button".to_string(),
                (QueryKind::Doors, _) => "door".to_string(),
                _ => query_phrase.clone(),
            };
            let text = stored
                .texts
                .iter()
                .find(|t| t.instance == id && t.legible())
                .map(|t| t.text.clone());
            out.push((
                id,
                Segment {
                    label,
                    text,
                    // a free-text query ranks by the share of its words matched first
                    score: match relevant.get(&id).copied().flatten() {
                        Some(share) if matches!(kind, QueryKind::Words(_)) => {
                            0.5 + 0.45 * share - 0.02 * noise
                        }
                        _ => 0.95 - 0.1 * noise,
                    },
                    bbox,
                    mask: Arc::new(mask),
                    tags,
                },
            ));
        }
        out.sort_by(|a, b| b.1.score.total_cmp(&a.1.score).then(a.0.cmp(&b.0)));
        Ok(out)
    }

    /// The text mask of `frame`: every pixel the renderer printed text or a symbol on (the
    /// ground truth a text detector approximates).
    pub fn text_mask(&self, frame: &Frame) -> Result<Mask, PerceptionError> {
        let stored = self.stored_frame(frame.seq).ok_or_else(|| {
            PerceptionError(format!(
                "frame {} is not one of the simulator's last frames",
                frame.seq
            ))
        })?;
        let w = stored.width.max(1);
        let h = (stored.text_mask.len() / w as usize) as u32;
        let mut mask = Mask::new(w, h);
        // a run of printed pixels at a time
        let text = stored.text_mask.as_slice();
        let mut start = 0;
        while let Some(off) = text[start..].iter().position(|&t| t) {
            let from = start + off;
            let len = text[from..]
                .iter()
                .position(|&t| !t)
                .unwrap_or(text.len() - from);
            mask.fill_run(from, len);
            start = from + len;
        }
        Ok(mask)
    }
}
