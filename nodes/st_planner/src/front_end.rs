//! Front end: an 8-connected A* path on the local costmap (obstacles inflated by the robot's
//! half width, steps dearer closer than `preferred_clearance_m` beyond that), shortened by line
//! of sight, cut into waypoints, with an initial time allocation from a trapezoidal speed
//! profile at `v_th`/`a_th`.

use crate::params::StPlannerParams;
use glam::DVec2;
use std::cmp::Ordering;
use std::collections::BinaryHeap;
use swan_common::GridMap;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrontEndError {
    #[error(
        "costmap is malformed: {width} x {height} cells, {len} values, resolution {resolution_m} m"
    )]
    BadGrid {
        width: usize,
        height: usize,
        len: usize,
        resolution_m: f64,
    },
    #[error("start ({x_m}, {y_m}) lies outside the costmap")]
    StartOutside { x_m: f64, y_m: f64 },
    #[error("start or goal is not finite")]
    NonFinite,
}

/// A path from the start toward the goal.
#[derive(Debug, Clone, PartialEq)]
pub struct FrontEndPath {
    /// Shortened polyline, start first.
    pub points: Vec<DVec2>,
    /// Whether the path ends at the requested goal (false: the nearest reachable free cell).
    pub reached_goal: bool,
    /// The goal lies outside the grid and the path reached the free border cell nearest to
    /// it: beyond the grid nothing is known, so the caller may continue straight to the goal.
    pub exits_toward_goal: bool,
    /// Expanded A* nodes (a cost measure).
    pub expansions: usize,
}

#[derive(Clone, Copy)]
struct Node {
    f: f64,
    cell: u32,
}

impl PartialEq for Node {
    fn eq(&self, o: &Self) -> bool {
        self.f.total_cmp(&o.f) == Ordering::Equal
    }
}
impl Eq for Node {}
impl PartialOrd for Node {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Node {
    fn cmp(&self, o: &Self) -> Ordering {
        // Min-heap on f.
        o.f.total_cmp(&self.f)
    }
}

/// Largest clearance-kernel radius in cells accepted (1 m at 4 mm resolution).
const MAX_INFLATION_CELLS: f64 = 256.0;

/// Occupancy with lazily evaluated inflation and clearance.
struct Inflated<'a> {
    grid: &'a GridMap<i8>,
    threshold: i8,
    unknown_free: bool,
    /// Cell offsets within `preferred_m` of a cell, nearest first, with their distance (m).
    kernel: Vec<(i32, i32, f64)>,
    /// Distance from each cell centre to the nearest lethal cell centre, infinite beyond
    /// `preferred_m` (NaN: not evaluated yet).
    clearance: Vec<f32>,
    /// Obstacles closer than this block a cell (the robot's half width plus the margin), m.
    radius_m: f64,
    /// Obstacles closer than this make a cell dearer, m.
    preferred_m: f64,
    clearance_cost: f64,
    start: DVec2,
}

impl<'a> Inflated<'a> {
    fn new(grid: &'a GridMap<i8>, params: &StPlannerParams, start: DVec2) -> Self {
        let radius_m = inflation_radius_m(params);
        let preferred_m = preferred_radius_m(params);
        let r_cells = (preferred_m / grid.resolution_m).ceil() as i32;
        let mut kernel = Vec::new();
        for dy in -r_cells..=r_cells {
            for dx in -r_cells..=r_cells {
                let d = f64::from(dx * dx + dy * dy).sqrt() * grid.resolution_m;
                if d <= preferred_m {
                    kernel.push((dx, dy, d));
                }
            }
        }
        kernel.sort_by(|a, b| a.2.total_cmp(&b.2));
        Self {
            grid,
            threshold: params.front_end.occupied_threshold.clamp(1, 100) as i8,
            unknown_free: params.front_end.unknown_is_free,
            kernel,
            clearance: vec![f32::NAN; grid.width * grid.height],
            radius_m,
            preferred_m,
            clearance_cost: params.front_end.clearance_cost,
            start,
        }
    }

    fn lethal(&self, ix: i32, iy: i32) -> bool {
        if ix < 0 || iy < 0 || ix as usize >= self.grid.width || iy as usize >= self.grid.height {
            return false;
        }
        let v = self.grid.data[iy as usize * self.grid.width + ix as usize];
        if v < 0 {
            !self.unknown_free
        } else {
            v >= self.threshold
        }
    }

    /// Distance from the cell's centre to the nearest lethal cell's, metres (infinite beyond
    /// the preferred clearance). The cell must lie in the grid.
    fn clearance(&mut self, ix: i32, iy: i32) -> f64 {
        let idx = iy as usize * self.grid.width + ix as usize;
        let c = self.clearance[idx];
        if !c.is_nan() {
            return f64::from(c);
        }
        let d = self
            .kernel
            .iter()
            .find(|&&(dx, dy, _)| self.lethal(ix + dx, iy + dy))
            .map_or(f64::INFINITY, |&(_, _, d)| d);
        self.clearance[idx] = d as f32;
        d
    }

    fn blocked(&mut self, ix: i32, iy: i32) -> bool {
        if self.lethal(ix, iy) {
            return true;
        }
        // The robot may already overlap the inflation margin: it must be able to leave.
        if (self.grid.cell_centre(ix as usize, iy as usize) - self.start).length() <= self.radius_m
        {
            return false;
        }
        self.clearance(ix, iy) <= self.radius_m + 1e-6
    }

    /// Extra cost of a step into the cell, as a multiple of the step's length.
    fn step_penalty(&mut self, ix: i32, iy: i32) -> f64 {
        let band = self.preferred_m - self.radius_m;
        if band <= 0.0 || self.clearance_cost <= 0.0 {
            return 0.0;
        }
        let c = self.clearance(ix, iy);
        self.clearance_cost * ((self.preferred_m - c) / band).clamp(0.0, 1.0)
    }

    /// Whether the straight segment between two points stays in free cells no closer to the
    /// obstacles than `floor_m` (itself capped at the preferred clearance).
    fn visible(&mut self, a: DVec2, b: DVec2, floor_m: f64) -> bool {
        let floor =
            floor_m.min(self.preferred_m) - SHORTCUT_TOLERANCE_CELLS * self.grid.resolution_m;
        let len = (b - a).length();
        let steps = (len / (0.5 * self.grid.resolution_m)).ceil().max(1.0) as usize;
        for k in 0..=steps {
            let p = a + (b - a) * (k as f64 / steps as f64);
            match self.grid.cell_of(p) {
                Some((ix, iy)) => {
                    let (ix, iy) = (ix as i32, iy as i32);
                    if self.blocked(ix, iy) || self.clearance(ix, iy) < floor {
                        return false;
                    }
                }
                None => return false,
            }
        }
        true
    }

    /// The clearance of the cell holding `p` (infinite outside the grid).
    fn clearance_at(&mut self, p: DVec2) -> f64 {
        match self.grid.cell_of(p) {
            Some((ix, iy)) => self.clearance(ix as i32, iy as i32),
            None => f64::INFINITY,
        }
    }
}

/// A straight cut may pass this many cells closer to an obstacle than the A* path's cells
/// did: a segment crosses cells whose centres lie off the path's.
const SHORTCUT_TOLERANCE_CELLS: f64 = 0.25;

/// Obstacles are inflated by this, metres: the robot's half width plus the margin.
fn inflation_radius_m(params: &StPlannerParams) -> f64 {
    0.5 * params.footprint.width_m + params.front_end.inflation_margin_m
}

/// Obstacles closer than this make a step dearer, metres: the clearance kernel's radius.
fn preferred_radius_m(params: &StPlannerParams) -> f64 {
    inflation_radius_m(params) + params.front_end.preferred_clearance_m
}

/// A* from `start` to `goal` on `grid`. A goal outside the grid is moved to the nearest point
/// inside; a goal in an obstacle to the nearest free cell; an unreachable goal to the reachable
/// cell closest to it.
pub fn plan_path(
    params: &StPlannerParams,
    grid: &GridMap<i8>,
    start: DVec2,
    goal: DVec2,
) -> Result<FrontEndPath, FrontEndError> {
    if !(grid.resolution_m.is_finite() && grid.resolution_m > 0.0)
        || grid.width == 0
        || grid.height == 0
        || grid.data.len() != grid.width * grid.height
        || grid.width * grid.height > u32::MAX as usize
        || !grid.origin_m.is_finite()
        // The clearance kernel is (2r+1)^2 cells: a grid far finer than the robot is no costmap.
        || preferred_radius_m(params) / grid.resolution_m > MAX_INFLATION_CELLS
    {
        return Err(FrontEndError::BadGrid {
            width: grid.width,
            height: grid.height,
            len: grid.data.len(),
            resolution_m: grid.resolution_m,
        });
    }
    if !start.is_finite() || !goal.is_finite() {
        return Err(FrontEndError::NonFinite);
    }
    let Some((sx, sy)) = grid.cell_of(start) else {
        return Err(FrontEndError::StartOutside {
            x_m: start.x,
            y_m: start.y,
        });
    };
    let mut occ = Inflated::new(grid, params, start);
    let res = grid.resolution_m;
    let lo = grid.origin_m + DVec2::splat(0.5 * res);
    let hi = grid.origin_m + grid.extent_m() - DVec2::splat(0.5 * res);
    let clamped = goal.clamp(lo, hi);
    let mut goal_exact = clamped == goal;
    let mut outside = !goal_exact;
    let (mut gx, mut gy) = grid
        .cell_of(clamped)
        .unwrap_or((grid.width - 1, grid.height - 1));
    if occ.blocked(gx as i32, gy as i32) {
        goal_exact = false;
        outside = false;
        if let Some((x, y)) = nearest_free(&mut occ, gx, gy, (sx, sy)) {
            gx = x;
            gy = y;
        }
    }
    let target = if goal_exact {
        goal
    } else {
        grid.cell_centre(gx, gy)
    };

    let w = grid.width;
    let n = w * grid.height;
    let mut g_cost = vec![f64::INFINITY; n];
    let mut parent = vec![u32::MAX; n];
    let mut closed = vec![false; n];
    let mut heap = BinaryHeap::new();
    let s_idx = sy * w + sx;
    let g_idx = gy * w + gx;
    g_cost[s_idx] = 0.0;
    let h = |ix: usize, iy: usize| {
        let dx = (ix as f64 - gx as f64).abs();
        let dy = (iy as f64 - gy as f64).abs();
        // Octile distance: admissible and consistent on the 8-connected grid.
        (dx.max(dy) + (std::f64::consts::SQRT_2 - 1.0) * dx.min(dy)) * res
    };
    heap.push(Node {
        f: h(sx, sy),
        cell: s_idx as u32,
    });
    let mut best = (h(sx, sy), s_idx);
    let mut expansions = 0usize;
    let cap = params.front_end.max_expansions.max(1) as usize;
    let mut found = false;
    const NEIGHBOURS: [(i32, i32, f64); 8] = [
        (1, 0, 1.0),
        (-1, 0, 1.0),
        (0, 1, 1.0),
        (0, -1, 1.0),
        (1, 1, std::f64::consts::SQRT_2),
        (1, -1, std::f64::consts::SQRT_2),
        (-1, 1, std::f64::consts::SQRT_2),
        (-1, -1, std::f64::consts::SQRT_2),
    ];
    while let Some(Node { cell, .. }) = heap.pop() {
        let c = cell as usize;
        if closed[c] {
            continue;
        }
        closed[c] = true;
        expansions += 1;
        let (cx, cy) = (c % w, c / w);
        let hc = h(cx, cy);
        if hc < best.0 {
            best = (hc, c);
        }
        if c == g_idx {
            found = true;
            break;
        }
        if expansions >= cap {
            break;
        }
        for &(dx, dy, step) in &NEIGHBOURS {
            let nx = cx as i32 + dx;
            let ny = cy as i32 + dy;
            if nx < 0 || ny < 0 || nx as usize >= w || ny as usize >= grid.height {
                continue;
            }
            let ni = ny as usize * w + nx as usize;
            if closed[ni] || occ.blocked(nx, ny) {
                continue;
            }
            // No corner cutting between two blocked cells.
            if dx != 0
                && dy != 0
                && (occ.blocked(cx as i32 + dx, cy as i32)
                    || occ.blocked(cx as i32, cy as i32 + dy))
            {
                continue;
            }
            let ng = g_cost[c] + step * res * (1.0 + occ.step_penalty(nx, ny));
            if ng < g_cost[ni] {
                g_cost[ni] = ng;
                parent[ni] = c as u32;
                heap.push(Node {
                    f: ng + h(nx as usize, ny as usize),
                    cell: ni as u32,
                });
            }
        }
    }
    let end = if found { g_idx } else { best.1 };
    let mut cells = vec![end];
    let mut cur = end;
    while cur != s_idx {
        let p = parent[cur];
        if p == u32::MAX {
            break;
        }
        cur = p as usize;
        cells.push(cur);
    }
    cells.reverse();
    let mut raw: Vec<DVec2> = cells
        .iter()
        .map(|&c| grid.cell_centre(c % w, c / w))
        .collect();
    raw[0] = start;
    let reached_goal = found && goal_exact;
    let exits_toward_goal = found && outside;
    if found && let Some(last) = raw.last_mut() {
        *last = target;
    }
    if raw.len() == 1 && found {
        raw.push(target);
    }
    let points = shorten(&mut occ, &raw);
    Ok(FrontEndPath {
        points,
        reached_goal,
        exits_toward_goal,
        expansions,
    })
}

fn nearest_free(
    occ: &mut Inflated<'_>,
    gx: usize,
    gy: usize,
    toward: (usize, usize),
) -> Option<(usize, usize)> {
    let (w, hgt) = (occ.grid.width as i32, occ.grid.height as i32);
    let max_r = w.max(hgt);
    let mut best_overall: Option<((usize, usize), f64)> = None;
    for r in 1..max_r {
        let mut best: Option<((usize, usize), f64)> = None;
        for dy in -r..=r {
            for dx in -r..=r {
                if dx.abs() != r && dy.abs() != r {
                    continue;
                }
                let (x, y) = (gx as i32 + dx, gy as i32 + dy);
                if x < 0 || y < 0 || x >= w || y >= hgt || occ.blocked(x, y) {
                    continue;
                }
                // Among equally near free cells prefer the one toward the robot.
                let d = ((dx * dx + dy * dy) as f64).sqrt()
                    + 1e-3
                        * (((x - toward.0 as i32).pow(2) + (y - toward.1 as i32).pow(2)) as f64)
                            .sqrt();
                if best.is_none_or(|(_, bd)| d < bd) {
                    best = Some(((x as usize, y as usize), d));
                }
            }
        }
        // Chebyshev rings: a free cell on this ring may still be farther (Euclidean) than one
        // on a later ring, until the ring index passes the best distance.
        if let Some((c, d)) = best_overall
            && (r as f64) > d
        {
            return Some(c);
        }
        if let Some((c, d)) = best
            && best_overall.is_none_or(|(_, bd)| d < bd)
        {
            best_overall = Some((c, d));
        }
    }
    best_overall.map(|(c, _)| c)
}

/// Greedy line-of-sight shortening: from each kept point, jump to the farthest one visible
/// without coming closer to an obstacle than the A* path between them does.
fn shorten(occ: &mut Inflated<'_>, raw: &[DVec2]) -> Vec<DVec2> {
    if raw.len() <= 2 {
        return raw.to_vec();
    }
    let clearance: Vec<f64> = raw.iter().map(|&p| occ.clearance_at(p)).collect();
    let mut out = vec![raw[0]];
    let mut i = 0;
    while i < raw.len() - 1 {
        let mut j = i + 1;
        let mut floor = clearance[i].min(clearance[j]);
        while j + 1 < raw.len() {
            let f = floor.min(clearance[j + 1]);
            if !occ.visible(raw[i], raw[j + 1], f) {
                break;
            }
            floor = f;
            j += 1;
        }
        out.push(raw[j]);
        i = j;
    }
    out
}

/// Length of a polyline, metres.
pub fn polyline_length(points: &[DVec2]) -> f64 {
    points.windows(2).map(|w| (w[1] - w[0]).length()).sum()
}

/// Point at arc length `s` along the polyline (clamped).
pub fn point_at(points: &[DVec2], s: f64) -> DVec2 {
    let mut rest = s.max(0.0);
    for w in points.windows(2) {
        let l = (w[1] - w[0]).length();
        if rest <= l && l > 0.0 {
            return w[0] + (w[1] - w[0]) * (rest / l);
        }
        rest -= l;
    }
    points.last().copied().unwrap_or(DVec2::ZERO)
}

/// Time to cover arc length `s` on a trapezoidal speed profile over total length `len`, from
/// speed `v0` to `v1`, cruising at most `vmax` with acceleration `a`.
pub fn trapezoid_time(s: f64, len: f64, v0: f64, v1: f64, vmax: f64, a: f64) -> f64 {
    let v0 = v0.clamp(0.0, vmax);
    let v1 = v1.clamp(0.0, vmax);
    let mut s_acc = (vmax * vmax - v0 * v0) / (2.0 * a);
    let mut s_dec = (vmax * vmax - v1 * v1) / (2.0 * a);
    let mut vp = vmax;
    if s_acc + s_dec > len {
        // Triangular profile: peak speed where acceleration and deceleration meet.
        vp = ((2.0 * a * len + v0 * v0 + v1 * v1) / 2.0)
            .sqrt()
            .max(v0.max(v1));
        s_acc = ((vp * vp - v0 * v0) / (2.0 * a)).max(0.0);
        s_dec = ((vp * vp - v1 * v1) / (2.0 * a)).max(0.0);
    }
    let s = s.clamp(0.0, len);
    let t_acc = (vp - v0) / a;
    let s_cruise = (len - s_acc - s_dec).max(0.0);
    if s <= s_acc {
        // v0 t + a t^2 / 2 = s
        return (-v0 + (v0 * v0 + 2.0 * a * s).sqrt()) / a;
    }
    if s <= s_acc + s_cruise {
        return t_acc + (s - s_acc) / vp.max(1e-6);
    }
    let sd = (s - s_acc - s_cruise).min(s_dec);
    let disc = (vp * vp - 2.0 * a * sd).max(0.0);
    t_acc + s_cruise / vp.max(1e-6) + (vp - disc.sqrt()) / a
}

/// Waypoints (excluding the ends) and durations for a polyline: `n` pieces of about
/// `piece_length_m`, timed by the trapezoidal profile.
pub fn initial_guess(
    params: &StPlannerParams,
    points: &[DVec2],
    v_start: f64,
    v_end: f64,
) -> (Vec<DVec2>, Vec<f64>) {
    let len = polyline_length(points);
    let n =
        ((len / params.piece_length_m).ceil() as usize).clamp(1, params.max_pieces.max(1) as usize);
    let (vmax, a) = (params.v_th_mps, params.a_th_mps2);
    let mut waypoints = Vec::with_capacity(n.saturating_sub(1));
    let mut durations = Vec::with_capacity(n);
    let mut t_prev = 0.0;
    let min_d = 4.0 * params.min_piece_duration_s;
    for i in 1..=n {
        let s = len * i as f64 / n as f64;
        if i < n {
            waypoints.push(point_at(points, s));
        }
        let t = trapezoid_time(s, len, v_start, v_end, vmax, a);
        durations.push((t - t_prev).max(min_d));
        t_prev = t;
    }
    // Coming to rest at (nearly) the start still takes the braking time.
    let total: f64 = durations.iter().sum();
    let stop = v_start.abs() / a + 0.5;
    if total < stop {
        durations.iter_mut().for_each(|d| *d *= stop / total);
    }
    (waypoints, durations)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fields::{ShapeField, rasterize};
    use proptest::prelude::*;

    fn params() -> StPlannerParams {
        StPlannerParams::default()
    }

    #[test]
    fn straight_in_open_grid() {
        let grid = rasterize(&ShapeField::open(), DVec2::new(-5.0, -5.0), 0.1, 100, 100);
        let p = plan_path(
            &params(),
            &grid,
            DVec2::new(-3.0, 0.0),
            DVec2::new(3.0, 1.0),
        )
        .expect("plans");
        assert!(p.reached_goal);
        assert_eq!(p.points.len(), 2, "{:?}", p.points);
        assert!((p.points[1] - DVec2::new(3.0, 1.0)).length() < 1e-9);
    }

    #[test]
    fn goes_around_a_wall() {
        let f = ShapeField::open().with_box(DVec2::new(-0.2, -3.0), DVec2::new(0.2, 5.0));
        let grid = rasterize(&f, DVec2::new(-5.0, -5.0), 0.1, 100, 100);
        let p = plan_path(
            &params(),
            &grid,
            DVec2::new(-3.0, 0.0),
            DVec2::new(3.0, 0.0),
        )
        .expect("plans");
        assert!(p.reached_goal);
        // Every point of the path keeps the robot's half width from the wall.
        let pts: Vec<DVec2> = (0..=200)
            .map(|k| point_at(&p.points, polyline_length(&p.points) * k as f64 / 200.0))
            .collect();
        for q in pts {
            let d = f.distance_and_gradient_pub(q);
            assert!(d > 0.25, "point {q} at {d} m from the wall");
        }
        assert!(p.points.iter().any(|q| q.y < -3.0));
    }

    /// The smallest distance to the field's obstacles along the path, metres.
    fn path_clearance(f: &ShapeField, points: &[DVec2]) -> f64 {
        let len = polyline_length(points);
        (0..=400)
            .map(|k| f.distance_and_gradient_pub(point_at(points, len * k as f64 / 400.0)))
            .fold(f64::INFINITY, f64::min)
    }

    /// Scene 3's doorway: a 0.3 m wall with a 1.5 m gap, approached diagonally. A shortest
    /// path grazes the near jamb at the inflation radius (0.4 m); with the preferred clearance
    /// it keeps the 0.75 m the door allows, less a cell, and where there is room (an
    /// isolated box) the full preferred clearance, without a long detour.
    #[test]
    fn keeps_the_preferred_clearance_where_there_is_room() {
        let f = ShapeField::open()
            .with_box(DVec2::new(-0.15, 0.75), DVec2::new(0.15, 5.0))
            .with_box(DVec2::new(-0.15, -5.0), DVec2::new(0.15, -0.75));
        let grid = rasterize(&f, DVec2::new(-5.0, -5.0), 0.1, 100, 100);
        let (start, goal) = (DVec2::new(-3.0, -2.0), DVec2::new(3.0, 2.0));
        let centred = plan_path(&params(), &grid, start, goal).expect("plans");
        assert!(centred.reached_goal);
        let c = path_clearance(&f, &centred.points);
        assert!(c > 0.62, "{c} m from a jamb: {:?}", centred.points);

        let mut shortest = params();
        shortest.front_end.clearance_cost = 0.0;
        shortest.front_end.preferred_clearance_m = 0.0;
        let grazing = plan_path(&shortest, &grid, start, goal).expect("plans");
        let g = path_clearance(&f, &grazing.points);
        assert!(g < 0.5, "the shortest path keeps {g} m");

        let f = ShapeField::open().with_box(DVec2::new(-0.5, -0.5), DVec2::new(0.5, 0.5));
        let grid = rasterize(&f, DVec2::new(-5.0, -5.0), 0.1, 100, 100);
        let p = plan_path(
            &params(),
            &grid,
            DVec2::new(-3.0, 0.2),
            DVec2::new(3.0, 0.2),
        )
        .expect("plans");
        let c = path_clearance(&f, &p.points);
        let len = polyline_length(&p.points);
        assert!(c > 0.6, "{c} m from the box: {:?}", p.points);
        assert!(len < 7.0, "a {len} m detour");
    }

    #[test]
    fn goal_in_obstacle_and_outside() {
        let f = ShapeField::open().with_disc(DVec2::new(3.0, 0.0), 1.0);
        let grid = rasterize(&f, DVec2::new(-5.0, -5.0), 0.1, 100, 100);
        let p = plan_path(
            &params(),
            &grid,
            DVec2::new(-3.0, 0.0),
            DVec2::new(3.0, 0.0),
        )
        .expect("plans");
        assert!(!p.reached_goal);
        let end = *p.points.last().expect("non-empty");
        // The nearest free cell to the goal: just outside the inflated disc.
        let clearance = f.distance_and_gradient_pub(end);
        assert!(clearance > 0.25 && clearance < 0.5, "{end} at {clearance}");
        let p = plan_path(
            &params(),
            &grid,
            DVec2::new(-3.0, 0.0),
            DVec2::new(-30.0, 0.0),
        )
        .expect("plans");
        assert!(!p.reached_goal && p.exits_toward_goal);
        assert!(p.points.last().expect("non-empty").x < -4.8);
        assert!(matches!(
            plan_path(&params(), &grid, DVec2::new(30.0, 0.0), DVec2::ZERO),
            Err(FrontEndError::StartOutside { .. })
        ));
        let mut fine = grid.clone();
        fine.resolution_m = 1e-6;
        assert!(matches!(
            plan_path(&params(), &fine, DVec2::ZERO, DVec2::ONE),
            Err(FrontEndError::BadGrid { .. })
        ));
        let mut bad = grid.clone();
        bad.data.pop();
        assert!(matches!(
            plan_path(&params(), &bad, DVec2::ZERO, DVec2::ONE),
            Err(FrontEndError::BadGrid { .. })
        ));
    }

    #[test]
    fn enclosed_goal_returns_best_partial() {
        // A closed ring around the goal: unreachable, A* returns the closest reachable cell.
        let f = ShapeField::open()
            .with_box(DVec2::new(1.0, -2.0), DVec2::new(1.3, 2.0))
            .with_box(DVec2::new(4.7, -2.0), DVec2::new(5.0, 2.0))
            .with_box(DVec2::new(1.0, -2.0), DVec2::new(5.0, -1.7))
            .with_box(DVec2::new(1.0, 1.7), DVec2::new(5.0, 2.0));
        let grid = rasterize(&f, DVec2::new(-5.0, -5.0), 0.1, 100, 100);
        let p = plan_path(
            &params(),
            &grid,
            DVec2::new(-3.0, 0.0),
            DVec2::new(3.0, 0.0),
        )
        .expect("plans");
        assert!(!p.reached_goal);
        let end = *p.points.last().expect("non-empty");
        // Outside the ring, at the inflated ring's distance from the goal.
        assert!(f.distance_and_gradient_pub(end) > 0.3, "{end}");
        assert!((end - DVec2::new(3.0, 0.0)).length() < 2.5, "{end}");
    }

    proptest! {
        /// The trapezoid's time is monotone in arc length and its total respects the speed cap.
        #[test]
        fn trapezoid_monotone(len in 0.1..20.0f64, v0 in 0.0..1.5f64, v1 in 0.0..1.0f64) {
            let mut prev = 0.0;
            for k in 0..=50 {
                let t = trapezoid_time(len * k as f64 / 50.0, len, v0, v1, 1.0, 1.0);
                prop_assert!(t.is_finite() && t >= prev - 1e-12);
                prev = t;
            }
            prop_assert!(prev >= len / 1.0 - 1e-9);
        }
    }

    trait Dist {
        fn distance_and_gradient_pub(&self, p: DVec2) -> f64;
    }
    impl Dist for ShapeField {
        fn distance_and_gradient_pub(&self, p: DVec2) -> f64 {
            swan_common::DistanceField::distance_and_gradient(self, p).0
        }
    }
}
