//! The output messages of a solved timestamp (DESIGN §4): `/tf`, cameras as PoseArray and
//! CameraInfo, the metric coloured point cloud, body meshes as MarkerArray, `hsfm_msgs`
//! bodies and rig estimate. Both drivers (node and replay) publish exactly these.

use std::collections::{BTreeMap, BTreeSet};

use nalgebra::Vector3;

use crate::body::{BodyModel, BodyParams};
use crate::geometry::{Se3, So3};
use crate::msgs::builtin_interfaces::Duration;
use crate::msgs::convert::{body_to_msg, camera_to_world_pose, header, transform_from_se3};
use crate::msgs::diagnostic_msgs::DiagnosticArray;
use crate::msgs::geometry_msgs::{Point, Pose, PoseArray, TransformStamped, Vector3 as MsgVector3};
use crate::msgs::hsfm_msgs::{CameraEstimate, RigEstimate, SmplxBodies, SmplxBody};
use crate::msgs::sensor_msgs::{CameraInfo, PointCloud2, PointField};
use crate::msgs::std_msgs::{ColorRGBA, Header};
use crate::msgs::tf2_msgs::TFMessage;
use crate::msgs::visualization_msgs::{Marker, MarkerArray};
use crate::msgs::{self, MsgError, RosMessage};
use crate::observation::RgbImage;
use crate::solver::cold::ColdSolution;
use crate::solver::sequence::{CameraSolution, FrameSolution, SolveKind};

/// Output settings (the node's parameters of the same names).
#[derive(Debug, Clone, PartialEq)]
pub struct OutputConfig {
    /// `frame_id` of every world-frame output.
    pub world_frame: String,
    /// Prefix of the output topics (`/hsfm` → `/hsfm/cameras`, …).
    pub topic_prefix: String,
    /// Solver mode name reported in the rig estimate.
    pub mode: String,
    /// Publish `/tf`: each camera's optical frame and each body's pelvis (`body_<id>`) in the world frame.
    pub publish_tf: bool,
    /// Publish the scene point cloud (`points`).
    pub publish_cloud: bool,
    /// Publish the body meshes (`body_meshes`).
    pub publish_meshes: bool,
    /// Publish the world initialisation of each joint solve on `init/rig` and `init/bodies`
    /// (before-and-after views, debugging the initialisation).
    pub publish_init: bool,
    /// Every this-many-th pointmap pixel and row goes into the cloud.
    pub cloud_stride: usize,
    /// Pixels whose best DUSt3R confidence is below this are left out of the cloud.
    pub cloud_min_confidence: f32,
    /// Mesh decimation: vertices are clustered on a grid of this cell size (metres) on the
    /// rest mesh; 0 keeps the full mesh.
    pub mesh_cell_m: f64,
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            world_frame: "hsfm_world".into(),
            topic_prefix: "/hsfm".into(),
            mode: "fast".into(),
            publish_tf: true,
            publish_cloud: true,
            publish_meshes: true,
            publish_init: true,
            cloud_stride: 2,
            cloud_min_confidence: 3.0,
            mesh_cell_m: 0.04,
        }
    }
}

impl OutputConfig {
    /// Every topic [`OutputBuilder::build`] can publish on with these settings and cameras, with
    /// its type (`pkg/msg/Type`), in a fixed order: what a live driver declares up front.
    pub fn topics(&self, cameras: &[String]) -> Vec<(String, &'static str)> {
        let t = |name: &str| format!("{}/{name}", self.topic_prefix.trim_end_matches('/'));
        let mut out = Vec::new();
        if self.publish_tf {
            out.push(("/tf".to_string(), TFMessage::TYPE_NAME));
        }
        out.push((t("cameras"), PoseArray::TYPE_NAME));
        for c in cameras {
            out.push((t(&format!("{c}/camera_info")), CameraInfo::TYPE_NAME));
        }
        out.push((t("bodies"), SmplxBodies::TYPE_NAME));
        if self.publish_meshes {
            out.push((t("body_meshes"), MarkerArray::TYPE_NAME));
        }
        if self.publish_cloud {
            out.push((t("points"), PointCloud2::TYPE_NAME));
        }
        out.push((t("rig"), RigEstimate::TYPE_NAME));
        if self.publish_init {
            out.push((t("init/bodies"), SmplxBodies::TYPE_NAME));
            out.push((t("init/rig"), RigEstimate::TYPE_NAME));
        }
        out.push(("/diagnostics".to_string(), DiagnosticArray::TYPE_NAME));
        out
    }
}

/// One message of any output type.
#[derive(Debug, Clone, PartialEq)]
#[allow(
    clippy::large_enum_variant,
    reason = "built once per timestamp and moved, never stored in bulk"
)]
pub enum OutputMessage {
    /// The cameras and pelvises on `/tf`.
    Tf(TFMessage),
    /// The camera poses (`cameras`), in the world frame.
    Cameras(PoseArray),
    /// One camera's intrinsics (`<camera>/camera_info`).
    CameraInfo(CameraInfo),
    /// The scene point cloud from the pointmaps (`points`), in the world frame, metres.
    Cloud(PointCloud2),
    /// The body meshes (`body_meshes`).
    Meshes(MarkerArray),
    /// The bodies (`bodies`, `init/bodies`).
    Bodies(SmplxBodies),
    /// The rig estimate (`rig`, `init/rig`).
    Rig(RigEstimate),
    /// The node's status on `/diagnostics`.
    Diagnostics(DiagnosticArray),
}

impl OutputMessage {
    /// `pkg/msg/Type`.
    pub fn type_name(&self) -> &'static str {
        match self {
            OutputMessage::Tf(_) => TFMessage::TYPE_NAME,
            OutputMessage::Cameras(_) => PoseArray::TYPE_NAME,
            OutputMessage::CameraInfo(_) => CameraInfo::TYPE_NAME,
            OutputMessage::Cloud(_) => PointCloud2::TYPE_NAME,
            OutputMessage::Meshes(_) => MarkerArray::TYPE_NAME,
            OutputMessage::Bodies(_) => SmplxBodies::TYPE_NAME,
            OutputMessage::Rig(_) => RigEstimate::TYPE_NAME,
            OutputMessage::Diagnostics(_) => DiagnosticArray::TYPE_NAME,
        }
    }

    /// The `ros2msg` schema text of the type.
    pub fn schema_text(&self) -> Result<&'static str, MsgError> {
        match self {
            OutputMessage::Tf(_) => TFMessage::schema_text(),
            OutputMessage::Cameras(_) => PoseArray::schema_text(),
            OutputMessage::CameraInfo(_) => CameraInfo::schema_text(),
            OutputMessage::Cloud(_) => PointCloud2::schema_text(),
            OutputMessage::Meshes(_) => MarkerArray::schema_text(),
            OutputMessage::Bodies(_) => SmplxBodies::schema_text(),
            OutputMessage::Rig(_) => RigEstimate::schema_text(),
            OutputMessage::Diagnostics(_) => DiagnosticArray::schema_text(),
        }
    }

    /// CDR bytes (encapsulation header included).
    pub fn encode(&self) -> Result<Vec<u8>, MsgError> {
        match self {
            OutputMessage::Tf(m) => msgs::encode(m),
            OutputMessage::Cameras(m) => msgs::encode(m),
            OutputMessage::CameraInfo(m) => msgs::encode(m),
            OutputMessage::Cloud(m) => msgs::encode(m),
            OutputMessage::Meshes(m) => msgs::encode(m),
            OutputMessage::Bodies(m) => msgs::encode(m),
            OutputMessage::Rig(m) => msgs::encode(m),
            OutputMessage::Diagnostics(m) => msgs::encode(m),
        }
    }
}

/// A message and the topic it goes out on.
#[derive(Debug, Clone, PartialEq)]
pub struct Outgoing {
    /// Resolved topic name, e.g. `/hsfm/rig`.
    pub topic: String,
    /// The message.
    pub message: OutputMessage,
}

/// A decimated mesh: the vertices kept (indices into the model's) and faces over them.
#[derive(Debug, Clone, PartialEq)]
pub struct DecimatedMesh {
    /// Indices of the model's vertices kept, ascending.
    pub vertex_ids: Vec<usize>,
    /// Triangles as indices into `vertex_ids`, with the model's winding.
    pub faces: Vec<[u32; 3]>,
}

impl DecimatedMesh {
    /// Vertex clustering on the rest mesh: one representative vertex per grid cell of
    /// `cell_m` metres, faces remapped, degenerate and repeated faces dropped. Posing moves
    /// the representatives with the body, so the mesh deforms like the full one.
    pub fn new(model: &BodyModel, cell_m: f64) -> Result<Self, crate::body::BodyError> {
        let rest = model.forward(
            &BodyParams::rest(model.num_shape_components().clamp(1, 10)),
            true,
        )?;
        let n = rest.vertices.len();
        if cell_m <= 0.0 || !cell_m.is_finite() {
            return Ok(Self {
                vertex_ids: (0..n).collect(),
                faces: model.faces().to_vec(),
            });
        }
        let mut cells: BTreeMap<(i64, i64, i64), u32> = BTreeMap::new();
        let mut vertex_ids = Vec::new();
        let mut remap = vec![0u32; n];
        for (v, p) in rest.vertices.iter().enumerate() {
            let key = (
                (p.x / cell_m).floor() as i64,
                (p.y / cell_m).floor() as i64,
                (p.z / cell_m).floor() as i64,
            );
            let id = *cells.entry(key).or_insert_with(|| {
                vertex_ids.push(v);
                (vertex_ids.len() - 1) as u32
            });
            remap[v] = id;
        }
        let mut seen = BTreeSet::new();
        let mut faces = Vec::new();
        for f in model.faces() {
            let g = f.map(|v| remap.get(v as usize).copied().unwrap_or(0));
            if g[0] == g[1] || g[1] == g[2] || g[0] == g[2] {
                continue;
            }
            let mut key = g;
            key.sort_unstable();
            if seen.insert(key) {
                faces.push(g);
            }
        }
        Ok(Self { vertex_ids, faces })
    }
}

/// The colour of person `id` (a fixed palette, so ids keep their colour).
pub fn person_colour(id: u32) -> [f32; 3] {
    const PALETTE: [[f32; 3]; 8] = [
        [0.90, 0.30, 0.25],
        [0.25, 0.60, 0.90],
        [0.35, 0.80, 0.35],
        [0.95, 0.70, 0.20],
        [0.70, 0.40, 0.85],
        [0.20, 0.80, 0.80],
        [0.95, 0.50, 0.70],
        [0.60, 0.60, 0.60],
    ];
    PALETTE[id as usize % PALETTE.len()]
}

/// The TF child frame of a camera's optical frame.
pub fn optical_frame(camera_id: &str) -> String {
    format!("{camera_id}_optical_frame")
}

fn camera_estimate(c: &CameraSolution) -> CameraEstimate {
    CameraEstimate {
        camera_id: c.camera_id.clone(),
        camera_to_world: camera_to_world_pose(&c.camera_from_world),
        fx: c.fx,
        fy: c.fy,
        cx: c.cx,
        cy: c.cy,
        width: c.width,
        height: c.height,
    }
}

/// Builds the outputs of solved timestamps; remembers which people it has published, so a
/// person who leaves gets a DELETE marker.
#[derive(Debug, Clone)]
pub struct OutputBuilder {
    config: OutputConfig,
    mesh: DecimatedMesh,
    published_people: BTreeSet<u32>,
    /// Standing height per person, with the betas it was computed for.
    heights: BTreeMap<u32, (Vec<f64>, f64)>,
}

impl OutputBuilder {
    /// Output builders of `config` for `model`, with the body mesh decimated at `config.mesh_cell_m`.
    ///
    /// # Errors
    ///
    /// A [`BodyError`](crate::body::BodyError) if the mesh cannot be decimated.
    pub fn new(model: &BodyModel, config: OutputConfig) -> Result<Self, crate::body::BodyError> {
        let mesh = DecimatedMesh::new(model, config.mesh_cell_m)?;
        Ok(Self {
            config,
            mesh,
            published_people: BTreeSet::new(),
            heights: BTreeMap::new(),
        })
    }

    /// The output settings.
    pub fn config(&self) -> &OutputConfig {
        &self.config
    }

    /// The decimated body mesh the `body_meshes` markers use.
    pub fn mesh(&self) -> &DecimatedMesh {
        &self.mesh
    }

    fn topic(&self, name: &str) -> String {
        format!("{}/{name}", self.config.topic_prefix.trim_end_matches('/'))
    }

    fn world_header(&self, stamp_ns: i64) -> Result<Header, MsgError> {
        header(stamp_ns, &self.config.world_frame)
    }

    /// Every output of one solved timestamp. `scene` and `images` (per camera of the scene,
    /// at pointmap resolution) give the cloud at timestamps that solved the scene.
    pub fn build(
        &mut self,
        model: &BodyModel,
        solution: &FrameSolution,
        scene: Option<&ColdSolution>,
        images: &[Option<RgbImage>],
    ) -> Result<Vec<Outgoing>, OutputError> {
        let stamp = solution.stamp_ns;
        let world = self.world_header(stamp)?;
        let mut out = Vec::new();
        let posed: Vec<(u32, &BodyParams, crate::body::BodyOutput)> = solution
            .people
            .iter()
            .map(|(id, p)| Ok((*id, p, model.forward(p, self.config.publish_meshes)?)))
            .collect::<Result<_, crate::body::BodyError>>()?;
        if self.config.publish_tf {
            let mut transforms = Vec::new();
            for c in &solution.cameras {
                transforms.push(TransformStamped {
                    header: world.clone(),
                    child_frame_id: optical_frame(&c.camera_id),
                    transform: transform_from_se3(&c.camera_from_world.inverse()),
                });
            }
            for (id, p, body) in &posed {
                let pelvis = Se3::new(So3::exp(&p.pose[0]), body.joints[0]);
                transforms.push(TransformStamped {
                    header: world.clone(),
                    child_frame_id: format!("body_{id}"),
                    transform: transform_from_se3(&pelvis),
                });
            }
            out.push(Outgoing {
                topic: "/tf".into(),
                message: OutputMessage::Tf(TFMessage { transforms }),
            });
        }
        out.push(Outgoing {
            topic: self.topic("cameras"),
            message: OutputMessage::Cameras(PoseArray {
                header: world.clone(),
                poses: solution
                    .cameras
                    .iter()
                    .map(|c| camera_to_world_pose(&c.camera_from_world))
                    .collect(),
            }),
        });
        for c in &solution.cameras {
            let (fx, fy, cx, cy) = (c.fx, c.fy, c.cx, c.cy);
            out.push(Outgoing {
                topic: self.topic(&format!("{}/camera_info", c.camera_id)),
                message: OutputMessage::CameraInfo(CameraInfo {
                    header: header(stamp, &optical_frame(&c.camera_id))?,
                    height: c.height,
                    width: c.width,
                    distortion_model: "plumb_bob".into(),
                    d: vec![0.0; 5],
                    k: [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
                    r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                    p: [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
                    ..CameraInfo::default()
                }),
            });
        }
        let bodies = posed
            .iter()
            .map(|(id, p, body)| self.smplx_body(model, *id, p, &body.joints))
            .collect::<Result<Vec<_>, _>>()?;
        out.push(Outgoing {
            topic: self.topic("bodies"),
            message: OutputMessage::Bodies(SmplxBodies {
                header: world.clone(),
                model: model.name().to_string(),
                bodies,
            }),
        });
        if let (true, Some(init)) = (self.config.publish_init, &solution.init) {
            let bodies = init
                .people
                .iter()
                .map(|(id, p)| {
                    let joints = model.forward(p, false)?.joints;
                    self.smplx_body(model, *id, p, &joints)
                })
                .collect::<Result<Vec<_>, OutputError>>()?;
            out.push(Outgoing {
                topic: self.topic("init/bodies"),
                message: OutputMessage::Bodies(SmplxBodies {
                    header: world.clone(),
                    model: model.name().to_string(),
                    bodies,
                }),
            });
            out.push(Outgoing {
                topic: self.topic("init/rig"),
                message: OutputMessage::Rig(RigEstimate {
                    header: world.clone(),
                    cameras: init.cameras.iter().map(camera_estimate).collect(),
                    scale: init.alpha,
                    mode: "init".into(),
                    cold_start: solution.kind == SolveKind::Cold,
                    used_pointmaps: true,
                    ..RigEstimate::default()
                }),
            });
        }
        if self.config.publish_meshes {
            let mut markers = Vec::new();
            for (id, _, body) in &posed {
                markers.push(self.mesh_marker(&world, *id, &body.vertices));
            }
            let now: BTreeSet<u32> = posed.iter().map(|(id, _, _)| *id).collect();
            for gone in self.published_people.difference(&now) {
                markers.push(Marker {
                    header: world.clone(),
                    ns: "hsfm_bodies".into(),
                    id: *gone as i32,
                    action: Marker::DELETE,
                    ..Marker::default()
                });
            }
            self.published_people = now;
            out.push(Outgoing {
                topic: self.topic("body_meshes"),
                message: OutputMessage::Meshes(MarkerArray { markers }),
            });
        }
        if self.config.publish_cloud && solution.kind != SolveKind::KeypointsOnly {
            if let Some(scene) = scene {
                out.push(Outgoing {
                    topic: self.topic("points"),
                    message: OutputMessage::Cloud(self.cloud(world.clone(), scene, images)),
                });
            }
        }
        out.push(Outgoing {
            topic: self.topic("rig"),
            message: OutputMessage::Rig(RigEstimate {
                header: world,
                cameras: solution.cameras.iter().map(camera_estimate).collect(),
                scale: solution.alpha,
                mode: self.config.mode.clone(),
                cold_start: solution.kind == SolveKind::Cold,
                used_pointmaps: solution.kind != SolveKind::KeypointsOnly,
                iterations: solution.iterations as u32,
                solve_time_s: solution.solve_time_s,
                loss_humans: solution.loss_humans,
                loss_places: solution.loss_places,
                loss_total: solution.loss_humans + solution.loss_places,
            }),
        });
        Ok(out)
    }

    fn smplx_body(
        &mut self,
        model: &BodyModel,
        id: u32,
        p: &BodyParams,
        joints: &[Vector3<f64>],
    ) -> Result<SmplxBody, OutputError> {
        let height_m = self.height(model, id, p)?;
        Ok(body_to_msg(id, p, joints, height_m))
    }

    /// Standing height ([`BodyModel::standing_height`]), cached per person and betas.
    fn height(&mut self, model: &BodyModel, id: u32, p: &BodyParams) -> Result<f64, OutputError> {
        if let Some((betas, h)) = self.heights.get(&id) {
            if betas == &p.betas {
                return Ok(*h);
            }
        }
        let h = model.standing_height(&p.betas)?;
        self.heights.insert(id, (p.betas.clone(), h));
        Ok(h)
    }

    fn mesh_marker(&self, world: &Header, id: u32, vertices: &[Vector3<f64>]) -> Marker {
        let [r, g, b] = person_colour(id);
        let points = self
            .mesh
            .faces
            .iter()
            .flat_map(|f| f.iter())
            .filter_map(|&k| self.mesh.vertex_ids.get(k as usize))
            .filter_map(|&v| vertices.get(v))
            .map(|p| Point {
                x: p.x,
                y: p.y,
                z: p.z,
            })
            .collect();
        Marker {
            header: world.clone(),
            ns: "hsfm_bodies".into(),
            id: id as i32,
            r#type: Marker::TRIANGLE_LIST,
            action: Marker::ADD,
            pose: Pose::default(),
            scale: MsgVector3 {
                x: 1.0,
                y: 1.0,
                z: 1.0,
            },
            color: ColorRGBA { r, g, b, a: 1.0 },
            lifetime: Duration::default(),
            points,
            ..Marker::default()
        }
    }

    /// The metric cloud of a scene solve: every `cloud_stride`-th pixel of every view whose
    /// best confidence over the pairs reaches `cloud_min_confidence`, coloured from the view's
    /// image (grey without one). Fields x, y, z (float32) and rgb (float32-packed, as PCL).
    fn cloud(
        &self,
        header: Header,
        scene: &ColdSolution,
        images: &[Option<RgbImage>],
    ) -> PointCloud2 {
        let problem = &scene.problem;
        // The scene's grid (a warm solve holds every 2nd pixel) and the pointmaps' resolution,
        // which the images have.
        let (w, h) = (problem.width, problem.height);
        let (full_w, full_h) = problem.pointmap_size();
        let min_w = self.config.cloud_min_confidence.max(1.0).ln();
        let stride = self.config.cloud_stride.max(1);
        let mut data = Vec::new();
        let mut count = 0u32;
        for v in 0..problem.num_cameras() {
            let mut best = vec![0f32; w * h];
            for pair in &problem.pairs {
                for side in 0..2 {
                    let (view, _, weights) = pair.side(side);
                    if view == v {
                        for (b, &x) in best.iter_mut().zip(weights) {
                            *b = b.max(x);
                        }
                    }
                }
            }
            let image = images.get(v).and_then(|i| i.as_ref()).filter(|i| {
                i.width as usize == full_w
                    && i.height as usize == full_h
                    && i.data.len() == 3 * full_w * full_h
            });
            for (px, &held) in best.iter().enumerate() {
                let (x, y) = problem.grid_position(px);
                if !x.is_multiple_of(stride) || !y.is_multiple_of(stride) || held < min_w {
                    continue;
                }
                let p = scene.alpha * problem.world_point(&scene.scene, v, px);
                if !p.iter().all(|c| c.is_finite()) {
                    continue;
                }
                let i = y * full_w + x;
                let [r, g, b] = image.map_or([160, 160, 160], |im| {
                    [im.data[3 * i], im.data[3 * i + 1], im.data[3 * i + 2]]
                });
                let rgb = f32::from_bits(((r as u32) << 16) | ((g as u32) << 8) | b as u32);
                for c in [p.x as f32, p.y as f32, p.z as f32, rgb] {
                    data.extend_from_slice(&c.to_le_bytes());
                }
                count += 1;
            }
        }
        let field = |name: &str, offset: u32| PointField {
            name: name.into(),
            offset,
            datatype: PointField::FLOAT32,
            count: 1,
        };
        PointCloud2 {
            header,
            height: 1,
            width: count,
            fields: vec![
                field("x", 0),
                field("y", 4),
                field("z", 8),
                field("rgb", 12),
            ],
            is_bigendian: false,
            point_step: 16,
            row_step: 16 * count,
            data,
            is_dense: true,
        }
    }
}

/// Errors building outputs.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OutputError {
    /// An output message could not be built (e.g. a stamp outside ROS 2's time range).
    #[error("output message: {0}")]
    Msg(#[from] MsgError),
    /// The body model could not pose a body or build the mesh.
    #[error("body model: {0}")]
    Body(#[from] crate::body::BodyError),
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cloud of a scene held on every 2nd pixel is the full grid's cloud at stride 2:
    /// the same points in the same order, coloured from the same image pixels; so is it at
    /// stride 4.
    #[test]
    fn a_cloud_from_a_scene_on_a_grid_is_the_full_grids_cloud() {
        use crate::sim::{PointmapSize, SimConfig, Simulation};
        use crate::solver::cold::{solve_cold, ColdOptions};
        use crate::solver::prepared::PreparedFrame;
        use crate::solver::warm_full::{solve_warm_full, WarmFullOptions};
        let model = BodyModel::open_body().expect("open body");
        let mut config = SimConfig::preset("rig4").expect("preset");
        let (w, h) = (64, 36);
        config.pointmap_size = PointmapSize::Fixed {
            width: w,
            height: h,
        };
        (config.seconds, config.fps, config.pointmap_every_s) = (0.6, 10.0, 0.5);
        config.images = false;
        let sim = Simulation::new(config, &model, 2).expect("sim");
        let first = solve_cold(
            &model,
            &sim.frame(0).expect("frame").frame,
            &ColdOptions::default(),
        )
        .expect("cold");
        let next = sim.frame(5).expect("frame");
        assert!(!next.frame.pointmaps.is_empty());
        let warm = |scene_stride| {
            let known = |id: u32| first.body(id);
            let options = WarmFullOptions {
                scene_stride,
                ..WarmFullOptions::default()
            };
            let f = &next.frame;
            let prepared = PreparedFrame::at_pointmaps(f, &first.problem.camera_ids, &f.pointmaps);
            solve_warm_full(&model, &prepared, &f.pointmaps, &first, &known, &options)
                .expect("warm")
                .full
        };
        let (full, half) = (warm(1), warm(2));
        assert_eq!(half.problem.stride, 2);
        let images: Vec<Option<RgbImage>> = (0..4u8)
            .map(|v| {
                let data = (0..3 * w * h)
                    .map(|k| (k as u8).wrapping_mul(7) ^ v)
                    .collect();
                Some(RgbImage {
                    width: w,
                    height: h,
                    data,
                })
            })
            .collect();
        let cloud = |scene: &ColdSolution, cloud_stride| {
            let config = OutputConfig {
                cloud_stride,
                ..OutputConfig::default()
            };
            let builder = OutputBuilder::new(&model, config).expect("builder");
            builder.cloud(Header::default(), scene, &images)
        };
        let reference = cloud(&full, 2);
        assert!(reference.width > 100, "{} points", reference.width);
        assert_eq!(cloud(&half, 2), reference);
        // Every 4th pixel: the points of the full grid's stride-4 cloud.
        assert_eq!(cloud(&half, 4), cloud(&full, 4));
    }

    #[test]
    fn decimated_mesh_is_small_and_indexes_kept_vertices() {
        let model = BodyModel::open_body().expect("open body");
        let full = DecimatedMesh::new(&model, 0.0).expect("mesh");
        assert_eq!(full.faces.len(), model.faces().len());
        let mesh = DecimatedMesh::new(&model, 0.04).expect("mesh");
        assert!(
            mesh.faces.len() < model.faces().len() / 4,
            "{} faces",
            mesh.faces.len()
        );
        assert!(mesh.faces.len() > 300, "{} faces", mesh.faces.len());
        for f in &mesh.faces {
            assert!(f.iter().all(|&k| (k as usize) < mesh.vertex_ids.len()));
            assert!(f[0] != f[1] && f[1] != f[2] && f[0] != f[2]);
        }
    }
}
