//! `st_planner`: the spatial-temporal trajectory planner over DDS.
//!
//! A thin adapter around [`swan_st_planner::StPlannerNode`] (holds, weights, goals and status
//! live there): it converts `/local_costmap`, `/people`, `/odom`, `/st_planner/weights` and the
//! goal (`/goal_pose`, or a global path on `/plan`) at the edge, cycles the node at `rate_hz`
//! of ROS time and at once on new weights, and publishes `/st_planner/trajectory`
//! (swan_msgs/PolyTrajectory, odom frame), `/st_planner/path` (nav_msgs/Path sampled from it,
//! for rviz) and `/st_planner/status`. Bad messages are counted and logged, never fatal.
//!
//! `st_planner --ros-args --params-file params/st_planner.yaml -p use_sim_time:=true`

use std::time::Instant;

use swan_common::{DVec2, Time};
use swan_msgs::convert;
use swan_msgs::geometry_msgs::PoseStamped;
use swan_msgs::nav_msgs::{OccupancyGrid, Odometry, Path};
use swan_msgs::people_msgs::People;
use swan_msgs::swan_msgs::{
    PlannerStatus as StatusMsg, PlannerWeights as WeightsMsg, PolyTrajectory as TrajectoryMsg,
};
use swan_ros::rematch::{Rematch, renew};
use swan_ros::{Qos, TfListener};
use swan_st_planner::node::sample_poses;
use swan_st_planner::{StPlannerNode, StPlannerNodeParams};

fn on_plan(node: &mut StPlannerNode, now: Time, m: &Path) {
    let frame = if m.header.frame_id.is_empty() {
        m.poses
            .first()
            .map(|p| p.header.frame_id.clone())
            .unwrap_or_default()
    } else {
        m.header.frame_id.clone()
    };
    let points = m
        .poses
        .iter()
        .map(|p| DVec2::new(p.pose.position.x, p.pose.position.y))
        .collect();
    node.on_plan(now, &frame, points);
}

const ABOUT: &str = "the spatial-temporal trajectory planner: /local_costmap, /people, /odom, \
/st_planner/weights and /goal_pose or /plan in; /st_planner/trajectory, /st_planner/path and \
/st_planner/status out (docs/nodes/st_planner.md)";

fn main() -> std::process::ExitCode {
    swan_ros::main("st_planner", run)
}

fn run() -> anyhow::Result<()> {
    let (ctx, p) = swan_ros::init::<StPlannerNodeParams>("st_planner", ABOUT)?;
    ctx.no_program_args()?;
    ctx.run(|ros| async move {
        let costmap =
            ros.subscription::<OccupancyGrid>("local_costmap", Qos::reliable().with_depth(2))?;
        let people = ros.subscription::<People>("people", Qos::reliable())?;
        // Best effort reads both best-effort and reliable odometry writers.
        let odom = ros.subscription::<Odometry>("odom", Qos::sensor_data().with_depth(10))?;
        let weights_topic = "st_planner/weights";
        let mut weights = ros.subscription::<WeightsMsg>(weights_topic, Qos::reliable())?;
        let mut rematch = Rematch::new(p.renew_after_rediscovery);
        // Goals and paths come latched (the simulator, a route planner) or volatile (rviz):
        // a latched reader gets the former's last sample, a volatile one the latter.
        let goals = [
            ros.subscription::<PoseStamped>("goal_pose", Qos::latched())?,
            ros.subscription::<PoseStamped>("goal_pose", Qos::reliable())?,
        ];
        let plans = [
            ros.subscription::<Path>("plan", Qos::latched())?,
            ros.subscription::<Path>("plan", Qos::reliable())?,
        ];
        let traj_pub = ros.publisher::<TrajectoryMsg>("st_planner/trajectory", Qos::reliable())?;
        let path_pub = ros.publisher::<Path>("st_planner/path", Qos::reliable())?;
        let status_pub = ros.publisher::<StatusMsg>("st_planner/status", Qos::reliable())?;
        let tf = TfListener::new(&ros, p.tf_history_s)?;
        let clock = ros.clock().clone();
        let mut rate = clock.rate(p.rate_hz)?;
        let shutdown = ros.shutdown().clone();
        let frame = p.odom_frame.clone();
        let dt = p.path_sample_dt_s;
        let radius = p.default_person_radius_m;
        let mut node = StPlannerNode::new(p);
        let started = Instant::now();
        node.set_stopwatch(Box::new(move || started.elapsed().as_secs_f64()));
        let mut last_goal_msgs: [Option<PoseStamped>; 2] = [None, None];
        let mut last_plan_msgs: [Option<Path>; 2] = [None, None];
        loop {
            let deadline = node.weights_deadline();
            let run = tokio::select! {
                _ = shutdown.wait() => break,
                tick = rate.tick() => {
                    if tick.jumped_back {
                        node.on_time_jump(tick.now);
                    }
                    true
                }
                r = weights.recv() => {
                    let now = clock.now();
                    match r.map_err(anyhow::Error::from).and_then(|r| Ok(convert::weights_from_msg(&r.msg)?)) {
                        // New weights replan at once; repeated ones wait for the tick.
                        Ok((stamp, w)) => node.on_weights(now, stamp, &w),
                        Err(e) => { node.reject(now, "weights", e); false }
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
            odom.drain_into(&mut node, |n,m| {
                match convert::odometry_from_msg(&m) {
                    Ok(o) => n.on_odom(now, &o),
                    Err(e) => n.reject(now, "odom", e),
                }
            }, |n, e| n.reject(now, "odom", e));
            costmap.drain_into(&mut node, |n,m| {
                match convert::grid_from_msg(&m) {
                    Ok((_, g)) => n.on_costmap(now, g),
                    Err(e) => n.reject(now, "costmap", e),
                }
            }, |n, e| n.reject(now, "costmap", e));
            people.drain_into(&mut node, |n,m| {
                let (people, dropped) = convert::people_from_msg(&m, radius);
                n.on_people(now, &people, dropped, &tf);
            }, |n, e| n.reject(now, "people", e));
            weights.drain_into(&mut node, |n,m| {
                match convert::weights_from_msg(&m) {
                    Ok((stamp, w)) => {
                        n.on_weights(now, stamp, &w);
                    }
                    Err(e) => n.reject(now, "weights", e),
                }
            }, |n, e| n.reject(now, "weights", e));
            // The same goal can come on both readers: only a different one is new.
            for (i, sub) in goals.iter().enumerate() {
                sub.drain_into(&mut node, |n,m| {
                    if last_goal_msgs.iter().all(|g| g.as_ref() != Some(&m)) {
                        match convert::pose_stamped_from_msg(&m) {
                            Ok((_, frame_id, pose)) => n.on_goal(now, &frame_id, pose),
                            Err(e) => n.reject(now, "goal", e),
                        }
                    }
                    last_goal_msgs[i] = Some(m);
                }, |n, e| n.reject(now, "goal", e));
            }
            for (i, sub) in plans.iter().enumerate() {
                sub.drain_into(&mut node, |n,m| {
                    if last_plan_msgs.iter().all(|g| g.as_ref() != Some(&m)) {
                        on_plan(n, now, &m);
                    }
                    last_plan_msgs[i] = Some(m);
                }, |n, e| n.reject(now, "plan", e));
            }
            let out = node.cycle(now, &tf);
            if let Some(t) = &out.trajectory {
                traj_pub
                    .publish(convert::trajectory_to_msg(now, &frame, t))
                    .await?;
                let yaw = node.robot_pose().map_or(0.0, |p| p.yaw_rad);
                let poses = sample_poses(t, dt, yaw)
                    .iter()
                    .map(|(stamp, pose)| convert::pose_stamped_to_msg(*stamp, &frame, pose))
                    .collect();
                path_pub
                    .publish(Path {
                        header: convert::header(now, &frame),
                        poses,
                    })
                    .await?;
            }
            if let Some(s) = &out.status {
                status_pub.publish(swan::edge::status_to_msg(s, &frame)).await?;
            }
            if renew(
                &mut rematch,
                "the weights subscription",
                &mut weights,
                || ros.subscription::<WeightsMsg>(weights_topic, Qos::reliable()),
            ) {
                node.resubscribed();
            }
        }
        Ok(())
    })
}
