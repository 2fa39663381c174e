//! Reading bags: a rosbag2 directory (with or without metadata.yaml) or a bare `.mcap`.

use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use swan_common::Time;
use swan_msgs::RosMessage;

use crate::error::BagError;
use crate::mcap_file::{Block, Connection, McapFile, OpenFailure, ReadOptions};
use crate::metadata::{BagMetadata, METADATA_FILE};
use crate::report::{IssueKind, ReadReport};

fn to_time(ns: u64) -> Time {
    Time::from_nanos(i64::try_from(ns).unwrap_or(i64::MAX))
}

fn to_ns(t: Time) -> u64 {
    u64::try_from(t.nanos).unwrap_or(0)
}

/// Which messages to read. The default reads everything.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Filter {
    /// Only these topics (`None`: all).
    pub topics: Option<HashSet<String>>,
    /// Only messages logged at or after this time.
    pub start: Option<Time>,
    /// Only messages logged at or before this time.
    pub end: Option<Time>,
}

impl Filter {
    pub fn all() -> Self {
        Self::default()
    }

    #[must_use]
    pub fn topics<I: IntoIterator<Item = S>, S: Into<String>>(mut self, topics: I) -> Self {
        self.topics = Some(topics.into_iter().map(Into::into).collect());
        self
    }

    /// Log-time window, both ends inclusive.
    #[must_use]
    pub fn window(mut self, start: Option<Time>, end: Option<Time>) -> Self {
        self.start = start;
        self.end = end;
        self
    }

    fn wants_topic(&self, topic: &str) -> bool {
        self.topics.as_ref().is_none_or(|t| t.contains(topic))
    }
}

/// One message as stored: its connection, times and serialized CDR bytes.
#[derive(Debug, Clone)]
pub struct Message {
    pub connection: Arc<Connection>,
    pub sequence: u32,
    /// When the recorder received it.
    pub log_time: Time,
    /// When it was published (as the recorder knew it).
    pub publish_time: Time,
    buf: Arc<Vec<u8>>,
    range: std::ops::Range<usize>,
}

impl Message {
    pub fn topic(&self) -> &str {
        &self.connection.topic
    }

    /// The serialized message (CDR, encapsulation header included).
    pub fn data(&self) -> &[u8] {
        self.buf.get(self.range.clone()).unwrap_or(&[])
    }

    /// Decodes the message as `M`, after checking that the bag's type name is `M`'s.
    pub fn decode<M: RosMessage>(&self) -> Result<M, BagError> {
        let found = &self.connection.type_name;
        let expected = M::type_name();
        // Some writers store `pkg/Type` without the `msg` namespace.
        let short = format!("{}/{}", M::PACKAGE, M::NAME);
        if *found != expected && *found != short {
            return Err(BagError::TypeMismatch {
                topic: self.connection.topic.clone(),
                expected,
                found: found.clone(),
            });
        }
        swan_msgs::decode::<M>(self.data()).map_err(|source| BagError::Decode {
            topic: self.connection.topic.clone(),
            type_name: found.clone(),
            source,
        })
    }
}

/// An open bag.
#[derive(Debug)]
pub struct BagReader {
    path: PathBuf,
    metadata: Option<BagMetadata>,
    files: Vec<McapFile>,
    report: ReadReport,
}

/// File index from a name like `bag_12.mcap`, so that `_10` sorts after `_9`.
fn split_index(path: &Path) -> (u64, String) {
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or_default()
        .to_owned();
    let n = stem
        .rsplit_once('_')
        .and_then(|(_, n)| n.parse().ok())
        .unwrap_or(u64::MAX);
    (n, stem)
}

impl BagReader {
    /// Opens a bag directory or a single `.mcap`, `.db3` or ROS 1 `.bag` file (recognised
    /// by content) with default limits.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, BagError> {
        Self::open_with(path, ReadOptions::default())
    }

    pub fn open_with(path: impl AsRef<Path>, options: ReadOptions) -> Result<Self, BagError> {
        let path = path.as_ref().to_path_buf();
        let mut report = ReadReport::default();
        let meta_err = BagError::io(&path);
        let kind = std::fs::metadata(&path).map_err(meta_err)?;
        let (metadata, paths) = if kind.is_dir() {
            Self::find_files(&path, &mut report)?
        } else {
            (None, vec![path.clone()])
        };
        let mut files = Vec::new();
        for p in &paths {
            match McapFile::open(p, options, &mut report) {
                Ok(f) => files.push(f),
                Err(OpenFailure::Db3(reason)) => {
                    let size = std::fs::metadata(p).map(|m| m.len()).unwrap_or(0);
                    report.push(p, 0, size, IssueKind::Db3Unreadable { reason })
                }
                Err(OpenFailure::Io(e)) if e.kind() == std::io::ErrorKind::NotFound => {
                    report.push(p, 0, 0, IssueKind::MissingFile)
                }
                Err(OpenFailure::Io(e)) => report.push(
                    p,
                    0,
                    0,
                    IssueKind::NotMcap {
                        reason: e.to_string(),
                    },
                ),
                Err(OpenFailure::NotMcap(reason)) => {
                    let size = std::fs::metadata(p).map(|m| m.len()).unwrap_or(0);
                    report.push(p, 0, size, IssueKind::NotMcap { reason })
                }
            }
        }
        if files.is_empty() {
            return Err(BagError::NotABag {
                path,
                reason: format!(
                    "no readable storage file (MCAP, SQLite or ROS 1 bag): {}",
                    report.to_string().trim_end()
                ),
            });
        }
        Ok(Self {
            path,
            metadata,
            files,
            report,
        })
    }

    #[allow(clippy::type_complexity)]
    fn find_files(
        dir: &Path,
        report: &mut ReadReport,
    ) -> Result<(Option<BagMetadata>, Vec<PathBuf>), BagError> {
        let meta_path = dir.join(METADATA_FILE);
        let metadata = if meta_path.exists() {
            match BagMetadata::read(dir) {
                Ok(m) => Some(m),
                Err(e) => {
                    report.push(
                        &meta_path,
                        0,
                        0,
                        IssueKind::MetadataUnreadable {
                            reason: e.to_string(),
                        },
                    );
                    None
                }
            }
        } else {
            report.push(&meta_path, 0, 0, IssueKind::MissingMetadata);
            None
        };
        if let Some(m) = &metadata {
            match m.storage_identifier.as_str() {
                "mcap" | "sqlite3" => {}
                other => {
                    return Err(BagError::UnsupportedStorage {
                        path: dir.into(),
                        identifier: other.into(),
                    });
                }
            }
            let mode = m.compression_mode.to_ascii_lowercase();
            if !(mode.is_empty() || mode == "none") {
                return Err(BagError::UnsupportedCompression {
                    path: dir.into(),
                    mode: m.compression_mode.clone(),
                    format: m.compression_format.clone(),
                });
            }
            let paths = m
                .relative_file_paths
                .iter()
                .map(|rel| {
                    let direct = dir.join(rel);
                    // Older rosbag2 versions wrote paths that include the bag directory.
                    match Path::new(rel).file_name() {
                        Some(name) if !direct.exists() => dir.join(name),
                        _ => direct,
                    }
                })
                .collect();
            return Ok((metadata, paths));
        }
        let entries = std::fs::read_dir(dir).map_err(BagError::io(dir))?;
        let mut mcaps = Vec::new();
        for e in entries.flatten() {
            let p = e.path();
            if matches!(p.extension().and_then(|e| e.to_str()), Some("mcap" | "db3")) {
                mcaps.push(p);
            }
        }
        if mcaps.is_empty() {
            return Err(BagError::NotABag {
                path: dir.into(),
                reason: "no metadata.yaml and no .mcap or .db3 file".into(),
            });
        }
        mcaps.sort_by_key(|p| split_index(p));
        Ok((None, mcaps))
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The bag's metadata.yaml, if it had a readable one.
    pub fn metadata(&self) -> Option<&BagMetadata> {
        self.metadata.as_ref()
    }

    /// Problems found while opening (missing files, missing summaries, damaged chunks found
    /// while scanning). Problems found while reading messages are in [`Messages::report`].
    pub fn report(&self) -> &ReadReport {
        &self.report
    }

    /// Paths and sizes of the storage files that could be opened.
    pub fn files(&self) -> Vec<(PathBuf, u64)> {
        self.files
            .iter()
            .map(|f| (f.path.clone(), f.size))
            .collect()
    }

    /// rosbag2's storage identifier for the files: `sqlite3` when every file is a `.db3`
    /// database, `rosbag1` when every file is a ROS 1 bag, else `mcap`.
    pub fn storage_identifier(&self) -> &'static str {
        if self.files.iter().all(McapFile::is_ros1) {
            "rosbag1"
        } else if self.files.iter().all(McapFile::is_db3) {
            "sqlite3"
        } else {
            "mcap"
        }
    }

    /// The bag's connections, one per topic and type, in order of first appearance.
    pub fn connections(&self) -> Vec<Arc<Connection>> {
        let mut seen = HashSet::new();
        let mut out = Vec::new();
        for f in &self.files {
            let mut ids: Vec<_> = f.channels.keys().copied().collect();
            ids.sort_unstable();
            for id in ids {
                let c = &f.channels[&id];
                if seen.insert((c.topic.clone(), c.type_name.clone())) {
                    out.push(c.clone());
                }
            }
        }
        out
    }

    /// Message counts per (topic, type), from the files' statistics or from the scan.
    pub(crate) fn counts(&self) -> BTreeMap<(String, String), u64> {
        let mut out = BTreeMap::new();
        for f in &self.files {
            for (id, n) in &f.counts {
                if let Some(c) = f.channels.get(id) {
                    *out.entry((c.topic.clone(), c.type_name.clone()))
                        .or_default() += n;
                }
            }
        }
        out
    }

    /// First and last log time over all files.
    pub(crate) fn time_bounds(&self) -> Option<(Time, Time)> {
        let start = self.files.iter().filter_map(|f| f.start).min()?;
        let end = self.files.iter().filter_map(|f| f.end).max()?;
        Some((to_time(start), to_time(end)))
    }

    /// Iterates the messages passing `filter` in log-time order across all files (ties keep
    /// file order).
    pub fn messages(&mut self, filter: &Filter) -> Messages<'_> {
        let lo = filter.start.map_or(0, to_ns);
        let hi = filter.end.map_or(u64::MAX, to_ns);
        let mut blocks = Vec::new();
        for (fi, f) in self.files.iter().enumerate() {
            let wanted: HashSet<u16> = f
                .channels
                .iter()
                .filter(|(_, c)| filter.wants_topic(&c.topic))
                .map(|(&id, _)| id)
                .collect();
            for b in &f.blocks {
                // Block times from a damaged file may be wrong; only skip on an ordered range.
                let ordered = b.start <= b.end;
                if ordered && (b.end < lo || b.start > hi) {
                    continue;
                }
                if !b.channels.is_empty() && !b.channels.iter().any(|c| wanted.contains(c)) {
                    continue;
                }
                blocks.push((fi, b.clone()));
            }
        }
        // Stable: equal start times keep file and offset order.
        blocks.sort_by_key(|(_, b)| if b.start <= b.end { b.start } else { 0 });
        Messages {
            files: &mut self.files,
            filter: filter.clone(),
            lo,
            hi,
            blocks,
            next_block: 0,
            heap: BinaryHeap::new(),
            unknown: BTreeMap::new(),
            loaded: BTreeMap::new(),
            report: ReadReport::default(),
            finished: false,
        }
    }
}

struct Pending {
    key: (u64, usize, usize),
    msg: Message,
}

impl PartialEq for Pending {
    fn eq(&self, other: &Self) -> bool {
        self.key == other.key
    }
}
impl Eq for Pending {}
impl PartialOrd for Pending {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Pending {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.key.cmp(&other.key)
    }
}

/// Messages of a bag in log-time order. Blocks (chunks) are loaded lazily, in order of their
/// start time, so memory holds only the chunks whose time ranges overlap.
pub struct Messages<'a> {
    files: &'a mut Vec<McapFile>,
    filter: Filter,
    lo: u64,
    hi: u64,
    blocks: Vec<(usize, Block)>,
    next_block: usize,
    heap: BinaryHeap<Reverse<Pending>>,
    unknown: BTreeMap<(usize, u16), u64>,
    /// Messages loaded per (file, channel), to compare with the files' statistics.
    loaded: BTreeMap<(usize, u16), u64>,
    report: ReadReport,
    finished: bool,
}

impl std::fmt::Debug for Messages<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Messages")
            .field("blocks", &self.blocks.len())
            .field("next_block", &self.next_block)
            .field("pending", &self.heap.len())
            .finish_non_exhaustive()
    }
}

impl Messages<'_> {
    /// What had to be skipped so far (complete once the iterator is exhausted).
    pub fn report(&self) -> &ReadReport {
        &self.report
    }

    fn load_block(&mut self, seq: usize) {
        let (fi, block) = &self.blocks[seq];
        let fi = *fi;
        let Some(file) = self.files.get_mut(fi) else {
            return;
        };
        let Some(loaded) = file.load(&block.kind, &mut self.report) else {
            return;
        };
        for (i, (h, range)) in loaded.messages.into_iter().enumerate() {
            *self.loaded.entry((fi, h.channel_id)).or_default() += 1;
            if h.log_time < self.lo || h.log_time > self.hi {
                continue;
            }
            let Some(conn) = file.channels.get(&h.channel_id) else {
                *self.unknown.entry((fi, h.channel_id)).or_default() += 1;
                continue;
            };
            if !self.filter.wants_topic(&conn.topic) {
                continue;
            }
            let msg = Message {
                connection: conn.clone(),
                sequence: h.sequence,
                log_time: to_time(h.log_time),
                publish_time: to_time(h.publish_time),
                buf: loaded.data.clone(),
                range,
            };
            self.heap.push(Reverse(Pending {
                key: (h.log_time, seq, i),
                msg,
            }));
        }
    }

    fn finish(&mut self) {
        if self.finished {
            return;
        }
        self.finished = true;
        // Only a full read can be compared with the statistics: filters skip whole chunks.
        let full = self.filter.topics.is_none() && self.lo == 0 && self.hi == u64::MAX;
        if full {
            for (fi, f) in self.files.iter().enumerate() {
                if !f.has_summary {
                    continue;
                }
                for (&id, &listed) in &f.counts {
                    let read = self.loaded.get(&(fi, id)).copied().unwrap_or(0);
                    if read < listed {
                        let topic = f
                            .channels
                            .get(&id)
                            .map_or_else(|| format!("channel {id}"), |c| c.topic.clone());
                        self.report.push(
                            &f.path,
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
        for (&(fi, channel_id), &messages) in &self.unknown {
            if let Some(f) = self.files.get(fi) {
                self.report.push(
                    &f.path,
                    0,
                    0,
                    IssueKind::UnknownChannel {
                        channel_id,
                        messages,
                    },
                );
            }
        }
    }
}

impl Iterator for Messages<'_> {
    type Item = Message;

    fn next(&mut self) -> Option<Message> {
        loop {
            let next_start = self
                .blocks
                .get(self.next_block)
                .map(|(_, b)| if b.start <= b.end { b.start } else { 0 });
            let top = self.heap.peek().map(|p| p.0.key.0);
            match (top, next_start) {
                (Some(t), Some(s)) if t < s => break,
                (Some(_), None) => break,
                (_, Some(_)) => {
                    let seq = self.next_block;
                    self.next_block += 1;
                    self.load_block(seq);
                }
                (None, None) => {
                    self.finish();
                    return None;
                }
            }
        }
        self.heap.pop().map(|p| p.0.msg)
    }
}
