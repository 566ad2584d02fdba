//! `hsfm bench replay`: replay throughput and memory of simulated bags
//! ([`hsfm::bench::bench_replay`]).

use std::str::FromStr;

use clap::Args;

use super::Common;
use crate::outcome::{print_report, Error, Outcome};
use crate::values::{ArgValueError, SeedRange};

/// `hsfm bench replay`'s flags.
#[derive(Debug, Args)]
pub struct ReplayBenchArgs {
    /// Rig / scene preset recorded.
    #[arg(long, value_name = "NAME", default_value = "rig4")]
    preset: String,
    /// Seeds A..B: the bags are simulated from seed A.
    #[arg(long, value_name = "A..B", default_value = "0..1")]
    seeds: SeedRange,
    /// Length of the throughput bags, seconds.
    #[arg(long, value_name = "S", default_value_t = 10.0)]
    seconds: f64,
    /// Lengths of the memory-comparison bags, seconds, comma-separated; `none` skips it.
    #[arg(long, value_name = "LIST", default_value = "60,600")]
    memory_seconds: MemorySeconds,
    #[command(flatten)]
    common: Common,
}

/// `--memory-seconds`: bag lengths in seconds, or none.
#[derive(Debug, Clone, PartialEq)]
struct MemorySeconds(Vec<f64>);

impl FromStr for MemorySeconds {
    type Err = ArgValueError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "none" {
            return Ok(Self(Vec::new()));
        }
        s.split(',')
            .map(|x| {
                x.trim().parse::<f64>().map_err(|_| {
                    ArgValueError::new(format!(
                        "'{x}' is not a number (expected e.g. 60,600 or none)"
                    ))
                })
            })
            .collect::<Result<_, _>>()
            .map(Self)
    }
}

/// Runs `hsfm bench replay`.
pub fn run(args: ReplayBenchArgs) -> Result<Outcome, Error> {
    let body = args.common.body.load()?;
    let options = hsfm::bench::ReplayBenchOptions {
        preset: args.preset,
        seed: args.seeds.first(),
        seconds: args.seconds,
        memory_seconds: args.memory_seconds.0,
        ..Default::default()
    };
    let report = hsfm::bench::bench_replay(&options, &body)?;
    print_report(&report, args.common.json)?;
    Ok(Outcome::Done)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_seconds_parse() {
        assert_eq!("60,600".parse(), Ok(MemorySeconds(vec![60.0, 600.0])));
        assert_eq!(" 5 ".parse(), Ok(MemorySeconds(vec![5.0])));
        assert_eq!("none".parse(), Ok(MemorySeconds(Vec::new())));
        let err = "60,x".parse::<MemorySeconds>().expect_err("x");
        assert!(err.to_string().contains("'x' is not a number"), "{err}");
    }
}
