//! The `local_maps` node's behaviour, message-free: which scans it takes (fresh, with their
//! transforms), how it pairs the lidars into update cycles, which people and which plan it
//! draws, and what it counts. The DDS binary, the in-process stack and the bag replay drive
//! this one object; each converts its inputs at its own edge.

use serde::{Deserialize, Serialize};
use swan_common::params::{NodeParams, Violation, check_positive, check_range};
use swan_common::{
    Counters, GridMap, PeopleStamped, Person, PolyTrajectory, Pose2, Scan, Throttle, Time,
    Transforms,
};

use crate::cycle::{Cycle, ScanCycle};
use crate::distance::SignedDistanceField;
use crate::params::LocalMapsParams;
use crate::pipeline::{LocalMapsInput, LocalMapsState, ResetReason, Totals, update};
use crate::{ObservationMaps, ScanInput};

/// The `local_maps` node's params: exactly its section of `params/local_maps.yaml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LocalMapsNodeParams {
    /// The lidar topics; each scan's own `frame_id` names its mount in tf.
    pub scan_topics: Vec<String>,
    /// The robot's base frame; the robot pose is `maps.frame_id -> base_frame` from tf.
    pub base_frame: String,
    /// A lidar silent for this long (ROS time, behind the newest scan) is missing: the maps
    /// are updated from the others alone, s.
    pub scan_timeout_s: f64,
    /// Scans of different lidars pair into one update when their stamps are this close, s
    /// (half the lidars' period pairs each scan with the nearest of the other's).
    pub pair_window_s: f64,
    /// Longest wait for the transforms of a scan's stamp (odometry lags the scan) before the
    /// scan is dropped, s (ROS time).
    pub tf_wait_s: f64,
    /// Seconds of `/tf` history kept for the pose at each scan's stamp, s.
    pub tf_history_s: f64,
    /// People older than this (their header stamp behind the update's stamp) are dropped: the
    /// maps then show no people, s.
    pub people_timeout_s: f64,
    /// Default body radius for people without a valid `radius_m` tag, m.
    pub default_person_radius_m: f64,
    /// A plan older than this (header stamp behind the update) is no longer drawn, s.
    pub trajectory_timeout_s: f64,
    /// Interval between repeated warnings of one kind, and of the status line, s.
    pub log_interval_s: f64,
    /// Everything the local maps core takes (window, clearing, decay, the encoder's contract).
    pub maps: LocalMapsParams,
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

/// The three maps of one update cycle (`/local_costmap`, `/weight_policy/static_map`,
/// `/weight_policy/people_map`), stamped with the cycle's newest scan.
#[derive(Debug, Clone, PartialEq)]
pub struct MapsOutput {
    pub stamp: Time,
    pub costmap: GridMap<i8>,
    pub static_map: GridMap<i8>,
    pub people_map: GridMap<i8>,
}

/// A scan waiting for its transforms, and its lidar's index.
#[derive(Debug, Clone)]
struct Pending {
    lidar: usize,
    scan: Scan,
    /// The caller's wall-clock seconds at arrival (see [`LocalMapsNode::on_scan`]).
    received_wall_s: f64,
}

/// The scans of the cycle being gathered, with their mounts and poses resolved.
#[derive(Debug, Clone)]
struct Ready {
    scan: Scan,
    mount_in_base: Pose2,
    robot_pose: Pose2,
}

/// The node's state between inputs.
#[derive(Debug, Clone)]
pub struct LocalMapsNode {
    p: LocalMapsNodeParams,
    state: LocalMapsState,
    counters: Counters,
    throttle: Throttle,
    pending: Vec<Pending>,
    /// The scans resolved for the next update.
    cycles: ScanCycle<Ready>,
    people: Option<(Time, Vec<Person>)>,
    trajectory: Option<(Time, PolyTrajectory)>,
    scans_received: u64,
}

impl LocalMapsNode {
    pub fn new(p: LocalMapsNodeParams) -> Self {
        Self {
            state: LocalMapsState::new(&p.maps),
            counters: Counters::default(),
            throttle: Throttle::new(p.log_interval_s),
            pending: Vec::new(),
            cycles: ScanCycle::new(p.scan_topics.len(), p.scan_timeout_s, p.pair_window_s),
            people: None,
            trajectory: None,
            scans_received: 0,
            p,
        }
    }

    pub fn params(&self) -> &LocalMapsNodeParams {
        &self.p
    }

    fn frame(&self) -> &str {
        &self.p.maps.frame_id
    }

    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// The core's totals (updates, resets, beams refused).
    pub fn totals(&self) -> &Totals {
        self.state.totals()
    }

    /// The signed distance field of the last update (what the planner rebuilds from the
    /// costmap it receives).
    pub fn distance_field(&self) -> &SignedDistanceField {
        self.state.distance_field()
    }

    /// The observation maps of the last update (`I_s`, `I_p`).
    pub fn observation(&self) -> &ObservationMaps {
        self.state.observation()
    }

    /// The stamp of the last update (its maps' stamp), if any.
    pub fn last_update(&self) -> Option<Time> {
        self.state.last_stamp()
    }

    /// Whether scans wait for their transforms (the caller should call [`Self::resolve`] again
    /// soon even if nothing arrives).
    pub fn has_pending(&self) -> bool {
        !self.pending.is_empty()
    }

    fn warn(&mut self, now: Time, kind: &'static str, detail: impl FnOnce() -> String) {
        self.warn_n(now, kind, 1, detail);
    }

    /// Counts `n` of `kind` and warns (rate-limited) with the running count.
    fn warn_n(&mut self, now: Time, kind: &'static str, n: u64, detail: impl FnOnce() -> String) {
        self.counters.add(kind, n);
        let n = self.counters.get(kind);
        let label = label(kind);
        self.throttle
            .warn(now, kind, || format!("{label}: {} ({n} so far)", detail()));
    }

    /// An input refused at the edge (undecodable or not convertible), of `kind`.
    pub fn reject(&mut self, now: Time, kind: &'static str, why: impl std::fmt::Display) {
        self.warn(now, kind, || why.to_string());
    }

    /// A scan of lidar `lidar` (index into `scan_topics`) at ROS time `now`; `wall_s` is the
    /// caller's monotonic wall-clock seconds (the in-process stack passes `now`), which bounds
    /// the wait for transforms when ROS time stands still.
    pub fn on_scan(&mut self, now: Time, wall_s: f64, lidar: usize, scan: Scan) {
        self.scans_received += 1;
        let topic = self
            .p
            .scan_topics
            .get(lidar)
            .cloned()
            .unwrap_or_else(|| format!("lidar {lidar}"));
        if lidar >= self.p.scan_topics.len() {
            return self.warn(now, "scans_malformed", || format!("{topic}: unknown lidar"));
        }
        // Behind the clock by more than a missing lidar's timeout: a delayed or mis-stamped
        // scan. Taking it would step the maps back in time (and reset them).
        if now.secs_since(scan.stamp) > self.p.scan_timeout_s {
            return self.warn(now, "scans_stale", || {
                format!(
                    "{topic} stamped {:.3} s, the clock reads {:.3} s; dropped",
                    scan.stamp.as_secs_f64(),
                    now.as_secs_f64()
                )
            });
        }
        if scan.frame_id.is_empty() {
            return self.warn(now, "scans_malformed", || {
                format!("{topic}: empty frame_id; dropped")
            });
        }
        self.pending.push(Pending {
            lidar,
            scan,
            received_wall_s: wall_s,
        });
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
            self.warn_n(now, "people_malformed", dropped as u64, || {
                format!("{dropped} people with a non-finite position or velocity left out")
            });
        }
        if msg.frame_id == self.frame() {
            self.people = Some((msg.stamp, msg.people.clone()));
            return;
        }
        match tf.lookup(&self.p.maps.frame_id, &msg.frame_id, msg.stamp) {
            Ok(t) => {
                let moved = msg.transformed(&self.p.maps.frame_id, &t);
                self.people = Some((msg.stamp, moved.people));
            }
            Err(e) => self.warn(now, "people_wrong_frame", || {
                format!("frame `{}`: {e}; message dropped", msg.frame_id)
            }),
        }
    }

    /// The planner's trajectory (stamped `stamp`, in `frame_id`); an empty one means there is
    /// no plan to draw.
    pub fn on_trajectory(
        &mut self,
        now: Time,
        stamp: Time,
        frame_id: &str,
        trajectory: PolyTrajectory,
    ) {
        if trajectory.pieces.is_empty() {
            self.trajectory = None;
        } else if frame_id == self.frame() {
            self.trajectory = Some((stamp, trajectory));
        } else {
            let frame = self.frame().to_string();
            self.warn(now, "trajectories_wrong_frame", || {
                format!("frame `{frame_id}`, the maps are in `{frame}`; dropped")
            });
        }
    }

    /// A trajectory that could not be read: a planner sending garbage has no valid plan, so
    /// its last one is no longer drawn either.
    pub fn reject_trajectory(&mut self, now: Time, why: impl std::fmt::Display) {
        self.warn(now, "trajectories_malformed", || {
            format!("{why}; the previous plan is no longer drawn")
        });
        self.trajectory = None;
    }

    /// Resolves pending scans whose transforms have arrived, drops those that waited too long
    /// (in ROS time, or in wall time when ROS time stands), and returns the maps of every cycle
    /// completed on the way.
    pub fn resolve(&mut self, now: Time, wall_s: f64, tf: &dyn Transforms) -> Vec<MapsOutput> {
        let mut done = Vec::new();
        let pending = std::mem::take(&mut self.pending);
        for item in pending {
            let stamp = item.scan.stamp;
            let lookup = tf
                .lookup(&self.p.base_frame, &item.scan.frame_id, stamp)
                .and_then(|mount| {
                    tf.lookup(&self.p.maps.frame_id, &self.p.base_frame, stamp)
                        .map(|pose| (mount, pose))
                });
            match lookup {
                Ok((mount_in_base, robot_pose)) => {
                    let ready = Ready {
                        scan: item.scan,
                        mount_in_base,
                        robot_pose,
                    };
                    let closed = self.cycles.add(item.lidar, stamp, ready);
                    done.extend(closed.into_iter().filter_map(|c| self.run_cycle(now, c)));
                }
                Err(e) => {
                    let waited = now.secs_since(stamp) > self.p.tf_wait_s
                        || wall_s - item.received_wall_s > self.p.tf_wait_s.max(1.0);
                    if waited {
                        let topic = self.p.scan_topics[item.lidar].clone();
                        self.warn(now, "scans_no_tf", || {
                            format!("{topic} at {:.3} s: {e}; dropped", stamp.as_secs_f64())
                        });
                    } else {
                        self.pending.push(item);
                    }
                }
            }
        }
        done
    }

    fn run_cycle(&mut self, now: Time, cycle: Cycle<Ready>) -> Option<MapsOutput> {
        let stamp = cycle.stamp;
        if cycle.lidars_seen < self.cycles.lidars() {
            let missing: Vec<&str> = cycle
                .missing
                .iter()
                .map(|&l| self.p.scan_topics[l].as_str())
                .collect();
            if missing.is_empty() {
                self.counters.bump("updates_one_lidar");
            } else {
                let (missing, timeout) = (missing.join(", "), self.p.scan_timeout_s);
                self.warn(now, "updates_one_lidar", || {
                    format!("no scan from {missing} for {timeout} s: maps from the other lidars")
                });
            }
        }
        let ready: Vec<Ready> = cycle.scans.into_iter().map(|(_, r)| r).collect();
        let robot_pose = ready.iter().max_by_key(|r| r.scan.stamp)?.robot_pose;
        let people_timeout = self.p.people_timeout_s;
        let fresh_people = match &self.people {
            Some((t, _)) => stamp.secs_since(*t) <= people_timeout,
            None => true,
        };
        if !fresh_people {
            self.warn(now, "people_stale", || {
                format!("no people newer than {people_timeout} s; maps without people")
            });
        }
        let people: &[Person] = match &self.people {
            Some((_, people)) if fresh_people => people,
            _ => &[],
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
        match update(&self.p.maps, &mut self.state, &input) {
            Ok(out) => {
                if let Some(reason) = out.report.reset {
                    log::info!("maps reset: {}", describe_reset(&reason));
                }
                Some(MapsOutput {
                    stamp,
                    costmap: out.costmap.clone(),
                    static_map: out.observation.static_map.clone(),
                    people_map: out.observation.people_map.clone(),
                })
            }
            Err(e) => {
                self.warn(now, "updates_failed", || e.to_string());
                None
            }
        }
    }

    /// Every counter (zeros too) and the core's totals as one line of `key=n`.
    pub fn summary(&self) -> String {
        let t = self.state.totals();
        let mut line = format!(
            "updates={} scans_received={} beams_invalid={} beams_on_people={} resets={}",
            t.updates, self.scans_received, t.beams_invalid, t.beams_on_people, t.resets,
        );
        for key in COUNTERS {
            line += &format!(" {key}={}", self.counters.get(key));
        }
        line
    }
}

/// The node's counters, each a kind of input it refused or a degraded update.
pub const COUNTERS: &[&str] = &[
    "scans_malformed",
    "scans_no_tf",
    "scans_stale",
    "updates_one_lidar",
    "updates_failed",
    "people_malformed",
    "people_wrong_frame",
    "people_stale",
    "trajectories_malformed",
    "trajectories_wrong_frame",
    "recv_errors",
];

/// The words a warning of `kind` starts with.
fn label(kind: &str) -> &'static str {
    match kind {
        "scans_malformed" => "malformed scan",
        "scans_no_tf" => "scan without transforms",
        "scans_stale" => "stale scan",
        "updates_one_lidar" => "lidar missing",
        "updates_failed" => "update refused",
        "people_malformed" => "malformed person",
        "people_wrong_frame" => "people not usable",
        "people_stale" => "stale people",
        "trajectories_malformed" => "malformed trajectory",
        "trajectories_wrong_frame" => "trajectory not usable",
        _ => "malformed sample",
    }
}

fn describe_reset(r: &ResetReason) -> String {
    match r {
        ResetReason::TimeWentBack { last, now } => format!(
            "time went back from {:.3} s to {:.3} s",
            last.as_secs_f64(),
            now.as_secs_f64()
        ),
        ResetReason::ParamsChanged => "the window or frame changed".into(),
    }
}

#[cfg(test)]
mod tests;
