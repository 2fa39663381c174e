//! Strategies shared by the property tests.

use proptest::collection::{SizeRange, vec};
use proptest::prelude::*;

/// Sequences of 0..8 elements: enough to exercise lengths and alignment, small enough that
/// nested messages (MarkerArray) stay fast in the debug profile.
pub fn small_vec<S: Strategy>(element: S) -> impl Strategy<Value = Vec<S::Value>> {
    vec(element, SizeRange::from(0..8))
}
