//! `hsfm bench node`: the live node's latency and memory ([`hsfm::bench::bench_node`]). DDS
//! must not leave the machine, so outside the private loopback-only network namespace this
//! re-runs the same command line inside one and passes its exit status on.

use std::path::PathBuf;

use clap::Args;

use super::Common;
use crate::outcome::{print_report, Error, Outcome};
use crate::progress::TerminalProgress;
use crate::values::SeedRange;

/// `hsfm bench node`'s flags.
#[derive(Debug, Args)]
pub struct NodeBenchArgs {
    /// Rig / scene preset recorded into the bag.
    #[arg(long, value_name = "NAME", default_value = "rig4")]
    preset: String,
    /// Seeds A..B: the bag is simulated from seed A.
    #[arg(long, value_name = "A..B", default_value = "0..1")]
    seeds: SeedRange,
    /// Length of the bag, seconds.
    #[arg(long, value_name = "S", default_value_t = 60.0)]
    seconds: f64,
    /// Input frame rate, Hz.
    #[arg(long, value_name = "HZ", default_value_t = 30.0)]
    rate: f64,
    #[command(flatten)]
    common: Common,
}

/// Runs `hsfm bench node`.
pub fn run(args: &NodeBenchArgs) -> Result<Outcome, Error> {
    if !hsfm::bench::node::inside_private_netns() {
        // DDS never leaves the machine (DESIGN §6): the same command again, inside a private
        // loopback-only network namespace.
        let argv: Vec<String> = std::env::args().skip(1).collect();
        let status = hsfm::bench::node::enter_private_netns(&argv)?;
        return match status.code() {
            Some(0) => Ok(Outcome::Done),
            code => Err(format!(
                "bench node inside the private network namespace exited with {}",
                code.map_or("a signal".to_string(), |c| c.to_string())
            )
            .into()),
        };
    }
    let body = args.common.body.load()?;
    let options = hsfm::bench::NodeBenchOptions {
        preset: args.preset.clone(),
        seed: args.seeds.first(),
        seconds: args.seconds,
        fps: args.rate,
        dir: PathBuf::from("target/bench_node"),
        exe: std::env::current_exe().map_err(|e| format!("finding this executable: {e}"))?,
    };
    let report = hsfm::bench::bench_node(
        &options,
        &body,
        &mut TerminalProgress::new("bench node", true),
    )?;
    print_report(&report, args.common.json)?;
    Ok(Outcome::Done)
}
