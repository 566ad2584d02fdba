//! A cold HSfM solve of one simulated rig4 timestamp with the fast solver: every stage lowers
//! its objective, and the people end up closer to the truth than the world initialisation put
//! them (W-MPJPE), with cameras at least as good as the scene alone.

use hsfm::body::{BodyModel, COCO17_COUNT};
use hsfm::metrics::{EvalFrame, MetricsConfig, MetricsReport};
use hsfm::sim::{PointmapSize, SimConfig, Simulation};
use hsfm::solver::cold::{solve_cold, ColdOptions};

#[test]
fn cold_solve_improves_on_the_world_initialisation() {
    let body = BodyModel::open_body().unwrap();
    let mut config = SimConfig::preset("rig4").unwrap();
    config.seconds = 0.0;
    config.images = false;
    config.pointmap_size = PointmapSize::Fixed {
        width: 256,
        height: 144,
    };
    let frame = Simulation::new(config, &body, 0).unwrap().frame(0).unwrap();
    let solution = solve_cold(&body, &frame.frame, &ColdOptions::default()).unwrap();
    let coco: Vec<usize> = (0..COCO17_COUNT).collect();
    let joints = |bodies: &[hsfm::body::BodyParams]| -> Vec<Vec<nalgebra::Vector3<f64>>> {
        bodies
            .iter()
            .map(|p| body.keypoints(p, &coco).unwrap().positions)
            .collect()
    };
    let truth_joints: Vec<_> = solution
        .person_ids
        .iter()
        .map(|id| frame.truth.person(*id).unwrap().coco17())
        .collect();
    let cams = solution.camera_from_world();
    let init_cams: Vec<_> = solution
        .init
        .world_from_camera
        .iter()
        .map(|c| {
            hsfm::geometry::Se3::new(c.rotation, solution.init_alpha * c.translation).inverse()
        })
        .collect();
    let evaluate = |cams: &[hsfm::geometry::Se3], j: &[Vec<nalgebra::Vector3<f64>>]| {
        let f = EvalFrame {
            pred_camera_from_world: cams,
            true_camera_from_world: &frame.truth.camera_from_world,
            pred_joints: j,
            true_joints: &truth_joints,
        };
        MetricsReport::evaluate(&[f], &MetricsConfig::default()).unwrap()
    };
    let before = evaluate(&init_cams, &joints(&solution.init_bodies));
    let after = evaluate(&cams, &joints(&solution.bodies));
    eprintln!(
        "world init:\n{before}\nafter stages 1–3 (α {:.3} → {:.3}):\n{after}",
        solution.init_alpha, solution.alpha
    );
    eprintln!(
        "stage 1 {:?}\nstage 2 {:?}\nstage 3 {:?}",
        solution.stage1, solution.stage2.objective_history, solution.stage3.objective_history
    );
    for h in [
        &solution.stage2.objective_history,
        &solution.stage3.objective_history,
    ] {
        assert!(h.last().unwrap() < &h[0], "{h:?}");
    }
    assert!(solution.stage1.final_cost < solution.stage1.initial_cost);
    let (w0, w1) = (before.w_mpjpe_m.unwrap(), after.w_mpjpe_m.unwrap());
    assert!(w1 < w0, "W-MPJPE {w0} → {w1}");
    assert!(after.rra[0].unwrap() >= 0.95);
}

#[test]
fn a_warm_keypoints_only_timestamp_follows_the_people() {
    let body = BodyModel::open_body().unwrap();
    let mut config = SimConfig::preset("rig4").unwrap();
    config.fps = 10.0;
    config.seconds = 0.25;
    config.pointmap_every_s = 0.0;
    config.images = false;
    config.pointmap_size = PointmapSize::Fixed {
        width: 256,
        height: 144,
    };
    let sim = Simulation::new(config, &body, 3).unwrap();
    let first = sim.frame(0).unwrap();
    let next = sim.frame(1).unwrap();
    assert!(next.frame.pointmaps.is_empty());
    let cold = solve_cold(&body, &first.frame, &ColdOptions::default()).unwrap();
    let warm =
        hsfm::solver::warm::solve_keypoints_only(&body, &next.frame, &cold, &cold.bodies).unwrap();
    assert_eq!(warm.person_ids, cold.person_ids);
    assert!(
        warm.report.final_cost < warm.report.initial_cost,
        "{:?}",
        warm.report
    );
    // W-MPJPE at frame 1 (warm) is close to the cold solve's at frame 0.
    let coco: Vec<usize> = (0..COCO17_COUNT).collect();
    let w_mpjpe = |bodies: &[hsfm::body::BodyParams], truth: &hsfm::sim::FrameTruth| {
        let pred: Vec<_> = bodies
            .iter()
            .map(|p| body.keypoints(p, &coco).unwrap().positions)
            .collect();
        let true_joints: Vec<_> = warm
            .person_ids
            .iter()
            .map(|id| truth.person(*id).unwrap().coco17())
            .collect();
        let e = hsfm::metrics::w_mpjpe_errors(
            &cold.camera_from_world(),
            &truth.camera_from_world,
            &pred,
            &true_joints,
        )
        .unwrap();
        e.iter().sum::<f64>() / e.len() as f64
    };
    let (w0, w1) = (
        w_mpjpe(&cold.bodies, &first.truth),
        w_mpjpe(&warm.bodies, &next.truth),
    );
    eprintln!("W-MPJPE cold {w0:.4} m, warm {w1:.4} m");
    assert!(w1 < w0 + 0.05, "warm {w1} vs cold {w0}");
    // Without the warm solve (last bodies as they were) the error is larger: the people moved.
    let stale = w_mpjpe(&cold.bodies, &next.truth);
    assert!(w1 <= stale + 1e-9, "warm {w1} vs stale {stale}");
}
