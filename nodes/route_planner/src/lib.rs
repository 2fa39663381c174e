//! Swan's route planner core: a global path on a prior map, no middleware.
//!
//! [`map::load_map`] reads a ROS `map_server` map (YAML + PGM); [`plan::CostGrid`] inflates it by
//! the robot radius and plans A* with line-of-sight shortening; [`RoutePlanner`] is the step
//! function the `route_planner` node calls with the robot pose and the goal, deciding when to
//! replan (a new goal, a robot that strayed from the route, a periodic refresh).

pub mod map;
pub mod node;
pub mod plan;

use glam::DVec2;
use serde::{Deserialize, Serialize};
use swan_common::Time;

pub use map::{MapError, load_map};
pub use node::{RoutePlannerNode, RoutePlannerParams};
pub use plan::{CostGrid, PlanError, PlanParams};

/// When the route is planned again.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReplanParams {
    /// A goal that moved farther than this from the planned one is a new goal, m.
    pub goal_change_m: f64,
    /// The robot farther than this from the route has strayed: replan from where it is, m.
    pub stray_distance_m: f64,
    /// Replan at least this often even when nothing changed; 0 never, s.
    pub period_s: f64,
    /// After a failed plan, wait this long before trying again, s.
    pub retry_s: f64,
}

impl Default for ReplanParams {
    fn default() -> Self {
        Self {
            goal_change_m: 0.1,
            stray_distance_m: 1.0,
            period_s: 0.0,
            retry_s: 1.0,
        }
    }
}

/// Why [`RoutePlanner::update`] planned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reason {
    NewGoal,
    Strayed,
    Periodic,
    Retry,
}

/// What one update did.
#[derive(Debug, Clone, PartialEq)]
pub enum Update {
    /// Nothing to do: the current route stands (or there is no goal).
    Keep,
    /// A new route, first point near the robot, last at the goal.
    Planned { reason: Reason, route: Vec<DVec2> },
    /// Planning failed; the previous route is dropped (a stale route would lead astray).
    Failed { reason: Reason, error: PlanError },
}

/// The planner's state between updates.
#[derive(Debug, Clone)]
pub struct RoutePlanner {
    costs: CostGrid,
    params: ReplanParams,
    goal: Option<DVec2>,
    route: Vec<DVec2>,
    planned_at: Option<Time>,
    failed: bool,
}

impl RoutePlanner {
    pub fn new(costs: CostGrid, params: ReplanParams) -> Self {
        Self {
            costs,
            params,
            goal: None,
            route: Vec::new(),
            planned_at: None,
            failed: false,
        }
    }

    pub fn costs(&self) -> &CostGrid {
        &self.costs
    }

    /// The current route (empty before the first plan or after a failure).
    pub fn route(&self) -> &[DVec2] {
        &self.route
    }

    /// One step: the robot's position in the map frame, the newest goal (if any), the time.
    pub fn update(&mut self, now: Time, robot: DVec2, goal: Option<DVec2>) -> Update {
        let Some(goal) = goal else {
            return Update::Keep;
        };
        let since = self.planned_at.map(|t| now.secs_since(t));
        let reason = if self
            .goal
            .is_none_or(|g| (g - goal).length() > self.params.goal_change_m)
        {
            Some(Reason::NewGoal)
        } else if self.failed {
            // Time going backwards (a looping bag) counts as due.
            since
                .is_none_or(|s| !(0.0..self.params.retry_s).contains(&s))
                .then_some(Reason::Retry)
        } else if plan::distance_to_polyline(robot, &self.route) > self.params.stray_distance_m {
            Some(Reason::Strayed)
        } else if self.params.period_s > 0.0
            && since.is_none_or(|s| !(0.0..self.params.period_s).contains(&s))
        {
            Some(Reason::Periodic)
        } else {
            None
        };
        let Some(reason) = reason else {
            return Update::Keep;
        };
        self.goal = Some(goal);
        self.planned_at = Some(now);
        match self.costs.plan(robot, goal) {
            Ok(route) => {
                self.failed = false;
                self.route = route.clone();
                Update::Planned { reason, route }
            }
            Err(error) => {
                self.failed = true;
                self.route.clear();
                Update::Failed { reason, error }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swan_common::GridMap;
    use swan_common::grid::occupancy::FREE;

    fn open(w: usize) -> CostGrid {
        CostGrid::new(
            GridMap::new("map", DVec2::ZERO, 0.1, w, w, FREE),
            &PlanParams::default(),
        )
    }

    #[test]
    fn replans_on_new_goal_stray_and_period_only() {
        let mut rp = RoutePlanner::new(
            open(100),
            ReplanParams {
                period_s: 5.0,
                ..ReplanParams::default()
            },
        );
        let t = |s: f64| Time::from_secs_f64(s);
        let start = DVec2::new(1.0, 1.0);
        assert_eq!(rp.update(t(0.0), start, None), Update::Keep);
        let goal = Some(DVec2::new(8.0, 1.0));
        assert!(matches!(
            rp.update(t(0.0), start, goal),
            Update::Planned {
                reason: Reason::NewGoal,
                ..
            }
        ));
        // Along the route, same goal (within tolerance): keep.
        assert_eq!(
            rp.update(t(1.0), DVec2::new(3.0, 1.3), Some(DVec2::new(8.05, 1.0))),
            Update::Keep
        );
        assert!(matches!(
            rp.update(t(2.0), DVec2::new(3.0, 2.5), goal),
            Update::Planned {
                reason: Reason::Strayed,
                ..
            }
        ));
        assert_eq!(rp.update(t(3.0), DVec2::new(3.1, 2.5), goal), Update::Keep);
        assert!(matches!(
            rp.update(t(7.5), DVec2::new(3.2, 2.5), goal),
            Update::Planned {
                reason: Reason::Periodic,
                ..
            }
        ));
        let route = rp.route();
        assert!((route[0] - DVec2::new(3.2, 2.5)).length() < 1e-9);
    }

    #[test]
    fn failure_drops_the_route_and_retries_after_the_delay() {
        let mut rp = RoutePlanner::new(open(50), ReplanParams::default());
        let t = |s: f64| Time::from_secs_f64(s);
        let start = DVec2::new(1.0, 1.0);
        assert!(matches!(
            rp.update(t(0.0), start, Some(DVec2::new(4.0, 4.0))),
            Update::Planned { .. }
        ));
        let outside = Some(DVec2::new(40.0, 4.0));
        assert!(matches!(
            rp.update(t(1.0), start, outside),
            Update::Failed {
                reason: Reason::NewGoal,
                ..
            }
        ));
        assert!(rp.route().is_empty());
        assert_eq!(rp.update(t(1.5), start, outside), Update::Keep);
        assert!(matches!(
            rp.update(t(2.1), start, outside),
            Update::Failed {
                reason: Reason::Retry,
                ..
            }
        ));
    }
}
