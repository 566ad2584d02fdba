//! `hsfm bench node` end to end, short: it re-runs itself inside a private loopback-only
//! network namespace (DESIGN §6), records a rig4 bag, plays it into `hsfm node` over DDS and
//! over iceoryx2, and reports the node's latencies and memory from the node's own summary.
//! Outside CI without `unshare` rights the test prints SKIPPED and passes; under CI it fails.

use std::process::{Command, Stdio};

use serde_json::Value;

#[test]
fn bench_node_reports_latency_per_transport() {
    let probe = Command::new("unshare")
        .args(["-n", "true"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status();
    if !probe.is_ok_and(|s| s.success()) {
        assert!(
            std::env::var_os("CI").is_none(),
            "cannot make a private network namespace (`unshare -n` as root); CI must run this"
        );
        eprintln!("SKIPPED: bench node needs `unshare -n` (root) for its private namespace");
        return;
    }
    let out = Command::new(env!("CARGO_BIN_EXE_hsfm"))
        .args(["bench", "node", "--seconds", "3", "--rate", "10", "--json"])
        .output()
        .expect("run hsfm bench node");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "hsfm bench node failed:\n{stderr}");
    let report: Value = serde_json::from_slice(&out.stdout).expect("one JSON object on stdout");
    let rows = report["rows"].as_array().expect("rows");
    let transports: Vec<&str> = rows
        .iter()
        .map(|r| r["transport"].as_str().expect("transport"))
        .collect();
    assert_eq!(transports, ["dds", "iceoryx2"]);
    for row in rows {
        let cold = &row["latency_ms"]["cold"];
        assert_eq!(cold["count"], 1, "one cold timestamp per run: {row}");
        let p50 = cold["p50_ms"].as_f64().expect("p50");
        assert!(p50 > 0.0 && p50.is_finite(), "{row}");
        assert!(cold["p99_ms"].as_f64().expect("p99") >= p50, "{row}");
        assert_eq!(row["frames_fed"], 30, "{row}");
        assert!(
            row["peak_mib"].as_f64().expect("peak memory") > 10.0,
            "{row}"
        );
    }
    assert!(
        report["full_p50_ratio_iceoryx2_over_dds"].is_number()
            || report["rows"][0]["latency_ms"]["full"].is_null(),
        "{report}"
    );
    eprintln!("{stderr}");
}
