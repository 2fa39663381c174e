//! Local costmap, distance field, and the weight policy's two 50x50 observation maps.
//!
//! Middleware-free: the node binary converts messages to the domain types and calls
//! [`update`] once per scan pair; training calls [`encode_observation`] directly. See the
//! crate README for the encoding conventions the policy depends on.
//!
//! ```
//! use swan_local_maps::{LocalMapsInput, LocalMapsParams, LocalMapsState, update};
//! use swan_common::{Pose2, Time};
//! let params = LocalMapsParams::default();
//! let mut state = LocalMapsState::new(&params);
//! let input = LocalMapsInput {
//!     stamp: Time::ZERO,
//!     robot_pose: Pose2::IDENTITY,
//!     scans: &[],
//!     people: &[],
//!     previous_trajectory: None,
//! };
//! let out = update(&params, &mut state, &input).expect("finite pose");
//! assert_eq!(out.observation.static_map.width, 50);
//! ```

pub mod costmap;
pub mod cycle;
pub mod distance;
pub mod node;
pub mod observation;
pub mod params;
pub mod pipeline;
pub mod raster;

pub use costmap::{RollingCostmap, ScanInput, ScanStats};
pub use cycle::{Cycle, ScanCycle};
pub use distance::SignedDistanceField;
pub use node::{LocalMapsNode, LocalMapsNodeParams, MapsOutput};
pub use observation::{
    BLACK, EncodeStats, GREY, OBS_CELLS, OBS_RESOLUTION_M, ObservationError, ObservationMaps,
    STATE_LEN, TENSOR_LEN, WHITE, encode_observation, encode_observation_into, policy_state,
};
pub use params::{CostmapParams, DistanceFieldParams, LocalMapsParams, ObsParams};
pub use pipeline::{
    LocalMapsInput, LocalMapsOutput, LocalMapsState, MapsError, ResetReason, Totals, UpdateReport,
    update,
};
