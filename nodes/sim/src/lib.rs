//! Headless simulator core (see issue "Headless simulator"): no middleware, no wall clock.
//!
//! - [`robot`]: car-like / diff-drive base with actuator lag and odometry.

pub mod robot;
