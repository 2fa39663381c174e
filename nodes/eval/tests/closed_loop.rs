//! The closed loop: deterministic for a seed, the step API's observation, typed refusals.

use std::sync::Arc;

use swan_common::PlannerWeights;
use swan_eval::closed_loop::{Action, Episode, LoopError, LoopParams};
use swan_eval::dwa::DwaWeights;
use swan_eval::protocol::scene_sim;

fn params(time_limit_s: f64) -> Arc<LoopParams> {
    let mut p = LoopParams::default();
    p.sim.episode.time_limit_s = time_limit_s;
    Arc::new(p)
}

/// Runs `periods` policy periods and returns everything observable.
fn trace(seed: u64, action: Action, periods: usize) -> (Vec<String>, String) {
    let p = params(60.0);
    let sim = Arc::new(scene_sim("test2_crowd", &p).expect("scene"));
    let mut ep = Episode::new(sim, p, seed, action).expect("episode");
    let mut log = Vec::new();
    for _ in 0..periods {
        let r = ep.step_policy_period(action).expect("period");
        let t = r.observation.maps.to_tensor();
        let sum: f64 = t.iter().map(|v| f64::from(*v)).sum();
        log.push(format!(
            "{:?} {:?} {} {:?} {:?}",
            r.observation.stamp,
            r.observation.kinematics,
            sum,
            r.events,
            ep.sim_state().robot.pose
        ));
        if r.done {
            break;
        }
    }
    (log, format!("{:?}", ep.metrics()))
}

#[test]
fn an_episode_is_deterministic_for_its_seed() {
    for action in [
        Action::Planner(PlannerWeights::uniform(1.0)),
        Action::Dwa(DwaWeights::default()),
    ] {
        let a = trace(3, action, 6);
        let b = trace(3, action, 6);
        assert_eq!(a, b, "{action:?}");
        let c = trace(4, action, 6);
        assert_ne!(a.0, c.0, "another seed gives another episode");
    }
}

#[test]
fn a_policy_period_is_one_second_and_the_robot_moves() {
    let p = params(60.0);
    let sim = Arc::new(scene_sim("test1_obstacles", &p).expect("scene"));
    let w = Action::Planner(PlannerWeights::uniform(1.0));
    let mut ep = Episode::new(sim, p, 1, w).expect("episode");
    let start = ep.sim_state().robot.pose.position();
    let mut last = None;
    for k in 1..=5 {
        let r = ep.step_policy_period(w).expect("period");
        assert!((r.observation.stamp.as_secs_f64() - k as f64).abs() < 1e-6);
        assert_eq!(r.observation.maps.to_tensor().len(), 2 * 50 * 50);
        last = Some(r);
    }
    let moved = (ep.sim_state().robot.pose.position() - start).length();
    assert!(moved > 1.0, "moved only {moved} m in 5 s");
    assert!(
        ep.stats().control_cycles >= 49,
        "{:?}",
        ep.stats().control_cycles
    );
    assert!(last.is_some_and(|r| r.observation.kinematics.speed_mps > 0.1));
}

#[test]
fn weights_over_time_are_recorded_and_wrong_actions_refused() {
    let p = params(60.0);
    let sim = Arc::new(scene_sim("test2_crowd", &p).expect("scene"));
    let w1 = Action::Planner(PlannerWeights::uniform(1.0));
    let w5 = Action::Planner(PlannerWeights::from_array([5.0, 1.0, 1.0, 1.0, 1.0]));
    let mut ep = Episode::new(sim, p, 1, w1).expect("episode");
    ep.step_policy_period(w1).expect("period");
    ep.step_policy_period(w5).expect("period");
    ep.step_policy_period(w5).expect("period");
    let a = &ep.stats().actions;
    assert_eq!(a.len(), 2, "{a:?}");
    assert!((a[1].0 - 1.0).abs() < 1e-6);
    assert!(matches!(
        ep.step_policy_period(Action::Dwa(DwaWeights::default())),
        Err(LoopError::WrongController { .. })
    ));
    assert!(matches!(
        ep.step_policy_period(Action::Planner(PlannerWeights::uniform(f64::NAN))),
        Err(LoopError::BadWeights(_))
    ));
}

#[test]
fn the_leg_tracker_mode_perceives_people_from_the_scans() {
    let p = Arc::new(LoopParams {
        perception: swan_eval::closed_loop::Perception::LegTracker,
        ..LoopParams::default()
    });
    let sim = Arc::new(scene_sim("test2_crowd", &p).expect("scene"));
    let w = Action::Planner(PlannerWeights::uniform(1.0));
    let mut ep = Episode::new(sim, p, 1, w).expect("episode");
    let mut seen = 0;
    for _ in 0..4 {
        ep.step_policy_period(w).expect("period");
        seen = seen.max(ep.people().len());
    }
    // 31 pedestrians in the scene; the tracker confirms some of those in view within 4 s.
    assert!(seen > 0, "no confirmed people");
    assert!(seen <= 31 + 5, "{seen} tracks");
}
