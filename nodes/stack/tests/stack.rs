//! The stack in one process: deterministic for a seed, periods of the policy's length, the
//! weights' way to the planner, perception and navigation modes, the contact log, refusals.

use std::sync::Arc;

use swan_common::PlannerWeights;
use swan_sim::sim::{ContactWith, Event, Sim};
use swan_sim::world::World;
use swan_st_planner::node::WeightsOrigin;
use swan_stack::dwa::DwaWeights;
use swan_stack::params::find_params_dir;
use swan_stack::{
    Action, Controller, Navigation, Perception, Stack, StackConfig, StackError, StackParams,
    Weights,
};

/// The repository's params as the stack runs them in simulation, with a time limit.
fn params(time_limit_s: f64) -> StackParams {
    let dir = find_params_dir(None).expect("the repository's params/");
    let mut p = StackParams::load_sim(&dir, &[]).expect("the shipped params load");
    p.headless_sim.sim.episode.time_limit_s = time_limit_s;
    p
}

fn sim(p: &StackParams, scene: &str) -> Arc<Sim> {
    let world = swan_sim::scenes::builtin(scene)
        .expect("built in")
        .expect("valid");
    Arc::new(Sim::new(p.headless_sim.sim.clone(), world).expect("sim"))
}

fn stack(p: StackParams, scene: &str, seed: u64, config: StackConfig) -> Stack {
    let s = sim(&p, scene);
    let prior = (config.navigation == Navigation::Route).then(|| {
        let dir = find_params_dir(None).expect("params");
        swan_stack::prior::prior_map(Some(&dir), scene, s.world(), "map").expect("prior map")
    });
    Stack::new(Arc::new(p), s, seed, config, prior).expect("stack")
}

fn external(controller: Controller) -> StackConfig {
    StackConfig::new(controller, Weights::External)
}

/// `periods` policy periods under `action`: everything observable, and the metrics.
fn trace(seed: u64, action: Action, periods: usize) -> (Vec<String>, String) {
    let mut st = stack(
        params(60.0),
        "test2_crowd",
        seed,
        external(action.controller()),
    );
    let mut log = Vec::new();
    for _ in 0..periods {
        let r = st.run_period(Some(action)).expect("period");
        let sum: f64 = r.observation.maps.iter().map(|v| f64::from(*v)).sum();
        log.push(format!(
            "{:?} {:?} {} {:?} {:?}",
            r.observation.stamp,
            r.observation.state,
            sum,
            r.events,
            st.sim_state().robot.pose
        ));
        if r.done {
            break;
        }
    }
    (log, format!("{:?}", st.metrics()))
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
fn a_period_is_the_policys_and_the_robot_moves() {
    let w = Action::Planner(PlannerWeights::uniform(1.0));
    let mut st = stack(
        params(60.0),
        "test1_obstacles",
        1,
        external(Controller::Planner),
    );
    // Before the first scan the policy sees no maps: zeros, and why.
    let first = st.observation();
    assert!(first.missing.is_some() && first.maps.iter().all(|v| *v == 0.0));
    let start = st.sim_state().robot.pose.position();
    let mut last = None;
    for k in 1..=5 {
        let r = st.run_period(Some(w)).expect("period");
        assert!((r.observation.stamp.as_secs_f64() - k as f64).abs() < 1e-6);
        assert_eq!(r.observation.maps.len(), 2 * 50 * 50);
        assert_eq!(r.observation.missing, None, "the node's own observation");
        last = Some(r);
    }
    let moved = (st.sim_state().robot.pose.position() - start).length();
    assert!(moved > 1.0, "moved only {moved} m in 5 s");
    // The planner at its 10 Hz (and on new weights), not held once maps and people came.
    let s = st.stats();
    assert!(s.control_cycles >= 45, "{s:?}");
    assert!(s.holds <= 3, "{} holds", s.holds);
    // The state's first component is the forward speed.
    assert!(last.is_some_and(|r| r.observation.state[0] > 0.1));
}

#[test]
fn weights_reach_the_planner_with_their_source_and_wrong_ones_are_refused() {
    let w1 = Action::Planner(PlannerWeights::uniform(1.0));
    let w5 = Action::Planner(PlannerWeights::from_array([5.0, 1.0, 1.0, 1.0, 1.0]));
    let mut st = stack(
        params(60.0),
        "test2_crowd",
        1,
        external(Controller::Planner),
    );
    st.run_period(Some(w1)).expect("period");
    st.run_period(Some(w5)).expect("period");
    st.run_period(Some(w5)).expect("period");
    let a = &st.stats().actions;
    assert_eq!(a.len(), 2, "{a:?}");
    assert!((a[1].0 - 1.0).abs() < 1e-6, "{a:?}");
    assert_eq!(a[1].1, vec![5.0, 1.0, 1.0, 1.0, 1.0]);
    let planner = st.planner().expect("the planner drives");
    assert!(matches!(
        planner.weights_origin(),
        WeightsOrigin::Policy { .. }
    ));
    // A period without an action: the policy cannot speak, the planner's defaults.
    st.run_period(None).expect("period");
    assert!(matches!(
        st.planner().expect("planner").weights_origin(),
        WeightsOrigin::PolicyFallback { .. }
    ));
    assert_eq!(st.stats().policy_silences, 1);
    assert!(matches!(
        st.run_period(Some(Action::Dwa(DwaWeights::default()))),
        Err(StackError::WrongController { .. })
    ));
    assert!(matches!(
        st.run_period(Some(Action::Planner(PlannerWeights::uniform(f64::NAN)))),
        Err(StackError::BadWeights(_))
    ));
    assert!(matches!(st.run_to_end(), Err(StackError::MissingAction)));
}

#[test]
fn fixed_weights_are_published_every_period_as_fixed() {
    let w = PlannerWeights::from_array([1.0, 5.0, 1.0, 1.0, 1.0]);
    let mut st = stack(
        params(3.0),
        "test2_crowd",
        2,
        StackConfig::new(Controller::Planner, Weights::Fixed(Action::Planner(w))),
    );
    st.run_to_end().expect("runs");
    let planner = st.planner().expect("planner");
    assert!(matches!(
        planner.weights_origin(),
        WeightsOrigin::Fixed { .. }
    ));
    assert_eq!(planner.weights_in_force(), w);
    assert!(st.done());
    assert!(matches!(
        Stack::new(
            Arc::new(params(3.0)),
            sim(&params(3.0), "test2_crowd"),
            2,
            StackConfig::new(Controller::Dwa, Weights::Fixed(Action::Planner(w))),
            None
        ),
        Err(StackError::WrongController { .. })
    ));
}

#[test]
fn the_leg_tracker_mode_perceives_people_from_the_scans() {
    let w = Action::Planner(PlannerWeights::uniform(1.0));
    let mut config = external(Controller::Planner);
    config.perception = Perception::LegTracker;
    let mut st = stack(params(60.0), "test2_crowd", 1, config);
    let mut seen = 0;
    for _ in 0..4 {
        st.run_period(Some(w)).expect("period");
        seen = seen.max(st.people().len());
    }
    // 31 pedestrians in the scene; the tracker confirms some of those in view within 4 s.
    assert!(seen > 0, "no confirmed people");
    assert!(seen <= 31 + 5, "{seen} tracks");
}

#[test]
fn route_navigation_follows_the_prior_map_through_the_door() {
    let mut config = StackConfig::new(Controller::Planner, Weights::Defaults);
    config.navigation = Navigation::Route;
    let mut st = stack(params(60.0), "test3_indoor", 1, config);
    st.run_to_end().expect("runs");
    assert!(st.metrics().complete, "{:?}", st.metrics());
    assert!(
        matches!(
            Stack::new(
                Arc::new(params(3.0)),
                sim(&params(3.0), "test3_indoor"),
                1,
                {
                    let mut c = StackConfig::new(Controller::Planner, Weights::Defaults);
                    c.navigation = Navigation::Route;
                    c
                },
                None
            ),
            Err(StackError::NoPriorMap)
        ),
        "route navigation without a map"
    );
}

/// One person walking forward through the robot's footprint from just behind its centre.
const PERSON_IN_THE_ROBOT: &str = include_str!("scenes/person_in_the_robot.yaml");

/// The robot starting at rest with that person in it: the contact log must hold every contact
/// the simulator reported, in order, with the samples the metrics counted, and the first
/// one's geometry.
#[test]
fn every_contact_is_logged_with_its_samples_and_geometry() {
    let world = World::from_yaml(
        PERSON_IN_THE_ROBOT,
        std::path::Path::new("person_in_the_robot.yaml"),
    )
    .expect("scene");
    // One physics tick per policy period: the state after a period is the one the record was
    // made in.
    let mut p = params(20.0);
    p.weight_policy.period_s = 1.0 / p.headless_sim.sim.physics_hz;
    let s = Arc::new(Sim::new(p.headless_sim.sim.clone(), world).expect("sim"));
    let w = Action::Planner(PlannerWeights::uniform(1.0));
    let mut st = Stack::new(Arc::new(p), s, 0, external(Controller::Planner), None).expect("stack");
    let mut starts = Vec::new();
    let mut first_seen = None;
    for _ in 0..400 {
        let r = st.run_period(Some(w)).expect("period");
        for e in &r.events {
            if let Event::ContactStart { stamp, with, .. } = e {
                starts.push((stamp.as_secs_f64(), *with));
                if let (None, ContactWith::Person(id)) = (&first_seen, with) {
                    let s = st.sim_state();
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
    let log = &st.stats().contacts;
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
    let m = st.metrics();
    let samples: u64 = log.iter().map(|c| c.samples).sum();
    let active: u64 = log.iter().map(|c| c.active_samples).sum();
    assert!(samples > 0, "{log:?}");
    if overlap {
        assert!(samples >= m.contact_samples && active >= m.active_collisions);
    } else {
        assert_eq!((samples, active), (m.contact_samples, m.active_collisions));
    }
}

#[test]
fn the_shipped_params_describe_one_robot() {
    let dir = find_params_dir(None).expect("params");
    // The simulation's files, and the real robot's (params/robot.yaml over each node's file).
    let sim = StackParams::load(&StackParams::sim_files(&dir, &[])).expect("sim params");
    assert_eq!(swan_stack::robot::check(&sim), Vec::<String>::new());
    let mut robot_files: Vec<_> = swan_stack::params::NODES
        .iter()
        .map(|n| dir.join(format!("{n}.yaml")))
        .collect();
    robot_files.push(dir.join("robot.yaml"));
    let robot = StackParams::load(&robot_files).expect("robot params");
    assert_eq!(swan_stack::robot::check(&robot), Vec::<String>::new());
    // The real robot is the simulated one: the same body, steering and lidar mounts.
    let (a, b) = (&sim.headless_sim.sim.robot, &robot.headless_sim.sim.robot);
    assert_eq!(a.footprint, b.footprint);
    assert_eq!(a.wheelbase_m, b.wheelbase_m);
    assert_eq!(a.max_steer_rad, b.max_steer_rad);
    // A file that changes one node's body is refused, naming both keys.
    let tmp = std::env::temp_dir().join(format!("swan-robot-{}.yaml", std::process::id()));
    std::fs::write(
        &tmp,
        "st_planner:\n  ros__parameters:\n    planner:\n      footprint: {front_m: 0.95, rear_m: 0.2, width_m: 0.7}\n",
    )
    .expect("write");
    let e = StackParams::load_sim(&dir, std::slice::from_ref(&tmp))
        .expect_err("disagreeing footprints");
    let _ = std::fs::remove_file(&tmp);
    let msg = e.to_string();
    assert!(
        msg.contains("st_planner planner.footprint")
            && msg.contains("headless_sim sim.robot.footprint"),
        "{msg}"
    );
}

/// The overlays the docs name (params/overlays: the mixed crowd, the realism knobs) load on top
/// of the simulation's params and change what they say they change.
#[test]
fn the_shipped_overlays_load_and_take_effect() {
    let dir = find_params_dir(None).expect("params");
    let base = StackParams::load_sim(&dir, &[]).expect("sim params");
    let mixed = StackParams::load_sim(&dir, &[dir.join("overlays/mixed_crowd.yaml")])
        .expect("mixed crowd overlay");
    assert_ne!(base.headless_sim.sim.crowd, mixed.headless_sim.sim.crowd);
    let real =
        StackParams::load_sim(&dir, &[dir.join("overlays/realism.yaml")]).expect("realism overlay");
    assert_eq!(real.headless_sim.sim.lidar_front.dropout_probability, 0.05);
    assert_eq!(
        real.headless_sim.sim.lidar_rear.mixed_pixel_probability,
        0.5
    );
    assert_eq!(base.headless_sim.sim.lidar_front.dropout_probability, 0.0);
}
