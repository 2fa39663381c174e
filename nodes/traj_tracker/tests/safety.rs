//! The safety layer in closed loop: watchdogs, solver failure and invalid inputs brake the
//! robot within the deceleration limits, and are reported and counted; reversing needs the
//! zone behind covered, forward driving does not.

mod common;

use common::plant_for;
use proptest::prelude::*;
use swan_common::{DVec2, Person, PolyTrajectory, Pose2, Time};
use swan_sim::robot::{self, Command, RobotState};
use swan_traj_tracker::{
    Intervention, Mode, ObstaclePoints, Odometry, PeopleInput, RawCommand, Rejection, TrackerInput,
    TrackerOutput, TrackerState, TrajTrackerParams, scenarios, update,
};

/// What the loop feeds the tracker in one cycle; `None` leaves that input out.
struct Feed {
    odom: Option<Odometry>,
    trajectory: Option<PolyTrajectory>,
    obstacles: Option<ObstaclePoints>,
    people: Option<(Time, Vec<Person>)>,
}

struct Trace {
    outputs: Vec<TrackerOutput>,
    robots: Vec<RobotState>,
    state: TrackerState,
}

/// Straight 1 m/s cruise from a moving start, trajectory resent every 0.5 s, fresh odometry
/// and empty obstacle sets, unless `tweak` changes the cycle's feed.
fn drive(
    params: &TrajTrackerParams,
    cycles: usize,
    mut tweak: impl FnMut(usize, f64, &mut Feed),
) -> Trace {
    let traj = scenarios::straight(Pose2::IDENTITY, 1.0, 0.5, 60.0).expect("trajectory");
    let plant = plant_for(params);
    let dt = params.period_s();
    // Start on the trajectory at cruise, 2 s in.
    let t0 = 2.0;
    let mut robot = RobotState {
        speed_mps: 1.0,
        ..RobotState::at(Pose2::new(traj.eval_rel(t0).position_m.x, 0.0, 0.0))
    };
    let mut state = TrackerState::new();
    let mut trace = Trace {
        outputs: Vec::new(),
        robots: Vec::new(),
        state: TrackerState::new(),
    };
    for i in 0..cycles {
        let t = t0 + i as f64 * dt;
        let now = Time::from_secs_f64(t);
        let mut feed = Feed {
            odom: Some(Odometry {
                stamp: now,
                pose: robot.pose,
                speed_mps: robot.speed_mps,
                yaw_rate_radps: robot.yaw_rate_radps,
            }),
            trajectory: (i % 25 == 0).then(|| traj.clone()),
            obstacles: Some(ObstaclePoints {
                stamp: now,
                points_m: Vec::new(),
                covers_behind: true,
            }),
            people: None,
        };
        tweak(i, t, &mut feed);
        let out = update(
            params,
            &mut state,
            TrackerInput {
                now,
                odom: feed.odom,
                trajectory: feed.trajectory,
                obstacles: feed.obstacles.as_ref(),
                people: feed.people.as_ref().map(|(stamp, people)| PeopleInput {
                    stamp: *stamp,
                    people,
                }),
            },
        );
        let cmd = match out.raw {
            RawCommand::CarLike {
                speed_mps,
                steer_rad,
            } => Command {
                speed_mps,
                steer_rad,
            },
            RawCommand::DiffDrive { .. } => unreachable!("car-like params"),
        };
        robot::step(&plant, &mut robot, &cmd, dt).expect("step");
        trace.outputs.push(out);
        trace.robots.push(robot);
    }
    trace.state = state;
    trace
}

fn speed_of(o: &TrackerOutput) -> f64 {
    match o.raw {
        RawCommand::CarLike { speed_mps, .. } | RawCommand::DiffDrive { speed_mps, .. } => {
            speed_mps
        }
    }
}

/// From cycle `from` on, the commanded speed falls to zero no faster than the brake limit
/// allows and never rises again; the plant ends at rest.
fn assert_brakes_from(params: &TrajTrackerParams, tr: &Trace, from: usize) {
    let dt = params.period_s();
    let decel = params
        .safety
        .brake_decel_mps2
        .max(params.limits.max_decel_mps2);
    let mut prev = speed_of(&tr.outputs[from - 1]);
    assert!(prev > 0.5, "was not moving before the fault: {prev}");
    for (i, o) in tr.outputs.iter().enumerate().skip(from) {
        let v = speed_of(o);
        assert!(v <= prev + 1e-12, "speed rose at cycle {i}: {prev} -> {v}");
        assert!(
            prev - v <= decel * dt + 1e-7,
            "braked harder than allowed at cycle {i}"
        );
        assert_eq!(o.mode, Mode::Braking, "cycle {i}");
        prev = v;
    }
    assert_eq!(prev, 0.0);
    let last = tr.robots.last().expect("ran");
    assert!(
        last.speed_mps.abs() < 1e-3,
        "plant still moving at {}",
        last.speed_mps
    );
}

#[test]
fn stale_odometry_brakes_within_the_timeout() {
    let params = TrajTrackerParams::default();
    let stop_at = 50;
    let tr = drive(&params, 150, |i, _, f| {
        if i >= stop_at {
            f.odom = None;
        }
    });
    // Braking starts on the first cycle past the timeout, and not before.
    let first = tr
        .outputs
        .iter()
        .position(|o| o.mode == Mode::Braking)
        .expect("braked");
    let timeout_cycles = (params.safety.odom_timeout_s / params.period_s()).floor() as usize;
    assert!(
        first > stop_at && first <= stop_at + timeout_cycles + 1,
        "first braking cycle {first}"
    );
    assert!(matches!(
        tr.outputs[first].interventions[0],
        Intervention::OdometryStale { age_s, timeout_s } if age_s > timeout_s
    ));
    assert_brakes_from(&params, &tr, first);
    assert_eq!(
        tr.state.counters.odometry_stale, 1,
        "one episode, counted once"
    );
}

#[test]
fn stale_trajectory_brakes() {
    let params = TrajTrackerParams::default();
    let tr = drive(&params, 200, |i, _, f| {
        if i > 0 {
            f.trajectory = None;
        }
    });
    let first = tr
        .outputs
        .iter()
        .position(|o| o.mode == Mode::Braking)
        .expect("braked");
    let expect = (params.safety.trajectory_timeout_s / params.period_s()).round() as usize;
    assert!(
        (first as i64 - expect as i64).abs() <= 1,
        "braked at cycle {first}, expected {expect}"
    );
    assert!(
        tr.outputs[first]
            .interventions
            .iter()
            .any(|i| matches!(i, Intervention::TrajectoryStale { .. }))
    );
    assert_brakes_from(&params, &tr, first);
    assert_eq!(tr.state.counters.trajectory_stale, 1);
}

#[test]
fn missing_obstacle_points_brake() {
    let params = TrajTrackerParams::default();
    let tr = drive(&params, 150, |i, _, f| {
        if i >= 40 {
            f.obstacles = None;
        }
    });
    let first = tr
        .outputs
        .iter()
        .position(|o| o.mode == Mode::Braking)
        .expect("braked");
    assert!(tr.outputs[first]
        .interventions
        .iter()
        .any(|i| matches!(i, Intervention::ObstaclesStale { age_s: Some(a), .. } if *a > params.safety.scan_timeout_s)));
    assert_brakes_from(&params, &tr, first);
    assert_eq!(tr.state.counters.obstacles_stale, 1);
}

#[test]
fn qp_failure_brakes_the_robot() {
    // Good solves for a second, then an iteration budget the solver cannot meet.
    let good = TrajTrackerParams::default();
    let mut failing = TrajTrackerParams::default();
    failing.mpc.max_iterations = 1;
    let plant = plant_for(&good);
    let traj = scenarios::s_curve(Pose2::IDENTITY, 1.0, 0.4, 8.0, 1.0, 1.0).expect("trajectory");
    let mut robot = RobotState {
        speed_mps: 1.0,
        ..RobotState::at(Pose2::IDENTITY)
    };
    let mut st = TrackerState::new();
    let dt = good.period_s();
    let mut speeds = Vec::new();
    let mut failures = 0;
    for i in 0..150 {
        let now = Time::from_secs_f64(i as f64 * dt);
        let params = if i < 50 { &good } else { &failing };
        let obs = ObstaclePoints {
            stamp: now,
            points_m: Vec::new(),
            covers_behind: true,
        };
        let o = update(
            params,
            &mut st,
            TrackerInput {
                now,
                odom: Some(Odometry {
                    stamp: now,
                    pose: robot.pose,
                    speed_mps: robot.speed_mps,
                    yaw_rate_radps: robot.yaw_rate_radps,
                }),
                trajectory: (i % 25 == 0).then(|| traj.clone()),
                obstacles: Some(&obs),
                people: None,
            },
        );
        if i >= 50 {
            assert_eq!(o.mode, Mode::Braking, "cycle {i}");
            assert!(o.debug.solve.is_none());
            if o.interventions.iter().any(|x| {
                matches!(
                    x,
                    Intervention::SolverFailed {
                        status: Some(swan_traj_tracker::SolveStatus::MaxIterations),
                        ..
                    }
                )
            }) {
                failures += 1;
            }
        } else {
            assert_eq!(o.mode, Mode::Tracking, "cycle {i}");
        }
        let RawCommand::CarLike {
            speed_mps,
            steer_rad,
        } = o.raw
        else {
            unreachable!("car-like")
        };
        speeds.push(speed_mps);
        robot::step(
            &plant,
            &mut robot,
            &Command {
                speed_mps,
                steer_rad,
            },
            dt,
        )
        .expect("step");
    }
    assert_eq!(failures, 100, "every failing cycle is reported");
    assert_eq!(st.counters.solver_failed, 1);
    assert!(
        speeds[50] < speeds[49]
            && speeds[49] - speeds[50] <= failing.safety.brake_decel_mps2.max(2.5) * dt + 1e-9
    );
    assert_eq!(*speeds.last().expect("speeds"), 0.0);
    assert!(robot.speed_mps.abs() < 1e-3);
}

#[test]
fn nan_odometry_brakes_at_once_and_is_counted() {
    let params = TrajTrackerParams::default();
    let tr = drive(&params, 120, |i, _, f| {
        if i >= 30
            && let Some(o) = f.odom.as_mut()
        {
            o.pose.yaw_rad = f64::NAN;
        }
    });
    let o = &tr.outputs[30];
    assert_eq!(o.mode, Mode::Braking);
    assert!(o.rejections.contains(&Rejection::OdometryNonFinite));
    assert!(o.interventions.contains(&Intervention::OdometryInvalid));
    assert_brakes_from(&params, &tr, 30);
    assert_eq!(tr.state.counters.rejected_odometry, 90);
    assert_eq!(tr.state.counters.odometry_invalid, 1);
}

#[test]
fn out_of_range_and_future_odometry_are_rejected() {
    let params = TrajTrackerParams::default();
    let tr = drive(&params, 60, |i, t, f| {
        if let Some(o) = f.odom.as_mut() {
            match i {
                20 => o.speed_mps = 50.0,
                21 => o.stamp = Time::from_secs_f64(t + 1.0),
                _ => {}
            }
        }
    });
    assert!(matches!(
        tr.outputs[20].rejections[0],
        Rejection::OdometryOutOfRange { field: "speed_mps", value, .. } if value == 50.0
    ));
    assert!(matches!(
        tr.outputs[21].rejections[0],
        Rejection::FutureStamp {
            what: "odometry",
            ..
        }
    ));
    // Two single bad samples: braked in those cycles, tracking again right after.
    assert_eq!(tr.outputs[20].mode, Mode::Braking);
    assert_eq!(tr.outputs[23].mode, Mode::Tracking);
    assert_eq!(
        tr.state.counters.odometry_invalid, 1,
        "consecutive cycles are one episode"
    );
}

#[test]
fn invalid_trajectories_are_rejected_and_the_old_one_kept() {
    let params = TrajTrackerParams::default();
    let tr = drive(&params, 60, |i, _, f| {
        if i == 25
            && let Some(t) = f.trajectory.as_mut()
        {
            t.pieces[0].coeffs[1][2] = f64::NAN;
        }
        if i == 26 {
            f.trajectory = Some(PolyTrajectory {
                start_time: Time::ZERO,
                pieces: Vec::new(),
            });
        }
    });
    assert!(matches!(
        tr.outputs[25].rejections[0],
        Rejection::Trajectory { .. }
    ));
    assert!(matches!(
        tr.outputs[26].rejections[0],
        Rejection::Trajectory { .. }
    ));
    assert!(tr.outputs.iter().all(|o| o.mode == Mode::Tracking));
    assert_eq!(tr.state.counters.rejected_trajectories, 2);
}

#[test]
fn non_finite_obstacle_points_are_rejected_and_go_stale() {
    let params = TrajTrackerParams::default();
    let tr = drive(&params, 150, |i, _, f| {
        if i >= 20
            && let Some(o) = f.obstacles.as_mut()
        {
            o.points_m.push(DVec2::new(f64::NAN, 1.0));
        }
    });
    assert!(matches!(
        tr.outputs[20].rejections[0],
        Rejection::ObstaclesNonFinite { index: 0 }
    ));
    // Nothing can vouch for the zone once the last good points are too old.
    let first = tr
        .outputs
        .iter()
        .position(|o| o.mode == Mode::Braking)
        .expect("braked");
    let timeout_cycles = (params.safety.scan_timeout_s / params.period_s()).round() as usize;
    assert!(
        (first as i64 - (19 + timeout_cycles) as i64).abs() <= 1,
        "braked at {first}"
    );
    assert_brakes_from(&params, &tr, first);
}

/// Backing out 1 m at 0.3 m/s from rest at the origin (the planner's back-out: the path runs
/// against the body's heading), with empty obstacle sets whose rear coverage `behind(i)` gives.
fn back_out(params: &TrajTrackerParams, cycles: usize, behind: impl Fn(usize) -> bool) -> Trace {
    let start = Pose2::new(0.0, 0.0, std::f64::consts::PI);
    let mut traj = scenarios::straight(start, 0.3, 0.5, 4.0).expect("trajectory");
    let plant = plant_for(params);
    let dt = params.period_s();
    let mut robot = RobotState::at(Pose2::IDENTITY);
    let mut state = TrackerState::new();
    let mut trace = Trace {
        outputs: Vec::new(),
        robots: Vec::new(),
        state: TrackerState::new(),
    };
    traj.start_time = Time::from_secs_f64(1.0);
    for i in 0..cycles {
        let now = Time::from_secs_f64(1.0 + i as f64 * dt);
        let obs = ObstaclePoints {
            stamp: now,
            points_m: Vec::new(),
            covers_behind: behind(i),
        };
        let out = update(
            params,
            &mut state,
            TrackerInput {
                now,
                odom: Some(Odometry {
                    stamp: now,
                    pose: robot.pose,
                    speed_mps: robot.speed_mps,
                    yaw_rate_radps: robot.yaw_rate_radps,
                }),
                trajectory: (i % 25 == 0).then(|| traj.clone()),
                obstacles: Some(&obs),
                people: None,
            },
        );
        let cmd = match out.raw {
            RawCommand::CarLike {
                speed_mps,
                steer_rad,
            } => Command {
                speed_mps,
                steer_rad,
            },
            RawCommand::DiffDrive { .. } => unreachable!("car-like params"),
        };
        robot::step(&plant, &mut robot, &cmd, dt).expect("step");
        trace.outputs.push(out);
        trace.robots.push(robot);
    }
    trace.state = state;
    trace
}

fn rear_uncovered(o: &TrackerOutput) -> bool {
    o.interventions
        .iter()
        .any(|i| matches!(i, Intervention::RearUncovered { .. }))
}

#[test]
fn forward_driving_needs_no_rear_coverage() {
    let params = TrajTrackerParams::default();
    assert!(params.limits.min_speed_mps < 0.0, "the default reverses");
    let tr = drive(&params, 100, |_, _, f| {
        if let Some(o) = f.obstacles.as_mut() {
            o.covers_behind = false;
        }
    });
    assert!(tr.outputs.iter().all(|o| o.interventions.is_empty()));
    assert!(tr.outputs.iter().all(|o| o.mode == Mode::Tracking));
    assert!(speed_of(tr.outputs.last().expect("ran")) > 0.9);
    assert_eq!(tr.state.counters.rear_uncovered, 0);
}

#[test]
fn reversing_needs_rear_coverage() {
    let params = TrajTrackerParams::default();
    // Covered behind: the robot backs out.
    let tr = back_out(&params, 200, |_| true);
    assert!(tr.outputs.iter().all(|o| !rear_uncovered(o)));
    let x = tr.robots.last().expect("ran").pose.x_m;
    assert!(x < -0.4, "backed out to x = {x}");

    // Not covered: it never reverses; braking is the one intervention, begun once.
    let tr = back_out(&params, 200, |_| false);
    assert!(tr.outputs.iter().any(rear_uncovered));
    for (i, o) in tr.outputs.iter().enumerate() {
        // Not even by a creep (the MPC easing off towards the reversing reference).
        assert!(speed_of(o) >= 0.0, "reversed blind at cycle {i}: {o:?}");
        if rear_uncovered(o) {
            assert_eq!(o.mode, Mode::Braking);
        }
    }
    assert!(tr.robots.iter().all(|r| r.pose.x_m > -1e-3));
    assert_eq!(tr.state.counters.rear_uncovered, 1);

    // Coverage lost while reversing: it brakes within the limit, never faster backwards.
    let lost_at = 120;
    let tr = back_out(&params, 250, |i| i < lost_at);
    let before = speed_of(&tr.outputs[lost_at - 1]);
    assert!(before < -0.2, "was reversing: {before}");
    let decel = params
        .safety
        .brake_decel_mps2
        .max(params.limits.max_decel_mps2);
    let mut prev = before;
    let mut stopped = false;
    for (i, o) in tr.outputs.iter().enumerate().skip(lost_at) {
        let v = speed_of(o);
        if stopped {
            assert!(v >= 0.0, "cycle {i}: {v}");
            continue;
        }
        assert!(v >= prev - 1e-12 && v <= 0.0, "cycle {i}: {prev} -> {v}");
        assert!(v - prev <= decel * params.period_s() + 1e-7);
        stopped = v == 0.0;
        prev = v;
    }
    assert!(stopped, "still reversing at {prev}");
    assert!(rear_uncovered(&tr.outputs[lost_at]));
}

#[test]
fn clock_jump_drops_state_and_brakes() {
    let params = TrajTrackerParams::default();
    let tr = drive(&params, 60, |i, _, f| {
        if i == 30 {
            // Time goes back 10 s: the stamps of this cycle's inputs too.
            let back = Time::from_secs_f64(2.0 + 30.0 * 0.02 - 10.0);
            f.odom = None;
            f.obstacles = Some(ObstaclePoints {
                stamp: back,
                points_m: Vec::new(),
                covers_behind: true,
            });
        }
    });
    // The loop's own clock does not jump, so emulate it with a direct call.
    let mut st = tr.state;
    let o = update(
        &params,
        &mut st,
        TrackerInput {
            now: Time::from_secs_f64(0.5),
            ..TrackerInput::default()
        },
    );
    assert!(matches!(o.interventions[0], Intervention::ClockJump { .. }));
    assert!(!st.has_trajectory());
    assert_eq!(st.counters.clock_jump, 1);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// Whatever odometry arrives (NaN, infinities, absurd values, stamps from anywhere), the
    /// command is finite, within the limits, and changes no faster than the rate limits.
    #[test]
    fn garbage_odometry_never_gives_an_unsafe_command(
        faults in proptest::collection::vec(
            (0usize..5, prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(-1e300), -100.0..100.0f64]),
            60,
        ),
    ) {
        let params = TrajTrackerParams::default();
        let tr = drive(&params, 60, |i, t, f| {
            let (field, value) = faults[i];
            if let Some(o) = f.odom.as_mut() {
                match field {
                    0 => o.pose.x_m = value,
                    1 => o.speed_mps = value,
                    2 => o.yaw_rate_radps = value,
                    3 => o.stamp = Time::from_secs_f64(t + value),
                    _ => {}
                }
            }
        });
        let l = &params.limits;
        let dt = params.period_s();
        let dv = l.max_accel_mps2.max(l.max_decel_mps2).max(params.safety.brake_decel_mps2) * dt;
        let mut prev: Option<(f64, f64)> = None;
        for o in &tr.outputs {
            let RawCommand::CarLike { speed_mps, steer_rad } = o.raw else { unreachable!() };
            prop_assert!(speed_mps.is_finite() && steer_rad.is_finite());
            prop_assert!(speed_mps >= l.min_speed_mps && speed_mps <= l.max_speed_mps);
            prop_assert!(steer_rad.abs() <= l.max_steer_rad);
            prop_assert!(o.cmd_vel.linear_x_mps.is_finite() && o.cmd_vel.angular_z_radps.is_finite());
            if let Some((pv, ps)) = prev {
                prop_assert!(
                    (speed_mps - pv).abs() <= dv + 1e-7,
                    "speed {} -> {} in {:?} {:?} {:?}", pv, speed_mps, o.mode, o.interventions, o.rejections
                );
                prop_assert!((steer_rad - ps).abs() <= l.max_steer_rate_radps * dt + 1e-7);
            }
            prev = Some((speed_mps, steer_rad));
        }
    }
}

/// Regression: the speed resync once re-read the held (stale) odometry every cycle, so a
/// robot braking for stale odometry had its speed command jumped back up to the last
/// measured speed.
#[test]
fn regression_stale_odometry_never_resyncs_the_speed_command_upwards() {
    let params = TrajTrackerParams::default();
    let tr = drive(&params, 120, |i, _, f| {
        if i >= 30 {
            f.odom = None;
        }
    });
    let mut prev = f64::INFINITY;
    for o in &tr.outputs[31..] {
        let v = speed_of(o);
        assert!(
            v <= prev + 1e-12,
            "command rose while braking: {prev} -> {v}"
        );
        prev = v;
    }
}

/// Regression: stamps far from `now` (a garbage `i64::MIN` stamp) overflowed the time
/// difference and panicked the controller.
#[test]
fn regression_extreme_stamps_do_not_panic() {
    let params = TrajTrackerParams::default();
    let tr = drive(&params, 20, |i, _, f| {
        if let Some(o) = f.odom.as_mut() {
            o.stamp = match i {
                5 => Time::from_nanos(i64::MIN),
                6 => Time::from_nanos(i64::MAX),
                _ => o.stamp,
            };
        }
        if i == 7
            && let Some(o) = f.obstacles.as_mut()
        {
            o.stamp = Time::from_nanos(i64::MIN);
        }
        if i == 8 {
            // A trajectory that started at the beginning of time: long over, the robot stops.
            f.trajectory = Some(
                scenarios::straight(Pose2::IDENTITY, 1.0, 0.5, 5.0)
                    .map(|t| PolyTrajectory {
                        start_time: Time::from_nanos(i64::MIN),
                        ..t
                    })
                    .expect("trajectory"),
            );
        }
    });
    assert!(matches!(
        tr.outputs[5].rejections[0],
        Rejection::OdometryOutOfOrder { .. }
    ));
    assert!(matches!(
        tr.outputs[6].rejections[0],
        Rejection::FutureStamp { .. }
    ));
    assert!(tr.outputs.iter().all(|o| speed_of(o).is_finite()));
    assert!(tr.outputs[8].rejections.is_empty());
    assert!(matches!(tr.outputs[9].mode, Mode::Arrived | Mode::Tracking));
}

/// A person beside the robot's front axle at `lateral_m` to its right, walking with the robot
/// at 1 m/s and towards (positive `closing_mps`) or away from its side.
fn person_beside(feed: &Feed, now: Time, lateral_m: f64, closing_mps: f64) -> (Time, Vec<Person>) {
    let pose = feed.odom.expect("odometry").pose;
    let person = Person {
        id: 7,
        position_m: DVec2::new(pose.x_m + 0.4, pose.y_m - lateral_m),
        velocity_mps: DVec2::new(1.0, closing_mps),
        radius_m: 0.3,
        reliability: 1.0,
    };
    (now, vec![person])
}

const PERSON_FROM_CYCLE: usize = 25;

#[test]
fn a_person_closing_in_slows_the_robot_to_the_people_limit_within_the_brake_rate() {
    let params = TrajTrackerParams::default();
    let s = &params.safety;
    // 0.95 m from base_link: 0.3 m between body and footprint, closing at 0.2 m/s.
    let tr = drive(&params, 150, |i, t, f| {
        if i >= PERSON_FROM_CYCLE {
            f.people = Some(person_beside(f, Time::from_secs_f64(t), 0.95, 0.2));
        }
    });
    let dt = params.period_s();
    let decel = s.brake_decel_mps2.max(params.limits.max_decel_mps2);
    for (i, o) in tr.outputs.iter().enumerate() {
        assert_eq!(o.mode, Mode::Tracking, "cycle {i}: a limit, not a stop");
        assert!(
            o.interventions.is_empty(),
            "cycle {i}: {:?}",
            o.interventions
        );
        if i < PERSON_FROM_CYCLE {
            assert!(o.debug.people_limit.is_none());
            continue;
        }
        let limit = o.debug.people_limit.expect("the person is that close");
        assert_eq!(limit.person_id, 7);
        assert!(limit.clearance_m < s.people_slow_distance_m);
        let before = speed_of(&tr.outputs[i - 1]);
        assert!(
            speed_of(o) >= before - decel * dt - 1e-9,
            "cycle {i}: {before} -> {} faster than the brake rate",
            speed_of(o)
        );
    }
    // From 1 m/s at the brake rate it takes 0.26 s; then it holds at the limit.
    let settled = PERSON_FROM_CYCLE + 20;
    for (i, o) in tr.outputs.iter().enumerate().skip(settled) {
        assert!(
            speed_of(o) <= s.people_max_speed_mps + 1e-9,
            "cycle {i}: {} above the people limit",
            speed_of(o)
        );
    }
    let last = tr.robots.last().expect("robot").speed_mps;
    assert!(
        last > 0.5 * s.people_max_speed_mps,
        "the robot still moves, slowly: {last}"
    );
    assert!(tr.state.counters.people_limited_cycles > 0);
}

/// A person standing in the path whom the scans miss (the stop zone sees nothing): the robot,
/// driving at them, is down to the limit before its footprint is 0.3 m from them, and has not
/// slowed while they were far off.
#[test]
fn driving_at_a_standing_person_slows_to_the_limit_before_they_are_that_close() {
    let params = TrajTrackerParams::default();
    let s = &params.safety;
    let ahead_m = 3.5;
    let mut at = None;
    let tr = drive(&params, 250, |i, t, f| {
        let x0 = f.odom.expect("odometry").pose.x_m;
        let x = *at.get_or_insert(x0 + ahead_m);
        if i >= PERSON_FROM_CYCLE {
            let person = Person {
                id: 8,
                position_m: DVec2::new(x, 0.0),
                velocity_mps: DVec2::ZERO,
                radius_m: 0.3,
                reliability: 1.0,
            };
            f.people = Some((Time::from_secs_f64(t), vec![person]));
        }
    });
    let person_x = at.expect("person placed");
    let gap = |k: usize| person_x - tr.robots[k].pose.x_m - s.footprint.front_m - 0.3;
    let first_limited = tr
        .outputs
        .iter()
        .position(|o| o.debug.people_limit.is_some())
        .expect("the limit engages");
    assert!(
        gap(first_limited) > 0.6,
        "engaged only {:.2} m before the person",
        gap(first_limited)
    );
    for k in PERSON_FROM_CYCLE..first_limited {
        assert!(
            speed_of(&tr.outputs[k]) > 0.9,
            "cycle {k}: slowed while far"
        );
    }
    let near = (0..tr.robots.len())
        .find(|&k| gap(k) <= s.people_slow_distance_m)
        .expect("the robot reaches the person");
    assert!(
        // The plant follows the command with a short lag.
        tr.robots[near].speed_mps <= s.people_max_speed_mps + 0.02,
        "{:.2} m/s at {:.2} m",
        tr.robots[near].speed_mps,
        gap(near)
    );
}

#[test]
fn people_walking_away_stale_people_or_a_disabled_limit_leave_the_speed_alone() {
    let params = TrajTrackerParams::default();
    let cruise = |tr: &Trace| {
        tr.outputs
            .iter()
            .skip(PERSON_FROM_CYCLE)
            .all(|o| o.debug.people_limit.is_none() && speed_of(o) > 0.9)
    };
    // 1.3 m off and walking away: 0.65 m and more from the footprint.
    let away = drive(&params, 100, |i, t, f| {
        if i >= PERSON_FROM_CYCLE {
            f.people = Some(person_beside(f, Time::from_secs_f64(t), 1.3, -0.5));
        }
    });
    assert!(cruise(&away));

    // Close, but the limit switched off.
    let mut off = params.clone();
    off.safety.people_slow_distance_m = 0.0;
    let disabled = drive(&off, 100, |i, t, f| {
        if i >= PERSON_FROM_CYCLE {
            f.people = Some(person_beside(f, Time::from_secs_f64(t), 0.8, 0.2));
        }
    });
    assert!(cruise(&disabled));

    // Close, given once: it limits while fresh, then the speed comes back.
    let timeout = params.safety.people_timeout_s;
    let once = drive(&params, 150, |i, t, f| {
        if i == PERSON_FROM_CYCLE {
            f.people = Some(person_beside(f, Time::from_secs_f64(t), 0.8, 0.2));
        }
    });
    let dt = params.period_s();
    let stale_from = PERSON_FROM_CYCLE + (timeout / dt).ceil() as usize + 1;
    assert!(once.outputs[PERSON_FROM_CYCLE].debug.people_limit.is_some());
    assert!(
        once.outputs[stale_from..]
            .iter()
            .all(|o| o.debug.people_limit.is_none())
    );
    assert!(speed_of(once.outputs.last().expect("output")) > 0.9);
}

#[test]
fn non_finite_or_future_people_are_rejected_and_counted() {
    let params = TrajTrackerParams::default();
    let tr = drive(&params, 60, |i, t, f| {
        let now = Time::from_secs_f64(t);
        if i == 10 {
            let (stamp, mut people) = person_beside(f, now, 0.8, 0.2);
            people[0].velocity_mps.y = f64::NAN;
            f.people = Some((stamp, people));
        } else if i == 20 {
            let (_, people) = person_beside(f, now, 0.8, 0.2);
            f.people = Some((Time::from_secs_f64(t + 1.0), people));
        }
    });
    assert_eq!(tr.state.counters.rejected_people, 2);
    assert!(
        tr.outputs[10]
            .rejections
            .contains(&Rejection::PeopleNonFinite { index: 0 })
    );
    assert!(matches!(
        tr.outputs[20].rejections.as_slice(),
        [Rejection::FutureStamp { what: "people", .. }]
    ));
    assert!(tr.outputs.iter().all(|o| o.debug.people_limit.is_none()));
    assert!(tr.outputs.iter().all(|o| o.mode == Mode::Tracking));
}
