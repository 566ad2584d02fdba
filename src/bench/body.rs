//! `hsfm bench body`: the keypoint fast path with Jacobians against its reference, central
//! differences of the same keypoints, and the full-mesh forward pass.

use std::fmt;
use std::path::Path;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use super::{peak_memory_mib, time, Timing};
use crate::body::{
    BodyError, BodyModel, BodyParams, BODY_AND_FEET_COUNT, COCO_WHOLEBODY_COUNT, NUM_JOINTS,
    SMPLX_NUM_VERTICES,
};

/// Figures for one body model.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ModelFigures {
    pub model: String,
    pub vertices: usize,
    pub pose_correctives: bool,
    /// 133 keypoints with all Jacobians, one person.
    pub keypoints_jacobians_1_person: Timing,
    /// The 23 body and feet keypoints with all Jacobians, one person (stages 1–2 of the solver).
    pub body_feet_keypoints_jacobians_1_person: Timing,
    /// The same for 4 people (rayon across people).
    pub keypoints_jacobians_4_people: Timing,
    /// The reference: the same Jacobians by central differences of the keypoints (one person).
    pub central_differences_1_person: Timing,
    /// How many times faster the analytic fast path is than central differences.
    pub speedup_vs_central_differences: f64,
    /// 133 keypoints without Jacobians, one person.
    pub keypoints_only_1_person: Timing,
    /// All vertices and joints for 4 people.
    pub vertices_4_people: Timing,
}

/// The report of `hsfm bench body`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BodyBenchReport {
    /// Threads of the rayon pool the timings ran on.
    pub threads: usize,
    /// Figures per body model.
    pub models: Vec<ModelFigures>,
    /// Peak resident memory of the process (VmHWM), MiB; `None` off Linux.
    pub peak_memory_mib: Option<f64>,
}

fn random_people(rng: &mut StdRng, n: usize) -> Vec<BodyParams> {
    (0..n)
        .map(|_| {
            let mut p = BodyParams::rest(10);
            for b in &mut p.betas {
                *b = rng.random_range(-1.5..1.5);
            }
            for j in 0..NUM_JOINTS {
                for c in 0..3 {
                    p.pose[j][c] = rng.random_range(-0.4..0.4);
                }
            }
            p
        })
        .collect()
}

fn figures(model: &BodyModel, budget_ms: f64) -> Result<ModelFigures, BodyError> {
    let mut rng = StdRng::seed_from_u64(7);
    let people = random_people(&mut rng, 4);
    let all: Vec<usize> = (0..COCO_WHOLEBODY_COUNT).collect();
    // Fail early with the model's own error rather than inside a timing loop.
    model.keypoints_with_jacobians(&people[0], &all)?;
    let one = time(
        || drop(model.keypoints_with_jacobians(&people[0], &all)),
        budget_ms,
    );
    let body_feet: Vec<usize> = (0..BODY_AND_FEET_COUNT).collect();
    let one_body_feet = time(
        || drop(model.keypoints_with_jacobians(&people[0], &body_feet)),
        budget_ms,
    );
    let four = time(
        || drop(model.keypoints_with_jacobians_batch(&people, &all)),
        budget_ms,
    );
    let only = time(|| drop(model.keypoints(&people[0], &all)), budget_ms);
    let h = 1e-6;
    let central = time(
        || {
            let mut p = people[0].clone();
            let mut acc = 0.0;
            let nb = p.betas.len();
            for i in 0..nb + 3 * NUM_JOINTS + 3 {
                let eval = |delta: f64, p: &mut BodyParams| {
                    match i {
                        i if i < nb => p.betas[i] += delta,
                        i if i < nb + 3 * NUM_JOINTS => p.pose[(i - nb) / 3][(i - nb) % 3] += delta,
                        i => p.transl[i - nb - 3 * NUM_JOINTS] += delta,
                    }
                    model
                        .keypoints(p, &all)
                        .map(|k| k.positions[0].x)
                        .unwrap_or(0.0)
                };
                acc += eval(h, &mut p) - eval(-2.0 * h, &mut p);
                eval(h, &mut p);
            }
            std::hint::black_box(acc);
        },
        budget_ms,
    );
    let vertices = time(|| drop(model.forward_batch(&people, true)), budget_ms);
    Ok(ModelFigures {
        model: model.name().to_string(),
        vertices: model.num_vertices(),
        pose_correctives: model.has_pose_correctives(),
        speedup_vs_central_differences: central.median_us / one.median_us,
        keypoints_jacobians_1_person: one,
        body_feet_keypoints_jacobians_1_person: one_body_feet,
        keypoints_jacobians_4_people: four,
        central_differences_1_person: central,
        keypoints_only_1_person: only,
        vertices_4_people: vertices,
    })
}

/// Runs the body benchmark on the given model file (the built-in open body when `None`) and
/// on a random model of the real SMPL-X's size (V = 10475, 400 shape directions, pose
/// correctives), `budget_ms` per timed operation.
pub fn bench_body(model_path: Option<&Path>, budget_ms: f64) -> Result<BodyBenchReport, BodyError> {
    let file_model = match model_path {
        Some(path) => BodyModel::load(path)?,
        None => BodyModel::open_body()?,
    };
    let smplx_sized = BodyModel::synthetic(SMPLX_NUM_VERTICES, 400, true, 1);
    let models = vec![
        figures(&file_model, budget_ms)?,
        figures(&smplx_sized, budget_ms)?,
    ];
    Ok(BodyBenchReport {
        threads: rayon::current_num_threads(),
        models,
        peak_memory_mib: peak_memory_mib(),
    })
}

impl fmt::Display for BodyBenchReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "hsfm bench body ({} threads)", self.threads)?;
        for m in &self.models {
            writeln!(
                f,
                "\n{} (V = {}, pose correctives: {})",
                m.model,
                m.vertices,
                if m.pose_correctives { "yes" } else { "no" }
            )?;
            writeln!(
                f,
                "  {:<44} {:>12} {:>12}",
                "operation", "median µs", "p95 µs"
            )?;
            for (name, t) in [
                (
                    "133 keypoints + Jacobians, 1 person",
                    &m.keypoints_jacobians_1_person,
                ),
                (
                    "23 body+feet keypoints + Jacobians, 1 person",
                    &m.body_feet_keypoints_jacobians_1_person,
                ),
                (
                    "133 keypoints + Jacobians, 4 people",
                    &m.keypoints_jacobians_4_people,
                ),
                (
                    "reference: central differences, 1 person",
                    &m.central_differences_1_person,
                ),
                ("133 keypoints only, 1 person", &m.keypoints_only_1_person),
                ("all vertices + joints, 4 people", &m.vertices_4_people),
            ] {
                writeln!(f, "  {name:<44} {:>12.1} {:>12.1}", t.median_us, t.p95_us)?;
            }
            writeln!(
                f,
                "  analytic Jacobians are {:.0}× faster than central differences",
                m.speedup_vs_central_differences
            )?;
        }
        if let Some(mib) = self.peak_memory_mib {
            writeln!(f, "\npeak memory: {mib:.0} MiB")?;
        }
        Ok(())
    }
}
