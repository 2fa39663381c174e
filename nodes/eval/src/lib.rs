//! Swan's evaluation harness: the in-process closed loop ([`closed_loop`]) of the cores the
//! nodes run, the DWA baseline ([`dwa`]), the paper's protocol ([`protocol`]), metrics with
//! Wilson intervals ([`metrics`]), the tables and plots of a results directory ([`report`]),
//! and the reinforcement-learning environment of the weights policy ([`rl`]).

pub mod cli;
pub mod closed_loop;
pub mod dwa;
pub mod metrics;
pub mod onnx_source;
pub mod protocol;
pub mod report;
pub mod rl;
