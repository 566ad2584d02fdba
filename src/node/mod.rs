//! The live ROS 2 node (`hsfm node`): the second driver of [`crate::pipeline`], on
//! `ros2-client` (RustDDS).
//!
//! - **Identity.** Node `hsfm` (`-r __node:=`), in the namespace of `-r __ns:=`, on the DDS
//!   domain of `ROS_DOMAIN_ID` (default 0). Its spinner runs on its own thread, so the parameter
//!   services (`ros2 param list/get/describe`) and graph introspection work.
//! - **Parameters** ([`params`]): declared with their start-up values; they are read once, so
//!   setting one at run time is refused with a message saying so.
//! - **Inputs.** Per camera `{camera}/keypoints` (`hsfm_msgs/msg/HumanObservations`),
//!   `{camera}/image` (`sensor_msgs/msg/Image`), `{camera}/pointmaps`
//!   (`hsfm_msgs/msg/PairPointmap`), names from the `topics.*` parameters, resolved in the
//!   namespace and remapped by `-r`. The bytes are taken raw ([`raw`]) and decoded by
//!   [`crate::msgs::decode`]: malformed CDR is counted as `decode_error` and reported on
//!   `/diagnostics`, never a crash. A message larger than `limits.max_message_bytes` is refused
//!   before decoding (`oversized`, naming the topic and the size against the limit).
//! - **Diagnostics.** Every solved frame publishes `/diagnostics` (solver state and solve
//!   time, per camera the input rates per stream and the time since its last input, drops by
//!   reason); the receive loop also publishes it every `diagnostics.period_s` (1 s), so a
//!   camera without input for longer than the camera timeout (WARN, naming the camera and the
//!   seconds since its last input) or a dead feeder shows when nothing is solved.
//! - **iceoryx2** (`pointmaps.transport` = `iceoryx2`, same host only): no DDS subscription
//!   for pointmaps (nor images, with `iceoryx2.images`); the [`crate::shm`] ingestion thread
//!   subscribes to the `iceoryx2.*_service` services per camera, sleeps on an iceoryx2 WaitSet,
//!   decodes each sample into the message the DDS topic would carry and hands it over a channel,
//!   waking the receive loop's poll with a mio `Waker`; so [`Ingest`] stays on one thread.
//!   Undecodable payloads are counted as `decode_error`, naming the service.
//! - **Threads.** The receive loop (this thread) sleeps on a mio poll of every subscription,
//!   feeds [`Ingest`] and hands synchronised frames to the solver thread through a one-frame
//!   slot: when the solver falls behind, the newest frame replaces the waiting one (its
//!   pointmaps and images carried over when the newer frame has none, so a scene update is not
//!   lost) and the replaced frame is counted in [`crate::pipeline::SolveStats::skipped`]. The
//!   solver thread runs [`Solve`] and publishes every output. Ingestion never waits on solving.
//! - **Outputs** (DESIGN §4), namespace-relative: `tf`, `hsfm/cameras`,
//!   `hsfm/<cam>/camera_info`, `hsfm/bodies`, `hsfm/body_meshes`, `hsfm/points`, `hsfm/rig`,
//!   `diagnostics` (`/tf` etc. in the root namespace).
//! - **QoS.** Inputs: the sensor-data profile (best effort, keep last 5) for keypoints and
//!   images, reliable (keep last 10) for pointmaps (rare, large, expensive to recompute);
//!   `qos.*` parameters change them. Outputs: reliable, keep last 10 (`/tf` keep last 100, as
//!   tf2's broadcaster); `hsfm/rig` reliable and transient-local, keep last 1, so a late joiner
//!   gets the latest rig estimate.
//! - **Shutdown.** SIGINT and SIGTERM stop the receive loop; the frame being solved finishes,
//!   the summary goes to stderr and the process exits 0.
//! - **Logging** ([`init_logging`]): `env_logger` on stderr, in rcl's console format, for the
//!   node's own messages and for RustDDS's and ros2-client's (they log through `log`). Levels:
//!   `info` for `hsfm`, `warn` for the rest, unless `RUST_LOG` says otherwise (env_logger's
//!   syntax, e.g. `RUST_LOG=rustdds=debug`); `--ros-args --log-level LEVEL` sets every logger,
//!   `--log-level NAME:=LEVEL` one logger (see [`params::LogLevelRule`]). The closing summary is
//!   not a log message: it is always printed.

pub mod feed;
pub mod params;
pub mod raw;

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Condvar, Mutex};
use std::time::Duration;

use ros2_client::dds::rustdds::mio1::{Events, Interest, Poll, Token, Waker};
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, ParameterValue,
    Publisher, QosProfile, Subscription,
};
use serde::Serialize;

use crate::body::{BodyError, BodyModel};
use crate::msgs::diagnostic_msgs::DiagnosticStatus;
use crate::msgs::hsfm_msgs::{HumanObservations, PairPointmap};
use crate::msgs::sensor_msgs::Image;
use crate::msgs::{self, RosMessage};
use crate::pipeline::replay::TimeStats;
use crate::pipeline::{
    kind_name, periodic_diagnostics, Ingest, IngestStats, InputMessage, Outgoing, OutputError,
    OutputMessage, Solve, SolveStats, SyncedFrame,
};
use params::{
    LogLevelRule, NodeParams, ParamError, ParamValue, PointmapTransport, QosChoice, RosArgs,
    SolverMode,
};
use raw::RawCdr;

use crate::shm::{spawn_ingestion, Ingestion, ShmError, ShmKind, ShmSample, ShmStream};

/// Errors that stop the node or the feeder (faults in the data never do: they are counted and
/// reported on `/diagnostics`).
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// A command line, parameter file or parameter value the node refuses.
    #[error(transparent)]
    Params(#[from] ParamError),
    /// Settings the node refuses by design (the message says why and what to use instead);
    /// the command exits with code 3.
    #[error("{0}")]
    NotOffered(String),
    /// Creating the DDS participant, node, topics, readers or writers failed.
    #[error("ROS 2: {0}")]
    Ros(String),
    /// The body model could not be loaded.
    #[error("body model: {0}")]
    Body(#[from] BodyError),
    /// The output builders could not be made.
    #[error("outputs: {0}")]
    Output(#[from] OutputError),
    /// A bag could not be read (the feeder's input).
    #[error(transparent)]
    Bag(#[from] crate::bag::BagError),
    /// A message could not be encoded or decoded outside the data path.
    #[error("{0}")]
    Msg(#[from] crate::msgs::MsgError),
    /// iceoryx2 ingestion could not be set up.
    #[error(transparent)]
    Shm(#[from] ShmError),
    /// An operating-system call failed.
    #[error("{what}: {source}")]
    Io {
        /// What was being done, e.g. `starting the solver thread`.
        what: String,
        /// The I/O error.
        source: std::io::Error,
    },
}

fn ros_err(what: &str, e: impl std::fmt::Debug) -> NodeError {
    NodeError::Ros(format!("{what}: {e:?}"))
}

// ---------------------------------------------------------------------------------------------
// Signals

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

/// Makes SIGINT and SIGTERM set the stop flag (checked by the loops at least every 50 ms).
pub fn install_signal_handlers() -> Result<(), NodeError> {
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: `on_signal` only stores to an atomic, which is async-signal-safe; the
        // sigaction struct is zero-initialised and then filled as sigaction(2) documents.
        let rc = unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
            libc::sigemptyset(&mut action.sa_mask);
            libc::sigaction(sig, &action, std::ptr::null_mut())
        };
        if rc != 0 {
            return Err(NodeError::Io {
                what: format!("installing the handler of signal {sig}"),
                source: std::io::Error::last_os_error(),
            });
        }
    }
    Ok(())
}

/// Whether SIGINT or SIGTERM arrived.
pub fn stop_requested() -> bool {
    STOP.load(Ordering::SeqCst)
}

// ---------------------------------------------------------------------------------------------
// DDS plumbing shared with the feeder

/// The DDS participant for `ROS_DOMAIN_ID` (0 when unset).
pub fn context() -> Result<Context, NodeError> {
    let domain = match std::env::var("ROS_DOMAIN_ID") {
        Ok(s) if !s.trim().is_empty() => s
            .trim()
            .parse::<u16>()
            .ok()
            .filter(|d| *d <= 232)
            .ok_or_else(|| {
                NodeError::Ros(format!("ROS_DOMAIN_ID={s}: expected an integer 0..=232"))
            })?,
        _ => 0,
    };
    Context::with_options(ContextOptions::new().domain_id(domain))
        .map_err(|e| ros_err("creating the DDS participant", e))
}

/// `pkg/msg/Type` → ros2-client's type name (`pkg::msg::dds_::Type_` on the wire).
pub fn message_type(type_name: &str) -> MessageTypeName {
    match crate::msgs::definition::split_type_name(type_name) {
        Some((pkg, name)) => MessageTypeName::new(pkg, name),
        None => MessageTypeName::new("", type_name),
    }
}

/// A QoS profile: sensor data (best effort, keep last 5) or reliable (keep last `depth`).
pub fn qos_profile(choice: QosChoice, depth: usize) -> QosProfile {
    match choice {
        QosChoice::SensorData => QosProfile::subscription_default()
            .reliability_best_effort()
            .history(History::KeepLast { depth: 5 }),
        QosChoice::Reliable => QosProfile::publisher_default()
            .reliability_reliable(WhenFull::Wait(Duration::from_millis(50)))
            .history(History::KeepLast { depth }),
    }
}

/// The QoS of an output topic.
fn output_qos(topic: &str, choice: QosChoice) -> QosProfile {
    if topic.ends_with("/rig") {
        return qos_profile(QosChoice::Reliable, 1).durability(Durability::TransientLocal);
    }
    let depth = if topic.ends_with("/tf") { 100 } else { 10 };
    qos_profile(choice, depth)
}

fn ros_name(resolved: &str) -> Result<Name, NodeError> {
    Name::parse(resolved).map_err(|e| ros_err(&format!("topic name {resolved}"), e))
}

/// A raw-CDR publisher on an absolute topic.
pub fn raw_publisher(
    node: &mut Node,
    topic: &str,
    type_name: &str,
    qos: &QosProfile,
) -> Result<Publisher<RawCdr>, NodeError> {
    let t = node
        .create_topic(&ros_name(topic)?, message_type(type_name), qos)
        .map_err(|e| ros_err(&format!("topic {topic}"), e))?;
    node.create_publisher::<RawCdr>(&t, Some(qos.clone()))
        .map_err(|e| ros_err(&format!("publisher {topic}"), e))
}

/// Fragments of a pointmap sent longer ago than this are dropped by the DDS reader before
/// reassembly. RustDDS starts a new reassembly buffer (a whole 4.7 MB sample) for every
/// repair fragment of a sample it already delivered or gave up on, and frees it only 10 s after
/// its last fragment; with the lifespan on the reader such late fragments are discarded.
const POINTMAP_LIFESPAN: Duration = Duration::from_secs(3);

/// A raw-CDR subscription on an absolute topic whose DDS topic cache holds at most its
/// history depth of samples.
///
/// RustDDS keeps the samples of a topic in a per-participant topic cache until there are more
/// than the topic's `ResourceLimits::max_samples` — 64 when the QoS names none, and
/// ros2-client's `QosProfile` cannot carry one. 64 pairs of 512×288 pointmaps (4.7 MB each)
/// per camera is 300 MB the node never reads again, so the topic is created through RustDDS
/// with resource limits equal to the history depth, and the subscription takes the topic's
/// QoS.
pub fn raw_subscription(
    context: &Context,
    node: &mut Node,
    topic: &str,
    type_name: &str,
    qos: &QosProfile,
) -> Result<Subscription<RawCdr>, NodeError> {
    use ros2_client::dds::rustdds::TopicKind;
    let dds_qos = input_topic_qos(qos);
    let name = ros_name(topic)?;
    if !name.is_absolute() {
        return Err(NodeError::Ros(format!(
            "input topic {topic}: expected a resolved (absolute) name"
        )));
    }
    // An absolute name: the node's namespace does not enter the DDS name.
    let any_node = NodeName::new("/", "hsfm").map_err(|e| ros_err("node name", e))?;
    let dds_name = name.to_dds_name("rt", &any_node, "");
    let t = context
        .domain_participant()
        .create_topic(
            dds_name,
            message_type(type_name).dds_msg_type(),
            &dds_qos,
            TopicKind::NoKey,
        )
        .map_err(|e| ros_err(&format!("topic {topic}"), e))?;
    node.create_subscription::<RawCdr>(&t, None)
        .map_err(|e| ros_err(&format!("subscription {topic}"), e))
}

/// The DDS QoS of an input topic: `qos` with resource limits of its history depth (64 for
/// keep-all, RustDDS's default), which bound the participant's topic cache.
fn input_topic_qos(qos: &QosProfile) -> ros2_client::dds::rustdds::QosPolicies {
    use ros2_client::dds::rustdds::policy::ResourceLimits;
    use ros2_client::dds::rustdds::{QosPolicies, QosPolicyBuilder};
    let depth = match qos.history {
        History::KeepLast { depth } => i32::try_from(depth.max(1)).unwrap_or(i32::MAX),
        History::KeepAll => 64,
    };
    let limits = QosPolicyBuilder::new()
        .resource_limits(ResourceLimits {
            max_samples: depth,
            max_instances: 1,
            max_samples_per_instance: depth,
        })
        .build();
    QosPolicies::from(qos).modify_by(&limits)
}

/// Installs `env_logger` on stderr (rcl's console format, `[LEVEL] [SECONDS.NANOS] [TARGET]:
/// message`), unless the process has a logger already. The filter: `rules`' last `LEVEL` when
/// there is one, else `RUST_LOG` when set, else `warn` with `hsfm` at `info`; then `rules`'
/// `NAME:=LEVEL`, in order.
pub fn init_logging(rules: &[LogLevelRule]) {
    use std::io::Write;
    let mut builder = env_logger::Builder::new();
    match rules.iter().rev().find(|r| r.logger.is_none()) {
        Some(every) => {
            builder.filter_level(every.level);
        }
        None => match std::env::var("RUST_LOG") {
            Ok(spec) => {
                builder.parse_filters(&spec);
            }
            Err(_) => {
                builder
                    .filter_level(log::LevelFilter::Warn)
                    .filter_module("hsfm", log::LevelFilter::Info);
            }
        },
    }
    for rule in rules {
        if let Some(logger) = &rule.logger {
            builder.filter_module(logger, rule.level);
        }
    }
    builder
        .target(env_logger::Target::Stderr)
        .format(|buf, record| {
            let now = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap_or_default();
            let style = buf.default_level_style(record.level());
            writeln!(
                buf,
                "[{style}{}{style:#}] [{}.{:09}] [{}]: {}",
                record.level(),
                now.as_secs(),
                now.subsec_nanos(),
                record.target(),
                record.args()
            )
        });
    // Err: a logger is installed already (a second node in one process); it stays.
    let _ = builder.try_init();
}

/// Runs the node's spinner on its own thread until the node is dropped.
pub fn spawn_spinner(node: &mut Node) -> Result<std::thread::JoinHandle<()>, NodeError> {
    let spinner = node.spinner().map_err(|e| ros_err("spinner", e))?;
    std::thread::Builder::new()
        .name("ros2-spinner".into())
        .spawn(move || {
            if let Err(e) = futures::executor::block_on(spinner.spin()) {
                log::error!("the ROS 2 spinner stopped: {e:?}");
            }
        })
        .map_err(|source| NodeError::Io {
            what: "starting the spinner thread".into(),
            source,
        })
}

fn to_ros(v: &ParamValue) -> ParameterValue {
    match v {
        ParamValue::Bool(b) => ParameterValue::Boolean(*b),
        ParamValue::Integer(i) => ParameterValue::Integer(*i),
        ParamValue::Double(d) => ParameterValue::Double(*d),
        ParamValue::String(s) => ParameterValue::String(s.clone()),
        ParamValue::BoolArray(v) => ParameterValue::BooleanArray(v.clone()),
        ParamValue::IntegerArray(v) => ParameterValue::IntegerArray(v.clone()),
        ParamValue::DoubleArray(v) => ParameterValue::DoubleArray(v.clone()),
        ParamValue::StringArray(v) => ParameterValue::StringArray(v.clone()),
    }
}

// ---------------------------------------------------------------------------------------------
// Solver hand-off: one slot, the newest frame wins

#[derive(Debug)]
struct Job {
    synced: SyncedFrame,
    ingest: IngestStats,
    /// When the input that completed the frame was sent (its DDS source timestamp or iceoryx2
    /// send time; the release time for a frame a camera timeout released), ns since the epoch:
    /// the start of the frame's latency.
    last_sent_ns: i64,
}

#[derive(Debug, Default)]
struct Slot {
    job: Option<Job>,
    skipped: u64,
    closed: bool,
}

/// The one-frame mailbox between the receive loop and the solver thread.
#[derive(Debug, Default)]
struct Handoff {
    slot: Mutex<Slot>,
    ready: Condvar,
}

impl Handoff {
    /// Offers a frame; a frame still waiting is replaced (and counted as skipped), its pointmaps
    /// and images carried into the newer frame where that has none.
    fn offer(&self, mut job: Job) {
        let mut slot = self.slot.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(old) = slot.job.take() {
            slot.skipped += 1;
            carry_over(old.synced, &mut job.synced);
        }
        slot.job = Some(job);
        self.ready.notify_one();
    }

    /// The next frame and the frames skipped since the last call; `None` once closed and empty.
    fn take(&self) -> Option<(Job, u64)> {
        let mut slot = self.slot.lock().unwrap_or_else(|p| p.into_inner());
        loop {
            if let Some(job) = slot.job.take() {
                let skipped = std::mem::take(&mut slot.skipped);
                return Some((job, skipped));
            }
            if slot.closed {
                return None;
            }
            slot = self
                .ready
                .wait_timeout(slot, Duration::from_millis(100))
                .map(|(g, _)| g)
                .unwrap_or_else(|p| p.into_inner().0);
        }
    }

    fn close(&self) {
        self.slot.lock().unwrap_or_else(|p| p.into_inner()).closed = true;
        self.ready.notify_all();
    }
}

/// Moves what a skipped frame carried that the newer one lacks: its pointmap group (so a scene
/// update is solved late rather than never) and its cameras' images.
fn carry_over(old: SyncedFrame, new: &mut SyncedFrame) {
    if new.frame.pointmaps.is_empty() && !old.frame.pointmaps.is_empty() {
        new.frame.pointmaps = old.frame.pointmaps;
        new.pointmaps_stamp_ns = old.pointmaps_stamp_ns;
    }
    for cam in old.frame.cameras {
        if let Some(img) = cam.image {
            if let Some(c) = new
                .frame
                .cameras
                .iter_mut()
                .find(|c| c.camera_id == cam.camera_id && c.image.is_none())
            {
                c.image = Some(img);
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The node

/// What an input topic carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum InputKind {
    Keypoints,
    Image,
    Pointmaps,
}

impl InputKind {
    fn type_name(self) -> &'static str {
        match self {
            InputKind::Keypoints => HumanObservations::TYPE_NAME,
            InputKind::Image => Image::TYPE_NAME,
            InputKind::Pointmaps => PairPointmap::TYPE_NAME,
        }
    }

    /// Order of a frame's messages sent at the same instant: pointmaps, images, keypoints.
    fn rank(self) -> u8 {
        match self {
            InputKind::Pointmaps => 0,
            InputKind::Image => 1,
            InputKind::Keypoints => 2,
        }
    }

    fn suffix(self) -> &'static str {
        match self {
            InputKind::Keypoints => "keypoints",
            InputKind::Image => "image",
            InputKind::Pointmaps => "pointmaps",
        }
    }

    /// Decodes a message body of this kind.
    fn decode(self, raw: &RawCdr) -> Result<InputMessage, msgs::MsgError> {
        let bytes = raw.to_message();
        Ok(match self {
            InputKind::Keypoints => InputMessage::Keypoints(msgs::decode(&bytes)?),
            InputKind::Image => InputMessage::Image(msgs::decode(&bytes)?),
            InputKind::Pointmaps => InputMessage::Pointmap(msgs::decode(&bytes)?),
        })
    }
}

struct Input {
    sub: Subscription<RawCdr>,
    kind: InputKind,
    /// The topic as [`Ingest`] and the diagnostics know it: `/<cam>/<kind>`, whatever it is
    /// called on the wire.
    canonical: String,
}

/// What a node run did (printed on stderr at shutdown).
#[derive(Debug, Clone, Default, Serialize)]
pub struct NodeSummary {
    /// The node's fully qualified name, e.g. `/hsfm`.
    pub node: String,
    /// The rig's cameras, in rig order.
    pub cameras: Vec<String>,
    /// Input messages received, per topic.
    pub inputs_received: BTreeMap<String, u64>,
    /// Inputs refused, per reason.
    pub inputs_dropped: BTreeMap<String, u64>,
    /// Frames solved, per solve kind (`cold`, `full`, `keypoints_only`).
    pub frames_solved: BTreeMap<String, u64>,
    /// Frames not solved, per reason.
    pub frames_unsolved: BTreeMap<String, u64>,
    /// Frames skipped because solving fell behind (the newest wins).
    pub frames_skipped: u64,
    /// Messages published (outputs and periodic diagnostics).
    pub messages_published: u64,
    /// Publications that failed.
    pub publish_errors: u64,
    /// Per solve kind: from the last input of a frame sent to its outputs published.
    pub latency_ms: BTreeMap<String, TimeStats>,
    /// Peak resident memory of the process (VmHWM), MiB.
    pub peak_memory_mib: Option<f64>,
}

/// Latencies in seconds per solve kind.
type Latencies = BTreeMap<String, Vec<f64>>;

impl std::fmt::Display for NodeSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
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
        writeln!(f, "node      {} ({})", self.node, self.cameras.join(", "))?;
        writeln!(f, "received  {}", join(&self.inputs_received))?;
        writeln!(f, "dropped   {}", join(&self.inputs_dropped))?;
        writeln!(f, "solved    {}", join(&self.frames_solved))?;
        writeln!(f, "unsolved  {}", join(&self.frames_unsolved))?;
        writeln!(
            f,
            "skipped   {} frames (solver behind; newest won)",
            self.frames_skipped
        )?;
        writeln!(
            f,
            "published {} messages, {} publish errors",
            self.messages_published, self.publish_errors
        )?;
        for (kind, t) in &self.latency_ms {
            writeln!(
                f,
                "latency   {kind}: {} frames, p50 {:.1} ms, p99 {:.1} ms, max {:.1} ms (last input sent → outputs published)",
                t.count, t.p50_ms, t.p99_ms, t.max_ms
            )?;
        }
        Ok(())
    }
}

/// Wall clock, nanoseconds since the epoch (the receive clock of the synchroniser).
fn now_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
        .unwrap_or(0)
}

/// `hsfm node [--ros-args ...]`: runs until SIGINT or SIGTERM.
pub fn run(args: &[String]) -> Result<NodeSummary, NodeError> {
    let ros_args = RosArgs::parse(args)?;
    init_logging(&ros_args.log_levels);
    let params = ros_args.node_params()?;
    params.validate_for_node()?;
    if params.mode == SolverMode::Reference {
        return Err(NodeError::NotOffered(
            "parameter solver.mode = reference is refused: the node solves each timestamp as it \
             arrives, and the reference mode (the release's Adam schedule) takes minutes per \
             joint solve, far behind any camera rate. Use -p solver.mode:=fast here (the same \
             objective, solved in milliseconds), or replay a recording with the reference mode \
             offline: hsfm replay IN.mcap --out OUT.mcap --mode reference"
                .into(),
        ));
    }
    let model = if params.body_model.is_empty() {
        BodyModel::open_body()?
    } else {
        BodyModel::load(Path::new(&params.body_model))?
    };
    // Built before any DDS entity exists, so a bad body model or output setting fails early.
    let solve = Solve::new(&model, params.sequence_options(), params.output_config())?;
    install_signal_handlers()?;

    let namespace = ros_args.namespace()?;
    let name = ros_args.node_name()?;
    let fqn = ros_args.fully_qualified_name()?;
    let initial: BTreeMap<String, ParameterValue> = params
        .values()
        .into_iter()
        .map(|(n, v)| (n.to_string(), to_ros(&v)))
        .collect();
    let mut options = NodeOptions::new()
        .enable_rosout(true)
        .start_parameter_services(true);
    for (n, v) in &initial {
        if n != "use_sim_time" {
            options = options.declare_parameter(n, v.clone());
        }
    }
    let frozen = initial.clone();
    options = options.parameter_validator(Box::new(move |name, value| {
        if frozen.get(name) == Some(value) {
            Ok(())
        } else {
            Err(format!(
                "hsfm reads its parameters at start-up: restart the node to change `{name}`"
            ))
        }
    }));
    let context = context()?;
    let node_name =
        NodeName::new(&namespace, &name).map_err(|e| ros_err(&format!("node name {fqn}"), e))?;
    let mut node = context
        .new_node(node_name, options)
        .map_err(|e| ros_err(&format!("node {fqn}"), e))?;

    // Inputs: DDS subscriptions, except the streams that come over iceoryx2.
    let iceoryx2 = params.pointmap_transport == PointmapTransport::Iceoryx2;
    let mut inputs = Vec::new();
    let mut streams = Vec::new();
    for cam in &params.cameras {
        if iceoryx2 {
            streams.push(ShmStream {
                service: NodeParams::service_for(&params.iceoryx2_pointmaps_service, cam),
                topic: format!("/{cam}/pointmaps"),
                kind: ShmKind::Pointmap,
                camera: cam.clone(),
            });
            if params.iceoryx2_images {
                streams.push(ShmStream {
                    service: NodeParams::service_for(&params.iceoryx2_images_service, cam),
                    topic: format!("/{cam}/image"),
                    kind: ShmKind::Image,
                    camera: cam.clone(),
                });
            }
        }
        let over_iceoryx2 = |kind: InputKind| {
            iceoryx2
                && (kind == InputKind::Pointmaps
                    || (kind == InputKind::Image && params.iceoryx2_images))
        };
        for (kind, template, qos) in [
            (
                InputKind::Keypoints,
                &params.keypoints_topic,
                params.qos_inputs,
            ),
            (InputKind::Image, &params.image_topic, params.qos_inputs),
            (
                InputKind::Pointmaps,
                &params.pointmaps_topic,
                params.qos_pointmaps,
            ),
        ] {
            if over_iceoryx2(kind) {
                continue;
            }
            let topic = ros_args.resolve_topic(&NodeParams::input_topic(template, cam))?;
            let mut profile = qos_profile(qos, 10);
            if kind == InputKind::Pointmaps {
                profile = profile.lifespan(Some(POINTMAP_LIFESPAN));
            }
            let sub = raw_subscription(&context, &mut node, &topic, kind.type_name(), &profile)?;
            inputs.push(Input {
                sub,
                kind,
                canonical: format!("/{cam}/{}", kind.suffix()),
            });
        }
    }
    // Outputs, declared up front so the graph shows them before the first solve.
    let output_config = params.output_config();
    let mut publishers: BTreeMap<String, Publisher<RawCdr>> = BTreeMap::new();
    let mut wire_names = Vec::new();
    for (topic, type_name) in output_config.topics(&params.cameras) {
        let resolved = ros_args.resolve_topic(topic.trim_start_matches('/'))?;
        let p = raw_publisher(
            &mut node,
            &resolved,
            type_name,
            &output_qos(&resolved, params.qos_outputs),
        )?;
        wire_names.push(format!("{resolved} ({type_name})"));
        publishers.insert(topic, p);
    }
    // The receive loop's poll, and the iceoryx2 ingestion thread waking it.
    let poll = Poll::new().map_err(|source| NodeError::Io {
        what: "creating the input poll".into(),
        source,
    })?;
    let shm = if streams.is_empty() {
        None
    } else {
        let waker = Waker::new(poll.registry(), WAKE_TOKEN).map_err(|source| NodeError::Io {
            what: "creating the iceoryx2 waker".into(),
            source,
        })?;
        Some(spawn_ingestion(
            streams.clone(),
            Box::new(move || {
                let _ = waker.wake();
            }),
            Duration::from_millis(100),
        )?)
    };
    let spinner = spawn_spinner(&mut node)?;
    let services = if streams.is_empty() {
        String::new()
    } else {
        format!(
            ", iceoryx2 services {}",
            streams
                .iter()
                .map(|s| s.service.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        )
    };
    log::info!(
        "hsfm node {fqn}: {} cameras ({}), {} input and {} output topics{services}; ros2-client \
         built for ROS 2 {}",
        params.cameras.len(),
        params.cameras.join(", "),
        inputs.len(),
        publishers.len(),
        ros2_client::COMPILED_ROS_DISTRO
    );

    let handoff = Handoff::default();
    let last_solver: LastSolver = Mutex::new(None);
    let mut summary = NodeSummary {
        node: fqn.clone(),
        cameras: params.cameras.clone(),
        ..NodeSummary::default()
    };
    let result = std::thread::scope(|scope| -> Result<(), NodeError> {
        let solver = std::thread::Builder::new()
            .name("hsfm-solver".into())
            .spawn_scoped(scope, || {
                solver_loop(solve, &handoff, &publishers, &last_solver)
            })
            .map_err(|source| NodeError::Io {
                what: "starting the solver thread".into(),
                source,
            })?;
        let received = receive_loop(
            poll,
            &mut inputs,
            shm,
            &params,
            &handoff,
            &|| !solver.is_finished(),
            Periodic {
                publisher: publishers.get("/diagnostics"),
                last_solver: &last_solver,
            },
        );
        handoff.close();
        let solved = solver
            .join()
            .map_err(|_| NodeError::Ros("the solver thread panicked".into()))?;
        let (ingest, periodic_published, periodic_errors) = received?;
        let (stats, published, errors, latencies) = solved?;
        summary.latency_ms = latencies
            .iter()
            .map(|(k, v)| (k.clone(), TimeStats::of(v)))
            .collect();
        summary.peak_memory_mib = crate::process::peak_memory_mib();
        summary.inputs_received = ingest.received;
        summary.inputs_dropped = ingest.dropped;
        summary.frames_solved = stats
            .by_kind
            .iter()
            .map(|(k, v)| (k.to_string(), *v))
            .collect();
        summary.frames_unsolved = stats.unsolved;
        summary.frames_skipped = stats.skipped;
        summary.messages_published = published + periodic_published;
        summary.publish_errors = errors + periodic_errors;
        Ok(())
    });
    node.stop_spinner();
    drop(inputs);
    drop(publishers);
    drop(node);
    let _ = spinner.join();
    result?;
    Ok(summary)
}

/// The solver status of the last frame and its receive time, for the periodic diagnostics.
type LastSolver = Mutex<Option<(DiagnosticStatus, i64)>>;

/// What the receive loop needs to publish `/diagnostics` between frames.
struct Periodic<'a> {
    publisher: Option<&'a Publisher<RawCdr>>,
    last_solver: &'a LastSolver,
}

/// Encodes and publishes one output message.
fn publish(p: &Publisher<RawCdr>, message: &OutputMessage) -> Result<(), String> {
    message
        .encode()
        .map_err(|e| format!("{e}"))
        .and_then(|bytes| {
            RawCdr::from_message(&bytes)
                .ok_or_else(|| "encoder wrote no little-endian CDR header".to_string())
        })
        .and_then(|raw| p.publish(raw).map_err(|e| format!("{e:?}")))
}

/// The poll token of the iceoryx2 ingestion thread's waker.
const WAKE_TOKEN: Token = Token(usize::MAX);

/// A message taken in one sweep: from a DDS input (its index) or from iceoryx2.
enum Taken {
    Dds(usize, RawCdr),
    Shm(Box<ShmSample>),
}

/// Takes every message waiting on every input (DDS subscriptions and, with `shm`, the
/// iceoryx2 ingestion thread's samples), feeds [`Ingest`], offers the frames released; until
/// SIGINT / SIGTERM, the solver thread ends, or the ingestion thread fails; publishes
/// `/diagnostics` every `diagnostics.period_s`. Returns the ingest counters and the periodic
/// diagnostics published and failed.
fn receive_loop(
    mut poll: Poll,
    inputs: &mut [Input],
    shm: Option<Ingestion>,
    params: &NodeParams,
    handoff: &Handoff,
    solver_alive: &dyn Fn() -> bool,
    periodic: Periodic<'_>,
) -> Result<(IngestStats, u64, u64), NodeError> {
    for (i, input) in inputs.iter_mut().enumerate() {
        poll.registry()
            .register(&mut input.sub, Token(i), Interest::READABLE)
            .map_err(|source| NodeError::Io {
                what: format!("registering input {}", input.canonical),
                source,
            })?;
    }
    let mut events = Events::with_capacity(64);
    let mut ingest = Ingest::new(params.sync_config());
    ingest.set_max_message_bytes(params.max_message_bytes);
    ingest.poll(now_ns());
    let period = Duration::from_secs_f64(params.diagnostics_period_s.clamp(0.01, 3600.0));
    let mut next_diagnostics = std::time::Instant::now() + period;
    let (mut published, mut errors) = (0u64, 0u64);
    let offer = |frames: Vec<SyncedFrame>, ingest: &Ingest, last_sent_ns: i64| {
        for synced in frames {
            handoff.offer(Job {
                synced,
                ingest: ingest.stats(),
                last_sent_ns,
            });
        }
    };
    let mut batch: Vec<(i64, u8, usize, Taken)> = Vec::new();
    while !stop_requested() {
        if !solver_alive() {
            log::error!("the solver thread stopped; shutting down");
            break;
        }
        if shm.as_ref().is_some_and(|s| s.is_finished()) {
            log::error!("the iceoryx2 ingestion thread stopped; shutting down");
            break;
        }
        if let Err(e) = poll.poll(&mut events, Some(Duration::from_millis(20))) {
            if e.kind() != std::io::ErrorKind::Interrupted {
                return Err(NodeError::Io {
                    what: "polling the inputs".into(),
                    source: e,
                });
            }
        }
        // Readiness is edge-triggered and cheap to re-check: sweep every input, then hand the
        // messages to the synchroniser in the order they were sent (source timestamps; ties:
        // pointmaps, images, keypoints, as a bag logs a frame), not in the order of the sweep,
        // so a frame's pointmaps sent before its last keypoints are not left to the next frame.
        batch.clear();
        for (k, input) in inputs.iter().enumerate() {
            loop {
                match input.sub.take() {
                    Ok(Some((raw, info))) => {
                        let sent = info
                            .source_timestamp()
                            .map(|t| t.to_nanos())
                            .unwrap_or_else(now_ns);
                        batch.push((sent, input.kind.rank(), batch.len(), Taken::Dds(k, raw)));
                    }
                    Ok(None) => break,
                    Err(e) => {
                        ingest.refuse_at(
                            &input.canonical,
                            "decode_error",
                            &format!("{e:?}"),
                            now_ns(),
                        );
                        break;
                    }
                }
            }
        }
        if let Some(shm) = &shm {
            while let Some(sample) = shm.try_recv() {
                let rank = if sample.topic.ends_with("/pointmaps") {
                    InputKind::Pointmaps.rank()
                } else {
                    InputKind::Image.rank()
                };
                batch.push((
                    sample.sent_ns,
                    rank,
                    batch.len(),
                    Taken::Shm(Box::new(sample)),
                ));
            }
        }
        batch.sort_by_key(|(sent, rank, seq, _)| (*sent, *rank, *seq));
        for (sent, _, _, taken) in batch.drain(..) {
            let now = now_ns();
            let frames = match taken {
                Taken::Dds(k, raw) => {
                    let input = &inputs[k];
                    // The encapsulation header counts: the limit is on the message as sent.
                    let bytes = raw.0.len() + 4;
                    if ingest.oversized(bytes) {
                        let mut head = raw::CDR_LE_HEADER.to_vec();
                        head.extend_from_slice(&raw.0[..raw.0.len().min(4096)]);
                        let frames = ingest.refuse_oversized(&input.canonical, bytes, &head, now);
                        offer(frames, &ingest, sent);
                        continue;
                    }
                    match input.kind.decode(&raw) {
                        Ok(m) => ingest.push(&input.canonical, m, now),
                        Err(e) => {
                            ingest.refuse_at(&input.canonical, "decode_error", &e, now);
                            Vec::new()
                        }
                    }
                }
                Taken::Shm(sample) => {
                    let ShmSample { topic, message, .. } = *sample;
                    match message {
                        Ok(m) => ingest.push(&topic, m, now),
                        Err(e) => {
                            ingest.refuse_at(&topic, "decode_error", &e, now);
                            Vec::new()
                        }
                    }
                }
            };
            offer(frames, &ingest, sent);
        }
        let now = now_ns();
        let frames = ingest.poll(now);
        offer(frames, &ingest, now);
        if std::time::Instant::now() >= next_diagnostics {
            next_diagnostics = std::time::Instant::now() + period;
            let header = msgs::convert::header(now, "");
            if let (Some(p), Ok(header)) = (periodic.publisher, header) {
                let last = periodic
                    .last_solver
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .clone();
                let diag = periodic_diagnostics(
                    header,
                    last.as_ref()
                        .map(|(s, at)| (s, now.saturating_sub(*at) as f64 * 1e-9)),
                    &ingest.stats(),
                );
                match publish(p, &OutputMessage::Diagnostics(diag)) {
                    Ok(()) => published += 1,
                    Err(e) => {
                        if errors == 0 {
                            log::warn!("publishing the periodic /diagnostics: {e}");
                        }
                        errors += 1;
                    }
                }
            }
        }
    }
    let frames = ingest.flush();
    offer(frames, &ingest, now_ns());
    if let Some(shm) = shm {
        shm.stop()?;
    }
    Ok((ingest.stats(), published, errors))
}

/// Solves the frames handed over and publishes their outputs.
fn solver_loop(
    mut solve: Solve<'_>,
    handoff: &Handoff,
    publishers: &BTreeMap<String, Publisher<RawCdr>>,
    last_solver: &LastSolver,
) -> Result<(SolveStats, u64, u64, Latencies), NodeError> {
    let (mut published, mut errors) = (0u64, 0u64);
    let mut latencies = Latencies::new();
    let mut warned: std::collections::BTreeSet<String> = Default::default();
    while let Some((job, skipped)) = handoff.take() {
        solve.add_skipped(skipped);
        let out = solve.process(&job.synced, &job.ingest);
        let kind = out.solution.as_ref().ok().map(|s| kind_name(s.kind));
        if let Some(status) = solve.last_status() {
            *last_solver.lock().unwrap_or_else(|e| e.into_inner()) =
                Some((status.clone(), now_ns()));
        }
        for Outgoing { topic, message } in &out.messages {
            let Some(p) = publishers.get(topic) else {
                if warned.insert(topic.clone()) {
                    log::warn!("no publisher for output topic {topic}; not published");
                }
                errors += 1;
                continue;
            };
            match publish(p, message) {
                Ok(()) => published += 1,
                Err(e) => {
                    errors += 1;
                    if warned.insert(format!("{topic}: {e}")) {
                        log::warn!("publishing {topic}: {e}");
                    }
                }
            }
        }
        if let Some(kind) = kind {
            let seconds = now_ns().saturating_sub(job.last_sent_ns) as f64 * 1e-9;
            latencies.entry(kind.to_string()).or_default().push(seconds);
        }
    }
    Ok((solve.stats().clone(), published, errors, latencies))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observation::{CameraObservation, Frame, RgbImage};

    #[test]
    fn input_topics_bound_the_dds_topic_cache_by_their_depth() {
        use ros2_client::dds::rustdds::policy::{self, ResourceLimits};
        for (choice, depth) in [(QosChoice::SensorData, 5), (QosChoice::Reliable, 10)] {
            let profile = qos_profile(choice, 10);
            let q = input_topic_qos(&profile);
            assert_eq!(
                q.resource_limits(),
                Some(ResourceLimits {
                    max_samples: depth,
                    max_instances: 1,
                    max_samples_per_instance: depth,
                }),
                "{choice:?}"
            );
            // The rest of the profile is kept.
            assert_eq!(q.history(), Some(policy::History::KeepLast { depth }));
            assert_eq!(
                matches!(q.reliability(), Some(policy::Reliability::Reliable { .. })),
                choice == QosChoice::Reliable
            );
        }
        let all = input_topic_qos(&QosProfile::default().history(History::KeepAll));
        assert_eq!(all.resource_limits().map(|r| r.max_samples), Some(64));
    }

    fn synced(stamp: i64, pointmaps: bool, image: bool) -> SyncedFrame {
        let pm = crate::observation::PairPointmap {
            camera_i: "a".into(),
            camera_j: "b".into(),
            width: 1,
            height: 1,
            crop: [1.0, 1.0, 0.0, 0.0],
            pts_i: vec![],
            pts_j: vec![],
            conf_i: vec![],
            conf_j: vec![],
        };
        SyncedFrame {
            frame: Frame {
                stamp_ns: stamp,
                cameras: vec![CameraObservation {
                    camera_id: "a".into(),
                    width: 4,
                    height: 4,
                    people: vec![],
                    image: image.then(|| RgbImage {
                        width: 1,
                        height: 1,
                        data: vec![1, 2, 3],
                    }),
                }],
                pointmaps: if pointmaps { vec![pm] } else { vec![] },
            },
            missing_cameras: vec![],
            pointmaps_stamp_ns: pointmaps.then_some(stamp),
            complete: true,
        }
    }

    fn job(stamp: i64, pointmaps: bool, image: bool) -> Job {
        Job {
            synced: synced(stamp, pointmaps, image),
            ingest: IngestStats::default(),
            last_sent_ns: stamp,
        }
    }

    #[test]
    fn newest_frame_wins_and_keeps_the_skipped_scene() {
        let h = Handoff::default();
        h.offer(job(1, true, true));
        h.offer(job(2, false, false));
        h.offer(job(3, false, false));
        let (j, skipped) = h.take().unwrap();
        assert_eq!(skipped, 2);
        assert_eq!(j.synced.frame.stamp_ns, 3);
        assert_eq!(j.synced.frame.pointmaps.len(), 1, "pointmaps carried over");
        assert_eq!(j.synced.pointmaps_stamp_ns, Some(1));
        assert!(
            j.synced.frame.cameras[0].image.is_some(),
            "image carried over"
        );
        h.offer(job(4, false, false));
        let (j, skipped) = h.take().unwrap();
        assert_eq!((j.synced.frame.stamp_ns, skipped), (4, 0));
        assert!(j.synced.frame.pointmaps.is_empty());
        h.close();
        assert!(h.take().is_none());
    }

    #[test]
    fn a_waiting_solver_wakes_for_a_frame() {
        use std::sync::Arc;
        let h = Arc::new(Handoff::default());
        let h2 = Arc::clone(&h);
        let t = std::thread::spawn(move || h2.take().map(|(j, _)| j.synced.frame.stamp_ns));
        std::thread::sleep(Duration::from_millis(30));
        h.offer(job(7, false, false));
        assert_eq!(t.join().unwrap(), Some(7));
    }

    #[test]
    fn malformed_input_is_a_decode_error() {
        let e = InputKind::Keypoints
            .decode(&RawCdr(vec![1, 2, 3]))
            .unwrap_err();
        assert!(e.to_string().contains("HumanObservations"), "{e}");
        let e = InputKind::Pointmaps
            .decode(&RawCdr(vec![0xff; 64]))
            .unwrap_err();
        assert!(e.to_string().contains("PairPointmap"), "{e}");
    }

    #[test]
    fn type_names_map_to_dds() {
        assert_eq!(
            message_type("hsfm_msgs/msg/HumanObservations").dds_msg_type(),
            "hsfm_msgs::msg::dds_::HumanObservations_"
        );
        assert_eq!(
            message_type("sensor_msgs/msg/PointCloud2").dds_msg_type(),
            "sensor_msgs::msg::dds_::PointCloud2_"
        );
    }
}
