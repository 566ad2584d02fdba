//! World initialisation of a cold start (DESIGN §5.3): each person's depth per view by similar
//! triangles over the COCO bones, an anchor person, human-centric cameras, the scene's scale α
//! in closed form against them, α grown while anyone is behind a camera, and the fallbacks
//! (no pointmaps, or a failed scale) to the human-centric cameras.

use nalgebra::{Vector2, Vector3};

use super::humans::{PersonViews, ViewKeypoints};
use super::SolverError;
use crate::body::{BodyModel, BodyParams, BODY_AND_FEET_COUNT, DEFAULT_NUM_BETAS};
use crate::geometry::{PinholeCamera, Se3, So3};
use crate::observation::BodyInit;

/// The 18 COCO bones of the release's similar-triangle depth.
pub const COCO_BONES: [(usize, usize); 18] = [
    (5, 6),
    (5, 11),
    (6, 12),
    (11, 12),
    (5, 7),
    (7, 9),
    (6, 8),
    (8, 10),
    (11, 13),
    (13, 15),
    (15, 19),
    (12, 14),
    (14, 16),
    (16, 22),
    (0, 1),
    (0, 2),
    (1, 3),
    (2, 4),
];
const LEFT_HIP: usize = 11;
const RIGHT_HIP: usize = 12;
/// α grows by this factor while a person is behind a camera, at most [`MAX_ALPHA_BUMPS`] times.
pub const ALPHA_BUMP: f64 = 1.2;
/// Most times α is grown by [`ALPHA_BUMP`]; past that it is kept with someone still behind.
pub const MAX_ALPHA_BUMPS: usize = 10;

/// How the world initialisation sets α (the paper's Table S.1 ablation).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AlphaInit {
    /// Ours (DESIGN §5.3): the closed form against the human-centric cameras, then grown by
    /// [`ALPHA_BUMP`] while anyone is behind a camera.
    #[default]
    Ours,
    /// A fixed value instead, no growth: the ablation tests the value itself, and growing it
    /// would hand it back part of our initialisation. Only used with the scene's cameras
    /// (the human-centric fallback is metric, α = 1, either way).
    Fixed(f64),
}

/// Whose recipe places the people at initialisation.
///
/// The paper's initialisation rows (EgoHumans Table 3, EgoExo4D Table 2) were produced by the
/// release's recipe, so a simulator calibrated to them must be measured with it; ours removes
/// four of its errors and is what every solve starts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InitRecipe {
    /// DESIGN §5.3 as we read it: each view's own focal; the mean over the confident bones of
    /// their image-plane extents; the pelvis on the hips' ray; each person placed from their
    /// most confident view.
    #[default]
    Ours,
    /// The release's `init_human_params` to the letter: the reference camera's focal for every
    /// view; z = f · mean(L3D) / mean(L2D · [conf > 0]) over all 18 bones, plain 3D lengths
    /// (an unconfident bone counts as length 0 in the 2D mean, so occlusion pushes people
    /// away); the pelvis on the nose keypoint's ray; everyone the reference camera sees placed
    /// from it, the others from the first camera (in index order) that has a human-centric
    /// pose, through that pose, plus the release's `root_transl_compensator` (the body's
    /// rest-pelvis offset, rotated into the world). One difference remains: the anchor's
    /// confidence tie-break uses the summed detection scores, where the release keeps the
    /// last camera's keypoint-confidence sum.
    Release,
}

/// Where the initial cameras come from.
#[derive(Debug, Clone, PartialEq)]
pub enum InitSource {
    /// The scene alignment's cameras, scaled by α.
    Scene,
    /// Cameras from the anchor person alone (no pointmaps, or scale recovery failed: why).
    HumanCentric {
        /// Why the scene's cameras were not used, e.g. `no pointmaps`.
        reason: String,
    },
}

/// The initial world: cameras (`world_from_camera`, centres at the scene's scale, so the metric
/// centre is α·C), α, and every person's body in the metric world.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldInit {
    /// One `world_from_camera` per camera, in view order; the world is the reference camera's
    /// frame (the reference camera is the identity) and centres are at the scene's scale.
    pub world_from_camera: Vec<Se3>,
    /// Scene-to-metric scale α (> 0); 1 when the cameras are human-centric (already metric).
    pub alpha: f64,
    /// `(person id, body)` for every person that could be placed, in the metric world.
    pub people: Vec<(u32, BodyParams)>,
    /// Whether the cameras come from the scene alignment or the anchor person.
    pub source: InitSource,
    /// Person id of the anchor: seen by the reference camera and the most other views.
    pub anchor: u32,
    /// How many times α was grown by [`ALPHA_BUMP`] (at most [`MAX_ALPHA_BUMPS`]).
    pub alpha_bumps: usize,
}

/// A person as one camera sees them at initialisation.
#[derive(Debug, Clone)]
struct Placement {
    camera: usize,
    /// Body-to-camera rotation (the init's global orientation).
    body_to_camera: So3,
    /// Pelvis in the camera frame, metres.
    pelvis: Vector3<f64>,
    params: BodyParams,
    score: f64,
}

fn params_from_init(init: &BodyInit) -> Result<BodyParams, SolverError> {
    let mut p = BodyParams::rest(init.betas.len().clamp(1, DEFAULT_NUM_BETAS));
    for (b, v) in p.betas.iter_mut().zip(&init.betas) {
        *b = *v as f64;
    }
    let body_pose: Vec<f64> = init.body_pose.iter().map(|&x| x as f64).collect();
    p.set_body_pose(&body_pose)?;
    if !init.hand_pose.is_empty() {
        let hand_pose: Vec<f64> = init.hand_pose.iter().map(|&x| x as f64).collect();
        p.set_hand_pose(&hand_pose)?;
    }
    Ok(p)
}

/// A view's body initialisation as the placements use it: the body's parameters with a zero
/// global orientation, its body-to-camera rotation and its body and foot keypoints (body
/// frame); `None` without an initialisation.
fn body_from_init(
    model: &BodyModel,
    view: &ViewKeypoints,
) -> Result<Option<(BodyParams, So3, crate::body::Keypoints)>, SolverError> {
    let Some(init) = &view.init else {
        return Ok(None);
    };
    let mut params = params_from_init(init)?;
    let body_to_camera = So3::exp(&Vector3::new(
        init.global_orient[0] as f64,
        init.global_orient[1] as f64,
        init.global_orient[2] as f64,
    ));
    params.pose[0] = Vector3::zeros();
    let indices: Vec<usize> = (0..BODY_AND_FEET_COUNT).collect();
    let kp3 = model.keypoints(&params, &indices)?;
    Ok(Some((params, body_to_camera, kp3)))
}

/// Similar triangles: z = f · mean(L3D) / mean(L2D) over the bones whose two keypoints are
/// confident, with L3D the bones' image-plane extent under the init's orientation; the pelvis
/// from the hips' midpoint ray plus the body's own hip-to-pelvis offset.
fn place(
    model: &BodyModel,
    view: &ViewKeypoints,
    focal: f64,
    principal_point: Vector2<f64>,
) -> Result<Option<Placement>, SolverError> {
    let Some((params, body_to_camera, kp3)) = body_from_init(model, view)? else {
        return Ok(None);
    };
    let joints = model.forward(&params, false)?.joints;
    let (mut l3, mut l2, mut n) = (0.0, 0.0, 0);
    for &(a, b) in &COCO_BONES {
        let (ka, kb) = (&view.keypoints[a], &view.keypoints[b]);
        if ka.1 > 0.0 && kb.1 > 0.0 && kp3.available[a] && kp3.available[b] {
            // The bone's extent parallel to the image plane, from the init's orientation in
            // this camera: the release divides plain 3D lengths, which overestimates the depth
            // by the bones' foreshortening (≈ 8 % for a standing person seen from the side).
            let bone = body_to_camera.act(&(kp3.positions[a] - kp3.positions[b]));
            l3 += bone.xy().norm();
            l2 += (ka.0 - kb.0).norm();
            n += 1;
        }
    }
    if n == 0 || l2 <= 0.0 {
        return Ok(None);
    }
    let z = focal * l3 / l2;
    let (lh, rh) = (&view.keypoints[LEFT_HIP], &view.keypoints[RIGHT_HIP]);
    let (pixel, offset) = if lh.1 > 0.0 && rh.1 > 0.0 {
        // Hips' midpoint, then the body's own offset from it to the pelvis joint.
        let mid3 = (kp3.positions[LEFT_HIP] + kp3.positions[RIGHT_HIP]) / 2.0;
        ((lh.0 + rh.0) / 2.0, body_to_camera.act(&(joints[0] - mid3)))
    } else {
        // No hips: the mean of the confident body keypoints and the body's mean keypoint.
        let seen: Vec<usize> = (0..BODY_AND_FEET_COUNT)
            .filter(|&k| view.keypoints[k].1 > 0.0 && kp3.available[k])
            .collect();
        let m2 = seen
            .iter()
            .map(|&k| view.keypoints[k].0)
            .sum::<Vector2<f64>>()
            / seen.len() as f64;
        let m3 = seen.iter().map(|&k| kp3.positions[k]).sum::<Vector3<f64>>() / seen.len() as f64;
        (m2, body_to_camera.act(&(joints[0] - m3)))
    };
    let ray = PinholeCamera {
        focal,
        principal_point,
    }
    .unproject(&pixel);
    Ok(Some(Placement {
        camera: view.camera,
        body_to_camera,
        pelvis: z * ray + offset,
        params,
        score: view.score,
    }))
}

/// The release's similar triangles ([`InitRecipe::Release`]): z = f · mean(L3D) /
/// mean(L2D · [conf > 0]) over all 18 bones with plain 3D lengths, the pelvis on the nose's
/// ray (the mean of the confident body keypoints when the nose is not finite).
fn place_release(
    model: &BodyModel,
    view: &ViewKeypoints,
    focal: f64,
    principal_point: Vector2<f64>,
) -> Result<Option<Placement>, SolverError> {
    let Some((params, body_to_camera, kp3)) = body_from_init(model, view)? else {
        return Ok(None);
    };
    let (mut l3, mut l2) = (0.0, 0.0);
    for &(a, b) in &COCO_BONES {
        l3 += (kp3.positions[a] - kp3.positions[b]).norm();
        let (ka, kb) = (&view.keypoints[a], &view.keypoints[b]);
        if ka.1 > 0.0 && kb.1 > 0.0 {
            l2 += (ka.0 - kb.0).norm();
        }
    }
    if !(l2 > 0.0 && l3 > 0.0) {
        return Ok(None);
    }
    // Both means divide by the same 18.
    let z = focal * l3 / l2;
    let nose = view.keypoints[0].0;
    let pixel = if nose.iter().all(|x| x.is_finite()) {
        nose
    } else {
        let seen: Vec<Vector2<f64>> = view.keypoints[..BODY_AND_FEET_COUNT]
            .iter()
            .filter(|k| k.1 > 0.0)
            .map(|k| k.0)
            .collect();
        if seen.is_empty() {
            return Ok(None);
        }
        seen.iter().sum::<Vector2<f64>>() / seen.len() as f64
    };
    let ray = PinholeCamera {
        focal,
        principal_point,
    }
    .unproject(&pixel);
    Ok(Some(Placement {
        camera: view.camera,
        body_to_camera,
        pelvis: z * ray,
        params,
        score: view.score,
    }))
}

/// The world initialisation. `focals` and `principal_point` are the pointmap-pixel intrinsics
/// (from the scene alignment, or the last solve); `scene_cameras` the scene's `world_from_camera`
/// at its own scale, `None` without pointmaps. The world frame is the reference camera's.
pub fn initialise_world(
    model: &BodyModel,
    people: &[PersonViews],
    focals: &[f64],
    principal_point: Vector2<f64>,
    scene_cameras: Option<&[Se3]>,
    reference_camera: usize,
    camera_ids: &[String],
) -> Result<WorldInit, SolverError> {
    initialise_world_with(
        model,
        people,
        focals,
        principal_point,
        scene_cameras,
        reference_camera,
        camera_ids,
        AlphaInit::Ours,
        InitRecipe::Ours,
    )
}

/// [`initialise_world`] with a choice of α's initialisation and of the recipe.
#[allow(
    clippy::too_many_arguments,
    reason = "initialise_world's inputs and the ablation's and recipe's choices"
)]
pub fn initialise_world_with(
    model: &BodyModel,
    people: &[PersonViews],
    focals: &[f64],
    principal_point: Vector2<f64>,
    scene_cameras: Option<&[Se3]>,
    reference_camera: usize,
    camera_ids: &[String],
    alpha_init: AlphaInit,
    recipe: InitRecipe,
) -> Result<WorldInit, SolverError> {
    let n = focals.len();
    let reference_focal = focals.get(reference_camera).copied().ok_or_else(|| {
        SolverError::Scale(format!(
            "reference camera {reference_camera} has no focal ({n} cameras)"
        ))
    })?;
    // Every person's placements per camera.
    let mut placements: Vec<(u32, Vec<Placement>)> = Vec::new();
    for person in people {
        let mut list = Vec::new();
        for view in &person.views {
            let placed = match recipe {
                InitRecipe::Ours => place(model, view, focals[view.camera], principal_point)?,
                InitRecipe::Release => {
                    place_release(model, view, reference_focal, principal_point)?
                }
            };
            if let Some(p) = placed {
                list.push(p);
            }
        }
        placements.push((person.person_id, list));
    }
    // Anchor: seen by the reference camera, then by the most views, then the most confidence.
    let anchor = placements
        .iter()
        .filter(|(_, l)| l.iter().any(|p| p.camera == reference_camera) && l.len() >= 2)
        .max_by(|a, b| {
            a.1.len().cmp(&b.1.len()).then(
                a.1.iter()
                    .map(|p| p.score)
                    .sum::<f64>()
                    .total_cmp(&b.1.iter().map(|p| p.score).sum::<f64>()),
            )
        })
        .ok_or_else(|| SolverError::NoAnchor {
            camera: camera_ids
                .get(reference_camera)
                .cloned()
                .unwrap_or_default(),
        })?;
    let anchor_id = anchor.0;
    let at_ref = anchor
        .1
        .iter()
        .find(|p| p.camera == reference_camera)
        .ok_or_else(|| SolverError::NoAnchor {
            camera: camera_ids
                .get(reference_camera)
                .cloned()
                .unwrap_or_default(),
        })?;
    // Human-centric cameras in the reference camera's frame (metric).
    let mut human_cameras: Vec<Option<Se3>> = vec![None; n];
    for p in &anchor.1 {
        let rotation = at_ref.body_to_camera.compose(&p.body_to_camera.inverse());
        let centre = at_ref.pelvis - rotation.act(&p.pelvis);
        human_cameras[p.camera] = Some(Se3::new(rotation, centre));
    }
    let human_centric = |reason: String| -> Result<(Vec<Se3>, f64, InitSource), SolverError> {
        let cams = human_cameras
            .iter()
            .enumerate()
            .map(|(c, h)| {
                h.ok_or_else(|| {
                    SolverError::Scale(format!(
                        "{reason}, and camera `{}` does not see the anchor person {anchor_id}",
                        camera_ids.get(c).cloned().unwrap_or_default()
                    ))
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok((cams, 1.0, InitSource::HumanCentric { reason }))
    };
    let (cameras, mut alpha, source) = match scene_cameras {
        None => human_centric("no pointmaps".into())?,
        Some(scene) => {
            // Re-centre the scene on the reference camera, then α by least squares over the
            // cameras that see the anchor (two cameras: the ratio of their distances).
            let to_ref = scene[reference_camera].inverse();
            let recentred: Vec<Se3> = scene.iter().map(|c| to_ref.compose(c)).collect();
            let pairs: Vec<(Vector3<f64>, Vector3<f64>)> = (0..n)
                .filter(|&c| c != reference_camera)
                .filter_map(|c| human_cameras[c].map(|h| (recentred[c].translation, h.translation)))
                .collect();
            let alpha = if let AlphaInit::Fixed(a) = alpha_init {
                a
            } else if pairs.len() == 1 {
                pairs[0].1.norm() / pairs[0].0.norm()
            } else {
                let num: f64 = pairs.iter().map(|(s, h)| s.dot(h)).sum();
                let den: f64 = pairs.iter().map(|(s, _)| s.norm_squared()).sum();
                num / den
            };
            if pairs.is_empty() || !(alpha.is_finite() && alpha > 0.0) {
                human_centric(format!("scale recovery failed (α = {alpha})"))?
            } else {
                (recentred, alpha, InitSource::Scene)
            }
        }
    };
    if matches!(source, InitSource::HumanCentric { .. }) {
        // Centres are metric already.
        alpha = 1.0;
    }
    // People: each from its best view (ours) or from the reference camera (the release's),
    // then grow α while anyone is behind a camera.
    let mut bumps = 0;
    let people_at = |cameras: &[Se3], alpha: f64| -> Vec<(u32, BodyParams, Vector3<f64>)> {
        placements
            .iter()
            .filter_map(|(id, list)| {
                let placed = match recipe {
                    InitRecipe::Ours => {
                        let best = list.iter().max_by(|a, b| a.score.total_cmp(&b.score))?;
                        body_in_world(model, best, &cameras[best.camera], alpha)?
                    }
                    InitRecipe::Release => release_body_in_world(
                        model,
                        list,
                        reference_camera,
                        &cameras[reference_camera],
                        alpha,
                        &human_cameras,
                    )?,
                };
                Some((*id, placed.0, placed.1))
            })
            .collect()
    };
    let mut placed = people_at(&cameras, alpha);
    let grows =
        matches!(alpha_init, AlphaInit::Ours) || matches!(source, InitSource::HumanCentric { .. });
    while grows
        && bumps < MAX_ALPHA_BUMPS
        && placed.iter().any(|(_, _, p)| {
            cameras
                .iter()
                .any(|c| c.rotation.inverse().act(&(p - alpha * c.translation)).z <= 0.0)
        })
    {
        alpha *= ALPHA_BUMP;
        bumps += 1;
        placed = people_at(&cameras, alpha);
    }
    Ok(WorldInit {
        world_from_camera: cameras,
        alpha,
        people: placed.into_iter().map(|(id, p, _)| (id, p)).collect(),
        source,
        anchor: anchor_id,
        alpha_bumps: bumps,
    })
}

/// The release's placement of one person: from the reference camera when it sees them,
/// otherwise from the first camera (in index order) that sees them and has a human-centric
/// pose, through that metric pose, with the release's `root_transl_compensator` added (the
/// rest pelvis under the camera-frame orientation, rotated into the world).
fn release_body_in_world(
    model: &BodyModel,
    list: &[Placement],
    reference_camera: usize,
    reference: &Se3,
    alpha: f64,
    human_cameras: &[Option<Se3>],
) -> Option<(BodyParams, Vector3<f64>)> {
    if let Some(at_ref) = list.iter().find(|p| p.camera == reference_camera) {
        return body_in_world(model, at_ref, reference, alpha);
    }
    let mut other: Vec<&Placement> = list.iter().collect();
    other.sort_by_key(|p| p.camera);
    let (placement, camera) = other.into_iter().find_map(|p| {
        human_cameras
            .get(p.camera)
            .copied()
            .flatten()
            .map(|c| (p, c))
    })?;
    let rest_pelvis = model
        .forward(
            &BodyParams {
                transl: Vector3::zeros(),
                pose: {
                    let mut pose = placement.params.pose;
                    pose[0] = placement.body_to_camera.log();
                    pose
                },
                ..placement.params.clone()
            },
            false,
        )
        .ok()?
        .joints[0];
    let mut shifted = placement.clone();
    shifted.pelvis += rest_pelvis;
    body_in_world(model, &shifted, &camera, 1.0)
}

/// A placement carried into the world through its camera (`world_from_camera` at the scene's
/// scale, metric = α × scene): the body's parameters and its pelvis, metres.
fn body_in_world(
    model: &BodyModel,
    placement: &Placement,
    camera: &Se3,
    alpha: f64,
) -> Option<(BodyParams, Vector3<f64>)> {
    let pelvis = camera.rotation.act(&placement.pelvis) + alpha * camera.translation;
    let mut params = placement.params.clone();
    params.pose[0] = camera.rotation.compose(&placement.body_to_camera).log();
    let rest_pelvis = model
        .forward(
            &BodyParams {
                transl: Vector3::zeros(),
                ..params.clone()
            },
            false,
        )
        .ok()?
        .joints[0];
    params.transl = pelvis - rest_pelvis;
    Some((params, pelvis))
}

/// Places one person the cameras already know (a newcomer at a warm timestamp) by similar
/// triangles in the most confident view that has a body initialisation, in front of that
/// camera. `world_from_camera` at the scene's scale, metric = α × scene; focals and the
/// principal point in pointmap pixels. `None` when no view can place the person.
pub fn place_person(
    model: &BodyModel,
    person: &PersonViews,
    focals: &[f64],
    principal_point: Vector2<f64>,
    world_from_camera: &[Se3],
    alpha: f64,
) -> Result<Option<BodyParams>, SolverError> {
    let mut best: Option<Placement> = None;
    for view in &person.views {
        let (Some(&focal), Some(_)) = (focals.get(view.camera), world_from_camera.get(view.camera))
        else {
            continue;
        };
        if let Some(p) = place(model, view, focal, principal_point)? {
            if p.pelvis.z > 0.0 && best.as_ref().is_none_or(|b| p.score > b.score) {
                best = Some(p);
            }
        }
    }
    Ok(best.and_then(|p| {
        body_in_world(model, &p, &world_from_camera[p.camera], alpha).map(|(params, _)| params)
    }))
}
