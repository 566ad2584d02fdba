//! The joint stages of the fast solver (stages 2 and 3 of DESIGN §5.4): weight · L_Humans +
//! L_Places over cameras, focals, the scene and the bodies at once. Each sweep majorises
//! L_Places by IRLS (as the scene's fast solver does), then solves one Levenberg–Marquardt
//! problem over every camera (pose, focal, depth scale), every pair similarity, α and every
//! body, eliminating pairs and people by Schur complements onto the cameras, α and the gauge
//! multiplier; then the per-pixel depths in closed form.

use nalgebra::{DMatrix, DVector, Vector2, Vector3};
use rayon::prelude::*;

use super::bodies::{apply, human_objective, person_system, prior_scale, BodyFitOptions};
use super::humans::{MetricCamera, PersonViews};
use super::SolverError;
use crate::body::{BodyModel, BodyParams};
use crate::scene::fast::{depth_pass_and_cost, moments_pass, DEPTH_ITERATIONS, DEPTH_TOLERANCE};
use crate::scene::poses::{
    apply_view, eliminate_pairs, linearise_pairs, params_of, step_pairs, total_cost, write_back,
    PairBlock, PairParams, PairTerms, ViewParams, FOCAL_COORDINATE,
};
use crate::scene::{SceneProblem, SceneState, BASE_PAIR_SCALE};

/// Options of a joint stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointOptions {
    /// The human terms: which body parameters and whether α move, the factor on L_Humans,
    /// the keypoints, the shape prior and the kernel.
    pub bodies: BodyFitOptions,
    /// Most sweeps (an IRLS majorisation of L_Places, one LM solve, a depth pass each).
    pub max_sweeps: usize,
    /// Levenberg–Marquardt iterations per sweep.
    pub lm_iterations: usize,
    /// Stop when a sweep lowers the objective by less than this fraction.
    pub relative_tolerance: f64,
    /// How L_Places enters (`Off`: the ablation M2, cameras moved by the people alone).
    pub places: PlacesTerm,
    /// Whether the focal lengths move.
    pub focals: JointFocals,
}

/// Whether the joint stages move the cameras' focal lengths.
///
/// The joint objective is nearly flat along each camera's zoom-against-distance direction: a
/// person 4 m away looks the same to a camera 14 % farther with a 17 % longer focal, and the
/// pointmaps' depth spread hardly tells them apart under DUSt3R-level pair errors (rig4 seed
/// 0: moving the focals that far changes 5 · L_Humans + L_Places by 1 %). Minimised to
/// convergence, the focals then follow the keypoints' noise and carry the camera centres
/// along (W-MPJPE 0.156 m against 0.073 m held; `examples/calibrate`). Held, they stay at the
/// scene alignment's (DUSt3R's focal estimate, 1–4 % off), as the release's early-stopped Adam
/// keeps them in practice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JointFocals {
    /// The focals stay at the scene alignment's (the default).
    #[default]
    Held,
    /// The focals move with the cameras (DESIGN §5.4's stage 2 variables): an ablation.
    Free,
}

/// Holds every camera's focal in the reduced camera system: its row and column become the
/// identity with a zero right-hand side. Applied after the pairs and people are eliminated,
/// this is the system with the focal coordinates deleted (elimination commutes with deleting
/// camera coordinates), so the back-substituted steps are the held problem's.
fn hold_focals(reduced: &mut DMatrix<f64>, rhs: &mut DVector<f64>, num_views: usize) {
    for v in 0..num_views {
        let k = 8 * v + FOCAL_COORDINATE;
        reduced.row_mut(k).fill(0.0);
        reduced.column_mut(k).fill(0.0);
        reduced[(k, k)] = 1.0;
        rhs[k] = 0.0;
    }
}

/// How L_Places enters a joint stage.
///
/// The scene is kept at its own scale (metric = α × scene). The release instead re-scales the
/// scene to metres before its joint stages, so its L_Places is α times ours. Minimised to
/// convergence, that objective is degenerate: shrinking the world (α) lowers α · L_Places
/// linearly, and the bodies' shapes can follow. The release escapes by stopping Adam early.
/// [`PlacesTerm::Scene`] is scale-free, so the people alone fix the scale; it is our default,
/// and [`PlacesTerm::Metric`] is kept as an ablation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PlacesTerm {
    /// No L_Places (M2).
    Off,
    /// L_Places in scene units (the default).
    #[default]
    Scene,
    /// L_Places in metres, α · L_Places(scene units): the release's.
    Metric,
}

impl PlacesTerm {
    /// Whether L_Places is in the loss (anything but `Off`).
    pub fn is_on(self) -> bool {
        self != PlacesTerm::Off
    }

    /// The factor on the scene-unit L_Places at α.
    pub fn factor(self, alpha: f64) -> f64 {
        match self {
            PlacesTerm::Off => 0.0,
            PlacesTerm::Scene => 1.0,
            PlacesTerm::Metric => alpha,
        }
    }
}

/// What a joint stage did.
#[derive(Debug, Clone, PartialEq)]
pub struct JointReport {
    /// Sweeps run.
    pub sweeps: usize,
    /// weight · L_Humans + L_Places after each sweep (the first entry before any).
    pub objective_history: Vec<f64>,
}

fn metric_cameras(views: &[ViewParams], principal_point: Vector2<f64>) -> Vec<MetricCamera> {
    views
        .iter()
        .map(|v| MetricCamera {
            rotation: v.rotation,
            centre: v.centre,
            focal: (-v.log_g).exp(),
            principal_point,
        })
        .collect()
}

/// The cameras of a scene state for the human terms.
pub fn cameras_of(problem: &SceneProblem, state: &SceneState) -> Vec<MetricCamera> {
    let (cx, cy) = problem.principal_point();
    state
        .world_from_camera
        .iter()
        .zip(&state.focal)
        .map(|(c, &f)| MetricCamera {
            rotation: c.rotation,
            centre: c.translation,
            focal: f,
            principal_point: Vector2::new(cx, cy),
        })
        .collect()
}

/// The stage objective weight · L_Humans + L_Places, L_Places entering as `places` says.
#[allow(clippy::too_many_arguments, reason = "the state of the joint problem")]
pub fn joint_objective(
    model: &BodyModel,
    people: &[PersonViews],
    params: &[BodyParams],
    problem: &SceneProblem,
    state: &SceneState,
    alpha: f64,
    options: &BodyFitOptions,
    places: PlacesTerm,
) -> Result<f64, SolverError> {
    let scene = if places.is_on() {
        places.factor(alpha) * problem.objective(state)
    } else {
        0.0
    };
    Ok(scene
        + human_objective(
            model,
            people,
            params,
            &cameras_of(problem, state),
            alpha,
            options,
        )?)
}

#[allow(clippy::too_many_arguments, reason = "the state of the joint problem")]
fn surrogate_cost(
    model: &BodyModel,
    people: &[PersonViews],
    params: &[BodyParams],
    views: &[ViewParams],
    pairs: &[PairParams],
    blocks: &[PairBlock],
    places: &PlacesMajoriser,
    alpha: f64,
    pp: Vector2<f64>,
    options: &BodyFitOptions,
) -> Result<f64, SolverError> {
    Ok(
        places.term.factor(alpha) * places.value(views, pairs, blocks)
            + human_objective(
                model,
                people,
                params,
                &metric_cameras(views, pp),
                alpha,
                options,
            )?,
    )
}

/// The IRLS majoriser of L_Places (scene units) built at a sweep's start x₀:
/// L_Places(x) ≤ (1/A)·½ Σ (ω‖r(x)‖² + w‖r(x₀)‖), ω = w / ‖r(x₀)‖, equal at x₀.
#[derive(Debug, Clone, Copy)]
struct PlacesMajoriser {
    term: PlacesTerm,
    /// 1 / (2A): the factor on the variable part Σ ω‖r‖² (`total_cost`).
    scale: f64,
    /// The constant part, L_Places(x₀) / 2.
    constant: f64,
}

impl PlacesMajoriser {
    const NONE: PlacesMajoriser = PlacesMajoriser {
        term: PlacesTerm::Off,
        scale: 0.0,
        constant: 0.0,
    };

    fn value(&self, views: &[ViewParams], pairs: &[PairParams], blocks: &[PairBlock]) -> f64 {
        if blocks.is_empty() {
            return 0.0;
        }
        self.scale * total_cost(views, pairs, blocks) + self.constant
    }
}

/// The Gauss–Newton system of factor(α) · majoriser over the cameras (8 per view), α and the
/// gauge multiplier (the last two rows), and the pair terms to eliminate: g and H are half the
/// gradient and Hessian.
fn places_system(
    views: &[ViewParams],
    pairs: &[PairParams],
    blocks: &[PairBlock],
    places: &PlacesMajoriser,
    alpha: f64,
    fit_alpha: bool,
) -> (DMatrix<f64>, DVector<f64>, Vec<PairTerms>) {
    let dim_v = 8 * views.len();
    let ia = dim_v;
    let mut h_vv = DMatrix::<f64>::zeros(dim_v + 2, dim_v + 2);
    let mut g = DVector::<f64>::zeros(dim_v + 2);
    let weight = places.term.factor(alpha) * places.scale;
    let pair_terms = linearise_pairs(views, pairs, blocks, weight, &mut h_vv, &mut g);
    if places.term == PlacesTerm::Metric && fit_alpha && !blocks.is_empty() {
        // ∂/∂α of α · S is S; ∂²/∂α∂x is ∂S/∂x = (2/α)·g_x over the cameras (the pairs'
        // coupling to α is left out: they are near their optimum given the cameras).
        g[ia] += 0.5 * places.value(views, pairs, blocks);
        for k in 0..dim_v {
            let coupling = g[k] / alpha;
            h_vv[(k, ia)] += coupling;
            h_vv[(ia, k)] += coupling;
        }
    }
    (h_vv, g, pair_terms)
}

/// Fractions of a Gauss–Newton step tried, in order, before the damping grows.
const STEP_LENGTHS: [f64; 3] = [1.0, 0.5, 0.25];

/// One LM solve of the surrogate over cameras, pairs, α and bodies.
#[allow(clippy::too_many_arguments, reason = "the state of the joint problem")]
fn solve_block(
    model: &BodyModel,
    people: &[PersonViews],
    params: &mut [BodyParams],
    views: &mut [ViewParams],
    pairs: &mut [PairParams],
    alpha: &mut f64,
    blocks: &[PairBlock],
    places: &PlacesMajoriser,
    sum_s: f64,
    pp: Vector2<f64>,
    options: &JointOptions,
) -> Result<(), SolverError> {
    let nv = views.len();
    let dim_v = 8 * nv;
    let ia = dim_v; // α
    let im = dim_v + 1; // gauge multiplier
    let bodies = &options.bodies;
    let prior_scale = prior_scale(params, bodies.weight);
    let mut lambda = 1e-4;
    let mut cost = surrogate_cost(
        model, people, params, views, pairs, blocks, places, *alpha, pp, bodies,
    )?;
    for _ in 0..options.lm_iterations {
        let (mut h_vv, mut g, pair_terms) =
            places_system(views, pairs, blocks, places, *alpha, bodies.fit_alpha);
        // Human terms.
        let cams = metric_cameras(views, pp);
        let systems = people
            .par_iter()
            .zip(params.par_iter())
            .map(|(person, p)| {
                person_system(model, person, p, &cams, *alpha, bodies, prior_scale, true)
            })
            .collect::<Result<Vec<_>, _>>()?;
        for sys in &systems {
            if bodies.fit_alpha {
                g[ia] += sys.g_alpha;
                h_vv[(ia, ia)] += sys.h_alpha_alpha;
            }
            for (c, coupling) in sys.cameras.iter().enumerate() {
                let Some(cp) = coupling else { continue };
                for a in 0..8 {
                    g[8 * c + a] += cp.g_c[a];
                    if bodies.fit_alpha {
                        h_vv[(8 * c + a, ia)] += cp.h_ca[a];
                        h_vv[(ia, 8 * c + a)] += cp.h_ca[a];
                    }
                    for b in 0..8 {
                        h_vv[(8 * c + a, 8 * c + b)] += cp.h_cc[(a, b)];
                    }
                }
            }
        }
        let current_sum: f64 = pairs.iter().map(|p| p.s).sum();
        let mut accepted = false;
        for _ in 0..10 {
            let mut reduced = h_vv.clone();
            let mut rhs = -g.clone();
            for a in 0..=ia {
                reduced[(a, a)] += lambda * h_vv[(a, a)].max(1e-12) + 1e-12;
            }
            if !bodies.fit_alpha {
                reduced[(ia, ia)] = 1.0;
                rhs[ia] = 0.0;
            }
            rhs[im] = sum_s - current_sum;
            if blocks.is_empty() {
                // Without L_Places no pair (hence no gauge) and no depth scale enters.
                reduced[(im, im)] = 1.0;
                rhs[im] = 0.0;
                for v in 0..nv {
                    reduced[(8 * v + 6, 8 * v + 6)] += 1.0;
                }
            }
            // Eliminate pairs.
            let pair_inverses =
                eliminate_pairs(&pair_terms, blocks, lambda, &mut reduced, &mut rhs, im)
                    .ok_or_else(|| SolverError::Scale("a pair block is singular".into()))?;
            // Eliminate people (independent given the cameras and α: in parallel, then summed
            // in person order). With W = L⁻¹ P [H_pc | g], the Schur terms are WᵀW.
            let eliminated = systems
                .par_iter()
                .map(|sys| {
                    let chol = sys
                        .factor(lambda)
                        .ok_or_else(|| SolverError::Scale("a person block is singular".into()))?;
                    // Columns: each coupled camera's 8, then α, then g.
                    let coupled: Vec<usize> =
                        (0..nv).filter(|&c| sys.cameras[c].is_some()).collect();
                    let width = 8 * coupled.len() + 1;
                    let mut h_px = DMatrix::<f64>::zeros(sys.h.nrows(), width + 1);
                    let mut index = Vec::with_capacity(width);
                    for (k, &c) in coupled.iter().enumerate() {
                        if let Some(cp) = &sys.cameras[c] {
                            h_px.view_mut((0, 8 * k), (sys.h.nrows(), 8))
                                .copy_from(&cp.h_pc);
                        }
                        index.extend((0..8).map(|a| 8 * c + a));
                    }
                    if bodies.fit_alpha {
                        h_px.set_column(width - 1, &sys.h_alpha);
                    }
                    index.push(ia);
                    h_px.set_column(width, &sys.g);
                    let w = chol.forward_matrix(&h_px);
                    let gram = w.transpose() * &w;
                    h_px = h_px.remove_column(width);
                    Ok((chol, h_px, index, gram))
                })
                .collect::<Result<Vec<_>, SolverError>>()?;
            let mut person_solves = Vec::with_capacity(systems.len());
            for (chol, h_px, index, gram) in eliminated {
                let width = index.len();
                for (a, &ra) in index.iter().enumerate() {
                    rhs[ra] += gram[(a, width)];
                    for (b, &rb) in index.iter().enumerate() {
                        reduced[(ra, rb)] -= gram[(a, b)];
                    }
                }
                person_solves.push((chol, h_px, index));
            }
            if options.focals == JointFocals::Held {
                hold_focals(&mut reduced, &mut rhs, nv);
            }
            let Some(solution) = reduced.clone().lu().solve(&rhs) else {
                lambda *= 10.0;
                continue;
            };
            let dv = solution.rows(0, dim_v).into_owned();
            let da = if bodies.fit_alpha { solution[ia] } else { 0.0 };
            let mu = solution[im];
            // The people's full steps given the cameras' and α's: −H⁻¹ (g + H_px x).
            let person_steps: Vec<DVector<f64>> = person_solves
                .iter()
                .zip(&systems)
                .map(|((chol, h_px, index), sys)| {
                    let x = DVector::from_iterator(
                        index.len(),
                        index
                            .iter()
                            .map(|&k| if k == ia { da } else { solution[k] }),
                    );
                    -chol.solve(&(&sys.g + h_px * x))
                })
                .collect();
            // The Gauss–Newton step's length along its own direction first (cheap: one cost
            // each), then more damping: the scale mode (α with the bodies' size and the
            // cameras' spread) is curved enough that the full step often overshoots, and
            // damping alone turns the step away from it.
            let mut step_accepted = None;
            for step in STEP_LENGTHS {
                let new_views: Vec<ViewParams> = (0..nv)
                    .map(|v| {
                        let d: [f64; 8] = std::array::from_fn(|a| step * dv[8 * v + a]);
                        apply_view(&views[v], &d)
                    })
                    .collect();
                let new_pairs =
                    step_pairs(&pair_terms, &pair_inverses, blocks, pairs, &dv, mu, step);
                let new_params: Vec<BodyParams> = params
                    .iter()
                    .zip(&person_steps)
                    .map(|(p, delta)| apply(p, &bodies.params, &(delta * step)))
                    .collect();
                let new_alpha = *alpha + step * da;
                let new_cost = surrogate_cost(
                    model,
                    people,
                    &new_params,
                    &new_views,
                    &new_pairs,
                    blocks,
                    places,
                    new_alpha,
                    pp,
                    bodies,
                )?;
                if new_cost.is_finite() && new_cost < cost && new_alpha > 0.0 {
                    step_accepted = Some((new_views, new_pairs, new_params, new_alpha, new_cost));
                    break;
                }
            }
            if let Some((new_views, new_pairs, new_params, new_alpha, new_cost)) = step_accepted {
                let gain = cost - new_cost;
                views.copy_from_slice(&new_views);
                pairs.copy_from_slice(&new_pairs);
                params.clone_from_slice(&new_params);
                *alpha = new_alpha;
                cost = new_cost;
                lambda = (lambda * 0.3).max(1e-12);
                accepted = gain > 1e-12 * cost;
                break;
            }
            lambda *= 10.0;
        }
        if !accepted {
            break;
        }
    }
    Ok(())
}

/// Runs one joint stage from the given scene state, α and bodies, in place.
#[allow(clippy::too_many_arguments, reason = "the state of the joint problem")]
pub fn solve_joint_stage(
    model: &BodyModel,
    people: &[PersonViews],
    params: &mut [BodyParams],
    problem: &SceneProblem,
    state: &mut SceneState,
    alpha: &mut f64,
    options: &JointOptions,
) -> Result<JointReport, SolverError> {
    solve_joint_stage_measured(model, people, params, problem, state, alpha, options)
        .map(|(report, _)| report)
}

/// [`solve_joint_stage`], and L_Places (scene units) at the state it leaves when the stage
/// measured it there (L_Places on and at least one sweep): the last depth pass has it.
#[allow(clippy::too_many_arguments, reason = "the state of the joint problem")]
pub(crate) fn solve_joint_stage_measured(
    model: &BodyModel,
    people: &[PersonViews],
    params: &mut [BodyParams],
    problem: &SceneProblem,
    state: &mut SceneState,
    alpha: &mut f64,
    options: &JointOptions,
) -> Result<(JointReport, Option<f64>), SolverError> {
    let (cx, cy) = problem.principal_point();
    let pp = Vector2::new(cx, cy);
    let sum_s = problem.pairs.len() as f64 * BASE_PAIR_SCALE.ln();
    let humans = |params: &[BodyParams], state: &SceneState, alpha: f64| {
        human_objective(
            model,
            people,
            params,
            &cameras_of(problem, state),
            alpha,
            &options.bodies,
        )
    };
    // Every objective comes from a pass the sweep makes anyway: the moments pass measures
    // L_Places where a sweep starts, the depth pass where it ends.
    let mut history = Vec::new();
    let mut places_at_end = None;
    let mut sweeps = 0;
    while sweeps < options.max_sweeps {
        sweeps += 1;
        let (mut views, mut pairs) = params_of(state);
        if options.places.is_on() {
            let world: Vec<Vec<Vector3<f64>>> = (0..problem.num_cameras())
                .into_par_iter()
                .map(|v| problem.world_points(state, v))
                .collect();
            // The moments pass also gives L_Places at this state: the majoriser's constant.
            let (objective, blocks) = moments_pass(problem, state, &world);
            if history.is_empty() {
                history.push(
                    options.places.factor(*alpha) * objective + humans(params, state, *alpha)?,
                );
            }
            let places = PlacesMajoriser {
                term: options.places,
                scale: 1.0 / (2.0 * problem.area()),
                constant: 0.5 * objective,
            };
            solve_block(
                model, people, params, &mut views, &mut pairs, alpha, &blocks, &places, sum_s, pp,
                options,
            )?;
            write_back(state, &views, &pairs);
            let (depth, cost): (Vec<Vec<f64>>, Vec<f64>) = (0..problem.num_cameras())
                .map(|v| depth_pass_and_cost(problem, state, v, DEPTH_ITERATIONS, DEPTH_TOLERANCE))
                .unzip();
            state.depth = depth;
            places_at_end = Some(cost.iter().sum::<f64>() / problem.area());
        } else {
            if history.is_empty() {
                history.push(humans(params, state, *alpha)?);
            }
            solve_block(
                model,
                people,
                params,
                &mut views,
                &mut [],
                alpha,
                &[],
                &PlacesMajoriser::NONE,
                0.0,
                pp,
                options,
            )?;
            write_back(state, &views, &pairs);
        }
        let places = places_at_end.map_or(0.0, |p| options.places.factor(*alpha) * p);
        let objective = places + humans(params, state, *alpha)?;
        let previous = *history.last().unwrap_or(&objective);
        history.push(objective);
        if previous - objective < options.relative_tolerance * previous {
            break;
        }
    }
    if history.is_empty() {
        history.push(joint_objective(
            model,
            people,
            params,
            problem,
            state,
            *alpha,
            &options.bodies,
            options.places,
        )?);
    }
    Ok((
        JointReport {
            sweeps,
            objective_history: history,
        },
        places_at_end,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{align_fast, init_mst, FastOptions};
    use crate::sim::{SimConfig, Simulation};

    /// Holding the focals in the reduced camera system after the people are eliminated gives
    /// the steps of the full system with the focal coordinates deleted (cameras and people).
    #[test]
    fn holding_the_focals_equals_deleting_their_coordinates() {
        let nv = 3;
        let (nc, np) = (8 * nv + 1, 7);
        let n = nc + np;
        // A symmetric positive definite system with every coupling present.
        let a = DMatrix::<f64>::from_fn(n, n, |i, j| (((i * 7 + j * 13) % 11) as f64 - 5.0) / 7.0);
        let h = &a * a.transpose() + DMatrix::<f64>::identity(n, n) * 0.5;
        let g = DVector::<f64>::from_fn(n, |i, _| ((i * 5) % 9) as f64 - 4.0);
        let (h_cc, h_cp, h_pp) = (
            h.view((0, 0), (nc, nc)).into_owned(),
            h.view((0, nc), (nc, np)).into_owned(),
            h.view((nc, nc), (np, np)).into_owned(),
        );
        let (g_c, g_p) = (g.rows(0, nc).into_owned(), g.rows(nc, np).into_owned());
        let h_pp_inv = h_pp.clone().try_inverse().unwrap();
        let mut reduced = &h_cc - &h_cp * &h_pp_inv * h_cp.transpose();
        let mut rhs = -&g_c + &h_cp * &h_pp_inv * &g_p;
        hold_focals(&mut reduced, &mut rhs, nv);
        let x_c = reduced.lu().solve(&rhs).unwrap();
        let x_p = -&h_pp_inv * (&g_p + h_cp.transpose() * &x_c);
        // The same system with the focal rows and columns deleted, solved whole.
        let kept: Vec<usize> = (0..n)
            .filter(|&i| i >= nc || i % 8 != FOCAL_COORDINATE)
            .collect();
        let h_kept = DMatrix::from_fn(kept.len(), kept.len(), |i, j| h[(kept[i], kept[j])]);
        let g_kept = DVector::from_fn(kept.len(), |i, _| g[kept[i]]);
        let x_kept = h_kept.lu().solve(&(-g_kept)).unwrap();
        let mut x = DVector::<f64>::zeros(n);
        for (k, &i) in kept.iter().enumerate() {
            x[i] = x_kept[k];
        }
        for v in 0..nv {
            assert_eq!(x_c[8 * v + FOCAL_COORDINATE], 0.0);
        }
        let mut ours = DVector::<f64>::zeros(n);
        ours.rows_mut(0, nc).copy_from(&x_c);
        ours.rows_mut(nc, np).copy_from(&x_p);
        assert!(
            (&ours - &x).norm() < 1e-10 * x.norm(),
            "held {ours} vs deleted {x}"
        );
    }

    /// The places system's gradient over the cameras and α against central differences of
    /// factor(α) · majoriser, in scene units and in metres.
    #[test]
    fn places_system_gradient_matches_finite_differences() {
        let model = crate::body::BodyModel::open_body().unwrap();
        let mut config = SimConfig::preset("rig4").unwrap();
        config.pointmap_size = crate::sim::PointmapSize::Fixed {
            width: 64,
            height: 36,
        };
        config.images = false;
        let sim = Simulation::new(config, &model, 3).unwrap();
        let frame = sim.frame(0).unwrap().frame;
        let ids: Vec<String> = frame.cameras.iter().map(|c| c.camera_id.clone()).collect();
        let problem = SceneProblem::new(&ids, &frame.pointmaps).unwrap();
        let (state, _) = align_fast(
            &problem,
            &init_mst(&problem).unwrap(),
            &FastOptions::default(),
        )
        .unwrap();
        let world: Vec<Vec<Vector3<f64>>> = (0..problem.num_cameras())
            .map(|v| problem.world_points(&state, v))
            .collect();
        let (_, blocks) = moments_pass(&problem, &state, &world);
        let (views0, pairs) = params_of(&state);
        // Off the majoriser's base point, so that its gradient is not zero.
        let views: Vec<ViewParams> = views0
            .iter()
            .enumerate()
            .map(|(v, view)| {
                let d: Vec<f64> = (0..8)
                    .map(|k| 1e-3 * ((v * 8 + k) % 5) as f64 - 2e-3)
                    .collect();
                apply_view(view, &d)
            })
            .collect();
        let alpha = 27.0;
        for term in [PlacesTerm::Scene, PlacesTerm::Metric] {
            let places = PlacesMajoriser {
                term,
                scale: 1.0 / (2.0 * problem.area()),
                constant: 0.5 * problem.objective(&state),
            };
            let cost = |views: &[ViewParams], alpha: f64| {
                term.factor(alpha) * places.value(views, &pairs, &blocks)
            };
            let (_, g, _) = places_system(&views, &pairs, &blocks, &places, alpha, true);
            let h = 1e-6;
            for k in 0..8 * views.len() {
                let step = |sign: f64| {
                    let moved: Vec<ViewParams> = views
                        .iter()
                        .enumerate()
                        .map(|(v, view)| {
                            let mut d = [0.0; 8];
                            if v == k / 8 {
                                d[k % 8] = sign * h;
                            }
                            apply_view(view, &d)
                        })
                        .collect();
                    cost(&moved, alpha)
                };
                let fd = 0.5 * (step(1.0) - step(-1.0)) / (2.0 * h);
                let scale = g[k].abs().max(fd.abs()).max(1e-9);
                assert!(
                    (fd - g[k]).abs() / scale < 1e-4,
                    "{term:?} camera entry {k}: {} vs {fd}",
                    g[k]
                );
            }
            let ha = 1e-4;
            let fd_alpha = 0.5 * (cost(&views, alpha + ha) - cost(&views, alpha - ha)) / (2.0 * ha);
            let ia = 8 * views.len();
            assert!(
                (fd_alpha - g[ia]).abs() <= 1e-6 * fd_alpha.abs().max(1e-12),
                "{term:?} α: {} vs {fd_alpha}",
                g[ia]
            );
        }
    }
}
