//! The tracker's step function: `update(&params, &mut state, input) -> output`.
//!
//! Each cycle: take in new inputs (rejecting and counting invalid ones), run the watchdogs,
//! pick the reference point (time-indexed, re-anchored when the robot lags), solve the MPC,
//! check the obstacle zone with the command it produced, and send either that command or a
//! rate-limited brake. Every override is reported as an [`Intervention`] and counted.

use crate::coverage;
use crate::model::{Input, NU, NX, State, X_YAW};
use crate::mpc::{Mpc, MpcError, SolveStatus};
use crate::params::{DriveModel, TrajTrackerParams};
use crate::reference::{self, RefPoint};
use crate::safety::{self, ZoneMotion};
use swan_common::{DVec2, Person, PolyTrajectory, Pose2, Time, wrap_angle};

/// Odometry as the tracker needs it (the content of `nav_msgs/Odometry`, `odom` frame).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Odometry {
    pub stamp: Time,
    /// Pose of `base_link` in the trajectory's frame.
    pub pose: Pose2,
    /// Forward speed, m/s.
    pub speed_mps: f64,
    /// Yaw rate, rad/s.
    pub yaw_rate_radps: f64,
}

/// Obstacle points (merged scans) in `base_link` at `stamp`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ObstaclePoints {
    pub stamp: Time,
    pub points_m: Vec<DVec2>,
    /// Whether the lidars behind these points cover the stop zone behind the robot (see
    /// [`crate::coverage`]). Without it the tracker brakes instead of reversing
    /// ([`Intervention::RearUncovered`]); forward driving does not need it. The default,
    /// `false`, is the safe one.
    pub covers_behind: bool,
}

/// What arrived since the last cycle.
#[derive(Clone, Debug, Default)]
pub struct TrackerInput<'a> {
    /// The current time (ROS time: wall or `/clock`).
    pub now: Time,
    pub odom: Option<Odometry>,
    /// A new trajectory; it replaces the current one from this cycle on.
    pub trajectory: Option<PolyTrajectory>,
    pub obstacles: Option<&'a ObstaclePoints>,
    /// Tracked people (`/people`), for the people speed limit.
    pub people: Option<PeopleInput<'a>>,
}

/// Tracked people at `stamp`, positions and velocities in the trajectory's frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeopleInput<'a> {
    pub stamp: Time,
    pub people: &'a [Person],
}

/// The people speed limit in force this cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeopleLimit {
    /// The person nearest the footprint over the prediction horizon.
    pub person_id: u64,
    /// Its smallest predicted clearance from the footprint, m (negative: overlap).
    pub clearance_m: f64,
    /// The speed limit, m/s.
    pub cap_mps: f64,
}

/// The `/cmd_vel` twist.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CmdVel {
    pub linear_x_mps: f64,
    pub angular_z_radps: f64,
}

/// The actuator-level command behind the twist.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RawCommand {
    CarLike { speed_mps: f64, steer_rad: f64 },
    DiffDrive { speed_mps: f64, yaw_rate_radps: f64 },
}

/// What the tracker is doing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// No trajectory: stopping or stopped.
    Idle,
    /// Following the MPC's command.
    Tracking,
    /// Past the trajectory's end and at its final point: stopping or stopped.
    Arrived,
    /// A safety intervention overrides the plan.
    Braking,
}

/// Why the safety layer overrode the plan, with the values that decided it.
#[derive(Clone, Debug, PartialEq)]
pub enum Intervention {
    /// A point inside the stop zone in the direction of motion.
    Obstacle {
        point_m: DVec2,
        distance_m: f64,
        zone_length_m: f64,
        by_cone: bool,
    },
    /// Held after an obstacle stop until the zone has been clear for `resume_delay_s`.
    ObstacleHold {
        clear_for_s: f64,
    },
    OdometryMissing,
    OdometryStale {
        age_s: f64,
        timeout_s: f64,
    },
    /// This cycle's odometry was rejected (see [`Rejection`]); never steer from it.
    OdometryInvalid,
    TrajectoryStale {
        age_s: f64,
        timeout_s: f64,
    },
    /// No obstacle points, or too old to vouch for the zone.
    ObstaclesStale {
        age_s: Option<f64>,
        timeout_s: f64,
    },
    /// The reference or the command reverses but the obstacle points do not cover the zone
    /// behind (a dead or missing rear lidar): brake rather than reverse blind.
    RearUncovered {
        reference_speed_mps: Option<f64>,
        command_speed_mps: f64,
    },
    /// The QP did not solve; the robot brakes rather than act on a partial solution.
    SolverFailed {
        status: Option<SolveStatus>,
        iterations: u32,
        message: String,
    },
    /// Time went backwards; all time-stamped state was dropped.
    ClockJump {
        from: Time,
        to: Time,
    },
    /// The final command was not finite (cannot happen from validated inputs; guarded anyway).
    NonFiniteCommand,
}

impl Intervention {
    fn kind(&self) -> usize {
        match self {
            Self::Obstacle { .. } => 0,
            Self::ObstacleHold { .. } => 1,
            Self::OdometryMissing => 2,
            Self::OdometryStale { .. } => 3,
            Self::OdometryInvalid => 4,
            Self::TrajectoryStale { .. } => 5,
            Self::ObstaclesStale { .. } => 6,
            Self::SolverFailed { .. } => 7,
            Self::ClockJump { .. } => 8,
            Self::NonFiniteCommand => 9,
            Self::RearUncovered { .. } => 10,
        }
    }
}

const N_KINDS: usize = 11;

/// An input that was dropped, with the reason.
#[derive(Clone, Debug, PartialEq)]
pub enum Rejection {
    OdometryNonFinite,
    OdometryOutOfRange {
        field: &'static str,
        value: f64,
        limit: f64,
    },
    /// Stamp older than the odometry already held.
    OdometryOutOfOrder {
        stamp: Time,
        held: Time,
    },
    FutureStamp {
        what: &'static str,
        ahead_s: f64,
    },
    Trajectory {
        message: String,
    },
    ObstaclesNonFinite {
        index: usize,
    },
    /// A person held a non-finite number (position, velocity, radius, reliability); the whole
    /// set was dropped.
    PeopleNonFinite {
        index: usize,
    },
}

/// How often each intervention began (a run of consecutive cycles counts once), and how
/// many inputs were rejected.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    pub obstacle: u64,
    pub obstacle_hold: u64,
    pub odometry_missing: u64,
    pub odometry_stale: u64,
    pub odometry_invalid: u64,
    pub trajectory_stale: u64,
    pub obstacles_stale: u64,
    pub solver_failed: u64,
    pub clock_jump: u64,
    pub non_finite_command: u64,
    pub rear_uncovered: u64,
    /// Cycles in which any intervention braked the robot.
    pub braking_cycles: u64,
    pub rejected_odometry: u64,
    pub rejected_trajectories: u64,
    pub rejected_obstacles: u64,
    pub rejected_people: u64,
    /// Cycles in which the people speed limit lowered the command.
    pub people_limited_cycles: u64,
    /// Times the reference time was moved back to the closest point.
    pub reanchors: u64,
    /// MPC solves attempted.
    pub solves: u64,
}

impl Counters {
    fn bump(&mut self, kind: usize) {
        let c = match kind {
            0 => &mut self.obstacle,
            1 => &mut self.obstacle_hold,
            2 => &mut self.odometry_missing,
            3 => &mut self.odometry_stale,
            4 => &mut self.odometry_invalid,
            5 => &mut self.trajectory_stale,
            6 => &mut self.obstacles_stale,
            7 => &mut self.solver_failed,
            8 => &mut self.clock_jump,
            9 => &mut self.non_finite_command,
            _ => &mut self.rear_uncovered,
        };
        *c += 1;
    }
}

/// Tracking errors in the reference's frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TrackingErrors {
    /// Left of the reference is positive, m.
    pub lateral_m: f64,
    /// Ahead of the reference is positive, m.
    pub longitudinal_m: f64,
    pub yaw_rad: f64,
    pub speed_mps: f64,
}

/// The MPC's part of a cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveInfo {
    pub status: SolveStatus,
    pub iterations: u32,
    pub cost: f64,
}

/// Everything a debugging view wants to see about one cycle.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrackerDebug {
    /// The reference point at the current reference time.
    pub reference: Option<RefPoint>,
    pub errors: Option<TrackingErrors>,
    pub solve: Option<SolveInfo>,
    /// Reference time since the trajectory's start, s.
    pub reference_time_s: Option<f64>,
    /// How far the reference time lags the clock after re-anchoring, s.
    pub reference_delay_s: f64,
    pub reanchored: bool,
    /// Length of the obstacle zone checked this cycle, m.
    pub zone_length_m: Option<f64>,
    /// While approaching after an obstacle stop: the speed the command was capped to, m/s.
    pub approach_speed_mps: Option<f64>,
    /// The people speed limit, when a person is that close.
    pub people_limit: Option<PeopleLimit>,
}

/// One cycle's result.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackerOutput {
    pub cmd_vel: CmdVel,
    pub raw: RawCommand,
    pub mode: Mode,
    pub interventions: Vec<Intervention>,
    pub rejections: Vec<Rejection>,
    pub debug: TrackerDebug,
}

#[derive(Clone, Debug)]
struct Active {
    traj: PolyTrajectory,
    received: Time,
    /// Reference time used last cycle, s since the start; the reference never goes back.
    ref_time_s: Option<f64>,
    /// Seconds the reference time lags `now - start` after re-anchoring.
    delay_s: f64,
    arrived: bool,
}

#[derive(Clone, Debug)]
struct PrevSolution {
    t0: Time,
    states: Vec<State>,
    inputs: Vec<Input>,
}

/// Everything the tracker carries between cycles.
#[derive(Debug, Default)]
pub struct TrackerState {
    active: Option<Active>,
    odom: Option<Odometry>,
    obstacles: Option<ObstaclePoints>,
    people: Option<(Time, Vec<Person>)>,
    last_now: Option<Time>,
    /// The command sent last cycle (speed, turn) and when.
    cmd_speed_mps: f64,
    cmd_turn: f64,
    cmd_time: Option<Time>,
    /// Estimate of the actual turn actuator (steering angle or yaw rate).
    turn_estimate: f64,
    /// Whether a trajectory was active last cycle (the tracker was in control).
    had_trajectory: bool,
    mpc: Option<Mpc>,
    prev: Option<PrevSolution>,
    /// Set while an obstacle stop holds; the time the zone was last seen occupied.
    obstacle_seen: Option<Time>,
    active_kinds: [bool; N_KINDS],
    // Scratch buffers reused every cycle.
    reference: Vec<RefPoint>,
    lin_x: Vec<State>,
    lin_u: Vec<Input>,
    pub counters: Counters,
}

impl TrackerState {
    pub fn new() -> Self {
        Self::default()
    }

    /// The command sent last cycle: (speed m/s, steering rad or yaw rate rad/s).
    pub fn last_command(&self) -> (f64, f64) {
        (self.cmd_speed_mps, self.cmd_turn)
    }

    /// Whether a trajectory is being followed.
    pub fn has_trajectory(&self) -> bool {
        self.active.is_some()
    }

    /// Drops the trajectory being followed (the planner sent an empty one: "no plan, stop").
    /// The next [`update`] idles: it brakes from the last command within
    /// `limits.max_decel_mps2`, as at the end of a trajectory.
    pub fn clear_trajectory(&mut self) {
        self.active = None;
        self.prev = None;
    }
}

/// Brings a command's speed down to `cap_mps` (m/s, >= 0) if above it; on a diff-drive base
/// the turn rate scales with it (same arc, slower), a car keeps its steering angle (which is
/// the arc). Returns whether it slowed.
fn slow_to(drive: DriveModel, v: &mut f64, turn: &mut f64, cap_mps: f64) -> bool {
    if v.abs() <= cap_mps {
        return false;
    }
    let scale = cap_mps / v.abs();
    *v *= scale;
    if drive == DriveModel::DiffDrive {
        *turn *= scale;
    }
    true
}

/// Signed path curvature of a command, 1/m (0 for a diff-drive base turning on the spot).
fn curvature_of(params: &TrajTrackerParams, v: f64, turn: f64) -> f64 {
    match params.drive {
        DriveModel::CarLike => turn.tan() / params.wheelbase_m,
        DriveModel::DiffDrive if v.abs() > 1e-3 => turn / v,
        DriveModel::DiffDrive => 0.0,
    }
}

/// The motion the stop zone and the people limit check a command with: its arc, at no less
/// than the speed the robot is going (it cannot slow at once).
fn checked_motion(
    params: &TrajTrackerParams,
    v: f64,
    turn: f64,
    odom: Option<Odometry>,
) -> ZoneMotion {
    ZoneMotion {
        speed_mps: v.abs().max(odom.map_or(0.0, |o| o.speed_mps.abs())) * v.signum(),
        curvature_1pm: curvature_of(params, v, turn),
        yaw_rate_radps: yaw_rate_of(params, v, turn),
    }
}

fn yaw_rate_of(params: &TrajTrackerParams, speed: f64, turn: f64) -> f64 {
    match params.drive {
        DriveModel::CarLike => speed * turn.tan() / params.wheelbase_m,
        DriveModel::DiffDrive => turn,
    }
}

fn turn_limits(params: &TrajTrackerParams) -> (f64, f64) {
    match params.drive {
        DriveModel::CarLike => (
            params.limits.max_steer_rad,
            params.limits.max_steer_rate_radps,
        ),
        DriveModel::DiffDrive => (
            params.limits.max_yaw_rate_radps,
            params.limits.max_yaw_accel_radps2,
        ),
    }
}

/// Validates odometry; `Err` carries the reason.
fn check_odometry(
    params: &TrajTrackerParams,
    now: Time,
    o: &Odometry,
    held: Option<&Odometry>,
) -> Result<(), Rejection> {
    let s = &params.safety;
    if !(o.pose.is_finite() && o.speed_mps.is_finite() && o.yaw_rate_radps.is_finite()) {
        return Err(Rejection::OdometryNonFinite);
    }
    for (field, value, limit) in [
        ("speed_mps", o.speed_mps, s.odom_max_speed_mps),
        (
            "yaw_rate_radps",
            o.yaw_rate_radps,
            s.odom_max_yaw_rate_radps,
        ),
        ("pose.x_m", o.pose.x_m, s.odom_max_position_m),
        ("pose.y_m", o.pose.y_m, s.odom_max_position_m),
    ] {
        if value.abs() > limit {
            return Err(Rejection::OdometryOutOfRange {
                field,
                value,
                limit,
            });
        }
    }
    if let Some(r) = future_stamp("odometry", o.stamp, now, s.max_future_stamp_s) {
        return Err(r);
    }
    if let Some(h) = held
        && o.stamp < h.stamp
    {
        return Err(Rejection::OdometryOutOfOrder {
            stamp: o.stamp,
            held: h.stamp,
        });
    }
    Ok(())
}

/// Every trajectory sample the tracker could read must be finite (finite coefficients can
/// still overflow when evaluated far out).
fn check_trajectory(t: &PolyTrajectory) -> Result<(), String> {
    t.validate().map_err(|e| e.to_string())?;
    for (i, p) in t.pieces.iter().enumerate() {
        for frac in [0.0, 0.5, 1.0] {
            let s = p.eval(frac * p.duration_s);
            if !(s.position_m.is_finite()
                && s.velocity_mps.is_finite()
                && s.acceleration_mps2.is_finite())
            {
                return Err(format!("piece {i} evaluates to a non-finite state"));
            }
        }
    }
    if !t.duration_s().is_finite() {
        return Err("total duration is not finite".into());
    }
    Ok(())
}

/// Seconds from `earlier` to `later`, without overflow for stamps from anywhere (a garbage
/// stamp near `i64::MIN` must not panic the controller; `Time`'s own subtraction would).
fn secs(later: Time, earlier: Time) -> f64 {
    (i128::from(later.nanos) - i128::from(earlier.nanos)) as f64 * 1e-9
}

/// Pose advanced along the arc of constant speed and yaw rate for `dt` seconds.
fn extrapolate(pose: &Pose2, v: f64, w: f64, dt: f64) -> Pose2 {
    let th = pose.yaw_rad;
    let dth = w * dt;
    let mid = th + 0.5 * dth;
    Pose2::new(
        pose.x_m + v * dt * mid.cos(),
        pose.y_m + v * dt * mid.sin(),
        wrap_angle(th + dth),
    )
}

/// The rejection of an input stamped more than `max_ahead_s` after `now`, if it is.
fn future_stamp(what: &'static str, stamp: Time, now: Time, max_ahead_s: f64) -> Option<Rejection> {
    let ahead_s = secs(stamp, now);
    (ahead_s > max_ahead_s).then_some(Rejection::FutureStamp { what, ahead_s })
}

/// Advances the tracker by one cycle.
pub fn update(
    params: &TrajTrackerParams,
    state: &mut TrackerState,
    input: TrackerInput<'_>,
) -> TrackerOutput {
    let now = input.now;
    let mut interventions: Vec<Intervention> = Vec::new();
    let mut rejections: Vec<Rejection> = Vec::new();
    let mut debug = TrackerDebug::default();

    // Time since the last command: the span over which this cycle's rate limits apply.
    let period = params.period_s();
    let mut tau = match state.cmd_time {
        Some(t) => secs(now, t).clamp(0.0, params.mpc.step_s),
        None => period,
    };
    if let Some(last) = state.last_now
        && now < last
    {
        // A rewound clock (bag loop, simulator reset): nothing time-stamped can be trusted.
        interventions.push(Intervention::ClockJump {
            from: last,
            to: now,
        });
        state.active = None;
        state.odom = None;
        state.obstacles = None;
        state.people = None;
        state.prev = None;
        state.obstacle_seen = None;
        tau = period;
    }
    state.last_now = Some(now);

    // --- Inputs.
    let mut odom_invalid = false;
    let mut odom_new = false;
    let took_over = !state.had_trajectory;
    if let Some(o) = input.odom {
        match check_odometry(params, now, &o, state.odom.as_ref()) {
            Ok(()) => {
                state.odom = Some(o);
                odom_new = true;
            }
            Err(r) => {
                state.counters.rejected_odometry += 1;
                // Out-of-order samples are late, not wrong: drop them without braking.
                odom_invalid = !matches!(r, Rejection::OdometryOutOfOrder { .. });
                rejections.push(r);
            }
        }
    }
    if let Some(t) = input.trajectory {
        let future = secs(t.start_time, now);
        let verdict = check_trajectory(&t).and_then(|_| {
            if future > params.safety.trajectory_timeout_s {
                Err(format!(
                    "starts {future:.3} s in the future, beyond trajectory_timeout_s"
                ))
            } else {
                Ok(())
            }
        });
        match verdict {
            Ok(()) => {
                // Handover: the command states and the previous solution carry over, so the
                // first command on the new trajectory is still rate-limited from the last one.
                state.active = Some(Active {
                    traj: t,
                    received: now,
                    ref_time_s: None,
                    delay_s: 0.0,
                    arrived: false,
                });
            }
            Err(message) => {
                state.counters.rejected_trajectories += 1;
                rejections.push(Rejection::Trajectory { message });
            }
        }
    }
    let max_ahead_s = params.safety.max_future_stamp_s;
    if let Some(obs) = input.obstacles {
        let refused = match obs.points_m.iter().position(|p| !p.is_finite()) {
            Some(index) => Some(Rejection::ObstaclesNonFinite { index }),
            None => future_stamp("obstacles", obs.stamp, now, max_ahead_s),
        };
        if let Some(r) = refused {
            state.counters.rejected_obstacles += 1;
            rejections.push(r);
        } else {
            let held = state.obstacles.get_or_insert_with(ObstaclePoints::default);
            held.stamp = obs.stamp;
            held.points_m.clear();
            held.points_m.extend_from_slice(&obs.points_m);
            held.covers_behind = obs.covers_behind;
        }
    }

    if let Some(pin) = input.people {
        let refused = match pin.people.iter().position(|q| !q.is_finite()) {
            Some(index) => Some(Rejection::PeopleNonFinite { index }),
            None => future_stamp("people", pin.stamp, now, max_ahead_s),
        };
        if let Some(r) = refused {
            state.counters.rejected_people += 1;
            rejections.push(r);
        } else {
            let held = state.people.get_or_insert_with(|| (pin.stamp, Vec::new()));
            held.0 = pin.stamp;
            held.1.clear();
            held.1.extend_from_slice(pin.people);
        }
    }

    // Predict the actual turn actuator through the lag with the command held since last cycle.
    let tau_turn = params.actuator.turn_time_constant_s;
    let alpha = if tau_turn > 0.0 {
        1.0 - (-tau / tau_turn).exp()
    } else {
        1.0
    };
    state.turn_estimate += alpha * (state.cmd_turn - state.turn_estimate);

    // --- Watchdogs.
    let s = &params.safety;
    let odom_age = state.odom.map(|o| secs(now, o.stamp));
    let tracking_wanted = state.active.is_some();
    if tracking_wanted {
        if odom_invalid {
            interventions.push(Intervention::OdometryInvalid);
        }
        match odom_age {
            None => interventions.push(Intervention::OdometryMissing),
            Some(age) if age > s.odom_timeout_s => {
                interventions.push(Intervention::OdometryStale {
                    age_s: age,
                    timeout_s: s.odom_timeout_s,
                })
            }
            _ => {}
        }
        if let Some(a) = &state.active {
            let age = secs(now, a.received);
            if age > s.trajectory_timeout_s {
                interventions.push(Intervention::TrajectoryStale {
                    age_s: age,
                    timeout_s: s.trajectory_timeout_s,
                });
            }
        }
        let obstacle_age = state.obstacles.as_ref().map(|o| secs(now, o.stamp));
        if obstacle_age.is_none_or(|a| a > s.scan_timeout_s) {
            interventions.push(Intervention::ObstaclesStale {
                age_s: obstacle_age,
                timeout_s: s.scan_timeout_s,
            });
        }
    }
    let watchdog_ok = interventions.is_empty();

    // --- Actuator state from odometry.
    let (turn_max, _) = turn_limits(params);
    let (v_min, v_max) = (params.limits.min_speed_mps, params.limits.max_speed_mps);
    if let (Some(o), true) = (state.odom, odom_new) {
        // Taking over a base that already moves (tracker restart, manual drive): start the
        // speed command from the measurement instead of braking it first. Never while in
        // control: a single outlier would then jump the command.
        if took_over
            && state.active.is_some()
            && (o.speed_mps - state.cmd_speed_mps).abs() > params.actuator.speed_resync_mps
        {
            state.cmd_speed_mps = o.speed_mps.clamp(v_min, v_max);
        }
        let measured = match params.drive {
            DriveModel::CarLike
                if o.speed_mps.abs() >= params.actuator.steer_from_yaw_rate_min_speed_mps =>
            {
                Some((params.wheelbase_m * o.yaw_rate_radps / o.speed_mps).atan())
            }
            DriveModel::CarLike => None,
            DriveModel::DiffDrive => Some(o.yaw_rate_radps),
        };
        if let Some(m) = measured {
            let g = params.actuator.steer_estimate_gain;
            state.turn_estimate =
                ((1.0 - g) * state.turn_estimate + g * m).clamp(-turn_max, turn_max);
        }
    }

    // --- Reference and MPC.
    let mut desired: Option<(f64, f64)> = None;
    let mut mode = if state.active.is_some() {
        Mode::Tracking
    } else {
        Mode::Idle
    };
    let mut solved: Option<crate::mpc::MpcSolution> = None;
    // Fastest reference speed over the horizon, m/s.
    let mut plan_speed = 0.0f64;
    if let (true, Some(o)) = (watchdog_ok, state.odom)
        && let Some(active) = state.active.as_mut()
    {
        let pose = extrapolate(
            &o.pose,
            o.speed_mps,
            o.yaw_rate_radps,
            secs(now, o.stamp).max(0.0),
        );
        let p = pose.position();
        let nominal = secs(now, active.traj.start_time) - active.delay_s;
        // The reference time never runs backwards within one trajectory; before its start it
        // is negative (the reference waits at the first point).
        let mut t_ref = active.ref_time_s.map_or(nominal, |prev| nominal.max(prev));
        let floor = active.ref_time_s.unwrap_or(0.0).min(t_ref);
        let mut here = Vec::with_capacity(1);
        reference::sample(params, &active.traj, t_ref, 0.0, 1, pose.yaw_rad, &mut here);
        if let Some(r0) = here.first() {
            let lag = (p - r0.position_m).dot(r0.tangent());
            if lag < -params.reference.reanchor_lag_m {
                let t_c = reference::closest_time(&active.traj, floor, t_ref, p);
                if t_c < t_ref {
                    t_ref = t_c;
                    active.delay_s = secs(now, active.traj.start_time) - t_c;
                    debug.reanchored = true;
                    state.counters.reanchors += 1;
                }
            }
        }
        active.ref_time_s = Some(t_ref);
        debug.reference_time_s = Some(t_ref);
        debug.reference_delay_s = active.delay_s;

        let n = params.horizon();
        let dt = params.mpc.step_s;
        reference::sample(
            params,
            &active.traj,
            t_ref,
            dt,
            n + 1,
            pose.yaw_rad,
            &mut state.reference,
        );
        let r0 = state.reference[0];
        let d = p - r0.position_m;
        let tng = r0.tangent();
        debug.reference = Some(r0);
        plan_speed = state
            .reference
            .iter()
            .fold(0.0, |m, r| m.max(r.speed_mps.abs()));
        debug.errors = Some(TrackingErrors {
            lateral_m: tng.perp_dot(d),
            longitudinal_m: tng.dot(d),
            yaw_rad: wrap_angle(pose.yaw_rad - r0.yaw_rad),
            speed_mps: o.speed_mps - r0.speed_mps,
        });

        // Arrival: past the end with the reference at rest, and at (or past) the end point.
        let duration = active.traj.duration_s();
        if !active.arrived && t_ref >= duration {
            let end = state.reference[0];
            // Past the end point along the final heading and close beside it counts too: a
            // car-like base cannot back up onto a point it overshot.
            let past = (p - end.position_m).dot(end.tangent()) >= 0.0
                && end.tangent().perp_dot(d).abs() <= params.reference.reanchor_lag_m;
            if d.length() <= params.reference.goal_tolerance_m || past {
                active.arrived = true;
            }
        }
        if active.arrived {
            mode = Mode::Arrived;
        } else {
            let yaw0 = pose.yaw_rad;
            let x0: State = [
                p.x,
                p.y,
                yaw0,
                o.speed_mps,
                state.turn_estimate,
                state.cmd_speed_mps.clamp(v_min, v_max),
                state.cmd_turn.clamp(-turn_max, turn_max),
            ];
            linearisation_point(params, state, now, &x0, n);
            // Kept between cycles (its solver is updated in place); rebuilt if params change.
            let mut mpc = match state.mpc.take() {
                Some(m) if m.built_for(params) => m,
                _ => Mpc::new(params),
            };
            state.counters.solves += 1;
            match mpc.solve(params, &x0, &state.reference, &state.lin_x, &state.lin_u) {
                Ok(sol) => {
                    debug.solve = Some(SolveInfo {
                        status: sol.status,
                        iterations: sol.iterations,
                        cost: sol.cost,
                    });
                    let u0 = sol.inputs[0];
                    desired = Some((
                        (state.cmd_speed_mps + tau * u0[0]).clamp(v_min, v_max),
                        (state.cmd_turn + tau * u0[1]).clamp(-turn_max, turn_max),
                    ));
                    solved = Some(sol);
                }
                Err(e) => {
                    let (status, iterations) = match &e {
                        MpcError::SolveFailed { status, iterations } => {
                            (Some(*status), *iterations)
                        }
                        _ => (None, 0),
                    };
                    interventions.push(Intervention::SolverFailed {
                        status,
                        iterations,
                        message: e.to_string(),
                    });
                }
            }
            state.mpc = Some(mpc);
        }
    }

    // --- Coverage behind: needed only while the reference or the command reverses.
    if let (Some(cmd), Some(obs)) = (desired.as_mut(), state.obstacles.as_ref()) {
        let reference_speed = debug.reference.map(|r| r.speed_mps);
        match coverage::rear_gate(obs.covers_behind, reference_speed, cmd.0) {
            coverage::RearGate::Pass => {}
            coverage::RearGate::HoldAtZero => cmd.0 = 0.0,
            coverage::RearGate::Brake => interventions.push(Intervention::RearUncovered {
                reference_speed_mps: reference_speed,
                command_speed_mps: cmd.0,
            }),
        }
    }

    // --- People speed limit: slow, within the braking rate, while someone is about to be
    // that close, so that a person walking into the robot meets it at a walking pace.
    if let (Some((v, turn)), Some((stamp, people)), Some(o)) =
        (desired.as_mut(), state.people.as_ref(), state.odom)
        && secs(now, *stamp) <= s.people_timeout_s
        && let Some((person_id, clearance_m)) = safety::people_limit(
            s,
            &o.pose,
            &checked_motion(params, *v, *turn, Some(o)),
            people,
        )
    {
        let cap = s.people_max_speed_mps;
        debug.people_limit = Some(PeopleLimit {
            person_id,
            clearance_m,
            cap_mps: cap,
        });
        let decel = s.brake_decel_mps2.max(params.limits.max_decel_mps2);
        let allowed = cap.max(state.cmd_speed_mps.abs() - decel * tau);
        if slow_to(params.drive, v, turn, allowed) {
            state.counters.people_limited_cycles += 1;
        }
    }

    // --- Obstacle zone, checked with the motion about to be commanded.
    if let (Some((v, turn)), Some(obs)) = (desired.as_mut(), state.obstacles.as_ref()) {
        let age = secs(now, obs.stamp);
        let curvature = curvature_of(params, *v, *turn);
        // Once stopped for an obstacle, the near-field cone is left out: it would hold a robot
        // whose arc turns away from a jamb (or a person) straight ahead for as long as that
        // stays there; the swept zone along the commanded arc still applies, and the approach
        // below is slow.
        let zone_params = match state.obstacle_seen {
            Some(_) => std::borrow::Cow::Owned(s.approach_zone()),
            None => std::borrow::Cow::Borrowed(s),
        };
        // After the stop's resume delay the plan's speed comes back only as far as the zone is
        // clear for it: the robot moves on at a speed it can stop from before what it sees (a
        // jamb the plan passes close by, a person ahead), with no stop-go creeping, until the
        // whole zone is clear for the plan's full speed.
        let resumed = state
            .obstacle_seen
            .is_some_and(|seen| secs(now, seen) >= s.resume_delay_s);
        if resumed {
            let want = plan_speed.max(v.abs());
            let shape = ZoneMotion {
                speed_mps: if *v < 0.0 { -1.0 } else { 1.0 },
                curvature_1pm: curvature,
                yaw_rate_radps: 0.0,
            };
            let full = want + s.approach_slack_mps;
            let points = &obs.points_m;
            if want < 1e-3 || safety::clear_speed_mps(s, &shape, full, age, points) >= full {
                state.obstacle_seen = None;
            } else {
                let clear = safety::clear_speed_mps(&zone_params, &shape, full, age, points);
                let cap = (clear - s.approach_slack_mps)
                    .max(0.0)
                    .min(s.approach_max_speed_mps);
                debug.approach_speed_mps = Some(cap);
                slow_to(params.drive, v, turn, cap);
            }
        }
        let motion = checked_motion(params, *v, *turn, state.odom);
        debug.zone_length_m = Some(safety::zone_length_m(s, motion.speed_mps, age));
        match safety::check(&zone_params, &motion, age, &obs.points_m) {
            Some(hit) => {
                state.obstacle_seen = Some(now);
                interventions.push(Intervention::Obstacle {
                    point_m: hit.point_m,
                    distance_m: hit.distance_m,
                    zone_length_m: hit.zone_length_m,
                    by_cone: hit.by_cone,
                });
            }
            None => {
                if let Some(seen) = state.obstacle_seen {
                    let clear_for = secs(now, seen);
                    if clear_for < s.resume_delay_s {
                        interventions.push(Intervention::ObstacleHold {
                            clear_for_s: clear_for,
                        });
                    }
                }
            }
        }
    }

    // --- Final command.
    let brake = !interventions.is_empty();
    let (turn_max, turn_rate_max) = turn_limits(params);
    let (mut speed, mut turn) = match (brake, desired) {
        (false, Some(cmd)) => cmd,
        _ => {
            // Brake within the deceleration limit; intervention braking may use the harder
            // safety deceleration, arriving and idling the normal one.
            let decel = if brake {
                s.brake_decel_mps2.max(params.limits.max_decel_mps2)
            } else {
                params.limits.max_decel_mps2
            };
            let v = state.cmd_speed_mps;
            let v = v.signum() * (v.abs() - decel * tau).max(0.0);
            let t = match params.drive {
                // A braking car steers as the MPC asks when it has solved (rate-limited, and
                // the arc the obstacle zone was checked along), so it stays on the path while
                // it stops; without a solution it keeps its wheels where they are.
                DriveModel::CarLike => desired.map_or(state.cmd_turn, |d| d.1),
                DriveModel::DiffDrive => {
                    let w = state.cmd_turn;
                    w.signum() * (w.abs() - turn_rate_max * tau).max(0.0)
                }
            };
            (v, t)
        }
    };
    if !(speed.is_finite() && turn.is_finite()) {
        interventions.push(Intervention::NonFiniteCommand);
        speed = 0.0;
        turn = 0.0;
    }
    speed = speed.clamp(v_min, v_max);
    turn = turn.clamp(-turn_max, turn_max);
    if brake {
        mode = Mode::Braking;
        state.counters.braking_cycles += 1;
        // The prediction no longer describes what the robot does.
        state.prev = None;
    } else if let Some(sol) = solved {
        state.prev = Some(PrevSolution {
            t0: now,
            states: sol.states,
            inputs: sol.inputs,
        });
    }

    // Count onsets of each kind of intervention.
    let mut now_active = [false; N_KINDS];
    for i in &interventions {
        now_active[i.kind()] = true;
    }
    for k in 0..N_KINDS {
        if now_active[k] && !state.active_kinds[k] {
            state.counters.bump(k);
        }
    }
    state.active_kinds = now_active;

    state.cmd_speed_mps = speed;
    state.cmd_turn = turn;
    state.cmd_time = Some(now);
    state.had_trajectory = state.active.is_some();

    let yaw_rate = yaw_rate_of(params, speed, turn);
    let raw = match params.drive {
        DriveModel::CarLike => RawCommand::CarLike {
            speed_mps: speed,
            steer_rad: turn,
        },
        DriveModel::DiffDrive => RawCommand::DiffDrive {
            speed_mps: speed,
            yaw_rate_radps: turn,
        },
    };
    TrackerOutput {
        cmd_vel: CmdVel {
            linear_x_mps: speed,
            angular_z_radps: yaw_rate,
        },
        raw,
        mode,
        interventions,
        rejections,
        debug,
    }
}

/// Fills `state.lin_x`/`lin_u` for steps `0..n`: the previous solution shifted to `now`
/// (linear interpolation, the last step held beyond its end), or the reference when there is
/// no usable previous solution.
fn linearisation_point(
    params: &TrajTrackerParams,
    state: &mut TrackerState,
    now: Time,
    x0: &State,
    n: usize,
) {
    let dt = params.mpc.step_s;
    state.lin_x.clear();
    state.lin_u.clear();
    // A solution older than its own horizon says nothing about the motion any more.
    let horizon_s = n as f64 * dt;
    let usable = state.prev.as_ref().filter(|p| {
        let age = secs(now, p.t0);
        p.inputs.len() == n && p.states.len() == n + 1 && (0.0..horizon_s).contains(&age)
    });
    match usable {
        Some(prev) => {
            let shift = secs(now, prev.t0) / dt;
            for k in 0..n {
                let f = k as f64 + shift;
                let i = (f.floor() as usize).min(n);
                let j = (i + 1).min(n);
                let w = (f - i as f64).clamp(0.0, 1.0);
                let mut x = [0.0; NX];
                for c in 0..NX {
                    x[c] = (1.0 - w) * prev.states[i][c] + w * prev.states[j][c];
                }
                let ui = prev.inputs[i.min(n - 1)];
                let uj = prev.inputs[j.min(n - 1)];
                let mut u = [0.0; NU];
                for c in 0..NU {
                    u[c] = (1.0 - w) * ui[c] + w * uj[c];
                }
                state.lin_x.push(x);
                state.lin_u.push(u);
            }
            // Keep the yaw of the linearisation continuous with the robot's (the previous
            // solution may sit a turn away after wrapping).
            let mut prev_yaw = x0[X_YAW];
            for x in state.lin_x.iter_mut() {
                x[X_YAW] = prev_yaw + wrap_angle(x[X_YAW] - prev_yaw);
                prev_yaw = x[X_YAW];
            }
        }
        None => {
            for k in 0..n {
                let r = &state.reference[k];
                let r1 = &state.reference[k + 1];
                state.lin_x.push([
                    r.position_m.x,
                    r.position_m.y,
                    r.yaw_rad,
                    r.speed_mps,
                    r.turn,
                    r.speed_mps,
                    r.turn,
                ]);
                state
                    .lin_u
                    .push([(r1.speed_mps - r.speed_mps) / dt, (r1.turn - r.turn) / dt]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swan_common::PolyPiece;

    #[test]
    fn secs_never_overflows() {
        let d = secs(Time::from_nanos(i64::MAX), Time::from_nanos(i64::MIN));
        assert!(d.is_finite() && d > 1.8e10);
        assert!((secs(Time::from_secs_f64(2.5), Time::from_secs_f64(1.0)) - 1.5).abs() < 1e-12);
    }

    #[test]
    fn finite_coefficients_that_overflow_are_rejected() {
        let t = PolyTrajectory {
            start_time: Time::ZERO,
            pieces: vec![PolyPiece {
                duration_s: 100.0,
                coeffs: [[0.0, 0.0, 0.0, 0.0, 0.0, 1e300], [0.0; 6]],
            }],
        };
        assert!(
            t.validate().is_ok(),
            "finite coefficients pass the basic check"
        );
        assert!(check_trajectory(&t).is_err());
    }

    #[test]
    fn extrapolation_follows_the_arc() {
        let p = extrapolate(&Pose2::IDENTITY, 1.0, 0.0, 0.1);
        assert!((p.x_m - 0.1).abs() < 1e-12 && p.y_m.abs() < 1e-12);
        let p = extrapolate(&Pose2::IDENTITY, 1.0, 1.0, 0.1);
        assert!((p.yaw_rad - 0.1).abs() < 1e-12 && p.y_m > 0.0);
    }

    #[test]
    fn interventions_count_once_per_episode() {
        let params = TrajTrackerParams::default();
        let mut st = TrackerState::new();
        let traj = crate::scenarios::straight(Pose2::IDENTITY, 1.0, 1.0, 5.0).expect("trajectory");
        // A trajectory but never any odometry: odometry missing, every cycle, one episode.
        for i in 0..10 {
            let out = update(
                &params,
                &mut st,
                TrackerInput {
                    now: Time::from_secs_f64(i as f64 * 0.02),
                    trajectory: (i == 0).then(|| traj.clone()),
                    ..TrackerInput::default()
                },
            );
            assert!(out.interventions.contains(&Intervention::OdometryMissing));
            assert_eq!(out.mode, Mode::Braking);
            assert_eq!(out.cmd_vel, CmdVel::default());
        }
        assert_eq!(st.counters.odometry_missing, 1);
        assert_eq!(st.counters.obstacles_stale, 1);
        assert_eq!(st.counters.braking_cycles, 10);
    }

    #[test]
    fn clearing_the_trajectory_brakes_within_the_rate_limit() {
        let params = TrajTrackerParams::default();
        let mut st = TrackerState::new();
        st.cmd_speed_mps = 1.0;
        st.cmd_time = Some(Time::ZERO);
        st.had_trajectory = true;
        st.active = Some(Active {
            traj: crate::scenarios::straight(Pose2::IDENTITY, 1.0, 1.0, 5.0).expect("trajectory"),
            received: Time::ZERO,
            ref_time_s: None,
            delay_s: 0.0,
            arrived: false,
        });
        st.clear_trajectory();
        assert!(!st.has_trajectory());
        let out = update(
            &params,
            &mut st,
            TrackerInput {
                now: Time::from_secs_f64(0.02),
                ..TrackerInput::default()
            },
        );
        assert_eq!(out.mode, Mode::Idle);
        let expected = 1.0 - params.limits.max_decel_mps2 * 0.02;
        assert!(
            (out.cmd_vel.linear_x_mps - expected).abs() < 1e-9,
            "{:?}",
            out.cmd_vel
        );
    }

    #[test]
    fn idle_without_a_trajectory_reports_nothing() {
        let params = TrajTrackerParams::default();
        let mut st = TrackerState::new();
        let out = update(&params, &mut st, TrackerInput::default());
        assert_eq!(out.mode, Mode::Idle);
        assert!(out.interventions.is_empty());
        assert_eq!(
            out.raw,
            RawCommand::CarLike {
                speed_mps: 0.0,
                steer_rad: 0.0
            }
        );
    }
}
