//! `bumble export mcap TRACE --out trial.mcap`: a trace folder (`run.json`, `journal.jsonl`,
//! `steps/NNN/*.png|jpg`) as an MCAP file with ROS 2 message encodings, so Foxglove (or any
//! MCAP reader with ROS 2 support) plays a trial back.
//!
//! | topic | schema (`ros2msg`, CDR) / JSON | from |
//! |---|---|---|
//! | `/camera/color/image_raw/compressed` | `sensor_msgs/msg/CompressedImage` | `observe` images |
//! | `/bumble/annotated/compressed` | `sensor_msgs/msg/CompressedImage` | the images the VLM was shown |
//! | `/tf` | `tf2_msgs/msg/TFMessage` | `map → base_link` at each `observe` |
//! | `/bumble/robot_pose` | `geometry_msgs/msg/PoseStamped` | the same pose |
//! | `/bumble/decision`, `/bumble/outcome`, `/bumble/end` | JSON (`jsonschema`) | `decision`, `execute`, `end` lines |
//! | `/bumble/journal` | JSON (`jsonschema`) | every journal line as it is |
//!
//! Log and header times are the journal's `t_ms` (milliseconds since the trial started), so a
//! trial plays from t = 0. A trace that ends early (a killed trial: no `end` line, a torn last
//! line, missing images) exports what it has; [`Export::warnings`] says what was missing.
#![deny(missing_docs)]

use bumble_geom::Pose2;
use bumble_ros::msg::{
    CompressedImage, Header, Pose, PoseStamped, TfMessage, Time, TransformStamped,
};
use serde::Serialize;
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

/// What an export wrote.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Export {
    /// The MCAP file.
    pub out: PathBuf,
    /// Messages per topic.
    pub messages: BTreeMap<String, u64>,
    /// Journal lines read.
    pub journal_lines: u64,
    /// Whether the trace is complete (it has its `end` line and every image).
    pub complete: bool,
    /// What was missing or skipped (empty for a complete trace).
    pub warnings: Vec<String>,
    /// Time span of the messages, ms.
    pub duration_ms: u64,
}

/// An export that could not be made.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct ExportError(pub String);

/// `std_msgs/Header` and `builtin_interfaces/Time`, as MCAP `ros2msg` dependencies.
const HEADER_DEFS: &str =
    "================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
";

/// The fields of `geometry_msgs/Point` and `geometry_msgs/Vector3`.
const XYZ: &str = "float64 x
float64 y
float64 z
";

/// `geometry_msgs/Quaternion`, as an MCAP `ros2msg` dependency.
const QUATERNION_DEF: &str =
    "================================================================================
MSG: geometry_msgs/Quaternion
float64 x
float64 y
float64 z
float64 w
";

/// `geometry_msgs/Pose` and what it is made of, as MCAP `ros2msg` dependencies.
fn pose_defs() -> String {
    format!(
        "================================================================================
MSG: geometry_msgs/Pose
geometry_msgs/Point position
geometry_msgs/Quaternion orientation
================================================================================
MSG: geometry_msgs/Point
{XYZ}{QUATERNION_DEF}"
    )
}

fn compressed_image_schema() -> String {
    format!("std_msgs/Header header\nstring format\nuint8[] data\n{HEADER_DEFS}")
}

fn tf_schema() -> String {
    format!(
        "geometry_msgs/TransformStamped[] transforms
================================================================================
MSG: geometry_msgs/TransformStamped
std_msgs/Header header
string child_frame_id
geometry_msgs/Transform transform
================================================================================
MSG: geometry_msgs/Transform
geometry_msgs/Vector3 translation
geometry_msgs/Quaternion rotation
================================================================================
MSG: geometry_msgs/Vector3
{XYZ}{QUATERNION_DEF}{HEADER_DEFS}"
    )
}

fn pose_stamped_schema() -> String {
    format!(
        "std_msgs/Header header\ngeometry_msgs/Pose pose\n{}{HEADER_DEFS}",
        pose_defs()
    )
}

/// A ROS 2 message as an MCAP `cdr` payload: the 4-byte encapsulation header (CDR, little
/// endian) and the message.
pub fn cdr<T: Serialize>(m: &T) -> Result<Vec<u8>, ExportError> {
    let body = cdr_encoding::to_vec::<T, byteorder::LittleEndian>(m)
        .map_err(|e| ExportError(format!("encoding a message as CDR: {e}")))?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&[0x00, 0x01, 0x00, 0x00]);
    out.extend_from_slice(&body);
    Ok(out)
}

/// A `cdr` payload (encapsulation header + message) back to a message.
pub fn from_cdr<T: serde::de::DeserializeOwned>(data: &[u8]) -> Result<T, ExportError> {
    match data {
        [0x00, 0x01, _, _, body @ ..] => {
            cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(body)
                .map(|(m, _)| m)
                .map_err(|e| ExportError(format!("decoding a CDR message: {e}")))
        }
        _ => Err(ExportError(
            "not a little-endian CDR payload (no 00 01 encapsulation header)".into(),
        )),
    }
}

fn json_schema(title: &str, required: &[&str]) -> Vec<u8> {
    serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "type": "object",
        "required": required,
    })
    .to_string()
    .into_bytes()
}

struct Channels {
    image: u16,
    annotated: u16,
    tf: u16,
    pose: u16,
    decision: u16,
    outcome: u16,
    end: u16,
    journal: u16,
}

struct Out<W: Write + Seek> {
    w: mcap::Writer<W>,
    seq: BTreeMap<u16, u32>,
    counts: BTreeMap<String, u64>,
    topics: BTreeMap<u16, String>,
    first_ms: Option<u64>,
    last_ms: u64,
}

impl<W: Write + Seek> Out<W> {
    fn write(&mut self, channel: u16, t_ms: u64, data: &[u8]) -> Result<(), ExportError> {
        let seq = self.seq.entry(channel).or_insert(0);
        *seq += 1;
        let t_ns = t_ms.saturating_mul(1_000_000);
        self.w
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: *seq,
                    log_time: t_ns,
                    publish_time: t_ns,
                },
                data,
            )
            .map_err(|e| ExportError(format!("writing a message: {e}")))?;
        let topic = self.topics.get(&channel).cloned().unwrap_or_default();
        *self.counts.entry(topic).or_insert(0) += 1;
        self.first_ms = Some(self.first_ms.map_or(t_ms, |f| f.min(t_ms)));
        self.last_ms = self.last_ms.max(t_ms);
        Ok(())
    }
}

fn stamp(t_ms: u64) -> Time {
    Time::from_nanos((t_ms as i64).saturating_mul(1_000_000))
}

fn image_format(path: &str) -> Option<&'static str> {
    let lower = path.to_ascii_lowercase();
    if lower.ends_with(".png") {
        Some("png")
    } else if lower.ends_with(".jpg") || lower.ends_with(".jpeg") {
        Some("jpeg")
    } else {
        None
    }
}

fn pose_of(v: &Value) -> Option<Pose2> {
    let p = v.get("robot")?.get("pose")?;
    Some(Pose2::new(
        p.get("x_m")?.as_f64()?,
        p.get("y_m")?.as_f64()?,
        p.get("yaw_rad")?.as_f64()?,
    ))
}

/// Exports the trace folder `trace` to the MCAP file `out` (overwritten).
pub fn export(trace: &Path, out: &Path) -> Result<Export, ExportError> {
    if !trace.is_dir() {
        return Err(ExportError(format!(
            "{} is not a trace folder: pass the folder a trial wrote (`bumble run --out DIR`), holding journal.jsonl",
            trace.display()
        )));
    }
    let journal_path = trace.join("journal.jsonl");
    let text = std::fs::read_to_string(&journal_path).map_err(|e| {
        ExportError(format!(
            "cannot read {}: {e} — is {} a trace folder (`bumble run --out DIR`)?",
            journal_path.display(),
            trace.display()
        ))
    })?;
    let mut warnings = Vec::new();
    let mut lines: Vec<(usize, Value)> = Vec::new();
    let total_lines = text.lines().count();
    for (i, l) in text.lines().enumerate() {
        if l.trim().is_empty() {
            continue;
        }
        match serde_json::from_str::<Value>(l) {
            Ok(v) if v.is_object() => lines.push((i + 1, v)),
            Ok(_) | Err(_) => warnings.push(format!(
                "{}:{}: not a JSON object{}; skipped",
                journal_path.display(),
                i + 1,
                if i + 1 == total_lines {
                    " (a torn last line: the trial was stopped while writing it)"
                } else {
                    ""
                }
            )),
        }
    }
    if lines.is_empty() {
        return Err(ExportError(format!(
            "{} has no journal lines: the trial wrote nothing to export",
            journal_path.display()
        )));
    }
    if !lines
        .iter()
        .any(|(_, v)| v.get("type").and_then(Value::as_str) == Some("end"))
    {
        warnings.push(format!(
            "{} has no `end` line: the trial did not finish (killed or crashed); exported the {} lines it has",
            journal_path.display(),
            lines.len()
        ));
    }
    let run: Option<Value> = match std::fs::read_to_string(trace.join("run.json")) {
        Ok(t) => match serde_json::from_str(&t) {
            Ok(v) => Some(v),
            Err(e) => {
                warnings.push(format!(
                    "{}: {e}; metadata from it skipped",
                    trace.join("run.json").display()
                ));
                None
            }
        },
        Err(_) => {
            warnings.push(format!(
                "{} is missing; metadata from it skipped",
                trace.join("run.json").display()
            ));
            None
        }
    };

    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .map_err(|e| ExportError(format!("cannot create {}: {e}", parent.display())))?;
    }
    let file = std::fs::File::create(out)
        .map_err(|e| ExportError(format!("cannot create {}: {e}", out.display())))?;
    let merr = |e: mcap::McapError| ExportError(format!("writing {}: {e}", out.display()));
    let mut w = mcap::WriteOptions::new()
        .compression(None)
        .profile("ros2")
        .library(format!("bumble {}", env!("CARGO_PKG_VERSION")))
        .create(BufWriter::new(file))
        .map_err(merr)?;

    let ros2msg = |w: &mut mcap::Writer<_>, name: &str, text: String| {
        w.add_schema(name, "ros2msg", text.as_bytes()).map_err(merr)
    };
    let s_img = ros2msg(
        &mut w,
        "sensor_msgs/msg/CompressedImage",
        compressed_image_schema(),
    )?;
    let s_tf = ros2msg(&mut w, "tf2_msgs/msg/TFMessage", tf_schema())?;
    let s_pose = ros2msg(
        &mut w,
        "geometry_msgs/msg/PoseStamped",
        pose_stamped_schema(),
    )?;
    // JSON messages: the schema names the message and the keys it always has
    let jsonschema = |w: &mut mcap::Writer<_>, name: &str, required: &[&str]| {
        w.add_schema(name, "jsonschema", &json_schema(name, required))
            .map_err(merr)
    };
    let s_decision = jsonschema(&mut w, "bumble.Decision", &["type", "t_ms", "step"])?;
    let s_outcome = jsonschema(&mut w, "bumble.Outcome", &["type", "t_ms", "success"])?;
    let s_end = jsonschema(&mut w, "bumble.End", &["type", "t_ms", "success"])?;
    let s_line = jsonschema(&mut w, "bumble.JournalLine", &["type", "t_ms"])?;
    let none = BTreeMap::new();
    let mut topics = BTreeMap::new();
    let mut chan = |w: &mut mcap::Writer<_>, schema: u16, topic: &str, enc: &str| {
        let id = w.add_channel(schema, topic, enc, &none).map_err(merr)?;
        topics.insert(id, topic.to_string());
        Ok::<u16, ExportError>(id)
    };
    let c = Channels {
        image: chan(&mut w, s_img, "/camera/color/image_raw/compressed", "cdr")?,
        annotated: chan(&mut w, s_img, "/bumble/annotated/compressed", "cdr")?,
        tf: chan(&mut w, s_tf, "/tf", "cdr")?,
        pose: chan(&mut w, s_pose, "/bumble/robot_pose", "cdr")?,
        decision: chan(&mut w, s_decision, "/bumble/decision", "json")?,
        outcome: chan(&mut w, s_outcome, "/bumble/outcome", "json")?,
        end: chan(&mut w, s_end, "/bumble/end", "json")?,
        journal: chan(&mut w, s_line, "/bumble/journal", "json")?,
    };

    let mut meta = BTreeMap::new();
    if let Some(Value::Object(m)) = &run {
        for (k, v) in m {
            if !v.is_null() {
                meta.insert(
                    format!("run.{k}"),
                    v.as_str()
                        .map(str::to_string)
                        .unwrap_or_else(|| v.to_string()),
                );
            }
        }
    }
    if let Some((_, start)) = lines
        .iter()
        .find(|(_, v)| v.get("type").and_then(Value::as_str) == Some("start"))
        && let Value::Object(m) = start
    {
        for (k, v) in m {
            if v.is_string() || v.is_number() || v.is_boolean() {
                meta.insert(
                    format!("start.{k}"),
                    v.as_str()
                        .map(str::to_string)
                        .unwrap_or_else(|| v.to_string()),
                );
            }
        }
    }
    w.write_metadata(&mcap::records::Metadata {
        name: "bumble.trial".into(),
        metadata: meta,
    })
    .map_err(merr)?;

    let mut o = Out {
        w,
        seq: BTreeMap::new(),
        counts: BTreeMap::new(),
        topics,
        first_ms: None,
        last_ms: 0,
    };
    let mut shown: BTreeSet<String> = BTreeSet::new();
    let mut missing_images = 0usize;
    let mut last_t = 0u64;
    for (line_no, v) in &lines {
        // log times never go back (a clock glitch or a hand-edited trace)
        let t_ms = v
            .get("t_ms")
            .and_then(Value::as_u64)
            .unwrap_or(last_t)
            .max(last_t);
        last_t = t_ms;
        let kind = v.get("type").and_then(Value::as_str).unwrap_or("");
        o.write(c.journal, t_ms, v.to_string().as_bytes())?;
        match kind {
            "observe" => {
                if let Some(rel) = v.get("image").and_then(Value::as_str) {
                    match image_msg(trace, rel, t_ms, "camera_color_optical_frame") {
                        Ok(Some(m)) => o.write(c.image, t_ms, &cdr(&m)?)?,
                        Ok(None) => {}
                        Err(why) => {
                            missing_images += 1;
                            if missing_images <= 5 {
                                warnings.push(format!("journal line {line_no}: {why}"));
                            }
                        }
                    }
                }
                if let Some(p) = pose_of(v) {
                    let header = Header {
                        stamp: stamp(t_ms),
                        frame_id: "map".into(),
                    };
                    let tf = TfMessage {
                        transforms: vec![TransformStamped {
                            header: header.clone(),
                            child_frame_id: "base_link".into(),
                            transform: bumble_ros::msg::Transform {
                                translation: bumble_ros::msg::Point {
                                    x: p.x_m,
                                    y: p.y_m,
                                    z: 0.0,
                                },
                                rotation: bumble_ros::msg::Quaternion::from_yaw(p.yaw_rad),
                            },
                        }],
                    };
                    o.write(c.tf, t_ms, &cdr(&tf)?)?;
                    let ps = PoseStamped {
                        header,
                        pose: Pose::planar(p),
                    };
                    o.write(c.pose, t_ms, &cdr(&ps)?)?;
                }
            }
            "prompt" | "parameter" => {
                let mut paths: Vec<String> = Vec::new();
                if let Some(a) = v.get("images").and_then(Value::as_array) {
                    paths.extend(a.iter().filter_map(Value::as_str).map(str::to_string));
                }
                if let Some(p) = v.get("image").and_then(Value::as_str) {
                    paths.push(p.to_string());
                }
                for rel in paths {
                    // history images repeat in later prompts: each image once
                    if !shown.insert(rel.clone()) {
                        continue;
                    }
                    match image_msg(trace, &rel, t_ms, "bumble_annotated") {
                        Ok(Some(m)) => o.write(c.annotated, t_ms, &cdr(&m)?)?,
                        Ok(None) => {}
                        Err(why) => {
                            missing_images += 1;
                            if missing_images <= 5 {
                                warnings.push(format!("journal line {line_no}: {why}"));
                            }
                        }
                    }
                }
            }
            "decision" => o.write(c.decision, t_ms, v.to_string().as_bytes())?,
            "execute" => o.write(c.outcome, t_ms, v.to_string().as_bytes())?,
            "end" => o.write(c.end, t_ms, v.to_string().as_bytes())?,
            _ => {}
        }
    }
    if missing_images > 5 {
        warnings.push(format!("{} more images are missing", missing_images - 5));
    }
    o.w.finish().map_err(merr)?;
    let mut inner = o.w.into_inner();
    inner
        .flush()
        .map_err(|e| ExportError(format!("writing {}: {e}", out.display())))?;
    Ok(Export {
        out: out.to_path_buf(),
        messages: o.counts,
        journal_lines: lines.len() as u64,
        complete: warnings.is_empty(),
        warnings,
        duration_ms: o.last_ms.saturating_sub(o.first_ms.unwrap_or(0)),
    })
}

/// The image file `rel` of the trace as a `CompressedImage`; None for a format the message
/// cannot carry (not PNG or JPEG), an error naming the file when it is missing.
fn image_msg(
    trace: &Path,
    rel: &str,
    t_ms: u64,
    frame: &str,
) -> Result<Option<CompressedImage>, String> {
    let Some(format) = image_format(rel) else {
        return Ok(None);
    };
    let path = trace.join(rel);
    let data =
        std::fs::read(&path).map_err(|e| format!("image {} not exported: {e}", path.display()))?;
    Ok(Some(CompressedImage {
        header: Header {
            stamp: stamp(t_ms),
            frame_id: frame.into(),
        },
        format: format.into(),
        data,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cdr_has_the_encapsulation_header_and_ros_layout() {
        let m = Header {
            stamp: Time { sec: 1, nanosec: 2 },
            frame_id: "map".into(),
        };
        let b = cdr(&m).expect("cdr");
        // header, sec, nanosec, string length 4 ("map\0"), bytes
        assert_eq!(
            b,
            vec![
                0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 4, 0, 0, 0, b'm', b'a', b'p', 0
            ]
        );
    }

    #[test]
    fn schemas_name_every_dependency() {
        for s in [
            compressed_image_schema(),
            tf_schema(),
            pose_stamped_schema(),
        ] {
            for dep in s
                .lines()
                .filter_map(|l| l.split_whitespace().next())
                .filter(|t| t.contains('/'))
            {
                let dep = dep.trim_end_matches("[]");
                assert!(
                    s.contains(&format!("MSG: {dep}\n")),
                    "{dep} has no definition in\n{s}"
                );
            }
        }
    }
}
