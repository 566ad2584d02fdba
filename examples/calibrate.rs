//! How realistic the simulator's DUSt3R errors must be for the paper's trends to show: rig4
//! timestamps solved (fast) as the scene-only initialisation, M1, M2, the full method and the
//! full method with free focals (`JointFocals::Free`), optionally the reference mode, for a list
//! of pair-pose error levels.
//!
//! `cargo run --release --example calibrate -- [--seeds N] [--pair-rotation-deg 10,5,2.5,1]
//! [--pair-translation-share X] [--warp X] [--pair-wide SHARE,FACTOR] [--pair-hard-cameras
//! SHARE] [--pair-confidence-deg DEG] [--people N] [--keypoint-sigma-factor X]
//! [--joint-bias-m M] [--reference ITERATIONS] [--small] [--per-seed]`
//!
//! Defaults: 10 seeds, the preset's errors (10° per axis; the translation error scaled with the
//! rotation error, 10 % of the baseline at 10°), people (4) and keypoint noise, 512×288
//! pointmaps (`--small`: 256×144). `--pair-wide`, `--pair-hard-cameras` and
//! `--pair-confidence-deg` set `PointmapNoise::{pose_wide_share, pose_wide_factor}`,
//! `pose_hard_camera_share` and `pose_confidence_deg` (`sim::pointmaps`; the hard cameras take
//! the wide factor). `--reference 0` adds the reference mode by the release's schedule,
//! `--reference N` its Adam for N iterations, with the median objective ratio. `--per-seed`
//! prints every solve's metrics, the mean and mean absolute relative error of its focals, its
//! objective and α.
use hsfm::body::{BodyModel, BodyParams, COCO17_COUNT};
use hsfm::geometry::Se3;
use hsfm::metrics::{MetricsConfig, MetricsReport, ScoredFrame};
use hsfm::sim::{PointmapSize, SimConfig, Simulation};
use hsfm::solver::cold::{solve_cold, Ablation, ColdOptions, ColdSolution};
use hsfm::solver::joint::JointFocals;
use hsfm::solver::SolverMode;

type Error = Box<dyn std::error::Error>;

struct Args {
    seeds: u64,
    sigmas_deg: Vec<f64>,
    translation_share: Option<f64>,
    warp: Option<f64>,
    people: Option<usize>,
    keypoint_sigma_factor: f64,
    joint_bias_m: Option<f64>,
    wide: Option<(f64, f64)>,
    confidence_deg: Option<f64>,
    hard_cameras: Option<f64>,
    /// `Some(None)`: the release's schedule; `Some(Some(n))`: n Adam iterations.
    reference: Option<Option<usize>>,
    small: bool,
    per_seed: bool,
}

fn parse() -> Result<Args, Error> {
    let mut args = Args {
        seeds: 10,
        sigmas_deg: vec![10.0],
        translation_share: None,
        warp: None,
        people: None,
        keypoint_sigma_factor: 1.0,
        joint_bias_m: None,
        wide: None,
        confidence_deg: None,
        hard_cameras: None,
        reference: None,
        small: false,
        per_seed: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        if flag == "--small" {
            args.small = true;
            continue;
        }
        if flag == "--per-seed" {
            args.per_seed = true;
            continue;
        }
        let value = it.next().ok_or_else(|| format!("{flag} needs a value"))?;
        match flag.as_str() {
            "--seeds" => args.seeds = value.parse()?,
            "--pair-rotation-deg" => {
                args.sigmas_deg = value.split(',').map(str::parse).collect::<Result<_, _>>()?
            }
            "--pair-translation-share" => args.translation_share = Some(value.parse()?),
            "--warp" => args.warp = Some(value.parse()?),
            "--people" => args.people = Some(value.parse()?),
            "--keypoint-sigma-factor" => args.keypoint_sigma_factor = value.parse()?,
            "--joint-bias-m" => args.joint_bias_m = Some(value.parse()?),
            "--pair-wide" => {
                let (share, factor) = value
                    .split_once(',')
                    .ok_or("--pair-wide takes SHARE,FACTOR")?;
                args.wide = Some((share.parse()?, factor.parse()?));
            }
            "--pair-hard-cameras" => args.hard_cameras = Some(value.parse()?),
            "--pair-confidence-deg" => args.confidence_deg = Some(value.parse()?),
            "--reference" => {
                let n: usize = value.parse()?;
                args.reference = Some((n > 0).then_some(n));
            }
            other => return Err(format!("unknown flag {other}").into()),
        }
    }
    Ok(args)
}

fn config(args: &Args, sigma_deg: f64) -> Result<SimConfig, Error> {
    let mut config = SimConfig::preset("rig4")?;
    config.images = false;
    config.seconds = 0.2;
    if args.small {
        config.pointmap_size = PointmapSize::Fixed {
            width: 256,
            height: 144,
        };
    }
    let noise = &mut config.pointmap_noise;
    noise.pose_translation_sigma = args
        .translation_share
        .unwrap_or(noise.pose_translation_sigma * sigma_deg / noise.pose_rotation_sigma_deg);
    noise.pose_rotation_sigma_deg = sigma_deg;
    if let Some(warp) = args.warp {
        noise.warp_amplitude = warp;
    }
    if let Some((share, factor)) = args.wide {
        noise.pose_wide_share = share;
        noise.pose_wide_factor = factor;
    }
    if let Some(share) = args.hard_cameras {
        noise.pose_hard_camera_share = share;
    }
    if let Some(deg) = args.confidence_deg {
        noise.pose_confidence_deg = deg;
    }
    let kp = &mut config.keypoint_noise;
    kp.sigma_px = (
        kp.sigma_px.0 * args.keypoint_sigma_factor,
        kp.sigma_px.1 * args.keypoint_sigma_factor,
    );
    if let Some(bias) = args.joint_bias_m {
        kp.joint_bias_m = bias;
    }
    if let Some(n) = args.people {
        config.people.count = (n, n);
    }
    Ok(config)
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
    let fast = |ablation, focals| ColdOptions {
        ablation,
        focals,
        ..ColdOptions::default()
    };
    let mut methods = vec![
        ("M1", fast(Ablation::Detached, JointFocals::Held)),
        ("M2", fast(Ablation::NoPlaces, JointFocals::Held)),
        ("full", fast(Ablation::Full, JointFocals::Held)),
        ("free", fast(Ablation::Full, JointFocals::Free)),
    ];
    if let Some(iterations) = args.reference {
        methods.push((
            "ref",
            ColdOptions {
                mode: SolverMode::Reference,
                reference_iterations: iterations,
                ..ColdOptions::default()
            },
        ));
    }
    println!(
        "rig4, {} seeds, fast mode unless `ref`; init = the scene-only cameras and the world \
         initialisation",
        args.seeds
    );
    for &sigma in &args.sigmas_deg {
        // rows[0]: init; rows[k + 1]: methods[k].
        let mut rows: Vec<Vec<ScoredFrame>> = vec![Vec::new(); methods.len() + 1];
        let mut objective_ratios = Vec::new();
        for seed in 0..args.seeds {
            let sim = Simulation::new(config(&args, sigma)?, &body, seed)?;
            let f = sim.frame(0)?;
            let scored = |cams: Vec<Se3>, bodies: &[BodyParams], s: &ColdSolution| {
                Ok::<_, Error>(ScoredFrame {
                    pred_camera_from_world: cams,
                    true_camera_from_world: f.truth.camera_from_world.clone(),
                    pred_joints: joints_of(bodies)?,
                    true_joints: s
                        .person_ids
                        .iter()
                        .filter_map(|id| f.truth.person(*id).map(|p| p.coco17()))
                        .collect(),
                })
            };
            let mut full_objective = None;
            for (k, (name, options)) in methods.iter().enumerate() {
                let s = match solve_cold(&body, &f.frame, options) {
                    Ok(s) => s,
                    Err(e) => {
                        eprintln!("σ {sigma}°, seed {seed}, {name}: {e}");
                        continue;
                    }
                };
                match *name {
                    "full" => {
                        full_objective = Some(s.final_objective);
                        let init: Vec<Se3> = s
                            .init
                            .world_from_camera
                            .iter()
                            .map(|c| Se3::new(c.rotation, s.init_alpha * c.translation).inverse())
                            .collect();
                        rows[0].push(scored(init, &s.init_bodies, &s)?);
                    }
                    "ref" => {
                        if let Some(fast) = full_objective {
                            objective_ratios.push(s.final_objective / fast);
                        }
                    }
                    _ => {}
                }
                let frame = scored(s.camera_from_world(), &s.bodies, &s)?;
                if args.per_seed {
                    let m = MetricsReport::evaluate_scored([&frame], &MetricsConfig::default())?;
                    let focal_errors: Vec<f64> = s
                        .scene
                        .focal
                        .iter()
                        .zip(sim.cameras())
                        .map(|(f, c)| f / c.pointmap_intrinsics().focal - 1.0)
                        .collect();
                    let n = focal_errors.len() as f64;
                    println!(
                        "  seed {seed:>2} {name:<5} W-MPJPE {:.4} TE {:.4} AE {:.3}° focal error \
                         mean {:+.4} mean |.| {:.4} objective {:.6e} α {:.3}",
                        m.w_mpjpe_m.unwrap_or(f64::NAN),
                        m.te_m.unwrap_or(f64::NAN),
                        m.ae_deg.unwrap_or(f64::NAN),
                        focal_errors.iter().sum::<f64>() / n,
                        focal_errors.iter().map(|e| e.abs()).sum::<f64>() / n,
                        s.final_objective,
                        s.alpha
                    );
                }
                rows[k + 1].push(frame);
            }
        }
        let noise = &config(&args, sigma)?.pointmap_noise;
        println!(
            "pair rotation σ {sigma}° per axis, translation σ {:.3} of the baseline, warp {}, wide \
             pairs {} and hard cameras {} at {}× σ, confidence falls with the pose error: {}",
            noise.pose_translation_sigma,
            noise.warp_amplitude,
            noise.pose_wide_share,
            noise.pose_hard_camera_share,
            noise.pose_wide_factor,
            if noise.pose_confidence_deg > 0.0 {
                format!("1 / (1 + (δ / {}°)²)", noise.pose_confidence_deg)
            } else {
                "no".into()
            }
        );
        if !objective_ratios.is_empty() {
            objective_ratios.sort_by(f64::total_cmp);
            println!(
                "  final objective, reference / fast: median {:.3}",
                objective_ratios[objective_ratios.len() / 2]
            );
        }
        println!("  method  W-MPJPE PA-MPJPE      TE    s-TE     AE°  RRA@10 s-CCA@10");
        let names = std::iter::once("init").chain(methods.iter().map(|(name, _)| *name));
        for (name, row) in names.zip(&rows) {
            let m = MetricsReport::evaluate_scored(row, &MetricsConfig::default())?;
            let f = |v: Option<f64>| v.map_or("n/a".into(), |x| format!("{x:.3}"));
            println!(
                "  {name:<6} {:>8} {:>8} {:>7} {:>7} {:>7} {:>7} {:>8}",
                f(m.w_mpjpe_m),
                f(m.pa_mpjpe_m),
                f(m.te_m),
                f(m.s_te_m),
                m.ae_deg.map_or("n/a".into(), |x| format!("{x:.2}")),
                f(m.rra.first().copied().flatten()),
                f(m.s_cca.first().copied().flatten()),
            );
        }
    }
    Ok(())
}
