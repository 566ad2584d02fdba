//! The HSfM problem: people, places and cameras jointly (DESIGN §5) — the human terms, the
//! world initialisation, and the solvers.

pub mod bodies;
pub mod cheirality;
mod cholesky;
pub mod cold;
pub mod humans;
pub mod init;
pub mod joint;
pub mod left_right;
pub mod prepared;
pub mod reference;
pub mod sequence;
mod solution;
mod start;
pub mod warm;
pub mod warm_full;

/// Which solver runs the joint optimisation (DESIGN §5.4): the structured fast solver, or the
/// release's Adam schedule as the faithful baseline it is measured against. Parses from and
/// prints as `fast` / `reference` (the command line's `--mode`), the same names in serde.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum SolverMode {
    /// Closed forms, Gauss–Newton / Levenberg–Marquardt with analytic Jacobians.
    #[default]
    Fast,
    /// The release's Adam schedule over DUSt3R's parametrisation ([`reference`]).
    Reference,
}

impl SolverMode {
    /// Every mode, fast first.
    pub const ALL: [SolverMode; 2] = [SolverMode::Fast, SolverMode::Reference];

    /// The mode's name on the command line and in serde: `fast` or `reference`.
    pub fn name(self) -> &'static str {
        match self {
            SolverMode::Fast => "fast",
            SolverMode::Reference => "reference",
        }
    }
}

impl std::fmt::Display for SolverMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for SolverMode {
    type Err = String;

    /// `fast` or `reference` (case-insensitive), so that clap can take it with `value_parser`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| format!("unknown solver mode `{s}`: expected `fast` or `reference`"))
    }
}

/// Errors at the solver boundary.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolverError {
    /// No person is seen by the reference camera and at least one other view, so no anchor.
    #[error("no person is seen in the reference camera `{camera}` and any other view; the world cannot be initialised from people")]
    NoAnchor {
        /// Id of the reference camera.
        camera: String,
    },
    /// A keypoints-only timestamp arrived before any timestamp with pointmaps.
    #[error("no scene yet: a keypoints-only timestamp needs an earlier timestamp with pointmaps")]
    NoScene,
    /// The previous solution cannot seed this timestamp (e.g. the pointmap size changed).
    #[error("warm start not possible ({0}); the timestamp needs a cold solve")]
    WarmStart(String),
    /// The solver's options failed validation.
    #[error("invalid solver options: {0}")]
    InvalidOptions(String),
    /// The scale α, a camera's placement or a singular normal-equation block failed.
    #[error("scale recovery failed: {0}")]
    Scale(String),
    /// An SMPL-X body-model error, e.g. parameters whose length does not fit the model.
    #[error("body model: {0}")]
    Body(#[from] crate::body::BodyError),
    /// A scene error: unusable pointmap pairs, or a pair alignment that failed.
    #[error("scene: {0}")]
    Scene(#[from] crate::scene::SceneError),
}

#[cfg(test)]
mod tests {
    use super::SolverMode;

    #[test]
    fn solver_mode_names_round_trip() {
        for mode in SolverMode::ALL {
            assert_eq!(mode.name().parse::<SolverMode>(), Ok(mode));
            assert_eq!(mode.to_string(), mode.name());
            let json = serde_json::to_string(&mode).unwrap();
            assert_eq!(json, format!("\"{}\"", mode.name()));
            assert_eq!(serde_json::from_str::<SolverMode>(&json).unwrap(), mode);
        }
        assert_eq!(
            " Reference ".parse::<SolverMode>(),
            Ok(SolverMode::Reference)
        );
        let err = "slow".parse::<SolverMode>().unwrap_err();
        assert!(err.contains("`fast` or `reference`"), "{err}");
        assert_eq!(SolverMode::default(), SolverMode::Fast);
    }
}
