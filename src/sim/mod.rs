//! Synthetic captures with ground truth for everything: the test bed standing in for
//! EgoHumans / EgoExo4D (DESIGN §2, §4, §5).
//!
//! [`Simulation::new`] builds the static part from a [`SimConfig`] (see the presets in
//! [`SimConfig::preset`]), a body model and a seed: the scene ([`scene`]), the people and their
//! motion ([`people`]) and the camera rig ([`cameras`]). [`Simulation::frame`] then produces
//! timestamp k's observations ([`crate::observation::Frame`]: 2D keypoints, boxes, body
//! initialisations, and at pointmap timestamps the pairwise pointmaps and images) with their
//! ground truth ([`FrameTruth`]), deterministically from (seed, k), so that a long sequence
//! streams in constant memory.
//!
//! Conventions: world y up, floor at y = 0, metres; cameras are `camera_from_world` with the
//! optical frame x right, y down, z forward; intrinsics in image pixels with the principal
//! point at the image centre; pointmap pixel (u, v) samples the continuous pointmap
//! coordinate (u + ½, v + ½), with pointmap pixel = s · image pixel − o (the crop). Error
//! models: [`observe`] (keypoints, boxes, body initialisation) and [`pointmaps`]; every one
//! scales with [`SimConfig::noise`] (0 = exact).

pub mod cameras;
pub mod config;
pub mod observe;
pub mod people;
pub mod pointmaps;
mod random;
pub mod raster;
pub mod scene;
pub mod truth;

#[cfg(test)]
mod tests;

pub use cameras::{look_at, pointmap_geometry, SimCamera};
pub use config::{
    BodyInitNoise, CameraConfig, CameraLayout, KeypointNoise, PeopleConfig, PointmapNoise,
    PointmapSize, SceneConfig, SimConfig, SimSetting, PRESET_NAMES,
};
pub use people::{Motion, PersonSpec, PosedPerson};
pub use raster::{Render, View};
pub use scene::{Material, Scene, SceneBox};
pub use truth::{FrameTruth, KeypointStatus, PairTruth, PersonTruth, SimFrame, ViewPersonTruth};

use nalgebra::{Vector2, Vector3};
use rand::Rng;
use rayon::prelude::*;

use crate::body::{BodyError, BodyModel, DEFAULT_NUM_BETAS};
use crate::geometry::Se3;
use crate::observation::{CameraObservation, Frame, RgbImage};
use observe::ViewContext;
use random::{
    stream, uniform, STREAM_BODY_INIT, STREAM_CAMERAS, STREAM_IDENTITY, STREAM_KEYPOINTS,
    STREAM_PEOPLE, STREAM_SCENE,
};

/// Errors of the simulator.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A preset name [`SimConfig::preset`] does not know.
    #[error("unknown simulation preset `{name}`; valid presets: {valid}")]
    UnknownPreset {
        /// The name given.
        name: String,
        /// The preset names, comma-separated.
        valid: String,
    },
    /// A setting of the configuration out of range or inconsistent.
    #[error("simulation setting `{field}`: {message}")]
    BadConfig {
        /// The setting, e.g. `noise` or `cameras`.
        field: &'static str,
        /// What is wrong with it.
        message: String,
    },
    /// A `PATH=VALUE` override ([`SimSetting`], [`SimConfig::with_settings`]) that does not parse or apply.
    #[error("simulation setting `{path}`: {message}")]
    BadSetting {
        /// The override as given.
        path: String,
        /// What is wrong with it.
        message: String,
    },
    /// Something could not be placed in the room without collisions.
    #[error("cannot place a {what}: {message}; use a larger room or fewer of them")]
    Placement {
        /// What, e.g. `camera`.
        what: &'static str,
        /// Why (the room and the constraints).
        message: String,
    },
    /// A frame index past the end of the sequence.
    #[error("frame {index} is out of range: the sequence has {frames} frames")]
    FrameOutOfRange {
        /// The index asked for.
        index: usize,
        /// Frames in the sequence.
        frames: usize,
    },
    /// The body model refused the simulated parameters.
    #[error("body model: {0}")]
    Body(#[from] BodyError),
}

/// Cell size of the vertex clustering of the meshes drawn into occlusion buffers, metres.
const OCCLUSION_CELL_M: f64 = 0.03;

/// A seeded simulation: the static part, and frames on demand.
#[derive(Debug, Clone)]
pub struct Simulation<'m> {
    config: SimConfig,
    seed: u64,
    body: &'m BodyModel,
    scene: Scene,
    cameras: Vec<SimCamera>,
    people: Vec<PersonSpec>,
    labels: Vec<u8>,
    /// The clustered faces drawn into occlusion buffers, and the vertices frames need.
    occlusion_faces: Vec<[u32; 3]>,
    vertex_sets: people::VertexSets,
    keypoint_indices: Vec<usize>,
    /// Scene-only renders of static cameras, reused by every frame (empty for drifting ones).
    static_occlusion: Vec<Option<Render>>,
    static_pointmap: Vec<Option<Render>>,
}

fn draw_count(range: (usize, usize), rng: &mut rand::rngs::StdRng) -> usize {
    let n = range.0 + (uniform(rng, 0.0, (range.1 - range.0 + 1) as f64) as usize);
    n.min(range.1)
}

impl<'m> Simulation<'m> {
    /// Builds the scene, the people's motion and the rig from the config and the seed.
    pub fn new(config: SimConfig, body: &'m BodyModel, seed: u64) -> Result<Self, SimError> {
        config.validate()?;
        let num_betas = body.num_shape_components().min(DEFAULT_NUM_BETAS);
        let mut rng = stream(seed, &[STREAM_PEOPLE]);
        let n_people = draw_count(config.people.count, &mut rng);
        let half = Vector2::new(
            config.scene.action_half_extent_m.0,
            config.scene.action_half_extent_m.1,
        );
        let people = people::place_people(
            &config.people,
            Vector2::zeros(),
            half,
            n_people,
            num_betas,
            &mut rng,
        )?;
        let keep_out: Vec<(Vector2<f64>, f64)> = people
            .iter()
            .map(|p| (p.home, p.area_radius + 0.2))
            .collect();
        let scene = Scene::generate(&config.scene, &keep_out, &mut stream(seed, &[STREAM_SCENE]));
        let aim = if people.is_empty() {
            Vector3::new(0.0, 1.0, 0.0)
        } else {
            let c = people.iter().map(|p| p.home).sum::<Vector2<f64>>() / people.len() as f64;
            Vector3::new(c.x, 1.0, c.y)
        };
        let mut rng = stream(seed, &[STREAM_CAMERAS]);
        let n_cameras = draw_count(config.cameras.count, &mut rng);
        let cameras = cameras::place_cameras(
            &config.cameras,
            config.pointmap_size,
            &scene,
            &aim,
            &keep_out,
            n_cameras,
            &mut rng,
        )?;
        Self::from_parts(config, body, seed, scene, cameras, people)
    }

    /// A simulation of a hand-built scene, rig and people (tests, special set-ups).
    pub fn from_parts(
        config: SimConfig,
        body: &'m BodyModel,
        seed: u64,
        scene: Scene,
        cameras: Vec<SimCamera>,
        people: Vec<PersonSpec>,
    ) -> Result<Self, SimError> {
        config.validate()?;
        if let Some(first) = cameras.first() {
            let size = (first.pointmap_width, first.pointmap_height);
            if let Some(odd) = cameras
                .iter()
                .find(|c| (c.pointmap_width, c.pointmap_height) != size)
            {
                return Err(SimError::BadConfig {
                    field: "cameras",
                    message: format!(
                        "{} has a {}×{} pointmap but {} has {}×{}; pairs need one network resolution",
                        odd.camera_id,
                        odd.pointmap_width,
                        odd.pointmap_height,
                        first.camera_id,
                        size.0,
                        size.1
                    ),
                });
            }
        }
        let labels = raster::vertex_labels(body);
        let occlusion_faces = raster::cluster_faces(body, OCCLUSION_CELL_M);
        let down = config.keypoint_noise.occlusion_downsample;
        let images = config.images;
        let renders: Vec<(Option<Render>, Option<Render>)> = cameras
            .par_iter()
            .map(|cam| {
                if !cam.is_static() {
                    return (None, None);
                }
                let pose = cam.camera_from_world;
                (
                    Some(raster::render_scene(
                        &scene,
                        &occlusion_view(cam, &pose, down),
                        false,
                    )),
                    Some(raster::render_scene(
                        &scene,
                        &pointmap_view(cam, &pose),
                        images,
                    )),
                )
            })
            .collect();
        let (static_occlusion, static_pointmap) = renders.into_iter().unzip();
        Ok(Simulation {
            config,
            seed,
            body,
            scene,
            cameras,
            people,
            labels,
            vertex_sets: people::VertexSets::new(body, &occlusion_faces),
            occlusion_faces,
            keypoint_indices: people::all_keypoints(),
            static_occlusion,
            static_pointmap,
        })
    }

    /// The configuration simulated.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }
    /// The seed every random draw derives from.
    pub fn seed(&self) -> u64 {
        self.seed
    }
    /// The body model of the people.
    pub fn body(&self) -> &BodyModel {
        self.body
    }
    /// The static scene (room, boxes, the people's area).
    pub fn scene(&self) -> &Scene {
        &self.scene
    }
    /// The cameras' ground truth (poses at t = 0; see [`FrameTruth::camera_from_world`]).
    pub fn cameras(&self) -> &[SimCamera] {
        &self.cameras
    }
    /// The people's static descriptions (identity, shape, motion), in person-id order.
    pub fn people(&self) -> &[PersonSpec] {
        &self.people
    }
    /// Number of timestamps.
    pub fn num_frames(&self) -> usize {
        self.config.num_frames()
    }
    /// Time of timestamp k, seconds from the start.
    pub fn time_of(&self, k: usize) -> f64 {
        k as f64 / self.config.fps
    }
    /// Stamp of timestamp k, nanoseconds since the epoch.
    pub fn stamp_ns(&self, k: usize) -> i64 {
        self.config.start_ns + (self.time_of(k) * 1e9).round() as i64
    }
    /// Whether timestamp k carries pointmaps (k = 0 and every `pointmap_every_s`).
    pub fn has_pointmaps(&self, k: usize) -> bool {
        k == 0
            || self
                .config
                .pointmap_step()
                .is_some_and(|s| k.is_multiple_of(s))
    }

    /// The people posed at timestamp k (world frame, on the floor), with every mesh vertex.
    pub fn posed_people(&self, k: usize) -> Result<Vec<PosedPerson>, SimError> {
        self.pose_at(k, true)
    }

    /// Keypoints-only frames skin only the vertices of the occlusion meshes and the feet.
    fn pose_at(&self, k: usize, all_vertices: bool) -> Result<Vec<PosedPerson>, SimError> {
        let t = self.time_of(k);
        self.people
            .par_iter()
            .map(|p| {
                people::pose_person(
                    self.body,
                    p,
                    t,
                    &self.keypoint_indices,
                    &self.vertex_sets,
                    all_vertices,
                )
            })
            .collect()
    }

    /// Timestamp k's observations and ground truth.
    pub fn frame(&self, k: usize) -> Result<SimFrame, SimError> {
        let frames = self.num_frames();
        if k >= frames {
            return Err(SimError::FrameOutOfRange { index: k, frames });
        }
        let t = self.time_of(k);
        let with_pointmaps = self.has_pointmaps(k);
        let poses: Vec<Se3> = self
            .cameras
            .iter()
            .map(|c| c.camera_from_world_at(t))
            .collect();
        let posed = self.pose_at(k, with_pointmaps)?;
        let colours: Vec<[[f32; 3]; 3]> = self.people.iter().map(|p| p.colours).collect();
        let faces = self.body.faces();
        let down = self.config.keypoint_noise.occlusion_downsample;
        let images = self.config.images;
        type Rendered = (Render, Option<Render>, Vec<Option<[f64; 4]>>);
        let renders: Vec<Rendered> = (0..self.cameras.len())
            .into_par_iter()
            .map(|c| {
                let cam = &self.cameras[c];
                let occ_view = occlusion_view(cam, &poses[c], down);
                let mut occ = match &self.static_occlusion[c] {
                    Some(r) => r.clone(),
                    None => raster::render_scene(&self.scene, &occ_view, false),
                };
                // The occlusion camera is K / down, so its boxes times down are image pixels.
                let d = f64::from(down.max(1));
                let boxes = raster::draw_people(
                    &mut occ,
                    &occ_view,
                    &posed,
                    &colours,
                    &self.occlusion_faces,
                    &self.labels,
                    Some(&self.vertex_sets.occlusion),
                )
                .into_iter()
                .map(|b| b.map(|b| b.map(|x| x * d)))
                .collect();
                let pm = with_pointmaps.then(|| {
                    let view = pointmap_view(cam, &poses[c]);
                    let mut r = match &self.static_pointmap[c] {
                        Some(r) => r.clone(),
                        None => raster::render_scene(&self.scene, &view, images),
                    };
                    raster::draw_people(&mut r, &view, &posed, &colours, faces, &self.labels, None);
                    r
                });
                (occ, pm, boxes)
            })
            .collect();
        let noise = self.config.noise;
        let observed: Vec<(CameraObservation, Vec<ViewPersonTruth>)> = (0..self.cameras.len())
            .into_par_iter()
            .map(|c| self.observe_camera(c, k, &poses[c], &renders[c], &posed, noise))
            .collect();
        let (mut cameras, views): (Vec<CameraObservation>, Vec<Vec<ViewPersonTruth>>) =
            observed.into_iter().unzip();
        let mut pointmaps = Vec::new();
        let mut pairs = Vec::new();
        let mut depth_maps = Vec::new();
        if with_pointmaps {
            let pm_renders: Vec<Render> =
                renders.iter().filter_map(|(_, p, _)| p.clone()).collect();
            for (i, j, pm, scale, pose_error) in pointmaps::all_pairs(
                &self.cameras,
                &poses,
                &pm_renders,
                &self.config.pointmap_noise,
                noise,
                self.seed,
                k,
            ) {
                pointmaps.push(pm);
                pairs.push(PairTruth {
                    camera_i: i,
                    camera_j: j,
                    scale,
                    rotation_error_deg: pose_error.rotation_deg,
                    confidence_quality: pose_error.quality,
                });
            }
            for (obs, r) in cameras.iter_mut().zip(&pm_renders) {
                if images {
                    obs.image = Some(RgbImage {
                        width: r.width,
                        height: r.height,
                        data: r.colour.iter().flatten().copied().collect(),
                    });
                }
            }
            depth_maps = pm_renders.into_iter().map(|r| r.depth).collect();
        }
        let people_truth = posed
            .into_iter()
            .zip(&self.people)
            .map(|(p, spec)| PersonTruth {
                person_id: p.person_id,
                motion: spec.motion,
                params: p.params,
                joints: p.joints,
                keypoints: p.keypoints,
                keypoint_available: p.keypoint_available,
                jumping: p.jumping,
                lowest_vertex_y: p.lowest_vertex_y,
            })
            .collect();
        let stamp_ns = self.stamp_ns(k);
        Ok(SimFrame {
            frame: Frame {
                stamp_ns,
                cameras,
                pointmaps,
            },
            truth: FrameTruth {
                index: k,
                time_s: t,
                stamp_ns,
                camera_from_world: poses,
                people: people_truth,
                views,
                pairs,
                depth_maps,
            },
        })
    }

    fn observe_camera(
        &self,
        c: usize,
        k: usize,
        pose: &Se3,
        renders: &(Render, Option<Render>, Vec<Option<[f64; 4]>>),
        posed: &[PosedPerson],
        noise: f64,
    ) -> (CameraObservation, Vec<ViewPersonTruth>) {
        let cam = &self.cameras[c];
        let (occlusion_camera, _, _) =
            cam.downsampled(self.config.keypoint_noise.occlusion_downsample);
        let ctx = ViewContext {
            camera: cam,
            camera_from_world: *pose,
            occlusion: &renders.0,
            occlusion_camera,
        };
        let mut people = Vec::new();
        let mut truths = Vec::with_capacity(posed.len());
        let biased: Vec<PosedPerson>;
        let posed = if self.config.keypoint_noise.joint_bias_m > 0.0 {
            biased = posed
                .iter()
                .map(|p| {
                    observe::with_joint_bias(p, self.seed, self.config.keypoint_noise.joint_bias_m)
                })
                .collect();
            &biased[..]
        } else {
            posed
        };
        let kp = &self.config.keypoint_noise;
        let camera_centre = pose.inverse().translation;
        for (h, person) in posed.iter().enumerate() {
            let mut rng = stream(self.seed, &[STREAM_KEYPOINTS, k as u64, c as u64, h as u64]);
            let projected = renders.2.get(h).copied().flatten();
            // The back-view swap has a stream of its own, so the other draws keep their values
            // whatever its rate.
            let back_swap = kp.back_swap_rate > 0.0 && {
                let mut rng = stream(
                    self.seed,
                    &[STREAM_KEYPOINTS, k as u64, c as u64, h as u64, u64::MAX],
                );
                let p = noise * kp.back_swap_rate * observe::facing_away(person, &camera_centre);
                random::chance(&mut rng, p)
            };
            let surfaced;
            let seen = if kp.surface_offset_m > 0.0 {
                surfaced =
                    observe::with_surface_offsets(person, &camera_centre, kp.surface_offset_m);
                &surfaced
            } else {
                person
            };
            let (obs, truth) =
                observe::observe_person(&ctx, seen, h, projected, kp, noise, back_swap, &mut rng);
            if let Some(mut obs) = obs {
                if self.config.body_init {
                    let mut rng =
                        stream(self.seed, &[STREAM_BODY_INIT, k as u64, c as u64, h as u64]);
                    let shared = observe::person_betas_error(
                        person.person_id,
                        person.params.betas.len(),
                        &self.config.body_init_noise,
                        self.seed,
                    );
                    obs.body_init = Some(observe::body_init(
                        person,
                        pose,
                        &self.config.body_init_noise,
                        noise,
                        &shared,
                        &mut rng,
                    ));
                }
                people.push(obs);
            }
            truths.push(truth);
        }
        if kp.identity_swap_rate > 0.0 && people.len() >= 2 {
            let mut rng = stream(self.seed, &[STREAM_IDENTITY, k as u64, c as u64]);
            if random::chance(&mut rng, kp.identity_swap_rate) {
                let a = rng.random_range(0..people.len());
                let b = (a + rng.random_range(1..people.len())) % people.len();
                let (id_a, id_b) = (people[a].person_id, people[b].person_id);
                people[a].person_id = id_b;
                people[b].person_id = id_a;
                for truth in &mut truths {
                    if truth.person_id == id_a {
                        truth.reported_id = id_b;
                    } else if truth.person_id == id_b {
                        truth.reported_id = id_a;
                    }
                }
            }
        }
        (
            CameraObservation {
                camera_id: cam.camera_id.clone(),
                width: cam.width,
                height: cam.height,
                people,
                image: None,
            },
            truths,
        )
    }

    /// Every frame in order.
    pub fn frames(&self) -> impl Iterator<Item = Result<SimFrame, SimError>> + '_ {
        (0..self.num_frames()).map(move |k| self.frame(k))
    }
}

/// The occlusion buffer's view: the whole image at 1/`down`.
fn occlusion_view(cam: &SimCamera, pose: &Se3, down: u32) -> View {
    let (camera, width, height) = cam.downsampled(down);
    View {
        camera_from_world: *pose,
        camera,
        width,
        height,
    }
}

/// The pointmap's view.
fn pointmap_view(cam: &SimCamera, pose: &Se3) -> View {
    View {
        camera_from_world: *pose,
        camera: cam.pointmap_intrinsics(),
        width: cam.pointmap_width,
        height: cam.pointmap_height,
    }
}
