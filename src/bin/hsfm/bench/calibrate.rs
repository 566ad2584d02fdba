//! `hsfm bench calibrate`: a calibrated preset's initialisation (M0) and people-only (M2) rows
//! beside the paper's ([`hsfm::bench::bench_calibrate`]), a line on stderr per finished seed.

use clap::{Args, ValueEnum};
use hsfm::solver::init::InitRecipe;

use super::Common;
use crate::outcome::{print_report, Error, Outcome};
use crate::progress::TerminalProgress;
use crate::values::{Mode, PixelSize, SeedRange};

/// `hsfm bench calibrate`'s flags.
#[derive(Debug, Args)]
pub struct CalibrateBenchArgs {
    /// A calibrated preset: `egohumans` or `egoexo`.
    #[arg(long, value_name = "NAME", default_value = "egohumans")]
    preset: String,
    /// Seeds, half-open: one scene (its first timestamp) each.
    #[arg(long, value_name = "A..B", default_value = "0..20")]
    seeds: SeedRange,
    /// Changes one setting of the simulated rig, PATH=VALUE with VALUE in JSON, e.g.
    /// `--sim pointmap_noise.pose_confidence_deg=5` (repeatable).
    #[arg(long = "sim", value_name = "PATH=VALUE")]
    sim: Vec<hsfm::sim::SimSetting>,
    /// Pointmap size WxH instead of the preset's (e.g. 128x72 for a quick run).
    #[arg(long, value_name = "WxH")]
    pointmap_size: Option<PixelSize>,
    /// Whose initialisation recipe both rows start from: `release` (the recipe that produced
    /// the paper's rows) or `ours`.
    #[arg(long, value_enum, value_name = "RECIPE", default_value_t = InitRecipeArg::Release)]
    init: InitRecipeArg,
    /// Which solver produces the people-only (M2) row: `fast` (ours) or `reference` (the
    /// release's Adam schedule, about 35 s per seed at 512×288).
    #[arg(long, value_enum, value_name = "MODE", default_value_t = Mode::Fast)]
    mode: Mode,
    #[command(flatten)]
    common: Common,
}

/// `--init`'s values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum InitRecipeArg {
    /// The release's `init_human_params`.
    Release,
    /// Ours (what every solve starts from).
    Ours,
}

impl From<InitRecipeArg> for InitRecipe {
    fn from(arg: InitRecipeArg) -> Self {
        match arg {
            InitRecipeArg::Release => InitRecipe::Release,
            InitRecipeArg::Ours => InitRecipe::Ours,
        }
    }
}

/// Runs `hsfm bench calibrate`.
pub fn run(args: CalibrateBenchArgs) -> Result<Outcome, Error> {
    let body = args.common.body.load()?;
    let options = hsfm::bench::CalibrateBenchOptions {
        m2_mode: args.mode.into(),
        preset: args.preset,
        seeds: args.seeds.0,
        sim_settings: args.sim,
        pointmap_size: args.pointmap_size.map(|s| (s.0, s.1)),
        init_recipe: args.init.into(),
    };
    let report = hsfm::bench::bench_calibrate(
        &options,
        &body,
        &mut TerminalProgress::new("bench calibrate", true),
    )?;
    print_report(&report, args.common.json)?;
    Ok(Outcome::Done)
}
