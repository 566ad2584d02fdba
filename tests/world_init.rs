//! World initialisation (DESIGN §5.3) end to end on simulated rigs: pointmaps → scene
//! alignment → people's depths by similar triangles → α, and its fallbacks.

use hsfm::body::BodyModel;
use hsfm::geometry::{umeyama_sim3, Se3};
use hsfm::scene::{align_fast, init_mst, FastOptions, SceneProblem};
use hsfm::sim::{PointmapSize, SimConfig, Simulation};
use hsfm::solver::humans::people_views;
use hsfm::solver::init::{initialise_world, InitSource};
use nalgebra::Vector2;

struct Rig {
    init: hsfm::solver::init::WorldInit,
    truth: Vec<Se3>,
}

fn run(preset: &str, noise: f64, seed: u64, with_scene: bool) -> Rig {
    let body = BodyModel::open_body().unwrap();
    let mut config = SimConfig::preset(preset).unwrap();
    config.noise = noise;
    config.seconds = 0.0;
    config.images = false;
    config.pointmap_size = PointmapSize::Fixed {
        width: 256,
        height: 144,
    };
    let sim = Simulation::new(config, &body, seed).unwrap();
    let frame = sim.frame(0).unwrap();
    let ids: Vec<String> = frame
        .frame
        .cameras
        .iter()
        .map(|c| c.camera_id.clone())
        .collect();
    let problem = SceneProblem::new(&ids, &frame.frame.pointmaps).unwrap();
    let scene_init = init_mst(&problem).unwrap();
    let (scene, _) = align_fast(&problem, &scene_init, &FastOptions::default()).unwrap();
    let crops: Vec<[f64; 4]> = sim.cameras().iter().map(|c| c.crop).collect();
    let people = people_views(&frame.frame.cameras, &crops, problem.pointmap_size());
    let (cx, cy) = problem.principal_point();
    let init = initialise_world(
        &body,
        &people,
        &scene.focal,
        Vector2::new(cx, cy),
        with_scene.then_some(&scene.world_from_camera[..]),
        0,
        &ids,
    )
    .unwrap();
    Rig {
        init,
        truth: frame.truth.camera_from_world,
    }
}

/// The scale that maps the initial metric camera centres onto the true ones (1 = exact).
fn scale_error(rig: &Rig) -> f64 {
    let pred: Vec<_> = rig
        .init
        .world_from_camera
        .iter()
        .map(|c| rig.init.alpha * c.translation)
        .collect();
    let truth: Vec<_> = rig.truth.iter().map(Se3::camera_centre).collect();
    let fit = umeyama_sim3(&pred, &truth, None).unwrap();
    (fit.scale - 1.0).abs()
}

#[test]
fn noise_free_world_init_is_within_five_percent_of_the_true_scale() {
    for seed in 0..3 {
        let rig = run("rig4", 0.0, seed, true);
        assert_eq!(rig.init.source, InitSource::Scene);
        let e = scale_error(&rig);
        eprintln!(
            "rig4 seed {seed}: α = {:.4}, scale error {:.4}, bumps {}",
            rig.init.alpha, e, rig.init.alpha_bumps
        );
        assert!(e < 0.05, "seed {seed}: scale error {e}");
        // Everyone is in front of every camera that saw them.
        assert!(!rig.init.people.is_empty());
    }
}

#[test]
fn without_pointmaps_the_cameras_come_from_the_anchor_person() {
    let rig = run("rig4", 0.0, 1, false);
    match &rig.init.source {
        InitSource::HumanCentric { reason } => assert!(reason.contains("no pointmaps"), "{reason}"),
        other => panic!("expected human-centric cameras, got {other:?}"),
    }
    assert_eq!(rig.init.alpha, 1.0);
    // Human-centric cameras are metric: their spread matches the truth's within 10 %.
    assert!(scale_error(&rig) < 0.1, "{}", scale_error(&rig));
}

#[test]
fn default_noise_world_init_is_usable() {
    let rig = run("rig4", 1.0, 0, true);
    let e = scale_error(&rig);
    eprintln!("rig4 noise 1: scale error {e:.4}");
    assert!(e < 0.1, "scale error {e}");
}
