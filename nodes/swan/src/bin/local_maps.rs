//! `local_maps`: the rolling local costmap for the planner and the weight policy's two 50 x 50
//! observation maps, from both lidars, the robot's pose, tracked people and the previous plan.
//!
//! A thin adapter around [`swan_local_maps::LocalMapsNode`] (scan pairing, freshness, frames
//! and counters live there): it converts `/scan_front`, `/scan_rear` (sensor_msgs/LaserScan,
//! best effort), `/people` (remap it to `/sim/people` for ground-truth perception) and
//! `/st_planner/trajectory` at the edge, takes the robot pose and the mounts from `/tf` and
//! `/tf_static`, and publishes each cycle's `/local_costmap`, `/weight_policy/static_map` and
//! `/weight_policy/people_map` (nav_msgs/OccupancyGrid, odom frame).
//!
//! `local_maps --ros-args -p use_sim_time:=true -r /people:=/sim/people`

use std::time::{Duration, Instant};

use swan_local_maps::{LocalMapsNode, LocalMapsNodeParams};
use swan_msgs::convert;
use swan_msgs::nav_msgs::OccupancyGrid;
use swan_msgs::people_msgs::People;
use swan_msgs::sensor_msgs::LaserScan;
use swan_msgs::swan_msgs::PolyTrajectory as TrajectoryMsg;
use swan_ros::usage::usage_line;
use swan_ros::{Qos, TfListener};

const ABOUT: &str = "the rolling local costmap and the weight policy's 50 x 50 maps: \
/scan_front, /scan_rear, /tf, /people and /st_planner/trajectory in; /local_costmap, \
/weight_policy/static_map and /weight_policy/people_map out (docs/nodes/local_maps.md)";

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

fn main() -> std::process::ExitCode {
    swan_ros::main("local_maps", run)
}

fn run() -> anyhow::Result<()> {
    let (ctx, p) = swan_ros::init::<LocalMapsNodeParams>("local_maps", ABOUT)?;
    ctx.no_program_args()?;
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
        let interval = Duration::from_secs_f64(p.log_interval_s);
        let radius = p.default_person_radius_m;
        log::info!(
            "local maps: {} in `{}`, {} m x {} m at {} m; lidars {}",
            ros.resolve_topic("local_costmap"),
            p.maps.frame_id,
            p.maps.costmap.width_m,
            p.maps.costmap.height_m,
            p.maps.costmap.resolution_m,
            p.scan_topics.join(", ")
        );
        let mut node = LocalMapsNode::new(p);
        let started = Instant::now();
        let wall_s = || started.elapsed().as_secs_f64();
        let mut status_at = Instant::now();
        let mut update_s = 0.0;
        loop {
            // While scans wait for their transforms, look again every few milliseconds.
            let retry = tokio::time::sleep(Duration::from_millis(5));
            let now = ros.clock().now();
            tokio::select! {
                _ = shutdown.wait() => break,
                input = rx.recv() => match input {
                    Some(Input::Scan(lidar, msg)) => match convert::scan_from_msg(&msg) {
                        Ok(scan) => node.on_scan(now, wall_s(), lidar, scan),
                        Err(e) => node.reject(now, "scans_malformed", e),
                    },
                    Some(Input::People(msg)) => {
                        let (people, dropped) = convert::people_from_msg(&msg, radius);
                        node.on_people(now, &people, dropped, &tf);
                    }
                    Some(Input::Trajectory(msg)) => match convert::trajectory_from_msg(&msg) {
                        Ok((stamp, frame, t)) => node.on_trajectory(now, stamp, &frame, t),
                        Err(e) => node.reject_trajectory(now, e),
                    },
                    Some(Input::Bad(e)) => node.reject(now, "recv_errors", e),
                    None => break,
                },
                _ = retry, if node.has_pending() => {}
            }
            if !node.has_pending() {
                continue;
            }
            let t0 = Instant::now();
            let done = node.resolve(ros.clock().now(), wall_s(), &tf);
            update_s += t0.elapsed().as_secs_f64();
            for maps in done {
                costmap_pub
                    .publish(convert::grid_to_msg(maps.stamp, &maps.costmap))
                    .await?;
                static_pub
                    .publish(convert::grid_to_msg(maps.stamp, &maps.static_map))
                    .await?;
                people_pub
                    .publish(convert::grid_to_msg(maps.stamp, &maps.people_map))
                    .await?;
            }
            if status_at.elapsed() >= interval {
                status_at = Instant::now();
                log::debug!("{}", summary(&node, update_s, started));
            }
        }
        for t in &tasks {
            t.abort();
        }
        log::info!("local maps done: {}", summary(&node, update_s, started));
        Ok(())
    })
}

/// The node's counters, the update step's mean wall time and the process's CPU and memory,
/// as `key=value` words (the DDS tests read them).
fn summary(node: &LocalMapsNode, update_s: f64, started: Instant) -> String {
    let updates = node.totals().updates;
    let usage = swan_ros::usage::process_usage();
    format!(
        "{} update_ms_mean={:.3} process_cpu_s={:.3} rss_mb={:.1} ({})",
        node.summary(),
        if updates > 0 {
            1e3 * update_s / updates as f64
        } else {
            0.0
        },
        usage.map_or(f64::NAN, |u| u.cpu_s),
        usage.map_or(f64::NAN, |u| u.rss_bytes as f64 / 1e6),
        usage_line(started)
    )
}
