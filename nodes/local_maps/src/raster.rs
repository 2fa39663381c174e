//! Segment rasterisation on a unit grid, shared by the costmap's ray tracing and the
//! observation encoder's trajectory drawing.
//!
//! Coordinates are in cell units: cell `(i, j)` is the half-open square `[i, i+1) x [j, j+1)`.
//! A segment covers exactly the cells that contain at least one of its points (end points
//! included). Crossing parameters are computed directly from the start point at every step
//! (`(boundary - start) * (1 / delta)`) rather than accumulated, so the result depends only on
//! the two end points and an independent per-cell test with the same formula (the golden
//! script's) reproduces it exactly.

use glam::DVec2;

/// Clips segment `a -> b` to the box `[0, w] x [0, h]` (Liang-Barsky). Returns the clipped end
/// points, or `None` if the segment misses the box or is not finite. Unclipped ends are
/// returned bit-for-bit, so a segment inside the box is traversed exactly as given.
pub fn clip_to_box(a: DVec2, b: DVec2, w: f64, h: f64) -> Option<(DVec2, DVec2)> {
    if !(a.is_finite() && b.is_finite()) {
        return None;
    }
    let d = b - a;
    let mut t0 = 0.0f64;
    let mut t1 = 1.0f64;
    for (p, q) in [(-d.x, a.x), (d.x, w - a.x), (-d.y, a.y), (d.y, h - a.y)] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    if t0 > t1 {
        return None;
    }
    let s = if t0 > 0.0 { a + d * t0 } else { a };
    let e = if t1 < 1.0 { a + d * t1 } else { b };
    Some((s, e))
}

/// Visits, in order from `a` to `b`, every cell containing a point of the segment, at most
/// `max_cells` of them. `visit` returns `false` to stop early. Non-finite input visits nothing.
pub fn traverse(a: DVec2, b: DVec2, max_cells: usize, mut visit: impl FnMut(i64, i64) -> bool) {
    if !(a.is_finite() && b.is_finite()) || max_cells == 0 {
        return;
    }
    let d = b - a;
    let (mut ix, mut iy) = (a.x.floor() as i64, a.y.floor() as i64);
    let (ex, ey) = (b.x.floor() as i64, b.y.floor() as i64);
    let sx: i64 = if d.x > 0.0 {
        1
    } else if d.x < 0.0 {
        -1
    } else {
        0
    };
    let sy: i64 = if d.y > 0.0 {
        1
    } else if d.y < 0.0 {
        -1
    } else {
        0
    };
    // Reciprocals once, so each crossing parameter is one multiplication from the start point
    // (never accumulated: it depends only on the end points and the boundary).
    let (inv_x, inv_y) = (1.0 / d.x, 1.0 / d.y);
    // Parameter at which the segment leaves the current cell along each axis. Moving in the
    // positive direction the next cell starts at the boundary itself; moving in the negative
    // direction the boundary point still belongs to the current cell.
    let exit_x = |ix: i64| match sx {
        1 => ((ix + 1) as f64 - a.x) * inv_x,
        -1 => (ix as f64 - a.x) * inv_x,
        _ => f64::INFINITY,
    };
    let exit_y = |iy: i64| match sy {
        1 => ((iy + 1) as f64 - a.y) * inv_y,
        -1 => (iy as f64 - a.y) * inv_y,
        _ => f64::INFINITY,
    };
    if !visit(ix, iy) {
        return;
    }
    let (mut tx, mut ty) = (exit_x(ix), exit_y(iy));
    let mut visited = 1;
    while (ix != ex || iy != ey) && visited < max_cells {
        if tx > 1.0 && ty > 1.0 {
            // Rounding left the end cell unreached; the segment has no more points.
            break;
        }
        if tx < ty {
            ix += sx;
            tx = exit_x(ix);
        } else if ty < tx {
            iy += sy;
            ty = exit_y(iy);
        } else if sx == sy {
            // Through a corner with both axes in the same direction: the diagonal cell is next.
            ix += sx;
            iy += sy;
            tx = exit_x(ix);
            ty = exit_y(iy);
        } else if sx > 0 {
            // Through a corner in mixed directions: the cell entered along the positive axis
            // starts at the corner, the one along the negative axis just after it.
            ix += 1;
            tx = exit_x(ix);
        } else {
            iy += 1;
            ty = exit_y(iy);
        }
        visited += 1;
        if !visit(ix, iy) {
            return;
        }
    }
}

/// Like [`traverse`], with crossing parameters accumulated and corner ties broken either way:
/// a branch-free inner loop for ray-traced clearing, where one cell more or less at an exact
/// corner does not matter. Visits `|dx| + |dy| + 1` cells (in cells), at most `max_cells`.
pub fn traverse_fast(a: DVec2, b: DVec2, max_cells: usize, mut visit: impl FnMut(i64, i64)) {
    if !(a.is_finite() && b.is_finite()) {
        return;
    }
    let d = b - a;
    let (mut ix, mut iy) = (a.x.floor() as i64, a.y.floor() as i64);
    let (ex, ey) = (b.x.floor() as i64, b.y.floor() as i64);
    let sx: i64 = if d.x >= 0.0 { 1 } else { -1 };
    let sy: i64 = if d.y >= 0.0 { 1 } else { -1 };
    let first = |i: i64, s: i64, a: f64, d: f64| {
        if d == 0.0 {
            f64::INFINITY
        } else {
            ((i + i64::from(s > 0)) as f64 - a) / d
        }
    };
    let mut tx = first(ix, sx, a.x, d.x);
    let mut ty = first(iy, sy, a.y, d.y);
    let dtx = if d.x == 0.0 {
        f64::INFINITY
    } else {
        (1.0 / d.x).abs()
    };
    let dty = if d.y == 0.0 {
        f64::INFINITY
    } else {
        (1.0 / d.y).abs()
    };
    let n = ex
        .abs_diff(ix)
        .saturating_add(ey.abs_diff(iy))
        .saturating_add(1);
    let n = usize::try_from(n).unwrap_or(usize::MAX).min(max_cells);
    for _ in 0..n {
        visit(ix, iy);
        let step_x = tx < ty;
        let fx = i64::from(step_x);
        ix += sx * fx;
        iy += sy * (1 - fx);
        tx += if step_x { dtx } else { 0.0 };
        ty += if step_x { 0.0 } else { dty };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cells(a: (f64, f64), b: (f64, f64)) -> Vec<(i64, i64)> {
        let mut out = Vec::new();
        traverse(DVec2::new(a.0, a.1), DVec2::new(b.0, b.1), 1000, |i, j| {
            out.push((i, j));
            true
        });
        out
    }

    #[test]
    fn horizontal_and_single_cell() {
        assert_eq!(
            cells((0.5, 0.5), (3.2, 0.7)),
            [(0, 0), (1, 0), (2, 0), (3, 0)]
        );
        assert_eq!(cells((0.5, 0.5), (0.6, 0.9)), [(0, 0)]);
        assert_eq!(cells((2.5, 1.5), (0.1, 1.5)), [(2, 1), (1, 1), (0, 1)]);
    }

    #[test]
    fn corners_follow_half_open_cells() {
        // Up-right through the corner (1, 1): the corner point lies in cell (1, 1).
        assert_eq!(cells((0.5, 0.5), (1.5, 1.5)), [(0, 0), (1, 1)]);
        // Down-left through (1, 1): the corner belongs to (1, 1), then (0, 0).
        assert_eq!(cells((1.5, 1.5), (0.5, 0.5)), [(1, 1), (0, 0)]);
        // Up-left through (1, 1): before it (1, 0), the corner (1, 1), after it (0, 1).
        assert_eq!(cells((1.5, 0.5), (0.5, 1.5)), [(1, 0), (1, 1), (0, 1)]);
        // Down-right through (1, 1): (0, 1), the corner (1, 1), then (1, 0).
        assert_eq!(cells((0.5, 1.5), (1.5, 0.5)), [(0, 1), (1, 1), (1, 0)]);
    }

    #[test]
    fn end_on_boundary() {
        // Ends exactly on x = 2 moving right: that point lies in cell 2.
        assert_eq!(cells((0.5, 0.5), (2.0, 0.5)), [(0, 0), (1, 0), (2, 0)]);
        // Ends exactly on x = 1 moving left: that point lies in cell 1.
        assert_eq!(cells((2.5, 0.5), (1.0, 0.5)), [(2, 0), (1, 0)]);
    }

    #[test]
    fn cap_and_non_finite() {
        let mut n = 0;
        traverse(DVec2::ZERO, DVec2::new(1e9, 0.3), 5, |_, _| {
            n += 1;
            true
        });
        assert_eq!(n, 5);
        assert!(cells((f64::NAN, 0.0), (1.0, 1.0)).is_empty());
        assert!(cells((0.0, 0.0), (f64::INFINITY, 1.0)).is_empty());
    }

    #[test]
    fn fast_traversal_covers_the_same_cells_off_corners() {
        let cases = [
            ((0.5, 0.5), (3.2, 0.7)),
            ((2.5, 1.5), (0.1, 1.5)),
            ((0.31, 0.77), (7.9, 3.13)),
            ((7.9, 3.13), (0.31, 0.77)),
            ((4.2, 0.3), (0.7, 5.9)),
            ((1.5, 1.5), (1.7, 1.2)),
        ];
        for (a, b) in cases {
            let mut fast = Vec::new();
            traverse_fast(DVec2::new(a.0, a.1), DVec2::new(b.0, b.1), 1000, |i, j| {
                fast.push((i, j))
            });
            assert_eq!(fast, cells(a, b), "{a:?} -> {b:?}");
        }
    }

    #[test]
    fn clipping() {
        let (s, e) = clip_to_box(DVec2::new(-1.0, 0.5), DVec2::new(3.0, 0.5), 2.0, 2.0)
            .expect("crosses the box");
        assert_eq!(s, DVec2::new(0.0, 0.5));
        assert_eq!(e, DVec2::new(2.0, 0.5));
        let a = DVec2::new(0.3, 0.7);
        let b = DVec2::new(1.9, 1.1);
        assert_eq!(clip_to_box(a, b, 2.0, 2.0), Some((a, b)));
        assert_eq!(
            clip_to_box(DVec2::new(-1.0, 3.0), DVec2::new(-0.5, 5.0), 2.0, 2.0),
            None
        );
        assert_eq!(clip_to_box(DVec2::new(f64::NAN, 0.0), b, 2.0, 2.0), None);
    }
}
