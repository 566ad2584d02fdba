//! The grammar of the `hsfm` command line: [`Cli`] and its [`Command`]s (each subcommand's
//! flags live in that subcommand's module, `hsfm bench`'s targets in `bench/`), and [`parse`],
//! which is clap's parser plus one hint: a flag refused on one bench target is named with the
//! targets that do take it.

use std::ffi::OsString;

use clap::builder::StyledStr;
use clap::error::{ContextKind, ContextValue, ErrorKind};
use clap::{CommandFactory, Parser, Subcommand};

use crate::bench::BenchTarget;
use crate::demo::DemoArgs;
use crate::eval::EvalArgs;
use crate::feed::FeedArgs;
use crate::node::NodeArgs;
use crate::replay::ReplayArgs;
use crate::simulate::SimulateArgs;

/// `hsfm`'s command line.
#[derive(Debug, Parser)]
#[command(
    name = "hsfm",
    version,
    about = "Humans and Structure from Motion: people, places and cameras in one metric world frame",
    after_help = "Exit codes: 0 ok, 1 failure (for replay: nothing replayed), 2 usage error, \
                  3 not offered with these settings (node: solver.mode = reference), 4 replay \
                  done but not clean (damaged file, messages refused, values repaired, a \
                  camera missing or frames not solved; the summary says which)."
)]
pub struct Cli {
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Zero-argument main job: simulate a rig, replay it, evaluate, draw pictures.
    Demo(DemoArgs),
    /// Write a synthetic rig with ground truth to an MCAP bag.
    Simulate(SimulateArgs),
    /// Run the pipeline over a recorded bag and record its outputs.
    Replay(ReplayArgs),
    /// Compute the paper's metrics of a replayed bag against ground truth.
    Eval(EvalArgs),
    /// Benchmarks, one subcommand per target, each with its own flags
    /// (`hsfm bench TARGET --help`).
    #[command(subcommand_value_name = "TARGET", subcommand_help_heading = "Targets")]
    Bench {
        /// What to measure.
        #[command(subcommand)]
        target: BenchTarget,
    },
    /// The ROS 2 node (`--ros-args --params-file FILE -p name:=value ...`).
    Node(NodeArgs),
    /// Play a bag's inputs live: over DDS, or pointmaps (and images) over iceoryx2 with
    /// keypoints over DDS (`--transport iceoryx2`, same host as the node).
    Feed(FeedArgs),
}

/// Parses a command line (`args[0]` is the program); clap's error (usage, or `--help` and
/// `--version`, which clap also reports as errors) otherwise.
pub fn parse<I, T>(args: I) -> Result<Cli, clap::Error>
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let args: Vec<OsString> = args.into_iter().map(Into::into).collect();
    Cli::try_parse_from(&args).map_err(|err| with_bench_tip(err, &args))
}

/// When `err` refuses a flag that some other bench target takes, the error with a tip that
/// names those targets.
fn with_bench_tip(mut err: clap::Error, args: &[OsString]) -> clap::Error {
    if err.kind() != ErrorKind::UnknownArgument {
        return err;
    }
    let (Some(bench), Some(target)) = (args.get(1), args.get(2)) else {
        return err;
    };
    let Some(ContextValue::String(arg)) = err.get(ContextKind::InvalidArg) else {
        return err;
    };
    let flag = arg.split_once('=').map_or(arg.as_str(), |(flag, _)| flag);
    let Some(long) = flag.strip_prefix("--") else {
        return err;
    };
    let cli = Cli::command();
    let Some(targets) = cli.find_subcommand("bench").filter(|_| bench == "bench") else {
        return err;
    };
    let target = target.to_string_lossy();
    if targets.find_subcommand(target.as_ref()).is_none() {
        return err;
    }
    let takers: Vec<String> = targets
        .get_subcommands()
        .filter(|t| t.get_arguments().any(|a| a.get_long() == Some(long)))
        .map(|t| format!("`bench {}`", t.get_name()))
        .collect();
    let takers = match takers.as_slice() {
        [] => return err,
        [one] => one.clone(),
        [init @ .., last] => format!("{} and {last}", init.join(", ")),
    };
    let tip = StyledStr::from(format!(
        "{flag} applies to {takers}, not to `bench {target}`"
    ));
    let mut tips = match err.get(ContextKind::Suggested) {
        Some(ContextValue::StyledStrs(tips)) => tips.clone(),
        _ => Vec::new(),
    };
    tips.push(tip);
    err.insert(ContextKind::Suggested, ContextValue::StyledStrs(tips));
    err
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Parses `line` (without the program name).
    fn parse_line(line: &str) -> Result<Cli, clap::Error> {
        parse(std::iter::once("hsfm").chain(line.split_whitespace()))
    }

    #[test]
    fn cli_definition_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn bench_targets_are_nested_subcommands() {
        let bench = Cli::command();
        let bench = bench.find_subcommand("bench").expect("bench");
        let names: Vec<&str> = bench.get_subcommands().map(|t| t.get_name()).collect();
        assert_eq!(
            names,
            [
                "body",
                "scene",
                "solve",
                "sequence",
                "replay",
                "node",
                "calibrate"
            ]
        );
        // Every flag of every target says what it does.
        for target in bench.get_subcommands() {
            for arg in target.get_arguments() {
                assert!(
                    arg.get_help().is_some(),
                    "bench {} --{:?} has no help",
                    target.get_name(),
                    arg.get_long()
                );
            }
        }
    }

    #[test]
    fn flags_parse() {
        let cli = parse_line("bench solve --preset lab4 --seeds 0..8 --json").unwrap();
        let Command::Bench {
            target: BenchTarget::Solve(args),
        } = cli.command
        else {
            panic!("parsed as {:?}", cli.command);
        };
        let debug = format!("{args:?}");
        assert!(
            debug.contains("\"lab4\"") && debug.contains("0..8"),
            "{debug}"
        );
        let cli = parse_line("node --ros-args --params-file p.yaml -p world_frame:=w").unwrap();
        match cli.command {
            Command::Node(NodeArgs { ros_args, .. }) => assert_eq!(
                ros_args,
                [
                    "--ros-args",
                    "--params-file",
                    "p.yaml",
                    "-p",
                    "world_frame:=w"
                ]
            ),
            other => panic!("parsed as {other:?}"),
        }
        assert!(parse_line("replay in.mcap").is_err()); // --out required
        assert!(parse_line("bench solve --seeds 9..1").is_err());
        assert!(parse_line("feed in.mcap --transport zenoh").is_err());
    }

    /// Each target takes its own flags and refuses the others', naming who takes them.
    #[test]
    fn bench_targets_refuse_each_others_flags() {
        for ok in [
            "bench body --budget-ms 5 --json --body-model m.npz",
            "bench scene --preset rig2 --seeds 0..2 --noise-levels 1,2 --reference-iterations 3 --scaling",
            "bench solve --noise 0.5 --reference-iterations 1 --sim people.count=[2,2] --human-kernel huber:0.1",
            "bench sequence --frames 6 --cold-every 3 --pointmaps-every 0.3 --keypoints-iterations 1 --warm-scene-stride 1 --sim people.count=[2,2]",
            "bench replay --seconds 2 --memory-seconds none --seeds 3..4",
            "bench node --seconds 30 --rate 10 --preset rig2",
            "bench calibrate --preset egoexo --seeds 0..2 --pointmap-size 128x72 --init ours --mode reference --sim x=1",
        ] {
            if let Err(e) = parse_line(ok) {
                panic!("{ok}: {e}");
            }
        }
        for (bad, tip) in [
            ("bench body --preset rig4", "--preset applies to `bench scene`, `bench solve`, `bench sequence`, `bench replay`, `bench node` and `bench calibrate`, not to `bench body`"),
            ("bench body --seeds 0..2", "--seeds applies to"),
            ("bench scene --human-kernel huber:0.1", "--human-kernel applies to `bench solve`, not to `bench scene`"),
            ("bench solve --init ours", "--init applies to `bench calibrate`, not to `bench solve`"),
            ("bench solve --mode reference", "--mode applies to `bench calibrate`, not to `bench solve`"),
            ("bench solve --budget-ms 5", "--budget-ms applies to `bench body`, not to `bench solve`"),
            ("bench replay --sim x=1", "--sim applies to `bench solve`, `bench sequence` and `bench calibrate`, not to `bench replay`"),
            ("bench node --sim=x=1", "--sim applies to"),
            ("bench sequence --seconds 3", "--seconds applies to `bench replay` and `bench node`, not to `bench sequence`"),
            ("bench calibrate --noise 2", "--noise applies to `bench solve`, not to `bench calibrate`"),
            ("bench node --frames 3", "--frames applies to `bench sequence`, not to `bench node`"),
            ("bench scene --pointmap-size 64x36", "--pointmap-size applies to `bench calibrate`, not to `bench scene`"),
        ] {
            let err = parse_line(bad).expect_err(bad);
            assert_eq!(err.kind(), ErrorKind::UnknownArgument, "{bad}: {err}");
            assert_eq!(err.exit_code(), 2, "{bad}");
            let text = err.render().to_string();
            assert!(text.contains(tip), "{bad}: {text}");
        }
        // A flag no target takes gets clap's own message only.
        let err = parse_line("bench solve --frobnicate").expect_err("frobnicate");
        assert!(!err.render().to_string().contains("applies to"), "{err}");
    }
}
