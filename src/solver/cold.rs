//! A cold solve of one timestamp with the fast solver, the release's three stages in order:
//! scene alignment, world initialisation, stage 1 (bodies and α, cameras held), stage 2 (+ the
//! scene, cameras, focals, global orientations; body and feet keypoints), stage 3 (+ body and
//! hand poses; all 133 keypoints).

use nalgebra::Vector2;

use super::bodies::{fit_bodies, BodyFitOptions, BodyFitReport, BodyParamSet};
use super::humans::{people_views, PersonViews};
use super::init::{initialise_world, WorldInit};
use super::joint::{cameras_of, solve_joint_stage, JointOptions, JointReport};
use super::SolverError;
use crate::body::{BodyModel, BodyParams};
use crate::geometry::{Se3, Sim3};
use crate::observation::Frame;
use crate::scene::{align_fast, init_mst, FastOptions, SceneProblem, SceneState};

/// Stages 2 and 3 run on every this-many-th pixel and row before a full-resolution pass.
const COARSE_STRIDE: usize = 4;

/// The solution of one timestamp.
#[derive(Debug, Clone)]
pub struct ColdSolution {
    pub problem: SceneProblem,
    /// Each camera's crop (image → pointmap pixels).
    pub crops: Vec<[f64; 4]>,
    /// The scene at its own scale, in the reference camera's frame; metric = α × scene.
    pub scene: SceneState,
    pub alpha: f64,
    /// Bodies in the metric world, in `person_ids` order.
    pub person_ids: Vec<u32>,
    pub bodies: Vec<BodyParams>,
    pub init: WorldInit,
    pub init_alpha: f64,
    pub init_bodies: Vec<BodyParams>,
    pub stage1: BodyFitReport,
    pub stage2: JointReport,
    pub stage3: JointReport,
}

impl ColdSolution {
    /// Metric `camera_from_world` per camera.
    pub fn camera_from_world(&self) -> Vec<Se3> {
        self.scene
            .world_from_camera
            .iter()
            .map(|c| Se3::new(c.rotation, self.alpha * c.translation).inverse())
            .collect()
    }
}

/// Each camera's crop, from a pair in which it is the first view.
pub fn crops_from_pointmaps(camera_ids: &[String], frame: &Frame) -> Vec<[f64; 4]> {
    camera_ids
        .iter()
        .map(|id| {
            frame
                .pointmaps
                .iter()
                .find(|p| &p.camera_i == id)
                .map_or([1.0, 1.0, 0.0, 0.0], |p| p.crop.map(f64::from))
        })
        .collect()
}

/// Stage options of the release: factor on L_Humans, parameters, keypoints.
fn stage(params: BodyParamSet, weight: f64, all_keypoints: bool) -> BodyFitOptions {
    BodyFitOptions {
        params,
        fit_alpha: true,
        all_keypoints,
        weight,
        ..BodyFitOptions::default()
    }
}

/// The paper's ablations of the joint optimisation (its Table 3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Ablation {
    /// The full method.
    #[default]
    Full,
    /// M1: the human loss detached from the scene and cameras: the cameras are the scene
    /// alignment's, and the bodies and α are fitted to them.
    Detached,
    /// M2: no L_Places: the people move the cameras, the pointmaps only initialise them.
    NoPlaces,
}

/// Solves one timestamp from scratch with the fast solver.
pub fn solve_cold(model: &BodyModel, frame: &Frame) -> Result<ColdSolution, SolverError> {
    solve_cold_with(model, frame, Ablation::Full)
}

/// [`solve_cold`] with an ablation.
pub fn solve_cold_with(
    model: &BodyModel,
    frame: &Frame,
    ablation: Ablation,
) -> Result<ColdSolution, SolverError> {
    let ids: Vec<String> = frame.cameras.iter().map(|c| c.camera_id.clone()).collect();
    let problem = SceneProblem::new(&ids, &frame.pointmaps)?;
    let (mut scene, _) = align_fast(&problem, &init_mst(&problem)?, &FastOptions::default())?;
    let crops = crops_from_pointmaps(&ids, frame);
    let all_people = people_views(&frame.cameras, &crops, problem.width, problem.height);
    let (cx, cy) = problem.principal_point();
    let init = initialise_world(
        model,
        &all_people,
        &scene.focal,
        Vector2::new(cx, cy),
        Some(&scene.world_from_camera),
        0,
        &ids,
    )?;
    // The world frame becomes the reference camera's (a rigid change: L_Places is unchanged).
    let to_ref = scene.world_from_camera[0].inverse();
    scene.world_from_camera = scene
        .world_from_camera
        .iter()
        .map(|c| to_ref.compose(c))
        .collect();
    scene.world_from_pair = scene
        .world_from_pair
        .iter()
        .map(|t| Sim3::from_se3(&to_ref).compose(t))
        .collect();
    let people: Vec<PersonViews> = all_people
        .into_iter()
        .filter(|p| init.people.iter().any(|(id, _)| *id == p.person_id))
        .collect();
    let person_ids: Vec<u32> = people.iter().map(|p| p.person_id).collect();
    let mut bodies: Vec<BodyParams> = person_ids
        .iter()
        .filter_map(|id| {
            init.people
                .iter()
                .find(|(pid, _)| pid == id)
                .map(|(_, p)| p.clone())
        })
        .collect();
    let init_bodies = bodies.clone();
    let mut alpha = init.alpha;
    let init_alpha = alpha;
    let stage1 = fit_bodies(
        model,
        &people,
        &mut bodies,
        &cameras_of(&problem, &scene),
        &mut alpha,
        &stage(BodyParamSet::STAGE1, 5.0, false),
    )?;
    let (stage2, stage3) = match ablation {
        Ablation::Detached => {
            // Stages 2–3 on the bodies alone, cameras held where the scene put them.
            let cameras = cameras_of(&problem, &scene);
            let s2 = fit_bodies(
                model,
                &people,
                &mut bodies,
                &cameras,
                &mut alpha,
                &stage(STAGE2, 10.0, false),
            )?;
            let s3 = fit_bodies(
                model,
                &people,
                &mut bodies,
                &cameras,
                &mut alpha,
                &stage(BodyParamSet::ALL, 5.0, true),
            )?;
            let report = |r: &BodyFitReport| JointReport {
                sweeps: r.iterations,
                objective_history: vec![r.initial_cost, r.final_cost],
            };
            (report(&s2), report(&s3))
        }
        Ablation::Full | Ablation::NoPlaces => joint_stages(
            model,
            &people,
            &mut bodies,
            &problem,
            &mut scene,
            &mut alpha,
            ablation != Ablation::NoPlaces,
        )?,
    };
    Ok(ColdSolution {
        problem,
        crops,
        scene,
        alpha,
        person_ids,
        bodies,
        init,
        init_alpha,
        init_bodies,
        stage1,
        stage2,
        stage3,
    })
}

/// Stage 2 of the release: stage 1's parameters and the global orientations.
const STAGE2: BodyParamSet = BodyParamSet {
    global_orient: true,
    ..BodyParamSet::STAGE1
};

/// Stages 2 and 3 of the joint problem (with L_Places unless `places` is off, the ablation M2):
/// on every 4th pixel and row (the scene terms still pool ~10⁴ pixels per pair side), then the
/// full-resolution depths and one last full-resolution sweep.
fn joint_stages(
    model: &BodyModel,
    people: &[PersonViews],
    bodies: &mut [BodyParams],
    problem: &SceneProblem,
    scene: &mut SceneState,
    alpha: &mut f64,
    places: bool,
) -> Result<(JointReport, JointReport), SolverError> {
    let joint = |bodies: BodyFitOptions| JointOptions {
        bodies,
        max_sweeps: 10,
        lm_iterations: 20,
        relative_tolerance: 1e-4,
        places,
    };
    let (coarse, kept) = problem.subsampled(COARSE_STRIDE);
    let mut coarse_scene = SceneState {
        depth: scene
            .depth
            .iter()
            .map(|d| kept.iter().map(|&k| d[k]).collect())
            .collect(),
        ..scene.clone()
    };
    let stage2 = solve_joint_stage(
        model,
        people,
        bodies,
        &coarse,
        &mut coarse_scene,
        alpha,
        &joint(stage(STAGE2, 10.0, false)),
    )?;
    let mut stage3 = solve_joint_stage(
        model,
        people,
        bodies,
        &coarse,
        &mut coarse_scene,
        alpha,
        &joint(stage(BodyParamSet::ALL, 5.0, true)),
    )?;
    // Carry the cameras, focals and pairs up; each view's depths keep their coarse change of scale.
    let depth_scale: Vec<f64> = (0..problem.num_cameras())
        .map(|v| {
            let log_ratio: f64 = kept
                .iter()
                .enumerate()
                .map(|(i, &k)| (coarse_scene.depth[v][i] / scene.depth[v][k]).ln())
                .sum::<f64>()
                / kept.len() as f64;
            log_ratio.exp()
        })
        .collect();
    scene.world_from_camera = coarse_scene.world_from_camera;
    scene.focal = coarse_scene.focal;
    scene.world_from_pair = coarse_scene.world_from_pair;
    for (d, s) in scene.depth.iter_mut().zip(&depth_scale) {
        d.iter_mut().for_each(|x| *x *= s);
    }
    scene.depth = (0..problem.num_cameras())
        .map(|v| crate::scene::fast::depth_pass(problem, scene, v))
        .collect();
    let last = solve_joint_stage(
        model,
        people,
        bodies,
        problem,
        scene,
        alpha,
        &JointOptions {
            max_sweeps: 1,
            ..joint(stage(BodyParamSet::ALL, 5.0, true))
        },
    )?;
    stage3.sweeps += last.sweeps;
    stage3.objective_history.extend(last.objective_history);
    Ok((stage2, stage3))
}
