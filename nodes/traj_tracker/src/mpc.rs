//! The LTV-MPC as a sparse QP, solved with clarabel.
//!
//! Decision vector, stage by stage: `z = [u_0, x_1, u_1, x_2, ..., u_{N-1}, x_N]`; `x_0` is
//! data. Constraints: the linearised dynamics as equalities, and box bounds on the command
//! rates (`u`) and on the commands themselves (`x_CMD_*`), as `A z + s = b`, `s` in the zero
//! cone then the non-negative cone. The actual speed and turn states have no bounds: they
//! follow the bounded commands through the lag, so the QP is feasible from any state whose
//! commands are inside their bounds (stand still: `u = 0`).
//!
//! Warm start: clarabel's interior-point method has no primal-dual warm start, so each cycle
//! reuses what it can. The sparsity pattern of `P` and `A` is fixed at construction, so the
//! solver object (its KKT structure and AMD ordering) is built once and only
//! its values are overwritten (`update_P/q/A/b`); and the previous solution, shifted by the
//! elapsed time, is the linearisation point (a real-time-iteration style LTV).

use crate::model::{A_PATTERN, B_PATTERN, Input, Model, NU, NX, State};
use crate::model::{U_ACCEL, U_TURN_RATE, X_CMD_TURN, X_CMD_V, X_PX, X_PY, X_TURN, X_V, X_YAW};
use crate::params::{DriveModel, TrajTrackerParams};
use crate::reference::RefPoint;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use std::fmt;

/// Outcome of one QP solve, mirroring the solver's status without exposing its types.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolveStatus {
    Solved,
    /// Solved to the solver's reduced accuracy; used like `Solved`.
    AlmostSolved,
    MaxIterations,
    PrimalInfeasible,
    DualInfeasible,
    NumericalError,
    InsufficientProgress,
    /// Any other non-success status of the solver.
    Other,
}

impl SolveStatus {
    fn from_clarabel(s: SolverStatus) -> Self {
        match s {
            SolverStatus::Solved => Self::Solved,
            SolverStatus::AlmostSolved => Self::AlmostSolved,
            SolverStatus::MaxIterations => Self::MaxIterations,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                Self::PrimalInfeasible
            }
            SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => {
                Self::DualInfeasible
            }
            SolverStatus::NumericalError => Self::NumericalError,
            SolverStatus::InsufficientProgress => Self::InsufficientProgress,
            _ => Self::Other,
        }
    }

    pub fn is_success(self) -> bool {
        matches!(self, Self::Solved | Self::AlmostSolved)
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MpcError {
    #[error("QP solve failed with status {status:?} after {iterations} iterations")]
    SolveFailed {
        status: SolveStatus,
        iterations: u32,
    },
    #[error("QP solution has a non-finite value at index {index}")]
    NonFiniteSolution { index: usize },
    #[error("MPC input is not finite: {what}")]
    NonFiniteInput { what: &'static str },
    #[error("reference has {got} points, the horizon needs {needed}")]
    ReferenceLength { got: usize, needed: usize },
    #[error("QP setup rejected by the solver: {message}")]
    Setup { message: String },
}

/// A successful solve: the predicted states `x_0..x_N` and inputs `u_0..u_{N-1}`.
#[derive(Clone, Debug, PartialEq)]
pub struct MpcSolution {
    pub status: SolveStatus,
    pub iterations: u32,
    pub cost: f64,
    pub states: Vec<State>,
    pub inputs: Vec<Input>,
}

/// Fixed sparsity pattern: triplets in a fixed order, mapped once to CSC slots.
#[derive(Clone, Debug)]
struct Pattern {
    m: usize,
    n: usize,
    colptr: Vec<usize>,
    rowval: Vec<usize>,
    /// CSC slot of each triplet, in the order the triplets are pushed every cycle.
    slot: Vec<usize>,
}

impl Pattern {
    fn new(m: usize, n: usize, triplets: &[(usize, usize)]) -> Self {
        let mut entries: Vec<(usize, usize)> = triplets.iter().map(|&(r, c)| (c, r)).collect();
        entries.sort_unstable();
        entries.dedup();
        let mut colptr = vec![0; n + 1];
        for &(c, _) in &entries {
            colptr[c + 1] += 1;
        }
        for c in 0..n {
            colptr[c + 1] += colptr[c];
        }
        let rowval: Vec<usize> = entries.iter().map(|&(_, r)| r).collect();
        let slot = triplets
            .iter()
            .map(|&(r, c)| {
                // Present by construction: `entries` holds every triplet.
                entries.binary_search(&(c, r)).unwrap_or(0)
            })
            .collect();
        Self {
            m,
            n,
            colptr,
            rowval,
            slot,
        }
    }

    fn nnz(&self) -> usize {
        self.rowval.len()
    }

    /// Sums the triplet values (in push order) into CSC order; duplicates add up.
    fn scatter(&self, values: &[f64], nzval: &mut [f64]) {
        nzval.fill(0.0);
        for (&s, &v) in self.slot.iter().zip(values) {
            nzval[s] += v;
        }
    }

    fn matrix(&self, nzval: &[f64]) -> CscMatrix<f64> {
        CscMatrix::new(
            self.m,
            self.n,
            self.colptr.clone(),
            self.rowval.clone(),
            nzval.to_vec(),
        )
    }
}

/// Stage width in the decision vector.
const NZ: usize = NU + NX;

fn iu(k: usize, j: usize) -> usize {
    k * NZ + j
}

/// Index of state `i` of `x_s`, `s >= 1`.
fn ix(s: usize, i: usize) -> usize {
    (s - 1) * NZ + NU + i
}

/// Bounds of one horizon step: rates, then commands.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepBounds {
    pub accel: (f64, f64),
    pub turn_rate: (f64, f64),
    pub speed: (f64, f64),
    pub turn: (f64, f64),
}

/// The MPC: fixed QP structure, the solver kept between cycles, and scratch buffers.
pub struct Mpc {
    n: usize,
    model: Model,
    p_pattern: Pattern,
    a_pattern: Pattern,
    p_trip: Vec<f64>,
    a_trip: Vec<f64>,
    p_nz: Vec<f64>,
    a_nz: Vec<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
    settings: DefaultSettings<f64>,
    solver: Option<DefaultSolver<f64>>,
    /// Solves that rebuilt the solver instead of updating it.
    pub rebuilds: u64,
}

impl fmt::Debug for Mpc {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Mpc")
            .field("horizon", &self.n)
            .field("model", &self.model)
            .field("p_nnz", &self.p_pattern.nnz())
            .field("a_nnz", &self.a_pattern.nnz())
            .field("solver_built", &self.solver.is_some())
            .field("rebuilds", &self.rebuilds)
            .finish()
    }
}

impl Mpc {
    pub fn new(params: &TrajTrackerParams) -> Self {
        let n = params.horizon();
        let model = Model::new(params);
        let nvar = n * NZ;

        let mut p_trip_idx = Vec::new();
        for s in 1..=n {
            p_trip_idx.extend_from_slice(&[
                (ix(s, X_PX), ix(s, X_PX)),
                (ix(s, X_PX), ix(s, X_PY)),
                (ix(s, X_PY), ix(s, X_PY)),
                (ix(s, X_YAW), ix(s, X_YAW)),
                (ix(s, X_V), ix(s, X_V)),
                (ix(s, X_TURN), ix(s, X_TURN)),
            ]);
        }
        for k in 0..n {
            p_trip_idx.push((iu(k, U_ACCEL), iu(k, U_ACCEL)));
            p_trip_idx.push((iu(k, U_TURN_RATE), iu(k, U_TURN_RATE)));
        }

        let n_eq = n * NX;
        let n_rows = n_eq + 8 * n;
        let mut a_trip_idx = Vec::new();
        for k in 0..n {
            let row = |i: usize| k * NX + i;
            for i in 0..NX {
                a_trip_idx.push((row(i), ix(k + 1, i)));
            }
            if k > 0 {
                for &(r, c) in &A_PATTERN {
                    a_trip_idx.push((row(r), ix(k, c)));
                }
            }
            for &(r, c) in &B_PATTERN {
                a_trip_idx.push((row(r), iu(k, c)));
            }
        }
        for k in 0..n {
            let r0 = n_eq + 8 * k;
            a_trip_idx.extend_from_slice(&[
                (r0, iu(k, U_ACCEL)),
                (r0 + 1, iu(k, U_ACCEL)),
                (r0 + 2, iu(k, U_TURN_RATE)),
                (r0 + 3, iu(k, U_TURN_RATE)),
                (r0 + 4, ix(k + 1, X_CMD_V)),
                (r0 + 5, ix(k + 1, X_CMD_V)),
                (r0 + 6, ix(k + 1, X_CMD_TURN)),
                (r0 + 7, ix(k + 1, X_CMD_TURN)),
            ]);
        }

        let p_pattern = Pattern::new(nvar, nvar, &p_trip_idx);
        let a_pattern = Pattern::new(n_rows, nvar, &a_trip_idx);
        let settings = DefaultSettings {
            max_iter: params.mpc.max_iterations.clamp(1, u32::MAX as i64) as u32,
            verbose: false,
            tol_gap_abs: params.mpc.tolerance,
            tol_gap_rel: params.mpc.tolerance,
            // Structure must stay as given so that data updates are accepted every cycle.
            presolve_enable: false,
            input_sparse_dropzeros: false,
            // Deterministic: no wall-clock limit inside the core; `max_iter` bounds the work.
            time_limit: f64::INFINITY,
            // The QP is scaled by construction (SI units, weights of order 1..1e3). Without
            // equilibration the solve takes 5 instead of 7 iterations here (about 30 % less
            // time), and the reused solver does not carry the first problem's scaling.
            equilibrate_enable: false,
            // Iterative refinement of each KKT solve took half of the solve time at its
            // default tolerances (1e-13); at 1e-9 it still cleans up the regularisation error
            // (the QP's answer is unchanged to 1e-5) for about two thirds of the cost.
            iterative_refinement_reltol: 1e-9,
            iterative_refinement_abstol: 1e-10,
            ..DefaultSettings::default()
        };
        Self {
            n,
            model,
            p_trip: vec![0.0; p_trip_idx.len()],
            a_trip: vec![0.0; a_trip_idx.len()],
            p_nz: vec![0.0; p_pattern.nnz()],
            a_nz: vec![0.0; a_pattern.nnz()],
            q: vec![0.0; nvar],
            b: vec![0.0; n_rows],
            cones: vec![
                SupportedConeT::ZeroConeT(n_eq),
                SupportedConeT::NonnegativeConeT(8 * n),
            ],
            p_pattern,
            a_pattern,
            settings,
            solver: None,
            rebuilds: 0,
        }
    }

    pub fn horizon(&self) -> usize {
        self.n
    }

    /// Whether this MPC was built for `params` (horizon, model and solver settings); the
    /// tracker rebuilds it when they change.
    pub fn built_for(&self, params: &TrajTrackerParams) -> bool {
        self.n == params.horizon()
            && self.model == Model::new(params)
            && i64::from(self.settings.max_iter) == params.mpc.max_iterations
            && self.settings.tol_gap_abs == params.mpc.tolerance
    }

    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Bounds of step `k` for the command speed `cmd_speed` expected there: the acceleration
    /// limit applies while |speed| grows, the deceleration limit while it shrinks.
    pub fn step_bounds(params: &TrajTrackerParams, cmd_speed: f64) -> StepBounds {
        let l = &params.limits;
        let accel = if cmd_speed >= 0.0 {
            (-l.max_decel_mps2, l.max_accel_mps2)
        } else {
            (-l.max_accel_mps2, l.max_decel_mps2)
        };
        let (turn_rate, turn) = match params.drive {
            DriveModel::CarLike => (l.max_steer_rate_radps, l.max_steer_rad),
            DriveModel::DiffDrive => (l.max_yaw_accel_radps2, l.max_yaw_rate_radps),
        };
        StepBounds {
            accel,
            turn_rate: (-turn_rate, turn_rate),
            speed: (l.min_speed_mps, l.max_speed_mps),
            turn: (-turn, turn),
        }
    }

    /// Solves one MPC problem.
    ///
    /// `x0`: the current state (its command states inside their bounds); `reference`: the
    /// `N + 1` reference points for `x_0..x_N` (index 0 is unused by the cost); `lin_x`,
    /// `lin_u`: the linearisation point for steps `0..N-1` (`lin_x[0]` is replaced by `x0`).
    pub fn solve(
        &mut self,
        params: &TrajTrackerParams,
        x0: &State,
        reference: &[RefPoint],
        lin_x: &[State],
        lin_u: &[Input],
    ) -> Result<MpcSolution, MpcError> {
        let n = self.n;
        if reference.len() < n + 1 {
            return Err(MpcError::ReferenceLength {
                got: reference.len(),
                needed: n + 1,
            });
        }
        if lin_x.len() < n || lin_u.len() < n {
            return Err(MpcError::ReferenceLength {
                got: lin_x.len().min(lin_u.len()),
                needed: n,
            });
        }
        if x0.iter().any(|v| !v.is_finite()) {
            return Err(MpcError::NonFiniteInput { what: "x0" });
        }
        if reference[..=n].iter().any(|r| {
            !(r.position_m.is_finite()
                && r.yaw_rad.is_finite()
                && r.speed_mps.is_finite()
                && r.turn.is_finite())
        }) {
            return Err(MpcError::NonFiniteInput { what: "reference" });
        }
        if lin_x[..n]
            .iter()
            .flatten()
            .chain(lin_u[..n].iter().flatten())
            .any(|v| !v.is_finite())
        {
            return Err(MpcError::NonFiniteInput {
                what: "linearisation point",
            });
        }

        self.fill_cost(params, reference);
        // Reversing is allowed only where the reference itself reverses (a back-out
        // manoeuvre), so a forward reference is never "tracked" by backing up a little; the
        // floor never lies above the command speed already reached (kept feasible).
        let reverse_ref = reference[..=n].iter().any(|r| r.speed_mps < 0.0);
        let speed_floor = if reverse_ref {
            params.limits.min_speed_mps
        } else {
            params.limits.min_speed_mps.max(0.0).min(x0[X_CMD_V])
        };
        self.fill_constraints(params, x0, lin_x, lin_u, speed_floor);
        self.p_pattern.scatter(&self.p_trip, &mut self.p_nz);
        self.a_pattern.scatter(&self.a_trip, &mut self.a_nz);

        let updated = match self.solver.as_mut() {
            Some(s) => s
                .update_P(&self.p_nz)
                .and_then(|_| s.update_q(&self.q))
                .and_then(|_| s.update_A(&self.a_nz))
                .and_then(|_| s.update_b(&self.b))
                .is_ok(),
            None => false,
        };
        if !updated {
            let p = self.p_pattern.matrix(&self.p_nz);
            let a = self.a_pattern.matrix(&self.a_nz);
            let solver =
                DefaultSolver::new(&p, &self.q, &a, &self.b, &self.cones, self.settings.clone())
                    .map_err(|e| MpcError::Setup {
                        message: e.to_string(),
                    })?;
            self.solver = Some(solver);
            self.rebuilds += 1;
        }
        let Some(solver) = self.solver.as_mut() else {
            return Err(MpcError::Setup {
                message: "solver missing after setup".into(),
            });
        };
        solver.solve();
        let sol = &solver.solution;
        let status = SolveStatus::from_clarabel(sol.status);
        if !status.is_success() {
            return Err(MpcError::SolveFailed {
                status,
                iterations: sol.iterations,
            });
        }
        if let Some(index) = sol.x.iter().position(|v| !v.is_finite()) {
            return Err(MpcError::NonFiniteSolution { index });
        }
        let mut states = Vec::with_capacity(n + 1);
        let mut inputs = Vec::with_capacity(n);
        states.push(*x0);
        for k in 0..n {
            let mut u = [0.0; NU];
            u.copy_from_slice(&sol.x[iu(k, 0)..iu(k, 0) + NU]);
            let mut x = [0.0; NX];
            x.copy_from_slice(&sol.x[ix(k + 1, 0)..ix(k + 1, 0) + NX]);
            inputs.push(u);
            states.push(x);
        }
        Ok(MpcSolution {
            status,
            iterations: sol.iterations,
            cost: sol.obj_val,
            states,
            inputs,
        })
    }

    fn fill_cost(&mut self, params: &TrajTrackerParams, reference: &[RefPoint]) {
        let m = &params.mpc;
        let n = self.n;
        self.q.fill(0.0);
        let mut t = 0;
        for s in 1..=n {
            let r = &reference[s];
            let w = if s == n { m.terminal_factor } else { 1.0 };
            let (sn, cs) = r.yaw_rad.sin_cos();
            // Rotated position weight: lateral and longitudinal errors weigh differently.
            let (wl, wn) = (w * m.w_longitudinal, w * m.w_lateral);
            let qxx = wl * cs * cs + wn * sn * sn;
            let qxy = (wl - wn) * cs * sn;
            let qyy = wl * sn * sn + wn * cs * cs;
            let (w_yaw, w_v, w_t) = (w * m.w_yaw, w * m.w_speed, w * m.w_turn);
            self.p_trip[t..t + 6].copy_from_slice(&[qxx, qxy, qyy, w_yaw, w_v, w_t]);
            t += 6;
            let (px, py) = (r.position_m.x, r.position_m.y);
            self.q[ix(s, X_PX)] = -(qxx * px + qxy * py);
            self.q[ix(s, X_PY)] = -(qxy * px + qyy * py);
            self.q[ix(s, X_YAW)] = -w_yaw * r.yaw_rad;
            self.q[ix(s, X_V)] = -w_v * r.speed_mps;
            self.q[ix(s, X_TURN)] = -w_t * r.turn;
        }
        for _ in 0..n {
            self.p_trip[t] = m.w_accel;
            self.p_trip[t + 1] = m.w_turn_rate;
            t += 2;
        }
    }

    fn fill_constraints(
        &mut self,
        params: &TrajTrackerParams,
        x0: &State,
        lin_x: &[State],
        lin_u: &[Input],
        speed_floor: f64,
    ) {
        let n = self.n;
        let mut t = 0;
        for k in 0..n {
            let xbar = if k == 0 { *x0 } else { lin_x[k] };
            let ubar = lin_u[k];
            let lin = self.model.linearise(&xbar, &ubar);
            // c = f(xbar, ubar) - A xbar - B ubar, so that x' = A x + B u + c.
            let mut c = lin.f;
            for i in 0..NX {
                for j in 0..NX {
                    c[i] -= lin.a[i][j] * xbar[j];
                }
                for j in 0..NU {
                    c[i] -= lin.b[i][j] * ubar[j];
                }
            }
            for i in 0..NX {
                self.a_trip[t] = 1.0;
                t += 1;
                // For k = 0, A x0 is known and moves to the right-hand side.
                self.b[k * NX + i] = if k == 0 {
                    c[i] + (0..NX).map(|j| lin.a[i][j] * x0[j]).sum::<f64>()
                } else {
                    c[i]
                };
            }
            if k > 0 {
                for &(r, cidx) in &A_PATTERN {
                    self.a_trip[t] = -lin.a[r][cidx];
                    t += 1;
                }
            }
            for &(r, cidx) in &B_PATTERN {
                self.a_trip[t] = -lin.b[r][cidx];
                t += 1;
            }
        }
        let n_eq = n * NX;
        for k in 0..n {
            let cmd_speed = if k == 0 {
                x0[X_CMD_V]
            } else {
                lin_x[k][X_CMD_V]
            };
            let bnd = Self::step_bounds(params, cmd_speed);
            self.a_trip[t..t + 8].copy_from_slice(&[1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0]);
            t += 8;
            let r0 = n_eq + 8 * k;
            self.b[r0] = bnd.accel.1;
            self.b[r0 + 1] = -bnd.accel.0;
            self.b[r0 + 2] = bnd.turn_rate.1;
            self.b[r0 + 3] = -bnd.turn_rate.0;
            self.b[r0 + 4] = bnd.speed.1;
            self.b[r0 + 5] = -bnd.speed.0.max(speed_floor);
            self.b[r0 + 6] = bnd.turn.1;
            self.b[r0 + 7] = -bnd.turn.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swan_common::DVec2;

    fn straight_reference(n: usize, dt: f64, speed: f64, y: f64) -> Vec<RefPoint> {
        (0..=n)
            .map(|k| RefPoint {
                t_s: k as f64 * dt,
                position_m: DVec2::new(speed * k as f64 * dt, y),
                yaw_rad: 0.0,
                speed_mps: speed,
                yaw_rate_radps: 0.0,
                curvature_1pm: 0.0,
                turn: 0.0,
            })
            .collect()
    }

    fn lin_about(x0: &State, n: usize) -> (Vec<State>, Vec<Input>) {
        (vec![*x0; n], vec![[0.0; NU]; n])
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig { cases: 48, ..Default::default() })]

        /// From any state whose commands lie inside their bounds, and any heading error, the
        /// QP solves and its solution respects every bound (the problem is always feasible:
        /// holding the commands is).
        #[test]
        fn always_solves_within_bounds(
            dx in -1.0..1.0f64, dy in -1.0..1.0f64, yaw in -3.1..3.1f64,
            v in 0.0..1.5f64, steer in -0.6..0.6f64, cv in 0.0..1.5f64, cs in -0.6..0.6f64,
            ref_speed in 0.0..1.5f64, diff in proptest::bool::ANY,
        ) {
            let params = TrajTrackerParams {
                drive: if diff { DriveModel::DiffDrive } else { DriveModel::CarLike },
                ..TrajTrackerParams::default()
            };
            let mut mpc = Mpc::new(&params);
            let n = mpc.horizon();
            let x0 = [dx, dy, yaw, v, steer, cv, cs];
            let r = straight_reference(n, params.mpc.step_s, ref_speed, 0.0);
            let (lx, lu) = lin_about(&x0, n);
            let sol = mpc.solve(&params, &x0, &r, &lx, &lu);
            proptest::prop_assert!(sol.is_ok(), "{sol:?}");
            let sol = sol.expect("checked");
            let (tr, turn) = match params.drive {
                DriveModel::CarLike => (params.limits.max_steer_rate_radps, params.limits.max_steer_rad),
                DriveModel::DiffDrive => (params.limits.max_yaw_accel_radps2, params.limits.max_yaw_rate_radps),
            };
            for (k, u) in sol.inputs.iter().enumerate() {
                proptest::prop_assert!(u[U_TURN_RATE].abs() <= tr + 1e-6);
                proptest::prop_assert!(u[U_ACCEL] <= params.limits.max_accel_mps2 + 1e-6);
                proptest::prop_assert!(u[U_ACCEL] >= -params.limits.max_decel_mps2 - 1e-6);
                let x = &sol.states[k + 1];
                proptest::prop_assert!(x[X_CMD_V] >= -1e-6 && x[X_CMD_V] <= params.limits.max_speed_mps + 1e-6);
                proptest::prop_assert!(x[X_CMD_TURN].abs() <= turn + 1e-6);
            }
        }
    }

    #[test]
    fn pattern_scatter_sums_duplicates() {
        let p = Pattern::new(3, 3, &[(0, 0), (2, 1), (0, 0), (1, 2)]);
        assert_eq!(p.nnz(), 3);
        let mut nz = vec![0.0; 3];
        p.scatter(&[1.0, 2.0, 3.0, 4.0], &mut nz);
        // CSC order: (0,0), (2,1), (1,2).
        assert_eq!(nz, vec![4.0, 2.0, 4.0]);
        assert_eq!(p.colptr, vec![0, 1, 2, 3]);
    }

    #[test]
    fn solution_respects_bounds_and_dynamics() {
        let params = TrajTrackerParams::default();
        let mut mpc = Mpc::new(&params);
        let n = mpc.horizon();
        // At rest, reference 0.5 m to the left and moving at 1 m/s: saturates accel and steer.
        // Linearised about the moving reference (at standstill the steering has no effect
        // on the linearised yaw, so the QP could not use it).
        let x0 = [0.0; NX];
        let r = straight_reference(n, params.mpc.step_s, 1.0, 0.5);
        let lx: Vec<State> = r[..n]
            .iter()
            .map(|p| [p.position_m.x, p.position_m.y, 0.0, 1.0, 0.0, 1.0, 0.0])
            .collect();
        let lu = vec![[0.0; NU]; n];
        let sol = mpc.solve(&params, &x0, &r, &lx, &lu).expect("solves");
        let l = &params.limits;
        for (k, u) in sol.inputs.iter().enumerate() {
            assert!(
                u[U_ACCEL] <= l.max_accel_mps2 + 1e-6 && u[U_ACCEL] >= -l.max_decel_mps2 - 1e-6
            );
            assert!(u[U_TURN_RATE].abs() <= l.max_steer_rate_radps + 1e-6);
            let x = &sol.states[k + 1];
            assert!(x[X_CMD_V] <= l.max_speed_mps + 1e-6 && x[X_CMD_V] >= -1e-6);
            assert!(x[X_CMD_TURN].abs() <= l.max_steer_rad + 1e-6);
        }
        // Accelerates and steers left towards the reference.
        assert!(sol.inputs[0][U_ACCEL] > 0.5);
        assert!(sol.inputs[0][U_TURN_RATE] > 0.1);
        // The first step is linearised at x0 itself: the QP's x_1 matches the model's step
        // exactly in the rows linear in u, and to second order in the others.
        let exact = mpc.model().step(&x0, &sol.inputs[0]);
        for i in 0..NX {
            let tol = if [X_V, X_TURN, X_CMD_V, X_CMD_TURN].contains(&i) {
                1e-6
            } else {
                1e-3
            };
            assert!((exact[i] - sol.states[1][i]).abs() < tol, "state {i}");
        }
        assert_eq!(mpc.rebuilds, 1);
        // A second solve reuses the solver.
        mpc.solve(&params, &x0, &r, &lx, &lu).expect("solves again");
        assert_eq!(mpc.rebuilds, 1);
    }

    #[test]
    fn reverses_only_where_the_reference_does() {
        // Reversing is allowed by default (the planner's back-out): a robot 0.5 m past a
        // reference at rest must still not back up onto it, while a reversing reference is
        // followed backwards.
        let params = TrajTrackerParams::default();
        assert!(params.reference.allow_reverse && params.limits.min_speed_mps < 0.0);
        let mut mpc = Mpc::new(&params);
        let n = mpc.horizon();
        let x0 = [0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let (lx, lu) = lin_about(&x0, n);
        let at_rest = straight_reference(n, params.mpc.step_s, 0.0, 0.0);
        let sol = mpc.solve(&params, &x0, &at_rest, &lx, &lu).expect("solves");
        assert!(sol.states.iter().all(|x| x[X_CMD_V] >= -1e-6));
        let backwards: Vec<RefPoint> = straight_reference(n, params.mpc.step_s, -0.3, 0.0)
            .into_iter()
            .map(|mut r| {
                r.position_m.x += 0.5;
                r
            })
            .collect();
        let sol = mpc
            .solve(&params, &x0, &backwards, &lx, &lu)
            .expect("solves");
        let v_min = sol
            .states
            .iter()
            .map(|x| x[X_CMD_V])
            .fold(f64::INFINITY, f64::min);
        assert!(v_min < -0.2, "{v_min}");
        assert!(v_min >= params.limits.min_speed_mps - 1e-6);
    }

    #[test]
    fn on_reference_at_speed_holds_steady() {
        let params = TrajTrackerParams::default();
        let mut mpc = Mpc::new(&params);
        let n = mpc.horizon();
        let x0 = [0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0];
        let r = straight_reference(n, params.mpc.step_s, 1.0, 0.0);
        let (lx, lu) = lin_about(&x0, n);
        let sol = mpc.solve(&params, &x0, &r, &lx, &lu).expect("solves");
        for u in &sol.inputs {
            assert!(u[0].abs() < 1e-4 && u[1].abs() < 1e-4, "{u:?}");
        }
    }

    #[test]
    fn iteration_limit_is_a_failure() {
        let mut params = TrajTrackerParams::default();
        params.mpc.max_iterations = 1;
        let mut mpc = Mpc::new(&params);
        let n = mpc.horizon();
        let x0 = [0.0; NX];
        let r = straight_reference(n, params.mpc.step_s, 1.0, 0.5);
        let (lx, lu) = lin_about(&x0, n);
        let err = mpc
            .solve(&params, &x0, &r, &lx, &lu)
            .expect_err("one iteration is not enough");
        assert!(
            matches!(
                err,
                MpcError::SolveFailed {
                    status: SolveStatus::MaxIterations,
                    ..
                }
            ),
            "{err:?}"
        );
    }

    #[test]
    fn non_finite_inputs_are_refused() {
        let params = TrajTrackerParams::default();
        let mut mpc = Mpc::new(&params);
        let n = mpc.horizon();
        let mut x0 = [0.0; NX];
        let r = straight_reference(n, params.mpc.step_s, 1.0, 0.0);
        let (lx, lu) = lin_about(&x0, n);
        x0[X_YAW] = f64::NAN;
        assert!(matches!(
            mpc.solve(&params, &x0, &r, &lx, &lu),
            Err(MpcError::NonFiniteInput { what: "x0" })
        ));
        assert!(matches!(
            mpc.solve(&params, &[0.0; NX], &r[..3], &lx, &lu),
            Err(MpcError::ReferenceLength { .. })
        ));
    }
}
