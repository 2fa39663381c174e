//! The node's step function: scans, pose, people and the previous plan in; costmap,
//! distance field and observation maps out.

use crate::costmap::{RollingCostmap, ScanInput, ScanStats};
use crate::distance::SignedDistanceField;
use crate::observation::{EncodeStats, ObservationError, ObservationMaps, encode_observation_into};
use crate::params::LocalMapsParams;
use swan_common::{GridMap, Person, PolyTrajectory, Pose2, Time};

/// One update's input. Everything is in the fixed frame `params.frame_id`.
#[derive(Clone, Copy, Debug)]
pub struct LocalMapsInput<'a> {
    /// Time of this update (the newest scan's stamp, usually); decay and the trajectory's
    /// "from now on" use it.
    pub stamp: Time,
    /// Robot pose at `stamp`; the window and the observation maps are centred on it.
    pub robot_pose: Pose2,
    /// The scans received since the last update (front and rear).
    pub scans: &'a [ScanInput<'a>],
    /// Tracked people, current at `stamp`.
    pub people: &'a [Person],
    /// The planner's latest trajectory, if any.
    pub previous_trajectory: Option<&'a PolyTrajectory>,
}

/// Why the state was cleared before this update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ResetReason {
    /// The stamp went back by more than `costmap.time_jump_reset_s` (bag restarted,
    /// simulator reset).
    TimeWentBack { last: Time, now: Time },
    /// The window size, resolution or frame in the params changed.
    ParamsChanged,
}

/// What one update did, for diagnostics.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UpdateReport {
    pub reset: Option<ResetReason>,
    /// Window shift in cells along x and y.
    pub shift_cells: (i64, i64),
    /// Cells that reverted to their background for lack of observation.
    pub decayed_cells: usize,
    pub scans: ScanStats,
    pub observation: EncodeStats,
}

/// Totals since the state was made, for a node's diagnostics.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Totals {
    pub updates: u64,
    pub rejected_updates: u64,
    pub resets: u64,
    pub scans_rejected: u64,
    pub beams_invalid: u64,
    pub beams_on_people: u64,
    pub people_rejected: u64,
    pub trajectories_rejected: u64,
}

/// Views of the maps after an update, borrowed from the state (no copies).
#[derive(Debug)]
pub struct LocalMapsOutput<'s> {
    /// The static layer, OccupancyGrid values (0 free, 100 occupied, -1 unknown).
    pub costmap: &'s GridMap<i8>,
    /// Signed distance to the static layer's obstacles, for the planner.
    pub distance_field: &'s SignedDistanceField,
    /// `I_s` and `I_p` for the weight policy.
    pub observation: &'s ObservationMaps,
    pub report: UpdateReport,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MapsError {
    #[error("robot pose ({x_m}, {y_m}, {yaw_rad}) is not finite; update skipped")]
    NonFinitePose { x_m: f64, y_m: f64, yaw_rad: f64 },
    #[error("prior map is in frame `{got}`, the local maps are in `{expected}`")]
    PriorFrame { expected: String, got: String },
    #[error(
        "prior map is inconsistent: {width} x {height} cells of {resolution_m} m at ({origin_x_m}, {origin_y_m}) with {len} values"
    )]
    PriorGeometry {
        width: usize,
        height: usize,
        resolution_m: f64,
        origin_x_m: f64,
        origin_y_m: f64,
        len: usize,
    },
    #[error(transparent)]
    Observation(#[from] ObservationError),
}

/// Everything the local maps keep between updates.
#[derive(Clone, Debug)]
pub struct LocalMapsState {
    costmap: RollingCostmap,
    distance_field: SignedDistanceField,
    observation: ObservationMaps,
    last_stamp: Option<Time>,
    totals: Totals,
}

impl LocalMapsState {
    pub fn new(params: &LocalMapsParams) -> Self {
        Self {
            costmap: RollingCostmap::new(&params.costmap, &params.frame_id),
            distance_field: SignedDistanceField::empty(params.distance_field.far_distance_m),
            observation: ObservationMaps::new(&params.frame_id),
            last_stamp: None,
            totals: Totals::default(),
        }
    }

    /// Seeds cells never observed (and cells that decay) from `prior`, a map in the fixed
    /// frame at any resolution; `None` removes it.
    pub fn set_prior_map(
        &mut self,
        params: &LocalMapsParams,
        prior: Option<GridMap<i8>>,
    ) -> Result<(), MapsError> {
        if let Some(p) = &prior {
            if p.frame_id != params.frame_id {
                return Err(MapsError::PriorFrame {
                    expected: params.frame_id.clone(),
                    got: p.frame_id.clone(),
                });
            }
            let ok = p.data.len() == p.width * p.height
                && p.resolution_m.is_finite()
                && p.resolution_m > 0.0
                && p.origin_m.is_finite();
            if !ok {
                return Err(MapsError::PriorGeometry {
                    width: p.width,
                    height: p.height,
                    resolution_m: p.resolution_m,
                    origin_x_m: p.origin_m.x,
                    origin_y_m: p.origin_m.y,
                    len: p.data.len(),
                });
            }
        }
        self.costmap.set_prior(prior);
        Ok(())
    }

    pub fn costmap(&self) -> &GridMap<i8> {
        self.costmap.grid()
    }

    pub fn distance_field(&self) -> &SignedDistanceField {
        &self.distance_field
    }

    pub fn observation(&self) -> &ObservationMaps {
        &self.observation
    }

    /// The stamp of the last update, if any.
    pub fn last_stamp(&self) -> Option<Time> {
        self.last_stamp
    }

    pub fn totals(&self) -> &Totals {
        &self.totals
    }
}

/// One step: move the window, decay, clear and mark from the scans, rebuild the distance
/// field, and encode the observation maps. A non-finite robot pose is refused and leaves the
/// state as it was; every other bad input is left out and counted in the report.
pub fn update<'s>(
    params: &LocalMapsParams,
    state: &'s mut LocalMapsState,
    input: &LocalMapsInput<'_>,
) -> Result<LocalMapsOutput<'s>, MapsError> {
    let pose = input.robot_pose;
    if !pose.is_finite() {
        state.totals.rejected_updates += 1;
        return Err(MapsError::NonFinitePose {
            x_m: pose.x_m,
            y_m: pose.y_m,
            yaw_rad: pose.yaw_rad,
        });
    }
    let mut report = UpdateReport::default();
    if !state.costmap.matches(&params.costmap, &params.frame_id) {
        let prior = state.costmap.prior().cloned();
        state.costmap = RollingCostmap::new(&params.costmap, &params.frame_id);
        state.costmap.set_prior(prior);
        report.reset = Some(ResetReason::ParamsChanged);
    } else if let Some(last) = state.last_stamp
        && last.nanos.saturating_sub(input.stamp.nanos)
            > Time::from_secs_f64(params.costmap.time_jump_reset_s).nanos
    {
        state.costmap.reset();
        state.last_stamp = None;
        report.reset = Some(ResetReason::TimeWentBack {
            last,
            now: input.stamp,
        });
    }
    // The newest stamp seen: a scan a little older than the last one must not count as a jump.
    state.last_stamp = Some(state.last_stamp.map_or(input.stamp, |l| l.max(input.stamp)));

    report.shift_cells = state.costmap.recentre(pose.position());
    report.decayed_cells = state.costmap.decay(&params.costmap, input.stamp);
    report.scans = state
        .costmap
        .integrate(&params.costmap, input.scans, input.people);
    state.distance_field.recompute(
        state.costmap.grid(),
        params.costmap.occupied_threshold,
        params.distance_field.far_distance_m,
    );
    report.observation = encode_observation_into(
        &params.observation,
        input.stamp,
        pose,
        state.costmap.grid(),
        input.people,
        input.previous_trajectory,
        &mut state.observation,
    )?;

    let t = &mut state.totals;
    t.updates += 1;
    t.resets += u64::from(report.reset.is_some());
    t.scans_rejected += report.scans.scans_rejected as u64;
    t.beams_invalid += report.scans.beams_invalid as u64;
    t.beams_on_people += report.scans.beams_on_people as u64;
    let o = &report.observation;
    t.people_rejected += (o.people_non_finite + o.people_unreliable) as u64;
    t.trajectories_rejected += u64::from(o.trajectory_invalid);

    Ok(LocalMapsOutput {
        costmap: state.costmap.grid(),
        distance_field: &state.distance_field,
        observation: &state.observation,
        report,
    })
}
