//! SE(3): rigid transforms `b_from_a`, x_b = R x_a + t.

use nalgebra::{Matrix4, Vector3};

use super::So3;

/// A rigid transform x ↦ R x + t. Name values by the frames they map: `camera_from_world`.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Se3 {
    /// Rotation R.
    pub rotation: So3,
    /// Translation t (metres in metric frames).
    pub translation: Vector3<f64>,
}

impl Se3 {
    /// The identity transform.
    pub fn identity() -> Self {
        Self::default()
    }

    /// A transform from its rotation and translation.
    pub fn new(rotation: So3, translation: Vector3<f64>) -> Self {
        Self {
            rotation,
            translation,
        }
    }

    /// `c_from_a = self ∘ b_from_a` where self is `c_from_b`.
    pub fn compose(&self, other: &Se3) -> Se3 {
        Se3 {
            rotation: self.rotation.compose(&other.rotation),
            translation: self.rotation.act(&other.translation) + self.translation,
        }
    }

    /// `a_from_b` from `b_from_a`.
    pub fn inverse(&self) -> Se3 {
        let rotation = self.rotation.inverse();
        Se3 {
            rotation,
            translation: -rotation.act(&self.translation),
        }
    }

    /// Maps a point.
    pub fn act(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation.act(p) + self.translation
    }

    /// The 4×4 homogeneous matrix.
    pub fn to_matrix(&self) -> Matrix4<f64> {
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(self.rotation.matrix());
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.translation);
        m
    }

    /// For a `camera_from_world` transform: the camera centre in world coordinates, −Rᵀ t.
    pub fn camera_centre(&self) -> Vector3<f64> {
        self.inverse().translation
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    pub(crate) fn random_se3(rng: &mut StdRng) -> Se3 {
        let w = Vector3::new(
            rng.random_range(-2.0..2.0),
            rng.random_range(-2.0..2.0),
            rng.random_range(-2.0..2.0),
        );
        let t = Vector3::new(
            rng.random_range(-5.0..5.0),
            rng.random_range(-5.0..5.0),
            rng.random_range(-5.0..5.0),
        );
        Se3::new(So3::exp(&w), t)
    }

    #[test]
    fn compose_inverse_act_agree_with_matrices() {
        let mut rng = StdRng::seed_from_u64(10);
        for _ in 0..20 {
            let a = random_se3(&mut rng);
            let b = random_se3(&mut rng);
            let p = Vector3::new(0.3, -1.2, 2.5);
            let ab = a.compose(&b);
            assert!((ab.to_matrix() - a.to_matrix() * b.to_matrix()).norm() < 1e-12);
            assert!((ab.act(&p) - a.act(&b.act(&p))).norm() < 1e-12);
            assert!((a.compose(&a.inverse()).to_matrix() - Matrix4::identity()).norm() < 1e-12);
            assert!((a.inverse().act(&a.act(&p)) - p).norm() < 1e-12);
            // The centre maps to the camera origin.
            assert!(a.act(&a.camera_centre()).norm() < 1e-12);
        }
    }
}
