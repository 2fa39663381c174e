//! rosbag2's `metadata.yaml` (`rosbag2_bagfile_information`), versions up to 9.
//!
//! Written by the writer in the version 9 layout; read leniently (missing optional keys take
//! their defaults, unknown keys are ignored) because rosbag2, rosbags and other tools each
//! write a slightly different subset.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::BagError;
use crate::qos::{self, QosProfile};

/// The metadata.yaml version this crate writes (rosbag2 Jazzy).
pub const METADATA_VERSION: u32 = 9;
/// The file name of a bag's metadata.
pub const METADATA_FILE: &str = "metadata.yaml";

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Nanoseconds {
    pub nanoseconds: u64,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct NanosecondsSinceEpoch {
    pub nanoseconds_since_epoch: u64,
}

/// `topic_metadata` of one topic.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopicMetadata {
    pub name: String,
    /// `pkg/msg/Type`.
    #[serde(rename = "type")]
    pub type_name: String,
    pub serialization_format: String,
    #[serde(
        default,
        serialize_with = "serialize_qos",
        deserialize_with = "deserialize_qos"
    )]
    pub offered_qos_profiles: Vec<QosProfile>,
    /// `RIHS01_<sha256>` when the writer knew it; empty otherwise.
    #[serde(default)]
    pub type_description_hash: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopicWithMessageCount {
    pub topic_metadata: TopicMetadata,
    pub message_count: u64,
}

/// One storage file's entry in `files`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FileInformation {
    pub path: String,
    pub starting_time: NanosecondsSinceEpoch,
    pub duration: Nanoseconds,
    pub message_count: u64,
}

/// The contents of `rosbag2_bagfile_information`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BagMetadata {
    pub version: u32,
    pub storage_identifier: String,
    pub duration: Nanoseconds,
    pub starting_time: NanosecondsSinceEpoch,
    pub message_count: u64,
    #[serde(default)]
    pub topics_with_message_count: Vec<TopicWithMessageCount>,
    /// rosbag2's own compressor (`zstd` in file or message mode). Empty for this crate's bags:
    /// their compression is MCAP chunk compression, which is invisible at this level.
    #[serde(default)]
    pub compression_format: String,
    #[serde(default)]
    pub compression_mode: String,
    pub relative_file_paths: Vec<String>,
    #[serde(default)]
    pub files: Vec<FileInformation>,
    #[serde(default)]
    pub custom_data: Option<std::collections::BTreeMap<String, String>>,
    #[serde(default)]
    pub ros_distro: String,
}

#[derive(Debug, Serialize, Deserialize)]
struct MetadataFile {
    rosbag2_bagfile_information: BagMetadata,
}

fn serialize_qos<S: serde::Serializer>(p: &[QosProfile], s: S) -> Result<S::Ok, S::Error> {
    p.serialize(s)
}

fn deserialize_qos<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<QosProfile>, D::Error> {
    let value = serde_yaml_ng::Value::deserialize(d)?;
    qos::profiles_from_value(value).map_err(serde::de::Error::custom)
}

impl BagMetadata {
    /// Parses a metadata.yaml text.
    pub fn from_yaml(text: &str) -> Result<Self, serde_yaml_ng::Error> {
        serde_yaml_ng::from_str::<MetadataFile>(text).map(|f| f.rosbag2_bagfile_information)
    }

    /// Renders the metadata.yaml text.
    pub fn to_yaml(&self) -> Result<String, serde_yaml_ng::Error> {
        serde_yaml_ng::to_string(&MetadataFile {
            rosbag2_bagfile_information: self.clone(),
        })
    }

    /// Reads `<dir>/metadata.yaml`.
    pub fn read(dir: &Path) -> Result<Self, BagError> {
        let path = dir.join(METADATA_FILE);
        let text = std::fs::read_to_string(&path).map_err(|source| BagError::Io {
            path: path.clone(),
            source,
        })?;
        Self::from_yaml(&text).map_err(|source| BagError::Metadata { path, source })
    }

    /// Writes `<dir>/metadata.yaml` atomically (temporary file, sync, rename), so that a power
    /// loss leaves either the previous complete file or the new one, never half of one.
    pub fn write_atomic(&self, dir: &Path) -> Result<(), BagError> {
        use std::io::Write;
        let path = dir.join(METADATA_FILE);
        let tmp = dir.join(".metadata.yaml.tmp");
        let text = self.to_yaml().map_err(|source| BagError::Metadata {
            path: path.clone(),
            source,
        })?;
        let io = |source| BagError::Io {
            path: tmp.clone(),
            source,
        };
        let mut f = std::fs::File::create(&tmp).map_err(io)?;
        f.write_all(text.as_bytes()).map_err(io)?;
        f.sync_data().map_err(io)?;
        drop(f);
        std::fs::rename(&tmp, &path).map_err(|source| BagError::Io {
            path: path.clone(),
            source,
        })?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The layout `ros2 bag record` (Jazzy) writes, trimmed to one topic.
    const JAZZY: &str = r#"
rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 2000000000
  starting_time:
    nanoseconds_since_epoch: 1700000000000000000
  message_count: 20
  topics_with_message_count:
    - topic_metadata:
        name: /scan
        type: sensor_msgs/msg/LaserScan
        serialization_format: cdr
        offered_qos_profiles:
          - history: keep_last
            depth: 5
            reliability: best_effort
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_64b9b2a1a0f2bfa8e8e6a2a1c2f8c9c1f3b7a4c6a6f8e0c1b2a3d4e5f60718293a
      message_count: 20
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - run_0.mcap
  files:
    - path: run_0.mcap
      starting_time:
        nanoseconds_since_epoch: 1700000000000000000
      duration:
        nanoseconds: 2000000000
      message_count: 20
  custom_data: ~
  ros_distro: jazzy
"#;

    #[test]
    fn parses_jazzy_metadata() {
        let m = BagMetadata::from_yaml(JAZZY).expect("parses");
        assert_eq!(m.version, 9);
        assert_eq!(m.relative_file_paths, vec!["run_0.mcap"]);
        let t = &m.topics_with_message_count[0];
        assert_eq!(t.topic_metadata.type_name, "sensor_msgs/msg/LaserScan");
        assert_eq!(
            t.topic_metadata.offered_qos_profiles,
            vec![QosProfile::sensor_data()]
        );
        assert_eq!(t.message_count, 20);
        let back = BagMetadata::from_yaml(&m.to_yaml().expect("renders")).expect("re-parses");
        assert_eq!(back, m);
    }

    #[test]
    fn reads_v8_qos_string() {
        let v8 = JAZZY.replace("version: 9", "version: 8").replace(
            "        offered_qos_profiles:\n          - history: keep_last",
            "        offered_qos_profiles: \"- history: 1\\n  depth: 5\\n  reliability: 2\\n  durability: 2\\n  deadline:\\n    sec: 0\\n    nsec: 0\\n  lifespan:\\n    sec: 0\\n    nsec: 0\\n  liveliness: 1\\n  liveliness_lease_duration:\\n    sec: 0\\n    nsec: 0\\n  avoid_ros_namespace_conventions: false\"\n        unused_old_list:\n          - history: keep_last",
        );
        let m = BagMetadata::from_yaml(&v8).expect("parses v8");
        let q = &m.topics_with_message_count[0]
            .topic_metadata
            .offered_qos_profiles;
        assert_eq!(q.len(), 1);
        assert_eq!(q[0].reliability, crate::qos::Reliability::BestEffort);
        assert_eq!(q[0].deadline, crate::qos::QosDuration::UNSPECIFIED);
    }
}
