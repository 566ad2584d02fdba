//! The robust kernel on L_Humans ([`HumanKernel`]) in whole solves: `Squared` is the release's
//! solve to the bit, Geman–McClure survives confident gross keypoint outliers that pull the
//! squared solve's people away, and every fast-mode LM lowers the robust objective it
//! accepts its steps on.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail by panicking"
)]

use hsfm::body::{BodyModel, BodyParams, BODY_AND_FEET_COUNT, COCO17_COUNT};
use hsfm::metrics::{MetricsConfig, MetricsReport, ScoredFrame};
use hsfm::observation::Frame;
use hsfm::sim::{PointmapSize, SimConfig, SimFrame, Simulation};
use hsfm::solver::bodies::{fit_bodies, human_objective, BodyFitOptions, BodyParamSet};
use hsfm::solver::cold::{solve_cold, ColdOptions, ColdSolution};
use hsfm::solver::humans::HumanKernel;
use hsfm::solver::joint::cameras_of;
use hsfm::solver::sequence::{SequenceOptions, SequenceSolver, SolveKind};
use hsfm::solver::{SolverError, SolverMode};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// The kernel the outlier tests use (and the one `examples/robust_kernel` recommends).
const ROBUST: HumanKernel = HumanKernel::GemanMcClure { scale: 0.1 };

fn rig4_timestamp(model: &BodyModel, seed: u64) -> SimFrame {
    let mut config = SimConfig::preset("rig4").unwrap();
    config.seconds = 0.0;
    config.images = false;
    config.pointmap_size = PointmapSize::Fixed {
        width: 64,
        height: 36,
    };
    Simulation::new(config, model, seed)
        .unwrap()
        .frame(0)
        .unwrap()
}

/// Moves `share` of every detection's confident body and foot keypoints by `distance` box
/// heights in a random direction, with confidence 0.95: gross errors the detector is sure of.
fn inject_outliers(frame: &mut Frame, share: f64, distance: f64, seed: u64) -> usize {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut moved = 0;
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
                moved += 1;
            }
        }
    }
    moved
}

fn solve(model: &BodyModel, frame: &Frame, options: ColdOptions) -> ColdSolution {
    solve_cold(model, frame, &options).unwrap()
}

fn w_mpjpe(model: &BodyModel, f: &SimFrame, s: &ColdSolution) -> f64 {
    let coco: Vec<usize> = (0..COCO17_COUNT).collect();
    let frame = ScoredFrame {
        pred_camera_from_world: s.camera_from_world(),
        true_camera_from_world: f.truth.camera_from_world.clone(),
        pred_joints: s
            .bodies
            .iter()
            .map(|p| model.keypoints(p, &coco).unwrap().positions)
            .collect(),
        true_joints: s
            .person_ids
            .iter()
            .map(|id| f.truth.person(*id).unwrap().coco17())
            .collect(),
    };
    MetricsReport::evaluate_scored([&frame], &MetricsConfig::default())
        .unwrap()
        .w_mpjpe_m
        .unwrap()
}

fn body_bits(b: &BodyParams) -> Vec<u64> {
    b.transl
        .iter()
        .chain(b.betas.iter())
        .chain(b.pose.iter().flat_map(|p| p.iter()))
        .map(|x| x.to_bits())
        .collect()
}

/// Everything a solve decides, as bits.
fn solution_bits(s: &ColdSolution) -> Vec<u64> {
    let mut bits = vec![
        s.alpha.to_bits(),
        s.final_objective.to_bits(),
        s.final_places.to_bits(),
        s.iterations as u64,
    ];
    bits.extend(s.bodies.iter().flat_map(body_bits));
    bits.extend(s.scene.focal.iter().map(|f| f.to_bits()));
    for c in &s.scene.world_from_camera {
        bits.extend(c.translation.iter().map(|x| x.to_bits()));
        bits.extend(c.rotation.log().iter().map(|x| x.to_bits()));
    }
    bits.extend(s.scene.depth.iter().flatten().map(|d| d.to_bits()));
    bits.extend(s.stage3.objective_history.iter().map(|x| x.to_bits()));
    bits
}

/// The default options and an explicit `Squared` give the same solve to the bit, in both modes
/// (the release's objective: `Squared` runs the code path from before the kernel existed,
/// without as much as a multiplication by 1), and a robust kernel changes it.
#[test]
fn squared_is_the_default_to_the_bit() {
    let model = BodyModel::open_body().unwrap();
    let f = rig4_timestamp(&model, 0);
    for mode in [SolverMode::Fast, SolverMode::Reference] {
        let base = ColdOptions {
            mode,
            reference_iterations: Some(20),
            ..ColdOptions::default()
        };
        assert_eq!(base.human_kernel, HumanKernel::Squared);
        let default = solve(&model, &f.frame, base);
        let explicit = solve(
            &model,
            &f.frame,
            ColdOptions {
                human_kernel: HumanKernel::Squared,
                ..base
            },
        );
        assert_eq!(
            solution_bits(&default),
            solution_bits(&explicit),
            "{mode:?}"
        );
        assert_eq!(default.human_kernel, HumanKernel::Squared);
        let robust = solve(
            &model,
            &f.frame,
            ColdOptions {
                human_kernel: ROBUST,
                ..base
            },
        );
        assert_ne!(solution_bits(&default), solution_bits(&robust), "{mode:?}");
        assert_eq!(robust.human_kernel, ROBUST);
    }
}

/// 15 % of the confident body and foot keypoints moved by 30 % of the box height with
/// confidence 0.95: the squared solve's W-MPJPE grows several-fold, Geman–McClure's stays near
/// the clean solve's, on every seed. Measured (64×36, seeds 0–3): squared 0.35–0.51 m,
/// Geman–McClure 0.1 0.043–0.094 m (ratio 0.11–0.23 per seed, 0.16 on the mean).
#[test]
fn geman_mcclure_survives_confident_outliers() {
    let model = BodyModel::open_body().unwrap();
    let (mut squared_sum, mut robust_sum) = (0.0, 0.0);
    for seed in 0..4 {
        let mut f = rig4_timestamp(&model, seed);
        let moved = inject_outliers(&mut f.frame, 0.15, 0.3, 1000 + seed);
        assert!(moved > 20, "seed {seed}: {moved} outliers");
        let squared = w_mpjpe(&model, &f, &solve(&model, &f.frame, ColdOptions::default()));
        let robust = w_mpjpe(
            &model,
            &f,
            &solve(
                &model,
                &f.frame,
                ColdOptions {
                    human_kernel: ROBUST,
                    ..ColdOptions::default()
                },
            ),
        );
        eprintln!("seed {seed}: W-MPJPE squared {squared:.4}, {ROBUST} {robust:.4} m");
        assert!(
            robust < 0.6 * squared,
            "seed {seed}: {ROBUST} {robust} vs squared {squared}"
        );
        squared_sum += squared;
        robust_sum += robust;
    }
    assert!(
        robust_sum < 0.4 * squared_sum,
        "mean W-MPJPE {ROBUST} {} vs squared {}",
        robust_sum / 4.0,
        squared_sum / 4.0
    );
}

/// The fast mode's LM accepts a step only when it lowers the robust objective, so the
/// objective falls with every iteration: stage 1's fit run for 1, 2, … iterations from the
/// same start reports the robust objective at its result, never higher than with one
/// iteration fewer; the joint stages' histories fall sweep by sweep.
#[test]
fn the_fast_lm_lowers_the_robust_objective_monotonically() -> Result<(), SolverError> {
    let model = BodyModel::open_body()?;
    let mut f = rig4_timestamp(&model, 1);
    inject_outliers(&mut f.frame, 0.15, 0.3, 1001);
    for kernel in [ROBUST, HumanKernel::Huber { scale: 0.05 }] {
        let options = ColdOptions {
            human_kernel: kernel,
            ..ColdOptions::default()
        };
        let solved = solve_cold(&model, &f.frame, &options)?;
        // Stage 3's last two entries are its full-resolution sweep's, an objective over
        // other pixels than the coarse sweeps' before it.
        let stage3 = &solved.stage3.objective_history;
        assert!(stage3.len() >= 4, "{kernel}: {stage3:?}");
        let (coarse, full) = stage3.split_at(stage3.len() - 2);
        for (stage, history) in [
            ("2", solved.stage2.objective_history.as_slice()),
            ("3, coarse", coarse),
            ("3, full resolution", full),
        ] {
            assert!(history.len() >= 2, "{kernel} stage {stage}: {history:?}");
            for w in history.windows(2) {
                assert!(w[1] <= w[0], "{kernel} stage {stage}: {history:?}");
            }
        }
        // Stage 1 again from the world initialisation, on the solved cameras.
        let people = solved.people_views(&f.frame.cameras);
        let cameras = cameras_of(&solved.problem, &solved.scene);
        let fit = |iterations: usize| -> Result<(f64, Vec<BodyParams>), SolverError> {
            let mut bodies = solved.init_bodies.clone();
            let mut alpha = solved.init_alpha;
            let options = BodyFitOptions {
                params: BodyParamSet::ALL,
                all_keypoints: true,
                max_iterations: iterations,
                kernel,
                ..BodyFitOptions::default()
            };
            let report = fit_bodies(&model, &people, &mut bodies, &cameras, &mut alpha, &options)?;
            let measured = human_objective(&model, &people, &bodies, &cameras, alpha, &options)?;
            assert!(
                (report.final_cost - measured).abs() <= 1e-12 * measured,
                "{kernel}: reported {} vs robust objective {measured}",
                report.final_cost
            );
            let squared = human_objective(
                &model,
                &people,
                &bodies,
                &cameras,
                alpha,
                &BodyFitOptions {
                    kernel: HumanKernel::Squared,
                    ..options
                },
            )?;
            assert!(measured < squared, "{kernel}: ρ(s) < s with outliers");
            Ok((report.final_cost, bodies))
        };
        let mut previous = f64::INFINITY;
        let mut moved = false;
        for iterations in 0..8 {
            let (cost, bodies) = fit(iterations)?;
            assert!(
                cost <= previous,
                "{kernel}: {iterations} iterations end at {cost}, {} at {previous}",
                iterations.saturating_sub(1)
            );
            moved |= cost < previous && iterations > 0 && bodies != solved.init_bodies;
            previous = cost;
        }
        assert!(moved, "{kernel}: the fit never moved");
    }
    Ok(())
}

/// A sequence solves every timestamp with its cold options' kernel: the warm joint and
/// keypoints-only solves keep the one the cold solve used, and a bad scale is an error, not
/// a panic or a NaN solve.
#[test]
fn a_sequence_keeps_its_kernel_and_bad_scales_are_refused() {
    let model = BodyModel::open_body().unwrap();
    let mut config = SimConfig::preset("rig4").unwrap();
    config.pointmap_size = PointmapSize::Fixed {
        width: 64,
        height: 36,
    };
    config.seconds = 0.6;
    config.fps = 10.0;
    config.pointmap_every_s = 0.5;
    config.images = false;
    let sim = Simulation::new(config, &model, 0).unwrap();
    let options = SequenceOptions {
        cold: ColdOptions {
            human_kernel: ROBUST,
            ..ColdOptions::default()
        },
        ..SequenceOptions::default()
    };
    let mut solver = SequenceSolver::new(&model, options);
    let mut kinds = Vec::new();
    for k in 0..sim.num_frames() {
        let s = solver.solve(&sim.frame(k).unwrap().frame).unwrap();
        kinds.push(s.kind);
        assert_eq!(
            solver.last_full().map(|f| f.human_kernel),
            Some(ROBUST),
            "frame {k} ({:?}, fallback {:?})",
            s.kind,
            s.fallback
        );
    }
    assert!(kinds.contains(&SolveKind::KeypointsOnly), "{kinds:?}");
    assert!(kinds.contains(&SolveKind::Full), "{kinds:?}");
    let f = rig4_timestamp(&model, 0);
    for bad in [0.0, -0.1, f64::NAN, f64::INFINITY] {
        for kernel in [
            HumanKernel::GemanMcClure { scale: bad },
            HumanKernel::Huber { scale: bad },
        ] {
            let e = solve_cold(
                &model,
                &f.frame,
                &ColdOptions {
                    human_kernel: kernel,
                    ..ColdOptions::default()
                },
            )
            .err();
            assert!(
                matches!(e, Some(SolverError::InvalidOptions(_))),
                "{kernel}: {e:?}"
            );
        }
    }
}
