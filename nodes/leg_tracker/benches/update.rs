//! One tracker update with two 540-beam scans (0.5 deg over 270 deg) of a corridor with
//! eight walking people, after a warm-up so that tracks and the static memory are populated.
//! Goal (issue 4): under 0.3 ms on one core.

use criterion::{Criterion, criterion_group, criterion_main};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use swan_common::{DVec2, Pose2, Scan, Time};
use swan_leg_tracker::synth::{Lidar, World, cast, legs};
use swan_leg_tracker::{LegTrackerParams, State, update};

const FRONT: Pose2 = Pose2::new(0.8, 0.3, 0.785);
const REAR: Pose2 = Pose2::new(-0.15, -0.3, -2.356);

fn world(t: f64) -> World {
    let mut circles = Vec::new();
    for k in 0..8u64 {
        let kf = k as f64;
        let dir = if k % 2 == 0 { 1.0 } else { -1.0 };
        let centre = DVec2::new(-6.0 + 1.6 * kf + dir * 1.1 * (t % 4.0), -2.0 + 0.55 * kf);
        circles.extend(legs(
            k,
            centre,
            DVec2::new(dir, 0.0),
            t * 5.6 + kf,
            0.5,
            0.06,
        ));
    }
    World {
        walls: vec![
            (DVec2::new(-30.0, 3.5), DVec2::new(30.0, 3.5)),
            (DVec2::new(-30.0, -3.5), DVec2::new(30.0, -3.5)),
        ],
        circles,
    }
}

fn scans(t: f64, rng: &mut ChaCha8Rng) -> [Scan; 2] {
    let lidar = Lidar {
        increment_rad: 0.5f64.to_radians(),
        range_max_m: 25.0,
        ..Lidar::default()
    };
    let robot = Pose2::IDENTITY;
    let front = cast(
        &world(t),
        robot,
        FRONT,
        "laser_front",
        Time::from_secs_f64(t),
        &lidar,
        rng,
    );
    let t2 = t + 0.04;
    let rear = cast(
        &world(t2),
        robot,
        REAR,
        "laser_rear",
        Time::from_secs_f64(t2),
        &lidar,
        rng,
    );
    assert_eq!(front.0.ranges_m.len(), 540);
    [front.0, rear.0]
}

fn bench(c: &mut Criterion) {
    let params = LegTrackerParams::default();
    let mut state = State::new(&params).expect("shipped model");
    state.set_lidar_mount("laser_front", FRONT);
    state.set_lidar_mount("laser_rear", REAR);
    // Prepare 200 frames (20 s) of scans; warm up on the first 50.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let frames: Vec<[Scan; 2]> = (0..200).map(|k| scans(k as f64 * 0.1, &mut rng)).collect();
    let mut odom_t = 0.0;
    let mut push_odom = |state: &mut State, until: f64| {
        while odom_t <= until + 0.1 {
            state.push_odometry(&params, Time::from_secs_f64(odom_t), Pose2::IDENTITY);
            odom_t += 0.02;
        }
    };
    for (k, f) in frames.iter().take(50).enumerate() {
        push_odom(&mut state, k as f64 * 0.1);
        update(&params, &mut state, f);
    }
    // Each iteration is one step forward in time, cycling the remaining frames with a time
    // offset so that stamps keep increasing.
    let mut k = 50usize;
    c.bench_function("update_two_540_beam_scans", |b| {
        b.iter_batched(
            || {
                let i = 50 + (k - 50) % 150;
                let lap = ((k - 50) / 150) as f64 * 15.0;
                let mut f = frames[i].clone();
                for s in &mut f {
                    s.stamp = s.stamp + lap;
                }
                k += 1;
                (f, k as f64 * 0.1)
            },
            |(f, t)| {
                push_odom(&mut state, t);
                black_box(update(&params, &mut state, &f))
            },
            criterion::BatchSize::SmallInput,
        )
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
