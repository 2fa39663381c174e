//! `visualization_msgs`: rviz markers, as defined in ROS 2 Jazzy (texture and mesh fields
//! included).

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Duration;
use crate::geometry_msgs::{Point, Pose, Vector3};
use crate::sensor_msgs::CompressedImage;
use crate::std_msgs::{ColorRGBA, Header};

/// `visualization_msgs/UVCoordinate`: a texture coordinate in `[0, 1]^2`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct UVCoordinate {
    pub u: f32,
    pub v: f32,
}

/// `visualization_msgs/MeshFile`: a mesh sent inline.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct MeshFile {
    /// Name with an extension telling the format, e.g. `robot.dae`.
    pub filename: String,
    /// The file's bytes.
    #[cfg_attr(
        test,
        proptest(strategy = "crate::arbitrary::small_vec(proptest::num::u8::ANY)")
    )]
    #[serde(with = "crate::byte_seq")]
    pub data: Vec<u8>,
}

/// `visualization_msgs/Marker`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct Marker {
    pub header: Header,
    /// Namespace; with `id`, identifies the marker for MODIFY/DELETE.
    pub ns: String,
    pub id: i32,
    /// Shape: one of the shape constants ([`Self::ARROW`], ...).
    #[serde(rename = "type")]
    pub type_: i32,
    /// One of [`Self::ADD`], [`Self::MODIFY`], [`Self::DELETE`], [`Self::DELETEALL`].
    pub action: i32,
    /// Pose in `header.frame_id`.
    pub pose: Pose,
    /// Size, m (meaning per shape).
    pub scale: Vector3,
    pub color: ColorRGBA,
    /// How long the marker lasts; zero is forever.
    pub lifetime: Duration,
    /// If true, the marker moves with its frame rather than staying where it was drawn.
    pub frame_locked: bool,
    /// Vertices for the list and strip shapes, m.
    #[cfg_attr(
        test,
        proptest(strategy = "crate::arbitrary::small_vec(proptest::arbitrary::any::<Point>())")
    )]
    pub points: Vec<Point>,
    /// Per-vertex colours (empty: `color` for all).
    #[cfg_attr(
        test,
        proptest(
            strategy = "crate::arbitrary::small_vec(proptest::arbitrary::any::<ColorRGBA>())"
        )
    )]
    pub colors: Vec<ColorRGBA>,
    /// Texture URI (`package://`, `file://`, or `embedded://` for `texture`).
    pub texture_resource: String,
    pub texture: CompressedImage,
    #[cfg_attr(
        test,
        proptest(
            strategy = "crate::arbitrary::small_vec(proptest::arbitrary::any::<UVCoordinate>())"
        )
    )]
    pub uv_coordinates: Vec<UVCoordinate>,
    /// Text of a TEXT_VIEW_FACING marker.
    pub text: String,
    /// Mesh URI of a MESH_RESOURCE marker.
    pub mesh_resource: String,
    pub mesh_file: MeshFile,
    pub mesh_use_embedded_materials: bool,
}

impl Marker {
    pub const ARROW: i32 = 0;
    pub const CUBE: i32 = 1;
    pub const SPHERE: i32 = 2;
    pub const CYLINDER: i32 = 3;
    pub const LINE_STRIP: i32 = 4;
    pub const LINE_LIST: i32 = 5;
    pub const CUBE_LIST: i32 = 6;
    pub const SPHERE_LIST: i32 = 7;
    pub const POINTS: i32 = 8;
    pub const TEXT_VIEW_FACING: i32 = 9;
    pub const MESH_RESOURCE: i32 = 10;
    pub const TRIANGLE_LIST: i32 = 11;
    pub const ARROW_STRIP: i32 = 12;
    pub const ADD: i32 = 0;
    pub const MODIFY: i32 = 0;
    pub const DELETE: i32 = 2;
    pub const DELETEALL: i32 = 3;
}

/// `visualization_msgs/MarkerArray`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct MarkerArray {
    #[cfg_attr(
        test,
        proptest(strategy = "crate::arbitrary::small_vec(proptest::arbitrary::any::<Marker>())")
    )]
    pub markers: Vec<Marker>,
}

crate::ros_message!(UVCoordinate, "visualization_msgs", "UVCoordinate");
crate::ros_message!(MeshFile, "visualization_msgs", "MeshFile");
crate::ros_message!(Marker, "visualization_msgs", "Marker");
crate::ros_message!(MarkerArray, "visualization_msgs", "MarkerArray");
