//! Ground-truth perception: the segments Grounded-SAM would return for the queries skills use
//! (`all objects`, `buttons`, `door`), with masks taken from the instance buffer of the frame.
//! A segment's label is the phrase an open-vocabulary detector would return for it: the
//! object's category phrase (`soda can`) for `all objects` (as Grounded-SAM queried with the
//! category vocabulary returns the phrase that matched), `button` / `door` for those queries,
//! the query's own noun for a free-text query. Its text is the printed text the renderer drew on
//! it when that is large enough to read, and its tags are only the safety tags a detector would
//! also report; no id or hidden attribute leaks to the decider.

use crate::world::{Sim, Thing};
use bumble_core::{Frame, PerceptionError, Segment};
use bumble_geom::Mask;
use std::collections::BTreeMap;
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
    /// Objects whose category, label or attributes contain one of these words.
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
            _ => QueryKind::Words(
                q.split(|c: char| !c.is_alphanumeric())
                    .filter(|w| w.len() > 2)
                    .map(str::to_string)
                    .collect(),
            ),
        }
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
fn min_pixels(kind: &QueryKind) -> usize {
    match kind {
        QueryKind::Buttons => 12,
        QueryKind::Doors => 300,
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
    /// Whether the thing under `instance` answers `kind`.
    fn matches(&self, instance: u32, kind: &QueryKind) -> bool {
        match (self.thing(instance), kind) {
            (Some(Thing::Object(_)), QueryKind::Objects) => true,
            (Some(Thing::Button(_)), QueryKind::Buttons) => true,
            (Some(Thing::Door(_)), QueryKind::Doors) => true,
            (Some(Thing::Object(i)), QueryKind::Words(words)) => {
                let o = &self.objects[i];
                let mut text = o.category.replace('_', " ").to_lowercase();
                if let Some(l) = &o.label {
                    text.push(' ');
                    text.push_str(&l.to_lowercase());
                }
                for v in o.attributes.values() {
                    text.push(' ');
                    text.push_str(&v.to_lowercase());
                }
                words.iter().any(|w| text.contains(w.as_str()))
            }
            _ => false,
        }
    }

    /// Segments of `frame` for `query`, best first.
    pub fn segments(&self, frame: &Frame, query: &str) -> Result<Vec<Segment>, PerceptionError> {
        let stored = self.stored_frame(frame.seq).ok_or_else(|| {
            PerceptionError(format!(
                "frame {} is not one of the simulator's last frames",
                frame.seq
            ))
        })?;
        let kind = QueryKind::of(query);
        let query_phrase = query_label(query);
        let mut pixels: BTreeMap<u32, Vec<u32>> = BTreeMap::new();
        let mut relevant: BTreeMap<u32, bool> = BTreeMap::new();
        for (i, &id) in stored.instance.iter().enumerate() {
            let ok = *relevant
                .entry(id)
                .or_insert_with(|| self.matches(id, &kind));
            if ok {
                pixels.entry(id).or_default().push(i as u32);
            }
        }
        let (w, h) = (
            stored.width,
            (stored.instance.len() / stored.width.max(1) as usize) as u32,
        );
        let mut out = Vec::new();
        for (id, px) in pixels {
            if px.len() < min_pixels(&kind) {
                continue;
            }
            let mut mask = Mask::new(w, h);
            for &i in &px {
                mask.set(i % w, i / w, true);
            }
            let Some(bbox) = mask.bbox() else { continue };
            let noise = (splitmix(self.seed ^ splitmix(frame.seq ^ splitmix(u64::from(id)))) % 1000)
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
                    score: 0.95 - 0.1 * noise,
                    bbox,
                    mask: Arc::new(mask),
                    tags,
                },
            ));
        }
        out.sort_by(|a, b| b.1.score.total_cmp(&a.1.score).then(a.0.cmp(&b.0)));
        Ok(out.into_iter().map(|(_, s)| s).collect())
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
        for (i, &t) in stored.text_mask.iter().enumerate() {
            if t {
                mask.set(i as u32 % w, i as u32 / w, true);
            }
        }
        Ok(mask)
    }
}
