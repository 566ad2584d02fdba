//! Geometry core: rotations (SO(3)), rigid and similarity transforms (SE(3), Sim(3)), the
//! pinhole camera with its Jacobians, and weighted Umeyama alignment.
//!
//! Conventions: axis-angle vectors for rotations; quaternions ordered (x, y, z, w) as in ROS;
//! transforms are named `b_from_a` and map points of frame `a` into frame `b`.

mod camera;
mod se3;
mod sim3;
mod so3;
mod umeyama;

pub use camera::{PinholeCamera, Projection};
pub use se3::Se3;
pub use sim3::Sim3;
pub use so3::{hat, vee, So3};
pub use umeyama::{umeyama_se3, umeyama_sim3, AlignmentMoments};

/// Errors at the geometry boundary.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeometryError {
    /// The point sets handed to an alignment have different lengths.
    #[error("alignment needs as many source as target points: got {source_len} source and {target_len} target points")]
    LengthMismatch {
        /// Source points given.
        source_len: usize,
        /// Target points given.
        target_len: usize,
    },
    /// The weights handed to an alignment do not match the points.
    #[error(
        "alignment needs one weight per point: got {weights_len} weights for {points_len} points"
    )]
    WeightCountMismatch {
        /// Weights given.
        weights_len: usize,
        /// Points given.
        points_len: usize,
    },
    /// A weight is negative or not finite.
    #[error("alignment weight {index} is {value}; weights must be finite and >= 0")]
    BadWeight {
        /// Index of the weight.
        index: usize,
        /// The weight.
        value: f64,
    },
    /// A point coordinate is NaN or infinite.
    #[error("{which} point {index} is not finite: {value:?}")]
    NonFinitePoint {
        /// `source` or `target`.
        which: &'static str,
        /// Index of the point in its set.
        index: usize,
        /// The point's coordinates.
        value: [f64; 3],
    },
    /// Too few points, or all on one line, to fix a rotation.
    #[error("degenerate alignment: {reason}; a rotation needs at least 3 non-collinear points with non-zero weight in both sets")]
    Degenerate {
        /// Why the point sets fix no rotation.
        reason: String,
    },
    /// A quaternion of zero or non-finite norm.
    #[error(
        "quaternion (x, y, z, w) = {0:?} has no direction: its norm must be finite and non-zero"
    )]
    BadQuaternion([f64; 4]),
}
