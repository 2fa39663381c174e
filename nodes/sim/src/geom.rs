//! Small planar geometry helpers used by the world, the crowd, the lidars and the contacts.

use swan_common::DVec2;

/// A line segment of static geometry (wall or obstacle edge).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    pub a: DVec2,
    pub b: DVec2,
}

impl Segment {
    pub fn new(a: DVec2, b: DVec2) -> Self {
        Self { a, b }
    }

    /// Closest point on the segment to `p`.
    pub fn closest_point(&self, p: DVec2) -> DVec2 {
        let e = self.b - self.a;
        let len2 = e.length_squared();
        if len2 <= 0.0 {
            return self.a;
        }
        let t = ((p - self.a).dot(e) / len2).clamp(0.0, 1.0);
        self.a + e * t
    }

    pub fn distance(&self, p: DVec2) -> f64 {
        (p - self.closest_point(p)).length()
    }

    /// Whether this segment and `other` share a point (touching counts).
    pub fn intersects(&self, other: &Segment) -> bool {
        segments_intersect(self.a, self.b, other.a, other.b)
    }

    pub fn min(&self) -> DVec2 {
        self.a.min(self.b)
    }

    pub fn max(&self) -> DVec2 {
        self.a.max(self.b)
    }
}

fn orient(a: DVec2, b: DVec2, c: DVec2) -> f64 {
    (b - a).perp_dot(c - a)
}

fn on_segment(a: DVec2, b: DVec2, p: DVec2) -> bool {
    p.x >= a.x.min(b.x) && p.x <= a.x.max(b.x) && p.y >= a.y.min(b.y) && p.y <= a.y.max(b.y)
}

/// Closed-segment intersection test (collinear overlaps and touching ends count).
pub fn segments_intersect(p1: DVec2, p2: DVec2, q1: DVec2, q2: DVec2) -> bool {
    let d1 = orient(q1, q2, p1);
    let d2 = orient(q1, q2, p2);
    let d3 = orient(p1, p2, q1);
    let d4 = orient(p1, p2, q2);
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    (d1 == 0.0 && on_segment(q1, q2, p1))
        || (d2 == 0.0 && on_segment(q1, q2, p2))
        || (d3 == 0.0 && on_segment(p1, p2, q1))
        || (d4 == 0.0 && on_segment(p1, p2, q2))
}

/// Even-odd point-in-polygon test (boundary points may go either way).
pub fn point_in_polygon(p: DVec2, poly: &[DVec2]) -> bool {
    let mut inside = false;
    let n = poly.len();
    let mut j = n.wrapping_sub(1);
    for i in 0..n {
        let (a, b) = (poly[i], poly[j]);
        if (a.y > p.y) != (b.y > p.y) {
            let x = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
            if p.x < x {
                inside = !inside;
            }
        }
        j = i;
    }
    inside
}

/// Signed area (positive for counter-clockwise vertex order).
pub fn polygon_area(poly: &[DVec2]) -> f64 {
    let n = poly.len();
    (0..n)
        .map(|i| poly[i].perp_dot(poly[(i + 1) % n]))
        .sum::<f64>()
        * 0.5
}

/// Whether a convex quadrilateral (or any polygon, given as corners) overlaps a segment:
/// an end inside, or the segment crossing an edge.
pub fn polygon_touches_segment(poly: &[DVec2], s: &Segment) -> bool {
    if point_in_polygon(s.a, poly) || point_in_polygon(s.b, poly) {
        return true;
    }
    let n = poly.len();
    (0..n).any(|i| segments_intersect(poly[i], poly[(i + 1) % n], s.a, s.b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basics() {
        let s = Segment::new(DVec2::new(0.0, 0.0), DVec2::new(2.0, 0.0));
        assert_eq!(s.distance(DVec2::new(1.0, 1.0)), 1.0);
        assert_eq!(s.distance(DVec2::new(3.0, 0.0)), 1.0);
        let t = Segment::new(DVec2::new(1.0, -1.0), DVec2::new(1.0, 1.0));
        assert!(s.intersects(&t));
        let u = Segment::new(DVec2::new(3.0, -1.0), DVec2::new(3.0, 1.0));
        assert!(!s.intersects(&u));
        let sq = [
            DVec2::new(0.0, 0.0),
            DVec2::new(1.0, 0.0),
            DVec2::new(1.0, 1.0),
            DVec2::new(0.0, 1.0),
        ];
        assert!(point_in_polygon(DVec2::new(0.5, 0.5), &sq));
        assert!(!point_in_polygon(DVec2::new(1.5, 0.5), &sq));
        assert_eq!(polygon_area(&sq), 1.0);
        assert!(polygon_touches_segment(&sq, &t));
        assert!(!polygon_touches_segment(&sq, &u));
    }
}
