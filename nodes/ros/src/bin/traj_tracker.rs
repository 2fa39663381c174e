//! `traj_tracker`: follows the planner's trajectory with the MPC of `swan_traj_tracker` and
//! stops for obstacles the two lidars see, independently of the plan.
//!
//! Subscribes `/st_planner/trajectory` (swan_msgs/PolyTrajectory, in the odometry frame; an
//! empty one means stop), `/odom`, `/scan_front`, `/scan_rear` (merged into `base_link` with
//! the mounts from `/tf_static`); publishes `/cmd_vel` (geometry_msgs/Twist: linear.x and the
//! yaw rate the steering gives) every cycle at `tracker.rate_hz` of ROS time, and the reference
//! point it tracks on `/traj_tracker/reference` (geometry_msgs/PoseStamped).
//!
//! Lidars: each cycle the obstacle set is the union of the lidars whose last scan is younger
//! than `lidar_timeout_s`, stamped with the oldest of them. It is handed to the core only if
//! those lidars cover the stop zone ahead, and flagged with whether they cover the zone behind
//! too (`swan_traj_tracker::coverage`, judged from each lidar's mount and field of view). The
//! core needs the zone behind only while the reference or the command reverses, and brakes
//! (`RearUncovered`) rather than reverse without it. So a dead rear lidar does not stop a
//! robot that drives forward, only its back-out; a dead front lidar leaves the core without
//! fresh obstacle points and it brakes after `tracker.safety.scan_timeout_s`.
//!
//! People: `/people` (people_msgs/People, in the odometry frame) feeds the core's people speed
//! limit (slow to `tracker.safety.people_max_speed_mps` while a tracked person is about to be
//! within `tracker.safety.people_slow_distance_m` of the footprint). Without people the
//! tracker drives as before; the stop zone on the scans does not depend on them.
//!
//! `traj_tracker --ros-args --params-file params/traj_tracker.yaml -p use_sim_time:=true`

use std::collections::HashMap;
use std::time::{Duration, Instant};

use anyhow::bail;
use serde::{Deserialize, Serialize};
use swan_common::params::{NodeParams, Violation, check_range};
use swan_common::{DVec2, Pose2, Time};
use swan_msgs::geometry_msgs::{PoseStamped, Twist};
use swan_msgs::nav_msgs::Odometry as OdometryMsg;
use swan_msgs::people_msgs::People;
use swan_msgs::sensor_msgs::LaserScan;
use swan_msgs::swan_msgs::PolyTrajectory as TrajectoryMsg;
use swan_ros::{Qos, TfListener, convert};
use swan_traj_tracker::coverage::{self, Coverage};
use swan_traj_tracker::{
    Intervention, Mode, ObstaclePoints, Odometry, PeopleInput, Rejection, TrackerInput,
    TrackerState, TrajTrackerParams, update,
};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct TrajTrackerNodeParams {
    /// Frame of the odometry pose; trajectories must be given in it too.
    odom_frame: String,
    /// The robot's base frame (odometry child frame; the obstacle points' frame).
    base_frame: String,
    /// A lidar whose last scan is older than this (ROS time) is left out of the merged
    /// obstacle set, s. At most `tracker.safety.scan_timeout_s`.
    lidar_timeout_s: f64,
    /// Body radius of a person whose `/people` entry has no `radius_m` tag, m.
    default_person_radius_m: f64,
    /// Shortest wall-clock interval between two warnings of the same kind, s.
    log_interval_s: f64,
    /// Wall-clock interval of the summary line (counters, cycle times), s; 0 disables it.
    stats_interval_s: f64,
    /// Everything the tracker core takes (rate, model, limits, MPC, reference, safety).
    tracker: TrajTrackerParams,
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

/// At most one message per key and interval; counts what it held back.
struct RateLimitedLog {
    interval: Duration,
    last: HashMap<&'static str, (Instant, u64)>,
}

impl RateLimitedLog {
    fn new(interval_s: f64) -> Self {
        Self {
            interval: Duration::from_secs_f64(interval_s),
            last: HashMap::new(),
        }
    }

    fn warn(&mut self, key: &'static str, msg: impl FnOnce() -> String) {
        let now = Instant::now();
        match self.last.get_mut(key) {
            Some((at, held)) if now.duration_since(*at) < self.interval => *held += 1,
            Some((at, held)) => {
                log::warn!("{} ({} more like it held back)", msg(), *held);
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

/// The last scan of one lidar, in `base_link`.
#[derive(Default)]
struct Lidar {
    stamp: Option<Time>,
    points: Vec<DVec2>,
    coverage: Coverage,
}

/// Cycle-time statistics for the summary line (microseconds).
#[derive(Default)]
struct Timings {
    update_us: Vec<u32>,
    cycle_us: Vec<u32>,
}

fn percentile(v: &mut [u32], q: f64) -> u32 {
    if v.is_empty() {
        return 0;
    }
    v.sort_unstable();
    v[((v.len() - 1) as f64 * q).round() as usize]
}

impl Timings {
    fn line(&mut self) -> String {
        let n = self.cycle_us.len();
        let s = format!(
            "{n} cycles: update p50 {} us p99 {} us max {} us; tick-to-publish p50 {} us p99 {} us",
            percentile(&mut self.update_us, 0.5),
            percentile(&mut self.update_us, 0.99),
            percentile(&mut self.update_us, 1.0),
            percentile(&mut self.cycle_us, 0.5),
            percentile(&mut self.cycle_us, 0.99),
        );
        self.update_us.clear();
        self.cycle_us.clear();
        s
    }
}

/// CPU time of this process (user + system, s) and its resident memory now and at peak (kB),
/// from `/proc/self` (Linux); `None` elsewhere.
fn process_usage() -> Option<(f64, u64, u64)> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let rest = stat.get(stat.rfind(')')? + 2..)?;
    let f: Vec<&str> = rest.split_whitespace().collect();
    // utime and stime, in clock ticks of USER_HZ (100 on Linux).
    let ticks = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let kb = |key: &str| {
        status
            .lines()
            .find(|l| l.starts_with(key))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse::<u64>().ok())
    };
    Some((ticks / 100.0, kb("VmRSS:")?, kb("VmHWM:")?))
}

/// "CPU x % of one core, RSS y MB (peak z MB)" since `since`.
fn usage_line(since: Instant) -> String {
    match process_usage() {
        Some((cpu_s, rss, peak)) => format!(
            "CPU {:.1} % of one core since start, RSS {:.1} MB (peak {:.1} MB)",
            100.0 * cpu_s / since.elapsed().as_secs_f64().max(1e-3),
            rss as f64 / 1024.0,
            peak as f64 / 1024.0
        ),
        None => "CPU and memory unknown (no /proc/self)".into(),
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

/// Odometry the core must reject (non-finite): what the node passes on for a malformed
/// `/odom` message, so the core brakes this cycle (`OdometryInvalid`) instead of steering on
/// the last good pose until it goes stale.
fn invalid_odometry(stamp: Time) -> Odometry {
    Odometry {
        stamp,
        pose: Pose2::new(f64::NAN, f64::NAN, f64::NAN),
        speed_mps: f64::NAN,
        yaw_rate_radps: f64::NAN,
    }
}

/// Edge counters of what never reached the core.
#[derive(Default, Debug)]
struct EdgeCounters {
    undecodable: u64,
    odom_malformed: u64,
    odom_wrong_frame: u64,
    trajectories_malformed: u64,
    trajectories_wrong_frame: u64,
    stop_requests: u64,
    scans_malformed: u64,
    scans_without_transform: u64,
    uncovered_cycles: u64,
    people_wrong_frame: u64,
    people_dropped: u64,
    people_restamped: u64,
}

/// The next sample of `sub` already received, if any. A sample that cannot be decoded is
/// counted and logged, and ends this cycle's reading of the topic (the rest waits for the
/// next cycle, so a broken reader cannot spin the loop).
fn next_sample<M: swan_msgs::RosMessage>(
    sub: &swan_ros::Subscription<M>,
    logs: &mut RateLimitedLog,
    undecodable: &mut u64,
) -> Option<M> {
    match sub.try_recv() {
        Ok(r) => r.map(|r| r.msg),
        Err(e) => {
            *undecodable += 1;
            let n = *undecodable;
            logs.warn("undecodable", || {
                format!("dropped a sample: {e}; {n} so far")
            });
            None
        }
    }
}

fn main() -> anyhow::Result<()> {
    let (ctx, p) = swan_ros::init::<TrajTrackerNodeParams>("traj_tracker")?;
    if let Some(extra) = ctx.program_args().first() {
        bail!("unexpected argument `{extra}` (settings are params: -p name:=value)");
    }
    let tp = p.tracker.clone();
    let zone_ahead = coverage::zone_samples(&tp, true);
    let zone_behind = coverage::zone_samples(&tp, false);

    ctx.run(|node| async move {
        let traj_sub = node.subscription::<TrajectoryMsg>("st_planner/trajectory", Qos::reliable())?;
        let odom_sub = node.subscription::<OdometryMsg>("odom", Qos::reliable().with_depth(50))?;
        let scan_subs = [
            node.subscription::<LaserScan>("scan_front", Qos::sensor_data())?,
            node.subscription::<LaserScan>("scan_rear", Qos::sensor_data())?,
        ];
        let people_sub = node.subscription::<People>("people", Qos::reliable())?;
        let mut people_held: Vec<swan_common::Person> = Vec::new();
        let cmd_pub = node.publisher::<Twist>("cmd_vel", Qos::reliable())?;
        let ref_pub = node.publisher::<PoseStamped>("traj_tracker/reference", Qos::reliable())?;
        let tf = TfListener::new(&node, 2.0)?;
        let clock = node.clock().clone();
        let mut rate = clock.rate(tp.rate_hz)?;
        let shutdown = node.shutdown().clone();

        let mut state = TrackerState::new();
        let mut lidars: [Lidar; 2] = Default::default();
        let mut merged = ObstaclePoints::default();
        let mut edge = EdgeCounters::default();
        let mut logs = RateLimitedLog::new(p.log_interval_s);
        let mut timings = Timings::default();
        let mut last_stats = Instant::now();
        let mut last_mode = Mode::Idle;
        let mut cycles: u64 = 0;
        let started_at = Instant::now();
        log::info!(
            "tracking at {} Hz ({:?}); trajectories in `{}`",
            tp.rate_hz,
            tp.drive,
            p.odom_frame
        );

        loop {
            let tick = tokio::select! {
                _ = shutdown.wait() => break,
                tick = rate.tick() => tick,
            };
            let started = Instant::now();
            let now = tick.now;
            if tick.jumped_back {
                for l in lidars.iter_mut() {
                    *l = Lidar::default();
                }
            }

            // Trajectory: the newest message wins; an empty one is a request to stop.
            let mut trajectory = None;
            let mut stop_requested = false;
            while let Some(msg) = next_sample(&traj_sub, &mut logs, &mut edge.undecodable) {
                match convert::trajectory_from_msg(&msg) {
                    Ok((_, frame, _)) if frame != p.odom_frame => {
                        edge.trajectories_wrong_frame += 1;
                        logs.warn("trajectory_frame", || {
                            format!("ignored a trajectory in frame `{frame}` (expected `{}`); {} so far", p.odom_frame, edge.trajectories_wrong_frame)
                        });
                    }
                    Ok((_, _, t)) if t.pieces.is_empty() => {
                        stop_requested = true;
                        trajectory = None;
                    }
                    Ok((_, _, t)) => {
                        stop_requested = false;
                        trajectory = Some(t);
                    }
                    Err(e) => {
                        edge.trajectories_malformed += 1;
                        logs.warn("trajectory_malformed", || format!("ignored a trajectory: {e}; {} so far", edge.trajectories_malformed));
                    }
                }
            }
            if stop_requested {
                edge.stop_requests += 1;
                if state.has_trajectory() {
                    log::info!("empty trajectory: stopping");
                }
                state.clear_trajectory();
            }

            // Odometry: the newest valid reading; a malformed one brakes this cycle.
            let mut odom = None;
            let mut odom_bad = None;
            while let Some(msg) = next_sample(&odom_sub, &mut logs, &mut edge.undecodable) {
                match convert::odometry_from_msg(&msg) {
                    Ok(o) if o.frame_id != p.odom_frame || o.child_frame_id != p.base_frame => {
                        edge.odom_wrong_frame += 1;
                        logs.warn("odom_frame", || format!(
                            "odometry from `{}` to `{}` (expected `{}` to `{}`) rejected; {} so far",
                            o.frame_id, o.child_frame_id, p.odom_frame, p.base_frame, edge.odom_wrong_frame));
                        odom_bad = Some(o.stamp);
                    }
                    Ok(o) => {
                        odom = Some(Odometry {
                            stamp: o.stamp,
                            pose: o.pose,
                            speed_mps: o.velocity_mps.x,
                            yaw_rate_radps: o.yaw_rate_radps,
                        });
                        odom_bad = None;
                    }
                    Err(e) => {
                        edge.odom_malformed += 1;
                        logs.warn("odom_malformed", || format!("rejected odometry: {e}; {} so far", edge.odom_malformed));
                        odom_bad = Some(convert::time_from_msg(&msg.header.stamp));
                    }
                }
            }
            // The last message of the cycle decides: a bad one is never outweighed by an older good one.
            let odom = match odom_bad {
                Some(stamp) => Some(invalid_odometry(if stamp.nanos == 0 { now } else { stamp })),
                None => odom,
            };

            // Scans into base_link points.
            let mut scans_new = false;
            for (k, sub) in scan_subs.iter().enumerate() {
                while let Some(msg) = next_sample(sub, &mut logs, &mut edge.undecodable) {
                    let scan = match convert::scan_from_msg(&msg) {
                        Ok(s) => s,
                        Err(e) => {
                            edge.scans_malformed += 1;
                            logs.warn("scan_malformed", || format!("ignored a scan: {e}; {} so far", edge.scans_malformed));
                            continue;
                        }
                    };
                    let mount = match tf.lookup(&p.base_frame, &scan.frame_id, scan.stamp) {
                        Ok(m) => m,
                        Err(e) => {
                            edge.scans_without_transform += 1;
                            logs.warn("scan_tf", || format!(
                                "ignored a scan in `{}`: no transform to `{}` ({e}); {} so far",
                                scan.frame_id, p.base_frame, edge.scans_without_transform));
                            continue;
                        }
                    };
                    let l = &mut lidars[k];
                    l.coverage = Coverage {
                        ahead: coverage::covers(&scan, &mount, &zone_ahead),
                        behind: coverage::covers(&scan, &mount, &zone_behind),
                    };
                    l.points.clear();
                    l.points.extend(scan.points().map(|(_, q)| mount.transform_point(q)));
                    l.stamp = Some(scan.stamp);
                    scans_new = true;
                }
            }
            let mut obstacles = None;
            if scans_new {
                let fresh: Vec<&Lidar> = lidars
                    .iter()
                    .filter(|l| l.stamp.is_some_and(|s| now.secs_since(s) <= p.lidar_timeout_s))
                    .collect();
                let covered = Coverage::union(fresh.iter().map(|l| l.coverage));
                // The zone behind is the core's to demand (only while reversing).
                if covered.ahead {
                    merged.covers_behind = covered.behind;
                    merged.stamp = fresh.iter().filter_map(|l| l.stamp).min().unwrap_or(now);
                    merged.points_m.clear();
                    for l in &fresh {
                        merged.points_m.extend_from_slice(&l.points);
                    }
                    obstacles = Some(&merged);
                } else {
                    edge.uncovered_cycles += 1;
                    logs.warn("uncovered", || format!(
                        "no fresh lidar covers the zone ahead ({} of 2 fresh): the robot stops when the last covering scan is {} s old",
                        fresh.len(), tp.safety.scan_timeout_s));
                }
            }

            // People: the newest message in the odometry frame.
            let mut people = None;
            while let Some(msg) = next_sample(&people_sub, &mut logs, &mut edge.undecodable) {
                let (stamp, frame, list, dropped) = convert::people_from_msg(&msg, p.default_person_radius_m);
                if frame != p.odom_frame {
                    edge.people_wrong_frame += 1;
                    logs.warn("people_frame", || format!(
                        "ignored /people in frame `{frame}` (expected `{}`); {} so far", p.odom_frame, edge.people_wrong_frame));
                    continue;
                }
                if dropped > 0 {
                    edge.people_dropped += dropped as u64;
                    logs.warn("people_dropped", || format!(
                        "dropped {dropped} people holding NaN or infinity; {} so far", edge.people_dropped));
                }
                // A clock that disagrees with the tracker's (an unstamped or replayed message)
                // must not switch the limit off: such people count from their arrival.
                let age = now.secs_since(stamp);
                let stamp = if (-tp.safety.max_future_stamp_s..=tp.safety.people_timeout_s).contains(&age) {
                    stamp
                } else {
                    edge.people_restamped += 1;
                    logs.warn("people_stamp", || format!(
                        "/people stamp is {age:.2} s from now: using its arrival time; {} so far", edge.people_restamped));
                    now
                };
                people_held = list;
                people = Some(stamp);
            }
            let people = people.map(|stamp| PeopleInput { stamp, people: &people_held });

            let t0 = Instant::now();
            let out = update(&tp, &mut state, TrackerInput { now, odom, trajectory, obstacles, people });
            let update_us = t0.elapsed().as_micros().min(u128::from(u32::MAX)) as u32;

            let mut twist = Twist::default();
            twist.linear.x = out.cmd_vel.linear_x_mps;
            twist.angular.z = out.cmd_vel.angular_z_radps;
            if let Err(e) = cmd_pub.publish(twist).await {
                logs.warn("cmd_publish", || format!("cannot publish /cmd_vel: {e}"));
            }
            timings.cycle_us.push(started.elapsed().as_micros().min(u128::from(u32::MAX)) as u32);
            timings.update_us.push(update_us);
            if let Some(r) = &out.debug.reference {
                let pose = Pose2::new(r.position_m.x, r.position_m.y, r.yaw_rad);
                if let Err(e) = ref_pub.publish(convert::pose_stamped_to_msg(now, &p.odom_frame, &pose)).await {
                    logs.warn("ref_publish", || format!("cannot publish the reference: {e}"));
                }
            }
            for i in &out.interventions {
                match i {
                    Intervention::RearUncovered { reference_speed_mps, command_speed_mps } => {
                        logs.warn(intervention_key(i), || format!(
                            "reversing asked (reference {reference_speed_mps:?} m/s, command {command_speed_mps:.2} m/s) but no fresh lidar covers the zone behind: braking instead of reversing blind"))
                    }
                    _ => logs.warn(intervention_key(i), || format!("intervention: {i:?}")),
                }
            }
            for r in &out.rejections {
                logs.warn(rejection_key(r), || format!("input rejected: {r:?} ({} odometry rejected so far)", state.counters.rejected_odometry));
            }
            if out.mode != last_mode {
                log::info!("mode {last_mode:?} -> {:?}", out.mode);
                last_mode = out.mode;
            }
            cycles += 1;
            if p.stats_interval_s > 0.0 && last_stats.elapsed().as_secs_f64() >= p.stats_interval_s {
                last_stats = Instant::now();
                log::info!("stats: {}; {}; core {:?}; edge {:?}", timings.line(), usage_line(started_at), state.counters, edge);
            }
        }
        log::info!("stopped after {cycles} cycles; last window {}; {}; core {:?}; edge {:?}", timings.line(), usage_line(started_at), state.counters, edge);
        Ok(())
    })
}
