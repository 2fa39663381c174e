//! One MCAP file: its index (from the summary section, or by scanning when there is none) and
//! the loading of its chunks. Never trusts a length or offset it has not checked against the
//! file size.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::parse::{self, MAGIC, MESSAGE_HEADER, RECORD_PREFIX, op};
use crate::qos::profiles_from_yaml;
use crate::report::{IssueKind, ReadReport};

/// Limits that keep a damaged or hostile file from exhausting memory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReadOptions {
    /// Largest chunk (uncompressed) or other record the reader loads, bytes; default 256 MiB.
    pub max_record_bytes: u64,
    /// Check chunk CRCs (where the writer stored one); default true.
    pub validate_crc: bool,
}

impl Default for ReadOptions {
    fn default() -> Self {
        Self {
            max_record_bytes: 256 * 1024 * 1024,
            validate_crc: true,
        }
    }
}

/// A topic's channel as stored in the bag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Connection {
    pub topic: String,
    /// `pkg/msg/Type` (the schema name); empty if the channel has no schema.
    pub type_name: String,
    /// `cdr` for ROS 2.
    pub message_encoding: String,
    /// `ros2msg`, `ros2idl`, or empty.
    pub schema_encoding: String,
    /// The definition text; empty if the writer did not know it.
    pub definition: String,
    /// The raw `offered_qos_profiles` YAML from the channel metadata.
    pub offered_qos_profiles: String,
    /// `topic_type_hash` from the channel metadata, if any.
    pub type_description_hash: String,
}

impl Connection {
    /// The QoS profiles, parsed; empty if absent or unparseable.
    pub fn qos(&self) -> Vec<crate::QosProfile> {
        profiles_from_yaml(&self.offered_qos_profiles).unwrap_or_default()
    }
}

/// Where a group of messages lives.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum BlockKind {
    /// A chunk record starting at this offset with this body length.
    Chunk { offset: u64, len: u64 },
    /// Messages outside chunks, in the byte range `[start, end)` of whole records.
    Loose { start: u64, end: u64 },
    /// Rows of a `.db3` file's `messages` table, `(timestamp, id)` from `from` to `to`
    /// inclusive.
    Db3 { from: (i64, i64), to: (i64, i64) },
    /// A chunk or a run of records of a ROS 1 bag.
    Ros1(crate::ros1::Span),
}

#[derive(Debug, Clone)]
pub(crate) struct Block {
    pub kind: BlockKind,
    pub start: u64,
    pub end: u64,
    /// Channels in the block, where the index says (empty: unknown).
    pub channels: Vec<u16>,
}

/// The decoded content of a block.
#[derive(Debug)]
pub(crate) struct LoadedBlock {
    pub data: Arc<Vec<u8>>,
    /// Header and byte range in `data` of each message.
    pub messages: Vec<(parse::MessageHeader, std::ops::Range<usize>)>,
}

#[derive(Debug)]
pub(crate) struct McapFile {
    pub path: PathBuf,
    file: File,
    pub size: u64,
    pub has_summary: bool,
    pub channels: HashMap<u16, Arc<Connection>>,
    pub blocks: Vec<Block>,
    /// Messages per channel, from the statistics record or counted while scanning.
    pub counts: BTreeMap<u16, u64>,
    pub start: Option<u64>,
    pub end: Option<u64>,
    options: ReadOptions,
    schemas: HashMap<u16, parse::SchemaRecord>,
    /// Chunks already found bad while scanning: skipped (and not reported again) on read.
    bad_chunks: std::collections::HashSet<u64>,
    storage: Storage,
}

/// What a file is read as, behind the one interface.
#[derive(Debug)]
enum Storage {
    Mcap,
    /// The database, for a rosbag2 SQLite file (`.db3`).
    Db3(crate::db3::Db3),
    /// The converter, for a ROS 1 bag (`.bag`).
    Ros1(crate::ros1::Ros1File),
}

/// Where the messages of a file that is not MCAP are, as its opening found them.
pub(crate) struct FileIndex {
    pub channels: HashMap<u16, Arc<Connection>>,
    pub counts: BTreeMap<u16, u64>,
    pub blocks: Vec<Block>,
    pub start: Option<u64>,
    pub end: Option<u64>,
}

/// What a file's summary section offers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Summary {
    /// Chunk indexes and statistics: nothing to scan.
    Indexed,
    /// No footer and summary: the file was not closed (or was cut).
    Missing,
    /// A closed file whose summary does not index its messages: scanned, nothing wrong.
    Unindexed,
}

/// Why a whole file could not be used.
#[derive(Debug)]
pub(crate) enum OpenFailure {
    Io(std::io::Error),
    /// An SQLite file that is not a readable rosbag2 bag, and why.
    Db3(String),
    NotMcap(String),
}

fn read_at(file: &File, offset: u64, len: u64) -> std::io::Result<Vec<u8>> {
    let n = usize::try_from(len).map_err(|_| std::io::Error::other("length exceeds memory"))?;
    let mut buf = vec![0u8; n];
    file.read_exact_at(&mut buf, offset)?;
    Ok(buf)
}

impl McapFile {
    pub fn open(
        path: &Path,
        options: ReadOptions,
        report: &mut ReadReport,
    ) -> Result<Self, OpenFailure> {
        let file = File::open(path).map_err(OpenFailure::Io)?;
        let size = file.metadata().map_err(OpenFailure::Io)?.len();
        let head = read_at(&file, 0, size.min(16)).map_err(OpenFailure::Io)?;
        if head.as_slice() == parse::SQLITE_MAGIC {
            let (db, index) = crate::db3::Db3::open(path).map_err(OpenFailure::Db3)?;
            // The counts come from the table itself: a full read must find them all.
            return Ok(Self::indexed(
                path,
                file,
                size,
                options,
                true,
                index,
                Storage::Db3(db),
            ));
        }
        if head.starts_with(crate::ros1::MAGIC) {
            let (ros1, index) = crate::ros1::Ros1File::open(&file, path, size, options, report);
            // Counts come from the scan itself; damage was reported while scanning.
            let storage = Storage::Ros1(ros1);
            return Ok(Self::indexed(
                path, file, size, options, false, index, storage,
            ));
        }
        if head.starts_with(b"#ROSBAG V") || head.starts_with(b"#ROSRECORD") {
            let line = head.split(|&b| b == b'\n').next().unwrap_or_default();
            return Err(OpenFailure::NotMcap(format!(
                "a ROS 1 bag of format {:?}: only format 2.0 (`#ROSBAG V2.0`) is read",
                String::from_utf8_lossy(line)
            )));
        }
        if head.get(..8) != Some(MAGIC.as_slice()) {
            return Err(OpenFailure::NotMcap(format!(
                "starts with {:02x?}: not MCAP, SQLite or a ROS 1 bag (`#ROSBAG V2.0`)",
                &head[..head.len().min(8)]
            )));
        }
        let mut f = Self {
            path: path.to_path_buf(),
            file,
            size,
            has_summary: false,
            channels: HashMap::new(),
            blocks: Vec::new(),
            counts: BTreeMap::new(),
            start: None,
            end: None,
            options,
            schemas: HashMap::new(),
            bad_chunks: Default::default(),
            storage: Storage::Mcap,
        };
        match f.read_summary() {
            Ok(Summary::Indexed) => f.has_summary = true,
            Ok(Summary::Missing) => {
                report.push(path, size, 0, IssueKind::NoSummary);
                f.scan(report);
            }
            Ok(Summary::Unindexed) => {
                f.reset_index();
                f.scan(report);
            }
            Err(reason) => {
                report.push(path, size, 0, IssueKind::SummaryUnreadable { reason });
                f.reset_index();
                f.scan(report);
            }
        }
        Ok(f)
    }

    /// A file whose opening indexed it (SQLite, ROS 1): nothing left to scan.
    fn indexed(
        path: &Path,
        file: File,
        size: u64,
        options: ReadOptions,
        has_summary: bool,
        index: FileIndex,
        storage: Storage,
    ) -> Self {
        Self {
            path: path.to_path_buf(),
            file,
            size,
            has_summary,
            channels: index.channels,
            blocks: index.blocks,
            counts: index.counts,
            start: index.start,
            end: index.end,
            options,
            schemas: HashMap::new(),
            bad_chunks: Default::default(),
            storage,
        }
    }

    /// Whether this is a rosbag2 SQLite file rather than MCAP.
    pub(crate) fn is_db3(&self) -> bool {
        matches!(self.storage, Storage::Db3(_))
    }

    /// Whether this is a ROS 1 bag (messages converted to CDR on load).
    pub(crate) fn is_ros1(&self) -> bool {
        matches!(self.storage, Storage::Ros1(_))
    }

    fn reset_index(&mut self) {
        self.channels.clear();
        self.schemas.clear();
        self.blocks.clear();
        self.counts.clear();
        self.start = None;
        self.end = None;
    }

    fn note_time(&mut self, start: u64, end: u64) {
        self.start = Some(self.start.map_or(start, |s| s.min(start)));
        self.end = Some(self.end.map_or(end, |e| e.max(end)));
    }

    fn add_schema(&mut self, body: &[u8]) -> Result<(), String> {
        let s = parse::schema(body).ok_or("schema record too short")?;
        self.schemas.insert(s.id, s);
        Ok(())
    }

    fn add_channel(&mut self, body: &[u8]) -> Result<(), String> {
        let c = parse::channel(body).ok_or("channel record too short")?;
        if self.channels.contains_key(&c.id) {
            return Ok(());
        }
        let schema = self.schemas.get(&c.schema_id);
        let conn = Connection {
            topic: c.topic,
            type_name: schema.map(|s| s.name.clone()).unwrap_or_default(),
            message_encoding: c.message_encoding,
            schema_encoding: schema.map(|s| s.encoding.clone()).unwrap_or_default(),
            definition: schema
                .map(|s| String::from_utf8_lossy(&s.data).into_owned())
                .unwrap_or_default(),
            offered_qos_profiles: c
                .metadata
                .get("offered_qos_profiles")
                .cloned()
                .unwrap_or_default(),
            type_description_hash: c
                .metadata
                .get("topic_type_hash")
                .cloned()
                .unwrap_or_default(),
        };
        self.channels.insert(c.id, Arc::new(conn));
        Ok(())
    }

    /// Reads the summary section.
    fn read_summary(&mut self) -> Result<Summary, String> {
        let footer_len = RECORD_PREFIX + parse::FOOTER_BODY;
        if self.size < 8 + footer_len + 8 {
            return Ok(Summary::Missing);
        }
        let tail = read_at(&self.file, self.size - footer_len - 8, footer_len + 8)
            .map_err(|e| e.to_string())?;
        if &tail[tail.len() - 8..] != MAGIC || tail[0] != op::FOOTER {
            return Ok(Summary::Missing);
        }
        let mut c = parse::Cursor::new(&tail[1..]);
        let (Some(len), Some(summary_start)) = (c.u64(), c.u64()) else {
            return Ok(Summary::Missing);
        };
        if len != parse::FOOTER_BODY {
            return Err(format!("footer length {len}, expected 20"));
        }
        let footer_pos = self.size - footer_len - 8;
        if summary_start == 0 {
            // A closed file whose writer chose not to write a summary.
            return Ok(Summary::Unindexed);
        }
        if summary_start < 8 || summary_start > footer_pos {
            return Err(format!(
                "summary start {summary_start} outside the file (footer at {footer_pos})"
            ));
        }
        if footer_pos - summary_start > self.options.max_record_bytes {
            return Err(format!(
                "summary of {} bytes exceeds the limit",
                footer_pos - summary_start
            ));
        }
        let summary = read_at(&self.file, summary_start, footer_pos - summary_start)
            .map_err(|e| e.to_string())?;
        let (records, bad) = parse::records(&summary);
        if let Some((at, opcode, declared)) = bad {
            return Err(format!(
                "record {opcode:#04x} at {} declares {declared} bytes past the footer",
                summary_start + at as u64
            ));
        }
        let mut stats = None;
        let mut chunk_indexes = Vec::new();
        for (_, opcode, body) in records {
            match opcode {
                op::SCHEMA => self.add_schema(body)?,
                op::CHANNEL => self.add_channel(body)?,
                op::CHUNK_INDEX => {
                    chunk_indexes.push(parse::chunk_index(body).ok_or("chunk index too short")?)
                }
                op::STATISTICS => stats = parse::statistics(body),
                _ => {}
            }
        }
        let stats = match stats {
            Some(s) => s,
            // Statistics are optional; without them only a scan gives the counts.
            None => return Ok(Summary::Unindexed),
        };
        if chunk_indexes.is_empty() && stats.message_count > 0 {
            // Messages outside chunks (rosbag2's `fastwrite` preset): only a scan finds them.
            return Ok(Summary::Unindexed);
        }
        for ci in chunk_indexes {
            let len = ci.chunk_length.saturating_sub(RECORD_PREFIX);
            let fits = ci
                .chunk_offset
                .checked_add(ci.chunk_length)
                .is_some_and(|e| e <= summary_start);
            if !fits || ci.chunk_length < RECORD_PREFIX {
                return Err(format!(
                    "chunk index points at {}+{} outside the data section",
                    ci.chunk_offset, ci.chunk_length
                ));
            }
            if ci.start <= ci.end {
                self.note_time(ci.start, ci.end);
            }
            self.blocks.push(Block {
                kind: BlockKind::Chunk {
                    offset: ci.chunk_offset,
                    len,
                },
                start: ci.start,
                end: ci.end,
                channels: ci.channels,
            });
        }
        self.counts = stats.channel_counts;
        Ok(Summary::Indexed)
    }

    /// Walks the data section record by record. Used when the summary is missing or damaged:
    /// chunks are decompressed here to find the channels they define and to count messages.
    fn scan(&mut self, report: &mut ReadReport) {
        let mut pos = 8u64;
        let mut loose: Option<(u64, u64, u64, u64)> = None;
        let path = self.path.clone();
        while pos < self.size {
            let left = self.size - pos;
            if left < RECORD_PREFIX {
                report.push(
                    &path,
                    pos,
                    left,
                    IssueKind::TruncatedRecord {
                        opcode: 0,
                        declared: RECORD_PREFIX,
                        available: left,
                    },
                );
                break;
            }
            let Ok(prefix) = read_at(&self.file, pos, RECORD_PREFIX) else {
                break;
            };
            if prefix.get(..MAGIC.len()) == Some(MAGIC.as_slice()) {
                // The end magic of a closed file whose summary could not be used.
                break;
            }
            let opcode = prefix[0];
            let mut c = parse::Cursor::new(&prefix[1..]);
            let len = c.u64().unwrap_or(u64::MAX);
            let body_at = pos + RECORD_PREFIX;
            let available = self.size - body_at;
            let plausible = (op::HEADER..=op::LAST_DEFINED).contains(&opcode) || opcode >= 0x80;
            if !plausible || len > available {
                // Garbage, or the file ends inside this record. A later intact chunk is still
                // worth reading, so look for one before giving up.
                if let Some(next) = self.resync(pos + 1) {
                    report.push(&path, pos, next - pos, IssueKind::Garbage);
                    pos = next;
                    continue;
                }
                let kind = if plausible {
                    IssueKind::TruncatedRecord {
                        opcode,
                        declared: len,
                        available,
                    }
                } else {
                    IssueKind::Garbage
                };
                report.push(&path, pos, left, kind);
                break;
            }
            let next = body_at + len;
            if opcode != op::MESSAGE
                && let Some((start, end, lo, hi)) = loose.take()
            {
                self.blocks.push(Block {
                    kind: BlockKind::Loose { start, end },
                    start: lo,
                    end: hi,
                    channels: Vec::new(),
                });
            }
            match opcode {
                op::SCHEMA | op::CHANNEL => {
                    if len > self.options.max_record_bytes {
                        report.push(
                            &path,
                            pos,
                            len,
                            IssueKind::BadRecord {
                                opcode,
                                reason: format!("{len} bytes exceeds the limit"),
                            },
                        );
                    } else if let Ok(body) = read_at(&self.file, body_at, len) {
                        let r = if opcode == op::SCHEMA {
                            self.add_schema(&body)
                        } else {
                            self.add_channel(&body)
                        };
                        if let Err(reason) = r {
                            report.push(&path, pos, len, IssueKind::BadRecord { opcode, reason });
                        }
                    }
                }
                op::MESSAGE => {
                    let head = read_at(&self.file, body_at, len.min(MESSAGE_HEADER as u64))
                        .ok()
                        .and_then(|h| parse::message_header(&h));
                    match head {
                        Some(h) => {
                            *self.counts.entry(h.channel_id).or_default() += 1;
                            self.note_time(h.log_time, h.log_time);
                            let l = loose.get_or_insert((pos, next, h.log_time, h.log_time));
                            l.1 = next;
                            l.2 = l.2.min(h.log_time);
                            l.3 = l.3.max(h.log_time);
                        }
                        None => report.push(
                            &path,
                            pos,
                            len + RECORD_PREFIX,
                            IssueKind::BadRecord {
                                opcode,
                                reason: "message record shorter than its header".into(),
                            },
                        ),
                    }
                }
                // An inconsistent chunk header means its length cannot be trusted either:
                // look for the next real chunk instead of jumping.
                op::CHUNK if !self.scan_chunk(pos, len, report) => {
                    if let Some(n) = self.resync(pos + 1) {
                        pos = n;
                        continue;
                    }
                    break;
                }
                op::FOOTER | op::DATA_END => break,
                _ => {}
            }
            pos = next;
        }
        if let Some((start, end, lo, hi)) = loose {
            self.blocks.push(Block {
                kind: BlockKind::Loose { start, end },
                start: lo,
                end: hi,
                channels: Vec::new(),
            });
        }
    }

    /// Indexes one chunk found by scanning: decompresses it for its channels and counts.
    /// Returns false if its header is not a plausible chunk header (reported).
    fn scan_chunk(&mut self, pos: u64, len: u64, report: &mut ReadReport) -> bool {
        let path = self.path.clone();
        let head = read_at(&self.file, pos + RECORD_PREFIX, len.min(64))
            .ok()
            .and_then(|h| parse::chunk_header(&h));
        let Some(h) =
            head.filter(|h| (h.data_offset as u64).checked_add(h.compressed_size) == Some(len))
        else {
            report.push(
                &path,
                pos,
                0,
                IssueKind::BadRecord {
                    opcode: op::CHUNK,
                    reason: "chunk header inconsistent with its record length".into(),
                },
            );
            return false;
        };
        let kind = BlockKind::Chunk { offset: pos, len };
        match self.load(&kind, report) {
            Some(loaded) => {
                for (m, _) in &loaded.messages {
                    *self.counts.entry(m.channel_id).or_default() += 1;
                }
                if h.start <= h.end && !loaded.messages.is_empty() {
                    self.note_time(h.start, h.end);
                }
                self.blocks.push(Block {
                    kind,
                    start: h.start,
                    end: h.end,
                    channels: Vec::new(),
                });
            }
            None => {
                self.bad_chunks.insert(pos);
            }
        }
        true
    }

    /// Finds the next offset at or after `from` that starts a plausible chunk record.
    fn resync(&self, from: u64) -> Option<u64> {
        const WINDOW: u64 = 1 << 20;
        const OVERLAP: u64 = 64;
        let mut at = from;
        while at + RECORD_PREFIX < self.size {
            let n = WINDOW.min(self.size - at);
            let buf = read_at(&self.file, at, n).ok()?;
            for i in 0..buf.len() {
                if buf[i] != op::CHUNK {
                    continue;
                }
                let Some(rest) = buf.get(i + 1..) else { break };
                let mut c = parse::Cursor::new(rest);
                let Some(len) = c.u64() else { break };
                let start = at + i as u64;
                let Some(body) = rest.get(8..) else { break };
                let Some(h) = parse::chunk_header(body) else {
                    continue;
                };
                let known = matches!(h.compression.as_str(), "" | "zstd" | "lz4");
                let consistent = (h.data_offset as u64).checked_add(h.compressed_size) == Some(len);
                let fits = start
                    .checked_add(RECORD_PREFIX)
                    .and_then(|b| b.checked_add(len))
                    .is_some_and(|e| e <= self.size);
                if known
                    && consistent
                    && fits
                    && h.uncompressed_size <= self.options.max_record_bytes
                {
                    return Some(start);
                }
            }
            if n < WINDOW {
                return None;
            }
            at += WINDOW - OVERLAP;
        }
        None
    }

    /// Loads and decodes a block. Problems are reported; `None` if nothing could be read.
    pub(crate) fn load(
        &mut self,
        kind: &BlockKind,
        report: &mut ReadReport,
    ) -> Option<LoadedBlock> {
        match *kind {
            BlockKind::Chunk { offset, len } => {
                if self.bad_chunks.contains(&offset) {
                    return None;
                }
                self.load_chunk(offset, len, report)
            }
            BlockKind::Loose { start, end } => {
                let data = read_at(&self.file, start, end - start).ok()?;
                Some(self.decode_records(data, start, report))
            }
            BlockKind::Db3 { from, to } => match self.db3()?.load(from, to) {
                Ok(b) => Some(b),
                Err(reason) => {
                    report.push(&self.path, 0, 0, IssueKind::Db3Unreadable { reason });
                    None
                }
            },
            BlockKind::Ros1(span) => {
                let Storage::Ros1(r) = &self.storage else {
                    return None;
                };
                r.load(&self.file, &span, report)
            }
        }
    }

    fn db3(&self) -> Option<&crate::db3::Db3> {
        match &self.storage {
            Storage::Db3(db) => Some(db),
            _ => None,
        }
    }

    fn load_chunk(
        &mut self,
        offset: u64,
        len: u64,
        report: &mut ReadReport,
    ) -> Option<LoadedBlock> {
        let path = self.path.clone();
        let whole = RECORD_PREFIX + len;
        let bad = |report: &mut ReadReport, kind| {
            report.push(&path, offset, whole, kind);
            None
        };
        if len > self.options.max_record_bytes {
            return bad(
                report,
                IssueKind::ChunkTooLarge {
                    size: len,
                    limit: self.options.max_record_bytes,
                },
            );
        }
        let Some(end) = offset.checked_add(whole).filter(|&e| e <= self.size) else {
            return bad(
                report,
                IssueKind::TruncatedRecord {
                    opcode: op::CHUNK,
                    declared: len,
                    available: self.size.saturating_sub(offset + RECORD_PREFIX),
                },
            );
        };
        let _ = end;
        let record = match read_at(&self.file, offset, whole) {
            Ok(r) => r,
            Err(e) => {
                return bad(
                    report,
                    IssueKind::BadRecord {
                        opcode: op::CHUNK,
                        reason: e.to_string(),
                    },
                );
            }
        };
        if record[0] != op::CHUNK {
            return bad(
                report,
                IssueKind::BadRecord {
                    opcode: record[0],
                    reason: "index points at a record that is not a chunk".into(),
                },
            );
        }
        let body = &record[RECORD_PREFIX as usize..];
        let Some(h) = parse::chunk_header(body) else {
            return bad(
                report,
                IssueKind::BadRecord {
                    opcode: op::CHUNK,
                    reason: "chunk header does not fit".into(),
                },
            );
        };
        let Some(compressed) = usize::try_from(h.compressed_size)
            .ok()
            .and_then(|n| body.get(h.data_offset..h.data_offset.checked_add(n)?))
        else {
            return bad(
                report,
                IssueKind::BadRecord {
                    opcode: op::CHUNK,
                    reason: format!(
                        "compressed size {} exceeds the record ({len} bytes)",
                        h.compressed_size
                    ),
                },
            );
        };
        if h.uncompressed_size > self.options.max_record_bytes {
            return bad(
                report,
                IssueKind::ChunkTooLarge {
                    size: h.uncompressed_size,
                    limit: self.options.max_record_bytes,
                },
            );
        }
        let expected = h.uncompressed_size as usize;
        let data = match h.compression.as_str() {
            "" => compressed.to_vec(),
            "zstd" => match zstd::bulk::decompress(compressed, expected) {
                Ok(d) => d,
                Err(e) => {
                    return bad(
                        report,
                        IssueKind::Decompress {
                            compression: h.compression.clone(),
                            reason: e.to_string(),
                        },
                    );
                }
            },
            #[cfg(feature = "lz4")]
            "lz4" => {
                use std::io::Read;
                let mut out = Vec::with_capacity(expected);
                // One byte past the expected size, so that a chunk that decompresses larger
                // than its header says is detected without decompressing all of it.
                let r = lz4_flex::frame::FrameDecoder::new(compressed)
                    .take(expected as u64 + 1)
                    .read_to_end(&mut out);
                if let Err(e) = r {
                    return bad(
                        report,
                        IssueKind::Decompress {
                            compression: h.compression.clone(),
                            reason: e.to_string(),
                        },
                    );
                }
                out
            }
            other => {
                return bad(
                    report,
                    IssueKind::UnsupportedCompression {
                        compression: other.to_owned(),
                    },
                );
            }
        };
        if data.len() != expected {
            return bad(
                report,
                IssueKind::Decompress {
                    compression: h.compression.clone(),
                    reason: format!("{} bytes decompressed, header says {expected}", data.len()),
                },
            );
        }
        // A zero CRC means the writer did not compute one (rosbags does not).
        if self.options.validate_crc && h.crc != 0 {
            let calculated = crc32fast::hash(&data);
            if calculated != h.crc {
                return bad(
                    report,
                    IssueKind::BadChunkCrc {
                        saved: h.crc,
                        calculated,
                    },
                );
            }
        }
        Some(self.decode_records(data, offset, report))
    }

    /// Splits decoded records into messages, learning schemas and channels on the way.
    fn decode_records(
        &mut self,
        data: Vec<u8>,
        origin: u64,
        report: &mut ReadReport,
    ) -> LoadedBlock {
        let path = self.path.clone();
        let (records, bad) = parse::records(&data);
        let mut messages = Vec::with_capacity(records.len());
        let mut defs = Vec::new();
        for (at, opcode, body) in records {
            match opcode {
                op::MESSAGE => match parse::message_header(body) {
                    Some(h) => {
                        let start = at + RECORD_PREFIX as usize + MESSAGE_HEADER;
                        let end = at + RECORD_PREFIX as usize + body.len();
                        messages.push((h, start..end));
                    }
                    None => report.push(
                        &path,
                        origin,
                        0,
                        IssueKind::BadRecord {
                            opcode,
                            reason: format!("message at {at} in block shorter than its header"),
                        },
                    ),
                },
                op::SCHEMA | op::CHANNEL => defs.push((opcode, body.to_vec())),
                _ => {}
            }
        }
        if let Some((at, opcode, declared)) = bad {
            report.push(
                &path,
                origin,
                (data.len() - at) as u64,
                IssueKind::TruncatedRecord {
                    opcode,
                    declared,
                    available: (data.len() - at).saturating_sub(RECORD_PREFIX as usize) as u64,
                },
            );
        }
        for (opcode, body) in defs {
            let r = if opcode == op::SCHEMA {
                self.add_schema(&body)
            } else {
                self.add_channel(&body)
            };
            if let Err(reason) = r {
                report.push(&path, origin, 0, IssueKind::BadRecord { opcode, reason });
            }
        }
        LoadedBlock {
            data: Arc::new(data),
            messages,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(out: &mut Vec<u8>, opcode: u8, body: &[u8]) {
        out.push(opcode);
        out.extend_from_slice(&(body.len() as u64).to_le_bytes());
        out.extend_from_slice(body);
    }

    fn string(out: &mut Vec<u8>, s: &str) {
        out.extend_from_slice(&(s.len() as u32).to_le_bytes());
        out.extend_from_slice(s.as_bytes());
    }

    /// An unfinished MCAP file with one channel and one chunk compressed as `compression`.
    fn file_with_chunk(compression: &str, compress: impl Fn(&[u8]) -> Vec<u8>) -> Vec<u8> {
        let mut f = MAGIC.to_vec();
        let mut header = Vec::new();
        string(&mut header, "ros2");
        string(&mut header, "test");
        record(&mut f, op::HEADER, &header);
        let mut channel = 1u16.to_le_bytes().to_vec();
        channel.extend_from_slice(&0u16.to_le_bytes());
        string(&mut channel, "/t");
        string(&mut channel, "cdr");
        channel.extend_from_slice(&0u32.to_le_bytes());
        record(&mut f, op::CHANNEL, &channel);
        let mut records = Vec::new();
        for i in 0..4u64 {
            let mut m = 1u16.to_le_bytes().to_vec();
            m.extend_from_slice(&(i as u32).to_le_bytes());
            m.extend_from_slice(&(100 + i).to_le_bytes());
            m.extend_from_slice(&(100 + i).to_le_bytes());
            m.extend_from_slice(&[0, 1, 0, 0, i as u8]);
            record(&mut records, op::MESSAGE, &m);
        }
        let data = compress(&records);
        let mut chunk = Vec::new();
        chunk.extend_from_slice(&100u64.to_le_bytes());
        chunk.extend_from_slice(&103u64.to_le_bytes());
        chunk.extend_from_slice(&(records.len() as u64).to_le_bytes());
        chunk.extend_from_slice(&crc32fast::hash(&records).to_le_bytes());
        string(&mut chunk, compression);
        chunk.extend_from_slice(&(data.len() as u64).to_le_bytes());
        chunk.extend_from_slice(&data);
        record(&mut f, op::CHUNK, &chunk);
        f
    }

    fn read(bytes: &[u8]) -> (usize, ReadReport) {
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("t.mcap");
        std::fs::write(&path, bytes).expect("write");
        let mut report = ReadReport::default();
        let mut f = McapFile::open(&path, ReadOptions::default(), &mut report).expect("open");
        let n = f
            .blocks
            .clone()
            .iter()
            .filter_map(|b| f.load(&b.kind, &mut report))
            .map(|l| l.messages.len())
            .sum();
        (n, report)
    }

    /// rosbag2's `fastwrite` preset: no chunks, a summary without chunk indexes.
    #[test]
    fn unchunked_closed_file_is_scanned_without_complaint() {
        let mut buf = std::io::Cursor::new(Vec::new());
        {
            let mut w = mcap::WriteOptions::new()
                .use_chunks(false)
                .create(&mut buf)
                .expect("writer");
            let s = w
                .add_schema("std_msgs/msg/Empty", "ros2msg", b"")
                .expect("schema");
            let c = w
                .add_channel(s, "/e", "cdr", &BTreeMap::new())
                .expect("channel");
            for i in 0..6u64 {
                let h = mcap::records::MessageHeader {
                    channel_id: c,
                    sequence: i as u32,
                    log_time: 10 - i,
                    publish_time: 0,
                };
                w.write_to_known_channel(&h, &[0, 1, 0, 0]).expect("write");
            }
            w.finish().expect("finish");
        }
        let (n, report) = read(buf.get_ref());
        assert_eq!(n, 6);
        assert!(report.is_clean(), "{report}");
    }

    #[test]
    fn uncompressed_chunk_without_summary_is_scanned() {
        let (n, report) = read(&file_with_chunk("", |r| r.to_vec()));
        assert_eq!(n, 4);
        assert_eq!(report.issues.len(), 1);
        assert_eq!(report.issues[0].kind, IssueKind::NoSummary);
    }

    #[cfg(feature = "lz4")]
    #[test]
    fn lz4_chunk_is_read() {
        use std::io::Write;
        let file = file_with_chunk("lz4", |r| {
            let mut enc = lz4_flex::frame::FrameEncoder::new(Vec::new());
            enc.write_all(r).expect("lz4");
            enc.finish().expect("lz4 finish")
        });
        let (n, report) = read(&file);
        assert_eq!(n, 4, "{report}");
    }

    #[cfg(not(feature = "lz4"))]
    #[test]
    fn lz4_chunk_is_reported_unsupported_without_the_feature() {
        let (n, report) = read(&file_with_chunk("lz4", |r| r.to_vec()));
        assert_eq!(n, 0);
        assert!(report.issues.iter().any(|i| i.kind
            == IssueKind::UnsupportedCompression {
                compression: "lz4".into()
            }));
    }
}
