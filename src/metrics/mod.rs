//! The paper's evaluation metrics (DESIGN §7): human joint errors after world, group and
//! per-person alignment, and camera errors after SE(3)/Sim(3) alignment of the centres.

mod cameras;
mod humans;
mod report;

pub use cameras::{
    ae_deg, centre_errors_se3, centre_errors_sim3, relative_rotation_errors_deg, s_te, scene_scale,
    share_within, te,
};
pub use humans::{
    ga_mpjpe_errors, pa_mpjpe_errors, w_mpjpe_errors, world_alignment_from_cameras, PeopleJoints,
};
pub use report::{EvalFrame, MetricsConfig, MetricsReport, ScoredFrame};

use crate::geometry::GeometryError;

/// Errors at the metrics boundary.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MetricsError {
    /// Predicted and true camera lists differ in length.
    #[error("{pred} predicted cameras but {truth} true cameras: match them by camera id first")]
    CameraCountMismatch { pred: usize, truth: usize },
    /// Fewer than two cameras.
    #[error("camera metrics need at least 2 cameras, got {cameras}")]
    TooFewCameras { cameras: usize },
    /// Predicted and true people lists differ in length.
    #[error("{pred} predicted people but {truth} true people: match them by person_id first")]
    PeopleCountMismatch { pred: usize, truth: usize },
    /// One person has different joint counts in prediction and truth.
    #[error("person {person}: {pred} predicted joints but {truth} true joints")]
    JointCountMismatch {
        person: usize,
        pred: usize,
        truth: usize,
    },
    /// The metric is undefined for this input.
    #[error("{metric} is not applicable: {reason}")]
    NotApplicable {
        metric: &'static str,
        reason: &'static str,
    },
    /// A threshold is not a finite positive number.
    #[error("threshold {name} = {value} must be finite and > 0")]
    BadThreshold { name: &'static str, value: f64 },
    /// An alignment failed (degenerate point sets, NaN).
    #[error("alignment failed: {0}")]
    Alignment(#[from] GeometryError),
}
