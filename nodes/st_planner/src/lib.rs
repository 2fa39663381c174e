//! Spatial-temporal trajectory optimiser (MINCO quintic pieces, L-BFGS) and replanning logic.
//!
//! The core of the paper's planner (eq. 1-6), middleware-free:
//! - [`minco`]: minimum-jerk piecewise quintic trajectories from waypoints and durations,
//!   with gradients propagated back to both;
//! - [`cost`]: the objective `J_u + w_T T + w_f J_f + w_yawrate J_yawrate + w_s J_s + w_h J_h`;
//! - [`lbfgs`]: L-BFGS with a Lewis-Overton weak-Wolfe line search;
//! - [`front_end`]: A* on the costmap and the initial time allocation;
//! - [`planner`]: the replanning step function [`Planner::update`] a node calls per cycle;
//! - [`recovery`]: the back-out arc for a robot stopped where no forward motion is free;
//! - [`fields`]: small analytic distance fields for tests, benchmarks and simulation;
//! - [`node`]: the `st_planner` node's behaviour (holds, weights, goals, status), message-free.

pub mod cost;
pub mod fields;
pub mod front_end;
pub mod lbfgs;
pub mod minco;
pub mod node;
pub mod params;
pub mod planner;
pub mod recovery;
pub mod smooth;

pub use cost::{CostTerms, TermMask};
pub use node::{StPlannerNode, StPlannerNodeParams};
pub use params::StPlannerParams;
pub use planner::{
    FailureReason, Goal, PlanSource, Planner, PlannerInput, PlannerOutput, PlannerState,
    PlannerStatus, ReplanReason, RobotState,
};
