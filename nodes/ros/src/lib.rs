//! Swan's node runtime over ROS 2's wire protocol (DDS, through ros2-client): nodes that
//! honour `ROS_DOMAIN_ID` and a choice of network interfaces, typed publishers and
//! subscriptions with QoS presets, ROS time with `use_sim_time`, rate loops, params and
//! logging from the ROS 2 command line, and a shutdown token for SIGINT/SIGTERM.
//!
//! A node binary:
//! ```no_run
//! # #[derive(Default, serde::Serialize, serde::Deserialize)]
//! # #[serde(deny_unknown_fields, default)]
//! # struct MyParams { rate_hz: f64 }
//! # impl swan_common::params::NodeParams for MyParams {
//! #     fn validate(&self) -> Result<(), swan_common::params::Violation> { Ok(()) }
//! # }
//! use swan_msgs::sensor_msgs::LaserScan;
//! use swan_ros::{Qos, init};
//!
//! fn main() -> anyhow::Result<()> {
//!     let (ctx, params) = init::<MyParams>("my_node", "what my node does")?;
//!     ctx.run(|node| async move {
//!         let scans = node.subscription::<LaserScan>("scan", Qos::sensor_data())?;
//!         let mut rate = node.clock().rate(params.rate_hz)?;
//!         let shutdown = node.shutdown().clone();
//!         loop {
//!             tokio::select! {
//!                 _ = shutdown.wait() => break,
//!                 _tick = rate.tick() => { /* step the core */ }
//!                 msg = scans.recv() => { let _ = msg; }
//!             }
//!         }
//!         Ok(())
//!     })
//! }
//! ```

pub mod clock;
pub mod config;
pub mod init;
pub mod known_types;
pub mod logger;
pub mod node;
pub mod qos;
pub mod rematch;
pub mod shutdown;
pub mod tf;
pub mod usage;

pub use clock::{Clock, Rate, RateError, SimTimeFeed, Tick, Wake};
pub use config::DdsConfig;
pub use init::{NodeContext, Startup, init, init_args, init_from, main, usage};
pub use node::{
    DRAIN_LIMIT, MatchTimeout, Node, NodeBuilder, PublishError, Publisher, Received, RecvError,
    RosError, Subscription,
};
pub use qos::Qos;
pub use shutdown::Shutdown;
pub use tf::TfListener;
