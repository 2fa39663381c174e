//! Closed-loop tests: the tracker drives the simulator's robot model (actuator lag and limits
//! the tracker only approximates) along reference trajectories.

mod common;

use common::{max_abs, plant_for, rms, run};
use swan_common::{DVec2, Pose2};
use swan_sim::robot::RobotState;
use swan_traj_tracker::{DriveModel, Intervention, Mode, RawCommand, TrajTrackerParams, scenarios};

fn moving(speed: f64) -> RobotState {
    RobotState {
        speed_mps: speed,
        ..RobotState::at(Pose2::IDENTITY)
    }
}

/// Errors while the trajectory runs (after its end the reference is a point at rest).
fn during(v: &[f64], params: &TrajTrackerParams, duration_s: f64) -> Vec<f64> {
    let n = (duration_s / params.period_s()) as usize;
    v[..n.min(v.len())].to_vec()
}

/// Commands change by no more than the rate limits allow per cycle.
fn assert_rate_limited(params: &TrajTrackerParams, r: &common::Run) {
    let dt = params.period_s();
    let l = &params.limits;
    let dv_max = l
        .max_accel_mps2
        .max(l.max_decel_mps2)
        .max(params.safety.brake_decel_mps2)
        * dt;
    let dturn_max = match params.drive {
        DriveModel::CarLike => l.max_steer_rate_radps,
        DriveModel::DiffDrive => l.max_yaw_accel_radps2,
    } * dt;
    let mut prev = (0.0, 0.0);
    for (i, o) in r.outputs.iter().enumerate() {
        let cur = match o.raw {
            RawCommand::CarLike {
                speed_mps,
                steer_rad,
            } => (speed_mps, steer_rad),
            RawCommand::DiffDrive {
                speed_mps,
                yaw_rate_radps,
            } => (speed_mps, yaw_rate_radps),
        };
        if i > 0 {
            assert!(
                (cur.0 - prev.0).abs() <= dv_max + 1e-7,
                "speed jump at cycle {i}: {prev:?} -> {cur:?}"
            );
            assert!(
                (cur.1 - prev.1).abs() <= dturn_max + 1e-7,
                "turn jump at cycle {i}: {prev:?} -> {cur:?}"
            );
        }
        assert!(cur.0.is_finite() && cur.1.is_finite());
        prev = cur;
    }
}

#[test]
fn s_curve_at_1mps_tracks_within_5cm_rms() {
    let params = TrajTrackerParams::default();
    let traj = scenarios::s_curve(Pose2::IDENTITY, 1.0, 0.4, 8.0, 2.0, 1.0).expect("trajectory");
    let r = run(
        &params,
        &plant_for(&params),
        &traj,
        moving(1.0),
        traj.duration_s(),
        0.5,
        |_, _| Vec::new(),
    );
    let e = during(&r.time_error_m, &params, traj.duration_s());
    let rms_e = rms(&e);
    assert!(rms_e < 0.05, "S-curve time-indexed RMS {rms_e} m");
    assert!(
        rms(&r.path_error_m) < 0.02,
        "path RMS {}",
        rms(&r.path_error_m)
    );
    assert_eq!(r.counters.braking_cycles, 0);
    assert!(r.outputs.iter().all(|o| o.mode == Mode::Tracking));
    assert_rate_limited(&params, &r);
}

#[test]
fn s_curve_with_noisy_odometry_stays_smooth_and_close() {
    // 2 % speed noise and 0.02 rad/s gyro noise per 50 Hz sample, plus small biases: the
    // tracker follows the trajectory in the (drifting) odom frame without chattering.
    let params = TrajTrackerParams::default();
    let traj = scenarios::s_curve(Pose2::IDENTITY, 1.0, 0.4, 8.0, 2.0, 1.0).expect("trajectory");
    let odom = swan_sim::robot::OdomParams {
        speed_noise_frac: 0.02,
        yaw_rate_noise_radps: 0.02,
        speed_bias_frac: 0.01,
        yaw_rate_bias_radps: 0.005,
    };
    let r = common::run_with_odometry(
        &params,
        &plant_for(&params),
        &traj,
        moving(1.0),
        traj.duration_s(),
        0.5,
        &odom,
        |_, _| Vec::new(),
    );
    let e = during(&r.time_error_m, &params, traj.duration_s());
    assert!(rms(&e) < 0.05, "noisy-odometry RMS {}", rms(&e));
    assert_eq!(r.counters.braking_cycles, 0);
    assert_rate_limited(&params, &r);
}

#[test]
fn straight_from_rest_arrives_and_stops() {
    let params = TrajTrackerParams::default();
    let traj = scenarios::straight(Pose2::new(1.0, -2.0, 0.7), 1.0, 2.0, 8.0).expect("trajectory");
    let start = RobotState::at(Pose2::new(1.0, -2.0, 0.7));
    let r = run(
        &params,
        &plant_for(&params),
        &traj,
        start,
        traj.duration_s() + 2.0,
        0.5,
        |_, _| Vec::new(),
    );
    let e = during(&r.time_error_m, &params, traj.duration_s());
    assert!(rms(&e) < 0.05, "straight RMS {}", rms(&e));
    assert!(
        max_abs(&r.path_error_m) < 0.03,
        "max path error {}",
        max_abs(&r.path_error_m)
    );
    let end = traj.eval_rel(traj.duration_s()).position_m;
    let last = r.outputs.last().expect("outputs");
    assert_eq!(last.mode, Mode::Arrived);
    assert!(
        r.final_state.speed_mps.abs() < 1e-3,
        "still moving: {}",
        r.final_state.speed_mps
    );
    let miss = (r.final_state.pose.position() - end).length();
    assert!(
        miss < params.reference.goal_tolerance_m,
        "stopped {miss} m from the goal"
    );
    assert_rate_limited(&params, &r);
}

#[test]
fn tight_turn_at_the_steering_limit() {
    let params = TrajTrackerParams::default();
    let kappa = (0.95 * params.limits.max_steer_rad).tan() / params.wheelbase_m;
    let traj = scenarios::turn(Pose2::IDENTITY, 0.5, kappa, std::f64::consts::PI, 1.0, 1.0)
        .expect("trajectory");
    let r = run(
        &params,
        &plant_for(&params),
        &traj,
        moving(0.5),
        traj.duration_s(),
        0.5,
        |_, _| Vec::new(),
    );
    let e = during(&r.time_error_m, &params, traj.duration_s());
    assert!(rms(&e) < 0.05, "tight turn RMS {}", rms(&e));
    assert!(
        max_abs(&r.path_error_m) < 0.05,
        "max path error {}",
        max_abs(&r.path_error_m)
    );
    // The steering reached close to its limit and never beyond.
    let max_steer = r
        .outputs
        .iter()
        .map(|o| match o.raw {
            RawCommand::CarLike { steer_rad, .. } => steer_rad.abs(),
            RawCommand::DiffDrive { .. } => 0.0,
        })
        .fold(0.0, f64::max);
    assert!(
        max_steer > 0.85 * params.limits.max_steer_rad
            && max_steer <= params.limits.max_steer_rad + 1e-12
    );
    assert_rate_limited(&params, &r);
}

#[test]
fn diff_drive_tracks_the_s_curve() {
    let params = TrajTrackerParams {
        drive: DriveModel::DiffDrive,
        ..TrajTrackerParams::default()
    };
    let traj = scenarios::s_curve(Pose2::IDENTITY, 1.0, 0.6, 8.0, 2.0, 1.0).expect("trajectory");
    let r = run(
        &params,
        &plant_for(&params),
        &traj,
        moving(1.0),
        traj.duration_s(),
        0.5,
        |_, _| Vec::new(),
    );
    let e = during(&r.time_error_m, &params, traj.duration_s());
    assert!(rms(&e) < 0.05, "diff-drive RMS {}", rms(&e));
    assert!(matches!(r.outputs[10].raw, RawCommand::DiffDrive { .. }));
    assert_rate_limited(&params, &r);
}

#[test]
fn handover_to_a_shifted_trajectory_keeps_commands_continuous() {
    // Two trajectories 0.3 m apart: the switch must not jump the command.
    let params = TrajTrackerParams::default();
    let a = scenarios::straight(Pose2::IDENTITY, 1.0, 1.0, 12.0).expect("a");
    let b = scenarios::straight(Pose2::new(0.0, 0.3, 0.0), 1.0, 1.0, 12.0).expect("b");
    let plant = plant_for(&params);
    let mut st = swan_traj_tracker::TrackerState::new();
    let mut robot = RobotState::at(Pose2::IDENTITY);
    let dt = params.period_s();
    let mut outputs = Vec::new();
    for i in 0..400 {
        let t = i as f64 * dt;
        let now = swan_common::Time::from_secs_f64(t);
        let traj = if i % 25 == 0 {
            Some(if t < 4.0 { a.clone() } else { b.clone() })
        } else {
            None
        };
        let obs = swan_traj_tracker::ObstaclePoints {
            stamp: now,
            points_m: Vec::new(),
            covers_behind: true,
        };
        let o = swan_traj_tracker::update(
            &params,
            &mut st,
            swan_traj_tracker::TrackerInput {
                now,
                odom: Some(swan_traj_tracker::Odometry {
                    stamp: now,
                    pose: robot.pose,
                    speed_mps: robot.speed_mps,
                    yaw_rate_radps: robot.yaw_rate_radps,
                }),
                trajectory: traj,
                obstacles: Some(&obs),
                people: None,
            },
        );
        if let RawCommand::CarLike {
            speed_mps,
            steer_rad,
        } = o.raw
        {
            swan_sim::robot::step(
                &plant,
                &mut robot,
                &swan_sim::robot::Command {
                    speed_mps,
                    steer_rad,
                },
                dt,
            )
            .expect("step");
        }
        outputs.push(o);
    }
    let r = common::Run {
        outputs,
        ..Default::default()
    };
    assert_rate_limited(&params, &r);
    // And the robot converged onto the new line.
    assert!(
        (robot.pose.y_m - 0.3).abs() < 0.03,
        "y = {}",
        robot.pose.y_m
    );
}

#[test]
fn obstacle_ahead_stops_the_robot_then_it_resumes_without_cutting_corners() {
    let params = TrajTrackerParams::default();
    let traj = scenarios::s_curve(Pose2::IDENTITY, 1.0, 0.4, 8.0, 2.0, 1.0).expect("trajectory");
    // A person steps onto the path ahead at t = 3 s and leaves at t = 6 s.
    let mut placed: Option<DVec2> = None;
    let mut min_gap = f64::INFINITY;
    let r = run(
        &params,
        &plant_for(&params),
        &traj,
        moving(1.0),
        traj.duration_s() + 3.0,
        0.5,
        |t, robot| {
            if !(3.0..6.0).contains(&t) {
                return Vec::new();
            }
            // On the path, 2.2 m of travel ahead of base_link (about 1.35 m beyond the bumper).
            let world = *placed.get_or_insert_with(|| traj.eval_rel(t + 2.2).position_m);
            let local = robot.pose.inverse_transform_point(world);
            min_gap = min_gap.min(params.safety.footprint.signed_distance(local));
            vec![local]
        },
    );
    assert!(r.counters.obstacle >= 1, "{:?}", r.counters);
    // Never inside the standstill zone (less the few millimetres a crawl step travels).
    assert!(
        min_gap > params.safety.zone_base_m - 0.02,
        "came within {min_gap} m of the obstacle"
    );
    // While it stood there: after the stop and the resume delay, an approach at a speed whose
    // zone stays clear (slow this close), ending at rest short of it, with no stop-go: one
    // stop, one hold.
    let dt = params.period_s();
    let standing = (4.5 / dt) as usize..(6.0 / dt) as usize;
    let approach = r.states[standing.clone()]
        .iter()
        .map(|s| s.speed_mps.abs())
        .fold(0.0, f64::max);
    assert!(
        approach < 0.3,
        "moved at {approach} m/s towards the obstacle"
    );
    assert!(
        r.outputs[standing.clone()]
            .iter()
            .any(|o| o.debug.approach_speed_mps.is_some()),
        "never approached"
    );
    assert!(r.states[standing.end - 1].speed_mps.abs() < 0.01);
    assert_eq!(r.counters.obstacle, 1, "stop-go: {:?}", r.counters);
    assert!(r.counters.obstacle_hold >= 1, "{:?}", r.counters);
    let stopped = r.outputs.iter().find(|o| {
        o.interventions
            .iter()
            .any(|i| matches!(i, Intervention::Obstacle { .. }))
    });
    assert!(stopped.is_some_and(|o| o.mode == Mode::Braking));
    // After it left: re-anchored to the closest point and followed the path, not a shortcut.
    assert!(r.counters.reanchors >= 1, "{:?}", r.counters);
    let resumed = (6.0 / params.period_s()) as usize;
    let after = &r.path_error_m[resumed..];
    assert!(
        max_abs(after) < 0.06,
        "left the path by {} m after resuming",
        max_abs(after)
    );
    assert!(
        r.final_state.pose.x_m > 10.0,
        "did not carry on: x = {}",
        r.final_state.pose.x_m
    );
    assert_rate_limited(&params, &r);
}

fn reversing_params() -> TrajTrackerParams {
    let mut p = TrajTrackerParams::default();
    p.limits.min_speed_mps = -0.5;
    p.reference.allow_reverse = true;
    p
}

#[test]
fn reverses_along_a_path_behind_the_robot() {
    // The path runs along -x while the robot faces +x: it backs up along it.
    let params = reversing_params();
    let traj = scenarios::straight(Pose2::new(0.0, 0.0, std::f64::consts::PI), 0.4, 1.5, 8.0)
        .expect("trajectory");
    let start = RobotState::at(Pose2::IDENTITY);
    let r = run(
        &params,
        &plant_for(&params),
        &traj,
        start,
        traj.duration_s() + 1.0,
        0.5,
        |_, _| Vec::new(),
    );
    let e = during(&r.time_error_m, &params, traj.duration_s());
    assert!(rms(&e) < 0.05, "reverse RMS {}", rms(&e));
    assert!(
        r.final_state.pose.x_m < -2.0,
        "x = {}",
        r.final_state.pose.x_m
    );
    // Backed up: heading kept, speed negative.
    assert!(r.final_state.pose.yaw_rad.abs() < 0.05);
    assert!(r.states.iter().any(|s| s.speed_mps < -0.3));
    assert_eq!(r.counters.braking_cycles, 0);
    assert_rate_limited(&params, &r);
}

#[test]
fn reversing_stops_for_an_obstacle_behind() {
    let params = reversing_params();
    let traj = scenarios::straight(Pose2::new(0.0, 0.0, std::f64::consts::PI), 0.4, 1.5, 8.0)
        .expect("trajectory");
    let start = RobotState::at(Pose2::IDENTITY);
    let wall = DVec2::new(-1.5, 0.0);
    let r = run(
        &params,
        &plant_for(&params),
        &traj,
        start,
        traj.duration_s(),
        0.5,
        |_, robot| vec![robot.pose.inverse_transform_point(wall)],
    );
    assert!(r.counters.obstacle >= 1, "{:?}", r.counters);
    let rear = -r.final_state.pose.x_m + params.safety.footprint.rear_m;
    let gap = 1.5 - rear;
    assert!(
        gap > params.safety.zone_base_m - 0.02,
        "stopped {gap} m from the wall"
    );
    assert!(r.final_state.speed_mps.abs() < 1e-3);
    assert_rate_limited(&params, &r);
}

#[test]
fn a_jamb_straight_ahead_that_the_arc_turns_away_from_is_passed_slowly() {
    let params = TrajTrackerParams::default();
    let s = &params.safety;
    let kappa = -(0.9 * params.limits.max_steer_rad).tan() / params.wheelbase_m;
    let traj = scenarios::turn(Pose2::IDENTITY, 0.6, kappa, 1.2, 0.2, 0.0).expect("trajectory");
    // Inside the near-field cone from the start, but outside the sweep of the right turn.
    let jamb = DVec2::new(s.footprint.front_m + 0.45, 0.1);
    let mut min_gap = f64::INFINITY;
    let mut near_speed = 0.0f64;
    let r = run(
        &params,
        &plant_for(&params),
        &traj,
        RobotState::at(Pose2::IDENTITY),
        traj.duration_s() + 6.0,
        0.5,
        |_, robot| {
            let local = robot.pose.inverse_transform_point(jamb);
            min_gap = min_gap.min(s.footprint.signed_distance(local));
            let from_bumper = local - DVec2::new(s.footprint.front_m, 0.0);
            let in_cone = from_bumper.length() <= s.cone_range_m
                && DVec2::X.angle_to(from_bumper).abs() <= s.cone_half_angle_rad;
            if in_cone {
                near_speed = near_speed.max(robot.speed_mps.abs());
            }
            vec![local]
        },
    );
    // Stopped by the cone first, then moved on along the arc instead of waiting.
    assert!(r.counters.obstacle >= 1, "{:?}", r.counters);
    assert!(
        r.outputs
            .iter()
            .any(|o| o.debug.approach_speed_mps.is_some()),
        "never approached"
    );
    let end = traj.eval_rel(traj.duration_s()).position_m;
    let miss = r.final_state.pose.position().distance(end);
    assert!(miss < 0.3, "stopped {miss} m from the end of the turn");
    // Slowly while it was in the cone, and past it no closer than the zone's side margin.
    assert!(
        near_speed <= s.approach_max_speed_mps + 0.05,
        "passed it at {near_speed} m/s"
    );
    assert!(min_gap > s.lateral_margin_m, "came within {min_gap} m");
}

#[test]
fn backs_away_from_a_person_pressed_against_the_bumper() {
    let params = reversing_params();
    let traj = scenarios::straight(Pose2::new(0.0, 0.0, std::f64::consts::PI), 0.4, 1.5, 8.0)
        .expect("trajectory");
    // A leg 3 cm inside the front bumper, standing where it is.
    let leg = DVec2::new(params.safety.footprint.front_m - 0.03, 0.1);
    let r = run(
        &params,
        &plant_for(&params),
        &traj,
        RobotState::at(Pose2::IDENTITY),
        traj.duration_s() + 1.0,
        0.5,
        |_, robot| vec![robot.pose.inverse_transform_point(leg)],
    );
    assert!(
        r.final_state.pose.x_m < -2.0,
        "did not back away: x = {}",
        r.final_state.pose.x_m
    );
    assert_eq!(r.counters.obstacle, 0, "{:?}", r.counters);
    assert_rate_limited(&params, &r);
}
