//! SO(3): exponential and logarithm of axis-angle vectors, left/right Jacobians, quaternions.

use nalgebra::{Matrix3, Vector3};

use super::GeometryError;

/// Below this angle (radians) the trigonometric coefficients switch to Taylor series; the
/// series are truncated after the θ⁶ term, whose successor is below 1e-20 here.
const SMALL_ANGLE: f64 = 1e-2;

/// The skew-symmetric matrix `[v]×` with `[v]× w = v × w`.
pub fn hat(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The vector of a skew-symmetric matrix (inverse of [`hat`]); uses the antisymmetric part.
pub fn vee(m: &Matrix3<f64>) -> Vector3<f64> {
    0.5 * Vector3::new(
        m[(2, 1)] - m[(1, 2)],
        m[(0, 2)] - m[(2, 0)],
        m[(1, 0)] - m[(0, 1)],
    )
}

/// sin θ / θ.
fn sinc(theta: f64) -> f64 {
    if theta < SMALL_ANGLE {
        let t2 = theta * theta;
        1.0 - t2 / 6.0 * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0))
    } else {
        theta.sin() / theta
    }
}

/// (1 − cos θ) / θ².
fn one_minus_cos_over_t2(theta: f64) -> f64 {
    if theta < SMALL_ANGLE {
        let t2 = theta * theta;
        0.5 - t2 / 24.0 * (1.0 - t2 / 30.0 * (1.0 - t2 / 56.0))
    } else {
        // 2 sin²(θ/2) avoids the cancellation of 1 − cos θ.
        let s = (0.5 * theta).sin();
        2.0 * s * s / (theta * theta)
    }
}

/// (θ − sin θ) / θ³.
fn t_minus_sin_over_t3(theta: f64) -> f64 {
    if theta < SMALL_ANGLE {
        let t2 = theta * theta;
        1.0 / 6.0 - t2 / 120.0 * (1.0 - t2 / 42.0 * (1.0 - t2 / 72.0))
    } else {
        (theta - theta.sin()) / (theta * theta * theta)
    }
}

/// 1/θ² − (1 + cos θ) / (2 θ sin θ) = 1/θ² − cot(θ/2) / (2θ), the coefficient of the inverse
/// Jacobians; finite on [0, 2π).
fn inverse_jacobian_coefficient(theta: f64) -> f64 {
    if theta < SMALL_ANGLE {
        let t2 = theta * theta;
        1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
    } else {
        let half = 0.5 * theta;
        1.0 / (theta * theta) - half.cos() / (half.sin() * 2.0 * theta)
    }
}

/// A rotation matrix. Constructed only through operations that keep it orthonormal.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct So3 {
    matrix: Matrix3<f64>,
}

impl Default for So3 {
    fn default() -> Self {
        Self::identity()
    }
}

impl So3 {
    /// The identity rotation.
    pub fn identity() -> Self {
        Self {
            matrix: Matrix3::identity(),
        }
    }

    /// Wraps a matrix that the caller knows to be a rotation, re-orthonormalising it (nearest
    /// rotation in the Frobenius norm, never a reflection) to remove accumulated round-off.
    pub fn from_matrix(matrix: &Matrix3<f64>) -> Self {
        let svd = matrix.svd(true, true);
        let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
            return Self::identity();
        };
        let d = (u * v_t).determinant().signum();
        let s = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d));
        Self {
            matrix: u * s * v_t,
        }
    }

    /// The rotation matrix.
    pub fn matrix(&self) -> &Matrix3<f64> {
        &self.matrix
    }

    /// exp([ω]×) by Rodrigues' formula, exact to round-off at every angle.
    pub fn exp(omega: &Vector3<f64>) -> Self {
        let theta = omega.norm();
        let k = hat(omega);
        let matrix = Matrix3::identity() + sinc(theta) * k + one_minus_cos_over_t2(theta) * (k * k);
        Self { matrix }
    }

    /// The axis-angle vector ω with |ω| ∈ [0, π] and exp(ω) = self. Goes through the
    /// quaternion, which is stable near 0 and near π where the matrix formula is not.
    pub fn log(&self) -> Vector3<f64> {
        let [x, y, z, w] = self.to_quaternion_xyzw();
        let v = Vector3::new(x, y, z);
        let n = v.norm();
        // The quaternion has w >= 0, so the angle 2·atan2(n, w) lies in [0, π].
        let factor = if n < 1e-8 {
            // atan2(n, w)/n for small n, w ≈ 1.
            2.0 / w * (1.0 - n * n / (3.0 * w * w))
        } else {
            2.0 * n.atan2(w) / n
        };
        factor * v
    }

    /// The rotation angle in radians, in [0, π].
    pub fn angle(&self) -> f64 {
        self.log().norm()
    }

    /// The composition self ∘ other.
    pub fn compose(&self, other: &So3) -> So3 {
        So3 {
            matrix: self.matrix * other.matrix,
        }
    }

    /// The inverse rotation (the transpose).
    pub fn inverse(&self) -> So3 {
        So3 {
            matrix: self.matrix.transpose(),
        }
    }

    /// Rotates a vector.
    pub fn act(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.matrix * p
    }

    /// Geodesic distance to another rotation, radians in [0, π].
    pub fn angle_to(&self, other: &So3) -> f64 {
        self.inverse().compose(other).angle()
    }

    /// Right Jacobian J_r(ω): exp(ω + δ) ≈ exp(ω) exp(J_r(ω) δ).
    pub fn right_jacobian(omega: &Vector3<f64>) -> Matrix3<f64> {
        let theta = omega.norm();
        let k = hat(omega);
        Matrix3::identity() - one_minus_cos_over_t2(theta) * k
            + t_minus_sin_over_t3(theta) * (k * k)
    }

    /// Left Jacobian J_l(ω) = J_r(−ω): exp(ω + δ) ≈ exp(J_l(ω) δ) exp(ω).
    pub fn left_jacobian(omega: &Vector3<f64>) -> Matrix3<f64> {
        Self::right_jacobian(&(-omega))
    }

    /// J_r(ω)⁻¹: log(exp(ω) exp(δ)) ≈ ω + J_r(ω)⁻¹ δ. Finite for |ω| < 2π.
    pub fn right_jacobian_inverse(omega: &Vector3<f64>) -> Matrix3<f64> {
        let theta = omega.norm();
        let k = hat(omega);
        Matrix3::identity() + 0.5 * k + inverse_jacobian_coefficient(theta) * (k * k)
    }

    /// J_l(ω)⁻¹ = J_r(−ω)⁻¹: log(exp(δ) exp(ω)) ≈ ω + J_l(ω)⁻¹ δ.
    pub fn left_jacobian_inverse(omega: &Vector3<f64>) -> Matrix3<f64> {
        Self::right_jacobian_inverse(&(-omega))
    }

    /// The unit quaternion (x, y, z, w) with w ≥ 0, by Shepperd's method (stable for every
    /// rotation: it divides by the largest of the four candidate magnitudes).
    pub fn to_quaternion_xyzw(&self) -> [f64; 4] {
        let m = &self.matrix;
        let trace = m[(0, 0)] + m[(1, 1)] + m[(2, 2)];
        let q = if trace >= m[(0, 0)].max(m[(1, 1)]).max(m[(2, 2)]) {
            let r = (1.0 + trace).max(0.0).sqrt();
            let s = 0.5 / r;
            [
                (m[(2, 1)] - m[(1, 2)]) * s,
                (m[(0, 2)] - m[(2, 0)]) * s,
                (m[(1, 0)] - m[(0, 1)]) * s,
                0.5 * r,
            ]
        } else if m[(0, 0)] >= m[(1, 1)] && m[(0, 0)] >= m[(2, 2)] {
            let r = (1.0 + m[(0, 0)] - m[(1, 1)] - m[(2, 2)]).max(0.0).sqrt();
            let s = 0.5 / r;
            [
                0.5 * r,
                (m[(0, 1)] + m[(1, 0)]) * s,
                (m[(0, 2)] + m[(2, 0)]) * s,
                (m[(2, 1)] - m[(1, 2)]) * s,
            ]
        } else if m[(1, 1)] >= m[(2, 2)] {
            let r = (1.0 - m[(0, 0)] + m[(1, 1)] - m[(2, 2)]).max(0.0).sqrt();
            let s = 0.5 / r;
            [
                (m[(0, 1)] + m[(1, 0)]) * s,
                0.5 * r,
                (m[(1, 2)] + m[(2, 1)]) * s,
                (m[(0, 2)] - m[(2, 0)]) * s,
            ]
        } else {
            let r = (1.0 - m[(0, 0)] - m[(1, 1)] + m[(2, 2)]).max(0.0).sqrt();
            let s = 0.5 / r;
            [
                (m[(0, 2)] + m[(2, 0)]) * s,
                (m[(1, 2)] + m[(2, 1)]) * s,
                0.5 * r,
                (m[(1, 0)] - m[(0, 1)]) * s,
            ]
        };
        let sign = if q[3] < 0.0 { -1.0 } else { 1.0 };
        let norm = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
        q.map(|c| sign * c / norm)
    }

    /// The rotation of a quaternion (x, y, z, w), normalised first; any non-zero norm is
    /// accepted (q and −q give the same rotation).
    pub fn from_quaternion_xyzw(q: [f64; 4]) -> Result<Self, GeometryError> {
        let norm = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
        if !norm.is_finite() || norm < 1e-12 {
            return Err(GeometryError::BadQuaternion(q));
        }
        let [x, y, z, w] = q.map(|c| c / norm);
        let matrix = Matrix3::new(
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - z * w),
            2.0 * (x * z + y * w),
            2.0 * (x * y + z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - x * w),
            2.0 * (x * z - y * w),
            2.0 * (y * z + x * w),
            1.0 - 2.0 * (x * x + y * y),
        );
        Ok(Self { matrix })
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};
    use std::f64::consts::PI;

    pub(crate) fn random_unit(rng: &mut StdRng) -> Vector3<f64> {
        loop {
            let v = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            let n = v.norm();
            if n > 0.1 && n <= 1.0 {
                return v / n;
            }
        }
    }

    /// Axis-angle test points: random, tiny (below 1e-8), and within 1e-6 of π.
    pub(crate) fn test_rotations(rng: &mut StdRng) -> Vec<Vector3<f64>> {
        let mut out = Vec::new();
        for _ in 0..20 {
            out.push(random_unit(rng) * rng.random_range(0.0..PI));
        }
        for angle in [0.0, 1e-12, 3e-9, 1e-8 * 0.9, 1e-5, 1e-3, 9.9e-3, 1.01e-2] {
            out.push(random_unit(rng) * angle);
        }
        for gap in [1e-6, 5e-7, 1e-7, 1e-9] {
            out.push(random_unit(rng) * (PI - gap));
        }
        out
    }

    fn rel_err(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
        (a - b).norm() / b.norm().max(1e-300)
    }

    #[test]
    fn exp_log_round_trip_everywhere() {
        let mut rng = StdRng::seed_from_u64(1);
        for omega in test_rotations(&mut rng) {
            let r = So3::exp(&omega);
            let back = r.log();
            assert!(
                (back - omega).norm() <= 1e-12 * omega.norm().max(1.0),
                "log(exp({omega:?})) = {back:?}"
            );
            let orth = r.matrix().transpose() * r.matrix() - Matrix3::identity();
            assert!(orth.norm() < 1e-14);
            assert!((r.matrix().determinant() - 1.0).abs() < 1e-14);
        }
    }

    #[test]
    fn exp_matches_high_precision_rodrigues_at_small_angles() {
        // At tiny angles exp is I + [ω]× + [ω]×²/2 to far below round-off.
        let omega = Vector3::new(3e-9, -1e-9, 2e-9);
        let k = hat(&omega);
        let expected = Matrix3::identity() + k + 0.5 * k * k;
        assert!((So3::exp(&omega).matrix() - expected).norm() < 1e-17);
    }

    #[test]
    fn log_at_exactly_pi_has_angle_pi() {
        let axis = Vector3::new(1.0, 2.0, -2.0) / 3.0;
        let r = So3::exp(&(axis * PI));
        let w = r.log();
        assert!((w.norm() - PI).abs() < 1e-12);
        // Either ±axis is a valid logarithm at π.
        assert!((w.normalize().dot(&axis).abs() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn quaternion_round_trip_and_ros_order() {
        // 90° about z: q = (0, 0, sin 45°, cos 45°) in (x, y, z, w).
        let r = So3::exp(&Vector3::new(0.0, 0.0, PI / 2.0));
        let q = r.to_quaternion_xyzw();
        let h = (0.5f64).sqrt();
        for (a, b) in q.iter().zip([0.0, 0.0, h, h]) {
            assert!((a - b).abs() < 1e-15);
        }
        let mut rng = StdRng::seed_from_u64(2);
        for omega in test_rotations(&mut rng) {
            let r = So3::exp(&omega);
            let q = r.to_quaternion_xyzw();
            let back = So3::from_quaternion_xyzw(q).unwrap();
            assert!((back.matrix() - r.matrix()).norm() < 1e-14);
            let neg = So3::from_quaternion_xyzw(q.map(|c| -3.0 * c)).unwrap();
            assert!((neg.matrix() - r.matrix()).norm() < 1e-14);
        }
        assert!(So3::from_quaternion_xyzw([0.0; 4]).is_err());
        assert!(So3::from_quaternion_xyzw([f64::NAN, 0.0, 0.0, 1.0]).is_err());
    }

    /// Central differences of δ ↦ log(exp(ω)ᵀ exp(ω + δ)) give J_r(ω).
    #[test]
    fn right_and_left_jacobians_match_finite_differences() {
        let mut rng = StdRng::seed_from_u64(3);
        let h = 1e-6;
        for omega in test_rotations(&mut rng) {
            let r0 = So3::exp(&omega);
            let mut jr_fd = Matrix3::zeros();
            let mut jl_fd = Matrix3::zeros();
            for k in 0..3 {
                let mut d = Vector3::zeros();
                d[k] = h;
                let plus = So3::exp(&(omega + d));
                let minus = So3::exp(&(omega - d));
                let col_r = (r0.inverse().compose(&plus).log()
                    - r0.inverse().compose(&minus).log())
                    / (2.0 * h);
                let col_l = (plus.compose(&r0.inverse()).log()
                    - minus.compose(&r0.inverse()).log())
                    / (2.0 * h);
                jr_fd.set_column(k, &col_r);
                jl_fd.set_column(k, &col_l);
            }
            let jr = So3::right_jacobian(&omega);
            let jl = So3::left_jacobian(&omega);
            assert!(
                rel_err(&jr_fd, &jr) < 1e-6,
                "J_r at {omega:?}: {}",
                rel_err(&jr_fd, &jr)
            );
            assert!(
                rel_err(&jl_fd, &jl) < 1e-6,
                "J_l at {omega:?}: {}",
                rel_err(&jl_fd, &jl)
            );
        }
    }

    /// Central differences of δ ↦ log(exp(ω) exp(δ)) give J_r(ω)⁻¹; and the inverses invert.
    #[test]
    fn inverse_jacobians_match_finite_differences() {
        let mut rng = StdRng::seed_from_u64(4);
        for omega in test_rotations(&mut rng) {
            let jr = So3::right_jacobian(&omega);
            let jri = So3::right_jacobian_inverse(&omega);
            let jl = So3::left_jacobian(&omega);
            let jli = So3::left_jacobian_inverse(&omega);
            assert!(
                (jr * jri - Matrix3::identity()).norm() < 1e-9,
                "at {omega:?}"
            );
            assert!(
                (jl * jli - Matrix3::identity()).norm() < 1e-9,
                "at {omega:?}"
            );
            // The logarithm jumps at π, so keep the probe inside the ball: step well below
            // the distance to π.
            let gap = PI - omega.norm();
            let h = (gap * 0.1).min(1e-6);
            if h < 1e-8 {
                continue; // too close to π for a central difference of log; J⁻¹·J checked above
            }
            let r0 = So3::exp(&omega);
            let mut fd_r = Matrix3::zeros();
            let mut fd_l = Matrix3::zeros();
            for k in 0..3 {
                let mut d = Vector3::zeros();
                d[k] = h;
                let col_r = (r0.compose(&So3::exp(&d)).log() - r0.compose(&So3::exp(&-d)).log())
                    / (2.0 * h);
                let col_l = (So3::exp(&d).compose(&r0).log() - So3::exp(&-d).compose(&r0).log())
                    / (2.0 * h);
                fd_r.set_column(k, &col_r);
                fd_l.set_column(k, &col_l);
            }
            assert!(
                rel_err(&fd_r, &jri) < 1e-6,
                "J_r⁻¹ at {omega:?}: {}",
                rel_err(&fd_r, &jri)
            );
            assert!(
                rel_err(&fd_l, &jli) < 1e-6,
                "J_l⁻¹ at {omega:?}: {}",
                rel_err(&fd_l, &jli)
            );
        }
    }

    #[test]
    fn from_matrix_never_returns_a_reflection() {
        let reflection = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        let r = So3::from_matrix(&reflection);
        assert!((r.matrix().determinant() - 1.0).abs() < 1e-12);
        let noisy = So3::exp(&Vector3::new(0.3, -0.2, 0.1)).matrix() + Matrix3::repeat(1e-9);
        let clean = So3::from_matrix(&noisy);
        assert!((clean.matrix().transpose() * clean.matrix() - Matrix3::identity()).norm() < 1e-14);
    }
}
