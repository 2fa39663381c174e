//! The leg tracker's parameters: one struct, loaded once, validated once.
//!
//! Files use the ROS 2 layout
//! `leg_tracker: ros__parameters: { input: {...}, segmentation: {...}, static_map: {...},
//! classifier: {...}, people: {...}, tracking: {...} }`.

use serde::{Deserialize, Serialize};
use swan_common::Footprint;
use swan_common::params::{NodeParams, Violation, check_positive, check_range, check_range_int};

/// Everything the leg tracker core needs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LegTrackerParams {
    /// Fixed frame of the odometry, of every output position and of the static map (REP 105).
    pub odom_frame_id: String,
    pub input: InputParams,
    pub segmentation: SegmentationParams,
    pub static_map: StaticMapParams,
    pub classifier: ClassifierParams,
    pub people: PeopleParams,
    pub tracking: TrackingParams,
}

/// Scan sanitising, the robot's own body, and odometry interpolation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InputParams {
    /// Returns farther than this from the lidar are not used for detection (they are still
    /// reported as obstacle points up to the lidar's own limit), metres. Legs beyond about
    /// 12 m get too few beams at 0.5 deg to be told from clutter.
    pub max_detection_range_m: f64,
    /// Returns closer than this to the lidar are dropped (dust, the lidar's own cover), metres.
    pub min_range_m: f64,
    /// The robot's footprint in `base_link`; returns inside it, grown by
    /// `self_filter_padding_m`, are the robot's own body and are dropped.
    pub self_footprint: Footprint,
    /// Margin around `self_footprint` for the self filter, metres.
    pub self_filter_padding_m: f64,
    /// Odometry older than this (relative to the newest sample) is forgotten, seconds.
    pub odom_buffer_s: f64,
    /// A scan stamped up to this long after the newest odometry is placed by extrapolating the
    /// last odometry velocity; later scans wait for odometry (are skipped and counted), seconds.
    pub max_odom_extrapolation_s: f64,
    /// A return lying between its two neighbours, each more than this away in range, is a
    /// mixed pixel (the beam straddled an edge) and is dropped, metres.
    pub mixed_pixel_jump_m: f64,
    /// Scans with more beams than this are rejected as malformed (a sanity bound).
    pub max_beams: usize,
}

/// Splitting a scan into clusters of neighbouring returns.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SegmentationParams {
    /// Constant part of the jump distance that splits two consecutive returns, metres.
    pub jump_base_m: f64,
    /// Range-proportional part: the threshold grows by this many beam spacings
    /// (`range * angle_increment`), so that sparse far returns of one surface stay together.
    pub jump_beam_spacings: f64,
    /// Consecutive invalid beams bridged inside one cluster (dropouts on dark cloth).
    pub max_beam_gap: usize,
    /// Clusters with fewer returns are not classified (still reported as obstacle points).
    pub min_points: usize,
    /// Clusters wider than this (first to last return) cannot be a leg and are not classified,
    /// metres.
    pub max_leg_width_m: f64,
}

/// The local occupancy memory that rejects leg-like clusters on static structure.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StaticMapParams {
    /// Whether the static check is applied at all.
    pub enabled: bool,
    /// Cell size of the memory, metres.
    pub resolution_m: f64,
    /// Cells per side of the wrapping window around the robot (power of two not needed).
    pub size_cells: usize,
    /// A cell hit continuously (no gap longer than `max_gap_s`) for at least this long is
    /// static structure, seconds. Longer than a walking person's stance (about 0.6 s).
    pub min_static_age_s: f64,
    /// Longest interruption of hits that still counts as continuous, seconds; covers
    /// occlusion by passers-by and the robot's own motion blur.
    pub max_gap_s: f64,
    /// A cluster with at least this fraction of its returns on static cells is structure (0..1).
    pub static_fraction: f64,
    /// Returns within this distance of a confirmed track that has moved do not feed the
    /// memory, so that a person who stops is not learned as structure, metres.
    pub track_exclusion_radius_m: f64,
    /// A track protects its surroundings only once it has moved this far from where it was
    /// born; a leg-like post is tracked at first but never moves, so it is still learned.
    pub exclusion_min_travel_m: f64,
    /// With a prior map (the route planner's `/map`, placed through tf `odom <- map`), a
    /// leg-sized cluster whose centre lies within this distance of an occupied map cell is
    /// structure: walls, pillars and fixed furniture the map holds, metres. Negative: the map
    /// is not used.
    pub prior_map_margin_m: f64,
}

/// The trained leg classifier.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClassifierParams {
    /// Path of a model file (JSON, see the crate README); empty: the model shipped in the crate.
    pub model_path: String,
    /// Clusters with a leg probability at or above this are legs (0..1).
    pub leg_threshold: f64,
}

/// Pairing legs into people.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PeopleParams {
    /// Two legs whose centres are closer than this can be one person, metres.
    pub max_leg_pair_distance_m: f64,
    /// A lone leg is a person candidate on its own (the other leg hidden behind it).
    pub allow_single_leg: bool,
    /// A lone leg needs at least this probability to be a person candidate (0..1).
    pub single_leg_threshold: f64,
    /// Body radius written into each output person, metres.
    pub person_radius_m: f64,
    /// A confirmed track claims the legs within this distance of its predicted position
    /// before blind pairing (0 disables), metres.
    pub track_leg_radius_m: f64,
}

/// The people tracker: constant-velocity Kalman filter, global assignment, track life cycle.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackingParams {
    /// White-acceleration process noise spectral density, m^2/s^3.
    pub process_noise_m2ps3: f64,
    /// Standard deviation of a two-leg person measurement, metres.
    pub pair_measurement_std_m: f64,
    /// Standard deviation of a one-leg person measurement (the person's centre lies anywhere
    /// within a stride of it), metres.
    pub single_measurement_std_m: f64,
    /// Initial velocity standard deviation of a new track, metres per second.
    pub initial_velocity_std_mps: f64,
    /// Squared Mahalanobis distance gate for associating a measurement with a track
    /// (chi-square with 2 degrees of freedom: 9.21 is the 99 % quantile).
    pub gate_mahalanobis2: f64,
    /// Euclidean gate on top of the Mahalanobis one, so that a long-coasting track with a
    /// huge covariance cannot grab far measurements, metres.
    pub gate_max_distance_m: f64,
    /// Hits needed before a tentative track is confirmed and published.
    pub confirm_hits: u32,
    /// A tentative track must collect its hits within this long, seconds.
    pub confirm_window_s: f64,
    /// A confirmed track not updated for this long is deleted; shorter occlusions keep the
    /// identity, seconds.
    pub track_timeout_s: f64,
    /// A new track is not started within this distance of an existing one, metres.
    pub min_birth_separation_m: f64,
    /// Measurement candidates below this person probability do not start tracks (0..1).
    pub birth_threshold: f64,
    /// Speeds are clamped to this in the filter state (no person runs faster), m/s.
    pub max_speed_mps: f64,
    /// Position standard deviation beyond which a coasting track is dropped, metres.
    pub max_position_std_m: f64,
    /// A newly confirmed track within this distance of where a recently lost person is
    /// predicted takes over that person's identity (0 disables), metres.
    pub reid_distance_m: f64,
    /// How long a deleted track stays available for re-identification, seconds.
    pub reid_window_s: f64,
    /// A still-living track counts as lost once silent for this long, seconds.
    pub reid_min_silence_s: f64,
    /// Motion evidence: a tentative track is confirmed only once it has also moved this far
    /// from where it was born (furniture legs never do; a person standing still from the
    /// start is not published, and stays an obstacle for the maps), metres. 0: hits alone.
    pub confirm_min_travel_m: f64,
    /// A tentative track with its hits but not yet the travel is kept while it is updated at
    /// least this often, up to this age, seconds.
    pub tentative_max_age_s: f64,
    /// A confirmed track silent for longer is not published (kept for its identity until
    /// `track_timeout_s`): coasting at constant velocity on a ghost draws lines, seconds.
    pub max_publish_coast_s: f64,
    /// Legs a measurement needs to start a track (1 or 2): lone leg-like clutter is the main
    /// source of ghosts on real scans, while a person, once tracked, is kept on one leg.
    pub birth_min_legs: u32,
}

impl InputParams {
    /// No robot body around the lidar (a lidar on a stand, as in recorded datasets): the self
    /// footprint and its padding become zero, so no return is taken for the robot.
    pub fn disable_self_filter(&mut self) {
        self.self_footprint.front_m = 0.0;
        self.self_footprint.rear_m = 0.0;
        self.self_footprint.width_m = 0.0;
        self.self_filter_padding_m = 0.0;
    }
}

impl Default for LegTrackerParams {
    fn default() -> Self {
        Self {
            odom_frame_id: "odom".into(),
            input: InputParams::default(),
            segmentation: SegmentationParams::default(),
            static_map: StaticMapParams::default(),
            classifier: ClassifierParams::default(),
            people: PeopleParams::default(),
            tracking: TrackingParams::default(),
        }
    }
}

impl Default for InputParams {
    fn default() -> Self {
        Self {
            max_detection_range_m: 12.0,
            min_range_m: 0.05,
            self_footprint: Footprint {
                front_m: 0.85,
                rear_m: 0.2,
                width_m: 0.7,
            },
            self_filter_padding_m: 0.03,
            odom_buffer_s: 2.0,
            max_odom_extrapolation_s: 0.1,
            mixed_pixel_jump_m: 0.3,
            max_beams: 100_000,
        }
    }
}

impl Default for SegmentationParams {
    fn default() -> Self {
        Self {
            jump_base_m: 0.08,
            jump_beam_spacings: 2.5,
            max_beam_gap: 1,
            min_points: 3,
            max_leg_width_m: 0.45,
        }
    }
}

impl Default for StaticMapParams {
    fn default() -> Self {
        Self {
            enabled: true,
            resolution_m: 0.1,
            size_cells: 320,
            min_static_age_s: 2.0,
            max_gap_s: 0.6,
            static_fraction: 0.6,
            track_exclusion_radius_m: 0.5,
            exclusion_min_travel_m: 0.5,
            prior_map_margin_m: 0.1,
        }
    }
}

impl Default for ClassifierParams {
    fn default() -> Self {
        Self {
            model_path: String::new(),
            leg_threshold: 0.5,
        }
    }
}

impl Default for PeopleParams {
    fn default() -> Self {
        Self {
            max_leg_pair_distance_m: 0.55,
            allow_single_leg: true,
            single_leg_threshold: 0.8,
            person_radius_m: 0.3,
            track_leg_radius_m: 0.4,
        }
    }
}

impl Default for TrackingParams {
    fn default() -> Self {
        Self {
            process_noise_m2ps3: 1.0,
            pair_measurement_std_m: 0.08,
            single_measurement_std_m: 0.18,
            initial_velocity_std_mps: 1.0,
            gate_mahalanobis2: 9.21,
            gate_max_distance_m: 1.2,
            confirm_hits: 3,
            confirm_window_s: 0.6,
            track_timeout_s: 1.5,
            min_birth_separation_m: 0.5,
            birth_threshold: 0.6,
            max_speed_mps: 2.5,
            max_position_std_m: 1.0,
            reid_distance_m: 1.2,
            reid_window_s: 3.0,
            reid_min_silence_s: 0.3,
            confirm_min_travel_m: 0.3,
            tentative_max_age_s: 10.0,
            max_publish_coast_s: 0.5,
            birth_min_legs: 2,
        }
    }
}

fn check_fraction(key: &str, v: f64) -> Result<(), Violation> {
    check_range(key, v, 0.0, 1.0)
}

impl NodeParams for LegTrackerParams {
    fn validate(&self) -> Result<(), Violation> {
        if self.odom_frame_id.is_empty() {
            return Err(Violation::new(
                "odom_frame_id",
                "\"\"",
                "a non-empty frame name",
            ));
        }
        let i = &self.input;
        check_range(
            "input.max_detection_range_m",
            i.max_detection_range_m,
            0.5,
            100.0,
        )?;
        check_range("input.min_range_m", i.min_range_m, 0.0, 2.0)?;
        check_range(
            "input.self_footprint.front_m",
            i.self_footprint.front_m,
            -5.0,
            5.0,
        )?;
        check_range(
            "input.self_footprint.rear_m",
            i.self_footprint.rear_m,
            -5.0,
            5.0,
        )?;
        check_range(
            "input.self_footprint.width_m",
            i.self_footprint.width_m,
            0.0,
            10.0,
        )?;
        check_range(
            "input.self_filter_padding_m",
            i.self_filter_padding_m,
            0.0,
            1.0,
        )?;
        check_range("input.odom_buffer_s", i.odom_buffer_s, 0.1, 60.0)?;
        check_range(
            "input.max_odom_extrapolation_s",
            i.max_odom_extrapolation_s,
            0.0,
            1.0,
        )?;
        check_positive("input.mixed_pixel_jump_m", i.mixed_pixel_jump_m)?;
        check_range_int("input.max_beams", i.max_beams as i64, 1, 10_000_000)?;

        let s = &self.segmentation;
        check_range("segmentation.jump_base_m", s.jump_base_m, 0.005, 2.0)?;
        check_range(
            "segmentation.jump_beam_spacings",
            s.jump_beam_spacings,
            0.0,
            50.0,
        )?;
        check_range_int("segmentation.max_beam_gap", s.max_beam_gap as i64, 0, 10)?;
        check_range_int("segmentation.min_points", s.min_points as i64, 2, 100)?;
        check_range("segmentation.max_leg_width_m", s.max_leg_width_m, 0.05, 2.0)?;

        let m = &self.static_map;
        check_range("static_map.resolution_m", m.resolution_m, 0.02, 1.0)?;
        check_range_int("static_map.size_cells", m.size_cells as i64, 16, 4096)?;
        check_positive("static_map.min_static_age_s", m.min_static_age_s)?;
        check_positive("static_map.max_gap_s", m.max_gap_s)?;
        check_fraction("static_map.static_fraction", m.static_fraction)?;
        check_range(
            "static_map.prior_map_margin_m",
            m.prior_map_margin_m,
            -1.0,
            2.0,
        )?;
        check_range(
            "static_map.track_exclusion_radius_m",
            m.track_exclusion_radius_m,
            0.0,
            3.0,
        )?;
        check_range(
            "static_map.exclusion_min_travel_m",
            m.exclusion_min_travel_m,
            0.0,
            10.0,
        )?;

        check_fraction("classifier.leg_threshold", self.classifier.leg_threshold)?;

        let p = &self.people;
        check_range(
            "people.max_leg_pair_distance_m",
            p.max_leg_pair_distance_m,
            0.05,
            2.0,
        )?;
        check_fraction("people.single_leg_threshold", p.single_leg_threshold)?;
        check_range("people.person_radius_m", p.person_radius_m, 0.05, 2.0)?;
        check_range("people.track_leg_radius_m", p.track_leg_radius_m, 0.0, 2.0)?;

        let t = &self.tracking;
        check_positive("tracking.process_noise_m2ps3", t.process_noise_m2ps3)?;
        check_positive("tracking.pair_measurement_std_m", t.pair_measurement_std_m)?;
        check_positive(
            "tracking.single_measurement_std_m",
            t.single_measurement_std_m,
        )?;
        check_positive(
            "tracking.initial_velocity_std_mps",
            t.initial_velocity_std_mps,
        )?;
        check_range(
            "tracking.gate_mahalanobis2",
            t.gate_mahalanobis2,
            0.1,
            1000.0,
        )?;
        check_positive("tracking.gate_max_distance_m", t.gate_max_distance_m)?;
        check_range_int("tracking.confirm_hits", i64::from(t.confirm_hits), 1, 100)?;
        check_positive("tracking.confirm_window_s", t.confirm_window_s)?;
        check_positive("tracking.track_timeout_s", t.track_timeout_s)?;
        check_range(
            "tracking.min_birth_separation_m",
            t.min_birth_separation_m,
            0.0,
            5.0,
        )?;
        check_fraction("tracking.birth_threshold", t.birth_threshold)?;
        check_positive("tracking.max_speed_mps", t.max_speed_mps)?;
        check_positive("tracking.max_position_std_m", t.max_position_std_m)?;
        check_range("tracking.reid_distance_m", t.reid_distance_m, 0.0, 5.0)?;
        check_range("tracking.reid_window_s", t.reid_window_s, 0.0, 60.0)?;
        check_range(
            "tracking.reid_min_silence_s",
            t.reid_min_silence_s,
            0.0,
            10.0,
        )?;
        check_range_int("tracking.birth_min_legs", i64::from(t.birth_min_legs), 1, 2)?;
        check_range(
            "tracking.confirm_min_travel_m",
            t.confirm_min_travel_m,
            0.0,
            5.0,
        )?;
        check_range(
            "tracking.tentative_max_age_s",
            t.tentative_max_age_s,
            0.0,
            600.0,
        )?;
        check_range(
            "tracking.max_publish_coast_s",
            t.max_publish_coast_s,
            0.0,
            10.0,
        )?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        assert_eq!(LegTrackerParams::default().validate(), Ok(()));
    }

    #[test]
    fn violation_names_key_and_value() {
        let mut p = LegTrackerParams::default();
        p.tracking.gate_mahalanobis2 = f64::NAN;
        let v = p.validate().expect_err("NaN gate must be rejected");
        assert_eq!(v.key, "tracking.gate_mahalanobis2");
        assert_eq!(v.value, "NaN");
        let mut p = LegTrackerParams::default();
        p.segmentation.min_points = 1;
        assert_eq!(
            p.validate().map_err(|v| v.key),
            Err("segmentation.min_points".to_string())
        );
    }

    #[test]
    fn the_ros_parameter_loader_reads_and_checks_the_struct() {
        use swan_common::params::load;
        let ok = load::<LegTrackerParams>(
            "leg_tracker",
            "/",
            &[],
            &[
                ("tracking.confirm_hits".into(), "4".into()),
                ("input.self_footprint.front_m".into(), "0.9".into()),
            ],
        )
        .expect("overrides of nested keys load");
        assert_eq!(ok.params.tracking.confirm_hits, 4);
        assert_eq!(ok.params.input.self_footprint.front_m, 0.9);
        let bad = load::<LegTrackerParams>(
            "leg_tracker",
            "/",
            &[],
            &[("classifier.leg_threshold".into(), "1.5".into())],
        )
        .expect_err("out of range");
        assert!(
            bad.to_string().contains("classifier.leg_threshold"),
            "{bad}"
        );
    }

    #[test]
    fn unknown_keys_are_rejected() {
        let r: Result<LegTrackerParams, _> =
            serde_json::from_str(r#"{"tracking": {"confirm_hitz": 3}}"#);
        assert!(r.is_err());
        let ok: LegTrackerParams =
            serde_json::from_str(r#"{"tracking": {"confirm_hits": 5}}"#).expect("partial params");
        assert_eq!(ok.tracking.confirm_hits, 5);
        assert_eq!(ok.tracking.track_timeout_s, 1.5);
    }
}
