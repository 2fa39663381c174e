//! Closed loop: the tracker core driving the simulator's robot model as the plant.
//! Shared by the integration tests and the `s_curve_rms` example.
#![allow(dead_code)]

use swan_common::{DVec2, PolyTrajectory, Time};
use swan_sim::robot::{self, Command, OdomParams, RobotParams, RobotState, Twist};
use swan_traj_tracker::tracker::{
    self, ObstaclePoints, Odometry, TrackerInput, TrackerOutput, TrackerState,
};
use swan_traj_tracker::{DriveModel, TrajTrackerParams, reference};

/// Everything a closed-loop run records.
#[derive(Debug, Default)]
pub struct Run {
    /// Distance from the robot to the trajectory at the same time, per cycle, m.
    pub time_error_m: Vec<f64>,
    /// Distance from the robot to the closest point of the path, per cycle, m.
    pub path_error_m: Vec<f64>,
    pub outputs: Vec<TrackerOutput>,
    pub states: Vec<RobotState>,
    pub final_state: RobotState,
    pub counters: swan_traj_tracker::Counters,
}

pub fn rms(v: &[f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    (v.iter().map(|e| e * e).sum::<f64>() / v.len() as f64).sqrt()
}

pub fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, e| m.max(e.abs()))
}

/// Plant parameters matching the tracker's (same geometry and limits, the sim's own lags).
pub fn plant_for(params: &TrajTrackerParams) -> RobotParams {
    RobotParams {
        drive: match params.drive {
            DriveModel::CarLike => robot::Drive::CarLike,
            DriveModel::DiffDrive => robot::Drive::DiffDrive,
        },
        wheelbase_m: params.wheelbase_m,
        footprint: params.safety.footprint,
        ..RobotParams::default()
    }
}

/// Drives `traj` for `duration_s` at the tracker's rate, resending the trajectory every
/// `resend_s` (a replanning planner). `obstacles(t)` gives the points in `base_link` at `t`.
pub fn run(
    params: &TrajTrackerParams,
    plant: &RobotParams,
    traj: &PolyTrajectory,
    start: RobotState,
    duration_s: f64,
    resend_s: f64,
    obstacles: impl FnMut(f64, &RobotState) -> Vec<DVec2>,
) -> Run {
    run_with_odometry(
        params,
        plant,
        traj,
        start,
        duration_s,
        resend_s,
        &OdomParams::default(),
        obstacles,
    )
}

/// As [`run`], with odometry from the simulator's noise model (seeded, deterministic). The
/// tracker sees the odometry pose (the `odom` frame starts at the robot's start pose), and
/// errors are measured in that frame, where the trajectory lives.
#[allow(clippy::too_many_arguments)]
pub fn run_with_odometry(
    params: &TrajTrackerParams,
    plant: &RobotParams,
    traj: &PolyTrajectory,
    start: RobotState,
    duration_s: f64,
    resend_s: f64,
    odom_params: &OdomParams,
    mut obstacles: impl FnMut(f64, &RobotState) -> Vec<DVec2>,
) -> Run {
    let mut odometry = robot::Odometry::new(7);
    let dt = params.period_s();
    let steps = (duration_s / dt).round() as usize;
    let mut st = TrackerState::new();
    let mut robot = start;
    let mut out = Run::default();
    let mut next_send = 0.0;
    let mut tc_prev: f64 = 0.0;
    for i in 0..steps {
        let t = i as f64 * dt;
        let now = Time::from_secs_f64(t);
        let send = t + 1e-9 >= next_send;
        if send {
            next_send += resend_s;
        }
        let obs = ObstaclePoints {
            stamp: now,
            points_m: obstacles(t, &robot),
            covers_behind: true,
        };
        let reading = *odometry.reading();
        let odom_pose = start.pose.compose(&reading.pose);
        let input = TrackerInput {
            now,
            odom: Some(Odometry {
                stamp: now,
                pose: odom_pose,
                speed_mps: if i == 0 {
                    robot.speed_mps
                } else {
                    reading.speed_mps
                },
                yaw_rate_radps: if i == 0 {
                    robot.yaw_rate_radps
                } else {
                    reading.yaw_rate_radps
                },
            }),
            trajectory: send.then(|| traj.clone()),
            obstacles: Some(&obs),
            people: None,
        };
        let o = tracker::update(params, &mut st, input);
        let p = odom_pose.position();
        out.time_error_m
            .push((traj.eval(now).position_m - p).length());
        // Follow the foot point along the path from where it was last cycle (the robot may
        // lag the clock by seconds after a stop).
        let tc = reference::closest_time(
            traj,
            (tc_prev - 0.5).max(0.0),
            (tc_prev + 1.0).min(traj.duration_s()),
            p,
        );
        tc_prev = tc;
        out.path_error_m
            .push((traj.eval_rel(tc).position_m - p).length());
        let before = robot;
        match o.raw {
            tracker::RawCommand::CarLike {
                speed_mps,
                steer_rad,
            } => {
                robot::step(
                    plant,
                    &mut robot,
                    &Command {
                        speed_mps,
                        steer_rad,
                    },
                    dt,
                )
                .expect("valid step");
            }
            tracker::RawCommand::DiffDrive {
                speed_mps,
                yaw_rate_radps,
            } => {
                robot::step_twist(
                    plant,
                    &mut robot,
                    &Twist {
                        speed_mps,
                        yaw_rate_radps,
                    },
                    dt,
                )
                .expect("valid step");
            }
        }
        odometry.update(odom_params, &before, &robot, dt);
        out.outputs.push(o);
        out.states.push(robot);
    }
    out.final_state = robot;
    out.counters = st.counters.clone();
    out
}
