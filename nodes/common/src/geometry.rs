//! Planar geometry: poses, angle wrapping, the robot's rectangular footprint.

use glam::DVec2;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Wraps an angle to (-pi, pi].
pub fn wrap_angle(a_rad: f64) -> f64 {
    if !a_rad.is_finite() {
        return a_rad;
    }
    let mut a = (a_rad + PI).rem_euclid(2.0 * PI) - PI;
    if a <= -PI {
        a += 2.0 * PI;
    }
    a
}

/// A planar pose: position in metres and heading in radians (REP 103: x forward, y left, yaw CCW).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose2 {
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_rad: f64,
}

impl Pose2 {
    pub const IDENTITY: Pose2 = Pose2 {
        x_m: 0.0,
        y_m: 0.0,
        yaw_rad: 0.0,
    };

    pub const fn new(x_m: f64, y_m: f64, yaw_rad: f64) -> Self {
        Self { x_m, y_m, yaw_rad }
    }

    pub fn position(&self) -> DVec2 {
        DVec2::new(self.x_m, self.y_m)
    }

    /// Unit vector along the heading.
    pub fn heading(&self) -> DVec2 {
        DVec2::new(self.yaw_rad.cos(), self.yaw_rad.sin())
    }

    /// Maps a point from this pose's frame into the parent frame.
    pub fn transform_point(&self, p: DVec2) -> DVec2 {
        let (s, c) = self.yaw_rad.sin_cos();
        DVec2::new(self.x_m + c * p.x - s * p.y, self.y_m + s * p.x + c * p.y)
    }

    /// Maps a point from the parent frame into this pose's frame.
    pub fn inverse_transform_point(&self, p: DVec2) -> DVec2 {
        let (s, c) = self.yaw_rad.sin_cos();
        let d = p - self.position();
        DVec2::new(c * d.x + s * d.y, -s * d.x + c * d.y)
    }

    /// `self * other`: `other` expressed in this pose's frame, composed into the parent frame.
    pub fn compose(&self, other: &Pose2) -> Pose2 {
        let p = self.transform_point(other.position());
        Pose2::new(p.x, p.y, wrap_angle(self.yaw_rad + other.yaw_rad))
    }

    pub fn inverse(&self) -> Pose2 {
        let p = Pose2::new(0.0, 0.0, -self.yaw_rad).transform_point(-self.position());
        Pose2::new(p.x, p.y, wrap_angle(-self.yaw_rad))
    }

    pub fn is_finite(&self) -> bool {
        self.x_m.is_finite() && self.y_m.is_finite() && self.yaw_rad.is_finite()
    }
}

/// The robot's rectangular footprint in `base_link` (the rear-axle centre for the car-like robot).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Footprint {
    /// Distance from `base_link` forward to the front bumper, metres.
    pub front_m: f64,
    /// Distance from `base_link` back to the rear bumper, metres (positive).
    pub rear_m: f64,
    /// Full width, metres.
    pub width_m: f64,
}

impl Footprint {
    pub fn length_m(&self) -> f64 {
        self.front_m + self.rear_m
    }

    /// Corners in `base_link`, counter-clockwise from front-left.
    pub fn corners(&self) -> [DVec2; 4] {
        let hw = 0.5 * self.width_m;
        [
            DVec2::new(self.front_m, hw),
            DVec2::new(-self.rear_m, hw),
            DVec2::new(-self.rear_m, -hw),
            DVec2::new(self.front_m, -hw),
        ]
    }

    /// Corners placed at `pose` in the parent frame.
    pub fn corners_at(&self, pose: &Pose2) -> [DVec2; 4] {
        self.corners().map(|c| pose.transform_point(c))
    }

    /// Centre of the rectangle in `base_link`.
    pub fn centre(&self) -> DVec2 {
        DVec2::new(0.5 * (self.front_m - self.rear_m), 0.0)
    }

    /// Signed distance from a point in `base_link` to the rectangle (negative inside).
    pub fn signed_distance(&self, p: DVec2) -> f64 {
        let c = self.centre();
        let half = DVec2::new(0.5 * self.length_m(), 0.5 * self.width_m);
        let q = (p - c).abs() - half;
        q.max(DVec2::ZERO).length() + q.x.max(q.y).min(0.0)
    }

    /// Whether a point in `base_link` lies inside or on the rectangle.
    pub fn contains(&self, p: DVec2) -> bool {
        self.signed_distance(p) <= 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn wrap_angle_range() {
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(0.5) - 0.5).abs() < 1e-12);
        assert!(wrap_angle(f64::NAN).is_nan());
    }

    #[test]
    fn footprint_signed_distance() {
        let f = Footprint {
            front_m: 1.0,
            rear_m: 0.2,
            width_m: 0.6,
        };
        assert!((f.signed_distance(DVec2::new(2.0, 0.0)) - 1.0).abs() < 1e-12);
        assert!((f.signed_distance(DVec2::new(0.4, 0.0)) + 0.3).abs() < 1e-12);
        assert!(f.contains(DVec2::new(-0.19, 0.29)));
        assert!(!f.contains(DVec2::new(-0.21, 0.0)));
    }

    proptest! {
        /// A pose composed with its inverse is the identity, and point transforms invert.
        #[test]
        fn pose_inverse(x in -50.0..50.0f64, y in -50.0..50.0f64, yaw in -4.0..4.0f64,
                        px in -10.0..10.0f64, py in -10.0..10.0f64) {
            let p = Pose2::new(x, y, yaw);
            let id = p.compose(&p.inverse());
            prop_assert!(id.x_m.abs() < 1e-9 && id.y_m.abs() < 1e-9 && id.yaw_rad.abs() < 1e-9);
            let q = DVec2::new(px, py);
            let back = p.inverse_transform_point(p.transform_point(q));
            prop_assert!((back - q).length() < 1e-9);
        }
    }
}
