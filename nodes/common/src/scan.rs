//! A planar laser scan in the lidar's own frame.

use glam::DVec2;
use serde::{Deserialize, Serialize};

/// A 2D lidar scan, with the same conventions as `sensor_msgs/LaserScan`: beam `i` points at
/// `angle_min_rad + i * angle_increment_rad` (CCW from the lidar's x axis); a beam without a
/// return reads `+inf`; readings outside `[range_min_m, range_max_m]` are invalid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scan {
    /// Time of the first beam.
    pub stamp: crate::Time,
    /// Frame of the lidar (`laser_front`, `laser_rear`).
    pub frame_id: String,
    pub angle_min_rad: f64,
    pub angle_increment_rad: f64,
    /// Time between beams, seconds (0 if unknown).
    pub time_increment_s: f64,
    /// Time between scans, seconds.
    pub scan_time_s: f64,
    pub range_min_m: f64,
    pub range_max_m: f64,
    pub ranges_m: Vec<f32>,
    /// Optional per-beam intensities; empty when the lidar gives none.
    pub intensities: Vec<f32>,
}

impl Scan {
    pub fn beam_angle_rad(&self, i: usize) -> f64 {
        self.angle_min_rad + i as f64 * self.angle_increment_rad
    }

    /// Whether beam `i` holds a usable return (finite and inside the lidar's range limits).
    pub fn is_valid(&self, i: usize) -> bool {
        match self.ranges_m.get(i) {
            Some(&r) => {
                let r = r as f64;
                r.is_finite() && r >= self.range_min_m && r <= self.range_max_m && r > 0.0
            }
            None => false,
        }
    }

    /// The end point of beam `i` in the lidar frame, if the beam is valid.
    pub fn point(&self, i: usize) -> Option<DVec2> {
        if !self.is_valid(i) {
            return None;
        }
        let a = self.beam_angle_rad(i);
        let r = self.ranges_m[i] as f64;
        Some(DVec2::new(r * a.cos(), r * a.sin()))
    }

    /// Valid end points with their beam indices, in the lidar frame.
    pub fn points(&self) -> impl Iterator<Item = (usize, DVec2)> + '_ {
        (0..self.ranges_m.len()).filter_map(|i| self.point(i).map(|p| (i, p)))
    }
}
