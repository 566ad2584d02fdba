//! Error models of the per-camera detections: 2D keypoints (ViTPose-like), bounding boxes,
//! detection scores, and the HMR2-like body initialisation.
//!
//! Notation: ν is the global noise scale ([`super::SimConfig::noise`]); X_k the true keypoint k
//! of person h (world); (R_c, t_c, K_c) camera c; x̄_k = π(K_c (R_c X_k + t_c)) the exact
//! projection in image pixels.
//!
//! **Keypoints.** Per (person, view) a pixel σ is drawn,
//! σ_hc = ν · LogUniform(σ_min, σ_max) · diag(image) / 1468.6 (diag(1280×720) = 1468.6), and
//!
//!   x_k = x̄_k + σ_hc · f_k · m_k · n_k,   n_k ~ N(0, I₂),
//!
//! with f_k = `face_hand_factor` for face and hands (k ≥ 23), × `occluded_factor` when occluded,
//! and m_k = `wide_factor` with probability `wide_share` (else 1): a Gaussian mixture with a
//! heavy wide component. Confidence:
//!
//!   c_k = clamp(c_s − ν · j · U(0, 1), 0, 1) / (1 + (‖x_k − x̄_k‖ / (10 σ_hc))²),
//!
//! c_s = `visible_confidence` or `occluded_confidence`, j = `confidence_jitter`. A keypoint
//! is occluded when, at its pixel and each of its 8 neighbours in the view's depth buffer (the
//! whole image at 1/`occlusion_downsample`, the scene ray-cast and the bodies drawn as 3 cm
//! vertex-clustered meshes), the rendered surface is nearer than the keypoint's depth by more
//! than `occlusion_margin_m` (`self_occlusion_margin_m` when the surface is the same person's
//! body). Misses: with probability ν · `miss_rate` a keypoint's confidence becomes
//! U(0, 0.5), half of the time 0. Swaps: with probability ν · `swap_rate` per (person, view)
//! the observed left/right body, feet and hand keypoints exchange places (face keypoints are
//! not swapped). Unavailable keypoints and those behind the camera are (0, 0, 0); keypoints
//! projecting outside the image keep their position with confidence 0.
//!
//! **Detections.** A person is reported in a view when at least `min_visible_body_keypoints`
//! of the 17 body keypoints are visible, except with probability ν · `detection_miss_rate`.
//! The box is the projected mesh (the vertices of the occlusion mesh, a 3 cm vertex clustering,
//! and the feet, in front of the camera) clipped to the image, each corner moved by
//! N(0, (ν · `bbox_jitter` · size)²); the score is the mean confidence of
//! the 23 body and feet keypoints (HSfM's w_ch).
//!
//! **Body initialisation.** Per (person, view), with n ~ N(0, I₃) drawn independently:
//! global_orient_cam = log(R_c · exp(φ) · exp(ν σ_g n)), body_pose_j = log(exp(θ_j) ·
//! exp(ν σ_θ n_j)) for the 21 body joints, betas = β + ν σ_β n_β; hand_pose is empty (HMR2
//! does not estimate hands). σ_θ = `joint_sigma_deg` per axis (≈ 1.6 σ_θ mean angle, 14° at
//! the default 9°), σ_g = `global_orient_sigma_deg`, σ_β = `betas_sigma`.

use nalgebra::{Vector2, Vector3};
use rand::rngs::StdRng;

use super::cameras::SimCamera;
use super::config::{BodyInitNoise, KeypointNoise};
use super::people::PosedPerson;
use super::random::{chance, log_uniform, mixture_scale, normal3, normal_pair, uniform};
use super::raster::{Render, NO_SURFACE, PERSON_BASE};
use super::truth::{KeypointStatus, ViewPersonTruth};
use crate::body::{BODY_AND_FEET_COUNT, COCO17_COUNT};
use crate::geometry::{PinholeCamera, Se3, So3};
use crate::observation::{BodyInit, PersonObservation};

/// The diagonal of a 1280×720 image, the reference of the pixel σ.
const REFERENCE_DIAGONAL: f64 = 1468.6;
/// Keypoints closer to the camera plane than this are "behind" it, metres.
const BEHIND_M: f64 = 0.05;

/// Left/right pairs of COCO-WholeBody: body, feet and the two hands.
pub fn left_right_pairs() -> Vec<(usize, usize)> {
    let mut pairs: Vec<(usize, usize)> = (0..8).map(|i| (1 + 2 * i, 2 + 2 * i)).collect();
    pairs.extend([(17, 20), (18, 21), (19, 22)]);
    pairs.extend((0..21).map(|i| (91 + i, 112 + i)));
    pairs
}

/// What one camera needs to observe people.
pub(crate) struct ViewContext<'a> {
    pub camera: &'a SimCamera,
    pub camera_from_world: Se3,
    /// The occlusion buffer and its intrinsics (the image at 1/downsample).
    pub occlusion: &'a Render,
    pub occlusion_camera: PinholeCamera,
}

/// The person as a detector with its own joint definitions sees them: every keypoint moved by
/// a fixed offset in the body's frame (per person and keypoint, N(0, σ²) per axis, the same at
/// every timestamp and in every view), as COCO's hips and shoulders sit centimetres away from
/// SMPL-X's. The mesh and the ground truth are not moved.
pub(crate) fn with_joint_bias(person: &PosedPerson, seed: u64, sigma_m: f64) -> PosedPerson {
    let rotation = crate::geometry::So3::exp(&person.params.pose[0]);
    let mut rng = super::random::stream(
        seed,
        &[
            super::random::STREAM_JOINT_BIAS,
            u64::from(person.person_id),
        ],
    );
    let mut biased = person.clone();
    for x in biased.keypoints.iter_mut() {
        *x += rotation.act(&(sigma_m * super::random::normal3(&mut rng)));
    }
    biased
}

/// The exact projection and visibility of every keypoint of person `h` in a view.
pub(crate) fn keypoint_truth(
    ctx: &ViewContext,
    person: &PosedPerson,
    h: usize,
    cfg: &KeypointNoise,
) -> (Vec<Vector2<f64>>, Vec<KeypointStatus>, Vec<f64>) {
    let (w, hgt) = (f64::from(ctx.camera.width), f64::from(ctx.camera.height));
    let mut pixels = Vec::with_capacity(person.keypoints.len());
    let mut status = Vec::with_capacity(person.keypoints.len());
    let mut depth = Vec::with_capacity(person.keypoints.len());
    let own = PERSON_BASE + h as u32;
    for (x, &available) in person.keypoints.iter().zip(&person.keypoint_available) {
        let nan = Vector2::new(f64::NAN, f64::NAN);
        if !available {
            pixels.push(nan);
            status.push(KeypointStatus::Unavailable);
            depth.push(f64::NAN);
            continue;
        }
        let p = ctx.camera_from_world.act(x);
        depth.push(p.z);
        if p.z <= BEHIND_M {
            pixels.push(nan);
            status.push(KeypointStatus::BehindCamera);
            continue;
        }
        let px = ctx.camera.intrinsics.focal * Vector2::new(p.x / p.z, p.y / p.z)
            + ctx.camera.intrinsics.principal_point;
        pixels.push(px);
        if !(px.x >= 0.0 && px.x < w && px.y >= 0.0 && px.y < hgt) {
            status.push(KeypointStatus::OutsideImage);
            continue;
        }
        let q = ctx.occlusion_camera.focal * Vector2::new(p.x / p.z, p.y / p.z)
            + ctx.occlusion_camera.principal_point;
        let (qu, qv) = (q.x.floor() as i64, q.y.floor() as i64);
        let mut visible = false;
        'search: for dv in -1..=1 {
            for du in -1..=1 {
                let (u, v) = (qu + du, qv + dv);
                if u < 0
                    || v < 0
                    || u >= i64::from(ctx.occlusion.width)
                    || v >= i64::from(ctx.occlusion.height)
                {
                    continue;
                }
                let i = v as usize * ctx.occlusion.width as usize + u as usize;
                let s = ctx.occlusion.surface[i];
                let margin = if s == own {
                    cfg.self_occlusion_margin_m
                } else {
                    cfg.occlusion_margin_m
                };
                if s == NO_SURFACE || p.z - f64::from(ctx.occlusion.depth[i]) <= margin {
                    visible = true;
                    break 'search;
                }
            }
        }
        status.push(if visible {
            KeypointStatus::Visible
        } else {
            KeypointStatus::Occluded
        });
    }
    (pixels, status, depth)
}

/// Observes person `h` in a view: the detection (if any) and its ground truth.
/// `projected_box` is the person's projected mesh box in image pixels.
#[allow(clippy::too_many_arguments)]
pub(crate) fn observe_person(
    ctx: &ViewContext,
    person: &PosedPerson,
    h: usize,
    projected_box: Option<[f64; 4]>,
    cfg: &KeypointNoise,
    noise: f64,
    rng: &mut StdRng,
) -> (Option<PersonObservation>, ViewPersonTruth) {
    let (pixels, status, _) = keypoint_truth(ctx, person, h, cfg);
    let (w, hgt) = (f64::from(ctx.camera.width), f64::from(ctx.camera.height));
    let diag = (w * w + hgt * hgt).sqrt();
    let sigma =
        noise * log_uniform(rng, cfg.sigma_px.0, cfg.sigma_px.1) * diag / REFERENCE_DIAGONAL;
    let swapped = chance(rng, noise * cfg.swap_rate);
    let missed = chance(rng, noise * cfg.detection_miss_rate);
    let mut keypoints = Vec::with_capacity(pixels.len());
    for (k, (px, st)) in pixels.iter().zip(&status).enumerate() {
        // Draw the same number of samples for every keypoint so streams stay aligned.
        let (n0, n1) = normal_pair(rng);
        let wide = mixture_scale(rng, cfg.wide_share, cfg.wide_factor);
        let jitter = uniform(rng, 0.0, 1.0);
        let miss = chance(rng, noise * cfg.miss_rate);
        let miss_conf = uniform(rng, 0.0, 1.0);
        let (base, occluded) = match st {
            KeypointStatus::Visible => (cfg.visible_confidence, false),
            KeypointStatus::Occluded => (cfg.occluded_confidence, true),
            KeypointStatus::OutsideImage => {
                keypoints.push([px.x as f32, px.y as f32, 0.0]);
                continue;
            }
            KeypointStatus::BehindCamera | KeypointStatus::Unavailable => {
                keypoints.push([0.0, 0.0, 0.0]);
                continue;
            }
        };
        let mut f = if k >= BODY_AND_FEET_COUNT {
            cfg.face_hand_factor
        } else {
            1.0
        };
        if occluded {
            f *= cfg.occluded_factor;
        }
        let e = sigma * f * wide * Vector2::new(n0, n1);
        let x = px + e;
        let mut conf = (base - noise * cfg.confidence_jitter * jitter).clamp(0.0, 1.0);
        if sigma > 0.0 {
            conf /= 1.0 + (e.norm() / (10.0 * sigma)).powi(2);
        }
        if miss {
            conf = if miss_conf < 0.5 {
                0.0
            } else {
                miss_conf - 0.5
            };
        }
        keypoints.push([x.x as f32, x.y as f32, conf as f32]);
    }
    if swapped {
        for (a, b) in left_right_pairs() {
            if a < keypoints.len() && b < keypoints.len() {
                keypoints.swap(a, b);
            }
        }
    }
    let visible_body = status[..COCO17_COUNT.min(status.len())]
        .iter()
        .filter(|s| **s == KeypointStatus::Visible)
        .count();
    let bbox = mesh_box(ctx, projected_box, cfg.bbox_jitter * noise, rng);
    let detected = !missed && visible_body >= cfg.min_visible_body_keypoints && bbox.is_some();
    let truth = ViewPersonTruth {
        person_id: person.person_id,
        pixels,
        status,
        detected,
        swapped: swapped && detected,
        sigma_px: sigma,
    };
    if !detected {
        return (None, truth);
    }
    let n = BODY_AND_FEET_COUNT.min(keypoints.len()).max(1);
    let score = keypoints[..n].iter().map(|k| f64::from(k[2])).sum::<f64>() / n as f64;
    let obs = PersonObservation {
        person_id: person.person_id,
        bbox: bbox.unwrap_or([0.0; 4]),
        score: score as f32,
        keypoints,
        body_init: None,
    };
    (Some(obs), truth)
}

/// The projected mesh's box (image pixels) clipped to the image, corners jittered by
/// `jitter` · size.
fn mesh_box(
    ctx: &ViewContext,
    projected: Option<[f64; 4]>,
    jitter: f64,
    rng: &mut StdRng,
) -> Option<[f32; 4]> {
    let [x0, y0, x1, y1] = projected?;
    let (w, h) = (f64::from(ctx.camera.width), f64::from(ctx.camera.height));
    let (x0, x1) = (x0.max(0.0), x1.min(w));
    let (y0, y1) = (y0.max(0.0), y1.min(h));
    if !(x1 > x0 && y1 > y0) {
        return None;
    }
    let (sx, sy) = (jitter * (x1 - x0), jitter * (y1 - y0));
    let (a, b) = normal_pair(rng);
    let (c, d) = normal_pair(rng);
    let bx0 = (x0 + sx * a).clamp(0.0, w);
    let by0 = (y0 + sy * b).clamp(0.0, h);
    let bx1 = (x1 + sx * c).clamp(0.0, w).max(bx0 + 1.0);
    let by1 = (y1 + sy * d).clamp(0.0, h).max(by0 + 1.0);
    Some([bx0 as f32, by0 as f32, bx1 as f32, by1 as f32])
}

/// The HMR2-like initialisation of a person in a camera (see the module docs).
pub(crate) fn body_init(
    person: &PosedPerson,
    camera_from_world: &Se3,
    cfg: &BodyInitNoise,
    noise: f64,
    rng: &mut StdRng,
) -> BodyInit {
    let sg = noise * cfg.global_orient_sigma_deg.to_radians();
    let sj = noise * cfg.joint_sigma_deg.to_radians();
    let go = camera_from_world
        .rotation
        .compose(&So3::exp(&person.params.pose[0]))
        .compose(&So3::exp(&(sg * normal3(rng))));
    let global_orient = go.log().map(|x| x as f32);
    let mut body_pose = Vec::with_capacity(63);
    for j in 1..22 {
        let r = So3::exp(&person.params.pose[j]).compose(&So3::exp(&(sj * normal3(rng))));
        body_pose.extend(r.log().iter().map(|&x| x as f32));
    }
    let betas = person
        .params
        .betas
        .iter()
        .map(|&b| (b + noise * cfg.betas_sigma * super::random::normal(rng)) as f32)
        .collect();
    BodyInit {
        global_orient: [global_orient.x, global_orient.y, global_orient.z],
        body_pose,
        hand_pose: Vec::new(),
        betas,
    }
}

/// Rotation angle between two axis-angle vectors, radians (for tests and reports).
pub fn rotation_difference(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    So3::exp(a).angle_to(&So3::exp(b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn left_right_pairs_are_disjoint_and_cover_body_feet_hands() {
        let pairs = left_right_pairs();
        let mut seen = std::collections::HashSet::new();
        for (a, b) in &pairs {
            assert!(seen.insert(*a) && seen.insert(*b));
        }
        assert_eq!(pairs.len(), 8 + 3 + 21);
        assert!(!seen.contains(&0));
    }
}
