//! Errors of the bag library. Damage found inside a bag while reading is not an error but an
//! entry in a [`crate::ReadReport`]; these are the failures that stop an operation.

use std::path::PathBuf;

use swan_msgs::CdrError;

#[derive(Debug, thiserror::Error)]
pub enum BagError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: invalid metadata.yaml: {source}")]
    Metadata {
        path: PathBuf,
        #[source]
        source: serde_yaml_ng::Error,
    },
    #[error("{path}: MCAP writer: {source}")]
    Mcap {
        path: PathBuf,
        #[source]
        source: mcap::McapError,
    },
    #[error("{path} already exists; a bag is never written over an existing path")]
    AlreadyExists { path: PathBuf },
    #[error(
        "{path}: storage identifier {identifier:?} not supported (expected \"mcap\" or \"sqlite3\")"
    )]
    UnsupportedStorage { path: PathBuf, identifier: String },
    #[error(
        "{path}: rosbag2 compression mode {mode:?} format {format:?} not supported \
         (MCAP chunk compression is; rosbag2 file/message compression is not)"
    )]
    UnsupportedCompression {
        path: PathBuf,
        mode: String,
        format: String,
    },
    #[error("{path}: not a bag: {reason}")]
    NotABag { path: PathBuf, reason: String },
    #[error("topic {topic} is already recorded with type {existing}, not {requested}")]
    TopicTypeConflict {
        topic: String,
        existing: String,
        requested: String,
    },
    #[error("topic id {id} was not returned by this writer's add_topic")]
    UnknownTopicId { id: usize },
    #[error("topic name {topic:?} is not a ROS topic name (must start with '/')")]
    BadTopicName { topic: String },
    #[error("time {nanos} ns is before the epoch; MCAP stores unsigned nanoseconds")]
    NegativeTime { nanos: i64 },
    #[error("option {name} = {value} is out of range ({allowed})")]
    BadOption {
        name: &'static str,
        value: String,
        allowed: &'static str,
    },
    #[error("encoding {type_name}: {source}")]
    Encode {
        type_name: String,
        #[source]
        source: CdrError,
    },
    #[error("decoding a message of {topic} ({type_name}): {source}")]
    Decode {
        topic: String,
        type_name: String,
        #[source]
        source: CdrError,
    },
    #[error("message on {topic} has type {found}, not the requested {expected}")]
    TypeMismatch {
        topic: String,
        expected: String,
        found: String,
    },
    #[error("the writer failed earlier ({first}); the bag was closed as far as possible")]
    WriterFailed { first: String },
}

impl BagError {
    pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> BagError {
        let path = path.into();
        move |source| BagError::Io { path, source }
    }
}
