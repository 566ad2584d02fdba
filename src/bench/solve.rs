//! `hsfm bench solve`: cold HSfM solves of simulated timestamps — the paper's metrics table
//! for the world initialisation, the ablations M1 and M2 (its Table 3), the α-initialisation
//! ablation (its Table S.1: α fixed at 1 and 100), the fast solve and the reference solve (the
//! release's Adam schedule) of the same timestamps in the same run, pooled over seeds, with the
//! fast-to-reference ratio of every metric, both solve times and peak memory; then each seed's
//! next timestamps warm (keypoints-only, and joint where new pointmaps arrive), timed.

use std::fmt;
use std::ops::Range;
use std::time::Instant;

use nalgebra::Vector3;

use super::PeopleJoints;
use super::{coco17_joints, evaluate, peak_memory_mib, percentile, BenchError};
use crate::body::BodyModel;
use crate::geometry::Se3;
use crate::metrics::ScoredFrame;
use crate::metrics::{EvalFrame, MetricsConfig, MetricsReport};
use crate::observation::{CameraObservation, Frame};
use crate::progress::ProgressSink;
use crate::sim::{SimConfig, SimSetting, Simulation};
use crate::solver::cold::{solve_cold, Ablation, ColdOptions, ColdSolution};
use crate::solver::humans::HumanKernel;
use crate::solver::init::AlphaInit;
use crate::solver::joint::JointFocals;
use crate::solver::left_right::LeftRight;
use crate::solver::prepared::PreparedFrame;
use crate::solver::warm::solve_keypoints_only;
use crate::solver::warm_full::{solve_warm_full, WarmFullOptions};
use crate::solver::SolverMode;

/// Keypoints-only timestamps solved warm after each cold solve.
const WARM_FRAMES: usize = 10;

/// New pointmaps arrive every this-many seconds in each seed's sequence (timestamps 3, 6 and 9
/// at 10 Hz): those timestamps are also solved by a warm joint solve, each from the last.
const WARM_JOINT_EVERY_S: f64 = 0.3;

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct SolveBenchOptions {
    /// The simulation preset's name.
    pub preset: String,
    /// Simulation seeds: each a cold-solved timestamp, then its warm timestamps.
    pub seeds: Range<u64>,
    /// Global noise scale on every simulated error model (0 = exact observations).
    pub noise: f64,
    /// The reference solve's Adam iterations instead of the release's schedule (`None`, the
    /// baseline proper): fewer for quick runs, more to see where Adam converges.
    pub reference_iterations: Option<usize>,
    /// Changes to the preset's simulation, applied to every seed (`hsfm bench solve --sim`).
    pub sim_settings: Vec<SimSetting>,
    /// The kernel on L_Humans of every solve, both modes, every variant (the warm solves keep
    /// their cold solve's; `hsfm bench solve --human-kernel`).
    pub human_kernel: HumanKernel,
}

/// The fixed α values of the α-initialisation ablation (paper Table S.1).
pub const ALPHA_ABLATION: [f64; 2] = [1.0, 100.0];

/// Fast over reference for one metric (lower-is-better metrics: < 1 is fast better).
#[derive(Debug, Clone, serde::Serialize)]
pub struct MetricRatio {
    /// The metric's short name, e.g. `W-MPJPE` or `CCA@10`.
    pub metric: String,
    /// The fast solve's value, in the metric's unit; `None` if not computed.
    pub fast: Option<f64>,
    /// The reference solve's value, same unit; `None` if not computed.
    pub reference: Option<f64>,
    /// fast / reference.
    pub ratio: Option<f64>,
    /// Whether lower is better (errors; false for the RRA and CCA shares).
    pub lower_is_better: bool,
}

/// One row of the metrics table.
#[derive(Debug, Clone, serde::Serialize)]
pub struct MethodRow {
    /// The method's name, e.g. `HSfM (init.)` or `HSfM (fast)`.
    pub method: String,
    /// Its metrics, pooled over the seeds.
    pub metrics: MetricsReport,
}

/// The report of `hsfm bench solve`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SolveBenchReport {
    /// The simulation preset's name.
    pub preset: String,
    /// The changes made to the preset's simulation (`PATH=VALUE`).
    pub sim_settings: Vec<String>,
    /// The kernel on L_Humans, as `--human-kernel` takes it.
    pub human_kernel: String,
    /// Seeds whose fast and reference cold solves both succeeded.
    pub seeds: usize,
    /// Global noise scale on every simulated error model.
    pub noise: f64,
    /// The metrics table: initialisation, ablations, subsets, then the fast and reference
    /// solves.
    pub rows: Vec<MethodRow>,
    /// The fast cold solve's time per timestamp.
    pub solve_s_median: f64,
    /// The fast cold solve's longest time per timestamp, seconds.
    pub solve_s_max: f64,
    /// The reference cold solve's time per timestamp, and its Adam iterations.
    pub reference_s_median: f64,
    /// The reference cold solve's longest time per timestamp, seconds.
    pub reference_s_max: f64,
    /// Median Adam iterations of the reference solves.
    pub reference_iterations_median: usize,
    /// The iteration count of this run instead of the schedule's, if any (`None`: the release's
    /// schedule).
    pub reference_iterations_set: Option<usize>,
    /// Median over timestamps of reference seconds / fast seconds.
    pub time_ratio_reference_over_fast: f64,
    /// Median over timestamps of the final objective (5·L_Humans + L_Places), fast over
    /// reference (< 1: fast lower).
    pub objective_ratio_fast_over_reference: f64,
    /// Every metric of the two full solves, fast over reference.
    pub ratios: Vec<MetricRatio>,
    /// Warm keypoints-only timestamps after each cold solve (10 per seed at 10 Hz).
    pub warm_timestamps: usize,
    /// Median time of a warm keypoints-only timestamp, milliseconds.
    pub warm_ms_p50: f64,
    /// 95th percentile of that time, milliseconds.
    pub warm_ms_p95: f64,
    /// W-MPJPE over the warm timestamps, cameras from the cold solve.
    pub warm_w_mpjpe_m: Option<f64>,
    /// Warm joint solves of the timestamps with new pointmaps (three per seed), each from the
    /// seed's previous solution (the cold solve, then the last warm joint solve).
    pub warm_joint_timestamps: usize,
    /// Median time of a warm joint solve, milliseconds.
    pub warm_joint_ms_p50: f64,
    /// 95th percentile of that time, milliseconds.
    pub warm_joint_ms_p95: f64,
    /// W-MPJPE and TE over the warm joint timestamps.
    pub warm_joint_w_mpjpe_m: Option<f64>,
    /// TE over the warm joint timestamps, metres.
    pub warm_joint_te_m: Option<f64>,
    /// Peak resident memory of the process (VmHWM), MiB; `None` off Linux.
    pub peak_memory_mib: Option<f64>,
    /// Solves that failed with a solver error (e.g. nobody seen in the reference camera and
    /// another view), as "seed N, method: error". A failed fast or reference solve drops the
    /// seed from every row; a failed ablation drops it from that row only.
    pub failures: Vec<String>,
}

/// The median and the maximum (NaN when empty).
fn median_max(values: &[f64]) -> (f64, f64) {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    (
        sorted.get(sorted.len() / 2).copied().unwrap_or(f64::NAN),
        sorted.last().copied().unwrap_or(f64::NAN),
    )
}

/// The number-of-humans and number-of-cameras ablations (paper Table S.1): the same timestamp
/// solved (fast) with the first `humans` people and the first `cameras` cameras only, by the
/// full method or without L_Places (M2: what the scene adds when the people are few).
#[derive(Debug, Clone, PartialEq)]
struct Subset {
    name: String,
    cameras: usize,
    humans: usize,
    ablation: Ablation,
}

/// The subsets of a timestamp with `cameras` cameras and `humans` people: 1..humans−1 people
/// (all cameras), each also without L_Places, and 2, 4 and 8 cameras below `cameras` (all
/// people). The complete set is the "HSfM (fast)" row, and without L_Places the M2 row.
fn subsets(cameras: usize, humans: usize) -> Vec<Subset> {
    let mut out: Vec<Subset> = (1..humans.min(5))
        .flat_map(|h| {
            let people = format!("{h} human{}", if h == 1 { "" } else { "s" });
            [
                Subset {
                    name: format!("{people} (fast)"),
                    cameras,
                    humans: h,
                    ablation: Ablation::Full,
                },
                Subset {
                    name: format!("{people}, M2 (fast)"),
                    cameras,
                    humans: h,
                    ablation: Ablation::NoPlaces,
                },
            ]
        })
        .collect();
    out.extend(
        [2, 4, 8]
            .into_iter()
            .filter(|&c| c < cameras)
            .map(|c| Subset {
                name: format!("{c} cameras (fast)"),
                cameras: c,
                humans,
                ablation: Ablation::Full,
            }),
    );
    out
}

/// `frame` with its first `cameras` cameras (and the pairs among them) and the people whose
/// ids are among the `humans` smallest seen.
fn subset_frame(frame: &Frame, cameras: usize, humans: usize) -> Frame {
    let mut ids = frame.person_ids();
    ids.truncate(humans);
    let kept: Vec<CameraObservation> = frame
        .cameras
        .iter()
        .take(cameras)
        .map(|c| CameraObservation {
            people: c
                .people
                .iter()
                .filter(|p| ids.contains(&p.person_id))
                .cloned()
                .collect(),
            ..c.clone()
        })
        .collect();
    let has = |id: &str| kept.iter().any(|c| c.camera_id == id);
    Frame {
        stamp_ns: frame.stamp_ns,
        pointmaps: frame
            .pointmaps
            .iter()
            .filter(|p| has(&p.camera_i) && has(&p.camera_j))
            .cloned()
            .collect(),
        cameras: kept,
    }
}

/// Every metric of the table, fast over reference.
fn metric_ratios(fast: &MetricsReport, reference: &MetricsReport) -> Vec<MetricRatio> {
    let first = |v: &[Option<f64>]| v.first().copied().flatten();
    let rows: [(&str, Option<f64>, Option<f64>, bool); 9] = [
        ("W-MPJPE", fast.w_mpjpe_m, reference.w_mpjpe_m, true),
        ("GA-MPJPE", fast.ga_mpjpe_m, reference.ga_mpjpe_m, true),
        ("PA-MPJPE", fast.pa_mpjpe_m, reference.pa_mpjpe_m, true),
        ("TE", fast.te_m, reference.te_m, true),
        ("s-TE", fast.s_te_m, reference.s_te_m, true),
        ("AE", fast.ae_deg, reference.ae_deg, true),
        ("RRA@10", first(&fast.rra), first(&reference.rra), false),
        ("CCA@10", first(&fast.cca), first(&reference.cca), false),
        (
            "s-CCA@10",
            first(&fast.s_cca),
            first(&reference.s_cca),
            false,
        ),
    ];
    rows.into_iter()
        .map(|(metric, f, r, lower_is_better)| MetricRatio {
            metric: metric.into(),
            fast: f,
            reference: r,
            ratio: match (f, r) {
                (Some(f), Some(r)) if r != 0.0 => Some(f / r),
                _ => None,
            },
            lower_is_better,
        })
        .collect()
}

/// Runs the solve benchmark. Each finished seed is a note to `progress` with the time left: a
/// 20-seed run takes tens of minutes, most of them in the reference solves.
pub fn bench_solve(
    options: &SolveBenchOptions,
    body: &BodyModel,
    progress: &mut dyn ProgressSink,
) -> Result<SolveBenchReport, BenchError> {
    let mut truth_cams: Vec<Vec<Se3>> = Vec::new();
    let mut truth_joints: Vec<Vec<Vec<Vector3<f64>>>> = Vec::new();
    let (mut init_cams, mut init_joints) = (Vec::new(), Vec::new());
    let (mut times, mut reference_times, mut reference_iterations) =
        (Vec::new(), Vec::new(), Vec::new());
    let (mut time_ratios, mut objective_ratios) = (Vec::new(), Vec::new());
    // Per variant (M1, M2, α = 1 and α = 100 by the reference mode, focals free, L_Places in
    // metres by both modes, M2 and the full method with the detections as labelled): cameras
    // and joints per timestamp.
    // Every solve's options start here: the kernel is the run's.
    let base = ColdOptions {
        human_kernel: options.human_kernel,
        ..ColdOptions::default()
    };
    let fast = |ablation: Ablation, alpha_init: AlphaInit| ColdOptions {
        ablation,
        alpha_init,
        reference_iterations: options.reference_iterations,
        ..base
    };
    let variants: [(&str, ColdOptions); 9] = [
        ("M1 (detached)", fast(Ablation::Detached, AlphaInit::Ours)),
        (
            "M2 (no L_Places)",
            fast(Ablation::NoPlaces, AlphaInit::Ours),
        ),
        // The paper's α ablation is of the release's Adam schedule, so these rows are the
        // reference mode's: the fast mode's stage 1 solves (translations, betas, α) to
        // convergence, so from any α in its basin (α = 100 included) it reaches the same
        // solution as from ours (`solver::cold`'s module doc); the fast rows said nothing.
        (
            "α = 1 (ref.)",
            ColdOptions {
                mode: SolverMode::Reference,
                ..fast(Ablation::Full, AlphaInit::Fixed(ALPHA_ABLATION[0]))
            },
        ),
        (
            "α = 100 (ref.)",
            ColdOptions {
                mode: SolverMode::Reference,
                ..fast(Ablation::Full, AlphaInit::Fixed(ALPHA_ABLATION[1]))
            },
        ),
        // The joint stages moving the focals too (DESIGN §5.4's variables; `JointFocals`).
        (
            "focals free (fast)",
            ColdOptions {
                focals: JointFocals::Free,
                ..fast(Ablation::Full, AlphaInit::Ours)
            },
        ),
        // The release's exact objective (L_Places in metres), minimised and by its schedule.
        (
            "L_Places in m (fast)",
            fast(Ablation::MetricPlaces, AlphaInit::Ours),
        ),
        (
            "L_Places in m (ref.)",
            ColdOptions {
                mode: SolverMode::Reference,
                ..fast(Ablation::MetricPlaces, AlphaInit::Ours)
            },
        ),
        // Every detection as labelled, as the release takes them (`solver::left_right`).
        (
            "M2, as labelled (fast)",
            ColdOptions {
                left_right: LeftRight::AsDetected,
                ..fast(Ablation::NoPlaces, AlphaInit::Ours)
            },
        ),
        (
            "as labelled (fast)",
            ColdOptions {
                left_right: LeftRight::AsDetected,
                ..fast(Ablation::Full, AlphaInit::Ours)
            },
        ),
    ];
    let mut variant_rows: Vec<Vec<ScoredFrame>> = vec![Vec::new(); variants.len()];
    let mut failures: Vec<String> = Vec::new();
    let (mut fast_cams, mut fast_joints) = (Vec::new(), Vec::new());
    let (mut reference_cams, mut reference_joints) = (Vec::new(), Vec::new());
    let (mut warm_ms, mut warm_rows): (Vec<f64>, Vec<ScoredFrame>) = (Vec::new(), Vec::new());
    let (mut warm_joint_ms, mut warm_joint_rows): (Vec<f64>, Vec<ScoredFrame>) =
        (Vec::new(), Vec::new());
    // Per subset, its timestamps.
    let mut subset_rows: Vec<(Subset, Vec<ScoredFrame>)> = Vec::new();
    let started = Instant::now();
    let total = options.seeds.clone().count();
    let preset = SimConfig::preset(&options.preset)?.with_settings(&options.sim_settings)?;
    for (done, seed) in options.seeds.clone().enumerate() {
        let seed_started = Instant::now();
        let mut config = preset.clone();
        config.noise = options.noise;
        config.fps = 10.0;
        config.seconds = (WARM_FRAMES as f64 + 0.5) / config.fps;
        config.pointmap_every_s = WARM_JOINT_EVERY_S;
        config.images = false;
        let sim = Simulation::new(config, body, seed)?;
        let frame = sim.frame(0)?;
        let t = Instant::now();
        let solution = match solve_cold(body, &frame.frame, &base) {
            Ok(s) => s,
            Err(e) => {
                failures.push(format!("seed {seed}, HSfM (fast): {e}"));
                continue;
            }
        };
        let fast_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let reference = match solve_cold(
            body,
            &frame.frame,
            &ColdOptions {
                mode: SolverMode::Reference,
                reference_iterations: options.reference_iterations,
                ..base
            },
        ) {
            Ok(s) => s,
            Err(e) => {
                failures.push(format!("seed {seed}, HSfM (reference): {e}"));
                continue;
            }
        };
        times.push(fast_s);
        let reference_s = t.elapsed().as_secs_f64();
        reference_times.push(reference_s);
        reference_iterations.push(reference.iterations);
        time_ratios.push(reference_s / fast_s);
        objective_ratios.push(solution.final_objective / reference.final_objective);
        // Warm keypoints-only timestamps on the cold solve's scene; those with new pointmaps
        // also by a warm joint solve from the seed's last solution.
        let mut bodies = solution.bodies.clone();
        let mut last_joint: Option<ColdSolution> = None;
        for k in 1..=WARM_FRAMES.min(sim.num_frames().saturating_sub(1)) {
            let next = sim.frame(k)?;
            let t = Instant::now();
            let warm = solve_keypoints_only(body, &next.frame, &solution, &bodies)?;
            warm_ms.push(t.elapsed().as_secs_f64() * 1e3);
            if warm.person_ids == solution.person_ids {
                bodies = warm.bodies;
            }
            let truth_of = |ids: &[u32]| -> PeopleJoints {
                ids.iter()
                    .filter_map(|id| next.truth.person(*id).map(|p| p.coco17()))
                    .collect()
            };
            warm_rows.push(ScoredFrame {
                pred_camera_from_world: solution.camera_from_world(),
                pred_joints: coco17_joints(body, &bodies)?,
                true_camera_from_world: next.truth.camera_from_world.clone(),
                true_joints: truth_of(&solution.person_ids),
            });
            if next.frame.pointmaps.is_empty() {
                continue;
            }
            let previous = last_joint.as_ref().unwrap_or(&solution);
            let known = |id: u32| previous.body(id);
            let t = Instant::now();
            let prepared = PreparedFrame::at_pointmaps(
                &next.frame,
                &previous.problem.camera_ids,
                &next.frame.pointmaps,
            );
            match solve_warm_full(
                body,
                &prepared,
                &next.frame.pointmaps,
                previous,
                &known,
                &WarmFullOptions::default(),
            ) {
                Ok(joint) => {
                    warm_joint_ms.push(t.elapsed().as_secs_f64() * 1e3);
                    warm_joint_rows.push(ScoredFrame {
                        pred_camera_from_world: joint.full.camera_from_world(),
                        pred_joints: coco17_joints(body, &joint.full.bodies)?,
                        true_camera_from_world: next.truth.camera_from_world.clone(),
                        true_joints: truth_of(&joint.full.person_ids),
                    });
                    last_joint = Some(joint.full);
                }
                Err(e) => failures.push(format!("seed {seed}, warm joint at timestamp {k}: {e}")),
            }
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
        init_joints.push(coco17_joints(body, &solution.init_bodies)?);
        // Same inputs, same people: a mismatch would be a bug; keep the tables aligned.
        let push = |other: &ColdSolution,
                    cams: &mut Vec<Vec<Se3>>,
                    joints_out: &mut Vec<PeopleJoints>|
         -> Result<(), BenchError> {
            let chosen = if other.person_ids == solution.person_ids {
                other
            } else {
                &solution
            };
            cams.push(chosen.camera_from_world());
            joints_out.push(coco17_joints(body, &chosen.bodies)?);
            Ok(())
        };
        push(&solution, &mut fast_cams, &mut fast_joints)?;
        push(&reference, &mut reference_cams, &mut reference_joints)?;
        // The ablations on the same timestamp.
        let truth_of = |ids: &[u32]| -> PeopleJoints {
            ids.iter()
                .filter_map(|id| frame.truth.person(*id).map(|p| p.coco17()))
                .collect()
        };
        for (k, (name, variant)) in variants.iter().enumerate() {
            let ab = match solve_cold(body, &frame.frame, variant) {
                Ok(s) => s,
                Err(e) => {
                    failures.push(format!("seed {seed}, {name}: {e}"));
                    continue;
                }
            };
            variant_rows[k].push(ScoredFrame {
                pred_camera_from_world: ab.camera_from_world(),
                pred_joints: coco17_joints(body, &ab.bodies)?,
                true_camera_from_world: frame.truth.camera_from_world.clone(),
                true_joints: truth_of(&ab.person_ids),
            });
        }
        // The number of humans and of cameras.
        let people = frame.truth.people.len();
        for subset in subsets(frame.frame.cameras.len(), people) {
            let sub = subset_frame(&frame.frame, subset.cameras, subset.humans);
            let subset_options = ColdOptions {
                ablation: subset.ablation,
                ..base
            };
            let solved = match solve_cold(body, &sub, &subset_options) {
                Ok(s) => s,
                Err(e) => {
                    failures.push(format!("seed {seed}, {}: {e}", subset.name));
                    continue;
                }
            };
            let scored = ScoredFrame {
                pred_camera_from_world: solved.camera_from_world(),
                pred_joints: coco17_joints(body, &solved.bodies)?,
                true_camera_from_world: frame.truth.camera_from_world
                    [..subset.cameras.min(frame.truth.camera_from_world.len())]
                    .to_vec(),
                true_joints: truth_of(&solved.person_ids),
            };
            match subset_rows.iter_mut().find(|(s, _)| *s == subset) {
                Some((_, timestamps)) => timestamps.push(scored),
                None => subset_rows.push((subset, vec![scored])),
            }
        }
        truth_cams.push(frame.truth.camera_from_world.clone());
        truth_joints.push(truth_of(&solution.person_ids));
        let left = started.elapsed().as_secs_f64() / (done + 1) as f64 * (total - done - 1) as f64;
        progress.note(&format!(
            "bench solve: seed {seed} ({}/{total}) in {:.0} s (fast {fast_s:.2} s, \
             reference {reference_s:.1} s); about {:.0} min left",
            done + 1,
            seed_started.elapsed().as_secs_f64(),
            left / 60.0
        ));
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
    let mut rows = vec![MethodRow {
        method: "HSfM (init.)".into(),
        metrics: report(&init_cams, &init_joints)?,
    }];
    for (k, (name, ..)) in variants.iter().enumerate() {
        rows.push(MethodRow {
            method: (*name).into(),
            metrics: evaluate(&variant_rows[k])?,
        });
    }
    for (subset, timestamps) in &subset_rows {
        rows.push(MethodRow {
            method: subset.name.clone(),
            metrics: evaluate(timestamps)?,
        });
    }
    let fast = report(&fast_cams, &fast_joints)?;
    let reference = report(&reference_cams, &reference_joints)?;
    let ratios = metric_ratios(&fast, &reference);
    rows.push(MethodRow {
        method: "HSfM (fast)".into(),
        metrics: fast,
    });
    rows.push(MethodRow {
        method: "HSfM (reference)".into(),
        metrics: reference,
    });
    let warm_w_mpjpe_m = if warm_rows.is_empty() {
        None
    } else {
        evaluate(&warm_rows)?.w_mpjpe_m
    };
    let warm_joint = if warm_joint_rows.is_empty() {
        None
    } else {
        Some(evaluate(&warm_joint_rows)?)
    };
    warm_ms.sort_by(f64::total_cmp);
    warm_joint_ms.sort_by(f64::total_cmp);
    let (solve_s_median, solve_s_max) = median_max(&times);
    let (reference_s_median, reference_s_max) = median_max(&reference_times);
    reference_iterations.sort_unstable();
    Ok(SolveBenchReport {
        preset: options.preset.clone(),
        sim_settings: options
            .sim_settings
            .iter()
            .map(ToString::to_string)
            .collect(),
        human_kernel: options.human_kernel.to_string(),
        seeds: times.len(),
        noise: options.noise,
        rows,
        solve_s_median,
        solve_s_max,
        reference_s_median,
        reference_s_max,
        reference_iterations_median: reference_iterations
            .get(reference_iterations.len() / 2)
            .copied()
            .unwrap_or(0),
        reference_iterations_set: options.reference_iterations,
        time_ratio_reference_over_fast: median_max(&time_ratios).0,
        objective_ratio_fast_over_reference: median_max(&objective_ratios).0,
        ratios,
        warm_timestamps: warm_ms.len(),
        warm_ms_p50: percentile(&warm_ms, 0.5),
        warm_ms_p95: percentile(&warm_ms, 0.95),
        warm_w_mpjpe_m,
        warm_joint_timestamps: warm_joint_ms.len(),
        warm_joint_ms_p50: percentile(&warm_joint_ms, 0.5),
        warm_joint_ms_p95: percentile(&warm_joint_ms, 0.95),
        warm_joint_w_mpjpe_m: warm_joint.as_ref().and_then(|m| m.w_mpjpe_m),
        warm_joint_te_m: warm_joint.as_ref().and_then(|m| m.te_m),
        peak_memory_mib: peak_memory_mib(),
        failures,
    })
}

impl fmt::Display for SolveBenchReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "hsfm bench solve: {} seeds of {} at noise {}",
            self.seeds, self.preset, self.noise
        )?;
        if !self.sim_settings.is_empty() {
            writeln!(f, "  simulation changed: {}", self.sim_settings.join(", "))?;
        }
        if self.human_kernel != HumanKernel::Squared.to_string() {
            writeln!(f, "  L_Humans kernel: {}", self.human_kernel)?;
        }
        let opt = |v: Option<f64>| v.map_or("n/a".to_string(), |x| format!("{x:.3}"));
        writeln!(
            f,
            "  {:<21} {:>8} {:>8} {:>8} {:>7} {:>7} {:>6} {:>7} {:>7} {:>8}",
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
                "  {:<21} {:>8} {:>8} {:>8} {:>7} {:>7} {:>6} {:>7} {:>7} {:>8}",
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
        let ratio = |r: &MetricRatio| {
            r.ratio
                .map_or("n/a".to_string(), |x| format!("{}={x:.3}", r.metric))
        };
        writeln!(
            f,
            "  fast / reference (lower-is-better: < 1 fast better; RRA/CCA: > 1 fast better):"
        )?;
        writeln!(
            f,
            "    {}",
            self.ratios.iter().map(ratio).collect::<Vec<_>>().join("  ")
        )?;
        writeln!(
            f,
            "    final objective (5·L_Humans + L_Places): median fast / reference {:.3}",
            self.objective_ratio_fast_over_reference
        )?;
        writeln!(
            f,
            "  fast cold solve: median {:.2} s, max {:.2} s per timestamp",
            self.solve_s_median, self.solve_s_max
        )?;
        writeln!(
            f,
            "  reference cold solve: median {:.1} s, max {:.1} s per timestamp, {} Adam iterations \
             (median; {}); reference s / fast s: median {:.1}×",
            self.reference_s_median,
            self.reference_s_max,
            self.reference_iterations_median,
            self.reference_iterations_set.map_or(
                "the release's schedule".to_string(),
                |c| format!("{c} set for this run, not the release's schedule")
            ),
            self.time_ratio_reference_over_fast
        )?;
        writeln!(
            f,
            "  warm keypoints-only timestamps: {} at median {:.1} ms, p95 {:.1} ms; W-MPJPE {}",
            self.warm_timestamps,
            self.warm_ms_p50,
            self.warm_ms_p95,
            opt(self.warm_w_mpjpe_m)
        )?;
        writeln!(
            f,
            "  warm joint timestamps (new pointmaps every {WARM_JOINT_EVERY_S} s): {} at median \
             {:.1} ms, p95 {:.1} ms; W-MPJPE {}, TE {}",
            self.warm_joint_timestamps,
            self.warm_joint_ms_p50,
            self.warm_joint_ms_p95,
            opt(self.warm_joint_w_mpjpe_m),
            opt(self.warm_joint_te_m)
        )?;
        if let Some(m) = self.peak_memory_mib {
            writeln!(f, "  peak memory: {m:.0} MiB")?;
        }
        if !self.failures.is_empty() {
            writeln!(
                f,
                "  failed solves ({}; left out of their rows):",
                self.failures.len()
            )?;
            for failure in &self.failures {
                writeln!(f, "    {failure}")?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observation::{PairPointmap, PersonObservation};

    fn camera(id: &str, people: &[u32]) -> CameraObservation {
        CameraObservation {
            camera_id: id.into(),
            width: 64,
            height: 36,
            people: people
                .iter()
                .map(|&person_id| PersonObservation {
                    person_id,
                    bbox: [0.0, 0.0, 1.0, 1.0],
                    score: 1.0,
                    keypoints: vec![[0.0, 0.0, 1.0]; 17],
                    body_init: None,
                })
                .collect(),
            image: None,
        }
    }

    fn pair(i: &str, j: &str) -> PairPointmap {
        PairPointmap {
            camera_i: i.into(),
            camera_j: j.into(),
            width: 1,
            height: 1,
            crop: [1.0, 1.0, 0.0, 0.0],
            pts_i: vec![],
            pts_j: vec![],
            conf_i: vec![],
            conf_j: vec![],
        }
    }

    #[test]
    fn the_subsets_are_fewer_humans_and_fewer_cameras() {
        let names: Vec<String> = subsets(8, 6).into_iter().map(|s| s.name).collect();
        assert_eq!(
            names,
            [
                "1 human (fast)",
                "1 human, M2 (fast)",
                "2 humans (fast)",
                "2 humans, M2 (fast)",
                "3 humans (fast)",
                "3 humans, M2 (fast)",
                "4 humans (fast)",
                "4 humans, M2 (fast)",
                "2 cameras (fast)",
                "4 cameras (fast)"
            ]
        );
        let rig4 = subsets(4, 4);
        assert_eq!(rig4.len(), 7);
        assert_eq!((rig4[6].cameras, rig4[6].humans), (2, 4));
        assert_eq!((rig4[1].humans, rig4[1].ablation), (1, Ablation::NoPlaces));
        assert!(subsets(2, 1).is_empty());
    }

    #[test]
    fn a_subset_frame_keeps_the_first_cameras_their_pairs_and_the_first_people() {
        let frame = Frame {
            stamp_ns: 7,
            cameras: vec![
                camera("a", &[5, 2, 9]),
                camera("b", &[9, 2]),
                camera("c", &[2, 5]),
            ],
            pointmaps: vec![
                pair("a", "b"),
                pair("b", "a"),
                pair("a", "c"),
                pair("c", "b"),
            ],
        };
        let sub = subset_frame(&frame, 2, 2);
        assert_eq!(sub.stamp_ns, 7);
        let ids: Vec<(String, Vec<u32>)> = sub
            .cameras
            .iter()
            .map(|c| {
                (
                    c.camera_id.clone(),
                    c.people.iter().map(|p| p.person_id).collect(),
                )
            })
            .collect();
        assert_eq!(
            ids,
            [("a".to_string(), vec![5, 2]), ("b".to_string(), vec![2])]
        );
        let pairs: Vec<(&str, &str)> = sub
            .pointmaps
            .iter()
            .map(|p| (p.camera_i.as_str(), p.camera_j.as_str()))
            .collect();
        assert_eq!(pairs, [("a", "b"), ("b", "a")]);
        assert_eq!(subset_frame(&frame, 3, 3), frame);
    }
}
