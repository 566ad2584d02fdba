//! The `hsfm` command line (DESIGN §3): argument parsing and dispatch only.
//!
//! Exit codes:
//! - 0: success; for `replay`: done, the input was intact and every message used;
//! - 1: the command ran and failed (an error is printed on stderr); for `replay`: nothing was
//!   replayed (the input is unreadable, not an MCAP file, or has no camera topic; the output
//!   cannot be written);
//! - 2: usage error (clap's own code: unknown flag, bad value, missing argument);
//! - 3: the subcommand is not offered with these settings (`hsfm node` with
//!   `solver.mode = reference`): nothing was done, and the message says what to use instead;
//! - 4: `replay` is done and its output written, but not cleanly: damage in the file (a
//!   truncated end, a corrupt chunk, bytes after the end, a summary that disagrees with the
//!   data), messages refused (wrong type, undecodable, invalid, late, duplicate, unknown
//!   camera), values repaired (NaN keypoints, bad pixels, out-of-range values), frames solved
//!   without some camera's keypoints, frames not solved (or none formed), or outputs that
//!   could not be encoded. The summary says which; one line on stderr sums it up.
//!
//! Every subcommand is a variant of [`Command`]; [`run`] dispatches it. A subcommand that does
//! not do what was asked returns [`Outcome::NotOffered`] saying why and what to use instead, so
//! it never pretends to have worked.

use std::fmt;
use std::ops::Range;
use std::path::PathBuf;
use std::process::ExitCode;
use std::str::FromStr;

use clap::{Args, Parser, Subcommand, ValueEnum};
use hsfm::progress::{ProgressSink, TerminalProgress};

/// Exit code of a subcommand that does not offer what was asked (clap uses 2 for usage errors).
const EXIT_NOT_IMPLEMENTED: u8 = 3;
/// Exit code of a command that ran and failed.
const EXIT_FAILURE: u8 = 1;
/// Exit code of a command that did its job on input that was not clean (damaged, partly
/// refused or repaired); its summary says which.
const EXIT_INPUT_NOT_CLEAN: u8 = 4;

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
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Zero-argument main job: simulate a rig, replay it, evaluate, draw pictures.
    Demo(DemoArgs),
    /// Write a synthetic rig with ground truth to an MCAP bag.
    Simulate(SimulateArgs),
    /// Run the pipeline over a recorded bag and record its outputs.
    Replay(ReplayArgs),
    /// Compute the paper's metrics of a replayed bag against ground truth.
    Eval(EvalArgs),
    /// Benchmarks.
    Bench(BenchArgs),
    /// The ROS 2 node (`--ros-args --params-file FILE -p name:=value ...`).
    Node(NodeArgs),
    /// Play a bag's inputs live: over DDS, or pointmaps (and images) over iceoryx2 with
    /// keypoints over DDS (`--transport iceoryx2`, same host as the node).
    Feed(FeedArgs),
}

// The argument structs below are read by the subcommands once they land; until then most
// fields are only parsed.

#[derive(Debug, Args)]
struct DemoArgs {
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

#[derive(Debug, Args)]
struct SimulateArgs {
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
    /// Body model in the SMPL-X .npz layout (default: the built-in open body).
    #[arg(long, value_name = "PATH")]
    body_model: Option<PathBuf>,
    /// Output bag.
    #[arg(long, value_name = "IN.mcap")]
    out: PathBuf,
}

#[derive(Debug, Args)]
#[allow(dead_code, reason = "read by the subcommand once it lands")]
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
struct ReplayArgs {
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
    /// Body model in the SMPL-X .npz layout (default: the built-in open body).
    #[arg(long, value_name = "PATH")]
    body_model: Option<PathBuf>,
    /// Print the closing summary as one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Args)]
struct EvalArgs {
    /// Output bag of `hsfm replay`.
    #[arg(value_name = "OUT.mcap")]
    output: PathBuf,
    /// Bag holding the ground truth (default: the ground-truth topics of OUT.mcap).
    #[arg(long, value_name = "IN.mcap")]
    truth: Option<PathBuf>,
    /// Print one JSON object on stdout instead of a table.
    #[arg(long)]
    json: bool,
    /// Body model in the SMPL-X .npz layout (default: the built-in open body).
    #[arg(long, value_name = "PATH")]
    body_model: Option<PathBuf>,
}

#[derive(Debug, Args)]
#[allow(dead_code, reason = "read by the subcommand once it lands")]
struct BenchArgs {
    /// What to measure.
    #[arg(value_enum)]
    target: BenchTarget,
    /// Rig / scene preset.
    #[arg(long, value_name = "NAME")]
    preset: Option<String>,
    /// Half-open range of seeds, e.g. 0..10.
    #[arg(long, value_name = "A..B")]
    seeds: Option<SeedRange>,
    /// Print one JSON object on stdout instead of a table.
    #[arg(long)]
    json: bool,
    /// Body model in the SMPL-X .npz layout (default: the built-in open body).
    #[arg(long, value_name = "PATH")]
    body_model: Option<PathBuf>,
    /// Changes one setting of the simulated rig (bench solve, sequence, calibrate), PATH=VALUE with
    /// VALUE in JSON, e.g. `--sim pointmap_noise.pose_confidence_deg=5` (repeatable).
    #[arg(long = "sim", value_name = "PATH=VALUE")]
    sim: Vec<hsfm::sim::SimSetting>,
    /// Pointmap size WxH instead of the preset's (bench calibrate; e.g. 128x72 for a quick
    /// run).
    #[arg(long, value_name = "WxH")]
    pointmap_size: Option<PixelSize>,
    /// The kernel on L_Humans' keypoint terms in every solve (bench solve): `squared` (the
    /// release's, the default), `geman-mcclure:SCALE` or `huber:SCALE`, SCALE a fraction of the
    /// person's box height (e.g. `geman-mcclure:0.1`).
    #[arg(long, value_name = "KERNEL")]
    human_kernel: Option<hsfm::solver::humans::HumanKernel>,
    /// Whose initialisation recipe the calibration rows start from (bench calibrate): `release`
    /// (the default there: the recipe that produced the paper's rows) or `ours`.
    #[arg(long, value_name = "RECIPE")]
    init: Option<InitRecipeArg>,
    /// Which solver produces the people-only (M2) row (bench calibrate): `fast` (ours, the
    /// default) or `reference` (the release's Adam schedule, about 35 s per seed at 512×288).
    #[arg(long, value_enum, value_name = "MODE")]
    mode: Option<Mode>,
    /// Time spent on each timed operation, milliseconds.
    #[arg(long, value_name = "MS", default_value_t = 1000.0)]
    budget_ms: f64,
    /// Noise scales of the accuracy table (bench scene), comma-separated.
    #[arg(long, value_name = "LIST", value_delimiter = ',', default_values_t = [0.5, 1.0, 2.0, 4.0])]
    noise_levels: Vec<f64>,
    /// Iterations of the reference solver: bench scene runs this many (default 300, DUSt3R's);
    /// bench solve runs the reference cold solve for this many instead of the release's
    /// schedule (fewer: quick runs; more: where Adam converges; default: the schedule).
    #[arg(long, value_name = "N")]
    reference_iterations: Option<usize>,
    /// Also run the scaling table (bench scene: 2–16 cameras × three resolutions; minutes).
    #[arg(long)]
    scaling: bool,
    /// Noise scale of the simulated inputs (bench solve).
    #[arg(long, value_name = "N", default_value_t = 1.0)]
    noise: f64,
    /// Length of the bags, seconds (bench replay: the throughput bags, default 10; bench node:
    /// default 60).
    #[arg(long, value_name = "S")]
    seconds: Option<f64>,
    /// Lengths of the memory-comparison bags, seconds, comma-separated; `none` skips it
    /// (bench replay).
    #[arg(long, value_name = "LIST", default_value = "60,600")]
    memory_seconds: String,
    /// Input frame rate, Hz (bench node).
    #[arg(long, value_name = "HZ", default_value_t = 30.0)]
    rate: f64,
    /// Timestamps of the sequence (bench sequence).
    #[arg(long, value_name = "N", default_value_t = 300)]
    frames: usize,
    /// Every this-many-th timestamp is also solved cold (bench sequence).
    #[arg(long, value_name = "K", default_value_t = 10)]
    cold_every: usize,
    /// Seconds between pointmap groups (bench sequence; default: the preset's, 5 s on rig4).
    #[arg(long, value_name = "S")]
    pointmaps_every: Option<f64>,
    /// LM iterations of a keypoints-only timestamp (bench sequence; default: the solver's).
    #[arg(long, value_name = "N")]
    keypoints_iterations: Option<usize>,
    /// Every this-many-th pointmap pixel and row a warm joint solve holds its scene on (bench
    /// sequence; default: the solver's, 2; 1: every pixel).
    #[arg(long, value_name = "N")]
    warm_scene_stride: Option<usize>,
}

#[derive(Debug, Args)]
struct NodeArgs {
    /// Also write the closing summary (counters, latency percentiles per solve kind, peak
    /// memory) as one JSON object to this file (`hsfm bench node` reads it).
    #[arg(long, value_name = "FILE")]
    summary_json: Option<PathBuf>,
    /// ROS arguments: `--ros-args --params-file FILE -p NAME:=VALUE -r __ns:=/NS
    /// -r __node:=NAME -r FROM:=TO` (parameters: launch_configs/README.md).
    #[arg(
        value_name = "ROS_ARGS",
        trailing_var_arg = true,
        allow_hyphen_values = true,
        num_args = 0..
    )]
    ros_args: Vec<String>,
}

#[derive(Debug, Args)]
struct FeedArgs {
    /// Input bag.
    #[arg(value_name = "IN.mcap")]
    input: PathBuf,
    /// Transport of pointmaps and images: dds, or iceoryx2 (shared memory; keypoints stay on
    /// DDS; run the node with -p pointmaps.transport:=iceoryx2).
    #[arg(long, value_enum, default_value_t = Transport::Dds)]
    transport: Transport,
    /// Playback speed relative to the recording.
    #[arg(long, value_name = "R", default_value_t = 1.0)]
    rate: f64,
    /// Wait up to this long for a subscriber on every input topic before playing, seconds.
    #[arg(long, value_name = "S", default_value_t = 5.0)]
    wait: f64,
    /// QoS of keypoints and images (the node's qos.inputs).
    #[arg(long, value_name = "QOS", default_value = "sensor_data", value_parser = ["sensor_data", "reliable"])]
    qos_inputs: String,
    /// QoS of pointmaps (the node's qos.pointmaps).
    #[arg(long, value_name = "QOS", default_value = "reliable", value_parser = ["sensor_data", "reliable"])]
    qos_pointmaps: String,
    /// With --transport iceoryx2: the pointmaps service per camera, {camera} = the id (the
    /// node's iceoryx2.pointmaps_service).
    #[arg(
        long,
        value_name = "SERVICE",
        default_value = "hsfm/{camera}/pointmaps"
    )]
    pointmaps_service: String,
    /// With --transport iceoryx2: the images service per camera (the node's
    /// iceoryx2.images_service).
    #[arg(long, value_name = "SERVICE", default_value = "hsfm/{camera}/image")]
    images_service: String,
    /// With --transport iceoryx2: images over iceoryx2 too, else over DDS (the node's
    /// iceoryx2.images).
    #[arg(long, value_name = "BOOL", default_value_t = true, action = clap::ArgAction::Set)]
    iceoryx2_images: bool,
    /// DDS pacing, MB/s: after a message of n MB the next waits n / this many seconds (0:
    /// unpaced); a frame's 4.7 MB pointmap pairs sent back to back overflow a loopback
    /// receiver's socket buffer and are lost to repairs.
    #[arg(long, value_name = "MB_PER_S", default_value_t = 400.0)]
    dds_mb_per_s: f64,
}

/// Solver mode of `hsfm replay` and of `hsfm bench calibrate`'s M2 row (DESIGN §5.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Mode {
    /// Structured Gauss–Newton / LM solver.
    Fast,
    /// The release's Adam schedule, the baseline.
    Reference,
}

/// What `hsfm bench` measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum BenchTarget {
    Body,
    Scene,
    Solve,
    Sequence,
    Replay,
    Node,
    /// A calibrated preset's initialisation and people-only rows against the paper's.
    Calibrate,
}

/// Transport of `hsfm feed`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Transport {
    Dds,
    Iceoryx2,
}

/// An image size `WxH` in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct PixelSize(u32, u32);

impl FromStr for PixelSize {
    type Err = ArgValueError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let err = || {
            ArgValueError(format!(
                "'{s}': expected WxH with positive integers, e.g. 128x72"
            ))
        };
        let (w, h) = s.split_once('x').ok_or_else(err)?;
        let w: u32 = w.trim().parse().map_err(|_| err())?;
        let h: u32 = h.trim().parse().map_err(|_| err())?;
        if w == 0 || h == 0 {
            return Err(err());
        }
        Ok(PixelSize(w, h))
    }
}

/// A half-open range of seeds `A..B` with A < B.
#[derive(Debug, Clone, PartialEq, Eq)]
struct SeedRange(Range<u64>);

/// Why a flag's value (`--seeds`, `--pointmap-size`) did not parse.
#[derive(Debug, Clone, PartialEq, Eq)]
struct ArgValueError(String);

impl fmt::Display for ArgValueError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ArgValueError {}

impl FromStr for SeedRange {
    type Err = ArgValueError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let err = |why: &str| {
            ArgValueError(format!(
                "{why}: expected A..B with integers 0 <= A < B (half-open, e.g. 0..10)"
            ))
        };
        let (a, b) = s
            .split_once("..")
            .ok_or_else(|| err(&format!("'{s}' has no '..'")))?;
        if b.starts_with('=') {
            return Err(err("inclusive ranges (A..=B) are not accepted"));
        }
        let parse = |part: &str, which: &str| {
            part.trim().parse::<u64>().map_err(|_| {
                err(&format!(
                    "{which} bound '{part}' is not a non-negative integer"
                ))
            })
        };
        let (a, b) = (parse(a, "lower")?, parse(b, "upper")?);
        if a >= b {
            return Err(err(&format!("'{s}' is empty")));
        }
        Ok(SeedRange(a..b))
    }
}

/// How a subcommand ended, short of an error.
#[derive(Debug)]
enum Outcome {
    /// It did its job.
    Done,
    /// It did its job, but its input was not clean (exit code 4).
    InputNotClean {
        /// The subcommand, e.g. `replay`.
        command: &'static str,
        /// What was wrong with the input, in one line.
        problems: String,
    },
    /// It does not offer what was asked: nothing was done.
    NotOffered {
        /// The subcommand as typed, e.g. `node`.
        command: String,
        /// Why, and what to use instead.
        why: String,
    },
}

/// The error type of [`run`]; becomes exit code 1.
type Error = Box<dyn std::error::Error + Send + Sync>;

/// Prints a report as one JSON object, or as its aligned table.
fn print_report<R: serde::Serialize + fmt::Display>(report: &R, json: bool) -> Result<(), Error> {
    if json {
        println!("{}", serde_json::to_string(report)?);
    } else {
        print!("{report}");
    }
    Ok(())
}

/// The open body, or the model at `path`.
fn load_body(path: Option<&std::path::Path>) -> Result<hsfm::body::BodyModel, Error> {
    Ok(match path {
        Some(path) => hsfm::body::BodyModel::load(path)?,
        None => hsfm::body::BodyModel::open_body()?,
    })
}

/// `hsfm simulate`.
fn simulate(args: SimulateArgs) -> Result<Outcome, Error> {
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
    let body = load_body(args.body_model.as_deref())?;
    let mut progress = TerminalProgress::new("simulate", true);
    let result = hsfm::simbag::record_simulation(config, &body, args.seed, &args.out, |d, n| {
        progress.set_length(n as u64);
        progress.set_position(d as u64, d as u64);
    });
    progress.finish();
    println!("{}", result?);
    Ok(Outcome::Done)
}

/// `hsfm eval`.
fn eval(args: EvalArgs) -> Result<Outcome, Error> {
    let body = load_body(args.body_model.as_deref())?;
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

/// `--init`'s values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum InitRecipeArg {
    /// The release's `init_human_params`.
    Release,
    /// Ours (what every solve starts from).
    Ours,
}

impl From<InitRecipeArg> for hsfm::solver::init::InitRecipe {
    fn from(arg: InitRecipeArg) -> Self {
        match arg {
            InitRecipeArg::Release => hsfm::solver::init::InitRecipe::Release,
            InitRecipeArg::Ours => hsfm::solver::init::InitRecipe::Ours,
        }
    }
}

/// Dispatches one parsed command line.
fn run(cli: Cli) -> Result<Outcome, Error> {
    if let Command::Bench(BenchArgs {
        target,
        sim,
        human_kernel,
        init,
        mode,
        ..
    }) = &cli.command
    {
        let simulated = matches!(
            target,
            BenchTarget::Solve | BenchTarget::Sequence | BenchTarget::Calibrate
        );
        let name = || {
            target
                .to_possible_value()
                .map_or("?".into(), |v| v.get_name().to_string())
        };
        if !sim.is_empty() && !simulated {
            return Err(format!(
                "bench: --sim applies to `bench solve`, `bench sequence` and `bench calibrate`, \
                 not to `bench {}`",
                name()
            )
            .into());
        }
        if init.is_some() && !matches!(target, BenchTarget::Calibrate) {
            return Err(format!(
                "bench: --init applies to `bench calibrate`, not to `bench {}`",
                name()
            )
            .into());
        }
        if mode.is_some() && !matches!(target, BenchTarget::Calibrate) {
            return Err(format!(
                "bench: --mode applies to `bench calibrate`, not to `bench {}`",
                name()
            )
            .into());
        }
        if human_kernel.is_some() && !matches!(target, BenchTarget::Solve) {
            return Err(format!(
                "bench: --human-kernel applies to `bench solve`, not to `bench {}`",
                name()
            )
            .into());
        }
    }
    match cli.command {
        Command::Demo(args) => demo(&args),
        Command::Simulate(args) => simulate(args),
        Command::Replay(args) => {
            let summary = replay(&args)?;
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
        Command::Eval(args) => eval(args),
        Command::Bench(BenchArgs {
            target: BenchTarget::Body,
            json,
            body_model,
            budget_ms,
            ..
        }) => {
            let report = hsfm::bench::bench_body(body_model.as_deref(), budget_ms)?;
            print_report(&report, json)?;
            Ok(Outcome::Done)
        }
        Command::Bench(BenchArgs {
            target: BenchTarget::Scene,
            preset,
            seeds,
            json,
            body_model,
            noise_levels,
            reference_iterations,
            scaling,
            ..
        }) => {
            let body = match body_model {
                Some(path) => hsfm::body::BodyModel::load(&path)?,
                None => hsfm::body::BodyModel::open_body()?,
            };
            let options = hsfm::bench::SceneBenchOptions {
                preset: preset.unwrap_or_else(|| "rig4".into()),
                seeds: seeds.map_or(0..10, |s| s.0),
                noise_levels,
                reference_iterations: reference_iterations
                    .unwrap_or(hsfm::scene::ReferenceOptions::default().iterations),
                scaling,
            };
            let report = hsfm::bench::bench_scene(&options, &body)?;
            print_report(&report, json)?;
            Ok(Outcome::Done)
        }
        Command::Bench(BenchArgs {
            target: BenchTarget::Solve,
            preset,
            seeds,
            json,
            body_model,
            noise,
            reference_iterations,
            sim,
            human_kernel,
            ..
        }) => {
            let body = match body_model {
                Some(path) => hsfm::body::BodyModel::load(&path)?,
                None => hsfm::body::BodyModel::open_body()?,
            };
            let options = hsfm::bench::SolveBenchOptions {
                human_kernel: human_kernel.unwrap_or_default(),
                preset: preset.unwrap_or_else(|| "rig4".into()),
                seeds: seeds.map_or(0..20, |s| s.0),
                noise,
                reference_iterations,
                progress: true,
                sim_settings: sim,
            };
            let report = hsfm::bench::bench_solve(&options, &body)?;
            print_report(&report, json)?;
            Ok(Outcome::Done)
        }
        Command::Bench(BenchArgs {
            target: BenchTarget::Calibrate,
            preset,
            seeds,
            json,
            body_model,
            sim,
            pointmap_size,
            init,
            mode,
            ..
        }) => {
            let body = load_body(body_model.as_deref())?;
            let options = hsfm::bench::CalibrateBenchOptions {
                m2_mode: match mode {
                    Some(Mode::Reference) => hsfm::solver::SolverMode::Reference,
                    Some(Mode::Fast) | None => hsfm::solver::SolverMode::Fast,
                },
                preset: preset.unwrap_or_else(|| "egohumans".into()),
                seeds: seeds.map_or(0..20, |s| s.0),
                sim_settings: sim,
                pointmap_size: pointmap_size.map(|s| (s.0, s.1)),
                init_recipe: init.map_or(hsfm::solver::init::InitRecipe::Release, Into::into),
                progress: true,
            };
            let report = hsfm::bench::bench_calibrate(&options, &body)?;
            print_report(&report, json)?;
            Ok(Outcome::Done)
        }
        Command::Bench(BenchArgs {
            target: BenchTarget::Sequence,
            preset,
            seeds,
            json,
            body_model,
            frames,
            cold_every,
            pointmaps_every,
            keypoints_iterations,
            warm_scene_stride,
            sim,
            ..
        }) => {
            let body = load_body(body_model.as_deref())?;
            let options = hsfm::bench::SequenceBenchOptions {
                preset: preset.unwrap_or_else(|| "rig4".into()),
                seed: seeds.map_or(0, |s| s.0.start),
                frames,
                fps: 10.0,
                cold_every,
                pointmap_every_s: pointmaps_every,
                keypoints_iterations,
                warm_scene_stride,
                sim_settings: sim,
            };
            let report = hsfm::bench::bench_sequence(&options, &body)?;
            print_report(&report, json)?;
            Ok(Outcome::Done)
        }
        Command::Bench(BenchArgs {
            target: BenchTarget::Replay,
            preset,
            seeds,
            json,
            body_model,
            seconds,
            memory_seconds,
            ..
        }) => {
            let body = load_body(body_model.as_deref())?;
            let memory_seconds = if memory_seconds == "none" {
                Vec::new()
            } else {
                memory_seconds
                    .split(',')
                    .map(|x| {
                        x.trim().parse::<f64>().map_err(|_| {
                            format!("--memory-seconds: '{x}' is not a number (expected e.g. 60,600 or none)")
                        })
                    })
                    .collect::<Result<Vec<f64>, String>>()?
            };
            let options = hsfm::bench::ReplayBenchOptions {
                preset: preset.unwrap_or_else(|| "rig4".into()),
                seed: seeds.map_or(0, |s| s.0.start),
                seconds: seconds.unwrap_or(10.0),
                memory_seconds,
                ..Default::default()
            };
            let report = hsfm::bench::bench_replay(&options, &body)?;
            print_report(&report, json)?;
            Ok(Outcome::Done)
        }
        Command::Bench(BenchArgs {
            target: BenchTarget::Node,
            preset,
            seeds,
            json,
            body_model,
            seconds,
            rate,
            ..
        }) => {
            if !hsfm::bench::node::inside_private_netns() {
                // DDS never leaves the machine (DESIGN §6): the same command again, inside a
                // private loopback-only network namespace.
                let args: Vec<String> = std::env::args().skip(1).collect();
                let status = hsfm::bench::node::enter_private_netns(&args)?;
                return match status.code() {
                    Some(0) => Ok(Outcome::Done),
                    code => Err(format!(
                        "bench node inside the private network namespace exited with {}",
                        code.map_or("a signal".to_string(), |c| c.to_string())
                    )
                    .into()),
                };
            }
            let body = load_body(body_model.as_deref())?;
            let options = hsfm::bench::NodeBenchOptions {
                preset: preset.unwrap_or_else(|| "rig4".into()),
                seed: seeds.map_or(0, |s| s.0.start),
                seconds: seconds.unwrap_or(60.0),
                fps: rate,
                dir: PathBuf::from("target/bench_node"),
                exe: std::env::current_exe()
                    .map_err(|e| format!("finding this executable: {e}"))?,
            };
            let report = hsfm::bench::bench_node(&options, &body)?;
            print_report(&report, json)?;
            Ok(Outcome::Done)
        }
        Command::Node(args) => match hsfm::node::run(&args.ros_args) {
            Ok(summary) => {
                eprint!("{summary}");
                if let Some(path) = &args.summary_json {
                    std::fs::write(path, serde_json::to_string(&summary)?).map_err(|e| {
                        format!("writing the node summary to {}: {e}", path.display())
                    })?;
                }
                Ok(Outcome::Done)
            }
            Err(hsfm::node::NodeError::NotOffered(why)) => Ok(Outcome::NotOffered {
                command: "node".into(),
                why,
            }),
            Err(e) => Err(e.into()),
        },
        Command::Feed(args) => feed(&args),
    }
}

/// `hsfm demo`.
fn demo(args: &DemoArgs) -> Result<Outcome, Error> {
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

/// `hsfm feed`.
fn feed(args: &FeedArgs) -> Result<Outcome, Error> {
    let qos = |s: &str| match s {
        "reliable" => hsfm::node::params::QosChoice::Reliable,
        _ => hsfm::node::params::QosChoice::SensorData,
    };
    let options = hsfm::node::feed::FeedOptions {
        rate: args.rate,
        wait_s: args.wait,
        qos_inputs: qos(&args.qos_inputs),
        qos_pointmaps: qos(&args.qos_pointmaps),
        iceoryx2: (args.transport == Transport::Iceoryx2).then(|| hsfm::node::feed::Iceoryx2Feed {
            pointmaps_service: args.pointmaps_service.clone(),
            images_service: args.images_service.clone(),
            images: args.iceoryx2_images,
        }),
        dds_bytes_per_s: args.dds_mb_per_s * 1e6,
        ..Default::default()
    };
    // RustDDS's and ros2-client's log output (RUST_LOG), as for the node.
    hsfm::node::init_logging(&[]);
    let summary = hsfm::node::feed::feed(&args.input, &options)?;
    eprint!("{summary}");
    Ok(Outcome::Done)
}

/// `hsfm replay`.
fn replay(args: &ReplayArgs) -> Result<hsfm::pipeline::replay::ReplaySummary, Error> {
    if let Some(p) = &args.params {
        return Err(format!(
            "--params {}: replay does not read ROS 2 parameter files (only `hsfm node` \
             does); give the cameras with --cameras",
            p.display()
        )
        .into());
    }
    let model = load_body(args.body_model.as_deref())?;
    let mode = match args.mode {
        Mode::Fast => hsfm::solver::SolverMode::Fast,
        Mode::Reference => hsfm::solver::SolverMode::Reference,
    };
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

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn cli_definition_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn seed_ranges_parse() {
        assert_eq!("0..10".parse::<SeedRange>(), Ok(SeedRange(0..10)));
        assert_eq!("3..4".parse::<SeedRange>(), Ok(SeedRange(3..4)));
        for bad in [
            "", "5", "..3", "3..", "a..b", "-1..3", "4..4", "5..2", "1..=3", "1...3",
        ] {
            let err = bad.parse::<SeedRange>().expect_err(bad);
            assert!(err.to_string().contains("expected A..B"), "{bad}: {err}");
        }
    }

    #[test]
    fn flags_parse() {
        let cli = Cli::try_parse_from([
            "hsfm", "bench", "solve", "--preset", "lab4", "--seeds", "0..8", "--json",
        ])
        .unwrap();
        match cli.command {
            Command::Bench(BenchArgs {
                target,
                preset,
                seeds,
                json,
                ..
            }) => {
                assert_eq!(target, BenchTarget::Solve);
                assert_eq!(preset.as_deref(), Some("lab4"));
                assert_eq!(seeds, Some(SeedRange(0..8)));
                assert!(json);
            }
            other => panic!("parsed as {other:?}"),
        }
        let cli = Cli::try_parse_from([
            "hsfm",
            "node",
            "--ros-args",
            "--params-file",
            "p.yaml",
            "-p",
            "world_frame:=w",
        ])
        .unwrap();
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
        assert!(Cli::try_parse_from(["hsfm", "replay", "in.mcap"]).is_err()); // --out required
        assert!(Cli::try_parse_from(["hsfm", "bench", "solve", "--seeds", "9..1"]).is_err());
        assert!(Cli::try_parse_from(["hsfm", "feed", "in.mcap", "--transport", "zenoh"]).is_err());
    }
}
