//! Trajectory tracker core: an LTV model-predictive controller (QP solved with clarabel)
//! for the car-like robot (kinematic bicycle) or a differential-drive base (unicycle), and
//! a safety layer independent of the plan. No middleware: the node calls [`update`] at
//! `rate_hz` with what arrived since the last call and publishes the result.
//!
//! - **Model** ([`model`]): states x, y, yaw, the actual speed and steering angle (or yaw
//!   rate), and the speed and steering commands; inputs are the command *rates*
//!   (acceleration, steering rate). Commands follow first-order actuator lags. Rate limits
//!   are bounds on the inputs, command limits bounds on states, so every command the tracker
//!   sends is continuous, also across trajectory switches and interventions.
//! - **MPC** ([`mpc`]): linearised each cycle about the previous solution shifted in time
//!   (about the reference when there is none), a sparse QP with a fixed pattern whose solver
//!   object is kept and updated in place (clarabel has no primal-dual warm start).
//! - **Reference** ([`reference`]): heading, speed and curvature from the planner's flat
//!   outputs, safe near standstill; time-indexed, moved back to the closest point when the
//!   robot lags by more than `reanchor_lag_m` (no corner cutting to catch up).
//! - **Safety** ([`safety`] and the watchdogs in [`tracker`]): the footprint swept along the
//!   commanded arc over `base + v t_react + v^2 / 2a`, plus the authors' near-field cone
//!   (left out once stopped, when a slow approach at the speed whose zone is clear takes
//!   over); a point already inside the footprint stops all but motions that draw away from it;
//!   stale odometry, trajectory or obstacle points, invalid input and QP failures brake
//!   within the deceleration limit; a reversing reference or command brakes too when the
//!   obstacle points do not cover the zone behind ([`coverage`]). Each override is an [`Intervention`], counted in
//!   [`Counters`].

// Index loops over the small fixed-size matrices read like the algebra they implement.
#![allow(clippy::needless_range_loop)]

pub mod coverage;
pub mod model;
pub mod mpc;
pub mod node;
pub mod params;
pub mod reference;
pub mod safety;
pub mod scenarios;
pub mod tracker;

pub use mpc::{Mpc, MpcError, MpcSolution, SolveStatus};
pub use node::{TrackerCycle, TrajTrackerNode, TrajTrackerNodeParams};
pub use params::{DriveModel, TrajTrackerParams};
pub use reference::RefPoint;
pub use tracker::{
    CmdVel, Counters, Intervention, Mode, ObstaclePoints, Odometry, PeopleInput, PeopleLimit,
    RawCommand, Rejection, TrackerDebug, TrackerInput, TrackerOutput, TrackerState, TrackingErrors,
    update,
};
