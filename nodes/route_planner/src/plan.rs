//! Inflation, A* over the inflated grid, and path shortening.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use glam::DVec2;
use serde::{Deserialize, Serialize};
use swan_common::GridMap;

/// How the grid is inflated and searched.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlanParams {
    /// Radius of the circle around the robot's footprint: cells closer than this to an
    /// obstacle are out of bounds for the robot's centre, m.
    pub robot_radius_m: f64,
    /// Beyond the robot radius, cells within this extra distance cost more (up to
    /// `1 + clearance_cost`), so routes keep to the middle of corridors, m.
    pub clearance_m: f64,
    /// Extra cost per metre at the obstacle edge of the clearance band (falls linearly to 0).
    pub clearance_cost: f64,
    /// Occupancy at or above which a cell is an obstacle (0..100).
    pub occupied_threshold: i64,
    /// Unknown cells (-1) are treated as free when true, as obstacles when false.
    pub unknown_is_free: bool,
    /// Start or goal inside an inflated cell moves to the nearest free cell within this, m.
    pub snap_radius_m: f64,
    /// Spacing of the poses of the published path, m.
    pub path_spacing_m: f64,
}

impl Default for PlanParams {
    fn default() -> Self {
        Self {
            robot_radius_m: 0.45,
            clearance_m: 1.0,
            clearance_cost: 4.0,
            occupied_threshold: 65,
            unknown_is_free: false,
            snap_radius_m: 1.0,
            path_spacing_m: 0.25,
        }
    }
}

/// Why no route was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error("{what} ({x:.2}, {y:.2}) is outside the map")]
    OutsideMap { what: &'static str, x: f64, y: f64 },
    #[error(
        "{what} ({x:.2}, {y:.2}) has no free cell within {radius_m} m (walls or obstacles inflated by the robot radius)"
    )]
    Blocked {
        what: &'static str,
        x: f64,
        y: f64,
        radius_m: f64,
    },
    #[error(
        "no route from ({sx:.2}, {sy:.2}) to ({gx:.2}, {gy:.2}): they are not connected in the inflated map"
    )]
    NoPath { sx: f64, sy: f64, gx: f64, gy: f64 },
}

/// The map prepared for planning: distance of each cell to the nearest obstacle and the
/// traversal cost of each cell (`f32::INFINITY` where the robot's centre may not go).
#[derive(Debug, Clone)]
pub struct CostGrid {
    pub grid: GridMap<i8>,
    /// Distance from each cell centre to the nearest obstacle cell, m (approximate Euclidean).
    pub distance_m: Vec<f32>,
    /// Cost multiplier per cell, >= 1, infinite when blocked.
    pub cost: Vec<f32>,
    params: PlanParams,
}

impl CostGrid {
    pub fn new(grid: GridMap<i8>, params: &PlanParams) -> Self {
        let (w, h) = (grid.width, grid.height);
        let obstacle = |v: i8| {
            if v < 0 {
                !params.unknown_is_free
            } else {
                i64::from(v) >= params.occupied_threshold
            }
        };
        // Two-pass chamfer distance (1, sqrt 2), in cells.
        let mut d: Vec<f32> = grid
            .data
            .iter()
            .map(|&v| if obstacle(v) { 0.0 } else { f32::INFINITY })
            .collect();
        let s2 = std::f32::consts::SQRT_2;
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                let mut best = d[i];
                if x > 0 {
                    best = best.min(d[i - 1] + 1.0);
                }
                if y > 0 {
                    best = best.min(d[i - w] + 1.0);
                    if x > 0 {
                        best = best.min(d[i - w - 1] + s2);
                    }
                    if x + 1 < w {
                        best = best.min(d[i - w + 1] + s2);
                    }
                }
                d[i] = best;
            }
        }
        for y in (0..h).rev() {
            for x in (0..w).rev() {
                let i = y * w + x;
                let mut best = d[i];
                if x + 1 < w {
                    best = best.min(d[i + 1] + 1.0);
                }
                if y + 1 < h {
                    best = best.min(d[i + w] + 1.0);
                    if x + 1 < w {
                        best = best.min(d[i + w + 1] + s2);
                    }
                    if x > 0 {
                        best = best.min(d[i + w - 1] + s2);
                    }
                }
                d[i] = best;
            }
        }
        let res = grid.resolution_m as f32;
        let radius = params.robot_radius_m as f32;
        let band = params.clearance_m.max(1e-9) as f32;
        let distance_m: Vec<f32> = d.iter().map(|c| c * res).collect();
        let cost = distance_m
            .iter()
            .map(|&dm| {
                if dm < radius {
                    f32::INFINITY
                } else {
                    let inside = ((radius + band - dm) / band).clamp(0.0, 1.0);
                    1.0 + params.clearance_cost as f32 * inside
                }
            })
            .collect();
        Self {
            grid,
            distance_m,
            cost,
            params: params.clone(),
        }
    }

    pub fn params(&self) -> &PlanParams {
        &self.params
    }

    fn cost_at(&self, x: usize, y: usize) -> f32 {
        self.cost[y * self.grid.width + x]
    }

    /// Whether the robot's centre may be at `p`.
    pub fn is_free(&self, p: DVec2) -> bool {
        self.grid
            .cell_of(p)
            .is_some_and(|(x, y)| self.cost_at(x, y).is_finite())
    }

    /// The nearest traversable cell to `p` within the snap radius.
    fn snap(&self, what: &'static str, p: DVec2) -> Result<(usize, usize), PlanError> {
        let (cx, cy) = self.grid.cell_of(p).ok_or(PlanError::OutsideMap {
            what,
            x: p.x,
            y: p.y,
        })?;
        if self.cost_at(cx, cy).is_finite() {
            return Ok((cx, cy));
        }
        let r = (self.params.snap_radius_m / self.grid.resolution_m).ceil() as i64;
        let mut best: Option<((usize, usize), i64)> = None;
        for dy in -r..=r {
            for dx in -r..=r {
                let d2 = dx * dx + dy * dy;
                if d2 > r * r || best.is_some_and(|(_, b)| b <= d2) {
                    continue;
                }
                let (x, y) = (cx as i64 + dx, cy as i64 + dy);
                if x < 0 || y < 0 || x as usize >= self.grid.width || y as usize >= self.grid.height
                {
                    continue;
                }
                if self.cost_at(x as usize, y as usize).is_finite() {
                    best = Some(((x as usize, y as usize), d2));
                }
            }
        }
        best.map(|(c, _)| c).ok_or(PlanError::Blocked {
            what,
            x: p.x,
            y: p.y,
            radius_m: self.params.snap_radius_m,
        })
    }

    /// A* (8-connected, no corner cutting, octile heuristic) from `start` to `goal`, then
    /// shortened by line of sight and resampled every `path_spacing_m`. The first point is
    /// `start`, the last `goal` (or the snapped cells' centres when they were blocked).
    pub fn plan(&self, start: DVec2, goal: DVec2) -> Result<Vec<DVec2>, PlanError> {
        let s = self.snap("start", start)?;
        let g = self.snap("goal", goal)?;
        let cells = self.astar(s, g).ok_or(PlanError::NoPath {
            sx: start.x,
            sy: start.y,
            gx: goal.x,
            gy: goal.y,
        })?;
        let mut pts: Vec<DVec2> = cells
            .iter()
            .map(|&(x, y)| self.grid.cell_centre(x, y))
            .collect();
        // Exact endpoints where they are traversable.
        if let Some(first) = pts.first_mut()
            && self.is_free(start)
        {
            *first = start;
        }
        if let Some(last) = pts.last_mut()
            && self.is_free(goal)
        {
            *last = goal;
        }
        let short = self.shorten(&pts);
        Ok(resample(&short, self.params.path_spacing_m))
    }

    fn astar(&self, s: (usize, usize), g: (usize, usize)) -> Option<Vec<(usize, usize)>> {
        let w = self.grid.width;
        let n = w * self.grid.height;
        let idx = |(x, y): (usize, usize)| y * w + x;
        let h = |(x, y): (usize, usize)| {
            let dx = (x as f32 - g.0 as f32).abs();
            let dy = (y as f32 - g.1 as f32).abs();
            dx.max(dy) + (std::f32::consts::SQRT_2 - 1.0) * dx.min(dy)
        };
        let mut cost_so_far = vec![f32::INFINITY; n];
        let mut came_from = vec![u32::MAX; n];
        let mut open = BinaryHeap::new();
        cost_so_far[idx(s)] = 0.0;
        open.push(Open {
            f: h(s),
            g: 0.0,
            cell: idx(s) as u32,
        });
        let goal_i = idx(g);
        while let Some(Open { g: gc, cell, .. }) = open.pop() {
            let ci = cell as usize;
            if gc > cost_so_far[ci] {
                continue;
            }
            if ci == goal_i {
                let mut path = vec![(ci % w, ci / w)];
                let mut c = ci;
                while came_from[c] != u32::MAX {
                    c = came_from[c] as usize;
                    path.push((c % w, c / w));
                }
                path.reverse();
                return Some(path);
            }
            let (x, y) = ((ci % w) as i64, (ci / w) as i64);
            let here = self.cost[ci];
            for (dx, dy) in [
                (1, 0),
                (-1, 0),
                (0, 1),
                (0, -1),
                (1, 1),
                (1, -1),
                (-1, 1),
                (-1, -1),
            ] {
                let (nx, ny) = (x + dx, y + dy);
                if nx < 0 || ny < 0 || nx as usize >= w || ny as usize >= self.grid.height {
                    continue;
                }
                let (nx, ny) = (nx as usize, ny as usize);
                let there = self.cost_at(nx, ny);
                if !there.is_finite() {
                    continue;
                }
                let diagonal = dx != 0 && dy != 0;
                if diagonal
                    && !(self.cost_at(nx, y as usize).is_finite()
                        && self.cost_at(x as usize, ny).is_finite())
                {
                    continue;
                }
                let step = if diagonal {
                    std::f32::consts::SQRT_2
                } else {
                    1.0
                };
                let ng = gc + step * 0.5 * (here + there);
                let ni = ny * w + nx;
                if ng < cost_so_far[ni] {
                    cost_so_far[ni] = ng;
                    came_from[ni] = ci as u32;
                    open.push(Open {
                        f: ng + h((nx, ny)),
                        g: ng,
                        cell: ni as u32,
                    });
                }
            }
        }
        None
    }

    /// Greedy line-of-sight shortcuts: from each kept point, the farthest later point whose
    /// straight segment costs (the cost field integrated along it) no more than the stretch of
    /// the A* path it replaces. The A* path is optimal for that cost, so a shortcut only removes
    /// the grid's zig-zag: it never cuts a corner closer to a wall than the search went (a
    /// doorway is still crossed through its middle, not diagonally past its jamb).
    fn shorten(&self, pts: &[DVec2]) -> Vec<DVec2> {
        if pts.len() <= 2 {
            return pts.to_vec();
        }
        // Cumulative cost along the path.
        let mut cum = vec![0.0f64; pts.len()];
        for k in 1..pts.len() {
            cum[k] = cum[k - 1]
                + self
                    .segment_cost(pts[k - 1], pts[k])
                    .unwrap_or(f64::INFINITY);
        }
        let mut out = vec![pts[0]];
        let mut i = 0;
        while i < pts.len() - 1 {
            let mut best = i + 1;
            for j in (i + 2)..pts.len() {
                let along = cum[j] - cum[i];
                if self
                    .segment_cost(pts[i], pts[j])
                    .is_some_and(|c| c <= along * (1.0 + 1e-6) + 1e-9)
                {
                    best = j;
                }
            }
            out.push(pts[best]);
            i = best;
        }
        out
    }

    /// The cost field integrated along the segment (metres times cost), `None` if it crosses a
    /// blocked cell or leaves the map.
    fn segment_cost(&self, a: DVec2, b: DVec2) -> Option<f64> {
        let len = (b - a).length();
        let steps = (len / (0.25 * self.grid.resolution_m)).ceil().max(1.0) as usize;
        let ds = len / steps as f64;
        let mut total = 0.0;
        for k in 0..=steps {
            let p = a.lerp(b, k as f64 / steps as f64);
            let (x, y) = self.grid.cell_of(p)?;
            let c = self.cost_at(x, y);
            if !c.is_finite() {
                return None;
            }
            let w = if k == 0 || k == steps { 0.5 } else { 1.0 };
            total += w * ds * f64::from(c);
        }
        Some(total)
    }
}

#[derive(Debug, PartialEq)]
struct Open {
    f: f32,
    g: f32,
    cell: u32,
}
impl Eq for Open {}
impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        // Min-heap on f, ties to the larger g (deeper), then cell for determinism.
        other
            .f
            .total_cmp(&self.f)
            .then(self.g.total_cmp(&other.g))
            .then(other.cell.cmp(&self.cell))
    }
}
impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// Points every `spacing_m` along a polyline, keeping its first and last points.
pub fn resample(pts: &[DVec2], spacing_m: f64) -> Vec<DVec2> {
    let Some(&first) = pts.first() else {
        return Vec::new();
    };
    let mut out = vec![first];
    let mut carry = 0.0;
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let len = (b - a).length();
        let mut s = spacing_m - carry;
        while s < len {
            out.push(a.lerp(b, s / len));
            s += spacing_m;
        }
        carry = len - (s - spacing_m);
    }
    let last = pts[pts.len() - 1];
    if out.last().is_none_or(|p| (*p - last).length() > 1e-9) {
        out.push(last);
    }
    out
}

/// Length of a polyline, m.
pub fn length_m(pts: &[DVec2]) -> f64 {
    pts.windows(2).map(|w| (w[1] - w[0]).length()).sum()
}

/// Distance from `p` to the nearest point of the polyline.
pub fn distance_to_polyline(p: DVec2, pts: &[DVec2]) -> f64 {
    match pts {
        [] => f64::INFINITY,
        [only] => (p - *only).length(),
        _ => pts
            .windows(2)
            .map(|w| {
                let (a, b) = (w[0], w[1]);
                let ab = b - a;
                let t = if ab.length_squared() > 0.0 {
                    ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                (p - (a + ab * t)).length()
            })
            .fold(f64::INFINITY, f64::min),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swan_common::grid::occupancy::{FREE, OCCUPIED, UNKNOWN};

    /// A 10 x 6 m room at 0.1 m with a wall across x = 5 and a 1.4 m door at y in [4, 5.4].
    fn room_with_door() -> GridMap<i8> {
        let mut g = GridMap::new("map", DVec2::ZERO, 0.1, 100, 60, FREE);
        for y in 0..60 {
            for x in 0..100 {
                let border = x == 0 || y == 0 || x == 99 || y == 59;
                let wall = (50..52).contains(&x) && !(40..54).contains(&y);
                if border || wall {
                    let i = g.index(x, y);
                    g.data[i] = OCCUPIED;
                }
            }
        }
        g
    }

    fn clear_of_walls(c: &CostGrid, path: &[DVec2]) {
        for w in path.windows(2) {
            for k in 0..=20 {
                let p = w[0].lerp(w[1], f64::from(k) / 20.0);
                assert!(c.is_free(p), "path point {p} is inside the inflated walls");
            }
        }
    }

    #[test]
    fn goes_through_the_door_and_keeps_clear() {
        let c = CostGrid::new(room_with_door(), &PlanParams::default());
        let (s, g) = (DVec2::new(2.0, 1.5), DVec2::new(8.0, 1.5));
        let path = c.plan(s, g).expect("route");
        assert_eq!(path[0], s);
        assert_eq!(*path.last().expect("non-empty"), g);
        clear_of_walls(&c, &path);
        assert!(
            path.iter()
                .any(|p| (p.x - 5.1).abs() < 0.3 && p.y > 4.0 && p.y < 5.4)
        );
        let len = length_m(&path);
        // Straight-line lower bound through the door's centre is ~ 2 * hypot(3, 3.2) = 8.8 m.
        assert!(len > 8.5 && len < 10.5, "length {len}");
        for w in path.windows(2) {
            assert!((w[1] - w[0]).length() <= 0.25 + 1e-9);
        }
    }

    #[test]
    fn shortening_makes_straight_lines_in_the_open() {
        let g = GridMap::new("map", DVec2::ZERO, 0.1, 100, 100, FREE);
        let c = CostGrid::new(g, &PlanParams::default());
        let (s, e) = (DVec2::new(1.0, 1.0), DVec2::new(9.0, 6.0));
        let path = c.plan(s, e).expect("route");
        assert!((length_m(&path) - (e - s).length()).abs() < 1e-6);
    }

    #[test]
    fn closed_door_is_no_path_and_blocked_goal_is_named() {
        let mut g = room_with_door();
        for y in 40..54 {
            for x in 50..52 {
                let i = g.index(x, y);
                g.data[i] = OCCUPIED;
            }
        }
        let c = CostGrid::new(g, &PlanParams::default());
        assert!(matches!(
            c.plan(DVec2::new(2.0, 1.5), DVec2::new(8.0, 1.5)),
            Err(PlanError::NoPath { .. })
        ));
        assert!(matches!(
            c.plan(DVec2::new(2.0, 1.5), DVec2::new(20.0, 1.5)),
            Err(PlanError::OutsideMap { what: "goal", .. })
        ));
        let p = PlanParams {
            snap_radius_m: 0.1,
            ..PlanParams::default()
        };
        let c = CostGrid::new(room_with_door(), &p);
        let e = c
            .plan(DVec2::new(2.0, 1.5), DVec2::new(5.05, 1.5))
            .expect_err("in wall");
        assert!(matches!(e, PlanError::Blocked { what: "goal", .. }), "{e}");
    }

    #[test]
    fn start_in_the_inflation_snaps_out() {
        let c = CostGrid::new(room_with_door(), &PlanParams::default());
        // 0.3 m from the left border wall: inside the 0.45 m inflation.
        let path = c
            .plan(DVec2::new(0.4, 3.0), DVec2::new(3.0, 3.0))
            .expect("route");
        assert!(c.is_free(path[0]));
        assert!((path[0] - DVec2::new(0.4, 3.0)).length() < 0.4);
    }

    #[test]
    fn unknown_cells_follow_the_setting() {
        let mut g = GridMap::new("map", DVec2::ZERO, 0.1, 60, 20, FREE);
        for y in 0..20 {
            for x in 28..32 {
                let i = g.index(x, y);
                g.data[i] = UNKNOWN;
            }
        }
        let (s, e) = (DVec2::new(1.0, 1.0), DVec2::new(5.0, 1.0));
        let strict = CostGrid::new(g.clone(), &PlanParams::default());
        assert!(strict.plan(s, e).is_err());
        let lax = CostGrid::new(
            g,
            &PlanParams {
                unknown_is_free: true,
                ..PlanParams::default()
            },
        );
        assert!(lax.plan(s, e).is_ok());
    }

    #[test]
    fn resample_and_distance() {
        let pts = [DVec2::ZERO, DVec2::new(1.0, 0.0), DVec2::new(1.0, 1.0)];
        let r = resample(&pts, 0.3);
        assert_eq!(r.first(), Some(&DVec2::ZERO));
        assert_eq!(r.last(), Some(&DVec2::new(1.0, 1.0)));
        for w in r.windows(2) {
            assert!((w[1] - w[0]).length() <= 0.3 + 1e-9);
        }
        assert!((distance_to_polyline(DVec2::new(0.5, 0.4), &pts) - 0.4).abs() < 1e-12);
        assert!((distance_to_polyline(DVec2::new(2.0, 0.5), &pts) - 1.0).abs() < 1e-12);
    }
}
