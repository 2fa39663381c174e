//! One tracker update with two 540-beam scans (0.5 deg over 270 deg) of a corridor with
//! eight walking people, after a warm-up so that tracks and the static memory are populated.
//! Goal (issue 4): under 0.3 ms on one core.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use swan_common::{DVec2, Pose2, Scan, Time};
use swan_leg_tracker::{LegTrackerParams, State, update};

const FRONT: Pose2 = Pose2::new(0.8, 0.3, 0.785);
const REAR: Pose2 = Pose2::new(-0.15, -0.3, -2.356);

fn people(t: f64) -> Vec<(DVec2, f64)> {
    let mut c = Vec::new();
    for k in 0..8 {
        let kf = k as f64;
        let dir = if k % 2 == 0 { 1.0 } else { -1.0 };
        let centre = DVec2::new(-6.0 + 1.6 * kf + dir * 1.1 * (t % 4.0), -2.0 + 0.55 * kf);
        let swing = 0.2 * (t * 5.6 + kf).sin();
        c.push((centre + DVec2::new(swing, 0.1), 0.06));
        c.push((centre + DVec2::new(-swing, -0.1), 0.06));
    }
    c
}

fn cast(circles: &[(DVec2, f64)], mount: Pose2, frame: &str, t: f64) -> Scan {
    let n = 540;
    let inc = 0.5f64.to_radians();
    let amin = -135f64.to_radians();
    let o = mount.position();
    let ranges = (0..n)
        .map(|i| {
            let a = mount.yaw_rad + amin + i as f64 * inc;
            let d = DVec2::new(a.cos(), a.sin());
            let mut best = f64::INFINITY;
            // Corridor walls at y = +-3.5.
            for wall_y in [3.5, -3.5] {
                if d.y.abs() > 1e-9 {
                    let s = (wall_y - o.y) / d.y;
                    if s > 0.0 {
                        best = best.min(s);
                    }
                }
            }
            for &(c, r) in circles {
                let oc = o - c;
                let b = oc.dot(d);
                let disc = b * b - (oc.length_squared() - r * r);
                if disc >= 0.0 {
                    let s = -b - disc.sqrt();
                    if s > 0.0 {
                        best = best.min(s);
                    }
                }
            }
            if best < 25.0 {
                best as f32
            } else {
                f32::INFINITY
            }
        })
        .collect();
    Scan {
        stamp: Time::from_secs_f64(t),
        frame_id: frame.into(),
        angle_min_rad: amin,
        angle_increment_rad: inc,
        time_increment_s: 0.1 / 720.0,
        scan_time_s: 0.1,
        range_min_m: 0.05,
        range_max_m: 25.0,
        ranges_m: ranges,
        intensities: vec![],
    }
}

fn scans(t: f64) -> [Scan; 2] {
    let c = people(t);
    [
        cast(&c, FRONT, "laser_front", t),
        cast(&people(t + 0.04), REAR, "laser_rear", t + 0.04),
    ]
}

fn bench(c: &mut Criterion) {
    let params = LegTrackerParams::default();
    let mut state = State::new(&params).expect("shipped model");
    state.set_lidar_mount("laser_front", FRONT);
    state.set_lidar_mount("laser_rear", REAR);
    // Prepare 200 frames (20 s) of scans; warm up on the first 50.
    let frames: Vec<[Scan; 2]> = (0..200).map(|k| scans(k as f64 * 0.1)).collect();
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
