//! `hsfm simulate` and `hsfm eval` through the binary: a short rig2 recording, its topics, the
//! evaluation of an output bag against it, and the named failures (exit code 1).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail by panicking"
)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use hsfm::bag::{BagReader, BagWriter};
use hsfm::msgs::hsfm_msgs::{RigEstimate, SmplxBodies};

fn hsfm(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hsfm"))
        .args(args)
        .output()
        .expect("run the hsfm binary")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hsfm-simulate-eval-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Copies the ground truth of `input` to `/hsfm/rig` and `/hsfm/bodies` of `out`, as a
/// perfect solver would have written them.
fn perfect_output(input: &Path, out: &Path) {
    let mut w = BagWriter::create(out).unwrap();
    for m in BagReader::open(input).unwrap() {
        let m = m.unwrap();
        match m.topic() {
            "/ground_truth/rig" => {
                let mut rig: RigEstimate = m.decode().unwrap();
                rig.mode = "fast".into();
                w.write("/hsfm/rig", &rig, m.log_time, m.publish_time)
                    .unwrap();
            }
            "/ground_truth/bodies" => {
                let b: SmplxBodies = m.decode().unwrap();
                w.write("/hsfm/bodies", &b, m.log_time, m.publish_time)
                    .unwrap();
            }
            _ => {}
        }
    }
    w.finish().unwrap();
}

#[test]
fn simulate_writes_a_bag_and_eval_scores_it() {
    let input = temp("in.mcap");
    let out = hsfm(&[
        "simulate",
        "--preset",
        "rig2",
        "--seed",
        "3",
        "--seconds",
        "0.3",
        "--fps",
        "10",
        "--pointmap-every",
        "0.2",
        "--out",
        s(&input),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    // Not a terminal: no progress bar, only the summary line.
    assert!(out.stderr.is_empty(), "{}", text(&out.stderr));
    let summary = text(&out.stdout);
    assert_eq!(summary.lines().count(), 1, "{summary}");
    assert!(
        summary.contains("in.mcap") && summary.contains("3 frames (2 with pointmaps)"),
        "{summary}"
    );

    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    for m in BagReader::open(&input).unwrap() {
        *counts.entry(m.unwrap().topic().to_string()).or_default() += 1;
    }
    let expect: BTreeMap<String, usize> = [
        ("/cam0/image", 2),
        ("/cam1/image", 2),
        ("/cam0/pointmaps", 2),
        ("/cam1/pointmaps", 2),
        ("/cam0/keypoints", 3),
        ("/cam1/keypoints", 3),
        ("/ground_truth/rig", 3),
        ("/ground_truth/bodies", 3),
    ]
    .into_iter()
    .map(|(t, n)| (t.to_string(), n))
    .collect();
    assert_eq!(counts, expect);

    // The input bag has no estimates: a clear error, exit code 1.
    let e = hsfm(&["eval", s(&input), "--truth", s(&input)]);
    assert_eq!(e.status.code(), Some(1), "{e:?}");
    let err = text(&e.stderr);
    assert!(
        err.contains("in.mcap") && err.contains("/hsfm/rig") && err.contains("RigEstimate"),
        "{err}"
    );
    assert!(e.stdout.is_empty());

    // A perfect output scores zero, as JSON and as a table.
    let output = temp("out.mcap");
    perfect_output(&input, &output);
    let r = hsfm(&["eval", s(&output), "--truth", s(&input), "--json"]);
    assert!(r.status.success(), "{}", text(&r.stderr));
    let json: serde_json::Value = serde_json::from_slice(&r.stdout).expect("one JSON object");
    assert_eq!(json["timestamps_evaluated"], 3);
    assert_eq!(json["timestamps_missing_in_output"], 0);
    assert_eq!(json["body_model"], "open_body");
    assert!(json["w_mpjpe_m"].as_f64().unwrap() < 1e-6, "{json}");
    assert!(json["pa_mpjpe_m"].as_f64().unwrap() < 1e-6, "{json}");
    assert_eq!(json["rra_at_10deg"], 1.0);
    assert!(json["s_te_m"].is_null(), "two cameras: n/a");
    assert_eq!(json["full"]["frames"], 2);
    assert_eq!(json["keypoints_only"]["frames"], 1);
    let t = hsfm(&["eval", s(&output), "--truth", s(&input)]);
    assert!(t.status.success(), "{}", text(&t.stderr));
    let table = text(&t.stdout);
    assert!(
        table.contains("W-MPJPE")
            && table.contains("3 evaluated")
            && table.contains("n/a (2 cameras"),
        "{table}"
    );

    // Without --truth the output must carry /ground_truth/*: named, with the hint.
    let e = hsfm(&["eval", s(&output)]);
    assert_eq!(e.status.code(), Some(1));
    let err = text(&e.stderr);
    assert!(
        err.contains("out.mcap") && err.contains("/ground_truth/rig") && err.contains("--truth"),
        "{err}"
    );
    for p in [input, output] {
        std::fs::remove_file(p).ok();
    }
}

#[test]
fn simulate_failures_exit_1_and_name_the_problem() {
    let e = hsfm(&["simulate", "--preset", "rig5", "--out", s(&temp("x.mcap"))]);
    assert_eq!(e.status.code(), Some(1));
    let err = text(&e.stderr);
    assert!(err.contains("rig5") && err.contains("rig2"), "{err}");

    let bad = temp("no-such-dir").join("y.mcap");
    let e = hsfm(&[
        "simulate",
        "--preset",
        "rig2",
        "--seconds",
        "0.1",
        "--out",
        s(&bad),
    ]);
    assert_eq!(e.status.code(), Some(1));
    assert!(text(&e.stderr).contains("y.mcap"), "{}", text(&e.stderr));

    let e = hsfm(&[
        "simulate",
        "--preset",
        "rig2",
        "--fps",
        "0",
        "--out",
        s(&temp("z.mcap")),
    ]);
    assert_eq!(e.status.code(), Some(1));
    let err = text(&e.stderr);
    assert!(err.contains("z.mcap") && err.contains("fps"), "{err}");

    let e = hsfm(&["eval", s(&temp("absent.mcap"))]);
    assert_eq!(e.status.code(), Some(1));
    assert!(text(&e.stderr).contains("absent.mcap"));
}

#[test]
fn simulate_sim_settings_change_the_rig_and_bad_ones_are_named() {
    let input = temp("settings.mcap");
    let out = hsfm(&[
        "simulate",
        "--preset",
        "rig2",
        "--seconds",
        "0.1",
        "--sim",
        "cameras.count=[3, 3]",
        "--sim",
        "images=false",
        "--out",
        s(&input),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let mut topics: BTreeMap<String, usize> = BTreeMap::new();
    for m in BagReader::open(&input).unwrap() {
        *topics.entry(m.unwrap().topic().to_string()).or_default() += 1;
    }
    for cam in ["cam0", "cam1", "cam2"] {
        assert!(
            topics.contains_key(&format!("/{cam}/pointmaps")),
            "{topics:?}"
        );
        assert!(!topics.contains_key(&format!("/{cam}/image")), "{topics:?}");
    }
    assert!(!topics.contains_key("/cam3/keypoints"), "{topics:?}");
    std::fs::remove_file(&input).ok();

    let refused = |args: &[&str], expect: &[&str]| {
        let e = hsfm(args);
        assert_eq!(e.status.code(), Some(1), "{args:?}: {e:?}");
        let err = text(&e.stderr);
        assert!(expect.iter().all(|x| err.contains(x)), "{args:?}: {err}");
    };
    let out = temp("never.mcap");
    refused(
        &[
            "simulate",
            "--preset",
            "rig2",
            "--sim",
            "cameras.cuont=[3, 3]",
            "--out",
            s(&out),
        ],
        &["`cameras.cuont`", "`cameras` has no `cuont`", "count"],
    );
    refused(
        &[
            "simulate",
            "--preset",
            "rig2",
            "--sim",
            "fps=fast",
            "--out",
            s(&out),
        ],
        &["`fps`", "expected f64"],
    );
    // A bench target that simulates nothing does not take --sim: a usage error naming the
    // targets that do.
    let e = hsfm(&["bench", "node", "--sim", "images=false"]);
    assert_eq!(e.status.code(), Some(2), "{e:?}");
    let err = text(&e.stderr);
    assert!(
        ["--sim", "bench solve", "bench node"]
            .iter()
            .all(|x| err.contains(x)),
        "{err}"
    );
    assert!(!out.exists());
}

/// Simulates `preset` (0.3 s at 10 fps, pointmaps every 0.2 s) with `seed` into `out`.
fn simulate(preset: &str, seed: u64, seconds: &str, out: &Path) {
    let r = hsfm(&[
        "simulate",
        "--preset",
        preset,
        "--seed",
        &seed.to_string(),
        "--seconds",
        seconds,
        "--fps",
        "10",
        "--pointmap-every",
        "0.2",
        "--out",
        s(out),
    ]);
    assert!(r.status.success(), "{}", text(&r.stderr));
}

/// [`perfect_output`] that also carries its input's ground truth, as `hsfm replay` copies it.
fn perfect_output_with_truth(input: &Path, out: &Path) {
    let mut w = BagWriter::create(out).unwrap();
    for m in BagReader::open(input).unwrap() {
        let m = m.unwrap();
        match m.topic() {
            "/ground_truth/rig" => {
                let mut rig: RigEstimate = m.decode().unwrap();
                w.write("/ground_truth/rig", &rig, m.log_time, m.publish_time)
                    .unwrap();
                rig.mode = "fast".into();
                w.write("/hsfm/rig", &rig, m.log_time, m.publish_time)
                    .unwrap();
            }
            "/ground_truth/bodies" => {
                let b: SmplxBodies = m.decode().unwrap();
                w.write("/ground_truth/bodies", &b, m.log_time, m.publish_time)
                    .unwrap();
                w.write("/hsfm/bodies", &b, m.log_time, m.publish_time)
                    .unwrap();
            }
            _ => {}
        }
    }
    w.finish().unwrap();
}

#[test]
fn eval_refuses_the_truth_of_another_rig_recording_or_seed() {
    let (seed3, seed4, rig4, long) = (
        temp("wt-seed3.mcap"),
        temp("wt-seed4.mcap"),
        temp("wt-rig4.mcap"),
        temp("wt-long.mcap"),
    );
    simulate("rig2", 3, "0.3", &seed3);
    simulate("rig2", 4, "0.3", &seed4);
    simulate("rig4", 3, "0.3", &rig4);
    let out = temp("wt-out.mcap");
    perfect_output_with_truth(&seed3, &out);
    let bare = temp("wt-bare.mcap");
    perfect_output(&seed3, &bare);

    // The right truth, given or carried: scored, no warning.
    for args in [
        vec!["eval", s(&out), "--truth", s(&seed3)],
        vec!["eval", s(&out)],
        vec!["eval", s(&bare), "--truth", s(&seed3)],
    ] {
        let r = hsfm(&args);
        assert!(r.status.success(), "{args:?}: {}", text(&r.stderr));
        assert!(
            !text(&r.stderr).contains("warning"),
            "{args:?}: {}",
            text(&r.stderr)
        );
    }
    // Another seed's truth: the output's own copy of its truth tells.
    let r = hsfm(&["eval", s(&out), "--truth", s(&seed4)]);
    assert_eq!(r.status.code(), Some(1), "{}", text(&r.stderr));
    let err = text(&r.stderr);
    assert!(
        err.contains("wt-seed4.mcap is not the ground truth of") && err.contains("wt-out.mcap"),
        "{err}"
    );
    // A rig4 truth for a rig2 output: other cameras.
    for o in [&out, &bare] {
        let r = hsfm(&["eval", s(o), "--truth", s(&rig4)]);
        assert_eq!(r.status.code(), Some(1), "{}", text(&r.stderr));
        let err = text(&r.stderr);
        assert!(
            err.contains("not the ground truth of") && err.contains("cam0, cam1, cam2, cam3"),
            "{err}"
        );
    }
    // Most stamps missing: refused; some missing: a warning.
    simulate("rig2", 3, "1.0", &long);
    let long_out = temp("wt-long-out.mcap");
    perfect_output(&long, &long_out);
    let r = hsfm(&["eval", s(&long_out), "--truth", s(&seed3)]);
    assert_eq!(r.status.code(), Some(1), "{}", text(&r.stderr));
    assert!(
        text(&r.stderr).contains("only 3 of the output's 10 stamps are in the truth"),
        "{}",
        text(&r.stderr)
    );
    let r = hsfm(&["eval", s(&bare), "--truth", s(&long)]);
    let err = text(&r.stderr);
    assert!(r.status.success(), "{err}");
    let mid = temp("wt-mid.mcap");
    simulate("rig2", 3, "0.2", &mid);
    let r = hsfm(&["eval", s(&bare), "--truth", s(&mid)]);
    let err = text(&r.stderr);
    assert!(r.status.success(), "{err}");
    assert!(
        err.contains("warning") && err.contains("1 of the output's 3 stamps are not in the truth"),
        "{err}"
    );
    for p in [seed3, seed4, rig4, long, out, bare, long_out, mid] {
        std::fs::remove_file(p).ok();
    }
}
