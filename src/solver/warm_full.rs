//! A warm joint solve: new pointmaps on a rig already solved. The joint problem of a cold
//! solve's stages 2 and 3 (people, places, cameras, α), started from the previous solution
//! instead of a fresh scene alignment and world initialisation, with a smaller budget.
//!
//! The new pairs are placed in the previous world in closed form (each pair's similarity from
//! its points to the previous scene's, weighted Umeyama), the depths follow in closed form, and
//! short coarse joint stages move everything together. The world frame and the metric scale
//! carry over, so a sequence needs no re-anchoring between joint solves.

use super::bodies::BodyFitReport;
use super::cold::{joint_stages, ColdSolution, JointSchedule};
use super::humans::{PersonViews, ShapePrior};
use super::init::{InitSource, WorldInit};
use super::joint::{JointFocals, PlacesTerm};
use super::prepared::{crops_from_pointmaps, PreparedFrame};
use super::solution::{SolveHistory, SolvedState};
use super::warm::{solve_keypoints, WarmOptions, WarmSolution};
use super::{SolverError, SolverMode};
use crate::body::{BodyModel, BodyParams};
use crate::geometry::umeyama_sim3;
use crate::observation::PairPointmap;
use crate::scene::{SceneProblem, SceneState};
use rayon::prelude::*;

/// The budget of a warm joint solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WarmFullOptions {
    /// Stage 2 (global orientations and shapes, body and feet keypoints, weight 10) before
    /// stage 3, as in a cold solve: it moves the cameras with the people's torsos and legs
    /// before the hands and faces enter. Without it the warm solutions trailed independent
    /// cold solves on every camera metric (rig4, 300 timestamps, pointmaps every 0.5 s,
    /// sampled TE / s-TE / AE: 0.099 m / 0.076 m / 1.74° without, 0.092 / 0.063 / 1.51° with;
    /// cold 0.092 / 0.071 / 1.57°), for about 10 ms of the warm joint solve's time.
    pub stage2: bool,
    /// Coarse sweeps of each stage, at most.
    pub sweeps: usize,
    /// LM iterations of the camera–α–body block per sweep.
    pub lm_iterations: usize,
    /// One last sweep on the scene's grid (`scene_stride`; the cold solve's polish at full
    /// resolution; there it costs about as much as the coarse sweeps together).
    pub full_resolution_sweep: bool,
    /// Every this-many-th pointmap pixel and row enters the pairs' closed-form placement.
    pub placement_stride: usize,
    /// The depth pass on the scene's grid after the coarse stages: Newton iterations per pixel
    /// at most, and the relative step that ends them (the depths start from the coarse
    /// solve's, so a few suffice).
    pub depth_iterations: usize,
    /// The relative Newton step that ends a pixel's depth iterations in that pass.
    pub depth_tolerance: f64,
    /// Every body keeps its betas: a known person's from the solve that last fitted them, a
    /// newcomer's from the keypoints step that placed it. Off by default: with stage 2 the
    /// free shapes do better. Without stage 2, holding them kept the metric scale from
    /// creeping between joint solves (rig4, 300 timestamps, pointmaps every 0.5 s: TE 0.099 m
    /// free, 0.096 held); with it, sampled W-MPJPE / PA-MPJPE / TE are 0.060 / 0.027 / 0.092
    /// free and 0.061 / 0.028 / 0.092 held, and with pointmaps every 5 s 0.059 / 0.027 / 0.084
    /// free and 0.061 / 0.029 / 0.085 held.
    pub hold_betas: bool,
    /// Where the shape prior is centred.
    pub shape_prior: ShapePrior,
    /// The scene is held on every this-many-th pointmap pixel and row (1 = every pixel): the
    /// solution's depth maps, and so its cloud, are on that grid. With 1, 2 or 4 the cameras,
    /// α and bodies do not depend on it (the coarse stages run on every 4th pixel and row
    /// either way, and each pixel's depth is its own 1-D problem; another stride moves the
    /// coarse grid to its own), but the new pointmaps' copy and the final depth pass shrink
    /// with its square. Default 2: the node's cloud takes every 2nd pixel.
    pub scene_stride: usize,
}

impl Default for WarmFullOptions {
    fn default() -> Self {
        Self {
            stage2: true,
            sweeps: 1,
            lm_iterations: 5,
            full_resolution_sweep: false,
            placement_stride: 4,
            depth_iterations: 4,
            depth_tolerance: 1e-4,
            hold_betas: false,
            shape_prior: ShapePrior::default(),
            scene_stride: 2,
        }
    }
}

/// What a warm joint solve produced: the new joint solution and who was placed or left out.
#[derive(Debug, Clone)]
pub struct WarmFullSolution {
    /// The new joint solution, in the previous solution's world frame and metric scale.
    pub full: ColdSolution,
    /// People placed at this timestamp (not known before).
    pub new_people: Vec<u32>,
    /// People observed but not solved, with why.
    pub unsolved: Vec<(u32, String)>,
}

/// Solves a timestamp with new pointmaps from `previous`. `cameras` are the observations in
/// `previous`'s camera order (an empty observation for a silent camera); `known` gives a
/// person's latest body. The pointmaps must cover `previous`'s cameras at its resolution
/// (otherwise an error: the caller solves cold; [`SceneProblem::new`] refuses a camera in no
/// pair). L_Humans keeps `previous`'s kernel (its `human_kernel`), which the new solution
/// carries on.
pub fn solve_warm_full(
    model: &BodyModel,
    prepared: &PreparedFrame,
    pointmaps: &[PairPointmap],
    previous: &ColdSolution,
    known: &dyn Fn(u32) -> Option<BodyParams>,
    options: &WarmFullOptions,
) -> Result<WarmFullSolution, SolverError> {
    let ids = &previous.problem.camera_ids;
    if &prepared.camera_ids != ids {
        return Err(SolverError::WarmStart(
            "the detections were prepared on other cameras than the previous scene's".into(),
        ));
    }
    let problem = SceneProblem::on_grid(ids, pointmaps, options.scene_stride)?;
    if problem.pointmap_size() != previous.problem.pointmap_size() {
        let (new, old) = (problem.pointmap_size(), previous.problem.pointmap_size());
        return Err(SolverError::WarmStart(format!(
            "new pointmaps are {}×{}, the previous scene's {}×{}",
            new.0, new.1, old.0, old.1
        )));
    }
    // The people first, on the previous cameras: known bodies updated, newcomers placed.
    let WarmSolution {
        person_ids,
        mut bodies,
        new_people,
        unsolved,
        ..
    } = if prepared.is_on(previous) {
        solve_keypoints(model, prepared, previous, known, &WarmOptions::default())?
    } else {
        // The new pointmaps' crops differ from the previous scene's: the keypoints step runs
        // on the previous cameras, so at their crops.
        let on_previous =
            prepared.at_crops(previous.crops.clone(), previous.problem.pointmap_size());
        solve_keypoints(
            model,
            &on_previous,
            previous,
            known,
            &WarmOptions::default(),
        )?
    };
    let crops = crops_from_pointmaps(ids, pointmaps);
    if crops != prepared.crops || problem.pointmap_size() != prepared.pointmap_size {
        return Err(SolverError::WarmStart(
            "the detections were prepared at other crops than the new pointmaps'".into(),
        ));
    }
    let people: Vec<PersonViews> = person_ids
        .iter()
        .filter_map(|id| prepared.people.iter().find(|p| p.person_id == *id).cloned())
        .collect();
    if people.len() != person_ids.len() {
        return Err(SolverError::WarmStart(
            "a solved person has no views at the new pointmaps' crops".into(),
        ));
    }
    let (mut scene, mut alpha) = place_pairs(&problem, previous, options.placement_stride)?;
    let start_bodies = bodies.clone();
    let start_alpha = alpha;
    let start_cameras = scene.world_from_camera.clone();
    let schedule = JointSchedule {
        stage2: options.stage2,
        coarse_sweeps: options.sweeps,
        lm_iterations: options.lm_iterations,
        full_resolution_sweep: options.full_resolution_sweep,
        depth_iterations: options.depth_iterations,
        depth_tolerance: options.depth_tolerance,
        hold_betas: options.hold_betas,
        shape_prior: options.shape_prior,
    };
    let (stage2, stage3, places) = joint_stages(
        model,
        &people,
        &mut bodies,
        &problem,
        &mut scene,
        &mut alpha,
        PlacesTerm::Scene,
        // A rig's focals do not change: they stay at the cold solve's.
        JointFocals::Held,
        &schedule,
        previous.human_kernel,
    )?;
    // The "initialisation" of a warm solve is where it started: the previous cameras and the
    // people as the keypoints-only step left them.
    let init = WorldInit {
        world_from_camera: start_cameras,
        alpha: start_alpha,
        people: person_ids
            .iter()
            .copied()
            .zip(start_bodies.clone())
            .collect(),
        source: InitSource::Scene,
        anchor: previous.init.anchor,
        alpha_bumps: 0,
    };
    let full = ColdSolution::measured(
        model,
        SolvedState {
            problem,
            crops,
            scene,
            alpha,
            people,
            bodies,
            places: Some(places),
        },
        SolveHistory {
            mode: SolverMode::Fast,
            iterations: stage3.sweeps,
            init,
            init_alpha: start_alpha,
            init_bodies: start_bodies,
            stage1: BodyFitReport {
                iterations: 0,
                initial_cost: f64::NAN,
                final_cost: f64::NAN,
            },
            stage2,
            stage3,
            relabelled_views: Vec::new(),
        },
        options.shape_prior,
        previous.human_kernel,
    )?;
    Ok(WarmFullSolution {
        full,
        new_people,
        unsolved,
    })
}

/// Each view's depths on `to`'s grid from `from`'s: a pixel takes the depth of the pixel of
/// `from`'s grid at or up and left of it (the same pixel where both grids hold it).
fn depths_on_grid(from: &SceneProblem, depth: &[Vec<f64>], to: &SceneProblem) -> Vec<Vec<f64>> {
    if (from.stride, from.width, from.height) == (to.stride, to.width, to.height) {
        return depth.to_vec();
    }
    let source = |px: usize| {
        let (x, y) = to.grid_position(px);
        let (gx, gy) = (
            (x / from.stride).min(from.width.saturating_sub(1)),
            (y / from.stride).min(from.height.saturating_sub(1)),
        );
        gy * from.width + gx
    };
    let index: Vec<usize> = (0..to.num_pixels()).map(source).collect();
    depth
        .iter()
        .map(|d| index.iter().map(|&k| d[k]).collect())
        .collect()
}

/// The new pairs in the previous world: each pair's similarity maps its points (both sides)
/// onto the previous scene's points at the same pixels; then the gauge (pair scales'
/// geometric mean) is restored, α absorbing the change so that the metric world stays. The
/// depths stay the previous ones (the joint stage solves them), taken to the new problem's
/// grid. `stride` is in pointmap pixels. Returns the scene and α.
fn place_pairs(
    problem: &SceneProblem,
    previous: &ColdSolution,
    stride: usize,
) -> Result<(SceneState, f64), SolverError> {
    // Samples every `stride`-th pointmap pixel that both grids hold.
    let step = (stride.max(1) / problem.stride).max(1);
    let old = &previous.scene;
    // One independent fit per pair: in parallel, each on its own (the same bits on any
    // thread count).
    let world_from_pair = problem
        .pairs
        .par_iter()
        .map(|pair| {
            let (mut source, mut target, mut weights) = (Vec::new(), Vec::new(), Vec::new());
            for side in 0..2 {
                let (v, pts, w) = pair.side(side);
                for y in (0..problem.height).step_by(step) {
                    for x in (0..problem.width).step_by(step) {
                        let px = y * problem.width + x;
                        let (mx, my) = problem.grid_position(px);
                        let Some(old_px) = previous.problem.grid_index(mx, my) else {
                            continue;
                        };
                        let target_point = previous.problem.world_point(old, v, old_px);
                        if w[px] > 0.0 && target_point.iter().all(|c| c.is_finite()) {
                            let [a, b, c] = pts[px];
                            source.push(nalgebra::Vector3::new(
                                f64::from(a),
                                f64::from(b),
                                f64::from(c),
                            ));
                            target.push(target_point);
                            weights.push(f64::from(w[px]));
                        }
                    }
                }
            }
            umeyama_sim3(&source, &target, Some(&weights)).map_err(|e| {
                SolverError::WarmStart(format!(
                    "placing pair ({}, {}) in the previous scene: {e}",
                    problem.camera_ids[pair.i], problem.camera_ids[pair.j]
                ))
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut scene = SceneState {
        world_from_camera: old.world_from_camera.clone(),
        focal: old.focal.clone(),
        depth: depths_on_grid(&previous.problem, &old.depth, problem),
        world_from_pair,
    };
    let before = SceneProblem::pair_scale_geometric_mean(&scene);
    SceneProblem::normalise_gauge(&mut scene);
    let after = SceneProblem::pair_scale_geometric_mean(&scene);
    // The world was scaled by after / before; metric = α × scene keeps the metric world.
    let alpha = previous.alpha * before / after;
    // The depths start from the previous ones (the joint stage solves them on its coarse grid,
    // then on the scene's).
    Ok((scene, alpha))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::COCO17_COUNT;
    use crate::metrics::w_mpjpe_errors;
    use crate::sim::{PointmapSize, SimConfig, SimFrame, Simulation};
    use crate::solver::cold::{solve_cold, ColdOptions};

    fn rig(model: &BodyModel, width: u32, height: u32, seed: u64) -> Simulation<'_> {
        let mut config = SimConfig::preset("rig4").expect("preset");
        config.pointmap_size = PointmapSize::Fixed { width, height };
        config.seconds = 1.0;
        config.fps = 10.0;
        config.pointmap_every_s = 0.5;
        config.images = false;
        Simulation::new(config, model, seed).expect("sim")
    }

    fn mean_w_mpjpe(model: &BodyModel, s: &ColdSolution, f: &SimFrame) -> f64 {
        let coco: Vec<usize> = (0..COCO17_COUNT).collect();
        let pred: Vec<_> = s
            .bodies
            .iter()
            .map(|p| model.keypoints(p, &coco).expect("keypoints").positions)
            .collect();
        let truth: Vec<_> = s
            .person_ids
            .iter()
            .map(|id| f.truth.person(*id).expect("truth").coco17())
            .collect();
        let e = w_mpjpe_errors(
            &s.camera_from_world(),
            &f.truth.camera_from_world,
            &pred,
            &truth,
        )
        .expect("w-mpjpe");
        e.iter().sum::<f64>() / e.len() as f64
    }

    /// A cold solve of the first timestamp of a 64×36 rig4 and the next timestamp with
    /// pointmaps.
    fn cold_then_next_pointmaps(model: &BodyModel, seed: u64) -> (ColdSolution, SimFrame) {
        let sim = rig(model, 64, 36, seed);
        let first = solve_cold(
            model,
            &sim.frame(0).expect("frame").frame,
            &ColdOptions::default(),
        )
        .expect("cold");
        let k = (1..sim.num_frames())
            .find(|&k| sim.has_pointmaps(k))
            .expect("a second pointmap timestamp");
        (first, sim.frame(k).expect("frame"))
    }

    /// The warm joint solve of `frame` from `previous` (known people: `previous`'s).
    fn warm_from(
        model: &BodyModel,
        previous: &ColdSolution,
        frame: &crate::observation::Frame,
        options: &WarmFullOptions,
    ) -> WarmFullSolution {
        let known = |id: u32| previous.body(id);
        let prepared =
            PreparedFrame::at_pointmaps(frame, &previous.problem.camera_ids, &frame.pointmaps);
        solve_warm_full(
            model,
            &prepared,
            &frame.pointmaps,
            previous,
            &known,
            options,
        )
        .expect("warm")
    }

    /// Depths taken between grids: to a coarser grid, the same pixels' values; to a finer one,
    /// each pixel the value of the held pixel at or up and left of it, the last row and column
    /// of an odd size included.
    #[test]
    fn depths_move_between_grids_by_pointmap_position() {
        let shell = |stride: usize| SceneProblem {
            camera_ids: vec!["a".into(), "b".into()],
            width: 5usize.div_ceil(stride),
            height: 3usize.div_ceil(stride),
            stride,
            principal_point: (2.5, 1.5),
            pairs: Vec::new(),
        };
        let (full, half) = (shell(1), shell(2));
        let depth: Vec<Vec<f64>> = vec![(0..15).map(f64::from).collect(), vec![7.0; 15]];
        let down = depths_on_grid(&full, &depth, &half);
        assert_eq!(down[0], vec![0.0, 2.0, 4.0, 10.0, 12.0, 14.0]);
        assert_eq!(down[1], vec![7.0; 6]);
        let up = depths_on_grid(&half, &down, &full);
        #[rustfmt::skip]
        let expected = vec![
            0.0, 0.0, 2.0, 2.0, 4.0,
            0.0, 0.0, 2.0, 2.0, 4.0,
            10.0, 10.0, 12.0, 12.0, 14.0,
        ];
        assert_eq!(up[0], expected);
        assert_eq!(depths_on_grid(&half, &down, &half), down);
    }

    /// A warm joint solve has the same bits on any thread count, like a cold one.
    #[test]
    fn a_warm_joint_solve_is_deterministic_on_any_thread_count() {
        let model = BodyModel::open_body().expect("open body");
        let (first, f) = cold_then_next_pointmaps(&model, 3);
        let on = |threads: usize| {
            crate::parallel::on_threads(threads, || {
                warm_from(&model, &first, &f.frame, &WarmFullOptions::default())
            })
        };
        let a = on(1);
        for b in [on(2), on(3), on(2)] {
            assert_eq!(a.full.alpha.to_bits(), b.full.alpha.to_bits());
            assert_eq!(a.full.camera_from_world(), b.full.camera_from_world());
            assert_eq!(a.full.scene, b.full.scene);
            assert_eq!(a.full.bodies, b.full.bodies);
        }
    }

    /// The scene grid decides which depths a warm solve holds, nothing else: over three
    /// timestamps (each warm solve from the previous one's, on its own grid), grids 2 and 4
    /// give the full grid's cameras, focals, α and bodies to the bit, and its depths at every
    /// pixel they hold.
    #[test]
    fn the_scene_grid_changes_which_depths_are_held_not_the_solution() {
        let model = BodyModel::open_body().expect("open body");
        let mut config = SimConfig::preset("rig4").expect("preset");
        config.pointmap_size = PointmapSize::Fixed {
            width: 64,
            height: 36,
        };
        (config.seconds, config.fps, config.pointmap_every_s) = (1.0, 10.0, 0.4);
        config.images = false;
        let sim = Simulation::new(config, &model, 5).expect("sim");
        let stamps: Vec<usize> = (0..sim.num_frames())
            .filter(|&k| sim.has_pointmaps(k))
            .collect();
        assert!(stamps.len() >= 3, "{stamps:?}");
        let frames: Vec<SimFrame> = stamps
            .iter()
            .map(|&k| sim.frame(k).expect("frame"))
            .collect();
        let first = solve_cold(&model, &frames[0].frame, &ColdOptions::default()).expect("cold");
        let sequence = |scene_stride: usize| {
            let options = WarmFullOptions {
                scene_stride,
                ..WarmFullOptions::default()
            };
            let mut previous = first.clone();
            let mut out = Vec::new();
            for f in &frames[1..] {
                let warm = warm_from(&model, &previous, &f.frame, &options);
                previous = warm.full.clone();
                out.push(warm.full);
            }
            out
        };
        let full = sequence(1);
        for stride in [2, 4] {
            for (a, b) in full.iter().zip(sequence(stride)) {
                assert_eq!((b.problem.stride, b.problem.width), (stride, 64 / stride));
                assert_eq!(a.alpha.to_bits(), b.alpha.to_bits(), "grid {stride}");
                assert_eq!(
                    a.camera_from_world(),
                    b.camera_from_world(),
                    "grid {stride}"
                );
                assert_eq!(a.scene.focal, b.scene.focal);
                assert_eq!(a.scene.world_from_pair, b.scene.world_from_pair);
                assert_eq!(a.bodies, b.bodies, "grid {stride}");
                for v in 0..a.problem.num_cameras() {
                    assert_eq!(b.scene.depth[v].len(), b.problem.num_pixels());
                    for (px, d) in b.scene.depth[v].iter().enumerate() {
                        let (x, y) = b.problem.grid_position(px);
                        let k = a.problem.grid_index(x, y).expect("on the full grid");
                        assert_eq!(d.to_bits(), a.scene.depth[v][k].to_bits(), "({x}, {y})");
                    }
                }
            }
        }
    }

    /// New pointmaps on the solved rig: the warm solve stays in the previous world and metric
    /// scale (cameras move by decimetres at most, the rig's size by a few per cent) and is as
    /// accurate as a cold solve of the same timestamp.
    #[test]
    fn a_warm_joint_solve_keeps_the_world_and_matches_a_cold_solve() {
        let model = BodyModel::open_body().expect("open body");
        let (first, f) = cold_then_next_pointmaps(&model, 3);
        let warm = warm_from(&model, &first, &f.frame, &WarmFullOptions::default());
        assert_eq!(warm.full.person_ids, first.person_ids);
        assert!(warm.new_people.is_empty() && warm.unsolved.is_empty());
        // Stage 2 ran before stage 3, as in a cold solve.
        assert!(warm.full.stage2.sweeps >= 1 && warm.full.stage3.sweeps >= 1);
        for (a, b) in warm
            .full
            .camera_from_world()
            .iter()
            .zip(first.camera_from_world())
        {
            // A re-anchored world would move the cameras by the rig's size (metres); on this
            // 64×36 input (a 16×9 coarse grid) two solves differ by up to ~0.3 m.
            let moved = (a.inverse().translation - b.inverse().translation).norm();
            assert!(moved < 0.4, "camera moved {moved} m");
        }
        // The metric scale: the rig's size (α alone also carries the scene gauge).
        let size = |s: &ColdSolution| {
            let c: Vec<_> = s
                .camera_from_world()
                .iter()
                .map(|t| t.inverse().translation)
                .collect();
            let mut sum = 0.0;
            for i in 0..c.len() {
                for j in i + 1..c.len() {
                    sum += (c[i] - c[j]).norm();
                }
            }
            sum
        };
        let scale_change = (size(&warm.full) / size(&first) - 1.0).abs();
        assert!(
            scale_change < 0.05,
            "metric rig size changed by {scale_change}"
        );
        let cold = solve_cold(&model, &f.frame, &ColdOptions::default()).expect("cold");
        let (w_warm, w_cold) = (
            mean_w_mpjpe(&model, &warm.full, &f),
            mean_w_mpjpe(&model, &cold, &f),
        );
        assert!(
            w_warm < 1.2 * w_cold + 0.02,
            "warm W-MPJPE {w_warm} vs cold {w_cold}"
        );
        assert!(warm.full.final_objective.is_finite());
        let places = warm.full.problem.objective(&warm.full.scene);
        assert!(
            (warm.full.final_places - places).abs() <= 1e-9 * places,
            "reported L_Places {} vs measured {places}",
            warm.full.final_places
        );
        assert!(warm.full.scene.depth.iter().flatten().all(|d| *d > 0.0));
    }

    /// Known people keep their shapes through a warm joint solve when told to: held, every
    /// body's betas are the earlier solve's to the last bit (through stages 2 and 3); free (the
    /// default), they move.
    #[test]
    fn a_warm_joint_solve_holds_the_known_shapes_unless_told_otherwise() {
        let model = BodyModel::open_body().expect("open body");
        let (first, f) = cold_then_next_pointmaps(&model, 1);
        let known = |id: u32| first.body(id);
        let solve = |hold_betas: bool| {
            let options = WarmFullOptions {
                hold_betas,
                ..WarmFullOptions::default()
            };
            warm_from(&model, &first, &f.frame, &options).full
        };
        let betas_moved = |s: &ColdSolution| {
            s.person_ids
                .iter()
                .zip(&s.bodies)
                .map(|(id, b)| {
                    let before = known(*id).expect("known person");
                    b.betas
                        .iter()
                        .zip(&before.betas)
                        .map(|(x, y)| (x - y).abs())
                        .fold(0.0, f64::max)
                })
                .fold(0.0, f64::max)
        };
        let held = solve(true);
        assert_eq!(held.person_ids, first.person_ids);
        assert_eq!(betas_moved(&held), 0.0);
        let free = solve(false);
        assert!(betas_moved(&free) > 1e-4, "{}", betas_moved(&free));
    }

    /// Pointmaps at another resolution cannot start from the previous scene: a `WarmStart`
    /// error, which the sequence solver answers with a cold solve.
    #[test]
    fn another_resolution_is_a_warm_start_error() {
        let model = BodyModel::open_body().expect("open body");
        let sim = rig(&model, 64, 36, 0);
        let first = solve_cold(
            &model,
            &sim.frame(0).expect("frame").frame,
            &ColdOptions::default(),
        )
        .expect("cold");
        let other = rig(&model, 96, 54, 0);
        let f = other.frame(5).expect("frame");
        let err = solve_warm_full(
            &model,
            &PreparedFrame::at_pointmaps(&f.frame, &first.problem.camera_ids, &f.frame.pointmaps),
            &f.frame.pointmaps,
            &first,
            &|_| None,
            &WarmFullOptions::default(),
        )
        .expect_err("different resolution");
        assert!(matches!(err, SolverError::WarmStart(_)), "{err}");
        assert!(err.to_string().contains("96×54"), "{err}");
    }
}
