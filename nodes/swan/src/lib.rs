//! Swan's binaries and the library code only they use: the `swan` command (one module per
//! command in [`cli`]), the in-process bag replay ([`replay`]), the synthetic lidar of
//! `swan_talker`, and the conversions at the node binaries' edge that need a core's types
//! ([`edge`]).

pub mod cli;
pub mod edge;
pub mod replay;
pub mod synthetic;
