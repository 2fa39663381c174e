//! The replanning step function: decides when to replan, warm-starts, optimises, checks the
//! result against fresh perception, and falls back to the previous plan or a braking
//! trajectory. `Planner::update(&params, &mut state, input) -> output`, no clock, no I/O.
//!
//! - [`status`]: what a cycle did and why (`/st_planner/status`'s content);
//! - [`collision`]: the checks a plan must pass against the distance field and the people;
//! - `guess`: the initial guesses (cold start from the front end, warm start from the plan);
//! - `backout`: when a stopped robot backs out, and which back-out arc it takes.

mod backout;
pub mod collision;
mod guess;
pub mod status;

pub use collision::{Collision, first_collision, first_collision_directed, first_reversal};
pub use status::{FailureReason, PlanSource, PlannerStatus, ReplanReason};

use backout::{PRESSED_WITHIN_S, back_out};
use collision::{plan_collides, start_collision};
use guess::{detours, forward_turn, shift_plan};

use crate::cost::{CostTerms, FootprintModel, MovingDisc, Problem};
use crate::front_end::{self, FrontEndError};
use crate::lbfgs::{self, LbfgsSettings, LbfgsStop};
use crate::minco::BoundaryState;
use crate::params::StPlannerParams;
use crate::recovery;
use glam::DVec2;
use swan_common::{
    DistanceField, GridMap, Person, PlannerWeights, PolyPiece, PolyTrajectory, Pose2, Time,
};

/// The robot's state in the planning frame (`odom`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RobotState {
    pub pose: Pose2,
    pub velocity_mps: DVec2,
    pub acceleration_mps2: DVec2,
}

impl RobotState {
    pub fn is_finite(&self) -> bool {
        self.pose.is_finite() && self.velocity_mps.is_finite() && self.acceleration_mps2.is_finite()
    }
}

/// A local goal: where the trajectory ends. With a heading and `speed_mps > 0`, it passes the
/// goal at that speed along the heading (a goal taken along a global path); otherwise it stops
/// there, and the final heading is the approach direction (a stop has no flat-output heading).
/// The planner plans forward motion only.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Goal {
    pub position_m: DVec2,
    pub heading_rad: Option<f64>,
    pub speed_mps: f64,
}

impl Goal {
    pub fn stop_at(position_m: DVec2) -> Self {
        Self {
            position_m,
            heading_rad: None,
            speed_mps: 0.0,
        }
    }

    pub fn is_finite(&self) -> bool {
        self.position_m.is_finite()
            && self.heading_rad.is_none_or(f64::is_finite)
            && self.speed_mps.is_finite()
            && self.speed_mps >= 0.0
    }

    fn end_velocity(&self) -> DVec2 {
        match self.heading_rad {
            Some(h) => DVec2::from_angle(h) * self.speed_mps,
            None => DVec2::ZERO,
        }
    }
}

/// One cycle's input.
#[derive(Clone, Copy)]
pub struct PlannerInput<'a> {
    pub now: Time,
    pub robot: RobotState,
    /// A new or repeated goal; `None` keeps the last one.
    pub goal: Option<Goal>,
    pub people: &'a [Person],
    /// Time the people's positions refer to (they are moved at constant velocity from it).
    pub people_stamp: Time,
    /// Static obstacles.
    pub field: &'a dyn DistanceField,
    /// For the front end; without it the initial guess is the straight line to the goal.
    pub costmap: Option<&'a GridMap<i8>>,
    /// New weights from the policy, if any arrived since the last cycle.
    pub weights: Option<PlannerWeights>,
}

impl std::fmt::Debug for PlannerInput<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlannerInput")
            .field("now", &self.now)
            .field("robot", &self.robot)
            .field("goal", &self.goal)
            .field("people", &self.people.len())
            .field("weights", &self.weights)
            .finish_non_exhaustive()
    }
}

/// What the node publishes.
#[derive(Clone, Debug, PartialEq)]
pub struct PlannerOutput {
    /// The current plan, if any (changed when `status.source` is `Optimised` or `Braking`).
    pub trajectory: Option<PolyTrajectory>,
    pub status: PlannerStatus,
}

#[derive(Clone, Debug, PartialEq)]
struct Plan {
    trajectory: PolyTrajectory,
    goal: Goal,
    /// Where the trajectory really ends: the goal, or the reachable point nearest to it.
    tail: BoundaryState,
    waypoints: Vec<DVec2>,
    durations: Vec<f64>,
    braking: bool,
    /// A back-out arc: driven backwards, its footprint heading opposite to its velocity.
    reverse: bool,
}

/// Everything the planner carries between cycles.
#[derive(Clone, Debug, PartialEq)]
pub struct PlannerState {
    plan: Option<Plan>,
    goal: Option<Goal>,
    weights: PlannerWeights,
    weights_received: bool,
    last_replan: Option<Time>,
    consecutive_failures: u32,
    /// Since when, and where, the robot has stood with a forward plan or held by failed
    /// replans (see `replan.stall_timeout_s`, `replan.blocked_timeout_s`).
    stall: Option<(Time, DVec2)>,
    /// The last rejected replan's reason (cleared by a success).
    last_failure: Option<FailureReason>,
    /// Totals since start, for diagnostics.
    pub total_replans: u64,
    pub total_failures: u64,
    pub total_rejected_inputs: u64,
}

impl PlannerState {
    /// A fresh state using `weights` until the policy sends others.
    pub fn new(weights: PlannerWeights) -> Self {
        Self {
            plan: None,
            goal: None,
            weights,
            weights_received: false,
            last_replan: None,
            consecutive_failures: 0,
            stall: None,
            last_failure: None,
            total_replans: 0,
            total_failures: 0,
            total_rejected_inputs: 0,
        }
    }

    /// A fresh state using the params' default weights.
    pub fn from_params(params: &StPlannerParams) -> Self {
        Self::new(params.default_weights)
    }

    pub fn weights(&self) -> PlannerWeights {
        self.weights
    }

    pub fn trajectory(&self) -> Option<&PolyTrajectory> {
        self.plan.as_ref().map(|p| &p.trajectory)
    }
}

impl Default for PlannerState {
    fn default() -> Self {
        Self::new(PlannerWeights::default())
    }
}

/// A trajectory that decelerates from `robot`'s velocity along its direction at `decel_mps2`
/// and holds (a short hold if already at rest).
pub fn braking_trajectory(robot: &RobotState, decel_mps2: f64, now: Time) -> PolyTrajectory {
    let p0 = robot.pose.position();
    let v0 = if robot.velocity_mps.is_finite() {
        robot.velocity_mps
    } else {
        DVec2::ZERO
    };
    let speed = v0.length();
    let piece = if speed > 1e-3 && decel_mps2 > 0.0 {
        let dir = v0 / speed;
        let a = -decel_mps2 * dir;
        PolyPiece {
            duration_s: speed / decel_mps2,
            coeffs: [
                [p0.x, v0.x, 0.5 * a.x, 0.0, 0.0, 0.0],
                [p0.y, v0.y, 0.5 * a.y, 0.0, 0.0, 0.0],
            ],
        }
    } else {
        PolyPiece {
            duration_s: 0.5,
            coeffs: [
                [p0.x, 0.0, 0.0, 0.0, 0.0, 0.0],
                [p0.y, 0.0, 0.0, 0.0, 0.0, 0.0],
            ],
        }
    };
    PolyTrajectory {
        start_time: now,
        pieces: vec![piece],
    }
}

/// Result of one optimisation.
#[derive(Clone, Debug)]
pub struct Solution {
    pub trajectory: PolyTrajectory,
    /// End state the trajectory was planned to.
    pub tail: BoundaryState,
    pub waypoints: Vec<DVec2>,
    pub durations: Vec<f64>,
    pub terms: CostTerms,
    /// The weighted objective at the result; NaN when no optimisation ran this cycle.
    pub cost: f64,
    pub stop: LbfgsStop,
    pub iterations: usize,
    pub evaluations: usize,
}

/// Optimises from an initial guess. Errors only where no trajectory exists at all.
#[allow(clippy::too_many_arguments)]
pub fn optimise(
    params: &StPlannerParams,
    weights: &PlannerWeights,
    head: BoundaryState,
    tail: BoundaryState,
    start_heading: DVec2,
    waypoints: &[DVec2],
    durations: &[f64],
    people: &[MovingDisc],
    field: &dyn DistanceField,
    now: Time,
) -> Result<Solution, FailureReason> {
    let n = durations.len().max(1);
    let mut problem = Problem::new(params, weights, head, tail, start_heading, n, people, field);
    let mut x = problem.pack(waypoints, durations);
    if x.len() != problem.dim() {
        return Err(FailureReason::NonFinite);
    }
    let settings = LbfgsSettings::from(&params.solver);
    let report = lbfgs::minimize(|x, g| problem.evaluate(x, g), &mut x, &settings);
    if report.stop == LbfgsStop::NonFiniteStart || !report.value.is_finite() {
        return Err(FailureReason::NonFinite);
    }
    // A line search that fails at once means no descent from the guess (a kink, or already
    // optimal for these weights): the guess itself is then the answer, and the collision check
    // decides whether it is usable.
    let mut g = vec![0.0; x.len()];
    let cost = problem.evaluate(&x, &mut g);
    let terms = problem.terms();
    let pieces = problem
        .pieces_of(&x)
        .map_err(|_| FailureReason::NonFinite)?;
    let (waypoints, durations) = problem.decode(&x);
    let trajectory = PolyTrajectory {
        start_time: now,
        pieces,
    };
    if trajectory.validate().is_err() || !cost.is_finite() {
        return Err(FailureReason::NonFinite);
    }
    Ok(Solution {
        trajectory,
        tail,
        waypoints,
        durations,
        terms,
        cost,
        stop: report.stop,
        iterations: report.iterations,
        evaluations: report.evaluations,
    })
}

/// The planner's step function.
#[derive(Debug, Clone, Copy, Default)]
pub struct Planner;

impl Planner {
    pub fn update(
        params: &StPlannerParams,
        state: &mut PlannerState,
        input: PlannerInput<'_>,
    ) -> PlannerOutput {
        let mut status =
            PlannerStatus::idle(PlanSource::Unchanged, state.weights, state.weights_received);
        status.consecutive_failures = state.consecutive_failures;
        let now = input.now;

        // While backing out, only what concerns the manoeuvre itself ends it early (a
        // collision ahead, losing track of it); its end (`PlanExhausted`) plans forward again.
        let backing_out = state.plan.as_ref().is_some_and(|p| p.reverse);
        status.recovering = backing_out;
        let mut reason: Option<ReplanReason> = None;
        let mut trigger = |r: ReplanReason| {
            let deferred = matches!(
                r,
                ReplanReason::NewWeights | ReplanReason::NewGoal | ReplanReason::Periodic
            );
            if reason.is_none() && !(backing_out && deferred) {
                reason = Some(r);
            }
        };
        if let Some(w) = input.weights {
            if !w.is_valid() {
                status.rejected_inputs += 1;
            } else {
                state.weights_received = true;
                if w != state.weights {
                    state.weights = w;
                    trigger(ReplanReason::NewWeights);
                }
            }
        }
        status.weights = state.weights;
        status.weights_received = state.weights_received;
        if let Some(g) = input.goal {
            if !g.is_finite() {
                status.rejected_inputs += 1;
            } else {
                let changed = match &state.goal {
                    Some(old) => {
                        (old.position_m - g.position_m).length() > params.replan.goal_change_m
                            || old.heading_rad != g.heading_rad
                            || (old.speed_mps - g.speed_mps).abs() > 1e-6
                    }
                    None => true,
                };
                if changed {
                    state.goal = Some(g);
                    trigger(ReplanReason::NewGoal);
                }
            }
        }
        if !input.robot.is_finite() {
            // Nothing sound can be planned from a corrupt state: keep the plan the tracker has.
            status.rejected_inputs += 1;
            state.total_rejected_inputs += u64::from(status.rejected_inputs);
            return Self::output(state, status);
        }
        state.total_rejected_inputs += u64::from(status.rejected_inputs);
        let Some(goal) = state.goal else {
            status.source = PlanSource::None;
            return Self::output(state, status);
        };

        let people: Vec<(u64, MovingDisc)> = {
            let dt = now.secs_since(input.people_stamp);
            let mut out = Vec::with_capacity(input.people.len());
            for p in input.people {
                if p.is_finite() && p.radius_m >= 0.0 && dt.is_finite() {
                    out.push((
                        p.id,
                        MovingDisc {
                            position_m: p.predict(dt),
                            velocity_mps: p.velocity_mps,
                            radius_m: p.radius_m,
                        },
                    ));
                } else {
                    status.dropped_people += 1;
                }
            }
            out
        };

        let robot = input.robot;
        let robot_pos = robot.pose.position();
        let robot_heading = robot.pose.heading();
        if (robot_pos - goal.position_m).length() <= params.replan.goal_tolerance_m
            && robot.velocity_mps.length()
                <= params.replan.goal_speed_tolerance_mps.max(goal.speed_mps)
        {
            status.goal_reached = true;
            return Self::output(state, status);
        }

        if let Some(out) =
            Self::stall_recovery(params, state, &mut status, &robot, &people, &input, goal)
        {
            return out;
        }

        // Triggers from the current plan.
        let mut tracking_ok = false;
        if let Some(plan) = &state.plan {
            let rel = now.secs_since(plan.trajectory.start_time);
            let st = plan.trajectory.eval_rel(rel);
            tracking_ok = (st.position_m - robot_pos).length() <= params.replan.tracking_error_m;
            if !tracking_ok {
                trigger(ReplanReason::TrackingError);
            }
            if plan_collides(
                params,
                plan,
                rel.max(0.0),
                robot_heading,
                &people,
                input.field,
            ) {
                trigger(ReplanReason::PredictedCollision);
            }
            if plan.braking || rel >= plan.trajectory.duration_s() {
                trigger(ReplanReason::PlanExhausted);
            }
        } else {
            trigger(ReplanReason::Initial);
        }
        // A clock that jumped back (bag replay restarting, sim reset) also counts as due.
        if let Some(last) = state.last_replan
            && params.replan.period_s > 0.0
            && (now.secs_since(last) >= params.replan.period_s || now < last)
        {
            trigger(ReplanReason::Periodic);
        }
        if state.plan.is_none() {
            reason = Some(ReplanReason::Initial);
        }
        let Some(reason) = reason else {
            return Self::output(state, status);
        };
        status.replan_reason = Some(reason);
        state.last_replan = Some(now);
        state.total_replans += 1;

        // Start from the plan's own state while it is tracked (keeps the reference continuous
        // for the tracker); from the measurement otherwise.
        let mut head = BoundaryState {
            position_m: robot_pos,
            velocity_mps: robot.velocity_mps,
            acceleration_mps2: robot.acceleration_mps2,
        };
        if tracking_ok && let Some(plan) = &state.plan {
            let st = plan
                .trajectory
                .eval_rel(now.secs_since(plan.trajectory.start_time));
            head = BoundaryState {
                position_m: st.position_m,
                velocity_mps: st.velocity_mps,
                acceleration_mps2: st.acceleration_mps2,
            };
        }
        // The flat output's heading at the start must be the robot's yaw: enforce a minimal
        // forward speed along it (a car cannot move sideways, nor turn on the spot).
        let forward = head.velocity_mps.dot(robot_heading);
        if forward < params.min_start_speed_mps {
            head.velocity_mps = robot_heading * params.min_start_speed_mps;
            head.acceleration_mps2 = robot_heading * head.acceleration_mps2.dot(robot_heading);
        }
        let tail = BoundaryState {
            position_m: goal.position_m,
            velocity_mps: goal.end_velocity(),
            acceleration_mps2: DVec2::ZERO,
        };
        // The robot pressed against a wall or a person: each candidate would be optimised only
        // to fail the collision check at t = 0 (in an open-loop bag replay, most cycles).
        if let Some(c) = start_collision(params, &head, robot_heading, &people, input.field) {
            return Self::fail(
                params,
                state,
                status,
                c.into(),
                &robot,
                robot_heading,
                &people,
                &input,
                goal,
                tail,
            );
        }
        let discs: Vec<MovingDisc> = people.iter().map(|(_, d)| *d).collect();
        let weights = state.weights;

        let attempt = |waypoints: &[DVec2],
                       durations: &[f64],
                       tail: BoundaryState,
                       status: &mut PlannerStatus| {
            let res = optimise(
                params,
                &weights,
                head,
                tail,
                robot_heading,
                waypoints,
                durations,
                &discs,
                input.field,
                now,
            );
            match res {
                Ok(mut sol) => {
                    sol.tail = tail;
                    status.iterations += sol.iterations;
                    status.evaluations += sol.evaluations;
                    status.solver_stop = Some(sol.stop);
                    status.terms = sol.terms;
                    status.cost = sol.cost;
                    match first_collision(
                        params,
                        &sol.trajectory,
                        0.0,
                        params.replan.collision_horizon_s,
                        robot_heading,
                        &people,
                        input.field,
                    ) {
                        None => match first_reversal(&sol.trajectory, params) {
                            None => Ok(sol),
                            Some(time_s) => Err(FailureReason::Reversal { time_s }),
                        },
                        Some(c) => Err(c.into()),
                    }
                }
                Err(e) => Err(e),
            }
        };

        let mut result = Err(FailureReason::NonFinite);
        let warm = state
            .plan
            .as_ref()
            .filter(|p| {
                // A local goal sliding along the global path keeps the warm start (only the
                // end moves); a plan to a stand-in for an unreachable goal is redone from the
                // front end.
                !p.braking
                    && !p.reverse
                    && (p.goal.position_m - goal.position_m).length()
                        <= params.replan.warm_goal_shift_m
                    && (p.tail.position_m - p.goal.position_m).length()
                        <= params.replan.goal_change_m
            })
            .and_then(|p| shift_plan(params, p, now).map(|(q, t)| (q, t, tail)));
        if let Some((wq, wt, wtail)) = &warm {
            status.warm_started = true;
            result = attempt(wq, wt, *wtail, &mut status);
        }
        if result.is_err() {
            let Some(guess) = guess::cold_guess(params, &input, head, &goal, &mut status) else {
                return Self::fail(
                    params,
                    state,
                    status,
                    FailureReason::Unreachable,
                    &robot,
                    robot_heading,
                    &people,
                    &input,
                    goal,
                    tail,
                );
            };
            let mut cold_tail = tail;
            if let Some(end) = guess.reachable {
                // The goal cannot be reached: stop at the reachable point nearest to it.
                cold_tail = BoundaryState {
                    position_m: end,
                    velocity_mps: DVec2::ZERO,
                    acceleration_mps2: DVec2::ZERO,
                };
            }
            let timed = |points: &[DVec2]| {
                front_end::initial_guess(params, points, guess.v_start, guess.v_end)
            };
            let (wq, wt) = timed(&guess.points);
            let mut cold = attempt(&wq, &wt, cold_tail, &mut status);
            if let Err(FailureReason::InCollision {
                with_person: Some(_),
                position_m,
                ..
            }) = cold
            {
                // Enough to pass beside a person of 0.3 m radius; the optimiser widens it as needed.
                let offset = 0.5 * params.footprint.width_m + 0.6;
                let mut best: Option<Solution> = None;
                for pts in detours(&guess.points, position_m, offset) {
                    let (dq, dt) = timed(&pts);
                    if let Ok(sol) = attempt(&dq, &dt, cold_tail, &mut status)
                        && best.as_ref().is_none_or(|b| sol.cost < b.cost)
                    {
                        best = Some(sol);
                    }
                }
                if let Some(sol) = best {
                    status.terms = sol.terms;
                    status.cost = sol.cost;
                    status.solver_stop = Some(sol.stop);
                    cold = Ok(sol);
                }
            }
            if let Err(FailureReason::Reversal { .. }) = cold {
                // A cusp is cheaper than a turn under the paper's cost (a straight line has no
                // curvature), so a goal behind the robot needs a forward turn in the guess.
                let radius = 1.2 / params.max_curvature_per_m();
                let pts =
                    forward_turn(head.position_m, robot_heading, cold_tail.position_m, radius);
                let (tq, tt) = timed(&pts);
                if let Ok(sol) = attempt(&tq, &tt, cold_tail, &mut status) {
                    status.terms = sol.terms;
                    status.cost = sol.cost;
                    status.solver_stop = Some(sol.stop);
                    cold = Ok(sol);
                }
            }
            if cold.is_ok() || warm.is_none() {
                result = cold;
            }
        }

        match result {
            Ok(sol) => {
                status.source = PlanSource::Optimised;
                status.success = true;
                state.consecutive_failures = 0;
                state.last_failure = None;
                state.plan = Some(Plan {
                    trajectory: sol.trajectory,
                    goal,
                    tail: sol.tail,
                    waypoints: sol.waypoints,
                    durations: sol.durations,
                    braking: false,
                    reverse: false,
                });
            }
            Err(failure) => {
                return Self::fail(
                    params,
                    state,
                    status,
                    failure,
                    &robot,
                    robot_heading,
                    &people,
                    &input,
                    goal,
                    tail,
                );
            }
        }
        status.consecutive_failures = state.consecutive_failures;
        Self::output(state, status)
    }

    /// Keeps the previous plan if it is still collision-free; else, after
    /// `replan.recovery_after_failures` static failures in a row at rest, backs out; else brakes.
    #[allow(clippy::too_many_arguments)]
    fn fail(
        params: &StPlannerParams,
        state: &mut PlannerState,
        mut status: PlannerStatus,
        failure: FailureReason,
        robot: &RobotState,
        robot_heading: DVec2,
        people: &[(u64, MovingDisc)],
        input: &PlannerInput<'_>,
        goal: Goal,
        tail: BoundaryState,
    ) -> PlannerOutput {
        let (field, now) = (input.field, input.now);
        status.failure = Some(failure);
        state.last_failure = Some(failure);
        state.consecutive_failures += 1;
        state.total_failures += 1;
        let keep = state.plan.as_ref().is_some_and(|plan| {
            let rel = now.secs_since(plan.trajectory.start_time).max(0.0);
            rel < plan.trajectory.duration_s()
                && !plan_collides(params, plan, rel, robot_heading, people, field)
        });
        // Static failures only: blocked by people, waiting for them to pass is right (and a
        // plan that wants to reverse is usually a person just ahead). `Unreachable` is not one
        // either: it means the robot already stands at the reachable point nearest to a goal
        // it cannot reach, and backing out would only shuttle it away and back.
        // A person already in contact with the body is the exception: in a doorway the robot
        // blocks their way as much as they block the robot's, so nobody passes until it backs
        // away (the back-out moves away from them, `reverse_clear_of_people`).
        let static_failure = matches!(
            failure,
            FailureReason::InCollision {
                with_person: None,
                ..
            }
        );
        let pressed = matches!(
            failure,
            FailureReason::InCollision {
                with_person: Some(_),
                time_s,
                clearance_m,
                ..
            } if time_s <= PRESSED_WITHIN_S && clearance_m < 0.0
        );
        let n = params.replan.recovery_after_failures;
        let stuck = !keep
            && n > 0
            && (static_failure || pressed)
            && state.consecutive_failures >= n
            && robot.velocity_mps.length() <= params.replan.goal_speed_tolerance_mps;
        if stuck && let Some(trajectory) = back_out(params, robot, people, input, &goal) {
            Self::adopt_back_out(state, &mut status, trajectory, goal, tail);
        } else if keep {
            status.source = PlanSource::KeptPrevious;
        } else {
            status.source = PlanSource::Braking;
            state.plan = Some(Plan {
                trajectory: braking_trajectory(robot, params.replan.brake_decel_mps2, now),
                goal,
                tail,
                waypoints: Vec::new(),
                durations: Vec::new(),
                braking: true,
                reverse: false,
            });
        }
        status.consecutive_failures = state.consecutive_failures;
        Self::output(state, status)
    }

    fn output(state: &PlannerState, status: PlannerStatus) -> PlannerOutput {
        PlannerOutput {
            trajectory: state.plan.as_ref().map(|p| p.trajectory.clone()),
            status,
        }
    }
}
