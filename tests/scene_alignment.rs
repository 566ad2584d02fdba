//! The scene global alignment on simulated rigs: camera accuracy from near-consistent pairs, and the
//! fast solver reaching the reference's objective (small pointmaps here; `hsfm bench scene`
//! measures the full 512×288 problem).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail by panicking"
)]

use hsfm::body::BodyModel;
use hsfm::metrics::{EvalFrame, MetricsConfig, MetricsReport};
use hsfm::scene::{
    align_fast, align_reference, init_mst, FastOptions, ReferenceOptions, SceneProblem,
};
use hsfm::sim::{PointmapSize, SimConfig, Simulation};

fn problem(
    seed: u64,
    width: u32,
    height: u32,
    noise: f64,
) -> (SceneProblem, Vec<hsfm::geometry::Se3>) {
    let body = BodyModel::open_body().unwrap();
    let mut config = SimConfig::preset("rig4").unwrap();
    config.noise = noise;
    // Near-consistent pairs (the default carries DUSt3R-level pair-pose errors of 10°, which no
    // alignment can undo; the joint HSfM problem is what corrects them): the alignment itself
    // must then recover the cameras.
    config.pointmap_noise.pose_rotation_sigma_deg = 0.5;
    config.pointmap_noise.pose_translation_sigma = 0.01;
    config.pointmap_noise.warp_amplitude = 0.02;
    config.seconds = 0.0;
    config.images = false;
    config.pointmap_size = PointmapSize::Fixed { width, height };
    let frame = Simulation::new(config, &body, seed)
        .unwrap()
        .frame(0)
        .unwrap();
    let ids: Vec<String> = frame
        .frame
        .cameras
        .iter()
        .map(|c| c.camera_id.clone())
        .collect();
    (
        SceneProblem::new(&ids, &frame.frame.pointmaps).unwrap(),
        frame.truth.camera_from_world,
    )
}

#[test]
fn rig4_cameras_are_recovered_from_consistent_pairs() {
    for seed in 0..3 {
        let (problem, truth) = problem(seed, 256, 144, 1.0);
        let init = init_mst(&problem).unwrap();
        let (state, _) = align_fast(&problem, &init, &FastOptions::default()).unwrap();
        let pred = SceneProblem::camera_from_world(&state);
        let frame = EvalFrame {
            pred_camera_from_world: &pred,
            true_camera_from_world: &truth,
            pred_joints: &[],
            true_joints: &[],
        };
        let m = MetricsReport::evaluate(&[frame], &MetricsConfig::default()).unwrap();
        let (rra, scca) = (m.rra[0].unwrap(), m.s_cca[0].unwrap());
        assert!(
            rra >= 0.95 && scca >= 0.9,
            "seed {seed}: RRA@10 {rra}, s-CCA@10 {scca}\n{m}"
        );
    }
}

#[test]
fn fast_reaches_the_reference_objective() {
    let (problem, _) = problem(0, 96, 54, 1.0);
    let init = init_mst(&problem).unwrap();
    let (reference, _) = align_reference(&problem, &init, &ReferenceOptions::default());
    let (fast, _) = align_fast(&problem, &init, &FastOptions::default()).unwrap();
    let (r, f) = (problem.objective(&reference), problem.objective(&fast));
    eprintln!("reference {r:.6}, fast {f:.6}, ratio {:.5}", f / r);
    assert!(f <= 1.005 * r, "fast {f} vs reference {r}");
    assert!(
        problem.objective(&init) > r,
        "the reference did not improve on the initialisation"
    );
}
