//! Metrics of an output bag against ground truth: what `hsfm eval` computes (DESIGN §7).
//!
//! [`evaluate_bags`] reads the estimates of an output bag ([`TOPIC_RIG`], `RigEstimate`, and
//! [`TOPIC_BODIES`], `SmplxBodies`) and the ground truth ([`TOPIC_GROUND_TRUTH_RIG`] and
//! [`TOPIC_GROUND_TRUTH_BODIES`], from a separate input bag or from the output bag itself when
//! replay copied them through), pairs them by `header.stamp` (never by log time), matches
//! cameras by `camera_id` and people by `person_id`, evaluates the 17 COCO body keypoints of
//! every body with the body model, and builds the paper's metrics ([`MetricsReport`]) over every
//! matched timestamp, and separately over the timestamps the solver ran with pointmaps (`full`)
//! and without (`keypoints_only`), by the estimate's `used_pointmaps`.
//!
//! Bags are streamed; what is kept per timestamp is the cameras' poses and the people's 17
//! keypoints. Damage is not fatal: a corrupt chunk or a truncated end, an undecodable message,
//! an invalid camera pose or body is skipped and reported in [`EvalReport::warnings`]. Fatal:
//! an unreadable file, a required topic with no messages, a topic of the wrong type, and no
//! timestamp to evaluate.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::path::Path;

use nalgebra::Vector3;
use serde::ser::{Error as _, Serialize, Serializer};

use crate::bag::{BagError, BagMessage, BagReader};
use crate::body::{BodyModel, COCO17_COUNT, NUM_JOINTS};
use crate::geometry::Se3;
use crate::metrics::{EvalFrame, MetricsConfig, MetricsError, MetricsReport};
/// The conversions of estimates back to poses and body parameters (in [`crate::msgs::convert`],
/// beside their builders).
pub use crate::msgs::convert::{body_params_from_msg, camera_from_world_of};
use crate::msgs::hsfm_msgs::{RigEstimate, SmplxBodies};
use crate::msgs::{MsgError, RosMessage};
pub use crate::simbag::{TOPIC_GROUND_TRUTH_BODIES, TOPIC_GROUND_TRUTH_RIG};

/// The estimated rig topic of an output bag.
pub const TOPIC_RIG: &str = "/hsfm/rig";
/// The estimated bodies topic of an output bag.
pub const TOPIC_BODIES: &str = "/hsfm/bodies";
/// A body's joints disagreeing with the loaded model's by more than this (metres) is reported.
pub const JOINT_MISMATCH_WARN_M: f64 = 5e-3;

/// Errors of `hsfm eval`.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// A bag that cannot be opened or read (the error names the file).
    #[error(transparent)]
    Bag(BagError),
    /// A required topic has no messages in the file.
    #[error("{path}: no messages on {topic} ({type_name}){hint}; topics in the file: {present}")]
    MissingTopic {
        /// The bag.
        path: String,
        /// The topic, e.g. `/hsfm/rig`.
        topic: &'static str,
        /// The message type expected on it.
        type_name: &'static str,
        /// Text appended to the message (e.g. which bag to pass); may be empty.
        hint: &'static str,
        /// The topics the file has, with their types.
        present: String,
    },
    /// A topic carries another message type (or an incompatible schema of the right name).
    #[error("{path}: topic {topic} carries {found}, expected {expected}")]
    WrongType {
        /// The bag.
        path: String,
        /// The topic.
        topic: String,
        /// The message type expected.
        expected: &'static str,
        /// The message type (or schema) found.
        found: String,
    },
    /// No timestamp could be evaluated.
    #[error("nothing to evaluate in {output} against {truth}: {reason}")]
    NothingToEvaluate {
        /// The output bag.
        output: String,
        /// The ground-truth bag.
        truth: String,
        /// Why no timestamp was evaluated.
        reason: String,
    },
    /// The truth is not the ground truth of this output (another rig, recording or seed).
    #[error(
        "{truth} is not the ground truth of {output}: {reason}. Pass the bag this output was \
         replayed from with --truth, or leave --truth out when the output carries its input's \
         ground truth"
    )]
    WrongTruth {
        /// The output bag.
        output: String,
        /// The ground-truth bag.
        truth: String,
        /// How they disagree (cameras, people or stamps).
        reason: String,
    },
    /// The metrics refused the matched data.
    #[error("metrics: {0}")]
    Metrics(#[from] MetricsError),
}

/// A truth whose stamps match fewer than this share of the output's is refused.
pub const MIN_MATCHED_STAMP_SHARE: f64 = 0.5;

/// The camera ids of every timestamp of a side.
fn camera_ids(rigs: &BTreeMap<i64, RigEntry>) -> BTreeSet<&str> {
    rigs.values()
        .flat_map(|r| r.cameras.iter().map(|(id, _)| id.as_str()))
        .collect()
}

fn id_list(ids: &BTreeSet<&str>) -> String {
    if ids.is_empty() {
        "none".into()
    } else {
        ids.iter().copied().collect::<Vec<_>>().join(", ")
    }
}

/// Why `other` is not the same ground truth as `own` (the copy an output bag carries of its
/// input's): other cameras, other stamps, or other poses or people at the same stamps.
fn truth_differs(own: &Side, other: &Side) -> Option<String> {
    let (a, b) = (camera_ids(&own.rigs), camera_ids(&other.rigs));
    if a != b {
        return Some(format!(
            "the output carries its input's ground truth with cameras {}, this truth has {}",
            id_list(&a),
            id_list(&b)
        ));
    }
    let common: Vec<i64> = own
        .rigs
        .keys()
        .filter(|s| other.rigs.contains_key(s))
        .copied()
        .collect();
    if (common.len() as f64) < MIN_MATCHED_STAMP_SHARE * own.rigs.len() as f64 {
        return Some(format!(
            "the output carries its input's ground truth, and only {} of its {} stamps are in \
             this truth",
            common.len(),
            own.rigs.len()
        ));
    }
    const TOL_M: f64 = 1e-4;
    for stamp in &common {
        let (Some(x), Some(y)) = (own.rigs.get(stamp), other.rigs.get(stamp)) else {
            continue;
        };
        for (id, p) in &x.cameras {
            if let Some((_, q)) = y.cameras.iter().find(|(j, _)| j == id) {
                let d = (p.inverse().translation - q.inverse().translation).norm();
                if d.is_nan() || d > TOL_M {
                    return Some(format!(
                        "at stamp {stamp} ns camera `{id}` is {d:.3} m from where the ground \
                         truth carried by the output puts it (another recording or seed?)"
                    ));
                }
            }
        }
        let (Some(x), Some(y)) = (own.bodies.get(stamp), other.bodies.get(stamp)) else {
            continue;
        };
        for (id, kp) in x {
            match y.iter().find(|(j, _)| j == id) {
                None => {
                    return Some(format!(
                        "at stamp {stamp} ns person {id} of the ground truth carried by the \
                         output is not in this truth"
                    ))
                }
                Some((_, kq)) => {
                    let d = kp
                        .iter()
                        .zip(kq)
                        .map(|(u, v)| (u - v).norm())
                        .fold(0.0, f64::max);
                    if d.is_nan() || d > TOL_M {
                        return Some(format!(
                            "at stamp {stamp} ns person {id} is {d:.3} m from the ground truth \
                             carried by the output (another recording or seed?)"
                        ));
                    }
                }
            }
        }
    }
    None
}

/// Refuses a truth whose cameras are not the output's or whose stamps mostly miss the
/// output's; warns when some stamps miss.
fn check_truth_fits(
    pred: &Side,
    gt: &Side,
    own_truth: bool,
    notes: &mut Notes,
) -> Result<(), EvalError> {
    let wrong = |reason: String| EvalError::WrongTruth {
        output: pred.path.clone(),
        truth: gt.path.clone(),
        reason,
    };
    let (p, t) = (camera_ids(&pred.rigs), camera_ids(&gt.rigs));
    // Fewer cameras than its own input's truth (a replay limited with --cameras, or cameras
    // never estimated: counted in `cameras_missed`) is fine; any other difference is another
    // rig's truth.
    if p != t && !(own_truth && p.is_subset(&t)) {
        return Err(wrong(format!(
            "the output estimates cameras {}, the truth has cameras {}",
            id_list(&p),
            id_list(&t)
        )));
    }
    let n = pred.rigs.len();
    let matched = pred.rigs.keys().filter(|s| gt.rigs.contains_key(s)).count();
    if (matched as f64) < MIN_MATCHED_STAMP_SHARE * n as f64 {
        return Err(wrong(format!(
            "only {matched} of the output's {n} stamps are in the truth (output: {}; truth: {})",
            stamp_span(pred.rigs.keys().copied()),
            stamp_span(gt.rigs.keys().copied())
        )));
    }
    if matched < n {
        notes.add("stamps without truth", || {
            format!(
                "{} of the output's {n} stamps are not in the truth {} and are not evaluated",
                n - matched,
                gt.path
            )
        });
    }
    Ok(())
}

/// Warnings grouped by kind: the first message of each kind and how many more.
#[derive(Debug, Default)]
struct Notes(Vec<(String, String, usize)>);

impl Notes {
    fn add(&mut self, kind: impl Into<String>, message: impl FnOnce() -> String) {
        let kind = kind.into();
        match self.0.iter_mut().find(|(k, _, _)| *k == kind) {
            Some((_, _, n)) => *n += 1,
            None => self.0.push((kind, message(), 0)),
        }
    }

    fn into_strings(self) -> Vec<String> {
        self.0
            .into_iter()
            .map(|(_, m, n)| {
                if n == 0 {
                    m
                } else {
                    format!("{m} (and {n} more like it)")
                }
            })
            .collect()
    }
}

/// One timestamp's rig: whether pointmaps took part, and the cameras by id.
#[derive(Debug, Clone)]
struct RigEntry {
    used_pointmaps: bool,
    cameras: Vec<(String, Se3)>,
}

/// One person at one timestamp: id and COCO-17 keypoints.
type Person = (u32, Vec<Vector3<f64>>);

/// One side (prediction or truth) of the evaluation, by stamp.
#[derive(Debug)]
struct Side {
    rig_topic: &'static str,
    bodies_topic: &'static str,
    path: String,
    rigs: BTreeMap<i64, RigEntry>,
    bodies: BTreeMap<i64, Vec<Person>>,
    rig_messages: usize,
    body_messages: usize,
    models: BTreeSet<String>,
    max_joint_deviation_m: f64,
}

impl Side {
    fn new(rig_topic: &'static str, bodies_topic: &'static str, path: &Path) -> Self {
        Side {
            rig_topic,
            bodies_topic,
            path: path.display().to_string(),
            rigs: BTreeMap::new(),
            bodies: BTreeMap::new(),
            rig_messages: 0,
            body_messages: 0,
            models: BTreeSet::new(),
            max_joint_deviation_m: 0.0,
        }
    }

    fn add_rig(&mut self, msg: RigEstimate, notes: &mut Notes) {
        self.rig_messages += 1;
        let stamp = msg.header.stamp.as_nanos();
        let mut cameras: Vec<(String, Se3)> = Vec::with_capacity(msg.cameras.len());
        for est in &msg.cameras {
            if cameras.iter().any(|(id, _)| *id == est.camera_id) {
                notes.add(format!("{} duplicate camera", self.rig_topic), || {
                    format!(
                        "{}: {} at stamp {stamp} lists camera `{}` twice; the first kept",
                        self.path, self.rig_topic, est.camera_id
                    )
                });
                continue;
            }
            match camera_from_world_of(est) {
                Ok(pose) => cameras.push((est.camera_id.clone(), pose)),
                Err(why) => notes.add(format!("{} invalid camera", self.rig_topic), || {
                    format!(
                        "{}: {} at stamp {stamp}: camera `{}` skipped: {why}",
                        self.path, self.rig_topic, est.camera_id
                    )
                }),
            }
        }
        let entry = RigEntry {
            used_pointmaps: msg.used_pointmaps,
            cameras,
        };
        if self.rigs.insert(stamp, entry).is_some() {
            notes.add(format!("{} duplicate stamp", self.rig_topic), || {
                format!(
                    "{}: {} has two messages stamped {stamp}; the later one kept",
                    self.path, self.rig_topic
                )
            });
        }
    }

    fn add_bodies(&mut self, msg: SmplxBodies, body: &BodyModel, notes: &mut Notes) {
        self.body_messages += 1;
        let stamp = msg.header.stamp.as_nanos();
        self.models.insert(msg.model.clone());
        let indices: Vec<usize> = (0..COCO17_COUNT).collect();
        let mut people: Vec<Person> = Vec::with_capacity(msg.bodies.len());
        for b in &msg.bodies {
            if people.iter().any(|(id, _)| *id == b.person_id) {
                notes.add(format!("{} duplicate person", self.bodies_topic), || {
                    format!(
                        "{}: {} at stamp {stamp} lists person {} twice; the first kept",
                        self.path, self.bodies_topic, b.person_id
                    )
                });
                continue;
            }
            let keypoints = body_params_from_msg(b).and_then(|params| {
                let kp = body
                    .keypoints(&params, &indices)
                    .map_err(|e| e.to_string())?;
                if b.joints.len() == NUM_JOINTS * 3 {
                    let out = body.forward(&params, false).map_err(|e| e.to_string())?;
                    for (j, c) in out.joints.iter().zip(b.joints.chunks_exact(3)) {
                        let d =
                            (j - Vector3::new(f64::from(c[0]), f64::from(c[1]), f64::from(c[2])))
                                .norm();
                        if d.is_finite() {
                            self.max_joint_deviation_m = self.max_joint_deviation_m.max(d);
                        }
                    }
                }
                Ok(kp.positions)
            });
            match keypoints {
                Ok(k) => people.push((b.person_id, k)),
                Err(why) => notes.add(format!("{} invalid body", self.bodies_topic), || {
                    format!(
                        "{}: {} at stamp {stamp}: person {} skipped: {why}",
                        self.path, self.bodies_topic, b.person_id
                    )
                }),
            }
        }
        if self.bodies.insert(stamp, people).is_some() {
            notes.add(format!("{} duplicate stamp", self.bodies_topic), || {
                format!(
                    "{}: {} has two messages stamped {stamp}; the later one kept",
                    self.path, self.bodies_topic
                )
            });
        }
    }

    /// The model-name and joint-consistency warnings of this side.
    fn check_model(&self, body: &BodyModel, notes: &mut Notes) {
        let others: Vec<&String> = self.models.iter().filter(|m| *m != body.name()).collect();
        if !others.is_empty() {
            notes.add(format!("{} model", self.bodies_topic), || {
                format!(
                    "{}: {} names body model {} but the loaded body model is `{}`: keypoints \
                     are computed with `{}` (load the model the bag was made with, \
                     `hsfm eval --body-model PATH`)",
                    self.path,
                    self.bodies_topic,
                    others
                        .iter()
                        .map(|m| format!("`{m}`"))
                        .collect::<Vec<_>>()
                        .join(", "),
                    body.name(),
                    body.name()
                )
            });
        }
        if self.max_joint_deviation_m > JOINT_MISMATCH_WARN_M {
            notes.add(format!("{} joints", self.bodies_topic), || {
                format!(
                    "{}: the joints carried on {} differ from body model `{}`'s by up to \
                     {:.3} m: the bag was probably made with another body model",
                    self.path,
                    self.bodies_topic,
                    body.name(),
                    self.max_joint_deviation_m
                )
            });
        }
    }

    fn require(&self, hint: &'static str, present: &str) -> Result<(), EvalError> {
        for (topic, type_name, n) in [
            (self.rig_topic, RigEstimate::TYPE_NAME, self.rig_messages),
            (
                self.bodies_topic,
                SmplxBodies::TYPE_NAME,
                self.body_messages,
            ),
        ] {
            if n == 0 {
                return Err(EvalError::MissingTopic {
                    path: self.path.clone(),
                    topic,
                    type_name,
                    hint,
                    present: present.to_string(),
                });
            }
        }
        Ok(())
    }
}

fn decode<T: RosMessage>(
    m: &BagMessage,
    path: &str,
    notes: &mut Notes,
) -> Result<Option<T>, EvalError> {
    let wrong = |found: String| EvalError::WrongType {
        path: path.to_string(),
        topic: m.topic().to_string(),
        expected: T::TYPE_NAME,
        found,
    };
    if m.schema_name() != T::TYPE_NAME {
        let found = if m.schema_name().is_empty() {
            "schemaless messages".to_string()
        } else {
            m.schema_name().to_string()
        };
        return Err(wrong(found));
    }
    match m.decode::<T>() {
        Ok(v) => Ok(Some(v)),
        Err(MsgError::WrongType { found, .. }) => Err(wrong(found)),
        Err(e) => {
            notes.add(format!("{} decode", m.topic()), || {
                format!(
                    "{path}: message at byte {} on {} skipped: {e}",
                    m.offset,
                    m.topic()
                )
            });
            Ok(None)
        }
    }
}

/// Reads one bag into the sides that live in it; returns the file's topics with their types.
fn read_bag(
    path: &Path,
    mut pred: Option<&mut Side>,
    mut truth: Option<&mut Side>,
    body: &BodyModel,
    notes: &mut Notes,
) -> Result<String, EvalError> {
    let name = path.display().to_string();
    let mut reader = BagReader::open(path).map_err(EvalError::Bag)?;
    for m in reader.by_ref() {
        let m = match m {
            Ok(m) => m,
            Err(
                e @ (BagError::Corrupt { .. }
                | BagError::Truncated { .. }
                | BagError::TrailingBytes { .. }
                | BagError::SummaryMismatch { .. }),
            ) => {
                notes.add(format!("{name} damage"), || {
                    format!("{e}; evaluating what could be read")
                });
                continue;
            }
            Err(e) => return Err(EvalError::Bag(e)),
        };
        for side in [pred.as_deref_mut(), truth.as_deref_mut()]
            .into_iter()
            .flatten()
        {
            if m.topic() == side.rig_topic {
                if let Some(msg) = decode::<RigEstimate>(&m, &name, notes)? {
                    side.add_rig(msg, notes);
                }
            } else if m.topic() == side.bodies_topic {
                if let Some(msg) = decode::<SmplxBodies>(&m, &name, notes)? {
                    side.add_bodies(msg, body, notes);
                }
            }
        }
    }
    let mut topics: Vec<String> = reader
        .channels()
        .map(|c| format!("{} ({})", c.topic, c.schema_name))
        .collect();
    topics.sort();
    Ok(if topics.is_empty() {
        "none".into()
    } else {
        topics.join(", ")
    })
}

/// The result of `hsfm eval`: the metrics over every matched timestamp, the split by whether
/// pointmaps took part, and what could not be matched.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalReport {
    /// The output bag.
    pub output: String,
    /// Where the ground truth came from (the output bag itself, or `--truth`).
    pub truth: String,
    /// The body model the keypoints were computed with.
    pub body_model: String,
    /// Timestamps with an estimate and ground truth and at least two matched cameras.
    pub timestamps_evaluated: usize,
    /// Ground-truth timestamps without an estimated rig.
    pub timestamps_missing_in_output: usize,
    /// Estimated timestamps without a ground-truth rig.
    pub timestamps_missing_in_truth: usize,
    /// Timestamps in both with fewer than two matched cameras (not evaluated).
    pub timestamps_too_few_cameras: usize,
    /// (timestamp, camera) pairs matched (over evaluated timestamps).
    pub cameras_matched: usize,
    /// True cameras without an estimate (over evaluated timestamps).
    pub cameras_missed: usize,
    /// Estimated cameras unknown to the truth (over evaluated timestamps).
    pub cameras_spurious: usize,
    /// (timestamp, person) pairs matched (over evaluated timestamps).
    pub people_matched: usize,
    /// True people without an estimate (over evaluated timestamps).
    pub people_missed: usize,
    /// Estimated people unknown to the truth (over evaluated timestamps).
    pub people_spurious: usize,
    /// Over every evaluated timestamp.
    pub metrics: MetricsReport,
    /// Over the timestamps solved with pointmaps (`used_pointmaps`), if any.
    pub full: Option<MetricsReport>,
    /// Over the keypoints-only timestamps, if any.
    pub keypoints_only: Option<MetricsReport>,
    /// Damage skipped, invalid entries, body-model mismatches.
    pub warnings: Vec<String>,
}

/// One matched timestamp, owned.
struct Matched {
    full: bool,
    pred_cameras: Vec<Se3>,
    true_cameras: Vec<Se3>,
    pred_joints: Vec<Vec<Vector3<f64>>>,
    true_joints: Vec<Vec<Vector3<f64>>>,
}

impl Matched {
    fn eval_frame(&self) -> EvalFrame<'_> {
        EvalFrame {
            pred_camera_from_world: &self.pred_cameras,
            true_camera_from_world: &self.true_cameras,
            pred_joints: &self.pred_joints,
            true_joints: &self.true_joints,
        }
    }
}

fn stamp_span(stamps: impl Iterator<Item = i64> + Clone) -> String {
    let n = stamps.clone().count();
    match (stamps.clone().min(), stamps.max()) {
        (Some(a), Some(b)) => format!("{n} stamps from {a} to {b} ns"),
        _ => "no stamps".into(),
    }
}

/// Evaluates the output bag `output` against the ground truth in `truth` (or in `output`
/// itself when `None`), computing keypoints with `body`.
pub fn evaluate_bags(
    output: &Path,
    truth: Option<&Path>,
    body: &BodyModel,
    config: &MetricsConfig,
) -> Result<EvalReport, EvalError> {
    let mut notes = Notes::default();
    let mut pred = Side::new(TOPIC_RIG, TOPIC_BODIES, output);
    let truth_path = truth.unwrap_or(output);
    let mut gt = Side::new(
        TOPIC_GROUND_TRUTH_RIG,
        TOPIC_GROUND_TRUTH_BODIES,
        truth_path,
    );
    if truth.is_none_or(|t| t == output) {
        let present = read_bag(output, Some(&mut pred), Some(&mut gt), body, &mut notes)?;
        pred.require("", &present)?;
        gt.require(
            " (a replayed bag carries the ground truth when its input did; otherwise pass the \
             input bag with --truth IN.mcap)",
            &present,
        )?;
        check_truth_fits(&pred, &gt, true, &mut notes)?;
    } else {
        // The ground truth the output carries (replay copies its input's) tells whether
        // `truth` is the right one.
        let mut own = Side::new(TOPIC_GROUND_TRUTH_RIG, TOPIC_GROUND_TRUTH_BODIES, output);
        let present = read_bag(output, Some(&mut pred), Some(&mut own), body, &mut notes)?;
        pred.require("", &present)?;
        let present = read_bag(truth_path, None, Some(&mut gt), body, &mut notes)?;
        gt.require("", &present)?;
        let has_own = own.rig_messages > 0;
        if has_own {
            if let Some(reason) = truth_differs(&own, &gt) {
                return Err(EvalError::WrongTruth {
                    output: pred.path.clone(),
                    truth: gt.path.clone(),
                    reason,
                });
            }
        }
        check_truth_fits(&pred, &gt, has_own, &mut notes)?;
    }
    pred.check_model(body, &mut notes);
    gt.check_model(body, &mut notes);

    let mut report = EvalReport {
        output: pred.path.clone(),
        truth: gt.path.clone(),
        body_model: body.name().to_string(),
        timestamps_evaluated: 0,
        timestamps_missing_in_output: gt
            .rigs
            .keys()
            .filter(|s| !pred.rigs.contains_key(s))
            .count(),
        timestamps_missing_in_truth: pred
            .rigs
            .keys()
            .filter(|s| !gt.rigs.contains_key(s))
            .count(),
        timestamps_too_few_cameras: 0,
        cameras_matched: 0,
        cameras_missed: 0,
        cameras_spurious: 0,
        people_matched: 0,
        people_missed: 0,
        people_spurious: 0,
        metrics: MetricsReport::evaluate(&[], config)?,
        full: None,
        keypoints_only: None,
        warnings: Vec::new(),
    };
    let mut matched = Vec::new();
    let no_people = Vec::new();
    for (stamp, true_rig) in &gt.rigs {
        let Some(pred_rig) = pred.rigs.get(stamp) else {
            continue;
        };
        let mut m = Matched {
            full: pred_rig.used_pointmaps,
            pred_cameras: Vec::new(),
            true_cameras: Vec::new(),
            pred_joints: Vec::new(),
            true_joints: Vec::new(),
        };
        let mut missed = 0;
        for (id, pose) in &true_rig.cameras {
            match pred_rig.cameras.iter().find(|(p, _)| p == id) {
                Some((_, p)) => {
                    m.pred_cameras.push(*p);
                    m.true_cameras.push(*pose);
                }
                None => missed += 1,
            }
        }
        let spurious = pred_rig
            .cameras
            .iter()
            .filter(|(id, _)| !true_rig.cameras.iter().any(|(t, _)| t == id))
            .count();
        if m.true_cameras.len() < 2 {
            report.timestamps_too_few_cameras += 1;
            continue;
        }
        report.cameras_matched += m.true_cameras.len();
        report.cameras_missed += missed;
        report.cameras_spurious += spurious;
        let true_people = gt.bodies.get(stamp).unwrap_or(&no_people);
        let pred_people = pred.bodies.get(stamp).unwrap_or(&no_people);
        for (id, joints) in true_people {
            match pred_people.iter().find(|(p, _)| p == id) {
                Some((_, p)) => {
                    m.pred_joints.push(p.clone());
                    m.true_joints.push(joints.clone());
                }
                None => report.people_missed += 1,
            }
        }
        report.people_spurious += pred_people
            .iter()
            .filter(|(id, _)| !true_people.iter().any(|(t, _)| t == id))
            .count();
        report.people_matched += m.true_joints.len();
        matched.push(m);
    }
    if matched.is_empty() {
        let reason = if report.timestamps_too_few_cameras > 0 {
            let ids = |rigs: &BTreeMap<i64, RigEntry>| {
                let ids: BTreeSet<&str> = rigs
                    .values()
                    .flat_map(|r| r.cameras.iter().map(|(id, _)| id.as_str()))
                    .collect();
                ids.into_iter().collect::<Vec<_>>().join(", ")
            };
            format!(
                "all {} common timestamps have fewer than 2 cameras matched by camera_id \
                 (estimated: {}; true: {})",
                report.timestamps_too_few_cameras,
                ids(&pred.rigs),
                ids(&gt.rigs)
            )
        } else {
            format!(
                "no timestamp in common: {} has {}, {} has {}",
                pred.rig_topic,
                stamp_span(pred.rigs.keys().copied()),
                gt.rig_topic,
                stamp_span(gt.rigs.keys().copied())
            )
        };
        return Err(EvalError::NothingToEvaluate {
            output: report.output,
            truth: report.truth,
            reason,
        });
    }
    let frames = |pick: &dyn Fn(&Matched) -> bool| -> Vec<EvalFrame<'_>> {
        matched
            .iter()
            .filter(|m| pick(m))
            .map(Matched::eval_frame)
            .collect()
    };
    report.timestamps_evaluated = matched.len();
    report.metrics = MetricsReport::evaluate(&frames(&|_| true), config)?;
    let full = frames(&|m| m.full);
    let kp_only = frames(&|m| !m.full);
    report.full = if full.is_empty() {
        None
    } else {
        Some(MetricsReport::evaluate(&full, config)?)
    };
    report.keypoints_only = if kp_only.is_empty() {
        None
    } else {
        Some(MetricsReport::evaluate(&kp_only, config)?)
    };
    report.warnings = notes.into_strings();
    Ok(report)
}

/// One JSON object: the file names and counts, every metric of the whole evaluation at the top
/// level with its unit in the key (`w_mpjpe_m`, `rra_at_10deg`, … as in [`MetricsReport`]),
/// `full` and `keypoints_only` as nested objects of the same keys (`null` when there were no
/// such timestamps), and `warnings`.
impl Serialize for EvalReport {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde_json::{json, Value};
        let mut map = serde_json::Map::new();
        for (k, v) in [
            ("output", json!(self.output)),
            ("truth", json!(self.truth)),
            ("body_model", json!(self.body_model)),
            ("timestamps_evaluated", json!(self.timestamps_evaluated)),
            (
                "timestamps_missing_in_output",
                json!(self.timestamps_missing_in_output),
            ),
            (
                "timestamps_missing_in_truth",
                json!(self.timestamps_missing_in_truth),
            ),
            (
                "timestamps_too_few_cameras",
                json!(self.timestamps_too_few_cameras),
            ),
            ("cameras_matched", json!(self.cameras_matched)),
            ("cameras_missed", json!(self.cameras_missed)),
            ("cameras_spurious", json!(self.cameras_spurious)),
            ("people_matched", json!(self.people_matched)),
            ("people_missed", json!(self.people_missed)),
            ("people_spurious", json!(self.people_spurious)),
            ("warnings", json!(self.warnings)),
        ] {
            map.insert(k.to_string(), v);
        }
        match serde_json::to_value(&self.metrics).map_err(S::Error::custom)? {
            Value::Object(m) => map.extend(m),
            other => {
                map.insert("metrics".into(), other);
            }
        }
        map.insert(
            "full".into(),
            serde_json::to_value(&self.full).map_err(S::Error::custom)?,
        );
        map.insert(
            "keypoints_only".into(),
            serde_json::to_value(&self.keypoints_only).map_err(S::Error::custom)?,
        );
        Value::Object(map).serialize(serializer)
    }
}

/// The counts, then one aligned table: metric, value over all timestamps, over the full
/// (pointmap) timestamps and over the keypoints-only ones, unit.
impl fmt::Display for EvalReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let n = |r: &Option<MetricsReport>| r.as_ref().map_or(0, |r| r.frames);
        writeln!(
            f,
            "output {}, ground truth {}, body model {}",
            self.output, self.truth, self.body_model
        )?;
        writeln!(
            f,
            "timestamps: {} evaluated ({} full, {} keypoints-only); {} missing in output, {} \
             missing in truth, {} with fewer than 2 matched cameras",
            self.timestamps_evaluated,
            n(&self.full),
            n(&self.keypoints_only),
            self.timestamps_missing_in_output,
            self.timestamps_missing_in_truth,
            self.timestamps_too_few_cameras
        )?;
        writeln!(
            f,
            "cameras: {} matched, {} missed, {} spurious; people: {} matched, {} missed, {} \
             spurious (over evaluated timestamps)",
            self.cameras_matched,
            self.cameras_missed,
            self.cameras_spurious,
            self.people_matched,
            self.people_missed,
            self.people_spurious
        )?;
        writeln!(
            f,
            "{:<10} {:>10} {:>10} {:>10}  unit",
            "metric", "all", "full", "kp-only"
        )?;
        let values = |r: &Option<MetricsReport>| -> Vec<Option<f64>> {
            r.as_ref()
                .map(|r| r.rows().into_iter().map(|row| row.2).collect())
                .unwrap_or_default()
        };
        let (full, kp) = (values(&self.full), values(&self.keypoints_only));
        let cell = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |v| format!("{v:.4}"));
        let split = |values: &[Option<f64>], i: usize| values.get(i).copied().flatten();
        for (i, (name, key, value, unit)) in self.metrics.rows().into_iter().enumerate() {
            let note = match value {
                Some(_) => unit.to_string(),
                None => self.metrics.not_applicable_reason(&key).to_string(),
            };
            writeln!(
                f,
                "{name:<10} {:>10} {:>10} {:>10}  {note}",
                cell(value),
                cell(split(&full, i)),
                cell(split(&kp, i))
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
