//! The streaming bag writer.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;

use mcap::records::{MessageHeader, Metadata};

use super::qos::{bag_metadata_yaml, Qos, TopicSummary};
use super::BagError;
use crate::msgs::{self, RosMessage};

/// Options of [`BagWriter`].
#[derive(Debug, Clone)]
pub struct BagWriterOptions {
    /// Uncompressed chunk size in bytes at which a chunk is closed (a larger message gets a
    /// chunk of its own). Memory use is about one chunk.
    pub chunk_size: u64,
    /// zstd level (1 fast … 19 small).
    pub compression_level: u32,
    /// Written as `ros_distro` into the bag metadata.
    pub ros_distro: String,
}

impl Default for BagWriterOptions {
    fn default() -> Self {
        BagWriterOptions {
            chunk_size: 4 << 20,
            compression_level: 3,
            ros_distro: "kilted".into(),
        }
    }
}

struct Topic {
    channel_id: u16,
    type_name: String,
    qos: Qos,
    count: u64,
    sequence: u32,
}

/// Writes a rosbag2-compatible MCAP bag message by message (see [`crate::bag`] for what the
/// file holds). Call [`BagWriter::finish`] at the end: without it the file has no summary and no
/// rosbag2 metadata (readers see it as truncated after the last complete chunk).
pub struct BagWriter<W: Write + Seek = BufWriter<File>> {
    inner: Option<mcap::Writer<W>>,
    name: String,
    file_name: String,
    ros_distro: String,
    schemas: HashMap<String, u16>,
    topics: HashMap<String, Topic>,
    topic_order: Vec<String>,
    start_ns: u64,
    end_ns: u64,
}

impl BagWriter<BufWriter<File>> {
    /// Creates (or truncates) the bag file at `path`.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, BagError> {
        Self::create_with(path, BagWriterOptions::default())
    }

    /// [`BagWriter::create`] with options.
    pub fn create_with(
        path: impl AsRef<Path>,
        options: BagWriterOptions,
    ) -> Result<Self, BagError> {
        let path = path.as_ref();
        let file = File::create(path).map_err(|source| BagError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let file_name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "bag.mcap".into());
        Self::with_options(
            BufWriter::with_capacity(1 << 20, file),
            &path.display().to_string(),
            &file_name,
            options,
        )
    }
}

impl<W: Write + Seek> BagWriter<W> {
    /// A writer on any seekable sink; `name` names it in errors, `file_name` is recorded in the
    /// bag metadata.
    pub fn with_options(
        w: W,
        name: &str,
        file_name: &str,
        options: BagWriterOptions,
    ) -> Result<Self, BagError> {
        let inner = mcap::WriteOptions::new()
            .profile("ros2")
            .library(format!("hsfm-{}", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(options.compression_level)
            .chunk_size(Some(options.chunk_size))
            .create(w)
            .map_err(|source| BagError::Mcap {
                path: name.to_string(),
                source,
            })?;
        Ok(BagWriter {
            inner: Some(inner),
            name: name.to_string(),
            file_name: file_name.to_string(),
            ros_distro: options.ros_distro,
            schemas: HashMap::new(),
            topics: HashMap::new(),
            topic_order: Vec::new(),
            start_ns: u64::MAX,
            end_ns: 0,
        })
    }

    fn mcap_err(&self, source: mcap::McapError) -> BagError {
        BagError::Mcap {
            path: self.name.clone(),
            source,
        }
    }

    fn writer(&mut self) -> Result<&mut mcap::Writer<W>, BagError> {
        self.inner.as_mut().ok_or_else(|| BagError::Mcap {
            path: self.name.clone(),
            source: mcap::McapError::UnexpectedEof,
        })
    }

    /// Adds `topic` carrying `type_name` (`pkg/msg/Type`) with the given `ros2msg` schema text
    /// and QoS. Adding a topic again with the same type is a no-op; with another type an error.
    pub fn add_topic(
        &mut self,
        topic: &str,
        type_name: &str,
        schema_text: &str,
        qos: Qos,
    ) -> Result<(), BagError> {
        if let Some(t) = self.topics.get(topic) {
            if t.type_name == type_name {
                return Ok(());
            }
            return Err(BagError::TopicTypeConflict {
                topic: topic.to_string(),
                existing: t.type_name.clone(),
                new: type_name.to_string(),
            });
        }
        let schema_id = match self.schemas.get(type_name) {
            Some(&id) => id,
            None => {
                let r = self
                    .writer()?
                    .add_schema(type_name, "ros2msg", schema_text.as_bytes());
                let id = r.map_err(|e| self.mcap_err(e))?;
                self.schemas.insert(type_name.to_string(), id);
                id
            }
        };
        let metadata = BTreeMap::from([(
            "offered_qos_profiles".to_string(),
            qos.offered_qos_profiles_yaml(),
        )]);
        let r = self
            .writer()?
            .add_channel(schema_id, topic, "cdr", &metadata);
        let channel_id = r.map_err(|e| self.mcap_err(e))?;
        self.topics.insert(
            topic.to_string(),
            Topic {
                channel_id,
                type_name: type_name.to_string(),
                qos,
                count: 0,
                sequence: 0,
            },
        );
        self.topic_order.push(topic.to_string());
        Ok(())
    }

    /// Adds `topic` for messages of type `T` with the given QoS (see [`BagWriter::add_topic`]).
    pub fn add_typed_topic<T: RosMessage>(
        &mut self,
        topic: &str,
        qos: Qos,
    ) -> Result<(), BagError> {
        self.add_topic(topic, T::TYPE_NAME, T::schema_text()?, qos)
    }

    /// Encodes and writes one message; the topic is added with the default QoS on first use.
    /// Times in nanoseconds since the epoch: `log_time` = receive time, `publish_time` = send
    /// time.
    pub fn write<T: RosMessage>(
        &mut self,
        topic: &str,
        msg: &T,
        log_time: u64,
        publish_time: u64,
    ) -> Result<(), BagError> {
        if !self.topics.contains_key(topic) {
            self.add_typed_topic::<T>(topic, Qos::default())?;
        }
        let data = msgs::encode(msg)?;
        self.write_cdr(topic, T::TYPE_NAME, &data, log_time, publish_time)
    }

    /// Writes one already-encoded CDR message (encapsulation header included) on an added topic,
    /// whose type must be `type_name`.
    pub fn write_cdr(
        &mut self,
        topic: &str,
        type_name: &str,
        cdr: &[u8],
        log_time: u64,
        publish_time: u64,
    ) -> Result<(), BagError> {
        let t = self
            .topics
            .get_mut(topic)
            .ok_or_else(|| BagError::UnknownTopic(topic.to_string()))?;
        if t.type_name != type_name {
            return Err(BagError::TopicTypeConflict {
                topic: topic.to_string(),
                existing: t.type_name.clone(),
                new: type_name.to_string(),
            });
        }
        let header = MessageHeader {
            channel_id: t.channel_id,
            sequence: t.sequence,
            log_time,
            publish_time,
        };
        t.sequence = t.sequence.wrapping_add(1);
        t.count += 1;
        self.start_ns = self.start_ns.min(log_time);
        self.end_ns = self.end_ns.max(log_time);
        let r = self.writer()?.write_to_known_channel(&header, cdr);
        r.map_err(|e| self.mcap_err(e))
    }

    /// Messages written so far.
    pub fn message_count(&self) -> u64 {
        self.topics.values().map(|t| t.count).sum()
    }

    /// Writes the `rosbag2` metadata record and the summary, flushes, and returns the sink.
    pub fn finish(mut self) -> Result<W, BagError> {
        let start = if self.start_ns == u64::MAX {
            0
        } else {
            self.start_ns
        };
        let duration = self.end_ns.saturating_sub(start);
        let topics: Vec<TopicSummary<'_>> = self
            .topic_order
            .iter()
            .filter_map(|name| {
                self.topics.get(name).map(|t| TopicSummary {
                    name,
                    type_name: &t.type_name,
                    qos: t.qos,
                    message_count: t.count,
                })
            })
            .collect();
        let yaml = bag_metadata_yaml(&self.file_name, start, duration, &topics, &self.ros_distro);
        let metadata = Metadata {
            name: "rosbag2".into(),
            metadata: BTreeMap::from([
                ("serialized_metadata".to_string(), yaml),
                ("ROS_DISTRO".to_string(), self.ros_distro.clone()),
            ]),
        };
        let mut inner = self.inner.take().ok_or_else(|| BagError::Mcap {
            path: self.name.clone(),
            source: mcap::McapError::UnexpectedEof,
        })?;
        inner
            .write_metadata(&metadata)
            .map_err(|e| self.mcap_err(e))?;
        inner.finish().map_err(|e| self.mcap_err(e))?;
        let mut w = inner.into_inner();
        w.flush().map_err(|source| BagError::Io {
            path: self.name.clone(),
            source,
        })?;
        Ok(w)
    }
}
