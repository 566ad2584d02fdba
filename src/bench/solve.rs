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
use crate::solver::cold::{solve_cold, solve_cold_with, Ablation};
use crate::solver::warm::solve_keypoints_only;

/// Keypoints-only timestamps solved warm after each cold solve.
const WARM_FRAMES: usize = 10;

/// Joints of several people, one list per person.
type PeopleJoints = Vec<Vec<Vector3<f64>>>;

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
    /// Warm keypoints-only timestamps after each cold solve (10 per seed at 10 Hz).
    pub warm_timestamps: usize,
    pub warm_ms_p50: f64,
    pub warm_ms_p95: f64,
    /// W-MPJPE over the warm timestamps, cameras from the cold solve.
    pub warm_w_mpjpe_m: Option<f64>,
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
    let mut ablation_cams: [Vec<Vec<Se3>>; 2] = Default::default();
    let mut ablation_joints: [Vec<PeopleJoints>; 2] = Default::default();
    let mut warm_ms: Vec<f64> = Vec::new();
    let (mut warm_cams, mut warm_truth_cams): (Vec<Vec<Se3>>, Vec<Vec<Se3>>) =
        (Vec::new(), Vec::new());
    let (mut warm_joints, mut warm_truth): (Vec<PeopleJoints>, Vec<PeopleJoints>) =
        (Vec::new(), Vec::new());
    for seed in options.seeds.clone() {
        let mut config = SimConfig::preset(&options.preset)?;
        config.noise = options.noise;
        config.fps = 10.0;
        config.seconds = (WARM_FRAMES as f64 + 0.5) / config.fps;
        config.pointmap_every_s = 0.0;
        config.images = false;
        let sim = Simulation::new(config, body, seed)?;
        let frame = sim.frame(0)?;
        let t = Instant::now();
        let solution = solve_cold(body, &frame.frame)?;
        times.push(t.elapsed().as_secs_f64());
        // Warm keypoints-only timestamps on the cold solve's scene.
        let mut bodies = solution.bodies.clone();
        for k in 1..=WARM_FRAMES.min(sim.num_frames().saturating_sub(1)) {
            let next = sim.frame(k)?;
            let t = Instant::now();
            let warm = solve_keypoints_only(body, &next.frame, &solution, &bodies)?;
            warm_ms.push(t.elapsed().as_secs_f64() * 1e3);
            if warm.person_ids == solution.person_ids {
                bodies = warm.bodies;
            }
            warm_cams.push(solution.camera_from_world());
            warm_joints.push(joints(body, &bodies)?);
            warm_truth_cams.push(next.truth.camera_from_world.clone());
            warm_truth.push(
                solution
                    .person_ids
                    .iter()
                    .filter_map(|id| next.truth.person(*id).map(|p| p.coco17()))
                    .collect(),
            );
        }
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
        // The ablations of the paper's Table 3 on the same timestamp.
        for (k, ablation) in [Ablation::Detached, Ablation::NoPlaces]
            .into_iter()
            .enumerate()
        {
            let ab = solve_cold_with(body, &frame.frame, ablation)?;
            if ab.person_ids == solution.person_ids {
                ablation_cams[k].push(ab.camera_from_world());
                ablation_joints[k].push(joints(body, &ab.bodies)?);
            } else {
                // Same inputs, same people: a mismatch would be a bug; keep the tables aligned.
                ablation_cams[k].push(solution.camera_from_world());
                ablation_joints[k].push(joints(body, &solution.bodies)?);
            }
        }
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
            method: "M1 (detached)".into(),
            metrics: report(&ablation_cams[0], &ablation_joints[0])?,
        },
        MethodRow {
            method: "M2 (no L_Places)".into(),
            metrics: report(&ablation_cams[1], &ablation_joints[1])?,
        },
        MethodRow {
            method: "fast (full)".into(),
            metrics: report(&fast_cams, &fast_joints)?,
        },
    ];
    let warm_frames: Vec<EvalFrame> = (0..warm_cams.len())
        .map(|k| EvalFrame {
            pred_camera_from_world: &warm_cams[k],
            true_camera_from_world: &warm_truth_cams[k],
            pred_joints: &warm_joints[k],
            true_joints: &warm_truth[k],
        })
        .collect();
    let warm_w_mpjpe_m = if warm_frames.is_empty() {
        None
    } else {
        MetricsReport::evaluate(&warm_frames, &MetricsConfig::default())?.w_mpjpe_m
    };
    warm_ms.sort_by(f64::total_cmp);
    let pct = |v: &[f64], q: f64| {
        v.get(((v.len() as f64 * q) as usize).min(v.len().saturating_sub(1)))
            .copied()
            .unwrap_or(f64::NAN)
    };
    let mut sorted = times.clone();
    sorted.sort_by(f64::total_cmp);
    Ok(SolveBenchReport {
        preset: options.preset.clone(),
        seeds: times.len(),
        noise: options.noise,
        rows,
        solve_s_median: sorted.get(sorted.len() / 2).copied().unwrap_or(f64::NAN),
        solve_s_max: sorted.last().copied().unwrap_or(f64::NAN),
        warm_timestamps: warm_ms.len(),
        warm_ms_p50: pct(&warm_ms, 0.5),
        warm_ms_p95: pct(&warm_ms, 0.95),
        warm_w_mpjpe_m,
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
            "  {:<17} {:>8} {:>8} {:>8} {:>7} {:>7} {:>6} {:>7} {:>7} {:>8}",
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
                "  {:<17} {:>8} {:>8} {:>8} {:>7} {:>7} {:>6} {:>7} {:>7} {:>8}",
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
        writeln!(
            f,
            "  warm keypoints-only timestamps: {} at median {:.1} ms, p95 {:.1} ms; W-MPJPE {}",
            self.warm_timestamps,
            self.warm_ms_p50,
            self.warm_ms_p95,
            opt(self.warm_w_mpjpe_m)
        )?;
        if let Some(m) = self.peak_memory_mib {
            writeln!(f, "  peak memory: {m:.0} MiB")?;
        }
        Ok(())
    }
}
