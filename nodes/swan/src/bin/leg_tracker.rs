//! `leg_tracker`: two 2D lidars to tracked people with velocities, over DDS.
//!
//! A thin adapter around [`swan_leg_tracker::LegTrackerNode`] (mounts, odometry checks, one
//! update per scan, fault counters live there): it converts `/scan_front`, `/scan_rear`
//! (sensor_msgs/LaserScan) and `/odom` at the edge, takes the lidar mounts from `/tf_static`,
//! and publishes the confirmed tracks on `/people` (people_msgs/People, odom frame, stamped
//! with the scan that produced them; the body radius in tag `radius_m`) and rviz/Foxglove
//! markers on `/leg_tracker/markers` (visualization_msgs/MarkerArray). A scan whose
//! intensities do not match its ranges is used without its intensities.
//!
//! `leg_tracker --ros-args -p use_sim_time:=true -p tracker.tracking.confirm_hits:=4`

use anyhow::Context as _;
use std::time::{Duration, Instant};
use swan_common::{DVec2, Pose2, Scan, Time};
use swan_leg_tracker::{LegTrackerNode, LegTrackerNodeParams, Output};
use swan_msgs::builtin_interfaces::Duration as DurationMsg;
use swan_msgs::convert::{self, ConvertError};
use swan_msgs::geometry_msgs::{Point, Vector3};
use swan_msgs::nav_msgs::{OccupancyGrid, Odometry};
use swan_msgs::people_msgs::People;
use swan_msgs::sensor_msgs::LaserScan;
use swan_msgs::std_msgs::ColorRGBA;
use swan_msgs::visualization_msgs::{Marker, MarkerArray};
use swan_ros::{Qos, TfListener};

/// A wire scan into the core's type; a scan whose intensities disagree with its ranges keeps
/// its ranges (the core does not use intensities).
fn scan_in(msg: &LaserScan, node: &mut LegTrackerNode, now: Time) -> Option<Scan> {
    let frame = msg.header.frame_id.clone();
    match convert::scan_from_msg(msg) {
        Ok(s) => Some(s),
        Err(e @ ConvertError::IntensityCount { .. }) => {
            node.fault(now, "intensity_mismatch", || format!("{e} ({frame})"));
            let stripped = LaserScan {
                intensities: Vec::new(),
                ..msg.clone()
            };
            match convert::scan_from_msg(&stripped) {
                Ok(s) => Some(s),
                Err(e) => {
                    node.fault(now, "bad_scan", || format!("{e} ({frame})"));
                    None
                }
            }
        }
        Err(e) => {
            node.fault(now, "bad_scan", || format!("{e} ({frame})"));
            None
        }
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

const ABOUT: &str = "two 2D lidars to tracked people with velocities: /scan_front, \
/scan_rear, /odom and /tf_static in; /people and /leg_tracker/markers out \
(docs/nodes/leg_tracker.md)";

fn main() -> std::process::ExitCode {
    swan_ros::main("leg_tracker", run)
}

fn run() -> anyhow::Result<()> {
    let (ctx, p) = swan_ros::init::<LegTrackerNodeParams>("leg_tracker", ABOUT)?;
    ctx.no_program_args()?;
    let mut node = LegTrackerNode::new(p.clone()).context("cannot load the leg classifier")?;
    let tp = &p.tracker;
    log::info!(
        "leg classifier: {}",
        if tp.classifier.model_path.is_empty() {
            "the model built into this binary".to_string()
        } else {
            tp.classifier.model_path.clone()
        }
    );
    let marker_interval = Duration::from_secs_f64(1.0 / p.markers_rate_hz);
    let radius_m = tp.people.person_radius_m;
    let odom_frame = tp.odom_frame_id.clone();

    ctx.run(|ros| async move {
        let scans = [
            ros.subscription::<LaserScan>("scan_front", Qos::sensor_data())?,
            ros.subscription::<LaserScan>("scan_rear", Qos::sensor_data())?,
        ];
        let odom = ros.subscription::<Odometry>("odom", Qos::reliable().with_depth(100))?;
        // The route planner's prior map (latched): legs on its occupied cells are structure.
        let map = ros.subscription::<OccupancyGrid>("map", Qos::latched())?;
        let tf = TfListener::new(&ros, 2.0)?;
        let people_pub = ros.publisher::<People>("people", Qos::reliable())?;
        let markers_pub = if p.publish_markers {
            Some(ros.publisher::<MarkerArray>("leg_tracker/markers", Qos::reliable())?)
        } else {
            None
        };
        let shutdown = ros.shutdown().clone();
        let clock = ros.clock().clone();
        let mut last_markers: Option<Instant> = None;
        let mut last_stats = Instant::now();
        let stats_every =
            (p.stats_period_s > 0.0).then(|| Duration::from_secs_f64(p.stats_period_s));
        log::info!(
            "tracking people in {} from {} and {}",
            odom_frame,
            ros.resolve_topic("scan_front"),
            ros.resolve_topic("scan_rear")
        );
        let push_odom =
            |node: &mut LegTrackerNode,
             r: Result<swan_ros::Received<Odometry>, swan_ros::RecvError>| {
                let now = clock.now();
                match r {
                    Ok(r) => match convert::odometry_from_msg(&r.msg) {
                        Ok(o) => node.on_odom(now, &o),
                        Err(e) => node.fault(now, "bad_odom", || e.to_string()),
                    },
                    Err(e) => node.fault(now, "odom_recv", || e.to_string()),
                }
            };

        loop {
            let received = tokio::select! {
                _ = shutdown.wait() => break,
                r = odom.recv() => {
                    push_odom(&mut node, r);
                    continue;
                }
                r = map.recv() => {
                    let now = clock.now();
                    match r.map_err(|e| e.to_string()).and_then(|r| {
                        convert::grid_from_msg(&r.msg).map_err(|e| e.to_string())
                    }) {
                        Ok((_, grid)) => {
                            log::info!(
                                "prior map {} x {} cells at {} m in {}",
                                grid.width,
                                grid.height,
                                grid.resolution_m,
                                grid.frame_id
                            );
                            node.on_map(grid);
                        }
                        Err(e) => node.fault(now, "bad_map", || e),
                    }
                    continue;
                }
                r = scans[0].recv() => r,
                r = scans[1].recv() => r,
            };
            let now = clock.now();
            let msg = match received {
                Ok(r) => r.msg,
                Err(e) => {
                    node.fault(now, "scan_recv", || e.to_string());
                    continue;
                }
            };
            // Odometry that arrived with the scan first, so the scan's beams can be placed.
            while let Some(r) = odom.try_recv().transpose() {
                push_odom(&mut node, r);
            }
            let Some(scan) = scan_in(&msg, &mut node, now) else {
                continue;
            };
            let Some(out) = node.on_scan(now, &scan, &tf) else {
                continue;
            };
            people_pub
                .publish(convert::people_to_msg(out.stamp, &odom_frame, &out.people))
                .await
                .context("cannot publish /people")?;
            if let Some(mp) = &markers_pub
                && last_markers.is_none_or(|t| t.elapsed() >= marker_interval)
            {
                last_markers = Some(Instant::now());
                if let Err(e) = mp.publish(markers(&odom_frame, &out, radius_m)).await {
                    log::warn!("markers not published: {e}");
                }
            }
            if let Some(every) = stats_every
                && last_stats.elapsed() >= every
            {
                last_stats = Instant::now();
                log::info!("stats: {}", node.stats_line());
            }
        }
        log::info!("stats: {}", node.stats_line());
        Ok(())
    })
}
