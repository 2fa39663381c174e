//! A planar odometry reading (what `nav_msgs/Odometry` carries for a ground robot).

use crate::{DVec2, Pose2, Time};

/// Pose of `child_frame_id` in `frame_id`, and the base's velocity in its own frame.
#[derive(Debug, Clone, PartialEq)]
pub struct OdometryReading {
    pub stamp: Time,
    pub frame_id: String,
    pub child_frame_id: String,
    pub pose: Pose2,
    /// Velocity of the base in its own frame (x forward, y left), m/s.
    pub velocity_mps: DVec2,
    pub yaw_rate_radps: f64,
}

impl OdometryReading {
    /// The base's velocity in `frame_id` (rotated by the pose's yaw), m/s.
    pub fn velocity_in_frame_mps(&self) -> DVec2 {
        DVec2::from_angle(self.pose.yaw_rad).rotate(self.velocity_mps)
    }

    pub fn is_finite(&self) -> bool {
        self.pose.is_finite() && self.velocity_mps.is_finite() && self.yaw_rate_radps.is_finite()
    }
}
