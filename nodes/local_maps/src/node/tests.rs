//! The node object without DDS: scan pairing, waiting for transforms, freshness, frames.

use super::*;
use crate::observation::GREY;
use swan_common::{DVec2, PolyPiece, TfTree};

fn t(s: f64) -> Time {
    Time::from_secs_f64(s)
}

/// A lidar looking along +x of its frame, every beam 3 m away.
fn scan(frame: &str, stamp: Time) -> Scan {
    let n = 181;
    Scan {
        stamp,
        frame_id: frame.into(),
        angle_min_rad: -std::f64::consts::FRAC_PI_2,
        angle_increment_rad: std::f64::consts::PI / (n - 1) as f64,
        time_increment_s: 0.0,
        scan_time_s: 0.1,
        range_min_m: 0.05,
        range_max_m: 25.0,
        ranges_m: vec![3.0; n],
        intensities: Vec::new(),
    }
}

/// Mounts on `/tf_static`, the robot at the origin of `odom` from 0 to `until_s`.
fn tf(until_s: f64) -> TfTree {
    let mut tf = TfTree::new(10.0, 0.05);
    tf.insert(
        "base_link",
        "laser_front",
        t(0.0),
        Pose2::new(0.5, 0.0, 0.0),
        true,
    )
    .expect("test input");
    tf.insert(
        "base_link",
        "laser_rear",
        t(0.0),
        Pose2::new(-0.1, 0.0, std::f64::consts::PI),
        true,
    )
    .expect("test input");
    tf.insert("map", "odom", t(0.0), Pose2::IDENTITY, true)
        .expect("test input");
    let mut s = 0.0;
    while s <= until_s + 1e-9 {
        tf.insert("odom", "base_link", t(s), Pose2::IDENTITY, false)
            .expect("test input");
        s += 0.02;
    }
    tf
}

fn person_at(x: f64, y: f64) -> Person {
    Person {
        id: 1,
        position_m: DVec2::new(x, y),
        velocity_mps: DVec2::ZERO,
        radius_m: 0.3,
        reliability: 1.0,
    }
}

#[test]
fn the_two_lidars_pair_into_one_update_once_their_transforms_are_there() {
    let mut n = LocalMapsNode::new(LocalMapsNodeParams::default());
    let early = tf(0.0);
    // The scans of t = 0.1 arrive before odometry for 0.1 does: they wait.
    n.on_scan(t(0.1), 0.1, 0, scan("laser_front", t(0.1)));
    n.on_scan(t(0.1), 0.1, 1, scan("laser_rear", t(0.11)));
    assert!(n.resolve(t(0.1), 0.1, &early).is_empty());
    assert!(n.has_pending());
    let out = n.resolve(t(0.12), 0.12, &tf(0.2));
    assert_eq!(out.len(), 1, "one update for the pair");
    assert_eq!(out[0].stamp, t(0.11), "stamped with the newest scan");
    assert!(!n.has_pending());
    // The front lidar saw a wall 3 m ahead of it: 3.5 m ahead of the robot.
    let c = &out[0].costmap;
    assert_eq!(c.frame_id, "odom");
    assert!(
        c.at(DVec2::new(3.5, 0.0)).is_some_and(|v| *v > 50),
        "wall marked"
    );
    assert!(
        c.at(DVec2::new(1.5, 0.0)).is_some_and(|v| *v == 0),
        "free before it"
    );
    assert_eq!(out[0].static_map.width, 50);
    assert_eq!(n.totals().updates, 1);
}

#[test]
fn stale_unknown_and_frameless_scans_are_refused() {
    let mut n = LocalMapsNode::new(LocalMapsNodeParams::default());
    n.on_scan(t(5.0), 5.0, 0, scan("laser_front", t(4.0)));
    n.on_scan(t(5.0), 5.0, 0, scan("", t(5.0)));
    n.on_scan(t(5.0), 5.0, 7, scan("laser_front", t(5.0)));
    assert!(!n.has_pending());
    assert_eq!(n.counters().get("scans_stale"), 1);
    assert_eq!(n.counters().get("scans_malformed"), 2);
}

#[test]
fn a_scan_without_transforms_is_dropped_after_the_wait_in_ros_or_wall_time() {
    let p = LocalMapsNodeParams::default();
    let wait = p.tf_wait_s;
    let mut n = LocalMapsNode::new(p);
    let no_robot = TfTree::new(10.0, 0.05);
    n.on_scan(t(1.0), 100.0, 0, scan("laser_front", t(1.0)));
    assert!(n.resolve(t(1.0 + wait * 0.5), 100.0, &no_robot).is_empty());
    assert!(n.has_pending(), "still within the wait");
    assert!(n.resolve(t(1.0 + wait * 1.5), 100.0, &no_robot).is_empty());
    assert!(!n.has_pending());
    assert_eq!(n.counters().get("scans_no_tf"), 1);
    // ROS time stands (a paused simulation): a second of wall time ends the wait too.
    n.on_scan(t(2.0), 100.0, 0, scan("laser_front", t(2.0)));
    assert!(n.resolve(t(2.0), 100.5, &no_robot).is_empty());
    assert!(n.has_pending());
    n.resolve(t(2.0), 101.1, &no_robot);
    assert!(!n.has_pending());
    assert_eq!(n.counters().get("scans_no_tf"), 2);
}

#[test]
fn a_silent_lidar_leaves_the_maps_to_the_other() {
    let mut n = LocalMapsNode::new(LocalMapsNodeParams::default());
    let tf = tf(2.0);
    let mut updates = 0;
    for k in 1..=10 {
        let s = 0.1 * k as f64;
        n.on_scan(t(s), s, 0, scan("laser_front", t(s)));
        updates += n.resolve(t(s), s, &tf).len();
    }
    assert!(updates >= 4, "{updates} updates from the front lidar alone");
    assert!(n.counters().get("updates_one_lidar") >= 4);
}

#[test]
fn people_are_drawn_while_fresh_and_moved_from_their_frame() {
    let mut n = LocalMapsNode::new(LocalMapsNodeParams::default());
    let tf = tf(1.0);
    let in_map = PeopleStamped {
        stamp: t(0.1),
        frame_id: "map".into(),
        people: vec![person_at(1.0, 1.0)],
    };
    n.on_people(t(0.1), &in_map, 2, &tf);
    assert_eq!(n.counters().get("people_malformed"), 2);
    let elsewhere = PeopleStamped {
        frame_id: "nowhere".into(),
        ..in_map.clone()
    };
    n.on_people(t(0.1), &elsewhere, 0, &tf);
    assert_eq!(n.counters().get("people_wrong_frame"), 1);
    n.on_scan(t(0.1), 0.1, 0, scan("laser_front", t(0.1)));
    n.on_scan(t(0.1), 0.1, 1, scan("laser_rear", t(0.1)));
    let out = n.resolve(t(0.1), 0.1, &tf);
    let drawn = |m: &GridMap<i8>| m.data.iter().filter(|v| **v == GREY).count();
    assert!(drawn(&out[0].people_map) > 0, "the person is in I_p");
    // Their message grows old: the maps show no people.
    n.on_scan(t(0.9), 0.9, 0, scan("laser_front", t(0.9)));
    n.on_scan(t(0.9), 0.9, 1, scan("laser_rear", t(0.9)));
    let out = n.resolve(t(0.9), 0.9, &tf);
    assert_eq!(drawn(&out[0].people_map), 0);
    assert_eq!(n.counters().get("people_stale"), 1);
}

#[test]
fn the_plan_is_drawn_only_from_the_maps_frame_and_garbage_erases_it() {
    let mut n = LocalMapsNode::new(LocalMapsNodeParams::default());
    let plan = PolyTrajectory {
        start_time: t(0.0),
        pieces: vec![PolyPiece {
            duration_s: 2.0,
            coeffs: [[0.0, 1.0, 0.0, 0.0, 0.0, 0.0], [0.0; 6]],
        }],
    };
    let tf = tf(1.0);
    let white = |n: &mut LocalMapsNode, s: f64| {
        n.on_scan(t(s), s, 0, scan("laser_front", t(s)));
        n.on_scan(t(s), s, 1, scan("laser_rear", t(s)));
        let out = n.resolve(t(s), s, &tf);
        out[0]
            .static_map
            .data
            .iter()
            .filter(|v| **v == crate::WHITE)
            .count()
    };
    n.on_trajectory(t(0.0), t(0.0), "map", plan.clone());
    assert_eq!(n.counters().get("trajectories_wrong_frame"), 1);
    assert_eq!(white(&mut n, 0.1), 0);
    n.on_trajectory(t(0.1), t(0.1), "odom", plan.clone());
    assert!(white(&mut n, 0.2) > 0, "the plan is in I_s");
    n.reject_trajectory(t(0.2), "bad coefficients");
    assert_eq!(white(&mut n, 0.3), 0);
    n.on_trajectory(t(0.3), t(0.3), "odom", plan);
    n.on_trajectory(
        t(0.35),
        t(0.35),
        "odom",
        PolyTrajectory {
            start_time: t(0.35),
            pieces: Vec::new(),
        },
    );
    assert_eq!(white(&mut n, 0.4), 0, "an empty plan means none");
}
