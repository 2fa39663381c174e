//! `swan_msgs`: Swan's own messages. `msg/*.msg` is the source of truth; these mirror it
//! field for field (the definition texts are read from those files, and the tests check
//! both encoders agree on every field).

use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;
use crate::std_msgs::Header;

/// `swan_msgs/PlannerWeights`: the five objective weights (paper eq. 6), dimensionless.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct PlannerWeights {
    /// Stamp: when the observation the weights answer was taken.
    pub header: Header,
    /// `w_T`, on the total duration.
    pub w_time: f64,
    /// `w_f`, on velocity/acceleration limit violations.
    pub w_feasibility: f64,
    /// `w_yawrate`, on yaw-rate limit violations.
    pub w_yaw_rate: f64,
    /// `w_s`, on static-obstacle clearance.
    pub w_static: f64,
    /// `w_h`, on pedestrian clearance.
    pub w_dynamic: f64,
    /// One of [`Self::POLICY`], [`Self::FALLBACK`], [`Self::FIXED`]; kept as the raw byte so
    /// an unknown value from a newer peer still decodes (see [`Self::source_kind`]).
    pub source: u8,
    /// Why this source, e.g. `policy stale for 2.5 s`; empty for the policy.
    pub reason: String,
}

/// The `source` values of [`PlannerWeights`] as an enum.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum WeightSource {
    Policy,
    Fallback,
    Fixed,
}

impl PlannerWeights {
    pub const POLICY: u8 = 0;
    pub const FALLBACK: u8 = 1;
    pub const FIXED: u8 = 2;

    /// `source` as an enum; `None` for a value this version does not know.
    pub fn source_kind(&self) -> Option<WeightSource> {
        match self.source {
            Self::POLICY => Some(WeightSource::Policy),
            Self::FALLBACK => Some(WeightSource::Fallback),
            Self::FIXED => Some(WeightSource::Fixed),
            _ => None,
        }
    }
}

impl From<WeightSource> for u8 {
    fn from(source: WeightSource) -> u8 {
        match source {
            WeightSource::Policy => PlannerWeights::POLICY,
            WeightSource::Fallback => PlannerWeights::FALLBACK,
            WeightSource::Fixed => PlannerWeights::FIXED,
        }
    }
}

/// Number of coefficients of a [`PolyPiece`]: two rows (x, y) of six ascending powers.
pub const POLY_COEFFICIENTS: usize = 12;

/// `swan_msgs/PolyPiece`: one quintic piece, `x(t) = sum c[k] t^k`, `y(t) = sum c[6+k] t^k`
/// for local time `t` in `[0, duration]` s; coefficient `k` has unit m/s^k.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct PolyPiece {
    /// Length of the piece, s.
    pub duration: f64,
    /// x row then y row, ascending powers of t.
    #[serde(with = "crate::fixed_array")]
    pub coefficients: [f64; POLY_COEFFICIENTS],
}

impl PolyPiece {
    /// The x row (`c[0..6]`) and y row (`c[6..12]`).
    pub fn rows(&self) -> (&[f64], &[f64]) {
        self.coefficients.split_at(POLY_COEFFICIENTS / 2)
    }
}

/// `swan_msgs/PolyTrajectory`: consecutive pieces, piece `i` starting at `start_time` plus
/// the durations of pieces before it; positions in `header.frame_id`, m.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct PolyTrajectory {
    /// Stamp: when the plan was made; frame of the positions.
    pub header: Header,
    /// ROS time at which piece 0's local time is 0.
    pub start_time: Time,
    /// In time order; empty means "no plan: stop".
    #[cfg_attr(
        test,
        proptest(
            strategy = "crate::arbitrary::small_vec(proptest::arbitrary::any::<PolyPiece>())"
        )
    )]
    pub pieces: Vec<PolyPiece>,
}

/// `swan_msgs/PlannerStatus`: outcome of one planning cycle.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct PlannerStatus {
    /// Stamp: when the cycle started.
    pub header: Header,
    /// True if a trajectory was found and published.
    pub success: bool,
    /// One of the `*` reason constants ([`Self::NEW_WEIGHTS`], ...).
    pub replan_reason: u8,
    /// Human-readable detail, e.g. the failure cause.
    pub message: String,
    /// Optimiser iterations used.
    pub iterations: u32,
    /// Optimiser wall time, s (diagnostic).
    pub solve_time_s: f64,
    /// `J_u`, integral of squared jerk, unweighted.
    pub j_control: f64,
    /// `T`, total duration, s, unweighted.
    pub j_time: f64,
    /// `J_f`, velocity/acceleration penalty, unweighted.
    pub j_feasibility: f64,
    /// `J_yawrate`, yaw-rate penalty, unweighted.
    pub j_yaw_rate: f64,
    /// `J_s`, static-obstacle penalty, unweighted.
    pub j_static: f64,
    /// `J_h`, pedestrian penalty, unweighted.
    pub j_dynamic: f64,
    /// The weighted objective the optimiser minimised.
    pub total: f64,
    /// One of the `PLAN_*` constants.
    pub plan_source: u8,
    /// One of the `HOLD_*` constants.
    pub hold: u8,
    /// One of the `WEIGHTS_*` constants.
    pub weights_source: u8,
    /// The weights in force this cycle.
    pub w_time: f64,
    pub w_feasibility: f64,
    pub w_yaw_rate: f64,
    pub w_static: f64,
    pub w_dynamic: f64,
    /// Failed replans in a row.
    pub consecutive_failures: u32,
}

impl PlannerStatus {
    pub const NEW_WEIGHTS: u8 = 0;
    pub const PREDICTED_COLLISION: u8 = 1;
    pub const NEW_GOAL: u8 = 2;
    pub const TRACKING_ERROR: u8 = 3;
    pub const PERIODIC: u8 = 4;
    pub const PLAN_EXHAUSTED: u8 = 5;
    pub const STALLED: u8 = 6;

    pub const PLAN_NONE: u8 = 0;
    pub const PLAN_UNCHANGED: u8 = 1;
    pub const PLAN_OPTIMISED: u8 = 2;
    pub const PLAN_KEPT_PREVIOUS: u8 = 3;
    pub const PLAN_BRAKING: u8 = 4;

    pub const WEIGHTS_DEFAULT: u8 = 0;
    pub const WEIGHTS_POLICY: u8 = 1;
    pub const WEIGHTS_FIXED: u8 = 2;
    pub const WEIGHTS_POLICY_FALLBACK: u8 = 3;
    pub const WEIGHTS_TIMEOUT: u8 = 4;

    pub const HOLD_NONE: u8 = 0;
    pub const HOLD_ODOM: u8 = 1;
    pub const HOLD_COSTMAP: u8 = 2;
    pub const HOLD_PEOPLE: u8 = 3;
    pub const HOLD_GOAL_UNAVAILABLE: u8 = 4;
    pub const HOLD_CANCELLED: u8 = 5;
}

/// `swan_msgs/EpisodeEvent`: an event of a simulated episode on `/sim/events`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct EpisodeEvent {
    /// Stamp: simulation time of the event.
    pub header: Header,
    /// Episode number, from 0 per simulator run.
    pub episode: u32,
    /// One of [`Self::START`], [`Self::GOAL_REACHED`], [`Self::COLLISION`],
    /// [`Self::TIMEOUT`], [`Self::END`].
    pub kind: u8,
    /// Meaning depends on `kind` (see `msg/EpisodeEvent.msg`).
    pub value: f64,
    /// Free text for people.
    pub detail: String,
    /// The episode's seed.
    pub seed: u64,
    /// The robot's start pose (map frame).
    pub start: crate::geometry_msgs::Pose,
    /// The goal (map frame).
    pub goal: crate::geometry_msgs::Point,
    /// The episode's metrics so far (final in END).
    pub metrics: EpisodeMetrics,
}

/// `swan_msgs/EpisodeMetrics`: the metrics of one simulated episode.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "proptest", derive(proptest_derive::Arbitrary))]
pub struct EpisodeMetrics {
    pub complete: bool,
    /// s
    pub time_s: f64,
    /// m
    pub distance_m: f64,
    pub collided: bool,
    pub active_collisions: u64,
    pub contact_samples: u64,
    pub person_contact_samples: u64,
    pub static_contact_samples: u64,
    /// m
    pub min_person_distance_m: f64,
    pub intimate_intrusions: u64,
    pub personal_intrusions: u64,
    /// s
    pub intimate_time_s: f64,
    /// s
    pub personal_time_s: f64,
    pub invalid_commands: u64,
    /// m
    pub straight_line_m: f64,
    /// s
    pub stopped_time_s: f64,
    /// s
    pub longest_stop_near_people_s: f64,
    pub froze: bool,
    /// s
    pub min_ttc_s: f64,
    /// m/s^3
    pub rms_jerk_mps3: f64,
    /// rad
    pub turning_rad: f64,
    /// rad
    pub min_turning_rad: f64,
}

impl EpisodeEvent {
    /// value: start-to-goal distance, m.
    pub const START: u8 = 0;
    /// value: time since START, s.
    pub const GOAL_REACHED: u8 = 1;
    /// value: robot speed at contact, m/s.
    pub const COLLISION: u8 = 2;
    /// value: the time limit, s.
    pub const TIMEOUT: u8 = 3;
    /// value: episode time, s.
    pub const END: u8 = 4;
}

crate::ros_message!(PlannerWeights, "swan_msgs", "PlannerWeights");
crate::ros_message!(PolyPiece, "swan_msgs", "PolyPiece");
crate::ros_message!(PolyTrajectory, "swan_msgs", "PolyTrajectory");
crate::ros_message!(PlannerStatus, "swan_msgs", "PlannerStatus");
crate::ros_message!(EpisodeEvent, "swan_msgs", "EpisodeEvent");
crate::ros_message!(EpisodeMetrics, "swan_msgs", "EpisodeMetrics");

#[cfg(test)]
mod tests {
    use super::*;
    use crate::defs::own_text;

    /// The constants declared in a type's `.msg` text, as `(NAME, value)`.
    fn msg_constants(type_name: &str) -> Vec<(String, i64)> {
        own_text(type_name)
            .expect("in the table")
            .lines()
            .filter_map(|line| line.split_once(' ')?.1.split_once('='))
            .map(|(name, value)| (name.to_string(), value.parse().expect("integer constant")))
            .collect()
    }

    fn pairs(consts: &[(&str, i64)]) -> Vec<(String, i64)> {
        consts.iter().map(|(n, v)| (n.to_string(), *v)).collect()
    }

    #[test]
    fn rust_constants_are_the_msg_constants() {
        assert_eq!(
            msg_constants("swan_msgs/PlannerWeights"),
            pairs(&[
                ("POLICY", PlannerWeights::POLICY.into()),
                ("FALLBACK", PlannerWeights::FALLBACK.into()),
                ("FIXED", PlannerWeights::FIXED.into()),
            ])
        );
        assert_eq!(
            msg_constants("swan_msgs/PlannerStatus"),
            pairs(&[
                ("NEW_WEIGHTS", PlannerStatus::NEW_WEIGHTS.into()),
                (
                    "PREDICTED_COLLISION",
                    PlannerStatus::PREDICTED_COLLISION.into()
                ),
                ("NEW_GOAL", PlannerStatus::NEW_GOAL.into()),
                ("TRACKING_ERROR", PlannerStatus::TRACKING_ERROR.into()),
                ("PERIODIC", PlannerStatus::PERIODIC.into()),
                ("PLAN_EXHAUSTED", PlannerStatus::PLAN_EXHAUSTED.into()),
                ("STALLED", PlannerStatus::STALLED.into()),
                ("PLAN_NONE", PlannerStatus::PLAN_NONE.into()),
                ("PLAN_UNCHANGED", PlannerStatus::PLAN_UNCHANGED.into()),
                ("PLAN_OPTIMISED", PlannerStatus::PLAN_OPTIMISED.into()),
                (
                    "PLAN_KEPT_PREVIOUS",
                    PlannerStatus::PLAN_KEPT_PREVIOUS.into()
                ),
                ("PLAN_BRAKING", PlannerStatus::PLAN_BRAKING.into()),
                ("WEIGHTS_DEFAULT", PlannerStatus::WEIGHTS_DEFAULT.into()),
                ("WEIGHTS_POLICY", PlannerStatus::WEIGHTS_POLICY.into()),
                ("WEIGHTS_FIXED", PlannerStatus::WEIGHTS_FIXED.into()),
                (
                    "WEIGHTS_POLICY_FALLBACK",
                    PlannerStatus::WEIGHTS_POLICY_FALLBACK.into()
                ),
                ("WEIGHTS_TIMEOUT", PlannerStatus::WEIGHTS_TIMEOUT.into()),
                ("HOLD_NONE", PlannerStatus::HOLD_NONE.into()),
                ("HOLD_ODOM", PlannerStatus::HOLD_ODOM.into()),
                ("HOLD_COSTMAP", PlannerStatus::HOLD_COSTMAP.into()),
                ("HOLD_PEOPLE", PlannerStatus::HOLD_PEOPLE.into()),
                (
                    "HOLD_GOAL_UNAVAILABLE",
                    PlannerStatus::HOLD_GOAL_UNAVAILABLE.into()
                ),
                ("HOLD_CANCELLED", PlannerStatus::HOLD_CANCELLED.into()),
            ])
        );
        assert_eq!(
            msg_constants("swan_msgs/EpisodeEvent"),
            pairs(&[
                ("START", EpisodeEvent::START.into()),
                ("GOAL_REACHED", EpisodeEvent::GOAL_REACHED.into()),
                ("COLLISION", EpisodeEvent::COLLISION.into()),
                ("TIMEOUT", EpisodeEvent::TIMEOUT.into()),
                ("END", EpisodeEvent::END.into()),
            ])
        );
        use crate::visualization_msgs::Marker as M;
        assert_eq!(
            msg_constants("visualization_msgs/Marker"),
            pairs(&[
                ("ARROW", M::ARROW.into()),
                ("CUBE", M::CUBE.into()),
                ("SPHERE", M::SPHERE.into()),
                ("CYLINDER", M::CYLINDER.into()),
                ("LINE_STRIP", M::LINE_STRIP.into()),
                ("LINE_LIST", M::LINE_LIST.into()),
                ("CUBE_LIST", M::CUBE_LIST.into()),
                ("SPHERE_LIST", M::SPHERE_LIST.into()),
                ("POINTS", M::POINTS.into()),
                ("TEXT_VIEW_FACING", M::TEXT_VIEW_FACING.into()),
                ("MESH_RESOURCE", M::MESH_RESOURCE.into()),
                ("TRIANGLE_LIST", M::TRIANGLE_LIST.into()),
                ("ARROW_STRIP", M::ARROW_STRIP.into()),
                ("ADD", M::ADD.into()),
                ("MODIFY", M::MODIFY.into()),
                ("DELETE", M::DELETE.into()),
                ("DELETEALL", M::DELETEALL.into()),
            ])
        );
    }

    #[test]
    fn source_kind_knows_the_three_sources_and_keeps_unknown_bytes() {
        for kind in [
            WeightSource::Policy,
            WeightSource::Fallback,
            WeightSource::Fixed,
        ] {
            let msg = PlannerWeights {
                source: kind.into(),
                ..PlannerWeights::default()
            };
            assert_eq!(msg.source_kind(), Some(kind));
        }
        let msg = PlannerWeights {
            source: 9,
            ..PlannerWeights::default()
        };
        assert_eq!(msg.source_kind(), None);
    }

    #[test]
    fn poly_piece_rows_split_x_then_y() {
        let mut piece = PolyPiece::default();
        piece.coefficients[0] = 1.0;
        piece.coefficients[6] = 2.0;
        let (x, y) = piece.rows();
        assert_eq!((x.len(), y.len(), x[0], y[0]), (6, 6, 1.0, 2.0));
    }
}
