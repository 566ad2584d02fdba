//! Benchmarks behind `hsfm bench …`: timings in one run, each printed beside its reference as
//! a ratio, with peak memory. Timing loops live here, never in tests.

mod body;
mod calibrate;
pub mod node;
mod replay;
mod scene;
mod sequence;
mod solve;

pub use body::{bench_body, BodyBenchReport};
pub use calibrate::{
    bench_calibrate, CalibrateBenchOptions, CalibrateBenchReport, CalibratedRow, MetricCheck,
    Signature, Tolerance, CALIBRATED_PRESETS,
};
pub use node::{bench_node, NodeBenchOptions, NodeBenchReport};
pub use replay::{bench_replay, ReplayBenchOptions, ReplayBenchReport};
pub use scene::{bench_scene, SceneBenchOptions, SceneBenchReport};
pub use sequence::{bench_sequence, SequenceBenchOptions, SequenceBenchReport};
pub use solve::{bench_solve, SolveBenchOptions, SolveBenchReport};

/// Errors of a benchmark run.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// The body model could not be loaded or evaluated.
    #[error(transparent)]
    Body(#[from] crate::body::BodyError),
    /// The simulation could not be built.
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    /// The scene alignment refused its problem.
    #[error(transparent)]
    Scene(#[from] crate::scene::SceneError),
    /// The metrics refused the results.
    #[error(transparent)]
    Metrics(#[from] crate::metrics::MetricsError),
    /// The solver failed.
    #[error(transparent)]
    Solver(#[from] crate::solver::SolverError),
    /// Anything else (I/O, recording, replaying, starting processes), as a message.
    #[error("{0}")]
    Other(String),
}

use std::time::Instant;

use nalgebra::Vector3;

use crate::body::{BodyModel, BodyParams, COCO17_COUNT};
use crate::metrics::{MetricsConfig, MetricsReport, ScoredFrame};

/// Joints of several people, one list per person.
type PeopleJoints = Vec<Vec<Vector3<f64>>>;

/// The 17 COCO joints (the metrics' joints) of each body.
fn coco17_joints(body: &BodyModel, bodies: &[BodyParams]) -> Result<PeopleJoints, BenchError> {
    let coco: Vec<usize> = (0..COCO17_COUNT).collect();
    Ok(bodies
        .iter()
        .map(|p| body.keypoints(p, &coco).map(|k| k.positions))
        .collect::<Result<_, _>>()?)
}

/// The value at quantile `q` of ascending `sorted` values (NaN when empty).
fn percentile(sorted: &[f64], q: f64) -> f64 {
    sorted
        .get(((sorted.len() as f64 * q) as usize).min(sorted.len().saturating_sub(1)))
        .copied()
        .unwrap_or(f64::NAN)
}

/// The metrics pooled over timestamps.
fn evaluate<'a>(
    scored: impl IntoIterator<Item = &'a ScoredFrame>,
) -> Result<MetricsReport, BenchError> {
    Ok(MetricsReport::evaluate_scored(
        scored,
        &MetricsConfig::default(),
    )?)
}

/// Timing of one benchmarked operation: the median and 95th percentile of per-call times.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Timing {
    /// Median time per call, microseconds.
    pub median_us: f64,
    /// 95th percentile of the time per call, microseconds.
    pub p95_us: f64,
    /// Calls timed in all.
    pub calls: usize,
}

/// Times `f` over batches until about `budget_ms` has passed (at least 5 batches after one
/// warm-up batch); each sample is the mean per call of a batch sized to last ≥ 1 ms.
pub fn time<F: FnMut()>(mut f: F, budget_ms: f64) -> Timing {
    let start = Instant::now();
    f();
    let once = start.elapsed().as_secs_f64();
    let batch = ((1e-3 / once.max(1e-9)).ceil() as usize).clamp(1, 100_000);
    for _ in 0..batch {
        f();
    }
    let mut samples = Vec::new();
    let deadline = Instant::now();
    while samples.len() < 5
        || (deadline.elapsed().as_secs_f64() * 1e3 < budget_ms && samples.len() < 10_000)
    {
        let t = Instant::now();
        for _ in 0..batch {
            f();
        }
        samples.push(t.elapsed().as_secs_f64() / batch as f64 * 1e6);
    }
    samples.sort_by(f64::total_cmp);
    Timing {
        median_us: samples[samples.len() / 2],
        p95_us: samples[(samples.len() * 95 / 100).min(samples.len() - 1)],
        calls: samples.len() * batch,
    }
}

pub use crate::process::peak_memory_mib;
