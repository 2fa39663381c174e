//! Trajectory-tracking MPC (clarabel) for the car-like robot and the safety stop.

// Index loops over the small fixed-size matrices read like the algebra they implement.
#![allow(clippy::needless_range_loop)]

pub mod model;
pub mod mpc;
pub mod params;
pub mod reference;
pub mod safety;
pub mod scenarios;
pub mod tracker;

pub use mpc::{Mpc, MpcError, MpcSolution, SolveStatus};
pub use params::{DriveModel, TrajTrackerParams};
pub use reference::RefPoint;
pub use tracker::{
    CmdVel, Counters, Intervention, Mode, ObstaclePoints, Odometry, RawCommand, Rejection,
    TrackerDebug, TrackerInput, TrackerOutput, TrackerState, TrackingErrors, update,
};
