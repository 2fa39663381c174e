//! Regular 2D grids in a fixed frame (costmaps, distance fields, observation maps).

use glam::DVec2;
use serde::{Deserialize, Serialize};

/// Cell values of an occupancy grid, as in `nav_msgs/OccupancyGrid`: 0 free ... 100 occupied.
pub mod occupancy {
    pub const FREE: i8 = 0;
    pub const OCCUPIED: i8 = 100;
    pub const UNKNOWN: i8 = -1;
}

/// A row-major grid: cell `(ix, iy)` covers `[origin + (ix, iy) * res, origin + (ix+1, iy+1) * res)`.
/// Row 0 is the lowest `y`, as in ROS maps. The grid's axes are aligned with its frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridMap<T> {
    /// Frame of the grid (`odom`, `map`).
    pub frame_id: String,
    /// World position of the corner of cell (0, 0), metres.
    pub origin_m: DVec2,
    pub resolution_m: f64,
    pub width: usize,
    pub height: usize,
    pub data: Vec<T>,
}

impl<T: Clone> GridMap<T> {
    pub fn new(
        frame_id: impl Into<String>,
        origin_m: DVec2,
        resolution_m: f64,
        width: usize,
        height: usize,
        fill: T,
    ) -> Self {
        Self {
            frame_id: frame_id.into(),
            origin_m,
            resolution_m,
            width,
            height,
            data: vec![fill; width * height],
        }
    }
}

impl<T> GridMap<T> {
    /// The cell containing world point `p`, if inside the grid.
    pub fn cell_of(&self, p: DVec2) -> Option<(usize, usize)> {
        let q = (p - self.origin_m) / self.resolution_m;
        if !(q.x.is_finite() && q.y.is_finite()) || q.x < 0.0 || q.y < 0.0 {
            return None;
        }
        let (ix, iy) = (q.x.floor() as usize, q.y.floor() as usize);
        (ix < self.width && iy < self.height).then_some((ix, iy))
    }

    /// World position of the centre of cell `(ix, iy)`.
    pub fn cell_centre(&self, ix: usize, iy: usize) -> DVec2 {
        self.origin_m + (DVec2::new(ix as f64, iy as f64) + 0.5) * self.resolution_m
    }

    pub fn index(&self, ix: usize, iy: usize) -> usize {
        iy * self.width + ix
    }

    pub fn get(&self, ix: usize, iy: usize) -> Option<&T> {
        (ix < self.width && iy < self.height).then(|| &self.data[iy * self.width + ix])
    }

    pub fn get_mut(&mut self, ix: usize, iy: usize) -> Option<&mut T> {
        if ix < self.width && iy < self.height {
            let w = self.width;
            Some(&mut self.data[iy * w + ix])
        } else {
            None
        }
    }

    /// Value at world point `p`, if inside.
    pub fn at(&self, p: DVec2) -> Option<&T> {
        self.cell_of(p).and_then(|(ix, iy)| self.get(ix, iy))
    }

    /// Size of the grid, metres.
    pub fn extent_m(&self) -> DVec2 {
        DVec2::new(self.width as f64, self.height as f64) * self.resolution_m
    }
}

/// Distance to the nearest static obstacle and its gradient, anywhere in the plane.
/// The planner's static-obstacle cost needs both; the local maps build it.
pub trait DistanceField {
    /// Distance in metres from `p` to the nearest obstacle (negative inside obstacles, if the
    /// field is signed), and its gradient with respect to `p`. Outside the known area the field
    /// returns a large distance and a zero gradient.
    fn distance_and_gradient(&self, p: DVec2) -> (f64, DVec2);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_and_centres() {
        let g = GridMap::new("odom", DVec2::new(-1.0, -2.0), 0.5, 4, 6, 0u8);
        assert_eq!(g.cell_of(DVec2::new(-1.0, -2.0)), Some((0, 0)));
        assert_eq!(g.cell_of(DVec2::new(0.99, 0.99)), Some((3, 5)));
        assert_eq!(g.cell_of(DVec2::new(1.0, 0.0)), None);
        assert_eq!(g.cell_of(DVec2::new(f64::NAN, 0.0)), None);
        assert_eq!(g.cell_centre(1, 2), DVec2::new(-0.25, -0.75));
        assert_eq!(g.get(4, 0), None);
    }
}
