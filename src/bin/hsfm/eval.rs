//! `hsfm eval`: the paper's metrics of a replayed bag against ground truth
//! ([`hsfm::eval::evaluate_bags`]), its warnings on stderr and its report on stdout.

use std::path::PathBuf;

use clap::Args;

use crate::body::BodyModelArg;
use crate::outcome::{print_report, Error, Outcome};

/// `hsfm eval`'s arguments.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Output bag of `hsfm replay`.
    #[arg(value_name = "OUT.mcap")]
    output: PathBuf,
    /// Bag holding the ground truth (default: the ground-truth topics of OUT.mcap).
    #[arg(long, value_name = "IN.mcap")]
    truth: Option<PathBuf>,
    /// Print one JSON object on stdout instead of a table.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    body: BodyModelArg,
}

/// Runs `hsfm eval`.
pub fn run(args: &EvalArgs) -> Result<Outcome, Error> {
    let body = args.body.load()?;
    let report = hsfm::eval::evaluate_bags(
        &args.output,
        args.truth.as_deref(),
        &body,
        &hsfm::metrics::MetricsConfig::default(),
    )?;
    for w in &report.warnings {
        eprintln!("hsfm eval: warning: {w}");
    }
    print_report(&report, args.json)?;
    Ok(Outcome::Done)
}
