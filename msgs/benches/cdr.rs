//! CDR encode + decode of a 1080-beam LaserScan (a 270 deg lidar at 0.25 deg): the hottest
//! message of the stack, two lidars at 10 Hz each. Goal: encode + decode under 5 us.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use swan_msgs::builtin_interfaces::Time;
use swan_msgs::sensor_msgs::LaserScan;
use swan_msgs::std_msgs::Header;
use swan_msgs::{decode, encode, encode_into};

const BEAMS: usize = 1080;

fn scan() -> LaserScan {
    let angle_min = -135f32.to_radians();
    let angle_increment = 0.25f32.to_radians();
    LaserScan {
        header: Header::new(Time::new(1_700_000_000, 123_456_789), "laser_front"),
        angle_min,
        angle_max: angle_min + angle_increment * (BEAMS - 1) as f32,
        angle_increment,
        time_increment: 0.1 / BEAMS as f32,
        scan_time: 0.1,
        range_min: 0.05,
        range_max: 30.0,
        // Deterministic, varied ranges (no RNG needed): a room with a few close returns.
        ranges: (0..BEAMS)
            .map(|i| 2.0 + 8.0 * ((i as f32) * 0.013).sin().abs())
            .collect(),
        intensities: (0..BEAMS).map(|i| (i % 255) as f32).collect(),
    }
}

fn bench(c: &mut Criterion) {
    let msg = scan();
    let bytes = encode(&msg);
    let mut group = c.benchmark_group("laser_scan_1080");
    group.throughput(Throughput::Bytes(bytes.len() as u64));
    group.bench_function("encode", |b| b.iter(|| encode(black_box(&msg))));
    let mut buf = Vec::with_capacity(bytes.len());
    group.bench_function("encode_into_reused_buffer", |b| {
        b.iter(|| encode_into(black_box(&msg), &mut buf))
    });
    group.bench_function("decode", |b| {
        b.iter(|| decode::<LaserScan>(black_box(&bytes)))
    });
    group.bench_function("encode_decode", |b| {
        b.iter(|| decode::<LaserScan>(&encode(black_box(&msg))))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
