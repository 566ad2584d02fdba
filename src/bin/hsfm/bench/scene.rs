//! `hsfm bench scene`: the fast scene alignment against the reference
//! ([`hsfm::bench::bench_scene`]).

use clap::Args;

use super::Common;
use crate::outcome::{print_report, Error, Outcome};
use crate::values::SeedRange;

/// `hsfm bench scene`'s flags.
#[derive(Debug, Args)]
pub struct SceneBenchArgs {
    /// Rig / scene preset.
    #[arg(long, value_name = "NAME", default_value = "rig4")]
    preset: String,
    /// Seeds of the accuracy table, half-open (0..10: seeds 0 to 9).
    #[arg(long, value_name = "A..B", default_value = "0..10")]
    seeds: SeedRange,
    /// Noise scales of the accuracy table, comma-separated.
    #[arg(long, value_name = "LIST", value_delimiter = ',', default_values_t = [0.5, 1.0, 2.0, 4.0])]
    noise_levels: Vec<f64>,
    /// Iterations of the reference alignment (DUSt3R's 300).
    #[arg(long, value_name = "N", default_value_t = hsfm::scene::ReferenceOptions::default().iterations)]
    reference_iterations: usize,
    /// Also run the scaling table (2–16 cameras × three resolutions; minutes).
    #[arg(long)]
    scaling: bool,
    #[command(flatten)]
    common: Common,
}

/// Runs `hsfm bench scene`.
pub fn run(args: SceneBenchArgs) -> Result<Outcome, Error> {
    let body = args.common.body.load()?;
    let options = hsfm::bench::SceneBenchOptions {
        preset: args.preset,
        seeds: args.seeds.0,
        noise_levels: args.noise_levels,
        reference_iterations: args.reference_iterations,
        scaling: args.scaling,
    };
    let report = hsfm::bench::bench_scene(&options, &body)?;
    print_report(&report, args.common.json)?;
    Ok(Outcome::Done)
}
