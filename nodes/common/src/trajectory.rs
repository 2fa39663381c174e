//! Piecewise polynomial 2D trajectories (quintic pieces from the planner; any degree up to 5).
//!
//! Coefficients are in ascending powers of the piece-local time `t in [0, duration_s]`:
//! `p(t) = c0 + c1 t + ... + c5 t^5`, one row per axis (x, y). This is the layout of
//! `swan_msgs/PolyTrajectory` on the wire.

use crate::Time;
use glam::DVec2;
use serde::{Deserialize, Serialize};

/// One polynomial piece: a duration and a 2x6 coefficient matrix.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PolyPiece {
    pub duration_s: f64,
    /// `coeffs[axis][k]` multiplies `t^k`; axis 0 is x, 1 is y.
    pub coeffs: [[f64; 6]; 2],
}

/// Position and derivatives at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TrajectoryState {
    pub position_m: DVec2,
    pub velocity_mps: DVec2,
    pub acceleration_mps2: DVec2,
    pub jerk_mps3: DVec2,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    #[error("trajectory has no pieces")]
    Empty,
    #[error("piece {index} has duration {duration_s} s; durations must be finite and positive")]
    BadDuration { index: usize, duration_s: f64 },
    #[error("piece {index} has a non-finite coefficient")]
    NonFinite { index: usize },
}

impl PolyPiece {
    /// Evaluates the piece at local time `t` (clamped to the piece).
    pub fn eval(&self, t: f64) -> TrajectoryState {
        let t = t.clamp(0.0, self.duration_s);
        let mut out = [[0.0; 2]; 4];
        for (axis, c) in self.coeffs.iter().enumerate() {
            // Horner's scheme for the value and each derivative.
            let mut p = 0.0;
            let mut v = 0.0;
            let mut a = 0.0;
            let mut j = 0.0;
            for k in (0..6).rev() {
                let kf = k as f64;
                p = p * t + c[k];
                if k >= 1 {
                    v = v * t + kf * c[k];
                }
                if k >= 2 {
                    a = a * t + kf * (kf - 1.0) * c[k];
                }
                if k >= 3 {
                    j = j * t + kf * (kf - 1.0) * (kf - 2.0) * c[k];
                }
            }
            out[0][axis] = p;
            out[1][axis] = v;
            out[2][axis] = a;
            out[3][axis] = j;
        }
        TrajectoryState {
            position_m: DVec2::from_array(out[0]),
            velocity_mps: DVec2::from_array(out[1]),
            acceleration_mps2: DVec2::from_array(out[2]),
            jerk_mps3: DVec2::from_array(out[3]),
        }
    }
}

/// A trajectory that starts at `start_time` and runs its pieces back to back.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PolyTrajectory {
    pub start_time: Time,
    pub pieces: Vec<PolyPiece>,
}

impl PolyTrajectory {
    /// Checks that the trajectory can be evaluated everywhere.
    pub fn validate(&self) -> Result<(), TrajectoryError> {
        if self.pieces.is_empty() {
            return Err(TrajectoryError::Empty);
        }
        for (index, p) in self.pieces.iter().enumerate() {
            if !(p.duration_s.is_finite() && p.duration_s > 0.0) {
                return Err(TrajectoryError::BadDuration {
                    index,
                    duration_s: p.duration_s,
                });
            }
            if p.coeffs.iter().flatten().any(|c| !c.is_finite()) {
                return Err(TrajectoryError::NonFinite { index });
            }
        }
        Ok(())
    }

    pub fn duration_s(&self) -> f64 {
        self.pieces.iter().map(|p| p.duration_s).sum()
    }

    pub fn end_time(&self) -> Time {
        self.start_time + self.duration_s()
    }

    /// State at `t_s` seconds after the start, clamped to `[0, duration]`.
    pub fn eval_rel(&self, t_s: f64) -> TrajectoryState {
        let Some(last) = self.pieces.last() else {
            return TrajectoryState::default();
        };
        let mut t = t_s.max(0.0);
        for p in &self.pieces {
            if t <= p.duration_s {
                return p.eval(t);
            }
            t -= p.duration_s;
        }
        // Past the end: hold the final position, at rest in the derivatives it ends with.
        last.eval(last.duration_s)
    }

    /// State at absolute time `t`.
    pub fn eval(&self, t: Time) -> TrajectoryState {
        self.eval_rel(t.secs_since(self.start_time))
    }

    /// Positions sampled every `dt_s` seconds, end included.
    pub fn sample_positions(&self, dt_s: f64) -> Vec<DVec2> {
        let total = self.duration_s();
        if dt_s.is_nan() || dt_s <= 0.0 || !total.is_finite() {
            return Vec::new();
        }
        let n = (total / dt_s).ceil() as usize;
        let mut out: Vec<DVec2> = (0..n)
            .map(|i| self.eval_rel(i as f64 * dt_s).position_m)
            .collect();
        out.push(self.eval_rel(total).position_m);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line() -> PolyTrajectory {
        // x = t (1 m/s), y = 0.5 t^2 over 2 s, then x held.
        PolyTrajectory {
            start_time: Time::from_secs_f64(10.0),
            pieces: vec![
                PolyPiece {
                    duration_s: 2.0,
                    coeffs: [
                        [0.0, 1.0, 0.0, 0.0, 0.0, 0.0],
                        [0.0, 0.0, 0.5, 0.0, 0.0, 0.0],
                    ],
                },
                PolyPiece {
                    duration_s: 1.0,
                    coeffs: [
                        [2.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                        [2.0, 0.0, 0.0, 0.0, 0.0, 1.0],
                    ],
                },
            ],
        }
    }

    #[test]
    fn derivatives_match_analytic() {
        let tr = line();
        tr.validate().expect("valid");
        let s = tr.eval(Time::from_secs_f64(11.0));
        assert!((s.position_m - DVec2::new(1.0, 0.5)).length() < 1e-12);
        assert!((s.velocity_mps - DVec2::new(1.0, 1.0)).length() < 1e-12);
        assert!((s.acceleration_mps2 - DVec2::new(0.0, 1.0)).length() < 1e-12);
        // Second piece, y = 2 + t^5 at t = 0.5.
        let s = tr.eval_rel(2.5);
        assert!((s.position_m.y - (2.0 + 0.5f64.powi(5))).abs() < 1e-12);
        assert!((s.velocity_mps.y - 5.0 * 0.5f64.powi(4)).abs() < 1e-12);
        assert!((s.acceleration_mps2.y - 20.0 * 0.5f64.powi(3)).abs() < 1e-12);
        assert!((s.jerk_mps3.y - 60.0 * 0.25).abs() < 1e-12);
        assert!((tr.duration_s() - 3.0).abs() < 1e-12);
    }

    #[test]
    fn clamps_outside() {
        let tr = line();
        assert_eq!(tr.eval_rel(-1.0).position_m, DVec2::ZERO);
        assert!((tr.eval_rel(100.0).position_m - DVec2::new(2.0, 3.0)).length() < 1e-12);
    }

    #[test]
    fn validation_names_the_piece() {
        let mut tr = line();
        tr.pieces[1].duration_s = f64::NAN;
        assert!(matches!(
            tr.validate(),
            Err(TrajectoryError::BadDuration { index: 1, .. })
        ));
        tr.pieces[1].duration_s = 1.0;
        tr.pieces[0].coeffs[0][3] = f64::INFINITY;
        assert_eq!(tr.validate(), Err(TrajectoryError::NonFinite { index: 0 }));
        assert_eq!(
            PolyTrajectory {
                start_time: Time::ZERO,
                pieces: vec![]
            }
            .validate(),
            Err(TrajectoryError::Empty)
        );
    }
}
