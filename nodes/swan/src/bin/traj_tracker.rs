//! `traj_tracker`: follows the planner's trajectory with the MPC of `swan_traj_tracker` and
//! stops for obstacles the two lidars see, independently of the plan.
//!
//! A thin adapter around [`swan_traj_tracker::TrajTrackerNode`] (the newest inputs, lidar
//! coverage, the people limit's inputs and the counters live there): every cycle at
//! `tracker.rate_hz` of ROS time it converts what arrived on `/st_planner/trajectory`, `/odom`,
//! `/scan_front`, `/scan_rear` (mounts from `/tf_static`) and `/people`, cycles the node, and
//! publishes `/cmd_vel` (geometry_msgs/Twist) and the reference point it tracks on
//! `/traj_tracker/reference` (geometry_msgs/PoseStamped).
//!
//! `traj_tracker --ros-args --params-file params/traj_tracker.yaml -p use_sim_time:=true`

use std::time::Instant;

use swan_msgs::convert;
use swan_msgs::geometry_msgs::{PoseStamped, Twist};
use swan_msgs::nav_msgs::Odometry as OdometryMsg;
use swan_msgs::people_msgs::People;
use swan_msgs::sensor_msgs::LaserScan;
use swan_msgs::swan_msgs::PolyTrajectory as TrajectoryMsg;
use swan_ros::usage::usage_line;
use swan_ros::{Qos, TfListener};
use swan_traj_tracker::{TrajTrackerNode, TrajTrackerNodeParams};

const ABOUT: &str = "the trajectory tracker (MPC) and safety stop: /st_planner/trajectory, \
/odom, /scan_front, /scan_rear and /people in; /cmd_vel and /traj_tracker/reference out \
(docs/nodes/traj_tracker.md)";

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

fn micros(since: Instant) -> u32 {
    since.elapsed().as_micros().min(u128::from(u32::MAX)) as u32
}

fn main() -> std::process::ExitCode {
    swan_ros::main("traj_tracker", run)
}

fn run() -> anyhow::Result<()> {
    let (ctx, p) = swan_ros::init::<TrajTrackerNodeParams>("traj_tracker", ABOUT)?;
    ctx.no_program_args()?;
    ctx.run(|ros| async move {
        let traj_sub =
            ros.subscription::<TrajectoryMsg>("st_planner/trajectory", Qos::reliable())?;
        let odom_sub = ros.subscription::<OdometryMsg>("odom", Qos::reliable().with_depth(50))?;
        let scan_subs = [
            ros.subscription::<LaserScan>("scan_front", Qos::sensor_data())?,
            ros.subscription::<LaserScan>("scan_rear", Qos::sensor_data())?,
        ];
        let people_sub = ros.subscription::<People>("people", Qos::reliable())?;
        let cmd_pub = ros.publisher::<Twist>("cmd_vel", Qos::reliable())?;
        let ref_pub = ros.publisher::<PoseStamped>("traj_tracker/reference", Qos::reliable())?;
        let tf = TfListener::new(&ros, 2.0)?;
        let clock = ros.clock().clone();
        let mut rate = clock.rate(p.tracker.rate_hz)?;
        let shutdown = ros.shutdown().clone();
        let frame = p.odom_frame.clone();
        let radius = p.default_person_radius_m;
        let stats_interval_s = p.stats_interval_s;
        log::info!(
            "tracking at {} Hz ({:?}); trajectories in `{}`",
            p.tracker.rate_hz,
            p.tracker.drive,
            p.odom_frame
        );
        let mut node = TrajTrackerNode::new(p);
        let mut timings = Timings::default();
        let mut last_stats = Instant::now();
        let started_at = Instant::now();

        loop {
            let tick = tokio::select! {
                _ = shutdown.wait() => break,
                tick = rate.tick() => tick,
            };
            let started = Instant::now();
            let now = tick.now;
            if tick.jumped_back {
                node.on_time_jump();
            }
            traj_sub.drain_into(
                &mut node,
                |n, m| match convert::trajectory_from_msg(&m) {
                    Ok((_, frame_id, t)) => n.on_trajectory(now, &frame_id, t),
                    Err(e) => n.reject(now, "trajectories_malformed", e),
                },
                |n, e| n.reject(now, "undecodable", e),
            );
            odom_sub.drain_into(
                &mut node,
                |n, m| match convert::odometry_from_msg(&m) {
                    Ok(o) => n.on_odom(now, &o),
                    Err(e) => n.reject_odom(now, convert::time_from_msg(&m.header.stamp), e),
                },
                |n, e| n.reject(now, "undecodable", e),
            );
            for (k, sub) in scan_subs.iter().enumerate() {
                sub.drain_into(
                    &mut node,
                    |n, m| match convert::scan_from_msg(&m) {
                        Ok(scan) => n.on_scan(now, k, &scan, &tf),
                        Err(e) => n.reject(now, "scans_malformed", e),
                    },
                    |n, e| n.reject(now, "undecodable", e),
                );
            }
            people_sub.drain_into(
                &mut node,
                |n, m| {
                    let (people, dropped) = convert::people_from_msg(&m, radius);
                    n.on_people(now, &people, dropped);
                },
                |n, e| n.reject(now, "undecodable", e),
            );

            let t0 = Instant::now();
            let c = node.cycle(now);
            let update_us = micros(t0);
            let mut twist = Twist::default();
            twist.linear.x = c.output.cmd_vel.linear_x_mps;
            twist.angular.z = c.output.cmd_vel.angular_z_radps;
            if let Err(e) = cmd_pub.publish(twist).await {
                node.reject(now, "cmd_publish", format!("cannot publish /cmd_vel: {e}"));
            }
            timings.cycle_us.push(micros(started));
            timings.update_us.push(update_us);
            if let Some(pose) = &c.reference
                && let Err(e) = ref_pub
                    .publish(convert::pose_stamped_to_msg(now, &frame, pose))
                    .await
            {
                node.reject(
                    now,
                    "ref_publish",
                    format!("cannot publish the reference: {e}"),
                );
            }
            if stats_interval_s > 0.0 && last_stats.elapsed().as_secs_f64() >= stats_interval_s {
                last_stats = Instant::now();
                log::info!(
                    "stats: {}; {}; core {:?}; edge {}",
                    timings.line(),
                    usage_line(started_at),
                    node.core_counters(),
                    node.counters().describe()
                );
            }
        }
        log::info!(
            "stopped after {} cycles; last window {}; {}; core {:?}; edge {}",
            node.cycles(),
            timings.line(),
            usage_line(started_at),
            node.core_counters(),
            node.counters().describe()
        );
        Ok(())
    })
}
