//! Round trip: a tiny simulation recorded, read back, decoded and converted back to the
//! simulator's observations; the log-time contract; the ground truth.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::OnceLock;

use super::*;
use crate::bag::BagReader;
use crate::msgs::convert::{camera_from_msg, image_from_msg, pointmap_from_msg};
use crate::observation::Frame;
use crate::sim::PointmapSize;

fn body() -> &'static BodyModel {
    static BODY: OnceLock<BodyModel> = OnceLock::new();
    BODY.get_or_init(|| BodyModel::open_body().expect("the open body loads"))
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hsfm-simbag-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// rig2, 0.5 s at 10 fps (5 frames), pointmaps every 0.2 s (frames 0, 2, 4) at 64×36.
pub(crate) fn tiny_rig2() -> SimConfig {
    let mut c = SimConfig::preset("rig2").unwrap();
    c.seconds = 0.5;
    c.fps = 10.0;
    c.pointmap_every_s = 0.2;
    c.pointmap_size = PointmapSize::Fixed {
        width: 64,
        height: 36,
    };
    c
}

/// The kind of a topic, in log-time order within a frame.
fn kind(topic: &str) -> usize {
    if topic.ends_with("/image") {
        0
    } else if topic.ends_with("/pointmaps") {
        1
    } else if topic.ends_with("/keypoints") {
        2
    } else if topic == TOPIC_GROUND_TRUTH_RIG {
        3
    } else if topic == TOPIC_GROUND_TRUTH_BODIES {
        4
    } else {
        panic!("unexpected topic {topic}")
    }
}

#[test]
fn a_recorded_simulation_reads_back_as_the_simulators_frames() {
    let path = temp("roundtrip.mcap");
    let config = tiny_rig2();
    let seed = 5;
    let mut calls = Vec::new();
    let summary = record_simulation(config.clone(), body(), seed, &path, |d, n| {
        calls.push((d, n))
    })
    .unwrap();
    assert_eq!(calls, (1..=5).map(|d| (d, 5)).collect::<Vec<_>>());
    assert_eq!(
        (summary.frames, summary.pointmap_frames, summary.cameras),
        (5, 3, 2)
    );
    assert_eq!(
        summary.messages,
        MessageCounts {
            images: 6,
            pointmaps: 6,
            keypoints: 10,
            ground_truth: 10
        }
    );
    assert_eq!(
        summary.bytes,
        std::fs::metadata(&path).unwrap().len(),
        "{summary}"
    );
    assert!(summary.to_string().contains("6 pointmaps"), "{summary}");

    let sim = Simulation::new(config, body(), seed).unwrap();
    let interval = (1e9 / sim.config().fps) as u64;
    let mut per_topic: BTreeMap<String, usize> = BTreeMap::new();
    let mut frames: BTreeMap<i64, Frame> = BTreeMap::new();
    let mut rigs = BTreeMap::new();
    let mut bodies = BTreeMap::new();
    let (mut last_log, mut last_kind, mut last_stamp) = (0u64, 0usize, i64::MIN);
    let mut reader = BagReader::open(&path).unwrap();
    for m in reader.by_ref() {
        let m = m.unwrap();
        let topic = m.topic().to_string();
        *per_topic.entry(topic.clone()).or_default() += 1;
        assert!(m.log_time > last_log, "log times strictly increase");
        assert_eq!(m.publish_time, m.log_time);
        last_log = m.log_time;
        let (stamp, frame_id) = match kind(&topic) {
            0 => {
                let img: Image = m.decode().unwrap();
                let rgb = image_from_msg(&img, &topic).unwrap();
                let cam = topic.trim_start_matches('/').trim_end_matches("/image");
                let f = frames.entry(img.header.stamp.as_nanos()).or_default();
                f.cameras.push(crate::observation::CameraObservation {
                    camera_id: cam.to_string(),
                    width: 0,
                    height: 0,
                    people: Vec::new(),
                    image: Some(rgb),
                });
                (img.header.stamp.as_nanos(), img.header.frame_id)
            }
            1 => {
                let pm: PairPointmap = m.decode().unwrap();
                assert_eq!(topic, pointmaps_topic(&pm.camera_i));
                let checked = pointmap_from_msg(&pm, &topic).unwrap();
                assert!(checked.issues.is_empty(), "{:?}", checked.issues);
                let stamp = pm.header.stamp.as_nanos();
                frames
                    .entry(stamp)
                    .or_default()
                    .pointmaps
                    .push(checked.value);
                (stamp, pm.header.frame_id)
            }
            2 => {
                let obs: HumanObservations = m.decode().unwrap();
                assert_eq!(topic, keypoints_topic(&obs.camera_id));
                let checked = camera_from_msg(&obs, &topic).unwrap();
                assert!(checked.issues.is_empty(), "{:?}", checked.issues);
                let stamp = obs.header.stamp.as_nanos();
                let f = frames.entry(stamp).or_default();
                let mut cam = checked.value;
                match f.cameras.iter_mut().find(|c| c.camera_id == cam.camera_id) {
                    Some(slot) => {
                        cam.image = slot.image.take();
                        *slot = cam;
                    }
                    None => f.cameras.push(cam),
                }
                (stamp, obs.header.frame_id)
            }
            3 => {
                let rig: RigEstimate = m.decode().unwrap();
                let s = rig.header.stamp.as_nanos();
                let id = rig.header.frame_id.clone();
                rigs.insert(s, rig);
                (s, id)
            }
            _ => {
                let b: SmplxBodies = m.decode().unwrap();
                let s = b.header.stamp.as_nanos();
                let id = b.header.frame_id.clone();
                bodies.insert(s, b);
                (s, id)
            }
        };
        // The log time is the stamp plus a small offset, and kinds come in order per frame.
        let offset = m.log_time - stamp as u64;
        assert!(offset > 0 && offset < interval, "{topic}: offset {offset}");
        if stamp == last_stamp {
            assert!(kind(&topic) >= last_kind, "{topic} after kind {last_kind}");
        } else {
            assert!(stamp > last_stamp);
        }
        (last_stamp, last_kind) = (stamp, kind(&topic));
        if kind(&topic) >= 3 {
            assert_eq!(frame_id, GROUND_TRUTH_FRAME);
        } else {
            assert!(frame_id.ends_with("_optical_frame") && frame_id.starts_with("cam"));
        }
    }
    for cam in ["cam0", "cam1"] {
        assert_eq!(per_topic[&image_topic(cam)], 3);
        assert_eq!(per_topic[&pointmaps_topic(cam)], 3);
        assert_eq!(per_topic[&keypoints_topic(cam)], 5);
    }
    assert_eq!(per_topic[TOPIC_GROUND_TRUTH_RIG], 5);
    assert_eq!(per_topic[TOPIC_GROUND_TRUTH_BODIES], 5);
    let image_channel = reader
        .channels()
        .find(|c| c.topic == "/cam0/image")
        .unwrap();
    assert!(image_channel.metadata["offered_qos_profiles"].contains("best_effort"));

    assert_eq!(frames.len(), 5);
    for k in 0..sim.num_frames() {
        let expect = sim.frame(k).unwrap();
        let stamp = sim.stamp_ns(k);
        let mut got = frames.remove(&stamp).expect("every frame recorded");
        got.stamp_ns = stamp;
        assert_eq!(got, expect.frame, "frame {k}");

        let rig = &rigs[&stamp];
        assert_eq!(rig.mode, GROUND_TRUTH_MODE);
        assert_eq!(rig.scale, 1.0);
        assert_eq!(rig.used_pointmaps, sim.has_pointmaps(k));
        for ((est, cam), pose) in rig
            .cameras
            .iter()
            .zip(sim.cameras())
            .zip(&expect.truth.camera_from_world)
        {
            assert_eq!(est.camera_id, cam.camera_id);
            assert_eq!((est.width, est.height), (cam.width, cam.height));
            assert_eq!(
                (est.fx, est.fy),
                (cam.intrinsics.focal, cam.intrinsics.focal)
            );
            assert_eq!(
                (est.cx, est.cy),
                (
                    cam.intrinsics.principal_point.x,
                    cam.intrinsics.principal_point.y
                )
            );
            let p = &est.camera_to_world.position;
            let centre = pose.camera_centre();
            assert!((nalgebra::Vector3::new(p.x, p.y, p.z) - centre).norm() < 1e-12);
            let q = &est.camera_to_world.orientation;
            let r = crate::geometry::So3::from_quaternion_xyzw([q.x, q.y, q.z, q.w]).unwrap();
            assert!(r.angle_to(&pose.rotation.inverse()) < 1e-9);
        }

        let b = &bodies[&stamp];
        assert_eq!(b.model, body().name());
        assert_eq!(b.bodies.len(), expect.truth.people.len());
        for (msg, truth) in b.bodies.iter().zip(&expect.truth.people) {
            assert_eq!(msg.person_id, truth.person_id);
            let betas: Vec<f32> = truth.params.betas.iter().map(|&x| x as f32).collect();
            assert_eq!(msg.betas, betas);
            assert_eq!(msg.body_pose.len(), 63);
            assert_eq!(msg.hand_pose.len(), 90);
            assert_eq!(msg.joints.len(), 55 * 3);
            assert_eq!(msg.joints[3 * 7 + 1], truth.joints[7].y as f32);
            assert_eq!(msg.transl[2], truth.params.transl.z as f32);
            assert!((1.0..2.3).contains(&msg.height_m), "{}", msg.height_m);
        }
    }
    std::fs::remove_file(&path).ok();
}

#[test]
fn without_images_no_image_topic_is_written() {
    let path = temp("noimages.mcap");
    let mut config = tiny_rig2();
    config.images = false;
    config.seconds = 0.2;
    let summary = record_simulation(config, body(), 1, &path, |_, _| {}).unwrap();
    assert_eq!(summary.messages.images, 0);
    assert_eq!(summary.messages.pointmaps, 2);
    let reader = BagReader::open(&path).unwrap();
    let mut topics = Vec::new();
    for m in reader {
        topics.push(m.unwrap().topic().to_string());
    }
    assert!(!topics.iter().any(|t| t.ends_with("/image")), "{topics:?}");
    std::fs::remove_file(&path).ok();
}

#[test]
fn errors_name_the_file() {
    let missing = std::env::temp_dir()
        .join("hsfm-no-such-dir-simbag")
        .join("x.mcap");
    let e = record_simulation(tiny_rig2(), body(), 0, &missing, |_, _| {}).unwrap_err();
    assert!(e.to_string().contains("x.mcap"), "{e}");
    let mut bad = tiny_rig2();
    bad.fps = -1.0;
    let e = record_simulation(bad, body(), 0, &temp("bad.mcap"), |_, _| {}).unwrap_err();
    assert!(
        e.to_string().contains("bad.mcap") && e.to_string().contains("fps"),
        "{e}"
    );
}

#[test]
fn log_steps_keep_frames_apart() {
    assert_eq!(log_step_ns(30.0, 74), LOG_STEP_NS);
    // 1 MHz frames: 1000 ns apart, 9 messages: the step shrinks to 100 ns.
    let step = log_step_ns(1e6, 9);
    assert!(step * 10 <= 1000, "{step}");
    assert_eq!(log_step_ns(1e12, 5), 1);
}
