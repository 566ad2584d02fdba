//! World initialisation (DESIGN §5.3) end to end on simulated rigs: pointmaps → scene
//! alignment → people's depths by similar triangles → α, and its fallbacks.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail by panicking"
)]

use hsfm::body::BodyModel;
use hsfm::geometry::{umeyama_sim3, Se3};
use hsfm::scene::{align_fast, init_mst, FastOptions, SceneProblem};
use hsfm::sim::{PointmapSize, SimConfig, Simulation};
use hsfm::solver::humans::people_views;
use hsfm::solver::init::{
    initialise_world, initialise_world_with, AlphaInit, InitRecipe, InitSource, WorldInit,
};
use nalgebra::Vector2;

struct Rig {
    init: hsfm::solver::init::WorldInit,
    truth: Vec<Se3>,
    inputs: Inputs,
}

fn run(preset: &str, noise: f64, seed: u64, with_scene: bool) -> Rig {
    let (inputs, truth) = simulated(preset, noise, seed);
    let init = initialise_world(
        &inputs.body,
        &inputs.people,
        &inputs.focals,
        inputs.principal_point,
        with_scene.then_some(&inputs.scene_cameras[..]),
        0,
        &inputs.ids,
    )
    .unwrap();
    Rig {
        init,
        truth,
        inputs,
    }
}

/// The smallest depth of any placed person's joint in any camera that detects them, checking
/// that every placed person is detected somewhere. Depth is z in `camera_from_world` of the
/// metric camera (the init's `world_from_camera` with its centre scaled by α, as the
/// initialisation's own behind-a-camera test does).
fn min_joint_depth_in_detecting_cameras(rig: &Rig) -> f64 {
    let cameras: Vec<Se3> = rig
        .init
        .world_from_camera
        .iter()
        .map(|c| Se3::new(c.rotation, rig.init.alpha * c.translation).inverse())
        .collect();
    let mut min_depth = f64::INFINITY;
    for (id, params) in &rig.init.people {
        let person = rig
            .inputs
            .people
            .iter()
            .find(|p| p.person_id == *id)
            .unwrap_or_else(|| panic!("placed person {id} is not among the detections"));
        assert!(
            !person.views.is_empty(),
            "person {id} placed but never seen"
        );
        let joints = rig.inputs.body.forward(params, false).unwrap().joints;
        for view in &person.views {
            for (k, joint) in joints.iter().enumerate() {
                let z = cameras[view.camera].act(joint).z;
                assert!(
                    z > 0.0,
                    "person {id}'s joint {k} is behind camera {} that detects them (depth {z} m)",
                    rig.inputs.ids[view.camera]
                );
                min_depth = min_depth.min(z);
            }
        }
    }
    min_depth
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
        assert!(e < 0.05, "seed {seed}: scale error {e}");
        // Everyone is in front of every camera that saw them: every joint of every placed
        // person at positive depth in each camera that detects that person.
        assert!(!rig.init.people.is_empty());
        let min_depth = min_joint_depth_in_detecting_cameras(&rig);
        eprintln!(
            "rig4 seed {seed}: α = {:.4}, scale error {:.4}, bumps {}, {} people, nearest joint \
             {min_depth:.2} m in front of a camera that sees it",
            rig.init.alpha,
            e,
            rig.init.alpha_bumps,
            rig.init.people.len()
        );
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

/// The world initialisation's inputs.
struct Inputs {
    body: BodyModel,
    people: Vec<hsfm::solver::humans::PersonViews>,
    focals: Vec<f64>,
    principal_point: Vector2<f64>,
    scene_cameras: Vec<Se3>,
    ids: Vec<String>,
}

/// A simulated timestamp's inputs to the world initialisation (256×144 pointmaps, the scene
/// aligned by the fast solver) and its true cameras.
fn simulated(preset: &str, noise: f64, seed: u64) -> (Inputs, Vec<Se3>) {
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
    let (scene, _) = align_fast(
        &problem,
        &init_mst(&problem).unwrap(),
        &FastOptions::default(),
    )
    .unwrap();
    let crops: Vec<[f64; 4]> = sim.cameras().iter().map(|c| c.crop).collect();
    let people = people_views(&frame.frame.cameras, &crops, problem.pointmap_size());
    let (cx, cy) = problem.principal_point();
    let inputs = Inputs {
        body,
        people,
        focals: scene.focal.clone(),
        principal_point: Vector2::new(cx, cy),
        scene_cameras: scene.world_from_camera.clone(),
        ids,
    };
    (inputs, frame.truth.camera_from_world)
}

/// A noise-free rig4 timestamp's inputs.
fn inputs(seed: u64) -> Inputs {
    simulated("rig4", 0.0, seed).0
}

fn init_with(
    inputs: &Inputs,
    people: &[hsfm::solver::humans::PersonViews],
    recipe: InitRecipe,
) -> WorldInit {
    initialise_world_with(
        &inputs.body,
        people,
        &inputs.focals,
        inputs.principal_point,
        Some(&inputs.scene_cameras),
        0,
        &inputs.ids,
        AlphaInit::Ours,
        recipe,
    )
    .unwrap()
}

fn pelvis(body: &BodyModel, init: &WorldInit, id: u32) -> nalgebra::Vector3<f64> {
    let (_, params) = init.people.iter().find(|(p, _)| *p == id).unwrap();
    body.forward(params, false).unwrap().joints[0]
}

/// The release places everyone the reference camera sees on that camera's nose ray (the world
/// is the reference camera's frame), with z = f₀ · mean(L3D) / mean(L2D · [conf > 0]): an
/// unconfident bone shrinks the 2D mean alone, so the person moves away by exactly the ratio
/// of the 2D sums. Ours keeps the pelvis off the nose ray and is not moved by that ratio.
#[test]
fn the_release_recipe_puts_the_pelvis_on_the_reference_nose_ray_and_counts_missing_bones_as_zero() {
    let inputs = inputs(2);
    let release = init_with(&inputs, &inputs.people, InitRecipe::Release);
    let ours = init_with(&inputs, &inputs.people, InitRecipe::Ours);
    let placed = |init: &WorldInit| {
        let mut ids: Vec<u32> = init.people.iter().map(|(id, _)| *id).collect();
        ids.sort_unstable();
        ids
    };
    assert_eq!(
        placed(&release),
        placed(&ours),
        "both recipes place everyone"
    );
    let f0 = inputs.focals[0];
    let c = inputs.principal_point;
    let mut checked = 0;
    for person in &inputs.people {
        let Some(view) = person
            .views
            .iter()
            .find(|v| v.camera == 0 && v.init.is_some())
        else {
            continue;
        };
        let nose = view.keypoints[0].0;
        let project =
            |p: nalgebra::Vector3<f64>| Vector2::new(f0 * p.x / p.z + c.x, f0 * p.y / p.z + c.y);
        let r = pelvis(&inputs.body, &release, person.person_id);
        assert!(
            (project(r) - nose).norm() < 1e-6,
            "release pelvis projects to {:?}, nose {nose:?}",
            project(r)
        );
        let o = pelvis(&inputs.body, &ours, person.person_id);
        assert!(
            (project(o) - nose).norm() > 1.0,
            "ours is on the nose ray too"
        );

        // Drop one limb end: the bone it ends loses its 2D length.
        let bone_2d = |v: &hsfm::solver::humans::ViewKeypoints| -> f64 {
            hsfm::solver::init::COCO_BONES
                .iter()
                .filter(|(a, b)| v.keypoints[*a].1 > 0.0 && v.keypoints[*b].1 > 0.0)
                .map(|(a, b)| (v.keypoints[*a].0 - v.keypoints[*b].0).norm())
                .sum()
        };
        let mut masked_people = inputs.people.clone();
        let masked_view = masked_people
            .iter_mut()
            .find(|p| p.person_id == person.person_id)
            .unwrap()
            .views
            .iter_mut()
            .find(|v| v.camera == 0)
            .unwrap();
        // A limb end (wrist or ankle) whose bone the view sees at both ends.
        let Some(&(_, end)) = [(8, 10), (7, 9), (14, 16), (13, 15)]
            .iter()
            .find(|&&(a, b)| masked_view.keypoints[a].1 > 0.0 && masked_view.keypoints[b].1 > 0.0)
        else {
            continue;
        };
        masked_view.keypoints[end].1 = 0.0;
        let expected = bone_2d(view) / bone_2d(masked_view);
        assert!(
            expected > 1.01,
            "keypoint {end} ends a seen bone: ratio {expected}"
        );
        let masked = init_with(&inputs, &masked_people, InitRecipe::Release);
        let ratio = pelvis(&inputs.body, &masked, person.person_id).z / r.z;
        assert!(
            (ratio - expected).abs() < 1e-9,
            "depth ratio {ratio}, expected {expected}"
        );
        checked += 1;
    }
    assert!(
        checked >= 2,
        "{checked} people seen by the reference camera"
    );
}

/// The release's focal, plain 3D lengths and missing bones all push people away from the
/// reference camera: with exact keypoints its depths are never shorter than the truth's,
/// while ours stay within 5 % of it.
#[test]
fn at_noise_zero_the_release_recipe_overestimates_depths_and_ours_does_not() {
    for seed in 0..3 {
        let inputs = inputs(seed);
        let release = init_with(&inputs, &inputs.people, InitRecipe::Release);
        let ours = init_with(&inputs, &inputs.people, InitRecipe::Ours);
        for person in &inputs.people {
            if !person
                .views
                .iter()
                .any(|v| v.camera == 0 && v.init.is_some())
            {
                continue;
            }
            let (r, o) = (
                pelvis(&inputs.body, &release, person.person_id),
                pelvis(&inputs.body, &ours, person.person_id),
            );
            // Ours is the near-exact depth at noise 0 (`noise_free_world_init_…`): the release's
            // is at least as far from the camera.
            assert!(
                r.z > o.z * 0.999,
                "seed {seed} person {}: release z {} against ours {}",
                person.person_id,
                r.z,
                o.z
            );
        }
    }
}
