//! People whose body crosses the image plane of a camera that detects them, moved back in
//! front of every such camera onto their detections' rays, the cameras held.
//!
//! Stage 1's Levenberg–Marquardt cannot carry a body through a camera's image plane: on the
//! way the keypoints' projections run to infinity, so the linearisation is useless there, and
//! behind the plane the residuals are clamped (`humans::person_loss`). A start that puts a
//! person within centimetres of a camera that sees them (the release's placement does, from
//! one camera's depth along another's ray: `hsfm bench calibrate --preset egohumans --seeds
//! 101..102`, one person at 0.0–0.6 m in front of camera 2) leaves stage 1 at a cost 100×
//! its usual and lets the joint stages swing the cameras to fit it (W-MPJPE 154 m). The
//! release's Adam walks through the singularity in small steps; we do what a bundle adjuster
//! does with a point that fails cheirality: re-triangulate it from its observations (here the
//! whole body's shift, from every confident keypoint of every view), and keep
//! the new place only if it fits the keypoints better.

use nalgebra::{Matrix3, Vector3};

use super::bodies::{person_keypoint_loss, BodyFitOptions};
use super::humans::{stage_keypoints, MetricCamera, PersonViews};
use super::SolverError;
use crate::body::{BodyModel, BodyParams, Keypoints};
use crate::geometry::PinholeCamera;

/// How close (metres) a detected body's keypoint may come to a camera's image plane before
/// the body counts as crossing it: no camera images a whole person from nearer than this.
pub const NEAR_PLANE_M: f64 = 0.1;

/// Depth of a world point in a camera (metres; the cameras' centres scaled by α).
fn depth(camera: &MetricCamera, alpha: f64, point: &Vector3<f64>) -> f64 {
    (camera.rotation.matrix().transpose() * (point - alpha * camera.centre)).z
}

/// Whether some keypoint of the body lies nearer than [`NEAR_PLANE_M`] to, or behind, the
/// image plane of a camera in which the person is detected.
pub fn crosses_a_camera(
    model: &BodyModel,
    person: &PersonViews,
    params: &BodyParams,
    cameras: &[MetricCamera],
    alpha: f64,
) -> Result<bool, SolverError> {
    let indices = stage_keypoints(false);
    let keypoints = model.keypoints(params, &indices)?;
    Ok(person.views.iter().any(|view| {
        cameras.get(view.camera).is_some_and(|camera| {
            keypoints
                .positions
                .iter()
                .zip(&keypoints.available)
                .any(|(p, &ok)| {
                    // NaN depths count as crossing.
                    let z = depth(camera, alpha, p);
                    ok && (z.is_nan() || z < NEAR_PLANE_M)
                })
        })
    }))
}

/// The shift t of the whole body that brings its keypoints nearest (confidence-weighted least
/// squares of the distance in metres) to the rays through their detections in every view:
/// Σ w ‖(I − d dᵀ)(P_k + t − α C)‖², a 3×3 linear solve. `None` when the rays leave t
/// undetermined (fewer than two views, or too little parallax), or when the shifted body is not
/// in front of every view that detects it.
pub fn shift_onto_rays(
    person: &PersonViews,
    keypoints: &Keypoints,
    cameras: &[MetricCamera],
    alpha: f64,
) -> Option<Vector3<f64>> {
    let mut a = Matrix3::zeros();
    let mut b = Vector3::zeros();
    let mut views = Vec::new();
    for view in &person.views {
        let Some(camera) = cameras.get(view.camera) else {
            continue;
        };
        let mut used = false;
        for ((&k, position), &available) in keypoints
            .indices
            .iter()
            .zip(&keypoints.positions)
            .zip(&keypoints.available)
        {
            let Some(&(pixel, confidence)) = view.keypoints.get(k) else {
                continue;
            };
            if !(available && confidence > 0.0) {
                continue;
            }
            let local = PinholeCamera {
                focal: camera.focal,
                principal_point: camera.principal_point,
            }
            .unproject(&pixel);
            let direction = (camera.rotation.matrix() * local).normalize();
            let projector = Matrix3::identity() - direction * direction.transpose();
            a += confidence * projector;
            b += confidence * projector * (alpha * camera.centre - position);
            used = true;
        }
        if used {
            views.push(camera);
        }
    }
    if views.len() < 2 {
        return None;
    }
    // Two views' normal matrix has its smallest eigenvalue ~ w sin²(angle)/2: demand a few
    // degrees of parallax against the largest.
    let eigenvalues = a.symmetric_eigen().eigenvalues;
    let (min, max) = eigenvalues
        .iter()
        .fold((f64::INFINITY, 0.0_f64), |(lo, hi), &e| {
            (lo.min(e), hi.max(e))
        });
    if min.is_nan() || min <= 1e-3 * max {
        return None;
    }
    let shift = a
        .lu()
        .solve(&b)
        .filter(|t| t.iter().all(|x| x.is_finite()))?;
    let in_front = views.iter().all(|camera| {
        keypoints
            .positions
            .iter()
            .zip(&keypoints.available)
            .all(|(p, &ok)| !ok || depth(camera, alpha, &(p + shift)) >= NEAR_PLANE_M)
    });
    in_front.then_some(shift)
}

/// Moves every person who crosses a camera's image plane ([`crosses_a_camera`]) by the shift
/// that puts their keypoints on their detections' rays ([`shift_onto_rays`]), when that lowers
/// their keypoint loss under `options`; returns how many moved. Everyone else is left to the
/// bit.
pub fn replace_crossing_people(
    model: &BodyModel,
    people: &[PersonViews],
    params: &mut [BodyParams],
    cameras: &[MetricCamera],
    alpha: f64,
    options: &BodyFitOptions,
) -> Result<usize, SolverError> {
    let indices = stage_keypoints(options.all_keypoints);
    let mut moved = 0;
    for (person, body) in people.iter().zip(params.iter_mut()) {
        if !crosses_a_camera(model, person, body, cameras, alpha)? {
            continue;
        }
        let keypoints = model.keypoints(body, &indices)?;
        let Some(shift) = shift_onto_rays(person, &keypoints, cameras, alpha) else {
            continue;
        };
        let mut candidate = body.clone();
        candidate.transl += shift;
        let loss = |p: &BodyParams| person_keypoint_loss(model, person, p, cameras, alpha, options);
        if loss(&candidate)? < loss(body)? {
            *body = candidate;
            moved += 1;
        }
    }
    Ok(moved)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::So3;
    use crate::solver::humans::ViewKeypoints;
    use nalgebra::Vector2;

    /// A camera at `world_centre` (metres) looking at `look_at`, its centre stored unscaled.
    fn camera(world_centre: Vector3<f64>, look_at: Vector3<f64>, alpha: f64) -> MetricCamera {
        // Optical axis z towards the target, x roughly horizontal.
        let z = (look_at - world_centre).normalize();
        let x = Vector3::new(0.0, -1.0, 0.0).cross(&z).normalize();
        let y = z.cross(&x);
        let rotation = So3::from_matrix(&Matrix3::from_columns(&[x, y, z]));
        MetricCamera {
            rotation,
            centre: world_centre / alpha,
            focal: 500.0,
            principal_point: Vector2::new(256.0, 144.0),
        }
    }

    fn project(camera: &MetricCamera, alpha: f64, p: &Vector3<f64>) -> Vector2<f64> {
        let local = camera.rotation.matrix().transpose() * (p - alpha * camera.centre);
        camera.focal * Vector2::new(local.x / local.z, local.y / local.z) + camera.principal_point
    }

    /// Every body-and-feet keypoint of `body` seen exactly by every camera.
    fn person_seen(
        model: &BodyModel,
        body: &BodyParams,
        cameras: &[MetricCamera],
        alpha: f64,
    ) -> PersonViews {
        let indices = stage_keypoints(false);
        let truth = model.keypoints(body, &indices).expect("keypoints");
        let views = cameras
            .iter()
            .enumerate()
            .map(|(i, camera)| {
                let mut keypoints =
                    vec![(Vector2::zeros(), 0.0); crate::body::COCO_WHOLEBODY_COUNT];
                for ((&k, p), &ok) in indices.iter().zip(&truth.positions).zip(&truth.available) {
                    if ok {
                        keypoints[k] = (project(camera, alpha, p), 0.9);
                    }
                }
                ViewKeypoints {
                    camera: i,
                    keypoints,
                    bbox_height: 120.0,
                    score: 0.9,
                    init: None,
                }
            })
            .collect();
        PersonViews {
            person_id: 1,
            views,
        }
    }

    #[test]
    fn a_body_through_a_camera_plane_goes_back_onto_its_rays_and_the_others_stay() {
        let model = BodyModel::open_body().expect("open body");
        let alpha = 1.7;
        let centre = Vector3::new(0.2, 0.0, 6.0);
        let cameras = [
            camera(Vector3::zeros(), centre, alpha),
            camera(Vector3::new(3.0, 0.0, 1.0), centre, alpha),
            camera(Vector3::new(-3.0, 0.5, 2.0), centre, alpha),
        ];
        let truth = BodyParams {
            transl: centre,
            ..BodyParams::default()
        };
        let person = person_seen(&model, &truth, &cameras, alpha);
        let options = BodyFitOptions::default();
        // 0.2 m in front of camera 1: the arms and legs reach behind its image plane.
        let mut crossing = truth.clone();
        crossing.transl =
            alpha * cameras[1].centre + cameras[1].rotation.matrix() * Vector3::new(0.0, 0.0, 0.2);
        assert!(crosses_a_camera(&model, &person, &crossing, &cameras, alpha).unwrap());
        assert!(!crosses_a_camera(&model, &person, &truth, &cameras, alpha).unwrap());
        // A person well placed but off by 0.3 m stays exactly where it is.
        let mut near = truth.clone();
        near.transl += Vector3::new(0.3, 0.0, 0.0);
        let mut bodies = vec![crossing, near.clone()];
        let people = vec![person.clone(), person];
        let moved =
            replace_crossing_people(&model, &people, &mut bodies, &cameras, alpha, &options)
                .unwrap();
        assert_eq!(moved, 1);
        assert!(
            (bodies[0].transl - truth.transl).norm() < 5e-3,
            "{:?}",
            bodies[0].transl
        );
        assert_eq!(bodies[1], near);
    }

    #[test]
    fn the_shift_onto_exact_rays_is_exact_and_undetermined_from_one_view_or_one_line() {
        let model = BodyModel::open_body().expect("open body");
        let alpha = 2.5;
        let centre = Vector3::new(0.3, -0.1, 6.0);
        let cameras = [
            camera(Vector3::zeros(), centre, alpha),
            camera(Vector3::new(2.0, 0.0, 0.5), centre, alpha),
            camera(Vector3::new(-3.0, 0.4, 3.0), centre, alpha),
        ];
        let truth = BodyParams {
            transl: centre,
            ..BodyParams::default()
        };
        let person = person_seen(&model, &truth, &cameras, alpha);
        let offset = Vector3::new(0.7, -0.2, 1.5);
        let moved = BodyParams {
            transl: centre + offset,
            ..truth.clone()
        };
        let keypoints = model
            .keypoints(&moved, &stage_keypoints(false))
            .expect("keypoints");
        let shift = shift_onto_rays(&person, &keypoints, &cameras, alpha).expect("three views");
        assert!((shift + offset).norm() < 1e-9, "{shift:?}");
        let one = PersonViews {
            person_id: 1,
            views: person.views[..1].to_vec(),
        };
        assert!(shift_onto_rays(&one, &keypoints, &cameras, alpha).is_none());
        // Only the nose, seen from two cameras on one line through it: the shift along that
        // line is free.
        let nose = keypoints.positions[0] - offset;
        let colinear = [
            camera(Vector3::zeros(), nose, alpha),
            camera(-0.5 * nose, nose, alpha),
        ];
        let mut dot = person_seen(&model, &truth, &colinear, alpha);
        for view in &mut dot.views {
            for k in 1..view.keypoints.len() {
                view.keypoints[k].1 = 0.0;
            }
        }
        assert!(shift_onto_rays(&dot, &keypoints, &colinear, alpha).is_none());
    }
}
