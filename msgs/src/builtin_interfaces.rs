//! `builtin_interfaces`: ROS time stamps and durations.

use serde::{Deserialize, Serialize};

const NANOS_PER_SEC: i64 = 1_000_000_000;

/// Splits signed nanoseconds into ROS's `(sec, nanosec)` with `nanosec` in `[0, 1e9)`,
/// saturating outside the `i32` seconds range (years 1901..2038 around the epoch).
fn split_nanos(nanos: i64) -> (i32, u32) {
    let sec = nanos.div_euclid(NANOS_PER_SEC);
    // rem_euclid is in [0, 1e9), which fits u32.
    let nanosec = nanos.rem_euclid(NANOS_PER_SEC) as u32;
    match i32::try_from(sec) {
        Ok(sec) => (sec, nanosec),
        Err(_) if sec > 0 => (i32::MAX, 999_999_999),
        Err(_) => (i32::MIN, 0),
    }
}

/// `builtin_interfaces/Time`: a point in ROS time (wall clock or `/clock`).
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct Time {
    /// Seconds since the clock's epoch, s.
    pub sec: i32,
    /// Nanoseconds past `sec`, ns, in `[0, 1e9)` when well formed.
    pub nanosec: u32,
}

impl Time {
    pub const fn new(sec: i32, nanosec: u32) -> Self {
        Self { sec, nanosec }
    }

    /// From signed nanoseconds since the epoch; saturates outside the `i32` seconds range.
    pub fn from_nanos(nanos: i64) -> Self {
        let (sec, nanosec) = split_nanos(nanos);
        Self { sec, nanosec }
    }

    /// Signed nanoseconds since the epoch. A `nanosec` of 1e9 or more (malformed, but
    /// representable on the wire) is carried into the seconds rather than rejected.
    pub const fn to_nanos(self) -> i64 {
        self.sec as i64 * NANOS_PER_SEC + self.nanosec as i64
    }
}

/// `builtin_interfaces/Duration`: a signed span of time; `nanosec` is always added.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct Duration {
    /// Whole seconds, s (negative for negative durations).
    pub sec: i32,
    /// Nanoseconds added to `sec`, ns, in `[0, 1e9)` when well formed.
    pub nanosec: u32,
}

impl Duration {
    pub const fn new(sec: i32, nanosec: u32) -> Self {
        Self { sec, nanosec }
    }

    /// From signed nanoseconds; saturates outside the `i32` seconds range.
    pub fn from_nanos(nanos: i64) -> Self {
        let (sec, nanosec) = split_nanos(nanos);
        Self { sec, nanosec }
    }

    /// From seconds; NaN gives zero and out-of-range values saturate.
    pub fn from_secs_f64(secs: f64) -> Self {
        // `as` saturates and maps NaN to 0, which is the documented behaviour.
        Self::from_nanos((secs * 1e9).round() as i64)
    }

    pub const fn to_nanos(self) -> i64 {
        self.sec as i64 * NANOS_PER_SEC + self.nanosec as i64
    }

    pub fn as_secs_f64(self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
}

crate::ros_message!(Time, "builtin_interfaces", "Time");
crate::ros_message!(Duration, "builtin_interfaces", "Duration");

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn negative_nanos_borrow_from_the_seconds() {
        assert_eq!(Time::from_nanos(-1), Time::new(-1, 999_999_999));
        assert_eq!(
            Duration::from_nanos(-1_500_000_000),
            Duration::new(-2, 500_000_000)
        );
    }

    #[test]
    fn out_of_range_saturates() {
        assert_eq!(Time::from_nanos(i64::MAX), Time::new(i32::MAX, 999_999_999));
        assert_eq!(Time::from_nanos(i64::MIN), Time::new(i32::MIN, 0));
        assert_eq!(Duration::from_secs_f64(f64::NAN), Duration::default());
        assert_eq!(
            Duration::from_secs_f64(1e300),
            Duration::new(i32::MAX, 999_999_999)
        );
    }

    proptest! {
        /// Property: nanoseconds within the i32-seconds range survive the (sec, nanosec) split.
        #[test]
        fn nanos_round_trip_in_range(nanos in (i32::MIN as i64 * NANOS_PER_SEC)..=(i32::MAX as i64 * NANOS_PER_SEC)) {
            prop_assert_eq!(Time::from_nanos(nanos).to_nanos(), nanos);
            prop_assert!(Time::from_nanos(nanos).nanosec < 1_000_000_000);
            prop_assert_eq!(Duration::from_nanos(nanos).to_nanos(), nanos);
        }
    }
}
