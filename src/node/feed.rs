//! `hsfm feed IN.mcap --transport dds|iceoryx2`: plays a bag's input topics
//! (`/<cam>/keypoints`, `/<cam>/image`, `/<cam>/pointmaps`) live, in log-time order and paced
//! by log time ([`crate::bag::LogTimeOrder`]), for tests and demonstrations. Other topics
//! (ground truth, outputs) are not played.
//!
//! Over DDS it publishes each message's recorded CDR bytes unchanged (re-encoded little-endian
//! when the bag holds big-endian CDR), on the bag's topic names, with the node's default input
//! QoS: sensor data for keypoints and images, reliable for pointmaps. With
//! [`FeedOptions::iceoryx2`] set, pointmaps (and images, when configured) go to the iceoryx2
//! services of [`crate::shm`] instead (decoded from the bag and written in the shared-memory
//! layout), keypoints stay on DDS. Before the first message it waits (up to `wait_s`) until
//! every input topic and service has a subscriber, so a node started just before gets the
//! first frame's pointmaps too.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

use ros2_client::{NodeName, NodeOptions, Publisher};
use serde::Serialize;

use super::params::{NodeParams, QosChoice};
use super::raw::RawCdr;
use super::{
    context, install_signal_handlers, qos_profile, raw_publisher, ros_err, spawn_spinner,
    stop_requested, NodeError,
};
use crate::bag::{BagMessage, BagReader, LogTimeOrder};
use crate::msgs::hsfm_msgs::{HumanObservations, PairPointmap};
use crate::msgs::sensor_msgs::Image;
use crate::msgs::{self, RosMessage};
use crate::pipeline::InputTopic;
use crate::shm::{ShmKind, ShmPublisher};

/// Where `hsfm feed --transport iceoryx2` sends pointmaps and images (the node's
/// `iceoryx2.*` parameters).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Iceoryx2Feed {
    /// Service name template of each camera's pair pointmaps, `{camera}` = the camera id.
    pub pointmaps_service: String,
    /// Service name template of each camera's images, `{camera}` = the camera id.
    pub images_service: String,
    /// Images over iceoryx2 too (else DDS).
    pub images: bool,
}

impl Default for Iceoryx2Feed {
    fn default() -> Self {
        let p = NodeParams::default();
        Self {
            pointmaps_service: p.iceoryx2_pointmaps_service,
            images_service: p.iceoryx2_images_service,
            images: p.iceoryx2_images,
        }
    }
}

/// Feeder settings.
#[derive(Debug, Clone)]
pub struct FeedOptions {
    /// Playback speed relative to the recording (> 0).
    pub rate: f64,
    /// Wait up to this long for subscribers before playing, seconds.
    pub wait_s: f64,
    /// QoS of keypoints and images (the node's `qos.inputs`).
    pub qos_inputs: QosChoice,
    /// QoS of the pointmaps (the node's `qos.pointmaps`).
    pub qos_pointmaps: QosChoice,
    /// Name of the feeder's node.
    pub node_name: String,
    /// `Some`: pointmaps (and images, when configured) over iceoryx2, keypoints over DDS.
    pub iceoryx2: Option<Iceoryx2Feed>,
    /// DDS pacing, bytes per second: after a message of n bytes the next waits n / this many
    /// seconds from the send (0 or less: unpaced). RustDDS sends a reliable message's
    /// fragments as fast as it can; a frame's twelve 4.7 MB pairs sent back to back overflow a
    /// loopback receiver's socket buffer, and fragments repaired after the node's 3 s
    /// pointmap lifespan lose the pair.
    pub dds_bytes_per_s: f64,
}

impl Default for FeedOptions {
    fn default() -> Self {
        Self {
            rate: 1.0,
            wait_s: 5.0,
            qos_inputs: QosChoice::SensorData,
            qos_pointmaps: QosChoice::Reliable,
            node_name: "hsfm_feed".into(),
            iceoryx2: None,
            dds_bytes_per_s: 400e6,
        }
    }
}

/// What a feed did.
#[derive(Debug, Clone, Default, Serialize)]
pub struct FeedSummary {
    /// The bag played.
    pub input: String,
    /// Messages published per topic.
    pub published: BTreeMap<String, u64>,
    /// Messages that could not be published (or re-encoded), per topic.
    pub failed: BTreeMap<String, u64>,
    /// Damage met in the bag: the first [`crate::bag::MAX_LISTED_DAMAGE`] reports.
    pub input_damage: Vec<String>,
    /// Damage reports met in all (listed or not).
    pub input_damage_count: u64,
    /// Topics (and iceoryx2 services) that had no subscriber when playback started.
    pub unmatched_topics: Vec<String>,
    /// The iceoryx2 services played into, `topic -> service`.
    pub iceoryx2_services: BTreeMap<String, String>,
    /// Time spent waiting for subscribers before playing, seconds.
    pub waited_s: f64,
    /// Wall-clock time of the playback, seconds.
    pub played_s: f64,
    /// Stopped by SIGINT / SIGTERM before the end of the bag.
    pub interrupted: bool,
    /// Messages the file holds after a message logged later, played in log-time order.
    pub reordered: u64,
    /// Messages the file holds more than the reorder window (1 s of bag time) after a message
    /// logged later: played when read, out of log-time order.
    pub late: u64,
}

impl std::fmt::Display for FeedSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let total: u64 = self.published.values().sum();
        let failed: u64 = self.failed.values().sum();
        writeln!(
            f,
            "fed {}: {total} messages on {} topics in {:.2} s (waited {:.2} s for subscribers), \
             {failed} failed{}",
            self.input,
            self.published.len(),
            self.played_s,
            self.waited_s,
            if self.interrupted {
                ", interrupted"
            } else {
                ""
            }
        )?;
        for (topic, service) in &self.iceoryx2_services {
            writeln!(f, "iceoryx2  {topic} -> service {service}")?;
        }
        if !self.unmatched_topics.is_empty() {
            writeln!(f, "no subscriber: {}", self.unmatched_topics.join(", "))?;
        }
        if let Some(order) = crate::bag::reorder_summary(self.reordered, self.late) {
            writeln!(f, "order     {order}")?;
        }
        for d in &self.input_damage {
            writeln!(f, "damage    {d}")?;
        }
        let unlisted = self
            .input_damage_count
            .saturating_sub(self.input_damage.len() as u64);
        if unlisted > 0 {
            writeln!(
                f,
                "damage    and {unlisted} more damage reports (not listed)"
            )?;
        }
        Ok(())
    }
}

/// A byte-rate limit on DDS sends: after a message of n bytes, the next one waits until n /
/// rate has passed since the send returned. Counted from the return, not the start: RustDDS
/// takes about as long to hand a 4.7 MB message to its sending thread as the rate allows, so
/// a limit counted from the start would not spread a burst. Messages that are not due yet
/// anyway do not wait.
struct DdsPace {
    bytes_per_s: f64,
    /// When the last message sent has had its time.
    free_at: Option<Instant>,
}

impl DdsPace {
    fn new(bytes_per_s: f64) -> Self {
        Self {
            bytes_per_s,
            free_at: None,
        }
    }

    fn on(&self) -> bool {
        self.bytes_per_s > 0.0 && self.bytes_per_s.is_finite()
    }

    /// Waits until the last message has had its time (or `stop` says the feed is stopping).
    fn wait(&self, stop: impl Fn() -> bool) {
        let Some(free_at) = self.free_at.filter(|_| self.on()) else {
            return;
        };
        while let Some(left) = free_at.checked_duration_since(Instant::now()) {
            if left.is_zero() || stop() {
                break;
            }
            std::thread::sleep(left.min(Duration::from_millis(50)));
        }
    }

    /// A message of `bytes` was just sent.
    fn sent(&mut self, bytes: usize) {
        if self.on() {
            self.free_at =
                Some(Instant::now() + Duration::from_secs_f64(bytes as f64 / self.bytes_per_s));
        }
    }
}

/// The CDR body of a bag message, re-encoded little-endian if it was not.
fn body(msg: &BagMessage, topic: &InputTopic) -> Result<RawCdr, String> {
    if let Some(raw) = RawCdr::from_message(&msg.data) {
        return Ok(raw);
    }
    let bytes = match topic {
        InputTopic::Keypoints { .. } => msg
            .decode::<HumanObservations>()
            .and_then(|m| msgs::encode(&m)),
        InputTopic::Image { .. } => msg.decode::<Image>().and_then(|m| msgs::encode(&m)),
        InputTopic::Pointmaps { .. } => msg.decode::<PairPointmap>().and_then(|m| msgs::encode(&m)),
    }
    .map_err(|e| e.to_string())?;
    RawCdr::from_message(&bytes).ok_or_else(|| "re-encoding failed".to_string())
}

fn type_of(topic: &InputTopic) -> &'static str {
    match topic {
        InputTopic::Keypoints { .. } => HumanObservations::TYPE_NAME,
        InputTopic::Image { .. } => Image::TYPE_NAME,
        InputTopic::Pointmaps { .. } => PairPointmap::TYPE_NAME,
    }
}

/// The iceoryx2 service of a bag topic, when it goes over iceoryx2.
fn shm_route(topic: &InputTopic, ice: Option<&Iceoryx2Feed>) -> Option<(String, ShmKind)> {
    let ice = ice?;
    match topic {
        InputTopic::Pointmaps { camera_id } => Some((
            NodeParams::service_for(&ice.pointmaps_service, camera_id),
            ShmKind::Pointmap,
        )),
        InputTopic::Image { camera_id } if ice.images => Some((
            NodeParams::service_for(&ice.images_service, camera_id),
            ShmKind::Image,
        )),
        _ => None,
    }
}

/// Publishes one bag message on an iceoryx2 service.
fn publish_shm(p: &ShmPublisher, msg: &BagMessage, topic: &InputTopic) -> Result<(), String> {
    match topic {
        InputTopic::Pointmaps { .. } => {
            let m = msg.decode::<PairPointmap>().map_err(|e| e.to_string())?;
            p.publish_pointmap(&m).map_err(|e| e.to_string())?;
        }
        InputTopic::Image { camera_id } => {
            let m = msg.decode::<Image>().map_err(|e| e.to_string())?;
            p.publish_image(camera_id, &m).map_err(|e| e.to_string())?;
        }
        InputTopic::Keypoints { .. } => return Err("keypoints go over DDS".into()),
    }
    Ok(())
}

/// Plays `input`'s input topics over DDS (and iceoryx2 with [`FeedOptions::iceoryx2`]).
pub fn feed(input: &Path, options: &FeedOptions) -> Result<FeedSummary, NodeError> {
    if !(options.rate > 0.0 && options.rate.is_finite()) {
        return Err(NodeError::Params(super::params::ParamError::Usage(
            format!("--rate {}: expected a positive number", options.rate),
        )));
    }
    install_signal_handlers()?;
    let mut reader = BagReader::open(input)?;
    reader.preload_summary();
    let context = context()?;
    let mut node = context
        .new_node(
            NodeName::new("/", &options.node_name)
                .map_err(|e| ros_err(&format!("node name {}", options.node_name), e))?,
            NodeOptions::new().enable_rosout(false),
        )
        .map_err(|e| ros_err("feeder node", e))?;
    let ice = options.iceoryx2.as_ref();
    let shm_node = match ice {
        Some(_) => Some(crate::shm::transport::node()?),
        None => None,
    };
    let mut shm_publishers: BTreeMap<String, ShmPublisher> = BTreeMap::new();
    let mut publishers: BTreeMap<String, Publisher<RawCdr>> = BTreeMap::new();
    let create = |node: &mut ros2_client::Node,
                  publishers: &mut BTreeMap<String, Publisher<RawCdr>>,
                  shm_publishers: &mut BTreeMap<String, ShmPublisher>,
                  topic: &str,
                  kind: &InputTopic|
     -> Result<(), NodeError> {
        if publishers.contains_key(topic) || shm_publishers.contains_key(topic) {
            return Ok(());
        }
        if let (Some((service, shm_kind)), Some(shm_node)) = (shm_route(kind, ice), &shm_node) {
            let p = ShmPublisher::new(shm_node, &service, shm_kind)?;
            shm_publishers.insert(topic.to_string(), p);
            return Ok(());
        }
        let qos = match kind {
            InputTopic::Pointmaps { .. } => qos_profile(options.qos_pointmaps, 10),
            _ => qos_profile(options.qos_inputs, 10),
        };
        let p = raw_publisher(node, topic, type_of(kind), &qos)?;
        publishers.insert(topic.to_string(), p);
        Ok(())
    };
    let known: Vec<(String, InputTopic)> = reader
        .channels()
        .filter_map(|c| InputTopic::parse(&c.topic).map(|k| (c.topic.clone(), k)))
        .collect();
    for (topic, kind) in &known {
        create(&mut node, &mut publishers, &mut shm_publishers, topic, kind)?;
    }
    let spinner = spawn_spinner(&mut node)?;
    let mut summary = FeedSummary {
        input: input.display().to_string(),
        ..FeedSummary::default()
    };

    // Wait for a subscriber on every topic (or the deadline), then let the other side's
    // readers match our writers too.
    let started = Instant::now();
    let deadline = Duration::from_secs_f64(options.wait_s.max(0.0));
    let unmatched = |node: &ros2_client::Node,
                     publishers: &BTreeMap<String, Publisher<RawCdr>>,
                     shm_publishers: &BTreeMap<String, ShmPublisher>| {
        let mut v: Vec<String> = publishers
            .iter()
            .filter(|(_, p)| p.get_subscription_count(node) == 0)
            .map(|(t, _)| t.clone())
            .collect();
        v.extend(
            shm_publishers
                .iter()
                .filter(|(_, p)| p.subscribers() == 0)
                .map(|(t, p)| format!("{t} (iceoryx2 service {})", p.service())),
        );
        v
    };
    while started.elapsed() < deadline && !stop_requested() {
        if unmatched(&node, &publishers, &shm_publishers).is_empty() {
            std::thread::sleep(Duration::from_millis(300));
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    summary.unmatched_topics = unmatched(&node, &publishers, &shm_publishers);
    summary.iceoryx2_services = shm_publishers
        .iter()
        .map(|(t, p)| (t.clone(), p.service().to_string()))
        .collect();
    summary.waited_s = started.elapsed().as_secs_f64();

    // Sent in log-time order (as `ros2 bag play`), paced by log time.
    let mut messages = LogTimeOrder::new(reader);
    let mut pace = DdsPace::new(options.dds_bytes_per_s);
    let play_start = Instant::now();
    let mut first_log: Option<u64> = None;
    for item in &mut messages {
        if stop_requested() {
            summary.interrupted = true;
            break;
        }
        let msg = match item {
            Ok(m) => m,
            Err(e) => {
                crate::bag::note_damage(
                    &mut summary.input_damage,
                    &mut summary.input_damage_count,
                    &e,
                );
                continue;
            }
        };
        let topic = msg.topic().to_string();
        let Some(kind) = InputTopic::parse(&topic) else {
            continue;
        };
        if msg.schema_name() != type_of(&kind) {
            *summary.failed.entry(topic).or_default() += 1;
            continue;
        }
        let first = *first_log.get_or_insert(msg.log_time);
        let due = Duration::from_secs_f64(
            msg.log_time.saturating_sub(first) as f64 * 1e-9 / options.rate,
        );
        while let Some(wait) = due.checked_sub(play_start.elapsed()) {
            if stop_requested() {
                break;
            }
            std::thread::sleep(wait.min(Duration::from_millis(50)));
        }
        create(
            &mut node,
            &mut publishers,
            &mut shm_publishers,
            &topic,
            &kind,
        )?;
        let sent = match shm_publishers.get(&topic) {
            Some(p) => publish_shm(p, &msg, &kind),
            None => body(&msg, &kind).and_then(|raw| match publishers.get(&topic) {
                Some(p) => {
                    let bytes = raw.0.len();
                    pace.wait(stop_requested);
                    let sent = p.publish(raw).map_err(|e| format!("{e:?}"));
                    pace.sent(bytes);
                    sent
                }
                None => Err("no publisher".into()),
            }),
        };
        match sent {
            Ok(()) => *summary.published.entry(topic).or_default() += 1,
            Err(e) => {
                if !summary.failed.contains_key(&topic) {
                    eprintln!("hsfm feed: {topic}: {e}");
                }
                *summary.failed.entry(topic).or_default() += 1;
            }
        }
    }
    summary.played_s = play_start.elapsed().as_secs_f64();
    summary.reordered = messages.reordered();
    summary.late = messages.late();
    // Let reliable writers deliver what is still unacknowledged.
    std::thread::sleep(Duration::from_millis(500));
    node.stop_spinner();
    drop(publishers);
    drop(shm_publishers);
    drop(node);
    let _ = spinner.join();
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dds_pace_spreads_a_burst_at_its_rate_and_unpaced_does_not_wait() {
        // Three 1 MB messages at 100 MB/s: each after the first waits 10 ms from the send
        // before it.
        let mut pace = DdsPace::new(100e6);
        let t = Instant::now();
        for _ in 0..3 {
            pace.wait(|| false);
            pace.sent(1_000_000);
        }
        assert!(
            t.elapsed() >= Duration::from_millis(20),
            "{:?}",
            t.elapsed()
        );
        // A message after a pause longer than the last one's time does not wait.
        std::thread::sleep(Duration::from_millis(15));
        let t = Instant::now();
        pace.wait(|| false);
        assert!(t.elapsed() < Duration::from_millis(5), "{:?}", t.elapsed());
        let mut unpaced = DdsPace::new(0.0);
        let t = Instant::now();
        for _ in 0..100 {
            unpaced.wait(|| false);
            unpaced.sent(100_000_000);
        }
        assert!(t.elapsed() < Duration::from_millis(50), "{:?}", t.elapsed());
        // A stop request ends a wait at once.
        let mut slow = DdsPace::new(1.0);
        slow.sent(1_000_000);
        let t = Instant::now();
        slow.wait(|| true);
        assert!(t.elapsed() < Duration::from_millis(50));
    }
}
