//! `nav_msgs`: odometry, paths and occupancy grids.

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;
use crate::geometry_msgs::{Pose, PoseStamped, PoseWithCovariance, TwistWithCovariance};
use crate::std_msgs::Header;

/// `nav_msgs/Odometry`: pose in `header.frame_id`, twist in `child_frame_id`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct Odometry {
    pub header: Header,
    pub child_frame_id: String,
    pub pose: PoseWithCovariance,
    pub twist: TwistWithCovariance,
}

/// `nav_msgs/Path`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct Path {
    pub header: Header,
    #[cfg_attr(
        test,
        proptest(
            strategy = "crate::arbitrary::small_vec(proptest::arbitrary::any::<PoseStamped>())"
        )
    )]
    pub poses: Vec<PoseStamped>,
}

/// `nav_msgs/MapMetaData`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct MapMetaData {
    /// When the map was loaded.
    pub map_load_time: Time,
    /// Cell edge, m/cell.
    pub resolution: f32,
    /// Cells along x.
    pub width: u32,
    /// Cells along y.
    pub height: u32,
    /// Pose of cell (0, 0)'s outer corner in the map frame.
    pub origin: Pose,
}

/// `nav_msgs/OccupancyGrid`: row-major cells, (0, 0) at `info.origin`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct OccupancyGrid {
    pub header: Header,
    pub info: MapMetaData,
    /// Occupancy probability in percent `[0, 100]`, -1 unknown; `width * height` cells
    /// when well formed (not enforced by the wire, so check before indexing).
    #[cfg_attr(
        test,
        proptest(strategy = "crate::arbitrary::small_vec(proptest::num::i8::ANY)")
    )]
    #[serde(with = "crate::byte_seq")]
    pub data: Vec<i8>,
}

impl OccupancyGrid {
    /// Occupancy of a cell that has never been observed.
    pub const UNKNOWN: i8 = -1;
}

crate::ros_message!(Odometry, "nav_msgs", "Odometry");
crate::ros_message!(Path, "nav_msgs", "Path");
crate::ros_message!(MapMetaData, "nav_msgs", "MapMetaData");
crate::ros_message!(OccupancyGrid, "nav_msgs", "OccupancyGrid");
