//! A full local-maps update as the node runs it at the scan rate: two 540-beam scans into a
//! 12 m window, the distance transform, and both observation maps. Goal: under 1 ms.

use cpu_time::ThreadTime;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use swan_common::{DVec2, PolyPiece, PolyTrajectory, Pose2, Time};
use swan_local_maps::{
    LocalMapsInput, LocalMapsParams, LocalMapsState, ObsParams, RollingCostmap, ScanInput,
    SignedDistanceField, encode_observation_into, update,
};

#[path = "../tests/support/mod.rs"]
mod support;
use support::{BEAMS, FOV_RAD, FRONT_MOUNT, REAR_MOUNT, World, person};

fn bench(c: &mut Criterion) {
    let params = LocalMapsParams::default();
    let positions = [
        DVec2::new(1.2, -0.8),
        DVec2::new(-2.0, 1.5),
        DVec2::new(3.1, -2.2),
        DVec2::new(-1.1, -2.9),
        DVec2::new(0.4, 2.6),
    ];
    let world = World::room(11.0, 9.0, &positions);
    let people: Vec<_> = positions
        .iter()
        .enumerate()
        .map(|(i, &p)| person(i as u64, p, DVec2::new(0.8, -0.3)))
        .collect();
    let robot = Pose2::new(0.3, 0.2, 0.35);
    let stamp = Time::from_secs_f64(100.0);
    let front = world.scan(robot.compose(&FRONT_MOUNT), BEAMS, FOV_RAD, 20.0, stamp);
    let rear = world.scan(robot.compose(&REAR_MOUNT), BEAMS, FOV_RAD, 20.0, stamp);
    let scans = [
        ScanInput {
            scan: &front,
            mount_in_base: FRONT_MOUNT,
            robot_pose: robot,
        },
        ScanInput {
            scan: &rear,
            mount_in_base: REAR_MOUNT,
            robot_pose: robot,
        },
    ];
    let trajectory = PolyTrajectory {
        start_time: stamp,
        pieces: vec![PolyPiece {
            duration_s: 4.0,
            coeffs: [
                [0.3, 0.9, 0.05, -0.01, 0.0, 0.0],
                [0.2, 0.3, -0.04, 0.002, 0.0, 0.0],
            ],
        }],
    };
    let input = LocalMapsInput {
        stamp,
        robot_pose: robot,
        scans: &scans,
        people: &people,
        previous_trajectory: Some(&trajectory),
    };

    let mut state = LocalMapsState::new(&params);
    c.bench_function("full_update_2x540_beams_12m", |b| {
        b.iter(|| {
            let out = update(&params, &mut state, black_box(&input)).expect("finite pose");
            black_box(out.report.scans.beams_marked);
        })
    });
    // The same, timed in this thread's on-CPU time: on a machine shared with other jobs the
    // wall-clock figure above includes time spent descheduled.
    cpu_bench(c, "full_update_2x540_beams_12m_cpu_time", || {
        let out = update(&params, &mut state, black_box(&input)).expect("finite pose");
        black_box(out.report.scans.beams_marked);
    });

    // The parts, to see where the time goes (on-CPU time).
    let mut rolling = RollingCostmap::new(&params.costmap, "odom");
    rolling.recentre(robot.position());
    cpu_bench(c, "ray_trace_and_mark_2x540_cpu_time", || {
        black_box(rolling.integrate(&params.costmap, black_box(&scans), &people));
    });
    // One update first, so that the parts see a real map even when run alone (a filter).
    update(&params, &mut state, &input).expect("finite pose");
    let costmap = state.costmap().clone();
    assert!(costmap.data.contains(&100), "the room must be in the map");
    let mut field = SignedDistanceField::compute(&costmap, 65, 10.0);
    cpu_bench(c, "signed_distance_field_120x120_cpu_time", || {
        field.recompute(black_box(&costmap), 65, 10.0)
    });
    let mut maps = state.observation().clone();
    let obs = ObsParams::default();
    cpu_bench(c, "encode_observation_cpu_time", || {
        encode_observation_into(
            &obs,
            stamp,
            robot,
            black_box(&costmap),
            &people,
            Some(&trajectory),
            &mut maps,
        )
        .expect("finite pose");
    });
}

fn cpu_bench(c: &mut Criterion, name: &str, mut f: impl FnMut()) {
    c.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let t0 = ThreadTime::now();
            for _ in 0..iters {
                f();
            }
            t0.elapsed()
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
