//! Signed Euclidean distance field of an occupancy grid, with a bilinear lookup that returns
//! distance and gradient anywhere.
//!
//! The transform is exact on cell centres (Felzenszwalb and Huttenlocher, "Distance Transforms
//! of Sampled Functions", 2012): a linear scan per column gives the distance along y to the
//! nearest obstacle cell, then the 1D lower envelope of parabolas per row combines columns.
//!
//! Sign and offset: an obstacle cell is treated as a disc of half a cell around its centre,
//! so a free cell's value is (distance to the nearest obstacle centre) - res/2 and an obstacle
//! cell's value is -((distance to the nearest free centre) - res/2). Adjacent free and
//! obstacle cells then read +res/2 and -res/2, and the interpolated field crosses zero on the
//! boundary between them; inside an obstacle the gradient points out of it, which is what the
//! planner needs to push a trajectory free.

use glam::DVec2;
use swan_common::{DistanceField, GridMap};

/// A signed distance field sampled at the cell centres of a grid (metres, negative inside
/// obstacles). Cells with no obstacle anywhere in the grid read `far_distance_m`.
#[derive(Clone, Debug, PartialEq)]
pub struct SignedDistanceField {
    frame_id: String,
    origin_m: DVec2,
    resolution_m: f64,
    width: usize,
    height: usize,
    far_distance_m: f64,
    /// Row-major like `GridMap`, row 0 the lowest y.
    dist_m: Vec<f64>,
    scratch: Scratch,
}

#[derive(Clone, Debug, Default, PartialEq)]
struct Scratch {
    /// Squared distance in cells along the column pass, then per row.
    col: Vec<f64>,
    sq_out: Vec<f64>,
    sq_in: Vec<f64>,
    feature: Vec<bool>,
    /// Per column, the row of the last target cell seen by the column sweep.
    run: Vec<i64>,
    env_v: Vec<usize>,
    env_z: Vec<f64>,
    line: Vec<f64>,
    line_out: Vec<f64>,
}

impl SignedDistanceField {
    /// An empty field (every query reads `far_distance_m`), to be filled by [`Self::recompute`].
    pub fn empty(far_distance_m: f64) -> Self {
        Self {
            frame_id: String::new(),
            origin_m: DVec2::ZERO,
            resolution_m: 1.0,
            width: 0,
            height: 0,
            far_distance_m,
            dist_m: Vec::new(),
            scratch: Scratch::default(),
        }
    }

    /// The field of `grid`, where cells with cost `>= occupied_threshold` are obstacles
    /// (unknown, -1, counts as free: the planner must be able to plan into unseen space).
    pub fn compute(grid: &GridMap<i8>, occupied_threshold: i8, far_distance_m: f64) -> Self {
        let mut f = Self::empty(far_distance_m);
        f.recompute(grid, occupied_threshold, far_distance_m);
        f
    }

    /// Recomputes in place, reusing buffers (no allocation once sizes are stable).
    pub fn recompute(&mut self, grid: &GridMap<i8>, occupied_threshold: i8, far_distance_m: f64) {
        let (w, h) = (grid.width, grid.height);
        self.frame_id.clone_from(&grid.frame_id);
        self.origin_m = grid.origin_m;
        self.resolution_m = grid.resolution_m;
        self.far_distance_m = far_distance_m;
        let n = w * h;
        // A grid whose data does not match its size is treated as all free rather than read
        // out of bounds.
        let consistent = grid.data.len() == n;
        if !consistent || n == 0 || !(grid.resolution_m.is_finite() && grid.resolution_m > 0.0) {
            self.width = if consistent { w } else { 0 };
            self.height = if consistent { h } else { 0 };
            self.dist_m.clear();
            self.dist_m.resize(self.width * self.height, far_distance_m);
            return;
        }
        self.width = w;
        self.height = h;
        let s = &mut self.scratch;
        let mut feature = std::mem::take(&mut s.feature);
        feature.clear();
        feature.extend(grid.data.iter().map(|&c| c >= occupied_threshold));
        let any_obstacle = feature.iter().any(|&b| b);
        let any_free = feature.iter().any(|&b| !b);
        s.sq_out.resize(n, f64::INFINITY);
        s.sq_in.resize(n, f64::INFINITY);
        if any_obstacle {
            squared_edt(w, h, &feature, true, s, Which::Out);
        } else {
            s.sq_out.fill(f64::INFINITY);
        }
        if any_obstacle && any_free {
            if has_interior(w, h, &feature) {
                squared_edt(w, h, &feature, false, s, Which::In);
            } else {
                // Every obstacle cell touches free space (lidar-marked obstacles are one cell
                // thick), so its nearest free centre is one cell away: the inside transform
                // would give exactly 1 everywhere it is read.
                s.sq_in.fill(1.0);
            }
        } else {
            s.sq_in.fill(f64::INFINITY);
        }
        s.feature = feature;
        let res = grid.resolution_m;
        let half = 0.5 * res;
        self.dist_m.resize(n, far_distance_m);
        for i in 0..n {
            let d = if s.feature[i] {
                -(s.sq_in[i].sqrt() * res - half)
            } else {
                s.sq_out[i].sqrt() * res - half
            };
            // max/min rather than clamp: a caller's bad `far_distance_m` must not panic.
            self.dist_m[i] = d.max(-far_distance_m).min(far_distance_m);
        }
    }

    pub fn frame_id(&self) -> &str {
        &self.frame_id
    }

    pub fn width(&self) -> usize {
        self.width
    }

    pub fn height(&self) -> usize {
        self.height
    }

    pub fn resolution_m(&self) -> f64 {
        self.resolution_m
    }

    pub fn origin_m(&self) -> DVec2 {
        self.origin_m
    }

    /// The value at the centre of cell `(ix, iy)`.
    pub fn cell_distance_m(&self, ix: usize, iy: usize) -> Option<f64> {
        (ix < self.width && iy < self.height).then(|| self.dist_m[iy * self.width + ix])
    }

    /// The field as a grid of cell-centre values, metres.
    pub fn to_grid(&self) -> GridMap<f64> {
        GridMap {
            frame_id: self.frame_id.clone(),
            origin_m: self.origin_m,
            resolution_m: self.resolution_m,
            width: self.width,
            height: self.height,
            data: self.dist_m.clone(),
        }
    }
}

/// Whether some obstacle cell has no free 4-neighbour inside the grid.
fn has_interior(w: usize, h: usize, feature: &[bool]) -> bool {
    for y in 0..h {
        for x in 0..w {
            if !feature[y * w + x] {
                continue;
            }
            let free = |xx: usize, yy: usize| !feature[yy * w + xx];
            let touches = (x > 0 && free(x - 1, y))
                || (x + 1 < w && free(x + 1, y))
                || (y > 0 && free(x, y - 1))
                || (y + 1 < h && free(x, y + 1));
            if !touches {
                return true;
            }
        }
    }
    false
}

#[derive(Clone, Copy)]
enum Which {
    Out,
    In,
}

/// Squared distance, in cells, from every cell centre to the nearest cell whose `feature`
/// equals `target`. Written to `s.sq_out` or `s.sq_in`.
fn squared_edt(w: usize, h: usize, feature: &[bool], target: bool, s: &mut Scratch, which: Which) {
    // Column pass: distance along y to the nearest target cell in the same column, swept a
    // row at a time (sequential memory) with one running index per column.
    const NONE: i64 = i64::MIN / 4;
    s.col.resize(w * h, f64::INFINITY);
    s.run.clear();
    s.run.resize(w, NONE);
    for y in 0..h {
        let yi = y as i64;
        let row = y * w..(y + 1) * w;
        for ((last, &f), c) in s
            .run
            .iter_mut()
            .zip(&feature[row.clone()])
            .zip(&mut s.col[row])
        {
            if f == target {
                *last = yi;
            }
            *c = if *last == NONE {
                f64::INFINITY
            } else {
                (yi - *last) as f64
            };
        }
    }
    s.run.fill(NONE);
    for y in (0..h).rev() {
        let yi = y as i64;
        let row = y * w..(y + 1) * w;
        for ((next, &f), c) in s
            .run
            .iter_mut()
            .zip(&feature[row.clone()])
            .zip(&mut s.col[row])
        {
            if f == target {
                *next = yi;
            }
            if *next != NONE {
                *c = c.min((*next - yi) as f64);
            }
            *c *= *c;
        }
    }
    // Row pass: lower envelope of the parabolas (x - q)^2 + col[q].
    let out = match which {
        Which::Out => &mut s.sq_out,
        Which::In => &mut s.sq_in,
    };
    s.line.resize(w, 0.0);
    s.line_out.resize(w, 0.0);
    for y in 0..h {
        let row = y * w..(y + 1) * w;
        s.line.copy_from_slice(&s.col[row.clone()]);
        lower_envelope(&s.line, &mut s.line_out, &mut s.env_v, &mut s.env_z);
        out[row].copy_from_slice(&s.line_out);
    }
}

/// One-dimensional squared distance transform of the sampled function `f` (infinite samples
/// are absent): `d[x] = min_q (x - q)^2 + f[q]`.
fn lower_envelope(f: &[f64], d: &mut [f64], v: &mut Vec<usize>, z: &mut Vec<f64>) {
    v.clear();
    z.clear();
    // `v` holds the envelope's parabolas (their apex column), `z[k]` where parabola k starts.
    for (q, &fq) in f.iter().enumerate() {
        if !fq.is_finite() {
            continue;
        }
        let qf = q as f64;
        let hq = fq + qf * qf;
        // Pop parabolas that the new one hides entirely. The test `s <= z[k]` is made as
        // `num <= z[k] * den` (den > 0), so only the surviving intersection needs a division.
        // Only finite samples are stored, so nothing computes inf - inf.
        let mut s = f64::NEG_INFINITY;
        while let (Some(&top), Some(&zk)) = (v.last(), z.last()) {
            let tf = top as f64;
            let num = hq - (f[top] + tf * tf);
            let den = 2.0 * (qf - tf);
            if num <= zk * den {
                v.pop();
                z.pop();
            } else {
                s = num / den;
                break;
            }
        }
        v.push(q);
        z.push(s);
    }
    if v.is_empty() {
        d.fill(f64::INFINITY);
        return;
    }
    let mut k = 0;
    for (x, dx) in d.iter_mut().enumerate() {
        let xf = x as f64;
        while k + 1 < v.len() && z[k + 1] < xf {
            k += 1;
        }
        let dq = xf - v[k] as f64;
        *dx = dq * dq + f[v[k]];
    }
}

impl DistanceField for SignedDistanceField {
    /// Bilinear interpolation between cell centres. Within half a cell of the window edge the
    /// edge values are held (zero gradient across the edge); outside the window, or for a
    /// non-finite point, the far distance with zero gradient.
    fn distance_and_gradient(&self, p: DVec2) -> (f64, DVec2) {
        let far = (self.far_distance_m, DVec2::ZERO);
        if self.width == 0 || self.height == 0 || !p.is_finite() {
            return far;
        }
        let q = (p - self.origin_m) / self.resolution_m;
        if q.x < 0.0 || q.y < 0.0 || q.x > self.width as f64 || q.y > self.height as f64 {
            return far;
        }
        // Cell-centre coordinates, held at the outermost centres.
        let axis = |c: f64, n: usize| -> (usize, usize, f64, bool) {
            let u = c - 0.5;
            let max = (n - 1) as f64;
            if u <= 0.0 || n == 1 {
                (0, 0, 0.0, false)
            } else if u >= max {
                (n - 1, n - 1, 0.0, false)
            } else {
                let i0 = u.floor();
                (i0 as usize, i0 as usize + 1, u - i0, true)
            }
        };
        let (x0, x1, fx, gx) = axis(q.x, self.width);
        let (y0, y1, fy, gy) = axis(q.y, self.height);
        let at = |x: usize, y: usize| self.dist_m[y * self.width + x];
        let (d00, d10, d01, d11) = (at(x0, y0), at(x1, y0), at(x0, y1), at(x1, y1));
        let d0 = d00 + fx * (d10 - d00);
        let d1 = d01 + fx * (d11 - d01);
        let d = d0 + fy * (d1 - d0);
        let ddx = if gx {
            ((1.0 - fy) * (d10 - d00) + fy * (d11 - d01)) / self.resolution_m
        } else {
            0.0
        };
        let ddy = if gy {
            (d1 - d0) / self.resolution_m
        } else {
            0.0
        };
        (d, DVec2::new(ddx, ddy))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use swan_common::grid::occupancy::{FREE, OCCUPIED, UNKNOWN};

    fn grid(w: usize, h: usize, occ: &[(usize, usize)]) -> GridMap<i8> {
        let mut g = GridMap::new("odom", DVec2::new(-1.0, 2.0), 0.1, w, h, FREE);
        for &(x, y) in occ {
            *g.get_mut(x, y).expect("inside") = OCCUPIED;
        }
        g
    }

    /// Brute force over all obstacle (or free) centres: the definition the transform must meet.
    fn brute(g: &GridMap<i8>, thr: i8, far: f64) -> Vec<f64> {
        let mut out = Vec::new();
        for y in 0..g.height {
            for x in 0..g.width {
                let occ = g.data[y * g.width + x] >= thr;
                let mut best = f64::INFINITY;
                for yy in 0..g.height {
                    for xx in 0..g.width {
                        if (g.data[yy * g.width + xx] >= thr) != occ {
                            let dx = x as f64 - xx as f64;
                            let dy = y as f64 - yy as f64;
                            best = best.min((dx * dx + dy * dy).sqrt());
                        }
                    }
                }
                let d = best * g.resolution_m - 0.5 * g.resolution_m;
                out.push(if occ { -d } else { d }.clamp(-far, far));
            }
        }
        out
    }

    #[test]
    fn single_obstacle_values_and_sign() {
        let g = grid(7, 5, &[(3, 2)]);
        let f = SignedDistanceField::compute(&g, 65, 10.0);
        assert!((f.cell_distance_m(3, 2).expect("in") + 0.05).abs() < 1e-12);
        assert!((f.cell_distance_m(4, 2).expect("in") - 0.05).abs() < 1e-12);
        assert!((f.cell_distance_m(0, 0).expect("in") - (13f64.sqrt() * 0.1 - 0.05)).abs() < 1e-12);
        // Between the obstacle centre and its neighbour's, the field crosses zero.
        let mid = g.cell_centre(3, 2) + DVec2::new(0.05, 0.0);
        let (d, grad) = f.distance_and_gradient(mid);
        assert!(d.abs() < 1e-12, "{d}");
        // On the row's centre line the y derivative is the one-sided one, away from the row.
        assert!(grad.x > 0.0 && grad.y >= 0.0, "{grad}");
    }

    #[test]
    fn empty_full_and_outside() {
        let g = grid(4, 4, &[]);
        let f = SignedDistanceField::compute(&g, 65, 7.5);
        assert_eq!(
            f.distance_and_gradient(g.cell_centre(1, 1)),
            (7.5, DVec2::ZERO)
        );
        let all: Vec<(usize, usize)> = (0..4).flat_map(|x| (0..4).map(move |y| (x, y))).collect();
        let f = SignedDistanceField::compute(&grid(4, 4, &all), 65, 7.5);
        assert_eq!(f.cell_distance_m(2, 2), Some(-7.5));
        let f = SignedDistanceField::compute(&grid(4, 4, &[(0, 0)]), 65, 7.5);
        assert_eq!(
            f.distance_and_gradient(DVec2::new(-5.0, 0.0)),
            (7.5, DVec2::ZERO)
        );
        assert_eq!(
            f.distance_and_gradient(DVec2::new(f64::NAN, 2.1)),
            (7.5, DVec2::ZERO)
        );
    }

    #[test]
    fn bad_far_distance_does_not_panic() {
        for far in [f64::NAN, -1.0, f64::INFINITY] {
            let f = SignedDistanceField::compute(&grid(4, 4, &[(1, 1)]), 65, far);
            let _ = f.distance_and_gradient(DVec2::new(-0.85, 2.15));
        }
    }

    #[test]
    fn inconsistent_grid_is_all_far() {
        let mut g = grid(4, 4, &[(1, 1)]);
        g.data.pop();
        let f = SignedDistanceField::compute(&g, 65, 3.0);
        assert_eq!(
            f.distance_and_gradient(DVec2::new(-0.85, 2.15)),
            (3.0, DVec2::ZERO)
        );
    }

    #[test]
    fn unknown_is_free() {
        let mut g = grid(5, 1, &[(0, 0)]);
        g.data[4] = UNKNOWN;
        let f = SignedDistanceField::compute(&g, 65, 10.0);
        assert!((f.cell_distance_m(4, 0).expect("in") - 0.35).abs() < 1e-12);
    }

    proptest! {
        /// The transform equals brute-force nearest-centre distances on random grids.
        #[test]
        fn exact_against_brute_force(w in 1usize..12, h in 1usize..12,
                                     cells in proptest::collection::vec(any::<(u8, u8, bool)>(), 0..40)) {
            let mut g = grid(w, h, &[]);
            for (x, y, unknown) in cells {
                let (x, y) = (x as usize % w, y as usize % h);
                g.data[y * w + x] = if unknown { UNKNOWN } else { OCCUPIED };
            }
            let f = SignedDistanceField::compute(&g, 65, 50.0);
            let want = brute(&g, 65, 50.0);
            for (i, (a, b)) in f.dist_m.iter().zip(&want).enumerate() {
                prop_assert!((a - b).abs() < 1e-9, "cell {i}: {a} vs {b}");
            }
        }

        /// The reported gradient matches central differences of the reported distance away from
        /// cell-centre lines (where bilinear interpolation has kinks).
        #[test]
        fn gradient_matches_finite_differences(ox in 0usize..10, oy in 0usize..10,
                                               px in 0.05f64..0.95, py in 0.05f64..0.95,
                                               cx in 1usize..9, cy in 1usize..9) {
            let g = grid(10, 10, &[(ox, oy)]);
            let f = SignedDistanceField::compute(&g, 65, 50.0);
            let p = g.cell_centre(cx, cy) + DVec2::new(px, py) * 0.1 - 0.05;
            let u = (p - g.origin_m) / 0.1 - 0.5;
            prop_assume!((u - u.round()).abs().min_element() > 1e-3);
            let (_, grad) = f.distance_and_gradient(p);
            let e = 1e-6;
            let dx = (f.distance_and_gradient(p + DVec2::X * e).0 - f.distance_and_gradient(p - DVec2::X * e).0) / (2.0 * e);
            let dy = (f.distance_and_gradient(p + DVec2::Y * e).0 - f.distance_and_gradient(p - DVec2::Y * e).0) / (2.0 * e);
            prop_assert!((grad.x - dx).abs() < 1e-4 && (grad.y - dy).abs() < 1e-4, "{grad} vs ({dx}, {dy})");
        }
    }
}
