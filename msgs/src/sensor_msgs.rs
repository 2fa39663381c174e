//! `sensor_msgs`: planar laser scans, and compressed images (a field of Marker).

use serde::{Deserialize, Serialize};

use crate::std_msgs::Header;

/// `sensor_msgs/LaserScan`: one sweep of a planar lidar, angles counter-clockwise about the
/// frame's z axis with 0 along x.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct LaserScan {
    /// Stamp: time of the first beam; frame: the lidar's.
    pub header: Header,
    /// Angle of the first beam, rad.
    pub angle_min: f32,
    /// Angle of the last beam, rad.
    pub angle_max: f32,
    /// Angle between beams, rad.
    pub angle_increment: f32,
    /// Time between beams, s.
    pub time_increment: f32,
    /// Time between scans, s.
    pub scan_time: f32,
    /// Shortest valid range, m.
    pub range_min: f32,
    /// Longest valid range, m.
    pub range_max: f32,
    /// Ranges, m; values outside `[range_min, range_max]` (or inf/NaN) are not returns.
    #[cfg_attr(
        test,
        proptest(strategy = "crate::arbitrary::small_vec(proptest::num::f32::ANY)")
    )]
    #[serde(with = "crate::counted_seq")]
    pub ranges: Vec<f32>,
    /// Intensities, device units; empty if the device gives none.
    #[cfg_attr(
        test,
        proptest(strategy = "crate::arbitrary::small_vec(proptest::num::f32::ANY)")
    )]
    #[serde(with = "crate::counted_seq")]
    pub intensities: Vec<f32>,
}

/// `sensor_msgs/CompressedImage`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct CompressedImage {
    pub header: Header,
    /// `jpeg`, `png`, ...
    pub format: String,
    /// The compressed image bytes.
    #[cfg_attr(
        test,
        proptest(strategy = "crate::arbitrary::small_vec(proptest::num::u8::ANY)")
    )]
    #[serde(with = "crate::byte_seq")]
    pub data: Vec<u8>,
}

crate::ros_message!(LaserScan, "sensor_msgs", "LaserScan");
crate::ros_message!(CompressedImage, "sensor_msgs", "CompressedImage");
