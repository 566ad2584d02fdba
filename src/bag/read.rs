//! The streaming bag reader.
//!
//! It frames the file's records itself (opcode, u64 length, body) so that every error can name
//! the exact byte offset of the record, and parses each record with the `mcap` crate's
//! [`mcap::parse_record`]. A chunk is read whole, its CRC checked, decompressed into a reused
//! buffer and its records yielded one by one: memory stays at about one chunk. A damaged chunk
//! is reported and skipped; reading resumes at the next record, whose position the chunk's
//! length field still gives.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::Path;
use std::sync::{Arc, OnceLock};

use mcap::records::Record;

use super::{opcode_name, BagError, CorruptReason, MCAP_MAGIC};
use crate::msgs::definition;
use crate::msgs::{self, MsgError, RosMessage};

/// Records larger than this are refused as corrupt rather than allocated (1 GiB).
const RECORD_LIMIT: u64 = 1 << 30;

/// A channel (topic) of the bag.
#[derive(Debug)]
pub struct ChannelInfo {
    /// Channel id in the file.
    pub id: u16,
    /// Topic name, e.g. `/cam0/keypoints`.
    pub topic: String,
    /// Schema name, `pkg/msg/Type` in a rosbag2 bag; empty for a schemaless channel.
    pub schema_name: String,
    /// Schema encoding, `ros2msg` in a rosbag2 bag.
    pub schema_encoding: String,
    /// Schema text (the `.msg` definitions).
    pub schema_data: Arc<str>,
    /// Message encoding, `cdr` in a rosbag2 bag.
    pub message_encoding: String,
    /// Channel metadata, e.g. rosbag2's `offered_qos_profiles`.
    pub metadata: BTreeMap<String, String>,
    /// Whether the bag's schema has the same fields as the crate's `.msg` definition (checked
    /// once, on the first typed decode).
    compatible: OnceLock<Result<(), definition::SchemaMismatch>>,
}

/// One message of a bag.
#[derive(Debug, Clone)]
pub struct BagMessage {
    /// The channel (topic) the message is on.
    pub channel: Arc<ChannelInfo>,
    /// Sequence number the writer gave the message.
    pub sequence: u32,
    /// Receive time, ns since the epoch.
    pub log_time: u64,
    /// Send time, ns since the epoch.
    pub publish_time: u64,
    /// The message bytes (for `cdr`: encapsulation header and CDR body).
    pub data: Vec<u8>,
    /// Byte offset of the record that held the message (its chunk when chunked).
    pub offset: u64,
}

impl BagMessage {
    /// The message's topic.
    pub fn topic(&self) -> &str {
        &self.channel.topic
    }

    /// The message's schema name (`pkg/msg/Type`).
    pub fn schema_name(&self) -> &str {
        &self.channel.schema_name
    }

    /// Decodes the message as `T`, after checking that the channel carries `T` (schema name,
    /// `cdr` encoding, and a schema whose fields match the crate's `.msg` definition). Errors
    /// name the topic.
    pub fn decode<T: RosMessage>(&self) -> Result<T, MsgError> {
        let ch = &self.channel;
        if ch.schema_name != T::TYPE_NAME {
            return Err(MsgError::WrongType {
                topic: ch.topic.clone(),
                expected: T::TYPE_NAME,
                found: if ch.schema_name.is_empty() {
                    "schemaless".into()
                } else {
                    ch.schema_name.clone()
                },
                definition: None,
            });
        }
        if ch.message_encoding != "cdr" {
            return Err(MsgError::WrongType {
                topic: ch.topic.clone(),
                expected: T::TYPE_NAME,
                found: format!(
                    "{} in {} encoding, not cdr",
                    ch.schema_name, ch.message_encoding
                ),
                definition: None,
            });
        }
        let compatible = ch
            .compatible
            .get_or_init(|| definition::check_schema(&ch.schema_name, &ch.schema_data));
        if let Err(why) = compatible {
            return Err(MsgError::WrongType {
                topic: ch.topic.clone(),
                expected: T::TYPE_NAME,
                found: format!("{} with a different definition: {why}", ch.schema_name),
                definition: Some(Box::new(why.clone())),
            });
        }
        msgs::decode::<T>(&self.data).map_err(|e| match e {
            MsgError::Decode {
                type_name,
                len,
                source,
            } => MsgError::Undecodable {
                topic: ch.topic.clone(),
                type_name,
                len,
                log_time: self.log_time,
                source,
            },
            other => other,
        })
    }
}

struct SchemaInfo {
    name: String,
    encoding: String,
    data: Arc<str>,
}

/// What the records read so far defined.
#[derive(Default)]
struct Registry {
    profile: Option<String>,
    library: Option<String>,
    schemas: HashMap<u16, SchemaInfo>,
    channels: HashMap<u16, Arc<ChannelInfo>>,
    metadata: Vec<(String, BTreeMap<String, String>)>,
    seen_footer: bool,
    /// What the summary section says, to check against what was read.
    summary: SummaryFacts,
}

/// Chunks (and chunk index entries) remembered for the end-of-file check; a file with more
/// is not checked chunk by chunk (its counts still are).
const MAX_CHECKED_CHUNKS: usize = 1 << 20;

/// Mismatches named one by one at the end of the file; the rest are counted.
const MAX_NAMED_MISMATCHES: usize = 4;

/// A chunk's log-time range (first, last message), `None` when its header does not parse.
type LogTimes = Option<(u64, u64)>;

/// A chunk: where, how long, its log-time range (`None` when its header does not parse).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct ChunkFacts {
    offset: u64,
    length: u64,
    times: LogTimes,
}

/// What the summary section says and what the data section held.
#[derive(Default)]
struct SummaryFacts {
    /// Offset of the first summary record read (the chunk index or statistics).
    at: Option<u64>,
    /// The summary's chunk index, in file order.
    index: Vec<ChunkFacts>,
    index_entries: u64,
    /// The summary's statistics: messages, chunks, messages per channel.
    statistics: Option<(u64, u32, BTreeMap<u16, u64>)>,
    /// The footer's `summary_start` (0: no summary).
    footer_summary_start: Option<u64>,
    /// Where the summary section actually starts (the record after Data End).
    summary_starts_at: Option<u64>,
    /// The chunks of the data section, in file order.
    chunks: Vec<ChunkFacts>,
    chunks_read: u64,
    messages_read: u64,
    per_channel: HashMap<u16, u64>,
}

impl Registry {
    fn register_channel(&mut self, ch: mcap::records::Channel) {
        if self.channels.contains_key(&ch.id) {
            return;
        }
        let (schema_name, schema_encoding, schema_data) = match self.schemas.get(&ch.schema_id) {
            Some(s) => (s.name.clone(), s.encoding.clone(), s.data.clone()),
            None => (String::new(), String::new(), Arc::from("")),
        };
        self.channels.insert(
            ch.id,
            Arc::new(ChannelInfo {
                id: ch.id,
                topic: ch.topic,
                schema_name,
                schema_encoding,
                schema_data,
                message_encoding: ch.message_encoding,
                metadata: ch.metadata,
                compatible: OnceLock::new(),
            }),
        );
    }

    /// Handles one record (top level or inside a chunk); returns a message if it is one.
    /// `Err` carries the reason; the caller names the record.
    fn handle(
        &mut self,
        op: u8,
        body: &[u8],
        offset: u64,
    ) -> Result<Option<BagMessage>, CorruptReason> {
        let record = mcap::parse_record(op, body).map_err(|e| CorruptReason::Parse(Box::new(e)))?;
        match record {
            Record::Header(h) => {
                self.profile = Some(h.profile);
                self.library = Some(h.library);
            }
            Record::Schema { header, data } => {
                let data: Arc<str> = String::from_utf8_lossy(&data).into();
                self.schemas.insert(
                    header.id,
                    SchemaInfo {
                        name: header.name,
                        encoding: header.encoding,
                        data,
                    },
                );
            }
            Record::Channel(ch) => self.register_channel(ch),
            Record::Message { header, data } => {
                let channel = self
                    .channels
                    .get(&header.channel_id)
                    .cloned()
                    .ok_or_else(|| {
                        format!(
                            "message on channel {} that was never defined",
                            header.channel_id
                        )
                    })?;
                self.summary.messages_read += 1;
                *self
                    .summary
                    .per_channel
                    .entry(header.channel_id)
                    .or_default() += 1;
                return Ok(Some(BagMessage {
                    channel,
                    sequence: header.sequence,
                    log_time: header.log_time,
                    publish_time: header.publish_time,
                    data: data.into_owned(),
                    offset,
                }));
            }
            Record::Metadata(m) => self.metadata.push((m.name, m.metadata)),
            Record::Footer(f) => {
                self.seen_footer = true;
                self.summary.footer_summary_start = Some(f.summary_start);
            }
            Record::ChunkIndex(ci) => {
                self.summary.at.get_or_insert(offset);
                self.summary.index_entries += 1;
                if self.summary.index.len() < MAX_CHECKED_CHUNKS {
                    self.summary.index.push(ChunkFacts {
                        offset: ci.chunk_start_offset,
                        length: ci.chunk_length,
                        times: Some((ci.message_start_time, ci.message_end_time)),
                    });
                }
            }
            Record::Statistics(st) => {
                self.summary.at.get_or_insert(offset);
                self.summary.statistics =
                    Some((st.message_count, st.chunk_count, st.channel_message_counts));
            }
            _ => {}
        }
        Ok(None)
    }
}

#[derive(PartialEq)]
enum State {
    Records,
    Done,
}

/// Reads a bag front to back, yielding its messages in file order; see [`crate::bag`].
///
/// The iterator yields `Err` for damage: [`BagError::Corrupt`] for a bad record (reading goes
/// on), [`BagError::Truncated`] or an I/O error at the end.
pub struct BagReader<R: Read + Seek = BufReader<File>> {
    src: R,
    name: String,
    file_len: Option<u64>,
    /// Offset of the next top-level record.
    pos: u64,
    state: State,
    started: bool,
    summary_loaded: bool,
    reg: Registry,
    body: Vec<u8>,
    chunk: Vec<u8>,
    chunk_pos: usize,
    chunk_offset: u64,
    pending: VecDeque<BagError>,
    /// Damage reports yielded so far.
    damage: u64,
}

impl BagReader<BufReader<File>> {
    /// Opens the bag file at `path`.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, BagError> {
        let path = path.as_ref();
        let io = |source| BagError::Io {
            path: path.display().to_string(),
            source,
        };
        let file = File::open(path).map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        Ok(Self::new(
            BufReader::with_capacity(1 << 20, file),
            &path.display().to_string(),
            Some(len),
        ))
    }
}

impl<R: Read + Seek> BagReader<R> {
    /// A reader on any seekable byte stream (seeking is used only to recover channel
    /// definitions from the summary after a lost chunk); `name` names it in errors, `len` (when
    /// known) lets
    /// truncation be reported before reading a record that cannot be complete.
    pub fn new(src: R, name: &str, len: Option<u64>) -> Self {
        BagReader {
            src,
            name: name.to_string(),
            file_len: len,
            pos: 0,
            state: State::Records,
            started: false,
            summary_loaded: false,
            reg: Registry::default(),
            body: Vec::new(),
            chunk: Vec::new(),
            chunk_pos: 0,
            chunk_offset: 0,
            pending: VecDeque::new(),
            damage: 0,
        }
    }

    /// The header's profile (`ros2` for a rosbag2 bag), once read.
    pub fn profile(&self) -> Option<&str> {
        self.reg.profile.as_deref()
    }

    /// The header's library string, once read.
    pub fn library(&self) -> Option<&str> {
        self.reg.library.as_deref()
    }

    /// Metadata records read so far (name, key-value map), e.g. `rosbag2`.
    pub fn metadata(&self) -> &[(String, BTreeMap<String, String>)] {
        &self.reg.metadata
    }

    /// Loads the channel definitions of the summary section (at an intact file's end) before
    /// reading, so that [`BagReader::channels`] lists every topic up front. Returns whether any
    /// channel is known afterwards (a file without a readable summary reveals its channels as
    /// they are read).
    pub fn preload_summary(&mut self) -> bool {
        self.load_summary();
        !self.reg.channels.is_empty()
    }

    /// Channels seen so far, by id.
    pub fn channels(&self) -> impl Iterator<Item = &Arc<ChannelInfo>> {
        self.reg.channels.values()
    }

    fn io_err(&self, source: std::io::Error) -> BagError {
        BagError::Io {
            path: self.name.clone(),
            source,
        }
    }

    fn corrupt(&self, offset: u64, record: String, reason: impl Into<CorruptReason>) -> BagError {
        BagError::Corrupt {
            path: self.name.clone(),
            offset,
            record,
            reason: reason.into(),
        }
    }

    fn truncated(&self, offset: u64, record: String, detail: String, got: u64) -> BagError {
        BagError::Truncated {
            path: self.name.clone(),
            offset,
            record,
            detail,
            file_len: self.file_len.unwrap_or(got),
        }
    }

    /// Reads `n` bytes into `self.body[..n]` (resized); returns how many were read (fewer
    /// only at end of file).
    fn fill(&mut self, n: usize) -> Result<usize, std::io::Error> {
        self.body.resize(n, 0);
        let mut got = 0;
        while got < n {
            match self.src.read(&mut self.body[got..n]) {
                Ok(0) => break,
                Ok(n) => got += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        Ok(got)
    }

    /// After a lost chunk, the schema and channel records it held are missing; the summary
    /// section at the end of an intact file repeats them all. Loads them once (best effort) and
    /// returns to where reading was.
    fn load_summary(&mut self) {
        if self.summary_loaded {
            return;
        }
        self.summary_loaded = true;
        let back = self.pos;
        let _ = self.read_summary();
        let _ = self.src.seek(SeekFrom::Start(back));
    }

    fn read_summary(&mut self) -> Result<(), std::io::Error> {
        // Footer record (opcode, length 20, summary start, summary offset start, CRC) + magic.
        let end = self.src.seek(SeekFrom::End(0))?;
        if end < 8 + 37 {
            return Ok(());
        }
        self.src.seek(SeekFrom::Start(end - 37))?;
        if self.fill(37)? < 37 || self.body[0] != 0x02 || &self.body[29..37] != MCAP_MAGIC {
            return Ok(());
        }
        let mut u = [0u8; 8];
        u.copy_from_slice(&self.body[9..17]);
        let summary_start = u64::from_le_bytes(u);
        if summary_start == 0 || summary_start >= end {
            return Ok(());
        }
        self.src.seek(SeekFrom::Start(summary_start))?;
        let mut at = summary_start;
        while at + 9 <= end {
            if self.fill(9)? < 9 {
                break;
            }
            let op = self.body[0];
            u.copy_from_slice(&self.body[1..9]);
            let len = u64::from_le_bytes(u);
            if op == 0x02 || len > RECORD_LIMIT || at + 9 + len > end {
                break;
            }
            if self.fill(len as usize)? < len as usize {
                break;
            }
            if op == 0x03 || op == 0x04 {
                let _ = self.reg.handle(op, &self.body, at);
            }
            at += 9 + len;
        }
        Ok(())
    }

    /// Handles a record, loading the summary's channels once if it names an unknown one.
    fn handle_record(
        &mut self,
        op: u8,
        range: Option<(usize, usize)>,
        offset: u64,
    ) -> Result<Option<BagMessage>, CorruptReason> {
        for attempt in 0..2 {
            let body = match range {
                Some((a, b)) => &self.chunk[a..b],
                None => &self.body[..],
            };
            match self.reg.handle(op, body, offset) {
                Err(CorruptReason::Text(why))
                    if why.contains("never defined") && attempt == 0 && !self.summary_loaded =>
                {
                    if range.is_none() {
                        // The summary loader reuses `body`: keep this record.
                        let keep = std::mem::take(&mut self.body);
                        self.load_summary();
                        self.body = keep;
                    } else {
                        self.load_summary();
                    }
                }
                other => return other,
            }
        }
        Err("message on a channel that was never defined".into())
    }

    /// Decompresses and checks the chunk in `self.body` into `self.chunk`.
    fn open_chunk(&mut self, offset: u64) -> Result<(), BagError> {
        let rec = opcode_name(0x06);
        let (compression, uncompressed_size, crc, compressed) =
            match mcap::parse_record(0x06, &self.body) {
                Ok(Record::Chunk { header, data }) => (
                    header.compression,
                    header.uncompressed_size,
                    header.uncompressed_crc,
                    data,
                ),
                Ok(_) => unreachable!("opcode 0x06 parses as a chunk"),
                Err(e) => {
                    return Err(self.corrupt(offset, rec, CorruptReason::ChunkHeader(Box::new(e))))
                }
            };
        if uncompressed_size > RECORD_LIMIT {
            return Err(self.corrupt(
                offset,
                rec,
                format!(
                    "uncompressed size {uncompressed_size} exceeds the {RECORD_LIMIT}-byte limit"
                ),
            ));
        }
        let size = uncompressed_size as usize;
        let data = match compression.as_str() {
            "" => compressed.into_owned(),
            "zstd" => match zstd::bulk::decompress(&compressed, size) {
                Ok(d) => d,
                Err(e) => {
                    return Err(self.corrupt(
                        offset,
                        rec,
                        CorruptReason::Zstd(e),
                    ))
                }
            },
            other => {
                return Err(self.corrupt(
                    offset,
                    rec,
                    format!("compression `{other}` is not supported (zstd or none); its messages are skipped"),
                ))
            }
        };
        if data.len() != size {
            return Err(self.corrupt(
                offset,
                rec,
                format!(
                    "decompressed to {} bytes, its header says {size}; its messages are skipped",
                    data.len()
                ),
            ));
        }
        if crc != 0 {
            let computed = crc32fast::hash(&data);
            if computed != crc {
                return Err(self.corrupt(
                    offset,
                    rec,
                    format!(
                        "CRC mismatch (stored {crc:08x}, computed {computed:08x}) over its {size} \
                         uncompressed bytes; its messages are skipped"
                    ),
                ));
            }
        }
        self.chunk = data;
        self.chunk_pos = 0;
        self.chunk_offset = offset;
        Ok(())
    }

    /// The next record inside the open chunk, if any.
    fn next_in_chunk(&mut self) -> Option<Result<BagMessage, BagError>> {
        while self.chunk_pos < self.chunk.len() {
            let at = self.chunk_pos;
            let left = self.chunk.len() - at;
            let offset = self.chunk_offset;
            if left < 9 {
                self.chunk_pos = self.chunk.len();
                return Some(Err(self.corrupt(
                    offset,
                    opcode_name(0x06),
                    format!("{left} stray bytes at its end (uncompressed byte {at})"),
                )));
            }
            let op = self.chunk[at];
            let mut len8 = [0u8; 8];
            len8.copy_from_slice(&self.chunk[at + 1..at + 9]);
            let len = u64::from_le_bytes(len8);
            if len > (left - 9) as u64 {
                self.chunk_pos = self.chunk.len();
                return Some(Err(self.corrupt(
                    offset,
                    opcode_name(0x06),
                    format!(
                        "the {} at uncompressed byte {at} declares {len} bytes, only {} are left; \
                         the rest of the chunk is skipped",
                        opcode_name(op),
                        left - 9
                    ),
                )));
            }
            let end = at + 9 + len as usize;
            self.chunk_pos = end;
            match self.handle_record(op, Some((at + 9, end)), offset) {
                Ok(Some(m)) => return Some(Ok(m)),
                Ok(None) => {}
                Err(why) => {
                    return Some(Err(self.corrupt(
                        offset,
                        opcode_name(0x06),
                        CorruptReason::InChunk {
                            op,
                            at,
                            reason: Box::new(why),
                        },
                    )))
                }
            }
        }
        None
    }
}

impl<R: Read + Seek> Iterator for BagReader<R> {
    type Item = Result<BagMessage, BagError>;

    fn next(&mut self) -> Option<Self::Item> {
        let item = self.next_item();
        if matches!(item, Some(Err(_))) {
            self.damage += 1;
        }
        item
    }
}

impl<R: Read + Seek> BagReader<R> {
    /// Checks what the summary section says (chunk index, statistics, where it starts)
    /// against what the data section held, and that nothing follows the closing magic at
    /// `magic_at` (found intact); queues a report per mismatch.
    fn check_end(&mut self, magic_at: u64) {
        let name = self.name.clone();
        let f = &self.reg.summary;
        let at = f.at.or(f.summary_starts_at).unwrap_or(magic_at);
        let mut found: Vec<String> = Vec::new();
        if let (Some(said), Some(is)) = (f.footer_summary_start, f.summary_starts_at) {
            if said != 0 && said != is {
                found.push(format!(
                    "the footer says the summary starts at byte {said}, it starts at byte {is}: \
                     {} bytes were {} before it",
                    said.abs_diff(is),
                    if said > is { "removed" } else { "inserted" }
                ));
            }
        }
        let checked = (f.index_entries as usize) <= f.index.len()
            && (f.chunks_read as usize) <= f.chunks.len();
        let mut missing_chunks = 0u64;
        if f.index_entries > 0 && checked {
            // Matched by offset and length, else by length and log times (a chunk moved by a
            // removal before it); what is left over was removed, or was never indexed.
            let mut unmatched: Vec<ChunkFacts> = f.chunks.clone();
            let mut absent = Vec::new();
            let mut by_offset: HashMap<u64, usize> = HashMap::new();
            for (k, c) in unmatched.iter().enumerate() {
                by_offset.insert(c.offset, k);
            }
            let mut used = vec![false; unmatched.len()];
            let mut pending_index = Vec::new();
            for e in &f.index {
                match by_offset.get(&e.offset) {
                    Some(&k) if !used[k] && unmatched[k].length == e.length => used[k] = true,
                    _ => pending_index.push(*e),
                }
            }
            // Then by length and log times, then (for a writer that counts a chunk's length
            // otherwise) by log times alone; each time the earliest chunk left first.
            let mut by_shape: HashMap<(u64, LogTimes), VecDeque<usize>> = HashMap::new();
            for (k, c) in unmatched.iter().enumerate() {
                if !used[k] {
                    by_shape
                        .entry((c.length, c.times))
                        .or_default()
                        .push_back(k);
                }
            }
            let mut left = Vec::new();
            for e in pending_index {
                match by_shape
                    .get_mut(&(e.length, e.times))
                    .and_then(VecDeque::pop_front)
                {
                    Some(k) => used[k] = true,
                    None => left.push(e),
                }
            }
            let mut by_times: HashMap<LogTimes, VecDeque<usize>> = HashMap::new();
            for (k, c) in unmatched.iter().enumerate() {
                if !used[k] {
                    by_times.entry(c.times).or_default().push_back(k);
                }
            }
            for e in left {
                match by_times.get_mut(&e.times).and_then(VecDeque::pop_front) {
                    Some(k) => used[k] = true,
                    None => absent.push(e),
                }
            }
            missing_chunks = absent.len() as u64;
            for e in absent.iter().take(MAX_NAMED_MISMATCHES) {
                let times = e
                    .times
                    .map(|(a, b)| format!(", messages logged {a}..{b} ns"))
                    .unwrap_or_default();
                found.push(format!(
                    "its chunk index lists a chunk at byte {} ({} bytes{times}) that the file \
                     does not hold: the chunk was removed and its messages are missing",
                    e.offset, e.length
                ));
            }
            if absent.len() > MAX_NAMED_MISMATCHES {
                found.push(format!(
                    "and {} more indexed chunks are missing",
                    absent.len() - MAX_NAMED_MISMATCHES
                ));
            }
            unmatched.retain(|c| {
                let k = by_offset.get(&c.offset).copied().unwrap_or(0);
                !used[k]
            });
            for c in unmatched.iter().take(MAX_NAMED_MISMATCHES) {
                found.push(format!(
                    "the chunk at byte {} ({} bytes) is not in its chunk index",
                    c.offset, c.length
                ));
            }
        } else if f.index_entries > 0 && f.index_entries != f.chunks_read {
            found.push(format!(
                "its chunk index lists {} chunks, the file holds {}",
                f.index_entries, f.chunks_read
            ));
        }
        if let Some((messages, chunks, per_channel)) = &f.statistics {
            if u64::from(*chunks) != f.chunks_read && f.index_entries == 0 {
                found.push(format!(
                    "its statistics count {chunks} chunks, the file holds {}",
                    f.chunks_read
                ));
            }
            // Messages are only compared when nothing else explains a difference.
            // A count of 0 is a writer that left the statistics blank.
            if self.damage == 0
                && missing_chunks == 0
                && *messages != 0
                && *messages != f.messages_read
            {
                found.push(format!(
                    "its statistics count {messages} messages, {} were read",
                    f.messages_read
                ));
                let mut off: Vec<String> = per_channel
                    .iter()
                    .filter(|&(ch, n)| f.per_channel.get(ch).copied().unwrap_or(0) != *n)
                    .take(MAX_NAMED_MISMATCHES)
                    .map(|(ch, n)| {
                        let topic = self
                            .reg
                            .channels
                            .get(ch)
                            .map_or_else(|| format!("channel {ch}"), |c| c.topic.clone());
                        format!(
                            "{topic}: {n} counted, {} read",
                            f.per_channel.get(ch).copied().unwrap_or(0)
                        )
                    })
                    .collect();
                if !off.is_empty() {
                    off.insert(0, "per channel".into());
                    found.push(off.join("; "));
                }
            }
        }
        if !found.is_empty() {
            self.pending.push_back(BagError::SummaryMismatch {
                path: name.clone(),
                offset: at,
                what: found.join("; "),
            });
        }
        let end = magic_at + 8;
        if let Some(len) = self.file_len.filter(|l| *l > end) {
            let mut head = [0u8; 8];
            let n = self.fill(8).unwrap_or(0);
            head[..n].copy_from_slice(&self.body[..n]);
            let what = if n == 8 && &head == MCAP_MAGIC {
                "start a second MCAP file appended to this one; its messages were not read"
            } else {
                "are not part of the bag and were not read"
            };
            self.pending.push_back(BagError::TrailingBytes {
                path: name,
                offset: end,
                len: len - end,
                what: what.into(),
            });
        }
    }

    fn next_item(&mut self) -> Option<Result<BagMessage, BagError>> {
        if let Some(e) = self.pending.pop_front() {
            return Some(Err(e));
        }
        if let Some(m) = self.next_in_chunk() {
            return Some(m);
        }
        if self.state == State::Done {
            return None;
        }
        if !self.started {
            self.started = true;
            let mut magic = [0u8; 8];
            let got = match self.fill(8) {
                Ok(n) => n,
                Err(e) => {
                    self.state = State::Done;
                    return Some(Err(self.io_err(e)));
                }
            };
            magic[..got].copy_from_slice(&self.body[..got]);
            if got < 8 || &magic != MCAP_MAGIC {
                self.state = State::Done;
                return Some(Err(BagError::NotMcap {
                    path: self.name.clone(),
                    found: magic[..got].to_vec(),
                }));
            }
            self.pos = 8;
        }
        loop {
            if self.reg.seen_footer {
                // The footer is followed by the closing magic, then nothing.
                self.state = State::Done;
                let at = self.pos;
                return match self.fill(8) {
                    Err(e) => Some(Err(self.io_err(e))),
                    Ok(8) if &self.body[..8] == MCAP_MAGIC => {
                        self.check_end(at);
                        self.pending.pop_front().map(Err)
                    }
                    Ok(n) => Some(Err(self.truncated(
                        at,
                        "closing magic".into(),
                        format!("{n} of its 8 bytes present or wrong"),
                        at + n as u64,
                    ))),
                };
            }
            let offset = self.pos;
            let got = match self.fill(9) {
                Ok(n) => n,
                Err(e) => {
                    self.state = State::Done;
                    return Some(Err(self.io_err(e)));
                }
            };
            if got < 9 {
                self.state = State::Done;
                let detail = if got == 0 {
                    "the file ends after a complete record, without its Data End, summary and \
                     footer (was the writer closed?)"
                        .to_string()
                } else {
                    format!("{got} of the 9 bytes of its opcode and length")
                };
                return Some(Err(self.truncated(
                    offset,
                    "record".into(),
                    detail,
                    offset + got as u64,
                )));
            }
            let op = self.body[0];
            let mut len8 = [0u8; 8];
            len8.copy_from_slice(&self.body[1..9]);
            let len = u64::from_le_bytes(len8);
            let end = offset.saturating_add(9).saturating_add(len);
            if let Some(file_len) = self.file_len {
                if end > file_len {
                    self.state = State::Done;
                    return Some(Err(self.truncated(
                        offset,
                        opcode_name(op),
                        format!(
                            "it declares {len} bytes, the file has {} after its header",
                            file_len.saturating_sub(offset + 9)
                        ),
                        file_len,
                    )));
                }
            }
            if len > RECORD_LIMIT {
                self.state = State::Done;
                return Some(Err(self.corrupt(
                    offset,
                    opcode_name(op),
                    format!("declared length {len} exceeds the {RECORD_LIMIT}-byte limit (corrupt length?); reading stops"),
                )));
            }
            let got = match self.fill(len as usize) {
                Ok(n) => n,
                Err(e) => {
                    self.state = State::Done;
                    return Some(Err(self.io_err(e)));
                }
            };
            if got < len as usize {
                self.state = State::Done;
                return Some(Err(self.truncated(
                    offset,
                    opcode_name(op),
                    format!("{got} of its {len} bytes present"),
                    offset + 9 + got as u64,
                )));
            }
            self.pos = end;
            if self.reg.profile.is_none() && op != 0x01 {
                self.pending.push_back(self.corrupt(
                    offset,
                    opcode_name(op),
                    "the file does not start with a Header record",
                ));
                self.reg.profile = Some(String::new());
            }
            if op == 0x0F {
                self.reg.summary.summary_starts_at = Some(end);
            }
            if op == 0x06 {
                let s = &mut self.reg.summary;
                s.chunks_read += 1;
                if s.chunks.len() < MAX_CHECKED_CHUNKS {
                    let times = (self.body.len() >= 16).then(|| {
                        let mut a = [0u8; 8];
                        let mut b = [0u8; 8];
                        a.copy_from_slice(&self.body[0..8]);
                        b.copy_from_slice(&self.body[8..16]);
                        (u64::from_le_bytes(a), u64::from_le_bytes(b))
                    });
                    s.chunks.push(ChunkFacts {
                        offset,
                        length: end - offset,
                        times,
                    });
                }
                match self.open_chunk(offset) {
                    Ok(()) => {
                        if let Some(m) = self.next_in_chunk() {
                            return Some(m);
                        }
                    }
                    Err(e) => {
                        self.load_summary();
                        return Some(Err(e));
                    }
                }
                continue;
            }
            match self.handle_record(op, None, offset) {
                Ok(Some(m)) => return Some(Ok(m)),
                Ok(None) => {}
                Err(why) => return Some(Err(self.corrupt(offset, opcode_name(op), why))),
            }
            if let Some(e) = self.pending.pop_front() {
                return Some(Err(e));
            }
        }
    }
}
