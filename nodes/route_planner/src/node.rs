//! The `route_planner` node's behaviour, message-free: the goal (in any frame tf can place in
//! the map frame), the robot's pose from tf each cycle, and when to plan the route again. The
//! DDS binary and the in-process stack drive this one object.

use glam::DVec2;
use serde::{Deserialize, Serialize};
use swan_common::params::{NodeParams, Violation, check_positive, check_range, check_range_int};
use swan_common::{GridMap, Pose2, Time, Transforms};

use crate::{CostGrid, PlanParams, ReplanParams, RoutePlanner, Update};

/// The `route_planner` node's params: exactly its section of `params/route_planner.yaml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RoutePlannerParams {
    /// The prior map: a map_server YAML file (its image path is relative to it). A relative
    /// path is taken from the working directory. The node needs one to start; in process the
    /// stack gives the route planner the scene's prior map instead.
    pub map_file: String,
    /// Fixed frame of the map, the goal and the route.
    pub map_frame: String,
    /// The robot's base frame (its pose comes from tf: map_frame -> base_frame).
    pub base_frame: String,
    /// How often the robot pose is checked against the route (ROS time), Hz.
    pub update_rate_hz: f64,
    /// Seconds of tf history kept, s.
    pub tf_history_s: f64,
    /// Inflation and search.
    pub plan: PlanParams,
    /// When to plan again.
    pub replan: ReplanParams,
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

/// The node's state between cycles.
#[derive(Debug, Clone)]
pub struct RoutePlannerNode {
    p: RoutePlannerParams,
    planner: RoutePlanner,
    goal: Option<DVec2>,
    pose_warned: bool,
}

impl RoutePlannerNode {
    /// The node on a prior map (in `map_frame`).
    pub fn new(p: RoutePlannerParams, map: GridMap<i8>) -> Self {
        let costs = CostGrid::new(map, &p.plan);
        Self {
            planner: RoutePlanner::new(costs, p.replan.clone()),
            goal: None,
            pose_warned: false,
            p,
        }
    }

    pub fn params(&self) -> &RoutePlannerParams {
        &self.p
    }

    /// The prior map (for `/map`).
    pub fn map(&self) -> &GridMap<i8> {
        &self.planner.costs().grid
    }

    /// The current route (empty before the first plan and after a failure).
    pub fn route(&self) -> &[DVec2] {
        self.planner.route()
    }

    /// A goal pose stamped `stamp` in `frame_id` (empty: the map frame).
    pub fn on_goal(&mut self, stamp: Time, frame_id: &str, pose: Pose2, tf: &dyn Transforms) {
        if frame_id == self.p.map_frame || frame_id.is_empty() {
            self.goal = Some(pose.position());
            return;
        }
        match tf.lookup(&self.p.map_frame, frame_id, stamp) {
            Ok(t) => self.goal = Some(t.compose(&pose).position()),
            Err(e) => log::warn!("goal in frame `{frame_id}` ignored: {e}"),
        }
    }

    /// One cycle (the node's `update_rate_hz`): a new route, a failure (publish an empty path so
    /// no one follows a stale route), or nothing to do.
    pub fn cycle(&mut self, now: Time, tf: &dyn Transforms) -> Update {
        if self.goal.is_none() {
            return Update::Keep;
        }
        let robot = match tf.lookup(&self.p.map_frame, &self.p.base_frame, now) {
            Ok(pose) => {
                self.pose_warned = false;
                pose.position()
            }
            Err(e) => {
                if !self.pose_warned {
                    log::warn!(
                        "no robot pose yet ({} -> {}): {e}",
                        self.p.map_frame,
                        self.p.base_frame
                    );
                    self.pose_warned = true;
                }
                return Update::Keep;
            }
        };
        let update = self.planner.update(now, robot, self.goal);
        match &update {
            Update::Keep => {}
            Update::Planned { reason, route } => log::info!(
                "route ({reason:?}): {:.1} m in {} poses",
                crate::plan::length_m(route),
                route.len()
            ),
            Update::Failed { reason, error } => log::warn!("no route ({reason:?}): {error}"),
        }
        update
    }
}

/// Poses along a route for `/plan`: heading along the route, the last pose keeping the
/// previous segment's heading.
pub fn route_poses(route: &[DVec2]) -> Vec<Pose2> {
    route
        .iter()
        .enumerate()
        .map(|(i, p)| {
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
            Pose2::new(p.x, p.y, yaw)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use swan_common::TfTree;
    use swan_common::grid::occupancy::FREE;

    fn t(s: f64) -> Time {
        Time::from_secs_f64(s)
    }

    fn tf(robot: Pose2) -> TfTree {
        let mut tf = TfTree::new(10.0, 0.5);
        tf.insert("map", "odom", t(0.0), Pose2::new(1.0, 0.0, 0.0), true)
            .expect("test input");
        tf.insert("odom", "base_link", t(0.0), robot, false)
            .expect("test input");
        tf
    }

    fn node() -> RoutePlannerNode {
        let map = GridMap::new("map", DVec2::ZERO, 0.1, 100, 50, FREE);
        RoutePlannerNode::new(
            RoutePlannerParams {
                map_file: "unused".into(),
                ..Default::default()
            },
            map,
        )
    }

    #[test]
    fn plans_from_the_robot_pose_in_tf_to_a_goal_in_any_known_frame() {
        let mut n = node();
        let tf = tf(Pose2::new(0.5, 2.0, 0.0));
        assert_eq!(n.cycle(t(0.0), &tf), Update::Keep, "no goal");
        // A goal in `odom` (1 m behind `map`): 8 m along x in the map.
        n.on_goal(t(0.0), "odom", Pose2::new(7.0, 2.0, 0.0), &tf);
        let Update::Planned { route, .. } = n.cycle(t(0.0), &tf) else {
            panic!("a route");
        };
        assert!(
            (route[0] - DVec2::new(1.5, 2.0)).length() < 0.2,
            "{:?}",
            route[0]
        );
        let end = *route.last().expect("points");
        assert!((end - DVec2::new(8.0, 2.0)).length() < 0.2, "{end:?}");
        assert_eq!(n.cycle(t(0.5), &tf), Update::Keep);
        n.on_goal(t(0.5), "nowhere", Pose2::new(1.0, 1.0, 0.0), &tf);
        assert_eq!(
            n.cycle(t(1.0), &tf),
            Update::Keep,
            "the unknown frame's goal is ignored"
        );
        let poses = route_poses(&route);
        assert_eq!(poses.len(), route.len());
        assert!(poses.iter().all(|p| p.yaw_rad.abs() < 0.3));
    }

    #[test]
    fn without_a_robot_pose_nothing_is_planned() {
        let mut n = node();
        let empty = TfTree::new(10.0, 0.5);
        n.on_goal(t(0.0), "map", Pose2::new(5.0, 2.0, 0.0), &empty);
        assert_eq!(n.cycle(t(0.0), &empty), Update::Keep);
    }
}
