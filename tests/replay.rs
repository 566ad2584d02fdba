//! End-to-end replay: a simulated rig recorded as an input bag, replayed through the pipeline,
//! read back and evaluated against its own ground truth.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail by panicking"
)]

use std::collections::BTreeMap;
use std::path::PathBuf;

use hsfm::bag::BagReader;
use hsfm::body::BodyModel;
use hsfm::eval::evaluate_bags;
use hsfm::metrics::MetricsConfig;
use hsfm::msgs::hsfm_msgs::{RigEstimate, SmplxBodies};
use hsfm::msgs::sensor_msgs::PointCloud2;
use hsfm::msgs::visualization_msgs::MarkerArray;
use hsfm::pipeline::replay::{replay, ReplayOptions};
use hsfm::sim::{PointmapSize, SimConfig};
use hsfm::simbag::record_simulation;

fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("replay");
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir.join(name)
}

fn small_rig4(seconds: f64) -> SimConfig {
    let mut config = SimConfig::preset("rig4").expect("preset");
    config.pointmap_size = PointmapSize::Fixed {
        width: 96,
        height: 54,
    };
    config.seconds = seconds;
    config.fps = 10.0;
    config.pointmap_every_s = 0.5;
    config
}

#[test]
fn replayed_rig4_has_every_output_and_evaluates_against_its_ground_truth() {
    let model = BodyModel::open_body().expect("open body");
    let input = scratch("rig4_in.mcap");
    let output = scratch("rig4_out.mcap");
    let rec = record_simulation(small_rig4(1.0), &model, 3, &input, |_, _| {}).expect("record");
    assert_eq!(rec.frames, 10);
    let summary = replay(&input, &output, &model, &ReplayOptions::default()).expect("replay");
    eprintln!("{}", summary.table());
    assert_eq!(summary.cameras, ["cam0", "cam1", "cam2", "cam3"]);
    assert_eq!(summary.frames, 10, "{}", summary.table());
    assert_eq!(summary.solved.get("cold"), Some(&1), "{}", summary.table());
    assert_eq!(summary.solved.get("full"), Some(&1), "{}", summary.table());
    assert_eq!(
        summary.solved.get("keypoints_only"),
        Some(&8),
        "{}",
        summary.table()
    );
    assert!(summary.dropped.is_empty(), "{}", summary.table());
    assert!(summary.input_was_clean(), "{}", summary.table());

    // Every DESIGN §4 output topic, with its type.
    let mut per_topic: BTreeMap<String, (String, usize)> = BTreeMap::new();
    let mut clouds = 0;
    let mut rig_stamps = Vec::new();
    for m in BagReader::open(&output).expect("open output") {
        let m = m.expect("intact output");
        let e = per_topic
            .entry(m.topic().to_string())
            .or_insert((m.schema_name().to_string(), 0));
        e.1 += 1;
        match m.topic() {
            "/hsfm/points" => {
                let c: PointCloud2 = m.decode().expect("cloud");
                assert!(c.width > 100, "cloud of {} points", c.width);
                assert_eq!(c.data.len(), (c.width * c.point_step) as usize);
                clouds += 1;
            }
            "/hsfm/rig" => {
                let r: RigEstimate = m.decode().expect("rig");
                assert_eq!(r.cameras.len(), 4);
                assert!(r.scale > 0.0);
                rig_stamps.push(r.header.stamp.as_nanos());
            }
            "/hsfm/bodies" => {
                let b: SmplxBodies = m.decode().expect("bodies");
                for body in &b.bodies {
                    assert_eq!(body.joints.len(), 55 * 3);
                    assert!(
                        body.height_m > 1.3 && body.height_m < 2.1,
                        "{}",
                        body.height_m
                    );
                }
            }
            "/hsfm/body_meshes" => {
                let a: MarkerArray = m.decode().expect("meshes");
                for marker in &a.markers {
                    assert_eq!(marker.points.len() % 3, 0);
                }
            }
            _ => {}
        }
    }
    let expect = [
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
    ];
    for (topic, ty) in expect {
        let got = per_topic
            .get(topic)
            .unwrap_or_else(|| panic!("{topic} missing: {per_topic:?}"));
        assert_eq!(got.0, ty, "{topic}");
    }
    assert_eq!(clouds, 2, "a cloud per scene solve");
    assert_eq!(rig_stamps.len(), 10);
    assert!(rig_stamps.windows(2).all(|w| w[0] < w[1]));

    // The output evaluates against the ground truth it carries.
    let report = evaluate_bags(&output, None, &model, &MetricsConfig::default()).expect("eval");
    eprintln!("{}", report.metrics);
    assert_eq!(report.timestamps_evaluated, 10);
    let w = report.metrics.w_mpjpe_m.expect("W-MPJPE");
    assert!(w < 0.3, "W-MPJPE {w}");
    assert!(report.metrics.rra[0].expect("RRA") > 0.8);

    // The demo's picture of the cold-start timestamp: before (the world initialisation on
    // /hsfm/init/*) and after, over the truth.
    let png = scratch("rig4.png");
    let pictured = hsfm::demo::draw_picture(&output, &model, &png).expect("picture");
    let before = pictured.w_mpjpe_before_m.expect("before");
    let after = pictured.w_mpjpe_after_m.expect("after");
    assert!(after < before, "W-MPJPE {before} -> {after}");
    let canvas = hsfm::render::decode_png(&std::fs::read(&png).expect("png")).expect("decodes");
    assert!(
        canvas.width >= 1000 && canvas.height >= 700,
        "{}x{}",
        canvas.width,
        canvas.height
    );
}

#[test]
fn reference_mode_replays_and_says_so_in_the_rig_estimate() {
    let model = BodyModel::open_body().expect("open body");
    let input = scratch("rig4_ref_in.mcap");
    let output = scratch("rig4_ref_out.mcap");
    record_simulation(small_rig4(0.3), &model, 1, &input, |_, _| {}).expect("record");
    let mut options = ReplayOptions::default();
    options.sequence.cold.mode = hsfm::solver::SolverMode::Reference;
    options.outputs.mode = "reference".into();
    let summary = replay(&input, &output, &model, &options).expect("replay");
    assert_eq!(summary.solved.get("cold"), Some(&1), "{}", summary.table());
    let mut modes = Vec::new();
    for m in BagReader::open(&output).expect("open output") {
        let m = m.expect("intact");
        if m.topic() == "/hsfm/rig" {
            let r: RigEstimate = m.decode().expect("rig");
            modes.push(r.mode);
            assert!(
                !r.cold_start || r.iterations >= 500,
                "the release's schedule runs at least 500 iterations"
            );
        }
    }
    assert_eq!(modes.len(), 3);
    assert!(modes.iter().all(|m| m == "reference"), "{modes:?}");
}
