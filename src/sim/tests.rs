//! Simulator invariants: exact observations without noise, occlusion, determinism, presets,
//! noise proportionality, floor contact and confidence ranges.

use std::sync::OnceLock;

use nalgebra::{Vector2, Vector3};

use super::*;
use crate::body::BodyModel;
use crate::metrics::{EvalFrame, MetricsConfig, MetricsReport};

fn body() -> &'static BodyModel {
    static BODY: OnceLock<BodyModel> = OnceLock::new();
    BODY.get_or_init(|| BodyModel::open_body().expect("the open body loads"))
}

fn short(name: &str, noise: f64) -> SimConfig {
    let mut c = SimConfig::preset(name).unwrap();
    c.noise = noise;
    c.seconds = 1.0;
    c.fps = 10.0;
    c.pointmap_every_s = 0.5;
    c
}

#[test]
fn noise_free_pointmap_pixels_reproject_to_themselves() {
    let sim = Simulation::new(short("rig4", 0.0), body(), 3).unwrap();
    let f = sim.frame(0).unwrap();
    assert_eq!(f.frame.pointmaps.len(), 12);
    assert_eq!(f.truth.pairs.len(), 12);
    let c_max = 1.0 + sim.config().pointmap_noise.confidence_max as f32;
    let mut checked = 0;
    for (pm, pair) in f.frame.pointmaps.iter().zip(&f.truth.pairs) {
        let (i, j) = (pair.camera_i, pair.camera_j);
        assert_eq!(pm.camera_i, sim.cameras()[i].camera_id);
        assert_eq!(pm.camera_j, sim.cameras()[j].camera_id);
        assert_eq!((pm.width, pm.height), (512, 288));
        assert!((0.01..=0.5).contains(&pair.scale));
        assert!(pm.conf_i.iter().chain(&pm.conf_j).all(|&c| c == c_max));
        let ki = sim.cameras()[i].pointmap_intrinsics();
        let kj = sim.cameras()[j].pointmap_intrinsics();
        let j_from_i =
            f.truth.camera_from_world[j].compose(&f.truth.camera_from_world[i].inverse());
        for idx in (0..pm.pixels()).step_by(997) {
            let (u, v) = (idx % pm.width as usize, idx / pm.width as usize);
            let centre = SimCamera::pointmap_pixel_centre(u, v);
            let p = |pts: &[f32]| {
                Vector3::new(
                    f64::from(pts[3 * idx]),
                    f64::from(pts[3 * idx + 1]),
                    f64::from(pts[3 * idx + 2]),
                ) / pair.scale
            };
            let xi = p(&pm.pts_i);
            let px = ki.project_camera_point(&xi).unwrap();
            assert!(
                (px - centre).norm() < 2e-3,
                "pair ({i},{j}) pixel {u},{v}: {px:?}"
            );
            // The true depth map agrees.
            assert!((xi.z - f64::from(f.truth.depth_maps[i][idx])).abs() < 1e-4 * xi.z);
            let xj = j_from_i.act(&p(&pm.pts_j));
            let px = kj.project_camera_point(&xj).unwrap();
            assert!(
                (px - centre).norm() < 2e-3,
                "pair ({i},{j}) view j pixel {u},{v}: {px:?}"
            );
            assert!((xj.z - f64::from(f.truth.depth_maps[j][idx])).abs() < 1e-4 * xj.z);
            checked += 1;
        }
    }
    assert!(checked > 1000);
    // The people appear in the depth maps.
    let images = f
        .frame
        .cameras
        .iter()
        .filter_map(|c| c.image.as_ref())
        .count();
    assert_eq!(images, 4);
}

#[test]
fn noise_free_keypoints_project_onto_the_body() {
    let sim = Simulation::new(short("rig4", 0.0), body(), 5).unwrap();
    let mut detections = 0;
    for k in [0, 7] {
        let f = sim.frame(k).unwrap();
        for (c, obs) in f.frame.cameras.iter().enumerate() {
            let cam = &sim.cameras()[c];
            for det in &obs.people {
                let person = f.truth.person(det.person_id).unwrap();
                let h = f
                    .truth
                    .people
                    .iter()
                    .position(|p| p.person_id == det.person_id)
                    .unwrap();
                let view = &f.truth.views[c][h];
                assert!(view.detected && !view.swapped);
                for (kp, (x, st)) in det
                    .keypoints
                    .iter()
                    .zip(person.keypoints.iter().zip(&view.status))
                {
                    match st {
                        KeypointStatus::Visible | KeypointStatus::Occluded => {
                            let px = cam
                                .intrinsics
                                .project(&f.truth.camera_from_world[c], x)
                                .unwrap();
                            let obs_px = Vector2::new(f64::from(kp[0]), f64::from(kp[1]));
                            assert!((px - obs_px).norm() < 1e-3, "{px:?} vs {obs_px:?}");
                            let expect = if *st == KeypointStatus::Visible {
                                0.95
                            } else {
                                0.3
                            };
                            assert!((f64::from(kp[2]) - expect).abs() < 1e-6);
                        }
                        _ => assert_eq!(kp[2], 0.0),
                    }
                }
                // Body init in the camera frame, exact.
                let init = det.body_init.as_ref().unwrap();
                let go = f.truth.camera_from_world[c]
                    .rotation
                    .compose(&crate::geometry::So3::exp(&person.params.pose[0]));
                let got = Vector3::new(
                    f64::from(init.global_orient[0]),
                    f64::from(init.global_orient[1]),
                    f64::from(init.global_orient[2]),
                );
                assert!(observe::rotation_difference(&got, &go.log()) < 1e-5);
                assert_eq!(init.body_pose.len(), 63);
                detections += 1;
            }
        }
    }
    assert!(detections >= 8, "{detections} detections");
}

/// With a joint-definition bias and no other noise, every keypoint lands where its own fixed
/// body-frame offset projects: the same offset at two timestamps, a different one per person,
/// of the configured size.
#[test]
fn joint_bias_is_a_fixed_body_frame_offset_per_person_and_keypoint() {
    let mut config = short("rig4", 0.0);
    config.keypoint_noise.joint_bias_m = 0.05;
    let sim = Simulation::new(config, body(), 5).unwrap();
    let mut offsets: std::collections::BTreeMap<u32, Vec<Vec<Vector3<f64>>>> = Default::default();
    for k in [0, 7] {
        let f = sim.frame(k).unwrap();
        for person in &f.truth.people {
            // Each person's offsets in its body frame, as the simulator draws them.
            let biased = observe::with_joint_bias(
                &crate::sim::people::PosedPerson {
                    person_id: person.person_id,
                    params: person.params.clone(),
                    joints: Vec::new(),
                    vertices: Vec::new(),
                    keypoints: person.keypoints.clone(),
                    keypoint_available: vec![true; person.keypoints.len()],
                    jumping: false,
                    lowest_vertex_y: 0.0,
                },
                5,
                0.05,
            );
            let rotation = crate::geometry::So3::exp(&person.params.pose[0]).inverse();
            offsets.entry(person.person_id).or_default().push(
                biased
                    .keypoints
                    .iter()
                    .zip(&person.keypoints)
                    .map(|(b, x)| rotation.act(&(b - x)))
                    .collect(),
            );
        }
        // The observed keypoints are the biased ones, projected.
        for (c, obs) in f.frame.cameras.iter().enumerate() {
            let cam = &sim.cameras()[c];
            for det in &obs.people {
                let person = f.truth.person(det.person_id).unwrap();
                let body_offsets = offsets[&det.person_id].last().unwrap();
                let to_world = crate::geometry::So3::exp(&person.params.pose[0]);
                for (i, kp) in det.keypoints.iter().enumerate() {
                    if kp[2] <= 0.0 {
                        continue;
                    }
                    let x = person.keypoints[i] + to_world.act(&body_offsets[i]);
                    let px = cam
                        .intrinsics
                        .project(&f.truth.camera_from_world[c], &x)
                        .unwrap();
                    let obs_px = Vector2::new(f64::from(kp[0]), f64::from(kp[1]));
                    assert!((px - obs_px).norm() < 1e-3, "{px:?} vs {obs_px:?}");
                }
            }
        }
    }
    let all: Vec<f64> = offsets
        .values()
        .flat_map(|frames| {
            assert!(frames[0]
                .iter()
                .zip(&frames[1])
                .all(|(a, b)| (a - b).norm() < 1e-9));
            frames[0]
                .iter()
                .flat_map(|o| [o.x, o.y, o.z])
                .collect::<Vec<_>>()
        })
        .collect();
    let rms = (all.iter().map(|v| v * v).sum::<f64>() / all.len() as f64).sqrt();
    assert!((rms - 0.05).abs() < 0.005, "rms offset {rms}");
    let firsts: Vec<&Vector3<f64>> = offsets.values().map(|f| &f[0][0]).collect();
    assert!(firsts.windows(2).all(|w| (w[0] - w[1]).norm() > 1e-6));
}

/// One person at the origin facing +z, one camera 4 m in front; optionally a wall-sized box
/// between them or a second person in front.
fn line_up(blocker: Option<SceneBox>, second_person: bool) -> FrameTruth {
    let config = SimConfig {
        noise: 0.0,
        seconds: 0.1,
        ..SimConfig::default()
    };
    let mut scene = Scene::empty_room(12.0, 12.0, 3.0);
    scene.boxes.extend(blocker);
    let mut people_config = config.people.clone();
    people_config.count = (1, 1);
    let mut rng = random::stream(1, &[]);
    let mut spec = PersonSpec::random(
        0,
        Motion::Stand,
        Vector2::zeros(),
        0.45,
        10,
        &people_config,
        &mut rng,
    );
    spec.yaw = 0.0;
    spec.cycle_phase = 0.0;
    let mut people = vec![spec.clone()];
    if second_person {
        let mut front = spec;
        front.person_id = 1;
        front.home = Vector2::new(0.0, 1.5);
        people.push(front);
    }
    let cam = SimCamera::new(
        0,
        &Vector3::new(0.0, 1.2, 4.0),
        &Vector3::new(0.0, 1.0, 0.0),
        60f64.to_radians(),
        (1280, 720),
        PointmapSize::Dust3r512,
    );
    let mut other = cam.clone();
    other.camera_id = "cam1".into();
    other.camera_from_world = look_at(&Vector3::new(4.0, 1.2, 0.0), &Vector3::new(0.0, 1.0, 0.0));
    let sim = Simulation::from_parts(config, body(), 0, scene, vec![cam, other], people).unwrap();
    sim.frame(0).unwrap().truth
}

#[test]
fn occluded_keypoints_are_detected_behind_surfaces() {
    let count = |truth: &FrameTruth, h: usize, st: KeypointStatus| {
        truth.views[0][h].status[..17]
            .iter()
            .filter(|s| **s == st)
            .count()
    };
    let open = line_up(None, false);
    assert!(
        count(&open, 0, KeypointStatus::Visible) >= 15,
        "{:?}",
        open.views[0][0].status
    );
    assert!(open.views[0][0].detected);
    let wall = SceneBox {
        base_centre: Vector3::new(0.0, 0.0, 2.0),
        half: Vector3::new(2.0, 1.5, 0.1),
        yaw: 0.0,
        material: Material::Uniform([0.5; 3]),
    };
    let blocked = line_up(Some(wall), false);
    assert_eq!(count(&blocked, 0, KeypointStatus::Occluded), 17);
    assert!(!blocked.views[0][0].detected);
    // The side camera still sees the person.
    assert!(blocked.views[1][0].detected);
    // A person 1.5 m in front hides most of the one behind.
    let pair = line_up(None, true);
    assert!(
        count(&pair, 0, KeypointStatus::Occluded) >= 10,
        "{:?}",
        pair.views[0][0].status
    );
    assert!(count(&pair, 1, KeypointStatus::Visible) >= 15);
}

#[test]
fn frames_are_deterministic_per_seed() {
    let config = short("rig2", 1.0);
    let a = Simulation::new(config.clone(), body(), 11).unwrap();
    let b = Simulation::new(config.clone(), body(), 11).unwrap();
    let c = Simulation::new(config, body(), 12).unwrap();
    for k in [0, 3] {
        let fa = a.frame(k).unwrap();
        let fb = b.frame(k).unwrap();
        assert_eq!(fa.frame, fb.frame);
        assert_eq!(fa.truth.camera_from_world, fb.truth.camera_from_world);
        assert_eq!(fa.truth.pairs, fb.truth.pairs);
        let fc = c.frame(k).unwrap();
        assert_ne!(fa.frame, fc.frame);
        assert_ne!(fa.truth.camera_from_world, fc.truth.camera_from_world);
    }
    // Frames do not depend on what was generated before.
    assert_eq!(a.frame(5).unwrap().frame, b.frame(5).unwrap().frame);
    assert!(a.frame(a.num_frames()).is_err());
}

#[test]
fn presets_build_with_their_counts() {
    for (name, cams, people) in [
        ("rig2", (2, 2), 2),
        ("rig4", (4, 4), 4),
        ("rig8", (8, 8), 6),
        ("egoexo", (4, 6), 1),
        ("court", (8, 8), 6),
    ] {
        for seed in 0..2 {
            let mut config = short(name, 1.0);
            config.images = false;
            let sim = Simulation::new(config, body(), seed).unwrap();
            let n = sim.cameras().len();
            assert!(n >= cams.0 && n <= cams.1, "{name}: {n} cameras");
            assert_eq!(sim.people().len(), people, "{name}");
            // Every camera sees somebody at k = 0, and is upright.
            let f = sim.frame(1).unwrap();
            assert!(f.frame.pointmaps.is_empty());
            let seen = f
                .frame
                .cameras
                .iter()
                .filter(|c| !c.people.is_empty())
                .count();
            assert!(
                seen * 2 >= n,
                "{name} seed {seed}: {seen} of {n} cameras see people"
            );
            for cam in sim.cameras() {
                let c = cam.camera_from_world.camera_centre();
                assert!((1.0..=3.0).contains(&c.y), "{name}: camera height {}", c.y);
                // Nobody walks into a camera.
                for p in sim.people() {
                    let d = (Vector2::new(c.x, c.z) - p.home).norm();
                    assert!(
                        d > p.area_radius + 0.5,
                        "{name}: camera {d} m from a person's home"
                    );
                }
                // Every camera looks at the action: the people's centroid is in its image.
                let centroid = sim.people().iter().map(|p| p.home).sum::<Vector2<f64>>()
                    / sim.people().len() as f64;
                let px = cam
                    .intrinsics
                    .project(
                        &cam.camera_from_world,
                        &Vector3::new(centroid.x, 1.0, centroid.y),
                    )
                    .unwrap();
                assert!(
                    px.x > 0.0
                        && px.x < f64::from(cam.width)
                        && px.y > 0.0
                        && px.y < f64::from(cam.height)
                );
            }
        }
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn keypoint_errors(noise: f64) -> (Vec<f64>, Vec<f32>) {
    let sim = Simulation::new(short("rig4", noise), body(), 21).unwrap();
    let mut errors = Vec::new();
    let mut confs = Vec::new();
    for k in 0..sim.num_frames() {
        let f = sim.frame(k).unwrap();
        for (c, obs) in f.frame.cameras.iter().enumerate() {
            for det in &obs.people {
                let h = f
                    .truth
                    .people
                    .iter()
                    .position(|p| p.person_id == det.person_id)
                    .unwrap();
                let view = &f.truth.views[c][h];
                for (kp, (px, st)) in det
                    .keypoints
                    .iter()
                    .zip(view.pixels.iter().zip(&view.status))
                {
                    confs.push(kp[2]);
                    if *st == KeypointStatus::Visible && !view.swapped && kp[2] >= 0.5 {
                        errors.push((Vector2::new(f64::from(kp[0]), f64::from(kp[1])) - px).norm());
                    }
                }
            }
        }
    }
    (errors, confs)
}

#[test]
fn keypoint_error_grows_in_proportion_to_noise() {
    let (e1, c1) = keypoint_errors(1.0);
    let (e2, c2) = keypoint_errors(2.0);
    let (m1, m2) = (median(e1.clone()), median(e2));
    assert!(m1 > 0.8 && m1 < 8.0, "median error at noise 1: {m1} px");
    assert!((m2 / m1 - 2.0).abs() < 0.3, "medians {m1} and {m2}");
    // Heavy tail: the 99th percentile is far beyond the Gaussian 3σ of the median.
    let mut s = e1;
    s.sort_by(|a, b| a.total_cmp(b));
    assert!(s[s.len() * 99 / 100] > 4.0 * m1);
    assert!(c1.iter().chain(&c2).all(|c| (0.0..=1.0).contains(c)));
    assert!(
        c1.iter().any(|&c| c > 0.0 && c < 0.5),
        "some misses or occlusions"
    );
}

#[test]
fn pointmap_confidences_are_at_least_one_and_track_the_error() {
    let sim = Simulation::new(short("rig2", 1.0), body(), 2).unwrap();
    let f = sim.frame(0).unwrap();
    let pm = &f.frame.pointmaps[0];
    let pair = f.truth.pairs[0];
    let cam = &sim.cameras()[pair.camera_i];
    assert!(pm
        .conf_i
        .iter()
        .chain(&pm.conf_j)
        .all(|c| c.is_finite() && *c >= 1.0));
    let mut good = Vec::new();
    let mut bad = Vec::new();
    let depth = &f.truth.depth_maps[pair.camera_i];
    for (idx, &d) in depth.iter().enumerate().take(pm.pixels()) {
        let (u, v) = (idx % pm.width as usize, idx / pm.width as usize);
        let truth = pointmaps::true_point(cam, d, u, v);
        let got = Vector3::new(
            f64::from(pm.pts_i[3 * idx]),
            f64::from(pm.pts_i[3 * idx + 1]),
            f64::from(pm.pts_i[3 * idx + 2]),
        ) / pair.scale;
        let rel = (got - truth).norm() / truth.z;
        if rel > 0.08 {
            bad.push(f64::from(pm.conf_i[idx]));
        } else if rel < 0.01 {
            good.push(f64::from(pm.conf_i[idx]));
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    assert!(!bad.is_empty() && !good.is_empty());
    assert!(
        mean(&bad) < mean(&good) - 1.0,
        "bad {} good {}",
        mean(&bad),
        mean(&good)
    );
}

#[test]
fn people_touch_the_floor_unless_jumping() {
    let mut config = short("rig4", 1.0);
    config.people.motion_weights = [1.0, 1.0, 1.0, 1.0, 0.0, 0.0];
    config.seconds = 3.0;
    config.pointmap_every_s = 0.0;
    let sim = Simulation::new(config, body(), 8).unwrap();
    let mut jumps = 0;
    for k in (0..sim.num_frames()).step_by(3) {
        for p in sim.frame(k).unwrap().truth.people {
            if p.jumping {
                jumps += 1;
                assert!(p.lowest_vertex_y > 0.0);
            } else {
                assert_eq!(p.lowest_vertex_y, 0.0);
                let lowest_foot = p.keypoints[17..23]
                    .iter()
                    .map(|x| x.y)
                    .fold(f64::INFINITY, f64::min);
                assert!(lowest_foot < 0.12, "lowest foot keypoint at {lowest_foot}");
            }
        }
    }
    let jumpers = sim
        .people()
        .iter()
        .filter(|p| p.motion == Motion::Jump)
        .count();
    assert_eq!(jumps > 0, jumpers > 0);
}

#[test]
fn body_init_noise_is_in_the_documented_range() {
    let sim = Simulation::new(short("rig4", 1.0), body(), 4).unwrap();
    let f = sim.frame(2).unwrap();
    let mut angles = Vec::new();
    for obs in &f.frame.cameras {
        for det in &obs.people {
            let p = f.truth.person(det.person_id).unwrap();
            let init = det.body_init.as_ref().unwrap();
            for j in 0..21 {
                let got = Vector3::from_iterator(
                    init.body_pose[3 * j..3 * j + 3]
                        .iter()
                        .map(|&x| f64::from(x)),
                );
                angles.push(observe::rotation_difference(&got, &p.params.pose[j + 1]).to_degrees());
            }
        }
    }
    let mean = angles.iter().sum::<f64>() / angles.len() as f64;
    assert!((10.0..=20.0).contains(&mean), "mean joint noise {mean}°");
}

#[test]
fn ground_truth_feeds_the_metrics() {
    let sim = Simulation::new(short("rig4", 1.0), body(), 1).unwrap();
    let f = sim.frame(0).unwrap();
    let joints = f.truth.coco17_joints();
    assert!(joints.iter().all(|j| j.len() == 17));
    let frame = EvalFrame {
        pred_camera_from_world: &f.truth.camera_from_world,
        true_camera_from_world: &f.truth.camera_from_world,
        pred_joints: &joints,
        true_joints: &joints,
    };
    let report = MetricsReport::evaluate(&[frame], &MetricsConfig::default()).unwrap();
    assert!(report.w_mpjpe_m.unwrap() < 1e-9);
    assert!(report.te_m.unwrap() < 1e-9);
}

#[test]
fn drifting_cameras_move_slowly() {
    let mut config = short("rig2", 0.0);
    config.cameras.drift_deg_per_s = 0.5;
    config.cameras.drift_m_per_s = 0.01;
    let sim = Simulation::new(config, body(), 0).unwrap();
    let f0 = sim.frame(0).unwrap();
    let f9 = sim.frame(9).unwrap();
    for (a, b) in f0
        .truth
        .camera_from_world
        .iter()
        .zip(&f9.truth.camera_from_world)
    {
        let angle = a.rotation.angle_to(&b.rotation).to_degrees();
        assert!(angle > 0.3 && angle < 0.6, "drift {angle}° in 0.9 s");
    }
    // Drifting cameras still render exact pointmaps.
    let pm = &f0.frame.pointmaps[0];
    assert!(pm.conf_i.iter().all(|&c| c == 10.0));
}

#[test]
fn any_smplx_layout_model_simulates() {
    // A random model with SMPL-X's tree (not a body): whatever keypoints it cannot place are
    // unavailable with confidence 0.
    let model = BodyModel::synthetic(800, 12, true, 4);
    let unavailable: Vec<bool> = model
        .keypoint_sources()
        .iter()
        .map(|s| *s == crate::body::KeypointSource::Unavailable)
        .collect();
    assert!(unavailable.iter().any(|u| *u));
    let sim = Simulation::new(short("rig2", 1.0), &model, 0).unwrap();
    let f = sim.frame(0).unwrap();
    assert_eq!(f.frame.pointmaps.len(), 2);
    for view in f.truth.views.iter().flatten() {
        for (st, u) in view.status.iter().zip(&unavailable) {
            assert_eq!(*st == KeypointStatus::Unavailable, *u);
        }
    }
    for det in f.frame.cameras.iter().flat_map(|c| &c.people) {
        for (kp, u) in det.keypoints.iter().zip(&unavailable) {
            assert!(!u || kp[2] == 0.0);
        }
        assert_eq!(det.body_init.as_ref().unwrap().betas.len(), 10);
    }
}

#[test]
fn mixed_pointmap_sizes_are_rejected() {
    let a = SimCamera::new(
        0,
        &Vector3::new(0.0, 1.5, 3.0),
        &Vector3::zeros(),
        1.0,
        (1280, 720),
        PointmapSize::Dust3r512,
    );
    let b = SimCamera::new(
        1,
        &Vector3::new(3.0, 1.5, 0.0),
        &Vector3::zeros(),
        1.0,
        (1024, 1024),
        PointmapSize::Dust3r512,
    );
    let err = Simulation::from_parts(
        SimConfig::default(),
        body(),
        0,
        Scene::empty_room(10.0, 10.0, 3.0),
        vec![a, b],
        Vec::new(),
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            SimError::BadConfig {
                field: "cameras",
                ..
            }
        ),
        "{err}"
    );
}

fn pose_error(cfg: &PointmapNoise, i: usize, j: usize) -> pointmaps::PairPoseError {
    let seed = 11;
    let mut systematic = pointmaps::systematic_stream(seed, i, j);
    pointmaps::pair_pose_error(i, j, 2.5, 90.0, cfg, 1.0, seed, &mut systematic)
}

#[test]
fn pair_pose_errors_widen_on_wide_pairs_and_on_every_pair_of_a_hard_camera() {
    let base = PointmapNoise {
        pose_rotation_sigma_deg: 5.0,
        ..PointmapNoise::default()
    };
    let wide = PointmapNoise {
        pose_wide_share: 1.0,
        pose_wide_factor: 2.0,
        ..base.clone()
    };
    for (i, j) in [(0, 1), (1, 0), (2, 5)] {
        let (b, w) = (pose_error(&base, i, j), pose_error(&wide, i, j));
        assert_eq!((b.widen, w.widen), (1.0, 2.0));
        let (rb, rw) = (b.delta.rotation.log(), w.delta.rotation.log());
        assert!((rw - 2.0 * rb).norm() < 1e-9, "{rb:?} {rw:?}");
        assert!((w.delta.translation - 2.0 * b.delta.translation).norm() < 1e-12);
    }
    // A share of the pairs: some wide, some not, each direction drawn on its own.
    let some = PointmapNoise {
        pose_wide_share: 0.5,
        ..wide.clone()
    };
    let widened: Vec<bool> = (0..20)
        .flat_map(|i| (0..20).filter(move |&j| j != i).map(move |j| (i, j)))
        .map(|(i, j)| pose_error(&some, i, j).widen == 2.0)
        .collect();
    let share = widened.iter().filter(|&&w| w).count() as f64 / widened.len() as f64;
    assert!((0.4..0.6).contains(&share), "{share}");

    let hard = PointmapNoise {
        pose_wide_share: 0.0,
        pose_hard_camera_share: 0.3,
        ..wide.clone()
    };
    let cameras = 30;
    let is_hard: Vec<bool> = (0..cameras)
        .map(|c| pointmaps::hard_camera(c, &hard, 11))
        .collect();
    let hard_count = is_hard.iter().filter(|&&h| h).count();
    assert!((3..=15).contains(&hard_count), "{hard_count} of {cameras}");
    for i in 0..cameras {
        for j in (0..cameras).filter(|&j| j != i) {
            let expected = if is_hard[i] || is_hard[j] { 2.0 } else { 1.0 };
            assert_eq!(pose_error(&hard, i, j).widen, expected, "pair ({i},{j})");
        }
    }
    assert!(!(0..cameras).any(|c| pointmaps::hard_camera(c, &base, 11)));
}

#[test]
fn a_pairs_confidence_quality_falls_with_its_rotation_error() {
    let aware = PointmapNoise {
        pose_confidence_deg: 5.0,
        ..PointmapNoise::default()
    };
    let mut last = (0.0, 1.0);
    let mut errors: Vec<(f64, f64)> = (0..12)
        .map(|j| {
            let e = pose_error(&aware, 0, j + 1);
            let deg = e.delta.rotation.log().norm().to_degrees();
            assert!(
                (e.rotation_deg - deg).abs() < 1e-9,
                "{} {deg}",
                e.rotation_deg
            );
            assert!((e.quality - 1.0 / (1.0 + (deg / 5.0).powi(2))).abs() < 1e-12);
            assert_eq!(pose_error(&PointmapNoise::default(), 0, j + 1).quality, 1.0);
            (deg, e.quality)
        })
        .collect();
    errors.sort_by(|a, b| a.0.total_cmp(&b.0));
    for &(deg, quality) in &errors {
        assert!(deg >= last.0 && quality <= last.1);
        last = (deg, quality);
    }
    assert!(errors[0].1 > 2.0 * errors[11].1, "{errors:?}");
}

#[test]
fn pose_aware_confidences_scale_view_js_gain_and_change_nothing_else() {
    let mut plain = short("rig2", 1.0);
    plain.pointmap_noise.pose_rotation_sigma_deg = 5.0;
    let mut aware = plain.clone();
    aware.pointmap_noise.pose_confidence_deg = 4.0;
    let f0 = Simulation::new(plain, body(), 5).unwrap().frame(0).unwrap();
    let f1 = Simulation::new(aware, body(), 5).unwrap().frame(0).unwrap();
    assert_eq!(f0.frame.pointmaps.len(), 2);
    for ((p0, p1), (t0, t1)) in f0
        .frame
        .pointmaps
        .iter()
        .zip(&f1.frame.pointmaps)
        .zip(f0.truth.pairs.iter().zip(&f1.truth.pairs))
    {
        assert_eq!((&p0.pts_i, &p0.pts_j), (&p1.pts_i, &p1.pts_j));
        assert_eq!(p0.conf_i, p1.conf_i);
        assert_eq!(t0.rotation_error_deg, t1.rotation_error_deg);
        assert!(t0.rotation_error_deg > 0.5, "{}", t0.rotation_error_deg);
        assert_eq!(t0.confidence_quality, 1.0);
        let g = t1.confidence_quality;
        assert!((g - 1.0 / (1.0 + (t1.rotation_error_deg / 4.0).powi(2))).abs() < 1e-12);
        assert!(g < 1.0);
        for (&c0, &c1) in p0.conf_j.iter().zip(&p1.conf_j) {
            let expected = 1.0 + g * (f64::from(c0) - 1.0);
            assert!(
                (f64::from(c1) - expected).abs() < 1e-5 * expected,
                "{c1} against {expected}"
            );
        }
    }
}

/// Every detection of a frame with its camera and the truth of its view.
fn detections_with_truth(
    f: &SimFrame,
) -> Vec<(
    usize,
    &crate::observation::PersonObservation,
    &truth::ViewPersonTruth,
)> {
    f.frame
        .cameras
        .iter()
        .enumerate()
        .flat_map(|(c, obs)| {
            obs.people.iter().map(move |det| {
                let truth = f.truth.views[c]
                    .iter()
                    .find(|t| t.detected && t.reported_id == det.person_id)
                    .expect("every detection has its view's truth");
                (c, det, truth)
            })
        })
        .collect()
}

/// A posed person from a frame's ground truth (keypoints and pose only).
fn posed_from_truth(person: &crate::sim::truth::PersonTruth) -> crate::sim::people::PosedPerson {
    crate::sim::people::PosedPerson {
        person_id: person.person_id,
        params: person.params.clone(),
        joints: vec![person.keypoints[11].lerp(&person.keypoints[12], 0.5)],
        vertices: Vec::new(),
        keypoints: person.keypoints.clone(),
        keypoint_available: vec![true; person.keypoints.len()],
        jumping: false,
        lowest_vertex_y: 0.0,
    }
}

/// Hips and shoulders move outwards across the viewing ray: by the full offset seen from the
/// front (the body's left axis across the ray), by almost nothing seen from the side (the
/// axis along the ray), and the move never has a part along the ray; no other keypoint moves.
#[test]
fn surface_offsets_change_with_the_view_direction() {
    let sim = Simulation::new(short("rig4", 0.0), body(), 2).unwrap();
    let f = sim.frame(0).unwrap();
    let person = posed_from_truth(&f.truth.people[0]);
    let rotation = crate::geometry::So3::exp(&person.params.pose[0]);
    let (left, forward) = (rotation.act(&Vector3::x()), rotation.act(&Vector3::z()));
    let pelvis = person.joints[0];
    let offset = 0.05;
    let front = observe::with_surface_offsets(&person, &(pelvis + 8.0 * forward), offset);
    let side = observe::with_surface_offsets(&person, &(pelvis + 8.0 * left), offset);
    for (k, share, sign) in [
        (11, 1.0, 1.0),
        (12, 1.0, -1.0),
        (5, 0.7, 1.0),
        (6, 0.7, -1.0),
    ] {
        let moved = front.keypoints[k] - person.keypoints[k];
        assert!(
            (moved.norm() - share * offset).abs() < 0.1 * share * offset,
            "{k}: {moved:?}"
        );
        assert!(
            sign * moved.dot(&left) > 0.9 * share * offset,
            "{k} moves outwards"
        );
        let moved_side = side.keypoints[k] - person.keypoints[k];
        assert!(
            moved_side.norm() < 0.1 * share * offset,
            "{k} from the side: {moved_side:?}"
        );
        let ray = (person.keypoints[k] - (pelvis + 8.0 * forward)).normalize();
        assert!(moved.dot(&ray).abs() < 1e-12, "no part along the ray");
    }
    for k in (0..person.keypoints.len()).filter(|k| ![5, 6, 11, 12].contains(k)) {
        assert_eq!(front.keypoints[k], person.keypoints[k]);
    }
}

/// A truncated person loses exactly the keypoints whose true pixel lies outside the image:
/// they keep confidence 0, and (with misses off) every visible keypoint inside is kept.
#[test]
fn a_truncated_person_loses_exactly_the_keypoints_outside_the_image() {
    let mut truncated = 0;
    for seed in 0..12 {
        let mut config = short("egohumans", 1.0);
        config.keypoint_noise.miss_rate = 0.0;
        config.keypoint_noise.confidence_jitter = 0.0;
        config.keypoint_noise.wide_share = 0.0;
        config.pointmap_size = PointmapSize::Fixed {
            width: 64,
            height: 36,
        };
        config.images = false;
        let sim = Simulation::new(config, body(), seed).unwrap();
        let f = sim.frame(0).unwrap();
        for (_, det, truth) in detections_with_truth(&f) {
            let outside = truth
                .status
                .iter()
                .filter(|s| **s == truth::KeypointStatus::OutsideImage)
                .count();
            if outside > 0 {
                truncated += 1;
            }
            for (kp, status) in det.keypoints.iter().zip(&truth.status) {
                match status {
                    truth::KeypointStatus::OutsideImage => assert_eq!(kp[2], 0.0),
                    truth::KeypointStatus::Visible => assert!(kp[2] > 0.0, "{kp:?}"),
                    _ => {}
                }
            }
        }
    }
    assert!(truncated > 0, "no truncated person in 12 egohumans seeds");
}

/// Back-view swaps: with the rate at 1 and no other swaps, a person facing away from the
/// camera is swapped with probability max(0, −cos φ), one facing it never.
#[test]
fn left_right_swaps_follow_how_far_a_person_faces_away() {
    let (mut expected, mut swapped, mut front_swaps) = (0.0, 0usize, 0usize);
    for seed in 0..6 {
        let mut config = short("rig4", 1.0);
        config.keypoint_noise.swap_rate = 0.0;
        config.keypoint_noise.back_swap_rate = 1.0;
        config.images = false;
        config.pointmap_every_s = 0.0;
        let sim = Simulation::new(config, body(), seed).unwrap();
        for k in 0..10 {
            let f = sim.frame(k).unwrap();
            for (c, views) in f.truth.views.iter().enumerate() {
                let centre = f.truth.camera_from_world[c].inverse().translation;
                for view in views.iter().filter(|v| v.detected) {
                    let person = f.truth.person(view.person_id).unwrap();
                    let mut posed = posed_from_truth(person);
                    posed.joints = vec![person.keypoints[11].lerp(&person.keypoints[12], 0.5)];
                    let away = observe::facing_away(&posed, &centre);
                    expected += away;
                    swapped += usize::from(view.swapped);
                    if away == 0.0 && view.swapped {
                        front_swaps += 1;
                    }
                }
            }
        }
    }
    assert_eq!(front_swaps, 0, "a person facing the camera was swapped");
    let ratio = swapped as f64 / expected;
    assert!(
        (0.8..1.2).contains(&ratio),
        "{swapped} swaps against {expected:.1} expected"
    );
}

/// Identity swaps exchange the labels of exactly two detected people in a view and nothing
/// else: the keypoints stay those drawn without swaps, the truth names who was reported as
/// whom, and about `identity_swap_rate` of the views with two or more people are affected.
#[test]
fn identity_swaps_exchange_two_labels_in_a_view_and_leave_the_keypoints() {
    let (mut views, mut swapped_views) = (0usize, 0usize);
    for seed in 0..3 {
        let mut config = short("rig4", 1.0);
        config.images = false;
        config.pointmap_every_s = 0.0;
        let clean = Simulation::new(config.clone(), body(), seed).unwrap();
        config.keypoint_noise.identity_swap_rate = 0.5;
        let swapping = Simulation::new(config, body(), seed).unwrap();
        for k in 0..8 {
            let (a, b) = (clean.frame(k).unwrap(), swapping.frame(k).unwrap());
            for (c, (obs_a, obs_b)) in a.frame.cameras.iter().zip(&b.frame.cameras).enumerate() {
                assert_eq!(obs_a.people.len(), obs_b.people.len());
                let relabelled: Vec<_> = obs_a
                    .people
                    .iter()
                    .zip(&obs_b.people)
                    .filter(|(x, y)| x.person_id != y.person_id)
                    .collect();
                for (x, y) in obs_a.people.iter().zip(&obs_b.people) {
                    assert_eq!(x.keypoints, y.keypoints, "a swap changed keypoints");
                    let truth = b.truth.views[c]
                        .iter()
                        .find(|t| t.person_id == x.person_id)
                        .unwrap();
                    assert_eq!(truth.reported_id, y.person_id, "truth names the label");
                }
                if obs_a.people.len() >= 2 {
                    views += 1;
                    match relabelled.len() {
                        0 => {}
                        2 => {
                            swapped_views += 1;
                            assert_eq!(relabelled[0].0.person_id, relabelled[1].1.person_id);
                            assert_eq!(relabelled[1].0.person_id, relabelled[0].1.person_id);
                        }
                        n => panic!("{n} labels changed in one view"),
                    }
                } else {
                    assert!(relabelled.is_empty(), "a lone person was relabelled");
                }
            }
        }
    }
    let share = swapped_views as f64 / views as f64;
    assert!(views > 50, "{views} views with two or more people");
    assert!(
        (0.35..0.65).contains(&share),
        "{swapped_views} of {views} views swapped"
    );
}

/// The size-scaled keypoint error: with the per-view σ near 0, body keypoint errors divided by
/// their σ_k = size_sigma_px · κ_k are standard normal in each axis, and size_sigma_px is
/// share · (h + h_small) with h the person's box height, so a larger person has a larger one.
#[test]
fn keypoint_errors_scale_with_the_persons_size_and_cocos_constants() {
    let mut config = short("egohumans", 1.0);
    let kp = &mut config.keypoint_noise;
    kp.sigma_px = (1e-9, 1e-9);
    kp.wide_share = 0.0;
    kp.occluded_factor = 1.0;
    kp.miss_rate = 0.0;
    kp.swap_rate = 0.0;
    kp.back_swap_rate = 0.0;
    kp.surface_offset_m = 0.0;
    kp.box_sigma_share = 0.2;
    kp.box_small_px = 100.0;
    config.images = false;
    let (mut squares, mut n) = (0.0, 0usize);
    let mut scales = Vec::new();
    for seed in 0..4 {
        let sim = Simulation::new(config.clone(), body(), seed).unwrap();
        let f = sim.frame(0).unwrap();
        for (_, det, truth) in detections_with_truth(&f) {
            assert!(
                truth.size_sigma_px >= 0.2 * 100.0,
                "{}",
                truth.size_sigma_px
            );
            scales.push(truth.size_sigma_px);
            for k in 0..crate::body::COCO17_COUNT {
                if det.keypoints[k][2] <= 0.0 || truth.status[k] != truth::KeypointStatus::Visible {
                    continue;
                }
                let sigma = truth.size_sigma_px * observe::oks_sigma(k);
                let e = Vector2::new(
                    f64::from(det.keypoints[k][0]) - truth.pixels[k].x,
                    f64::from(det.keypoints[k][1]) - truth.pixels[k].y,
                ) / sigma;
                squares += e.norm_squared();
                n += 2;
            }
        }
    }
    let variance = squares / n as f64;
    assert!(
        n > 400 && (0.85..1.15).contains(&variance),
        "{variance} over {n}"
    );
    scales.sort_by(f64::total_cmp);
    assert!(scales[scales.len() - 1] > 1.5 * scales[0], "{scales:?}");
    assert!(
        observe::oks_sigma(11) > 4.0 * observe::oks_sigma(1),
        "hips against eyes"
    );
}

/// DUSt3R's focal error: with every other pointmap error off, view v's points are those of a
/// camera with focal f · φ_v in every pair that holds the view, φ_v drawn once per camera.
#[test]
fn a_cameras_pointmaps_misjudge_its_focal_by_one_factor_in_every_pair() {
    let mut config = short("rig4", 1.0);
    let pm = &mut config.pointmap_noise;
    pm.depth_sigma = 0.0;
    pm.lateral_sigma = 0.0;
    pm.warp_amplitude = 0.0;
    pm.outlier_share = 0.0;
    pm.edge_blend = 0.0;
    pm.pose_rotation_sigma_deg = 0.0;
    pm.pose_translation_sigma = 0.0;
    pm.focal_sigma = 0.2;
    config.pointmap_size = PointmapSize::Fixed {
        width: 64,
        height: 36,
    };
    config.images = false;
    let sim = Simulation::new(config.clone(), body(), 4).unwrap();
    let f = sim.frame(0).unwrap();
    let factors: Vec<f64> = (0..4)
        .map(|c| pointmaps::focal_factor(c, &config.pointmap_noise, 1.0, 4))
        .collect();
    assert!(
        factors.iter().any(|&x| (x - 1.0).abs() > 0.05),
        "{factors:?}"
    );
    for (pm, pair) in f.frame.pointmaps.iter().zip(&f.truth.pairs) {
        let (i, j) = (pair.camera_i, pair.camera_j);
        let k = sim.cameras()[i].pointmap_intrinsics();
        let i_from_j =
            f.truth.camera_from_world[i].compose(&f.truth.camera_from_world[j].inverse());
        let kj = sim.cameras()[j].pointmap_intrinsics();
        let (w, h) = (pm.width as usize, pm.height as usize);
        let mut checked = 0;
        for v in (0..h).step_by(5) {
            for u in (0..w).step_by(7) {
                let p = 3 * (v * w + u);
                let centre = SimCamera::pointmap_pixel_centre(u, v);
                // View i in its own frame: x/z is the pixel's ray over φ_i.
                let x = Vector3::new(pm.pts_i[p], pm.pts_i[p + 1], pm.pts_i[p + 2]).cast::<f64>();
                if x.z > 0.0 {
                    let ray = k.unproject(&centre);
                    assert!((x.x / x.z * factors[i] - ray.x).abs() < 1e-4);
                    assert!((x.y / x.z * factors[i] - ray.y).abs() < 1e-4);
                    checked += 1;
                }
                // View j, taken back to j's frame: its ray over φ_j.
                let y = Vector3::new(pm.pts_j[p], pm.pts_j[p + 1], pm.pts_j[p + 2]).cast::<f64>();
                if y.norm() > 0.0 {
                    let y = i_from_j.inverse().act(&(y / pair.scale));
                    let ray = kj.unproject(&centre);
                    assert!((y.x / y.z * factors[j] - ray.x).abs() < 1e-3);
                    assert!((y.y / y.z * factors[j] - ray.y).abs() < 1e-3);
                }
            }
        }
        assert!(checked > 10);
    }
}

/// The pair-pose error grows with the view angle as 1 + θ / θ_v, on the same draws.
#[test]
fn pair_pose_errors_grow_with_the_view_angle() {
    let cfg = PointmapNoise {
        pose_rotation_sigma_deg: 5.0,
        pose_view_angle_deg: 45.0,
        ..PointmapNoise::default()
    };
    let seed = 11;
    let at = |angle: f64| {
        let mut systematic = pointmaps::systematic_stream(seed, 0, 1);
        pointmaps::pair_pose_error(0, 1, 2.5, angle, &cfg, 1.0, seed, &mut systematic)
    };
    let (near, far) = (at(0.0), at(90.0));
    assert_eq!((near.widen, far.widen), (1.0, 3.0));
    let (a, b) = (near.delta.rotation.log(), far.delta.rotation.log());
    assert!((b - 3.0 * a).norm() < 1e-9);
}

/// The shape initialisation: a shared per-person error (the same in every view) and shrinkage
/// towards the mean shape, (1 − λ) β + shared error, with the per-view noise off.
#[test]
fn body_init_shapes_shrink_to_the_mean_and_share_a_per_person_error() {
    let mut config = short("rig4", 1.0);
    config.body_init_noise.betas_sigma = 0.0;
    config.body_init_noise.betas_shrink = 0.4;
    config.body_init_noise.betas_person_sigma = 0.5;
    config.images = false;
    let sim = Simulation::new(config.clone(), body(), 6).unwrap();
    let f = sim.frame(0).unwrap();
    let mut views = 0;
    for obs in &f.frame.cameras {
        for det in &obs.people {
            let truth = f.truth.person(det.person_id).unwrap();
            let shared = observe::person_betas_error(
                det.person_id,
                truth.params.betas.len(),
                &config.body_init_noise,
                6,
            );
            let init = det.body_init.as_ref().unwrap();
            for ((b, s), got) in truth.params.betas.iter().zip(&shared).zip(&init.betas) {
                assert!(((0.6 * b + s) - f64::from(*got)).abs() < 1e-5);
            }
            views += 1;
        }
    }
    assert!(views >= 8);
}

/// The calibrated preset's rig: 4 cameras 8–11 m from the action centre at mixed heights,
/// 1920×1080, DUSt3R's 512×288, 2–4 people, every one 3–16 m from every camera.
#[test]
fn the_egohumans_rig_is_an_exocentric_rig_of_far_cameras() {
    for seed in 0..5 {
        let mut config = short("egohumans", 1.0);
        config.images = false;
        let sim = Simulation::new(config, body(), seed).unwrap();
        let f = sim.frame(0).unwrap();
        assert_eq!(sim.cameras().len(), 4);
        assert!((2..=4).contains(&f.truth.people.len()));
        assert_eq!(
            (sim.cameras()[0].width, sim.cameras()[0].height),
            (1920, 1080)
        );
        assert_eq!(f.frame.pointmaps[0].width, 512);
        for pose in &f.truth.camera_from_world {
            let centre = pose.inverse().translation;
            for person in &f.truth.people {
                let d = (person.keypoints[0] - centre).norm();
                assert!(
                    (3.0..16.0).contains(&d),
                    "seed {seed}: a person {d:.1} m away"
                );
            }
        }
    }
}
