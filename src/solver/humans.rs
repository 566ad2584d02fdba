//! L_Humans (DESIGN §5.2): 2D keypoints of every person in every view against the projections
//! of the body's COCO-WholeBody keypoints through the cameras at metric scale, with the
//! release's weights, confidence handling and normalisation, and its shape prior — as
//! weighted residuals with analytic Jacobians for the solvers. Two options go beyond the
//! release: where the shape prior is centred ([`ShapePrior`]) and a robust kernel on the
//! keypoint terms ([`HumanKernel`]); `ShapePrior::Zero` with `HumanKernel::Squared` is the
//! release's L_Humans.
//!
//! # The shape prior's centre
//!
//! The prior is [`SHAPE_PRIOR_WEIGHT`] · mean((β − μ)²). The release's μ = 0 puts every
//! person at the mean shape's height, and since the keypoints cannot tell a body's size from
//! α's, the world's metric scale with them; the default μ is the detections' body-init betas
//! (their median over the views), with a weak prior on the body poses centred on the
//! detections' too ([`POSE_PRIOR_RATIO`]): a freely fitted pose is more compact than the true
//! one and shrinks the world with it. See [`ShapePrior`] for the measurements.
//!
//! # Robust kernels
//!
//! The release's keypoint term is squared, so one confident but wrong detection (a swapped
//! left/right limb, a keypoint on another person) pulls the body, and through it the cameras,
//! by a share of its error that does not shrink with its size. [`HumanKernel`] replaces each
//! keypoint's squared normalised error s = ‖π(J) − x‖² / b_ch² by ρ(s):
//!
//! L_Humans = Σ_h mean_{c,j} [ w_ch · k_j · conf_chj · ρ(‖π_c(J_hj) − x_chj‖² / b_ch²) ] + prior
//!
//! with σ the kernel's `scale` in the same normalised units, a fraction of the person's box
//! height (σ = 0.05: 5 % of it, about 9 cm on a standing adult):
//!
//! | kernel | ρ(s) | ρ'(s) (IRLS weight) |
//! |---|---|---|
//! | `Squared` | s | 1 |
//! | `Huber { scale: σ }` | s if s ≤ σ², else 2σ√s − σ² | 1 if s ≤ σ², else σ/√s |
//! | `GemanMcClure { scale: σ }` | σ² s / (σ² + s) | σ⁴ / (σ² + s)² |
//!
//! Why these: all three equal s to first order at s = 0 (ρ(0) = 0, ρ'(0) = 1), so an inlier
//! costs what it costs in the release and the stage weights (5, 10) keep their meaning against
//! L_Places. Huber's cost grows only linearly in the error beyond σ (an outlier still pulls,
//! with a bounded force); Geman–McClure's is bounded by σ² (a gross outlier's pull falls as
//! 1/error³, it is all but ignored), which is what detections that are plainly wrong need;
//! it is not convex, so it relies on the world initialisation's start being near. Written in
//! s = r², ρ is concave for both (ρ'' ≤ 0), so the weighted squares ρ'(s₀) · s majorise ρ(s)
//! up to a constant at the current residual s₀: that is the IRLS the fast solver runs.
//!
//! The fast solver (Gauss–Newton / Levenberg–Marquardt) uses the residual
//! r = √(w · ρ'(s₀)) (π(J) − x) with s₀ the residual's current value, recomputed every time the
//! normal equations are built, so Jᵀr is exactly half the gradient of the robust objective
//! and JᵀJ its IRLS curvature (ρ'' is left out: it is ≤ 0, and adding it would make H
//! indefinite near outliers). The steps are accepted or rejected on the robust objective
//! itself ([`person_loss`]). The reference mode's Adam differentiates the same ρ through the
//! same residuals.
//!
//! Choosing σ (`examples/robust_kernel`, rig4 cold fast solves, seeds 0–9, 512×288): with 15 %
//! of the confident body keypoints moved by 30 % of the box height, W-MPJPE is 0.375 m
//! squared, 0.155 m with Huber 0.05 and 0.085 m with Geman–McClure 0.1; on the preset's own
//! errors all three are within 0.4 % (0.079 m; TE 0.144 / 0.147 / 0.150 m). A smaller
//! Geman–McClure scale loses the world initialisation's basin: at 0.03 most keypoints start
//! beyond the scale, their pull all but vanishes, and W-MPJPE is 0.46 m even without
//! outliers (256×144). Geman–McClure 0.1 is the choice for detections with gross outliers.

use nalgebra::{Matrix2x3, Matrix3, Vector2, Vector3};

use crate::body::{
    coco_wholebody_keypoint_weight, BodyModel, BodyParams, KeypointJacobians, Keypoints,
    BODY_AND_FEET_COUNT,
};
use crate::geometry::{hat, So3};
use crate::observation::{CameraObservation, PersonObservation};

/// Keypoints with confidence below this get weight 0 (the release's threshold).
pub const MIN_CONFIDENCE: f64 = 0.5;
/// Weight of the shape prior mean((β − μ)²) (μ its centre, [`ShapePrior`]).
pub const SHAPE_PRIOR_WEIGHT: f64 = 1.0;

/// Weight of the body-pose prior of [`ShapePrior::BodyInit`] relative to the shape prior's:
/// the body prior is SHAPE_PRIOR_WEIGHT · (Σ (β − μ)² + POSE_PRIOR_RATIO · Σ_j ‖θ_j − θ̄_j‖²) / N,
/// N everyone's betas, θ̄ the body initialisations' body poses (see [`ShapePrior`] for why and
/// for the measurements that set it).
pub const POSE_PRIOR_RATIO: f64 = 0.01;

/// The kernel ρ on L_Humans' keypoint terms (see the [module doc](self)): the default
/// `Squared` is the release's objective. `scale` is σ in normalised units (pixel error over
/// the person's box height b_ch): 0.05 is 5 % of the box height.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum HumanKernel {
    /// ρ(s) = s: the release's squared loss.
    #[default]
    Squared,
    /// ρ(s) = σ² s / (σ² + s): quadratic near 0, bounded by σ².
    GemanMcClure {
        /// σ, a fraction of the person's box height (> 0).
        scale: f64,
    },
    /// ρ(s) = s for s ≤ σ², 2σ√s − σ² beyond: linear in the error beyond σ.
    Huber {
        /// σ, a fraction of the person's box height (> 0).
        scale: f64,
    },
}

impl HumanKernel {
    /// The kernel's name on command lines: `squared`, `geman-mcclure`, `huber`.
    pub fn name(&self) -> &'static str {
        match self {
            HumanKernel::Squared => "squared",
            HumanKernel::GemanMcClure { .. } => "geman-mcclure",
            HumanKernel::Huber { .. } => "huber",
        }
    }

    /// σ, `None` for `Squared`.
    pub fn scale(&self) -> Option<f64> {
        match *self {
            HumanKernel::Squared => None,
            HumanKernel::GemanMcClure { scale } | HumanKernel::Huber { scale } => Some(scale),
        }
    }

    /// Whether this is the release's squared loss.
    pub fn is_squared(&self) -> bool {
        matches!(self, HumanKernel::Squared)
    }

    /// Refuses a scale that is not finite and positive (ρ would be NaN or a step function).
    pub fn check(&self) -> Result<(), String> {
        match self.scale() {
            Some(scale) if !(scale.is_finite() && scale > 0.0) => Err(format!(
                "the {} kernel's scale must be finite and positive, not {scale}",
                self.name()
            )),
            _ => Ok(()),
        }
    }

    /// ρ(s) of a squared normalised residual s ≥ 0.
    pub fn rho(&self, s: f64) -> f64 {
        match *self {
            HumanKernel::Squared => s,
            HumanKernel::GemanMcClure { scale } => {
                let c = scale * scale;
                c * s / (c + s)
            }
            HumanKernel::Huber { scale } => {
                if s <= scale * scale {
                    s
                } else {
                    2.0 * scale * s.sqrt() - scale * scale
                }
            }
        }
    }

    /// ρ'(s), the IRLS weight of a residual at s: 1 for `Squared` (exactly, so that a
    /// weighted residual keeps its bits).
    pub fn weight(&self, s: f64) -> f64 {
        match *self {
            HumanKernel::Squared => 1.0,
            HumanKernel::GemanMcClure { scale } => {
                let c = scale * scale;
                let d = c + s;
                c * c / (d * d)
            }
            HumanKernel::Huber { scale } => {
                if s <= scale * scale {
                    1.0
                } else {
                    scale / s.sqrt()
                }
            }
        }
    }

    /// ρ''(s): ≤ 0 for every kernel (ρ is concave in s), the reason the IRLS weights
    /// majorise ρ; kept to test [`Self::weight`] and to document that.
    pub fn weight_derivative(&self, s: f64) -> f64 {
        match *self {
            HumanKernel::Squared => 0.0,
            HumanKernel::GemanMcClure { scale } => {
                let c = scale * scale;
                let d = c + s;
                -2.0 * c * c / (d * d * d)
            }
            HumanKernel::Huber { scale } => {
                if s <= scale * scale {
                    0.0
                } else {
                    -0.5 * scale / (s * s.sqrt())
                }
            }
        }
    }
}

impl std::fmt::Display for HumanKernel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.scale() {
            None => f.write_str(self.name()),
            Some(scale) => write!(f, "{}:{scale}", self.name()),
        }
    }
}

impl std::str::FromStr for HumanKernel {
    type Err = String;

    /// `squared`, `geman-mcclure:SCALE` or `huber:SCALE`, SCALE in box heights (0.05 = 5 %).
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let text = text.trim();
        let (name, scale) = match text.split_once(':') {
            Some((name, scale)) => (name.trim(), Some(scale.trim())),
            None => (text, None),
        };
        let usage = "expected squared, geman-mcclure:SCALE or huber:SCALE (SCALE a fraction of \
                     the person's box height, e.g. geman-mcclure:0.05)";
        let parse_scale = |scale: Option<&str>| -> Result<f64, String> {
            let Some(scale) = scale else {
                return Err(format!(
                    "`{text}`: the {name} kernel needs a scale; {usage}"
                ));
            };
            scale
                .parse::<f64>()
                .map_err(|_| format!("`{text}`: the scale `{scale}` is not a number; {usage}"))
        };
        let kernel = match name.to_ascii_lowercase().replace('_', "-").as_str() {
            "squared" => match scale {
                None => HumanKernel::Squared,
                Some(_) => return Err(format!("`{text}`: the squared kernel takes no scale")),
            },
            "geman-mcclure" | "gm" => HumanKernel::GemanMcClure {
                scale: parse_scale(scale)?,
            },
            "huber" => HumanKernel::Huber {
                scale: parse_scale(scale)?,
            },
            _ => return Err(format!("unknown human kernel `{text}`: {usage}")),
        };
        kernel.check().map_err(|e| format!("`{text}`: {e}"))?;
        Ok(kernel)
    }
}

/// One person's keypoints in one view, mapped to the view's pointmap pixel frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewKeypoints {
    /// Index of the view's camera, in view order.
    pub camera: usize,
    /// (u, v) in pointmap pixels and the confidence, per COCO-WholeBody keypoint.
    pub keypoints: Vec<(Vector2<f64>, f64)>,
    /// Bounding-box height b_ch, pointmap pixels.
    pub bbox_height: f64,
    /// w_ch: mean confidence over the 23 body and foot keypoints.
    pub score: f64,
    /// The HMR-style body initialisation of this detection, if any (camera frame).
    pub init: Option<crate::observation::BodyInit>,
}

/// Everything observed of one person across the views.
#[derive(Debug, Clone, PartialEq)]
pub struct PersonViews {
    /// The person's id, the same in every view.
    pub person_id: u32,
    /// The person's keypoints in each camera that detects them, in camera order.
    pub views: Vec<ViewKeypoints>,
}

/// Maps a view's detections into pointmap pixels with the camera's crop (sx, sy, ox, oy) and
/// the pointmap size, zeroing the confidence of keypoints outside the pointmap or below
/// [`MIN_CONFIDENCE`] and of non-finite ones.
pub fn view_keypoints(
    camera: usize,
    person: &PersonObservation,
    crop: [f64; 4],
    width: usize,
    height: usize,
) -> ViewKeypoints {
    let [sx, sy, ox, oy] = crop;
    let keypoints: Vec<(Vector2<f64>, f64)> = person
        .keypoints
        .iter()
        .map(|k| {
            let (u, v, c) = (k[0] as f64, k[1] as f64, k[2] as f64);
            let p = Vector2::new(sx * u - ox, sy * v - oy);
            let inside = p.x >= 0.0 && p.y >= 0.0 && p.x < width as f64 && p.y < height as f64;
            let ok =
                p.iter().all(|x| x.is_finite()) && c.is_finite() && c >= MIN_CONFIDENCE && inside;
            (
                if ok { p } else { Vector2::zeros() },
                if ok { c } else { 0.0 },
            )
        })
        .collect();
    let body = keypoints.iter().take(BODY_AND_FEET_COUNT);
    let n = body.len().max(1) as f64;
    let score = keypoints
        .iter()
        .take(BODY_AND_FEET_COUNT)
        .map(|k| k.1)
        .sum::<f64>()
        / n;
    let bbox_height = (sy * (person.bbox[3] - person.bbox[1]) as f64).abs();
    ViewKeypoints {
        camera,
        keypoints,
        bbox_height,
        score,
        init: person.body_init.clone(),
    }
}

/// Gathers every person's views from the cameras' observations; `crops[c]` maps camera c's
/// image pixels to pointmap pixels, and a keypoint outside the pointmap's `(width, height)`
/// ([`SceneProblem::pointmap_size`](crate::scene::SceneProblem::pointmap_size), not its grid)
/// counts as unseen.
pub fn people_views(
    cameras: &[CameraObservation],
    crops: &[[f64; 4]],
    (width, height): (usize, usize),
) -> Vec<PersonViews> {
    let mut people: Vec<PersonViews> = Vec::new();
    for (c, cam) in cameras.iter().enumerate() {
        for person in &cam.people {
            let view = view_keypoints(c, person, crops[c], width, height);
            match people.iter_mut().find(|p| p.person_id == person.person_id) {
                Some(p) => p.views.push(view),
                None => people.push(PersonViews {
                    person_id: person.person_id,
                    views: vec![view],
                }),
            }
        }
    }
    people.sort_by_key(|p| p.person_id);
    people
}

/// A camera for the human terms: `world_from_camera` rotation R and centre C at the scene's
/// scale, the scale α to metric, and the focal f (pointmap pixels) with the principal point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricCamera {
    /// Rotation R of `world_from_camera`.
    pub rotation: So3,
    /// Camera centre C in the world at the scene's scale; the metric centre is α·C.
    pub centre: Vector3<f64>,
    /// Focal length f, pointmap pixels.
    pub focal: f64,
    /// Principal point (u, v), pointmap pixels.
    pub principal_point: Vector2<f64>,
}

/// A projection and its derivatives with respect to the world point, the camera's local
/// rotation δ (R ← R exp(δ)), its centre C, α, and log g (g = 1/f).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HumanProjection {
    /// The projection (u, v), pointmap pixels.
    pub pixel: Vector2<f64>,
    /// ∂pixel/∂J, J the metric world point.
    pub d_point: Matrix2x3<f64>,
    /// ∂pixel/∂δ, δ the camera's local rotation (R ← R exp(δ)).
    pub d_rotation: Matrix2x3<f64>,
    /// ∂pixel/∂C, C the camera centre at the scene's scale.
    pub d_centre: Matrix2x3<f64>,
    /// ∂pixel/∂α.
    pub d_alpha: Vector2<f64>,
    /// ∂pixel/∂log g, g = 1/f.
    pub d_log_g: Vector2<f64>,
}

/// Projects a metric world point: p = Rᵀ (J − α C), pixel = f (p.x/p.z, p.y/p.z) + pp.
/// `None` behind the camera.
pub fn project(camera: &MetricCamera, alpha: f64, point: &Vector3<f64>) -> Option<HumanProjection> {
    let rt = camera.rotation.matrix().transpose();
    let p = rt * (point - alpha * camera.centre);
    if p.z.is_nan() || p.z <= 1e-9 {
        return None;
    }
    let f = camera.focal;
    let iz = 1.0 / p.z;
    let d_pixel = Matrix2x3::new(
        f * iz,
        0.0,
        -f * p.x * iz * iz,
        0.0,
        f * iz,
        -f * p.y * iz * iz,
    );
    let normalised = Vector2::new(p.x * iz, p.y * iz);
    Some(HumanProjection {
        pixel: f * normalised + camera.principal_point,
        d_point: d_pixel * rt,
        // R exp(δ): p = exp(−δ) Rᵀ (J − αC) ≈ p + [p]× δ.
        d_rotation: d_pixel * hat(&p),
        d_centre: -alpha * d_pixel * rt,
        d_alpha: -(d_pixel * (rt * camera.centre)),
        d_log_g: -f * normalised,
    })
}

/// Which keypoints a stage uses: body and feet (0–22) or all 133.
pub fn stage_keypoints(all: bool) -> Vec<usize> {
    (0..if all {
        crate::body::COCO_WHOLEBODY_COUNT
    } else {
        BODY_AND_FEET_COUNT
    })
        .collect()
}

/// The weight of keypoint residual (view, keypoint index k) of a person in L_Humans' sum:
/// w_ch k_j conf / b_ch² / (C·K) — "mean over c, j" with C the camera count and K the stage's
/// keypoint count.
pub fn residual_weight(
    view: &ViewKeypoints,
    k: usize,
    num_cameras: usize,
    num_keypoints: usize,
) -> f64 {
    let conf = view.keypoints.get(k).map_or(0.0, |x| x.1);
    if conf <= 0.0 || view.bbox_height <= 0.0 {
        return 0.0;
    }
    view.score * coco_wholebody_keypoint_weight(k) * conf
        / (view.bbox_height * view.bbox_height)
        / (num_cameras * num_keypoints) as f64
}

/// L_Humans of one person (without the shape prior), given the body's keypoints, with the
/// kernel ρ on each keypoint's squared normalised error.
pub fn person_loss(
    person: &PersonViews,
    keypoints: &Keypoints,
    cameras: &[MetricCamera],
    alpha: f64,
    num_keypoints: usize,
    kernel: HumanKernel,
) -> f64 {
    let mut loss = 0.0;
    for view in &person.views {
        let b2 = view.bbox_height * view.bbox_height;
        for (row, &k) in keypoints.indices.iter().enumerate() {
            let w = residual_weight(view, k, cameras.len(), num_keypoints);
            if w == 0.0 || !keypoints.available[row] {
                continue;
            }
            let projected = project(&cameras[view.camera], alpha, &keypoints.positions[row]);
            // A keypoint behind the camera costs as if its error were the box height (s = 1);
            // it keeps the loss finite and pushes the body forward through the other terms.
            if kernel.is_squared() {
                // The release's sum, operation for operation (w already holds 1/b²).
                match projected {
                    Some(p) => loss += w * (p.pixel - view.keypoints[k].0).norm_squared(),
                    None => loss += w * b2,
                }
            } else {
                // w ‖e‖² = (w b²) s, so the robust term is (w b²) ρ(s).
                let s = match projected {
                    Some(p) => (p.pixel - view.keypoints[k].0).norm_squared() / b2,
                    None => 1.0,
                };
                loss += w * b2 * kernel.rho(s);
            }
        }
    }
    loss
}

/// Where the body prior is centred: the shape prior mean((β − μ)²) and, with the default
/// `BodyInit`, a prior on the 21 body joints' rotations too.
///
/// Multi-view keypoints fix a body's proportions at best, never its size: scaling α and every
/// body together moves no projection, so a body's metric height, and with it the world's
/// scale, is wherever the prior's centre puts it. And the keypoint term, divided by b_ch² and
/// by cameras × keypoints, is weak on the betas: at a solved rig4 timestamp its curvature per
/// beta is 0–4 % of the prior's (`examples/scale_bias --curvature`), so the betas end at the
/// centre whatever the prior's weight (`examples/scale_bias`, rig4 128×72, seeds 100–111:
/// the shape prior's weight × 0.01 and × 0.001 leave the final heights within 0.5 % and the
/// mean |scale error| at 3.2 %). Centred on zero (the release) every person ends at the mean
/// shape's height and the world is scaled by mean / true height: 0.91 for a 95th-percentile
/// person, 1.116 for a 5th (rig4 256×144, keypoint σ 2–6 px, seeds 100–111, 1–4 people: mean
/// |scale error| 6.1 %, worst 16.9 %, 5 of 48 scenes with a final TE worse than the
/// initialisation's; body-init shape centre: 2.9 %, 9.0 %, none).
///
/// # The body-pose prior
///
/// With the shapes at the body-init centre the final heights are within 0.5 % of the truth
/// on average, yet the world came out 2.9 % small (mean Sim(3) scale 0.971, rig4 128×72,
/// seeds 100–111, 48 scenes): the joint stage that frees the body poses shrinks it (stage 1
/// ends at 1.009; holding θ in stage 3 ends at 0.998). A pose fitted freely to noisy
/// keypoints is more compact than the true one: its error bends limbs and trunk away from
/// their extension in every direction, and a bend only ever shortens the body's extent (the
/// final posed bodies' RMS keypoint spread was 0.980 of the truth's, 0.989 with exact shapes
/// and clean pairs), so the cameras move closer to match the keypoints' extent and the
/// world shrinks with the body. It is the converged minimum's bias: the reference mode's Adam
/// stops short of it. `BodyInit` adds POSE_PRIOR_RATIO · Σ_j ‖θ_j − θ̄_j‖² to the prior's sum,
/// θ̄ the per-component median of the detections' HMR-style body poses over the views (joint
/// rotations relative to their parents, the same in every view), so the noise no longer buys
/// free bends: mean scale 0.971 → 0.985, posed spread 0.980 → 0.991, mean |scale error| 3.22
/// → 2.18 % (held-out seeds 300–311: 0.978 → 0.994, 2.90 → 2.15 %; egohumans, whose
/// scale error is mostly its cameras': 0.859 → 0.974, 15.9 → 11.1 %). On rig4 ratios from
/// 0.003 to 1 end within 0.3 % of each other (mean scale 0.983–0.986); on egohumans 0.1
/// reaches 1.000 but with more scenes whose TE ends worse than the initialisation's (10 of
/// 48 against 6 at 0.01 and 5 with the shape prior alone), hence 0.01.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShapePrior {
    /// μ = 0 and no pose prior: the release's mean(β²), its exact objective.
    Zero,
    /// μ = the per-component median of the person's detections' body-initialisation betas
    /// over the views (HMR2-style, one estimate per view; the median resists one bad view);
    /// zero for a person without any. No pose prior.
    BodyInitShape,
    /// `BodyInitShape`'s shape prior and the body-pose prior centred on the detections' body
    /// poses (their per-component median over the views); a person without any body
    /// initialisation gets the release's prior.
    #[default]
    BodyInit,
}

/// The shape prior's centre μ for `person` with `num_betas` betas.
pub fn shape_centre(person: &PersonViews, prior: ShapePrior, num_betas: usize) -> Vec<f64> {
    let mut centre = vec![0.0; num_betas];
    if prior == ShapePrior::Zero {
        return centre;
    }
    let inits: Vec<&[f32]> = person
        .views
        .iter()
        .filter_map(|v| v.init.as_ref().map(|i| i.betas.as_slice()))
        .filter(|b| b.iter().all(|x| x.is_finite()))
        .collect();
    for (b, c) in centre.iter_mut().enumerate() {
        // A detection with fewer betas than the body leaves the missing ones at 0.
        let values: Vec<f64> = inits
            .iter()
            .map(|i| i.get(b).map_or(0.0, |&x| f64::from(x)))
            .collect();
        if values.is_empty() {
            continue;
        }
        *c = median(values);
    }
    centre
}

/// The body-pose prior's centre for `person`: each of the 21 body joints' axis-angle, the
/// per-component median of the detections' body-init body poses over the views (relative
/// joint rotations, the same in every view); `None` unless the prior is `BodyInit`, or
/// without any body initialisation.
pub fn pose_centre(person: &PersonViews, prior: ShapePrior) -> Option<Vec<Vector3<f64>>> {
    if prior != ShapePrior::BodyInit {
        return None;
    }
    let n = crate::body::NUM_BODY_JOINTS;
    let inits: Vec<&[f32]> = person
        .views
        .iter()
        .filter_map(|v| v.init.as_ref().map(|i| i.body_pose.as_slice()))
        .filter(|b| b.len() == 3 * n && b.iter().all(|x| x.is_finite()))
        .collect();
    if inits.is_empty() {
        return None;
    }
    Some(
        (0..n)
            .map(|j| {
                Vector3::from_fn(|k, _| {
                    let values: Vec<f64> = inits.iter().map(|i| f64::from(i[3 * j + k])).collect();
                    median(values)
                })
            })
            .collect(),
    )
}

/// The median of a list (the mean of the middle two for an even count; 0 when empty).
fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    if n == 0 {
        0.0
    } else if n % 2 == 1 {
        values[n / 2]
    } else {
        0.5 * (values[n / 2 - 1] + values[n / 2])
    }
}

/// Σ_j ‖θ_j − θ̄_j‖² over the 21 body joints (j = 1..=21 of the pose): one person's share of
/// the pose prior's sum; 0 without a centre.
pub fn pose_prior_sum(params: &BodyParams, centre: Option<&[Vector3<f64>]>) -> f64 {
    let Some(centre) = centre else {
        return 0.0;
    };
    centre
        .iter()
        .enumerate()
        .filter_map(|(j, c)| params.pose.get(j + 1).map(|p| (p - c).norm_squared()))
        .sum()
}

/// Σ_b (β_b − μ_b)²: one person's share of the shape prior's sum (the prior is
/// [`SHAPE_PRIOR_WEIGHT`] times this summed over people, divided by everyone's beta count).
pub fn shape_prior_sum(params: &BodyParams, centre: &[f64]) -> f64 {
    params
        .betas
        .iter()
        .enumerate()
        .map(|(b, x)| {
            let d = x - centre.get(b).copied().unwrap_or(0.0);
            d * d
        })
        .sum()
}

/// The shape prior of one person alone: [`SHAPE_PRIOR_WEIGHT`] · mean((β − μ)²).
pub fn shape_prior(params: &BodyParams, centre: &[f64]) -> f64 {
    if params.betas.is_empty() {
        return 0.0;
    }
    SHAPE_PRIOR_WEIGHT * shape_prior_sum(params, centre) / params.betas.len() as f64
}

/// One weighted keypoint residual r = √w (π(J) − x) with its Jacobian blocks.
#[derive(Debug, Clone, PartialEq)]
pub struct KeypointResidual {
    /// Index of the view's camera, in view order.
    pub camera: usize,
    /// r = √w (π(J) − x), with a robust kernel's IRLS weight in w.
    pub residual: Vector2<f64>,
    /// ∂r/∂(camera δ, C, log g) as 2×3, 2×3, 2×1.
    pub d_rotation: Matrix2x3<f64>,
    /// ∂r/∂C, C the camera centre at the scene's scale.
    pub d_centre: Matrix2x3<f64>,
    /// ∂r/∂log g, g = 1/f.
    pub d_log_g: Vector2<f64>,
    /// ∂r/∂α.
    pub d_alpha: Vector2<f64>,
    /// ∂r/∂J (2×3), to chain with the body's keypoint Jacobians.
    pub d_point: Matrix2x3<f64>,
    /// Row of the keypoint in the body's evaluated keypoints.
    pub row: usize,
}

/// The weighted residuals of one person (available, confident, in front of the camera). With
/// a robust kernel each residual carries its IRLS weight at the current error,
/// r = √(w ρ'(s)) (π(J) − x): Σ ‖r‖²'s gradient at this point is the robust objective's.
pub fn person_residuals(
    person: &PersonViews,
    keypoints: &Keypoints,
    cameras: &[MetricCamera],
    alpha: f64,
    num_keypoints: usize,
    kernel: HumanKernel,
) -> Vec<KeypointResidual> {
    let mut out = Vec::new();
    for view in &person.views {
        for (row, &k) in keypoints.indices.iter().enumerate() {
            let w = residual_weight(view, k, cameras.len(), num_keypoints);
            if w == 0.0 || !keypoints.available[row] {
                continue;
            }
            let Some(p) = project(&cameras[view.camera], alpha, &keypoints.positions[row]) else {
                continue;
            };
            let error = p.pixel - view.keypoints[k].0;
            // Squared: no weight at all, so that the release's residuals keep their bits.
            let w = if kernel.is_squared() {
                w
            } else {
                let b2 = view.bbox_height * view.bbox_height;
                w * kernel.weight(error.norm_squared() / b2)
            };
            let s = w.sqrt();
            out.push(KeypointResidual {
                camera: view.camera,
                residual: s * error,
                d_rotation: s * p.d_rotation,
                d_centre: s * p.d_centre,
                d_log_g: s * p.d_log_g,
                d_alpha: s * p.d_alpha,
                d_point: s * p.d_point,
                row,
            });
        }
    }
    out
}

/// A residual's derivatives with respect to one body: ∂r/∂β (one 2-vector per beta),
/// ∂r/∂θ_joint (2×3 blocks), ∂r/∂transl (2×3).
pub type BodyBlocks = (Vec<[f64; 2]>, Vec<(usize, Matrix2x3<f64>)>, Matrix2x3<f64>);

/// Chains ∂r/∂J with the body's keypoint Jacobians.
pub fn body_blocks(residual: &KeypointResidual, jac: &KeypointJacobians) -> BodyBlocks {
    let nb = jac.num_betas;
    let db = jac.d_betas_of(residual.row);
    let d_betas = (0..nb)
        .map(|b| {
            let col = Vector3::new(db[b], db[nb + b], db[2 * nb + b]);
            let r = residual.d_point * col;
            [r.x, r.y]
        })
        .collect();
    let d_pose = jac
        .pose_blocks_of(residual.row)
        .map(|(j, block)| (j, residual.d_point * block))
        .collect();
    (d_betas, d_pose, residual.d_point * Matrix3::identity())
}

/// Convenience: a body's keypoints for a stage.
pub fn body_keypoints(
    model: &BodyModel,
    params: &BodyParams,
    all: bool,
) -> Result<(Keypoints, KeypointJacobians), crate::body::BodyError> {
    model.keypoints_with_jacobians(params, &stage_keypoints(all))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    fn camera(rng: &mut StdRng) -> MetricCamera {
        MetricCamera {
            rotation: So3::exp(&Vector3::new(
                rng.random_range(-0.3..0.3),
                rng.random_range(-3.0..3.0),
                rng.random_range(-0.3..0.3),
            )),
            centre: Vector3::new(
                rng.random_range(-0.5..0.5),
                rng.random_range(-0.5..0.5),
                rng.random_range(-0.5..0.5),
            ),
            focal: rng.random_range(200.0..600.0),
            principal_point: Vector2::new(256.0, 144.0),
        }
    }

    #[test]
    fn projection_derivatives_match_central_differences() {
        let mut rng = StdRng::seed_from_u64(50);
        let mut checked = 0;
        for _ in 0..50 {
            let cam = camera(&mut rng);
            let alpha = rng.random_range(2.0..10.0);
            // A point in front: from the camera along its axis.
            let forward = cam.rotation.act(&Vector3::new(
                rng.random_range(-0.5..0.5),
                rng.random_range(-0.5..0.5),
                1.0,
            ));
            let point = alpha * cam.centre + rng.random_range(2.0..8.0) * forward;
            let p = project(&cam, alpha, &point).unwrap();
            let h = 1e-6;
            let px = |c: &MetricCamera, a: f64, x: &Vector3<f64>| project(c, a, x).unwrap().pixel;
            let rel = |fd: Vector2<f64>, an: Vector2<f64>| (fd - an).norm() / an.norm().max(1e-3);
            for k in 0..3 {
                let e = Vector3::ith(k, h);
                let fd =
                    (px(&cam, alpha, &(point + e)) - px(&cam, alpha, &(point - e))) / (2.0 * h);
                assert!(rel(fd, p.d_point.column(k).into()) < 1e-6, "point");
                let rp = MetricCamera {
                    rotation: cam.rotation.compose(&So3::exp(&e)),
                    ..cam
                };
                let rm = MetricCamera {
                    rotation: cam.rotation.compose(&So3::exp(&-e)),
                    ..cam
                };
                let fd = (px(&rp, alpha, &point) - px(&rm, alpha, &point)) / (2.0 * h);
                assert!(rel(fd, p.d_rotation.column(k).into()) < 1e-6, "rotation");
                let cp = MetricCamera {
                    centre: cam.centre + e,
                    ..cam
                };
                let cm = MetricCamera {
                    centre: cam.centre - e,
                    ..cam
                };
                let fd = (px(&cp, alpha, &point) - px(&cm, alpha, &point)) / (2.0 * h);
                assert!(rel(fd, p.d_centre.column(k).into()) < 1e-6, "centre");
            }
            let fd = (px(&cam, alpha + h, &point) - px(&cam, alpha - h, &point)) / (2.0 * h);
            assert!(rel(fd, p.d_alpha) < 1e-6, "alpha");
            // log g = −log f.
            let fp = MetricCamera {
                focal: cam.focal * (-h).exp(),
                ..cam
            };
            let fm = MetricCamera {
                focal: cam.focal * h.exp(),
                ..cam
            };
            let fd = (px(&fp, alpha, &point) - px(&fm, alpha, &point)) / (2.0 * h);
            assert!(rel(fd, p.d_log_g) < 1e-6, "log g");
            checked += 1;
        }
        assert_eq!(checked, 50);
    }

    /// The body-init centre is each beta's median over the views that carry an
    /// initialisation (the mean of the middle two for an even count); zero without any, and
    /// always zero for the release's prior.
    #[test]
    fn the_shape_prior_s_centre_is_the_views_median() {
        let view = |betas: Option<Vec<f32>>| ViewKeypoints {
            camera: 0,
            keypoints: Vec::new(),
            bbox_height: 100.0,
            score: 0.9,
            init: betas.map(|betas| crate::observation::BodyInit {
                global_orient: [0.0; 3],
                body_pose: vec![0.0; 63],
                hand_pose: Vec::new(),
                betas,
            }),
        };
        let person = PersonViews {
            person_id: 0,
            views: vec![
                view(Some(vec![1.0, -2.0])),
                view(None),
                view(Some(vec![3.0, 0.0])),
                view(Some(vec![9.0, 1.0])),
                view(Some(vec![2.0, f32::NAN])),
            ],
        };
        // Beta 0 over the three finite views (1, 3, 9): 3; beta 1 (−2, 0, 1): 0; a third beta
        // the detections lack: 0 from each.
        assert_eq!(
            shape_centre(&person, ShapePrior::BodyInit, 3),
            vec![3.0, 0.0, 0.0]
        );
        assert_eq!(shape_centre(&person, ShapePrior::Zero, 3), vec![0.0; 3]);
        let even = PersonViews {
            person_id: 0,
            views: vec![view(Some(vec![1.0])), view(Some(vec![4.0]))],
        };
        assert_eq!(shape_centre(&even, ShapePrior::BodyInit, 1), vec![2.5]);
        let none = PersonViews {
            person_id: 0,
            views: vec![view(None)],
        };
        assert_eq!(shape_centre(&none, ShapePrior::BodyInit, 2), vec![0.0; 2]);
        let mut params = BodyParams::rest(3);
        params.betas = vec![4.0, 1.0, 0.0];
        assert!((shape_prior(&params, &[3.0, 0.0, 0.0]) - 2.0 / 3.0).abs() < 1e-12);
    }

    /// The pose prior's centre is each body joint's per-component median over the views with
    /// a body initialisation of the right length and finite values; only the default
    /// `BodyInit` prior has one, and its sum is Σ_j ‖θ_j − θ̄_j‖² over the 21 body joints
    /// (the global orientation and the hands are not in it).
    #[test]
    fn the_pose_prior_s_centre_is_the_views_median() {
        let n = crate::body::NUM_BODY_JOINTS;
        let view = |pose: Option<Vec<f32>>| ViewKeypoints {
            camera: 0,
            keypoints: Vec::new(),
            bbox_height: 100.0,
            score: 0.9,
            init: pose.map(|body_pose| crate::observation::BodyInit {
                global_orient: [1.0, 0.0, 0.0],
                body_pose,
                hand_pose: Vec::new(),
                betas: vec![0.5; 10],
            }),
        };
        // View v's joint j component k: v + j + 0.1 k, so the median of views 0, 1, 5 is
        // 1 + j + 0.1 k.
        let pose = |v: f32| -> Vec<f32> {
            (0..n)
                .flat_map(|j| (0..3).map(move |k| v + j as f32 + 0.1 * k as f32))
                .collect()
        };
        let mut bad = pose(100.0);
        bad[7] = f32::NAN;
        let person = PersonViews {
            person_id: 0,
            views: vec![
                view(Some(pose(0.0))),
                view(None),
                view(Some(pose(5.0))),
                view(Some(bad)),
                view(Some(vec![9.0; 6])),
                view(Some(pose(1.0))),
            ],
        };
        let centre = pose_centre(&person, ShapePrior::BodyInit).unwrap();
        assert_eq!(centre.len(), n);
        for (j, c) in centre.iter().enumerate() {
            for k in 0..3 {
                let expected = f64::from(1.0 + j as f32 + 0.1 * k as f32);
                assert!((c[k] - expected).abs() < 1e-6, "joint {j} {k}: {}", c[k]);
            }
        }
        assert_eq!(pose_centre(&person, ShapePrior::Zero), None);
        assert_eq!(pose_centre(&person, ShapePrior::BodyInitShape), None);
        let none = PersonViews {
            person_id: 0,
            views: vec![view(None)],
        };
        assert_eq!(pose_centre(&none, ShapePrior::BodyInit), None);
        // Σ_j ‖θ_j − θ̄_j‖²: joint 1 (the first body joint) off by (0.3, 0, 0.4), the global
        // orientation and a hand joint off by much more.
        let mut params = BodyParams::rest(10);
        for (j, c) in centre.iter().enumerate() {
            params.pose[j + 1] = *c;
        }
        params.pose[1] += Vector3::new(0.3, 0.0, 0.4);
        params.pose[0] = Vector3::new(2.0, 0.0, 0.0);
        params.pose[crate::body::LEFT_HAND_START] = Vector3::new(0.0, 3.0, 0.0);
        assert!((pose_prior_sum(&params, Some(&centre)) - 0.25).abs() < 1e-12);
        assert_eq!(pose_prior_sum(&params, None), 0.0);
    }

    const ROBUST: [HumanKernel; 4] = [
        HumanKernel::GemanMcClure { scale: 0.05 },
        HumanKernel::GemanMcClure { scale: 0.3 },
        HumanKernel::Huber { scale: 0.05 },
        HumanKernel::Huber { scale: 0.3 },
    ];

    /// ρ' (the IRLS weight) and ρ'' against central differences of ρ and ρ', across both
    /// sides of the scale; ρ(0) = 0, ρ'(0) = 1 (an inlier costs what it costs squared),
    /// ρ'' ≤ 0 (the weights majorise), Geman–McClure bounded by σ², Huber continuous at σ².
    #[test]
    fn kernels_match_central_differences() {
        for kernel in ROBUST {
            let scale = kernel.scale().unwrap();
            let c = scale * scale;
            assert_eq!(kernel.rho(0.0), 0.0, "{kernel}");
            assert_eq!(kernel.weight(0.0), 1.0, "{kernel}");
            let mut checked = 0;
            for i in 1..200 {
                // s from 10⁻⁴ σ² to 10⁴ σ², log-spaced, off Huber's kink at σ².
                let s = c * 10f64.powf(-4.0 + 8.0 * i as f64 / 200.0);
                if (s / c - 1.0).abs() < 1e-3 {
                    continue;
                }
                let h = 1e-6 * s;
                let fd_rho = (kernel.rho(s + h) - kernel.rho(s - h)) / (2.0 * h);
                let w = kernel.weight(s);
                assert!(
                    (fd_rho - w).abs() <= 1e-7 * w.abs().max(1e-6),
                    "{kernel} s {s}: ρ' {w} vs fd {fd_rho}"
                );
                let fd_w = (kernel.weight(s + h) - kernel.weight(s - h)) / (2.0 * h);
                let dw = kernel.weight_derivative(s);
                assert!(
                    (fd_w - dw).abs() <= 1e-6 * dw.abs().max(1e-6 / c),
                    "{kernel} s {s}: ρ'' {dw} vs fd {fd_w}"
                );
                assert!(dw <= 0.0 && w > 0.0 && w <= 1.0, "{kernel} s {s}");
                assert!(kernel.rho(s) <= s, "{kernel}: never above the squared loss");
                if let HumanKernel::GemanMcClure { .. } = kernel {
                    assert!(kernel.rho(s) < c);
                }
                checked += 1;
            }
            assert!(checked > 190);
            // Continuity at σ² (Huber's two pieces meet with equal value and slope).
            let (below, above) = (c * (1.0 - 1e-12), c * (1.0 + 1e-12));
            assert!((kernel.rho(below) - kernel.rho(above)).abs() < 1e-10 * c);
            assert!((kernel.weight(below) - kernel.weight(above)).abs() < 1e-9);
        }
        let squared = HumanKernel::Squared;
        for s in [0.0, 1e-3, 0.5, 7.0] {
            assert_eq!(squared.rho(s).to_bits(), s.to_bits());
            assert_eq!(squared.weight(s), 1.0);
            assert_eq!(squared.weight_derivative(s), 0.0);
        }
    }

    #[test]
    fn kernel_names_round_trip_and_bad_ones_are_refused() {
        for kernel in [HumanKernel::Squared].into_iter().chain(ROBUST) {
            assert_eq!(kernel.to_string().parse::<HumanKernel>(), Ok(kernel));
            let json = serde_json::to_string(&kernel).unwrap();
            assert_eq!(serde_json::from_str::<HumanKernel>(&json).unwrap(), kernel);
        }
        assert_eq!(
            " Geman-McClure : 0.05 ".parse::<HumanKernel>(),
            Ok(HumanKernel::GemanMcClure { scale: 0.05 })
        );
        assert_eq!(
            "huber:0.1".parse::<HumanKernel>(),
            Ok(HumanKernel::Huber { scale: 0.1 })
        );
        assert_eq!(HumanKernel::default(), HumanKernel::Squared);
        for (bad, says) in [
            ("cauchy:0.05", "unknown human kernel"),
            ("huber", "needs a scale"),
            ("geman-mcclure:", "not a number"),
            ("geman-mcclure:abc", "not a number"),
            ("huber:0", "finite and positive"),
            ("huber:-0.1", "finite and positive"),
            ("geman-mcclure:nan", "finite and positive"),
            ("geman-mcclure:inf", "finite and positive"),
            ("squared:0.1", "takes no scale"),
        ] {
            let e = bad.parse::<HumanKernel>().unwrap_err();
            assert!(e.contains(says), "{bad}: {e}");
        }
        assert!(HumanKernel::Huber { scale: 0.0 }.check().is_err());
        assert!(HumanKernel::Squared.check().is_ok());
    }

    /// A robust kernel's loss is Σ (w b²) ρ(s) over the same residuals as the squared loss's,
    /// and its IRLS residuals are the squared ones times √ρ'(s): the squared residuals'
    /// bits, and each robust one's ratio, on one person seen by two cameras.
    #[test]
    fn robust_losses_and_residuals_follow_the_kernel() {
        let mut rng = StdRng::seed_from_u64(51);
        // Two cameras side by side, both facing the points.
        let first = camera(&mut rng);
        let second = MetricCamera {
            centre: first.centre + first.rotation.act(&Vector3::new(0.1, 0.0, 0.0)),
            ..first
        };
        let cams = [first, second];
        let alpha = 3.0;
        let positions: Vec<Vector3<f64>> = (0..BODY_AND_FEET_COUNT)
            .map(|k| {
                let along = cams[0].rotation.act(&Vector3::new(
                    0.02 * k as f64 - 0.2,
                    0.01 * k as f64,
                    1.0,
                ));
                alpha * cams[0].centre + 4.0 * along
            })
            .collect();
        let keypoints = Keypoints {
            indices: (0..BODY_AND_FEET_COUNT).collect(),
            available: vec![true; BODY_AND_FEET_COUNT],
            positions: positions.clone(),
        };
        let views: Vec<ViewKeypoints> = cams
            .iter()
            .enumerate()
            .map(|(c, cam)| ViewKeypoints {
                camera: c,
                keypoints: positions
                    .iter()
                    .enumerate()
                    .map(|(k, x)| {
                        let p = project(cam, alpha, x).map_or(Vector2::zeros(), |p| p.pixel);
                        // Errors from 0 to 40 % of the 100-pixel box.
                        let e = 40.0 * k as f64 / BODY_AND_FEET_COUNT as f64;
                        (p + Vector2::new(e, -0.5 * e), 0.9)
                    })
                    .collect(),
                bbox_height: 100.0,
                score: 0.9,
                init: None,
            })
            .collect();
        let person = PersonViews {
            person_id: 1,
            views,
        };
        let n = BODY_AND_FEET_COUNT;
        let squared = person_residuals(&person, &keypoints, &cams, alpha, n, HumanKernel::Squared);
        let squared_loss = person_loss(&person, &keypoints, &cams, alpha, n, HumanKernel::Squared);
        let sum: f64 = squared.iter().map(|r| r.residual.norm_squared()).sum();
        assert!((sum - squared_loss).abs() <= 1e-12 * squared_loss);
        for kernel in ROBUST {
            let robust = person_residuals(&person, &keypoints, &cams, alpha, n, kernel);
            assert_eq!(robust.len(), squared.len());
            let mut loss = 0.0;
            for (r, q) in robust.iter().zip(&squared) {
                let view = &person.views[q.camera];
                let w = residual_weight(view, q.row, cams.len(), n);
                // ‖q‖² = w ‖e‖², s = ‖e‖² / b².
                let s = q.residual.norm_squared() / w / (100.0 * 100.0);
                loss += w * 100.0 * 100.0 * kernel.rho(s);
                let ratio = kernel.weight(s).sqrt();
                assert!((r.residual - ratio * q.residual).norm() <= 1e-12 * q.residual.norm());
                assert!((r.d_point - ratio * q.d_point).norm() <= 1e-12 * q.d_point.norm());
            }
            let measured = person_loss(&person, &keypoints, &cams, alpha, n, kernel);
            assert!((measured - loss).abs() <= 1e-12 * loss, "{kernel}");
            assert!(measured < squared_loss, "{kernel}");
        }
    }

    #[test]
    fn weights_follow_the_release() {
        let person = PersonObservation {
            person_id: 3,
            bbox: [0.0, 100.0, 50.0, 600.0],
            score: 0.9,
            keypoints: (0..133)
                .map(|k| [100.0 + k as f32, 200.0, if k == 5 { 0.4 } else { 0.8 }])
                .collect(),
            body_init: None,
        };
        // 1280×720 image → 512×288 pointmap: s = 0.4.
        let view = view_keypoints(0, &person, [0.4, 0.4, 0.0, 0.0], 512, 288);
        assert!((view.bbox_height - 200.0).abs() < 1e-9);
        assert_eq!(view.keypoints[5].1, 0.0); // below 0.5
        assert!((view.keypoints[1].0 - Vector2::new(40.4, 80.0)).norm() < 1e-4);
        let body_mean = (22.0 * 0.8) / 23.0;
        assert!((view.score - body_mean).abs() < 1e-6);
        let w0 = residual_weight(&view, 0, 4, 23);
        let expected = view.score * 10.0 * view.keypoints[0].1 / (200.0 * 200.0) / 92.0;
        assert!((w0 - expected).abs() < 1e-12 * expected);
        assert_eq!(residual_weight(&view, 91, 4, 133), 0.0); // hand root
        assert!(
            (residual_weight(&view, 50, 4, 133) / residual_weight(&view, 10, 4, 133) - 0.1).abs()
                < 1e-12
        );
        // Outside the pointmap → 0.
        let mut far = person.clone();
        far.keypoints[7] = [2000.0, 200.0, 0.9];
        far.keypoints[8] = [f32::NAN, 200.0, 0.9];
        let v = view_keypoints(0, &far, [0.4, 0.4, 0.0, 0.0], 512, 288);
        assert_eq!(v.keypoints[7].1, 0.0);
        assert_eq!(v.keypoints[8].1, 0.0);
    }
}
