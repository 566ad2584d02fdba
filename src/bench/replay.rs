//! `hsfm bench replay`: replay throughput of simulated bags (keypoints-only and with pointmaps
//! at the preset's rate) and peak memory of a short versus a ten-times-longer bag.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::{peak_memory_mib, BenchError};
use crate::body::BodyModel;
use crate::pipeline::replay::{replay, ReplayOptions, ReplaySummary, TimeStats};
use crate::sim::SimConfig;
use crate::simbag::record_simulation;

/// What to replay.
#[derive(Debug, Clone)]
pub struct ReplayBenchOptions {
    /// Simulation preset recorded, e.g. `rig4`.
    pub preset: String,
    /// Seed of the simulations.
    pub seed: u64,
    /// Length of the throughput bags, seconds.
    pub seconds: f64,
    /// Lengths of the two memory bags (seconds; keypoints only after the first frame, at
    /// `memory_fps`); empty skips the memory comparison.
    pub memory_seconds: Vec<f64>,
    /// Frame rate of the memory bags, frames per second.
    pub memory_fps: f64,
    /// Where the bags go.
    pub dir: PathBuf,
}

impl Default for ReplayBenchOptions {
    fn default() -> Self {
        Self {
            preset: "rig4".into(),
            seed: 0,
            seconds: 10.0,
            memory_seconds: vec![60.0, 600.0],
            memory_fps: 10.0,
            dir: PathBuf::from("target/bench_replay"),
        }
    }
}

/// One replayed bag.
#[derive(Debug, Clone, Serialize)]
pub struct ReplayRow {
    pub name: String,
    pub seconds: f64,
    pub frames: u64,
    pub bag_mib: f64,
    pub wall_s: f64,
    pub frames_per_s: f64,
    /// Solve times per kind.
    pub solve_time: std::collections::BTreeMap<String, TimeStats>,
    /// Peak resident memory of the process after this replay (VmHWM, reset before it when the
    /// kernel allows).
    pub peak_mib: Option<f64>,
}

/// The report of `hsfm bench replay`.
#[derive(Debug, Clone, Serialize)]
pub struct ReplayBenchReport {
    /// Simulation preset run.
    pub preset: String,
    /// Threads of the rayon pool the replays ran on.
    pub threads: usize,
    /// The throughput bags: keypoints only, and full (pointmaps at the preset's period).
    pub throughput: Vec<ReplayRow>,
    /// The memory bags, shortest first (keypoints only after the first frame, no images).
    pub memory: Vec<ReplayRow>,
    /// Peak memory of the longest memory bag over the shortest.
    pub memory_ratio: Option<f64>,
}

/// Resets VmHWM to the current RSS (Linux ≥ 4.0: write 5 to clear_refs); false if refused.
fn reset_peak_memory() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

fn run_one(
    name: &str,
    config: SimConfig,
    body: &BodyModel,
    seed: u64,
    path: &Path,
) -> Result<ReplayRow, BenchError> {
    let seconds = config.seconds;
    let rec = record_simulation(config, body, seed, path, |_, _| {})
        .map_err(|e| BenchError::Other(format!("recording {}: {e}", path.display())))?;
    let out = path.with_extension("out.mcap");
    reset_peak_memory();
    let summary: ReplaySummary = replay(path, &out, body, &ReplayOptions::default())
        .map_err(|e| BenchError::Other(format!("replaying {}: {e}", path.display())))?;
    let peak_mib = peak_memory_mib();
    let _ = std::fs::remove_file(&out);
    let _ = std::fs::remove_file(path);
    Ok(ReplayRow {
        name: name.into(),
        seconds,
        frames: summary.frames,
        bag_mib: rec.bytes as f64 / (1024.0 * 1024.0),
        wall_s: summary.wall_s,
        frames_per_s: summary.frames_per_s,
        solve_time: summary.solve_time,
        peak_mib,
    })
}

/// Records and replays the throughput bags and the memory bags of `options` under
/// `options.dir` (each removed after its replay) and reports speed and peak memory.
///
/// # Errors
///
/// [`BenchError::Other`] if a bag cannot be recorded or replayed, or the directory made;
/// [`BenchError::Sim`] for an unknown preset.
pub fn bench_replay(
    options: &ReplayBenchOptions,
    body: &BodyModel,
) -> Result<ReplayBenchReport, BenchError> {
    std::fs::create_dir_all(&options.dir)
        .map_err(|e| BenchError::Other(format!("{}: {e}", options.dir.display())))?;
    let preset = || SimConfig::preset(&options.preset);
    let mut throughput = Vec::new();
    let mut keypoints = preset()?;
    keypoints.seconds = options.seconds;
    keypoints.pointmap_every_s = 0.0;
    throughput.push(run_one(
        "keypoints-only (pointmaps at t = 0)",
        keypoints,
        body,
        options.seed,
        &options.dir.join("keypoints.mcap"),
    )?);
    let mut full = preset()?;
    full.seconds = options.seconds;
    let every = full.pointmap_every_s;
    throughput.push(run_one(
        &format!("full (pointmaps every {every} s)"),
        full,
        body,
        options.seed,
        &options.dir.join("full.mcap"),
    )?);
    let mut memory = Vec::new();
    for &seconds in &options.memory_seconds {
        let mut c = preset()?;
        c.seconds = seconds;
        c.fps = options.memory_fps;
        c.pointmap_every_s = 0.0;
        c.images = false;
        memory.push(run_one(
            &format!("{seconds} s at {} Hz", options.memory_fps),
            c,
            body,
            options.seed,
            &options.dir.join(format!("memory_{seconds}.mcap")),
        )?);
    }
    let memory_ratio = match (memory.first(), memory.last()) {
        (Some(a), Some(b)) if memory.len() > 1 => match (a.peak_mib, b.peak_mib) {
            (Some(x), Some(y)) if x > 0.0 => Some(y / x),
            _ => None,
        },
        _ => None,
    };
    Ok(ReplayBenchReport {
        preset: options.preset.clone(),
        threads: rayon::current_num_threads(),
        throughput,
        memory,
        memory_ratio,
    })
}

fn fmt_row(f: &mut fmt::Formatter<'_>, r: &ReplayRow) -> fmt::Result {
    let p50 = |k: &str| {
        r.solve_time
            .get(k)
            .map_or("-".to_string(), |t| format!("{:.1}", t.p50_ms))
    };
    let p95 = |k: &str| {
        r.solve_time
            .get(k)
            .map_or("-".to_string(), |t| format!("{:.1}", t.p95_ms))
    };
    writeln!(
        f,
        "  {:<38} {:>7.1} {:>7} {:>9.1} {:>8.2} {:>9.1} {:>9} {:>9} {:>9} {:>9}",
        r.name,
        r.seconds,
        r.frames,
        r.bag_mib,
        r.wall_s,
        r.frames_per_s,
        p50("keypoints_only"),
        p95("keypoints_only"),
        p50("cold"),
        r.peak_mib.map_or("-".to_string(), |m| format!("{m:.0}")),
    )
}

impl fmt::Display for ReplayBenchReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "bench replay: preset {}, {} threads",
            self.preset, self.threads
        )?;
        let head = |f: &mut fmt::Formatter<'_>| {
            writeln!(
                f,
                "  {:<38} {:>7} {:>7} {:>9} {:>8} {:>9} {:>9} {:>9} {:>9} {:>9}",
                "bag",
                "bag s",
                "frames",
                "bag MiB",
                "wall s",
                "frames/s",
                "kp p50ms",
                "kp p95ms",
                "cold ms",
                "peak MiB"
            )
        };
        writeln!(f, "throughput")?;
        head(f)?;
        for r in &self.throughput {
            fmt_row(f, r)?;
        }
        if !self.memory.is_empty() {
            writeln!(f, "memory (keypoints only, no images)")?;
            head(f)?;
            for r in &self.memory {
                fmt_row(f, r)?;
            }
            if let Some(x) = self.memory_ratio {
                writeln!(f, "  peak memory, longest / shortest bag: {x:.3}")?;
            }
        }
        Ok(())
    }
}
