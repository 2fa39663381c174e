//! The replanning step function: decides when to replan, warm-starts, optimises, checks the
//! result against fresh perception, and falls back to the previous plan or a braking
//! trajectory. `Planner::update(&params, &mut state, input) -> output`, no clock, no I/O.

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

/// A collision found along a trajectory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Collision {
    /// Seconds after the check's start.
    pub time_s: f64,
    pub clearance_m: f64,
    pub with_person: Option<u64>,
    /// Where the robot (flat output) is at that time.
    pub position_m: DVec2,
}

impl From<Collision> for FailureReason {
    fn from(c: Collision) -> Self {
        FailureReason::InCollision {
            time_s: c.time_s,
            clearance_m: c.clearance_m,
            with_person: c.with_person,
            position_m: c.position_m,
        }
    }
}

/// The first time after `from_s` (trajectory-relative) at which the footprint comes closer
/// than `replan.collision_margin_m` to a static obstacle (through the covering circles, up to
/// the trajectory's end) or, within `people_horizon_s`, closer than
/// `replan.people_collision_margin_m` to a person (moved at constant
/// velocity from positions given at trajectory time `from_s`). Constant-velocity predictions
/// are only trusted over the horizon; static obstacles are checked to the end, so a plan that
/// ends in a wall is never accepted.
///
/// A body that starts inside the static margin (but no deeper than
/// [`ESCAPE_MIN_CLEARANCE_M`]) may leave it: until its clearance first reaches the margin it
/// must only never get closer than where it started (less [`GRID_RIPPLE_M`]), and it must
/// reach the margin before the trajectory ends. Without this a robot the tracker or a push
/// left a centimetre too close to a jamb could plan nothing at all, forwards or back.
#[allow(clippy::too_many_arguments)]
pub fn first_collision(
    params: &StPlannerParams,
    trajectory: &PolyTrajectory,
    from_s: f64,
    people_horizon_s: f64,
    start_heading: DVec2,
    people: &[(u64, MovingDisc)],
    field: &dyn DistanceField,
) -> Option<Collision> {
    first_collision_directed(
        params,
        trajectory,
        from_s,
        people_horizon_s,
        start_heading,
        people,
        field,
        false,
    )
}

/// [`first_collision`] for a trajectory driven forwards or (`reverse`) backwards: backwards,
/// the body's heading is the velocity's opposite.
#[allow(clippy::too_many_arguments)]
pub fn first_collision_directed(
    params: &StPlannerParams,
    trajectory: &PolyTrajectory,
    from_s: f64,
    people_horizon_s: f64,
    start_heading: DVec2,
    people: &[(u64, MovingDisc)],
    field: &dyn DistanceField,
    reverse: bool,
) -> Option<Collision> {
    let fp = FootprintModel::new(params);
    let margin = Margins::of(params);
    let end = trajectory.duration_s();
    // Some(floor) while the body is leaving the margin it started in.
    let mut escaping: Option<f64> = None;
    let mut last: Option<(f64, DVec2, f64)> = None;
    for (k, (t, position, heading)) in
        body_samples(params, trajectory, from_s, end, start_heading, reverse, 0).enumerate()
    {
        let rel = t - from_s;
        let mut m = margin;
        if escaping.is_some() || k == 0 {
            let c = static_clearance_at(&fp, field, position, heading);
            if k == 0 && c < margin.static_m && c >= ESCAPE_MIN_CLEARANCE_M {
                escaping = Some(c - GRID_RIPPLE_M);
            } else if escaping.is_some() && c >= margin.static_m {
                escaping = None;
            }
            if let Some(floor) = escaping {
                m.static_m = floor;
            }
            last = Some((rel, position, c));
        }
        let hit = collision_at(
            &fp,
            m,
            position,
            heading,
            rel,
            rel <= people_horizon_s,
            people,
            field,
        );
        if hit.is_some() {
            return hit;
        }
    }
    match (escaping, last) {
        // Still inside the margin at the end: it never got out.
        (Some(_), Some((rel, position, c))) => Some(Collision {
            time_s: rel,
            clearance_m: c,
            with_person: None,
            position_m: position,
        }),
        _ => None,
    }
}

/// How far inside an obstacle (by the covering circles, which reach up to a few centimetres
/// beyond the body's sides) a body may start and still plan its way out, metres.
const ESCAPE_MIN_CLEARANCE_M: f64 = -0.02;

/// The distance field is bilinear in the distances at 0.1 m cell centres, so along a path
/// parallel to a wall or past a corner the clearance it gives wavers by up to about 3 cm
/// (measured beside the scene-3 door jamb); "never closer than at the start" allows that.
const GRID_RIPPLE_M: f64 = 0.03;

/// Static clearance of the covering circles with the body at `p` facing `heading`, metres.
fn static_clearance_at(
    fp: &FootprintModel,
    field: &dyn DistanceField,
    p: DVec2,
    heading: DVec2,
) -> f64 {
    fp.circle_offsets_m
        .iter()
        .map(|&o| field.distance_and_gradient(p + o * heading).0 - fp.circle_radius_m)
        .fold(f64::INFINITY, f64::min)
}

/// The body along `trajectory` every `collision_check_dt_s` from `from_s` to `end`
/// (trajectory-relative), from the `first`-th sample on: `(t, position, heading)`. The
/// heading follows the velocity (its opposite when `reverse`), starting from
/// `start_heading` and held where the speed is too low to tell.
fn body_samples<'a>(
    params: &'a StPlannerParams,
    trajectory: &'a PolyTrajectory,
    from_s: f64,
    end: f64,
    start_heading: DVec2,
    reverse: bool,
    first: usize,
) -> impl Iterator<Item = (f64, DVec2, DVec2)> + 'a {
    let dt = params.replan.collision_check_dt_s.max(1e-3);
    let mut heading = if start_heading.length() > 0.5 {
        start_heading.normalize()
    } else {
        DVec2::X
    };
    let steps = (((end - from_s) / dt).ceil().max(0.0) as usize).min(100_000);
    (first..=steps).map(move |k| {
        let t = (from_s + k as f64 * dt).min(end);
        let st = trajectory.eval_rel(t);
        let speed = st.velocity_mps.length();
        if speed >= params.heading_speed_eps_mps {
            heading = st.velocity_mps / speed;
            if reverse {
                heading = -heading;
            }
        }
        (t, st.position_m, heading)
    })
}

/// The clearances below which a sample collides.
#[derive(Clone, Copy, Debug)]
struct Margins {
    static_m: f64,
    people_m: f64,
}

impl Margins {
    fn of(params: &StPlannerParams) -> Self {
        Self {
            static_m: params.replan.collision_margin_m,
            people_m: params.replan.people_collision_margin_m,
        }
    }
}

/// The footprint at `p` facing `heading` against the people (moved `rel` seconds, checked
/// only if `with_people`) and the static field: one sample of [`first_collision_directed`].
#[allow(clippy::too_many_arguments)]
fn collision_at(
    fp: &FootprintModel,
    margin: Margins,
    p: DVec2,
    heading: DVec2,
    rel: f64,
    with_people: bool,
    people: &[(u64, MovingDisc)],
    field: &dyn DistanceField,
) -> Option<Collision> {
    if with_people {
        for &(id, person) in people {
            let c = person.at(rel);
            let (d, _, _) = fp.person_distance(p, heading, c, person.radius_m);
            if d < margin.people_m {
                return Some(Collision {
                    time_s: rel,
                    clearance_m: d,
                    with_person: Some(id),
                    position_m: p,
                });
            }
        }
    }
    for &o in &fp.circle_offsets_m {
        let (dist, _) = field.distance_and_gradient(p + o * heading);
        let d = dist - fp.circle_radius_m;
        if d < margin.static_m || dist.is_nan() {
            return Some(Collision {
                time_s: rel,
                clearance_m: d,
                with_person: None,
                position_m: p,
            });
        }
    }
    None
}

/// Where every candidate plan from `head` fails [`first_collision`] at its first sample: the
/// start pose itself (the heading that check gives the start) is in collision.
fn start_collision(
    params: &StPlannerParams,
    head: &BoundaryState,
    start_heading: DVec2,
    people: &[(u64, MovingDisc)],
    field: &dyn DistanceField,
) -> Option<Collision> {
    let speed = head.velocity_mps.length();
    let heading = if speed >= params.heading_speed_eps_mps {
        head.velocity_mps / speed
    } else if start_heading.length() > 0.5 {
        start_heading.normalize()
    } else {
        DVec2::X
    };
    // Inside the static margin but not deeper than the escape floor, a plan may still lead out
    // (see [`first_collision_directed`]); only deeper is every plan doomed.
    let mut margins = Margins::of(params);
    margins.static_m = margins.static_m.min(ESCAPE_MIN_CLEARANCE_M);
    collision_at(
        &FootprintModel::new(params),
        margins,
        head.position_m,
        heading,
        0.0,
        params.replan.collision_horizon_s >= 0.0,
        people,
        field,
    )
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

/// Seconds from `earlier` to `later`, exact for any pair of stamps (`Time`'s own subtraction
/// overflows in i64 for stamps far apart, e.g. a corrupt stamp against a sane one).
pub fn secs_between(later: Time, earlier: Time) -> f64 {
    (i128::from(later.nanos) - i128::from(earlier.nanos)) as f64 * 1e-9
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
        let mut status = PlannerStatus {
            source: PlanSource::Unchanged,
            replan_reason: None,
            success: false,
            failure: None,
            warm_started: false,
            iterations: 0,
            evaluations: 0,
            solver_stop: None,
            terms: CostTerms::default(),
            cost: f64::NAN,
            weights: state.weights,
            weights_received: state.weights_received,
            goal_reached: false,
            front_end_reached_goal: None,
            front_end_error: None,
            consecutive_failures: state.consecutive_failures,
            dropped_people: 0,
            rejected_inputs: 0,
            recovering: false,
        };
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
            let dt = secs_between(now, input.people_stamp);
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
            let rel = secs_between(now, plan.trajectory.start_time);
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
            && (secs_between(now, last) >= params.replan.period_s || now < last)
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
                .eval_rel(secs_between(now, plan.trajectory.start_time));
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
            let Some(guess) = Self::cold_guess(params, &input, head, &goal, &mut status) else {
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

    /// Watches for a stall (standing with a forward plan) and, once it has lasted
    /// `replan.stall_timeout_s`, backs out; `Some` is this cycle's output then.
    #[allow(clippy::too_many_arguments)]
    fn stall_recovery(
        params: &StPlannerParams,
        state: &mut PlannerState,
        status: &mut PlannerStatus,
        robot: &RobotState,
        people: &[(u64, MovingDisc)],
        input: &PlannerInput<'_>,
        goal: Goal,
    ) -> Option<PlannerOutput> {
        let r = &params.replan;
        let here = robot.pose.position();
        // A forward plan that still has somewhere to go: standing at the end of a plan to a
        // stand-in for an unreachable goal is not a stall.
        let forward_plan = state.plan.as_ref().is_some_and(|p| {
            let end = p.trajectory.eval_rel(p.trajectory.duration_s()).position_m;
            !p.braking && !p.reverse && (end - here).length() > r.stall_distance_m
        });
        // Held by failed replans (braking, or a back-out that could not move), for any reason
        // but the way ending here.
        let blocked = state.last_failure.is_some()
            && !matches!(state.last_failure, Some(FailureReason::Unreachable));
        let timeout_s = if forward_plan {
            r.stall_timeout_s
        } else if blocked {
            r.blocked_timeout_s
        } else {
            0.0
        };
        if timeout_s <= 0.0 {
            state.stall = None;
            return None;
        }
        let now = input.now;
        match state.stall {
            Some((since, at)) if (here - at).length() <= r.stall_distance_m && now >= since => {
                if secs_between(now, since) < timeout_s {
                    return None;
                }
            }
            _ => {
                state.stall = Some((now, here));
                return None;
            }
        }
        // Stalled: whatever happens now, the next stall is timed afresh.
        state.stall = Some((now, here));
        let trajectory = back_out(params, robot, people, input, &goal)?;
        status.replan_reason = Some(ReplanReason::Stalled);
        status.success = true;
        state.last_replan = Some(now);
        state.total_replans += 1;
        let tail = BoundaryState {
            position_m: goal.position_m,
            velocity_mps: goal.end_velocity(),
            acceleration_mps2: DVec2::ZERO,
        };
        Self::adopt_back_out(state, status, trajectory, goal, tail);
        status.consecutive_failures = 0;
        Some(Self::output(state, status.clone()))
    }

    /// Makes a back-out arc the plan; the forward attempts after it count afresh toward
    /// another one.
    fn adopt_back_out(
        state: &mut PlannerState,
        status: &mut PlannerStatus,
        trajectory: PolyTrajectory,
        goal: Goal,
        tail: BoundaryState,
    ) {
        status.source = PlanSource::Optimised;
        status.recovering = true;
        state.consecutive_failures = 0;
        state.plan = Some(Plan {
            trajectory,
            goal,
            tail,
            waypoints: Vec::new(),
            durations: Vec::new(),
            braking: false,
            reverse: true,
        });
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
            let rel = secs_between(now, plan.trajectory.start_time).max(0.0);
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

    fn cold_guess(
        params: &StPlannerParams,
        input: &PlannerInput<'_>,
        head: BoundaryState,
        goal: &Goal,
        status: &mut PlannerStatus,
    ) -> Option<ColdGuess> {
        let start = head.position_m;
        let mut points = vec![start, goal.position_m];
        let mut reachable = None;
        if let Some(grid) = input.costmap {
            match front_end::plan_path(params, grid, start, goal.position_m) {
                Ok(path) => {
                    status.front_end_reached_goal =
                        Some(path.reached_goal || path.exits_toward_goal);
                    let mut pts = path.points;
                    if let Some(&end) = pts.last() {
                        if path.reached_goal || path.exits_toward_goal {
                            if (end - goal.position_m).length() > 1e-9 {
                                pts.push(goal.position_m);
                            }
                        } else if let Some(cut) = pull_back(&pts, params.footprint.front_m) {
                            // A* plans the flat output (rear axle) with a half-width margin;
                            // stopping there would leave the front overhang in the obstacle.
                            pts = cut;
                            reachable = pts.last().copied();
                        } else {
                            // Nowhere to go: the caller brakes rather than drive into the obstacle.
                            return None;
                        }
                    }
                    if pts.len() >= 2 {
                        points = pts;
                    }
                }
                Err(e) => status.front_end_error = Some(e),
            }
        }
        let v_end = if reachable.is_some() {
            0.0
        } else {
            goal.speed_mps
        };
        Some(ColdGuess {
            points,
            v_start: head.velocity_mps.length(),
            v_end,
            reachable,
        })
    }
}

/// A failed plan whose collision with a person comes this soon, with the clearance already
/// negative, is a person pressed against the robot rather than one in its way ahead, s.
const PRESSED_WITHIN_S: f64 = 0.2;

/// The back-out arc for a robot stopped where no forward plan is collision-free: among arcs
/// of `replan.recovery_distance_m` (or half that) at a few curvatures up to 90 % of the
/// steering limit, the collision-free one (static obstacles to its end, people over the
/// check horizon) after which the robot points most nearly at the way on: the front end's
/// path 1.5 m ahead (the goal itself without a costmap). `None` when every arc collides.
fn back_out(
    params: &StPlannerParams,
    robot: &RobotState,
    people: &[(u64, MovingDisc)],
    input: &PlannerInput<'_>,
    goal: &Goal,
) -> Option<PolyTrajectory> {
    let start = robot.pose;
    let here = start.position();
    let mut toward = goal.position_m;
    if let Some(grid) = input.costmap
        && let Ok(path) = front_end::plan_path(params, grid, here, goal.position_m)
        && path.points.len() >= 2
    {
        let len = front_end::polyline_length(&path.points);
        toward = front_end::point_at(&path.points, len.min(1.5));
    }
    let r = &params.replan;
    let k_max = 0.9 * params.max_curvature_per_m();
    let heading = start.heading();
    let fp = FootprintModel::new(params);
    let mut best: Option<(f64, PolyTrajectory)> = None;
    for length in [r.recovery_distance_m, 0.5 * r.recovery_distance_m] {
        for c in [0.0, 0.5, -0.5, 1.0, -1.0] {
            let curvature = c * k_max;
            let end = recovery::back_out_pose(start, curvature, length);
            let to = toward - end.position();
            let err = if to.length() > 1e-6 {
                swan_common::geometry::wrap_angle(to.y.atan2(to.x) - end.yaw_rad).abs()
            } else {
                0.0
            };
            // A shorter arc only where it points clearly better (it leaves less room).
            let score = err
                + if length < r.recovery_distance_m {
                    0.1
                } else {
                    0.0
                };
            if best.as_ref().is_some_and(|(b, _)| *b <= score) {
                continue;
            }
            if !backs_out_clear(params, &fp, input.field, start, curvature, length) {
                continue;
            }
            let tr = recovery::back_out_trajectory(
                start,
                curvature,
                length,
                r.recovery_speed_mps,
                input.now,
            );
            if reverse_clear_of_people(params, &fp, &tr, 0.0, heading, people) {
                best = Some((score, tr));
            }
        }
    }
    best.map(|(_, tr)| tr)
}

/// Static clearance of the footprint's covering circles at `pose`, metres.
fn static_clearance(fp: &FootprintModel, field: &dyn DistanceField, pose: Pose2) -> f64 {
    static_clearance_at(fp, field, pose.position(), pose.heading())
}

/// Whether backing along the arc keeps clear of static obstacles. The covering circles reach a
/// few centimetres beyond the body, so a robot stopped close to a jamb may already be "in
/// collision" by the planner's check (exactly where it gets stuck): backing out is then
/// allowed as long as it never gets closer than where it starts and ends farther away.
fn backs_out_clear(
    params: &StPlannerParams,
    fp: &FootprintModel,
    field: &dyn DistanceField,
    start: Pose2,
    curvature: f64,
    length: f64,
) -> bool {
    let c0 = static_clearance(fp, field, start);
    let floor = c0.min(params.replan.collision_margin_m) - GRID_RIPPLE_M;
    let steps = ((length / 0.02).ceil() as usize).max(1);
    let mut c = c0;
    for k in 1..=steps {
        let pose = recovery::back_out_pose(start, curvature, length * k as f64 / steps as f64);
        c = static_clearance(fp, field, pose);
        if c.is_nan() || c < floor - 1e-9 {
            return false;
        }
    }
    c >= params.replan.collision_margin_m || c > c0 + 0.02
}

/// Whether backing along `trajectory` from its time `from_s` (over the collision horizon)
/// keeps clear of the people: clear of everyone by `people_collision_margin_m`, except that a
/// person already closer than that at the start (pressed against the robot, which in a
/// doorway neither can pass) must only never get closer and end farther away, the way
/// [`backs_out_clear`] treats a jamb the robot stands against. `heading` is the body's heading
/// at `from_s`; backwards, it stays opposite to the velocity.
fn reverse_clear_of_people(
    params: &StPlannerParams,
    fp: &FootprintModel,
    trajectory: &PolyTrajectory,
    from_s: f64,
    heading: DVec2,
    people: &[(u64, MovingDisc)],
) -> bool {
    let margin = params.replan.people_collision_margin_m;
    let end = trajectory
        .duration_s()
        .min(from_s + params.replan.collision_horizon_s.max(0.0));
    let start_heading = if heading.length() > 0.5 {
        heading.normalize()
    } else {
        DVec2::X
    };
    let start = trajectory.eval_rel(from_s).position_m;
    let start_clearance: Vec<f64> = people
        .iter()
        .map(|(_, q)| {
            fp.person_distance(start, start_heading, q.at(0.0), q.radius_m)
                .0
        })
        .collect();
    let mut last = start_clearance.clone();
    let mut steps = 0;
    for (t, position, heading) in body_samples(params, trajectory, from_s, end, heading, true, 1) {
        steps += 1;
        for (i, (_, q)) in people.iter().enumerate() {
            let d = fp
                .person_distance(position, heading, q.at(t - from_s), q.radius_m)
                .0;
            if d.is_nan() || d < start_clearance[i].min(margin) - 1e-9 {
                return false;
            }
            last[i] = d;
        }
    }
    start_clearance
        .iter()
        .zip(&last)
        .all(|(&d0, &d)| d0 >= margin || d > d0 + 0.02 || steps == 0)
}

/// Whether the plan in force collides from its time `rel` on: a forward plan by
/// [`first_collision_directed`]; a back-out arc against the people by
/// [`reverse_clear_of_people`] (its static side was checked when it was made).
fn plan_collides(
    params: &StPlannerParams,
    plan: &Plan,
    rel: f64,
    robot_heading: DVec2,
    people: &[(u64, MovingDisc)],
    field: &dyn DistanceField,
) -> bool {
    if plan.reverse {
        let fp = FootprintModel::new(params);
        return !reverse_clear_of_people(params, &fp, &plan.trajectory, rel, robot_heading, people);
    }
    first_collision_directed(
        params,
        &plan.trajectory,
        rel,
        params.replan.collision_horizon_s,
        robot_heading,
        people,
        plan_field(plan, field),
        false,
    )
    .is_some()
}

/// The static field a plan is re-checked against: a back-out arc was checked against it when
/// made (it may start inside the covering circles' margin, see [`backs_out_clear`], which the
/// plain check would flag every cycle), so only people are re-checked; the tracker's safety
/// stop watches the rear scan while it reverses.
fn plan_field<'a>(plan: &Plan, field: &'a dyn DistanceField) -> &'a dyn DistanceField {
    if plan.reverse { &NoObstacles } else { field }
}

/// A field without obstacles: the people-only part of a collision check.
struct NoObstacles;

impl DistanceField for NoObstacles {
    fn distance_and_gradient(&self, _: DVec2) -> (f64, DVec2) {
        (f64::INFINITY, DVec2::ZERO)
    }
}

/// The first time the trajectory's direction of travel flips by more than 90 degrees between
/// samples 0.05 s apart (ignoring speeds below 5 cm/s, where stopping wobbles), if any.
pub fn first_reversal(trajectory: &PolyTrajectory, params: &StPlannerParams) -> Option<f64> {
    let dt = params.replan.collision_check_dt_s.max(1e-3);
    let end = trajectory.duration_s();
    let steps = ((end / dt).ceil().max(0.0) as usize).min(100_000);
    let mut last: Option<DVec2> = None;
    for k in 0..=steps {
        let t = (k as f64 * dt).min(end);
        let v = trajectory.eval_rel(t).velocity_mps;
        if v.length() < 0.05 {
            continue;
        }
        if let Some(prev) = last
            && prev.dot(v) < 0.0
        {
            return Some(t);
        }
        last = Some(v);
    }
    None
}

/// A guess that turns forward toward a goal behind the robot: a half circle of `radius` to the
/// goal's side, then straight to the goal.
fn forward_turn(start: DVec2, heading: DVec2, goal: DVec2, radius: f64) -> Vec<DVec2> {
    let h = heading.normalize_or(DVec2::X);
    let side = if h.perp_dot(goal - start) < 0.0 {
        -1.0
    } else {
        1.0
    };
    let n = h.perp() * side;
    vec![
        start,
        start + h * radius + n * radius,
        start + n * 2.0 * radius,
        goal,
    ]
}

/// The front end's path and speeds for a cold start.
struct ColdGuess {
    points: Vec<DVec2>,
    v_start: f64,
    v_end: f64,
    /// Set when the goal is unreachable: the stand-in end point.
    reachable: Option<DVec2>,
}

/// The polyline shortened by `by_m` at its end, if enough of it remains to move at all.
fn pull_back(points: &[DVec2], by_m: f64) -> Option<Vec<DVec2>> {
    let len = front_end::polyline_length(points);
    let keep = len - by_m.max(0.0);
    if keep < 0.1 {
        return None;
    }
    let mut out = vec![points[0]];
    let mut acc = 0.0;
    for w in points.windows(2) {
        let l = (w[1] - w[0]).length();
        if acc + l >= keep {
            out.push(w[0] + (w[1] - w[0]) * ((keep - acc) / l.max(1e-12)));
            return Some(out);
        }
        acc += l;
        out.push(w[1]);
    }
    Some(out)
}

/// Left and right detours of a path around the point where its optimised trajectory hit a
/// person: the initial guess that passed through the person is a saddle of the objective (by
/// symmetry the gradient has no sideways component), so the optimiser needs a guess on one side.
fn detours(points: &[DVec2], at: DVec2, offset_m: f64) -> [Vec<DVec2>; 2] {
    // Insert the detour vertex at the projection of `at` onto the nearest segment.
    let mut best = (f64::INFINITY, 0usize, at, DVec2::X);
    for (i, w) in points.windows(2).enumerate() {
        let d = w[1] - w[0];
        let l2 = d.length_squared();
        let s = if l2 > 0.0 {
            ((at - w[0]).dot(d) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let proj = w[0] + d * s;
        let dist = (proj - at).length();
        if dist < best.0 {
            best = (dist, i, proj, d.normalize_or(DVec2::X));
        }
    }
    let (_, seg, proj, dir) = best;
    let normal = dir.perp();
    [1.0, -1.0].map(|side| {
        let mut out = points[..=seg].to_vec();
        out.push(proj + normal * side * offset_m);
        out.extend_from_slice(&points[seg + 1..]);
        out
    })
}

/// The previous plan's waypoints and durations with the elapsed time cut off the front.
fn shift_plan(params: &StPlannerParams, plan: &Plan, now: Time) -> Option<(Vec<DVec2>, Vec<f64>)> {
    let elapsed = secs_between(now, plan.trajectory.start_time);
    if !elapsed.is_finite() || elapsed < 0.0 || plan.durations.is_empty() {
        return None;
    }
    let min_first = 2.0 * params.min_piece_duration_s;
    let mut t_end = 0.0;
    for (i, &d) in plan.durations.iter().enumerate() {
        t_end += d;
        if t_end - elapsed > min_first {
            let mut durations = vec![t_end - elapsed];
            durations.extend_from_slice(&plan.durations[i + 1..]);
            let waypoints = plan.waypoints[i.min(plan.waypoints.len())..].to_vec();
            return Some((waypoints, durations));
        }
    }
    None
}
