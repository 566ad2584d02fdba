//! `hsfm bench node`: the live node's latency, from the last input of a timestamp sent to its
//! outputs published, for keypoints-only and joint timestamps, with pointmaps (and images)
//! over DDS and over iceoryx2 in the same run, and the node's memory over the run.
//!
//! One simulated bag (`rig4` by default, 30 Hz, pointmaps at the preset's rate) is played in
//! real time by `hsfm feed` into `hsfm node` — this executable, as child processes — once per
//! transport. The node measures the latencies itself (DDS source timestamps and iceoryx2 send
//! times are on this host's clock) and writes them with its closing summary
//! (`--summary-json`); the resident memory of the node is sampled every second. DDS must not
//! leave the machine: the caller runs this inside a private loopback-only network namespace
//! ([`crate::bench::node::enter_private_netns`]).

use std::fmt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use serde::Serialize;

use super::BenchError;
use crate::body::BodyModel;
use crate::progress::ProgressSink;
use crate::sim::SimConfig;
use crate::simbag::record_simulation;

/// Set in the re-executed process inside the private network namespace.
pub const INSIDE_NETNS: &str = "HSFM_BENCH_IN_PRIVATE_NETNS";

/// Inside a fresh network namespace: loopback up with multicast (DDS discovery), then the
/// command (`bash -c NETNS_SCRIPT _ CMD ARGS…`). The DDS tests use it too.
pub const NETNS_SCRIPT: &str = "ip link set lo up && ip link set lo multicast on && \
                            ip route add 224.0.0.0/4 dev lo && exec \"$@\"";

/// Whether this process runs inside the namespace made by [`enter_private_netns`].
pub fn inside_private_netns() -> bool {
    std::env::var_os(INSIDE_NETNS).is_some()
}

/// Re-runs this executable with `args` inside a private network namespace that has only
/// loopback (`unshare -n`, needs root and `ip` from iproute2), and returns its exit status.
pub fn enter_private_netns(args: &[String]) -> Result<ExitStatus, BenchError> {
    let exe = std::env::current_exe()
        .map_err(|e| BenchError::Other(format!("finding this executable: {e}")))?;
    Command::new("unshare")
        .args(["-n", "bash", "-c", NETNS_SCRIPT, "_"])
        .arg(exe)
        .args(args)
        .env(INSIDE_NETNS, "1")
        .status()
        .map_err(|e| {
            BenchError::Other(format!(
                "bench node runs DDS only inside a private network namespace: starting \
                 `unshare -n` failed ({e}); it needs root and `ip` (iproute2)"
            ))
        })
}

/// What to run.
#[derive(Debug, Clone)]
pub struct NodeBenchOptions {
    /// Simulation preset recorded into the bag, e.g. `rig4`.
    pub preset: String,
    /// Seed of the simulation.
    pub seed: u64,
    /// Length of the bag, seconds.
    pub seconds: f64,
    /// Frame rate of the bag, frames per second.
    pub fps: f64,
    /// Where the bag, the summaries and the processes' stderr go.
    pub dir: PathBuf,
    /// The `hsfm` executable to start as node and feeder.
    pub exe: PathBuf,
}

/// One transport's run.
#[derive(Debug, Clone, Serialize)]
pub struct NodeBenchRow {
    /// Pointmap transport of the run: `dds` or `iceoryx2`.
    pub transport: String,
    /// Frames (timestamps) in the bag fed to the node.
    pub frames_fed: u64,
    /// Pointmap pairs in the bag.
    pub pointmaps_fed: u64,
    /// Pointmap pairs the node received (after the transport).
    pub pointmaps_received: u64,
    /// The node summary's `frames_solved`: frames solved per solve kind.
    pub frames_solved: serde_json::Value,
    /// Frames the node skipped because solving fell behind.
    pub frames_skipped: u64,
    /// Per solve kind: count, p50, p95, p99, max (ms), from the node's summary.
    pub latency_ms: serde_json::Value,
    /// The node summary's `inputs_dropped`: inputs refused per reason.
    pub inputs_dropped: serde_json::Value,
    /// Mean resident memory of the node over the second quarter of the run (after start-up),
    /// MiB.
    pub rss_mib_second_quarter: Option<f64>,
    /// Mean resident memory of the node over the last quarter of the run, MiB.
    pub rss_mib_last_quarter: Option<f64>,
    /// Peak resident memory of the node (VmHWM), MiB.
    pub peak_mib: Option<f64>,
}

/// The report of `hsfm bench node`: one row per pointmap transport.
#[derive(Debug, Clone, Serialize)]
pub struct NodeBenchReport {
    /// Simulation preset run.
    pub preset: String,
    /// Length of the bag, seconds.
    pub seconds: f64,
    /// Frame rate of the bag, frames per second.
    pub fps: f64,
    /// Seconds between pointmap groups in the bag.
    pub pointmap_every_s: f64,
    /// Pointmap resolution of the simulation ([`crate::sim::PointmapSize`], debug-formatted).
    pub pointmap_size: String,
    /// One row per transport, DDS first.
    pub rows: Vec<NodeBenchRow>,
    /// Median latency of joint (cold or full) timestamps, iceoryx2 over DDS.
    pub full_p50_ratio_iceoryx2_over_dds: Option<f64>,
    /// Median latency of keypoints-only timestamps, iceoryx2 over DDS.
    pub keypoints_p50_ratio_iceoryx2_over_dds: Option<f64>,
}

/// A child process killed when dropped.
struct Running {
    name: String,
    child: Child,
    stderr: PathBuf,
}

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Running {
    fn start(name: String, cmd: &mut Command, dir: &Path) -> Result<Self, BenchError> {
        let stderr = dir.join(format!("{name}.stderr"));
        let file = std::fs::File::create(&stderr)
            .map_err(|e| BenchError::Other(format!("creating {}: {e}", stderr.display())))?;
        let child = cmd
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(file)
            .spawn()
            .map_err(|e| BenchError::Other(format!("starting {name}: {e}")))?;
        Ok(Self {
            name,
            child,
            stderr,
        })
    }

    fn stderr_text(&self) -> String {
        std::fs::read_to_string(&self.stderr).unwrap_or_default()
    }

    fn fail(&self, what: &str) -> BenchError {
        BenchError::Other(format!(
            "{what}; {} said:\n{}",
            self.name,
            self.stderr_text()
        ))
    }
}

/// Resident memory of a process, MiB.
fn rss_mib(pid: u32) -> Option<f64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Runs the benchmark (inside the private network namespace); recording the bag and playing
/// it per transport are notes to `progress`.
pub fn bench_node(
    options: &NodeBenchOptions,
    body: &BodyModel,
    progress: &mut dyn ProgressSink,
) -> Result<NodeBenchReport, BenchError> {
    std::fs::create_dir_all(&options.dir)
        .map_err(|e| BenchError::Other(format!("creating {}: {e}", options.dir.display())))?;
    let mut config = SimConfig::preset(&options.preset)?;
    config.seconds = options.seconds;
    config.fps = options.fps;
    let pointmap_every_s = config.pointmap_every_s;
    let pointmap_size = format!("{:?}", config.pointmap_size);
    let bag = options.dir.join("node_bench_in.mcap");
    progress.note(&format!(
        "hsfm bench node: recording {} s of {} at {} Hz …",
        options.seconds, options.preset, options.fps
    ));
    let recorded = record_simulation(config, body, options.seed, &bag, |_, _| {})
        .map_err(|e| BenchError::Other(format!("recording the bench bag: {e}")))?;
    // The simulator names its cameras cam0, cam1, … (`sim::cameras`).
    let cameras: Vec<String> = (0..recorded.cameras).map(|k| format!("cam{k}")).collect();
    let mut pointmaps_fed = 0u64;
    for m in crate::bag::BagReader::open(&bag)
        .map_err(|e| BenchError::Other(format!("reading the bench bag: {e}")))?
    {
        let m = m.map_err(|e| BenchError::Other(format!("reading the bench bag: {e}")))?;
        pointmaps_fed += u64::from(m.topic().ends_with("/pointmaps"));
    }
    let mut rows = Vec::new();
    for transport in ["dds", "iceoryx2"] {
        progress.note(&format!(
            "hsfm bench node: {transport}: playing the bag in real time …"
        ));
        rows.push(run_transport(
            options,
            &bag,
            &cameras,
            transport,
            (recorded.frames as u64, pointmaps_fed),
        )?);
    }
    let p50 = |row: &NodeBenchRow, kinds: &[&str]| -> Option<f64> {
        kinds
            .iter()
            .filter_map(|k| {
                let t = row.latency_ms.get(k)?;
                Some((t.get("count")?.as_f64()?, t.get("p50_ms")?.as_f64()?))
            })
            .max_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, p)| p)
    };
    let ratio = |kinds: &[&str]| match (p50(&rows[1], kinds), p50(&rows[0], kinds)) {
        (Some(a), Some(b)) if b > 0.0 => Some(a / b),
        _ => None,
    };
    Ok(NodeBenchReport {
        preset: options.preset.clone(),
        seconds: options.seconds,
        fps: options.fps,
        pointmap_every_s,
        pointmap_size,
        full_p50_ratio_iceoryx2_over_dds: ratio(&["full", "cold"]),
        keypoints_p50_ratio_iceoryx2_over_dds: ratio(&["keypoints_only"]),
        rows,
    })
}

fn run_transport(
    options: &NodeBenchOptions,
    bag: &Path,
    cameras: &[String],
    transport: &str,
    (frames_fed, pointmaps_fed): (u64, u64),
) -> Result<NodeBenchRow, BenchError> {
    let summary_path = options.dir.join(format!("node_{transport}.json"));
    let _ = std::fs::remove_file(&summary_path);
    // Unique service names: /dev/shm is shared with every namespace of the host.
    let prefix = format!("hsfm_bench{}", std::process::id());
    let pointmaps_service = format!("{prefix}/{{camera}}/pointmaps");
    let images_service = format!("{prefix}/{{camera}}/image");
    let mut node_cmd = Command::new(&options.exe);
    node_cmd
        .arg("node")
        .arg("--summary-json")
        .arg(&summary_path)
        .args([
            "--ros-args",
            "-p",
            &format!("cameras:=[{}]", cameras.join(",")),
            "-p",
            &format!("pointmaps.transport:={transport}"),
            "-p",
            &format!("iceoryx2.pointmaps_service:={pointmaps_service}"),
            "-p",
            &format!("iceoryx2.images_service:={images_service}"),
        ])
        .env("ROS_DOMAIN_ID", "0");
    let mut node = Running::start(format!("node_{transport}"), &mut node_cmd, &options.dir)?;
    let pid = node.child.id();
    let mut feed_cmd = Command::new(&options.exe);
    feed_cmd
        .arg("feed")
        .arg(bag)
        .args([
            "--transport",
            transport,
            "--wait",
            "20",
            "--pointmaps-service",
            &pointmaps_service,
            "--images-service",
            &images_service,
        ])
        .env("ROS_DOMAIN_ID", "0");
    let mut feed = Running::start(format!("feed_{transport}"), &mut feed_cmd, &options.dir)?;
    let started = Instant::now();
    let mut rss: Vec<(f64, f64)> = Vec::new();
    let limit = Duration::from_secs_f64(options.seconds + 120.0);
    loop {
        if let Ok(Some(status)) = feed.child.try_wait() {
            if !status.success() {
                return Err(feed.fail(&format!("hsfm feed ({transport}) exited with {status}")));
            }
            break;
        }
        if let Ok(Some(status)) = node.child.try_wait() {
            return Err(node.fail(&format!(
                "hsfm node ({transport}) exited early with {status}"
            )));
        }
        if started.elapsed() > limit {
            return Err(feed.fail(&format!(
                "hsfm feed ({transport}) did not finish within {} s",
                limit.as_secs()
            )));
        }
        if let Some(m) = rss_mib(pid) {
            rss.push((started.elapsed().as_secs_f64(), m));
        }
        std::thread::sleep(Duration::from_millis(1000));
    }
    // Let the solver finish the last frames, then stop the node as a user would.
    std::thread::sleep(Duration::from_secs(5));
    // SAFETY: kill(2) with a child's pid and SIGTERM; the child is ours and still running.
    unsafe {
        libc::kill(pid as libc::pid_t, libc::SIGTERM);
    }
    let stop_deadline = Instant::now() + Duration::from_secs(60);
    let status = loop {
        if let Ok(Some(status)) = node.child.try_wait() {
            break status;
        }
        if Instant::now() > stop_deadline {
            return Err(node.fail("hsfm node did not stop within 60 s of SIGTERM"));
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    if !status.success() {
        return Err(node.fail(&format!("hsfm node ({transport}) exited with {status}")));
    }
    let text = std::fs::read_to_string(&summary_path).map_err(|e| {
        node.fail(&format!(
            "the node wrote no summary {}: {e}",
            summary_path.display()
        ))
    })?;
    let summary: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| BenchError::Other(format!("{}: {e}", summary_path.display())))?;
    let run_s = rss.last().map_or(0.0, |(t, _)| *t);
    let window = |from: f64, to: f64| -> Vec<f64> {
        rss.iter()
            .filter(|(t, _)| *t >= from * run_s && *t <= to * run_s)
            .map(|(_, m)| *m)
            .collect()
    };
    Ok(NodeBenchRow {
        transport: transport.into(),
        frames_fed,
        pointmaps_fed,
        pointmaps_received: summary["inputs_received"]
            .as_object()
            .map(|topics| {
                topics
                    .iter()
                    .filter(|(topic, _)| topic.ends_with("/pointmaps"))
                    .filter_map(|(_, n)| n.as_u64())
                    .sum()
            })
            .unwrap_or(0),
        frames_solved: summary["frames_solved"].clone(),
        frames_skipped: summary["frames_skipped"].as_u64().unwrap_or(0),
        latency_ms: summary["latency_ms"].clone(),
        inputs_dropped: summary["inputs_dropped"].clone(),
        rss_mib_second_quarter: mean(&window(0.25, 0.5)),
        rss_mib_last_quarter: mean(&window(0.75, 1.0)),
        peak_mib: summary["peak_memory_mib"].as_f64(),
    })
}

impl fmt::Display for NodeBenchReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "hsfm bench node: {} for {} s at {} Hz, pointmaps every {} s ({}); latency = last \
             input of a timestamp sent → its outputs published",
            self.preset, self.seconds, self.fps, self.pointmap_every_s, self.pointmap_size
        )?;
        writeln!(
            f,
            "  {:<9} {:<15} {:>6} {:>9} {:>9} {:>9}",
            "transport", "kind", "frames", "p50 ms", "p99 ms", "max ms"
        )?;
        for row in &self.rows {
            if let Some(kinds) = row.latency_ms.as_object() {
                for (kind, t) in kinds {
                    let g = |k: &str| t.get(k).and_then(|v| v.as_f64()).unwrap_or(f64::NAN);
                    writeln!(
                        f,
                        "  {:<9} {:<15} {:>6} {:>9.1} {:>9.1} {:>9.1}",
                        row.transport,
                        kind,
                        g("count"),
                        g("p50_ms"),
                        g("p99_ms"),
                        g("max_ms")
                    )?;
                }
            }
        }
        for row in &self.rows {
            let o = |v: Option<f64>| v.map_or("n/a".to_string(), |x| format!("{x:.0}"));
            writeln!(
                f,
                "  {}: {} frames fed, {} skipped (solver behind, newest won); pointmap pairs \
                 received {} of {}; dropped {}; node RSS {} MiB (2nd quarter) → {} MiB (last \
                 quarter), peak {} MiB",
                row.transport,
                row.frames_fed,
                row.frames_skipped,
                row.pointmaps_received,
                row.pointmaps_fed,
                row.inputs_dropped,
                o(row.rss_mib_second_quarter),
                o(row.rss_mib_last_quarter),
                o(row.peak_mib)
            )?;
        }
        let r = |v: Option<f64>| v.map_or("n/a".to_string(), |x| format!("{x:.2}"));
        writeln!(
            f,
            "  median latency iceoryx2 / DDS: joint timestamps {}, keypoints-only {}",
            r(self.full_p50_ratio_iceoryx2_over_dds),
            r(self.keypoints_p50_ratio_iceoryx2_over_dds)
        )
    }
}
