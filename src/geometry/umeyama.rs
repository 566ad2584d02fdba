//! Weighted Umeyama alignment: the least-squares SE(3) or Sim(3) that maps one point set onto
//! another (Umeyama 1991, with per-point weights). Never returns a reflection.

use nalgebra::{Matrix3, Matrix4, Vector3};

use super::{GeometryError, Se3, Sim3, So3};

/// Relative size of the second principal extent below which a point set counts as collinear.
const COLLINEAR_TOLERANCE: f64 = 1e-10;

/// The weighted least-squares similarity `target ≈ s R source + t`:
/// argmin Σᵢ wᵢ ‖targetᵢ − (s R sourceᵢ + t)‖². `weights = None` weighs every point 1.
pub fn umeyama_sim3(
    source: &[Vector3<f64>],
    target: &[Vector3<f64>],
    weights: Option<&[f64]>,
) -> Result<Sim3, GeometryError> {
    fit(source, target, weights, true)
}

/// The weighted least-squares rigid transform `target ≈ R source + t`.
pub fn umeyama_se3(
    source: &[Vector3<f64>],
    target: &[Vector3<f64>],
    weights: Option<&[f64]>,
) -> Result<Se3, GeometryError> {
    let sim = fit(source, target, weights, false)?;
    Ok(Se3::new(sim.rotation, sim.translation))
}

fn check_inputs(
    source: &[Vector3<f64>],
    target: &[Vector3<f64>],
    weights: Option<&[f64]>,
) -> Result<(), GeometryError> {
    if source.len() != target.len() {
        return Err(GeometryError::LengthMismatch {
            source_len: source.len(),
            target_len: target.len(),
        });
    }
    if let Some(w) = weights {
        if w.len() != source.len() {
            return Err(GeometryError::WeightCountMismatch {
                weights_len: w.len(),
                points_len: source.len(),
            });
        }
        if let Some((index, &value)) = w
            .iter()
            .enumerate()
            .find(|(_, v)| !(**v >= 0.0 && v.is_finite()))
        {
            return Err(GeometryError::BadWeight { index, value });
        }
    }
    for (which, set) in [("source", source), ("target", target)] {
        if let Some((index, p)) = set
            .iter()
            .enumerate()
            .find(|(_, p)| !p.iter().all(|c| c.is_finite()))
        {
            return Err(GeometryError::NonFinitePoint {
                which,
                index,
                value: [p.x, p.y, p.z],
            });
        }
    }
    Ok(())
}

/// Weighted first and second moments of corresponding point sets, accumulated relative to an
/// origin per set (choose points near the centroids to avoid cancellation). Mergeable, so large
/// sets can be accumulated in parallel chunks and solved once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlignmentMoments {
    origin_source: Vector3<f64>,
    origin_target: Vector3<f64>,
    weight: f64,
    used: usize,
    sum_source: Vector3<f64>,
    sum_target: Vector3<f64>,
    source_source: Matrix3<f64>,
    target_target: Matrix3<f64>,
    source_target: Matrix3<f64>,
}

impl AlignmentMoments {
    /// Empty moments about the given origins.
    pub fn new(origin_source: Vector3<f64>, origin_target: Vector3<f64>) -> Self {
        Self {
            origin_source,
            origin_target,
            weight: 0.0,
            used: 0,
            sum_source: Vector3::zeros(),
            sum_target: Vector3::zeros(),
            source_source: Matrix3::zeros(),
            target_target: Matrix3::zeros(),
            source_target: Matrix3::zeros(),
        }
    }

    /// Adds one correspondence with weight `w` (ignored unless finite and > 0).
    #[inline]
    pub fn add(&mut self, source: &Vector3<f64>, target: &Vector3<f64>, w: f64) {
        if !(w > 0.0 && w.is_finite()) {
            return;
        }
        let s = source - self.origin_source;
        let t = target - self.origin_target;
        self.weight += w;
        self.used += 1;
        self.sum_source += w * s;
        self.sum_target += w * t;
        self.source_source += w * s * s.transpose();
        self.target_target += w * t * t.transpose();
        self.source_target += w * s * t.transpose();
    }

    /// Adds another accumulator's moments (taken about the same origins).
    pub fn merge(&mut self, other: &AlignmentMoments) {
        self.weight += other.weight;
        self.used += other.used;
        self.sum_source += other.sum_source;
        self.sum_target += other.sum_target;
        self.source_source += other.source_source;
        self.target_target += other.target_target;
        self.source_target += other.source_target;
    }

    /// The least-squares similarity (`with_scale`) or rigid transform (scale 1) mapping the
    /// source points onto the target points.
    pub fn solve(&self, with_scale: bool) -> Result<Sim3, GeometryError> {
        if self.used < 3 {
            return Err(GeometryError::Degenerate {
                reason: format!("only {} point(s) have non-zero weight", self.used),
            });
        }
        let w = self.weight;
        let mu_s = self.sum_source / w;
        let mu_t = self.sum_target / w;
        let scatter_s = self.source_source / w - mu_s * mu_s.transpose();
        let scatter_t = self.target_target / w - mu_t * mu_t.transpose();
        require_non_collinear("source", &scatter_s)?;
        require_non_collinear("target", &scatter_t)?;
        // Horn's closed form: with M = 1/W Σ w (s − μs)(t − μt)ᵀ, the optimal rotation is the
        // quaternion of the largest eigenvalue of the symmetric 4×4 matrix N(M). It equals
        // Umeyama's SVD solution with its reflection fix, and a symmetric eigensolver resolves
        // it to round-off even when M has rank 2 (three points).
        let m = self.source_target / w - mu_s * mu_t.transpose();
        let m_norm = m.norm();
        let m = m / m_norm;
        let (sxx, sxy, sxz) = (m[(0, 0)], m[(0, 1)], m[(0, 2)]);
        let (syx, syy, syz) = (m[(1, 0)], m[(1, 1)], m[(1, 2)]);
        let (szx, szy, szz) = (m[(2, 0)], m[(2, 1)], m[(2, 2)]);
        #[rustfmt::skip]
        let n = Matrix4::new(
            sxx + syy + szz, syz - szy, szx - sxz, sxy - syx,
            syz - szy, sxx - syy - szz, sxy + syx, szx + sxz,
            szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy,
            sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz,
        );
        let eigen = n.symmetric_eigen();
        let best = eigen.eigenvalues.imax();
        let q = eigen.eigenvectors.column(best);
        let rotation = So3::from_quaternion_xyzw([q[1], q[2], q[3], q[0]])?;
        let scale = if with_scale {
            // tr(R M) / σ²: the projection of the target spread onto the rotated source spread.
            m_norm * (rotation.matrix() * m).trace() / scatter_s.trace()
        } else {
            1.0
        };
        let mu_s = mu_s + self.origin_source;
        let mu_t = mu_t + self.origin_target;
        let translation = mu_t - scale * rotation.act(&mu_s);
        Ok(Sim3::new(scale, rotation, translation))
    }
}

/// Fails unless the weighted set spans at least a plane.
fn require_non_collinear(which: &str, scatter: &Matrix3<f64>) -> Result<(), GeometryError> {
    let mut eig = scatter.symmetric_eigenvalues().as_slice().to_vec();
    eig.sort_by(|a, b| b.total_cmp(a));
    // Square roots of the eigenvalues are the principal extents of the set.
    let largest = eig[0].max(0.0).sqrt();
    let second = eig[1].max(0.0).sqrt();
    if largest == 0.0 {
        return Err(GeometryError::Degenerate {
            reason: format!("all weighted {which} points coincide"),
        });
    }
    if second <= COLLINEAR_TOLERANCE * largest {
        return Err(GeometryError::Degenerate {
            reason: format!("the weighted {which} points are collinear"),
        });
    }
    Ok(())
}

fn fit(
    source: &[Vector3<f64>],
    target: &[Vector3<f64>],
    weights: Option<&[f64]>,
    with_scale: bool,
) -> Result<Sim3, GeometryError> {
    check_inputs(source, target, weights)?;
    let weight = |i: usize| weights.map_or(1.0, |w| w[i]);
    // Two passes: the weighted centroids first, then the moments about them.
    let total: f64 = (0..source.len()).map(weight).sum();
    let mean = |set: &[Vector3<f64>]| {
        if total > 0.0 {
            set.iter()
                .enumerate()
                .fold(Vector3::zeros(), |acc, (i, p)| acc + weight(i) * p)
                / total
        } else {
            Vector3::zeros()
        }
    };
    let mut moments = AlignmentMoments::new(mean(source), mean(target));
    for (i, (s, t)) in source.iter().zip(target).enumerate() {
        moments.add(s, t, weight(i));
    }
    moments.solve(with_scale)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    fn random_points(rng: &mut StdRng, n: usize) -> Vec<Vector3<f64>> {
        (0..n)
            .map(|_| {
                Vector3::new(
                    rng.random_range(-5.0..5.0),
                    rng.random_range(-5.0..5.0),
                    rng.random_range(-5.0..5.0),
                )
            })
            .collect()
    }

    fn random_sim3(rng: &mut StdRng) -> Sim3 {
        Sim3::new(
            rng.random_range(0.05..20.0),
            So3::exp(&Vector3::new(
                rng.random_range(-3.0..3.0),
                rng.random_range(-3.0..3.0),
                rng.random_range(-3.0..3.0),
            )),
            Vector3::new(
                rng.random_range(-10.0..10.0),
                rng.random_range(-10.0..10.0),
                rng.random_range(-10.0..10.0),
            ),
        )
    }

    #[test]
    fn recovers_a_random_sim3_exactly() {
        let mut rng = StdRng::seed_from_u64(30);
        for n in [3, 4, 10, 100] {
            for _ in 0..20 {
                let truth = random_sim3(&mut rng);
                let src = random_points(&mut rng, n);
                let dst: Vec<_> = src.iter().map(|p| truth.act(p)).collect();
                let fit = umeyama_sim3(&src, &dst, None).unwrap();
                assert!(
                    (fit.scale - truth.scale).abs() <= 1e-12 * truth.scale,
                    "scale"
                );
                let e = (fit.rotation.matrix() - truth.rotation.matrix()).norm();
                assert!(e < 1e-12, "rotation n={n} err={e} s={}", truth.scale);
                assert!(
                    (fit.translation - truth.translation).norm()
                        < 1e-12 * truth.translation.norm().max(1.0) * 10.0
                );
                for (p, q) in src.iter().zip(&dst) {
                    assert!((fit.act(p) - q).norm() < 1e-11);
                }
            }
        }
    }

    #[test]
    fn recovers_a_random_se3_exactly() {
        let mut rng = StdRng::seed_from_u64(31);
        for _ in 0..20 {
            let mut truth = random_sim3(&mut rng);
            truth.scale = 1.0;
            let src = random_points(&mut rng, 7);
            let dst: Vec<_> = src.iter().map(|p| truth.act(p)).collect();
            let fit = umeyama_se3(&src, &dst, None).unwrap();
            assert!((fit.rotation.matrix() - truth.rotation.matrix()).norm() < 1e-12);
            assert!((fit.translation - truth.translation).norm() < 1e-11);
        }
    }

    #[test]
    fn zero_weight_outliers_are_ignored() {
        let mut rng = StdRng::seed_from_u64(32);
        let truth = random_sim3(&mut rng);
        let src = random_points(&mut rng, 12);
        let mut dst: Vec<_> = src.iter().map(|p| truth.act(p)).collect();
        let mut weights = vec![1.0; 12];
        for i in [1, 5, 9] {
            dst[i] += Vector3::new(100.0, -40.0, 7.0);
            weights[i] = 0.0;
        }
        let fit = umeyama_sim3(&src, &dst, Some(&weights)).unwrap();
        assert!((fit.scale - truth.scale).abs() <= 1e-12 * truth.scale);
        assert!((fit.rotation.matrix() - truth.rotation.matrix()).norm() < 1e-12);
        // With the outliers weighted 1, the fit is visibly off: the test can fail.
        let bad = umeyama_sim3(&src, &dst, None).unwrap();
        assert!((bad.rotation.matrix() - truth.rotation.matrix()).norm() > 1e-3);
    }

    #[test]
    fn weights_match_repeated_points() {
        // Weight 2 on a point is the same problem as that point listed twice.
        let mut rng = StdRng::seed_from_u64(33);
        let src = random_points(&mut rng, 6);
        let dst = random_points(&mut rng, 6);
        let w = [1.0, 2.0, 1.0, 1.0, 1.0, 1.0];
        let weighted = umeyama_sim3(&src, &dst, Some(&w)).unwrap();
        let mut src2 = src.clone();
        let mut dst2 = dst.clone();
        src2.push(src[1]);
        dst2.push(dst[1]);
        let repeated = umeyama_sim3(&src2, &dst2, None).unwrap();
        assert!((weighted.to_matrix() - repeated.to_matrix()).norm() < 1e-12);
    }

    #[test]
    fn a_mirrored_target_still_gives_a_rotation() {
        let mut rng = StdRng::seed_from_u64(34);
        let src = random_points(&mut rng, 10);
        let dst: Vec<_> = src.iter().map(|p| Vector3::new(p.x, p.y, -p.z)).collect();
        let fit = umeyama_sim3(&src, &dst, None).unwrap();
        assert!((fit.rotation.matrix().determinant() - 1.0).abs() < 1e-12);
        // Brute force: no small rotation perturbation lowers the cost (it is a minimum).
        let cost = |r: &So3| -> f64 {
            src.iter()
                .zip(&dst)
                .map(|(p, q)| (fit.scale * r.act(p) + fit.translation - q).norm_squared())
                .sum()
        };
        let c0 = cost(&fit.rotation);
        for k in 0..3 {
            for s in [-1e-3, 1e-3] {
                let mut d = Vector3::zeros();
                d[k] = s;
                assert!(cost(&fit.rotation.compose(&So3::exp(&d))) >= c0 - 1e-9);
            }
        }
    }

    #[test]
    fn merged_chunks_equal_one_pass() {
        let mut rng = StdRng::seed_from_u64(35);
        let truth = random_sim3(&mut rng);
        let src = random_points(&mut rng, 50);
        let dst: Vec<_> = src
            .iter()
            .map(|p| truth.act(p) + Vector3::new(0.01, 0.0, -0.02))
            .collect();
        let origin = (src[0], dst[0]);
        let mut a = AlignmentMoments::new(origin.0, origin.1);
        let mut b = AlignmentMoments::new(origin.0, origin.1);
        let mut whole = AlignmentMoments::new(origin.0, origin.1);
        for (k, (p, q)) in src.iter().zip(&dst).enumerate() {
            let w = 0.5 + (k % 3) as f64;
            if k < 20 {
                a.add(p, q, w)
            } else {
                b.add(p, q, w)
            }
            whole.add(p, q, w);
        }
        a.merge(&b);
        let (x, y) = (a.solve(true).unwrap(), whole.solve(true).unwrap());
        assert!((x.to_matrix() - y.to_matrix()).norm() < 1e-12);
        // Non-positive and NaN weights are skipped.
        a.add(&src[0], &Vector3::new(1e9, 0.0, 0.0), 0.0);
        a.add(&src[0], &Vector3::new(1e9, 0.0, 0.0), f64::NAN);
        assert_eq!(a.solve(true).unwrap(), x);
    }

    #[test]
    fn degenerate_inputs_are_clear_errors() {
        let a = Vector3::new(0.0, 0.0, 0.0);
        let b = Vector3::new(1.0, 0.0, 0.0);
        let c = Vector3::new(2.0, 0.0, 0.0);
        let d = Vector3::new(0.0, 1.0, 0.0);
        let err = umeyama_sim3(&[a, b], &[a, b], None).unwrap_err();
        assert!(err.to_string().contains("only 2 point(s)"), "{err}");
        let err = umeyama_sim3(&[a, b, c], &[a, b, c], None).unwrap_err();
        assert!(err.to_string().contains("collinear"), "{err}");
        let err =
            umeyama_se3(&[a, b, c, d], &[a, b, c, d], Some(&[1.0, 1.0, 1.0, 0.0])).unwrap_err();
        assert!(err.to_string().contains("collinear"), "{err}");
        let err = umeyama_sim3(&[a, b, d], &[a, a, a], None).unwrap_err();
        assert!(err.to_string().contains("coincide"), "{err}");
        let err = umeyama_sim3(&[a, b, d], &[a, b], None).unwrap_err();
        assert!(matches!(err, GeometryError::LengthMismatch { .. }));
        let err = umeyama_sim3(&[a, b, d], &[a, b, d], Some(&[1.0, -1.0, 1.0])).unwrap_err();
        assert!(matches!(err, GeometryError::BadWeight { index: 1, .. }));
        let nan = Vector3::new(f64::NAN, 0.0, 0.0);
        let err = umeyama_sim3(&[a, b, nan], &[a, b, d], None).unwrap_err();
        assert!(err.to_string().contains("source point 2"), "{err}");
        assert!(umeyama_sim3(&[a, b, d], &[a, b, d], None).is_ok());
    }
}
