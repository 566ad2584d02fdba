//! The one pipeline both drivers run, the live node and bag replay: decoded input messages →
//! validation → synchroniser → sequence solver → output messages and diagnostics.
//!
//! It is split where the node splits threads: [`Ingest`] (decode, validate, synchronise; never
//! blocks) and [`Solve`] (the solver and the output builders).

pub mod health;
pub mod outputs;
pub mod replay;
pub mod sync;

use std::collections::{BTreeMap, HashSet};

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

pub use health::{CameraHealth, InputHealth, InputMonitor, StreamHealth};
pub use outputs::{Outgoing, OutputBuilder, OutputConfig, OutputError, OutputMessage};
pub use sync::{DropReason, SyncConfig, SyncPolicy, SyncedFrame, Synchroniser};

/// A decoded input message.
#[derive(Debug, Clone)]
pub enum InputMessage {
    /// A camera's people (`/<cam>/keypoints`).
    Keypoints(HumanObservations),
    /// A camera's image (`/<cam>/image`).
    Image(Image),
    /// A pair pointmap (`/<cam>/pointmaps`).
    Pointmap(PairPointmap),
}

/// What an input topic carries, from its name: `/<cam>/keypoints`, `/<cam>/image`,
/// `/<cam>/pointmaps` (DESIGN §4).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum InputTopic {
    /// `/<cam>/keypoints`: `hsfm_msgs/msg/HumanObservations`.
    Keypoints {
        /// The camera id, the topic's first name token.
        camera_id: String,
    },
    /// `/<cam>/image`: `sensor_msgs/msg/Image`.
    Image {
        /// The camera id, the topic's first name token.
        camera_id: String,
    },
    /// `/<cam>/pointmaps`: `hsfm_msgs/msg/PairPointmap`.
    Pointmaps {
        /// The camera id (camera i of the pairs), the topic's first name token.
        camera_id: String,
    },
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
    /// A drop reason (`wrong_type`, `decode_error`, `oversized`, `invalid`, `late`,
    /// `duplicate`, `unknown_camera`) or `repaired`.
    pub kind: String,
    /// The topic the problem was seen on.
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
    /// Refusals and repairs by kind and topic, in order of first occurrence, at most
    /// [`MAX_LISTED_PROBLEMS`] of them (the rest are counted in `problems_not_listed`). The
    /// synchroniser's drops that no single message causes (`superseded`, `no_keypoints`) are
    /// only counted in `dropped`.
    pub problems: Vec<InputProblem>,
    /// Problems of kinds and topics beyond the first [`MAX_LISTED_PROBLEMS`] listed.
    pub problems_not_listed: u64,
    /// Per camera and stream: received, rate, time since the last message.
    pub health: InputHealth,
}

impl IngestStats {
    /// Counts a refusal for `reason` (a key of `dropped`) and keeps `problem` (cut to
    /// [`MAX_PROBLEM_CHARS`]) as the last problem.
    pub fn drop_reason(&mut self, reason: &str, problem: impl Into<String>) {
        *self.dropped.entry(reason.to_string()).or_default() += 1;
        self.last_problem = Some(bounded_text(&problem.into()));
    }

    /// Counts `count` problems of `kind` on `topic`; `first` (called once per kind and topic)
    /// gives the message kept. At most [`MAX_LISTED_PROBLEMS`] kinds and topics are listed;
    /// later ones are only counted (`problems_not_listed`).
    pub fn note(&mut self, kind: &str, topic: &str, count: u64, first: impl FnOnce() -> String) {
        let full = self.problems.len() >= MAX_LISTED_PROBLEMS;
        match self
            .problems
            .iter_mut()
            .find(|p| p.kind == kind && p.topic == topic)
        {
            Some(p) => p.count += count,
            None if full => {
                self.problems_not_listed += count;
            }
            None => self.problems.push(InputProblem {
                kind: kind.to_string(),
                topic: topic.to_string(),
                count,
                first: bounded_text(&first()),
            }),
        }
    }

    /// Messages refused, every reason together.
    pub fn total_dropped(&self) -> u64 {
        self.dropped.values().sum()
    }
}

/// Problems listed by kind and topic in [`IngestStats::problems`] (and so in summaries and on
/// `/diagnostics`); more are only counted.
pub const MAX_LISTED_PROBLEMS: usize = 32;

/// Characters of one problem message kept (a message quoting a huge value is cut).
pub const MAX_PROBLEM_CHARS: usize = 512;

/// The default of the most cameras accepted (`limits.max_cameras`, `hsfm replay
/// --max-cameras`): a rig or a bag with more is refused.
pub const DEFAULT_MAX_CAMERAS: usize = 64;

/// `text` fit for a summary or `/diagnostics`: NUL bytes (which no CDR string may hold) shown
/// as `\0`, and cut after [`MAX_PROBLEM_CHARS`] characters.
pub fn bounded_text(text: &str) -> String {
    let mut out: String = text.chars().take(MAX_PROBLEM_CHARS).collect();
    if text.chars().nth(MAX_PROBLEM_CHARS).is_some() {
        out.push_str("...");
    }
    if out.contains('\0') {
        out = out.replace('\0', "\\0");
    }
    out
}

/// Makes every string of a diagnostics message encodable (no NUL byte), in place.
fn sanitise_diagnostics(d: &mut DiagnosticArray) {
    fn fix(s: &mut String) {
        if s.contains('\0') {
            *s = s.replace('\0', "\\0");
        }
    }
    fix(&mut d.header.frame_id);
    for st in &mut d.status {
        fix(&mut st.name);
        fix(&mut st.message);
        fix(&mut st.hardware_id);
        for v in &mut st.values {
            fix(&mut v.key);
            fix(&mut v.value);
        }
    }
}

/// The default of the largest input message accepted (`limits.max_message_bytes`): 64 MiB.
pub const DEFAULT_MAX_MESSAGE_BYTES: usize = 64 << 20;

/// Bytes the pipeline holds per pointmap pixel: `pts_i`, `pts_j` (3 floats each), `conf_i`,
/// `conf_j` (one float each).
pub const POINTMAP_BYTES_PER_PIXEL: u64 = 8 * 4;

/// The leading fields of a `PairPointmap` (enough to place a refused pair in its group).
#[derive(serde::Deserialize)]
struct PointmapHead {
    header: crate::msgs::std_msgs::Header,
    camera_i: String,
    camera_j: String,
}

/// Decode-side of the pipeline: size limits, validation, synchronisation, input health.
#[derive(Debug)]
pub struct Ingest {
    sync: Synchroniser,
    stats: IngestStats,
    monitor: InputMonitor,
    max_message_bytes: usize,
}

impl Ingest {
    /// A decode side for the rig of `config`, with the default message size limit
    /// ([`DEFAULT_MAX_MESSAGE_BYTES`]).
    pub fn new(config: SyncConfig) -> Self {
        let monitor = InputMonitor::new(config.cameras.clone(), config.camera_timeout_ns);
        Self {
            sync: Synchroniser::new(config),
            stats: IngestStats::default(),
            monitor,
            max_message_bytes: DEFAULT_MAX_MESSAGE_BYTES,
        }
    }

    /// Sets the largest input message accepted, bytes (at least 1).
    pub fn set_max_message_bytes(&mut self, bytes: usize) {
        self.max_message_bytes = bytes.max(1);
    }

    /// The largest input message accepted, bytes.
    pub fn max_message_bytes(&self) -> usize {
        self.max_message_bytes
    }

    /// The counters, with the input health at the latest receive time seen.
    pub fn stats(&self) -> IngestStats {
        let mut s = self.stats.clone();
        for (reason, n) in self.sync.drops() {
            *s.dropped.entry(reason.as_str().to_string()).or_default() += n;
        }
        s.health = self.monitor.snapshot();
        s
    }

    /// Whether a raw message of `bytes` (encapsulation header included) is over the limit.
    pub fn oversized(&self, bytes: usize) -> bool {
        bytes > self.max_message_bytes
    }

    /// Refuses a raw message over the limit without decoding it (`oversized`, naming the topic
    /// and the size against the limit). `head` is the message's first bytes (encapsulation
    /// header included; a few KB suffice): a pointmap's stamp and pair are read from them, so
    /// its group completes without it instead of waiting for the pointmap timeout. Returns the
    /// frames that releases.
    pub fn refuse_oversized(
        &mut self,
        topic: &str,
        bytes: usize,
        head: &[u8],
        now_ns: i64,
    ) -> Vec<SyncedFrame> {
        let limit = self.max_message_bytes;
        self.refuse_at(
            topic,
            "oversized",
            &format!(
                "{topic}: message of {bytes} bytes is larger than limits.max_message_bytes = \
                 {limit} bytes; refused before decoding"
            ),
            now_ns,
        );
        if !matches!(InputTopic::parse(topic), Some(InputTopic::Pointmaps { .. })) {
            return Vec::new();
        }
        match crate::msgs::cdr::from_slice_prefix::<PointmapHead>(head) {
            Ok((h, _)) => self.sync.refuse_pointmap(
                h.header.stamp.as_nanos(),
                &h.camera_i,
                &h.camera_j,
                now_ns,
            ),
            Err(_) => Vec::new(),
        }
    }

    /// The synchroniser, for its pending frames and counters.
    pub fn synchroniser(&self) -> &Synchroniser {
        &self.sync
    }

    /// A message that could not be decoded at all (bad CDR, wrong type on the topic), at the
    /// latest receive time seen.
    pub fn refuse(&mut self, topic: &str, reason: &str, error: &dyn std::fmt::Display) {
        let now = self.monitor.now_ns().unwrap_or(0);
        self.refuse_at(topic, reason, error, now);
    }

    /// [`Ingest::refuse`] at receive time `now_ns`.
    pub fn refuse_at(
        &mut self,
        topic: &str,
        reason: &str,
        error: &dyn std::fmt::Display,
        now_ns: i64,
    ) {
        self.monitor.record(topic, now_ns);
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
        self.monitor.record(topic, now_ns);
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
                let need = u64::from(m.width) * u64::from(m.height) * 3;
                if need > self.max_message_bytes as u64 {
                    return self.oversized_shape(
                        topic,
                        "width x height x 3",
                        m.width,
                        m.height,
                        need,
                    );
                }
                match image_from_msg(&m, topic) {
                    Ok(img) => self
                        .sync
                        .push_image(stamp_of(&m.header), &camera_id, img, now_ns),
                    Err(e) => self.invalid(topic, e),
                }
            }
            InputMessage::Pointmap(m) => match self.pointmap_fits(&m, topic) {
                Err(()) => {
                    self.sync
                        .refuse_pointmap(stamp_of(&m.header), &m.camera_i, &m.camera_j, now_ns)
                }
                Ok(()) => match pointmap_from_msg(&m, topic) {
                    Ok(checked) => {
                        self.note_issues(topic, &checked.issues);
                        self.sync
                            .push_pointmap(stamp_of(&m.header), checked.value, now_ns)
                    }
                    Err(e) => {
                        self.invalid(topic, e);
                        // Its group completes without it rather than waiting for the timeout.
                        self.sync.refuse_pointmap(
                            stamp_of(&m.header),
                            &m.camera_i,
                            &m.camera_j,
                            now_ns,
                        )
                    }
                },
            },
        }
    }

    /// Refuses (`oversized`) a pointmap whose declared width x height would need more than
    /// the message limit, before anything of that size is allocated.
    fn pointmap_fits(&mut self, m: &PairPointmap, topic: &str) -> Result<(), ()> {
        let need = u64::from(m.width) * u64::from(m.height) * POINTMAP_BYTES_PER_PIXEL;
        if need > self.max_message_bytes as u64 {
            self.oversized_shape(topic, "width x height x 32", m.width, m.height, need);
            return Err(());
        }
        Ok(())
    }

    fn oversized_shape(
        &mut self,
        topic: &str,
        formula: &str,
        width: u32,
        height: u32,
        need: u64,
    ) -> Vec<SyncedFrame> {
        let limit = self.max_message_bytes;
        let text = format!(
            "{topic}: declared size {width}x{height} needs {formula} = {need} bytes, more than \
             limits.max_message_bytes = {limit} bytes; refused"
        );
        self.stats.note("oversized", topic, 1, || text.clone());
        self.stats.drop_reason("oversized", text);
        Vec::new()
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

    /// Advances the input monitor to `now_ns` (receive clock, nanoseconds) and returns the frames
    /// the synchroniser's timeouts release.
    pub fn poll(&mut self, now_ns: i64) -> Vec<SyncedFrame> {
        self.monitor.tick(now_ns);
        self.sync.poll(now_ns)
    }

    /// End of input: every pending frame, oldest first, with what it has.
    pub fn flush(&mut self) -> Vec<SyncedFrame> {
        self.sync.flush()
    }
}

/// Why a timestamp has no solution.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrameError {
    /// The solver could not solve it (its message and source as they are).
    #[error(transparent)]
    Solver(#[from] SolverError),
    /// It was solved, but its output messages could not be built.
    #[error("outputs: {0}")]
    Outputs(#[source] outputs::OutputError),
}

/// One processed timestamp.
#[derive(Debug, Clone)]
pub struct FrameOutput {
    /// The frame's stamp, nanoseconds since the epoch.
    pub stamp_ns: i64,
    /// The solution, or why there is none.
    pub solution: Result<FrameSolution, FrameError>,
    /// Output messages built for this timestamp (and diagnostics), in publishing order.
    pub messages: Vec<Outgoing>,
}

/// Counters of the solve side.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SolveStats {
    /// Frames handed to [`Solve::process`].
    pub frames: u64,
    /// Frames solved, by solve kind ([`kind_name`]: `cold`, `full`, `keypoints_only`).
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
    last_status: Option<DiagnosticStatus>,
}

/// The largest grid stride up to `scene_stride` that divides `cloud_stride`.
fn grid_for_cloud(scene_stride: usize, cloud_stride: usize) -> usize {
    let cloud_stride = cloud_stride.max(1);
    (1..=scene_stride.max(1))
        .rev()
        .find(|s| cloud_stride.is_multiple_of(*s))
        .unwrap_or(1)
}

impl<'m> Solve<'m> {
    /// The solve side for `model`: the sequence solver with `sequence` and the output builders of
    /// `outputs`; a warm scene grid is narrowed to one the cloud's stride lands on.
    ///
    /// # Errors
    ///
    /// [`OutputError::Body`] if the decimated body mesh of `model` cannot be built.
    pub fn new(
        model: &'m BodyModel,
        mut sequence: SequenceOptions,
        outputs: OutputConfig,
    ) -> Result<Self, OutputError> {
        // A warm solve holds its scene on a grid that contains every pixel the cloud takes.
        if let (Some(warm), true) = (sequence.warm_full.as_mut(), outputs.publish_cloud) {
            warm.scene_stride = grid_for_cloud(warm.scene_stride, outputs.cloud_stride);
        }
        Ok(Self {
            model,
            solver: SequenceSolver::new(model, sequence),
            outputs: OutputBuilder::new(model, outputs)?,
            scene_images: Vec::new(),
            stats: SolveStats::default(),
            last_status: None,
        })
    }

    /// The counters.
    pub fn stats(&self) -> &SolveStats {
        &self.stats
    }

    /// Counts frames a live driver skipped because solving fell behind (the newest frame
    /// wins); reported in [`SolveStats::skipped`] and on `/diagnostics`.
    pub fn add_skipped(&mut self, n: u64) {
        self.stats.skipped += n;
    }

    /// The sequence solver, for its state (people, the last full solve).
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
                        return self.finish(synced, ingest, Err(FrameError::Outputs(e)), messages);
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
                Err(FrameError::Solver(e))
            }
        };
        self.finish(synced, ingest, solution, messages)
    }

    fn finish(
        &mut self,
        synced: &SyncedFrame,
        ingest: &IngestStats,
        solution: Result<FrameSolution, FrameError>,
        mut messages: Vec<Outgoing>,
    ) -> FrameOutput {
        let solver = solver_status(synced.frame.stamp_ns, &solution, &self.stats);
        self.last_status = Some(solver.clone());
        if let Ok(header) = crate::msgs::convert::header(synced.frame.stamp_ns, "") {
            messages.push(Outgoing {
                topic: "/diagnostics".into(),
                message: OutputMessage::Diagnostics(diagnostics(header, synced, solver, ingest)),
            });
        }
        FrameOutput {
            stamp_ns: synced.frame.stamp_ns,
            solution,
            messages,
        }
    }

    /// The solver's `/diagnostics` status of the last frame processed (`None` before the
    /// first), for [`periodic_diagnostics`].
    pub fn last_status(&self) -> Option<&DiagnosticStatus> {
        self.last_status.as_ref()
    }
}

fn kv(key: &str, value: impl ToString) -> KeyValue {
    KeyValue {
        key: key.into(),
        value: value.to_string(),
    }
}

/// `/diagnostics` of one processed frame: the solver's state, the inputs per camera, drops by
/// reason.
fn diagnostics(
    header: crate::msgs::std_msgs::Header,
    synced: &SyncedFrame,
    solver: DiagnosticStatus,
    ingest: &IngestStats,
) -> DiagnosticArray {
    let mut status = vec![solver];
    status.extend(camera_statuses(Some(synced), ingest));
    status.push(drops_status(ingest));
    let mut d = DiagnosticArray { header, status };
    sanitise_diagnostics(&mut d);
    d
}

/// `/diagnostics` between frames (the node publishes it on a timer, so a silent camera or a
/// dead feeder is seen even when nothing is solved): the last frame's solver status (`None`:
/// none yet) with how long ago it was made, the inputs per camera now, drops by reason.
pub fn periodic_diagnostics(
    header: crate::msgs::std_msgs::Header,
    last_solver: Option<(&DiagnosticStatus, f64)>,
    ingest: &IngestStats,
) -> DiagnosticArray {
    let solver = match last_solver {
        Some((s, age_s)) => {
            let mut s = s.clone();
            for v in &mut s.values {
                if v.key == "report" {
                    v.value = "periodic".into();
                }
            }
            s.values.push(kv("last_frame_age_s", format!("{age_s:.2}")));
            s
        }
        None => DiagnosticStatus {
            level: DiagnosticStatus::OK,
            name: "hsfm: solver".into(),
            message: "waiting for the first frame".into(),
            hardware_id: String::new(),
            values: vec![
                kv("report", "periodic"),
                kv("state", "waiting"),
                kv("frames_solved", 0),
            ],
        },
    };
    let mut status = vec![solver];
    status.extend(camera_statuses(None, ingest));
    status.push(drops_status(ingest));
    let mut d = DiagnosticArray { header, status };
    sanitise_diagnostics(&mut d);
    d
}

/// The solver's status after one frame.
fn solver_status(
    stamp_ns: i64,
    solution: &Result<FrameSolution, FrameError>,
    stats: &SolveStats,
) -> DiagnosticStatus {
    let solved = stats.by_kind.values().sum::<u64>();
    let unsolved = stats.unsolved.values().sum::<u64>();
    match solution {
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
                kv("report", "frame"),
                kv("state", kind_name(s.kind)),
                kv("stamp_ns", stamp_ns),
                kv("solve_time_ms", format!("{:.2}", 1e3 * s.solve_time_s)),
                kv("people", s.people.len()),
                kv("unsolved_people", s.unsolved.len()),
                kv("scale", format!("{:.6}", s.alpha)),
                kv("iterations", s.iterations),
                kv("frames_solved", solved),
                kv("frames_unsolved", unsolved),
                kv("frames_skipped", stats.skipped),
            ],
        },
        Err(why) => DiagnosticStatus {
            level: DiagnosticStatus::WARN,
            name: "hsfm: solver".into(),
            message: format!("not solved: {why}"),
            hardware_id: String::new(),
            values: vec![
                kv("report", "frame"),
                kv("state", "unsolved"),
                kv("stamp_ns", stamp_ns),
                kv("frames_solved", solved),
                kv("frames_unsolved", unsolved),
                kv("frames_skipped", stats.skipped),
            ],
        },
    }
}

/// One status per camera: WARN when its keypoints are missing at this frame (`synced`) or it
/// has been without input for longer than the camera timeout (the message names the camera
/// and the seconds since its last input); rates per stream.
fn camera_statuses(synced: Option<&SyncedFrame>, ingest: &IngestStats) -> Vec<DiagnosticStatus> {
    let health = &ingest.health;
    let mut cameras: Vec<CameraHealth> = health.cameras.clone();
    // Sets, not searches in the lists: linear in the number of cameras.
    let mut known: HashSet<String> = cameras.iter().map(|c| c.camera.clone()).collect();
    let missing_set: HashSet<&str> = synced
        .map(|f| f.missing_cameras.iter().map(String::as_str).collect())
        .unwrap_or_default();
    if let Some(f) = synced {
        for cam in f
            .frame
            .cameras
            .iter()
            .map(|c| &c.camera_id)
            .chain(&f.missing_cameras)
        {
            if known.insert(cam.clone()) {
                cameras.push(CameraHealth {
                    camera: cam.clone(),
                    ..CameraHealth::default()
                });
            }
        }
    }
    let timeout_s = health.stale_after_ns as f64 * 1e-9;
    cameras
        .iter()
        .map(|c| {
            let cam = c.camera.as_str();
            let missing = missing_set.contains(cam);
            let silence_s = health.silence_ns(c).map(|n| n as f64 * 1e-9);
            let stale = health.is_stale(c);
            let mut parts = Vec::new();
            if stale {
                let s = silence_s.unwrap_or(0.0);
                parts.push(match c.last_input_ns() {
                    Some(_) => {
                        format!("{cam}: no input for {s:.1} s (camera timeout {timeout_s:.2} s)")
                    }
                    None => format!("{cam}: no input received yet ({s:.1} s since the start)"),
                });
            }
            if missing {
                parts.push(format!(
                    "{cam}: keypoints missing at this timestamp (timeout)"
                ));
            }
            let mut values = Vec::new();
            for (name, st) in health::STREAMS.iter().zip(&c.streams) {
                values.push(kv(&format!("{name}_hz"), format!("{:.2}", st.rate_hz)));
                values.push(kv(&format!("{name}_received"), st.received));
            }
            values.push(kv(
                "last_input_age_s",
                match (c.last_input_ns(), silence_s) {
                    (Some(_), Some(s)) => format!("{s:.2}"),
                    _ => "never".into(),
                },
            ));
            DiagnosticStatus {
                level: if missing || stale {
                    DiagnosticStatus::WARN
                } else {
                    DiagnosticStatus::OK
                },
                name: format!("hsfm: input {cam}"),
                message: if parts.is_empty() {
                    "ok".into()
                } else {
                    parts.join("; ")
                },
                hardware_id: cam.into(),
                values,
            }
        })
        .collect()
}

/// Drops by reason, values repaired, and per kind and topic the first problem's message.
fn drops_status(ingest: &IngestStats) -> DiagnosticStatus {
    let mut values: Vec<KeyValue> = ingest.dropped.iter().map(|(k, v)| kv(k, v)).collect();
    values.push(kv("repaired_values", ingest.repaired));
    for p in &ingest.problems {
        values.push(kv(
            &format!("{} {}", p.kind, p.topic),
            format!("{}; first: {}", p.count, p.first),
        ));
    }
    if ingest.problems_not_listed > 0 {
        values.push(kv("problems_not_listed", ingest.problems_not_listed));
    }
    DiagnosticStatus {
        level: if ingest.total_dropped() > 0 {
            DiagnosticStatus::WARN
        } else {
            DiagnosticStatus::OK
        },
        name: "hsfm: inputs dropped".into(),
        message: ingest.last_problem.clone().unwrap_or_else(|| "none".into()),
        hardware_id: String::new(),
        values,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_warm_scene_grid_divides_the_cloud_stride() {
        assert_eq!(grid_for_cloud(2, 2), 2);
        assert_eq!(grid_for_cloud(2, 4), 2);
        assert_eq!(grid_for_cloud(2, 3), 1);
        assert_eq!(grid_for_cloud(4, 6), 3);
        assert_eq!(grid_for_cloud(4, 8), 4);
        assert_eq!(grid_for_cloud(2, 1), 1);
        assert_eq!(grid_for_cloud(0, 0), 1);
    }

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

    fn status<'a>(d: &'a DiagnosticArray, name: &str) -> &'a DiagnosticStatus {
        d.status
            .iter()
            .find(|s| s.name == name)
            .unwrap_or_else(|| panic!("no status {name}: {d:?}"))
    }

    fn value<'a>(s: &'a DiagnosticStatus, key: &str) -> &'a str {
        s.values
            .iter()
            .find(|v| v.key == key)
            .map(|v| v.value.as_str())
            .unwrap_or_else(|| panic!("no value {key}: {s:?}"))
    }

    const S: i64 = 1_000_000_000;

    #[test]
    fn oversized_messages_are_refused_and_named() {
        let mut ingest = Ingest::new(SyncConfig::new(vec!["cam0".into()]));
        ingest.set_max_message_bytes(1000);
        assert!(!ingest.oversized(1000));
        assert!(ingest.oversized(1001));
        assert!(ingest
            .refuse_oversized("/cam0/image", 1001, &[0, 1, 0, 0], 0)
            .is_empty());
        // A pointmap declaring 100000 x 100000 pixels is refused before anything that size
        // exists (its arrays are empty).
        let mut pm: PairPointmap = crate::msgs::sample::sample().unwrap();
        pm.camera_i = "cam0".into();
        pm.camera_j = "cam1".into();
        pm.width = 100_000;
        pm.height = 100_000;
        pm.pts_i.clear();
        assert!(ingest
            .push("/cam0/pointmaps", InputMessage::Pointmap(pm), 1)
            .is_empty());
        let stats = ingest.stats();
        assert_eq!(stats.dropped.get("oversized"), Some(&2), "{stats:?}");
        assert_eq!(stats.problems.len(), 2);
        assert!(
            stats.problems[0].first.contains("/cam0/image")
                && stats.problems[0].first.contains("1001 bytes")
                && stats.problems[0]
                    .first
                    .contains("limits.max_message_bytes = 1000"),
            "{:?}",
            stats.problems[0]
        );
        assert!(
            stats.problems[1].first.contains("100000x100000"),
            "{:?}",
            stats.problems[1]
        );
        let d = periodic_diagnostics(Default::default(), None, &stats);
        let drops = status(&d, "hsfm: inputs dropped");
        assert_eq!(drops.level, DiagnosticStatus::WARN);
        assert_eq!(value(drops, "oversized"), "2");
        assert!(value(drops, "oversized /cam0/image").contains("1001 bytes"));
    }

    #[test]
    fn a_silent_camera_warns_by_name_and_recovers() {
        let mut ingest = Ingest::new(SyncConfig::new(vec!["cam0".into(), "cam1".into()]));
        for k in 0..20 {
            ingest.refuse_at("/cam0/keypoints", "decode_error", &"bad", k * S / 10);
        }
        ingest.refuse_at("/cam1/keypoints", "decode_error", &"bad", 0);
        ingest.poll(2 * S);
        let d = periodic_diagnostics(Default::default(), None, &ingest.stats());
        let (c0, c1) = (
            status(&d, "hsfm: input cam0"),
            status(&d, "hsfm: input cam1"),
        );
        assert_eq!(c0.level, DiagnosticStatus::OK, "{c0:?}");
        assert_eq!(value(c0, "keypoints_hz"), "10.00", "{c0:?}");
        assert_eq!(c1.level, DiagnosticStatus::WARN, "{c1:?}");
        assert!(c1.message.contains("cam1: no input for 2.0 s"), "{c1:?}");
        assert_eq!(value(c1, "last_input_age_s"), "2.00");
        assert_eq!(
            status(&d, "hsfm: solver").message,
            "waiting for the first frame"
        );
        ingest.refuse_at("/cam1/keypoints", "decode_error", &"bad", 2 * S + 1);
        let d = periodic_diagnostics(Default::default(), None, &ingest.stats());
        assert_eq!(status(&d, "hsfm: input cam1").level, DiagnosticStatus::OK);
    }

    #[test]
    fn camera_statuses_take_linear_time_in_the_number_of_cameras() {
        // A frame of one camera with 40 000 others missing (a bag of many silent channels):
        // a search per camera in the list of cameras made this quadratic (many seconds).
        let n = 40_000;
        let missing: Vec<String> = (0..n).map(|k| format!("x{k}")).collect();
        let synced = SyncedFrame {
            frame: crate::observation::Frame {
                stamp_ns: 0,
                cameras: Vec::new(),
                pointmaps: Vec::new(),
            },
            missing_cameras: missing,
            pointmaps_stamp_ns: None,
            complete: false,
        };
        let stats = IngestStats::default();
        let started = std::time::Instant::now();
        let out = camera_statuses(Some(&synced), &stats);
        let took = started.elapsed().as_secs_f64();
        assert_eq!(out.len(), n);
        assert!(out.iter().all(|s| s.level == DiagnosticStatus::WARN));
        assert!(took < 2.0, "{n} cameras took {took:.2} s");
    }

    #[test]
    fn a_nul_in_a_problem_message_still_gives_encodable_diagnostics() {
        let mut ingest = Ingest::new(SyncConfig::new(vec!["cam0".into()]));
        ingest.refuse_at(
            "/cam0/keypoints",
            "invalid",
            &"people[0].keypoint_format: `coco_17\0` is not known",
            0,
        );
        let d = periodic_diagnostics(Default::default(), None, &ingest.stats());
        crate::msgs::encode(&d).expect("diagnostics encode");
        let drops = status(&d, "hsfm: inputs dropped");
        assert!(drops.message.contains("coco_17\\0"), "{drops:?}");
    }

    #[test]
    fn problem_lists_are_bounded() {
        let mut stats = IngestStats::default();
        for k in 0..10_000 {
            stats.note("invalid", &format!("/c{k}/keypoints"), 1, || {
                "x".repeat(10_000)
            });
        }
        assert_eq!(stats.problems.len(), MAX_LISTED_PROBLEMS);
        assert_eq!(
            stats.problems_not_listed,
            (10_000 - MAX_LISTED_PROBLEMS) as u64
        );
        assert!(stats.problems[0].first.len() <= MAX_PROBLEM_CHARS + 3);
    }
}
