//! The reference mode of the cold solve (DESIGN §5.4): HSfM's release schedule, the faithful
//! baseline every speed-up of the fast mode is measured against in the same run. From the same
//! prefix as the fast mode ([`super::start::cold_start`]: scene alignment, world
//! initialisation, re-centring), Adam (β = (0.9, 0.9), ε = 1e-8 as PyTorch) runs
//! niter = clamp(15·α_init, 500, 2000) iterations, the learning rate linear from the stage's
//! base (0.015 in stage 1, 0.01 after) to 1e-4 over the whole run, in three stages:
//!
//! | stage | iterations | moves | loss |
//! |---|---|---|---|
//! | 1 | 0–40 % | γ (root translation), β, the residual scale ρ | 5 · L_Humans, body + feet |
//! | 2 | 40–80 % | + every scene parameter (depths, cameras, focals, pair poses and scales), φ | 10 · L_Humans + L_Places, body + feet |
//! | 3 | 80–100 % | + θ, hand poses | 5 · L_Humans + L_Places, all 133 keypoints |
//!
//! Choices, and why:
//! - **Scene parameters** are DUSt3R's ([`crate::scene::reference`]'s `Params`: log-depths,
//!   quaternions with `signed_expm1` translations, focal = exp(φ/20), pair log-scales), and
//!   the L_Places gradient is that module's, so that the scene part is the released
//!   optimiser's. Its pair-scale normalisation holds the scales' geometric mean at
//!   `BASE_PAIR_SCALE`, the fast mode's gauge (docs/differences.md), so both modes minimise
//!   the same objective. The release instead bakes ρ into the scene at stage 2 and frees the
//!   scene's scale (`norm_pw_scale = False`), which makes its L_Places α times ours; we keep
//!   the gauge and let ρ carry the scale through stages 2–3 instead. That is a different
//!   objective, not a re-parametrisation: the release's is degenerate (see
//!   [`super::joint::PlacesTerm`]) and stays available as `Ablation::MetricPlaces`. What
//!   the release's re-scaling does to Adam we keep: from stage 2 on, camera translations are
//!   parametrised in metres (`translation_unit` = α at stage 2's start), so Adam's steps of
//!   ≈ lr move a camera by millimetres as in the release, not by lr scene units (at α ≈ 40,
//!   decimetres). Depths, pair poses and pair scales are scale-free already.
//! - **α = α₀ · ρ** with ρ a plain parameter starting at 1.2^bumps and α₀ the closed form:
//!   the release's `residual_scene_scale` (plain, not a log). A multiplicative parameter makes
//!   Adam's steps on α relative (≈ lr · α₀ per iteration), much as a log would.
//! - **Bodies** are plain [`BodyParams`] (axis-angle as the release's SMPL-X path; our `transl`
//!   is SMPL-X's, the release's `root_transl` is the pelvis: the same family, the optimum is
//!   unchanged).
//! - **A new Adam per stage**, as the release builds a new `torch.optim.Adam` at each stage
//!   (moments and bias correction restart); parameters a stage leaves out get zero gradient.
//! - **The scene alignment** before it is the fast mode's (the shared prefix), not DUSt3R's
//!   own Adam alignment that the release runs first: the two modes then differ in the joint
//!   optimisation alone (`hsfm bench scene` compares the alignments).
//! - niter is the release's: 15 · α_init clamped to [500, 2000], and 2000 when the behind-camera
//!   bumps ran out. Not reproduced: the release also bumps α while it is below 15 (not part of
//!   DESIGN §5.3's initialisation), and re-runs DUSt3R's PnP initialisation at stage 2 (a
//!   re-parametrisation of the same scene).
//!
//! Gradients are analytic: L_Places' from the scene module, L_Humans' as 2 Jᵀr from the
//! fast solver's residuals and Jacobians ([`super::bodies`]), chained into DUSt3R's camera
//! parameters here; all of it is checked against central differences in the tests.

use nalgebra::{DVector, Vector2, Vector3};
use rayon::prelude::*;

use super::bodies::BodyParamSet;
use super::bodies::{
    apply, human_objective, person_system, prior_scale, BodyFitOptions, BodyFitReport,
};
use super::humans::{HumanKernel, MetricCamera, PersonViews, ShapePrior};
use super::init::{ALPHA_BUMP, MAX_ALPHA_BUMPS};
use super::joint::{JointReport, PlacesTerm};
use super::solution::{ColdSolution, SolveHistory, SolvedState};
use super::start::{stage, Ablation, ColdStart, STAGE2};
use super::{SolverError, SolverMode};
use crate::body::{BodyModel, BodyParams, NUM_JOINTS};
use crate::geometry::hat;
use crate::scene::reference::{
    linear_schedule, objective_and_gradient as places_gradient, quaternion_gradient, Adam, Params,
    FOCAL_BREAK,
};
use crate::scene::{SceneProblem, BASE_PAIR_SCALE};

/// niter = clamp(NITER_FACTOR · α_init, MIN_NITER, MAX_NITER) (the release's `niter_factor`).
pub const NITER_FACTOR: f64 = 15.0;
/// Fewest Adam iterations a reference solve runs.
pub const MIN_NITER: usize = 500;
/// Most Adam iterations, and the count outright once α was grown [`MAX_ALPHA_BUMPS`] times.
pub const MAX_NITER: usize = 2000;
/// Shares of the run at which stages 2 and 3 start.
pub const STAGE2_START: f64 = 0.4;
/// Share of the run (0–1) at which stage 3 starts; stage 2 starts at [`STAGE2_START`].
pub const STAGE3_START: f64 = 0.8;
/// Learning-rate bases of stage 1 and of stages 2–3, and the schedule's end.
pub const LR_STAGE1: f64 = 0.015;
/// Adam learning-rate base of stages 2 and 3.
pub const LR_LATER: f64 = 0.01;
/// Learning rate the linear schedule reaches at the run's last iteration.
pub const LR_MIN: f64 = 1e-4;

/// The release's iteration count for an initial α grown `bumps` times.
pub fn release_iterations(alpha_init: f64, bumps: usize) -> usize {
    if bumps >= MAX_ALPHA_BUMPS {
        return MAX_NITER;
    }
    // NaN and negatives saturate to 0, then clamp to the minimum.
    ((NITER_FACTOR * alpha_init) as usize).clamp(MIN_NITER, MAX_NITER)
}

/// The first iteration of stages 1, 2, 3 and the end, for `niter` iterations.
pub fn stage_bounds(niter: usize) -> [usize; 4] {
    [
        0,
        (niter as f64 * STAGE2_START) as usize,
        (niter as f64 * STAGE3_START) as usize,
        niter,
    ]
}

/// One stage of the schedule: what moves and what the loss is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Stage {
    /// The body parameters that move, the factor on L_Humans and its keypoints; `fit_alpha`:
    /// ρ moves.
    pub bodies: BodyFitOptions,
    /// Cameras, focals, depths and pairs move, and the human terms reach the cameras.
    pub scene: bool,
    /// How L_Places is in the loss.
    pub places: PlacesTerm,
    pub lr_base: f64,
}

/// The three stages, with an ablation: M1 (detached) never moves the scene and has no
/// L_Places; M2 (no L_Places) moves the cameras by the people alone. `shape_prior` centres
/// the shape prior and `kernel` is L_Humans' kernel, in every stage.
pub(crate) fn stages(
    ablation: Ablation,
    shape_prior: ShapePrior,
    kernel: HumanKernel,
) -> [Stage; 3] {
    let scene = ablation != Ablation::Detached;
    let places = ablation.places();
    [
        Stage {
            bodies: stage(BodyParamSet::STAGE1, 5.0, false, shape_prior, kernel),
            scene: false,
            places: PlacesTerm::Off,
            lr_base: LR_STAGE1,
        },
        Stage {
            bodies: stage(STAGE2, 10.0, false, shape_prior, kernel),
            scene,
            places,
            lr_base: LR_LATER,
        },
        Stage {
            bodies: stage(BodyParamSet::ALL, 5.0, true, shape_prior, kernel),
            scene,
            places,
            lr_base: LR_LATER,
        },
    ]
}

/// Every parameter of the joint problem in the reference's parametrisation.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct JointParams {
    pub scene: Params,
    /// α = α₀ · ρ.
    pub rho: f64,
    pub bodies: Vec<BodyParams>,
}

/// What a flat entry of [`JointParams`] is, for a stage's mask.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Slot {
    Scene,
    Rho,
    Transl,
    Beta,
    Joint(usize),
}

/// Visits ρ and the bodies (the part of the flat layout after the scene).
fn visit_people_mut(rho: &mut f64, bodies: &mut [BodyParams], f: &mut impl FnMut(Slot, &mut f64)) {
    f(Slot::Rho, rho);
    for b in bodies {
        b.transl.iter_mut().for_each(|x| f(Slot::Transl, x));
        b.betas.iter_mut().for_each(|x| f(Slot::Beta, x));
        for (j, p) in b.pose.iter_mut().enumerate() {
            p.iter_mut().for_each(|x| f(Slot::Joint(j), x));
        }
    }
}

/// A body of zeros shaped like `p` (a gradient's container).
fn zero_body(p: &BodyParams) -> BodyParams {
    BodyParams {
        betas: vec![0.0; p.betas.len()],
        expression: vec![0.0; p.expression.len()],
        ..BodyParams::rest(0)
    }
}

impl JointParams {
    /// Visits every entry in the flat layout's order: the scene's, ρ, then each body's
    /// translation, betas and joints.
    fn visit_mut(&mut self, mut f: impl FnMut(Slot, &mut f64)) {
        self.scene.visit_mut(|_, x| f(Slot::Scene, x));
        visit_people_mut(&mut self.rho, &mut self.bodies, &mut f);
    }

    pub(crate) fn to_flat(&self) -> Vec<f64> {
        let mut flat = self.scene.to_flat();
        let (mut rho, mut bodies) = (self.rho, self.bodies.clone());
        visit_people_mut(&mut rho, &mut bodies, &mut |_, x| flat.push(*x));
        flat
    }

    pub(crate) fn set_flat(&mut self, flat: &[f64]) {
        let mut k = 0;
        self.visit_mut(|_, x| {
            *x = flat[k];
            k += 1;
        });
    }

    /// Which flat entries a stage moves.
    fn mask(&self, stage: &Stage) -> Vec<bool> {
        let set = stage.bodies.params;
        let mut joints = [false; NUM_JOINTS];
        for j in set.joints() {
            joints[j] = true;
        }
        let mut mask = Vec::new();
        self.clone().visit_mut(|slot, _| {
            mask.push(match slot {
                Slot::Scene => stage.scene,
                Slot::Rho => stage.bodies.fit_alpha,
                Slot::Transl => set.transl,
                Slot::Beta => set.betas,
                Slot::Joint(j) => joints[j],
            })
        });
        mask
    }
}

/// The human terms' cameras of a parameter vector.
fn cameras(problem: &SceneProblem, scene: &Params) -> Vec<MetricCamera> {
    let (cx, cy) = problem.principal_point();
    scene
        .world_from_camera()
        .iter()
        .zip(scene.focals())
        .map(|(c, focal)| MetricCamera {
            rotation: c.rotation,
            centre: c.translation,
            focal,
            principal_point: Vector2::new(cx, cy),
        })
        .collect()
}

/// The stage's objective weight · L_Humans (+ L_Places) at `params`, α = α₀ · ρ.
pub(crate) fn stage_objective(
    model: &BodyModel,
    people: &[PersonViews],
    problem: &SceneProblem,
    params: &JointParams,
    alpha0: f64,
    stage: &Stage,
) -> Result<f64, SolverError> {
    let humans = human_objective(
        model,
        people,
        &params.bodies,
        &cameras(problem, &params.scene),
        alpha0 * params.rho,
        &stage.bodies,
    )?;
    let places = if stage.places.is_on() {
        stage.places.factor(alpha0 * params.rho) * problem.objective(&params.scene.to_state())
    } else {
        0.0
    };
    Ok(humans + places)
}

/// The stage's objective and its gradient with respect to every entry of `params` (entries
/// the stage does not move may carry any value; the caller masks them).
pub(crate) fn objective_and_gradient(
    model: &BodyModel,
    people: &[PersonViews],
    problem: &SceneProblem,
    params: &JointParams,
    alpha0: f64,
    stage: &Stage,
) -> Result<(f64, JointParams), SolverError> {
    let cams = cameras(problem, &params.scene);
    let alpha = alpha0 * params.rho;
    let options = &stage.bodies;
    let prior_scale = prior_scale(&params.bodies, options.weight);
    let humans = human_objective(model, people, &params.bodies, &cams, alpha, options)?;
    let systems = people
        .par_iter()
        .zip(params.bodies.par_iter())
        .map(|(person, p)| {
            person_system(
                model,
                person,
                p,
                &cams,
                alpha,
                options,
                prior_scale,
                stage.scene,
            )
        })
        .collect::<Result<Vec<_>, _>>()?;
    // factor · L_Places: the scene gradient times the factor, and in metres (factor α = α₀ρ)
    // ∂/∂ρ = α₀ · L_Places.
    let (places, scene_grad) = if stage.places.is_on() {
        places_gradient(problem, &params.scene)
    } else {
        (0.0, params.scene.zeros_like())
    };
    let factor = stage.places.factor(alpha);
    let mut grad = JointParams {
        scene: scene_grad.scaled(factor),
        rho: if stage.places == PlacesTerm::Metric {
            alpha0 * places
        } else {
            0.0
        },
        bodies: params.bodies.iter().map(zero_body).collect(),
    };
    for (k, sys) in systems.iter().enumerate() {
        // person_system's g is Jᵀr of the objective written as Σ r²: half its gradient.
        grad.bodies[k] = apply(&grad.bodies[k], &options.params, &(2.0 * &sys.g));
        grad.rho += 2.0 * alpha0 * sys.g_alpha;
        if !stage.scene {
            continue;
        }
        for (c, coupling) in sys.cameras.iter().enumerate() {
            let Some(cp) = coupling else { continue };
            let g: &DVector<f64> = &cp.g_c;
            // g_c: (δ, C, log κ, log g) with R ← R exp(δ), so dR = R [δ]×. The gradient in R,
            // G = ½ R [∇_δ]× = R [g_δ]×, contracts with dR to ∇_δ · δ; quaternion_gradient
            // keeps exactly that tangent part.
            let rotation = cams[c].rotation.matrix();
            let g_rot = rotation * hat(&Vector3::new(g[0], g[1], g[2]));
            let dq = quaternion_gradient(&params.scene.view_q[c], &g_rot);
            let tau = params.scene.view_tau[c];
            for (q, d) in grad.scene.view_q[c].iter_mut().zip(dq) {
                *q += d;
            }
            // C = signed_expm1(τ) / unit: dC/dτ = exp(|τ|) / unit.
            for i in 0..3 {
                grad.scene.view_tau[c][i] +=
                    2.0 * g[3 + i] * tau[i].abs().exp() / params.scene.translation_unit;
            }
            // log g = −log f = −φ / FOCAL_BREAK.
            grad.scene.view_phi[c] -= 2.0 * g[7] / FOCAL_BREAK;
        }
    }
    Ok((humans + factor * places, grad))
}

/// The reference mode from the shared prefix; `iterations` replaces the release's count (quick
/// runs, convergence checks). Adam differentiates L_Humans with `kernel`'s ρ and the body prior
/// `shape_prior` says (with `BodyInit`, the shape and the body-pose prior: the fast mode's
/// objective, through the same [`human_objective`] and [`person_system`]).
pub(crate) fn solve_reference(
    model: &BodyModel,
    start: ColdStart,
    ablation: Ablation,
    iterations: Option<usize>,
    shape_prior: ShapePrior,
    kernel: HumanKernel,
) -> Result<ColdSolution, SolverError> {
    let ColdStart {
        problem,
        crops,
        mut scene,
        init,
        people,
        bodies,
    } = start;
    let init_bodies = bodies.clone();
    let init_alpha = init.alpha;
    // The shared prefix aligned the scene on the coarse grid: each full-resolution depth
    // given the cameras and pairs is a 1-D problem, solved exactly here.
    scene.depth = (0..problem.num_cameras())
        .map(|v| crate::scene::fast::depth_pass(&problem, &scene, v))
        .collect();
    // DUSt3R's parametrisation holds the pair scales' geometric mean at BASE_PAIR_SCALE: put
    // the scene exactly there first, α compensating, so the metric world is unchanged.
    let mean_scale = SceneProblem::pair_scale_geometric_mean(&scene);
    SceneProblem::normalise_gauge(&mut scene);
    let rho0 = ALPHA_BUMP.powi(init.alpha_bumps as i32);
    let alpha0 = init.alpha * mean_scale / BASE_PAIR_SCALE / rho0;
    let release = release_iterations(init.alpha, init.alpha_bumps);
    let niter = iterations.unwrap_or(release);
    let bounds = stage_bounds(niter);
    let mut params = JointParams {
        scene: Params::from_state(&scene),
        rho: rho0,
        bodies,
    };
    let mut flat = params.to_flat();
    let mut last_good = flat.clone();
    let mut histories: Vec<Vec<f64>> = Vec::with_capacity(3);
    let mut run = 0;
    let mut diverged = false;
    for (k, stage) in stages(ablation, shape_prior, kernel).iter().enumerate() {
        if k == 1 && !diverged {
            // The release re-initialises the scene at metric scale here (scene × α); in our
            // gauge that is camera translations parametrised in metres, α held in the unit.
            let unit = alpha0 * params.rho;
            params.scene = Params::from_state_in(&params.scene.to_state(), unit);
            flat = params.to_flat();
            last_good.clone_from(&flat);
        }
        let mask = params.mask(stage);
        let mut adam = Adam::new(flat.len());
        let mut history = Vec::with_capacity(bounds[k + 1] - bounds[k] + 1);
        for it in bounds[k]..bounds[k + 1] {
            if diverged {
                break;
            }
            let (value, grad) =
                objective_and_gradient(model, &people, &problem, &params, alpha0, stage)?;
            let mut g = grad.to_flat();
            if !value.is_finite() || g.iter().any(|x| !x.is_finite()) {
                // Keep the last finite state rather than poison the run; `iterations` tells.
                flat.clone_from(&last_good);
                params.set_flat(&flat);
                diverged = true;
                break;
            }
            last_good.clone_from(&flat);
            for (gk, &moves) in g.iter_mut().zip(&mask) {
                if !moves {
                    *gk = 0.0;
                }
            }
            history.push(value);
            let lr = linear_schedule(it as f64 / niter as f64, stage.lr_base, LR_MIN);
            adam.step(&mut flat, &g, lr);
            params.set_flat(&flat);
            run += 1;
        }
        history.push(stage_objective(
            model, &people, &problem, &params, alpha0, stage,
        )?);
        histories.push(history);
    }
    let report = |k: usize| JointReport {
        sweeps: histories[k].len() - 1,
        objective_history: histories[k].clone(),
    };
    let stage1 = BodyFitReport {
        iterations: histories[0].len() - 1,
        initial_cost: histories[0][0],
        final_cost: *histories[0].last().unwrap_or(&f64::NAN),
    };
    let (stage2, stage3) = (report(1), report(2));
    let scene = params.scene.to_state();
    let alpha = alpha0 * params.rho;
    let bodies = params.bodies;
    ColdSolution::measured(
        model,
        SolvedState {
            problem,
            crops,
            scene,
            alpha,
            people,
            bodies,
            places: None,
        },
        SolveHistory {
            mode: SolverMode::Reference,
            iterations: run,
            init,
            init_alpha,
            init_bodies,
            stage1,
            stage2,
            stage3,
            relabelled_views: Vec::new(),
        },
        shape_prior,
        kernel,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{PointmapSize, SimConfig, Simulation};
    use crate::solver::init::{AlphaInit, InitRecipe};
    use crate::solver::prepared::PreparedFrame;
    use crate::solver::solution::final_objective;
    use crate::solver::start::cold_start;

    /// A rig4 timestamp at a small pointmap size (debug-mode tests).
    fn small_frame(noise: f64, seed: u64) -> (BodyModel, crate::sim::SimFrame) {
        let body = BodyModel::open_body().unwrap();
        let mut config = SimConfig::preset("rig4").unwrap();
        config.noise = noise;
        config.seconds = 0.0;
        config.images = false;
        config.pointmap_size = PointmapSize::Fixed {
            width: 64,
            height: 36,
        };
        let frame = Simulation::new(config, &body, seed)
            .unwrap()
            .frame(0)
            .unwrap();
        (body, frame)
    }

    #[test]
    fn iteration_count_and_stages_follow_the_release() {
        assert_eq!(release_iterations(10.0, 0), 500);
        assert_eq!(release_iterations(60.0, 2), 900);
        assert_eq!(release_iterations(400.0, 0), 2000);
        assert_eq!(release_iterations(3.0, MAX_ALPHA_BUMPS), 2000);
        assert_eq!(release_iterations(f64::NAN, 0), 500);
        assert_eq!(stage_bounds(500), [0, 200, 400, 500]);
        assert_eq!(stage_bounds(0), [0, 0, 0, 0]);
    }

    /// L_Humans + L_Places and its analytic gradient wrt every block the stages move (DUSt3R's
    /// depths, quaternions, translations, focals, pair poses and scales; ρ; every body's
    /// translation, betas and joints) against central differences of the objective, in the
    /// three stages' configurations and with the humans alone reaching the cameras (M2).
    #[test]
    fn joint_gradient_matches_central_differences() {
        let (model, frame) = small_frame(1.0, 4);
        let start = cold_start(
            &model,
            &frame.frame.pointmaps,
            &PreparedFrame::of_frame(&frame.frame),
            AlphaInit::Ours,
            InitRecipe::Ours,
        )
        .unwrap();
        let mut scene = start.scene.clone();
        SceneProblem::normalise_gauge(&mut scene);
        // Translations in metres, as stages 2–3 parametrise them.
        let mut params = JointParams {
            scene: Params::from_state_in(&scene, start.init.alpha),
            rho: 1.1,
            bodies: start.bodies.clone(),
        };
        // Off the optimum, with bent joints so that every pose block matters.
        let mut k = 0usize;
        visit_people_mut(&mut params.rho, &mut params.bodies, &mut |slot, x| {
            k += 1;
            if slot != Slot::Rho {
                *x += 0.02 * ((k * 7919 % 13) as f64 / 13.0 - 0.5);
            }
        });
        let alpha0 = start.init.alpha;
        let flat0 = params.to_flat();
        let scene_len = params.scene.flat_len();
        let mut configs: Vec<(&str, Stage)> =
            stages(Ablation::Full, ShapePrior::BodyInit, HumanKernel::Squared)
                .into_iter()
                .zip(["stage 1", "stage 2", "stage 3"])
                .map(|(s, n)| (n, s))
                .collect();
        configs.push((
            "stage 3, M2",
            stages(
                Ablation::NoPlaces,
                ShapePrior::BodyInit,
                HumanKernel::Squared,
            )[2],
        ));
        // L_Places in metres: α = α₀ρ multiplies it, so ρ's gradient gains α₀ · L_Places.
        configs.push((
            "stage 3, metric",
            stages(
                Ablation::MetricPlaces,
                ShapePrior::BodyInit,
                HumanKernel::Squared,
            )[2],
        ));
        // The robust kernels: Adam's gradient is the robust objective's. (Much smaller scales
        // shrink L_Humans' gradient below what differences of this objective, L_Places
        // included, resolve.)
        configs.push((
            "stage 3, Geman-McClure",
            stages(
                Ablation::Full,
                ShapePrior::BodyInit,
                HumanKernel::GemanMcClure { scale: 0.1 },
            )[2],
        ));
        configs.push((
            "stage 2, Huber",
            stages(
                Ablation::Full,
                ShapePrior::BodyInit,
                HumanKernel::Huber { scale: 0.05 },
            )[1],
        ));
        for (name, stage) in configs {
            let (value, grad) = objective_and_gradient(
                &model,
                &start.people,
                &start.problem,
                &params,
                alpha0,
                &stage,
            )
            .unwrap();
            let direct = stage_objective(
                &model,
                &start.people,
                &start.problem,
                &params,
                alpha0,
                &stage,
            )
            .unwrap();
            assert!(
                (value - direct).abs() <= 1e-12 * direct.abs(),
                "{name}: {value} vs {direct}"
            );
            let analytic = grad.to_flat();
            let mask = params.mask(&stage);
            // Scene entries: every camera entry, a spread of depths and pair entries.
            let depth_len: usize = params.scene.log_depth.iter().map(Vec::len).sum();
            let views = params.scene.view_q.len();
            let mut indices: Vec<usize> = (depth_len..depth_len + 8 * views).collect();
            // The kernel reaches the scene through the cameras alone; with it L_Humans'
            // gradient is smaller, the floor below with it, and the depths' and pairs'
            // differences of L_Places (kinked where a residual is near zero) are no longer
            // under it: those entries are the squared configurations' to check.
            let robust = !stage.bodies.kernel.is_squared();
            if !robust {
                indices.extend((0..depth_len).step_by(97));
                indices.extend((depth_len + 8 * views..scene_len).step_by(5));
            }
            indices.extend(scene_len..flat0.len());
            let floor = 1e-5
                * indices
                    .iter()
                    .filter(|&&i| mask[i])
                    .map(|&i| analytic[i].abs())
                    .fold(0.0, f64::max);
            let mut checked = [0usize; 2];
            for &i in indices.iter().filter(|&&i| mask[i]) {
                // Small steps: a pixel whose residual is near zero makes ‖r‖ kink within a
                // larger one (measured: h = 1e-5 is off by 2 %, 1e-7 by 1e-5).
                // A body entry reaches L_Humans alone, which is smooth; a robust kernel's
                // gradient there is small enough that rounding at 1e-7 (~1e-8 of an objective
                // of ~5) is over the tolerance: 1e-5 (measured: within 4e-7 of the analytic).
                let h =
                    if robust && i >= scene_len { 1e-5 } else { 1e-7 } * flat0[i].abs().max(1.0);
                let eval = |d: f64| {
                    let mut f = flat0.clone();
                    f[i] += d;
                    let mut p = params.clone();
                    p.set_flat(&f);
                    stage_objective(&model, &start.people, &start.problem, &p, alpha0, &stage)
                        .unwrap()
                };
                let fd = (eval(h) - eval(-h)) / (2.0 * h);
                let scale = analytic[i].abs().max(fd.abs()).max(floor);
                assert!(
                    (fd - analytic[i]).abs() / scale < 1e-4,
                    "{name}, entry {i} (scene has {scene_len}): analytic {} vs fd {fd}",
                    analytic[i]
                );
                checked[usize::from(i >= scene_len)] += 1;
            }
            // Stage 1: ρ, translations and betas; later stages: the scene and the poses too.
            assert!(checked[1] > 10, "{name}: {checked:?}");
            let scene_entries = if robust { 8 * views - views } else { 50 };
            assert!(
                !stage.scene || checked[0] >= scene_entries,
                "{name}: {checked:?}"
            );
            eprintln!("{name}: checked {checked:?} (scene, people)");
        }
    }

    /// The objective both modes end on, at the world initialisation.
    fn initial_objective(model: &BodyModel, frame: &crate::observation::Frame) -> f64 {
        let start = cold_start(
            model,
            &frame.pointmaps,
            &PreparedFrame::of_frame(frame),
            AlphaInit::Ours,
            InitRecipe::Ours,
        )
        .unwrap();
        final_objective(
            model,
            &start.people,
            &start.bodies,
            &start.problem,
            &start.scene,
            start.init.alpha,
            None,
            ShapePrior::default(),
            HumanKernel::Squared,
        )
        .unwrap()
        .0
    }

    /// The full schedule on a noise-free small rig: every stage lowers its own objective, the
    /// run ends far below the initialisation, and near the fast mode's objective.
    #[test]
    fn reference_converges_near_the_fast_mode() {
        let (model, frame) = small_frame(0.0, 1);
        let before = initial_objective(&model, &frame.frame);
        let t = std::time::Instant::now();
        // The release's objective (zero-centred shape prior): on this noise-free frame the
        // body-init centre is the truth, stage 1 ends at the optimum (objective 5.5e-5) and
        // the schedule's fixed learning rate can only lift stage 2 off it (to 1.9e-3), which
        // says nothing about convergence.
        let options = crate::solver::cold::ColdOptions {
            shape_prior: ShapePrior::Zero,
            ..Default::default()
        };
        let fast = crate::solver::cold::solve_cold(&model, &frame.frame, &options).unwrap();
        let fast_s = t.elapsed().as_secs_f64();
        let t = std::time::Instant::now();
        let reference = crate::solver::cold::solve_cold(
            &model,
            &frame.frame,
            &crate::solver::cold::ColdOptions {
                mode: SolverMode::Reference,
                ..options
            },
        )
        .unwrap();
        let reference_s = t.elapsed().as_secs_f64();
        eprintln!(
            "initial {before:.5}, fast {:.5} ({fast_s:.1} s), reference {:.5} ({} iterations, \
             {reference_s:.1} s): fast / reference = {:.4}; α init {:.4}, fast {:.4}, reference {:.4}",
            fast.final_objective,
            reference.final_objective,
            reference.iterations,
            fast.final_objective / reference.final_objective,
            reference.init_alpha,
            fast.alpha,
            reference.alpha,
        );
        eprintln!(
            "L_Places fast {:.6}, reference {:.6}",
            fast.problem.objective(&fast.scene),
            reference.problem.objective(&reference.scene)
        );
        assert_eq!(reference.mode, SolverMode::Reference);
        assert_eq!(
            reference.iterations,
            release_iterations(reference.init.alpha, reference.init.alpha_bumps)
        );
        let s1 = &reference.stage1;
        assert!(s1.final_cost < s1.initial_cost, "{s1:?}");
        for h in [
            &reference.stage2.objective_history,
            &reference.stage3.objective_history,
        ] {
            let (first, last) = (h[0], h[h.len() - 1]);
            assert!(last < first, "{first} → {last}");
        }
        assert!(reference.final_objective < 0.5 * before);
        assert!(fast.final_objective <= 1.05 * reference.final_objective);
    }
}
