//! `hsfm bench sequence`: a simulated walking sequence solved warm by the sequence solver
//! (DESIGN §2's two rates: keypoints-only timestamps on the last scene, new pointmaps as a warm
//! joint solve), against independent cold solves of sampled timestamps with the same
//! information (that timestamp's keypoints and the newest pointmaps); per-timestamp metrics of
//! both, α's stability, identity swaps, and the warm solve times per kind.

use std::fmt;
use std::time::Instant;

use nalgebra::Vector3;

use super::{coco17_joints, evaluate, peak_memory_mib, percentile, BenchError};
use crate::body::{BodyModel, BodyParams};
use crate::geometry::Se3;
use crate::metrics::ScoredFrame;
use crate::metrics::{world_alignment_from_cameras, MetricsReport};
use crate::progress::ProgressSink;
use crate::sim::{SimConfig, SimFrame, SimSetting, Simulation};
use crate::solver::cold::{solve_cold, ColdOptions};
use crate::solver::sequence::{FrameSolution, SequenceOptions, SequenceSolver, SolveKind};

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct SequenceBenchOptions {
    /// Simulation preset ([`SimConfig::preset`]), e.g. `rig4`.
    pub preset: String,
    /// Seed of the simulation.
    pub seed: u64,
    /// Timestamps of the sequence.
    pub frames: usize,
    /// Frame rate of the sequence, frames per second.
    pub fps: f64,
    /// Every this-many-th timestamp is also solved cold, independently.
    pub cold_every: usize,
    /// Seconds between pointmap groups (`None`: the preset's, 5 s on rig4). Shorter runs more
    /// warm joint timestamps, for their latency percentiles.
    pub pointmap_every_s: Option<f64>,
    /// LM iterations of a keypoints-only timestamp (`None`: the solver's default).
    pub keypoints_iterations: Option<usize>,
    /// The grid a warm joint solve holds its scene on (`None`: the solver's default, every
    /// 2nd pixel; 1: every pixel).
    pub warm_scene_stride: Option<usize>,
    /// Changes to the preset's simulation (`hsfm bench sequence --sim`).
    pub sim_settings: Vec<SimSetting>,
}

impl Default for SequenceBenchOptions {
    fn default() -> Self {
        Self {
            preset: "rig4".into(),
            seed: 0,
            frames: 300,
            fps: 10.0,
            cold_every: 10,
            pointmap_every_s: None,
            keypoints_iterations: None,
            warm_scene_stride: None,
            sim_settings: Vec::new(),
        }
    }
}

/// Solve times of one kind of timestamp, milliseconds.
#[derive(Debug, Clone, serde::Serialize)]
pub struct KindTimes {
    pub kind: String,
    pub count: usize,
    pub p50_ms: f64,
    pub p95_ms: f64,
    /// p50 over the independent cold solves' p50: the same run's yardstick, steadier than
    /// milliseconds on a machine whose speed varies.
    pub p50_over_cold_p50: f64,
}

/// The report of `hsfm bench sequence`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SequenceBenchReport {
    /// Simulation preset run.
    pub preset: String,
    /// The changes made to the preset's simulation (`PATH=VALUE`).
    pub sim_settings: Vec<String>,
    /// Seed of the simulation.
    pub seed: u64,
    /// Timestamps of the sequence.
    pub frames: usize,
    /// Frame rate, frames per second.
    pub fps: f64,
    /// Seconds between pointmap groups.
    pub pointmap_every_s: f64,
    /// Every this-many-th timestamp was also solved cold.
    pub cold_every: usize,
    /// LM iterations of each keypoints-only timestamp.
    pub keypoints_iterations: usize,
    /// Every this-many-th pointmap pixel and row held by the warm joint solves' scenes.
    pub warm_scene_stride: usize,
    /// People in the simulation.
    pub people: usize,
    /// Cameras in the rig.
    pub cameras: usize,
    /// The warm sequence over every timestamp.
    pub warm_all: MetricsReport,
    /// The warm sequence's metrics over the sampled timestamps.
    pub warm_sampled: MetricsReport,
    /// The independent cold solves' metrics over the sampled timestamps.
    pub cold_sampled: MetricsReport,
    /// Timestamps sampled (solved cold as well as warm).
    pub sampled_timestamps: usize,
    /// Sampled timestamps where the warm W-MPJPE is at most the cold one (+1 mm).
    pub warm_w_mpjpe_at_most_cold: usize,
    /// Sampled timestamps where the warm camera centre error (TE) is at most the cold one
    /// (+1 mm).
    pub warm_te_at_most_cold: usize,
    /// Mean of α (metres per scene unit) over the sequence.
    pub alpha_mean: f64,
    /// Standard deviation of α over the sequence, relative to its mean.
    pub alpha_relative_std: f64,
    /// α after each joint (cold or full) solve, in order. α maps scene units to metres, and
    /// every pointmap group comes at its own unknown scale (DUSt3R's, drawn per pair by the
    /// simulator), so α moves with the pointmaps; the metric size of the rig must not.
    pub alpha_at_joint_solves: Vec<f64>,
    /// Mean over the sequence of each solution's metric scale: its mean distance between
    /// camera centres over the true one.
    pub metric_scale_mean: f64,
    /// Standard deviation of the metric scale over the sequence, relative to its mean.
    pub metric_scale_relative_std: f64,
    /// The metric scale after each joint (cold or full) solve, in order: keypoints-only
    /// timestamps keep the cameras, so this is the whole series.
    pub metric_scale_at_joint_solves: Vec<f64>,
    /// Mean metric scale of the independent cold solves at the sampled timestamps (what a
    /// solver without memory achieves).
    pub cold_metric_scale_mean: f64,
    /// Standard deviation of the cold solves' metric scale, relative to its mean.
    pub cold_metric_scale_relative_std: f64,
    /// Timestamps at which a solved person is nearer another person's ground truth than their
    /// own (after the W-MPJPE world alignment).
    pub identity_swap_timestamps: usize,
    /// Identity swaps in total: solved persons nearer another person's truth than their own.
    pub identity_swaps: usize,
    /// Solve times per kind of timestamp (`cold`, `full`, `keypoints_only`).
    pub times: Vec<KindTimes>,
    /// Median time of the independent cold solves, milliseconds.
    pub cold_ms_p50: f64,
    /// Peak resident memory of the process (VmHWM), MiB; `None` off Linux.
    pub peak_memory_mib: Option<f64>,
}

fn scored(
    body: &BodyModel,
    sim_frame: &SimFrame,
    cams: Vec<Se3>,
    people: &[(u32, BodyParams)],
) -> Result<ScoredFrame, BenchError> {
    let (ids, bodies): (Vec<u32>, Vec<BodyParams>) = people
        .iter()
        .filter(|(id, _)| sim_frame.truth.person(*id).is_some())
        .cloned()
        .unzip();
    Ok(ScoredFrame {
        pred_camera_from_world: cams,
        pred_joints: coco17_joints(body, &bodies)?,
        true_camera_from_world: sim_frame.truth.camera_from_world.clone(),
        true_joints: ids
            .iter()
            .filter_map(|id| sim_frame.truth.person(*id).map(|p| p.coco17()))
            .collect(),
    })
}

/// Solved persons nearer another person's true joints than their own, after the W-MPJPE world
/// alignment.
fn identity_swaps(sim_frame: &SimFrame, s: &ScoredFrame, ids: &[u32]) -> Result<usize, BenchError> {
    let world = world_alignment_from_cameras(&s.pred_camera_from_world, &s.true_camera_from_world)?;
    let centroid = |js: &[Vector3<f64>]| js.iter().sum::<Vector3<f64>>() / js.len().max(1) as f64;
    let truth: Vec<(u32, Vector3<f64>)> = sim_frame
        .truth
        .people
        .iter()
        .map(|p| (p.person_id, centroid(&p.coco17())))
        .collect();
    let mut swaps = 0;
    for (id, js) in ids.iter().zip(&s.pred_joints) {
        let c = world.act(&centroid(js));
        let nearest = truth
            .iter()
            .min_by(|a, b| (a.1 - c).norm().total_cmp(&(b.1 - c).norm()))
            .map(|(person_id, _)| *person_id);
        swaps += usize::from(nearest != Some(*id));
    }
    Ok(swaps)
}

/// Mean distance between the camera centres.
fn rig_size(cameras: &[Se3]) -> f64 {
    let centres: Vec<Vector3<f64>> = cameras.iter().map(Se3::camera_centre).collect();
    let mut sum = 0.0;
    let mut count = 0usize;
    for a in 0..centres.len() {
        for b in a + 1..centres.len() {
            sum += (centres[a] - centres[b]).norm();
            count += 1;
        }
    }
    sum / count.max(1) as f64
}

/// Mean and (population) standard deviation; NaN when empty.
fn mean_std(values: &[f64]) -> (f64, f64) {
    if values.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}

fn kind_name(kind: SolveKind) -> &'static str {
    match kind {
        SolveKind::Cold => "cold",
        SolveKind::Full => "full (warm joint)",
        SolveKind::KeypointsOnly => "keypoints-only",
    }
}

/// Runs the sequence benchmark; every 50 timestamps solved warm are a note to `progress`.
pub fn bench_sequence(
    options: &SequenceBenchOptions,
    body: &BodyModel,
    progress: &mut dyn ProgressSink,
) -> Result<SequenceBenchReport, BenchError> {
    if options.frames == 0 || options.cold_every == 0 {
        return Err(BenchError::Other(
            "bench sequence: --frames and the cold sampling step must be at least 1".into(),
        ));
    }
    if options.keypoints_iterations == Some(0) {
        return Err(BenchError::Other(
            "bench sequence: --keypoints-iterations must be at least 1".into(),
        ));
    }
    if options.warm_scene_stride == Some(0) {
        return Err(BenchError::Other(
            "bench sequence: --warm-scene-stride must be at least 1".into(),
        ));
    }
    let mut config = SimConfig::preset(&options.preset)?.with_settings(&options.sim_settings)?;
    config.fps = options.fps;
    config.seconds = (options.frames as f64 - 0.5) / options.fps;
    config.images = false;
    if let Some(every) = options.pointmap_every_s {
        if !(every.is_finite() && every > 0.0) {
            return Err(BenchError::Other(format!(
                "bench sequence: --pointmaps-every must be a positive number of seconds, got {every}"
            )));
        }
        config.pointmap_every_s = every;
    }
    let pointmap_every_s = config.pointmap_every_s;
    let sim = Simulation::new(config, body, options.seed)?;
    let mut sequence_options = SequenceOptions::default();
    if let Some(n) = options.keypoints_iterations {
        sequence_options.keypoints_iterations = n;
    }
    let keypoints_iterations = sequence_options.keypoints_iterations;
    if let (Some(stride), Some(warm)) = (
        options.warm_scene_stride,
        sequence_options.warm_full.as_mut(),
    ) {
        warm.scene_stride = stride;
    }
    let warm_scene_stride = sequence_options.warm_full.map_or(1, |w| w.scene_stride);
    let mut solver = SequenceSolver::new(body, sequence_options);
    // The timestamp of the latest pointmap group, and the sampled timestamps with theirs (the
    // cold solves use the latest group; the simulator makes it again on demand).
    let mut latest_pointmaps = 0;
    let mut sampled: Vec<(usize, usize)> = Vec::new();
    let (mut warm, mut cold, mut warm_at_cold) = (Vec::new(), Vec::new(), Vec::new());
    let (mut alphas, mut joint_alphas) = (Vec::new(), Vec::new());
    let (mut metric_scales, mut joint_scales, mut cold_scales) =
        (Vec::new(), Vec::new(), Vec::new());
    let mut times: Vec<(SolveKind, f64)> = Vec::new();
    let mut cold_ms = Vec::new();
    let (mut swap_timestamps, mut swaps) = (0, 0);
    let frames = sim.num_frames().min(options.frames);
    for k in 0..frames {
        let f = sim.frame(k)?;
        if !f.frame.pointmaps.is_empty() {
            latest_pointmaps = k;
        }
        let t = Instant::now();
        let solution: FrameSolution = solver.solve(&f.frame)?;
        times.push((solution.kind, t.elapsed().as_secs_f64() * 1e3));
        alphas.push(solution.alpha);
        if solution.kind != SolveKind::KeypointsOnly {
            joint_alphas.push(solution.alpha);
        }
        let cams: Vec<Se3> = solution
            .cameras
            .iter()
            .map(|c| c.camera_from_world)
            .collect();
        let scale = rig_size(&cams) / rig_size(&f.truth.camera_from_world);
        metric_scales.push(scale);
        if solution.kind != SolveKind::KeypointsOnly {
            joint_scales.push(scale);
        }
        let s = scored(body, &f, cams, &solution.people)?;
        let ids: Vec<u32> = solution
            .people
            .iter()
            .map(|(id, _)| *id)
            .filter(|id| f.truth.person(*id).is_some())
            .collect();
        let n = identity_swaps(&f, &s, &ids)?;
        swaps += n;
        swap_timestamps += usize::from(n > 0);
        if k % options.cold_every == 0 {
            sampled.push((k, latest_pointmaps));
            warm_at_cold.push(warm.len());
        }
        warm.push(s);
        if k % 50 == 49 {
            progress.note(&format!(
                "hsfm bench sequence: {}/{frames} timestamps",
                k + 1
            ));
        }
    }
    // The independent cold solves after the sequence, not between its timestamps: a live node
    // makes none, and their memory traffic would slow the warm solve that follows each one.
    for (k, pointmaps_at) in sampled {
        let f = sim.frame(k)?;
        let mut frame = f.frame.clone();
        if pointmaps_at != k {
            frame.pointmaps = sim.frame(pointmaps_at)?.frame.pointmaps;
        }
        let t = Instant::now();
        let c = solve_cold(body, &frame, &ColdOptions::default())?;
        cold_ms.push(t.elapsed().as_secs_f64() * 1e3);
        let cams = c.camera_from_world();
        cold_scales.push(rig_size(&cams) / rig_size(&f.truth.camera_from_world));
        let people: Vec<(u32, BodyParams)> = c
            .person_ids
            .iter()
            .copied()
            .zip(c.bodies.iter().cloned())
            .collect();
        cold.push(scored(body, &f, cams, &people)?);
    }
    let warm_sampled_refs: Vec<&ScoredFrame> = warm_at_cold.iter().map(|&i| &warm[i]).collect();
    let per = |s: &ScoredFrame| -> Result<MetricsReport, BenchError> { evaluate([s]) };
    let (mut w_ok, mut te_ok) = (0, 0);
    for (w, c) in warm_sampled_refs.iter().zip(&cold) {
        let (rw, rc) = (per(w)?, per(c)?);
        let at_most = |a: Option<f64>, b: Option<f64>| match (a, b) {
            (Some(a), Some(b)) => a <= b + 1e-3,
            (Some(_), None) => true,
            _ => false,
        };
        w_ok += usize::from(at_most(rw.w_mpjpe_m, rc.w_mpjpe_m));
        te_ok += usize::from(at_most(rw.te_m, rc.te_m));
    }
    let (mean, alpha_std) = mean_std(&alphas);
    let (scale_mean, scale_std) = mean_std(&metric_scales);
    let (cold_scale_mean, cold_scale_std) = mean_std(&cold_scales);
    cold_ms.sort_by(f64::total_cmp);
    let cold_p50 = percentile(&cold_ms, 0.5);
    let mut kinds: Vec<KindTimes> = Vec::new();
    for kind in [SolveKind::Cold, SolveKind::Full, SolveKind::KeypointsOnly] {
        let mut ms: Vec<f64> = times
            .iter()
            .filter(|(k, _)| *k == kind)
            .map(|(_, t)| *t)
            .collect();
        if ms.is_empty() {
            continue;
        }
        ms.sort_by(f64::total_cmp);
        let p50 = percentile(&ms, 0.5);
        kinds.push(KindTimes {
            kind: kind_name(kind).into(),
            count: ms.len(),
            p50_ms: p50,
            p95_ms: percentile(&ms, 0.95),
            p50_over_cold_p50: p50 / cold_p50,
        });
    }
    Ok(SequenceBenchReport {
        preset: options.preset.clone(),
        sim_settings: options
            .sim_settings
            .iter()
            .map(ToString::to_string)
            .collect(),
        seed: options.seed,
        frames,
        fps: options.fps,
        pointmap_every_s,
        cold_every: options.cold_every,
        keypoints_iterations,
        warm_scene_stride,
        people: sim.people().len(),
        cameras: sim.cameras().len(),
        warm_all: evaluate(&warm)?,
        warm_sampled: evaluate(warm_sampled_refs.iter().copied())?,
        cold_sampled: evaluate(&cold)?,
        sampled_timestamps: cold.len(),
        warm_w_mpjpe_at_most_cold: w_ok,
        warm_te_at_most_cold: te_ok,
        alpha_mean: mean,
        alpha_relative_std: alpha_std / mean.abs(),
        metric_scale_mean: scale_mean,
        metric_scale_relative_std: scale_std / scale_mean.abs(),
        metric_scale_at_joint_solves: joint_scales,
        cold_metric_scale_mean: cold_scale_mean,
        cold_metric_scale_relative_std: cold_scale_std / cold_scale_mean.abs(),
        alpha_at_joint_solves: joint_alphas,
        identity_swap_timestamps: swap_timestamps,
        identity_swaps: swaps,
        times: kinds,
        cold_ms_p50: cold_p50,
        peak_memory_mib: peak_memory_mib(),
    })
}

impl fmt::Display for SequenceBenchReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "hsfm bench sequence: {} seed {}, {} timestamps at {} Hz ({} cameras, {} people), \
             pointmaps every {} s, {} LM iterations per keypoints-only timestamp, warm joint \
             scene grid stride {}; every {}-th timestamp also solved cold",
            self.preset,
            self.seed,
            self.frames,
            self.fps,
            self.cameras,
            self.people,
            self.pointmap_every_s,
            self.keypoints_iterations,
            self.warm_scene_stride,
            self.cold_every
        )?;
        if !self.sim_settings.is_empty() {
            writeln!(f, "  simulation changed: {}", self.sim_settings.join(", "))?;
        }
        let opt = |v: Option<f64>| v.map_or("n/a".to_string(), |x| format!("{x:.3}"));
        writeln!(
            f,
            "  {:<26} {:>8} {:>8} {:>7} {:>7} {:>6} {:>7} {:>8}",
            "solution", "W-MPJPE", "PA-MPJPE", "TE", "s-TE", "AE°", "RRA@10", "s-CCA@10"
        )?;
        for (name, m) in [
            (format!("warm, all {}", self.frames), &self.warm_all),
            (
                format!("warm, sampled {}", self.sampled_timestamps),
                &self.warm_sampled,
            ),
            (
                format!("cold, sampled {}", self.sampled_timestamps),
                &self.cold_sampled,
            ),
        ] {
            writeln!(
                f,
                "  {:<26} {:>8} {:>8} {:>7} {:>7} {:>6} {:>7} {:>8}",
                name,
                opt(m.w_mpjpe_m),
                opt(m.pa_mpjpe_m),
                opt(m.te_m),
                opt(m.s_te_m),
                m.ae_deg.map_or("n/a".into(), |x| format!("{x:.2}")),
                opt(m.rra.first().copied().flatten()),
                opt(m.s_cca.first().copied().flatten()),
            )?;
        }
        writeln!(
            f,
            "  warm ≤ cold (+1 mm) at {}/{} sampled timestamps on W-MPJPE, {}/{} on TE",
            self.warm_w_mpjpe_at_most_cold,
            self.sampled_timestamps,
            self.warm_te_at_most_cold,
            self.sampled_timestamps
        )?;
        writeln!(
            f,
            "  metric scale (camera spread / true): warm mean {:.4}, std / mean {:.2} %; \
             cold (sampled) mean {:.4}, std / mean {:.2} %; after each joint solve {}",
            self.metric_scale_mean,
            100.0 * self.metric_scale_relative_std,
            self.cold_metric_scale_mean,
            100.0 * self.cold_metric_scale_relative_std,
            self.metric_scale_at_joint_solves
                .iter()
                .map(|a| format!("{a:.3}"))
                .collect::<Vec<_>>()
                .join(", "),
        )?;
        writeln!(
            f,
            "  α (scene units → m; each pointmap group has its own scale): mean {:.4}, std / \
             mean {:.2} %; identity swaps: {} at {} timestamps",
            self.alpha_mean,
            100.0 * self.alpha_relative_std,
            self.identity_swaps,
            self.identity_swap_timestamps
        )?;
        for t in &self.times {
            writeln!(
                f,
                "  warm {:<18} {:>4} timestamps, p50 {:>8.1} ms, p95 {:>8.1} ms ({:.4} × the \
                 independent cold solves' p50)",
                t.kind, t.count, t.p50_ms, t.p95_ms, t.p50_over_cold_p50
            )?;
        }
        writeln!(
            f,
            "  independent cold solves: p50 {:.0} ms",
            self.cold_ms_p50
        )?;
        if let Some(m) = self.peak_memory_mib {
            writeln!(f, "  peak memory: {m:.0} MiB")?;
        }
        Ok(())
    }
}
