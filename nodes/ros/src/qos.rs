//! Quality-of-service presets, named as in ROS 2, so node code never picks DDS policies by hand.

use ros2_client::QosProfile;
use ros2_client::qos::{Durability as RDurability, History, Reliability as RReliability, WhenFull};
use std::time::Duration;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reliability {
    /// Samples may be lost; nothing is retransmitted. Matches every writer.
    BestEffort,
    /// Lost samples are retransmitted. A reliable reader does not match a best-effort writer.
    Reliable,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Durability {
    /// Only samples published while the reader exists are delivered.
    Volatile,
    /// The writer keeps its last `depth` samples for readers that join later. A transient-local
    /// reader does not match a volatile writer.
    TransientLocal,
}

/// A QoS profile: reliability, durability and a keep-last depth.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    pub reliability: Reliability,
    pub durability: Durability,
    /// Keep-last history depth (at least 1).
    pub depth: usize,
}

/// How long a reliable publish waits for room in a full send window before it reports an error.
/// Short, because a node's loop must not stall on one slow reader.
const RELIABLE_WAIT: Duration = Duration::from_millis(100);

impl Qos {
    /// Sensor streams (`/scan_*`, `/odom`, `/clock`): best effort, keep last 5, volatile, as
    /// `rmw_qos_profile_sensor_data`. The newest sample matters, a retransmitted old one does not.
    pub const fn sensor_data() -> Self {
        Self {
            reliability: Reliability::BestEffort,
            durability: Durability::Volatile,
            depth: 5,
        }
    }

    /// Commands and results (`/cmd_vel`, trajectories, weights): reliable, keep last 10,
    /// volatile, as `rmw_qos_profile_default`.
    pub const fn reliable() -> Self {
        Self {
            reliability: Reliability::Reliable,
            durability: Durability::Volatile,
            depth: 10,
        }
    }

    /// State a late joiner needs (`/tf_static`, maps, goals): reliable, transient local, keep
    /// last 1, like ROS 2's latched topics.
    pub const fn latched() -> Self {
        Self {
            reliability: Reliability::Reliable,
            durability: Durability::TransientLocal,
            depth: 1,
        }
    }

    /// The same profile with another history depth (0 is raised to 1).
    #[must_use]
    pub const fn with_depth(mut self, depth: usize) -> Self {
        self.depth = if depth == 0 { 1 } else { depth };
        self
    }

    /// By preset name, for command lines and params: `sensor_data`, `reliable` (or `default`),
    /// `latched`.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "sensor_data" | "sensor" | "best_effort" => Some(Self::sensor_data()),
            "reliable" | "default" => Some(Self::reliable()),
            "latched" | "transient_local" => Some(Self::latched()),
            _ => None,
        }
    }

    /// The preset names [`Qos::from_name`] accepts, for error messages.
    pub const NAMES: &'static str = "sensor_data, reliable (default), latched";

    pub(crate) fn to_profile(self) -> QosProfile {
        let reliability = match self.reliability {
            Reliability::BestEffort => RReliability::BestEffort,
            Reliability::Reliable => RReliability::Reliable {
                when_full: WhenFull::Wait(RELIABLE_WAIT),
            },
        };
        let durability = match self.durability {
            Durability::Volatile => RDurability::Volatile,
            Durability::TransientLocal => RDurability::TransientLocal,
        };
        QosProfile::subscription_default()
            .reliability(reliability)
            .durability(durability)
            .history(History::KeepLast {
                depth: self.depth.max(1),
            })
    }
}

impl Default for Qos {
    fn default() -> Self {
        Self::reliable()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_map_to_the_ros_profiles() {
        let s = Qos::sensor_data().to_profile();
        assert_eq!(s.reliability, RReliability::BestEffort);
        assert_eq!(s.durability, RDurability::Volatile);
        assert_eq!(s.history, History::KeepLast { depth: 5 });
        let d = Qos::reliable().to_profile();
        assert!(matches!(d.reliability, RReliability::Reliable { .. }));
        assert_eq!(d.history, History::KeepLast { depth: 10 });
        let l = Qos::latched().to_profile();
        assert_eq!(l.durability, RDurability::TransientLocal);
        assert_eq!(l.history, History::KeepLast { depth: 1 });
        assert_eq!(Qos::latched().with_depth(0).depth, 1);
    }

    #[test]
    fn names_parse() {
        assert_eq!(Qos::from_name("latched"), Some(Qos::latched()));
        assert_eq!(Qos::from_name("default"), Some(Qos::reliable()));
        assert_eq!(Qos::from_name("sensor_data"), Some(Qos::sensor_data()));
        assert_eq!(Qos::from_name("fast"), None);
    }
}
