//! `TrajTrackerParams`: every setting of the tracker node, with units in the names.

use serde::{Deserialize, Serialize};
use swan_common::Footprint;
use swan_common::params::{NodeParams, Violation, check_positive, check_range, check_range_int};

/// Which kinematics the controller predicts with.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DriveModel {
    /// Kinematic bicycle (front-wheel steering, `base_link` on the rear axle): the second
    /// actuator is the steering angle.
    #[default]
    CarLike,
    /// Unicycle (differential drive): the second actuator is the yaw rate.
    DiffDrive,
}

/// Actuator limits the MPC respects. They bound the *commands* the tracker sends, so they
/// must not exceed what the base can do (the plant clips anything beyond its own limits,
/// which the prediction would not know about).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LimitParams {
    /// Highest commanded forward speed, m/s.
    pub max_speed_mps: f64,
    /// Lowest commanded speed, m/s (negative allows reversing; 0 forbids it).
    pub min_speed_mps: f64,
    /// Largest rate at which the commanded |speed| grows, m/s^2.
    pub max_accel_mps2: f64,
    /// Largest rate at which the commanded |speed| shrinks, m/s^2 (normal tracking).
    pub max_decel_mps2: f64,
    /// Largest commanded steering angle either way, rad (car-like).
    pub max_steer_rad: f64,
    /// Largest rate of the commanded steering angle, rad/s (car-like).
    pub max_steer_rate_radps: f64,
    /// Largest commanded yaw rate either way, rad/s (diff-drive).
    pub max_yaw_rate_radps: f64,
    /// Largest rate of the commanded yaw rate, rad/s^2 (diff-drive).
    pub max_yaw_accel_radps2: f64,
}

impl Default for LimitParams {
    fn default() -> Self {
        Self {
            max_speed_mps: 1.5,
            // The planner's back-out manoeuvre reverses at 0.3 m/s; the MPC reverses only
            // where the reference does (a forward reference keeps a floor of 0).
            min_speed_mps: -0.5,
            max_accel_mps2: 1.5,
            max_decel_mps2: 2.5,
            max_steer_rad: 0.6,
            max_steer_rate_radps: 1.5,
            max_yaw_rate_radps: 1.5,
            max_yaw_accel_radps2: 3.0,
        }
    }
}

/// The base's response to commands, as the prediction models it: a first-order lag from the
/// commanded to the actual value (0 s: the actual value follows at once).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActuatorParams {
    /// Time constant of the speed response, seconds.
    pub speed_time_constant_s: f64,
    /// Time constant of the steering (car-like) or yaw-rate (diff-drive) response, seconds.
    pub turn_time_constant_s: f64,
    /// Above this |measured speed| (m/s) the actual steering angle is re-estimated from the
    /// odometry yaw rate (`atan(L omega / v)`); below it only the lag model predicts it.
    pub steer_from_yaw_rate_min_speed_mps: f64,
    /// Weight of the odometry-based steering estimate against the lag model's, in [0, 1].
    pub steer_estimate_gain: f64,
    /// When the tracker takes over (first cycle with a trajectory after idling) and
    /// |measured speed - commanded speed| exceeds this (m/s), the speed command starts from
    /// the measurement (the base was already moving) instead of braking it first.
    pub speed_resync_mps: f64,
}

impl Default for ActuatorParams {
    fn default() -> Self {
        Self {
            speed_time_constant_s: 0.15,
            turn_time_constant_s: 0.08,
            steer_from_yaw_rate_min_speed_mps: 0.3,
            steer_estimate_gain: 0.3,
            speed_resync_mps: 0.5,
        }
    }
}

/// MPC horizon, cost weights and solver settings. Costs are `0.5 * w * e^2` per horizon step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcParams {
    /// Number of prediction steps.
    pub horizon_steps: i64,
    /// Length of one prediction step, seconds.
    pub step_s: f64,
    /// Weight on the position error across the reference heading, 1/m^2.
    pub w_lateral: f64,
    /// Weight on the position error along the reference heading, 1/m^2.
    pub w_longitudinal: f64,
    /// Weight on the heading error, 1/rad^2.
    pub w_yaw: f64,
    /// Weight on the speed error, s^2/m^2.
    pub w_speed: f64,
    /// Weight on the steering-angle (car-like) or yaw-rate (diff-drive) error against the
    /// reference curvature's.
    pub w_turn: f64,
    /// Weight on the commanded acceleration, s^4/m^2.
    pub w_accel: f64,
    /// Weight on the commanded steering rate (or yaw acceleration).
    pub w_turn_rate: f64,
    /// Multiplier of the state weights at the last horizon step (terminal cost).
    pub terminal_factor: f64,
    /// Interior-point iteration limit; a solve that hits it counts as failed (the robot brakes).
    pub max_iterations: i64,
    /// Absolute and relative duality-gap tolerance of the QP solver.
    pub tolerance: f64,
}

impl Default for MpcParams {
    fn default() -> Self {
        Self {
            horizon_steps: 20,
            step_s: 0.05,
            w_lateral: 200.0,
            w_longitudinal: 100.0,
            w_yaw: 20.0,
            w_speed: 5.0,
            w_turn: 1.0,
            w_accel: 0.5,
            w_turn_rate: 0.5,
            terminal_factor: 5.0,
            max_iterations: 50,
            tolerance: 1e-7,
        }
    }
}

/// How the reference is read from the planner's trajectory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReferenceParams {
    /// Below this reference speed (m/s) the heading is not taken from the velocity (which is
    /// numerically meaningless there) but from the path ahead or the last good heading.
    pub low_speed_mps: f64,
    /// How far ahead in time to look for the path direction at low speed, seconds.
    pub low_speed_lookahead_s: f64,
    /// When the robot is behind the time-indexed reference point by more than this distance
    /// along the path (m), the reference time is moved back to the closest point.
    pub reanchor_lag_m: f64,
    /// Past the trajectory's end, the robot counts as arrived within this distance of the
    /// final point (m); it then stops instead of creeping.
    pub goal_tolerance_m: f64,
    /// Whether a trajectory may be driven backwards (the reference heading is then the
    /// velocity direction flipped, and the speed negative, where continuity asks for it).
    pub allow_reverse: bool,
}

impl Default for ReferenceParams {
    fn default() -> Self {
        Self {
            low_speed_mps: 0.05,
            low_speed_lookahead_s: 0.5,
            reanchor_lag_m: 0.3,
            goal_tolerance_m: 0.1,
            allow_reverse: true,
        }
    }
}

/// The safety layer: obstacle stop and input watchdogs. Independent of the plan.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyParams {
    /// The robot's footprint in `base_link`.
    pub footprint: Footprint,
    /// Extra clearance on each side of the footprint in the stop zone, m.
    pub lateral_margin_m: f64,
    /// Stop-zone length at standstill, beyond the bumper, m.
    pub zone_base_m: f64,
    /// Reaction time: the zone grows by `v * (reaction_time_s + scan age)`, seconds.
    pub reaction_time_s: f64,
    /// Deceleration used both to size the zone (`v^2 / (2 a)`) and to brake, m/s^2.
    pub brake_decel_mps2: f64,
    /// Near-field cone (the authors' rule): stop for any point within this range of the
    /// bumper in the direction of motion, m (0 disables the cone).
    pub cone_range_m: f64,
    /// Half opening angle of the near-field cone, rad.
    pub cone_half_angle_rad: f64,
    /// After an obstacle stop, the zone must stay clear this long before moving again, s.
    pub resume_delay_s: f64,
    /// After that delay the robot moves on at the highest speed whose zone is clear, kept
    /// this far below the speed whose zone is clear so that the base's lag behind a falling
    /// command does not trip a new stop, m/s.
    pub approach_slack_mps: f64,
    /// Speed limit while approaching; the near-field cone is off then (the swept zone along
    /// the commanded arc still holds), m/s.
    pub approach_max_speed_mps: f64,
    /// People speed limit: a tracked person predicted (constant velocity, over
    /// `people_horizon_s`, the robot moving on along its command) to come closer to the
    /// footprint than this caps the speed at `people_max_speed_mps`, m (0 disables the limit).
    pub people_slow_distance_m: f64,
    /// How far ahead each person's motion is predicted for the people speed limit, s.
    pub people_horizon_s: f64,
    /// The speed a person that close allows; below the evaluation's v_safe (0.4 m/s) with room
    /// for the base's lag behind a falling command, m/s.
    pub people_max_speed_mps: f64,
    /// People older than this no longer limit the speed (the stop zone on the scans still
    /// covers them), s.
    pub people_timeout_s: f64,
    /// Odometry older than this brakes the robot, s.
    pub odom_timeout_s: f64,
    /// A trajectory received longer ago than this brakes the robot, s.
    pub trajectory_timeout_s: f64,
    /// Obstacle points older than this brake the robot (the zone cannot be checked), s.
    pub scan_timeout_s: f64,
    /// Stamps further than this in the future are rejected as invalid, s.
    pub max_future_stamp_s: f64,
    /// Odometry speeds beyond this magnitude are rejected as invalid, m/s.
    pub odom_max_speed_mps: f64,
    /// Odometry yaw rates beyond this magnitude are rejected as invalid, rad/s.
    pub odom_max_yaw_rate_radps: f64,
    /// Odometry positions beyond this distance from the frame origin are rejected, m.
    pub odom_max_position_m: f64,
}

impl SafetyParams {
    /// The zone checked once the robot has stopped for an obstacle: the same, without the
    /// near-field cone (see the tracker's approach after a stop).
    pub fn approach_zone(&self) -> SafetyParams {
        SafetyParams {
            cone_range_m: 0.0,
            ..self.clone()
        }
    }
}

impl Default for SafetyParams {
    fn default() -> Self {
        Self {
            footprint: Footprint {
                front_m: 0.85,
                rear_m: 0.2,
                width_m: 0.7,
            },
            lateral_margin_m: 0.05,
            zone_base_m: 0.3,
            reaction_time_s: 0.2,
            brake_decel_mps2: 2.0,
            cone_range_m: 0.75,
            cone_half_angle_rad: 0.3,
            resume_delay_s: 0.5,
            approach_slack_mps: 0.1,
            approach_max_speed_mps: 0.3,
            people_slow_distance_m: 0.3,
            people_horizon_s: 0.5,
            people_max_speed_mps: 0.35,
            people_timeout_s: 0.5,
            odom_timeout_s: 0.25,
            trajectory_timeout_s: 2.0,
            scan_timeout_s: 0.5,
            max_future_stamp_s: 0.1,
            odom_max_speed_mps: 5.0,
            odom_max_yaw_rate_radps: 10.0,
            odom_max_position_m: 1.0e6,
        }
    }
}

/// Parameters of the `traj_tracker` node.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrajTrackerParams {
    /// Prediction model: `car_like` (bicycle) or `diff_drive` (unicycle).
    pub drive: DriveModel,
    /// Rear axle (`base_link`) to front axle, m (car-like).
    pub wheelbase_m: f64,
    /// Rate at which the node runs the controller and publishes `/cmd_vel`, Hz.
    pub rate_hz: f64,
    pub limits: LimitParams,
    pub actuator: ActuatorParams,
    pub mpc: MpcParams,
    pub reference: ReferenceParams,
    pub safety: SafetyParams,
}

impl Default for TrajTrackerParams {
    fn default() -> Self {
        Self {
            drive: DriveModel::CarLike,
            wheelbase_m: 0.65,
            rate_hz: 50.0,
            limits: LimitParams::default(),
            actuator: ActuatorParams::default(),
            mpc: MpcParams::default(),
            reference: ReferenceParams::default(),
            safety: SafetyParams::default(),
        }
    }
}

impl TrajTrackerParams {
    /// Nominal control period, seconds.
    pub fn period_s(&self) -> f64 {
        1.0 / self.rate_hz
    }

    /// Number of MPC steps as an index type (validated to be in range).
    pub fn horizon(&self) -> usize {
        self.mpc.horizon_steps.clamp(1, MAX_HORIZON_STEPS) as usize
    }
}

/// Longest horizon accepted: beyond this one solve no longer fits a control period.
pub const MAX_HORIZON_STEPS: i64 = 200;

impl NodeParams for TrajTrackerParams {
    fn validate(&self) -> Result<(), Violation> {
        check_range("wheelbase_m", self.wheelbase_m, 0.05, 10.0)?;
        check_range("rate_hz", self.rate_hz, 1.0, 1000.0)?;

        let l = &self.limits;
        check_range("limits.max_speed_mps", l.max_speed_mps, 0.01, 20.0)?;
        check_range(
            "limits.min_speed_mps",
            l.min_speed_mps,
            -l.max_speed_mps,
            0.0,
        )?;
        check_positive("limits.max_accel_mps2", l.max_accel_mps2)?;
        check_positive("limits.max_decel_mps2", l.max_decel_mps2)?;
        check_range("limits.max_steer_rad", l.max_steer_rad, 0.01, 1.4)?;
        check_positive("limits.max_steer_rate_radps", l.max_steer_rate_radps)?;
        check_positive("limits.max_yaw_rate_radps", l.max_yaw_rate_radps)?;
        check_positive("limits.max_yaw_accel_radps2", l.max_yaw_accel_radps2)?;

        let a = &self.actuator;
        check_range(
            "actuator.speed_time_constant_s",
            a.speed_time_constant_s,
            0.0,
            5.0,
        )?;
        check_range(
            "actuator.turn_time_constant_s",
            a.turn_time_constant_s,
            0.0,
            5.0,
        )?;
        check_range(
            "actuator.steer_from_yaw_rate_min_speed_mps",
            a.steer_from_yaw_rate_min_speed_mps,
            0.01,
            20.0,
        )?;
        check_range(
            "actuator.steer_estimate_gain",
            a.steer_estimate_gain,
            0.0,
            1.0,
        )?;
        check_positive("actuator.speed_resync_mps", a.speed_resync_mps)?;

        let m = &self.mpc;
        check_range_int("mpc.horizon_steps", m.horizon_steps, 2, MAX_HORIZON_STEPS)?;
        check_range("mpc.step_s", m.step_s, 0.005, 1.0)?;
        for (key, w) in [
            ("mpc.w_lateral", m.w_lateral),
            ("mpc.w_longitudinal", m.w_longitudinal),
            ("mpc.w_yaw", m.w_yaw),
            ("mpc.w_speed", m.w_speed),
            ("mpc.w_turn", m.w_turn),
        ] {
            check_range(key, w, 0.0, 1e6)?;
        }
        // Input weights must be strictly positive: they make the QP strictly convex in the
        // inputs, so the solution is unique and the command cannot chatter between optima.
        for (key, w) in [
            ("mpc.w_accel", m.w_accel),
            ("mpc.w_turn_rate", m.w_turn_rate),
        ] {
            check_range(key, w, 1e-6, 1e6)?;
        }
        check_range("mpc.terminal_factor", m.terminal_factor, 0.0, 1e3)?;
        check_range_int("mpc.max_iterations", m.max_iterations, 1, 1000)?;
        check_range("mpc.tolerance", m.tolerance, 1e-12, 1e-2)?;

        let r = &self.reference;
        check_range("reference.low_speed_mps", r.low_speed_mps, 1e-4, 1.0)?;
        check_range(
            "reference.low_speed_lookahead_s",
            r.low_speed_lookahead_s,
            0.0,
            10.0,
        )?;
        check_range("reference.reanchor_lag_m", r.reanchor_lag_m, 0.01, 100.0)?;
        check_range("reference.goal_tolerance_m", r.goal_tolerance_m, 0.0, 10.0)?;
        if r.allow_reverse && l.min_speed_mps >= 0.0 {
            return Err(Violation::new(
                "reference.allow_reverse",
                true,
                "false unless limits.min_speed_mps < 0",
            ));
        }

        let s = &self.safety;
        check_range("safety.footprint.front_m", s.footprint.front_m, 0.0, 10.0)?;
        check_range("safety.footprint.rear_m", s.footprint.rear_m, 0.0, 10.0)?;
        check_range("safety.footprint.width_m", s.footprint.width_m, 0.05, 10.0)?;
        check_positive("safety.footprint.length_m", s.footprint.length_m())?;
        check_range("safety.lateral_margin_m", s.lateral_margin_m, 0.0, 5.0)?;
        check_range("safety.zone_base_m", s.zone_base_m, 0.0, 10.0)?;
        check_range("safety.reaction_time_s", s.reaction_time_s, 0.0, 5.0)?;
        check_range("safety.brake_decel_mps2", s.brake_decel_mps2, 0.1, 20.0)?;
        check_range("safety.cone_range_m", s.cone_range_m, 0.0, 10.0)?;
        check_range(
            "safety.cone_half_angle_rad",
            s.cone_half_angle_rad,
            0.0,
            std::f64::consts::FRAC_PI_2,
        )?;
        check_range("safety.resume_delay_s", s.resume_delay_s, 0.0, 60.0)?;
        check_range("safety.approach_slack_mps", s.approach_slack_mps, 0.0, 2.0)?;
        check_range(
            "safety.approach_max_speed_mps",
            s.approach_max_speed_mps,
            0.0,
            5.0,
        )?;
        check_range(
            "safety.people_slow_distance_m",
            s.people_slow_distance_m,
            0.0,
            5.0,
        )?;
        check_range("safety.people_horizon_s", s.people_horizon_s, 0.0, 5.0)?;
        check_range(
            "safety.people_max_speed_mps",
            s.people_max_speed_mps,
            0.0,
            5.0,
        )?;
        check_range("safety.people_timeout_s", s.people_timeout_s, 1e-3, 10.0)?;
        check_range("safety.odom_timeout_s", s.odom_timeout_s, 1e-3, 10.0)?;
        check_range(
            "safety.trajectory_timeout_s",
            s.trajectory_timeout_s,
            1e-3,
            600.0,
        )?;
        check_range("safety.scan_timeout_s", s.scan_timeout_s, 1e-3, 10.0)?;
        check_range("safety.max_future_stamp_s", s.max_future_stamp_s, 0.0, 10.0)?;
        check_positive("safety.odom_max_speed_mps", s.odom_max_speed_mps)?;
        check_positive("safety.odom_max_yaw_rate_radps", s.odom_max_yaw_rate_radps)?;
        check_positive("safety.odom_max_position_m", s.odom_max_position_m)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        TrajTrackerParams::default()
            .validate()
            .expect("defaults must validate");
    }

    #[test]
    fn violations_name_key_and_value() {
        let mut p = TrajTrackerParams::default();
        p.mpc.horizon_steps = 1;
        let v = p.validate().expect_err("horizon 1 is too short");
        assert_eq!(v.key, "mpc.horizon_steps");
        assert_eq!(v.value, "1");

        let mut p = TrajTrackerParams::default();
        p.limits.min_speed_mps = 0.5;
        let v = p.validate().expect_err("min speed above zero");
        assert_eq!(v.key, "limits.min_speed_mps");

        let mut p = TrajTrackerParams::default();
        p.mpc.w_accel = 0.0;
        assert_eq!(
            p.validate().expect_err("zero input weight").key,
            "mpc.w_accel"
        );

        let mut p = TrajTrackerParams::default();
        p.safety.odom_timeout_s = f64::NAN;
        assert_eq!(
            p.validate().expect_err("NaN timeout").key,
            "safety.odom_timeout_s"
        );

        let mut p = TrajTrackerParams::default();
        p.reference.allow_reverse = true;
        p.limits.min_speed_mps = 0.0;
        assert_eq!(
            p.validate()
                .expect_err("reverse without negative speeds")
                .key,
            "reference.allow_reverse"
        );
    }

    #[test]
    fn loads_from_ros_layout_with_overrides() {
        let loaded = swan_common::params::load::<TrajTrackerParams>(
            "traj_tracker",
            "/",
            &[],
            &[
                ("mpc.horizon_steps".into(), "30".into()),
                ("drive".into(), "diff_drive".into()),
            ],
        )
        .expect("load");
        assert_eq!(loaded.params.mpc.horizon_steps, 30);
        assert_eq!(loaded.params.drive, DriveModel::DiffDrive);
        let err = swan_common::params::load::<TrajTrackerParams>(
            "traj_tracker",
            "/",
            &[],
            &[("mpc.step_s".into(), "-1".into())],
        )
        .expect_err("negative step");
        assert!(err.to_string().contains("mpc.step_s"), "{err}");
    }
}
