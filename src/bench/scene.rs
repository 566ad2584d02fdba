//! `hsfm bench scene`: the scene global alignment on simulated rigs — the fast solver against
//! the reference in the same run (time, objective, memory), camera accuracy over seeds and
//! noise levels, and how the fast solver scales with cameras and pointmap resolution.

use std::fmt;
use std::ops::Range;
use std::time::Instant;

use super::{peak_memory_mib, BenchError};
use crate::body::BodyModel;
use crate::geometry::Se3;
use crate::metrics::{EvalFrame, MetricsConfig, MetricsReport};
use crate::scene::{
    align_fast, align_reference, init_mst, FastOptions, ReferenceOptions, SceneProblem, SceneState,
};
use crate::sim::{PointmapSize, SimConfig, Simulation};

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneBenchOptions {
    /// Simulation preset, e.g. `rig4`.
    pub preset: String,
    /// Seeds of the accuracy table.
    pub seeds: Range<u64>,
    /// Noise scales of the accuracy table.
    pub noise_levels: Vec<f64>,
    /// Reference iterations (the release's 300 by default).
    pub reference_iterations: usize,
    /// Run the scaling table (2–16 cameras × three resolutions; minutes).
    pub scaling: bool,
}

impl Default for SceneBenchOptions {
    fn default() -> Self {
        Self {
            preset: "rig4".into(),
            seeds: 0..10,
            noise_levels: vec![0.5, 1.0, 2.0, 4.0],
            reference_iterations: ReferenceOptions::default().iterations,
            scaling: false,
        }
    }
}

/// Fast against reference on one problem.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SolverComparison {
    pub preset: String,
    pub seed: u64,
    pub cameras: usize,
    pub pairs: usize,
    pub width: usize,
    pub height: usize,
    pub init_s: f64,
    pub reference_iterations: usize,
    pub reference_s: f64,
    pub fast_s: f64,
    pub fast_coarse_sweeps: usize,
    pub fast_sweeps: usize,
    /// reference time / fast time.
    pub speedup: f64,
    pub init_objective: f64,
    pub reference_objective: f64,
    pub fast_objective: f64,
    /// fast objective / reference objective (≤ 1.005 is the bar).
    pub objective_ratio: f64,
    pub reference_rra_at_10deg: f64,
    pub fast_rra_at_10deg: f64,
    pub reference_s_cca_at_10pct: f64,
    pub fast_s_cca_at_10pct: f64,
    pub peak_memory_mib: Option<f64>,
}

/// Camera accuracy of the fast solver (and of the MST initialisation) at one noise level,
/// pooled over seeds.
#[derive(Debug, Clone, serde::Serialize)]
pub struct AccuracyRow {
    pub noise: f64,
    pub seeds: usize,
    pub init_rra_at_10deg: f64,
    pub init_s_cca_at_10pct: f64,
    pub rra_at_10deg: f64,
    pub rra_at_15deg: f64,
    pub s_cca_at_10pct: f64,
    pub s_cca_at_15pct: f64,
    pub ae_deg: f64,
    pub s_te_m: f64,
    pub fast_s_mean: f64,
}

/// One point of the scaling table.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ScalingRow {
    pub cameras: usize,
    pub pairs: usize,
    pub width: usize,
    pub height: usize,
    pub init_s: f64,
    pub fast_s: f64,
    pub sweeps: usize,
    pub rra_at_10deg: f64,
    pub s_cca_at_10pct: f64,
}

/// The report of `hsfm bench scene`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SceneBenchReport {
    /// Threads of the rayon pool the solvers ran on.
    pub threads: usize,
    /// Fast against reference solver on one problem.
    pub comparison: SolverComparison,
    /// Accuracy of the fast solver per noise level, pooled over seeds.
    pub accuracy: Vec<AccuracyRow>,
    /// Solve time against problem size.
    pub scaling: Vec<ScalingRow>,
}

struct Case {
    problem: SceneProblem,
    truth: Vec<Se3>,
}

fn case(config: SimConfig, body: &BodyModel, seed: u64) -> Result<Case, BenchError> {
    let sim = Simulation::new(config, body, seed)?;
    let frame = sim.frame(0)?;
    let ids: Vec<String> = frame
        .frame
        .cameras
        .iter()
        .map(|c| c.camera_id.clone())
        .collect();
    let problem = SceneProblem::new(&ids, &frame.frame.pointmaps)?;
    Ok(Case {
        problem,
        truth: frame.truth.camera_from_world,
    })
}

/// The paper's camera metrics of a scene solution against the truth (Sim(3)-aligned ones are
/// the meaningful ones: the scene's scale is arbitrary).
fn camera_metrics(state: &SceneState, truth: &[Se3]) -> Result<MetricsReport, BenchError> {
    let pred = SceneProblem::camera_from_world(state);
    let frame = EvalFrame {
        pred_camera_from_world: &pred,
        true_camera_from_world: truth,
        pred_joints: &[],
        true_joints: &[],
    };
    Ok(MetricsReport::evaluate(
        &[frame],
        &MetricsConfig::default(),
    )?)
}

fn first(v: &[Option<f64>]) -> f64 {
    v.first().copied().flatten().unwrap_or(f64::NAN)
}

fn preset(name: &str, noise: f64) -> Result<SimConfig, BenchError> {
    let mut config = SimConfig::preset(name)?;
    config.noise = noise;
    config.images = false;
    config.seconds = 0.0;
    Ok(config)
}

/// Runs the scene benchmark.
pub fn bench_scene(
    options: &SceneBenchOptions,
    body: &BodyModel,
) -> Result<SceneBenchReport, BenchError> {
    // 1. Fast against reference, in the same run, on the first seed at default noise.
    let seed = options.seeds.start;
    let c = case(preset(&options.preset, 1.0)?, body, seed)?;
    let t = Instant::now();
    let init = init_mst(&c.problem)?;
    let init_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let (reference, _) = align_reference(
        &c.problem,
        &init,
        &ReferenceOptions {
            iterations: options.reference_iterations,
            ..ReferenceOptions::default()
        },
    );
    let reference_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let (fast, fast_report) = align_fast(&c.problem, &init, &FastOptions::default())?;
    let fast_s = t.elapsed().as_secs_f64();
    let (ref_obj, fast_obj) = (c.problem.objective(&reference), c.problem.objective(&fast));
    let ref_metrics = camera_metrics(&reference, &c.truth)?;
    let fast_metrics = camera_metrics(&fast, &c.truth)?;
    let comparison = SolverComparison {
        preset: options.preset.clone(),
        seed,
        cameras: c.problem.num_cameras(),
        pairs: c.problem.pairs.len(),
        width: c.problem.width,
        height: c.problem.height,
        init_s,
        reference_iterations: options.reference_iterations,
        reference_s,
        fast_s,
        fast_coarse_sweeps: fast_report.coarse_sweeps,
        fast_sweeps: fast_report.sweeps,
        speedup: reference_s / fast_s,
        init_objective: c.problem.objective(&init),
        reference_objective: ref_obj,
        fast_objective: fast_obj,
        objective_ratio: fast_obj / ref_obj,
        reference_rra_at_10deg: first(&ref_metrics.rra),
        fast_rra_at_10deg: first(&fast_metrics.rra),
        reference_s_cca_at_10pct: first(&ref_metrics.s_cca),
        fast_s_cca_at_10pct: first(&fast_metrics.s_cca),
        peak_memory_mib: peak_memory_mib(),
    };
    drop(c);

    // 2. Accuracy over seeds and noise levels.
    let mut accuracy = Vec::new();
    for &noise in &options.noise_levels {
        let (
            mut init_rra,
            mut init_scca,
            mut rra10,
            mut rra15,
            mut scca10,
            mut scca15,
            mut ae,
            mut ste,
            mut time,
        ) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let n = (options.seeds.end - options.seeds.start) as f64;
        for seed in options.seeds.clone() {
            let c = case(preset(&options.preset, noise)?, body, seed)?;
            let t = Instant::now();
            let init = init_mst(&c.problem)?;
            let (state, _) = align_fast(&c.problem, &init, &FastOptions::default())?;
            time += t.elapsed().as_secs_f64();
            let m0 = camera_metrics(&init, &c.truth)?;
            let m = camera_metrics(&state, &c.truth)?;
            init_rra += first(&m0.rra);
            init_scca += first(&m0.s_cca);
            rra10 += first(&m.rra);
            rra15 += m.rra.get(1).copied().flatten().unwrap_or(f64::NAN);
            scca10 += first(&m.s_cca);
            scca15 += m.s_cca.get(1).copied().flatten().unwrap_or(f64::NAN);
            ae += m.ae_deg.unwrap_or(f64::NAN);
            ste += m.s_te_m.unwrap_or(f64::NAN);
        }
        accuracy.push(AccuracyRow {
            noise,
            seeds: n as usize,
            init_rra_at_10deg: init_rra / n,
            init_s_cca_at_10pct: init_scca / n,
            rra_at_10deg: rra10 / n,
            rra_at_15deg: rra15 / n,
            s_cca_at_10pct: scca10 / n,
            s_cca_at_15pct: scca15 / n,
            ae_deg: ae / n,
            s_te_m: ste / n,
            fast_s_mean: time / n,
        });
    }

    // 3. Scaling of the fast solver.
    let mut scaling = Vec::new();
    if options.scaling {
        for size in [
            PointmapSize::Fixed {
                width: 224,
                height: 224,
            },
            PointmapSize::Fixed {
                width: 512,
                height: 288,
            },
            PointmapSize::Fixed {
                width: 512,
                height: 384,
            },
        ] {
            for cameras in [2, 4, 8, 16] {
                let mut config = preset(&options.preset, 1.0)?.with_cameras(cameras);
                config.pointmap_size = size;
                let c = case(config, body, seed)?;
                let t = Instant::now();
                let init = init_mst(&c.problem)?;
                let init_s = t.elapsed().as_secs_f64();
                let t = Instant::now();
                let (state, report) = align_fast(&c.problem, &init, &FastOptions::default())?;
                let fast_s = t.elapsed().as_secs_f64();
                let m = camera_metrics(&state, &c.truth)?;
                scaling.push(ScalingRow {
                    cameras,
                    pairs: c.problem.pairs.len(),
                    width: c.problem.width,
                    height: c.problem.height,
                    init_s,
                    fast_s,
                    sweeps: report.coarse_sweeps + report.sweeps,
                    rra_at_10deg: first(&m.rra),
                    s_cca_at_10pct: if cameras > 2 {
                        first(&m.s_cca)
                    } else {
                        f64::NAN
                    },
                });
            }
        }
    }
    Ok(SceneBenchReport {
        threads: rayon::current_num_threads(),
        comparison,
        accuracy,
        scaling,
    })
}

impl fmt::Display for SceneBenchReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let c = &self.comparison;
        writeln!(f, "hsfm bench scene ({} threads)", self.threads)?;
        writeln!(
            f,
            "\n{} seed {}: {} cameras, {} pairs, {}×{} pointmaps",
            c.preset, c.seed, c.cameras, c.pairs, c.width, c.height
        )?;
        writeln!(
            f,
            "  {:<28} {:>12} {:>12} {:>10} {:>10}",
            "solver", "time s", "objective", "RRA@10", "s-CCA@10"
        )?;
        writeln!(
            f,
            "  {:<28} {:>12.3} {:>12.6} {:>10} {:>10}",
            "MST init", c.init_s, c.init_objective, "", ""
        )?;
        writeln!(
            f,
            "  {:<28} {:>12.3} {:>12.6} {:>10.3} {:>10.3}",
            format!("reference (Adam, {} its)", c.reference_iterations),
            c.reference_s,
            c.reference_objective,
            c.reference_rra_at_10deg,
            c.reference_s_cca_at_10pct
        )?;
        writeln!(
            f,
            "  {:<28} {:>12.3} {:>12.6} {:>10.3} {:>10.3}",
            format!("fast ({}+{} sweeps)", c.fast_coarse_sweeps, c.fast_sweeps),
            c.fast_s,
            c.fast_objective,
            c.fast_rra_at_10deg,
            c.fast_s_cca_at_10pct
        )?;
        writeln!(
            f,
            "  fast is {:.1}× faster; objective ratio fast/reference = {:.5}",
            c.speedup, c.objective_ratio
        )?;
        if let Some(m) = c.peak_memory_mib {
            writeln!(f, "  peak memory so far: {m:.0} MiB")?;
        }
        if !self.accuracy.is_empty() {
            writeln!(
                f,
                "\ncamera accuracy of the fast solver (MST init in brackets), mean over seeds"
            )?;
            writeln!(
                f,
                "  {:>6} {:>6} {:>16} {:>8} {:>16} {:>9} {:>8} {:>8} {:>8}",
                "noise",
                "seeds",
                "RRA@10",
                "RRA@15",
                "s-CCA@10",
                "s-CCA@15",
                "AE°",
                "s-TE m",
                "fast s"
            )?;
            for r in &self.accuracy {
                writeln!(
                    f,
                    "  {:>6.2} {:>6} {:>7.3} ({:>6.3}) {:>8.3} {:>7.3} ({:>6.3}) {:>9.3} {:>8.2} {:>8.3} {:>8.3}",
                    r.noise,
                    r.seeds,
                    r.rra_at_10deg,
                    r.init_rra_at_10deg,
                    r.rra_at_15deg,
                    r.s_cca_at_10pct,
                    r.init_s_cca_at_10pct,
                    r.s_cca_at_15pct,
                    r.ae_deg,
                    r.s_te_m,
                    r.fast_s_mean
                )?;
            }
        }
        if !self.scaling.is_empty() {
            writeln!(f, "\nscaling of the fast solver")?;
            writeln!(
                f,
                "  {:>7} {:>5} {:>9} {:>8} {:>8} {:>6} {:>7} {:>9}",
                "cameras", "pairs", "pointmap", "init s", "fast s", "sweeps", "RRA@10", "s-CCA@10"
            )?;
            for r in &self.scaling {
                // Two cameras: a similarity fits their centres exactly, s-CCA says nothing.
                let s_cca = if r.s_cca_at_10pct.is_nan() {
                    "n/a".to_string()
                } else {
                    format!("{:.3}", r.s_cca_at_10pct)
                };
                writeln!(
                    f,
                    "  {:>7} {:>5} {:>9} {:>8.3} {:>8.3} {:>6} {:>7.3} {:>9}",
                    r.cameras,
                    r.pairs,
                    format!("{}×{}", r.width, r.height),
                    r.init_s,
                    r.fast_s,
                    r.sweeps,
                    r.rra_at_10deg,
                    s_cca
                )?;
            }
        }
        Ok(())
    }
}
