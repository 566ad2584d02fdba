//! What a robust kernel on L_Humans buys against keypoint outliers, and what it costs without
//! them: a preset's timestamps solved cold (fast mode) with each kernel, under several keypoint
//! error models.
//!
//! `cargo run --release --example robust_kernel -- [--preset P] [--seeds A..B] [--size WxH]
//! [--kernels K,K,...] [--scenarios S,S,...] [--per-seed]`
//!
//! Defaults: preset rig4, seeds 0..10, 256×144 pointmaps, kernels `squared,huber:0.05,geman-mcclure:0.05,
//! geman-mcclure:0.1` (a kernel as `hsfm bench solve --human-kernel` takes it), every
//! scenario:
//! - `plain`: the preset's keypoint errors;
//! - `wide5`, `wide15`: a share 0.05 / 0.15 of the keypoints from the wide mixture component
//!   at 20× the σ (`keypoint_noise.wide_share`, `wide_factor`);
//! - `swap`: a left/right swap in 20 % of the (person, view) detections
//!   (`keypoint_noise.swap_rate`);
//! - `idswap5`: in 5 % of the views two people's labels exchanged
//!   (`keypoint_noise.identity_swap_rate`);
//! - `inject`: the preset's errors, then 15 % of each detection's confident body and foot
//!   keypoints moved by 30 % of its box height in a random direction, confidence 0.95.
//!
//! Prints per scenario and kernel the metrics over the seeds (W-MPJPE, PA-MPJPE, TE in m, AE
//! in degrees) and the mean solve time.
use std::time::Instant;

use hsfm::body::{BodyModel, BodyParams, BODY_AND_FEET_COUNT, COCO17_COUNT};
use hsfm::metrics::{MetricsConfig, MetricsReport, ScoredFrame};
use hsfm::observation::Frame;
use hsfm::sim::{PointmapSize, SimConfig, Simulation};
use hsfm::solver::cold::{solve_cold, ColdOptions};
use hsfm::solver::humans::HumanKernel;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

type Error = Box<dyn std::error::Error>;

const SCENARIOS: [&str; 6] = ["plain", "wide5", "wide15", "swap", "idswap5", "inject"];

struct Args {
    preset: String,
    seeds: std::ops::Range<u64>,
    size: (u32, u32),
    kernels: Vec<HumanKernel>,
    scenarios: Vec<String>,
    per_seed: bool,
}

fn parse() -> Result<Args, Error> {
    let mut args = Args {
        preset: "rig4".into(),
        seeds: 0..10,
        size: (256, 144),
        kernels: [
            "squared",
            "huber:0.05",
            "geman-mcclure:0.05",
            "geman-mcclure:0.1",
        ]
        .iter()
        .map(|k| k.parse())
        .collect::<Result<_, String>>()?,
        scenarios: SCENARIOS.iter().map(|s| s.to_string()).collect(),
        per_seed: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        if flag == "--per-seed" {
            args.per_seed = true;
            continue;
        }
        let value = it.next().ok_or(format!("{flag} needs a value"))?;
        match flag.as_str() {
            "--preset" => args.preset = value,
            "--seeds" => {
                let (a, b) = value.split_once("..").ok_or("--seeds A..B")?;
                args.seeds = a.parse()?..b.parse()?;
            }
            "--size" => {
                let (w, h) = value.split_once('x').ok_or("--size WxH")?;
                args.size = (w.parse()?, h.parse()?);
            }
            "--kernels" => {
                args.kernels = value
                    .split(',')
                    .map(str::parse)
                    .collect::<Result<_, String>>()?;
            }
            "--scenarios" => {
                args.scenarios = value.split(',').map(str::to_string).collect();
                if let Some(s) = args
                    .scenarios
                    .iter()
                    .find(|s| !SCENARIOS.contains(&s.as_str()))
                {
                    return Err(format!("unknown scenario {s}; known: {SCENARIOS:?}").into());
                }
            }
            _ => return Err(format!("unknown flag {flag}").into()),
        }
    }
    Ok(args)
}

fn config(args: &Args, scenario: &str) -> Result<SimConfig, Error> {
    let mut config = SimConfig::preset(&args.preset)?;
    config.seconds = 0.0;
    config.images = false;
    config.pointmap_size = PointmapSize::Fixed {
        width: args.size.0,
        height: args.size.1,
    };
    match scenario {
        "wide5" | "wide15" => {
            config.keypoint_noise.wide_share = if scenario == "wide5" { 0.05 } else { 0.15 };
            config.keypoint_noise.wide_factor = 20.0;
        }
        "swap" => config.keypoint_noise.swap_rate = 0.2,
        "idswap5" => config.keypoint_noise.identity_swap_rate = 0.05,
        _ => {}
    }
    Ok(config)
}

/// Moves `share` of every detection's confident body and foot keypoints by `distance` box
/// heights in a random direction, with confidence 0.95: gross, confident detector errors.
fn inject_outliers(frame: &mut Frame, share: f64, distance: f64, seed: u64) {
    let mut rng = StdRng::seed_from_u64(seed);
    for camera in &mut frame.cameras {
        for person in &mut camera.people {
            let height = f64::from(person.bbox[3] - person.bbox[1]).abs();
            for k in person.keypoints.iter_mut().take(BODY_AND_FEET_COUNT) {
                if k[2] < 0.5 || rng.random::<f64>() >= share {
                    continue;
                }
                let angle = rng.random_range(0.0..std::f64::consts::TAU);
                k[0] += (distance * height * angle.cos()) as f32;
                k[1] += (distance * height * angle.sin()) as f32;
                k[2] = 0.95;
            }
        }
    }
}

fn main() -> Result<(), Error> {
    let args = parse()?;
    let body = BodyModel::open_body()?;
    let coco: Vec<usize> = (0..COCO17_COUNT).collect();
    let joints_of = |bodies: &[BodyParams]| -> Result<Vec<_>, Error> {
        Ok(bodies
            .iter()
            .map(|p| body.keypoints(p, &coco).map(|k| k.positions))
            .collect::<Result<_, _>>()?)
    };
    println!(
        "{}, seeds {:?}, {}×{}, cold fast solves; W-MPJPE, PA-MPJPE, TE in m, AE in degrees",
        args.preset, args.seeds, args.size.0, args.size.1
    );
    for scenario in &args.scenarios {
        println!("{scenario}:");
        println!(
            "  {:<20} {:>8} {:>8} {:>7} {:>7} {:>8}",
            "kernel", "W-MPJPE", "PA-MPJPE", "TE", "AE", "time s"
        );
        let mut rows: Vec<Vec<ScoredFrame>> = vec![Vec::new(); args.kernels.len()];
        let mut times = vec![0.0; args.kernels.len()];
        let mut failures = vec![0usize; args.kernels.len()];
        for seed in args.seeds.clone() {
            let sim = Simulation::new(config(&args, scenario)?, &body, seed)?;
            let mut f = sim.frame(0)?;
            if scenario == "inject" {
                inject_outliers(&mut f.frame, 0.15, 0.3, 1000 + seed);
            }
            for (k, kernel) in args.kernels.iter().enumerate() {
                let options = ColdOptions {
                    human_kernel: *kernel,
                    ..ColdOptions::default()
                };
                let start = Instant::now();
                let s = match solve_cold(&body, &f.frame, &options) {
                    Ok(s) => s,
                    Err(e) => {
                        eprintln!("{scenario}, seed {seed}, {kernel}: {e}");
                        failures[k] += 1;
                        continue;
                    }
                };
                times[k] += start.elapsed().as_secs_f64();
                let frame = ScoredFrame {
                    pred_camera_from_world: s.camera_from_world(),
                    true_camera_from_world: f.truth.camera_from_world.clone(),
                    pred_joints: joints_of(&s.bodies)?,
                    true_joints: s
                        .person_ids
                        .iter()
                        .filter_map(|id| f.truth.person(*id).map(|p| p.coco17()))
                        .collect(),
                };
                if args.per_seed {
                    let m = MetricsReport::evaluate_scored([&frame], &MetricsConfig::default())?;
                    println!(
                        "    seed {seed:>3} {:<20} W-MPJPE {:.4} AE {:.3}",
                        kernel.to_string(),
                        m.w_mpjpe_m.unwrap_or(f64::NAN),
                        m.ae_deg.unwrap_or(f64::NAN)
                    );
                }
                rows[k].push(frame);
            }
        }
        for (k, kernel) in args.kernels.iter().enumerate() {
            if rows[k].is_empty() {
                println!("  {:<20} no solves", kernel.to_string());
                continue;
            }
            let m = MetricsReport::evaluate_scored(&rows[k], &MetricsConfig::default())?;
            let f = |v: Option<f64>| v.map_or("n/a".into(), |x| format!("{x:.4}"));
            println!(
                "  {:<20} {:>8} {:>8} {:>7} {:>7} {:>8.3}{}",
                kernel.to_string(),
                f(m.w_mpjpe_m),
                f(m.pa_mpjpe_m),
                f(m.te_m),
                f(m.ae_deg),
                times[k] / rows[k].len() as f64,
                if failures[k] > 0 {
                    format!("  ({} seeds failed)", failures[k])
                } else {
                    String::new()
                }
            );
        }
    }
    Ok(())
}
