//! `bumble landmarks capture`: the goal images of a floor's landmarks, taken by the robot
//! itself (`bumble_agent::capture` drives, settles and writes; this module reads the flags,
//! connects the robot, turns Ctrl-C / SIGTERM into a cancel, prints a line per landmark, and
//! for `--here` adds the landmark to building.yaml with `bumble_bundle::edit`).

use super::robots;
use crate::cli::{ExitError, exit};
use crate::term;
use bumble_agent::capture::{self, Event, FAR_DEG, FAR_M, Plan, Settle, Stop, Target};
use bumble_bundle::backends::Backend;
use bumble_bundle::edit::{self, NewLandmark};
use bumble_core::RobotBackend;
use bumble_geom::Pose2;
use clap::{Args, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicU8, Ordering};

const CAPTURE_EXAMPLES: &str = "Examples:
  bumble landmarks capture --robot ros2 --building w1 --start junction9_1
      every landmark of the robot's floor (junction9_1's) without an image yet
  bumble landmarks capture --robot ros2 --building w1 --start junction9_1 --landmark kitchen_1 --overwrite
  bumble landmarks capture --robot ros2 --building w1 --start junction9_1 --here lift_lobby_1 --room \"elevator lobby\"
      a new landmark where the (teleoperated) robot stands
  bumble landmarks capture --robot sim --building b1 --start corridor_w_1
      rehearse on the simulator (the images `bumble sim render-landmarks` renders)";

/// `bumble landmarks …`
#[derive(Debug, Subcommand)]
pub enum LandmarksCommand {
    /// Photograph landmarks with the robot's camera: drive to each landmark's pose of the
    /// robot's floor with Nav2, wait until the robot is still and the image sharp, write the
    /// image where building.yaml says, and record the pose reached in landmarks/capture.json
    /// (a warning when it is more than 0.3 m / 15° from the landmark's). Images already there
    /// are skipped (resume by running it again). One floor at a time: it does not ride
    /// elevators. Ctrl-C cancels the robot's goal. Exit 0 when every landmark has its image, 1
    /// when some could not be taken, 2 on usage errors, 3 when the robot cannot be reached,
    /// 130 / 143 when interrupted.
    #[command(after_help = CAPTURE_EXAMPLES)]
    Capture(CaptureFlags),
}

/// The flags of `bumble landmarks capture`.
#[derive(Debug, Args)]
pub struct CaptureFlags {
    /// The robot: ros2 (Nav2 + an RGB-D camera, docs/ros2.md), or sim to rehearse.
    #[arg(long)]
    pub robot: String,
    /// The building (its folder under buildings.d/).
    #[arg(long)]
    pub building: String,
    /// The landmark the robot stands at now, which gives its floor.
    #[arg(long, value_name = "LANDMARK")]
    pub start: String,
    /// Only these landmarks, in this order (repeat the flag); default: every landmark of the
    /// floor, nearest first.
    #[arg(long = "landmark", value_name = "ID", conflicts_with = "here")]
    pub landmarks: Vec<String>,
    /// Take images that are already there again.
    #[arg(long)]
    pub overwrite: bool,
    /// Add a new landmark ID at the robot's current pose with its image (no driving: for
    /// landmarks placed by teleoperation); building.yaml gets its line.
    #[arg(long, value_name = "ID")]
    pub here: Option<String>,
    /// The room of the --here landmark.
    #[arg(long, requires = "here")]
    pub room: Option<String>,
    /// The bundle folder.
    #[arg(long, default_value = ".")]
    pub bundle: PathBuf,
}

/// Runs a `bumble landmarks` command.
pub fn run(cmd: LandmarksCommand) -> anyhow::Result<ExitCode> {
    match cmd {
        LandmarksCommand::Capture(f) => capture_cmd(&f),
    }
}

/// The signal that stopped the capture (0: none, 2: SIGINT, 15: SIGTERM).
static SIGNAL: AtomicU8 = AtomicU8::new(0);

fn capture_cmd(f: &CaptureFlags) -> anyhow::Result<ExitCode> {
    let info = robots::lookup(&f.robot)?;
    robots::check_built(info)?;
    let bundle = super::load_bundle_for(
        &f.bundle,
        &f.building,
        super::POSITION_CODES,
        "landmarks capture",
    )?;
    let bb = bundle.building(&f.building)?;
    let ids = super::landmark_ids(bb);
    let unknown = |what: &str, id: &str| {
        let hint = super::landmark_hint(&ids, id);
        anyhow::anyhow!(
            "{what} `{id}` is not a landmark of building `{}`; {hint}",
            f.building
        )
    };
    let start = bb
        .config
        .landmarks
        .iter()
        .find(|l| l.id.value == f.start)
        .ok_or_else(|| unknown("--start", &f.start))?;
    let floor = start.floor.value;
    let world = Arc::new(super::route::world_of(&bundle, &f.building)?);
    let building_yaml = bb.dir.join("building.yaml");
    let log_path = bb.dir.join("landmarks").join("capture.json");

    let (targets, here) = match &f.here {
        Some(id) => {
            if ids.contains(&id.as_str()) {
                anyhow::bail!(
                    "--here `{id}`: building `{}` already has that landmark; to take its image again: --landmark {id} --overwrite",
                    f.building
                );
            }
            let image_rel = format!("landmarks/{id}.png");
            let new = NewLandmark {
                id: id.clone(),
                floor,
                pose: [0.0; 3],
                image: image_rel.clone(),
                room: f.room.clone(),
            };
            // the edit must be possible before the robot is asked anything
            let text = std::fs::read_to_string(&building_yaml)
                .map_err(|e| anyhow::anyhow!("cannot read `{}`: {e}", building_yaml.display()))?;
            edit::add_landmark(&text, &new).map_err(|e| anyhow::anyhow!("--here `{id}`: {e}"))?;
            let t = Target {
                id: id.clone(),
                floor,
                pose: None,
                image: bb.dir.join(&image_rel),
                image_rel,
            };
            if t.image.exists() && !f.overwrite {
                anyhow::bail!(
                    "--here `{id}`: `{}` is already there (no landmark names it): --overwrite replaces it",
                    t.image.display()
                );
            }
            (vec![t], Some(new))
        }
        None => {
            let target = |l: &bumble_bundle::model::Landmark| Target {
                id: l.id.value.clone(),
                floor: l.floor.value,
                pose: Some(Pose2::new(
                    l.pose.value[0],
                    l.pose.value[1],
                    l.pose.value[2],
                )),
                image: bb.dir.join(&l.image.value),
                image_rel: l.image.value.clone(),
            };
            let targets = if f.landmarks.is_empty() {
                let on_floor: Vec<Target> = bb
                    .config
                    .landmarks
                    .iter()
                    .filter(|l| l.floor.value == floor)
                    .map(target)
                    .collect();
                let from = Pose2::new(
                    start.pose.value[0],
                    start.pose.value[1],
                    start.pose.value[2],
                );
                capture::nearest_first(from, on_floor)
            } else {
                let mut out: Vec<Target> = Vec::new();
                for id in &f.landmarks {
                    let l = bb
                        .config
                        .landmarks
                        .iter()
                        .find(|l| &l.id.value == id)
                        .ok_or_else(|| unknown("--landmark", id))?;
                    if l.floor.value != floor {
                        anyhow::bail!(
                            "--landmark `{id}` is on floor {}, the robot on floor {floor} (--start {}): capture one floor at a time — take the robot to floor {} and give a --start there",
                            l.floor.value,
                            f.start,
                            l.floor.value
                        );
                    }
                    if !out.iter().any(|t| &t.id == id) {
                        out.push(target(l));
                    }
                }
                out
            };
            (targets, None)
        }
    };

    // Ctrl-C / SIGTERM: the backend cancels its running goal, the capture stops after it
    let cancelled = Arc::new(std::sync::atomic::AtomicBool::new(false));
    stop_on_signals(cancelled.clone());
    let cancel = {
        let c = cancelled.clone();
        move || c.load(Ordering::Relaxed)
    };
    let mut backend = connect(
        info.backend,
        &bundle,
        &f.building,
        &f.start,
        floor,
        world,
        cancel.clone(),
    )?;
    let label = backend.label();
    term::out(&format!(
        "landmarks capture: {} landmark(s) of {} floor {floor} on {label}{}",
        targets.len(),
        f.building,
        if f.overwrite {
            ", taking existing images again"
        } else {
            ""
        }
    ));
    if here.is_none() {
        warn_if_not_at_start(backend.as_mut(), start, &f.start);
    }
    let plan = Plan {
        targets,
        overwrite: f.overwrite,
        settle: Settle::default(),
        log_path: log_path.clone(),
        cancel: &cancel,
    };
    let sum = capture::capture(backend.as_mut(), &plan, &mut print_event);

    if let (Some(new), Some(id)) = (&here, sum.captured.first()) {
        let log = capture::CaptureLog::load(&log_path).map_err(|e| anyhow::anyhow!(e))?;
        let reached = log
            .landmarks
            .get(id)
            .map(|r| r.reached_pose)
            .ok_or_else(|| anyhow::anyhow!("the capture of `{id}` was not recorded"))?;
        let text = std::fs::read_to_string(&building_yaml)
            .map_err(|e| anyhow::anyhow!("cannot read `{}`: {e}", building_yaml.display()))?;
        let new = NewLandmark {
            pose: reached,
            ..new.clone()
        };
        let edited = edit::add_landmark(&text, &new).map_err(|e| {
            anyhow::anyhow!(
                "`{id}`'s image is written but building.yaml could not take its line ({e}); add it by hand: {{ id: {id}, floor: {floor}, pose: [{:.3}, {:.3}, {:.3}], image: {} }}",
                reached[0],
                reached[1],
                reached[2],
                new.image
            )
        })?;
        let tmp = building_yaml.with_extension("yaml.part");
        std::fs::write(&tmp, edited)
            .and_then(|()| std::fs::rename(&tmp, &building_yaml))
            .map_err(|e| anyhow::anyhow!("cannot write `{}`: {e}", building_yaml.display()))?;
        term::out(&format!(
            "added landmark {id} to {} (floor {floor}, pose [{:.3}, {:.3}, {:.3}]); give it edges to its neighbours",
            shown(&building_yaml),
            reached[0],
            reached[1],
            reached[2]
        ));
    }

    term::out(&format!(
        "captured {}, skipped {} (image there), failed {}; poses reached in {}",
        sum.captured.len(),
        sum.skipped.len(),
        sum.failed.len(),
        shown(&log_path)
    ));
    for (id, why) in &sum.failed {
        term::err(&format!("failed: {id}: {why}"));
    }
    match &sum.stopped {
        Some(Stop::Cancelled) => {
            let code = super::signals::exit_code(SIGNAL.load(Ordering::Relaxed));
            term::err(
                "interrupted: the robot's goal was cancelled; the images taken are kept — run the same command again to go on",
            );
            return Ok(ExitCode::from(code));
        }
        Some(Stop::Unreachable(e)) => {
            return Err(anyhow::Error::new(ExitError {
                code: exit::INFRASTRUCTURE,
                message: format!("the robot failed: {e}"),
            }));
        }
        Some(Stop::Write(e)) => anyhow::bail!("{e}"),
        None => {}
    }
    if !sum.failed.is_empty() {
        term::err(
            "then: clear the way or move those landmarks, and run the same command again (it takes only the missing images)",
        );
        return Ok(ExitCode::from(exit::FAILED));
    }
    if !sum.captured.is_empty() {
        term::out(&format!(
            "next: `bumble lint {}` (W006 says when two images of a floor look alike)",
            f.bundle.display()
        ));
    }
    Ok(ExitCode::SUCCESS)
}

/// A path as the user would type it: relative to the current folder when it is inside it.
fn shown(p: &std::path::Path) -> String {
    std::env::current_dir()
        .ok()
        .and_then(|cwd| p.strip_prefix(cwd).ok().map(|r| r.display().to_string()))
        .unwrap_or_else(|| p.display().to_string())
}

/// One line per landmark, warnings on stderr.
fn print_event(e: Event<'_>) {
    match e {
        Event::Skipped {
            index,
            total,
            target,
        } => term::out(&format!(
            "[{index}/{total}] {}: skipped, {} is there (--overwrite takes it again)",
            target.id, target.image_rel
        )),
        Event::Driving {
            index,
            total,
            target,
        } => {
            if let Some(p) = target.pose {
                term::out(&format!(
                    "[{index}/{total}] {}: driving to ({:.2}, {:.2}) facing {:.0}° …",
                    target.id,
                    p.x_m,
                    p.y_m,
                    p.yaw_rad.to_degrees()
                ));
            }
        }
        Event::Captured {
            index,
            total,
            target,
            record,
        } => {
            let [x, y, yaw] = record.reached_pose;
            term::out(&format!(
                "[{index}/{total}] {}: wrote {} at ({x:.2}, {y:.2}) facing {:.0}°{}, sharpness {:.0}, still after {:.1} s",
                target.id,
                target.image_rel,
                yaw.to_degrees(),
                if target.pose.is_some() {
                    format!(", {:.2} m / {:.1}° off", record.off_m, record.off_deg)
                } else {
                    String::new()
                },
                record.sharpness,
                record.settle_secs
            ));
            if record.is_far() {
                term::err(&format!(
                    "warning: {}: the robot stopped {:.2} m / {:.1}° from the landmark's pose (more than {FAR_M} m / {FAR_DEG}°): the image shows what it saw there — move the landmark to where the robot can stand, or clear what kept it away and take it again (--landmark {} --overwrite)",
                    target.id, record.off_m, record.off_deg, target.id
                ));
            }
        }
        Event::Failed {
            index,
            total,
            target,
            reason,
        } => term::out(&format!(
            "[{index}/{total}] {}: not taken: {reason}",
            target.id
        )),
    }
}

/// A warning when the robot is not near the landmark `--start` names (not localised, or
/// `--start` names another place): the first drive would then start from somewhere else.
fn warn_if_not_at_start(
    backend: &mut dyn RobotBackend,
    start: &bumble_bundle::model::Landmark,
    id: &str,
) {
    if let Ok(o) = backend.observe() {
        let p = o.frame.base_pose;
        let d = (p.x_m - start.pose.value[0]).hypot(p.y_m - start.pose.value[1]);
        if d > 1.0 {
            term::err(&format!(
                "warning: the robot is {d:.1} m from --start {id} (at ({:.2}, {:.2})): is it localised on this floor's map (RViz: 2D Pose Estimate)?",
                p.x_m, p.y_m
            ));
        }
    }
}

/// The robot, connected.
fn connect(
    backend: Backend,
    bundle: &bumble_bundle::Bundle,
    building: &str,
    start: &str,
    floor: i32,
    world: Arc<bumble_world::BuildingWorld>,
    cancel: impl Fn() -> bool + Send + Sync + 'static,
) -> anyhow::Result<Box<dyn RobotBackend>> {
    match backend {
        Backend::Sim => {
            // the building as `sim render-landmarks` draws it: the default scene, the
            // manifest's seed, no random obstacles or closed doors
            let scene = bumble_sim::views::default_scene(bundle, building)
                .map_err(|e| anyhow::anyhow!("simulator: {e}"))?;
            let opts = bumble_sim::SimOptions {
                start_landmark: Some(start.to_string()),
                random_obstacles: false,
                ..bumble_sim::SimOptions::default()
            };
            let set =
                bumble_sim::build_in(bundle, world, &scene, bundle.manifest.defaults.seed, opts)
                    .map_err(|e| anyhow::anyhow!("simulator: {e}"))?;
            drop(cancel);
            Ok(Box::new(set.backend))
        }
        Backend::Ros2 => ros2(bundle, floor, world, cancel),
    }
}

#[cfg(feature = "ros2")]
fn ros2(
    bundle: &bumble_bundle::Bundle,
    floor: i32,
    world: Arc<bumble_world::BuildingWorld>,
    cancel: impl Fn() -> bool + Send + Sync + 'static,
) -> anyhow::Result<Box<dyn RobotBackend>> {
    let backend = bumble_ros::RosBackend::connect(
        world,
        bumble_ros::RosOptions {
            settings: bundle.manifest.ros2.clone(),
            start_floor: floor,
            cancel: Some(Arc::new(cancel)),
        },
    )
    .map_err(|e| crate::cli::infrastructure(format!("cannot reach the robot over ROS 2: {e}")))?;
    Ok(Box::new(backend))
}

#[cfg(not(feature = "ros2"))]
fn ros2(
    _: &bumble_bundle::Bundle,
    _: i32,
    _: Arc<bumble_world::BuildingWorld>,
    _: impl Fn() -> bool + Send + Sync + 'static,
) -> anyhow::Result<Box<dyn RobotBackend>> {
    Err(super::missing_feature("ros2", "--robot ros2"))
}

/// SIGINT / SIGTERM set `cancelled` (a second one exits at once).
fn stop_on_signals(cancelled: Arc<std::sync::atomic::AtomicBool>) {
    std::thread::spawn(move || {
        let Ok(rt) = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
        else {
            return;
        };
        rt.block_on(async move {
            let mut signals = super::signals::Signals::listen();
            while let Some(which) = signals.next().await {
                if cancelled.swap(true, Ordering::Relaxed) {
                    super::signals::exit_now(which);
                }
                SIGNAL.store(which, Ordering::Relaxed);
                term::err("stopping: cancelling the robot's goal (a second Ctrl-C exits at once)");
            }
        });
    });
}
