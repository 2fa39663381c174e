//! Small analytic distance fields (discs and axis-aligned boxes) with exact gradients, and
//! their rasterisation into a costmap: scenes for tests, benchmarks and simple simulations.

use glam::DVec2;
use swan_common::grid::occupancy;
use swan_common::{DistanceField, GridMap};

/// Distance reported where there is nothing at all, metres.
pub const FAR_M: f64 = 1.0e3;

/// A union of discs and axis-aligned boxes; the signed distance to the nearest one.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ShapeField {
    /// `(centre, radius)`, metres.
    pub discs: Vec<(DVec2, f64)>,
    /// `(min corner, max corner)`, metres.
    pub boxes: Vec<(DVec2, DVec2)>,
}

impl ShapeField {
    /// No obstacles: every query is far away.
    pub fn open() -> Self {
        Self::default()
    }

    pub fn with_disc(mut self, centre: DVec2, radius_m: f64) -> Self {
        self.discs.push((centre, radius_m));
        self
    }

    pub fn with_box(mut self, min: DVec2, max: DVec2) -> Self {
        self.boxes.push((min.min(max), min.max(max)));
        self
    }
}

/// Signed distance from `p` to an axis-aligned box and its gradient (a subgradient on the
/// medial axis inside).
pub fn box_signed_distance(p: DVec2, centre: DVec2, half: DVec2) -> (f64, DVec2) {
    let d = p - centre;
    let sign = DVec2::new(
        if d.x < 0.0 { -1.0 } else { 1.0 },
        if d.y < 0.0 { -1.0 } else { 1.0 },
    );
    let q = d.abs() - half;
    if q.x > 0.0 || q.y > 0.0 {
        let outer = q.max(DVec2::ZERO);
        let len = outer.length();
        (len, sign * outer / len)
    } else if q.x > q.y {
        (q.x, DVec2::new(sign.x, 0.0))
    } else {
        (q.y, DVec2::new(0.0, sign.y))
    }
}

impl DistanceField for ShapeField {
    fn distance_and_gradient(&self, p: DVec2) -> (f64, DVec2) {
        let mut best = (FAR_M, DVec2::ZERO);
        if !p.is_finite() {
            return best;
        }
        for &(c, r) in &self.discs {
            let d = p - c;
            let len = d.length();
            let dist = len - r;
            if dist < best.0 {
                let g = if len > 1e-12 { d / len } else { DVec2::X };
                best = (dist, g);
            }
        }
        for &(lo, hi) in &self.boxes {
            let (dist, g) = box_signed_distance(p, 0.5 * (lo + hi), 0.5 * (hi - lo));
            if dist < best.0 {
                best = (dist, g);
            }
        }
        best
    }
}

/// A costmap of `field`: cells whose centre lies inside an obstacle are occupied, the rest free.
pub fn rasterize(
    field: &dyn DistanceField,
    origin_m: DVec2,
    resolution_m: f64,
    width: usize,
    height: usize,
) -> GridMap<i8> {
    let mut grid = GridMap::new(
        "odom",
        origin_m,
        resolution_m,
        width,
        height,
        occupancy::FREE,
    );
    for iy in 0..height {
        for ix in 0..width {
            let c = grid.cell_centre(ix, iy);
            if field.distance_and_gradient(c).0 <= 0.0 {
                let i = grid.index(ix, iy);
                grid.data[i] = occupancy::OCCUPIED;
            }
        }
    }
    grid
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn box_distance_cases() {
        let (d, g) = box_signed_distance(DVec2::new(3.0, 0.0), DVec2::ZERO, DVec2::new(1.0, 1.0));
        assert!((d - 2.0).abs() < 1e-12 && (g - DVec2::X).length() < 1e-12);
        let (d, _) = box_signed_distance(DVec2::new(4.0, 5.0), DVec2::ZERO, DVec2::new(1.0, 1.0));
        assert!((d - 5.0).abs() < 1e-12);
        let (d, g) = box_signed_distance(DVec2::new(0.0, -0.8), DVec2::ZERO, DVec2::new(1.0, 1.0));
        assert!((d + 0.2).abs() < 1e-12 && (g + DVec2::Y).length() < 1e-12);
        assert_eq!(
            ShapeField::open().distance_and_gradient(DVec2::ZERO).0,
            FAR_M
        );
    }

    proptest! {
        /// The field's gradient matches central differences away from kinks.
        #[test]
        fn shape_field_gradient(x in -5.0..5.0f64, y in -5.0..5.0f64) {
            let f = ShapeField::open()
                .with_disc(DVec2::new(1.0, 1.0), 0.5)
                .with_box(DVec2::new(-3.0, -1.0), DVec2::new(-1.0, 0.5));
            let p = DVec2::new(x, y);
            let (_, g) = f.distance_and_gradient(p);
            let h = 1e-6;
            let fx = (f.distance_and_gradient(p + DVec2::X * h).0 - f.distance_and_gradient(p - DVec2::X * h).0) / (2.0 * h);
            let fy = (f.distance_and_gradient(p + DVec2::Y * h).0 - f.distance_and_gradient(p - DVec2::Y * h).0) / (2.0 * h);
            // Kinks (medial axes, equidistant points) are measure zero; skip where differences disagree in both directions.
            let fd = DVec2::new(fx, fy);
            prop_assume!((fd.length() - 1.0).abs() < 1e-3);
            prop_assert!((fd - g).length() < 1e-4, "fd {fd} g {g}");
        }
    }
}
