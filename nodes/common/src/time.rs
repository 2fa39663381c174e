//! Time as signed nanoseconds since the clock's epoch (ROS time: wall or `/clock`).

use serde::{Deserialize, Serialize};
use std::ops::{Add, Sub};

/// A point in ROS time, in nanoseconds. Signed so that differences are plain subtraction.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
pub struct Time {
    pub nanos: i64,
}

impl Time {
    pub const ZERO: Time = Time { nanos: 0 };

    pub const fn from_nanos(nanos: i64) -> Self {
        Self { nanos }
    }

    /// From seconds; non-finite input saturates (NaN maps to zero) rather than panicking.
    pub fn from_secs_f64(secs: f64) -> Self {
        let n = secs * 1e9;
        let nanos = if n.is_nan() {
            0
        } else if n >= i64::MAX as f64 {
            i64::MAX
        } else if n <= i64::MIN as f64 {
            i64::MIN
        } else {
            n.round() as i64
        };
        Self { nanos }
    }

    /// From a ROS `builtin_interfaces/Time` pair (seconds may be negative, nanoseconds in [0, 1e9)).
    pub const fn from_sec_nanosec(sec: i32, nanosec: u32) -> Self {
        Self {
            nanos: sec as i64 * 1_000_000_000 + nanosec as i64,
        }
    }

    /// To a ROS `builtin_interfaces/Time` pair; saturates outside the i32 seconds range.
    pub fn to_sec_nanosec(self) -> (i32, u32) {
        let sec = self.nanos.div_euclid(1_000_000_000);
        let nsec = self.nanos.rem_euclid(1_000_000_000) as u32;
        if sec > i32::MAX as i64 {
            (i32::MAX, 999_999_999)
        } else if sec < i32::MIN as i64 {
            (i32::MIN, 0)
        } else {
            (sec as i32, nsec)
        }
    }

    pub fn as_secs_f64(self) -> f64 {
        self.nanos as f64 * 1e-9
    }

    /// Seconds from `earlier` to `self` (negative if `earlier` is later).
    pub fn secs_since(self, earlier: Time) -> f64 {
        // Widened so that stamps from the far ends of the range (garbage on the wire) cannot overflow.
        (self.nanos as i128 - earlier.nanos as i128) as f64 * 1e-9
    }
}

impl Add<f64> for Time {
    type Output = Time;
    fn add(self, secs: f64) -> Time {
        Time::from_nanos(self.nanos.saturating_add(Time::from_secs_f64(secs).nanos))
    }
}

impl Sub for Time {
    type Output = f64;
    fn sub(self, rhs: Time) -> f64 {
        self.secs_since(rhs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Splitting into the ROS (sec, nanosec) pair and back is the identity in range.
        #[test]
        fn sec_nanosec_round_trip(n in -(i32::MAX as i64) * 1_000_000_000..(i32::MAX as i64) * 1_000_000_000) {
            let t = Time::from_nanos(n);
            let (s, ns) = t.to_sec_nanosec();
            prop_assert!(ns < 1_000_000_000);
            prop_assert_eq!(Time::from_sec_nanosec(s, ns), t);
        }
    }

    #[test]
    fn regression_differences_of_extreme_stamps_do_not_overflow() {
        let d = Time::from_nanos(i64::MAX) - Time::from_nanos(i64::MIN);
        assert!((d - 2f64.powi(64) * 1e-9).abs() < 1.0);
        assert!(Time::from_nanos(i64::MIN).secs_since(Time::from_nanos(i64::MAX)) < 0.0);
    }

    #[test]
    fn non_finite_seconds_saturate() {
        assert_eq!(Time::from_secs_f64(f64::NAN), Time::ZERO);
        assert_eq!(Time::from_secs_f64(f64::INFINITY).nanos, i64::MAX);
        assert_eq!(Time::from_secs_f64(-1.5).nanos, -1_500_000_000);
        assert_eq!(Time::from_nanos(-1).to_sec_nanosec(), (-1, 999_999_999));
    }
}
