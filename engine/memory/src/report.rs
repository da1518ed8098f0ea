//! `report.html`: one self-contained page per trace that shows the trial like the paper's
//! execution-trace figure. A header gives the task, instruction, building, VLM (marked
//! *privileged* when the oracle decided), variant, seed, result and a cost/latency summary; then
//! per step the annotated image(s), the skill in blue, its parameters, the one-line subtask, the
//! outcome (failures in red with their reason), guard vetoes, timings, and the VLM attempts with
//! their raw answers folded in `<details>`.
//!
//! Images are embedded as base64 data URIs and the CSS is inline, so the page makes no request
//! and can be mailed or opened offline. The page is built from whatever the journal holds: a
//! crashed trial (no `end` line, a cut-off last line) still gets a report that says so.

use crate::MemoryError;
use crate::trace::{Journal, JournalLine, read_journal};
use base64::Engine as _;
use serde_json::Value;
use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::{Component, Path, PathBuf};

/// The report's file name inside a trace folder.
pub const REPORT_FILE: &str = "report.html";

/// Longest prompt text embedded per prompt (characters); longer ones are cut with a note.
const MAX_PROMPT_CHARS: usize = 20_000;

/// Escapes text for HTML element content and attribute values.
pub fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    o
}

fn inside(dir: &Path, rel: &str) -> Option<PathBuf> {
    let p = Path::new(rel);
    if rel.is_empty()
        || p.components()
            .any(|c| !matches!(c, Component::Normal(_) | Component::CurDir))
    {
        return None;
    }
    Some(dir.join(p))
}

/// An `<img>` with the file embedded, or a note when it cannot be.
fn img_tag(dir: &Path, rel: &str, caption: &str) -> String {
    let cap = format!("<figcaption>{}</figcaption>", esc(caption));
    let Some(path) = inside(dir, rel) else {
        return format!(
            "<figure class=\"missing\">image path `{}` is outside the trace{cap}</figure>",
            esc(rel)
        );
    };
    match std::fs::read(&path) {
        Ok(bytes) => {
            let mime = match bumble_core::vlm::ImageMime::sniff(&bytes) {
                Some(m) => m.as_str(),
                None => {
                    return format!(
                        "<figure class=\"missing\">`{}` is not a PNG or JPEG{cap}</figure>",
                        esc(rel)
                    );
                }
            };
            let b64 = base64::engine::general_purpose::STANDARD.encode(&bytes);
            format!(
                "<figure><img alt=\"{}\" title=\"click to see it full size\" onclick=\"zoom(this)\" src=\"data:{mime};base64,{b64}\">{cap}</figure>",
                esc(rel)
            )
        }
        Err(e) => format!(
            "<figure class=\"missing\">image `{}` missing: {}{cap}</figure>",
            esc(rel),
            esc(&e.to_string())
        ),
    }
}

fn pretty(v: &Value) -> String {
    serde_json::to_string_pretty(v).unwrap_or_else(|_| v.to_string())
}

fn value_text(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Null => "—".into(),
        v => v.to_string(),
    }
}

fn opt<T: std::fmt::Display>(v: Option<T>) -> String {
    v.map_or_else(|| "—".to_string(), |x| x.to_string())
}

fn fmt_ms(ms: f64) -> String {
    if ms >= 1000.0 {
        format!("{:.2} s", ms / 1000.0)
    } else {
        format!("{ms:.1} ms")
    }
}

/// Totals over the `vlm` lines.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct VlmTotals {
    /// Calls (attempts) made.
    pub calls: u64,
    /// Attempts whose answer did not validate.
    pub invalid: u64,
    /// Prompt tokens.
    pub input_tokens: u64,
    /// Completion tokens.
    pub output_tokens: u64,
    /// Summed latency.
    pub latency_ms: u64,
}

/// Sums calls, tokens and latency over a journal's `vlm` lines.
pub fn vlm_totals(journal: &Journal) -> VlmTotals {
    let mut t = VlmTotals::default();
    for l in &journal.lines {
        if let JournalLine::Vlm(v) = l {
            t.calls += 1;
            t.invalid += u64::from(!v.valid);
            let u = &v.response["usage"];
            t.input_tokens += u["input_tokens"].as_u64().unwrap_or(0);
            t.output_tokens += u["output_tokens"].as_u64().unwrap_or(0);
            t.latency_ms += v.response["latency_ms"].as_u64().unwrap_or(0);
        }
    }
    t
}

const CSS: &str = r#"
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0;background:#f4f5f7;color:#1d1f23}
main{max-width:1200px;margin:0 auto;padding:16px 24px 48px}
h1{font-size:22px;margin:8px 0 4px}
.instr{font-size:17px;margin:0 0 12px;color:#333}
table.meta{border-collapse:collapse;background:#fff;border:1px solid #ddd;border-radius:6px;margin-bottom:12px}
table.meta td{padding:4px 12px;border-bottom:1px solid #eee;vertical-align:top;font-size:14px}
table.meta td:first-child{color:#666;white-space:nowrap}
.badge{display:inline-block;padding:2px 8px;border-radius:10px;font-weight:600;font-size:13px}
.ok{background:#daf5e0;color:#156b2c}.fail{background:#fde2e1;color:#a1140f}.unknown{background:#e8e8e8;color:#555}
.priv{background:#ffe9b3;color:#7a4b00;border:1px solid #e0a800}
.warn{background:#fff4d6;border:1px solid #e8c56a;padding:8px 12px;border-radius:6px;margin:8px 0;font-size:14px}
.step{background:#fff;border:1px solid #ddd;border-radius:8px;margin:16px 0;padding:12px 16px}
.step h2{font-size:16px;margin:0 0 8px;display:flex;gap:12px;align-items:baseline;flex-wrap:wrap}
.step h2 .n{color:#888;font-weight:500}
.skill{color:#1a56db;font-weight:700;font-family:ui-monospace,Menlo,Consolas,monospace;font-size:17px}
.subtask{font-style:italic;color:#333;margin:2px 0 8px}
.cols{display:flex;gap:16px;align-items:flex-start;flex-wrap:wrap}
.info{flex:1;min-width:320px}
.figs{display:flex;flex-wrap:wrap;gap:10px;margin:0 0 6px;max-width:780px}
figure{margin:0;max-width:380px}
figure img{max-width:380px;width:100%;border:1px solid #ccc;border-radius:4px;display:block}
figcaption{font-size:12px;color:#666;margin-top:2px}
figure.missing{font-size:13px;color:#a1140f;border:1px dashed #d99;padding:8px;border-radius:4px}
ul.params{margin:4px 0 8px 18px;padding:0;font-size:14px}
ul.params code{background:#eef2ff;color:#1a56db;padding:0 4px;border-radius:3px}
.result{font-size:14px;margin:6px 0}
.result.failed{color:#b3140f;font-weight:600}
.result.succeeded{color:#156b2c}
.veto{color:#b3140f;font-size:14px;margin:4px 0}
.err{color:#fff;background:#b3140f;padding:6px 10px;border-radius:4px;font-size:14px;margin:6px 0}
.timing{font-size:12px;color:#777}
details{margin:6px 0;font-size:13px}
summary{cursor:pointer;color:#444}
pre{background:#f6f8fa;border:1px solid #e1e4e8;padding:8px;border-radius:4px;white-space:pre-wrap;word-break:break-word;font-size:12px;max-height:420px;overflow:auto}
.attempt{border-left:3px solid #ccc;padding-left:8px;margin:6px 0}
.attempt.invalid{border-left-color:#d33}
.reasoning{font-size:13px;color:#555;margin:4px 0}
figure img{cursor:zoom-in}
#zoom{display:none;position:fixed;inset:0;background:rgba(0,0,0,.88);z-index:10;overflow:auto;cursor:zoom-out;padding:16px;box-sizing:border-box}
#zoom img{display:block;margin:0 auto;max-width:none;image-rendering:pixelated;border:0}
#zoom div{color:#eee;text-align:center;font-size:14px;margin:8px}
.where{font-size:13px;color:#333;margin:4px 0 8px;display:flex;gap:12px;align-items:center}
.where svg{background:#fff;border:1px solid #ccc;border-radius:4px;flex:none}
.judgement{font-size:14px}
"#;

/// Opens a clicked image at its full size in an overlay; a click or Escape closes it.
const JS: &str = r#"
function zoom(i){var z=document.getElementById('zoom');z.querySelector('img').src=i.src;z.querySelector('div').textContent=(i.parentNode.querySelector('figcaption')||{}).textContent||'';z.style.display='block';}
document.addEventListener('keydown',function(e){if(e.key==='Escape'){document.getElementById('zoom').style.display='none';}});
"#;

fn header(out: &mut String, j: &Journal) {
    let start = j.start();
    let end = j.end();
    let task = start
        .and_then(|s| s.task.clone().or_else(|| s.task_id.clone()))
        .unwrap_or_else(|| "(unnamed task)".into());
    let _ = write!(out, "<h1>bumble trace — {}</h1>", esc(&task));
    match start {
        Some(s) => {
            let _ = write!(out, "<p class=\"instr\">“{}”</p>", esc(&s.instruction));
        }
        None => out.push_str("<p class=\"warn\">The journal has no <code>start</code> line.</p>"),
    }
    let result = match end.map(|e| e.success) {
        Some(Some(true)) => "<span class=\"badge ok\">SUCCESS</span>".to_string(),
        Some(Some(false)) => "<span class=\"badge fail\">FAILURE</span>".to_string(),
        Some(None) => "<span class=\"badge unknown\">no success predicate</span>".to_string(),
        None => "<span class=\"badge unknown\">unfinished: the trial did not end (crash or interrupt)</span>".to_string(),
    };
    out.push_str("<table class=\"meta\">");
    let mut row = |k: &str, v: String| {
        let _ = write!(out, "<tr><td>{}</td><td>{v}</td></tr>", esc(k));
    };
    row("result", result);
    if let Some(e) = end {
        if let Some(r) = &e.reason {
            row("reason", esc(r));
        }
        if !e.judgement.is_null() {
            row("judgement", judgement_html(&e.judgement, e.success));
        }
    }
    if let Some(s) = start {
        let vlm = esc(s.vlm.as_deref().unwrap_or("—"));
        let vlm = if s.privileged {
            format!(
                "{vlm} <span class=\"badge priv\">PRIVILEGED — the oracle decided from simulator ground truth</span>"
            )
        } else {
            vlm
        };
        row("VLM", vlm);
        let place = match (&s.building, &s.scene) {
            (Some(b), Some(sc)) => format!("{} (scene {})", esc(b), esc(sc)),
            (Some(b), None) => esc(b),
            (None, Some(sc)) => format!("scene {}", esc(sc)),
            (None, None) => "—".into(),
        };
        row("building", place);
        row("variant", variant_html(s.variant.as_deref(), &s.settings));
        row("seed", opt(s.seed));
        row("robot", esc(&value_text(&s.robot)));
        let rs = &s.robot_settings;
        if let Some(c) = rs["clutter"].as_str() {
            row("clutter", esc(c));
        }
        let pct = |k: &str| rs[k].as_f64().map(|p| format!("{:.0} %", p * 100.0));
        if let (Some(nan), Some(lidar)) = (pct("nan_depth_prob"), pct("lidar_dropout_prob")) {
            row(
                "sensor faults",
                esc(&format!(
                    "NaN depth {nan} of observations; lidar dropout {lidar} of navigations"
                )),
            );
        }
        row("perception", esc(s.perception.as_deref().unwrap_or("—")));
        if let Some(id) = &s.task_id {
            row("task id", esc(id));
        }
        row("version", esc(s.bumble_version.as_deref().unwrap_or("—")));
        if !s.settings.is_null() {
            row(
                "settings",
                format!(
                    "<details><summary>resolved variant flags</summary><pre>{}</pre></details>",
                    esc(&pretty(&s.settings))
                ),
            );
        }
    }
    let t = vlm_totals(j);
    let steps = end
        .and_then(|e| e.steps)
        .map_or_else(|| j.steps().len().to_string(), |n| n.to_string());
    let mut cost = format!(
        "{steps} step(s); {} VLM call(s) ({} invalid); {} input + {} output tokens; VLM time {}",
        t.calls,
        t.invalid,
        t.input_tokens,
        t.output_tokens,
        fmt_ms(t.latency_ms as f64)
    );
    if let Some(ms) = end.and_then(|e| e.ms) {
        let _ = write!(cost, "; trial {}", fmt_ms(ms));
    }
    row("cost / latency", esc(&cost));
    if let Some(e) = end
        && !e.usage.is_null()
    {
        row(
            "usage",
            format!(
                "<details><summary>ledger summary</summary><pre>{}</pre></details>",
                esc(&pretty(&e.usage))
            ),
        );
    }
    out.push_str("</table>");
    if !j.skipped.is_empty() {
        let lines: Vec<String> = j
            .skipped
            .iter()
            .take(5)
            .map(|s| format!("line {}: {}", s.line_no, s.error))
            .collect();
        let _ = write!(
            out,
            "<div class=\"warn\">{} journal line(s) could not be read and are left out: {}</div>",
            j.skipped.len(),
            esc(&lines.join("; "))
        );
    }
}

/// The judge's verdict as a sentence: `success — the can is in the robot's gripper`.
fn judgement_html(j: &Value, success: Option<bool>) -> String {
    let verdict = match j["success"].as_bool().or(success) {
        Some(true) => "<b style=\"color:#156b2c\">success</b>",
        Some(false) => "<b style=\"color:#a1140f\">not achieved</b>",
        None => "<b>no verdict</b>",
    };
    let detail = j["detail"]
        .as_str()
        .map(str::to_string)
        .unwrap_or_else(|| match j {
            Value::Object(m) => m
                .iter()
                .filter(|(k, _)| k.as_str() != "success")
                .map(|(k, v)| format!("{k}: {}", value_text(v)))
                .collect::<Vec<_>>()
                .join("; "),
            other => value_text(other),
        });
    format!(
        "<span class=\"judgement\">{verdict} — {}</span>",
        esc(&detail)
    )
}

/// The variant's name with its flags in words (`bumble — images, Set-of-Mark, …`).
fn variant_html(variant: Option<&str>, settings: &Value) -> String {
    let mut out = esc(variant.unwrap_or("—"));
    let flag = |k: &str| settings[k].as_bool();
    let mut parts = Vec::new();
    for (k, on, off) in [
        ("images", "images", "no images (scene in words)"),
        (
            "set_of_marks",
            "Set-of-Mark",
            "no Set-of-Mark (objects named in words)",
        ),
        (
            "chain_of_thought",
            "chain-of-thought",
            "no chain-of-thought",
        ),
        (
            "long_term_memory",
            "long-term memory",
            "no long-term memory",
        ),
    ] {
        match flag(k) {
            Some(true) => parts.push(on.to_string()),
            Some(false) => parts.push(off.to_string()),
            None => {}
        }
    }
    if let Some(n) = settings["history_images"].as_u64() {
        parts.push(format!("last {n} step image(s) in the history"));
    }
    if !parts.is_empty() {
        let _ = write!(out, " — {}", esc(&parts.join(", ")));
    }
    out
}

/// The step a trace image belongs to, from its path (`steps/003/…` → 3).
fn image_step(rel: &str) -> Option<u32> {
    let rest = rel.strip_prefix("steps/")?;
    rest.split('/').next()?.parse().ok()
}

/// Floor, pose and nearest landmark of an `observe` line's robot state, in words.
fn where_text(robot: &Value) -> Option<String> {
    let (x, y, yaw) = pose_of(robot)?;
    let mut s = String::new();
    if let Some(f) = robot["floor"].as_i64() {
        let _ = write!(s, "floor {f}");
        if let Some(n) = robot["floor_name"].as_str() {
            let _ = write!(s, " ({n})");
        }
        s.push_str(", ");
    }
    let _ = write!(
        s,
        "pose x {x:.2} m, y {y:.2} m, heading {:.0}°",
        yaw.to_degrees()
    );
    if let Some(l) = robot["nearest_landmark"].as_str() {
        let _ = write!(s, ", near {l}");
    }
    if let Some(e) = robot["in_elevator"].as_str() {
        let _ = write!(s, ", inside elevator {e}");
    }
    if robot["holding"].as_bool() == Some(true) {
        s.push_str(", holding an object");
    }
    Some(s)
}

fn pose_of(robot: &Value) -> Option<(f64, f64, f64)> {
    let p = &robot["pose"];
    if let Some(a) = p.as_array() {
        return Some((
            a.first()?.as_f64()?,
            a.get(1)?.as_f64()?,
            a.get(2)?.as_f64()?,
        ));
    }
    Some((
        p["x_m"].as_f64()?,
        p["y_m"].as_f64()?,
        p["yaw_rad"].as_f64().unwrap_or(0.0),
    ))
}

/// A small SVG map of the trajectory on the current floor up to `step`: earlier poses as a
/// grey line (other floors' legs left out), this step's pose as a blue arrow, the start as a dot.
fn trajectory_svg(j: &Journal, step: u32) -> Option<String> {
    let mut floor_now = None;
    let mut pts: Vec<(u32, Option<i64>, f64, f64, f64)> = Vec::new();
    for l in &j.lines {
        if let JournalLine::Observe(o) = l
            && o.step <= step
            && let Some((x, y, yaw)) = pose_of(&o.robot)
        {
            let f = o.robot["floor"].as_i64();
            if o.step == step {
                floor_now = Some(f);
            }
            pts.push((o.step, f, x, y, yaw));
        }
    }
    let floor_now = floor_now?;
    let here: Vec<&(u32, Option<i64>, f64, f64, f64)> =
        pts.iter().filter(|p| p.1 == floor_now).collect();
    let &&(_, _, cx, cy, cyaw) = here.last()?;
    let (mut x0, mut x1, mut y0, mut y1) = (cx - 1.0, cx + 1.0, cy - 1.0, cy + 1.0);
    for p in &here {
        x0 = x0.min(p.2 - 0.5);
        x1 = x1.max(p.2 + 0.5);
        y0 = y0.min(p.3 - 0.5);
        y1 = y1.max(p.3 + 0.5);
    }
    let size = 120.0;
    let span = (x1 - x0).max(y1 - y0).max(1e-3);
    let sx = |x: f64| (x - x0) / span * (size - 12.0) + 6.0;
    // map y points up, SVG y down
    let sy = |y: f64| size - 6.0 - (y - y0) / span * (size - 12.0);
    let mut svg = format!(
        "<svg width=\"{size}\" height=\"{size}\" viewBox=\"0 0 {size} {size}\" role=\"img\"><title>trajectory on this floor up to step {step} ({:.1} m across)</title>",
        span
    );
    let line: Vec<String> = here
        .iter()
        .map(|p| format!("{:.1},{:.1}", sx(p.2), sy(p.3)))
        .collect();
    if line.len() > 1 {
        let _ = write!(
            svg,
            "<polyline points=\"{}\" fill=\"none\" stroke=\"#999\" stroke-width=\"2\"/>",
            line.join(" ")
        );
    }
    if let Some(first) = here.first() {
        let _ = write!(
            svg,
            "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"3\" fill=\"#666\"/>",
            sx(first.2),
            sy(first.3)
        );
    }
    let (hx, hy) = (sx(cx), sy(cy));
    let (dx, dy) = (cyaw.cos() * 9.0, -cyaw.sin() * 9.0);
    let _ = write!(
        svg,
        "<line x1=\"{hx:.1}\" y1=\"{hy:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"#1a56db\" stroke-width=\"3\"/><circle cx=\"{hx:.1}\" cy=\"{hy:.1}\" r=\"4.5\" fill=\"#1a56db\"/></svg>",
        hx + dx,
        hy + dy
    );
    Some(svg)
}

fn attempt_html(out: &mut String, v: &crate::trace::VlmLine) {
    let r = &v.response;
    let label = match &v.parameter {
        Some(p) => format!("{} / {}", v.stage, p),
        None => v.stage.clone(),
    };
    let _ = write!(
        out,
        "<div class=\"attempt{}\"><b>{}</b>, attempt {} — {}{}; {} in + {} out tokens; {}",
        if v.valid { "" } else { " invalid" },
        esc(&label),
        v.attempt,
        if v.valid {
            "valid"
        } else {
            "<span style=\"color:#b3140f\">invalid</span>"
        },
        v.error
            .as_ref()
            .map(|e| format!(": {}", esc(e)))
            .unwrap_or_default(),
        r["usage"]["input_tokens"].as_u64().unwrap_or(0),
        r["usage"]["output_tokens"].as_u64().unwrap_or(0),
        fmt_ms(r["latency_ms"].as_f64().unwrap_or(0.0)),
    );
    if let Some(m) = r["model"].as_str() {
        let _ = write!(out, "; model {}", esc(m));
    }
    let text = r["text"]
        .as_str()
        .map(String::from)
        .unwrap_or_else(|| pretty(r));
    let _ = write!(out, "<pre>{}</pre>", esc(&text));
    out.push_str("</div>");
}

fn prompt_text(dir: &Path, rel: &str) -> String {
    let Some(p) = inside(dir, rel) else {
        return format!("(prompt path `{rel}` is outside the trace)");
    };
    match std::fs::read_to_string(&p) {
        Ok(t) if t.chars().count() > MAX_PROMPT_CHARS => {
            let cut: String = t.chars().take(MAX_PROMPT_CHARS).collect();
            format!("{cut}\n… (cut at {MAX_PROMPT_CHARS} characters)")
        }
        Ok(t) => t,
        Err(e) => format!("(prompt `{rel}` unreadable: {e})"),
    }
}

fn step_html(out: &mut String, j: &Journal, step: u32) {
    let lines: Vec<&JournalLine> = j.step_lines(step).collect();
    let decision = lines.iter().rev().find_map(|l| {
        if let JournalLine::Decision(d) = l {
            Some(d)
        } else {
            None
        }
    });
    let _ = write!(
        out,
        "<section class=\"step\" id=\"step-{step}\"><h2><span class=\"n\">Step {step}</span>"
    );
    match decision {
        Some(d) => {
            let _ = write!(out, "<span class=\"skill\">{}</span>", esc(&d.skill));
        }
        None => out.push_str("<span class=\"n\">(no skill decided)</span>"),
    }
    out.push_str("</h2><div class=\"cols\">");
    // images: this step's annotated images (stage 1 view, then each parameter's), else the
    // raw frame; images of earlier steps that were re-sent as history are folded away below
    let mut figs: Vec<(String, String)> = Vec::new();
    let mut history: Vec<(String, String)> = Vec::new();
    let mut seen = BTreeSet::new();
    for l in &lines {
        match l {
            JournalLine::Prompt(p) if p.parameter.is_none() => {
                for i in &p.images {
                    if !seen.insert(i.clone()) {
                        continue;
                    }
                    match image_step(i) {
                        Some(s) if s != step => {
                            history.push((i.clone(), format!("from step {s} (sent as history)")))
                        }
                        _ => figs.push((i.clone(), format!("step {step}: current view (stage 1)"))),
                    }
                }
            }
            JournalLine::Parameter(p) => {
                if let Some(i) = &p.image
                    && seen.insert(i.clone())
                {
                    figs.push((
                        i.clone(),
                        format!("step {step}: {} = {}", p.name, p.candidate),
                    ));
                }
            }
            _ => {}
        }
    }
    if figs.is_empty() {
        for l in &lines {
            if let JournalLine::Observe(o) = l
                && let Some(i) = &o.image
                && seen.insert(i.clone())
            {
                figs.push((
                    i.clone(),
                    format!("step {step}: camera frame {}", o.frame_seq),
                ));
            }
        }
    }
    if !figs.is_empty() || !history.is_empty() {
        out.push_str("<div class=\"figs\">");
        for (rel, cap) in &figs {
            out.push_str(&img_tag(&j.dir, rel, cap));
        }
        if !history.is_empty() {
            let _ = write!(
                out,
                "<details style=\"flex-basis:100%\"><summary>{} earlier image(s) sent with this step's prompt</summary><div class=\"figs\">",
                history.len()
            );
            for (rel, cap) in &history {
                out.push_str(&img_tag(&j.dir, rel, cap));
            }
            out.push_str("</div></details>");
        }
        out.push_str("</div>");
    }
    out.push_str("<div class=\"info\">");
    let robot = lines.iter().find_map(|l| match l {
        JournalLine::Observe(o) => Some(&o.robot),
        _ => None,
    });
    if let Some(w) = robot.and_then(where_text) {
        let _ = write!(
            out,
            "<div class=\"where\">{}<span>{}</span></div>",
            trajectory_svg(j, step).unwrap_or_default(),
            esc(&w)
        );
    }
    if let Some(d) = decision {
        let _ = write!(out, "<div class=\"subtask\">{}</div>", esc(&d.subtask));
    }
    let params: Vec<_> = lines
        .iter()
        .filter_map(|l| {
            if let JournalLine::Parameter(p) = l {
                Some(p)
            } else {
                None
            }
        })
        .collect();
    if !params.is_empty() {
        out.push_str("<ul class=\"params\">");
        for p in params {
            let _ = write!(
                out,
                "<li>{} = <code>{}</code>",
                esc(&p.name),
                esc(&p.candidate)
            );
            if let Some(e) = &p.explanation {
                let _ = write!(out, " — {}", esc(e));
            }
            out.push_str("</li>");
        }
        out.push_str("</ul>");
    }
    if let Some(r) = decision.and_then(|d| d.reasoning.as_ref()) {
        let _ = write!(out, "<div class=\"reasoning\">reasoning: {}</div>", esc(r));
    }
    // vetoes, errors and outcomes in the order they happened
    for l in &lines {
        match l {
            JournalLine::Guard(g) => {
                let _ = write!(
                    out,
                    "<div class=\"veto\">✗ guard veto on <b>{}</b>: {}</div>",
                    esc(&g.skill),
                    esc(&g.reason)
                );
            }
            JournalLine::Error(e) => {
                let _ = write!(out, "<div class=\"err\">error: {}</div>", esc(&e.message));
            }
            JournalLine::Execute(e) => {
                let prim = e
                    .primitive
                    .as_deref()
                    .map(|p| format!(" ({})", esc(p)))
                    .unwrap_or_default();
                if e.success {
                    let _ = write!(
                        out,
                        "<div class=\"result succeeded\">✓ {}{prim} succeeded</div>",
                        esc(&e.skill)
                    );
                } else {
                    let code = e
                        .failure
                        .as_deref()
                        .map(|f| format!(" [{}]", esc(f)))
                        .unwrap_or_default();
                    let _ = write!(
                        out,
                        "<div class=\"result failed\">✗ {}{prim} failed{code}: {}</div>",
                        esc(&e.skill),
                        esc(e.reason.as_deref().unwrap_or("no reason given"))
                    );
                }
                if !(e.details.is_null() || e.details.as_object().is_some_and(|m| m.is_empty())) {
                    let _ = write!(
                        out,
                        "<details><summary>details</summary><pre>{}</pre></details>",
                        esc(&pretty(&e.details))
                    );
                }
            }
            _ => {}
        }
    }
    // timings
    let mut timing = Vec::new();
    for l in &lines {
        match l {
            JournalLine::Perceive(p) => timing.push(format!(
                "perception “{}”: {} segment(s){}",
                p.query,
                p.segments.len(),
                p.ms.map(|m| format!(" in {}", fmt_ms(m)))
                    .unwrap_or_default()
            )),
            JournalLine::Execute(e) => {
                if let Some(ms) = e.ms {
                    timing.push(format!("execution {}", fmt_ms(ms)));
                }
            }
            _ => {}
        }
    }
    let vlm: Vec<_> = lines
        .iter()
        .filter_map(|l| {
            if let JournalLine::Vlm(v) = l {
                Some(v)
            } else {
                None
            }
        })
        .collect();
    if !vlm.is_empty() {
        let ms: f64 = vlm
            .iter()
            .map(|v| v.response["latency_ms"].as_f64().unwrap_or(0.0))
            .sum();
        let tin: u64 = vlm
            .iter()
            .map(|v| v.response["usage"]["input_tokens"].as_u64().unwrap_or(0))
            .sum();
        let tout: u64 = vlm
            .iter()
            .map(|v| v.response["usage"]["output_tokens"].as_u64().unwrap_or(0))
            .sum();
        timing.push(format!(
            "VLM {} call(s), {}, {tin} + {tout} tokens",
            vlm.len(),
            fmt_ms(ms)
        ));
    }
    if let Some(t) = lines.iter().map(|l| line_t_ms(l)).max() {
        timing.push(format!("at t = {}", fmt_ms(t as f64)));
    }
    if !timing.is_empty() {
        let _ = write!(
            out,
            "<div class=\"timing\">{}</div>",
            esc(&timing.join(" · "))
        );
    }
    if !vlm.is_empty() {
        let invalid = vlm.iter().filter(|v| !v.valid).count();
        let _ = write!(
            out,
            "<details><summary>VLM attempts ({}{})</summary>",
            vlm.len(),
            if invalid > 0 {
                format!(", {invalid} invalid")
            } else {
                String::new()
            }
        );
        for v in vlm {
            attempt_html(out, v);
        }
        out.push_str("</details>");
    }
    let prompts: Vec<_> = lines
        .iter()
        .filter_map(|l| {
            if let JournalLine::Prompt(p) = l {
                p.file.as_ref().map(|f| (p, f))
            } else {
                None
            }
        })
        .collect();
    if !prompts.is_empty() {
        out.push_str("<details><summary>prompts</summary>");
        for (p, f) in prompts {
            let what = p
                .parameter
                .as_ref()
                .map_or(p.stage.clone(), |x| format!("{} / {x}", p.stage));
            let _ = write!(
                out,
                "<div><b>{}</b> <span class=\"timing\">{}</span><pre>{}</pre></div>",
                esc(&what),
                esc(f),
                esc(&prompt_text(&j.dir, f))
            );
        }
        out.push_str("</details>");
    }
    out.push_str("</div></div></section>");
}

fn line_t_ms(l: &JournalLine) -> u64 {
    match l {
        JournalLine::Start(x) => x.t_ms,
        JournalLine::Observe(x) => x.t_ms,
        JournalLine::Perceive(x) => x.t_ms,
        JournalLine::Prompt(x) => x.t_ms,
        JournalLine::Vlm(x) => x.t_ms,
        JournalLine::Decision(x) => x.t_ms,
        JournalLine::Parameter(x) => x.t_ms,
        JournalLine::Guard(x) => x.t_ms,
        JournalLine::Execute(x) => x.t_ms,
        JournalLine::Error(x) => x.t_ms,
        JournalLine::End(x) => x.t_ms,
        JournalLine::Other { raw, .. } => raw["t_ms"].as_u64().unwrap_or(0),
    }
}

/// The report of a read journal as an HTML string.
pub fn render_report(j: &Journal) -> String {
    let title = j
        .start()
        .and_then(|s| s.task.clone())
        .unwrap_or_else(|| "trace".into());
    let mut out = String::with_capacity(64 * 1024);
    let _ = write!(
        out,
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><meta name=\"viewport\" content=\"width=device-width\"><title>bumble — {}</title><style>{CSS}</style></head><body><main>",
        esc(&title)
    );
    header(&mut out, j);
    for step in j.steps() {
        step_html(&mut out, j, step);
    }
    // errors outside any step (e.g. a provider failure before step 1)
    for l in &j.lines {
        if let JournalLine::Error(e) = l
            && e.step.is_none()
        {
            let _ = write!(out, "<div class=\"err\">error: {}</div>", esc(&e.message));
        }
    }
    out.push_str("<p class=\"timing\">Generated by bumble from journal.jsonl; self-contained (no external requests). Click an image to see it full size.</p></main>");
    let _ = writeln!(
        out,
        "<div id=\"zoom\" onclick=\"this.style.display='none'\"><div></div><img alt=\"full size\"></div><script>{JS}</script></body></html>"
    );
    out
}

/// Reads `trace_dir/journal.jsonl` and writes `trace_dir/report.html`; returns its path.
pub fn write_report(trace_dir: &Path) -> Result<PathBuf, MemoryError> {
    let j = read_journal(trace_dir).map_err(|e| MemoryError::Trace(e.to_string()))?;
    // Secrets are redacted here too: a journal written before a key was registered (or by
    // another tool) must not put it on the page.
    let html = bumble_core::secrets::redact(&render_report(&j)).into_owned();
    let path = j.dir.join(REPORT_FILE);
    let tmp = j.dir.join(format!(".{REPORT_FILE}.tmp"));
    let io = |p: &Path, e: std::io::Error| MemoryError::Io {
        path: p.to_path_buf(),
        message: e.to_string(),
    };
    std::fs::write(&tmp, html).map_err(|e| io(&tmp, e))?;
    std::fs::rename(&tmp, &path).map_err(|e| io(&path, e))?;
    Ok(path)
}
