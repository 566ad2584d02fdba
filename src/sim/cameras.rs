//! Camera rigs: placement on rings or anywhere in the room, look-at orientation (optical frame
//! x right, y down, z forward), real intrinsics, the DUSt3R pointmap crop, and slow drift.

use nalgebra::{Matrix3, Vector2, Vector3};
use rand::rngs::StdRng;
use serde::{Deserialize, Serialize};

use super::config::{CameraConfig, CameraLayout, PointmapSize};
use super::random::{normal3, uniform};
use super::scene::Scene;
use super::SimError;
use crate::geometry::{PinholeCamera, Se3, So3};

/// One simulated camera and its ground truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimCamera {
    /// "cam0", "cam1", …
    pub camera_id: String,
    /// The pose at t = 0 (world → optical frame).
    pub camera_from_world: Se3,
    /// Intrinsics in image pixels (principal point at the image centre).
    pub intrinsics: PinholeCamera,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Pointmap (network) width, pixels.
    pub pointmap_width: u32,
    /// Pointmap height, pixels.
    pub pointmap_height: u32,
    /// (sx, sy, ox, oy): pointmap pixel = s · image pixel − o, per axis.
    pub crop: [f64; 4],
    /// Drift: angular velocity, radians per second, in the camera frame (zero: static).
    pub drift_angular: Vector3<f64>,
    /// Velocity of the optical frame's origin, metres per second, camera frame (zero: static).
    pub drift_linear: Vector3<f64>,
}

/// `camera_from_world` of a camera at `centre` looking at `target`, world y up: optical x
/// right, y down, z towards the target.
pub fn look_at(centre: &Vector3<f64>, target: &Vector3<f64>) -> Se3 {
    let f = (target - centre).normalize();
    let mut right = f.cross(&Vector3::y());
    if right.norm() < 1e-9 {
        right = Vector3::x();
    }
    let right = right.normalize();
    let down = f.cross(&right);
    let world_from_camera = Matrix3::from_columns(&[right, down, f]);
    let rotation = So3::from_matrix(&world_from_camera.transpose());
    Se3::new(rotation, -rotation.act(centre))
}

/// The pointmap size and crop for an image size.
pub fn pointmap_geometry(size: PointmapSize, width: u32, height: u32) -> (u32, u32, [f64; 4]) {
    let (w, h) = (f64::from(width), f64::from(height));
    let (pw, ph, s) = match size {
        PointmapSize::Dust3r512 => {
            let s = 512.0 / w.max(h);
            let (sw, sh) = ((w * s).round() as u32, (h * s).round() as u32);
            let (mut cw, mut ch) = (sw / 16 * 16, sh / 16 * 16);
            if cw == ch {
                ch = cw * 3 / 4;
            }
            cw = cw.max(16);
            (cw, ch.max(16), s)
        }
        PointmapSize::Fixed {
            width: pw,
            height: ph,
        } => (pw, ph, (f64::from(pw) / w).max(f64::from(ph) / h)),
    };
    let ox = (w * s - f64::from(pw)) / 2.0;
    let oy = (h * s - f64::from(ph)) / 2.0;
    (pw, ph, [s, s, ox, oy])
}

impl SimCamera {
    /// A static camera at `centre` looking at `target` with horizontal field of view `hfov`
    /// (radians).
    pub fn new(
        index: usize,
        centre: &Vector3<f64>,
        target: &Vector3<f64>,
        hfov: f64,
        (width, height): (u32, u32),
        pointmap_size: PointmapSize,
    ) -> SimCamera {
        let focal = f64::from(width) / 2.0 / (hfov / 2.0).tan();
        let (pointmap_width, pointmap_height, crop) =
            pointmap_geometry(pointmap_size, width, height);
        SimCamera {
            camera_id: format!("cam{index}"),
            camera_from_world: look_at(centre, target),
            intrinsics: PinholeCamera::new(focal, f64::from(width) / 2.0, f64::from(height) / 2.0),
            width,
            height,
            pointmap_width,
            pointmap_height,
            crop,
            drift_angular: Vector3::zeros(),
            drift_linear: Vector3::zeros(),
        }
    }

    /// Whether the camera drifts.
    pub fn is_static(&self) -> bool {
        self.drift_angular == Vector3::zeros() && self.drift_linear == Vector3::zeros()
    }

    /// The pose at time t: exp(ω t) applied in the camera frame after the t = 0 pose, and the
    /// origin moved by v t (camera frame).
    pub fn camera_from_world_at(&self, t: f64) -> Se3 {
        if self.is_static() {
            return self.camera_from_world;
        }
        let delta = Se3::new(So3::exp(&(self.drift_angular * t)), -self.drift_linear * t);
        delta.compose(&self.camera_from_world)
    }

    /// Intrinsics at pointmap resolution: f' = s f, c' = s c − o.
    pub fn pointmap_intrinsics(&self) -> PinholeCamera {
        let [sx, _, ox, oy] = self.crop;
        PinholeCamera::new(
            sx * self.intrinsics.focal,
            sx * self.intrinsics.principal_point.x - ox,
            self.crop[1] * self.intrinsics.principal_point.y - oy,
        )
    }

    /// Intrinsics of a buffer covering the whole image at 1/`downsample` resolution, and its
    /// size.
    pub fn downsampled(&self, downsample: u32) -> (PinholeCamera, u32, u32) {
        let d = f64::from(downsample.max(1));
        let (w, h) = (
            self.width.div_ceil(downsample.max(1)),
            self.height.div_ceil(downsample.max(1)),
        );
        (
            PinholeCamera::new(
                self.intrinsics.focal / d,
                self.intrinsics.principal_point.x / d,
                self.intrinsics.principal_point.y / d,
            ),
            w,
            h,
        )
    }

    /// Image pixel → pointmap pixel coordinates.
    pub fn image_to_pointmap(&self, p: &Vector2<f64>) -> Vector2<f64> {
        Vector2::new(
            self.crop[0] * p.x - self.crop[2],
            self.crop[1] * p.y - self.crop[3],
        )
    }

    /// The continuous coordinates of pointmap pixel (column u, row v): its centre
    /// (u + 0.5, v + 0.5). Pointmap rays go through these centres.
    pub fn pointmap_pixel_centre(u: usize, v: usize) -> Vector2<f64> {
        Vector2::new(u as f64 + 0.5, v as f64 + 0.5)
    }
}

/// Places the rig around `aim` (the people's centroid, at chest height), in free space at
/// least 0.5 m outside the people's areas `keep_out` (floor centre (x, z), radius).
pub(crate) fn place_cameras(
    config: &CameraConfig,
    pointmap_size: PointmapSize,
    scene: &Scene,
    aim: &Vector3<f64>,
    keep_out: &[(Vector2<f64>, f64)],
    count: usize,
    rng: &mut StdRng,
) -> Result<Vec<SimCamera>, SimError> {
    let size_index = (uniform(rng, 0.0, config.image_sizes.len() as f64) as usize)
        .min(config.image_sizes.len() - 1);
    let size = config.image_sizes[size_index];
    let ax = uniform(rng, config.radius_x_m.0, config.radius_x_m.1);
    let az = uniform(rng, config.radius_z_m.0, config.radius_z_m.1);
    let phase = uniform(rng, 0.0, std::f64::consts::TAU);
    let mut cameras = Vec::with_capacity(count);
    for c in 0..count {
        let mut placed = None;
        for attempt in 0..200 {
            let centre = match config.layout {
                CameraLayout::Ring {
                    jitter_deg,
                    arc_deg,
                } => {
                    let arc = arc_deg.to_radians().clamp(0.0, std::f64::consts::TAU);
                    let spread = if arc >= std::f64::consts::TAU - 1e-9 {
                        arc / count as f64
                    } else {
                        arc / (count.max(2) - 1) as f64
                    };
                    // Grow the jitter once the ring's own spot is blocked.
                    let j = jitter_deg.to_radians() * (1.0 + attempt as f64 / 20.0);
                    let a = phase
                        + c as f64 * spread
                        + uniform(rng, -j, j).clamp(-spread / 2.0, spread / 2.0);
                    let s = uniform(rng, 0.95, 1.05) * (1.0 - 0.3 * (attempt as f64 / 200.0));
                    Vector3::new(
                        aim.x + s * ax * a.cos(),
                        uniform(rng, config.height_m.0, config.height_m.1),
                        aim.z + s * az * a.sin(),
                    )
                }
                CameraLayout::Random => {
                    let a = uniform(rng, 0.0, std::f64::consts::TAU);
                    let s = uniform(rng, 1.0, 1.6);
                    Vector3::new(
                        aim.x + s * ax * a.cos(),
                        uniform(rng, config.height_m.0, config.height_m.1),
                        aim.z + s * az * a.sin(),
                    )
                }
            };
            let far_from_others = cameras
                .iter()
                .all(|o: &SimCamera| (o.camera_from_world.camera_centre() - centre).norm() > 0.5);
            let floor = Vector2::new(centre.x, centre.z);
            let clear_of_people = keep_out.iter().all(|(p, r)| (floor - p).norm() > r + 0.5);
            if scene.is_free(&centre, 0.3) && far_from_others && clear_of_people {
                placed = Some(centre);
                break;
            }
        }
        let centre = placed.ok_or_else(|| SimError::Placement {
            what: "camera",
            message: format!(
                "no free spot for camera {c} of {count} around ({:.1}, {:.1}) in a {:.1}×{:.1} m room",
                aim.x,
                aim.z,
                scene.room.max.x - scene.room.min.x,
                scene.room.max.y - scene.room.min.y
            ),
        })?;
        let target = aim + config.aim_jitter_m * normal3(rng);
        let hfov = uniform(rng, config.hfov_deg.0, config.hfov_deg.1).to_radians();
        let mut cam = SimCamera::new(c, &centre, &target, hfov, size, pointmap_size);
        if config.drift_deg_per_s > 0.0 {
            cam.drift_angular = normal3(rng).normalize() * config.drift_deg_per_s.to_radians();
        }
        if config.drift_m_per_s > 0.0 {
            cam.drift_linear = normal3(rng).normalize() * config.drift_m_per_s;
        }
        cameras.push(cam);
    }
    Ok(cameras)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn look_at_puts_the_target_on_the_optical_axis_upright() {
        let c = Vector3::new(3.0, 2.0, -4.0);
        let t = Vector3::new(0.0, 1.0, 0.0);
        let pose = look_at(&c, &t);
        let p = pose.act(&t);
        assert!(p.x.abs() < 1e-12 && p.y.abs() < 1e-12 && p.z > 0.0);
        assert!((pose.camera_centre() - c).norm() < 1e-12);
        // World up points to image up (−y in the optical frame).
        let up = pose.rotation.act(&Vector3::y());
        assert!(up.y < -0.9);
        // A point to the right of the view direction has x > 0.
        let f = (t - c).normalize();
        let right = f.cross(&Vector3::y());
        assert!(pose.act(&(t + right)).x > 0.0);
    }

    #[test]
    fn dust3r_crops() {
        let (w, h, crop) = pointmap_geometry(PointmapSize::Dust3r512, 1280, 720);
        assert_eq!((w, h), (512, 288));
        assert_eq!(crop, [0.4, 0.4, 0.0, 0.0]);
        let (w, h, crop) = pointmap_geometry(PointmapSize::Dust3r512, 1920, 1080);
        assert_eq!((w, h), (512, 288));
        assert!(crop[2].abs() < 1e-9 && crop[3].abs() < 1e-9);
        let (w, h, crop) = pointmap_geometry(PointmapSize::Dust3r512, 1024, 1024);
        assert_eq!((w, h), (512, 384));
        assert_eq!(crop, [0.5, 0.5, 0.0, 64.0]);
        let (w, h, crop) = pointmap_geometry(
            PointmapSize::Fixed {
                width: 224,
                height: 224,
            },
            1280,
            720,
        );
        assert_eq!((w, h), (224, 224));
        assert!((crop[0] - 224.0 / 720.0).abs() < 1e-12);
        assert!((crop[0] * 1280.0 - crop[2] * 2.0 - 224.0).abs() < 1e-9);
        // The principal point lands at the pointmap centre.
        let cam = SimCamera::new(
            0,
            &Vector3::new(0.0, 1.0, -3.0),
            &Vector3::new(0.0, 1.0, 0.0),
            1.2,
            (1024, 1024),
            PointmapSize::Dust3r512,
        );
        let k = cam.pointmap_intrinsics();
        assert!((k.principal_point - Vector2::new(256.0, 192.0)).norm() < 1e-12);
    }
}
