//! Serde mirrors of every ROS 2 message Swan uses, standard ones and `swan_msgs`, each with
//! its ROS type name and full `ros2msg` definition text, and CDR encode/decode with the
//! encapsulation header.
//!
//! One module per ROS package (`std_msgs::Header`, `sensor_msgs::LaserScan`, ...). Field
//! names and order are the ROS ones: serde's field order is the CDR order. The crate is
//! middleware-free; `swan-ros` wraps these types for DDS, and [`convert`] turns them into the
//! domain types of `swan-common` and back, once, at the edge of every node and tool.

pub mod builtin_interfaces;
mod byte_seq;
mod cdr;
pub mod convert;
mod counted_seq;
mod decoder;
pub mod defs;
mod fixed_array;
pub mod geometry_msgs;
pub mod nav_msgs;
pub mod people_msgs;
pub mod rosgraph_msgs;
pub mod sensor_msgs;
pub mod std_msgs;
pub mod swan_msgs;
pub mod tf2_msgs;
pub mod visualization_msgs;

#[cfg(feature = "proptest")]
pub mod arbitrary;
#[cfg(all(test, feature = "proptest"))]
mod roundtrip_tests;

pub use cdr::{
    CDR_LE_HEADER, CdrError, MAX_TRAILING_PADDING, decode, decode_prefix, encode, encode_into,
    try_encode,
};
pub use defs::DefinitionError;

use serde::{Serialize, de::DeserializeOwned};

/// A ROS 2 message type: serde-encodable as CDR, with its ROS type name and definition text.
pub trait RosMessage:
    Serialize + DeserializeOwned + Clone + std::fmt::Debug + Send + Sync + 'static
{
    /// Package, e.g. `sensor_msgs`.
    const PACKAGE: &'static str;
    /// Type name inside the package, e.g. `LaserScan`.
    const NAME: &'static str;

    /// The full `ros2msg` definition text, as written in an MCAP schema: the type's own
    /// normalised `.msg` text, then each nested type once after a line of 80 `=` and
    /// `MSG: pkg/Type`.
    fn definition() -> String {
        match Self::try_definition() {
            Ok(text) => text,
            // Unreachable for the crate's types: every one is in the table, which the tests
            // check; a panic here is a build-time bug, never input-dependent.
            Err(e) => panic!("definition of {}: {e}", Self::type_name()),
        }
    }

    /// [`RosMessage::definition`], with a missing table entry as an error.
    fn try_definition() -> Result<String, DefinitionError> {
        defs::full_definition(&format!("{}/{}", Self::PACKAGE, Self::NAME))
    }

    /// `pkg/msg/Name`.
    fn type_name() -> String {
        format!("{}/msg/{}", Self::PACKAGE, Self::NAME)
    }

    /// The DDS type name ROS 2 registers, e.g. `sensor_msgs::msg::dds_::LaserScan_`.
    fn dds_type_name() -> String {
        format!("{}::msg::dds_::{}_", Self::PACKAGE, Self::NAME)
    }
}

/// Implements [`RosMessage`] for a mirror type.
macro_rules! ros_message {
    ($ty:ty, $package:literal, $name:literal) => {
        impl $crate::RosMessage for $ty {
            const PACKAGE: &'static str = $package;
            const NAME: &'static str = $name;
        }
    };
}
pub(crate) use ros_message;

/// Calls `$callback! { path::Type, ... }` with every message type this crate mirrors, so code
/// that must handle each one (schema registries, the tests) cannot miss one.
#[macro_export]
macro_rules! for_all_messages {
    ($callback:ident) => {
        $callback! {
            $crate::builtin_interfaces::Time,
            $crate::builtin_interfaces::Duration,
            $crate::std_msgs::Header,
            $crate::std_msgs::ColorRGBA,
            $crate::sensor_msgs::LaserScan,
            $crate::sensor_msgs::CompressedImage,
            $crate::geometry_msgs::Point,
            $crate::geometry_msgs::Point32,
            $crate::geometry_msgs::Vector3,
            $crate::geometry_msgs::Quaternion,
            $crate::geometry_msgs::Pose,
            $crate::geometry_msgs::PoseStamped,
            $crate::geometry_msgs::PoseArray,
            $crate::geometry_msgs::PoseWithCovariance,
            $crate::geometry_msgs::Twist,
            $crate::geometry_msgs::TwistStamped,
            $crate::geometry_msgs::TwistWithCovariance,
            $crate::geometry_msgs::Transform,
            $crate::geometry_msgs::TransformStamped,
            $crate::geometry_msgs::Polygon,
            $crate::geometry_msgs::PolygonStamped,
            $crate::geometry_msgs::Accel,
            $crate::nav_msgs::Odometry,
            $crate::nav_msgs::Path,
            $crate::nav_msgs::MapMetaData,
            $crate::nav_msgs::OccupancyGrid,
            $crate::tf2_msgs::TFMessage,
            $crate::rosgraph_msgs::Clock,
            $crate::people_msgs::Person,
            $crate::people_msgs::People,
            $crate::visualization_msgs::UVCoordinate,
            $crate::visualization_msgs::MeshFile,
            $crate::visualization_msgs::Marker,
            $crate::visualization_msgs::MarkerArray,
            $crate::swan_msgs::PlannerWeights,
            $crate::swan_msgs::PolyPiece,
            $crate::swan_msgs::PolyTrajectory,
            $crate::swan_msgs::PlannerStatus,
            $crate::swan_msgs::EpisodeEvent,
            $crate::swan_msgs::EpisodeMetrics,
        }
    };
}

macro_rules! type_names {
    ($($ty:ty),* $(,)?) => {
        /// `pkg/msg/Type` of every mirrored message, in [`for_all_messages!`] order.
        pub fn all_type_names() -> Vec<String> {
            vec![$(<$ty as RosMessage>::type_name()),*]
        }
    };
}
for_all_messages!(type_names);
