//! Words (`no_som`): the plainest words that name a thing so the loop's own resolution picks
//! it, and wrong-but-valid words for deciders that err on purpose.

use super::{Intent, Oracle};
use crate::perception::QueryKind;
use crate::world::{ButtonKind, Sim, Thing};
use bumble_core::Frame;
use bumble_perception::{Description, Perceived, postprocess_on, resolve, view_position};
use std::collections::BTreeSet;

/// What the loop's own resolution makes of some words ([`Oracle::resolve_words`]).
pub(super) struct Resolved {
    /// The thing (instance id) the words pick.
    picked: u32,
    /// Whether the words alone name it (no other segment answers them as well).
    alone: bool,
    /// How many segments the words' noun phrase finds.
    found: usize,
    /// The intended instance's segment among them, when it is one.
    mine: Option<Perceived>,
}

impl Resolved {
    /// `words` and why, when they pick `instance` alone (`verb` the intended thing among the
    /// found segments, those `kind` segments); words that pick it, but not alone, become
    /// `first_ranked` when none did before.
    fn answer(
        &self,
        words: &str,
        instance: u32,
        verb: &str,
        kind: &str,
        first_ranked: &mut Option<String>,
    ) -> Option<(String, String)> {
        if self.picked != instance {
            return None;
        }
        if self.alone {
            let n = self.found;
            return Some((
                words.to_string(),
                format!(
                    "`{words}` {verb} the intended thing alone among {n} {kind}segment(s) in view"
                ),
            ));
        }
        first_ranked.get_or_insert_with(|| words.to_string());
        None
    }
}

impl Oracle {
    /// Words for the intended thing (`no_som`), the simplest that name it: its category phrase,
    /// then with its colour, its printed label and its other attributes, until the simulator's
    /// perception queried with them ranks that thing alone first among the segments of the
    /// latest frame. When none does (identical chairs), each of those again with the words of
    /// the scene description that tell the thing apart — `nearest` / `farthest`, where it is
    /// in the view, both, its distance — until the loop's resolution of a description
    /// ([`bumble_perception::resolve`], the same code on the same frame) picks that thing
    /// alone. Otherwise the first words that resolve to it, else the most specific words.
    /// The reasoning says what was checked.
    /// The words that may name a thing, plainest first: its category phrase, then with its
    /// colour, then with its printed label — only when the label is legible in the latest
    /// frame, as a model looking at the image could read it (buttons and doors: what they
    /// are). Never a hidden attribute (`diet`, a brand not printed): the oracle's words are
    /// words a model could have. None for furniture and fixtures, which no skill acts on by
    /// name.
    pub(super) fn plain_words(sim: &Sim, instance: u32) -> Option<Vec<String>> {
        let mut options: Vec<String> = Vec::new();
        match sim.thing(instance)? {
            Thing::Object(i) => {
                let o = &sim.objects[i];
                let cat = o.category.replace('_', " ");
                let colour = o
                    .attributes
                    .get("colour")
                    .or_else(|| o.attributes.get("color"));
                let legible = sim.latest_frame().is_some_and(|f| {
                    f.texts
                        .iter()
                        .any(|t| t.instance == instance && t.legible())
                });
                let label = o.label.as_deref().filter(|_| legible);
                options.push(cat.clone());
                if let Some(c) = colour {
                    options.push(format!("{c} {cat}"));
                }
                if let Some(l) = label {
                    options.push(format!("{l} {cat}"));
                    if let Some(c) = colour {
                        options.push(format!("{c} {l} {cat}"));
                    }
                }
            }
            Thing::Button(b) => match sim.buttons[b].kind {
                ButtonKind::Call { up } => {
                    let dir = if up { "up" } else { "down" };
                    options.push(format!("{dir} button"));
                    options.push(format!("elevator call button {dir}"));
                }
                ButtonKind::Cab { floor } => {
                    options.push(format!("button {floor}"));
                    options.push(format!("elevator button for floor {floor}"));
                }
            },
            Thing::Door(_) => options.push("door".into()),
            Thing::Furniture(_) | Thing::Fixture => return None,
        };
        Some(options)
    }

    /// What the loop resolves `words` to in `frame`, and how `instance` fares among the
    /// segments the words' noun phrase finds.
    pub(super) fn resolve_words(
        sim: &Sim,
        frame: &Frame,
        instance: u32,
        words: &str,
    ) -> Option<Resolved> {
        let d = Description::parse(words);
        let found = sim
            .segments_with_instances(frame.seq, &d.noun_phrase)
            .ok()?;
        let ids: Vec<u32> = found.iter().map(|(id, _)| *id).collect();
        let segments = found.into_iter().map(|(_, s)| s).collect();
        let perceived = postprocess_on(frame, segments, None);
        let r = resolve(&perceived, &d.qualifiers, frame.width, frame.height)?;
        let picked = ids[r.index];
        let alone = if d.qualifiers.is_empty() {
            let kind = QueryKind::of(&d.noun_phrase);
            let share = |id: u32| sim.match_share(id, &kind).unwrap_or(0.0);
            ids.iter()
                .filter(|&&id| id != picked)
                .all(|&id| share(id) < share(picked))
        } else {
            r.fitting == 1 && r.unmet.is_empty()
        };
        let mine = ids
            .iter()
            .position(|&id| id == instance)
            .map(|i| perceived[i].clone());
        Some(Resolved {
            picked,
            alone,
            found: ids.len(),
            mine,
        })
    }

    /// Wrong but valid free-text answers (`no_som`), for a decider that errs on purpose
    /// (`noisy:P`): per other thing among the segments of the parameter's perception `query`
    /// in the latest frame (the things the loop would mark), the plainest words that resolve
    /// to that thing, so each names something in view that is not the intended thing. In
    /// instance order.
    pub(super) fn wrong_words(sim: &Sim, intent: &Intent, query: &str) -> Vec<String> {
        let (Some(intended), Some(stored)) =
            (Self::intended_instance(sim, intent), sim.latest_frame())
        else {
            return Vec::new();
        };
        let frame = stored.frame.clone();
        let Ok(segments) = sim.segments_with_instances(frame.seq, query) else {
            return Vec::new();
        };
        let ids: BTreeSet<u32> = segments.iter().map(|(id, _)| *id).collect();
        let mut out: Vec<String> = Vec::new();
        for id in ids {
            if id == intended {
                continue;
            }
            let words = Self::plain_words(sim, id).unwrap_or_default();
            let named = words
                .into_iter()
                .find(|w| Self::resolve_words(sim, &frame, id, w).is_some_and(|r| r.picked == id));
            if let Some(w) = named
                && !out.contains(&w)
            {
                out.push(w);
            }
        }
        out
    }

    pub(super) fn words_answer(sim: &Sim, intent: &Intent) -> Option<(String, String)> {
        let instance = Self::intended_instance(sim, intent)?;
        let frame = sim.latest_frame()?.frame.clone();
        let mut options = Self::plain_words(sim, instance)?;
        let resolved = |words: &str| Self::resolve_words(sim, &frame, instance, words);
        let mut first_ranked: Option<String> = None;
        let mut qualified: Vec<String> = Vec::new();
        for words in &options {
            let Some(r) = resolved(words) else {
                continue;
            };
            if let Some(answer) = r.answer(words, instance, "finds", "", &mut first_ranked) {
                return Some(answer);
            }
            if let Some(p) = r.mine {
                let pos = view_position(&p, frame.width, frame.height);
                qualified.extend([
                    format!("nearest {words}"),
                    format!("farthest {words}"),
                    format!("{words} on the {pos} of the view"),
                    format!("nearest {words} on the {pos} of the view"),
                    format!("farthest {words} on the {pos} of the view"),
                ]);
                if let Some(d) = p.distance_m {
                    qualified.push(format!("{words} {d:.2} m away"));
                }
            }
        }
        for words in &qualified {
            let Some(r) = resolved(words) else {
                continue;
            };
            if let Some(answer) = r.answer(words, instance, "picks", "alike ", &mut first_ranked) {
                return Some(answer);
            }
        }
        match first_ranked {
            Some(w) => Some((
                w.clone(),
                format!("`{w}` resolves to the intended thing (others in view answer it as well)"),
            )),
            None => options.pop().map(|w| {
                (
                    w,
                    "the most specific words for the intended thing (perception may not rank it first)".into(),
                )
            }),
        }
    }
}
