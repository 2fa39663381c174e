//! Minimum-jerk piecewise quintic trajectories (MINCO, s = 3), after Wang et al.,
//! "Geometrically Constrained Trajectory Optimization for Multicopters" (T-RO 2022).
//!
//! Given the start and end states (position, velocity, acceleration), `n - 1` intermediate
//! waypoints and `n` piece durations, the unique minimum-jerk trajectory is a chain of quintic
//! pieces, C4 at the joins, whose `6n x 2` coefficients solve a banded linear system
//! `A(T) c = b(q)`. A cost `K(c, T)` then has total gradients
//! `dK/dq = G[waypoint rows]` and `dK/dT_i = dK/dT_i|_c - tr(G^T dA/dT_i c)` with the adjoint
//! `A^T G = dK/dc`, so one factorisation serves both the coefficients and the gradient.

// Band-matrix index arithmetic reads as the math it implements; iterators would hide it.
#![allow(clippy::needless_range_loop)]

use glam::DVec2;
use swan_common::PolyPiece;

/// Why the coefficient system could not be solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MincoError {
    #[error("need at least one piece and matching inputs: {pieces} pieces, {waypoints} waypoints")]
    Shape { pieces: usize, waypoints: usize },
    #[error("piece {index} has duration {duration_s} s; durations must be finite and positive")]
    BadDuration { index: usize, duration_s: f64 },
    #[error("the coefficient system is singular at row {row} (pivot {pivot})")]
    Singular { row: usize, pivot: f64 },
    #[error("non-finite boundary state or waypoint")]
    NonFinite,
}

/// A square band matrix with `LOWER` sub- and `UPPER` super-diagonals, LU-factorised in place
/// without pivoting (the MINCO system's row order keeps its pivots away from zero).
#[derive(Debug, Clone, Default)]
struct BandMatrix {
    n: usize,
    data: Vec<f64>,
}

const BAND: usize = 6;
const WIDTH: usize = 2 * BAND + 1;

impl BandMatrix {
    fn reset(&mut self, n: usize) {
        self.n = n;
        self.data.clear();
        self.data.resize(n * WIDTH, 0.0);
    }

    #[inline]
    fn idx(i: usize, j: usize) -> usize {
        debug_assert!(j + BAND >= i && j <= i + BAND);
        i * WIDTH + (j + BAND - i)
    }

    #[inline]
    fn get(&self, i: usize, j: usize) -> f64 {
        self.data[Self::idx(i, j)]
    }

    #[inline]
    fn set(&mut self, i: usize, j: usize, v: f64) {
        self.data[Self::idx(i, j)] = v;
    }

    fn factorize(&mut self) -> Result<(), MincoError> {
        let n = self.n;
        for k in 0..n {
            let pivot = self.get(k, k);
            if !pivot.is_finite() || pivot.abs() <= 1e-300 {
                return Err(MincoError::Singular { row: k, pivot });
            }
            let i_end = (k + BAND).min(n - 1);
            let j_end = (k + BAND).min(n - 1);
            for i in k + 1..=i_end {
                let l = self.get(i, k) / pivot;
                self.set(i, k, l);
                if l != 0.0 {
                    for j in k + 1..=j_end {
                        let v = self.get(i, j) - l * self.get(k, j);
                        self.set(i, j, v);
                    }
                }
            }
        }
        Ok(())
    }

    /// Solves `A x = b` in place (after `factorize`).
    fn solve(&self, b: &mut [DVec2]) {
        let n = self.n;
        for i in 0..n {
            let mut acc = b[i];
            for j in i.saturating_sub(BAND)..i {
                acc -= self.get(i, j) * b[j];
            }
            b[i] = acc;
        }
        for i in (0..n).rev() {
            let mut acc = b[i];
            for j in i + 1..=(i + BAND).min(n - 1) {
                acc -= self.get(i, j) * b[j];
            }
            b[i] = acc / self.get(i, i);
        }
    }

    /// Solves `A^T x = b` in place (after `factorize`): `U^T z = b`, then `L^T x = z`.
    fn solve_transposed(&self, b: &mut [DVec2]) {
        let n = self.n;
        for i in 0..n {
            let mut acc = b[i];
            for j in i.saturating_sub(BAND)..i {
                acc -= self.get(j, i) * b[j];
            }
            b[i] = acc / self.get(i, i);
        }
        for i in (0..n).rev() {
            let mut acc = b[i];
            for j in i + 1..=(i + BAND).min(n - 1) {
                acc -= self.get(j, i) * b[j];
            }
            b[i] = acc;
        }
    }
}

/// Position, velocity and acceleration at one end of the trajectory.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BoundaryState {
    pub position_m: DVec2,
    pub velocity_mps: DVec2,
    pub acceleration_mps2: DVec2,
}

impl BoundaryState {
    pub fn is_finite(&self) -> bool {
        self.position_m.is_finite()
            && self.velocity_mps.is_finite()
            && self.acceleration_mps2.is_finite()
    }
}

/// `[1, t, t^2, ..., t^5]` and its first five derivatives with respect to `t`.
#[inline]
pub fn basis(t: f64) -> [[f64; 6]; 6] {
    let t2 = t * t;
    let t3 = t2 * t;
    let t4 = t3 * t;
    let t5 = t4 * t;
    [
        [1.0, t, t2, t3, t4, t5],
        [0.0, 1.0, 2.0 * t, 3.0 * t2, 4.0 * t3, 5.0 * t4],
        [0.0, 0.0, 2.0, 6.0 * t, 12.0 * t2, 20.0 * t3],
        [0.0, 0.0, 0.0, 6.0, 24.0 * t, 60.0 * t2],
        [0.0, 0.0, 0.0, 0.0, 24.0, 120.0 * t],
        [0.0, 0.0, 0.0, 0.0, 0.0, 120.0],
    ]
}

#[inline]
fn dot6(b: &[f64; 6], c: &[DVec2]) -> DVec2 {
    let mut acc = DVec2::ZERO;
    for k in 0..6 {
        acc += b[k] * c[k];
    }
    acc
}

/// The minimum-jerk trajectory for given boundary states, waypoints and durations, with the
/// factorised system kept for gradient propagation. Reusable without reallocating.
#[derive(Debug, Clone, Default)]
pub struct Minco {
    pieces: usize,
    durations: Vec<f64>,
    matrix: BandMatrix,
    /// Row `6 i + k` holds coefficient `k` (of `t^k`) of piece `i`, x and y together.
    coeffs: Vec<DVec2>,
    adjoint: Vec<DVec2>,
}

impl Minco {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn pieces(&self) -> usize {
        self.pieces
    }

    pub fn durations(&self) -> &[f64] {
        &self.durations
    }

    /// Coefficients of piece `i`, ascending powers.
    pub fn piece_coeffs(&self, i: usize) -> &[DVec2] {
        &self.coeffs[6 * i..6 * i + 6]
    }

    pub fn coeffs(&self) -> &[DVec2] {
        &self.coeffs
    }

    /// Builds and solves the coefficient system.
    pub fn set(
        &mut self,
        head: &BoundaryState,
        tail: &BoundaryState,
        waypoints: &[DVec2],
        durations: &[f64],
    ) -> Result<(), MincoError> {
        let n = durations.len();
        if n == 0 || waypoints.len() + 1 != n {
            return Err(MincoError::Shape {
                pieces: n,
                waypoints: waypoints.len(),
            });
        }
        if let Some((index, &duration_s)) = durations
            .iter()
            .enumerate()
            .find(|(_, t)| !(t.is_finite() && **t > 0.0))
        {
            return Err(MincoError::BadDuration { index, duration_s });
        }
        if !head.is_finite() || !tail.is_finite() || waypoints.iter().any(|q| !q.is_finite()) {
            return Err(MincoError::NonFinite);
        }
        self.pieces = n;
        self.durations.clear();
        self.durations.extend_from_slice(durations);
        let m = &mut self.matrix;
        m.reset(6 * n);
        self.coeffs.clear();
        self.coeffs.resize(6 * n, DVec2::ZERO);
        let b = &mut self.coeffs;

        m.set(0, 0, 1.0);
        m.set(1, 1, 1.0);
        m.set(2, 2, 2.0);
        b[0] = head.position_m;
        b[1] = head.velocity_mps;
        b[2] = head.acceleration_mps2;
        for i in 0..n - 1 {
            let bt = basis(durations[i]);
            let c0 = 6 * i;
            let r = 6 * i + 3;
            // Row order (jerk, snap, waypoint, position, velocity, acceleration) keeps every
            // pivot of the unpivoted LU non-zero.
            // (row offset, derivative order); entries below the order are structurally zero
            // and may lie outside the band.
            for (dr, order) in [(0, 3), (1, 4), (2, 0), (3, 0), (4, 1), (5, 2)] {
                for k in order..6 {
                    m.set(r + dr, c0 + k, bt[order][k]);
                }
            }
            m.set(r, c0 + 9, -6.0);
            m.set(r + 1, c0 + 10, -24.0);
            m.set(r + 3, c0 + 6, -1.0);
            m.set(r + 4, c0 + 7, -1.0);
            m.set(r + 5, c0 + 8, -2.0);
            b[r + 2] = waypoints[i];
        }
        let bt = basis(durations[n - 1]);
        let c0 = 6 * (n - 1);
        let r = 6 * n - 3;
        for k in 0..6 {
            m.set(r, c0 + k, bt[0][k]);
            m.set(r + 1, c0 + k, bt[1][k]);
            m.set(r + 2, c0 + k, bt[2][k]);
        }
        b[r] = tail.position_m;
        b[r + 1] = tail.velocity_mps;
        b[r + 2] = tail.acceleration_mps2;

        m.factorize()?;
        m.solve(b);
        if b.iter().any(|c| !c.is_finite()) {
            return Err(MincoError::NonFinite);
        }
        Ok(())
    }

    /// Jerk energy `sum_i int_0^{T_i} |p'''|^2 dt`, closed form.
    pub fn jerk_energy(&self) -> f64 {
        let mut e = 0.0;
        for i in 0..self.pieces {
            let c = self.piece_coeffs(i);
            let t = self.durations[i];
            let (t2, t3) = (t * t, t * t * t);
            let (c3, c4, c5) = (c[3], c[4], c[5]);
            e += 36.0 * c3.length_squared() * t
                + 144.0 * c3.dot(c4) * t2
                + (192.0 * c4.length_squared() + 240.0 * c3.dot(c5)) * t3
                + 720.0 * c4.dot(c5) * t2 * t2
                + 720.0 * c5.length_squared() * t2 * t3;
        }
        e
    }

    /// Adds `scale` times the partial gradients of the jerk energy to `gc` and `gt`.
    pub fn add_jerk_energy_grad(&self, scale: f64, gc: &mut [DVec2], gt: &mut [f64]) {
        for i in 0..self.pieces {
            let c = self.piece_coeffs(i);
            let t = self.durations[i];
            let (t2, t3, t4, t5) = (t * t, t * t * t, t * t * t * t, t * t * t * t * t);
            let (c3, c4, c5) = (c[3], c[4], c[5]);
            gc[6 * i + 3] += scale * (72.0 * t * c3 + 144.0 * t2 * c4 + 240.0 * t3 * c5);
            gc[6 * i + 4] += scale * (144.0 * t2 * c3 + 384.0 * t3 * c4 + 720.0 * t4 * c5);
            gc[6 * i + 5] += scale * (240.0 * t3 * c3 + 720.0 * t4 * c4 + 1440.0 * t5 * c5);
            let jerk_end = 6.0 * c3 + 24.0 * t * c4 + 60.0 * t2 * c5;
            gt[i] += scale * jerk_end.length_squared();
        }
    }

    /// Turns the partial gradients of a cost (`gc` with respect to the coefficients, `gt` with
    /// respect to the durations at fixed coefficients) into total gradients with respect to the
    /// waypoints (`gq`, overwritten) and durations (`gt`, updated in place).
    pub fn propagate_grad(&mut self, gc: &[DVec2], gt: &mut [f64], gq: &mut [DVec2]) {
        let n = self.pieces;
        self.adjoint.clear();
        self.adjoint.extend_from_slice(gc);
        self.matrix.solve_transposed(&mut self.adjoint);
        let g = &self.adjoint;
        for i in 0..n - 1 {
            let c = &self.coeffs[6 * i..6 * i + 6];
            let bt = basis(self.durations[i]);
            let vel = dot6(&bt[1], c);
            let acc = dot6(&bt[2], c);
            let jerk = dot6(&bt[3], c);
            let snap = dot6(&bt[4], c);
            let crackle = 120.0 * c[5];
            let r = 6 * i + 3;
            // d(row)/dT c is the next derivative of the piece at its end.
            gt[i] -= g[r].dot(snap)
                + g[r + 1].dot(crackle)
                + g[r + 2].dot(vel)
                + g[r + 3].dot(vel)
                + g[r + 4].dot(acc)
                + g[r + 5].dot(jerk);
            gq[i] = g[r + 2];
        }
        let c = &self.coeffs[6 * (n - 1)..6 * n];
        let bt = basis(self.durations[n - 1]);
        let r = 6 * n - 3;
        gt[n - 1] -= g[r].dot(dot6(&bt[1], c))
            + g[r + 1].dot(dot6(&bt[2], c))
            + g[r + 2].dot(dot6(&bt[3], c));
    }

    /// The trajectory as domain pieces.
    pub fn to_pieces(&self) -> Vec<PolyPiece> {
        (0..self.pieces)
            .map(|i| {
                let c = self.piece_coeffs(i);
                let mut coeffs = [[0.0; 6]; 2];
                for k in 0..6 {
                    coeffs[0][k] = c[k].x;
                    coeffs[1][k] = c[k].y;
                }
                PolyPiece {
                    duration_s: self.durations[i],
                    coeffs,
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn eval(c: &[DVec2], t: f64, order: usize) -> DVec2 {
        dot6(&basis(t)[order], c)
    }

    fn scene(n: usize, seed: f64) -> (BoundaryState, BoundaryState, Vec<DVec2>, Vec<f64>) {
        let head = BoundaryState {
            position_m: DVec2::new(0.1 * seed, -0.3),
            velocity_mps: DVec2::new(0.5, 0.2 * seed.sin()),
            acceleration_mps2: DVec2::new(-0.1, 0.3),
        };
        let tail = BoundaryState {
            position_m: DVec2::new(8.0, 2.0 + seed.cos()),
            velocity_mps: DVec2::new(0.3, 0.0),
            acceleration_mps2: DVec2::ZERO,
        };
        let q = (1..n)
            .map(|i| DVec2::new(8.0 * i as f64 / n as f64, (i as f64 + seed).sin()))
            .collect();
        let t = (0..n)
            .map(|i| 0.6 + 0.5 * ((i as f64 * 1.7 + seed).sin() + 1.0))
            .collect();
        (head, tail, q, t)
    }

    #[test]
    fn boundary_and_continuity_hold() {
        for n in 1..8 {
            let (head, tail, q, t) = scene(n, 0.7);
            let mut m = Minco::new();
            m.set(&head, &tail, &q, &t).expect("solvable");
            let c0 = m.piece_coeffs(0);
            assert!((eval(c0, 0.0, 0) - head.position_m).length() < 1e-9);
            assert!((eval(c0, 0.0, 1) - head.velocity_mps).length() < 1e-9);
            assert!((eval(c0, 0.0, 2) - head.acceleration_mps2).length() < 1e-9);
            let cl = m.piece_coeffs(n - 1);
            assert!((eval(cl, t[n - 1], 0) - tail.position_m).length() < 1e-8);
            assert!((eval(cl, t[n - 1], 1) - tail.velocity_mps).length() < 1e-8);
            assert!((eval(cl, t[n - 1], 2) - tail.acceleration_mps2).length() < 1e-8);
            for i in 0..n - 1 {
                let (a, b) = (m.piece_coeffs(i), m.piece_coeffs(i + 1));
                assert!((eval(a, t[i], 0) - q[i]).length() < 1e-8);
                for order in 0..5 {
                    let d = eval(a, t[i], order) - eval(b, 0.0, order);
                    assert!(d.length() < 1e-7, "n {n} join {i} order {order}: {d}");
                }
            }
        }
    }

    #[test]
    fn bad_inputs_are_errors() {
        let (head, tail, q, mut t) = scene(3, 0.1);
        let mut m = Minco::new();
        assert!(matches!(
            m.set(&head, &tail, &q[..1], &t),
            Err(MincoError::Shape { .. })
        ));
        t[1] = 0.0;
        assert!(matches!(
            m.set(&head, &tail, &q, &t),
            Err(MincoError::BadDuration { index: 1, .. })
        ));
        t[1] = 1.0;
        let mut bad = head;
        bad.velocity_mps.x = f64::NAN;
        assert_eq!(m.set(&bad, &tail, &q, &t), Err(MincoError::NonFinite));
    }

    /// The closed-form energy equals a fine numerical integral.
    #[test]
    fn jerk_energy_matches_quadrature() {
        let (head, tail, q, t) = scene(4, 0.3);
        let mut m = Minco::new();
        m.set(&head, &tail, &q, &t).expect("solvable");
        let mut num = 0.0;
        for i in 0..4 {
            let k = 2000;
            let h = t[i] / k as f64;
            for s in 0..k {
                let tt = (s as f64 + 0.5) * h;
                num += eval(m.piece_coeffs(i), tt, 3).length_squared() * h;
            }
        }
        assert!((num - m.jerk_energy()).abs() < 1e-5 * (1.0 + num));
    }

    fn energy_of(q: &[DVec2], t: &[f64], head: &BoundaryState, tail: &BoundaryState) -> f64 {
        let mut m = Minco::new();
        m.set(head, tail, q, t).expect("solvable");
        m.jerk_energy()
    }

    proptest! {
        /// Gradients of the jerk energy with respect to waypoints and durations, propagated
        /// through the adjoint system, match central differences.
        #[test]
        fn energy_gradient_matches_finite_differences(n in 1usize..7, seed in -3.0..3.0f64) {
            let (head, tail, q, t) = scene(n, seed);
            let mut m = Minco::new();
            m.set(&head, &tail, &q, &t).expect("solvable");
            let mut gc = vec![DVec2::ZERO; 6 * n];
            let mut gt = vec![0.0; n];
            let mut gq = vec![DVec2::ZERO; n - 1];
            m.add_jerk_energy_grad(1.0, &mut gc, &mut gt);
            m.propagate_grad(&gc, &mut gt, &mut gq);
            let h = 1e-6;
            for i in 0..n - 1 {
                for axis in 0..2 {
                    let mut qp = q.clone();
                    let mut qm = q.clone();
                    qp[i][axis] += h;
                    qm[i][axis] -= h;
                    let fd = (energy_of(&qp, &t, &head, &tail) - energy_of(&qm, &t, &head, &tail)) / (2.0 * h);
                    prop_assert!((fd - gq[i][axis]).abs() < 1e-4 * (1.0 + fd.abs()), "q {i} {axis}: fd {fd} an {}", gq[i][axis]);
                }
            }
            for i in 0..n {
                let mut tp = t.clone();
                let mut tm = t.clone();
                tp[i] += h;
                tm[i] -= h;
                let fd = (energy_of(&q, &tp, &head, &tail) - energy_of(&q, &tm, &head, &tail)) / (2.0 * h);
                prop_assert!((fd - gt[i]).abs() < 1e-4 * (1.0 + fd.abs()), "T {i}: fd {fd} an {}", gt[i]);
            }
        }
    }
}
