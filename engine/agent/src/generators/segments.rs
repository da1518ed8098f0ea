//! `segments {query}`: perception segments for a query (`all objects`, `buttons`, `door`),
//! post-processed into distances, drawn as numbered marks (`1`, `2`, … — any number of them).
//! Small segments (buttons) get their mark beside them. Without Set-of-Mark the VLM describes
//! the object in words and [`resolve_description`] re-queries perception with that text.

use super::{Binding, Candidate, GenContext, Generated};
use bumble_bundle::model::Parameter;
use bumble_perception::{MarkOptions, MarkRequest, Perceived, draw_segment_marks, postprocess_on};

/// Segments smaller than this many pixels get their mark beside them, not on them.
pub const SMALL_SEGMENT_PX: usize = 900;

/// The query of a `segments` parameter (`all objects` when absent).
pub fn query_of(param: &Parameter) -> String {
    param
        .query
        .clone()
        .unwrap_or_else(|| "all objects".to_string())
}

/// Perceives `query` in this step's frame once; later calls reuse the result.
pub fn perceive<'c>(ctx: &'c mut GenContext<'_>, query: &str) -> Result<&'c [Perceived], String> {
    if !ctx.step.perceived.contains_key(query) {
        let segments = ctx
            .perception
            .segments(&ctx.obs.frame, query)
            .map_err(|e| e.to_string())?;
        let perceived = postprocess_on(&ctx.obs.frame, segments, None);
        ctx.step.perceived.insert(query.to_string(), perceived);
    }
    Ok(ctx
        .step
        .perceived
        .get(query)
        .map(Vec::as_slice)
        .unwrap_or(&[]))
}

/// The mark id of the `i`-th segment (0-based): `1`, `2`, ….
pub fn mark_id(i: usize) -> String {
    (i + 1).to_string()
}

/// `1.23 m away` or `distance unknown (no valid depth)`.
pub fn distance_text(d: Option<f64>) -> String {
    match d {
        Some(d) => format!("{d:.2} m away"),
        None => "distance unknown (no valid depth)".to_string(),
    }
}

/// The candidate for segment `i` of `perceived`.
pub fn candidate(p: &Perceived, i: usize, frame_seq: u64, id: String) -> Candidate {
    let mut explanation = format!("{} {id}, {}", p.segment.label, distance_text(p.distance_m));
    if !p.tags.is_empty() {
        explanation.push_str(&format!(", tagged {}", p.tags.join(", ")));
    }
    Candidate {
        explanation,
        payload: p.payload(frame_seq, i),
        distance_m: p.distance_m,
        feasible: true,
        binding: Binding::Object {
            target: p.to_target(frame_seq),
            tags: p.tags.clone(),
        },
        id,
    }
}

/// Draws the numbered marks of `perceived` on `img`.
pub fn draw_marks(img: &mut image::RgbImage, perceived: &[Perceived]) {
    let requests: Vec<MarkRequest<'_>> = perceived
        .iter()
        .enumerate()
        .map(|(i, p)| MarkRequest {
            id: mark_id(i),
            mask: &p.segment.mask,
            small: p.segment.mask.count() < SMALL_SEGMENT_PX,
        })
        .collect();
    draw_segment_marks(img, &requests, MarkOptions::default());
}

/// Runs the generator.
pub fn generate(param: &Parameter, ctx: &mut GenContext<'_>) -> Result<Generated, String> {
    let query = query_of(param);
    let seq = ctx.obs.frame.seq;
    let mut image = ctx.image.clone();
    if !ctx.settings.flags.set_of_marks {
        // The VLM names the object in words; perception is queried with them afterwards.
        return Ok(Generated {
            candidates: Vec::new(),
            image,
            free_text: true,
        });
    }
    let perceived = perceive(ctx, &query)?;
    let candidates: Vec<Candidate> = perceived
        .iter()
        .enumerate()
        .map(|(i, p)| candidate(p, i, seq, mark_id(i)))
        .collect();
    draw_marks(&mut image, perceived);
    Ok(Generated {
        candidates,
        image,
        free_text: false,
    })
}

/// No Set-of-Mark: the best segment perception finds for the VLM's description, as a candidate
/// whose id is the description itself.
pub fn resolve_description(text: &str, ctx: &mut GenContext<'_>) -> Result<Candidate, String> {
    let text = text.trim();
    let seq = ctx.obs.frame.seq;
    let perceived = perceive(ctx, text)?;
    let best = perceived
        .iter()
        .enumerate()
        .max_by(|(ia, a), (ib, b)| a.segment.score.total_cmp(&b.segment.score).then(ib.cmp(ia)))
        .ok_or_else(|| format!("perception found nothing matching `{text}`"))?;
    let mut c = candidate(best.1, best.0, seq, text.to_string());
    c.explanation = format!("the best match for `{text}` ({})", c.explanation);
    Ok(c)
}

/// A language description of the segments (no images: the `inner_monologue` variant).
pub fn describe_scene(
    perceived: &[Perceived],
    width_px: u32,
    height_px: u32,
    query: &str,
) -> String {
    if perceived.is_empty() {
        return format!("Perception (query `{query}`) finds nothing in view.");
    }
    let mut out = format!(
        "Perception (query `{query}`) finds {} segment(s):\n",
        perceived.len()
    );
    for (i, p) in perceived.iter().enumerate() {
        let b = p.segment.bbox;
        let cx = f64::from(b.x_min + b.x_max) / 2.0 / f64::from(width_px.max(1));
        let cy = f64::from(b.y_min + b.y_max) / 2.0 / f64::from(height_px.max(1));
        let horiz = if cx < 0.33 {
            "left"
        } else if cx > 0.67 {
            "right"
        } else {
            "centre"
        };
        let vert = if cy < 0.33 {
            "upper"
        } else if cy > 0.67 {
            "lower"
        } else {
            "middle"
        };
        let area = f64::from(b.x_max - b.x_min + 1) * f64::from(b.y_max - b.y_min + 1)
            / (f64::from(width_px.max(1)) * f64::from(height_px.max(1)));
        let size = if area > 0.1 {
            "large"
        } else if area > 0.01 {
            "medium"
        } else {
            "small"
        };
        let pos = p
            .centroid_map
            .map(|c| format!(", at map ({:.2}, {:.2}), {:.2} m high", c[0], c[1], c[2]))
            .unwrap_or_default();
        out.push_str(&format!(
            "- {} {}: {size}, {vert} {horiz} of the view, {}{pos}",
            p.segment.label,
            mark_id(i),
            distance_text(p.distance_m)
        ));
        if !p.tags.is_empty() {
            out.push_str(&format!(", tagged {}", p.tags.join(", ")));
        }
        out.push('\n');
    }
    out
}
