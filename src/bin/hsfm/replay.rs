//! `hsfm replay`: the pipeline over a recorded bag ([`hsfm::pipeline::replay`]) with a progress
//! bar, its closing summary (a table on stderr, or JSON on stdout), and exit code 4 when the
//! input was not clean.

use std::path::PathBuf;

use clap::Args;

use crate::body::BodyModelArg;
use crate::outcome::{Error, Outcome};
use crate::progress::TerminalProgress;
use crate::values::Mode;

/// `hsfm replay`'s arguments.
#[derive(Debug, Args)]
#[command(
    after_help = "Exit codes: 0 done, the input intact, every message used and every frame \
                        solved; 1 nothing replayed (unreadable, not an MCAP file, no camera \
                        topic, more cameras than --max-cameras); 2 usage error; 4 done, but not \
                        clean: damage in the file (truncated, corrupt chunk, bytes after its \
                        end, a summary that disagrees with the data; the byte offset is named), \
                        messages refused (wrong type, undecodable, invalid; topic and field \
                        named), values repaired (NaN or out-of-range values), frames solved \
                        without a camera, frames not solved (the first one's reason is named) or \
                        outputs left out. The closing summary (stderr, or stdout with --json) \
                        says which."
)]
pub struct ReplayArgs {
    /// Input bag.
    #[arg(value_name = "IN.mcap")]
    input: PathBuf,
    /// Output bag.
    #[arg(long, value_name = "OUT.mcap")]
    out: PathBuf,
    /// Solver mode.
    #[arg(long, value_enum, default_value_t = Mode::Fast)]
    mode: Mode,
    /// Replay speed relative to the recording (default: as fast as possible).
    #[arg(long, value_name = "R")]
    rate: Option<f64>,
    /// ROS 2 parameter file (YAML).
    #[arg(long, value_name = "FILE")]
    params: Option<PathBuf>,
    /// Cameras in rig order, comma-separated (default: every /<camera>/keypoints topic, sorted).
    #[arg(long, value_name = "IDS", value_delimiter = ',')]
    cameras: Vec<String>,
    /// Most cameras accepted: a bag (or a --cameras list) with more is refused.
    #[arg(long, value_name = "N", default_value_t = hsfm::pipeline::DEFAULT_MAX_CAMERAS)]
    max_cameras: usize,
    #[command(flatten)]
    body: BodyModelArg,
    /// Print the closing summary as one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

/// Runs `hsfm replay`.
pub fn run(args: &ReplayArgs) -> Result<Outcome, Error> {
    let summary = replay(args)?;
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        eprint!("{}", summary.table());
    }
    Ok(match summary.input_problems() {
        None => Outcome::Done,
        Some(problems) => Outcome::InputNotClean {
            command: "replay",
            problems,
        },
    })
}

/// The replay itself, up to its summary.
fn replay(args: &ReplayArgs) -> Result<hsfm::pipeline::replay::ReplaySummary, Error> {
    if let Some(p) = &args.params {
        return Err(format!(
            "--params {}: replay does not read ROS 2 parameter files (only `hsfm node` \
             does); give the cameras with --cameras",
            p.display()
        )
        .into());
    }
    let model = args.body.load()?;
    let mode = hsfm::solver::SolverMode::from(args.mode);
    let mut options = hsfm::pipeline::replay::ReplayOptions {
        rate: args.rate,
        cameras: args.cameras.clone(),
        max_cameras: args.max_cameras,
        ..Default::default()
    };
    options.sequence.cold.mode = mode;
    options.outputs.mode = mode.name().to_string();
    let mut progress = TerminalProgress::new("replay", true);
    Ok(hsfm::pipeline::replay::replay_with_progress(
        &args.input,
        &args.out,
        &model,
        &options,
        &mut progress,
    )?)
}
