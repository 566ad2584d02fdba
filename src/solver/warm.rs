//! Warm keypoints-only timestamps (DESIGN §2, two rates): the human terms on the last scene —
//! cameras, focals and α held — with every known person's body started from its previous
//! solution. People are matched by `person_id`; people the previous solution does not know
//! are left for the next timestamp with pointmaps.

use super::bodies::{fit_bodies, BodyFitOptions, BodyFitReport, BodyParamSet};
use super::cold::ColdSolution;
use super::humans::people_views;
use super::joint::cameras_of;
use super::SolverError;
use crate::body::{BodyModel, BodyParams};
use crate::observation::Frame;

/// The bodies of one keypoints-only timestamp.
#[derive(Debug, Clone)]
pub struct WarmSolution {
    pub person_ids: Vec<u32>,
    pub bodies: Vec<BodyParams>,
    pub report: BodyFitReport,
}

/// Solves a keypoints-only timestamp on `previous`'s scene, starting from its bodies.
pub fn solve_keypoints_only(
    model: &BodyModel,
    frame: &Frame,
    previous: &ColdSolution,
    previous_bodies: &[BodyParams],
) -> Result<WarmSolution, SolverError> {
    let views = people_views(
        &frame.cameras,
        &previous.crops,
        previous.problem.width,
        previous.problem.height,
    );
    let mut people = Vec::new();
    let mut bodies = Vec::new();
    for person in views {
        if let Some(k) = previous
            .person_ids
            .iter()
            .position(|id| *id == person.person_id)
        {
            bodies.push(previous_bodies[k].clone());
            people.push(person);
        }
    }
    let mut alpha = previous.alpha;
    let options = BodyFitOptions {
        params: BodyParamSet::ALL,
        fit_alpha: false,
        all_keypoints: true,
        weight: 5.0,
        max_iterations: 10,
        relative_tolerance: 1e-6,
    };
    let report = fit_bodies(
        model,
        &people,
        &mut bodies,
        &cameras_of(&previous.problem, &previous.scene),
        &mut alpha,
        &options,
    )?;
    Ok(WarmSolution {
        person_ids: people.iter().map(|p| p.person_id).collect(),
        bodies,
        report,
    })
}
