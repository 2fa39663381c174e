//! The node object without DDS: holds, fallbacks, timeouts and goal following.

use super::*;
use swan_common::{Person, TfTree};

fn t(s: f64) -> Time {
    Time::from_secs_f64(s)
}

fn odom(stamp: Time, x: f64, frame: &str) -> OdometryReading {
    OdometryReading {
        stamp,
        frame_id: frame.into(),
        child_frame_id: "base_link".into(),
        pose: Pose2::new(x, 0.0, 0.0),
        velocity_mps: DVec2::ZERO,
        yaw_rate_radps: 0.0,
    }
}

fn free_grid() -> GridMap<i8> {
    GridMap::new("odom", DVec2::new(-5.0, -5.0), 0.1, 200, 100, 0i8)
}

/// `map -> odom` shifted 1 m along x.
fn tf() -> TfTree {
    let mut tf = TfTree::new(10.0, 0.1);
    tf.insert("map", "odom", t(0.0), Pose2::new(1.0, 0.0, 0.0), true)
        .expect("test input");
    tf
}

fn no_people(stamp: Time) -> PeopleStamped {
    PeopleStamped {
        stamp,
        frame_id: "odom".into(),
        people: Vec::new(),
    }
}

/// A node with fresh odometry at x = 0, a free costmap and no people, at `now`.
fn fed(p: StPlannerNodeParams, now: Time) -> StPlannerNode {
    let mut n = StPlannerNode::new(p);
    feed(&mut n, now);
    n
}

fn feed(n: &mut StPlannerNode, now: Time) {
    let x = n.robot_pose().map_or(0.0, |p| p.x_m);
    n.on_odom(now, &odom(now, x, "odom"));
    n.on_costmap(now, free_grid());
    n.on_people(now, &no_people(now), 0, &tf());
}

fn end_of(traj: &PolyTrajectory) -> DVec2 {
    traj.eval_rel(traj.duration_s()).position_m
}

#[test]
fn plans_to_a_map_goal_and_holds_on_stale_odometry() {
    let p = StPlannerNodeParams {
        require_people: false,
        ..Default::default()
    };
    let mut n = StPlannerNode::new(p);
    n.on_odom(t(0.0), &odom(t(0.0), 0.0, "odom"));
    let mut nan = odom(t(0.0), f64::NAN, "odom");
    nan.pose.x_m = f64::NAN;
    n.on_odom(t(0.0), &nan);
    n.on_odom(t(0.0), &odom(t(0.0), 0.0, "map"));
    assert_eq!(n.counters().get("odom"), 2);
    n.on_costmap(t(0.0), free_grid());
    n.on_goal(t(0.0), "map", Pose2::new(9.0, 0.0, 0.0));
    let out = n.cycle(t(0.0), &tf());
    let traj = out.trajectory.expect("a trajectory");
    // The goal is at 9 m in `map`, which is 1 m ahead of `odom`: 8 m in the planning frame.
    assert!(
        (end_of(&traj) - DVec2::new(8.0, 0.0)).length() < 0.35,
        "ends at {:?}",
        end_of(&traj)
    );
    let status = out.status.expect("a status on a replan");
    assert!(status.success(), "{}", status.message);
    assert!(
        status.message.contains("default_weights"),
        "{}",
        status.message
    );
    assert_eq!(status.weights_origin, WeightsOrigin::Defaults);
    assert_eq!(status.hold, None);
    assert!(out.planned.is_some());
    // Odometry goes stale: a braking plan from the last odometry (at rest: a short hold), once.
    let out = n.cycle(t(1.0), &tf());
    let stop = out.trajectory.expect("a stop");
    assert!(stop.pieces.len() <= 1);
    let s = out.status.expect("a status on entering the hold");
    assert_eq!(s.hold, Some(Hold::NoOdom));
    assert!(s.message.contains("holding:odom"), "{}", s.message);
    assert!(out.planned.is_none());
    assert!(n.cycle(t(1.1), &tf()).trajectory.is_none());
    assert_eq!(n.counters().get("stale_odom"), 1);
}

#[test]
fn without_odometry_a_hold_stops_with_an_empty_trajectory_only_after_a_plan() {
    let mut n = StPlannerNode::new(StPlannerNodeParams::default());
    // Nothing was ever published: holding publishes nothing but a status.
    let out = n.cycle(t(0.0), &tf());
    assert!(out.trajectory.is_none());
    assert_eq!(out.status.expect("status").hold, Some(Hold::NoOdom));
    feed(&mut n, t(1.0));
    n.on_goal(t(1.0), "odom", Pose2::new(5.0, 0.0, 0.0));
    assert!(n.cycle(t(1.0), &tf()).trajectory.is_some());
    // The costmap goes stale first (1 s), odometry still fresh: a braking trajectory.
    n.on_odom(t(2.05), &odom(t(2.05), 0.0, "odom"));
    n.on_people(t(2.05), &no_people(t(2.05)), 0, &tf());
    let out = n.cycle(t(2.1), &tf());
    assert_eq!(out.status.expect("status").hold, Some(Hold::NoCostmap));
    assert!(!out.trajectory.expect("brake").pieces.is_empty());
}

#[test]
fn stale_people_hold_the_robot_only_when_required() {
    let mut n = fed(StPlannerNodeParams::default(), t(0.0));
    n.on_goal(t(0.0), "odom", Pose2::new(5.0, 0.0, 0.0));
    assert!(n.cycle(t(0.0), &tf()).trajectory.is_some());
    n.on_odom(t(0.6), &odom(t(0.6), 0.0, "odom"));
    n.on_costmap(t(0.6), free_grid());
    let out = n.cycle(t(0.6), &tf());
    assert_eq!(out.status.expect("status").hold, Some(Hold::NoPeople));
    let mut relaxed = fed(
        StPlannerNodeParams {
            require_people: false,
            ..Default::default()
        },
        t(0.0),
    );
    relaxed.on_goal(t(0.0), "odom", Pose2::new(5.0, 0.0, 0.0));
    relaxed.cycle(t(0.0), &tf());
    relaxed.on_odom(t(0.6), &odom(t(0.6), 0.0, "odom"));
    relaxed.on_costmap(t(0.6), free_grid());
    assert!(relaxed.cycle(t(0.6), &tf()).planned.is_some(), "plans on");
}

#[test]
fn weights_replan_at_once_fall_back_after_the_timeout_and_on_the_policys_word() {
    let mut n = fed(StPlannerNodeParams::default(), t(0.0));
    n.on_goal(t(0.0), "odom", Pose2::new(5.0, 0.0, 0.0));
    n.cycle(t(0.0), &tf());
    let w = PlannerWeights {
        w_time: 4.0,
        ..PlannerWeights::default()
    };
    assert!(n.on_weights(t(0.05), t(0.05), &WeightsCommand::Policy(w)));
    assert!(
        !n.on_weights(
            t(0.06),
            t(0.06),
            &WeightsCommand::Policy(PlannerWeights::default())
        ),
        "the defaults are in force: no change"
    );
    assert!(n.on_weights(t(0.07), t(0.07), &WeightsCommand::Policy(w)));
    let out = n.cycle(t(0.1), &tf());
    let s = out.status.expect("a replan on new weights");
    assert_eq!(
        s.planner.replan_reason,
        Some(crate::ReplanReason::NewWeights)
    );
    assert_eq!(s.planner.weights, w);
    assert!(matches!(s.weights_origin, WeightsOrigin::Policy { .. }));
    assert!(s.message.contains("weights=policy"), "{}", s.message);
    // Two seconds without weights: the defaults, and a replan on them.
    feed(&mut n, t(2.1));
    let out = n.cycle(t(2.1), &tf());
    let s = out.status.expect("a replan on the fallback");
    assert!(
        matches!(s.weights_origin, WeightsOrigin::Timeout { .. }),
        "{s:?}"
    );
    assert_eq!(s.planner.weights, PlannerWeights::default());
    // The policy back, then saying it cannot speak: the defaults at once, with its reason.
    n.on_weights(t(2.2), t(2.2), &WeightsCommand::Policy(w));
    feed(&mut n, t(2.3));
    assert_eq!(n.cycle(t(2.3), &tf()).planned.expect("ran").weights, w);
    let fb = WeightsCommand::Fallback {
        reason: "no observation maps received yet".into(),
    };
    assert!(n.on_weights(t(2.4), t(2.4), &fb));
    assert_eq!(n.weights_in_force(), PlannerWeights::default());
    feed(&mut n, t(2.5));
    let s = n.cycle(t(2.5), &tf()).status.expect("replan");
    assert!(
        s.message
            .contains("policy_fallback:no_observation_maps_received_yet"),
        "{}",
        s.message
    );
    // Invalid weights are counted and change nothing.
    let bad = WeightsCommand::Policy(PlannerWeights {
        w_dynamic: f64::NAN,
        ..w
    });
    assert!(!n.on_weights(t(2.6), t(2.6), &bad));
    assert_eq!(n.counters().get("weights"), 1);
}

#[test]
fn a_path_is_followed_with_a_lookahead_and_an_empty_one_cancels() {
    let mut n = fed(StPlannerNodeParams::default(), t(0.0));
    let path: Vec<DVec2> = (0..=40).map(|i| DVec2::new(i as f64 * 0.5, 0.0)).collect();
    n.on_plan(t(0.0), "odom", path);
    let traj = n.cycle(t(0.0), &tf()).trajectory.expect("plan");
    // The local goal is 7 m along the path, passed at v_th (not a stop).
    let end = end_of(&traj);
    assert!((end - DVec2::new(7.0, 0.0)).length() < 0.35, "{end:?}");
    assert!(traj.eval_rel(traj.duration_s()).velocity_mps.x > 0.5);
    // NaN points or no frame: refused, the path kept.
    n.on_plan(t(0.1), "odom", vec![DVec2::new(f64::NAN, 0.0)]);
    n.on_plan(t(0.1), "", vec![DVec2::ZERO, DVec2::X]);
    assert_eq!(n.counters().get("plan"), 2);
    feed(&mut n, t(0.1));
    assert_eq!(n.cycle(t(0.1), &tf()).status.map(|s| s.hold), None);
    // An empty path cancels: the robot stops, once.
    n.on_plan(t(0.2), "odom", Vec::new());
    feed(&mut n, t(0.2));
    let out = n.cycle(t(0.2), &tf());
    assert_eq!(out.status.expect("status").hold, Some(Hold::Cancelled));
    assert!(out.trajectory.is_some(), "a stop");
    feed(&mut n, t(0.3));
    let out = n.cycle(t(0.3), &tf());
    assert!(
        out.trajectory.is_none() && out.planned.is_some(),
        "no goal: nothing to do"
    );
}

#[test]
fn a_new_goal_that_cannot_be_placed_holds_and_an_old_one_stands_in() {
    let mut n = fed(StPlannerNodeParams::default(), t(0.0));
    n.on_goal(t(0.0), "elsewhere", Pose2::new(3.0, 0.0, 0.0));
    let out = n.cycle(t(0.0), &tf());
    assert_eq!(
        out.status.expect("status").hold,
        Some(Hold::GoalUnavailable)
    );
    assert_eq!(n.counters().get("goal_tf"), 1);
    n.on_goal(t(0.1), "odom", Pose2::new(3.0, 0.0, 0.0));
    feed(&mut n, t(0.1));
    assert!(n.cycle(t(0.1), &tf()).trajectory.is_some());
    n.on_goal(t(0.2), "", Pose2::new(3.0, 0.0, 0.0));
    assert_eq!(n.counters().get("goal"), 1);
}

#[test]
fn people_in_another_frame_are_moved_and_a_wild_stamp_is_replaced() {
    let mut n = fed(StPlannerNodeParams::default(), t(0.0));
    let person = Person {
        id: 1,
        position_m: DVec2::new(4.0, 0.0),
        velocity_mps: DVec2::ZERO,
        radius_m: 0.3,
        reliability: 1.0,
    };
    let in_map = PeopleStamped {
        stamp: t(0.0),
        frame_id: "map".into(),
        people: vec![person.clone()],
    };
    n.on_people(t(0.0), &in_map, 1, &tf());
    assert_eq!(n.counters().get("person"), 1);
    let (people, _, _) = n.people.as_ref().expect("held");
    assert!((people[0].position_m - DVec2::new(3.0, 0.0)).length() < 1e-12);
    let unknown = PeopleStamped {
        frame_id: "nowhere".into(),
        ..in_map.clone()
    };
    n.on_people(t(0.0), &unknown, 0, &tf());
    assert_eq!(n.counters().get("people"), 1);
    let old = PeopleStamped {
        stamp: t(-100.0),
        frame_id: "odom".into(),
        people: vec![person],
    };
    n.on_people(t(0.0), &old, 0, &tf());
    assert_eq!(n.people.as_ref().expect("held").1, t(0.0));
    assert_eq!(n.counters().get("people_stamp"), 1);
}

#[test]
fn status_goes_out_on_replans_and_every_period_and_time_jumps_reset() {
    let mut n = fed(StPlannerNodeParams::default(), t(0.0));
    n.on_goal(t(0.0), "odom", Pose2::new(5.0, 0.0, 0.0));
    assert!(n.cycle(t(0.0), &tf()).status.is_some());
    let mut statuses = 0;
    for k in 1..=10 {
        let now = t(0.1 * k as f64);
        feed(&mut n, now);
        let out = n.cycle(now, &tf());
        if out.status.is_some() {
            statuses += 1;
        }
    }
    assert!(
        (1..=3).contains(&statuses),
        "{statuses} statuses in 1 s: the periodic one and replans"
    );
    n.on_time_jump(t(0.0));
    let out = n.cycle(t(0.0), &tf());
    assert_eq!(out.status.expect("hold").hold, Some(Hold::NoOdom));
}

#[test]
fn the_path_to_rviz_is_sampled_along_the_trajectory() {
    let mut n = fed(StPlannerNodeParams::default(), t(0.0));
    n.on_goal(t(0.0), "odom", Pose2::new(3.0, 0.0, 0.0));
    let traj = n.cycle(t(0.0), &tf()).trajectory.expect("plan");
    let poses = sample_poses(&traj, 0.1, 0.0);
    assert!(poses.len() >= 2);
    assert_eq!(poses[0].0, traj.start_time);
    let last = poses.last().expect("poses").1;
    assert!((last.position() - end_of(&traj)).length() < 1e-9);
}
