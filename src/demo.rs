//! `hsfm demo`: the main job on built-in defaults — a simulated `rig4` recorded as an input bag,
//! replayed through the pipeline, evaluated against its ground truth, and drawn before and
//! after optimisation (top view and one camera's view, like the paper's Fig. 3).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use serde::Serialize;

use crate::bag::BagReader;
use crate::body::{BodyModel, BodyParams, COCO17_COUNT};
use crate::eval::{body_params_from_msg, camera_from_world_of, evaluate_bags, EvalReport};
use crate::geometry::{umeyama_se3, Se3, Sim3};
use crate::metrics::{EvalFrame, MetricsConfig, MetricsReport};
use crate::msgs::hsfm_msgs::{RigEstimate, SmplxBodies};
use crate::msgs::sensor_msgs::PointCloud2;
use crate::pipeline::replay::{replay_with_progress, ReplayOptions, ReplaySummary};
use crate::progress::ProgressSink;
use crate::render::{
    figure, palette, render_panel_with, with_heading, write_png, CameraGlyph, Mesh, SceneGlyphs,
    Skeleton, Style, View,
};
use crate::sim::SimConfig;
use crate::simbag::{record_simulation, RecordSummary};

/// What the demo runs.
#[derive(Debug, Clone)]
pub struct DemoOptions {
    /// Directory the bags, metrics and picture are written to (created if missing).
    pub out_dir: PathBuf,
    /// Simulation preset ([`SimConfig::preset`]), e.g. `rig4`.
    pub preset: String,
    /// Seed of the simulation.
    pub seed: u64,
    /// Length of the simulated sequence, seconds.
    pub seconds: f64,
}

impl Default for DemoOptions {
    fn default() -> Self {
        Self {
            out_dir: PathBuf::from("out/demo"),
            preset: "rig4".into(),
            seed: 0,
            seconds: 10.0,
        }
    }
}

/// Where the demo put things and what it measured.
#[derive(Debug, Serialize)]
pub struct DemoReport {
    /// The simulated input bag (`in.mcap`).
    pub input_bag: PathBuf,
    /// The replay's output bag (`out.mcap`).
    pub output_bag: PathBuf,
    /// The evaluation report as JSON (`metrics.json`).
    pub metrics_json: PathBuf,
    /// The before/after picture (`demo.png`).
    pub picture: PathBuf,
    /// Stamp of the pictured timestamp, nanoseconds since the epoch.
    pub picture_stamp_ns: i64,
    /// What the simulation recorded.
    pub record: RecordSummary,
    /// What the replay did.
    pub replay: ReplaySummary,
    /// The output bag's metrics against the ground truth.
    pub eval: EvalReport,
    /// W-MPJPE of the pictured timestamp's world initialisation, metres (`None` when it
    /// cannot be computed, e.g. no camera or person matches the truth).
    pub pictured_w_mpjpe_before_m: Option<f64>,
    /// W-MPJPE of the pictured timestamp's joint solve, metres (`None` as above).
    pub pictured_w_mpjpe_after_m: Option<f64>,
}

/// Errors of the demo, each naming the step.
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    /// Creating the output directory failed.
    #[error("creating {path}: {source}")]
    Dir {
        /// The directory.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Building or recording the simulation failed.
    #[error("simulate: {0}")]
    Simulate(String),
    /// Replaying the input bag failed.
    #[error("replay: {0}")]
    Replay(#[from] crate::pipeline::replay::ReplayError),
    /// Evaluating the output bag failed.
    #[error("eval: {0}")]
    Eval(#[from] crate::eval::EvalError),
    /// Reading the output bag, drawing or encoding the picture (or the metrics JSON) failed.
    #[error("picture: {0}")]
    Picture(String),
    /// Writing a file failed.
    #[error("writing {path}: {source}")]
    Write {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
}

/// Runs simulate → replay → eval → picture; the replay reports its progress to `progress`.
pub fn run_demo(
    options: &DemoOptions,
    model: &BodyModel,
    progress: &mut dyn ProgressSink,
) -> Result<DemoReport, DemoError> {
    let dir = &options.out_dir;
    std::fs::create_dir_all(dir).map_err(|source| DemoError::Dir {
        path: dir.display().to_string(),
        source,
    })?;
    let input_bag = dir.join("in.mcap");
    let output_bag = dir.join("out.mcap");
    let metrics_json = dir.join("metrics.json");
    let picture = dir.join("demo.png");
    let mut config =
        SimConfig::preset(&options.preset).map_err(|e| DemoError::Simulate(e.to_string()))?;
    config.seconds = options.seconds;
    let record = record_simulation(config, model, options.seed, &input_bag, |_, _| {})
        .map_err(|e| DemoError::Simulate(e.to_string()))?;
    let replay = replay_with_progress(
        &input_bag,
        &output_bag,
        model,
        &ReplayOptions::default(),
        progress,
    )?;
    let eval = evaluate_bags(&output_bag, None, model, &MetricsConfig::default())?;
    let json =
        serde_json::to_string_pretty(&eval).map_err(|e| DemoError::Picture(e.to_string()))?;
    std::fs::write(&metrics_json, json).map_err(|source| DemoError::Write {
        path: metrics_json.display().to_string(),
        source,
    })?;
    let pictured = draw_picture(&output_bag, model, &picture)?;
    Ok(DemoReport {
        input_bag,
        output_bag,
        metrics_json,
        picture,
        picture_stamp_ns: pictured.stamp_ns,
        record,
        replay,
        eval,
        pictured_w_mpjpe_before_m: pictured.w_mpjpe_before_m,
        pictured_w_mpjpe_after_m: pictured.w_mpjpe_after_m,
    })
}

/// One timestamp of an output bag, as the picture needs it.
#[derive(Debug, Default)]
struct Snapshot {
    rig: Option<RigEstimate>,
    bodies: Option<SmplxBodies>,
    init_rig: Option<RigEstimate>,
    init_bodies: Option<SmplxBodies>,
    truth_rig: Option<RigEstimate>,
    truth_bodies: Option<SmplxBodies>,
    cloud: Option<PointCloud2>,
}

/// What [`draw_picture`] drew.
#[derive(Debug, Clone, PartialEq)]
pub struct Pictured {
    /// Stamp of the pictured timestamp, nanoseconds since the epoch.
    pub stamp_ns: i64,
    /// W-MPJPE of its world initialisation, metres (`None` when it cannot be computed).
    pub w_mpjpe_before_m: Option<f64>,
    /// W-MPJPE of its joint solve, metres (`None` when it cannot be computed).
    pub w_mpjpe_after_m: Option<f64>,
}

const CAMERA_COLOUR: [u8; 3] = [255, 230, 90];
/// At most this many cloud points are drawn.
const MAX_POINTS: usize = 150_000;

/// Draws the first cold-start timestamp of a replayed bag that carries its ground truth:
/// before (the world initialisation, `/hsfm/init/*`) and after (`/hsfm/rig`, `/hsfm/bodies`,
/// `/hsfm/points`), each as a top view and camera 0's view over the truth in grey. Estimates
/// are aligned onto the truth by the rigid fit of camera centres that W-MPJPE uses, so a
/// wrong metric scale shows.
pub fn draw_picture(
    output_bag: &Path,
    model: &BodyModel,
    png: &Path,
) -> Result<Pictured, DemoError> {
    let bad = |why: String| DemoError::Picture(format!("{}: {why}", output_bag.display()));
    let mut snaps: BTreeMap<i64, Snapshot> = BTreeMap::new();
    let reader = BagReader::open(output_bag).map_err(|e| bad(e.to_string()))?;
    let mut first_init: Option<i64> = None;
    let mut first_stamp: Option<i64> = None;
    for m in reader {
        let Ok(m) = m else { continue };
        let topic = m.topic().to_string();
        if topic == "/ground_truth/rig" && first_stamp.is_none() {
            first_stamp = m
                .decode::<RigEstimate>()
                .ok()
                .map(|r| r.header.stamp.as_nanos());
        }
        let decode_rig = || m.decode::<RigEstimate>().map_err(|e| bad(e.to_string()));
        let decode_bodies = || m.decode::<SmplxBodies>().map_err(|e| bad(e.to_string()));
        match topic.as_str() {
            "/hsfm/init/rig" => {
                let r = decode_rig()?;
                let s = r.header.stamp.as_nanos();
                if first_init.is_some_and(|f| f != s) {
                    continue;
                }
                first_init = Some(s);
                snaps.entry(s).or_default().init_rig = Some(r);
            }
            "/hsfm/init/bodies"
            | "/hsfm/rig"
            | "/hsfm/bodies"
            | "/ground_truth/rig"
            | "/ground_truth/bodies" => {
                let (stamp, slot) = match topic.as_str() {
                    "/hsfm/rig" | "/ground_truth/rig" => {
                        let r = decode_rig()?;
                        (r.header.stamp.as_nanos(), Ok(r))
                    }
                    _ => {
                        let b = decode_bodies()?;
                        (b.header.stamp.as_nanos(), Err(b))
                    }
                };
                if first_init.is_some_and(|f| f != stamp) {
                    continue;
                }
                let snap = snaps.entry(stamp).or_default();
                match (topic.as_str(), slot) {
                    ("/hsfm/rig", Ok(r)) => snap.rig = Some(r),
                    ("/ground_truth/rig", Ok(r)) => snap.truth_rig = Some(r),
                    ("/hsfm/bodies", Err(b)) => snap.bodies = Some(b),
                    ("/hsfm/init/bodies", Err(b)) => snap.init_bodies = Some(b),
                    ("/ground_truth/bodies", Err(b)) => snap.truth_bodies = Some(b),
                    _ => {}
                }
            }
            "/hsfm/points" => {
                let c: PointCloud2 = m.decode().map_err(|e| bad(e.to_string()))?;
                let s = c.header.stamp.as_nanos();
                if first_init.is_none_or(|f| f == s) {
                    snaps.entry(s).or_default().cloud = Some(c);
                }
            }
            _ => {}
        }
    }
    let stamp = first_init
        .ok_or_else(|| bad("no /hsfm/init/rig: no timestamp was solved from pointmaps".into()))?;
    let snap = snaps
        .remove(&stamp)
        .ok_or_else(|| bad(format!("nothing recorded at stamp {stamp}")))?;
    let need = |what: &str| bad(format!("no {what} at the pictured stamp {stamp}"));
    let truth_rig = snap.truth_rig.ok_or_else(|| need("/ground_truth/rig"))?;
    let truth_bodies = snap
        .truth_bodies
        .ok_or_else(|| need("/ground_truth/bodies"))?;
    let rig = snap.rig.ok_or_else(|| need("/hsfm/rig"))?;
    let bodies = snap.bodies.ok_or_else(|| need("/hsfm/bodies"))?;
    let init_rig = snap.init_rig.ok_or_else(|| need("/hsfm/init/rig"))?;
    let init_bodies = snap.init_bodies.ok_or_else(|| need("/hsfm/init/bodies"))?;

    let truth = glyphs(model, &truth_rig, &truth_bodies, None).map_err(bad)?;
    let after = glyphs(model, &rig, &bodies, snap.cloud.as_ref()).map_err(bad)?;
    let before = glyphs(model, &init_rig, &init_bodies, None).map_err(bad)?;
    let after_aligned = align_onto(&after, &truth);
    let before_aligned = align_onto(&before, &truth);
    let w_after = w_mpjpe(model, &rig, &bodies, &truth_rig, &truth_bodies);
    let w_before = w_mpjpe(model, &init_rig, &init_bodies, &truth_rig, &truth_bodies);

    let style = Style::default();
    let up = Vector3::y();
    let top = View::top_fit(up, &[&truth, &after_aligned]);
    let cam = truth
        .cameras
        .first()
        .cloned()
        .ok_or_else(|| bad("the truth has no camera".into()))?;
    let view_cam = View::camera(&cam);
    let size = (640, 400);
    let note = |w: Option<f64>, alpha: f64| {
        vec![
            match w {
                Some(w) => format!("W-MPJPE {w:.3} m"),
                None => "W-MPJPE n/a".into(),
            },
            format!("scale {alpha:.4}"),
        ]
    };
    let notes_before = note(w_before, init_rig.scale);
    let notes_after = note(w_after, rig.scale);
    let cam_name = truth_rig
        .cameras
        .first()
        .map_or("camera 0", |c| c.camera_id.as_str());
    let panels = [
        render_panel_with(
            &before_aligned,
            Some(&truth),
            &top,
            size,
            "before: world initialisation, top view",
            &notes_before,
            &style,
        ),
        render_panel_with(
            &before_aligned,
            Some(&truth),
            &view_cam,
            size,
            &format!("before: seen from {cam_name}"),
            &notes_before,
            &style,
        ),
        render_panel_with(
            &after_aligned,
            Some(&truth),
            &top,
            size,
            "after: HSfM joint optimisation, top view",
            &notes_after,
            &style,
        ),
        render_panel_with(
            &after_aligned,
            Some(&truth),
            &view_cam,
            size,
            &format!("after: seen from {cam_name}"),
            &notes_after,
            &style,
        ),
    ];
    let fig = with_heading(
        &figure(&panels, 2),
        &format!(
            "hsfm demo: people, places and cameras at t = {:.2} s (truth in grey)",
            (stamp - first_stamp.unwrap_or(stamp)) as f64 * 1e-9
        ),
        &style,
    );
    write_png(png, &fig).map_err(|e| DemoError::Picture(e.to_string()))?;
    Ok(Pictured {
        stamp_ns: stamp,
        w_mpjpe_before_m: w_before,
        w_mpjpe_after_m: w_after,
    })
}

/// Cameras, skeletons, meshes and points of one rig and its bodies.
fn glyphs(
    model: &BodyModel,
    rig: &RigEstimate,
    bodies: &SmplxBodies,
    cloud: Option<&PointCloud2>,
) -> Result<SceneGlyphs, String> {
    let mut g = SceneGlyphs::default();
    for c in &rig.cameras {
        let camera_from_world = camera_from_world_of(c).map_err(|e| e.to_string())?;
        g.cameras.push(CameraGlyph {
            fx: c.fx,
            fy: c.fy,
            cx: c.cx,
            cy: c.cy,
            ..CameraGlyph::from_camera_from_world(
                &camera_from_world,
                c.fx,
                c.width,
                c.height,
                CAMERA_COLOUR,
                c.camera_id.clone(),
            )
        });
    }
    for b in &bodies.bodies {
        let params = body_params_from_msg(b)?;
        let posed = model.forward(&params, true).map_err(|e| e.to_string())?;
        let colour = palette(b.person_id as usize);
        g.skeletons.push(Skeleton::smplx(
            posed.joints,
            colour,
            format!("P{}", b.person_id),
        ));
        g.meshes.push(Mesh {
            vertices: posed.vertices,
            faces: model.faces().to_vec(),
            colour,
        });
    }
    if let Some(cloud) = cloud {
        g.points = cloud_points(cloud);
    }
    Ok(g)
}

/// x, y, z and packed rgb of a PointCloud2 with float32 fields, every k-th point so that at
/// most [`MAX_POINTS`] remain.
fn cloud_points(c: &PointCloud2) -> Vec<([f32; 3], [u8; 3])> {
    let offset = |name: &str| {
        c.fields
            .iter()
            .find(|f| f.name == name)
            .map(|f| f.offset as usize)
    };
    let (Some(x), Some(y), Some(z)) = (offset("x"), offset("y"), offset("z")) else {
        return Vec::new();
    };
    let rgb = offset("rgb");
    let step = c.point_step as usize;
    if step == 0 {
        return Vec::new();
    }
    let n = c.data.len() / step;
    let every = n.div_ceil(MAX_POINTS).max(1);
    let f =
        |p: &[u8], o: usize| -> Option<[u8; 4]> { p.get(o..o + 4).and_then(|b| b.try_into().ok()) };
    c.data
        .chunks_exact(step)
        .step_by(every)
        .filter_map(|p| {
            let xyz = [
                f32::from_le_bytes(f(p, x)?),
                f32::from_le_bytes(f(p, y)?),
                f32::from_le_bytes(f(p, z)?),
            ];
            let colour = rgb.and_then(|o| f(p, o)).map_or([160, 160, 160], |b| {
                let v = u32::from_le_bytes(b);
                [(v >> 16) as u8, (v >> 8) as u8, v as u8]
            });
            Some((xyz, colour))
        })
        .collect()
}

/// The estimate moved onto the truth by the rigid fit of camera centres (by camera order).
fn align_onto(est: &SceneGlyphs, truth: &SceneGlyphs) -> SceneGlyphs {
    let source: Vec<Vector3<f64>> = est.cameras.iter().map(CameraGlyph::centre).collect();
    let target: Vec<Vector3<f64>> = truth.cameras.iter().map(CameraGlyph::centre).collect();
    let fit = if source.len() == target.len() {
        umeyama_se3(&source, &target, None).ok()
    } else {
        None
    };
    let t = fit.map_or_else(Sim3::identity, |se3: Se3| Sim3::from_se3(&se3));
    est.transformed(&t)
}

/// COCO-17 keypoints of a body message.
fn coco17(model: &BodyModel, params: &BodyParams) -> Option<Vec<Vector3<f64>>> {
    let indices: Vec<usize> = (0..COCO17_COUNT).collect();
    model.keypoints(params, &indices).ok().map(|k| k.positions)
}

/// W-MPJPE of one timestamp (cameras by id, people by id).
fn w_mpjpe(
    model: &BodyModel,
    rig: &RigEstimate,
    bodies: &SmplxBodies,
    truth_rig: &RigEstimate,
    truth_bodies: &SmplxBodies,
) -> Option<f64> {
    let mut pred_cams = Vec::new();
    let mut true_cams = Vec::new();
    for t in &truth_rig.cameras {
        if let Some(p) = rig.cameras.iter().find(|c| c.camera_id == t.camera_id) {
            pred_cams.push(camera_from_world_of(p).ok()?);
            true_cams.push(camera_from_world_of(t).ok()?);
        }
    }
    let mut pred_joints = Vec::new();
    let mut true_joints = Vec::new();
    for t in &truth_bodies.bodies {
        if let Some(p) = bodies.bodies.iter().find(|b| b.person_id == t.person_id) {
            pred_joints.push(coco17(model, &body_params_from_msg(p).ok()?)?);
            true_joints.push(coco17(model, &body_params_from_msg(t).ok()?)?);
        }
    }
    let frame = EvalFrame {
        pred_camera_from_world: &pred_cams,
        true_camera_from_world: &true_cams,
        pred_joints: &pred_joints,
        true_joints: &true_joints,
    };
    MetricsReport::evaluate(&[frame], &MetricsConfig::default())
        .ok()?
        .w_mpjpe_m
}
