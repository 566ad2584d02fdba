//! Bag replay: the pipeline offline (`hsfm replay`). Reads an input bag, feeds every input
//! message through [`Ingest`] and [`Solve`] in log-time order — the clock is the bag's log time,
//! so replay is deterministic — and records every output, plus the input's ground truth, into
//! an output bag.
//!
//! Bad input degrades the replay, it does not stop it (DESIGN §2). Damage in the file (a
//! truncated end, a chunk with a bad CRC or compression) is listed in
//! [`ReplaySummary::input_damage`] with its byte offset, and every message outside the damaged
//! region is replayed; a message of the wrong type, one that does not decode or fails
//! validation is refused, and a bad value inside a sound message repaired, each counted by
//! reason and listed per topic in [`ReplaySummary::problems`] with the first one's message; a
//! camera that stops publishing leaves frames solved without it
//! ([`ReplaySummary::missing_per_camera`]). [`ReplaySummary::input_was_clean`] says whether any
//! of this happened (`hsfm replay` exits 4 when it did). Fatal ([`ReplayError`]): an unreadable
//! file, a file that is not MCAP, no camera topic, an output that cannot be written.
//!
//! Cameras are the `/<cam>/keypoints` topics of type `hsfm_msgs/msg/HumanObservations`, from
//! the bag's summary; when the summary is unreadable (a truncated file) a first pass over the
//! file finds them.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde::Serialize;

use super::{
    FrameOutput, Ingest, InputMessage, InputProblem, InputTopic, OutputConfig, Solve, SyncConfig,
    SyncedFrame,
};
use crate::bag::{
    reorder_summary, BagError, BagReader, BagWriter, ChannelInfo, LogTimeOrder, Qos, MCAP_MAGIC,
};
use crate::body::BodyModel;
use crate::msgs::hsfm_msgs::{HumanObservations, PairPointmap};
use crate::msgs::sensor_msgs::Image;
use crate::progress::{NoProgress, ProgressSink};
use crate::solver::sequence::SequenceOptions;

/// Bytes of an oversized message read for its stamp and ids (`Ingest::refuse_oversized`).
const HEAD_BYTES: usize = 4096;

/// Replay settings.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// Pace the input at this multiple of real time; `None`: as fast as possible.
    pub rate: Option<f64>,
    /// Cameras (rig order); empty: every `/<cam>/keypoints` topic of the bag, sorted.
    pub cameras: Vec<String>,
    /// Synchroniser settings other than the cameras.
    pub sync: SyncConfig,
    /// Sequence solver settings (mode, warm starts, person retirement).
    pub sequence: SequenceOptions,
    /// Which outputs are built and how (tf, cloud, meshes).
    pub outputs: OutputConfig,
    /// Copy `/ground_truth/*` topics into the output bag (so `hsfm eval` needs one file).
    pub copy_ground_truth: bool,
    /// Input messages larger than this are refused before decoding (`oversized`), bytes.
    pub max_message_bytes: usize,
    /// A bag (or a `cameras` list) with more cameras than this is refused
    /// ([`ReplayError::TooManyCameras`]).
    pub max_cameras: usize,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        Self {
            rate: None,
            cameras: Vec::new(),
            sync: SyncConfig::new(Vec::new()),
            sequence: SequenceOptions::default(),
            outputs: OutputConfig::default(),
            copy_ground_truth: true,
            max_message_bytes: super::DEFAULT_MAX_MESSAGE_BYTES,
            max_cameras: super::DEFAULT_MAX_CAMERAS,
        }
    }
}

/// Percentiles of a set of durations, milliseconds.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct TimeStats {
    /// Durations counted (the finite ones).
    pub count: usize,
    /// Median, milliseconds (NaN when `count` is 0).
    pub p50_ms: f64,
    /// 95th percentile, milliseconds (NaN when `count` is 0).
    pub p95_ms: f64,
    /// 99th percentile, milliseconds (NaN when `count` is 0).
    pub p99_ms: f64,
    /// Largest, milliseconds (NaN when `count` is 0).
    pub max_ms: f64,
}

impl TimeStats {
    /// Percentiles of `seconds` (durations in seconds; non-finite ones are left out), nearest rank.
    pub fn of(seconds: &[f64]) -> Self {
        let mut v: Vec<f64> = seconds
            .iter()
            .map(|s| 1e3 * s)
            .filter(|x| x.is_finite())
            .collect();
        v.sort_by(f64::total_cmp);
        let at = |q: f64| {
            if v.is_empty() {
                f64::NAN
            } else {
                v[((q * (v.len() - 1) as f64).round() as usize).min(v.len() - 1)]
            }
        };
        Self {
            count: v.len(),
            p50_ms: at(0.5),
            p95_ms: at(0.95),
            p99_ms: at(0.99),
            max_ms: v.last().copied().unwrap_or(f64::NAN),
        }
    }
}

/// What a replay did.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ReplaySummary {
    /// The input bag's path.
    pub input: String,
    /// The output bag's path.
    pub output: String,
    /// The rig's cameras, in rig order.
    pub cameras: Vec<String>,
    /// Input messages read from the bag (every topic).
    pub input_messages: u64,
    /// Messages written to the output bag.
    pub output_messages: u64,
    /// Frames out of the synchroniser.
    pub frames: u64,
    /// Solved frames per kind (`cold`, `full`, `keypoints_only`).
    pub solved: BTreeMap<String, u64>,
    /// Frames not solved, by reason.
    pub unsolved: BTreeMap<String, u64>,
    /// Solve times per kind.
    pub solve_time: BTreeMap<String, TimeStats>,
    /// Inputs dropped, by reason.
    pub dropped: BTreeMap<String, u64>,
    /// Values repaired inside accepted inputs.
    pub repaired: u64,
    /// Refusals and repairs per kind and topic, with the first one's message (at most
    /// [`super::MAX_LISTED_PROBLEMS`] kinds and topics).
    pub problems: Vec<InputProblem>,
    /// Refusals and repairs of kinds and topics beyond those listed.
    pub problems_not_listed: u64,
    /// Per camera, frames solved without its keypoints.
    pub missing_per_camera: BTreeMap<String, u64>,
    /// Damage met in the input bag, each naming its byte offset (every message outside the
    /// damaged region was replayed): the first [`crate::bag::MAX_LISTED_DAMAGE`] reports.
    pub input_damage: Vec<String>,
    /// Damage reports met in all, listed or not.
    pub input_damage_count: u64,
    /// Output messages that could not be encoded and were left out of the output bag.
    pub outputs_dropped: u64,
    /// The first of those: its topic and why.
    pub first_output_problem: Option<String>,
    /// The first frame that was not solved: its stamp and why.
    pub first_unsolved: Option<String>,
    /// Messages the file holds after a message logged later, replayed in log-time order.
    pub reordered: u64,
    /// Messages the file holds more than the reorder window (1 s of bag time) after a message
    /// logged later: replayed when read, out of log-time order.
    pub late: u64,
    /// Wall-clock time of the replay, seconds.
    pub wall_s: f64,
    /// Synchronised frames per second of wall-clock time.
    pub frames_per_s: f64,
}

impl ReplaySummary {
    /// Whether the input was intact, every message used and every frame solved: no damage in
    /// the file, no message refused, no value repaired, no frame without some camera's
    /// keypoints, no frame unsolved, no output left out.
    pub fn input_was_clean(&self) -> bool {
        self.input_problems().is_none()
    }

    /// Frames solved, of every kind.
    pub fn frames_solved(&self) -> u64 {
        self.solved.values().sum()
    }

    /// What was not clean about the replay, in one line; `None` when it was clean.
    pub fn input_problems(&self) -> Option<String> {
        let mut parts = Vec::new();
        let solved = self.frames_solved();
        if self.frames == 0 {
            parts.push(if self.input_messages == 0 {
                "no frame was solved: the input holds no message that could be read".to_string()
            } else {
                "no frame was solved: no camera's keypoints were accepted, so no frame was \
                 formed (see the problems listed)"
                    .to_string()
            });
        } else if solved < self.frames {
            let reasons: Vec<String> = self
                .unsolved
                .iter()
                .map(|(k, v)| format!("{k} {v}"))
                .collect();
            parts.push(format!(
                "{} of {} frames not solved ({}){}",
                self.frames - solved,
                self.frames,
                reasons.join(", "),
                self.first_unsolved
                    .as_ref()
                    .map(|w| format!("; first: {w}"))
                    .unwrap_or_default()
            ));
        }
        let damage = self.input_damage_count.max(self.input_damage.len() as u64);
        if damage > 0 {
            parts.push(format!(
                "{damage} damaged region{} in the file ({})",
                if damage == 1 { "" } else { "s" },
                self.input_damage.first().map_or("", String::as_str)
            ));
        }
        let dropped: u64 = self.dropped.values().sum();
        if dropped > 0 {
            let reasons: Vec<String> = self
                .dropped
                .iter()
                .map(|(k, v)| format!("{k} {v}"))
                .collect();
            parts.push(format!(
                "{dropped} message{} refused ({})",
                if dropped == 1 { "" } else { "s" },
                reasons.join(", ")
            ));
        }
        if self.repaired > 0 {
            parts.push(format!(
                "{} value{} repaired",
                self.repaired,
                if self.repaired == 1 { "" } else { "s" }
            ));
        }
        let missing: Vec<String> = self
            .missing_per_camera
            .iter()
            .filter(|(_, n)| **n > 0)
            .map(|(c, n)| format!("{c} in {n}"))
            .collect();
        if !missing.is_empty() {
            parts.push(format!(
                "frames solved without a camera's keypoints ({})",
                missing.join(", ")
            ));
        }
        if self.outputs_dropped > 0 {
            parts.push(format!(
                "{} output message{} could not be encoded and {} left out ({})",
                self.outputs_dropped,
                if self.outputs_dropped == 1 { "" } else { "s" },
                if self.outputs_dropped == 1 {
                    "was"
                } else {
                    "were"
                },
                self.first_output_problem.as_deref().unwrap_or("")
            ));
        }
        (!parts.is_empty()).then(|| parts.join("; "))
    }

    /// The closing summary as aligned text.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let join = |m: &BTreeMap<String, u64>| {
            if m.is_empty() {
                "none".to_string()
            } else {
                m.iter()
                    .map(|(k, v)| format!("{k} {v}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            }
        };
        s += &format!("replayed  {} -> {}\n", self.input, self.output);
        s += &format!("cameras   {}\n", self.cameras.join(", "));
        s += &format!(
            "messages  {} in, {} out; {} frames in {:.2} s ({:.1} frames/s)\n",
            self.input_messages, self.output_messages, self.frames, self.wall_s, self.frames_per_s
        );
        s += &format!("solved    {}\n", join(&self.solved));
        s += &format!("unsolved  {}\n", join(&self.unsolved));
        for (kind, t) in &self.solve_time {
            s += &format!(
                "  {kind:<15} solve ms  p50 {:>9.2}  p95 {:>9.2}  max {:>9.2}  (n = {})\n",
                t.p50_ms, t.p95_ms, t.max_ms, t.count
            );
        }
        s += &format!("dropped   {}\n", join(&self.dropped));
        s += &format!("repaired  {} values\n", self.repaired);
        for p in &self.problems {
            s += &format!(
                "problem   {} on {}: {}; first: {}\n",
                p.kind, p.topic, p.count, p.first
            );
        }
        if self.problems_not_listed > 0 {
            s += &format!(
                "problem   {} more on other topics (not listed)\n",
                self.problems_not_listed
            );
        }
        if let Some(first) = &self.first_unsolved {
            s += &format!("first unsolved frame: {first}\n");
        }
        if self.outputs_dropped > 0 {
            s += &format!(
                "outputs   {} left out (could not be encoded); first: {}\n",
                self.outputs_dropped,
                self.first_output_problem.as_deref().unwrap_or("")
            );
        }
        let missing: BTreeMap<String, u64> = self
            .missing_per_camera
            .iter()
            .filter(|(_, v)| **v > 0)
            .map(|(k, v)| (k.clone(), *v))
            .collect();
        s += &format!("missing   {}\n", join(&missing));
        if let Some(order) = reorder_summary(self.reordered, self.late) {
            s += &format!("order     {order}\n");
        }
        for d in &self.input_damage {
            s += &format!("damage    {d}\n");
        }
        let unlisted = self
            .input_damage_count
            .saturating_sub(self.input_damage.len() as u64);
        if unlisted > 0 {
            s += &format!("damage    and {unlisted} more damage reports (not listed)\n");
        }
        s
    }
}

/// Errors that stop a replay (damage inside the input bag does not: it is summarised).
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The input bag could not be read, or the output bag written.
    #[error(transparent)]
    Bag(#[from] BagError),
    /// The input bag has no `/<camera>/keypoints` topic.
    #[error("{path}: no camera input: expected topics /<camera>/keypoints of type hsfm_msgs/msg/HumanObservations; topics in the file: {topics}{damage}")]
    NoCameras {
        /// The input bag.
        path: String,
        /// The topics found, with their types.
        topics: String,
        /// The damage met while looking, if any.
        damage: String,
    },
    #[error(
        "{path}: {found} cameras ({examples}), more than the {max} accepted: choose the rig's \
         cameras with --cameras, or raise --max-cameras"
    )]
    /// More cameras than `ReplayOptions::max_cameras`.
    TooManyCameras {
        /// The input bag.
        path: String,
        /// Cameras found (in the bag or the `cameras` list).
        found: usize,
        /// The first few camera ids.
        examples: String,
        /// The largest number accepted (`ReplayOptions::max_cameras`).
        max: usize,
    },
    /// The output builders could not be made (the decimated body mesh).
    #[error("outputs: {0}")]
    Output(#[from] super::OutputError),
    /// A message could not be encoded, decoded or given its schema.
    #[error("{0}")]
    Msg(#[from] crate::msgs::MsgError),
}

/// Where messages go: the output bag.
struct Recorder {
    writer: BagWriter,
    count: u64,
    /// Messages that could not be encoded, left out; the first one's topic and error.
    dropped: u64,
    first_dropped: Option<String>,
}

impl Recorder {
    fn write(&mut self, out: &FrameOutput, log_time: u64) -> Result<(), ReplayError> {
        for m in &out.messages {
            // An output that cannot be encoded is left out and counted, never fatal.
            let (schema, data) = match m
                .message
                .schema_text()
                .and_then(|schema| m.message.encode().map(|data| (schema, data)))
            {
                Ok(x) => x,
                Err(e) => {
                    self.dropped += 1;
                    if self.first_dropped.is_none() {
                        self.first_dropped = Some(super::bounded_text(&format!(
                            "{} at stamp {} ns: {e}",
                            m.topic, out.stamp_ns
                        )));
                    }
                    continue;
                }
            };
            let qos = if m.topic.ends_with("/rig") {
                Qos {
                    durability: crate::bag::Durability::TransientLocal,
                    depth: 1,
                    ..Qos::default()
                }
            } else {
                Qos::default()
            };
            self.writer
                .add_topic(&m.topic, m.message.type_name(), schema, qos)?;
            self.writer
                .write_cdr(&m.topic, m.message.type_name(), &data, log_time, log_time)?;
            self.count += 1;
        }
        Ok(())
    }
}

/// Replays `input` into `output`. The output bag is finished (readable) whenever it was
/// created, also when the replay stops on an error.
pub fn replay(
    input: &Path,
    output: &Path,
    model: &BodyModel,
    options: &ReplayOptions,
) -> Result<ReplaySummary, ReplayError> {
    replay_with_progress(input, output, model, options, &mut NoProgress)
}

/// [`replay`], reporting its progress to `progress`: the length is the input file's size, the
/// position the offset of the message being replayed, with the frames solved so far.
pub fn replay_with_progress(
    input: &Path,
    output: &Path,
    model: &BodyModel,
    options: &ReplayOptions,
    progress: &mut dyn ProgressSink,
) -> Result<ReplaySummary, ReplayError> {
    let started = Instant::now();
    check_magic(input)?;
    let mut reader = BagReader::open(input)?;
    let have_summary = reader.preload_summary();
    let mut cameras = options.cameras.clone();
    if cameras.is_empty() {
        let (found, topics, damage) = if have_summary {
            let channels: Vec<&Arc<ChannelInfo>> = reader.channels().collect();
            let (cameras, topics) = keypoint_cameras(&channels);
            (cameras, topics, String::new())
        } else {
            discover_cameras(input)?
        };
        if found.is_empty() {
            return Err(ReplayError::NoCameras {
                path: input.display().to_string(),
                topics,
                damage,
            });
        }
        cameras = found;
    }
    if cameras.len() > options.max_cameras {
        let mut examples: Vec<String> = cameras.iter().take(4).cloned().collect();
        if cameras.len() > 4 {
            examples.push("...".into());
        }
        return Err(ReplayError::TooManyCameras {
            path: input.display().to_string(),
            found: cameras.len(),
            examples: examples.join(", "),
            max: options.max_cameras,
        });
    }
    let file_len = std::fs::metadata(input).map(|m| m.len()).unwrap_or(0);
    let mut ingest = Ingest::new(SyncConfig {
        cameras: cameras.clone(),
        ..options.sync.clone()
    });
    ingest.set_max_message_bytes(options.max_message_bytes);
    let mut solve = Solve::new(model, options.sequence.clone(), options.outputs.clone())?;
    let mut recorder = Recorder {
        writer: BagWriter::create(output)?,
        count: 0,
        dropped: 0,
        first_dropped: None,
    };
    let mut summary = ReplaySummary {
        input: input.display().to_string(),
        output: output.display().to_string(),
        cameras: cameras.clone(),
        ..ReplaySummary::default()
    };
    let mut messages = LogTimeOrder::new(reader);
    progress.set_length(file_len);
    let run = replay_messages(
        &mut messages,
        &mut ingest,
        &mut solve,
        &mut recorder,
        &mut summary,
        options,
        started,
        progress,
    );
    progress.finish();
    // Finished whatever happened, so the output bag is always readable.
    let finished = recorder.writer.finish();
    run?;
    finished?;
    summary.output_messages = recorder.count;
    summary.outputs_dropped = recorder.dropped;
    summary.first_output_problem = recorder.first_dropped.take();
    summary.reordered = messages.reordered();
    summary.late = messages.late();
    let stats = ingest.stats();
    let solved = solve.stats();
    summary.frames = solved.frames;
    summary.solved = solved
        .by_kind
        .iter()
        .map(|(k, v)| (k.to_string(), *v))
        .collect();
    summary.unsolved = solved.unsolved.clone();
    summary.solve_time = solved
        .solve_times_s
        .iter()
        .map(|(k, v)| (k.to_string(), TimeStats::of(v)))
        .collect();
    summary.dropped = stats.dropped.clone();
    summary.repaired = stats.repaired;
    summary.problems = stats.problems.clone();
    summary.problems_not_listed = stats.problems_not_listed;
    summary.missing_per_camera = ingest
        .synchroniser()
        .missed_per_camera()
        .map(|(c, n)| (c.to_string(), n))
        .collect();
    summary.wall_s = started.elapsed().as_secs_f64();
    summary.frames_per_s = summary.frames as f64 / summary.wall_s.max(1e-9);
    Ok(summary)
}

/// Feeds every message of the bag through the pipeline into the recorder.
#[allow(clippy::too_many_arguments)]
fn replay_messages(
    messages: &mut LogTimeOrder<BagReader>,
    ingest: &mut Ingest,
    solve: &mut Solve,
    recorder: &mut Recorder,
    summary: &mut ReplaySummary,
    options: &ReplayOptions,
    started: Instant,
    progress: &mut dyn ProgressSink,
) -> Result<(), ReplayError> {
    let mut first_log: Option<u64> = None;
    let mut last_log = 0u64;
    let handle = |frames: Vec<SyncedFrame>,
                  ingest: &Ingest,
                  solve: &mut Solve,
                  recorder: &mut Recorder,
                  summary: &mut ReplaySummary,
                  log_time: u64|
     -> Result<(), ReplayError> {
        for synced in frames {
            let out = solve.process(&synced, &ingest.stats());
            if let (Err(why), None) = (&out.solution, &summary.first_unsolved) {
                summary.first_unsolved = Some(super::bounded_text(&format!(
                    "stamp {} ns: {why}",
                    out.stamp_ns
                )));
            }
            recorder.write(&out, log_time)?;
        }
        Ok(())
    };
    for item in &mut *messages {
        let msg = match item {
            Ok(m) => m,
            Err(e @ BagError::NotMcap { .. }) => return Err(e.into()),
            Err(e) => {
                crate::bag::note_damage(
                    &mut summary.input_damage,
                    &mut summary.input_damage_count,
                    &e,
                );
                continue;
            }
        };
        summary.input_messages += 1;
        let log_time = msg.log_time;
        last_log = last_log.max(log_time);
        if let Some(rate) = options.rate.filter(|r| *r > 0.0 && r.is_finite()) {
            let first = *first_log.get_or_insert(log_time);
            let due = Duration::from_secs_f64(log_time.saturating_sub(first) as f64 * 1e-9 / rate);
            if let Some(wait) = due.checked_sub(started.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        progress.set_position(msg.offset, solve.stats().frames);
        let topic = msg.topic().to_string();
        if topic.starts_with("/ground_truth/") {
            if options.copy_ground_truth {
                let ch = &msg.channel;
                recorder.writer.add_topic(
                    &topic,
                    &ch.schema_name,
                    &ch.schema_data,
                    Qos::default(),
                )?;
                recorder.writer.write_cdr(
                    &topic,
                    &ch.schema_name,
                    &msg.data,
                    msg.log_time,
                    msg.publish_time,
                )?;
                recorder.count += 1;
            }
            continue;
        }
        let now = log_time as i64;
        if InputTopic::parse(&topic).is_some() && ingest.oversized(msg.data.len()) {
            let head = &msg.data[..msg.data.len().min(HEAD_BYTES)];
            let frames = ingest.refuse_oversized(&topic, msg.data.len(), head, now);
            handle(frames, ingest, solve, recorder, summary, log_time)?;
            let frames = ingest.poll(now);
            handle(frames, ingest, solve, recorder, summary, log_time)?;
            continue;
        }
        let decoded = match InputTopic::parse(&topic) {
            Some(InputTopic::Keypoints { .. }) => msg
                .decode::<HumanObservations>()
                .map(InputMessage::Keypoints),
            Some(InputTopic::Image { .. }) => msg.decode::<Image>().map(InputMessage::Image),
            Some(InputTopic::Pointmaps { .. }) => {
                msg.decode::<PairPointmap>().map(InputMessage::Pointmap)
            }
            None => continue,
        };
        let frames = match decoded {
            Ok(m) => ingest.push(&topic, m, now),
            Err(e) => {
                let reason = match e {
                    crate::msgs::MsgError::WrongType { .. } => "wrong_type",
                    _ => "decode_error",
                };
                ingest.refuse_at(&topic, reason, &e, now);
                Vec::new()
            }
        };
        handle(frames, ingest, solve, recorder, summary, log_time)?;
        let frames = ingest.poll(now);
        handle(frames, ingest, solve, recorder, summary, log_time)?;
    }
    let frames = ingest.flush();
    handle(frames, ingest, solve, recorder, summary, last_log)?;
    Ok(())
}

/// Fails with [`BagError::NotMcap`] unless the file starts with the MCAP magic (before the
/// output is created).
fn check_magic(input: &Path) -> Result<(), BagError> {
    let path = input.display().to_string();
    let io = |source| BagError::Io {
        path: path.clone(),
        source,
    };
    let mut head = Vec::with_capacity(8);
    std::io::Read::read_to_end(
        &mut std::io::Read::take(std::fs::File::open(input).map_err(io)?, 8),
        &mut head,
    )
    .map_err(io)?;
    if head != MCAP_MAGIC {
        return Err(BagError::NotMcap { path, found: head });
    }
    Ok(())
}

/// The cameras of `/<cam>/keypoints` channels of type `HumanObservations`, sorted, and every
/// topic with its type (for the error when there is none).
fn keypoint_cameras(channels: &[&Arc<ChannelInfo>]) -> (Vec<String>, String) {
    let mut cameras: Vec<String> = channels
        .iter()
        .filter(|c| c.schema_name == <HumanObservations as crate::msgs::RosMessage>::TYPE_NAME)
        .filter_map(|c| match InputTopic::parse(&c.topic) {
            Some(InputTopic::Keypoints { camera_id }) => Some(camera_id),
            _ => None,
        })
        .collect();
    cameras.sort();
    cameras.dedup();
    let mut topics: Vec<String> = channels
        .iter()
        .map(|c| {
            let ty = if c.schema_name.is_empty() {
                "schemaless"
            } else {
                &c.schema_name
            };
            format!("{} ({ty})", c.topic)
        })
        .collect();
    topics.sort();
    topics.dedup();
    let topics = if topics.is_empty() {
        "none".to_string()
    } else {
        topics.join(", ")
    };
    (cameras, topics)
}

/// Without a readable summary (a truncated file), the channels are only known by reading the
/// file: one pass over it, decoding nothing. Returns the cameras, the topics and the first
/// damage met.
fn discover_cameras(input: &Path) -> Result<(Vec<String>, String, String), ReplayError> {
    let mut reader = BagReader::open(input)?;
    let mut damage = String::new();
    for item in &mut reader {
        match item {
            Ok(_) => {}
            Err(e @ (BagError::NotMcap { .. } | BagError::Io { .. })) => return Err(e.into()),
            Err(e) => {
                if damage.is_empty() {
                    damage = format!(" (the file is damaged: {e})");
                }
            }
        }
    }
    let channels: Vec<&Arc<ChannelInfo>> = reader.channels().collect();
    let (cameras, topics) = keypoint_cameras(&channels);
    Ok((cameras, topics, damage))
}
