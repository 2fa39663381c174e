//! rosbag2-compatible bags with MCAP storage, without middleware: the recorder and player in
//! `swan-ros` hand this crate serialized messages and take them back.
//!
//! - [`BagWriter`]: a bag directory (`metadata.yaml`, `<name>_<n>.mcap`), `ros2` profile,
//!   `ros2msg` schemas, CDR, QoS metadata, zstd chunks, size/duration splits, crash-safe.
//! - [`BagReader`]: bag directories (rosbag2, `rosbags`, this crate; MCAP or SQLite `.db3`
//!   storage) or bare `.mcap`/`.db3` files, and ROS 1 bags (`.bag`, format 2.0: messages
//!   converted to ROS 2 CDR with the definitions the bag carries, `Header.seq` dropped,
//!   types named `pkg/msg/Type`),
//!   in log-time order across split files, with topic and time filters; damaged files are
//!   read as far as they go and what was skipped is listed in a [`ReadReport`].
//! - [`BagInfo`]: what `ros2 bag info` shows.
//! - [`recover`]: rewrites a damaged bag (e.g. cut by power loss) into a clean one.

mod db3;
mod error;
mod info;
mod mcap_file;
pub mod metadata;
mod parse;
pub mod qos;
mod reader;
mod recover;
mod report;
mod ros1;
mod writer;

pub use error::BagError;
pub use info::{BagInfo, TopicInfo};
pub use mcap_file::{Connection, ReadOptions};
pub use metadata::BagMetadata;
pub use qos::QosProfile;
pub use reader::{BagReader, Filter, Message, Messages};
pub use recover::recover;
pub use report::{Issue, IssueKind, ReadReport};
pub use writer::{BagWriter, ChunkCompression, TopicId, TopicSpec, WriterOptions};
