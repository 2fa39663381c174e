//! The `traj_tracker` node's behaviour, message-free: which trajectory, odometry, scans and
//! people it takes between cycles (the newest; an empty trajectory is a stop; a bad odometry
//! reading brakes the cycle it arrived in), how the two lidars' points are merged and whether
//! they cover the stop zones, and what it counts. The DDS binary and the in-process stack
//! drive this one object; each converts its inputs at its own edge.
//!
//! Lidars: each cycle the obstacle set is the union of the lidars whose last scan is younger
//! than `lidar_timeout_s`, stamped with the oldest of them. It is handed to the core only if
//! those lidars cover the stop zone ahead, and flagged with whether they cover the zone behind
//! too ([`crate::coverage`], judged from each lidar's mount and field of view). The core needs
//! the zone behind only while the reference or the command reverses, and brakes
//! (`RearUncovered`) rather than reverse without it.

use serde::{Deserialize, Serialize};
use swan_common::params::{NodeParams, Violation, check_range};
use swan_common::{
    Counters, DVec2, OdometryReading, PeopleStamped, Person, PolyTrajectory, Pose2, Scan, Throttle,
    Time, Transforms,
};

use crate::coverage::{self, Coverage};
use crate::{
    Intervention, Mode, ObstaclePoints, Odometry, PeopleInput, Rejection, TrackerInput,
    TrackerOutput, TrackerState, TrajTrackerParams, update,
};

/// The `traj_tracker` node's params: exactly its section of `params/traj_tracker.yaml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrajTrackerNodeParams {
    /// Frame of the odometry pose; trajectories must be given in it too.
    pub odom_frame: String,
    /// The robot's base frame (odometry child frame; the obstacle points' frame).
    pub base_frame: String,
    /// A lidar whose last scan is older than this (ROS time) is left out of the merged
    /// obstacle set, s. At most `tracker.safety.scan_timeout_s`.
    pub lidar_timeout_s: f64,
    /// Body radius of a person whose `/people` entry has no `radius_m` tag, m.
    pub default_person_radius_m: f64,
    /// Shortest interval between two warnings of the same kind, s.
    pub log_interval_s: f64,
    /// Wall-clock interval of the summary line (counters, cycle times), s; 0 disables it.
    pub stats_interval_s: f64,
    /// Everything the tracker core takes (rate, model, limits, MPC, reference, safety).
    pub tracker: TrajTrackerParams,
}

impl Default for TrajTrackerNodeParams {
    fn default() -> Self {
        Self {
            odom_frame: "odom".into(),
            base_frame: "base_link".into(),
            lidar_timeout_s: 0.3,
            default_person_radius_m: 0.3,
            log_interval_s: 2.0,
            stats_interval_s: 10.0,
            tracker: TrajTrackerParams::default(),
        }
    }
}

impl NodeParams for TrajTrackerNodeParams {
    fn validate(&self) -> Result<(), Violation> {
        for (key, frame) in [
            ("odom_frame", &self.odom_frame),
            ("base_frame", &self.base_frame),
        ] {
            if frame.is_empty() {
                return Err(Violation::new(key, "\"\"", "a frame name"));
            }
        }
        self.tracker.validate().map_err(|v| Violation {
            key: format!("tracker.{}", v.key),
            ..v
        })?;
        check_range(
            "lidar_timeout_s",
            self.lidar_timeout_s,
            1e-3,
            self.tracker.safety.scan_timeout_s,
        )?;
        check_range(
            "default_person_radius_m",
            self.default_person_radius_m,
            0.01,
            2.0,
        )?;
        check_range("log_interval_s", self.log_interval_s, 0.0, 3600.0)?;
        check_range("stats_interval_s", self.stats_interval_s, 0.0, 86_400.0)?;
        Ok(())
    }
}

/// The lidars the node reads: index 0 is `scan_front`, 1 `scan_rear`.
pub const LIDARS: usize = 2;

/// The last scan of one lidar, in `base_link`.
#[derive(Debug, Clone, Default)]
struct Lidar {
    stamp: Option<Time>,
    points: Vec<DVec2>,
    coverage: Coverage,
}

/// One cycle: the core's output and the reference pose it tracks (for
/// `/traj_tracker/reference`).
#[derive(Debug, Clone)]
pub struct TrackerCycle {
    pub output: TrackerOutput,
    pub reference: Option<Pose2>,
}

/// The node's state between cycles.
#[derive(Debug)]
pub struct TrajTrackerNode {
    p: TrajTrackerNodeParams,
    state: TrackerState,
    zone_ahead: Vec<DVec2>,
    zone_behind: Vec<DVec2>,
    lidars: [Lidar; LIDARS],
    merged: ObstaclePoints,
    scans_new: bool,
    /// The newest trajectory since the last cycle (an empty one: a stop request).
    trajectory: Option<PolyTrajectory>,
    stop_requested: bool,
    /// The newest valid odometry since the last cycle, or the stamp of a later bad one.
    odom: Option<Odometry>,
    odom_bad: Option<Time>,
    people: Option<(Time, Vec<Person>)>,
    people_new: bool,
    counters: Counters,
    throttle: Throttle,
    last_mode: Mode,
    cycles: u64,
}

impl TrajTrackerNode {
    pub fn new(p: TrajTrackerNodeParams) -> Self {
        Self {
            zone_ahead: coverage::zone_samples(&p.tracker, true),
            zone_behind: coverage::zone_samples(&p.tracker, false),
            state: TrackerState::new(),
            lidars: Default::default(),
            merged: ObstaclePoints::default(),
            scans_new: false,
            trajectory: None,
            stop_requested: false,
            odom: None,
            odom_bad: None,
            people: None,
            people_new: false,
            counters: Counters::default(),
            throttle: Throttle::new(p.log_interval_s),
            last_mode: Mode::Idle,
            cycles: 0,
            p,
        }
    }

    pub fn params(&self) -> &TrajTrackerNodeParams {
        &self.p
    }

    /// What arrived and was refused at this node's edge, by kind.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// The core's counters (interventions, rejections, solves).
    pub fn core_counters(&self) -> &crate::Counters {
        &self.state.counters
    }

    pub fn cycles(&self) -> u64 {
        self.cycles
    }

    fn warn(&mut self, now: Time, kind: &'static str, detail: impl FnOnce() -> String) {
        self.counters.bump(kind);
        let n = self.counters.get(kind);
        self.throttle
            .warn(now, kind, || format!("{}; {n} so far", detail()));
    }

    /// An input of `kind` refused at the edge (undecodable, or not convertible).
    pub fn reject(&mut self, now: Time, kind: &'static str, why: impl std::fmt::Display) {
        self.warn(now, kind, || format!("dropped an input ({kind}): {why}"));
    }

    /// A trajectory in `frame_id`: the newest of a cycle wins; an empty one asks to stop.
    pub fn on_trajectory(&mut self, now: Time, frame_id: &str, t: PolyTrajectory) {
        if frame_id != self.p.odom_frame {
            let want = self.p.odom_frame.clone();
            return self.warn(now, "trajectories_wrong_frame", || {
                format!("ignored a trajectory in frame `{frame_id}` (expected `{want}`)")
            });
        }
        if t.pieces.is_empty() {
            self.stop_requested = true;
            self.trajectory = None;
        } else {
            self.stop_requested = false;
            self.trajectory = Some(t);
        }
    }

    /// Odometry (`odom_frame` to `base_frame`); the last reading of a cycle decides, and one in
    /// other frames brakes the cycle like a malformed one.
    pub fn on_odom(&mut self, now: Time, o: &OdometryReading) {
        if o.frame_id != self.p.odom_frame || o.child_frame_id != self.p.base_frame {
            let (want_parent, want_child) = (self.p.odom_frame.clone(), self.p.base_frame.clone());
            self.warn(now, "odom_wrong_frame", || {
                format!(
                    "odometry from `{}` to `{}` (expected `{want_parent}` to `{want_child}`) rejected",
                    o.frame_id, o.child_frame_id
                )
            });
            self.odom_bad = Some(o.stamp);
            return;
        }
        self.odom = Some(Odometry {
            stamp: o.stamp,
            pose: o.pose,
            speed_mps: o.velocity_mps.x,
            yaw_rate_radps: o.yaw_rate_radps,
        });
        self.odom_bad = None;
    }

    /// An odometry message that could not be read (stamped `stamp`, 0 if unknown): the core
    /// brakes this cycle (`OdometryInvalid`) instead of steering on the last good pose until
    /// it goes stale.
    pub fn reject_odom(&mut self, now: Time, stamp: Time, why: impl std::fmt::Display) {
        self.warn(now, "odom_malformed", || {
            format!("rejected odometry: {why}")
        });
        self.odom_bad = Some(if stamp.nanos == 0 { now } else { stamp });
    }

    /// A scan of lidar `lidar` (0 front, 1 rear), placed in `base_frame` through tf.
    pub fn on_scan(&mut self, now: Time, lidar: usize, scan: &Scan, tf: &dyn Transforms) {
        if lidar >= LIDARS {
            return self.reject(now, "scans_malformed", format!("unknown lidar {lidar}"));
        }
        let mount = match tf.lookup(&self.p.base_frame, &scan.frame_id, scan.stamp) {
            Ok(m) => m,
            Err(e) => {
                let base = self.p.base_frame.clone();
                return self.warn(now, "scans_without_transform", || {
                    format!(
                        "ignored a scan in `{}`: no transform to `{base}` ({e})",
                        scan.frame_id
                    )
                });
            }
        };
        let l = &mut self.lidars[lidar];
        l.coverage = Coverage {
            ahead: coverage::covers(scan, &mount, &self.zone_ahead),
            behind: coverage::covers(scan, &mount, &self.zone_behind),
        };
        l.points.clear();
        l.points
            .extend(scan.points().map(|(_, q)| mount.transform_point(q)));
        l.stamp = Some(scan.stamp);
        self.scans_new = true;
    }

    /// People in the odometry frame, for the people speed limit; `dropped` of the message
    /// were left out at the edge (NaN or infinity).
    pub fn on_people(&mut self, now: Time, msg: &PeopleStamped, dropped: usize) {
        if msg.frame_id != self.p.odom_frame {
            let want = self.p.odom_frame.clone();
            let frame = msg.frame_id.clone();
            return self.warn(now, "people_wrong_frame", || {
                format!("ignored /people in frame `{frame}` (expected `{want}`)")
            });
        }
        if dropped > 0 {
            self.counters.add("people_dropped", dropped as u64);
            self.throttle.warn(now, "people_dropped", || {
                format!("dropped {dropped} people holding NaN or infinity")
            });
        }
        // A clock that disagrees with the tracker's (an unstamped or replayed message) must
        // not switch the limit off: such people count from their arrival.
        let s = &self.p.tracker.safety;
        let age = now.secs_since(msg.stamp);
        let stamp = if (-s.max_future_stamp_s..=s.people_timeout_s).contains(&age) {
            msg.stamp
        } else {
            self.warn(now, "people_restamped", || {
                format!("/people stamp is {age:.2} s from now: using its arrival time")
            });
            now
        };
        self.people = Some((stamp, msg.people.clone()));
        self.people_new = true;
    }

    /// ROS time jumped back: the lidars' points are forgotten (the core drops the rest itself).
    pub fn on_time_jump(&mut self) {
        for l in self.lidars.iter_mut() {
            *l = Lidar::default();
        }
    }

    /// The merged obstacle set of the fresh lidars, if they cover the zone ahead.
    fn obstacles(&mut self, now: Time) -> bool {
        if !self.scans_new {
            return false;
        }
        self.scans_new = false;
        let timeout = self.p.lidar_timeout_s;
        let fresh: Vec<usize> = (0..LIDARS)
            .filter(|&i| {
                self.lidars[i]
                    .stamp
                    .is_some_and(|s| now.secs_since(s) <= timeout)
            })
            .collect();
        let covered = Coverage::union(fresh.iter().map(|&i| self.lidars[i].coverage));
        if !covered.ahead {
            let (n, limit) = (fresh.len(), self.p.tracker.safety.scan_timeout_s);
            self.warn(now, "uncovered_cycles", || {
                format!(
                    "no fresh lidar covers the zone ahead ({n} of {LIDARS} fresh): the robot stops when the last covering scan is {limit} s old"
                )
            });
            return false;
        }
        // The zone behind is the core's to demand (only while reversing).
        self.merged.covers_behind = covered.behind;
        self.merged.stamp = fresh
            .iter()
            .filter_map(|&i| self.lidars[i].stamp)
            .min()
            .unwrap_or(now);
        self.merged.points_m.clear();
        for &i in &fresh {
            self.merged
                .points_m
                .extend_from_slice(&self.lidars[i].points);
        }
        true
    }

    /// One cycle at ROS time `now` (the node's `tracker.rate_hz`).
    pub fn cycle(&mut self, now: Time) -> TrackerCycle {
        if self.stop_requested {
            self.stop_requested = false;
            self.counters.bump("stop_requests");
            if self.state.has_trajectory() {
                log::info!("empty trajectory: stopping");
            }
            self.state.clear_trajectory();
        }
        // The last message of the cycle decides: a bad one is never outweighed by an older good one.
        let odom = match self.odom_bad.take() {
            Some(stamp) => {
                self.odom = None;
                Some(Odometry {
                    stamp,
                    pose: Pose2::new(f64::NAN, f64::NAN, f64::NAN),
                    speed_mps: f64::NAN,
                    yaw_rate_radps: f64::NAN,
                })
            }
            None => self.odom.take(),
        };
        let with_obstacles = self.obstacles(now);
        let people = if std::mem::take(&mut self.people_new) {
            self.people.as_ref().map(|(stamp, people)| PeopleInput {
                stamp: *stamp,
                people,
            })
        } else {
            None
        };
        let input = TrackerInput {
            now,
            odom,
            trajectory: self.trajectory.take(),
            obstacles: with_obstacles.then_some(&self.merged),
            people,
        };
        let output = update(&self.p.tracker, &mut self.state, input);
        self.cycles += 1;
        for i in &output.interventions {
            let key = intervention_key(i);
            match i {
                Intervention::RearUncovered {
                    reference_speed_mps,
                    command_speed_mps,
                } => self.throttle.warn(now, key, || {
                    format!(
                        "reversing asked (reference {reference_speed_mps:?} m/s, command {command_speed_mps:.2} m/s) but no fresh lidar covers the zone behind: braking instead of reversing blind"
                    )
                }),
                _ => self
                    .throttle
                    .warn(now, key, || format!("intervention: {i:?}")),
            }
        }
        for r in &output.rejections {
            let n = self.state.counters.rejected_odometry;
            self.throttle.warn(now, rejection_key(r), || {
                format!("input rejected: {r:?} ({n} odometry rejected so far)")
            });
        }
        if output.mode != self.last_mode {
            log::info!("mode {:?} -> {:?}", self.last_mode, output.mode);
            self.last_mode = output.mode;
        }
        let reference = output
            .debug
            .reference
            .as_ref()
            .map(|r| Pose2::new(r.position_m.x, r.position_m.y, r.yaw_rad));
        TrackerCycle { output, reference }
    }
}

fn intervention_key(i: &Intervention) -> &'static str {
    match i {
        Intervention::Obstacle { .. } => "obstacle",
        Intervention::ObstacleHold { .. } => "obstacle_hold",
        Intervention::OdometryMissing => "odometry_missing",
        Intervention::OdometryStale { .. } => "odometry_stale",
        Intervention::OdometryInvalid => "odometry_invalid",
        Intervention::TrajectoryStale { .. } => "trajectory_stale",
        Intervention::ObstaclesStale { .. } => "obstacles_stale",
        Intervention::SolverFailed { .. } => "solver_failed",
        Intervention::ClockJump { .. } => "clock_jump",
        Intervention::NonFiniteCommand => "non_finite_command",
        Intervention::RearUncovered { .. } => "rear_uncovered",
    }
}

fn rejection_key(r: &Rejection) -> &'static str {
    match r {
        Rejection::OdometryNonFinite => "rejected_odometry_non_finite",
        Rejection::OdometryOutOfRange { .. } => "rejected_odometry_range",
        Rejection::OdometryOutOfOrder { .. } => "rejected_odometry_order",
        Rejection::FutureStamp { .. } => "rejected_future_stamp",
        Rejection::Trajectory { .. } => "rejected_trajectory",
        Rejection::ObstaclesNonFinite { .. } => "rejected_obstacles",
        Rejection::PeopleNonFinite { .. } => "rejected_people",
    }
}

#[cfg(test)]
mod tests;
