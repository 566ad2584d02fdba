//! `--body-model PATH`, the flag every subcommand that evaluates bodies takes, and the model
//! it names (the built-in open body without it).

use std::path::{Path, PathBuf};

use clap::Args;
use hsfm::body::BodyModel;

use crate::outcome::Error;

/// The body model a subcommand runs with.
#[derive(Debug, Clone, Args)]
pub struct BodyModelArg {
    /// Body model in the SMPL-X .npz layout (default: the built-in open body).
    #[arg(long, value_name = "PATH")]
    body_model: Option<PathBuf>,
}

impl BodyModelArg {
    /// The file given, if any.
    pub fn path(&self) -> Option<&Path> {
        self.body_model.as_deref()
    }

    /// The model at the path given, or the open body.
    pub fn load(&self) -> Result<BodyModel, Error> {
        Ok(match self.path() {
            Some(path) => BodyModel::load(path)?,
            None => BodyModel::open_body()?,
        })
    }
}
