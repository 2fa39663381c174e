//! What one planner cycle did and why: the content of `/st_planner/status`.

use super::*;

/// Why a replan ran.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReplanReason {
    /// No plan yet.
    Initial,
    NewWeights,
    NewGoal,
    /// The current plan collides with fresh perception within the check horizon.
    PredictedCollision,
    /// The robot is farther than `replan.tracking_error_m` from the plan.
    TrackingError,
    /// `replan.period_s` elapsed.
    Periodic,
    /// The current plan ended short of the goal, or is a braking plan.
    PlanExhausted,
    /// The robot stood still for `replan.stall_timeout_s` with a forward plan, or for
    /// `replan.blocked_timeout_s` with every replan failing: backing out.
    Stalled,
}

/// Why a replan's result was rejected.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FailureReason {
    /// The objective was not finite at the initial guess or the coefficients could not be solved.
    NonFinite,
    /// The front end found no free space to move into toward the goal.
    Unreachable,
    /// The optimised plan reverses direction (a cusp) at `time_s`: a car-like robot tracking
    /// forward cannot follow it.
    Reversal { time_s: f64 },
    /// The optimised plan collides within the horizon.
    InCollision {
        time_s: f64,
        clearance_m: f64,
        with_person: Option<u64>,
        position_m: DVec2,
    },
}

/// Where the output trajectory came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlanSource {
    /// No goal, or no plan could be made yet.
    None,
    /// No replan this cycle; the current plan stands.
    Unchanged,
    /// A fresh optimised plan.
    Optimised,
    /// The replan failed; the previous plan is still collision-free and kept.
    KeptPrevious,
    /// The replan failed and the previous plan collides: decelerate along the current heading.
    Braking,
}

/// What happened this cycle, for `/st_planner/status`.
#[derive(Clone, Debug, PartialEq)]
pub struct PlannerStatus {
    pub source: PlanSource,
    /// Why a replan ran (`None`: no replan).
    pub replan_reason: Option<ReplanReason>,
    /// Whether a replan ran and its result was adopted.
    pub success: bool,
    pub failure: Option<FailureReason>,
    pub warm_started: bool,
    pub iterations: usize,
    pub evaluations: usize,
    pub solver_stop: Option<LbfgsStop>,
    /// Term values of the adopted (or rejected) optimisation result.
    pub terms: CostTerms,
    /// The weighted objective at the result; NaN when no optimisation ran this cycle.
    pub cost: f64,
    pub weights: PlannerWeights,
    /// Whether any valid weights have arrived; false means the params' defaults are in use.
    pub weights_received: bool,
    pub goal_reached: bool,
    /// Whether the front end reached the goal (false: partial path); `None` if it did not run.
    pub front_end_reached_goal: Option<bool>,
    pub front_end_error: Option<FrontEndError>,
    /// Failed replans in a row.
    pub consecutive_failures: u32,
    /// People dropped this cycle for non-finite fields.
    pub dropped_people: usize,
    /// Inputs rejected this cycle (non-finite robot state, goal or weights).
    pub rejected_inputs: u32,
    /// The output is (or continues) a back-out arc (`replan.recovery_*`): the robot reverses.
    pub recovering: bool,
}

impl PlannerStatus {
    /// A cycle that has done nothing yet: `source`, no replan, no optimisation, `weights` in
    /// force (`weights_received`: whether they came from outside).
    pub fn idle(source: PlanSource, weights: PlannerWeights, weights_received: bool) -> Self {
        Self {
            source,
            replan_reason: None,
            success: false,
            failure: None,
            warm_started: false,
            iterations: 0,
            evaluations: 0,
            solver_stop: None,
            terms: CostTerms::default(),
            cost: f64::NAN,
            weights,
            weights_received,
            goal_reached: false,
            front_end_reached_goal: None,
            front_end_error: None,
            consecutive_failures: 0,
            dropped_people: 0,
            rejected_inputs: 0,
            recovering: false,
        }
    }
}

impl ReplanReason {
    pub fn as_str(self) -> &'static str {
        match self {
            ReplanReason::Initial => "initial",
            ReplanReason::NewWeights => "new_weights",
            ReplanReason::NewGoal => "new_goal",
            ReplanReason::PredictedCollision => "predicted_collision",
            ReplanReason::TrackingError => "tracking_error",
            ReplanReason::Periodic => "periodic",
            ReplanReason::PlanExhausted => "plan_exhausted",
            ReplanReason::Stalled => "stalled",
        }
    }
}

impl PlanSource {
    pub fn as_str(self) -> &'static str {
        match self {
            PlanSource::None => "none",
            PlanSource::Unchanged => "unchanged",
            PlanSource::Optimised => "optimised",
            PlanSource::KeptPrevious => "kept_previous",
            PlanSource::Braking => "braking",
        }
    }
}

impl std::fmt::Display for FailureReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FailureReason::NonFinite => write!(f, "objective or trajectory not finite"),
            FailureReason::Unreachable => write!(f, "no free space toward the goal"),
            FailureReason::Reversal { time_s } => {
                write!(f, "plan reverses direction at t = {time_s:.2} s")
            }
            FailureReason::InCollision {
                time_s,
                clearance_m,
                with_person,
                position_m,
            } => {
                write!(
                    f,
                    "plan collides at t = {time_s:.2} s, clearance {clearance_m:.2} m, "
                )?;
                match with_person {
                    Some(id) => write!(f, "person {id}")?,
                    None => write!(f, "static obstacle")?,
                }
                write!(f, " at ({:.2}, {:.2})", position_m.x, position_m.y)
            }
        }
    }
}

impl PlannerStatus {
    /// One line for the status message's `message` field.
    pub fn message(&self) -> String {
        let mut m = format!("source={}", self.source.as_str());
        if let Some(r) = self.replan_reason {
            m += &format!(" reason={}", r.as_str());
        }
        if self.warm_started {
            m += " warm";
        }
        if let Some(stop) = self.solver_stop {
            m += &format!(" solver={stop:?} iterations={}", self.iterations);
        }
        if let Some(f) = &self.failure {
            m += &format!(" failure=\"{f}\"");
        }
        if !self.weights_received {
            m += " default_weights";
        }
        if self.goal_reached {
            m += " goal_reached";
        }
        if self.front_end_reached_goal == Some(false) {
            m += " goal_unreachable_stopping_short";
        }
        if let Some(e) = &self.front_end_error {
            m += &format!(" front_end=\"{e}\"");
        }
        if self.dropped_people > 0 {
            m += &format!(" dropped_people={}", self.dropped_people);
        }
        if self.rejected_inputs > 0 {
            m += &format!(" rejected_inputs={}", self.rejected_inputs);
        }
        if self.recovering {
            m += " recovering=back_out";
        }
        m
    }
}
