//! Faults of a live rig (DESIGN §2 "degradation, not failure"; issue 7): `hsfm node` fed by
//! `hsfm feed` over DDS, watched by an rclpy peer (`tests/peers/rclpy_peer.py --stream`, PyPI's
//! ROS 2 Kilted wheels) that prints every `/diagnostics` and `/hsfm/cameras` message it gets.
//! Each test asserts that the fault is reported on `/diagnostics` while the node stays up and
//! goes on solving:
//!
//! - the feeder killed (SIGKILL) mid-run: every camera goes WARN (no input), a second feeder
//!   is solved and every camera is OK again;
//! - one camera silent for 5 s: WARN naming it with the seconds since its last input while
//!   the other cameras' frames are still solved, OK again when it resumes;
//! - an oversized message: refused before decoding (`oversized`, topic, size and limit), the
//!   next frame solved.
//!
//! Malformed CDR on an input is tested in `tests/node_interop.rs`. Every test runs inside a
//! private loopback-only network namespace (`tests/common/dds.rs`).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail by panicking"
)]

mod common;

use std::path::{Path, PathBuf};
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

use common::dds::{
    enter_private_netns, lines_of, report, spawn_hsfm, spawn_rclpy_peer, wait_ready, Proc,
};
use common::{record, small_rig4};
use hsfm::body::BodyModel;
use hsfm::msgs::hsfm_msgs::HumanObservations;
use hsfm::msgs::sensor_msgs::Image;
use hsfm::sim::SimConfig;
use serde_json::Value;

const CAMERAS: [&str; 4] = ["cam0", "cam1", "cam2", "cam3"];
const S: i64 = 1_000_000_000;

/// This test's scratch folder, created.
fn dir(test: &str) -> PathBuf {
    common::scratch_dir(Path::new("node_faults").join(test))
}

/// The node, an rclpy peer streaming what it receives, and the peer's stdout lines.
struct Rig {
    dir: PathBuf,
    node: Proc,
    peer: Proc,
    rx: Receiver<String>,
    /// Every `/diagnostics` digest received so far, in order.
    diags: Vec<Value>,
    /// Every `/hsfm/cameras` digest received so far.
    poses: Vec<Value>,
}

impl Rig {
    /// `None` when the peer venv is missing (the test is skipped).
    fn start(test: &str, params: &[&str]) -> Option<Rig> {
        let python = common::peer_python()?;
        let dir = dir(test);
        let mut args = vec![
            "node",
            "--ros-args",
            "-p",
            "cameras:=[cam0,cam1,cam2,cam3]",
            "-p",
            "sync.camera_timeout_s:=0.5",
        ];
        for p in params {
            args.extend(["-p", p]);
        }
        let node = spawn_hsfm(&dir, "hsfm node", &args);
        let mut peer = spawn_rclpy_peer(
            &dir,
            "rclpy peer",
            &python,
            &[
                "listen",
                "--node",
                "/hsfm",
                "--cameras",
                &CAMERAS.join(","),
                "--timeout",
                "120",
                "--stream",
            ],
        );
        let rx = lines_of(&mut peer.child);
        wait_ready(
            &rx,
            "the rclpy peer did not see /hsfm and its outputs",
            &[&node, &peer],
        );
        Some(Rig {
            dir,
            node,
            peer,
            rx,
            diags: Vec::new(),
            poses: Vec::new(),
        })
    }

    fn feed(&self, name: &'static str, bag: &Path) -> Proc {
        spawn_hsfm(
            &self.dir,
            name,
            &[
                "feed",
                bag.to_str().expect("utf-8 path"),
                "--transport",
                "dds",
                "--rate",
                "1.0",
            ],
        )
    }

    /// Reads the peer's lines until `done` holds for a newly received diagnostics message (its
    /// index in `diags`); panics after `timeout` with `what`.
    fn wait_diag(
        &mut self,
        timeout: Duration,
        what: &str,
        others: &[&Proc],
        mut done: impl FnMut(&Rig, &Value) -> bool,
    ) -> usize {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let line = match self.rx.recv_timeout(left) {
                Ok(l) => l,
                Err(_) => {
                    let mut procs = vec![&self.node, &self.peer];
                    procs.extend(others);
                    panic!(
                        "{what}: not seen within {timeout:?}; last diagnostics: {:#}{}",
                        self.diags.last().cloned().unwrap_or(Value::Null),
                        report(&procs)
                    )
                }
            };
            let Some(rest) = line.strip_prefix("MSG ") else {
                continue;
            };
            let Some((topic, json)) = rest.split_once(' ') else {
                continue;
            };
            let v: Value = serde_json::from_str(json).expect("peer digest JSON");
            if topic == "/hsfm/cameras" {
                self.poses.push(v);
                continue;
            }
            if topic != "/diagnostics" {
                continue;
            }
            let ok = done(self, &v);
            self.diags.push(v);
            if ok {
                return self.diags.len() - 1;
            }
        }
    }

    /// SIGTERM: the node must still be up, exit 0 and print its summary.
    fn stop(mut self) -> String {
        assert!(self.node.alive(), "hsfm node died{}", report(&[&self.node]));
        let text = self.node.terminate();
        if let Some(mut stdin) = self.peer.child.stdin.take() {
            use std::io::Write;
            let _ = stdin.write_all(b"stop\n");
        }
        text
    }
}

fn status<'a>(d: &'a Value, name: &str) -> Option<&'a Value> {
    d["status"].as_array()?.iter().find(|s| s["name"] == name)
}

fn camera(d: &Value, cam: &str) -> Option<(u64, String)> {
    let s = status(d, &format!("hsfm: input {cam}"))?;
    Some((s["level"].as_u64()?, s["message"].as_str()?.to_string()))
}

fn solver_value(d: &Value, key: &str) -> Option<String> {
    Some(
        status(d, "hsfm: solver")?["values"][key]
            .as_str()?
            .to_string(),
    )
}

fn frames_solved(d: &Value) -> u64 {
    solver_value(d, "frames_solved")
        .and_then(|n| n.parse().ok())
        .unwrap_or(0)
}

const OK: u64 = 0;
const WARN: u64 = 1;

#[test]
fn a_killed_feeder_is_reported_and_a_second_one_is_solved() {
    if !enter_private_netns("a_killed_feeder_is_reported_and_a_second_one_is_solved") {
        return;
    }
    let d = dir("killed_feeder");
    let first = d.join("first.mcap");
    let second = d.join("second.mcap");
    let start2 = SimConfig::preset("rig4").expect("preset").start_ns + 100 * S;
    let model = BodyModel::open_body().expect("open body");
    record(small_rig4(4.0, 2.0), &model, &first);
    let mut later = small_rig4(3.0, 0.0);
    later.start_ns = start2;
    record(later, &model, &second);
    let started = Instant::now();
    let Some(mut rig) = Rig::start("killed_feeder", &[]) else {
        return;
    };

    let mut feed = rig.feed("hsfm feed (killed)", &first);
    let at = rig.wait_diag(
        Duration::from_secs(40),
        "three frames solved",
        &[&feed],
        |_, d| frames_solved(d) >= 3,
    );
    feed.child.kill().expect("SIGKILL the feeder");
    let _ = feed.child.wait();
    let before = frames_solved(&rig.diags[at]);

    // The dead feeder shows: every camera WARN, naming itself and its seconds without input
    // (the periodic diagnostics, nothing being solved).
    rig.wait_diag(
        Duration::from_secs(15),
        "every camera WARN after the feeder died",
        &[],
        |_, d| {
            CAMERAS.iter().all(|c| {
                camera(d, c).is_some_and(|(level, msg)| {
                    level == WARN && msg.contains(&format!("{c}: no input for"))
                })
            })
        },
    );
    assert!(rig.node.alive(), "hsfm node died{}", report(&[&rig.node]));

    // A second feeder (later stamps): solved, cameras published, every camera OK again.
    let mut feed2 = rig.feed("hsfm feed (second)", &second);
    let poses_before = rig.poses.len();
    let resumed = rig.wait_diag(
        Duration::from_secs(40),
        "frames of the second feeder solved",
        &[&feed2],
        |r, d| {
            // The solver may skip frames (newest wins) while it re-solves the scene.
            frames_solved(d) > before
                && solver_value(d, "stamp_ns")
                    .and_then(|s| s.parse::<i64>().ok())
                    .is_some_and(|s| s >= start2)
                && r.poses[poses_before..].iter().any(|p| {
                    p["stamp_ns"].as_i64().is_some_and(|s| s >= start2)
                        && p["positions"].as_array().map(Vec::len) == Some(4)
                })
        },
    );
    let d = &rig.diags[resumed];
    for c in CAMERAS {
        assert_eq!(
            camera(d, c).map(|(l, _)| l),
            Some(OK),
            "{c} OK again once fed: {d:#}"
        );
    }
    let fed = feed2.wait(Duration::from_secs(30));
    assert!(fed.is_some_and(|s| s.success()), "{}", report(&[&feed2]));
    let text = rig.stop();
    eprintln!(
        "node_faults killed feeder: {:.1} s\n{text}",
        started.elapsed().as_secs_f64()
    );
}

#[test]
fn a_camera_silent_for_5_s_warns_by_name_and_recovers() {
    if !enter_private_netns("a_camera_silent_for_5_s_warns_by_name_and_recovers") {
        return;
    }
    // 8 s at 10 fps, pointmaps at the first frame only; cam2's messages missing from 1.5 s to
    // 6.5 s.
    let d = dir("silent_camera");
    let full = d.join("full.mcap");
    let bag = d.join("cam2_gap.mcap");
    record(
        small_rig4(8.0, 0.0),
        &BodyModel::open_body().expect("open body"),
        &full,
    );
    let mut first_log = None;
    let (w, skipped) = common::copy_bag(&full, &bag, |m| {
        let t0 = *first_log.get_or_insert(m.log_time);
        let t = m.log_time as i64 - t0 as i64;
        let gap = m.topic().starts_with("/cam2/") && (3 * S / 2..13 * S / 2).contains(&t);
        (!gap).then_some(m.log_time)
    });
    w.finish().expect("finish");
    assert!(skipped >= 50, "{skipped} cam2 messages left out");
    let started = Instant::now();
    let Some(mut rig) = Rig::start("silent_camera", &[]) else {
        return;
    };
    let mut feed = rig.feed("hsfm feed", &bag);
    let is_cam2_warn = |d: &Value| {
        camera(d, "cam2").is_some_and(|(level, msg)| {
            level == WARN && msg.contains("cam2: no input for") && msg.contains(" s ")
        })
    };
    let warned = rig.wait_diag(
        Duration::from_secs(40),
        "cam2 WARN during its gap",
        &[&feed],
        |_, d| is_cam2_warn(d),
    );
    let n_warn = frames_solved(&rig.diags[warned]);
    for c in ["cam0", "cam1", "cam3"] {
        assert_eq!(
            camera(&rig.diags[warned], c).map(|(l, _)| l),
            Some(OK),
            "{c} stays OK: {:#}",
            rig.diags[warned]
        );
    }
    // Still solving with the other three while cam2 is silent.
    rig.wait_diag(
        Duration::from_secs(20),
        "frames solved while cam2 is silent",
        &[&feed],
        |_, d| is_cam2_warn(d) && frames_solved(d) >= n_warn + 3,
    );
    // Back to OK after the gap, and frames solved after that.
    let ok = rig.wait_diag(
        Duration::from_secs(30),
        "cam2 OK after its gap",
        &[&feed],
        |_, d| camera(d, "cam2").is_some_and(|(level, _)| level == OK),
    );
    let n_ok = frames_solved(&rig.diags[ok]);
    rig.wait_diag(
        Duration::from_secs(20),
        "frames solved after the gap",
        &[&feed],
        move |_, d| frames_solved(d) > n_ok,
    );
    let fed = feed.wait(Duration::from_secs(30));
    assert!(fed.is_some_and(|s| s.success()), "{}", report(&[&feed]));
    let text = rig.stop();
    eprintln!(
        "node_faults silent camera: {:.1} s\n{text}",
        started.elapsed().as_secs_f64()
    );
}

#[test]
fn an_oversized_message_is_refused_and_the_next_frame_solved() {
    if !enter_private_netns("an_oversized_message_is_refused_and_the_next_frame_solved") {
        return;
    }
    // A 1 s bag, then an image larger than the limit and the keypoints of one more frame.
    let d = dir("oversized");
    let clean = d.join("clean.mcap");
    let bag = d.join("oversized.mcap");
    record(
        small_rig4(1.0, 0.5),
        &BodyModel::open_body().expect("open body"),
        &clean,
    );
    let (mut biggest, mut last_log) = (0usize, 0u64);
    let mut keypoints: std::collections::BTreeMap<i64, Vec<(String, HumanObservations)>> =
        Default::default();
    let (mut w, _) = common::copy_bag(&clean, &bag, |m| {
        if m.topic().starts_with("/cam") {
            biggest = biggest.max(m.data.len());
        }
        if m.topic().ends_with("/keypoints") {
            let k: HumanObservations = m.decode().expect("keypoints");
            keypoints
                .entry(k.header.stamp.as_nanos())
                .or_default()
                .push((m.topic().to_string(), k));
        }
        last_log = last_log.max(m.log_time);
        Some(m.log_time)
    });
    let mut last_keypoints = keypoints.pop_last().map(|(_, v)| v).unwrap_or_default();
    assert_eq!(last_keypoints.len(), 4, "the last frame's keypoints");
    let limit = biggest + 4096;
    let stamp = last_keypoints[0].1.header.stamp.as_nanos() + S;
    let time = hsfm::msgs::builtin_interfaces::Time::from_nanos(stamp).expect("stamp");
    let (width, height) = (320u32, (limit as u32 / 960) + 8);
    let image = Image {
        header: hsfm::msgs::std_msgs::Header {
            stamp: time,
            frame_id: "cam0_optical_frame".into(),
        },
        height,
        width,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: width * 3,
        data: vec![128; (width * height * 3) as usize],
    };
    let t = last_log + S as u64;
    w.write("/cam0/image", &image, t, t).expect("image");
    for (i, (topic, k)) in last_keypoints.iter_mut().enumerate() {
        k.header.stamp = time;
        let t = t + 1_000_000 * (i as u64 + 1);
        w.write(topic, k, t, t).expect("keypoints");
    }
    w.finish().expect("finish");
    let encoded = hsfm::msgs::encode(&image).expect("encode").len();
    assert!(encoded > limit, "{encoded} > {limit}");

    let started = Instant::now();
    let limit_param = format!("limits.max_message_bytes:={limit}");
    let Some(mut rig) = Rig::start("oversized", &[&limit_param]) else {
        return;
    };
    let mut feed = rig.feed("hsfm feed", &bag);
    let mut refused = None;
    rig.wait_diag(
        Duration::from_secs(40),
        "the frame after the oversized image solved",
        &[&feed],
        |_, d| {
            let drops = status(d, "hsfm: inputs dropped");
            if drops.is_some_and(|s| s["values"]["oversized"] == "1") && refused.is_none() {
                refused = drops.cloned();
            }
            solver_value(d, "stamp_ns") == Some(stamp.to_string())
                && solver_value(d, "report").as_deref() == Some("frame")
                && solver_value(d, "state").is_some_and(|s| s != "unsolved")
        },
    );
    let refused = refused.unwrap_or_else(|| {
        panic!(
            "no diagnostics counted the oversized image; last: {:#}",
            rig.diags.last().cloned().unwrap_or(Value::Null)
        )
    });
    let first = refused["values"]["oversized /cam0/image"]
        .as_str()
        .unwrap_or_default()
        .to_string();
    assert!(
        first.contains(&format!("{encoded} bytes"))
            && first.contains(&format!("limits.max_message_bytes = {limit} bytes")),
        "the refusal names the topic, the size and the limit: {refused:#}"
    );
    let fed = feed.wait(Duration::from_secs(30));
    assert!(fed.is_some_and(|s| s.success()), "{}", report(&[&feed]));
    let text = rig.stop();
    assert!(text.contains("oversized 1"), "summary counts it: {text}");
    eprintln!(
        "node_faults oversized: {:.1} s\n{text}",
        started.elapsed().as_secs_f64()
    );
}
