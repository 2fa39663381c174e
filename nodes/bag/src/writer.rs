//! Writing rosbag2 bags with MCAP storage.
//!
//! Crash-safety policy (what a robot that loses power keeps):
//! - Chunks are assembled in memory and reach the file only when complete, so the file is
//!   always a sequence of whole records plus, at worst, one partly written last record.
//! - A chunk is closed when it holds [`WriterOptions::chunk_size_bytes`] or spans
//!   [`WriterOptions::chunk_max_duration_ns`] of log time, and on [`BagWriter::flush`]; after
//!   each closed chunk the file is synced ([`WriterOptions::sync_chunks`]). A power loss
//!   therefore loses at most the open chunk: about one second of data by default.
//! - `metadata.yaml` is replaced atomically when the bag is created, when a topic is added, at
//!   each split and at close, so the directory is always a bag that lists every file.
//! - The reader of this crate recovers a file without summary (the last one, after a crash)
//!   by scanning it; counts in a stale metadata.yaml are not trusted.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use swan_common::Time;
use swan_msgs::RosMessage;

use crate::error::BagError;
use crate::metadata::{
    BagMetadata, FileInformation, METADATA_VERSION, Nanoseconds, NanosecondsSinceEpoch,
    TopicMetadata, TopicWithMessageCount,
};
use crate::qos::{QosProfile, profiles_to_yaml};

/// MCAP record overhead of one message (opcode, length, channel, sequence, two times).
const MESSAGE_RECORD_OVERHEAD: u64 = 1 + 8 + 2 + 4 + 8 + 8;

/// Chunk compression of the MCAP files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChunkCompression {
    None,
    /// zstd; `level` 0 is zstd's default (3). Levels 1..=19.
    Zstd {
        level: u32,
    },
}

/// How the writer chunks, compresses, splits and syncs. Defaults suit a delivery robot's
/// recorder: zstd, 1 MiB chunks closed at least every second, no split.
#[derive(Debug, Clone, PartialEq)]
pub struct WriterOptions {
    /// Chunk compression; default zstd at its default level.
    pub compression: ChunkCompression,
    /// Target uncompressed chunk size, bytes; default 1 MiB. Larger compresses better, loses
    /// more on power loss.
    pub chunk_size_bytes: u64,
    /// A chunk is closed once it spans this much log time, ns; default 1 s. Bounds what a
    /// power loss costs at low data rates.
    pub chunk_max_duration_ns: u64,
    /// Start a new file once the current one reaches this size, bytes (checked when a chunk
    /// is written, so a file may exceed it by one chunk). `None`: no size split.
    pub split_size_bytes: Option<u64>,
    /// Start a new file once the current one spans this much log time, ns. `None`: no split.
    pub split_duration_ns: Option<u64>,
    /// `fdatasync` after each chunk; default true. Off only where the storage cannot afford it.
    pub sync_chunks: bool,
    /// Threads for zstd compression; 0 (default) compresses on the calling thread.
    pub compression_threads: u32,
}

impl Default for WriterOptions {
    fn default() -> Self {
        Self {
            compression: ChunkCompression::Zstd { level: 0 },
            chunk_size_bytes: 1024 * 1024,
            chunk_max_duration_ns: 1_000_000_000,
            split_size_bytes: None,
            split_duration_ns: None,
            sync_chunks: true,
            compression_threads: 0,
        }
    }
}

impl WriterOptions {
    fn validate(&self) -> Result<(), BagError> {
        if let ChunkCompression::Zstd { level } = self.compression
            && level > 19
        {
            return Err(BagError::BadOption {
                name: "compression.level",
                value: level.to_string(),
                allowed: "0..=19",
            });
        }
        if self.chunk_size_bytes == 0 {
            return Err(BagError::BadOption {
                name: "chunk_size_bytes",
                value: "0".into(),
                allowed: ">= 1",
            });
        }
        if let Some(s) = self.split_size_bytes
            && s < 4096
        {
            return Err(BagError::BadOption {
                name: "split_size_bytes",
                value: s.to_string(),
                allowed: ">= 4096",
            });
        }
        if self.split_duration_ns == Some(0) {
            return Err(BagError::BadOption {
                name: "split_duration_ns",
                value: "0".into(),
                allowed: ">= 1",
            });
        }
        Ok(())
    }
}

/// What the writer needs to know about a topic.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicSpec {
    /// Absolute topic name, e.g. `/scan_front`.
    pub name: String,
    /// `pkg/msg/Type`.
    pub type_name: String,
    /// Full `ros2msg` definition text (the type's .msg, then each nested type after a line of
    /// 80 `=` and `MSG: pkg/Type`). Empty when only the type name is known: the schema is then
    /// written with empty text, readable as raw bytes but not decodable by generic tools.
    pub definition: String,
    /// The publishers' offered QoS profiles.
    pub qos: Vec<QosProfile>,
    /// `RIHS01_...` if known, else empty.
    pub type_description_hash: String,
}

impl TopicSpec {
    /// A topic of a message type this stack knows.
    pub fn for_message<M: RosMessage>(name: &str, qos: Vec<QosProfile>) -> Self {
        Self {
            name: name.to_owned(),
            type_name: M::type_name(),
            definition: M::definition(),
            qos,
            type_description_hash: String::new(),
        }
    }
}

/// Handle of a topic added to a [`BagWriter`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct TopicId(usize);

#[derive(Debug)]
struct TopicEntry {
    spec: TopicSpec,
    qos_yaml: String,
    message_count: u64,
    sequence: u32,
    /// Channel id in the open file.
    channel_id: u16,
}

/// The open MCAP file.
struct OpenFile {
    mcap: mcap::Writer<BufWriter<File>>,
    /// A second handle on the same file, for syncing and measuring it while `mcap` owns the
    /// buffered writer.
    handle: File,
    path: PathBuf,
    relative: String,
    start_ns: Option<u64>,
    end_ns: u64,
    message_count: u64,
    /// Uncompressed bytes in the open chunk, and the log time of its first message.
    chunk_bytes: u64,
    chunk_first_ns: Option<u64>,
}

impl std::fmt::Debug for OpenFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OpenFile")
            .field("path", &self.path)
            .field("message_count", &self.message_count)
            .finish_non_exhaustive()
    }
}

/// Writes a rosbag2 bag: a directory with `metadata.yaml` and `<name>_<n>.mcap` files.
///
/// Messages are written as received (serialized CDR), in any order; readers order them by log
/// time. Dropping the writer closes it as [`BagWriter::close`] does, ignoring errors.
#[derive(Debug)]
pub struct BagWriter {
    dir: PathBuf,
    stem: String,
    options: WriterOptions,
    topics: Vec<TopicEntry>,
    by_name: HashMap<String, TopicId>,
    file: Option<OpenFile>,
    closed_files: Vec<FileInformation>,
    next_index: usize,
    failed: Option<String>,
    closed: bool,
    scratch: Vec<u8>,
}

fn to_u64(t: Time) -> Result<u64, BagError> {
    u64::try_from(t.nanos).map_err(|_| BagError::NegativeTime { nanos: t.nanos })
}

impl BagWriter {
    /// Creates the bag directory `dir` (which must not exist, as with `ros2 bag record -o`)
    /// and its first file.
    pub fn create(dir: impl AsRef<Path>, options: WriterOptions) -> Result<Self, BagError> {
        options.validate()?;
        let dir = dir.as_ref().to_path_buf();
        if dir.exists() {
            return Err(BagError::AlreadyExists { path: dir });
        }
        std::fs::create_dir_all(&dir).map_err(BagError::io(&dir))?;
        let stem = dir
            .file_name()
            .and_then(|s| s.to_str())
            .filter(|s| !s.is_empty())
            .unwrap_or("bag")
            .to_owned();
        let mut w = Self {
            dir,
            stem,
            options,
            topics: Vec::new(),
            by_name: HashMap::new(),
            file: None,
            closed_files: Vec::new(),
            next_index: 0,
            failed: None,
            closed: false,
            scratch: Vec::new(),
        };
        w.open_next_file()?;
        w.write_metadata()?;
        Ok(w)
    }

    /// The bag directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Adds a topic (idempotent for the same name and type) and returns its handle.
    pub fn add_topic(&mut self, spec: TopicSpec) -> Result<TopicId, BagError> {
        self.check_usable()?;
        if !spec.name.starts_with('/') {
            return Err(BagError::BadTopicName { topic: spec.name });
        }
        if let Some(&id) = self.by_name.get(&spec.name) {
            let existing = &self.topics[id.0].spec;
            if existing.type_name != spec.type_name {
                return Err(BagError::TopicTypeConflict {
                    topic: spec.name,
                    existing: existing.type_name.clone(),
                    requested: spec.type_name,
                });
            }
            return Ok(id);
        }
        let id = TopicId(self.topics.len());
        let mut entry = TopicEntry {
            qos_yaml: profiles_to_yaml(&spec.qos),
            spec,
            message_count: 0,
            sequence: 0,
            channel_id: 0,
        };
        let file = self.file.as_mut().ok_or_else(|| BagError::WriterFailed {
            first: "no open file".into(),
        })?;
        let r = register(file, &mut entry);
        self.guard(r)?;
        self.by_name.insert(entry.spec.name.clone(), id);
        self.topics.push(entry);
        self.write_metadata()?;
        Ok(id)
    }

    /// Writes one serialized message (CDR with its encapsulation header) as received.
    /// `log_time` is when the recorder received it, `publish_time` when it was published (the
    /// source timestamp, or `log_time` if unknown).
    pub fn write_raw(
        &mut self,
        topic: TopicId,
        log_time: Time,
        publish_time: Time,
        cdr: &[u8],
    ) -> Result<(), BagError> {
        self.check_usable()?;
        let log_ns = to_u64(log_time)?;
        let pub_ns = to_u64(publish_time)?;
        if topic.0 >= self.topics.len() {
            return Err(BagError::UnknownTopicId { id: topic.0 });
        }
        if let (Some(limit), Some(f)) = (self.options.split_duration_ns, &self.file)
            && let Some(start) = f.start_ns
            && log_ns.saturating_sub(start) >= limit
        {
            self.split()?;
        }
        let entry = &mut self.topics[topic.0];
        let Some(file) = self.file.as_mut() else {
            return Err(BagError::WriterFailed {
                first: "no open file".into(),
            });
        };
        let header = mcap::records::MessageHeader {
            channel_id: entry.channel_id,
            sequence: entry.sequence,
            log_time: log_ns,
            publish_time: pub_ns,
        };
        let r = file
            .mcap
            .write_to_known_channel(&header, cdr)
            .map_err(|source| BagError::Mcap {
                path: file.path.clone(),
                source,
            });
        self.guard(r)?;
        let entry = &mut self.topics[topic.0];
        entry.sequence = entry.sequence.wrapping_add(1);
        entry.message_count += 1;
        let Some(file) = self.file.as_mut() else {
            return Ok(());
        };
        file.message_count += 1;
        file.start_ns = Some(file.start_ns.map_or(log_ns, |s| s.min(log_ns)));
        file.end_ns = file.end_ns.max(log_ns);
        file.chunk_bytes += cdr.len() as u64 + MESSAGE_RECORD_OVERHEAD;
        let first = *file.chunk_first_ns.get_or_insert(log_ns);
        if file.chunk_bytes >= self.options.chunk_size_bytes
            || log_ns.saturating_sub(first) >= self.options.chunk_max_duration_ns
        {
            self.end_chunk()?;
        }
        Ok(())
    }

    /// Encodes and writes a message; the topic is added on first use with `qos` (ignored
    /// afterwards). `publish_time` is taken equal to `log_time`.
    pub fn write<M: RosMessage>(
        &mut self,
        topic: &str,
        qos: &[QosProfile],
        log_time: Time,
        msg: &M,
    ) -> Result<(), BagError> {
        let id = match self.by_name.get(topic) {
            Some(&id) => {
                let existing = &self.topics[id.0].spec.type_name;
                if *existing != M::type_name() {
                    return Err(BagError::TopicTypeConflict {
                        topic: topic.to_owned(),
                        existing: existing.clone(),
                        requested: M::type_name(),
                    });
                }
                id
            }
            None => self.add_topic(TopicSpec::for_message::<M>(topic, qos.to_vec()))?,
        };
        let mut buf = std::mem::take(&mut self.scratch);
        let r = swan_msgs::encode_into(msg, &mut buf).map_err(|source| BagError::Encode {
            type_name: M::type_name(),
            source,
        });
        let r = r.and_then(|()| self.write_raw(id, log_time, log_time, &buf));
        self.scratch = buf;
        r
    }

    /// Writes the open chunk to the file and syncs it (per the options). A recorder calls this
    /// on a timer so that a quiet period does not leave messages only in memory.
    pub fn flush(&mut self) -> Result<(), BagError> {
        self.check_usable()?;
        self.end_chunk()
    }

    /// Finishes the open file (summary, footer), writes the final metadata.yaml and returns it.
    pub fn close(mut self) -> Result<BagMetadata, BagError> {
        self.close_inner()
    }

    fn close_inner(&mut self) -> Result<BagMetadata, BagError> {
        if self.closed {
            return self.metadata();
        }
        self.closed = true;
        let finish = self.finish_file();
        // The metadata is written even if finishing failed, so the directory lists the file.
        let meta = self.write_metadata();
        finish?;
        if let Some(first) = &self.failed {
            return Err(BagError::WriterFailed {
                first: first.clone(),
            });
        }
        meta
    }

    fn check_usable(&self) -> Result<(), BagError> {
        match (&self.failed, self.closed) {
            (Some(first), _) => Err(BagError::WriterFailed {
                first: first.clone(),
            }),
            (None, true) => Err(BagError::WriterFailed {
                first: "writer already closed".into(),
            }),
            _ => Ok(()),
        }
    }

    /// Remembers the first failure: the MCAP writer cannot continue after one.
    fn guard<T>(&mut self, r: Result<T, BagError>) -> Result<T, BagError> {
        if let Err(e) = &r
            && self.failed.is_none()
        {
            self.failed = Some(e.to_string());
        }
        r
    }

    fn end_chunk(&mut self) -> Result<(), BagError> {
        let Some(file) = self.file.as_mut() else {
            return Ok(());
        };
        if file.chunk_first_ns.is_none() {
            return Ok(());
        }
        file.chunk_bytes = 0;
        file.chunk_first_ns = None;
        let path = file.path.clone();
        let mut r = file.mcap.flush().map_err(|source| BagError::Mcap {
            path: path.clone(),
            source,
        });
        if r.is_ok() && self.options.sync_chunks {
            r = file.handle.sync_data().map_err(BagError::io(&path));
        }
        let len = match self.options.split_size_bytes {
            Some(_) => Some(file.handle.metadata().map_err(BagError::io(&path))),
            None => None,
        };
        self.guard(r)?;
        if let (Some(limit), Some(len)) = (self.options.split_size_bytes, len) {
            let len = self.guard(len)?.len();
            if len >= limit {
                self.split()?;
            }
        }
        Ok(())
    }

    fn split(&mut self) -> Result<(), BagError> {
        self.finish_file()?;
        self.open_next_file()?;
        self.write_metadata().map(drop)
    }

    fn open_next_file(&mut self) -> Result<(), BagError> {
        let relative = format!("{}_{}.mcap", self.stem, self.next_index);
        let path = self.dir.join(&relative);
        let handle = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
            .map_err(BagError::io(&path));
        let handle = self.guard(handle)?;
        let writer_handle = handle.try_clone().map_err(BagError::io(&path));
        let writer_handle = self.guard(writer_handle)?;
        let compression = match self.options.compression {
            ChunkCompression::None => None,
            ChunkCompression::Zstd { .. } => Some(mcap::Compression::Zstd),
        };
        let level = match self.options.compression {
            ChunkCompression::Zstd { level } => level,
            ChunkCompression::None => 0,
        };
        let opts = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("swan-bag/", env!("CARGO_PKG_VERSION")))
            .compression(compression)
            .compression_level(level)
            .compression_threads(self.options.compression_threads)
            // Chunks are closed by this writer (size, duration, flush), never by mcap, so
            // that each closed chunk can be synced.
            .chunk_size(None)
            // Buffers each chunk in memory: a chunk is on disk whole or not at all.
            .disable_seeking(true);
        let mcap = opts
            .create(BufWriter::new(writer_handle))
            .map_err(|source| BagError::Mcap {
                path: path.clone(),
                source,
            });
        let mcap = self.guard(mcap)?;
        let mut file = OpenFile {
            mcap,
            handle,
            path,
            relative,
            start_ns: None,
            end_ns: 0,
            message_count: 0,
            chunk_bytes: 0,
            chunk_first_ns: None,
        };
        // Every file carries every topic, as rosbag2 does, so each file reads on its own.
        let mut r = Ok(());
        for entry in &mut self.topics {
            r = register(&mut file, entry);
            if r.is_err() {
                break;
            }
        }
        self.guard(r)?;
        self.next_index += 1;
        self.file = Some(file);
        Ok(())
    }

    fn finish_file(&mut self) -> Result<(), BagError> {
        let Some(mut file) = self.file.take() else {
            return Ok(());
        };
        let info = file_information(&file);
        self.closed_files.push(info);
        let path = file.path.clone();
        let meta_text = self.metadata().and_then(|m| {
            m.to_yaml().map_err(|source| BagError::Metadata {
                path: path.clone(),
                source,
            })
        });
        let mcap_err = |source| BagError::Mcap {
            path: path.clone(),
            source,
        };
        let r = meta_text.and_then(|text| {
            // rosbag2 stores the bag's metadata inside each file too, so a lone .mcap still
            // describes its bag.
            file.mcap
                .write_metadata(&mcap::records::Metadata {
                    name: "rosbag2".into(),
                    metadata: BTreeMap::from([("serialized_metadata".to_owned(), text)]),
                })
                .map_err(mcap_err)?;
            file.mcap.finish().map_err(mcap_err)?;
            let mut inner = file.mcap.into_inner();
            std::io::Write::flush(&mut inner).map_err(BagError::io(&path))?;
            file.handle.sync_all().map_err(BagError::io(&path))
        });
        self.guard(r)
    }

    /// The metadata as of now (the open file included).
    fn metadata(&self) -> Result<BagMetadata, BagError> {
        let mut files = self.closed_files.clone();
        if let Some(f) = &self.file {
            files.push(file_information(f));
        }
        let with_messages = files.iter().filter(|f| f.message_count > 0);
        let start = with_messages
            .clone()
            .map(|f| f.starting_time.nanoseconds_since_epoch)
            .min();
        let end = with_messages
            .map(|f| f.starting_time.nanoseconds_since_epoch + f.duration.nanoseconds)
            .max();
        let (start, duration) = match (start, end) {
            (Some(s), Some(e)) => (s, e - s),
            _ => (0, 0),
        };
        Ok(BagMetadata {
            version: METADATA_VERSION,
            storage_identifier: "mcap".into(),
            duration: Nanoseconds {
                nanoseconds: duration,
            },
            starting_time: NanosecondsSinceEpoch {
                nanoseconds_since_epoch: start,
            },
            message_count: files.iter().map(|f| f.message_count).sum(),
            topics_with_message_count: self
                .topics
                .iter()
                .map(|t| TopicWithMessageCount {
                    topic_metadata: TopicMetadata {
                        name: t.spec.name.clone(),
                        type_name: t.spec.type_name.clone(),
                        serialization_format: "cdr".into(),
                        offered_qos_profiles: t.spec.qos.clone(),
                        type_description_hash: t.spec.type_description_hash.clone(),
                    },
                    message_count: t.message_count,
                })
                .collect(),
            compression_format: String::new(),
            compression_mode: String::new(),
            relative_file_paths: files.iter().map(|f| f.path.clone()).collect(),
            files,
            custom_data: None,
            ros_distro: "jazzy".into(),
        })
    }

    fn write_metadata(&mut self) -> Result<BagMetadata, BagError> {
        let m = self.metadata()?;
        let r = m.write_atomic(&self.dir);
        self.guard(r)?;
        Ok(m)
    }
}

fn file_information(f: &OpenFile) -> FileInformation {
    let start = f.start_ns.unwrap_or(0);
    FileInformation {
        path: f.relative.clone(),
        starting_time: NanosecondsSinceEpoch {
            nanoseconds_since_epoch: start,
        },
        duration: Nanoseconds {
            nanoseconds: f.end_ns.saturating_sub(start),
        },
        message_count: f.message_count,
    }
}

/// Adds a topic's schema and channel to a file.
fn register(file: &mut OpenFile, entry: &mut TopicEntry) -> Result<(), BagError> {
    let mcap_err = |source| BagError::Mcap {
        path: file.path.clone(),
        source,
    };
    let schema_id = file
        .mcap
        .add_schema(
            &entry.spec.type_name,
            "ros2msg",
            entry.spec.definition.as_bytes(),
        )
        .map_err(mcap_err)?;
    let mut metadata = BTreeMap::new();
    metadata.insert("offered_qos_profiles".to_owned(), entry.qos_yaml.clone());
    if !entry.spec.type_description_hash.is_empty() {
        metadata.insert(
            "topic_type_hash".to_owned(),
            entry.spec.type_description_hash.clone(),
        );
    }
    let channel_id = file
        .mcap
        .add_channel(schema_id, &entry.spec.name, "cdr", &metadata)
        .map_err(|source| BagError::Mcap {
            path: file.path.clone(),
            source,
        })?;
    entry.channel_id = channel_id;
    Ok(())
}

impl Drop for BagWriter {
    fn drop(&mut self) {
        // Errors cannot be reported from drop; close() is the way to see them.
        let _ = self.close_inner();
    }
}
