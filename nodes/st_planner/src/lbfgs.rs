//! Limited-memory BFGS with the Lewis-Overton weak-Wolfe line search (bracketing by doubling,
//! then bisection), which converges on the nonsmooth kinks of the relaxed penalties where a
//! strong-Wolfe or interpolating search stalls (Lewis & Overton, "Nonsmooth optimization via
//! quasi-Newton methods", Math. Programming 2013).

/// Solver settings; see [`crate::params::SolverParams`] for their meaning.
#[derive(Clone, Debug, PartialEq)]
pub struct LbfgsSettings {
    pub max_iterations: usize,
    pub memory: usize,
    pub gradient_tolerance: f64,
    pub relative_decrease_tolerance: f64,
    pub past_iterations: usize,
    pub max_line_search_steps: usize,
    pub c1: f64,
    pub c2: f64,
}

impl From<&crate::params::SolverParams> for LbfgsSettings {
    fn from(p: &crate::params::SolverParams) -> Self {
        Self {
            max_iterations: p.max_iterations.max(1) as usize,
            memory: p.memory.max(1) as usize,
            gradient_tolerance: p.gradient_tolerance,
            relative_decrease_tolerance: p.relative_decrease_tolerance,
            past_iterations: p.past_iterations.max(1) as usize,
            max_line_search_steps: p.max_line_search_steps.max(1) as usize,
            c1: p.armijo_c1,
            c2: p.wolfe_c2,
        }
    }
}

/// Why the solver stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LbfgsStop {
    /// The gradient fell below the tolerance: a (local) minimum.
    GradientSmall,
    /// The objective stopped decreasing by the relative tolerance.
    NoProgress,
    /// The iteration cap was reached.
    MaxIterations,
    /// No step satisfying the weak Wolfe conditions was found; `x` is the last accepted point.
    LineSearchFailed,
    /// The objective or gradient at the starting point is not finite.
    NonFiniteStart,
}

impl LbfgsStop {
    /// Whether the result is a usable optimum (an exhausted budget counts: the point improved).
    pub fn is_converged(self) -> bool {
        matches!(self, LbfgsStop::GradientSmall | LbfgsStop::NoProgress)
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LbfgsReport {
    pub stop: LbfgsStop,
    pub iterations: usize,
    pub evaluations: usize,
    /// Objective at the returned point.
    pub value: f64,
    /// Objective at the starting point.
    pub initial_value: f64,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn inf_norm(a: &[f64]) -> f64 {
    a.iter().fold(0.0, |m, v| m.max(v.abs()))
}

/// Minimises `f` (returning the value and writing the gradient) from `x`, in place.
pub fn minimize<F>(mut f: F, x: &mut [f64], s: &LbfgsSettings) -> LbfgsReport
where
    F: FnMut(&[f64], &mut [f64]) -> f64,
{
    let n = x.len();
    let mut g = vec![0.0; n];
    let mut fx = f(x, &mut g);
    let mut evaluations = 1;
    let mut report = LbfgsReport {
        stop: LbfgsStop::NonFiniteStart,
        iterations: 0,
        evaluations,
        value: fx,
        initial_value: fx,
    };
    if !fx.is_finite() || g.iter().any(|v| !v.is_finite()) {
        return report;
    }
    if n == 0 || inf_norm(&g) <= s.gradient_tolerance * inf_norm(x).max(1.0) {
        report.stop = LbfgsStop::GradientSmall;
        return report;
    }
    let m = s.memory.max(1);
    let mut s_hist: Vec<Vec<f64>> = Vec::with_capacity(m);
    let mut y_hist: Vec<Vec<f64>> = Vec::with_capacity(m);
    let mut rho: Vec<f64> = Vec::with_capacity(m);
    let mut alpha_buf = vec![0.0; m];
    let mut past = vec![fx; s.past_iterations.max(1)];
    let mut d: Vec<f64> = g.iter().map(|v| -v).collect();
    let mut xn = vec![0.0; n];
    let mut gn = vec![0.0; n];
    // The first step is scaled to unit length: the gradient's magnitude says nothing yet.
    let mut step0 = 1.0 / dot(&d, &d).sqrt().max(1e-300);
    let mut stop = LbfgsStop::MaxIterations;
    let mut iterations = 0;

    while iterations < s.max_iterations {
        let mut gd = dot(&g, &d);
        if gd.is_nan() || gd >= 0.0 {
            s_hist.clear();
            y_hist.clear();
            rho.clear();
            d.iter_mut().zip(&g).for_each(|(di, gi)| *di = -gi);
            gd = -dot(&g, &g);
            step0 = 1.0 / (-gd).sqrt().max(1e-300);
        }
        // Lewis-Overton: double until the bracket closes, then bisect.
        let mut lo = 0.0;
        let mut hi = f64::INFINITY;
        let mut alpha = step0;
        let mut accepted = false;
        let mut fn_ = f64::NAN;
        for _ in 0..s.max_line_search_steps {
            for i in 0..n {
                xn[i] = x[i] + alpha * d[i];
            }
            fn_ = f(&xn, &mut gn);
            evaluations += 1;
            if !fn_.is_finite() || fn_ > fx + s.c1 * alpha * gd {
                hi = alpha;
            } else {
                let gnd = dot(&gn, &d);
                if !gnd.is_finite() {
                    hi = alpha;
                } else if gnd < s.c2 * gd {
                    lo = alpha;
                } else {
                    accepted = true;
                    break;
                }
            }
            alpha = if hi.is_finite() {
                0.5 * (lo + hi)
            } else {
                2.0 * lo
            };
            if hi.is_finite() && hi - lo <= 1e-14 * hi.max(1e-300) {
                break;
            }
        }
        if !accepted {
            // A point with sufficient decrease but too steep a slope is still progress.
            if lo > 0.0 {
                for i in 0..n {
                    xn[i] = x[i] + lo * d[i];
                }
                fn_ = f(&xn, &mut gn);
                evaluations += 1;
                accepted = fn_.is_finite() && fn_ <= fx;
            }
            if !accepted {
                stop = LbfgsStop::LineSearchFailed;
                break;
            }
        }
        iterations += 1;
        // Curvature pair; skipped when nearly orthogonal (nonsmooth kinks make y unreliable).
        let mut sy = 0.0;
        let mut yy = 0.0;
        let mut ss = 0.0;
        for i in 0..n {
            let si = xn[i] - x[i];
            let yi = gn[i] - g[i];
            sy += si * yi;
            yy += yi * yi;
            ss += si * si;
        }
        if sy > 1e-10 * (ss * yy).sqrt() && sy > 0.0 {
            if s_hist.len() == m {
                s_hist.remove(0);
                y_hist.remove(0);
                rho.remove(0);
            }
            s_hist.push(xn.iter().zip(x.iter()).map(|(a, b)| a - b).collect());
            y_hist.push(gn.iter().zip(g.iter()).map(|(a, b)| a - b).collect());
            rho.push(1.0 / sy);
        }
        x.copy_from_slice(&xn);
        g.copy_from_slice(&gn);
        let slot = iterations % past.len();
        let f_old = past[slot];
        past[slot] = fn_;
        fx = fn_;
        if inf_norm(&g) <= s.gradient_tolerance * inf_norm(x).max(1.0) {
            stop = LbfgsStop::GradientSmall;
            break;
        }
        if iterations >= past.len()
            && (f_old - fx) <= s.relative_decrease_tolerance * fx.abs().max(1.0)
        {
            stop = LbfgsStop::NoProgress;
            break;
        }
        // Two-loop recursion: d = -H g.
        d.iter_mut().zip(&g).for_each(|(di, gi)| *di = -gi);
        let k = s_hist.len();
        for j in (0..k).rev() {
            let a = rho[j] * dot(&s_hist[j], &d);
            alpha_buf[j] = a;
            d.iter_mut()
                .zip(&y_hist[j])
                .for_each(|(di, yi)| *di -= a * yi);
        }
        if k > 0 {
            let yk = &y_hist[k - 1];
            let gamma = 1.0 / (rho[k - 1] * dot(yk, yk));
            d.iter_mut().for_each(|di| *di *= gamma);
        }
        for j in 0..k {
            let b = rho[j] * dot(&y_hist[j], &d);
            let a = alpha_buf[j];
            d.iter_mut()
                .zip(&s_hist[j])
                .for_each(|(di, si)| *di += (a - b) * si);
        }
        step0 = 1.0;
        if k == 0 {
            step0 = 1.0 / dot(&d, &d).sqrt().max(1e-300);
        }
    }
    report.stop = stop;
    report.iterations = iterations;
    report.evaluations = evaluations;
    report.value = fx;
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> LbfgsSettings {
        LbfgsSettings::from(&crate::params::SolverParams {
            max_iterations: 500,
            gradient_tolerance: 1e-8,
            relative_decrease_tolerance: 0.0,
            ..Default::default()
        })
    }

    #[test]
    fn rosenbrock_converges() {
        let mut x = vec![-1.2, 1.0];
        let r = minimize(
            |x, g| {
                let (a, b) = (x[0], x[1]);
                g[0] = -2.0 * (1.0 - a) - 400.0 * a * (b - a * a);
                g[1] = 200.0 * (b - a * a);
                (1.0 - a).powi(2) + 100.0 * (b - a * a).powi(2)
            },
            &mut x,
            &settings(),
        );
        assert_eq!(r.stop, LbfgsStop::GradientSmall, "{r:?}");
        assert!(
            (x[0] - 1.0).abs() < 1e-5 && (x[1] - 1.0).abs() < 1e-5,
            "{x:?}"
        );
    }

    /// The weak-Wolfe search makes progress on a nonsmooth function (|x| + 2|y|), where the
    /// minimiser sits on the kinks.
    #[test]
    fn nonsmooth_abs_reaches_kink() {
        let mut x = vec![3.0, -2.0];
        let r = minimize(
            |x, g| {
                g[0] = x[0].signum();
                g[1] = 2.0 * x[1].signum();
                x[0].abs() + 2.0 * x[1].abs()
            },
            &mut x,
            &settings(),
        );
        assert!(r.value < 1e-4, "{r:?} {x:?}");
    }

    #[test]
    fn non_finite_start_is_reported() {
        let mut x = vec![f64::NAN];
        let r = minimize(
            |x, g| {
                g[0] = 2.0 * x[0];
                x[0] * x[0]
            },
            &mut x,
            &settings(),
        );
        assert_eq!(r.stop, LbfgsStop::NonFiniteStart);
    }

    #[test]
    fn infinite_region_is_avoided() {
        // The objective is +inf for x < 0.5: the search must bisect back into the valid region.
        let mut x = vec![3.0];
        let r = minimize(
            |x, g| {
                if x[0] < 0.5 {
                    g[0] = 0.0;
                    return f64::INFINITY;
                }
                g[0] = 2.0 * x[0];
                x[0] * x[0]
            },
            &mut x,
            &settings(),
        );
        assert!(x[0] >= 0.5 && x[0] < 0.6, "{r:?} {x:?}");
    }
}
