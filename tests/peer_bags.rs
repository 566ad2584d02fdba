//! Bag peer tests (DESIGN §6): PyPI `rosbags` and `mcap` + `mcap-ros2-support` open a bag we
//! wrote and decode every message on every topic (types taken from the bag's own schemas);
//! rosbags re-serializes each message with its own CDR serializer and the bytes must equal ours
//! (golden bytes for every type); decoded PointCloud2 points equal ours; our standard `.msg`
//! copies match rosbags' ROS 2 Kilted type store; a bag written by rosbags (with our `.msg`
//! files registered) is read by our reader into observation types equal to what Python wrote;
//! and a simulated rig re-recorded message by message by rosbags is replayed by `hsfm replay`
//! into every output topic, with the same bodies as the replay of our own recording.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail by panicking"
)]

mod common;

use std::ffi::OsStr;

use std::collections::BTreeMap;
use std::path::Path;

use hsfm::bag::{BagReader, BagWriter, BagWriterOptions};
use hsfm::body::BodyModel;
use hsfm::msgs::sample::sample;
use hsfm::msgs::{convert, encode, hsfm_msgs, sensor_msgs, RosMessage};
use hsfm::pipeline::replay::{replay, ReplayOptions};
use hsfm::sim::{PointmapSize, SimConfig};
use hsfm::simbag::record_simulation;
use serde_json::Value;

/// Compares JSON values, numbers to f32 precision (rosbags and mcap decode float32 to Python
/// floats, we print f32 shortest).
fn assert_close(ours: &Value, theirs: &Value, path: &str) {
    match (ours, theirs) {
        (Value::Number(a), Value::Number(b)) => {
            let (a, b) = (a.as_f64().unwrap(), b.as_f64().unwrap());
            assert!(
                a == b || (a - b).abs() <= 1e-6 * a.abs().max(b.abs()),
                "{path}: ours {a}, theirs {b}"
            );
        }
        (Value::Array(a), Value::Array(b)) => {
            assert_eq!(a.len(), b.len(), "{path}: array lengths");
            for (i, (x, y)) in a.iter().zip(b).enumerate() {
                assert_close(x, y, &format!("{path}[{i}]"));
            }
        }
        (Value::Object(a), Value::Object(b)) => {
            let ka: Vec<_> = a.keys().collect();
            let kb: Vec<_> = b.keys().collect();
            let (mut sa, mut sb) = (ka.clone(), kb.clone());
            sa.sort();
            sb.sort();
            assert_eq!(sa, sb, "{path}: field names");
            for (k, x) in a {
                assert_close(x, &b[k], &format!("{path}.{k}"));
            }
        }
        (a, b) => assert_eq!(a, b, "{path}"),
    }
}

struct Written {
    topic: String,
    type_name: &'static str,
    log_time: u64,
    json: Value,
    cdr: Vec<u8>,
}

const N_POINTS: usize = 50;

fn cloud() -> sensor_msgs::PointCloud2 {
    let field = |name: &str, offset, datatype| sensor_msgs::PointField {
        name: name.into(),
        offset,
        datatype,
        count: 1,
    };
    let mut data = Vec::new();
    for i in 0..N_POINTS {
        let (x, y, z) = (
            i as f32 * 0.1,
            -(i as f32) * 0.05,
            2.0 + (i % 7) as f32 * 0.25,
        );
        let rgb: u32 = 0x00ff_0000 | ((i as u32 * 5) << 8) | (255 - i as u32);
        for v in [
            x.to_le_bytes(),
            y.to_le_bytes(),
            z.to_le_bytes(),
            rgb.to_le_bytes(),
        ] {
            data.extend_from_slice(&v);
        }
    }
    sensor_msgs::PointCloud2 {
        header: convert::header(1_700_000_000_000_000_000, "hsfm_world").unwrap(),
        height: 1,
        width: N_POINTS as u32,
        fields: vec![
            field("x", 0, sensor_msgs::PointField::FLOAT32),
            field("y", 4, sensor_msgs::PointField::FLOAT32),
            field("z", 8, sensor_msgs::PointField::FLOAT32),
            field("rgb", 12, sensor_msgs::PointField::UINT32),
        ],
        is_bigendian: false,
        point_step: 16,
        row_step: 16 * N_POINTS as u32,
        data,
        is_dense: true,
    }
}

fn write_peer_bag(path: &std::path::Path) -> Vec<Written> {
    let mut w = BagWriter::create_with(
        path,
        BagWriterOptions {
            chunk_size: 8192,
            ..Default::default()
        },
    )
    .unwrap();
    let mut written = Vec::new();
    let mut t = 1_700_000_000_000_000_000u64;
    let mut put =
        |w: &mut BagWriter, topic: &str, type_name: &'static str, json: Value, cdr: Vec<u8>| {
            t += 1_000_000;
            w.write_cdr(topic, type_name, &cdr, t, t - 10).unwrap();
            written.push(Written {
                topic: topic.into(),
                type_name,
                log_time: t,
                json,
                cdr,
            });
        };
    macro_rules! each_type {
        ($t:ty) => {
            let name = <$t as RosMessage>::TYPE_NAME;
            let topic = format!("/sample/{}", name.replace("/msg/", "/"));
            w.add_typed_topic::<$t>(&topic, Default::default()).unwrap();
            let v: $t = sample().unwrap();
            for _ in 0..2 {
                put(
                    &mut w,
                    &topic,
                    name,
                    serde_json::to_value(&v).unwrap(),
                    encode(&v).unwrap(),
                );
            }
        };
    }
    hsfm::for_each_message_type!(each_type);
    let c = cloud();
    w.add_typed_topic::<sensor_msgs::PointCloud2>("/hsfm/points", Default::default())
        .unwrap();
    put(
        &mut w,
        "/hsfm/points",
        sensor_msgs::PointCloud2::TYPE_NAME,
        serde_json::to_value(&c).unwrap(),
        encode(&c).unwrap(),
    );
    w.finish().unwrap();
    written
}

#[test]
fn peers_decode_every_message_of_our_bag() {
    let Some(py) = common::peer_python() else {
        return;
    };
    let path = common::temp_path("peer-bag", "mcap");
    let written = write_peer_bag(&path);
    let script = common::peer_script("bag_peer.py");
    let ours_points = {
        let c = cloud();
        let f = |k: usize| -> Vec<f64> {
            (0..N_POINTS)
                .map(|i| {
                    f32::from_le_bytes(
                        c.data[16 * i + 4 * k..16 * i + 4 * k + 4]
                            .try_into()
                            .unwrap(),
                    ) as f64
                })
                .collect()
        };
        let rgb: Vec<f64> = (0..N_POINTS)
            .map(|i| {
                u32::from_le_bytes(c.data[16 * i + 12..16 * i + 16].try_into().unwrap()) as f64
            })
            .collect();
        serde_json::json!({"x": f(0), "y": f(1), "z": f(2), "rgb": rgb})
    };

    // rosbags: decode, compare values, re-serialize and compare bytes.
    let out = common::run_peer(&py, &script, &[OsStr::new("rosbags"), path.as_os_str()]);
    let got: Value = serde_json::from_str(&out).unwrap();
    let msgs = got["messages"].as_array().unwrap();
    assert_eq!(msgs.len(), written.len(), "rosbags message count");
    let mut golden = 0;
    for (w, m) in written.iter().zip(msgs) {
        assert_eq!(m["topic"], w.topic.as_str());
        assert_eq!(m["type"], w.type_name);
        assert_eq!(m["log_time"].as_u64(), Some(w.log_time));
        assert_close(&w.json, &m["msg"], &format!("rosbags {}", w.topic));
        let theirs = m["cdr"].as_str().unwrap();
        let ours: String = w.cdr.iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(
            ours, theirs,
            "{}: rosbags re-serializes other bytes",
            w.type_name
        );
        golden += 1;
        if w.topic == "/hsfm/points" {
            assert_close(&ours_points, &m["points"], "rosbags points");
        }
    }
    assert_eq!(golden, written.len());
    let qos = &got["qos"]["/hsfm/points"];
    assert_eq!(
        qos,
        &serde_json::json!(["RELIABLE/VOLATILE/10"]),
        "rosbags QoS"
    );

    // mcap + mcap-ros2-support.
    let out = common::run_peer(&py, &script, &[OsStr::new("mcap"), path.as_os_str()]);
    let got: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(got["profile"], "ros2");
    let yaml = got["metadata"]["rosbag2"]["serialized_metadata"]
        .as_str()
        .unwrap();
    assert!(
        yaml.contains(&format!("message_count: {}", written.len())),
        "{yaml}"
    );
    let msgs = got["messages"].as_array().unwrap();
    assert_eq!(msgs.len(), written.len(), "mcap-ros2-support message count");
    for (w, m) in written.iter().zip(msgs) {
        assert_eq!(m["topic"], w.topic.as_str());
        assert_eq!(m["type"], w.type_name);
        assert_eq!(m["log_time"].as_u64(), Some(w.log_time));
        assert_eq!(m["publish_time"].as_u64(), Some(w.log_time - 10));
        assert_close(&w.json, &m["msg"], &format!("mcap {}", w.topic));
        if w.topic == "/hsfm/points" {
            assert_close(&ours_points, &m["points"], "mcap points");
        }
    }

    // Our copies of the standard definitions against rosbags' Kilted store.
    let out = common::run_peer(&py, &script, &[OsStr::new("check-std"), path.as_os_str()]);
    let got: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(got["problems"], serde_json::json!([]), "{got}");
    assert_eq!(got["checked"].as_array().unwrap().len(), 25, "{got}");
    let _ = std::fs::remove_file(&path);
}

fn f32s(v: &Value) -> Vec<f32> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap() as f32)
        .collect()
}

#[test]
fn our_reader_consumes_a_bag_written_by_rosbags() {
    let Some(py) = common::peer_python() else {
        return;
    };
    let dir = common::temp_path("rosbags-written", "bag");
    let msg_dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("msg");
    let script = common::peer_script("bag_peer.py");
    let out = common::run_peer(
        &py,
        &script,
        &[OsStr::new("write"), dir.as_os_str(), msg_dir.as_os_str()],
    );
    let want: Value = serde_json::from_str(&out).unwrap();
    let want_msgs = want["messages"].as_array().unwrap();
    let items: Vec<_> = BagReader::open(want["bag"].as_str().unwrap())
        .unwrap()
        .collect();
    assert_eq!(items.len(), want_msgs.len());
    let mut n = 0;
    for (item, w) in items.into_iter().zip(want_msgs) {
        let m = item.unwrap();
        assert_eq!(m.topic(), w["topic"].as_str().unwrap());
        assert_eq!(m.log_time, w["log_time"].as_u64().unwrap());
        let wm = &w["msg"];
        let stamp_ns = wm["header"]["stamp"]["sec"].as_i64().unwrap() * 1_000_000_000
            + wm["header"]["stamp"]["nanosec"].as_i64().unwrap();
        if m.topic().ends_with("/keypoints") {
            let msg: hsfm_msgs::HumanObservations = m.decode().unwrap();
            assert_eq!(msg.header.stamp.as_nanos(), stamp_ns);
            assert_eq!(msg.header.frame_id, "cam1_optical");
            let cam = convert::camera_from_msg(&msg, m.topic()).unwrap();
            assert!(cam.issues.is_empty(), "{:?}", cam.issues);
            let cam = cam.value;
            assert_eq!(
                (cam.camera_id.as_str(), cam.width, cam.height),
                ("cam1", 640, 360)
            );
            let people = wm["people"].as_array().unwrap();
            assert_eq!(cam.people.len(), people.len());
            for (p, wp) in cam.people.iter().zip(people) {
                assert_eq!(u64::from(p.person_id), wp["person_id"].as_u64().unwrap());
                assert_eq!(p.bbox.to_vec(), f32s(&wp["bbox"]));
                assert_eq!(p.score, wp["score"].as_f64().unwrap() as f32);
                let kps: Vec<f32> = p.keypoints.iter().flatten().copied().collect();
                assert_eq!(kps, f32s(&wp["keypoints"]));
                assert_eq!(
                    p.body_init.is_some(),
                    wp["has_body_init"].as_bool().unwrap()
                );
                if let Some(b) = &p.body_init {
                    assert_eq!(b.global_orient.to_vec(), f32s(&wp["global_orient"]));
                    assert_eq!(b.body_pose, f32s(&wp["body_pose"]));
                    assert_eq!(b.betas, f32s(&wp["betas"]));
                    assert!(b.hand_pose.is_empty());
                }
            }
        } else {
            let msg: hsfm_msgs::PairPointmap = m.decode().unwrap();
            assert_eq!(msg.header.stamp.as_nanos(), stamp_ns);
            let pm = convert::pointmap_from_msg(&msg, m.topic()).unwrap();
            assert!(pm.issues.is_empty(), "{:?}", pm.issues);
            let pm = pm.value;
            assert_eq!(
                (
                    pm.camera_i.as_str(),
                    pm.camera_j.as_str(),
                    pm.width,
                    pm.height
                ),
                ("cam1", "cam2", 6, 4)
            );
            assert_eq!(pm.crop.to_vec(), f32s(&wm["crop"]));
            assert_eq!(pm.pts_i, f32s(&wm["pts_i"]));
            assert_eq!(pm.pts_j, f32s(&wm["pts_j"]));
            assert_eq!(pm.conf_i, f32s(&wm["conf_i"]));
            assert_eq!(pm.conf_j, f32s(&wm["conf_j"]));
        }
        n += 1;
    }
    assert_eq!(n, want_msgs.len());
    assert_eq!(n, 6);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every topic of a bag with its type and message count.
fn topics_of(path: &Path) -> BTreeMap<String, (String, u64)> {
    let mut topics = BTreeMap::new();
    for m in BagReader::open(path).unwrap() {
        let m = m.unwrap();
        topics
            .entry(m.topic().to_string())
            .or_insert((m.schema_name().to_string(), 0))
            .1 += 1;
    }
    topics
}

/// The `/hsfm/bodies` of an output bag, by stamp.
fn bodies_of(path: &Path) -> BTreeMap<i64, hsfm_msgs::SmplxBodies> {
    BagReader::open(path)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.topic() == "/hsfm/bodies")
        .map(|m| {
            let b: hsfm_msgs::SmplxBodies = m.decode().unwrap();
            (b.header.stamp.as_nanos(), b)
        })
        .collect()
}

#[test]
fn hsfm_replay_consumes_an_input_bag_written_by_rosbags() {
    let Some(py) = common::peer_python() else {
        return;
    };
    // A small rig4 recording (6 frames, pointmaps at frames 0 and 5), re-recorded by rosbags.
    let model = BodyModel::open_body().unwrap();
    let mut config = SimConfig::preset("rig4").unwrap();
    config.pointmap_size = PointmapSize::Fixed {
        width: 64,
        height: 36,
    };
    config.seconds = 0.6;
    config.fps = 10.0;
    config.pointmap_every_s = 0.5;
    let ours = common::temp_path("replay-ours", "mcap");
    let rec = record_simulation(config, &model, 11, &ours, |_, _| {}).unwrap();
    assert_eq!(rec.frames, 6);
    let dir = common::temp_path("replay-rosbags", "bag");
    let msg_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("msg");
    let out = common::run_peer(
        &py,
        &common::peer_script("bag_peer.py"),
        &[
            OsStr::new("rewrite"),
            ours.as_os_str(),
            dir.as_os_str(),
            msg_dir.as_os_str(),
        ],
    );
    let got: Value = serde_json::from_str(&out).unwrap();
    let theirs = Path::new(got["bag"].as_str().unwrap()).to_path_buf();
    // rosbags wrote every message of every input and ground-truth topic.
    let our_topics = topics_of(&ours);
    let their_topics = topics_of(&theirs);
    assert_eq!(their_topics, our_topics);
    for (topic, (_, n)) in &our_topics {
        assert_eq!(got["counts"][topic].as_u64(), Some(*n), "{topic}");
    }

    // `hsfm replay` on rosbags' bag: exit 0 (clean input), every frame solved.
    let their_out = common::temp_path("replay-rosbags-out", "mcap");
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_hsfm"))
        .arg("replay")
        .arg(&theirs)
        .arg("--out")
        .arg(&their_out)
        .arg("--json")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(0), "{stderr}");
    let summary: Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(summary["frames"], 6, "{summary}");
    assert_eq!(
        summary["solved"],
        serde_json::json!({"cold": 1, "full": 1, "keypoints_only": 4}),
        "{summary}"
    );
    assert_eq!(summary["dropped"], serde_json::json!({}), "{summary}");
    assert_eq!(summary["input_damage"], serde_json::json!([]), "{summary}");

    // Every output topic (DESIGN §4), with its type.
    let outputs = topics_of(&their_out);
    for (topic, ty) in [
        ("/tf", "tf2_msgs/msg/TFMessage"),
        ("/hsfm/cameras", "geometry_msgs/msg/PoseArray"),
        ("/hsfm/cam0/camera_info", "sensor_msgs/msg/CameraInfo"),
        ("/hsfm/cam3/camera_info", "sensor_msgs/msg/CameraInfo"),
        ("/hsfm/points", "sensor_msgs/msg/PointCloud2"),
        ("/hsfm/body_meshes", "visualization_msgs/msg/MarkerArray"),
        ("/hsfm/bodies", "hsfm_msgs/msg/SmplxBodies"),
        ("/hsfm/rig", "hsfm_msgs/msg/RigEstimate"),
        ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray"),
        ("/ground_truth/rig", "hsfm_msgs/msg/RigEstimate"),
        ("/ground_truth/bodies", "hsfm_msgs/msg/SmplxBodies"),
    ] {
        let (got_ty, n) = outputs
            .get(topic)
            .unwrap_or_else(|| panic!("{topic} missing: {outputs:?}"));
        assert_eq!(got_ty, ty, "{topic}");
        let want = match topic {
            "/hsfm/points" => 2,
            _ => 6,
        };
        assert_eq!(*n, want, "{topic}");
    }

    // The same bodies as the replay of our own recording: nothing was lost in rosbags' CDR.
    let our_out = common::temp_path("replay-ours-out", "mcap");
    let s = replay(&ours, &our_out, &model, &ReplayOptions::default()).unwrap();
    assert!(s.input_was_clean(), "{}", s.table());
    let (a, b) = (bodies_of(&our_out), bodies_of(&their_out));
    assert_eq!(a.len(), 6);
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for (stamp, x) in &a {
        let y = &b[stamp];
        assert_eq!(x.bodies.len(), y.bodies.len(), "stamp {stamp}");
        for (p, q) in x.bodies.iter().zip(&y.bodies) {
            assert_eq!(p.person_id, q.person_id);
            for (u, v) in p.joints.iter().zip(&q.joints) {
                assert!((u - v).abs() < 1e-4, "stamp {stamp}: joint {u} vs {v}");
            }
        }
    }
    for p in [&ours, &their_out, &our_out] {
        let _ = std::fs::remove_file(p);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
