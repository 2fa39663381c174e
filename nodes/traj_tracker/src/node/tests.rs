//! The node object without DDS: trajectories, odometry, the lidars' coverage, people.

use super::*;
use swan_common::{PolyPiece, TfTree};

fn t(s: f64) -> Time {
    Time::from_secs_f64(s)
}

/// The robot's two 270-degree lidars, at opposite corners (params/robot.yaml).
fn tf() -> TfTree {
    let mut tf = TfTree::new(10.0, 0.1);
    let q = std::f64::consts::FRAC_PI_4;
    tf.insert(
        "base_link",
        "laser_front",
        t(0.0),
        Pose2::new(0.8, 0.3, q),
        true,
    )
    .expect("test input");
    tf.insert(
        "base_link",
        "laser_rear",
        t(0.0),
        Pose2::new(-0.15, -0.3, -3.0 * q),
        true,
    )
    .expect("test input");
    tf
}

/// A scan of `frame` seeing nothing within 20 m.
fn scan(frame: &str, stamp: Time) -> Scan {
    let n = 541;
    let fov = 1.5 * std::f64::consts::PI;
    Scan {
        stamp,
        frame_id: frame.into(),
        angle_min_rad: -fov / 2.0,
        angle_increment_rad: fov / (n - 1) as f64,
        time_increment_s: 0.0,
        scan_time_s: 0.1,
        range_min_m: 0.05,
        range_max_m: 25.0,
        ranges_m: vec![20.0; n],
        intensities: Vec::new(),
    }
}

fn odom(stamp: Time, x: f64, speed: f64) -> OdometryReading {
    OdometryReading {
        stamp,
        frame_id: "odom".into(),
        child_frame_id: "base_link".into(),
        pose: Pose2::new(x, 0.0, 0.0),
        velocity_mps: DVec2::new(speed, 0.0),
        yaw_rate_radps: 0.0,
    }
}

/// Straight ahead along x at 0.5 m/s for 10 s from `start`.
fn straight(start: Time) -> PolyTrajectory {
    PolyTrajectory {
        start_time: start,
        pieces: vec![PolyPiece {
            duration_s: 10.0,
            coeffs: [[0.0, 0.5, 0.0, 0.0, 0.0, 0.0], [0.0; 6]],
        }],
    }
}

/// Runs cycles at 50 Hz from `from_s` for `secs`, both lidars and odometry (the robot where
/// its command took it) fed at their rates; returns the last cycle.
fn drive(n: &mut TrajTrackerNode, from_s: f64, secs: f64, lidars: [bool; 2]) -> TrackerCycle {
    let tf = tf();
    let (mut x, mut v) = (0.0, 0.0);
    let mut last = None;
    let steps = (secs * 50.0).round() as usize;
    for k in 0..steps {
        let now = t(from_s + k as f64 * 0.02);
        n.on_odom(now, &odom(now, x, v));
        if k % 5 == 0 {
            for (i, frame) in ["laser_front", "laser_rear"].iter().enumerate() {
                if lidars[i] {
                    n.on_scan(now, i, &scan(frame, now), &tf);
                }
            }
        }
        let c = n.cycle(now);
        v = c.output.cmd_vel.linear_x_mps;
        x += v * 0.02;
        last = Some(c);
    }
    last.expect("at least one cycle")
}

#[test]
fn follows_a_trajectory_and_stops_on_an_empty_one() {
    let mut n = TrajTrackerNode::new(TrajTrackerNodeParams::default());
    n.on_trajectory(t(0.0), "odom", straight(t(0.0)));
    let c = drive(&mut n, 0.0, 2.0, [true, true]);
    assert_eq!(
        c.output.mode,
        Mode::Tracking,
        "{:?}",
        c.output.interventions
    );
    assert!(
        c.output.cmd_vel.linear_x_mps > 0.3,
        "{:?}",
        c.output.cmd_vel
    );
    assert!(c.reference.is_some());
    n.on_trajectory(
        t(2.0),
        "odom",
        PolyTrajectory {
            start_time: t(2.0),
            pieces: Vec::new(),
        },
    );
    let c = drive(&mut n, 2.0, 1.0, [true, true]);
    assert_eq!(c.output.mode, Mode::Idle);
    assert!(c.output.cmd_vel.linear_x_mps.abs() < 1e-6, "stopped");
    assert_eq!(n.counters().get("stop_requests"), 1);
}

#[test]
fn a_trajectory_in_another_frame_is_refused() {
    let mut n = TrajTrackerNode::new(TrajTrackerNodeParams::default());
    n.on_trajectory(t(0.0), "map", straight(t(0.0)));
    let c = drive(&mut n, 0.0, 0.5, [true, true]);
    assert_eq!(c.output.mode, Mode::Idle);
    assert_eq!(n.counters().get("trajectories_wrong_frame"), 1);
}

#[test]
fn bad_odometry_brakes_the_cycle_it_arrives_in() {
    let mut n = TrajTrackerNode::new(TrajTrackerNodeParams::default());
    n.on_trajectory(t(0.0), "odom", straight(t(0.0)));
    drive(&mut n, 0.0, 1.0, [true, true]);
    let now = t(1.0);
    n.on_odom(now, &odom(now, 0.5, 0.5));
    n.reject_odom(now, Time::ZERO, "NaN in twist");
    let c = n.cycle(now);
    assert!(
        c.output
            .interventions
            .contains(&Intervention::OdometryInvalid),
        "{:?}",
        c.output.interventions
    );
    assert_eq!(n.counters().get("odom_malformed"), 1);
    // A good reading after a bad one in the same cycle wins.
    let now = t(1.02);
    n.reject_odom(now, now, "NaN in twist");
    n.on_odom(now, &odom(now, 0.5, 0.5));
    let c = n.cycle(now);
    assert!(
        !c.output
            .interventions
            .contains(&Intervention::OdometryInvalid)
    );
    // Odometry of other frames brakes too.
    let now = t(1.04);
    let mut wrong = odom(now, 0.5, 0.5);
    wrong.child_frame_id = "laser_front".into();
    n.on_odom(now, &wrong);
    assert!(
        n.cycle(now)
            .output
            .interventions
            .contains(&Intervention::OdometryInvalid)
    );
    assert_eq!(n.counters().get("odom_wrong_frame"), 1);
}

#[test]
fn a_rear_lidar_alone_does_not_cover_the_way_ahead() {
    let mut n = TrajTrackerNode::new(TrajTrackerNodeParams::default());
    n.on_trajectory(t(0.0), "odom", straight(t(0.0)));
    let c = drive(&mut n, 0.0, 2.0, [false, true]);
    assert!(n.counters().get("uncovered_cycles") > 0);
    assert!(
        c.output
            .interventions
            .iter()
            .any(|i| matches!(i, Intervention::ObstaclesStale { .. })),
        "{:?}",
        c.output.interventions
    );
    assert!(c.output.cmd_vel.linear_x_mps.abs() < 0.05, "held");
    // The front lidar alone covers the way ahead.
    let mut n = TrajTrackerNode::new(TrajTrackerNodeParams::default());
    n.on_trajectory(t(0.0), "odom", straight(t(0.0)));
    let c = drive(&mut n, 0.0, 2.0, [true, false]);
    assert_eq!(n.counters().get("uncovered_cycles"), 0);
    assert!(c.output.cmd_vel.linear_x_mps > 0.3);
}

#[test]
fn scans_of_unknown_lidars_or_frames_are_counted() {
    let mut n = TrajTrackerNode::new(TrajTrackerNodeParams::default());
    n.on_scan(t(0.0), 0, &scan("laser_top", t(0.0)), &tf());
    n.on_scan(t(0.0), 5, &scan("laser_front", t(0.0)), &tf());
    assert_eq!(n.counters().get("scans_without_transform"), 1);
    assert_eq!(n.counters().get("scans_malformed"), 1);
}

#[test]
fn people_of_another_frame_are_refused_and_a_wild_stamp_counts_from_arrival() {
    let mut n = TrajTrackerNode::new(TrajTrackerNodeParams::default());
    let person = Person {
        id: 3,
        position_m: DVec2::new(1.5, 0.0),
        velocity_mps: DVec2::ZERO,
        radius_m: 0.3,
        reliability: 1.0,
    };
    let msg = PeopleStamped {
        stamp: t(-50.0),
        frame_id: "odom".into(),
        people: vec![person],
    };
    n.on_people(t(0.0), &msg, 1);
    assert_eq!(n.counters().get("people_restamped"), 1);
    assert_eq!(n.counters().get("people_dropped"), 1);
    assert_eq!(n.people.as_ref().map(|p| p.0), Some(t(0.0)));
    let elsewhere = PeopleStamped {
        frame_id: "map".into(),
        ..msg
    };
    n.on_people(t(0.0), &elsewhere, 0);
    assert_eq!(n.counters().get("people_wrong_frame"), 1);
}

#[test]
fn a_person_just_ahead_limits_the_speed() {
    let mut n = TrajTrackerNode::new(TrajTrackerNodeParams::default());
    let fast = PolyTrajectory {
        start_time: t(0.0),
        pieces: vec![PolyPiece {
            duration_s: 10.0,
            coeffs: [[0.0, 1.0, 0.0, 0.0, 0.0, 0.0], [0.0; 6]],
        }],
    };
    n.on_trajectory(t(0.0), "odom", fast);
    drive(&mut n, 0.0, 1.0, [true, true]);
    // A person stepping in beside the nose.
    let c = {
        let now = t(1.0);
        let beside = PeopleStamped {
            stamp: now,
            frame_id: "odom".into(),
            people: vec![Person {
                id: 9,
                position_m: DVec2::new(2.3, 0.7),
                velocity_mps: DVec2::new(0.0, -1.0),
                radius_m: 0.3,
                reliability: 1.0,
            }],
        };
        n.on_people(now, &beside, 0);
        n.on_odom(now, &odom(now, 1.0, 1.0));
        n.cycle(now)
    };
    let limit = c.output.debug.people_limit.expect("the people limit holds");
    assert_eq!(limit.person_id, 9);
}
