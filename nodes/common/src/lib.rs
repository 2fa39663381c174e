//! Swan's shared, middleware-free foundation: domain types that every core speaks
//! (`Pose2`, `Scan`, `Person`, `PolyTrajectory`, `PlannerWeights`, ...), time, and the
//! parameter loader that reads ROS 2 parameter files and command-line overrides.
//!
//! Nothing here knows about DDS or ROS messages: conversion to and from wire messages
//! happens once, at the edge (`swan_msgs::convert`).

pub mod geometry;
pub mod grid;
pub mod odometry;
pub mod params;
pub mod people;
pub mod ros_args;
pub mod scan;
pub mod tf;
pub mod throttle;
pub mod time;
pub mod trajectory;
pub mod weights;

pub use geometry::{Footprint, Pose2, wrap_angle};
pub use glam::DVec2;
pub use grid::{DistanceField, GridMap};
pub use odometry::OdometryReading;
pub use people::{PeopleStamped, Person};
pub use scan::Scan;
pub use tf::{TfError, TfTree, Transforms};
pub use throttle::{Counters, Throttle};
pub use time::Time;
pub use trajectory::{PolyPiece, PolyTrajectory, TrajectoryError, TrajectoryState};
pub use weights::{
    ACTION_DECADES, InvalidWeight, NonFiniteAction, PlannerWeights, WeightSource, WeightsCommand,
    weight_from_action,
};
