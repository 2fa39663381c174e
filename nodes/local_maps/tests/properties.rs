//! Property tests of the observation encoder and the update step.

use proptest::prelude::*;
use swan_common::grid::occupancy::{FREE, OCCUPIED, UNKNOWN};
use swan_common::{DVec2, GridMap, Person, PolyPiece, PolyTrajectory, Pose2, Scan, Time};
use swan_local_maps::{
    BLACK, GREY, LocalMapsInput, LocalMapsParams, LocalMapsState, OBS_CELLS, OBS_RESOLUTION_M,
    ObsParams, ScanInput, WHITE, encode_observation, update,
};

const N: usize = OBS_CELLS;

fn person(p: DVec2, v: DVec2, r: f64) -> Person {
    Person {
        id: 0,
        position_m: p,
        velocity_mps: v,
        radius_m: r,
        reliability: 1.0,
    }
}

/// A 0.1 m static grid with origin `o` and random obstacle cells.
fn grid(o: DVec2, cells: &[(usize, usize)]) -> GridMap<i8> {
    let mut g = GridMap::new("odom", o, 0.1, 80, 80, FREE);
    for &(x, y) in cells {
        if let Some(c) = g.get_mut(x % 80, y % 80) {
            *c = OCCUPIED;
        }
    }
    g
}

fn trajectory(start: DVec2, c: [[f64; 3]; 2]) -> PolyTrajectory {
    PolyTrajectory {
        start_time: Time::ZERO,
        pieces: vec![PolyPiece {
            duration_s: 3.0,
            coeffs: [
                [start.x, c[0][0], c[0][1], c[0][2], 0.0, 0.0],
                [start.y, c[1][0], c[1][1], c[1][2], 0.0, 0.0],
            ],
        }],
    }
}

fn coeffs() -> impl Strategy<Value = [[f64; 3]; 2]> {
    let c = || (-1.5..1.5f64, -0.5..0.5f64, -0.1..0.1f64).prop_map(|(a, b, c)| [a, b, c]);
    (c(), c()).prop_map(|(x, y)| [x, y])
}

fn people_strategy() -> impl Strategy<Value = Vec<(DVec2, DVec2, f64)>> {
    proptest::collection::vec(
        (
            (-3.0..3.0f64, -3.0..3.0f64),
            (-2.0..2.0f64, -2.0..2.0f64),
            0.1..0.5f64,
        )
            .prop_map(|((x, y), (vx, vy), r)| (DVec2::new(x, y), DVec2::new(vx, vy), r)),
        0..6,
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Moving the robot and the whole world (grid, people, plan) by the same vector leaves both
    /// maps unchanged: they depend only on relative positions. The robot sits 0.02 m into a
    /// static cell so that no cell-centre lookup lies on a static-cell boundary.
    #[test]
    fn translating_robot_and_world_changes_nothing(
        kx in -300i32..300, ky in -300i32..300, tx in -300i32..300, ty in -300i32..300,
        cells in proptest::collection::vec((0usize..80, 0usize..80), 0..60),
        people in people_strategy(), c in coeffs(),
    ) {
        let o = DVec2::new(-4.0, -4.0);
        let robot = o + DVec2::new(40.0 * 0.1 + 0.02, 40.0 * 0.1 + 0.02);
        let shift = DVec2::new(f64::from(kx) * 0.1 + f64::from(tx) * 1e-3, f64::from(ky) * 0.1 + f64::from(ty) * 1e-3);
        let render = |d: DVec2| {
            let ppl: Vec<Person> = people.iter().map(|&(p, v, r)| person(robot + p + d, v, r)).collect();
            let tr = trajectory(robot + d + DVec2::new(0.013, -0.021), c);
            encode_observation(&ObsParams::default(), Time::from_secs_f64(0.4),
                Pose2::new(robot.x + d.x, robot.y + d.y, 0.3), &grid(o + d, &cells), &ppl, Some(&tr))
                .expect("finite").0
        };
        let a = render(DVec2::ZERO);
        let b = render(shift);
        prop_assert_eq!(&a.static_map.data, &b.static_map.data);
        prop_assert_eq!(&a.people_map.data, &b.people_map.data);
        prop_assert!((b.static_map.origin_m - a.static_map.origin_m - shift).length() < 1e-9);
    }

    /// Moving only the robot by whole cells shifts both maps the other way by as many cells.
    #[test]
    fn moving_the_robot_shifts_the_maps(
        kx in -12i64..12, ky in -12i64..12,
        cells in proptest::collection::vec((0usize..80, 0usize..80), 0..60),
        people in people_strategy(), c in coeffs(),
    ) {
        let o = DVec2::new(-4.0, -4.0);
        let robot = o + DVec2::new(4.02, 4.02);
        let g = grid(o, &cells);
        let ppl: Vec<Person> = people.iter().map(|&(p, v, r)| person(robot + p, v, r)).collect();
        let tr = trajectory(robot + DVec2::new(0.013, -0.021), c);
        let render = |r: DVec2| {
            encode_observation(&ObsParams::default(), Time::ZERO, Pose2::new(r.x, r.y, 0.0), &g, &ppl, Some(&tr))
                .expect("finite").0
        };
        let a = render(robot);
        let b = render(robot + DVec2::new(kx as f64, ky as f64) * OBS_RESOLUTION_M);
        for row in 0..N as i64 {
            for col in 0..N as i64 {
                let (r2, c2) = (row - ky, col - kx);
                if (0..N as i64).contains(&r2) && (0..N as i64).contains(&c2) {
                    let i = (row * N as i64 + col) as usize;
                    let j = (r2 * N as i64 + c2) as usize;
                    prop_assert_eq!(a.static_map.data[i], b.static_map.data[j], "I_s ({}, {})", row, col);
                    prop_assert_eq!(a.people_map.data[i], b.people_map.data[j], "I_p ({}, {})", row, col);
                }
            }
        }
    }

    /// A person's prediction lies ahead of it: every white cell's centre is on the side the
    /// velocity points to, and a person walking 0.4 m/s or faster near the robot shows some.
    #[test]
    fn predictions_lie_in_the_direction_of_motion(
        px in -1.0..1.0f64, py in -1.0..1.0f64, speed in 0.4..2.5f64, heading in -0.6..0.6f64,
        r in 0.1..0.4f64, west in any::<bool>(),
    ) {
        let dir = if west { -1.0 } else { 1.0 };
        let v = DVec2::new(dir * heading.cos(), heading.sin()) * speed;
        let p = DVec2::new(px, py);
        let (m, _) = encode_observation(&ObsParams::default(), Time::ZERO, Pose2::IDENTITY,
            &grid(DVec2::ZERO, &[]), &[person(p, v, r)], None).expect("finite");
        let mut whites = 0;
        for (i, &c) in m.people_map.data.iter().enumerate() {
            let centre = m.people_map.cell_centre(i % N, i / N);
            if c == WHITE {
                whites += 1;
                prop_assert!((centre - p).dot(v) > 0.0, "white cell at {} behind the person", centre);
                prop_assert!((centre.x - p.x) * dir > -r, "white cell at {} not to the {}", centre, if west { "west" } else { "east" });
            }
        }
        prop_assert!(whites > 0);
        prop_assert!(m.people_map.data.contains(&GREY));
    }

    /// The encoder never panics, whatever the floats (NaN, infinities, huge values) or
    /// emptiness of its input, and only ever writes the three documented values.
    #[test]
    fn encoder_total_on_any_input(
        pose in (any::<f64>(), any::<f64>(), any::<f64>()),
        people in proptest::collection::vec((any::<f64>(), any::<f64>(), any::<f64>(), any::<f64>(), any::<f64>(), any::<f64>()), 0..5),
        coeffs in proptest::collection::vec(any::<f64>(), 12),
        duration in any::<f64>(), start_ns in any::<i64>(), now_ns in any::<i64>(),
        res in any::<f64>(), w in 0usize..30, h in 0usize..30, with_traj in any::<bool>(),
        obs in (any::<f64>(), any::<f64>(), any::<f64>(), any::<f64>(), any::<f64>(), any::<bool>()),
    ) {
        // Training may hand the encoder unvalidated params: half the cases use arbitrary ones.
        let params = if obs.5 {
            ObsParams {
                prediction_horizon_s: obs.0,
                min_person_radius_m: obs.1,
                max_person_radius_m: obs.2,
                trajectory_horizon_s: obs.3,
                trajectory_sample_dt_s: obs.4,
                max_person_speed_mps: obs.0 * 0.5,
                ..ObsParams::default()
            }
        } else {
            ObsParams::default()
        };
        let ppl: Vec<Person> = people.iter().map(|&(x, y, vx, vy, r, rel)| Person {
            id: 1, position_m: DVec2::new(x, y), velocity_mps: DVec2::new(vx, vy), radius_m: r, reliability: rel,
        }).collect();
        let mut c = [[0.0; 6]; 2];
        for (i, v) in coeffs.iter().enumerate() {
            c[i / 6][i % 6] = *v;
        }
        let tr = PolyTrajectory { start_time: Time::from_nanos(start_ns), pieces: vec![PolyPiece { duration_s: duration, coeffs: c }] };
        let g = GridMap::new("odom", DVec2::new(pose.1, pose.0), res, w, h, OCCUPIED);
        let out = encode_observation(&params, Time::from_nanos(now_ns),
            Pose2::new(pose.0, pose.1, pose.2), &g, &ppl, with_traj.then_some(&tr));
        if let Ok((m, _)) = out {
            for map in [&m.static_map, &m.people_map] {
                prop_assert_eq!(map.data.len(), N * N);
                prop_assert!(map.data.iter().all(|&v| v == BLACK || v == GREY || v == WHITE));
            }
        }
    }

    /// The update never panics on arbitrary scans and poses, and the costmap holds only
    /// OccupancyGrid values the lidars can produce (free, occupied, unknown).
    #[test]
    fn update_total_on_any_scan(
        ranges in proptest::collection::vec(any::<f32>(), 0..200),
        amin in any::<f64>(), inc in any::<f64>(), rmin in any::<f64>(), rmax in any::<f64>(),
        pose in (-1e3..1e3f64, -1e3..1e3f64, any::<f64>()), mount in (any::<f64>(), any::<f64>(), any::<f64>()),
        stamps in proptest::collection::vec(-5i64..5, 1..4),
    ) {
        let params = LocalMapsParams::default();
        let mut state = LocalMapsState::new(&params);
        for s in stamps {
            let scan = Scan {
                stamp: Time::from_secs_f64(s as f64), frame_id: "laser".into(), angle_min_rad: amin,
                angle_increment_rad: inc, time_increment_s: 0.0, scan_time_s: 0.1,
                range_min_m: rmin, range_max_m: rmax, ranges_m: ranges.clone(), intensities: vec![],
            };
            let scans = [ScanInput { scan: &scan, mount_in_base: Pose2::new(mount.0, mount.1, mount.2), robot_pose: Pose2::new(pose.0, pose.1, pose.2) }];
            let input = LocalMapsInput { stamp: Time::from_secs_f64(s as f64), robot_pose: Pose2::new(pose.0, pose.1, 0.0),
                scans: &scans, people: &[], previous_trajectory: None };
            let out = update(&params, &mut state, &input).expect("finite robot pose");
            prop_assert!(out.costmap.data.iter().all(|&v| v == FREE || v == OCCUPIED || v == UNKNOWN));
        }
    }
}
