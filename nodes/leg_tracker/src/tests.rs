//! Whole-pipeline tests on scans ray-cast from small hand-made worlds (walls and leg
//! circles). The classifier here is a hand-written tree (a leg-sized, circular arc), so that
//! these tests check the pipeline's logic independently of what the shipped model learned.

use super::*;
use crate::classifier::{MODEL_FORMAT, MODEL_VERSION, Tree, TreeNode};
use crate::segment::FEATURE_NAMES;
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn feature(name: &str) -> usize {
    FEATURE_NAMES
        .iter()
        .position(|n| *n == name)
        .expect("known feature")
}

/// Legs are arcs of radius under 0.15 m that fit a circle to 1 cm and bulge to the sensor.
fn oracle_classifier() -> LegClassifier {
    let split = |f: &str, t: f64, l: usize, r: usize| TreeNode::Split {
        feature: feature(f),
        threshold: t,
        left: l,
        right: r,
    };
    LegClassifier {
        format: MODEL_FORMAT.into(),
        version: MODEL_VERSION,
        features: FEATURE_NAMES.iter().map(|s| s.to_string()).collect(),
        base_score: 0.0,
        trees: vec![Tree {
            nodes: vec![
                split("radius_m", 0.15, 1, 6),
                split("circularity_m", 0.01, 2, 5),
                split("convexity_m", 0.005, 3, 4),
                TreeNode::Leaf { leaf: -4.0 },
                TreeNode::Leaf { leaf: 4.0 },
                TreeNode::Leaf { leaf: -4.0 },
                TreeNode::Leaf { leaf: -4.0 },
            ],
        }],
        provenance: serde_json::Value::Null,
    }
}

/// A test world: walls and (centre, radius) circles, all circles people's legs.
#[derive(Clone, Debug)]
struct World {
    walls: Vec<(DVec2, DVec2)>,
    circles: Vec<(DVec2, f64)>,
}

const FRONT: Pose2 = Pose2::new(0.8, 0.3, 0.785);
const REAR: Pose2 = Pose2::new(-0.15, -0.3, -2.356);

/// A 270 deg scan of `world` from a lidar at `mount` on a robot at `robot` (odom).
fn cast(
    world: &World,
    robot: Pose2,
    mount: Pose2,
    frame: &str,
    stamp: Time,
    inc_deg: f64,
    rng: &mut ChaCha8Rng,
) -> Scan {
    let w = synth::World {
        walls: world.walls.clone(),
        circles: world
            .circles
            .iter()
            .map(|&(c, r)| synth::Circle {
                centre_m: c,
                radius_m: r,
                label: training::BeamLabel::Person(1),
            })
            .collect(),
    };
    let lidar = synth::Lidar {
        increment_rad: inc_deg.to_radians(),
        range_noise_std_m: 0.005,
        ..synth::Lidar::default()
    };
    synth::cast(&w, robot, mount, frame, stamp, &lidar, rng).0
}

/// Two legs of a person at `c` walking along `dir`, swinging with phase `phase`.
fn legs(c: DVec2, dir: DVec2, phase: f64) -> [(DVec2, f64); 2] {
    let side = dir.perp() * 0.1;
    let swing = dir * 0.25 * phase.sin();
    [(c + side + swing, 0.06), (c - side - swing, 0.06)]
}

struct Run {
    params: LegTrackerParams,
    state: State,
    rng: ChaCha8Rng,
}

impl Run {
    fn new(params: LegTrackerParams, front_only: bool) -> Self {
        let mut state = State::with_classifier(&params, oracle_classifier());
        assert!(state.set_lidar_mount("laser_front", FRONT));
        if !front_only {
            assert!(state.set_lidar_mount("laser_rear", REAR));
        }
        Self {
            params,
            state,
            rng: ChaCha8Rng::seed_from_u64(7),
        }
    }

    /// Runs 10 Hz scans from both lidars (rear offset by 37 ms) over `steps` tenths of a
    /// second; `scene(t)` gives the world and the robot pose at time t.
    fn run(&mut self, t0: f64, steps: usize, scene: impl Fn(f64) -> (World, Pose2)) -> Output {
        let mut last = Output::default();
        for k in 0..steps {
            let t = t0 + k as f64 * 0.1;
            for j in 0..5 {
                let tj = t + j as f64 * 0.02;
                let (_, pose) = scene(tj);
                self.state
                    .push_odometry(&self.params, Time::from_secs_f64(tj), pose);
            }
            let (w, pose) = scene(t);
            let front = cast(
                &w,
                pose,
                FRONT,
                "laser_front",
                Time::from_secs_f64(t),
                0.5,
                &mut self.rng,
            );
            let (w2, pose2) = scene(t + 0.037);
            let rear = cast(
                &w2,
                pose2,
                REAR,
                "laser_rear",
                Time::from_secs_f64(t + 0.037),
                0.5,
                &mut self.rng,
            );
            last = update(&self.params, &mut self.state, &[rear, front]);
        }
        last
    }
}

fn wall_world() -> Vec<(DVec2, DVec2)> {
    vec![
        (DVec2::new(-10.0, 3.0), DVec2::new(10.0, 3.0)),
        (DVec2::new(-10.0, -3.0), DVec2::new(10.0, -3.0)),
    ]
}

#[test]
fn walker_is_tracked_with_two_unsynchronised_lidars_while_the_robot_drives() {
    let mut run = Run::new(LegTrackerParams::default(), false);
    let walker = |t: f64| DVec2::new(6.0 - 1.0 * t, 1.2);
    let out = run.run(0.0, 40, |t| {
        let w = World {
            walls: wall_world(),
            circles: legs(
                walker(t),
                DVec2::new(-1.0, 0.0),
                t * 2.0 * std::f64::consts::PI * 0.9,
            )
            .to_vec(),
        };
        (w, Pose2::new(0.5 * t, 0.0, 0.0))
    });
    assert_eq!(out.people.len(), 1, "{:?}", out.tracks);
    let p = &out.people[0];
    let truth = walker(out.stamp.as_secs_f64());
    assert!(p.position_m.distance(truth) < 0.2, "{p:?} vs {truth}");
    assert!(
        (p.velocity_mps - DVec2::new(-1.0, 0.0)).length() < 0.25,
        "{p:?}"
    );
    // Walls are reported as obstacles, the person is not.
    assert!(
        out.obstacle_points_m
            .iter()
            .any(|q| (q.y - 3.0).abs() < 0.05)
    );
    assert!(
        out.obstacle_points_m
            .iter()
            .all(|q| q.distance(truth) > 0.3)
    );
    assert_eq!(run.state.stats().scans_used, 80);
}

#[test]
fn a_post_beside_a_wall_is_learned_as_structure_and_never_published_for_long() {
    let mut run = Run::new(LegTrackerParams::default(), false);
    // Far enough from the wall to be its own cluster: a leg-like ghost candidate.
    let post = DVec2::new(3.0, 2.7);
    let scene = |_t: f64| {
        (
            World {
                walls: wall_world(),
                circles: vec![(post, 0.06)],
            },
            Pose2::IDENTITY,
        )
    };
    let early = run.run(0.0, 5, scene);
    assert!(
        early
            .legs
            .iter()
            .any(|l| l.is_leg && l.position_m.distance(post) < 0.2)
    );
    run.run(0.5, 55, scene);
    let out = run.run(6.0, 10, scene);
    assert!(out.people.is_empty(), "ghost on the post: {:?}", out.people);
    assert!(
        out.legs
            .iter()
            .any(|l| l.on_static && l.position_m.distance(post) < 0.2)
    );
    assert!(out.obstacle_points_m.iter().any(|q| q.distance(post) < 0.1));
}

/// A prior map that holds a post makes it structure from the first scan (no 2 s of learning),
/// wherever tf puts the map in odom; a leg elsewhere is still a leg.
#[test]
fn a_post_on_the_prior_map_is_structure_from_the_first_scan() {
    use swan_common::GridMap;
    use swan_common::grid::occupancy::{FREE, OCCUPIED};
    let mut params = LegTrackerParams::default();
    params.static_map.enabled = false;
    let post_odom = DVec2::new(3.0, 2.0);
    let free_post = DVec2::new(3.0, -2.0);
    // The map is 1 m off the odometry frame: the post is at (2, 2) in `map`.
    let odom_from_map = Pose2::new(1.0, 0.0, 0.0);
    let mut map = GridMap::new("map", DVec2::new(-5.0, -5.0), 0.05, 200, 200, FREE);
    let (ix, iy) = map.cell_of(DVec2::new(2.0, 2.0)).expect("on the map");
    *map.get_mut(ix, iy).expect("cell") = OCCUPIED;
    let scene = |_t: f64| {
        (
            World {
                walls: wall_world(),
                circles: vec![(post_odom, 0.06), (free_post, 0.06)],
            },
            Pose2::IDENTITY,
        )
    };
    let mut run = Run::new(params.clone(), false);
    let out = run.run(0.0, 2, scene);
    let leg_at = |out: &Output, p: DVec2| {
        out.legs
            .iter()
            .find(|l| l.position_m.distance(p) < 0.2)
            .map(|l| (l.is_leg, l.on_static))
    };
    assert_eq!(leg_at(&out, post_odom), Some((true, false)), "no map yet");
    run.state.set_prior_map(Some((map.clone(), odom_from_map)));
    let out = run.run(0.2, 2, scene);
    assert_eq!(
        leg_at(&out, post_odom),
        Some((false, true)),
        "{:?}",
        out.legs
    );
    assert_eq!(leg_at(&out, free_post), Some((true, false)));
    // A negative margin turns the map off; a map placed elsewhere misses the post.
    let mut off = params.clone();
    off.static_map.prior_map_margin_m = -1.0;
    let mut run = Run::new(off, false);
    run.state.set_prior_map(Some((map.clone(), odom_from_map)));
    assert_eq!(
        leg_at(&run.run(0.0, 2, scene), post_odom),
        Some((true, false))
    );
    let mut run = Run::new(params, false);
    run.state
        .set_prior_map(Some((map, Pose2::new(-1.0, 0.0, 0.0))));
    assert_eq!(
        leg_at(&run.run(0.0, 2, scene), post_odom),
        Some((true, false))
    );
}

#[test]
fn a_walker_who_stops_stays_a_person() {
    let mut run = Run::new(LegTrackerParams::default(), false);
    let pos = |t: f64| DVec2::new(4.0 - 1.0 * t.min(2.0), -1.0);
    let out = run.run(0.0, 80, |t| {
        let phase = if t < 2.0 { t * 5.6 } else { 0.0 };
        let w = World {
            walls: wall_world(),
            circles: legs(pos(t), DVec2::new(-1.0, 0.0), phase).to_vec(),
        };
        (w, Pose2::IDENTITY)
    });
    assert_eq!(out.people.len(), 1, "{:?}", out.legs);
    assert!(out.people[0].position_m.distance(DVec2::new(2.0, -1.0)) < 0.15);
    assert!(out.people[0].velocity_mps.length() < 0.15);
}

#[test]
fn one_lidar_is_enough_and_unknown_frames_are_counted() {
    let mut run = Run::new(LegTrackerParams::default(), true);
    let out = run.run(0.0, 20, |t| {
        let w = World {
            walls: wall_world(),
            circles: legs(DVec2::new(3.0, 0.5 + 0.8 * t), DVec2::Y, t * 5.6).to_vec(),
        };
        (w, Pose2::IDENTITY)
    });
    assert_eq!(out.people.len(), 1);
    assert_eq!(run.state.stats().scans_unknown_frame, 20);
    assert_eq!(
        out.rejected,
        vec![("laser_rear".to_string(), ScanReject::UnknownFrame)]
    );
}

#[test]
fn two_people_side_by_side_are_two_tracks() {
    let mut run = Run::new(LegTrackerParams::default(), false);
    let out = run.run(0.0, 30, |t| {
        let mut circles = legs(DVec2::new(5.0 - t, 0.4), -DVec2::X, t * 5.6).to_vec();
        circles.extend(legs(DVec2::new(5.0 - t, -0.4), -DVec2::X, t * 5.6 + 1.0));
        (
            World {
                walls: wall_world(),
                circles,
            },
            Pose2::IDENTITY,
        )
    });
    assert_eq!(out.people.len(), 2, "{:?}", out.tracks);
}

#[test]
fn the_robots_own_body_is_not_a_leg() {
    let mut run = Run::new(LegTrackerParams::default(), false);
    // A leg-sized pole bolted to the robot's front bumper moves with the robot.
    let out = run.run(0.0, 20, |t| {
        let robot = Pose2::new(0.3 * t, 0.0, 0.0);
        (
            World {
                walls: wall_world(),
                circles: vec![(robot.transform_point(DVec2::new(0.8, 0.0)), 0.04)],
            },
            robot,
        )
    });
    assert!(out.people.is_empty());
    assert!(run.state.stats().beams_self > 0);
}

proptest! {
    /// Whatever arrives (garbage ranges, mismatched intensities, broken headers, unknown
    /// frames, odometry with NaN or going backwards), update never panics, publishes only
    /// finite people, and counts every scan once as used or rejected.
    #[test]
    fn garbage_never_panics(
        ranges in prop::collection::vec(prop_oneof![
            Just(f32::NAN), Just(f32::INFINITY), Just(f32::NEG_INFINITY), Just(0.0f32),
            -1.0f32..30.0], 0..600),
        n_int in 0usize..700,
        inc in prop_oneof![Just(0.0f64), Just(f64::NAN), Just(1e-9), 0.001f64..0.05],
        frame in prop_oneof![Just("laser_front"), Just("laser_rear"), Just("nowhere")],
        odom_x in prop_oneof![Just(f64::NAN), -5.0f64..5.0],
        stamps in prop::collection::vec(-1.0f64..3.0, 1..4),
    ) {
        let params = LegTrackerParams::default();
        let mut state = State::with_classifier(&params, oracle_classifier());
        state.set_lidar_mount("laser_front", FRONT);
        state.set_lidar_mount("laser_rear", Pose2::new(f64::NAN, 0.0, 0.0));
        for (k, s) in stamps.iter().enumerate() {
            state.push_odometry(&params, Time::from_secs_f64(*s), Pose2::new(odom_x, k as f64, 0.1));
        }
        let scans: Vec<Scan> = stamps.iter().map(|s| Scan {
            stamp: Time::from_secs_f64(*s),
            frame_id: frame.into(),
            angle_min_rad: -2.0,
            angle_increment_rad: inc,
            time_increment_s: 1e-5,
            scan_time_s: 0.1,
            range_min_m: 0.05,
            range_max_m: 25.0,
            ranges_m: ranges.clone(),
            intensities: vec![1.0; n_int],
        }).collect();
        let out = update(&params, &mut state, &scans);
        prop_assert!(out.people.iter().all(|p| p.is_finite()));
        prop_assert!(out.obstacle_points_m.iter().all(|p| p.is_finite()));
        prop_assert_eq!(out.scans_used + out.rejected.len(), scans.len());
        prop_assert_eq!(state.stats().mounts_rejected_non_finite, 1);
    }
}
