//! People: random shapes (betas ~ N(0, σ²) clipped), non-overlapping areas, smooth motion
//! (standing, walking loops with a sinusoidal gait and the heading along the velocity,
//! reaching, jumping, crouching at a task on the floor, running loops) and posing on the floor:
//! the lowest foot vertex at y = 0, or at the jump or running stride's height in flight.
//!
//! Body frame (SMPL-X rest pose): y up, facing +z, the body's left at +x, arms out along ±x
//! (T-pose). Joint rotations are built from anatomical angles within physiological ranges:
//! hip flexion (forward positive) −30…100°, knee 0…140°, shoulder lowering 0…90° from the T
//! and shoulder flexion −40…160°, elbow 0…145°, spine and neck bends within ±30°.

use nalgebra::{Matrix3, Rotation3, Vector2, Vector3};
use rand::rngs::StdRng;
use serde::{Deserialize, Serialize};

use super::config::PeopleConfig;
use super::random::{normal, uniform};
use super::SimError;
use crate::body::{BodyModel, BodyParams, COCO_WHOLEBODY_COUNT, NUM_JOINTS};
use crate::geometry::So3;

/// What a person does for the whole sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Motion {
    /// Standing in place, facing `yaw` with a slow sway.
    Stand,
    /// Walking an ellipse around the person's home.
    Walk,
    /// Reaching out with one or both arms, cyclically.
    Reach,
    /// Jumping on the spot, cyclically.
    Jump,
    /// Squatting or kneeling at a task on the floor (EgoHumans' assembly), hands forward and
    /// down, the depth of the squat changing slowly.
    Crouch,
    /// A walking loop at `RUN_SPEED_FACTOR` times the walking speed with a longer stride, a
    /// forward lean and a flight phase.
    Run,
}

/// A runner's speed and stride over a walker's (running 2.5–4 m/s against walking 0.8–1.5 m/s,
/// strides about 2 m against 1.3 m).
const RUN_SPEED_FACTOR: f64 = 2.8;
const RUN_STRIDE_FACTOR: f64 = 1.6;
/// A runner's loop is this many times larger than a walker's.
const RUN_LOOP_FACTOR: f64 = 1.6;

/// A person's static description; their pose at any time follows from it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PersonSpec {
    /// Identity across cameras and timestamps.
    pub person_id: u32,
    /// Shape coefficients of the body model (unitless).
    pub betas: Vec<f64>,
    /// What the person does.
    pub motion: Motion,
    /// Centre of the person's area (x, z), metres (no other person enters the area).
    pub home: Vector2<f64>,
    /// Radius of the person's area around `home`, metres.
    pub area_radius: f64,
    /// Walking ellipse semi-axes (x, z), metres.
    pub loop_axes: Vector2<f64>,
    /// Angular rate on the walking ellipse, radians per second (signed).
    pub loop_rate: f64,
    /// Start angle on the walking ellipse, radians.
    pub loop_phase: f64,
    /// Facing direction when not walking (yaw about +y, radians) and its slow sway.
    pub yaw: f64,
    /// Period of reaching / jumping cycles, seconds.
    pub cycle_period: f64,
    /// Phase of the reaching / jumping cycle, as a fraction of a cycle in [0, 1).
    pub cycle_phase: f64,
    /// Which arms reach (left, right).
    pub reach_arms: [bool; 2],
    /// Shoulder flexion of a reach, degrees.
    pub reach_deg: f64,
    /// Jump height, metres.
    pub jump_height: f64,
    /// Gait stride (metres per gait cycle).
    pub stride_m: f64,
    /// Resting arm lowering, degrees from the T-pose.
    pub arm_down_deg: f64,
    /// Small static per-joint pose jitter that makes poses individual: axis-angle (radians),
    /// one per joint 0..22 (the pelvis's is zero).
    pub jitter: Vec<Vector3<f64>>,
    /// Clothes colours: shirt, trousers; and skin.
    pub colours: [[f32; 3]; 3],
}

/// A posed person at one instant, in the world frame.
#[derive(Debug, Clone, PartialEq)]
pub struct PosedPerson {
    /// Identity across cameras and timestamps.
    pub person_id: u32,
    /// The body model's parameters at this instant (world frame).
    pub params: BodyParams,
    /// The posed model's joints in the world frame, metres.
    pub joints: Vec<Vector3<f64>>,
    /// The posed mesh's vertices in the world frame, metres.
    pub vertices: Vec<Vector3<f64>>,
    /// The 133 COCO-WholeBody keypoints in the world frame, metres.
    pub keypoints: Vec<Vector3<f64>>,
    /// Whether the model can place each of the 133 keypoints.
    pub keypoint_available: Vec<bool>,
    /// Feet off the ground.
    pub jumping: bool,
    /// Height of the lowest vertex above the floor, metres (0 unless jumping).
    pub lowest_vertex_y: f64,
}

fn rx(a: f64) -> Matrix3<f64> {
    *Rotation3::from_axis_angle(&Vector3::x_axis(), a).matrix()
}
fn ry(a: f64) -> Matrix3<f64> {
    *Rotation3::from_axis_angle(&Vector3::y_axis(), a).matrix()
}
fn rz(a: f64) -> Matrix3<f64> {
    *Rotation3::from_axis_angle(&Vector3::z_axis(), a).matrix()
}
fn log(m: Matrix3<f64>) -> Vector3<f64> {
    So3::from_matrix(&m).log()
}

/// Anatomical angles (radians) of one instant; left = 0, right = 1.
#[derive(Debug, Clone, Copy, Default)]
struct Articulation {
    hip_flex: [f64; 2],
    hip_abduct: [f64; 2],
    knee: [f64; 2],
    ankle: [f64; 2],
    arm_down: [f64; 2],
    shoulder_flex: [f64; 2],
    elbow: [f64; 2],
    spine_flex: f64,
    spine_twist: f64,
    neck_flex: f64,
    neck_yaw: f64,
}

const DEG: f64 = std::f64::consts::PI / 180.0;

impl Articulation {
    /// Clamps every angle to its physiological range.
    fn clamp(mut self) -> Self {
        for s in 0..2 {
            self.hip_flex[s] = self.hip_flex[s].clamp(-30.0 * DEG, 100.0 * DEG);
            self.hip_abduct[s] = self.hip_abduct[s].clamp(-10.0 * DEG, 30.0 * DEG);
            self.knee[s] = self.knee[s].clamp(0.0, 140.0 * DEG);
            self.ankle[s] = self.ankle[s].clamp(-30.0 * DEG, 30.0 * DEG);
            self.arm_down[s] = self.arm_down[s].clamp(0.0, 90.0 * DEG);
            self.shoulder_flex[s] = self.shoulder_flex[s].clamp(-40.0 * DEG, 160.0 * DEG);
            self.elbow[s] = self.elbow[s].clamp(0.0, 145.0 * DEG);
        }
        self.spine_flex = self.spine_flex.clamp(-20.0 * DEG, 30.0 * DEG);
        self.spine_twist = self.spine_twist.clamp(-20.0 * DEG, 20.0 * DEG);
        self.neck_flex = self.neck_flex.clamp(-30.0 * DEG, 30.0 * DEG);
        self.neck_yaw = self.neck_yaw.clamp(-45.0 * DEG, 45.0 * DEG);
        self
    }

    /// SMPL-X local joint rotations (axis-angle) for joints 1..22.
    fn to_pose(self, pose: &mut [Vector3<f64>; NUM_JOINTS]) {
        let a = self.clamp();
        // side: 0 left (+x), 1 right (−x); sign flips the lateral rotations.
        for (s, sign) in [(0usize, 1.0f64), (1, -1.0)] {
            let (hip, knee, ankle, shoulder, elbow) = [(1, 4, 7, 16, 18), (2, 5, 8, 17, 19)][s];
            // Legs hang along −y: flexion (foot forward, +z) is a negative x rotation.
            pose[hip] = log(rx(-a.hip_flex[s]) * rz(sign * a.hip_abduct[s]));
            pose[knee] = log(rx(a.knee[s]));
            pose[ankle] = log(rx(-a.ankle[s]));
            // Arms point along ±x: lower them about z, then swing forward about −x.
            pose[shoulder] = log(rx(-a.shoulder_flex[s]) * rz(-sign * a.arm_down[s]));
            // Elbow flexion brings the forearm forward in the upper arm's frame.
            pose[elbow] = log(ry(-sign * a.elbow[s]));
        }
        // Torso bends forward with +x rotations.
        let spine = rx(a.spine_flex / 3.0) * ry(a.spine_twist / 3.0);
        for j in [3, 6, 9] {
            pose[j] = log(spine);
        }
        pose[12] = log(rx(a.neck_flex / 2.0) * ry(a.neck_yaw / 2.0));
        pose[15] = pose[12];
    }
}

fn smooth_step(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

impl PersonSpec {
    /// A random person in the area (home, radius).
    pub(crate) fn random(
        person_id: u32,
        motion: Motion,
        home: Vector2<f64>,
        area_radius: f64,
        num_betas: usize,
        config: &PeopleConfig,
        rng: &mut StdRng,
    ) -> PersonSpec {
        let betas = (0..num_betas)
            .map(|_| {
                (config.betas_sigma * normal(rng)).clamp(-config.betas_clip, config.betas_clip)
            })
            .collect();
        let walk_r = (area_radius - 0.4).max(0.2);
        let a = uniform(rng, 0.75, 1.0) * walk_r;
        let b = uniform(rng, 0.75, 1.0) * walk_r;
        let mut speed = uniform(rng, config.walk_speed_m_s.0, config.walk_speed_m_s.1);
        if motion == Motion::Run {
            speed *= RUN_SPEED_FACTOR;
        }
        let direction = if uniform(rng, 0.0, 1.0) < 0.5 {
            -1.0
        } else {
            1.0
        };
        let jitter = (0..22)
            .map(|j| {
                if j == 0 {
                    Vector3::zeros()
                } else {
                    Vector3::new(normal(rng), normal(rng), normal(rng)) * 3.0 * DEG
                }
            })
            .collect();
        let pick = |rng: &mut StdRng, palette: &[[f32; 3]]| {
            palette[(uniform(rng, 0.0, palette.len() as f64) as usize).min(palette.len() - 1)]
        };
        let shirt = pick(
            rng,
            &[
                [0.85, 0.15, 0.15],
                [0.15, 0.35, 0.85],
                [0.95, 0.85, 0.2],
                [0.2, 0.7, 0.3],
                [0.9, 0.9, 0.9],
                [0.6, 0.2, 0.7],
            ],
        );
        let trousers = pick(
            rng,
            &[
                [0.1, 0.1, 0.15],
                [0.2, 0.25, 0.45],
                [0.45, 0.35, 0.25],
                [0.3, 0.3, 0.3],
            ],
        );
        let skin = pick(
            rng,
            &[
                [0.95, 0.8, 0.68],
                [0.8, 0.6, 0.45],
                [0.55, 0.38, 0.25],
                [0.36, 0.24, 0.16],
            ],
        );
        let both = uniform(rng, 0.0, 1.0) < 0.4;
        let left = uniform(rng, 0.0, 1.0) < 0.5;
        PersonSpec {
            person_id,
            betas,
            motion,
            home,
            area_radius,
            loop_axes: Vector2::new(a, b),
            loop_rate: direction * speed / (0.5 * (a + b)),
            loop_phase: uniform(rng, 0.0, std::f64::consts::TAU),
            yaw: uniform(rng, -std::f64::consts::PI, std::f64::consts::PI),
            cycle_period: uniform(rng, 1.6, 4.0),
            cycle_phase: uniform(rng, 0.0, 1.0),
            reach_arms: [both || left, both || !left],
            reach_deg: uniform(rng, 60.0, 120.0),
            jump_height: uniform(rng, 0.15, 0.35),
            stride_m: uniform(rng, 1.2, 1.5)
                * if motion == Motion::Run {
                    RUN_STRIDE_FACTOR
                } else {
                    1.0
                },
            arm_down_deg: uniform(rng, 70.0, 82.0),
            jitter,
            colours: [shirt, trousers, skin],
        }
    }

    /// Position on the floor (x, z), facing yaw, anatomical angles and the height of the feet
    /// above the floor at time t.
    fn state_at(&self, t: f64) -> (Vector2<f64>, f64, Articulation, f64) {
        let mut a = Articulation {
            arm_down: [self.arm_down_deg * DEG; 2],
            elbow: [10.0 * DEG; 2],
            knee: [3.0 * DEG; 2],
            hip_abduct: [3.0 * DEG; 2],
            ..Default::default()
        };
        let sway = (std::f64::consts::TAU * t / 7.0 + self.cycle_phase * 6.0).sin();
        a.neck_yaw = 20.0 * DEG * sway;
        a.spine_twist = 4.0 * DEG * sway;
        let cycle = (t / self.cycle_period + self.cycle_phase).fract();
        match self.motion {
            Motion::Stand => {
                let yaw = self.yaw + 0.3 * (t / 5.0 + self.cycle_phase).sin();
                a.elbow = [15.0 * DEG, 20.0 * DEG];
                (self.home, yaw, a, 0.0)
            }
            Motion::Walk | Motion::Run => {
                let run = self.motion == Motion::Run;
                let theta = self.loop_phase + self.loop_rate * t;
                let p = self.home
                    + Vector2::new(
                        self.loop_axes.x * theta.cos(),
                        self.loop_axes.y * theta.sin(),
                    );
                let v = self.loop_rate
                    * Vector2::new(
                        -self.loop_axes.x * theta.sin(),
                        self.loop_axes.y * theta.cos(),
                    );
                // Body +z rotated by yaw about +y is (sin yaw, 0, cos yaw).
                let yaw = v.x.atan2(v.y);
                let travelled =
                    self.loop_rate.abs() * t * 0.5 * (self.loop_axes.x + self.loop_axes.y);
                let phi = std::f64::consts::TAU * travelled / self.stride_m;
                if run {
                    // A running gait: larger hip and knee swings, elbows held at about 90°,
                    // a forward lean, and a flight phase twice per stride.
                    for (s, shift) in [(0usize, 0.0), (1, std::f64::consts::PI)] {
                        let ph = phi + shift;
                        a.hip_flex[s] = 15.0 * DEG + 40.0 * DEG * ph.sin();
                        a.knee[s] = 20.0 * DEG + 90.0 * DEG * ph.cos().max(0.0).powi(2);
                        a.ankle[s] = 15.0 * DEG * ph.cos();
                        a.shoulder_flex[s] = -35.0 * DEG * ph.sin();
                        a.elbow[s] = 85.0 * DEG;
                    }
                    a.spine_flex = 12.0 * DEG;
                    a.neck_flex = -8.0 * DEG;
                    a.neck_yaw *= 0.2;
                    let flight = 0.08 * (2.0 * phi).cos().max(0.0);
                    return (p, yaw, a, flight);
                }
                for (s, shift) in [(0usize, 0.0), (1, std::f64::consts::PI)] {
                    let ph = phi + shift;
                    a.hip_flex[s] = 5.0 * DEG + 22.0 * DEG * ph.sin();
                    // The knee bends during the swing, while the hip flexes forward.
                    a.knee[s] = 5.0 * DEG + 45.0 * DEG * ph.cos().max(0.0).powi(2);
                    a.ankle[s] = 8.0 * DEG * ph.cos();
                    // Arms swing against the leg of their side.
                    a.shoulder_flex[s] = -16.0 * DEG * ph.sin();
                    a.elbow[s] = 15.0 * DEG + 12.0 * DEG * (-ph.sin()).max(0.0);
                }
                a.spine_flex = 4.0 * DEG;
                a.neck_yaw *= 0.3;
                (p, yaw, a, 0.0)
            }
            Motion::Reach => {
                let reach = 0.5 - 0.5 * (std::f64::consts::TAU * cycle).cos();
                for s in 0..2 {
                    if self.reach_arms[s] {
                        a.arm_down[s] = 85.0 * DEG;
                        a.shoulder_flex[s] = self.reach_deg * DEG * reach;
                        a.elbow[s] = (40.0 - 30.0 * reach) * DEG;
                    }
                }
                a.spine_flex = 18.0 * DEG * reach;
                a.neck_flex = -8.0 * DEG * reach;
                (self.home, self.yaw, a, 0.0)
            }
            Motion::Jump => {
                // Crouch 0–0.3, flight 0.3–0.55, landing 0.55–0.8, stand 0.8–1.
                let crouch = if cycle < 0.3 {
                    smooth_step(cycle / 0.3)
                } else if cycle < 0.55 {
                    0.2
                } else if cycle < 0.8 {
                    1.0 - smooth_step((cycle - 0.55) / 0.25)
                } else {
                    0.0
                };
                let flight = if (0.3..0.55).contains(&cycle) {
                    (std::f64::consts::PI * (cycle - 0.3) / 0.25).sin()
                } else {
                    0.0
                };
                for s in 0..2 {
                    a.hip_flex[s] = 45.0 * DEG * crouch;
                    a.knee[s] = 80.0 * DEG * crouch + 10.0 * DEG * flight;
                    a.ankle[s] = 20.0 * DEG * crouch;
                    a.arm_down[s] = (self.arm_down_deg - 40.0 * flight) * DEG;
                    a.shoulder_flex[s] = -30.0 * DEG * crouch + 120.0 * DEG * flight;
                    a.elbow[s] = 20.0 * DEG;
                }
                a.spine_flex = 25.0 * DEG * crouch;
                (self.home, self.yaw, a, self.jump_height * flight)
            }
            Motion::Crouch => {
                // Squatting at a task: the depth varies slowly, the hands work in front.
                let depth = 0.8 + 0.2 * (std::f64::consts::TAU * cycle).sin();
                let work = (std::f64::consts::TAU * 2.0 * cycle).sin();
                for s in 0..2 {
                    a.hip_flex[s] = 95.0 * DEG * depth;
                    a.knee[s] = 130.0 * DEG * depth;
                    a.ankle[s] = 25.0 * DEG * depth;
                    a.hip_abduct[s] = 12.0 * DEG;
                    a.arm_down[s] = 80.0 * DEG;
                    a.shoulder_flex[s] = (55.0 + 10.0 * work) * DEG;
                    a.elbow[s] = (55.0 - 10.0 * work) * DEG;
                }
                a.spine_flex = 28.0 * DEG;
                a.neck_flex = 20.0 * DEG;
                let yaw = self.yaw + 0.2 * (t / 6.0 + self.cycle_phase).sin();
                (self.home, yaw, a, 0.0)
            }
        }
    }

    /// The body parameters at time t with the root at transl (x, 0, z); the floor placement
    /// (transl.y) is done per frame from the mesh (lowest foot vertex at y = 0).
    pub fn params_at(&self, t: f64) -> (BodyParams, f64) {
        let (p, yaw, art, lift) = self.state_at(t);
        let mut params = BodyParams::rest(self.betas.len());
        params.betas.clone_from(&self.betas);
        art.to_pose(&mut params.pose);
        for (j, jit) in self.jitter.iter().enumerate().skip(1) {
            params.pose[j] = log(So3::exp(&params.pose[j]).matrix() * So3::exp(jit).matrix());
        }
        params.pose[0] = Vector3::new(0.0, yaw, 0.0);
        params.transl = Vector3::new(p.x, 0.0, p.y);
        (params, lift)
    }
}

/// Indices of all 133 COCO-WholeBody keypoints.
pub(crate) fn all_keypoints() -> Vec<usize> {
    (0..COCO_WHOLEBODY_COUNT).collect()
}

/// Which mesh vertices a frame needs: the feet (floor placement) always, the rest only for
/// full renders.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct VertexSets {
    /// Vertices within 6 cm of the ankles' height in the rest pose, ascending: the floor
    /// contact candidates.
    pub floor: Vec<u32>,
    /// The floor vertices and those used by the occlusion faces, ascending.
    pub occlusion: Vec<u32>,
}

impl VertexSets {
    pub(crate) fn new(body: &BodyModel, occlusion_faces: &[[u32; 3]]) -> VertexSets {
        let n = body.num_vertices();
        let rest = BodyParams::rest(body.num_shape_components().min(10));
        let floor: Vec<u32> = match body.forward(&rest, true) {
            Ok(out) => {
                let ankle = 0.5 * (out.joints[7].y + out.joints[8].y);
                let feet: Vec<u32> = (0..n as u32)
                    .filter(|&v| out.vertices[v as usize].y < ankle + 0.06)
                    .collect();
                if feet.is_empty() {
                    (0..n as u32).collect()
                } else {
                    feet
                }
            }
            Err(_) => (0..n as u32).collect(),
        };
        let mut used = vec![false; n];
        for &v in floor.iter().chain(occlusion_faces.iter().flatten()) {
            if let Some(u) = used.get_mut(v as usize) {
                *u = true;
            }
        }
        let occlusion = (0..n as u32).filter(|&v| used[v as usize]).collect();
        VertexSets { floor, occlusion }
    }
}

/// Poses a person at time t and stands them on the floor: transl.y is chosen so that the
/// lowest foot vertex (`sets.floor`) lies at y = 0, plus the jump height in flight. Computes
/// all vertices when `all_vertices`, otherwise only `sets.occlusion` (the others are NaN).
pub(crate) fn pose_person(
    body: &BodyModel,
    spec: &PersonSpec,
    t: f64,
    keypoint_indices: &[usize],
    sets: &VertexSets,
    all_vertices: bool,
) -> Result<PosedPerson, SimError> {
    let (mut params, lift) = spec.params_at(t);
    body.check_params(&params)?;
    let chain = body.chain(&params);
    let feature = body
        .posedirs
        .as_ref()
        .map(|_| BodyModel::pose_feature(&chain));
    let vertex =
        |v: usize| body.skin_vertex(v, &body.shaped_vertex(v, &params, feature.as_ref()), &chain);
    let n = body.num_vertices();
    let mut vertices = if all_vertices {
        (0..n).map(vertex).collect()
    } else {
        let mut out = vec![Vector3::repeat(f64::NAN); n];
        for &v in &sets.occlusion {
            out[v as usize] = vertex(v as usize);
        }
        out
    };
    let mut joints = chain.posed_joint.to_vec();
    let lowest = sets
        .floor
        .iter()
        .filter_map(|&v| vertices.get(v as usize).map(|p| p.y))
        .fold(f64::INFINITY, f64::min);
    let lowest = if lowest.is_finite() { lowest } else { 0.0 };
    let dy = lift - lowest;
    params.transl.y += dy;
    let shift = Vector3::new(0.0, dy, 0.0);
    for v in vertices.iter_mut().chain(joints.iter_mut()) {
        *v += shift;
    }
    let kp = body.keypoints(&params, keypoint_indices)?;
    Ok(PosedPerson {
        person_id: spec.person_id,
        params,
        joints,
        vertices,
        keypoints: kp.positions,
        keypoint_available: kp.available,
        jumping: lift > 1e-3,
        lowest_vertex_y: lift,
    })
}

/// Draws motions and non-overlapping areas for `count` people inside the action rectangle.
pub(crate) fn place_people(
    config: &PeopleConfig,
    centre: Vector2<f64>,
    half_extent: Vector2<f64>,
    count: usize,
    num_betas: usize,
    rng: &mut StdRng,
) -> Result<Vec<PersonSpec>, SimError> {
    let total: f64 = config.motion_weights.iter().sum();
    let motions = [
        Motion::Stand,
        Motion::Walk,
        Motion::Reach,
        Motion::Jump,
        Motion::Crouch,
        Motion::Run,
    ];
    let kinds: Vec<Motion> = (0..count)
        .map(|_| {
            let mut x = uniform(rng, 0.0, total);
            for (m, w) in motions.iter().zip(config.motion_weights) {
                if x < w {
                    return *m;
                }
                x -= w;
            }
            Motion::Stand
        })
        .collect();
    // Greedy rejection sampling of the areas (discs inside the action rectangle); when a round
    // fails, the next one shrinks the walking loops, down to a standing person's area.
    const ROUNDS: usize = 8;
    for round in 0..ROUNDS {
        let shrink = 1.0 - round as f64 / (ROUNDS - 1) as f64;
        let mut areas: Vec<(Vector2<f64>, f64)> = Vec::with_capacity(count);
        for motion in &kinds {
            let extra = match motion {
                Motion::Walk => {
                    uniform(rng, config.walk_radius_m.0, config.walk_radius_m.1) * shrink
                }
                Motion::Run => {
                    RUN_LOOP_FACTOR
                        * uniform(rng, config.walk_radius_m.0, config.walk_radius_m.1)
                        * shrink
                }
                _ => 0.0,
            };
            let radius = 0.45 + extra + config.clearance_m;
            let hx = (half_extent.x - radius).max(0.0);
            let hz = (half_extent.y - radius).max(0.0);
            for _ in 0..200 {
                let home = centre + Vector2::new(uniform(rng, -hx, hx), uniform(rng, -hz, hz));
                if areas.iter().all(|(o, r)| (o - home).norm() >= r + radius) {
                    areas.push((home, radius));
                    break;
                }
            }
        }
        if areas.len() == count {
            return Ok(kinds
                .iter()
                .zip(areas)
                .enumerate()
                .map(|(h, (motion, (home, radius)))| {
                    PersonSpec::random(
                        h as u32,
                        *motion,
                        home,
                        radius - config.clearance_m,
                        num_betas,
                        config,
                        rng,
                    )
                })
                .collect());
        }
    }
    Err(SimError::Placement {
        what: "person",
        message: format!(
            "no free areas for {count} people in a {:.1}×{:.1} m action area",
            2.0 * half_extent.x,
            2.0 * half_extent.y
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::BodyModel;
    use crate::sim::random::stream;

    fn spec(motion: Motion) -> PersonSpec {
        let config = crate::sim::SimConfig::default().people;
        PersonSpec::random(
            0,
            motion,
            Vector2::zeros(),
            1.2,
            10,
            &config,
            &mut stream(3, &[]),
        )
    }

    #[test]
    fn articulation_directions_match_the_body() {
        let body = BodyModel::open_body().unwrap();
        let rest = body.forward(&BodyParams::rest(10), false).unwrap().joints;
        let mut a = Articulation {
            hip_flex: [40.0 * DEG, 0.0],
            knee: [0.0, 60.0 * DEG],
            arm_down: [85.0 * DEG, 85.0 * DEG],
            shoulder_flex: [0.0, 90.0 * DEG],
            ..Default::default()
        };
        let mut p = BodyParams::rest(10);
        a.to_pose(&mut p.pose);
        let j = body.forward(&p, false).unwrap().joints;
        // Left hip flexion moves the left ankle forward (+z); right knee moves the right ankle
        // back (−z).
        assert!(j[7].z - rest[7].z > 0.2, "left ankle {:?}", j[7]);
        assert!(j[8].z - rest[8].z < -0.1, "right ankle {:?}", j[8]);
        // Left arm lowered: wrist far below the shoulder, right arm forward at shoulder height.
        assert!(j[16].y - j[20].y > 0.4, "left wrist {:?}", j[20]);
        assert!(j[21].z - j[17].z > 0.4, "right wrist {:?}", j[21]);
        assert!((j[21].y - j[17].y).abs() < 0.15);
        // Elbow flexion of a lowered arm brings the wrist forward.
        a = Articulation {
            arm_down: [85.0 * DEG; 2],
            elbow: [90.0 * DEG; 2],
            ..Default::default()
        };
        a.to_pose(&mut p.pose);
        let j = body.forward(&p, false).unwrap().joints;
        assert!(
            j[20].z - j[18].z > 0.15 && j[21].z - j[19].z > 0.15,
            "{:?} {:?}",
            j[20],
            j[21]
        );
    }

    #[test]
    fn walkers_face_their_motion_and_stay_in_their_area() {
        let s = spec(Motion::Walk);
        let dt = 0.01;
        for k in 0..50 {
            let t = k as f64 * 0.37;
            let (p0, yaw, _, _) = s.state_at(t);
            let (p1, _, _, _) = s.state_at(t + dt);
            let v = (p1 - p0) / dt;
            let facing = Vector2::new(yaw.sin(), yaw.cos());
            assert!(facing.dot(&v.normalize()) > 0.99);
            assert!((p0 - s.home).norm() <= s.area_radius);
            assert!(v.norm() > 0.3 && v.norm() < 3.0, "speed {}", v.norm());
        }
    }

    #[test]
    fn people_stand_on_the_floor_and_jumpers_leave_it() {
        let body = BodyModel::open_body().unwrap();
        let idx = all_keypoints();
        let sets = VertexSets::new(&body, body.faces());
        assert!(sets.floor.len() * 5 < body.num_vertices());
        for motion in [Motion::Stand, Motion::Walk, Motion::Reach, Motion::Jump] {
            let s = spec(motion);
            let mut airborne = 0;
            for k in 0..40 {
                let t = k as f64 * 0.1;
                let p = pose_person(&body, &s, t, &idx, &sets, true).unwrap();
                // The forward pass agrees with the body model's.
                let reference = body.forward(&p.params, true).unwrap();
                assert!((reference.vertices[100] - p.vertices[100]).norm() < 1e-9);
                assert!((reference.joints[20] - p.joints[20]).norm() < 1e-9);
                let low = p.vertices.iter().map(|v| v.y).fold(f64::INFINITY, f64::min);
                if p.jumping {
                    airborne += 1;
                    assert!(low > 1e-3);
                } else {
                    assert!(low.abs() < 2e-3, "{motion:?} t={t}: lowest vertex {low}");
                }
                assert!((low - p.lowest_vertex_y).abs() < 1e-9);
                // The pelvis stays at a human height.
                assert!(
                    p.joints[0].y > 0.5 && p.joints[0].y < 1.5,
                    "{motion:?} pelvis {}",
                    p.joints[0].y
                );
            }
            assert_eq!(airborne > 0, motion == Motion::Jump, "{motion:?}");
        }
    }

    #[test]
    fn placements_do_not_overlap() {
        let config = crate::sim::SimConfig::preset("rig8").unwrap().people;
        for seed in 0..10 {
            let people = place_people(
                &config,
                Vector2::zeros(),
                Vector2::new(2.8, 2.8),
                6,
                10,
                &mut stream(seed, &[]),
            )
            .unwrap();
            for (i, a) in people.iter().enumerate() {
                for b in &people[i + 1..] {
                    let clear = a.area_radius + b.area_radius + 2.0 * config.clearance_m;
                    assert!((a.home - b.home).norm() >= clear - 1e-9);
                }
            }
        }
    }
}
