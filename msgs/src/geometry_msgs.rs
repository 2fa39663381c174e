//! `geometry_msgs`: points, poses, twists, transforms, polygons. SI units (m, rad, m/s).

use serde::{Deserialize, Serialize};

use crate::std_msgs::Header;

/// Number of entries of a 6x6 row-major covariance (x, y, z, rotation about x, y, z).
pub const COVARIANCE_LEN: usize = 36;

/// `geometry_msgs/Point`, m.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/Point32`, m (single precision, as in polygons).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct Point32 {
    pub x: f32,
    pub y: f32,
    pub z: f32,
}

/// `geometry_msgs/Vector3`: a free vector (units by use: m, m/s, rad/s, ...).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/Quaternion`, `(x, y, z, w)`; the default is the identity rotation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Default for Quaternion {
    /// The identity, as in ROS 2's `Quaternion.msg` (whose `w` defaults to 1).
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Quaternion {
    pub const IDENTITY: Quaternion = Quaternion {
        x: 0.0,
        y: 0.0,
        z: 0.0,
        w: 1.0,
    };

    /// A rotation of `yaw` rad about z.
    pub fn from_yaw(yaw: f64) -> Self {
        let (s, c) = (yaw * 0.5).sin_cos();
        Self {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        }
    }

    /// The rotation about z, rad in `(-pi, pi]`, of the quaternion's heading (its x axis
    /// projected on the xy plane); does not require a unit quaternion.
    pub fn yaw(&self) -> f64 {
        let Self { x, y, z, w } = *self;
        (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
    }
}

/// `geometry_msgs/Pose`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}

/// `geometry_msgs/PoseStamped`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}

/// `geometry_msgs/PoseArray`: poses sharing one header (e.g. hand-labelled leg positions).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct PoseArray {
    pub header: Header,
    #[cfg_attr(
        test,
        proptest(strategy = "crate::arbitrary::small_vec(proptest::arbitrary::any::<Pose>())")
    )]
    pub poses: Vec<Pose>,
}

/// `geometry_msgs/PoseWithCovariance`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct PoseWithCovariance {
    pub pose: Pose,
    /// Row-major 6x6 covariance of (x, y, z, rot x, rot y, rot z), m^2 / rad^2.
    #[serde(with = "crate::fixed_array")]
    pub covariance: [f64; COVARIANCE_LEN],
}

impl Default for PoseWithCovariance {
    fn default() -> Self {
        Self {
            pose: Pose::default(),
            covariance: [0.0; COVARIANCE_LEN],
        }
    }
}

/// `geometry_msgs/Twist`: linear m/s, angular rad/s.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct Twist {
    pub linear: Vector3,
    pub angular: Vector3,
}

/// `geometry_msgs/TwistStamped`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct TwistStamped {
    pub header: Header,
    pub twist: Twist,
}

/// `geometry_msgs/TwistWithCovariance`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct TwistWithCovariance {
    pub twist: Twist,
    /// Row-major 6x6 covariance of (vx, vy, vz, wx, wy, wz), (m/s)^2 / (rad/s)^2.
    #[serde(with = "crate::fixed_array")]
    pub covariance: [f64; COVARIANCE_LEN],
}

impl Default for TwistWithCovariance {
    fn default() -> Self {
        Self {
            twist: Twist::default(),
            covariance: [0.0; COVARIANCE_LEN],
        }
    }
}

/// `geometry_msgs/Transform`: translation m, rotation as a unit quaternion.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct Transform {
    pub translation: Vector3,
    pub rotation: Quaternion,
}

/// `geometry_msgs/TransformStamped`: the pose of `child_frame_id` in `header.frame_id`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Transform,
}

/// `geometry_msgs/Polygon`: vertices in order, implicitly closed.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct Polygon {
    #[cfg_attr(
        test,
        proptest(strategy = "crate::arbitrary::small_vec(proptest::arbitrary::any::<Point32>())")
    )]
    pub points: Vec<Point32>,
}

/// `geometry_msgs/PolygonStamped`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct PolygonStamped {
    pub header: Header,
    pub polygon: Polygon,
}

/// `geometry_msgs/Accel`: linear m/s^2, angular rad/s^2.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct Accel {
    pub linear: Vector3,
    pub angular: Vector3,
}

crate::ros_message!(Point, "geometry_msgs", "Point");
crate::ros_message!(Point32, "geometry_msgs", "Point32");
crate::ros_message!(Vector3, "geometry_msgs", "Vector3");
crate::ros_message!(Quaternion, "geometry_msgs", "Quaternion");
crate::ros_message!(Pose, "geometry_msgs", "Pose");
crate::ros_message!(PoseStamped, "geometry_msgs", "PoseStamped");
crate::ros_message!(PoseArray, "geometry_msgs", "PoseArray");
crate::ros_message!(PoseWithCovariance, "geometry_msgs", "PoseWithCovariance");
crate::ros_message!(Twist, "geometry_msgs", "Twist");
crate::ros_message!(TwistStamped, "geometry_msgs", "TwistStamped");
crate::ros_message!(TwistWithCovariance, "geometry_msgs", "TwistWithCovariance");
crate::ros_message!(Transform, "geometry_msgs", "Transform");
crate::ros_message!(TransformStamped, "geometry_msgs", "TransformStamped");
crate::ros_message!(Polygon, "geometry_msgs", "Polygon");
crate::ros_message!(PolygonStamped, "geometry_msgs", "PolygonStamped");
crate::ros_message!(Accel, "geometry_msgs", "Accel");

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Property: yaw survives from_yaw -> yaw for angles in (-pi, pi).
        #[test]
        fn yaw_round_trip(yaw in -(std::f64::consts::PI - 1e-6)..(std::f64::consts::PI - 1e-6)) {
            prop_assert!((Quaternion::from_yaw(yaw).yaw() - yaw).abs() < 1e-12);
        }
    }
}
