//! `hsfm bench body`: the body model's keypoint fast path and mesh timed
//! ([`hsfm::bench::bench_body`]).

use clap::Args;

use super::Common;
use crate::outcome::{print_report, Error, Outcome};

/// `hsfm bench body`'s flags.
#[derive(Debug, Args)]
pub struct BodyBenchArgs {
    /// Time spent on each timed operation, milliseconds.
    #[arg(long, value_name = "MS", default_value_t = 1000.0)]
    budget_ms: f64,
    #[command(flatten)]
    common: Common,
}

/// Runs `hsfm bench body`.
pub fn run(args: &BodyBenchArgs) -> Result<Outcome, Error> {
    let report = hsfm::bench::bench_body(args.common.body.path(), args.budget_ms)?;
    print_report(&report, args.common.json)?;
    Ok(Outcome::Done)
}
