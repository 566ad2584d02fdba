//! Sequences of timestamps (DESIGN §2): the state kept between them — cameras, α, the scene
//! and every person's body by `person_id` — and the two rates: a timestamp with pointmaps
//! solves the joint problem, a keypoints-only one runs the human terms on the last scene,
//! newcomers are placed by similar triangles and people unseen for a while are retired.

use std::collections::BTreeMap;
use std::time::Instant;

use nalgebra::Vector3;

use super::cold::{solve_cold_prepared, ColdOptions, ColdSolution};
use super::prepared::{aligned_cameras, PreparedFrame};
use super::warm::{solve_keypoints, WarmOptions};
use super::warm_full::{solve_warm_full, WarmFullOptions};
use super::{SolverError, SolverMode};
use crate::body::{BodyModel, BodyParams};
use crate::geometry::{Se3, Sim3, So3};
use crate::observation::Frame;

/// Options of the sequence solver.
#[derive(Debug, Clone, PartialEq)]
pub struct SequenceOptions {
    /// A person absent from this many consecutive solved timestamps is retired.
    pub retire_after: usize,
    /// LM iterations of a keypoints-only timestamp.
    pub keypoints_iterations: usize,
    /// How timestamps with pointmaps are solved (mode, ablation, α initialisation, shape
    /// prior, the kernel on L_Humans). Its shape prior is also the warm solves' (keypoints-only
    /// and joint); its `human_kernel` is every solve's: the warm joint and keypoints-only
    /// solves keep the kernel of the solution they start from.
    pub cold: ColdOptions,
    /// Fast mode: new pointmaps on a known rig are solved warm with this budget (`None`: every
    /// timestamp with pointmaps is solved cold, its world tied to the previous one).
    pub warm_full: Option<WarmFullOptions>,
}

impl Default for SequenceOptions {
    fn default() -> Self {
        Self {
            retire_after: 30,
            keypoints_iterations: WarmOptions::default().max_iterations,
            cold: ColdOptions::default(),
            warm_full: Some(WarmFullOptions::default()),
        }
    }
}

/// How a timestamp was solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolveKind {
    /// The first joint solve: world initialisation, then the three stages.
    Cold,
    /// New pointmaps with a previous solution: a warm joint solve from it
    /// ([`super::warm_full`]), or, when that is not possible (or in reference mode), a cold
    /// solve whose world is tied to the previous one (`fallback` says why).
    Full,
    /// Keypoints only: bodies on the last scene, cameras and α held.
    KeypointsOnly,
}

/// One camera of a solution, in the image's pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraSolution {
    /// Camera identifier (as in the messages' `camera_id`).
    pub camera_id: String,
    /// Metric pose, world → camera optical frame.
    pub camera_from_world: Se3,
    /// Horizontal focal length, image pixels.
    pub fx: f64,
    /// Vertical focal length, image pixels.
    pub fy: f64,
    /// Principal point's column, image pixels.
    pub cx: f64,
    /// Principal point's row, image pixels.
    pub cy: f64,
    /// Image width, pixels (0 when unknown).
    pub width: u32,
    /// Image height, pixels (0 when unknown).
    pub height: u32,
}

/// The solution of one timestamp.
#[derive(Debug, Clone)]
pub struct FrameSolution {
    /// The frame's exposure time, nanoseconds since the epoch.
    pub stamp_ns: i64,
    /// How the timestamp was solved.
    pub kind: SolveKind,
    /// One per camera of the last joint solve, in its camera order.
    pub cameras: Vec<CameraSolution>,
    /// Metres per unit of the pointmaps' common frame.
    pub alpha: f64,
    /// Bodies in the metric world, by person id (ascending).
    pub people: Vec<(u32, BodyParams)>,
    /// People first seen at this timestamp.
    pub new_people: Vec<u32>,
    /// People retired at this timestamp.
    pub retired: Vec<u32>,
    /// People observed but not solved (not placeable yet), with why.
    pub unsolved: Vec<(u32, String)>,
    /// Solver iterations (LM iterations or sweeps) run.
    pub iterations: usize,
    /// Wall-clock time of the solve, seconds.
    pub solve_time_s: f64,
    /// Final L_Humans (weighted as in the last stage) and L_Places (0 at keypoints-only
    /// timestamps: the scene did not move).
    pub loss_humans: f64,
    /// Final L_Places, scene units (0 at keypoints-only timestamps).
    pub loss_places: f64,
    /// Why a timestamp with pointmaps fell back (to keypoints-only, or from a warm to a cold
    /// joint solve), if it did.
    pub fallback: Option<String>,
    /// The world initialisation this joint solve started from (cold and full timestamps).
    pub init: Option<InitialSolution>,
}

/// The world initialisation of a joint solve, in the solution's world: the cameras' poses
/// (intrinsics those of the final solve: the initialisation does not move them), α and the
/// bodies before any optimisation.
#[derive(Debug, Clone)]
pub struct InitialSolution {
    /// The initial cameras, metric, in the same order as [`FrameSolution::cameras`].
    pub cameras: Vec<CameraSolution>,
    /// The initial α, metres per unit of the pointmaps' common frame.
    pub alpha: f64,
    /// `(person id, body)` in the metric world before any optimisation, in the solve's order.
    pub people: Vec<(u32, BodyParams)>,
}

/// A person the sequence knows.
#[derive(Debug, Clone)]
struct Tracked {
    params: BodyParams,
    /// Consecutive solved timestamps without this person.
    unseen: usize,
}

/// The state between timestamps.
#[derive(Debug, Clone)]
struct State {
    /// The last joint solve: its scene, crops and cameras.
    full: ColdSolution,
    /// Image sizes per camera of `full`.
    image_sizes: Vec<(u32, u32)>,
    people: BTreeMap<u32, Tracked>,
}

/// The warm-started solver of a sequence of timestamps.
#[derive(Debug)]
pub struct SequenceSolver<'m> {
    model: &'m BodyModel,
    options: SequenceOptions,
    state: Option<State>,
}

impl<'m> SequenceSolver<'m> {
    /// A solver with no state yet: its first timestamp with pointmaps is a cold start.
    pub fn new(model: &'m BodyModel, options: SequenceOptions) -> Self {
        Self {
            model,
            options,
            state: None,
        }
    }

    /// Whether a scene exists, i.e. keypoints-only timestamps can be solved.
    pub fn has_scene(&self) -> bool {
        self.state.is_some()
    }

    /// The last joint solve, if any (its scene gives the point cloud).
    pub fn last_full(&self) -> Option<&ColdSolution> {
        self.state.as_ref().map(|s| &s.full)
    }

    /// Forgets everything: the next timestamp with pointmaps is a cold start.
    pub fn reset(&mut self) {
        self.state = None;
    }

    /// Solves one timestamp. Errors leave the state as it was.
    pub fn solve(&mut self, frame: &Frame) -> Result<FrameSolution, SolverError> {
        let start = Instant::now();
        if !frame.pointmaps.is_empty() {
            match self.solve_full(frame, start) {
                Ok(s) => return Ok(s),
                Err(e) if self.state.is_some() => {
                    let mut s = self.solve_keypoints(frame, start)?;
                    s.fallback = Some(e.to_string());
                    return Ok(s);
                }
                Err(e) => return Err(e),
            }
        }
        if self.state.is_none() {
            return Err(SolverError::NoScene);
        }
        self.solve_keypoints(frame, start)
    }

    fn solve_full(&mut self, input: &Frame, start: Instant) -> Result<FrameSolution, SolverError> {
        // The cameras the pointmaps cover; the detections are prepared once, on the known
        // rig's camera order when there is one, at the new pointmaps' crops.
        let frame = scene_frame(input);
        let frame_ids: Vec<String> = frame.cameras.iter().map(|c| c.camera_id.clone()).collect();
        let warm = match (&self.state, self.options.warm_full, self.options.cold.mode) {
            (Some(previous), Some(options), SolverMode::Fast) => Some((previous, options)),
            _ => None,
        };
        let order = warm.map_or(&frame_ids, |(previous, _)| {
            &previous.full.problem.camera_ids
        });
        let prepared = PreparedFrame::at_pointmaps(&frame, order, &input.pointmaps);
        // A warm joint solve when the rig is known (fast mode); a cold one when that is not
        // possible, its reason kept.
        let mut warm_failure = None;
        if let Some((previous, options)) = warm {
            let known = |id: u32| previous.people.get(&id).map(|t| t.params.clone());
            match solve_warm_full(
                self.model,
                &prepared,
                &input.pointmaps,
                &previous.full,
                &known,
                // One shape prior for the whole sequence: the cold options'.
                &WarmFullOptions {
                    shape_prior: self.options.cold.shape_prior,
                    ..options
                },
            ) {
                Ok(warm) => {
                    let image_sizes = previous.image_sizes.clone();
                    return Ok(self.finish_full(&frame, warm.full, image_sizes, true, start, None));
                }
                Err(e) => warm_failure = Some(e.to_string()),
            }
        }
        let prepared = if prepared.camera_ids == frame_ids {
            prepared
        } else {
            PreparedFrame::at_pointmaps(&frame, &frame_ids, &input.pointmaps)
        };
        let mut full =
            solve_cold_prepared(self.model, &input.pointmaps, &prepared, &self.options.cold)?;
        let image_sizes: Vec<(u32, u32)> =
            frame.cameras.iter().map(|c| (c.width, c.height)).collect();
        let kind = match &self.state {
            None => SolveKind::Cold,
            Some(previous) => {
                // Each cold solve's world is its first camera's frame; tie it to the previous
                // world through the first camera both know (the identity when that is the
                // reference camera itself).
                let before = previous.full.camera_from_world();
                let after = full.camera_from_world();
                let shared = full
                    .problem
                    .camera_ids
                    .iter()
                    .enumerate()
                    .find_map(|(k, id)| {
                        let j = previous
                            .full
                            .problem
                            .camera_ids
                            .iter()
                            .position(|p| p == id)?;
                        Some((k, j))
                    });
                if let Some((k, j)) = shared {
                    let old_from_new = before[j].inverse().compose(&after[k]);
                    transform_world(self.model, &mut full, &old_from_new)?;
                }
                SolveKind::Full
            }
        };
        let warm_failure = warm_failure.map(|why| format!("solved cold: {why}"));
        let solution = self.finish_full(&frame, full, image_sizes, false, start, warm_failure);
        Ok(FrameSolution { kind, ..solution })
    }

    /// The state and the solution after a joint solve (cold, re-solved or warm).
    fn finish_full(
        &mut self,
        frame: &Frame,
        full: ColdSolution,
        image_sizes: Vec<(u32, u32)>,
        warm: bool,
        start: Instant,
        fallback: Option<String>,
    ) -> FrameSolution {
        let kind = if self.state.is_none() {
            SolveKind::Cold
        } else {
            SolveKind::Full
        };
        let iterations = full.iterations;
        let loss_total = full
            .stage3
            .objective_history
            .last()
            .copied()
            .unwrap_or(f64::NAN);
        let loss_places = full.final_places;
        let previous_people = self.state.take().map(|s| s.people).unwrap_or_default();
        let mut people: BTreeMap<u32, Tracked> = BTreeMap::new();
        for (id, params) in full.person_ids.iter().zip(&full.bodies) {
            people.insert(
                *id,
                Tracked {
                    params: params.clone(),
                    unseen: 0,
                },
            );
        }
        let new_people: Vec<u32> = full
            .person_ids
            .iter()
            .filter(|id| !previous_people.contains_key(id))
            .copied()
            .collect();
        let observed = frame.person_ids();
        let unsolved: Vec<(u32, String)> = observed
            .iter()
            .filter(|id| !people.contains_key(id))
            .map(|id| {
                (
                    *id,
                    "not placeable: no view with a usable body initialisation".into(),
                )
            })
            .collect();
        // People the new solve did not reconstruct keep their last body until retired.
        let mut retired = Vec::new();
        for (id, mut t) in previous_people {
            if people.contains_key(&id) {
                continue;
            }
            t.unseen += 1;
            if t.unseen > self.options.retire_after {
                retired.push(id);
            } else {
                people.insert(id, t);
            }
        }
        let state = State {
            full,
            image_sizes,
            people,
        };
        let solution = FrameSolution {
            stamp_ns: frame.stamp_ns,
            kind,
            cameras: camera_solutions(&state),
            alpha: state.full.alpha,
            people: state
                .full
                .person_ids
                .iter()
                .zip(&state.full.bodies)
                .map(|(id, p)| (*id, p.clone()))
                .collect(),
            new_people,
            retired,
            unsolved,
            iterations,
            solve_time_s: start.elapsed().as_secs_f64(),
            loss_humans: loss_total - loss_places,
            loss_places,
            fallback,
            init: (!warm).then(|| initial_solution(&state)),
        };
        self.state = Some(state);
        solution
    }

    fn solve_keypoints(
        &mut self,
        frame: &Frame,
        start: Instant,
    ) -> Result<FrameSolution, SolverError> {
        let model = self.model;
        let retire_after = self.options.retire_after;
        let warm_options = WarmOptions {
            max_iterations: self.options.keypoints_iterations,
            shape_prior: self.options.cold.shape_prior,
            ..WarmOptions::default()
        };
        let Some(state) = self.state.as_mut() else {
            return Err(SolverError::NoScene);
        };
        let prepared = PreparedFrame::on_solution(frame, &state.full);
        let tracked = &state.people;
        let known = |id: u32| tracked.get(&id).map(|t| t.params.clone());
        let warm = solve_keypoints(model, &prepared, &state.full, &known, &warm_options)?;
        for (id, params) in warm.person_ids.iter().zip(&warm.bodies) {
            state.people.insert(
                *id,
                Tracked {
                    params: params.clone(),
                    unseen: 0,
                },
            );
        }
        let mut retired = Vec::new();
        state.people.retain(|id, t| {
            if warm.person_ids.contains(id) {
                return true;
            }
            t.unseen += 1;
            let keep = t.unseen <= retire_after;
            if !keep {
                retired.push(*id);
            }
            keep
        });
        Ok(FrameSolution {
            stamp_ns: frame.stamp_ns,
            kind: SolveKind::KeypointsOnly,
            cameras: camera_solutions(state),
            alpha: state.full.alpha,
            people: warm.person_ids.into_iter().zip(warm.bodies).collect(),
            new_people: warm.new_people,
            retired,
            unsolved: warm.unsolved,
            iterations: warm.report.iterations,
            solve_time_s: start.elapsed().as_secs_f64(),
            loss_humans: warm.loss_humans,
            loss_places: 0.0,
            fallback: None,
            init: None,
        })
    }
}

/// The frame restricted to the cameras its pointmaps cover, in the frame's camera order, with
/// an empty observation for a camera that has pointmaps but no keypoints message. Without the
/// pointmaps: they stay the caller's (a copy is about 60 MB on rig4) until a cold solve needs
/// them in the frame.
fn scene_frame(frame: &Frame) -> Frame {
    let mut ids: Vec<&str> = frame
        .cameras
        .iter()
        .map(|c| c.camera_id.as_str())
        .filter(|id| {
            frame
                .pointmaps
                .iter()
                .any(|p| p.camera_i == *id || p.camera_j == *id)
        })
        .collect();
    for p in &frame.pointmaps {
        for id in [p.camera_i.as_str(), p.camera_j.as_str()] {
            if !ids.contains(&id) {
                ids.push(id);
            }
        }
    }
    let ids: Vec<String> = ids.into_iter().map(String::from).collect();
    let mut out = Frame {
        stamp_ns: frame.stamp_ns,
        cameras: aligned_cameras(frame, &ids),
        pointmaps: Vec::new(),
    };
    // A camera without observations: its image size from its pointmap's crop.
    for cam in &mut out.cameras {
        if cam.width == 0 {
            if let Some(p) = frame.pointmaps.iter().find(|p| p.camera_i == cam.camera_id) {
                let [sx, sy, ox, oy] = p.crop.map(f64::from);
                cam.width = ((p.width as f64 + 2.0 * ox) / sx).round() as u32;
                cam.height = ((p.height as f64 + 2.0 * oy) / sy).round() as u32;
            }
        }
    }
    out
}

/// The cameras of a state in image pixels: pointmap = s · image − o per axis, so
/// f_image = f / s and c_image = (c + o) / s.
fn camera_solutions(state: &State) -> Vec<CameraSolution> {
    let full = &state.full;
    let (cx, cy) = full.problem.principal_point();
    full.camera_from_world()
        .into_iter()
        .enumerate()
        .map(|(v, camera_from_world)| {
            let [sx, sy, ox, oy] = full.crops[v];
            let f = full.scene.focal[v];
            let (width, height) = state.image_sizes.get(v).copied().unwrap_or((0, 0));
            CameraSolution {
                camera_id: full.problem.camera_ids[v].clone(),
                camera_from_world,
                fx: f / sx,
                fy: f / sy,
                cx: (cx + ox) / sx,
                cy: (cy + oy) / sy,
                width,
                height,
            }
        })
        .collect()
}

/// The world initialisation of the state's joint solve, in image pixels.
fn initial_solution(state: &State) -> InitialSolution {
    let full = &state.full;
    let alpha = full.init_alpha;
    let cameras = camera_solutions(state)
        .into_iter()
        .zip(&full.init.world_from_camera)
        .map(|(c, w)| CameraSolution {
            camera_from_world: Se3::new(w.rotation, alpha * w.translation).inverse(),
            ..c
        })
        .collect();
    InitialSolution {
        cameras,
        alpha,
        people: full
            .person_ids
            .iter()
            .copied()
            .zip(full.init_bodies.iter().cloned())
            .collect(),
    }
}

/// Moves a solution's world by the rigid motion `new_from_old` (metric): cameras, pairs and
/// bodies, so that every metric quantity is expressed in the new world.
fn transform_world(
    model: &BodyModel,
    solution: &mut ColdSolution,
    new_from_old: &Se3,
) -> Result<(), SolverError> {
    let alpha = solution.alpha;
    // At the scene's scale the same motion has translation t / α.
    let scene_motion = Se3::new(new_from_old.rotation, new_from_old.translation / alpha);
    for c in &mut solution.scene.world_from_camera {
        *c = scene_motion.compose(c);
    }
    for p in &mut solution.scene.world_from_pair {
        *p = Sim3::from_se3(&scene_motion).compose(p);
    }
    for body in solution
        .bodies
        .iter_mut()
        .chain(solution.init_bodies.iter_mut())
    {
        *body = transform_body(model, body, new_from_old)?;
    }
    Ok(())
}

/// A body moved rigidly: the global orientation turns about the pelvis J₀(β), so
/// J₀ + transl' = R (J₀ + transl) + t.
pub fn transform_body(
    model: &BodyModel,
    body: &BodyParams,
    motion: &Se3,
) -> Result<BodyParams, SolverError> {
    let rest = BodyParams {
        transl: Vector3::zeros(),
        ..body.clone()
    };
    let j0 = model.forward(&rest, false)?.joints[0];
    let mut out = body.clone();
    out.pose[0] = motion.rotation.compose(&So3::exp(&body.pose[0])).log();
    out.transl = motion.act(&(j0 + body.transl)) - j0;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{PointmapSize, SimConfig, Simulation};

    fn small_rig(seconds: f64) -> (BodyModel, SimConfig) {
        let model = BodyModel::open_body().expect("open body");
        let mut config = SimConfig::preset("rig4").expect("preset");
        config.pointmap_size = PointmapSize::Fixed {
            width: 64,
            height: 36,
        };
        config.seconds = seconds;
        config.fps = 10.0;
        config.pointmap_every_s = 0.5;
        config.images = false;
        (model, config)
    }

    #[test]
    fn transform_body_moves_joints_rigidly() {
        let model = BodyModel::open_body().expect("open body");
        let mut body = BodyParams::rest(10);
        body.betas[0] = 0.7;
        body.pose[0] = Vector3::new(0.3, -0.2, 0.9);
        body.pose[4] = Vector3::new(0.4, 0.1, 0.0);
        body.transl = Vector3::new(0.5, -1.0, 3.0);
        let motion = Se3::new(
            So3::exp(&Vector3::new(-0.4, 1.1, 0.2)),
            Vector3::new(2.0, 0.3, -1.5),
        );
        let moved = transform_body(&model, &body, &motion).expect("transform");
        let a = model.forward(&body, false).expect("forward").joints;
        let b = model.forward(&moved, false).expect("forward").joints;
        for (x, y) in a.iter().zip(&b) {
            assert!((motion.act(x) - y).norm() < 1e-9, "{x} -> {y}");
        }
    }

    #[test]
    fn keypoints_only_before_any_scene_is_an_error() {
        let (model, config) = small_rig(0.3);
        let sim = Simulation::new(config, &model, 0).expect("sim");
        let frame = sim.frame(1).expect("frame").frame;
        assert!(frame.pointmaps.is_empty());
        let mut solver = SequenceSolver::new(&model, SequenceOptions::default());
        assert!(matches!(solver.solve(&frame), Err(SolverError::NoScene)));
    }

    #[test]
    fn newcomers_are_placed_and_the_absent_are_retired() {
        let (model, config) = small_rig(1.0);
        let sim = Simulation::new(config, &model, 2).expect("sim");
        let options = SequenceOptions {
            retire_after: 2,
            ..SequenceOptions::default()
        };
        let mut solver = SequenceSolver::new(&model, options);
        let (late, leaving) = (1u32, 2u32);
        let mut placed_at = None;
        let mut retired_at = None;
        for k in 0..sim.num_frames() {
            let f = sim.frame(k).expect("frame");
            let mut frame = f.frame.clone();
            for cam in &mut frame.cameras {
                // Person 1 is not seen before frame 3 (not even by the cold solve); person 2
                // leaves after frame 4.
                cam.people.retain(|p| !(p.person_id == late && k < 3));
                cam.people.retain(|p| !(p.person_id == leaving && k > 4));
            }
            frame.pointmaps.retain(|_| k == 0);
            let s = solver.solve(&frame).expect("solve");
            let ids: Vec<u32> = s.people.iter().map(|(id, _)| *id).collect();
            if k < 3 {
                assert!(!ids.contains(&late), "frame {k}: {ids:?}");
            }
            if s.new_people.contains(&late) {
                placed_at.get_or_insert(k);
                // Placed near its truth (pelvis within 0.5 m, in camera 0's frame).
                let est_from_true = s.cameras[0]
                    .camera_from_world
                    .inverse()
                    .compose(&f.truth.camera_from_world[0]);
                let (_, body) = s.people.iter().find(|(id, _)| *id == late).expect("placed");
                let pelvis = model.forward(body, false).expect("forward").joints[0];
                let truth = est_from_true.act(&f.truth.person(late).expect("truth").joints[0]);
                assert!(
                    (pelvis - truth).norm() < 0.5,
                    "newcomer pelvis {pelvis} vs {truth}"
                );
            }
            if s.retired.contains(&leaving) {
                retired_at.get_or_insert(k);
            }
            if k > 4 {
                assert!(!ids.contains(&leaving), "frame {k}: {ids:?}");
            }
        }
        assert_eq!(placed_at, Some(3), "placed when first seen");
        assert_eq!(
            retired_at,
            Some(7),
            "retired after 2 more absent timestamps"
        );
    }

    /// The sum of the distances between every two camera centres: the rig's size.
    fn spread(c: &[Vector3<f64>]) -> f64 {
        let mut sum = 0.0;
        for i in 0..c.len() {
            for j in i + 1..c.len() {
                sum += (c[i] - c[j]).norm();
            }
        }
        sum
    }

    /// Over many warm joint solves the metric scale does not wander: each starts from the last,
    /// so a solve that stops short of its minimum along the scale mode (α with the bodies'
    /// size and the cameras' spread) would pass its shortfall on, and the rig would shrink or
    /// grow timestamp after timestamp.
    #[test]
    fn warm_joint_solves_keep_the_metric_scale() {
        let (model, config) = small_rig(6.0);
        let sim = Simulation::new(config, &model, 0).expect("sim");
        let mut solver = SequenceSolver::new(&model, SequenceOptions::default());
        let mut scales = Vec::new();
        for k in 0..sim.num_frames() {
            let f = sim.frame(k).expect("frame");
            let s = solver.solve(&f.frame).expect("solve");
            if s.kind == SolveKind::KeypointsOnly {
                continue;
            }
            let est: Vec<Vector3<f64>> = s
                .cameras
                .iter()
                .map(|c| c.camera_from_world.camera_centre())
                .collect();
            let truth: Vec<Vector3<f64>> = f
                .truth
                .camera_from_world
                .iter()
                .map(Se3::camera_centre)
                .collect();
            scales.push(spread(&est) / spread(&truth));
        }
        let n = scales.len() as f64;
        let mean = scales.iter().sum::<f64>() / n;
        let std = (scales.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / n).sqrt();
        assert!(scales.len() >= 10, "{} joint solves", scales.len());
        // Measured: std / mean 1.2 %, mean 0.985 over 12 joint solves (64×36 pointmaps).
        assert!(
            std / mean < 0.02,
            "metric scale std / mean {}: {scales:?}",
            std / mean
        );
        assert!(
            (mean - 1.0).abs() < 0.05,
            "metric scale mean {mean}: {scales:?}"
        );
    }

    #[test]
    fn sequence_keeps_identity_world_and_scale() {
        let (model, config) = small_rig(0.8);
        let sim = Simulation::new(config, &model, 1).expect("sim");
        let mut solver = SequenceSolver::new(&model, SequenceOptions::default());
        let mut spreads = Vec::new();
        let mut kinds = Vec::new();
        let mut first_cameras: Option<Vec<CameraSolution>> = None;
        for k in 0..sim.num_frames() {
            let f = sim.frame(k).expect("frame");
            let s = solver.solve(&f.frame).expect("solve");
            kinds.push(s.kind);
            // The truth in the estimate's world by the rigid fit of camera centres (W-MPJPE's).
            let est_centres: Vec<Vector3<f64>> = s
                .cameras
                .iter()
                .map(|c| c.camera_from_world.inverse().translation)
                .collect();
            let true_centres: Vec<Vector3<f64>> = f
                .truth
                .camera_from_world
                .iter()
                .map(|c| c.inverse().translation)
                .collect();
            let est_from_true =
                crate::geometry::umeyama_se3(&true_centres, &est_centres, None).expect("fit");
            // Re-solves with new pointmaps move the cameras by up to ~25 cm on this small rig (new
            // pixel noise, DUSt3R-level pair errors); a
            // world not tied to the previous one would move them by metres.
            if let Some(first) = &first_cameras {
                for (c, c0) in s.cameras.iter().zip(first) {
                    let moved = (c.camera_from_world.inverse().translation
                        - c0.camera_from_world.inverse().translation)
                        .norm();
                    assert!(
                        moved < 0.4,
                        "frame {k}: camera {} moved {moved} m",
                        c.camera_id
                    );
                }
            } else {
                first_cameras = Some(s.cameras.clone());
            }
            // The metric scale is the rig's size: α also carries each pointmap group's own
            // scale (the simulator draws σ_e per pair, as DUSt3R per inference), so α itself
            // moves by ~10 % between groups while the metric world keeps its size.
            spreads.push(spread(&est_centres) / spread(&true_centres));
            // Every solved person is within 0.35 m (pelvis) of its truth.
            for (id, params) in &s.people {
                let truth = f.truth.person(*id).expect("truth person");
                let est = model.forward(params, false).expect("forward").joints[0];
                let err = (est - est_from_true.act(&truth.joints[0])).norm();
                assert!(err < 0.35, "frame {k} person {id}: pelvis error {err}");
            }
        }
        assert_eq!(kinds[0], SolveKind::Cold);
        assert!(kinds.contains(&SolveKind::KeypointsOnly));
        assert!(kinds[1..].contains(&SolveKind::Full));
        // Measured on this small, low-resolution rig: 3–5 % off; α = 1 or a lost scale would be
        // off by far more.
        for r in &spreads {
            assert!(
                (r - 1.0).abs() < 0.08,
                "camera spread / true {r}: {spreads:?}"
            );
        }
    }
}
