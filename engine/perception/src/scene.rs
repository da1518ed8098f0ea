//! The words of a view: the one function from what a robot's perception knows of a frame — the
//! segments (label from the query, box, mask, score), their depth ([`Perceived`]: distance,
//! map position), the colour of their pixels and, with the OCR stage on, the text read in the
//! frame ([`TextReading`]) — to the texts the model reads: each option's explanation
//! ([`View::option_text`]) and the scene description ([`View::describe`]). The loop calls it the
//! same way whatever produced the segments (the simulator in process, a Grounded-SAM server, the
//! simulator over ROS 2), so the same frame gives the same words on every path; nothing else
//! (a category, a printed label, a tag or an id the perception did not report) can reach a
//! prompt through it.
//!
//! Mark ids are numbers for objects and letters for buttons (button faces carry printed digits
//! a numbered mark would be confused with), buttons in panel order (top row first, left to
//! right), described by where they sit on their panel.

use crate::describe::{size_word, view_position};
use crate::overlay::letters;
use crate::post::Perceived;
use bumble_core::TextReading;

/// Whether a query asks for buttons (their marks are letters, in panel order).
pub fn is_button_query(query: &str) -> bool {
    query.to_lowercase().contains("button")
}

/// The mark id of the `i`-th segment (0-based) of an object query: `1`, `2`, ….
pub fn mark_id(i: usize) -> String {
    (i + 1).to_string()
}

/// The mark id of the `i`-th segment of `query`: letters for buttons, numbers otherwise.
pub fn mark_id_for(query: &str, i: usize) -> String {
    if is_button_query(query) {
        letters(i)
    } else {
        mark_id(i)
    }
}

/// The noun a segment's label names one of: the query phrase without a leading `all` or
/// article, its last word singular (`all objects` → `object`, `buttons` → `button`, `the red
/// markers` → `red marker`).
pub fn noun(label: &str) -> String {
    let mut words: Vec<&str> = label.split_whitespace().collect();
    while words.len() > 1
        && matches!(
            words[0].to_lowercase().as_str(),
            "all" | "the" | "a" | "an" | "every" | "any"
        )
    {
        words.remove(0);
    }
    let Some(last) = words.pop() else {
        return "object".into();
    };
    let single = singular(last);
    words.push(&single);
    words.join(" ")
}

fn singular(w: &str) -> String {
    let lower = w.to_lowercase();
    for end in ["ches", "shes", "xes", "sses"] {
        if lower.ends_with(end) && w.len() > end.len() {
            return w[..w.len() - 2].to_string();
        }
    }
    match w.strip_suffix('s').or_else(|| w.strip_suffix('S')) {
        Some(stem) if stem.len() >= 3 && !lower.ends_with("ss") => stem.to_string(),
        _ => w.to_string(),
    }
}

fn centre(p: &Perceived) -> (f64, f64) {
    let b = p.segment.bbox;
    (
        f64::from(b.x_min + b.x_max) / 2.0,
        f64::from(b.y_min + b.y_max) / 2.0,
    )
}

/// Rows of a panel: segments whose centres lie within half a button's height of each other.
fn rows(perceived: &[Perceived]) -> Vec<usize> {
    let mut heights: Vec<u32> = perceived
        .iter()
        .map(|p| p.segment.bbox.y_max - p.segment.bbox.y_min + 1)
        .collect();
    heights.sort_unstable();
    let tol = f64::from(heights.get(heights.len() / 2).copied().unwrap_or(1)) / 2.0;
    let mut ys: Vec<f64> = perceived.iter().map(|p| centre(p).1).collect();
    ys.sort_by(f64::total_cmp);
    let mut starts: Vec<f64> = Vec::new();
    for y in ys {
        if starts.last().is_none_or(|&s| y - s > tol) {
            starts.push(y);
        }
    }
    perceived
        .iter()
        .map(|p| {
            let y = centre(p).1;
            starts.iter().rposition(|&s| y >= s - 1e-9).unwrap_or(0)
        })
        .collect()
}

/// Sorts segments the way a person reads a panel: top row first, left to right in a row.
pub fn panel_order(perceived: &mut [Perceived]) {
    let row = rows(perceived);
    let mut keyed: Vec<(usize, f64, Perceived)> = perceived
        .iter()
        .zip(row)
        .map(|(p, r)| (r, centre(p).0, p.clone()))
        .collect();
    keyed.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    for (slot, (_, _, p)) in perceived.iter_mut().zip(keyed) {
        *slot = p;
    }
}

fn ordinal(n: usize) -> String {
    let suffix = match (n % 10, n % 100) {
        (1, r) if r != 11 => "st",
        (2, r) if r != 12 => "nd",
        (3, r) if r != 13 => "rd",
        _ => "th",
    };
    format!("{n}{suffix}")
}

/// Where each button sits on its panel, as a detector's boxes say it: `top of the panel (1st
/// of 3 rows)`, `2nd row from the top of 3, left`, `bottom of the panel (3rd of 3 rows)`.
/// Expects panel order.
pub fn panel_positions(perceived: &[Perceived]) -> Vec<String> {
    let row = rows(perceived);
    let n_rows = row.iter().max().map_or(0, |r| r + 1);
    (0..perceived.len())
        .map(|i| {
            let r = row[i];
            let in_row: Vec<usize> = (0..perceived.len()).filter(|&j| row[j] == r).collect();
            let mut s = if n_rows <= 1 {
                "in a single row".to_string()
            } else if r == 0 {
                format!("top of the panel (1st of {n_rows} rows from the top)")
            } else if r + 1 == n_rows {
                format!(
                    "bottom of the panel ({} of {n_rows} rows from the top)",
                    ordinal(r + 1)
                )
            } else {
                format!("{} of {n_rows} rows from the top", ordinal(r + 1))
            };
            if in_row.len() > 1 {
                let k = in_row.iter().position(|&j| j == i).unwrap_or(0);
                let side = match (k, in_row.len()) {
                    (0, _) => "left".to_string(),
                    (k, n) if k + 1 == n => "right".to_string(),
                    (k, n) => format!("{} of {n} from the left", ordinal(k + 1)),
                };
                s.push_str(&format!(", {side}"));
            }
            s
        })
        .collect()
}

/// The segments of `query` in `frame` as the view's words number them: post-processed
/// against the frame's depth ([`crate::postprocess_on`]), buttons in panel order (mark `A` is
/// the top button), others as perception ranked them.
pub fn perceived(
    frame: &bumble_core::Frame,
    segments: Vec<bumble_core::Segment>,
    query: &str,
) -> Vec<Perceived> {
    let mut out = crate::post::postprocess_on(frame, segments, None);
    if is_button_query(query) {
        panel_order(&mut out);
    }
    out
}

/// `1.23 m away` or `distance unknown (no valid depth)`.
pub fn distance_text(d: Option<f64>) -> String {
    match d {
        Some(d) => format!("{d:.2} m away"),
        None => "distance unknown (no valid depth)".to_string(),
    }
}

/// `reads "DIET COLA"`: what the OCR stage read on a segment.
pub fn reads_phrase(t: &TextReading) -> String {
    format!("reads \"{}\"", t.text)
}

/// The segment (index into `perceived`) a reading is printed on: the one whose mask holds the
/// centre of the reading's box (the smallest such mask, when masks overlap), else the smallest
/// whose box holds it. None: it is on none of them (a sign on a wall).
pub fn segment_of(perceived: &[Perceived], t: &TextReading) -> Option<usize> {
    let cx = (t.bbox.x_min + t.bbox.x_max) / 2;
    let cy = (t.bbox.y_min + t.bbox.y_max) / 2;
    let smallest = |fits: &dyn Fn(&Perceived) -> bool, size: &dyn Fn(&Perceived) -> u64| {
        perceived
            .iter()
            .enumerate()
            .filter(|(_, p)| fits(p))
            .min_by_key(|(i, p)| (size(p), *i))
            .map(|(i, _)| i)
    };
    let area = |p: &Perceived| {
        let b = p.segment.bbox;
        u64::from(b.x_max - b.x_min + 1) * u64::from(b.y_max - b.y_min + 1)
    };
    smallest(&|p| p.segment.mask.get(cx, cy), &|p| {
        p.segment.mask.count() as u64
    })
    .or_else(|| {
        smallest(
            &|p| {
                let b = p.segment.bbox;
                (b.x_min..=b.x_max).contains(&cx) && (b.y_min..=b.y_max).contains(&cy)
            },
            &area,
        )
    })
}

/// One query's segments in one frame, with the frame's OCR readings: everything the words of
/// the view are made from.
#[derive(Debug, Clone, Copy)]
pub struct View<'a> {
    /// The segments, post-processed (in the order their marks are numbered).
    pub perceived: &'a [Perceived],
    /// What the OCR stage read in the frame (empty when it is off).
    pub texts: &'a [TextReading],
    /// The frame's width.
    pub width_px: u32,
    /// The frame's height.
    pub height_px: u32,
    /// The query the segments answer.
    pub query: &'a str,
}

impl<'a> View<'a> {
    /// The readings printed on segment `i`, best first.
    pub fn texts_on(&self, i: usize) -> Vec<&'a TextReading> {
        let mut on: Vec<&TextReading> = self
            .texts
            .iter()
            .filter(|t| segment_of(self.perceived, t) == Some(i))
            .collect();
        on.sort_by(|a, b| b.score.total_cmp(&a.score));
        on
    }

    /// The readings on no segment, best first.
    pub fn loose_texts(&self) -> Vec<&'a TextReading> {
        let mut loose: Vec<&TextReading> = self
            .texts
            .iter()
            .filter(|t| segment_of(self.perceived, t).is_none())
            .collect();
        loose.sort_by(|a, b| b.score.total_cmp(&a.score));
        loose
    }

    /// Where each segment is: on its panel for buttons, in the view otherwise (`upper left of
    /// the view`).
    pub fn positions(&self) -> Vec<String> {
        if is_button_query(self.query) {
            panel_positions(self.perceived)
        } else {
            self.perceived
                .iter()
                .map(|p| self.view_position(p))
                .collect()
        }
    }

    fn view_position(&self, p: &Perceived) -> String {
        format!(
            "{} of the view",
            view_position(p, self.width_px, self.height_px)
        )
    }

    /// What an explanation says of segment `i` after its noun and id: `, {position}, reads
    /// "…", 1.23 m away`.
    pub fn facts(&self, i: usize, position: Option<&str>) -> String {
        let p = &self.perceived[i];
        let mut out = String::new();
        if let Some(pos) = position {
            out.push_str(&format!(", {pos}"));
        }
        if let Some(t) = self.texts_on(i).first() {
            out.push_str(&format!(", {}", reads_phrase(t)));
        }
        out.push_str(&format!(", {}", distance_text(p.distance_m)));
        if !p.tags.is_empty() {
            out.push_str(&format!(", tagged {}", p.tags.join(", ")));
        }
        out
    }

    /// The explanation of option `id` for segment `i` (`object 2, lower centre of the view,
    /// reads "PEPSI MAX", 0.52 m away`; `button A, top of the panel (1st of 3 rows from the
    /// top), 0.93 m away`).
    pub fn option_text(&self, i: usize, id: &str, position: &str) -> String {
        format!(
            "{} {id}{}",
            noun(&self.perceived[i].segment.label),
            self.facts(i, Some(position))
        )
    }

    /// Every option: its mark id and its explanation, in mark order.
    pub fn options(&self) -> Vec<(String, String)> {
        let positions = self.positions();
        (0..self.perceived.len())
            .map(|i| {
                let id = mark_id_for(self.query, i);
                let text = self.option_text(i, &id, &positions[i]);
                (id, text)
            })
            .collect()
    }

    /// What a segment is, in a few words, without its mark: `soda can, lower centre of the
    /// view, reads "COKE ZERO", 0.64 m away` (for a free-text answer's resolution).
    pub fn what(&self, i: usize) -> String {
        let p = &self.perceived[i];
        let position = self.view_position(p);
        format!(
            "{}{}",
            noun(&p.segment.label),
            self.facts(i, Some(&position))
        )
    }

    /// The scene in words (the `inner_monologue` variant, and the scene the `no_som` variant's
    /// answers refer to): per segment its noun, the colour of its pixels, what the OCR stage
    /// read on it, its size, where it is in the view, its distance and its map position; then
    /// the text read on no segment. `numbered` prefixes each segment with its mark id (only
    /// when the answers use mark ids).
    pub fn describe(&self, numbered: bool) -> String {
        let query = self.query;
        let mut out = if self.perceived.is_empty() {
            format!("Perception (query `{query}`) finds nothing in view.\n")
        } else {
            format!(
                "Perception (query `{query}`) finds {} segment(s):\n",
                self.perceived.len()
            )
        };
        for (i, p) in self.perceived.iter().enumerate() {
            let noun = noun(&p.segment.label);
            let what = match &p.colour {
                Some(c) => format!("{c} {noun}"),
                None => noun,
            };
            out.push_str("- ");
            if numbered {
                out.push_str(&format!("{} ", mark_id_for(query, i)));
            }
            out.push_str(&what);
            if let Some(t) = self.texts_on(i).first() {
                out.push_str(&format!(" ({})", reads_phrase(t)));
            }
            out.push_str(&format!(
                ": {}, {} of the view, {}",
                size_word(p, self.width_px, self.height_px),
                view_position(p, self.width_px, self.height_px),
                distance_text(p.distance_m)
            ));
            if let Some(c) = p.centroid_map {
                out.push_str(&format!(
                    ", at map ({:.2}, {:.2}), {:.2} m high",
                    c[0], c[1], c[2]
                ));
            }
            if !p.tags.is_empty() {
                out.push_str(&format!(", tagged {}", p.tags.join(", ")));
            }
            out.push('\n');
        }
        let loose = self.loose_texts();
        if !loose.is_empty() {
            out.push_str("Text the OCR stage reads elsewhere in the view:\n");
            for t in loose {
                let fx = f64::from(t.bbox.x_min + t.bbox.x_max) / 2.0 / f64::from(self.width_px);
                let fy = f64::from(t.bbox.y_min + t.bbox.y_max) / 2.0 / f64::from(self.height_px);
                out.push_str(&format!(
                    "- \"{}\", {} of the view\n",
                    t.text,
                    crate::describe::position_words(fx, fy)
                ));
            }
        }
        out.trim_end().to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nouns_of_query_phrases() {
        assert_eq!(noun("all objects"), "object");
        assert_eq!(noun("buttons"), "button");
        assert_eq!(noun("door"), "door");
        assert_eq!(noun("the red markers"), "red marker");
        assert_eq!(noun("boxes"), "box");
        assert_eq!(noun("glasses"), "glass");
        assert_eq!(noun("all"), "all");
        assert_eq!(noun(""), "object");
        assert_eq!(noun("DIET COLA cans"), "DIET COLA can");
    }
}
