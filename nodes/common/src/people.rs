//! Tracked or ground-truth people, as the planner and the maps see them.

use glam::DVec2;
use serde::{Deserialize, Serialize};

/// One person in a fixed frame (`odom`): position, velocity and how sure the source is.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Person {
    /// Track identity, stable while the tracker keeps the person.
    pub id: u64,
    pub position_m: DVec2,
    pub velocity_mps: DVec2,
    /// Body radius used as the person's footprint, metres.
    pub radius_m: f64,
    /// 0..1; ground truth is 1.
    pub reliability: f64,
}

impl Person {
    /// Position predicted under constant velocity after `dt_s` seconds.
    pub fn predict(&self, dt_s: f64) -> DVec2 {
        self.position_m + self.velocity_mps * dt_s
    }

    pub fn is_finite(&self) -> bool {
        self.position_m.is_finite()
            && self.velocity_mps.is_finite()
            && self.radius_m.is_finite()
            && self.reliability.is_finite()
    }
}

/// The people of one message (`/people`): their frame and the time their positions refer to.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PeopleStamped {
    pub stamp: crate::Time,
    pub frame_id: String,
    pub people: Vec<Person>,
}

impl PeopleStamped {
    /// The people moved into another frame by `to_target` (`target_T_frame`): positions
    /// transformed, velocities rotated.
    pub fn transformed(&self, target_frame: &str, to_target: &crate::Pose2) -> Self {
        let rot = DVec2::from_angle(to_target.yaw_rad);
        Self {
            stamp: self.stamp,
            frame_id: target_frame.to_string(),
            people: self
                .people
                .iter()
                .map(|p| Person {
                    position_m: to_target.transform_point(p.position_m),
                    velocity_mps: rot.rotate(p.velocity_mps),
                    ..p.clone()
                })
                .collect(),
        }
    }
}
