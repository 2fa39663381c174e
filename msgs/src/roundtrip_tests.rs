//! Round-trip property tests for every message type, and the definition table's coverage.

use proptest::prelude::*;

use crate::{RosMessage, decode, encode};

/// Property: for any message, `decode(encode(m))` is `m` (compared by its Debug form, so NaN
/// payloads and -0.0 count as equal only when identical) and re-encodes to the same bytes.
fn round_trip<M: RosMessage>(msg: &M) -> Result<(), TestCaseError> {
    let bytes = encode(msg);
    prop_assert_eq!(&bytes[..4], &[0u8, 1, 0, 0][..]);
    let back: M = decode(&bytes).map_err(|e| TestCaseError::fail(e.to_string()))?;
    prop_assert_eq!(format!("{msg:?}"), format!("{back:?}"));
    prop_assert_eq!(encode(&back), bytes);
    Ok(())
}

macro_rules! round_trip_tests {
    ($($test:ident: $ty:ty),* $(,)?) => {
        proptest! {
            #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]
            $(
                #[test]
                fn $test(msg in any::<$ty>()) {
                    round_trip(&msg)?;
                }
            )*
        }

        /// Every mirrored type, by its ROS name: the definition table must cover exactly these.
        pub(crate) fn all_type_names() -> Vec<String> {
            vec![$(<$ty as RosMessage>::type_name()),*]
        }
    };
}

round_trip_tests! {
    time: crate::builtin_interfaces::Time,
    duration: crate::builtin_interfaces::Duration,
    header: crate::std_msgs::Header,
    color_rgba: crate::std_msgs::ColorRGBA,
    laser_scan: crate::sensor_msgs::LaserScan,
    compressed_image: crate::sensor_msgs::CompressedImage,
    point: crate::geometry_msgs::Point,
    point32: crate::geometry_msgs::Point32,
    vector3: crate::geometry_msgs::Vector3,
    quaternion: crate::geometry_msgs::Quaternion,
    pose: crate::geometry_msgs::Pose,
    pose_stamped: crate::geometry_msgs::PoseStamped,
    pose_with_covariance: crate::geometry_msgs::PoseWithCovariance,
    twist: crate::geometry_msgs::Twist,
    twist_stamped: crate::geometry_msgs::TwistStamped,
    twist_with_covariance: crate::geometry_msgs::TwistWithCovariance,
    transform: crate::geometry_msgs::Transform,
    transform_stamped: crate::geometry_msgs::TransformStamped,
    polygon: crate::geometry_msgs::Polygon,
    polygon_stamped: crate::geometry_msgs::PolygonStamped,
    accel: crate::geometry_msgs::Accel,
    odometry: crate::nav_msgs::Odometry,
    path: crate::nav_msgs::Path,
    map_meta_data: crate::nav_msgs::MapMetaData,
    occupancy_grid: crate::nav_msgs::OccupancyGrid,
    tf_message: crate::tf2_msgs::TFMessage,
    clock: crate::rosgraph_msgs::Clock,
    person: crate::people_msgs::Person,
    people: crate::people_msgs::People,
    uv_coordinate: crate::visualization_msgs::UVCoordinate,
    mesh_file: crate::visualization_msgs::MeshFile,
    marker: crate::visualization_msgs::Marker,
    marker_array: crate::visualization_msgs::MarkerArray,
    planner_weights: crate::swan_msgs::PlannerWeights,
    poly_piece: crate::swan_msgs::PolyPiece,
    poly_trajectory: crate::swan_msgs::PolyTrajectory,
    planner_status: crate::swan_msgs::PlannerStatus,
    episode_event: crate::swan_msgs::EpisodeEvent,
}

#[test]
fn the_definition_table_covers_exactly_the_mirrored_types() {
    let mut mirrored: Vec<String> = all_type_names()
        .into_iter()
        .map(|name| name.replace("/msg/", "/"))
        .collect();
    let mut table: Vec<String> = crate::defs::all_types().map(str::to_string).collect();
    mirrored.sort();
    table.sort();
    assert_eq!(mirrored, table);
}

#[test]
fn fixed_arrays_have_no_length_prefix() {
    let msg = crate::geometry_msgs::PoseWithCovariance::default();
    // header + pose (7 f64) + 36 f64, nothing else.
    assert_eq!(encode(&msg).len(), 4 + 8 * (7 + 36));
    let piece = crate::swan_msgs::PolyPiece::default();
    assert_eq!(encode(&piece).len(), 4 + 8 * 13);
}
