//! What relabelling left–right inverted views buys: a preset's timestamps solved cold (fast
//! mode) without L_Places (M2) and with (HSfM), each with the detections as labelled and with
//! the inverted views found and relabelled after stage 1 (`ColdOptions::left_right`).
//!
//! `cargo run --release --example left_right -- [--preset P] [--seeds A..B] [--size WxH]
//! [--sim PATH=VALUE]... [--per-seed]`
//!
//! Defaults: preset egoexo, seeds 0..10, 512×288 pointmaps (the calibrated presets' DUSt3R
//! resolution). `--sim keypoint_noise.back_swap_rate=0` takes the simulator's back-view
//! inversions away: the as-detected and resolved rows should then agree.
//!
//! Prints per variant the metrics over the seeds (W-, GA-, PA-MPJPE, TE and s-TE in m, AE in
//! degrees, RRA@10, CCA@10, s-CCA@10) and the mean solve time; with `--per-seed`, each seed's W-MPJPE and AE;
//! then, against the simulator's truth, how many of the inverted detections the resolving
//! solves relabelled, and how many right ones they relabelled wrongly.
use std::time::Instant;

use hsfm::body::BodyModel;
use hsfm::metrics::{MetricsConfig, MetricsReport, ScoredFrame};
use hsfm::sim::{PointmapSize, SimConfig, SimSetting, Simulation};
use hsfm::solver::cold::{solve_cold, Ablation, ColdOptions};
use hsfm::solver::left_right::LeftRight;

type Error = Box<dyn std::error::Error>;

struct Args {
    preset: String,
    seeds: std::ops::Range<u64>,
    size: (u32, u32),
    sim: Vec<SimSetting>,
    per_seed: bool,
}

fn parse_args() -> Result<Args, Error> {
    let mut args = Args {
        preset: "egoexo".into(),
        seeds: 0..10,
        size: (512, 288),
        sim: Vec::new(),
        per_seed: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = |name: &str| it.next().ok_or_else(|| format!("{name} needs a value"));
        match flag.as_str() {
            "--preset" => args.preset = value("--preset")?,
            "--seeds" => {
                let v = value("--seeds")?;
                let (a, b) = v
                    .split_once("..")
                    .ok_or_else(|| format!("--seeds {v}: expected A..B"))?;
                args.seeds = a.parse()?..b.parse()?;
            }
            "--size" => {
                let v = value("--size")?;
                let (w, h) = v
                    .split_once('x')
                    .ok_or_else(|| format!("--size {v}: expected WxH"))?;
                args.size = (w.parse()?, h.parse()?);
            }
            "--sim" => args.sim.push(value("--sim")?.parse()?),
            "--per-seed" => args.per_seed = true,
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    Ok(args)
}

/// One metric of a report by its key, NaN when absent.
fn metric(report: &serde_json::Value, key: &str) -> f64 {
    report[key].as_f64().unwrap_or(f64::NAN)
}

fn main() -> Result<(), Error> {
    let args = parse_args()?;
    let body = BodyModel::open_body()?;
    let mut config = SimConfig::preset(&args.preset)?.with_settings(&args.sim)?;
    config.seconds = 0.0;
    config.images = false;
    config.pointmap_size = PointmapSize::Fixed {
        width: args.size.0,
        height: args.size.1,
    };
    let variants = [
        ("M2, as detected", Ablation::NoPlaces, LeftRight::AsDetected),
        ("M2, resolved", Ablation::NoPlaces, LeftRight::Resolve),
        ("HSfM, as detected", Ablation::Full, LeftRight::AsDetected),
        ("HSfM, resolved", Ablation::Full, LeftRight::Resolve),
    ];
    let mut scored: Vec<Vec<ScoredFrame>> = vec![Vec::new(); variants.len()];
    let mut seconds = vec![0.0; variants.len()];
    // (inverted detections, relabelled of them, right ones relabelled), per variant.
    let mut found = vec![(0usize, 0usize, 0usize); variants.len()];
    for seed in args.seeds.clone() {
        let frame = Simulation::new(config.clone(), &body, seed)?.frame(0)?;
        let mut line = format!("seed {seed:>4}:");
        for (i, (name, ablation, left_right)) in variants.iter().enumerate() {
            let options = ColdOptions {
                ablation: *ablation,
                left_right: *left_right,
                ..ColdOptions::default()
            };
            let started = Instant::now();
            let solved = solve_cold(&body, &frame.frame, &options)?;
            seconds[i] += started.elapsed().as_secs_f64();
            let inverted = |person_id: u32, camera: usize| {
                frame.truth.views.get(camera).is_some_and(|views| {
                    views
                        .iter()
                        .any(|v| v.detected && v.reported_id == person_id && v.swapped)
                })
            };
            found[i].0 += frame
                .truth
                .views
                .iter()
                .flatten()
                .filter(|v| v.detected && v.swapped && solved.person_ids.contains(&v.reported_id))
                .count();
            for &(person_id, camera) in &solved.relabelled_views {
                if inverted(person_id, camera) {
                    found[i].1 += 1;
                } else {
                    found[i].2 += 1;
                }
            }
            let sf = ScoredFrame {
                pred_camera_from_world: solved.camera_from_world(),
                true_camera_from_world: frame.truth.camera_from_world.clone(),
                pred_joints: solved.coco17_joints(&body)?,
                true_joints: frame.truth.coco17_joints_of(&solved.person_ids),
            };
            if args.per_seed {
                let m = MetricsReport::evaluate_scored([&sf], &MetricsConfig::default())?;
                let j = serde_json::to_value(&m)?;
                line += &format!(
                    "  {name}: W {:.3} AE {:.2}",
                    metric(&j, "w_mpjpe_m"),
                    metric(&j, "ae_deg")
                );
            }
            scored[i].push(sf);
        }
        if args.per_seed {
            println!("{line}");
        }
    }
    let n = args.seeds.clone().count().max(1) as f64;
    println!(
        "{} seeds {}..{} at {}x{}{}",
        args.preset,
        args.seeds.start,
        args.seeds.end,
        args.size.0,
        args.size.1,
        if args.sim.is_empty() {
            ""
        } else {
            ", --sim set"
        }
    );
    let columns = [
        ("W (m)", "w_mpjpe_m"),
        ("GA (m)", "ga_mpjpe_m"),
        ("PA (m)", "pa_mpjpe_m"),
        ("TE (m)", "te_m"),
        ("s-TE (m)", "s_te_m"),
        ("AE (°)", "ae_deg"),
        ("RRA@10", "rra_at_10deg"),
        ("CCA@10", "cca_at_10pct"),
        ("s-CCA@10", "s_cca_at_10pct"),
    ];
    let mut header = format!("{:<20}", "variant");
    for (name, _) in &columns {
        header += &format!(" {name:>9}");
    }
    println!("{header} {:>9}", "time (s)");
    for (i, (name, _, _)) in variants.iter().enumerate() {
        let report = MetricsReport::evaluate_scored(scored[i].iter(), &MetricsConfig::default())?;
        let j = serde_json::to_value(&report)?;
        let mut line = format!("{name:<20}");
        for (_, key) in &columns {
            line += &format!(" {:>9.3}", metric(&j, key));
        }
        println!("{line} {:>9.2}", seconds[i] / n);
    }
    for (i, (name, _, left_right)) in variants.iter().enumerate() {
        if *left_right == LeftRight::Resolve {
            let (inverted, caught, wrong) = found[i];
            println!(
                "{name}: relabelled {caught} of {inverted} inverted detections, {wrong} right ones"
            );
        }
    }
    Ok(())
}
