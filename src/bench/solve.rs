//! `hsfm bench solve`: cold HSfM solves of simulated timestamps with the fast solver — the
//! paper's metrics table for the world initialisation, the scene alone and the fast solve,
//! pooled over seeds, with solve times and peak memory.

use std::fmt;
use std::ops::Range;
use std::time::Instant;

use nalgebra::Vector3;

use super::{peak_memory_mib, BenchError};
use crate::body::{BodyModel, BodyParams, COCO17_COUNT};
use crate::geometry::Se3;
use crate::metrics::{EvalFrame, MetricsConfig, MetricsReport};
use crate::sim::{SimConfig, Simulation};
use crate::solver::cold::solve_cold;

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct SolveBenchOptions {
    pub preset: String,
    pub seeds: Range<u64>,
    pub noise: f64,
}

/// One row of the metrics table.
#[derive(Debug, Clone, serde::Serialize)]
pub struct MethodRow {
    pub method: String,
    pub metrics: MetricsReport,
}

/// The report of `hsfm bench solve`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SolveBenchReport {
    pub preset: String,
    pub seeds: usize,
    pub noise: f64,
    pub rows: Vec<MethodRow>,
    pub solve_s_median: f64,
    pub solve_s_max: f64,
    pub peak_memory_mib: Option<f64>,
}

fn joints(body: &BodyModel, bodies: &[BodyParams]) -> Result<Vec<Vec<Vector3<f64>>>, BenchError> {
    let coco: Vec<usize> = (0..COCO17_COUNT).collect();
    Ok(bodies
        .iter()
        .map(|p| body.keypoints(p, &coco).map(|k| k.positions))
        .collect::<Result<_, _>>()?)
}

/// Runs the solve benchmark.
pub fn bench_solve(
    options: &SolveBenchOptions,
    body: &BodyModel,
) -> Result<SolveBenchReport, BenchError> {
    let mut truth_cams: Vec<Vec<Se3>> = Vec::new();
    let mut truth_joints: Vec<Vec<Vec<Vector3<f64>>>> = Vec::new();
    let (mut init_cams, mut init_joints, mut fast_cams, mut fast_joints) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut times = Vec::new();
    for seed in options.seeds.clone() {
        let mut config = SimConfig::preset(&options.preset)?;
        config.noise = options.noise;
        config.seconds = 0.0;
        config.images = false;
        let frame = Simulation::new(config, body, seed)?.frame(0)?;
        let t = Instant::now();
        let solution = solve_cold(body, &frame.frame)?;
        times.push(t.elapsed().as_secs_f64());
        let metric = |cams: &[Se3], alpha: f64| -> Vec<Se3> {
            cams.iter()
                .map(|c| Se3::new(c.rotation, alpha * c.translation).inverse())
                .collect()
        };
        init_cams.push(metric(
            &solution.init.world_from_camera,
            solution.init_alpha,
        ));
        fast_cams.push(solution.camera_from_world());
        init_joints.push(joints(body, &solution.init_bodies)?);
        fast_joints.push(joints(body, &solution.bodies)?);
        truth_cams.push(frame.truth.camera_from_world.clone());
        truth_joints.push(
            solution
                .person_ids
                .iter()
                .filter_map(|id| frame.truth.person(*id).map(|p| p.coco17()))
                .collect(),
        );
    }
    let report = |cams: &[Vec<Se3>],
                  joints: &[Vec<Vec<Vector3<f64>>>]|
     -> Result<MetricsReport, BenchError> {
        let frames: Vec<EvalFrame> = (0..cams.len())
            .map(|k| EvalFrame {
                pred_camera_from_world: &cams[k],
                true_camera_from_world: &truth_cams[k],
                pred_joints: &joints[k],
                true_joints: &truth_joints[k],
            })
            .collect();
        Ok(MetricsReport::evaluate(&frames, &MetricsConfig::default())?)
    };
    let rows = vec![
        MethodRow {
            method: "HSfM (init.)".into(),
            metrics: report(&init_cams, &init_joints)?,
        },
        MethodRow {
            method: "fast".into(),
            metrics: report(&fast_cams, &fast_joints)?,
        },
    ];
    let mut sorted = times.clone();
    sorted.sort_by(f64::total_cmp);
    Ok(SolveBenchReport {
        preset: options.preset.clone(),
        seeds: times.len(),
        noise: options.noise,
        rows,
        solve_s_median: sorted.get(sorted.len() / 2).copied().unwrap_or(f64::NAN),
        solve_s_max: sorted.last().copied().unwrap_or(f64::NAN),
        peak_memory_mib: peak_memory_mib(),
    })
}

impl fmt::Display for SolveBenchReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "hsfm bench solve: {} seeds of {} at noise {}",
            self.seeds, self.preset, self.noise
        )?;
        let opt = |v: Option<f64>| v.map_or("n/a".to_string(), |x| format!("{x:.3}"));
        writeln!(
            f,
            "  {:<14} {:>8} {:>8} {:>8} {:>7} {:>7} {:>6} {:>7} {:>7} {:>8}",
            "method",
            "W-MPJPE",
            "GA-MPJPE",
            "PA-MPJPE",
            "TE",
            "s-TE",
            "AE°",
            "RRA@10",
            "CCA@10",
            "s-CCA@10"
        )?;
        for row in &self.rows {
            let m = &row.metrics;
            writeln!(
                f,
                "  {:<14} {:>8} {:>8} {:>8} {:>7} {:>7} {:>6} {:>7} {:>7} {:>8}",
                row.method,
                opt(m.w_mpjpe_m),
                opt(m.ga_mpjpe_m),
                opt(m.pa_mpjpe_m),
                opt(m.te_m),
                opt(m.s_te_m),
                m.ae_deg.map_or("n/a".into(), |x| format!("{x:.2}")),
                opt(m.rra.first().copied().flatten()),
                opt(m.cca.first().copied().flatten()),
                opt(m.s_cca.first().copied().flatten()),
            )?;
        }
        writeln!(f, "  (metres and degrees; accuracies are shares)")?;
        writeln!(
            f,
            "  fast cold solve: median {:.2} s, max {:.2} s per timestamp",
            self.solve_s_median, self.solve_s_max
        )?;
        if let Some(m) = self.peak_memory_mib {
            writeln!(f, "  peak memory: {m:.0} MiB")?;
        }
        Ok(())
    }
}
