//! What a solve of one timestamp produces ([`ColdSolution`]), built in one place
//! ([`ColdSolution::measured`]) by the fast and reference cold solves and the warm joint solve,
//! with the objective they all end on ([`final_objective`]).

use nalgebra::Vector3;

use super::bodies::{BodyFitReport, BodyParamSet};
use super::humans::{people_views, HumanKernel, PersonViews, ShapePrior};
use super::init::WorldInit;
use super::joint::{cameras_of, JointReport};
use super::start::stage;
use super::{SolverError, SolverMode};
use crate::body::{BodyModel, BodyParams};
use crate::geometry::Se3;
use crate::observation::CameraObservation;
use crate::scene::{SceneProblem, SceneState};

/// The solution of one timestamp.
#[derive(Debug, Clone)]
pub struct ColdSolution {
    /// The solver that produced it.
    pub mode: SolverMode,
    /// Work done: reference mode, the Adam iterations; fast mode, stage 1's LM iterations plus
    /// the joint stages' sweeps.
    pub iterations: usize,
    /// The objective both modes end on (stage 3's: 5 · L_Humans over all 133 keypoints +
    /// L_Places, L_Humans with `human_kernel`) at the solution, whatever the ablation: the
    /// modes' common yardstick.
    pub final_objective: f64,
    /// L_Places (scene units, over `problem`'s grid) at the solution: `final_objective`'s
    /// scene part, kept so that nobody makes another pass over the pixels for it.
    pub final_places: f64,
    /// The pairs on the grid the scene is held on: every pixel after a cold solve, every
    /// [`WarmFullOptions::scene_stride`](super::warm_full::WarmFullOptions::scene_stride)-th
    /// pixel and row after a warm one.
    pub problem: SceneProblem,
    /// Each camera's crop (image → pointmap pixels).
    pub crops: Vec<[f64; 4]>,
    /// The scene at its own scale, in the reference camera's frame; metric = α × scene.
    pub scene: SceneState,
    /// α: metres per scene unit.
    pub alpha: f64,
    /// Bodies in the metric world, in `person_ids` order.
    pub person_ids: Vec<u32>,
    /// The solved bodies, one per `person_ids` entry.
    pub bodies: Vec<BodyParams>,
    /// The world initialisation the joint stages started from (cameras and people).
    pub init: WorldInit,
    /// α at initialisation.
    pub init_alpha: f64,
    /// The bodies at initialisation, in `person_ids` order.
    pub init_bodies: Vec<BodyParams>,
    /// The stages' reports. Reference mode: iterations and sweeps count Adam iterations, and
    /// the histories hold the stage's objective before each iteration and at its end.
    pub stage1: BodyFitReport,
    /// Stage 2 (+ the scene, cameras, focals and global orientations; body and feet keypoints).
    pub stage2: JointReport,
    /// Stage 3 (+ body and hand poses; all 133 keypoints).
    pub stage3: JointReport,
    /// The kernel on L_Humans this solution minimised ([`ColdOptions::human_kernel`]); the
    /// warm solves that start from it ([`super::warm`], [`super::warm_full`]) keep it, so a
    /// sequence solves every timestamp with its cold options' kernel.
    pub human_kernel: HumanKernel,
    /// The views whose left and right keypoints the solve exchanged
    /// ([`ColdOptions::left_right`]), as (person_id, camera index); empty in the reference
    /// mode and the warm solves, which take every detection as labelled.
    pub relabelled_views: Vec<(u32, usize)>,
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

    /// Person `person_id`'s body, if this solution placed them.
    pub fn body(&self, person_id: u32) -> Option<BodyParams> {
        self.person_ids
            .iter()
            .position(|p| *p == person_id)
            .and_then(|k| self.bodies.get(k).cloned())
    }

    /// The views of the people this solution placed, from a timestamp's detections (one
    /// observation per camera, in the solution's camera order) at the solution's crops.
    pub fn people_views(&self, cameras: &[CameraObservation]) -> Vec<PersonViews> {
        people_views(cameras, &self.crops, self.problem.pointmap_size())
            .into_iter()
            .filter(|p| self.person_ids.contains(&p.person_id))
            .collect()
    }

    /// The 17 COCO body joints of every body under `model`, metric world, in `person_ids`
    /// order: the metrics' `pred_joints`.
    pub fn coco17_joints(&self, model: &BodyModel) -> Result<Vec<Vec<Vector3<f64>>>, SolverError> {
        let coco: Vec<usize> = (0..crate::body::COCO17_COUNT).collect();
        self.bodies
            .iter()
            .map(|b| Ok(model.keypoints(b, &coco)?.positions))
            .collect()
    }
}

/// Where a solve ended: the scene, α and the people with their bodies, before the final
/// objective is measured.
pub(crate) struct SolvedState {
    /// The pairs on the grid the scene is held on.
    pub problem: SceneProblem,
    /// Each camera's crop (image → pointmap pixels).
    pub crops: Vec<[f64; 4]>,
    /// The scene at its own scale.
    pub scene: SceneState,
    /// Metres per scene unit.
    pub alpha: f64,
    /// The solved people's views, in the solution's person order.
    pub people: Vec<PersonViews>,
    /// Their bodies, one per `people` entry.
    pub bodies: Vec<BodyParams>,
    /// L_Places at this state when the solve's last pass measured it (`None`: measure it).
    pub places: Option<f64>,
}

/// How a solve got there: the solver, its work, where it started and the stages' reports.
pub(crate) struct SolveHistory {
    pub mode: SolverMode,
    pub iterations: usize,
    pub init: WorldInit,
    pub init_alpha: f64,
    pub init_bodies: Vec<BodyParams>,
    pub stage1: BodyFitReport,
    pub stage2: JointReport,
    pub stage3: JointReport,
    pub relabelled_views: Vec<(u32, usize)>,
}

impl ColdSolution {
    /// The solution at `state`, its final objective measured under `shape_prior` and `kernel`
    /// (the one constructor of every solve: cold in either mode, and warm).
    pub(crate) fn measured(
        model: &BodyModel,
        state: SolvedState,
        history: SolveHistory,
        shape_prior: ShapePrior,
        kernel: HumanKernel,
    ) -> Result<Self, SolverError> {
        let SolvedState {
            problem,
            crops,
            scene,
            alpha,
            people,
            bodies,
            places,
        } = state;
        let (final_objective, final_places) = final_objective(
            model,
            &people,
            &bodies,
            &problem,
            &scene,
            alpha,
            places,
            shape_prior,
            kernel,
        )?;
        Ok(ColdSolution {
            mode: history.mode,
            iterations: history.iterations,
            final_objective,
            final_places,
            problem,
            crops,
            scene,
            alpha,
            person_ids: people.iter().map(|p| p.person_id).collect(),
            bodies,
            init: history.init,
            init_alpha: history.init_alpha,
            init_bodies: history.init_bodies,
            stage1: history.stage1,
            stage2: history.stage2,
            stage3: history.stage3,
            human_kernel: kernel,
            relabelled_views: history.relabelled_views,
        })
    }
}

/// The objective both modes end on (stage 3's): 5 · L_Humans over all 133 keypoints (with
/// `kernel`, and the shape prior centred as `shape_prior` says) + L_Places at full resolution,
/// and its L_Places part (scene units). `places` is L_Places when it was already measured at
/// this state (e.g. by the last depth pass); without it a full pass over the pixels measures it.
#[allow(clippy::too_many_arguments, reason = "the solution's state")]
pub(crate) fn final_objective(
    model: &BodyModel,
    people: &[PersonViews],
    bodies: &[BodyParams],
    problem: &SceneProblem,
    scene: &SceneState,
    alpha: f64,
    places: Option<f64>,
    shape_prior: ShapePrior,
    kernel: HumanKernel,
) -> Result<(f64, f64), SolverError> {
    let places = places.unwrap_or_else(|| problem.objective(scene));
    let humans = super::bodies::human_objective(
        model,
        people,
        bodies,
        &cameras_of(problem, scene),
        alpha,
        &stage(BodyParamSet::ALL, 5.0, true, shape_prior, kernel),
    )?;
    Ok((places + humans, places))
}
