//! A 640×480 RGB-D frame from the wire to a ready [`bumble_core::Frame`].
//!
//! - `convert/*` (no DDS): CDR decoding of the colour and depth messages as RustDDS does it on
//!   arrival, and [`Sensors::frame`] — stamp pairing, `bgr8` → RGB, `16UC1` → metres,
//!   camera_info → intrinsics, TF → camera mount and base pose.
//! - `dds/publish_to_frame`: a publisher and bumble's sensor subscriptions in one process over
//!   loopback DDS, from `publish()` of the colour + depth pair to the frame built from it.
//!   Opens DDS sockets, so it runs only in a private network namespace and is skipped
//!   elsewhere:
//!   `unshare -n sh -c 'ip link set lo up && cargo bench -p bumble-ros --bench frame'`
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use bumble_bundle::ros2::Ros2Settings;
use bumble_geom::Pose2;
use bumble_geom::camera::{HeadMount, Intrinsics};
use bumble_ros::convert::{self, TfBuffer};
use bumble_ros::link::{self, Link};
use bumble_ros::msg::*;
use bumble_ros::sensors::{self, Sensors};
use criterion::{Criterion, criterion_group, criterion_main};
use std::time::{Duration, Instant};

const W: u32 = 640;
const H: u32 = 480;
const CAM: &str = "camera_color_optical_frame";

fn color(stamp: Time) -> Image {
    let data: Vec<u8> = (0..W * H)
        .flat_map(|i| [(i % 251) as u8, (i % 241) as u8, (i % 239) as u8])
        .collect();
    Image {
        header: Header {
            stamp,
            frame_id: CAM.into(),
        },
        height: H,
        width: W,
        encoding: "bgr8".into(),
        is_bigendian: 0,
        step: W * 3,
        data,
    }
}

fn depth(stamp: Time) -> Image {
    let data: Vec<u8> = (0..W * H)
        .flat_map(|i| {
            (if i % 97 == 0 {
                0u16
            } else {
                500 + (i % 4000) as u16
            })
            .to_le_bytes()
        })
        .collect();
    Image {
        header: Header {
            stamp,
            frame_id: CAM.into(),
        },
        height: H,
        width: W,
        encoding: "16UC1".into(),
        is_bigendian: 0,
        step: W * 2,
        data,
    }
}

fn intrinsics() -> Intrinsics {
    Intrinsics::from_hfov(W, H, 70f64.to_radians())
}

fn transforms(stamp: Time) -> (Vec<TransformStamped>, Vec<TransformStamped>) {
    let t = |parent: &str, child: &str, tr: Transform| TransformStamped {
        header: Header {
            stamp,
            frame_id: parent.into(),
        },
        child_frame_id: child.into(),
        transform: tr,
    };
    let mount = HeadMount {
        height_m: 1.2,
        pan_rad: 0.0,
        tilt_rad: 0.35,
    };
    (
        vec![
            t("map", "odom", Transform::default()),
            t(
                "odom",
                "base_link",
                convert::transform(&Pose2::new(3.0, 4.0, 0.5).to_isometry3()),
            ),
        ],
        vec![t(
            "base_link",
            CAM,
            convert::transform(&mount.camera_in_base()),
        )],
    )
}

fn cdr<T: serde::Serialize>(m: &T) -> Vec<u8> {
    cdr_encoding::to_vec::<T, byteorder::LittleEndian>(m).expect("cdr")
}

fn decode<T: serde::de::DeserializeOwned>(b: &[u8]) -> T {
    cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(b)
        .expect("decode")
        .0
}

fn convert_benches(c: &mut Criterion) {
    let s = Ros2Settings::default();
    let now = Time::now();
    let (dynamic, fixed) = transforms(now);
    let mut tf = TfBuffer::default();
    tf.add(&dynamic, false);
    tf.add(&fixed, true);
    let mut st = Sensors {
        tf,
        info: Some(convert::camera_info(&intrinsics(), now, CAM)),
        ..Default::default()
    };
    st.color.push_back(color(now));
    st.depth.push_back(depth(now));
    let (cb, db) = (cdr(&color(now)), cdr(&depth(now)));

    let mut g = c.benchmark_group("convert");
    g.bench_function("cdr_decode_color_and_depth", |b| {
        b.iter(|| {
            let c: Image = decode(&cb);
            let d: Image = decode(&db);
            (c.data.len(), d.data.len())
        })
    });
    g.bench_function("sensors_to_frame", |b| {
        b.iter(|| st.frame(&s, 1, None, now).expect("frame"))
    });
    g.bench_function("wire_to_frame", |b| {
        b.iter(|| {
            let mut st2 = Sensors {
                tf: st.tf.clone(),
                info: st.info.clone(),
                ..Default::default()
            };
            st2.color.push_back(decode(&cb));
            st2.depth.push_back(decode(&db));
            st2.frame(&s, 1, None, now).expect("frame")
        })
    });
    g.finish();
}

fn dds_bench(c: &mut Criterion) {
    if let Err(why) = bumble_ros::net::private_namespace() {
        eprintln!("dds/publish_to_frame {why}");
        return;
    }
    let s = Ros2Settings {
        domain_id: Some(40),
        ..Default::default()
    };
    let mut robot = Link::new(&s, "bench_camera", "/").expect("link");
    let t = &s.topics;
    let q = link::reliable(2);
    let pc = sensors::publisher::<Image>(&mut robot, &t.color, "sensor_msgs", "Image", &q).unwrap();
    let pd = sensors::publisher::<Image>(&mut robot, &t.depth, "sensor_msgs", "Image", &q).unwrap();
    let pi = sensors::publisher::<CameraInfo>(
        &mut robot,
        &t.camera_info,
        "sensor_msgs",
        "CameraInfo",
        &q,
    )
    .unwrap();
    let ptf = sensors::publisher::<TfMessage>(
        &mut robot,
        &t.tf,
        "tf2_msgs",
        "TFMessage",
        &link::reliable(10),
    )
    .unwrap();
    let pts = sensors::publisher::<TfMessage>(
        &mut robot,
        &t.tf_static,
        "tf2_msgs",
        "TFMessage",
        &link::latched(1),
    )
    .unwrap();
    let mut me = Link::new(&s, "bench_bumble", "/").expect("link");
    let sensors = sensors::SensorThread::start(&mut me, &s).expect("sensors");
    // discovery, then camera_info and TF once
    let ok = me.wait_until(Duration::from_secs(10), || {
        me.remote_writers(&link::dds_topic(&t.color)) > 0
            && robot.remote_readers(&link::dds_topic(&t.depth)) > 0
    });
    assert!(ok, "no discovery within 10 s");
    std::thread::sleep(Duration::from_millis(500));
    let (mut c0, mut d0) = (color(Time::now()), depth(Time::now()));
    let mut publish_pair = |stamp: Time| {
        c0.header.stamp = stamp;
        d0.header.stamp = stamp;
        pc.publish(c0.clone()).expect("publish");
        pd.publish(d0.clone()).expect("publish");
    };
    let stamp = Time::now();
    let (dynamic, fixed) = transforms(stamp);
    let _ = pts.publish(TfMessage { transforms: fixed });
    let _ = ptf.publish(TfMessage {
        transforms: dynamic,
    });
    let _ = pi.publish(convert::camera_info(&intrinsics(), stamp, CAM));
    let wait_frame = |stamp: Time| -> bool {
        let end = Instant::now() + Duration::from_secs(2);
        while Instant::now() < end {
            if let Ok((_, got)) = sensors.lock().frame(&s, 1, Some(stamp), stamp)
                && got == stamp
            {
                return true;
            }
            std::thread::sleep(Duration::from_micros(100));
        }
        false
    };
    let mut lost = 0u64;
    let mut g = c.benchmark_group("dds");
    g.sample_size(30);
    g.bench_function("publish_to_frame", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let stamp = Time::now();
                let t0 = Instant::now();
                publish_pair(stamp);
                if !wait_frame(stamp) {
                    lost += 1;
                }
                total += t0.elapsed();
                std::thread::sleep(Duration::from_millis(20));
            }
            total
        })
    });
    g.finish();
    eprintln!("dds/publish_to_frame: {lost} frames not seen within 2 s");
}

criterion_group!(benches, convert_benches, dds_bench);
criterion_main!(benches);
