//! Scene-only vs HSfM ablations under pointmap pose errors of several sizes (rig4, fast mode;
//! "free": the joint stages moving the focals, `JointFocals::Free`): how realistic the
//! simulator's DUSt3R errors must be for the paper's trends to show.
//! `cargo run --release --example calibrate -- ROT_DEG TRANS_SHARE WARP SEEDS [JOINT_BIAS_M [REF]]`
//! (REF = 1 adds the reference mode by the release's schedule; REF = N > 1 runs its Adam for N
//! iterations instead). Pointmaps are 256×144 unless
//! `HSFM_CALIBRATE_FULL` is set (the preset's 512×288).
use hsfm::body::{BodyModel, COCO17_COUNT};
use hsfm::geometry::Se3;
use hsfm::metrics::{EvalFrame, MetricsConfig, MetricsReport};
use hsfm::sim::{PointmapSize, SimConfig, Simulation};
use hsfm::solver::cold::{solve_cold_with_options, Ablation, ColdOptions};
use hsfm::solver::joint::JointFocals;
use hsfm::solver::SolverMode;
use nalgebra::Vector3;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let (rot, trans, warp, seeds) = (args[0], args[1], args[2], args[3] as u64);
    let joint_bias = args.get(4).copied().unwrap_or(0.0);
    let reference = args.get(5).copied().unwrap_or(0.0);
    let with_reference = reference > 0.0;
    let reference_iterations = (reference > 1.0).then_some(reference as usize);
    let body = BodyModel::open_body()?;
    let coco: Vec<usize> = (0..COCO17_COUNT).collect();
    let names = ["init", "M1", "M2", "full", "free", "ref"];
    let methods = if with_reference { 6 } else { 5 };
    let mut cams: Vec<Vec<Vec<Se3>>> = vec![Vec::new(); 6];
    let mut joints: Vec<Vec<Vec<Vec<Vector3<f64>>>>> = vec![Vec::new(); 6];
    let (mut tc, mut tj) = (Vec::new(), Vec::new());
    // Final objectives (5·L_Humans + L_Places) of the fast full solve and the reference.
    let (mut objective_fast, mut objective_reference) = (Vec::new(), Vec::new());
    for seed in 0..seeds {
        let mut config = SimConfig::preset("rig4")?;
        if std::env::var("HSFM_CALIBRATE_FULL").is_err() {
            config.pointmap_size = PointmapSize::Fixed {
                width: 256,
                height: 144,
            };
        }
        config.pointmap_noise.pose_rotation_sigma_deg = rot;
        config.pointmap_noise.pose_translation_sigma = trans;
        config.pointmap_noise.warp_amplitude = warp;
        config.keypoint_noise.joint_bias_m = joint_bias;
        config.images = false;
        config.seconds = 0.1;
        let sim = Simulation::new(config, &body, seed)?;
        let f = sim.frame(0)?;
        let mut push = |k: usize,
                        c: Vec<Se3>,
                        b: &[hsfm::body::BodyParams]|
         -> Result<(), Box<dyn std::error::Error>> {
            cams[k].push(c);
            joints[k].push(
                b.iter()
                    .map(|p| body.keypoints(p, &coco).map(|x| x.positions))
                    .collect::<Result<_, _>>()?,
            );
            Ok(())
        };
        for (k, ab, mode, focals) in [
            (1, Ablation::Detached, SolverMode::Fast, JointFocals::Held),
            (2, Ablation::NoPlaces, SolverMode::Fast, JointFocals::Held),
            (3, Ablation::Full, SolverMode::Fast, JointFocals::Held),
            (4, Ablation::Full, SolverMode::Fast, JointFocals::Free),
            (5, Ablation::Full, SolverMode::Reference, JointFocals::Held),
        ] {
            if k >= methods {
                continue;
            }
            let s = solve_cold_with_options(
                &body,
                &f.frame,
                &ColdOptions {
                    ablation: ab,
                    mode,
                    reference_iterations,
                    focals,
                    ..ColdOptions::default()
                },
            )?;
            if k == 3 {
                let init: Vec<Se3> = s
                    .init
                    .world_from_camera
                    .iter()
                    .map(|c| Se3::new(c.rotation, s.init_alpha * c.translation).inverse())
                    .collect();
                push(0, init, &s.init_bodies)?;
                tc.push(f.truth.camera_from_world.clone());
                tj.push(
                    s.person_ids
                        .iter()
                        .filter_map(|id| f.truth.person(*id).map(|p| p.coco17()))
                        .collect::<Vec<_>>(),
                );
            }
            match k {
                3 => objective_fast.push(s.final_objective),
                5 => objective_reference.push(s.final_objective),
                _ => {}
            }
            push(k, s.camera_from_world(), &s.bodies)?;
        }
    }
    println!("rot {rot}° trans {trans} warp {warp}, {seeds} seeds");
    if with_reference {
        let mut ratios: Vec<f64> = objective_reference
            .iter()
            .zip(&objective_fast)
            .map(|(r, f)| r / f)
            .collect();
        ratios.sort_by(f64::total_cmp);
        println!(
            "final objective, reference / fast: median {:.3} ({})",
            ratios[ratios.len() / 2],
            reference_iterations.map_or("the release's schedule".into(), |n| format!(
                "{n} Adam iterations"
            ))
        );
    }
    println!(
        "{:<6} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8}",
        "", "W-MPJPE", "PA", "TE", "s-TE", "AE", "RRA@10"
    );
    for k in 0..methods {
        let frames: Vec<EvalFrame> = (0..tc.len())
            .map(|i| EvalFrame {
                pred_camera_from_world: &cams[k][i],
                true_camera_from_world: &tc[i],
                pred_joints: &joints[k][i],
                true_joints: &tj[i],
            })
            .collect();
        let r = MetricsReport::evaluate(&frames, &MetricsConfig::default())?;
        let f = |x: Option<f64>| x.map_or(f64::NAN, |v| v);
        println!(
            "{:<6} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.2} {:>8.3}",
            names[k],
            f(r.w_mpjpe_m),
            f(r.pa_mpjpe_m),
            f(r.te_m),
            f(r.s_te_m),
            f(r.ae_deg),
            f(r.rra[0])
        );
    }
    Ok(())
}
