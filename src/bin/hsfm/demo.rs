//! `hsfm demo`: the zero-argument main job ([`hsfm::demo::run_demo`]) with its replay's
//! progress bar, and what it prints: the recording, the replay's summary, the metrics and
//! where its outputs went.

use std::path::PathBuf;

use clap::Args;

use crate::outcome::{Error, Outcome};
use crate::progress::TerminalProgress;

/// `hsfm demo`'s flags.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Folder for the bags, metrics and pictures.
    #[arg(long, value_name = "DIR", default_value = "out/demo")]
    out: PathBuf,
    /// Seconds of simulated recording.
    #[arg(long, value_name = "S", default_value_t = 10.0)]
    seconds: f64,
    /// Random seed of the simulated rig.
    #[arg(long, value_name = "N", default_value_t = 0)]
    seed: u64,
}

/// Runs `hsfm demo`.
pub fn run(args: &DemoArgs) -> Result<Outcome, Error> {
    let started = std::time::Instant::now();
    let model = hsfm::body::BodyModel::open_body()?;
    eprintln!(
        "hsfm demo: simulating {:.0} s of the rig4 preset (4 cameras, 4 people), replaying it, evaluating, drawing",
        args.seconds
    );
    let report = hsfm::demo::run_demo(
        &hsfm::demo::DemoOptions {
            out_dir: args.out.clone(),
            seconds: args.seconds,
            seed: args.seed,
            ..Default::default()
        },
        &model,
        &mut TerminalProgress::new("replay", true),
    )?;
    eprintln!("{}", report.record);
    eprint!("{}", report.replay.table());
    println!("{}", report.eval);
    let w = |x: Option<f64>| x.map_or("n/a".to_string(), |v| format!("{v:.3} m"));
    println!(
        "pictured timestamp: W-MPJPE {} at the world initialisation -> {} after optimisation",
        w(report.pictured_w_mpjpe_before_m),
        w(report.pictured_w_mpjpe_after_m)
    );
    println!("outputs ({:.0} s):", started.elapsed().as_secs_f64());
    println!("  input bag    {}", report.input_bag.display());
    println!("  output bag   {}", report.output_bag.display());
    println!("  metrics      {}", report.metrics_json.display());
    println!("  picture      {}", report.picture.display());
    println!(
        "Open the output bag in Foxglove (https://app.foxglove.dev, \"Open local file\", or the desktop \
         app): a 3D panel with fixed frame hsfm_world shows /hsfm/points, /hsfm/body_meshes, /hsfm/cameras and /tf."
    );
    Ok(Outcome::Done)
}
