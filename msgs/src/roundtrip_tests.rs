//! Round-trip property tests for every message type, and the definition table's coverage.

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

use crate::{RosMessage, decode, encode};

/// Property: for any message, `decode(encode(m))` is `m` (compared by its Debug form, so NaN
/// and -0.0 count as equal only when identical) and re-encodes to the same bytes; and
/// cdr-encoding's deserializer (what ros2-client decodes with) reads the same message from
/// those bytes, using all of them.
fn round_trip<M: RosMessage + Arbitrary>() {
    let mut runner = TestRunner::new(Config {
        cases: 64,
        ..Config::default()
    });
    let result = runner.run(&any::<M>(), |msg| {
        let bytes = encode(&msg);
        prop_assert_eq!(&bytes[..4], &[0u8, 1, 0, 0][..]);
        let back: M = decode(&bytes).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert_eq!(format!("{msg:?}"), format!("{back:?}"));
        prop_assert_eq!(&encode(&back), &bytes);
        let (theirs, used) = cdr_encoding::from_bytes::<M, byteorder::LittleEndian>(&bytes[4..])
            .map_err(|e| TestCaseError::fail(format!("cdr-encoding: {e}")))?;
        prop_assert_eq!(format!("{msg:?}"), format!("{theirs:?}"));
        prop_assert_eq!(used, bytes.len() - 4);
        Ok(())
    });
    if let Err(e) = result {
        panic!("{}: {e}", M::type_name());
    }
}

macro_rules! round_trip_all {
    ($($ty:ty),* $(,)?) => {
        $(round_trip::<$ty>();)*
    };
}

#[test]
fn every_message_round_trips() {
    crate::for_all_messages!(round_trip_all);
}

#[test]
fn the_definition_table_covers_exactly_the_mirrored_types() {
    let mut mirrored: Vec<String> = crate::all_type_names()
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
    // Encapsulation + pose (7 f64) + 36 f64, nothing else.
    assert_eq!(encode(&msg).len(), 4 + 8 * (7 + 36));
    let piece = crate::swan_msgs::PolyPiece::default();
    assert_eq!(encode(&piece).len(), 4 + 8 * 13);
}

#[test]
fn type_names_follow_ros_2_conventions() {
    use crate::sensor_msgs::LaserScan;
    assert_eq!(LaserScan::type_name(), "sensor_msgs/msg/LaserScan");
    assert_eq!(
        LaserScan::dds_type_name(),
        "sensor_msgs::msg::dds_::LaserScan_"
    );
    assert!(LaserScan::definition().starts_with("std_msgs/Header header\nfloat32 angle_min\n"));
}
