//! The `hsfm` binary's command-line contract (DESIGN §3): every subcommand is listed, and a
//! subcommand that is not built yet exits with code 3 and says so. Change the expectations here
//! as subcommands land.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail by panicking"
)]

use std::process::{Command, Output};

const SUBCOMMANDS: [&str; 7] = [
    "demo", "simulate", "replay", "eval", "bench", "node", "feed",
];
const EXIT_USAGE: i32 = 2;
const EXIT_NOT_IMPLEMENTED: i32 = 3;

fn hsfm(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hsfm"))
        .args(args)
        .output()
        .expect("run the hsfm binary")
}

/// Runs `hsfm` with `args`, which must succeed and print one JSON object.
fn hsfm_json(args: &[&str]) -> serde_json::Value {
    let out = hsfm(args);
    assert!(out.status.success(), "{}", text(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

/// Runs `hsfm` with `args`, which must fail with a message naming `flag`.
fn assert_refused_naming(args: &[&str], flag: &str) {
    let bad = hsfm(args);
    assert!(!bad.status.success());
    assert!(text(&bad.stderr).contains(flag), "{}", text(&bad.stderr));
}

/// Runs `hsfm` with `args`, which must be a usage error (exit 2) whose message has `needle`.
fn assert_usage_error_naming(args: &[&str], needle: &str) {
    let bad = hsfm(args);
    assert_eq!(
        bad.status.code(),
        Some(EXIT_USAGE),
        "hsfm {args:?}: {bad:?}"
    );
    assert!(text(&bad.stderr).contains(needle), "{}", text(&bad.stderr));
}

/// The solve kinds of a `bench sequence` report, in its `times` order.
fn solve_kinds(report: &serde_json::Value) -> Vec<&str> {
    report["times"]
        .as_array()
        .expect("times")
        .iter()
        .filter_map(|t| t["kind"].as_str())
        .collect()
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

#[test]
fn help_lists_every_subcommand() {
    let out = hsfm(&["--help"]);
    assert!(out.status.success(), "{out:?}");
    let help = text(&out.stdout);
    for sub in SUBCOMMANDS {
        assert!(
            help.lines().any(|l| l.trim_start().starts_with(sub)),
            "`hsfm --help` does not list `{sub}`:\n{help}"
        );
    }
}

#[test]
fn version_prints_the_crate_version() {
    let out = hsfm(&["--version"]);
    assert!(out.status.success(), "{out:?}");
    assert_eq!(
        text(&out.stdout).trim(),
        format!("hsfm {}", env!("CARGO_PKG_VERSION"))
    );
}

#[test]
fn node_refuses_the_reference_mode_with_exit_3_saying_why_and_what_instead() {
    // The one file `hsfm node` writes is its `--summary-json` summary, once it has run.
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("cli_node_refused");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let summary = dir.join("summary.json");
    let cases: &[&[&str]] = &[&[
        "node",
        "--summary-json",
        summary.to_str().expect("utf-8"),
        "--ros-args",
        "-p",
        "cameras:=[cam0]",
        "-p",
        "solver.mode:=reference",
    ]];
    for args in cases {
        let out = hsfm(args);
        let err = text(&out.stderr);
        assert_eq!(
            out.status.code(),
            Some(EXIT_NOT_IMPLEMENTED),
            "hsfm {args:?}: {err}"
        );
        assert!(
            err.contains(&format!("hsfm {}", args[0]))
                && err.contains("solver.mode = reference is refused")
                && err.contains("minutes per joint solve")
                && err.contains("solver.mode:=fast")
                && err.contains("--mode reference"),
            "hsfm {args:?}: {err}"
        );
        // User output names no tracker entries.
        assert!(
            !err.to_lowercase().contains("issue"),
            "hsfm {args:?}: {err}"
        );
        assert!(out.stdout.is_empty(), "hsfm {args:?} printed on stdout");
    }
    // Nothing was written: no summary, nothing else in its folder.
    assert!(!summary.exists(), "{} written", summary.display());
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
}

#[test]
fn node_and_feed_refuse_bad_parameters_before_touching_the_network() {
    // Each fails before a DDS participant exists (no traffic), exit 1, naming what is wrong.
    let cases: &[(&[&str], &[&str])] = &[
        (
            &["node", "--ros-args", "-p", "world_frame:=w"],
            &["cameras", "-p cameras:="],
        ),
        (
            &[
                "node",
                "--ros-args",
                "-p",
                "cameras:=[cam0]",
                "-p",
                "sync.policy:=fuzzy",
            ],
            &["sync.policy", "fuzzy", "exact, approximate"],
        ),
        (
            &["node", "--ros-args", "--params-file", "/nonexistent/p.yaml"],
            &["/nonexistent/p.yaml"],
        ),
        (&["node", "stray"], &["stray", "--ros-args"]),
        (
            &["feed", "/nonexistent/in.mcap", "--transport", "dds"],
            &["/nonexistent/in.mcap"],
        ),
        (
            &["feed", "/nonexistent/in.mcap", "--transport", "iceoryx2"],
            &["/nonexistent/in.mcap"],
        ),
        (
            &[
                "node",
                "--ros-args",
                "-p",
                "cameras:=[cam0]",
                "-p",
                "pointmaps.transport:=iceoryx2",
                "-p",
                "iceoryx2.pointmaps_service:=hsfm/pointmaps",
            ],
            &["iceoryx2.pointmaps_service", "hsfm/pointmaps", "{camera}"],
        ),
    ];
    for (args, needles) in cases {
        let out = hsfm(args);
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "hsfm {args:?}: {err}");
        for n in *needles {
            assert!(err.contains(n), "hsfm {args:?}: `{err}` lacks `{n}`");
        }
    }
}

#[test]
fn usage_errors_exit_2() {
    let cases: &[&[&str]] = &[
        &[],
        &["frobnicate"],
        &["replay", "in.mcap"],
        &["bench", "solve", "--seeds", "4..2"],
        &["bench", "solve", "--seeds", "x"],
        &["feed", "in.mcap", "--transport", "zenoh"],
        &["bench", "calibrate", "--pointmap-size", "64"],
        &["bench"],
        &["bench", "frobnicate"],
        &["bench", "--json", "solve"],
        &["bench", "body", "--sim", "people.count=[2,2]"],
        &["bench", "replay", "--memory-seconds", "60,x"],
    ];
    for args in cases {
        let out = hsfm(args);
        assert_eq!(
            out.status.code(),
            Some(EXIT_USAGE),
            "hsfm {args:?}: {out:?}"
        );
    }
    let err = text(&hsfm(&["bench", "solve", "--seeds", "4..2"]).stderr);
    assert!(err.contains("expected A..B"), "{err}");
}

/// `bench calibrate` on both calibrated presets, 2 seeds at low resolution: every metric of
/// every row is finite beside the paper's value with its ratio and verdict (the tolerances
/// are the benchmark's business, not this test's); EgoHumans also reports M2's signature.
#[test]
fn bench_calibrate_prints_the_rows_beside_the_papers() {
    for (preset, rows) in [("egohumans", 2), ("egoexo", 1)] {
        let report = hsfm_json(&[
            "bench",
            "calibrate",
            "--preset",
            preset,
            "--seeds",
            "0..2",
            "--pointmap-size",
            "128x72",
            "--json",
        ]);
        assert_eq!(report["preset"], preset);
        let got = report["rows"].as_array().expect("rows");
        assert_eq!(got.len(), rows, "{preset}");
        for row in got {
            let checks = row["checks"].as_array().expect("checks");
            assert_eq!(checks.len(), 12);
            for check in checks {
                let ours = check["ours"].as_f64();
                assert!(ours.is_some_and(f64::is_finite), "{preset}: {check}");
                if let Some(paper) = check["paper"].as_f64() {
                    let ratio = check["ratio"].as_f64().expect("ratio");
                    assert!((ratio - ours.unwrap() / paper).abs() < 1e-9, "{check}");
                    assert!(check["pass"].is_boolean(), "{check}");
                }
            }
            assert!(row["passed"].as_u64() <= row["checked"].as_u64());
        }
        assert_eq!(report["signature"].is_object(), preset == "egohumans");
        assert_eq!(
            report["init_recipe"], "release",
            "the paper's rows' recipe by default"
        );
        assert_eq!(report["m2_mode"], "fast", "M2 by the fast mode by default");
    }
    assert_refused_naming(
        &["bench", "calibrate", "--preset", "rig4", "--seeds", "0..1"],
        "egohumans",
    );
    assert_usage_error_naming(
        &[
            "bench", "solve", "--preset", "rig4", "--seeds", "0..1", "--init", "ours",
        ],
        "--init applies to `bench calibrate`",
    );
    assert_usage_error_naming(
        &[
            "bench",
            "solve",
            "--preset",
            "rig4",
            "--seeds",
            "0..1",
            "--mode",
            "reference",
        ],
        "--mode applies to `bench calibrate`",
    );
}

/// A bad `--human-kernel` is a usage error that says what a kernel looks like; on another
/// bench target it is a usage error that names the target taking it.
#[test]
fn bench_solve_refuses_a_bad_human_kernel() {
    for (kernel, says) in [
        (
            "cauchy:0.1",
            "expected squared, geman-mcclure:SCALE or huber:SCALE",
        ),
        ("huber", "needs a scale"),
        ("geman-mcclure:-1", "finite and positive"),
        ("geman-mcclure:x", "not a number"),
    ] {
        let out = hsfm(&["bench", "solve", "--human-kernel", kernel]);
        assert_eq!(out.status.code(), Some(EXIT_USAGE), "{kernel}: {out:?}");
        assert!(
            text(&out.stderr).contains(says),
            "{kernel}: {}",
            text(&out.stderr)
        );
    }
    assert_usage_error_naming(
        &["bench", "scene", "--human-kernel", "huber:0.1"],
        "--human-kernel applies to `bench solve`",
    );
}

#[test]
fn bench_body_prints_one_json_object_with_units_in_keys() {
    let report = hsfm_json(&["bench", "body", "--json", "--budget-ms", "5"]);
    let models = report["models"].as_array().expect("models");
    assert_eq!(models.len(), 2);
    assert_eq!(models[0]["model"], "open_body");
    assert_eq!(models[1]["vertices"], 10475);
    for m in models {
        assert!(
            m["keypoints_jacobians_1_person"]["median_us"]
                .as_f64()
                .unwrap()
                > 0.0
        );
        assert!(m["speedup_vs_central_differences"].as_f64().unwrap() > 1.0);
    }
}

#[test]
fn bench_sequence_compares_warm_and_cold_solves_of_one_sequence() {
    let r = hsfm_json(&[
        "bench",
        "sequence",
        "--preset",
        "rig2",
        "--frames",
        "12",
        "--cold-every",
        "6",
        "--json",
    ]);
    assert_eq!(r["frames"], 12);
    assert_eq!(r["cold_every"], 6);
    assert_eq!(r["sampled_timestamps"], 2, "{r:#}");
    assert_eq!(r["identity_swaps"], 0, "{r:#}");
    let kinds = solve_kinds(&r);
    assert_eq!(kinds, ["cold", "keypoints-only"], "{r:#}");
    for table in ["warm_all", "warm_sampled", "cold_sampled"] {
        let w = r[table]["w_mpjpe_m"].as_f64().expect("W-MPJPE");
        assert!(w > 0.0 && w < 1.0, "{table}: {w}");
    }
    // The first timestamp is the same cold solve in both.
    assert!(
        r["warm_w_mpjpe_at_most_cold"].as_u64().unwrap_or(0) >= 1,
        "{r:#}"
    );
    let alpha = r["alpha_mean"].as_f64().expect("alpha");
    assert!(alpha > 1.0, "{alpha}");
}

/// A timestamp an ablation cannot solve is reported by seed, method and reason, and the bench
/// goes on: on rig4 seed 8 the first person alone is not seen by the reference camera and
/// another view, so the "1 human" ablation has no world initialisation. The seed's warm
/// timestamps are timed too, and its end is reported on stderr.
#[test]
fn bench_solve_reports_a_failed_ablation_and_goes_on() {
    let out = hsfm(&[
        "bench",
        "solve",
        "--preset",
        "rig4",
        "--seeds",
        "8..9",
        "--reference-iterations",
        "1",
        "--json",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    // Each finished seed is a progress line on stderr; stdout stays one JSON object.
    let progress = text(&out.stderr);
    assert!(
        progress.contains("bench solve: seed 8 (1/1) in "),
        "{progress}"
    );
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(r["seeds"], 1, "{r:#}");
    let failures: Vec<&str> = r["failures"]
        .as_array()
        .expect("failures")
        .iter()
        .filter_map(|f| f.as_str())
        .collect();
    assert!(
        failures
            .iter()
            .any(|f| f.starts_with("seed 8, 1 human") && f.contains("reference camera")),
        "{failures:?}"
    );
    let rows = r["rows"].as_array().expect("rows");
    let fast = rows
        .iter()
        .find(|row| row["method"] == "HSfM (fast)")
        .expect("fast row");
    assert!(fast["metrics"]["w_mpjpe_m"].as_f64().is_some(), "{fast:#}");
    // Timestamps 3, 6 and 9 bring new pointmaps: three warm joint solves, timed and scored.
    assert_eq!(r["warm_timestamps"], 10, "{r:#}");
    assert_eq!(r["warm_joint_timestamps"], 3, "{r:#}");
    assert!(
        r["warm_joint_ms_p50"].as_f64().is_some_and(|ms| ms > 0.0),
        "{r:#}"
    );
    let w = r["warm_joint_w_mpjpe_m"]
        .as_f64()
        .expect("warm joint W-MPJPE");
    assert!(w < 0.5, "{w}");
}

/// `--pointmaps-every` brings warm joint timestamps into a short sequence; a bad value is
/// refused by name.
#[test]
fn bench_sequence_takes_the_pointmap_period() {
    let r = hsfm_json(&[
        "bench",
        "sequence",
        "--preset",
        "rig2",
        "--frames",
        "8",
        "--cold-every",
        "8",
        "--pointmaps-every",
        "0.3",
        "--json",
    ]);
    assert_eq!(r["pointmap_every_s"], 0.3, "{r:#}");
    let kinds = solve_kinds(&r);
    assert!(kinds.contains(&"full (warm joint)"), "{kinds:?}");
    assert_refused_naming(
        &["bench", "sequence", "--pointmaps-every", "0"],
        "--pointmaps-every",
    );
}

/// `--keypoints-iterations` sets the keypoints-only timestamps' LM budget (reported back), each
/// kind's time is also given against the independent cold solves' median, and 0 iterations
/// is refused by name.
#[test]
fn bench_sequence_takes_the_keypoints_iterations() {
    let r = hsfm_json(&[
        "bench",
        "sequence",
        "--preset",
        "rig2",
        "--frames",
        "6",
        "--cold-every",
        "3",
        "--keypoints-iterations",
        "1",
        "--json",
    ]);
    assert_eq!(r["keypoints_iterations"], 1, "{r:#}");
    let times = r["times"].as_array().expect("times");
    let cold_p50 = r["cold_ms_p50"].as_f64().expect("cold p50");
    for t in times {
        let (p50, ratio) = (
            t["p50_ms"].as_f64().expect("p50"),
            t["p50_over_cold_p50"].as_f64().expect("ratio"),
        );
        assert!(
            (ratio - p50 / cold_p50).abs() <= 1e-9 * ratio.abs(),
            "{t:#}"
        );
    }
    assert_refused_naming(
        &["bench", "sequence", "--keypoints-iterations", "0"],
        "--keypoints-iterations",
    );
}

#[test]
fn demo_writes_its_bags_metrics_and_picture() {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("cli_demo");
    let _ = std::fs::remove_dir_all(&dir);
    let out = hsfm(&[
        "demo",
        "--seconds",
        "0.4",
        "--out",
        dir.to_str().expect("utf-8"),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    for name in ["in.mcap", "out.mcap", "metrics.json", "demo.png"] {
        assert!(dir.join(name).is_file(), "{name} missing");
        assert!(stdout.contains(name), "{stdout}");
    }
    assert!(
        stdout.contains("W-MPJPE") && stdout.contains("Foxglove"),
        "{stdout}"
    );
    let metrics: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("metrics.json")).expect("json"))
            .expect("parses");
    assert_eq!(metrics["timestamps_evaluated"], 12);
}

#[test]
fn replay_names_a_missing_input_bag_and_exits_1() {
    let out = hsfm(&[
        "replay",
        "/nonexistent/in.mcap",
        "--out",
        "/tmp/hsfm-never.mcap",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = text(&out.stderr);
    assert!(err.contains("/nonexistent/in.mcap"), "{err}");
    assert!(!std::path::Path::new("/tmp/hsfm-never.mcap").exists());
}

#[test]
fn bench_body_names_a_missing_model_file() {
    let out = hsfm(&[
        "bench",
        "body",
        "--body-model",
        "/nonexistent/SMPLX_NEUTRAL.npz",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = text(&out.stderr);
    assert!(err.contains("/nonexistent/SMPLX_NEUTRAL.npz"), "{err}");
}

#[test]
fn parameter_messages_name_the_valid_range() {
    let dir = std::env::temp_dir().join(format!("hsfm-cli-params-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("huge.yaml");
    std::fs::write(
        &file,
        "hsfm:\n  ros__parameters:\n    cameras: [cam0]\n    sync:\n      queue_size: 100000000000000000000\n",
    )
    .unwrap();
    let file_arg = file.display().to_string();
    let cases: Vec<(Vec<&str>, Vec<&str>)> = vec![
        (
            vec!["-p", "world_frame:=''"],
            vec!["world_frame", "non-empty TF frame id", "hsfm_world"],
        ),
        (
            vec!["-p", "sync.queue_size:=1000000000000"],
            vec!["sync.queue_size", "1000000000000", "an integer in 1..=1024"],
        ),
        (
            vec!["-p", "sync.queue_size:=100000000000000000000"],
            vec!["sync.queue_size", "does not fit in a 64-bit"],
        ),
        (
            vec!["--params-file", &file_arg],
            vec![
                "huge.yaml",
                "line 5",
                "100000000000000000000",
                "does not fit in 64 bits",
            ],
        ),
        (
            vec!["-p", "limits.max_cameras:=2", "-p", "cameras:=[a, b, c]"],
            vec!["cameras", "3 cameras", "limits.max_cameras = 2"],
        ),
    ];
    for (extra, needles) in cases {
        let mut args = vec!["node", "--ros-args", "-p", "cameras:=[cam0]"];
        args.extend(extra);
        let out = hsfm(&args);
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "hsfm {args:?}: {err}");
        for n in needles {
            assert!(err.contains(n), "hsfm {args:?}: `{err}` lacks `{n}`");
        }
        assert!(!err.contains("u128"), "hsfm {args:?}: {err}");
    }
    std::fs::remove_dir_all(dir).ok();
}

/// Every `hsfm bench …` command line the documentation shows (README, docs/, launch_configs/,
/// examples/ and the library's doc comments; docs/cli.md's table rows without the `hsfm`), as
/// the binary parses it: each is run with a flag no target has appended, and must be refused
/// for that flag alone, so everything before it parsed (clap parses left to right and stops
/// at the first error; nothing is run). Synopses are expanded: `[...]` is optional (taken),
/// `a|b` takes each target and a value's first alternative, placeholders get sample values.
#[test]
fn documented_bench_command_lines_parse() {
    const SENTINEL: &str = "--not-a-flag-of-any-target";
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = vec![root.join("README.md")];
    for dir in ["docs", "launch_configs", "examples", "src"] {
        collect_files(&root.join(dir), &mut files);
    }
    let mut lines = std::collections::BTreeSet::new();
    for file in &files {
        let Ok(doc) = std::fs::read_to_string(file) else {
            continue;
        };
        let bare_bench = file.ends_with("docs/cli.md");
        for command in documented_bench_commands(&doc, bare_bench) {
            lines.extend(expand_synopsis(&command));
        }
    }
    assert!(
        lines.len() >= 20,
        "only {} command lines found: {lines:?}",
        lines.len()
    );
    for target in [
        "body",
        "scene",
        "solve",
        "sequence",
        "replay",
        "node",
        "calibrate",
    ] {
        assert!(
            lines
                .iter()
                .any(|l| l.get(1).map(String::as_str) == Some(target)),
            "no documented `hsfm bench {target}`"
        );
    }
    for line in &lines {
        let mut args: Vec<&str> = line.iter().map(String::as_str).collect();
        args.push(SENTINEL);
        let out = hsfm(&args);
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(EXIT_USAGE), "hsfm {args:?}: {err}");
        assert!(
            err.contains(&format!("unexpected argument '{SENTINEL}'")),
            "`hsfm {}` does not parse: {err}",
            line.join(" ")
        );
    }
}

/// The files under `dir` (docs, sources, configurations), recursively; not the binary's own
/// sources, whose tests hold command lines that must fail.
fn collect_files(dir: &std::path::Path, files: &mut Vec<std::path::PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() && !path.ends_with("src/bin") {
            collect_files(&path, files);
        } else if path
            .extension()
            .is_some_and(|e| ["md", "rs", "yaml", "txt"].iter().any(|x| e == *x))
        {
            files.push(path);
        }
    }
}

/// The `bench …` commands (without `hsfm`) of a document: lines that start with `hsfm bench`
/// (a trailing `# comment` cut), and code spans `` `hsfm bench …` `` (and `` `bench …` `` where
/// `bare_bench`), also where a span runs across a line break of a paragraph or doc comment.
fn documented_bench_commands(doc: &str, bare_bench: bool) -> Vec<String> {
    let mut commands = Vec::new();
    for line in doc.lines() {
        if let Some(rest) = line.trim().strip_prefix("hsfm bench ") {
            let rest = rest.split(" #").next().unwrap_or(rest);
            commands.push(format!("bench {rest}"));
        }
    }
    // Line breaks out, with what starts a doc comment or comment line.
    let joined: String = doc
        .lines()
        .map(|l| {
            let l = l.trim_start();
            ["//!", "///", "//", "#"]
                .iter()
                .find_map(|p| l.strip_prefix(p))
                .unwrap_or(l)
                .trim()
        })
        .collect::<Vec<_>>()
        .join(" ");
    for (k, span) in joined.split('`').enumerate() {
        if k % 2 == 0 {
            continue; // outside a code span
        }
        if let Some(rest) = span.strip_prefix("hsfm bench ") {
            commands.push(format!("bench {rest}"));
        } else if bare_bench && span.starts_with("bench ") {
            commands.push(span.to_string());
        }
    }
    commands
}

/// A synopsis as argument lists: brackets dropped, `...` and `…` dropped, `a|b` in the
/// target's place taken one by one (a value's first alternative), placeholders given values.
fn expand_synopsis(command: &str) -> Vec<Vec<String>> {
    let sample = |word: &str| -> String {
        match word {
            "N" | "S" | "K" | "HZ" | "MS" => "1".into(),
            "NAME" | "P" => "rig4".into(),
            "A..B" => "0..2".into(),
            "LIST" => "1,2".into(),
            "WxH" => "128x72".into(),
            "KERNEL" => "huber:0.1".into(),
            "PATH=VALUE" => "people.count=[2,2]".into(),
            "PATH" => "model.npz".into(),
            _ => word.split('|').next().unwrap_or(word).to_string(),
        }
    };
    let words: Vec<String> = command
        .replace("\\|", "|")
        .replace(['[', ']'], " ")
        .split_whitespace()
        .filter(|w| !["...", "…"].contains(w))
        .map(str::to_string)
        .collect();
    // `hsfm bench --help`, `hsfm bench TARGET --help`: no command line.
    if words.iter().any(|w| w == "--help") {
        return Vec::new();
    }
    let Some(targets) = words
        .get(1)
        .filter(|t| t.chars().all(|c| c.is_ascii_lowercase() || c == '|'))
    else {
        return Vec::new();
    };
    targets
        .split('|')
        .map(|target| {
            let mut args = vec!["bench".to_string(), target.to_string()];
            args.extend(words[2..].iter().map(|w| sample(w)));
            args
        })
        .collect()
}
