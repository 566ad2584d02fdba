//! Bag round trips and damaged files.

use std::collections::BTreeMap;
use std::io::Cursor;

use super::*;
use crate::msgs::{
    builtin_interfaces::Time, decode, diagnostic_msgs, encode, geometry_msgs, hsfm_msgs,
    sensor_msgs, std_msgs::Header, tf2_msgs, RosMessage,
};

fn header(i: u32) -> Header {
    Header {
        stamp: Time {
            sec: 1_700_000_000 + i as i32,
            nanosec: i * 1000,
        },
        frame_id: format!("cam{}_optical", i % 3),
    }
}

fn pointmap(i: u32) -> hsfm_msgs::PairPointmap {
    let (w, h) = (8u32, 5u32);
    let n = (w * h) as usize;
    hsfm_msgs::PairPointmap {
        header: header(i),
        camera_i: "cam0".into(),
        camera_j: "cam1".into(),
        width: w,
        height: h,
        crop: [0.5, 0.5, 0.0, 1.0],
        // Pseudo-random, poorly compressible values.
        pts_i: (0..n * 3)
            .map(|k| (((k as u32).wrapping_mul(2_654_435_761) ^ i) % 10_007) as f32 / 97.0)
            .collect(),
        pts_j: (0..n * 3)
            .map(|k| (((k as u32).wrapping_mul(40_503) ^ i) % 9_973) as f32 / 13.0)
            .collect(),
        conf_i: vec![1.5; n],
        conf_j: vec![2.0 + i as f32; n],
    }
}

fn keypoints(i: u32) -> hsfm_msgs::HumanObservations {
    hsfm_msgs::HumanObservations {
        header: header(i),
        camera_id: format!("cam{}", i % 3),
        width: 640,
        height: 360,
        people: vec![hsfm_msgs::PersonObservation {
            person_id: i,
            bbox: [1.0, 2.0, 3.0, 4.0],
            score: 0.75,
            keypoint_format: "coco_17".into(),
            keypoints: (0..51).map(|k| k as f32 + i as f32).collect(),
            ..Default::default()
        }],
    }
}

/// A bag with `n` rounds of messages on four topics of different types; returns the bytes and
/// the (topic, type, log time, CDR) list written.
/// (topic, type name, log time, CDR bytes) of one written message.
type Written = (String, &'static str, u64, Vec<u8>);

fn write_bag(n: u32, chunk_size: u64) -> (Vec<u8>, Vec<Written>) {
    let opts = BagWriterOptions {
        chunk_size,
        ..Default::default()
    };
    let mut w = BagWriter::with_options(Cursor::new(Vec::new()), "mem", "mem.mcap", opts).unwrap();
    w.add_typed_topic::<diagnostic_msgs::DiagnosticArray>(
        "/diagnostics",
        Qos {
            depth: 100,
            durability: Durability::TransientLocal,
            ..Qos::default()
        },
    )
    .unwrap();
    let mut written = Vec::new();
    for i in 0..n {
        let t = 1_000_000_000 * u64::from(i) + 17;
        let kp = keypoints(i);
        let pm = pointmap(i);
        let tf = tf2_msgs::TFMessage {
            transforms: vec![geometry_msgs::TransformStamped {
                header: header(i),
                child_frame_id: "body_1".into(),
                ..Default::default()
            }],
        };
        let diag = diagnostic_msgs::DiagnosticArray {
            header: header(i),
            status: vec![diagnostic_msgs::DiagnosticStatus {
                level: diagnostic_msgs::DiagnosticStatus::WARN,
                name: "hsfm".into(),
                message: format!("frame {i}"),
                ..Default::default()
            }],
        };
        // write() adds topics on first use; later rounds use write_cdr.
        let all: [(&str, &'static str, Vec<u8>); 4] = [
            (
                "/cam0/keypoints",
                hsfm_msgs::HumanObservations::TYPE_NAME,
                encode(&kp).unwrap(),
            ),
            (
                "/cam0/pointmaps",
                hsfm_msgs::PairPointmap::TYPE_NAME,
                encode(&pm).unwrap(),
            ),
            ("/tf", tf2_msgs::TFMessage::TYPE_NAME, encode(&tf).unwrap()),
            (
                "/diagnostics",
                diagnostic_msgs::DiagnosticArray::TYPE_NAME,
                encode(&diag).unwrap(),
            ),
        ];
        if i == 0 {
            w.write("/cam0/keypoints", &kp, t, t - 5).unwrap();
            w.write("/cam0/pointmaps", &pm, t, t - 5).unwrap();
            w.write("/tf", &tf, t, t - 5).unwrap();
            w.write("/diagnostics", &diag, t, t - 5).unwrap();
        }
        for (topic, ty, cdr) in all {
            if i > 0 {
                w.write_cdr(topic, ty, &cdr, t, t - 5)
                    .unwrap_or_else(|e| panic!("{e}"));
            }
            written.push((topic.to_string(), ty, t, cdr));
        }
    }
    assert_eq!(w.message_count(), u64::from(n) * 4);
    let bytes = w.finish().unwrap().into_inner();
    (bytes, written)
}

fn read_all(bytes: &[u8]) -> (Vec<BagMessage>, Vec<BagError>) {
    let mut msgs = Vec::new();
    let mut errs = Vec::new();
    for item in BagReader::new(Cursor::new(bytes), "mem", Some(bytes.len() as u64)) {
        match item {
            Ok(m) => msgs.push(m),
            Err(e) => errs.push(e),
        }
    }
    (msgs, errs)
}

#[test]
fn round_trip_on_several_topics() {
    let (bytes, written) = write_bag(20, 4096);
    let mut reader = BagReader::new(Cursor::new(&bytes), "mem", Some(bytes.len() as u64));
    let got: Vec<BagMessage> = reader.by_ref().map(|m| m.unwrap()).collect();
    assert_eq!(got.len(), written.len());
    for (m, (topic, ty, t, cdr)) in got.iter().zip(&written) {
        assert_eq!(m.topic(), topic);
        assert_eq!(m.schema_name(), *ty);
        assert_eq!(m.log_time, *t);
        assert_eq!(m.publish_time, *t - 5);
        assert_eq!(&m.data, cdr);
        assert_eq!(m.channel.message_encoding, "cdr");
        assert_eq!(m.channel.schema_encoding, "ros2msg");
    }
    assert_eq!(
        got[1].decode::<hsfm_msgs::PairPointmap>().unwrap(),
        pointmap(0)
    );
    assert_eq!(
        got[4].decode::<hsfm_msgs::HumanObservations>().unwrap(),
        keypoints(1)
    );
    assert_eq!(reader.profile(), Some("ros2"));
    // Schema text and QoS as rosbag2 writes them.
    let pm = got.iter().find(|m| m.topic() == "/cam0/pointmaps").unwrap();
    assert_eq!(
        &*pm.channel.schema_data,
        hsfm_msgs::PairPointmap::schema_text().unwrap()
    );
    let diag = got.iter().find(|m| m.topic() == "/diagnostics").unwrap();
    let qos = &diag.channel.metadata["offered_qos_profiles"];
    assert!(
        qos.contains("depth: 100") && qos.contains("durability: transient_local"),
        "{qos}"
    );
    // The rosbag2 metadata record.
    let md: BTreeMap<_, _> = reader.metadata().iter().cloned().collect();
    let yaml = &md["rosbag2"]["serialized_metadata"];
    assert!(
        yaml.starts_with("version: 9\nstorage_identifier: mcap\n"),
        "{yaml}"
    );
    assert!(yaml.contains("message_count: 80\n"), "{yaml}");
    assert!(
        yaml.contains("name: \"/cam0/pointmaps\"\n      type: \"hsfm_msgs/msg/PairPointmap\""),
        "{yaml}"
    );
    // Small chunks: the file really has several.
    assert!(
        got.iter()
            .map(|m| m.offset)
            .collect::<std::collections::BTreeSet<_>>()
            .len()
            > 5
    );
}

#[test]
fn writer_refuses_type_conflicts_and_unknown_topics() {
    let mut w =
        BagWriter::with_options(Cursor::new(Vec::new()), "mem", "m.mcap", Default::default())
            .unwrap();
    w.write("/a", &header(0), 1, 1).unwrap();
    let e = w.write("/a", &Time::default(), 2, 2).unwrap_err();
    assert!(matches!(e, BagError::TopicTypeConflict { .. }), "{e}");
    assert!(e.to_string().contains("/a") && e.to_string().contains("std_msgs/msg/Header"));
    let e = w
        .write_cdr("/b", "std_msgs/msg/Header", &[0, 1, 0, 0], 1, 1)
        .unwrap_err();
    assert!(matches!(e, BagError::UnknownTopic(_)), "{e}");
}

#[test]
fn truncation_keeps_every_complete_chunk() {
    let (bytes, written) = write_bag(30, 2048);
    // Offsets where chunks end, from a clean read: a message is complete iff its chunk is.
    let (clean, _) = read_all(&bytes);
    for frac in [0.05, 0.2, 0.37, 0.5, 0.73, 0.9, 0.99] {
        let cut = (bytes.len() as f64 * frac) as usize;
        let (msgs, errs) = read_all(&bytes[..cut]);
        assert_eq!(errs.len(), 1, "cut {cut}: {errs:?}");
        let e = &errs[0];
        let BagError::Truncated {
            offset, file_len, ..
        } = e
        else {
            panic!("cut {cut}: {e}")
        };
        assert_eq!(*file_len, cut as u64);
        assert!(*offset < cut as u64);
        let text = e.to_string();
        assert!(
            text.contains(&format!("byte {offset}")) && text.contains("truncated"),
            "{text}"
        );
        // Every message of a chunk that ends before the cut was delivered, in order.
        let expect = clean.iter().filter(|m| m.offset < *offset).count();
        assert_eq!(msgs.len(), expect, "cut {cut}");
        assert!(msgs.len() <= written.len());
        for (a, b) in msgs.iter().zip(&clean) {
            assert_eq!(a.data, b.data);
        }
        if frac > 0.5 {
            assert!(!msgs.is_empty());
        }
    }
    // Cut inside the summary: all messages, then the error.
    let (msgs, errs) = read_all(&bytes[..bytes.len() - 20]);
    assert_eq!(msgs.len(), written.len());
    assert_eq!(errs.len(), 1);
    // Without length information (a pipe), truncation is still found.
    let cut = bytes.len() / 2;
    let errs: Vec<_> = BagReader::new(Cursor::new(&bytes[..cut]), "pipe", None)
        .filter_map(Result::err)
        .collect();
    assert!(
        matches!(errs.as_slice(), [BagError::Truncated { .. }]),
        "{errs:?}"
    );
}

/// Offsets of the top-level chunk records of a bag.
fn chunk_offsets(bytes: &[u8]) -> Vec<usize> {
    let mut pos = 8;
    let mut out = Vec::new();
    while pos + 9 <= bytes.len() {
        let op = bytes[pos];
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().unwrap()) as usize;
        if op == 0x06 {
            out.push(pos);
        }
        if op == 0x02 {
            break;
        }
        pos += 9 + len;
    }
    out
}

#[test]
fn bad_chunk_crc_skips_that_chunk_only() {
    let (bytes, written) = write_bag(30, 2048);
    let (clean, _) = read_all(&bytes);
    let chunks = chunk_offsets(&bytes);
    assert!(chunks.len() > 4);
    let victim = chunks[2];
    // Flip the stored CRC (at 9 + 24 into the record): decompression works, the CRC fails.
    let mut bad = bytes.clone();
    bad[victim + 9 + 24] ^= 0x55;
    let (msgs, errs) = read_all(&bad);
    assert_eq!(errs.len(), 1, "{errs:?}");
    let text = errs[0].to_string();
    assert!(
        text.contains(&format!("Chunk record (opcode 0x06) at byte {victim}"))
            && text.contains("CRC mismatch"),
        "{text}"
    );
    let lost = clean.iter().filter(|m| m.offset == victim as u64).count();
    assert!(lost > 0);
    assert_eq!(msgs.len(), written.len() - lost);
    assert!(msgs.iter().all(|m| m.offset != victim as u64));
    // A flipped byte in the compressed data: zstd or the CRC catches it, the rest is read.
    let mut bad = bytes.clone();
    let victim = chunks[3];
    let len = u64::from_le_bytes(bytes[victim + 1..victim + 9].try_into().unwrap()) as usize;
    bad[victim + 9 + len - 10] ^= 0xff;
    let (msgs, errs) = read_all(&bad);
    assert_eq!(errs.len(), 1, "{errs:?}");
    assert!(
        errs[0].to_string().contains(&format!("at byte {victim}")),
        "{}",
        errs[0]
    );
    let lost = clean.iter().filter(|m| m.offset == victim as u64).count();
    assert_eq!(msgs.len(), written.len() - lost);
}

#[test]
fn not_mcap_and_garbage_lengths() {
    let (msgs, errs) = read_all(b"hello world, not a bag");
    assert!(msgs.is_empty());
    assert!(
        matches!(errs.as_slice(), [BagError::NotMcap { .. }]),
        "{errs:?}"
    );
    let (bytes, written) = write_bag(10, 2048);
    let chunks = chunk_offsets(&bytes);
    let mut bad = bytes.clone();
    bad[chunks[1] + 1..chunks[1] + 9].copy_from_slice(&(u64::MAX / 2).to_le_bytes());
    let (msgs, errs) = read_all(&bad);
    assert_eq!(errs.len(), 1, "{errs:?}");
    assert!(
        errs[0]
            .to_string()
            .contains(&format!("starting at byte {}", chunks[1])),
        "{}",
        errs[0]
    );
    let (clean, _) = read_all(&bytes);
    assert_eq!(
        msgs.len(),
        clean.iter().filter(|m| m.offset < chunks[1] as u64).count()
    );
    assert!(msgs.len() < written.len());
}

#[test]
fn wrong_type_on_a_topic_is_named_and_the_rest_read() {
    // A hand-made bag: /cam0/keypoints has a second channel carrying sensor_msgs/Image.
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .compression(Some(mcap::Compression::Zstd))
        .create(Cursor::new(Vec::new()))
        .unwrap();
    let s_kp = w
        .add_schema(
            hsfm_msgs::HumanObservations::TYPE_NAME,
            "ros2msg",
            hsfm_msgs::HumanObservations::schema_text()
                .unwrap()
                .as_bytes(),
        )
        .unwrap();
    let s_img = w
        .add_schema(
            sensor_msgs::Image::TYPE_NAME,
            "ros2msg",
            sensor_msgs::Image::schema_text().unwrap().as_bytes(),
        )
        .unwrap();
    let c_kp = w
        .add_channel(s_kp, "/cam0/keypoints", "cdr", &BTreeMap::new())
        .unwrap();
    let c_img = w
        .add_channel(s_img, "/cam0/keypoints", "cdr", &BTreeMap::new())
        .unwrap();
    let img = sensor_msgs::Image {
        encoding: "rgb8".into(),
        ..Default::default()
    };
    for i in 0..5u32 {
        let (ch, data) = if i == 2 {
            (c_img, encode(&img).unwrap())
        } else {
            (c_kp, encode(&keypoints(i)).unwrap())
        };
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: ch,
                sequence: i,
                log_time: u64::from(i),
                publish_time: u64::from(i),
            },
            &data,
        )
        .unwrap();
    }
    w.finish().unwrap();
    let bytes = w.into_inner().into_inner();
    let (msgs, errs) = read_all(&bytes);
    assert!(errs.is_empty(), "{errs:?}");
    let mut ok = 0;
    let mut wrong = Vec::new();
    for m in &msgs {
        match m.decode::<hsfm_msgs::HumanObservations>() {
            Ok(k) => {
                assert_eq!(k, keypoints(m.sequence));
                ok += 1;
            }
            Err(e) => wrong.push(e.to_string()),
        }
    }
    assert_eq!(ok, 4);
    assert_eq!(
        wrong,
        vec!["topic /cam0/keypoints: message type is sensor_msgs/msg/Image, expected hsfm_msgs/msg/HumanObservations"]
    );
}

#[test]
fn schema_with_other_fields_is_refused() {
    // A bag whose PairPointmap schema has one field less than ours (an older hsfm_msgs).
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .create(Cursor::new(Vec::new()))
        .unwrap();
    let text =
        hsfm_msgs::PairPointmap::schema_text()
            .unwrap()
            .replacen("float32[] conf_j\n", "", 1);
    let s = w
        .add_schema(
            hsfm_msgs::PairPointmap::TYPE_NAME,
            "ros2msg",
            text.as_bytes(),
        )
        .unwrap();
    let c = w
        .add_channel(s, "/cam0/pointmaps", "cdr", &BTreeMap::new())
        .unwrap();
    let data = encode(&pointmap(0)).unwrap();
    w.write_to_known_channel(
        &mcap::records::MessageHeader {
            channel_id: c,
            sequence: 0,
            log_time: 0,
            publish_time: 0,
        },
        &data,
    )
    .unwrap();
    w.finish().unwrap();
    let bytes = w.into_inner().into_inner();
    let (msgs, _) = read_all(&bytes);
    let err = msgs[0].decode::<hsfm_msgs::PairPointmap>().unwrap_err();
    let e = err.to_string();
    assert!(
        e.contains("/cam0/pointmaps") && e.contains("different definition"),
        "{e}"
    );
    // The difference is kept as the error's source, typed (boxed, to keep the error small).
    let source = std::error::Error::source(&err).expect("a source");
    let mismatch = source
        .downcast_ref::<Box<crate::msgs::definition::SchemaMismatch>>()
        .expect("a schema mismatch");
    assert!(
        matches!(&**mismatch, crate::msgs::definition::SchemaMismatch::Fields { type_name, .. } if type_name == "hsfm_msgs/msg/PairPointmap"),
        "{mismatch:?}"
    );
}

#[test]
fn corrupt_cdr_is_named_by_topic() {
    let mut w =
        BagWriter::with_options(Cursor::new(Vec::new()), "mem", "m.mcap", Default::default())
            .unwrap();
    w.add_typed_topic::<hsfm_msgs::PairPointmap>("/cam0/pointmaps", Qos::default())
        .unwrap();
    let mut data = encode(&pointmap(0)).unwrap();
    data.truncate(data.len() - 40);
    w.write_cdr(
        "/cam0/pointmaps",
        hsfm_msgs::PairPointmap::TYPE_NAME,
        &data,
        7,
        7,
    )
    .unwrap();
    let bytes = w.finish().unwrap().into_inner();
    let (msgs, errs) = read_all(&bytes);
    assert!(errs.is_empty());
    let e = msgs[0]
        .decode::<hsfm_msgs::PairPointmap>()
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("topic /cam0/pointmaps")
            && e.contains("does not decode")
            && e.contains("ends early"),
        "{e}"
    );
    assert!(decode::<hsfm_msgs::PairPointmap>(&data).is_err());
}

#[test]
fn unclosed_writer_is_reported_as_truncated() {
    let dir = std::env::temp_dir().join(format!("hsfm-bag-unclosed-{}.mcap", std::process::id()));
    {
        let mut w = BagWriter::create_with(
            &dir,
            BagWriterOptions {
                chunk_size: 1024,
                ..Default::default()
            },
        )
        .unwrap();
        for i in 0..10 {
            w.write("/cam0/pointmaps", &pointmap(i), u64::from(i), u64::from(i))
                .unwrap();
        }
        // Dropped without finish(); mcap's Drop may or may not finish the file: either way the
        // reader must deliver what is complete and not panic.
    }
    let mut n = 0;
    for item in BagReader::open(&dir).unwrap() {
        match item {
            Ok(m) => {
                m.decode::<hsfm_msgs::PairPointmap>().unwrap();
                n += 1;
            }
            Err(e) => assert!(matches!(e, BagError::Truncated { .. }), "{e}"),
        }
    }
    assert!(n > 0);
    let _ = std::fs::remove_file(&dir);
}
