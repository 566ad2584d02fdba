//! The pinhole camera of HSfM: one focal length, principal point fixed, no distortion.

use nalgebra::{Matrix2x3, Matrix3, Vector2, Vector3};

use super::{hat, Se3};

/// Points closer to the image plane than this (metres along the optical axis) do not project.
pub const MIN_DEPTH: f64 = 1e-9;

/// Intrinsics: pixel = f · (x/z, y/z) + (cx, cy), in whatever pixel frame they describe (the
/// image, or a pointmap's network resolution).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PinholeCamera {
    /// Focal length in pixels (fx = fy).
    pub focal: f64,
    /// Principal point in pixels.
    pub principal_point: Vector2<f64>,
}

/// A projected point with its Jacobians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// The pixel (u, v).
    pub pixel: Vector2<f64>,
    /// The point in the camera frame.
    pub point_camera: Vector3<f64>,
    /// ∂pixel/∂X for the world point X.
    pub d_point: Matrix2x3<f64>,
    /// ∂pixel/∂δ for the local rotation perturbation R ← R exp([δ]×) of `camera_from_world`.
    pub d_rotation: Matrix2x3<f64>,
    /// ∂pixel/∂t for the translation of `camera_from_world`.
    pub d_translation: Matrix2x3<f64>,
    /// ∂pixel/∂f.
    pub d_focal: Vector2<f64>,
}

impl PinholeCamera {
    /// A camera from its focal length and principal point, in pixels.
    pub fn new(focal: f64, cx: f64, cy: f64) -> Self {
        Self {
            focal,
            principal_point: Vector2::new(cx, cy),
        }
    }

    /// The intrinsic matrix K.
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(
            self.focal,
            0.0,
            self.principal_point.x,
            0.0,
            self.focal,
            self.principal_point.y,
            0.0,
            0.0,
            1.0,
        )
    }

    /// Projects a point given in the camera frame; `None` when it is not in front of the camera.
    pub fn project_camera_point(&self, p: &Vector3<f64>) -> Option<Vector2<f64>> {
        // Written so that a NaN depth also fails.
        if p.z.is_nan() || p.z <= MIN_DEPTH {
            return None;
        }
        Some(self.focal * Vector2::new(p.x / p.z, p.y / p.z) + self.principal_point)
    }

    /// Projects a world point through `camera_from_world`.
    pub fn project(
        &self,
        camera_from_world: &Se3,
        point_world: &Vector3<f64>,
    ) -> Option<Vector2<f64>> {
        self.project_camera_point(&camera_from_world.act(point_world))
    }

    /// The viewing ray (not normalised, z = 1) of a pixel, in the camera frame.
    pub fn unproject(&self, pixel: &Vector2<f64>) -> Vector3<f64> {
        let xy = (pixel - self.principal_point) / self.focal;
        Vector3::new(xy.x, xy.y, 1.0)
    }

    /// Projects a world point and returns the Jacobians with respect to the point, a local
    /// rotation perturbation, the translation and the focal length.
    pub fn project_with_jacobians(
        &self,
        camera_from_world: &Se3,
        point_world: &Vector3<f64>,
    ) -> Option<Projection> {
        let p = camera_from_world.act(point_world);
        let pixel = self.project_camera_point(&p)?;
        let inv_z = 1.0 / p.z;
        let f = self.focal;
        // ∂pixel/∂p_camera.
        let d_camera = Matrix2x3::new(
            f * inv_z,
            0.0,
            -f * p.x * inv_z * inv_z,
            0.0,
            f * inv_z,
            -f * p.y * inv_z * inv_z,
        );
        let r = camera_from_world.rotation.matrix();
        Some(Projection {
            pixel,
            point_camera: p,
            d_point: d_camera * r,
            // p = R exp([δ]×) X + t  ⇒  ∂p/∂δ = −R [X]×.
            d_rotation: -d_camera * r * hat(point_world),
            d_translation: d_camera,
            d_focal: Vector2::new(p.x * inv_z, p.y * inv_z),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::so3::tests::test_rotations;
    use super::super::So3;
    use super::*;
    use nalgebra::Matrix2x3;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    fn rel_err(a: &Matrix2x3<f64>, b: &Matrix2x3<f64>) -> f64 {
        (a - b).norm() / b.norm().max(1e-300)
    }

    #[test]
    fn projection_jacobians_match_central_differences() {
        let mut rng = StdRng::seed_from_u64(20);
        let h = 1e-6;
        let mut checked = 0;
        for omega in test_rotations(&mut rng) {
            let rotation = So3::exp(&omega);
            let camera = PinholeCamera::new(rng.random_range(200.0..1500.0), 256.0, 144.0);
            // A point in front of the camera, expressed in the world.
            let p_cam = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(2.0..8.0),
            );
            let t = Vector3::new(
                rng.random_range(-3.0..3.0),
                rng.random_range(-3.0..3.0),
                rng.random_range(-3.0..3.0),
            );
            let pose = Se3::new(rotation, t);
            let x = pose.inverse().act(&p_cam);
            let proj = camera.project_with_jacobians(&pose, &x).unwrap();
            assert!((proj.pixel - camera.project(&pose, &x).unwrap()).norm() < 1e-12);

            let mut d_point = Matrix2x3::zeros();
            let mut d_rot = Matrix2x3::zeros();
            let mut d_t = Matrix2x3::zeros();
            for k in 0..3 {
                let mut e = Vector3::zeros();
                e[k] = h;
                let diff = |a: Option<Vector2<f64>>, b: Option<Vector2<f64>>| {
                    (a.unwrap() - b.unwrap()) / (2.0 * h)
                };
                d_point.set_column(
                    k,
                    &diff(
                        camera.project(&pose, &(x + e)),
                        camera.project(&pose, &(x - e)),
                    ),
                );
                let rp = Se3::new(rotation.compose(&So3::exp(&e)), t);
                let rm = Se3::new(rotation.compose(&So3::exp(&-e)), t);
                d_rot.set_column(k, &diff(camera.project(&rp, &x), camera.project(&rm, &x)));
                let tp = Se3::new(rotation, t + e);
                let tm = Se3::new(rotation, t - e);
                d_t.set_column(k, &diff(camera.project(&tp, &x), camera.project(&tm, &x)));
            }
            let hf = 1e-4;
            let cp = PinholeCamera {
                focal: camera.focal + hf,
                ..camera
            };
            let cm = PinholeCamera {
                focal: camera.focal - hf,
                ..camera
            };
            let d_f =
                (cp.project(&pose, &x).unwrap() - cm.project(&pose, &x).unwrap()) / (2.0 * hf);

            assert!(
                rel_err(&d_point, &proj.d_point) < 1e-6,
                "d_point at {omega:?}"
            );
            assert!(
                rel_err(&d_rot, &proj.d_rotation) < 1e-6,
                "d_rotation at {omega:?}"
            );
            assert!(
                rel_err(&d_t, &proj.d_translation) < 1e-6,
                "d_translation at {omega:?}"
            );
            assert!(
                (d_f - proj.d_focal).norm() / proj.d_focal.norm() < 1e-6,
                "d_focal"
            );
            checked += 1;
        }
        assert!(checked > 30);
    }

    #[test]
    fn behind_the_camera_does_not_project() {
        let camera = PinholeCamera::new(500.0, 100.0, 100.0);
        let pose = Se3::identity();
        assert!(camera
            .project(&pose, &Vector3::new(0.0, 0.0, -1.0))
            .is_none());
        assert!(camera
            .project(&pose, &Vector3::new(0.0, 0.0, 0.0))
            .is_none());
        assert!(camera
            .project_with_jacobians(&pose, &Vector3::new(0.0, 0.0, f64::NAN))
            .is_none());
        let px = camera
            .project(&pose, &Vector3::new(1.0, -2.0, 4.0))
            .unwrap();
        assert!((px - Vector2::new(225.0, -150.0)).norm() < 1e-12);
        let ray = camera.unproject(&px);
        assert!((ray * 4.0 - Vector3::new(1.0, -2.0, 4.0)).norm() < 1e-12);
    }
}
