//! What the reader could not read. A damaged bag is read as far as it goes; each part that
//! had to be skipped is listed here with where it was, how much and why.

use std::fmt;
use std::path::PathBuf;

/// Why a part of a bag was skipped.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum IssueKind {
    #[error("no metadata.yaml: the bag's files were found by name")]
    MissingMetadata,
    #[error("metadata.yaml unreadable ({reason}); the bag's files were found by name")]
    MetadataUnreadable { reason: String },
    #[error("file listed in metadata.yaml is missing")]
    MissingFile,
    #[error("not an MCAP file ({reason})")]
    NotMcap { reason: String },
    /// An SQLite (`.db3`) file that is not a readable rosbag2 bag, or a block of it that
    /// could not be read.
    #[error("rosbag2 SQLite file unreadable ({reason})")]
    Db3Unreadable { reason: String },
    #[error("no summary section (file not closed: recording interrupted?); file was scanned")]
    NoSummary,
    #[error("summary section unreadable ({reason}); file was scanned")]
    SummaryUnreadable { reason: String },
    #[error(
        "record (opcode {opcode:#04x}) declares {declared} bytes but only {available} remain: file truncated"
    )]
    TruncatedRecord {
        opcode: u8,
        declared: u64,
        available: u64,
    },
    #[error("unparseable bytes (skipped to the next recognisable chunk)")]
    Garbage,
    #[error("chunk CRC mismatch: saved {saved:#010x}, calculated {calculated:#010x}")]
    BadChunkCrc { saved: u32, calculated: u32 },
    #[error("chunk ({compression}) could not be decompressed: {reason}")]
    Decompress { compression: String, reason: String },
    #[error("chunk compression {compression:?} not supported")]
    UnsupportedCompression { compression: String },
    #[error("chunk of {size} bytes uncompressed exceeds the reader's limit of {limit}")]
    ChunkTooLarge { size: u64, limit: u64 },
    #[error("record (opcode {opcode:#04x}) malformed: {reason}")]
    BadRecord { opcode: u8, reason: String },
    #[error("{topic}: the file's statistics list {listed} message(s), {read} could be read")]
    MessagesLost {
        topic: String,
        listed: u64,
        read: u64,
    },
    #[error("{messages} message(s) on channel {channel_id}, which no channel record defines")]
    UnknownChannel { channel_id: u16, messages: u64 },
    /// ROS 1 messages that could not be converted to CDR with their connection's definition
    /// (data shorter or longer than the definition says, or a definition that does not
    /// parse); the first reason is given.
    #[error("{topic} ({type_name}): {messages} ROS 1 message(s) not converted to CDR: {reason}")]
    Ros1Conversion {
        topic: String,
        type_name: String,
        messages: u64,
        reason: String,
    },
}

/// One skipped part of a bag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Issue {
    pub file: PathBuf,
    /// Byte offset in the file where the problem starts.
    pub offset: u64,
    /// Bytes of the file left unread because of it (0 where nothing was skipped).
    pub skipped_bytes: u64,
    pub kind: IssueKind,
}

impl fmt::Display for Issue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} @ {}: {}",
            self.file.display(),
            self.offset,
            self.kind
        )?;
        if self.skipped_bytes > 0 {
            write!(f, " ({} bytes skipped)", self.skipped_bytes)?;
        }
        Ok(())
    }
}

/// Everything a read skipped. Empty for an intact bag.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ReadReport {
    pub issues: Vec<Issue>,
}

impl ReadReport {
    /// True when nothing was skipped or recovered.
    pub fn is_clean(&self) -> bool {
        self.issues.is_empty()
    }

    /// Total bytes left unread.
    pub fn skipped_bytes(&self) -> u64 {
        self.issues.iter().map(|i| i.skipped_bytes).sum()
    }

    pub(crate) fn push(
        &mut self,
        file: &std::path::Path,
        offset: u64,
        skipped_bytes: u64,
        kind: IssueKind,
    ) {
        self.issues.push(Issue {
            file: file.to_path_buf(),
            offset,
            skipped_bytes,
            kind,
        });
    }
}

impl fmt::Display for ReadReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.issues.is_empty() {
            return writeln!(f, "no problems found");
        }
        for i in &self.issues {
            writeln!(f, "{i}")?;
        }
        Ok(())
    }
}
