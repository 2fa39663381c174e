//! A short-term memory of where returns have been seen continuously: structure that stays
//! put for seconds (walls, table legs, bollards) as opposed to legs, which move within a
//! stride. Leg-like clusters lying on such cells are rejected; this is the fix for the ghost
//! legs that leg detectors report along walls, where wall fragments, corners and skirting
//! look like leg arcs.
//!
//! Rate independence: a cell records when its current run of hits began and when it was
//! last hit, so "static" means "hit without a gap longer than `max_gap_s` for at least
//! `min_static_age_s`", whatever the lidar's rate.
//!
//! The grid wraps around (cell `(ix, iy)` lives at `(ix mod N, iy mod N)` and remembers its
//! own key), so it follows the robot with no copying; cells far behind are overwritten.

use crate::params::StaticMapParams;
use swan_common::{DVec2, Time};

#[derive(Clone, Copy, Debug)]
struct Cell {
    key: (i32, i32),
    run_start: Time,
    last_hit: Time,
}

const EMPTY_KEY: (i32, i32) = (i32::MIN, i32::MIN);

/// The wrapping hit-history grid.
#[derive(Clone, Debug)]
pub struct StaticMap {
    size: usize,
    resolution_m: f64,
    cells: Vec<Cell>,
}

impl StaticMap {
    pub fn new(p: &StaticMapParams) -> Self {
        Self {
            size: p.size_cells,
            resolution_m: p.resolution_m,
            cells: vec![
                Cell {
                    key: EMPTY_KEY,
                    run_start: Time::ZERO,
                    last_hit: Time::ZERO,
                };
                p.size_cells * p.size_cells
            ],
        }
    }

    fn key(&self, p: DVec2) -> Option<(i32, i32)> {
        let q = p / self.resolution_m;
        // Beyond +-1e9 cells the key would overflow; such points cannot be near the robot.
        if !(q.x.abs() < 1e9 && q.y.abs() < 1e9) {
            return None;
        }
        Some((q.x.floor() as i32, q.y.floor() as i32))
    }

    fn slot(&self, k: (i32, i32)) -> usize {
        let n = self.size as i64;
        let ix = i64::from(k.0).rem_euclid(n) as usize;
        let iy = i64::from(k.1).rem_euclid(n) as usize;
        iy * self.size + ix
    }

    /// Records a return at `p` (odom) seen at time `t`.
    pub fn hit(&mut self, p: &StaticMapParams, pt: DVec2, t: Time) {
        let Some(k) = self.key(pt) else { return };
        let s = self.slot(k);
        let c = &mut self.cells[s];
        if c.key != k || t.secs_since(c.last_hit) > p.max_gap_s || t < c.run_start {
            *c = Cell {
                key: k,
                run_start: t,
                last_hit: t,
            };
        } else if t > c.last_hit {
            c.last_hit = t;
        }
    }

    /// Whether `p` (odom) lies on a cell hit continuously for `min_static_age_s` up to `t`.
    pub fn is_static(&self, p: &StaticMapParams, pt: DVec2, t: Time) -> bool {
        let Some(k) = self.key(pt) else { return false };
        let c = &self.cells[self.slot(k)];
        c.key == k
            && t.secs_since(c.last_hit) <= p.max_gap_s
            && c.last_hit.secs_since(c.run_start) >= p.min_static_age_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn continuous_hits_become_static_and_gaps_reset() {
        let p = StaticMapParams::default();
        let mut m = StaticMap::new(&p);
        let x = DVec2::new(3.05, -1.05);
        for k in 0..=25 {
            m.hit(&p, x, Time::from_secs_f64(k as f64 * 0.1));
        }
        assert!(m.is_static(&p, x, Time::from_secs_f64(2.5)));
        assert!(!m.is_static(&p, DVec2::new(3.25, -1.05), Time::from_secs_f64(2.5)));
        // Not seen for longer than the gap: no longer static (the wall was a parked cart).
        assert!(!m.is_static(&p, x, Time::from_secs_f64(4.0)));
        m.hit(&p, x, Time::from_secs_f64(4.0));
        assert!(!m.is_static(&p, x, Time::from_secs_f64(4.0)));
    }

    #[test]
    fn a_stance_foot_is_not_static() {
        let p = StaticMapParams::default();
        let mut m = StaticMap::new(&p);
        let x = DVec2::new(1.0, 1.0);
        for k in 0..7 {
            m.hit(&p, x, Time::from_secs_f64(k as f64 * 0.1));
        }
        assert!(!m.is_static(&p, x, Time::from_secs_f64(0.6)));
    }

    #[test]
    fn aliased_cells_do_not_leak() {
        let p = StaticMapParams::default();
        let mut m = StaticMap::new(&p);
        let a = DVec2::new(0.05, 0.05);
        let b = a + DVec2::new(p.size_cells as f64 * p.resolution_m, 0.0);
        for k in 0..=30 {
            m.hit(&p, a, Time::from_secs_f64(k as f64 * 0.1));
        }
        assert!(!m.is_static(&p, b, Time::from_secs_f64(3.0)));
        assert!(!m.is_static(&p, DVec2::new(f64::NAN, 0.0), Time::from_secs_f64(3.0)));
        m.hit(&p, DVec2::new(f64::INFINITY, 0.0), Time::from_secs_f64(3.0));
    }
}
