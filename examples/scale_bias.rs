//! The metric scale's bias: rig4 (or `--preset`'s) timestamps with 1–4 people whose heights are set to chosen
//! percentiles of the simulator's height distribution, solved cold, and for each scene the
//! metric scale of the final and the initial world (the Sim(3) scale of the Umeyama fit of the
//! true camera centres onto the predicted ones: 1 = metric, < 1 = the world too small), TE of
//! both, and each person's height ratio (final / true, init / true).
//!
//! `cargo run --release --example scale_bias -- [--seeds A..B] [--people 1,2,3,4]
//! [--mode fast|reference] [--prior zero|body-init-shape|body-init] [--size W,H] [--sigma-px LO,HI] [--per-scene]
//! [--preset NAME] [--clean-pairs] [--exact-init] [--exact-pose] [--curvature]`
//!
//! `--preset` takes any simulator preset (`egohumans`, `egoexo`, …) with its own error models
//! (e.g. egohumans' HMR2 shapes shrunk to the mean); the people count, heights, pointmap size
//! and keypoint σ are set as for rig4.
//!
//! Defaults: seeds 100..106, 1–4 people, the fast mode with the default shape prior, 128×72
//! pointmaps, keypoint σ 2–6 px. Heights: with one person the percentile cycles through 5, 50,
//! 95 over the seeds; with n > 1 they span 5…95 evenly. A person's betas are the simulator's
//! random draw with their component along the height direction replaced so that the rest-pose
//! height is the percentile's (the shapes stay varied; only the height is controlled).
use hsfm::body::{BodyModel, BodyParams};
use hsfm::geometry::{umeyama_sim3, Se3};
use hsfm::metrics::te;
use hsfm::sim::{PersonSpec, PointmapSize, SimConfig, Simulation};
use hsfm::solver::cold::{solve_cold, ColdOptions};
use hsfm::solver::humans::ShapePrior;
use hsfm::solver::SolverMode;
use nalgebra::{DVector, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

type Error = Box<dyn std::error::Error>;

struct Args {
    seeds: std::ops::Range<u64>,
    people: Vec<usize>,
    mode: SolverMode,
    prior: Option<ShapePrior>,
    size: (u32, u32),
    sigma_px: (f64, f64),
    per_scene: bool,
    clean_pairs: bool,
    exact_init: bool,
    exact_pose: bool,
    curvature: bool,
    preset: String,
}

fn parse() -> Result<Args, Error> {
    let mut args = Args {
        seeds: 100..106,
        people: vec![1, 2, 3, 4],
        mode: SolverMode::Fast,
        prior: None,
        size: (128, 72),
        sigma_px: (2.0, 6.0),
        per_scene: false,
        clean_pairs: false,
        exact_init: false,
        exact_pose: false,
        curvature: false,
        preset: "rig4".to_string(),
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{flag} needs a value"));
        match flag.as_str() {
            "--seeds" => {
                let v = value()?;
                let (a, b) = v.split_once("..").ok_or("--seeds A..B")?;
                args.seeds = a.parse()?..b.parse()?;
            }
            "--people" => {
                args.people = value()?
                    .split(',')
                    .map(str::parse)
                    .collect::<Result<_, _>>()?
            }
            "--mode" => {
                args.mode = match value()?.as_str() {
                    "fast" => SolverMode::Fast,
                    "reference" => SolverMode::Reference,
                    m => return Err(format!("unknown mode {m}").into()),
                }
            }
            "--prior" => {
                args.prior = Some(match value()?.as_str() {
                    "zero" => ShapePrior::Zero,
                    "body-init" => ShapePrior::BodyInit,
                    "body-init-shape" => ShapePrior::BodyInitShape,
                    p => return Err(format!("unknown prior {p}").into()),
                })
            }
            "--size" => {
                let v = value()?;
                let (w, h) = v.split_once(',').ok_or("--size W,H")?;
                args.size = (w.parse()?, h.parse()?);
            }
            "--sigma-px" => {
                let v = value()?;
                let (a, b) = v.split_once(',').ok_or("--sigma-px LO,HI")?;
                args.sigma_px = (a.parse()?, b.parse()?);
            }
            "--per-scene" => args.per_scene = true,
            "--clean-pairs" => args.clean_pairs = true,
            "--exact-init" => args.exact_init = true,
            "--exact-pose" => args.exact_pose = true,
            "--curvature" => args.curvature = true,
            "--preset" => args.preset = value()?,
            f => return Err(format!("unknown flag {f}").into()),
        }
    }
    Ok(args)
}

/// The height model: the rest-pose height's gradient direction in beta space and the
/// heights of the percentiles under the simulator's betas distribution.
struct Heights {
    direction: DVector<f64>,
    /// Height at the 5th, 50th and 95th percentile, by sampling the simulator's prior.
    percentile: Vec<(f64, f64)>,
}

/// A standard normal draw (Box–Muller).
fn normal(rng: &mut StdRng) -> f64 {
    let u: f64 = rng.random_range(f64::EPSILON..1.0);
    let v: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

fn height(model: &BodyModel, betas: &[f64]) -> Result<f64, Error> {
    Ok(model.standing_height(betas)?)
}

impl Heights {
    fn new(model: &BodyModel, num_betas: usize, sigma: f64, clip: f64) -> Result<Self, Error> {
        let h0 = height(model, &vec![0.0; num_betas])?;
        let mut g = DVector::zeros(num_betas);
        for k in 0..num_betas {
            let mut b = vec![0.0; num_betas];
            b[k] = 0.5;
            let hp = height(model, &b)?;
            b[k] = -0.5;
            g[k] = (hp - height(model, &b)?) / 1.0;
        }
        // The simulator's distribution: betas ~ N(0, σ²) clipped per component.
        let mut rng = StdRng::seed_from_u64(7);
        let mut samples = Vec::new();
        for _ in 0..400 {
            let b: Vec<f64> = (0..num_betas)
                .map(|_| (sigma * normal(&mut rng)).clamp(-clip, clip))
                .collect();
            samples.push(height(model, &b)?);
        }
        samples.sort_by(f64::total_cmp);
        let at = |p: f64| samples[((p / 100.0) * (samples.len() - 1) as f64).round() as usize];
        let percentile = [5.0, 27.5, 50.0, 72.5, 95.0]
            .iter()
            .map(|&p| (p, at(p)))
            .collect();
        eprintln!(
            "height model: h(0) = {h0:.3} m, |∂h/∂β| = {:.4} m per unit beta, gradient {:?}",
            g.norm(),
            g.iter().map(|x| format!("{x:.3}")).collect::<Vec<_>>()
        );
        Ok(Heights {
            direction: g.normalize(),
            percentile,
        })
    }

    fn target(&self, p: f64) -> f64 {
        self.percentile
            .iter()
            .min_by(|a, b| (a.0 - p).abs().total_cmp(&(b.0 - p).abs()))
            .map_or(1.7, |x| x.1)
    }

    /// `betas` with its component along the height direction moved until the height is
    /// `target` (secant steps: the height is nearly linear in the betas).
    fn set(&self, model: &BodyModel, betas: &[f64], target: f64) -> Result<Vec<f64>, Error> {
        let b = DVector::from_column_slice(betas);
        let along = b.dot(&self.direction);
        let base = &b - along * &self.direction;
        let at = |t: f64| -> Result<f64, Error> {
            height(model, (&base + t * &self.direction).as_slice())
        };
        let (mut t0, mut t1) = (0.0, 1.0);
        let (mut h0, mut h1) = (at(t0)?, at(t1)?);
        for _ in 0..20 {
            if (h1 - target).abs() < 1e-5 || (h1 - h0).abs() < 1e-12 {
                break;
            }
            let t2 = t1 + (target - h1) * (t1 - t0) / (h1 - h0);
            (t0, h0) = (t1, h1);
            t1 = t2;
            h1 = at(t1)?;
        }
        Ok((&base + t1 * &self.direction).as_slice().to_vec())
    }
}

/// The percentiles of a scene's people.
fn percentiles(n: usize, seed: u64) -> Vec<f64> {
    match n {
        1 => vec![[5.0, 50.0, 95.0][(seed % 3) as usize]],
        2 => vec![5.0, 95.0],
        3 => vec![5.0, 50.0, 95.0],
        _ => (0..n)
            .map(|k| 5.0 + 90.0 * k as f64 / (n - 1) as f64)
            .collect(),
    }
}

fn centres(cameras: &[Se3]) -> Vec<Vector3<f64>> {
    cameras.iter().map(|c| c.inverse().translation).collect()
}

/// Predicted / true metric scale: the Umeyama Sim(3) maps the true centres onto the
/// predicted ones with this scale.
fn scale(pred: &[Se3], truth: &[Se3]) -> Result<f64, Error> {
    Ok(umeyama_sim3(&centres(truth), &centres(pred), None)?.scale)
}

/// Predicted / true RMS spread of the camera centres about their centroid: the scale without
/// the Umeyama fit's shrinkage by the centres' misplacement (the fit's scale is this times the
/// centres' correlation after rotation, < 1 whenever they are misplaced).
fn spread(pred: &[Se3], truth: &[Se3]) -> f64 {
    let rms = |c: Vec<Vector3<f64>>| {
        let m = c.iter().sum::<Vector3<f64>>() / c.len() as f64;
        (c.iter().map(|x| (x - m).norm_squared()).sum::<f64>() / c.len() as f64).sqrt()
    };
    rms(centres(pred)) / rms(centres(truth))
}

struct Row {
    people: usize,
    #[allow(dead_code, reason = "kept for per-scene dumps")]
    seed: u64,
    scale_init: f64,
    scale_final: f64,
    spread_final: f64,
    /// Mean over the cameras of the solved focal / the true focal.
    focal: f64,
    /// The scale after stage 1 alone (bodies and α on the initial cameras).
    scale_stage1: f64,
    te_init: f64,
    te_final: f64,
    /// (percentile, init / true, final / true, body-init mean / true)
    heights: Vec<(f64, f64, f64, f64)>,
    /// Mean over the people of the posed body's size (RMS distance of its 17 COCO keypoints
    /// from their centroid), final / true: below 1 when the fitted poses are more compact.
    posed: f64,
}

/// α after stage 1 alone (translations and betas with α, on the initial cameras; the fast
/// mode's first step).
fn stage1_alpha(
    model: &BodyModel,
    frame: &hsfm::observation::Frame,
    s: &hsfm::solver::cold::ColdSolution,
    prior: ShapePrior,
) -> Result<f64, Error> {
    use hsfm::solver::bodies::{fit_bodies, BodyFitOptions};
    use hsfm::solver::humans::MetricCamera;
    let people = s.people_views(&frame.cameras);
    let (cx, cy) = s.problem.principal_point();
    let cameras: Vec<MetricCamera> = s
        .init
        .world_from_camera
        .iter()
        .zip(&s.scene.focal)
        .map(|(c, &focal)| MetricCamera {
            rotation: c.rotation,
            centre: c.translation,
            focal,
            principal_point: nalgebra::Vector2::new(cx, cy),
        })
        .collect();
    let mut bodies = s.init_bodies.clone();
    let mut alpha = s.init_alpha;
    fit_bodies(
        model,
        &people,
        &mut bodies,
        &cameras,
        &mut alpha,
        &BodyFitOptions {
            shape_prior: prior,
            ..BodyFitOptions::default()
        },
    )?;
    Ok(alpha)
}

/// The data term's curvature along each beta of each person at the solution (central second
/// differences of stage 3's human objective with the prior's own curvature taken off) against
/// the prior's, and along the height direction.
fn curvature(
    model: &BodyModel,
    frame: &hsfm::observation::Frame,
    s: &hsfm::solver::cold::ColdSolution,
    prior: ShapePrior,
) -> Result<(), Error> {
    use hsfm::solver::bodies::{human_objective, BodyFitOptions, BodyParamSet};
    let people = s.people_views(&frame.cameras);
    let cameras = hsfm::solver::joint::cameras_of(&s.problem, &s.scene);
    let options = BodyFitOptions {
        params: BodyParamSet::ALL,
        all_keypoints: true,
        weight: 5.0,
        shape_prior: prior,
        ..BodyFitOptions::default()
    };
    let count: usize = s.bodies.iter().map(|b| b.betas.len()).sum();
    let prior_curv = 2.0 * options.weight / count as f64;
    let f = |b: &[BodyParams]| human_objective(model, &people, b, &cameras, s.alpha, &options);
    let f0 = f(&s.bodies)?;
    let h = 1e-3;
    for k in 0..s.bodies.len() {
        let mut line = String::new();
        for b in 0..s.bodies[k].betas.len() {
            let mut p = s.bodies.to_vec();
            p[k].betas[b] += h;
            let fp = f(&p)?;
            p[k].betas[b] -= 2.0 * h;
            let fm = f(&p)?;
            let c = (fp - 2.0 * f0 + fm) / (h * h) - prior_curv;
            line += &format!(" {:.2}", c / prior_curv);
        }
        // The joint direction: all betas and α scaled together leave projections unchanged
        // only for a uniform scaling; report the data curvature along β_0 with α re-fitted
        // is not done here: only the per-beta ratios.
        eprintln!(
            "person {}: data / prior curvature per beta:{line}",
            s.person_ids[k]
        );
    }
    Ok(())
}

fn main() -> Result<(), Error> {
    let args = parse()?;
    let model = BodyModel::open_body()?;
    let base = SimConfig::preset(&args.preset)?;
    let num_betas = model
        .num_shape_components()
        .min(hsfm::body::DEFAULT_NUM_BETAS);
    let heights = Heights::new(
        &model,
        num_betas,
        base.people.betas_sigma,
        base.people.betas_clip,
    )?;
    eprintln!(
        "heights at percentiles: {}",
        heights
            .percentile
            .iter()
            .map(|(p, h)| format!("{p}: {h:.3} m"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let mut options = ColdOptions {
        mode: args.mode,
        ..ColdOptions::default()
    };
    if let Some(prior) = args.prior {
        options.shape_prior = prior;
    }
    eprintln!(
        "preset {}, mode {}, shape prior {:?}, {}×{}, keypoint σ {:?} px",
        args.preset, args.mode, options.shape_prior, args.size.0, args.size.1, args.sigma_px
    );
    let mut rows = Vec::new();
    for &n in &args.people {
        for seed in args.seeds.clone() {
            let mut config = base.clone();
            config.seconds = 0.0;
            config.images = false;
            config.pointmap_size = PointmapSize::Fixed {
                width: args.size.0,
                height: args.size.1,
            };
            config.people.count = (n, n);
            config.keypoint_noise.sigma_px = args.sigma_px;
            if args.exact_init {
                config.body_init_noise.betas_sigma = 0.0;
            }
            if args.exact_pose {
                // The body initialisations' poses exact (their shapes as drawn).
                config.body_init_noise.joint_sigma_deg = 0.0;
                config.body_init_noise.global_orient_sigma_deg = 0.0;
            }
            if args.clean_pairs {
                // Isolates the people: DUSt3R-like pair poses nearly exact, no warp.
                config.pointmap_noise.pose_rotation_sigma_deg = 0.2;
                config.pointmap_noise.pose_translation_sigma = 0.002;
                config.pointmap_noise.warp_amplitude = 0.0;
            }
            let drawn = Simulation::new(config.clone(), &model, seed)?;
            let wanted = percentiles(n, seed);
            let people: Vec<PersonSpec> = drawn
                .people()
                .iter()
                .zip(&wanted)
                .map(|(p, &pct)| {
                    let betas = heights.set(&model, &p.betas, heights.target(pct))?;
                    Ok(PersonSpec { betas, ..p.clone() })
                })
                .collect::<Result<_, Error>>()?;
            let sim = Simulation::from_parts(
                config,
                &model,
                seed,
                drawn.scene().clone(),
                drawn.cameras().to_vec(),
                people.clone(),
            )?;
            let f = sim.frame(0)?;
            let s = match solve_cold(&model, &f.frame, &options) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("{n} people, seed {seed}: {e}");
                    continue;
                }
            };
            if args.curvature {
                curvature(&model, &f.frame, &s, options.shape_prior)?;
            }
            let truth = &f.truth.camera_from_world;
            let init: Vec<Se3> = s
                .init
                .world_from_camera
                .iter()
                .map(|c| Se3::new(c.rotation, s.init_alpha * c.translation).inverse())
                .collect();
            let fin = s.camera_from_world();
            let alpha1 = stage1_alpha(&model, &f.frame, &s, options.shape_prior)?;
            let stage1: Vec<Se3> = s
                .init
                .world_from_camera
                .iter()
                .map(|c| Se3::new(c.rotation, alpha1 * c.translation).inverse())
                .collect();
            let h = |b: &BodyParams| height(&model, &b.betas);
            let mut person_rows = Vec::new();
            let mut posed = Vec::new();
            let spread17 = |x: &[Vector3<f64>]| {
                let m = x.iter().sum::<Vector3<f64>>() / x.len().max(1) as f64;
                (x.iter().map(|p| (p - m).norm_squared()).sum::<f64>() / x.len().max(1) as f64)
                    .sqrt()
            };
            let coco: Vec<usize> = (0..hsfm::body::COCO17_COUNT).collect();
            for (k, id) in s.person_ids.iter().enumerate() {
                let Some(spec) = people.iter().position(|p| p.person_id == *id) else {
                    continue;
                };
                let true_h = height(&model, &people[spec].betas)?;
                if let Some(truth) = f.truth.person(*id) {
                    let fitted = model.keypoints(&s.bodies[k], &coco)?.positions;
                    posed.push(spread17(&fitted) / spread17(&truth.coco17()));
                }
                // The detections' betas, averaged over the views.
                let inits: Vec<Vec<f32>> = f
                    .frame
                    .cameras
                    .iter()
                    .flat_map(|c| c.people.iter())
                    .filter(|p| p.person_id == *id)
                    .filter_map(|p| p.body_init.as_ref().map(|b| b.betas.clone()))
                    .collect();
                let mean: Vec<f64> = (0..num_betas)
                    .map(|j| {
                        inits.iter().map(|b| b[j] as f64).sum::<f64>() / inits.len().max(1) as f64
                    })
                    .collect();
                person_rows.push((
                    wanted[spec],
                    h(&s.init_bodies[k])? / true_h,
                    h(&s.bodies[k])? / true_h,
                    height(&model, &mean)? / true_h,
                ));
            }
            let row = Row {
                people: n,
                seed,
                scale_init: scale(&init, truth)?,
                scale_final: scale(&fin, truth)?,
                scale_stage1: scale(&stage1, truth)?,
                spread_final: spread(&fin, truth),
                focal: s
                    .scene
                    .focal
                    .iter()
                    .zip(sim.cameras())
                    .map(|(f, c)| f / c.pointmap_intrinsics().focal)
                    .sum::<f64>()
                    / s.scene.focal.len().max(1) as f64,
                te_init: te(&centres(&init), &centres(truth))?,
                te_final: te(&centres(&fin), &centres(truth))?,
                heights: person_rows,
                posed: posed.iter().sum::<f64>() / posed.len().max(1) as f64,
            };
            if args.per_scene {
                println!(
                    "{n} people seed {seed}: scale init {:.4} final {:.4} (spread {:.4}), TE init {:.3} final {:.3} m, α {:.3} → {:.3}, posed size {:.4}; heights (pct: init, final, hmr-mean) {}",
                    row.scale_init,
                    row.scale_final,
                    row.spread_final,
                    row.te_init,
                    row.te_final,
                    s.init_alpha,
                    s.alpha,
                    row.posed,
                    row.heights
                        .iter()
                        .map(|(p, i, f, m)| format!("{p:.0}: {i:.3} {f:.3} {m:.3}"))
                        .collect::<Vec<_>>()
                        .join("; ")
                );
            }
            rows.push(row);
        }
    }
    let stats = |v: &[f64]| -> (f64, f64) {
        let mean = v.iter().sum::<f64>() / v.len().max(1) as f64;
        let worst = v.iter().cloned().fold(0.0, f64::max);
        (mean, worst)
    };
    println!("\n| people | scenes | mean |1−s| final | worst | mean s final | mean |1−spread| final | mean |1−s| init | mean s stage 1 | TE init | TE final | TE worse than init | mean focal ratio | posed size final/true |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut groups: Vec<Option<usize>> = args.people.iter().map(|&n| Some(n)).collect();
    groups.push(None);
    for g in groups {
        let sel: Vec<&Row> = rows
            .iter()
            .filter(|r| g.is_none_or(|n| r.people == n))
            .collect();
        let ef: Vec<f64> = sel.iter().map(|r| (1.0 - r.scale_final).abs()).collect();
        let ei: Vec<f64> = sel.iter().map(|r| (1.0 - r.scale_init).abs()).collect();
        let (mf, wf) = stats(&ef);
        let (mi, _) = stats(&ei);
        let msp = sel
            .iter()
            .map(|r| (1.0 - r.spread_final).abs())
            .sum::<f64>()
            / sel.len().max(1) as f64;
        let ms = sel.iter().map(|r| r.scale_final).sum::<f64>() / sel.len().max(1) as f64;
        let ti = sel.iter().map(|r| r.te_init).sum::<f64>() / sel.len().max(1) as f64;
        let tf = sel.iter().map(|r| r.te_final).sum::<f64>() / sel.len().max(1) as f64;
        let focal = sel.iter().map(|r| r.focal).sum::<f64>() / sel.len().max(1) as f64;
        let worse = sel.iter().filter(|r| r.te_final > r.te_init).count();
        let posed = sel.iter().map(|r| r.posed).sum::<f64>() / sel.len().max(1) as f64;
        println!(
            "| {} | {} | {:.2} % | {:.2} % | {:.4} | {:.2} % | {:.2} % | {:.4} | {ti:.3} m | {tf:.3} m | {worse} | {focal:.4} | {posed:.4} |",
            g.map_or("all".to_string(), |n| n.to_string()),
            sel.len(),
            100.0 * mf,
            100.0 * wf,
            ms,
            100.0 * msp,
            100.0 * mi,
            sel.iter().map(|r| r.scale_stage1).sum::<f64>() / sel.len().max(1) as f64,
        );
    }
    println!("\n| height pct | persons | height final/true mean | worst |1−r| | init/true mean | HMR mean/true | scale err (1 person) mean |");
    println!("|---|---|---|---|---|---|---|");
    for pct in [5.0, 27.5, 50.0, 72.5, 95.0] {
        let hs: Vec<(f64, f64, f64)> = rows
            .iter()
            .flat_map(|r| r.heights.iter())
            .filter(|h| (h.0 - pct).abs() < 1e-9)
            .map(|h| (h.1, h.2, h.3))
            .collect();
        if hs.is_empty() {
            continue;
        }
        let m = |f: fn(&(f64, f64, f64)) -> f64| hs.iter().map(f).sum::<f64>() / hs.len() as f64;
        let worst = hs.iter().map(|h| (1.0 - h.1).abs()).fold(0.0, f64::max);
        let single: Vec<f64> = rows
            .iter()
            .filter(|r| {
                r.people == 1 && (r.heights.first().map_or(-1.0, |h| h.0) - pct).abs() < 1e-9
            })
            .map(|r| (1.0 - r.scale_final).abs())
            .collect();
        println!(
            "| {pct} | {} | {:.4} | {:.2} % | {:.4} | {:.4} | {} |",
            hs.len(),
            m(|h| h.1),
            100.0 * worst,
            m(|h| h.0),
            m(|h| h.2),
            if single.is_empty() {
                "-".to_string()
            } else {
                format!("{:.2} %", 100.0 * stats(&single).0)
            }
        );
    }
    Ok(())
}
