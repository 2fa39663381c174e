//! The reference the MPC tracks, read from the planner's flat outputs `p(t)`.
//!
//! Heading, speed and curvature follow from differential flatness: `yaw = atan2(v)`,
//! `omega = (v x a) / |v|^2`, `kappa = omega / v`. All three are singular at standstill, so
//! below `low_speed_mps` the heading is taken from where the path goes next (the chord to
//! `p(t + lookahead)`), or held from the previous sample when the path stays put, and the
//! curvature is held. Before the trajectory's start the reference waits at its first point,
//! and past its end it stops at the final point.

use crate::params::{DriveModel, TrajTrackerParams};
use swan_common::{DVec2, PolyTrajectory, wrap_angle};

/// One sample of the reference.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RefPoint {
    /// Time since the trajectory's start, seconds.
    pub t_s: f64,
    pub position_m: DVec2,
    /// Heading, unwrapped to be continuous along the horizon, rad.
    pub yaw_rad: f64,
    /// Signed speed (negative when driven backwards), m/s.
    pub speed_mps: f64,
    /// Yaw rate, rad/s.
    pub yaw_rate_radps: f64,
    /// Signed path curvature (yaw rate over signed speed), 1/m.
    pub curvature_1pm: f64,
    /// Reference of the turn actuator: steering angle (car-like) or yaw rate (diff-drive).
    pub turn: f64,
}

impl RefPoint {
    /// Unit vector along the heading.
    pub fn tangent(&self) -> DVec2 {
        DVec2::new(self.yaw_rad.cos(), self.yaw_rad.sin())
    }
}

/// Limits on the turn reference, so an infeasible curvature never becomes a target.
fn turn_reference(params: &TrajTrackerParams, speed: f64, yaw_rate: f64, curvature: f64) -> f64 {
    match params.drive {
        DriveModel::CarLike => {
            let lim = params.limits.max_steer_rad;
            (params.wheelbase_m * curvature).atan().clamp(-lim, lim)
        }
        DriveModel::DiffDrive => {
            let lim = params.limits.max_yaw_rate_radps;
            let w = if speed.abs() > 0.0 { yaw_rate } else { 0.0 };
            w.clamp(-lim, lim)
        }
    }
}

/// Samples `out.len() == n` reference points at `t0_s + k * dt_s` (times since the start).
///
/// `initial_yaw_rad` seeds the heading continuity: the first sample's heading is unwrapped to
/// within pi of it, and a path that stays put holds it.
pub fn sample(
    params: &TrajTrackerParams,
    traj: &PolyTrajectory,
    t0_s: f64,
    dt_s: f64,
    n: usize,
    initial_yaw_rad: f64,
    out: &mut Vec<RefPoint>,
) {
    out.clear();
    let duration = traj.duration_s();
    let r = &params.reference;
    let kappa_max = match params.drive {
        DriveModel::CarLike => params.limits.max_steer_rad.tan() / params.wheelbase_m,
        DriveModel::DiffDrive => f64::INFINITY,
    };
    let mut prev_yaw = initial_yaw_rad;
    let mut prev_kappa = 0.0;
    for k in 0..n {
        let t = t0_s + k as f64 * dt_s;
        let st = traj.eval_rel(t);
        let past_end = t >= duration;
        let before_start = t < 0.0;
        let speed = if past_end || before_start {
            0.0
        } else {
            st.velocity_mps.length()
        };
        let (heading, yaw_rate, fast) = if speed >= r.low_speed_mps {
            let v = st.velocity_mps;
            let a = st.acceleration_mps2;
            (v.y.atan2(v.x), v.perp_dot(a) / (speed * speed), true)
        } else {
            let ahead = traj.eval_rel(t + r.low_speed_lookahead_s).position_m - st.position_m;
            // A chord shorter than this is numerical noise in the polynomial, not a direction.
            if !past_end && ahead.length() > 1e-3 {
                (ahead.y.atan2(ahead.x), 0.0, false)
            } else {
                (prev_yaw, 0.0, false)
            }
        };
        let mut yaw = prev_yaw + wrap_angle(heading - prev_yaw);
        let mut signed_speed = speed;
        if r.allow_reverse && (yaw - prev_yaw).abs() > std::f64::consts::FRAC_PI_2 {
            // Driving backwards along the path keeps the body's heading continuous.
            yaw = prev_yaw + wrap_angle(heading + std::f64::consts::PI - prev_yaw);
            signed_speed = -speed;
        }
        let kappa = if fast {
            (yaw_rate / signed_speed).clamp(-kappa_max, kappa_max)
        } else {
            prev_kappa
        };
        let yaw_rate = if fast { kappa * signed_speed } else { 0.0 };
        out.push(RefPoint {
            t_s: t,
            position_m: st.position_m,
            yaw_rad: yaw,
            speed_mps: signed_speed,
            yaw_rate_radps: yaw_rate,
            curvature_1pm: kappa,
            turn: turn_reference(params, signed_speed, yaw_rate, kappa),
        });
        prev_yaw = yaw;
        prev_kappa = kappa;
    }
}

/// Samples per second of the closest-point search grid: 1 cm spacing at 1 m/s.
const SEARCH_RATE_HZ: f64 = 100.0;
/// Cap on the grid so a long stall cannot make one cycle slow; the grid then coarsens and
/// the refinement below still finds the local minimum.
const MAX_SEARCH_SAMPLES: usize = 2000;

/// Time in `[from_s, to_s]` at which the trajectory passes closest to `point`.
pub fn closest_time(traj: &PolyTrajectory, from_s: f64, to_s: f64, point: DVec2) -> f64 {
    if to_s.is_nan() || from_s.is_nan() || to_s <= from_s {
        return from_s;
    }
    let n = (((to_s - from_s) * SEARCH_RATE_HZ).ceil() as usize).clamp(1, MAX_SEARCH_SAMPLES);
    let step = (to_s - from_s) / n as f64;
    let dist2 = |t: f64| (traj.eval_rel(t).position_m - point).length_squared();
    let mut best = (from_s, dist2(from_s));
    for i in 1..=n {
        let t = from_s + i as f64 * step;
        let d = dist2(t);
        // Ties go to the later time: re-anchoring should never move back further than needed.
        if d <= best.1 {
            best = (t, d);
        }
    }
    // Golden-section refinement inside the bracketing grid cells.
    let (mut lo, mut hi) = ((best.0 - step).max(from_s), (best.0 + step).min(to_s));
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..30 {
        let a = hi - g * (hi - lo);
        let b = lo + g * (hi - lo);
        if dist2(a) < dist2(b) {
            hi = b;
        } else {
            lo = a;
        }
    }
    let t = 0.5 * (lo + hi);
    if dist2(t) < best.1 { t } else { best.0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swan_common::{PolyPiece, Time};

    fn traj(pieces: Vec<PolyPiece>) -> PolyTrajectory {
        PolyTrajectory {
            start_time: Time::ZERO,
            pieces,
        }
    }

    fn circle_piece(radius: f64, speed: f64, duration: f64) -> PolyPiece {
        // A quintic fit is not needed: sample a Taylor series of the circle to degree 5 over a
        // short piece, good to ~1e-6 for the durations used here.
        let w = speed / radius;
        let mut cx = [0.0; 6];
        let mut cy = [0.0; 6];
        // x = R sin(w t), y = R (1 - cos(w t))
        let mut fact = 1.0;
        for k in 1..6 {
            fact *= k as f64;
            let c = radius * w.powi(k as i32) / fact;
            match k % 4 {
                1 => cx[k] = c,
                2 => cy[k] = c,
                3 => cx[k] = -c,
                _ => cy[k] = -c,
            }
        }
        PolyPiece {
            duration_s: duration,
            coeffs: [cx, cy],
        }
    }

    #[test]
    fn flat_outputs_give_heading_speed_and_curvature() {
        let p = TrajTrackerParams::default();
        let tr = traj(vec![circle_piece(2.0, 1.0, 0.5)]);
        let mut out = Vec::new();
        sample(&p, &tr, 0.0, 0.05, 10, 0.0, &mut out);
        for r in &out {
            assert!((r.speed_mps - 1.0).abs() < 1e-3, "{r:?}");
            assert!((r.curvature_1pm - 0.5).abs() < 1e-2, "{r:?}");
            assert!((r.yaw_rad - r.t_s * 0.5).abs() < 1e-3, "{r:?}");
            assert!((r.turn - (0.65f64 * 0.5).atan()).abs() < 1e-2);
        }
    }

    #[test]
    fn standstill_start_takes_heading_from_the_path_ahead() {
        // Starts at rest heading +y: x = 0, y = t^3 (v = a = 0 at t = 0).
        let p = TrajTrackerParams::default();
        let tr = traj(vec![PolyPiece {
            duration_s: 1.0,
            coeffs: [[0.0; 6], [0.0, 0.0, 0.0, 1.0, 0.0, 0.0]],
        }]);
        let mut out = Vec::new();
        sample(&p, &tr, 0.0, 0.05, 5, 0.0, &mut out);
        for r in &out {
            assert!(
                (r.yaw_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-6,
                "{r:?}"
            );
            assert!(r.curvature_1pm.is_finite() && r.turn.is_finite());
        }
    }

    #[test]
    fn past_the_end_holds_the_last_point_at_rest() {
        let p = TrajTrackerParams::default();
        // Ends while still moving at 1 m/s along x.
        let tr = traj(vec![PolyPiece {
            duration_s: 1.0,
            coeffs: [[0.0, 1.0, 0.0, 0.0, 0.0, 0.0], [0.0; 6]],
        }]);
        let mut out = Vec::new();
        sample(&p, &tr, 0.9, 0.05, 6, 0.0, &mut out);
        let last = out.last().expect("samples");
        assert_eq!(last.speed_mps, 0.0);
        assert!((last.position_m.x - 1.0).abs() < 1e-12);
        assert!(last.yaw_rad.abs() < 1e-12);
    }

    #[test]
    fn before_the_start_the_reference_waits_at_the_first_point() {
        let p = TrajTrackerParams::default();
        let tr = traj(vec![PolyPiece {
            duration_s: 1.0,
            coeffs: [
                [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                [0.0, 1.0, 0.0, 0.0, 0.0, 0.0],
            ],
        }]);
        let mut out = Vec::new();
        sample(&p, &tr, -0.2, 0.05, 6, 0.0, &mut out);
        for r in &out[..4] {
            assert_eq!(r.speed_mps, 0.0, "{r:?}");
            assert_eq!(r.position_m, DVec2::ZERO);
            // Already facing where the path goes.
            assert!(
                (r.yaw_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-9,
                "{r:?}"
            );
        }
        assert!((out[5].speed_mps - 1.0).abs() < 1e-9);
    }

    #[test]
    fn heading_is_unwrapped_against_the_robot() {
        let p = TrajTrackerParams::default();
        // Moving along -x: heading pi; a robot at yaw -3.1 should see about -pi, not +pi.
        let tr = traj(vec![PolyPiece {
            duration_s: 1.0,
            coeffs: [[0.0, -1.0, 0.0, 0.0, 0.0, 0.0], [0.0; 6]],
        }]);
        let mut out = Vec::new();
        sample(&p, &tr, 0.0, 0.05, 3, -3.1, &mut out);
        assert!((out[0].yaw_rad + std::f64::consts::PI).abs() < 1e-9);
    }

    #[test]
    fn reverse_segments_flip_heading_and_speed() {
        let mut p = TrajTrackerParams::default();
        p.limits.min_speed_mps = -0.5;
        p.reference.allow_reverse = true;
        let tr = traj(vec![PolyPiece {
            duration_s: 1.0,
            coeffs: [[0.0, -0.4, 0.0, 0.0, 0.0, 0.0], [0.0; 6]],
        }]);
        let mut out = Vec::new();
        sample(&p, &tr, 0.0, 0.05, 3, 0.0, &mut out);
        assert!(out[0].yaw_rad.abs() < 1e-9);
        assert!((out[0].speed_mps + 0.4).abs() < 1e-9);
    }

    #[test]
    fn closest_time_finds_the_foot_point() {
        let tr = traj(vec![PolyPiece {
            duration_s: 5.0,
            coeffs: [[0.0, 1.0, 0.0, 0.0, 0.0, 0.0], [0.0; 6]],
        }]);
        let t = closest_time(&tr, 0.0, 5.0, DVec2::new(1.234, 0.3));
        assert!((t - 1.234).abs() < 1e-6, "{t}");
        // Clamped to the window.
        let t = closest_time(&tr, 2.0, 5.0, DVec2::new(1.0, 0.0));
        assert!((t - 2.0).abs() < 1e-9, "{t}");
    }
}
