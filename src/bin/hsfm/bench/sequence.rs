//! `hsfm bench sequence`: one sequence solved warm against independent cold solves
//! ([`hsfm::bench::bench_sequence`]).

use clap::Args;

use super::Common;
use crate::outcome::{print_report, Error, Outcome};
use crate::progress::TerminalProgress;
use crate::values::SeedRange;

/// `hsfm bench sequence`'s flags.
#[derive(Debug, Args)]
pub struct SequenceBenchArgs {
    /// Rig / scene preset.
    #[arg(long, value_name = "NAME", default_value = "rig4")]
    preset: String,
    /// Seeds A..B: the one sequence is simulated from seed A.
    #[arg(long, value_name = "A..B", default_value = "0..1")]
    seeds: SeedRange,
    /// Timestamps of the sequence (at 10 Hz).
    #[arg(long, value_name = "N", default_value_t = 300)]
    frames: usize,
    /// Every this-many-th timestamp is also solved cold, independently.
    #[arg(long, value_name = "K", default_value_t = 10)]
    cold_every: usize,
    /// Seconds between pointmap groups (default: the preset's, 5 s on rig4).
    #[arg(long, value_name = "S")]
    pointmaps_every: Option<f64>,
    /// LM iterations of a keypoints-only timestamp (default: the solver's).
    #[arg(long, value_name = "N")]
    keypoints_iterations: Option<usize>,
    /// Every this-many-th pointmap pixel and row a warm joint solve holds its scene on
    /// (default: the solver's, 2; 1: every pixel).
    #[arg(long, value_name = "N")]
    warm_scene_stride: Option<usize>,
    /// Changes one setting of the simulated rig, PATH=VALUE with VALUE in JSON, e.g.
    /// `--sim pointmap_noise.pose_confidence_deg=5` (repeatable).
    #[arg(long = "sim", value_name = "PATH=VALUE")]
    sim: Vec<hsfm::sim::SimSetting>,
    #[command(flatten)]
    common: Common,
}

/// Runs `hsfm bench sequence`.
pub fn run(args: SequenceBenchArgs) -> Result<Outcome, Error> {
    let body = args.common.body.load()?;
    let options = hsfm::bench::SequenceBenchOptions {
        preset: args.preset,
        seed: args.seeds.first(),
        frames: args.frames,
        fps: 10.0,
        cold_every: args.cold_every,
        pointmap_every_s: args.pointmaps_every,
        keypoints_iterations: args.keypoints_iterations,
        warm_scene_stride: args.warm_scene_stride,
        sim_settings: args.sim,
    };
    let report = hsfm::bench::bench_sequence(
        &options,
        &body,
        &mut TerminalProgress::new("bench sequence", true),
    )?;
    print_report(&report, args.common.json)?;
    Ok(Outcome::Done)
}
