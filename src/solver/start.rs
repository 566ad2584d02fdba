//! The cold solve's shared prefix and vocabulary, used by both of its modes ([`super::cold`]'s
//! fast solver and [`super::reference`]'s Adam schedule): the scene alignment, world
//! initialisation and re-centring they start from ([`cold_start`]), the paper's ablations
//! ([`Ablation`]) and the release's stage options ([`stage`], [`STAGE2`]).

use nalgebra::Vector2;

use super::bodies::{BodyFitOptions, BodyParamSet};
use super::humans::{HumanKernel, PersonViews, ShapePrior};
use super::init::{initialise_world_with, AlphaInit, InitRecipe, WorldInit};
use super::joint::PlacesTerm;
use super::prepared::PreparedFrame;
use super::SolverError;
use crate::body::{BodyModel, BodyParams};
use crate::geometry::Sim3;
use crate::observation::PairPointmap;
use crate::scene::{align_fast, init_mst, FastOptions, SceneProblem, SceneState};

/// Stages 2 and 3 run on every this-many-th pixel and row before a full-resolution pass; the
/// cold start aligns the scene on that grid.
pub(crate) const COARSE_STRIDE: usize = 4;

/// Stage options of the release: factor on L_Humans, parameters, keypoints; the shape prior's
/// centre and the kernel on the keypoint terms.
pub(crate) fn stage(
    params: BodyParamSet,
    weight: f64,
    all_keypoints: bool,
    shape_prior: ShapePrior,
    kernel: HumanKernel,
) -> BodyFitOptions {
    BodyFitOptions {
        params,
        fit_alpha: true,
        all_keypoints,
        weight,
        shape_prior,
        kernel,
        ..BodyFitOptions::default()
    }
}

/// Stage 2 of the release: stage 1's parameters and the global orientations.
pub(crate) const STAGE2: BodyParamSet = BodyParamSet {
    global_orient: true,
    ..BodyParamSet::STAGE1
};

/// The paper's ablations of the joint optimisation (its Table 3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Ablation {
    /// The full method.
    #[default]
    Full,
    /// M1: the human loss detached from the scene and cameras: the cameras are the scene
    /// alignment's, and the bodies and α are fitted to them.
    Detached,
    /// M2: no L_Places: the people move the cameras, the pointmaps only initialise them.
    NoPlaces,
    /// L_Places in metres, as the release computes it (α · L_Places in scene units; see
    /// [`PlacesTerm`]): the release's exact objective.
    MetricPlaces,
}

impl Ablation {
    /// How L_Places enters the joint stages.
    pub fn places(self) -> PlacesTerm {
        match self {
            Ablation::Full => PlacesTerm::Scene,
            Ablation::Detached | Ablation::NoPlaces => PlacesTerm::Off,
            Ablation::MetricPlaces => PlacesTerm::Metric,
        }
    }
}

/// What both modes start from: the scene alignment, re-centred on the reference camera, the
/// world initialisation, and the people it placed with their bodies.
#[derive(Debug, Clone)]
pub(crate) struct ColdStart {
    pub problem: SceneProblem,
    pub crops: Vec<[f64; 4]>,
    /// The aligned scene in the reference camera's frame.
    pub scene: SceneState,
    pub init: WorldInit,
    /// The people the initialisation placed, with their bodies in the same order.
    pub people: Vec<PersonViews>,
    pub bodies: Vec<BodyParams>,
}

/// The shared prefix of both modes: scene alignment (the fast solver's: both modes start
/// from the same scene, so that they differ in the joint optimisation alone), world
/// initialisation, re-centring.
pub(crate) fn cold_start(
    model: &BodyModel,
    pointmaps: &[PairPointmap],
    prepared: &PreparedFrame,
    alpha_init: AlphaInit,
    recipe: InitRecipe,
) -> Result<ColdStart, SolverError> {
    let ids = &prepared.camera_ids;
    let problem = SceneProblem::new(ids, pointmaps)?;
    // The coarse grid only: the initialisation needs the cameras and focals, and the fast
    // joint stages go on on the same grid (the reference solves the full-resolution depths).
    let coarse = FastOptions {
        coarse_stride: COARSE_STRIDE,
        full_resolution: false,
        ..FastOptions::default()
    };
    let (mut scene, _) = align_fast(&problem, &init_mst(&problem)?, &coarse)?;
    let crops = prepared.crops.clone();
    let all_people = &prepared.people;
    let (cx, cy) = problem.principal_point();
    let init = initialise_world_with(
        model,
        all_people,
        &scene.focal,
        Vector2::new(cx, cy),
        Some(&scene.world_from_camera),
        0,
        ids,
        alpha_init,
        recipe,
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
        .iter()
        .filter(|p| init.people.iter().any(|(id, _)| *id == p.person_id))
        .cloned()
        .collect();
    let bodies: Vec<BodyParams> = people
        .iter()
        .map(|p| &p.person_id)
        .filter_map(|id| {
            init.people
                .iter()
                .find(|(pid, _)| pid == id)
                .map(|(_, p)| p.clone())
        })
        .collect();
    Ok(ColdStart {
        problem,
        crops,
        scene,
        init,
        people,
        bodies,
    })
}
