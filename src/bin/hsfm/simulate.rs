//! `hsfm simulate`: a preset's synthetic rig, changed by `--sim` and the flags, recorded with
//! its ground truth to an MCAP bag ([`hsfm::simbag::record_simulation`]), with a progress bar.

use std::path::PathBuf;

use clap::Args;
use hsfm::progress::ProgressSink;

use crate::body::BodyModelArg;
use crate::outcome::{Error, Outcome};
use crate::progress::TerminalProgress;

/// `hsfm simulate`'s flags.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Name of the rig / scene preset.
    #[arg(long, value_name = "NAME")]
    preset: String,
    /// Random seed.
    #[arg(long, value_name = "N", default_value_t = 0)]
    seed: u64,
    /// Length of the recording in seconds (default: the preset's).
    #[arg(long, value_name = "S")]
    seconds: Option<f64>,
    /// Camera frame rate in Hz (default: the preset's).
    #[arg(long, value_name = "F")]
    fps: Option<f64>,
    /// Seconds between pointmap messages (default: the preset's; 0: only at the start).
    #[arg(long, value_name = "S")]
    pointmap_every: Option<f64>,
    /// Do not record images (`/<cam>/image`).
    #[arg(long)]
    no_images: bool,
    /// Changes one setting of the preset's configuration, PATH=VALUE with VALUE in JSON, e.g.
    /// `--sim pointmap_noise.pose_confidence_deg=5` (repeatable; applied before the flags above).
    #[arg(long = "sim", value_name = "PATH=VALUE")]
    sim: Vec<hsfm::sim::SimSetting>,
    #[command(flatten)]
    body: BodyModelArg,
    /// Output bag.
    #[arg(long, value_name = "IN.mcap")]
    out: PathBuf,
}

/// Runs `hsfm simulate`.
pub fn run(args: SimulateArgs) -> Result<Outcome, Error> {
    let mut config = hsfm::sim::SimConfig::preset(&args.preset)?.with_settings(&args.sim)?;
    if let Some(s) = args.seconds {
        config.seconds = s;
    }
    if let Some(f) = args.fps {
        config.fps = f;
    }
    if let Some(p) = args.pointmap_every {
        config.pointmap_every_s = p;
    }
    if args.no_images {
        config.images = false;
    }
    let body = args.body.load()?;
    let mut progress = TerminalProgress::new("simulate", true);
    let result = hsfm::simbag::record_simulation(config, &body, args.seed, &args.out, |d, n| {
        progress.set_length(n as u64);
        progress.set_position(d as u64, d as u64);
    });
    progress.finish();
    println!("{}", result?);
    Ok(Outcome::Done)
}
