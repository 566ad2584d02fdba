//! What L_Places adds as DUSt3R's pair poses get better: rig4 timestamps solved (fast) by the
//! full method and without L_Places (M2), beside the scene-only initialisation, for a list of
//! pair-pose error levels.
//!
//! `cargo run --release --example places_sweep -- [--seeds N] [--pair-rotation-deg 10,5,2.5,1]
//! [--people N] [--keypoint-sigma-factor X] [--joint-bias-m M]`
//!
//! The pair translation error is scaled with the rotation error (the default 10° goes with 10 %
//! of the baseline). Defaults: 10 seeds, the preset's people (4) and keypoint noise.
use hsfm::body::{BodyModel, COCO17_COUNT};
use hsfm::geometry::Se3;
use hsfm::metrics::{MetricsConfig, MetricsReport, ScoredFrame};
use hsfm::sim::{SimConfig, Simulation};
use hsfm::solver::cold::{solve_cold_with_options, Ablation, ColdOptions, ColdSolution};

type Error = Box<dyn std::error::Error>;

struct Args {
    seeds: u64,
    sigmas_deg: Vec<f64>,
    people: Option<usize>,
    keypoint_sigma_factor: f64,
    joint_bias_m: Option<f64>,
}

fn parse() -> Result<Args, Error> {
    let mut args = Args {
        seeds: 10,
        sigmas_deg: vec![10.0, 5.0, 2.5, 1.0],
        people: None,
        keypoint_sigma_factor: 1.0,
        joint_bias_m: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let value = it.next().ok_or_else(|| format!("{flag} needs a value"))?;
        match flag.as_str() {
            "--seeds" => args.seeds = value.parse()?,
            "--pair-rotation-deg" => {
                args.sigmas_deg = value.split(',').map(str::parse).collect::<Result<_, _>>()?
            }
            "--people" => args.people = Some(value.parse()?),
            "--keypoint-sigma-factor" => args.keypoint_sigma_factor = value.parse()?,
            "--joint-bias-m" => args.joint_bias_m = Some(value.parse()?),
            other => return Err(format!("unknown flag {other}").into()),
        }
    }
    Ok(args)
}

fn main() -> Result<(), Error> {
    let args = parse()?;
    let body = BodyModel::open_body()?;
    let coco: Vec<usize> = (0..COCO17_COUNT).collect();
    let joints_of = |bodies: &[hsfm::body::BodyParams]| -> Result<Vec<_>, Error> {
        Ok(bodies
            .iter()
            .map(|p| body.keypoints(p, &coco).map(|k| k.positions))
            .collect::<Result<_, _>>()?)
    };
    println!(
        "rig4, {} seeds, pair rotation σ per axis (translation σ in proportion), fast mode",
        args.seeds
    );
    println!("  σ (°)  method  W-MPJPE PA-MPJPE      TE    s-TE     AE°  RRA@10");
    for &sigma in &args.sigmas_deg {
        // init (scene-only cameras, the world initialisation), M2, full.
        let mut rows: [Vec<ScoredFrame>; 3] = Default::default();
        for seed in 0..args.seeds {
            let mut config = SimConfig::preset("rig4")?;
            config.images = false;
            config.seconds = 0.2;
            let noise = &mut config.pointmap_noise;
            noise.pose_translation_sigma *= sigma / noise.pose_rotation_sigma_deg;
            noise.pose_rotation_sigma_deg = sigma;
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
            let sim = Simulation::new(config, &body, seed)?;
            let f = sim.frame(0)?;
            let truth_of = |s: &ColdSolution| -> Vec<_> {
                s.person_ids
                    .iter()
                    .filter_map(|id| f.truth.person(*id).map(|p| p.coco17()))
                    .collect()
            };
            for (k, ablation) in [Ablation::NoPlaces, Ablation::Full].into_iter().enumerate() {
                let options = ColdOptions {
                    ablation,
                    ..ColdOptions::default()
                };
                let s = match solve_cold_with_options(&body, &f.frame, &options) {
                    Ok(s) => s,
                    Err(e) => {
                        eprintln!("σ {sigma}°, seed {seed}, {ablation:?}: {e}");
                        continue;
                    }
                };
                if k == 0 {
                    rows[0].push(ScoredFrame {
                        pred_camera_from_world: s
                            .init
                            .world_from_camera
                            .iter()
                            .map(|c| Se3::new(c.rotation, s.init_alpha * c.translation).inverse())
                            .collect(),
                        true_camera_from_world: f.truth.camera_from_world.clone(),
                        pred_joints: joints_of(&s.init_bodies)?,
                        true_joints: truth_of(&s),
                    });
                }
                rows[k + 1].push(ScoredFrame {
                    pred_camera_from_world: s.camera_from_world(),
                    true_camera_from_world: f.truth.camera_from_world.clone(),
                    pred_joints: joints_of(&s.bodies)?,
                    true_joints: truth_of(&s),
                });
            }
        }
        for (name, row) in ["init", "M2", "full"].iter().zip(&rows) {
            let m = MetricsReport::evaluate_scored(row, &MetricsConfig::default())?;
            let f = |v: Option<f64>| v.map_or("n/a".into(), |x| format!("{x:.3}"));
            println!(
                "  {sigma:>5}  {name:<6} {:>8} {:>8} {:>7} {:>7} {:>7} {:>7}",
                f(m.w_mpjpe_m),
                f(m.pa_mpjpe_m),
                f(m.te_m),
                f(m.s_te_m),
                m.ae_deg.map_or("n/a".into(), |x| format!("{x:.2}")),
                f(m.rra.first().copied().flatten()),
            );
        }
    }
    Ok(())
}
