//! `hsfm bench solve`: the paper's metrics table of cold solves and the warm timings
//! ([`hsfm::bench::bench_solve`]), a line on stderr per finished seed.

use clap::Args;

use super::Common;
use crate::outcome::{print_report, Error, Outcome};
use crate::progress::TerminalProgress;
use crate::values::SeedRange;

/// `hsfm bench solve`'s flags.
#[derive(Debug, Args)]
pub struct SolveBenchArgs {
    /// Rig / scene preset.
    #[arg(long, value_name = "NAME", default_value = "rig4")]
    preset: String,
    /// Seeds, half-open: each a cold-solved timestamp, then its warm timestamps.
    #[arg(long, value_name = "A..B", default_value = "0..20")]
    seeds: SeedRange,
    /// Noise scale of the simulated inputs (0: exact observations).
    #[arg(long, value_name = "N", default_value_t = 1.0)]
    noise: f64,
    /// Run the reference cold solve for this many Adam iterations instead of the release's
    /// schedule (fewer: quick runs; more: where Adam converges; default: the schedule).
    #[arg(long, value_name = "N")]
    reference_iterations: Option<usize>,
    /// Changes one setting of the simulated rig, PATH=VALUE with VALUE in JSON, e.g.
    /// `--sim pointmap_noise.pose_confidence_deg=5` (repeatable).
    #[arg(long = "sim", value_name = "PATH=VALUE")]
    sim: Vec<hsfm::sim::SimSetting>,
    /// The kernel on L_Humans' keypoint terms in every solve: `squared` (the release's),
    /// `geman-mcclure:SCALE` or `huber:SCALE`, SCALE a fraction of the person's box height
    /// (e.g. `geman-mcclure:0.1`).
    #[arg(long, value_name = "KERNEL", default_value = "squared")]
    human_kernel: hsfm::solver::humans::HumanKernel,
    #[command(flatten)]
    common: Common,
}

/// Runs `hsfm bench solve`.
pub fn run(args: SolveBenchArgs) -> Result<Outcome, Error> {
    let body = args.common.body.load()?;
    let options = hsfm::bench::SolveBenchOptions {
        human_kernel: args.human_kernel,
        preset: args.preset,
        seeds: args.seeds.0,
        noise: args.noise,
        reference_iterations: args.reference_iterations,
        sim_settings: args.sim,
    };
    let report = hsfm::bench::bench_solve(
        &options,
        &body,
        &mut TerminalProgress::new("bench solve", true),
    )?;
    print_report(&report, args.common.json)?;
    Ok(Outcome::Done)
}
