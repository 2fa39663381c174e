//! The update step end to end, on ray-cast scans of a room with a pillar and people.

mod support;

use support::{BEAMS, FOV_RAD, FRONT_MOUNT, REAR_MOUNT, World, person};
use swan_common::grid::occupancy::{FREE, OCCUPIED, UNKNOWN};
use swan_common::{DVec2, DistanceField, GridMap, Person, Pose2, Scan, Time};
use swan_local_maps::{
    GREY, LocalMapsInput, LocalMapsParams, LocalMapsState, MapsError, ResetReason, ScanInput,
    update,
};

const ROOM_W: f64 = 11.0;
const ROOM_H: f64 = 9.0;

fn scans(world: &World, robot: Pose2, stamp: Time) -> (Scan, Scan) {
    (
        world.scan(robot.compose(&FRONT_MOUNT), BEAMS, FOV_RAD, 20.0, stamp),
        world.scan(robot.compose(&REAR_MOUNT), BEAMS, FOV_RAD, 20.0, stamp),
    )
}

fn step(
    params: &LocalMapsParams,
    state: &mut LocalMapsState,
    world: &World,
    robot: Pose2,
    stamp: Time,
    people: &[Person],
) -> swan_local_maps::UpdateReport {
    let (f, r) = scans(world, robot, stamp);
    let inputs = [
        ScanInput {
            scan: &f,
            mount_in_base: FRONT_MOUNT,
            robot_pose: robot,
        },
        ScanInput {
            scan: &r,
            mount_in_base: REAR_MOUNT,
            robot_pose: robot,
        },
    ];
    let input = LocalMapsInput {
        stamp,
        robot_pose: robot,
        scans: &inputs,
        people,
        previous_trajectory: None,
    };
    update(params, state, &input).expect("finite pose").report
}

/// Distance from `p` to the room's walls and the pillar (the obstacles the costmap should hold).
fn true_distance(p: DVec2) -> f64 {
    let walls = (ROOM_W / 2.0 - p.x.abs()).min(ROOM_H / 2.0 - p.y.abs());
    let q = (p - DVec2::new(1.8, 1.3)).abs() - DVec2::splat(0.3);
    let pillar = q.max(DVec2::ZERO).length() + q.x.max(q.y).min(0.0);
    walls.min(pillar)
}

#[test]
fn room_walls_marked_legs_left_out_field_matches_geometry() {
    let params = LocalMapsParams::default();
    let mut state = LocalMapsState::new(&params);
    let legs = [DVec2::new(-1.5, -1.0), DVec2::new(2.5, -1.8)];
    let world = World::room(ROOM_W, ROOM_H, &legs);
    let people: Vec<Person> = legs
        .iter()
        .map(|&p| person(1, p, DVec2::new(0.5, 0.0)))
        .collect();
    let robot = Pose2::new(0.3, 0.2, 0.35);
    let report = step(
        &params,
        &mut state,
        &world,
        robot,
        Time::from_secs_f64(1.0),
        &people,
    );
    assert!(report.scans.beams_on_people > 10, "{report:?}");
    assert_eq!(report.scans.scans_used, 2);
    let map = state.costmap();
    // Every occupied cell lies on a wall or the pillar, none on a leg.
    let occupied: Vec<DVec2> = (0..map.data.len())
        .filter(|&i| map.data[i] == OCCUPIED)
        .map(|i| map.cell_centre(i % map.width, i / map.width))
        .collect();
    assert!(occupied.len() > 200, "{}", occupied.len());
    for c in &occupied {
        assert!(
            true_distance(*c).abs() < 0.1,
            "occupied cell at {c} is off the walls"
        );
        for l in &legs {
            assert!((*c - *l).length() > 0.35, "leg at {l} marked at {c}");
        }
    }
    // The space ahead of the robot is free, the space behind the pillar unknown. (Between the
    // two lidars, under the robot itself, neither sees: that stays unknown too.)
    assert_eq!(map.at(DVec2::new(1.0, 0.2)), Some(&FREE));
    assert_eq!(map.at(DVec2::new(-1.0, 0.2)), Some(&FREE));
    assert_eq!(map.at(DVec2::new(2.6, 2.1)), Some(&UNKNOWN));
    // Outside the room (and beyond the walls' cells) nothing is known.
    assert_eq!(map.at(DVec2::new(5.9, 0.0)), Some(&UNKNOWN));

    // The field agrees with the geometry to within a cell and a half where the obstacle is
    // seen: a return marks the cell it falls in, so the surface can move up to a cell towards
    // the robot, and interpolating across a ridge of the field (two walls equally far) cuts
    // up to half a cell more.
    let field = state.distance_field();
    for p in [
        DVec2::new(0.3, 0.2),
        DVec2::new(-3.0, 2.0),
        DVec2::new(0.5, -3.5),
        DVec2::new(1.0, 1.3),
    ] {
        let (d, g) = field.distance_and_gradient(p);
        assert!(
            (d - true_distance(p)).abs() < 0.16,
            "at {p}: field {d}, true {}",
            true_distance(p)
        );
        // The gradient points away from the nearest obstacle: stepping along it gains distance.
        assert!(g.length() > 0.5, "at {p}: gradient {g}");
        assert!(true_distance(p + g.normalize() * 0.05) > true_distance(p));
    }
    // At every obstacle cell's centre the field is negative.
    for c in &occupied {
        let (d, _) = field.distance_and_gradient(*c);
        assert!(d < 0.0, "{d} at {c}");
    }

    // I_s shows every obstacle cell within 2.5 m grey (the robot sits on a cell corner of the
    // costmap here, so each observation cell samples exactly one costmap cell).
    let obs = state.observation();
    let mut seen = 0;
    for c in &occupied {
        if let Some(v) = obs.static_map.at(*c) {
            assert_eq!(*v, GREY, "{c}");
            seen += 1;
        }
    }
    assert!(seen > 5, "{seen}");
    assert_eq!(
        obs.static_map.data.iter().filter(|&&v| v == GREY).count(),
        seen
    );
    assert_eq!(obs.people_map.at(legs[0]), Some(&GREY));
}

#[test]
fn driving_keeps_walls_in_place() {
    let params = LocalMapsParams::default();
    let mut state = LocalMapsState::new(&params);
    let world = World::room(ROOM_W, ROOM_H, &[]);
    let mut total_shift = (0, 0);
    for k in 0..20 {
        let robot = Pose2::new(-2.0 + 0.137 * k as f64, -1.0 + 0.05 * k as f64, 0.2);
        let r = step(
            &params,
            &mut state,
            &world,
            robot,
            Time::from_secs_f64(0.1 * k as f64),
            &[],
        );
        total_shift.0 += r.shift_cells.0;
        total_shift.1 += r.shift_cells.1;
        let map = state.costmap();
        for i in 0..map.data.len() {
            if map.data[i] == OCCUPIED {
                let c = map.cell_centre(i % map.width, i / map.width);
                assert!(
                    true_distance(c).abs() < 0.1,
                    "step {k}: smeared cell at {c}"
                );
            }
        }
    }
    // floor((-2 + 0.137 * 19) / 0.1) - floor(-2 / 0.1) = 6 - (-20) = 26 cells.
    assert_eq!(total_shift, (26, 9));
}

#[test]
fn resets_on_time_going_back_and_refuses_bad_pose() {
    let params = LocalMapsParams::default();
    let mut state = LocalMapsState::new(&params);
    let world = World::room(ROOM_W, ROOM_H, &[]);
    let robot = Pose2::new(0.0, 0.0, 0.0);
    step(
        &params,
        &mut state,
        &world,
        robot,
        Time::from_secs_f64(5.0),
        &[],
    );
    // The rear lidar's scan a little older than the front one's is no jump.
    let r = step(
        &params,
        &mut state,
        &world,
        robot,
        Time::from_secs_f64(4.95),
        &[],
    );
    assert_eq!(r.reset, None);
    let r = step(
        &params,
        &mut state,
        &world,
        robot,
        Time::from_secs_f64(1.0),
        &[],
    );
    assert_eq!(
        r.reset,
        Some(ResetReason::TimeWentBack {
            last: Time::from_secs_f64(5.0),
            now: Time::from_secs_f64(1.0)
        })
    );
    let before = state.costmap().clone();
    let input = LocalMapsInput {
        stamp: Time::from_secs_f64(2.0),
        robot_pose: Pose2::new(0.0, f64::NAN, 0.0),
        scans: &[],
        people: &[],
        previous_trajectory: None,
    };
    let err = update(&params, &mut state, &input).expect_err("NaN pose refused");
    assert!(matches!(err, MapsError::NonFinitePose { .. }), "{err}");
    assert_eq!(state.costmap(), &before);
    assert_eq!(state.totals().rejected_updates, 1);
    // A window size change rebuilds the state.
    let mut smaller = params.clone();
    smaller.costmap.width_m = 6.0;
    let r = step(
        &smaller,
        &mut state,
        &world,
        robot,
        Time::from_secs_f64(3.0),
        &[],
    );
    assert_eq!(r.reset, Some(ResetReason::ParamsChanged));
    assert_eq!(state.costmap().width, 60);
}

#[test]
fn prior_map_is_checked_and_used() {
    let params = LocalMapsParams::default();
    let mut state = LocalMapsState::new(&params);
    let mut prior = GridMap::new("map", DVec2::new(-20.0, -20.0), 0.2, 200, 200, FREE);
    let err = state
        .set_prior_map(&params, Some(prior.clone()))
        .expect_err("wrong frame");
    assert!(err.to_string().contains("`map`"), "{err}");
    prior.frame_id = "odom".into();
    prior.data.pop();
    assert!(matches!(
        state.set_prior_map(&params, Some(prior.clone())),
        Err(MapsError::PriorGeometry { len: 39999, .. })
    ));
    prior.data.push(FREE);
    // A prior obstacle where no lidar sees (behind the robot, beyond the window's scans).
    *prior.get_mut(120, 100).expect("inside") = OCCUPIED; // x in [4.0, 4.2), y in [0, 0.2)
    state.set_prior_map(&params, Some(prior)).expect("valid");
    let input = LocalMapsInput {
        stamp: Time::ZERO,
        robot_pose: Pose2::IDENTITY,
        scans: &[],
        people: &[],
        previous_trajectory: None,
    };
    let out = update(&params, &mut state, &input).expect("finite");
    assert_eq!(out.costmap.at(DVec2::new(4.05, 0.05)), Some(&OCCUPIED));
    assert_eq!(out.costmap.at(DVec2::new(3.0, 0.05)), Some(&FREE));
    let (d, _) = out
        .distance_field
        .distance_and_gradient(DVec2::new(3.0, 0.1));
    assert!((d - 1.0).abs() < 0.06, "{d}");
}
