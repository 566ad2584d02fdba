//! The `hsfm` command line (DESIGN §3): parse, set up logging, dispatch, exit code.
//!
//! Exit codes:
//! - 0: success; for `replay`: done, the input was intact and every message used;
//! - 1: the command ran and failed (an error is printed on stderr); for `replay`: nothing was
//!   replayed (the input is unreadable, not an MCAP file, or has no camera topic; the output
//!   cannot be written);
//! - 2: usage error (clap's own code: unknown flag, a flag of another bench target, bad value,
//!   missing argument);
//! - 3: the subcommand is not offered with these settings (`hsfm node` with
//!   `solver.mode = reference`): nothing was done, and the message says what to use instead;
//! - 4: `replay` is done and its output written, but not cleanly: damage in the file (a
//!   truncated end, a corrupt chunk, bytes after the end, a summary that disagrees with the
//!   data), messages refused (wrong type, undecodable, invalid, late, duplicate, unknown
//!   camera), values repaired (NaN keypoints, bad pixels, out-of-range values), frames solved
//!   without some camera's keypoints, frames not solved (or none formed), or outputs that
//!   could not be encoded. The summary says which; one line on stderr sums it up.
//!
//! The command line is this binary's own crate (`src/bin/hsfm/`), not a module of the library:
//! its argument structs, its progress display (the only user of `indicatif`) and its printing
//! are no part of `hsfm`'s API, and the library never parses arguments, draws or prints
//! progress; it reports through [`hsfm::progress::ProgressSink`]. One module per subcommand
//! (`bench/` one per target) holds that subcommand's flags and its body; [`cli`] puts them
//! together. A subcommand that does not do what was asked returns [`Outcome::NotOffered`]
//! saying why and what to use instead, so it never pretends to have worked.

mod bench;
mod body;
mod cli;
mod demo;
mod eval;
mod feed;
mod node;
mod outcome;
mod progress;
mod replay;
mod simulate;
mod values;

use std::process::ExitCode;

use cli::Command;
use outcome::Outcome;

/// Exit code of a command that ran and failed.
const EXIT_FAILURE: u8 = 1;
/// Exit code of a subcommand that does not offer what was asked (clap uses 2 for usage errors).
const EXIT_NOT_IMPLEMENTED: u8 = 3;
/// Exit code of a command that did its job on input that was not clean (damaged, partly
/// refused or repaired); its summary says which.
const EXIT_INPUT_NOT_CLEAN: u8 = 4;

fn main() -> ExitCode {
    // Usage errors exit 2; --help and --version print and exit 0.
    let cli = cli::parse(std::env::args_os()).unwrap_or_else(|e| e.exit());
    if let Command::Feed(_) = cli.command {
        // RustDDS's and ros2-client's log output (RUST_LOG), as for the node, which sets up its
        // own from its ROS arguments (`--log-level`).
        hsfm::node::init_logging(&[]);
    }
    let outcome = match cli.command {
        Command::Demo(args) => demo::run(&args),
        Command::Simulate(args) => simulate::run(args),
        Command::Replay(args) => replay::run(&args),
        Command::Eval(args) => eval::run(&args),
        Command::Bench { target } => bench::run(target),
        Command::Node(args) => node::run(&args),
        Command::Feed(args) => feed::run(&args),
    };
    match outcome {
        Ok(Outcome::Done) => ExitCode::SUCCESS,
        Ok(Outcome::InputNotClean { command, problems }) => {
            eprintln!(
                "hsfm {command}: done, but not clean (exit code {EXIT_INPUT_NOT_CLEAN}): \
                 {problems}"
            );
            ExitCode::from(EXIT_INPUT_NOT_CLEAN)
        }
        Ok(Outcome::NotOffered { command, why }) => {
            eprintln!("hsfm {command}: {why}; nothing was done");
            ExitCode::from(EXIT_NOT_IMPLEMENTED)
        }
        Err(e) => {
            eprintln!("hsfm: error: {e}");
            ExitCode::from(EXIT_FAILURE)
        }
    }
}
