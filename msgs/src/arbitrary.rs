//! proptest support (feature `proptest`): every message implements
//! `proptest::arbitrary::Arbitrary`, so downstream crates can property-test their
//! conversions with `any::<sensor_msgs::LaserScan>()`.
//!
//! Floats are arbitrary finite values, except the float sequences of LaserScan, which also
//! hold infinities and NaN as real scans do. Sequences hold 0..8 elements: enough to exercise
//! lengths and alignment, few enough that nested messages (MarkerArray) stay fast.

use proptest::collection::{SizeRange, vec};
use proptest::prelude::*;

/// Sequences of 0..8 elements of `element`.
pub fn small_vec<S: Strategy>(element: S) -> impl Strategy<Value = Vec<S::Value>> {
    vec(element, SizeRange::from(0..8))
}
