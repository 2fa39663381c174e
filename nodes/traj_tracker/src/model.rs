//! The controller's own prediction model: kinematic bicycle or unicycle with first-order
//! actuator lag, discretised over one MPC step, and its Jacobians for the LTV linearisation.
//!
//! State `x` (see the `X_*` indices): position, yaw, the *actual* speed and turn actuator
//! (steering angle, or yaw rate for diff-drive), and the *commands* sent during the previous
//! step. Input `u`: the rates of change of the two commands. Keeping the commands as states
//! makes the rate limits plain bounds on `u`, so the command is continuous by construction,
//! also across trajectory switches and after braking.
//!
//! One step of length `dt`, with `c = x_C + dt * u` the command held during the step:
//! - actuator: `a' = e * a + (1 - e) * c` (exact for a first-order lag, `e = exp(-dt / tau)`),
//!   and its mean over the step `abar = b * a + (1 - b) * c`, `b = tau / dt * (1 - e)`;
//! - yaw rate `g = vbar * tan(dbar) / L` (bicycle) or `g = wbar` (unicycle);
//! - yaw' = yaw + dt g; position moves `dt * vbar` along the mid-step heading `yaw + dt g / 2`
//!   (second-order accurate on arcs, where plain Euler drifts outwards).

use crate::params::{DriveModel, TrajTrackerParams};

/// Number of states.
pub const NX: usize = 7;
/// Number of inputs.
pub const NU: usize = 2;

pub const X_PX: usize = 0;
pub const X_PY: usize = 1;
pub const X_YAW: usize = 2;
/// Actual speed, m/s.
pub const X_V: usize = 3;
/// Actual steering angle (rad, car-like) or yaw rate (rad/s, diff-drive).
pub const X_TURN: usize = 4;
/// Speed command held during the previous step, m/s.
pub const X_CMD_V: usize = 5;
/// Turn command held during the previous step.
pub const X_CMD_TURN: usize = 6;

/// Rate of the speed command, m/s^2.
pub const U_ACCEL: usize = 0;
/// Rate of the turn command (rad/s, or rad/s^2 for diff-drive).
pub const U_TURN_RATE: usize = 1;

pub type State = [f64; NX];
pub type Input = [f64; NU];

/// Structural non-zeros of `A = df/dx` (row, column), the same for both drive models so the
/// QP's sparsity pattern never changes; some entries are zero for some models or states.
pub const A_PATTERN: [(usize, usize); 23] = [
    (X_PX, X_PX),
    (X_PX, X_YAW),
    (X_PX, X_V),
    (X_PX, X_TURN),
    (X_PX, X_CMD_V),
    (X_PX, X_CMD_TURN),
    (X_PY, X_PY),
    (X_PY, X_YAW),
    (X_PY, X_V),
    (X_PY, X_TURN),
    (X_PY, X_CMD_V),
    (X_PY, X_CMD_TURN),
    (X_YAW, X_YAW),
    (X_YAW, X_V),
    (X_YAW, X_TURN),
    (X_YAW, X_CMD_V),
    (X_YAW, X_CMD_TURN),
    (X_V, X_V),
    (X_V, X_CMD_V),
    (X_TURN, X_TURN),
    (X_TURN, X_CMD_TURN),
    (X_CMD_V, X_CMD_V),
    (X_CMD_TURN, X_CMD_TURN),
];

/// Structural non-zeros of `B = df/du`.
pub const B_PATTERN: [(usize, usize); 10] = [
    (X_PX, U_ACCEL),
    (X_PX, U_TURN_RATE),
    (X_PY, U_ACCEL),
    (X_PY, U_TURN_RATE),
    (X_YAW, U_ACCEL),
    (X_YAW, U_TURN_RATE),
    (X_V, U_ACCEL),
    (X_TURN, U_TURN_RATE),
    (X_CMD_V, U_ACCEL),
    (X_CMD_TURN, U_TURN_RATE),
];

/// `x' ~ f(xbar, ubar) + A (x - xbar) + B (u - ubar)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Linearisation {
    pub f: State,
    pub a: [[f64; NX]; NX],
    pub b: [[f64; NU]; NX],
}

/// Discrete-time model of one MPC step.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    pub drive: DriveModel,
    pub wheelbase_m: f64,
    pub dt_s: f64,
    e_v: f64,
    b_v: f64,
    e_t: f64,
    b_t: f64,
}

/// `(e, b)` of a first-order lag over `dt` (see the module docs); `tau = 0` follows at once.
fn lag_coefficients(tau_s: f64, dt_s: f64) -> (f64, f64) {
    if tau_s <= 0.0 {
        (0.0, 0.0)
    } else {
        let e = (-dt_s / tau_s).exp();
        (e, tau_s / dt_s * (1.0 - e))
    }
}

impl Model {
    pub fn new(params: &TrajTrackerParams) -> Self {
        let dt = params.mpc.step_s;
        let (e_v, b_v) = lag_coefficients(params.actuator.speed_time_constant_s, dt);
        let (e_t, b_t) = lag_coefficients(params.actuator.turn_time_constant_s, dt);
        Self {
            drive: params.drive,
            wheelbase_m: params.wheelbase_m,
            dt_s: dt,
            e_v,
            b_v,
            e_t,
            b_t,
        }
    }

    /// Yaw rate and its partial derivatives with respect to the mean speed and mean turn.
    fn yaw_rate(&self, vbar: f64, tbar: f64) -> (f64, f64, f64) {
        match self.drive {
            DriveModel::CarLike => {
                let (s, c) = tbar.sin_cos();
                let l = self.wheelbase_m;
                (vbar * s / (c * l), s / (c * l), vbar / (c * c * l))
            }
            DriveModel::DiffDrive => (tbar, 0.0, 1.0),
        }
    }

    /// One exact step of the model (no linearisation).
    pub fn step(&self, x: &State, u: &Input) -> State {
        self.linearise(x, u).f
    }

    /// The step and its Jacobians at `(x, u)`.
    pub fn linearise(&self, x: &State, u: &Input) -> Linearisation {
        let dt = self.dt_s;
        let cv = x[X_CMD_V] + dt * u[U_ACCEL];
        let ct = x[X_CMD_TURN] + dt * u[U_TURN_RATE];
        let vbar = self.b_v * x[X_V] + (1.0 - self.b_v) * cv;
        let tbar = self.b_t * x[X_TURN] + (1.0 - self.b_t) * ct;
        let (g, g_v, g_t) = self.yaw_rate(vbar, tbar);
        let th = x[X_YAW] + 0.5 * dt * g;
        let (s, c) = th.sin_cos();

        let mut f = [0.0; NX];
        f[X_PX] = x[X_PX] + dt * vbar * c;
        f[X_PY] = x[X_PY] + dt * vbar * s;
        f[X_YAW] = x[X_YAW] + dt * g;
        f[X_V] = self.e_v * x[X_V] + (1.0 - self.e_v) * cv;
        f[X_TURN] = self.e_t * x[X_TURN] + (1.0 - self.e_t) * ct;
        f[X_CMD_V] = cv;
        f[X_CMD_TURN] = ct;

        // Partials of the position and yaw rows with respect to (yaw, vbar, tbar).
        let half = 0.5 * dt;
        let px_yaw = -dt * vbar * s;
        let px_vbar = dt * c - dt * vbar * s * half * g_v;
        let px_tbar = -dt * vbar * s * half * g_t;
        let py_yaw = dt * vbar * c;
        let py_vbar = dt * s + dt * vbar * c * half * g_v;
        let py_tbar = dt * vbar * c * half * g_t;
        let yaw_vbar = dt * g_v;
        let yaw_tbar = dt * g_t;
        // vbar and tbar in terms of the states and inputs.
        let (dv_v, dv_cv, dv_u) = (self.b_v, 1.0 - self.b_v, (1.0 - self.b_v) * dt);
        let (dt_t, dt_ct, dt_u) = (self.b_t, 1.0 - self.b_t, (1.0 - self.b_t) * dt);

        let mut a = [[0.0; NX]; NX];
        let mut b = [[0.0; NU]; NX];
        for (row, d_yaw, d_vbar, d_tbar) in [
            (X_PX, px_yaw, px_vbar, px_tbar),
            (X_PY, py_yaw, py_vbar, py_tbar),
            (X_YAW, 1.0, yaw_vbar, yaw_tbar),
        ] {
            a[row][X_YAW] = d_yaw;
            a[row][X_V] = d_vbar * dv_v;
            a[row][X_CMD_V] = d_vbar * dv_cv;
            a[row][X_TURN] = d_tbar * dt_t;
            a[row][X_CMD_TURN] = d_tbar * dt_ct;
            b[row][U_ACCEL] = d_vbar * dv_u;
            b[row][U_TURN_RATE] = d_tbar * dt_u;
        }
        a[X_PX][X_PX] = 1.0;
        a[X_PY][X_PY] = 1.0;
        a[X_V][X_V] = self.e_v;
        a[X_V][X_CMD_V] = 1.0 - self.e_v;
        b[X_V][U_ACCEL] = (1.0 - self.e_v) * dt;
        a[X_TURN][X_TURN] = self.e_t;
        a[X_TURN][X_CMD_TURN] = 1.0 - self.e_t;
        b[X_TURN][U_TURN_RATE] = (1.0 - self.e_t) * dt;
        a[X_CMD_V][X_CMD_V] = 1.0;
        b[X_CMD_V][U_ACCEL] = dt;
        a[X_CMD_TURN][X_CMD_TURN] = 1.0;
        b[X_CMD_TURN][U_TURN_RATE] = dt;
        Linearisation { f, a, b }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn model(drive: DriveModel, tau_v: f64, tau_t: f64) -> Model {
        let mut p = TrajTrackerParams {
            drive,
            ..TrajTrackerParams::default()
        };
        p.actuator.speed_time_constant_s = tau_v;
        p.actuator.turn_time_constant_s = tau_t;
        Model::new(&p)
    }

    #[test]
    fn jacobian_entries_lie_in_the_patterns() {
        let m = model(DriveModel::CarLike, 0.15, 0.08);
        let lin = m.linearise(&[1.0, 2.0, 0.3, 0.9, 0.2, 1.0, 0.25], &[0.5, -0.4]);
        for r in 0..NX {
            for c in 0..NX {
                if lin.a[r][c] != 0.0 {
                    assert!(
                        A_PATTERN.contains(&(r, c)),
                        "A[{r}][{c}] outside the pattern"
                    );
                }
            }
            for c in 0..NU {
                if lin.b[r][c] != 0.0 {
                    assert!(
                        B_PATTERN.contains(&(r, c)),
                        "B[{r}][{c}] outside the pattern"
                    );
                }
            }
        }
    }

    #[test]
    fn constant_turn_follows_the_circle() {
        // Without lag, constant speed and steering drive a circle of radius L / tan(delta):
        // the mid-step heading keeps the radius within a small fraction after a full lap.
        let m = model(DriveModel::CarLike, 0.0, 0.0);
        let delta: f64 = 0.4;
        let radius = m.wheelbase_m / delta.tan();
        let mut x = [0.0, 0.0, 0.0, 1.0, delta, 1.0, delta];
        let steps = (2.0 * std::f64::consts::PI * radius / m.dt_s).round() as usize;
        for _ in 0..steps {
            x = m.step(&x, &[0.0, 0.0]);
            let r = (x[X_PX].powi(2) + (x[X_PY] - radius).powi(2)).sqrt();
            assert!((r - radius).abs() < 1e-3 * radius, "radius {r} vs {radius}");
        }
    }

    #[test]
    fn lag_converges_to_the_command() {
        let m = model(DriveModel::DiffDrive, 0.15, 0.1);
        let mut x = [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.5];
        for _ in 0..100 {
            x = m.step(&x, &[0.0, 0.0]);
        }
        assert!((x[X_V] - 1.0).abs() < 1e-6);
        assert!((x[X_TURN] - 0.5).abs() < 1e-6);
    }

    proptest! {
        /// The analytic Jacobians match central finite differences of the step.
        #[test]
        fn jacobians_match_finite_differences(
            yaw in -3.0..3.0f64, v in -1.5..1.5f64, t in -0.6..0.6f64,
            cv in -1.5..1.5f64, ct in -0.6..0.6f64, a in -2.0..2.0f64, r in -1.5..1.5f64,
            diff in any::<bool>(), tau_v in 0.0..0.3f64, tau_t in 0.0..0.3f64,
        ) {
            let drive = if diff { DriveModel::DiffDrive } else { DriveModel::CarLike };
            let m = model(drive, tau_v, tau_t);
            let x = [0.3, -0.7, yaw, v, t, cv, ct];
            let u = [a, r];
            let lin = m.linearise(&x, &u);
            let h = 1e-6;
            for j in 0..NX {
                let (mut xp, mut xm) = (x, x);
                xp[j] += h;
                xm[j] -= h;
                let (fp, fm) = (m.step(&xp, &u), m.step(&xm, &u));
                for i in 0..NX {
                    let fd = (fp[i] - fm[i]) / (2.0 * h);
                    prop_assert!((fd - lin.a[i][j]).abs() < 1e-6, "A[{i}][{j}] {} vs {fd}", lin.a[i][j]);
                }
            }
            for j in 0..NU {
                let (mut up, mut um) = (u, u);
                up[j] += h;
                um[j] -= h;
                let (fp, fm) = (m.step(&x, &up), m.step(&x, &um));
                for i in 0..NX {
                    let fd = (fp[i] - fm[i]) / (2.0 * h);
                    prop_assert!((fd - lin.b[i][j]).abs() < 1e-6, "B[{i}][{j}] {} vs {fd}", lin.b[i][j]);
                }
            }
        }
    }
}
