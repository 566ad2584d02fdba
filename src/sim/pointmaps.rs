//! DUSt3R-like pairwise pointmaps and their error model.
//!
//! For the directed pair e = (i, j) at network resolution W×H, pixel p = (u, v) (its centre
//! (u + ½, v + ½) in the pointmap pixel frame, intrinsics K' = s·K − o of the crop), view v's
//! true point is X_v(p) = D_v(p) · K'⁻¹ (u + ½, v + ½, 1) from its rendered depth map. With ν the
//! global noise scale and σ_e ~ LogUniform(`scale_range`) the pair's unknown scale:
//!
//!   pts_i(p) = σ_e · X̃_i(p),   pts_j(p) = σ_e · ΔT_e · T_{i←j} · X̃_j(p),
//!
//!   X̃_v(p) = D_v(p) · (1 + w_v(p) + r_v(p)) · K'⁻¹ p̃ + ν σ_lat D_v(p) · n,   n ~ N(0, I₃)
//!
//! - w_v(p) = ν A Σ_{m=1..3} a_m sin(2π (f_m u/W + g_m v/H) + φ_m), Σ|a_m| = 1, frequencies
//!   |f_m|, |g_m| ≤ 1.5 cycles per image: a smooth warp of ±A (`warp_amplitude`, 5 %).
//! - r_v(p) = ν σ_d k(p) ε, ε ~ N(0, 1), k = `person_factor` on people (else 1); at a depth
//!   edge (a 4-neighbour's depth differs by more than `edge_relative_jump`) the depth is also
//!   blended towards the farthest neighbour by t ~ min(ν, 1) · U(0, `edge_blend`) (flying
//!   pixels); with probability ν · `outlier_share` the pixel is an outlier, r += U(−0.5, 0.5).
//! - ΔT_e = (exp(ν k_e σ_R n_R), ν k_e σ_t ‖baseline‖ n_t): an error of the relative pose, with
//!   k_e = `pose_wide_factor` on a share `pose_wide_share` of the pairs and on every pair of a
//!   hard camera (a share `pose_hard_camera_share` of the cameras), else 1.
//!
//! ΔT_e and the warps are systematic, drawn once per pair for the whole sequence (DUSt3R's
//! errors follow from the images' content, which a static rig keeps); the rest is drawn anew at
//! every frame with pointmaps.
//!
//! Confidences (≥ 1): with e(p) the relative random error |r_v| + ν σ_lat ‖n‖ (the warp is
//! systematic and not reflected), q(p) = 1 − min(ν, 1) · (1 − q_region) (q_region =
//! `person_confidence` on people, `edge_confidence` at edges, 1 elsewhere), and
//! η ~ N(0, 1):
//!
//!   conf(p) = 1 + C · g · q(p) / (1 + e(p) / σ_d) · exp(0.1 ν η),   C = `confidence_max`;
//!
//! g = 1 for view i; for view j, whose points carry ΔT_e, g = 1 / (1 + (δ_e / θ_c)²) with δ_e
//! ΔT_e's angle in degrees and θ_c = `pose_confidence_deg` (g = 1 when θ_c = 0, the default).
//! Half of the outliers keep the confidence of an error-free pixel. At ν = 0 the pointmaps
//! are exact up to σ_e and every confidence is 1 + C.

use nalgebra::Vector3;
use rand::rngs::StdRng;
use rayon::prelude::*;

use super::cameras::SimCamera;
use super::config::PointmapNoise;
use rand::Rng;

/// Stream tag of the per-pair systematic errors (in place of a frame index).
const SYSTEMATIC: u64 = u64::MAX;
/// Stream tags under [`SYSTEMATIC`] of the hard cameras and the wide pairs.
const HARD_CAMERA: u64 = u64::MAX - 1;
const WIDE_PAIR: u64 = u64::MAX - 2;
/// Stream tag under [`SYSTEMATIC`] of each camera's focal error.
const FOCAL: u64 = u64::MAX - 3;

use super::random::{
    mix, normal, normal3, normal_table, stream, uniform, NORMAL_TABLE_SIZE, STREAM_POINTMAPS,
};
use super::raster::{Render, PERSON_BASE};
use crate::geometry::{Se3, So3};
use crate::observation::PairPointmap;

/// The smooth warp of one view in one pair, tabulated separably: sin(2π(f x + g y) + φ) =
/// sin(2π f x) cos(2π g y + φ) + cos(2π f x) sin(2π g y + φ).
struct Warp {
    /// Per term: amplitude, and per column (sin, cos), per row (cos, sin).
    amplitude: Vec<f64>,
    columns: Vec<Vec<(f64, f64)>>,
    rows: Vec<Vec<(f64, f64)>>,
}

impl Warp {
    fn random(amplitude: f64, w: usize, h: usize, rng: &mut StdRng) -> Warp {
        let terms: Vec<(f64, f64, f64, f64)> = (0..3)
            .map(|_| {
                (
                    normal(rng),
                    uniform(rng, -1.5, 1.5),
                    uniform(rng, -1.5, 1.5),
                    uniform(rng, 0.0, std::f64::consts::TAU),
                )
            })
            .collect();
        let total: f64 = terms.iter().map(|t| t.0.abs()).sum::<f64>().max(1e-12);
        let tau = std::f64::consts::TAU;
        Warp {
            amplitude: terms.iter().map(|t| t.0 * amplitude / total).collect(),
            columns: terms
                .iter()
                .map(|&(_, f, _, _)| {
                    (0..w)
                        .map(|u| (tau * f * u as f64 / w as f64).sin_cos())
                        .collect()
                })
                .collect(),
            rows: terms
                .iter()
                .map(|&(_, _, g, phi)| {
                    (0..h)
                        .map(|v| {
                            let (s, c) = (tau * g * v as f64 / h as f64 + phi).sin_cos();
                            (c, s)
                        })
                        .collect()
                })
                .collect(),
        }
    }

    fn at(&self, u: usize, v: usize) -> f64 {
        let mut sum = 0.0;
        for m in 0..self.amplitude.len() {
            let (su, cu) = self.columns[m][u];
            let (cv, sv) = self.rows[m][v];
            sum += self.amplitude[m] * (su * cv + cu * sv);
        }
        sum
    }
}

/// View v's noisy points (in `i_from_v` · v's frame, times `scale`) and confidences.
#[allow(clippy::too_many_arguments)]
fn noisy_view(
    camera: &SimCamera,
    render: &Render,
    i_from_v: &Se3,
    scale: f64,
    warp: &Warp,
    pose_quality: f64,
    focal_factor: f64,
    cfg: &PointmapNoise,
    noise: f64,
    rng: &mut StdRng,
    pts: &mut [f32],
    conf: &mut [f32],
) {
    let k = camera.pointmap_intrinsics();
    let (w, h) = (render.width as usize, render.height as usize);
    let key: u64 = rng.random();
    let table = normal_table();
    let mask = (NORMAL_TABLE_SIZE - 1) as u64;
    let gauss = |bits: u64| table[(bits & mask) as usize];
    let q_gain = noise.min(1.0);
    let outlier_p = noise * cfg.outlier_share;
    let depth = &render.depth;
    let rotation = i_from_v.rotation.matrix() * scale;
    let translation = i_from_v.translation * scale;
    for v in 0..h {
        for u in 0..w {
            let i = v * w + u;
            let d = f64::from(depth[i]);
            if !d.is_finite() {
                pts[3 * i..3 * i + 3].fill(0.0);
                conf[i] = 1.0;
                continue;
            }
            // Per-pixel draws from two hashes of (stream key, pixel).
            let h1 = mix(key ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            let h2 = mix(h1 ^ 0xD1B5_4A32_D192_ED03);
            let eps = gauss(h1);
            let lat = Vector3::new(gauss(h1 >> 16), gauss(h1 >> 32), gauss(h1 >> 48));
            let eta = gauss(h2);
            let blend_draw = ((h2 >> 16) & 0xFFFF) as f64 / 65536.0;
            let outlier = (((h2 >> 32) & 0xFF_FFFF) as f64 / 16_777_216.0) < outlier_p;
            let outlier_draw = ((h2 >> 56) & 0x7F) as f64 / 128.0 - 0.5;
            let keep_conf = h2 >> 63 == 1;
            let on_person = render.surface[i] >= PERSON_BASE;
            // Depth edge: the farthest 4-neighbour.
            let mut far = d;
            if u > 0 {
                far = far.max(finite_or(depth[i - 1], d));
            }
            if u + 1 < w {
                far = far.max(finite_or(depth[i + 1], d));
            }
            if v > 0 {
                far = far.max(finite_or(depth[i - w], d));
            }
            if v + 1 < h {
                far = far.max(finite_or(depth[i + w], d));
            }
            let edge = far > d * (1.0 + cfg.edge_relative_jump);
            let person_k = if on_person { cfg.person_factor } else { 1.0 };
            let mut r = noise * cfg.depth_sigma * person_k * eps;
            if edge {
                r += q_gain * cfg.edge_blend * blend_draw * (far - d) / d;
            }
            if outlier {
                r += outlier_draw;
            }
            let mut ray = k.unproject(&SimCamera::pointmap_pixel_centre(u, v));
            if focal_factor != 1.0 {
                ray.x /= focal_factor;
                ray.y /= focal_factor;
            }
            let x = d * (1.0 + warp.at(u, v) + r) * ray + noise * cfg.lateral_sigma * d * lat;
            let p = rotation * x + translation;
            pts[3 * i] = p.x as f32;
            pts[3 * i + 1] = p.y as f32;
            pts[3 * i + 2] = p.z as f32;
            let mut q: f64 = 1.0;
            if on_person {
                q = cfg.person_confidence;
            }
            if edge {
                q = q.min(cfg.edge_confidence);
            }
            let q = 1.0 - q_gain * (1.0 - q);
            let e = if outlier && keep_conf {
                0.0
            } else {
                r.abs() + noise * cfg.lateral_sigma * lat.norm()
            };
            let ratio = if cfg.depth_sigma > 0.0 {
                e / cfg.depth_sigma
            } else {
                0.0
            };
            let jitter = if noise > 0.0 {
                (0.1 * noise * eta).exp()
            } else {
                1.0
            };
            conf[i] = (1.0 + cfg.confidence_max * pose_quality * q / (1.0 + ratio) * jitter) as f32;
        }
    }
}

fn finite_or(x: f32, fallback: f64) -> f64 {
    if x.is_finite() {
        f64::from(x)
    } else {
        fallback
    }
}

/// A directed pair's systematic pose error ΔT_e (view j's points in view i's frame are off by
/// it) and the confidence quality of view j that goes with it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PairPoseError {
    pub delta: Se3,
    /// The error's σ over the preset's: `pose_wide_factor` on a wide pair or a pair with a
    /// hard camera, else 1; times the view-angle growth (1 + θ / `pose_view_angle_deg`) when
    /// that knob is set.
    pub widen: f64,
    /// δ, the angle of the rotation error drawn (ΔT_e's rotation vector's norm), degrees.
    pub rotation_deg: f64,
    /// 1 / (1 + (δ / `pose_confidence_deg`)²); 1 when `pose_confidence_deg` is 0.
    pub quality: f64,
}

/// The stream of the directed pair's systematic errors: its pose error, then its warps.
pub(crate) fn systematic_stream(seed: u64, i: usize, j: usize) -> StdRng {
    stream(seed, &[STREAM_POINTMAPS, SYSTEMATIC, i as u64, j as u64])
}

/// Whether camera `c` is one of the rig's hard cameras (every pair with it has the wide pose
/// error); drawn once per camera, so both directions of a pair agree.
pub(crate) fn hard_camera(c: usize, cfg: &PointmapNoise, seed: u64) -> bool {
    if cfg.pose_hard_camera_share <= 0.0 {
        return false;
    }
    let mut rng = stream(seed, &[STREAM_POINTMAPS, SYSTEMATIC, HARD_CAMERA, c as u64]);
    uniform(&mut rng, 0.0, 1.0) < cfg.pose_hard_camera_share
}

/// The factor exp(ν σ_f n_c) by which camera `c`'s pointmaps misjudge its focal (view c's rays
/// are those of a camera with focal f · factor); drawn once per camera, so every pair with the
/// camera agrees. 1 when `focal_sigma` is 0.
///
/// DUSt3R infers the focal from its pointmaps (the release's `estimate_focal`); its focal
/// errors are largest on wide and low-texture views, where the depth network's field of view
/// is ambiguous.
pub(crate) fn focal_factor(c: usize, cfg: &PointmapNoise, noise: f64, seed: u64) -> f64 {
    if cfg.focal_sigma <= 0.0 {
        return 1.0;
    }
    let mut rng = stream(seed, &[STREAM_POINTMAPS, SYSTEMATIC, FOCAL, c as u64]);
    (noise * cfg.focal_sigma * normal(&mut rng)).exp()
}

/// The angle between the optical axes of two cameras (world-to-camera poses), degrees.
pub(crate) fn view_angle_deg(a: &Se3, b: &Se3) -> f64 {
    let axis = |p: &Se3| p.rotation.inverse().act(&Vector3::z());
    axis(a).dot(&axis(b)).clamp(-1.0, 1.0).acos().to_degrees()
}

/// The pose error of the directed pair (i, j) with the cameras `baseline` metres apart and
/// their optical axes `view_angle_deg` apart; the rotation and translation draws come first
/// from the pair's `systematic` stream.
///
/// The σ grows with the view angle (× (1 + θ / `pose_view_angle_deg`)) because DUSt3R matches
/// two views through their shared content: the wider the change of viewpoint, the less the
/// views share and the worse their relative pose (RRA falls with the viewpoint change on every
/// multi-view benchmark DUSt3R and MASt3R report).
#[allow(clippy::too_many_arguments)]
pub(crate) fn pair_pose_error(
    i: usize,
    j: usize,
    baseline: f64,
    view_angle_deg: f64,
    cfg: &PointmapNoise,
    noise: f64,
    seed: u64,
    systematic: &mut StdRng,
) -> PairPoseError {
    let rotation_draw = normal3(systematic);
    let translation_draw = normal3(systematic);
    // The wide-pair draw has a stream of its own, so that the warps drawn after the pose keep
    // their values whatever these knobs say.
    let wide_pair = cfg.pose_wide_share > 0.0 && {
        let mut rng = stream(
            seed,
            &[STREAM_POINTMAPS, SYSTEMATIC, WIDE_PAIR, i as u64, j as u64],
        );
        uniform(&mut rng, 0.0, 1.0) < cfg.pose_wide_share
    };
    let mut widen = if wide_pair || hard_camera(i, cfg, seed) || hard_camera(j, cfg, seed) {
        cfg.pose_wide_factor
    } else {
        1.0
    };
    if cfg.pose_view_angle_deg > 0.0 {
        widen *= 1.0 + view_angle_deg / cfg.pose_view_angle_deg;
    }
    let rotation = noise * widen * cfg.pose_rotation_sigma_deg.to_radians() * rotation_draw;
    let rotation_deg = rotation.norm().to_degrees();
    let quality = if cfg.pose_confidence_deg > 0.0 {
        1.0 / (1.0 + (rotation_deg / cfg.pose_confidence_deg).powi(2))
    } else {
        1.0
    };
    PairPoseError {
        delta: Se3::new(
            So3::exp(&rotation),
            noise * widen * cfg.pose_translation_sigma * baseline * translation_draw,
        ),
        widen,
        rotation_deg,
        quality,
    }
}

/// A directed pair's pointmap and its scale.
#[allow(clippy::too_many_arguments)]
pub(crate) fn pair_pointmap(
    i: usize,
    j: usize,
    cameras: &[SimCamera],
    poses: &[Se3],
    renders: &[Render],
    cfg: &PointmapNoise,
    noise: f64,
    seed: u64,
    k: usize,
) -> (PairPointmap, f64, PairPoseError) {
    let mut rng = stream(seed, &[STREAM_POINTMAPS, k as u64, i as u64, j as u64]);
    let scale = super::random::log_uniform(&mut rng, cfg.scale_range.0, cfg.scale_range.1);
    // DUSt3R's systematic errors (the pair's pose error, each view's warp) follow from the
    // images' content, which a static rig keeps: they are drawn once per pair, not per frame.
    let mut systematic = systematic_stream(seed, i, j);
    let cam = &cameras[i];
    let (w, h) = (renders[i].width, renders[i].height);
    let n = w as usize * h as usize;
    let i_from_j = poses[i].compose(&poses[j].inverse());
    let baseline = i_from_j.translation.norm();
    let angle = view_angle_deg(&poses[i], &poses[j]);
    let pose_error = pair_pose_error(i, j, baseline, angle, cfg, noise, seed, &mut systematic);
    let i_from_j = pose_error.delta.compose(&i_from_j);
    let mut rng_i = stream(seed, &[STREAM_POINTMAPS, k as u64, i as u64, j as u64, 0]);
    let mut rng_j = stream(seed, &[STREAM_POINTMAPS, k as u64, i as u64, j as u64, 1]);
    let warp_i = Warp::random(
        noise * cfg.warp_amplitude,
        w as usize,
        h as usize,
        &mut systematic,
    );
    let warp_j = Warp::random(
        noise * cfg.warp_amplitude,
        w as usize,
        h as usize,
        &mut systematic,
    );
    let mut pts_i = vec![0f32; 3 * n];
    let mut pts_j = vec![0f32; 3 * n];
    let mut conf_i = vec![1f32; n];
    let mut conf_j = vec![1f32; n];
    rayon::join(
        || {
            noisy_view(
                cam,
                &renders[i],
                &Se3::identity(),
                scale,
                &warp_i,
                1.0,
                focal_factor(i, cfg, noise, seed),
                cfg,
                noise,
                &mut rng_i,
                &mut pts_i,
                &mut conf_i,
            )
        },
        || {
            noisy_view(
                &cameras[j],
                &renders[j],
                &i_from_j,
                scale,
                &warp_j,
                pose_error.quality,
                focal_factor(j, cfg, noise, seed),
                cfg,
                noise,
                &mut rng_j,
                &mut pts_j,
                &mut conf_j,
            )
        },
    );
    let c = cam.crop;
    (
        PairPointmap {
            camera_i: cam.camera_id.clone(),
            camera_j: cameras[j].camera_id.clone(),
            width: w,
            height: h,
            crop: [c[0] as f32, c[1] as f32, c[2] as f32, c[3] as f32],
            pts_i,
            pts_j,
            conf_i,
            conf_j,
        },
        scale,
        pose_error,
    )
}

/// Every directed pair (i, j), i ≠ j, in row-major order, in parallel.
pub(crate) fn all_pairs(
    cameras: &[SimCamera],
    poses: &[Se3],
    renders: &[Render],
    cfg: &PointmapNoise,
    noise: f64,
    seed: u64,
    k: usize,
) -> Vec<(usize, usize, PairPointmap, f64, PairPoseError)> {
    let n = cameras.len();
    let pairs: Vec<(usize, usize)> = (0..n)
        .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
        .collect();
    pairs
        .into_par_iter()
        .map(|(i, j)| {
            let (pm, s, pose_error) =
                pair_pointmap(i, j, cameras, poses, renders, cfg, noise, seed, k);
            (i, j, pm, s, pose_error)
        })
        .collect()
}

/// The metric point of a pointmap pixel of view v in v's frame from its true depth (tests and
/// callers that need the noise-free reference).
pub fn true_point(camera: &SimCamera, depth: f32, u: usize, v: usize) -> Vector3<f64> {
    f64::from(depth)
        * camera
            .pointmap_intrinsics()
            .unproject(&SimCamera::pointmap_pixel_centre(u, v))
}
