//! `rosgraph_msgs`: the simulated clock on `/clock`.

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;

/// `rosgraph_msgs/Clock`: the current ROS time when `use_sim_time` is true.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct Clock {
    pub clock: Time,
}

crate::ros_message!(Clock, "rosgraph_msgs", "Clock");
