//! The simulated robot: a car-like (kinematic bicycle) or differential-drive base with
//! first-order actuator lag, speed/acceleration/steering limits, and dead-reckoning odometry
//! with optional seeded noise.
//!
//! The model is the plant for the trajectory tracker's tests as well as the simulator's robot,
//! so [`step`] is deterministic (same inputs, same bits) and has no hidden state: everything
//! it changes is in [`RobotState`].
//!
//! `base_link` is the centre of the rear axle (the point whose velocity is along the heading
//! for a bicycle model), REP 103 axes: x forward, y left.
//!
//! ```
//! use swan_sim::robot::{Command, RobotParams, RobotState, step};
//! use swan_common::Pose2;
//! let p = RobotParams::default();
//! let mut s = RobotState::at(Pose2::new(0.0, 0.0, 0.0));
//! for _ in 0..100 {
//!     step(&p, &mut s, &Command { speed_mps: 1.0, steer_rad: 0.0 }, 0.02).unwrap();
//! }
//! assert!(s.speed_mps > 0.9 && s.pose.x_m > 1.0);
//! ```

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use swan_common::params::{NodeParams, Violation, check_positive, check_range};
use swan_common::{DVec2, Footprint, Pose2, wrap_angle};

/// How the base turns.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Drive {
    /// Front-wheel steering, rear-axle drive (kinematic bicycle model); cannot turn on the spot.
    #[default]
    CarLike,
    /// Two driven wheels on the `base_link` axle; turns on the spot, yaw rate is an actuator.
    DiffDrive,
}

/// Geometry and actuator limits of the robot. Defaults describe a small delivery robot
/// (about 1.05 m x 0.70 m, 0.65 m wheelbase, 1.5 m/s top speed).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotParams {
    /// Kinematics: `car_like` (bicycle model) or `diff_drive`.
    pub drive: Drive,
    /// Distance between the rear axle (`base_link`) and the front axle, metres (car-like).
    pub wheelbase_m: f64,
    /// Largest front-wheel steering angle either way, radians (car-like).
    pub max_steer_rad: f64,
    /// Largest steering angle rate, radians per second (car-like).
    pub max_steer_rate_radps: f64,
    /// First-order time constant of the steering actuator, seconds (0: no lag).
    pub steer_time_constant_s: f64,
    /// Top forward speed, metres per second.
    pub max_speed_mps: f64,
    /// Lowest (reverse) speed, metres per second; 0 forbids reversing, must be <= 0.
    pub min_speed_mps: f64,
    /// Largest acceleration that increases |speed|, m/s^2.
    pub max_accel_mps2: f64,
    /// Largest deceleration (braking, |speed| decreasing), m/s^2.
    pub max_decel_mps2: f64,
    /// First-order time constant of the drive (speed) actuator, seconds (0: no lag).
    pub speed_time_constant_s: f64,
    /// Largest yaw rate either way, rad/s (diff-drive; car-like yaw rate follows from the steer).
    pub max_yaw_rate_radps: f64,
    /// Largest yaw acceleration, rad/s^2 (diff-drive).
    pub max_yaw_accel_radps2: f64,
    /// First-order time constant of the yaw-rate response, seconds (diff-drive, 0: no lag).
    pub yaw_rate_time_constant_s: f64,
    /// Rectangular footprint around `base_link`.
    pub footprint: Footprint,
    /// Longest internal integration step, seconds; `step` splits longer `dt_s` evenly.
    pub integration_step_s: f64,
}

impl Default for RobotParams {
    fn default() -> Self {
        Self {
            drive: Drive::CarLike,
            wheelbase_m: 0.65,
            max_steer_rad: 0.6,
            max_steer_rate_radps: 1.5,
            steer_time_constant_s: 0.08,
            max_speed_mps: 1.5,
            min_speed_mps: -0.5,
            max_accel_mps2: 1.5,
            max_decel_mps2: 2.5,
            speed_time_constant_s: 0.15,
            max_yaw_rate_radps: 1.5,
            max_yaw_accel_radps2: 3.0,
            yaw_rate_time_constant_s: 0.1,
            footprint: Footprint {
                front_m: 0.85,
                rear_m: 0.2,
                width_m: 0.7,
            },
            integration_step_s: 0.005,
        }
    }
}

impl RobotParams {
    /// Checks every field; keys are relative to the struct (prefix them when nested).
    pub fn check(&self) -> Result<(), Violation> {
        check_range("wheelbase_m", self.wheelbase_m, 0.05, 10.0)?;
        check_range("max_steer_rad", self.max_steer_rad, 0.01, 1.4)?;
        check_positive("max_steer_rate_radps", self.max_steer_rate_radps)?;
        check_range(
            "steer_time_constant_s",
            self.steer_time_constant_s,
            0.0,
            5.0,
        )?;
        check_range("max_speed_mps", self.max_speed_mps, 0.01, 20.0)?;
        check_range(
            "min_speed_mps",
            self.min_speed_mps,
            -self.max_speed_mps,
            0.0,
        )?;
        check_positive("max_accel_mps2", self.max_accel_mps2)?;
        check_positive("max_decel_mps2", self.max_decel_mps2)?;
        check_range(
            "speed_time_constant_s",
            self.speed_time_constant_s,
            0.0,
            5.0,
        )?;
        check_positive("max_yaw_rate_radps", self.max_yaw_rate_radps)?;
        check_positive("max_yaw_accel_radps2", self.max_yaw_accel_radps2)?;
        check_range(
            "yaw_rate_time_constant_s",
            self.yaw_rate_time_constant_s,
            0.0,
            5.0,
        )?;
        check_range("footprint.front_m", self.footprint.front_m, 0.0, 10.0)?;
        check_range("footprint.rear_m", self.footprint.rear_m, 0.0, 10.0)?;
        check_range("footprint.width_m", self.footprint.width_m, 0.05, 10.0)?;
        check_positive("footprint.length_m", self.footprint.length_m())?;
        check_range("integration_step_s", self.integration_step_s, 1e-4, 0.1)
    }

    /// Steering angle that gives yaw rate `yaw_rate_radps` at speed `speed_mps`
    /// (`atan(L * omega / v)`), clamped to the steering limit.
    ///
    /// At (near) standstill the formula is singular; there the limit from forward motion is
    /// used (`v -> 0+` with the sign of `omega`), so a pure rotation request pre-steers the
    /// wheels fully towards the turn, and a zero twist straightens them.
    pub fn steer_for(&self, speed_mps: f64, yaw_rate_radps: f64) -> f64 {
        // Below this speed atan(L w / v) swings wildly with noise in v; the clamp is what a
        // driver does when asked to turn while standing.
        const STANDSTILL_MPS: f64 = 0.05;
        if !speed_mps.is_finite() || !yaw_rate_radps.is_finite() {
            return 0.0;
        }
        let v = if speed_mps.abs() < STANDSTILL_MPS {
            STANDSTILL_MPS
        } else {
            speed_mps
        };
        (self.wheelbase_m * yaw_rate_radps / v)
            .atan()
            .clamp(-self.max_steer_rad, self.max_steer_rad)
    }

    /// Yaw rate of a bicycle at speed `speed_mps` with steering angle `steer_rad`.
    pub fn yaw_rate_for(&self, speed_mps: f64, steer_rad: f64) -> f64 {
        speed_mps * steer_rad.tan() / self.wheelbase_m
    }

    /// Smallest turning radius of the car-like base (at the rear axle), metres.
    pub fn min_turn_radius_m(&self) -> f64 {
        self.wheelbase_m / self.max_steer_rad.tan()
    }
}

impl NodeParams for RobotParams {
    fn validate(&self) -> Result<(), Violation> {
        self.check()
    }
}

/// A car-like command: wheel speed at `base_link` and front-wheel steering angle.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Command {
    /// Desired speed along the heading, m/s (negative: reverse).
    pub speed_mps: f64,
    /// Desired front-wheel steering angle, radians (positive turns left).
    pub steer_rad: f64,
}

/// A `/cmd_vel`-style command: forward speed and yaw rate.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    /// Desired speed along the heading, m/s.
    pub speed_mps: f64,
    /// Desired yaw rate, rad/s (CCW positive).
    pub yaw_rate_radps: f64,
}

impl Command {
    pub const STOP: Command = Command {
        speed_mps: 0.0,
        steer_rad: 0.0,
    };

    /// The car-like command that realises `twist` (see [`RobotParams::steer_for`]).
    pub fn from_twist(params: &RobotParams, twist: &Twist) -> Command {
        Command {
            speed_mps: twist.speed_mps,
            steer_rad: params.steer_for(twist.speed_mps, twist.yaw_rate_radps),
        }
    }

    pub fn is_finite(&self) -> bool {
        self.speed_mps.is_finite() && self.steer_rad.is_finite()
    }
}

/// The full physical state of the base.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RobotState {
    /// Pose of `base_link` in the world (`map`) frame.
    pub pose: Pose2,
    /// Speed along the heading, m/s.
    pub speed_mps: f64,
    /// Front-wheel steering angle, radians (car-like; 0 for diff-drive).
    pub steer_rad: f64,
    /// Yaw rate, rad/s.
    pub yaw_rate_radps: f64,
    /// Acceleration along the heading over the last step, m/s^2.
    pub accel_mps2: f64,
    /// Commands rejected because they held NaN or infinity (the base brakes instead).
    pub invalid_commands: u64,
}

impl RobotState {
    /// At rest at `pose`.
    pub fn at(pose: Pose2) -> Self {
        Self {
            pose,
            ..Self::default()
        }
    }

    /// Velocity of `base_link` in the world frame.
    pub fn velocity_mps(&self) -> DVec2 {
        self.pose.heading() * self.speed_mps
    }

    /// Footprint corners in the world frame.
    pub fn corners(&self, params: &RobotParams) -> [DVec2; 4] {
        params.footprint.corners_at(&self.pose)
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RobotError {
    #[error("time step dt_s = {dt_s} must be finite, > 0 and <= 10 s")]
    BadTimeStep { dt_s: f64 },
}

/// What the actuators are asked for, whichever way the command came.
#[derive(Clone, Copy, Debug)]
enum Target {
    Steer { speed_mps: f64, steer_rad: f64 },
    YawRate { speed_mps: f64, yaw_rate_radps: f64 },
}

/// Advances the robot by `dt_s` under a car-like command.
///
/// A diff-drive base realises the command as the yaw rate a bicycle with `wheelbase_m` would
/// have. Non-finite commands are counted in `invalid_commands` and replaced by a stop.
pub fn step(
    params: &RobotParams,
    state: &mut RobotState,
    cmd: &Command,
    dt_s: f64,
) -> Result<(), RobotError> {
    let target = if cmd.is_finite() {
        match params.drive {
            Drive::CarLike => Target::Steer {
                speed_mps: cmd.speed_mps,
                steer_rad: cmd.steer_rad,
            },
            Drive::DiffDrive => Target::YawRate {
                speed_mps: cmd.speed_mps,
                yaw_rate_radps: params.yaw_rate_for(
                    cmd.speed_mps,
                    cmd.steer_rad
                        .clamp(-params.max_steer_rad, params.max_steer_rad),
                ),
            },
        }
    } else {
        state.invalid_commands += 1;
        stop_target(params, state)
    };
    advance(params, state, target, dt_s)
}

/// Advances the robot by `dt_s` under a `/cmd_vel`-style command.
///
/// A car-like base converts it with [`Command::from_twist`]; a diff-drive base tracks it
/// directly. Non-finite commands are counted in `invalid_commands` and replaced by a stop.
pub fn step_twist(
    params: &RobotParams,
    state: &mut RobotState,
    twist: &Twist,
    dt_s: f64,
) -> Result<(), RobotError> {
    let target = if twist.speed_mps.is_finite() && twist.yaw_rate_radps.is_finite() {
        match params.drive {
            Drive::CarLike => {
                let c = Command::from_twist(params, twist);
                Target::Steer {
                    speed_mps: c.speed_mps,
                    steer_rad: c.steer_rad,
                }
            }
            Drive::DiffDrive => Target::YawRate {
                speed_mps: twist.speed_mps,
                yaw_rate_radps: twist.yaw_rate_radps,
            },
        }
    } else {
        state.invalid_commands += 1;
        stop_target(params, state)
    };
    advance(params, state, target, dt_s)
}

fn stop_target(params: &RobotParams, state: &RobotState) -> Target {
    match params.drive {
        // Keep the wheels where they are: a braking car does not straighten its steering.
        Drive::CarLike => Target::Steer {
            speed_mps: 0.0,
            steer_rad: state.steer_rad,
        },
        Drive::DiffDrive => Target::YawRate {
            speed_mps: 0.0,
            yaw_rate_radps: 0.0,
        },
    }
}

/// One first-order lag step from `x` towards `target` over `h` (exact for the linear ODE),
/// then limited to a change of at most `max_rate * h`.
fn lag(x: f64, target: f64, tau_s: f64, h: f64, max_up: f64, max_down: f64) -> f64 {
    let next = if tau_s > 0.0 {
        target + (x - target) * (-h / tau_s).exp()
    } else {
        target
    };
    (next - x).clamp(-max_down * h, max_up * h) + x
}

/// Speed update: the lag towards the (clamped) target, then the deceleration limit while
/// |v| shrinks and the acceleration limit while it grows.
fn speed_step(params: &RobotParams, v: f64, target: f64, h: f64) -> f64 {
    let target = target.clamp(params.min_speed_mps, params.max_speed_mps);
    let unlimited = lag(
        v,
        target,
        params.speed_time_constant_s,
        h,
        f64::INFINITY,
        f64::INFINITY,
    );
    let dv = unlimited - v;
    let lim = if v * dv < 0.0 {
        params.max_decel_mps2
    } else {
        params.max_accel_mps2
    };
    let next = v + dv.clamp(-lim * h, lim * h);
    // Braking stops at zero within the substep; reversing starts in the next one, under the
    // acceleration limit (a change of direction always passes through standstill).
    if v * next < 0.0 { 0.0 } else { next }
}

fn advance(
    params: &RobotParams,
    state: &mut RobotState,
    target: Target,
    dt_s: f64,
) -> Result<(), RobotError> {
    if !(dt_s.is_finite() && dt_s > 0.0 && dt_s <= 10.0) {
        return Err(RobotError::BadTimeStep { dt_s });
    }
    let n = (dt_s / params.integration_step_s).ceil().max(1.0) as usize;
    let h = dt_s / n as f64;
    let v_start = state.speed_mps;
    for _ in 0..n {
        let (v_target, heading_rate) = match target {
            Target::Steer {
                speed_mps,
                steer_rad,
            } => (speed_mps, Some(steer_rad)),
            Target::YawRate { speed_mps, .. } => (speed_mps, None),
        };
        let v0 = state.speed_mps;
        let v1 = speed_step(params, v0, v_target, h);
        let omega = match (target, heading_rate) {
            (_, Some(steer_target)) => {
                let lim = params.max_steer_rad;
                let s0 = state.steer_rad;
                let s1 = lag(
                    s0,
                    steer_target.clamp(-lim, lim),
                    params.steer_time_constant_s,
                    h,
                    params.max_steer_rate_radps,
                    params.max_steer_rate_radps,
                )
                .clamp(-lim, lim);
                state.steer_rad = s1;
                // Midpoint curvature and speed: exact arc for inputs constant over the substep.
                let omega = 0.5 * (v0 + v1) * (0.5 * (s0 + s1)).tan() / params.wheelbase_m;
                state.yaw_rate_radps = params.yaw_rate_for(v1, s1);
                omega
            }
            (
                Target::YawRate {
                    yaw_rate_radps: w_target,
                    ..
                },
                None,
            ) => {
                let lim = params.max_yaw_rate_radps;
                let w0 = state.yaw_rate_radps;
                let w1 = lag(
                    w0,
                    w_target.clamp(-lim, lim),
                    params.yaw_rate_time_constant_s,
                    h,
                    params.max_yaw_accel_radps2,
                    params.max_yaw_accel_radps2,
                )
                .clamp(-lim, lim);
                state.yaw_rate_radps = w1;
                state.steer_rad = 0.0;
                0.5 * (w0 + w1)
            }
            (Target::Steer { .. }, None) => 0.0,
        };
        state.speed_mps = v1;
        state.pose = integrate_arc(&state.pose, 0.5 * (v0 + v1), omega, h);
    }
    state.accel_mps2 = (state.speed_mps - v_start) / dt_s;
    Ok(())
}

/// Pose after moving at constant speed `v` and yaw rate `omega` for `h` seconds (exact arc).
pub fn integrate_arc(pose: &Pose2, v: f64, omega: f64, h: f64) -> Pose2 {
    let th = pose.yaw_rad;
    let dth = omega * h;
    let (dx, dy) = if dth.abs() < 1e-9 {
        // Second-order Taylor term keeps the tiny-turn case smooth with the exact branch.
        let mid = th + 0.5 * dth;
        (v * h * mid.cos(), v * h * mid.sin())
    } else {
        let r = v / omega;
        (
            r * ((th + dth).sin() - th.sin()),
            -r * ((th + dth).cos() - th.cos()),
        )
    };
    Pose2::new(pose.x_m + dx, pose.y_m + dy, wrap_angle(th + dth))
}

/// Odometry noise model: multiplicative speed error and additive yaw-rate error, both
/// Gaussian, drawn per update (so drift grows like a random walk, as on wheel encoders).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OdomParams {
    /// Standard deviation of the relative speed error (0.02 = 2 %), dimensionless.
    pub speed_noise_frac: f64,
    /// Standard deviation of the additive yaw-rate error, rad/s.
    pub yaw_rate_noise_radps: f64,
    /// Constant relative speed bias (wheel radius error), dimensionless.
    pub speed_bias_frac: f64,
    /// Constant yaw-rate bias (gyro bias), rad/s.
    pub yaw_rate_bias_radps: f64,
}

impl Default for OdomParams {
    fn default() -> Self {
        Self {
            speed_noise_frac: 0.0,
            yaw_rate_noise_radps: 0.0,
            speed_bias_frac: 0.0,
            yaw_rate_bias_radps: 0.0,
        }
    }
}

impl OdomParams {
    pub fn check(&self) -> Result<(), Violation> {
        check_range("speed_noise_frac", self.speed_noise_frac, 0.0, 0.5)?;
        check_range("yaw_rate_noise_radps", self.yaw_rate_noise_radps, 0.0, 1.0)?;
        check_range("speed_bias_frac", self.speed_bias_frac, -0.5, 0.5)?;
        check_range("yaw_rate_bias_radps", self.yaw_rate_bias_radps, -1.0, 1.0)
    }

    pub fn is_noiseless(&self) -> bool {
        self.speed_noise_frac == 0.0
            && self.yaw_rate_noise_radps == 0.0
            && self.speed_bias_frac == 0.0
            && self.yaw_rate_bias_radps == 0.0
    }
}

/// Odometry as the base controller reports it (`odom` frame, `nav_msgs/Odometry` content).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct OdomReading {
    /// Pose of `base_link` in `odom` (odom origin = the robot's pose when odometry started).
    pub pose: Pose2,
    /// Measured forward speed, m/s (twist in `base_link`).
    pub speed_mps: f64,
    /// Measured yaw rate, rad/s.
    pub yaw_rate_radps: f64,
}

/// Dead-reckoning state: integrates measured speed and yaw rate, seeded noise.
#[derive(Clone, Debug)]
pub struct Odometry {
    reading: OdomReading,
    rng: ChaCha8Rng,
}

impl Odometry {
    /// Starts at the `odom` origin (the robot's current pose becomes `odom`'s origin).
    pub fn new(seed: u64) -> Self {
        Self {
            reading: OdomReading::default(),
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    pub fn reading(&self) -> &OdomReading {
        &self.reading
    }

    /// Integrates one interval of `dt_s` in which the base moved from `before` to `after`.
    ///
    /// Noise-free odometry reproduces the true motion exactly (the true pose increment is
    /// re-expressed in `odom`); noisy odometry integrates the perturbed speed and yaw rate.
    pub fn update(
        &mut self,
        params: &OdomParams,
        before: &RobotState,
        after: &RobotState,
        dt_s: f64,
    ) -> OdomReading {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return self.reading;
        }
        if params.is_noiseless() {
            let delta = before.pose.inverse().compose(&after.pose);
            self.reading = OdomReading {
                pose: self.reading.pose.compose(&delta),
                speed_mps: after.speed_mps,
                yaw_rate_radps: after.yaw_rate_radps,
            };
            return self.reading;
        }
        // Mean motion over the interval from the true increment, then perturbed as encoders
        // and a gyro would be.
        let delta = before.pose.inverse().compose(&after.pose);
        let dist = delta.position().length() * delta.position().x.signum();
        let v_true = dist / dt_s;
        let w_true = delta.yaw_rad / dt_s;
        let n1: f64 = StandardNormal.sample(&mut self.rng);
        let n2: f64 = StandardNormal.sample(&mut self.rng);
        let v = v_true * (1.0 + params.speed_bias_frac + params.speed_noise_frac * n1);
        let w = w_true + params.yaw_rate_bias_radps + params.yaw_rate_noise_radps * n2;
        self.reading.pose = integrate_arc(&self.reading.pose, v, w, dt_s);
        self.reading.speed_mps = after.speed_mps * (1.0 + params.speed_bias_frac)
            + after.speed_mps * params.speed_noise_frac * n1;
        self.reading.yaw_rate_radps =
            after.yaw_rate_radps + params.yaw_rate_bias_radps + params.yaw_rate_noise_radps * n2;
        self.reading
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn run(p: &RobotParams, s: &mut RobotState, c: Command, secs: f64, dt: f64) {
        let n = (secs / dt).round() as usize;
        for _ in 0..n {
            step(p, s, &c, dt).expect("step");
        }
    }

    #[test]
    fn straight_line_reaches_commanded_speed() {
        let p = RobotParams::default();
        let mut s = RobotState::at(Pose2::new(1.0, 2.0, 0.5));
        run(
            &p,
            &mut s,
            Command {
                speed_mps: 1.0,
                steer_rad: 0.0,
            },
            5.0,
            0.02,
        );
        assert!((s.speed_mps - 1.0).abs() < 1e-6, "{}", s.speed_mps);
        assert!((s.pose.yaw_rad - 0.5).abs() < 1e-12);
        // Moved along the heading only.
        let d = s.pose.position() - DVec2::new(1.0, 2.0);
        assert!(d.perp_dot(Pose2::new(0.0, 0.0, 0.5).heading()).abs() < 1e-9);
        // Acceleration limit: 1 m/s takes at least 1/1.5 s; lag adds about tau; so travelled
        // distance is below 5 m - 0.5 * 1/1.5 and above 5 m - 1 s.
        let dist = d.length();
        assert!(dist < 5.0 - 0.33 && dist > 4.0, "{dist}");
    }

    #[test]
    fn acceleration_and_steer_rate_limits_hold() {
        let p = RobotParams::default();
        let mut s = RobotState::default();
        let dt = 0.02;
        for i in 0..200 {
            let c = if i < 100 {
                Command {
                    speed_mps: 5.0,
                    steer_rad: 2.0,
                }
            } else {
                Command {
                    speed_mps: -5.0,
                    steer_rad: -2.0,
                }
            };
            let prev = s;
            step(&p, &mut s, &c, dt).expect("step");
            let dv = s.speed_mps - prev.speed_mps;
            let braking =
                prev.speed_mps.abs() > s.speed_mps.abs() && prev.speed_mps * s.speed_mps >= 0.0;
            let lim = if braking {
                p.max_decel_mps2
            } else {
                p.max_decel_mps2.max(p.max_accel_mps2)
            };
            assert!(dv.abs() <= lim * dt + 1e-12, "step {i}: dv {dv}");
            assert!((s.steer_rad - prev.steer_rad).abs() <= p.max_steer_rate_radps * dt + 1e-12);
            assert!(s.steer_rad.abs() <= p.max_steer_rad + 1e-15);
            assert!(s.speed_mps <= p.max_speed_mps && s.speed_mps >= p.min_speed_mps);
        }
        assert!(
            (s.speed_mps - p.min_speed_mps).abs() < 1e-3,
            "{}",
            s.speed_mps
        );
        assert!((s.steer_rad + p.max_steer_rad).abs() < 1e-3);
    }

    #[test]
    fn constant_steer_drives_a_circle_of_the_bicycle_radius() {
        let p = RobotParams {
            speed_time_constant_s: 0.0,
            steer_time_constant_s: 0.0,
            max_accel_mps2: 1e6,
            max_decel_mps2: 1e6,
            max_steer_rate_radps: 1e6,
            ..RobotParams::default()
        };
        let steer: f64 = 0.3;
        let r = p.wheelbase_m / steer.tan();
        let mut s = RobotState::default();
        let c = Command {
            speed_mps: 1.0,
            steer_rad: steer,
        };
        // First substep ramps in; after that every substep is an exact arc of radius r.
        step(&p, &mut s, &c, p.integration_step_s).expect("step");
        let centre =
            s.pose.position() + DVec2::new(-s.pose.yaw_rad.sin(), s.pose.yaw_rad.cos()) * r;
        for _ in 0..500 {
            step(&p, &mut s, &c, 0.02).expect("step");
            assert!(((s.pose.position() - centre).length() - r).abs() < 1e-9);
        }
        assert!((s.yaw_rate_radps - 1.0 / r).abs() < 1e-9);
    }

    #[test]
    fn twist_conversion_and_standstill() {
        let p = RobotParams::default();
        let c = Command::from_twist(
            &p,
            &Twist {
                speed_mps: 1.0,
                yaw_rate_radps: 0.5,
            },
        );
        assert!((c.steer_rad - (0.65f64 * 0.5).atan()).abs() < 1e-12);
        assert!((p.yaw_rate_for(1.0, c.steer_rad) - 0.5).abs() < 1e-12);
        // Reverse: same yaw rate needs the opposite steer.
        let r = p.steer_for(-1.0, 0.5);
        assert!((r + (0.65f64 * 0.5).atan()).abs() < 1e-12);
        // Standstill: pre-steer fully to the requested side; zero twist straightens.
        assert_eq!(p.steer_for(0.0, 0.3), p.max_steer_rad);
        assert_eq!(p.steer_for(0.0, -0.3), -p.max_steer_rad);
        assert_eq!(p.steer_for(0.0, 0.0), 0.0);
        assert_eq!(p.steer_for(f64::NAN, 1.0), 0.0);
    }

    #[test]
    fn diff_drive_turns_on_the_spot() {
        let p = RobotParams {
            drive: Drive::DiffDrive,
            ..RobotParams::default()
        };
        let mut s = RobotState::default();
        for _ in 0..100 {
            step_twist(
                &p,
                &mut s,
                &Twist {
                    speed_mps: 0.0,
                    yaw_rate_radps: 1.0,
                },
                0.02,
            )
            .expect("step");
        }
        assert!(s.pose.position().length() < 1e-12);
        assert!((s.yaw_rate_radps - 1.0).abs() < 1e-6);
        assert!(
            s.pose.yaw_rad > 1.5 && s.pose.yaw_rad < 2.0,
            "{}",
            s.pose.yaw_rad
        );
    }

    #[test]
    fn bad_input_is_counted_and_brakes() {
        let p = RobotParams::default();
        let mut s = RobotState::default();
        run(
            &p,
            &mut s,
            Command {
                speed_mps: 1.0,
                steer_rad: 0.1,
            },
            2.0,
            0.02,
        );
        let nan = Command {
            speed_mps: f64::NAN,
            steer_rad: 0.0,
        };
        run(&p, &mut s, nan, 2.0, 0.02);
        assert_eq!(s.invalid_commands, 100);
        assert!(s.speed_mps.abs() < 1e-4, "{}", s.speed_mps);
        assert!(s.pose.is_finite());
        assert!(matches!(
            step(&p, &mut s, &Command::STOP, f64::NAN),
            Err(RobotError::BadTimeStep { .. })
        ));
        assert!(step(&p, &mut s, &Command::STOP, 0.0).is_err());
        assert!(step(&p, &mut s, &Command::STOP, -0.1).is_err());
    }

    #[test]
    fn noiseless_odometry_is_true_motion_in_odom_frame() {
        let p = RobotParams::default();
        let start = Pose2::new(3.0, -1.0, 1.0);
        let mut s = RobotState::at(start);
        let mut odom = Odometry::new(7);
        let op = OdomParams::default();
        for i in 0..300 {
            let before = s;
            let c = Command {
                speed_mps: 1.0,
                steer_rad: (i as f64 * 0.05).sin() * 0.5,
            };
            step(&p, &mut s, &c, 0.02).expect("step");
            odom.update(&op, &before, &s, 0.02);
        }
        let expect = start.inverse().compose(&s.pose);
        let got = odom.reading().pose;
        assert!((got.position() - expect.position()).length() < 1e-9);
        assert!(wrap_angle(got.yaw_rad - expect.yaw_rad).abs() < 1e-9);
    }

    #[test]
    fn noisy_odometry_drifts_reproducibly() {
        let p = RobotParams::default();
        let op = OdomParams {
            speed_noise_frac: 0.05,
            yaw_rate_noise_radps: 0.05,
            ..OdomParams::default()
        };
        let drive = |seed| {
            let mut s = RobotState::default();
            let mut odom = Odometry::new(seed);
            for _ in 0..500 {
                let before = s;
                step(
                    &p,
                    &mut s,
                    &Command {
                        speed_mps: 1.0,
                        steer_rad: 0.1,
                    },
                    0.02,
                )
                .expect("step");
                odom.update(&op, &before, &s, 0.02);
            }
            (s.pose, odom.reading().pose)
        };
        let (truth, a) = drive(1);
        let (_, b) = drive(1);
        let (_, c) = drive(2);
        assert_eq!(a, b);
        assert_ne!(a, c);
        let err = (a.position() - truth.position()).length();
        assert!(err > 1e-4 && err < 2.0, "{err}");
    }

    #[test]
    fn validation_names_the_key() {
        let p = RobotParams {
            min_speed_mps: 0.5,
            ..RobotParams::default()
        };
        assert_eq!(p.check().expect_err("bad").key, "min_speed_mps");
        let p = RobotParams {
            wheelbase_m: f64::NAN,
            ..RobotParams::default()
        };
        assert_eq!(p.check().expect_err("bad").key, "wheelbase_m");
        assert!(RobotParams::default().check().is_ok());
    }

    proptest! {
        /// Whatever the (finite) command sequence, the state stays within every limit and
        /// two runs of the same sequence agree bit for bit.
        #[test]
        fn limits_and_determinism(cmds in proptest::collection::vec((-3.0..3.0f64, -2.0..2.0f64, 0.001..0.2f64), 1..40)) {
            let p = RobotParams::default();
            let mut a = RobotState::default();
            let mut b = RobotState::default();
            for &(v, st, dt) in &cmds {
                let c = Command { speed_mps: v, steer_rad: st };
                step(&p, &mut a, &c, dt).expect("step");
                step(&p, &mut b, &c, dt).expect("step");
                prop_assert!(a.speed_mps <= p.max_speed_mps && a.speed_mps >= p.min_speed_mps);
                prop_assert!(a.steer_rad.abs() <= p.max_steer_rad);
                prop_assert!(a.pose.is_finite());
            }
            prop_assert_eq!(a, b);
        }
    }
}
