//! The sensor side of the backend: one thread drains the camera, depth, camera_info, TF and
//! AMCL subscriptions into a shared [`Sensors`] state; [`Sensors::frame`] pairs colour and
//! depth by stamp and builds a [`bumble_core::Frame`] with the camera model and base pose of
//! that moment.

use crate::convert::{self, TfAtError, TfBuffer};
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
    /// A transform bumble needs is older than the image by more than `ros2.tf_timeout_secs`.
    Tf(String),
    /// The camera's transform at the newest image's stamp has not arrived yet (it may within
    /// `ros2.tf_timeout_secs`).
    TfPending(String),
}

impl std::fmt::Display for FrameError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FrameError::Missing(topic) => write!(f, "nothing received on {topic}"),
            FrameError::Bad(m)
            | FrameError::Stale(m)
            | FrameError::Tf(m)
            | FrameError::TfPending(m) => f.write_str(m),
        }
    }
}

impl Sensors {
    fn push(q: &mut VecDeque<Image>, img: Image) {
        q.push_back(img);
        while q.len() > KEEP {
            q.pop_front();
        }
    }

    /// The colour/depth pairs within `slop_secs` whose colour stamp is not before
    /// `not_before`, newest first.
    fn pairs(&self, slop_secs: f64, not_before: Option<Time>) -> Vec<(&Image, &Image)> {
        self.color
            .iter()
            .rev()
            .take_while(|c| not_before.is_none_or(|t| c.header.stamp >= t))
            .filter_map(|c| {
                let cs = c.header.stamp.as_secs_f64();
                self.depth
                    .iter()
                    .rev()
                    .find(|d| (d.header.stamp.as_secs_f64() - cs).abs() <= slop_secs)
                    .map(|d| (c, d))
            })
            .collect()
    }

    /// The camera's optical frame name: `ros2.frames.camera`, else camera_info's, else the
    /// image's `frame_id`.
    fn camera_frame(s: &Ros2Settings, info: &CameraInfo, c: &Image) -> String {
        s.frames
            .camera
            .clone()
            .filter(|f| !f.is_empty())
            .unwrap_or_else(|| {
                if info.header.frame_id.is_empty() {
                    c.header.frame_id.clone()
                } else {
                    info.header.frame_id.clone()
                }
            })
            .trim_start_matches('/')
            .to_string()
    }

    /// Builds a frame from the newest colour/depth pair whose camera pose TF knows at the
    /// image's stamp (the camera may be on a moving head or an arm); see [`FrameError`] for
    /// the transforms that are not there yet or too old.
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
        let pairs = self.pairs(s.timeouts.stamp_slop_secs, not_before);
        if pairs.is_empty() {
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
        }
        // the newest pair whose camera pose is known at its stamp; a newer image whose
        // transform has not arrived yet waits (Pending), an older transform is an error
        let mut pending = None;
        for (c, d) in pairs {
            let cam_frame = Self::camera_frame(s, info, c);
            let stamp = c.header.stamp;
            let cam_in_base = match self.tf.lookup_at(&s.frames.base, &cam_frame, stamp) {
                Ok(iso) => iso,
                Err(TfAtError::Pending { frame, newest }) => {
                    let lag = stamp.as_secs_f64() - newest.as_secs_f64();
                    let msg = format!(
                        "camera pose at the image's stamp: the newest transform of `{frame}` (on the way {} → {cam_frame}) is {lag:.3} s older than the image on {}",
                        s.frames.base, t.color
                    );
                    if lag > s.tf_timeout_secs {
                        return Err(FrameError::Tf(format!(
                            "{msg}, more than ros2.tf_timeout_secs ({} s): is the robot's TF (robot_state_publisher, the head or arm joint states) still published on {}?",
                            s.tf_timeout_secs, t.tf
                        )));
                    }
                    pending.get_or_insert(msg);
                    continue;
                }
                Err(TfAtError::Unavailable(e)) => {
                    return Err(FrameError::Bad(format!(
                        "camera extrinsics: {e}; publish {} → {cam_frame} on {} or {} (usually robot_state_publisher does)",
                        s.frames.base, t.tf_static, t.tf
                    )));
                }
            };
            let rgb = convert::color_to_rgb(c)
                .map_err(|e| FrameError::Bad(format!("{}: {e}", t.color)))?;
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
            let camera = convert::camera(intr, &cam_in_base).map_err(FrameError::Bad)?;
            let base_pose = self.base_pose_for(s, stamp)?;
            return Ok((
                Frame {
                    seq,
                    width: c.width,
                    height: c.height,
                    rgb: Arc::new(rgb),
                    depth_m: Arc::new(depth),
                    camera,
                    base_pose,
                },
                stamp,
            ));
        }
        Err(FrameError::TfPending(pending.unwrap_or_default()))
    }

    /// The base pose for an image stamped `stamp`: [`Sensors::base_pose`], with its TF not
    /// older than the image by more than `ros2.tf_timeout_secs` (a localisation that stopped
    /// is an error, not the last pose it gave).
    fn base_pose_for(&self, s: &Ros2Settings, stamp: Time) -> Result<Pose2, FrameError> {
        if let Ok((_, Some(oldest))) = self.tf.base_pose(&s.frames.map, &s.frames.base) {
            let lag = stamp.as_secs_f64() - oldest.as_secs_f64();
            if lag > s.tf_timeout_secs {
                return Err(FrameError::Tf(format!(
                    "robot pose: the transform {} → {} is {lag:.3} s older than the image on {}, more than ros2.tf_timeout_secs ({} s): are localisation (AMCL) and odometry still publishing on {}?",
                    s.frames.map, s.frames.base, s.topics.color, s.tf_timeout_secs, s.topics.tf
                )));
            }
        }
        self.base_pose(s)
    }

    /// The base pose in `map` from transforms all stamped at or after `since` (what the robot
    /// did before `since` is in it); None while TF is older.
    pub fn base_pose_since(&self, s: &Ros2Settings, since: Time) -> Option<Pose2> {
        match self.tf.base_pose(&s.frames.map, &s.frames.base) {
            Ok((p, Some(oldest))) if oldest.as_nanos() >= since.as_nanos() => Some(p),
            _ => None,
        }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::{Header, Point, Quaternion, Transform, TransformStamped};

    fn tf(parent: &str, child: &str, stamp: f64, x: f64, yaw: f64) -> TransformStamped {
        TransformStamped {
            header: Header {
                stamp: Time::from_secs_f64(stamp),
                frame_id: parent.into(),
            },
            child_frame_id: child.into(),
            transform: Transform {
                translation: Point { x, y: 0.0, z: 1.0 },
                rotation: Quaternion::from_yaw(yaw),
            },
        }
    }

    /// Images at 100.0, 100.1, 100.2; the robot's pose on /tf up to 100.2; the camera on a
    /// head whose joint (`base_link → cam`, on /tf) is known up to `head_until`.
    fn sensors(head_until: f64) -> Sensors {
        let mut st = Sensors::default();
        let i = bumble_geom::Intrinsics::from_hfov(8, 6, 1.0);
        for k in 0..3 {
            let t = Time::from_secs_f64(100.0 + 0.1 * f64::from(k));
            st.color
                .push_back(convert::rgb_image(&[k as u8; 8 * 6 * 3], 8, 6, t, "cam"));
            st.depth
                .push_back(convert::depth_image(&[1.0; 8 * 6], 8, 6, t, "cam"));
        }
        st.info = Some(convert::camera_info(&i, Time::from_secs_f64(100.0), "cam"));
        let mut moves = vec![tf("map", "odom", 100.2, 0.0, 0.0)];
        moves.push(tf("odom", "base_link", 100.2, 2.0, 0.0));
        st.tf.add(&moves, false);
        let mut t = 99.0;
        while t <= head_until + 1e-9 {
            // the head pans 1 rad/s and slides 1 m/s forward
            st.tf
                .add(&[tf("base_link", "cam", t, t - 99.0, t - 99.0)], false);
            t += 0.05;
        }
        st
    }

    fn settings() -> Ros2Settings {
        let mut s = Ros2Settings::default();
        s.frames.camera = Some("cam".into());
        s.timeouts.frame_max_age_secs = 10.0;
        s
    }

    #[test]
    fn a_frame_takes_the_camera_pose_at_its_stamp() {
        let st = sensors(100.3);
        let now = Time::from_secs_f64(100.25);
        let (f, stamp) = st.frame(&settings(), 1, None, now).expect("frame");
        assert_eq!(stamp, Time::from_secs_f64(100.2));
        assert_eq!(f.rgb[0], 2, "the newest image");
        let m = f.mount_at_stamp();
        assert!((m.1 - 1.2).abs() < 1e-6, "head pan at 100.2: {m:?}");
        assert!((m.0 - 1.2).abs() < 1e-6, "head x at 100.2: {m:?}");
    }

    #[test]
    fn an_image_newer_than_the_camera_tf_waits_or_takes_an_older_image() {
        // the head is known up to 100.15: the 100.2 image waits, the 100.1 image is taken
        let st = sensors(100.15);
        let now = Time::from_secs_f64(100.25);
        let (f, stamp) = st.frame(&settings(), 1, None, now).expect("frame");
        assert_eq!(stamp, Time::from_secs_f64(100.1));
        assert!((f.mount_at_stamp().1 - 1.1).abs() < 1e-6);
        // ... unless the motion ended after it: then the newest must wait for its transform
        let nb = Some(Time::from_secs_f64(100.15));
        match st.frame(&settings(), 1, nb, now) {
            Err(FrameError::TfPending(m)) => assert!(m.contains("`cam`"), "{m}"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_camera_tf_older_than_the_timeout_is_an_error() {
        let st = sensors(99.5);
        let mut s = settings();
        s.tf_timeout_secs = 0.3;
        match st.frame(&s, 1, None, Time::from_secs_f64(100.25)) {
            Err(FrameError::Tf(m)) => {
                assert!(m.contains("ros2.tf_timeout_secs (0.3 s)"), "{m}");
                assert!(m.contains("`cam`"), "{m}");
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_robot_pose_older_than_the_timeout_is_an_error() {
        let mut st = sensors(100.3);
        // an old sample arriving late changes nothing: the newest one is what counts
        st.tf.add(&[tf("odom", "base_link", 99.0, 2.0, 0.0)], false);
        assert!(
            st.frame(&settings(), 1, None, Time::from_secs_f64(100.25))
                .is_ok()
        );
        // a localisation that stopped at 99.0 (map → odom) is stale
        let mut old = Sensors {
            color: st.color.clone(),
            depth: st.depth.clone(),
            info: st.info.clone(),
            ..Default::default()
        };
        old.tf.add(
            &[
                tf("map", "odom", 99.0, 0.0, 0.0),
                tf("odom", "base_link", 100.2, 2.0, 0.0),
            ],
            false,
        );
        let mut t = 99.0;
        while t <= 100.3 {
            old.tf.add(&[tf("base_link", "cam", t, 0.0, 0.0)], false);
            t += 0.05;
        }
        match old.frame(&settings(), 1, None, Time::from_secs_f64(100.25)) {
            Err(FrameError::Tf(m)) => assert!(m.contains("map → base_link"), "{m}"),
            other => panic!("{other:?}"),
        }
        assert!(
            st.frame(&settings(), 1, None, Time::from_secs_f64(100.25))
                .is_ok()
        );
    }

    trait MountAt {
        /// (x, yaw) of the camera in the base frame.
        fn mount_at_stamp(&self) -> (f64, f64);
    }

    impl MountAt for Frame {
        fn mount_at_stamp(&self) -> (f64, f64) {
            let iso = self.camera.mount.camera_in_base();
            (iso.translation.x, iso.rotation.euler_angles().2)
        }
    }
}
