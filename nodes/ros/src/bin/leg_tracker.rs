//! `leg_tracker`: two 2D lidars to tracked people with velocities, over DDS.
//!
//! A thin node around `swan_leg_tracker`: it converts `/scan_front`, `/scan_rear`
//! (sensor_msgs/LaserScan), `/odom` (nav_msgs/Odometry) and the lidar mounts from
//! `/tf_static` into the core's types, runs one core `update` per scan as soon as it arrives
//! (the two lidars are not synchronised, so waiting for a pair would only add latency), and
//! publishes the confirmed tracks on `/people` (people_msgs/People, odom frame, stamped with
//! the scan that produced them; the body radius in tag `radius_m`) and rviz/Foxglove markers
//! on `/leg_tracker/markers` (visualization_msgs/MarkerArray).
//!
//! Faults are counted and logged at most once per `warn_period_s` per kind, never a panic: a
//! scan from a lidar whose mount is not (yet) on `/tf_static`, a malformed scan or odometry
//! message, odometry in the wrong frames, scans the core refuses (no odometry for their
//! stamp, reordered, malformed header). A scan whose intensities do not match its ranges is
//! used without its intensities (the tracker needs only the ranges).
//!
//! `leg_tracker --ros-args -p use_sim_time:=true -p tracker.tracking.confirm_hits:=4`

use anyhow::{Context as _, bail};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::time::{Duration, Instant};
use swan_common::params::{NodeParams, Violation, check_range};
use swan_common::{DVec2, Pose2, Scan, Time};
use swan_leg_tracker::{LegTrackerParams, Output, ScanReject, State, update};
use swan_msgs::builtin_interfaces::Duration as DurationMsg;
use swan_msgs::geometry_msgs::{Point, Vector3};
use swan_msgs::nav_msgs::Odometry;
use swan_msgs::people_msgs::People;
use swan_msgs::sensor_msgs::LaserScan;
use swan_msgs::std_msgs::ColorRGBA;
use swan_msgs::visualization_msgs::{Marker, MarkerArray};
use swan_ros::convert::{self, ConvertError};
use swan_ros::{Qos, TfListener};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct LegTrackerNodeParams {
    /// The robot's base frame: lidar mounts are looked up as `base_frame <- scan frame` on
    /// `/tf_static`, and `/odom` must give `tracker.odom_frame_id <- base_frame`.
    base_frame: String,
    /// Publish `/leg_tracker/markers` (legs, tracks with ids and velocity arrows).
    publish_markers: bool,
    /// Markers are published at most this often (one marker array per scan at most), Hz.
    markers_rate_hz: f64,
    /// Each fault kind (unknown lidar frame, malformed message, rejected scan) is logged at
    /// most once per this period, with the count since the last line, s (wall clock).
    warn_period_s: f64,
    /// A line with every counter is logged this often (0: never), s (wall clock).
    stats_period_s: f64,
    /// Everything the tracker core takes (input checks, segmentation, static map, classifier,
    /// pairing, tracking). `tracker.classifier.model_path` empty: the model built into the
    /// binary.
    tracker: LegTrackerParams,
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

/// A counted fault whose log line is rate-limited: the first occurrence is logged at once,
/// later ones at most once per period with the number seen since.
struct Fault {
    key: &'static str,
    what: &'static str,
    total: u64,
    unlogged: u64,
    last_log: Option<Instant>,
}

impl Fault {
    fn new(key: &'static str, what: &'static str) -> Self {
        Self {
            key,
            what,
            total: 0,
            unlogged: 0,
            last_log: None,
        }
    }

    fn hit(&mut self, period: Duration, detail: impl FnOnce() -> String) {
        self.total += 1;
        self.unlogged += 1;
        let due = self.last_log.is_none_or(|t| t.elapsed() >= period);
        if due {
            log::warn!(
                "{}: {} ({} since the last report, {} in all)",
                self.what,
                detail(),
                self.unlogged,
                self.total
            );
            self.unlogged = 0;
            self.last_log = Some(Instant::now());
        }
    }
}

/// The node's own counters (the core counts the rest in `State::stats`).
struct Faults {
    unknown_mount: Fault,
    bad_scan: Fault,
    intensity_mismatch: Fault,
    rejected_scan: Fault,
    bad_odom: Fault,
    odom_frames: Fault,
    scan_recv: Fault,
    odom_recv: Fault,
}

impl Faults {
    fn new() -> Self {
        Self {
            unknown_mount: Fault::new(
                "unknown_mount",
                "scan from a lidar with no mount on /tf_static, skipped",
            ),
            bad_scan: Fault::new("bad_scan", "malformed LaserScan dropped"),
            intensity_mismatch: Fault::new(
                "intensity_mismatch",
                "LaserScan intensities do not match its ranges; used without them",
            ),
            rejected_scan: Fault::new("rejected_scan", "scan refused by the tracker"),
            bad_odom: Fault::new("bad_odom", "malformed Odometry dropped"),
            odom_frames: Fault::new("odom_frames", "Odometry in unexpected frames dropped"),
            scan_recv: Fault::new("scan_recv", "undecodable LaserScan sample"),
            odom_recv: Fault::new("odom_recv", "undecodable Odometry sample"),
        }
    }

    fn summary(&self) -> String {
        [
            &self.unknown_mount,
            &self.bad_scan,
            &self.intensity_mismatch,
            &self.rejected_scan,
            &self.bad_odom,
            &self.odom_frames,
            &self.scan_recv,
            &self.odom_recv,
        ]
        .iter()
        .map(|f| format!("{}={}", f.key, f.total))
        .collect::<Vec<_>>()
        .join(" ")
    }
}

/// A wire scan into the core's type; a scan whose intensities disagree with its ranges keeps
/// its ranges (the core does not use intensities).
fn scan_in(msg: &LaserScan, faults: &mut Faults, period: Duration) -> Option<Scan> {
    match convert::scan_from_msg(msg) {
        Ok(s) => Some(s),
        Err(e @ ConvertError::IntensityCount { .. }) => {
            faults
                .intensity_mismatch
                .hit(period, || format!("{} ({})", e, msg.header.frame_id));
            let stripped = LaserScan {
                intensities: Vec::new(),
                ..msg.clone()
            };
            match convert::scan_from_msg(&stripped) {
                Ok(s) => Some(s),
                Err(e) => {
                    faults
                        .bad_scan
                        .hit(period, || format!("{e} ({})", msg.header.frame_id));
                    None
                }
            }
        }
        Err(e) => {
            faults
                .bad_scan
                .hit(period, || format!("{e} ({})", msg.header.frame_id));
            None
        }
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

// ---------------------------------------------------------------------------------------------
// Markers

const LEGS_NS: &str = "legs";
const TRACKS_NS: &str = "tracks";
const IDS_NS: &str = "track_ids";
const VELOCITY_NS: &str = "velocities";

fn rgba(r: f32, g: f32, b: f32, a: f32) -> ColorRGBA {
    ColorRGBA { r, g, b, a }
}

fn point(p: DVec2, z: f64) -> Point {
    Point { x: p.x, y: p.y, z }
}

fn marker(stamp: Time, frame: &str, ns: &str, id: i32, type_: i32) -> Marker {
    Marker {
        header: convert::header(stamp, frame),
        ns: ns.into(),
        id,
        type_,
        action: Marker::ADD,
        pose: convert::pose_to_msg(&Pose2::IDENTITY),
        // Markers vanish if the node stops, so rviz never shows a frozen crowd.
        lifetime: DurationMsg { sec: 1, nanosec: 0 },
        ..Marker::default()
    }
}

/// Legs (green: counted as legs, grey: rejected, orange: on static structure), every track
/// (confirmed: blue cylinders, tentative: faint), the confirmed ones with their id and a
/// velocity arrow. Starts with a DELETEALL so tracks that died disappear at once.
fn markers(frame: &str, out: &Output, radius_m: f64) -> MarkerArray {
    let stamp = out.stamp;
    let mut markers = vec![Marker {
        action: Marker::DELETEALL,
        ..marker(stamp, frame, "", 0, Marker::SPHERE)
    }];
    let mut legs = marker(stamp, frame, LEGS_NS, 0, Marker::SPHERE_LIST);
    legs.scale = Vector3 {
        x: 0.12,
        y: 0.12,
        z: 0.12,
    };
    legs.color = rgba(1.0, 1.0, 1.0, 1.0);
    for l in &out.legs {
        legs.points.push(point(l.position_m, 0.06));
        legs.colors.push(if l.is_leg {
            rgba(0.1, 0.9, 0.2, 0.9)
        } else if l.on_static {
            rgba(1.0, 0.55, 0.0, 0.7)
        } else {
            rgba(0.6, 0.6, 0.6, 0.5)
        });
    }
    if !legs.points.is_empty() {
        markers.push(legs);
    }
    for t in &out.tracks {
        let id = i32::try_from(t.id % (i32::MAX as u64)).unwrap_or(0);
        let mut body = marker(stamp, frame, TRACKS_NS, id, Marker::CYLINDER);
        body.pose.position = point(t.position_m, 0.9);
        body.scale = Vector3 {
            x: 2.0 * radius_m,
            y: 2.0 * radius_m,
            z: 1.8,
        };
        body.color = if t.confirmed {
            rgba(0.2, 0.4, 1.0, 0.6)
        } else {
            rgba(0.6, 0.6, 0.9, 0.2)
        };
        markers.push(body);
        if !t.confirmed {
            continue;
        }
        let mut text = marker(stamp, frame, IDS_NS, id, Marker::TEXT_VIEW_FACING);
        text.pose.position = point(t.position_m, 2.0);
        text.scale.z = 0.3;
        text.color = rgba(1.0, 1.0, 1.0, 1.0);
        text.text = format!("{} {:.1} m/s", t.id, t.velocity_mps.length());
        markers.push(text);
        let mut arrow = marker(stamp, frame, VELOCITY_NS, id, Marker::ARROW);
        arrow.points = vec![
            point(t.position_m, 1.0),
            point(t.position_m + t.velocity_mps, 1.0),
        ];
        arrow.scale = Vector3 {
            x: 0.05,
            y: 0.1,
            z: 0.1,
        };
        arrow.color = rgba(1.0, 0.9, 0.1, 0.9);
        markers.push(arrow);
    }
    MarkerArray { markers }
}

// ---------------------------------------------------------------------------------------------

fn main() -> anyhow::Result<()> {
    let (ctx, p) = swan_ros::init::<LegTrackerNodeParams>("leg_tracker")?;
    if let Some(extra) = ctx.program_args().first() {
        bail!("unexpected argument `{extra}` (settings are params: -p name:=value)");
    }
    let tp = p.tracker.clone();
    let mut state = State::new(&tp).context("cannot load the leg classifier")?;
    log::info!(
        "leg classifier: {}",
        if tp.classifier.model_path.is_empty() {
            "the model built into this binary".to_string()
        } else {
            tp.classifier.model_path.clone()
        }
    );
    let period = Duration::from_secs_f64(p.warn_period_s);
    let marker_interval = Duration::from_secs_f64(1.0 / p.markers_rate_hz);

    ctx.run(|node| async move {
        let scans = [
            node.subscription::<LaserScan>("scan_front", Qos::sensor_data())?,
            node.subscription::<LaserScan>("scan_rear", Qos::sensor_data())?,
        ];
        let odom = node.subscription::<Odometry>("odom", Qos::reliable().with_depth(100))?;
        let tf = TfListener::new(&node, 2.0)?;
        let people_pub = node.publisher::<People>("people", Qos::reliable())?;
        let markers_pub = if p.publish_markers {
            Some(node.publisher::<MarkerArray>("leg_tracker/markers", Qos::reliable())?)
        } else {
            None
        };
        let shutdown = node.shutdown().clone();
        let mut faults = Faults::new();
        // Frames whose mount has been given to the core; other frames are looked up per scan.
        let mut mounts: HashMap<String, Pose2> = HashMap::new();
        let mut last_markers: Option<Instant> = None;
        let mut last_stats = Instant::now();
        let mut published: u64 = 0;
        let stats_every =
            (p.stats_period_s > 0.0).then(|| Duration::from_secs_f64(p.stats_period_s));
        let odom_frame = tp.odom_frame_id.clone();
        log::info!(
            "tracking people in {} from {} and {}",
            odom_frame,
            node.resolve_topic("scan_front"),
            node.resolve_topic("scan_rear")
        );

        loop {
            let received = tokio::select! {
                _ = shutdown.wait() => break,
                r = odom.recv() => {
                    match r {
                        Ok(r) => push_odom(&r.msg, &p, &tp, &mut state, &mut faults, period),
                        Err(e) => faults.odom_recv.hit(period, || e.to_string()),
                    }
                    continue;
                }
                r = scans[0].recv() => r,
                r = scans[1].recv() => r,
            };
            let msg = match received {
                Ok(r) => r.msg,
                Err(e) => {
                    faults.scan_recv.hit(period, || e.to_string());
                    continue;
                }
            };
            // Odometry that arrived with the scan first, so the scan's beams can be placed.
            while let Some(r) = odom.try_recv().transpose() {
                match r {
                    Ok(r) => push_odom(&r.msg, &p, &tp, &mut state, &mut faults, period),
                    Err(e) => faults.odom_recv.hit(period, || e.to_string()),
                }
            }
            let Some(scan) = scan_in(&msg, &mut faults, period) else {
                continue;
            };
            if !mounts.contains_key(&scan.frame_id) {
                match tf.lookup(&p.base_frame, &scan.frame_id, Time::ZERO) {
                    Ok(mount) if state.set_lidar_mount(&scan.frame_id, mount) => {
                        log::info!(
                            "lidar {} at ({:.3}, {:.3}) m, {:.3} rad in {}",
                            scan.frame_id,
                            mount.x_m,
                            mount.y_m,
                            mount.yaw_rad,
                            p.base_frame
                        );
                        mounts.insert(scan.frame_id.clone(), mount);
                    }
                    Ok(mount) => {
                        faults.unknown_mount.hit(period, || {
                            format!("{} has a non-finite mount {mount:?}", scan.frame_id)
                        });
                        continue;
                    }
                    Err(e) => {
                        faults
                            .unknown_mount
                            .hit(period, || format!("{}: {e}", scan.frame_id));
                        continue;
                    }
                }
            }
            let out = update(&tp, &mut state, std::slice::from_ref(&scan));
            for (frame, reason) in &out.rejected {
                faults
                    .rejected_scan
                    .hit(period, || format!("{frame}: {}", reject_reason(reason)));
            }
            if out.scans_used == 0 {
                continue;
            }
            people_pub
                .publish(convert::people_to_msg(out.stamp, &odom_frame, &out.people))
                .await
                .context("cannot publish /people")?;
            published += 1;
            if let Some(mp) = &markers_pub
                && last_markers.is_none_or(|t| t.elapsed() >= marker_interval)
            {
                last_markers = Some(Instant::now());
                let array = markers(&odom_frame, &out, tp.people.person_radius_m);
                if let Err(e) = mp.publish(array).await {
                    log::warn!("markers not published: {e}");
                }
            }
            if let Some(every) = stats_every
                && last_stats.elapsed() >= every
            {
                last_stats = Instant::now();
                log_stats(&state, &faults, published);
            }
        }
        log_stats(&state, &faults, published);
        Ok(())
    })
}

fn push_odom(
    msg: &Odometry,
    p: &LegTrackerNodeParams,
    tp: &LegTrackerParams,
    state: &mut State,
    faults: &mut Faults,
    period: Duration,
) {
    match convert::odometry_from_msg(msg) {
        Ok(o) if o.frame_id == tp.odom_frame_id && o.child_frame_id == p.base_frame => {
            state.push_odometry(tp, o.stamp, o.pose);
        }
        Ok(o) => faults.odom_frames.hit(period, || {
            format!(
                "{} <- {} (expected {} <- {})",
                o.frame_id, o.child_frame_id, tp.odom_frame_id, p.base_frame
            )
        }),
        Err(e) => faults.bad_odom.hit(period, || e.to_string()),
    }
}

fn log_stats(state: &State, faults: &Faults, published: u64) {
    let s = state.stats();
    log::info!(
        "stats: people_published={published} scans_received={} scans_used={} \
         scans_unknown_frame={} scans_malformed={} scans_empty={} scans_without_odometry={} \
         scans_out_of_order={} beams_total={} beams_valid={} beams_nan={} beams_no_return={} \
         beams_negative_inf={} beams_too_close={} beams_too_far={} beams_self={} \
         beams_mixed_pixel={} odom_rejected_non_finite={} odom_out_of_order={} \
         tracks={} node: {}",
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
        state.tracker().tracks.len(),
        faults.summary()
    );
}
