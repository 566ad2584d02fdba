//! Evaluation of synthetic output bags with closed-form answers, stamp pairing, counts, the
//! split by `used_pointmaps`, and the named errors.

use std::path::PathBuf;
use std::sync::OnceLock;

use super::*;
use crate::bag::BagWriter;
use crate::body::BodyParams;
use crate::geometry::PinholeCamera;
use crate::geometry::So3;
use crate::msgs::convert::{body_to_msg, header};
use crate::sim::{look_at, PointmapSize, SimConfig, Simulation};
use crate::simbag::{camera_estimate, record_simulation};

fn body() -> &'static BodyModel {
    static BODY: OnceLock<BodyModel> = OnceLock::new();
    BODY.get_or_init(|| BodyModel::open_body().expect("the open body loads"))
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hsfm-eval-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

const S: i64 = 1_000_000_000;

/// `n` cameras on a ring of radius 4 m at 1.5 m, looking at the centre.
fn ring(n: usize) -> Vec<Se3> {
    (0..n)
        .map(|i| {
            let a = i as f64 * std::f64::consts::TAU / n as f64 + 0.2;
            let c = Vector3::new(4.0 * a.cos(), 1.5 + 0.1 * i as f64, 4.0 * a.sin());
            look_at(&c, &Vector3::new(0.0, 1.0, 0.0))
        })
        .collect()
}

/// Two people standing apart, one with a bent arm and a yaw.
fn two_people() -> Vec<(u32, BodyParams)> {
    let mut a = BodyParams::rest(10);
    a.transl = Vector3::new(-0.8, 0.0, 0.1);
    a.pose[18] = Vector3::new(0.0, 0.0, 0.9);
    let mut b = BodyParams::rest(10);
    b.betas[0] = 0.8;
    b.transl = Vector3::new(0.9, 0.0, -0.2);
    b.pose[0] = Vector3::new(0.0, 0.7, 0.0);
    vec![(3, a), (7, b)]
}

fn rig_msg(stamp: i64, cameras: &[Se3], mode: &str, used_pointmaps: bool) -> RigEstimate {
    let k = PinholeCamera::new(1000.0, 640.0, 360.0);
    RigEstimate {
        header: header(stamp, "hsfm_world").unwrap(),
        cameras: cameras
            .iter()
            .enumerate()
            .map(|(i, c)| camera_estimate(&format!("cam{i}"), c, &k, 1280, 720))
            .collect(),
        scale: 1.0,
        mode: mode.into(),
        used_pointmaps,
        ..RigEstimate::default()
    }
}

fn bodies_msg(stamp: i64, model: &str, people: &[(u32, BodyParams)]) -> SmplxBodies {
    SmplxBodies {
        header: header(stamp, "hsfm_world").unwrap(),
        model: model.into(),
        bodies: people
            .iter()
            .map(|(id, p)| {
                let joints = body().forward(p, false).unwrap().joints;
                body_to_msg(*id, p, &joints, 1.7)
            })
            .collect(),
    }
}

enum Msg {
    Rig(RigEstimate),
    Bodies(SmplxBodies),
}

/// Writes the messages in the given order with log times 1, 2, … (unrelated to the stamps).
fn write_bag(path: &Path, msgs: Vec<(&str, Msg)>) {
    let mut w = BagWriter::create(path).unwrap();
    for (t, (topic, msg)) in msgs.into_iter().enumerate() {
        let t = t as u64 + 1;
        match msg {
            Msg::Rig(m) => w.write(topic, &m, t, t).unwrap(),
            Msg::Bodies(m) => w.write(topic, &m, t, t).unwrap(),
        }
    }
    w.finish().unwrap();
}

/// Truth messages at stamps 1..=n seconds: 4 cameras, two people.
fn truth_msgs(n: i64) -> Vec<(&'static str, Msg)> {
    let mut v = Vec::new();
    for k in 1..=n {
        v.push((
            TOPIC_GROUND_TRUTH_RIG,
            Msg::Rig(rig_msg(k * S, &ring(4), "ground_truth", false)),
        ));
        v.push((
            TOPIC_GROUND_TRUTH_BODIES,
            Msg::Bodies(bodies_msg(k * S, body().name(), &two_people())),
        ));
    }
    v
}

fn close(a: Option<f64>, b: f64, tol: f64) -> bool {
    a.is_some_and(|a| (a - b).abs() <= tol)
}

#[test]
fn an_output_equal_to_the_truth_scores_perfectly() {
    let path = temp("perfect.mcap");
    let mut msgs = truth_msgs(3);
    for k in 1..=3 {
        msgs.push((
            TOPIC_RIG,
            Msg::Rig(rig_msg(k * S, &ring(4), "fast", k == 1)),
        ));
        msgs.push((
            TOPIC_BODIES,
            Msg::Bodies(bodies_msg(k * S, body().name(), &two_people())),
        ));
    }
    write_bag(&path, msgs);
    // Ground truth from the output bag itself.
    let r = evaluate_bags(&path, None, body(), &MetricsConfig::default()).unwrap();
    assert_eq!(r.timestamps_evaluated, 3);
    assert_eq!(
        (
            r.timestamps_missing_in_output,
            r.timestamps_missing_in_truth
        ),
        (0, 0)
    );
    assert_eq!(
        (r.people_matched, r.people_missed, r.people_spurious),
        (6, 0, 0)
    );
    assert_eq!((r.cameras_matched, r.cameras_missed), (12, 0));
    let m = &r.metrics;
    assert_eq!((m.frames, m.cameras, m.people), (3, 4, 2));
    for v in [m.w_mpjpe_m, m.ga_mpjpe_m, m.pa_mpjpe_m, m.te_m, m.s_te_m] {
        assert!(close(v, 0.0, 1e-6), "{r}");
    }
    assert!(close(m.ae_deg, 0.0, 1e-4), "{r}");
    assert!(m
        .rra
        .iter()
        .chain(&m.cca)
        .chain(&m.s_cca)
        .all(|v| *v == Some(1.0)));
    assert_eq!(r.full.as_ref().map(|f| f.frames), Some(1));
    assert_eq!(r.keypoints_only.as_ref().map(|f| f.frames), Some(2));
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    let json = serde_json::to_value(&r).unwrap();
    assert_eq!(json["timestamps_evaluated"], 3);
    assert_eq!(json["rra_at_10deg"], 1.0);
    assert_eq!(json["full"]["frames"], 1);
    assert_eq!(json["keypoints_only"]["frames"], 2);
    let table = r.to_string();
    assert!(
        table.contains("W-MPJPE") && table.contains("kp-only") && table.contains("3 evaluated"),
        "{table}"
    );
    std::fs::remove_file(&path).ok();
}

#[test]
fn a_body_shifted_by_10_cm_has_closed_form_errors() {
    let truth = temp("shift-truth.mcap");
    write_bag(&truth, truth_msgs(2));
    let shift = Vector3::new(0.1, 0.0, 0.0);
    let mut people = two_people();
    people[1].1.transl += shift;
    let out = temp("shift-out.mcap");
    let mut msgs = Vec::new();
    for k in 1..=2 {
        msgs.push((TOPIC_RIG, Msg::Rig(rig_msg(k * S, &ring(4), "fast", true))));
        msgs.push((
            TOPIC_BODIES,
            Msg::Bodies(bodies_msg(k * S, body().name(), &people)),
        ));
    }
    write_bag(&out, msgs);
    let r = evaluate_bags(&out, Some(&truth), body(), &MetricsConfig::default()).unwrap();
    let m = &r.metrics;
    // Exact cameras: the world alignment is the identity, so half the joints are 0.1 m off.
    assert!(close(m.w_mpjpe_m, 0.05, 1e-5), "{r}");
    // A per-person similarity absorbs a translation.
    assert!(close(m.pa_mpjpe_m, 0.0, 1e-5), "{r}");
    // One similarity for both people cannot undo a relative shift, but does better than none.
    let ga = m.ga_mpjpe_m.unwrap();
    assert!(ga > 1e-3 && ga <= 0.05 + 1e-6, "{r}");
    assert!(close(m.te_m, 0.0, 1e-9) && m.rra.iter().all(|v| *v == Some(1.0)));
    assert!(r.keypoints_only.is_none());

    // With that person alone, one similarity undoes it too; W-MPJPE is the shift.
    let out1 = temp("shift-out1.mcap");
    let truth1 = temp("shift-truth1.mcap");
    write_bag(
        &truth1,
        vec![
            (
                TOPIC_GROUND_TRUTH_RIG,
                Msg::Rig(rig_msg(S, &ring(4), "ground_truth", false)),
            ),
            (
                TOPIC_GROUND_TRUTH_BODIES,
                Msg::Bodies(bodies_msg(S, body().name(), &two_people()[1..])),
            ),
        ],
    );
    write_bag(
        &out1,
        vec![
            (TOPIC_RIG, Msg::Rig(rig_msg(S, &ring(4), "fast", true))),
            (
                TOPIC_BODIES,
                Msg::Bodies(bodies_msg(S, body().name(), &people[1..])),
            ),
        ],
    );
    let r = evaluate_bags(&out1, Some(&truth1), body(), &MetricsConfig::default()).unwrap();
    assert!(close(r.metrics.w_mpjpe_m, 0.1, 1e-5), "{r}");
    assert!(close(r.metrics.ga_mpjpe_m, 0.0, 1e-5), "{r}");
    assert!(close(r.metrics.pa_mpjpe_m, 0.0, 1e-5), "{r}");
    for p in [truth, out, out1, truth1] {
        std::fs::remove_file(p).ok();
    }
}

#[test]
fn a_camera_rolled_by_12_degrees_has_closed_form_rotation_errors() {
    let truth = temp("roll-truth.mcap");
    write_bag(&truth, truth_msgs(1));
    let mut cams = ring(4);
    let centre = cams[0].camera_centre();
    cams[0].rotation =
        So3::exp(&Vector3::new(0.0, 0.0, 12f64.to_radians())).compose(&cams[0].rotation);
    cams[0].translation = -cams[0].rotation.act(&centre);
    let out = temp("roll-out.mcap");
    write_bag(
        &out,
        vec![
            (TOPIC_RIG, Msg::Rig(rig_msg(S, &cams, "fast", true))),
            (
                TOPIC_BODIES,
                Msg::Bodies(bodies_msg(S, body().name(), &two_people())),
            ),
        ],
    );
    let r = evaluate_bags(&out, Some(&truth), body(), &MetricsConfig::default()).unwrap();
    let m = &r.metrics;
    // Three of the six pairs are 12° off.
    assert!(close(m.ae_deg, 6.0, 1e-6), "{r}");
    assert_eq!(m.rra, vec![Some(0.5), Some(1.0)]);
    // The centres did not move: the world alignment and the joints are exact.
    assert!(
        close(m.te_m, 0.0, 1e-9) && close(m.w_mpjpe_m, 0.0, 1e-6),
        "{r}"
    );
    std::fs::remove_file(truth).ok();
    std::fs::remove_file(out).ok();
}

#[test]
fn stamps_pair_by_header_stamp_and_unmatched_entries_are_counted() {
    let truth = temp("pair-truth.mcap");
    // Truth at stamps 2, 3, 4 s.
    let mut t = truth_msgs(4);
    t.drain(..2);
    write_bag(&truth, t);
    // Output at stamps 3, 2, 1 s, written newest first (log times say nothing).
    let out = temp("pair-out.mcap");
    let mut msgs = Vec::new();
    for k in [3, 2, 1] {
        let mut people = two_people();
        if k == 2 {
            people.remove(1); // person 7 missed
            let mut extra = BodyParams::rest(10);
            extra.transl = Vector3::new(0.0, 0.0, 1.5);
            people.push((9, extra)); // person 9 unknown to the truth
        }
        // Camera 3 missing at stamp 3: three cameras matched there.
        let cams = if k == 3 {
            ring(4)[..3].to_vec()
        } else {
            ring(4)
        };
        msgs.push((TOPIC_RIG, Msg::Rig(rig_msg(k * S, &cams, "fast", k == 2))));
        msgs.push((
            TOPIC_BODIES,
            Msg::Bodies(bodies_msg(k * S, body().name(), &people)),
        ));
    }
    write_bag(&out, msgs);
    let r = evaluate_bags(&out, Some(&truth), body(), &MetricsConfig::default()).unwrap();
    assert_eq!(r.timestamps_evaluated, 2);
    assert_eq!(r.timestamps_missing_in_output, 1); // 4 s
    assert_eq!(r.timestamps_missing_in_truth, 1); // 1 s
    assert_eq!(
        (r.people_matched, r.people_missed, r.people_spurious),
        (3, 1, 1)
    );
    assert_eq!(
        (r.cameras_matched, r.cameras_missed, r.cameras_spurious),
        (7, 1, 0)
    );
    assert_eq!(r.full.as_ref().map(|m| m.frames), Some(1));
    assert_eq!(r.keypoints_only.as_ref().map(|m| m.frames), Some(1));
    assert!(close(r.metrics.w_mpjpe_m, 0.0, 1e-6), "{r}");
    std::fs::remove_file(truth).ok();
    std::fs::remove_file(out).ok();
}

#[test]
fn a_different_body_model_name_is_reported() {
    let path = temp("model.mcap");
    let mut msgs = truth_msgs(1);
    msgs.push((TOPIC_RIG, Msg::Rig(rig_msg(S, &ring(4), "fast", true))));
    msgs.push((
        TOPIC_BODIES,
        Msg::Bodies(bodies_msg(S, "smplx_neutral", &two_people())),
    ));
    write_bag(&path, msgs);
    let r = evaluate_bags(&path, None, body(), &MetricsConfig::default()).unwrap();
    assert_eq!(r.warnings.len(), 1, "{:?}", r.warnings);
    let w = &r.warnings[0];
    assert!(
        w.contains("smplx_neutral") && w.contains(body().name()) && w.contains(TOPIC_BODIES),
        "{w}"
    );
    std::fs::remove_file(path).ok();
}

#[test]
fn missing_topics_and_wrong_types_are_named_with_the_file() {
    let truth = temp("named-truth.mcap");
    write_bag(&truth, truth_msgs(1));
    // The input bag as the output: no /hsfm/rig.
    let e = evaluate_bags(&truth, Some(&truth), body(), &MetricsConfig::default()).unwrap_err();
    let s = e.to_string();
    assert!(
        matches!(
            e,
            EvalError::MissingTopic {
                topic: TOPIC_RIG,
                ..
            }
        ),
        "{s}"
    );
    assert!(
        s.contains("named-truth.mcap") && s.contains("/ground_truth/rig"),
        "{s}"
    );

    // An output without ground truth and no --truth: the hint names --truth.
    let out = temp("named-out.mcap");
    write_bag(
        &out,
        vec![
            (TOPIC_RIG, Msg::Rig(rig_msg(S, &ring(4), "fast", true))),
            (TOPIC_BODIES, Msg::Bodies(bodies_msg(S, body().name(), &[]))),
        ],
    );
    let e = evaluate_bags(&out, None, body(), &MetricsConfig::default()).unwrap_err();
    let s = e.to_string();
    assert!(
        matches!(
            e,
            EvalError::MissingTopic {
                topic: TOPIC_GROUND_TRUTH_RIG,
                ..
            }
        ) && s.contains("named-out.mcap")
            && s.contains("--truth"),
        "{s}"
    );

    // No bodies topic.
    let out2 = temp("named-out2.mcap");
    write_bag(
        &out2,
        vec![(TOPIC_RIG, Msg::Rig(rig_msg(S, &ring(4), "fast", true)))],
    );
    let e = evaluate_bags(&out2, Some(&truth), body(), &MetricsConfig::default()).unwrap_err();
    assert!(
        matches!(
            e,
            EvalError::MissingTopic {
                topic: TOPIC_BODIES,
                ..
            }
        ),
        "{e}"
    );

    // /hsfm/rig carrying bodies.
    let out3 = temp("named-out3.mcap");
    write_bag(
        &out3,
        vec![(TOPIC_RIG, Msg::Bodies(bodies_msg(S, body().name(), &[])))],
    );
    let e = evaluate_bags(&out3, Some(&truth), body(), &MetricsConfig::default()).unwrap_err();
    let s = e.to_string();
    assert!(
        matches!(e, EvalError::WrongType { .. })
            && s.contains("named-out3.mcap")
            && s.contains(TOPIC_RIG)
            && s.contains("hsfm_msgs/msg/SmplxBodies")
            && s.contains("hsfm_msgs/msg/RigEstimate"),
        "{s}"
    );

    // Disjoint stamps.
    let out4 = temp("named-out4.mcap");
    write_bag(
        &out4,
        vec![
            (TOPIC_RIG, Msg::Rig(rig_msg(9 * S, &ring(4), "fast", true))),
            (
                TOPIC_BODIES,
                Msg::Bodies(bodies_msg(9 * S, body().name(), &[])),
            ),
        ],
    );
    // Disjoint stamps: not this output's truth.
    let e = evaluate_bags(&out4, Some(&truth), body(), &MetricsConfig::default()).unwrap_err();
    assert!(
        matches!(e, EvalError::WrongTruth { .. })
            && e.to_string()
                .contains("only 0 of the output's 1 stamps are in the truth"),
        "{e}"
    );

    // A file that is not there.
    let e = evaluate_bags(
        &temp("absent.mcap"),
        None,
        body(),
        &MetricsConfig::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("absent.mcap"), "{e}");
    for p in [truth, out, out2, out3, out4] {
        std::fs::remove_file(p).ok();
    }
}

#[test]
fn invalid_entries_are_skipped_and_reported() {
    let path = temp("invalid.mcap");
    let mut msgs = truth_msgs(1);
    let mut rig = rig_msg(S, &ring(4), "fast", true);
    rig.cameras[3].camera_to_world.orientation.w = f64::NAN;
    let mut bodies = bodies_msg(S, body().name(), &two_people());
    bodies.bodies[0].body_pose.pop();
    msgs.push((TOPIC_RIG, Msg::Rig(rig)));
    msgs.push((TOPIC_BODIES, Msg::Bodies(bodies)));
    write_bag(&path, msgs);
    let r = evaluate_bags(&path, None, body(), &MetricsConfig::default()).unwrap();
    assert_eq!((r.cameras_matched, r.cameras_missed), (3, 1));
    assert_eq!((r.people_matched, r.people_missed), (1, 1));
    assert_eq!(r.warnings.len(), 2, "{:?}", r.warnings);
    assert!(
        r.warnings.iter().any(|w| w.contains("cam3")),
        "{:?}",
        r.warnings
    );
    assert!(
        r.warnings.iter().any(|w| w.contains("body_pose")),
        "{:?}",
        r.warnings
    );
    std::fs::remove_file(path).ok();
}

#[test]
fn a_recorded_simulation_evaluates_its_own_ground_truth_exactly() {
    let mut config = SimConfig::preset("rig2").unwrap();
    config.seconds = 0.3;
    config.fps = 10.0;
    config.pointmap_every_s = 0.2;
    config.images = false;
    config.pointmap_size = PointmapSize::Fixed {
        width: 32,
        height: 18,
    };
    let input = temp("sim-in.mcap");
    record_simulation(config.clone(), body(), 2, &input, |_, _| {}).unwrap();

    // The keypoints eval computes from the recorded parameters are the simulator's.
    let mut notes = Notes::default();
    let mut gt = Side::new(TOPIC_GROUND_TRUTH_RIG, TOPIC_GROUND_TRUTH_BODIES, &input);
    read_bag(&input, None, Some(&mut gt), body(), &mut notes).unwrap();
    assert!(notes.0.is_empty(), "{:?}", notes.0);
    assert!(
        gt.max_joint_deviation_m < 1e-4,
        "{}",
        gt.max_joint_deviation_m
    );
    let sim = Simulation::new(config, body(), 2).unwrap();
    for k in 0..sim.num_frames() {
        let truth = sim.frame(k).unwrap().truth;
        let people = &gt.bodies[&truth.stamp_ns];
        assert_eq!(people.len(), truth.people.len());
        for ((id, kp), p) in people.iter().zip(&truth.people) {
            assert_eq!(*id, p.person_id);
            for (a, b) in kp.iter().zip(p.coco17()) {
                assert!(
                    (a - b).norm() < 1e-4,
                    "frame {k} person {id}: {a:?} vs {b:?}"
                );
            }
        }
        assert_eq!(
            gt.rigs[&truth.stamp_ns].used_pointmaps,
            sim.has_pointmaps(k)
        );
    }

    // An output that is the ground truth, relabelled: zero errors, split by used_pointmaps.
    let out = temp("sim-out.mcap");
    let mut w = BagWriter::create(&out).unwrap();
    let reader = BagReader::open(&input).unwrap();
    for m in reader {
        let m = m.unwrap();
        if m.topic() == TOPIC_GROUND_TRUTH_RIG {
            let mut rig: RigEstimate = m.decode().unwrap();
            rig.mode = "fast".into();
            w.write(TOPIC_RIG, &rig, m.log_time, m.publish_time)
                .unwrap();
        } else if m.topic() == TOPIC_GROUND_TRUTH_BODIES {
            let b: SmplxBodies = m.decode().unwrap();
            w.write(TOPIC_BODIES, &b, m.log_time, m.publish_time)
                .unwrap();
        }
    }
    w.finish().unwrap();
    let r = evaluate_bags(&out, Some(&input), body(), &MetricsConfig::default()).unwrap();
    assert_eq!(r.timestamps_evaluated, 3);
    assert_eq!(r.full.as_ref().map(|m| m.frames), Some(2)); // frames 0 and 2
    assert_eq!(r.keypoints_only.as_ref().map(|m| m.frames), Some(1));
    assert!(close(r.metrics.w_mpjpe_m, 0.0, 1e-6), "{r}");
    assert!(r.metrics.s_te_m.is_none(), "two cameras: s-TE is n/a");
    std::fs::remove_file(input).ok();
    std::fs::remove_file(out).ok();
}

#[test]
fn a_truncated_output_is_evaluated_as_far_as_it_reads() {
    let truth = temp("cut-truth.mcap");
    write_bag(&truth, truth_msgs(5));
    let out = temp("cut-out.mcap");
    let options = crate::bag::BagWriterOptions {
        chunk_size: 1, // one chunk per message
        ..Default::default()
    };
    let mut w = BagWriter::create_with(&out, options).unwrap();
    for k in 1..=5 {
        let t = k as u64;
        w.write(TOPIC_RIG, &rig_msg(k * S, &ring(4), "fast", true), t, t)
            .unwrap();
        w.write(
            TOPIC_BODIES,
            &bodies_msg(k * S, body().name(), &two_people()),
            t,
            t,
        )
        .unwrap();
    }
    w.finish().unwrap();
    // Cut the file inside the chunk of the 7th message (the rig at 4 s).
    let seventh = BagReader::open(&out).unwrap().nth(6).unwrap().unwrap();
    let bytes = std::fs::read(&out).unwrap();
    std::fs::write(&out, &bytes[..seventh.offset as usize + 10]).unwrap();
    let r = evaluate_bags(&out, Some(&truth), body(), &MetricsConfig::default()).unwrap();
    assert_eq!(r.timestamps_evaluated, 3, "{r}");
    assert_eq!(r.timestamps_missing_in_output, 2, "{r}");
    assert!(
        r.warnings.iter().any(|w| w.contains("truncated")),
        "{:?}",
        r.warnings
    );
    std::fs::remove_file(truth).ok();
    std::fs::remove_file(out).ok();
}
