//! The `st_planner` node's behaviour, message-free: what it keeps of its inputs, when it holds
//! the robot, where its goal comes from, which weights are in force, and when it reports.
//! The DDS binary, the in-process stack (evaluation, training) and the bag replay all drive
//! this one object; each converts its inputs at its own edge.
//!
//! Inputs: odometry, the local costmap (a signed distance field is made from it), people,
//! weights, a goal pose or a global path, and ROS time. Every [`StPlannerNode::cycle`] (the
//! node's `rate_hz`, and at once on new weights) hands the core [`Planner::update`] fresh
//! inputs, or holds the robot (a braking trajectory, or an empty one without odometry) while
//! odometry, the costmap or people are missing or stale, and says so in its status.

mod path;
mod weights;

pub use path::PathFollower;
pub use weights::{WeightsOrigin, WeightsTracker};

use serde::{Deserialize, Serialize};
use swan_common::params::{NodeParams, Violation, check_range};
use swan_common::{
    Counters, DVec2, GridMap, OdometryReading, PeopleStamped, PlannerWeights, PolyTrajectory,
    Pose2, Throttle, Time, Transforms, WeightsCommand, wrap_angle,
};
use swan_local_maps::distance::SignedDistanceField;

use crate::planner::{
    Goal, PlanSource, Planner, PlannerInput, PlannerOutput, PlannerState, PlannerStatus,
    RobotState, braking_trajectory,
};
use crate::{CostTerms, StPlannerParams};

/// The `st_planner` node's params: exactly its section of `params/st_planner.yaml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StPlannerNodeParams {
    /// Planning cycles per second of ROS time (the scan rate, so a predicted collision is
    /// noticed on fresh perception), Hz.
    pub rate_hz: f64,
    /// The planning frame: odometry, costmap and trajectories are in it; people, goals and
    /// paths in other frames are transformed into it through tf.
    pub odom_frame: String,
    /// Without weights for this long (ROS time) the planner falls back to
    /// `planner.default_weights` until weights arrive again, s.
    pub weights_timeout_s: f64,
    /// When the policy's weights writer is discovered again after DDS had forgotten it (a
    /// link lost for longer than the 50 s lease), make the weights subscription anew, which
    /// rustdds otherwise does not match to it again (docs/performance.md, "Two computers").
    pub renew_after_rediscovery: bool,
    /// Odometry older than this (ROS time since it arrived) is stale: the robot is stopped, s.
    pub odom_timeout_s: f64,
    /// A costmap older than this is stale: the robot brakes, s.
    pub costmap_timeout_s: f64,
    /// People older than this are stale: the robot brakes (when `require_people`), s.
    pub people_timeout_s: f64,
    /// Whether `/people` must be fresh to plan (false: plan without people when none come).
    pub require_people: bool,
    /// Body radius of a person whose message has no `radius_m` tag, m.
    pub default_person_radius_m: f64,
    /// Distance the field reads far from every obstacle (and outside the costmap), m.
    pub distance_field_far_m: f64,
    /// How far along `/plan` ahead of the robot the local goal is taken, m. Within this
    /// distance of the path's end the goal is the end itself (stop there).
    pub plan_lookahead_m: f64,
    /// Spacing in time of the poses of `/st_planner/path`, s.
    pub path_sample_dt_s: f64,
    /// A status goes out at least this often even when nothing is replanned, s (ROS time).
    pub status_period_s: f64,
    /// Length of the tf history kept for goal, path and people transforms, s.
    pub tf_history_s: f64,
    /// The planner core: thresholds, scales, default weights, solver, front end, replanning.
    pub planner: StPlannerParams,
}

impl Default for StPlannerNodeParams {
    fn default() -> Self {
        Self {
            rate_hz: 10.0,
            odom_frame: "odom".into(),
            weights_timeout_s: 2.0,
            renew_after_rediscovery: true,
            odom_timeout_s: 0.5,
            costmap_timeout_s: 1.0,
            people_timeout_s: 0.5,
            require_people: true,
            default_person_radius_m: 0.3,
            distance_field_far_m: 10.0,
            plan_lookahead_m: 7.0,
            path_sample_dt_s: 0.1,
            status_period_s: 1.0,
            tf_history_s: 10.0,
            planner: StPlannerParams::default(),
        }
    }
}

impl NodeParams for StPlannerNodeParams {
    fn validate(&self) -> Result<(), Violation> {
        check_range("rate_hz", self.rate_hz, 0.1, 1000.0)?;
        if self.odom_frame.is_empty() {
            return Err(Violation::new("odom_frame", "\"\"", "a frame name"));
        }
        check_range("weights_timeout_s", self.weights_timeout_s, 0.01, 3600.0)?;
        check_range("odom_timeout_s", self.odom_timeout_s, 0.01, 60.0)?;
        check_range("costmap_timeout_s", self.costmap_timeout_s, 0.01, 60.0)?;
        check_range("people_timeout_s", self.people_timeout_s, 0.01, 60.0)?;
        check_range(
            "default_person_radius_m",
            self.default_person_radius_m,
            0.01,
            2.0,
        )?;
        check_range(
            "distance_field_far_m",
            self.distance_field_far_m,
            0.5,
            1000.0,
        )?;
        check_range("plan_lookahead_m", self.plan_lookahead_m, 0.5, 100.0)?;
        check_range("path_sample_dt_s", self.path_sample_dt_s, 0.01, 5.0)?;
        check_range("status_period_s", self.status_period_s, 0.01, 3600.0)?;
        check_range("tf_history_s", self.tf_history_s, 0.5, 600.0)?;
        self.planner.validate().map_err(|v| Violation {
            key: format!("planner.{}", v.key),
            ..v
        })
    }
}

/// Why the node holds the robot instead of planning.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Hold {
    NoOdom,
    NoCostmap,
    NoPeople,
    GoalUnavailable,
    Cancelled,
}

impl Hold {
    pub fn as_str(self) -> &'static str {
        match self {
            Hold::NoOdom => "holding:odom_missing_or_stale",
            Hold::NoCostmap => "holding:costmap_missing_or_stale",
            Hold::NoPeople => "holding:people_missing_or_stale",
            Hold::GoalUnavailable => "holding:goal_not_transformable",
            Hold::Cancelled => "holding:path_cancelled",
        }
    }

    fn counter(self) -> &'static str {
        match self {
            Hold::NoOdom => "stale_odom",
            Hold::NoCostmap => "stale_costmap",
            Hold::NoPeople => "stale_people",
            Hold::GoalUnavailable => "goal_unavailable",
            Hold::Cancelled => "cancelled",
        }
    }
}

/// One status report (`/st_planner/status`), in domain terms.
#[derive(Debug, Clone, PartialEq)]
pub struct StatusReport {
    pub stamp: Time,
    /// What the core did (or an idle status while the node holds the robot).
    pub planner: PlannerStatus,
    /// Where the weights in force (`planner.weights`) came from.
    pub weights_origin: WeightsOrigin,
    pub hold: Option<Hold>,
    /// Wall time of the core's update, s: 0 unless a stopwatch was given
    /// ([`StPlannerNode::set_stopwatch`]; cores never read a clock).
    pub solve_time_s: f64,
    /// One human-readable line: the core's words, the weights', the hold and the counters.
    pub message: String,
}

impl StatusReport {
    pub fn success(&self) -> bool {
        self.planner.success
    }

    pub fn terms(&self) -> &CostTerms {
        &self.planner.terms
    }
}

/// What one cycle wants published, and what the core did.
#[derive(Debug, Clone, Default)]
pub struct CycleOutput {
    /// A new trajectory for `/st_planner/trajectory` (empty: stop).
    pub trajectory: Option<PolyTrajectory>,
    /// A status for `/st_planner/status`, when one is due.
    pub status: Option<StatusReport>,
    /// The core's status when it ran this cycle (`None` while holding).
    pub planned: Option<PlannerStatus>,
}

/// A goal expressed in its own frame (transformed into the planning frame each cycle).
#[derive(Debug, Clone)]
enum Target {
    Pose { frame_id: String, position_m: DVec2 },
    Path(PathFollower),
}

#[derive(Debug, Clone, Copy)]
struct Odom {
    robot: RobotState,
    rx: Time,
}

/// Monotonic seconds from the caller's clock, for the status's solve time.
pub type Stopwatch = Box<dyn Fn() -> f64 + Send + Sync>;

/// The node's state between cycles.
pub struct StPlannerNode {
    p: StPlannerNodeParams,
    planner: PlannerState,
    weights: WeightsTracker,
    /// Weights to hand the core on the next cycle.
    pending_weights: Option<PlannerWeights>,
    odom: Option<Odom>,
    field: SignedDistanceField,
    /// Set by a new costmap: the field is rebuilt before the next cycle plans on it.
    field_stale: bool,
    costmap: Option<(GridMap<i8>, Time)>,
    /// People in the planning frame, their stamp, and when they arrived.
    people: Option<(Vec<swan_common::Person>, Time, Time)>,
    target: Option<Target>,
    target_new: bool,
    /// Set when the node published something the core did not make: the core starts afresh.
    needs_reset: bool,
    hold: Option<Hold>,
    published_any: bool,
    last_status: Option<Time>,
    counters: Counters,
    throttle: Throttle,
    stopwatch: Option<Stopwatch>,
}

impl std::fmt::Debug for StPlannerNode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StPlannerNode")
            .field("hold", &self.hold)
            .field("weights", &self.weights.origin())
            .field("counters", &self.counters)
            .finish_non_exhaustive()
    }
}

/// Rate-limited warnings of one kind at most this often, s (ROS time).
const WARN_PERIOD_S: f64 = 5.0;

impl StPlannerNode {
    pub fn new(p: StPlannerNodeParams) -> Self {
        log::info!(
            "no weights received yet: planning with default_weights {:?} (w_time, w_feasibility, w_yaw_rate, w_static, w_dynamic)",
            p.planner.default_weights.to_array()
        );
        Self {
            planner: PlannerState::from_params(&p.planner),
            weights: WeightsTracker::new(p.weights_timeout_s, p.planner.default_weights),
            pending_weights: None,
            odom: None,
            field: SignedDistanceField::empty(p.distance_field_far_m),
            field_stale: false,
            costmap: None,
            people: None,
            target: None,
            target_new: false,
            needs_reset: false,
            hold: None,
            published_any: false,
            last_status: None,
            counters: Counters::default(),
            throttle: Throttle::new(WARN_PERIOD_S),
            stopwatch: None,
            p,
        }
    }

    pub fn params(&self) -> &StPlannerNodeParams {
        &self.p
    }

    /// Gives the node a clock to time the core's update with (the DDS binary's wall clock);
    /// without one the status reports a solve time of 0, so replayed outputs do not depend on
    /// the machine.
    pub fn set_stopwatch(&mut self, stopwatch: Stopwatch) {
        self.stopwatch = Some(stopwatch);
    }

    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    pub fn weights_origin(&self) -> &WeightsOrigin {
        self.weights.origin()
    }

    /// The weights the core plans with.
    pub fn weights_in_force(&self) -> PlannerWeights {
        self.pending_weights.unwrap_or(self.planner.weights())
    }

    /// When the received weights go stale (ROS time): a cycle is due then.
    pub fn weights_deadline(&self) -> Option<Time> {
        self.weights.deadline()
    }

    /// The current plan (what the tracker follows), if any.
    pub fn trajectory(&self) -> Option<&PolyTrajectory> {
        self.planner.trajectory()
    }

    /// The robot's pose from the last odometry.
    pub fn robot_pose(&self) -> Option<Pose2> {
        self.odom.as_ref().map(|o| o.robot.pose)
    }

    /// An input of `kind` refused at the edge (undecodable, or not convertible): counted and
    /// logged, rate-limited.
    pub fn reject(&mut self, now: Time, kind: &'static str, why: impl std::fmt::Display) {
        self.counters.bump(kind);
        self.throttle
            .warn(now, kind, || format!("ignored an input ({kind}): {why}"));
    }

    pub fn on_odom(&mut self, now: Time, o: &OdometryReading) {
        if !o.is_finite() {
            self.reject(now, "odom", "odometry holding NaN or infinity");
        } else if o.frame_id != self.p.odom_frame {
            let why = format!(
                "/odom in frame `{}` (the planning frame is `{}`)",
                o.frame_id, self.p.odom_frame
            );
            self.reject(now, "odom", why);
        } else {
            self.odom = Some(Odom {
                robot: RobotState {
                    pose: o.pose,
                    velocity_mps: o.velocity_in_frame_mps(),
                    acceleration_mps2: DVec2::ZERO,
                },
                rx: now,
            });
        }
    }

    pub fn on_costmap(&mut self, now: Time, grid: GridMap<i8>) {
        if grid.frame_id == self.p.odom_frame {
            self.costmap = Some((grid, now));
            self.field_stale = true;
        } else {
            let why = format!(
                "/local_costmap in frame `{}` (must be `{}`)",
                grid.frame_id, self.p.odom_frame
            );
            self.reject(now, "costmap", why);
        }
    }

    /// People as received; `dropped` of them were left out at the edge (NaN or infinity).
    pub fn on_people(
        &mut self,
        now: Time,
        msg: &PeopleStamped,
        dropped: usize,
        tf: &dyn Transforms,
    ) {
        if dropped > 0 {
            self.counters.add("person", dropped as u64);
            self.throttle.warn(now, "person", || {
                format!("dropped {dropped} people holding NaN or infinity")
            });
        }
        let people = if msg.frame_id == self.p.odom_frame {
            msg.people.clone()
        } else {
            match tf.lookup(&self.p.odom_frame, &msg.frame_id, now) {
                Ok(t) => msg.transformed(&self.p.odom_frame, &t).people,
                Err(e) => return self.reject(now, "people", e),
            }
        };
        // People are moved at constant velocity from their stamp; a stamp far from now (a
        // clock mix-up) would fling them away, so then the arrival time stands in for it.
        let age = now.secs_since(msg.stamp);
        let stamp = if (-0.2..=self.p.people_timeout_s).contains(&age) {
            msg.stamp
        } else {
            self.counters.bump("people_stamp");
            self.throttle.warn(now, "people_stamp", || {
                format!("/people stamp is {age:.2} s from now: using its arrival time")
            });
            now
        };
        self.people = Some((people, stamp, now));
    }

    /// A goal pose in `frame_id` (`/goal_pose`): the robot stops there.
    pub fn on_goal(&mut self, now: Time, frame_id: &str, pose: Pose2) {
        if frame_id.is_empty() {
            return self.reject(now, "goal", "a /goal_pose without a frame_id");
        }
        if !pose.is_finite() {
            return self.reject(now, "goal", "a /goal_pose holding NaN or infinity");
        }
        log::info!(
            "new goal ({:.2}, {:.2}) in `{frame_id}`",
            pose.x_m,
            pose.y_m
        );
        self.target = Some(Target::Pose {
            frame_id: frame_id.to_string(),
            position_m: pose.position(),
        });
        self.target_new = true;
    }

    /// A global path in `frame_id` (`/plan`): the goal is taken along it, `plan_lookahead_m`
    /// ahead of the robot. An empty path cancels navigation (the robot stops).
    pub fn on_plan(&mut self, now: Time, frame_id: &str, points: Vec<DVec2>) {
        if points.iter().any(|p| !p.is_finite()) || (frame_id.is_empty() && !points.is_empty()) {
            return self.reject(now, "plan", "a /plan with NaN points or no frame_id");
        }
        match PathFollower::new(frame_id.to_string(), points) {
            Some(f) => {
                log::info!(
                    "new path: {} poses, {:.1} m, in `{}`",
                    f.points().len(),
                    f.length_m(),
                    f.frame_id()
                );
                self.target = Some(Target::Path(f));
            }
            None => {
                log::info!("empty /plan: navigation cancelled, stopping");
                self.target = None;
            }
        }
        self.target_new = true;
    }

    /// Weights stamped `stamp`: whether they change the weights in force (then a cycle should
    /// run at once rather than at the next tick).
    pub fn on_weights(&mut self, now: Time, stamp: Time, command: &WeightsCommand) -> bool {
        match self.weights.on_message(now, stamp, command) {
            Ok(Some(w)) => {
                self.pending_weights = Some(w);
                w != self.planner.weights()
            }
            Ok(None) => false,
            Err(e) => {
                self.reject(now, "weights", e);
                false
            }
        }
    }

    /// The weights subscription was made anew (see [`WeightsTracker::resubscribed`]).
    pub fn resubscribed(&mut self) {
        self.weights.resubscribed();
    }

    /// ROS time jumped back (a bag looped, the simulation restarted): inputs and the plan are
    /// dropped, the path's progress forgotten.
    pub fn on_time_jump(&mut self, now: Time) {
        log::warn!(
            "ROS time jumped back to {:.3} s: dropping inputs and the plan",
            now.as_secs_f64()
        );
        self.odom = None;
        self.costmap = None;
        self.people = None;
        self.needs_reset = true;
        self.weights.time_jumped();
        let _ = self.weights.check_timeout(now);
        if let Some(Target::Path(f)) = &mut self.target {
            f.restart();
        }
    }

    fn fresh(rx: Time, now: Time, timeout_s: f64) -> bool {
        (0.0..=timeout_s).contains(&now.secs_since(rx))
    }

    /// The goal in the planning frame: `Ok(None)` without a target.
    fn goal(
        &mut self,
        now: Time,
        robot: &RobotState,
        tf: &dyn Transforms,
    ) -> Result<Option<Goal>, String> {
        let odom = &self.p.odom_frame;
        let lookahead = self.p.plan_lookahead_m;
        let speed = self.p.planner.v_th_mps;
        let hold = self.p.planner.replan.goal_change_m;
        match &mut self.target {
            None => Ok(None),
            Some(Target::Pose {
                frame_id,
                position_m,
            }) => {
                let t = if frame_id == odom {
                    Pose2::IDENTITY
                } else {
                    tf.lookup(odom, frame_id, now).map_err(|e| e.to_string())?
                };
                Ok(Some(Goal::stop_at(t.transform_point(*position_m))))
            }
            Some(Target::Path(f)) => {
                let (to_odom, to_path) = if f.frame_id() == odom {
                    (Pose2::IDENTITY, Pose2::IDENTITY)
                } else {
                    let t = tf
                        .lookup(odom, f.frame_id(), now)
                        .map_err(|e| e.to_string())?;
                    (t, t.inverse())
                };
                let g = f.local_goal(
                    to_path.transform_point(robot.pose.position()),
                    lookahead,
                    speed,
                    hold,
                );
                Ok(Some(Goal {
                    position_m: to_odom.transform_point(g.position_m),
                    heading_rad: g.heading_rad.map(|h| wrap_angle(h + to_odom.yaw_rad)),
                    speed_mps: g.speed_mps,
                }))
            }
        }
    }

    fn report(
        &mut self,
        now: Time,
        mut planner: PlannerStatus,
        hold: Option<Hold>,
        solve_time_s: f64,
    ) -> StatusReport {
        planner.weights_received = self.weights.origin().received();
        let mut message = planner.message();
        message += " ";
        message += &self.weights.describe(now);
        let w = planner.weights.to_array().map(|v| format!("{v:.3}"));
        message += &format!(" w=[{}]", w.join(","));
        if let Some(h) = hold {
            message += " ";
            message += h.as_str();
        }
        if self.counters.total() > 0 {
            message += &format!(" rejected({})", self.counters.describe());
        }
        self.last_status = Some(now);
        StatusReport {
            stamp: now,
            planner,
            weights_origin: self.weights.origin().clone(),
            hold,
            solve_time_s,
            message,
        }
    }

    /// A status for a cycle in which the core did not run.
    fn idle_status(&self) -> PlannerStatus {
        PlannerStatus::idle(PlanSource::None, self.planner.weights(), false)
    }

    fn due_status(&self, now: Time) -> bool {
        self.last_status
            .is_none_or(|t| !(0.0..self.p.status_period_s).contains(&now.secs_since(t)))
    }

    /// Why the robot must be held this cycle, if it must.
    fn hold_for(&self, now: Time) -> Option<Hold> {
        let odom_ok = self
            .odom
            .as_ref()
            .is_some_and(|o| Self::fresh(o.rx, now, self.p.odom_timeout_s));
        let costmap_ok = self
            .costmap
            .as_ref()
            .is_some_and(|c| Self::fresh(c.1, now, self.p.costmap_timeout_s));
        let people_ok = !self.p.require_people
            || self
                .people
                .as_ref()
                .is_some_and(|p| Self::fresh(p.2, now, self.p.people_timeout_s));
        if !odom_ok {
            Some(Hold::NoOdom)
        } else if !costmap_ok {
            Some(Hold::NoCostmap)
        } else if !people_ok {
            Some(Hold::NoPeople)
        } else if self.target.is_none() && self.target_new {
            Some(Hold::Cancelled)
        } else {
            None
        }
    }

    /// One planning cycle at ROS time `now`.
    pub fn cycle(&mut self, now: Time, tf: &dyn Transforms) -> CycleOutput {
        if let Some(w) = self.weights.check_timeout(now) {
            self.pending_weights = Some(w);
        }
        let mut hold = self.hold_for(now);
        let mut goal = None;
        if hold.is_none()
            && let Some(o) = self.odom
        {
            match self.goal(now, &o.robot, tf) {
                Ok(g) => goal = g,
                Err(e) => {
                    let frame = self.p.odom_frame.clone();
                    self.reject(
                        now,
                        "goal_tf",
                        format!("cannot express the goal in `{frame}`: {e}"),
                    );
                    // An old goal may stand in for a while; a new one that cannot be placed must not.
                    if self.target_new {
                        hold = Some(Hold::GoalUnavailable);
                    }
                }
            }
        }
        if let Some(h) = hold {
            return self.hold_cycle(now, h);
        }
        self.hold = None;
        self.target_new = false;
        if self.needs_reset {
            self.planner = PlannerState::new(self.planner.weights());
            self.needs_reset = false;
        }
        let Some(odom) = self.odom else {
            return CycleOutput::default();
        };
        if self.field_stale
            && let Some((g, _)) = &self.costmap
        {
            let threshold = self.p.planner.front_end.occupied_threshold.clamp(1, 100) as i8;
            self.field
                .recompute(g, threshold, self.p.distance_field_far_m);
            self.field_stale = false;
        }
        let no_people = Vec::new();
        let (people, people_stamp) = match &self.people {
            Some((p, stamp, rx)) if Self::fresh(*rx, now, self.p.people_timeout_s) => (p, *stamp),
            _ => (&no_people, now),
        };
        let input = PlannerInput {
            now,
            robot: odom.robot,
            goal,
            people,
            people_stamp,
            field: &self.field,
            costmap: self.costmap.as_ref().map(|c| &c.0),
            weights: self.pending_weights.take(),
        };
        let started = self.stopwatch.as_ref().map(|s| s());
        let out: PlannerOutput = Planner::update(&self.p.planner, &mut self.planner, input);
        let solve_time_s = match (started, &self.stopwatch) {
            (Some(t0), Some(s)) => s() - t0,
            _ => 0.0,
        };
        if out.status.consecutive_failures > 0 && out.status.failure.is_some() {
            let m = out.status.message();
            self.throttle
                .warn(now, "replan_failed", || format!("replan failed: {m}"));
        }
        let publish = matches!(
            out.status.source,
            PlanSource::Optimised | PlanSource::Braking
        );
        let trajectory = if publish { out.trajectory } else { None };
        if trajectory.is_some() {
            self.published_any = true;
        }
        let status = (out.status.replan_reason.is_some() || self.due_status(now))
            .then(|| self.report(now, out.status.clone(), None, solve_time_s));
        CycleOutput {
            trajectory,
            status,
            planned: Some(out.status),
        }
    }

    /// A cycle that holds the robot: on entering the hold, a braking trajectory (an empty one
    /// without odometry), once; a status on entering and then every status period.
    fn hold_cycle(&mut self, now: Time, h: Hold) -> CycleOutput {
        let entering = self.hold != Some(h);
        if entering {
            if h != Hold::Cancelled {
                self.throttle.warn(now, h.as_str(), || {
                    format!("stopping the robot: {}", h.as_str())
                });
            }
            self.counters.bump(h.counter());
        }
        let trajectory =
            (entering && self.published_any).then(|| match (&self.odom, h == Hold::NoOdom) {
                (Some(o), false) => {
                    braking_trajectory(&o.robot, self.p.planner.replan.brake_decel_mps2, now)
                }
                _ => PolyTrajectory {
                    start_time: now,
                    pieces: Vec::new(),
                },
            });
        if h == Hold::Cancelled {
            self.target_new = false;
        }
        self.hold = Some(h);
        self.needs_reset = true;
        let status = (entering || self.due_status(now) || trajectory.is_some()).then(|| {
            let mut s = self.idle_status();
            if trajectory.is_some() {
                s.source = PlanSource::Braking;
            }
            self.report(now, s, Some(h), 0.0)
        });
        CycleOutput {
            trajectory,
            status,
            planned: None,
        }
    }
}

/// Poses along a trajectory every `dt_s` (heading along the velocity, from `start_yaw` until it
/// moves), for `/st_planner/path` (rviz).
pub fn sample_poses(t: &PolyTrajectory, dt_s: f64, start_yaw: f64) -> Vec<(Time, Pose2)> {
    let mut poses = Vec::new();
    let end = t.duration_s();
    let n = ((end / dt_s).ceil() as usize).min(10_000);
    let mut yaw = start_yaw;
    for k in 0..=n {
        let ts = (k as f64 * dt_s).min(end);
        let st = t.eval_rel(ts);
        if st.velocity_mps.length() > 1e-3 {
            yaw = st.velocity_mps.y.atan2(st.velocity_mps.x);
        }
        poses.push((
            t.start_time + ts,
            Pose2::new(st.position_m.x, st.position_m.y, yaw),
        ));
    }
    poses
}

#[cfg(test)]
mod tests;
