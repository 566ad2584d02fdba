//! The node's typed parameters: one table declares each parameter once — its field and type,
//! ROS 2 name, kind (what it accepts), default and description — and `declare_params!`
//! turns it into [`NodeParams`] and its `Default`, the checked assignment from a
//! [`ParamValue`], the values the node declares (`ros2 param list/get/describe/dump`), and the
//! rows of the parameters table in `launch_configs/README.md`. Below the table: what needs
//! every parameter at once, and the mapping onto the pipeline's settings.

use super::kind::{self, Kind, Reject};
use super::{Assignment, ParamError, ParamValue};
use crate::pipeline::{OutputConfig, SyncConfig, SyncPolicy};
use crate::solver::cold::ColdOptions;
use crate::solver::sequence::SequenceOptions;
use crate::solver::SolverMode;

/// One parameter kind's code, chosen by the table's `kind:` (see `declare_params!`): `@kind`
/// the [`Kind`] (messages, docs), `@parse` the checked value of the field's type from a
/// [`ParamValue`], `@render` the field's value as the node declares it. A choice lists its
/// names with their values, which are also its patterns: rendering matches on them, so a
/// choice that misses a variant of its type does not compile.
macro_rules! param_kind {
    (@kind Bool) => { Kind::Bool };
    (@kind Int($min:tt ..= $max:tt)) => { Kind::Int($min, $max) };
    (@kind Double(>= $min:literal)) => { Kind::Double($min, false) };
    (@kind Double(> $min:literal)) => { Kind::Double($min, true) };
    (@kind String) => { Kind::String };
    (@kind Frame) => { Kind::Frame };
    (@kind Topic) => { Kind::Topic };
    (@kind Service) => { Kind::Service };
    (@kind Cameras) => { Kind::Cameras };
    (@kind Choice($($n:literal => $($v:ident)::+),+ $(,)?)) => { Kind::Choice(&[$($n),+]) };

    (@parse Bool, $x:expr) => { kind::bool_param($x) };
    (@parse Int($min:tt ..= $max:tt), $x:expr) => { kind::int_param($x, $min, $max) };
    (@parse Double(>= $min:literal), $x:expr) => { kind::double_param($x, $min, false) };
    (@parse Double(> $min:literal), $x:expr) => { kind::double_param($x, $min, true) };
    (@parse String, $x:expr) => { kind::string_param($x) };
    (@parse Frame, $x:expr) => { kind::frame_param($x) };
    (@parse Topic, $x:expr) => { kind::topic_param($x) };
    (@parse Service, $x:expr) => { kind::service_param($x) };
    (@parse Cameras, $x:expr) => { kind::cameras_param($x) };
    (@parse Choice($($n:literal => $($v:ident)::+),+ $(,)?), $x:expr) => {
        kind::choice_name($x).and_then(|name| match name {
            $($n => Ok($($v)::+),)+
            _ => Err(Reject::Value),
        })
    };

    (@render Bool, $x:expr) => { ParamValue::Bool($x) };
    (@render Int($($a:tt)*), $x:expr) => { kind::int_value($x) };
    (@render Double($($a:tt)*), $x:expr) => { ParamValue::Double($x) };
    (@render Cameras, $x:expr) => { ParamValue::StringArray($x.clone()) };
    (@render Choice($($n:literal => $($v:ident)::+),+ $(,)?), $x:expr) => {
        ParamValue::String(match $x { $($($v)::+ => $n,)+ }.to_string())
    };
    // String, Frame, Topic, Service.
    (@render $text:ident, $x:expr) => { ParamValue::String($x.clone()) };
}

/// Declares the parameters from one table: per parameter its doc comments (after the generated
/// first line, "`NAME`: WHAT."), `FIELD: TYPE { name, kind, default, what[, allowed_note]
/// [, default_note] }`. `kind` is one of `Bool`, `Int(MIN..=MAX)`, `Double(>= MIN)`,
/// `Double(> MIN)`, `String`, `Frame`, `Topic`, `Service`, `Cameras`, `Choice("name" => VALUE,
/// …)`; the field's type must be the kind's (`Int`: `usize`, `Double`: `f64`, a choice: its
/// values' type) or the table does not compile. `what` is the docs table's description;
/// `allowed_note` is appended to the kind's "type, allowed" text, `default_note` to the
/// default's (or stands alone when the default is empty).
macro_rules! declare_params {
    ($(
        $(#[$meta:meta])*
        $field:ident: $ty:ty {
            name: $name:literal,
            kind: $kind:ident $(($($arg:tt)*))?,
            default: $default:expr,
            what: $what:literal,
            $(allowed_note: $allowed_note:literal,)?
            $(default_note: $default_note:literal,)?
        }
    )*) => {
        /// The node's parameters, typed and validated. `Default` is every parameter's default.
        #[derive(Debug, Clone, PartialEq)]
        pub struct NodeParams {
            $(
                #[doc = concat!("`", $name, "`: ", $what, ".")]
                $(#[$meta])*
                pub $field: $ty,
            )*
        }

        impl Default for NodeParams {
            fn default() -> Self {
                Self { $($field: $default,)* }
            }
        }

        /// Every parameter, in declaration order.
        const SPECS: &[Spec] = &[$(
            Spec {
                name: $name,
                kind: param_kind!(@kind $kind $(($($arg)*))?),
                what: $what,
                // The entry's note when it has one, else "" (None): the array's first element.
                allowed_note: [$($allowed_note,)? ""][0],
                default_note: [$(Some($default_note),)? None][0],
            },
        )*];

        impl NodeParams {
            /// Sets parameter `name` from `value` when the value is one it accepts; `None` when
            /// there is no such parameter, else its kind and whether the value was accepted.
            fn assign(
                &mut self,
                name: &str,
                value: &ParamValue,
            ) -> Option<(Kind, Result<(), Reject>)> {
                $(
                    if name == $name {
                        let parsed = param_kind!(@parse $kind $(($($arg)*))?, value);
                        return Some((
                            param_kind!(@kind $kind $(($($arg)*))?),
                            parsed.map(|v| self.$field = v),
                        ));
                    }
                )*
                None
            }

            /// Every parameter with its current value, in declaration order (what the node
            /// declares).
            pub fn values(&self) -> Vec<(&'static str, ParamValue)> {
                vec![$(($name, param_kind!(@render $kind $(($($arg)*))?, self.$field)),)*]
            }
        }
    };
}

/// One declared parameter: what messages, `ros2 param list` and the docs table need of it.
#[derive(Debug, Clone, Copy)]
struct Spec {
    name: &'static str,
    kind: Kind,
    /// The docs table's description.
    what: &'static str,
    /// Appended to [`Kind::doc`] in the docs table.
    allowed_note: &'static str,
    /// Appended to the default in the docs table (alone when the default is empty).
    default_note: Option<&'static str>,
}

/// The largest `sync.queue_size`: frames held waiting (each holds every camera's keypoints and
/// images).
pub const MAX_QUEUE_SIZE: i64 = 1024;
/// The largest `solver.keypoints_iterations`.
pub const MAX_KEYPOINTS_ITERATIONS: i64 = 1000;
/// The largest `limits.max_message_bytes` (1 GiB, the bag reader's record limit).
pub const MAX_MESSAGE_BYTES_LIMIT: i64 = 1 << 30;
/// The largest `limits.max_cameras`.
pub const MAX_CAMERAS_LIMIT: i64 = 65_536;

/// The synchroniser's defaults (the `sync.*` defaults).
fn sync_defaults() -> SyncConfig {
    SyncConfig::new(Vec::new())
}

/// The sequence solver's defaults (the `solver.*` defaults).
fn sequence_defaults() -> SequenceOptions {
    SequenceOptions::default()
}

/// The output builders' defaults (the `publish.*`, `cloud.*`, `mesh.*` defaults).
fn output_defaults() -> OutputConfig {
    OutputConfig::default()
}

declare_params! {
    cameras: Vec<String> {
        name: "cameras",
        kind: Cameras,
        default: Vec::new(),
        what: "the rig's cameras in rig order; the first is the reference camera",
        default_note: "(required)",
    }
    keypoints_topic: String {
        name: "topics.keypoints",
        kind: Topic,
        default: "{camera}/keypoints".into(),
        what: "keypoints input per camera (`hsfm_msgs/msg/HumanObservations`)",
        allowed_note: ", `{camera}` = id",
    }
    image_topic: String {
        name: "topics.image",
        kind: Topic,
        default: "{camera}/image".into(),
        what: "image input per camera (`sensor_msgs/msg/Image`: rgb8, bgr8, rgba8, bgra8, mono8)",
    }
    pointmaps_topic: String {
        name: "topics.pointmaps",
        kind: Topic,
        default: "{camera}/pointmaps".into(),
        what: "pointmaps input per camera (`hsfm_msgs/msg/PairPointmap`, pairs whose first view \
              is the camera)",
    }
    output_prefix: String {
        name: "topics.output_prefix",
        kind: Topic,
        default: output_defaults().topic_prefix.trim_start_matches('/').to_string(),
        what: "prefix of the hsfm output topics (`hsfm/cameras`, …)",
    }
    world_frame: String {
        name: "world_frame",
        kind: Frame,
        default: output_defaults().world_frame,
        what: "`frame_id` of every world-frame output",
    }
    body_model: String {
        name: "body_model",
        kind: String,
        default: String::new(),
        what: "SMPL-X-layout `.npz` body model",
        allowed_note: " (path)",
        default_note: "empty: the built-in open body",
    }
    mode: SolverMode {
        name: "solver.mode",
        kind: Choice("fast" => SolverMode::Fast, "reference" => SolverMode::Reference),
        default: SolverMode::Fast,
        what: "solver mode; the node refuses `reference` (exit 3): its Adam schedule takes \
              minutes per joint solve, far behind any camera rate; use `fast` live and `hsfm \
              replay --mode reference` offline",
    }
    retire_after: usize {
        name: "solver.retire_after",
        kind: Int(1..=1_000_000),
        default: sequence_defaults().retire_after,
        what: "a person unseen for this many solved timestamps is retired",
    }
    keypoints_iterations: usize {
        name: "solver.keypoints_iterations",
        kind: Int(1..=MAX_KEYPOINTS_ITERATIONS),
        default: sequence_defaults().keypoints_iterations,
        what: "LM iterations of a keypoints-only timestamp (4 bring the warm PA-MPJPE to the \
              cold solves' on rig4; `hsfm bench sequence --keypoints-iterations N` measures \
              others)",
    }
    /// `true` for `approximate`, `false` for `exact`.
    approximate: bool {
        name: "sync.policy",
        kind: Choice("exact" => false, "approximate" => true),
        default: false,
        what: "stamp matching across cameras",
    }
    slop_s: f64 {
        name: "sync.slop_s",
        kind: Double(>= 0.0),
        default: 0.005,
        what: "approximate policy: stamps this close join one frame",
    }
    camera_timeout_s: f64 {
        name: "sync.camera_timeout_s",
        kind: Double(> 0.0),
        default: sync_defaults().camera_timeout_ns as f64 * 1e-9,
        what: "a frame is solved this long after its first message even with cameras missing",
    }
    pointmap_timeout_s: f64 {
        name: "sync.pointmap_timeout_s",
        kind: Double(> 0.0),
        default: sync_defaults().pointmap_timeout_ns as f64 * 1e-9,
        what: "a pointmap group is used this long after its first pair even if incomplete",
    }
    pointmap_hold_s: f64 {
        name: "sync.pointmap_hold_s",
        kind: Double(>= 0.0),
        default: sync_defaults().pointmap_hold_ns as f64 * 1e-9,
        what: "a frame whose keypoints are all in while its own stamp's pointmaps are still \
              arriving (pointmaps over iceoryx2, keypoints over DDS, sent together) waits this \
              long for the rest; then it is solved without them and they go to a later frame (0: \
              never wait)",
    }
    queue_size: usize {
        name: "sync.queue_size",
        kind: Int(1..=MAX_QUEUE_SIZE),
        default: sync_defaults().queue_size,
        what: "frames waiting at most; the oldest goes out early when full",
    }
    require_images: bool {
        name: "sync.require_images",
        kind: Bool,
        default: sync_defaults().require_images,
        what: "a frame also waits for every camera's image",
    }
    pointmap_transport: PointmapTransport {
        name: "pointmaps.transport",
        kind: Choice("dds" => PointmapTransport::Dds, "iceoryx2" => PointmapTransport::Iceoryx2),
        default: PointmapTransport::Dds,
        what: "how pointmaps arrive: DDS topics, or iceoryx2 shared memory (same host only; \
              `hsfm feed --transport iceoryx2`); with `iceoryx2` the node creates no DDS \
              subscription for them",
    }
    iceoryx2_pointmaps_service: String {
        name: "iceoryx2.pointmaps_service",
        kind: Service,
        default: "hsfm/{camera}/pointmaps".into(),
        what: "iceoryx2 service of each camera's pair pointmaps (used when `pointmaps.transport` \
              is `iceoryx2`)",
    }
    iceoryx2_images_service: String {
        name: "iceoryx2.images_service",
        kind: Service,
        default: "hsfm/{camera}/image".into(),
        what: "iceoryx2 service of each camera's images (used when `iceoryx2.images` is true)",
    }
    iceoryx2_images: bool {
        name: "iceoryx2.images",
        kind: Bool,
        default: true,
        what: "with `pointmaps.transport` = `iceoryx2`, images come over iceoryx2 too (no DDS \
              image subscription); false: images stay on DDS",
    }
    qos_inputs: QosChoice {
        name: "qos.inputs",
        kind: Choice("sensor_data" => QosChoice::SensorData, "reliable" => QosChoice::Reliable),
        default: QosChoice::SensorData,
        what: "QoS of the keypoints and image subscriptions",
    }
    qos_pointmaps: QosChoice {
        name: "qos.pointmaps",
        kind: Choice("sensor_data" => QosChoice::SensorData, "reliable" => QosChoice::Reliable),
        default: QosChoice::Reliable,
        what: "QoS of the pointmaps subscriptions",
    }
    qos_outputs: QosChoice {
        name: "qos.outputs",
        kind: Choice("reliable" => QosChoice::Reliable, "sensor_data" => QosChoice::SensorData),
        default: QosChoice::Reliable,
        what: "QoS of the output publishers (`hsfm/rig` is always reliable, transient local)",
    }
    publish_tf: bool {
        name: "publish.tf",
        kind: Bool,
        default: output_defaults().publish_tf,
        what: "publish `/tf`",
    }
    publish_cloud: bool {
        name: "publish.cloud",
        kind: Bool,
        default: output_defaults().publish_cloud,
        what: "publish `hsfm/points`",
    }
    publish_meshes: bool {
        name: "publish.meshes",
        kind: Bool,
        default: output_defaults().publish_meshes,
        what: "publish `hsfm/body_meshes`",
    }
    publish_init: bool {
        name: "publish.init",
        kind: Bool,
        default: false,
        what: "also publish each joint solve's world initialisation on `hsfm/init/rig` and \
              `hsfm/init/bodies`",
    }
    cloud_stride: usize {
        name: "cloud.stride",
        kind: Int(1..=4096),
        default: output_defaults().cloud_stride,
        what: "every this-many-th pointmap pixel and row goes into the cloud; a warm joint solve \
              holds its scene on every 2nd pixel and row when this is even, on every pixel when \
              it is odd (the cameras and bodies are the same either way)",
    }
    cloud_min_confidence: f64 {
        name: "cloud.min_confidence",
        kind: Double(>= 0.0),
        default: f64::from(output_defaults().cloud_min_confidence),
        what: "pixels below this DUSt3R confidence are left out of the cloud",
    }
    mesh_cell_m: f64 {
        name: "mesh.cell_m",
        kind: Double(>= 0.0),
        default: output_defaults().mesh_cell_m,
        what: "mesh decimation grid, metres; 0 keeps the full mesh",
    }
    max_message_bytes: usize {
        name: "limits.max_message_bytes",
        kind: Int(1..=MAX_MESSAGE_BYTES_LIMIT),
        default: crate::pipeline::DEFAULT_MAX_MESSAGE_BYTES,
        what: "an input message larger than this is refused before it is decoded, and a pointmap \
              (image) whose declared width × height would need more (32 (3) bytes per pixel) is \
              refused before anything of that size is allocated: drop reason `oversized` on \
              `/diagnostics`, naming the topic and the size against the limit",
        allowed_note: " (1 GiB)",
        default_note: " (64 MiB)",
    }
    max_cameras: usize {
        name: "limits.max_cameras",
        kind: Int(1..=MAX_CAMERAS_LIMIT),
        default: crate::pipeline::DEFAULT_MAX_CAMERAS,
        what: "a `cameras` list longer than this is refused at start-up, naming both numbers \
              (`hsfm replay --max-cameras` is the same cap for a bag's cameras)",
    }
    diagnostics_period_s: f64 {
        name: "diagnostics.period_s",
        kind: Double(> 0.0),
        default: 1.0,
        what: "`/diagnostics` is published this often besides once per solved frame, so a silent \
              camera or a dead feeder shows (WARN) when nothing is solved",
    }
    use_sim_time: bool {
        name: "use_sim_time",
        kind: Bool,
        default: false,
        what: "ROS 2's own; the node runs on the receive clock either way",
    }
}

/// Transport of pointmaps (and images) into the node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PointmapTransport {
    /// Over DDS, as ROS 2 messages on the pointmaps topics.
    Dds,
    /// Over iceoryx2 shared memory, same host only (`iceoryx2.*_service`).
    Iceoryx2,
}

/// A QoS choice of a stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QosChoice {
    /// rclcpp's sensor-data profile: best effort, keep last 5, volatile.
    SensorData,
    /// Reliable, keep last 10, volatile.
    Reliable,
}

/// Parameter names, what they accept (as in a refused value's message) and what they set.
pub fn parameter_docs() -> impl Iterator<Item = (&'static str, String, &'static str)> {
    SPECS.iter().map(|s| (s.name, s.kind.expected(), s.what))
}

/// The parameters table of `launch_configs/README.md` (Markdown, one row per parameter in
/// declaration order): name, what it accepts, its default, what it sets.
pub fn parameter_table() -> String {
    let mut out =
        String::from("| parameter | type, allowed | default | what |\n|---|---|---|---|\n");
    for (name, default) in NodeParams::default().values() {
        let Some(spec) = SPECS.iter().find(|s| s.name == name) else {
            continue;
        };
        let shown = doc_value(&default);
        let default = match spec.default_note {
            Some(note) if shown.is_empty() => note.to_string(),
            Some(note) => format!("{shown}{note}"),
            None => shown,
        };
        out += &format!(
            "| `{name}` | {}{} | {default} | {} |\n",
            spec.kind.doc(),
            spec.allowed_note,
            spec.what
        );
    }
    out
}

/// A default in the docs table: strings in backticks, an empty string or list as nothing.
fn doc_value(v: &ParamValue) -> String {
    fn list<T: std::fmt::Debug>(xs: &[T]) -> String {
        let items: Vec<String> = xs.iter().map(|x| format!("{x:?}")).collect();
        format!("`[{}]`", items.join(", "))
    }
    match v {
        ParamValue::Bool(b) => b.to_string(),
        ParamValue::Integer(i) => i.to_string(),
        ParamValue::Double(d) => format!("{d:?}"),
        ParamValue::String(s) if s.is_empty() => String::new(),
        ParamValue::String(s) => format!("`{s}`"),
        ParamValue::StringArray(xs) if xs.is_empty() => String::new(),
        ParamValue::StringArray(xs) => format!("`[{}]`", xs.join(", ")),
        ParamValue::BoolArray(xs) => list(xs),
        ParamValue::IntegerArray(xs) => list(xs),
        ParamValue::DoubleArray(xs) => list(xs),
    }
}

fn known_names() -> String {
    SPECS.iter().map(|s| s.name).collect::<Vec<_>>().join(", ")
}

impl NodeParams {
    /// Defaults, then every assignment in order.
    pub fn from_assignments(assignments: &[Assignment]) -> Result<Self, ParamError> {
        let mut p = NodeParams::default();
        for a in assignments {
            p.set(&a.name, &a.value, &a.origin, a.strict)?;
        }
        Ok(p)
    }

    /// Defaults, then `NAME:=VALUE` pairs (a test helper and for `-p`-only use).
    pub fn from_pairs(pairs: &[(&str, ParamValue)]) -> Result<Self, ParamError> {
        let mut p = NodeParams::default();
        for (n, v) in pairs {
            p.set(n, v, "parameters", true)?;
        }
        Ok(p)
    }

    /// Sets one parameter from a value, checking its type and range. Unknown names are errors
    /// when `strict`, else ignored.
    pub fn set(
        &mut self,
        name: &str,
        value: &ParamValue,
        origin: &str,
        strict: bool,
    ) -> Result<(), ParamError> {
        let Some((kind, accepted)) = self.assign(name, value) else {
            if strict {
                return Err(ParamError::Unknown {
                    origin: origin.to_string(),
                    name: name.to_string(),
                    known: known_names(),
                });
            }
            return Ok(());
        };
        accepted.map_err(|reject| ParamError::Invalid {
            origin: origin.to_string(),
            name: name.to_string(),
            value: value.to_string(),
            expected: match reject {
                Reject::Value => kind.expected(),
                Reject::TooLarge => format!(
                    "{} (this one does not fit in a 64-bit ROS 2 integer)",
                    kind.expected()
                ),
            },
        })
    }

    /// Checks what needs every parameter at once: the node needs cameras.
    pub fn validate_for_node(&self) -> Result<(), ParamError> {
        if self.cameras.len() > self.max_cameras {
            return Err(ParamError::Invalid {
                origin: "parameters".into(),
                name: "cameras".into(),
                value: format!("a list of {} cameras", self.cameras.len()),
                expected: format!(
                    "at most limits.max_cameras = {} cameras (raise limits.max_cameras, up to \
                     {MAX_CAMERAS_LIMIT}, for a larger rig)",
                    self.max_cameras
                ),
            });
        }
        if self.cameras.is_empty() {
            return Err(ParamError::Invalid {
                origin: "parameters".into(),
                name: "cameras".into(),
                value: ParamValue::StringArray(Vec::new()).to_string(),
                expected: Kind::Cameras.expected()
                    + " (set it in a parameter file or with \
                                                      -p cameras:=[cam0,cam1,cam2,cam3])",
            });
        }
        Ok(())
    }

    /// The iceoryx2 service of camera `camera` from a service template.
    pub fn service_for(template: &str, camera: &str) -> String {
        template.replace("{camera}", camera)
    }

    /// The synchroniser's settings.
    pub fn sync_config(&self) -> SyncConfig {
        let ns = |s: f64| (s * 1e9).round().min(i64::MAX as f64) as i64;
        SyncConfig {
            cameras: self.cameras.clone(),
            policy: if self.approximate {
                SyncPolicy::Approximate {
                    slop_ns: ns(self.slop_s),
                }
            } else {
                SyncPolicy::Exact
            },
            camera_timeout_ns: ns(self.camera_timeout_s),
            pointmap_timeout_ns: ns(self.pointmap_timeout_s),
            pointmap_hold_ns: ns(self.pointmap_hold_s),
            queue_size: self.queue_size,
            require_images: self.require_images,
        }
    }

    /// The sequence solver's settings.
    pub fn sequence_options(&self) -> SequenceOptions {
        SequenceOptions {
            retire_after: self.retire_after,
            keypoints_iterations: self.keypoints_iterations,
            cold: ColdOptions {
                mode: self.mode,
                ..ColdOptions::default()
            },
            ..SequenceOptions::default()
        }
    }

    /// The output builders' settings.
    pub fn output_config(&self) -> OutputConfig {
        OutputConfig {
            world_frame: self.world_frame.clone(),
            topic_prefix: format!("/{}", self.output_prefix.trim_matches('/')),
            mode: match self.mode {
                SolverMode::Fast => "fast".into(),
                SolverMode::Reference => "reference".into(),
            },
            publish_tf: self.publish_tf,
            publish_cloud: self.publish_cloud,
            publish_meshes: self.publish_meshes,
            publish_init: self.publish_init,
            cloud_stride: self.cloud_stride,
            cloud_min_confidence: self.cloud_min_confidence as f32,
            mesh_cell_m: self.mesh_cell_m,
        }
    }

    /// A camera's input topic from a template (before namespace resolution and remaps).
    pub fn input_topic(template: &str, camera_id: &str) -> String {
        template.replace("{camera}", camera_id)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::node::params::parse_params_yaml;

    #[test]
    fn bad_values_name_the_parameter_value_and_what_is_allowed() {
        let cases: &[(&str, ParamValue, &[&str])] = &[
            (
                "sync.policy",
                ParamValue::String("fuzzy".into()),
                &["sync.policy", "fuzzy", "exact, approximate"],
            ),
            (
                "cloud.stride",
                ParamValue::String("two".into()),
                &["cloud.stride", "two", "(string)", "integer in 1..=4096"],
            ),
            (
                "cloud.stride",
                ParamValue::Integer(0),
                &["cloud.stride", "0 (integer)", "in 1..=4096"],
            ),
            (
                "sync.camera_timeout_s",
                ParamValue::Double(0.0),
                &["camera_timeout_s", "> 0"],
            ),
            (
                "sync.slop_s",
                ParamValue::Double(f64::NAN),
                &["slop_s", "finite"],
            ),
            (
                "publish.tf",
                ParamValue::Integer(1),
                &["publish.tf", "bool"],
            ),
            (
                "cameras",
                ParamValue::String("cam0".into()),
                &["cameras", "string array"],
            ),
            (
                "cameras",
                ParamValue::StringArray(vec!["a".into(), "a".into()]),
                &["cameras", "distinct"],
            ),
            (
                "cameras",
                ParamValue::StringArray(vec!["bad id".into()]),
                &["cameras", "bad id"],
            ),
            (
                "topics.keypoints",
                ParamValue::String("a//b".into()),
                &["topics.keypoints", "topic name"],
            ),
            (
                "qos.inputs",
                ParamValue::String("fast".into()),
                &["qos.inputs", "sensor_data, reliable"],
            ),
            (
                "pointmaps.transport",
                ParamValue::String("zenoh".into()),
                &["dds, iceoryx2"],
            ),
            (
                "iceoryx2.pointmaps_service",
                ParamValue::String("hsfm/pointmaps".into()),
                &["iceoryx2.pointmaps_service", "{camera}"],
            ),
            (
                "iceoryx2.images_service",
                ParamValue::String("hsfm//{camera} x".into()),
                &["iceoryx2.images_service", "iceoryx2 service name"],
            ),
            (
                "iceoryx2.images",
                ParamValue::String("maybe".into()),
                &["iceoryx2.images", "bool"],
            ),
            (
                "solver.mode",
                ParamValue::Bool(true),
                &["solver.mode", "true (bool)", "fast, reference"],
            ),
        ];
        for (name, value, needles) in cases {
            let e = NodeParams::from_pairs(&[(name, value.clone())]).expect_err(name);
            let msg = e.to_string();
            for n in *needles {
                assert!(msg.contains(n), "{name}: `{msg}` lacks `{n}`");
            }
        }
        let e = NodeParams::from_pairs(&[("sync.slop", ParamValue::Double(0.1))]).unwrap_err();
        assert!(matches!(e, ParamError::Unknown { .. }));
        assert!(
            e.to_string().contains("sync.slop_s"),
            "lists the known names: {e}"
        );
        // Unknown names in a wildcard section belong to other nodes.
        let t = "/**:\n  ros__parameters:\n    other_nodes_param: 1\n";
        NodeParams::from_assignments(&parse_params_yaml(t, "t", "/hsfm").unwrap()).unwrap();
        let t = "hsfm:\n  ros__parameters:\n    other_nodes_param: 1\n";
        let e =
            NodeParams::from_assignments(&parse_params_yaml(t, "t", "/hsfm").unwrap()).unwrap_err();
        assert!(
            e.to_string().contains("parameter file t (section /hsfm)"),
            "{e}"
        );
    }

    #[test]
    fn lenient_spellings_and_types() {
        let p = NodeParams::from_pairs(&[
            ("sync.slop_s", ParamValue::Integer(0)),
            ("publish.meshes", ParamValue::String("off".into())),
            ("publish.cloud", ParamValue::String("yes".into())),
        ])
        .unwrap();
        assert_eq!(p.slop_s, 0.0);
        assert!(!p.publish_meshes);
        assert!(p.publish_cloud);
    }

    #[test]
    fn defaults_map_onto_the_pipeline_defaults() {
        let p = NodeParams::default();
        assert_eq!(p.sync_config(), SyncConfig::new(Vec::new()));
        // The live node leaves the world initialisation's topics off (replay records them).
        assert_eq!(
            p.output_config(),
            OutputConfig {
                publish_init: false,
                ..OutputConfig::default()
            }
        );
        let seq = p.sequence_options();
        let d = SequenceOptions::default();
        assert_eq!(
            (seq.retire_after, seq.keypoints_iterations),
            (d.retire_after, d.keypoints_iterations)
        );
        assert!(p.validate_for_node().is_err(), "the node needs cameras");
        // Every declared value reads back into the same parameters.
        let mut q =
            NodeParams::from_pairs(&[("cameras", ParamValue::StringArray(vec!["cam0".into()]))])
                .unwrap();
        q.validate_for_node().unwrap();
        let vals = q.values();
        assert_eq!(vals.len(), SPECS.len());
        let pairs: Vec<(&str, ParamValue)> = vals.iter().map(|(n, v)| (*n, v.clone())).collect();
        assert_eq!(NodeParams::from_pairs(&pairs).unwrap(), q);
        q.mesh_cell_m = 0.5;
        assert_eq!(q.output_config().mesh_cell_m, 0.5);
        assert_eq!(
            NodeParams::input_topic(&q.keypoints_topic, "cam0"),
            "cam0/keypoints"
        );
    }

    #[test]
    fn every_parameter_is_declared_under_its_own_name() {
        let mut names: Vec<&str> = SPECS.iter().map(|s| s.name).collect();
        names.sort_unstable();
        let before = names.len();
        names.dedup();
        assert_eq!(names.len(), before, "a name declared twice");
        // Each name sets its own parameter: a value one kind accepts changes that one only.
        for spec in SPECS {
            let mut p = NodeParams::default();
            let (kind, _) = p
                .assign(spec.name, &ParamValue::Bool(true))
                .unwrap_or_else(|| panic!("{} is not assignable", spec.name));
            assert_eq!(kind.expected(), spec.kind.expected(), "{}", spec.name);
        }
    }
}
