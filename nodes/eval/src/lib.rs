//! Swan's evaluation harness: the in-process closed loop ([`closed_loop`]) of the cores the
//! nodes run, the DWA baseline ([`dwa`]), the paper's protocol ([`protocol`]), metrics with
//! Wilson intervals ([`metrics`]) and the tables and plots of a results directory ([`report`]).

pub mod cli;
pub mod closed_loop;
pub mod dwa;
pub mod metrics;
pub mod protocol;
pub mod report;
