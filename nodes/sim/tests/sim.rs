//! Whole-simulator tests: determinism, episode rules, contacts and metrics, output rates.

use std::path::{Path, PathBuf};
use swan_common::params::{NodeParams, load};
use swan_common::{DVec2, Pose2};
use swan_sim::lidar::BeamLabel;
use swan_sim::robot::{Command, Twist};
use swan_sim::scenes;
use swan_sim::sim::{ContactWith, EpisodeStatus, Event, Sim, SimError, SimParams, SimState};
use swan_sim::world::World;

fn sim(text: &str, params: SimParams) -> Sim {
    let w = World::from_yaml(text, Path::new("test.yaml")).expect("scene");
    Sim::new(params, w).expect("sim")
}

/// A weaving command sequence, a function of time only.
fn command(i: usize) -> Command {
    Command {
        speed_mps: 1.0,
        steer_rad: 0.3 * (i as f64 * 0.07).sin(),
    }
}

fn fingerprint(s: &SimState) -> Vec<u64> {
    let mut v = vec![
        s.robot.pose.x_m.to_bits(),
        s.robot.pose.y_m.to_bits(),
        s.robot.pose.yaw_rad.to_bits(),
        s.odometry.reading().pose.x_m.to_bits(),
    ];
    for p in &s.crowd.people {
        v.push(p.position_m.x.to_bits());
        v.push(p.position_m.y.to_bits());
        v.push(p.legs_m[0].x.to_bits());
    }
    v
}

#[test]
fn same_seed_and_commands_give_the_same_bits() {
    let mut params = SimParams::default();
    params.odom.speed_noise_frac = 0.02;
    params.odom.yaw_rate_noise_radps = 0.01;
    let s = sim(scenes::TRAINING, params);
    let run = |seed| {
        let mut st = s.reset(seed);
        let mut scans = Vec::new();
        for i in 0..150 {
            let out = s.step(&mut st, command(i), 0.04).expect("step");
            for (k, sc) in out.scans {
                scans.push((
                    k,
                    sc.scan
                        .ranges_m
                        .iter()
                        .map(|r| r.to_bits())
                        .collect::<Vec<_>>(),
                    sc.labels,
                ));
            }
        }
        (
            fingerprint(&st),
            scans,
            st.episode.metrics.clone(),
            st.episode.start,
        )
    };
    let a = run(5);
    let b = run(5);
    assert_eq!(a.0, b.0);
    assert_eq!(a.1, b.1);
    assert_eq!(a.2, b.2);
    let c = run(6);
    assert_ne!(a.0, c.0, "another seed must give another run");
}

#[test]
fn step_size_does_not_change_the_run() {
    // Held commands over 0.1 s steps, or the same over 0.02 s steps, or ragged steps that
    // carry remainders: the physics tick is what runs, so the results agree bit for bit.
    let s = sim(scenes::TEST2_CROWD, SimParams::default());
    let c = Command {
        speed_mps: 0.8,
        steer_rad: 0.1,
    };
    let mut a = s.reset(1);
    let mut b = s.reset(1);
    let mut c3 = s.reset(1);
    for _ in 0..30 {
        s.step(&mut a, c, 0.1).expect("step");
        for _ in 0..5 {
            s.step(&mut b, c, 0.02).expect("step");
        }
    }
    let mut ticks = 0;
    while ticks < 150 {
        ticks += s.step(&mut c3, c, 0.013).expect("step").ticks;
    }
    assert_eq!(ticks, 150);
    assert_eq!(fingerprint(&a), fingerprint(&b));
    assert_eq!(fingerprint(&a), fingerprint(&c3));
    assert_eq!(a.time, b.time);
}

#[test]
fn outputs_come_at_their_rates() {
    let s = sim(scenes::TRAINING, SimParams::default());
    let mut st = s.reset(3);
    let out = s.step(&mut st, Command::STOP, 1.0).expect("step");
    assert_eq!(out.ticks, 50);
    assert_eq!(out.odom.len(), 50);
    let front: Vec<_> = out.scans.iter().filter(|(k, _)| *k == 0).collect();
    let rear: Vec<_> = out.scans.iter().filter(|(k, _)| *k == 1).collect();
    assert_eq!((front.len(), rear.len()), (10, 10));
    for (i, (_, sc)) in front.iter().enumerate() {
        assert_eq!(sc.scan.stamp.nanos, (i as i64 + 1) * 100_000_000);
        assert_eq!(sc.scan.frame_id, "laser_front");
        assert_eq!(sc.scan.ranges_m.len(), 541);
    }
    // The training world is closed: every beam of a lidar inside it has a return.
    assert!(front[0].1.labels.iter().all(|l| *l != BeamLabel::NoReturn));
    assert_eq!(st.time.nanos, 1_000_000_000);
    // Exact odometry: map -> odom is the start pose, and map -> odom -> base_link the truth.
    let s2 = sim(scenes::TRAINING, SimParams::default());
    let mut moving = s2.reset(3);
    s2.step(
        &mut moving,
        Command {
            speed_mps: 1.0,
            steer_rad: 0.2,
        },
        2.0,
    )
    .expect("step");
    let m2o = moving.map_to_odom();
    let start = moving.episode.start;
    assert!((m2o.position() - start.position()).length() < 1e-9);
    assert!(swan_common::wrap_angle(m2o.yaw_rad - start.yaw_rad).abs() < 1e-9);
    let last = moving.odometry.reading().pose;
    assert!((m2o.compose(&last).position() - moving.robot.pose.position()).length() < 1e-9);
    let mounts = s.lidar_mounts();
    assert_eq!(mounts[0].0, "laser_front");
    assert_eq!(
        mounts[1].1,
        Pose2::new(-0.15, -0.3, -3.0 * std::f64::consts::FRAC_PI_4)
    );
}

const LANE: &str = r#"
name: lane
bounds: [-2, -3, 25, 3]
walls:
  - points: [[-1, -2], [24, -2], [24, 2], [-1, 2]]
    closed: true
pedestrians:
  - route: [[8, 0], [8, 1.5]]
robot:
  starts: [[0, 0, 0]]
  goals: [[17.5, 0]]
"#;

/// The lane without its person.
fn empty_lane() -> String {
    LANE.replace("  - route: [[8, 0], [8, 1.5]]\n", "")
        .replace("pedestrians:\n", "")
}

/// The lane's person standing on the centre line at `x_m`, for the rest of the run.
fn stand_still(st: &mut SimState, x_m: f64) {
    let p = &mut st.crowd.people[0];
    p.position_m = DVec2::new(x_m, 0.0);
    p.velocity_mps = DVec2::ZERO;
    p.target = 0;
    p.forward = false;
    p.pause_left_s = 1e6;
}

#[test]
fn driving_to_the_goal_completes_with_time_and_distance() {
    let params = SimParams::default();
    let s = sim(&empty_lane(), params);
    let mut st = s.reset(0);
    let mut events = Vec::new();
    for _ in 0..400 {
        let out = s
            .step(
                &mut st,
                Command {
                    speed_mps: 1.2,
                    steer_rad: 0.0,
                },
                0.1,
            )
            .expect("step");
        events.extend(out.events);
        if st.episode.status != EpisodeStatus::Running {
            break;
        }
    }
    let m = &st.episode.metrics;
    assert_eq!(st.episode.status, EpisodeStatus::Complete);
    assert!(m.complete && !m.collided);
    // 17.0 m (goal tolerance 0.5 m) at 1.2 m/s plus the start-up lag.
    assert!((m.distance_m - 17.0).abs() < 0.03, "{}", m.distance_m);
    assert!(
        m.time_s > 17.0 / 1.2 && m.time_s < 17.0 / 1.2 + 1.0,
        "{}",
        m.time_s
    );
    assert!(matches!(events.last(), Some(Event::GoalReached { .. })));
    assert_eq!(m.min_person_distance_m, f64::INFINITY);
}

#[test]
fn a_straight_drive_is_efficient_smooth_and_never_stops() {
    let s = sim(&empty_lane(), SimParams::default());
    let mut st = s.reset(0);
    let drive = Command {
        speed_mps: 1.0,
        steer_rad: 0.0,
    };
    for _ in 0..400 {
        s.step(&mut st, drive, 0.1).expect("step");
        if st.episode.status != EpisodeStatus::Running {
            break;
        }
    }
    let m = &st.episode.metrics;
    assert!(m.complete, "{m:?}");
    assert_eq!(m.straight_line_m, 17.5);
    // 17.0 m driven for a 17.5 m straight line: efficiency is capped at 1.
    assert_eq!(m.path_efficiency(), 1.0);
    assert!(m.turning_rad < 1e-9 && m.min_turning_rad == 0.0);
    assert!(m.path_irregularity_radpm() < 1e-9);
    // Only the start from rest is stopped, and nobody is there to freeze for.
    assert!(m.stopped_time_s < 0.2, "{m:?}");
    assert_eq!(m.longest_stop_near_people_s, 0.0);
    assert!(!m.froze);
    assert_eq!(m.min_ttc_s, f64::INFINITY);
    // Jerk only from the speed-up: a spike of a few samples in a 17 s run.
    assert!(
        m.rms_jerk_mps3.is_finite() && m.rms_jerk_mps3 > 0.0,
        "{m:?}"
    );
}

#[test]
fn standing_before_a_person_is_a_freeze_and_their_approach_a_time_to_collision() {
    let mut params = SimParams::default();
    params.crowd.robot_strength_mps2 = 0.0;
    params.crowd.fluctuation_mps2 = 0.0;
    let s = sim(LANE, params.clone());
    let mut st = s.reset(0);
    // 1.5 m ahead of the nose, standing.
    stand_still(&mut st, 2.5);
    for _ in 0..70 {
        s.step(&mut st, Command::STOP, 0.1).expect("step");
    }
    let m = &st.episode.metrics;
    assert!((m.stopped_time_s - 7.0).abs() < 0.05, "{m:?}");
    assert!(m.longest_stop_near_people_s > 6.9 && m.froze, "{m:?}");
    // Standing still in front of a standing person: nothing closes.
    assert_eq!(m.min_ttc_s, f64::INFINITY);
    assert!(m.min_person_distance_m > 0.5 && m.min_person_distance_m < 2.0);

    // Someone further away does not make a stop a freeze.
    params.episode.freeze_radius_m = 0.5;
    let s = sim(LANE, params);
    let mut st = s.reset(0);
    stand_still(&mut st, 2.5);
    for _ in 0..70 {
        s.step(&mut st, Command::STOP, 0.1).expect("step");
    }
    assert!(!st.episode.metrics.froze, "{:?}", st.episode.metrics);
}

#[test]
fn time_to_collision_closes_the_gap_along_the_line_between_the_bodies() {
    use swan_sim::sim::time_to_collision_s;
    // 2 m gap, the person 3 m ahead walking towards the robot at 1 m/s: 2 s.
    let ttc = time_to_collision_s(2.0, DVec2::new(3.0, 0.0), DVec2::new(-1.0, 0.0));
    assert!((ttc - 2.0).abs() < 1e-12);
    // Walking across, not closing; walking away.
    assert_eq!(
        time_to_collision_s(2.0, DVec2::new(3.0, 0.0), DVec2::new(0.0, 1.0)),
        f64::INFINITY
    );
    assert_eq!(
        time_to_collision_s(2.0, DVec2::new(3.0, 0.0), DVec2::new(0.5, 0.0)),
        f64::INFINITY
    );
    // Obliquely: only the closing component counts (45 degrees: 1/sqrt 2 m/s).
    let ttc = time_to_collision_s(1.0, DVec2::new(1.0, 1.0), DVec2::new(-1.0, 0.0));
    assert!((ttc - 2f64.sqrt()).abs() < 1e-12);
    // Touching.
    assert_eq!(
        time_to_collision_s(-0.1, DVec2::new(0.3, 0.0), DVec2::ZERO),
        0.0
    );
}

#[test]
fn time_limit_ends_the_episode_at_sixty_seconds() {
    let s = sim(scenes::TEST3_INDOOR, SimParams::default());
    let mut st = s.reset(9);
    let mut limit = None;
    for _ in 0..700 {
        for e in s.step(&mut st, Command::STOP, 0.1).expect("step").events {
            if let Event::TimeLimit { stamp } = e {
                limit = Some(stamp);
            }
        }
    }
    assert_eq!(st.episode.status, EpisodeStatus::TimedOut);
    assert_eq!(limit.map(|t| t.nanos), Some(60_000_000_000));
    assert!(!st.episode.metrics.complete);
    assert_eq!(st.episode.metrics.time_s, 60.0);
}

#[test]
fn driving_into_a_standing_person_counts_active_collisions() {
    let mut params = SimParams::default();
    // The person does not dodge, so the robot is sure to hit them.
    params.crowd.robot_strength_mps2 = 0.0;
    params.crowd.fluctuation_mps2 = 0.0;
    let s = sim(LANE, params);
    let mut st = s.reset(0);
    stand_still(&mut st, 8.0);
    let mut starts = Vec::new();
    for _ in 0..150 {
        let out = s
            .step(
                &mut st,
                Command {
                    speed_mps: 1.0,
                    steer_rad: 0.0,
                },
                0.1,
            )
            .expect("step");
        for e in out.events {
            if let Event::ContactStart {
                with,
                active,
                speed_mps,
                ..
            } = e
            {
                starts.push((with, active, speed_mps));
            }
        }
    }
    let m = &st.episode.metrics;
    assert!(m.collided, "{m:?}");
    assert!(
        m.active_collisions >= 1 && m.person_contact_samples >= m.active_collisions,
        "{m:?}"
    );
    assert_eq!(m.static_contact_samples, 0);
    assert!(m.min_person_distance_m < 0.0);
    assert!(m.intimate_intrusions >= 1 && m.personal_intrusions >= 1);
    assert!(m.personal_time_s >= m.intimate_time_s && m.intimate_time_s > 0.0);
    assert_eq!(starts[0].0, ContactWith::Person(0));
    assert!(starts[0].1 && starts[0].2 > 0.4);
}

#[test]
fn the_robot_stops_at_walls_and_the_impact_counts() {
    let s = sim(LANE, SimParams::default());
    let mut st = s.reset(0);
    st.crowd.people.clear();
    let mut blocked = 0;
    let mut active = 0;
    for _ in 0..100 {
        let out = s
            .step(
                &mut st,
                Twist {
                    speed_mps: 1.0,
                    yaw_rate_radps: 0.6,
                },
                0.1,
            )
            .expect("step");
        blocked += out
            .events
            .iter()
            .filter(|e| matches!(e, Event::Blocked { .. }))
            .count();
        active += out
            .events
            .iter()
            .filter(|e| matches!(e, Event::ContactStart { active: true, .. }))
            .count();
    }
    let fp = s.params().robot.footprint;
    assert!(blocked >= 1);
    assert!(active >= 1);
    // Never inside the wall: every corner stays inside the lane.
    for c in fp.corners_at(&st.robot.pose) {
        assert!(c.y.abs() <= 2.0 + 1e-9, "{c}");
    }
    assert!(st.episode.metrics.static_contact_samples >= 1);
}

#[test]
fn bad_input_is_rejected_or_counted() {
    let s = sim(scenes::TRAINING, SimParams::default());
    let mut st = s.reset(0);
    assert!(matches!(
        s.step(&mut st, Command::STOP, f64::NAN),
        Err(SimError::BadTimeStep { .. })
    ));
    assert!(s.step(&mut st, Command::STOP, -1.0).is_err());
    s.step(
        &mut st,
        Command {
            speed_mps: f64::INFINITY,
            steer_rad: 0.0,
        },
        0.1,
    )
    .expect("step");
    assert_eq!(st.episode.metrics.invalid_commands, 5);
    assert_eq!(
        s.step(&mut st, Command::STOP, 0.0)
            .expect("zero step")
            .ticks,
        0
    );
}

#[test]
fn training_draws_every_start_and_other_goals() {
    let s = sim(scenes::TRAINING, SimParams::default());
    let mut seen = std::collections::BTreeSet::new();
    for seed in 0..64 {
        let st = s.reset(seed);
        let (a, g) = (st.episode.start.position(), st.episode.goal);
        assert!((a - g).length() > 5.0, "goal at the start's own end");
        seen.insert(((a.x as i64), (a.y as i64), (g.x as i64), (g.y as i64)));
        assert_eq!(st.crowd.people.len(), 17);
        for p in &st.crowd.people {
            assert!((p.position_m - a).length() > 1.5);
        }
    }
    assert_eq!(seen.len(), 12, "4 starts x 3 goals");
}

#[test]
fn params_validate_and_load_from_a_ros_file() {
    let mut p = SimParams::default();
    p.lidar_front.rate_hz = 15.0;
    assert_eq!(
        p.validate().expect_err("15 does not divide 50").key,
        "lidar_front.rate_hz"
    );
    let mut p = SimParams::default();
    p.robot.max_steer_rad = 2.0;
    assert_eq!(p.validate().expect_err("steer").key, "robot.max_steer_rad");
    let mut p = SimParams::default();
    p.robot.footprint.front_m = 0.3;
    assert_eq!(
        p.validate().expect_err("mount off the robot").key,
        "lidar_front.mount_x_m"
    );
    let dir = std::env::temp_dir().join(format!("swan-sim-params-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("mkdir");
    let f: PathBuf = dir.join("sim.yaml");
    std::fs::write(
        &f,
        "headless_sim:\n  ros__parameters:\n    physics_hz: 100.0\n    robot:\n      drive: diff_drive\n      footprint:\n        width_m: 0.6\n    lidar_rear:\n      beams: 721\n",
    )
    .expect("write");
    let l = load::<SimParams>("headless_sim", "/", std::slice::from_ref(&f), &[]).expect("load");
    assert_eq!(l.params.physics_hz, 100.0);
    assert_eq!(l.params.robot.footprint.width_m, 0.6);
    assert_eq!(l.params.lidar_rear.beams, 721);
    assert_eq!(l.params.robot.drive, swan_sim::robot::Drive::DiffDrive);
    std::fs::write(
        &f,
        "headless_sim:\n  ros__parameters:\n    episode:\n      v_safe_mps: -1.0\n",
    )
    .expect("write");
    let e = load::<SimParams>("headless_sim", "/", &[f], &[])
        .expect_err("range")
        .to_string();
    assert!(e.contains("episode.v_safe_mps") && e.contains("-1"), "{e}");
}

#[test]
fn people_stay_on_the_floor_of_every_scene() {
    use swan_sim::geom::point_in_polygon;
    for (file, text) in scenes::ALL {
        let s = sim(text, SimParams::default());
        let w = s.world();
        let mut st = s.reset(4);
        let mut reached = 0;
        for _ in 0..300 {
            s.step(&mut st, Command::STOP, 0.1).expect("step");
            for p in &st.crowd.people {
                assert!(
                    w.obstacle_containing(p.position_m).is_none(),
                    "{file}: {} inside an obstacle",
                    p.id
                );
                for wall in &w.walls {
                    // Closed walls are the floor's outline: people stay inside it.
                    if wall.first() == wall.last() {
                        assert!(
                            point_in_polygon(p.position_m, wall),
                            "{file}: {} left the floor",
                            p.id
                        );
                    }
                }
                let d = w
                    .nearest_static(p.position_m)
                    .map_or(f64::INFINITY, |(d, _)| d);
                assert!(
                    d >= p.radius_m - 0.05,
                    "{file}: {} overlaps a wall by {}",
                    p.id,
                    p.radius_m - d
                );
            }
        }
        for p in &st.crowd.people {
            reached += p.route_ends_reached;
        }
        // In 30 s most people reach at least one end of their route.
        assert!(
            reached as usize >= st.crowd.people.len() / 2,
            "{file}: only {reached} route ends"
        );
    }
}

mod arbitrary_scenes {
    use super::*;
    use proptest::prelude::*;
    use swan_sim::world::{
        BoxSpec, ObstacleSpec, PedestrianSpec, RobotTaskSpec, RouteMode, SceneFile, WallSpec,
    };

    fn coord() -> impl Strategy<Value = f64> {
        prop_oneof![
            200 => -12.0..12.0f64,
            1 => Just(f64::NAN),
            1 => Just(f64::INFINITY),
            1 => Just(1e300),
        ]
    }

    fn point() -> impl Strategy<Value = [f64; 2]> {
        [coord(), coord()]
    }

    fn scene() -> impl Strategy<Value = SceneFile> {
        let walls = proptest::collection::vec(
            (proptest::collection::vec(point(), 0..5), any::<bool>())
                .prop_map(|(points, closed)| WallSpec { points, closed }),
            0..3,
        );
        let obstacles = proptest::collection::vec(
            prop_oneof![
                (point(), [coord(), coord()], coord()).prop_map(|(center, size, yaw_rad)| {
                    ObstacleSpec::rectangle(center, size, yaw_rad)
                }),
                proptest::collection::vec(point(), 0..6).prop_map(|p| ObstacleSpec {
                    box_: None,
                    polygon: Some(p)
                }),
            ],
            0..4,
        );
        let peds = proptest::collection::vec(
            (proptest::collection::vec(point(), 0..4), 0..3u8).prop_map(|(route, m)| {
                PedestrianSpec {
                    route,
                    mode: [RouteMode::BackAndForth, RouteMode::Loop, RouteMode::Respawn]
                        [m as usize],
                    speed_mps: None,
                    behaviour: None,
                    group: None,
                }
            }),
            0..6,
        );
        let starts = proptest::collection::vec([coord(), coord(), coord()], 0..4);
        let goals = proptest::collection::vec(point(), 0..4);
        (walls, obstacles, peds, starts, goals, 0.0..10.0f64).prop_map(
            |(walls, obstacles, pedestrians, starts, goals, d)| SceneFile {
                name: "arbitrary".into(),
                description: String::new(),
                bounds: [-15.0, -15.0, 15.0, 15.0],
                walls,
                obstacles,
                pedestrians,
                robot: RobotTaskSpec {
                    starts,
                    goals,
                    min_start_goal_distance_m: d,
                },
            },
        )
    }

    /// Scenes that are mostly valid: a walled square, a few small boxes, random routes, starts
    /// and goals (most draws load, so the run part of the property gets exercised).
    fn plausible_scene() -> impl Strategy<Value = SceneFile> {
        let p = || [-10.0..10.0f64, -10.0..10.0f64];
        let obstacles = proptest::collection::vec(
            (p(), [0.3..1.5f64, 0.3..1.5f64], -3.2..3.2f64).prop_map(|(center, size, yaw_rad)| {
                ObstacleSpec {
                    box_: Some(BoxSpec {
                        center,
                        size,
                        yaw_rad,
                    }),
                    polygon: None,
                }
            }),
            0..3,
        );
        let peds = proptest::collection::vec(
            (
                proptest::collection::vec(p(), 2..4),
                0..3u8,
                proptest::option::of(0.5..2.0f64),
            )
                .prop_map(|(route, m, speed_mps)| PedestrianSpec {
                    route,
                    mode: [RouteMode::BackAndForth, RouteMode::Loop, RouteMode::Respawn]
                        [m as usize],
                    speed_mps,
                    behaviour: None,
                    group: None,
                }),
            0..5,
        );
        let starts =
            proptest::collection::vec((p(), -3.2..3.2f64).prop_map(|(a, y)| [a[0], a[1], y]), 1..3);
        let goals = proptest::collection::vec(p(), 1..3);
        (obstacles, peds, starts, goals).prop_map(|(obstacles, pedestrians, starts, goals)| {
            SceneFile {
                name: "plausible".into(),
                description: String::new(),
                bounds: [-15.0, -15.0, 15.0, 15.0],
                walls: vec![WallSpec {
                    points: vec![[-14.0, -14.0], [14.0, -14.0], [14.0, 14.0], [-14.0, 14.0]],
                    closed: true,
                }],
                obstacles,
                pedestrians,
                robot: RobotTaskSpec {
                    starts,
                    goals,
                    min_start_goal_distance_m: 0.0,
                },
            }
        })
    }

    fn load_and_run(spec: &SceneFile) -> Result<bool, TestCaseError> {
        let Ok(world) = World::from_spec(spec, Path::new("arbitrary.yaml")) else {
            return Ok(false);
        };
        let Ok(s) = Sim::new(SimParams::default(), world) else {
            return Ok(false);
        };
        let mut st = s.reset(1);
        for i in 0..20 {
            s.step(&mut st, command(i), 0.1).expect("step");
        }
        for p in &st.crowd.people {
            prop_assert!(p.position_m.is_finite());
            prop_assert!(s.world().obstacle_containing(p.position_m).is_none());
        }
        let pic = swan_sim::render::Picture::scene(s.world(), &s.params().robot.footprint);
        prop_assert!(pic.rasterise(4.0).is_ok());
        Ok(true)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(100))]
        /// Plausible scenes either load and run (people finite, out of obstacles) or are
        /// rejected with an error.
        #[test]
        fn plausible_scenes_run(spec in plausible_scene()) {
            load_and_run(&spec)?;
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        /// Any scene, however wrong, is either rejected with an error or loads and runs: no
        /// panic on what comes from a file. Scenes that load keep people out of obstacles.
        #[test]
        fn any_scene_is_rejected_or_runs(spec in scene()) {
            load_and_run(&spec)?;
        }
    }
}
