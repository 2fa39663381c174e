//! `st_planner`: the spatial-temporal trajectory planner over DDS.
//!
//! A thin adapter around `swan_st_planner::Planner::update`: it converts `/local_costmap`
//! (nav_msgs/OccupancyGrid, into a signed distance field), `/people` (people_msgs/People),
//! `/odom`, `/st_planner/weights` and the goal (`/goal_pose`, or a local goal taken along the
//! global path on `/plan`) at the edge, runs the core at `rate_hz` of ROS time, and publishes
//! `/st_planner/trajectory` (swan_msgs/PolyTrajectory, odom frame), `/st_planner/path`
//! (nav_msgs/Path sampled from it, for rviz) and `/st_planner/status`.
//!
//! Weights: until valid weights arrive, and whenever none arrived for `weights_timeout_s`, the
//! core plans with `planner.default_weights` and the status says so. Stale or missing odometry,
//! costmap or people stop the robot (a braking trajectory, or an empty one without odometry)
//! until they are fresh again. Bad messages are counted and logged (rate-limited), never fatal.
//!
//! `st_planner --ros-args --params-file params/st_planner.yaml -p use_sim_time:=true`

use anyhow::bail;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};
use swan_common::params::{NodeParams, Violation, check_range};
use swan_common::{DVec2, GridMap, Person, PlannerWeights, PolyTrajectory, Pose2, Time};
use swan_local_maps::distance::SignedDistanceField;
use swan_msgs::geometry_msgs::PoseStamped;
use swan_msgs::nav_msgs::{OccupancyGrid, Odometry, Path};
use swan_msgs::people_msgs::People;
use swan_msgs::swan_msgs::{
    PlannerStatus as StatusMsg, PlannerWeights as WeightsMsg, PolyTrajectory as TrajectoryMsg,
};
use swan_ros::convert;
use swan_ros::rematch::{Rematch, renew};
use swan_ros::weights::WeightsTracker;
use swan_ros::{Qos, RecvError, Subscription, TfListener};
use swan_st_planner::planner::{
    Goal, PlanSource, PlannerInput, PlannerOutput, PlannerStatus, RobotState, braking_trajectory,
    secs_between,
};
use swan_st_planner::{Planner, PlannerState, StPlannerParams};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct StPlannerNodeParams {
    /// Planning cycles per second of ROS time (the scan rate, so a predicted collision is
    /// noticed on fresh perception), Hz.
    rate_hz: f64,
    /// The planning frame: odometry, costmap and trajectories are in it; people, goals and
    /// paths in other frames are transformed into it through tf.
    odom_frame: String,
    /// Without valid weights for this long (ROS time) the planner falls back to
    /// `planner.default_weights` until weights arrive again, s.
    weights_timeout_s: f64,
    /// When the policy's weights writer is discovered again after DDS had forgotten it (a
    /// link lost for longer than the 50 s lease), make the weights subscription anew, which
    /// rustdds otherwise does not match to it again (docs/performance.md, "Two computers").
    renew_after_rediscovery: bool,
    /// Odometry older than this (ROS time since it arrived) is stale: the robot is stopped, s.
    odom_timeout_s: f64,
    /// A costmap older than this is stale: the robot brakes, s.
    costmap_timeout_s: f64,
    /// People older than this are stale: the robot brakes (when `require_people`), s.
    people_timeout_s: f64,
    /// Whether `/people` must be fresh to plan (false: plan without people when none come).
    require_people: bool,
    /// Body radius of a person whose message has no `radius_m` tag, m.
    default_person_radius_m: f64,
    /// Distance the field reads far from every obstacle (and outside the costmap), m.
    distance_field_far_m: f64,
    /// How far along `/plan` ahead of the robot the local goal is taken, m. Within this
    /// distance of the path's end the goal is the end itself (stop there).
    plan_lookahead_m: f64,
    /// Spacing in time of the poses of `/st_planner/path`, s.
    path_sample_dt_s: f64,
    /// A status goes out at least this often even when nothing is replanned, s (ROS time).
    status_period_s: f64,
    /// Length of the tf history kept for goal, path and people transforms, s.
    tf_history_s: f64,
    /// The planner core: thresholds, scales, default weights, solver, front end, replanning.
    planner: StPlannerParams,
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

// ---------------------------------------------------------------------------------------------
// The global path and its local goal.

#[derive(Debug, Clone)]
struct PathFollower {
    frame_id: String,
    points: Vec<DVec2>,
    /// Arc length at each point.
    cum_m: Vec<f64>,
    /// How far along the path the robot has come (never decreases).
    progress_m: Option<f64>,
    /// The goal handed out last (kept while the new one is within `goal_change_m`).
    held: Option<(DVec2, Goal)>,
}

impl PathFollower {
    /// `None` for an empty path (which cancels navigation).
    fn new(frame_id: String, points: Vec<DVec2>) -> Option<Self> {
        let mut pts: Vec<DVec2> = Vec::with_capacity(points.len());
        for p in points {
            if pts.last().is_none_or(|q: &DVec2| (*q - p).length() > 1e-6) {
                pts.push(p);
            }
        }
        if pts.is_empty() {
            return None;
        }
        let mut cum = Vec::with_capacity(pts.len());
        let mut s = 0.0;
        for (i, p) in pts.iter().enumerate() {
            if i > 0 {
                s += (*p - pts[i - 1]).length();
            }
            cum.push(s);
        }
        Some(Self {
            frame_id,
            points: pts,
            cum_m: cum,
            progress_m: None,
            held: None,
        })
    }

    fn length_m(&self) -> f64 {
        self.cum_m.last().copied().unwrap_or(0.0)
    }

    fn point_at(&self, s: f64) -> DVec2 {
        let s = s.clamp(0.0, self.length_m());
        let i = self
            .cum_m
            .partition_point(|&c| c <= s)
            .clamp(1, self.points.len().max(2) - 1);
        if self.points.len() == 1 {
            return self.points[0];
        }
        let (a, b) = (self.points[i - 1], self.points[i]);
        let span = self.cum_m[i] - self.cum_m[i - 1];
        let f = if span > 0.0 {
            (s - self.cum_m[i - 1]) / span
        } else {
            0.0
        };
        a + (b - a) * f.clamp(0.0, 1.0)
    }

    /// Projects `robot` (path frame) onto the path: the first time over all of it, later
    /// forward from the progress so far, at most `window_m` ahead.
    fn advance(&mut self, robot: DVec2, window_m: f64) -> f64 {
        let (from, to) = match self.progress_m {
            Some(p) => (p, p + window_m),
            None => (0.0, f64::INFINITY),
        };
        let mut best = (f64::INFINITY, self.progress_m.unwrap_or(0.0));
        for i in 1..self.points.len() {
            if self.cum_m[i] < from || self.cum_m[i - 1] > to {
                continue;
            }
            let (a, b) = (self.points[i - 1], self.points[i]);
            let ab = b - a;
            let f = ((robot - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
            let d = (a + ab * f - robot).length();
            let s = (self.cum_m[i - 1] + f * ab.length()).max(from);
            if d < best.0 - 1e-9 {
                best = (d, s);
            }
        }
        let s = best.1.max(self.progress_m.unwrap_or(0.0));
        self.progress_m = Some(s);
        s
    }

    /// The local goal (path frame) for a robot at `robot` (path frame): `lookahead_m` ahead of
    /// its projection, passed at `speed_mps` along the path; the path's end (a stop) when that
    /// is closer. A new goal within `hold_m` of the last one keeps the last one, so the
    /// core is not replanned for every centimetre the goal slides.
    fn local_goal(&mut self, robot: DVec2, lookahead_m: f64, speed_mps: f64, hold_m: f64) -> Goal {
        let s = self.advance(robot, lookahead_m);
        let len = self.length_m();
        let goal = if s + lookahead_m >= len - 1e-9 {
            Goal::stop_at(*self.points.last().unwrap_or(&DVec2::ZERO))
        } else {
            let at = s + lookahead_m;
            let p = self.point_at(at);
            let q = self.point_at((at + 0.5).min(len));
            let dir = q - p;
            Goal {
                position_m: p,
                heading_rad: (dir.length() > 1e-6).then(|| dir.y.atan2(dir.x)),
                speed_mps: if dir.length() > 1e-6 { speed_mps } else { 0.0 },
            }
        };
        if let Some((pos, held)) = self.held
            && (pos - goal.position_m).length() <= hold_m
            && (held.speed_mps > 0.0) == (goal.speed_mps > 0.0)
        {
            return held;
        }
        self.held = Some((goal.position_m, goal));
        goal
    }
}

/// A goal expressed in `frame` (transformed into the planning frame each cycle).
#[derive(Debug, Clone)]
enum Target {
    Pose { frame_id: String, position_m: DVec2 },
    Path(PathFollower),
}

// ---------------------------------------------------------------------------------------------
// Rate-limited logging and counters.

/// One log line per `period` per key, with the number of lines held back.
#[derive(Debug, Default)]
struct Throttle {
    last: BTreeMap<&'static str, (Instant, u64)>,
}

impl Throttle {
    const PERIOD: Duration = Duration::from_secs(5);

    fn warn(&mut self, key: &'static str, msg: impl FnOnce() -> String) {
        let now = Instant::now();
        match self.last.get_mut(key) {
            Some((at, held)) if now.duration_since(*at) < Self::PERIOD => *held += 1,
            Some((at, held)) => {
                log::warn!(
                    "{} ({} more like it in the last {:.0} s)",
                    msg(),
                    held,
                    now.duration_since(*at).as_secs_f64()
                );
                *at = now;
                *held = 0;
            }
            None => {
                log::warn!("{}", msg());
                self.last.insert(key, (now, 0));
            }
        }
    }
}

/// Inputs rejected since start, by kind (reported in every status message).
#[derive(Debug, Default)]
struct Counters {
    counts: BTreeMap<&'static str, u64>,
}

impl Counters {
    fn bump(&mut self, key: &'static str) {
        *self.counts.entry(key).or_default() += 1;
    }

    fn get(&self, key: &str) -> u64 {
        self.counts.get(key).copied().unwrap_or(0)
    }

    fn describe(&self) -> String {
        let parts: Vec<String> = self
            .counts
            .iter()
            .filter(|(_, n)| **n > 0)
            .map(|(k, n)| format!("{k}={n}"))
            .collect();
        if parts.is_empty() {
            String::new()
        } else {
            format!(" rejected({})", parts.join(" "))
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The node's state between cycles, free of DDS (the cycle is testable with a TfTree).

trait Transforms {
    fn lookup(&self, target: &str, source: &str, t: Time) -> Result<Pose2, swan_common::TfError>;
}

impl Transforms for TfListener {
    fn lookup(&self, target: &str, source: &str, t: Time) -> Result<Pose2, swan_common::TfError> {
        TfListener::lookup(self, target, source, t)
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Hold {
    NoOdom,
    NoCostmap,
    NoPeople,
    GoalUnavailable,
    Cancelled,
}

impl Hold {
    fn describe(&self) -> &'static str {
        match self {
            Hold::NoOdom => "holding:odom_missing_or_stale",
            Hold::NoCostmap => "holding:costmap_missing_or_stale",
            Hold::NoPeople => "holding:people_missing_or_stale",
            Hold::GoalUnavailable => "holding:goal_not_transformable",
            Hold::Cancelled => "holding:path_cancelled",
        }
    }
}

struct Odom {
    robot: RobotState,
    rx: Time,
}

struct NodeState {
    p: StPlannerNodeParams,
    planner: PlannerState,
    weights: WeightsTracker,
    /// Weights to hand the core on the next cycle.
    pending_weights: Option<PlannerWeights>,
    odom: Option<Odom>,
    field: SignedDistanceField,
    costmap: Option<(GridMap<i8>, Time)>,
    people: Option<(Vec<Person>, Time, Time)>,
    target: Option<Target>,
    target_new: bool,
    /// Set when the node published something the core did not make: the core starts afresh.
    needs_reset: bool,
    hold: Option<Hold>,
    published_any: bool,
    last_status: Option<Time>,
    counters: Counters,
    throttle: Throttle,
}

/// What one cycle wants published.
struct CycleOutput {
    trajectory: Option<PolyTrajectory>,
    status: Option<StatusMsg>,
}

fn rotate(v: DVec2, angle_rad: f64) -> DVec2 {
    let (s, c) = angle_rad.sin_cos();
    DVec2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

impl NodeState {
    fn new(p: StPlannerNodeParams) -> Self {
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
            costmap: None,
            people: None,
            target: None,
            target_new: false,
            needs_reset: false,
            hold: None,
            published_any: false,
            last_status: None,
            counters: Counters::default(),
            throttle: Throttle::default(),
            p,
        }
    }

    fn malformed(&mut self, topic: &'static str, e: &RecvError) {
        self.counters.bump(topic);
        self.throttle.warn(topic, || {
            format!("dropped a malformed sample on {topic}: {e}")
        });
    }

    fn on_odom(&mut self, now: Time, m: &Odometry) {
        match convert::odometry_from_msg(m) {
            Ok(o) if o.frame_id == self.p.odom_frame => {
                self.odom = Some(Odom {
                    robot: RobotState {
                        pose: o.pose,
                        velocity_mps: rotate(o.velocity_mps, o.pose.yaw_rad),
                        acceleration_mps2: DVec2::ZERO,
                    },
                    rx: now,
                });
            }
            Ok(o) => {
                self.counters.bump("odom");
                let want = self.p.odom_frame.clone();
                self.throttle.warn("odom", || {
                    format!(
                        "ignored /odom in frame `{}` (the planning frame is `{want}`)",
                        o.frame_id
                    )
                });
            }
            Err(e) => {
                self.counters.bump("odom");
                self.throttle.warn("odom", || format!("ignored /odom: {e}"));
            }
        }
    }

    fn on_costmap(&mut self, now: Time, m: &OccupancyGrid) {
        match convert::grid_from_msg(m) {
            Ok((_, g)) if g.frame_id == self.p.odom_frame => self.costmap = Some((g, now)),
            Ok((_, g)) => {
                self.counters.bump("costmap");
                let want = self.p.odom_frame.clone();
                self.throttle.warn("costmap", || {
                    format!(
                        "ignored /local_costmap in frame `{}` (must be `{want}`)",
                        g.frame_id
                    )
                });
            }
            Err(e) => {
                self.counters.bump("costmap");
                self.throttle
                    .warn("costmap", || format!("ignored /local_costmap: {e}"));
            }
        }
    }

    fn on_people(&mut self, now: Time, m: &People, tf: &dyn Transforms) {
        let (stamp, frame, mut people, dropped) =
            convert::people_from_msg(m, self.p.default_person_radius_m);
        for _ in 0..dropped {
            self.counters.bump("person");
        }
        if dropped > 0 {
            self.throttle.warn("person", || {
                format!("dropped {dropped} people holding NaN or infinity")
            });
        }
        if frame != self.p.odom_frame {
            match tf.lookup(&self.p.odom_frame, &frame, now) {
                Ok(t) => {
                    for person in &mut people {
                        person.position_m = t.transform_point(person.position_m);
                        person.velocity_mps = rotate(person.velocity_mps, t.yaw_rad);
                    }
                }
                Err(e) => {
                    self.counters.bump("people");
                    self.throttle
                        .warn("people", || format!("ignored /people: {e}"));
                    return;
                }
            }
        }
        // People are moved at constant velocity from their stamp; a stamp far from now (a
        // clock mix-up) would fling them away, so then the arrival time stands in for it.
        let age = secs_between(now, stamp);
        let stamp = if (-0.2..=self.p.people_timeout_s).contains(&age) {
            stamp
        } else {
            self.counters.bump("people_stamp");
            self.throttle.warn("people_stamp", || {
                format!("/people stamp is {age:.2} s from now: using its arrival time")
            });
            now
        };
        self.people = Some((people, stamp, now));
    }

    fn on_goal(&mut self, m: &PoseStamped) {
        match convert::pose_stamped_from_msg(m) {
            Ok((_, frame_id, pose)) if !frame_id.is_empty() => {
                log::info!(
                    "new goal ({:.2}, {:.2}) in `{frame_id}`",
                    pose.x_m,
                    pose.y_m
                );
                self.target = Some(Target::Pose {
                    frame_id,
                    position_m: pose.position(),
                });
                self.target_new = true;
            }
            Ok(_) => {
                self.counters.bump("goal");
                self.throttle
                    .warn("goal", || "ignored /goal_pose without a frame_id".into());
            }
            Err(e) => {
                self.counters.bump("goal");
                self.throttle
                    .warn("goal", || format!("ignored /goal_pose: {e}"));
            }
        }
    }

    fn on_plan(&mut self, m: &Path) {
        let frame = if m.header.frame_id.is_empty() {
            m.poses
                .first()
                .map(|p| p.header.frame_id.clone())
                .unwrap_or_default()
        } else {
            m.header.frame_id.clone()
        };
        let pts: Vec<DVec2> = m
            .poses
            .iter()
            .map(|p| DVec2::new(p.pose.position.x, p.pose.position.y))
            .collect();
        if pts.iter().any(|p| !p.is_finite()) || (frame.is_empty() && !pts.is_empty()) {
            self.counters.bump("plan");
            self.throttle.warn("plan", || {
                "ignored a /plan with NaN points or no frame_id".into()
            });
            return;
        }
        match PathFollower::new(frame, pts) {
            Some(f) => {
                log::info!(
                    "new path: {} poses, {:.1} m, in `{}`",
                    f.points.len(),
                    f.length_m(),
                    f.frame_id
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

    fn on_weights(&mut self, now: Time, m: &WeightsMsg) {
        match self.weights.on_message(now, convert::weights_from_msg(m)) {
            Ok(Some(w)) => self.pending_weights = Some(w),
            Ok(None) => {}
            Err(e) => {
                self.counters.bump("weights");
                self.throttle
                    .warn("weights", || format!("ignored weights: {e}"));
            }
        }
    }

    fn on_time_jump(&mut self, now: Time) {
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
            f.progress_m = None;
            f.held = None;
        }
    }

    fn fresh(rx: Time, now: Time, timeout_s: f64) -> bool {
        let age = secs_between(now, rx);
        (0.0..=timeout_s).contains(&age)
    }

    /// The goal in the planning frame: `Ok(None)` without a target.
    fn goal(
        &mut self,
        now: Time,
        robot: &RobotState,
        tf: &dyn Transforms,
    ) -> Result<Option<Goal>, String> {
        let odom = self.p.odom_frame.clone();
        let lookahead = self.p.plan_lookahead_m;
        let speed = self.p.planner.v_th_mps;
        let hold = self.p.planner.replan.goal_change_m;
        match &mut self.target {
            None => Ok(None),
            Some(Target::Pose {
                frame_id,
                position_m,
            }) => {
                let t = if *frame_id == odom {
                    Pose2::IDENTITY
                } else {
                    tf.lookup(&odom, frame_id, now).map_err(|e| e.to_string())?
                };
                Ok(Some(Goal::stop_at(t.transform_point(*position_m))))
            }
            Some(Target::Path(f)) => {
                let (to_odom, to_path) = if f.frame_id == odom {
                    (Pose2::IDENTITY, Pose2::IDENTITY)
                } else {
                    let t = tf
                        .lookup(&odom, &f.frame_id, now)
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
                    heading_rad: g
                        .heading_rad
                        .map(|h| swan_common::wrap_angle(h + to_odom.yaw_rad)),
                    speed_mps: g.speed_mps,
                }))
            }
        }
    }

    fn status_msg(
        &self,
        now: Time,
        out: &PlannerStatus,
        solve_time_s: f64,
        extra: &str,
    ) -> StatusMsg {
        let mut status = out.clone();
        status.weights_received = self.weights.using_received();
        let mut message = status.message();
        message += " ";
        message += &self.weights.describe(now);
        let w = status.weights.to_array().map(|v| format!("{v:.3}"));
        message += &format!(" w=[{}]", w.join(","));
        message += extra;
        message += &self.counters.describe();
        StatusMsg {
            header: convert::header(now, &self.p.odom_frame),
            success: status.success,
            replan_reason: convert::replan_reason_code(status.replan_reason),
            message,
            iterations: u32::try_from(status.iterations).unwrap_or(u32::MAX),
            solve_time_s,
            j_control: status.terms.jerk,
            j_time: status.terms.time_s,
            j_feasibility: status.terms.feasibility,
            j_yaw_rate: status.terms.yaw_rate,
            j_static: status.terms.static_obstacle,
            j_dynamic: status.terms.dynamic_obstacle,
            total: status.cost,
        }
    }

    /// A status for a cycle in which the core did not run.
    fn idle_status(&self) -> PlannerStatus {
        PlannerStatus {
            source: PlanSource::None,
            replan_reason: None,
            success: false,
            failure: None,
            warm_started: false,
            iterations: 0,
            evaluations: 0,
            solver_stop: None,
            terms: Default::default(),
            cost: f64::NAN,
            weights: self.planner.weights(),
            weights_received: false,
            goal_reached: false,
            front_end_reached_goal: None,
            front_end_error: None,
            consecutive_failures: 0,
            dropped_people: 0,
            rejected_inputs: 0,
            recovering: false,
        }
    }

    fn due_status(&self, now: Time) -> bool {
        self.last_status.is_none_or(|t| {
            let age = secs_between(now, t);
            !(0.0..self.p.status_period_s).contains(&age)
        })
    }

    /// One planning cycle at ROS time `now`.
    fn cycle(&mut self, now: Time, tf: &dyn Transforms) -> CycleOutput {
        if let Some(w) = self.weights.check_timeout(now) {
            self.pending_weights = Some(w);
        }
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
        let mut hold = if !odom_ok {
            Some(Hold::NoOdom)
        } else if !costmap_ok {
            Some(Hold::NoCostmap)
        } else if !people_ok {
            Some(Hold::NoPeople)
        } else if self.target.is_none() && self.target_new {
            Some(Hold::Cancelled)
        } else {
            None
        };
        let mut goal = None;
        if hold.is_none()
            && let Some(o) = &self.odom
        {
            let robot = o.robot;
            match self.goal(now, &robot, tf) {
                Ok(g) => goal = g,
                Err(e) => {
                    self.counters.bump("goal_tf");
                    self.throttle.warn("goal_tf", || {
                        format!("cannot express the goal in `{}`: {e}", self.p.odom_frame)
                    });
                    // An old goal may stand in for a while; a new one that cannot be placed must not.
                    if self.target_new {
                        hold = Some(Hold::GoalUnavailable);
                    }
                }
            }
        }
        if let Some(h) = hold {
            if self.hold.as_ref() != Some(&h) {
                if h != Hold::Cancelled {
                    self.throttle.warn(h.describe(), || {
                        format!("stopping the robot: {}", h.describe())
                    });
                }
                self.counters.bump(match h {
                    Hold::NoOdom => "stale_odom",
                    Hold::NoCostmap => "stale_costmap",
                    Hold::NoPeople => "stale_people",
                    Hold::GoalUnavailable => "goal_unavailable",
                    Hold::Cancelled => "cancelled",
                });
            }
            let entering = self.hold.as_ref() != Some(&h);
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
            self.hold = Some(h.clone());
            self.needs_reset = true;
            let status = (entering || self.due_status(now) || trajectory.is_some()).then(|| {
                let mut s = self.idle_status();
                if trajectory.is_some() {
                    s.source = PlanSource::Braking;
                }
                self.status_msg(now, &s, 0.0, &format!(" {}", h.describe()))
            });
            if status.is_some() {
                self.last_status = Some(now);
            }
            return CycleOutput { trajectory, status };
        }
        self.hold = None;
        self.target_new = false;
        if self.needs_reset {
            self.planner = PlannerState::new(self.planner.weights());
            self.needs_reset = false;
        }
        let Some(odom) = &self.odom else {
            return CycleOutput {
                trajectory: None,
                status: None,
            };
        };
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
        let started = Instant::now();
        let out: PlannerOutput = Planner::update(&self.p.planner, &mut self.planner, input);
        let solve_time_s = started.elapsed().as_secs_f64();
        if out.status.consecutive_failures > 0 && out.status.failure.is_some() {
            let m = out.status.message();
            self.throttle
                .warn("replan_failed", || format!("replan failed: {m}"));
        }
        let publish = matches!(
            out.status.source,
            PlanSource::Optimised | PlanSource::Braking
        );
        let trajectory = if publish {
            out.trajectory.clone()
        } else {
            None
        };
        if trajectory.is_some() {
            self.published_any = true;
        }
        let status = (out.status.replan_reason.is_some() || self.due_status(now))
            .then(|| self.status_msg(now, &out.status, solve_time_s, ""));
        if status.is_some() {
            self.last_status = Some(now);
        }
        CycleOutput { trajectory, status }
    }

    /// Rebuilds the distance field from the newest costmap.
    fn refresh_field(&mut self) {
        if let Some((g, _)) = &self.costmap {
            let threshold = self.p.planner.front_end.occupied_threshold.clamp(1, 100) as i8;
            self.field
                .recompute(g, threshold, self.p.distance_field_far_m);
        }
    }
}

/// Poses along the trajectory every `dt_s` (heading along the velocity), for rviz.
fn path_msg(stamp: Time, frame: &str, t: &PolyTrajectory, dt_s: f64, start_yaw: f64) -> Path {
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
        let pose = Pose2::new(st.position_m.x, st.position_m.y, yaw);
        poses.push(convert::pose_stamped_to_msg(
            t.start_time + ts,
            frame,
            &pose,
        ));
    }
    Path {
        header: convert::header(stamp, frame),
        poses,
    }
}

/// Takes every sample queued on `sub` (bounded, so a flood cannot stall the loop).
fn drain<M: swan_msgs::RosMessage>(
    sub: &Subscription<M>,
    state: &mut NodeState,
    topic: &'static str,
    mut f: impl FnMut(&mut NodeState, M),
) {
    for _ in 0..1000 {
        match sub.try_recv() {
            Ok(Some(r)) => f(state, r.msg),
            Ok(None) => break,
            Err(e) => state.malformed(topic, &e),
        }
    }
}

fn main() -> anyhow::Result<()> {
    let (ctx, p) = swan_ros::init::<StPlannerNodeParams>("st_planner")?;
    if let Some(extra) = ctx.program_args().first() {
        bail!("unexpected argument `{extra}` (settings are params: -p name:=value)");
    }
    ctx.run(|node| async move {
        let costmap =
            node.subscription::<OccupancyGrid>("local_costmap", Qos::reliable().with_depth(2))?;
        let people = node.subscription::<People>("people", Qos::reliable())?;
        // Best effort reads both best-effort and reliable odometry writers.
        let odom = node.subscription::<Odometry>("odom", Qos::sensor_data().with_depth(10))?;
        let weights_topic = "st_planner/weights";
        let mut weights = node.subscription::<WeightsMsg>(weights_topic, Qos::reliable())?;
        let mut rematch = Rematch::new(p.renew_after_rediscovery);
        // Goals and paths come latched (the simulator, a route planner) or volatile (rviz):
        // a latched reader gets the former's last sample, a volatile one the latter.
        let goals = [
            node.subscription::<PoseStamped>("goal_pose", Qos::latched())?,
            node.subscription::<PoseStamped>("goal_pose", Qos::reliable())?,
        ];
        let plans = [
            node.subscription::<Path>("plan", Qos::latched())?,
            node.subscription::<Path>("plan", Qos::reliable())?,
        ];
        let traj_pub = node.publisher::<TrajectoryMsg>("st_planner/trajectory", Qos::reliable())?;
        let path_pub = node.publisher::<Path>("st_planner/path", Qos::reliable())?;
        let status_pub = node.publisher::<StatusMsg>("st_planner/status", Qos::reliable())?;
        let tf = TfListener::new(&node, p.tf_history_s)?;
        let clock = node.clock().clone();
        let mut rate = clock.rate(p.rate_hz)?;
        let shutdown = node.shutdown().clone();
        let frame = p.odom_frame.clone();
        let dt = p.path_sample_dt_s;
        let mut st = NodeState::new(p);
        let mut last_goal_msgs: [Option<PoseStamped>; 2] = [None, None];
        let mut last_plan_msgs: [Option<Path>; 2] = [None, None];
        loop {
            let deadline = st.weights.deadline();
            let run = tokio::select! {
                _ = shutdown.wait() => break,
                tick = rate.tick() => {
                    if tick.jumped_back {
                        st.on_time_jump(tick.now);
                    }
                    true
                }
                r = weights.recv() => {
                    let now = clock.now();
                    match r {
                        Ok(r) => {
                            let before = st.planner.weights();
                            st.on_weights(now, &r.msg);
                            // New weights replan at once; repeated ones wait for the tick.
                            st.pending_weights.is_some_and(|w| w != before)
                        }
                        Err(e) => { st.malformed("weights_sample", &e); false }
                    }
                }
                _ = async {
                    match deadline {
                        Some(t) => { clock.sleep_until(t).await; }
                        None => std::future::pending::<()>().await,
                    }
                } => true,
            };
            if !run {
                continue;
            }
            let now = clock.now();
            drain(&odom, &mut st, "odom_sample", |s, m| s.on_odom(now, &m));
            let mut new_costmap = false;
            drain(&costmap, &mut st, "costmap_sample", |s, m| {
                let rejected = s.counters.get("costmap");
                s.on_costmap(now, &m);
                new_costmap |= s.counters.get("costmap") == rejected;
            });
            if new_costmap {
                st.refresh_field();
            }
            drain(&people, &mut st, "people_sample", |s, m| {
                s.on_people(now, &m, &tf)
            });
            drain(&weights, &mut st, "weights_sample", |s, m| {
                s.on_weights(now, &m)
            });
            // The same goal can come on both readers: only a different one is new.
            for (i, sub) in goals.iter().enumerate() {
                drain(sub, &mut st, "goal_sample", |s, m| {
                    if last_goal_msgs.iter().all(|g| g.as_ref() != Some(&m)) {
                        s.on_goal(&m);
                    }
                    last_goal_msgs[i] = Some(m);
                });
            }
            for (i, sub) in plans.iter().enumerate() {
                drain(sub, &mut st, "plan_sample", |s, m| {
                    if last_plan_msgs.iter().all(|g| g.as_ref() != Some(&m)) {
                        s.on_plan(&m);
                    }
                    last_plan_msgs[i] = Some(m);
                });
            }
            let out = st.cycle(now, &tf);
            if let Some(t) = &out.trajectory {
                traj_pub
                    .publish(convert::trajectory_to_msg(now, &frame, t))
                    .await?;
                let yaw = st.odom.as_ref().map_or(0.0, |o| o.robot.pose.yaw_rad);
                path_pub.publish(path_msg(now, &frame, t, dt, yaw)).await?;
            }
            if let Some(s) = out.status {
                status_pub.publish(s).await?;
            }
            if renew(
                &mut rematch,
                "the weights subscription",
                &mut weights,
                || node.subscription::<WeightsMsg>(weights_topic, Qos::reliable()),
            ) {
                st.weights.resubscribed();
            }
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use swan_common::TfTree;

    impl Transforms for TfTree {
        fn lookup(
            &self,
            target: &str,
            source: &str,
            t: Time,
        ) -> Result<Pose2, swan_common::TfError> {
            TfTree::lookup(self, target, source, t)
        }
    }

    fn t(s: f64) -> Time {
        Time::from_secs_f64(s)
    }

    #[test]
    fn local_goal_advances_along_the_path_and_stops_at_its_end() {
        let pts: Vec<DVec2> = (0..=200).map(|i| DVec2::new(i as f64 * 0.1, 0.0)).collect();
        let mut f = PathFollower::new("map".into(), pts).expect("test input");
        let g = f.local_goal(DVec2::new(0.0, 0.3), 7.0, 1.0, 0.2);
        assert!(
            (g.position_m - DVec2::new(7.0, 0.0)).length() < 1e-9,
            "{g:?}"
        );
        assert_eq!(g.heading_rad, Some(0.0));
        assert_eq!(g.speed_mps, 1.0);
        // A small step keeps the held goal; a larger one moves it.
        assert_eq!(f.local_goal(DVec2::new(0.1, 0.0), 7.0, 1.0, 0.2), g);
        let g2 = f.local_goal(DVec2::new(3.0, 0.0), 7.0, 1.0, 0.2);
        assert!((g2.position_m.x - 10.0).abs() < 1e-9);
        // Progress never goes back.
        let g3 = f.local_goal(DVec2::new(1.0, 0.0), 7.0, 1.0, 0.2);
        assert_eq!(g3, g2);
        // At most the lookahead is searched ahead per cycle (no jumps to a distant loop of the path).
        let g4 = f.local_goal(DVec2::new(14.0, 0.0), 7.0, 1.0, 0.2);
        assert!((g4.position_m.x - 17.0).abs() < 0.15, "{g4:?}");
        let end = f.local_goal(DVec2::new(14.0, 0.0), 7.0, 1.0, 0.2);
        assert_eq!(end, Goal::stop_at(DVec2::new(20.0, 0.0)));
    }

    fn odom_msg(x: f64, frame: &str) -> Odometry {
        convert::odometry_to_msg(
            t(0.0),
            frame,
            "base_link",
            &Pose2::new(x, 0.0, 0.0),
            0.0,
            0.0,
        )
    }

    #[test]
    fn a_cycle_plans_to_a_map_goal_and_holds_on_stale_odometry() {
        let p = StPlannerNodeParams {
            require_people: false,
            ..Default::default()
        };
        let mut st = NodeState::new(p);
        let mut tf = TfTree::new(10.0, 0.1);
        tf.insert("map", "odom", t(0.0), Pose2::new(1.0, 0.0, 0.0), true)
            .expect("test input");
        let grid = GridMap::new("odom", DVec2::new(-5.0, -5.0), 0.1, 200, 100, 0i8);
        st.on_odom(t(0.0), &odom_msg(0.0, "odom"));
        st.on_odom(t(0.0), &odom_msg(f64::NAN, "odom"));
        st.on_odom(t(0.0), &odom_msg(0.0, "map"));
        assert_eq!(st.counters.get("odom"), 2);
        st.costmap = Some((grid, t(0.0)));
        st.refresh_field();
        st.on_goal(&convert::pose_stamped_to_msg(
            t(0.0),
            "map",
            &Pose2::new(9.0, 0.0, 0.0),
        ));
        let out = st.cycle(t(0.0), &tf);
        let traj = out.trajectory.expect("a trajectory");
        let end = traj.eval_rel(traj.duration_s()).position_m;
        assert!(
            (end - DVec2::new(8.0, 0.0)).length() < 0.35,
            "ends at {end:?}"
        );
        let status = out.status.expect("test input");
        assert!(
            status.success && status.message.contains("default_weights"),
            "{}",
            status.message
        );
        assert_eq!(status.replan_reason, StatusMsg::NEW_GOAL);
        // Odometry goes stale: an empty trajectory (stop), once.
        let out = st.cycle(t(1.0), &tf);
        assert!(out.trajectory.is_some_and(|t| t.pieces.is_empty()));
        assert!(
            out.status
                .expect("test input")
                .message
                .contains("holding:odom")
        );
        assert!(st.cycle(t(1.1), &tf).trajectory.is_none());
    }
}
