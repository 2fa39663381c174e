//! The offered QoS profiles rosbag2 stores per topic, in its YAML layout.
//!
//! rosbag2 keeps them twice: in `metadata.yaml` (`topic_metadata.offered_qos_profiles`) and in
//! the MCAP channel metadata under the key `offered_qos_profiles` as a YAML string. Readers
//! such as `rosbags` match a channel to its metadata entry by comparing the two, so both are
//! produced here from one value. Version 9 writes policy names (`keep_last`, `reliable`, ...);
//! version 8 and older wrote integers inside a string. Both are read.

use serde::{Deserialize, Serialize};

/// A ROS 2 duration as rosbag2 writes it (`sec`, `nsec`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QosDuration {
    pub sec: i64,
    pub nsec: u64,
}

impl QosDuration {
    /// `RMW_DURATION_INFINITE` (i64::MAX nanoseconds) split the way rosbag2 writes it.
    pub const INFINITE: QosDuration = QosDuration {
        sec: 9_223_372_036,
        nsec: 854_775_807,
    };
    /// "Unspecified": the DDS default applies.
    pub const UNSPECIFIED: QosDuration = QosDuration { sec: 0, nsec: 0 };
}

macro_rules! policy_enum {
    ($(#[$doc:meta])* $name:ident { $($variant:ident = $num:literal, $text:literal;)* }) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum $name { $($variant,)* }

        impl $name {
            /// The name rosbag2 (metadata version 9) writes.
            pub fn as_str(self) -> &'static str {
                match self { $(Self::$variant => $text,)* }
            }
            /// The rmw enum value older metadata versions wrote.
            pub fn as_int(self) -> i64 {
                match self { $(Self::$variant => $num,)* }
            }
            fn from_name(s: &str) -> Option<Self> {
                match s.to_ascii_lowercase().as_str() { $($text => Some(Self::$variant),)* _ => None }
            }
            fn from_int(v: i64) -> Option<Self> {
                match v { $($num => Some(Self::$variant),)* _ => None }
            }
        }

        impl Serialize for $name {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.serialize_str(self.as_str())
            }
        }

        impl<'de> Deserialize<'de> for $name {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                #[derive(Deserialize)]
                #[serde(untagged)]
                enum Raw { Int(i64), Name(String) }
                let raw = Raw::deserialize(d)?;
                let parsed = match &raw {
                    Raw::Int(v) => Self::from_int(*v),
                    Raw::Name(s) => Self::from_name(s),
                };
                // An unknown value is kept as "unknown" rather than refusing the whole bag:
                // newer rmw versions may add policies this reader does not know.
                Ok(parsed.unwrap_or(Self::Unknown))
            }
        }
    };
}

policy_enum!(
    /// History policy.
    History {
        SystemDefault = 0, "system_default";
        KeepLast = 1, "keep_last";
        KeepAll = 2, "keep_all";
        Unknown = 3, "unknown";
    }
);

policy_enum!(
    /// Reliability policy.
    Reliability {
        SystemDefault = 0, "system_default";
        Reliable = 1, "reliable";
        BestEffort = 2, "best_effort";
        Unknown = 3, "unknown";
        BestAvailable = 4, "best_available";
    }
);

policy_enum!(
    /// Durability policy.
    Durability {
        SystemDefault = 0, "system_default";
        TransientLocal = 1, "transient_local";
        Volatile = 2, "volatile";
        Unknown = 3, "unknown";
        BestAvailable = 4, "best_available";
    }
);

policy_enum!(
    /// Liveliness policy.
    Liveliness {
        SystemDefault = 0, "system_default";
        Automatic = 1, "automatic";
        ManualByNode = 2, "manual_by_node";
        ManualByTopic = 3, "manual_by_topic";
        Unknown = 4, "unknown";
        BestAvailable = 5, "best_available";
    }
);

/// One offered QoS profile of a topic's publisher, as rosbag2 records it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct QosProfile {
    pub history: History,
    /// Keep-last depth; 0 with keep-all.
    pub depth: u64,
    pub reliability: Reliability,
    pub durability: Durability,
    pub deadline: QosDuration,
    pub lifespan: QosDuration,
    pub liveliness: Liveliness,
    pub liveliness_lease_duration: QosDuration,
    pub avoid_ros_namespace_conventions: bool,
}

impl QosProfile {
    /// A publisher with the given reliability, durability and keep-last depth, other policies
    /// left at the rmw defaults (what `ros2 bag record` sees from an ordinary publisher).
    pub fn keep_last(depth: u64, reliability: Reliability, durability: Durability) -> Self {
        Self {
            history: History::KeepLast,
            depth,
            reliability,
            durability,
            deadline: QosDuration::INFINITE,
            lifespan: QosDuration::INFINITE,
            liveliness: Liveliness::Automatic,
            liveliness_lease_duration: QosDuration::INFINITE,
            avoid_ros_namespace_conventions: false,
        }
    }

    /// `rmw_qos_profile_sensor_data`: best effort, volatile, keep last 5.
    pub fn sensor_data() -> Self {
        Self::keep_last(5, Reliability::BestEffort, Durability::Volatile)
    }

    /// `rmw_qos_profile_default`: reliable, volatile, keep last 10.
    pub fn reliable() -> Self {
        Self::keep_last(10, Reliability::Reliable, Durability::Volatile)
    }

    /// Latched topics (`/tf_static`, maps): reliable, transient local, keep last 1.
    pub fn latched() -> Self {
        Self::keep_last(1, Reliability::Reliable, Durability::TransientLocal)
    }
}

/// The YAML string stored in the MCAP channel metadata (`offered_qos_profiles`).
pub fn profiles_to_yaml(profiles: &[QosProfile]) -> String {
    if profiles.is_empty() {
        // rosbag2 and rosbags both write an empty string, not `[]`, for "no profiles".
        return String::new();
    }
    match serde_yaml_ng::to_string(profiles) {
        Ok(s) => s.trim_end().to_owned(),
        // Serialising plain structs of numbers, bools and static strings cannot fail.
        Err(_) => String::new(),
    }
}

/// Parses `offered_qos_profiles` from a channel's metadata string or a metadata.yaml value
/// written as a string (version 8 and older).
pub fn profiles_from_yaml(text: &str) -> Result<Vec<QosProfile>, serde_yaml_ng::Error> {
    if text.trim().is_empty() {
        return Ok(Vec::new());
    }
    // Version 8 wraps the list in a string, so one level of indirection is tolerated.
    let value: serde_yaml_ng::Value = serde_yaml_ng::from_str(text)?;
    profiles_from_value(value)
}

/// Parses a metadata.yaml `offered_qos_profiles` value: a list (version 9) or a string (older).
pub(crate) fn profiles_from_value(
    value: serde_yaml_ng::Value,
) -> Result<Vec<QosProfile>, serde_yaml_ng::Error> {
    match value {
        serde_yaml_ng::Value::Null => Ok(Vec::new()),
        serde_yaml_ng::Value::String(s) => {
            if s.trim().is_empty() {
                Ok(Vec::new())
            } else {
                serde_yaml_ng::from_str(&s)
            }
        }
        other => serde_yaml_ng::from_value(other),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaml_round_trip_uses_v9_names() {
        let profiles = vec![QosProfile::sensor_data(), QosProfile::latched()];
        let text = profiles_to_yaml(&profiles);
        assert!(text.contains("reliability: best_effort"), "{text}");
        assert!(text.contains("durability: transient_local"), "{text}");
        assert_eq!(profiles_from_yaml(&text).ok(), Some(profiles));
    }

    #[test]
    fn reads_v8_integer_policies() {
        // As rosbag2 Humble writes it: integers, inside a YAML string.
        let v8 = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false";
        let parsed = profiles_from_yaml(v8).expect("v8 profiles parse");
        assert_eq!(parsed.len(), 1);
        assert_eq!(parsed[0].history, History::Unknown);
        assert_eq!(parsed[0].reliability, Reliability::Reliable);
        assert_eq!(parsed[0].durability, Durability::Volatile);
        assert_eq!(parsed[0].deadline, QosDuration::INFINITE);
    }

    #[test]
    fn empty_means_no_profiles() {
        assert_eq!(profiles_to_yaml(&[]), "");
        assert_eq!(profiles_from_yaml("").ok(), Some(vec![]));
    }
}
