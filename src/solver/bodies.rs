//! The human block of the fast solver: every person's body (a chosen subset of translation,
//! betas, global orientation, body pose, hand pose) and optionally the scale α, fitted to the
//! 2D keypoints with the cameras held, by Levenberg–Marquardt on L_Humans' residuals with a
//! Schur complement over people (people are independent given the cameras and α). Stage 1 of
//! HSfM, and a keypoints-only timestamp on the last scene.

use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use rayon::prelude::*;

use super::cholesky::{fill_reducing_order, PersonCholesky};
use super::humans::{
    person_loss, person_residuals, pose_centre, pose_prior_sum, shape_centre, shape_prior_sum,
    stage_keypoints, HumanKernel, MetricCamera, PersonViews, ShapePrior, POSE_PRIOR_RATIO,
};
use super::SolverError;
use crate::body::{BodyModel, BodyParams, LEFT_HAND_START, NUM_BODY_JOINTS, NUM_JOINTS};

/// Which body parameters a fit moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BodyParamSet {
    /// The root translation (metres, world frame) moves.
    pub transl: bool,
    /// The shape coefficients β move.
    pub betas: bool,
    /// The global orientation (joint 0's axis-angle) moves.
    pub global_orient: bool,
    /// The 21 body joints' axis-angles move.
    pub body_pose: bool,
    /// Both hands' 15 joints each (joints 25 to 54) move.
    pub hand_pose: bool,
}

impl BodyParamSet {
    /// Stage 1 of the release: translation and betas.
    pub const STAGE1: Self = Self {
        transl: true,
        betas: true,
        global_orient: false,
        body_pose: false,
        hand_pose: false,
    };
    /// Everything.
    pub const ALL: Self = Self {
        transl: true,
        betas: true,
        global_orient: true,
        body_pose: true,
        hand_pose: true,
    };

    /// Joints whose axis-angle is moved, ascending.
    pub(crate) fn joints(&self) -> Vec<usize> {
        let mut j = Vec::new();
        if self.global_orient {
            j.push(0);
        }
        if self.body_pose {
            j.extend(1..1 + NUM_BODY_JOINTS);
        }
        if self.hand_pose {
            // Both hands: the left's 15 joints, then the right's, to the end of the tree.
            j.extend(LEFT_HAND_START..NUM_JOINTS);
        }
        j
    }
}

/// Options of [`fit_bodies`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyFitOptions {
    /// Which body parameters move.
    pub params: BodyParamSet,
    /// The scene's scale α moves too (a Schur complement onto α); otherwise α is held and each
    /// person is fitted on their own.
    pub fit_alpha: bool,
    /// All 133 keypoints (stage 3) or the 23 body and feet keypoints.
    pub all_keypoints: bool,
    /// The stage's factor on L_Humans (5 or 10 in the release).
    pub weight: f64,
    /// Most Levenberg–Marquardt iterations.
    pub max_iterations: usize,
    /// Stop when an accepted step lowers the cost by less than this fraction.
    pub relative_tolerance: f64,
    /// Where the shape prior is centred.
    pub shape_prior: ShapePrior,
    /// The kernel on the keypoint terms ([`HumanKernel`]): every objective here is the
    /// robust one, and the normal equations carry each residual's IRLS weight at the point
    /// they are built (so reweighted at every LM iteration).
    pub kernel: HumanKernel,
}

impl Default for BodyFitOptions {
    fn default() -> Self {
        Self {
            params: BodyParamSet::STAGE1,
            fit_alpha: true,
            all_keypoints: false,
            weight: 5.0,
            max_iterations: 50,
            relative_tolerance: 1e-10,
            shape_prior: ShapePrior::default(),
            kernel: HumanKernel::Squared,
        }
    }
}

/// What a fit did.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyFitReport {
    /// Levenberg–Marquardt iterations run (the most over people when fitted one by one).
    pub iterations: usize,
    /// The stage's human objective ([`human_objective`]) at the start.
    pub initial_cost: f64,
    /// The stage's human objective at the end.
    pub final_cost: f64,
}

/// weight · (Σ_h L_h + mean over everyone's betas of (β − μ)²): the stage's human objective,
/// L_h under `options.kernel`, μ the shape prior's centre (`options.shape_prior`).
pub fn human_objective(
    model: &BodyModel,
    people: &[PersonViews],
    params: &[BodyParams],
    cameras: &[MetricCamera],
    alpha: f64,
    options: &BodyFitOptions,
) -> Result<f64, SolverError> {
    let data = people
        .par_iter()
        .zip(params.par_iter())
        .map(|(person, p)| person_keypoint_loss(model, person, p, cameras, alpha, options))
        .collect::<Result<Vec<f64>, SolverError>>()?
        .into_iter()
        .sum::<f64>();
    let count: usize = params.iter().map(|p| p.betas.len()).sum();
    let prior = if count > 0 {
        people
            .iter()
            .zip(params)
            .map(|(person, p)| body_prior_sum(person, p, options.shape_prior))
            .sum::<f64>()
            / count as f64
    } else {
        0.0
    };
    Ok(options.weight * (data + super::humans::SHAPE_PRIOR_WEIGHT * prior))
}

/// One person's share of the body prior's sum: Σ (β − μ)² + POSE_PRIOR_RATIO · Σ_j ‖θ_j − θ̄_j‖²
/// (the pose part only with the body-init prior, [`ShapePrior`]).
pub(crate) fn body_prior_sum(person: &PersonViews, params: &BodyParams, prior: ShapePrior) -> f64 {
    let shape = shape_prior_sum(params, &shape_centre(person, prior, params.betas.len()));
    match pose_centre(person, prior) {
        Some(centre) => shape + POSE_PRIOR_RATIO * pose_prior_sum(params, Some(&centre)),
        None => shape,
    }
}

/// One person's normal equations: H (p×p), g (p), the coupling with α, and, when asked, with
/// each camera's 8 pose-block parameters (δ, C, log κ, log g; κ does not enter).
pub(crate) struct PersonSystem {
    pub h: DMatrix<f64>,
    pub g: DVector<f64>,
    pub h_alpha: DVector<f64>,
    pub g_alpha: f64,
    pub h_alpha_alpha: f64,
    /// Per camera: H_person,camera (p×8), H_camera,camera (8×8), g_camera (8), H_camera,α (8).
    pub cameras: Vec<Option<CameraCoupling>>,
    /// H's elimination order ([`fill_reducing_order`]), shared by every damping of it.
    pub order: Vec<usize>,
}

/// A person's coupling with one camera.
pub(crate) struct CameraCoupling {
    pub h_pc: DMatrix<f64>,
    pub h_cc: DMatrix<f64>,
    pub g_c: DVector<f64>,
    pub h_ca: DVector<f64>,
}

#[allow(
    clippy::too_many_arguments,
    reason = "the problem data of one person block"
)]
pub(crate) fn person_system(
    model: &BodyModel,
    person: &PersonViews,
    params: &BodyParams,
    cameras: &[MetricCamera],
    alpha: f64,
    options: &BodyFitOptions,
    prior_scale: f64,
    with_cameras: bool,
) -> Result<PersonSystem, SolverError> {
    let set = options.params;
    let nb = if set.betas { params.betas.len() } else { 0 };
    let joints = set.joints();
    let nt = if set.transl { 3 } else { 0 };
    let dim = nt + nb + 3 * joints.len();
    let mut slot = [usize::MAX; NUM_JOINTS];
    for (k, &j) in joints.iter().enumerate() {
        slot[j] = nt + nb + 3 * k;
    }
    let indices = stage_keypoints(options.all_keypoints);
    let (kp, jac) = model.keypoints_with_jacobians(params, &indices)?;
    let residuals = person_residuals(person, &kp, cameras, alpha, indices.len(), options.kernel);
    let sw = options.weight.sqrt();
    let mut h = DMatrix::<f64>::zeros(dim, dim);
    let mut g = DVector::<f64>::zeros(dim);
    let mut h_alpha = DVector::<f64>::zeros(dim);
    let (mut g_alpha, mut h_alpha_alpha) = (0.0, 0.0);
    let mut couplings: Vec<Option<CameraCoupling>> = (0..cameras.len()).map(|_| None).collect();
    // A residual depends on the body only through its keypoint's 3D position p_k:
    // J_v = A_v B_k with A_v = ∂r_v/∂p_k (2×3) and B_k = ∂p_k/∂body (3×n), so a keypoint seen in
    // several views adds B_kᵀ (Σ_v A_vᵀ A_v) B_k to H: 3 products per entry of B_k's sparse
    // row pair, not 2 per view. Group the residuals by keypoint.
    let mut by_keypoint: Vec<usize> = (0..residuals.len()).collect();
    by_keypoint.sort_by_key(|&i| residuals[i].row);
    // B_k's non-zero columns: the translation, the betas and the keypoint's chain of joints.
    let mut cols: Vec<(usize, Vector3<f64>)> = Vec::with_capacity(3 + nb + 3 * 16);
    // M_k B_k's columns, in `cols`' order.
    let mut m_cols: Vec<Vector3<f64>> = Vec::with_capacity(3 + nb + 3 * 16);
    let mut start = 0;
    while start < by_keypoint.len() {
        let row = residuals[by_keypoint[start]].row;
        let mut end = start;
        while end < by_keypoint.len() && residuals[by_keypoint[end]].row == row {
            end += 1;
        }
        let group = &by_keypoint[start..end];
        start = end;
        cols.clear();
        if set.transl {
            for k in 0..3 {
                cols.push((k, Vector3::ith(k, 1.0)));
            }
        }
        let db = jac.d_betas_of(row);
        let stride = jac.num_betas;
        for b in 0..nb {
            cols.push((
                nt + b,
                Vector3::new(db[b], db[stride + b], db[2 * stride + b]),
            ));
        }
        for (j, block) in jac.pose_blocks_of(row) {
            if slot[j] != usize::MAX {
                for k in 0..3 {
                    cols.push((slot[j] + k, block.column(k).into_owned()));
                }
            }
        }
        // Σ_v over this keypoint's views, the stage weight folded in.
        let mut m = Matrix3::<f64>::zeros();
        let mut m_res = Vector3::<f64>::zeros();
        let mut m_alpha = Vector3::<f64>::zeros();
        for &i in group {
            let r = &residuals[i];
            let a = options.weight * r.d_point.transpose();
            m += a * r.d_point;
            m_res += a * r.residual;
            m_alpha += a * r.d_alpha;
            let res = sw * r.residual;
            let da = sw * r.d_alpha;
            g_alpha += da.dot(&res);
            h_alpha_alpha += da.dot(&da);
            if with_cameras {
                let mut jc = nalgebra::SMatrix::<f64, 2, 8>::zeros();
                jc.fixed_view_mut::<2, 3>(0, 0)
                    .copy_from(&(sw * r.d_rotation));
                jc.fixed_view_mut::<2, 3>(0, 3)
                    .copy_from(&(sw * r.d_centre));
                jc.fixed_view_mut::<2, 1>(0, 7).copy_from(&(sw * r.d_log_g));
                let c = couplings[r.camera].get_or_insert_with(|| CameraCoupling {
                    h_pc: DMatrix::zeros(dim, 8),
                    h_cc: DMatrix::zeros(8, 8),
                    g_c: DVector::zeros(8),
                    h_ca: DVector::zeros(8),
                });
                // ∂r/∂p_k's share of H_person,camera: B_kᵀ (A_vᵀ J_camera).
                let point_camera = (sw * r.d_point).transpose() * jc;
                for &(ca, va) in &cols {
                    for k in 0..8 {
                        c.h_pc[(ca, k)] += va.dot(&point_camera.column(k));
                    }
                }
                let jtj = jc.transpose() * jc;
                let jtr = jc.transpose() * res;
                let jta = jc.transpose() * da;
                for a in 0..8 {
                    c.g_c[a] += jtr[a];
                    c.h_ca[a] += jta[a];
                    for b in 0..8 {
                        c.h_cc[(a, b)] += jtj[(a, b)];
                    }
                }
            }
        }
        m_cols.clear();
        m_cols.extend(cols.iter().map(|(_, v)| m * v));
        // H is symmetric: accumulate its upper triangle (column-major storage, no bounds
        // checks in the inner loop) and mirror it once at the end.
        let hs = h.as_mut_slice();
        for (a, &(ca, va)) in cols.iter().enumerate() {
            g[ca] += va.dot(&m_res);
            h_alpha[ca] += va.dot(&m_alpha);
            let mva = &m_cols[a];
            for &(cb, vb) in &cols[a..] {
                let (row, col) = if ca <= cb { (ca, cb) } else { (cb, ca) };
                hs[row + col * dim] += mva.dot(&vb);
            }
        }
    }
    for col in 0..dim {
        for row in col + 1..dim {
            h[(row, col)] = h[(col, row)];
        }
    }
    // Shape prior: weight · mean((β − μ)²) = Σ (√(weight/N) (β − μ))².
    let centre = shape_centre(person, options.shape_prior, nb);
    for b in 0..nb {
        h[(nt + b, nt + b)] += prior_scale;
        g[nt + b] += prior_scale * (params.betas[b] - centre[b]);
    }
    // Body-pose prior: prior_scale · POSE_PRIOR_RATIO · Σ_j ‖θ_j − θ̄_j‖² on the moved body joints.
    let ratio = POSE_PRIOR_RATIO;
    if set.body_pose {
        if let Some(centre) = pose_centre(person, options.shape_prior) {
            for (j, c) in centre.iter().enumerate() {
                let s = slot[j + 1];
                if s == usize::MAX {
                    continue;
                }
                for k in 0..3 {
                    h[(s + k, s + k)] += ratio * prior_scale;
                    g[s + k] += ratio * prior_scale * (params.pose[j + 1][k] - c[k]);
                }
            }
        }
    }
    let order = fill_reducing_order(&h);
    Ok(PersonSystem {
        h,
        order,
        g,
        h_alpha,
        g_alpha,
        h_alpha_alpha,
        cameras: couplings,
    })
}

/// The damping every person-block step gets whatever λ is, as a fraction of the block's
/// largest curvature. A hand joint whose keypoints are missing or below the confidence
/// threshold has a curvature 10⁻⁷–10⁻⁹ of the translation's (rig4), so the scaled damping
/// alone lets a Gauss–Newton step turn it by hundreds of radians; the cost then rises, every
/// step is rejected until λ has grown enough to stall the whole body. With the floor such a
/// joint turns by at most ~|g_k| / (10⁻⁵ · max H) (tenths of a radian) while the observed
/// joints (curvature ≥ 10⁻³ of the largest) are unaffected. It changes the steps, never the
/// minimum. (rig4 warm sequence, pointmaps every 0.5 s: warm PA-MPJPE 0.034 → 0.028 m,
/// metric scale std 2.07 → 1.71 %.)
pub(crate) const DAMPING_FLOOR: f64 = 1e-5;

/// Levenberg–Marquardt's scaled damping, λ · max(H_kk, 1e-9), plus the floor
/// [`DAMPING_FLOOR`] · max_k H_kk: what each diagonal entry of H gets.
pub(crate) fn damping(h: &DMatrix<f64>, lambda: f64) -> Vec<f64> {
    let floor = DAMPING_FLOOR * (0..h.nrows()).map(|k| h[(k, k)]).fold(0.0, f64::max);
    (0..h.nrows())
        .map(|k| lambda * h[(k, k)].max(1e-9) + floor)
        .collect()
}

/// H with [`damping`] added to its diagonal.
#[cfg(test)]
pub(crate) fn damped(h: &DMatrix<f64>, lambda: f64) -> DMatrix<f64> {
    let mut hd = h.clone();
    for (k, d) in damping(h, lambda).into_iter().enumerate() {
        hd[(k, k)] += d;
    }
    hd
}

impl PersonSystem {
    /// The Cholesky factor of H with [`damping`] at λ.
    pub(crate) fn factor(&self, lambda: f64) -> Option<PersonCholesky> {
        PersonCholesky::with_order(&self.h, &self.order, Some(&damping(&self.h, lambda)))
    }
}

pub(crate) fn apply(params: &BodyParams, set: &BodyParamSet, delta: &DVector<f64>) -> BodyParams {
    let mut p = params.clone();
    let mut k = 0;
    if set.transl {
        p.transl += Vector3::new(delta[0], delta[1], delta[2]);
        k = 3;
    }
    if set.betas {
        for b in p.betas.iter_mut() {
            *b += delta[k];
            k += 1;
        }
    }
    for j in set.joints() {
        p.pose[j] += Vector3::new(delta[k], delta[k + 1], delta[k + 2]);
        k += 3;
    }
    p
}

/// The shape prior's curvature per beta, weight · SHAPE_PRIOR / N with N everyone's betas (0
/// without betas). d²/dβ² of weight · SHAPE_PRIOR · Σβ²/N is 2·weight/N; in Gauss–Newton form
/// (½‖r‖²) the prior contributes weight·SHAPE_PRIOR/N·β to g and to H's diagonal, with the
/// cost ×½ — we keep the cost unhalved and scale the data terms the same way, so both use
/// JᵀJ and Jᵀr.
pub(crate) fn prior_scale(params: &[BodyParams], weight: f64) -> f64 {
    let count: usize = params.iter().map(|p| p.betas.len()).sum();
    if count > 0 {
        weight * super::humans::SHAPE_PRIOR_WEIGHT / count as f64
    } else {
        0.0
    }
}

/// Fits the bodies (and α when asked) to the keypoints with the cameras held.
pub fn fit_bodies(
    model: &BodyModel,
    people: &[PersonViews],
    params: &mut [BodyParams],
    cameras: &[MetricCamera],
    alpha: &mut f64,
    options: &BodyFitOptions,
) -> Result<BodyFitReport, SolverError> {
    let prior_scale = prior_scale(params, options.weight);
    if !options.fit_alpha {
        return fit_bodies_separately(
            model,
            people,
            params,
            cameras,
            *alpha,
            options,
            prior_scale,
            None,
        );
    }
    let mut cost = human_objective(model, people, params, cameras, *alpha, options)?;
    let initial_cost = cost;
    let mut lambda = 1e-4;
    let mut iterations = 0;
    for _ in 0..options.max_iterations {
        let systems = people
            .par_iter()
            .zip(params.par_iter())
            .map(|(person, p)| {
                person_system(
                    model,
                    person,
                    p,
                    cameras,
                    *alpha,
                    options,
                    prior_scale,
                    false,
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut improved = false;
        for _ in 0..10 {
            // Damped person blocks; Schur complement onto α.
            let mut s_aa = 0.0;
            let mut s_a = 0.0;
            // People are independent given the cameras and α: factor them in parallel.
            let solves: Vec<Option<(DVector<f64>, DVector<f64>)>> = systems
                .par_iter()
                .map(|sys| {
                    let chol = sys.factor(lambda)?;
                    Some((chol.solve(&sys.g), chol.solve(&sys.h_alpha)))
                })
                .collect();
            for (sys, solve) in systems.iter().zip(&solves) {
                if let Some((inv_g, inv_ha)) = solve {
                    s_aa += sys.h_alpha_alpha - sys.h_alpha.dot(inv_ha);
                    s_a += sys.g_alpha - sys.h_alpha.dot(inv_g);
                }
            }
            let delta_alpha = if options.fit_alpha {
                let d = s_aa * (1.0 + lambda);
                if d > 0.0 {
                    -s_a / d
                } else {
                    0.0
                }
            } else {
                0.0
            };
            let new_alpha = *alpha + delta_alpha;
            let candidate: Vec<BodyParams> = params
                .iter()
                .zip(&solves)
                .map(|(p, s)| match s {
                    Some((inv_g, inv_ha)) => {
                        apply(p, &options.params, &(-(inv_g + inv_ha * delta_alpha)))
                    }
                    None => p.clone(),
                })
                .collect();
            let new_cost = human_objective(model, people, &candidate, cameras, new_alpha, options)?;
            if new_cost.is_finite() && new_cost < cost && new_alpha > 0.0 {
                let gain = cost - new_cost;
                params.clone_from_slice(&candidate);
                *alpha = new_alpha;
                cost = new_cost;
                lambda = (lambda * 0.3).max(1e-12);
                improved = gain > options.relative_tolerance * cost;
                break;
            }
            lambda *= 10.0;
        }
        iterations += 1;
        if !improved {
            break;
        }
    }
    Ok(BodyFitReport {
        iterations,
        initial_cost,
        final_cost: cost,
    })
}

/// One person's L_h (no prior) over the keypoints of `options`' stage, under its kernel.
pub(crate) fn person_keypoint_loss(
    model: &BodyModel,
    person: &PersonViews,
    params: &BodyParams,
    cameras: &[MetricCamera],
    alpha: f64,
    options: &BodyFitOptions,
) -> Result<f64, SolverError> {
    let indices = stage_keypoints(options.all_keypoints);
    Ok(person_loss(
        person,
        &model.keypoints(params, &indices)?,
        cameras,
        alpha,
        indices.len(),
        options.kernel,
    ))
}

/// One person's share of [`human_objective`]:
/// weight · (L_h + SHAPE_PRIOR · Σ_{β of h} (β − μ)² / N), with N the betas of everyone
/// (`prior_scale` = weight · SHAPE_PRIOR / N) and μ the person's prior centre.
fn person_objective(
    model: &BodyModel,
    person: &PersonViews,
    params: &BodyParams,
    cameras: &[MetricCamera],
    alpha: f64,
    options: &BodyFitOptions,
    prior_scale: f64,
) -> Result<f64, SolverError> {
    let data = person_keypoint_loss(model, person, params, cameras, alpha, options)?;
    let prior = body_prior_sum(person, params, options.shape_prior);
    Ok(options.weight * data + prior_scale * prior)
}

/// [`fit_bodies`] with α held and each person's own parameter set, `sets[h]` for person h
/// (`options.params` for a person without one). The objective is [`human_objective`]'s, its
/// shape prior over everyone's betas, moved or not.
pub(crate) fn fit_bodies_with_sets(
    model: &BodyModel,
    people: &[PersonViews],
    params: &mut [BodyParams],
    cameras: &[MetricCamera],
    alpha: f64,
    options: &BodyFitOptions,
    sets: &[BodyParamSet],
) -> Result<BodyFitReport, SolverError> {
    let prior_scale = prior_scale(params, options.weight);
    fit_bodies_separately(
        model,
        people,
        params,
        cameras,
        alpha,
        options,
        prior_scale,
        Some(sets),
    )
}

/// [`fit_bodies`] with α held: the problem separates into one per person, each solved by its
/// own Levenberg–Marquardt loop (its own damping; a rejected step re-solves that person
/// alone), people in parallel. The costs are summed in person order: the same bits on any
/// thread count. `sets` gives a person's own parameter set.
#[allow(
    clippy::too_many_arguments,
    reason = "the problem data of the person blocks"
)]
fn fit_bodies_separately(
    model: &BodyModel,
    people: &[PersonViews],
    params: &mut [BodyParams],
    cameras: &[MetricCamera],
    alpha: f64,
    options: &BodyFitOptions,
    prior_scale: f64,
    sets: Option<&[BodyParamSet]>,
) -> Result<BodyFitReport, SolverError> {
    let fits = people
        .par_iter()
        .zip(params.par_iter_mut())
        .enumerate()
        .map(|(h, (person, p))| {
            let options = &BodyFitOptions {
                params: sets
                    .and_then(|s| s.get(h))
                    .copied()
                    .unwrap_or(options.params),
                ..*options
            };
            let cost_of = |q: &BodyParams| {
                person_objective(model, person, q, cameras, alpha, options, prior_scale)
            };
            let mut cost = cost_of(p)?;
            let initial = cost;
            let mut lambda = 1e-4;
            let mut iterations = 0;
            for _ in 0..options.max_iterations {
                let sys = person_system(
                    model,
                    person,
                    p,
                    cameras,
                    alpha,
                    options,
                    prior_scale,
                    false,
                )?;
                let mut improved = false;
                for _ in 0..10 {
                    let Some(chol) = sys.factor(lambda) else {
                        lambda *= 10.0;
                        continue;
                    };
                    let candidate = apply(p, &options.params, &(-chol.solve(&sys.g)));
                    let new_cost = cost_of(&candidate)?;
                    if new_cost.is_finite() && new_cost < cost {
                        let gain = cost - new_cost;
                        *p = candidate;
                        cost = new_cost;
                        lambda = (lambda * 0.3).max(1e-12);
                        improved = gain > options.relative_tolerance * cost;
                        break;
                    }
                    lambda *= 10.0;
                }
                iterations += 1;
                if !improved {
                    break;
                }
            }
            Ok((initial, cost, iterations))
        })
        .collect::<Result<Vec<_>, SolverError>>()?;
    Ok(BodyFitReport {
        iterations: fits.iter().map(|f| f.2).max().unwrap_or(0),
        initial_cost: fits.iter().map(|f| f.0).sum(),
        final_cost: fits.iter().map(|f| f.1).sum(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::So3;
    use crate::observation::PersonObservation;
    use crate::solver::humans::view_keypoints;
    use nalgebra::Vector2;

    /// A cold-solved 64×36 rig4 frame: the model, the solution, its people's views and its
    /// metric cameras.
    fn solved_rig(
        seed: u64,
    ) -> (
        BodyModel,
        crate::solver::cold::ColdSolution,
        Vec<PersonViews>,
        Vec<MetricCamera>,
    ) {
        let model = BodyModel::open_body().unwrap();
        let mut config = crate::sim::SimConfig::preset("rig4").unwrap();
        config.seconds = 0.0;
        config.images = false;
        config.pointmap_size = crate::sim::PointmapSize::Fixed {
            width: 64,
            height: 36,
        };
        let frame = crate::sim::Simulation::new(config, &model, seed)
            .unwrap()
            .frame(0)
            .unwrap()
            .frame;
        // The release's prior: the state these tests' premises were measured at.
        let solved = crate::solver::cold::solve_cold(
            &model,
            &frame,
            &crate::solver::cold::ColdOptions {
                shape_prior: ShapePrior::Zero,
                ..Default::default()
            },
        )
        .unwrap();
        let people = solved.people_views(&frame.cameras);
        let cameras = crate::solver::joint::cameras_of(&solved.problem, &solved.scene);
        (model, solved, people, cameras)
    }

    /// The damping floor bounds the step of a joint the keypoints hardly see (a hand joint
    /// whose keypoints fall below the confidence threshold), where the scaled damping alone
    /// lets a Gauss–Newton step turn it by radians; the floored step lowers every person's
    /// cost at least as much.
    #[test]
    fn the_damping_floor_bounds_the_steps_of_unseen_joints() {
        let (model, solved, people, cameras) = solved_rig(2);
        let options = BodyFitOptions {
            params: BodyParamSet::ALL,
            all_keypoints: true,
            fit_alpha: false,
            // The release's prior, as measured when the floor was set (the floor is about the
            // pose blocks; from a body-init-centred solve the floored step's cost is within
            // 0.1 % of the plain one's but not below it for one person).
            shape_prior: ShapePrior::Zero,
            ..BodyFitOptions::default()
        };
        let count: usize = solved.bodies.iter().map(|p| p.betas.len()).sum();
        let prior_scale = options.weight * super::super::humans::SHAPE_PRIOR_WEIGHT / count as f64;
        let lambda = 1e-4;
        let (mut largest_plain, mut largest_floored) = (0.0_f64, 0.0_f64);
        for (person, body) in people.iter().zip(&solved.bodies) {
            let mut start = body.clone();
            start.pose[4].x += 0.1; // a knee, so that the gradient is not zero
            let sys = person_system(
                &model,
                person,
                &start,
                &cameras,
                solved.alpha,
                &options,
                prior_scale,
                false,
            )
            .unwrap();
            let mut plain = sys.h.clone();
            for k in 0..plain.nrows() {
                plain[(k, k)] += lambda * sys.h[(k, k)].max(1e-9);
            }
            let step_plain = -plain.cholesky().unwrap().solve(&sys.g);
            let step_floored = -damped(&sys.h, lambda).cholesky().unwrap().solve(&sys.g);
            largest_plain = largest_plain.max(step_plain.amax());
            largest_floored = largest_floored.max(step_floored.amax());
            let cost = |step: &DVector<f64>| {
                person_objective(
                    &model,
                    person,
                    &apply(&start, &options.params, step),
                    &cameras,
                    solved.alpha,
                    &options,
                    prior_scale,
                )
                .unwrap()
            };
            let before = cost(&DVector::zeros(step_plain.len()));
            let (plain_cost, floored_cost) = (cost(&step_plain), cost(&step_floored));
            assert!(
                floored_cost < before && floored_cost <= plain_cost,
                "person {}: cost {before} → {floored_cost} floored, {plain_cost} without the floor",
                person.person_id
            );
        }
        assert!(
            largest_plain > 1.0,
            "the premise: without the floor some unseen joint turns by over a radian ({largest_plain})"
        );
        assert!(
            largest_floored < 0.5,
            "with the floor every step stays under half a radian ({largest_floored})"
        );
    }

    /// With α held the fit is one problem per person: a person's result does not depend on
    /// where anybody else started, and the reported cost is the objective at the result.
    #[test]
    fn fits_with_alpha_held_separate_into_people() {
        let (model, solved, people, cameras) = solved_rig(2);
        assert!(people.len() >= 2);
        let options = BodyFitOptions {
            params: BodyParamSet::ALL,
            all_keypoints: true,
            fit_alpha: false,
            max_iterations: 3,
            ..BodyFitOptions::default()
        };
        let fit = |nudge: f64| {
            let mut bodies = solved.bodies.clone();
            bodies[0].transl.x += 0.05;
            bodies[1].transl.y += nudge;
            bodies[1].pose[3].x += nudge;
            let mut alpha = solved.alpha;
            let report =
                fit_bodies(&model, &people, &mut bodies, &cameras, &mut alpha, &options).unwrap();
            assert_eq!(alpha, solved.alpha);
            (bodies, report)
        };
        let (a, report) = fit(0.02);
        // Far enough that person 1's first steps fail (a shared damping would slow person 0).
        let (b, _) = fit(1.5);
        assert_eq!(a[0], b[0], "person 0 moved with person 1's start");
        assert_ne!(a[1], b[1]);
        assert!(report.final_cost < report.initial_cost);
        let measured =
            human_objective(&model, &people, &a, &cameras, solved.alpha, &options).unwrap();
        assert!(
            (report.final_cost - measured).abs() <= 1e-12 * measured,
            "{} vs {measured}",
            report.final_cost
        );
    }

    /// The assembled gradient J^T r of every parameter (and α) against central differences of
    /// the objective (= ½ ∇ Σ r²).
    /// The normal equations grouped by keypoint equal JᵀJ, Jᵀr of the residual-by-residual
    /// Jacobian (every block: body, α, each camera's coupling), on a solved rig4 frame whose
    /// keypoints are seen by several views.
    #[test]
    fn normal_equations_match_the_dense_jacobian() {
        let (model, solved, people, cameras) = solved_rig(0);
        let options = BodyFitOptions {
            params: BodyParamSet::ALL,
            all_keypoints: true,
            ..BodyFitOptions::default()
        };
        let person = &people[0];
        let params = &solved.bodies[0];
        let sys = person_system(
            &model,
            person,
            params,
            &cameras,
            solved.alpha,
            &options,
            0.0,
            true,
        )
        .unwrap();
        let indices = stage_keypoints(true);
        let (kp, jac) = model.keypoints_with_jacobians(params, &indices).unwrap();
        let residuals = person_residuals(
            person,
            &kp,
            &cameras,
            solved.alpha,
            indices.len(),
            options.kernel,
        );
        let mut rows_per_keypoint = std::collections::HashMap::new();
        for r in &residuals {
            *rows_per_keypoint.entry(r.row).or_insert(0) += 1;
        }
        assert!(
            rows_per_keypoint.values().any(|&n| n >= 3),
            "no keypoint seen thrice"
        );
        let dim = sys.g.len();
        let nb = params.betas.len();
        // Joints the set does not move (jaw, eyes) have no column.
        let joints = options.params.joints();
        let slot = |j: usize| joints.iter().position(|&x| x == j).map(|k| 3 + nb + 3 * k);
        let sw = options.weight.sqrt();
        let m = 2 * residuals.len();
        let mut j_body = DMatrix::<f64>::zeros(m, dim);
        let mut j_cameras = DMatrix::<f64>::zeros(m, 8 * cameras.len());
        let mut j_alpha = DVector::<f64>::zeros(m);
        let mut r = DVector::<f64>::zeros(m);
        for (i, res) in residuals.iter().enumerate() {
            let (d_betas, d_pose, d_transl) = crate::solver::humans::body_blocks(res, &jac);
            for e in 0..2 {
                let row = 2 * i + e;
                for k in 0..3 {
                    j_body[(row, k)] = sw * d_transl[(e, k)];
                }
                for (b, d) in d_betas.iter().enumerate() {
                    j_body[(row, 3 + b)] = sw * d[e];
                }
                for (joint, block) in &d_pose {
                    if let Some(col) = slot(*joint) {
                        for k in 0..3 {
                            j_body[(row, col + k)] = sw * block[(e, k)];
                        }
                    }
                }
                for k in 0..3 {
                    j_cameras[(row, 8 * res.camera + k)] = sw * res.d_rotation[(e, k)];
                    j_cameras[(row, 8 * res.camera + 3 + k)] = sw * res.d_centre[(e, k)];
                }
                j_cameras[(row, 8 * res.camera + 7)] = sw * res.d_log_g[e];
                j_alpha[row] = sw * res.d_alpha[e];
                r[row] = sw * res.residual[e];
            }
        }
        // Compares column-major storage: the same shapes on both sides.
        let close = |a: &[f64], b: &[f64], what: &str| {
            assert_eq!(a.len(), b.len(), "{what}: shapes differ");
            let scale = b.iter().fold(1e-12, |m, x| f64::max(m, x.abs()));
            let err = a
                .iter()
                .zip(b)
                .fold(0.0, |m, (x, y)| f64::max(m, (x - y).abs()));
            assert!(err <= 1e-9 * scale, "{what}: off by {err} (max {scale})");
        };
        close(
            sys.h.as_slice(),
            (j_body.transpose() * &j_body).as_slice(),
            "H",
        );
        close(sys.g.as_slice(), (j_body.transpose() * &r).as_slice(), "g");
        close(
            sys.h_alpha.as_slice(),
            (j_body.transpose() * &j_alpha).as_slice(),
            "H_body,α",
        );
        close(&[sys.g_alpha], &[j_alpha.dot(&r)], "g_α");
        close(&[sys.h_alpha_alpha], &[j_alpha.dot(&j_alpha)], "H_α,α");
        for (c, coupling) in sys.cameras.iter().enumerate() {
            let jc = j_cameras.columns(8 * c, 8).into_owned();
            let Some(cp) = coupling else {
                assert_eq!(jc.amax(), 0.0, "camera {c} has residuals but no coupling");
                continue;
            };
            close(
                cp.h_pc.as_slice(),
                (j_body.transpose() * &jc).as_slice(),
                "H_body,camera",
            );
            close(
                cp.h_cc.as_slice(),
                (jc.transpose() * &jc).as_slice(),
                "H_camera,camera",
            );
            close(
                cp.g_c.as_slice(),
                (jc.transpose() * &r).as_slice(),
                "g_camera",
            );
            close(
                cp.h_ca.as_slice(),
                (jc.transpose() * &j_alpha).as_slice(),
                "H_camera,α",
            );
        }
    }

    #[test]
    fn normal_equation_gradient_matches_finite_differences() {
        let model = BodyModel::synthetic(300, 12, true, 60);
        let cameras: Vec<MetricCamera> = (0..2)
            .map(|c| MetricCamera {
                rotation: So3::exp(&Vector3::new(0.1, 0.3 * c as f64, 0.0)),
                centre: Vector3::new(0.4 * c as f64, 0.0, -1.0),
                focal: 400.0,
                principal_point: Vector2::new(256.0, 144.0),
            })
            .collect();
        let alpha = 3.0;
        let mut truth = BodyParams::rest(10);
        truth.transl = Vector3::new(0.1, 0.0, 1.0);
        for j in 0..NUM_JOINTS {
            truth.pose[j] =
                Vector3::new(0.1 * ((j % 3) as f64 - 1.0), 0.05, -0.03 * (j % 2) as f64);
        }
        let indices = stage_keypoints(true);
        let kp = model.keypoints(&truth, &indices).unwrap();
        let views: Vec<_> = cameras
            .iter()
            .enumerate()
            .map(|(c, cam)| {
                let keypoints = kp
                    .positions
                    .iter()
                    .enumerate()
                    .map(|(k, x)| {
                        let p = super::super::humans::project(cam, alpha, x)
                            .map_or(Vector2::new(-1.0, -1.0), |p| p.pixel);
                        [
                            (p.x + 3.0 * ((k % 5) as f64 - 2.0)) as f32,
                            (p.y - 2.0 * ((k % 3) as f64 - 1.0)) as f32,
                            0.9,
                        ]
                    })
                    .collect();
                let obs = PersonObservation {
                    person_id: 1,
                    bbox: [0.0, 0.0, 100.0, 250.0],
                    score: 0.9,
                    keypoints,
                    // Each view's own shape estimate, so that the prior's centre (their
                    // median) is off zero and off the start.
                    body_init: Some(crate::observation::BodyInit {
                        global_orient: [0.0; 3],
                        // Each view's own pose estimate, so that the pose prior's centre is
                        // off the start too.
                        body_pose: (0..63)
                            .map(|k| (0.02 * ((k % 7) as f64 - 3.0) - 0.05 * c as f64) as f32)
                            .collect(),
                        hand_pose: Vec::new(),
                        betas: (0..10)
                            .map(|b| (0.3 - 0.05 * b as f64 + 0.1 * c as f64) as f32)
                            .collect(),
                    }),
                };
                view_keypoints(c, &obs, [1.0, 1.0, 0.0, 0.0], 512, 288)
            })
            .collect();
        let people = vec![PersonViews {
            person_id: 1,
            views,
        }];
        let mut start = truth.clone();
        start
            .betas
            .iter_mut()
            .enumerate()
            .for_each(|(k, b)| *b = 0.1 * k as f64);
        start.transl.x += 0.02;
        // Each prior, and the squared loss and both robust kernels at a scale (2.5 pixels
        // of the 250-pixel box) that puts most keypoints' errors (up to 6 pixels) in their
        // robust range: g is half the robust objective's gradient.
        for shape_prior in [
            ShapePrior::Zero,
            ShapePrior::BodyInitShape,
            ShapePrior::BodyInit,
        ] {
            for kernel in [
                HumanKernel::Squared,
                HumanKernel::GemanMcClure { scale: 0.01 },
                HumanKernel::Huber { scale: 0.01 },
            ] {
                check_gradient(
                    &model,
                    &people,
                    &start,
                    &cameras,
                    alpha,
                    shape_prior,
                    kernel,
                );
            }
        }
    }

    /// person_system's gradient (body and α) against central differences of human_objective.
    fn check_gradient(
        model: &BodyModel,
        people: &[PersonViews],
        start: &BodyParams,
        cameras: &[MetricCamera],
        alpha: f64,
        shape_prior: ShapePrior,
        kernel: HumanKernel,
    ) {
        let centre = shape_centre(&people[0], shape_prior, start.betas.len());
        if shape_prior != ShapePrior::Zero {
            assert!(centre.iter().any(|c| c.abs() > 0.1), "centre {centre:?}");
        }
        // The pose prior is in the objective (and so in the gradient) with BodyInit alone.
        let pose_prior = pose_prior_sum(start, pose_centre(&people[0], shape_prior).as_deref());
        assert_eq!(pose_prior > 1e-3, shape_prior == ShapePrior::BodyInit);
        let options = BodyFitOptions {
            params: BodyParamSet::ALL,
            all_keypoints: true,
            shape_prior,
            kernel,
            ..BodyFitOptions::default()
        };
        let count = start.betas.len();
        let prior_scale = options.weight * crate::solver::humans::SHAPE_PRIOR_WEIGHT / count as f64;
        let sys = person_system(
            model,
            &people[0],
            start,
            cameras,
            alpha,
            &options,
            prior_scale,
            true,
        )
        .unwrap();
        let h = 1e-6;
        let cost = |p: &BodyParams, a: f64| {
            human_objective(model, people, std::slice::from_ref(p), cameras, a, &options).unwrap()
        };
        let mut worst: f64 = 0.0;
        // Entries far below the gradient's size are compared at the gradient's scale.
        let floor = 1e-3 * sys.g.amax();
        for k in 0..sys.g.len() {
            let mut e = DVector::zeros(sys.g.len());
            e[k] = h;
            let fd = (cost(&apply(start, &options.params, &e), alpha)
                - cost(&apply(start, &options.params, &(-&e)), alpha))
                / (2.0 * h)
                / 2.0;
            let err = (fd - sys.g[k]).abs() / sys.g[k].abs().max(fd.abs()).max(floor);
            worst = worst.max(err);
            assert!(
                err < 1e-5,
                "{shape_prior:?}, {kernel}, parameter {k}: analytic {} vs fd {fd}",
                sys.g[k]
            );
        }
        let fd = (cost(start, alpha + h) - cost(start, alpha - h)) / (2.0 * h) / 2.0;
        assert!(
            (fd - sys.g_alpha).abs() / fd.abs().max(1e-6) < 1e-5,
            "{shape_prior:?}, {kernel}, α: {} vs {fd}",
            sys.g_alpha
        );
        assert!(worst > 0.0);
    }
}
