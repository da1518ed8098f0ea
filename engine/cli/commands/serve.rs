//! `bumble sim serve --ros2`: the simulator as a ROS 2 robot (see `bumble_ros_sim::serve`), with
//! an optional Grounded-SAM endpoint answering from ground truth.

use anyhow::Context as _;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// What `sim serve` was asked.
#[derive(Debug, Clone)]
pub struct ServeArgs {
    /// Bundle folder.
    pub bundle: std::path::PathBuf,
    /// Building (inferred from the task).
    pub building: Option<String>,
    /// Task id (its scene and verdict).
    pub task_id: Option<String>,
    /// Scene when no task is given.
    pub scene: Option<String>,
    /// Seed.
    pub seed: Option<u64>,
    /// Start landmark.
    pub start: Option<String>,
    /// Serve over ROS 2 (the only transport).
    pub ros2: bool,
    /// Grounded-SAM endpoint address.
    pub gsam: Option<String>,
    /// Publication rate.
    pub rate_hz: f64,
    /// Stop after this many seconds (tests, demos).
    pub max_secs: Option<f64>,
    /// No random obstacles or closed doors.
    pub no_obstacles: bool,
}

/// Runs the server until Ctrl-C (or `--max-secs`).
pub fn serve(a: ServeArgs) -> anyhow::Result<ExitCode> {
    if !a.ros2 {
        anyhow::bail!("`bumble sim serve` needs --ros2 (ROS 2 is the only transport)");
    }
    let bundle = super::load_bundle(&a.bundle)?;
    let seed = a.seed.unwrap_or(bundle.manifest.defaults.seed);
    let opts = bumble_sim::SimOptions {
        start_landmark: a.start.clone(),
        random_obstacles: !a.no_obstacles,
        ..bumble_sim::SimOptions::default()
    };
    let (set, building) = match &a.task_id {
        Some(id) => {
            let (b, _) = bundle.task(id).ok_or_else(|| {
                anyhow::anyhow!("no task `{id}` in the bundle; list them with `bumble tasks`")
            })?;
            let name = b.config.name.value.clone();
            if let Some(want) = &a.building
                && want != &name
            {
                anyhow::bail!("task `{id}` belongs to building `{name}`, not `{want}`");
            }
            (bumble_sim::SimSet::for_task(&bundle, id, seed, opts), name)
        }
        None => {
            let b = a
                .building
                .clone()
                .ok_or_else(|| anyhow::anyhow!("give --task-id ID or --building B"))?;
            let scene = a.scene.clone().unwrap_or_else(|| "default".into());
            (bumble_sim::build(&bundle, &b, &scene, seed, opts), b)
        }
    };
    let set = set.map_err(|e| anyhow::anyhow!("simulator: {e}"))?;
    let world = super::route::world_of(&bundle, &building)?;
    let published = Arc::new(Mutex::new(bumble_ros_sim::serve::Published::default()));
    if let Some(addr) = &a.gsam {
        let sock: std::net::SocketAddr = addr
            .parse()
            .with_context(|| format!("--gsam `{addr}` is not HOST:PORT (e.g. 127.0.0.1:8765)"))?;
        // segments and the OCR engine's readings (`/read`), whatever the bundle's own stage
        let seg: bumble_ros_sim::gsam_server::Segmenter =
            Arc::new(Mutex::new(set.perception.clone().with_ocr(true)));
        let bound = bumble_ros_sim::gsam_server::start(sock, published.clone(), seg)
            .map_err(|e| anyhow::anyhow!(e))?;
        crate::term::out(&format!(
            "grounded-sam endpoint: http://{bound} (ground-truth segments of the last published frame; OCR at /read)"
        ));
    }
    let settings = bundle.manifest.ros2.clone();
    let serve_opts = bumble_ros_sim::serve::ServeOptions {
        settings: settings.clone(),
        rate_hz: a.rate_hz,
        camera_frame: settings
            .frames
            .camera
            .clone()
            .unwrap_or_else(|| "camera_color_optical_frame".into()),
    };
    let mut robot = bumble_ros_sim::serve::SimAdapter {
        backend: set.backend,
        judge: set.judge,
        handle: set.handle,
        world,
    };
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        let max = a.max_secs;
        std::thread::spawn(move || {
            let rt = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build();
            if let Ok(rt) = rt {
                rt.block_on(async {
                    match max {
                        Some(s) => {
                            tokio::select! {
                                _ = tokio::signal::ctrl_c() => {}
                                _ = tokio::time::sleep(std::time::Duration::from_secs_f64(s.max(0.0))) => {}
                            }
                        }
                        None => {
                            let _ = tokio::signal::ctrl_c().await;
                        }
                    }
                });
            }
            stop.store(true, Ordering::Relaxed);
        });
    }
    let domain = bumble_ros::link::domain_id(&settings).map_err(|e| anyhow::anyhow!("{e}"))?;
    let distro = match settings.distro {
        bumble_bundle::ros2::Distro::Jazzy => "jazzy",
        bumble_bundle::ros2::Distro::Humble => "humble",
    };
    crate::term::out(&format!(
        "serving {building} (task {}, seed {seed}) as a ROS 2 {distro} robot (ros2.distro) on ROS_DOMAIN_ID={domain}; Ctrl-C stops",
        a.task_id.as_deref().unwrap_or("none")
    ));
    let n = bumble_ros_sim::serve::serve(&mut robot, &serve_opts, published, stop)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    crate::term::out(&format!("served {n} goal(s)"));
    Ok(ExitCode::SUCCESS)
}
