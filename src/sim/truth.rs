//! Ground truth, public: cameras, people (parameters, joints, keypoints), per-view keypoint
//! visibility, pair scales and depth maps, in forms the metrics and tests use directly.

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::people::Motion;
use crate::body::{BodyParams, COCO17_COUNT};
use crate::geometry::Se3;
use crate::observation::Frame;

/// Why a keypoint is or is not seen in a view.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum KeypointStatus {
    /// In the image and not hidden behind a rendered surface.
    Visible,
    /// In the image but behind another surface (the scene, another person, or the person's
    /// own body by more than the self-occlusion margin).
    Occluded,
    /// Projects outside the image.
    OutsideImage,
    /// Behind the camera.
    BehindCamera,
    /// The body model cannot place it.
    Unavailable,
}

/// One person at one timestamp, world frame.
#[derive(Debug, Clone, PartialEq)]
pub struct PersonTruth {
    /// Identity across cameras and timestamps.
    pub person_id: u32,
    /// What the person does.
    pub motion: Motion,
    /// The body model's parameters at this time, world frame.
    pub params: BodyParams,
    /// The 55 posed joints.
    pub joints: Vec<Vector3<f64>>,
    /// The 133 COCO-WholeBody keypoints (unavailable ones at the origin).
    pub keypoints: Vec<Vector3<f64>>,
    /// Whether the model can place each of the 133 keypoints.
    pub keypoint_available: Vec<bool>,
    /// Feet off the ground.
    pub jumping: bool,
    /// y of the lowest mesh vertex (0 unless jumping).
    pub lowest_vertex_y: f64,
}

impl PersonTruth {
    /// The 17 COCO body keypoints (the metrics' joints).
    pub fn coco17(&self) -> Vec<Vector3<f64>> {
        self.keypoints[..COCO17_COUNT].to_vec()
    }
}

/// One person as one camera saw them.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewPersonTruth {
    /// The person's true identity.
    pub person_id: u32,
    /// The `person_id` the view's detection carries: `person_id` itself unless an identity
    /// swap (`keypoint_noise.identity_swap_rate`) gave it another person's.
    pub reported_id: u32,
    /// Exact projections of the 133 keypoints, image pixels (NaN when behind the camera or
    /// unavailable).
    pub pixels: Vec<Vector2<f64>>,
    /// Visibility of each of the 133 keypoints in this view.
    pub status: Vec<KeypointStatus>,
    /// Whether a detection was reported in the frame's observations.
    pub detected: bool,
    /// Whether that detection's left/right keypoints were swapped.
    pub swapped: bool,
    /// The pixel σ drawn for this (person, view), including the noise scale.
    pub sigma_px: f64,
    /// The size-scaled error's pixel scale ν · `box_sigma_share` · (h + `box_small_px`):
    /// keypoint k's σ is `sigma_px` + this · κ_k (0 when that error is off).
    pub size_sigma_px: f64,
}

/// The unknown scale of one directed pair (pts = scale · (metric points in i's frame)) and the
/// error of its relative pose (`sim::pointmaps`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PairTruth {
    /// Index of camera i (whose frame the points are in), in camera order.
    pub camera_i: usize,
    /// Index of camera j, in camera order.
    pub camera_j: usize,
    /// The pair's scale: pointmap units per metre.
    pub scale: f64,
    /// The angle of the pose error ΔT_e that view j's points carry, degrees.
    #[serde(default)]
    pub rotation_error_deg: f64,
    /// The factor g on view j's confidence gain that goes with it (1: none).
    #[serde(default = "one")]
    pub confidence_quality: f64,
}

fn one() -> f64 {
    1.0
}

/// Ground truth of one timestamp.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameTruth {
    /// Timestamp index k, from 0.
    pub index: usize,
    /// Time since the first timestamp, seconds.
    pub time_s: f64,
    /// Stamp, nanoseconds since the epoch.
    pub stamp_ns: i64,
    /// `camera_from_world` of every camera at this time, in camera order.
    pub camera_from_world: Vec<Se3>,
    /// People in person_id order.
    pub people: Vec<PersonTruth>,
    /// `views[c][h]`: person h as camera c saw them.
    pub views: Vec<Vec<ViewPersonTruth>>,
    /// One per pointmap of the frame, same order; empty at keypoints-only timestamps.
    pub pairs: Vec<PairTruth>,
    /// True depth (z, metres) per camera at pointmap resolution, row-major; empty at
    /// keypoints-only timestamps.
    pub depth_maps: Vec<Vec<f32>>,
}

impl FrameTruth {
    /// The 17 COCO body joints of every person, world frame: the metrics' `true_joints`.
    pub fn coco17_joints(&self) -> Vec<Vec<Vector3<f64>>> {
        self.people.iter().map(PersonTruth::coco17).collect()
    }

    /// A person by id.
    pub fn person(&self, person_id: u32) -> Option<&PersonTruth> {
        self.people.iter().find(|p| p.person_id == person_id)
    }

    /// The 17 COCO body joints of the people `person_ids` names, in that order (an id the
    /// truth does not know is skipped): the metrics' `true_joints` beside a solution's.
    pub fn coco17_joints_of(&self, person_ids: &[u32]) -> Vec<Vec<Vector3<f64>>> {
        person_ids
            .iter()
            .filter_map(|id| self.person(*id).map(PersonTruth::coco17))
            .collect()
    }
}

/// One timestamp: the observations and their ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct SimFrame {
    /// The observations, as the solver receives them.
    pub frame: Frame,
    /// Their ground truth.
    pub truth: FrameTruth,
}
