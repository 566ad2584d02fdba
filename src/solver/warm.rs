//! Warm keypoints-only timestamps (DESIGN §2, two rates): the human terms on the last scene —
//! cameras, focals and α held — with every known person's body started from its previous
//! solution. People are matched by `person_id`; people the previous solution does not know are
//! placed by similar triangles on the known cameras when asked, else left for later.

use nalgebra::Vector2;

use super::bodies::{fit_bodies_with_sets, BodyFitOptions, BodyFitReport, BodyParamSet};
use super::humans::{PersonViews, ShapePrior};
use super::init::place_person;
use super::joint::cameras_of;
use super::prepared::PreparedFrame;
use super::solution::ColdSolution;
use super::SolverError;
use crate::body::{BodyModel, BodyParams};
use crate::observation::Frame;

/// Options of a keypoints-only timestamp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WarmOptions {
    /// LM iterations at most.
    pub max_iterations: usize,
    /// Stop when an accepted step lowers the cost by less than this fraction.
    pub relative_tolerance: f64,
    /// Place people the scene does not know yet (else they are reported unsolved).
    pub place_newcomers: bool,
    /// Where the shape prior is centred.
    pub shape_prior: ShapePrior,
}

impl Default for WarmOptions {
    /// Four LM iterations: over a 300-timestamp rig4 sequence (`hsfm bench sequence`,
    /// pointmaps every 5 s) they bring the warm PA-MPJPE of the sampled timestamps to the
    /// independent cold solves' (0.026 m; two iterations 0.032 m, three 0.027 m).
    fn default() -> Self {
        Self {
            max_iterations: 4,
            relative_tolerance: 1e-6,
            place_newcomers: true,
            shape_prior: ShapePrior::default(),
        }
    }
}

/// The bodies of one keypoints-only timestamp.
#[derive(Debug, Clone)]
pub struct WarmSolution {
    /// Ids of the solved people, ascending.
    pub person_ids: Vec<u32>,
    /// One body per entry of `person_ids`, in the metric world.
    pub bodies: Vec<BodyParams>,
    /// People placed at this timestamp (not known before).
    pub new_people: Vec<u32>,
    /// People observed but not solved, with why.
    pub unsolved: Vec<(u32, String)>,
    /// What the body fit did.
    pub report: BodyFitReport,
    /// L_Humans (stage-3 weighting) after the fit; 0 without people.
    pub loss_humans: f64,
}

/// Solves a keypoints-only timestamp on `scene`'s cameras. `prepared` holds the timestamp's
/// detections on `scene`'s cameras and crops ([`PreparedFrame::on_solution`]); `known` gives a
/// person's previous body. L_Humans has the kernel `scene` was solved with (its
/// `human_kernel`).
pub fn solve_keypoints(
    model: &BodyModel,
    prepared: &PreparedFrame,
    scene: &ColdSolution,
    known: &dyn Fn(u32) -> Option<BodyParams>,
    options: &WarmOptions,
) -> Result<WarmSolution, SolverError> {
    scene
        .human_kernel
        .check()
        .map_err(SolverError::InvalidOptions)?;
    if !prepared.is_on(scene) {
        return Err(SolverError::WarmStart(
            "the detections were prepared on other cameras or crops than the scene's".into(),
        ));
    }
    let views = prepared.people.iter().cloned();
    let metric = cameras_of(&scene.problem, &scene.scene);
    let (cx, cy) = scene.problem.principal_point();
    let mut people: Vec<PersonViews> = Vec::new();
    let mut bodies = Vec::new();
    let mut new_people = Vec::new();
    let mut unsolved = Vec::new();
    for person in views {
        if person.views.iter().all(|v| v.score <= 0.0) {
            continue;
        }
        if let Some(body) = known(person.person_id) {
            bodies.push(body);
            people.push(person);
            continue;
        }
        let placed = if options.place_newcomers {
            place_person(
                model,
                &person,
                &scene.scene.focal,
                Vector2::new(cx, cy),
                &scene.scene.world_from_camera,
                scene.alpha,
            )?
        } else {
            None
        };
        match placed {
            Some(p) => {
                new_people.push(person.person_id);
                bodies.push(p);
                people.push(person);
            }
            None => unsolved.push((
                person.person_id,
                "not placeable: no view with a usable body initialisation".to_string(),
            )),
        }
    }
    // A person's shape does not change between timestamps: known people keep the betas of
    // the last joint solve (cold or warm, which re-estimate them with the scene), newcomers
    // fit theirs.
    // Holding them drops 10 parameters that couple with every other one, the densest part of
    // each person's normal equations (rig4 keypoints-only timestamp 4.5 → 3.7 ms).
    let sets: Vec<BodyParamSet> = people
        .iter()
        .map(|p| {
            if new_people.contains(&p.person_id) {
                BodyParamSet::ALL
            } else {
                BodyParamSet {
                    betas: false,
                    ..BodyParamSet::ALL
                }
            }
        })
        .collect();
    let fit = BodyFitOptions {
        params: BodyParamSet::ALL,
        fit_alpha: false,
        all_keypoints: true,
        weight: 5.0,
        max_iterations: options.max_iterations,
        relative_tolerance: options.relative_tolerance,
        shape_prior: options.shape_prior,
        kernel: scene.human_kernel,
    };
    let report = fit_bodies_with_sets(
        model,
        &people,
        &mut bodies,
        &metric,
        scene.alpha,
        &fit,
        &sets,
    )?;
    // The fit tracks this very objective (same options) at its accepted solution.
    let loss_humans = if people.is_empty() {
        0.0
    } else {
        report.final_cost
    };
    Ok(WarmSolution {
        person_ids: people.iter().map(|p| p.person_id).collect(),
        bodies,
        new_people,
        unsolved,
        report,
        loss_humans,
    })
}

/// Solves a keypoints-only timestamp on `previous`'s scene, starting from `previous_bodies`
/// (in `previous.person_ids` order); the frame's cameras must be in the scene's order, and
/// newcomers are left out.
pub fn solve_keypoints_only(
    model: &BodyModel,
    frame: &Frame,
    previous: &ColdSolution,
    previous_bodies: &[BodyParams],
) -> Result<WarmSolution, SolverError> {
    let known = |id: u32| {
        previous
            .person_ids
            .iter()
            .position(|p| *p == id)
            .and_then(|k| previous_bodies.get(k).cloned())
    };
    solve_keypoints(
        model,
        &PreparedFrame::on_solution(frame, previous),
        previous,
        &known,
        &WarmOptions {
            place_newcomers: false,
            ..WarmOptions::default()
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::humans::people_views;

    /// Known people keep their betas (their shape is the last joint solve's) while their pose
    /// and translation follow the keypoints; a newcomer, placed at this timestamp, fits its
    /// betas too.
    #[test]
    fn known_people_keep_their_betas_and_newcomers_fit_theirs() {
        let model = BodyModel::open_body().unwrap();
        let mut config = crate::sim::SimConfig::preset("rig4").unwrap();
        config.seconds = 1.0;
        config.pointmap_every_s = 0.0;
        config.images = false;
        config.pointmap_size = crate::sim::PointmapSize::Fixed {
            width: 64,
            height: 36,
        };
        let sim = crate::sim::Simulation::new(config, &model, 0).unwrap();
        let scene = crate::solver::cold::solve_cold(
            &model,
            &sim.frame(0).unwrap().frame,
            &crate::solver::cold::ColdOptions::default(),
        )
        .unwrap();
        let frame = sim.frame(3).unwrap().frame;
        let newcomer = scene.person_ids[0];
        let known = |id: u32| {
            (id != newcomer)
                .then(|| scene.person_ids.iter().position(|p| *p == id))
                .flatten()
                .map(|k| scene.bodies[k].clone())
        };
        // The newcomer's placement, as solve_keypoints makes it.
        let views = people_views(&frame.cameras, &scene.crops, scene.problem.pointmap_size());
        let (cx, cy) = scene.problem.principal_point();
        let placed = place_person(
            &model,
            views.iter().find(|p| p.person_id == newcomer).unwrap(),
            &scene.scene.focal,
            Vector2::new(cx, cy),
            &scene.scene.world_from_camera,
            scene.alpha,
        )
        .unwrap()
        .unwrap();
        let warm = solve_keypoints(
            &model,
            &PreparedFrame::on_solution(&frame, &scene),
            &scene,
            &known,
            &WarmOptions::default(),
        )
        .unwrap();
        assert_eq!(warm.new_people, vec![newcomer]);
        assert!(warm.report.final_cost < warm.report.initial_cost);
        for (id, body) in warm.person_ids.iter().zip(&warm.bodies) {
            let k = scene.person_ids.iter().position(|p| p == id).unwrap();
            if *id == newcomer {
                assert!(
                    body.betas
                        .iter()
                        .zip(&placed.betas)
                        .any(|(a, b)| (a - b).abs() > 1e-6),
                    "newcomer's betas held"
                );
            } else {
                assert_eq!(
                    body.betas, scene.bodies[k].betas,
                    "person {id}'s betas moved"
                );
                assert!(
                    (body.transl - scene.bodies[k].transl).norm() > 1e-6,
                    "person {id} did not move"
                );
            }
        }
    }
}
