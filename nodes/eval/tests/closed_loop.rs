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

/// One person walking forward through the robot's footprint from just behind its centre
/// (the scene `tests/rl.rs` uses for its slow contact).
const PERSON_IN_THE_ROBOT: &str = include_str!("scenes/person_in_the_robot.yaml");

/// The robot starting at rest with that person in it: the contact log must hold every contact
/// the simulator reported, in order, with the samples the metrics counted, and the first
/// one's geometry.
#[test]
fn every_contact_is_logged_with_its_samples_and_geometry() {
    use swan_sim::sim::{ContactWith, Event, Sim};
    let world = swan_sim::world::World::from_yaml(
        PERSON_IN_THE_ROBOT,
        std::path::Path::new("person_in_the_robot.yaml"),
    )
    .expect("scene");
    // One physics tick per period: the state after a period is the one the record was made in.
    let mut p = LoopParams::default();
    p.sim.episode.time_limit_s = 20.0;
    p.policy_period_s = 1.0 / p.sim.physics_hz;
    let p = Arc::new(p);
    let sim = Arc::new(Sim::new(p.sim.clone(), world).expect("sim"));
    let w = Action::Planner(PlannerWeights::uniform(1.0));
    let mut ep = Episode::new(sim, p, 0, w).expect("episode");
    let mut starts = Vec::new();
    let mut first_seen = None;
    for _ in 0..400 {
        let r = ep.step_policy_period(w).expect("period");
        for e in &r.events {
            if let Event::ContactStart { stamp, with, .. } = e {
                starts.push((stamp.as_secs_f64(), *with));
                if let (None, ContactWith::Person(id)) = (&first_seen, with) {
                    let s = ep.sim_state();
                    let q = s.crowd.people.iter().find(|q| q.id == *id).expect("person");
                    let local = s.robot.pose.inverse_transform_point(q.position_m);
                    let u = (q.position_m - s.robot.pose.position()).normalize();
                    first_seen = Some((
                        local.y.atan2(local.x).to_degrees(),
                        q.velocity_mps.length(),
                        -q.velocity_mps.dot(u),
                        s.robot.speed_mps * s.robot.pose.heading().dot(u),
                    ));
                }
            }
        }
        if r.done {
            break;
        }
    }
    let log = &ep.stats().contacts;
    let logged: Vec<(f64, ContactWith)> = log.iter().map(|c| (c.start_s, c.with)).collect();
    assert_eq!(logged, starts, "one record per contact start, in order");
    assert!(!log.is_empty(), "the person starts inside the robot");
    let first = &log[0];
    assert!(matches!(first.with, ContactWith::Person(_)), "{first:?}");
    assert!(
        first.start_s < 0.1 && first.speed_at_start_mps < 0.1,
        "{first:?}"
    );
    let geo = first.person.expect("a person contact has its geometry");
    let (bearing, speed, person_closing, robot_closing) = first_seen.expect("first contact");
    assert!(
        (geo.bearing_deg - bearing).abs() < 1e-9,
        "{geo:?} vs {bearing}"
    );
    assert!(
        (geo.person_speed_mps - speed).abs() < 1e-12 && speed > 0.1,
        "{geo:?}"
    );
    assert!(
        (geo.person_closing_mps - person_closing).abs() < 1e-12,
        "{geo:?}"
    );
    assert!(
        (geo.robot_closing_mps - robot_closing).abs() < 1e-12,
        "{geo:?}"
    );
    assert!(
        geo.robot_closing_mps.abs() < 0.1,
        "the robot starts at rest: {geo:?}"
    );
    for c in log {
        assert!(c.samples >= 1 && c.active_samples <= c.samples, "{c:?}");
        assert!(c.end_s >= c.start_s, "{c:?}");
    }
    // Where no two contacts overlap, their samples are exactly the metrics' counts.
    let overlap = log.windows(2).any(|w| w[1].start_s <= w[0].end_s);
    let m = ep.metrics();
    let samples: u64 = log.iter().map(|c| c.samples).sum();
    let active: u64 = log.iter().map(|c| c.active_samples).sum();
    assert!(samples > 0, "{log:?}");
    if overlap {
        assert!(samples >= m.contact_samples && active >= m.active_collisions);
    } else {
        assert_eq!((samples, active), (m.contact_samples, m.active_collisions));
    }
    println!(
        "{} contacts, {samples} samples, {active} active: {log:?}",
        log.len()
    );
}
