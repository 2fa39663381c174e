//! Smooth scalar maps the objective is built from: the paper's first-order relaxed L1 penalty
//! and the "virtual time" map that keeps durations positive without constraints.

/// First-order smooth relaxation of `max(x, 0)` (the paper's `L_1`): zero below 0, a cubic on
/// `[0, eps]` that meets the line `x - eps/2` with matching slope and curvature, linear above.
/// Returns the value and the derivative. C2 everywhere except C1 at 0.
#[inline]
pub fn smoothed_l1(x: f64, eps: f64) -> (f64, f64) {
    if x <= 0.0 {
        (0.0, 0.0)
    } else if x < eps {
        let r = x / eps;
        let r2 = r * r;
        // (eps - x/2) r^3 and its derivative.
        ((eps - 0.5 * x) * r2 * r, r2 * (3.0 - 2.0 * r))
    } else {
        (x - 0.5 * eps, 1.0)
    }
}

/// Virtual time `tau` to a duration in (0, inf): `tau^2/2 + tau + 1` for `tau > 0`,
/// `1 / (tau^2/2 - tau + 1)` otherwise. Both branches meet at `tau = 0` with value, slope and
/// curvature 1, so the map is C2 and strictly increasing. Returns `(T, dT/dtau)`.
#[inline]
pub fn virtual_to_duration(tau: f64) -> (f64, f64) {
    if tau > 0.0 {
        (0.5 * tau * tau + tau + 1.0, tau + 1.0)
    } else {
        let den = 0.5 * tau * tau - tau + 1.0;
        (1.0 / den, (1.0 - tau) / (den * den))
    }
}

/// Inverse of [`virtual_to_duration`] for `t > 0`.
#[inline]
pub fn duration_to_virtual(t: f64) -> f64 {
    if t >= 1.0 {
        (2.0 * t - 1.0).sqrt() - 1.0
    } else {
        1.0 - (2.0 / t - 1.0).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn smoothed_l1_joins_smoothly() {
        let eps = 0.1;
        let (v, d) = smoothed_l1(eps, eps);
        assert!((v - 0.5 * eps).abs() < 1e-15 && (d - 1.0).abs() < 1e-15);
        let (v, d) = smoothed_l1(eps * (1.0 - 1e-12), eps);
        assert!((v - 0.5 * eps).abs() < 1e-12 && (d - 1.0).abs() < 1e-9);
        assert_eq!(smoothed_l1(-1.0, eps), (0.0, 0.0));
        assert_eq!(smoothed_l1(2.0, eps), (2.0 - 0.05, 1.0));
    }

    proptest! {
        /// The derivative matches a central difference away from the joints.
        #[test]
        fn smoothed_l1_derivative(x in -0.5..0.5f64) {
            let eps = 0.1;
            let h = 1e-7;
            prop_assume!((x.abs() > 2.0 * h) && ((x - eps).abs() > 2.0 * h));
            let fd = (smoothed_l1(x + h, eps).0 - smoothed_l1(x - h, eps).0) / (2.0 * h);
            prop_assert!((fd - smoothed_l1(x, eps).1).abs() < 1e-6);
        }

        /// The virtual-time map is positive, increasing, inverted by its inverse, and its
        /// derivative matches a central difference.
        #[test]
        fn virtual_time_round_trip(tau in -20.0..20.0f64) {
            let (t, dt) = virtual_to_duration(tau);
            prop_assert!(t > 0.0 && dt > 0.0);
            prop_assert!((duration_to_virtual(t) - tau).abs() < 1e-6 * (1.0 + tau.abs()));
            let h = 1e-6;
            let fd = (virtual_to_duration(tau + h).0 - virtual_to_duration(tau - h).0) / (2.0 * h);
            prop_assert!((fd - dt).abs() < 1e-5 * (1.0 + dt));
        }
    }
}
