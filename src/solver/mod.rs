//! The HSfM problem: people, places and cameras jointly (DESIGN §5) — the human terms, the
//! world initialisation, and the solvers.

pub mod bodies;
pub mod cold;
pub mod humans;
pub mod init;
pub mod joint;
pub mod sequence;
pub mod warm;

/// Errors at the solver boundary.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolverError {
    #[error("no person is seen in the reference camera `{camera}` and any other view; the world cannot be initialised from people")]
    NoAnchor { camera: String },
    #[error("no scene yet: a keypoints-only timestamp needs an earlier timestamp with pointmaps")]
    NoScene,
    #[error("scale recovery failed: {0}")]
    Scale(String),
    #[error("body model: {0}")]
    Body(#[from] crate::body::BodyError),
    #[error("scene: {0}")]
    Scene(#[from] crate::scene::SceneError),
}
