//! Swan's shared, middleware-free foundation: domain types that every core speaks
//! (`Pose2`, `Scan`, `Person`, `PolyTrajectory`, `PlannerWeights`, ...), time, and the
//! parameter loader that reads ROS 2 parameter files and command-line overrides.
//!
//! Nothing here knows about DDS or ROS messages: conversion to and from wire messages
//! happens once, at the edge, in `swan-ros`.

pub mod geometry;
pub mod grid;
pub mod params;
pub mod people;
pub mod ros_args;
pub mod scan;
pub mod tf;
pub mod time;
pub mod trajectory;
pub mod weights;

pub use geometry::{Footprint, Pose2, wrap_angle};
pub use glam::DVec2;
pub use grid::{DistanceField, GridMap};
pub use people::Person;
pub use scan::Scan;
pub use tf::{TfError, TfTree};
pub use time::Time;
pub use trajectory::{PolyPiece, PolyTrajectory, TrajectoryError, TrajectoryState};
pub use weights::{
    ACTION_DECADES, NonFiniteAction, PlannerWeights, WeightSource, weight_from_action,
};
