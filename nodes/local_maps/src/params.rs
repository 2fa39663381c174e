//! The local maps node's parameters: one struct, loaded once, validated once.

use serde::{Deserialize, Serialize};
use swan_common::params::{NodeParams, Violation, check_positive, check_range, check_range_int};

/// Everything the local maps core needs. Files use the ROS 2 layout
/// `local_maps: ros__parameters: { costmap: {...}, distance_field: {...}, observation: {...} }`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LocalMapsParams {
    /// Fixed frame of every map and of the robot pose (REP 105 `odom`).
    pub frame_id: String,
    pub costmap: CostmapParams,
    pub distance_field: DistanceFieldParams,
    pub observation: ObsParams,
}

/// The rolling-window static layer built from the lidars.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CostmapParams {
    /// Window width along odom x, metres; rounded to whole cells.
    pub width_m: f64,
    /// Window height along odom y, metres; rounded to whole cells.
    pub height_m: f64,
    /// Cell size, metres.
    pub resolution_m: f64,
    /// Returns farther than this (from the lidar) clear their ray but mark nothing, metres.
    pub mark_max_range_m: f64,
    /// Rays clear free space out to at most this range from the lidar, metres.
    pub clear_max_range_m: f64,
    /// Beams without a return (`+inf` or beyond the lidar's `range_max`) clear this far, metres.
    /// Kept short because dark or glassy surfaces also give no return.
    pub no_return_clear_range_m: f64,
    /// A cell not observed (neither cleared nor marked) for this long reverts to unknown, or to
    /// the prior map where one is set, seconds.
    pub persistence_s: f64,
    /// A return within this distance of a tracked person's centre is a leg: it clears its ray,
    /// its end cell included, and marks nothing, metres.
    pub person_exclusion_radius_m: f64,
    /// Cost at or above which a cell is an obstacle for the distance field (0..100).
    pub occupied_threshold: i8,
    /// The layer is cleared when an update's stamp is this much older than the newest seen
    /// (bag loop, simulator reset); smaller steps back (two unsynchronised lidars) are
    /// accepted, seconds.
    pub time_jump_reset_s: f64,
}

/// The signed distance field the planner reads.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DistanceFieldParams {
    /// Distance reported where no obstacle is known and outside the window, metres.
    pub far_distance_m: f64,
}

/// The policy's observation encoder. These values are part of the trained policy: training
/// and the robot must use the same ones (see the crate README).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObsParams {
    /// Static-grid cost at or above which an `I_s` cell is occupied (0..100).
    pub occupied_threshold: i8,
    /// Constant-velocity prediction horizon of each person in `I_p`, seconds.
    pub prediction_horizon_s: f64,
    /// Speeds above this are clamped before predicting, metres per second.
    pub max_person_speed_mps: f64,
    /// Disc radius drawn for a person whose `radius_m` is not finite, metres.
    pub default_person_radius_m: f64,
    /// Smallest disc radius drawn; at least half a cell diagonal so a person always covers the
    /// cell it stands in, metres.
    pub min_person_radius_m: f64,
    /// Largest disc radius drawn, metres.
    pub max_person_radius_m: f64,
    /// People with a lower tracker reliability are not drawn (0..1).
    pub min_reliability: f64,
    /// Length of the previous plan drawn into `I_s`, from now on, seconds.
    pub trajectory_horizon_s: f64,
    /// Time between the trajectory samples joined by segments, seconds.
    pub trajectory_sample_dt_s: f64,
}

impl Default for LocalMapsParams {
    fn default() -> Self {
        Self {
            frame_id: "odom".into(),
            costmap: CostmapParams::default(),
            distance_field: DistanceFieldParams::default(),
            observation: ObsParams::default(),
        }
    }
}

impl Default for CostmapParams {
    fn default() -> Self {
        Self {
            width_m: 12.0,
            height_m: 12.0,
            resolution_m: 0.1,
            mark_max_range_m: 8.0,
            clear_max_range_m: 10.0,
            no_return_clear_range_m: 5.0,
            persistence_s: 5.0,
            person_exclusion_radius_m: 0.35,
            occupied_threshold: 65,
            time_jump_reset_s: 1.0,
        }
    }
}

impl Default for DistanceFieldParams {
    fn default() -> Self {
        Self {
            far_distance_m: 10.0,
        }
    }
}

impl Default for ObsParams {
    fn default() -> Self {
        Self {
            occupied_threshold: 65,
            prediction_horizon_s: 1.5,
            max_person_speed_mps: 3.0,
            default_person_radius_m: 0.3,
            min_person_radius_m: 0.1,
            max_person_radius_m: 1.0,
            min_reliability: 0.0,
            trajectory_horizon_s: 10.0,
            trajectory_sample_dt_s: 0.05,
        }
    }
}

/// Largest window side in cells: bounds memory and the update's cost.
pub const MAX_WINDOW_CELLS: usize = 2000;

impl CostmapParams {
    /// Window size in cells (at least 1 each way).
    pub fn cells(&self) -> (usize, usize) {
        let n = |m: f64| ((m / self.resolution_m).round().max(1.0) as usize).min(MAX_WINDOW_CELLS);
        (n(self.width_m), n(self.height_m))
    }

    fn validate(&self, prefix: &str) -> Result<(), Violation> {
        let k = |name: &str| format!("{prefix}{name}");
        check_range(&k("resolution_m"), self.resolution_m, 0.01, 1.0)?;
        for (name, v) in [("width_m", self.width_m), ("height_m", self.height_m)] {
            check_positive(&k(name), v)?;
            let cells = v / self.resolution_m;
            if !(1.0..=MAX_WINDOW_CELLS as f64).contains(&cells.round()) {
                return Err(Violation::new(
                    k(name),
                    v,
                    format!(
                        "between 1 and {MAX_WINDOW_CELLS} cells of resolution_m = {} m",
                        self.resolution_m
                    ),
                ));
            }
        }
        check_range(&k("mark_max_range_m"), self.mark_max_range_m, 0.0, 100.0)?;
        check_range(&k("clear_max_range_m"), self.clear_max_range_m, 0.0, 100.0)?;
        check_range(
            &k("no_return_clear_range_m"),
            self.no_return_clear_range_m,
            0.0,
            100.0,
        )?;
        check_positive(&k("persistence_s"), self.persistence_s)?;
        check_range(
            &k("person_exclusion_radius_m"),
            self.person_exclusion_radius_m,
            0.0,
            2.0,
        )?;
        check_range(&k("time_jump_reset_s"), self.time_jump_reset_s, 0.0, 3600.0)?;
        check_range_int(
            &k("occupied_threshold"),
            self.occupied_threshold.into(),
            1,
            100,
        )
    }
}

impl ObsParams {
    /// Checks ranges; `prefix` is the dotted path of this struct in the params file.
    pub fn validate(&self, prefix: &str) -> Result<(), Violation> {
        let k = |name: &str| format!("{prefix}{name}");
        check_range_int(
            &k("occupied_threshold"),
            self.occupied_threshold.into(),
            1,
            100,
        )?;
        check_range(
            &k("prediction_horizon_s"),
            self.prediction_horizon_s,
            0.0,
            10.0,
        )?;
        check_range(
            &k("max_person_speed_mps"),
            self.max_person_speed_mps,
            0.0,
            10.0,
        )?;
        // Half a cell diagonal: a smaller disc could miss every cell centre.
        let half_diag = 0.5 * std::f64::consts::SQRT_2 * crate::observation::OBS_RESOLUTION_M;
        check_range(
            &k("min_person_radius_m"),
            self.min_person_radius_m,
            half_diag,
            2.0,
        )?;
        check_range(
            &k("max_person_radius_m"),
            self.max_person_radius_m,
            self.min_person_radius_m,
            2.0,
        )?;
        check_range(
            &k("default_person_radius_m"),
            self.default_person_radius_m,
            self.min_person_radius_m,
            self.max_person_radius_m,
        )?;
        check_range(&k("min_reliability"), self.min_reliability, 0.0, 1.0)?;
        check_range(
            &k("trajectory_horizon_s"),
            self.trajectory_horizon_s,
            0.0,
            60.0,
        )?;
        check_range(
            &k("trajectory_sample_dt_s"),
            self.trajectory_sample_dt_s,
            0.001,
            1.0,
        )
    }
}

impl NodeParams for LocalMapsParams {
    fn validate(&self) -> Result<(), Violation> {
        if self.frame_id.is_empty() {
            return Err(Violation::new("frame_id", "\"\"", "a non-empty frame name"));
        }
        self.costmap.validate("costmap.")?;
        check_range(
            "distance_field.far_distance_m",
            self.distance_field.far_distance_m,
            0.1,
            1e6,
        )?;
        self.observation.validate("observation.")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        LocalMapsParams::default()
            .validate()
            .expect("defaults valid");
        assert_eq!(LocalMapsParams::default().costmap.cells(), (120, 120));
    }

    #[test]
    fn violations_name_the_key() {
        let mut p = LocalMapsParams::default();
        p.costmap.resolution_m = f64::NAN;
        assert_eq!(
            p.validate().map_err(|v| v.key),
            Err("costmap.resolution_m".to_string())
        );
        let mut p = LocalMapsParams::default();
        p.costmap.width_m = 1000.0;
        let v = p.validate().expect_err("too many cells");
        assert_eq!(
            (v.key.as_str(), v.value.as_str()),
            ("costmap.width_m", "1000")
        );
        let mut p = LocalMapsParams::default();
        p.observation.min_person_radius_m = 0.05;
        assert_eq!(
            p.validate().map_err(|v| v.key),
            Err("observation.min_person_radius_m".to_string())
        );
        let mut p = LocalMapsParams::default();
        p.costmap.occupied_threshold = 0;
        assert_eq!(
            p.validate().map_err(|v| v.key),
            Err("costmap.occupied_threshold".to_string())
        );
    }

    #[test]
    fn loads_ros2_layout_and_rejects_typos() {
        let dir = std::env::temp_dir().join(format!("swan-local-maps-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let file = dir.join("maps.yaml");
        std::fs::write(
            &file,
            "local_maps:\n  ros__parameters:\n    costmap:\n      width_m: 8.0\n    observation:\n      prediction_horizon_s: 2\n",
        )
        .expect("write");
        let loaded = swan_common::params::load::<LocalMapsParams>(
            "local_maps",
            "/",
            std::slice::from_ref(&file),
            &[],
        )
        .expect("loads");
        assert_eq!(loaded.params.costmap.width_m, 8.0);
        assert_eq!(loaded.params.observation.prediction_horizon_s, 2.0);
        std::fs::write(
            &file,
            "local_maps:\n  ros__parameters:\n    costmap:\n      widht_m: 8.0\n",
        )
        .expect("write");
        let err = swan_common::params::load::<LocalMapsParams>(
            "local_maps",
            "/",
            std::slice::from_ref(&file),
            &[],
        )
        .expect_err("typo rejected");
        assert!(err.to_string().contains("widht_m"), "{err}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
