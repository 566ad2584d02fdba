//! The one pipeline both drivers run, the live node and bag replay: decoded input messages →
//! validation → synchroniser → sequence solver → output messages and diagnostics.
//!
//! It is split where the node splits threads: [`Ingest`] (decode, validate, synchronise; never
//! blocks) and [`Solve`] (the solver and the output builders).

pub mod outputs;
pub mod replay;
pub mod sync;

use std::collections::BTreeMap;

use serde::Serialize;

use crate::body::BodyModel;
use crate::msgs::convert::{camera_from_msg, image_from_msg, pointmap_from_msg};
use crate::msgs::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use crate::msgs::hsfm_msgs::{HumanObservations, PairPointmap};
use crate::msgs::sensor_msgs::Image;
use crate::msgs::MsgError;
use crate::observation::RgbImage;
use crate::solver::sequence::{FrameSolution, SequenceOptions, SequenceSolver, SolveKind};
use crate::solver::SolverError;

pub use outputs::{Outgoing, OutputBuilder, OutputConfig, OutputError, OutputMessage};
pub use sync::{DropReason, SyncConfig, SyncPolicy, SyncedFrame, Synchroniser};

/// A decoded input message.
#[derive(Debug, Clone)]
pub enum InputMessage {
    Keypoints(HumanObservations),
    Image(Image),
    Pointmap(PairPointmap),
}

/// What an input topic carries, from its name: `/<cam>/keypoints`, `/<cam>/image`,
/// `/<cam>/pointmaps` (DESIGN §4).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum InputTopic {
    Keypoints { camera_id: String },
    Image { camera_id: String },
    Pointmaps { camera_id: String },
}

impl InputTopic {
    /// Parses a topic name; `None` for anything else.
    pub fn parse(topic: &str) -> Option<Self> {
        let rest = topic.strip_prefix('/')?;
        let (camera, kind) = rest.rsplit_once('/')?;
        if camera.is_empty() || camera.starts_with("ground_truth") || camera.starts_with("hsfm") {
            return None;
        }
        let camera_id = camera.to_string();
        match kind {
            "keypoints" => Some(InputTopic::Keypoints { camera_id }),
            "image" => Some(InputTopic::Image { camera_id }),
            "pointmaps" => Some(InputTopic::Pointmaps { camera_id }),
            _ => None,
        }
    }
}

/// One kind of input problem on one topic: how many, and the first one's message.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InputProblem {
    /// A drop reason (`wrong_type`, `decode_error`, `invalid`, `late`, `duplicate`,
    /// `unknown_camera`) or `repaired`.
    pub kind: String,
    pub topic: String,
    /// Messages refused, or values repaired.
    pub count: u64,
    /// The first one's message: it names the topic, the field and what was wrong.
    pub first: String,
}

/// Counters of the ingest side, for diagnostics and summaries.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct IngestStats {
    /// Messages received per topic.
    pub received: BTreeMap<String, u64>,
    /// Messages refused, by reason (`invalid`, `decode_error`, `wrong_type`, … and the
    /// synchroniser's reasons).
    pub dropped: BTreeMap<String, u64>,
    /// Values repaired inside accepted messages (NaN keypoints, bad pixels, …).
    pub repaired: u64,
    /// The last refusal or repair, for the diagnostics message.
    pub last_problem: Option<String>,
    /// Refusals and repairs by kind and topic, in order of first occurrence. The
    /// synchroniser's drops that no single message causes (`superseded`, `no_keypoints`) are
    /// only counted in `dropped`.
    pub problems: Vec<InputProblem>,
}

impl IngestStats {
    pub fn drop_reason(&mut self, reason: &str, problem: impl Into<String>) {
        *self.dropped.entry(reason.to_string()).or_default() += 1;
        self.last_problem = Some(problem.into());
    }

    /// Counts `count` problems of `kind` on `topic`; `first` (called once per kind and topic)
    /// gives the message kept.
    pub fn note(&mut self, kind: &str, topic: &str, count: u64, first: impl FnOnce() -> String) {
        match self
            .problems
            .iter_mut()
            .find(|p| p.kind == kind && p.topic == topic)
        {
            Some(p) => p.count += count,
            None => self.problems.push(InputProblem {
                kind: kind.to_string(),
                topic: topic.to_string(),
                count,
                first: first(),
            }),
        }
    }

    pub fn total_dropped(&self) -> u64 {
        self.dropped.values().sum()
    }
}

/// Decode-side of the pipeline: validation and synchronisation.
#[derive(Debug)]
pub struct Ingest {
    sync: Synchroniser,
    stats: IngestStats,
}

impl Ingest {
    pub fn new(config: SyncConfig) -> Self {
        Self {
            sync: Synchroniser::new(config),
            stats: IngestStats::default(),
        }
    }

    pub fn stats(&self) -> IngestStats {
        let mut s = self.stats.clone();
        for (reason, n) in self.sync.drops() {
            *s.dropped.entry(reason.as_str().to_string()).or_default() += n;
        }
        s
    }

    pub fn synchroniser(&self) -> &Synchroniser {
        &self.sync
    }

    /// A message that could not be decoded at all (bad CDR, wrong type on the topic).
    pub fn refuse(&mut self, topic: &str, reason: &str, error: &dyn std::fmt::Display) {
        *self.stats.received.entry(topic.to_string()).or_default() += 1;
        let text = error.to_string();
        let text = if text.contains(topic) {
            text
        } else {
            format!("{topic}: {text}")
        };
        self.stats.note(reason, topic, 1, || text.clone());
        self.stats.drop_reason(reason, text);
    }

    /// One decoded message; returns the frames it releases.
    pub fn push(&mut self, topic: &str, msg: InputMessage, now_ns: i64) -> Vec<SyncedFrame> {
        *self.stats.received.entry(topic.to_string()).or_default() += 1;
        let before = self.sync.drops().clone();
        let stamp = match &msg {
            InputMessage::Keypoints(m) => m.header.stamp.as_nanos(),
            InputMessage::Image(m) => m.header.stamp.as_nanos(),
            InputMessage::Pointmap(m) => m.header.stamp.as_nanos(),
        };
        let frames = self.push_checked(topic, msg, now_ns);
        // Name the topic of the synchroniser's per-message drops.
        for (reason, n) in self.sync.drops() {
            let new = n.saturating_sub(before.get(reason).copied().unwrap_or(0));
            if new > 0
                && matches!(
                    reason,
                    DropReason::Late | DropReason::Duplicate | DropReason::UnknownCamera
                )
            {
                self.stats.note(reason.as_str(), topic, new, || {
                    format!(
                        "{topic}: message stamped {stamp} ns dropped by the synchroniser: {}",
                        reason.explain()
                    )
                });
            }
        }
        frames
    }

    fn push_checked(&mut self, topic: &str, msg: InputMessage, now_ns: i64) -> Vec<SyncedFrame> {
        let stamp_of = |h: &crate::msgs::std_msgs::Header| h.stamp.as_nanos();
        match msg {
            InputMessage::Keypoints(m) => match camera_from_msg(&m, topic) {
                Ok(checked) => {
                    self.note_issues(topic, &checked.issues);
                    self.sync
                        .push_keypoints(stamp_of(&m.header), checked.value, now_ns)
                }
                Err(e) => self.invalid(topic, e),
            },
            InputMessage::Image(m) => {
                let camera_id = match InputTopic::parse(topic) {
                    Some(InputTopic::Image { camera_id }) => camera_id,
                    _ => m
                        .header
                        .frame_id
                        .trim_end_matches("_optical_frame")
                        .to_string(),
                };
                match image_from_msg(&m, topic) {
                    Ok(img) => self
                        .sync
                        .push_image(stamp_of(&m.header), &camera_id, img, now_ns),
                    Err(e) => self.invalid(topic, e),
                }
            }
            InputMessage::Pointmap(m) => match pointmap_from_msg(&m, topic) {
                Ok(checked) => {
                    self.note_issues(topic, &checked.issues);
                    self.sync
                        .push_pointmap(stamp_of(&m.header), checked.value, now_ns)
                }
                Err(e) => {
                    self.invalid(topic, e);
                    // Its group completes without it rather than waiting for the timeout.
                    self.sync
                        .refuse_pointmap(stamp_of(&m.header), &m.camera_i, &m.camera_j, now_ns)
                }
            },
        }
    }

    fn invalid(&mut self, topic: &str, e: MsgError) -> Vec<SyncedFrame> {
        let text = e.to_string();
        self.stats.note("invalid", topic, 1, || text.clone());
        self.stats.drop_reason("invalid", text);
        Vec::new()
    }

    fn note_issues(&mut self, topic: &str, issues: &[MsgError]) {
        if let Some(last) = issues.last() {
            self.stats.repaired += issues.len() as u64;
            self.stats.note("repaired", topic, issues.len() as u64, || {
                issues[0].to_string()
            });
            self.stats.last_problem = Some(last.to_string());
        }
    }

    pub fn poll(&mut self, now_ns: i64) -> Vec<SyncedFrame> {
        self.sync.poll(now_ns)
    }

    pub fn flush(&mut self) -> Vec<SyncedFrame> {
        self.sync.flush()
    }
}

/// One processed timestamp.
#[derive(Debug, Clone)]
pub struct FrameOutput {
    pub stamp_ns: i64,
    /// The solution, or why there is none.
    pub solution: Result<FrameSolution, String>,
    pub messages: Vec<Outgoing>,
}

/// Counters of the solve side.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SolveStats {
    pub frames: u64,
    pub by_kind: BTreeMap<&'static str, u64>,
    /// Frames not solved, by reason.
    pub unsolved: BTreeMap<String, u64>,
    /// Solve times, seconds, per kind.
    pub solve_times_s: BTreeMap<&'static str, Vec<f64>>,
    /// Frames skipped because solving fell behind (newest wins; node only).
    pub skipped: u64,
}

/// The name of a solve kind in summaries and diagnostics.
pub fn kind_name(kind: SolveKind) -> &'static str {
    match kind {
        SolveKind::Cold => "cold",
        SolveKind::Full => "full",
        SolveKind::KeypointsOnly => "keypoints_only",
    }
}

/// Solve-side of the pipeline: the sequence solver and the output builders.
#[derive(Debug)]
pub struct Solve<'m> {
    model: &'m BodyModel,
    solver: SequenceSolver<'m>,
    outputs: OutputBuilder,
    /// Images of the last timestamp that solved the scene, in its camera order (for the cloud).
    scene_images: Vec<Option<RgbImage>>,
    stats: SolveStats,
}

impl<'m> Solve<'m> {
    pub fn new(
        model: &'m BodyModel,
        sequence: SequenceOptions,
        outputs: OutputConfig,
    ) -> Result<Self, OutputError> {
        Ok(Self {
            model,
            solver: SequenceSolver::new(model, sequence),
            outputs: OutputBuilder::new(model, outputs)?,
            scene_images: Vec::new(),
            stats: SolveStats::default(),
        })
    }

    pub fn stats(&self) -> &SolveStats {
        &self.stats
    }

    /// Counts frames a live driver skipped because solving fell behind (the newest frame
    /// wins); reported in [`SolveStats::skipped`] and on `/diagnostics`.
    pub fn add_skipped(&mut self, n: u64) {
        self.stats.skipped += n;
    }

    pub fn solver(&self) -> &SequenceSolver<'m> {
        &self.solver
    }

    /// Solves one synchronised frame and builds its outputs (and a diagnostics message from
    /// `ingest`'s counters).
    pub fn process(&mut self, synced: &SyncedFrame, ingest: &IngestStats) -> FrameOutput {
        self.stats.frames += 1;
        let frame = &synced.frame;
        let result = self.solver.solve(frame);
        let mut messages = Vec::new();
        let solution = match result {
            Ok(s) => {
                let name = kind_name(s.kind);
                *self.stats.by_kind.entry(name).or_default() += 1;
                self.stats
                    .solve_times_s
                    .entry(name)
                    .or_default()
                    .push(s.solve_time_s);
                if s.kind != SolveKind::KeypointsOnly {
                    if let Some(full) = self.solver.last_full() {
                        self.scene_images = full
                            .problem
                            .camera_ids
                            .iter()
                            .map(|id| {
                                frame
                                    .cameras
                                    .iter()
                                    .find(|c| &c.camera_id == id)
                                    .and_then(|c| c.image.clone())
                            })
                            .collect();
                    }
                }
                match self.outputs.build(
                    self.model,
                    &s,
                    self.solver.last_full(),
                    &self.scene_images,
                ) {
                    Ok(m) => messages = m,
                    Err(e) => {
                        *self
                            .stats
                            .unsolved
                            .entry("output_error".into())
                            .or_default() += 1;
                        return self.finish(synced, ingest, Err(format!("outputs: {e}")), messages);
                    }
                }
                Ok(s)
            }
            Err(e) => {
                let reason = match &e {
                    SolverError::NoScene => "no_scene_yet",
                    SolverError::NoAnchor { .. } => "no_anchor",
                    SolverError::Scale(_) => "scale_failed",
                    _ => "solver_error",
                };
                *self.stats.unsolved.entry(reason.into()).or_default() += 1;
                Err(e.to_string())
            }
        };
        self.finish(synced, ingest, solution, messages)
    }

    fn finish(
        &mut self,
        synced: &SyncedFrame,
        ingest: &IngestStats,
        solution: Result<FrameSolution, String>,
        mut messages: Vec<Outgoing>,
    ) -> FrameOutput {
        if let Ok(header) = crate::msgs::convert::header(synced.frame.stamp_ns, "") {
            messages.push(Outgoing {
                topic: "/diagnostics".into(),
                message: OutputMessage::Diagnostics(diagnostics(
                    header,
                    synced,
                    &solution,
                    ingest,
                    &self.stats,
                )),
            });
        }
        FrameOutput {
            stamp_ns: synced.frame.stamp_ns,
            solution,
            messages,
        }
    }
}

fn kv(key: &str, value: impl ToString) -> KeyValue {
    KeyValue {
        key: key.into(),
        value: value.to_string(),
    }
}

/// `/diagnostics`: the solver's state, the inputs per camera, drops by reason.
fn diagnostics(
    header: crate::msgs::std_msgs::Header,
    synced: &SyncedFrame,
    solution: &Result<FrameSolution, String>,
    ingest: &IngestStats,
    stats: &SolveStats,
) -> DiagnosticArray {
    let mut status = Vec::new();
    let solver = match solution {
        Ok(s) => DiagnosticStatus {
            level: if s.fallback.is_some() {
                DiagnosticStatus::WARN
            } else {
                DiagnosticStatus::OK
            },
            name: "hsfm: solver".into(),
            message: match &s.fallback {
                Some(why) => format!("{} (fell back: {why})", kind_name(s.kind)),
                None => kind_name(s.kind).into(),
            },
            hardware_id: String::new(),
            values: vec![
                kv("solve_time_ms", format!("{:.2}", 1e3 * s.solve_time_s)),
                kv("people", s.people.len()),
                kv("unsolved_people", s.unsolved.len()),
                kv("scale", format!("{:.6}", s.alpha)),
                kv("iterations", s.iterations),
                kv("frames_solved", stats.by_kind.values().sum::<u64>()),
                kv("frames_skipped", stats.skipped),
            ],
        },
        Err(why) => DiagnosticStatus {
            level: DiagnosticStatus::WARN,
            name: "hsfm: solver".into(),
            message: format!("not solved: {why}"),
            hardware_id: String::new(),
            values: vec![kv("frames_unsolved", stats.unsolved.values().sum::<u64>())],
        },
    };
    status.push(solver);
    let present: Vec<&str> = synced
        .frame
        .cameras
        .iter()
        .map(|c| c.camera_id.as_str())
        .collect();
    for cam in present
        .iter()
        .copied()
        .chain(synced.missing_cameras.iter().map(String::as_str))
    {
        let missing = synced.missing_cameras.iter().any(|m| m == cam);
        let received = ingest
            .received
            .get(&format!("/{cam}/keypoints"))
            .copied()
            .unwrap_or(0);
        status.push(DiagnosticStatus {
            level: if missing {
                DiagnosticStatus::WARN
            } else {
                DiagnosticStatus::OK
            },
            name: format!("hsfm: input {cam}"),
            message: if missing {
                "keypoints missing at this timestamp (timeout)".into()
            } else {
                "ok".into()
            },
            hardware_id: cam.into(),
            values: vec![kv("keypoints_received", received)],
        });
    }
    let mut values: Vec<KeyValue> = ingest.dropped.iter().map(|(k, v)| kv(k, v)).collect();
    values.push(kv("repaired_values", ingest.repaired));
    status.push(DiagnosticStatus {
        level: if ingest.total_dropped() > 0 {
            DiagnosticStatus::WARN
        } else {
            DiagnosticStatus::OK
        },
        name: "hsfm: inputs dropped".into(),
        message: ingest.last_problem.clone().unwrap_or_else(|| "none".into()),
        hardware_id: String::new(),
        values,
    });
    DiagnosticArray { header, status }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn input_topics_parse() {
        assert_eq!(
            InputTopic::parse("/cam0/keypoints"),
            Some(InputTopic::Keypoints {
                camera_id: "cam0".into()
            })
        );
        assert_eq!(
            InputTopic::parse("/rig/left/pointmaps"),
            Some(InputTopic::Pointmaps {
                camera_id: "rig/left".into()
            })
        );
        assert_eq!(InputTopic::parse("/ground_truth/rig"), None);
        assert_eq!(InputTopic::parse("/hsfm/cameras"), None);
        assert_eq!(InputTopic::parse("cam0/image"), None);
    }
}
