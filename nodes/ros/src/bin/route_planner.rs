//! `route_planner`: the global route on a prior map, for goals far beyond the local maps.
//!
//! Loads a map in the ROS map_server format (`map_file`: YAML + PGM), publishes it on `/map`
//! (nav_msgs/OccupancyGrid, latched), follows `/goal_pose` (geometry_msgs/PoseStamped, map
//! frame) and the robot's pose from tf (`map -> base_link`), and publishes the route on
//! `/plan` (nav_msgs/Path, map frame, latched) whenever it plans: for a new goal, when the
//! robot strayed from the route, periodically if asked, and again after a failure. The
//! spatial-temporal planner takes its sub-goals along `/plan`. A failed plan publishes an empty
//! path (so no one follows a stale route) and logs why.
//!
//! `route_planner --ros-args --params-file params/route_planner.yaml -p map_file:=params/maps/test3_indoor.yaml`

use anyhow::{Context as _, bail};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use swan_common::params::{NodeParams, Violation, check_positive, check_range, check_range_int};
use swan_common::{DVec2, Pose2, Time};
use swan_msgs::geometry_msgs::PoseStamped;
use swan_msgs::nav_msgs::{OccupancyGrid, Path};
use swan_ros::{Qos, TfListener, convert};
use swan_route_planner::{CostGrid, PlanParams, ReplanParams, RoutePlanner, Update};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RoutePlannerParams {
    /// The prior map: a map_server YAML file (its image path is relative to it). A relative
    /// path is taken from the working directory.
    map_file: String,
    /// Fixed frame of the map, the goal and the route.
    map_frame: String,
    /// The robot's base frame (its pose comes from tf: map_frame -> base_frame).
    base_frame: String,
    /// How often the robot pose is checked against the route (ROS time), Hz.
    update_rate_hz: f64,
    /// Seconds of tf history kept, s.
    tf_history_s: f64,
    /// Inflation and search.
    plan: PlanParams,
    /// When to plan again.
    replan: ReplanParams,
}

impl Default for RoutePlannerParams {
    fn default() -> Self {
        Self {
            map_file: String::new(),
            map_frame: "map".into(),
            base_frame: "base_link".into(),
            update_rate_hz: 2.0,
            tf_history_s: 5.0,
            plan: PlanParams::default(),
            replan: ReplanParams::default(),
        }
    }
}

impl NodeParams for RoutePlannerParams {
    fn validate(&self) -> Result<(), Violation> {
        if self.map_file.is_empty() {
            return Err(Violation::new("map_file", "\"\"", "a map_server YAML file"));
        }
        for (key, frame) in [
            ("map_frame", &self.map_frame),
            ("base_frame", &self.base_frame),
        ] {
            if frame.is_empty() {
                return Err(Violation::new(key, "\"\"", "a frame name"));
            }
        }
        check_range("update_rate_hz", self.update_rate_hz, 0.1, 100.0)?;
        check_range("tf_history_s", self.tf_history_s, 0.5, 60.0)?;
        let p = &self.plan;
        check_range("plan.robot_radius_m", p.robot_radius_m, 0.0, 5.0)?;
        check_range("plan.clearance_m", p.clearance_m, 0.0, 10.0)?;
        check_range("plan.clearance_cost", p.clearance_cost, 0.0, 1000.0)?;
        check_range_int("plan.occupied_threshold", p.occupied_threshold, 1, 100)?;
        check_range("plan.snap_radius_m", p.snap_radius_m, 0.0, 10.0)?;
        check_range("plan.path_spacing_m", p.path_spacing_m, 0.01, 10.0)?;
        let r = &self.replan;
        check_positive("replan.goal_change_m", r.goal_change_m)?;
        check_positive("replan.stray_distance_m", r.stray_distance_m)?;
        check_range("replan.period_s", r.period_s, 0.0, 3600.0)?;
        check_range("replan.retry_s", r.retry_s, 0.01, 3600.0)
    }
}

fn path_msg(stamp: Time, frame: &str, route: &[DVec2]) -> Path {
    let poses = route
        .iter()
        .enumerate()
        .map(|(i, p)| {
            // Heading along the route; the last pose keeps the previous segment's heading.
            let (a, b) = match (route.get(i.wrapping_sub(1)), route.get(i + 1)) {
                (_, Some(next)) => (*p, *next),
                (Some(prev), None) => (*prev, *p),
                (None, None) => (*p, *p),
            };
            let d = b - a;
            let yaw = if d.length() > 0.0 {
                d.y.atan2(d.x)
            } else {
                0.0
            };
            convert::pose_stamped_to_msg(stamp, frame, &Pose2::new(p.x, p.y, yaw))
        })
        .collect();
    Path {
        header: convert::header(stamp, frame),
        poses,
    }
}

fn main() -> anyhow::Result<()> {
    let (ctx, p) = swan_ros::init::<RoutePlannerParams>("route_planner")?;
    if let Some(extra) = ctx.program_args().first() {
        bail!("unexpected argument `{extra}` (settings are params: -p name:=value)");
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
    let costs = CostGrid::new(grid, &p.plan);
    let mut planner = RoutePlanner::new(costs, p.replan.clone());

    ctx.run(|node| async move {
        let map_pub = node.publisher::<OccupancyGrid>("map", Qos::latched())?;
        let plan_pub = node.publisher::<Path>("plan", Qos::latched())?;
        let goals = node.subscription::<PoseStamped>("goal_pose", Qos::latched())?;
        let tf = TfListener::new(&node, p.tf_history_s)?;
        let shutdown = node.shutdown().clone();
        map_pub
            .publish(convert::grid_to_msg(node.now(), &planner.costs().grid))
            .await?;

        let mut rate = node.clock().rate(p.update_rate_hz)?;
        let mut goal: Option<DVec2> = None;
        let mut pose_warned = false;
        loop {
            tokio::select! {
                _ = shutdown.wait() => break,
                msg = goals.recv() => {
                    let r = msg?;
                    match convert::pose_stamped_from_msg(&r.msg) {
                        Ok((_, frame, pose)) if frame == p.map_frame || frame.is_empty() => {
                            goal = Some(pose.position());
                        }
                        Ok((stamp, frame, pose)) => match tf.lookup(&p.map_frame, &frame, stamp) {
                            Ok(t) => goal = Some(t.compose(&pose).position()),
                            Err(e) => log::warn!("goal in frame `{frame}` ignored: {e}"),
                        },
                        Err(e) => log::warn!("malformed /goal_pose ignored: {e}"),
                    }
                }
                tick = rate.tick() => {
                    if goal.is_none() {
                        continue;
                    }
                    let robot = match tf.lookup(&p.map_frame, &p.base_frame, tick.now) {
                        Ok(pose) => { pose_warned = false; pose.position() }
                        Err(e) => {
                            if !pose_warned {
                                log::warn!("no robot pose yet ({} -> {}): {e}", p.map_frame, p.base_frame);
                                pose_warned = true;
                            }
                            continue;
                        }
                    };
                    match planner.update(tick.now, robot, goal) {
                        Update::Keep => {}
                        Update::Planned { reason, route } => {
                            log::info!(
                                "route ({reason:?}): {:.1} m in {} poses",
                                swan_route_planner::plan::length_m(&route),
                                route.len()
                            );
                            plan_pub.publish(path_msg(tick.now, &p.map_frame, &route)).await?;
                        }
                        Update::Failed { reason, error } => {
                            log::warn!("no route ({reason:?}): {error}");
                            plan_pub.publish(path_msg(tick.now, &p.map_frame, &[])).await?;
                        }
                    }
                }
            }
        }
        Ok(())
    })
}
