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
//! **Size-scaled keypoint error.** With h the person's projected box height (image pixels),
//! keypoint k's σ is σ_hc + ν · `box_sigma_share` · κ_k · (h + `box_small_px`), κ_k COCO's OKS
//! constant of the keypoint ([`oks_sigma`]). At share 1 the added spread equals COCO's
//! annotators' (2 κ_k s with the segment's side s ≈ h/2); `box_small_px` makes the relative
//! error grow as people get small (top-down detectors lose accuracy on medium-sized COCO
//! people: HRNet-W32's COCO val AP is 70.8 on medium people against 81.0 on large ones, Sun
//! et al., CVPR 2019).
//!
//! **Surface points.** With `surface_offset_m` set, hips and shoulders are observed where an
//! annotator marks them, on the visible outline ([`with_surface_offsets`]): a view-dependent
//! offset across the viewing ray that no body pose can absorb.
//!
//! **Back-view swaps.** With `back_swap_rate` set, the left/right swap's probability grows by
//! ν · rate · max(0, −cos φ) as the person faces away ([`facing_away`]): left–right inversion
//! is the most common gross error of pose estimators (Ronchi and Perona, ICCV 2017), and a back
//! view shows no face to tell the sides apart.
//!
//! **Identity swaps.** With `identity_swap_rate` set, each view of a frame exchanges, with that
//! probability, the `person_id` of two of its detected people (drawn in `Simulation`'s view
//! loop, from a stream of its own): a re-identification error. Identity switches are the error
//! class multi-object tracking counts apart (MOTChallenge's IDSW); ByteTrack (ECCV 2022) reaches
//! IDF1 77.3 on MOT17, so about a fifth of its identity assignments disagree with the truth.
//! The truth keeps the label each detection carried ([`super::truth::ViewPersonTruth`]'s
//! `reported_id`).
//!
//! **Body initialisation.** Per (person, view), with n ~ N(0, I₃) drawn independently:
//! global_orient_cam = log(R_c · exp(φ) · exp(ν σ_g n)), body_pose_j = log(exp(θ_j) ·
//! exp(ν σ_θ n_j)) for the 21 body joints, betas = β + ν σ_β n_β; hand_pose is empty (HMR2
//! does not estimate hands). σ_θ = `joint_sigma_deg` per axis (≈ 1.6 σ_θ mean angle, 14° at
//! the default 9°), σ_g = `global_orient_sigma_deg`, σ_β = `betas_sigma`. With
//! `betas_shrink` λ and `betas_person_sigma` σ_p: betas = (1 − ν λ) β + ν σ_β n_β + ν σ_p m_h,
//! m_h ~ N(0, I) drawn once per person: regressors pull shapes towards the mean (SHAPY, CVPR
//! 2022, shows HMR-style methods' heights cluster near the average), and their error follows
//! the person's appearance, which every view shares.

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

pub use crate::body::left_right_pairs;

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

/// COCO's per-keypoint OKS constants σ_k of the 17 body keypoints (`cocoeval.py`: nose .026,
/// eyes .025, ears .035, shoulders .079, elbows .072, wrists .062, hips .107, knees .087,
/// ankles .089), then COCO-WholeBody's six foot keypoints (.068, .066, .066, .092, .094, .094).
/// Annotators' spread of keypoint k is 2 σ_k · s for a person of segment area s²: hips and
/// knees are placed far less consistently than eyes, and detectors trained on those labels
/// inherit it.
const OKS_SIGMA: [f64; BODY_AND_FEET_COUNT] = [
    0.026, 0.025, 0.025, 0.035, 0.035, 0.079, 0.079, 0.072, 0.072, 0.062, 0.062, 0.107, 0.107,
    0.087, 0.087, 0.089, 0.089, 0.068, 0.066, 0.066, 0.092, 0.094, 0.094,
];
/// The face and hand keypoints' constant: COCO-WholeBody's face and hand σ lie about
/// 0.01–0.05, their typical value.
const OKS_SIGMA_FACE_HAND: f64 = 0.025;

/// κ_k of the size-scaled keypoint error: COCO's OKS constant of keypoint k.
pub fn oks_sigma(k: usize) -> f64 {
    OKS_SIGMA.get(k).copied().unwrap_or(OKS_SIGMA_FACE_HAND)
}

/// COCO indices of the shoulders and hips, left first.
const SHOULDERS: (usize, usize) = (5, 6);
const HIPS: (usize, usize) = (11, 12);
/// A shoulder's outline lies this share of the hip's offset outside its joint.
const SHOULDER_SURFACE_SHARE: f64 = 0.7;

/// The person's hip and shoulder keypoints as an annotator marks them in a view: on the
/// body's visible outline, each moved outwards by `offset_m` (shoulders by 0.7 of it) along
/// the body's left–right axis l as seen from the camera centre C, i.e. by its part across the
/// viewing ray v = (X − C)/‖X − C‖: l − (l·v) v. In a frontal view the hips appear a
/// pelvis-width apart, in a side view at the joints: SMPL-X's hip joints are the femoral
/// heads inside the pelvis, which is why SMPLify-style fitters (SPIN) ignore the 2D hips. The
/// mesh and the ground truth are not moved.
pub(crate) fn with_surface_offsets(
    person: &PosedPerson,
    camera_centre: &Vector3<f64>,
    offset_m: f64,
) -> PosedPerson {
    let left = So3::exp(&person.params.pose[0]).act(&Vector3::x());
    let mut seen = person.clone();
    for ((l, r), share) in [(HIPS, 1.0), (SHOULDERS, SHOULDER_SURFACE_SHARE)] {
        for (k, sign) in [(l, 1.0), (r, -1.0)] {
            let Some(x) = seen.keypoints.get_mut(k) else {
                continue;
            };
            let ray = *x - camera_centre;
            let n = ray.norm();
            if n <= 0.0 {
                continue;
            }
            let v = ray / n;
            *x += sign * share * offset_m * (left - left.dot(&v) * v);
        }
    }
    seen
}

/// How far the person faces away from the camera centre: max(0, −cos φ), φ between the
/// body's forward direction (+z of its frame, horizontal) and the direction from the pelvis
/// to the camera.
pub(crate) fn facing_away(person: &PosedPerson, camera_centre: &Vector3<f64>) -> f64 {
    let forward = So3::exp(&person.params.pose[0]).act(&Vector3::z());
    let Some(pelvis) = person.joints.first() else {
        return 0.0;
    };
    let to_camera = camera_centre - pelvis;
    let n = to_camera.norm() * forward.norm();
    if n <= 0.0 {
        return 0.0;
    }
    (-forward.dot(&to_camera) / n).max(0.0)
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
    back_swap: bool,
    rng: &mut StdRng,
) -> (Option<PersonObservation>, ViewPersonTruth) {
    let (pixels, status, _) = keypoint_truth(ctx, person, h, cfg);
    // The size-scaled error's pixel scale: ν · share · (h + h_small), h the projected height.
    let box_scale = match projected_box {
        Some([_, y0, _, y1]) if cfg.box_sigma_share > 0.0 => {
            noise * cfg.box_sigma_share * ((y1 - y0).max(0.0) + cfg.box_small_px)
        }
        _ => 0.0,
    };
    let (w, hgt) = (f64::from(ctx.camera.width), f64::from(ctx.camera.height));
    let diag = (w * w + hgt * hgt).sqrt();
    let sigma =
        noise * log_uniform(rng, cfg.sigma_px.0, cfg.sigma_px.1) * diag / REFERENCE_DIAGONAL;
    let swapped = chance(rng, noise * cfg.swap_rate) || back_swap;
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
        let sigma_k = if box_scale > 0.0 {
            sigma + box_scale * oks_sigma(k)
        } else {
            sigma
        };
        let e = sigma_k * f * wide * Vector2::new(n0, n1);
        let x = px + e;
        let mut conf = (base - noise * cfg.confidence_jitter * jitter).clamp(0.0, 1.0);
        if sigma_k > 0.0 {
            conf /= 1.0 + (e.norm() / (10.0 * sigma_k)).powi(2);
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
        reported_id: person.person_id,
        pixels,
        status,
        detected,
        swapped: swapped && detected,
        sigma_px: sigma,
        size_sigma_px: box_scale,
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
    person_betas_error: &[f64],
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
    let keep = (1.0 - noise * cfg.betas_shrink).max(0.0);
    let betas = person
        .params
        .betas
        .iter()
        .enumerate()
        .map(|(i, &b)| {
            let b = if cfg.betas_shrink != 0.0 { keep * b } else { b };
            let mut x = b + noise * cfg.betas_sigma * super::random::normal(rng);
            if let Some(&shared) = person_betas_error.get(i) {
                x += noise * shared;
            }
            x as f32
        })
        .collect();
    BodyInit {
        global_orient: [global_orient.x, global_orient.y, global_orient.z],
        body_pose,
        hand_pose: Vec::new(),
        betas,
    }
}

/// The person's betas error shared by all views, σ = `betas_person_sigma` (before ν), drawn
/// from the person's own stream; empty when the knob is off.
pub(crate) fn person_betas_error(
    person_id: u32,
    num_betas: usize,
    cfg: &BodyInitNoise,
    seed: u64,
) -> Vec<f64> {
    if cfg.betas_person_sigma <= 0.0 {
        return Vec::new();
    }
    let mut rng = super::random::stream(
        seed,
        &[
            super::random::STREAM_BODY_INIT,
            u64::MAX,
            u64::from(person_id),
        ],
    );
    (0..num_betas)
        .map(|_| cfg.betas_person_sigma * super::random::normal(&mut rng))
        .collect()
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
