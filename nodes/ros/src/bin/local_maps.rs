//! `local_maps`: the rolling local costmap for the planner and the weight policy's two 50 x 50
//! observation maps, from both lidars, the robot's pose, tracked people and the previous plan.
//!
//! Subscribes `/scan_front`, `/scan_rear` (sensor_msgs/LaserScan, best effort), `/tf` and
//! `/tf_static` (the robot pose `odom -> base_link` at each scan's stamp, interpolated from the
//! odometry transform, and the lidar mounts), `/people` (people_msgs/People; remap it to
//! `/sim/people` for ground-truth perception) and `/st_planner/trajectory`
//! (swan_msgs/PolyTrajectory). Publishes, once per scan cycle, `/local_costmap`,
//! `/weight_policy/static_map` and `/weight_policy/people_map` (nav_msgs/OccupancyGrid, odom
//! frame). All the map making is `swan_local_maps::update`; this binary only converts messages
//! at the edge, pairs the scans and keeps count of what it had to refuse.
//!
//! `local_maps --ros-args -p use_sim_time:=true -r /people:=/sim/people`

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use anyhow::bail;
use serde::{Deserialize, Serialize};
use swan_common::params::{NodeParams, Violation, check_positive, check_range};
use swan_common::{Person, PolyTrajectory, Pose2, Scan, Time};
use swan_local_maps::{
    Cycle, LocalMapsInput, LocalMapsParams, LocalMapsState, ScanCycle, ScanInput, update,
};
use swan_msgs::nav_msgs::OccupancyGrid;
use swan_msgs::people_msgs::People;
use swan_msgs::sensor_msgs::LaserScan;
use swan_msgs::swan_msgs::PolyTrajectory as TrajectoryMsg;
use swan_ros::{Qos, TfListener, convert};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct LocalMapsNodeParams {
    /// The lidar topics; each scan's own `frame_id` names its mount in tf.
    scan_topics: Vec<String>,
    /// The robot's base frame; the robot pose is `maps.frame_id -> base_frame` from tf.
    base_frame: String,
    /// A lidar silent for this long (ROS time, behind the newest scan) is missing: the maps
    /// are updated from the others alone, s.
    scan_timeout_s: f64,
    /// Scans of different lidars pair into one update when their stamps are this close, s
    /// (half the lidars' period pairs each scan with the nearest of the other's).
    pair_window_s: f64,
    /// Longest wait for the transforms of a scan's stamp (odometry lags the scan) before the
    /// scan is dropped, s (ROS time).
    tf_wait_s: f64,
    /// Seconds of `/tf` history kept for the pose at each scan's stamp, s.
    tf_history_s: f64,
    /// People older than this (their header stamp behind the update's stamp) are dropped: the
    /// maps then show no people, s.
    people_timeout_s: f64,
    /// Default body radius for people without a valid `radius_m` tag, m.
    default_person_radius_m: f64,
    /// A plan older than this (header stamp behind the update) is no longer drawn, s.
    trajectory_timeout_s: f64,
    /// Wall-clock interval between repeated warnings of one kind, and of the status line, s.
    log_interval_s: f64,
    /// Everything the local maps core takes (window, clearing, decay, the encoder's contract).
    maps: LocalMapsParams,
}

impl Default for LocalMapsNodeParams {
    fn default() -> Self {
        Self {
            scan_topics: vec!["scan_front".into(), "scan_rear".into()],
            base_frame: "base_link".into(),
            scan_timeout_s: 0.5,
            pair_window_s: 0.05,
            tf_wait_s: 0.2,
            tf_history_s: 5.0,
            people_timeout_s: 0.5,
            default_person_radius_m: 0.3,
            trajectory_timeout_s: 2.0,
            log_interval_s: 5.0,
            maps: LocalMapsParams::default(),
        }
    }
}

impl NodeParams for LocalMapsNodeParams {
    fn validate(&self) -> Result<(), Violation> {
        if self.scan_topics.is_empty() || self.scan_topics.len() > 8 {
            return Err(Violation::new(
                "scan_topics",
                format!("{:?}", self.scan_topics),
                "1 to 8 topic names",
            ));
        }
        if let Some(t) = self.scan_topics.iter().find(|t| t.is_empty()) {
            return Err(Violation::new(
                "scan_topics",
                format!("{t:?}"),
                "non-empty topic names",
            ));
        }
        if self.base_frame.is_empty() {
            return Err(Violation::new("base_frame", "\"\"", "a frame name"));
        }
        check_range("scan_timeout_s", self.scan_timeout_s, 0.01, 60.0)?;
        check_range(
            "pair_window_s",
            self.pair_window_s,
            0.0,
            self.scan_timeout_s,
        )?;
        check_range("tf_wait_s", self.tf_wait_s, 0.0, 10.0)?;
        check_range("tf_history_s", self.tf_history_s, 0.5, 600.0)?;
        check_range("people_timeout_s", self.people_timeout_s, 0.01, 60.0)?;
        check_range(
            "default_person_radius_m",
            self.default_person_radius_m,
            0.05,
            2.0,
        )?;
        check_range(
            "trajectory_timeout_s",
            self.trajectory_timeout_s,
            0.01,
            600.0,
        )?;
        check_positive("log_interval_s", self.log_interval_s)?;
        self.maps.validate().map_err(|v| Violation {
            key: format!("maps.{}", v.key),
            ..v
        })
    }
}

/// Counts of everything refused, for the rate-limited warnings and the exit summary.
#[derive(Debug, Default, Clone, Copy)]
struct Counts {
    scans_received: u64,
    scans_malformed: u64,
    scans_no_tf: u64,
    scans_stale: u64,
    people_malformed: u64,
    people_wrong_frame: u64,
    people_stale: u64,
    trajectories_malformed: u64,
    trajectories_wrong_frame: u64,
    updates_failed: u64,
    updates_one_lidar: u64,
    recv_errors: u64,
}

/// Warns at most once per interval per kind, with the running count.
struct Throttle {
    interval: Duration,
    last: BTreeMap<&'static str, Instant>,
}

impl Throttle {
    fn warn(&mut self, kind: &'static str, count: u64, detail: &dyn std::fmt::Display) {
        let now = Instant::now();
        let due = self
            .last
            .get(kind)
            .is_none_or(|t| now.duration_since(*t) >= self.interval);
        if due {
            self.last.insert(kind, now);
            log::warn!("{kind}: {detail} ({count} so far)");
        }
    }
}

/// Process CPU time (user + system) in seconds and resident memory in bytes, from procfs.
fn process_usage() -> Option<(f64, u64)> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name (which may hold spaces) start at the state, field 3.
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: f64 = f.get(11)?.parse().ok()?;
    let stime: f64 = f.get(12)?.parse().ok()?;
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let rss_kb: u64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))?
        .split_whitespace()
        .next()?
        .parse()
        .ok()?;
    // procfs reports CPU time in USER_HZ, 100 on every Linux ABI.
    Some(((utime + stime) / 100.0, rss_kb * 1024))
}

/// A scan waiting for its transforms, and its lidar's index.
struct Pending {
    lidar: usize,
    scan: Scan,
    received: Instant,
}

/// The scans of the cycle being gathered, with their mounts and poses resolved.
struct Ready {
    scan: Scan,
    mount_in_base: Pose2,
    robot_pose: Pose2,
}

struct Node {
    p: LocalMapsNodeParams,
    tf: TfListener,
    state: LocalMapsState,
    counts: Counts,
    throttle: Throttle,
    pending: Vec<Pending>,
    /// The scans resolved for the next update.
    cycles: ScanCycle<Ready>,
    people: Option<(Time, Vec<Person>)>,
    trajectory: Option<(Time, PolyTrajectory)>,
    /// Update-step CPU (wall time of `update`, single thread) in seconds, and count.
    update_s: f64,
    updates: u64,
}

/// What the forwarding tasks hand to the node loop.
enum Input {
    Scan(usize, LaserScan),
    People(People),
    Trajectory(TrajectoryMsg),
    Bad(String),
}

/// Forwards every sample of `sub` to the loop; a malformed sample is reported, not fatal.
fn forward<M: swan_msgs::RosMessage + Send + 'static>(
    sub: swan_ros::Subscription<M>,
    tx: tokio::sync::mpsc::Sender<Input>,
    wrap: impl Fn(M) -> Input + Send + 'static,
) -> tokio::task::JoinHandle<()> {
    tokio::spawn(async move {
        loop {
            let input = match sub.recv().await {
                Ok(r) => wrap(r.msg),
                Err(e) => Input::Bad(e.to_string()),
            };
            if tx.send(input).await.is_err() {
                break;
            }
        }
    })
}

/// The three maps of one update, ready for the wire.
struct Maps {
    costmap: OccupancyGrid,
    static_map: OccupancyGrid,
    people_map: OccupancyGrid,
}

impl Node {
    fn frame(&self) -> &str {
        &self.p.maps.frame_id
    }

    fn on_scan(&mut self, lidar: usize, msg: &LaserScan, now: Time) {
        self.counts.scans_received += 1;
        match convert::scan_from_msg(msg) {
            // Behind the clock by more than a missing lidar's timeout: a delayed or mis-stamped
            // scan. Taking it would step the maps back in time (and reset them).
            Ok(scan) if now.secs_since(scan.stamp) > self.p.scan_timeout_s => {
                self.counts.scans_stale += 1;
                self.throttle.warn(
                    "stale scan",
                    self.counts.scans_stale,
                    &format!(
                        "{} stamped {:.3} s, the clock reads {:.3} s; dropped",
                        self.p.scan_topics[lidar],
                        scan.stamp.as_secs_f64(),
                        now.as_secs_f64()
                    ),
                );
            }
            Ok(scan) if scan.frame_id.is_empty() => {
                self.counts.scans_malformed += 1;
                self.throttle.warn(
                    "malformed scan",
                    self.counts.scans_malformed,
                    &format!("{}: empty frame_id; dropped", self.p.scan_topics[lidar]),
                );
            }
            Ok(scan) => self.pending.push(Pending {
                lidar,
                scan,
                received: Instant::now(),
            }),
            Err(e) => {
                self.counts.scans_malformed += 1;
                self.throttle.warn(
                    "malformed scan",
                    self.counts.scans_malformed,
                    &format!("{}: {e}; dropped", self.p.scan_topics[lidar]),
                );
            }
        }
    }

    fn on_people(&mut self, msg: &People) {
        let (stamp, frame, people, dropped) =
            convert::people_from_msg(msg, self.p.default_person_radius_m);
        if dropped > 0 {
            self.counts.people_malformed += dropped as u64;
            self.throttle.warn(
                "malformed person",
                self.counts.people_malformed,
                &format!("{dropped} people with a non-finite position or velocity left out"),
            );
        }
        if frame != self.frame() {
            match self.tf.lookup(&self.p.maps.frame_id, &frame, stamp) {
                Ok(t) => {
                    let people = people
                        .into_iter()
                        .map(|mut person| {
                            person.position_m = t.transform_point(person.position_m);
                            person.velocity_mps =
                                t.transform_point(person.velocity_mps) - t.position();
                            person
                        })
                        .collect();
                    self.people = Some((stamp, people));
                }
                Err(e) => {
                    self.counts.people_wrong_frame += 1;
                    self.throttle.warn(
                        "people not usable",
                        self.counts.people_wrong_frame,
                        &format!("frame `{frame}`: {e}; message dropped"),
                    );
                }
            }
            return;
        }
        self.people = Some((stamp, people));
    }

    fn on_trajectory(&mut self, msg: &TrajectoryMsg) {
        match convert::trajectory_from_msg(msg) {
            Ok((_, _, t)) if t.pieces.is_empty() => self.trajectory = None,
            Ok((stamp, frame, t)) if frame == self.p.maps.frame_id => {
                self.trajectory = Some((stamp, t));
            }
            Ok((_, frame, _)) => {
                self.counts.trajectories_wrong_frame += 1;
                self.throttle.warn(
                    "trajectory not usable",
                    self.counts.trajectories_wrong_frame,
                    &format!(
                        "frame `{frame}`, the maps are in `{}`; dropped",
                        self.frame()
                    ),
                );
            }
            Err(e) => {
                self.counts.trajectories_malformed += 1;
                self.throttle.warn(
                    "malformed trajectory",
                    self.counts.trajectories_malformed,
                    &format!("{e}; the previous plan is no longer drawn"),
                );
                // A planner sending garbage has no valid plan: drawing its last one would lie.
                self.trajectory = None;
            }
        }
    }

    /// Resolves pending scans whose transforms have arrived; drops those that waited too long.
    /// Returns the maps of every cycle completed on the way.
    fn resolve(&mut self, now: Time) -> Vec<Maps> {
        let mut done = Vec::new();
        let pending = std::mem::take(&mut self.pending);
        for item in pending {
            let stamp = item.scan.stamp;
            let lookup = self
                .tf
                .lookup(&self.p.base_frame, &item.scan.frame_id, stamp)
                .and_then(|mount| {
                    self.tf
                        .lookup(&self.p.maps.frame_id, &self.p.base_frame, stamp)
                        .map(|pose| (mount, pose))
                });
            match lookup {
                Ok((mount_in_base, robot_pose)) => {
                    let ready = Ready {
                        scan: item.scan,
                        mount_in_base,
                        robot_pose,
                    };
                    done.extend(self.add_to_cycle(item.lidar, ready));
                }
                Err(e) => {
                    // Waited long enough in ROS time (or in wall time, if ROS time stands).
                    let waited = now.secs_since(stamp) > self.p.tf_wait_s
                        || item.received.elapsed().as_secs_f64() > self.p.tf_wait_s.max(1.0);
                    if waited {
                        self.counts.scans_no_tf += 1;
                        self.throttle.warn(
                            "scan without transforms",
                            self.counts.scans_no_tf,
                            &format!(
                                "{} at {:.3} s: {e}; dropped",
                                self.p.scan_topics[item.lidar],
                                stamp.as_secs_f64()
                            ),
                        );
                    } else {
                        self.pending.push(item);
                    }
                }
            }
        }
        done
    }

    /// Adds a resolved scan to the cycle and runs the update for each cycle it closes (see
    /// [`ScanCycle`]).
    fn add_to_cycle(&mut self, lidar: usize, ready: Ready) -> Vec<Maps> {
        let stamp = ready.scan.stamp;
        let closed = self.cycles.add(lidar, stamp, ready);
        closed
            .into_iter()
            .filter_map(|c| self.run_cycle(c))
            .collect()
    }

    fn run_cycle(&mut self, cycle: Cycle<Ready>) -> Option<Maps> {
        let stamp = cycle.stamp;
        if cycle.lidars_seen < self.cycles.lidars() {
            self.counts.updates_one_lidar += 1;
            let missing: Vec<&str> = cycle
                .missing
                .iter()
                .map(|&l| self.p.scan_topics[l].as_str())
                .collect();
            if !missing.is_empty() {
                self.throttle.warn(
                    "lidar missing",
                    self.counts.updates_one_lidar,
                    &format!(
                        "no scan from {} for {} s: maps from the other lidars",
                        missing.join(", "),
                        self.p.scan_timeout_s
                    ),
                );
            }
        }
        let ready: Vec<Ready> = cycle.scans.into_iter().map(|(_, r)| r).collect();
        let newest = ready.iter().max_by_key(|r| r.scan.stamp)?;
        let robot_pose = newest.robot_pose;
        let people: &[Person] = match &self.people {
            Some((t, people)) if stamp.secs_since(*t) <= self.p.people_timeout_s => people,
            Some(_) => {
                self.counts.people_stale += 1;
                self.throttle.warn(
                    "stale people",
                    self.counts.people_stale,
                    &format!(
                        "no people newer than {} s; maps without people",
                        self.p.people_timeout_s
                    ),
                );
                &[]
            }
            None => &[],
        };
        let trajectory = match &self.trajectory {
            Some((t, plan)) if stamp.secs_since(*t) <= self.p.trajectory_timeout_s => Some(plan),
            _ => None,
        };
        let scans: Vec<ScanInput<'_>> = ready
            .iter()
            .map(|r| ScanInput {
                scan: &r.scan,
                mount_in_base: r.mount_in_base,
                robot_pose: r.robot_pose,
            })
            .collect();
        let input = LocalMapsInput {
            stamp,
            robot_pose,
            scans: &scans,
            people,
            previous_trajectory: trajectory,
        };
        let t0 = Instant::now();
        let result = update(&self.p.maps, &mut self.state, &input);
        self.update_s += t0.elapsed().as_secs_f64();
        self.updates += 1;
        match result {
            Ok(out) => {
                if let Some(reason) = out.report.reset {
                    log::info!("maps reset: {reason:?}");
                }
                Some(Maps {
                    costmap: convert::grid_to_msg(stamp, out.costmap),
                    static_map: convert::grid_to_msg(stamp, &out.observation.static_map),
                    people_map: convert::grid_to_msg(stamp, &out.observation.people_map),
                })
            }
            Err(e) => {
                self.counts.updates_failed += 1;
                self.throttle
                    .warn("update refused", self.counts.updates_failed, &e);
                None
            }
        }
    }

    fn summary(&self) -> String {
        let t = self.state.totals();
        let c = &self.counts;
        let usage = process_usage();
        format!(
            "updates={} update_ms_mean={:.3} process_cpu_s={:.3} rss_mb={:.1} scans_received={} scans_malformed={} scans_no_tf={} scans_stale={} updates_one_lidar={} updates_failed={} people_malformed={} people_wrong_frame={} people_stale={} trajectories_malformed={} trajectories_wrong_frame={} beams_invalid={} beams_on_people={} resets={} recv_errors={}",
            self.updates,
            if self.updates > 0 {
                1e3 * self.update_s / self.updates as f64
            } else {
                0.0
            },
            usage.map_or(f64::NAN, |u| u.0),
            usage.map_or(f64::NAN, |u| u.1 as f64 / 1e6),
            c.scans_received,
            c.scans_malformed,
            c.scans_no_tf,
            c.scans_stale,
            c.updates_one_lidar,
            c.updates_failed,
            c.people_malformed,
            c.people_wrong_frame,
            c.people_stale,
            c.trajectories_malformed,
            c.trajectories_wrong_frame,
            t.beams_invalid,
            t.beams_on_people,
            t.resets,
            c.recv_errors,
        )
    }
}

fn main() -> anyhow::Result<()> {
    let (ctx, p) = swan_ros::init::<LocalMapsNodeParams>("local_maps")?;
    if let Some(extra) = ctx.program_args().first() {
        bail!("unexpected argument `{extra}` (settings are params: -p name:=value)");
    }
    ctx.run(|ros| async move {
        let costmap_pub = ros.publisher::<OccupancyGrid>("local_costmap", Qos::reliable())?;
        let static_pub =
            ros.publisher::<OccupancyGrid>("weight_policy/static_map", Qos::reliable())?;
        let people_pub =
            ros.publisher::<OccupancyGrid>("weight_policy/people_map", Qos::reliable())?;
        // One forwarding task per subscription, so the loop sleeps until something arrives.
        let (tx, mut rx) = tokio::sync::mpsc::channel::<Input>(64);
        let mut tasks = Vec::new();
        for (lidar, topic) in p.scan_topics.iter().enumerate() {
            let sub = ros.subscription::<LaserScan>(topic, Qos::sensor_data())?;
            tasks.push(forward(sub, tx.clone(), move |m| Input::Scan(lidar, m)));
        }
        let people_sub = ros.subscription::<People>("people", Qos::reliable())?;
        tasks.push(forward(people_sub, tx.clone(), Input::People));
        let traj_sub =
            ros.subscription::<TrajectoryMsg>("st_planner/trajectory", Qos::reliable())?;
        tasks.push(forward(traj_sub, tx.clone(), Input::Trajectory));
        drop(tx);
        let tf = TfListener::new(&ros, p.tf_history_s)?;
        let shutdown = ros.shutdown().clone();
        let lidars = p.scan_topics.len();
        let interval = Duration::from_secs_f64(p.log_interval_s);
        let mut node = Node {
            state: LocalMapsState::new(&p.maps),
            tf,
            counts: Counts::default(),
            throttle: Throttle {
                interval,
                last: BTreeMap::new(),
            },
            pending: Vec::new(),
            cycles: ScanCycle::new(lidars, p.scan_timeout_s, p.pair_window_s),
            people: None,
            trajectory: None,
            update_s: 0.0,
            updates: 0,
            p,
        };
        log::info!(
            "local maps: {} in `{}`, {} m x {} m at {} m; lidars {}",
            ros.resolve_topic("local_costmap"),
            node.p.maps.frame_id,
            node.p.maps.costmap.width_m,
            node.p.maps.costmap.height_m,
            node.p.maps.costmap.resolution_m,
            node.p.scan_topics.join(", ")
        );
        let mut status_at = Instant::now();
        loop {
            // While scans wait for their transforms, look again every few milliseconds.
            let retry = tokio::time::sleep(Duration::from_millis(5));
            tokio::select! {
                _ = shutdown.wait() => break,
                input = rx.recv() => match input {
                    Some(Input::Scan(lidar, msg)) => node.on_scan(lidar, &msg, ros.clock().now()),
                    Some(Input::People(msg)) => node.on_people(&msg),
                    Some(Input::Trajectory(msg)) => node.on_trajectory(&msg),
                    Some(Input::Bad(e)) => {
                        node.counts.recv_errors += 1;
                        node.throttle.warn("malformed sample", node.counts.recv_errors, &e);
                    }
                    None => break,
                },
                _ = retry, if !node.pending.is_empty() => {}
            }
            if node.pending.is_empty() {
                continue;
            }
            let now = ros.clock().now();
            for maps in node.resolve(now) {
                costmap_pub.publish(maps.costmap).await?;
                static_pub.publish(maps.static_map).await?;
                people_pub.publish(maps.people_map).await?;
            }
            if status_at.elapsed() >= interval {
                status_at = Instant::now();
                log::debug!("{}", node.summary());
            }
        }
        for t in &tasks {
            t.abort();
        }
        log::info!("local maps done: {}", node.summary());
        Ok(())
    })
}
