//! Sim(3): similarity transforms x ↦ s R x + t, as fitted between reconstructions of unknown
//! scale.

use nalgebra::{Matrix4, Vector3};

use super::{Se3, So3};

/// A similarity transform x ↦ s R x + t with s > 0.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Sim3 {
    /// Scale s (> 0).
    pub scale: f64,
    /// Rotation R.
    pub rotation: So3,
    /// Translation t, applied after scaling and rotation.
    pub translation: Vector3<f64>,
}

impl Default for Sim3 {
    fn default() -> Self {
        Self::identity()
    }
}

impl Sim3 {
    /// The identity transform.
    pub fn identity() -> Self {
        Self {
            scale: 1.0,
            rotation: So3::identity(),
            translation: Vector3::zeros(),
        }
    }

    /// A similarity from its parts.
    pub fn new(scale: f64, rotation: So3, translation: Vector3<f64>) -> Self {
        Self {
            scale,
            rotation,
            translation,
        }
    }

    /// A rigid transform as a similarity of scale 1.
    pub fn from_se3(se3: &Se3) -> Self {
        Self::new(1.0, se3.rotation, se3.translation)
    }

    /// `self ∘ other`.
    pub fn compose(&self, other: &Sim3) -> Sim3 {
        Sim3 {
            scale: self.scale * other.scale,
            rotation: self.rotation.compose(&other.rotation),
            translation: self.scale * self.rotation.act(&other.translation) + self.translation,
        }
    }

    /// The inverse x ↦ (1/s) Rᵀ (x − t).
    pub fn inverse(&self) -> Sim3 {
        let rotation = self.rotation.inverse();
        let scale = 1.0 / self.scale;
        Sim3 {
            scale,
            rotation,
            translation: -scale * rotation.act(&self.translation),
        }
    }

    /// Maps a point.
    pub fn act(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.scale * self.rotation.act(p) + self.translation
    }

    /// The 4×4 homogeneous matrix.
    pub fn to_matrix(&self) -> Matrix4<f64> {
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(self.scale * self.rotation.matrix()));
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.translation);
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    #[test]
    fn compose_inverse_act_agree_with_matrices() {
        let mut rng = StdRng::seed_from_u64(11);
        for _ in 0..20 {
            let mut random = || {
                Sim3::new(
                    rng.random_range(0.1..10.0),
                    So3::exp(&Vector3::new(
                        rng.random_range(-2.0..2.0),
                        rng.random_range(-2.0..2.0),
                        rng.random_range(-2.0..2.0),
                    )),
                    Vector3::new(
                        rng.random_range(-5.0..5.0),
                        1.0,
                        rng.random_range(-5.0..5.0),
                    ),
                )
            };
            let a = random();
            let b = random();
            let p = Vector3::new(0.7, 1.1, -0.4);
            let ab = a.compose(&b);
            assert!((ab.to_matrix() - a.to_matrix() * b.to_matrix()).norm() < 1e-10);
            assert!((ab.act(&p) - a.act(&b.act(&p))).norm() < 1e-10);
            assert!((a.inverse().act(&a.act(&p)) - p).norm() < 1e-12);
            assert!((a.compose(&a.inverse()).to_matrix() - Matrix4::identity()).norm() < 1e-12);
        }
    }
}
