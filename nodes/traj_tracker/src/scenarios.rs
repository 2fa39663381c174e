//! Reference trajectories for evaluating the tracker (tests, benchmarks, examples): paths
//! given by a speed and curvature profile, integrated finely and fitted with quintic Hermite
//! pieces, so they have the same form as the planner's output.

use swan_common::{DVec2, PolyPiece, PolyTrajectory, Pose2, Time};

/// Position, velocity and acceleration at one knot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Knot {
    pub t_s: f64,
    pub p: DVec2,
    pub v: DVec2,
    pub a: DVec2,
}

/// Quintic Hermite interpolation through `knots` (matching p, v, a at both ends of each
/// piece). Fewer than two knots, or non-increasing times, give `None`.
pub fn quintic_hermite(start_time: Time, knots: &[Knot]) -> Option<PolyTrajectory> {
    if knots.len() < 2 {
        return None;
    }
    let mut pieces = Vec::with_capacity(knots.len() - 1);
    for w in knots.windows(2) {
        let (k0, k1) = (w[0], w[1]);
        let h = k1.t_s - k0.t_s;
        if h.is_nan() || h <= 0.0 {
            return None;
        }
        let mut coeffs = [[0.0; 6]; 2];
        for axis in 0..2 {
            let (p0, v0, a0) = (k0.p[axis], k0.v[axis], k0.a[axis]);
            let (p1, v1, a1) = (k1.p[axis], k1.v[axis], k1.a[axis]);
            // Standard quintic Hermite coefficients for the local time in [0, h].
            let c0 = p0;
            let c1 = v0;
            let c2 = 0.5 * a0;
            let c3 = (20.0 * (p1 - p0) - (8.0 * v1 + 12.0 * v0) * h - (3.0 * a0 - a1) * h * h)
                / (2.0 * h.powi(3));
            let c4 =
                (30.0 * (p0 - p1) + (14.0 * v1 + 16.0 * v0) * h + (3.0 * a0 - 2.0 * a1) * h * h)
                    / (2.0 * h.powi(4));
            let c5 =
                (12.0 * (p1 - p0) - 6.0 * (v1 + v0) * h - (a0 - a1) * h * h) / (2.0 * h.powi(5));
            coeffs[axis] = [c0, c1, c2, c3, c4, c5];
        }
        pieces.push(PolyPiece {
            duration_s: h,
            coeffs,
        });
    }
    Some(PolyTrajectory { start_time, pieces })
}

/// A path driven with speed `speed(t)` and curvature `kappa(t)` from `start`, integrated with
/// a fine fixed step and sampled at knots every `knot_s` seconds over `duration_s`.
pub fn from_profile(
    start_time: Time,
    start: Pose2,
    duration_s: f64,
    knot_s: f64,
    speed: impl Fn(f64) -> f64,
    accel: impl Fn(f64) -> f64,
    kappa: impl Fn(f64) -> f64,
) -> Option<PolyTrajectory> {
    if !(duration_s > 0.0 && knot_s > 0.0) {
        return None;
    }
    // Fine integration step: far below the knot spacing, so the fit error dominates.
    const SUB: usize = 200;
    let n_knots = (duration_s / knot_s).ceil() as usize;
    let h = duration_s / n_knots as f64;
    let dt = h / SUB as f64;
    let mut knots = Vec::with_capacity(n_knots + 1);
    let (mut p, mut yaw) = (start.position(), start.yaw_rad);
    let knot = |t: f64, p: DVec2, yaw: f64| {
        let (v, a, k) = (speed(t), accel(t), kappa(t));
        let tg = DVec2::new(yaw.cos(), yaw.sin());
        Knot {
            t_s: t,
            p,
            v: tg * v,
            a: tg * a + tg.perp() * (v * v * k),
        }
    };
    knots.push(knot(0.0, p, yaw));
    for i in 0..n_knots {
        for j in 0..SUB {
            let t = i as f64 * h + j as f64 * dt;
            // Midpoint rule on the heading, as for an arc.
            let (v0, k0) = (speed(t), kappa(t));
            let tm = t + 0.5 * dt;
            let (vm, km) = (speed(tm), kappa(tm));
            let yaw_m = yaw + 0.5 * dt * v0 * k0;
            p += DVec2::new(yaw_m.cos(), yaw_m.sin()) * (vm * dt);
            yaw += dt * vm * km;
        }
        knots.push(knot((i + 1) as f64 * h, p, yaw));
    }
    quintic_hermite(start_time, &knots)
}

/// Smooth 0 -> 1 ramp over `[t0, t0 + len]` (half cosine) and its derivative.
fn ramp(t: f64, t0: f64, len: f64) -> (f64, f64) {
    if t <= t0 {
        (0.0, 0.0)
    } else if t >= t0 + len {
        (1.0, 0.0)
    } else {
        let x = std::f64::consts::PI * (t - t0) / len;
        (
            0.5 * (1.0 - x.cos()),
            0.5 * std::f64::consts::PI / len * x.sin(),
        )
    }
}

/// Straight line along the start heading: from rest, up to `speed_mps` over `ramp_s`, cruise,
/// and back to rest over `ramp_s`; `duration_s` in all.
pub fn straight(
    start: Pose2,
    speed_mps: f64,
    ramp_s: f64,
    duration_s: f64,
) -> Option<PolyTrajectory> {
    let profile = move |t: f64| {
        let (up, dup) = ramp(t, 0.0, ramp_s);
        let (down, ddown) = ramp(t, duration_s - ramp_s, ramp_s);
        (speed_mps * (up - down), speed_mps * (dup - ddown))
    };
    from_profile(
        Time::ZERO,
        start,
        duration_s,
        0.25,
        move |t| profile(t).0,
        move |t| profile(t).1,
        |_| 0.0,
    )
}

/// S-curve at constant speed: curvature `kappa_max * sin(2 pi t / period)` for `periods`
/// periods (left bend, then right bend, ...), after `lead_s` straight.
pub fn s_curve(
    start: Pose2,
    speed_mps: f64,
    kappa_max_1pm: f64,
    period_s: f64,
    periods: f64,
    lead_s: f64,
) -> Option<PolyTrajectory> {
    let w = 2.0 * std::f64::consts::PI / period_s;
    let end = lead_s + periods * period_s;
    from_profile(
        Time::ZERO,
        start,
        end + lead_s,
        0.25,
        move |_| speed_mps,
        |_| 0.0,
        move |t| {
            if t > lead_s && t < end {
                kappa_max_1pm * (w * (t - lead_s)).sin()
            } else {
                0.0
            }
        },
    )
}

/// A turn of `angle_rad` at curvature `kappa_1pm` (e.g. at the steering limit), entered and
/// left through curvature ramps of `ramp_s`, at constant speed, with `lead_s` straight
/// before and after.
pub fn turn(
    start: Pose2,
    speed_mps: f64,
    kappa_1pm: f64,
    angle_rad: f64,
    ramp_s: f64,
    lead_s: f64,
) -> Option<PolyTrajectory> {
    // Each ramp turns by kappa * v * ramp_s / 2; the arc covers the rest.
    let ramp_angle = kappa_1pm.abs() * speed_mps * ramp_s;
    let arc_s = ((angle_rad.abs() - ramp_angle) / (kappa_1pm.abs() * speed_mps)).max(0.0);
    let t1 = lead_s;
    let t2 = t1 + ramp_s + arc_s;
    let end = t2 + ramp_s + lead_s;
    from_profile(
        Time::ZERO,
        start,
        end,
        0.25,
        move |_| speed_mps,
        |_| 0.0,
        move |t| kappa_1pm * (ramp(t, t1, ramp_s).0 - ramp(t, t2, ramp_s).0),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hermite_matches_knots() {
        let knots = [
            Knot {
                t_s: 0.0,
                p: DVec2::ZERO,
                v: DVec2::new(1.0, 0.0),
                a: DVec2::ZERO,
            },
            Knot {
                t_s: 0.7,
                p: DVec2::new(0.8, 0.2),
                v: DVec2::new(1.0, 0.5),
                a: DVec2::new(0.0, 0.3),
            },
        ];
        let tr = quintic_hermite(Time::ZERO, &knots).expect("valid");
        let s = tr.eval_rel(0.7);
        assert!((s.position_m - knots[1].p).length() < 1e-12);
        assert!((s.velocity_mps - knots[1].v).length() < 1e-12);
        assert!((s.acceleration_mps2 - knots[1].a).length() < 1e-10);
        assert!(quintic_hermite(Time::ZERO, &knots[..1]).is_none());
    }

    #[test]
    fn s_curve_keeps_speed_and_curvature() {
        let tr = s_curve(Pose2::IDENTITY, 1.0, 0.4, 8.0, 2.0, 1.0).expect("valid");
        tr.validate().expect("finite");
        for i in 0..180 {
            let s = tr.eval_rel(i as f64 * 0.1);
            let v = s.velocity_mps.length();
            assert!((v - 1.0).abs() < 1e-3, "speed {v} at {i}");
            let k = s.velocity_mps.perp_dot(s.acceleration_mps2) / v.powi(3);
            assert!(k.abs() < 0.41, "curvature {k}");
        }
        // Two full periods end parallel to the start.
        let end = tr.eval_rel(tr.duration_s());
        assert!(end.velocity_mps.y.abs() < 1e-3);
    }

    #[test]
    fn turn_reaches_the_angle() {
        let tr = turn(
            Pose2::IDENTITY,
            0.5,
            1.0,
            std::f64::consts::FRAC_PI_2,
            1.0,
            1.0,
        )
        .expect("valid");
        let v = tr.eval_rel(tr.duration_s()).velocity_mps;
        assert!((v.y.atan2(v.x) - std::f64::consts::FRAC_PI_2).abs() < 1e-3);
    }
}
