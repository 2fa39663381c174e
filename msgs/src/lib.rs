//! Serde mirrors of every ROS 2 message the stack uses (placeholder: filled by the msgs work).

use serde::{Serialize, de::DeserializeOwned};

/// A ROS 2 message type: serde-encodable as CDR, with its ROS type name and definition text.
pub trait RosMessage:
    Serialize + DeserializeOwned + Clone + std::fmt::Debug + Send + Sync + 'static
{
    /// Package, e.g. `sensor_msgs`.
    const PACKAGE: &'static str;
    /// Type name inside the package, e.g. `LaserScan`.
    const NAME: &'static str;
    /// The full `ros2msg` definition text, as written in an MCAP schema.
    fn definition() -> String;
    /// `pkg/msg/Name`.
    fn type_name() -> String {
        format!("{}/msg/{}", Self::PACKAGE, Self::NAME)
    }
}
