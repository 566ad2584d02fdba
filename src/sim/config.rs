//! Simulation settings and the named presets (`rig2`, `rig4`, `rig8`, `egoexo`, `court`).
//!
//! Every field is public so that benchmarks and command-line flags (`--noise`, `--seconds`,
//! `--fps`, `--pointmap-every`, camera count) can override a preset. The error-model knobs
//! live in [`KeypointNoise`], [`BodyInitNoise`] and [`PointmapNoise`]; all their error
//! magnitudes and error rates are multiplied by the global [`SimConfig::noise`] (0 = exact).

use serde::{Deserialize, Serialize};

use super::SimError;

/// The preset names [`SimConfig::preset`] accepts.
pub const PRESET_NAMES: [&str; 6] = ["rig2", "rig4", "rig8", "egoexo", "court", "egohumans"];

/// The enclosing space: a box-shaped room or hall (floor y = 0, four walls, a ceiling).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneConfig {
    /// Room extent along x, metres (drawn uniformly from the range).
    pub width_m: (f64, f64),
    /// Room extent along z, metres.
    pub depth_m: (f64, f64),
    /// Ceiling height, metres.
    pub height_m: (f64, f64),
    /// Large furniture boxes (0.4–2.2 m high) near the walls.
    pub furniture: usize,
    /// Small clutter boxes (0.1–0.6 m high) anywhere outside the people's areas.
    pub clutter: usize,
    /// The people's area: a rectangle (half extents x, z, metres) around the room centre.
    pub action_half_extent_m: (f64, f64),
    /// Floor checker square size, metres.
    pub checker_m: f64,
}

/// How cameras are placed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum CameraLayout {
    /// Evenly spaced on an ellipse around the action, semi-axes drawn from `radius_x_m`,
    /// `radius_z_m`: over the whole ring when `arc_deg` ≥ 360, else from one end of an arc of
    /// `arc_deg` to the other; each angle jittered by ±`jitter_deg`.
    Ring {
        /// Each camera's angle on the ellipse is jittered by up to ± this, degrees.
        jitter_deg: f64,
        /// Arc the cameras span, degrees (≥ 360: the whole ring).
        arc_deg: f64,
    },
    /// Anywhere in the annulus between the action area and the walls.
    Random,
}

/// Camera rig settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraConfig {
    /// Inclusive range of the camera count (drawn per seed; set both ends to fix it).
    pub count: (usize, usize),
    /// How the cameras are placed around the action.
    pub layout: CameraLayout,
    /// Ring semi-axis along x (or the random layout's inner radius), metres.
    pub radius_x_m: (f64, f64),
    /// Ring semi-axis along z, metres.
    pub radius_z_m: (f64, f64),
    /// Camera heights above the floor, metres.
    pub height_m: (f64, f64),
    /// Horizontal field of view, degrees, drawn per camera.
    pub hfov_deg: (f64, f64),
    /// Image sizes (width, height); one is drawn per simulation and shared by all cameras
    /// (pairwise pointmaps need a common network resolution).
    pub image_sizes: Vec<(u32, u32)>,
    /// Standard deviation of the aim point around the people's centroid, metres per axis.
    pub aim_jitter_m: f64,
    /// Slow drift: rotation rate (degrees per second) about a random axis; 0 = static.
    pub drift_deg_per_s: f64,
    /// Slow drift: translation speed (metres per second) in a random direction; 0 = static.
    pub drift_m_per_s: f64,
}

/// What people do; one motion per person, drawn with these relative weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PeopleConfig {
    /// Inclusive range of the people count.
    pub count: (usize, usize),
    /// Relative weights of standing, walking, reaching, jumping, crouching (kneeling at a
    /// task on the floor, as in EgoHumans' assembly) and running.
    pub motion_weights: [f64; 6],
    /// σ of the drawn betas (unitless): betas ~ N(0, σ²).
    pub betas_sigma: f64,
    /// Betas are clipped to ± this (unitless).
    pub betas_clip: f64,
    /// Walking speed range, metres per second.
    pub walk_speed_m_s: (f64, f64),
    /// Walking loop semi-axes range, metres.
    pub walk_radius_m: (f64, f64),
    /// Free space around each person's area, metres.
    pub clearance_m: f64,
}

/// The pointmap (network) resolution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum PointmapSize {
    /// DUSt3R's 512 rule: long side 512, centre crop to multiples of 16, squares cropped to
    /// 4:3 (1280×720 → 512×288, 1024×1024 → 512×384).
    Dust3r512,
    /// A fixed size: scale to cover, centre crop (e.g. 224×224).
    Fixed {
        /// Pointmap width, pixels.
        width: u32,
        /// Pointmap height, pixels.
        height: u32,
    },
}

/// 2D keypoint error model (COCO-WholeBody 133, image pixels), see
/// [`super::observe`] for the formulas.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KeypointNoise {
    /// Per (person, view) pixel σ range at a 1280×720 image (log-uniform; scaled by the image
    /// diagonal / 1468.6).
    pub sigma_px: (f64, f64),
    /// Probability of the wide Gaussian-mixture component per keypoint.
    pub wide_share: f64,
    /// σ factor of the wide component (m_k in [`super::observe`]).
    pub wide_factor: f64,
    /// σ factor for face and hand keypoints (23–132).
    pub face_hand_factor: f64,
    /// σ factor for occluded keypoints.
    pub occluded_factor: f64,
    /// Probability of a missed keypoint (confidence drawn in [0, 0.5), half of them 0).
    pub miss_rate: f64,
    /// Probability per (person, view) of a left/right swap of the body, feet and hands.
    pub swap_rate: f64,
    /// Probability per (person, view) of a missed detection.
    pub detection_miss_rate: f64,
    /// Confidence of a visible keypoint at noise 0.
    pub visible_confidence: f64,
    /// Confidence of an occluded keypoint at noise 0.
    pub occluded_confidence: f64,
    /// Confidence jitter half-width at noise 1.
    pub confidence_jitter: f64,
    /// A keypoint behind its own body's rendered surface by more than this is occluded.
    pub self_occlusion_margin_m: f64,
    /// A keypoint behind any other rendered surface by more than this is occluded.
    pub occlusion_margin_m: f64,
    /// σ of the bounding-box corners as a share of the box size.
    pub bbox_jitter: f64,
    /// σ per axis, metres, of each keypoint's fixed offset from the body model's joint (a
    /// detector's own joint definitions; 0 = the model's joints, the default).
    #[serde(default)]
    pub joint_bias_m: f64,
    /// Detector error that scales with the person's size in the image (see
    /// [`super::observe`]): σ_k += ν · `box_sigma_share` · κ_k · (h + `box_small_px`), with h
    /// the person's box height in image pixels and κ_k COCO's per-keypoint OKS constant; 0 (the
    /// default) turns it off.
    #[serde(default)]
    pub box_sigma_share: f64,
    /// The box height, image pixels, at which the size-scaled error's share of the box has
    /// doubled (small people are located worse, relative to their size, than large ones).
    #[serde(default)]
    pub box_small_px: f64,
    /// Hip keypoints on the body's visible outline rather than at the joint centres: each
    /// moves outwards by this many metres along the body's left–right axis as seen from the
    /// camera (its part across the viewing ray); shoulders by 0.7 of it. 0 (the default): off.
    #[serde(default)]
    pub surface_offset_m: f64,
    /// Extra probability of a left/right swap, reached when the person faces straight away
    /// from the camera: ν · `back_swap_rate` · max(0, −cos φ), φ between the body's forward
    /// direction and the direction to the camera. 0 (the default): off.
    #[serde(default)]
    pub back_swap_rate: f64,
    /// Probability per (frame, view) that two of the view's detected people are reported
    /// under each other's `person_id` (a re-identification error: the tracker's labels of two
    /// people exchanged in one camera). It is not scaled by `noise`: it is a count of gross
    /// errors, not a magnitude. 0 (the default): off.
    pub identity_swap_rate: f64,
    /// A person is detected in a view when at least this many of the 17 body keypoints are
    /// visible.
    pub min_visible_body_keypoints: usize,
    /// Occlusion buffer resolution: the image size divided by this.
    pub occlusion_downsample: u32,
}

/// HMR2-like body initialisation error model, see [`super::observe`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BodyInitNoise {
    /// Per-axis σ of each body joint's rotation noise, degrees (mean angle ≈ 1.6 σ).
    pub joint_sigma_deg: f64,
    /// Per-axis σ of the global orientation noise, degrees.
    pub global_orient_sigma_deg: f64,
    /// σ of the betas noise, drawn per view.
    pub betas_sigma: f64,
    /// σ of a betas error drawn once per person and shared by all views (a regressor's shape
    /// error follows the person's appearance, which every view shares); 0 (the default): off.
    #[serde(default)]
    pub betas_person_sigma: f64,
    /// Shrinkage of the regressed shape towards the mean: betas = (1 − λ) β + noise; 0 (the
    /// default): off.
    #[serde(default)]
    pub betas_shrink: f64,
}

/// DUSt3R-like pairwise pointmap error model, see [`super::pointmaps`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointmapNoise {
    /// Range of the unknown per-pair scale (log-uniform); applies at every noise level.
    pub scale_range: (f64, f64),
    /// σ of the relative depth noise along the ray.
    pub depth_sigma: f64,
    /// σ of the isotropic noise, relative to depth.
    pub lateral_sigma: f64,
    /// Amplitude of the smooth low-frequency depth warp (relative).
    pub warp_amplitude: f64,
    /// σ of view j's relative rotation error, degrees.
    pub pose_rotation_sigma_deg: f64,
    /// σ of view j's relative translation error, as a share of the baseline.
    pub pose_translation_sigma: f64,
    /// Share of directed pairs whose pose error has `pose_wide_factor` times the σ (DUSt3R's
    /// failures on some pairs); 0 by default.
    #[serde(default)]
    pub pose_wide_share: f64,
    /// σ factor of the wide pose error (1 by default).
    #[serde(default = "one")]
    pub pose_wide_factor: f64,
    /// Share of cameras whose every pair, both directions, has the wide pose error (a view
    /// DUSt3R places badly against every other); 0 by default.
    #[serde(default)]
    pub pose_hard_camera_share: f64,
    /// View j's confidence gain C falls with its pair's rotation error δ as
    /// 1 / (1 + (δ / `pose_confidence_deg`)²); 0 (the default): the confidences ignore it.
    #[serde(default)]
    pub pose_confidence_deg: f64,
    /// The pair-pose error's σ grows with the angle θ between the two cameras' optical axes:
    /// × (1 + θ / `pose_view_angle_deg`); 0 (the default): the same σ for every pair.
    #[serde(default)]
    pub pose_view_angle_deg: f64,
    /// σ of each camera's log focal error in its pointmaps: view v's points are those of a
    /// camera whose focal is f · exp(ν σ n_v), n_v ~ N(0, 1) drawn once per camera; 0 (the
    /// default): the pointmaps' focal is exact.
    #[serde(default)]
    pub focal_sigma: f64,
    /// Depth-noise factor on people.
    pub person_factor: f64,
    /// A pixel is at a depth edge when a 4-neighbour's depth differs by more than this share.
    pub edge_relative_jump: f64,
    /// Maximum blend of an edge pixel's depth towards its farthest neighbour (flying pixels).
    pub edge_blend: f64,
    /// Share of outlier pixels (depth × U(0.5, 1.5)); half of them keep a high confidence.
    pub outlier_share: f64,
    /// conf = 1 + confidence_max · q / (1 + e / depth_sigma) · jitter.
    pub confidence_max: f64,
    /// Confidence quality q on people (1 off people and depth edges), reached at noise ≥ 1.
    pub person_confidence: f64,
    /// Confidence quality q at depth edges, reached at noise ≥ 1.
    pub edge_confidence: f64,
}

fn one() -> f64 {
    1.0
}

/// Everything a simulation needs besides the body model and the seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimConfig {
    /// The preset this came from (informational).
    pub name: String,
    /// Global noise scale multiplying every error model (0 = exact observations).
    pub noise: f64,
    /// Sequence length in seconds; the frame count is ceil(seconds · fps), at least 1.
    pub seconds: f64,
    /// Timestamps per second.
    pub fps: f64,
    /// Pointmaps at k = 0 and every this many seconds (≤ 0: only at k = 0).
    pub pointmap_every_s: f64,
    /// Stamp of k = 0, nanoseconds since the epoch.
    pub start_ns: i64,
    /// The pointmap (network) resolution of every camera.
    pub pointmap_size: PointmapSize,
    /// Attach rgb8 images (pointmap resolution) to the cameras at pointmap timestamps.
    pub images: bool,
    /// Attach HMR-style body initialisations to the detections.
    pub body_init: bool,
    /// The room and what stands in it.
    pub scene: SceneConfig,
    /// The camera rig.
    pub cameras: CameraConfig,
    /// The people and their motions.
    pub people: PeopleConfig,
    /// The 2D keypoint error model.
    pub keypoint_noise: KeypointNoise,
    /// The body initialisation error model.
    pub body_init_noise: BodyInitNoise,
    /// The pairwise pointmap error model.
    pub pointmap_noise: PointmapNoise,
}

impl Default for KeypointNoise {
    fn default() -> Self {
        Self {
            sigma_px: (1.5, 4.0),
            wide_share: 0.05,
            wide_factor: 6.0,
            face_hand_factor: 1.5,
            occluded_factor: 2.5,
            miss_rate: 0.03,
            swap_rate: 0.02,
            detection_miss_rate: 0.01,
            visible_confidence: 0.95,
            occluded_confidence: 0.3,
            confidence_jitter: 0.15,
            self_occlusion_margin_m: 0.15,
            occlusion_margin_m: 0.05,
            bbox_jitter: 0.02,
            joint_bias_m: 0.0,
            box_sigma_share: 0.0,
            box_small_px: 0.0,
            surface_offset_m: 0.0,
            back_swap_rate: 0.0,
            identity_swap_rate: 0.0,
            min_visible_body_keypoints: 3,
            occlusion_downsample: 4,
        }
    }
}

impl Default for BodyInitNoise {
    fn default() -> Self {
        Self {
            joint_sigma_deg: 9.0,
            global_orient_sigma_deg: 6.0,
            betas_sigma: 0.5,
            betas_person_sigma: 0.0,
            betas_shrink: 0.0,
        }
    }
}

impl Default for PointmapNoise {
    fn default() -> Self {
        Self {
            scale_range: (0.01, 0.5),
            depth_sigma: 0.01,
            lateral_sigma: 0.003,
            // Pair-pose errors at DUSt3R's level on wide-baseline human rigs: the paper reports
            // adding people raises RRA@15 by 20 % on EgoHumans, i.e. a good share of DUSt3R's
            // relative rotations are off by more than 10°; 0.5° (an earlier default) made the
            // scene-only alignment near perfect and the joint problem pointless.
            warp_amplitude: 0.05,
            pose_rotation_sigma_deg: 10.0,
            pose_translation_sigma: 0.1,
            pose_wide_share: 0.0,
            pose_wide_factor: 1.0,
            pose_hard_camera_share: 0.0,
            pose_confidence_deg: 0.0,
            pose_view_angle_deg: 0.0,
            focal_sigma: 0.0,
            person_factor: 3.0,
            edge_relative_jump: 0.05,
            edge_blend: 0.5,
            outlier_share: 0.01,
            confidence_max: 9.0,
            person_confidence: 0.5,
            edge_confidence: 0.25,
        }
    }
}

impl Default for SimConfig {
    /// The `rig4` preset.
    fn default() -> Self {
        Self {
            name: "rig4".into(),
            noise: 1.0,
            seconds: 10.0,
            fps: 30.0,
            pointmap_every_s: 5.0,
            start_ns: 1_700_000_000_000_000_000,
            pointmap_size: PointmapSize::Dust3r512,
            images: true,
            body_init: true,
            scene: SceneConfig {
                width_m: (9.0, 11.0),
                depth_m: (9.0, 11.0),
                height_m: (3.0, 4.0),
                furniture: 4,
                clutter: 4,
                action_half_extent_m: (2.2, 2.2),
                checker_m: 0.5,
            },
            cameras: CameraConfig {
                count: (4, 4),
                layout: CameraLayout::Ring {
                    jitter_deg: 15.0,
                    arc_deg: 360.0,
                },
                radius_x_m: (3.8, 4.3),
                radius_z_m: (3.8, 4.3),
                height_m: (1.2, 2.5),
                hfov_deg: (60.0, 80.0),
                image_sizes: vec![(1280, 720)],
                aim_jitter_m: 0.3,
                drift_deg_per_s: 0.0,
                drift_m_per_s: 0.0,
            },
            people: PeopleConfig {
                count: (4, 4),
                motion_weights: [0.25, 0.45, 0.2, 0.1, 0.0, 0.0],
                betas_sigma: 1.0,
                betas_clip: 2.5,
                walk_speed_m_s: (0.8, 1.3),
                walk_radius_m: (0.6, 1.2),
                clearance_m: 0.15,
            },
            keypoint_noise: KeypointNoise::default(),
            body_init_noise: BodyInitNoise::default(),
            pointmap_noise: PointmapNoise::default(),
        }
    }
}

impl SimConfig {
    /// A named preset: `rig2` (2 cameras, 2 people), `rig4` (4 cameras, 4 people, 1280×720
    /// images, 512×288 pointmaps, like the paper's EgoHumans setting), `rig8` (8 cameras, 6
    /// people), `egoexo` (4–6 cameras, 1 person, cluttered room, 1920×1080) and `court` (20×12 m
    /// court in a hall, 8 cameras, 6 people).
    pub fn preset(name: &str) -> Result<SimConfig, SimError> {
        let mut c = SimConfig {
            name: name.to_string(),
            ..SimConfig::default()
        };
        match name {
            "rig4" => {}
            "rig2" => {
                c.cameras.count = (2, 2);
                c.people.count = (2, 2);
                c.scene.width_m = (7.0, 9.0);
                c.scene.depth_m = (7.0, 9.0);
                c.scene.action_half_extent_m = (1.6, 1.6);
                c.cameras.radius_x_m = (3.0, 3.6);
                c.cameras.radius_z_m = (3.0, 3.6);
                // A wide baseline: two cameras 60–120° apart around the action.
                c.cameras.layout = CameraLayout::Ring {
                    jitter_deg: 15.0,
                    arc_deg: 90.0,
                };
            }
            "rig8" => {
                c.cameras.count = (8, 8);
                c.people.count = (6, 6);
                c.scene.width_m = (11.0, 13.0);
                c.scene.depth_m = (11.0, 13.0);
                c.scene.action_half_extent_m = (2.8, 2.8);
                c.cameras.radius_x_m = (4.8, 5.4);
                c.cameras.radius_z_m = (4.8, 5.4);
                c.cameras.hfov_deg = (55.0, 85.0);
            }
            "egoexo" => {
                c.cameras.count = (4, 6);
                c.people.count = (1, 1);
                c.people.motion_weights = [0.3, 0.2, 0.4, 0.1, 0.0, 0.0];
                c.people.walk_radius_m = (0.5, 0.9);
                c.scene.width_m = (5.5, 7.0);
                c.scene.depth_m = (5.0, 6.5);
                c.scene.height_m = (2.6, 3.0);
                c.scene.furniture = 6;
                c.scene.clutter = 10;
                c.scene.action_half_extent_m = (1.0, 1.0);
                c.cameras.layout = CameraLayout::Random;
                c.cameras.radius_x_m = (1.8, 2.6);
                c.cameras.radius_z_m = (1.8, 2.6);
                c.cameras.height_m = (1.0, 2.2);
                c.cameras.hfov_deg = (65.0, 90.0);
                c.cameras.image_sizes = vec![(1920, 1080)];
                c.calibrate_egoexo();
            }
            "egohumans" => c.calibrate_egohumans(),
            "court" => {
                c.cameras.count = (8, 8);
                c.people.count = (6, 6);
                c.people.walk_radius_m = (1.0, 2.5);
                c.people.walk_speed_m_s = (1.0, 2.0);
                c.scene.width_m = (28.0, 30.0);
                c.scene.depth_m = (19.0, 21.0);
                c.scene.height_m = (8.0, 9.0);
                c.scene.furniture = 6;
                c.scene.clutter = 6;
                c.scene.action_half_extent_m = (9.0, 5.0);
                c.scene.checker_m = 1.0;
                c.cameras.radius_x_m = (11.5, 12.5);
                c.cameras.radius_z_m = (7.0, 7.8);
                c.cameras.height_m = (2.0, 3.0);
                c.cameras.hfov_deg = (60.0, 90.0);
                c.cameras.image_sizes = vec![(1920, 1080)];
            }
            _ => {
                return Err(SimError::UnknownPreset {
                    name: name.to_string(),
                    valid: PRESET_NAMES.join(", "),
                })
            }
        }
        Ok(c)
    }

    /// The `egohumans` preset: EgoHumans' exocentric rigs (4 cameras 8–11 m from the action
    /// at mixed heights, 1920×1080, DUSt3R at 512×288; 2–4 people walking, crouching at a task,
    /// running and jumping over an 8×7 m area of a large hall), with the error models set as
    /// documented in `docs/calibration.md`: what each knob's value rests on, and which were
    /// fitted to the paper's initialisation and people-only rows (`hsfm bench calibrate`).
    fn calibrate_egohumans(&mut self) {
        let c = self;
        c.cameras.count = (4, 4);
        c.cameras.layout = CameraLayout::Ring {
            jitter_deg: 20.0,
            arc_deg: 360.0,
        };
        c.cameras.radius_x_m = (8.0, 11.0);
        c.cameras.radius_z_m = (8.0, 11.0);
        c.cameras.height_m = (1.2, 4.0);
        c.cameras.hfov_deg = (60.0, 75.0);
        c.cameras.image_sizes = vec![(1920, 1080)];
        c.cameras.aim_jitter_m = 1.0;
        c.people.count = (2, 4);
        c.people.motion_weights = [0.1, 0.3, 0.05, 0.1, 0.25, 0.2];
        c.people.walk_radius_m = (1.0, 2.0);
        c.scene.width_m = (28.0, 32.0);
        c.scene.depth_m = (26.0, 30.0);
        c.scene.height_m = (8.0, 10.0);
        c.scene.furniture = 8;
        c.scene.clutter = 8;
        c.scene.action_half_extent_m = (4.0, 3.5);
        c.scene.checker_m = 1.0;
        let kp = &mut c.keypoint_noise;
        kp.box_sigma_share = 0.4;
        kp.box_small_px = 150.0;
        kp.surface_offset_m = 0.06;
        kp.back_swap_rate = 0.6;
        let bi = &mut c.body_init_noise;
        bi.joint_sigma_deg = 7.0;
        bi.global_orient_sigma_deg = 13.5;
        bi.betas_person_sigma = 0.5;
        bi.betas_shrink = 0.45;
        let pm = &mut c.pointmap_noise;
        pm.pose_rotation_sigma_deg = 4.0;
        pm.pose_translation_sigma = 0.06;
        pm.pose_view_angle_deg = 60.0;
        pm.pose_confidence_deg = 22.0;
        pm.focal_sigma = 0.22;
    }

    /// The error models of the `egoexo` preset (EgoExo4D: one person, 4–6 exocentric cameras
    /// in a cluttered room), fitted like `egohumans`'s to the paper's initialisation row (EgoExo4D,
    /// Table 2) with the release's recipe (`docs/calibration.md`): the same sources, with the
    /// pair-pose errors' wide share and the missed keypoints of a room's occlusions fitted.
    fn calibrate_egoexo(&mut self) {
        let kp = &mut self.keypoint_noise;
        kp.box_sigma_share = 0.3;
        kp.box_small_px = 150.0;
        kp.surface_offset_m = 0.06;
        kp.back_swap_rate = 0.6;
        kp.miss_rate = 0.06;
        let bi = &mut self.body_init_noise;
        bi.betas_person_sigma = 0.5;
        bi.betas_shrink = 0.45;
        let pm = &mut self.pointmap_noise;
        pm.pose_rotation_sigma_deg = 3.0;
        pm.pose_translation_sigma = 0.06;
        pm.pose_view_angle_deg = 60.0;
        pm.pose_confidence_deg = 22.0;
        pm.pose_wide_share = 0.27;
        pm.pose_wide_factor = 4.0;
        pm.focal_sigma = 0.16;
    }

    /// Fixes the camera count (both ends of the range).
    pub fn with_cameras(mut self, n: usize) -> Self {
        self.cameras.count = (n, n);
        self
    }

    /// Fixes the people count (both ends of the range).
    pub fn with_people(mut self, n: usize) -> Self {
        self.people.count = (n, n);
        self
    }

    /// Number of timestamps: ceil(seconds · fps), at least 1.
    pub fn num_frames(&self) -> usize {
        ((self.seconds * self.fps - 1e-9).ceil().max(1.0)) as usize
    }

    /// Frames between pointmap timestamps (≥ 1), or `None` when only k = 0 has pointmaps.
    pub fn pointmap_step(&self) -> Option<usize> {
        if self.pointmap_every_s > 0.0 && self.pointmap_every_s.is_finite() {
            Some(((self.pointmap_every_s * self.fps).round() as usize).max(1))
        } else {
            None
        }
    }

    /// Checks the settings; the error names the offending field.
    pub fn validate(&self) -> Result<(), SimError> {
        let bad =
            |field: &'static str, message: String| Err(SimError::BadConfig { field, message });
        let range_ok = |r: (f64, f64)| r.0.is_finite() && r.1.is_finite() && r.0 <= r.1;
        if !(self.noise.is_finite() && self.noise >= 0.0) {
            return bad("noise", format!("{} must be finite and >= 0", self.noise));
        }
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return bad("fps", format!("{} must be finite and > 0", self.fps));
        }
        if !(self.seconds.is_finite() && self.seconds >= 0.0) {
            return bad(
                "seconds",
                format!("{} must be finite and >= 0", self.seconds),
            );
        }
        let (c0, c1) = self.cameras.count;
        if c0 < 2 || c1 < c0 || c1 > 64 {
            return bad(
                "cameras.count",
                format!("({c0}, {c1}) must be an increasing range within 2..=64"),
            );
        }
        let (p0, p1) = self.people.count;
        if p1 < p0 || p1 > 16 {
            return bad(
                "people.count",
                format!("({p0}, {p1}) must be an increasing range within 0..=16"),
            );
        }
        if self.cameras.image_sizes.is_empty()
            || self
                .cameras
                .image_sizes
                .iter()
                .any(|&(w, h)| w < 16 || h < 16 || w > 16384 || h > 16384)
        {
            return bad(
                "cameras.image_sizes",
                format!(
                    "{:?} must be a non-empty list of sizes within 16..=16384",
                    self.cameras.image_sizes
                ),
            );
        }
        let fov = self.cameras.hfov_deg;
        if !range_ok(fov) || fov.0 <= 1.0 || fov.1 >= 170.0 {
            return bad("cameras.hfov_deg", format!("{fov:?} must lie in (1, 170)"));
        }
        for (field, r) in [
            ("scene.width_m", self.scene.width_m),
            ("scene.depth_m", self.scene.depth_m),
            ("scene.height_m", self.scene.height_m),
            ("cameras.radius_x_m", self.cameras.radius_x_m),
            ("cameras.radius_z_m", self.cameras.radius_z_m),
            ("cameras.height_m", self.cameras.height_m),
            ("people.walk_speed_m_s", self.people.walk_speed_m_s),
            ("people.walk_radius_m", self.people.walk_radius_m),
            ("keypoint_noise.sigma_px", self.keypoint_noise.sigma_px),
        ] {
            if !range_ok(r) || r.0 <= 0.0 {
                return bad(field, format!("{r:?} must be a positive increasing range"));
            }
        }
        let s = self.pointmap_noise.scale_range;
        if !range_ok(s) || s.0 <= 0.0 {
            return bad(
                "pointmap_noise.scale_range",
                format!("{s:?} must be a positive increasing range"),
            );
        }
        if let PointmapSize::Fixed { width, height } = self.pointmap_size {
            if width < 8 || height < 8 || width > 4096 || height > 4096 {
                return bad(
                    "pointmap_size",
                    format!("{width}×{height} must lie within 8..=4096"),
                );
            }
        }
        for (field, rate) in [
            ("keypoint_noise.wide_share", self.keypoint_noise.wide_share),
            ("keypoint_noise.miss_rate", self.keypoint_noise.miss_rate),
            ("keypoint_noise.swap_rate", self.keypoint_noise.swap_rate),
            (
                "keypoint_noise.detection_miss_rate",
                self.keypoint_noise.detection_miss_rate,
            ),
            (
                "keypoint_noise.identity_swap_rate",
                self.keypoint_noise.identity_swap_rate,
            ),
        ] {
            if !(0.0..=1.0).contains(&rate) {
                return bad(field, format!("{rate} must be a probability in [0, 1]"));
            }
        }
        if self.keypoint_noise.occlusion_downsample == 0 {
            return bad("keypoint_noise.occlusion_downsample", "must be >= 1".into());
        }
        if self
            .people
            .motion_weights
            .iter()
            .any(|w| !(w.is_finite() && *w >= 0.0))
            || self.people.motion_weights.iter().sum::<f64>() <= 0.0
        {
            return bad(
                "people.motion_weights",
                format!(
                    "{:?} must be >= 0 with a positive sum",
                    self.people.motion_weights
                ),
            );
        }
        Ok(())
    }
}

/// One `PATH=VALUE` change to a [`SimConfig`]: PATH names a field by its place in the
/// configuration (`pointmap_noise.pose_confidence_deg`, `people.count`), VALUE is JSON
/// (`5`, `[2, 2]`, `true`) or, when it is not, a string.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSetting {
    /// Dotted path of the field, e.g. `pointmap_noise.pose_confidence_deg`.
    pub path: String,
    /// The new value (JSON; a string when the text is not JSON).
    pub value: serde_json::Value,
}

impl std::str::FromStr for SimSetting {
    type Err = SimError;

    fn from_str(text: &str) -> Result<Self, SimError> {
        let (path, value) = text.split_once('=').ok_or_else(|| SimError::BadSetting {
            path: text.to_string(),
            message: "expected PATH=VALUE, e.g. pointmap_noise.pose_confidence_deg=5".into(),
        })?;
        let path = path.trim();
        if path.is_empty() {
            return Err(SimError::BadSetting {
                path: text.to_string(),
                message: "the path before `=` is empty".into(),
            });
        }
        let value = value.trim();
        let value = serde_json::from_str(value)
            .unwrap_or_else(|_| serde_json::Value::String(value.to_string()));
        Ok(SimSetting {
            path: path.to_string(),
            value,
        })
    }
}

impl std::fmt::Display for SimSetting {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}={}", self.path, self.value)
    }
}

impl SimConfig {
    /// The configuration with `settings` applied in order. An unknown path is refused with the
    /// names that exist at that level; a value of the wrong type with what the field takes.
    pub fn with_settings(&self, settings: &[SimSetting]) -> Result<SimConfig, SimError> {
        let bad = |path: &str, message: String| SimError::BadSetting {
            path: path.to_string(),
            message,
        };
        let mut root = serde_json::to_value(self).map_err(|e| bad("", e.to_string()))?;
        let mut config = self.clone();
        for setting in settings {
            let mut node = &mut root;
            let mut walked = String::new();
            for part in setting.path.split('.') {
                let group = if walked.is_empty() {
                    "the configuration".to_string()
                } else {
                    format!("`{walked}`")
                };
                let serde_json::Value::Object(fields) = node else {
                    return Err(bad(
                        &setting.path,
                        format!("{group} is a single value, it has no `{part}`"),
                    ));
                };
                let names: Vec<String> = fields.keys().cloned().collect();
                node = fields.get_mut(part).ok_or_else(|| {
                    bad(
                        &setting.path,
                        format!("{group} has no `{part}`; it has {}", names.join(", ")),
                    )
                })?;
                if !walked.is_empty() {
                    walked.push('.');
                }
                walked.push_str(part);
            }
            *node = setting.value.clone();
            // Each setting is checked on its own, so that the error names the one at fault.
            config = serde_json::from_value(root.clone())
                .map_err(|e| bad(&setting.path, format!("{} (value {})", e, setting.value)))?;
        }
        Ok(config)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_have_their_documented_counts() {
        let expect = [
            ("rig2", (2, 2), (2, 2)),
            ("rig4", (4, 4), (4, 4)),
            ("rig8", (8, 8), (6, 6)),
            ("egoexo", (4, 6), (1, 1)),
            ("court", (8, 8), (6, 6)),
            ("egohumans", (4, 4), (2, 4)),
        ];
        for (name, cams, people) in expect {
            let c = SimConfig::preset(name).unwrap();
            assert_eq!(c.cameras.count, cams, "{name}");
            assert_eq!(c.people.count, people, "{name}");
            c.validate().unwrap();
        }
        assert_eq!(PRESET_NAMES.len(), expect.len());
    }

    #[test]
    fn unknown_preset_lists_the_valid_names() {
        let e = SimConfig::preset("rig5").unwrap_err().to_string();
        for name in PRESET_NAMES {
            assert!(e.contains(name), "{e}");
        }
    }

    #[test]
    fn validation_names_the_field() {
        let c = SimConfig {
            noise: -1.0,
            ..SimConfig::default()
        };
        assert!(matches!(
            c.validate(),
            Err(SimError::BadConfig { field: "noise", .. })
        ));
        let c = SimConfig::default().with_cameras(1);
        assert!(matches!(
            c.validate(),
            Err(SimError::BadConfig {
                field: "cameras.count",
                ..
            })
        ));
        let mut c = SimConfig::default();
        c.keypoint_noise.identity_swap_rate = 1.5;
        assert!(matches!(
            c.validate(),
            Err(SimError::BadConfig {
                field: "keypoint_noise.identity_swap_rate",
                ..
            })
        ));
    }

    #[test]
    fn frame_count_and_pointmap_step() {
        let mut c = SimConfig {
            seconds: 2.0,
            fps: 10.0,
            pointmap_every_s: 0.5,
            ..SimConfig::default()
        };
        assert_eq!(c.num_frames(), 20);
        assert_eq!(c.pointmap_step(), Some(5));
        c.pointmap_every_s = 0.0;
        assert_eq!(c.pointmap_step(), None);
        c.seconds = 0.0;
        assert_eq!(c.num_frames(), 1);
    }

    fn set(config: &SimConfig, settings: &[&str]) -> Result<SimConfig, SimError> {
        let parsed: Vec<SimSetting> = settings
            .iter()
            .map(|s| s.parse())
            .collect::<Result<_, _>>()?;
        config.with_settings(&parsed)
    }

    #[test]
    fn settings_change_the_named_fields_and_nothing_else() {
        let preset = SimConfig::preset("rig4").unwrap();
        let changed = set(
            &preset,
            &[
                "pointmap_noise.pose_confidence_deg=5",
                "people.count=[2, 3]",
                "images=false",
                "name=mine",
                "pointmap_noise.pose_confidence_deg=6.5",
            ],
        )
        .unwrap();
        let mut expected = preset.clone();
        expected.pointmap_noise.pose_confidence_deg = 6.5;
        expected.people.count = (2, 3);
        expected.images = false;
        expected.name = "mine".into();
        assert_eq!(changed, expected);
        assert_eq!(preset.with_settings(&[]).unwrap(), preset);
    }

    #[test]
    fn a_bad_setting_is_refused_with_what_exists_or_what_it_takes() {
        let preset = SimConfig::preset("rig4").unwrap();
        let refused = |settings: &[&str], expect: &[&str]| {
            let message = set(&preset, settings).unwrap_err().to_string();
            assert!(expect.iter().all(|x| message.contains(x)), "{message}");
        };
        refused(
            &["pointmap_noise.pose_confidence=5"],
            &[
                "`pointmap_noise.pose_confidence`",
                "`pointmap_noise` has no `pose_confidence`",
                "pose_confidence_deg",
            ],
        );
        refused(
            &["noize=2"],
            &["the configuration has no `noize`", "pointmap_noise"],
        );
        refused(&["noise.level=2"], &["`noise` is a single value"]);
        refused(
            &["pointmap_noise.pose_confidence_deg=high"],
            &[
                "`pointmap_noise.pose_confidence_deg`",
                "expected f64",
                "\"high\"",
            ],
        );
        // The first bad one of several is named.
        refused(&["images=false", "people.count=4"], &["`people.count`"]);
        for text in ["pose_confidence_deg", "=5"] {
            let e = text.parse::<SimSetting>().unwrap_err().to_string();
            assert!(e.contains("PATH=VALUE") || e.contains("empty"), "{e}");
        }
    }
}
