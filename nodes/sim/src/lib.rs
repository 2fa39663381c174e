//! Headless simulator core (see issue "Headless simulator"): no middleware, no wall clock.
//!
//! - [`robot`]: car-like / diff-drive base with actuator lag and odometry.
//! - [`world`]: scene files (walls, obstacles, pedestrian routes, robot tasks) and validation;
//!   [`scenes`]: the paper's four scenes, built in.
//! - [`crowd`]: social-force pedestrians with legs; [`behaviour`]: how they treat the robot.
//! - [`lidar`]: 2D lidars that see walls, obstacles and legs.
//! - [`sim`]: everything on one fixed tick: [`sim::Sim::step`] returns the scans, odometry
//!   and events that became due, and keeps the episode's metrics.
//! - [`render`]: PNG / SVG pictures of scenes and episodes;
//! - [`node`]: the `headless_sim` node's behaviour (episodes, `/cmd_vel` timeout, events);
//! - [`prior_map`]: a scene rasterised into the route planner's prior map.

pub mod behaviour;
pub mod crowd;
pub mod geom;
pub mod lidar;
pub mod node;
pub mod prior_map;
pub mod procgen;
pub mod render;
pub mod robot;
pub mod scenes;
pub mod sim;
pub mod world;
