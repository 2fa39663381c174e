//! Swan's stack in one process: the node objects of every node (each core crate's `node`
//! module: the behaviour its DDS binary runs) wired on simulated time as the DDS graph wires
//! them ([`stack::Stack`]), and the one params loader of every runner ([`params`]). Evaluation,
//! the training environment and every future runner drive this composition, so a table
//! measures the robot's stack and not a second wiring of it.
//!
//! - [`params`]: each node's section of the same ROS 2 params files the nodes read;
//! - [`robot`]: the check that every node describes the same robot;
//! - [`graph`]: the nodes and the topics between them, driven by a runner;
//! - [`stack`]: the graph on the simulator, one episode at a time;
//! - [`dwa`]: the DWA baseline controller (DADWA when a policy sets its weights), which has no
//!   DDS node and runs in process only;
//! - [`prior`]: the prior map the route planner plans on (the scene's map file, or the scene
//!   rasterised).

pub mod dwa;
pub mod graph;
pub mod params;
pub mod prior;
pub mod robot;
pub mod stack;

pub use params::{StackParams, StackParamsError};
pub use stack::{
    Action, ContactRecord, Controller, LoopStats, Navigation, Observation, Perception,
    PeriodResult, PersonContact, Stack, StackConfig, StackError, Weights,
};
