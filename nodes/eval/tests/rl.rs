//! The RL environment: the paper's reward and terminations, determinism, typed refusals.

use swan_eval::rl::{
    Controller, Outcome, RewardParams, RlEnv, RlError, RlParams, StepResult, VecEnv,
    parse_controller, step_reward,
};

fn params(time_limit_s: f64) -> RlParams {
    RlParams {
        time_limit_s,
        ..RlParams::default()
    }
}

#[test]
fn the_papers_reward_per_outcome() {
    let r = RewardParams::default();
    // A plain step, a slow contact, an active one (the worse term only).
    assert_eq!(
        step_reward(&r, false, 0, 0, Outcome::Running),
        (-10.0, false, false)
    );
    assert_eq!(
        step_reward(&r, false, 3, 0, Outcome::Running),
        (-60.0, false, false)
    );
    assert_eq!(
        step_reward(&r, false, 5, 2, Outcome::Running),
        (-160.0, false, false)
    );
    assert_eq!(
        step_reward(&r, false, 0, 0, Outcome::Goal),
        (40.0, true, false)
    );
    assert_eq!(
        step_reward(&r, false, 1, 1, Outcome::ControllerFailure),
        (-1660.0, true, false)
    );
    assert_eq!(
        step_reward(&r, false, 0, 0, Outcome::TimeOut),
        (-1510.0, true, false)
    );
    // Time-out as truncation: no penalty, truncated rather than terminated.
    assert_eq!(
        step_reward(&r, true, 0, 0, Outcome::TimeOut),
        (-10.0, false, true)
    );
}

#[test]
fn a_time_out_ends_the_episode_with_the_penalty() {
    let mut env = RlEnv::new(params(3.0)).expect("env");
    let obs = env.reset(1).expect("reset");
    assert_eq!(obs.maps.len(), 2 * 50 * 50);
    assert!(obs.maps.iter().all(|v| (0.0..=1.0).contains(v)));
    let mut last = None;
    for k in 1..=3 {
        let r = env.step(&[0.0; 5]).expect("step");
        assert_eq!(r.info.steps, k);
        last = Some(r);
    }
    let r = last.expect("three steps");
    assert_eq!(r.info.outcome, Outcome::TimeOut);
    assert!(r.terminated && !r.truncated);
    let collision = if r.info.active_contact_samples > 0 {
        -150.0
    } else if r.info.contact_samples > 0 {
        -50.0
    } else {
        0.0
    };
    assert_eq!(r.reward, -10.0 - 1500.0 + collision);
    assert!(matches!(env.step(&[0.0; 5]), Err(RlError::NotReset)));

    let mut env = RlEnv::new(RlParams {
        time_out_truncates: true,
        ..params(2.0)
    })
    .expect("env");
    env.reset(1).expect("reset");
    env.step(&[0.0; 5]).expect("step");
    let r = env.step(&[0.0; 5]).expect("step");
    assert!(r.truncated && !r.terminated, "{r:?}");
}

/// One person whose whole route lies inside the robot's footprint (base_link on the rear
/// axle, 0.85 m to the front bumper, 0.7 m wide), walking it and reappearing at its start:
/// the crowd's spawn cannot keep them clear of the robot, so they stand in it from the first
/// physics step, and come back to it while the robot is near its start.
const INSIDE: &str = include_str!("../../stack/tests/scenes/person_in_the_robot.yaml");

/// The collision term comes from the contact events of a step: a step with contact samples
/// costs -50 more than a plain one, -150 if any was active (the robot faster than v_safe),
/// and every step's reward is what its counters say. The robot starts at rest with the
/// person inside it, so the first step has a slow contact.
#[test]
fn collisions_are_penalised_by_their_speed() {
    let world =
        swan_sim::world::World::from_yaml(INSIDE, std::path::Path::new("person_in_the_robot.yaml"))
            .expect("scene");
    let mut env = RlEnv::with_world(
        RlParams {
            max_consecutive_failures: 1000,
            ..params(20.0)
        },
        world,
    )
    .expect("env");
    // Time-first weights: the robot drives at the person rather than wait for it.
    let aggressive = [1.0, -1.0, -1.0, -1.0, -1.0];
    env.reset(0).expect("reset");
    let r = loop {
        let r = env.step(&aggressive).expect("step");
        let collision = if r.info.active_contact_samples > 0 {
            -150.0
        } else if r.info.contact_samples > 0 {
            -50.0
        } else {
            0.0
        };
        let end = match r.info.outcome {
            Outcome::Running => 0.0,
            Outcome::Goal => 50.0,
            Outcome::ControllerFailure | Outcome::TimeOut => -1500.0,
        };
        assert_eq!(r.reward, -10.0 + collision + end, "{:?}", r.info);
        if collision != 0.0 {
            break r;
        }
        assert!(!(r.terminated || r.truncated), "no contact: {:?}", r.info);
    };
    // The person stands in the robot from the start, the robot at rest: a slow contact in
    // the first step, its start counted once, and the -50 term.
    assert_eq!(r.info.steps, 1, "{:?}", r.info);
    assert_eq!(
        (r.info.slow_contact_starts, r.info.active_contact_starts),
        (1, 0),
        "{:?}",
        r.info
    );
    assert!(r.info.contact_samples > 0 && r.info.active_contact_samples == 0);
    assert_eq!(r.reward, -60.0);
    assert_eq!(r.info.episode_return, -60.0);
}

/// Five people walking off the robot's straight path to its goal, each reappearing on the
/// path (at x = 2.5 ... 6.5 m) when they reach the end of their route: a person can turn up
/// right in front of the robot while it drives at speed, too late for any brake.
const AMBUSH: &str = "\
name: ambush
description: people reappearing on the robot's path
bounds: [-5, -8, 12, 8]
pedestrians:
  - route: [[2.5, 0], [2.5, -4]]
    mode: respawn
    speed_mps: 1.0
  - route: [[3.5, 0], [3.5, 4]]
    mode: respawn
    speed_mps: 1.1
  - route: [[4.5, 0], [4.5, -4]]
    mode: respawn
    speed_mps: 1.2
  - route: [[5.5, 0], [5.5, 4]]
    mode: respawn
    speed_mps: 1.3
  - route: [[6.5, 0], [6.5, -4]]
    mode: respawn
    speed_mps: 0.9
robot:
  starts: [[0, 0, 0]]
  goals: [[8.5, 0]]
  min_start_goal_distance_m: 5.0
";

/// A contact while the robot is faster than v_safe costs -150 (not -50 as well): episodes of
/// the ambush scene until a step with an active contact (seed 4 has one at 11 s of sim time
/// today; more seeds only guard against a planner change moving it).
#[test]
fn active_collisions_cost_the_full_term() {
    let world = swan_sim::world::World::from_yaml(AMBUSH, std::path::Path::new("ambush.yaml"))
        .expect("scene");
    let mut env = RlEnv::with_world(
        RlParams {
            max_consecutive_failures: 1000,
            ..params(20.0)
        },
        world,
    )
    .expect("env");
    let aggressive = [1.0, -1.0, -1.0, -1.0, -1.0];
    let mut active = None;
    'seeds: for seed in 0..12 {
        env.reset(seed).expect("reset");
        loop {
            let r = env.step(&aggressive).expect("step");
            let collision = if r.info.active_contact_samples > 0 {
                -150.0
            } else if r.info.contact_samples > 0 {
                -50.0
            } else {
                0.0
            };
            let end = match r.info.outcome {
                Outcome::Running => 0.0,
                Outcome::Goal => 50.0,
                Outcome::ControllerFailure | Outcome::TimeOut => -1500.0,
            };
            assert_eq!(r.reward, -10.0 + collision + end, "{:?}", r.info);
            if r.info.active_contact_samples > 0 {
                active = Some(r);
                break 'seeds;
            }
            if r.terminated || r.truncated {
                break;
            }
        }
    }
    let r = active.expect("no active contact in 12 episodes");
    assert!(r.info.contact_samples >= r.info.active_contact_samples);
    println!("active contact: {:?}", r.info);
}

#[test]
fn the_balanced_weights_reach_the_goal() {
    let mut env = RlEnv::new(params(60.0)).expect("env");
    let mut outcomes = Vec::new();
    for seed in 0..4 {
        env.reset(seed).expect("reset");
        let mut sum = 0.0;
        loop {
            let r = env.step(&[0.0; 5]).expect("step");
            sum += r.reward;
            assert!((r.info.episode_return - sum).abs() < 1e-9);
            if r.terminated || r.truncated {
                if r.info.outcome == Outcome::Goal {
                    assert!(r.terminated);
                    assert!(r.reward >= -10.0 - 150.0 + 50.0);
                }
                outcomes.push(r.info.outcome);
                break;
            }
        }
    }
    assert!(outcomes.contains(&Outcome::Goal), "{outcomes:?}");
}

#[test]
fn controller_failures_terminate_after_the_count() {
    // One failed cycle is enough here; the most conservative weights on a crowded scene
    // make the planner fail at some cycle, and the episode must then end with the penalty.
    let mut env = RlEnv::new(RlParams {
        max_consecutive_failures: 1,
        scene: "test2_crowd".into(),
        ..params(30.0)
    })
    .expect("env");
    let mut ended = None;
    'seeds: for seed in 0..4 {
        env.reset(seed).expect("reset");
        loop {
            let r = env.step(&[-1.0, 1.0, 1.0, 1.0, 1.0]).expect("step");
            if r.info.consecutive_failures >= 1 {
                assert_eq!(r.info.outcome, Outcome::ControllerFailure, "{:?}", r.info);
                assert!(r.terminated);
                assert!(r.reward <= -1510.0);
                ended = Some(r);
                break 'seeds;
            }
            if r.terminated || r.truncated {
                break;
            }
        }
    }
    assert!(ended.is_some(), "the planner never failed");
}

/// A fixed, varying action sequence: component `j` of the vec action at step `k`.
fn action_value(k: usize, j: usize) -> f32 {
    (((k * 7 + j * 3) % 11) as f32 / 5.0) - 1.0
}

fn rollout(env: &mut VecEnv, steps: usize) -> Vec<StepResult> {
    let n = env.len();
    let mut out = Vec::new();
    for k in 0..steps {
        let a: Vec<f32> = (0..n * 5).map(|j| action_value(k, j)).collect();
        out.extend(env.step(&a).expect("step"));
    }
    out
}

#[test]
fn vec_env_is_deterministic_and_independent_of_threads() {
    let p = params(4.0);
    let mut one = VecEnv::new(p.clone(), 3, 1).expect("vec");
    let mut three = VecEnv::new(p.clone(), 3, 3).expect("vec");
    let o1 = one.reset(10).expect("reset");
    let o3 = three.reset(10).expect("reset");
    assert!(o1 == o3);
    // 6 steps with a 4 s limit: every env auto-resets once, on its next seed.
    let a = rollout(&mut one, 6);
    let b = rollout(&mut three, 6);
    assert!(a == b, "1 thread and 3 threads differ");
    // Env i's k-th episode is seed 10 + i + 3k.
    for i in 0..3 {
        let mut episode = 0;
        for r in a.iter().skip(i).step_by(3) {
            assert_eq!(r.info.seed, 10 + i as u64 + 3 * episode, "{:?}", r.info);
            if r.final_obs.is_some() {
                assert!(r.terminated || r.truncated);
                assert_eq!(r.obs.state[0], 0.0, "the next episode starts at rest");
                episode += 1;
            }
        }
        assert!(episode >= 1, "env {i} never reset");
    }
    // Env 0 of a vec is the single env of its seed.
    let mut single = RlEnv::new(p).expect("env");
    assert!(single.reset(10).expect("reset") == o1[0]);
    let r = single
        .step(&[0, 1, 2, 3, 4].map(|j| action_value(0, j)))
        .expect("step");
    // assert! rather than assert_eq!: a mismatch would print 5000 map cells.
    assert!(r == a[0], "env 0 differs from the single env");
}

#[test]
fn bad_actions_are_typed_errors() {
    let mut env = RlEnv::new(params(60.0)).expect("env");
    assert!(matches!(env.step(&[0.0; 5]), Err(RlError::NotReset)));
    env.reset(0).expect("reset");
    assert!(matches!(
        env.step(&[0.0; 4]),
        Err(RlError::ActionLength {
            expected: 5,
            got: 4,
            ..
        })
    ));
    assert!(matches!(
        env.step(&[0.0, f32::NAN, 0.0, 0.0, 0.0]),
        Err(RlError::NonFinite(_))
    ));
    assert!(matches!(
        env.step(&[0.0, 0.0, f32::INFINITY, 0.0, 0.0]),
        Err(RlError::NonFinite(_))
    ));
    // Out of range is clamped, not refused; the episode goes on after refusals.
    assert!(env.step(&[5.0, -5.0, 0.0, 0.0, 0.0]).is_ok());

    let mut dwa = RlEnv::new(RlParams {
        controller: Controller::Dwa,
        ..params(60.0)
    })
    .expect("env");
    dwa.reset(0).expect("reset");
    assert!(matches!(
        dwa.step(&[0.0; 5]),
        Err(RlError::ActionLength { expected: 4, .. })
    ));
    assert!(dwa.step(&[0.0; 4]).is_ok());

    let mut v = VecEnv::new(params(60.0), 2, 2).expect("vec");
    assert!(matches!(v.step(&[0.0; 10]), Err(RlError::NotReset)));
    v.reset(0).expect("reset");
    assert!(matches!(
        v.step(&[0.0; 9]),
        Err(RlError::VecActionLength { got: 9, .. })
    ));
    let mut a = [0.0; 10];
    a[7] = f32::NAN;
    assert!(matches!(v.step(&a), Err(RlError::NonFinite(_))));
    assert!(matches!(
        RlEnv::new(RlParams {
            scene: "nowhere".into(),
            ..params(60.0)
        }),
        Err(RlError::Scene(_))
    ));
    assert!(matches!(
        RlEnv::new(RlParams {
            max_consecutive_failures: 0,
            ..params(60.0)
        }),
        Err(RlError::BadParam(_))
    ));
    assert!(matches!(
        parse_controller("mpc"),
        Err(RlError::UnknownController(_))
    ));
}

#[test]
fn a_procgen_distribution_draws_each_episodes_world_from_its_seed() {
    use swan_sim::procgen::Family;
    let world_of = |env: &RlEnv| env.episode().expect("episode").sim().world().name.clone();
    let env_on = |scene: &str| {
        RlEnv::new(RlParams {
            scene: scene.into(),
            ..params(60.0)
        })
    };
    let mut env = env_on("procgen").expect("env");
    let first = env.reset(3).expect("reset");
    assert_eq!(
        world_of(&env),
        format!("procgen:{}:3", Family::of_seed(3).as_str())
    );
    env.step(&[0.0; 5]).expect("step");
    env.reset(4).expect("reset");
    assert_eq!(
        world_of(&env),
        format!("procgen:{}:4", Family::of_seed(4).as_str())
    );
    // The same seed gives the same world and episode again.
    assert!(env.reset(3).expect("reset") == first);

    let mut rooms = env_on("procgen:rooms").expect("env");
    for seed in [1, 2] {
        rooms.reset(seed).expect("reset");
        assert_eq!(world_of(&rooms), format!("procgen:rooms:{seed}"));
    }
    // With a seed in the name it is one world for every episode.
    let mut one = env_on("procgen:rooms:7").expect("env");
    for seed in [1, 2] {
        one.reset(seed).expect("reset");
        assert_eq!(world_of(&one), "procgen:rooms:7");
    }
    let e = env_on("procgen:castle").expect_err("unknown family");
    assert!(
        matches!(&e, RlError::BadParam(m) if m.contains("`castle`")),
        "{e}"
    );
}
