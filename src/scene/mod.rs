//! The scene: DUSt3R-style pair pointmaps and their global alignment (L_Places, DESIGN §5.2)
//! into one world of per-view depth maps, camera poses and focals, with the MST
//! initialisation and two solvers of the same objective (`reference`: the release's Adam
//! schedule; `fast`: block-exact closed forms).

pub(crate) mod fast;
mod init;
pub(crate) mod poses;
mod problem;
pub(crate) mod reference;

pub use fast::{align_fast, FastOptions, FastReport};
pub use init::{estimate_focal, init_mst};
pub use problem::{PairData, SceneProblem, SceneState, BASE_PAIR_SCALE};
pub use reference::{align_reference, ReferenceOptions, ReferenceReport};

/// Errors at the scene boundary.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SceneError {
    /// A pointmap pair that cannot be used (unknown camera, self-pair, sizes or array lengths).
    #[error("pointmap pair ({camera_i}, {camera_j}): {message}")]
    BadPair {
        /// Camera i of the pair.
        camera_i: String,
        /// Camera j of the pair.
        camera_j: String,
        /// What is wrong with it.
        message: String,
    },
    #[error(
        "camera `{camera}` appears in no pointmap pair; every camera needs pairs with the others"
    )]
    /// A camera that appears in no pointmap pair.
    CameraWithoutPairs {
        /// The camera id.
        camera: String,
    },
    /// The pairs' graph does not connect every camera.
    #[error("the pointmap pairs do not connect all cameras: {unreached:?} cannot be reached from {first}")]
    Disconnected {
        /// The first camera (the reference), where the search starts.
        first: String,
        /// The cameras it cannot reach.
        unreached: Vec<String>,
    },
    /// Fewer than two cameras (the count given).
    #[error("scene alignment needs at least 2 cameras, got {0}")]
    TooFewCameras(usize),
    /// Aligning one pair during the initialisation failed.
    #[error("alignment of pair ({camera_i}, {camera_j}) failed: {message}")]
    Alignment {
        /// Camera i of the pair.
        camera_i: String,
        /// Camera j of the pair.
        camera_j: String,
        /// Why the alignment failed.
        message: String,
    },
}
