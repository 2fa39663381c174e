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
