//! Landmark capture (`bumble landmarks capture`): the robot drives to each landmark's pose,
//! waits until it stands still and its image is sharp, and that image becomes the landmark's
//! goal image — the photographs of the paper's landmark map, taken with the camera the robot
//! uses in trials. It works on any [`RobotBackend`] (a ROS 2 robot, or the simulator to
//! rehearse); the CLI connects one, turns Ctrl-C into `cancel` and prints the events.
//!
//! What "still" and "sharp" mean here: a few looks at the camera a moment apart whose base
//! poses and camera mounts agree within a centimetre and half a degree (nothing moves, a head
//! included), and whose sharpness (the variance of the image's Laplacian) agrees within 15 %
//! (an image still blurred by motion, or still focusing or exposing, is less sharp than the
//! next). The sharpest of those looks is kept. The pose that image was taken at is recorded
//! in `landmarks/capture.json` beside the images, and compared with the landmark's.

use bumble_core::{FailureKind, Frame, Outcome, PrimitiveCall, RobotBackend, RobotState};
use bumble_geom::Pose2;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, VecDeque};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// How long and how closely to watch the robot before an image is taken.
#[derive(Debug, Clone)]
pub struct Settle {
    /// Consecutive looks that must agree.
    pub looks: usize,
    /// Time between two looks.
    pub gap: Duration,
    /// Base or camera movement between looks that still counts as still, metres.
    pub still_m: f64,
    /// Base or camera rotation between looks that still counts as still, radians.
    pub still_rad: f64,
    /// The least sharpness of the agreeing looks over their greatest.
    pub sharp_ratio: f64,
    /// Give up waiting after this long (the landmark then fails, nothing is written).
    pub timeout: Duration,
}

impl Default for Settle {
    fn default() -> Self {
        Settle {
            looks: 3,
            gap: Duration::from_millis(200),
            still_m: 0.01,
            still_rad: 0.5_f64.to_radians(),
            sharp_ratio: 0.85,
            timeout: Duration::from_secs(20),
        }
    }
}

/// How far the reached pose may be from the landmark's before the capture warns.
pub const FAR_M: f64 = 0.3;
/// How far the reached heading may be from the landmark's before the capture warns, degrees.
pub const FAR_DEG: f64 = 15.0;

/// The image kept after the robot settled.
#[derive(Debug, Clone)]
pub struct Shot {
    /// The frame (its base pose is the pose the image was taken at).
    pub frame: Frame,
    /// The robot's state at that look.
    pub state: RobotState,
    /// Its sharpness (variance of the Laplacian of its luma, 8-bit units²).
    pub sharpness: f64,
    /// How long the robot was watched, seconds.
    pub waited_secs: f64,
}

/// Why no image was taken.
#[derive(Debug, Clone, PartialEq)]
pub enum SettleError {
    /// The robot gave no frame.
    Backend(String),
    /// It did not settle within [`Settle::timeout`].
    Timeout(String),
    /// `cancel` said stop.
    Cancelled,
}

/// Watches the robot until it is still and its image sharp (see the module doc).
pub fn settle(
    backend: &mut dyn RobotBackend,
    s: &Settle,
    cancel: &dyn Fn() -> bool,
) -> Result<Shot, SettleError> {
    let t0 = Instant::now();
    let mut window: VecDeque<(Frame, RobotState, f64)> = VecDeque::new();
    let mut why = String::from("no frame yet");
    loop {
        if cancel() {
            return Err(SettleError::Cancelled);
        }
        let o = backend
            .observe()
            .map_err(|e| SettleError::Backend(e.to_string()))?;
        let sharp = sharpness(&o.frame);
        if let Some((last, _, _)) = window.back()
            && let Some(moved) = movement(last, &o.frame, s)
        {
            why = format!("the robot still moves ({moved} between two looks)");
            window.clear();
        }
        window.push_back((o.frame, o.state, sharp));
        while window.len() > s.looks.max(1) {
            window.pop_front();
        }
        if window.len() == s.looks.max(1) {
            let most = window.iter().map(|w| w.2).fold(0.0_f64, f64::max);
            let least = window.iter().map(|w| w.2).fold(f64::INFINITY, f64::min);
            if least >= s.sharp_ratio * most {
                let best = window
                    .iter()
                    .max_by(|a, b| a.2.total_cmp(&b.2))
                    .cloned()
                    .ok_or_else(|| SettleError::Backend("no look kept".into()))?;
                return Ok(Shot {
                    frame: best.0,
                    state: best.1,
                    sharpness: best.2,
                    waited_secs: t0.elapsed().as_secs_f64(),
                });
            }
            why = format!(
                "the image's sharpness still changes ({least:.0} to {most:.0} over {} looks)",
                window.len()
            );
        }
        if t0.elapsed() >= s.timeout {
            return Err(SettleError::Timeout(format!(
                "not still and sharp within {:.0} s: {why}",
                s.timeout.as_secs_f64()
            )));
        }
        std::thread::sleep(s.gap);
    }
}

/// How the robot or its camera moved between two frames, when more than still allows.
fn movement(a: &Frame, b: &Frame, s: &Settle) -> Option<String> {
    let d = (a.base_pose.x_m - b.base_pose.x_m).hypot(a.base_pose.y_m - b.base_pose.y_m);
    let r = wrap(a.base_pose.yaw_rad - b.base_pose.yaw_rad).abs();
    let (ca, cb) = (
        a.camera.mount.camera_in_base(),
        b.camera.mount.camera_in_base(),
    );
    let cd = (ca.translation.vector - cb.translation.vector).norm();
    let cr = ca.rotation.angle_to(&cb.rotation);
    if d > s.still_m || r > s.still_rad {
        Some(format!("base {d:.3} m, {:.1}°", r.to_degrees()))
    } else if cd > s.still_m || cr > s.still_rad {
        Some(format!("camera {cd:.3} m, {:.1}°", cr.to_degrees()))
    } else {
        None
    }
}

/// The sharpness of a frame: the variance of the 4-neighbour Laplacian of its luma (8-bit
/// units²) — motion blur and defocus lower it.
pub fn sharpness(f: &Frame) -> f64 {
    let (w, h) = (f.width as usize, f.height as usize);
    if w < 3 || h < 3 || f.rgb.len() < w * h * 3 {
        return 0.0;
    }
    let luma: Vec<f64> = f
        .rgb
        .chunks_exact(3)
        .take(w * h)
        .map(|p| 0.299 * f64::from(p[0]) + 0.587 * f64::from(p[1]) + 0.114 * f64::from(p[2]))
        .collect();
    let (mut sum, mut sq, mut n) = (0.0, 0.0, 0.0);
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let i = y * w + x;
            let l = luma[i - 1] + luma[i + 1] + luma[i - w] + luma[i + w] - 4.0 * luma[i];
            sum += l;
            sq += l * l;
            n += 1.0;
        }
    }
    let mean = sum / n;
    (sq / n - mean * mean).max(0.0)
}

fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let r = a.rem_euclid(t);
    if r > std::f64::consts::PI { r - t } else { r }
}

/// A landmark to photograph.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    /// Its id.
    pub id: String,
    /// Its floor.
    pub floor: i32,
    /// Its pose (`None` for `--here`: the image is taken where the robot stands).
    pub pose: Option<Pose2>,
    /// Where its goal image goes (absolute).
    pub image: PathBuf,
    /// The same, as building.yaml writes it (relative to the building folder).
    pub image_rel: String,
}

/// What was recorded of one capture (`landmarks/capture.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Record {
    /// The floor.
    pub floor: i32,
    /// The landmark's pose `[x_m, y_m, yaw_rad]` (absent for `--here`).
    pub landmark_pose: Option<[f64; 3]>,
    /// The base pose the image was taken at.
    pub reached_pose: [f64; 3],
    /// Distance between the two, metres.
    pub off_m: f64,
    /// Heading difference, degrees.
    pub off_deg: f64,
    /// The image's sharpness ([`sharpness`]).
    pub sharpness: f64,
    /// How long the robot was watched before the image, seconds.
    pub settle_secs: f64,
    /// The image file, relative to the building folder.
    pub image: String,
    /// The robot (its backend's label).
    pub robot: String,
    /// When, seconds since the Unix epoch.
    pub unix_secs: u64,
}

impl Record {
    /// Whether the reached pose is further from the landmark's than [`FAR_M`] / [`FAR_DEG`].
    pub fn is_far(&self) -> bool {
        self.off_m > FAR_M || self.off_deg.abs() > FAR_DEG
    }
}

/// `landmarks/capture.json`: the last capture of each landmark, by id.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CaptureLog {
    /// Records by landmark id (sorted).
    pub landmarks: BTreeMap<String, Record>,
}

impl CaptureLog {
    /// Reads the log at `path` (empty when there is none yet).
    pub fn load(path: &Path) -> Result<CaptureLog, String> {
        match std::fs::read_to_string(path) {
            Ok(t) => serde_json::from_str(&t).map_err(|e| {
                format!(
                    "`{}` is not a capture log ({e}): move it away to start a new one",
                    path.display()
                )
            }),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(CaptureLog::default()),
            Err(e) => Err(format!("cannot read `{}`: {e}", path.display())),
        }
    }

    /// Writes the log to `path` (whole or not at all).
    pub fn save(&self, path: &Path) -> Result<(), String> {
        let text = serde_json::to_string_pretty(self).map_err(|e| e.to_string())? + "\n";
        write_atomic(path, text.as_bytes())
    }
}

/// Writes `bytes` to `path` through a temporary file beside it, so an interrupted write never
/// leaves half a file where a whole one was.
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), String> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create `{}`: {e}", dir.display()))?;
    }
    let tmp = part_path(path);
    std::fs::write(&tmp, bytes).map_err(|e| format!("cannot write `{}`: {e}", tmp.display()))?;
    std::fs::rename(&tmp, path).map_err(|e| format!("cannot write `{}`: {e}", path.display()))
}

fn part_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".part");
    path.with_file_name(name)
}

/// Writes a frame as an image at `path`, in the format its extension names (`.png`, `.jpg`).
pub fn write_image(frame: &Frame, path: &Path) -> Result<(), String> {
    let img = crate::images::frame_image(frame)?;
    let format = image::ImageFormat::from_path(path).map_err(|_| {
        format!(
            "`{}`: building.yaml names an image format bumble cannot write (use .png or .jpg)",
            path.display()
        )
    })?;
    let mut bytes = std::io::Cursor::new(Vec::new());
    img.write_to(&mut bytes, format)
        .map_err(|e| format!("cannot encode `{}`: {e}", path.display()))?;
    write_atomic(path, bytes.get_ref())
}

/// What happens during a capture, for the progress lines.
#[derive(Debug)]
pub enum Event<'a> {
    /// The image is already there (no `--overwrite`).
    Skipped {
        /// Position in the plan, from 1.
        index: usize,
        /// Landmarks in the plan.
        total: usize,
        /// The landmark.
        target: &'a Target,
    },
    /// Driving to it.
    Driving {
        /// Position in the plan, from 1.
        index: usize,
        /// Landmarks in the plan.
        total: usize,
        /// The landmark.
        target: &'a Target,
    },
    /// Its image is written.
    Captured {
        /// Position in the plan, from 1.
        index: usize,
        /// Landmarks in the plan.
        total: usize,
        /// The landmark.
        target: &'a Target,
        /// What was recorded.
        record: &'a Record,
    },
    /// No image: the drive or the settling failed (the capture goes on with the next).
    Failed {
        /// Position in the plan, from 1.
        index: usize,
        /// Landmarks in the plan.
        total: usize,
        /// The landmark.
        target: &'a Target,
        /// Why.
        reason: String,
    },
}

/// Why a capture stopped before its last landmark.
#[derive(Debug, Clone, PartialEq)]
pub enum Stop {
    /// `cancel` said stop (the robot's goal was cancelled).
    Cancelled,
    /// The robot cannot be reached (no Nav2, no camera, the link gone).
    Unreachable(String),
    /// Writing an image or the log failed.
    Write(String),
}

/// What a capture did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Summary {
    /// Landmarks whose image was written.
    pub captured: Vec<String>,
    /// Landmarks skipped (image there).
    pub skipped: Vec<String>,
    /// Landmarks that failed, with why.
    pub failed: Vec<(String, String)>,
    /// Captured landmarks whose reached pose is far from theirs.
    pub far: Vec<String>,
    /// Why it stopped early, if it did.
    pub stopped: Option<Stop>,
}

/// What a capture is asked.
pub struct Plan<'a> {
    /// The landmarks, in the order to visit.
    pub targets: Vec<Target>,
    /// Take images that are there again.
    pub overwrite: bool,
    /// How to settle.
    pub settle: Settle,
    /// `landmarks/capture.json`.
    pub log_path: PathBuf,
    /// Stops the capture (Ctrl-C); the backend cancels its running goal on its own flag.
    pub cancel: &'a dyn Fn() -> bool,
}

/// Drives to each target, settles, writes its image and its record; calls `on_event` as it
/// goes. Stops early on `cancel`, on a robot that cannot be reached, or a write that fails;
/// a landmark the robot cannot reach (or settle at) fails alone.
pub fn capture(
    backend: &mut dyn RobotBackend,
    plan: &Plan<'_>,
    on_event: &mut dyn FnMut(Event<'_>),
) -> Summary {
    let mut sum = Summary::default();
    let mut log = match CaptureLog::load(&plan.log_path) {
        Ok(l) => l,
        Err(e) => {
            sum.stopped = Some(Stop::Write(e));
            return sum;
        }
    };
    let total = plan.targets.len();
    let robot = backend.label();
    for (i, t) in plan.targets.iter().enumerate() {
        let index = i + 1;
        if (plan.cancel)() {
            sum.stopped = Some(Stop::Cancelled);
            return sum;
        }
        if t.image.exists() && !plan.overwrite {
            sum.skipped.push(t.id.clone());
            on_event(Event::Skipped {
                index,
                total,
                target: t,
            });
            continue;
        }
        if let Some(pose) = t.pose {
            on_event(Event::Driving {
                index,
                total,
                target: t,
            });
            let out = backend.execute(&PrimitiveCall::NavigateToPose {
                landmark: Some(t.id.clone()),
                floor: t.floor,
                pose,
            });
            if (plan.cancel)() {
                sum.stopped = Some(Stop::Cancelled);
                return sum;
            }
            if !out.success {
                let reason = reason_of(&out);
                if out.details.contains_key(Outcome::INFRASTRUCTURE) {
                    sum.stopped = Some(Stop::Unreachable(format!("{}: {reason}", t.id)));
                    return sum;
                }
                sum.failed.push((t.id.clone(), reason.clone()));
                on_event(Event::Failed {
                    index,
                    total,
                    target: t,
                    reason,
                });
                continue;
            }
        }
        let shot = match settle(backend, &plan.settle, plan.cancel) {
            Ok(s) => s,
            Err(SettleError::Cancelled) => {
                sum.stopped = Some(Stop::Cancelled);
                return sum;
            }
            Err(SettleError::Backend(e)) => {
                sum.stopped = Some(Stop::Unreachable(format!("{}: no frame: {e}", t.id)));
                return sum;
            }
            Err(SettleError::Timeout(why)) => {
                sum.failed.push((t.id.clone(), why.clone()));
                on_event(Event::Failed {
                    index,
                    total,
                    target: t,
                    reason: why,
                });
                continue;
            }
        };
        let reached = shot.frame.base_pose;
        let (off_m, off_deg) = match t.pose {
            Some(p) => (
                (reached.x_m - p.x_m).hypot(reached.y_m - p.y_m),
                wrap(reached.yaw_rad - p.yaw_rad).to_degrees(),
            ),
            None => (0.0, 0.0),
        };
        // `+ 0.0`: no -0.0 in the written log
        let record = Record {
            floor: t.floor,
            landmark_pose: t.pose.map(|p| [p.x_m + 0.0, p.y_m + 0.0, p.yaw_rad + 0.0]),
            reached_pose: [reached.x_m + 0.0, reached.y_m + 0.0, reached.yaw_rad + 0.0],
            off_m: off_m + 0.0,
            off_deg: off_deg + 0.0,
            sharpness: shot.sharpness,
            settle_secs: shot.waited_secs,
            image: t.image_rel.clone(),
            robot: robot.clone(),
            unix_secs: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0),
        };
        if let Err(e) = write_image(&shot.frame, &t.image) {
            sum.stopped = Some(Stop::Write(e));
            return sum;
        }
        log.landmarks.insert(t.id.clone(), record.clone());
        if let Err(e) = log.save(&plan.log_path) {
            sum.stopped = Some(Stop::Write(e));
            return sum;
        }
        sum.captured.push(t.id.clone());
        if record.is_far() {
            sum.far.push(t.id.clone());
        }
        on_event(Event::Captured {
            index,
            total,
            target: t,
            record: &record,
        });
    }
    sum
}

fn reason_of(o: &Outcome) -> String {
    let why = o.reason.clone().unwrap_or_else(|| "no reason given".into());
    match o.failure {
        Some(FailureKind::Backend) | None => why,
        Some(k) => format!(
            "{why} ({})",
            serde_json::to_value(k)
                .ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_default()
        ),
    }
}

/// The targets in the order a robot at `from` visits them nearest first (straight-line
/// distance from where it stands after the previous one), for a plan with no order given.
pub fn nearest_first(from: Pose2, mut targets: Vec<Target>) -> Vec<Target> {
    let mut out = Vec::with_capacity(targets.len());
    let mut at = from;
    while !targets.is_empty() {
        let d = |t: &Target| {
            t.pose
                .map(|p| (p.x_m - at.x_m).hypot(p.y_m - at.y_m))
                .unwrap_or(0.0)
        };
        let i = (0..targets.len())
            .min_by(|&a, &b| d(&targets[a]).total_cmp(&d(&targets[b])))
            .unwrap_or(0);
        let t = targets.remove(i);
        if let Some(p) = t.pose {
            at = p;
        }
        out.push(t);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use bumble_geom::{Camera, Intrinsics};
    use std::sync::Arc;

    fn frame(rgb: Vec<u8>, w: u32, h: u32) -> Frame {
        Frame {
            seq: 1,
            width: w,
            height: h,
            rgb: Arc::new(rgb),
            depth_m: Arc::new(vec![1.0; (w * h) as usize]),
            camera: Camera {
                intrinsics: Intrinsics::from_hfov(w, h, 1.0),
                mount: Default::default(),
            },
            base_pose: Pose2::new(0.0, 0.0, 0.0),
        }
    }

    #[test]
    fn blur_lowers_sharpness() {
        let (w, h) = (64u32, 48u32);
        let sharp: Vec<u8> = (0..w * h)
            .flat_map(|i| {
                let v = if (i % w / 4 + i / w / 4) % 2 == 0 {
                    255
                } else {
                    0
                };
                [v, v, v]
            })
            .collect();
        // the same checkerboard smeared horizontally (a robot turning while exposing)
        let luma: Vec<u8> = sharp.chunks(3).map(|p| p[0]).collect();
        let smeared: Vec<u8> = (0..(w * h) as usize)
            .flat_map(|i| {
                let x = i % w as usize;
                let lo = x.saturating_sub(3);
                let hi = (x + 3).min(w as usize - 1);
                let row = i - x;
                let s: u32 = (lo..=hi).map(|k| u32::from(luma[row + k])).sum();
                let v = (s / (hi - lo + 1) as u32) as u8;
                [v, v, v]
            })
            .collect();
        let a = sharpness(&frame(sharp, w, h));
        let b = sharpness(&frame(smeared, w, h));
        assert!(a > 4.0 * b, "sharp {a} vs smeared {b}");
        assert_eq!(sharpness(&frame(vec![90; (w * h * 3) as usize], w, h)), 0.0);
    }

    #[test]
    fn nearest_first_visits_by_distance_from_the_last() {
        let t = |id: &str, x: f64| Target {
            id: id.into(),
            floor: 1,
            pose: Some(Pose2::new(x, 0.0, 0.0)),
            image: PathBuf::from(format!("/tmp/{id}.png")),
            image_rel: format!("landmarks/{id}.png"),
        };
        let got = nearest_first(
            Pose2::new(3.8, 0.0, 0.0),
            vec![t("a", 0.0), t("b", 5.0), t("c", 9.0), t("d", 3.0)],
        );
        let ids: Vec<&str> = got.iter().map(|t| t.id.as_str()).collect();
        assert_eq!(ids, ["d", "b", "c", "a"]);
    }

    #[test]
    fn a_record_is_far_beyond_30_cm_or_15_degrees() {
        let r = |off_m: f64, off_deg: f64| Record {
            floor: 1,
            landmark_pose: None,
            reached_pose: [0.0; 3],
            off_m,
            off_deg,
            sharpness: 1.0,
            settle_secs: 0.0,
            image: String::new(),
            robot: String::new(),
            unix_secs: 0,
        };
        assert!(!r(0.29, 14.0).is_far());
        assert!(r(0.31, 0.0).is_far());
        assert!(r(0.0, -16.0).is_far());
    }
}
