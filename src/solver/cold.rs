//! A cold solve of one timestamp, the release's three stages in order: scene alignment, world
//! initialisation, stage 1 (bodies and α, cameras held), stage 2 (+ the scene, cameras,
//! focals, global orientations; body and feet keypoints), stage 3 (+ body and hand poses; all
//! 133 keypoints) — by the fast solver here, or by the release's Adam schedule
//! ([`super::reference`]) from the same prefix ([`cold_start`]).
//!
//! The fast mode does not depend on α's initialisation within stage 1's basin: stage 1
//! ([`fit_bodies`] with `fit_alpha`) is a Levenberg–Marquardt solve of every person's
//! translation and betas and α (a Schur complement onto α) with the cameras held, run to a
//! relative decrease of 1e-10 — a minimisation to convergence, not a schedule — so α = 100 and
//! our closed-form α (≈ 20–50 on rig4) end stage 1 at the same (α, bodies), and stages 2–3
//! start from the same state (`hsfm bench solve`'s fast α = 100 row matched the full method to
//! ~1e-9). α = 1 is outside that basin: people behind a camera drop their residuals there
//! (see [`super::humans::person_residuals`]), and the fit settles elsewhere. The reference
//! mode's Adam runs a fixed schedule whose length (15 α iterations, clamped) and steps depend
//! on the start, so its α ablation (the paper's Table S.1) differs from the start; the bench's
//! α rows use it.
//!
//! Before and after stage 1, the fast mode moves anyone whose body crosses the image plane of a
//! camera that detects them back onto their detections' rays ([`super::cheirality`]): LM cannot
//! carry a body through that singularity, where the release's small Adam steps walk through it.
//! After stage 1 it also relabels the views whose left and right keypoints are exchanged
//! against the multi-view body and fits stage 1 again ([`super::left_right`];
//! [`ColdOptions::left_right`]).
//!
//! L_Humans has two options beyond the release's, in both modes and through the warm solves
//! of a sequence: the body prior ([`ColdOptions::shape_prior`], default the detections'
//! body-init betas and body poses as the centres of a shape and a pose prior; see
//! [`ShapePrior`]) and the kernel on its keypoint terms
//! ([`ColdOptions::human_kernel`], default `Squared`; see [`HumanKernel`]). `ShapePrior::Zero`
//! with `HumanKernel::Squared` is the release's objective.

use super::bodies::{fit_bodies, BodyFitOptions, BodyFitReport, BodyParamSet};
use super::cheirality::replace_crossing_people;
use super::humans::{HumanKernel, PersonViews, ShapePrior};
use super::init::{AlphaInit, InitRecipe};
use super::joint::{
    cameras_of, solve_joint_stage, solve_joint_stage_measured, JointFocals, JointOptions,
    JointReport, PlacesTerm,
};
use super::left_right::{relabel_inverted_views, LeftRight, MAX_ROUNDS};
use super::prepared::PreparedFrame;
use super::solution::{SolveHistory, SolvedState};
use super::start::{cold_start, stage, ColdStart, COARSE_STRIDE, STAGE2};
use super::{SolverError, SolverMode};
use crate::body::{BodyModel, BodyParams};
use crate::observation::{Frame, PairPointmap};
use crate::scene::{SceneProblem, SceneState};

pub use super::solution::ColdSolution;
pub use super::start::Ablation;

/// The options of a cold solve.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ColdOptions {
    /// The fast solver or the release's Adam schedule ([`SolverMode`]).
    pub mode: SolverMode,
    /// The full method or one of the paper's ablations ([`Ablation`]).
    pub ablation: Ablation,
    /// α's world initialisation (the paper's Table S.1 ablation).
    pub alpha_init: AlphaInit,
    /// Whose recipe places the people at initialisation ([`InitRecipe`]; ours by default,
    /// the release's to reproduce the paper's initialisation rows).
    pub init_recipe: InitRecipe,
    /// Reference mode only: run exactly this many Adam iterations (`None`: the release's
    /// schedule). The stages keep their shares of the run. Fewer are for quick runs and tests,
    /// more for checking where the schedule stops against where Adam converges; neither is the
    /// baseline itself.
    pub reference_iterations: Option<usize>,
    /// Fast mode only: whether the joint stages move the focal lengths ([`JointFocals`]). The
    /// reference mode is the release's schedule, whose Adam always moves them.
    pub focals: JointFocals,
    /// Where the shape prior is centred, in both modes, so that they minimise one objective
    /// ([`ShapePrior`]; default the detections' body-init betas; `ShapePrior::Zero` with the
    /// reference mode is the release's exact objective).
    pub shape_prior: ShapePrior,
    /// The kernel on L_Humans' keypoint terms, both modes (default `Squared`, the release's
    /// keypoint term to the bit; with `ShapePrior::Zero` too, the release's whole objective):
    /// a robust one for detections with gross outliers ([`HumanKernel`]).
    pub human_kernel: HumanKernel,
    /// Fast mode only: whether views whose left and right keypoints are exchanged are found
    /// and relabelled after stage 1 ([`LeftRight`]; default `Resolve`). The reference mode is
    /// the release's schedule and takes every detection as labelled, and so do the warm
    /// solves of a sequence.
    pub left_right: LeftRight,
}

/// Solves one timestamp from scratch: scene alignment, world initialisation and the three
/// stages, by the solver and with the ablation and options `options` names
/// (`ColdOptions::default()`: the fast solver, the full method).
pub fn solve_cold(
    model: &BodyModel,
    frame: &Frame,
    options: &ColdOptions,
) -> Result<ColdSolution, SolverError> {
    solve_cold_prepared(
        model,
        &frame.pointmaps,
        &PreparedFrame::of_frame(frame),
        options,
    )
}

/// [`solve_cold`] of pointmaps and detections already prepared on the pointmaps' cameras and
/// crops (a sequence prepares each timestamp once for its cold and warm paths).
pub(crate) fn solve_cold_prepared(
    model: &BodyModel,
    pointmaps: &[PairPointmap],
    prepared: &PreparedFrame,
    options: &ColdOptions,
) -> Result<ColdSolution, SolverError> {
    options
        .human_kernel
        .check()
        .map_err(SolverError::InvalidOptions)?;
    let start = cold_start(
        model,
        pointmaps,
        prepared,
        options.alpha_init,
        options.init_recipe,
    )?;
    match options.mode {
        SolverMode::Fast => solve_fast(model, start, options),
        SolverMode::Reference => super::reference::solve_reference(
            model,
            start,
            options.ablation,
            options.reference_iterations,
            options.shape_prior,
            options.human_kernel,
        ),
    }
}

/// The fast mode from the shared prefix.
fn solve_fast(
    model: &BodyModel,
    start: ColdStart,
    options: &ColdOptions,
) -> Result<ColdSolution, SolverError> {
    let ColdOptions {
        ablation,
        focals,
        shape_prior,
        human_kernel: kernel,
        left_right,
        ..
    } = *options;
    let ColdStart {
        problem,
        crops,
        mut scene,
        init,
        mut people,
        mut bodies,
    } = start;
    let init_bodies = bodies.clone();
    let mut alpha = init.alpha;
    let init_alpha = alpha;
    let stage1_options = stage(BodyParamSet::STAGE1, 5.0, false, shape_prior, kernel);
    let held = cameras_of(&problem, &scene);
    replace_crossing_people(model, &people, &mut bodies, &held, alpha, &stage1_options)?;
    let fit = |people: &[PersonViews], bodies: &mut [BodyParams], alpha: &mut f64| {
        fit_bodies(model, people, bodies, &held, alpha, &stage1_options)
    };
    let mut stage1 = fit(&people, &mut bodies, &mut alpha)?;
    let merge = |first: BodyFitReport, again: BodyFitReport| BodyFitReport {
        iterations: first.iterations + again.iterations,
        initial_cost: first.initial_cost,
        final_cost: again.final_cost,
    };
    // Stage 1 can also carry someone into a camera's image plane; re-place and fit again.
    if replace_crossing_people(model, &people, &mut bodies, &held, alpha, &stage1_options)? > 0 {
        stage1 = merge(stage1, fit(&people, &mut bodies, &mut alpha)?);
    }
    let mut relabelled_views = Vec::new();
    if left_right == LeftRight::Resolve {
        for _ in 0..MAX_ROUNDS {
            let relabelled = relabel_inverted_views(model, &mut people, &bodies, &held, alpha)?;
            if relabelled.is_empty() {
                break;
            }
            stage1 = merge(stage1, fit(&people, &mut bodies, &mut alpha)?);
            relabelled_views.extend(relabelled);
        }
    }
    let mut places_at_end = None;
    let (stage2, stage3) = match ablation {
        Ablation::Detached => {
            // Stages 2–3 on the bodies alone, cameras held where the scene put them.
            let cameras = cameras_of(&problem, &scene);
            let s2 = fit_bodies(
                model,
                &people,
                &mut bodies,
                &cameras,
                &mut alpha,
                &stage(STAGE2, 10.0, false, shape_prior, kernel),
            )?;
            let s3 = fit_bodies(
                model,
                &people,
                &mut bodies,
                &cameras,
                &mut alpha,
                &stage(BodyParamSet::ALL, 5.0, true, shape_prior, kernel),
            )?;
            let report = |r: &BodyFitReport| JointReport {
                sweeps: r.iterations,
                objective_history: vec![r.initial_cost, r.final_cost],
            };
            (report(&s2), report(&s3))
        }
        Ablation::Full | Ablation::NoPlaces | Ablation::MetricPlaces => {
            let (s2, s3, places) = joint_stages(
                model,
                &people,
                &mut bodies,
                &problem,
                &mut scene,
                &mut alpha,
                ablation.places(),
                focals,
                &JointSchedule {
                    shape_prior,
                    ..JointSchedule::COLD
                },
                kernel,
            )?;
            places_at_end = Some(places);
            (s2, s3)
        }
    };
    ColdSolution::measured(
        model,
        SolvedState {
            problem,
            crops,
            scene,
            alpha,
            people,
            bodies,
            places: places_at_end,
        },
        SolveHistory {
            mode: SolverMode::Fast,
            iterations: stage1.iterations + stage2.sweeps + stage3.sweeps,
            init,
            init_alpha,
            init_bodies,
            stage1,
            stage2,
            stage3,
            relabelled_views,
        },
        shape_prior,
        kernel,
    )
}

/// How much work the joint stages do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct JointSchedule {
    /// Run stage 2 (global orientations, body and feet keypoints) before stage 3.
    pub stage2: bool,
    /// Sweeps of each stage on the coarse grid, at most.
    pub coarse_sweeps: usize,
    /// LM iterations of the camera–α–body block per sweep.
    pub lm_iterations: usize,
    /// One last stage-3 sweep at full resolution.
    pub full_resolution_sweep: bool,
    /// The full-resolution depth pass after the coarse stages: Newton iterations per pixel at
    /// most, and the relative step that ends them.
    pub depth_iterations: usize,
    pub depth_tolerance: f64,
    /// Stages 2 and 3 hold every body's betas (a warm solve's people keep their shapes).
    pub hold_betas: bool,
    /// Where the shape prior is centred.
    pub shape_prior: ShapePrior,
}

impl JointSchedule {
    /// A cold solve's. Its full-resolution depth pass needs only to start the last sweep,
    /// which solves the depths again to 1e-9. With the focals held, three coarse sweeps of ten
    /// LM iterations reach the metrics of six and twelve (rig4 at DUSt3R-level pair errors,
    /// seeds 0–5, 256×144: W-MPJPE 0.073 m in all three, TE 0.109 vs 0.112 m;
    /// `examples/calibrate`).
    pub const COLD: Self = Self {
        stage2: true,
        coarse_sweeps: 3,
        lm_iterations: 10,
        full_resolution_sweep: true,
        depth_iterations: 4,
        depth_tolerance: 1e-4,
        hold_betas: false,
        shape_prior: ShapePrior::BodyInit,
    };
}

/// Stages 2 and 3 of the joint problem (with L_Places unless `places` is off, the ablation M2):
/// on every 4th pixel and row (the scene terms still pool ~10⁴ pixels per pair side), then the
/// full-resolution depths and one last full-resolution sweep. `kernel` is L_Humans'.
#[allow(clippy::too_many_arguments, reason = "the state of the joint problem")]
pub(crate) fn joint_stages(
    model: &BodyModel,
    people: &[PersonViews],
    bodies: &mut [BodyParams],
    problem: &SceneProblem,
    scene: &mut SceneState,
    alpha: &mut f64,
    places: PlacesTerm,
    focals: JointFocals,
    schedule: &JointSchedule,
    kernel: HumanKernel,
) -> Result<(JointReport, JointReport, f64), SolverError> {
    let joint = |bodies: BodyFitOptions| JointOptions {
        bodies,
        max_sweeps: schedule.coarse_sweeps,
        lm_iterations: schedule.lm_iterations,
        relative_tolerance: 1e-4,
        places,
        focals,
    };
    let hold = |set: BodyParamSet| BodyParamSet {
        betas: set.betas && !schedule.hold_betas,
        ..set
    };
    let (stage2_params, stage3_params) = (hold(STAGE2), hold(BodyParamSet::ALL));
    // The coarse grid is every COARSE_STRIDE-th pointmap pixel whatever grid the problem holds.
    let (coarse, kept) = problem.subsampled((COARSE_STRIDE / problem.stride).max(1));
    let mut coarse_scene = SceneState {
        depth: scene
            .depth
            .iter()
            .map(|d| kept.iter().map(|&k| d[k]).collect())
            .collect(),
        ..scene.clone()
    };
    let stage2 = if schedule.stage2 {
        solve_joint_stage(
            model,
            people,
            bodies,
            &coarse,
            &mut coarse_scene,
            alpha,
            &joint(stage(
                stage2_params,
                10.0,
                false,
                schedule.shape_prior,
                kernel,
            )),
        )?
    } else {
        JointReport {
            sweeps: 0,
            objective_history: Vec::new(),
        }
    };
    let mut stage3 = solve_joint_stage(
        model,
        people,
        bodies,
        &coarse,
        &mut coarse_scene,
        alpha,
        &joint(stage(
            stage3_params,
            5.0,
            true,
            schedule.shape_prior,
            kernel,
        )),
    )?;
    // Carry the cameras, focals and pairs up; each view's depths keep their coarse change of scale.
    let depth_scale: Vec<f64> = (0..problem.num_cameras())
        .map(|v| {
            let log_ratio: f64 = kept
                .iter()
                .enumerate()
                .map(|(i, &k)| (coarse_scene.depth[v][i] / scene.depth[v][k]).ln())
                .sum::<f64>()
                / kept.len() as f64;
            log_ratio.exp()
        })
        .collect();
    scene.world_from_camera = coarse_scene.world_from_camera;
    scene.focal = coarse_scene.focal;
    scene.world_from_pair = coarse_scene.world_from_pair;
    for (d, s) in scene.depth.iter_mut().zip(&depth_scale) {
        d.iter_mut().for_each(|x| *x *= s);
    }
    let (depth, cost): (Vec<Vec<f64>>, Vec<f64>) = (0..problem.num_cameras())
        .map(|v| {
            crate::scene::fast::depth_pass_and_cost(
                problem,
                scene,
                v,
                schedule.depth_iterations,
                schedule.depth_tolerance,
            )
        })
        .unzip();
    scene.depth = depth;
    let mut places_at_end = cost.iter().sum::<f64>() / problem.area();
    if schedule.full_resolution_sweep {
        let (last, places) = solve_joint_stage_measured(
            model,
            people,
            bodies,
            problem,
            scene,
            alpha,
            &JointOptions {
                max_sweeps: 1,
                ..joint(stage(
                    stage3_params,
                    5.0,
                    true,
                    schedule.shape_prior,
                    kernel,
                ))
            },
        )?;
        // Without L_Places the sweep moved the cameras under the old depths: measure again.
        places_at_end = match places {
            Some(p) => p,
            None => problem.objective(scene),
        };
        stage3.sweeps += last.sweeps;
        stage3.objective_history.extend(last.objective_history);
    }
    Ok((stage2, stage3, places_at_end))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::COCO17_COUNT;
    use crate::geometry::Se3;
    use crate::parallel::on_threads;
    use crate::sim::{PointmapSize, SimConfig, SimFrame, Simulation};
    use crate::solver::solution::final_objective;

    /// A fast cold solve with `ablation`.
    fn solve_ablation(body: &BodyModel, frame: &Frame, ablation: Ablation) -> ColdSolution {
        solve_cold(
            body,
            frame,
            &ColdOptions {
                ablation,
                ..ColdOptions::default()
            },
        )
        .unwrap()
    }

    /// The first timestamp of a simulated rig4 with `width`×`height` pointmaps.
    fn rig4_timestamp(body: &BodyModel, width: u32, height: u32, seed: u64) -> SimFrame {
        let mut config = SimConfig::preset("rig4").unwrap();
        config.seconds = 0.0;
        config.images = false;
        config.pointmap_size = PointmapSize::Fixed { width, height };
        Simulation::new(config, body, seed)
            .unwrap()
            .frame(0)
            .unwrap()
    }

    /// The objective a fast solve reports, taken from its last depth pass (or measured again
    /// after a sweep without L_Places), is the one a full pass measures at its state; so is
    /// its L_Places part.
    #[test]
    fn reported_final_objective_is_the_state_s_objective() {
        let body = BodyModel::open_body().unwrap();
        let f = rig4_timestamp(&body, 64, 36, 4);
        for ablation in [Ablation::Full, Ablation::NoPlaces] {
            let s = solve_ablation(&body, &f.frame, ablation);
            let people = s.people_views(&f.frame.cameras);
            assert_eq!(people.len(), s.person_ids.len());
            let measured = final_objective(
                &body,
                &people,
                &s.bodies,
                &s.problem,
                &s.scene,
                s.alpha,
                None,
                ShapePrior::default(),
                s.human_kernel,
            )
            .unwrap()
            .0;
            assert!(
                (s.final_objective - measured).abs() <= 1e-9 * measured,
                "{ablation:?}: reported {} vs measured {measured}",
                s.final_objective
            );
            let places = s.problem.objective(&s.scene);
            assert!(
                (s.final_places - places).abs() <= 1e-9 * places,
                "{ablation:?}: reported L_Places {} vs measured {places}",
                s.final_places
            );
        }
    }

    /// The fast mode's joint stages keep the scene alignment's focals to the last bit (M2
    /// too), and move them when told to (`JointFocals::Free`), with a lower objective: the
    /// focals are free variables of the same objective, held because it is flat along them.
    #[test]
    fn the_joint_stages_hold_the_focals_unless_told_otherwise() {
        let body = BodyModel::open_body().unwrap();
        let f = rig4_timestamp(&body, 64, 36, 1);
        let aligned = cold_start(
            &body,
            &f.frame.pointmaps,
            &PreparedFrame::of_frame(&f.frame),
            AlphaInit::Ours,
            InitRecipe::Ours,
        )
        .unwrap()
        .scene
        .focal;
        for ablation in [Ablation::Full, Ablation::NoPlaces] {
            let s = solve_ablation(&body, &f.frame, ablation);
            assert_eq!(s.scene.focal, aligned, "{ablation:?}");
        }
        let held = solve_cold(&body, &f.frame, &ColdOptions::default()).unwrap();
        let free = solve_cold(
            &body,
            &f.frame,
            &ColdOptions {
                focals: JointFocals::Free,
                ..ColdOptions::default()
            },
        )
        .unwrap();
        let moved = free
            .scene
            .focal
            .iter()
            .zip(&aligned)
            .map(|(a, b)| (a / b - 1.0).abs())
            .fold(0.0, f64::max);
        assert!(moved > 1e-3, "free focals moved by {moved}");
        assert!(
            free.final_objective < held.final_objective,
            "free {} vs held {}",
            free.final_objective,
            held.final_objective
        );
    }

    /// Deterministic for given inputs and thread count (issue 5): two fast solves of one
    /// timestamp agree to the last bit, in cameras, α and bodies.
    #[test]
    fn the_fast_solve_is_deterministic_on_any_thread_count() {
        let body = BodyModel::open_body().unwrap();
        // Large enough that the per-pixel reductions run in several chunks.
        let frame = rig4_timestamp(&body, 192, 108, 4).frame;
        let on = |threads: usize| {
            on_threads(threads, || {
                solve_cold(&body, &frame, &ColdOptions::default()).unwrap()
            })
        };
        let a = on(1);
        for b in [on(2), on(3), on(2)] {
            assert_same_bits(&a, &b);
        }
    }

    /// Two solutions agree to the last bit, in cameras, α, scene, bodies and objective.
    fn assert_same_bits(a: &ColdSolution, b: &ColdSolution) {
        assert_eq!(a.alpha.to_bits(), b.alpha.to_bits());
        assert_eq!(a.camera_from_world(), b.camera_from_world());
        assert_eq!(a.scene, b.scene);
        assert_eq!(a.bodies, b.bodies);
        assert_eq!(a.final_objective.to_bits(), b.final_objective.to_bits());
    }

    /// The reference mode is as reproducible as the fast one: two threads and three give the
    /// bits of one (its scene gradient sums per-pixel terms in fixed chunks).
    #[test]
    fn the_reference_solve_is_deterministic_on_any_thread_count() {
        let body = BodyModel::open_body().unwrap();
        // 5184 pixels per view: the scene gradient's sums run in two chunks.
        let frame = rig4_timestamp(&body, 96, 54, 2).frame;
        let options = ColdOptions {
            mode: SolverMode::Reference,
            ..ColdOptions::default()
        };
        let on =
            |threads: usize| on_threads(threads, || solve_cold(&body, &frame, &options).unwrap());
        let a = on(1);
        for b in [on(2), on(3)] {
            assert_same_bits(&a, &b);
        }
    }

    /// A rig4 timestamp with two people, one at the 5th and one at the 95th height
    /// percentile of the simulator's shapes (betas ~ N(0, 1): h(0) ∓ 1.645 |∂h/∂β|), their
    /// other betas as drawn; the people in `(short, tall)` order.
    fn short_and_tall(body: &BodyModel, seed: u64) -> (SimFrame, [u32; 2]) {
        short_and_tall_with(body, seed, |_| {})
    }

    /// [`short_and_tall`] with a change to the simulator's settings.
    fn short_and_tall_with(
        body: &BodyModel,
        seed: u64,
        change: impl Fn(&mut SimConfig),
    ) -> (SimFrame, [u32; 2]) {
        let mut config = SimConfig::preset("rig4").unwrap();
        change(&mut config);
        config.seconds = 0.0;
        config.images = false;
        config.pointmap_size = PointmapSize::Fixed {
            width: 64,
            height: 36,
        };
        config.people.count = (2, 2);
        let drawn = Simulation::new(config.clone(), body, seed).unwrap();
        let n = drawn.people()[0].betas.len();
        let height = |b: &[f64]| body.standing_height(b).unwrap();
        let unit = |k: usize| {
            (0..n)
                .map(|j| if j == k { 1.0 } else { 0.0 })
                .collect::<Vec<_>>()
        };
        let slope = (height(&unit(0)) - height(&vec![0.0; n])).abs();
        let spread = 1.645 * slope * config.people.betas_sigma;
        let targets = [
            height(&vec![0.0; n]) - spread,
            height(&vec![0.0; n]) + spread,
        ];
        let people: Vec<_> = drawn
            .people()
            .iter()
            .zip(targets)
            .map(|(p, target)| {
                // Beta 0 carries the height: secant steps on it to the target.
                let mut betas = p.betas.clone();
                let at = |b0: f64, betas: &mut Vec<f64>| {
                    betas[0] = b0;
                    height(betas)
                };
                let (mut x0, mut x1) = (0.0, 1.0);
                let (mut h0, mut h1) = (at(x0, &mut betas), at(x1, &mut betas));
                for _ in 0..20 {
                    if (h1 - target).abs() < 1e-6 {
                        break;
                    }
                    let x2 = x1 + (target - h1) * (x1 - x0) / (h1 - h0);
                    (x0, h0) = (x1, h1);
                    x1 = x2;
                    h1 = at(x1, &mut betas);
                }
                assert!((h1 - target).abs() < 1e-4, "height {h1} for {target}");
                crate::sim::PersonSpec { betas, ..p.clone() }
            })
            .collect();
        let ids = [people[0].person_id, people[1].person_id];
        let sim = Simulation::from_parts(
            config,
            body,
            seed,
            drawn.scene().clone(),
            drawn.cameras().to_vec(),
            people,
        )
        .unwrap();
        (sim.frame(0).unwrap(), ids)
    }

    /// The metric scale follows the people's real heights with the body-init prior: a 5th-
    /// and a 95th-percentile person end within 2 % of their heights on average over four
    /// seeds, and the world within 2 % of metric. Centred on zero (the release) both end at
    /// the mean shape's height, the short one 11 % too tall, the tall one 9 % too short, the
    /// world 6.4 % off. Measured (64×36, seeds 0–3): heights 1.001 / 1.005 of the truth, scale
    /// error 1.1 % (2.6 % with the shape prior alone, `BodyInitShape`); zero: 1.111 / 0.909,
    /// 6.4 %.
    #[test]
    fn the_metric_scale_follows_short_and_tall_people() {
        let body = BodyModel::open_body().unwrap();
        let frames: Vec<_> = (0..4).map(|seed| short_and_tall(&body, seed)).collect();
        let measure = |shape_prior: ShapePrior| {
            let (mut ratios, mut scale_errors) = ([0.0; 2], 0.0);
            for (f, ids) in &frames {
                let s = solve_cold(
                    &body,
                    &f.frame,
                    &ColdOptions {
                        shape_prior,
                        ..ColdOptions::default()
                    },
                )
                .unwrap();
                for (k, id) in ids.iter().enumerate() {
                    let solved = body.standing_height(&s.body(*id).unwrap().betas).unwrap();
                    let truth = f.truth.person(*id).unwrap();
                    let real = body.standing_height(&truth.params.betas).unwrap();
                    ratios[k] += solved / real / frames.len() as f64;
                }
                let centres = |cams: &[Se3]| -> Vec<_> {
                    cams.iter().map(|c| c.inverse().translation).collect()
                };
                let fit = crate::geometry::umeyama_sim3(
                    &centres(&f.truth.camera_from_world),
                    &centres(&s.camera_from_world()),
                    None,
                )
                .unwrap();
                scale_errors += (fit.scale - 1.0).abs() / frames.len() as f64;
            }
            eprintln!(
                "{shape_prior:?}: heights (short, tall) {ratios:?}, scale error {scale_errors:.4}"
            );
            (ratios, scale_errors)
        };
        let (ratios, scale_error) = measure(ShapePrior::BodyInit);
        for r in ratios {
            assert!((r - 1.0).abs() < 0.02, "height ratios {ratios:?}");
        }
        assert!(scale_error < 0.02, "scale error {scale_error}");
        let (zero, zero_error) = measure(ShapePrior::Zero);
        assert!(
            zero[0] > 1.08 && zero[1] < 0.93,
            "zero-centred heights {zero:?}"
        );
        assert!(
            zero_error > 1.5 * scale_error,
            "{zero_error} vs {scale_error}"
        );
    }

    /// The body-pose prior keeps the world from shrinking with freely fitted poses: on rig4
    /// timestamps with a 5th- and a 95th-percentile person whose body initialisations carry
    /// their exact shapes (so that any scale error is the joint stages', not the shape
    /// prior's centre), the shape prior alone ends the world small on average and the posed
    /// bodies more compact than the true ones; with the pose prior both are near 1.
    #[test]
    fn the_pose_prior_keeps_the_world_from_shrinking_with_the_poses() {
        let body = BodyModel::open_body().unwrap();
        let frames: Vec<_> = (0..6)
            .map(|seed| short_and_tall_with(&body, seed, |c| c.body_init_noise.betas_sigma = 0.0))
            .collect();
        let coco: Vec<usize> = (0..COCO17_COUNT).collect();
        let spread = |x: &[nalgebra::Vector3<f64>]| {
            let m = x.iter().sum::<nalgebra::Vector3<f64>>() / x.len() as f64;
            (x.iter().map(|p| (p - m).norm_squared()).sum::<f64>() / x.len() as f64).sqrt()
        };
        let measure = |shape_prior: ShapePrior| {
            let (mut scale, mut posed, mut people) = (0.0, 0.0, 0);
            for (f, ids) in &frames {
                let s = solve_cold(
                    &body,
                    &f.frame,
                    &ColdOptions {
                        shape_prior,
                        ..ColdOptions::default()
                    },
                )
                .unwrap();
                let centres = |cams: &[Se3]| -> Vec<_> {
                    cams.iter().map(|c| c.inverse().translation).collect()
                };
                scale += crate::geometry::umeyama_sim3(
                    &centres(&f.truth.camera_from_world),
                    &centres(&s.camera_from_world()),
                    None,
                )
                .unwrap()
                .scale
                    / frames.len() as f64;
                for id in ids {
                    let fitted = body.keypoints(&s.body(*id).unwrap(), &coco).unwrap();
                    let truth = f.truth.person(*id).unwrap().coco17();
                    posed += spread(&fitted.positions) / spread(&truth);
                    people += 1;
                }
            }
            let posed = posed / people as f64;
            eprintln!("{shape_prior:?}: mean scale {scale:.4}, posed size {posed:.4}");
            (scale, posed)
        };
        let (scale, posed) = measure(ShapePrior::BodyInit);
        let (shape_only, shape_only_posed) = measure(ShapePrior::BodyInitShape);
        assert!((scale - 1.0).abs() < 0.01, "mean scale {scale}");
        assert!(posed > 0.99, "posed size {posed}");
        assert!(
            shape_only < scale - 0.005,
            "shape prior alone: {shape_only} vs {scale}"
        );
        assert!(shape_only_posed < posed, "{shape_only_posed} vs {posed}");
    }

    /// The fast mode forgets α's start when it lies in stage 1's basin: stage 1 is a
    /// Levenberg–Marquardt solve of (translations, betas, α) with the cameras held, run to a
    /// relative decrease of 1e-10, and from α = 100 (every person in front of their best
    /// camera) it reaches the same minimum as from our closed-form α; stages 2–3 then start
    /// from the same state. The reference mode's Adam, a fixed schedule whose length grows
    /// with α (15 α iterations), does not. (α = 1 puts people behind cameras, whose residuals
    /// drop out of the fit: another basin, see `alpha_initialisation_ablation`.)
    #[test]
    fn the_fast_mode_forgets_a_far_alpha_start_and_the_reference_does_not() {
        let body = BodyModel::open_body().unwrap();
        let f = rig4_timestamp(&body, 64, 36, 0);
        let solve = |mode: SolverMode, alpha_init: AlphaInit| {
            solve_cold(
                &body,
                &f.frame,
                &ColdOptions {
                    mode,
                    alpha_init,
                    ..ColdOptions::default()
                },
            )
            .unwrap()
        };
        let (ours, far) = (
            solve(SolverMode::Fast, AlphaInit::Ours),
            solve(SolverMode::Fast, AlphaInit::Fixed(100.0)),
        );
        assert_eq!(far.init_alpha, 100.0);
        assert!(
            (ours.init_alpha - 100.0).abs() > 50.0,
            "{}",
            ours.init_alpha
        );
        assert!(
            (far.alpha / ours.alpha - 1.0).abs() < 1e-6,
            "α {} vs {}",
            far.alpha,
            ours.alpha
        );
        for (a, b) in far.camera_from_world().iter().zip(ours.camera_from_world()) {
            let d = (a.inverse().translation - b.inverse().translation).norm();
            assert!(d < 1e-6 * ours.alpha, "camera centres {d} m apart");
        }
        for (a, b) in far.bodies.iter().zip(&ours.bodies) {
            assert!((a.transl - b.transl).norm() < 1e-6 * ours.alpha);
        }
        assert!((far.final_objective / ours.final_objective - 1.0).abs() < 1e-6);
        let (ours, far) = (
            solve(SolverMode::Reference, AlphaInit::Ours),
            solve(SolverMode::Reference, AlphaInit::Fixed(100.0)),
        );
        assert!(
            (far.alpha / ours.alpha - 1.0).abs() > 1e-3,
            "reference α {} vs {}",
            far.alpha,
            ours.alpha
        );
    }

    /// The paper's Table S.1 trend on rig4 timestamps: α initialised by our closed form gives a
    /// far lower W-MPJPE than α fixed at 1, in both modes (α = 100 is in `hsfm bench solve`).
    /// Measured (64×36 pointmaps, seeds 0–1): fast 0.048 m vs 2.27 m, reference 0.078 m vs
    /// 3.62 m; with α = 100, fast 0.047 m (LM recovers α), reference 0.16 m.
    #[test]
    fn alpha_initialisation_ablation() {
        let body = BodyModel::open_body().unwrap();
        let coco: Vec<usize> = (0..COCO17_COUNT).collect();
        let mut table: Vec<(String, Vec<f64>)> = Vec::new();
        for seed in 0..2 {
            let frame = rig4_timestamp(&body, 64, 36, seed);
            for mode in SolverMode::ALL {
                for alpha_init in [AlphaInit::Ours, AlphaInit::Fixed(1.0)] {
                    let solution = solve_cold(
                        &body,
                        &frame.frame,
                        &ColdOptions {
                            mode,
                            alpha_init,
                            ..ColdOptions::default()
                        },
                    )
                    .unwrap();
                    let pred: Vec<_> = solution
                        .bodies
                        .iter()
                        .map(|p| body.keypoints(p, &coco).unwrap().positions)
                        .collect();
                    let truth: Vec<_> = solution
                        .person_ids
                        .iter()
                        .map(|id| frame.truth.person(*id).unwrap().coco17())
                        .collect();
                    let e = crate::metrics::w_mpjpe_errors(
                        &solution.camera_from_world(),
                        &frame.truth.camera_from_world,
                        &pred,
                        &truth,
                    )
                    .unwrap();
                    let w = e.iter().sum::<f64>() / e.len() as f64;
                    if let AlphaInit::Fixed(a) = alpha_init {
                        // The fixed value as given: no behind-camera growth.
                        assert_eq!((solution.init_alpha, solution.init.alpha_bumps), (a, 0));
                    }
                    let name = format!("{mode} {alpha_init:?}");
                    eprintln!(
                        "seed {seed} {name}: W-MPJPE {w:.4} m, α {:.3} → {:.3}, objective {:.5}",
                        solution.init_alpha, solution.alpha, solution.final_objective
                    );
                    match table.iter_mut().find(|(n, _)| *n == name) {
                        Some((_, v)) => v.push(w),
                        None => table.push((name, vec![w])),
                    }
                }
            }
        }
        let mean = |name: &str| {
            let v = &table.iter().find(|(n, _)| n == name).unwrap().1;
            v.iter().sum::<f64>() / v.len() as f64
        };
        for mode in SolverMode::ALL {
            let (ours, one) = (
                mean(&format!("{mode} Ours")),
                mean(&format!("{mode} Fixed(1.0)")),
            );
            eprintln!("{mode}: mean W-MPJPE ours {ours:.4} m, α = 1 {one:.4} m");
            assert!(ours < 0.5 * one, "{mode}: ours {ours} vs α = 1 {one}");
            assert!(ours < 0.3, "{mode}: {ours}");
        }
    }
}
