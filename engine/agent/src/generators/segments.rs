//! `segments {query}`: perception segments for a query (`all objects`, `buttons`, `door`),
//! post-processed into distances, drawn as marks. Objects get numbers (`1`, `2`, …); buttons get
//! letters (`A`, `B`, …) in panel order, top to bottom then left to right, because button
//! faces carry printed digits a numbered mark would be confused with. Small segments (buttons,
//! cans) get their mark beside them with a leader line, and no mark covers the text the OCR
//! stage read ([`text_mask`]). The words of the options and of the scene description are
//! [`bumble_perception::scene`]'s, one function of the segments, their depth and the OCR
//! readings for every perception path. Without Set-of-Mark the VLM describes the object in
//! words and [`resolve_description`] queries perception with the noun phrase of that text and
//! picks among the segments with its position and distance words.

use super::{Binding, Candidate, GenContext, Generated, StepCache};
use bumble_core::TextReading;
use bumble_geom::Mask;
use bumble_geom::mask::PixelBox;
use bumble_perception::scene::View;
pub use bumble_perception::scene::{
    distance_text, is_button_query, mark_id, mark_id_for, panel_order, panel_positions,
};
use bumble_perception::{
    Description, MarkOptions, MarkRequest, Perceived, draw_segment_marks_clear_of, resolve,
};
pub use bumble_perception::{size_word, view_position};
use std::sync::Arc;

/// Segments smaller than this many pixels get their mark beside them, not on them.
pub const SMALL_SEGMENT_PX: usize = 900;
/// Segments whose box is smaller than this (pixels, about 90 × 90) are small objects too: a
/// can at arm's length, whose face (label, colour) the VLM must see whole.
pub const SMALL_BOX_PX: u32 = 8_000;

/// Whether a segment's mark goes beside it with a leader line (buttons always: their face is
/// what the VLM reads).
pub fn mark_beside(p: &Perceived, query: &str) -> bool {
    let b = p.segment.bbox;
    let box_px = (b.x_max - b.x_min + 1) * (b.y_max - b.y_min + 1);
    is_button_query(query) || p.segment.mask.count() < SMALL_SEGMENT_PX || box_px < SMALL_BOX_PX
}

/// Perceives `query` in this step's frame once (into the step's cache); later calls reuse it. Button queries
/// come back in panel order (see [`panel_order`]), so mark `A` is the top button.
pub fn perceive(ctx: &mut GenContext<'_>, query: &str) -> Result<(), String> {
    if !ctx.step.perceived.contains_key(query) {
        let segments = ctx
            .perception
            .segments(&ctx.obs.frame, query)
            .map_err(|e| e.to_string())?;
        let perceived = bumble_perception::scene::perceived(&ctx.obs.frame, segments, query);
        ctx.step.perceived.insert(query.to_string(), perceived);
    }
    Ok(())
}

/// This step's text mask: the boxes of the text the OCR stage read (so no mark covers it);
/// `None` with the stage off (marks then keep clear of small segments only).
pub fn text_mask(cache: &StepCache) -> Option<Arc<Mask>> {
    cache.text_mask.clone()
}

/// The mask of the boxes of `texts` in a `width × height` frame; `None` when there are none.
pub fn mask_of_texts(texts: &[TextReading], width: u32, height: u32) -> Option<Mask> {
    if texts.is_empty() || width == 0 || height == 0 {
        return None;
    }
    let mut mask = Mask::new(width, height);
    for t in texts {
        let b = PixelBox {
            x_min: t.bbox.x_min.min(width - 1),
            y_min: t.bbox.y_min.min(height - 1),
            x_max: t.bbox.x_max.min(width - 1),
            y_max: t.bbox.y_max.min(height - 1),
        };
        for y in b.y_min..=b.y_max {
            mask.fill_run(
                y as usize * width as usize + b.x_min as usize,
                (b.x_max - b.x_min + 1) as usize,
            );
        }
    }
    Some(mask)
}

/// The candidate for segment `i` of `view`, with its explanation (the view's words for it).
pub fn candidate(
    view: &View<'_>,
    i: usize,
    frame_seq: u64,
    id: String,
    explanation: String,
) -> Candidate {
    let p = &view.perceived[i];
    Candidate {
        explanation,
        payload: payload(view, i, frame_seq),
        distance_m: p.distance_m,
        feasible: true,
        binding: Binding::Object {
            target: p.to_target(frame_seq),
            tags: p.tags.clone(),
        },
        id,
    }
}

/// A segment candidate's payload (docs/contracts.md): the segment's own, with the text the OCR
/// stage read on it (`null` when none).
fn payload(view: &View<'_>, i: usize, frame_seq: u64) -> serde_json::Value {
    let mut payload = view.perceived[i].payload(frame_seq, i);
    if let Some(o) = payload.as_object_mut() {
        o.insert(
            "text".into(),
            view.texts_on(i)
                .first()
                .map_or(serde_json::Value::Null, |t| t.text.clone().into()),
        );
    }
    payload
}

/// A segment candidate's mark is the object itself: its bounding box in the frame (the image
/// the marks are drawn on).
fn mark_object(c: &mut Candidate, p: &Perceived, frame_px: (u32, u32)) {
    let b = &p.segment.bbox;
    c.mark_at(
        [
            f64::from(b.x_min),
            f64::from(b.y_min),
            f64::from(b.x_max) + 1.0,
            f64::from(b.y_max) + 1.0,
        ],
        frame_px,
    );
}

/// Draws the marks of `perceived` (segments of `query`) on `img`, keeping clear of `text`.
pub fn draw_marks(
    img: &mut image::RgbImage,
    perceived: &[Perceived],
    query: &str,
    text: Option<&Mask>,
) {
    let requests: Vec<MarkRequest<'_>> = perceived
        .iter()
        .enumerate()
        .map(|(i, p)| MarkRequest {
            id: mark_id_for(query, i),
            mask: &p.segment.mask,
            small: mark_beside(p, query),
        })
        .collect();
    draw_segment_marks_clear_of(img, &requests, MarkOptions::default(), text);
}

/// Runs the generator.
pub fn generate(query: &str, ctx: &mut GenContext<'_>) -> Result<Generated, String> {
    let seq = ctx.obs.frame.seq;
    if !ctx.settings.flags.set_of_marks {
        // The VLM names the object in words; perception is queried with them afterwards.
        return Ok(Generated {
            candidates: Vec::new(),
            image: Arc::new(ctx.image.clone()),
            free_text: true,
            image_static: false,
        });
    }
    // the marks of this query are drawn once a step (stage 1 drew `all objects` already)
    let drawn = ctx.step.marked.get(query).cloned();
    let raw = ctx.image;
    let (w, h) = (ctx.obs.frame.width, ctx.obs.frame.height);
    perceive(ctx, query)?;
    let step = &*ctx.step;
    let view = View {
        perceived: step.perceived.get(query).map(Vec::as_slice).unwrap_or(&[]),
        texts: &step.texts,
        width_px: w,
        height_px: h,
        query,
    };
    let candidates: Vec<Candidate> = view
        .options()
        .into_iter()
        .enumerate()
        .map(|(i, (id, explanation))| {
            let mut c = candidate(&view, i, seq, id, explanation);
            mark_object(&mut c, &view.perceived[i], (w, h));
            c
        })
        .collect();
    let image = match drawn {
        Some(image) => image,
        None => {
            let mut image = raw.clone();
            draw_marks(&mut image, view.perceived, query, step.text_mask.as_deref());
            Arc::new(image)
        }
    };
    ctx.step.marked.insert(query.to_string(), image.clone());
    Ok(Generated {
        candidates,
        image,
        free_text: false,
        image_static: false,
    })
}

/// No Set-of-Mark: the segment the VLM's description names, as a candidate whose id is the
/// description itself. The description's noun phrase goes to perception (`query` when it has
/// none: `the leftmost one`); its position, size and distance words — the scene description's
/// own vocabulary (`on the left of the view`, `nearest`, `2.41 m away`) — pick among the
/// segments perception finds ([`bumble_perception::describe`]); without them, the best match.
pub fn resolve_description(
    text: &str,
    query: &str,
    ctx: &mut GenContext<'_>,
) -> Result<Candidate, String> {
    let text = text.trim();
    let seq = ctx.obs.frame.seq;
    let (w, h) = (ctx.obs.frame.width, ctx.obs.frame.height);
    let description = Description::parse(text);
    let noun = if description.noun_phrase.is_empty() {
        query.to_string()
    } else {
        description.noun_phrase.clone()
    };
    perceive(ctx, &noun)?;
    let step = &*ctx.step;
    let view = View {
        perceived: step.perceived.get(&noun).map(Vec::as_slice).unwrap_or(&[]),
        texts: &step.texts,
        width_px: w,
        height_px: h,
        query: &noun,
    };
    let picked = resolve(view.perceived, &description.qualifiers, w, h)
        .ok_or_else(|| format!("perception found nothing matching `{noun}`"))?;
    let what = view.what(picked.index);
    let explanation = if description.qualifiers.is_empty() {
        format!("the best match for `{text}` ({what})")
    } else {
        let said = |qs: &[bumble_perception::Qualifier]| {
            qs.iter()
                .map(|q| format!("`{}`", q.words()))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let mut e = format!(
            "the match for `{text}`: {} segment(s) for `{noun}`, {} of them fit {}",
            view.perceived.len(),
            picked.fitting,
            said(&description.qualifiers)
        );
        if !picked.unmet.is_empty() {
            e.push_str(&format!(" ({} fit none)", said(&picked.unmet)));
        }
        format!("{e}; picked the {what}")
    };
    let mut c = candidate(&view, picked.index, seq, text.to_string(), explanation);
    mark_object(&mut c, &view.perceived[picked.index], (w, h));
    Ok(c)
}

/// A language description of the segments of `query` in a frame, with what the OCR stage read
/// in it (no images: the `inner_monologue` variant, and the scene the `no_som` variant's
/// answers refer to) — [`View::describe`]. `numbered` prefixes each line with its mark id
/// (only when the answers use mark ids).
pub fn describe_segments(
    perceived: &[Perceived],
    texts: &[TextReading],
    width_px: u32,
    height_px: u32,
    query: &str,
    numbered: bool,
) -> String {
    View {
        perceived,
        texts,
        width_px,
        height_px,
        query,
    }
    .describe(numbered)
}
