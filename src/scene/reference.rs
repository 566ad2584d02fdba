//! The reference solver of L_Places: DUSt3R's global alignment as released — Adam
//! (β = 0.9, 0.9) on its parametrisation (log-depths; camera-to-world and pair poses as
//! normalised XYZW quaternions with `signed_expm1` translations; focal = exp(φ/20); pair
//! log-scales normalised to a geometric mean of `BASE_PAIR_SCALE`), learning rate linear from
//! `lr` to `lr_min`, every pixel, a fixed number of iterations. The faithful baseline.

use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

use super::problem::{to_f64, SceneProblem, SceneState, BASE_PAIR_SCALE};
use crate::geometry::{Se3, Sim3, So3};
use crate::parallel::chunked_reduce_mut;

/// Pixels per parallel chunk of the gradient: fixed, so the sums' grouping (and so their bits)
/// does not depend on the thread count or on scheduling.
const CHUNK: usize = 4096;

/// Options of the reference solver (DUSt3R's defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceOptions {
    /// Adam iterations (DUSt3R: 300).
    pub iterations: usize,
    /// Initial learning rate, decayed linearly to `lr_min` (DUSt3R: 0.01).
    pub lr: f64,
    /// Final learning rate (DUSt3R: 1e-6).
    pub lr_min: f64,
}

impl Default for ReferenceOptions {
    fn default() -> Self {
        Self {
            iterations: 300,
            lr: 0.01,
            lr_min: 1e-6,
        }
    }
}

/// DUSt3R's `focal_break`: focal = exp(φ / FOCAL_BREAK).
pub(crate) const FOCAL_BREAK: f64 = 20.0;
const BETA1: f64 = 0.9;
const BETA2: f64 = 0.9;
const ADAM_EPS: f64 = 1e-8;

/// Adam as PyTorch implements it (bias-corrected moments, `eps` outside the square root), with
/// the releases' β = (0.9, 0.9), over a flat parameter vector. One instance is one
/// `torch.optim.Adam`: HSfM's release builds a new one at every stage, so moments and the
/// bias correction restart there. Entries whose gradient is zero from the instance's first
/// step on never move (their moments stay zero), which is how a stage leaves out parameters.
#[derive(Debug, Clone)]
pub(crate) struct Adam {
    m: Vec<f64>,
    v: Vec<f64>,
    steps: i32,
}

impl Adam {
    pub(crate) fn new(len: usize) -> Self {
        Self {
            m: vec![0.0; len],
            v: vec![0.0; len],
            steps: 0,
        }
    }

    /// One step of learning rate `lr`: x ← x − lr · m̂ / (√v̂ + ε).
    pub(crate) fn step(&mut self, x: &mut [f64], grad: &[f64], lr: f64) {
        self.steps += 1;
        let (c1, c2) = (1.0 - BETA1.powi(self.steps), 1.0 - BETA2.powi(self.steps));
        for (k, (x, &g)) in x.iter_mut().zip(grad).enumerate() {
            self.m[k] = BETA1 * self.m[k] + (1.0 - BETA1) * g;
            self.v[k] = BETA2 * self.v[k] + (1.0 - BETA2) * g * g;
            *x -= lr * (self.m[k] / c1) / ((self.v[k] / c2).sqrt() + ADAM_EPS);
        }
    }
}

/// DUSt3R's linear learning-rate schedule at progress t ∈ [0, 1].
pub(crate) fn linear_schedule(t: f64, lr_start: f64, lr_end: f64) -> f64 {
    lr_start + (lr_end - lr_start) * t
}

fn signed_expm1(x: f64) -> f64 {
    x.signum() * x.abs().exp_m1()
}

fn signed_log1p(x: f64) -> f64 {
    x.signum() * x.abs().ln_1p()
}

/// The parameter vector in DUSt3R's layout, one block after another.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Params {
    /// Per view: log-depth per pixel.
    pub log_depth: Vec<Vec<f64>>,
    /// Per view: quaternion (x, y, z, w), translation parameter τ, focal parameter φ.
    pub view_q: Vec<[f64; 4]>,
    pub view_tau: Vec<[f64; 3]>,
    pub view_phi: Vec<f64>,
    /// Per pair: quaternion, τ, log-scale.
    pub pair_q: Vec<[f64; 4]>,
    pub pair_tau: Vec<[f64; 3]>,
    pub pair_s: Vec<f64>,
    /// Camera translations are parametrised in units of 1/`translation_unit` of the scene:
    /// t = signed_expm1(τ) / unit. DUSt3R's alignment uses 1; HSfM's release runs stages 2–3
    /// on the scene made metric, i.e. the unit is α (a constant change of variables: the
    /// objective is unchanged, Adam's steps on the translations are not). Not a parameter.
    pub translation_unit: f64,
}

fn rotation_of(q: &[f64; 4]) -> So3 {
    So3::from_quaternion_xyzw(*q).unwrap_or_default()
}

impl Params {
    pub fn from_state(state: &SceneState) -> Self {
        Self::from_state_in(state, 1.0)
    }

    /// [`Params::from_state`] with camera translations in units of 1/`translation_unit`.
    pub fn from_state_in(state: &SceneState, translation_unit: f64) -> Self {
        Self {
            translation_unit,
            log_depth: state
                .depth
                .iter()
                .map(|d| d.iter().map(|x| x.max(1e-12).ln()).collect())
                .collect(),
            view_q: state
                .world_from_camera
                .iter()
                .map(|c| c.rotation.to_quaternion_xyzw())
                .collect(),
            view_tau: state
                .world_from_camera
                .iter()
                .map(|c| (translation_unit * c.translation).map(signed_log1p).into())
                .collect(),
            view_phi: state.focal.iter().map(|f| FOCAL_BREAK * f.ln()).collect(),
            pair_q: state
                .world_from_pair
                .iter()
                .map(|t| t.rotation.to_quaternion_xyzw())
                .collect(),
            pair_tau: state
                .world_from_pair
                .iter()
                .map(|t| (t.translation / t.scale).map(signed_log1p).into())
                .collect(),
            pair_s: state.world_from_pair.iter().map(|t| t.scale.ln()).collect(),
        }
    }

    pub fn pair_scales(&self) -> Vec<f64> {
        let mean = self.pair_s.iter().sum::<f64>() / self.pair_s.len().max(1) as f64;
        self.pair_s
            .iter()
            .map(|s| BASE_PAIR_SCALE * (s - mean).exp())
            .collect()
    }

    /// Each view's `world_from_camera` (without building the depth maps).
    pub fn world_from_camera(&self) -> Vec<Se3> {
        self.view_q
            .iter()
            .zip(&self.view_tau)
            .map(|(q, tau)| {
                Se3::new(
                    rotation_of(q),
                    Vector3::from(*tau).map(signed_expm1) / self.translation_unit,
                )
            })
            .collect()
    }

    /// Each view's focal.
    pub fn focals(&self) -> Vec<f64> {
        self.view_phi
            .iter()
            .map(|phi| (phi / FOCAL_BREAK).exp())
            .collect()
    }

    pub fn to_state(&self) -> SceneState {
        let sigma = self.pair_scales();
        SceneState {
            world_from_camera: self.world_from_camera(),
            focal: self.focals(),
            depth: self
                .log_depth
                .iter()
                .map(|d| d.iter().map(|x| x.exp()).collect())
                .collect(),
            world_from_pair: self
                .pair_q
                .iter()
                .zip(&self.pair_tau)
                .zip(&sigma)
                .map(|((q, tau), &s)| {
                    Sim3::new(s, rotation_of(q), s * Vector3::from(*tau).map(signed_expm1))
                })
                .collect(),
        }
    }

    pub(crate) fn flat_len(&self) -> usize {
        self.log_depth.iter().map(Vec::len).sum::<usize>()
            + 8 * self.view_q.len()
            + 8 * self.pair_q.len()
    }

    /// Visits every parameter in the flat layout's order with its flat index.
    pub(crate) fn visit_mut(&mut self, mut f: impl FnMut(usize, &mut f64)) {
        let mut k = 0;
        let mut each = |x: &mut f64| {
            f(k, x);
            k += 1;
        };
        self.log_depth.iter_mut().flatten().for_each(&mut each);
        self.view_q.iter_mut().flatten().for_each(&mut each);
        self.view_tau.iter_mut().flatten().for_each(&mut each);
        self.view_phi.iter_mut().for_each(&mut each);
        self.pair_q.iter_mut().flatten().for_each(&mut each);
        self.pair_tau.iter_mut().flatten().for_each(&mut each);
        self.pair_s.iter_mut().for_each(&mut each);
    }

    /// Every entry times `factor` (a gradient of `factor` times the objective).
    pub(crate) fn scaled(mut self, factor: f64) -> Self {
        self.visit_mut(|_, x| *x *= factor);
        self
    }

    pub(crate) fn zeros_like(&self) -> Self {
        let mut z = self.clone();
        z.visit_mut(|_, x| *x = 0.0);
        z
    }

    /// The parameters as one flat vector (the order of [`Params::visit_mut`]).
    pub(crate) fn to_flat(&self) -> Vec<f64> {
        let mut flat = Vec::with_capacity(self.flat_len());
        flat.extend(self.log_depth.iter().flatten());
        flat.extend(self.view_q.iter().flatten());
        flat.extend(self.view_tau.iter().flatten());
        flat.extend(&self.view_phi);
        flat.extend(self.pair_q.iter().flatten());
        flat.extend(self.pair_tau.iter().flatten());
        flat.extend(&self.pair_s);
        flat
    }

    /// Sets the parameters from a flat vector of [`Params::flat_len`] values.
    pub(crate) fn set_flat(&mut self, flat: &[f64]) {
        self.visit_mut(|k, x| *x = flat[k]);
    }
}

/// ∂R/∂q̂ for a unit quaternion (x, y, z, w), contracted with G: Σ_ab G_ab ∂R_ab/∂q̂_k.
pub(crate) fn quaternion_gradient(q: &[f64; 4], g: &Matrix3<f64>) -> [f64; 4] {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let [x, y, z, w] = q.map(|c| c / n);
    #[rustfmt::skip]
    let d = [
        Matrix3::new(0.0, 2.0 * y, 2.0 * z, 2.0 * y, -4.0 * x, -2.0 * w, 2.0 * z, 2.0 * w, -4.0 * x),
        Matrix3::new(-4.0 * y, 2.0 * x, 2.0 * w, 2.0 * x, 0.0, 2.0 * z, -2.0 * w, 2.0 * z, -4.0 * y),
        Matrix3::new(-4.0 * z, -2.0 * w, 2.0 * x, 2.0 * w, -4.0 * z, 2.0 * y, 2.0 * x, 2.0 * y, 0.0),
        Matrix3::new(0.0, -2.0 * z, 2.0 * y, 2.0 * z, 0.0, -2.0 * x, -2.0 * y, 2.0 * x, 0.0),
    ];
    let dh: [f64; 4] = std::array::from_fn(|k| d[k].component_mul(g).sum());
    // Through the normalisation q̂ = q/|q|: (I − q̂q̂ᵀ)/|q|.
    let qh = [x, y, z, w];
    let dot: f64 = dh.iter().zip(&qh).map(|(a, b)| a * b).sum();
    std::array::from_fn(|k| (dh[k] - qh[k] * dot) / n)
}

/// The objective and its gradient with respect to the parameters.
pub(crate) fn objective_and_gradient(problem: &SceneProblem, params: &Params) -> (f64, Params) {
    let state = params.to_state();
    let area = problem.area();
    let n = problem.num_pixels();
    let world: Vec<Vec<Vector3<f64>>> = (0..problem.num_cameras())
        .into_par_iter()
        .map(|v| problem.world_points(&state, v))
        .collect();
    let mut grad_world = vec![vec![Vector3::<f64>::zeros(); n]; problem.num_cameras()];
    let mut grad = params.zeros_like();
    let mut loss = 0.0;
    let sigma = params.pair_scales();
    let mut d_sigma = vec![0.0; problem.pairs.len()];
    for (e, pair) in problem.pairs.iter().enumerate() {
        let rotation = rotation_of(&params.pair_q[e]);
        let r_mat = *rotation.matrix();
        let t = Vector3::from(params.pair_tau[e]).map(signed_expm1);
        let s = sigma[e];
        let mut d_r = Matrix3::zeros();
        let mut d_t = Vector3::zeros();
        for side in 0..2 {
            let (v, pts, w) = pair.side(side);
            // Fixed chunks, merged in chunk order: the grouping of the floating-point sums
            // depends only on the pixel count, never on work stealing.
            let zero = (0.0, 0.0, Matrix3::zeros(), Vector3::zeros());
            let (l, ds, dr, dt) = chunked_reduce_mut(
                &mut grad_world[v],
                CHUNK,
                |start, gs_chunk| {
                    let mut acc = zero;
                    for (k, gs) in gs_chunk.iter_mut().enumerate() {
                        let px = start + k;
                        let w = w[px];
                        if w > 0.0 {
                            let x = to_f64(&pts[px]);
                            let q = r_mat * x + t;
                            let r = world[v][px] - s * q;
                            let norm = r.norm();
                            acc.0 += w as f64 * norm;
                            if norm > 0.0 {
                                let g = (w as f64 / (norm * area)) * r;
                                *gs += g;
                                acc.1 -= g.dot(&q);
                                acc.2 -= s * g * x.transpose();
                                acc.3 -= s * g;
                            }
                        }
                    }
                    acc
                },
                |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2, a.3 + b.3),
            )
            .unwrap_or(zero);
            loss += l;
            d_sigma[e] += ds;
            d_r += dr;
            d_t += dt;
        }
        grad.pair_q[e] = quaternion_gradient(&params.pair_q[e], &d_r);
        let tau = params.pair_tau[e];
        grad.pair_tau[e] = std::array::from_fn(|k| d_t[k] * tau[k].abs().exp());
    }
    // σ_e = base·exp(s_e − mean s): ∂/∂s_k = σ_k ∂_k − (1/E) Σ_e σ_e ∂_e.
    let mean_term =
        d_sigma.iter().zip(&sigma).map(|(d, s)| d * s).sum::<f64>() / sigma.len() as f64;
    for k in 0..sigma.len() {
        grad.pair_s[k] = d_sigma[k] * sigma[k] - mean_term;
    }
    // Views: S = R (d·ray(f)) + T.
    let views: Vec<_> = (0..problem.num_cameras())
        .into_par_iter()
        .map(|v| {
            let r_mat = *state.world_from_camera[v].rotation.matrix();
            let f = state.focal[v];
            let mut d_log = vec![0.0; n];
            let zero = (Matrix3::zeros(), Vector3::zeros(), 0.0);
            let (dr, dt, df) = chunked_reduce_mut(
                &mut d_log,
                CHUNK,
                |start, dl_chunk| {
                    let mut acc = zero;
                    for (k, dl) in dl_chunk.iter_mut().enumerate() {
                        let px = start + k;
                        let gs = grad_world[v][px];
                        let d = state.depth[v][px];
                        let ray = problem.ray(px, f);
                        let world_dir = r_mat * ray;
                        *dl = gs.dot(&world_dir) * d;
                        acc.0 += gs * (d * ray).transpose();
                        acc.1 += gs;
                        acc.2 += gs.dot(&(r_mat * Vector3::new(-ray.x / f, -ray.y / f, 0.0))) * d;
                    }
                    acc
                },
                |a, b| (a.0 + b.0, a.1 + b.1, a.2 + b.2),
            )
            .unwrap_or(zero);
            (d_log, dr, dt, df)
        })
        .collect();
    for (v, (d_log, dr, dt, df)) in views.into_iter().enumerate() {
        grad.log_depth[v] = d_log;
        grad.view_q[v] = quaternion_gradient(&params.view_q[v], &dr);
        let tau = params.view_tau[v];
        grad.view_tau[v] =
            std::array::from_fn(|k| dt[k] * tau[k].abs().exp() / params.translation_unit);
        grad.view_phi[v] = df * state.focal[v] / FOCAL_BREAK;
    }
    (loss / area, grad)
}

/// What the reference solver did.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceReport {
    /// Objective before each iteration and at the end.
    pub objective_history: Vec<f64>,
}

/// Runs the release's Adam schedule from `init`; returns the final state and the objective
/// history.
pub fn align_reference(
    problem: &SceneProblem,
    init: &SceneState,
    options: &ReferenceOptions,
) -> (SceneState, ReferenceReport) {
    let mut state0 = init.clone();
    SceneProblem::normalise_gauge(&mut state0);
    let mut params = Params::from_state(&state0);
    let mut flat = params.to_flat();
    let mut adam = Adam::new(flat.len());
    let mut history = Vec::with_capacity(options.iterations + 1);
    for it in 0..options.iterations {
        let (loss, grad) = objective_and_gradient(problem, &params);
        history.push(loss);
        let t = it as f64 / options.iterations as f64;
        adam.step(
            &mut flat,
            &grad.to_flat(),
            linear_schedule(t, options.lr, options.lr_min),
        );
        params.set_flat(&flat);
    }
    let state = params.to_state();
    history.push(problem.objective(&state));
    (
        state,
        ReferenceReport {
            objective_history: history,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::super::init_mst;
    use super::super::problem::tests::exact_problem;
    use super::*;

    #[test]
    fn parametrisation_round_trips_and_matches_the_objective() {
        let (problem, truth) = exact_problem(3, 12, 8, 7, 0.05);
        let params = Params::from_state(&truth);
        let back = params.to_state();
        // The flat layout is visit_mut's order.
        let mut flat = params.zeros_like();
        flat.set_flat(&params.to_flat());
        assert_eq!(flat, params);
        let mut order = Vec::new();
        params.clone().visit_mut(|k, x| order.push((k, *x)));
        assert!(order.iter().zip(params.to_flat()).all(|(a, b)| a.1 == b));
        let (l, _) = objective_and_gradient(&problem, &params);
        assert!((l - problem.objective(&truth)).abs() < 1e-12 * l.max(1.0));
        assert!((problem.objective(&back) - l).abs() < 1e-10);
    }

    #[test]
    fn gradient_matches_central_differences() {
        let (problem, truth) = exact_problem(3, 10, 6, 8, 0.05);
        // DUSt3R's units, and translations in units of 1/7 (HSfM's metric stages).
        for unit in [1.0, 7.0] {
            let mut params = Params::from_state_in(&truth, unit);
            let back = params.to_state();
            for (a, b) in back.world_from_camera.iter().zip(&truth.world_from_camera) {
                assert!((a.translation - b.translation).norm() < 1e-12);
            }
            // Move away from the optimum so that every residual is non-zero and smooth.
            params.visit_mut(|k, x| *x += 0.01 * ((k * 7919 % 13) as f64 / 13.0 - 0.5));
            let (_, grad) = objective_and_gradient(&problem, &params);
            let analytic = grad.to_flat();
            let h = 1e-6;
            let total = params.flat_len();
            let depth_len: usize = params.log_depth.iter().map(Vec::len).sum();
            let views = depth_len..depth_len + 8 * params.view_q.len();
            let mut checked = 0;
            for k in (0..total).step_by(7).chain(views).chain(total - 24..total) {
                let eval = |delta: f64| {
                    let mut p = params.clone();
                    p.visit_mut(|i, x| {
                        if i == k {
                            *x += delta
                        }
                    });
                    objective_and_gradient(&problem, &p).0
                };
                let fd = (eval(h) - eval(-h)) / (2.0 * h);
                let scale = analytic[k].abs().max(fd.abs()).max(1e-4);
                assert!(
                    (fd - analytic[k]).abs() / scale < 1e-5,
                    "unit {unit}, parameter {k}: analytic {} vs fd {fd}",
                    analytic[k]
                );
                checked += 1;
            }
            assert!(checked > 40);
        }
    }

    #[test]
    fn adam_reduces_the_objective() {
        let (problem, _) = exact_problem(3, 24, 16, 9, 0.03);
        let init = init_mst(&problem).unwrap();
        let (_, report) = align_reference(
            &problem,
            &init,
            &ReferenceOptions {
                iterations: 60,
                ..Default::default()
            },
        );
        let h = &report.objective_history;
        assert!(h.last().unwrap() < &h[0], "{h:?}");
    }

    /// The reference solver is bitwise reproducible (issue 5's determinism): its per-pixel
    /// sums run in fixed chunks, so 1, 2 and 3 threads give the same gradient and the same
    /// Adam trajectory. Rayon's `fold`/`reduce` grouped them by work stealing, and two runs of
    /// one binary differed in the eighth digit of W-MPJPE.
    #[test]
    fn the_gradient_and_the_solve_have_the_same_bits_on_any_thread_count() {
        // 9216 pixels per view: three chunks.
        let (problem, truth) = exact_problem(3, 128, 72, 5, 0.05);
        assert!(problem.num_pixels() > 2 * CHUNK);
        let mut params = Params::from_state(&truth);
        params.visit_mut(|k, x| *x += 0.01 * ((k * 7919 % 13) as f64 / 13.0 - 0.5));
        let init = params.to_state();
        let on = |threads: usize| {
            crate::parallel::on_threads(threads, || {
                let (l, grad) = objective_and_gradient(&problem, &params);
                let (state, report) = align_reference(
                    &problem,
                    &init,
                    &ReferenceOptions {
                        iterations: 5,
                        ..Default::default()
                    },
                );
                (l.to_bits(), grad.to_flat(), state, report)
            })
        };
        let one = on(1);
        for threads in [2, 3, 2, 3] {
            let other = on(threads);
            assert_eq!(one.0, other.0, "{threads} threads: objective");
            let same = one
                .1
                .iter()
                .zip(&other.1)
                .all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(same, "{threads} threads: gradient");
            assert_eq!(one.2, other.2, "{threads} threads: solved state");
            assert_eq!(one.3, other.3, "{threads} threads: report");
        }
    }
}
