//! Body models in the SMPL-X `.npz` layout: loading, the forward pass (joints, vertices), the
//! COCO-WholeBody keypoint map, and a keypoints-only fast path with analytic Jacobians.

mod forward;
mod keypoints;
mod model;
mod npz;

pub use forward::{BodyOutput, BodyParams};
pub use keypoints::{
    coco_wholebody_keypoint_weight, left_right_pairs, KeypointJacobians, KeypointSource, Keypoints,
    BODY_AND_FEET_COUNT, COCO17_COUNT, COCO_WHOLEBODY_COUNT,
};
pub use model::{BodyModel, BodyModelParts, OPEN_BODY_NAME};

use std::path::PathBuf;

/// Number of joints of the SMPL-X kinematic tree.
pub const NUM_JOINTS: usize = 55;
/// Body pose joints (excluding the pelvis, whose rotation is `global_orient`).
pub const NUM_BODY_JOINTS: usize = 21;
/// Joints per hand.
pub const NUM_HAND_JOINTS: usize = 15;
/// Length of SMPL-X's pose-corrective feature vector: 54 non-root joints × 9.
pub const NUM_POSE_FEATURES: usize = (NUM_JOINTS - 1) * 9;
/// The shape columns of `shapedirs` end here; columns after it are expression directions.
pub const MAX_SHAPE_COMPONENTS: usize = 300;
/// Number of betas the HSfM release optimises.
pub const DEFAULT_NUM_BETAS: usize = 10;

/// Index of `global_orient` in the full pose; body pose is 1..22, then jaw, eyes, hands.
pub const PELVIS: usize = 0;
/// Index of the jaw in the full pose.
pub const JAW: usize = 22;
/// Index of the left eye in the full pose.
pub const LEFT_EYE: usize = 23;
/// Index of the right eye in the full pose.
pub const RIGHT_EYE: usize = 24;
/// First of the 15 left-hand joints in the full pose (25..40).
pub const LEFT_HAND_START: usize = 25;
/// First of the 15 right-hand joints in the full pose (40..55).
pub const RIGHT_HAND_START: usize = 40;

/// SMPL-X parents (DESIGN §5.5); the pelvis has none.
pub const SMPLX_PARENTS: [i32; NUM_JOINTS] = [
    -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 15, 15, 15, 20, 25,
    26, 20, 28, 29, 20, 31, 32, 20, 34, 35, 20, 37, 38, 21, 40, 41, 21, 43, 44, 21, 46, 47, 21, 49,
    50, 21, 52, 53,
];

/// SMPL-X joint names in kinematic-tree order.
pub const SMPLX_JOINT_NAMES: [&str; NUM_JOINTS] = [
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "jaw",
    "left_eye_smplhf",
    "right_eye_smplhf",
    "left_index1",
    "left_index2",
    "left_index3",
    "left_middle1",
    "left_middle2",
    "left_middle3",
    "left_pinky1",
    "left_pinky2",
    "left_pinky3",
    "left_ring1",
    "left_ring2",
    "left_ring3",
    "left_thumb1",
    "left_thumb2",
    "left_thumb3",
    "right_index1",
    "right_index2",
    "right_index3",
    "right_middle1",
    "right_middle2",
    "right_middle3",
    "right_pinky1",
    "right_pinky2",
    "right_pinky3",
    "right_ring1",
    "right_ring2",
    "right_ring3",
    "right_thumb1",
    "right_thumb2",
    "right_thumb3",
];

/// The 21 SMPL-X "vertex joints" (face, feet, fingertips) on the real SMPL-X mesh
/// (V = 10475), in SMPL-X's order: nose, right eye, left eye, right ear, left ear, left big toe,
/// left small toe, left heel, right big toe, right small toe, right heel, left thumb, index,
/// middle, ring, pinky tips, right thumb, index, middle, ring, pinky tips.
pub const SMPLX_VERTEX_JOINT_IDS: [u32; 21] = [
    9120, 9929, 9448, 616, 6, 5770, 5780, 8846, 8463, 8474, 8635, 5361, 4933, 5058, 5169, 5286,
    8079, 7669, 7794, 7905, 8022,
];
/// Vertex count of the real SMPL-X mesh.
pub const SMPLX_NUM_VERTICES: usize = 10475;
/// The key under which a file may carry its own vertex joints (the open body does).
pub const VERTEX_JOINT_IDS_KEY: &str = "hsfm_vertex_joint_ids";

/// Errors at the body-model boundary.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BodyError {
    /// The file could not be opened or read.
    #[error("cannot read body model {path}: {message}")]
    Io {
        /// The body model file.
        path: PathBuf,
        /// The I/O error.
        message: String,
    },
    /// The file is not a zip (`.npz`) archive.
    #[error("{path} is not an .npz archive ({message}); body models use the SMPL-X .npz layout")]
    NotNpz {
        /// The body model file.
        path: PathBuf,
        /// Why the archive could not be read.
        message: String,
    },
    /// An array the SMPL-X layout needs is missing.
    #[error("{path} is not a body model: key `{key}` is missing (SMPL-X layout needs v_template, f, shapedirs, J_regressor, weights, kintree_table)")]
    MissingKey {
        /// The body model file.
        path: PathBuf,
        /// The missing array's key, e.g. `shapedirs`.
        key: String,
    },
    /// An array of the wrong type, shape or values.
    #[error("{path}: `{key}` {message}")]
    BadArray {
        /// The body model file.
        path: PathBuf,
        /// The array's key.
        key: String,
        /// What is wrong with it.
        message: String,
    },
    /// Parameters or values whose length (or an index) does not fit the model.
    #[error("body model `{model}`: {field} has {got} values, expected {expected}")]
    BadParams {
        /// The model's name.
        model: String,
        /// What was given, e.g. `betas`, `vertices`, `keypoint index`.
        field: &'static str,
        /// How many values were given (or the index).
        got: usize,
        /// What the model accepts.
        expected: String,
    },
}
