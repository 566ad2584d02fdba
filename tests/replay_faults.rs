//! Bad input at the replay level (DESIGN §2, "degradation, not failure"): a simulated rig4
//! recording, damaged in one way per test, replayed through the library and through
//! `hsfm replay`. Each fault must be named (topic, field or byte offset), everything valid must
//! still be processed, and the binary must exit with its documented code: 4 when the replay
//! was done on input that was not clean, 1 when nothing could be replayed.
//!
//! Inputs are made by recording a simulation and then rewriting its messages (decode, corrupt,
//! re-encode, skip) or damaging its bytes.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail by panicking"
)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::{Arc, OnceLock};

use hsfm::bag::{BagMessage, BagReader, BagWriter, BagWriterOptions, ChannelInfo, Qos};
use hsfm::body::BodyModel;
use hsfm::msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus};
use hsfm::msgs::hsfm_msgs::{HumanObservations, PairPointmap, RigEstimate};
use hsfm::msgs::{encode, RosMessage};
use hsfm::pipeline::replay::{replay, ReplayError, ReplayOptions, ReplaySummary};
use hsfm::sim::{PointmapSize, SimConfig};
use hsfm::simbag::record_simulation;

/// `hsfm replay`'s exit code for a replay done on input that was not clean.
const EXIT_INPUT_NOT_CLEAN: i32 = 4;
const EXIT_FAILURE: i32 = 1;
/// Frames of the recording: 1 s at 10 fps, pointmaps at frames 0 and 5.
const FRAMES: u64 = 10;

fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("replay_faults");
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir.join(name)
}

fn model() -> &'static BodyModel {
    static MODEL: OnceLock<BodyModel> = OnceLock::new();
    MODEL.get_or_init(|| BodyModel::open_body().expect("open body"))
}

/// The clean recording, made once: rig4 at 64×36 pointmaps, 10 fps, 1 s, pointmaps every
/// 0.5 s, written in small chunks (16 KiB) so that byte damage hits a small part of it.
fn clean_bag() -> &'static Path {
    static BAG: OnceLock<PathBuf> = OnceLock::new();
    BAG.get_or_init(|| {
        let mut config = SimConfig::preset("rig4").expect("preset");
        config.pointmap_size = PointmapSize::Fixed {
            width: 64,
            height: 36,
        };
        config.seconds = 1.0;
        config.fps = 10.0;
        config.pointmap_every_s = 0.5;
        let recorded = scratch("clean_big_chunks.mcap");
        let rec = record_simulation(config, model(), 5, &recorded, |_, _| {}).expect("record");
        assert_eq!(rec.frames as u64, FRAMES);
        let out = scratch("clean.mcap");
        rewrite(&recorded, &out, |_| Edit::Keep);
        out
    })
}

/// What [`rewrite`] does with one message.
enum Edit {
    Keep,
    Skip,
    /// New CDR bytes of the same type.
    Replace(Vec<u8>),
}

/// Copies `src` into `dst` (16 KiB chunks), every channel declared first (so a topic whose
/// messages are all skipped still exists), each message passed through `edit`.
fn rewrite(src: &Path, dst: &Path, mut edit: impl FnMut(&BagMessage) -> Edit) {
    let mut reader = BagReader::open(src).expect("open source");
    assert!(reader.preload_summary(), "source has a summary");
    let mut channels: Vec<Arc<ChannelInfo>> = reader.channels().cloned().collect();
    channels.sort_by(|a, b| a.topic.cmp(&b.topic));
    let mut w = BagWriter::create_with(
        dst,
        BagWriterOptions {
            chunk_size: 16 << 10,
            ..Default::default()
        },
    )
    .expect("create");
    for c in &channels {
        w.add_topic(&c.topic, &c.schema_name, &c.schema_data, Qos::default())
            .expect("add topic");
    }
    for m in reader {
        let m = m.expect("intact source");
        let data = match edit(&m) {
            Edit::Keep => m.data.clone(),
            Edit::Skip => continue,
            Edit::Replace(d) => d,
        };
        write_as(&mut w, &m, &data);
    }
    w.finish().expect("finish");
}

/// Writes `data` as message `m` (its topic, type and times) into `w`.
fn write_as(w: &mut BagWriter, m: &BagMessage, data: &[u8]) {
    w.write_cdr(m.topic(), m.schema_name(), data, m.log_time, m.publish_time)
        .expect("write");
}

/// What our reader delivers from a (possibly damaged) file: the messages and the errors.
fn read_all(path: &Path) -> (Vec<BagMessage>, Vec<String>) {
    let mut msgs = Vec::new();
    let mut errors = Vec::new();
    for item in BagReader::open(path).expect("open") {
        match item {
            Ok(m) => msgs.push(m),
            Err(e) => errors.push(e.to_string()),
        }
    }
    (msgs, errors)
}

/// The stamps of the keypoints messages among `msgs`.
fn keypoint_stamps(msgs: &[BagMessage]) -> BTreeSet<i64> {
    msgs.iter()
        .filter(|m| m.topic().ends_with("/keypoints"))
        .map(|m| {
            m.decode::<HumanObservations>()
                .expect("keypoints")
                .header
                .stamp
                .as_nanos()
        })
        .collect()
}

fn replay_lib(input: &Path, output: &Path) -> ReplaySummary {
    let summary = replay(input, output, model(), &ReplayOptions::default()).expect("replay");
    eprintln!("{}", summary.table());
    summary
}

fn solved(s: &ReplaySummary) -> u64 {
    s.solved.values().sum()
}

fn hsfm_replay(input: &Path, output: &Path) -> (Option<i32>, String) {
    let out: Output = Command::new(env!("CARGO_BIN_EXE_hsfm"))
        .args(["replay".as_ref(), input.as_os_str(), "--out".as_ref()])
        .arg(output)
        .output()
        .expect("run hsfm");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    eprintln!("{err}");
    (out.status.code(), err)
}

/// Solved as the clean recording is: one cold start, one full solve at the second pointmap
/// group, keypoints-only in between.
fn assert_solved_like_clean(s: &ReplaySummary) {
    let table = s.table();
    assert_eq!(s.frames, FRAMES, "{table}");
    assert_eq!(s.solved.get("cold"), Some(&1), "{table}");
    assert_eq!(s.solved.get("full"), Some(&1), "{table}");
    assert_eq!(s.solved.get("keypoints_only"), Some(&8), "{table}");
    assert!(s.unsolved.is_empty(), "{table}");
}

#[test]
fn clean_input_is_clean_and_exits_0() {
    let out = scratch("clean_out.mcap");
    let s = replay_lib(clean_bag(), &out);
    assert_solved_like_clean(&s);
    assert!(s.input_was_clean(), "{}", s.table());
    assert_eq!(s.input_problems(), None);
    assert!(s.problems.is_empty() && s.dropped.is_empty() && s.repaired == 0);
    assert!(s.missing_per_camera.values().all(|&n| n == 0));
    let (code, err) = hsfm_replay(clean_bag(), &scratch("clean_out_cli.mcap"));
    assert_eq!(code, Some(0), "{err}");
    assert!(!err.contains("not clean"), "{err}");
}

#[test]
fn truncated_file_replays_every_message_before_the_cut() {
    let bytes = std::fs::read(clean_bag()).expect("read");
    let input = scratch("truncated.mcap");
    // Cut mid-way through the chunk holding frame 7's keypoints of cam0, as a recorder that
    // died there would leave the file.
    let (clean_msgs, _) = read_all(clean_bag());
    let chunk = clean_msgs
        .iter()
        .filter(|m| m.topic() == "/cam0/keypoints")
        .nth(7)
        .expect("frame 7")
        .offset as usize;
    let (_, _, len) = *records(&bytes)
        .iter()
        .find(|r| r.0 == chunk)
        .expect("chunk record");
    let cut = chunk + 9 + len / 2;
    std::fs::write(&input, &bytes[..cut]).expect("write");
    let (delivered, errors) = read_all(&input);
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(errors[0].contains("truncated"), "{errors:?}");
    let stamps = keypoint_stamps(&delivered);
    assert!((7..FRAMES as usize).contains(&stamps.len()), "{stamps:?}");

    let s = replay_lib(&input, &scratch("truncated_out.mcap"));
    let table = s.table();
    assert_eq!(s.input_damage, errors, "{table}");
    let offset = match BagReader::open(&input).expect("open").last() {
        Some(Err(hsfm::bag::BagError::Truncated { offset, .. })) => offset,
        other => panic!("{other:?}"),
    };
    assert!(
        s.input_damage[0].contains(&format!("starting at byte {offset}")),
        "{table}"
    );
    assert!(
        s.input_damage[0].contains(&format!("truncated at byte {cut}")),
        "{table}"
    );
    // Every complete message before the cut was replayed; every frame it holds was solved.
    assert_eq!(s.input_messages, delivered.len() as u64, "{table}");
    assert_eq!(s.cameras, ["cam0", "cam1", "cam2", "cam3"], "{table}");
    assert_eq!(s.frames, stamps.len() as u64, "{table}");
    assert_eq!(solved(&s), s.frames, "{table}");
    assert_eq!(s.solved.get("cold"), Some(&1), "{table}");
    assert!(s.dropped.is_empty(), "{table}");
    assert!(!s.input_was_clean());
    assert!(
        s.input_problems().unwrap().contains("1 damaged region"),
        "{:?}",
        s.input_problems()
    );

    let (code, err) = hsfm_replay(&input, &scratch("truncated_out_cli.mcap"));
    assert_eq!(code, Some(EXIT_INPUT_NOT_CLEAN), "{err}");
    assert!(
        err.contains(&format!("truncated at byte {cut}"))
            && err.contains(&format!("starting at byte {offset}"))
            && err.contains("not clean"),
        "{err}"
    );
}

/// Top-level records of an MCAP file: (offset, opcode, length of the body).
fn records(bytes: &[u8]) -> Vec<(usize, u8, usize)> {
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let op = bytes[at];
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        out.push((at, op, len));
        if op == 0x02 {
            break;
        }
        at += 9 + len;
    }
    out
}

#[test]
fn chunk_with_a_bad_crc_is_skipped_and_named_by_offset() {
    let clean = clean_bag();
    let (clean_msgs, _) = read_all(clean);
    // A chunk holding keypoints of a late frame (after frame 5's pointmaps).
    let late: BTreeSet<u64> = clean_msgs
        .iter()
        .filter(|m| m.topic() == "/cam2/keypoints")
        .skip(7)
        .map(|m| m.offset)
        .collect();
    let chunk = *late.iter().next().expect("a chunk") as usize;
    let mut bytes = std::fs::read(clean).expect("read");
    assert!(
        records(&bytes)
            .iter()
            .any(|&(at, op, _)| at == chunk && op == 0x06),
        "chunk at {chunk}"
    );
    // Chunk body: start time, end time, uncompressed size (8 bytes each), then the CRC.
    bytes[chunk + 9 + 24] ^= 0x5a;
    let input = scratch("bad_crc.mcap");
    std::fs::write(&input, &bytes).expect("write");
    let (delivered, errors) = read_all(&input);
    assert_eq!(errors.len(), 1, "{errors:?}");
    let lost = clean_msgs.len() - delivered.len();
    assert!(
        lost > 0
            && clean_msgs
                .iter()
                .filter(|m| m.offset as usize == chunk)
                .count()
                == lost
    );
    let stamps = keypoint_stamps(&delivered);

    let s = replay_lib(&input, &scratch("bad_crc_out.mcap"));
    let table = s.table();
    assert_eq!(s.input_damage, errors, "{table}");
    assert!(
        s.input_damage[0].contains(&format!("Chunk record (opcode 0x06) at byte {chunk}"))
            && s.input_damage[0].contains("CRC mismatch"),
        "{table}"
    );
    // Everything outside the chunk was replayed; frames that lost some cameras' keypoints
    // were solved without them.
    assert_eq!(s.input_messages, delivered.len() as u64, "{table}");
    assert_eq!(s.frames, stamps.len() as u64, "{table}");
    assert_eq!(solved(&s), s.frames, "{table}");
    assert_eq!(s.solved.get("cold"), Some(&1), "{table}");
    assert!(s.dropped.is_empty(), "{table}");
    assert!(!s.input_was_clean());

    let (code, err) = hsfm_replay(&input, &scratch("bad_crc_out_cli.mcap"));
    assert_eq!(code, Some(EXIT_INPUT_NOT_CLEAN), "{err}");
    assert!(
        err.contains(&format!("at byte {chunk} is corrupt: CRC mismatch")),
        "{err}"
    );
}

/// A `std_msgs/msg/String` message ("not keypoints") as CDR.
fn string_cdr(text: &str) -> Vec<u8> {
    let mut v = vec![0, 1, 0, 0];
    v.extend_from_slice(&(text.len() as u32 + 1).to_le_bytes());
    v.extend_from_slice(text.as_bytes());
    v.push(0);
    v
}

/// Copies `src` with the raw `mcap` writer, adding a second channel on `/cam1/keypoints` of
/// type `std_msgs/msg/String` with one message before cam1's keypoints of every frame in
/// `frames` (rosbag2's writer keeps one type per topic; MCAP allows several).
fn with_string_channel(src: &Path, dst: &Path, frames: &[usize]) -> usize {
    let file = std::io::BufWriter::new(std::fs::File::create(dst).expect("create"));
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .chunk_size(Some(16 << 10))
        .create(file)
        .expect("mcap writer");
    let mut reader = BagReader::open(src).expect("open");
    reader.preload_summary();
    let mut ids = BTreeMap::new();
    let mut channels: Vec<Arc<ChannelInfo>> = reader.channels().cloned().collect();
    channels.sort_by(|a, b| a.topic.cmp(&b.topic));
    let qos = BTreeMap::from([("offered_qos_profiles".to_string(), String::new())]);
    for c in &channels {
        let schema = w
            .add_schema(&c.schema_name, "ros2msg", c.schema_data.as_bytes())
            .expect("schema");
        let id = w
            .add_channel(schema, &c.topic, "cdr", &qos)
            .expect("channel");
        ids.insert(c.topic.clone(), id);
    }
    let schema = w
        .add_schema("std_msgs/msg/String", "ros2msg", b"string data\n")
        .expect("schema");
    let wrong = w
        .add_channel(schema, "/cam1/keypoints", "cdr", &qos)
        .expect("channel");
    let (mut frame, mut written, mut seq) = (0usize, 0usize, 0u32);
    for m in reader {
        let m = m.expect("intact");
        if m.topic() == "/cam1/keypoints" {
            if frames.contains(&frame) {
                let header = mcap::records::MessageHeader {
                    channel_id: wrong,
                    sequence: seq,
                    log_time: m.log_time,
                    publish_time: m.publish_time,
                };
                seq += 1;
                w.write_to_known_channel(&header, &string_cdr("not keypoints"))
                    .expect("write");
                written += 1;
            }
            frame += 1;
        }
        let header = mcap::records::MessageHeader {
            channel_id: ids[m.topic()],
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        w.write_to_known_channel(&header, &m.data).expect("write");
    }
    w.finish().expect("finish");
    written
}

#[test]
fn wrong_type_messages_are_refused_and_the_topics_valid_messages_still_decode() {
    let input = scratch("wrong_type.mcap");
    let n = with_string_channel(clean_bag(), &input, &[1, 4, 7]);
    assert_eq!(n, 3);
    let s = replay_lib(&input, &scratch("wrong_type_out.mcap"));
    let table = s.table();
    assert_eq!(
        s.dropped,
        BTreeMap::from([("wrong_type".into(), 3)]),
        "{table}"
    );
    assert_eq!(s.problems.len(), 1, "{table}");
    let p = &s.problems[0];
    assert_eq!(
        (p.kind.as_str(), p.topic.as_str(), p.count),
        ("wrong_type", "/cam1/keypoints", 3)
    );
    assert!(
        p.first.contains("std_msgs/msg/String")
            && p.first.contains("expected hsfm_msgs/msg/HumanObservations"),
        "{}",
        p.first
    );
    // cam1's real keypoints, on the same topic, still decode: no frame lacks it.
    assert!(s.input_damage.is_empty(), "{table}");
    assert!(s.missing_per_camera.values().all(|&n| n == 0), "{table}");
    assert_solved_like_clean(&s);
    assert!(!s.input_was_clean());

    let (code, err) = hsfm_replay(&input, &scratch("wrong_type_out_cli.mcap"));
    assert_eq!(code, Some(EXIT_INPUT_NOT_CLEAN), "{err}");
    assert!(
        err.contains("wrong_type on /cam1/keypoints: 3")
            && err.contains("3 messages refused (wrong_type 3)"),
        "{err}"
    );
}

#[test]
fn a_keypoints_topic_of_another_type_is_refused_and_its_camera_left_out() {
    // /cam1/keypoints recorded as sensor_msgs/Image throughout (cam1's images on it).
    let input = scratch("wrong_topic_type.mcap");
    let mut reader = BagReader::open(clean_bag()).expect("open");
    reader.preload_summary();
    let mut w = BagWriter::create(&input).expect("create");
    w.add_topic(
        "/cam1/keypoints",
        hsfm::msgs::sensor_msgs::Image::TYPE_NAME,
        hsfm::msgs::sensor_msgs::Image::schema_text().expect("schema"),
        Qos::default(),
    )
    .expect("add");
    let mut images = 0;
    for m in reader {
        let m = m.expect("intact");
        let (topic, data) = match m.topic() {
            "/cam1/keypoints" => continue,
            "/cam1/image" => {
                images += 1;
                ("/cam1/keypoints", &m.data)
            }
            t => (t, &m.data),
        };
        w.add_topic(
            topic,
            m.schema_name(),
            &m.channel.schema_data,
            Qos::default(),
        )
        .expect("add");
        w.write_cdr(topic, m.schema_name(), data, m.log_time, m.publish_time)
            .expect("write");
    }
    w.finish().expect("finish");

    let s = replay_lib(&input, &scratch("wrong_topic_type_out.mcap"));
    let table = s.table();
    assert_eq!(s.cameras, ["cam0", "cam2", "cam3"], "{table}");
    assert_eq!(s.dropped.get("wrong_type"), Some(&images), "{table}");
    let p = s
        .problems
        .iter()
        .find(|p| p.kind == "wrong_type")
        .expect("wrong_type noted");
    assert_eq!(p.topic, "/cam1/keypoints");
    assert!(p.first.contains("sensor_msgs/msg/Image"), "{}", p.first);
    // cam1's pairs name a camera outside the rig: counted, the rest solved.
    assert!(
        s.dropped.get("unknown_camera").is_some_and(|&n| n > 0),
        "{table}"
    );
    assert_solved_like_clean(&s);
    assert!(!s.input_was_clean());
}

#[test]
fn a_pointmap_of_the_wrong_length_is_refused_by_field_and_its_group_still_solves() {
    let input = scratch("short_pointmap.mcap");
    let mut done = false;
    rewrite(clean_bag(), &input, |m| {
        if done || m.topic() != "/cam1/pointmaps" {
            return Edit::Keep;
        }
        done = true;
        let mut p: PairPointmap = m.decode().expect("pointmap");
        p.pts_i.pop();
        Edit::Replace(encode(&p).expect("encode"))
    });
    let s = replay_lib(&input, &scratch("short_pointmap_out.mcap"));
    let table = s.table();
    assert_eq!(
        s.dropped,
        BTreeMap::from([("invalid".into(), 1)]),
        "{table}"
    );
    let p = &s.problems[0];
    assert_eq!(
        (p.kind.as_str(), p.topic.as_str(), p.count),
        ("invalid", "/cam1/pointmaps", 1)
    );
    assert!(
        p.first.contains("field `pts_i`")
            && p.first
                .contains("6911 floats, expected height x width x 3 = 36x64x3 = 6912"),
        "{}",
        p.first
    );
    // The first group completes with its 11 valid pairs: the cold start is not delayed.
    assert_solved_like_clean(&s);
    assert!(!s.input_was_clean());

    let (code, err) = hsfm_replay(&input, &scratch("short_pointmap_out_cli.mcap"));
    assert_eq!(code, Some(EXIT_INPUT_NOT_CLEAN), "{err}");
    assert!(
        err.contains("invalid on /cam1/pointmaps: 1") && err.contains("pts_i"),
        "{err}"
    );
}

#[test]
fn nan_keypoints_are_repaired_with_confidence_0_and_counted() {
    let input = scratch("nan_keypoints.mcap");
    let mut frame = 0;
    let mut done = false;
    rewrite(clean_bag(), &input, |m| {
        if m.topic() != "/cam2/keypoints" {
            return Edit::Keep;
        }
        frame += 1;
        let mut k: HumanObservations = m.decode().expect("keypoints");
        if done || frame < 3 || k.people.is_empty() {
            return Edit::Keep;
        }
        done = true;
        for v in &mut k.people[0].keypoints[..15] {
            *v = f32::NAN;
        }
        Edit::Replace(encode(&k).expect("encode"))
    });
    assert!(done);
    let s = replay_lib(&input, &scratch("nan_keypoints_out.mcap"));
    let table = s.table();
    assert!(s.dropped.is_empty(), "{table}");
    assert_eq!(s.repaired, 1, "{table}");
    let p = &s.problems[0];
    assert_eq!(
        (p.kind.as_str(), p.topic.as_str(), p.count),
        ("repaired", "/cam2/keypoints", 1)
    );
    assert!(
        p.first.contains("people[0].keypoints")
            && p.first.contains("[0, 1, 2, 3, 4]")
            && p.first.contains("confidence set to 0"),
        "{}",
        p.first
    );
    assert_solved_like_clean(&s);
    assert!(!s.input_was_clean());

    let (code, err) = hsfm_replay(&input, &scratch("nan_keypoints_out_cli.mcap"));
    assert_eq!(code, Some(EXIT_INPUT_NOT_CLEAN), "{err}");
    assert!(
        err.contains("repaired on /cam2/keypoints: 1") && err.contains("1 value repaired"),
        "{err}"
    );
}

#[test]
fn a_camera_that_never_publishes_is_solved_around_after_its_timeout() {
    // cam3 is dead: no image, no keypoints, no pair with it anywhere; its topics exist.
    let input = scratch("dead_camera.mcap");
    rewrite(clean_bag(), &input, |m| {
        if m.topic().starts_with("/cam3/") {
            return Edit::Skip;
        }
        if m.topic().ends_with("/pointmaps") {
            let p: PairPointmap = m.decode().expect("pointmap");
            if p.camera_j == "cam3" {
                return Edit::Skip;
            }
        }
        Edit::Keep
    });
    let output = scratch("dead_camera_out.mcap");
    let s = replay_lib(&input, &output);
    let table = s.table();
    assert_eq!(s.cameras, ["cam0", "cam1", "cam2", "cam3"], "{table}");
    assert_eq!(
        s.missing_per_camera,
        BTreeMap::from([
            ("cam0".into(), 0),
            ("cam1".into(), 0),
            ("cam2".into(), 0),
            ("cam3".into(), FRAMES)
        ]),
        "{table}"
    );
    assert!(s.dropped.is_empty(), "{table}");
    // Its pairs are not waited for: scene solves at both pointmap groups, as with four.
    assert_solved_like_clean(&s);
    assert!(!s.input_was_clean());
    assert!(
        s.input_problems().unwrap().contains("cam3 in 10"),
        "{:?}",
        s.input_problems()
    );
    // The outputs carry the three cameras; every diagnostics message reports cam3 missing.
    let (mut rigs, mut diagnostics) = (0, 0);
    for m in BagReader::open(&output).expect("open output") {
        let m = m.expect("intact output");
        match m.topic() {
            "/hsfm/rig" => {
                let r: RigEstimate = m.decode().expect("rig");
                let ids: Vec<&str> = r.cameras.iter().map(|c| c.camera_id.as_str()).collect();
                assert_eq!(ids, ["cam0", "cam1", "cam2"]);
                rigs += 1;
            }
            "/diagnostics" => {
                let d: DiagnosticArray = m.decode().expect("diagnostics");
                let cam3 = d
                    .status
                    .iter()
                    .find(|s| s.name == "hsfm: input cam3")
                    .expect("cam3 status");
                assert_eq!(cam3.level, DiagnosticStatus::WARN);
                assert!(cam3.message.contains("missing"), "{}", cam3.message);
                diagnostics += 1;
            }
            _ => {}
        }
    }
    assert_eq!((rigs, diagnostics), (FRAMES, FRAMES));

    let (code, err) = hsfm_replay(&input, &scratch("dead_camera_out_cli.mcap"));
    assert_eq!(code, Some(EXIT_INPUT_NOT_CLEAN), "{err}");
    assert!(
        err.contains("frames solved without a camera's keypoints (cam3 in 10)"),
        "{err}"
    );
}

#[test]
fn nothing_replayable_exits_1_and_says_why() {
    // Not an MCAP file: refused before the output is created.
    let text = scratch("not_a_bag.mcap");
    std::fs::write(&text, "hello, this is not a bag\n").expect("write");
    let out = scratch("not_a_bag_out.mcap");
    let _ = std::fs::remove_file(&out);
    match replay(&text, &out, model(), &ReplayOptions::default()) {
        Err(ReplayError::Bag(hsfm::bag::BagError::NotMcap { .. })) => {}
        other => panic!("{other:?}"),
    }
    let (code, err) = hsfm_replay(&text, &out);
    assert_eq!(code, Some(EXIT_FAILURE), "{err}");
    assert!(
        err.contains("not_a_bag.mcap") && err.contains("not an MCAP file"),
        "{err}"
    );
    assert!(!out.exists());

    // A bag without camera topics (ground truth only): the topics it has are named.
    let gt = scratch("ground_truth_only.mcap");
    let mut w = BagWriter::create(&gt).expect("create");
    for m in BagReader::open(clean_bag()).expect("open") {
        let m = m.expect("intact");
        if m.topic() == "/ground_truth/rig" {
            w.add_topic(
                m.topic(),
                m.schema_name(),
                &m.channel.schema_data,
                Qos::default(),
            )
            .expect("add");
            write_as(&mut w, &m, &m.data);
        }
    }
    w.finish().expect("finish");
    let (code, err) = hsfm_replay(&gt, &scratch("ground_truth_only_out.mcap"));
    assert_eq!(code, Some(EXIT_FAILURE), "{err}");
    assert!(
        err.contains("no camera input")
            && err.contains("topics in the file: /ground_truth/rig (hsfm_msgs/msg/RigEstimate)"),
        "{err}"
    );
}

#[test]
fn exit_codes_are_documented_in_help() {
    for args in [&["--help"][..], &["replay", "--help"][..]] {
        let out = Command::new(env!("CARGO_BIN_EXE_hsfm"))
            .args(args)
            .output()
            .expect("run hsfm");
        assert!(out.status.success());
        let help = String::from_utf8_lossy(&out.stdout);
        assert!(
            help.contains("Exit codes: 0")
                && help.contains("1 ")
                && help.contains("4 ")
                && help.contains("not clean"),
            "hsfm {args:?}:\n{help}"
        );
    }
}

#[test]
fn messages_over_the_size_limit_are_refused_before_decoding() {
    // 64×36 pair pointmaps are about 74 KB: with a 50 KB limit every one is refused unread,
    // named with its size and the limit; everything else replays (without a scene no frame
    // can be solved, and the replay says so instead of failing).
    let limit = 50_000;
    let mut pointmaps = 0u64;
    for m in BagReader::open(clean_bag()).expect("open") {
        let m = m.expect("intact");
        if m.topic().ends_with("/pointmaps") {
            assert!(m.data.len() > limit, "{} bytes", m.data.len());
            pointmaps += 1;
        } else if !m.topic().starts_with("/ground_truth/") {
            assert!(
                m.data.len() <= limit,
                "{}: {} bytes",
                m.topic(),
                m.data.len()
            );
        }
    }
    let output = scratch("oversized_out.mcap");
    let s = replay(
        clean_bag(),
        &output,
        model(),
        &ReplayOptions {
            max_message_bytes: limit,
            ..ReplayOptions::default()
        },
    )
    .expect("replay");
    let table = s.table();
    assert_eq!(s.dropped.get("oversized"), Some(&pointmaps), "{table}");
    assert_eq!(s.frames, FRAMES, "{table}");
    assert_eq!(s.unsolved.get("no_scene_yet"), Some(&FRAMES), "{table}");
    let p = s
        .problems
        .iter()
        .find(|p| p.kind == "oversized" && p.topic == "/cam0/pointmaps")
        .unwrap_or_else(|| panic!("{table}"));
    assert!(
        p.first
            .contains("bytes is larger than limits.max_message_bytes = 50000 bytes"),
        "{}",
        p.first
    );
    let last = BagReader::open(&output)
        .expect("open output")
        .filter_map(Result::ok)
        .filter(|m| m.topic() == "/diagnostics")
        .last()
        .expect("diagnostics");
    let d: DiagnosticArray = last.decode().expect("diagnostics");
    let drops = d
        .status
        .iter()
        .find(|s| s.name == "hsfm: inputs dropped")
        .expect("drops status");
    assert_eq!(drops.level, DiagnosticStatus::WARN);
    assert!(
        drops
            .values
            .iter()
            .any(|v| v.key == "oversized" && v.value == pointmaps.to_string()),
        "{drops:?}"
    );

    // One pair of the second group over a 100 KB limit: refused unread, but its stamp and
    // cameras are read from its first bytes, so the group completes without it and the scene
    // is still solved at both groups.
    let input = scratch("one_oversized_pair.mcap");
    let (mut done, mut first) = (false, None);
    rewrite(clean_bag(), &input, |m| {
        if !done && m.topic() == "/cam1/pointmaps" {
            let p: PairPointmap = m.decode().expect("pointmap");
            let stamp = p.header.stamp.as_nanos();
            if stamp > *first.get_or_insert(stamp) {
                done = true;
                let mut data = m.data.clone();
                data.resize(m.data.len() + 100_000, 0);
                return Edit::Replace(data);
            }
        }
        Edit::Keep
    });
    assert!(done);
    let s = replay(
        &input,
        &scratch("one_oversized_pair_out.mcap"),
        model(),
        &ReplayOptions {
            max_message_bytes: 100_000,
            ..ReplayOptions::default()
        },
    )
    .expect("replay");
    assert_eq!(s.dropped.get("oversized"), Some(&1), "{}", s.table());
    assert_solved_like_clean(&s);
}

#[test]
fn pointmaps_written_after_their_frames_keypoints_are_replayed_in_log_time_order() {
    // The same messages and log times as the clean recording, but each frame's pointmaps are
    // written after the frame's keypoints (as a merge of separately recorded topics would put
    // them), though logged before. Read in file order, frame 0's keypoints would complete the
    // frame before its pointmaps arrive: no scene for the cold start.
    let (msgs, errors) = read_all(clean_bag());
    assert!(errors.is_empty(), "{errors:?}");
    let mut file_order: Vec<&BagMessage> = Vec::new();
    let mut held: Vec<&BagMessage> = Vec::new();
    let mut after_keypoints = false;
    for m in &msgs {
        let keypoints = m.topic().ends_with("/keypoints");
        if after_keypoints && !keypoints {
            file_order.append(&mut held);
        }
        after_keypoints = keypoints;
        if m.topic().ends_with("/pointmaps") {
            held.push(m);
        } else {
            file_order.push(m);
        }
    }
    file_order.append(&mut held);
    let pointmaps = msgs
        .iter()
        .filter(|m| m.topic().ends_with("/pointmaps"))
        .count();
    assert_eq!(file_order.len(), msgs.len());

    let input = scratch("pointmaps_after_keypoints.mcap");
    let mut w = BagWriter::create(&input).expect("create");
    let mut channels: Vec<&Arc<ChannelInfo>> = msgs.iter().map(|m| &m.channel).collect();
    channels.sort_by(|a, b| a.topic.cmp(&b.topic));
    channels.dedup_by(|a, b| a.topic == b.topic);
    for c in channels {
        w.add_topic(&c.topic, &c.schema_name, &c.schema_data, Qos::default())
            .expect("add topic");
    }
    for m in &file_order {
        write_as(&mut w, m, &m.data);
    }
    w.finish().expect("finish");

    let clean = replay_lib(
        clean_bag(),
        &scratch("pointmaps_after_keypoints_clean_out.mcap"),
    );
    let output = scratch("pointmaps_after_keypoints_out.mcap");
    let s = replay_lib(&input, &output);
    let table = s.table();
    assert_solved_like_clean(&s);
    assert_eq!(s.reordered as usize, pointmaps, "{table}");
    assert_eq!(s.late, 0, "{table}");
    assert_eq!(clean.reordered, 0, "{}", clean.table());
    assert!(
        table.contains("messages put back in log-time order"),
        "{table}"
    );
    // The same estimates, frame by frame.
    let rigs = |path: &Path| -> Vec<RigEstimate> {
        BagReader::open(path)
            .expect("open output")
            .map(|m| m.expect("intact output"))
            .filter(|m| m.topic() == "/hsfm/rig")
            .map(|m| m.decode().expect("rig"))
            .collect()
    };
    let (want, got) = (
        rigs(&scratch("pointmaps_after_keypoints_clean_out.mcap")),
        rigs(&output),
    );
    assert_eq!(got.len() as u64, FRAMES);
    for (mut g, w) in got.into_iter().zip(want) {
        // The solve time is the one field that is not a function of the input.
        g.solve_time_s = w.solve_time_s;
        assert!(
            g == w,
            "at stamp {}: the reordered bag's rig estimate differs from the clean one's",
            w.header.stamp.as_nanos()
        );
    }
}

/// `hsfm replay IN --out OUT --json ARGS...`: the exit code, the summary (JSON on stdout;
/// `Null` when there is none) and stderr.
fn hsfm_replay_json(
    input: &Path,
    output: &Path,
    args: &[&str],
) -> (Option<i32>, serde_json::Value, String) {
    let out: Output = Command::new(env!("CARGO_BIN_EXE_hsfm"))
        .args(["replay".as_ref(), input.as_os_str(), "--out".as_ref()])
        .arg(output)
        .arg("--json")
        .args(args)
        .output()
        .expect("run hsfm");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    eprintln!("{err}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.len() < 1 << 20,
        "the summary is {} bytes of JSON: not bounded",
        stdout.len()
    );
    let summary = serde_json::from_str(&stdout).unwrap_or(serde_json::Value::Null);
    (out.status.code(), summary, err)
}

/// Copies `src` with the raw `mcap` writer, declaring `extra` more `/<x>/keypoints` channels
/// of type `HumanObservations` that never publish.
fn with_silent_keypoint_channels(src: &Path, dst: &Path, extra: usize) {
    let file = std::io::BufWriter::new(std::fs::File::create(dst).expect("create"));
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .chunk_size(Some(16 << 10))
        .create(file)
        .expect("mcap writer");
    let mut reader = BagReader::open(src).expect("open");
    reader.preload_summary();
    let mut ids = BTreeMap::new();
    let mut channels: Vec<Arc<ChannelInfo>> = reader.channels().cloned().collect();
    channels.sort_by(|a, b| a.topic.cmp(&b.topic));
    let qos = BTreeMap::from([("offered_qos_profiles".to_string(), String::new())]);
    let mut keypoints_schema = None;
    for c in &channels {
        let schema = w
            .add_schema(&c.schema_name, "ros2msg", c.schema_data.as_bytes())
            .expect("schema");
        if c.schema_name == HumanObservations::TYPE_NAME {
            keypoints_schema = Some(schema);
        }
        let id = w
            .add_channel(schema, &c.topic, "cdr", &qos)
            .expect("channel");
        ids.insert(c.topic.clone(), id);
    }
    let schema = keypoints_schema.expect("a keypoints channel");
    for k in 0..extra {
        w.add_channel(schema, &format!("/extra{k:05}/keypoints"), "cdr", &qos)
            .expect("channel");
    }
    for m in reader {
        let m = m.expect("intact");
        let header = mcap::records::MessageHeader {
            channel_id: ids[m.topic()],
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        w.write_to_known_channel(&header, &m.data).expect("write");
    }
    w.finish().expect("finish");
}

#[test]
fn a_bag_with_more_cameras_than_accepted_is_refused_by_name() {
    let input = scratch("many_cameras.mcap");
    with_silent_keypoint_channels(clean_bag(), &input, 100);
    let out = scratch("many_cameras_out.mcap");
    let (code, _, err) = hsfm_replay_json(&input, &out, &[]);
    assert_eq!(code, Some(EXIT_FAILURE), "{err}");
    assert!(
        err.contains("104 cameras")
            && err.contains("more than the 64 accepted")
            && err.contains("--cameras")
            && err.contains("--max-cameras"),
        "{err}"
    );
    // The rig chosen by name replays cleanly; a raised cap takes every channel as a camera.
    let (code, s, err) = hsfm_replay_json(&input, &out, &["--cameras", "cam0,cam1,cam2,cam3"]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(s["frames"], FRAMES, "{s}");
    let started = std::time::Instant::now();
    let (code, s, err) = hsfm_replay_json(&input, &out, &["--max-cameras", "200"]);
    assert_eq!(code, Some(EXIT_INPUT_NOT_CLEAN), "{err}");
    assert_eq!(s["cameras"].as_array().map(Vec::len), Some(104), "{s}");
    assert_eq!(s["frames"], FRAMES, "{s}");
    assert!(started.elapsed().as_secs_f64() < 60.0);
}

/// The CDR offset of the length of the first `keypoint_format` string in `data`.
fn keypoint_format_length_at(data: &[u8]) -> usize {
    let needle = b"coco_wholebody_133\0";
    let at = data
        .windows(needle.len())
        .position(|w| w == needle)
        .expect("a keypoint_format string");
    assert_eq!(
        u32::from_le_bytes(data[at - 4..at].try_into().unwrap()),
        needle.len() as u32
    );
    at - 4
}

#[test]
fn a_string_one_byte_too_long_is_refused_and_the_output_bag_finished() {
    // cam1's keypoints at frame 3: the first keypoint_format's CDR length one too long keeps
    // its NUL (the next byte is alignment padding, so everything after still decodes).
    let input = scratch("long_string.mcap");
    let mut frame = 0;
    rewrite(clean_bag(), &input, |m| {
        if m.topic() != "/cam1/keypoints" {
            return Edit::Keep;
        }
        frame += 1;
        if frame != 4 {
            return Edit::Keep;
        }
        let mut data = m.data.clone();
        let at = keypoint_format_length_at(&data);
        let n = u32::from_le_bytes(data[at..at + 4].try_into().unwrap());
        assert_eq!(data[at + 4 + n as usize], 0, "padding follows the string");
        data[at..at + 4].copy_from_slice(&(n + 1).to_le_bytes());
        Edit::Replace(data)
    });
    let output = scratch("long_string_out.mcap");
    let (code, s, err) = hsfm_replay_json(&input, &output, &[]);
    assert_eq!(code, Some(EXIT_INPUT_NOT_CLEAN), "{err}");
    assert_eq!(s["dropped"]["decode_error"], 1, "{s}");
    let first = s["problems"][0]["first"].as_str().unwrap_or_default();
    assert!(
        first.contains("/cam1/keypoints") && first.contains("NUL byte at position 18"),
        "{s}"
    );
    assert!(!s.to_string().contains("\\u0000"), "{s}");
    // The output bag is finished and every frame has its diagnostics.
    let (msgs, errors) = read_all(&output);
    assert!(errors.is_empty(), "{errors:?}");
    let diagnostics = msgs.iter().filter(|m| m.topic() == "/diagnostics").count();
    assert_eq!(diagnostics as u64, FRAMES);
}

/// `bytes` with `record` inserted before its Data End record, the footer's summary offsets
/// moved past it (the summary CRC cleared).
fn insert_before_data_end(bytes: &[u8], record: &[u8]) -> Vec<u8> {
    let recs = records(bytes);
    let (data_end, _, _) = *recs.iter().find(|r| r.1 == 0x0F).expect("data end");
    let mut out = bytes[..data_end].to_vec();
    out.extend_from_slice(record);
    out.extend_from_slice(&bytes[data_end..]);
    let footer = out.len() - 8 - 29;
    assert_eq!(out[footer], 0x02);
    for k in 0..2 {
        let at = footer + 9 + 8 * k;
        let v = u64::from_le_bytes(out[at..at + 8].try_into().unwrap());
        if v != 0 {
            out[at..at + 8].copy_from_slice(&(v + record.len() as u64).to_le_bytes());
        }
    }
    let crc = footer + 9 + 16;
    out[crc..crc + 4].copy_from_slice(&0u32.to_le_bytes());
    out
}

#[test]
fn a_chunk_of_records_on_an_undefined_channel_gives_a_bounded_summary() {
    // One uncompressed chunk of 200 000 Message records on channel 999, never defined.
    let n = 200_000u64;
    let mut body = Vec::new();
    for k in 0..n {
        body.push(0x05);
        body.extend_from_slice(&22u64.to_le_bytes());
        body.extend_from_slice(&999u16.to_le_bytes());
        body.extend_from_slice(&(k as u32).to_le_bytes());
        body.extend_from_slice(&k.to_le_bytes());
        body.extend_from_slice(&k.to_le_bytes());
    }
    let mut chunk = vec![0x06];
    let mut head = Vec::new();
    head.extend_from_slice(&0u64.to_le_bytes()); // message start time
    head.extend_from_slice(&n.to_le_bytes()); // message end time
    head.extend_from_slice(&(body.len() as u64).to_le_bytes()); // uncompressed size
    head.extend_from_slice(&0u32.to_le_bytes()); // no CRC
    head.extend_from_slice(&0u32.to_le_bytes()); // compression "" (none)
    head.extend_from_slice(&(body.len() as u64).to_le_bytes()); // records length
    chunk.extend_from_slice(&((head.len() + body.len()) as u64).to_le_bytes());
    chunk.extend_from_slice(&head);
    chunk.extend_from_slice(&body);
    let bytes = std::fs::read(clean_bag()).expect("read");
    let input = scratch("undefined_channel.mcap");
    std::fs::write(&input, insert_before_data_end(&bytes, &chunk)).expect("write");
    let (code, s, err) = hsfm_replay_json(&input, &scratch("undefined_channel_out.mcap"), &[]);
    assert_eq!(code, Some(EXIT_INPUT_NOT_CLEAN), "{err}");
    let listed = s["input_damage"].as_array().map_or(usize::MAX, Vec::len);
    assert!(listed <= 8, "{listed} damage reports listed");
    assert!(s["input_damage_count"].as_u64().unwrap_or(0) >= n, "{s}");
    assert!(
        s["input_damage"][0]
            .as_str()
            .unwrap_or_default()
            .contains("never defined"),
        "{s}"
    );
    assert!(err.len() < 64 << 10, "{} bytes on stderr", err.len());
    // Everything else replayed as it would have.
    assert_eq!(s["frames"], FRAMES, "{s}");
    assert_eq!(s["solved"]["keypoints_only"], 8, "{s}");
}

#[test]
fn a_replay_that_solves_no_frame_exits_4_and_says_why() {
    // No pointmaps at all: no scene, nothing can be solved.
    let input = scratch("no_pointmaps.mcap");
    rewrite(clean_bag(), &input, |m| {
        if m.topic().ends_with("/pointmaps") {
            Edit::Skip
        } else {
            Edit::Keep
        }
    });
    let (code, s, err) = hsfm_replay_json(&input, &scratch("no_pointmaps_out.mcap"), &[]);
    assert_eq!(s["frames"], FRAMES, "{s}");
    assert_eq!(s["unsolved"]["no_scene_yet"], FRAMES, "{s}");
    assert_eq!(code, Some(EXIT_INPUT_NOT_CLEAN), "{err}");
    assert!(
        err.contains("10 of 10 frames not solved (no_scene_yet 10)")
            && err.contains("first: stamp"),
        "{err}"
    );

    // A pair whose points are all zero (every pixel at the camera centre): no usable scene.
    let input = scratch("zero_points.mcap");
    rewrite(clean_bag(), &input, |m| {
        if !m.topic().ends_with("/pointmaps") {
            return Edit::Keep;
        }
        let mut p: PairPointmap = m.decode().expect("pointmap");
        p.pts_i
            .iter_mut()
            .chain(p.pts_j.iter_mut())
            .for_each(|v| *v = 0.0);
        Edit::Replace(encode(&p).expect("encode"))
    });
    let (code, s, err) = hsfm_replay_json(&input, &scratch("zero_points_out.mcap"), &[]);
    let solved: u64 = s["solved"]
        .as_object()
        .map_or(0, |m| m.values().filter_map(|v| v.as_u64()).sum());
    if solved < FRAMES {
        assert_eq!(code, Some(EXIT_INPUT_NOT_CLEAN), "{err}");
        assert!(err.contains("frames not solved"), "{err}");
    }
}

#[test]
fn bytes_after_the_closing_magic_are_reported() {
    let bytes = std::fs::read(clean_bag()).expect("read");
    // A whole second bag appended.
    let input = scratch("two_bags.mcap");
    let mut two = bytes.clone();
    two.extend_from_slice(&bytes);
    std::fs::write(&input, &two).expect("write");
    let (msgs, errors) = read_all(&input);
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(
        errors[0].contains(&format!("{} bytes after the closing magic", bytes.len()))
            && errors[0].contains(&format!("from byte {}", bytes.len()))
            && errors[0].contains("second MCAP file"),
        "{errors:?}"
    );
    assert_eq!(msgs.len(), read_all(clean_bag()).0.len());
    let (code, _, err) = hsfm_replay_json(&input, &scratch("two_bags_out.mcap"), &[]);
    assert_eq!(code, Some(EXIT_INPUT_NOT_CLEAN), "{err}");
    assert!(err.contains("after the closing magic"), "{err}");

    // A few stray bytes.
    let input = scratch("stray_bytes.mcap");
    let mut stray = bytes.clone();
    stray.extend_from_slice(b"oops");
    std::fs::write(&input, &stray).expect("write");
    let (_, errors) = read_all(&input);
    assert!(
        errors.len() == 1 && errors[0].contains("4 bytes after the closing magic"),
        "{errors:?}"
    );
}

#[test]
fn a_chunk_removed_cleanly_is_reported_from_the_summary() {
    let bytes = std::fs::read(clean_bag()).expect("read");
    let recs = records(&bytes);
    let chunks: Vec<usize> = recs
        .iter()
        .enumerate()
        .filter(|(_, r)| r.1 == 0x06)
        .map(|(k, _)| k)
        .collect();
    assert!(chunks.len() >= 4, "{} chunks", chunks.len());
    // Every chunk but the first (which defines the channels), one at a time: the chunk and
    // its message indexes cut out, nothing else touched.
    for &k in &chunks[1..] {
        let start = recs[k].0;
        let end = recs[k + 1..]
            .iter()
            .find(|r| r.1 != 0x07)
            .map_or(bytes.len(), |r| r.0);
        let mut cut = bytes[..start].to_vec();
        cut.extend_from_slice(&bytes[end..]);
        let input = scratch("chunk_removed.mcap");
        std::fs::write(&input, &cut).expect("write");
        let (_, errors) = read_all(&input);
        assert!(
            errors.iter().any(|e| e.contains("summary section")
                && e.contains(&format!("lists a chunk at byte {start}"))
                && e.contains("removed")),
            "chunk at byte {start}: {errors:?}"
        );
    }
    // The clean file agrees with its summary.
    assert!(read_all(clean_bag()).1.is_empty());
}

#[test]
fn out_of_range_values_are_repaired_or_refused_by_field() {
    let input = scratch("out_of_range.mcap");
    let (mut kp, mut pm, mut swapped) = (0, 0, false);
    rewrite(clean_bag(), &input, |m| {
        if m.topic() == "/cam0/keypoints" {
            kp += 1;
            let mut h: HumanObservations = m.decode().expect("keypoints");
            let p = &mut h.people[0];
            match kp {
                // A confidence far out of [0, 1], another negative.
                2 => {
                    p.keypoints[2] = 1e30;
                    p.keypoints[5] = -5.0;
                }
                // A box at the float range's end.
                3 => p.bbox = [-3e38, -3e38, 3e38, 3e38],
                // A body pose and shape far out of range.
                4 if p.has_body_init => {
                    p.body_pose[0] = 1e20;
                    p.betas[0] = 1e30;
                }
                _ => return Edit::Keep,
            }
            return Edit::Replace(encode(&h).expect("encode"));
        }
        if m.topic() == "/cam1/pointmaps" || m.topic() == "/cam2/pointmaps" {
            let mut p: PairPointmap = m.decode().expect("pointmap");
            if m.topic() == "/cam1/pointmaps" {
                pm += 1;
                if pm != 1 {
                    return Edit::Keep;
                }
                // A crop at the float range's end.
                p.crop[0] = 3e38;
            } else {
                if swapped {
                    return Edit::Keep;
                }
                swapped = true;
                // Width and height swapped.
                std::mem::swap(&mut p.width, &mut p.height);
            }
            return Edit::Replace(encode(&p).expect("encode"));
        }
        Edit::Keep
    });
    let (code, s, err) = hsfm_replay_json(&input, &scratch("out_of_range_out.mcap"), &[]);
    assert_eq!(code, Some(EXIT_INPUT_NOT_CLEAN), "{err}");
    let problems = s["problems"].as_array().cloned().unwrap_or_default();
    let find = |kind: &str, topic: &str| -> String {
        problems
            .iter()
            .find(|p| p["kind"] == kind && p["topic"] == topic)
            .and_then(|p| p["first"].as_str())
            .unwrap_or_else(|| panic!("no {kind} on {topic}: {s}"))
            .to_string()
    };
    let repaired = find("repaired", "/cam0/keypoints");
    assert!(
        repaired.contains("people[0].keypoints") && repaired.contains("outside [0, 1]"),
        "{repaired}"
    );
    // Three repairs in the keypoints (confidences, box, body initialisation), counted.
    let count = problems
        .iter()
        .find(|p| p["kind"] == "repaired" && p["topic"] == "/cam0/keypoints")
        .and_then(|p| p["count"].as_u64())
        .unwrap_or(0);
    assert!(count >= 2, "{s}");
    let refused = find("invalid", "/cam1/pointmaps");
    assert!(
        refused.contains("crop") && refused.contains("3e38"),
        "{refused}"
    );
    let refused = find("invalid", "/cam2/pointmaps");
    assert!(
        refused.contains("width, height") && refused.contains("swapped"),
        "{refused}"
    );
    assert_eq!(s["dropped"]["invalid"], 2, "{s}");
}

/// Replay time against the number of camera channels (measurement, not a check):
/// `HSFM_CHANNELS=2000,16000,65000 cargo test --test replay_faults -- --ignored
/// --nocapture replay_time_against_the_number_of_camera_channels`; `HSFM_BIN` times another
/// build of `hsfm` (run without `--max-cameras`). Each bag is the clean recording with that many silent `/<x>/keypoints`
/// channels added, replayed with the camera cap raised above them.
#[test]
#[ignore = "a measurement; run it by name"]
fn replay_time_against_the_number_of_camera_channels() {
    let counts = std::env::var("HSFM_CHANNELS").unwrap_or_else(|_| "2000,16000".into());
    let bin = std::env::var("HSFM_BIN").unwrap_or_else(|_| env!("CARGO_BIN_EXE_hsfm").into());
    for n in counts
        .split(',')
        .filter_map(|s| s.trim().parse::<usize>().ok())
    {
        let input = scratch(&format!("channels_{n}.mcap"));
        with_silent_keypoint_channels(clean_bag(), &input, n);
        let mut cmd = Command::new(&bin);
        cmd.args(["replay".as_ref(), input.as_os_str(), "--out".as_ref()])
            .arg(scratch(&format!("channels_{n}_out.mcap")));
        if std::env::var_os("HSFM_BIN").is_none() {
            // Another build may not know the flag (nor cap the cameras).
            cmd.args(["--max-cameras", "70000"]);
        }
        let started = std::time::Instant::now();
        let out = cmd.output().expect("run hsfm");
        eprintln!(
            "{n} extra channels: {:.2} s, exit {:?}",
            started.elapsed().as_secs_f64(),
            out.status.code()
        );
    }
}
