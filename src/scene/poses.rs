//! The pose block of the fast solver: every camera (rotation, centre, focal, a depth-map
//! scale) and every pair similarity at once, on the IRLS surrogate with the depths held. With
//! the per-pixel depths and weights fixed, the surrogate Σ ω ‖R_v κ_v (g_v (d a, d b, 0) +
//! (0, 0, d)) + C_v − σ_e (R_e X + T_e)‖² of one pair side depends on the parameters only
//! through the 7×7 moments of u = (d a, d b, d, X, 1); so the block is a small least-squares
//! problem, solved by Levenberg–Marquardt with the pairs eliminated by a Schur complement and
//! the gauge Σ_e log σ_e = E log(base) as an exact linear constraint.

use nalgebra::{DMatrix, DVector, SMatrix, SVector, Vector3};

use crate::geometry::So3;

pub(crate) type Matrix3x7 = SMatrix<f64, 3, 7>;
type Matrix6 = SMatrix<f64, 6, 6>;
type Vector6 = SVector<f64, 6>;

/// A view's log(1/f) coordinate among its 8 step coordinates (rotation 3, centre 3, log depth
/// scale, log(1/f); [`apply_view`]).
pub(crate) const FOCAL_COORDINATE: usize = 7;

/// Per view: rotation (world from camera), centre, log depth scale, log(1/f).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ViewParams {
    pub rotation: So3,
    pub centre: Vector3<f64>,
    pub log_kappa: f64,
    pub log_g: f64,
}

/// Per pair: y = σ (R X + T), σ = exp(s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PairParams {
    pub rotation: So3,
    pub t: Vector3<f64>,
    pub s: f64,
}

/// The block parameters of a scene state (depth scales start at 1).
pub(crate) fn params_of(state: &crate::scene::SceneState) -> (Vec<ViewParams>, Vec<PairParams>) {
    let views = state
        .world_from_camera
        .iter()
        .zip(&state.focal)
        .map(|(c, f)| ViewParams {
            rotation: c.rotation,
            centre: c.translation,
            log_kappa: 0.0,
            log_g: -f.ln(),
        })
        .collect();
    let pairs = state
        .world_from_pair
        .iter()
        .map(|t| PairParams {
            rotation: t.rotation,
            t: t.translation / t.scale,
            s: t.scale.ln(),
        })
        .collect();
    (views, pairs)
}

/// Writes block parameters back into a scene state (the depth maps take their scales).
pub(crate) fn write_back(
    state: &mut crate::scene::SceneState,
    views: &[ViewParams],
    pairs: &[PairParams],
) {
    for (v, p) in views.iter().enumerate() {
        state.world_from_camera[v] = crate::geometry::Se3::new(p.rotation, p.centre);
        state.focal[v] = (-p.log_g).exp();
        let kappa = p.log_kappa.exp();
        state.depth[v].iter_mut().for_each(|d| *d *= kappa);
    }
    for (e, p) in pairs.iter().enumerate() {
        let sigma = p.s.exp();
        state.world_from_pair[e] = crate::geometry::Sim3::new(sigma, p.rotation, sigma * p.t);
    }
}

/// One pair side's weighted moments, factorised: Σ_px ω [u;1][u;1]ᵀ = F Fᵀ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SideMoments {
    pub factor: SMatrix<f64, 7, 7>,
}

impl SideMoments {
    /// From the weight total, the weighted mean of u and the centred scatter.
    pub fn new(weight: f64, mean: Vector6, scatter: Matrix6) -> Self {
        let eig = scatter.symmetric_eigen();
        let mut factor = SMatrix::<f64, 7, 7>::zeros();
        for k in 0..6 {
            let s = eig.eigenvalues[k].max(0.0).sqrt();
            for r in 0..6 {
                factor[(r, k)] = eig.eigenvectors[(r, k)] * s;
            }
        }
        let sw = weight.max(0.0).sqrt();
        for r in 0..6 {
            factor[(r, 6)] = sw * mean[r];
        }
        factor[(6, 6)] = sw;
        Self { factor }
    }
}

/// Accumulates the moments of one pair side (the upper triangle only: this is the solver's
/// innermost loop).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct MomentAccumulator {
    origin: [f64; 6],
    weight: f64,
    sum: [f64; 6],
    outer: [f64; 21],
}

impl MomentAccumulator {
    pub fn new(origin: Vector6) -> Self {
        Self {
            origin: std::array::from_fn(|k| origin[k]),
            weight: 0.0,
            sum: [0.0; 6],
            outer: [0.0; 21],
        }
    }

    #[inline]
    pub fn add(&mut self, u: &[f64; 6], w: f64) {
        let d: [f64; 6] = std::array::from_fn(|k| u[k] - self.origin[k]);
        self.weight += w;
        let mut k = 0;
        for r in 0..6 {
            let wd = w * d[r];
            self.sum[r] += wd;
            for dc in &d[r..] {
                self.outer[k] += wd * dc;
                k += 1;
            }
        }
    }

    pub fn merge(mut self, other: &Self) -> Self {
        self.weight += other.weight;
        for k in 0..6 {
            self.sum[k] += other.sum[k];
        }
        for k in 0..21 {
            self.outer[k] += other.outer[k];
        }
        self
    }

    pub fn finish(&self) -> SideMoments {
        if self.weight <= 0.0 {
            return SideMoments::new(0.0, Vector6::zeros(), Matrix6::zeros());
        }
        let mut outer = Matrix6::zeros();
        let mut k = 0;
        for r in 0..6 {
            for c in r..6 {
                outer[(r, c)] = self.outer[k];
                outer[(c, r)] = self.outer[k];
                k += 1;
            }
        }
        let mean_d = Vector6::from_fn(|k, _| self.sum[k] / self.weight);
        let scatter = outer - self.weight * mean_d * mean_d.transpose();
        SideMoments::new(
            self.weight,
            mean_d + Vector6::from_fn(|k, _| self.origin[k]),
            scatter,
        )
    }
}

/// The residual map r = M [u; 1] of one pair side.
pub(crate) fn block_matrix(view: &ViewParams, pair: &PairParams) -> Matrix3x7 {
    let a = view.rotation.matrix();
    let kappa = view.log_kappa.exp();
    let g = view.log_g.exp();
    let b = pair.rotation.matrix();
    let sigma = pair.s.exp();
    let mut m = Matrix3x7::zeros();
    m.set_column(0, &(kappa * g * a.column(0)));
    m.set_column(1, &(kappa * g * a.column(1)));
    m.set_column(2, &(kappa * a.column(2)));
    for k in 0..3 {
        m.set_column(3 + k, &(-sigma * b.column(k)));
    }
    m.set_column(6, &(view.centre - sigma * pair.t));
    m
}

/// ∂M/∂θ for the 8 view parameters (δ, C, log κ, log g) and the 7 pair parameters (δ, T, s).
fn block_derivatives(view: &ViewParams, pair: &PairParams) -> ([Matrix3x7; 8], [Matrix3x7; 7]) {
    let a = view.rotation.matrix();
    let kappa = view.log_kappa.exp();
    let g = view.log_g.exp();
    let b = pair.rotation.matrix();
    let sigma = pair.s.exp();
    let factors = [kappa * g, kappa * g, kappa];
    let mut dv = [Matrix3x7::zeros(); 8];
    let mut dp = [Matrix3x7::zeros(); 7];
    for k in 0..3 {
        let ek = Vector3::ith(k, 1.0);
        for (i, &f) in factors.iter().enumerate() {
            // A exp(δ) e_i ≈ A e_i + A (δ × e_i) = A e_i − A (e_i × δ): ∂/∂δ_k = −A (e_i × e_k).
            let ei = Vector3::ith(i, 1.0);
            dv[k].set_column(i, &(-f * a * ei.cross(&ek)));
            dp[k].set_column(3 + i, &(sigma * b * ei.cross(&ek)));
        }
        dv[3 + k][(k, 6)] = 1.0;
        dp[3 + k][(k, 6)] = -sigma;
    }
    let m = block_matrix(view, pair);
    for i in 0..3 {
        dv[6].set_column(i, &m.column(i));
    }
    for i in 0..2 {
        dv[7].set_column(i, &m.column(i));
    }
    for i in 3..6 {
        dp[6].set_column(i, &m.column(i));
    }
    dp[6].set_column(6, &(-sigma * pair.t));
    (dv, dp)
}

/// The surrogate of one side: ‖M F‖².
pub(crate) fn side_cost(view: &ViewParams, pair: &PairParams, moments: &SideMoments) -> f64 {
    (block_matrix(view, pair) * moments.factor).norm_squared()
}

/// A pair e = (i, j) with its two sides' moments.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PairBlock {
    pub i: usize,
    pub j: usize,
    pub sides: [SideMoments; 2],
}

pub(crate) fn total_cost(views: &[ViewParams], pairs: &[PairParams], blocks: &[PairBlock]) -> f64 {
    blocks
        .iter()
        .zip(pairs)
        .map(|(b, p)| {
            side_cost(&views[b.i], p, &b.sides[0]) + side_cost(&views[b.j], p, &b.sides[1])
        })
        .sum()
}

pub(crate) fn apply_view(v: &ViewParams, d: &[f64]) -> ViewParams {
    ViewParams {
        rotation: v
            .rotation
            .compose(&So3::exp(&Vector3::new(d[0], d[1], d[2]))),
        centre: v.centre + Vector3::new(d[3], d[4], d[5]),
        log_kappa: v.log_kappa + d[6],
        log_g: v.log_g + d[FOCAL_COORDINATE],
    }
}

fn apply_pair(p: &PairParams, d: &[f64]) -> PairParams {
    PairParams {
        rotation: p
            .rotation
            .compose(&So3::exp(&Vector3::new(d[0], d[1], d[2]))),
        t: p.t + Vector3::new(d[3], d[4], d[5]),
        s: p.s + d[6],
    }
}

/// One pair's linearised surrogate: H_pp (7×7), g_p, and its coupling H_pv with each side's view.
pub(crate) struct PairTerms {
    h_pp: SMatrix<f64, 7, 7>,
    g_p: SVector<f64, 7>,
    h_pv: [SMatrix<f64, 7, 8>; 2],
}

/// The unit vector of the log-scale s among a pair's 7 parameters (the gauge constraint's row).
fn gauge_row() -> SVector<f64, 7> {
    SVector::<f64, 7>::from_fn(|k, _| if k == 6 { 1.0 } else { 0.0 })
}

/// Linearises `weight` · Σ ‖M F‖² at (views, pairs): adds each view's own block into `h` and `g`
/// (rows 8v..8v+8) and returns every pair's terms for [`eliminate_pairs`].
pub(crate) fn linearise_pairs(
    views: &[ViewParams],
    pairs: &[PairParams],
    blocks: &[PairBlock],
    weight: f64,
    h: &mut DMatrix<f64>,
    g: &mut DVector<f64>,
) -> Vec<PairTerms> {
    blocks
        .iter()
        .zip(pairs)
        .map(|(b, p)| {
            let mut t = PairTerms {
                h_pp: SMatrix::zeros(),
                g_p: SVector::zeros(),
                h_pv: [SMatrix::zeros(); 2],
            };
            for (side, (v, moments)) in [b.i, b.j].into_iter().zip(&b.sides).enumerate() {
                let f = &moments.factor;
                let r = block_matrix(&views[v], p) * f;
                let (dv, dp) = block_derivatives(&views[v], p);
                let jv: [SMatrix<f64, 3, 7>; 8] = std::array::from_fn(|k| dv[k] * f);
                let jp: [SMatrix<f64, 3, 7>; 7] = std::array::from_fn(|k| dp[k] * f);
                for a in 0..7 {
                    t.g_p[a] += weight * jp[a].dot(&r);
                    for c in 0..7 {
                        t.h_pp[(a, c)] += weight * jp[a].dot(&jp[c]);
                    }
                    for (c, jvc) in jv.iter().enumerate() {
                        t.h_pv[side][(a, c)] += weight * jp[a].dot(jvc);
                    }
                }
                for a in 0..8 {
                    g[8 * v + a] += weight * jv[a].dot(&r);
                    for c in 0..8 {
                        h[(8 * v + a, 8 * v + c)] += weight * jv[a].dot(&jv[c]);
                    }
                }
            }
            t
        })
        .collect()
}

/// Eliminates the pairs, damped by Marquardt's λ, from the system over the views (rows
/// 0..8·n_views) with the gauge multiplier μ at row `gauge`: Δp = H_pp⁻¹ (−g_p − Σ_side H_pv Δv
/// − e_s μ). Returns the damped inverses for [`step_pairs`]; `None` if a pair block is singular.
pub(crate) fn eliminate_pairs(
    terms: &[PairTerms],
    blocks: &[PairBlock],
    lambda: f64,
    reduced: &mut DMatrix<f64>,
    rhs: &mut DVector<f64>,
    gauge: usize,
) -> Option<Vec<SMatrix<f64, 7, 7>>> {
    let e_s = gauge_row();
    let mut inverses = Vec::with_capacity(terms.len());
    for (b, t) in blocks.iter().zip(terms) {
        let mut damped = t.h_pp;
        for k in 0..7 {
            damped[(k, k)] += lambda * t.h_pp[(k, k)].max(1e-12);
        }
        let inv = damped.try_inverse()?;
        let views_of = [b.i, b.j];
        for (sa, &va) in views_of.iter().enumerate() {
            let left = t.h_pv[sa].transpose() * inv; // 8 × 7
            for (sb, &vb) in views_of.iter().enumerate() {
                let block = left * t.h_pv[sb];
                for a in 0..8 {
                    for c in 0..8 {
                        reduced[(8 * va + a, 8 * vb + c)] -= block[(a, c)];
                    }
                }
            }
            let coupling = left * e_s;
            let shift = left * t.g_p;
            for a in 0..8 {
                reduced[(8 * va + a, gauge)] -= coupling[a];
                reduced[(gauge, 8 * va + a)] -= coupling[a];
                rhs[8 * va + a] += shift[a];
            }
        }
        reduced[(gauge, gauge)] -= (e_s.transpose() * inv * e_s)[(0, 0)];
        rhs[gauge] += (e_s.transpose() * inv * t.g_p)[(0, 0)];
        inverses.push(inv);
    }
    Some(inverses)
}

/// The pairs after the step: back-substitution of the views' Δv and the multiplier μ.
pub(crate) fn step_pairs(
    terms: &[PairTerms],
    inverses: &[SMatrix<f64, 7, 7>],
    blocks: &[PairBlock],
    pairs: &[PairParams],
    dv: &DVector<f64>,
    mu: f64,
    step: f64,
) -> Vec<PairParams> {
    let e_s = gauge_row();
    blocks
        .iter()
        .zip(terms)
        .zip(inverses)
        .zip(pairs)
        .map(|(((b, t), inv), p)| {
            let dvi = SVector::<f64, 8>::from_column_slice(dv.rows(8 * b.i, 8).as_slice());
            let dvj = SVector::<f64, 8>::from_column_slice(dv.rows(8 * b.j, 8).as_slice());
            let dp = step * (inv * (-t.g_p - t.h_pv[0] * dvi - t.h_pv[1] * dvj - e_s * mu));
            apply_pair(p, dp.as_slice())
        })
        .collect()
}

/// Minimises Σ ‖M F‖² over views and pairs subject to Σ s_e = `sum_s` by LM; returns the
/// number of accepted steps.
pub(crate) fn solve_pose_block(
    views: &mut [ViewParams],
    pairs: &mut [PairParams],
    blocks: &[PairBlock],
    sum_s: f64,
    max_iterations: usize,
) -> usize {
    let nv = views.len();
    let dim_v = 8 * nv;
    let mut lambda = 1e-6;
    let mut cost = total_cost(views, pairs, blocks);
    let mut accepted = 0;
    for _ in 0..max_iterations {
        let mut h_vv = DMatrix::<f64>::zeros(dim_v, dim_v);
        let mut g_v = DVector::<f64>::zeros(dim_v);
        let terms = linearise_pairs(views, pairs, blocks, 1.0, &mut h_vv, &mut g_v);
        // Damping (Marquardt: scaled by the diagonal), then the Schur complement over pairs
        // with the gauge multiplier μ as one extra unknown.
        let mut reduced = DMatrix::<f64>::zeros(dim_v + 1, dim_v + 1);
        let mut rhs = DVector::<f64>::zeros(dim_v + 1);
        for a in 0..dim_v {
            for c in 0..dim_v {
                reduced[(a, c)] = h_vv[(a, c)];
            }
            reduced[(a, a)] += lambda * h_vv[(a, a)].max(1e-12);
            rhs[a] = -g_v[a];
        }
        let current_sum: f64 = pairs.iter().map(|p| p.s).sum();
        rhs[dim_v] = sum_s - current_sum;
        let Some(inverses) = eliminate_pairs(&terms, blocks, lambda, &mut reduced, &mut rhs, dim_v)
        else {
            return accepted;
        };
        // The world's rotation and position are free: a tiny ridge keeps the system regular.
        for a in 0..dim_v {
            reduced[(a, a)] += 1e-12;
        }
        let Some(solution) = reduced.clone().lu().solve(&rhs) else {
            lambda *= 10.0;
            continue;
        };
        let dv = solution.rows(0, dim_v).into_owned();
        let new_views: Vec<ViewParams> = (0..nv)
            .map(|v| apply_view(&views[v], dv.rows(8 * v, 8).as_slice()))
            .collect();
        let new_pairs = step_pairs(&terms, &inverses, blocks, pairs, &dv, solution[dim_v], 1.0);
        let new_cost = total_cost(&new_views, &new_pairs, blocks);
        if new_cost.is_finite() && new_cost <= cost {
            let gain = cost - new_cost;
            views.copy_from_slice(&new_views);
            pairs.copy_from_slice(&new_pairs);
            accepted += 1;
            lambda = (lambda * 0.3).max(1e-12);
            let converged = gain <= 1e-12 * cost;
            cost = new_cost;
            if converged {
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e8 {
                break;
            }
        }
    }
    accepted
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    fn random_view(rng: &mut StdRng) -> ViewParams {
        ViewParams {
            rotation: So3::exp(&Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            )),
            centre: Vector3::new(
                rng.random_range(-2.0..2.0),
                rng.random_range(-2.0..2.0),
                rng.random_range(-2.0..2.0),
            ),
            log_kappa: rng.random_range(-0.3..0.3),
            log_g: rng.random_range(-7.0..-5.0),
        }
    }

    fn random_pair(rng: &mut StdRng) -> PairParams {
        PairParams {
            rotation: So3::exp(&Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            )),
            t: Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            ),
            s: rng.random_range(-1.0..1.0),
        }
    }

    #[test]
    fn block_derivatives_match_central_differences() {
        let mut rng = StdRng::seed_from_u64(40);
        let view = random_view(&mut rng);
        let pair = random_pair(&mut rng);
        let (dv, dp) = block_derivatives(&view, &pair);
        let h = 1e-6;
        for k in 0..8 {
            let mut d = [0.0; 8];
            d[k] = h;
            let plus = block_matrix(&apply_view(&view, &d), &pair);
            d[k] = -h;
            let minus = block_matrix(&apply_view(&view, &d), &pair);
            let fd = (plus - minus) / (2.0 * h);
            assert!(
                (fd - dv[k]).norm() < 1e-6 * dv[k].norm().max(1.0),
                "view parameter {k}"
            );
        }
        for k in 0..7 {
            let mut d = [0.0; 7];
            d[k] = h;
            let plus = block_matrix(&view, &apply_pair(&pair, &d));
            d[k] = -h;
            let minus = block_matrix(&view, &apply_pair(&pair, &d));
            let fd = (plus - minus) / (2.0 * h);
            assert!(
                (fd - dp[k]).norm() < 1e-6 * dp[k].norm().max(1.0),
                "pair parameter {k}"
            );
        }
    }

    #[test]
    fn moments_reproduce_the_direct_sum() {
        let mut rng = StdRng::seed_from_u64(41);
        let view = random_view(&mut rng);
        let pair = random_pair(&mut rng);
        let us: Vec<(Vector6, f64)> = (0..200)
            .map(|_| {
                (
                    Vector6::from_fn(|_, _| rng.random_range(-100.0..100.0)),
                    rng.random_range(0.1..2.0),
                )
            })
            .collect();
        let mut acc = MomentAccumulator::new(us[0].0);
        for (u, w) in &us {
            acc.add(&std::array::from_fn(|k| u[k]), *w);
        }
        let m = block_matrix(&view, &pair);
        let direct: f64 = us
            .iter()
            .map(|(u, w)| w * (m.fixed_columns::<6>(0) * u + m.column(6)).norm_squared())
            .sum();
        let via = side_cost(&view, &pair, &acc.finish());
        assert!((direct - via).abs() < 1e-9 * direct, "{direct} vs {via}");
    }

    #[test]
    fn pose_block_keeps_the_gauge_and_lowers_the_cost() {
        // Two views, two pairs (both directions), moments from random consistent-ish points.
        let mut rng = StdRng::seed_from_u64(42);
        let mut views = vec![random_view(&mut rng), random_view(&mut rng)];
        let mut pairs = vec![random_pair(&mut rng), random_pair(&mut rng)];
        let side = |rng: &mut StdRng| {
            let mut acc = MomentAccumulator::new(Vector6::zeros());
            for _ in 0..100 {
                let d = rng.random_range(2.0..4.0);
                let (a, b) = (
                    rng.random_range(-200.0..200.0),
                    rng.random_range(-100.0..100.0),
                );
                let x = Vector3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(2.0..4.0),
                );
                acc.add(
                    &[d * a, d * b, d, x.x, x.y, x.z],
                    rng.random_range(0.5..1.5),
                );
            }
            acc.finish()
        };
        let blocks = vec![
            PairBlock {
                i: 0,
                j: 1,
                sides: [side(&mut rng), side(&mut rng)],
            },
            PairBlock {
                i: 1,
                j: 0,
                sides: [side(&mut rng), side(&mut rng)],
            },
        ];
        let sum_s: f64 = pairs.iter().map(|p| p.s).sum();
        let before = total_cost(&views, &pairs, &blocks);
        let steps = solve_pose_block(&mut views, &mut pairs, &blocks, sum_s, 50);
        let after = total_cost(&views, &pairs, &blocks);
        assert!(steps > 0 && after < before, "{before} → {after}");
        let new_sum: f64 = pairs.iter().map(|p| p.s).sum();
        assert!((new_sum - sum_s).abs() < 1e-9);
    }
}
