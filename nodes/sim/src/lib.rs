//! Headless simulator core (see issue "Headless simulator"): no middleware, no wall clock.
//!
//! - [`robot`]: car-like / diff-drive base with actuator lag and odometry.
//! - [`world`]: scene files (walls, obstacles, pedestrian routes, robot tasks) and validation.
//! - [`crowd`]: social-force pedestrians with legs.
//! - [`lidar`]: 2D lidars that see walls, obstacles and legs.

pub mod crowd;
pub mod geom;
pub mod lidar;
pub mod robot;
pub mod world;
