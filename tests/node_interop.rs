//! `hsfm node` against a real ROS 2 peer (DESIGN §6): PyPI's ROS 2 Kilted `rclpy` on Fast DDS.
//!
//! A short simulated rig4 bag (64×36 pointmaps, so every DDS message stays far below 1 MB) is
//! played by `hsfm feed` (pointmaps over iceoryx2 shared memory, keypoints and images over DDS)
//! into `hsfm node`; an rclpy node (`tests/peers/rclpy_peer.py`) receives the node's PoseArray,
//! PointCloud2, CameraInfo, MarkerArray and DiagnosticArray, sees the node `/hsfm` and every
//! output topic with its type in the graph, and reads parameters through the node's parameter
//! service. The feed runs at a twentieth of real time so no frame is skipped: the node publishes
//! camera poses at exactly the stamps of `hsfm replay` on the same bag, each within 1 mm and
//! 1 mrad of replay's. A second bag then feeds malformed
//! CDR and one more frame: the node counts the bad message (`decode_error` on `/diagnostics`,
//! naming the topic), stays up and solves the frame. Last, the node shuts down cleanly on
//! SIGTERM.
//!
//! A second DDS vendor, PyPI's `cyclonedds` (`tests/peers/cyclone_peer.py`: the ROS 2 types as
//! Cyclone IDL dataclasses on the `rt/` wire topics), receives PoseArray, PointCloud2,
//! CameraInfo, MarkerArray, DiagnosticArray and `/tf` from the node with sane content.
//!
//! A fourth test plays the bag with `hsfm feed --transport iceoryx2` (pointmaps and images over
//! iceoryx2 shared memory, keypoints over DDS) into `hsfm node -p
//! pointmaps.transport:=iceoryx2`, listening to the outputs with a RustDDS subscription in the
//! test process: the cold timestamp's cameras equal `hsfm replay`'s, and a damaged iceoryx2
//! payload is counted as `decode_error` on `/diagnostics`, naming the service. Its service
//! names carry the test process id, so parallel runs do not meet in `/dev/shm`.
//!
//! Network rule (DESIGN §6): each test body runs inside a private network namespace that has
//! only loopback (`unshare -n`, as root; `tests/common/dds.rs`), so no DDS traffic leaves the
//! machine. Outside CI without `unshare` rights the test prints SKIPPED and passes; under CI it
//! fails.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail by panicking"
)]

mod common;

use common::dds::{
    enter_private_netns, lines_of, report, spawn, spawn_hsfm, spawn_rclpy_peer, wait_ready,
};

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use hsfm::bag::BagReader;
use hsfm::body::BodyModel;
use hsfm::msgs::geometry_msgs::PoseArray;
use hsfm::pipeline::replay::{replay, ReplayOptions};
use hsfm::sim::SimConfig;
use serde_json::Value;

/// This binary's scratch folder (bags, children's stderr), created.
fn dir() -> PathBuf {
    common::scratch_dir("node_interop")
}

fn scratch(name: &str) -> PathBuf {
    dir().join(name)
}

/// 1 s of the live tests' rig4, pointmaps at 0 s and 0.5 s.
fn small_rig4() -> SimConfig {
    common::small_rig4(1.0, 0.5)
}

/// A bag with one malformed HumanObservations on `/cam0/keypoints`, then the keypoints of the
/// frame at `from_stamp` of `input` again, restamped to `to_stamp`.
fn write_fault_bag(input: &Path, out: &Path, from_stamp: i64, to_stamp: i64) {
    use hsfm::msgs::hsfm_msgs::HumanObservations;
    use hsfm::msgs::RosMessage;
    let mut frame = Vec::new();
    for m in BagReader::open(input).expect("open bag") {
        let m = m.expect("intact bag");
        if m.topic().ends_with("/keypoints") {
            let mut k: HumanObservations = m.decode().expect("keypoints");
            if k.header.stamp.as_nanos() == from_stamp {
                k.header.stamp =
                    hsfm::msgs::builtin_interfaces::Time::from_nanos(to_stamp).expect("stamp");
                frame.push((m.topic().to_string(), k));
            }
        }
    }
    assert_eq!(frame.len(), 4, "the last frame's keypoints");
    let mut w = hsfm::bag::BagWriter::create(out).expect("create fault bag");
    let qos = hsfm::simbag::SENSOR_DATA_QOS;
    let ty = HumanObservations::TYPE_NAME;
    w.add_topic(
        "/cam0/keypoints",
        ty,
        HumanObservations::schema_text().expect("schema"),
        qos,
    )
    .expect("topic");
    let t0 = u64::try_from(to_stamp).expect("positive stamp");
    // A valid header, then a string length far past the end of the message.
    let garbage = [
        0x00, 0x01, 0x00, 0x00, 1, 0, 0, 0, 2, 0, 0, 0, 0xff, 0xff, 0xff, 0x7f,
    ];
    w.write_cdr("/cam0/keypoints", ty, &garbage, t0, t0)
        .expect("garbage");
    for (i, (topic, k)) in frame.iter().enumerate() {
        let t = t0 + 1_000_000 * (i as u64 + 1);
        w.add_topic(
            topic,
            ty,
            HumanObservations::schema_text().expect("schema"),
            qos,
        )
        .expect("topic");
        w.write(topic, k, t, t).expect("keypoints");
    }
    w.finish().expect("finish fault bag");
}

/// One line of the rclpy peer's `--stream` output: `DIAG <stamp>`, or `MSG <topic> {json}`
/// (kept per topic and stamp).
fn take_line(line: &str, diag_stamps: &mut Vec<i64>, streamed: &mut Streamed) {
    if let Some(s) = line
        .strip_prefix("DIAG ")
        .and_then(|s| s.parse::<i64>().ok())
    {
        diag_stamps.push(s);
    } else if let Some((topic, v)) = line
        .strip_prefix("MSG ")
        .and_then(|rest| rest.split_once(' '))
        .and_then(|(topic, json)| Some((topic, serde_json::from_str::<Value>(json).ok()?)))
    {
        if let Some(stamp) = v["stamp_ns"].as_i64() {
            streamed
                .entry(topic.to_string())
                .or_default()
                .insert(stamp, v);
        }
    }
}

/// Digests streamed by the rclpy peer, per topic and stamp.
type Streamed = BTreeMap<String, BTreeMap<i64, Value>>;

/// The PoseArrays and body MarkerArrays of a replay of `bag`, per stamp.
struct Replayed {
    poses: BTreeMap<i64, PoseArray>,
    meshes: BTreeMap<i64, hsfm::msgs::visualization_msgs::MarkerArray>,
}

fn replay_outputs(bag: &Path, model: &BodyModel, out: &str) -> Replayed {
    let out = scratch(out);
    replay(bag, &out, model, &ReplayOptions::default()).expect("replay");
    let mut replayed = Replayed {
        poses: BTreeMap::new(),
        meshes: BTreeMap::new(),
    };
    for m in BagReader::open(&out).expect("open replay output") {
        let m = m.expect("intact replay output");
        if m.topic() == "/hsfm/cameras" {
            let p: PoseArray = m.decode().expect("PoseArray");
            replayed.poses.insert(p.header.stamp.as_nanos(), p);
        } else if m.topic() == "/hsfm/body_meshes" {
            let a: hsfm::msgs::visualization_msgs::MarkerArray = m.decode().expect("MarkerArray");
            if let Some(first) = a.markers.first() {
                replayed.meshes.insert(first.header.stamp.as_nanos(), a);
            }
        }
    }
    replayed
}

#[test]
fn rclpy_receives_the_outputs_sees_the_graph_and_reads_parameters() {
    if !enter_private_netns("rclpy_receives_the_outputs_sees_the_graph_and_reads_parameters") {
        return;
    }
    let Some(python) = common::peer_python() else {
        return;
    };
    let model = BodyModel::open_body().expect("open body");
    let bag = scratch("rig4_in.mcap");
    let recorded = scratch("rig4_recorded.mcap");
    let rec = common::record(small_rig4(), &model, &recorded);
    assert_eq!(rec.frames, 10);
    // Each frame's pointmaps logged 90 ms ahead of its keypoints (1.8 s at the feed's pace;
    // frames are 100 ms apart, so still after the previous frame's keypoints), and written
    // where the recorder put them, after the frame's images: the feed plays in log-time order.
    // The simulator logs them microseconds apart, and over two transports the keypoints could
    // overtake the pointmaps and make the frame keypoints-only in the node but not in replay.
    let (w, _) = common::copy_bag(&recorded, &bag, |m| {
        Some(if m.topic().ends_with("/pointmaps") {
            m.log_time - 90_000_000
        } else {
            m.log_time
        })
    });
    w.finish().expect("finish the test bag");
    let mut frame_stamps = Vec::new();
    let mut biggest = 0usize;
    let mut pointmap_messages = 0usize;
    for m in BagReader::open(&bag).expect("open bag") {
        let m = m.expect("intact bag");
        biggest = biggest.max(m.data.len());
        pointmap_messages += usize::from(m.topic().ends_with("/pointmaps"));
        if m.topic() == "/ground_truth/rig" {
            let r: hsfm::msgs::hsfm_msgs::RigEstimate = m.decode().expect("rig");
            frame_stamps.push(r.header.stamp.as_nanos());
        }
    }
    assert!(biggest < 200_000, "largest DDS message {biggest} bytes");
    let last_stamp = *frame_stamps.last().expect("stamps");
    let cameras = ["cam0", "cam1", "cam2", "cam3"];
    // Pointmaps over iceoryx2, the rest over DDS. Unique per test process: /dev/shm is shared
    // by every network namespace.
    let pointmaps_service = format!("hsfm_rclpy{}/{{camera}}/pointmaps", std::process::id());

    // The node.
    let mut node = spawn_hsfm(
        &dir(),
        "hsfm node",
        &[
            "node",
            "--ros-args",
            "-p",
            "cameras:=[cam0,cam1,cam2,cam3]",
            "-p",
            "world_frame:=interop_world",
            "-p",
            "sync.camera_timeout_s:=0.5",
            "-p",
            "pointmaps.transport:=iceoryx2",
            "-p",
            &format!("iceoryx2.pointmaps_service:={pointmaps_service}"),
            "-p",
            "iceoryx2.images:=false",
        ],
    );

    // The rclpy peer: READY once it sees the node and every output topic.
    let mut peer = spawn_rclpy_peer(
        &dir(),
        "rclpy peer",
        &python,
        &[
            "listen",
            "--node",
            "/hsfm",
            "--cameras",
            &cameras.join(","),
            "--timeout",
            "150",
            "--param",
            "world_frame",
            "--param",
            "cameras",
            "--param",
            "sync.camera_timeout_s",
            "--publish-image",
            "/cam0/image",
            "--stream",
        ],
    );
    let rx = lines_of(&mut peer.child);
    wait_ready(
        &rx,
        "the rclpy peer did not see /hsfm and its output topics",
        &[&node, &peer],
    );

    // The feeder plays the bag at a twentieth of real time (a frame every 2 s), so the solver
    // never falls behind
    // and every frame is solved from the same warm start as in replay.
    let mut feed = spawn_hsfm(
        &dir(),
        "hsfm feed",
        &[
            "feed",
            bag.to_str().expect("utf-8 path"),
            "--transport",
            "iceoryx2",
            "--pointmaps-service",
            &pointmaps_service,
            "--iceoryx2-images",
            "false",
            "--rate",
            "0.05",
        ],
    );
    let fed = feed.wait(Duration::from_secs(60));
    assert!(
        fed.is_some_and(|s| s.success()),
        "hsfm feed did not finish successfully within 60 s ({fed:?}){}",
        report(&[&node, &feed])
    );
    let feed_text = feed.stderr_text();
    eprintln!("{feed_text}");
    assert!(
        feed_text.contains(&format!(
            "order     {pointmap_messages} messages put back in log-time order, 0 beyond"
        )),
        "the feeder did not play the pointmaps ahead of the keypoints written before them:\n\
         {feed_text}"
    );
    assert!(
        !feed_text.contains("no subscriber"),
        "the feeder found topics without the node subscribed:{}",
        report(&[&node, &feed])
    );

    // Wait until the node has published the last frame: the peer prints `DIAG <stamp>` for
    // every /diagnostics message it receives.
    let mut deadline = Instant::now() + Duration::from_secs(90);
    let mut diag_stamps = Vec::new();
    let mut streamed = Streamed::new();
    while !diag_stamps.contains(&last_stamp) {
        let left = deadline.saturating_duration_since(Instant::now());
        match rx.recv_timeout(left) {
            Ok(line) => take_line(&line, &mut diag_stamps, &mut streamed),
            Err(_) => panic!(
                "the last frame ({last_stamp}) was not published within 90 s after the feed; \
                 diagnostics seen for {diag_stamps:?}{}",
                report(&[&node, &peer])
            ),
        }
    }

    // A fault: malformed CDR on an input, then one more valid frame. The node counts the bad
    // message (`decode_error` on /diagnostics), stays up and solves the frame.
    let fault_bag = scratch("fault.mcap");
    let fault_stamp = last_stamp + 1_000_000_000;
    write_fault_bag(&bag, &fault_bag, last_stamp, fault_stamp);
    deadline = Instant::now() + Duration::from_secs(60);
    frame_stamps.push(fault_stamp);
    let mut fault_feed = spawn_hsfm(
        &dir(),
        "hsfm feed (fault)",
        &[
            "feed",
            fault_bag.to_str().expect("utf-8 path"),
            "--transport",
            "dds",
        ],
    );
    let fed = fault_feed.wait(Duration::from_secs(60));
    assert!(
        fed.is_some_and(|s| s.success()),
        "hsfm feed (fault bag) failed ({fed:?}){}",
        report(&[&node, &fault_feed])
    );
    while !diag_stamps.contains(&fault_stamp) {
        let left = deadline.saturating_duration_since(Instant::now());
        match rx.recv_timeout(left) {
            Ok(line) => take_line(&line, &mut diag_stamps, &mut streamed),
            Err(_) => panic!(
                "the frame after the malformed message ({fault_stamp}) was not published; \
                 diagnostics seen for {diag_stamps:?}{}",
                report(&[&node, &peer, &fault_feed])
            ),
        }
    }

    // Stop the peer and read what it saw.
    {
        let mut stdin = peer.child.stdin.take().expect("peer stdin");
        let _ = stdin.write_all(b"stop\n");
    }
    let json = loop {
        let line = rx
            .recv_timeout(Duration::from_secs(60))
            .unwrap_or_else(|e| {
                panic!(
                    "no JSON from the rclpy peer ({e}){}",
                    report(&[&node, &peer])
                )
            });
        if !line.starts_with("DIAG ") && !line.starts_with("MSG ") {
            break line;
        }
        take_line(&line, &mut diag_stamps, &mut streamed);
    };
    let seen: Value = serde_json::from_str(&json).unwrap_or_else(|e| {
        panic!(
            "peer output is not JSON ({e}): {json}{}",
            report(&[&node, &peer])
        )
    });

    // SIGTERM: the node shuts down cleanly and prints its summary.
    let node_text = node.terminate();
    eprintln!("----- hsfm node stderr -----\n{node_text}");
    assert!(
        node_text.contains("solved"),
        "no summary on stderr: {node_text}"
    );
    assert!(
        node_text.contains(", 0 publish errors") && !node_text.contains("no publisher"),
        "every output had its publisher: {node_text}"
    );
    // Fast DDS → RustDDS: the rclpy peer's Images arrived (2 fed + up to 5 from rclpy).
    assert_eq!(
        seen["image_published"],
        true,
        "the peer could not publish its Image{}",
        report(&[&peer])
    );
    let images: u64 = node_text
        .lines()
        .find_map(|l| l.strip_prefix("received"))
        .and_then(|l| {
            l.split(", ")
                .find_map(|x| x.trim().strip_prefix("/cam0/image "))
        })
        .and_then(|n| n.parse().ok())
        .unwrap_or(0);
    assert!(
        (3..=7).contains(&images),
        "the node received {images} images on /cam0/image, expected the 2 fed and at least one \
         of the rclpy peer's: {node_text}"
    );

    let ctx = || format!("\npeer saw: {seen:#}{}", report(&[&node, &peer]));
    assert_eq!(seen["ready"], true, "{}", ctx());

    // The graph: the node, every output topic with its type, as rclpy sees it.
    let nodes = seen["nodes"].as_array().expect("nodes");
    assert!(
        nodes.iter().any(|n| n == &serde_json::json!(["hsfm", "/"])),
        "node /hsfm not in the graph: {nodes:?}"
    );
    let mut expect: Vec<(String, &str)> = vec![
        ("/tf".into(), "tf2_msgs/msg/TFMessage"),
        ("/hsfm/cameras".into(), "geometry_msgs/msg/PoseArray"),
        ("/hsfm/points".into(), "sensor_msgs/msg/PointCloud2"),
        (
            "/hsfm/body_meshes".into(),
            "visualization_msgs/msg/MarkerArray",
        ),
        ("/hsfm/bodies".into(), "hsfm_msgs/msg/SmplxBodies"),
        ("/hsfm/rig".into(), "hsfm_msgs/msg/RigEstimate"),
        ("/diagnostics".into(), "diagnostic_msgs/msg/DiagnosticArray"),
    ];
    for c in cameras {
        expect.push((
            format!("/hsfm/{c}/camera_info"),
            "sensor_msgs/msg/CameraInfo",
        ));
    }
    for (topic, ty) in &expect {
        for key in ["topics", "publishers_by_node"] {
            let types = &seen[key][topic.as_str()];
            assert!(
                types.as_array().is_some_and(|t| t.iter().any(|x| x == ty)),
                "{key}: {topic} should have type {ty}, has {types}{}",
                ctx()
            );
        }
    }
    for c in cameras {
        // Pointmaps come over iceoryx2: the node has no DDS subscription for them.
        let pointmaps = format!("/{c}/pointmaps");
        assert!(
            seen["topics"][pointmaps.as_str()].is_null(),
            "{pointmaps} should not be a DDS topic with pointmaps over iceoryx2{}",
            ctx()
        );
        for (kind, ty) in [
            ("keypoints", "hsfm_msgs/msg/HumanObservations"),
            ("image", "sensor_msgs/msg/Image"),
        ] {
            let topic = format!("/{c}/{kind}");
            assert!(
                seen["topics"][topic.as_str()]
                    .as_array()
                    .is_some_and(|t| t.iter().any(|x| x == ty)),
                "input {topic} should be in the graph as {ty}{}",
                ctx()
            );
        }
    }

    // Parameters through the parameter service.
    assert_eq!(seen["param_error"], Value::Null, "{}", ctx());
    assert_eq!(
        seen["params"]["world_frame"]["value"],
        "interop_world",
        "{}",
        ctx()
    );
    assert_eq!(
        seen["params"]["cameras"]["value"],
        serde_json::json!(cameras),
        "{}",
        ctx()
    );
    assert_eq!(
        seen["params"]["sync.camera_timeout_s"]["value"],
        0.5,
        "{}",
        ctx()
    );
    let listed = seen["params"]["__list__"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    for p in ["sync.policy", "qos.inputs", "publish.tf", "cloud.stride"] {
        assert!(
            listed.iter().any(|x| x == p),
            "ros2 param list lacks {p}: {listed:?}"
        );
    }

    // The streams.
    let rx_of = |t: &str| &seen["received"][t];
    for (topic, _) in &expect {
        if topic == "/tf" || topic.starts_with("/hsfm/bodies") || topic.ends_with("/rig") {
            continue; // no rclpy type for hsfm_msgs; PyPI has no tf2_msgs wheel
        }
        assert!(
            rx_of(topic)["count"].as_u64().unwrap_or(0) >= 1,
            "nothing received on {topic}{}",
            ctx()
        );
    }
    let poses = &rx_of("/hsfm/cameras");
    let first = &poses["first"];
    assert_eq!(first["frame_id"], "interop_world", "{}", ctx());
    assert_eq!(
        first["positions"].as_array().map(Vec::len),
        Some(4),
        "{}",
        ctx()
    );
    let stamps: Vec<i64> = poses["stamps"]
        .as_array()
        .expect("stamps")
        .iter()
        .filter_map(Value::as_i64)
        .collect();
    assert!(
        stamps.iter().all(|s| frame_stamps.contains(s)),
        "PoseArray stamps {stamps:?} are not the bag's frame stamps {frame_stamps:?}"
    );
    assert!(
        stamps.windows(2).all(|w| w[0] < w[1]),
        "stamps in order: {stamps:?}"
    );
    let cloud = &rx_of("/hsfm/points")["first"];
    assert!(cloud["width"].as_u64().unwrap_or(0) > 50, "cloud: {cloud}");
    assert_eq!(
        cloud["fields"],
        serde_json::json!(["x", "y", "z", "rgb"]),
        "cloud: {cloud}"
    );
    assert_eq!(cloud["frame_id"], "interop_world");
    let info = &rx_of("/hsfm/cam0/camera_info")["first"];
    assert_eq!(
        info["frame_id"], "cam0_optical_frame",
        "camera info: {info}"
    );
    assert!(
        info["k"][0].as_f64().unwrap_or(0.0) > 0.0,
        "camera info: {info}"
    );
    let markers = rx_of("/hsfm/body_meshes")["first"]["markers"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    assert_eq!(
        markers.len(),
        rec.people,
        "one mesh per person: {markers:?}"
    );
    assert!(
        markers
            .iter()
            .all(|m| m["type"] == 11 && m["points"].as_u64().unwrap_or(0) > 300),
        "TRIANGLE_LIST meshes: {markers:?}"
    );
    let diag = &rx_of("/diagnostics")["last"]["status"];
    let names: Vec<&str> = diag
        .as_array()
        .map(|s| s.iter().filter_map(|x| x["name"].as_str()).collect())
        .unwrap_or_default();
    assert!(names.contains(&"hsfm: solver"), "diagnostics: {diag}");
    assert!(names.contains(&"hsfm: input cam3"), "diagnostics: {diag}");
    let dropped = diag
        .as_array()
        .and_then(|s| s.iter().find(|x| x["name"] == "hsfm: inputs dropped"))
        .unwrap_or_else(|| panic!("no input drops status: {diag}"));
    assert_eq!(
        dropped["values"]["decode_error"], "1",
        "the malformed message is counted: {dropped}"
    );
    assert!(
        dropped["message"]
            .as_str()
            .is_some_and(|m| m.contains("/cam0/keypoints") && m.contains("HumanObservations")),
        "the last problem names the topic and type: {dropped}"
    );
    // The last /diagnostics may be a periodic one (published between frames): either way it
    // carries the solver's state.
    let solver = diag
        .as_array()
        .and_then(|s| s.iter().find(|x| x["name"] == "hsfm: solver"))
        .unwrap_or_else(|| panic!("no solver status: {diag}"));
    assert!(
        solver["values"]["frames_solved"]
            .as_str()
            .and_then(|n| n.parse::<u64>().ok())
            .is_some_and(|n| n >= 1),
        "solver status: {solver}"
    );

    // The same numbers as hsfm replay at the same stamps. At a twentieth of real time the node
    // skips no frame, so every frame is solved from the same warm start as in replay.
    assert!(
        node_text.contains("skipped   0 frames"),
        "the node skipped frames, so its warm starts differ from replay's: {node_text}"
    );
    let replayed = replay_outputs(&bag, &model, "replay_out.mcap");
    let live_poses = streamed.remove("/hsfm/cameras").unwrap_or_default();
    let live_meshes = streamed.remove("/hsfm/body_meshes").unwrap_or_default();
    let replayed_stamps: Vec<i64> = replayed.poses.keys().copied().collect();
    let live_stamps: Vec<i64> = live_poses
        .keys()
        .copied()
        .filter(|s| *s != fault_stamp)
        .collect();
    assert_eq!(
        live_stamps, replayed_stamps,
        "the node published PoseArrays at other stamps than hsfm replay"
    );
    assert_eq!(
        replayed_stamps.len(),
        rec.frames,
        "replay solved every frame"
    );
    let mut worst = (0.0f64, 0.0f64);
    for (stamp, reference) in &replayed.poses {
        let live = &live_poses[stamp];
        let positions = live["positions"].as_array().expect("positions");
        let orientations = live["orientations"].as_array().expect("orientations");
        assert_eq!(positions.len(), reference.poses.len(), "cameras at {stamp}");
        for (k, rep) in reference.poses.iter().enumerate() {
            let xyz: Vec<f64> = positions[k]
                .as_array()
                .expect("xyz")
                .iter()
                .filter_map(Value::as_f64)
                .collect();
            let q: Vec<f64> = orientations[k]
                .as_array()
                .expect("xyzw")
                .iter()
                .filter_map(Value::as_f64)
                .collect();
            let d = ((xyz[0] - rep.position.x).powi(2)
                + (xyz[1] - rep.position.y).powi(2)
                + (xyz[2] - rep.position.z).powi(2))
            .sqrt();
            let o = &rep.orientation;
            let dot = (q[0] * o.x + q[1] * o.y + q[2] * o.z + q[3] * o.w).abs();
            let angle = 2.0 * dot.min(1.0).acos();
            worst = (worst.0.max(d), worst.1.max(angle));
            assert!(
                d < 1e-3 && angle < 1e-3,
                "camera {k} at {stamp}: node {xyz:?} {q:?} vs replay {:?} {:?} ({d} m, {angle} \
                 rad apart)",
                rep.position,
                rep.orientation
            );
        }
    }
    // The body meshes: the same markers at the same stamps, each vertex centroid within 1 mm.
    assert_eq!(
        live_meshes.keys().filter(|s| **s != fault_stamp).count(),
        replayed.meshes.len(),
        "body mesh stamps: node {:?} vs replay {:?}",
        live_meshes.keys().collect::<Vec<_>>(),
        replayed.meshes.keys().collect::<Vec<_>>()
    );
    let mut worst_mesh = 0.0f64;
    for (stamp, reference) in &replayed.meshes {
        let live = live_meshes
            .get(stamp)
            .unwrap_or_else(|| panic!("the node published no body meshes at {stamp}"));
        let markers = live["markers"].as_array().expect("markers");
        assert_eq!(markers.len(), reference.markers.len(), "markers at {stamp}");
        for (l, r) in markers.iter().zip(&reference.markers) {
            assert_eq!(
                (l["id"].as_i64(), l["action"].as_i64()),
                (Some(i64::from(r.id)), Some(i64::from(r.action))),
                "marker at {stamp}"
            );
            if r.points.is_empty() {
                continue;
            }
            let n = r.points.len() as f64;
            let c = [
                r.points.iter().map(|p| p.x).sum::<f64>() / n,
                r.points.iter().map(|p| p.y).sum::<f64>() / n,
                r.points.iter().map(|p| p.z).sum::<f64>() / n,
            ];
            let lc: Vec<f64> = l["centroid"]
                .as_array()
                .expect("centroid")
                .iter()
                .filter_map(Value::as_f64)
                .collect();
            let d =
                ((lc[0] - c[0]).powi(2) + (lc[1] - c[1]).powi(2) + (lc[2] - c[2]).powi(2)).sqrt();
            worst_mesh = worst_mesh.max(d);
            assert!(
                d < 1e-3,
                "body {} at {stamp}: node centroid {lc:?} vs replay {c:?} ({d} m apart)",
                r.id
            );
        }
    }
    eprintln!(
        "node_interop: {} PoseArrays ({} replayed, worst camera {:.2e} m, {:.2e} rad), {} body \
         mesh arrays (worst centroid {:.2e} m), cloud {} points, {} meshes, params {}",
        stamps.len(),
        replayed.poses.len(),
        worst.0,
        worst.1,
        replayed.meshes.len(),
        worst_mesh,
        cloud["width"],
        markers.len(),
        seen["params"]["world_frame"]
    );
}

#[test]
fn a_namespaced_node_from_a_launch_config_is_seen_under_its_namespace() {
    if !enter_private_netns("a_namespaced_node_from_a_launch_config_is_seen_under_its_namespace") {
        return;
    }
    let Some(python) = common::peer_python() else {
        return;
    };
    let params = Path::new(env!("CARGO_MANIFEST_DIR")).join("launch_configs/replay.yaml");
    let node = spawn_hsfm(
        &dir(),
        "hsfm node (namespaced)",
        &[
            "node",
            "--ros-args",
            "--params-file",
            params.to_str().expect("utf-8 path"),
            "-r",
            "__ns:=/rig_a",
            "-r",
            "__node:=solver",
            "-p",
            "world_frame:=rig_a_world",
        ],
    );
    let mut peer = spawn_rclpy_peer(
        &dir(),
        "rclpy peer (namespaced)",
        &python,
        &[
            "listen",
            "--node",
            "/rig_a/solver",
            "--ns",
            "/rig_a",
            "--cameras",
            "cam0,cam1,cam2,cam3",
            "--timeout",
            "90",
            "--param",
            "world_frame",
            "--param",
            "cameras",
            "--param",
            "sync.camera_timeout_s",
        ],
    );
    let stdout = peer.child.stdout.take().expect("peer stdout");
    let mut lines = BufReader::new(stdout).lines();
    let ready = lines.next().and_then(Result::ok);
    assert_eq!(
        ready.as_deref(),
        Some("READY"),
        "the rclpy peer did not see /rig_a/solver and its outputs{}",
        report(&[&node, &peer])
    );
    {
        let mut stdin = peer.child.stdin.take().expect("peer stdin");
        let _ = stdin.write_all(b"stop\n");
    }
    let json = lines
        .find_map(|l| l.ok().filter(|l| !l.starts_with("DIAG ")))
        .unwrap_or_else(|| panic!("no JSON from the peer{}", report(&[&node, &peer])));
    let seen: Value = serde_json::from_str(&json).expect("peer JSON");
    let ctx = || format!("\npeer saw: {seen:#}{}", report(&[&node, &peer]));
    assert!(
        seen["nodes"]
            .as_array()
            .is_some_and(|n| n.contains(&serde_json::json!(["solver", "/rig_a"]))),
        "node /rig_a/solver not in the graph{}",
        ctx()
    );
    for (topic, ty) in [
        ("/rig_a/tf", "tf2_msgs/msg/TFMessage"),
        ("/rig_a/hsfm/cameras", "geometry_msgs/msg/PoseArray"),
        ("/rig_a/hsfm/rig", "hsfm_msgs/msg/RigEstimate"),
        ("/rig_a/diagnostics", "diagnostic_msgs/msg/DiagnosticArray"),
        ("/rig_a/cam0/keypoints", "hsfm_msgs/msg/HumanObservations"),
        ("/rig_a/cam3/pointmaps", "hsfm_msgs/msg/PairPointmap"),
    ] {
        assert!(
            seen["topics"][topic]
                .as_array()
                .is_some_and(|t| t.iter().any(|x| x == ty)),
            "{topic} should be in the graph as {ty}{}",
            ctx()
        );
    }
    // -p beats the file; the rest comes from the file's `/**` section.
    assert_eq!(
        seen["params"]["world_frame"]["value"],
        "rig_a_world",
        "{}",
        ctx()
    );
    assert_eq!(
        seen["params"]["cameras"]["value"],
        serde_json::json!(["cam0", "cam1", "cam2", "cam3"]),
        "{}",
        ctx()
    );
    assert_eq!(
        seen["params"]["sync.camera_timeout_s"]["value"],
        0.5,
        "{}",
        ctx()
    );
}

#[test]
fn cyclone_dds_receives_every_output_stream() {
    // A second DDS vendor (DESIGN §6): PyPI's cyclonedds, the ROS 2 types as Cyclone IDL
    // dataclasses under their ROS 2 DDS names, on the `rt/` wire topics.
    if !enter_private_netns("cyclone_dds_receives_every_output_stream") {
        return;
    }
    let Some(python) = common::peer_python() else {
        return;
    };
    let model = BodyModel::open_body().expect("open body");
    let bag = scratch("cyclone_in.mcap");
    let rec = common::record(small_rig4(), &model, &bag);
    let cameras = ["cam0", "cam1", "cam2", "cam3"];
    let hsfm = env!("CARGO_BIN_EXE_hsfm");
    let node = spawn(
        &dir(),
        "hsfm node (cyclone)",
        Command::new(hsfm).args([
            "node",
            "--ros-args",
            "-p",
            "cameras:=[cam0,cam1,cam2,cam3]",
            "-p",
            "world_frame:=cyclone_world",
        ]),
        false,
        false,
    );
    let mut peer = spawn(
        &dir(),
        "cyclone peer",
        Command::new(&python)
            .arg(common::peer_script("cyclone_peer.py"))
            .args(["listen", "--cameras", &cameras.join(","), "--timeout", "90"])
            .env("ROS_DOMAIN_ID", "0"),
        true,
        true,
    );
    let rx = lines_of(&mut peer.child);
    wait_ready(
        &rx,
        "the Cyclone DDS readers did not match the node's writers",
        &[&node, &peer],
    );
    let mut feed = spawn(
        &dir(),
        "hsfm feed (cyclone)",
        Command::new(hsfm).args([
            "feed",
            bag.to_str().expect("utf-8 path"),
            "--transport",
            "dds",
        ]),
        false,
        false,
    );
    let fed = feed.wait(Duration::from_secs(60));
    assert!(
        fed.is_some_and(|s| s.success()),
        "hsfm feed failed ({fed:?}){}",
        report(&[&node, &feed])
    );
    let json = rx
        .recv_timeout(Duration::from_secs(90))
        .unwrap_or_else(|e| {
            panic!(
                "no JSON from the Cyclone peer ({e}){}",
                report(&[&node, &peer])
            )
        });
    let seen: Value = serde_json::from_str(&json)
        .unwrap_or_else(|e| panic!("peer output is not JSON ({e}): {json}"));
    let ctx = || format!("\nCyclone peer saw: {seen:#}{}", report(&[&node, &peer]));
    assert_eq!(seen["complete"], true, "{}", ctx());
    assert_eq!(seen["errors"], serde_json::json!([]), "{}", ctx());
    let last = |t: &str| &seen["received"][t]["last"];
    // PoseArray: one pose per camera, in the world frame.
    assert_eq!(
        last("/hsfm/cameras")["frame_id"],
        "cyclone_world",
        "{}",
        ctx()
    );
    assert_eq!(
        last("/hsfm/cameras")["positions"].as_array().map(Vec::len),
        Some(cameras.len()),
        "{}",
        ctx()
    );
    // /tf: world → every camera's optical frame and every body.
    let children: Vec<&str> = seen["tf_children"]
        .as_array()
        .map(|a| a.iter().filter_map(Value::as_str).collect())
        .unwrap_or_default();
    for c in cameras {
        assert!(
            children.contains(&format!("{c}_optical_frame").as_str()),
            "{}",
            ctx()
        );
    }
    let bodies = children.iter().filter(|c| c.starts_with("body_")).count();
    assert_eq!(
        bodies,
        rec.people,
        "one body_<id> frame per person{}",
        ctx()
    );
    assert_eq!(
        seen["tf_parents"],
        serde_json::json!(["cyclone_world"]),
        "{}",
        ctx()
    );
    // PointCloud2: points, x y z rgb, data = width × point_step.
    let cloud = last("/hsfm/points");
    let width = cloud["width"].as_u64().unwrap_or(0);
    assert!(width > 50, "{}", ctx());
    assert_eq!(
        cloud["fields"],
        serde_json::json!(["x", "y", "z", "rgb"]),
        "{}",
        ctx()
    );
    assert_eq!(
        cloud["data_len"].as_u64(),
        Some(
            width
                * cloud["height"].as_u64().unwrap_or(0)
                * cloud["point_step"].as_u64().unwrap_or(0)
        ),
        "{}",
        ctx()
    );
    // CameraInfo per camera: positive focal length in its optical frame.
    for c in cameras {
        let info = last(&format!("/hsfm/{c}/camera_info"));
        assert_eq!(info["frame_id"], format!("{c}_optical_frame"), "{}", ctx());
        assert!(info["k"][0].as_f64().unwrap_or(0.0) > 0.0, "{}", ctx());
    }
    // MarkerArray: a TRIANGLE_LIST mesh per person (or DELETEALL markers).
    let markers = last("/hsfm/body_meshes")["markers"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    assert!(
        markers
            .iter()
            .any(|m| m["type"] == 11 && m["points"].as_u64().unwrap_or(0) > 300),
        "{}",
        ctx()
    );
    // DiagnosticArray: the solver and every camera.
    let names: Vec<&str> = last("/diagnostics")["status"]
        .as_array()
        .map(|s| s.iter().filter_map(|x| x["name"].as_str()).collect())
        .unwrap_or_default();
    assert!(names.contains(&"hsfm: solver"), "{}", ctx());
    for c in cameras {
        assert!(
            names.contains(&format!("hsfm: input {c}").as_str()),
            "{}",
            ctx()
        );
    }
    eprintln!(
        "cyclone peer: {} PoseArrays, {} TFMessages, cloud {width} points, {} markers",
        seen["received"]["/hsfm/cameras"]["count"],
        seen["received"]["/tf"]["count"],
        markers.len()
    );
}

/// The iceoryx2 path end to end, without a Python peer: `hsfm feed --transport iceoryx2` into
/// `hsfm node -p pointmaps.transport:=iceoryx2`; a RustDDS subscription in this process takes
/// `/hsfm/cameras` and `/diagnostics`.
#[test]
fn iceoryx2_feed_gives_the_cold_cameras_of_replay() {
    use hsfm::msgs::diagnostic_msgs::DiagnosticArray;
    use hsfm::msgs::RosMessage;
    use hsfm::node::params::QosChoice;
    use hsfm::shm::{ShmKind, ShmPublisher};

    if !enter_private_netns("iceoryx2_feed_gives_the_cold_cameras_of_replay") {
        return;
    }
    let model = BodyModel::open_body().expect("open body");
    let bag = scratch("shm_rig4_in.mcap");
    let rec = common::record(small_rig4(), &model, &bag);
    assert_eq!(rec.frames, 10);
    let mut frame_stamps = Vec::new();
    for m in BagReader::open(&bag).expect("open bag") {
        let m = m.expect("intact bag");
        if m.topic() == "/ground_truth/rig" {
            let r: hsfm::msgs::hsfm_msgs::RigEstimate = m.decode().expect("rig");
            frame_stamps.push(r.header.stamp.as_nanos());
        }
    }
    let first_stamp = frame_stamps[0];
    let last_stamp = *frame_stamps.last().expect("stamps");
    // Unique per test process: /dev/shm is shared by every network namespace.
    let prefix = format!("hsfm_it{}", std::process::id());
    let pointmaps_service = format!("{prefix}/{{camera}}/pointmaps");
    let images_service = format!("{prefix}/{{camera}}/image");

    // Our listener, before the node publishes anything.
    let context = hsfm::node::context().expect("DDS participant");
    let mut listener = context
        .new_node(
            ros2_client::NodeName::new("/", "shm_listener").expect("name"),
            ros2_client::NodeOptions::new().enable_rosout(false),
        )
        .expect("listener node");
    // Its spinner keeps the matched-writer counts current.
    let _listener_spinner = hsfm::node::spawn_spinner(&mut listener).expect("listener spinner");
    let qos = hsfm::node::qos_profile(QosChoice::Reliable, 100);
    let cameras_sub = hsfm::node::raw_subscription(
        &context,
        &mut listener,
        "/hsfm/cameras",
        PoseArray::TYPE_NAME,
        &qos,
    )
    .expect("subscription /hsfm/cameras");
    let diag_sub = hsfm::node::raw_subscription(
        &context,
        &mut listener,
        "/diagnostics",
        DiagnosticArray::TYPE_NAME,
        &qos,
    )
    .expect("subscription /diagnostics");
    let mut poses: BTreeMap<i64, PoseArray> = BTreeMap::new();
    let mut diags: Vec<DiagnosticArray> = Vec::new();
    let drain = |poses: &mut BTreeMap<i64, PoseArray>, diags: &mut Vec<DiagnosticArray>| {
        while let Ok(Some((raw, _))) = cameras_sub.take() {
            let p: PoseArray = hsfm::msgs::decode(&raw.to_message()).expect("PoseArray");
            poses.insert(p.header.stamp.as_nanos(), p);
        }
        while let Ok(Some((raw, _))) = diag_sub.take() {
            diags.push(hsfm::msgs::decode(&raw.to_message()).expect("DiagnosticArray"));
        }
    };

    let mut node = spawn_hsfm(
        &dir(),
        "hsfm node (iceoryx2)",
        &[
            "node",
            "--ros-args",
            "-p",
            "cameras:=[cam0,cam1,cam2,cam3]",
            "-p",
            "sync.camera_timeout_s:=0.5",
            "-p",
            "pointmaps.transport:=iceoryx2",
            "-p",
            &format!("iceoryx2.pointmaps_service:={pointmaps_service}"),
            "-p",
            &format!("iceoryx2.images_service:={images_service}"),
        ],
    );
    // A damaged payload on cam0's pointmaps service, once the node subscribes to it.
    let cam0_service = pointmaps_service.replace("{camera}", "cam0");
    let shm_node = hsfm::shm::transport::node().expect("iceoryx2 node");
    let damaged =
        ShmPublisher::new(&shm_node, &cam0_service, ShmKind::Pointmap).expect("iceoryx2 publisher");
    let t = Instant::now();
    while damaged.subscribers() == 0 && t.elapsed() < Duration::from_secs(60) {
        assert!(
            node.child.try_wait().ok().flatten().is_none(),
            "the node exited{}",
            report(&[&node])
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_eq!(
        damaged.subscribers(),
        1,
        "the node did not subscribe to {cam0_service} within 60 s{}",
        report(&[&node])
    );
    // The node's outputs are volatile: the first frame's PoseArray is lost unless our reader
    // has matched the node's writer before the feeder starts (under load, DDS discovery can
    // take longer than the node's iceoryx2 subscription).
    let t = Instant::now();
    while cameras_sub.get_publisher_count(&listener) == 0 && t.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_eq!(
        cameras_sub.get_publisher_count(&listener),
        1,
        "our /hsfm/cameras reader did not match the node's writer within 60 s{}",
        report(&[&node])
    );
    damaged
        .publish_raw(b"HSFMSHM1\x07\x00")
        .expect("publish the damaged payload");

    let mut feed = spawn_hsfm(
        &dir(),
        "hsfm feed (iceoryx2)",
        &[
            "feed",
            bag.to_str().expect("utf-8 path"),
            "--transport",
            "iceoryx2",
            "--pointmaps-service",
            &pointmaps_service,
            "--images-service",
            &images_service,
            "--rate",
            "1.0",
        ],
    );
    let t = Instant::now();
    let fed = loop {
        drain(&mut poses, &mut diags);
        if let Ok(Some(s)) = feed.child.try_wait() {
            break Some(s);
        }
        if t.elapsed() > Duration::from_secs(60) {
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(
        fed.is_some_and(|s| s.success()),
        "hsfm feed --transport iceoryx2 did not finish successfully within 60 s ({fed:?}){}",
        report(&[&node, &feed])
    );
    let feed_text = feed.stderr_text();
    eprintln!("{feed_text}");
    assert!(
        !feed_text.contains("no subscriber") && feed_text.contains(&cam0_service),
        "the feeder played into the node's services: {}",
        report(&[&node, &feed])
    );
    let deadline = Instant::now() + Duration::from_secs(90);
    while !poses.contains_key(&last_stamp) && Instant::now() < deadline {
        drain(&mut poses, &mut diags);
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        poses.contains_key(&last_stamp),
        "the last frame ({last_stamp}) was not published within 90 s; PoseArrays for {:?}{}",
        poses.keys().collect::<Vec<_>>(),
        report(&[&node, &feed])
    );

    // SIGTERM: clean exit and the summary.
    let node_text = node.terminate();
    eprintln!("----- hsfm node (iceoryx2) stderr -----\n{node_text}");
    assert!(
        node_text.contains(&format!("iceoryx2 services {cam0_service}")),
        "the node names its iceoryx2 services: {node_text}"
    );
    let received = node_text
        .lines()
        .find_map(|l| l.strip_prefix("received"))
        .unwrap_or_default()
        .to_string();
    let count = |topic: &str| -> u64 {
        received
            .split(", ")
            .find_map(|x| x.trim().strip_prefix(&format!("{topic} ")))
            .and_then(|n| n.parse().ok())
            .unwrap_or(0)
    };
    // 2 pointmap groups (0 s, 0.5 s): 3 pairs each for cam0, plus the damaged payload.
    assert_eq!(count("/cam0/pointmaps"), 7, "{node_text}");
    assert_eq!(
        count("/cam3/image"),
        2,
        "images (at the pointmap frames) over iceoryx2: {node_text}"
    );
    assert_eq!(
        count("/cam1/keypoints"),
        10,
        "keypoints over DDS: {node_text}"
    );
    assert!(
        node_text.contains("decode_error 1"),
        "the damaged payload is counted: {node_text}"
    );
    assert!(
        node_text.contains(", 0 publish errors"),
        "every output published: {node_text}"
    );
    let named = diags.iter().any(|d| {
        d.status.iter().any(|s| {
            s.values
                .iter()
                .any(|kv| kv.key == "decode_error" && kv.value == "1")
                && format!("{s:?}").contains(&cam0_service)
        })
    });
    assert!(
        named,
        "/diagnostics counts the decode error and names {cam0_service}: {diags:#?}"
    );

    // The cold timestamp's cameras equal hsfm replay's.
    let replayed = replay_outputs(&bag, &model, "shm_replay_out.mcap").poses;
    let live = poses
        .get(&first_stamp)
        .unwrap_or_else(|| panic!("the node published no PoseArray at {first_stamp}"));
    let reference = replayed
        .get(&first_stamp)
        .unwrap_or_else(|| panic!("replay has no PoseArray at {first_stamp}"));
    assert_eq!(live.poses.len(), 4);
    for (k, (l, r)) in live.poses.iter().zip(&reference.poses).enumerate() {
        let d = ((l.position.x - r.position.x).powi(2)
            + (l.position.y - r.position.y).powi(2)
            + (l.position.z - r.position.z).powi(2))
        .sqrt();
        assert!(
            d < 1e-3,
            "camera {k} at the cold stamp: node {:?} vs replay {:?} ({d} m apart)",
            l.position,
            r.position
        );
    }
    eprintln!(
        "node_interop iceoryx2: {} PoseArrays ({} replayed), {} diagnostics",
        poses.len(),
        replayed.len(),
        diags.len()
    );
}
