//! ROS 1 bags (`.bag`, format 2.0), read through the same block interface as MCAP files, with
//! every message converted to ROS 2 CDR on load.
//!
//! Opening scans the file record by record from the start; the index at the end (index data
//! and chunk info records) is not needed, so a recording cut by power loss reads up to the
//! cut. The scan learns the connections (wherever they are: inside chunks, after them, or
//! between the loose records rosbag leaves after an unfinished chunk header), counts messages
//! and notes each chunk's time range and connections; a block is one chunk, or a run of
//! messages outside chunks. Loading a block reads (and decompresses) it again and converts
//! each message with the definition from its connection record ([`convert`], [`msgdef`]).
//!
//! Connections become [`Connection`]s with an absolute topic name (`right_scan` becomes
//! `/right_scan`), the ROS 2 type name (`pkg/msg/Type`), message
//! encoding `cdr`, schema encoding `ros2msg` and the converted definition text; latched
//! topics get a transient-local QoS profile. ROS 1 keeps only the receive time: publish
//! time = log time; the sequence is the message's index in the file.

mod convert;
mod msgdef;
pub(crate) mod records;

use std::collections::{BTreeMap, BTreeSet, HashMap, HashSet};
use std::fs::File;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::mcap_file::{Block, BlockKind, Connection, FileIndex, LoadedBlock, ReadOptions};
use crate::parse::MessageHeader;
use crate::qos::{QosProfile, profiles_to_yaml};
use crate::report::{IssueKind, ReadReport};
use msgdef::Schema;
use records::{ConnectionInfo, Damage, Fields, MAX_HEADER, Record, op};

pub(crate) use records::MAGIC;

/// A run of messages outside chunks is cut into blocks of at most this many messages ...
const RUN_MESSAGES: usize = 1000;
/// ... or this many bytes, so that a block stays small in memory.
const RUN_BYTES: u64 = 16 << 20;

/// How a chunk's data is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Compression {
    None,
    #[cfg(feature = "lz4")]
    Lz4,
}

/// Where a block of a ROS 1 bag lives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Span {
    /// The chunk record at `offset`: `data_len` bytes of data at `data_at`, `size` bytes
    /// once decompressed.
    Chunk {
        offset: u64,
        data_at: u64,
        data_len: u64,
        size: u64,
        compression: Compression,
        first_seq: u32,
    },
    /// Whole records in the byte range `[start, end)`: messages outside chunks, or the
    /// intact part of an uncompressed chunk cut short.
    Records {
        start: u64,
        end: u64,
        first_seq: u32,
    },
}

/// An open ROS 1 bag: the compiled definition of each connection, for loading.
#[derive(Debug)]
pub(crate) struct Ros1File {
    path: PathBuf,
    options: ReadOptions,
    schemas: HashMap<u16, Result<Arc<Schema>, String>>,
    channels: HashMap<u16, Arc<Connection>>,
}

fn read_at(file: &File, offset: u64, len: u64) -> std::io::Result<Vec<u8>> {
    let n = usize::try_from(len).map_err(|_| std::io::Error::other("length exceeds memory"))?;
    let mut buf = vec![0u8; n];
    file.read_exact_at(&mut buf, offset)?;
    Ok(buf)
}

fn u32_at(file: &File, offset: u64) -> Option<u32> {
    let mut b = [0u8; 4];
    file.read_exact_at(&mut b, offset).ok()?;
    Some(u32::from_le_bytes(b))
}

/// A connection id as a channel id; ids past `u16` (never written by rosbag) are unusable.
fn channel_id(conn: u32) -> Option<u16> {
    u16::try_from(conn).ok().filter(|&c| c != u16::MAX)
}

/// Reads and decompresses a chunk's data; the error is the issue to report.
fn chunk_data(
    file: &File,
    data_at: u64,
    data_len: u64,
    size: u64,
    compression: Compression,
) -> Result<Vec<u8>, IssueKind> {
    let raw = read_at(file, data_at, data_len).map_err(|e| IssueKind::BadRecord {
        opcode: op::CHUNK,
        reason: e.to_string(),
    })?;
    #[cfg(not(feature = "lz4"))]
    let _ = size;
    match compression {
        Compression::None => Ok(raw),
        #[cfg(feature = "lz4")]
        Compression::Lz4 => {
            use std::io::Read;
            let mut out = Vec::new();
            // One byte past the declared size: a chunk larger than it says is detected
            // without decompressing all of it.
            let r = lz4_flex::frame::FrameDecoder::new(raw.as_slice())
                .take(size + 1)
                .read_to_end(&mut out);
            let reason = match r {
                Err(e) => e.to_string(),
                Ok(_) if out.len() as u64 != size => {
                    format!("{} bytes decompressed, header says {size}", out.len())
                }
                Ok(_) => return Ok(out),
            };
            Err(IssueKind::Decompress {
                compression: "lz4".into(),
                reason,
            })
        }
    }
}

/// A record's header as read from the file; its data not read yet.
struct Head {
    header: Vec<u8>,
    op: u8,
    data_at: u64,
    data_len: u64,
}

impl Head {
    fn fields(&self) -> Fields<'_> {
        // Parsed once already when the head was read.
        Fields::parse(&self.header).unwrap_or_default()
    }
}

/// A run of top-level message records being gathered into a block.
struct Run {
    start: u64,
    end: u64,
    lo: u64,
    hi: u64,
    channels: BTreeSet<u16>,
    first_seq: u32,
    messages: usize,
}

/// What the scan of a block's records found.
#[derive(Default)]
struct Seen {
    lo: Option<u64>,
    hi: Option<u64>,
    channels: BTreeSet<u16>,
}

impl Seen {
    fn note(&mut self, channel: u16, t: u64) {
        self.lo = Some(self.lo.map_or(t, |l| l.min(t)));
        self.hi = Some(self.hi.map_or(t, |h| h.max(t)));
        self.channels.insert(channel);
    }
}

struct Scan<'a> {
    file: &'a File,
    path: &'a Path,
    size: u64,
    options: ReadOptions,
    report: &'a mut ReadReport,
    channels: HashMap<u16, Arc<Connection>>,
    schemas: HashMap<u16, Result<Arc<Schema>, String>>,
    counts: BTreeMap<u16, u64>,
    blocks: Vec<Block>,
    start: Option<u64>,
    end: Option<u64>,
    /// Messages met so far, in file order (the next one's sequence).
    seq: u32,
    run: Option<Run>,
    /// Messages per connection the index's chunk info records list.
    listed: BTreeMap<u32, u64>,
    chunk_infos: u64,
    /// `index_pos` of the bag header, if one was found.
    index_pos: Option<u64>,
    /// Connection ids already reported as unusable.
    bad_ids: HashSet<u32>,
}

impl Scan<'_> {
    fn push(&mut self, offset: u64, skipped: u64, kind: IssueKind) {
        self.report.push(self.path, offset, skipped, kind);
    }

    fn bad(&mut self, offset: u64, skipped: u64, opcode: u8, reason: String) {
        self.push(offset, skipped, IssueKind::BadRecord { opcode, reason });
    }

    /// Reads the header and data length of the record at `pos`.
    fn head(&self, pos: u64) -> Result<Head, Damage> {
        let left = self.size - pos;
        let hl = u32_at(self.file, pos).ok_or(Damage::Truncated {
            declared: 4,
            available: left,
        })?;
        // The smallest header is one `op=x` field of 8 bytes.
        if !(8..=MAX_HEADER).contains(&hl) {
            return Err(Damage::Malformed(format!("header length {hl}")));
        }
        let hl = u64::from(hl);
        if hl + 8 > left {
            return Err(Damage::Truncated {
                declared: hl + 8,
                available: left.saturating_sub(4),
            });
        }
        let header =
            read_at(self.file, pos + 4, hl).map_err(|e| Damage::Malformed(e.to_string()))?;
        let op = Fields::parse(&header)
            .map_err(Damage::Malformed)?
            .op()
            .ok_or_else(|| Damage::Malformed("header has no op field".into()))?;
        if !(op::MESSAGE..=op::CONNECTION).contains(&op) {
            return Err(Damage::Malformed(format!("unknown op {op:#04x}")));
        }
        let data_len = u32_at(self.file, pos + 4 + hl).ok_or(Damage::Truncated {
            declared: hl + 8,
            available: left,
        })?;
        Ok(Head {
            header,
            op,
            data_at: pos + 8 + hl,
            data_len: u64::from(data_len),
        })
    }

    /// The next offset at or after `from` where a plausible message, chunk or connection
    /// record starts (see [`records::plausible`]) whose data fits the file. Linear in the
    /// bytes searched: each offset costs a bounded amount of work, whatever the bytes.
    fn resync(&self, from: u64) -> Option<u64> {
        const WINDOW: u64 = 1 << 20;
        // A candidate is judged within one window: its header and data length must fit.
        const OVERLAP: u64 = records::RESYNC_MAX_HEADER as u64 + 8;
        let mut at = from;
        while at < self.size {
            let n = WINDOW.min(self.size - at);
            let last_window = at + n == self.size;
            let buf = read_at(self.file, at, n).ok()?;
            let end = if last_window { n } else { n - OVERLAP };
            for i in 0..end as usize {
                let Some(hl) = records::plausible(&buf, i) else {
                    continue;
                };
                let data_len = buf
                    .get(i + 4 + hl..i + 8 + hl)
                    .map(|b| u64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]])));
                let pos = at + i as u64;
                let data_at = pos + 8 + hl as u64;
                if data_len.is_some_and(|d| data_at.checked_add(d).is_some_and(|e| e <= self.size))
                {
                    return Some(pos);
                }
            }
            if last_window {
                return None;
            }
            at += end;
        }
        None
    }

    fn note_time(&mut self, lo: u64, hi: u64) {
        self.start = Some(self.start.map_or(lo, |s| s.min(lo)));
        self.end = Some(self.end.map_or(hi, |e| e.max(hi)));
    }

    /// Counts one message; `None` if its connection id is unusable.
    fn message(&mut self, at: u64, conn: u32, t: u64) -> Option<u16> {
        self.seq = self.seq.wrapping_add(1);
        let Some(id) = channel_id(conn) else {
            if self.bad_ids.insert(conn) {
                self.bad(
                    at,
                    0,
                    op::MESSAGE,
                    format!("connection id {conn} out of range; its messages are skipped"),
                );
            }
            return None;
        };
        *self.counts.entry(id).or_default() += 1;
        self.note_time(t, t);
        Some(id)
    }

    fn connection(&mut self, at: u64, fields: &Fields<'_>, data: &[u8]) {
        let Some(conn) = fields.u32("conn") else {
            return self.bad(at, 0, op::CONNECTION, "no conn field".into());
        };
        let Some(id) = channel_id(conn) else {
            if self.bad_ids.insert(conn) {
                self.bad(
                    at,
                    0,
                    op::CONNECTION,
                    format!("connection id {conn} out of range; its messages are skipped"),
                );
            }
            return;
        };
        if self.channels.contains_key(&id) {
            return;
        }
        let topic = ros2_topic(&String::from_utf8_lossy(
            fields.get("topic").unwrap_or_default(),
        ));
        let info = match ConnectionInfo::parse(data) {
            Ok(i) => i,
            Err(reason) => {
                return self.bad(at, 0, op::CONNECTION, format!("{topic}: {reason}"));
            }
        };
        let schema = msgdef::parse(&info.type_name, &info.definition);
        let (schema_encoding, definition) = match &schema {
            Ok(s) => ("ros2msg".to_owned(), s.ros2_definition()),
            Err(reason) => {
                self.bad(
                    at,
                    0,
                    op::CONNECTION,
                    format!(
                        "{topic} ({}): message definition unusable, its messages cannot be \
                         converted: {reason}",
                        info.type_name
                    ),
                );
                ("ros1msg".to_owned(), info.definition.clone())
            }
        };
        let qos = if info.latching {
            profiles_to_yaml(&[QosProfile::latched()])
        } else {
            String::new()
        };
        self.channels.insert(
            id,
            Arc::new(Connection {
                topic,
                type_name: msgdef::ros2_type_name(&info.type_name),
                message_encoding: "cdr".into(),
                schema_encoding,
                definition,
                offered_qos_profiles: qos,
                type_description_hash: String::new(),
            }),
        );
        self.schemas.insert(id, schema.map(Arc::new));
    }

    /// Learns the connections and messages of a buffer of records (a chunk's content, or
    /// the intact part of a cut chunk); `origin` is where problems are reported. Returns what
    /// it found and the damage that ended it early, if any.
    fn content(&mut self, data: &[u8], origin: u64) -> (Seen, Option<(usize, Damage)>) {
        let (recs, mut damage) = records::records(data);
        let mut seen = Seen::default();
        for r in recs {
            if !in_chunk(r.op) {
                // Not chunk content: a damaged length made the chunk swallow what follows.
                let why = format!("record with op {:#04x} inside a chunk", r.op);
                damage = Some((r.at, Damage::Malformed(why)));
                break;
            }
            match r.op {
                op::CONNECTION => self.connection(origin, &r.fields, r.data),
                op::MESSAGE => match (r.fields.u32("conn"), r.fields.time("time")) {
                    (Some(conn), Some(t)) => {
                        if let Some(id) = self.message(origin, conn, t) {
                            seen.note(id, t);
                        }
                    }
                    _ => self.bad(
                        origin,
                        0,
                        op::MESSAGE,
                        format!("message at byte {} of a chunk without conn or time", r.at),
                    ),
                },
                _ => {}
            }
        }
        (seen, damage)
    }

    fn push_block(&mut self, span: Span, seen: Seen) {
        if let (Some(lo), Some(hi)) = (seen.lo, seen.hi) {
            self.blocks.push(Block {
                kind: BlockKind::Ros1(span),
                start: lo,
                end: hi,
                channels: seen.channels.into_iter().collect(),
            });
        }
    }

    fn flush_run(&mut self) {
        if let Some(r) = self.run.take() {
            self.blocks.push(Block {
                kind: BlockKind::Ros1(Span::Records {
                    start: r.start,
                    end: r.end,
                    first_seq: r.first_seq,
                }),
                start: r.lo,
                end: r.hi,
                channels: r.channels.into_iter().collect(),
            });
        }
    }

    /// A message record outside chunks.
    fn loose_message(&mut self, pos: u64, next: u64, fields: &Fields<'_>) {
        let (Some(conn), Some(t)) = (fields.u32("conn"), fields.time("time")) else {
            self.flush_run();
            return self.bad(
                pos,
                next - pos,
                op::MESSAGE,
                "message without conn or time".into(),
            );
        };
        let first_seq = self.seq;
        let Some(id) = self.message(pos, conn, t) else {
            return;
        };
        let run = self.run.get_or_insert(Run {
            start: pos,
            end: next,
            lo: t,
            hi: t,
            channels: BTreeSet::new(),
            first_seq,
            messages: 0,
        });
        run.end = next;
        run.lo = run.lo.min(t);
        run.hi = run.hi.max(t);
        run.channels.insert(id);
        run.messages += 1;
        if run.messages >= RUN_MESSAGES || run.end - run.start >= RUN_BYTES {
            self.flush_run();
        }
    }

    /// The chunk record at `pos`, whose data lies within the file.
    fn chunk(&mut self, pos: u64, head: &Head) {
        let whole = head.data_at + head.data_len - pos;
        let f = head.fields();
        let (Some(compression), Some(size)) = (f.str("compression"), f.u32("size")) else {
            return self.bad(
                pos,
                whole,
                op::CHUNK,
                "chunk without compression or size field".into(),
            );
        };
        let size = u64::from(size);
        let limit = self.options.max_record_bytes;
        let compression = match compression {
            "none" => Compression::None,
            #[cfg(feature = "lz4")]
            "lz4" => Compression::Lz4,
            other => {
                let compression = other.to_owned();
                return self.push(
                    pos,
                    whole,
                    IssueKind::UnsupportedCompression { compression },
                );
            }
        };
        if head.data_len > limit || size > limit {
            let size = head.data_len.max(size);
            return self.push(pos, whole, IssueKind::ChunkTooLarge { size, limit });
        }
        if compression == Compression::None && size != head.data_len {
            self.bad(
                pos,
                0,
                op::CHUNK,
                format!(
                    "uncompressed chunk says {size} bytes but holds {}",
                    head.data_len
                ),
            );
        }
        let data = match chunk_data(self.file, head.data_at, head.data_len, size, compression) {
            Ok(d) => d,
            Err(kind) => return self.push(pos, whole, kind),
        };
        let first_seq = self.seq;
        let (seen, damage) = self.content(&data, pos);
        if let Some((at, d)) = damage {
            self.bad(
                pos,
                (data.len() - at) as u64,
                op::CHUNK,
                format!(
                    "record at byte {at} of the chunk's {} bytes: {}; rest of the chunk skipped",
                    data.len(),
                    describe(&d)
                ),
            );
        }
        let span = Span::Chunk {
            offset: pos,
            data_at: head.data_at,
            data_len: head.data_len,
            size,
            compression,
            first_seq,
        };
        self.push_block(span, seen);
    }

    /// A chunk whose data runs past the end of the file. An uncompressed one is read as far
    /// as its records go; returns the first byte not read.
    fn cut_chunk(&mut self, head: &Head) -> u64 {
        let f = head.fields();
        if f.str("compression") != Some("none") {
            return head.data_at;
        }
        let available = (self.size - head.data_at).min(self.options.max_record_bytes);
        let Ok(data) = read_at(self.file, head.data_at, available) else {
            return head.data_at;
        };
        let first_seq = self.seq;
        let (seen, damage) = self.content(&data, head.data_at);
        let consumed = damage.map_or(data.len(), |(at, _)| at) as u64;
        let span = Span::Records {
            start: head.data_at,
            end: head.data_at + consumed,
            first_seq,
        };
        self.push_block(span, seen);
        head.data_at + consumed
    }

    fn chunk_info(&mut self, fields: &Fields<'_>, data: &[u8]) {
        self.chunk_infos += 1;
        let n = fields.u32("count").unwrap_or(0) as usize;
        for pair in data.chunks_exact(8).take(n) {
            let conn = u32::from_le_bytes([pair[0], pair[1], pair[2], pair[3]]);
            let count = u32::from_le_bytes([pair[4], pair[5], pair[6], pair[7]]);
            *self.listed.entry(conn).or_default() += u64::from(count);
        }
    }

    /// Data of a record that lies within the file, if it is not too large to load.
    fn data(&mut self, pos: u64, head: &Head) -> Option<Vec<u8>> {
        if head.data_len > self.options.max_record_bytes {
            let whole = head.data_at + head.data_len - pos;
            self.bad(
                pos,
                whole,
                head.op,
                format!("{} bytes of data exceed the limit", head.data_len),
            );
            return None;
        }
        read_at(self.file, head.data_at, head.data_len).ok()
    }

    /// After damage at `pos` (`unread`: the first byte not read): resynchronises at the next
    /// plausible record, or reports `damage` for the rest of the file.
    fn recover(&mut self, pos: u64, unread: u64, opcode: u8, damage: Damage) -> Option<u64> {
        self.flush_run();
        if let Some(next) = self.resync(unread.max(pos + 1)) {
            self.push(unread, next - unread, IssueKind::Garbage);
            return Some(next);
        }
        let skipped = self.size - unread;
        let kind = match damage {
            Damage::Truncated {
                declared,
                available,
            } => IssueKind::TruncatedRecord {
                opcode,
                declared,
                available,
            },
            Damage::Malformed(_) => IssueKind::Garbage,
        };
        self.push(if skipped > 0 { unread } else { pos }, skipped, kind);
        None
    }

    fn run_scan(&mut self) {
        let mut pos = MAGIC.len() as u64;
        while pos < self.size {
            let head = match self.head(pos) {
                Ok(h) => h,
                Err(damage) => match self.recover(pos, pos, 0, damage) {
                    Some(next) => {
                        pos = next;
                        continue;
                    }
                    None => break,
                },
            };
            let available = self.size - head.data_at;
            if head.data_len > available {
                self.flush_run();
                let unread = if head.op == op::CHUNK {
                    self.cut_chunk(&head)
                } else {
                    pos
                };
                let damage = Damage::Truncated {
                    declared: head.data_len,
                    available,
                };
                match self.recover(pos, unread, head.op, damage) {
                    Some(next) => {
                        pos = next;
                        continue;
                    }
                    None => break,
                }
            }
            let next = head.data_at + head.data_len;
            match head.op {
                op::MESSAGE => self.loose_message(pos, next, &head.fields()),
                op::CHUNK => {
                    self.flush_run();
                    self.chunk(pos, &head);
                }
                op::CONNECTION => {
                    if let Some(data) = self.data(pos, &head) {
                        self.connection(pos, &head.fields(), &data);
                    }
                }
                op::BAG_HEADER if self.index_pos.is_none() => {
                    self.index_pos = Some(head.fields().u64("index_pos").unwrap_or(0));
                }
                op::CHUNK_INFO => {
                    if let Some(data) = self.data(pos, &head) {
                        self.chunk_info(&head.fields(), &data);
                    }
                }
                // Index data: where each message of a chunk is; the scan finds them itself.
                op::INDEX => {}
                _ => {}
            }
            pos = next;
        }
        self.flush_run();
    }

    /// Problems only the whole file shows: no index (not closed), fewer messages than the
    /// index lists.
    fn check_index(&mut self) {
        match self.index_pos {
            None => self.bad(
                MAGIC.len() as u64,
                0,
                op::BAG_HEADER,
                "no bag header record".into(),
            ),
            Some(p) if p == 0 || p >= self.size => self.push(self.size, 0, IssueKind::NoSummary),
            Some(_) => {}
        }
        if self.chunk_infos == 0 {
            return;
        }
        let listed = std::mem::take(&mut self.listed);
        for (conn, listed) in listed {
            let read = channel_id(conn)
                .and_then(|id| self.counts.get(&id))
                .copied()
                .unwrap_or(0);
            if read < listed {
                let topic = channel_id(conn)
                    .and_then(|id| self.channels.get(&id))
                    .map_or_else(|| format!("connection {conn}"), |c| c.topic.clone());
                self.push(
                    0,
                    0,
                    IssueKind::MessagesLost {
                        topic,
                        listed,
                        read,
                    },
                );
            }
        }
    }
}

/// Whether a record of this op belongs inside a chunk.
fn in_chunk(op: u8) -> bool {
    matches!(op, op::MESSAGE | op::CONNECTION)
}

/// ROS 2 topic names are absolute; a relative ROS 1 name (old recorders stored some, e.g.
/// `right_scan`) is taken in the root namespace, as a ROS 2 node there would resolve it.
fn ros2_topic(ros1: &str) -> String {
    if ros1.starts_with('/') {
        ros1.to_owned()
    } else {
        format!("/{ros1}")
    }
}

fn describe(d: &Damage) -> String {
    match d {
        Damage::Truncated {
            declared,
            available,
        } => format!("declares {declared} bytes, {available} remain"),
        Damage::Malformed(reason) => reason.clone(),
    }
}

impl Ros1File {
    /// Scans the file (which starts with [`MAGIC`]); problems go to `report`.
    pub(crate) fn open(
        file: &File,
        path: &Path,
        size: u64,
        options: ReadOptions,
        report: &mut ReadReport,
    ) -> (Self, FileIndex) {
        let mut scan = Scan {
            file,
            path,
            size,
            options,
            report,
            channels: HashMap::new(),
            schemas: HashMap::new(),
            counts: BTreeMap::new(),
            blocks: Vec::new(),
            start: None,
            end: None,
            seq: 0,
            run: None,
            listed: BTreeMap::new(),
            chunk_infos: 0,
            index_pos: None,
            bad_ids: HashSet::new(),
        };
        scan.run_scan();
        scan.check_index();
        let file = Self {
            path: path.to_path_buf(),
            options,
            schemas: scan.schemas,
            channels: scan.channels.clone(),
        };
        let index = FileIndex {
            channels: scan.channels,
            counts: scan.counts,
            blocks: scan.blocks,
            start: scan.start,
            end: scan.end,
        };
        (file, index)
    }

    /// Loads a block, converting each message to CDR. Damage the scan reported is not
    /// reported again; messages that cannot be converted are skipped and reported.
    pub(crate) fn load(
        &self,
        file: &File,
        span: &Span,
        report: &mut ReadReport,
    ) -> Option<LoadedBlock> {
        let (data, origin, first_seq, chunk) = match *span {
            Span::Chunk {
                offset,
                data_at,
                data_len,
                size,
                compression,
                first_seq,
            } => match chunk_data(file, data_at, data_len, size, compression) {
                Ok(d) => (d, offset, first_seq, true),
                Err(kind) => {
                    report.push(&self.path, offset, data_len, kind);
                    return None;
                }
            },
            Span::Records {
                start,
                end,
                first_seq,
            } => {
                let len = end.saturating_sub(start).min(self.options.max_record_bytes);
                match read_at(file, start, len) {
                    Ok(d) => (d, start, first_seq, false),
                    Err(e) => {
                        report.push(
                            &self.path,
                            start,
                            len,
                            IssueKind::BadRecord {
                                opcode: op::MESSAGE,
                                reason: e.to_string(),
                            },
                        );
                        return None;
                    }
                }
            }
        };
        let (mut recs, _) = records::records(&data);
        if chunk && let Some(stop) = recs.iter().position(|r| !in_chunk(r.op)) {
            // Where the scan stopped too.
            recs.truncate(stop);
        }
        let mut out = Vec::with_capacity(data.len() + data.len() / 8 + 64);
        let mut messages = Vec::new();
        let mut failed: BTreeMap<u16, (u64, String)> = BTreeMap::new();
        let mut seq = first_seq;
        for r in recs.iter().filter(|r| r.op == op::MESSAGE) {
            let (Some(conn), Some(t)) = (r.fields.u32("conn"), r.fields.time("time")) else {
                continue;
            };
            let sequence = seq;
            seq = seq.wrapping_add(1);
            let Some(id) = channel_id(conn) else {
                continue;
            };
            let header = MessageHeader {
                channel_id: id,
                sequence,
                log_time: t,
                publish_time: t,
            };
            match self.convert(id, r, &mut out) {
                Ok(range) => messages.push((header, range)),
                Err(reason) => {
                    let e = failed.entry(id).or_insert((0, reason));
                    e.0 += 1;
                }
            }
        }
        for (id, (messages, reason)) in failed {
            let (topic, type_name) = self.channels.get(&id).map_or_else(
                || (format!("connection {id}"), String::new()),
                |c| (c.topic.clone(), c.type_name.clone()),
            );
            report.push(
                &self.path,
                origin,
                0,
                IssueKind::Ros1Conversion {
                    topic,
                    type_name,
                    messages,
                    reason,
                },
            );
        }
        out.shrink_to_fit();
        Some(LoadedBlock {
            data: Arc::new(out),
            messages,
        })
    }

    /// Appends the CDR form of one message record to `out`; its range there. A message on
    /// a connection no record defines gets an empty range (the reader counts it as unknown).
    fn convert(
        &self,
        id: u16,
        r: &Record<'_>,
        out: &mut Vec<u8>,
    ) -> Result<std::ops::Range<usize>, String> {
        let start = out.len();
        match self.schemas.get(&id) {
            None => Ok(start..start),
            Some(Err(reason)) => Err(format!("definition unusable: {reason}")),
            Some(Ok(schema)) => match convert::to_cdr(schema, r.data, out) {
                Ok(()) => Ok(start..out.len()),
                Err(e) => {
                    out.truncate(start);
                    Err(e.to_string())
                }
            },
        }
    }
}
