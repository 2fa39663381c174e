//! Swan's evaluation harness: the paper's protocol ([`protocol`]) over the in-process stack
//! (`swan_stack::Stack`, the node objects the robot runs, on the params files the nodes read),
//! metrics with Wilson intervals ([`metrics`]), the tables and plots of a results directory
//! ([`report`]), and the reinforcement-learning environment of the weight policy ([`rl`]).

pub mod cli;
pub mod metrics;
pub mod protocol;
pub mod report;
pub mod rl;
