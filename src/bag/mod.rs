//! rosbag2-compatible MCAP bags (DESIGN §4): a streaming [`BagWriter`] and a streaming
//! [`BagReader`], both in memory bounded by one chunk, whatever the bag's length.
//!
//! What a written bag holds, as rosbag2's MCAP storage plugin writes it: header profile `ros2`;
//! one schema per message type (encoding `ros2msg`, name `pkg/msg/Type`, data = the `.msg`
//! text with every nested definition); one channel per topic (message encoding `cdr`, metadata
//! `offered_qos_profiles` = the YAML list of QoS profiles rosbag2 writes); messages with
//! `log_time` = receive time and `publish_time` = send time in nanoseconds since the epoch;
//! zstd-compressed chunks with CRCs; a `rosbag2` metadata record whose `serialized_metadata` is
//! the bag's `metadata.yaml` content (version 9); the summary section (schemas, channels,
//! statistics, chunk and metadata indexes).
//!
//! The reader walks the file front to back (it never needs the summary) and yields messages in
//! file order; players wrap it in [`LogTimeOrder`] to get them in log-time order. Damage is
//! reported as an error naming the byte offset and the record, after every complete message
//! before it: a truncated file ends the stream with [`BagError::Truncated`]; a chunk whose CRC
//! or compression is broken yields [`BagError::Corrupt`] and reading goes on with the next
//! record.

mod order;
mod qos;
mod read;
mod write;

pub use order::{reorder_summary, LogTimeOrder, REORDER_MAX_BYTES, REORDER_WINDOW_NS};
pub use qos::{Durability, History, Qos, Reliability};
pub use read::{BagMessage, BagReader, ChannelInfo};
pub use write::{BagWriter, BagWriterOptions};

use crate::msgs::MsgError;

/// The MCAP magic that starts and ends every file.
pub const MCAP_MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Damage reports a summary lists (the first ones met); the rest are only counted, so a file
/// with millions of bad records still gives a short summary in bounded memory.
pub const MAX_LISTED_DAMAGE: usize = 8;

/// Counts one damage report and keeps it when fewer than [`MAX_LISTED_DAMAGE`] are listed.
pub fn note_damage(listed: &mut Vec<String>, count: &mut u64, e: &BagError) {
    *count += 1;
    if listed.len() < MAX_LISTED_DAMAGE {
        listed.push(e.to_string());
    }
}

/// What is wrong with a corrupt record ([`BagError::Corrupt`]); the library's error, when there
/// is one, is kept as the source.
#[derive(Debug, thiserror::Error)]
pub enum CorruptReason {
    /// Described in words (bad lengths, sizes, CRCs, references).
    #[error("{0}")]
    Text(String),
    /// The record does not parse.
    #[error("does not parse: {0}")]
    Parse(#[source] Box<mcap::McapError>),
    /// A chunk's header does not parse.
    #[error("its header does not parse: {0}")]
    ChunkHeader(#[source] Box<mcap::McapError>),
    /// A chunk's zstd data does not decompress.
    #[error("zstd decompression failed ({0}); its messages are skipped")]
    Zstd(#[source] std::io::Error),
    /// A record inside a chunk is corrupt.
    #[error("its {} at uncompressed byte {at} {reason}", opcode_name(*.op))]
    InChunk {
        /// The record's opcode.
        op: u8,
        /// Where it starts in the chunk's uncompressed data, bytes.
        at: usize,
        /// What is wrong with it.
        #[source]
        reason: Box<CorruptReason>,
    },
}

impl From<String> for CorruptReason {
    fn from(text: String) -> Self {
        Self::Text(text)
    }
}

impl From<&str> for CorruptReason {
    fn from(text: &str) -> Self {
        Self::Text(text.to_string())
    }
}

/// Errors of reading and writing bags.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// The file could not be opened, read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file does not start with the MCAP magic.
    #[error("{path}: not an MCAP file (the first 8 bytes are {found:02x?}, not the MCAP magic)")]
    NotMcap {
        /// The file.
        path: String,
        /// The file's first bytes (at most 8).
        found: Vec<u8>,
    },
    /// The file ends inside a record, or without its footer; every message before is delivered.
    #[error(
        "{path}: truncated at byte {file_len}: {record} starting at byte {offset} is incomplete \
         ({detail}); every message before byte {offset} was read"
    )]
    Truncated {
        /// The file.
        path: String,
        /// Where the incomplete record starts.
        offset: u64,
        /// The record, e.g. `Chunk record (opcode 0x06)`.
        record: String,
        /// What is missing, e.g. how many of its bytes are present.
        detail: String,
        /// Bytes in the file.
        file_len: u64,
    },
    /// A damaged record; reading goes on with the next one.
    #[error("{path}: {record} at byte {offset} is corrupt: {reason}")]
    Corrupt {
        /// The file.
        path: String,
        /// Where the record starts, bytes from the start of the file.
        offset: u64,
        /// The record, e.g. `Chunk record (opcode 0x06)`.
        record: String,
        /// What is wrong with it.
        #[source]
        reason: CorruptReason,
    },
    /// Bytes after the closing magic (another file appended, or garbage): not read.
    #[error(
        "{path}: {len} bytes after the closing magic (from byte {offset} to the end of the \
         file) {what}"
    )]
    TrailingBytes {
        /// The file.
        path: String,
        /// Where the trailing bytes start (just after the closing magic), bytes.
        offset: u64,
        /// How many trailing bytes there are.
        len: u64,
        /// What they are: "start a second MCAP file ..." or "are not part of the bag ...".
        what: String,
    },
    /// The summary section (chunk index, statistics, footer) disagrees with the data read:
    /// something was removed from or inserted into the file.
    #[error("{path}: the summary section at byte {offset} disagrees with the data read: {what}")]
    SummaryMismatch {
        /// The file.
        path: String,
        /// Where the summary section starts, bytes from the start of the file.
        offset: u64,
        /// What disagrees, `; `-separated.
        what: String,
    },
    /// The MCAP library refused a write.
    #[error("{path}: writing MCAP: {source}")]
    Mcap {
        /// The file.
        path: String,
        /// The MCAP library's error.
        source: mcap::McapError,
    },
    /// A topic written with two different message types.
    #[error("topic {topic} was added as {existing}; cannot write a {new} message on it")]
    TopicTypeConflict {
        /// The topic.
        topic: String,
        /// The message type the topic was added with.
        existing: String,
        /// The message type of the refused write.
        new: String,
    },
    /// A message written on a topic that was not added (raw writes need [`BagWriter::add_topic`]).
    #[error("topic {0} was not added to the bag (call add_topic first)")]
    UnknownTopic(String),
    /// Message encoding or decoding.
    #[error(transparent)]
    Msg(#[from] MsgError),
}

/// A human-readable name of an MCAP record opcode.
pub fn opcode_name(op: u8) -> String {
    let name = match op {
        0x01 => "Header",
        0x02 => "Footer",
        0x03 => "Schema",
        0x04 => "Channel",
        0x05 => "Message",
        0x06 => "Chunk",
        0x07 => "Message Index",
        0x08 => "Chunk Index",
        0x09 => "Attachment",
        0x0A => "Attachment Index",
        0x0B => "Statistics",
        0x0C => "Metadata",
        0x0D => "Metadata Index",
        0x0E => "Summary Offset",
        0x0F => "Data End",
        _ => "unknown",
    };
    format!("{name} record (opcode 0x{op:02x})")
}

#[cfg(test)]
mod tests;
