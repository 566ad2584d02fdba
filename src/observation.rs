//! One timestamp's observations as the solver consumes them: per camera the detected people
//! (2D keypoints, boxes, an optional HMR-style body initialisation) and optionally an image;
//! per directed camera pair a DUSt3R-style pointmap. Layouts mirror `hsfm_msgs` (DESIGN §4):
//! flat row-major float32 arrays, image pixels for keypoints and boxes.

use serde::{Deserialize, Serialize};

/// An HMR-style body initialisation in the camera's frame (SMPL-X conventions).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BodyInit {
    /// Axis-angle of the pelvis in the camera frame.
    pub global_orient: [f32; 3],
    /// 21 × 3 axis-angle, flat.
    pub body_pose: Vec<f32>,
    /// 30 × 3 axis-angle (left hand first), flat; may be empty.
    pub hand_pose: Vec<f32>,
    /// Shape coefficients.
    pub betas: Vec<f32>,
}

/// One detected person in one camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PersonObservation {
    /// Identity across cameras and time (re-identification is upstream's job).
    pub person_id: u32,
    /// Bounding box (x1, y1, x2, y2), image pixels.
    pub bbox: [f32; 4],
    /// Detection score in [0, 1].
    pub score: f32,
    /// K × (u, v, confidence), image pixels; K = 133 (COCO-WholeBody) or 17 (COCO).
    pub keypoints: Vec<[f32; 3]>,
    /// Optional body initialisation.
    pub body_init: Option<BodyInit>,
}

/// An 8-bit RGB image, row-major, 3 bytes per pixel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RgbImage {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Pixel bytes, width × height × 3, rows top to bottom.
    pub data: Vec<u8>,
}

/// Everything one camera saw at one timestamp.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraObservation {
    /// Camera identifier (as in the messages' `camera_id`).
    pub camera_id: String,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// The people detected (may be empty).
    pub people: Vec<PersonObservation>,
    /// The image at pointmap resolution, for coloured clouds; optional.
    pub image: Option<RgbImage>,
}

/// A pointmap pair like DUSt3R's: views i and j, both in i's camera frame, at an unknown
/// scale, at network resolution.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairPointmap {
    /// Camera i, whose optical frame both views' points are in.
    pub camera_i: String,
    /// Camera j (≠ `camera_i`).
    pub camera_j: String,
    /// Pointmap (network) width, pixels (e.g. 512 of 512 × 288).
    pub width: u32,
    /// Pointmap height, pixels.
    pub height: u32,
    /// (sx, sy, ox, oy): pointmap pixel = s · image pixel − o, per axis.
    pub crop: [f32; 4],
    /// H × W × 3: view i's points in i's frame.
    pub pts_i: Vec<f32>,
    /// H × W × 3: view j's points in i's frame.
    pub pts_j: Vec<f32>,
    /// H × W confidences of view i (≥ 1).
    pub conf_i: Vec<f32>,
    /// H × W confidences of view j (≥ 1).
    pub conf_j: Vec<f32>,
}

impl PairPointmap {
    /// Number of pixels, W × H.
    pub fn pixels(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Maps an image pixel to this pointmap's pixel frame.
    pub fn image_to_pointmap(&self, u: f64, v: f64) -> (f64, f64) {
        let [sx, sy, ox, oy] = self.crop.map(f64::from);
        (sx * u - ox, sy * v - oy)
    }
}

/// One timestamp's synchronised observations.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Frame {
    /// Exposure time, nanoseconds since the epoch.
    pub stamp_ns: i64,
    /// Every camera's observations, in rig order.
    pub cameras: Vec<CameraObservation>,
    /// Directed pairs; empty at keypoints-only timestamps.
    pub pointmaps: Vec<PairPointmap>,
}

impl Frame {
    /// The ids of the people any camera observed, sorted, each once.
    pub fn person_ids(&self) -> Vec<u32> {
        let mut ids: Vec<u32> = self
            .cameras
            .iter()
            .flat_map(|c| c.people.iter().map(|p| p.person_id))
            .collect();
        ids.sort_unstable();
        ids.dedup();
        ids
    }
}
