//! `route_planner`: the global route on a prior map, for goals far beyond the local maps.
//!
//! A thin adapter around [`swan_route_planner::RoutePlannerNode`]: it loads the map in the ROS
//! map_server format (`map_file`: YAML + PGM), publishes it on `/map` (nav_msgs/OccupancyGrid,
//! latched), converts `/goal_pose` at the edge, cycles the node at `update_rate_hz` with tf
//! (`map -> base_link`), and publishes the route on `/plan` (nav_msgs/Path, map frame,
//! latched) whenever it plans; a failed plan publishes an empty path (so no one follows a
//! stale route). The spatial-temporal planner takes its sub-goals along `/plan`.
//!
//! `route_planner --ros-args --params-file params/route_planner.yaml -p map_file:=params/maps/test3_indoor.yaml`

use anyhow::Context as _;
use std::path::PathBuf;
use swan_common::{DVec2, Time};
use swan_msgs::convert;
use swan_msgs::geometry_msgs::PoseStamped;
use swan_msgs::nav_msgs::{OccupancyGrid, Path};
use swan_ros::{Qos, TfListener};
use swan_route_planner::node::route_poses;
use swan_route_planner::{RoutePlannerNode, RoutePlannerParams, Update};

const ABOUT: &str = "the global route on a prior map (map_server format): /goal_pose and /tf \
in; /plan and /map out (docs/nodes/route_planner.md)";

fn path_msg(stamp: Time, frame: &str, route: &[DVec2]) -> Path {
    Path {
        header: convert::header(stamp, frame),
        poses: route_poses(route)
            .iter()
            .map(|p| convert::pose_stamped_to_msg(stamp, frame, p))
            .collect(),
    }
}

fn main() -> std::process::ExitCode {
    swan_ros::main("route_planner", run)
}

fn run() -> anyhow::Result<()> {
    let (ctx, p) = swan_ros::init::<RoutePlannerParams>("route_planner", ABOUT)?;
    ctx.no_program_args()?;
    if p.map_file.is_empty() {
        anyhow::bail!("no prior map: give the param map_file (a map_server YAML file)");
    }
    let map_path = PathBuf::from(&p.map_file);
    let grid = swan_route_planner::load_map(&map_path, &p.map_frame).with_context(|| {
        format!(
            "cannot load the prior map (param map_file = {})",
            p.map_file
        )
    })?;
    log::info!(
        "map {}: {} x {} cells at {} m, origin ({:.2}, {:.2})",
        map_path.display(),
        grid.width,
        grid.height,
        grid.resolution_m,
        grid.origin_m.x,
        grid.origin_m.y
    );
    let frame = p.map_frame.clone();
    let (rate_hz, tf_history_s) = (p.update_rate_hz, p.tf_history_s);
    let mut node = RoutePlannerNode::new(p, grid);

    ctx.run(|ros| async move {
        let map_pub = ros.publisher::<OccupancyGrid>("map", Qos::latched())?;
        let plan_pub = ros.publisher::<Path>("plan", Qos::latched())?;
        let goals = ros.subscription::<PoseStamped>("goal_pose", Qos::latched())?;
        let tf = TfListener::new(&ros, tf_history_s)?;
        let shutdown = ros.shutdown().clone();
        map_pub
            .publish(convert::grid_to_msg(ros.now(), node.map()))
            .await?;
        let mut rate = ros.clock().rate(rate_hz)?;
        loop {
            tokio::select! {
                _ = shutdown.wait() => break,
                msg = goals.recv() => match msg.map_err(anyhow::Error::from).and_then(|r| Ok(convert::pose_stamped_from_msg(&r.msg)?)) {
                    Ok((stamp, frame_id, pose)) => node.on_goal(stamp, &frame_id, pose, &tf),
                    Err(e) => log::warn!("malformed /goal_pose ignored: {e}"),
                },
                tick = rate.tick() => match node.cycle(tick.now, &tf) {
                    Update::Keep => {}
                    Update::Planned { route, .. } => {
                        plan_pub.publish(path_msg(tick.now, &frame, &route)).await?;
                    }
                    Update::Failed { .. } => {
                        plan_pub.publish(path_msg(tick.now, &frame, &[])).await?;
                    }
                },
            }
        }
        Ok(())
    })
}
