//! `hsfm bench TARGET`: one nested subcommand per benchmark of [`hsfm::bench`], each in its own
//! module with only its own flags and their defaults, so that clap refuses a flag of another
//! target as a usage error. The flags every target takes are [`Common`].

mod body;
mod calibrate;
mod node;
mod replay;
mod scene;
mod sequence;
mod solve;

use clap::{Args, Subcommand};

use crate::body::BodyModelArg;
use crate::outcome::{Error, Outcome};

/// What `hsfm bench` measures.
#[derive(Debug, Subcommand)]
pub enum BenchTarget {
    /// Body model keypoints and Jacobians against central differences, and full-mesh
    /// vertices, on the given model and on a random SMPL-X-sized one.
    Body(body::BodyBenchArgs),
    /// Fast against reference scene alignment: accuracy over noise, optionally scaling.
    Scene(scene::SceneBenchArgs),
    /// The paper's metrics table of cold solves (world initialisation, ablations, fast and
    /// reference), then warm keypoints-only and warm joint timings.
    Solve(solve::SolveBenchArgs),
    /// One walking sequence solved warm against independent cold solves of every k-th
    /// timestamp.
    Sequence(sequence::SequenceBenchArgs),
    /// Replay frames/s of keypoints-only and full bags, and peak memory of a short against
    /// a long bag.
    Replay(replay::ReplayBenchArgs),
    /// The live node's latency and memory, fed over DDS and over iceoryx2, inside a private
    /// loopback-only network namespace.
    Node(node::NodeBenchArgs),
    /// A calibrated preset's initialisation and people-only rows against the paper's.
    Calibrate(calibrate::CalibrateBenchArgs),
}

/// The flags of every bench target.
#[derive(Debug, Args)]
pub struct Common {
    /// Print one JSON object on stdout instead of a table.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub body: BodyModelArg,
}

/// Runs one bench target.
pub fn run(target: BenchTarget) -> Result<Outcome, Error> {
    match target {
        BenchTarget::Body(args) => body::run(&args),
        BenchTarget::Scene(args) => scene::run(args),
        BenchTarget::Solve(args) => solve::run(args),
        BenchTarget::Sequence(args) => sequence::run(args),
        BenchTarget::Replay(args) => replay::run(args),
        BenchTarget::Node(args) => node::run(&args),
        BenchTarget::Calibrate(args) => calibrate::run(args),
    }
}
