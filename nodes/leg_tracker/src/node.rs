//! The `leg_tracker` node's behaviour, message-free: one core update per scan as it arrives
//! (the two lidars are not synchronised, so waiting for a pair would only add latency), the
//! lidar mounts taken from tf the first time a lidar is heard, odometry checked for its
//! frames, and every fault counted. The DDS binary, the in-process stack and the bag replay
//! drive this one object; each converts its inputs at its own edge.

use std::collections::HashMap;

use serde::{Deserialize, Serialize};
use swan_common::params::{NodeParams, Violation, check_range};
use swan_common::{
    Counters, OdometryReading, PeopleStamped, Pose2, Scan, Throttle, Time, Transforms,
};

use crate::{LegTrackerParams, ModelError, Output, ScanReject, State, update};

/// The `leg_tracker` node's params: exactly its section of `params/leg_tracker.yaml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LegTrackerNodeParams {
    /// The robot's base frame: lidar mounts are looked up as `base_frame <- scan frame` on
    /// `/tf_static`, and `/odom` must give `tracker.odom_frame_id <- base_frame`.
    pub base_frame: String,
    /// Publish `/leg_tracker/markers` (legs, tracks with ids and velocity arrows).
    pub publish_markers: bool,
    /// Markers are published at most this often (one marker array per scan at most), Hz.
    pub markers_rate_hz: f64,
    /// Each fault kind (unknown lidar frame, malformed message, rejected scan) is logged at
    /// most once per this period, with the count since the last line, s.
    pub warn_period_s: f64,
    /// A line with every counter is logged this often (0: never), s (wall clock).
    pub stats_period_s: f64,
    /// Everything the tracker core takes (input checks, segmentation, static map, classifier,
    /// pairing, tracking). `tracker.classifier.model_path` empty: the model built into the
    /// binary.
    pub tracker: LegTrackerParams,
}

impl Default for LegTrackerNodeParams {
    fn default() -> Self {
        Self {
            base_frame: "base_link".into(),
            publish_markers: true,
            markers_rate_hz: 10.0,
            warn_period_s: 5.0,
            stats_period_s: 30.0,
            tracker: LegTrackerParams::default(),
        }
    }
}

impl NodeParams for LegTrackerNodeParams {
    fn validate(&self) -> Result<(), Violation> {
        if self.base_frame.is_empty() {
            return Err(Violation::new("base_frame", "\"\"", "a frame name"));
        }
        check_range("markers_rate_hz", self.markers_rate_hz, 0.1, 1000.0)?;
        check_range("warn_period_s", self.warn_period_s, 0.0, 3600.0)?;
        check_range("stats_period_s", self.stats_period_s, 0.0, 86_400.0)?;
        self.tracker.validate().map_err(|v| Violation {
            key: format!("tracker.{}", v.key),
            ..v
        })
    }
}

/// The node's fault counters (the core counts the rest in [`State::stats`]).
pub const FAULTS: &[&str] = &[
    "unknown_mount",
    "bad_scan",
    "intensity_mismatch",
    "rejected_scan",
    "bad_odom",
    "odom_frames",
    "scan_recv",
    "odom_recv",
    "map_tf",
    "bad_map",
];

/// The node's state between inputs.
#[derive(Debug)]
pub struct LegTrackerNode {
    p: LegTrackerNodeParams,
    state: State,
    /// Frames whose mount has been given to the core; other frames are looked up per scan.
    mounts: HashMap<String, Pose2>,
    counters: Counters,
    throttle: Throttle,
    published: u64,
    /// A prior map given but not yet placed in odom (tf had no `odom <- map` yet); once
    /// placed it lives in the core's state, which is moved at every scan.
    pending_map: Option<swan_common::GridMap<i8>>,
}

impl LegTrackerNode {
    /// Loads the classifier `tracker.classifier.model_path` names (the built-in one when
    /// empty): a missing or malformed model is an error naming the file.
    pub fn new(p: LegTrackerNodeParams) -> Result<Self, ModelError> {
        Ok(Self {
            state: State::new(&p.tracker)?,
            mounts: HashMap::new(),
            counters: Counters::default(),
            throttle: Throttle::new(p.warn_period_s),
            published: 0,
            pending_map: None,
            p,
        })
    }

    pub fn params(&self) -> &LegTrackerNodeParams {
        &self.p
    }

    /// The tracker core's state (its statistics and tracks).
    pub fn state(&self) -> &State {
        &self.state
    }

    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// A fault of `kind` ([`FAULTS`]): counted and logged, rate-limited.
    pub fn fault(&mut self, now: Time, kind: &'static str, detail: impl FnOnce() -> String) {
        self.counters.bump(kind);
        let total = self.counters.get(kind);
        self.throttle.warn(now, kind, || {
            format!("{}: {} ({total} in all)", describe(kind), detail())
        });
    }

    /// Odometry `tracker.odom_frame_id <- base_frame`; other frames are refused.
    pub fn on_odom(&mut self, now: Time, o: &OdometryReading) {
        let tp = &self.p.tracker;
        if o.frame_id == tp.odom_frame_id && o.child_frame_id == self.p.base_frame {
            self.state.push_odometry(tp, o.stamp, o.pose);
        } else {
            let (want, base) = (tp.odom_frame_id.clone(), self.p.base_frame.clone());
            self.fault(now, "odom_frames", || {
                format!(
                    "{} <- {} (expected {want} <- {base})",
                    o.frame_id, o.child_frame_id
                )
            });
        }
    }

    /// A prior map (the route planner's `/map`): leg-sized clusters on its occupied cells are
    /// structure, once tf places the map in odom (`tracker.static_map.prior_map_margin_m`).
    pub fn on_map(&mut self, map: swan_common::GridMap<i8>) {
        self.pending_map = Some(map);
        self.state.set_prior_map(None);
    }

    fn place_prior_map(&mut self, now: Time, stamp: Time, tf: &dyn Transforms) {
        let frame = match &self.pending_map {
            Some(m) => m.frame_id.clone(),
            None => match self.state.prior_map_frame() {
                Some(f) => f.to_string(),
                None => return,
            },
        };
        let odom = self.p.tracker.odom_frame_id.clone();
        match tf.lookup(&odom, &frame, stamp) {
            Ok(pose) if pose.is_finite() => match self.pending_map.take() {
                Some(m) => self.state.set_prior_map(Some((m, pose))),
                None => self.state.set_prior_map_pose(pose),
            },
            Ok(pose) => self.fault(now, "map_tf", || format!("{odom} <- {frame}: {pose:?}")),
            Err(e) => self.fault(now, "map_tf", || format!("{odom} <- {frame}: {e}")),
        }
    }

    /// One scan: the people after it, or `None` when the scan could not be used (its lidar's
    /// mount unknown, or refused by the core: no odometry for its stamp, out of order, ...).
    pub fn on_scan(&mut self, now: Time, scan: &Scan, tf: &dyn Transforms) -> Option<Output> {
        if !self.mounts.contains_key(&scan.frame_id) {
            match tf.lookup(&self.p.base_frame, &scan.frame_id, Time::ZERO) {
                Ok(mount) if self.state.set_lidar_mount(&scan.frame_id, mount) => {
                    log::info!(
                        "lidar {} at ({:.3}, {:.3}) m, {:.3} rad in {}",
                        scan.frame_id,
                        mount.x_m,
                        mount.y_m,
                        mount.yaw_rad,
                        self.p.base_frame
                    );
                    self.mounts.insert(scan.frame_id.clone(), mount);
                }
                Ok(mount) => {
                    let frame = scan.frame_id.clone();
                    self.fault(now, "unknown_mount", || {
                        format!("{frame} has a non-finite mount {mount:?}")
                    });
                    return None;
                }
                Err(e) => {
                    let frame = scan.frame_id.clone();
                    self.fault(now, "unknown_mount", || format!("{frame}: {e}"));
                    return None;
                }
            }
        }
        self.place_prior_map(now, scan.stamp, tf);
        let out = update(&self.p.tracker, &mut self.state, std::slice::from_ref(scan));
        for (frame, reason) in &out.rejected {
            let (frame, reason) = (frame.clone(), *reason);
            self.fault(now, "rejected_scan", || {
                format!("{frame}: {}", reject_reason(&reason))
            });
        }
        if out.scans_used == 0 {
            return None;
        }
        self.published += 1;
        Some(out)
    }

    /// The people of an update for `/people` (the odometry frame, stamped with the scan).
    pub fn people_of(&self, out: &Output) -> PeopleStamped {
        PeopleStamped {
            stamp: out.stamp,
            frame_id: self.p.tracker.odom_frame_id.clone(),
            people: out.people.clone(),
        }
    }

    /// Every counter, the core's and the node's, as one line of `key=n`.
    pub fn stats_line(&self) -> String {
        let s = self.state.stats();
        let faults: Vec<String> = FAULTS
            .iter()
            .map(|k| format!("{k}={}", self.counters.get(k)))
            .collect();
        format!(
            "people_published={} scans_received={} scans_used={} \
             scans_unknown_frame={} scans_malformed={} scans_empty={} scans_without_odometry={} \
             scans_out_of_order={} beams_total={} beams_valid={} beams_nan={} beams_no_return={} \
             beams_negative_inf={} beams_too_close={} beams_too_far={} beams_self={} \
             beams_mixed_pixel={} odom_rejected_non_finite={} odom_out_of_order={} \
             tracks={} node: {}",
            self.published,
            s.scans_received,
            s.scans_used,
            s.scans_unknown_frame,
            s.scans_malformed,
            s.scans_empty,
            s.scans_without_odometry,
            s.scans_out_of_order,
            s.beams_total,
            s.beams_valid,
            s.beams_nan,
            s.beams_no_return,
            s.beams_negative_inf,
            s.beams_too_close,
            s.beams_too_far,
            s.beams_self,
            s.beams_mixed_pixel,
            s.odom_rejected_non_finite,
            s.odom_out_of_order,
            self.state.tracker().tracks.len(),
            faults.join(" ")
        )
    }
}

fn describe(kind: &str) -> &'static str {
    match kind {
        "unknown_mount" => "scan from a lidar with no mount on /tf_static, skipped",
        "bad_scan" => "malformed LaserScan dropped",
        "intensity_mismatch" => "LaserScan intensities do not match its ranges; used without them",
        "rejected_scan" => "scan refused by the tracker",
        "bad_odom" => "malformed Odometry dropped",
        "odom_frames" => "Odometry in unexpected frames dropped",
        "scan_recv" => "undecodable LaserScan sample",
        "odom_recv" => "undecodable Odometry sample",
        "bad_map" => "malformed or undecodable prior map dropped",
        "map_tf" => "no transform placing the prior map in odom; its last placement is used",
        _ => "input dropped",
    }
}

fn reject_reason(r: &ScanReject) -> &'static str {
    match r {
        ScanReject::UnknownFrame => "unknown lidar frame",
        ScanReject::Malformed => "malformed header (angles, range limits or beam count)",
        ScanReject::Empty => "no beams",
        ScanReject::NoOdometry => "no odometry for its stamp (odometry late or missing)",
        ScanReject::OutOfOrder => "not newer than the last scan of that lidar",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swan_common::{DVec2, TfTree};

    fn t(s: f64) -> Time {
        Time::from_secs_f64(s)
    }

    fn tf() -> TfTree {
        let mut tf = TfTree::new(10.0, 0.1);
        tf.insert(
            "base_link",
            "laser_front",
            t(0.0),
            Pose2::new(0.5, 0.0, 0.0),
            true,
        )
        .expect("test input");
        tf
    }

    fn odom(stamp: Time, child: &str) -> OdometryReading {
        OdometryReading {
            stamp,
            frame_id: "odom".into(),
            child_frame_id: child.into(),
            pose: Pose2::IDENTITY,
            velocity_mps: DVec2::ZERO,
            yaw_rate_radps: 0.0,
        }
    }

    /// Two leg-sized arcs 2 m ahead (a standing person), walls of nothing elsewhere.
    fn scan(stamp: Time, frame: &str) -> Scan {
        let n = 721;
        let fov = std::f64::consts::PI;
        let inc = fov / (n - 1) as f64;
        let mut ranges = vec![f32::INFINITY; n];
        for (centre_y, r) in [(-0.1f64, 2.0f64), (0.12, 2.0)] {
            let bearing = (centre_y / r).atan();
            let width = (0.07 / r).atan();
            for (i, range) in ranges.iter_mut().enumerate() {
                let a = -fov / 2.0 + i as f64 * inc;
                if (a - bearing).abs() <= width {
                    *range = (r - 0.05) as f32;
                }
            }
        }
        Scan {
            stamp,
            frame_id: frame.into(),
            angle_min_rad: -fov / 2.0,
            angle_increment_rad: inc,
            time_increment_s: 0.0,
            scan_time_s: 0.1,
            range_min_m: 0.05,
            range_max_m: 25.0,
            ranges_m: ranges,
            intensities: Vec::new(),
        }
    }

    #[test]
    fn scans_need_a_mount_and_odometry_and_give_people_in_the_odometry_frame() {
        let mut n = LegTrackerNode::new(LegTrackerNodeParams::default()).expect("built-in model");
        // A lidar with no mount on tf: skipped and counted.
        assert!(
            n.on_scan(t(0.0), &scan(t(0.0), "laser_top"), &tf())
                .is_none()
        );
        assert_eq!(n.counters().get("unknown_mount"), 1);
        // Odometry of the wrong child frame: refused; without odometry the scan is refused by the core.
        n.on_odom(t(0.0), &odom(t(0.0), "laser_front"));
        assert_eq!(n.counters().get("odom_frames"), 1);
        assert!(
            n.on_scan(t(0.1), &scan(t(0.1), "laser_front"), &tf())
                .is_none()
        );
        assert_eq!(n.counters().get("rejected_scan"), 1);
        // With odometry around the scans, updates come out, stamped with the scan.
        let mut last = None;
        for k in 0..=30 {
            let s = 0.2 + 0.1 * k as f64;
            n.on_odom(t(s - 0.05), &odom(t(s - 0.05), "base_link"));
            n.on_odom(t(s + 0.05), &odom(t(s + 0.05), "base_link"));
            if let Some(out) = n.on_scan(t(s), &scan(t(s), "laser_front"), &tf()) {
                assert_eq!(out.stamp, t(s));
                last = Some(out);
            }
        }
        let out = last.expect("updates");
        let people = n.people_of(&out);
        assert_eq!(people.frame_id, "odom");
        assert_eq!(people.stamp, out.stamp);
        assert!(
            n.stats_line().contains("unknown_mount=1"),
            "{}",
            n.stats_line()
        );
        assert!(n.stats_line().contains("people_published="));
    }

    /// A prior map is used once tf places it in odom; without the transform it is counted,
    /// and the scans still go through.
    #[test]
    fn a_prior_map_is_placed_through_tf() {
        use swan_common::GridMap;
        use swan_common::grid::occupancy::FREE;
        let mut n = LegTrackerNode::new(LegTrackerNodeParams::default()).expect("built-in model");
        n.on_map(GridMap::new(
            "map",
            DVec2::new(-5.0, -5.0),
            0.1,
            100,
            100,
            FREE,
        ));
        let mut tf = tf();
        n.on_odom(t(0.0), &odom(t(0.0), "base_link"));
        n.on_odom(t(0.2), &odom(t(0.2), "base_link"));
        assert!(
            n.on_scan(t(0.1), &scan(t(0.1), "laser_front"), &tf)
                .is_some()
        );
        assert_eq!(n.counters().get("map_tf"), 1);
        assert_eq!(n.state().prior_map_frame(), None);
        tf.insert("odom", "map", t(0.0), Pose2::IDENTITY, true)
            .expect("test input");
        n.on_odom(t(0.4), &odom(t(0.4), "base_link"));
        assert!(
            n.on_scan(t(0.3), &scan(t(0.3), "laser_front"), &tf)
                .is_some()
        );
        assert_eq!(n.state().prior_map_frame(), Some("map"));
        assert_eq!(n.counters().get("map_tf"), 1);
    }

    #[test]
    fn a_missing_model_file_is_an_error_naming_it() {
        let mut p = LegTrackerNodeParams::default();
        p.tracker.classifier.model_path = "/nowhere/legs.json".into();
        let e = LegTrackerNode::new(p).expect_err("no such model");
        assert!(e.to_string().contains("/nowhere/legs.json"), "{e}");
    }
}
