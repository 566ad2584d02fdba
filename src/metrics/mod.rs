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
    CameraCountMismatch {
        /// Predicted cameras.
        pred: usize,
        /// True cameras.
        truth: usize,
    },
    /// Fewer than two cameras.
    #[error("camera metrics need at least 2 cameras, got {cameras}")]
    TooFewCameras {
        /// Cameras given.
        cameras: usize,
    },
    /// Predicted and true people lists differ in length.
    #[error("{pred} predicted people but {truth} true people: match them by person_id first")]
    PeopleCountMismatch {
        /// Predicted people.
        pred: usize,
        /// True people.
        truth: usize,
    },
    /// One person has different joint counts in prediction and truth.
    #[error("person {person}: {pred} predicted joints but {truth} true joints")]
    JointCountMismatch {
        /// Index of the person in the lists.
        person: usize,
        /// Predicted joints of the person.
        pred: usize,
        /// True joints of the person.
        truth: usize,
    },
    /// The metric is undefined for this input.
    #[error("{metric} is not applicable: {reason}")]
    NotApplicable {
        /// The metric, e.g. `s-TE`.
        metric: &'static str,
        /// Why it does not apply.
        reason: &'static str,
    },
    /// A threshold is not a finite positive number.
    #[error("threshold {name} = {value} must be finite and > 0")]
    BadThreshold {
        /// The threshold list, e.g. `rotation_thresholds_deg`.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// An alignment failed (degenerate point sets, NaN).
    #[error("alignment failed: {0}")]
    Alignment(#[from] GeometryError),
}
