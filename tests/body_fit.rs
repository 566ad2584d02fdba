//! The human block of the fast solver on simulated rigs: bodies and α fitted to exact keypoints
//! through known cameras converge to the truth; the step is a descent on the stage objective.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests fail by panicking"
)]

use hsfm::body::BodyModel;
use hsfm::geometry::Se3;
use hsfm::sim::{SimConfig, Simulation};
use hsfm::solver::bodies::{fit_bodies, human_objective, BodyFitOptions, BodyParamSet};
use hsfm::solver::humans::{people_views, MetricCamera};
use nalgebra::{Vector2, Vector3};

struct Case {
    body: BodyModel,
    people: Vec<hsfm::solver::humans::PersonViews>,
    truth: Vec<hsfm::body::BodyParams>,
    cameras: Vec<MetricCamera>,
}

/// rig4, exact keypoints, mean-shape people (betas 0, so the shape prior agrees with the truth);
/// cameras from the truth with their centres divided by `scale` (so α = `scale` is exact).
fn case(seed: u64, scale: f64) -> Case {
    let body = BodyModel::open_body().unwrap();
    let mut config = SimConfig::preset("rig4").unwrap();
    config.noise = 0.0;
    config.seconds = 0.0;
    config.images = false;
    config.people.betas_sigma = 0.0;
    let sim = Simulation::new(config, &body, seed).unwrap();
    let frame = sim.frame(1.min(sim.num_frames() - 1)).unwrap();
    let crops: Vec<[f64; 4]> = sim.cameras().iter().map(|c| c.crop).collect();
    let (pw, ph) = (
        sim.cameras()[0].pointmap_width as usize,
        sim.cameras()[0].pointmap_height as usize,
    );
    let people = people_views(&frame.frame.cameras, &crops, (pw, ph));
    let truth: Vec<_> = people
        .iter()
        .map(|p| frame.truth.person(p.person_id).unwrap().params.clone())
        .collect();
    let cameras = sim
        .cameras()
        .iter()
        .zip(&frame.truth.camera_from_world)
        .map(|(c, pose): (_, &Se3)| {
            let k = c.pointmap_intrinsics();
            let world_from_camera = pose.inverse();
            MetricCamera {
                rotation: world_from_camera.rotation,
                centre: world_from_camera.translation / scale,
                focal: k.focal,
                principal_point: Vector2::new(k.principal_point.x, k.principal_point.y),
            }
        })
        .collect();
    Case {
        body,
        people,
        truth,
        cameras,
    }
}

#[test]
fn translations_and_betas_converge_to_the_truth_from_a_perturbed_start() {
    let c = case(0, 1.0);
    let mut params = c.truth.clone();
    for (k, p) in params.iter_mut().enumerate() {
        p.transl += Vector3::new(0.15, -0.05, 0.1 * (k as f64 - 1.5));
        p.betas.iter_mut().for_each(|b| *b = 0.3);
    }
    let mut alpha = 1.0;
    let options = BodyFitOptions {
        fit_alpha: false,
        ..BodyFitOptions::default()
    };
    let report = fit_bodies(
        &c.body,
        &c.people,
        &mut params,
        &c.cameras,
        &mut alpha,
        &options,
    )
    .unwrap();
    assert!(report.final_cost < 1e-6 * report.initial_cost, "{report:?}");
    for (p, t) in params.iter().zip(&c.truth) {
        assert!(
            (p.transl - t.transl).norm() < 1e-4,
            "transl {:?} vs {:?}",
            p.transl,
            t.transl
        );
        assert!(p.betas.iter().all(|b| b.abs() < 1e-3), "{:?}", p.betas);
    }
}

#[test]
fn alpha_is_recovered_with_the_bodies() {
    let c = case(1, 1.7);
    let mut params = c.truth.clone();
    for p in params.iter_mut() {
        p.transl += Vector3::new(-0.1, 0.05, 0.2);
    }
    let mut alpha = 1.5;
    let options = BodyFitOptions {
        params: BodyParamSet::STAGE1,
        ..BodyFitOptions::default()
    };
    let report = fit_bodies(
        &c.body,
        &c.people,
        &mut params,
        &c.cameras,
        &mut alpha,
        &options,
    )
    .unwrap();
    assert!((alpha - 1.7).abs() < 1e-4, "α = {alpha}, {report:?}");
}

#[test]
fn the_fit_is_a_descent_and_ends_at_a_local_minimum() {
    let c = case(2, 1.0);
    let mut params = c.truth.clone();
    for p in params.iter_mut() {
        p.pose[4] += Vector3::new(0.3, 0.0, 0.0);
        p.transl.x += 0.1;
    }
    let mut alpha = 1.0;
    let options = BodyFitOptions {
        params: BodyParamSet::ALL,
        fit_alpha: false,
        all_keypoints: true,
        ..BodyFitOptions::default()
    };
    let before = human_objective(&c.body, &c.people, &params, &c.cameras, alpha, &options).unwrap();
    let report = fit_bodies(
        &c.body,
        &c.people,
        &mut params,
        &c.cameras,
        &mut alpha,
        &options,
    )
    .unwrap();
    assert!((report.initial_cost - before).abs() < 1e-15 + 1e-12 * before);
    assert!(report.final_cost < before);
    // No nudge of a fitted parameter lowers the objective.
    let f0 = report.final_cost;
    for step in [1e-5, -1e-5] {
        let mut p = params.clone();
        p[0].pose[4].x += step;
        assert!(
            human_objective(&c.body, &c.people, &p, &c.cameras, alpha, &options).unwrap()
                >= f0 * (1.0 - 1e-9)
        );
        let mut p = params.clone();
        p[1].transl.z += step;
        assert!(
            human_objective(&c.body, &c.people, &p, &c.cameras, alpha, &options).unwrap()
                >= f0 * (1.0 - 1e-9)
        );
    }
}
