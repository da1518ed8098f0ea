//! The sensor side of the backend: one thread drains the camera, depth, camera_info, TF and
//! AMCL subscriptions into a shared [`Sensors`] state; [`Sensors::frame`] pairs colour and
//! depth by stamp and builds a [`bumble_core::Frame`] with the camera model and base pose of
//! that moment.

use crate::convert::{self, TfBuffer};
use crate::link::{self, Link, LinkError};
use crate::msg::{self, CameraInfo, Image, PoseWithCovarianceStamped, TfMessage, Time};
use bumble_bundle::ros2::Ros2Settings;
use bumble_core::Frame;
use bumble_geom::Pose2;
use ros2_client::Subscription;
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// How many colour and depth images are kept for pairing.
const KEEP: usize = 8;

/// What the subscriptions delivered so far.
#[derive(Debug, Default)]
pub struct Sensors {
    /// Recent colour images, oldest first.
    pub color: VecDeque<Image>,
    /// Recent depth images, oldest first.
    pub depth: VecDeque<Image>,
    /// The latest camera_info.
    pub info: Option<CameraInfo>,
    /// Transforms.
    pub tf: TfBuffer,
    /// The latest AMCL pose.
    pub amcl: Option<PoseWithCovarianceStamped>,
    /// Messages received per stream (colour, depth, info, tf, tf_static, amcl).
    pub counts: [u64; 6],
}

/// What went wrong building a frame.
#[derive(Debug, Clone, PartialEq)]
pub enum FrameError {
    /// Nothing received yet on a topic.
    Missing(String),
    /// A message could not be used (encoding, sizes, TF).
    Bad(String),
    /// The newest frame is too old.
    Stale(String),
}

impl Sensors {
    fn push(q: &mut VecDeque<Image>, img: Image) {
        q.push_back(img);
        while q.len() > KEEP {
            q.pop_front();
        }
    }

    /// The newest colour/depth pair within `slop_secs` whose colour stamp is not before
    /// `not_before`.
    fn pair(&self, slop_secs: f64, not_before: Option<Time>) -> Option<(&Image, &Image)> {
        for c in self.color.iter().rev() {
            if not_before.is_some_and(|t| c.header.stamp < t) {
                return None;
            }
            let cs = c.header.stamp.as_secs_f64();
            if let Some(d) = self
                .depth
                .iter()
                .rev()
                .find(|d| (d.header.stamp.as_secs_f64() - cs).abs() <= slop_secs)
            {
                return Some((c, d));
            }
        }
        None
    }

    /// Builds a frame from the newest pair (see [`Sensors::pair`]).
    pub fn frame(
        &self,
        s: &Ros2Settings,
        seq: u64,
        not_before: Option<Time>,
        now: Time,
    ) -> Result<(Frame, Time), FrameError> {
        let t = &s.topics;
        let Some(newest) = self.color.back() else {
            return Err(FrameError::Missing(t.color.clone()));
        };
        if self.depth.is_empty() {
            return Err(FrameError::Missing(t.depth.clone()));
        }
        let Some(info) = &self.info else {
            return Err(FrameError::Missing(t.camera_info.clone()));
        };
        let age = now.as_secs_f64() - newest.header.stamp.as_secs_f64();
        if age > s.timeouts.frame_max_age_secs {
            return Err(FrameError::Stale(format!(
                "the newest image on {} is {age:.2} s old (ros2.timeouts.frame_max_age_secs is {} s): the camera stopped publishing or the clocks differ",
                t.color, s.timeouts.frame_max_age_secs
            )));
        }
        let Some((c, d)) = self.pair(s.timeouts.stamp_slop_secs, not_before) else {
            if not_before.is_some_and(|nb| newest.header.stamp < nb) {
                return Err(FrameError::Missing(format!(
                    "{} (no image since the last motion ended)",
                    t.color
                )));
            }
            let dn = self
                .depth
                .back()
                .map(|d| d.header.stamp.as_secs_f64())
                .unwrap_or(0.0);
            return Err(FrameError::Bad(format!(
                "no depth image on {} within {} s of a colour image on {} (newest colour {:.3}, newest depth {:.3}): is the depth aligned to colour and published at the same rate?",
                t.depth,
                s.timeouts.stamp_slop_secs,
                t.color,
                newest.header.stamp.as_secs_f64(),
                dn
            )));
        };
        let rgb =
            convert::color_to_rgb(c).map_err(|e| FrameError::Bad(format!("{}: {e}", t.color)))?;
        let depth =
            convert::depth_to_m(d).map_err(|e| FrameError::Bad(format!("{}: {e}", t.depth)))?;
        if (c.width, c.height) != (d.width, d.height) {
            return Err(FrameError::Bad(format!(
                "colour is {}x{} but depth is {}x{}: subscribe to the depth aligned to colour ({})",
                c.width, c.height, d.width, d.height, t.depth
            )));
        }
        let intr = convert::intrinsics(info).map_err(FrameError::Bad)?;
        if (intr.width, intr.height) != (c.width, c.height) {
            return Err(FrameError::Bad(format!(
                "{} says {}x{} but the images are {}x{}",
                t.camera_info, intr.width, intr.height, c.width, c.height
            )));
        }
        let cam_frame = s
            .frames
            .camera
            .clone()
            .filter(|f| !f.is_empty())
            .unwrap_or_else(|| {
                if info.header.frame_id.is_empty() {
                    c.header.frame_id.clone()
                } else {
                    info.header.frame_id.clone()
                }
            });
        let (cam_in_base, _) = self.tf.lookup(&s.frames.base, cam_frame.trim_start_matches('/')).map_err(|e| {
            FrameError::Bad(format!(
                "camera extrinsics: {e}; publish {} → {cam_frame} on {} (usually from robot_state_publisher)",
                s.frames.base, t.tf_static
            ))
        })?;
        let camera = convert::camera(intr, &cam_in_base).map_err(FrameError::Bad)?;
        let base_pose = self.base_pose(s)?;
        Ok((
            Frame {
                seq,
                width: c.width,
                height: c.height,
                rgb: Arc::new(rgb),
                depth_m: Arc::new(depth),
                camera,
                base_pose,
            },
            c.header.stamp,
        ))
    }

    /// The base pose in `map`: TF, else the latest `/amcl_pose`.
    pub fn base_pose(&self, s: &Ros2Settings) -> Result<Pose2, FrameError> {
        match self.tf.base_pose(&s.frames.map, &s.frames.base) {
            Ok((p, _)) => Ok(p),
            Err(e) => match &self.amcl {
                Some(a) if a.header.frame_id.trim_start_matches('/') == s.frames.map => {
                    Ok(a.pose.pose.to_pose2())
                }
                _ => Err(FrameError::Bad(format!(
                    "robot pose: {e}, and nothing on {}: is localisation (AMCL) running and publishing {} → {} on {}?",
                    s.topics.amcl_pose, s.frames.map, s.frames.base, s.topics.tf
                ))),
            },
        }
    }
}

/// The subscriptions, drained by a thread into shared [`Sensors`].
pub struct SensorThread {
    /// The shared state.
    pub state: Arc<Mutex<Sensors>>,
    stop: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl SensorThread {
    /// Subscribes to every sensor topic of `s` and starts draining them.
    pub fn start(link: &mut Link, s: &Ros2Settings) -> Result<SensorThread, LinkError> {
        let t = &s.topics;
        let depth = s.qos.sensor_depth.max(1) as usize;
        let sq = link::sensor(s.qos.sensors, depth);
        let color: Subscription<Image> = subscribe(link, &t.color, "sensor_msgs", "Image", &sq)?;
        let depth_sub: Subscription<Image> =
            subscribe(link, &t.depth, "sensor_msgs", "Image", &sq)?;
        let info: Subscription<CameraInfo> =
            subscribe(link, &t.camera_info, "sensor_msgs", "CameraInfo", &sq)?;
        let tf: Subscription<TfMessage> =
            subscribe(link, &t.tf, "tf2_msgs", "TFMessage", &link::reliable(100))?;
        let tf_static: Subscription<TfMessage> = subscribe(
            link,
            &t.tf_static,
            "tf2_msgs",
            "TFMessage",
            &link::latched(100),
        )?;
        let amcl: Subscription<PoseWithCovarianceStamped> = subscribe(
            link,
            &t.amcl_pose,
            "geometry_msgs",
            "PoseWithCovarianceStamped",
            &link::latched(1),
        )?;
        let state = Arc::new(Mutex::new(Sensors::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let (st, sp) = (state.clone(), stop.clone());
        let handle = std::thread::Builder::new()
            .name("ros2-sensors".into())
            .spawn(move || {
                while !sp.load(Ordering::Relaxed) {
                    let mut any = false;
                    let lock = || st.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
                    while let Ok(Some((m, _))) = color.take() {
                        let mut g = lock();
                        g.counts[0] += 1;
                        Sensors::push(&mut g.color, m);
                        any = true;
                    }
                    while let Ok(Some((m, _))) = depth_sub.take() {
                        let mut g = lock();
                        g.counts[1] += 1;
                        Sensors::push(&mut g.depth, m);
                        any = true;
                    }
                    while let Ok(Some((m, _))) = info.take() {
                        let mut g = lock();
                        g.counts[2] += 1;
                        g.info = Some(m);
                        any = true;
                    }
                    while let Ok(Some((m, _))) = tf.take() {
                        let mut g = lock();
                        g.counts[3] += 1;
                        g.tf.add(&m.transforms, false);
                        any = true;
                    }
                    while let Ok(Some((m, _))) = tf_static.take() {
                        let mut g = lock();
                        g.counts[4] += 1;
                        g.tf.add(&m.transforms, true);
                        any = true;
                    }
                    while let Ok(Some((m, _))) = amcl.take() {
                        let mut g = lock();
                        g.counts[5] += 1;
                        g.amcl = Some(m);
                        any = true;
                    }
                    if !any {
                        std::thread::sleep(Duration::from_micros(500));
                    }
                }
            })
            .map_err(|e| LinkError(format!("cannot start the sensor thread: {e}")))?;
        Ok(SensorThread {
            state,
            stop,
            handle: Some(handle),
        })
    }

    /// Locks the state.
    pub fn lock(&self) -> std::sync::MutexGuard<'_, Sensors> {
        self.state
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

impl Drop for SensorThread {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// A subscription to `topic` of `pkg/msg/name`.
pub fn subscribe<M: 'static>(
    link: &mut Link,
    topic: &str,
    pkg: &str,
    name: &str,
    qos: &ros2_client::QosProfile,
) -> Result<Subscription<M>, LinkError> {
    let n = link::ros_name(topic)?;
    let topic_obj = link
        .node
        .create_topic(&n, msg::msg_type(pkg, name), qos)
        .map_err(|e| LinkError(format!("cannot create topic {topic}: {e:?}")))?;
    link.node
        .create_subscription(&topic_obj, Some(qos.clone()))
        .map_err(|e| LinkError(format!("cannot subscribe to {topic}: {e:?}")))
}

/// A publisher on `topic` of `pkg/msg/name`.
pub fn publisher<M: serde::Serialize>(
    link: &mut Link,
    topic: &str,
    pkg: &str,
    name: &str,
    qos: &ros2_client::QosProfile,
) -> Result<ros2_client::Publisher<M>, LinkError> {
    let n = link::ros_name(topic)?;
    let topic_obj = link
        .node
        .create_topic(&n, msg::msg_type(pkg, name), qos)
        .map_err(|e| LinkError(format!("cannot create topic {topic}: {e:?}")))?;
    link.node
        .create_publisher(&topic_obj, Some(qos.clone()))
        .map_err(|e| LinkError(format!("cannot publish on {topic}: {e:?}")))
}
