//! Back-out manoeuvre: a short reversing arc for a forward-only car that has stopped where no
//! forward motion is collision-free (beside a door jamb, nose toward the wall). The planner
//! proper plans forward only (a car's flat output has no heading at a cusp); this is the one
//! place it reverses, along an arc of constant curvature with a minimum-jerk speed profile, so
//! the body's heading is known exactly (the velocity's opposite) and the tracker follows it
//! backwards (`reference.allow_reverse`).

use glam::DVec2;
use swan_common::{PolyPiece, PolyTrajectory, Pose2, Time};

/// Pose after backing `s` metres from `start` with signed curvature `curvature_per_m` (positive:
/// the body turns left, i.e. counter-clockwise, as it would driving forward with the same
/// steering; reversing with that steering turns the heading clockwise).
pub fn back_out_pose(start: Pose2, curvature_per_m: f64, s: f64) -> Pose2 {
    let th0 = start.yaw_rad;
    // Driving backwards with curvature c: d(theta)/ds = -c, d(p)/ds = -(cos, sin)(theta).
    let th = th0 - curvature_per_m * s;
    let d = if curvature_per_m.abs() < 1e-9 {
        -s * DVec2::from_angle(th0)
    } else {
        DVec2::new(
            (th.sin() - th0.sin()) / curvature_per_m,
            -(th.cos() - th0.cos()) / curvature_per_m,
        )
    };
    Pose2::new(start.x_m + d.x, start.y_m + d.y, th)
}

/// The back-out arc as a trajectory starting at `now` from rest and ending at rest, `length_m`
/// long, peaking at `speed_mps`. Returns it with its duration.
pub fn back_out_trajectory(
    start: Pose2,
    curvature_per_m: f64,
    length_m: f64,
    speed_mps: f64,
    now: Time,
) -> PolyTrajectory {
    // Minimum-jerk profile s(t) = L (10 u^3 - 15 u^4 + 6 u^5), u = t / T: peak speed 1.875 L / T.
    let total = (1.875 * length_m / speed_mps.max(1e-3)).max(0.2);
    let n = if curvature_per_m.abs() < 1e-9 { 1 } else { 8 };
    let state = |t: f64| -> (DVec2, DVec2, DVec2) {
        let u = (t / total).clamp(0.0, 1.0);
        let s = length_m * (10.0 * u.powi(3) - 15.0 * u.powi(4) + 6.0 * u.powi(5));
        let ds = length_m * (30.0 * u.powi(2) - 60.0 * u.powi(3) + 30.0 * u.powi(4)) / total;
        let dds = length_m * (60.0 * u - 180.0 * u.powi(2) + 120.0 * u.powi(3)) / (total * total);
        let pose = back_out_pose(start, curvature_per_m, s);
        // Unit direction of travel (backwards) and its derivative along s.
        let dir = -DVec2::from_angle(pose.yaw_rad);
        let ddir = DVec2::new(-pose.yaw_rad.sin(), pose.yaw_rad.cos()) * curvature_per_m;
        (pose.position(), dir * ds, dir * dds + ddir * (ds * ds))
    };
    let dt = total / n as f64;
    let pieces = (0..n)
        .map(|i| {
            let (p0, v0, a0) = state(i as f64 * dt);
            let (p1, v1, a1) = state((i + 1) as f64 * dt);
            let cx = quintic_hermite(p0.x, v0.x, a0.x, p1.x, v1.x, a1.x, dt);
            let cy = quintic_hermite(p0.y, v0.y, a0.y, p1.y, v1.y, a1.y, dt);
            PolyPiece {
                duration_s: dt,
                coeffs: [cx, cy],
            }
        })
        .collect();
    PolyTrajectory {
        start_time: now,
        pieces,
    }
}

/// Coefficients (ascending powers of local time) of the quintic with the given position,
/// velocity and acceleration at both ends of a piece of duration `t`.
fn quintic_hermite(p0: f64, v0: f64, a0: f64, p1: f64, v1: f64, a1: f64, t: f64) -> [f64; 6] {
    let (t2, t3, t4, t5) = (t * t, t.powi(3), t.powi(4), t.powi(5));
    let dp = p1 - p0;
    [
        p0,
        v0,
        0.5 * a0,
        (20.0 * dp - (8.0 * v1 + 12.0 * v0) * t - (3.0 * a0 - a1) * t2) / (2.0 * t3),
        (-30.0 * dp + (14.0 * v1 + 16.0 * v0) * t + (3.0 * a0 - 2.0 * a1) * t2) / (2.0 * t4),
        (12.0 * dp - 6.0 * (v1 + v0) * t - (a0 - a1) * t2) / (2.0 * t5),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_back_out_moves_backwards_and_stops() {
        let start = Pose2::new(1.0, 2.0, 0.5);
        let tr = back_out_trajectory(start, 0.0, 0.8, 0.3, Time::from_secs_f64(3.0));
        tr.validate().expect("valid");
        let end = tr.eval_rel(tr.duration_s());
        let want = start.position() - 0.8 * DVec2::from_angle(0.5);
        assert!(
            (end.position_m - want).length() < 1e-9,
            "{:?}",
            end.position_m
        );
        assert!(end.velocity_mps.length() < 1e-9);
        // Always moving against the heading, never faster than asked.
        for k in 1..100 {
            let v = tr.eval_rel(tr.duration_s() * k as f64 / 100.0).velocity_mps;
            assert!(v.dot(DVec2::from_angle(0.5)) < 0.0);
            assert!(v.length() <= 0.3 + 1e-9);
        }
    }

    #[test]
    fn arc_back_out_follows_the_exact_arc() {
        let start = Pose2::new(0.0, 0.0, 0.0);
        let c = 0.9;
        let tr = back_out_trajectory(start, c, 0.8, 0.3, Time::ZERO);
        tr.validate().expect("valid");
        let end = back_out_pose(start, c, 0.8);
        // Backing up with the steering of a left turn: the heading turns clockwise.
        assert!((end.yaw_rad + 0.72).abs() < 1e-9, "{end:?}");
        assert!(end.x_m < 0.0 && end.y_m > 0.0, "{end:?}");
        let last = tr.eval_rel(tr.duration_s());
        assert!((last.position_m - end.position()).length() < 1e-9);
        // Every sample lies on the circle of radius 1/c through the start.
        let centre = DVec2::new(0.0, 1.0 / c);
        for k in 0..=200 {
            let p = tr.eval_rel(tr.duration_s() * k as f64 / 200.0).position_m;
            assert!(((p - centre).length() - 1.0 / c).abs() < 1e-4, "{p}");
        }
    }
}
