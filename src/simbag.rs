//! Simulated rigs recorded as input bags: what `hsfm simulate` writes, and what `hsfm replay`
//! and `hsfm eval` read back (DESIGN §2, §4).
//!
//! [`record_simulation`] runs a [`Simulation`] frame by frame and streams every frame into a
//! rosbag2-compatible MCAP bag ([`crate::bag`]), so memory stays bounded by one frame whatever
//! the recording's length. Per camera `<cam>` and frame k, with `header.stamp` = the frame's
//! exposure stamp and `frame_id` = `<cam>_optical_frame`:
//!
//! | topic | type | when |
//! |---|---|---|
//! | `/<cam>/image` | `sensor_msgs/msg/Image` (rgb8, pointmap resolution) | frames with pointmaps, when the config has images |
//! | `/<cam>/pointmaps` | `hsfm_msgs/msg/PairPointmap`, one per directed pair whose first view is `<cam>` | frames with pointmaps |
//! | `/<cam>/keypoints` | `hsfm_msgs/msg/HumanObservations` | every frame |
//! | `/ground_truth/rig` | `hsfm_msgs/msg/RigEstimate` (mode `ground_truth`) | every frame |
//! | `/ground_truth/bodies` | `hsfm_msgs/msg/SmplxBodies` | every frame |
//!
//! Ground truth is in the simulator's world frame, `frame_id` [`GROUND_TRUTH_FRAME`]: the true
//! cameras' `camera_to_world` pose and intrinsics (image pixels, fx = fy), scale 1, and every
//! person's true SMPL-X parameters, 55 posed joints and standing height.
//!
//! **Log-time contract** (the replay synchroniser relies on it): the messages of frame k are
//! logged at `log_time` = stamp + i · step for i = 1, 2, … in the order images (camera order),
//! pointmaps (camera order, then the simulator's pair order), keypoints (camera order), ground
//! truth rig, ground truth bodies; `publish_time` = `log_time`. The step is [`LOG_STEP_NS`]
//! unless a frame's messages would not fit before the next frame's stamp, in which case it
//! shrinks so that log times stay strictly increasing across the whole bag.
//!
//! QoS: images and keypoints are offered with the sensor-data profile ([`SENSOR_DATA_QOS`]);
//! pointmaps (rare, large, expensive to recompute) and ground truth with the writer's default
//! (reliable, keep last 10).

use std::collections::HashMap;
use std::fmt;
use std::io::{Seek, Write};
use std::path::Path;
use std::time::Instant;

use serde::Serialize;

use crate::bag::{BagError, BagWriter, Durability, History, Qos, Reliability};
use crate::body::{BodyError, BodyModel};
use crate::geometry::{PinholeCamera, Se3};
use crate::msgs::convert::{
    body_to_msg, camera_to_msg, camera_to_world_pose, header, image_to_msg, pointmap_to_msg,
};
use crate::msgs::hsfm_msgs::{
    CameraEstimate, HumanObservations, PairPointmap, RigEstimate, SmplxBodies,
};
use crate::msgs::sensor_msgs::Image;
use crate::msgs::MsgError;
use crate::sim::{FrameTruth, SimConfig, SimError, Simulation};

/// Ground-truth rig topic.
pub const TOPIC_GROUND_TRUTH_RIG: &str = "/ground_truth/rig";
/// Ground-truth bodies topic.
pub const TOPIC_GROUND_TRUTH_BODIES: &str = "/ground_truth/bodies";
/// `frame_id` of the ground truth: the simulator's world (y up, floor at y = 0, metres).
pub const GROUND_TRUTH_FRAME: &str = "ground_truth_world";
/// `mode` of a ground-truth [`RigEstimate`].
pub const GROUND_TRUTH_MODE: &str = "ground_truth";
/// Default offset between consecutive messages of one frame in log time, nanoseconds.
pub const LOG_STEP_NS: u64 = 1_000;

/// rclcpp's sensor-data QoS profile (`rmw_qos_profile_sensor_data`): keep last 5, best effort,
/// volatile.
pub const SENSOR_DATA_QOS: Qos = Qos {
    history: History::KeepLast,
    depth: 5,
    reliability: Reliability::BestEffort,
    durability: Durability::Volatile,
};

/// `/<cam>/image`.
pub fn image_topic(camera_id: &str) -> String {
    format!("/{camera_id}/image")
}

/// `/<cam>/pointmaps`.
pub fn pointmaps_topic(camera_id: &str) -> String {
    format!("/{camera_id}/pointmaps")
}

/// `/<cam>/keypoints`.
pub fn keypoints_topic(camera_id: &str) -> String {
    format!("/{camera_id}/keypoints")
}

/// `<cam>_optical_frame`, the `frame_id` of a camera's messages.
pub fn optical_frame(camera_id: &str) -> String {
    format!("{camera_id}_optical_frame")
}

/// Errors of recording a simulation.
#[derive(Debug, thiserror::Error)]
pub enum SimBagError {
    /// The simulation could not be built or a frame could not be generated.
    #[error("{path}: simulation: {source}")]
    Sim {
        /// The bag being recorded.
        path: String,
        /// The simulator's error.
        source: SimError,
    },
    /// Creating, writing or closing the bag failed (the error names the file).
    #[error(transparent)]
    Bag(BagError),
    /// A bag error that does not name the file itself.
    #[error("{path}: {source}")]
    Write {
        /// The bag being recorded.
        path: String,
        /// The bag error.
        source: BagError,
    },
    /// A simulated value that does not fit its message (e.g. a stamp outside ROS 2's range).
    #[error("{path}: frame {frame}: {source}")]
    Message {
        /// The bag being recorded.
        path: String,
        /// Index of the frame.
        frame: usize,
        /// The message error.
        source: MsgError,
    },
    /// The body model could not evaluate a person (standing height).
    #[error("{path}: {source}")]
    Body {
        /// The bag being recorded.
        path: String,
        /// The body model's error.
        source: BodyError,
    },
    /// A stamp before the epoch: MCAP log times are unsigned.
    #[error("{path}: frame {frame}: stamp {stamp_ns} ns is before the epoch; MCAP log times are unsigned (set a start_ns >= 0)")]
    NegativeStamp {
        /// The bag being recorded.
        path: String,
        /// Index of the frame.
        frame: usize,
        /// The frame's stamp, nanoseconds since the epoch (negative).
        stamp_ns: i64,
    },
}

fn bag_error(path: &str, e: BagError) -> SimBagError {
    match e {
        BagError::Io { .. } | BagError::Mcap { .. } => SimBagError::Bag(e),
        other => SimBagError::Write {
            path: path.to_string(),
            source: other,
        },
    }
}

/// Messages written, per topic kind.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct MessageCounts {
    /// `/<cam>/image`.
    pub images: u64,
    /// `/<cam>/pointmaps` (one per directed pair).
    pub pointmaps: u64,
    /// `/<cam>/keypoints`.
    pub keypoints: u64,
    /// `/ground_truth/rig` and `/ground_truth/bodies`.
    pub ground_truth: u64,
}

impl MessageCounts {
    /// All messages.
    pub fn total(&self) -> u64 {
        self.images + self.pointmaps + self.keypoints + self.ground_truth
    }
}

/// What [`record_simulation`] wrote.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordSummary {
    /// The bag file.
    pub path: String,
    /// The simulation preset (the config's name).
    pub preset: String,
    /// Seed of the simulation.
    pub seed: u64,
    /// Frames (timestamps) recorded.
    pub frames: usize,
    /// Frames carrying pointmaps (and images, when enabled).
    pub pointmap_frames: usize,
    /// Cameras in the rig.
    pub cameras: usize,
    /// People in the simulation.
    pub people: usize,
    /// Messages written, per kind.
    pub messages: MessageCounts,
    /// Size of the finished file.
    pub bytes: u64,
    /// Span of the recording: frames / fps, seconds.
    pub recorded_s: f64,
    /// Wall-clock time spent simulating and writing, seconds.
    pub elapsed_s: f64,
}

impl fmt::Display for RecordSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let m = &self.messages;
        write!(
            f,
            "wrote {}: preset `{}` seed {}, {} frames ({} with pointmaps), {} cameras, {} people; \
             messages: {} image, {} pointmaps, {} keypoints, {} ground truth ({} total); \
             {:.1} MB; {:.2} s recorded in {:.2} s",
            self.path,
            self.preset,
            self.seed,
            self.frames,
            self.pointmap_frames,
            self.cameras,
            self.people,
            m.images,
            m.pointmaps,
            m.keypoints,
            m.ground_truth,
            m.total(),
            self.bytes as f64 / 1e6,
            self.recorded_s,
            self.elapsed_s
        )
    }
}

/// Simulates `config` with `body` and `seed` and records it into the bag `out` (created or
/// truncated). `progress(done, total)` is called after each frame. Errors name the file.
pub fn record_simulation(
    config: SimConfig,
    body: &BodyModel,
    seed: u64,
    out: &Path,
    progress: impl FnMut(usize, usize),
) -> Result<RecordSummary, SimBagError> {
    let started = Instant::now();
    let path = out.display().to_string();
    let preset = config.name.clone();
    let sim = Simulation::new(config, body, seed).map_err(|source| SimBagError::Sim {
        path: path.clone(),
        source,
    })?;
    let mut writer = BagWriter::create(out).map_err(|e| bag_error(&path, e))?;
    let messages = write_simulation(&sim, &mut writer, &path, progress)?;
    let mut sink = writer.finish().map_err(|e| bag_error(&path, e))?;
    sink.flush().map_err(|source| {
        SimBagError::Bag(BagError::Io {
            path: path.clone(),
            source,
        })
    })?;
    drop(sink);
    let bytes = std::fs::metadata(out)
        .map_err(|source| {
            SimBagError::Bag(BagError::Io {
                path: path.clone(),
                source,
            })
        })?
        .len();
    let frames = sim.num_frames();
    Ok(RecordSummary {
        path,
        preset,
        seed,
        frames,
        pointmap_frames: (0..frames).filter(|&k| sim.has_pointmaps(k)).count(),
        cameras: sim.cameras().len(),
        people: sim.people().len(),
        messages,
        bytes,
        recorded_s: frames as f64 / sim.config().fps,
        elapsed_s: started.elapsed().as_secs_f64(),
    })
}

/// The log-time step for frames `1e9 / fps` ns apart holding up to `per_frame` messages:
/// [`LOG_STEP_NS`], or less when that would run into the next frame.
pub fn log_step_ns(fps: f64, per_frame: usize) -> u64 {
    let interval = (1e9 / fps).floor();
    let n = per_frame as f64 + 1.0;
    if interval.is_finite() && (LOG_STEP_NS as f64) * n < interval {
        LOG_STEP_NS
    } else if interval.is_finite() {
        ((interval / n).floor() as u64).max(1)
    } else {
        1
    }
}

/// Streams every frame of `sim` into `writer` (topics as in the module docs; `name` names the
/// bag in errors). The writer is not finished. `progress(done, total)` is called after each
/// frame.
pub fn write_simulation<W: Write + Seek>(
    sim: &Simulation<'_>,
    writer: &mut BagWriter<W>,
    name: &str,
    mut progress: impl FnMut(usize, usize),
) -> Result<MessageCounts, SimBagError> {
    let cameras = sim.cameras();
    let images = sim.config().images;
    let bag = |e| bag_error(name, e);
    for cam in cameras {
        let id = &cam.camera_id;
        if images {
            writer
                .add_typed_topic::<Image>(&image_topic(id), SENSOR_DATA_QOS)
                .map_err(bag)?;
        }
        writer
            .add_typed_topic::<PairPointmap>(&pointmaps_topic(id), Qos::default())
            .map_err(bag)?;
        writer
            .add_typed_topic::<HumanObservations>(&keypoints_topic(id), SENSOR_DATA_QOS)
            .map_err(bag)?;
    }
    writer
        .add_typed_topic::<RigEstimate>(TOPIC_GROUND_TRUTH_RIG, Qos::default())
        .map_err(bag)?;
    writer
        .add_typed_topic::<SmplxBodies>(TOPIC_GROUND_TRUTH_BODIES, Qos::default())
        .map_err(bag)?;

    let mut heights = HashMap::new();
    for p in sim.people() {
        let h = sim
            .body()
            .standing_height(&p.betas)
            .map_err(|source| SimBagError::Body {
                path: name.to_string(),
                source,
            })?;
        heights.insert(p.person_id, h);
    }
    let n = cameras.len();
    let per_frame = if images { n } else { 0 } + n * n.saturating_sub(1) + n + 2;
    let step = log_step_ns(sim.config().fps, per_frame);
    let camera_index: HashMap<&str, usize> = cameras
        .iter()
        .enumerate()
        .map(|(i, c)| (c.camera_id.as_str(), i))
        .collect();
    let frames = sim.num_frames();
    let mut counts = MessageCounts::default();
    for k in 0..frames {
        let sim_frame = sim.frame(k).map_err(|source| SimBagError::Sim {
            path: name.to_string(),
            source,
        })?;
        let mut frame = sim_frame.frame;
        let truth = sim_frame.truth;
        let stamp = frame.stamp_ns;
        let base = u64::try_from(stamp).map_err(|_| SimBagError::NegativeStamp {
            path: name.to_string(),
            frame: k,
            stamp_ns: stamp,
        })?;
        let msg_err = |source| SimBagError::Message {
            path: name.to_string(),
            frame: k,
            source,
        };
        let mut seq = 0u64;
        let mut next_time = || {
            seq += 1;
            base + seq * step
        };
        for obs in &frame.cameras {
            if let Some(img) = &obs.image {
                let msg =
                    image_to_msg(img, stamp, &optical_frame(&obs.camera_id)).map_err(msg_err)?;
                let t = next_time();
                writer
                    .write(&image_topic(&obs.camera_id), &msg, t, t)
                    .map_err(bag)?;
                counts.images += 1;
            }
        }
        // Stable: keeps the simulator's pair order within each first view.
        frame
            .pointmaps
            .sort_by_key(|p| camera_index.get(p.camera_i.as_str()).copied());
        for pm in frame.pointmaps.drain(..) {
            let msg = pointmap_to_msg(&pm, stamp, &optical_frame(&pm.camera_i)).map_err(msg_err)?;
            drop(pm);
            let t = next_time();
            writer
                .write(&pointmaps_topic(&msg.camera_i), &msg, t, t)
                .map_err(bag)?;
            counts.pointmaps += 1;
        }
        for obs in &frame.cameras {
            let msg = camera_to_msg(obs, stamp, &optical_frame(&obs.camera_id)).map_err(msg_err)?;
            let t = next_time();
            writer
                .write(&keypoints_topic(&obs.camera_id), &msg, t, t)
                .map_err(bag)?;
            counts.keypoints += 1;
        }
        let mut rig = ground_truth_rig(sim, &truth).map_err(msg_err)?;
        rig.used_pointmaps = sim.has_pointmaps(k);
        let t = next_time();
        writer
            .write(TOPIC_GROUND_TRUTH_RIG, &rig, t, t)
            .map_err(bag)?;
        let bodies = ground_truth_bodies(sim.body().name(), &truth, &heights).map_err(msg_err)?;
        let t = next_time();
        writer
            .write(TOPIC_GROUND_TRUTH_BODIES, &bodies, t, t)
            .map_err(bag)?;
        counts.ground_truth += 2;
        progress(k + 1, frames);
    }
    Ok(counts)
}

/// One camera's `CameraEstimate`: pose, pinhole intrinsics in image pixels (fx = fy) and the
/// image size.
pub fn camera_estimate(
    camera_id: &str,
    camera_from_world: &Se3,
    intrinsics: &PinholeCamera,
    width: u32,
    height: u32,
) -> CameraEstimate {
    CameraEstimate {
        camera_id: camera_id.to_string(),
        camera_to_world: camera_to_world_pose(camera_from_world),
        fx: intrinsics.focal,
        fy: intrinsics.focal,
        cx: intrinsics.principal_point.x,
        cy: intrinsics.principal_point.y,
        width,
        height,
    }
}

/// The ground-truth `RigEstimate` of one frame: every true camera at the frame's time, scale 1,
/// mode [`GROUND_TRUTH_MODE`], no solve statistics. `used_pointmaps` is left false (the
/// recorder sets it to whether the frame carries pointmaps).
pub fn ground_truth_rig(sim: &Simulation<'_>, truth: &FrameTruth) -> Result<RigEstimate, MsgError> {
    let cameras = sim
        .cameras()
        .iter()
        .zip(&truth.camera_from_world)
        .map(|(cam, pose)| {
            camera_estimate(&cam.camera_id, pose, &cam.intrinsics, cam.width, cam.height)
        })
        .collect();
    Ok(RigEstimate {
        header: header(truth.stamp_ns, GROUND_TRUTH_FRAME)?,
        cameras,
        scale: 1.0,
        mode: GROUND_TRUTH_MODE.to_string(),
        ..RigEstimate::default()
    })
}

/// The ground-truth `SmplxBodies` of one frame; `model` names the body model, `heights` maps
/// person ids to standing heights (missing ids get 0).
pub fn ground_truth_bodies(
    model: &str,
    truth: &FrameTruth,
    heights: &HashMap<u32, f64>,
) -> Result<SmplxBodies, MsgError> {
    Ok(SmplxBodies {
        header: header(truth.stamp_ns, GROUND_TRUTH_FRAME)?,
        model: model.to_string(),
        bodies: truth
            .people
            .iter()
            .map(|p| {
                body_to_msg(
                    p.person_id,
                    &p.params,
                    &p.joints,
                    heights.get(&p.person_id).copied().unwrap_or(0.0),
                )
            })
            .collect(),
    })
}

#[cfg(test)]
mod tests;
